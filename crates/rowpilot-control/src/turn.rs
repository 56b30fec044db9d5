//! The headland turn (thesis 5.6.2, eq. 5.9).
//!
//! ```text
//! ω_r = +|k_p(ψ_r − ψ)| turning left,  −|k_p(ψ_r − ψ)| turning right,   |ω_r| ≤ ω_max,   u_r = |d/2 · ω_r|
//! ```
//!
//! with ψ_r = ψ + 180° set when the turn starts. u_r = |d/2·ω_r| puts the instantaneous centre of rotation on
//! the inner wheel, which therefore stands still: the robot pivots on it and comes back into the neighbouring
//! bed one track width over, the pivot wheel in the same tractor track it left (Fig. 5.15).
//!
//! Differences from the thesis, all with the thesis's behaviour as the default:
//! * The remaining angle is counted from the yaw *turned so far* (unwrapped), not from ψ_r − ψ, so a turn
//!   through ±π is never confused by angle wrapping, and the turn ends exactly when 180° are done.
//! * A minimum |ω| (`omega_min_rad_s`) so the P-law's exponential tail ends in finite time, and a tolerance.
//! * `diameter_m`: the lateral shift of the turn. The default (None) is the track d (the thesis); a larger
//!   value turns on a semicircle of that diameter for beds wider than the robot, the inner wheel then creeping.
//!
//! Crop safety for an off-centre caster (Asterix, thesis 1.3) is a property of where the turn *starts*: during a
//! pivot on the inner wheel every contact moves on a circle around it, and the caster, starting behind the
//! axle, only moves away from the field (its x along the row never goes below its start). So a turn that starts
//! with the caster's footprint past the row end cannot touch the row; [`crate::end_of_row`] makes the exit that
//! long, and the tests check every contact against the rows over the whole manoeuvre.

use rowpilot_core::angle::angle_diff;

/// Which way to turn.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, serde::Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum TurnDirection {
    /// Counter-clockwise (ω > 0).
    Left,
    /// Clockwise (ω < 0).
    Right,
}

impl TurnDirection {
    /// +1 for left, −1 for right.
    pub fn sign(self) -> f64 {
        match self {
            TurnDirection::Left => 1.0,
            TurnDirection::Right => -1.0,
        }
    }

    /// The other direction.
    pub fn opposite(self) -> Self {
        match self {
            TurnDirection::Left => TurnDirection::Right,
            TurnDirection::Right => TurnDirection::Left,
        }
    }
}

/// Parameters of (5.9).
#[derive(Clone, Copy, Debug, PartialEq, serde::Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct TurnConfig {
    /// k_p (1/s).
    pub kp: f64,
    /// Saturation of |ω_r| (rad/s).
    pub omega_max_rad_s: f64,
    /// Smallest |ω_r| until the turn is done (rad/s).
    pub omega_min_rad_s: f64,
    /// The turn is done when less than this is left (rad).
    pub tolerance_rad: f64,
    /// Angle to turn (rad); π for a headland turn.
    pub angle_rad: f64,
    /// Lateral shift (m); `None` = the track d (the inner wheel stands still).
    pub diameter_m: Option<f64>,
}

impl Default for TurnConfig {
    fn default() -> Self {
        TurnConfig {
            kp: 1.0,
            omega_max_rad_s: 0.4,
            omega_min_rad_s: 0.05,
            tolerance_rad: 0.002,
            angle_rad: std::f64::consts::PI,
            diameter_m: None,
        }
    }
}

/// The command of one step of a turn.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct TurnCommand {
    /// u_r (m/s).
    pub u_mps: f64,
    /// ω_r (rad/s).
    pub omega_rad_s: f64,
    /// The turn is complete (the command is then zero).
    pub done: bool,
}

/// A turn in progress.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Turn {
    direction: TurnDirection,
    last_yaw: f64,
    turned: f64,
    target_yaw: f64,
}

impl Turn {
    /// Start a turn from heading `yaw` (rad).
    pub fn start(yaw: f64, direction: TurnDirection, config: &TurnConfig) -> Self {
        Turn {
            direction,
            last_yaw: yaw,
            turned: 0.0,
            target_yaw: rowpilot_core::wrap_pi(yaw + direction.sign() * config.angle_rad),
        }
    }

    /// ψ_r, the heading at the end of the turn.
    pub fn target_yaw(&self) -> f64 {
        self.target_yaw
    }

    /// The direction.
    pub fn direction(&self) -> TurnDirection {
        self.direction
    }

    /// Angle still to turn (rad, in the turn's direction).
    pub fn remaining(&self, config: &TurnConfig) -> f64 {
        config.angle_rad - self.direction.sign() * self.turned
    }

    /// (5.9) for the current heading `yaw` and the robot's track (m).
    pub fn step(&mut self, yaw: f64, track_m: f64, config: &TurnConfig) -> TurnCommand {
        if yaw.is_finite() {
            self.turned += angle_diff(yaw, self.last_yaw);
            self.last_yaw = yaw;
        } else {
            return TurnCommand {
                u_mps: 0.0,
                omega_rad_s: 0.0,
                done: false,
            };
        }
        let remaining = self.remaining(config);
        if remaining <= config.tolerance_rad {
            return TurnCommand {
                u_mps: 0.0,
                omega_rad_s: 0.0,
                done: true,
            };
        }
        let mag = (config.kp * remaining)
            .abs()
            .clamp(config.omega_min_rad_s, config.omega_max_rad_s);
        let omega = self.direction.sign() * mag;
        let diameter = config.diameter_m.unwrap_or(track_m);
        TurnCommand {
            u_mps: (0.5 * diameter * omega).abs(),
            omega_rad_s: omega,
            done: false,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn inner_wheel_stands_still_and_the_turn_ends_at_180_degrees() {
        let cfg = TurnConfig::default();
        let track = 0.985;
        let mut yaw = 3.0; // near +π so the turn crosses the wrap
        let mut t = Turn::start(yaw, TurnDirection::Left, &cfg);
        let dt = 0.01;
        let mut steps = 0;
        loop {
            let c = t.step(yaw, track, &cfg);
            if c.done {
                break;
            }
            let (l, _r) = crate::wheels::wheels_from_twist(0.2698, track, c.u_mps, c.omega_rad_s);
            assert!(l.abs() < 1e-12, "inner (left) wheel moves: {l}");
            yaw = rowpilot_core::wrap_pi(yaw + c.omega_rad_s * dt);
            steps += 1;
            assert!(steps < 10_000);
        }
        assert!(angle_diff(yaw, 3.0 + std::f64::consts::PI).abs() < 0.01);
        assert!(t.step(f64::NAN, track, &cfg).omega_rad_s == 0.0);
    }
}
