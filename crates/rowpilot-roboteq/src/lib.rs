//! Roboteq MDC2230 motor controller: protocol codec, driver and emulator (thesis 4.3–4.4;
//! the protocol reference is `roboteq.md`, cited as §x.y).
//!
//! The thesis drives Dogmatix's two wheel motors through a Roboteq MDC2230 over RS-232 and
//! converts the controller's speed readings to wheel speed with eq. 4.1 (0.0143 rad/s per RPM).
//! This crate is pure: no threads, no clock, no filesystem in the codec, the driver or the
//! emulator model; I/O is any `Read + Write`. The `serial` feature adds the serial-port
//! transport and the pseudo-terminal host that puts the emulator behind a real tty.
//!
//! - [`command`]: every command the driver sends, encoded into a fixed buffer (test R1).
//! - [`reply`]: CR framing that resynchronises on garbage, partial and coalesced reads, and a
//!   strict line parser (R4, R5, R6, round trip).
//! - [`flags`]: FF/FS/FM decoded bit by bit (R15).
//! - [`encoder`]: counts → RPM → rad/s with rollover, and a plausibility gate (R16).
//! - [`driver`]: the state machine that initialises, commands, watches and stops.
//! - [`emulator`]: a software MDC2230 (§1.18).
#![warn(missing_docs)]

pub mod command;
pub mod driver;
pub mod emulator;
pub mod encoder;
pub mod flags;
#[doc(hidden)]
pub mod fuzz_checks;
pub mod reply;
#[cfg(feature = "serial")]
pub mod serial;

pub use command::{Command, Name, names};
pub use driver::{
    ChannelConfig, Connector, Driver, DriverConfig, Fault, LinkState, RequestError, RequestResult,
    Stats, Status, Telemetry,
};
pub use emulator::{EmulatorConfig, Mdc2230, ResumeAfterMg, ResumeAfterTrip};
pub use encoder::MotorScale;
pub use flags::{FaultFlags, MotorFlags, StatusFlags};
