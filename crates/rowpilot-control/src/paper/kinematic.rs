//! The inverse-kinematics trajectory tracker (7)–(8):
//!
//! ```text
//! [u_c; ω_c] = A⁻¹ [ẋ_d + l_x tanh(k_x x̃ / l_x);  ẏ_d + l_y tanh(k_y ỹ / l_y)],
//! A⁻¹ = [cos ψ, sin ψ; −sin ψ / a, cos ψ / a]
//! ```
//!
//! with h̃ = h_d − h. The tanh terms saturate the correction at l_x, l_y (m/s).

/// Gains of (8).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct KinematicTracker {
    /// k_x, k_y (1/s).
    pub k: [f64; 2],
    /// l_x, l_y (m/s).
    pub l: [f64; 2],
    /// Distance a from the axle to h (m).
    pub a: f64,
}

impl Default for KinematicTracker {
    fn default() -> Self {
        KinematicTracker {
            k: [1.0, 1.0],
            l: [0.5, 0.5],
            a: 0.10,
        }
    }
}

impl KinematicTracker {
    /// (u_c, ω_c) for the robot at h = (x, y) with heading ψ and the reference position and velocity.
    pub fn command(
        &self,
        h: (f64, f64),
        psi: f64,
        hd: (f64, f64),
        hd_dot: (f64, f64),
    ) -> (f64, f64) {
        let (ex, ey) = (hd.0 - h.0, hd.1 - h.1);
        let vx = hd_dot.0 + self.l[0] * (self.k[0] / self.l[0] * ex).tanh();
        let vy = hd_dot.1 + self.l[1] * (self.k[1] / self.l[1] * ey).tanh();
        let (s, c) = psi.sin_cos();
        (c * vx + s * vy, (-s * vx + c * vy) / self.a)
    }
}
