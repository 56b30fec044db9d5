//! Prints the appendix-B comparison (paper Fig. 8) as a Markdown table: tracking-error RMS of every controller on
//! the figure eight (r_e = 1 m, ω_e = 0.3 rad/s, a = 0.10 m), slow and fast motor dynamics.
//!
//! `cargo run --release -p rowpilot-control --example paper_table`

use rowpilot_control::paper::compare::{Controller, run};
use rowpilot_control::paper::model::{THETA_FAST, THETA_SLOW};
use rowpilot_control::paper::trajectory::FigureEight;

fn main() {
    let traj = FigureEight::default();
    println!(
        "| controller | slow: RMS (cm) | slow: last period (cm) | fast: RMS (cm) | fast: last period (cm) |"
    );
    println!("|---|---|---|---|---|");
    for c in Controller::ALL {
        let s = run(c, THETA_SLOW, traj, 3.0, 0.01);
        let f = run(c, THETA_FAST, traj, 3.0, 0.01);
        println!(
            "| {} | {:.2} | {:.2} | {:.2} | {:.2} |",
            c.name(),
            100.0 * s.rms_m,
            100.0 * s.rms_last_period_m,
            100.0 * f.rms_m,
            100.0 * f.rms_last_period_m
        );
    }
}
