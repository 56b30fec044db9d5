//! The filter's line representation (thesis 3.18–3.20).
//!
//! A row on flat ground is a point p = (x_p, y_p) and a yaw quaternion q = cos(α/2) + sin(α/2)k (3.19). The
//! thesis filters the four numbers x = [x_p, y_p, sin(α/2), cos(α/2)] (3.20) so that α never jumps from 2π to 0;
//! after every update (s, c) are re-normalised before α is read back.
//!
//! Two ambiguities are handled explicitly here, because the thesis left them to chance:
//!
//! * **A row is undirected**: α and α + π are the same row. A measurement is turned by π when that brings it
//!   within ±π/2 of the estimate before it is compared with it.
//! * **The quaternion double cover**: (s, c) and (−s, −c) are the same α. A measurement's half-angle is chosen
//!   continuous with the estimate's, so the innovation of (s, c) is the small rotation, never the long way round.
//! * **The point slides along the line**: any point of the line describes it. Both the estimate and the
//!   measurement are re-anchored at the foot of a common anchor (the robot's position), so the innovation of
//!   (x_p, y_p) is the lateral offset between the two lines where the robot is, not how far the robot drove.

use nalgebra::{Point2, Vector4};
use rowpilot_core::{Line2, angle::wrap_pi};

/// The thesis's filter state (3.20): [x_p, y_p, sin(α/2), cos(α/2)].
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct LineState(pub Vector4<f64>);

impl LineState {
    /// The state of `line` (its point and direction taken as they are).
    pub fn from_line(line: &Line2) -> Self {
        let (s, c) = (0.5 * line.yaw).sin_cos();
        LineState(Vector4::new(line.point.x, line.point.y, s, c))
    }

    /// The half-angle α/2 = atan2(x3, x4) (needs no normalisation).
    pub fn half_angle(&self) -> f64 {
        self.0[2].atan2(self.0[3])
    }

    /// The direction α in (−π, π].
    pub fn yaw(&self) -> f64 {
        wrap_pi(2.0 * self.half_angle())
    }

    /// The line this state describes, with (s, c) normalised.
    pub fn to_line(&self) -> Line2 {
        Line2::new(self.0[0], self.0[1], self.yaw())
    }

    /// Scale (x3, x4) back to unit length (the thesis's re-normalisation after 3.21). A degenerate (0, 0) pair
    /// becomes α = 0.
    pub fn normalise(&mut self) {
        let n = (self.0[2] * self.0[2] + self.0[3] * self.0[3]).sqrt();
        if n > 1e-12 && n.is_finite() {
            self.0[2] /= n;
            self.0[3] /= n;
        } else {
            self.0[2] = 0.0;
            self.0[3] = 1.0;
        }
    }

    /// True if all four numbers are finite.
    pub fn is_finite(&self) -> bool {
        self.0.iter().all(|v| v.is_finite())
    }

    /// The same line with its point moved to the foot of `anchor` on it (the state's direction unchanged).
    pub fn anchored(&self, anchor: Point2<f64>) -> Self {
        let line = self.to_line();
        let foot = foot_of(&line, anchor);
        LineState(Vector4::new(foot.x, foot.y, self.0[2], self.0[3]))
    }

    /// `measurement` as a state directly comparable with `self`: anchored at the foot of `anchor`, turned by π
    /// if it points against `self` (undirected rows), and with the half-angle continuous with `self`'s (double
    /// cover). Returns the state and the angle difference measurement − self in [−π/2, π/2].
    pub fn align(&self, measurement: &Line2, anchor: Point2<f64>) -> (LineState, f64) {
        let d = wrap_pi(measurement.yaw - self.yaw());
        let d = if d > std::f64::consts::FRAC_PI_2 {
            d - std::f64::consts::PI
        } else if d < -std::f64::consts::FRAC_PI_2 {
            d + std::f64::consts::PI
        } else {
            d
        };
        let half = self.half_angle() + 0.5 * d;
        let foot = foot_of(measurement, anchor);
        let (s, c) = half.sin_cos();
        (LineState(Vector4::new(foot.x, foot.y, s, c)), d)
    }
}

/// The foot of the perpendicular from `p` onto `line`.
pub fn foot_of(line: &Line2, p: Point2<f64>) -> Point2<f64> {
    let dir = line.direction();
    let t = (p - line.point).dot(&dir);
    line.point + dir * t
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;
    use rowpilot_core::angle::undirected_diff;
    use std::f64::consts::PI;

    proptest! {
        #[test]
        fn round_trip_keeps_the_line(x in -50.0..50.0, y in -50.0..50.0, a in -10.0..10.0) {
            let l = Line2::new(x, y, a);
            let back = LineState::from_line(&l).to_line();
            prop_assert!((back.point.x - x).abs() < 1e-12 && (back.point.y - y).abs() < 1e-12);
            prop_assert!(rowpilot_core::angle::angle_diff(back.yaw, a).abs() < 1e-9);
        }

        #[test]
        fn align_treats_opposite_directions_and_double_cover_as_the_same_row(
            a in -PI..PI, d in -1.2..1.2f64, flip in 0..2u8, wrap in 0..2u8, ax in -5.0..5.0, ay in -5.0..5.0,
        ) {
            // State with half-angle possibly on the "other sheet" (α + 2π).
            let mut st = LineState::from_line(&Line2::new(0.0, 0.0, a));
            if wrap == 1 { st.0[2] = -st.0[2]; st.0[3] = -st.0[3]; }
            let m_yaw = a + d + if flip == 1 { PI } else { 0.0 };
            let m = Line2::new(0.3, -0.2, m_yaw);
            let (z, diff) = st.align(&m, Point2::new(ax, ay));
            // The aligned measurement describes the measured line.
            prop_assert!(undirected_diff(z.yaw(), m_yaw).abs() < 1e-9);
            // The difference is the small one, and the half-angle moved by half of it.
            prop_assert!((diff - d).abs() < 1e-9, "diff {} d {}", diff, d);
            prop_assert!((z.half_angle() - st.half_angle() - 0.5 * d).abs() < 1e-9
                || ((z.half_angle() - st.half_angle() - 0.5 * d).abs() - 2.0 * PI).abs() < 1e-9);
            // (s, c) innovation is small: |Δ| ≤ |d|/2 + tiny.
            let ds = ((z.0[2] - st.0[2]).powi(2) + (z.0[3] - st.0[3]).powi(2)).sqrt();
            prop_assert!(ds <= 0.5 * d.abs() + 1e-9);
        }
    }

    #[test]
    fn anchoring_moves_the_point_along_the_line_only() {
        let st = LineState::from_line(&Line2::new(1.0, 2.0, 0.0));
        let a = st.anchored(Point2::new(7.0, -3.0));
        assert!((a.0[0] - 7.0).abs() < 1e-12 && (a.0[1] - 2.0).abs() < 1e-12);
    }

    #[test]
    fn degenerate_quaternion_normalises_to_zero_angle() {
        let mut s = LineState(Vector4::new(0.0, 0.0, 0.0, 0.0));
        s.normalise();
        assert_eq!(s.yaw(), 0.0);
        let mut s = LineState(Vector4::new(0.0, 0.0, f64::NAN, 1.0));
        s.normalise();
        assert!(s.is_finite());
    }
}
