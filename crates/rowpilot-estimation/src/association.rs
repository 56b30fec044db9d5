//! Which of the rows seen is the followed row (data association; beyond the thesis).
//!
//! The thesis's filter takes the detector's centre row, the row the camera sees nearest its image centre, as
//! the measurement. That is the followed row while the robot is on it, but not always: with a heading error
//! the neighbouring row can cross the image centre first, and after a headland turn the robot enters
//! between two rows, nearer the neighbour but heading into its own (README, `center_on_ground`: 3 of 40
//! `weedy` runs lost the row that way). The vision node therefore reports every row it sees, and the row
//! filter picks among them:
//!
//! * **While its estimate is young** (at most `gate.young_updates` measurements since the reset, 5 s of a 30 Hz
//!   camera), the detector's centre row if it passes the gate (the thesis); if it does not, the row seen that
//!   is the estimate without doubt (the rule below, with the estimate where the robot is as the expected
//!   row) if that one passes the gate (the gate's NIS, [`RowFilter::nis`]); otherwise the centre row again
//!   (the gate rejects it, and the young estimate's re-initialisation works as documented in
//!   [`crate::kalman`]). This is what keeps a new row against a detector that keeps reporting the
//!   neighbour while the robot is still nearer it, instead of re-initialising on the neighbour after ten
//!   rejections; the price: a young estimate that started on a weed line stays on it where the
//!   re-initialisation used to correct it (with the ground rule, `weedy` Asterix 12: 11.5 cm instead of
//!   0.71). **A mature estimate** takes the centre row only, as the thesis. Both limits were measured
//!   (`weedy`, 20 seeds × both robots, 0.5 m/s): the gate is wider than half a row spacing (√13.8 · 4 cm =
//!   15 cm against 7.5–10 cm), and when weeds shift the detector's comb by half a spacing for a few frames,
//!   or the rows seen at a row's end swing, rows seen lie within the gate either side of the estimate.
//!   Taking the one with the smallest innovation at all times, the estimate walked between the rows (8 of
//!   40 runs at 11–16 cm); taking it whenever the centre row failed the gate, 10 of 40 runs changed by up
//!   to ±0.6 cm (Dogmatix 0.56 / 0.92 cm mean / worst against 0.52 / 0.76); young only (with the entry rule
//!   below), 39 of 40 identical to no association and one 0.001 cm apart.
//! * **Before it has one, with an expected row** (from the state machine: the row just followed, moved over
//!   by the turn, in odom, so odometry carries the row's position through the headland), the row seen that
//!   is the expected one without doubt: nearest it, within `max_offset_m` and `max_angle_rad`, and at most
//!   `max_ratio` times as far from it as the next nearest row seen, both at the expected row's point (where
//!   the old row was last seen, moved over: in view when the new row is entered) and where the robot is.
//!   Otherwise the detector's centre row. Each part was needed: weeds between the rows sometimes shift the
//!   detector's comb by half a spacing for a few frames, and then two rows seen lie about equally far either
//!   side of the expected one (taking the nearer put Asterix on a weed line, `weedy` seed 4, 16 cm); a
//!   straight expected row stands in badly for a curved one far from its point (compared at the robot alone,
//!   with the line through the path's centroid, all 40 `curved` runs entered the third row on the
//!   neighbour, 17 cm off); and after a turn odometry's heading can be off by a degree or two, which moves
//!   the expected row by centimetres a few metres from the robot (compared at the expected row's point
//!   alone, the ground rule lost `weedy` Asterix seed 1, 11.6 cm).
//! * **Otherwise** the detector's centre row (the thesis).
//!
//! All fixed-size: the candidates are a slice the caller owns.

use crate::kalman::RowFilter;
use crate::line_state::foot_of;
use nalgebra::Point2;
use rowpilot_core::{Line2, angle::angle_diff};

/// Association parameters (`[filter.association]`).
#[derive(Clone, Debug, PartialEq, serde::Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct AssociationConfig {
    /// Pick among the rows seen (false: always the detector's centre row, the thesis).
    pub enabled: bool,
    /// Farthest a row seen may be from the row it is taken for (the expected row, or a young estimate) (m).
    pub max_offset_m: f64,
    /// Largest direction difference from the expected row (rad).
    pub max_angle_rad: f64,
    /// The nearest row seen counts as the expected row only if it is at most this fraction of the next
    /// nearest's distance from it.
    pub max_ratio: f64,
}

impl Default for AssociationConfig {
    fn default() -> Self {
        AssociationConfig {
            enabled: true,
            max_offset_m: 0.25,
            max_angle_rad: 0.35,
            max_ratio: 0.5,
        }
    }
}

impl AssociationConfig {
    /// Check the numbers.
    pub fn validate(&self) -> Result<(), String> {
        if !(self.max_offset_m > 0.0 && self.max_offset_m.is_finite()) {
            return Err("association.max_offset_m: must be a finite number > 0".into());
        }
        if !(self.max_angle_rad > 0.0 && self.max_angle_rad <= std::f64::consts::FRAC_PI_2) {
            return Err("association.max_angle_rad: must be in (0, π/2]".into());
        }
        if !(self.max_ratio > 0.0 && self.max_ratio <= 1.0) {
            return Err("association.max_ratio: must be in (0, 1]".into());
        }
        Ok(())
    }
}

/// Two rows seen closer than this are one (the centre row is reported among the rows too).
const SAME_ROW_M: f64 = 0.01;

/// The direction difference of two undirected lines, in [0, π/2] (rad).
pub fn undirected_angle(a: f64, b: f64) -> f64 {
    let d = angle_diff(a, b).abs();
    d.min(std::f64::consts::PI - d)
}

/// The candidate that is `target` without doubt: the smallest distance from `target`'s point, if within
/// `max_offset_m` of it and `max_angle_rad` of its direction, and at most `max_ratio` times the distance of
/// the next nearest candidate (a candidate at the same distance, a duplicate, does not count as another).
pub fn nearest_to(
    candidates: &[Line2],
    target: &Line2,
    config: &AssociationConfig,
) -> Option<usize> {
    let foot = target.point;
    let mut best: Option<(usize, f64)> = None;
    let mut second = f64::INFINITY;
    for (i, c) in candidates.iter().enumerate() {
        let d = c.signed_distance(foot).abs();
        if !d.is_finite() {
            continue;
        }
        match best {
            Some((_, b)) if (d - b).abs() < 1e-9 => {}
            Some((_, b)) if d < b => {
                second = b;
                best = Some((i, d));
            }
            Some(_) => second = second.min(d),
            None => best = Some((i, d)),
        }
    }
    let (i, d) = best?;
    let along = undirected_angle(candidates[i].yaw, target.yaw) <= config.max_angle_rad;
    (d <= config.max_offset_m && along && d <= config.max_ratio * second).then_some(i)
}

/// Which of `candidates` (rows in the filter's frame, the detector's centre row at `centre`) to fold into
/// `filter` as the measurement, compared where the robot is (`anchor`); `expected` is the row to enter, if
/// known. See the module documentation for the rule.
pub fn choose(
    filter: &RowFilter,
    candidates: &[Line2],
    centre: usize,
    expected: Option<&Line2>,
    anchor: Point2<f64>,
    config: &AssociationConfig,
) -> usize {
    if !config.enabled || candidates.len() < 2 {
        return centre;
    }
    if let Some(estimate) = filter.estimate() {
        let gate = &filter.config().gate;
        let passes = |nis: f64| !gate.enabled || nis <= gate.chi2;
        let h = filter.health();
        let young = h.accepted + h.rejected <= gate.young_updates as u64;
        if !young || filter.nis(&candidates[centre], anchor).is_none_or(passes) {
            return centre;
        }
        // The estimate where the robot is, as the row to find among those seen.
        let foot = foot_of(&estimate, anchor);
        let here = Line2::new(foot.x, foot.y, estimate.yaw);
        return nearest_to(candidates, &here, config)
            .filter(|&i| filter.nis(&candidates[i], anchor).is_some_and(passes))
            .unwrap_or(centre);
    }
    expected
        .and_then(|e| {
            // At the expected row's point and where the robot is: the same row seen, or doubt.
            let foot = foot_of(e, anchor);
            let here = Line2::new(foot.x, foot.y, e.yaw);
            let (i, j) = (
                nearest_to(candidates, e, config)?,
                nearest_to(candidates, &here, config)?,
            );
            (candidates[i].signed_distance(candidates[j].point).abs() < SAME_ROW_M).then_some(i)
        })
        .unwrap_or(centre)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::kalman::RowFilterConfig;

    fn rows(ys: &[f64], yaw: f64) -> Vec<Line2> {
        ys.iter().map(|&y| Line2::new(1.0, y, yaw)).collect()
    }

    #[test]
    fn undirected_angles_fold_at_a_right_angle() {
        assert!((undirected_angle(0.1, 0.1 + std::f64::consts::PI) - 0.0).abs() < 1e-12);
        assert!((undirected_angle(0.0, 3.0) - (std::f64::consts::PI - 3.0)).abs() < 1e-12);
        assert!((undirected_angle(-0.2, 0.3) - 0.5).abs() < 1e-12);
    }

    /// A fresh filter with an expected row starts on the row nearest it, not on the detector's centre row;
    /// with nothing near the expected row, or no expected row, on the centre row.
    #[test]
    fn a_fresh_filter_starts_on_the_row_nearest_the_expected_one() {
        let f = RowFilter::new(RowFilterConfig::default());
        let c = AssociationConfig::default();
        let seen = rows(&[-0.2, 0.0, 0.2], 0.01);
        let a = Point2::new(0.0, 0.08);
        // The detector's centre row is index 1 (y = 0); the expected row is at y = 0.19 (odometry drift),
        // stored with the opposite direction.
        let e = Line2::new(5.0, 0.19 + 4.0 * 0.01, 0.01 + std::f64::consts::PI);
        assert_eq!(choose(&f, &seen, 1, Some(&e), a, &c), 2);
        assert_eq!(choose(&f, &seen, 1, None, a, &c), 1);
        let far = Line2::new(0.0, 0.8, 0.0);
        assert_eq!(choose(&f, &seen, 1, Some(&far), a, &c), 1);
        let crossing = Line2::new(0.0, 0.2, 0.6);
        assert_eq!(choose(&f, &seen, 1, Some(&crossing), a, &c), 1);
        // Halfway between two rows seen (the comb shifted by weeds): no doubt-free match, the centre row.
        let between = Line2::new(0.0, 0.09, 0.01);
        assert_eq!(choose(&f, &seen, 1, Some(&between), a, &c), 1);
        let nearer = Line2::new(0.0, 0.15, 0.01);
        assert_eq!(choose(&f, &seen, 1, Some(&nearer), a, &c), 2);
        let off = AssociationConfig {
            enabled: false,
            ..c
        };
        assert_eq!(choose(&f, &seen, 1, Some(&e), a, &off), 1);
    }

    /// A filter with an estimate keeps to its row when the detector's centre row becomes the neighbour, and
    /// takes the centre row (to be rejected) when no row seen passes its gate.
    #[test]
    fn an_estimate_keeps_to_its_row() {
        let mut f = RowFilter::new(RowFilterConfig::default());
        let a = Point2::new(0.0, 0.0);
        f.step(&Line2::new(0.0, 0.2, 0.0), a);
        let c = AssociationConfig::default();
        let seen = rows(&[0.0, 0.2, 0.4], 0.0);
        assert_eq!(choose(&f, &seen, 0, None, a, &c), 1);
        // An expected row does not matter once the filter has its own estimate.
        let e = Line2::new(0.0, 0.4, 0.0);
        assert_eq!(choose(&f, &seen, 0, Some(&e), a, &c), 1);
        // A mature estimate takes the centre row as the thesis (here rejected by the gate).
        let mut old = f.clone();
        for _ in 0..f.config().gate.young_updates {
            old.step(&Line2::new(0.0, 0.2, 0.0), a);
        }
        assert_eq!(choose(&old, &seen, 0, None, a, &c), 0);
        // A centre row within the gate is taken even when another row seen is nearer.
        let near = rows(&[0.11, 0.19], 0.0);
        assert_eq!(choose(&f, &near, 0, None, a, &c), 0);
        let elsewhere = rows(&[0.6, 0.9], 0.0);
        assert_eq!(choose(&f, &elsewhere, 1, None, a, &c), 1);
        assert_eq!(choose(&f, &elsewhere, 0, None, a, &c), 0);
    }

    #[test]
    fn bad_numbers_are_refused() {
        assert!(AssociationConfig::default().validate().is_ok());
        for (o, a) in [(0.0, 0.3), (f64::NAN, 0.3), (0.2, 0.0), (0.2, 2.0)] {
            let c = AssociationConfig {
                max_offset_m: o,
                max_angle_rad: a,
                ..Default::default()
            };
            assert!(c.validate().is_err(), "{o} {a}");
        }
        // Non-finite candidates are never chosen.
        let f = RowFilter::new(RowFilterConfig::default());
        let seen = [Line2::new(f64::NAN, 0.0, 0.0), Line2::new(0.0, 0.3, 0.0)];
        let e = Line2::new(0.0, 0.0, 0.0);
        let c = AssociationConfig::default();
        assert_eq!(choose(&f, &seen, 1, Some(&e), Point2::new(0.0, 0.0), &c), 1);
    }
}
