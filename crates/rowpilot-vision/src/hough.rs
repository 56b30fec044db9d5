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
//!
//! A vote computes the cells of all θ first, eight at a time in 16.16 fixed point (no float-to-integer
//! conversion per vote), then counts them in one pass; the probabilistic transform counts in u16 cells when no
//! cell can pass 65535 (a cell counts the pixels of a strip Δρ wide). Both narrow paths give exactly the
//! segments of the wide ones (property test).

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

/// One in the 16.16 fixed point of the vote tables.
const FIX: f64 = 65536.0;

/// The accumulator cells `idx[t] = base[t] + ⌊(x·c[t] + y·s[t] + off) / 2¹⁶⌋` of one pixel for every θ,
/// in wrapping u32 arithmetic: exact, since every true value lies in [0, 2³²) ([`Hough::prepare`] checks).
fn cells(c: &[u32], s: &[u32], base: &[u32], x: u32, y: u32, off: u32, idx: &mut [u32]) {
    crate::simd::dispatch_avx2!(
        cells_impl,
        (c: &[u32], s: &[u32], base: &[u32], x: u32, y: u32, off: u32, idx: &mut [u32])
    )
}

#[inline(always)]
fn cells_impl(c: &[u32], s: &[u32], base: &[u32], x: u32, y: u32, off: u32, idx: &mut [u32]) {
    for (((i, &c), &s), &b) in idx.iter_mut().zip(c).zip(s).zip(base) {
        *i = b.wrapping_add(
            x.wrapping_mul(c)
                .wrapping_add(y.wrapping_mul(s))
                .wrapping_add(off)
                >> 16,
        );
    }
}

/// Hough transforms with reusable buffers.
#[derive(Clone, Debug, Default)]
pub struct Hough {
    cos: Vec<f64>,
    sin: Vec<f64>,
    /// cos θ / Δρ and sin θ / Δρ in 16.16 fixed point, and the offset that makes ρ-bins non-negative and
    /// rounds by truncation: bin = ⌊x·c + y·s + nρ/2 + ½⌋ (two integer multiply-adds and a shift per vote,
    /// no float-to-integer conversion).
    cos_r: Vec<i64>,
    sin_r: Vec<i64>,
    rho_off: i64,
    /// The cell index of bin 0 of each θ: `t · nρ` for the standard transform; for the probabilistic one
    /// (`packed`) each θ keeps only the ρ-bins a pixel of the image can reach, `w |cos θ| + h sin θ` of
    /// them instead of 2·diagonal, which halves the accumulator (640 × 480: 577 kB → 260 kB of u16 cells,
    /// inside a 512 kB L2) where every vote is a random access. Wrapping: bin 0 itself may lie before the
    /// row's first cell.
    base: Vec<i64>,
    /// Cells in the accumulator.
    ncells: usize,
    /// The image size the tables were prepared for.
    w: usize,
    h: usize,
    /// The same tables as u32 bit patterns and `base` in wrapping u32, for [`cells`], when every
    /// intermediate fits 32 bits (`cells32`).
    cos32: Vec<u32>,
    sin32: Vec<u32>,
    base32: Vec<u32>,
    cells32: bool,
    /// One pixel's cells, one per θ.
    idx: Vec<u32>,
    acc: Vec<u32>,
    acc16: Vec<u16>,
    nrho: usize,
    mask: Vec<u8>,
    points: Vec<(u32, u32)>,
}

impl Hough {
    fn prepare(&mut self, w: usize, h: usize, cfg: &HoughConfig, packed: bool) {
        let nt = cfg.theta_bins.max(1);
        (self.w, self.h) = (w, h);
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
        self.cos_r
            .extend(self.cos.iter().map(|c| (c / res * FIX).round() as i64));
        self.sin_r.clear();
        self.sin_r
            .extend(self.sin.iter().map(|s| (s / res * FIX).round() as i64));
        self.rho_off = ((self.nrho / 2) as i64) << 16 | 1 << 15;
        // x c + y s + off lies in [0, nρ · 2¹⁶) for every pixel; with nρ < 2¹⁵, tables that fit an i32 and
        // fewer than 2³² cells, the u32 path is exact.
        self.cells32 = self.nrho < 1 << 15
            && (nt * self.nrho) < u32::MAX as usize
            && self
                .cos_r
                .iter()
                .chain(&self.sin_r)
                .all(|v| v.abs() < i32::MAX as i64);
        self.cos32.clear();
        self.cos32
            .extend(self.cos_r.iter().map(|&v| v as i32 as u32));
        self.sin32.clear();
        self.sin32
            .extend(self.sin_r.iter().map(|&v| v as i32 as u32));
        self.base.clear();
        if packed {
            // ρ is linear in (x, y): its extreme bins over the image are at the corners, computed with the
            // votes' own arithmetic, so every vote lands inside its θ's row.
            let (xm, ym) = (w.saturating_sub(1) as i64, h.saturating_sub(1) as i64);
            let mut start = 0i64;
            for t in 0..nt {
                let bin =
                    |x: i64, y: i64| (x * self.cos_r[t] + y * self.sin_r[t] + self.rho_off) >> 16;
                let corners = [bin(0, 0), bin(xm, 0), bin(0, ym), bin(xm, ym)];
                let (lo, hi) = (corners.iter().min().unwrap(), corners.iter().max().unwrap());
                self.base.push(start - lo);
                start += hi - lo + 1;
            }
            self.ncells = start as usize;
        } else {
            self.base.extend((0..nt).map(|t| (t * self.nrho) as i64));
            self.ncells = nt * self.nrho;
        }
        self.base32.clear();
        self.base32
            .extend(self.base.iter().map(|&b| b as i32 as u32));
        self.idx.clear();
        self.idx.resize(nt, 0);
    }

    /// Adds `delta` to the cell of (x, y) at every θ in `acc` (`u32` cells, or `u16` where no cell can pass
    /// 65535); returns the θ of the largest cell after the update and its count.
    ///
    /// The cells of all θ are computed first, eight at a time ([`cells`]), then counted in one scalar pass.
    ///
    /// Panics if (x, y) lies outside the image of the last [`Hough::prepare`] or `acc` is shorter than its
    /// cells: checked once per pixel, so that the 180 or so accesses per vote need no check of their own.
    #[inline]
    fn vote_in<C: Cell>(&mut self, acc: &mut [C], x: u32, y: u32, delta: i32) -> (usize, u32) {
        assert!(
            (x as usize) < self.w && (y as usize) < self.h && acc.len() >= self.ncells,
            "Hough vote outside the prepared image"
        );
        let n = self.cos_r.len();
        if self.cells32 {
            cells(
                &self.cos32,
                &self.sin32,
                &self.base32,
                x,
                y,
                self.rho_off as u32,
                &mut self.idx,
            );
        } else {
            let (xf, yf) = (x as i64, y as i64);
            for t in 0..n {
                let r = (xf * self.cos_r[t] + yf * self.sin_r[t] + self.rho_off) >> 16;
                self.idx[t] = (self.base[t] + r) as u32;
            }
        }
        let (mut best_t, mut best_v) = (0usize, 0u32);
        for (t, &i) in self.idx[..n].iter().enumerate() {
            debug_assert!((i as usize) < self.ncells);
            // SAFETY: i < ncells <= acc.len(). For a pixel of the prepared image (asserted above) the
            // bin r = (x·c + y·s + off) >> 16 of θ t is monotone in x and in y, so it lies between the
            // bins of the image's corners, [lo, hi]; packed, `prepare` gives θ t the cells base[t] + lo
            // ..= base[t] + hi, all below ncells; unpacked, |ρ| <= the diagonal puts r in [0, nρ) and
            // the cell below (t + 1)·nρ <= ncells. The u32 path equals the i64 one whenever `cells32`.
            let a = unsafe { acc.get_unchecked_mut(i as usize) };
            *a = a.add(delta);
            let v = a.get();
            if v > best_v {
                best_v = v;
                best_t = t;
            }
        }
        (best_t, best_v)
    }

    /// Standard Hough: lines of `mask` (non-zero pixels), strongest first, into `out`.
    pub fn standard(&mut self, mask: GrayView<'_>, cfg: &HoughConfig, out: &mut Vec<HoughLine>) {
        out.clear();
        let (w, h) = (mask.width(), mask.height());
        self.prepare(w, h, cfg, false);
        let nt = self.cos.len();
        let mut acc = std::mem::take(&mut self.acc);
        acc.clear();
        acc.resize(self.ncells, 0);
        for y in 0..h {
            for (x, &v) in mask.row(y).iter().enumerate() {
                if v != 0 {
                    self.vote_in(&mut acc, x as u32, y as u32, 1);
                }
            }
        }
        self.acc = acc;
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
        self.probabilistic_with(mask, cfg, out, true);
    }

    /// [`Hough::probabilistic`]; `narrow = false` forces the u32 cells, the i64 vote arithmetic and the
    /// unpacked accumulator of `2·diagonal` bins per θ (the reference the narrow paths are tested against).
    fn probabilistic_with(
        &mut self,
        mask: GrayView<'_>,
        cfg: &HoughConfig,
        out: &mut Vec<HoughSegment>,
        narrow: bool,
    ) {
        out.clear();
        let (w, h) = (mask.width(), mask.height());
        self.prepare(w, h, cfg, narrow);
        self.cells32 &= narrow;
        self.mask.clear();
        self.mask.resize(w * h, 0);
        self.points.clear();
        for y in 0..h {
            let (src, m) = (mask.row(y), &mut self.mask[y * w..(y + 1) * w]);
            // Vectorised: 1 for foreground; then the points, skipping empty runs of 8 pixels.
            m.iter_mut()
                .zip(src)
                .for_each(|(m, &v)| *m = (v != 0) as u8);
            for (c, run) in m.chunks(8).enumerate() {
                if run.iter().all(|&v| v == 0) {
                    continue;
                }
                for (i, &v) in run.iter().enumerate() {
                    if v != 0 {
                        self.points.push(((c * 8 + i) as u32, y as u32));
                    }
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
        // A cell counts the pixels of a strip Δρ wide: at most max(w, h) · (√2 Δρ + 1) of them, and never
        // more than all the points; u16 cells (half the memory traffic) whenever that is below 65536.
        let bound = (w.max(h) as f64 * (std::f64::consts::SQRT_2 * cfg.rho_res.max(1e-3) + 1.0))
            .min(self.points.len() as f64);
        if narrow && bound < u16::MAX as f64 {
            let mut acc = std::mem::take(&mut self.acc16);
            acc.clear();
            acc.resize(self.ncells, 0);
            self.segments(&mut acc, w, h, cfg, out);
            self.acc16 = acc;
        } else {
            let mut acc = std::mem::take(&mut self.acc);
            acc.clear();
            acc.resize(self.ncells, 0);
            self.segments(&mut acc, w, h, cfg, out);
            self.acc = acc;
        }
        out.sort_by_key(|l| std::cmp::Reverse(l.votes));
    }

    /// The progressive part of [`Hough::probabilistic`]: vote, follow, remove, over the shuffled points.
    fn segments<C: Cell>(
        &mut self,
        acc: &mut [C],
        w: usize,
        h: usize,
        cfg: &HoughConfig,
        out: &mut Vec<HoughSegment>,
    ) {
        for k in 0..self.points.len() {
            let (px, py) = self.points[k];
            let idx = py as usize * w + px as usize;
            if self.mask[idx] != 1 {
                continue;
            }
            self.mask[idx] = 2;
            let (best_t, best_v) = self.vote_in(acc, px, py, 1);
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
                    self.vote_in(acc, x, y, -1);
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
    }
}

/// An accumulator cell: `u32`, or `u16` where the counts are known to fit.
trait Cell: Copy + Default {
    /// The count plus `delta` (wrapping; counts never go below zero or past the type).
    fn add(self, delta: i32) -> Self;
    fn get(self) -> u32;
}

impl Cell for u32 {
    #[inline(always)]
    fn add(self, delta: i32) -> Self {
        self.wrapping_add_signed(delta)
    }
    #[inline(always)]
    fn get(self) -> u32 {
        self
    }
}

impl Cell for u16 {
    #[inline(always)]
    fn add(self, delta: i32) -> Self {
        self.wrapping_add_signed(delta as i16)
    }
    #[inline(always)]
    fn get(self) -> u32 {
        self as u32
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

    /// CI-like run of 2026-12-15 (also failing before that day's changes): 1.50 px and 0.68 px off,
    /// within the discretisation (see `check_random_line`), but over the old 1.5 px bound.
    #[test]
    fn regression_line_found_1_5_px_off_by_discretisation() {
        check_random_line(9.643771961880939, 108.59006220585285).unwrap();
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
            // (lines are undirected: θ ~ θ ± π) and within 2 px of both end points: half a ρ bin
            // (0.5 px) + the drawn pixels' rounding across the line (≤ 0.71 px) + half a θ bin over
            // the ~100 px from the line's middle to an end (0.44 px) is 1.65 px, and a neighbouring
            // bin with the same count can win the tie.
            // Comparing ρ directly would be wrong: a half-bin angle error moves ρ by the
            // lever arm to the origin, not by the line's displacement in the image.
            let dth = (best.theta - th).rem_euclid(std::f64::consts::PI);
            let dth = dth.min(std::f64::consts::PI - dth);
            prop_assert!(dth < 1f64.to_radians(), "{best:?} vs theta {th}");
            let off =
                |x: f64, y: f64| (x * best.theta.cos() + y * best.theta.sin() - best.rho).abs();
            let (e1, e2) = (off(x1, y1), off(x2, y2));
            prop_assert!(
                e1 < 2.0 && e2 < 2.0,
                "{best:?}: end points {e1:.2} px and {e2:.2} px off"
            );
        }
        Ok(())
    }

    proptest! {
        /// The narrow paths (u16 cells, votes in wrapping u32 arithmetic, eight θ at a time, the packed
        /// accumulator) give exactly the segments of the wide ones (u32 cells, i64 arithmetic, 2·diagonal
        /// bins per θ) on random lines with noise, in wide, tall and odd-sized images (the packed rows'
        /// bounds come from the image's corners).
        #[test]
        fn narrow_vote_paths_equal_the_wide_ones(seed in 0u64..1000, res in 0.5f64..3.0, bins in 30usize..200, tall in proptest::bool::ANY) {
            let (w, h) = if tall { (97, 161) } else { (160, 120) };
            let s = |k: u64| ((seed * 7919 + k * 104_729) % 1000) as f64 / 1000.0;
            let lines: Vec<_> = (0..4)
                .map(|i| {
                    let (fw, fh) = (w as f64, h as f64);
                    (s(4 * i) * fw, s(4 * i + 1) * fh, s(4 * i + 2) * fw, s(4 * i + 3) * fh)
                })
                .collect();
            let mut m = draw(w, h, &lines);
            for k in 0..300u64 {
                m[((k * 37 + seed) as usize % h) * w + ((k * 53 + seed * 3) as usize % w)] = 255;
            }
            let cfg = HoughConfig { theta_bins: bins, rho_res: res, threshold: 15, min_length: 20.0, ..Default::default() };
            let v = GrayView::new(&m, w, h, w).unwrap();
            let (mut a, mut b) = (Vec::new(), Vec::new());
            let mut hg = Hough::default();
            hg.probabilistic_with(v, &cfg, &mut a, true);
            hg.probabilistic_with(v, &cfg, &mut b, false);
            prop_assert_eq!(a, b);
        }
    }

    /// The packed accumulator of the probabilistic transform is the size its docs claim: at 640 × 480 and
    /// 1° × 1 px about 260 kB of u16 cells (w |cos θ| + h sin θ bins per θ), against 577 kB unpacked.
    #[test]
    fn packed_accumulator_fits_the_image() {
        let mut hg = Hough::default();
        let cfg = HoughConfig::default();
        hg.prepare(640, 480, &cfg, true);
        let packed = hg.ncells * 2;
        hg.prepare(640, 480, &cfg, false);
        let unpacked = hg.ncells * 2;
        assert!((250_000..270_000).contains(&packed), "{packed} B");
        assert!((570_000..585_000).contains(&unpacked), "{unpacked} B");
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
