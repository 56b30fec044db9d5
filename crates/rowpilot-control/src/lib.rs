//! # rowpilot-control: from a row estimate to wheel commands
//!
//! Pure and deterministic (depends on rowpilot-core only; no I/O; no allocation per step).
//!
//! * [`line_error`](fn@line_error): d and θ from a row (3.15–3.17), undirected.
//! * [`row`]: the thesis's row controller ω_r = k1·u·(−k2·tanh(k3·d) − sin θ) (3.11) and Morro's (3.3).
//! * [`turn`]: the headland turn (5.9) on the inner wheel.
//! * [`end_of_row`]: d_r = d_a + d_b + d_c + d_d (5.7–5.8).
//! * [`nav`]: the 4-state machine of Fig. 5.17 with reason codes.
//! * [`wheels`]: (u, ω) ↔ wheel speeds (4.5–4.6) with speed and acceleration limits.
//! * [`robot`]: ground-contact geometry of Dogmatix and Asterix (crop safety).
//! * [`paper`]: the appendix-B trajectory controllers: kinematic, dynamic, adaptive dynamic, MRAC.

pub mod end_of_row;
pub mod line_error;
pub mod mux;
pub mod nav;
pub mod paper;
pub mod robot;
pub mod row;
pub mod turn;
pub mod wheels;

pub use end_of_row::{EndOfRow, EndOfRowConfig};
pub use line_error::line_error;
pub use nav::{NavConfig, NavInput, NavOutput, NavState, Navigator, Reason, Transition};
pub use robot::{Contact, RobotGeometry};
pub use row::{MorroController, RowController};
pub use turn::{Turn, TurnCommand, TurnConfig, TurnDirection};
pub use wheels::WheelLimits;
