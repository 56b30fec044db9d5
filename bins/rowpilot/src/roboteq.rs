//! `rowpilot roboteq check|drive`, `rowpilot roboteq-emulator` and `rowpilot roboteq-node`.

use crate::config::SystemConfig;
use crate::simrun::{install_signals, stopped};
use clap::{Args, Subcommand};
use rowpilot_roboteq::command::names;
use rowpilot_roboteq::serial::{EmulatorHost, SerialConnector};
use rowpilot_roboteq::{
    Command, Driver, EmulatorConfig, LinkState, Mdc2230, RequestResult, ResumeAfterMg,
    ResumeAfterTrip,
};
use std::path::PathBuf;
use std::time::{Duration, Instant};

/// `rowpilot roboteq …`.
#[derive(Subcommand, Debug)]
pub enum RoboteqCommand {
    /// Connect, initialise and report: firmware, configuration, fault and status flags, battery.
    /// Commands zero speed only (no motion).
    Check {
        /// Serial port (a device, a udev symlink or the emulator's pty).
        #[arg(long)]
        port: PathBuf,
    },
    /// Drive both wheels at the given speeds for a while, then stop and verify that they stopped.
    Drive {
        /// Serial port.
        #[arg(long)]
        port: PathBuf,
        /// Left wheel (rad/s).
        #[arg(long, allow_hyphen_values = true)]
        left: f64,
        /// Right wheel (rad/s).
        #[arg(long, allow_hyphen_values = true)]
        right: f64,
        /// Duration (s).
        #[arg(long = "for", allow_hyphen_values = true)]
        duration_s: f64,
    },
}

/// `rowpilot roboteq-emulator`.
#[derive(Args, Debug)]
pub struct EmulatorArgs {
    /// Create a symlink here pointing at the pty (re-pointed if the emulator reappears).
    #[arg(long)]
    pub link: Option<PathBuf>,
    /// Start with echo off (the real controller starts with it on).
    #[arg(long)]
    pub echo_off: bool,
    /// Watchdog at power-up (ms).
    #[arg(long, default_value_t = 1000)]
    pub rwd_ms: u32,
    /// After a watchdog trip any `!` resumes the old speed (the manual's wording; default) or
    /// nothing resumes.
    #[arg(long, default_value = "any-bang", value_parser = ["any-bang", "motion", "none"])]
    pub resume_after_trip: String,
    /// `!MG` keeps or zeroes the last command.
    #[arg(long, default_value = "keep", value_parser = ["keep", "zero"])]
    pub resume_after_mg: String,
    /// Print the 2015 g/roboteq script stream (&f/&s lines) every this many ms.
    #[arg(long)]
    pub script_stream_ms: Option<u32>,
    /// Pace output at 115200 baud.
    #[arg(long)]
    pub throttle: bool,
    /// Seed of the fault RNG.
    #[arg(long, default_value_t = 1)]
    pub seed: u64,
}

/// `rowpilot roboteq-node`.
#[derive(Args, Debug)]
pub struct NodeArgs {
    /// Serial port.
    #[arg(long)]
    pub port: PathBuf,
    /// Robot (its wheel geometry is used for odometry): dogmatix, asterix or a URDF.
    #[arg(long, default_value = "dogmatix")]
    pub robot: String,
    /// Bus namespace (default: ROWPILOT_NS, then the configuration).
    #[arg(long)]
    pub ns: Option<String>,
    /// Dead-man: stop the wheels when the operator's safety heartbeat (`safety/estop`) is older than this (s).
    #[arg(long)]
    pub deadman: Option<f64>,
}

fn driver(port: &PathBuf, cfg: &SystemConfig) -> Driver<SerialConnector> {
    Driver::new(cfg.roboteq.driver_config(), SerialConnector::new(port))
}

fn clock() -> impl Fn() -> Duration {
    let t0 = Instant::now();
    move || t0.elapsed()
}

/// Spin until READY or a timeout; a clear error otherwise.
fn connect(
    d: &mut Driver<SerialConnector>,
    port: &std::path::Path,
    now: &dyn Fn() -> Duration,
) -> Result<(), String> {
    let t0 = now();
    loop {
        let s = d.spin(now());
        if s.state == LinkState::Ready {
            return Ok(());
        }
        if stopped() {
            return Err("interrupted".into());
        }
        if now() - t0 > Duration::from_secs(4) {
            let why = match (s.state, s.fault, d.stats().connects) {
                (_, _, 0) => format!("cannot open {}", port.display()),
                (_, Some(f), _) => format!("initialisation failed: {f:?}"),
                (st, None, _) => format!("no answer from the controller (state {st:?})"),
            };
            return Err(format!("{}: {why}", port.display()));
        }
        std::thread::sleep(d.idle_wait(now()));
    }
}

fn ask(
    d: &mut Driver<SerialConnector>,
    cmd: Command,
    now: &dyn Fn() -> Duration,
) -> Option<RequestResult> {
    let t = d.request(cmd).ok()?;
    let t0 = now();
    while now() - t0 < Duration::from_millis(500) {
        d.spin(now());
        if let Some(r) = d.take_result(t) {
            return Some(r);
        }
    }
    None
}

fn show(r: Option<RequestResult>) -> String {
    match r {
        Some(RequestResult::Values(v)) => v
            .as_slice()
            .iter()
            .map(|x| x.to_string())
            .collect::<Vec<_>>()
            .join(":"),
        Some(r @ RequestResult::Text(..)) => r.text().unwrap_or("?").to_string(),
        Some(other) => format!("{other:?}"),
        None => "no answer".into(),
    }
}

/// `rowpilot roboteq check|drive`.
pub fn run(cmd: &RoboteqCommand, cfg: &SystemConfig) -> Result<(), String> {
    install_signals();
    let now = clock();
    match cmd {
        RoboteqCommand::Check { port } => {
            let mut d = driver(port, cfg);
            connect(&mut d, port, &now)?;
            // Let a few telemetry rounds arrive.
            let t0 = now();
            while now() - t0 < Duration::from_millis(200) {
                d.spin(now());
            }
            let t = *d.telemetry();
            println!("port:        {}", port.display());
            println!("firmware:    {}", d.firmware().unwrap_or("?"));
            println!(
                "watchdog:    {} ms",
                show(ask(&mut d, Command::get_config(names::RWD, None), &now))
            );
            let m = d.mxrpm();
            println!("MXRPM:       {} / {}", m[0], m[1]);
            for ch in [1u8, 2] {
                println!(
                    "channel {ch}:   EPPR {}, MMOD {}, MAC {}, MDEC {}",
                    show(ask(
                        &mut d,
                        Command::get_config(names::EPPR, Some(ch)),
                        &now
                    )),
                    show(ask(
                        &mut d,
                        Command::get_config(names::MMOD, Some(ch)),
                        &now
                    )),
                    show(ask(&mut d, Command::get_config(names::MAC, Some(ch)), &now)),
                    show(ask(
                        &mut d,
                        Command::get_config(names::MDEC, Some(ch)),
                        &now
                    )),
                );
            }
            println!("fault flags: {} (FF={})", t.fault_flags, t.fault_flags.0);
            println!("status:      {} (FS={})", t.status_flags, t.status_flags.0);
            println!("battery:     {:.1} V", t.battery_v);
            println!(
                "currents:    {:.1} A / {:.1} A",
                t.current_a[0], t.current_a[1]
            );
            println!("counters:    {} / {}", t.counters[0], t.counters[1]);
            let st = d.stats();
            println!(
                "link:        {} lines, {} malformed, {} unknown, {} echoes",
                st.lines, st.malformed, st.unknown, st.echoes
            );
            if t.fault_flags.blocks_motion() {
                return Err(format!("controller reports faults: {}", t.fault_flags));
            }
            Ok(())
        }
        RoboteqCommand::Drive {
            port,
            left,
            right,
            duration_s,
        } => {
            if !(left.is_finite() && right.is_finite()) {
                return Err("--left and --right must be numbers (rad/s)".into());
            }
            if !(duration_s.is_finite() && *duration_s >= 0.0 && *duration_s <= 600.0) {
                return Err("--for must be 0–600 s".into());
            }
            let mut d = driver(port, cfg);
            connect(&mut d, port, &now)?;
            let t0 = now();
            let mut peak = [0.0f64; 2];
            while (now() - t0).as_secs_f64() < *duration_s && !stopped() {
                d.set_command(*left, *right, now());
                let s = d.spin(now());
                if s.state != LinkState::Ready {
                    return Err(format!(
                        "link lost while driving: {:?} {:?}",
                        s.state, s.fault
                    ));
                }
                let w = d.telemetry().wheel_rad_s;
                peak = [peak[0].max(w[0].abs()), peak[1].max(w[1].abs())];
            }
            // Stop and verify zero.
            let t_stop = now();
            let mut at_rest = None;
            while now() - t_stop < Duration::from_secs(5) {
                d.set_command(0.0, 0.0, now());
                d.spin(now());
                let w = d.telemetry().wheel_rad_s;
                if d.telemetry_fresh() && w[0].abs() < 0.01 && w[1].abs() < 0.01 {
                    at_rest.get_or_insert(now() - t_stop);
                    if now() - t_stop > at_rest.unwrap() + Duration::from_millis(100) {
                        break;
                    }
                } else {
                    at_rest = None;
                }
            }
            let c = d.telemetry().counts;
            println!(
                "drove {:.2} s: peak {:.2} / {:.2} rad/s, wheel turns {:.3} / {:.3} rad, {} counts / {}",
                duration_s,
                peak[0],
                peak[1],
                d.telemetry().wheel_angle_rad[0],
                d.telemetry().wheel_angle_rad[1],
                c[0],
                c[1]
            );
            match at_rest {
                Some(t) => {
                    println!(
                        "stopped: wheels at rest {:.0} ms after the stop command",
                        t.as_secs_f64() * 1e3
                    );
                    Ok(())
                }
                None => {
                    Err("the wheels did not come to rest within 5 s of the stop command".into())
                }
            }
        }
    }
}

/// `rowpilot roboteq-emulator`: until Ctrl-C.
pub fn emulator(a: &EmulatorArgs) -> Result<(), String> {
    install_signals();
    let cfg = EmulatorConfig {
        echo: !a.echo_off,
        rwd_ms: a.rwd_ms,
        resume_after_trip: match a.resume_after_trip.as_str() {
            "motion" => ResumeAfterTrip::OnMotionCmd,
            "none" => ResumeAfterTrip::None,
            _ => ResumeAfterTrip::OnAnyBang,
        },
        resume_after_mg: if a.resume_after_mg == "zero" {
            ResumeAfterMg::ZeroCmd
        } else {
            ResumeAfterMg::KeepCmd
        },
        script_stream_ms: a.script_stream_ms,
        seed: a.seed,
        ..EmulatorConfig::default()
    };
    let host = EmulatorHost::start(Mdc2230::new(cfg), a.link.as_deref(), a.seed)
        .map_err(|e| format!("cannot create a pty: {e}"))?;
    if a.throttle {
        host.set_faults(rowpilot_roboteq::serial::Faults {
            throttle: true,
            ..Default::default()
        });
    }
    println!("pty: {}", host.path().display());
    if a.link.is_some() {
        println!("device: {}", host.device().display());
    }
    use std::io::Write;
    let _ = std::io::stdout().flush();
    while !stopped() {
        std::thread::sleep(Duration::from_millis(20));
    }
    let (rx, tx, _) = host.counters();
    eprintln!(
        "emulator: {rx} bytes in, {tx} bytes out, {} lines, {} watchdog trips",
        host.with_model(|m| m.lines_received),
        host.with_model(|m| m.trips)
    );
    Ok(())
}

/// `rowpilot roboteq-node`: until Ctrl-C.
pub fn node(a: &NodeArgs, cfg: &SystemConfig) -> Result<(), String> {
    install_signals();
    let model = rowpilot_sim::load_robot(&a.robot).map_err(|e| e.to_string())?;
    let g = model.geometry();
    if let Some(d) = a.deadman
        && !(d.is_finite() && d > 0.0)
    {
        return Err(format!(
            "--deadman {d}: must be a positive number of seconds"
        ));
    }
    let mut node = rowpilot_nodes::roboteq_node::RoboteqNode::with_deadman(
        cfg.roboteq.driver_config(),
        SerialConnector::new(&a.port),
        rowpilot_estimation::DiffDrive {
            wheel_radius_m: g.wheel_radius_m,
            track_m: g.track_m,
        },
        rowpilot_control::wheels::WheelLimits::default(),
        a.deadman,
    );
    let ns =
        a.ns.clone()
            .or_else(|| std::env::var("ROWPILOT_NS").ok())
            .unwrap_or_else(|| cfg.bus.namespace.clone());
    let bus = rowpilot_bus::BusConfig {
        node_name: "roboteq".into(),
        namespace: ns,
    };
    rowpilot_nodes::roboteq_node::run_roboteq_node(&mut node, &bus, &stopped)
        .map_err(|e| e.to_string())
}
