//! The appendix-B paper's claims on its own model (1): parameter convergence on the figure eight, MRAC
//! model-following error to zero, and the ordering of Fig. 8 (slow dynamics: the kinematic controller alone is
//! not enough; faster dynamics: MRAC improves greatly).

use rowpilot_control::paper::compare::{Controller, estimate_parameters, run};
use rowpilot_control::paper::model::{THETA_FAST, THETA_HAT0, THETA_SLOW};
use rowpilot_control::paper::trajectory::FigureEight;

#[test]
fn adaptive_estimate_converges_to_the_true_parameters() {
    let traj = FigureEight {
        radius_m: 1.0,
        omega_rad_s: 0.3,
    };
    let th = estimate_parameters(THETA_SLOW, traj, 600.0, 0.01, [1.0; 6]);
    let err0: f64 = THETA_HAT0
        .iter()
        .zip(THETA_SLOW)
        .map(|(a, b)| (a - b).abs())
        .fold(0.0, f64::max);
    let err: f64 = th
        .iter()
        .zip(THETA_SLOW)
        .map(|(a, b)| (a - b).abs())
        .fold(0.0, f64::max);
    println!("θ̂ = {th:.3?} (true {THETA_SLOW:?}); max error {err0:.3} → {err:.4}");
    assert!(
        err < 0.05 * err0.max(0.1),
        "θ̂ did not converge: max error {err}"
    );
}

#[test]
fn mrac_model_following_error_goes_to_zero() {
    // On the linear plant (37) the MRAC is derived for (θ3 = θ5 = 0), e → 0 (55).
    let mut linear = THETA_SLOW;
    linear[2] = 0.0;
    linear[4] = 0.0;
    let r = run(Controller::Mrac, linear, FigureEight::default(), 20.0, 0.01);
    let (first, last) = r.mrac_error_first_last.unwrap();
    println!("MRAC, linear plant: e_u, e_ω RMS first period {first:.4?}, last period {last:.5?}");
    assert!(last[0] < 0.05 * first[0] && last[1] < 0.01 * first[1]);
    // On the full model (1) the couplings θ3·ω², θ5·u·ω are unmodelled: the error still shrinks ≥ 5×.
    let r = run(
        Controller::Mrac,
        THETA_SLOW,
        FigureEight::default(),
        6.0,
        0.01,
    );
    let (first, last) = r.mrac_error_first_last.unwrap();
    println!("MRAC, full model: e_u, e_ω RMS first period {first:.4?}, last period {last:.5?}");
    assert!(last[0] < 0.2 * first[0] && last[1] < 0.2 * first[1]);
}

#[test]
fn fig_8_ordering() {
    let traj = FigureEight::default();
    let slow: Vec<f64> = Controller::ALL
        .iter()
        .map(|c| run(*c, THETA_SLOW, traj, 3.0, 0.01).rms_last_period_m)
        .collect();
    let fast: Vec<f64> = Controller::ALL
        .iter()
        .map(|c| run(*c, THETA_FAST, traj, 3.0, 0.01).rms_last_period_m)
        .collect();
    println!(
        "last-period RMS (m), kinematic/dynamic/adaptive/MRAC: slow {slow:.4?} fast {fast:.4?}"
    );
    // Slow dynamics: every dynamic-model controller beats the kinematic one; adaptation beats the fixed θ̂0.
    assert!(slow[1] < slow[0] && slow[2] < slow[0] && slow[3] < slow[0]);
    assert!(slow[2] < slow[1]);
    // MRAC improves when the dynamics are faster (the paper saw it improve greatly with its lower adaptation
    // gains; ours, γ = 30, is already good on the slow robot); the adaptive dynamic controller is good in both.
    assert!(fast[3] < slow[3]);
    assert!(slow[2] < 0.03 && fast[2] < 0.03);
}
