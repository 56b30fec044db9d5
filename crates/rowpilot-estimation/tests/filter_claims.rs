//! The claims for the row filter, on scripted measurements of a straight row (no simulator needed).
//!
//! The robot drives along the row y = 0 at 0.3 m/s; a detector reports the row 10 times a second with
//! Method-1-like noise (σ = 2 cm lateral, 1.7° heading; thesis Fig. 6.6 shows Method 1 noisier than Method 2).

use nalgebra::Point2;
use rowpilot_core::Line2;
use rowpilot_estimation::{GateConfig, Outcome, RowFilter, RowFilterConfig};

/// xorshift64* with Box–Muller: deterministic, no dependency.
struct Rng(u64);
impl Rng {
    fn uniform(&mut self) -> f64 {
        self.0 ^= self.0 >> 12;
        self.0 ^= self.0 << 25;
        self.0 ^= self.0 >> 27;
        (self.0.wrapping_mul(0x2545_F491_4F6C_DD1D) >> 11) as f64 / (1u64 << 53) as f64
    }
    fn normal(&mut self) -> f64 {
        let (u1, u2) = (self.uniform().max(1e-300), self.uniform());
        (-2.0 * u1.ln()).sqrt() * (std::f64::consts::TAU * u2).cos()
    }
}

const SIGMA_LAT: f64 = 0.02;
const SIGMA_ANG: f64 = 0.03;

/// Lateral offset (m) and heading error (rad) of `line` against the true row y = 0, at x.
fn errors(line: &Line2, x: f64) -> (f64, f64) {
    let t = Line2::new(0.0, 0.0, 0.0);
    let foot = rowpilot_estimation::line_state::foot_of(line, Point2::new(x, 0.0));
    (
        t.signed_distance(foot),
        rowpilot_core::angle::undirected_diff(line.yaw, 0.0),
    )
}

struct Run {
    raw_lat: Vec<f64>,
    raw_ang: Vec<f64>,
    est_lat: Vec<f64>,
    est_ang: Vec<f64>,
}

fn run(config: RowFilterConfig, outlier_rate: f64, seed: u64) -> Run {
    let mut rng = Rng(seed);
    let mut f = RowFilter::new(config);
    let mut r = Run {
        raw_lat: vec![],
        raw_ang: vec![],
        est_lat: vec![],
        est_ang: vec![],
    };
    for k in 0..3000 {
        let x = 0.03 * k as f64;
        let (mut lat, mut ang) = (SIGMA_LAT * rng.normal(), SIGMA_ANG * rng.normal());
        if k > 50 && rng.uniform() < outlier_rate {
            // A gross false detection: the neighbouring row or a weed line, 0.25–0.5 m off, up to ±0.3 rad.
            let side = if rng.uniform() < 0.5 { -1.0 } else { 1.0 };
            lat = side * (0.25 + 0.25 * rng.uniform());
            ang = 0.3 * (2.0 * rng.uniform() - 1.0);
        }
        // Measured line through (x + 0.7, lat) (the image sees ahead of the robot) with heading `ang`; its
        // offset where the robot is then is lat − 0.7·tan(ang); report the line, not a point.
        let z = Line2::new(x + 0.7, lat + 0.7 * ang.tan(), ang);
        let (zl, za) = errors(&z, x);
        let u = f.step(&z, Point2::new(x, 0.0));
        assert_ne!(u.outcome, Outcome::Invalid);
        if k > 100 {
            let (el, ea) = errors(&f.estimate().unwrap(), x);
            r.raw_lat.push(zl);
            r.raw_ang.push(za);
            r.est_lat.push(el);
            r.est_ang.push(ea);
        }
    }
    r
}

fn std(v: &[f64]) -> f64 {
    let m = v.iter().sum::<f64>() / v.len() as f64;
    (v.iter().map(|x| (x - m).powi(2)).sum::<f64>() / v.len() as f64).sqrt()
}

fn max_abs(v: &[f64]) -> f64 {
    v.iter().fold(0.0, |a, x| a.max(x.abs()))
}

fn ungated() -> RowFilterConfig {
    RowFilterConfig {
        gate: GateConfig {
            enabled: false,
            ..Default::default()
        },
        ..RowFilterConfig::default()
    }
}

#[test]
fn filter_reduces_method1_noise_at_least_threefold() {
    // (7.2) is the thesis's Q/R for Method 1 on the robot; (6.2)'s much larger R converges over ~300 updates.
    for config in [RowFilterConfig::default(), ungated()] {
        let r = run(config, 0.0, 7);
        let (rl, el) = (std(&r.raw_lat), std(&r.est_lat));
        let (ra, ea) = (std(&r.raw_ang), std(&r.est_ang));
        println!(
            "lateral σ raw {rl:.4} m filtered {el:.4} m; heading σ raw {ra:.4} filtered {ea:.4} rad"
        );
        assert!(rl / el >= 3.0, "lateral only {:.2}×", rl / el);
        assert!(ra / ea >= 3.0, "heading only {:.2}×", ra / ea);
    }
}

#[test]
fn gating_keeps_gross_outliers_out() {
    let gated = run(RowFilterConfig::default(), 0.05, 11);
    let plain = run(ungated(), 0.05, 11);
    let (g, p) = (max_abs(&gated.est_lat), max_abs(&plain.est_lat));
    println!("max lateral error with 5 % outliers: gated {g:.4} m, ungated {p:.4} m");
    assert!(g < 0.02, "gated filter pulled off by {g} m");
    assert!(
        p > 0.02,
        "ungated filter should be pulled off by the outliers, max {p} m"
    );
    assert!(p > 1.5 * g);
}
