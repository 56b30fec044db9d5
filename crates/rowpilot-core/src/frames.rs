//! Coordinate frames after REP-105, as in thesis 5.2.
//!
//! * `map`: world-fixed, does not drift (GPS-corrected when available).
//! * `odom`: world-fixed, continuous, may drift (wheel odometry, IMU). Rows are tracked here (thesis 5.7.1).
//! * `base_link`: on the robot, origin in the middle of the wheel axle, x forward, z up (thesis 5.2).
//! * `camera_link`: the camera body, x forward along the optical axis, z up (REP-103 body convention).
//! * `camera_optical`: the optical frame, z forward, x right, y down (image convention).
//!
//! On the wire a frame is a `u32` code ([`Frame::code`]); an unknown code is an error, never undefined behaviour.

/// A named coordinate frame.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, PartialOrd, Ord)]
#[repr(u32)]
pub enum Frame {
    /// World-fixed, non-drifting.
    Map = 1,
    /// World-fixed, continuous, drifting.
    Odom = 2,
    /// Robot body, centre of the wheel axle.
    BaseLink = 3,
    /// Camera body (x forward).
    CameraLink = 4,
    /// Camera optical frame (z forward, x right, y down).
    CameraOptical = 5,
}

impl Frame {
    /// Every frame, parents before children.
    pub const ALL: [Frame; 5] = [
        Frame::Map,
        Frame::Odom,
        Frame::BaseLink,
        Frame::CameraLink,
        Frame::CameraOptical,
    ];

    /// The REP-105 name (`frame_id`).
    pub const fn name(self) -> &'static str {
        match self {
            Frame::Map => "map",
            Frame::Odom => "odom",
            Frame::BaseLink => "base_link",
            Frame::CameraLink => "camera_link",
            Frame::CameraOptical => "camera_optical",
        }
    }

    /// The parent frame in the tree `map → odom → base_link → camera_link → camera_optical`.
    pub const fn parent(self) -> Option<Frame> {
        match self {
            Frame::Map => None,
            Frame::Odom => Some(Frame::Map),
            Frame::BaseLink => Some(Frame::Odom),
            Frame::CameraLink => Some(Frame::BaseLink),
            Frame::CameraOptical => Some(Frame::CameraLink),
        }
    }

    /// The wire code.
    pub const fn code(self) -> u32 {
        self as u32
    }

    /// The frame for a wire code, `None` for an unknown code.
    pub const fn from_code(code: u32) -> Option<Frame> {
        match code {
            1 => Some(Frame::Map),
            2 => Some(Frame::Odom),
            3 => Some(Frame::BaseLink),
            4 => Some(Frame::CameraLink),
            5 => Some(Frame::CameraOptical),
            _ => None,
        }
    }

    /// The frame for a `frame_id` name.
    pub fn from_name(name: &str) -> Option<Frame> {
        Frame::ALL.into_iter().find(|f| f.name() == name)
    }
}

impl std::fmt::Display for Frame {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(self.name())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn codes_and_names_round_trip() {
        for f in Frame::ALL {
            assert_eq!(Frame::from_code(f.code()), Some(f));
            assert_eq!(Frame::from_name(f.name()), Some(f));
        }
        assert_eq!(Frame::from_code(0), None);
        assert_eq!(Frame::from_code(99), None);
        assert_eq!(Frame::from_name("world"), None);
    }

    #[test]
    fn tree_is_rooted_at_map() {
        for f in Frame::ALL {
            let mut cur = f;
            let mut hops = 0;
            while let Some(p) = cur.parent() {
                cur = p;
                hops += 1;
                assert!(hops < 10);
            }
            assert_eq!(cur, Frame::Map);
        }
    }
}
