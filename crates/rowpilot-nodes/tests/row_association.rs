//! The filter node keeps to the followed row among the rows the vision node reports (scripted inputs), and
//! starts a new row on the one the state machine expects from odometry, not on the detector's centre row;
//! and the whole system on the `weedy` field where, with the ground rule for the centre row, the robot used to
//! enter the neighbouring row after a headland turn (README: Dogmatix, seed 16, 11.6 cm).

use rowpilot_core::Frame;
use rowpilot_estimation::RowFilterConfig;
use rowpilot_msgs::{MAX_ROWS, NavState, NavStateCode, RowPose, WheelOdometry};
use rowpilot_nodes::nodes::FilterNode;

const DT_NS: u64 = 33_333_333;

/// A frame seeing rows parallel to the robot at lateral offsets `ys` (base_link), the detector's centre row
/// being `ys[centre]`.
fn frame(t_ns: u64, ys: &[f64], centre: usize) -> RowPose {
    let mut rp = RowPose {
        stamp_ns: t_ns,
        x_m: 0.0,
        y_m: ys[centre],
        yaw_rad: 0.0,
        quality: 0.8,
        frame: Frame::BaseLink.code(),
        valid: 1,
        rows_seen: ys.len() as u32,
        rows_reported: ys.len().min(MAX_ROWS) as u32,
        ..Default::default()
    };
    for (k, y) in ys.iter().take(MAX_ROWS).enumerate() {
        rp.rows_y_m[k] = *y;
    }
    rp
}

fn nav(t_ns: u64, state: NavStateCode, expected_y: Option<f64>) -> NavState {
    NavState {
        stamp_ns: t_ns,
        state: state.code(),
        expected_row_valid: expected_y.is_some() as u32,
        expected_row_x_m: 3.0,
        expected_row_y_m: expected_y.unwrap_or(0.0),
        expected_row_yaw_rad: std::f64::consts::PI,
        ..Default::default()
    }
}

/// Drives along +x at y = 0 (odom = base_link at the start) for `frames` frames, every frame seeing rows at
/// odom y = `rows_odom` with the detector's centre row `centre`; returns the estimate's y at the robot.
fn drive(
    node: &mut FilterNode,
    t: &mut u64,
    rows_odom: &[f64],
    centre: usize,
    frames: usize,
) -> f64 {
    let mut y = f64::NAN;
    for _ in 0..frames {
        *t += DT_NS;
        let x = *t as f64 * 1e-9 * 0.5;
        node.on_odometry(&WheelOdometry {
            stamp_ns: *t,
            x_m: x,
            frame: Frame::Odom.code(),
            child_frame: Frame::BaseLink.code(),
            ..Default::default()
        });
        let e = node.on_row_pose(&frame(*t, rows_odom, centre), *t);
        assert_eq!(e.valid, 1);
        // The estimate's lateral position at the robot (rows parallel to x).
        y = e.state[1];
    }
    y
}

#[test]
fn a_new_row_starts_on_the_expected_row_and_the_filter_keeps_to_it() {
    let rows = [0.0, 0.2, -0.2, 0.4];
    for (association, want) in [(true, 0.2), (false, 0.0)] {
        let mut config = RowFilterConfig::default();
        config.association.enabled = association;
        let mut node = FilterNode::new(config);
        let mut t = 0;
        // Searching for the next row, which odometry puts at y = 0.19 (1 cm of drift); the detector's centre
        // row is the neighbour at y = 0.
        node.on_nav_state(&nav(t, NavStateCode::DetectNewRow, Some(0.19)));
        let y = drive(&mut node, &mut t, &rows, 0, 1);
        assert!(
            (y - want).abs() < 1e-9,
            "association {association}: started on {y}"
        );
        // Following: the expectation is gone, the detector keeps reporting the neighbour as its centre row;
        // the filter keeps to its row (with association) and accepts every frame.
        node.on_nav_state(&nav(t, NavStateCode::FollowRow, None));
        let y = drive(&mut node, &mut t, &rows, 0, 60);
        assert!(
            (y - want).abs() < 1e-6,
            "association {association}: drifted to {y}"
        );
        // The detector's centre row swaps to the right one now and then: nothing changes.
        let y = drive(&mut node, &mut t, &rows, 1, 5);
        assert!((y - want).abs() < 1e-6 || !association, "{y}");
    }
}

#[test]
fn entering_a_turn_resets_the_row_and_nothing_near_the_expected_row_falls_back_to_the_centre_row() {
    let mut node = FilterNode::new(RowFilterConfig::default());
    let mut t = 0;
    node.on_nav_state(&nav(t, NavStateCode::FollowRow, None));
    let y = drive(&mut node, &mut t, &[0.0, 0.2], 0, 10);
    assert!(y.abs() < 1e-9);
    // End of the row: state 3 resets; a row then seen starts a new estimate.
    node.on_nav_state(&nav(t, NavStateCode::Turn, Some(1.0)));
    let y = drive(&mut node, &mut t, &[0.2, 0.4], 1, 1);
    assert!(
        (y - 0.4).abs() < 1e-9,
        "no row within 0.25 m of the expected one: the centre row ({y})"
    );
    // State 4 resets again; now the expected row is in view.
    node.on_nav_state(&nav(t, NavStateCode::DetectNewRow, Some(1.0)));
    let y = drive(&mut node, &mut t, &[0.8, 1.02, 1.2], 0, 1);
    assert!((y - 1.02).abs() < 1e-9, "{y}");
    // A garbage expected row is ignored.
    let mut bad = nav(t, NavStateCode::Turn, Some(0.0));
    bad.expected_row_y_m = f64::NAN;
    node.on_nav_state(&bad);
    let y = drive(&mut node, &mut t, &[0.8, 1.02], 1, 1);
    assert!((y - 1.02).abs() < 1e-9, "{y}");
}

/// README, `center_on_ground`: on `weedy`, Dogmatix seed 16, after a headland turn the robot entered between
/// two rows nearer the neighbour, the ground rule reported the neighbour and the filter followed it
/// (11.6 cm RMS); with the row expected from odometry it enters its own row.
#[test]
fn weedy_seed_16_enters_its_own_row_after_the_turn() {
    let field = rowpilot_sim::FieldSpec::preset("weedy").unwrap();
    let mut c = rowpilot_nodes::RunConfig {
        robot: "dogmatix".into(),
        field_name: "weedy".into(),
        vision: rowpilot_nodes::nodes::VisionConfig::for_field(&field),
        field,
        seed: 16,
        max_sim_s: 400.0,
        ..Default::default()
    };
    c.nav.speed_mps = 0.5;
    c.vision.center_on_ground = true;
    let r = rowpilot_nodes::run(&c, &mut |_, _| {}, &|| false).unwrap();
    println!("{}", serde_json::to_string(&r).unwrap());
    assert!(r.success, "run failed: {}", r.end_reason);
    assert_eq!(r.rows_completed, 3);
    assert!(r.lateral_rms_m < 0.02, "lateral RMS {}", r.lateral_rms_m);
}
