//! Record == replay: re-run the vision, filter, odometry-fed controller on a recording's camera frames and
//! odometry, and check that every row pose, row estimate, wheel command and state equals the recorded one
//! (copper-rs's determinism test, on our nodes).
//!
//! Inputs are parsed back from the recording's JSON exactly (serde_json's `float_roundtrip`), outputs are
//! compared byte for byte. The recording must hold every camera frame (`rowpilot sim --record-all-images`); the run configuration
//! (robot, field, seed, filter, controller) must be the one recorded with, since the nodes are derived from it.

use crate::nodes::{ControllerNode, FilterNode, VisionNode};
use crate::run::{RunConfig, RunError, Setup};
use rowpilot_msgs::{ImageHeader, WheelOdometry};
use std::path::Path;

/// What a replay compared.
#[derive(Clone, Debug, Default, serde::Serialize)]
pub struct ReplayReport {
    /// Control ticks replayed.
    pub ticks: u64,
    /// Camera frames re-processed.
    pub frames: u64,
    /// Output messages compared with the recording.
    pub compared: u64,
    /// Messages that differ.
    pub differences: u64,
    /// The first few differences.
    pub first_differences: Vec<String>,
}

/// Compare the replayed message with the recorded one byte for byte (both are serde_json's output of the
/// same struct, and floats are printed shortest-round-trip, so equal values give equal bytes).
fn same(
    topic: &str,
    recorded: Option<&[u8]>,
    replayed: &impl serde::Serialize,
    t_ns: u64,
    r: &mut ReplayReport,
) {
    r.compared += 1;
    let new = serde_json::to_vec(replayed).expect("wire messages serialise");
    if recorded != Some(new.as_slice()) {
        r.differences += 1;
        if r.first_differences.len() < 5 {
            let old = recorded
                .map(|b| String::from_utf8_lossy(b).into_owned())
                .unwrap_or("nothing".into());
            r.first_differences.push(format!(
                "t = {:.3} s {topic}: recorded {old} replayed {}",
                t_ns as f64 * 1e-9,
                String::from_utf8_lossy(&new)
            ));
        }
    }
}

/// Replay `mcap` with the run configuration it was recorded with.
pub fn replay(mcap: &Path, config: &RunConfig) -> Result<ReplayReport, RunError> {
    let setup = Setup::new(config)?;
    let mut msgs: Vec<rowpilot_log::RecordedMessage> = vec![];
    if let Some(why) = rowpilot_log::read_messages(mcap, None, |m| msgs.push(m))? {
        return Err(RunError::Config(format!("{}: {why}", mcap.display())));
    }
    let images = msgs
        .iter()
        .filter(|m| m.topic == "/camera/image_raw")
        .count();
    let poses = msgs.iter().filter(|m| m.topic == "/row/pose").count();
    if images == 0 || images != poses {
        return Err(RunError::Config(format!(
            "{}: {images} camera frames for {poses} row poses; record with every frame (rowpilot sim --record-all-images)",
            mcap.display()
        )));
    }
    let mut vision = VisionNode::new(setup.vision.clone(), setup.camera);
    let mut filter = FilterNode::new(config.filter.clone());
    let g = setup.geometry;
    let mut controller = ControllerNode::new(setup.nav, config.limits, g.wheel_radius_m, g.track_m);
    let mut report = ReplayReport::default();
    let mut i = 0;
    while i < msgs.len() {
        // One control tick: every message with this log time.
        let t = msgs[i].log_time_ns;
        let mut j = i;
        while j < msgs.len() && msgs[j].log_time_ns == t {
            j += 1;
        }
        let tick = &msgs[i..j];
        i = j;
        let find = |topic: &str| {
            tick.iter()
                .find(|m| m.topic == topic)
                .map(|m| m.data.as_slice())
        };
        let Some(odom) =
            find("/odom").and_then(|d| serde_json::from_slice::<WheelOdometry>(d).ok())
        else {
            continue;
        };
        report.ticks += 1;
        filter.on_odometry(&odom);
        if let Some(raw) = find("/camera/image_raw") {
            let img = rowpilot_log::decode_raw_image(raw).map_err(|e| {
                RunError::Config(format!("{}: image at {t} ns: {e}", mcap.display()))
            })?;
            let header = ImageHeader {
                step: img.step,
                ..crate::nodes::rgb_frame_header(t, report.frames, img.width, img.height)
            };
            let rp = vision.process(&header, img.data);
            report.frames += 1;
            same("/row/pose", find("/row/pose"), &rp, t, &mut report);
            let est = filter.on_row_pose(&rp, t);
            same(
                "/row/kalman/pose",
                find("/row/kalman/pose"),
                &est,
                t,
                &mut report,
            );
            controller.on_row_estimate(&est);
        }
        let out = controller.step(&odom, false);
        filter.on_nav_state(&out.state);
        same(
            "/controller_inputs",
            find("/controller_inputs"),
            &out.command,
            t,
            &mut report,
        );
        same(
            "/wheel_commands",
            find("/wheel_commands"),
            &out.wheels,
            t,
            &mut report,
        );
        same("/nav/state", find("/nav/state"), &out.state, t, &mut report);
    }
    Ok(report)
}
