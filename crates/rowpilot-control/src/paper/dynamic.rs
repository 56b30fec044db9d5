//! The inverse-dynamics controller (12)–(15), motivated by writing (9) as ν_ref = D ν̇ + E θ (11), (16):
//!
//! ```text
//! ν_ref = D̂ σ + E θ̂,   σ = ν̇_c + K (ν_c − ν),   D̂ = diag(θ̂1, θ̂2),
//! E = [0 0 −ω² u 0 0; 0 0 0 0 uω ω]
//! ```
//!
//! ν_c = (u_c, ω_c) comes from the kinematic tracker; ν̇_c is its finite difference over the control step.
//! With θ̂ = θ the velocity error obeys ν̃̇ = −K ν̃ (22).

use super::model::Theta;

/// Gains of (13).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct DynamicController {
    /// k1, k2 of K (1/s).
    pub k: [f64; 2],
    last_nu_c: Option<[f64; 2]>,
}

impl Default for DynamicController {
    fn default() -> Self {
        DynamicController::new([4.0, 4.0])
    }
}

impl DynamicController {
    /// With gains K = diag(k1, k2).
    pub fn new(k: [f64; 2]) -> Self {
        DynamicController { k, last_nu_c: None }
    }

    /// ν_ref for the kinematic command `nu_c`, the measured ν = (u, ω), estimates θ̂ and the step `dt`.
    pub fn command(&mut self, nu_c: [f64; 2], nu: [f64; 2], theta: &Theta, dt: f64) -> [f64; 2] {
        let dnu_c = match self.last_nu_c {
            Some(p) if dt > 0.0 => [(nu_c[0] - p[0]) / dt, (nu_c[1] - p[1]) / dt],
            _ => [0.0, 0.0],
        };
        self.last_nu_c = Some(nu_c);
        let s1 = dnu_c[0] + self.k[0] * (nu_c[0] - nu[0]);
        let s2 = dnu_c[1] + self.k[1] * (nu_c[1] - nu[1]);
        let (u, w) = (nu[0], nu[1]);
        [
            theta[0] * s1 - theta[2] * w * w + theta[3] * u,
            theta[1] * s2 + theta[4] * u * w + theta[5] * w,
        ]
    }
}
