//! The trajectory-tracking controllers of the thesis's appendix B paper ("Experimental Comparison of Adaptive
//! Controllers for Trajectory Tracking in Agricultural Robotics").
//!
//! * [`model`]: the unicycle dynamic model with parameters θ1…θ6 (eq. 1, dynamic part (9)), tracking point h at
//!   distance a ahead of the axle.
//! * [`trajectory`]: the figure eight (57).
//! * [`kinematic`]: the inverse-kinematics tracker with tanh saturation (7)–(8).
//! * [`dynamic`]: the inverse-dynamics controller (12)–(15).
//! * [`estimator`]: on-line parameter estimation by the normalised gradient method (25)–(34).
//! * [`mrac`]: the direct model reference adaptive controller (37)–(56), Table I.
//! * [`compare`]: runs every controller on the figure eight and reports the tracking-error RMS (Fig. 8).

pub mod compare;
pub mod dynamic;
pub mod estimator;
pub mod kinematic;
pub mod model;
pub mod mrac;
pub mod trajectory;
