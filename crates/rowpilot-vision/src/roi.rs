//! The region of interest: the part of the image in which a detector looks for rows.
//!
//! The thesis crops its bird's-eye image around the rows before the backprojection (5.5, Fig. 5.13 image 3):
//! the headland, the neighbouring beds and the robot's own wheels are not searched. Its state machine widens
//! the camera's field of view when state 1 finds no rows within a few seconds (5.7), and searches the wider
//! view before it gives up.
//!
//! Here the region is a convex quadrilateral in image fractions (x / width, y / height, x right, y down), so
//! one region serves every frame size. In a configuration file it is an axis-aligned rectangle,
//! `roi = { x = [0.2, 0.8], y = [0.3, 1.0] }`; a calibrated camera's node can give the image of a rectangle on
//! the ground instead ([`Roi::quad`]), which is a trapezoid in the camera image. Both detectors apply it to
//! their evidence cells ([`crate::plants::ExgGrid::set_roi`]): a cell whose centre lies outside is no plant
//! and does not take part in the threshold, as if the image had been cropped; the rows are still reported in
//! the whole image's coordinates. The learned evidence still sees the whole image (its context reaches past
//! the region's edge), and only its cells inside count.

/// A convex quadrilateral in image fractions; the whole image by default.
#[derive(Clone, Copy, Debug, PartialEq, serde::Deserialize)]
#[serde(try_from = "RoiRect")]
pub struct Roi {
    corners: [[f64; 2]; 4],
}

/// The file form of a region: an axis-aligned rectangle in image fractions.
#[derive(Clone, Copy, Debug, serde::Deserialize)]
#[serde(deny_unknown_fields)]
struct RoiRect {
    x: [f64; 2],
    y: [f64; 2],
}

impl TryFrom<RoiRect> for Roi {
    type Error = String;
    fn try_from(r: RoiRect) -> Result<Self, String> {
        Roi::rect(r.x, r.y)
    }
}

impl Default for Roi {
    fn default() -> Self {
        Roi::FULL
    }
}

impl Roi {
    /// The whole image.
    pub const FULL: Roi = Roi {
        corners: [[0.0, 0.0], [1.0, 0.0], [1.0, 1.0], [0.0, 1.0]],
    };

    /// The rectangle `x[0] ≤ x/width ≤ x[1]`, `y[0] ≤ y/height ≤ y[1]`; the bounds must be finite, ordered
    /// (`x[0] < x[1]`, `y[0] < y[1]`) and within [0, 1].
    pub fn rect(x: [f64; 2], y: [f64; 2]) -> Result<Roi, String> {
        for (name, [a, b]) in [("x", x), ("y", y)] {
            if !(a.is_finite()
                && b.is_finite()
                && (0.0..=1.0).contains(&a)
                && (0.0..=1.0).contains(&b))
            {
                return Err(format!(
                    "{name} = [{a}, {b}]: the bounds are fractions of the image, in [0, 1]"
                ));
            }
            if a >= b {
                return Err(format!(
                    "{name} = [{a}, {b}]: the first bound must be below the second"
                ));
            }
        }
        Ok(Roi {
            corners: [[x[0], y[0]], [x[1], y[0]], [x[1], y[1]], [x[0], y[1]]],
        })
    }

    /// The quadrilateral with these corners in order around it (either way round), in image fractions; they
    /// may lie outside [0, 1] (a region reaching past the image's edge). It must be convex, with an area.
    pub fn quad(corners: [[f64; 2]; 4]) -> Result<Roi, String> {
        if corners.iter().flatten().any(|v| !v.is_finite()) {
            return Err(format!("{corners:?}: corners must be finite"));
        }
        let turns = (0..4).map(|i| {
            let (a, b, c) = (corners[i], corners[(i + 1) % 4], corners[(i + 2) % 4]);
            (b[0] - a[0]) * (c[1] - b[1]) - (b[1] - a[1]) * (c[0] - b[0])
        });
        let (mut pos, mut neg) = (0, 0);
        for t in turns {
            if t > 1e-12 {
                pos += 1;
            } else if t < -1e-12 {
                neg += 1;
            }
        }
        if !(pos == 4 || neg == 4) {
            return Err(format!(
                "{corners:?}: the corners must go round a convex region with an area"
            ));
        }
        Ok(Roi { corners })
    }

    /// The corners, in image fractions.
    pub fn corners(&self) -> [[f64; 2]; 4] {
        self.corners
    }

    /// Whether this is the whole image (or more): nothing is masked.
    pub fn is_full(&self) -> bool {
        [[0.0, 0.0], [1.0, 0.0], [1.0, 1.0], [0.0, 1.0]]
            .iter()
            .all(|&[x, y]| self.contains(x, y))
    }

    /// Whether the point (x / width, y / height) lies inside or on the border.
    pub fn contains(&self, fx: f64, fy: f64) -> bool {
        let (mut pos, mut neg) = (false, false);
        for i in 0..4 {
            let (a, b) = (self.corners[i], self.corners[(i + 1) % 4]);
            let s = (b[0] - a[0]) * (fy - a[1]) - (b[1] - a[1]) * (fx - a[0]);
            pos |= s > 1e-12;
            neg |= s < -1e-12;
        }
        !(pos && neg)
    }

    /// The region's extent along the image row at `fy` (y / height): `[x0, x1]` in fractions of the width,
    /// `None` where the row misses it. A horizontal line meets a convex region in one interval, whose ends
    /// are the crossings of its edges.
    pub fn span(&self, fy: f64) -> Option<[f64; 2]> {
        let (mut x0, mut x1) = (f64::INFINITY, f64::NEG_INFINITY);
        for i in 0..4 {
            let (a, b) = (self.corners[i], self.corners[(i + 1) % 4]);
            let (lo, hi) = (a[1].min(b[1]), a[1].max(b[1]));
            // The same tolerance as `contains`: a row a rounding error past a horizontal edge still meets it.
            if fy < lo - 1e-12 || fy > hi + 1e-12 {
                continue;
            }
            let xs = if hi > lo {
                let t = ((fy - a[1]) / (b[1] - a[1])).clamp(0.0, 1.0);
                let x = a[0] + (b[0] - a[0]) * t;
                [x, x]
            } else {
                [a[0].min(b[0]), a[0].max(b[0])]
            };
            x0 = x0.min(xs[0]);
            x1 = x1.max(xs[1]);
        }
        (x0 <= x1).then_some([x0, x1])
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_rectangle_contains_its_inside_and_border_only() {
        let r = Roi::rect([0.2, 0.6], [0.5, 1.0]).unwrap();
        assert!(r.contains(0.4, 0.7) && r.contains(0.2, 0.5) && r.contains(0.6, 1.0));
        assert!(!r.contains(0.1, 0.7) && !r.contains(0.7, 0.7) && !r.contains(0.4, 0.4));
        assert!(!r.is_full());
        assert!(Roi::FULL.is_full() && Roi::default().is_full());
    }

    #[test]
    fn a_quadrilateral_works_either_way_round_and_past_the_edges() {
        let cw = [[0.4, 0.3], [0.6, 0.3], [1.2, 1.1], [-0.2, 1.1]];
        let mut ccw = cw;
        ccw.reverse();
        for c in [cw, ccw] {
            let q = Roi::quad(c).unwrap();
            assert!(q.contains(0.5, 0.5) && q.contains(0.0, 1.0) && q.contains(1.0, 1.0));
            assert!(!q.contains(0.1, 0.35) && !q.contains(0.5, 0.2));
            assert!(!q.is_full());
        }
        let big = Roi::quad([[-1.0, -1.0], [2.0, -1.0], [2.0, 2.0], [-1.0, 2.0]]).unwrap();
        assert!(big.is_full());
    }

    #[test]
    fn a_rows_span_is_where_the_region_contains_the_row() {
        let trapezoid = Roi::quad([[0.4, 0.2], [0.6, 0.2], [0.9, 1.0], [0.1, 1.0]]).unwrap();
        for roi in [
            Roi::FULL,
            Roi::rect([0.25, 0.75], [0.5, 1.0]).unwrap(),
            trapezoid,
        ] {
            for k in 0..=40 {
                let fy = k as f64 / 40.0 - 0.1;
                let inside: Vec<f64> = (0..=400)
                    .map(|i| i as f64 / 400.0)
                    .filter(|&fx| roi.contains(fx, fy))
                    .collect();
                match roi.span(fy) {
                    None => assert!(inside.is_empty(), "{roi:?} at {fy}: {inside:?}"),
                    Some([x0, x1]) => {
                        let (first, last) = (inside[0], inside[inside.len() - 1]);
                        assert!(
                            first - x0 < 1.0 / 400.0 + 1e-9 && first >= x0 - 1e-9,
                            "{roi:?} at {fy}: span from {x0}, first inside {first}"
                        );
                        assert!(
                            x1 - last < 1.0 / 400.0 + 1e-9 && last <= x1 + 1e-9,
                            "{roi:?} at {fy}: span to {x1}, last inside {last}"
                        );
                    }
                }
            }
        }
        assert_eq!(trapezoid.span(0.6), Some([0.25, 0.75]));
    }

    #[test]
    fn bad_regions_are_errors() {
        assert!(Roi::rect([0.6, 0.2], [0.0, 1.0]).is_err());
        assert!(Roi::rect([0.2, 0.2], [0.0, 1.0]).is_err());
        assert!(Roi::rect([0.0, 1.5], [0.0, 1.0]).is_err());
        assert!(Roi::rect([0.0, 1.0], [f64::NAN, 1.0]).is_err());
        // A bow tie, a line, a non-convex quadrilateral.
        assert!(Roi::quad([[0.0, 0.0], [1.0, 1.0], [1.0, 0.0], [0.0, 1.0]]).is_err());
        assert!(Roi::quad([[0.0, 0.0], [0.5, 0.5], [1.0, 1.0], [0.2, 0.2]]).is_err());
        assert!(Roi::quad([[0.0, 0.0], [1.0, 0.0], [0.3, 0.3], [0.0, 1.0]]).is_err());
        assert!(Roi::quad([[0.0, 0.0], [1.0, 0.0], [1.0, f64::INFINITY], [0.0, 1.0]]).is_err());
    }

    #[test]
    fn the_file_form_is_a_rectangle_with_checked_bounds() {
        #[derive(serde::Deserialize)]
        struct C {
            roi: Roi,
        }
        let c: C = toml::from_str("roi = { x = [0.25, 0.75], y = [0.5, 1.0] }").unwrap();
        assert_eq!(c.roi, Roi::rect([0.25, 0.75], [0.5, 1.0]).unwrap());
        let e = toml::from_str::<C>("roi = { x = [0.75, 0.25], y = [0.5, 1.0] }")
            .err()
            .unwrap()
            .to_string();
        assert!(e.contains("first bound must be below"), "{e}");
        let e = toml::from_str::<C>("roi = { x = [0.2, 0.8], z = [0.5, 1.0] }")
            .err()
            .unwrap()
            .to_string();
        assert!(e.contains("unknown field `z`"), "{e}");
    }
}
