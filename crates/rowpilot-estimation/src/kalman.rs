//! The row Kalman filter (thesis 3.4, eq. 3.21) with innovation gating and a health signal.
//!
//! The row does not move, so the model is the identity: with x = [x_p, y_p, sin(α/2), cos(α/2)] (3.20),
//!
//! ```text
//! x⁻ = x          P⁻ = P + Q          ỹ = z − x⁻          S = P⁻ + R
//! K = P⁻ S⁻¹      x = x⁻ + K ỹ        P = (I − K) P⁻                        (3.21)
//! ```
//!
//! followed by re-normalising (x3, x4). Q and R default to the thesis's values: (6.3) = (7.2) = (7.3), i.e.
//! Q = 0.1·I, R = diag(10, 10, 100, 100), used for Method 2 in simulation and for both methods on the robot;
//! (6.2), R = diag(100, 100, 10⁴, 10⁴), was Method 1's in simulation ([`RowFilterConfig::thesis_sim_method1`]).
//! The thesis's numbers are relative weights (only Q against R matters for the gain), not physical variances.
//!
//! Measurements and the estimate are aligned first ([`LineState::align`]: anchored at the robot, undirected,
//! double cover), so the innovation is the lateral offset and the heading difference where the robot is.
//!
//! Beyond the thesis:
//! * **Gating.** Because Q and R are not physical, the gate uses its own physical scales: the normalised
//!   innovation squared NIS = (e_lat/σ_lat)² + (e_α/σ_α)² of the aligned measurement; above `chi2` the
//!   measurement is rejected and the estimate is left alone, so a few false detections (a weed row, the
//!   neighbouring row) do not move it. Optionally (`max_consecutive_rejections` > 0) the filter re-initialises
//!   on the measurement after that many rejections in a row: persistent disagreement can mean the estimate is
//!   wrong. It is off by default: at the end of a row the camera sees only the neighbouring beds, and
//!   re-initialising there steers the robot onto the wrong row (seen in the simulated field runs); the state
//!   machine resets the filter whenever a new row is entered instead.
//! * **A young estimate gives way.** After a reset the first measurement *is* the estimate, and at a row's
//!   start that measurement can be wrong (the headland's texture in view, a row's stub): the gate then
//!   rejects the right row for the whole row. So while the estimate is young (`young_updates` measurements
//!   since the reset) `young_max_rejections` (10) rejections in a row re-initialise it. Measured on `furrows`
//!   with the dark-row evidence and no spacing window (`rowpilot --config C sim --field furrows --robot R
//!   --seed N`, C: `[vision] row_spacing_m = 0`, `[vision.vp] evidence = "dark_rows"`, and
//!   `[filter.gate] young_max_rejections = 0` for "off"), seeds 1–10 × both robots: off, Dogmatix seed 8
//!   followed the neighbouring furrow at 12 cm; on, 0.43 cm, every other run unchanged (Dogmatix 0.44 cm
//!   mean RMS, worst 0.73; Asterix 1.11 / 1.43). (With `[vision] center_on_ground = true` the rule also
//!   saved Asterix seed 1, whose first measurement of the third row was off: 2 of 3 rows without it.)
//! * **Health.** Exponentially weighted means of NIS and of the rejection rate, for the state machine.
//! * **Which row is measured.** The measurement is chosen among all rows seen by [`crate::association`]
//!   (the detector's centre row unless the gate or the row the state machine expects says otherwise);
//!   [`RowFilter::nis`] gives the gate's metric without folding a row in.
//!
//! Everything is fixed-size (nalgebra static matrices): no allocation.

use crate::line_state::LineState;
use nalgebra::{Matrix4, Point2, Vector4};
use rowpilot_core::Line2;

/// Innovation gate (physical units).
#[derive(Clone, Debug, PartialEq, serde::Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct GateConfig {
    /// Gate on or off (off = the thesis's filter).
    pub enabled: bool,
    /// Expected lateral innovation standard deviation (m).
    pub sigma_lateral_m: f64,
    /// Expected heading innovation standard deviation (rad).
    pub sigma_angle_rad: f64,
    /// NIS threshold (χ² with 2 degrees of freedom; 13.8 is the 99.9 % quantile).
    pub chi2: f64,
    /// Rejections in a row after which the filter re-initialises on the measurement (0 = never).
    pub max_consecutive_rejections: u32,
    /// A young estimate — at most this many measurements since the last reset (150: 5 s of a 30 Hz camera) —
    /// re-initialises after `young_max_rejections` rejections in a row (or `max_consecutive_rejections`, if
    /// that is set and fewer).
    pub young_updates: u32,
    /// Rejections in a row after which a young estimate re-initialises (0 = never).
    pub young_max_rejections: u32,
}

impl Default for GateConfig {
    fn default() -> Self {
        GateConfig {
            enabled: true,
            sigma_lateral_m: 0.04,
            sigma_angle_rad: 0.05,
            chi2: 13.8,
            max_consecutive_rejections: 0,
            young_updates: 150,
            young_max_rejections: 10,
        }
    }
}

/// Row filter parameters. Every key is optional in a file (defaults: the thesis's (7.2)/(7.3) and the gate).
#[derive(Clone, Debug, PartialEq, serde::Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct RowFilterConfig {
    /// Diagonal of the process noise Q (per update).
    pub q_diag: [f64; 4],
    /// Diagonal of the measurement noise R.
    pub r_diag: [f64; 4],
    /// Diagonal of the covariance P after initialisation on a measurement.
    pub p0_diag: [f64; 4],
    /// The innovation gate.
    pub gate: GateConfig,
    /// Which of the rows seen is the measurement ([`crate::association`]).
    pub association: crate::association::AssociationConfig,
}

impl Default for RowFilterConfig {
    fn default() -> Self {
        RowFilterConfig::thesis_method2()
    }
}

impl RowFilterConfig {
    /// Q and R of (6.3) / (7.2) / (7.3): Q = 0.1·I, R = diag(10, 10, 100, 100); gate on.
    pub fn thesis_method2() -> Self {
        RowFilterConfig {
            q_diag: [0.1; 4],
            r_diag: [10.0, 10.0, 100.0, 100.0],
            p0_diag: [1.0; 4],
            gate: GateConfig::default(),
            association: Default::default(),
        }
    }

    /// Q and R of (6.2) (Method 1 in simulation): R = diag(100, 100, 10⁴, 10⁴); gate on.
    pub fn thesis_sim_method1() -> Self {
        RowFilterConfig {
            r_diag: [100.0, 100.0, 10_000.0, 10_000.0],
            ..RowFilterConfig::thesis_method2()
        }
    }

    /// Check the numbers: positive finite Q, R, P0 and gate scales.
    pub fn validate(&self) -> Result<(), String> {
        for (name, v) in [
            ("q_diag", &self.q_diag),
            ("r_diag", &self.r_diag),
            ("p0_diag", &self.p0_diag),
        ] {
            if v.iter().any(|x| !x.is_finite() || *x < 0.0) {
                return Err(format!(
                    "{name}: every element must be a finite number >= 0"
                ));
            }
        }
        if (0..4).any(|i| self.r_diag[i] == 0.0 && self.q_diag[i] == 0.0) {
            return Err(
                "q_diag and r_diag: an element may be 0 in one of them, not in both".into(),
            );
        }
        let g = &self.gate;
        if !(g.sigma_lateral_m > 0.0 && g.sigma_angle_rad > 0.0 && g.chi2 > 0.0) {
            return Err("gate: sigma_lateral_m, sigma_angle_rad and chi2 must be > 0".into());
        }
        self.association.validate()
    }
}

/// What one measurement did to the filter.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Outcome {
    /// The filter was empty and starts from this measurement.
    Initialised,
    /// A normal Kalman update.
    Updated,
    /// Outside the gate: ignored.
    Rejected,
    /// Too many rejections in a row: the filter restarted from this measurement.
    Reinitialised,
    /// Not finite (NaN or infinite numbers): ignored.
    Invalid,
}

impl Outcome {
    /// True if the measurement changed the estimate (a valid row pose update in the thesis's sense, 5.6.1).
    pub fn accepted(self) -> bool {
        matches!(
            self,
            Outcome::Initialised | Outcome::Updated | Outcome::Reinitialised
        )
    }
}

/// The result of [`RowFilter::step`].
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Update {
    /// What happened.
    pub outcome: Outcome,
    /// Lateral offset of the measured row from the estimate at the anchor (m), before the update.
    pub lateral_innovation_m: f64,
    /// Heading of the measured row minus the estimate's, in [−π/2, π/2] (rad), before the update.
    pub angle_innovation_rad: f64,
    /// Normalised innovation squared of the gate.
    pub nis: f64,
}

/// Filter health for the state machine and the logs.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct Health {
    /// Measurements accepted since the last reset.
    pub accepted: u64,
    /// Measurements rejected by the gate since the last reset.
    pub rejected: u64,
    /// Rejections since the last accepted measurement.
    pub consecutive_rejections: u32,
    /// Exponentially weighted mean NIS of recent measurements (≈ 2 when the noise model fits).
    pub mean_nis: f64,
    /// Exponentially weighted rate of rejection of recent measurements, in [0, 1].
    pub rejection_rate: f64,
}

const HEALTH_ALPHA: f64 = 0.1;

/// The row Kalman filter (3.21).
#[derive(Clone, Debug)]
pub struct RowFilter {
    config: RowFilterConfig,
    q: Matrix4<f64>,
    r: Matrix4<f64>,
    x: Option<LineState>,
    p: Matrix4<f64>,
    health: Health,
}

impl RowFilter {
    /// A filter with `config` (call [`RowFilterConfig::validate`] on user input first).
    pub fn new(config: RowFilterConfig) -> Self {
        let q = Matrix4::from_diagonal(&Vector4::from(config.q_diag));
        let r = Matrix4::from_diagonal(&Vector4::from(config.r_diag));
        RowFilter {
            config,
            q,
            r,
            x: None,
            p: Matrix4::identity(),
            health: Health::default(),
        }
    }

    /// The parameters.
    pub fn config(&self) -> &RowFilterConfig {
        &self.config
    }

    /// Forget the row (a new row is entered, thesis 5.7): the next measurement initialises the filter.
    pub fn reset(&mut self) {
        self.x = None;
        self.health = Health::default();
    }

    /// The estimated row, if the filter has one.
    pub fn estimate(&self) -> Option<Line2> {
        self.x.map(|x| x.to_line())
    }

    /// The raw state (3.20), if any.
    pub fn state(&self) -> Option<LineState> {
        self.x
    }

    /// The covariance P.
    pub fn covariance(&self) -> &Matrix4<f64> {
        &self.p
    }

    /// Health statistics.
    pub fn health(&self) -> Health {
        self.health
    }

    /// The gate's NIS of measurement `z` at `anchor` against the estimate, without folding it in (`None`
    /// without an estimate or for non-finite numbers).
    pub fn nis(&self, z: &Line2, anchor: Point2<f64>) -> Option<f64> {
        self.innovation(z, anchor).map(|i| i.2)
    }

    /// Lateral and angle innovation and NIS of `z` at `anchor`, with the estimate anchored there.
    fn innovation(
        &self,
        z: &Line2,
        anchor: Point2<f64>,
    ) -> Option<(f64, f64, f64, LineState, LineState)> {
        let finite = z.is_finite() && anchor.x.is_finite() && anchor.y.is_finite();
        let x = self.x.filter(|_| finite)?.anchored(anchor);
        let (zs, d_alpha) = x.align(z, anchor);
        let lat = x.to_line().signed_distance(Point2::new(zs.0[0], zs.0[1]));
        let g = &self.config.gate;
        let nis = (lat / g.sigma_lateral_m).powi(2) + (d_alpha / g.sigma_angle_rad).powi(2);
        Some((lat, d_alpha, nis, x, zs))
    }

    fn init(&mut self, z: &Line2, anchor: Point2<f64>) {
        let mut s = LineState::from_line(z).anchored(anchor);
        s.normalise();
        self.x = Some(s);
        self.p = Matrix4::from_diagonal(&Vector4::from(self.config.p0_diag));
        self.health.consecutive_rejections = 0;
        self.health.accepted += 1;
    }

    fn note(&mut self, nis: f64, rejected: bool) {
        let h = &mut self.health;
        let nis = nis.min(1e6);
        if h.accepted + h.rejected <= 1 {
            h.mean_nis = nis;
        } else {
            h.mean_nis += HEALTH_ALPHA * (nis - h.mean_nis);
        }
        h.rejection_rate += HEALTH_ALPHA * ((rejected as u8 as f64) - h.rejection_rate);
    }

    /// Fold in one measured row `z` (in the filter's frame, e.g. odom), compared where the robot is (`anchor`,
    /// the robot's position in the same frame at the measurement's time).
    pub fn step(&mut self, z: &Line2, anchor: Point2<f64>) -> Update {
        let finite = z.is_finite() && anchor.x.is_finite() && anchor.y.is_finite();
        let mut upd = Update {
            outcome: Outcome::Invalid,
            lateral_innovation_m: 0.0,
            angle_innovation_rad: 0.0,
            nis: 0.0,
        };
        if !finite {
            return upd;
        }
        if self.x.is_none() {
            self.init(z, anchor);
            upd.outcome = Outcome::Initialised;
            return upd;
        }
        let Some((lat, d_alpha, nis, x, zs)) = self.innovation(z, anchor) else {
            return upd;
        };
        let g = self.config.gate.clone();
        upd.lateral_innovation_m = lat;
        upd.angle_innovation_rad = d_alpha;
        upd.nis = nis;
        if g.enabled && nis > g.chi2 {
            self.health.rejected += 1;
            self.health.consecutive_rejections += 1;
            self.note(nis, true);
            let young = self.health.accepted + self.health.rejected <= g.young_updates as u64;
            // The smaller of the limits that apply (0 = none).
            let limit = match (
                young && g.young_max_rejections > 0,
                g.max_consecutive_rejections,
            ) {
                (true, 0) => g.young_max_rejections,
                (true, m) => m.min(g.young_max_rejections),
                (false, m) => m,
            };
            if limit > 0 && self.health.consecutive_rejections >= limit {
                self.init(z, anchor);
                upd.outcome = Outcome::Reinitialised;
            } else {
                self.x = Some(x);
                upd.outcome = Outcome::Rejected;
            }
            return upd;
        }
        // (3.21) with identity transition and observation matrices.
        let p_prior = self.p + self.q;
        let s = p_prior + self.r;
        let Some(s_inv) = s.try_inverse() else {
            return upd;
        };
        let k = p_prior * s_inv;
        let innovation = zs.0 - x.0;
        let mut xn = LineState(x.0 + k * innovation);
        xn.normalise();
        if !xn.is_finite() {
            return upd;
        }
        self.x = Some(xn);
        self.p = (Matrix4::identity() - k) * p_prior;
        self.health.accepted += 1;
        self.health.consecutive_rejections = 0;
        self.note(nis, false);
        upd.outcome = Outcome::Updated;
        upd
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn steady_state_gain_matches_the_thesis_ratio() {
        // With Q = 0.1, R = 10 the scalar steady-state gain solves P = (P+Q)R/(P+Q+R): K ≈ 0.095.
        let mut f = RowFilter::new(RowFilterConfig {
            gate: GateConfig {
                enabled: false,
                ..Default::default()
            },
            ..RowFilterConfig::thesis_method2()
        });
        let a = Point2::new(0.0, 0.0);
        f.step(&Line2::new(0.0, 0.0, 0.0), a);
        for _ in 0..500 {
            f.step(&Line2::new(0.0, 0.0, 0.0), a);
        }
        // A step of 0.1 m moves the estimate by K·0.1.
        f.step(&Line2::new(0.0, 0.1, 0.0), a);
        let y = f.estimate().unwrap().signed_distance(Point2::new(0.0, 0.0));
        let pp = (0.1 + (0.01f64 + 4.0 * 0.1 * 10.0).sqrt() * 1.0) / 2.0; // P⁻ of the scalar Riccati equation
        let k = pp / (pp + 10.0);
        assert!(
            (-y - 0.1 * k).abs() < 2e-3,
            "moved {} expected {}",
            -y,
            0.1 * k
        );
    }

    #[test]
    fn nan_measurements_are_ignored() {
        let mut f = RowFilter::new(RowFilterConfig::default());
        let a = Point2::new(0.0, 0.0);
        assert_eq!(
            f.step(&Line2::new(f64::NAN, 0.0, 0.0), a).outcome,
            Outcome::Invalid
        );
        assert!(f.estimate().is_none());
        f.step(&Line2::new(0.0, 0.0, 0.0), a);
        assert_eq!(
            f.step(&Line2::new(0.0, 0.0, f64::INFINITY), a).outcome,
            Outcome::Invalid
        );
        assert_eq!(
            f.step(&Line2::new(0.0, 0.0, 0.0), Point2::new(f64::NAN, 0.0))
                .outcome,
            Outcome::Invalid
        );
        assert!(f.estimate().unwrap().yaw.abs() < 1e-12);
    }

    #[test]
    fn a_row_seen_backwards_is_the_same_row() {
        let mut f = RowFilter::new(RowFilterConfig::default());
        let a = Point2::new(0.0, 0.0);
        f.step(&Line2::new(0.0, 0.0, 0.02), a);
        for _ in 0..20 {
            let u = f.step(&Line2::new(0.0, 0.0, 0.02 + std::f64::consts::PI), a);
            assert_eq!(u.outcome, Outcome::Updated);
            assert!(u.angle_innovation_rad.abs() < 1e-9);
        }
    }

    #[test]
    fn persistent_disagreement_reinitialises_when_enabled() {
        let mut cfg = RowFilterConfig::default();
        cfg.gate.max_consecutive_rejections = 8;
        cfg.gate.young_max_rejections = 0;
        let mut f = RowFilter::new(cfg);
        let a = Point2::new(0.0, 0.0);
        f.step(&Line2::new(0.0, 0.0, 0.0), a);
        let mut outcomes = Vec::new();
        for _ in 0..8 {
            outcomes.push(f.step(&Line2::new(0.0, 0.5, 0.0), a).outcome);
        }
        assert!(outcomes[..7].iter().all(|o| *o == Outcome::Rejected));
        assert_eq!(outcomes[7], Outcome::Reinitialised);
        assert!((f.estimate().unwrap().point.y - 0.5).abs() < 1e-12);
    }

    #[test]
    fn a_young_estimate_gives_way_an_old_one_does_not() {
        let a = Point2::new(0.0, 0.0);
        let steps = |f: &mut RowFilter, n: usize, y: f64| -> Vec<Outcome> {
            (0..n)
                .map(|_| f.step(&Line2::new(0.0, y, 0.0), a).outcome)
                .collect()
        };
        // Young: initialised on a wrong row, the right one is rejected 9 times, then taken.
        let mut f = RowFilter::new(RowFilterConfig::default());
        f.step(&Line2::new(0.0, 0.25, 0.0), a);
        let o = steps(&mut f, 10, 0.0);
        assert!(o[..9].iter().all(|o| *o == Outcome::Rejected), "{o:?}");
        assert_eq!(o[9], Outcome::Reinitialised);
        assert!(f.estimate().unwrap().point.y.abs() < 1e-12);
        // Old (past young_updates): the row is kept against any number of rejections.
        let mut f = RowFilter::new(RowFilterConfig::default());
        steps(&mut f, 151, 0.0);
        let o = steps(&mut f, 50, 0.25);
        assert!(o.iter().all(|o| *o == Outcome::Rejected), "{o:?}");
        assert!(f.estimate().unwrap().point.y.abs() < 1e-6);
        // After a reset it is young again.
        f.reset();
        steps(&mut f, 1, 0.25);
        assert_eq!(steps(&mut f, 10, 0.0)[9], Outcome::Reinitialised);
    }

    #[test]
    fn config_validation_names_the_problem() {
        let mut c = RowFilterConfig::default();
        assert!(c.validate().is_ok());
        c.r_diag[1] = f64::NAN;
        assert!(c.validate().unwrap_err().contains("r_diag"));
        let mut c = RowFilterConfig::default();
        c.gate.chi2 = 0.0;
        assert!(c.validate().unwrap_err().contains("gate"));
    }
}
