//! The motor node on a virtual clock against the emulated controller: teleop preempts navigation and hands
//! back (R20), the operator's e-stop writes `!EX` and only an explicit reset releases it (R14), the dead-man
//! heartbeat stops the wheels when the remote goes quiet (R20), and odometry follows the counters.

use rowpilot_estimation::DiffDrive;
use rowpilot_msgs::{SafetyCommand, VelocityCommand, WheelSpeeds};
use rowpilot_nodes::roboteq_node::RoboteqNode;
use rowpilot_roboteq::emulator::Loopback;
use rowpilot_roboteq::{Connector, DriverConfig, EmulatorConfig, LinkState, Mdc2230};
use std::time::Duration;

struct Conn(Loopback);
impl Connector for Conn {
    type Port = Loopback;
    fn connect(&mut self) -> std::io::Result<Loopback> {
        Ok(self.0.clone())
    }
}

fn ms(t: f64) -> Duration {
    Duration::from_secs_f64(t / 1000.0)
}

struct Bench {
    link: Loopback,
    node: RoboteqNode<Conn>,
    t: f64,
}

impl Bench {
    fn new(deadman: Option<f64>) -> Bench {
        let link = Loopback::new(Mdc2230::new(EmulatorConfig::default()));
        let node = RoboteqNode::with_deadman(
            DriverConfig::default(),
            Conn(link.clone()),
            DiffDrive::default(),
            rowpilot_control::wheels::WheelLimits::default(),
            deadman,
        );
        let mut b = Bench { link, node, t: 0.0 };
        while b.step().status.state != LinkState::Ready {
            assert!(b.t < 2000.0);
        }
        b
    }
    fn step(&mut self) -> rowpilot_nodes::roboteq_node::RoboteqOutputs {
        self.t += 1.0;
        self.link.advance(self.t);
        self.node.spin(ms(self.t))
    }
    /// Run for `dur` ms calling `feed` every 20 ms.
    fn run(&mut self, dur: f64, mut feed: impl FnMut(&mut RoboteqNode<Conn>, Duration)) {
        let end = self.t + dur;
        while self.t < end {
            if (self.t as u64).is_multiple_of(20) {
                feed(&mut self.node, ms(self.t));
            }
            self.step();
        }
    }
    fn commands(&self) -> (i32, i32) {
        self.link.with_model(|m| (m.command(0), m.command(1)))
    }
}

fn nav(n: &mut RoboteqNode<Conn>, now: Duration) {
    n.on_wheel_command(
        &WheelSpeeds {
            stamp_ns: 0,
            left_radps: 1.0,
            right_radps: 1.0,
        },
        now,
    );
}

fn safety(estop: u32, reset: u32) -> SafetyCommand {
    SafetyCommand {
        stamp_ns: 0,
        estop,
        reset,
    }
}

#[test]
fn teleop_preempts_navigation_and_hands_back() {
    let mut b = Bench::new(None);
    b.run(1500.0, nav);
    let (l, r) = b.commands();
    assert!(l > 0 && l == r, "navigation drives straight: {l} {r}");
    // The joystick turns on the spot.
    b.run(1500.0, |n, now| {
        nav(n, now);
        n.on_teleop(
            &VelocityCommand {
                stamp_ns: 0,
                u_mps: 0.0,
                omega_radps: 0.5,
                source: 1,
                reserved: 0,
            },
            now,
        );
    });
    let (l, r) = b.commands();
    assert!(l < 0 && r > 0, "teleop wins: {l} {r}");
    // Released: navigation again after the 0.3 s teleop timeout.
    b.run(2000.0, nav);
    let (l, r) = b.commands();
    assert!(l > 0 && l == r, "back to navigation: {l} {r}");
}

#[test]
fn estop_and_explicit_reset() {
    let mut b = Bench::new(None);
    b.run(1000.0, nav);
    let t_press = b.t;
    b.run(200.0, |n, now| {
        nav(n, now);
        n.on_safety(&safety(1, 0), now);
    });
    let ex = b
        .link
        .with_model(|m| m.log().find(|l| l.line == "!EX").map(|l| l.t_ms));
    assert!(ex.expect("no !EX") - t_press <= 21.0);
    assert!(b.link.with_model(|m| m.estopped()));
    // Released without a reset: still stopped; a reset while pressed is ignored.
    b.run(500.0, |n, now| {
        nav(n, now);
        n.on_safety(&safety(0, 0), now);
    });
    assert!(b.link.with_model(|m| m.estopped()));
    b.run(100.0, |n, now| n.on_safety(&safety(1, 1), now));
    assert!(!b.link.with_model(|m| m.log().any(|l| l.line == "!MG")));
    // Released and reset: `!MG`, then driving again on fresh commands.
    b.run(100.0, |n, now| n.on_safety(&safety(0, 1), now));
    assert!(b.link.with_model(|m| m.log().any(|l| l.line == "!MG")));
    b.run(1500.0, |n, now| {
        nav(n, now);
        n.on_safety(&safety(0, 0), now);
    });
    assert!(!b.link.with_model(|m| m.estopped()));
    assert!(b.commands().0 > 0);
}

#[test]
fn deadman_heartbeat_stops_the_wheels() {
    let mut b = Bench::new(Some(0.5));
    // No heartbeat yet: nothing moves.
    b.run(800.0, nav);
    assert_eq!(b.commands(), (0, 0));
    b.run(1500.0, |n, now| {
        nav(n, now);
        n.on_safety(&safety(0, 0), now);
    });
    assert!(b.commands().0 > 0);
    // The remote goes quiet: zero within the lock timeout + one period.
    let t_lost = b.t;
    let mut zero_at = None;
    let end = b.t + 1500.0;
    while b.t < end {
        if (b.t as u64).is_multiple_of(20) {
            nav(&mut b.node, ms(b.t));
        }
        b.step();
        if zero_at.is_none() && b.commands() == (0, 0) {
            zero_at = Some(b.t - t_lost);
        }
    }
    let z = zero_at.expect("never stopped");
    assert!(z <= 500.0 + 50.0 + 20.0, "zero after {z} ms");
}
