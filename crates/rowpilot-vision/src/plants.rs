//! Row evidence per square cell: the excess-green index with its Otsu threshold; the backprojection of a
//! reference hue–saturation histogram (thesis 2.5, 5.4: the operator's histogram of what marks a row, e.g. the
//! lab's red tape, chapter 7) with its Otsu threshold; or, for fields with no visible plants, the inverse
//! adaptive mean threshold of eq. (8.1) on grey (thesis 8.3: the rows are the darker furrows between brighter
//! ridges).
//!
//! Averaging over `cell × cell` pixels before thresholding suppresses JPEG and soil speckle and shrinks the work
//! of everything downstream by cell²; rows are tens of pixels wide, so little is lost.

use crate::image::{GrayImage, RgbView};
use crate::threshold::otsu;

/// What marks a row in the image.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, serde::Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Evidence {
    /// Green plants: cell mean of ExG = 2G − R − B above its Otsu threshold.
    #[default]
    Exg,
    /// The vanishing-point detector's default: [`Evidence::ExgOrLearned`] on photos of an unknown camera, and
    /// [`Evidence::Exg`] with a calibrated camera's horizon (the robot, the simulator), each measured where it
    /// is the default (CRDLD photos, blocked cross-validation: 70.7 against 68.0 % learned and 67.6 % ExG;
    /// the simulator's rendered fields are not what the net was trained on). Elsewhere (the thesis's
    /// detectors, [`ExgGrid::evidence`]) it means `Exg`.
    Auto,
    /// The vanishing-point detector runs with [`Evidence::Exg`] and keeps that detection when it is strong
    /// (`VpConfig::exg_trust`), otherwise runs again with [`Evidence::Learned`]; when ExG's plants cover too
    /// much of the image (`VpConfig::exg_max_cover`) it runs with the net at once. Elsewhere it means `Exg`.
    ExgOrLearned,
    /// Dark furrows (8.1, thesis 8.3): a cell whose grey mean is below the mean of a large box around it by
    /// more than the offset C_o. For fields with almost no plants.
    DarkRows,
    /// Histogram backprojection (2.5, 5.4): cell mean of 255 · histogram(H, S) above its Otsu threshold (never
    /// below [`MIN_PROBABILITY`]). Needs a reference histogram ([`ExgGrid::set_histogram`]); without one a
    /// frame has no evidence.
    Histogram,
    /// Learned (`rownet`): the probability, 0–255, that a crop row's centre line passes through the cell, from
    /// a small convolutional net over the cell colours, above its Otsu threshold (never below `min_exg`).
    /// Trained on real sugar-beet photos (CRDLD); the cell should be a 128th of the image side, as trained.
    Learned,
}

impl Evidence {
    /// The name used in configuration files (`evidence = "…"`).
    pub fn name(self) -> &'static str {
        match self {
            Evidence::Exg => "exg",
            Evidence::Auto => "auto",
            Evidence::ExgOrLearned => "exg_or_learned",
            Evidence::DarkRows => "dark_rows",
            Evidence::Histogram => "histogram",
            Evidence::Learned => "learned",
        }
    }
}

/// Lowest backprojection threshold (of 255): a cell must be at least this likely to be a row.
pub const MIN_PROBABILITY: i32 = 32;

/// Mean ExG per cell (or the dark-row margin, see [`ExgGrid::compute_dark`]), reused between frames.
#[derive(Clone, Debug, Default)]
pub struct ExgGrid {
    /// Cell means, row-major, `width × height`.
    pub data: Vec<i32>,
    /// Cells across.
    pub width: usize,
    /// Cells down.
    pub height: usize,
    /// Cell size (px).
    pub cell: usize,
    hist: Vec<u64>,
    grey: Vec<i32>,
    sums: Vec<i64>,
    /// One image row's ExG values ([`ExgGrid::compute`]).
    line: Vec<i16>,
    lut: Option<crate::histogram::HsLut>,
    net: Option<Box<crate::rownet::RowNet>>,
    /// The nets of `Evidence::Learned` when not the embedded ones ([`ExgGrid::set_rownet`]).
    nets: Option<std::sync::Arc<crate::rownet::Ensemble>>,
    /// The region of interest ([`ExgGrid::set_roi`]), and which cells lie inside it for the grid and image
    /// size in `inside_for` (empty while the region is the whole image).
    roi: crate::roi::Roi,
    inside: Vec<bool>,
    inside_for: (usize, usize, usize, usize, usize),
}

/// The value of a cell outside the region of interest after [`ExgGrid::evidence`]: below every threshold,
/// and left out of the threshold's histogram.
pub const OUTSIDE: i32 = -(1 << 20);

/// The nets of `Evidence::Learned`: the ones given to [`ExgGrid::set_rownet`], else the embedded ones
/// (`None` should those not parse; they are tested to).
fn learned_weights(
    nets: &Option<std::sync::Arc<crate::rownet::Ensemble>>,
) -> Option<&crate::rownet::Ensemble> {
    match nets {
        Some(nets) => Some(nets),
        None => crate::rownet::Ensemble::embedded().ok(),
    }
}

impl ExgGrid {
    /// Computes the cell means of `img` (the right and bottom remainders are ignored).
    pub fn compute(&mut self, img: RgbView<'_>, cell: usize) {
        let cell = cell.max(1);
        self.resize(img, cell);
        exg_cell_sums(img, cell, self.width, &mut self.data, &mut self.line);
        let n = (cell * cell) as i32;
        for v in self.data.iter_mut() {
            *v /= n;
        }
    }

    /// The region of interest of [`ExgGrid::evidence`] (crate::roi): cells whose centre lies outside it get
    /// [`OUTSIDE`] and take no part in the threshold. [`ExgGrid::compute`] alone ignores it.
    pub fn set_roi(&mut self, roi: crate::roi::Roi) {
        if roi != self.roi {
            self.roi = roi;
            self.inside_for = (0, 0, 0, 0, 0);
        }
    }

    /// The region of interest.
    pub fn roi(&self) -> crate::roi::Roi {
        self.roi
    }

    /// Sets the cells outside the region to [`OUTSIDE`] (nothing to do for the whole image). The inside
    /// mask is computed once per grid and image size.
    fn apply_roi(&mut self, img_w: usize, img_h: usize) {
        if self.roi.is_full() {
            self.inside.clear();
            return;
        }
        let key = (self.width, self.height, self.cell, img_w, img_h);
        if self.inside_for != key {
            self.inside_for = key;
            self.inside.clear();
            let (c, w, h) = (self.cell as f64, img_w.max(1) as f64, img_h.max(1) as f64);
            for gy in 0..self.height {
                for gx in 0..self.width {
                    let (fx, fy) = ((gx as f64 + 0.5) * c / w, (gy as f64 + 0.5) * c / h);
                    self.inside.push(self.roi.contains(fx, fy));
                }
            }
        }
        for (v, &inside) in self.data.iter_mut().zip(&self.inside) {
            if !inside {
                *v = OUTSIDE;
            }
        }
    }

    /// The cells inside the region of interest from cell row `gy0` down (all of them for the whole image).
    pub fn inside_cells(&self, gy0: usize) -> usize {
        let from = (gy0 * self.width).min(self.data.len());
        if self.inside.len() != self.data.len() {
            return self.data.len() - from;
        }
        self.inside[from..].iter().filter(|&&i| i).count()
    }

    /// The reference histogram for [`Evidence::Histogram`] (`None` removes it).
    pub fn set_histogram(&mut self, hist: Option<&crate::histogram::HsHistogram>) {
        self.lut = hist.map(|h| h.lut());
    }

    /// The nets of the learned evidence (e.g. trained on one's own fields with `train_rownet.py`); `None`: the
    /// embedded ones.
    pub fn set_rownet(&mut self, nets: Option<std::sync::Arc<crate::rownet::Ensemble>>) {
        self.nets = nets;
    }

    /// The rectified pass of the learned evidence on the cells of the last `Evidence::Learned` run
    /// ([`crate::rownet::RowNet::run_rectified`]: every line through V made vertical, in the frame `r`): the
    /// probabilities 0–255 in that frame into `out` (this grid's size). `false` without such a run.
    pub fn rectified(
        &mut self,
        nets: &crate::rownet::Ensemble,
        r: &crate::rownet::Rectification,
        out: &mut Vec<i32>,
    ) -> bool {
        match &mut self.net {
            Some(net) => net.run_rectified(nets, r, self.width, self.height, out),
            None => false,
        }
    }

    /// The cells of the learned evidence without running its net ([`crate::rownet::RowNet::prepare`]), so
    /// that [`ExgGrid::rectified`] can read an image whose rows another evidence found. `false` when the net
    /// would see nothing (one colour, too small) or the embedded weights do not parse.
    pub fn prepare_rectified(&mut self, img: RgbView<'_>, cell: usize) -> bool {
        let net = self.net.get_or_insert_with(Default::default);
        match learned_weights(&self.nets) {
            Some(weights) => net.prepare(weights, img, cell),
            None => false,
        }
    }

    /// True when a reference histogram is set.
    pub fn has_histogram(&self) -> bool {
        self.lut.is_some()
    }

    /// Cell means of the backprojection (0–255) through the histogram's lookup table; `false` if none is set.
    pub fn compute_backprojection(&mut self, img: RgbView<'_>, cell: usize) -> bool {
        let cell = cell.max(1);
        self.resize(img, cell);
        let Some(lut) = &self.lut else {
            return false;
        };
        cell_sums(img, cell, self.width, &mut self.data, |p| {
            lut.get(p[0], p[1], p[2]) as i32
        });
        let n = (cell * cell) as i32;
        for v in self.data.iter_mut() {
            *v /= n;
        }
        true
    }

    fn resize(&mut self, img: RgbView<'_>, cell: usize) {
        self.width = img.width() / cell;
        self.height = img.height() / cell;
        self.cell = cell;
    }

    /// Eq. (8.1) on cells: `data` = mean of the `k × k` cell box around the cell (clipped at the borders)
    /// − `offset` − the cell's grey mean, in grey levels; positive means darker than its surroundings by more
    /// than the offset (a furrow). O(1) per cell for any k (integral image over the cells).
    pub fn compute_dark(&mut self, img: RgbView<'_>, cell: usize, k: usize, offset: f64) {
        let cell = cell.max(1);
        self.resize(img, cell);
        let (gw, gh) = (self.width, self.height);
        cell_sums(img, cell, gw, &mut self.grey, |p| {
            p[0] as i32 + p[1] as i32 + p[2] as i32
        });
        let n = (3 * cell * cell) as i32;
        for v in self.grey.iter_mut() {
            *v /= n;
        }
        self.sums.clear();
        self.sums.resize((gw + 1) * (gh + 1), 0);
        for gy in 0..gh {
            let mut acc = 0i64;
            for gx in 0..gw {
                acc += self.grey[gy * gw + gx] as i64;
                self.sums[(gy + 1) * (gw + 1) + gx + 1] = self.sums[gy * (gw + 1) + gx + 1] + acc;
            }
        }
        let r = k.max(1) / 2;
        self.data.clear();
        self.data.resize(gw * gh, 0);
        for gy in 0..gh {
            let (y0, y1) = (gy.saturating_sub(r), (gy + r + 1).min(gh));
            for gx in 0..gw {
                let (x0, x1) = (gx.saturating_sub(r), (gx + r + 1).min(gw));
                let w = gw + 1;
                let s = self.sums[y1 * w + x1] + self.sums[y0 * w + x0]
                    - self.sums[y0 * w + x1]
                    - self.sums[y1 * w + x0];
                let mean = s as f64 / ((x1 - x0) * (y1 - y0)) as f64;
                self.data[gy * gw + gx] =
                    (mean - offset - self.grey[gy * gw + gx] as f64).round() as i32;
            }
        }
    }

    /// The cells of `img` for `evidence` and the threshold above which a cell is a row: Otsu of the ExG
    /// means (never below `min_exg`; `None` for a one-coloured image), Otsu of the backprojection means (never
    /// below [`MIN_PROBABILITY`]; `None` without a histogram), or 0 for dark rows (8.1 already
    /// subtracted the local mean and the offset). `dark_kernel_frac` is the box size as a fraction of the
    /// grid's shorter side.
    pub fn evidence(
        &mut self,
        img: RgbView<'_>,
        cell: usize,
        evidence: Evidence,
        min_exg: i32,
        dark_kernel_frac: f64,
        dark_offset: f64,
    ) -> Option<i32> {
        match evidence {
            Evidence::Exg | Evidence::Auto | Evidence::ExgOrLearned => {
                self.compute(img, cell);
                self.apply_roi(img.width(), img.height());
                self.otsu_threshold(min_exg)
            }
            Evidence::Histogram => {
                if !self.compute_backprojection(img, cell) {
                    self.data.clear();
                    return None;
                }
                self.apply_roi(img.width(), img.height());
                self.otsu_threshold(MIN_PROBABILITY)
            }
            Evidence::Learned => {
                // The embedded weights parse (tested); should they not, there is no evidence, as when the
                // net sees nothing (one colour, too small).
                self.resize(img, cell.max(1));
                let net = self.net.get_or_insert_with(Default::default);
                let Some(weights) = learned_weights(&self.nets) else {
                    self.data.clear();
                    return None;
                };
                if !net.run(weights, img, cell, &mut self.data) {
                    return None;
                }
                self.apply_roi(img.width(), img.height());
                self.otsu_threshold(min_exg)
            }
            Evidence::DarkRows => {
                let c = cell.max(1);
                let side = (img.width() / c).min(img.height() / c);
                let k = ((dark_kernel_frac * side as f64).round() as usize).max(3) | 1;
                self.compute_dark(img, cell, k, dark_offset);
                self.apply_roi(img.width(), img.height());
                Some(0)
            }
        }
    }

    /// Otsu's threshold of the cell means, never below `min`; `None` when the cells do not split (one colour).
    /// Cells outside the region of interest ([`OUTSIDE`]) are left out.
    pub fn otsu_threshold(&mut self, min: i32) -> Option<i32> {
        self.hist.clear();
        self.hist.resize(511, 0);
        for &v in &self.data {
            if v != OUTSIDE {
                self.hist[(v + 255).clamp(0, 510) as usize] += 1;
            }
        }
        otsu(&self.hist).map(|t| (t as i32 - 255).max(min))
    }

    /// A binary mask (255 = plant) of the cells above `t`.
    pub fn mask(&self, t: i32, out: &mut GrayImage) {
        out.resize(self.width, self.height);
        for (o, &v) in out.data.iter_mut().zip(&self.data) {
            *o = if v > t { 255 } else { 0 };
        }
    }
}

/// The mean grey level of `img` (R, G and B averaged, 0–255) from every fourth row (0 for an empty image):
/// the light the ExG thresholds are scaled by (`VpConfig::exg_reference_grey`).
pub fn mean_grey(img: RgbView<'_>) -> f64 {
    crate::simd::dispatch_avx2!(mean_grey_impl, (img: RgbView<'_>) -> f64)
}

/// [`mean_grey`] of the pixels inside `roi` (every fourth row, each over the region's span): the light of
/// what the detector searches, not of a sky or a headland outside it. The whole image's for [`Roi::FULL`]
/// (the same number), 0 where the region holds no sampled pixel.
///
/// [`Roi::FULL`]: crate::roi::Roi::FULL
pub fn mean_grey_in(img: RgbView<'_>, roi: &crate::roi::Roi) -> f64 {
    if roi.is_full() {
        return mean_grey(img);
    }
    let (w, h) = (img.width(), img.height());
    let (mut total, mut n) = (0u64, 0u64);
    for y in (0..h).step_by(4) {
        let Some([x0, x1]) = roi.span((y as f64 + 0.5) / h as f64) else {
            continue;
        };
        // The pixels whose centres lie in the span.
        let a = ((x0 * w as f64 - 0.5).ceil().max(0.0) as usize).min(w);
        let b = (((x1 * w as f64 - 0.5).floor() + 1.0).max(0.0) as usize).min(w);
        if a < b {
            total += img.row(y)[3 * a..3 * b]
                .iter()
                .map(|&v| v as u64)
                .sum::<u64>();
            n += 3 * (b - a) as u64;
        }
    }
    if n == 0 { 0.0 } else { total as f64 / n as f64 }
}

#[inline(always)]
fn mean_grey_impl(img: RgbView<'_>) -> f64 {
    let (w, h) = (img.width(), img.height());
    let mut total = 0u64;
    let mut rows = 0u64;
    for y in (0..h).step_by(4) {
        // A row of 3·w bytes sums to at most 765·w: u32 for rows up to 5.6 million pixels wide.
        total += img.row(y)[..3 * w].iter().map(|&b| b as u32).sum::<u32>() as u64;
        rows += 1;
    }
    let n = 3 * w as u64 * rows;
    if n == 0 { 0.0 } else { total as f64 / n as f64 }
}

/// [`cell_sums`] of ExG, row by row: the ExG values of a cell's rows added per column (a loop the compiler
/// vectorises), then those column sums per cell. Same numbers as `cell_sums(.., exg)`.
fn exg_cell_sums(
    img: RgbView<'_>,
    cell: usize,
    gw: usize,
    out: &mut Vec<i32>,
    line: &mut Vec<i16>,
) {
    crate::simd::dispatch_avx2!(
        exg_cell_sums_impl,
        (img: RgbView<'_>, cell: usize, gw: usize, out: &mut Vec<i32>, line: &mut Vec<i16>)
    )
}

#[inline(always)]
fn exg_cell_sums_impl(
    img: RgbView<'_>,
    cell: usize,
    gw: usize,
    out: &mut Vec<i32>,
    line: &mut Vec<i16>,
) {
    let gh = img.height() / cell;
    out.clear();
    out.resize(gw * gh, 0);
    let n = gw * cell;
    line.clear();
    line.resize(n, 0);
    // The ExG of a cell's rows is added up per column first (|Σ| <= 510·rows fits an i16 for up to 64
    // rows), then per cell once per cell row.
    let rows_per_pass = (i16::MAX as usize / 510).clamp(1, cell.max(1));
    for gy in 0..gh {
        let dst = &mut out[gy * gw..(gy + 1) * gw];
        let mut dy = 0;
        while dy < cell {
            let pass = rows_per_pass.min(cell - dy);
            line.fill(0);
            for r in dy..dy + pass {
                let row = &img.row(gy * cell + r)[..3 * n];
                for (v, p) in line.iter_mut().zip(row.as_chunks::<3>().0) {
                    *v += 2 * p[1] as i16 - p[0] as i16 - p[2] as i16;
                }
            }
            for (d, q) in dst.iter_mut().zip(line.chunks_exact(cell)) {
                *d += q.iter().map(|&v| v as i32).sum::<i32>();
            }
            dy += pass;
        }
    }
}

/// Sums `f(pixel)` over each `cell × cell` block of `img` into `out` (row-major, `gw` cells across; the right
/// and bottom remainders are ignored).
fn cell_sums(
    img: RgbView<'_>,
    cell: usize,
    gw: usize,
    out: &mut Vec<i32>,
    f: impl Fn(&[u8]) -> i32,
) {
    let gh = img.height() / cell;
    out.clear();
    out.resize(gw * gh, 0);
    for gy in 0..gh {
        for dy in 0..cell {
            let row = img.row(gy * cell + dy);
            for gx in 0..gw {
                let px = &row[gx * cell * 3..(gx + 1) * cell * 3];
                out[gy * gw + gx] += px.chunks_exact(3).map(&f).sum::<i32>();
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::color::exg;
    use proptest::prelude::*;

    proptest! {
        /// The row-wise ExG cell sums (the AVX2 build where the CPU has it, and the baseline build) equal the
        /// per-pixel reference, on odd sizes and padded strides.
        #[test]
        fn exg_cell_sums_equal_the_per_pixel_sums(w in 1usize..70, h in 1usize..30, cell in 1usize..9,
                                                   pad in 0usize..7, seed in 0u64..1000) {
            let stride = 3 * w + pad;
            let data: Vec<u8> = (0..stride * h).map(|i| ((i as u64 * 2_654_435_761 + seed) >> 5) as u8).collect();
            let img = RgbView::new(&data, w, h, stride).unwrap();
            let gw = w / cell;
            let (mut a, mut b, mut c) = (Vec::new(), Vec::new(), Vec::new());
            let mut line = Vec::new();
            cell_sums(img, cell, gw, &mut a, |p| exg(p[0], p[1], p[2]));
            exg_cell_sums(img, cell, gw, &mut b, &mut line);
            exg_cell_sums_impl(img, cell, gw, &mut c, &mut line);
            prop_assert_eq!(&a, &b);
            prop_assert_eq!(&a, &c);
        }
    }

    /// Cells of more than 64 rows add their rows in several passes (an i16 column sum holds 64 rows).
    #[test]
    fn exg_cell_sums_of_tall_cells_equal_the_per_pixel_sums() {
        let (w, h, cell) = (150usize, 141usize, 70usize);
        let data: Vec<u8> = (0..3 * w * h)
            .map(|i| ((i as u64 * 2_654_435_761) >> 7) as u8)
            .collect();
        let img = RgbView::new(&data, w, h, 3 * w).unwrap();
        let (mut a, mut b, mut line) = (Vec::new(), Vec::new(), Vec::new());
        cell_sums(img, cell, w / cell, &mut a, |p| exg(p[0], p[1], p[2]));
        exg_cell_sums(img, cell, w / cell, &mut b, &mut line);
        assert_eq!(a, b);
        // All-green cells: the largest sums, past what one i16 pass could hold.
        let green: Vec<u8> = (0..3 * w * h)
            .map(|i| if i % 3 == 1 { 255 } else { 0 })
            .collect();
        let img = RgbView::new(&green, w, h, 3 * w).unwrap();
        exg_cell_sums(img, cell, w / cell, &mut b, &mut line);
        assert!(b.iter().all(|&v| v == 510 * (cell * cell) as i32));
    }

    /// The lookup-table backprojection agrees with the exact HSV backprojection: the same cells light up.
    #[test]
    fn backprojection_cells_follow_the_exact_backprojection() {
        use crate::histogram::HsHistogram;
        // A reference: red tape pixels (hue ~ 0/179 with some spread, saturated).
        let mut s = 7u64;
        let mut rnd = move || {
            s ^= s << 13;
            s ^= s >> 7;
            s ^= s << 17;
            (s >> 40) as u8
        };
        let (w, h) = (64usize, 48usize);
        let mut px = vec![0u8; w * h * 3];
        for y in 0..h {
            for x in 0..w {
                let o = (y * w + x) * 3;
                let tape = (x / 8) % 2 == 0;
                let c = if tape {
                    [180 + rnd() % 60, rnd() % 40, 20 + rnd() % 30]
                } else {
                    let g = 120 + rnd() % 60;
                    [g, g, g - rnd() % 10]
                };
                px[o..o + 3].copy_from_slice(&c);
            }
        }
        let img = RgbView::packed(&px, w, h).unwrap();
        let mut mask = GrayImage::new(w, h);
        for y in 0..h {
            for x in 0..w {
                mask.data[y * w + x] = if (x / 8) % 2 == 0 { 255 } else { 0 };
            }
        }
        let hist = HsHistogram::from_masked(img, mask.view(), 30, 32).unwrap();
        let mut exact = GrayImage::default();
        hist.backproject(img, &mut exact);
        let mut g = ExgGrid::default();
        assert!(!g.compute_backprojection(img, 8), "no histogram set");
        g.set_histogram(Some(&hist));
        assert!(g.compute_backprojection(img, 8));
        assert_eq!((g.width, g.height), (8, 6));
        for gy in 0..6 {
            for gx in 0..8 {
                let mut acc = 0i32;
                for y in gy * 8..gy * 8 + 8 {
                    for x in gx * 8..gx * 8 + 8 {
                        acc += exact.data[y * w + x] as i32;
                    }
                }
                let want = acc / 64;
                let got = g.data[gy * 8 + gx];
                assert!((got - want).abs() <= 24, "cell {gx},{gy}: {got} vs {want}");
                if gx % 2 == 0 {
                    assert!(got > 64, "tape cell {gx},{gy}: {got}");
                } else {
                    assert_eq!(got, 0, "floor cell {gx},{gy}");
                }
            }
        }
        let t = g
            .evidence(img, 8, Evidence::Histogram, 10, 0.3, 10.0)
            .unwrap();
        assert!(t >= MIN_PROBABILITY);
        g.set_histogram(None);
        assert_eq!(g.evidence(img, 8, Evidence::Histogram, 10, 0.3, 10.0), None);
    }

    proptest! {
        /// The integral-image version of (8.1) on cells equals the definition, box by box.
        #[test]
        fn dark_margin_equals_the_naive_box_mean(
            w in 2usize..40, h in 2usize..30, cell in 1usize..4, k in 1usize..15,
            offset in -5.0f64..5.0, seed in 0u64..1000,
        ) {
            let (pw, ph) = (w * cell, h * cell);
            let mut s = seed | 1;
            let px: Vec<u8> = (0..pw * ph * 3).map(|_| { s ^= s << 13; s ^= s >> 7; s ^= s << 17; (s >> 40) as u8 }).collect();
            let img = RgbView::packed(&px, pw, ph).unwrap();
            let mut g = ExgGrid::default();
            g.compute_dark(img, cell, k, offset);
            let grey = |gx: usize, gy: usize| -> i32 {
                let mut acc = 0i32;
                for y in gy * cell..(gy + 1) * cell {
                    for x in gx * cell..(gx + 1) * cell {
                        let o = (y * pw + x) * 3;
                        acc += px[o] as i32 + px[o + 1] as i32 + px[o + 2] as i32;
                    }
                }
                acc / (3 * cell * cell) as i32
            };
            let r = k.max(1) / 2;
            for gy in 0..h {
                for gx in 0..w {
                    let (mut sum, mut n) = (0i64, 0i64);
                    for y in gy.saturating_sub(r)..(gy + r + 1).min(h) {
                        for x in gx.saturating_sub(r)..(gx + r + 1).min(w) {
                            sum += grey(x, y) as i64;
                            n += 1;
                        }
                    }
                    let want = (sum as f64 / n as f64 - offset - grey(gx, gy) as f64).round() as i32;
                    prop_assert_eq!(g.data[gy * w + gx], want);
                }
            }
        }
    }
}
