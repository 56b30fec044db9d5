//! The motor node of the real robot (thesis 4.3–4.4): wheel commands in, the Roboteq MDC2230 in
//! the middle, wheel speeds, odometry and motor status out.
//!
//! Inputs are arbitrated by a [`CommandMux`] (R20): the navigation's wheel commands (priority
//! 10, 0.5 s timeout) and teleoperation (priority 100, 0.3 s timeout: a joystick preempts and
//! hands back). The winner passes through the wheel limits to the driver, which applies its own
//! staleness rule (300 ms → zero) and watches the link. Odometry integrates the controller's
//! absolute encoder counters (thesis 4.1–4.3 with the counts of roboteq.md §1.14), so a
//! corrupted or lost telemetry line never accumulates into the pose.
//!
//! [`RoboteqNode`] is the deterministic part (the caller owns the clock and the port);
//! [`run_roboteq_node`] is its loop on rowpilot-bus.

use rowpilot_control::mux::{CommandMux, MuxInput, MuxLock, MuxOutput};
use rowpilot_control::wheels::{WheelLimits, twist_from_wheels, wheels_from_twist};
use rowpilot_core::Pose2;
use rowpilot_estimation::{DiffDrive, Odometry, OdometryConfig};
use rowpilot_msgs::{MotorStatus, SafetyCommand, VelocityCommand, WheelOdometry, WheelSpeeds};
use rowpilot_roboteq::{Connector, Driver, DriverConfig, LinkState, Status};
use std::time::Duration;

/// Mux input of the navigation's wheel commands.
pub const NAV_INPUT: usize = 0;
/// Mux input of teleoperation.
pub const TELEOP_INPUT: usize = 1;

/// What one spin produced.
#[derive(Clone, Copy, Debug)]
pub struct RoboteqOutputs {
    /// Driver status.
    pub status: Status,
    /// Measured wheel speeds, when new telemetry arrived.
    pub wheel_speeds: Option<WheelSpeeds>,
    /// Odometry from the counters, when a new counter reading arrived.
    pub odometry: Option<WheelOdometry>,
    /// Motor status (every spin).
    pub motor_status: MotorStatus,
}

/// The motor node.
pub struct RoboteqNode<C: Connector> {
    driver: Driver<C>,
    mux: CommandMux,
    limits: WheelLimits,
    drive: DiffDrive,
    odom: Odometry,
    last_wheels: (f64, f64),
    last_spin: Option<Duration>,
    last_readings: u64,
    last_counts_at: Option<Duration>,
    last_telemetry: Duration,
}

impl<C: Connector> RoboteqNode<C> {
    /// A node for a robot with `drive` geometry; counts per wheel revolution come from the
    /// driver's motor scale.
    pub fn new(driver: DriverConfig, connector: C, drive: DiffDrive, limits: WheelLimits) -> Self {
        Self::with_deadman(driver, connector, drive, limits, None)
    }

    /// As [`RoboteqNode::new`], and with a dead-man heartbeat: when the operator's safety messages stop for
    /// `deadman_s`, every input is blocked and the wheels are commanded to zero (R20's heartbeat lock).
    pub fn with_deadman(
        driver: DriverConfig,
        connector: C,
        drive: DiffDrive,
        limits: WheelLimits,
        deadman_s: Option<f64>,
    ) -> Self {
        let counts_per_rev = std::f64::consts::TAU / driver.left.scale.rad_per_count().abs();
        let odom = Odometry::new(
            OdometryConfig {
                drive,
                counts_per_rev,
                ..OdometryConfig::default()
            },
            Pose2::IDENTITY,
        );
        let mux = CommandMux::new(
            &[
                MuxInput {
                    priority: 10,
                    timeout_s: 0.5,
                },
                MuxInput {
                    priority: 100,
                    timeout_s: 0.3,
                },
            ],
            match deadman_s {
                Some(t) => vec![MuxLock {
                    priority: 255,
                    timeout_s: t.max(0.01),
                }],
                None => vec![],
            }
            .as_slice(),
        )
        .expect("two inputs and a lock with valid timeouts");
        RoboteqNode {
            driver: Driver::new(driver, connector),
            mux,
            limits,
            drive,
            odom,
            last_wheels: (0.0, 0.0),
            last_spin: None,
            last_readings: 0,
            last_counts_at: None,
            last_telemetry: Duration::ZERO,
        }
    }

    /// The driver (status, telemetry, e-stop, operator reset).
    pub fn driver(&mut self) -> &mut Driver<C> {
        &mut self.driver
    }

    /// Odometry so far.
    pub fn pose(&self) -> Pose2 {
        self.odom.pose()
    }

    /// The navigation's wheel command arrived at `now`.
    pub fn on_wheel_command(&mut self, w: &WheelSpeeds, now: Duration) {
        let (u, om) = twist_from_wheels(
            self.drive.wheel_radius_m,
            self.drive.track_m,
            w.left_radps,
            w.right_radps,
        );
        self.mux.input(NAV_INPUT, u, om, now.as_secs_f64());
    }

    /// A teleoperation command arrived at `now`.
    pub fn on_teleop(&mut self, v: &VelocityCommand, now: Duration) {
        self.mux
            .input(TELEOP_INPUT, v.u_mps, v.omega_radps, now.as_secs_f64());
    }

    /// The operator's safety message arrived: the e-stop input (`!EX` at once), an operator reset (`!MG`,
    /// only with the e-stop released), and the dead-man heartbeat.
    pub fn on_safety(&mut self, m: &SafetyCommand, now: Duration) {
        let pressed = m.estop != 0;
        self.driver.set_estop(pressed);
        self.mux.lock(0, pressed, now.as_secs_f64());
        if m.reset != 0 && !pressed {
            self.driver.operator_reset();
        }
    }

    /// One step at `now` (monotonic; stamps of the outputs are `now` in ns).
    pub fn spin(&mut self, now: Duration) -> RoboteqOutputs {
        let dt = self
            .last_spin
            .map(|t| now.saturating_sub(t).as_secs_f64())
            .unwrap_or(0.0);
        self.last_spin = Some(now);
        let t_s = now.as_secs_f64();
        let out = self.mux.output(t_s);
        match out {
            // A lock (dead-man lost, operator pause) is a safety stop: zero at once, the controller's own
            // deceleration (MDEC) ramps the motors, not the wheel limits.
            MuxOutput::Locked { .. } => {
                self.last_wheels = (0.0, 0.0);
                self.driver.set_command(0.0, 0.0, now);
            }
            MuxOutput::Command {
                u_mps,
                omega_rad_s,
                stamp_s,
                ..
            } => {
                let req = wheels_from_twist(
                    self.drive.wheel_radius_m,
                    self.drive.track_m,
                    u_mps,
                    omega_rad_s,
                );
                let w = self.limits.apply(req, self.last_wheels, dt);
                self.last_wheels = w;
                // Aged from the winning input's arrival, so the driver's 300 ms rule counts from there.
                self.driver
                    .set_command(w.0, w.1, Duration::from_secs_f64(stamp_s.max(0.0)));
            }
            MuxOutput::Idle => {}
        }
        let status = self.driver.spin(now);
        // The wheels are being stopped (stale input, link down, fault): ramp up from zero later.
        if status.upstream_stale || status.state != LinkState::Ready {
            self.last_wheels = (0.0, 0.0);
        }
        let t = *self.driver.telemetry();
        let stamp_ns = now.as_nanos() as u64;
        let fresh = t.stamp > self.last_telemetry;
        self.last_telemetry = t.stamp;
        let wheel_speeds = fresh.then_some(WheelSpeeds {
            stamp_ns,
            left_radps: t.wheel_rad_s[0],
            right_radps: t.wheel_rad_s[1],
        });
        let mut odometry = None;
        if t.counter_readings > self.last_readings {
            self.last_readings = t.counter_readings;
            let dt = self
                .last_counts_at
                .map(|p| t.stamp.saturating_sub(p).as_secs_f64())
                .unwrap_or(0.0);
            self.last_counts_at = Some(t.stamp);
            let twist = if dt > 0.0 {
                self.odom
                    .step_counts(t.counts[0], t.counts[1], None, dt)
                    .unwrap_or_default()
            } else {
                let _ = self.odom.step_counts(t.counts[0], t.counts[1], None, 1.0);
                Default::default()
            };
            odometry = Some(crate::nodes::odometry_message(stamp_ns, &self.odom, twist));
        }
        let motor_status = MotorStatus {
            stamp_ns,
            encoder_counts: t.counts,
            current_a: [t.current_a[0] as f32, t.current_a[1] as f32],
            battery_v: t.battery_v as f32,
            fault_flags: t.fault_flags.0 as u32,
            status_flags: t.status_flags.0 as u32,
            link_ok: self.driver.telemetry_fresh() as u32,
        };
        RoboteqOutputs {
            status,
            wheel_speeds,
            odometry,
            motor_status,
        }
    }
}

/// CLOCK_MONOTONIC as a `Duration`: the clock every real-robot node stamps with, so stamps from different
/// processes (camera images, odometry) compare.
pub fn monotonic_now() -> Duration {
    use rowpilot_core::time::{Clock, SystemClock};
    Duration::from_nanos(SystemClock.now().as_ns())
}

/// Run the motor node on the bus until Ctrl-C (the bus's shutdown): subscribes to the wheel
/// commands and teleop, publishes wheel speeds, odometry and motor status. On the way out it
/// commands zero and waits for the acknowledgement (or 0.5 s).
pub fn run_roboteq_node<C: Connector>(
    node: &mut RoboteqNode<C>,
    bus_config: &rowpilot_bus::BusConfig,
    stop: &dyn Fn() -> bool,
) -> Result<(), rowpilot_bus::BusError> {
    use rowpilot_msgs::topics::{
        MOTOR_STATUS, ODOMETRY, SAFETY, TELEOP, WHEEL_COMMANDS, WHEEL_SPEEDS,
    };
    let bus = rowpilot_bus::Bus::<rowpilot_bus::Ipc>::new(&rowpilot_bus::BusConfig {
        node_name: "roboteq".into(),
        namespace: bus_config.namespace.clone(),
    })?;
    let cmds = bus.subscriber::<WheelSpeeds>(&WHEEL_COMMANDS)?;
    let teleop = bus.subscriber::<VelocityCommand>(&TELEOP)?;
    let safety = bus.subscriber::<SafetyCommand>(&SAFETY)?;
    let speeds = bus.publisher::<WheelSpeeds>(&WHEEL_SPEEDS)?;
    let odom = bus.publisher::<WheelOdometry>(&ODOMETRY)?;
    let status = bus.publisher::<MotorStatus>(&MOTOR_STATUS)?;
    let mut next_status = Duration::ZERO;
    while !stop() && !bus.shutdown_requested() {
        let now = monotonic_now();
        while let Some(w) = cmds.take()? {
            node.on_wheel_command(&w, now);
        }
        while let Some(v) = teleop.take()? {
            node.on_teleop(&v, now);
        }
        while let Some(m) = safety.take()? {
            node.on_safety(&m, now);
        }
        let out = node.spin(now);
        if let Some(w) = out.wheel_speeds {
            speeds.send(&w)?;
        }
        if let Some(o) = out.odometry {
            odom.send(&o)?;
        }
        if now >= next_status {
            next_status = now + Duration::from_millis(100);
            status.send(&out.motor_status)?;
        }
        let wait = node.driver().idle_wait(now);
        if !wait.is_zero() {
            std::thread::sleep(wait);
        }
    }
    // Leave the wheels at zero: command it and give the controller time to acknowledge.
    let t0 = monotonic_now();
    while monotonic_now().saturating_sub(t0) < Duration::from_millis(500) {
        let now = monotonic_now();
        node.driver().set_command(0.0, 0.0, now);
        let s = node.spin(now);
        if s.status.commanded_rad_s == [0.0, 0.0]
            && now.saturating_sub(t0) > Duration::from_millis(120)
        {
            break;
        }
    }
    Ok(())
}
