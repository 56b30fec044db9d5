//! Thresholds (thesis 2.4.1, 8.3).
//!
//! * [`otsu`]: the threshold maximising the between-class variance of a histogram.
//! * [`IntegralImage`]: summed-area table, so a box mean of any size is four look-ups.
//! * [`inverse_adaptive_mean`]: eq. (8.1), for fields where the plants are too small to see: a pixel is set
//!   when it is darker than the mean of a large box around it minus an offset C_o (the thesis's "inverse
//!   adaptive threshold": the dark, moist soil of a freshly drilled row is darker than its surroundings).

use crate::image::{GrayImage, GrayView};

/// Otsu's threshold of a histogram: pixels with value `> t` are foreground. `None` for an empty or one-valued
/// histogram.
pub fn otsu(hist: &[u64]) -> Option<usize> {
    let total: u64 = hist.iter().sum();
    if total == 0 {
        return None;
    }
    let sum_all: f64 = hist
        .iter()
        .enumerate()
        .map(|(i, &c)| i as f64 * c as f64)
        .sum();
    let (mut w0, mut sum0) = (0u64, 0f64);
    let mut best: Option<(f64, usize)> = None;
    for (t, &c) in hist.iter().enumerate() {
        w0 += c;
        sum0 += t as f64 * c as f64;
        let w1 = total - w0;
        if w0 == 0 || w1 == 0 {
            continue;
        }
        let m0 = sum0 / w0 as f64;
        let m1 = (sum_all - sum0) / w1 as f64;
        let between = w0 as f64 * w1 as f64 * (m0 - m1) * (m0 - m1);
        if best.is_none_or(|(b, _)| between > b) {
            best = Some((between, t));
        }
    }
    best.map(|(_, t)| t)
}

/// Sets `out` to 255 where `img > t`, else 0.
pub fn fixed(img: GrayView<'_>, t: u8, out: &mut GrayImage) {
    out.resize(img.width(), img.height());
    for y in 0..img.height() {
        let row = img.row(y);
        let o = &mut out.data[y * img.width()..(y + 1) * img.width()];
        for (d, &s) in o.iter_mut().zip(row) {
            *d = if s > t { 255 } else { 0 };
        }
    }
}

/// The 256-bin histogram of a grey image (four interleaved sub-histograms, so consecutive equal pixels do not
/// wait on each other's increment), for [`otsu`].
pub fn histogram(img: GrayView<'_>) -> [u64; 256] {
    let mut h = [[0u32; 256]; 4];
    for y in 0..img.height() {
        let row = img.row(y);
        let mut q = row.chunks_exact(4);
        for c in &mut q {
            h[0][c[0] as usize] += 1;
            h[1][c[1] as usize] += 1;
            h[2][c[2] as usize] += 1;
            h[3][c[3] as usize] += 1;
        }
        for &v in q.remainder() {
            h[0][v as usize] += 1;
        }
    }
    let mut out = [0u64; 256];
    for (i, o) in out.iter_mut().enumerate() {
        *o = h.iter().map(|s| s[i] as u64).sum();
    }
    out
}

/// A summed-area table with one row and column of zeros in front.
#[derive(Clone, Debug, Default)]
pub struct IntegralImage {
    sums: Vec<u64>,
    width: usize,
    height: usize,
}

impl IntegralImage {
    /// Recomputes the table for `img`, reusing the buffer.
    pub fn compute(&mut self, img: GrayView<'_>) {
        let (w, h) = (img.width(), img.height());
        self.width = w;
        self.height = h;
        self.sums.clear();
        self.sums.resize((w + 1) * (h + 1), 0);
        for y in 0..h {
            let row = img.row(y);
            let mut acc = 0u64;
            for (x, &v) in row.iter().enumerate() {
                acc += v as u64;
                self.sums[(y + 1) * (w + 1) + x + 1] = self.sums[y * (w + 1) + x + 1] + acc;
            }
        }
    }

    /// Sum over the half-open box `[x0, x1) × [y0, y1)` (clamped to the image).
    #[inline]
    pub fn box_sum(&self, x0: usize, y0: usize, x1: usize, y1: usize) -> u64 {
        let x1 = x1.min(self.width);
        let y1 = y1.min(self.height);
        if x0 >= x1 || y0 >= y1 {
            return 0;
        }
        let w = self.width + 1;
        self.sums[y1 * w + x1] + self.sums[y0 * w + x0]
            - self.sums[y0 * w + x1]
            - self.sums[y1 * w + x0]
    }
}

/// Eq. (8.1): `out(x, y) = 255` if `img(x, y) < mean_k(x, y) − c_o`, else 0, with `mean_k` the mean over the
/// `k × k` box centred on the pixel (clipped at the borders). O(1) per pixel for any `k`.
pub fn inverse_adaptive_mean(
    img: GrayView<'_>,
    k: usize,
    c_o: f64,
    ii: &mut IntegralImage,
    out: &mut GrayImage,
) {
    ii.compute(img);
    let (w, h) = (img.width(), img.height());
    out.resize(w, h);
    let r = k / 2;
    for y in 0..h {
        let (y0, y1) = (y.saturating_sub(r), (y + r + 1).min(h));
        let row = img.row(y);
        for (x, &v) in row.iter().enumerate() {
            let (x0, x1) = (x.saturating_sub(r), (x + r + 1).min(w));
            let n = ((x1 - x0) * (y1 - y0)) as f64;
            let mean = ii.box_sum(x0, y0, x1, y1) as f64 / n;
            out.data[y * w + x] = if (v as f64) < mean - c_o { 255 } else { 0 };
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    fn brute_otsu(hist: &[u64]) -> Option<usize> {
        let total: u64 = hist.iter().sum();
        let mut best: Option<(f64, usize)> = None;
        for t in 0..hist.len() {
            let (a, b) = hist.split_at(t + 1);
            let (wa, wb) = (a.iter().sum::<u64>(), b.iter().sum::<u64>());
            if wa == 0 || wb == 0 {
                continue;
            }
            let ma = a
                .iter()
                .enumerate()
                .map(|(i, &c)| i as f64 * c as f64)
                .sum::<f64>()
                / wa as f64;
            let mb = b
                .iter()
                .enumerate()
                .map(|(i, &c)| (i + t + 1) as f64 * c as f64)
                .sum::<f64>()
                / wb as f64;
            // Between-class variance, normalised.
            let v = (wa as f64 / total as f64) * (wb as f64 / total as f64) * (ma - mb).powi(2);
            if best.is_none_or(|(bv, _)| v > bv * (1.0 + 1e-12)) {
                best = Some((v, t));
            }
        }
        best.map(|(_, t)| t)
    }

    proptest! {
        #[test]
        fn histogram_counts_every_pixel(w in 1usize..40, h in 1usize..20, pad in 0usize..5, seed: u64) {
            let stride = w + pad;
            let mut s = seed | 1;
            let data: Vec<u8> = (0..stride * h).map(|_| { s ^= s << 13; s ^= s >> 7; s ^= s << 17; (s >> 50) as u8 }).collect();
            let img = GrayView::new(&data, w, h, stride).unwrap();
            let mut want = [0u64; 256];
            for y in 0..h {
                for &v in &data[y * stride..y * stride + w] {
                    want[v as usize] += 1;
                }
            }
            prop_assert_eq!(histogram(img), want);
        }

        #[test]
        fn otsu_equals_brute_force(hist in proptest::collection::vec(0u64..1000, 2..64)) {
            prop_assert_eq!(otsu(&hist), brute_otsu(&hist));
        }

        #[test]
        fn box_sums_equal_naive(w in 1usize..20, h in 1usize..20, seed in 0u64..1000,
                                x0 in 0usize..20, y0 in 0usize..20, dx in 0usize..20, dy in 0usize..20) {
            let data: Vec<u8> = (0..w * h).map(|i| ((i as u64 * 2654435761 + seed) % 251) as u8).collect();
            let img = GrayView::new(&data, w, h, w).unwrap();
            let mut ii = IntegralImage::default();
            ii.compute(img);
            let (x1, y1) = ((x0 + dx).min(w), (y0 + dy).min(h));
            let mut naive = 0u64;
            for y in y0.min(h)..y1 { for x in x0.min(w)..x1 { naive += data[y * w + x] as u64; } }
            prop_assert_eq!(ii.box_sum(x0, y0, x0 + dx, y0 + dy), naive);
        }
    }

    #[test]
    fn otsu_splits_two_modes() {
        let mut h = vec![0u64; 256];
        h[40] = 100;
        h[200] = 50;
        let t = otsu(&h).unwrap();
        assert!((40..200).contains(&t));
        assert_eq!(otsu(&[0, 0, 0]), None);
        assert_eq!(otsu(&[0, 7, 0]), None);
    }

    #[test]
    fn inverse_adaptive_marks_a_dark_stripe() {
        let (w, h) = (40, 30);
        let mut data = vec![150u8; w * h];
        for y in 0..h {
            for x in 18..22 {
                data[y * w + x] = 100;
            }
        }
        let mut ii = IntegralImage::default();
        let mut out = GrayImage::default();
        inverse_adaptive_mean(
            GrayView::new(&data, w, h, w).unwrap(),
            15,
            10.0,
            &mut ii,
            &mut out,
        );
        for y in 0..h {
            for x in 0..w {
                assert_eq!(out.get(x, y) == 255, (18..22).contains(&x), "({x},{y})");
            }
        }
    }
}
