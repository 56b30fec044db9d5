//! Hue–saturation histograms and backprojection (thesis 2.5, 5.4).
//!
//! The reference histogram (5.4.1) is built from the pixels a user marks as crop (a click plus flood fill, a
//! mask image, or, with `--auto`, the excess-green pixels); it is normalised so its largest bin is 1.
//! Backprojection (5.4.2) replaces every pixel by the value of its (H, S) bin: a probability-like image that is
//! bright where the colour is crop-like, thresholded afterwards (fixed, Otsu or adaptive).
//!
//! Files are versioned text: a header line `rowpilot-hs-histogram v1`, a line `h_bins s_bins`, then the
//! `h_bins × s_bins` values row by row (hue major).

use crate::color::rgb_to_hsv;
use crate::image::{GrayImage, GrayView, RgbView};
use std::collections::VecDeque;

/// The file header.
pub const HEADER: &str = "rowpilot-hs-histogram v1";

/// Why a histogram cannot be built or read.
#[derive(Clone, Debug, PartialEq, Eq, thiserror::Error)]
pub enum HistError {
    /// Bin counts out of range.
    #[error("bin counts must be 1..=180 (hue) and 1..=256 (saturation), got {0} and {1}")]
    Bins(usize, usize),
    /// No pixel was selected.
    #[error("no pixel selected: the histogram would be empty")]
    Empty,
    /// Image and mask differ in size.
    #[error("mask is {0}x{1} but the image is {2}x{3}")]
    MaskSize(usize, usize, usize, usize),
    /// The text is not a histogram file.
    #[error("line {line}: {reason}")]
    Parse {
        /// 1-based line.
        line: usize,
        /// What is wrong.
        reason: String,
    },
}

/// Entries of [`HsHistogram::rgb_lut`].
pub const RGB_LUT_LEN: usize = 1 << (3 * LUT_BITS);

/// Bits per colour channel of the lookup table.
const LUT_BITS: usize = 6;

/// The [`HsHistogram::rgb_lut`] index of a colour.
#[inline(always)]
pub fn rgb_lut_index(r: u8, g: u8, b: u8) -> usize {
    const S: usize = 8 - LUT_BITS;
    ((r as usize >> S) << (2 * LUT_BITS)) | ((g as usize >> S) << LUT_BITS) | (b as usize >> S)
}

/// A histogram's backprojection as one table read per pixel ([`HsHistogram::rgb_lut`]): the same probability
/// image as [`HsHistogram::backproject`] up to the 5-bit colour quantisation, without the per-pixel HSV.
#[derive(Clone, Debug, PartialEq)]
pub struct HsLut(Vec<u8>);

impl HsLut {
    /// The backprojection (0–255) of one colour.
    #[inline(always)]
    pub fn get(&self, r: u8, g: u8, b: u8) -> u8 {
        self.0[rgb_lut_index(r, g, b)]
    }

    /// `out(x, y) = lut[rgb(x, y)]`, 0–255.
    pub fn backproject(&self, img: RgbView<'_>, out: &mut GrayImage) {
        let w = img.width();
        out.resize(w, img.height());
        for y in 0..img.height() {
            let o = &mut out.data[y * w..(y + 1) * w];
            for (d, p) in o.iter_mut().zip(img.row(y).chunks_exact(3)) {
                *d = self.get(p[0], p[1], p[2]);
            }
        }
    }
}

/// A normalised 2-D hue–saturation histogram.
#[derive(Clone, Debug, PartialEq)]
pub struct HsHistogram {
    h_bins: usize,
    s_bins: usize,
    data: Vec<f32>,
    /// 255 · value(H, S) for every 8-bit (H, S): backprojection is one read per pixel after the HSV.
    table: HsTable,
}

/// The (H, S) → u8 table of a histogram (180 × 256 bytes), derived from its bins.
#[derive(Clone, PartialEq)]
struct HsTable(Vec<u8>);

impl std::fmt::Debug for HsTable {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "HsTable(180 × 256)")
    }
}

impl HsHistogram {
    fn new(h_bins: usize, s_bins: usize, data: Vec<f32>) -> Self {
        let mut hist = HsHistogram {
            h_bins,
            s_bins,
            data,
            table: HsTable(Vec::new()),
        };
        let mut table = Vec::with_capacity(180 * 256 + 3);
        for h in 0..180u32 {
            for s in 0..256u32 {
                table.push((hist.value(h as u8, s as u8) * 255.0).round() as u8);
            }
        }
        // Padding for the 4-byte reads of the AVX2 lookup (`color::hs_lookup_row`).
        table.extend([0; 3]);
        hist.table = HsTable(table);
        hist
    }

    /// Bin counts (hue, saturation).
    pub fn bins(&self) -> (usize, usize) {
        (self.h_bins, self.s_bins)
    }

    /// The value of the bin of an HSV colour.
    #[inline]
    pub fn value(&self, h: u8, s: u8) -> f32 {
        let hb = (h as usize * self.h_bins / 180).min(self.h_bins - 1);
        let sb = (s as usize * self.s_bins / 256).min(self.s_bins - 1);
        self.data[hb * self.s_bins + sb]
    }

    /// Builds the histogram of the pixels of `img` where `mask` is non-zero.
    pub fn from_masked(
        img: RgbView<'_>,
        mask: GrayView<'_>,
        h_bins: usize,
        s_bins: usize,
    ) -> Result<Self, HistError> {
        if !(1..=180).contains(&h_bins) || !(1..=256).contains(&s_bins) {
            return Err(HistError::Bins(h_bins, s_bins));
        }
        if (mask.width(), mask.height()) != (img.width(), img.height()) {
            return Err(HistError::MaskSize(
                mask.width(),
                mask.height(),
                img.width(),
                img.height(),
            ));
        }
        let mut counts = vec![0u64; h_bins * s_bins];
        for y in 0..img.height() {
            let (row, m) = (img.row(y), mask.row(y));
            for (p, &mv) in row.chunks_exact(3).zip(m) {
                if mv != 0 {
                    let [h, s, _] = rgb_to_hsv(p[0], p[1], p[2]);
                    let hb = (h as usize * h_bins / 180).min(h_bins - 1);
                    let sb = (s as usize * s_bins / 256).min(s_bins - 1);
                    counts[hb * s_bins + sb] += 1;
                }
            }
        }
        let max = counts.iter().copied().max().unwrap_or(0);
        if max == 0 {
            return Err(HistError::Empty);
        }
        Ok(HsHistogram::new(
            h_bins,
            s_bins,
            counts.iter().map(|&c| c as f32 / max as f32).collect(),
        ))
    }

    /// Backprojection: `out(x, y) = 255 · value(H, S)`, exact (OpenCV's HSV, then the histogram's (H, S)
    /// table): no division and no float per pixel.
    pub fn backproject(&self, img: RgbView<'_>, out: &mut GrayImage) {
        out.resize(img.width(), img.height());
        for y in 0..img.height() {
            let o = &mut out.data[y * img.width()..(y + 1) * img.width()];
            crate::color::hs_lookup_row(img.row(y), &self.table.0, o);
        }
    }

    /// The histogram as a lookup table on RGB quantised to 6 bits per channel (64³ = 262 144 entries, index
    /// [`rgb_lut_index`]): 255 · value(H, S) of the cell's centre colour. Built once when a histogram is
    /// loaded, it turns backprojection into one table read per pixel (no HSV division in the loop: 0.35 ms
    /// against 2.7 ms exact per 640 × 480 frame). Approximate: the quantisation moves a colour's hue and
    /// saturation by a few units, so a colour near a bin edge can land in the neighbouring bin (on uniformly
    /// random colours and a spiky histogram 20 % of pixels do); row evidence averages cells, so it is what
    /// the detectors use, while [`HsHistogram::backproject`] stays exact.
    pub fn rgb_lut(&self) -> Vec<u8> {
        let mut lut = vec![0u8; RGB_LUT_LEN];
        for (i, v) in lut.iter_mut().enumerate() {
            const S: usize = 8 - LUT_BITS;
            const M: usize = (1 << LUT_BITS) - 1;
            let c = |q: usize| ((q << S) | (1 << (S - 1))) as u8;
            let [h, s, _] = rgb_to_hsv(c(i >> (2 * LUT_BITS)), c((i >> LUT_BITS) & M), c(i & M));
            *v = (self.value(h, s) * 255.0).round() as u8;
        }
        lut
    }

    /// The lookup table of [`HsHistogram::rgb_lut`] as a backprojector.
    pub fn lut(&self) -> HsLut {
        HsLut(self.rgb_lut())
    }

    /// The versioned text form.
    pub fn to_text(&self) -> String {
        let mut s = format!("{HEADER}\n{} {}\n", self.h_bins, self.s_bins);
        for row in self.data.chunks(self.s_bins) {
            let line: Vec<String> = row.iter().map(|v| format!("{v}")).collect();
            s.push_str(&line.join(" "));
            s.push('\n');
        }
        s
    }

    /// Parses the text form.
    pub fn from_text(text: &str) -> Result<Self, HistError> {
        let err = |line: usize, reason: &str| HistError::Parse {
            line,
            reason: reason.into(),
        };
        let mut lines = text.lines();
        match lines.next() {
            Some(h) if h.trim() == HEADER => {}
            Some(h) if h.starts_with("rowpilot-hs-histogram") => {
                return Err(err(
                    1,
                    &format!("unsupported version `{}` (expected `{HEADER}`)", h.trim()),
                ));
            }
            _ => return Err(err(1, &format!("missing header `{HEADER}`"))),
        }
        let dims: Vec<usize> = lines
            .next()
            .ok_or_else(|| err(2, "missing bin counts"))?
            .split_whitespace()
            .map(|t| t.parse().map_err(|_| err(2, "bin counts must be integers")))
            .collect::<Result<_, _>>()?;
        let [h_bins, s_bins] = dims[..] else {
            return Err(err(2, "expected `h_bins s_bins`"));
        };
        if !(1..=180).contains(&h_bins) || !(1..=256).contains(&s_bins) {
            return Err(HistError::Bins(h_bins, s_bins));
        }
        let mut data = Vec::with_capacity(h_bins * s_bins);
        for (i, l) in lines.enumerate().take(h_bins) {
            let row: Vec<f32> = l
                .split_whitespace()
                .map(|t| {
                    t.parse::<f32>()
                        .ok()
                        .filter(|v| v.is_finite() && (0.0..=1.0).contains(v))
                })
                .collect::<Option<_>>()
                .ok_or_else(|| err(i + 3, "values must be numbers in [0, 1]"))?;
            if row.len() != s_bins {
                return Err(err(
                    i + 3,
                    &format!("expected {s_bins} values, got {}", row.len()),
                ));
            }
            data.extend(row);
        }
        if data.len() != h_bins * s_bins {
            return Err(err(h_bins + 3, "missing rows"));
        }
        Ok(HsHistogram::new(h_bins, s_bins, data))
    }
}

/// Flood fill from `seed` over 4-connected pixels whose colour differs from the seed's by at most `tol` per
/// channel (the thesis's click + flood fill, 5.4.1). Sets 255 in `out`; returns the number of pixels filled.
pub fn flood_fill(img: RgbView<'_>, seed: (usize, usize), tol: u8, out: &mut GrayImage) -> usize {
    let (w, h) = (img.width(), img.height());
    if out.width != w || out.height != h {
        *out = GrayImage::new(w, h);
    }
    if seed.0 >= w || seed.1 >= h {
        return 0;
    }
    let s = img.pixel(seed.0, seed.1);
    let near = |p: [u8; 3]| (0..3).all(|c| p[c].abs_diff(s[c]) <= tol);
    let mut q = VecDeque::from([seed]);
    let mut n = 0;
    while let Some((x, y)) = q.pop_front() {
        if out.data[y * w + x] != 0 || !near(img.pixel(x, y)) {
            continue;
        }
        out.data[y * w + x] = 255;
        n += 1;
        if x > 0 {
            q.push_back((x - 1, y));
        }
        if x + 1 < w {
            q.push_back((x + 1, y));
        }
        if y > 0 {
            q.push_back((x, y - 1));
        }
        if y + 1 < h {
            q.push_back((x, y + 1));
        }
    }
    n
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The lookup-table backprojection equals the exact one except where 5-bit quantisation moves a colour
    /// across a bin edge.
    #[test]
    fn lut_backprojection_matches_the_exact_one_almost_everywhere() {
        let mut s = 3u64;
        let mut rnd = move || {
            s ^= s << 13;
            s ^= s >> 7;
            s ^= s << 17;
            (s >> 40) as u8
        };
        let (w, h) = (97, 61);
        let px: Vec<u8> = (0..w * h * 3).map(|_| rnd()).collect();
        let img = RgbView::packed(&px, w, h).unwrap();
        let mask = GrayImage {
            data: (0..w * h)
                .map(|i| if i % 3 == 0 { 255 } else { 0 })
                .collect(),
            width: w,
            height: h,
        };
        let hist = HsHistogram::from_masked(img, mask.view(), 30, 32).unwrap();
        let (mut a, mut b) = (GrayImage::default(), GrayImage::default());
        hist.backproject(img, &mut a);
        hist.lut().backproject(img, &mut b);
        assert_eq!((b.width, b.height), (w, h));
        let differ = a.data.iter().zip(&b.data).filter(|(x, y)| x != y).count();
        let far = a
            .data
            .iter()
            .zip(&b.data)
            .filter(|(x, y)| (**x as i32 - **y as i32).abs() > 64)
            .count();
        // Measured on this worst case (uniformly random colours, a spiky histogram of 2 000 random pixels in
        // 960 bins): 20 % of pixels land in a neighbouring bin, 6 % with a value more than 64 apart.
        assert!(differ * 4 < w * h, "{differ} of {} pixels differ", w * h);
        assert!(
            far * 12 < w * h,
            "{far} of {} pixels differ by more than 64",
            w * h
        );
        let mean: f64 = a
            .data
            .iter()
            .zip(&b.data)
            .map(|(&x, &y)| (x as f64 - y as f64).abs())
            .sum::<f64>()
            / (w * h) as f64;
        assert!(mean < 16.0, "mean difference {mean}");
    }

    fn two_colour(w: usize, h: usize) -> Vec<u8> {
        (0..w * h)
            .flat_map(|i| {
                if i % w < w / 2 {
                    [60u8, 150, 50]
                } else {
                    [130, 110, 90]
                }
            })
            .collect()
    }

    #[test]
    fn backprojection_lights_the_reference_colour() {
        let (w, h) = (20, 10);
        let img = two_colour(w, h);
        let v = RgbView::packed(&img, w, h).unwrap();
        let mut mask = GrayImage::new(w, h);
        assert_eq!(flood_fill(v, (2, 2), 10, &mut mask), w / 2 * h);
        let hist = HsHistogram::from_masked(v, mask.view(), 30, 32).unwrap();
        let mut bp = GrayImage::default();
        hist.backproject(v, &mut bp);
        assert_eq!(bp.get(1, 1), 255);
        assert_eq!(bp.get(15, 5), 0);
    }

    #[test]
    fn save_and_load_round_trip_and_bad_files_are_errors() {
        let (w, h) = (20, 10);
        let img = two_colour(w, h);
        let v = RgbView::packed(&img, w, h).unwrap();
        let mask = GrayImage {
            data: vec![255; w * h],
            width: w,
            height: h,
        };
        let hist = HsHistogram::from_masked(v, mask.view(), 18, 16).unwrap();
        assert_eq!(HsHistogram::from_text(&hist.to_text()).unwrap(), hist);
        assert!(matches!(
            HsHistogram::from_text("nope"),
            Err(HistError::Parse { line: 1, .. })
        ));
        assert!(
            HsHistogram::from_text("rowpilot-hs-histogram v9\n1 1\n0\n")
                .unwrap_err()
                .to_string()
                .contains("v9")
        );
        assert!(HsHistogram::from_text(&format!("{HEADER}\n2 2\n0 1\n0.5\n")).is_err());
        assert!(HsHistogram::from_text(&format!("{HEADER}\n1 2\n0 7\n")).is_err());
        assert!(HsHistogram::from_text(&format!("{HEADER}\n0 2\n")).is_err());
        let empty = GrayImage::new(w, h);
        assert_eq!(
            HsHistogram::from_masked(v, empty.view(), 18, 16),
            Err(HistError::Empty)
        );
        assert_eq!(
            HsHistogram::from_masked(v, empty.view(), 0, 16),
            Err(HistError::Bins(0, 16))
        );
    }
}
