//! The whole system on a simulated field, in one process, in lock-step (thesis 6.5 / 7.5, deterministic).
//!
//! Every control tick (60 Hz): the simulator steps the physics with the last wheel command (200 Hz inside),
//! the odometry node integrates the measured wheel speeds, the camera renders at its rate and the vision node
//! detects the row, the filter node folds it in, and the controller node runs the state machine and produces
//! the next wheel command. The nodes are the same structs `rowpilot launch` runs in separate processes.
//! The run ends when the state machine finishes (or aborts, or the time limit is reached) and is scored
//! against the simulator's ground truth.

use crate::nodes::{ControllerNode, FilterNode, OdometryNode, VisionConfig, VisionNode};
use rowpilot_control::{NavConfig, NavState, Reason, WheelLimits};
use rowpilot_core::{Frame, Pose2};
use rowpilot_estimation::{OdometryConfig, RowFilterConfig};
use rowpilot_log::Recorder;
use rowpilot_msgs::{GroundTruth, WheelSpeeds};
use rowpilot_sim::{FieldSpec, Sim, SimOptions, WheelCommand};
use std::path::PathBuf;

/// What to run.
#[derive(Clone, Debug)]
pub struct RunConfig {
    /// `dogmatix`, `asterix` or a URDF path.
    pub robot: String,
    /// Field name (for the report) and spec.
    pub field_name: String,
    /// The field.
    pub field: FieldSpec,
    /// Seed.
    pub seed: u64,
    /// Simulator options.
    pub sim: SimOptions,
    /// Row filter.
    pub filter: RowFilterConfig,
    /// Odometry (the wheel geometry is taken from the robot's URDF).
    pub odometry: OdometryConfig,
    /// State machine and controllers (track, end-of-row lengths and row count are filled in from the robot,
    /// the camera and the field unless `keep_nav` is set).
    pub nav: NavConfig,
    /// Use `nav` exactly as given.
    pub keep_nav: bool,
    /// Tell the state machine how many rows the field has (the run ends after the last one); otherwise the
    /// thesis's behaviour: search after the last turn and stop on the search timeout.
    pub rows_known: bool,
    /// Vision.
    pub vision: VisionConfig,
    /// Wheel limits.
    pub limits: WheelLimits,
    /// Control rate (Hz).
    pub control_hz: f64,
    /// Stop after this much simulated time (s).
    pub max_sim_s: f64,
    /// Record an MCAP file here.
    pub record: Option<PathBuf>,
    /// Camera frames per second written to the recording (all other messages at full rate).
    pub record_image_hz: f64,
    /// Record every camera frame (for `rowpilot replay`).
    pub record_all_images: bool,
}

impl Default for RunConfig {
    fn default() -> Self {
        RunConfig {
            robot: "dogmatix".into(),
            field_name: "carrot".into(),
            field: FieldSpec::default(),
            seed: 1,
            sim: SimOptions::default(),
            filter: RowFilterConfig::default(),
            odometry: OdometryConfig::default(),
            nav: NavConfig::default(),
            keep_nav: false,
            rows_known: true,
            vision: VisionConfig::default(),
            limits: WheelLimits::default(),
            control_hz: 60.0,
            max_sim_s: 1800.0,
            record: None,
            record_image_hz: 2.0,
            record_all_images: false,
        }
    }
}

/// One sample of the run for plots.
#[derive(Clone, Copy, Debug, serde::Serialize)]
pub struct Sample {
    /// Time (s).
    pub t_s: f64,
    /// True pose (world).
    pub x_m: f64,
    /// y (m).
    pub y_m: f64,
    /// yaw (rad).
    pub yaw_rad: f64,
    /// State number (1–6).
    pub state: u32,
    /// True lateral error to the nearest followed row (m).
    pub lateral_m: f64,
}

/// A state change of the run.
#[derive(Clone, Debug, serde::Serialize)]
pub struct TransitionRecord {
    /// Time (s).
    pub t_s: f64,
    /// From (state name).
    pub from: String,
    /// To.
    pub to: String,
    /// Why.
    pub reason: String,
}

/// The result of a run (the fields of `summary.json`).
#[derive(Clone, Debug, serde::Serialize)]
pub struct Report {
    /// Robot.
    pub robot: String,
    /// Field.
    pub field: String,
    /// Seed.
    pub seed: u64,
    /// Every row followed to its end and the run finished without an abort or time-out.
    pub success: bool,
    /// Rows (beds) in the field.
    pub rows_total: u32,
    /// Rows followed end to end (ground truth).
    pub rows_completed: u32,
    /// Lateral error while following, against ground truth (m).
    pub lateral_rms_m: f64,
    /// Largest |lateral error| while following (m).
    pub lateral_max_m: f64,
    /// Mean |lateral error| while following (m).
    pub lateral_mean_m: f64,
    /// Heading error RMS while following (rad).
    pub heading_rms_rad: f64,
    /// Crop plants under a wheel or the caster.
    pub crop_damage: u64,
    /// Of which under the caster.
    pub crop_damage_caster: u64,
    /// Crop plants in the field.
    pub crop_plants: u64,
    /// Headland turns made.
    pub turns: u32,
    /// How the run ended.
    pub end_reason: String,
    /// Simulated time (s).
    pub sim_time_s: f64,
    /// Wall-clock time (s).
    pub wall_time_s: f64,
    /// Real-time factor sim/wall.
    pub rtf: f64,
    /// Camera frames processed by the vision node.
    pub frames: u64,
    /// Frames with a valid centre row.
    pub detections: u64,
    /// Mean vision time per frame (ms).
    pub vision_ms_mean: f64,
    /// Every state change.
    pub transitions: Vec<TransitionRecord>,
    /// Entries into rows (lateral / heading error when following began).
    pub row_entries: Vec<rowpilot_sim::score::RowEntry>,
    /// Trajectory samples (10 Hz).
    #[serde(skip)]
    pub samples: Vec<Sample>,
}

/// Why a run could not start or record.
#[derive(Debug, thiserror::Error)]
pub enum RunError {
    /// Simulator set-up.
    #[error(transparent)]
    Sim(#[from] rowpilot_sim::SimError),
    /// Robot description.
    #[error(transparent)]
    Urdf(#[from] rowpilot_sim::urdf::UrdfError),
    /// Recording.
    #[error("recording: {0}")]
    Log(#[from] rowpilot_log::LogError),
    /// A configuration value.
    #[error("configuration: {0}")]
    Config(String),
    /// The bus (multi-process runs).
    #[error("bus: {0}")]
    Bus(String),
    /// A camera source (device, video, folder, recording).
    #[error("camera: {0}")]
    Camera(String),
}

impl RunError {
    /// Wrap a bus error.
    pub fn from_bus(e: rowpilot_bus::BusError) -> Self {
        RunError::Bus(e.to_string())
    }
}

/// d_c of (5.7), the shortest visible row our detector reports on these cameras (m, as the detector measures
/// the plant evidence along the row). Measured on rendered frames of both robots approaching a row's end
/// (`cargo test --release -p rowpilot-nodes --test vision_node -- --ignored --nocapture`): with 0.7 m or more
/// of the row in view its direction is within 0.4°, with 0.4–0.6 m it is 1.1–1.8° off, which steered the
/// robots off the row's last metres; the detector's measure runs ~0.1 m short of the nominal view, so 0.5 m
/// keeps the good frames and drops the bad. (The thesis's 0.3 m was its Hough minimum line length.)
pub const MIN_ROW_LENGTH_M: f64 = 0.5;

/// What every node derives from the run configuration, identically in every process: the robot model, the
/// camera model, the contact geometry, and the state machine and odometry configured for them.
#[derive(Clone, Debug)]
pub struct Setup {
    /// The robot.
    pub model: rowpilot_sim::urdf::RobotModel,
    /// The camera (optical frame in base_link).
    pub camera: rowpilot_vision::geometry::PinholeCamera,
    /// Contact geometry.
    pub geometry: rowpilot_control::RobotGeometry,
    /// State machine configuration.
    pub nav: NavConfig,
    /// Odometry configuration.
    pub odometry: OdometryConfig,
    /// The vision node's configuration (d_c from the state machine unless given).
    pub vision: VisionConfig,
}

impl Setup {
    /// Derive the set-up of `config`.
    pub fn new(config: &RunConfig) -> Result<Self, RunError> {
        let model = rowpilot_sim::load_robot(&config.robot)?;
        let geometry = model.geometry();
        config
            .sim
            .camera
            .validate()
            .map_err(|(k, m)| RunError::Config(format!("{k}: {m}")))?;
        let link = model
            .link_pose("camera_link")
            .expect("checked by the URDF loader");
        let camera = rowpilot_sim::render::camera_model(&config.sim.camera, &link);
        let mut nav = config.nav;
        if !config.keep_nav {
            nav.track_m = geometry.track_m;
            // d_b of (5.7): the ground seen at the bottom centre of the image.
            let (w, h) = (config.sim.camera.width, config.sim.camera.height);
            let d_b = camera
                .pixel_to_ground([w as f64 / 2.0, h as f64 - 1.0])
                .map(|g| g[0])
                .unwrap_or(0.8)
                .max(0.0);
            nav.end_of_row =
                rowpilot_control::EndOfRowConfig::for_robot(&geometry, d_b, MIN_ROW_LENGTH_M, 0.2);
            nav.rows = config.rows_known.then_some(config.field.beds);
        }
        nav.validate()
            .map_err(|e| RunError::Config(format!("nav: {e}")))?;
        config
            .filter
            .validate()
            .map_err(|e| RunError::Config(format!("filter: {e}")))?;
        let mut odometry = config.odometry;
        odometry.drive = rowpilot_estimation::DiffDrive {
            wheel_radius_m: geometry.wheel_radius_m,
            track_m: geometry.track_m,
        };
        odometry
            .validate()
            .map_err(|e| RunError::Config(format!("odometry: {e}")))?;
        let mut vision = config.vision.clone();
        vision.min_row_length_m = vision
            .min_row_length_m
            .or(Some(nav.end_of_row.min_line_length_m));
        Ok(Setup {
            model,
            camera,
            geometry,
            nav,
            odometry,
            vision,
        })
    }

    /// The simulator of `config` with this robot, at the field's start pose.
    pub fn simulator(&self, config: &RunConfig) -> Result<Sim, RunError> {
        Ok(Sim::with_options(
            self.model.clone(),
            &config.field,
            config.seed,
            config.sim.clone(),
            None,
        )?)
    }
}

fn state_name(code: u32) -> &'static str {
    rowpilot_msgs::NavStateCode::from_code(code)
        .map(|s| s.label())
        .unwrap_or("unknown")
}

/// The state number (1–6) of a state label as written in [`TransitionRecord`].
pub fn state_code(label: &str) -> String {
    rowpilot_msgs::NavStateCode::ALL
        .iter()
        .find(|s| s.label() == label)
        .map(|s| s.code().to_string())
        .unwrap_or_else(|| "?".into())
}

fn reason_name(r: Reason) -> &'static str {
    rowpilot_msgs::ReasonCode::from_code(r.code())
        .map(|s| s.label())
        .unwrap_or("unknown")
}

/// Run the whole system on a simulated field. `progress(fraction, sim_time_s)` is called about once per
/// simulated second; `stop()` is polled every tick (Ctrl-C): a stopped run still returns its report and leaves
/// a complete recording.
pub fn run(
    config: &RunConfig,
    progress: &mut dyn FnMut(f64, f64),
    stop: &dyn Fn() -> bool,
) -> Result<Report, RunError> {
    let wall = std::time::Instant::now();
    let setup = Setup::new(config)?;
    let mut sim = setup.simulator(config)?;
    let (camera, geometry, nav, odom_cfg) =
        (setup.camera, setup.geometry, setup.nav, setup.odometry);
    let use_gyro = odom_cfg.gyro_weight > 0.0;

    let mut vision = VisionNode::new(setup.vision.clone(), camera);
    let mut filter = FilterNode::new(config.filter.clone());
    let mut odometry = OdometryNode::new(odom_cfg);
    let mut controller = ControllerNode::new(
        nav,
        config.limits,
        geometry.wheel_radius_m,
        geometry.track_m,
    );
    let mut recorder = match &config.record {
        Some(p) => Some(Recorder::create(
            p,
            rowpilot_log::RecorderOptions::default(),
        )?),
        None => None,
    };

    let dt = 1.0 / config.control_hz;
    let frame_period = 1.0 / config.sim.camera.rate_hz;
    let record_period = 1.0 / config.record_image_hz.max(1e-3);
    let (w, h) = sim.image_size();
    let mut img = sim.image_buffer();
    let mut cmd = WheelCommand::default();
    let (mut next_frame, mut next_record, mut next_sample, mut next_progress) =
        (0.0, 0.0, 0.0, 1.0);
    let (mut frames, mut detections, mut vision_s) = (0u64, 0u64, 0.0f64);
    let mut transitions = vec![];
    let mut samples = vec![];
    let mut turns = 0u32;
    let mut state = NavState::Start;
    let mut end_reason = "time limit".to_string();
    let expected_s =
        (config.field.row_length_m + 8.0) * config.field.beds as f64 / nav.speed_mps.max(0.05);
    let start_world = sim.pose();
    loop {
        if stop() {
            end_reason = "interrupted".into();
            break;
        }
        sim.step(cmd, dt);
        let t = sim.time_s();
        let t_ns = (t * 1e9).round() as u64;
        let r = *sim.readings();
        let ws = WheelSpeeds {
            stamp_ns: t_ns,
            left_radps: r.wheel_speeds_rad_s[0],
            right_radps: r.wheel_speeds_rad_s[1],
        };
        let odom = odometry.on_wheel_speeds(&ws, use_gyro.then_some(r.gyro_z_rad_s));
        filter.on_odometry(&odom);
        let mut row_pose = None;
        if t + 1e-9 >= next_frame {
            next_frame += frame_period;
            sim.render(&mut img);
            let header = crate::nodes::rgb_frame_header(t_ns, frames, w as u32, h as u32);
            let t0 = std::time::Instant::now();
            let rp = vision.process(&header, &img);
            vision_s += t0.elapsed().as_secs_f64();
            frames += 1;
            detections += rp.valid as u64;
            let est = filter.on_row_pose(&rp, t_ns);
            controller.on_row_estimate(&est);
            if let Some(rec) = recorder.as_mut() {
                rec.write_json("/row/pose", &rp)?;
                rec.write_json("/row/kalman/pose", &est)?;
                if config.record_all_images || t + 1e-9 >= next_record {
                    next_record += record_period;
                    rec.write_image("/camera/image_raw", &header, &img)?;
                    let d = vision.detection();
                    let rows: Vec<[f64; 4]> = d.rows.iter().map(|s| s.to_array()).collect();
                    rec.write_row_annotations(
                        "/camera/rows",
                        t_ns,
                        &rows,
                        d.center.map(|c| c.to_array()),
                    )?;
                }
            }
            row_pose = Some(rp);
        }
        let out = controller.step(&odom, false);
        filter.on_nav_state(&out.state);
        vision.on_nav_state(&out.state);
        cmd = WheelCommand {
            left_rad_s: out.wheels.left_radps,
            right_rad_s: out.wheels.right_radps,
        };
        state = out.nav.state;
        sim.set_following(state == NavState::FollowRow);
        if let Some(tr) = out.nav.transition {
            if tr.to == NavState::Turn {
                turns += 1;
            }
            transitions.push(TransitionRecord {
                t_s: t,
                from: state_name(tr.from.code()).into(),
                to: state_name(tr.to.code()).into(),
                reason: reason_name(tr.reason).into(),
            });
        }
        let truth = sim.truth();
        if let Some(rec) = recorder.as_mut() {
            let p = Pose2::new(odom.x_m, odom.y_m, odom.yaw_rad);
            rec.write_transform(t_ns, Frame::Odom, Frame::BaseLink, &p.to_pose3())?;
            rec.write_transform(t_ns, Frame::Map, Frame::Odom, &start_world.to_pose3())?;
            rec.write_json("/odom", &odom)?;
            rec.write_json("/controller_inputs", &out.command)?;
            rec.write_json("/wheel_commands", &out.wheels)?;
            rec.write_json("/nav/state", &out.state)?;
            let gt = ground_truth_msg(t_ns, &truth, sim.counts());
            rec.write_json("/sim/ground_truth", &gt)?;
            rec.write_pose("/sim/pose", t_ns, Frame::Map, &truth.pose.to_pose3())?;
        }
        let _ = row_pose;
        if t + 1e-9 >= next_sample {
            next_sample += 0.1;
            samples.push(Sample {
                t_s: t,
                x_m: truth.pose.x,
                y_m: truth.pose.y,
                yaw_rad: truth.pose.yaw,
                state: state.code(),
                lateral_m: truth.lateral_m,
            });
        }
        if t >= next_progress {
            next_progress += 1.0;
            progress((t / expected_s).min(0.99), t);
        }
        if state.is_final() {
            end_reason = reason_name(out.nav.reason).into();
            break;
        }
        if t >= config.max_sim_s {
            break;
        }
    }
    if let Some(rec) = recorder {
        rec.finish()?;
    }
    progress(1.0, sim.time_s());
    let wall_s = wall.elapsed().as_secs_f64();
    let finished = state == NavState::Done;
    let mut report = finish_report(
        config,
        &sim,
        finished,
        turns,
        end_reason,
        wall_s,
        transitions,
        samples,
    );
    report.frames = frames;
    report.detections = detections;
    report.vision_ms_mean = 1e3 * vision_s / frames.max(1) as f64;
    Ok(report)
}

/// The ground-truth message of the simulator's state now (with `Sim::counts`).
pub fn ground_truth_msg(
    t_ns: u64,
    truth: &rowpilot_sim::score::Truth,
    (crop_damage, rows_completed): (u64, u32),
) -> GroundTruth {
    GroundTruth {
        stamp_ns: t_ns,
        x_m: truth.pose.x,
        y_m: truth.pose.y,
        yaw_rad: truth.pose.yaw,
        lateral_error_m: truth.lateral_m,
        heading_error_rad: truth.heading_rad,
        row_index: truth.row as i32,
        crop_damage: crop_damage.min(u32::MAX as u64) as u32,
        rows_completed,
        reserved: 0,
    }
}

/// The report of a finished run from the simulator's scores (`finished`: the state machine reached Done).
#[allow(clippy::too_many_arguments)]
pub fn finish_report(
    config: &RunConfig,
    sim: &Sim,
    finished: bool,
    turns: u32,
    end_reason: String,
    wall_s: f64,
    transitions: Vec<TransitionRecord>,
    samples: Vec<Sample>,
) -> Report {
    let s = sim.summary();
    Report {
        robot: config.robot.clone(),
        field: config.field_name.clone(),
        seed: config.seed,
        success: finished && s.rows_completed == s.rows_total,
        rows_total: s.rows_total,
        rows_completed: s.rows_completed,
        lateral_rms_m: s.lateral_rms_m,
        lateral_max_m: s.lateral_max_m,
        lateral_mean_m: s.lateral_mean_m,
        heading_rms_rad: s.heading_rms_rad,
        crop_damage: s.crop_damage,
        crop_damage_caster: s.crop_damage_caster,
        crop_plants: s.crop_plants,
        turns,
        end_reason,
        sim_time_s: sim.time_s(),
        wall_time_s: wall_s,
        rtf: sim.time_s() / wall_s.max(1e-9),
        frames: 0,
        detections: 0,
        vision_ms_mean: 0.0,
        transitions,
        row_entries: s.row_entries,
        samples,
    }
}
