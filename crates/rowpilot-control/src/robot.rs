//! The robots' ground-contact geometry, as far as the controllers need it (thesis 1.3, 3, 4.4).
//!
//! Both robots are differentially driven with a rear caster. Dogmatix (4.4: r = 0.2698 m, d = 0.985 m) has the
//! caster on the centre line, so in a field it rides on the middle row by design (thesis 7); Asterix has the
//! width of a tractor so its wheels run in the tractor tracks, and its caster is mounted off-centre so that it
//! runs in a wheel track too (1.3). Numbers the thesis does not give (caster position, Asterix's size) are
//! estimates from its photographs, and the simulator's URDF files use the same values.
//!
//! Coordinates are base_link: x forward from the wheel axle centre, y to the left (m).

use nalgebra::Point2;
use rowpilot_core::Pose2;

/// A ground contact: a point of base_link and the radius of the disc it can touch (m).
#[derive(Clone, Copy, Debug, PartialEq, serde::Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Contact {
    /// x in base_link (m).
    pub x_m: f64,
    /// y in base_link (m).
    pub y_m: f64,
    /// Radius of the footprint disc around the point (m): half the tyre width, or for a caster the trail plus
    /// half its width, since it may swivel to any side.
    pub radius_m: f64,
}

/// Ground-contact geometry of a differential-drive robot with one caster.
#[derive(Clone, Copy, Debug, PartialEq, serde::Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RobotGeometry {
    /// Drive wheel radius r (m).
    pub wheel_radius_m: f64,
    /// Track d between the drive wheels' contact lines (m).
    pub track_m: f64,
    /// Drive tyre width (m).
    pub wheel_width_m: f64,
    /// The caster's swivel axis and footprint.
    pub caster: Contact,
    /// Overall length of the robot, front to back (m) (d_a of eq. 5.7).
    pub length_m: f64,
}

impl RobotGeometry {
    /// Dogmatix: thesis 4.4 wheels, centred rear caster.
    pub const DOGMATIX: RobotGeometry = RobotGeometry {
        wheel_radius_m: 0.2698,
        track_m: 0.985,
        wheel_width_m: 0.12,
        caster: Contact {
            x_m: -0.55,
            y_m: 0.0,
            radius_m: 0.09,
        },
        length_m: 1.0,
    };

    /// Asterix: tractor track (1.5 m), caster behind the left wheel, in its track.
    pub const ASTERIX: RobotGeometry = RobotGeometry {
        wheel_radius_m: 0.30,
        track_m: 1.5,
        wheel_width_m: 0.15,
        caster: Contact {
            x_m: -0.90,
            y_m: 0.75,
            radius_m: 0.10,
        },
        length_m: 1.4,
    };

    /// The three ground contacts (left wheel, right wheel, caster) in base_link.
    pub fn contacts(&self) -> [Contact; 3] {
        let h = 0.5 * self.track_m;
        let w = 0.5 * self.wheel_width_m;
        [
            Contact {
                x_m: 0.0,
                y_m: h,
                radius_m: w,
            },
            Contact {
                x_m: 0.0,
                y_m: -h,
                radius_m: w,
            },
            self.caster,
        ]
    }

    /// The contacts' centres in the world for a robot at `pose`, with their radii.
    pub fn contacts_at(&self, pose: &Pose2) -> [(Point2<f64>, f64); 3] {
        self.contacts()
            .map(|c| (pose.transform_point(Point2::new(c.x_m, c.y_m)), c.radius_m))
    }

    /// How far behind the axle the rearmost ground contact reaches (m, ≥ 0).
    pub fn rear_reach_m(&self) -> f64 {
        self.contacts()
            .iter()
            .map(|c| -(c.x_m - c.radius_m))
            .fold(0.0, f64::max)
    }

    /// Check the numbers.
    pub fn validate(&self) -> Result<(), String> {
        let pos = [
            self.wheel_radius_m,
            self.track_m,
            self.wheel_width_m,
            self.length_m,
            self.caster.radius_m,
        ];
        if pos.iter().any(|v| !(v.is_finite() && *v > 0.0)) {
            return Err(
                "wheel_radius_m, track_m, wheel_width_m, length_m, caster.radius_m must be > 0"
                    .into(),
            );
        }
        if !(self.caster.x_m.is_finite() && self.caster.y_m.is_finite()) {
            return Err("caster.x_m and caster.y_m must be finite".into());
        }
        Ok(())
    }
}
