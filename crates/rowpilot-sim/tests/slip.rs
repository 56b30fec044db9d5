//! Wheel slip in tight turns (thesis 8.2): in a fast pivot turn the encoder odometry's heading drifts from the
//! truth, more on wet soil (friction 0.35) than on dry (0.9), because the tyre–ground friction in the rapier
//! contact limits what the wheel can transmit while the caster is dragged round.

use rowpilot_core::{Pose2, angle_diff};
use rowpilot_estimation::{DiffDrive, Odometry, OdometryConfig};
use rowpilot_sim::{FieldSpec, Sim, SimOptions, WheelCommand, load_robot};

/// Relative heading error of encoder odometry after a fast pivot turn on ground with `friction`.
fn pivot_heading_error(friction: f64) -> f64 {
    let model = load_robot("dogmatix").unwrap();
    let g = model.geometry();
    let mut options = SimOptions::default();
    options.motors.friction = friction;
    options.motors.max_accel_rad_s2 = 20.0;
    let mut sim = Sim::with_options(
        model,
        &FieldSpec::preset("carrot").unwrap(),
        1,
        options,
        None,
    )
    .unwrap();
    let drive = DiffDrive {
        wheel_radius_m: g.wheel_radius_m,
        track_m: g.track_m,
    };
    let mut enc = Odometry::new(
        OdometryConfig {
            drive,
            ..Default::default()
        },
        Pose2::IDENTITY,
    );
    let (mut truth, mut turned, mut last) = (0.0, 0.0, sim.pose().yaw);
    for _ in 0..400 {
        sim.step(
            WheelCommand {
                left_rad_s: 0.0,
                right_rad_s: 3.5,
            },
            0.02,
        );
        let r = *sim.readings();
        let before = enc.pose().yaw;
        enc.step_speeds(r.wheel_speeds_rad_s[0], r.wheel_speeds_rad_s[1], None, 0.02)
            .unwrap();
        turned += angle_diff(enc.pose().yaw, before);
        let y = sim.pose().yaw;
        truth += angle_diff(y, last);
        last = y;
    }
    (turned - truth).abs() / truth.abs()
}

#[test]
fn fast_pivot_turns_slip_more_on_wet_soil() {
    let (dry, wet) = (pivot_heading_error(0.9), pivot_heading_error(0.35));
    println!(
        "encoder heading error after a fast pivot: dry {:.2} %, wet {:.2} %",
        dry * 100.0,
        wet * 100.0
    );
    assert!(wet > 0.006, "no slip on wet soil ({wet})");
    assert!(
        dry < 0.5 * wet,
        "dry ground should slip less ({dry} vs {wet})"
    );
}
