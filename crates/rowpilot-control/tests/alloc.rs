//! The control loop (row filter → state machine → row/turn controllers → wheel limits) and the paper's
//! controllers allocate nothing per step.

use rowpilot_control::paper::dynamic::DynamicController;
use rowpilot_control::paper::estimator::GradientEstimator;
use rowpilot_control::paper::model::{State, THETA_HAT0, THETA_SLOW, Unicycle};
use rowpilot_control::paper::mrac::Mrac;
use rowpilot_control::{NavConfig, NavInput, Navigator, WheelLimits, wheels::wheels_from_twist};
use rowpilot_core::{Line2, Pose2};
use rowpilot_estimation::{Odometry, OdometryConfig, RowFilter, RowFilterConfig, row_in_odom};
use std::alloc::{GlobalAlloc, Layout, System};
use std::sync::atomic::{AtomicUsize, Ordering};

struct Counting;
static ALLOCS: AtomicUsize = AtomicUsize::new(0);

unsafe impl GlobalAlloc for Counting {
    unsafe fn alloc(&self, l: Layout) -> *mut u8 {
        ALLOCS.fetch_add(1, Ordering::Relaxed);
        unsafe { System.alloc(l) }
    }
    unsafe fn dealloc(&self, p: *mut u8, l: Layout) {
        unsafe { System.dealloc(p, l) }
    }
    unsafe fn realloc(&self, p: *mut u8, l: Layout, n: usize) -> *mut u8 {
        ALLOCS.fetch_add(1, Ordering::Relaxed);
        unsafe { System.realloc(p, l, n) }
    }
}

#[global_allocator]
static GLOBAL: Counting = Counting;

#[test]
fn control_loop_steps_do_not_allocate() {
    let mut nav = Navigator::new(NavConfig::default());
    let mut filter = RowFilter::new(RowFilterConfig::default());
    let mut odom = Odometry::new(OdometryConfig::default(), Pose2::IDENTITY);
    let limits = WheelLimits::default();
    let (mut wheels, dt) = ((0.0, 0.0), 0.05);
    let plant = Unicycle {
        theta: THETA_SLOW,
        a: 0.1,
    };
    let mut dynamic = DynamicController::default();
    let mut est = GradientEstimator::new(THETA_HAT0, [1.0; 6]);
    let mut mrac = Mrac::default();
    let mut s = State::default();
    let before = ALLOCS.load(Ordering::Relaxed);
    for k in 0..2000 {
        let t = k as f64 * dt;
        let pose = odom.pose();
        // A row under the robot while x < 6 m, none after (so the machine goes on to end of row and turn).
        let seen = (pose.x < 6.0).then(|| Line2::new(1.0, 0.01 * (k % 7) as f64, -pose.yaw));
        let updated = seen.is_some_and(|z| {
            let m = row_in_odom(&z, &pose);
            filter.step(&m.line, m.anchor).outcome.accepted()
        });
        let o = nav.step(&NavInput {
            t_s: t,
            pose,
            row: filter.estimate(),
            row_updated: updated,
            estop: false,
        });
        if o.reset_row_filter {
            filter.reset();
        }
        wheels = limits.apply(
            wheels_from_twist(0.2698, 0.985, o.u_mps, o.omega_rad_s),
            wheels,
            dt,
        );
        odom.step_speeds(wheels.0, wheels.1, Some(0.0), dt).unwrap();
        let nu_c = [0.3, 0.1 * (t * 0.3).sin()];
        let nu = [s.u, s.omega];
        let r = dynamic.command(nu_c, nu, &est.theta.clone(), dt);
        let next = plant.step(&s, r[0], r[1], dt);
        est.update(r, nu, [next.u, next.omega], dt);
        let _ = mrac.command(nu, nu_c, dt);
        s = next;
    }
    assert_eq!(ALLOCS.load(Ordering::Relaxed) - before, 0);
    assert!(
        nav.rows_completed() >= 1,
        "the loop should have reached the end of the row"
    );
}
