//! The rapier robot against the kinematic model (thesis 4.2–4.3), and determinism.

use rowpilot_core::Pose2;
use rowpilot_sim::physics::{MotorSpec, PhysicsRobot};
use rowpilot_sim::urdf::RobotModel;
use std::path::Path;

fn model(name: &str) -> RobotModel {
    RobotModel::load(
        &Path::new(env!("CARGO_MANIFEST_DIR"))
            .join("../../sim-assets/robots")
            .join(format!("{name}.urdf")),
    )
    .unwrap()
}

fn yaw(p: &nalgebra::Isometry3<f64>) -> f64 {
    p.rotation.euler_angles().2
}

#[test]
fn constant_wheel_speeds_match_the_kinematic_model_within_1_percent() {
    for name in ["dogmatix", "asterix"] {
        let m = model(name);
        let (r, d) = (m.wheel_radius("left_wheel_joint").unwrap(), m.track());
        for (wl, wr) in [(1.0, 1.0), (1.0, 1.5), (0.8, 0.4)] {
            let mut robot = PhysicsRobot::new(&m, Pose2::IDENTITY, MotorSpec::default());
            robot.command(wl, wr);
            for _ in 0..400 {
                robot.step();
            }
            let p0 = robot.base_pose();
            let n = 2000;
            let mut heading_change = 0.0;
            let mut last = yaw(&p0);
            let mut path = 0.0;
            let mut prev = p0.translation.vector;
            for _ in 0..n {
                robot.step();
                let p = robot.base_pose();
                heading_change += rowpilot_core::angle_diff(yaw(&p), last);
                last = yaw(&p);
                path += (p.translation.vector - prev).xy().norm();
                prev = p.translation.vector;
            }
            let t = n as f64 * robot.dt();
            let (u, w) = (path / t, heading_change / t);
            let (u_k, w_k) = (r / 2.0 * (wl + wr), r / d * (wr - wl));
            println!("{name} ({wl}, {wr}): u {u:.4} vs {u_k:.4}, ω {w:.4} vs {w_k:.4}");
            assert!(
                (u - u_k).abs() <= 0.01 * u_k.abs(),
                "{name}: u {u} vs {u_k}"
            );
            assert!(
                (w - w_k).abs() <= 0.01 * w_k.abs().max(0.05),
                "{name}: ω {w} vs {w_k}"
            );
        }
    }
}
