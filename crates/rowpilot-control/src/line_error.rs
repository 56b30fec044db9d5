//! Distance d and angle θ of the robot from a row (thesis 3.3, eqs. 3.15–3.17).
//!
//! d is the orthogonal distance from the tracking point h (the centre of the wheel axle, base_link's origin) to
//! the row; θ is the robot's heading relative to the row. The thesis's (3.16)/(3.17) signs and its Fig. 3.2 do
//! not agree with each other about which pair satisfies (3.2); we use the pair that satisfies (3.2) exactly,
//! ḋ = u·sin θ and θ̇ = ω:
//!
//! * d > 0 when the robot is to the **left** of the row (seen along the row's direction),
//! * θ = ψ − α, wrapped to (−π, π].
//!
//! A row is undirected: its direction α is taken as the one closest to the robot's heading, so |θ| ≤ π/2 and the
//! robot never tries to turn round to follow a row "backwards".

use rowpilot_core::{Line2, Pose2, angle::wrap_pi};

/// d (m) and θ (rad) of the robot at `pose` from `row`, both in the same frame (e.g. odom).
/// Returns `None` for NaN or infinite input.
pub fn line_error(row: &Line2, pose: &Pose2) -> Option<(f64, f64)> {
    if !(row.is_finite() && pose.is_finite()) {
        return None;
    }
    let mut alpha = row.yaw;
    let mut theta = wrap_pi(pose.yaw - alpha);
    if theta.abs() > std::f64::consts::FRAC_PI_2 {
        alpha += std::f64::consts::PI;
        theta = wrap_pi(pose.yaw - alpha);
    }
    let directed = Line2::new(row.point.x, row.point.y, alpha);
    let d = directed.signed_distance(nalgebra::Point2::new(pose.x, pose.y));
    Some((d, theta))
}

/// The same from two points on the row, exactly as (3.16) computes it (with our sign of d): `p1` → `p2` gives
/// the direction before the undirected choice.
pub fn line_error_from_points(p1: [f64; 2], p2: [f64; 2], pose: &Pose2) -> Option<(f64, f64)> {
    let (dx, dy) = (p2[0] - p1[0], p2[1] - p1[1]);
    if dx * dx + dy * dy < 1e-18 {
        return None;
    }
    line_error(&Line2::new(p1[0], p1[1], dy.atan2(dx)), pose)
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    #[test]
    fn signs_follow_the_kinematics() {
        // Robot at y = −1.5 below the row y = 0 heading along +x: it is to the right, d < 0.
        let (d, t) = line_error(&Line2::new(0.0, 0.0, 0.0), &Pose2::new(0.0, -1.5, 0.1)).unwrap();
        assert!((d + 1.5).abs() < 1e-12 && (t - 0.1).abs() < 1e-12);
        // The same row given backwards is the same row.
        let (d2, t2) = line_error(
            &Line2::new(5.0, 0.0, std::f64::consts::PI),
            &Pose2::new(0.0, -1.5, 0.1),
        )
        .unwrap();
        assert!((d - d2).abs() < 1e-12 && (t - t2).abs() < 1e-12);
        assert!(line_error(&Line2::new(f64::NAN, 0.0, 0.0), &Pose2::IDENTITY).is_none());
        assert!(line_error_from_points([1.0, 1.0], [1.0, 1.0], &Pose2::IDENTITY).is_none());
    }

    proptest! {
        /// Moving a small step along the unicycle changes d by u·sin θ·dt and θ by ω·dt (3.2).
        #[test]
        fn derivatives_match_equation_3_2(x in -3.0..3.0f64, y in -3.0..3.0f64, psi in -1.5..1.5f64, a in -3.0..3.0f64, u in 0.1..1.0f64, w in -1.0..1.0f64) {
            let row = Line2::new(0.3, -0.2, a);
            let p0 = Pose2::new(x, y, a + psi);
            let (d0, t0) = line_error(&row, &p0).unwrap();
            prop_assume!(t0.abs() < 1.4);
            let dt = 1e-6;
            let p1 = Pose2::new(x + u * p0.yaw.cos() * dt, y + u * p0.yaw.sin() * dt, p0.yaw + w * dt);
            let (d1, t1) = line_error(&row, &p1).unwrap();
            prop_assert!(((d1 - d0) / dt - u * t0.sin()).abs() < 1e-5);
            prop_assert!(((t1 - t0) / dt - w).abs() < 1e-5);
        }
    }
}
