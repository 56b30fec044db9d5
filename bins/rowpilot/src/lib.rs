//! The command implementations behind the `rowpilot` binary, as a library so the Python bindings
//! (`crates/rowpilot-py`) run a simulation with exactly the configuration `rowpilot sim` builds.

pub mod bench;
pub mod calibrate;
pub mod config;
pub mod detect;
pub mod experiment;
pub mod hist;
pub mod launch;
pub mod plot;
pub mod roboteq;
pub mod simrun;
