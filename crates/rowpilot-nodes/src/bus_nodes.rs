//! The nodes over iceoryx2, one process each (`rowpilot node <kind>`), and the simulator node that leads them
//! (`rowpilot sim-node`; `rowpilot launch --sim` starts them all).
//!
//! Each node is the struct of [`crate::nodes`] behind a small loop. In **lock-step** the simulator ticks the
//! pipeline stages in order every control step (0 odometry, 1 vision, 2 filter, 3 controller; see
//! `rowpilot_bus::lockstep`), so a multi-process run gives exactly the outputs of the in-process `rowpilot sim`
//! with the same seed. In **real time** the simulator paces itself to the wall clock and the nodes poll their
//! inputs every few milliseconds.
//!
//! The filter node resets its row whenever the controller's state enters 3 (turn) or 4 (detect new row),
//! and takes the expected row from it (`FilterNode::on_nav_state`, the same call as in the in-process run);
//! the vision node reads the same state for its request to widen the field of view (`VisionNode::on_nav_state`).

use crate::nodes::{ControllerNode, FilterNode, OdometryNode, VisionNode};
use crate::run::{Report, RunConfig, RunError, Sample, Setup, TransitionRecord};
use rowpilot_bus::lockstep::{Follower, Leader};
use rowpilot_bus::{Bus, BusConfig, BusError, Ipc};
use rowpilot_core::Stamp;
use rowpilot_msgs::topics::{
    CAMERA_IMAGE, CONTROLLER_INPUTS, GROUND_TRUTH, IMU, NAV_STATE, ODOMETRY, ROW_ESTIMATE,
    ROW_POSE, WHEEL_COMMANDS, WHEEL_SPEEDS,
};
use rowpilot_msgs::{GroundTruth, Imu, NavState, RowEstimate, RowPose, WheelOdometry, WheelSpeeds};
use rowpilot_sim::WheelCommand;
use std::time::Duration;

/// The pipeline nodes.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum NodeKind {
    /// Wheel speeds → odometry (stage 0).
    Odometry,
    /// Image → row pose (stage 1).
    Vision,
    /// Row pose + odometry → row estimate (stage 2).
    Filter,
    /// Row estimate + odometry → commands and state (stage 3).
    Controller,
}

impl NodeKind {
    /// All, in stage order.
    pub const ALL: [NodeKind; 4] = [
        NodeKind::Odometry,
        NodeKind::Vision,
        NodeKind::Filter,
        NodeKind::Controller,
    ];

    /// The lock-step stage.
    pub fn stage(self) -> u32 {
        self as u32
    }

    /// The name used on the command line.
    pub fn name(self) -> &'static str {
        match self {
            NodeKind::Odometry => "odometry",
            NodeKind::Vision => "vision",
            NodeKind::Filter => "filter",
            NodeKind::Controller => "controller",
        }
    }

    /// Parse a command-line name.
    pub fn from_name(s: &str) -> Option<Self> {
        NodeKind::ALL.into_iter().find(|k| k.name() == s)
    }
}

/// How the nodes are driven.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Drive {
    /// The simulator ticks every stage in order.
    Lockstep,
    /// Free running: the simulator follows the wall clock, nodes poll every few milliseconds.
    Realtime,
}

fn bus(config: &BusConfig, name: &str) -> Result<Bus<Ipc>, BusError> {
    Bus::new(&BusConfig {
        node_name: name.into(),
        namespace: config.namespace.clone(),
    })
}

fn drain<T: Copy>(
    mut take: impl FnMut() -> Result<Option<T>, BusError>,
    mut f: impl FnMut(T),
) -> Result<(), BusError> {
    while let Some(m) = take()? {
        f(m);
    }
    Ok(())
}

/// Run one pipeline node until the simulator shuts the run down (lock-step) or Ctrl-C.
pub fn run_node(
    kind: NodeKind,
    config: &RunConfig,
    bus_config: &BusConfig,
    drive: Drive,
) -> Result<(), RunError> {
    let setup = Setup::new(config)?;
    let b = bus(bus_config, kind.name()).map_err(RunError::from_bus)?;
    let e = RunError::from_bus;
    // Ports first, then join the lock-step (the leader waits for every follower's done publisher).
    let mut step: Box<dyn FnMut(u64) -> Result<(), BusError>> = match kind {
        NodeKind::Odometry => {
            let speeds = b.subscriber::<WheelSpeeds>(&WHEEL_SPEEDS).map_err(e)?;
            let imu = b.subscriber::<Imu>(&IMU).map_err(e)?;
            let odom_pub = b.publisher::<WheelOdometry>(&ODOMETRY).map_err(e)?;
            let mut node = OdometryNode::new(setup.odometry);
            let use_gyro = setup.odometry.gyro_weight > 0.0;
            Box::new(move |_now| {
                let mut gyro = None;
                drain(|| imu.take(), |m| gyro = Some(m.yaw_rate_radps))?;
                drain(
                    || speeds.take(),
                    |w| {
                        let o = node.on_wheel_speeds(&w, if use_gyro { gyro } else { None });
                        let _ = odom_pub.send(&o);
                    },
                )
            })
        }
        NodeKind::Vision => {
            let images = b.image_subscriber(&CAMERA_IMAGE).map_err(e)?;
            let rows = b.publisher::<RowPose>(&ROW_POSE).map_err(e)?;
            // The state machine's state, for its request to widen the field of view (thesis 5.7).
            let nav = b.subscriber::<NavState>(&NAV_STATE).map_err(e)?;
            let mut node = VisionNode::new(setup.vision.clone(), setup.camera);
            Box::new(move |_now| {
                drain(|| nav.take(), |s| node.on_nav_state(&s))?;
                while let Some(img) = images.take()? {
                    let rp = node.process(img.header(), img.pixels());
                    rows.send(&rp)?;
                }
                Ok(())
            })
        }
        NodeKind::Filter => {
            let odom = b.subscriber::<WheelOdometry>(&ODOMETRY).map_err(e)?;
            let rows = b.subscriber::<RowPose>(&ROW_POSE).map_err(e)?;
            let nav = b.subscriber::<NavState>(&NAV_STATE).map_err(e)?;
            let est = b.publisher::<RowEstimate>(&ROW_ESTIMATE).map_err(e)?;
            let mut node = FilterNode::new(config.filter.clone());
            Box::new(move |now| {
                drain(|| nav.take(), |s| node.on_nav_state(&s))?;
                let mut latest = 0u64;
                drain(
                    || odom.take(),
                    |o| {
                        node.on_odometry(&o);
                        latest = o.stamp_ns;
                    },
                )?;
                let now = if now > 0 { now } else { latest };
                let mut out = Vec::new();
                drain(|| rows.take(), |rp| out.push(node.on_row_pose(&rp, now)))?;
                for m in &out {
                    est.send(m)?;
                }
                Ok(())
            })
        }
        NodeKind::Controller => {
            let odom = b.subscriber::<WheelOdometry>(&ODOMETRY).map_err(e)?;
            let est = b.subscriber::<RowEstimate>(&ROW_ESTIMATE).map_err(e)?;
            let cmd = b
                .publisher::<rowpilot_msgs::VelocityCommand>(&CONTROLLER_INPUTS)
                .map_err(e)?;
            let wheels = b.publisher::<WheelSpeeds>(&WHEEL_COMMANDS).map_err(e)?;
            let state = b.publisher::<NavState>(&NAV_STATE).map_err(e)?;
            let g = setup.geometry;
            let mut node =
                ControllerNode::new(setup.nav, config.limits, g.wheel_radius_m, g.track_m);
            Box::new(move |_now| {
                drain(|| est.take(), |m| node.on_row_estimate(&m))?;
                let mut last = None;
                drain(|| odom.take(), |o| last = Some(o))?;
                if let Some(o) = last {
                    let out = node.step(&o, false);
                    cmd.send(&out.command)?;
                    wheels.send(&out.wheels)?;
                    state.send(&out.state)?;
                }
                Ok(())
            })
        }
    };
    match drive {
        Drive::Lockstep => {
            let follower = Follower::new(&b, kind.stage()).map_err(e)?;
            loop {
                match follower.next_tick(Duration::from_secs(30)).map_err(e)? {
                    None => {
                        return Err(RunError::Config(format!(
                            "{} node: no tick from the simulator for 30 s",
                            kind.name()
                        )));
                    }
                    Some(t) if t.shutdown == 1 => return Ok(()),
                    Some(t) => {
                        step(t.stamp_ns).map_err(e)?;
                        follower.done(&t).map_err(e)?;
                    }
                }
                if b.shutdown_requested() {
                    return Ok(());
                }
            }
        }
        Drive::Realtime => loop {
            if b.shutdown_requested() {
                return Ok(());
            }
            step(0).map_err(e)?;
            std::thread::sleep(Duration::from_millis(3));
        },
    }
}

/// Run the simulator node: the field, the robot, the camera, the sensors; in lock-step it leads the four
/// pipeline nodes (which must be running in the same namespace). Returns the run's report.
pub fn run_sim_node(
    config: &RunConfig,
    bus_config: &BusConfig,
    drive: Drive,
    stop: &dyn Fn() -> bool,
) -> Result<Report, RunError> {
    let wall = std::time::Instant::now();
    let e = RunError::from_bus;
    let setup = Setup::new(config)?;
    let mut sim = setup.simulator(config)?;
    let b = bus(bus_config, "sim").map_err(e)?;
    let (w, h) = sim.image_size();
    let mut images = b.image_publisher(&CAMERA_IMAGE, w * h * 3).map_err(e)?;
    let speeds = b.publisher::<WheelSpeeds>(&WHEEL_SPEEDS).map_err(e)?;
    let imu = b.publisher::<Imu>(&IMU).map_err(e)?;
    let truth_pub = b.publisher::<GroundTruth>(&GROUND_TRUTH).map_err(e)?;
    let commands = b.subscriber::<WheelSpeeds>(&WHEEL_COMMANDS).map_err(e)?;
    let nav = b.subscriber::<NavState>(&NAV_STATE).map_err(e)?;
    let mut leader = match drive {
        Drive::Lockstep => {
            let l = Leader::new(&b, &[1, 1, 1, 1]).map_err(e)?;
            l.wait_for_followers(&b, Duration::from_secs(60))
                .map_err(e)?;
            Some(l)
        }
        Drive::Realtime => None,
    };
    let dt = 1.0 / config.control_hz;
    let frame_period = 1.0 / config.sim.camera.rate_hz;
    let mut next_frame = 0.0;
    let mut cmd = WheelCommand::default();
    let mut last_cmd_t = 0.0;
    let (mut frames, mut state, mut reason, mut turns) = (0u64, 1u32, 0u32, 0u32);
    let mut transitions = vec![];
    let mut samples = vec![];
    let mut next_sample = 0.0;
    let mut end_reason = "time limit".to_string();
    loop {
        if stop() || b.shutdown_requested() {
            end_reason = "interrupted".into();
            break;
        }
        let mut got = None;
        drain(|| commands.take(), |c| got = Some(c)).map_err(e)?;
        if let Some(c) = got {
            cmd = WheelCommand {
                left_rad_s: c.left_radps,
                right_rad_s: c.right_radps,
            };
            last_cmd_t = sim.time_s();
        } else if drive == Drive::Realtime && sim.time_s() - last_cmd_t > 0.3 {
            // Lost commands: stop within 300 ms.
            cmd = WheelCommand::default();
        }
        sim.step(cmd, dt);
        let t = sim.time_s();
        let t_ns = (t * 1e9).round() as u64;
        let r = *sim.readings();
        speeds
            .send(&WheelSpeeds {
                stamp_ns: t_ns,
                left_radps: r.wheel_speeds_rad_s[0],
                right_radps: r.wheel_speeds_rad_s[1],
            })
            .map_err(e)?;
        imu.send(&Imu {
            stamp_ns: t_ns,
            yaw_rate_radps: r.gyro_z_rad_s,
            accel_x_mps2: r.accel_mps2[0],
            accel_y_mps2: r.accel_mps2[1],
        })
        .map_err(e)?;
        if t + 1e-9 >= next_frame {
            next_frame += frame_period;
            let header = crate::nodes::rgb_frame_header(t_ns, frames, w as u32, h as u32);
            // Rendered straight into the shared-memory sample: no copy.
            let mut loan = images.loan(header).map_err(e)?;
            sim.render(loan.pixels_mut());
            loan.send().map_err(e)?;
            frames += 1;
        }
        let truth = sim.truth();
        truth_pub
            .send(&crate::run::ground_truth_msg(t_ns, &truth, sim.counts()))
            .map_err(e)?;
        match leader.as_mut() {
            Some(l) => {
                l.step(Stamp::from_ns(t_ns)).map_err(e)?;
            }
            None => {
                let ahead = t - wall.elapsed().as_secs_f64();
                if ahead > 0.0 {
                    std::thread::sleep(Duration::from_secs_f64(ahead));
                }
            }
        }
        drain(
            || nav.take(),
            |n| {
                if n.state != state || n.reason != reason {
                    let name = |c: u32| {
                        rowpilot_msgs::NavStateCode::from_code(c)
                            .map(|s| s.label())
                            .unwrap_or("unknown")
                    };
                    let why = rowpilot_msgs::ReasonCode::from_code(n.reason)
                        .map(|s| s.label())
                        .unwrap_or("unknown");
                    if n.state == 3 && state != 3 {
                        turns += 1;
                    }
                    transitions.push(TransitionRecord {
                        t_s: n.stamp_ns as f64 * 1e-9,
                        from: name(state).into(),
                        to: name(n.state).into(),
                        reason: why.into(),
                    });
                    state = n.state;
                    reason = n.reason;
                }
            },
        )
        .map_err(e)?;
        sim.set_following(state == 2);
        if t + 1e-9 >= next_sample {
            next_sample += 0.1;
            samples.push(Sample {
                t_s: t,
                x_m: truth.pose.x,
                y_m: truth.pose.y,
                yaw_rad: truth.pose.yaw,
                state,
                lateral_m: truth.lateral_m,
            });
        }
        if state == 5 || state == 6 {
            end_reason = rowpilot_msgs::ReasonCode::from_code(reason)
                .map(|s| s.label())
                .unwrap_or("unknown")
                .into();
            break;
        }
        if t >= config.max_sim_s {
            break;
        }
    }
    if let Some(l) = &leader {
        let _ = l.shutdown(Stamp::from_ns((sim.time_s() * 1e9) as u64));
    }
    let wall_s = wall.elapsed().as_secs_f64();
    let mut report = crate::run::finish_report(
        config,
        &sim,
        state == 5,
        turns,
        end_reason,
        wall_s,
        transitions,
        samples,
    );
    report.frames = frames;
    Ok(report)
}
