//! # rowpilot-estimation: where the row is and where the robot is
//!
//! Pure and deterministic (depends on rowpilot-core only; no I/O; fixed-size state, no allocation per step).
//!
//! * [`line_state`]: the thesis's line state [x_p, y_p, sin(α/2), cos(α/2)] (3.18–3.20), with the undirected-row,
//!   double-cover and along-line ambiguities resolved explicitly.
//! * [`kalman`]: the row Kalman filter (3.21), defaults (6.2)/(6.3)/(7.2)/(7.3), plus innovation gating and a
//!   health signal.
//! * [`measurement`]: a row seen in base_link at the image's time → odom with the pose at that time (5.7.1).
//! * [`odometry`]: encoder scale (4.1), differential drive (4.2)–(4.6), exact arc integration, gyro fusion.

pub mod association;
pub mod kalman;
pub mod line_state;
pub mod measurement;
pub mod odometry;

pub use association::AssociationConfig;
pub use kalman::{GateConfig, Health, Outcome, RowFilter, RowFilterConfig, Update};
pub use line_state::LineState;
pub use measurement::{
    MeasurementError, OdomMeasurement, row_in_odom, row_in_odom_at, row_in_odom_fresh,
};
pub use odometry::{DiffDrive, EncoderScale, Odometry, OdometryConfig, OdometryError, Twist};
