//! # rowpilot-core
//!
//! The vocabulary every rowpilot crate shares, with no I/O and no dependency on IPC, physics or recording:
//!
//! * [`time`]: [`Stamp`] (monotonic nanoseconds, comparable across processes on one machine) and the [`Clock`]
//!   trait with a [`SystemClock`] and a settable [`SimClock`] for lock-step simulation.
//! * [`frames`]: the REP-105 frames `map`, `odom`, `base_link`, `camera_link`, `camera_optical` (thesis 5.2).
//! * [`geometry`]: 2-D poses on nalgebra ([`Pose2`]), 3-D poses ([`Pose3`]), undirected lines ([`Line2`]).
//! * [`angle`]: wrapping and differences of angles, including the π-ambiguity of undirected rows.
//! * [`tf`]: a fixed-capacity transform buffer that interpolates the pose of `base_link` in `odom` at an image's
//!   timestamp, as the thesis does with ROS tf (the image is taken before the odometry catches up).
//!
//! Units are SI throughout (metres, radians, seconds, m/s, rad/s) and axes follow REP-103: x forward, y left,
//! z up; yaw is counter-clockwise about z.

pub mod angle;
pub mod frames;
pub mod geometry;
pub mod tf;
pub mod time;

pub use angle::{angle_diff, wrap_pi, wrap_two_pi, wrap_undirected};
pub use frames::Frame;
pub use geometry::{Line2, Pose2, Pose3};
pub use tf::{LookupError, TransformBuffer};
pub use time::{Clock, SimClock, Stamp, SystemClock};
