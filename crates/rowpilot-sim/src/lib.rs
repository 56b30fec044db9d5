pub mod field;
pub mod physics;
pub mod ground;
pub mod render;
pub mod rng;
pub mod urdf;
