//! The unicycle dynamic model of the paper, eq. (1) with its dynamic part written as in (9):
//!
//! ```text
//! ẋ = u cos ψ − a ω sin ψ        u̇ = (θ3/θ1) ω² − (θ4/θ1) u + u_ref/θ1
//! ẏ = u sin ψ + a ω cos ψ        ω̇ = −(θ5/θ2) u ω − (θ6/θ2) ω + ω_ref/θ2
//! ψ̇ = ω
//! ```
//!
//! (x, y) is the tracking point h, a metres ahead of the wheel axle. The inputs are velocity references to the
//! motor controller's PID loop (so θ4, θ6 ≈ 1). The uncertainties δ of (3) are taken as zero, as in the paper.
//! Integrated with classic Runge–Kutta 4 under a zero-order hold on the inputs.

/// θ1…θ6 of (1).
pub type Theta = [f64; 6];

/// Slow motor dynamics (time constants θ1/θ4 ≈ 0.8 s): the case where the kinematic controller is not enough.
pub const THETA_SLOW: Theta = [0.80, 0.90, 0.02, 1.05, 0.05, 1.10];
/// Fast motor dynamics (≈ 0.2 s), like the paper's runs with a higher acceleration limit (Fig. 8 (i), (j)).
pub const THETA_FAST: Theta = [0.20, 0.22, 0.01, 1.02, 0.02, 1.05];
/// The paper's initial estimate θ̂0 (Fig. 6).
pub const THETA_HAT0: Theta = [0.74, 1.00, 0.00, 1.22, 0.11, 0.79];

/// State [x, y, ψ, u, ω] of (1).
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct State {
    /// Tracking point x (m).
    pub x: f64,
    /// Tracking point y (m).
    pub y: f64,
    /// Heading ψ (rad).
    pub psi: f64,
    /// Forward speed u (m/s).
    pub u: f64,
    /// Yaw rate ω (rad/s).
    pub omega: f64,
}

/// The model with its parameters.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Unicycle {
    /// θ1…θ6.
    pub theta: Theta,
    /// Distance a from the axle to h (m).
    pub a: f64,
}

impl Unicycle {
    /// Time derivative of `s` for inputs (u_ref, ω_ref).
    pub fn derivative(&self, s: &State, u_ref: f64, w_ref: f64) -> State {
        let t = &self.theta;
        let (sn, cs) = s.psi.sin_cos();
        State {
            x: s.u * cs - self.a * s.omega * sn,
            y: s.u * sn + self.a * s.omega * cs,
            psi: s.omega,
            u: (t[2] / t[0]) * s.omega * s.omega - (t[3] / t[0]) * s.u + u_ref / t[0],
            omega: -(t[4] / t[1]) * s.u * s.omega - (t[5] / t[1]) * s.omega + w_ref / t[1],
        }
    }

    /// One RK4 step of length `dt` with the inputs held.
    pub fn step(&self, s: &State, u_ref: f64, w_ref: f64, dt: f64) -> State {
        let add = |a: &State, k: &State, h: f64| State {
            x: a.x + h * k.x,
            y: a.y + h * k.y,
            psi: a.psi + h * k.psi,
            u: a.u + h * k.u,
            omega: a.omega + h * k.omega,
        };
        let k1 = self.derivative(s, u_ref, w_ref);
        let k2 = self.derivative(&add(s, &k1, dt / 2.0), u_ref, w_ref);
        let k3 = self.derivative(&add(s, &k2, dt / 2.0), u_ref, w_ref);
        let k4 = self.derivative(&add(s, &k3, dt), u_ref, w_ref);
        State {
            x: s.x + dt / 6.0 * (k1.x + 2.0 * k2.x + 2.0 * k3.x + k4.x),
            y: s.y + dt / 6.0 * (k1.y + 2.0 * k2.y + 2.0 * k3.y + k4.y),
            psi: s.psi + dt / 6.0 * (k1.psi + 2.0 * k2.psi + 2.0 * k3.psi + k4.psi),
            u: s.u + dt / 6.0 * (k1.u + 2.0 * k2.u + 2.0 * k3.u + k4.u),
            omega: s.omega + dt / 6.0 * (k1.omega + 2.0 * k2.omega + 2.0 * k3.omega + k4.omega),
        }
    }
}
