//! The paper's comparison (Fig. 8): every controller tracks the figure eight on the model (1) with slow and
//! fast motor dynamics; the tracking error |h_d − h| is reported as RMS.
//!
//! Run `cargo run -p rowpilot-control --example paper_table` for the table in the README.

use super::dynamic::DynamicController;
use super::estimator::GradientEstimator;
use super::kinematic::KinematicTracker;
use super::model::{State, THETA_HAT0, Theta, Unicycle};
use super::mrac::Mrac;
use super::trajectory::FigureEight;

/// The controllers compared.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum Controller {
    /// (8) alone: ν_ref = ν_c.
    Kinematic,
    /// (8) + (12) with the fixed nominal θ̂0.
    Dynamic,
    /// (8) + (36): (12) with θ̂ from the estimator (34).
    AdaptiveDynamic,
    /// (8) + the MRAC (43), (56).
    Mrac,
}

impl Controller {
    /// All four, in the paper's order.
    pub const ALL: [Controller; 4] = [
        Controller::Kinematic,
        Controller::Dynamic,
        Controller::AdaptiveDynamic,
        Controller::Mrac,
    ];

    /// A short name.
    pub fn name(self) -> &'static str {
        match self {
            Controller::Kinematic => "kinematic",
            Controller::Dynamic => "dynamic",
            Controller::AdaptiveDynamic => "adaptive dynamic",
            Controller::Mrac => "MRAC",
        }
    }
}

/// What a run produced.
#[derive(Clone, Debug, PartialEq)]
pub struct RunResult {
    /// RMS of |h̃| over the whole run (m).
    pub rms_m: f64,
    /// RMS of |h̃| over the last period (m).
    pub rms_last_period_m: f64,
    /// Final θ̂ (adaptive dynamic) or the fixed one.
    pub theta_hat: Theta,
    /// RMS of the MRAC's model-following errors (u, ω) over the first and the last period.
    pub mrac_error_first_last: Option<([f64; 2], [f64; 2])>,
}

/// Track `periods` periods of `traj` with `controller` on a robot with true parameters `theta`.
pub fn run(
    controller: Controller,
    theta: Theta,
    traj: FigureEight,
    periods: f64,
    dt: f64,
) -> RunResult {
    let a = 0.10;
    let plant = Unicycle { theta, a };
    let kin = KinematicTracker {
        a,
        ..Default::default()
    };
    let mut dynamic = DynamicController::default();
    let mut est = GradientEstimator::new(THETA_HAT0, [1.0; 6]);
    let mut mrac = Mrac::default();
    let mut s = State::default();
    let n = (periods * traj.period_s() / dt).round() as usize;
    let last = (traj.period_s() / dt).round() as usize;
    let (mut sum, mut sum_last) = (0.0, 0.0);
    let (mut me_first, mut me_last) = ([0.0f64; 2], [0.0f64; 2]);
    for i in 0..n {
        let t = i as f64 * dt;
        let (xd, yd) = traj.position(t);
        let e2 = (xd - s.x).powi(2) + (yd - s.y).powi(2);
        sum += e2;
        if i + last >= n {
            sum_last += e2;
        }
        let nu_c = {
            let (u, w) = kin.command((s.x, s.y), s.psi, (xd, yd), traj.velocity(t));
            [u, w]
        };
        let nu = [s.u, s.omega];
        let nu_ref = match controller {
            Controller::Kinematic => nu_c,
            Controller::Dynamic => dynamic.command(nu_c, nu, &THETA_HAT0, dt),
            Controller::AdaptiveDynamic => {
                let th = est.theta;
                dynamic.command(nu_c, nu, &th, dt)
            }
            Controller::Mrac => {
                let e = [mrac.u.error(s.u), mrac.omega.error(s.omega)];
                if i < last {
                    me_first = [me_first[0] + e[0] * e[0], me_first[1] + e[1] * e[1]];
                }
                if i + last >= n {
                    me_last = [me_last[0] + e[0] * e[0], me_last[1] + e[1] * e[1]];
                }
                mrac.command(nu, nu_c, dt)
            }
        };
        let next = plant.step(&s, nu_ref[0], nu_ref[1], dt);
        if controller == Controller::AdaptiveDynamic {
            est.update(nu_ref, nu, [next.u, next.omega], dt);
        }
        s = next;
    }
    let k = last.min(n).max(1) as f64;
    RunResult {
        rms_m: (sum / n.max(1) as f64).sqrt(),
        rms_last_period_m: (sum_last / k).sqrt(),
        theta_hat: if controller == Controller::AdaptiveDynamic {
            est.theta
        } else {
            THETA_HAT0
        },
        mrac_error_first_last: (controller == Controller::Mrac).then(|| {
            (
                [(me_first[0] / k).sqrt(), (me_first[1] / k).sqrt()],
                [(me_last[0] / k).sqrt(), (me_last[1] / k).sqrt()],
            )
        }),
    }
}

/// The estimator alone, driven by the kinematic controller on the figure eight: θ̂ over time (for Fig. 6).
pub fn estimate_parameters(
    theta: Theta,
    traj: FigureEight,
    seconds: f64,
    dt: f64,
    gamma: [f64; 6],
) -> Theta {
    let a = 0.10;
    let plant = Unicycle { theta, a };
    let kin = KinematicTracker {
        a,
        ..Default::default()
    };
    let mut est = GradientEstimator::new(THETA_HAT0, gamma);
    let mut s = State::default();
    let n = (seconds / dt).round() as usize;
    for i in 0..n {
        let t = i as f64 * dt;
        let (u, w) = kin.command((s.x, s.y), s.psi, traj.position(t), traj.velocity(t));
        let next = plant.step(&s, u, w, dt);
        est.update([u, w], [s.u, s.omega], [next.u, next.omega], dt);
        s = next;
    }
    est.theta
}
