//! On-line parameter estimation by the normalised gradient method (25)–(34).
//!
//! The dynamics are linear in θ: ν_ref = φᵀθ with φᵀ = [u̇ 0 −ω² u 0 0; 0 ω̇ 0 0 uω ω] (25). Filtering both sides
//! with 1/Λ(s), Λ(s) = s + λ (26), removes the derivatives: s·u/Λ = u − λ·u/Λ. Then z = ν_ref/Λ, Φᵀ = φᵀ/Λ
//! (27), the normalised error ε = (I + ΦᵀΦ)⁻¹(z − Φᵀθ̂) (29), (31), and θ̂̇ = ΓΦε (34). Each first-order filter
//! is integrated exactly over the step (zero-order hold). θ̂1 and θ̂2 are kept above a small floor, a standard
//! projection, so D̂ stays positive definite.

use super::model::Theta;

/// The estimator and its filter states.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct GradientEstimator {
    /// Current estimate θ̂.
    pub theta: Theta,
    /// Diagonal of Γ.
    pub gamma: [f64; 6],
    /// λ of Λ(s) = s + λ (1/s).
    pub lambda: f64,
    /// Floor of θ̂1, θ̂2.
    pub floor: f64,
    // Filtered signals: u_ref, ω_ref, u, ω, ω², uω.
    f: [f64; 6],
}

impl GradientEstimator {
    /// Start from θ̂0 with Γ = diag(gamma) and Λ(s) = s + 1.
    pub fn new(theta0: Theta, gamma: [f64; 6]) -> Self {
        GradientEstimator { theta: theta0, gamma, lambda: 1.0, floor: 0.05, f: [0.0; 6] }
    }

    /// Fold in one step: the inputs ν_ref applied and the measured (u, ω) at its start, step `dt`.
    pub fn update(&mut self, nu_ref: [f64; 2], u: f64, w: f64, dt: f64) {
        if !(dt > 0.0) || !(nu_ref[0].is_finite() && nu_ref[1].is_finite() && u.is_finite() && w.is_finite()) {
            return;
        }
        let l = self.lambda;
        let decay = (-l * dt).exp();
        let gain = (1.0 - decay) / l;
        let raw = [nu_ref[0], nu_ref[1], u, w, w * w, u * w];
        for (f, x) in self.f.iter_mut().zip(raw) {
            *f = decay * *f + gain * x;
        }
        let [zu, zw, fu, fw, fw2, fuw] = self.f;
        // Columns of Φ (6×2): Φᵀ row 1 and row 2.
        let r1 = [u - l * fu, 0.0, -fw2, fu, 0.0, 0.0];
        let r2 = [0.0, w - l * fw, 0.0, 0.0, fuw, fw];
        let th = &self.theta;
        let dot = |r: &[f64; 6]| r.iter().zip(th).map(|(a, b)| a * b).sum::<f64>();
        let e = [zu - dot(&r1), zw - dot(&r2)];
        // M = I + ΦᵀΦ (2×2), ε = M⁻¹ e.
        let n11 = 1.0 + r1.iter().map(|a| a * a).sum::<f64>();
        let n22 = 1.0 + r2.iter().map(|a| a * a).sum::<f64>();
        let n12 = r1.iter().zip(&r2).map(|(a, b)| a * b).sum::<f64>();
        let det = n11 * n22 - n12 * n12;
        let eps = [(n22 * e[0] - n12 * e[1]) / det, (n11 * e[1] - n12 * e[0]) / det];
        for i in 0..6 {
            self.theta[i] += dt * self.gamma[i] * (r1[i] * eps[0] + r2[i] * eps[1]);
        }
        self.theta[0] = self.theta[0].max(self.floor);
        self.theta[1] = self.theta[1].max(self.floor);
    }
}
