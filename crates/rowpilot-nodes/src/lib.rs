//! # rowpilot-nodes: the system's nodes and the simulated field run
//!
//! * [`nodes`]: vision, row filter, odometry and controller nodes as plain structs on wire messages (the
//!   thesis's ROS graph, 5.7.1), the same code in one process or in several.
//! * [`run`](fn@run): the whole system driving a simulated field in lock-step, scored against ground truth.
//! * [`replay`]: record == replay on a recording's frames and odometry.
//! * [`bus_nodes`]: the same nodes as separate processes over iceoryx2, led by the simulator node.
//! * [`experiments`]: the thesis's chapter-6 experiments and the paper's comparison, reproduced.
//! * [`camera`]: camera sources (V4L2 camera, video file, image folder, MCAP) published as the real robot's
//!   camera node; [`v4l2`] (capture) and [`video`] (Y4M, MJPEG AVI, MJPEG decoding) behind it.
//! * [`roboteq_node`]: the motor node of the real robot (Roboteq MDC2230), with command arbitration.

pub mod bus_nodes;
pub mod camera;
pub mod experiments;
pub mod nodes;
pub mod replay;
pub mod roboteq_node;
pub mod run;
pub mod v4l2;
pub mod video;

pub use run::{Report, RunConfig, RunError, run};
