//! R21 (roboteq.md §2.3): perception lost → stop. The controller node is fed scripted inputs:
//! it follows a row, then the row estimates stop (publisher dead), turn to garbage (NaN) or
//! carry stale stamps; each time the velocity command is zero within PERCEPTION_STALE (300 ms)
//! plus one control period, the reason is reported as `stale`, the wheels ramp down, and
//! following resumes when fresh perception returns.

use rowpilot_control::nav::{NavConfig, NavState};
use rowpilot_control::wheels::WheelLimits;
use rowpilot_core::Frame;
use rowpilot_msgs::{ReasonCode, RowEstimate, WheelOdometry};
use rowpilot_nodes::nodes::{ControllerNode, PERCEPTION_TIMEOUT_S};

const DT_NS: u64 = 16_666_667; // 60 Hz

#[derive(Clone, Copy, PartialEq)]
enum Feed {
    Fresh,
    Silent,
    Garbage,
    StaleStamp,
}

struct Bench {
    node: ControllerNode,
    t_ns: u64,
    x: f64,
}

impl Bench {
    fn new() -> Bench {
        let nav = NavConfig {
            rows: None,
            ..NavConfig::default()
        };
        Bench {
            node: ControllerNode::new(nav, WheelLimits::default(), 0.2698, 0.985),
            t_ns: 0,
            x: 0.0,
        }
    }

    fn estimate(&self, stamp_ns: u64, garbage: bool) -> RowEstimate {
        // The row is the odom x axis (the robot drives on it).
        let v = if garbage { f64::NAN } else { 0.0 };
        RowEstimate {
            stamp_ns,
            state: [self.x + 1.0, v, 0.0, 1.0],
            covariance: [0.0; 16],
            yaw_rad: 0.0,
            nis: 1.0,
            frame: Frame::Odom.code(),
            valid: 1,
            accepted: 1,
            rejected: 0,
        }
    }

    /// One control tick; returns (u command, mean wheel speed, state, reason).
    fn tick(&mut self, feed: Feed) -> (f64, f64, u32, u32) {
        self.t_ns += DT_NS;
        match feed {
            Feed::Fresh => self.node.on_row_estimate(&self.estimate(self.t_ns, false)),
            Feed::Garbage => self.node.on_row_estimate(&self.estimate(self.t_ns, true)),
            Feed::StaleStamp => self
                .node
                .on_row_estimate(&self.estimate(self.t_ns.saturating_sub(2_000_000_000), false)),
            Feed::Silent => {}
        }
        let odom = WheelOdometry {
            stamp_ns: self.t_ns,
            x_m: self.x,
            y_m: 0.0,
            yaw_rad: 0.0,
            u_mps: 0.0,
            omega_radps: 0.0,
            distance_m: self.x,
            frame: Frame::Odom.code(),
            child_frame: Frame::BaseLink.code(),
        };
        let out = self.node.step(&odom, false);
        let wheel = 0.5 * (out.wheels.left_radps + out.wheels.right_radps);
        self.x += wheel * 0.2698 * DT_NS as f64 * 1e-9;
        (out.command.u_mps, wheel, out.state.state, out.state.reason)
    }

    fn follow(&mut self) {
        for _ in 0..600 {
            self.tick(Feed::Fresh);
        }
        assert_eq!(self.node.navigator().state(), NavState::FollowRow);
        let (u, w, _, _) = self.tick(Feed::Fresh);
        assert!(u > 0.2 && w > 0.5, "following at speed: u {u}, wheel {w}");
    }
}

fn loss(feed: Feed) {
    let mut b = Bench::new();
    b.follow();
    let t_loss = b.t_ns;
    let mut zero_at = None;
    let mut stopped_at = None;
    for _ in 0..180 {
        let (u, w, state, reason) = b.tick(feed);
        if u == 0.0 && zero_at.is_none() {
            zero_at = Some(b.t_ns - t_loss);
            assert_eq!(reason, ReasonCode::Stale.code());
            assert_eq!(state, NavState::FollowRow.code(), "held, not aborted");
        }
        if w == 0.0 && stopped_at.is_none() {
            stopped_at = Some(b.t_ns - t_loss);
        }
    }
    let zero = zero_at.expect("never stopped") as f64 * 1e-9;
    let stopped = stopped_at.expect("wheels never stopped") as f64 * 1e-9;
    println!(
        "R21 {:?}: zero command after {:.0} ms, wheels at rest after {:.0} ms",
        feed as u8,
        zero * 1e3,
        stopped * 1e3
    );
    // The last fresh estimate was stamped at t_loss (the same tick for StaleStamp's last fresh one).
    assert!(
        zero <= PERCEPTION_TIMEOUT_S + DT_NS as f64 * 1e-9 + 1e-9,
        "{zero}"
    );
    // Controlled stop: 1.1 rad/s at 1.85 rad/s² takes 0.6 s more.
    assert!(stopped <= zero + 0.8, "{stopped}");
    // Perception back: following resumes.
    let mut resumed = false;
    for _ in 0..120 {
        let (u, _, state, _) = b.tick(Feed::Fresh);
        resumed |= u > 0.2 && state == NavState::FollowRow.code();
    }
    assert!(resumed);
}

#[test]
fn r21_publisher_dead() {
    loss(Feed::Silent);
}

#[test]
fn r21_garbage_estimates() {
    loss(Feed::Garbage);
}

#[test]
fn r21_stale_stamps() {
    loss(Feed::StaleStamp);
}

#[test]
fn no_motion_before_perception_arrives() {
    let mut b = Bench::new();
    for _ in 0..120 {
        let (u, w, _, reason) = b.tick(Feed::Silent);
        assert_eq!((u, w), (0.0, 0.0));
        assert_eq!(reason, ReasonCode::Stale.code());
    }
}
