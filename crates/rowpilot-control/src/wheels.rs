//! (u, ω) ↔ wheel speeds (thesis 4.5–4.6) with speed and acceleration limits.
//!
//! Limits keep the motion's shape: when a wheel would exceed its speed limit both wheels are scaled by the same
//! factor (the curvature ω/u is kept, the robot only slows down), and when the change asked for in one step
//! exceeds the acceleration limit the whole change vector is shortened (the path bends the way it was asked
//! to). Non-finite requests become a stop.

/// Wheel speed and acceleration limits.
#[derive(Clone, Copy, Debug, PartialEq, serde::Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct WheelLimits {
    /// Largest wheel speed (rad/s).
    pub max_rad_s: f64,
    /// Largest wheel acceleration (rad/s²).
    pub max_accel_rad_s2: f64,
}

impl Default for WheelLimits {
    fn default() -> Self {
        // Dogmatix: 1 m/s at the rim, 0.5 m/s² (thesis 4.3: the Roboteq loop ramps the motors).
        WheelLimits {
            max_rad_s: 3.7,
            max_accel_rad_s2: 1.85,
        }
    }
}

/// Wheel speeds (rad/s) for (u, ω) with the given geometry, (4.5)–(4.6).
pub fn wheels_from_twist(
    wheel_radius_m: f64,
    track_m: f64,
    u_mps: f64,
    omega_rad_s: f64,
) -> (f64, f64) {
    let h = 0.5 * track_m * omega_rad_s;
    ((u_mps - h) / wheel_radius_m, (u_mps + h) / wheel_radius_m)
}

/// (u, ω) for wheel speeds (rad/s), (4.2)–(4.3).
pub fn twist_from_wheels(
    wheel_radius_m: f64,
    track_m: f64,
    left_rad_s: f64,
    right_rad_s: f64,
) -> (f64, f64) {
    (
        0.5 * wheel_radius_m * (left_rad_s + right_rad_s),
        wheel_radius_m / track_m * (right_rad_s - left_rad_s),
    )
}

impl WheelLimits {
    /// The wheel speeds to command now, given the request and the previous command, `dt_s` after it.
    pub fn apply(&self, request: (f64, f64), previous: (f64, f64), dt_s: f64) -> (f64, f64) {
        if !(request.0.is_finite() && request.1.is_finite()) {
            return self.apply((0.0, 0.0), previous, dt_s);
        }
        let (mut l, mut r) = request;
        let m = l.abs().max(r.abs());
        if m > self.max_rad_s {
            let k = self.max_rad_s / m;
            l *= k;
            r *= k;
        }
        let (pl, pr) = if previous.0.is_finite() && previous.1.is_finite() {
            previous
        } else {
            (0.0, 0.0)
        };
        let (dl, dr) = (l - pl, r - pr);
        let dmax = dl.abs().max(dr.abs());
        let allowed = self.max_accel_rad_s2 * dt_s.max(0.0);
        if dmax > allowed {
            let k = allowed / dmax;
            (pl + dl * k, pr + dr * k)
        } else {
            (l, r)
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn limits_keep_curvature_and_bound_acceleration() {
        let lim = WheelLimits {
            max_rad_s: 2.0,
            max_accel_rad_s2: 1.0,
        };
        let (l, r) = lim.apply((4.0, 2.0), (2.0, 1.0), 1.0);
        assert!((l - 2.0).abs() < 1e-12 && (r - 1.0).abs() < 1e-12);
        let (l, r) = lim.apply((2.0, 1.0), (0.0, 0.0), 0.1);
        assert!((l - 0.1).abs() < 1e-12 && (r - 0.05).abs() < 1e-12);
        assert_eq!(lim.apply((f64::NAN, 1.0), (0.0, 0.0), 0.1), (0.0, 0.0));
        // A stop from speed is ramped, not a jump.
        let (l, _) = lim.apply((f64::NAN, 0.0), (1.0, 1.0), 0.1);
        assert!((l - 0.9).abs() < 1e-12);
        let (u, w) = twist_from_wheels(0.2698, 0.985, l, l);
        assert!(w.abs() < 1e-12 && u > 0.0);
        let (a, b) = wheels_from_twist(0.2698, 0.985, 0.5, 0.3);
        let (u2, w2) = twist_from_wheels(0.2698, 0.985, a, b);
        assert!((u2 - 0.5).abs() < 1e-12 && (w2 - 0.3).abs() < 1e-12);
    }
}
