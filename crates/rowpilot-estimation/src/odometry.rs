//! Wheel odometry (thesis 4.4): encoder readings → wheel speeds → (u, ω) → pose in `odom`.
//!
//! * Encoder speed units → wheel angular speed: ω_w = 0.0143·ω_enc (4.1), the scale configurable per robot
//!   (or counts per wheel revolution when integrating counts).
//! * Differential drive (4.2)–(4.3): u = r/2·(ω_l + ω_r), ω = r/d·(ω_r − ω_l); inverse (4.5)–(4.6). Dogmatix has
//!   r = 0.2698 m, d = 0.985 m (4.4).
//! * Pose integration: exact for constant (u, ω) over a step (an arc), so the pose does not drift with the step
//!   size.
//! * Gyro fusion (the thesis's future work, 4.5 and 8.2, against wheel slip in turns): the yaw rate used is
//!   (1 − g)·ω_wheels + g·(ω_gyro − b); the gyro bias b is learnt while the wheels stand still. g = 0 (default) is
//!   the thesis's encoder-only odometry.

use rowpilot_core::{Pose2, angle::wrap_pi};

/// Differential-drive geometry.
#[derive(Clone, Copy, Debug, PartialEq, serde::Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct DiffDrive {
    /// Wheel radius r (m).
    pub wheel_radius_m: f64,
    /// Wheel track d, the distance between the wheels' contact lines (m).
    pub track_m: f64,
}

impl Default for DiffDrive {
    fn default() -> Self {
        DiffDrive::DOGMATIX
    }
}

impl DiffDrive {
    /// Dogmatix (4.4).
    pub const DOGMATIX: DiffDrive = DiffDrive {
        wheel_radius_m: 0.2698,
        track_m: 0.985,
    };

    /// (u, ω) from left and right wheel speeds (rad/s), (4.2)–(4.3).
    pub fn twist(&self, left_rad_s: f64, right_rad_s: f64) -> (f64, f64) {
        let r = self.wheel_radius_m;
        (
            0.5 * r * (left_rad_s + right_rad_s),
            r / self.track_m * (right_rad_s - left_rad_s),
        )
    }

    /// Left and right wheel speeds (rad/s) for (u, ω), (4.5)–(4.6).
    pub fn wheels(&self, u_mps: f64, omega_rad_s: f64) -> (f64, f64) {
        let r = self.wheel_radius_m;
        let h = 0.5 * self.track_m * omega_rad_s;
        ((u_mps - h) / r, (u_mps + h) / r)
    }
}

/// Motor-controller speed units ↔ wheel angular speed (4.1).
#[derive(Clone, Copy, Debug, PartialEq, serde::Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct EncoderScale {
    /// Wheel rad/s per encoder speed unit (thesis: 0.0143).
    pub rad_s_per_unit: f64,
}

impl Default for EncoderScale {
    fn default() -> Self {
        EncoderScale {
            rad_s_per_unit: 0.0143,
        }
    }
}

impl EncoderScale {
    /// Wheel speed (rad/s) of an encoder speed reading.
    pub fn to_rad_s(&self, units: f64) -> f64 {
        units * self.rad_s_per_unit
    }
    /// Encoder speed units for a wheel speed (rad/s).
    pub fn to_units(&self, rad_s: f64) -> f64 {
        rad_s / self.rad_s_per_unit
    }
}

/// Odometry parameters.
#[derive(Clone, Copy, Debug, PartialEq, serde::Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct OdometryConfig {
    /// Wheel geometry.
    pub drive: DiffDrive,
    /// Encoder counts per wheel revolution (for [`Odometry::step_counts`]).
    pub counts_per_rev: f64,
    /// Weight g of the gyro in the yaw rate, in [0, 1] (0 = encoders only, as in the thesis).
    pub gyro_weight: f64,
    /// Rate at which the gyro bias is learnt while standing still (per step, in (0, 1]).
    pub gyro_bias_rate: f64,
    /// Wheel speeds below this (rad/s) count as standing still.
    pub still_rad_s: f64,
}

impl Default for OdometryConfig {
    fn default() -> Self {
        OdometryConfig {
            drive: DiffDrive::DOGMATIX,
            counts_per_rev: 4096.0,
            gyro_weight: 0.0,
            gyro_bias_rate: 0.01,
            still_rad_s: 1e-3,
        }
    }
}

impl OdometryConfig {
    /// Check the numbers.
    pub fn validate(&self) -> Result<(), String> {
        let d = &self.drive;
        if !(d.wheel_radius_m > 0.0 && d.wheel_radius_m.is_finite()) {
            return Err("drive.wheel_radius_m must be a finite number > 0".into());
        }
        if !(d.track_m > 0.0 && d.track_m.is_finite()) {
            return Err("drive.track_m must be a finite number > 0".into());
        }
        if !(self.counts_per_rev > 0.0 && self.counts_per_rev.is_finite()) {
            return Err("counts_per_rev must be a finite number > 0".into());
        }
        if !(0.0..=1.0).contains(&self.gyro_weight) {
            return Err("gyro_weight must be in [0, 1]".into());
        }
        if !(self.gyro_bias_rate > 0.0 && self.gyro_bias_rate <= 1.0) {
            return Err("gyro_bias_rate must be in (0, 1]".into());
        }
        Ok(())
    }
}

/// Why a step was refused (the pose is left as it was).
#[derive(Clone, Copy, Debug, PartialEq, thiserror::Error)]
pub enum OdometryError {
    /// dt must be > 0 and finite.
    #[error("time step {0} s is not > 0")]
    BadDt(f64),
    /// A reading was NaN or infinite.
    #[error("wheel or gyro reading is not finite")]
    NotFinite,
}

/// The velocities of one step.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct Twist {
    /// Forward speed u (m/s).
    pub u_mps: f64,
    /// Yaw rate ω used for integration (rad/s).
    pub omega_rad_s: f64,
}

/// The odometry integrator.
#[derive(Clone, Debug)]
pub struct Odometry {
    config: OdometryConfig,
    pose: Pose2,
    distance_m: f64,
    gyro_bias: f64,
    last_counts: Option<(i64, i64)>,
}

impl Odometry {
    /// Odometry starting at `pose`.
    pub fn new(config: OdometryConfig, pose: Pose2) -> Self {
        Odometry {
            config,
            pose,
            distance_m: 0.0,
            gyro_bias: 0.0,
            last_counts: None,
        }
    }

    /// The current pose of base_link in odom.
    pub fn pose(&self) -> Pose2 {
        self.pose
    }

    /// Path length driven (m, always increasing).
    pub fn distance_m(&self) -> f64 {
        self.distance_m
    }

    /// The learnt gyro bias (rad/s).
    pub fn gyro_bias(&self) -> f64 {
        self.gyro_bias
    }

    /// The parameters.
    pub fn config(&self) -> &OdometryConfig {
        &self.config
    }

    /// Integrate wheel speeds (rad/s) over `dt_s`, with an optional gyro yaw rate (rad/s).
    pub fn step_speeds(
        &mut self,
        left_rad_s: f64,
        right_rad_s: f64,
        gyro_rad_s: Option<f64>,
        dt_s: f64,
    ) -> Result<Twist, OdometryError> {
        if !(dt_s > 0.0 && dt_s.is_finite()) {
            return Err(OdometryError::BadDt(dt_s));
        }
        if !(left_rad_s.is_finite()
            && right_rad_s.is_finite()
            && gyro_rad_s.is_none_or(f64::is_finite))
        {
            return Err(OdometryError::NotFinite);
        }
        let (u, w_wheels) = self.config.drive.twist(left_rad_s, right_rad_s);
        let mut w = w_wheels;
        if let Some(g) = gyro_rad_s {
            let still = left_rad_s.abs() < self.config.still_rad_s
                && right_rad_s.abs() < self.config.still_rad_s;
            if still {
                self.gyro_bias += self.config.gyro_bias_rate * (g - self.gyro_bias);
            }
            let k = self.config.gyro_weight;
            w = (1.0 - k) * w_wheels + k * if still { 0.0 } else { g - self.gyro_bias };
        }
        self.integrate(u, w, dt_s);
        Ok(Twist {
            u_mps: u,
            omega_rad_s: w,
        })
    }

    /// Integrate absolute encoder counts (the first call only stores them).
    pub fn step_counts(
        &mut self,
        left: i64,
        right: i64,
        gyro_rad_s: Option<f64>,
        dt_s: f64,
    ) -> Result<Twist, OdometryError> {
        if !(dt_s > 0.0 && dt_s.is_finite()) {
            return Err(OdometryError::BadDt(dt_s));
        }
        let Some((l0, r0)) = self.last_counts.replace((left, right)) else {
            return Ok(Twist::default());
        };
        let k = std::f64::consts::TAU / self.config.counts_per_rev / dt_s;
        self.step_speeds(
            left.wrapping_sub(l0) as f64 * k,
            right.wrapping_sub(r0) as f64 * k,
            gyro_rad_s,
            dt_s,
        )
    }

    fn integrate(&mut self, u: f64, w: f64, dt: f64) {
        let p = &mut self.pose;
        let dth = w * dt;
        let ds = u * dt;
        // Exact arc for constant (u, ω); the series form near ω = 0 avoids 0/0.
        let (a, b) = if dth.abs() < 1e-6 {
            (1.0 - dth * dth / 6.0, dth / 2.0)
        } else {
            (dth.sin() / dth, (1.0 - dth.cos()) / dth)
        };
        let (s, c) = p.yaw.sin_cos();
        p.x += ds * (a * c - b * s);
        p.y += ds * (a * s + b * c);
        p.yaw = wrap_pi(p.yaw + dth);
        self.distance_m += ds.abs();
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    proptest! {
        #[test]
        fn wheels_and_twist_are_inverse(u in -2.0..2.0, w in -2.0..2.0) {
            let d = DiffDrive::DOGMATIX;
            let (l, r) = d.wheels(u, w);
            let (u2, w2) = d.twist(l, r);
            prop_assert!((u - u2).abs() < 1e-12 && (w - w2).abs() < 1e-12);
        }

        #[test]
        fn integration_is_independent_of_step_size(u in -1.0..1.0, w in -1.0..1.0, n in 1..50usize) {
            let d = DiffDrive::DOGMATIX;
            let (l, r) = d.wheels(u, w);
            let mut a = Odometry::new(OdometryConfig::default(), Pose2::IDENTITY);
            let mut b = Odometry::new(OdometryConfig::default(), Pose2::IDENTITY);
            a.step_speeds(l, r, None, 2.0).unwrap();
            for _ in 0..n { b.step_speeds(l, r, None, 2.0 / n as f64).unwrap(); }
            let (pa, pb) = (a.pose(), b.pose());
            prop_assert!((pa.x - pb.x).abs() < 1e-9 && (pa.y - pb.y).abs() < 1e-9);
            prop_assert!(rowpilot_core::angle_diff(pa.yaw, pb.yaw).abs() < 1e-9);
        }
    }

    #[test]
    fn a_full_circle_returns_home() {
        let d = DiffDrive::DOGMATIX;
        let (l, r) = d.wheels(0.5, 0.5);
        let mut o = Odometry::new(OdometryConfig::default(), Pose2::IDENTITY);
        for _ in 0..1000 {
            o.step_speeds(l, r, None, std::f64::consts::TAU / 0.5 / 1000.0)
                .unwrap();
        }
        let p = o.pose();
        assert!(p.x.abs() < 1e-9 && p.y.abs() < 1e-9 && p.yaw.abs() < 1e-9);
        assert!((o.distance_m() - std::f64::consts::TAU).abs() < 1e-9);
    }

    #[test]
    fn counts_give_the_same_pose_as_speeds() {
        let cfg = OdometryConfig::default();
        let mut o = Odometry::new(cfg, Pose2::IDENTITY);
        o.step_counts(1000, -5, None, 0.1).unwrap();
        // One wheel revolution on the right, none on the left, in 1 s.
        o.step_counts(1000, 4091, None, 1.0).unwrap();
        let mut s = Odometry::new(cfg, Pose2::IDENTITY);
        s.step_speeds(0.0, std::f64::consts::TAU, None, 1.0)
            .unwrap();
        assert!(
            (o.pose().x - s.pose().x).abs() < 1e-12 && (o.pose().yaw - s.pose().yaw).abs() < 1e-12
        );
    }

    #[test]
    fn gyro_fusion_learns_the_bias_and_resists_wheel_slip() {
        let cfg = OdometryConfig {
            gyro_weight: 1.0,
            gyro_bias_rate: 0.05,
            ..Default::default()
        };
        let mut o = Odometry::new(cfg, Pose2::IDENTITY);
        let bias = 0.02;
        for _ in 0..300 {
            o.step_speeds(0.0, 0.0, Some(bias), 0.01).unwrap();
        }
        assert!((o.gyro_bias() - bias).abs() < 1e-4);
        assert!(o.pose().yaw.abs() < 1e-12);
        // Turning on the spot at 0.5 rad/s but the left wheel slips: it reports 20 % more than it turns.
        let (l, r) = cfg.drive.wheels(0.0, 0.5);
        for _ in 0..100 {
            o.step_speeds(l * 1.2, r, Some(0.5 + bias), 0.01).unwrap();
        }
        assert!((o.pose().yaw - 0.5).abs() < 1e-3, "yaw {}", o.pose().yaw);
    }

    #[test]
    fn bad_input_leaves_the_pose_alone() {
        let mut o = Odometry::new(OdometryConfig::default(), Pose2::new(1.0, 2.0, 0.3));
        assert_eq!(
            o.step_speeds(1.0, 1.0, None, 0.0),
            Err(OdometryError::BadDt(0.0))
        );
        assert!(o.step_speeds(1.0, 1.0, None, -1.0).is_err());
        assert_eq!(
            o.step_speeds(f64::NAN, 1.0, None, 0.1),
            Err(OdometryError::NotFinite)
        );
        assert_eq!(
            o.step_speeds(1.0, 1.0, Some(f64::INFINITY), 0.1),
            Err(OdometryError::NotFinite)
        );
        assert_eq!(o.pose(), Pose2::new(1.0, 2.0, 0.3));
    }
}
