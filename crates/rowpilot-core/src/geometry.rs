//! Geometry on nalgebra, SI units, REP-103 axes.
//!
//! * [`Pose2`]: a planar pose (x, y, yaw), the robot's pose on flat ground (thesis 3.1).
//! * [`Pose3`]: a rigid 3-D transform (`nalgebra::Isometry3<f64>`), e.g. the camera in `base_link`.
//! * [`Line2`]: an undirected line through a point with a direction, the crop row (thesis 3.3, 3.4).

use crate::angle::{wrap_pi, wrap_undirected};
use nalgebra::{Isometry2, Isometry3, Point2, Translation3, UnitQuaternion, Vector2, Vector3};

/// A rigid 3-D transform (parent ← child).
pub type Pose3 = Isometry3<f64>;

/// Builds a [`Pose3`] from a translation and roll/pitch/yaw (URDF `rpy`, extrinsic X-Y-Z).
pub fn pose3_from_xyz_rpy(xyz: [f64; 3], rpy: [f64; 3]) -> Pose3 {
    Isometry3::from_parts(
        Translation3::new(xyz[0], xyz[1], xyz[2]),
        UnitQuaternion::from_euler_angles(rpy[0], rpy[1], rpy[2]),
    )
}

/// A planar pose: position (m) and heading (rad, counter-clockwise from x).
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct Pose2 {
    /// x (m).
    pub x: f64,
    /// y (m).
    pub y: f64,
    /// Heading (rad), kept in [-π, π).
    pub yaw: f64,
}

impl Pose2 {
    /// The identity pose.
    pub const IDENTITY: Pose2 = Pose2 {
        x: 0.0,
        y: 0.0,
        yaw: 0.0,
    };

    /// A pose; the yaw is wrapped to [-π, π).
    pub fn new(x: f64, y: f64, yaw: f64) -> Self {
        Pose2 {
            x,
            y,
            yaw: wrap_pi(yaw),
        }
    }

    /// All components finite.
    pub fn is_finite(&self) -> bool {
        self.x.is_finite() && self.y.is_finite() && self.yaw.is_finite()
    }

    /// `self ∘ other`: `other` expressed in `self`'s parent frame.
    pub fn compose(&self, other: &Pose2) -> Pose2 {
        let (s, c) = self.yaw.sin_cos();
        Pose2::new(
            self.x + c * other.x - s * other.y,
            self.y + s * other.x + c * other.y,
            self.yaw + other.yaw,
        )
    }

    /// The inverse transform.
    pub fn inverse(&self) -> Pose2 {
        let (s, c) = self.yaw.sin_cos();
        Pose2::new(-c * self.x - s * self.y, s * self.x - c * self.y, -self.yaw)
    }

    /// Maps a point from this pose's child frame to its parent frame.
    pub fn transform_point(&self, p: Point2<f64>) -> Point2<f64> {
        let (s, c) = self.yaw.sin_cos();
        Point2::new(self.x + c * p.x - s * p.y, self.y + s * p.x + c * p.y)
    }

    /// Maps a point from the parent frame into this pose's child frame.
    pub fn inverse_transform_point(&self, p: Point2<f64>) -> Point2<f64> {
        let (s, c) = self.yaw.sin_cos();
        let dx = p.x - self.x;
        let dy = p.y - self.y;
        Point2::new(c * dx + s * dy, -s * dx + c * dy)
    }

    /// As a nalgebra isometry.
    pub fn to_isometry(&self) -> Isometry2<f64> {
        Isometry2::new(Vector2::new(self.x, self.y), self.yaw)
    }

    /// From a nalgebra isometry.
    pub fn from_isometry(iso: &Isometry2<f64>) -> Self {
        Pose2::new(iso.translation.x, iso.translation.y, iso.rotation.angle())
    }

    /// As a 3-D pose on the ground plane (z = 0).
    pub fn to_pose3(&self) -> Pose3 {
        Isometry3::new(
            Vector3::new(self.x, self.y, 0.0),
            Vector3::new(0.0, 0.0, self.yaw),
        )
    }
}

/// An undirected line in the plane: a point on it and its direction (thesis 3.19).
///
/// α and α + π describe the same line; [`Line2::canonical`] picks α in [-π/2, π/2).
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct Line2 {
    /// A point on the line (m).
    pub point: Point2<f64>,
    /// Direction α (rad).
    pub yaw: f64,
}

impl Line2 {
    /// A line through `(x, y)` with direction `yaw`.
    pub fn new(x: f64, y: f64, yaw: f64) -> Self {
        Line2 {
            point: Point2::new(x, y),
            yaw,
        }
    }

    /// True if the point and the direction are finite numbers.
    pub fn is_finite(&self) -> bool {
        self.point.x.is_finite() && self.point.y.is_finite() && self.yaw.is_finite()
    }

    /// The same line with its direction in [-π/2, π/2).
    pub fn canonical(&self) -> Line2 {
        Line2 {
            point: self.point,
            yaw: wrap_undirected(self.yaw),
        }
    }

    /// The unit direction vector.
    pub fn direction(&self) -> Vector2<f64> {
        let (s, c) = self.yaw.sin_cos();
        Vector2::new(c, s)
    }

    /// Signed distance of `p` from the line, positive to the left of the direction.
    pub fn signed_distance(&self, p: Point2<f64>) -> f64 {
        let d = self.direction();
        let v = p - self.point;
        d.x * v.y - d.y * v.x
    }

    /// The line expressed in the parent frame of `pose`.
    pub fn transformed(&self, pose: &Pose2) -> Line2 {
        Line2 {
            point: pose.transform_point(self.point),
            yaw: wrap_pi(self.yaw + pose.yaw),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    fn close(a: &Pose2, b: &Pose2) -> bool {
        (a.x - b.x).abs() < 1e-9
            && (a.y - b.y).abs() < 1e-9
            && crate::angle::angle_diff(a.yaw, b.yaw).abs() < 1e-9
    }

    proptest! {
        #[test]
        fn compose_with_inverse_is_identity(x in -100.0..100.0, y in -100.0..100.0, t in -10.0..10.0) {
            let p = Pose2::new(x, y, t);
            prop_assert!(close(&p.compose(&p.inverse()), &Pose2::IDENTITY));
            prop_assert!(close(&p.inverse().compose(&p), &Pose2::IDENTITY));
        }

        #[test]
        fn matches_nalgebra(x in -100.0..100.0, y in -100.0..100.0, t in -10.0..10.0,
                            px in -10.0..10.0, py in -10.0..10.0) {
            let p = Pose2::new(x, y, t);
            let q = p.transform_point(Point2::new(px, py));
            let r = p.to_isometry() * Point2::new(px, py);
            prop_assert!((q - r).norm() < 1e-9);
            let back = p.inverse_transform_point(q);
            prop_assert!((back - Point2::new(px, py)).norm() < 1e-9);
            prop_assert!(close(&Pose2::from_isometry(&p.to_isometry()), &p));
        }
    }

    #[test]
    fn line_distance_sign_and_transform() {
        let l = Line2::new(0.0, 0.0, 0.0);
        assert!((l.signed_distance(Point2::new(3.0, 0.5)) - 0.5).abs() < 1e-12);
        let flipped = Line2::new(0.0, 0.0, std::f64::consts::PI);
        assert!(flipped.canonical().yaw.abs() < 1e-12);
        let pose = Pose2::new(1.0, 2.0, std::f64::consts::FRAC_PI_2);
        let t = l.transformed(&pose);
        assert!((t.point - Point2::new(1.0, 2.0)).norm() < 1e-12);
        assert!((t.yaw - std::f64::consts::FRAC_PI_2).abs() < 1e-12);
    }

    #[test]
    fn pose3_from_rpy_points_the_camera_down() {
        // A camera pitched 45° down: its x axis points forward and down.
        let cam = pose3_from_xyz_rpy([0.5, 0.0, 1.0], [0.0, std::f64::consts::FRAC_PI_4, 0.0]);
        let fwd = cam.rotation * Vector3::x();
        assert!(fwd.z < -0.7 && fwd.x > 0.7);
        assert!((cam.translation.vector - Vector3::new(0.5, 0.0, 1.0)).norm() < 1e-12);
    }
}
