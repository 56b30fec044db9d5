//! Hough transforms (thesis 2.6.1).
//!
//! * [`Hough::standard`]: every foreground pixel votes for all lines ρ = x cos θ + y sin θ through it; lines
//!   are the local maxima (3 × 3 neighbourhood) of the accumulator above a threshold, strongest first.
//! * [`Hough::probabilistic`]: the progressive probabilistic Hough transform of Matas, Galambos and Kittler
//!   (2000), as in OpenCV's `HoughLinesP` that the thesis uses: pixels vote in random order; as soon as a pixel's
//!   best line has `threshold` votes, the line is followed through the mask in both directions, bridging gaps of
//!   up to `max_gap` pixels; the pixels of that segment are removed (and their votes withdrawn), and the segment
//!   is reported if it is at least `min_length` long. Segments come out ordered by votes. The random order comes
//!   from a seeded generator, so results are deterministic.

use crate::image::GrayView;
use crate::lines::Segment;

/// A line ρ = x cos θ + y sin θ with its votes.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct HoughLine {
    /// Distance from the origin (px).
    pub rho: f64,
    /// Angle of the normal (rad, in [0, π)).
    pub theta: f64,
    /// Votes.
    pub votes: u32,
}

/// A segment from the probabilistic transform.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct HoughSegment {
    /// The segment.
    pub segment: Segment,
    /// Votes of its line when it was found.
    pub votes: u32,
}

/// Parameters of both transforms.
#[derive(Clone, Debug, PartialEq)]
pub struct HoughConfig {
    /// Angular bins over [0, π).
    pub theta_bins: usize,
    /// Distance resolution (px).
    pub rho_res: f64,
    /// Votes needed for a line.
    pub threshold: u32,
    /// Probabilistic: shortest segment reported (px).
    pub min_length: f64,
    /// Probabilistic: largest gap bridged (px).
    pub max_gap: f64,
    /// Probabilistic: seed of the random order.
    pub seed: u64,
}

impl Default for HoughConfig {
    fn default() -> Self {
        HoughConfig {
            theta_bins: 180,
            rho_res: 1.0,
            threshold: 50,
            min_length: 30.0,
            max_gap: 10.0,
            seed: 1,
        }
    }
}

/// Hough transforms with reusable buffers.
#[derive(Clone, Debug, Default)]
pub struct Hough {
    cos: Vec<f64>,
    sin: Vec<f64>,
    /// cos θ / Δρ and sin θ / Δρ in f32, and the offset that makes ρ-bins non-negative and rounds by
    /// truncation: bin = ⌊x·c + y·s + nρ/2 + ½⌋ (one multiply-add and one conversion per vote).
    cos_r: Vec<f32>,
    sin_r: Vec<f32>,
    rho_off: f32,
    acc: Vec<u32>,
    nrho: usize,
    mask: Vec<u8>,
    points: Vec<(u32, u32)>,
}

impl Hough {
    fn prepare(&mut self, w: usize, h: usize, cfg: &HoughConfig) {
        let nt = cfg.theta_bins.max(1);
        if self.cos.len() != nt {
            self.cos = (0..nt)
                .map(|i| (i as f64 * std::f64::consts::PI / nt as f64).cos())
                .collect();
            self.sin = (0..nt)
                .map(|i| (i as f64 * std::f64::consts::PI / nt as f64).sin())
                .collect();
        }
        let diag = ((w * w + h * h) as f64).sqrt();
        let res = cfg.rho_res.max(1e-3);
        self.nrho = (2.0 * diag / res).ceil() as usize + 3;
        self.cos_r.clear();
        self.cos_r.extend(self.cos.iter().map(|c| (c / res) as f32));
        self.sin_r.clear();
        self.sin_r.extend(self.sin.iter().map(|s| (s / res) as f32));
        self.rho_off = (self.nrho / 2) as f32 + 0.5;
        self.acc.clear();
        self.acc.resize(nt * self.nrho, 0);
    }

    /// Adds `delta` to the accumulator cell of (x, y) at every θ; returns the θ of the largest cell after
    /// the update and its count.
    #[inline]
    fn vote(&mut self, x: u32, y: u32, delta: i32) -> (usize, u32) {
        let (xf, yf) = (x as f32, y as f32);
        let nr = self.nrho;
        let (mut best_t, mut best_v) = (0usize, 0u32);
        let n = self.cos_r.len();
        let (c, s) = (&self.cos_r[..n], &self.sin_r[..n]);
        for t in 0..n {
            let r = (xf * c[t] + yf * s[t] + self.rho_off) as usize;
            let a = &mut self.acc[t * nr + r];
            *a = a.wrapping_add_signed(delta);
            if *a > best_v {
                best_v = *a;
                best_t = t;
            }
        }
        (best_t, best_v)
    }

    /// Standard Hough: lines of `mask` (non-zero pixels), strongest first, into `out`.
    pub fn standard(&mut self, mask: GrayView<'_>, cfg: &HoughConfig, out: &mut Vec<HoughLine>) {
        out.clear();
        let (w, h) = (mask.width(), mask.height());
        self.prepare(w, h, cfg);
        let nt = self.cos.len();
        for y in 0..h {
            for (x, &v) in mask.row(y).iter().enumerate() {
                if v != 0 {
                    self.vote(x as u32, y as u32, 1);
                }
            }
        }
        let nr = self.nrho;
        for t in 0..nt {
            for r in 1..nr - 1 {
                let v = self.acc[t * nr + r];
                if v < cfg.threshold.max(1) {
                    continue;
                }
                // θ wraps around: the neighbour of the last bin is the first, with ρ mirrored.
                let mut is_max = true;
                'n: for dt in [-1isize, 0, 1] {
                    for dr in [-1isize, 0, 1] {
                        if dt == 0 && dr == 0 {
                            continue;
                        }
                        let (tt, rr) = {
                            let tt = t as isize + dt;
                            if tt < 0 {
                                (nt - 1, nr as isize - 1 - (r as isize + dr))
                            } else if tt as usize >= nt {
                                (0, nr as isize - 1 - (r as isize + dr))
                            } else {
                                (tt as usize, r as isize + dr)
                            }
                        };
                        if rr < 0 || rr as usize >= nr {
                            continue;
                        }
                        let u = self.acc[tt * nr + rr as usize];
                        // Ties go to the earlier bin.
                        if u > v || (u == v && (tt, rr as usize) < (t, r)) {
                            is_max = false;
                            break 'n;
                        }
                    }
                }
                if is_max {
                    out.push(HoughLine {
                        rho: (r as f64 - (nr / 2) as f64) * cfg.rho_res,
                        theta: t as f64 * std::f64::consts::PI / nt as f64,
                        votes: v,
                    });
                }
            }
        }
        out.sort_by_key(|l| std::cmp::Reverse(l.votes));
    }

    /// Progressive probabilistic Hough: segments of `mask`, strongest first, into `out`.
    pub fn probabilistic(
        &mut self,
        mask: GrayView<'_>,
        cfg: &HoughConfig,
        out: &mut Vec<HoughSegment>,
    ) {
        out.clear();
        let (w, h) = (mask.width(), mask.height());
        self.prepare(w, h, cfg);
        self.mask.clear();
        self.mask.resize(w * h, 0);
        self.points.clear();
        for y in 0..h {
            for (x, &v) in mask.row(y).iter().enumerate() {
                if v != 0 {
                    self.mask[y * w + x] = 1;
                    self.points.push((x as u32, y as u32));
                }
            }
        }
        // Deterministic Fisher–Yates shuffle (xorshift64*).
        let mut s = cfg.seed.max(1);
        for i in (1..self.points.len()).rev() {
            s ^= s >> 12;
            s ^= s << 25;
            s ^= s >> 27;
            let j = (s.wrapping_mul(0x2545_F491_4F6C_DD1D) % (i as u64 + 1)) as usize;
            self.points.swap(i, j);
        }
        for k in 0..self.points.len() {
            let (px, py) = self.points[k];
            let idx = py as usize * w + px as usize;
            if self.mask[idx] != 1 {
                continue;
            }
            self.mask[idx] = 2;
            let (best_t, best_v) = self.vote(px, py, 1);
            if best_v < cfg.threshold.max(1) {
                continue;
            }
            // Follow the line (direction perpendicular to the normal) both ways from the pixel, one pixel
            // along the major axis per step, the minor coordinate in 16.16 fixed point (as OpenCV does).
            let walk = Walk::new(-self.sin[best_t], self.cos[best_t]);
            let mut ends = [(px, py); 2];
            for (e, sign) in [(0usize, -1i64), (1, 1)] {
                let mut gap = 0.0;
                let mut k = 1i64;
                while let Some((xi, yi)) = walk.at(px, py, sign * k, w, h) {
                    if self.mask[yi as usize * w + xi as usize] != 0 {
                        ends[e] = (xi, yi);
                        gap = 0.0;
                    } else {
                        gap += 1.0;
                        if gap > cfg.max_gap {
                            break;
                        }
                    }
                    k += 1;
                }
            }
            let (e0, e1) = (ends[0], ends[1]);
            let len = (e1.0 as f64 - e0.0 as f64).hypot(e1.1 as f64 - e0.1 as f64);
            // Remove the segment's pixels (the same walk from one end to the other); withdraw the votes of
            // those that voted.
            let steps = walk.steps_between(px, py, e0, e1);
            for k in steps.0..=steps.1 {
                let Some((x, y)) = walk.at(px, py, k, w, h) else {
                    continue;
                };
                let id = y as usize * w + x as usize;
                if self.mask[id] == 2 {
                    self.vote(x, y, -1);
                }
                self.mask[id] = 0;
            }
            let ends = [(e0.0 as f64, e0.1 as f64), (e1.0 as f64, e1.1 as f64)];
            if len >= cfg.min_length {
                out.push(HoughSegment {
                    segment: Segment {
                        x1: ends[0].0,
                        y1: ends[0].1,
                        x2: ends[1].0,
                        y2: ends[1].1,
                    },
                    votes: best_v,
                });
            }
        }
        out.sort_by_key(|l| std::cmp::Reverse(l.votes));
    }
}

/// Pixel walk along a direction: one pixel per step on the major axis, the minor coordinate in 16.16 fixed
/// point, rounded.
#[derive(Clone, Copy)]
struct Walk {
    x_major: bool,
    /// Step of the major coordinate (±1) and of the minor one (16.16).
    major: i64,
    minor: i64,
}

impl Walk {
    fn new(dx: f64, dy: f64) -> Self {
        let x_major = dx.abs() >= dy.abs();
        let (a, b) = if x_major { (dx, dy) } else { (dy, dx) };
        Walk {
            x_major,
            major: if a < 0.0 { -1 } else { 1 },
            minor: (b / a.abs() * 65536.0).round() as i64,
        }
    }

    /// The pixel `k` steps from (x, y), if inside the `w × h` image.
    #[inline]
    fn at(&self, x: u32, y: u32, k: i64, w: usize, h: usize) -> Option<(u32, u32)> {
        let (m0, n0) = if self.x_major { (x, y) } else { (y, x) };
        let m = m0 as i64 + k * self.major;
        let n = ((n0 as i64) << 16) + (1 << 15) + k * self.minor;
        let n = n >> 16;
        let (xi, yi) = if self.x_major { (m, n) } else { (n, m) };
        (xi >= 0 && yi >= 0 && (xi as usize) < w && (yi as usize) < h)
            .then_some((xi as u32, yi as u32))
    }

    /// The step indices (from (x, y)) of the two ends found by [`Walk::at`].
    fn steps_between(&self, x: u32, y: u32, e0: (u32, u32), e1: (u32, u32)) -> (i64, i64) {
        let m0 = if self.x_major { x } else { y } as i64;
        let k = |e: (u32, u32)| (if self.x_major { e.0 } else { e.1 } as i64 - m0) * self.major;
        let (a, b) = (k(e0), k(e1));
        (a.min(b), a.max(b))
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    fn draw(w: usize, h: usize, lines: &[(f64, f64, f64, f64)]) -> Vec<u8> {
        let mut m = vec![0u8; w * h];
        for &(x1, y1, x2, y2) in lines {
            let n = (x2 - x1).abs().max((y2 - y1).abs()).ceil() as usize;
            for i in 0..=n {
                let f = i as f64 / n.max(1) as f64;
                let (x, y) = (
                    (x1 + f * (x2 - x1)).round() as usize,
                    (y1 + f * (y2 - y1)).round() as usize,
                );
                if x < w && y < h {
                    m[y * w + x] = 255;
                }
            }
        }
        m
    }

    fn normal_form(x1: f64, y1: f64, x2: f64, y2: f64) -> (f64, f64) {
        let th = (x2 - x1).atan2(-(y2 - y1)).rem_euclid(std::f64::consts::PI);
        (x1 * th.cos() + y1 * th.sin(), th)
    }

    proptest! {
        #[test]
        fn standard_hough_finds_random_lines(a in 0.0f64..180.0, d in 0.0f64..180.0) {
            check_random_line(a, d)?;
        }
    }

    /// CI run of 2026-12-14: this line was found within 1.3 px of both end points, but the
    /// old test compared ρ (off by 1.5 through the half-bin angle) and failed.
    #[test]
    fn regression_line_found_half_a_bin_off_in_angle() {
        check_random_line(121.28579035937565, 176.4690076181924).unwrap();
    }

    fn check_random_line(a: f64, d: f64) -> Result<(), TestCaseError> {
        {
            // A line across the 200 × 200 image from the top edge to the bottom edge.
            let (x1, y1, x2, y2) = (a + 10.0, 0.0, d + 10.0, 199.0);
            let m = draw(200, 200, &[(x1, y1, x2, y2)]);
            let mut hg = Hough::default();
            let mut out = Vec::new();
            let cfg = HoughConfig {
                theta_bins: 360,
                threshold: 60,
                ..Default::default()
            };
            hg.standard(GrayView::new(&m, 200, 200, 200).unwrap(), &cfg, &mut out);
            prop_assert!(!out.is_empty());
            let (_, th) = normal_form(x1, y1, x2, y2);
            let best = out[0];
            // The detected line must lie on the drawn one: within 1° of its direction
            // (lines are undirected: θ ~ θ ± π) and within 1.5 px of both end points.
            // Comparing ρ directly would be wrong: a half-bin angle error moves ρ by the
            // lever arm to the origin, not by the line's displacement in the image.
            let dth = (best.theta - th).rem_euclid(std::f64::consts::PI);
            let dth = dth.min(std::f64::consts::PI - dth);
            prop_assert!(dth < 1f64.to_radians(), "{best:?} vs theta {th}");
            let off =
                |x: f64, y: f64| (x * best.theta.cos() + y * best.theta.sin() - best.rho).abs();
            let (e1, e2) = (off(x1, y1), off(x2, y2));
            prop_assert!(
                e1 < 1.5 && e2 < 1.5,
                "{best:?}: end points {e1:.2} px and {e2:.2} px off"
            );
        }
        Ok(())
    }

    #[test]
    fn probabilistic_hough_finds_segments_across_gaps() {
        let (w, h) = (300, 200);
        let mut m = draw(
            w,
            h,
            &[(20.0, 180.0, 120.0, 20.0), (200.0, 190.0, 280.0, 10.0)],
        );
        // A gap of 6 px in the first segment, and isolated noise.
        for y in 95..101 {
            let x = (20.0 + (180.0 - y as f64) * 100.0 / 160.0).round() as usize;
            m[y * w + x] = 0;
        }
        for k in 0..40 {
            m[(k * 37 % h) * w + (k * 53 % w)] = 255;
        }
        let mut hg = Hough::default();
        let mut out = Vec::new();
        let cfg = HoughConfig {
            threshold: 40,
            min_length: 60.0,
            max_gap: 10.0,
            ..Default::default()
        };
        hg.probabilistic(GrayView::new(&m, w, h, w).unwrap(), &cfg, &mut out);
        assert!(out.len() >= 2, "{out:?}");
        let covers = |x1: f64, y1: f64, x2: f64, y2: f64| {
            out.iter().any(|s| {
                let g = s.segment;
                let d = |ax: f64, ay: f64, bx: f64, by: f64| (ax - bx).hypot(ay - by);
                (d(g.x1, g.y1, x1, y1) < 6.0 && d(g.x2, g.y2, x2, y2) < 6.0)
                    || (d(g.x1, g.y1, x2, y2) < 6.0 && d(g.x2, g.y2, x1, y1) < 6.0)
            })
        };
        assert!(covers(20.0, 180.0, 120.0, 20.0), "{out:?}");
        assert!(covers(200.0, 190.0, 280.0, 10.0), "{out:?}");
        // Deterministic.
        let mut again = Vec::new();
        hg.probabilistic(GrayView::new(&m, w, h, w).unwrap(), &cfg, &mut again);
        assert_eq!(out, again);
    }
}
