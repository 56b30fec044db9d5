//! Record == replay: the nodes re-run on a recording's frames and odometry give the recorded outputs exactly,
//! and a changed parameter is caught.

use rowpilot_nodes::replay::replay;
use rowpilot_nodes::{RunConfig, run};

fn config(dir: &std::path::Path) -> RunConfig {
    let mut c = RunConfig {
        field: rowpilot_sim::FieldSpec {
            beds: 2,
            row_length_m: 3.0,
            headland_m: 4.0,
            ..Default::default()
        },
        seed: 5,
        max_sim_s: 20.0,
        record: Some(dir.join("run.mcap")),
        record_all_images: true,
        ..Default::default()
    };
    c.sim.camera.width = 320;
    c.sim.camera.height = 240;
    c
}

#[test]
fn replay_reproduces_the_recording_and_catches_a_change() {
    let dir = tempfile::tempdir().unwrap();
    let c = config(dir.path());
    let r = run(&c, &mut |_, _| {}, &|| false).unwrap();
    assert!(r.frames > 100);
    let rep = replay(&dir.path().join("run.mcap"), &c).unwrap();
    println!("{rep:?}");
    assert_eq!(rep.frames, r.frames);
    assert!(rep.compared > 3 * rep.ticks);
    assert_eq!(rep.differences, 0, "{:?}", rep.first_differences);
    // Another row-filter gate: the replay no longer matches.
    let mut other = c.clone();
    other.filter.gate.sigma_lateral_m = 0.01;
    let rep = replay(&dir.path().join("run.mcap"), &other).unwrap();
    assert!(rep.differences > 0);
}

#[test]
fn a_recording_without_every_frame_is_refused() {
    let dir = tempfile::tempdir().unwrap();
    let mut c = config(dir.path());
    c.record_all_images = false;
    c.max_sim_s = 3.0;
    run(&c, &mut |_, _| {}, &|| false).unwrap();
    let e = replay(&dir.path().join("run.mcap"), &c).unwrap_err();
    assert!(e.to_string().contains("--record-all-images"), "{e}");
}
