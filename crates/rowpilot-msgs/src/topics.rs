//! Topic names and their quality of service.
//!
//! The names mirror the thesis's ROS graph (4.1.2, 5.7.1): the vision node publishes `/row/pose`, the Kalman filter
//! node `/row/kalman/pose`, the controller node `/controller_inputs`. On iceoryx2 the leading slash is dropped and
//! the bus prefixes a namespace (`rowpilot/<ns>/`), so several systems (or tests) can share one machine.
//!
//! QoS: `history` is how many past samples a late subscriber receives; `buffer` how many samples a subscriber
//! queues (the oldest is overwritten when full: control data is only useful fresh); `deadline_ms` is the period
//! after which a silent publisher counts as missing.

use crate::WireType;

/// How a topic's service is configured.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Qos {
    /// Samples delivered to a subscriber that connects late.
    pub history: usize,
    /// Samples a subscriber queues before the oldest is overwritten.
    pub buffer: usize,
    /// Most publishers on the topic.
    pub max_publishers: usize,
    /// Most subscribers on the topic.
    pub max_subscribers: usize,
    /// A publisher silent for this long counts as missing (0: no deadline).
    pub deadline_ms: u64,
}

/// QoS for streams of small control messages. The queue is deep enough (0.64 s at 100 Hz) that a recorder
/// stalled by a busy machine loses nothing; control nodes read the newest sample anyway.
pub const CONTROL_QOS: Qos = Qos {
    history: 1,
    buffer: 64,
    max_publishers: 4,
    max_subscribers: 16,
    deadline_ms: 300,
};

/// QoS for camera images: a small queue of large samples.
pub const IMAGE_QOS: Qos = Qos {
    history: 0,
    buffer: 2,
    max_publishers: 2,
    max_subscribers: 8,
    deadline_ms: 500,
};

/// QoS for the lock-step handshake: nothing may be lost.
pub const LOCKSTEP_QOS: Qos = Qos {
    history: 0,
    buffer: 64,
    max_publishers: 16,
    max_subscribers: 16,
    deadline_ms: 0,
};

/// A topic: its name, payload type name and QoS.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Topic {
    /// Name without namespace, e.g. `row/pose`.
    pub name: &'static str,
    /// The payload's versioned type name (for images, the user header's).
    pub type_name: &'static str,
    /// Quality of service.
    pub qos: Qos,
}

impl Topic {
    /// The ROS-style name with a leading slash, as the recorder writes it (`/row/pose`).
    pub fn ros_name(&self) -> String {
        format!("/{}", self.name)
    }
}

const fn topic<T: WireType>(name: &'static str, qos: Qos) -> Topic {
    Topic {
        name,
        type_name: T::TYPE_NAME,
        qos,
    }
}

use crate::{
    ClockTick, GroundTruth, ImageHeader, Imu, MotorStatus, NavState, RowEstimate, RowPose,
    SafetyCommand, StepDone, VelocityCommand, WheelOdometry, WheelSpeeds,
};

/// Camera images (`[u8]` payload, [`ImageHeader`] user header).
pub const CAMERA_IMAGE: Topic = topic::<ImageHeader>("camera/image_raw", IMAGE_QOS);
/// Detected row in base_link (thesis `/row/pose`).
pub const ROW_POSE: Topic = topic::<RowPose>("row/pose", CONTROL_QOS);
/// Filtered row in odom (thesis `/row/kalman/pose`).
pub const ROW_ESTIMATE: Topic = topic::<RowEstimate>("row/kalman/pose", CONTROL_QOS);
/// Velocity references (thesis `/controller_inputs`).
pub const CONTROLLER_INPUTS: Topic = topic::<VelocityCommand>("controller_inputs", CONTROL_QOS);
/// Teleoperation override.
pub const TELEOP: Topic = topic::<VelocityCommand>("teleop/cmd_vel", CONTROL_QOS);
/// The operator's e-stop and reset, a heartbeat.
pub const SAFETY: Topic = topic::<SafetyCommand>("safety/estop", CONTROL_QOS);
/// Wheel speed commands to the motor driver.
pub const WHEEL_COMMANDS: Topic = topic::<WheelSpeeds>("wheels/command", CONTROL_QOS);
/// Measured wheel speeds.
pub const WHEEL_SPEEDS: Topic = topic::<WheelSpeeds>("wheels/speeds", CONTROL_QOS);
/// Wheel odometry.
pub const ODOMETRY: Topic = topic::<WheelOdometry>("odom", CONTROL_QOS);
/// IMU samples.
pub const IMU: Topic = topic::<Imu>("imu", CONTROL_QOS);
/// Navigation state machine.
pub const NAV_STATE: Topic = topic::<NavState>("nav/state", CONTROL_QOS);
/// Motor controller telemetry.
pub const MOTOR_STATUS: Topic = topic::<MotorStatus>("motor/status", CONTROL_QOS);
/// Simulation ground truth.
pub const GROUND_TRUTH: Topic = topic::<GroundTruth>("sim/ground_truth", CONTROL_QOS);
/// Lock-step ticks from the simulation leader.
pub const SIM_CLOCK: Topic = topic::<ClockTick>("sim/clock", LOCKSTEP_QOS);
/// Lock-step acknowledgements from the followers.
pub const SIM_STEP_DONE: Topic = topic::<StepDone>("sim/step_done", LOCKSTEP_QOS);

/// Every topic, for the recorder and `rowpilot log info`.
pub const ALL: &[Topic] = &[
    CAMERA_IMAGE,
    ROW_POSE,
    ROW_ESTIMATE,
    CONTROLLER_INPUTS,
    TELEOP,
    SAFETY,
    WHEEL_COMMANDS,
    WHEEL_SPEEDS,
    ODOMETRY,
    IMU,
    NAV_STATE,
    MOTOR_STATUS,
    GROUND_TRUTH,
    SIM_CLOCK,
    SIM_STEP_DONE,
];

/// Looks a topic up by name, with or without the leading slash.
pub fn by_name(name: &str) -> Option<&'static Topic> {
    let n = name.strip_prefix('/').unwrap_or(name);
    ALL.iter().find(|t| t.name == n)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn names_are_unique_and_mirror_the_thesis() {
        let mut names: Vec<_> = ALL.iter().map(|t| t.name).collect();
        names.sort();
        names.dedup();
        assert_eq!(names.len(), ALL.len());
        assert_eq!(ROW_POSE.ros_name(), "/row/pose");
        assert_eq!(ROW_ESTIMATE.ros_name(), "/row/kalman/pose");
        assert_eq!(CONTROLLER_INPUTS.ros_name(), "/controller_inputs");
        assert_eq!(by_name("/odom"), Some(&ODOMETRY));
        assert_eq!(by_name("nope"), None);
    }
}
