//! End of row (thesis 5.6.1): the row has ended when the robot has driven d_r without a valid row update,
//!
//! ```text
//! d_r = d_a + d_b + d_c + d_d      (5.7)        s_r = d_r / u      (5.8)
//! ```
//!
//! with d_a the robot's length, d_b the distance from the wheel axle to the lowest image row on the ground,
//! d_c the minimum line length of the detector and d_d a margin. The last update comes when the visible part of
//! the row gets shorter than d_c, i.e. with the row's end d_b + d_c ahead of the axle; after d_r more the axle is
//! d_a + d_d past the end, so the whole robot has left the row. Distance, not time, is counted, so a robot
//! that slows down does not turn early; gaps in a row shorter than d_r do not end it.
//!
//! For a robot whose rear contact reaches further behind the axle than its length (it cannot, but configs can
//! say so), [`EndOfRowConfig::for_robot`] takes the larger of the two as d_a: the crop-safe exit.

use crate::robot::RobotGeometry;

/// The lengths of (5.7) (m).
#[derive(Clone, Copy, Debug, PartialEq, serde::Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct EndOfRowConfig {
    /// d_a: length of the robot (m).
    pub robot_length_m: f64,
    /// d_b: wheel axle to the lowest image row on the ground (m).
    pub axle_to_image_m: f64,
    /// d_c: minimum line length of the detector (m).
    pub min_line_length_m: f64,
    /// d_d: margin (m).
    pub margin_m: f64,
}

impl Default for EndOfRowConfig {
    fn default() -> Self {
        EndOfRowConfig::for_robot(&RobotGeometry::DOGMATIX, 0.6, 0.3, 0.2)
    }
}

impl EndOfRowConfig {
    /// (5.7) for `robot` with the camera's d_b, the detector's d_c and a margin d_d.
    pub fn for_robot(
        robot: &RobotGeometry,
        axle_to_image_m: f64,
        min_line_length_m: f64,
        margin_m: f64,
    ) -> Self {
        EndOfRowConfig {
            robot_length_m: robot.length_m.max(robot.rear_reach_m()),
            axle_to_image_m,
            min_line_length_m,
            margin_m,
        }
    }

    /// d_r (5.7).
    pub fn distance_m(&self) -> f64 {
        self.robot_length_m + self.axle_to_image_m + self.min_line_length_m + self.margin_m
    }

    /// s_r = d_r / u (5.8), for reference.
    pub fn seconds(&self, u_mps: f64) -> f64 {
        self.distance_m() / u_mps.abs().max(1e-9)
    }
}

/// Counts the distance since the last valid row update.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct EndOfRow {
    since_update_m: f64,
}

impl EndOfRow {
    /// Forget (a new row starts now).
    pub fn reset(&mut self) {
        self.since_update_m = 0.0;
    }

    /// Add `ds_m` driven; `updated` if a valid row update came in this step. Returns true at the end of the row.
    pub fn step(&mut self, config: &EndOfRowConfig, ds_m: f64, updated: bool) -> bool {
        if updated {
            self.since_update_m = 0.0;
        } else if ds_m.is_finite() {
            self.since_update_m += ds_m.abs();
        }
        self.since_update_m > config.distance_m()
    }

    /// Distance since the last update (m).
    pub fn since_update_m(&self) -> f64 {
        self.since_update_m
    }
}
