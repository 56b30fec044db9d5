//! The direct model reference adaptive controller (37)–(56), Table I.
//!
//! Each channel (u and ω) is treated as a first-order plant ẏ = a·y + b·r (37) that should follow the reference
//! model ẏ_m = −a_m·y_m + b_m·y_c (38). The control law r = −k(t)·y + l(t)·y_c (43) adapts its gains directly:
//!
//! ```text
//! k̇ = γ1·e·y·sgn(b) − α·k,   l̇ = −γ2·e·y_c·sgn(b) − β·l,   e = y − y_m      (53) with the leakage of (56)
//! ```
//!
//! V = e²/2 + |b|/(2γ1)·k̃² + |b|/(2γ2)·l̃² gives V̇ = −a_m·e² ≤ 0 (54) without leakage, so e → 0.
//! sgn(b) = +1 for both channels (1/θ1, 1/θ2 > 0). Integrated with forward Euler at the control step.

/// One adaptive channel.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct MracChannel {
    /// Reference model pole a_m (1/s).
    pub a_m: f64,
    /// Reference model gain b_m (1/s); b_m = a_m for unit DC gain.
    pub b_m: f64,
    /// Adaptation gains γ1, γ2.
    pub gamma: [f64; 2],
    /// Leakage α, β of (56).
    pub leakage: [f64; 2],
    /// Current gains k(t), l(t).
    pub k: f64,
    /// l(t).
    pub l: f64,
    /// Reference model output y_m.
    pub y_m: f64,
}

impl MracChannel {
    /// A channel with the paper's initial gains 0.5 (Fig. 5).
    pub fn new(a_m: f64, gamma: [f64; 2]) -> Self {
        MracChannel {
            a_m,
            b_m: a_m,
            gamma,
            leakage: [1e-4, 1e-4],
            k: 0.5,
            l: 0.5,
            y_m: 0.0,
        }
    }

    /// The control r for measured `y` and the command `y_c`, then advance the model and the gains by `dt`.
    pub fn step(&mut self, y: f64, y_c: f64, dt: f64) -> f64 {
        let r = -self.k * y + self.l * y_c;
        let e = y - self.y_m;
        self.k += dt * (self.gamma[0] * e * y - self.leakage[0] * self.k);
        self.l += dt * (-self.gamma[1] * e * y_c - self.leakage[1] * self.l);
        self.y_m += dt * (-self.a_m * self.y_m + self.b_m * y_c);
        r
    }

    /// The model-following error e = y − y_m.
    pub fn error(&self, y: f64) -> f64 {
        y - self.y_m
    }
}

/// The MRAC for (u, ω).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Mrac {
    /// The u channel.
    pub u: MracChannel,
    /// The ω channel.
    pub omega: MracChannel,
}

impl Default for Mrac {
    fn default() -> Self {
        Mrac {
            u: MracChannel::new(5.0, [30.0, 30.0]),
            omega: MracChannel::new(5.0, [30.0, 30.0]),
        }
    }
}

impl Mrac {
    /// (u_ref, ω_ref) for measured ν and the kinematic command ν_c.
    pub fn command(&mut self, nu: [f64; 2], nu_c: [f64; 2], dt: f64) -> [f64; 2] {
        [
            self.u.step(nu[0], nu_c[0], dt),
            self.omega.step(nu[1], nu_c[1], dt),
        ]
    }
}
