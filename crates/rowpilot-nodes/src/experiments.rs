//! The thesis's simulation experiments (chapter 6) and the appendix-B paper's comparison, reproduced with our
//! simulator and our nodes, on both robots; each returns tables (our numbers next to the thesis's), series for
//! CSV files and plots, and notes. `rowpilot experiment <name>|all --out DIR` writes them.
//!
//! - `6.1` row controller (3.11) with the gains (6.1): from (0, 0, 0) to y = 1.5 and from (0, 2, π/3) to
//!   y = 0.5, on the kinematic model (3.1) and on the simulated robots (rapier, ramped motors), with the line
//!   error from ground truth.
//! - `6.2` Table 6.1 (line pose from the camera alone at three poses) and 6.2.2 (following a single green line
//!   with the camera, from (0, −2, π/4), the thesis's Fig. 6.4).
//! - `6.3` following the middle row with Method 1 and Method 2 (5.5) and with our detector, without the
//!   Kalman filter (the filter passes the measurements through).
//! - `6.4` the same with the Kalman filter: R of (6.2) for Method 1, (6.3) for Method 2 and ours.
//! - `6.5` the full field with the 4-state machine, both robots.
//! - `8.3` the field without visible plants: dark furrows by the inverse adaptive threshold (8.1).
//! - `fig8` the paper's figure eight: every controller, slow and fast motor dynamics (paper Fig. 8).
//! - `sim-vs-real` the detector on rendered frames of every preset, scored like the real CRDLD images
//!   (success@(5°, 20 px) of the centre row on 512 × 512 frames, no camera knowledge), with CRDLD-format label
//!   images so `tests/bench/sim_vs_real.py` scores them with the CRDLD evaluator itself, next to CRDLD.

use crate::nodes::{VisionConfig, VisionMethod};
use crate::run::{Report, RunConfig, RunError, Sample, run};
use rowpilot_control::wheels::{WheelLimits, wheels_from_twist};
use rowpilot_control::{RowController, line_error};
use rowpilot_core::{Line2, Pose2};
use rowpilot_estimation::RowFilterConfig;
use rowpilot_sim::{FieldSpec, Sim, SimOptions, WheelCommand, load_robot};

/// Every experiment, in order.
pub const ALL: &[&str] = &[
    "6.1",
    "6.2",
    "6.3",
    "6.4",
    "6.5",
    "8.3",
    "fig8",
    "sim-vs-real",
];

/// A table of the report.
#[derive(Clone, Debug, Default)]
pub struct Table {
    /// Caption.
    pub title: String,
    /// Column headers.
    pub columns: Vec<String>,
    /// Cells.
    pub rows: Vec<Vec<String>>,
}

/// A data series (one CSV file).
#[derive(Clone, Debug, Default)]
pub struct Series {
    /// File stem.
    pub name: String,
    /// Column names.
    pub columns: Vec<String>,
    /// Rows.
    pub data: Vec<Vec<f64>>,
}

/// A plot: one or more series, y against x, on one PNG.
#[derive(Clone, Debug)]
pub struct Plot {
    /// File stem.
    pub name: String,
    /// What it shows (for the report).
    pub caption: String,
    /// Indices into [`Experiment::series`].
    pub series: Vec<usize>,
    /// Column of x.
    pub x: usize,
    /// Column of y.
    pub y: usize,
    /// Horizontal reference lines (e.g. the target line y = 1.5).
    pub hlines: Vec<f64>,
}

/// What an experiment produced.
#[derive(Clone, Debug, Default)]
pub struct Experiment {
    /// Name (`6.1`).
    pub name: String,
    /// Title.
    pub title: String,
    /// Tables.
    pub tables: Vec<Table>,
    /// Series.
    pub series: Vec<Series>,
    /// Plots.
    pub plots: Vec<Plot>,
    /// Full-system runs (for trajectory plots), with their field.
    pub runs: Vec<(String, FieldSpec, Report)>,
    /// Notes (what is compared, what differs from the thesis).
    pub notes: Vec<String>,
    /// Other files to write: path relative to the experiment's folder, and the bytes.
    pub files: Vec<(String, Vec<u8>)>,
}

fn f(v: f64, digits: usize) -> String {
    format!("{v:.digits$}")
}

/// Run one experiment; `quick` shortens the runs (for CI).
pub fn run_experiment(name: &str, quick: bool) -> Result<Experiment, RunError> {
    match name {
        "6.1" => exp_6_1(quick),
        "6.2" => exp_6_2(quick),
        "6.3" => exp_rows(false, quick),
        "6.4" => exp_rows(true, quick),
        "6.5" => exp_6_5(quick),
        "8.3" => exp_8_3(quick),
        "fig8" => Ok(exp_fig8(quick)),
        "sim-vs-real" => exp_sim_vs_real(quick),
        other => Err(RunError::Config(format!(
            "unknown experiment `{other}` (known: {}, all)",
            ALL.join(", ")
        ))),
    }
}

/// Metrics of a line approach: the approach angle while far, the overshoot past the line, the settling time.
fn approach_metrics(trace: &[[f64; 6]]) -> (f64, f64, f64) {
    let d0 = trace.first().map(|r| r[4]).unwrap_or(0.0);
    // trace: t, x, y, yaw, d, θ. θ while |d| > 0.6 m (tanh(k3·d) > 0.995) after the first 3 s.
    let far: Vec<f64> = trace
        .iter()
        .filter(|r| r[4].abs() > 0.6 && r[0] > 3.0)
        .map(|r| r[5].abs().to_degrees())
        .collect();
    let approach = if far.is_empty() {
        f64::NAN
    } else {
        far.iter().sum::<f64>() / far.len() as f64
    };
    // Overshoot: the largest excursion on the far side of the line (d changes sign from d0's).
    let overshoot = trace
        .iter()
        .map(|r| if r[4] * d0 < 0.0 { r[4].abs() } else { 0.0 })
        .fold(0.0, f64::max);
    let settle = trace
        .iter()
        .rposition(|r| r[4].abs() > 0.02)
        .map(|i| trace.get(i + 1).map(|r| r[0]).unwrap_or(f64::NAN))
        .unwrap_or(0.0);
    (approach, overshoot, settle)
}

fn kinematic_run(start: Pose2, row: Line2, u: f64, seconds: f64) -> Vec<[f64; 6]> {
    let dt = 0.01;
    rowpilot_control::row::simulate_kinematic(
        &RowController::default(),
        start,
        &row,
        u,
        seconds,
        dt,
    )
    .iter()
    .enumerate()
    .step_by(5)
    .map(|(k, (p, d, t))| [k as f64 * dt, p.x, p.y, p.yaw, *d, *t])
    .collect()
}

/// An empty field with one green line along y = 0 (the thesis's 6.2 set-up), no sun.
pub fn green_line_field() -> FieldSpec {
    FieldSpec::green_line()
}

fn sim_err(e: impl std::fmt::Display) -> RunError {
    RunError::Config(e.to_string())
}

/// Drive a simulated robot with the row controller on `row`, the error from `line_of` (truth or camera).
fn sim_follow(
    robot: &str,
    start: Pose2,
    seconds: f64,
    u: f64,
    mut line_of: impl FnMut(&mut Sim) -> Option<Line2>,
) -> Result<Vec<[f64; 6]>, RunError> {
    let model = load_robot(robot).map_err(sim_err)?;
    let g = model.geometry();
    let mut opts = SimOptions::default();
    opts.camera.noise = 0.0;
    let mut sim =
        Sim::with_options(model, &green_line_field(), 1, opts, Some(start)).map_err(sim_err)?;
    let c = RowController::default();
    let limits = WheelLimits::default();
    let dt = 1.0 / 30.0;
    let (mut last, mut out) = ((0.0, 0.0), vec![]);
    let mut line = None;
    for k in 0..(seconds / dt) as usize {
        if let Some(l) = line_of(&mut sim) {
            line = Some(l);
        }
        let p = sim.pose();
        let truth = line_error(&Line2::new(0.0, 0.0, 0.0), &p).unwrap_or((0.0, 0.0));
        let (d, t) = line.and_then(|l| line_error(&l, &p)).unwrap_or(truth);
        let w = c.omega(d, t, u);
        let req = wheels_from_twist(g.wheel_radius_m, g.track_m, u, w);
        let cmd = limits.apply(req, last, dt);
        last = cmd;
        // The recorded error is against the true line, as the thesis's position plots are.
        out.push([k as f64 * dt, p.x, p.y, p.yaw, truth.0, truth.1]);
        sim.step(
            WheelCommand {
                left_rad_s: cmd.0,
                right_rad_s: cmd.1,
            },
            dt,
        );
    }
    Ok(out)
}

fn series_of(name: &str, trace: &[[f64; 6]]) -> Series {
    Series {
        name: name.into(),
        columns: ["t_s", "x_m", "y_m", "yaw_rad", "d_m", "theta_rad"]
            .map(String::from)
            .to_vec(),
        data: trace.iter().map(|r| r.to_vec()).collect(),
    }
}

fn exp_6_1(quick: bool) -> Result<Experiment, RunError> {
    let mut e = Experiment {
        name: "6.1".into(),
        title: "Line following controller (thesis 6.1, Figs. 6.1–6.2)".into(),
        ..Default::default()
    };
    let seconds = if quick { 25.0 } else { 40.0 };
    let mut table = Table {
        title: "Approach angle, overshoot and settling, u = 0.3 m/s, gains (6.1)".into(),
        columns: [
            "start → line",
            "model",
            "approach angle (°)",
            "thesis",
            "overshoot (cm)",
            "within 2 cm of the line after (s)",
        ]
        .map(String::from)
        .to_vec(),
        rows: vec![],
    };
    let cases = [
        (
            "fig6_1",
            Pose2::new(0.0, 0.0, 0.0),
            1.5,
            "(0, 0, 0) → y = 1.5",
        ),
        (
            "fig6_2",
            Pose2::new(0.0, 2.0, std::f64::consts::FRAC_PI_3),
            0.5,
            "(0, 2, π/3) → y = 0.5",
        ),
    ];
    for (tag, start, y_line, label) in cases {
        let row = Line2::new(0.0, y_line, 0.0);
        let mut idx = vec![];
        let kin = kinematic_run(start, row, 0.3, seconds);
        let mut runs = vec![("kinematic (3.1)".to_string(), kin)];
        for robot in ["dogmatix", "asterix"] {
            // The simulated field's line is y = 0: shift the start so the target line is y = 0.
            let shifted = Pose2::new(start.x, start.y - y_line, start.yaw);
            let mut tr = sim_follow(robot, shifted, seconds, 0.3, |_| None)?;
            for r in tr.iter_mut() {
                r[2] += y_line;
            }
            runs.push((format!("{robot} (rapier)"), tr));
        }
        for (model, tr) in &runs {
            let (a, o, s) = approach_metrics(tr);
            table.rows.push(vec![
                label.into(),
                model.clone(),
                f(a, 2),
                "15 (sin⁻¹ k₂), \"very little overshoot\"".into(),
                f(o * 100.0, 2),
                if s.is_finite() {
                    f(s, 1)
                } else {
                    "not within the run".into()
                },
            ]);
            idx.push(e.series.len());
            let name = format!("{tag}_{}", model.split(' ').next().unwrap_or("run"));
            e.series.push(series_of(&name, tr));
        }
        e.plots.push(Plot {
            name: format!("{tag}_y_of_x"),
            caption: format!("{label}: y (m) against x (m); kinematic, Dogmatix, Asterix"),
            series: idx.clone(),
            x: 1,
            y: 2,
            hlines: vec![y_line],
        });
        e.plots.push(Plot {
            name: format!("{tag}_theta_of_t"),
            caption: format!(
                "{label}: θ (rad) against t (s); the approach angle is sin⁻¹(k₂) = 0.262"
            ),
            series: idx,
            x: 0,
            y: 5,
            hlines: vec![-0.2618, 0.2618],
        });
    }
    e.tables.push(table);
    e.notes.push(
        "d is the distance to the line (3.15–3.17), positive to the left; θ = ψ − α. The simulated robots add \
         the motors' acceleration ramp and the wheel limits to the kinematic model, so the turn-in is slower."
            .into(),
    );
    Ok(e)
}

fn green_pixels(img: &[u8], w: usize) -> Vec<[f64; 2]> {
    img.chunks_exact(3)
        .enumerate()
        .filter(|(_, p)| 2 * p[1] as i32 - p[0] as i32 - p[2] as i32 > 100)
        .map(|(i, _)| [(i % w) as f64, (i / w) as f64])
        .collect()
}

/// The green line from the camera alone, in the world (through the simulator's exact pose, as the thesis).
fn camera_line(sim: &mut Sim, img: &mut [u8]) -> Option<Line2> {
    let (w, _) = sim.image_size();
    sim.render(img);
    let cam = *sim.camera();
    let ground: Vec<[f64; 2]> = green_pixels(img, w)
        .iter()
        .filter_map(|p| cam.pixel_to_ground(*p))
        .collect();
    if ground.len() < 50 {
        return None;
    }
    let (c, d) = rowpilot_vision::lines::fit_tls(ground.iter().map(|g| (g[0], g[1], 1.0)))?;
    Some(Line2::new(c[0], c[1], d[1].atan2(d[0])).transformed(&sim.pose()))
}

fn exp_6_2(quick: bool) -> Result<Experiment, RunError> {
    let mut e = Experiment {
        name: "6.2".into(),
        title: "Identifying and following a single line (thesis 6.2, Table 6.1, Fig. 6.4)".into(),
        ..Default::default()
    };
    let thesis = [("0.8", "0.8"), ("0.2", "7.4"), ("1.4", "5.3")];
    let mut table = Table {
        title: "Table 6.1: the line y = 0 from the camera alone (least squares on the ground-mapped pixels)".into(),
        columns: [
            "robot pose (x, y, ψ)",
            "robot",
            "angle error (°)",
            "thesis (°)",
            "distance error (cm)",
            "thesis (cm)",
        ]
        .map(String::from)
        .to_vec(),
        rows: vec![],
    };
    let poses = [
        ("(0, 0, 0)", Pose2::new(0.0, 0.0, 0.0)),
        ("(0, 0.5, 0)", Pose2::new(0.0, 0.5, 0.0)),
        (
            "(0, −2.0, π/4)",
            Pose2::new(0.0, -2.0, std::f64::consts::FRAC_PI_4),
        ),
    ];
    for robot in ["dogmatix", "asterix"] {
        for (k, (label, pose)) in poses.iter().enumerate() {
            let model = load_robot(robot).map_err(sim_err)?;
            let mut opts = SimOptions::default();
            opts.camera.noise = 0.0;
            let mut sim = Sim::with_options(model, &green_line_field(), 1, opts, Some(*pose))
                .map_err(sim_err)?;
            sim.step(WheelCommand::default(), 0.5);
            let mut img = sim.image_buffer();
            let cells = match camera_line(&mut sim, &mut img) {
                Some(line) => {
                    let p = sim.pose();
                    let ang = rowpilot_core::angle::undirected_diff(line.yaw, 0.0).to_degrees();
                    let y_at = line.point.y + (p.x - line.point.x) * line.yaw.tan();
                    (f(ang.abs(), 3), f((y_at * 100.0).abs(), 2))
                }
                None => ("not seen".into(), "not seen".into()),
            };
            table.rows.push(vec![
                (*label).into(),
                robot.into(),
                cells.0,
                thesis[k].0.into(),
                cells.1,
                thesis[k].1.into(),
            ]);
        }
    }
    e.tables.push(table);
    // 6.2.2: following the line with the camera from (0, −2, π/4).
    let seconds = if quick { 35.0 } else { 45.0 };
    let mut follow = Table {
        title: "6.2.2: following the line with the camera from (0, −2, π/4), u = 0.3 m/s".into(),
        columns: [
            "robot",
            "approach angle (°)",
            "overshoot (cm)",
            "distance RMS in the last 5 s (cm)",
        ]
        .map(String::from)
        .to_vec(),
        rows: vec![],
    };
    let mut idx = vec![];
    for robot in ["dogmatix", "asterix"] {
        let mut img = vec![0u8; 640 * 480 * 3];
        let tr = sim_follow(
            robot,
            Pose2::new(0.0, -2.0, std::f64::consts::FRAC_PI_4),
            seconds,
            0.3,
            |sim| {
                if img.len() != sim.image_buffer().len() {
                    img = sim.image_buffer();
                }
                camera_line(sim, &mut img)
            },
        )?;
        let (a, o, _) = approach_metrics(&tr);
        let last: Vec<f64> = tr
            .iter()
            .filter(|r| r[0] > seconds - 5.0)
            .map(|r| r[4])
            .collect();
        let rms = (last.iter().map(|d| d * d).sum::<f64>() / last.len().max(1) as f64).sqrt();
        follow.rows.push(vec![
            robot.into(),
            f(a, 2),
            f(o * 100.0, 2),
            f(rms * 100.0, 2),
        ]);
        idx.push(e.series.len());
        e.series.push(series_of(&format!("fig6_4_{robot}"), &tr));
    }
    e.tables.push(follow);
    e.plots.push(Plot {
        name: "fig6_4_y_of_x".into(),
        caption: "Fig. 6.4 with the camera: y (m) against x (m), Dogmatix and Asterix".into(),
        series: idx,
        x: 1,
        y: 2,
        hlines: vec![0.0],
    });
    e.notes.push(
        "The thesis's third pose (0, 2.0, π/4) faces away from y = 0 (y to the left, REP-103); its own Fig. 6.4 \
         starts at the mirror image (0, −2, π/4), which is used here. Distance error: the line's y at the robot."
            .into(),
    );
    Ok(e)
}

/// A passthrough "filter": the estimate is the measurement (no smoothing, no gate).
pub fn passthrough_filter() -> RowFilterConfig {
    let mut c = RowFilterConfig {
        q_diag: [1e6; 4],
        r_diag: [1e-6; 4],
        ..RowFilterConfig::default()
    };
    c.gate.enabled = false;
    c
}

fn one_row_field() -> FieldSpec {
    FieldSpec {
        name: "carrot-1bed".into(),
        beds: 1,
        ..FieldSpec::preset("carrot").expect("the carrot preset exists")
    }
}

fn exp_rows(kalman: bool, quick: bool) -> Result<Experiment, RunError> {
    let (name, title) = if kalman {
        (
            "6.4",
            "Row estimation with the Kalman filter (thesis 6.4, Figs. 6.8–6.9)",
        )
    } else {
        (
            "6.3",
            "Identifying and following row crops, no filter (thesis 6.3, Figs. 6.6–6.7)",
        )
    };
    let mut e = Experiment {
        name: name.into(),
        title: title.into(),
        ..Default::default()
    };
    let mut field = one_row_field();
    if quick {
        field.row_length_m = 6.0;
    }
    let mut table = Table {
        title: format!(
            "Following the middle row of one bed ({} m), Dogmatix, u = 0.3 m/s, seed 1",
            field.row_length_m
        ),
        columns: [
            "detector",
            "filter",
            "row followed to its end",
            "lateral RMS on the row (cm)",
            "lateral max on the row (cm)",
            "largest deviation after the row's end, still in state 2 (cm)",
            "heading RMS, state 2 (°)",
            "frames with a row",
        ]
        .map(String::from)
        .to_vec(),
        rows: vec![],
    };
    let mut idx = vec![];
    for (label, method) in [
        ("Method 1", VisionMethod::Method1),
        ("Method 2", VisionMethod::Method2),
        ("ours", VisionMethod::Ours),
    ] {
        let filter = match (kalman, method) {
            (false, _) => passthrough_filter(),
            (true, VisionMethod::Method1) => RowFilterConfig::thesis_sim_method1(),
            (true, _) => RowFilterConfig::thesis_method2(),
        };
        let cfg = RunConfig {
            field_name: field.name.clone(),
            field: field.clone(),
            vision: VisionConfig {
                method,
                ..VisionConfig::for_field(&field)
            },
            filter,
            max_sim_s: if quick { 60.0 } else { 150.0 },
            ..RunConfig::default()
        };
        let r = run(&cfg, &mut |_, _| {}, &|| false)?;
        // The followed row's extent, to split "on the row" from the run-out after its last plant.
        let track = load_robot(&cfg.robot).map_err(sim_err)?.geometry().track_m;
        let fld = rowpilot_sim::Field::generate(&field, cfg.seed, track);
        let x_end = fld
            .rows
            .iter()
            .filter(|r| r.followed)
            .map(|r| r.x1)
            .fold(f64::NEG_INFINITY, f64::max);
        let on: Vec<f64> = r
            .samples
            .iter()
            .filter(|s| s.state == 2 && s.x_m <= x_end)
            .map(|s| s.lateral_m)
            .collect();
        let rms_on = (on.iter().map(|v| v * v).sum::<f64>() / on.len().max(1) as f64).sqrt();
        let max_on = on.iter().fold(0.0f64, |m, v| m.max(v.abs()));
        let after = r
            .samples
            .iter()
            .filter(|s| s.state == 2 && s.x_m > x_end)
            .fold(0.0f64, |m, s| m.max(s.lateral_m.abs()));
        table.rows.push(vec![
            label.into(),
            if kalman {
                if method == VisionMethod::Method1 {
                    "KF, R (6.2)"
                } else {
                    "KF, R (6.3)"
                }
            } else {
                "none"
            }
            .into(),
            if r.rows_completed >= 1 { "yes" } else { "no" }.into(),
            f(rms_on * 100.0, 2),
            f(max_on * 100.0, 2),
            f(after * 100.0, 1),
            f(r.heading_rms_rad.to_degrees(), 2),
            format!("{}/{}", r.detections, r.frames),
        ]);
        idx.push(e.series.len());
        e.series.push(samples_series(
            &format!(
                "{}_{}",
                name.replace('.', "_"),
                label.replace(' ', "").to_lowercase()
            ),
            &r.samples,
        ));
        e.runs.push((label.into(), field.clone(), r));
    }
    e.tables.push(table);
    e.plots.push(Plot {
        name: format!("{}_lateral_of_t", name.replace('.', "_")),
        caption: "Lateral error to the followed row (m, ground truth) against t (s): Method 1, Method 2, ours"
            .into(),
        series: idx,
        x: 0,
        y: 5,
        hlines: vec![0.0],
    });
    e.notes.push(
        "The thesis judged these by eye (\"very small deviations\", \"much smoother\"); here the lateral and \
         heading errors are measured against the simulator's ground truth while following (state 2). Methods 1 \
         and 2 run on the camera image (not the bird's-eye image the thesis used); the row is mapped to \
         base_link through the ground homography (eq. 5.5). After the row's last plant the robot keeps \
         following (state 2) until the end-of-row distance d_r (5.7) is driven without a valid update. That \
         run-out, and the last metres of the row, where the camera (which sees about 2 m ahead) already looks \
         past the last plant, are where the Kalman filter's gate matters most: without it, detections of soil \
         and weeds steer the robot off the line."
            .into(),
    );
    Ok(e)
}

fn samples_series(name: &str, s: &[Sample]) -> Series {
    Series {
        name: name.into(),
        columns: ["t_s", "x_m", "y_m", "yaw_rad", "state", "lateral_m"]
            .map(String::from)
            .to_vec(),
        data: s
            .iter()
            .map(|s| vec![s.t_s, s.x_m, s.y_m, s.yaw_rad, s.state as f64, s.lateral_m])
            .collect(),
    }
}

fn exp_6_5(quick: bool) -> Result<Experiment, RunError> {
    let mut e = Experiment {
        name: "6.5".into(),
        title: "Full system (thesis 6.5, Fig. 6.10, states as Fig. 7.10)".into(),
        ..Default::default()
    };
    let mut field = FieldSpec::preset("carrot").expect("preset");
    if quick {
        field.beds = 2;
        field.row_length_m = 5.0;
    }
    let mut table = Table {
        title: format!(
            "The whole field ({} beds × {} m), seed 1, row count unknown to the state machine (as the thesis)",
            field.beds, field.row_length_m
        ),
        columns: [
            "robot",
            "rows",
            "turns",
            "lateral RMS (cm)",
            "heading RMS (°)",
            "crop damage",
            "end",
            "states",
        ]
        .map(String::from)
        .to_vec(),
        rows: vec![],
    };
    for robot in ["dogmatix", "asterix"] {
        let cfg = RunConfig {
            robot: robot.into(),
            field_name: field.name.clone(),
            field: field.clone(),
            vision: VisionConfig::for_field(&field),
            rows_known: false,
            ..RunConfig::default()
        };
        let r = run(&cfg, &mut |_, _| {}, &|| false)?;
        let mut seq = vec!["1".to_string()];
        for t in &r.transitions {
            let code = crate::run::state_code(&t.to);
            if seq.last() != Some(&code) {
                seq.push(code);
            }
        }
        table.rows.push(vec![
            robot.into(),
            format!("{}/{}", r.rows_completed, r.rows_total),
            r.turns.to_string(),
            f(r.lateral_rms_m * 100.0, 2),
            f(r.heading_rms_rad.to_degrees(), 2),
            format!(
                "{} ({} under the caster)",
                r.crop_damage, r.crop_damage_caster
            ),
            r.end_reason.clone(),
            seq.join(" "),
        ]);
        e.series
            .push(samples_series(&format!("6_5_{robot}"), &r.samples));
        e.runs.push((robot.into(), field.clone(), r));
    }
    e.tables.push(table);
    e.notes.push(
        "The thesis's expected sequence: 1 → 2 → 3 → 4 → 1 → 2 → … and, after the last row, idling in state 1 \
         until the search timeout. Dogmatix's centred caster rides on the middle row by design (thesis 7); \
         Asterix's off-centre caster runs in the wheel track."
            .into(),
    );
    Ok(e)
}

/// Thesis 8.3 (Figs. 8.6–8.7): the field with almost no visible plants, rows found as the darker furrows by
/// the inverse adaptive threshold (8.1), the whole field with the state machine.
fn exp_8_3(quick: bool) -> Result<Experiment, RunError> {
    use rowpilot_vision::plants::Evidence;
    let mut e = Experiment {
        name: "8.3".into(),
        title: "The field without plants: inverse adaptive threshold (thesis 8.3, Figs. 8.6–8.7)"
            .into(),
        ..Default::default()
    };
    let mut field = FieldSpec::preset("furrows").expect("preset");
    if quick {
        field.beds = 2;
        field.row_length_m = 5.0;
    }
    let mut table = Table {
        title: format!(
            "The `furrows` field ({} beds × {} m, plants at growth {}: too small to see), seed 1",
            field.beds, field.row_length_m, field.plants.growth
        ),
        columns: [
            "robot",
            "detector",
            "evidence",
            "filter",
            "success",
            "rows",
            "lateral RMS (cm)",
            "heading RMS (°)",
            "crop damage",
            "frames with a row",
        ]
        .map(String::from)
        .to_vec(),
        rows: vec![],
    };
    let runs: [(&str, &str, VisionMethod, Evidence); 5] = [
        (
            "asterix",
            "Method 2",
            VisionMethod::Method2,
            Evidence::DarkRows,
        ),
        ("asterix", "ours", VisionMethod::Ours, Evidence::DarkRows),
        (
            "dogmatix",
            "Method 2",
            VisionMethod::Method2,
            Evidence::DarkRows,
        ),
        ("dogmatix", "ours", VisionMethod::Ours, Evidence::DarkRows),
        ("asterix", "ours", VisionMethod::Ours, Evidence::Exg),
    ];
    for (robot, label, method, evidence) in runs {
        let mut vision = VisionConfig {
            method,
            ..VisionConfig::for_field(&field)
        };
        vision.vp.evidence = evidence;
        vision.thesis.evidence = evidence;
        let filter = if method == VisionMethod::Method2 {
            RowFilterConfig::thesis_method2()
        } else {
            RowFilterConfig::default()
        };
        let cfg = RunConfig {
            robot: robot.into(),
            field_name: field.name.clone(),
            field: field.clone(),
            vision,
            filter,
            max_sim_s: if quick { 120.0 } else { 600.0 },
            ..RunConfig::default()
        };
        let r = run(&cfg, &mut |_, _| {}, &|| false)?;
        let ev = match evidence {
            Evidence::Exg => "ExG (plants)",
            Evidence::DarkRows => "dark rows (8.1)",
            Evidence::Histogram => "histogram backprojection (5.4)",
            Evidence::Learned => "learned (rownet)",
            Evidence::Auto => "auto (ExG with the camera's horizon)",
            Evidence::ExgOrLearned => "ExG, learned where ExG is weak",
        };
        table.rows.push(vec![
            robot.into(),
            label.into(),
            ev.into(),
            if method == VisionMethod::Method2 {
                "KF, R (6.3)".into()
            } else {
                "KF (default)".into()
            },
            if r.success { "yes" } else { "no" }.into(),
            format!("{}/{}", r.rows_completed, r.rows_total),
            f(r.lateral_rms_m * 100.0, 2),
            f(r.heading_rms_rad.to_degrees(), 2),
            r.crop_damage.to_string(),
            format!("{}/{}", r.detections, r.frames),
        ]);
        let stem = format!(
            "8_3_{robot}_{}_{}",
            label.replace(' ', "").to_lowercase(),
            if evidence == Evidence::Exg {
                "exg"
            } else {
                "dark"
            }
        );
        e.series.push(samples_series(&stem, &r.samples));
        e.runs.push((stem.clone(), field.clone(), r));
    }
    e.tables.push(table);
    e.notes.push(
        "Thesis 8.3: in the real field the carrots were too small to see, so the field was recreated in the \
         simulator and the rows found as the darker areas by an inverse adaptive mean threshold with a very \
         large box (8.1), then Method 1 or 2; a whole run with Method 2 and the Kalman filter succeeded \
         (Fig. 8.7). Here the same evidence (on cells: grey mean below the mean of a box of 0.3 × the shorter \
         side by more than C_o grey levels: 10 for Method 2, 14 for ours) feeds Method 2 and our \
         vanishing-point detector. Method 2's Hough needs long straight segments, so bare soil gives it \
         nothing and the end of the row is found. Our detector needs the larger C_o: with 10 the soil texture \
         beyond a row's end still gave dark cells in a comb and it drove on past the end. The last row: the renderer still draws the 3 mm seedlings as 1–2 px specks, and our ExG \
         detector sees them. The thesis warns that direct sunlight may make the furrows no darker than the \
         ridges: that is not modelled (the preset is overcast)."
            .into(),
    );
    Ok(e)
}

fn exp_fig8(quick: bool) -> Experiment {
    use rowpilot_control::paper::compare::{Controller, run as track};
    use rowpilot_control::paper::model::{THETA_FAST, THETA_SLOW};
    use rowpilot_control::paper::trajectory::FigureEight;
    let traj = FigureEight::default();
    let periods = if quick { 2.0 } else { 3.0 };
    let mut table = Table {
        title: format!(
            "Paper (appendix B) Fig. 8: tracking-error RMS on the figure eight, {periods} periods"
        ),
        columns: [
            "controller",
            "slow: RMS (cm)",
            "slow: last period (cm)",
            "fast: RMS (cm)",
            "fast: last period (cm)",
        ]
        .map(String::from)
        .to_vec(),
        rows: vec![],
    };
    for c in Controller::ALL {
        let s = track(c, THETA_SLOW, traj, periods, 0.01);
        let q = track(c, THETA_FAST, traj, periods, 0.01);
        table.rows.push(vec![
            c.name().into(),
            f(100.0 * s.rms_m, 2),
            f(100.0 * s.rms_last_period_m, 2),
            f(100.0 * q.rms_m, 2),
            f(100.0 * q.rms_last_period_m, 2),
        ]);
    }
    Experiment {
        name: "fig8".into(),
        title: "Trajectory-tracking controllers of the appended paper".into(),
        tables: vec![table],
        notes: vec![
            "The paper's qualitative result: the adaptive controllers reduce the error of the kinematic \
             controller when the motor dynamics are slow; with fast dynamics all are close."
                .into(),
        ],
        ..Default::default()
    }
}

/// A line x = a·y + b in image pixels (the CRDLD evaluator's form).
#[derive(Clone, Copy, Debug)]
struct XofY {
    a: f64,
    b: f64,
    y_lowest: f64,
}

impl XofY {
    fn theta_deg(&self) -> f64 {
        self.a.atan().to_degrees()
    }
    fn x(&self, y: f64) -> f64 {
        self.a * y + self.b
    }
}

/// The CRDLD evaluator's centre row: among lines whose lowest point is in the bottom quarter, the one
/// crossing the bottom image row closest to the centre.
fn crdld_center(lines: &[XofY], w: f64, h: f64) -> Option<XofY> {
    let (bottom, xc) = (h - 1.0, (w - 1.0) / 2.0);
    lines
        .iter()
        .filter(|l| l.y_lowest >= 0.75 * h - 1.0)
        .min_by(|p, q| {
            (p.x(bottom) - xc)
                .abs()
                .total_cmp(&(q.x(bottom) - xc).abs())
        })
        .copied()
}

fn exp_sim_vs_real(quick: bool) -> Result<Experiment, RunError> {
    use rowpilot_sim::render::{CameraSpec, camera_model};
    use rowpilot_vision::{RgbView, VpDetector};
    let n = if quick { 6 } else { 60 };
    let (w, h) = (512usize, 512usize);
    let mut e = Experiment {
        name: "sim-vs-real".into(),
        title:
            "Sim versus real: the detector on rendered frames, scored like the real CRDLD images"
                .into(),
        ..Default::default()
    };
    let mut table = Table {
        title: format!(
            "Centre row on {n} rendered 512 × 512 frames per preset (Dogmatix's camera, random poses along \
             the beds: ±8 cm, ±6°), our detector without camera knowledge as on CRDLD"
        ),
        columns: [
            "images",
            "success@(5°,20px) %",
            "missed %",
            "median Δθ (°)",
            "median Δx bottom (px)",
            "p90 Δθ (°)",
            "p90 Δx bottom (px)",
        ]
        .map(String::from)
        .to_vec(),
        rows: vec![],
    };
    let mut all_errors = Series {
        name: "errors".into(),
        columns: ["preset", "frame", "found", "d_theta_deg", "d_bottom_px"]
            .map(String::from)
            .to_vec(),
        data: vec![],
    };
    let robot = load_robot("dogmatix").map_err(sim_err)?;
    let link = robot
        .link_pose("camera_link")
        .ok_or_else(|| RunError::Config("dogmatix has no camera_link".into()))?;
    let options = SimOptions {
        camera: CameraSpec {
            width: w,
            height: h,
            ..CameraSpec::default()
        },
        ..SimOptions::default()
    };
    let camera = camera_model(&options.camera, &link);
    for (pi, preset) in rowpilot_sim::field::PRESETS.iter().enumerate() {
        let spec = FieldSpec::preset(preset).map_err(sim_err)?;
        let vision = VisionConfig::for_field(&spec);
        let mut det = VpDetector::new(vision.vp.clone());
        det.set_histogram(vision.histogram_data.as_ref());
        let track = robot.geometry().track_m;
        let field = rowpilot_sim::Field::generate(&spec, 1, track);
        let beds: Vec<_> = field.followed_rows().cloned().collect();
        let mut rng = 0x9E37_79B9_7F4A_7C15u64 ^ (pi as u64 + 1);
        let mut uniform = move || {
            rng ^= rng << 13;
            rng ^= rng >> 7;
            rng ^= rng << 17;
            (rng >> 11) as f64 / (1u64 << 53) as f64
        };
        let (mut ok, mut missed) = (0usize, 0usize);
        let (mut dths, mut dxs) = (vec![], vec![]);
        for k in 0..n {
            let row = &beds[(uniform() * beds.len() as f64) as usize % beds.len()];
            let x = row.x0 + 0.5 + uniform() * (row.x1 - row.x0 - 3.5).max(0.5);
            let pose = Pose2::new(
                x,
                row.y_at(x) + (uniform() - 0.5) * 0.16,
                row.heading_at(x) + (uniform() - 0.5) * 0.21,
            );
            let mut sim = Sim::with_options(robot.clone(), &spec, 1, options.clone(), Some(pose))
                .map_err(sim_err)?;
            let mut img = sim.image_buffer();
            sim.render(&mut img);
            // Ground truth: every row's centre line, projected; fitted x = a·y + b like the evaluator.
            let (sy, cy) = pose.yaw.sin_cos();
            let mut label = vec![0u8; w * h * 3];
            let mut gt = vec![];
            for r in &field.rows {
                let mut pts = vec![];
                let mut xs = r.x0.max(x - 1.0);
                while xs <= r.x1.min(x + 25.0) {
                    let (dx, dy) = (xs - pose.x, r.y_at(xs) - pose.y);
                    let b = [cy * dx + sy * dy, -sy * dx + cy * dy, 0.0];
                    if let Some(p) = camera.project(b)
                        && (0.0..w as f64).contains(&p[0])
                        && (0.0..h as f64).contains(&p[1])
                    {
                        pts.push(p);
                    }
                    xs += 0.02;
                }
                let (y_lo, y_hi) = pts
                    .iter()
                    .fold((f64::MAX, f64::MIN), |(a, b), p| (a.min(p[1]), b.max(p[1])));
                if pts.len() < 2 || y_hi - y_lo < 12.0 {
                    continue;
                }
                for p in pts.windows(2) {
                    rowpilot_vision::draw::line(
                        &mut label,
                        w,
                        h,
                        [p[0][0], p[0][1], p[1][0], p[1][1]],
                        [255; 3],
                        6,
                    );
                }
                if let Some((a, b)) =
                    rowpilot_vision::lines::fit_x_of_y(pts.iter().map(|p| (p[0], p[1], 1.0)))
                {
                    gt.push(XofY {
                        a,
                        b,
                        y_lowest: y_hi,
                    });
                }
            }
            let d = det
                .detect(RgbView::packed(&img, w, h).map_err(|e| RunError::Config(e.to_string()))?);
            let pred = d.center.and_then(|c| {
                let a = (c.x2 - c.x1) / (c.y2 - c.y1);
                a.is_finite().then(|| XofY {
                    a,
                    b: c.x1 - a * c.y1,
                    y_lowest: c.y1.max(c.y2),
                })
            });
            let truth = crdld_center(&gt, w as f64, h as f64);
            let bottom = h as f64 - 1.0;
            let (found, dth, dx) = match (pred, truth) {
                (Some(p), Some(t)) => (
                    1.0,
                    (p.theta_deg() - t.theta_deg()).abs(),
                    (p.x(bottom) - t.x(bottom)).abs(),
                ),
                _ => (0.0, f64::NAN, f64::NAN),
            };
            if found == 0.0 {
                missed += 1;
            } else {
                dths.push(dth);
                dxs.push(dx);
                if dth <= 5.0 && dx <= 20.0 {
                    ok += 1;
                }
            }
            all_errors
                .data
                .push(vec![pi as f64, k as f64, found, dth, dx]);
            // CRDLD layout: images/N.png, label/N.png, pred/N.json.
            let png = |px: &[u8]| -> Result<Vec<u8>, RunError> {
                let mut out = vec![];
                image::codecs::png::PngEncoder::new(&mut out)
                    .write_image(px, w as u32, h as u32, image::ExtendedColorType::Rgb8)
                    .map_err(|e| RunError::Config(format!("png: {e}")))?;
                Ok(out)
            };
            use image::ImageEncoder;
            e.files
                .push((format!("{preset}/images/{k}.png"), png(&img)?));
            e.files
                .push((format!("{preset}/label/{k}.png"), png(&label)?));
            let seg = |s: &rowpilot_vision::Segment| serde_json::json!(s.to_array());
            let json = serde_json::json!({
                "rows": d.rows.iter().map(seg).collect::<Vec<_>>(),
                "center": d.center.as_ref().map(seg),
                "width": w,
                "height": h,
            });
            e.files.push((
                format!("{preset}/pred/{k}.json"),
                json.to_string().into_bytes(),
            ));
        }
        let q = |v: &mut Vec<f64>, p: f64| {
            if v.is_empty() {
                return f64::NAN;
            }
            v.sort_by(f64::total_cmp);
            v[((v.len() - 1) as f64 * p).round() as usize]
        };
        table.rows.push(vec![
            preset.to_string(),
            n.to_string(),
            f(100.0 * ok as f64 / n as f64, 1),
            f(100.0 * missed as f64 / n as f64, 1),
            f(q(&mut dths, 0.5), 2),
            f(q(&mut dxs, 0.5), 1),
            f(q(&mut dths, 0.9), 2),
            f(q(&mut dxs, 0.9), 1),
        ]);
    }
    table.columns.insert(0, "preset".into());
    e.tables.push(table);
    e.series.push(all_errors);
    e.notes.push(
        "The same detector and configuration as `rowpilot detect` on CRDLD (no horizon, no row spacing: an \
         unknown camera), except the lab's reference histogram. Its score on the real CRDLD images is \
         measured by `tests/bench/crdld.sh` (the README has it); `python3 tests/bench/sim_vs_real.py DIR` scores these \
         frames with the CRDLD evaluator itself and prints both side by side. A preset far above the real \
         score is easier than real fields: the gap is the simulator's realism deficit, in the same metric. \
         The table's own scoring fits the projected row points; the evaluator traces the label images, so \
         on curved rows the two differ by a few frames."
            .into(),
    );
    Ok(e)
}
