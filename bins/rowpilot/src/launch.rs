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
