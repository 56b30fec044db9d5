//! On-line parameter estimation by the normalised gradient method (25)–(34).
//!
//! The dynamics are linear in θ: ν_ref = φᵀθ with φᵀ = [u̇ 0 −ω² u 0 0; 0 ω̇ 0 0 uω ω] (25). Filtering both sides
//! with 1/Λ(s), Λ(s) = s + λ (26), removes the derivatives: s·u/Λ = u − λ·u/Λ. Then z = ν_ref/Λ, Φᵀ = φᵀ/Λ
//! (27), the normalised error ε = (I + ΦᵀΦ)⁻¹(z − Φᵀθ̂) (29), (31), and θ̂̇ = ΓΦε (34). Each first-order filter
//! is integrated over the step exactly for the held inputs ν_ref and with the trapezoid for the measured u, ω
//! (which vary within a step; taking only their start value biases the small θ3, θ5 at 10 ms steps). θ̂1 and θ̂2 are kept above a small floor, a standard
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
        GradientEstimator {
            theta: theta0,
            gamma,
            lambda: 1.0,
            floor: 0.05,
            f: [0.0; 6],
        }
    }

    /// Fold in one step of length `dt`: the inputs ν_ref held over it and the measured ν = (u, ω) at its start
    /// and its end.
    pub fn update(&mut self, nu_ref: [f64; 2], nu_start: [f64; 2], nu_end: [f64; 2], dt: f64) {
        let all = [
            nu_ref[0],
            nu_ref[1],
            nu_start[0],
            nu_start[1],
            nu_end[0],
            nu_end[1],
        ];
        if dt.is_nan() || dt <= 0.0 || !all.iter().all(|v| v.is_finite()) {
            return;
        }
        let l = self.lambda;
        let decay = (-l * dt).exp();
        let gain = (1.0 - decay) / l;
        let sig = |n: [f64; 2]| [n[0], n[1], n[1] * n[1], n[0] * n[1]];
        let (a, b) = (sig(nu_start), sig(nu_end));
        let raw = [
            nu_ref[0],
            nu_ref[1],
            0.5 * (a[0] + b[0]),
            0.5 * (a[1] + b[1]),
            0.5 * (a[2] + b[2]),
            0.5 * (a[3] + b[3]),
        ];
        for (f, x) in self.f.iter_mut().zip(raw) {
            *f = decay * *f + gain * x;
        }
        let (u, w) = (nu_end[0], nu_end[1]);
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
        let eps = [
            (n22 * e[0] - n12 * e[1]) / det,
            (n11 * e[1] - n12 * e[0]) / det,
        ];
        for i in 0..6 {
            self.theta[i] += dt * self.gamma[i] * (r1[i] * eps[0] + r2[i] * eps[1]);
        }
        self.theta[0] = self.theta[0].max(self.floor);
        self.theta[1] = self.theta[1].max(self.floor);
    }
}
