//! # rowpilot-sim: a simulator one can develop in
//!
//! rapier3d physics for URDF robots, procedurally generated fields, a fast camera renderer, sensor models and
//! automatic ground-truth scoring (thesis 5.1 built this in Gazebo; here it is a library, deterministic and
//! far faster than real time). rapier's glam math types never leave [`physics`]; the API is nalgebra and SI.
//!
//! * [`urdf`]: robots from URDF (Dogmatix, Asterix in `sim-assets/robots/`).
//! * [`physics`]: URDF → rapier bodies, joints, Roboteq-like wheel motors, the ground.
//! * [`field`]: field specs (TOML + seed) and generation; presets carrot, lab, tiny, weedy, curved, furrows.
//! * [`ground`]: the lazily generated top-down ground texture with mips.
//! * [`render`]: the camera image through the pinhole model of rowpilot-vision.
//! * [`score`]: truth (lateral/heading error to the followed row) and scores (crop damage, rows completed).
//! * [`sim`]: `Sim::new(robot, field, seed)`, `step(command, dt)`, `render()`, sensors.

pub mod field;
pub mod ground;
pub mod physics;
pub mod render;
pub mod rng;
pub mod score;
pub mod sim;
pub mod urdf;

pub use field::{Field, FieldSpec};
pub use sim::{Readings, Sim, SimError, SimOptions, WheelCommand, load_robot};
