//! `rowpilot`: the command line. Thin: parse arguments, load configuration, call into the crates.

use rowpilot_cli::{bench, calibrate, config, detect, experiment, hist, launch, roboteq, simrun};

use clap::{Args, Parser, Subcommand};
use config::SystemConfig;
use rowpilot_bus::{Bus, BusConfig, Ipc};
use std::path::PathBuf;
use std::process::ExitCode;
use std::time::Duration;

/// Camera-guided row following for field robots.
#[derive(Parser, Debug)]
#[command(name = "rowpilot", version, about, long_about = None)]
struct Cli {
    /// System configuration file (default: the embedded sim-assets/config/rowpilot.toml); give it before the
    /// subcommand.
    #[arg(long)]
    config: Option<PathBuf>,
    #[command(subcommand)]
    command: Option<Command>,
}

#[derive(Subcommand, Debug)]
enum Command {
    /// Recordings: inspect and record MCAP files.
    #[command(subcommand)]
    Log(LogCommand),
    /// Detect crop rows in images; writes DIR/STEM.json (and an overlay PNG with --overlay).
    Detect(detect::DetectArgs),
    /// Build a reference hue-saturation histogram from seed clicks, a mask or the green pixels.
    Hist(hist::HistArgs),
    /// Image → ground homography from a chessboard on the ground.
    Calibrate(calibrate::CalibrateArgs),
    /// Per-stage timings of the vision pipelines on frames (JSON), for tests/bench/vs_opencv.py.
    BenchVision(bench::BenchArgs),
    /// Drive a simulated field with the whole system in lock-step and report (the default command).
    Sim(simrun::SimArgs),
    /// Run the system as separate processes over iceoryx2: the four nodes and the simulator.
    Launch {
        /// With the simulator (the real robot's processes are `rowpilot robot`).
        #[arg(long, required = true)]
        sim: bool,
        #[command(flatten)]
        run: simrun::SimArgs,
        #[command(flatten)]
        bus: launch::BusArgs,
    },
    /// Re-run vision, filter and controller on a recording (made with --record-all-images) and check that
    /// every output equals the recorded one. Robot, field and seed default to the summary.json beside it.
    Replay {
        /// The recording.
        file: PathBuf,
        /// Robot (default: from summary.json).
        #[arg(long)]
        robot: Option<String>,
        /// Field preset or TOML file (default: the field name in summary.json, if it is a preset).
        #[arg(long)]
        field: Option<String>,
        /// Seed (default: from summary.json).
        #[arg(long)]
        seed: Option<u64>,
        /// Row count unknown to the state machine (as the run was made with --rows-unknown).
        #[arg(long)]
        rows_unknown: bool,
    },
    /// One pipeline node on the bus: odometry, vision, filter or controller.
    Node {
        /// Which node.
        kind: String,
        #[command(flatten)]
        run: simrun::SimArgs,
        #[command(flatten)]
        bus: launch::BusArgs,
    },
    /// The simulator on the bus (leads the nodes in lock-step; or real time).
    SimNode {
        #[command(flatten)]
        run: simrun::SimArgs,
        #[command(flatten)]
        bus: launch::BusArgs,
    },
    /// Reproduce the thesis's experiments (6.1–6.5) and the paper's comparison: CSV, PNG plots and a
    /// markdown report per experiment.
    Experiment(experiment::ExperimentArgs),
    /// The real robot: camera, motor (Roboteq), vision, filter and controller nodes until Ctrl-C.
    Robot(launch::RobotArgs),
    /// A camera node: publish a V4L2 camera's frames as they come, or a video's, an image folder's or an MCAP
    /// recording's frames at a rate.
    CameraNode(launch::CameraArgs),
    /// The Roboteq MDC2230 motor controller: check the link, or drive the wheels briefly.
    #[command(subcommand)]
    Roboteq(roboteq::RoboteqCommand),
    /// A software MDC2230 on a pseudo-terminal (prints the pty path; runs until Ctrl-C).
    RoboteqEmulator(roboteq::EmulatorArgs),
    /// The motor node: wheel commands and teleop from the bus to the Roboteq; wheel speeds, odometry and
    /// motor status back.
    RoboteqNode(roboteq::NodeArgs),
    /// Check configuration files: parse, validate, and report the first error with file, line and key.
    CheckConfig {
        /// Files to check.
        files: Vec<PathBuf>,
    },
}

#[derive(Subcommand, Debug)]
enum LogCommand {
    /// Topics, message counts, duration and truncation of a recording.
    Info {
        /// The MCAP file.
        file: PathBuf,
        /// Print JSON instead of a table.
        #[arg(long)]
        json: bool,
    },
    /// Record every rowpilot topic of a namespace until Ctrl-C (or --duration).
    Record(RecordArgs),
}

#[derive(Args, Debug)]
struct RecordArgs {
    /// Output file.
    #[arg(long, short)]
    out: PathBuf,
    /// Bus namespace (default: ROWPILOT_NS, then the configuration).
    #[arg(long)]
    ns: Option<String>,
    /// Stop after this many seconds.
    #[arg(long)]
    duration: Option<f64>,
}

fn main() -> ExitCode {
    let cli = Cli::parse();
    rowpilot_bus::init_iceoryx2_logging();
    match run(cli) {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("rowpilot: {e}");
            ExitCode::FAILURE
        }
    }
}

fn run(cli: Cli) -> Result<(), Box<dyn std::error::Error>> {
    let cfg = SystemConfig::load(cli.config.as_deref())?;
    match cli.command {
        None => sim_exit(simrun::run(&simrun::SimArgs::default(), &cfg)?),
        Some(Command::Sim(a)) => sim_exit(simrun::run(&a, &cfg)?),
        Some(Command::Launch { sim: _, run, bus }) => {
            sim_exit(launch::launch(&run, &bus, cli.config.as_deref(), &cfg)?)
        }
        Some(Command::Replay {
            file,
            robot,
            field,
            seed,
            rows_unknown,
        }) => replay(&file, robot, field, seed, rows_unknown, &cfg),
        Some(Command::Node { kind, run, bus }) => launch::node(&kind, &run, &bus, &cfg),
        Some(Command::SimNode { run, bus }) => sim_exit(launch::sim_node(&run, &bus, &cfg)?),
        Some(Command::CheckConfig { files }) => {
            for f in &files {
                SystemConfig::load(Some(f))?;
                println!("{}: ok", f.display());
            }
            Ok(())
        }
        Some(Command::Log(LogCommand::Info { file, json })) => log_info(&file, json),
        Some(Command::Robot(a)) => launch::robot(&a, cli.config.as_deref()),
        Some(Command::CameraNode(a)) => launch::camera_node(&a, &cfg),
        Some(Command::Experiment(a)) => experiment::run(&a).map_err(Into::into),
        Some(Command::Roboteq(c)) => roboteq::run(&c, &cfg).map_err(Into::into),
        Some(Command::RoboteqEmulator(a)) => roboteq::emulator(&a).map_err(Into::into),
        Some(Command::RoboteqNode(a)) => roboteq::node(&a, &cfg).map_err(Into::into),
        Some(Command::Detect(a)) => detect::run(&a),
        Some(Command::Hist(a)) => hist::run(&a),
        Some(Command::BenchVision(a)) => bench::run(&a),
        Some(Command::Calibrate(a)) => calibrate::run(&a),
        Some(Command::Log(LogCommand::Record(a))) => {
            let namespace =
                a.ns.or_else(|| std::env::var("ROWPILOT_NS").ok())
                    .unwrap_or(cfg.bus.namespace.clone());
            let duration = match a.duration {
                Some(d) if d.is_finite() && d > 0.0 => Some(Duration::from_secs_f64(d)),
                Some(d) => {
                    return Err(format!(
                        "--duration must be a positive number of seconds, got {d}"
                    )
                    .into());
                }
                None => None,
            };
            let bus = Bus::<Ipc>::new(&BusConfig {
                node_name: "recorder".into(),
                namespace: namespace.clone(),
            })?;
            let rec = rowpilot_log::Recorder::create(&a.out, cfg.recorder_options())?;
            eprintln!(
                "recording namespace `{namespace}` to {} (Ctrl-C to stop)",
                a.out.display()
            );
            let stats = rowpilot_log::record::run(&bus, rec, duration)?;
            eprintln!(
                "{}: {} messages, stopped: {:?}",
                a.out.display(),
                stats.messages,
                stats.exit
            );
            Ok(())
        }
    }
}

fn replay(
    file: &std::path::Path,
    robot: Option<String>,
    field: Option<String>,
    seed: Option<u64>,
    rows_unknown: bool,
    cfg: &SystemConfig,
) -> Result<(), Box<dyn std::error::Error>> {
    let summary: Option<serde_json::Value> = file
        .parent()
        .map(|d| d.join("summary.json"))
        .and_then(|p| std::fs::read_to_string(p).ok())
        .and_then(|t| serde_json::from_str(&t).ok());
    let from = |k: &str| summary.as_ref().and_then(|s| s.get(k).cloned());
    let mut args = simrun::SimArgs {
        rows_unknown,
        ..Default::default()
    };
    args.robot = robot
        .or_else(|| from("robot").and_then(|v| v.as_str().map(String::from)))
        .unwrap_or(args.robot);
    args.field = field
        .or_else(|| from("field").and_then(|v| v.as_str().map(String::from)))
        .ok_or("no --field and no summary.json beside the recording")?;
    args.seed = seed
        .or_else(|| from("seed").and_then(|v| v.as_u64()))
        .unwrap_or(args.seed);
    let config = simrun::run_config(&args, cfg)?;
    let r = rowpilot_nodes::replay::replay(file, &config)?;
    println!(
        "{}: {} ticks, {} frames, {} messages compared, {} different",
        file.display(),
        r.ticks,
        r.frames,
        r.compared,
        r.differences
    );
    for d in &r.first_differences {
        println!("  {d}");
    }
    if r.differences == 0 {
        Ok(())
    } else {
        Err("record != replay".into())
    }
}

fn sim_exit(success: bool) -> Result<(), Box<dyn std::error::Error>> {
    if success {
        Ok(())
    } else {
        Err("the run did not complete the field (see summary.json)".into())
    }
}

fn log_info(file: &std::path::Path, json: bool) -> Result<(), Box<dyn std::error::Error>> {
    let info = rowpilot_log::read_info(file)?;
    if json {
        let v = serde_json::json!({
            "file": info.file,
            "bytes": info.bytes,
            "messages": info.messages,
            "duration_s": info.duration_s(),
            "start_ns": info.start_ns,
            "end_ns": info.end_ns,
            "truncated": info.truncated,
            "channels": info.channels.iter().map(|c| serde_json::json!({
                "topic": c.topic, "schema": c.schema, "encoding": c.encoding, "count": c.count,
            })).collect::<Vec<_>>(),
        });
        println!("{}", serde_json::to_string_pretty(&v)?);
        return Ok(());
    }
    println!("file:      {} ({} bytes)", info.file.display(), info.bytes);
    println!("messages:  {}", info.messages);
    println!("duration:  {:.3} s", info.duration_s());
    match &info.truncated {
        None => println!("complete:  yes (summary and footer present)"),
        Some(why) => println!("truncated: {why}"),
    }
    println!("{:<28} {:>8}  {:<10} schema", "topic", "count", "encoding");
    for c in &info.channels {
        println!(
            "{:<28} {:>8}  {:<10} {}",
            c.topic, c.count, c.encoding, c.schema
        );
    }
    Ok(())
}
