//! The simulator API: `Sim::new(robot, field, seed)`, `step(command, dt)`, `render()`, sensors, truth, scores.
//!
//! One `Sim` owns the rapier world with the robot, the generated field with its ground texture, the camera
//! renderer, the sensor models and the scorer. It is deterministic: the same robot, field, seed and commands
//! give bit-identical trajectories, sensor readings and images (rapier is deterministic on one machine for the
//! same inputs; every random number comes from seeded streams).
//!
//! Sensors (issue 5.2): wheel encoders (counts at `counts_per_rev`, quantised, plus speed noise), an IMU (yaw
//! rate with noise and a constant bias, body-frame acceleration with noise) and an optional GPS (position noise,
//! its own rate).

use crate::field::{Field, FieldSpec};
use crate::ground::Ground;
use crate::physics::{ContactPoint, MotorSpec, PhysicsRobot};
use crate::render::{CameraSpec, Quad, Renderer};
use crate::rng::Rng;
use crate::score::{Scorer, Summary, Truth};
use crate::urdf::{RobotModel, Shape, UrdfError};
use nalgebra::{Isometry3, Vector3};
use rowpilot_core::Pose2;
use std::path::Path;

/// Sensor noise models.
#[derive(Clone, Copy, Debug, PartialEq, serde::Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct SensorSpec {
    /// Encoder counts per wheel revolution.
    pub counts_per_rev: f64,
    /// Standard deviation of the reported wheel speeds (rad/s).
    pub wheel_speed_noise: f64,
    /// Gyro noise (rad/s) and bias (rad/s).
    pub gyro_noise: f64,
    /// Gyro bias (rad/s).
    pub gyro_bias: f64,
    /// Accelerometer noise (m/s²).
    pub accel_noise: f64,
    /// GPS on or off.
    pub gps: bool,
    /// GPS position noise (m).
    pub gps_noise_m: f64,
    /// GPS rate (Hz).
    pub gps_rate_hz: f64,
}

impl Default for SensorSpec {
    fn default() -> Self {
        SensorSpec {
            counts_per_rev: 4096.0,
            wheel_speed_noise: 0.005,
            gyro_noise: 0.002,
            gyro_bias: 0.003,
            accel_noise: 0.02,
            gps: false,
            gps_noise_m: 0.02,
            gps_rate_hz: 5.0,
        }
    }
}

/// Everything a simulation needs besides the robot and the field.
#[derive(Clone, Debug, PartialEq, serde::Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct SimOptions {
    /// Camera.
    pub camera: CameraSpec,
    /// Motors, contact and physics rate.
    pub motors: MotorSpec,
    /// Sensors.
    pub sensors: SensorSpec,
    /// The robot starts this far before the first row (m).
    pub start_before_m: f64,
}

impl Default for SimOptions {
    fn default() -> Self {
        SimOptions {
            camera: CameraSpec::default(),
            motors: MotorSpec::default(),
            sensors: SensorSpec::default(),
            start_before_m: 1.2,
        }
    }
}

/// Why a simulation could not be set up.
#[derive(Debug, thiserror::Error)]
pub enum SimError {
    /// Robot description.
    #[error(transparent)]
    Urdf(#[from] UrdfError),
    /// Field description.
    #[error(transparent)]
    Field(#[from] crate::field::FieldError),
    /// Options out of range.
    #[error("simulation options: key `{0}`: {1}")]
    Options(String, String),
}

/// The shipped robots.
pub const ROBOTS: [&str; 2] = ["dogmatix", "asterix"];

/// A shipped robot by name, or a URDF file.
pub fn load_robot(name_or_path: &str) -> Result<RobotModel, UrdfError> {
    match name_or_path {
        "dogmatix" => RobotModel::from_str(
            include_str!("../../../sim-assets/robots/dogmatix.urdf"),
            Path::new("sim-assets/robots/dogmatix.urdf"),
        ),
        "asterix" => RobotModel::from_str(
            include_str!("../../../sim-assets/robots/asterix.urdf"),
            Path::new("sim-assets/robots/asterix.urdf"),
        ),
        path => RobotModel::load(Path::new(path)),
    }
}

impl RobotModel {
    /// The ground-contact geometry the controllers plan with (rowpilot-control), from this URDF.
    pub fn geometry(&self) -> rowpilot_control::RobotGeometry {
        let r = self.wheel_radius("left_wheel_joint").unwrap_or(0.2);
        let caster_pose = self
            .link_pose("caster_wheel")
            .or_else(|| self.link_pose("caster_swivel"));
        let swivel = self.link_pose("caster_swivel").or(caster_pose);
        let caster = match (swivel, caster_pose) {
            (Some(s), Some(c)) => {
                let trail = (s.translation.vector - c.translation.vector).xy().norm();
                let cw = self.wheel_width("caster_wheel_joint").unwrap_or(0.06);
                rowpilot_control::Contact {
                    x_m: s.translation.x,
                    y_m: s.translation.y,
                    radius_m: trail + cw / 2.0 + 0.01,
                }
            }
            _ => rowpilot_control::Contact {
                x_m: -0.5,
                y_m: 0.0,
                radius_m: 0.1,
            },
        };
        // Length: the chassis boxes' extent along x, and the caster.
        let (mut xmin, mut xmax) = (caster.x_m - caster.radius_m, 0.0f64);
        for (p, s) in &self.links[0].collisions {
            if let Shape::Box(h) = s {
                xmin = xmin.min(p.translation.x - h[0]);
                xmax = xmax.max(p.translation.x + h[0]);
            }
        }
        rowpilot_control::RobotGeometry {
            wheel_radius_m: r,
            track_m: self.track(),
            wheel_width_m: self.wheel_width("left_wheel_joint").unwrap_or(0.1),
            caster,
            length_m: xmax - xmin,
        }
    }
}

/// Wheel speed command (rad/s).
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct WheelCommand {
    /// Left wheel (rad/s).
    pub left_rad_s: f64,
    /// Right wheel (rad/s).
    pub right_rad_s: f64,
}

/// Sensor readings at the current time.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct Readings {
    /// Simulation time (s).
    pub t_s: f64,
    /// Encoder counts (left, right).
    pub encoder_counts: [i64; 2],
    /// Wheel speeds (rad/s) with noise.
    pub wheel_speeds_rad_s: [f64; 2],
    /// Gyro yaw rate (rad/s) with noise and bias.
    pub gyro_z_rad_s: f64,
    /// Acceleration in base_link (m/s²) with noise (gravity removed).
    pub accel_mps2: [f64; 3],
    /// GPS position (m, world), when a fix is due.
    pub gps: Option<[f64; 2]>,
}

/// The simulator.
pub struct Sim {
    model: RobotModel,
    robot: PhysicsRobot,
    ground: Ground,
    renderer: Renderer,
    scorer: Scorer,
    options: SimOptions,
    rng: Rng,
    t_s: f64,
    steps: u64,
    frame: u64,
    following: bool,
    readings: Readings,
    last_vel: Vector3<f64>,
    last_gps_t: f64,
    prev_pose: Isometry3<f64>,
    truth: Truth,
    shadow_box: Option<([f64; 4], f64)>,
}

impl Sim {
    /// A simulation of `robot` in a field generated from `field` and `seed`, with default options.
    pub fn new(robot: RobotModel, field: &FieldSpec, seed: u64) -> Result<Self, SimError> {
        Self::with_options(robot, field, seed, SimOptions::default(), None)
    }

    /// The same with options and, optionally, a start pose (default: before the first row).
    pub fn with_options(
        robot: RobotModel,
        field: &FieldSpec,
        seed: u64,
        options: SimOptions,
        start: Option<Pose2>,
    ) -> Result<Self, SimError> {
        options
            .camera
            .validate()
            .map_err(|(k, m)| SimError::Options(k, m))?;
        let ms = &options.motors;
        if !(ms.physics_hz >= 50.0 && ms.physics_hz <= 5000.0) {
            return Err(SimError::Options(
                "motors.physics_hz".into(),
                "must be in [50, 5000]".into(),
            ));
        }
        if !(ms.max_accel_rad_s2 > 0.0
            && ms.max_torque_nm > 0.0
            && ms.friction > 0.0
            && ms.gain > 0.0)
        {
            return Err(SimError::Options(
                "motors".into(),
                "max_accel_rad_s2, max_torque_nm, friction and gain must be > 0".into(),
            ));
        }
        field
            .validate()
            .map_err(|(k, m)| SimError::Options(format!("field.{k}"), m))?;
        let geometry = robot.geometry();
        let field = Field::generate(field, seed, geometry.track_m);
        let start = start.unwrap_or_else(|| field.start_pose(options.start_before_m));
        let physics = PhysicsRobot::new(&robot, start, options.motors);
        let camera_link = robot
            .link_pose("camera_link")
            .expect("checked by the loader");
        let gain = options.camera.exposure * field.spec.lighting.brightness;
        let renderer = Renderer::new(
            options.camera.clone(),
            &camera_link,
            field.spec.lighting.brightness,
        );
        let scorer = Scorer::new(&field);
        let shadow_box = (field.spec.lighting.sun && field.spec.lighting.robot_shadow)
            .then(|| {
                robot.links[0].collisions.iter().find_map(|(p, s)| match s {
                    Shape::Box(h) => Some((
                        [
                            p.translation.x - h[0],
                            p.translation.y - h[1],
                            p.translation.x + h[0],
                            p.translation.y + h[1],
                        ],
                        p.translation.z + h[2],
                    )),
                    _ => None,
                })
            })
            .flatten();
        let pose = physics.base_pose();
        let mut sim = Sim {
            model: robot,
            robot: physics,
            ground: Ground::new(field, gain),
            renderer,
            scorer,
            rng: Rng::new(seed, 0x5E45),
            options,
            t_s: 0.0,
            steps: 0,
            frame: 0,
            following: false,
            readings: Readings::default(),
            last_vel: Vector3::zeros(),
            last_gps_t: f64::NEG_INFINITY,
            prev_pose: pose,
            truth: Truth::default(),
            shadow_box,
        };
        sim.truth = Scorer::truth(sim.ground.field(), &sim.pose());
        Ok(sim)
    }

    /// The robot description.
    pub fn robot(&self) -> &RobotModel {
        &self.model
    }

    /// The generated field.
    pub fn field(&self) -> &Field {
        self.ground.field()
    }

    /// The options.
    pub fn options(&self) -> &SimOptions {
        &self.options
    }

    /// The camera model (optical frame in base_link), shared with the vision code.
    pub fn camera(&self) -> &rowpilot_vision::geometry::PinholeCamera {
        &self.renderer.camera
    }

    /// Simulation time (s).
    pub fn time_s(&self) -> f64 {
        self.t_s
    }

    /// Tell the scorer whether the robot is following a row now (the state machine knows, the sim does not).
    pub fn set_following(&mut self, following: bool) {
        self.following = following;
    }

    /// Run the physics for `dt_s` (whole physics steps, at least one) with wheel speed command `cmd`.
    pub fn step(&mut self, cmd: WheelCommand, dt_s: f64) {
        self.prev_pose = self.robot.base_pose();
        self.robot.command(cmd.left_rad_s, cmd.right_rad_s);
        let pdt = self.robot.dt();
        let n = if dt_s.is_finite() && dt_s > 0.0 {
            ((dt_s / pdt).round() as usize).max(1)
        } else {
            0
        };
        for _ in 0..n {
            self.robot.step();
            self.steps += 1;
            self.t_s = self.steps as f64 * pdt;
            let pose = self.pose();
            let contacts = self.robot.contacts();
            self.truth = self
                .scorer
                .update(self.ground.field(), &pose, &contacts, self.following);
        }
        if n > 0 {
            self.update_readings(n as f64 * pdt);
        }
    }

    fn update_readings(&mut self, dt: f64) {
        let s = self.options.sensors;
        let angles = self.robot.wheel_angles();
        let speeds = self.robot.wheel_speeds();
        let pose = self.robot.base_pose();
        let (lin, ang) = self.robot.base_velocity();
        let acc_world = (lin - self.last_vel) / dt;
        self.last_vel = lin;
        let acc_body = pose.rotation.inverse() * acc_world;
        let rng = &mut self.rng;
        let gps = (s.gps && self.t_s - self.last_gps_t >= 1.0 / s.gps_rate_hz).then(|| {
            [
                pose.translation.x + s.gps_noise_m * rng.normal(),
                pose.translation.y + s.gps_noise_m * rng.normal(),
            ]
        });
        if gps.is_some() {
            self.last_gps_t = self.t_s;
        }
        let cpr = s.counts_per_rev / std::f64::consts::TAU;
        self.readings = Readings {
            t_s: self.t_s,
            encoder_counts: angles.map(|a| (a * cpr).floor() as i64),
            wheel_speeds_rad_s: speeds.map(|w| w + s.wheel_speed_noise * rng.normal()),
            gyro_z_rad_s: (pose.rotation.inverse() * ang).z
                + s.gyro_bias
                + s.gyro_noise * rng.normal(),
            accel_mps2: [0, 1, 2].map(|i| acc_body[i] + s.accel_noise * rng.normal()),
            gps,
        };
    }

    /// The latest sensor readings.
    pub fn readings(&self) -> &Readings {
        &self.readings
    }

    /// base_link in the world (3-D, with the chassis' pitch and roll).
    pub fn pose3(&self) -> Isometry3<f64> {
        self.robot.base_pose()
    }

    /// base_link in the world, projected to the ground plane.
    pub fn pose(&self) -> Pose2 {
        let p = self.robot.base_pose();
        Pose2::new(
            p.translation.x,
            p.translation.y,
            p.rotation.euler_angles().2,
        )
    }

    /// Ground truth at the current step.
    pub fn truth(&self) -> Truth {
        self.truth
    }

    /// The wheels' and caster's ground contacts now.
    pub fn contacts(&self) -> [Option<ContactPoint>; 3] {
        self.robot.contacts()
    }

    /// Crop plants damaged and rows completed so far, without building the whole summary.
    pub fn counts(&self) -> (u64, u32) {
        self.scorer.counts(self.ground.field())
    }

    /// The scores so far.
    pub fn summary(&self) -> Summary {
        self.scorer.summary(self.ground.field())
    }

    /// Image size (width, height).
    pub fn image_size(&self) -> (usize, usize) {
        (self.options.camera.width, self.options.camera.height)
    }

    /// Render the camera image now into `out` (RGB8, width × height × 3 bytes).
    pub fn render(&mut self, out: &mut [u8]) {
        let (p0, p1) = (self.prev_pose, self.robot.base_pose());
        let shadow = self.shadow_box.map(|(b, h)| self.shadow_quad(&p1, b, h));
        let blur = self.options.camera.exposure_time_s;
        let span = if self.t_s > 0.0 {
            (blur / self.options.camera.rate_hz.recip()).min(1.0)
        } else {
            0.0
        };
        let at = move |t: f64| {
            // Interpolate over the last `span` of the step for the exposure.
            let s = 1.0 - span * (1.0 - t);
            p0.lerp_slerp(&p1, s)
        };
        self.renderer
            .render(&mut self.ground, &at, shadow.as_ref(), self.frame, out);
        self.frame += 1;
    }

    /// A fresh image buffer of the right size.
    pub fn image_buffer(&self) -> Vec<u8> {
        vec![0; self.renderer.frame_len()]
    }

    fn shadow_quad(&self, pose: &Isometry3<f64>, b: [f64; 4], h: f64) -> Quad {
        let l = &self.ground.field().spec.lighting;
        let az = l.sun_azimuth_deg.to_radians();
        let len = h / l.sun_elevation_deg.to_radians().tan();
        let (sx, sy) = (-az.cos() * len, -az.sin() * len);
        let c = |x: f64, y: f64| {
            let p = pose.transform_point(&nalgebra::Point3::new(x, y, 0.0));
            [p.x + sx, p.y + sy]
        };
        [c(b[0], b[1]), c(b[2], b[1]), c(b[2], b[3]), c(b[0], b[3])]
    }

    /// Where a world point appears in the current image (px), if in front of the camera.
    pub fn project(&self, p: [f64; 3]) -> Option<[f64; 2]> {
        self.renderer.project_world(&self.robot.base_pose(), p)
    }

    /// Tiles of ground texture generated so far.
    pub fn tiles_generated(&self) -> usize {
        self.ground.tiles_generated()
    }
}
