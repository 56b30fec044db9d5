//! The figure eight of the paper (57): x_d = r_e·sin(2ω_e t), y_d = r_e·(cos(ω_e t) − 1).

/// The reference h_d(t) and its velocity.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct FigureEight {
    /// r_e (m): 1 m in the paper's simulations, 0.6 m on the robot.
    pub radius_m: f64,
    /// ω_e (rad/s): 0.3.
    pub omega_rad_s: f64,
}

impl Default for FigureEight {
    fn default() -> Self {
        FigureEight {
            radius_m: 1.0,
            omega_rad_s: 0.3,
        }
    }
}

impl FigureEight {
    /// (x_d, y_d) at `t`.
    pub fn position(&self, t: f64) -> (f64, f64) {
        let (r, w) = (self.radius_m, self.omega_rad_s);
        (r * (2.0 * w * t).sin(), r * ((w * t).cos() - 1.0))
    }

    /// (ẋ_d, ẏ_d) at `t`.
    pub fn velocity(&self, t: f64) -> (f64, f64) {
        let (r, w) = (self.radius_m, self.omega_rad_s);
        (2.0 * r * w * (2.0 * w * t).cos(), -r * w * (w * t).sin())
    }

    /// One period 2π/ω_e (s).
    pub fn period_s(&self) -> f64 {
        std::f64::consts::TAU / self.omega_rad_s
    }
}
