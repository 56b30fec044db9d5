//! `rowpilot node`, `rowpilot sim-node` and `rowpilot launch --sim`: the system as separate processes over
//! iceoryx2 (like roslaunch). The nodes are the same code `rowpilot sim` runs in one process.

use crate::config::SystemConfig;
use crate::simrun::{SimArgs, install_signals, run_config, stopped, write_report};
use rowpilot_bus::BusConfig;
use rowpilot_nodes::bus_nodes::{Drive, NodeKind, run_node, run_sim_node};
use std::path::PathBuf;
use std::process::{Child, Command};
use std::time::{Duration, Instant};

/// Options shared by the bus commands.
#[derive(clap::Args, Debug, Clone)]
pub struct BusArgs {
    /// Bus namespace (default: ROWPILOT_NS, then the configuration).
    #[arg(long)]
    pub ns: Option<String>,
    /// Free-running in real time instead of lock-step.
    #[arg(long)]
    pub realtime: bool,
}

fn bus_config(a: &BusArgs, cfg: &SystemConfig, name: &str) -> BusConfig {
    let namespace =
        a.ns.clone()
            .or_else(|| std::env::var("ROWPILOT_NS").ok())
            .unwrap_or(cfg.bus.namespace.clone());
    BusConfig {
        node_name: name.into(),
        namespace,
    }
}

fn drive(a: &BusArgs) -> Drive {
    if a.realtime {
        Drive::Realtime
    } else {
        Drive::Lockstep
    }
}

/// `rowpilot node <kind>`.
pub fn node(
    kind: &str,
    sim: &SimArgs,
    bus: &BusArgs,
    cfg: &SystemConfig,
) -> Result<(), Box<dyn std::error::Error>> {
    let kind = NodeKind::from_name(kind)
        .ok_or_else(|| format!("unknown node `{kind}` (odometry, vision, filter, controller)"))?;
    let config = run_config(sim, cfg)?;
    run_node(
        kind,
        &config,
        &bus_config(bus, cfg, kind.name()),
        drive(bus),
    )?;
    Ok(())
}

/// `rowpilot sim-node`: the simulator on the bus; in lock-step it waits for the four nodes.
pub fn sim_node(
    sim: &SimArgs,
    bus: &BusArgs,
    cfg: &SystemConfig,
) -> Result<bool, Box<dyn std::error::Error>> {
    let config = run_config(sim, cfg)?;
    install_signals();
    let report = run_sim_node(&config, &bus_config(bus, cfg, "sim"), drive(bus), &stopped)?;
    let out = sim.out.clone().unwrap_or_else(|| PathBuf::from("."));
    std::fs::create_dir_all(&out)?;
    write_report(&report, &config, &out, false)
}

fn forward(sim: &SimArgs) -> Vec<String> {
    let mut v = vec![
        "--robot".into(),
        sim.robot.clone(),
        "--field".into(),
        sim.field.clone(),
        "--seed".into(),
        sim.seed.to_string(),
    ];
    v.extend(["--max-sim-s".into(), sim.max_sim_s.to_string()]);
    if let Some(s) = sim.speed {
        v.extend(["--speed".into(), s.to_string()]);
    }
    if sim.rows_unknown {
        v.push("--rows-unknown".into());
    }
    v
}

/// `rowpilot launch --sim`: start the four nodes as processes, run the simulator node here, collect.
pub fn launch(
    sim: &SimArgs,
    bus: &BusArgs,
    config_file: Option<&std::path::Path>,
    cfg: &SystemConfig,
) -> Result<bool, Box<dyn std::error::Error>> {
    let config = run_config(sim, cfg)?;
    let ns = bus
        .ns
        .clone()
        .unwrap_or_else(|| format!("launch-{}", std::process::id()));
    let exe = std::env::current_exe()?;
    let mut children: Vec<(NodeKind, Child)> = vec![];
    for kind in NodeKind::ALL {
        let mut c = Command::new(&exe);
        if let Some(f) = config_file {
            c.arg("--config").arg(f);
        }
        c.args(["node", kind.name()])
            .args(forward(sim))
            .args(["--ns", &ns]);
        if bus.realtime {
            c.arg("--realtime");
        }
        children.push((
            kind,
            c.spawn()
                .map_err(|e| format!("cannot start the {} node: {e}", kind.name()))?,
        ));
    }
    if !sim.quiet {
        eprintln!(
            "rowpilot launch: 4 nodes + simulator in namespace `{ns}` ({})",
            if bus.realtime {
                "real time"
            } else {
                "lock-step"
            }
        );
    }
    install_signals();
    let result = run_sim_node(
        &config,
        &BusConfig {
            node_name: "sim".into(),
            namespace: ns.clone(),
        },
        drive(bus),
        &stopped,
    );
    // The lock-step shutdown tick ends the nodes; anything still running after 5 s is killed.
    let deadline = Instant::now() + Duration::from_secs(5);
    for (kind, child) in &mut children {
        loop {
            match child.try_wait()? {
                Some(status) => {
                    if !status.success() && result.is_ok() {
                        eprintln!(
                            "rowpilot launch: the {} node exited with {status}",
                            kind.name()
                        );
                    }
                    break;
                }
                None if Instant::now() > deadline => {
                    let _ = child.kill();
                    let _ = child.wait();
                    break;
                }
                None => std::thread::sleep(Duration::from_millis(20)),
            }
        }
    }
    let report = result?;
    let out = sim
        .out
        .clone()
        .unwrap_or_else(|| PathBuf::from("runs/launch"));
    std::fs::create_dir_all(&out)?;
    write_report(&report, &config, &out, false)
}

/// `rowpilot robot`: the real robot's processes — the camera node, the motor node (Roboteq), and the vision,
/// filter and controller nodes in real time — until Ctrl-C, then everything stops (the motor node leaves the
/// wheels at zero).
#[derive(clap::Args, Debug)]
pub struct RobotArgs {
    /// Robot: dogmatix, asterix or a URDF (camera pose and wheel geometry).
    #[arg(long, default_value = "dogmatix")]
    pub robot: String,
    /// Camera: a V4L2 device (/dev/video0), a video (.y4m, MJPEG .avi), a folder of images or an MCAP
    /// recording.
    #[arg(long)]
    pub camera: PathBuf,
    /// Camera capture settings (V4L2 devices).
    #[command(flatten)]
    pub capture: CaptureArgs,
    /// Motor controller serial port.
    #[arg(long)]
    pub port: PathBuf,
    /// Camera frame rate (Hz).
    #[arg(long, default_value_t = 30.0)]
    pub rate: f64,
    /// Bus namespace (default: robot-PID, the process id).
    #[arg(long)]
    pub ns: Option<String>,
    /// Dead-man: stop the wheels when the operator's safety heartbeat is older than this (s).
    #[arg(long)]
    pub deadman: Option<f64>,
}

/// V4L2 capture settings.
#[derive(clap::Args, Debug, Clone)]
pub struct CaptureArgs {
    /// Frame size asked of a V4L2 camera, `WxH` (the driver may choose the nearest it has).
    #[arg(long, default_value = "640x480")]
    pub size: String,
    /// Pixel format of a V4L2 camera: auto (YUYV, else MJPEG), yuyv or mjpeg.
    #[arg(long, default_value = "auto")]
    pub format: String,
}

impl CaptureArgs {
    /// The capture configuration, at `fps`.
    pub fn config(&self, fps: f64) -> Result<rowpilot_nodes::v4l2::CaptureConfig, String> {
        use rowpilot_nodes::v4l2::{CaptureConfig, PixelFormat};
        let (w, h) = self
            .size
            .split_once('x')
            .and_then(|(w, h)| Some((w.parse::<u32>().ok()?, h.parse::<u32>().ok()?)))
            .filter(|&(w, h)| (16..=8192).contains(&w) && (16..=8192).contains(&h))
            .ok_or_else(|| format!("--size `{}`: expected WxH, e.g. 640x480", self.size))?;
        let formats = match self.format.as_str() {
            "auto" => vec![PixelFormat::Yuyv, PixelFormat::Mjpeg],
            "yuyv" => vec![PixelFormat::Yuyv],
            "mjpeg" => vec![PixelFormat::Mjpeg],
            f => return Err(format!("--format `{f}`: expected auto, yuyv or mjpeg")),
        };
        Ok(CaptureConfig {
            width: w,
            height: h,
            fps: fps.round().clamp(1.0, 200.0) as u32,
            formats,
            ..CaptureConfig::default()
        })
    }
}

/// `rowpilot camera-node`.
#[derive(clap::Args, Debug)]
pub struct CameraArgs {
    /// A V4L2 device (/dev/video0), a video (.y4m, MJPEG .avi), a folder of images or an MCAP recording.
    #[arg(long)]
    pub source: PathBuf,
    /// Capture settings (V4L2 devices).
    #[command(flatten)]
    pub capture: CaptureArgs,
    /// Frame rate (Hz): the rate files are published at, and the rate asked of a camera.
    #[arg(long, default_value_t = 30.0)]
    pub rate: f64,
    /// Bus namespace (default: ROWPILOT_NS, then the configuration).
    #[arg(long)]
    pub ns: Option<String>,
}

/// `rowpilot camera-node`: until Ctrl-C.
pub fn camera_node(a: &CameraArgs, cfg: &SystemConfig) -> Result<(), Box<dyn std::error::Error>> {
    install_signals();
    let source =
        rowpilot_nodes::camera::FrameSource::open_with(&a.source, &a.capture.config(a.rate)?)?;
    let bus = bus_config(
        &BusArgs {
            ns: a.ns.clone(),
            realtime: true,
        },
        cfg,
        "camera",
    );
    rowpilot_nodes::camera::run_camera_node(source, a.rate, &bus, &stopped)?;
    Ok(())
}

/// `rowpilot robot`.
pub fn robot(
    a: &RobotArgs,
    config_file: Option<&std::path::Path>,
) -> Result<(), Box<dyn std::error::Error>> {
    // Fail early, in this process, on a bad camera source or robot (the camera is closed again before its
    // node opens it).
    drop(rowpilot_nodes::camera::FrameSource::open_with(
        &a.camera,
        &a.capture.config(a.rate)?,
    )?);
    rowpilot_sim::load_robot(&a.robot)?;
    let ns =
        a.ns.clone()
            .unwrap_or_else(|| format!("robot-{}", std::process::id()));
    let exe = std::env::current_exe()?;
    let base = |c: &mut Command| {
        if let Some(f) = config_file {
            c.arg("--config").arg(f);
        }
    };
    let mut children: Vec<(String, Child)> = vec![];
    let mut spawn = |name: &str, args: Vec<String>| -> Result<(), String> {
        let mut c = Command::new(&exe);
        base(&mut c);
        c.args(&args);
        let child = c
            .spawn()
            .map_err(|e| format!("cannot start the {name} node: {e}"))?;
        children.push((name.to_string(), child));
        Ok(())
    };
    let s = |v: &[&str]| v.iter().map(|x| x.to_string()).collect::<Vec<_>>();
    spawn(
        "roboteq",
        s(&[
            "roboteq-node",
            "--port",
            &a.port.to_string_lossy(),
            "--robot",
            &a.robot,
            "--ns",
            &ns,
        ]),
    )?;
    for kind in ["vision", "filter", "controller"] {
        spawn(
            kind,
            s(&["node", kind, "--robot", &a.robot, "--realtime", "--ns", &ns]),
        )?;
    }
    spawn(
        "camera",
        s(&[
            "camera-node",
            "--source",
            &a.camera.to_string_lossy(),
            "--rate",
            &a.rate.to_string(),
            "--size",
            &a.capture.size,
            "--format",
            &a.capture.format,
            "--ns",
            &ns,
        ]),
    )?;
    eprintln!(
        "rowpilot robot: camera, motor, vision, filter and controller nodes in namespace `{ns}`; Ctrl-C stops"
    );
    install_signals();
    let mut failed = None;
    while !stopped() && failed.is_none() {
        for (name, child) in &mut children {
            if let Some(st) = child.try_wait()? {
                failed = Some(format!("the {name} node exited with {st}"));
            }
        }
        std::thread::sleep(Duration::from_millis(50));
    }
    // Stop the camera and the pipeline first, the motor node last (it commands zero on the way out).
    for (_, child) in children.iter_mut().rev() {
        // SAFETY: kill(2) on our own child's pid.
        unsafe { libc::kill(child.id() as i32, libc::SIGINT) };
        let deadline = Instant::now() + Duration::from_secs(3);
        while child.try_wait()?.is_none() {
            if Instant::now() > deadline {
                let _ = child.kill();
                let _ = child.wait();
                break;
            }
            std::thread::sleep(Duration::from_millis(20));
        }
    }
    match failed {
        Some(f) => Err(f.into()),
        None => Ok(()),
    }
}
