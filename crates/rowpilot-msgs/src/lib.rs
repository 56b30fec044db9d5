//! # rowpilot-msgs: the wire contract
//!
//! Every payload that crosses a process boundary is defined here, once:
//!
//! * `#[repr(C)]`, plain old data, no pointers and no `Drop`, deriving iceoryx2's `ZeroCopySend` so it is
//!   written straight into shared memory;
//! * a versioned type name `rowpilot.msgs.<Name>.v1`, which iceoryx2 checks when a port connects, so two processes
//!   built from different contracts refuse to talk instead of misreading each other;
//! * units in field names (`_m`, `_rad`, `_mps`, `_radps`, `_ns`, `_a`, `_v`);
//! * a compile-time size assertion, so a layout change is a deliberate, versioned act;
//! * enumerations travel as `u32` codes with checked conversions: a corrupt code is an error, never undefined
//!   behaviour.
//!
//! Camera images travel as a `[u8]` slice payload with [`ImageHeader`] as the iceoryx2 user header, so the pixels
//! are written in place by the producer and read in place by every consumer.
//!
//! [`topics`] names every topic with its QoS, mirroring the thesis's ROS topics (4.1.2, 5.7.1).

use iceoryx2::prelude::ZeroCopySend;
use serde::{Deserialize, Serialize};

pub mod codes;
pub mod topics;

pub use codes::{DetectionMethod, ImageEncoding, NavStateCode, ReasonCode, TurnDirection};
pub use rowpilot_core::Frame;

/// What every wire type tells the recorder and the bus about itself.
pub trait WireType: Copy + Default + std::fmt::Debug + Serialize + ZeroCopySend + 'static {
    /// The versioned type name, `rowpilot.msgs.<Name>.v1`.
    const TYPE_NAME: &'static str;
    /// A JSON Schema (draft 2020-12) of the JSON form written to recordings, for Foxglove's panels.
    fn json_schema() -> String;
    /// The stamp of this message (ns, monotonic or simulation time).
    fn stamp_ns(&self) -> u64;
}

/// The JSON Schema fragment of a field type.
pub trait JsonKind {
    /// A JSON Schema fragment, e.g. `{"type":"number"}`.
    const KIND: &'static str;
}

macro_rules! json_kind {
    ($kind:expr => $($t:ty),*) => { $(impl JsonKind for $t { const KIND: &'static str = $kind; })* };
}
json_kind!(r#"{"type":"number"}"# => f32, f64);
json_kind!(r#"{"type":"integer"}"# => u8, u16, u32, u64, i8, i16, i32, i64);
impl<T: JsonKind, const N: usize> JsonKind for [T; N] {
    // Arrays are written as JSON arrays; items share one kind.
    const KIND: &'static str = r#"{"type":"array","items":{"type":["number","integer"]}}"#;
}

fn schema_of(title: &str, fields: &[(&str, &str)]) -> String {
    let props: Vec<String> = fields
        .iter()
        .map(|(name, kind)| format!("\"{name}\":{kind}"))
        .collect();
    let required: Vec<String> = fields.iter().map(|(n, _)| format!("\"{n}\"")).collect();
    format!(
        "{{\"$schema\":\"https://json-schema.org/draft/2020-12/schema\",\"title\":\"{title}\",\"type\":\"object\",\"properties\":{{{}}},\"required\":[{}]}}",
        props.join(","),
        required.join(",")
    )
}

/// Defines a wire struct: repr(C), ZeroCopySend with its type name, a size assertion and its JSON schema.
macro_rules! wire_struct {
    (
        $(#[$meta:meta])*
        $name:ident = $type_name:tt, size $size:expr,
        { $( $(#[$fmeta:meta])* $field:ident : $ty:ty ),* $(,)? }
    ) => {
        $(#[$meta])*
        #[repr(C)]
        #[derive(Clone, Copy, Debug, Default, PartialEq, ZeroCopySend, Serialize, Deserialize)]
        #[type_name($type_name)]
        pub struct $name {
            $( $(#[$fmeta])* pub $field: $ty, )*
        }

        const _: () = assert!(core::mem::size_of::<$name>() == $size, "wire layout changed: bump the version");

        impl WireType for $name {
            const TYPE_NAME: &'static str = $type_name;
            fn json_schema() -> String {
                schema_of(stringify!($name), &[ $( (stringify!($field), <$ty as JsonKind>::KIND) ),* ])
            }
            fn stamp_ns(&self) -> u64 {
                self.stamp_ns
            }
        }
    };
}

wire_struct! {
    /// The user header of a camera image; the pixels are the `[u8]` slice payload (`step * height` bytes).
    ImageHeader = "rowpilot.msgs.ImageHeader.v1", size 40, {
        /// Exposure time (ns).
        stamp_ns: u64,
        /// Frame counter of the producer; a gap means dropped frames.
        seq: u64,
        /// Width (px).
        width: u32,
        /// Height (px).
        height: u32,
        /// Bytes per image row.
        step: u32,
        /// [`ImageEncoding`] code.
        encoding: u32,
        /// [`Frame`] code of the optical frame (normally `camera_optical`).
        frame: u32,
        /// Reserved, zero.
        reserved: u32,
    }
}

impl ImageHeader {
    /// Number of payload bytes this header describes, or `None` on overflow.
    pub fn payload_len(&self) -> Option<usize> {
        (self.step as usize).checked_mul(self.height as usize)
    }

    /// Checks the header is self-consistent for a payload of `len` bytes.
    pub fn validate(&self, len: usize) -> Result<ImageEncoding, String> {
        let enc = ImageEncoding::from_code(self.encoding)
            .ok_or_else(|| format!("unknown image encoding code {}", self.encoding))?;
        let min_step = (self.width as usize)
            .checked_mul(enc.bytes_per_pixel())
            .ok_or("width overflows")?;
        if (self.step as usize) < min_step {
            return Err(format!(
                "step {} is smaller than width {} × {} bytes",
                self.step,
                self.width,
                enc.bytes_per_pixel()
            ));
        }
        match self.payload_len() {
            Some(n) if n <= len => Ok(enc),
            Some(n) => Err(format!("header describes {n} bytes but payload has {len}")),
            None => Err("step × height overflows".into()),
        }
    }
}

/// How many rows a [`RowPose`] carries besides its centre row (the nearest ones to it).
pub const MAX_ROWS: usize = 8;

wire_struct! {
    /// A detected crop row: an undirected line as point + yaw in a named frame (thesis 3.19, `/row/pose`), and
    /// every row seen with it, so the row filter can keep to the row it follows when the detector's centre
    /// row is another one.
    RowPose = "rowpilot.msgs.RowPose.v2", size 264, {
        /// Stamp of the image the row was detected in (ns).
        stamp_ns: u64,
        /// x of a point on the row (m).
        x_m: f64,
        /// y of a point on the row (m).
        y_m: f64,
        /// Direction of the row (rad); α and α + π are the same row.
        yaw_rad: f64,
        /// Detection quality in [0, 1].
        quality: f64,
        /// [`Frame`] code the line is expressed in.
        frame: u32,
        /// [`DetectionMethod`] code.
        method: u32,
        /// 1 when a row was found, 0 otherwise (then the geometry is meaningless).
        valid: u32,
        /// Number of rows seen in the image.
        rows_seen: u32,
        /// Camera frame counter this detection came from.
        image_seq: u64,
        /// How many of the `rows_*` entries are set (≤ [`MAX_ROWS`]; 0 when `valid` = 0): the rows seen, the
        /// centre row among them, nearest the centre row first, in the same frame.
        rows_reported: u32,
        /// Reserved, zero.
        reserved: u32,
        /// x of a point on each reported row (m).
        rows_x_m: [f64; MAX_ROWS],
        /// y of a point on each reported row (m).
        rows_y_m: [f64; MAX_ROWS],
        /// Direction of each reported row (rad).
        rows_yaw_rad: [f64; MAX_ROWS],
    }
}

wire_struct! {
    /// The filtered row (thesis 3.20–3.21, `/row/kalman/pose`): state [x_p, y_p, sin(α/2), cos(α/2)] and its 4×4
    /// covariance (row-major), plus the filter-health signals.
    RowEstimate = "rowpilot.msgs.RowEstimate.v1", size 200, {
        /// Stamp of the last measurement incorporated (ns).
        stamp_ns: u64,
        /// [x_p (m), y_p (m), sin(α/2), cos(α/2)].
        state: [f64; 4],
        /// Row-major 4×4 covariance.
        covariance: [f64; 16],
        /// The row direction α reconstructed from the normalised quaternion (rad).
        yaw_rad: f64,
        /// Normalised innovation squared of the last measurement.
        nis: f64,
        /// [`Frame`] code of the state (normally `odom`).
        frame: u32,
        /// 1 when initialised, 0 otherwise.
        valid: u32,
        /// Measurements accepted since (re)initialisation.
        accepted: u32,
        /// Measurements rejected by the innovation gate since (re)initialisation.
        rejected: u32,
    }
}

wire_struct! {
    /// Reference velocities for the motors (thesis `/controller_inputs`).
    VelocityCommand = "rowpilot.msgs.VelocityCommand.v1", size 32, {
        /// Time of the command (ns).
        stamp_ns: u64,
        /// Forward speed u (m/s).
        u_mps: f64,
        /// Angular speed ω (rad/s), counter-clockwise positive.
        omega_radps: f64,
        /// Producer: 0 autonomy, 1 teleoperation, 2 safety stop.
        source: u32,
        /// Reserved, zero.
        reserved: u32,
    }
}

wire_struct! {
    /// The operator's e-stop and reset (a remote, a button): published as a heartbeat (≥ 5 Hz).
    SafetyCommand = "rowpilot.msgs.SafetyCommand.v1", size 16, {
        /// Time (ns).
        stamp_ns: u64,
        /// 1 while the e-stop is pressed.
        estop: u32,
        /// 1 to request an operator reset of a latched e-stop (only honoured with `estop` = 0).
        reset: u32,
    }
}

wire_struct! {
    /// Wheel angular speeds (thesis 4.5–4.6), commanded or measured.
    WheelSpeeds = "rowpilot.msgs.WheelSpeeds.v1", size 24, {
        /// Time (ns).
        stamp_ns: u64,
        /// Left wheel (rad/s).
        left_radps: f64,
        /// Right wheel (rad/s).
        right_radps: f64,
    }
}

wire_struct! {
    /// Wheel odometry: the pose of `base_link` in `odom` and the body velocities (thesis 4.1–4.3).
    WheelOdometry = "rowpilot.msgs.WheelOdometry.v1", size 64, {
        /// Time (ns).
        stamp_ns: u64,
        /// x (m) in odom.
        x_m: f64,
        /// y (m) in odom.
        y_m: f64,
        /// Heading (rad) in odom.
        yaw_rad: f64,
        /// Forward speed (m/s).
        u_mps: f64,
        /// Angular speed (rad/s).
        omega_radps: f64,
        /// Distance travelled since start (m), always increasing.
        distance_m: f64,
        /// [`Frame`] code of the parent (odom).
        frame: u32,
        /// [`Frame`] code of the child (base_link).
        child_frame: u32,
    }
}

wire_struct! {
    /// An IMU sample in base_link.
    Imu = "rowpilot.msgs.Imu.v1", size 32, {
        /// Time (ns).
        stamp_ns: u64,
        /// Yaw rate (rad/s).
        yaw_rate_radps: f64,
        /// Forward acceleration (m/s²).
        accel_x_mps2: f64,
        /// Lateral acceleration (m/s²).
        accel_y_mps2: f64,
    }
}

wire_struct! {
    /// The navigation state machine (thesis Fig. 5.17) and why it is where it is.
    NavState = "rowpilot.msgs.NavState.v3", size 64, {
        /// Time (ns).
        stamp_ns: u64,
        /// Distance driven in the current state (m).
        distance_in_state_m: f64,
        /// [`NavStateCode`].
        state: u32,
        /// [`ReasonCode`] of the last transition.
        reason: u32,
        /// Index of the row being followed (0-based), or of the next one while turning.
        row_index: u32,
        /// [`TurnDirection`] of the next or current turn.
        turn_direction: u32,
        /// 1 while the row to enter next is known (from the end of a row until it is followed), 0 otherwise.
        expected_row_valid: u32,
        /// 1 while state 1 has widened the field of view (thesis 5.7: no rows within the first seconds), 0
        /// otherwise; the vision node then searches its widened region of interest (v3; v2 had zero here).
        fov_widened: u32,
        /// x of a point on the row to enter next (m, odom): the row just followed, moved over by the turn.
        expected_row_x_m: f64,
        /// y of that point (m, odom).
        expected_row_y_m: f64,
        /// Direction of that row (rad, odom).
        expected_row_yaw_rad: f64,
    }
}

wire_struct! {
    /// The motor controller's telemetry (Roboteq MDC2230, thesis 4.3–4.4).
    MotorStatus = "rowpilot.msgs.MotorStatus.v1", size 48, {
        /// Time (ns).
        stamp_ns: u64,
        /// Absolute encoder counts, left and right.
        encoder_counts: [i64; 2],
        /// Motor currents (A), left and right.
        current_a: [f32; 2],
        /// Battery voltage (V).
        battery_v: f32,
        /// Controller fault flags (`FF`), as reported.
        fault_flags: u32,
        /// Controller status flags (`FS`), as reported.
        status_flags: u32,
        /// 1 when the telemetry is fresh, 0 when the link is silent or down.
        link_ok: u32,
    }
}

wire_struct! {
    /// Simulation ground truth (never available on the robot).
    GroundTruth = "rowpilot.msgs.GroundTruth.v1", size 64, {
        /// Simulation time (ns).
        stamp_ns: u64,
        /// x (m) in map.
        x_m: f64,
        /// y (m) in map.
        y_m: f64,
        /// Heading (rad) in map.
        yaw_rad: f64,
        /// Signed lateral distance to the followed row (m), positive when the row is to the left.
        lateral_error_m: f64,
        /// Heading relative to the followed row (rad).
        heading_error_rad: f64,
        /// Index of the nearest row (0-based), -1 when off the field.
        row_index: i32,
        /// Plants damaged so far.
        crop_damage: u32,
        /// Rows completed so far.
        rows_completed: u32,
        /// Reserved, zero.
        reserved: u32,
    }
}

wire_struct! {
    /// Lock-step: the leader asks pipeline stage `stage` to process simulation time `stamp_ns`.
    ClockTick = "rowpilot.msgs.ClockTick.v1", size 24, {
        /// Simulation time to process (ns).
        stamp_ns: u64,
        /// Step counter.
        step: u64,
        /// Pipeline stage that must run now.
        stage: u32,
        /// 1 when the run is over and followers should exit.
        shutdown: u32,
    }
}

wire_struct! {
    /// Lock-step: a follower finished its work for a tick.
    StepDone = "rowpilot.msgs.StepDone.v1", size 24, {
        /// The tick's simulation time (ns).
        stamp_ns: u64,
        /// The tick's step counter.
        step: u64,
        /// The stage that finished.
        stage: u32,
        /// Reserved, zero.
        reserved: u32,
    }
}

/// Every fixed-size wire type: its type name and JSON schema (for the recorder and for contract tests).
pub fn all_wire_types() -> Vec<(&'static str, String)> {
    vec![
        (ImageHeader::TYPE_NAME, ImageHeader::json_schema()),
        (RowPose::TYPE_NAME, RowPose::json_schema()),
        (RowEstimate::TYPE_NAME, RowEstimate::json_schema()),
        (VelocityCommand::TYPE_NAME, VelocityCommand::json_schema()),
        (SafetyCommand::TYPE_NAME, SafetyCommand::json_schema()),
        (WheelSpeeds::TYPE_NAME, WheelSpeeds::json_schema()),
        (WheelOdometry::TYPE_NAME, WheelOdometry::json_schema()),
        (Imu::TYPE_NAME, Imu::json_schema()),
        (NavState::TYPE_NAME, NavState::json_schema()),
        (MotorStatus::TYPE_NAME, MotorStatus::json_schema()),
        (GroundTruth::TYPE_NAME, GroundTruth::json_schema()),
        (ClockTick::TYPE_NAME, ClockTick::json_schema()),
        (StepDone::TYPE_NAME, StepDone::json_schema()),
    ]
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn type_names_are_versioned_and_match_iceoryx2() {
        for (name, schema) in all_wire_types() {
            let version = name
                .rsplit_once(".v")
                .and_then(|(_, v)| v.parse::<u32>().ok());
            assert!(
                name.starts_with("rowpilot.msgs.") && version.is_some_and(|v| v >= 1),
                "{name}"
            );
            assert!(schema.starts_with('{') && schema.ends_with('}'));
        }
        // The name iceoryx2 sees is the one we declared.
        let iox = unsafe { <RowPose as ZeroCopySend>::type_name() };
        assert_eq!(iox, RowPose::TYPE_NAME);
    }

    #[test]
    fn image_header_validation() {
        let mut h = ImageHeader {
            width: 640,
            height: 480,
            step: 640 * 3,
            encoding: ImageEncoding::Rgb8.code(),
            frame: Frame::CameraOptical.code(),
            ..Default::default()
        };
        assert_eq!(h.validate(640 * 480 * 3), Ok(ImageEncoding::Rgb8));
        assert!(h.validate(100).is_err());
        h.step = 10;
        assert!(h.validate(usize::MAX).is_err());
        h.encoding = 77;
        assert!(h.validate(usize::MAX).is_err());
    }

    #[test]
    fn json_form_has_the_schema_fields() {
        let m = RowPose {
            x_m: 1.5,
            valid: 1,
            ..Default::default()
        };
        let v = serde_json::to_value(m).unwrap();
        assert_eq!(v["x_m"], 1.5);
        assert_eq!(v["valid"], 1);
        assert!(RowPose::json_schema().contains("\"x_m\":{\"type\":\"number\"}"));
        assert!(MotorStatus::json_schema().contains("\"encoder_counts\":{\"type\":\"array\""));
        // Every schema is valid JSON and lists exactly the serialised fields.
        for (name, schema) in all_wire_types() {
            let s: serde_json::Value =
                serde_json::from_str(&schema).unwrap_or_else(|e| panic!("{name}: {e}"));
            assert!(s["properties"].is_object(), "{name}");
        }
        let schema: serde_json::Value = serde_json::from_str(&RowPose::json_schema()).unwrap();
        let props = schema["properties"].as_object().unwrap();
        let fields = v.as_object().unwrap();
        assert_eq!(props.len(), fields.len());
        assert!(fields.keys().all(|k| props.contains_key(k)));
    }
}
