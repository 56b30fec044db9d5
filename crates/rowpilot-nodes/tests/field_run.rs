//! The whole system on small simulated fields (lock-step, deterministic): it completes the field, follows the
//! rows to centimetres against ground truth, Asterix damages no crop, the run is reproducible, the recording
//! is readable, and with the row count unknown it runs the thesis's sequence (Fig. 7.10).

use rowpilot_nodes::{RunConfig, run};
use rowpilot_sim::FieldSpec;

fn small(beds: u32) -> FieldSpec {
    FieldSpec {
        name: "small".into(),
        beds,
        row_length_m: 4.0,
        headland_m: 4.0,
        ..FieldSpec::preset("carrot").unwrap()
    }
}

fn config(robot: &str, beds: u32) -> RunConfig {
    RunConfig {
        robot: robot.into(),
        field_name: "small".into(),
        field: small(beds),
        seed: 3,
        max_sim_s: 300.0,
        ..Default::default()
    }
}

#[test]
fn dogmatix_completes_a_small_field_reproducibly_and_records_it() {
    let dir = tempfile::tempdir().unwrap();
    let mut c = config("dogmatix", 2);
    c.record = Some(dir.path().join("run.mcap"));
    let a = run(&c, &mut |_, _| {}, &|| false).unwrap();
    println!("{}", serde_json::to_string(&a).unwrap());
    assert!(a.success, "run failed: {}", a.end_reason);
    assert_eq!((a.rows_completed, a.rows_total, a.turns), (2, 2, 1));
    assert!(a.lateral_rms_m < 0.02, "lateral RMS {}", a.lateral_rms_m);
    // The centred caster rides on the middle row (counted), the wheels stay in the tracks.
    assert!(a.crop_damage_caster > 0 && a.crop_damage == a.crop_damage_caster);
    let info = rowpilot_log::read_info(dir.path().join("run.mcap")).unwrap();
    assert!(info.truncated.is_none());
    for topic in [
        "/camera/image_raw",
        "/row/pose",
        "/row/kalman/pose",
        "/odom",
        "/nav/state",
        "/tf",
        "/sim/ground_truth",
    ] {
        assert!(
            info.channels
                .iter()
                .any(|ch| ch.topic == topic && ch.count > 0),
            "no {topic} in the recording"
        );
    }
    // Same inputs, same run.
    c.record = None;
    let b = run(&c, &mut |_, _| {}, &|| false).unwrap();
    assert_eq!(a.lateral_rms_m.to_bits(), b.lateral_rms_m.to_bits());
    assert_eq!(a.sim_time_s.to_bits(), b.sim_time_s.to_bits());
    assert_eq!(a.crop_damage, b.crop_damage);
    assert_eq!(
        serde_json::to_string(&a.transitions).unwrap(),
        serde_json::to_string(&b.transitions).unwrap()
    );
}

#[test]
fn asterix_damages_no_crop() {
    let r = run(&config("asterix", 2), &mut |_, _| {}, &|| false).unwrap();
    assert!(r.success, "run failed: {}", r.end_reason);
    assert_eq!(
        r.crop_damage, 0,
        "Asterix ran over {} plants",
        r.crop_damage
    );
    assert!(r.lateral_rms_m < 0.02, "lateral RMS {}", r.lateral_rms_m);
}

#[test]
fn unknown_row_count_runs_the_thesis_sequence() {
    let mut c = config("dogmatix", 2);
    c.rows_known = false;
    let r = run(&c, &mut |_, _| {}, &|| false).unwrap();
    let seq: Vec<&str> = std::iter::once("start")
        .chain(
            r.transitions
                .iter()
                .filter(|t| t.from != t.to)
                .map(|t| t.to.as_str()),
        )
        .collect();
    assert_eq!(
        seq,
        [
            "start",
            "follow_row",
            "turn",
            "detect_new_row",
            "start",
            "follow_row",
            "turn",
            "detect_new_row",
            "start",
            "done"
        ],
        "{:?}",
        r.transitions
    );
    assert_eq!(r.rows_completed, 2);
    assert_eq!(r.end_reason, "search_timeout");
}

#[test]
fn an_interrupted_run_reports_and_leaves_a_complete_recording() {
    let dir = tempfile::tempdir().unwrap();
    let mut c = config("dogmatix", 2);
    c.record = Some(dir.path().join("run.mcap"));
    let calls = std::cell::Cell::new(0);
    let r = run(&c, &mut |_, _| {}, &|| {
        calls.set(calls.get() + 1);
        calls.get() > 300
    })
    .unwrap();
    assert_eq!(r.end_reason, "interrupted");
    assert!(!r.success);
    assert!(
        rowpilot_log::read_info(dir.path().join("run.mcap"))
            .unwrap()
            .truncated
            .is_none()
    );
}

/// Thesis 5.7, state 1: "If no rows are detected within the first few seconds, the field of view of the
/// camera is expanded to search a bigger area. If there are still no detected rows, the system terminates."
/// With a normal view that shows no row (the top strip of the frame) the robot widens its view after
/// `widen_fov_after_s`, finds the row and follows it to its end; with a "widened" view that is the same strip
/// it terminates from state 1. (State 4 searches with the normal view, as in the thesis: with this blind one
/// it drives the new row's whole length unseen, so the field is one row long here.)
#[test]
fn state_1_widens_the_field_of_view_and_finds_the_rows() {
    let strip = rowpilot_vision::Roi::rect([0.0, 1.0], [0.0, 0.06]).unwrap();
    let mut c = config("dogmatix", 1);
    c.vision.vp.roi = strip;
    let r = run(&c, &mut |_, _| {}, &|| false).unwrap();
    assert!(
        r.success,
        "run failed: {} {:?}",
        r.end_reason, r.transitions
    );
    assert_eq!(r.rows_completed, 1);
    let steps: Vec<(&str, &str)> = r
        .transitions
        .iter()
        .map(|t| (t.to.as_str(), t.reason.as_str()))
        .collect();
    assert_eq!(
        steps,
        [
            ("start", "fov_expanded"),
            ("follow_row", "rows_found"),
            ("done", "field_complete")
        ]
    );
    let widen_after = rowpilot_control::NavConfig::default().widen_fov_after_s;
    assert!(
        (r.transitions[0].t_s - widen_after).abs() < 0.1,
        "{:?}",
        r.transitions
    );
    assert!(r.lateral_rms_m < 0.02, "lateral RMS {}", r.lateral_rms_m);
    c.vision.roi_widened = strip;
    let r = run(&c, &mut |_, _| {}, &|| false).unwrap();
    assert!(!r.success);
    assert_eq!(
        (r.rows_completed, r.end_reason.as_str()),
        (0, "search_timeout")
    );
}
