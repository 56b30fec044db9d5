//! Row-following controllers (thesis 3.2).
//!
//! * [`RowController`], the thesis's controller (3.11): ω_r = k1·u·(−k2·tanh(k3·d) − sin θ), defaults
//!   k1 = 2.0, k2 = 0.26, k3 = 5.0 (6.1). Far from the row tanh ≈ ±1, so the approach angle settles at
//!   θ = ∓asin(k2) ≈ 15° (3.9): the rear caster cannot swing across the crop. V = (k1·k2/k3)·log cosh(k3·d)
//!   + 1 − cos θ (3.12) has V̇ = −k1·u·sin²θ ≤ 0 (3.13); [`RowController::lyapunov`] evaluates it.
//! * [`MorroController`], the law (3.3) the thesis compares with: ω_r = −k1·u·d·sin θ/θ − k2·|u|·θ.
//!
//! Both take d and θ from [`crate::line_error`](fn@crate::line_error) and return ω_r (rad/s); non-finite input gives 0.

use rowpilot_core::{Line2, Pose2};

/// Gains of (3.11).
#[derive(Clone, Copy, Debug, PartialEq, serde::Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct RowController {
    /// k1: overall gain (1/m).
    pub k1: f64,
    /// k2 = sin of the largest approach angle.
    pub k2: f64,
    /// k3: how sharply the distance saturates (1/m).
    pub k3: f64,
    /// Saturation of |ω_r| (rad/s); the thesis has none (infinite).
    pub omega_max_rad_s: f64,
}

impl Default for RowController {
    fn default() -> Self {
        RowController {
            k1: 2.0,
            k2: 0.26,
            k3: 5.0,
            omega_max_rad_s: f64::INFINITY,
        }
    }
}

impl RowController {
    /// ω_r of (3.11) for distance `d_m`, angle `theta_rad` and forward speed `u_mps`.
    pub fn omega(&self, d_m: f64, theta_rad: f64, u_mps: f64) -> f64 {
        let w = self.k1 * u_mps * (-self.k2 * (self.k3 * d_m).tanh() - theta_rad.sin());
        if w.is_finite() {
            w.clamp(-self.omega_max_rad_s, self.omega_max_rad_s)
        } else {
            0.0
        }
    }

    /// The Lyapunov function (3.12).
    pub fn lyapunov(&self, d_m: f64, theta_rad: f64) -> f64 {
        // log cosh without overflow: |x| + log(1 + e^{−2|x|}) − log 2.
        let x = (self.k3 * d_m).abs();
        let logcosh = x + (-2.0 * x).exp().ln_1p() - std::f64::consts::LN_2;
        self.k1 * self.k2 / self.k3 * logcosh + 1.0 - theta_rad.cos()
    }

    /// The approach angle far from the row, asin(k2) (3.9).
    pub fn approach_angle(&self) -> f64 {
        self.k2.clamp(-1.0, 1.0).asin()
    }

    /// Check the gains.
    pub fn validate(&self) -> Result<(), String> {
        if !(self.k1 > 0.0 && self.k3 > 0.0 && self.k1.is_finite() && self.k3.is_finite()) {
            return Err("k1 and k3 must be finite numbers > 0".into());
        }
        if !(self.k2 > 0.0 && self.k2 < 1.0) {
            return Err("k2 must be in (0, 1): it is the sine of the approach angle".into());
        }
        if self.omega_max_rad_s.is_nan() || self.omega_max_rad_s <= 0.0 {
            return Err("omega_max_rad_s must be > 0".into());
        }
        Ok(())
    }
}

/// The controller (3.3) of Morro et al., for comparison.
#[derive(Clone, Copy, Debug, PartialEq, serde::Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct MorroController {
    /// k1 (1/m²).
    pub k1: f64,
    /// k2 (1/m).
    pub k2: f64,
}

impl Default for MorroController {
    fn default() -> Self {
        MorroController { k1: 2.0, k2: 2.0 }
    }
}

impl MorroController {
    /// ω_r of (3.3); sin θ/θ is evaluated by its series near 0 (the thesis's 0/0 concern, 3.6).
    pub fn omega(&self, d_m: f64, theta_rad: f64, u_mps: f64) -> f64 {
        let sinc = if theta_rad.abs() < 1e-4 {
            1.0 - theta_rad * theta_rad / 6.0
        } else {
            theta_rad.sin() / theta_rad
        };
        let w = -self.k1 * u_mps * d_m * sinc - self.k2 * u_mps.abs() * theta_rad;
        if w.is_finite() { w } else { 0.0 }
    }
}

/// The row controller (3.11) on the kinematic model (3.1) with ω = ω_r (the thesis's 6.1 assumption): from
/// `start` towards `row` at forward speed `u` for `seconds`, integrated by exact arcs every `dt`; returns
/// (pose, d, θ) at every step. Used by the Fig. 6.1/6.2 tests and `rowpilot experiment 6.1`.
pub fn simulate_kinematic(
    controller: &RowController,
    start: Pose2,
    row: &Line2,
    u: f64,
    seconds: f64,
    dt: f64,
) -> Vec<(Pose2, f64, f64)> {
    let mut p = start;
    let mut out = vec![];
    for _ in 0..(seconds / dt) as usize {
        let Some((d, t)) = crate::line_error(row, &p) else {
            break;
        };
        out.push((p, d, t));
        let dth = controller.omega(d, t, u) * dt;
        let (a, b) = if dth.abs() < 1e-9 {
            (1.0, 0.0)
        } else {
            (dth.sin() / dth, (1.0 - dth.cos()) / dth)
        };
        let (s, co) = p.yaw.sin_cos();
        p = Pose2::new(
            p.x + u * dt * (a * co - b * s),
            p.y + u * dt * (a * s + b * co),
            p.yaw + dth,
        );
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn defaults_are_the_thesis_gains() {
        let c = RowController::default();
        assert_eq!((c.k1, c.k2, c.k3), (2.0, 0.26, 5.0));
        assert!((c.approach_angle().to_degrees() - 15.07).abs() < 0.01);
        assert_eq!(c.omega(f64::NAN, 0.0, 1.0), 0.0);
        assert_eq!(c.lyapunov(0.0, 0.0), 0.0);
        assert!(c.lyapunov(1e6, 0.0).is_finite());
        assert!(MorroController::default().omega(0.1, 0.0, 1.0).is_finite());
    }
}
