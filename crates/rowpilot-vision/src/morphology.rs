//! Morphology with rectangular structuring elements (thesis 2.4.4), O(1) per pixel for any size.
//!
//! A rectangle is separable: a `kw × kh` dilation is a horizontal running maximum of width `kw` followed by a
//! vertical one of height `kh`. Each running maximum uses the van Herk / Gil–Werman scheme: split the (padded)
//! line into blocks of length k, take prefix maxima from the left and suffix maxima from the right inside each
//! block; the maximum of any window of length k is then `max(suffix[i], prefix[i + k − 1])`: three comparisons
//! per pixel whatever k is. Erosion is the same with minima. The anchor is the centre (`k / 2`), as in OpenCV;
//! pixels outside the image do not take part (they act as the neutral element).
//!
//! For the small elements the thesis uses (k ≤ 32) a window is instead covered by two overlapping power-of-two
//! windows, built by doubling: `M₂ₚ[i] = op(Mₚ[i], Mₚ[i + p])`, and op over k = `op(Mₚ[i], Mₚ[i + k − p])` with
//! p the largest power of two ≤ k (max and min are idempotent, so the overlap does no harm). That is
//! ⌈log₂ k⌉ + 1 passes of `out[i] = op(a[i], b[i])` over whole rows, which the compiler turns into SIMD, instead
//! of van Herk's sequential prefix scans: for 5 × 5 about 10× faster.
//!
//! Windows of at most 8 are cheaper still taken directly (k − 1 whole-row operations per pixel, read straight
//! from the source, no padding).
//!
//! Images with only two grey levels (the thresholded images the thesis closes) take a faster path still:
//! packed 64 pixels to a word, where max and min are OR and AND (`bitmorph.rs`); same results.
//!
//! Closing (dilate, then erode) fills the gaps between the leaves of one plant, which is what the thesis uses it
//! for before the Hough transform (5.4).

use crate::bitmorph::{BitPlanes, Pass};
use crate::image::{GrayImage, GrayView};

/// Reusable line buffers.
#[derive(Clone, Debug, Default)]
pub struct Morphology {
    pad: Vec<u8>,
    pre: Vec<u8>,
    suf: Vec<u8>,
    line: Vec<u8>,
    tmp: GrayImage,
    tmp2: GrayImage,
    bits: BitPlanes,
}

#[derive(Clone, Copy, Debug)]
enum Op {
    Max,
    Min,
}

/// Windows up to this size use doubling (see the module docs), larger ones van Herk / Gil–Werman.
const DOUBLING_MAX_K: usize = 32;

/// Windows up to this size are taken directly: k − 1 whole-row `op`s per pixel straight from the source, no
/// padding and no intermediate buffers (for the thesis's 5 × 5 closing, 4 + 4 vector operations per pixel).
const DIRECT_MAX_K: usize = 8;

/// `acc[i] = op(acc[i], b[i])` over the common length, vectorised.
#[inline(always)]
fn accumulate(op: Op, acc: &mut [u8], b: &[u8]) {
    match op {
        Op::Max => acc.iter_mut().zip(b).for_each(|(a, &x)| *a = (*a).max(x)),
        Op::Min => acc.iter_mut().zip(b).for_each(|(a, &x)| *a = (*a).min(x)),
    }
}

/// Running op of window `k` ≤ [`DIRECT_MAX_K`] (anchor `k / 2`) along every row of the `w`-wide image
/// `src` into `dst`.
fn rows_direct(src: GrayView<'_>, k: usize, op: Op, dst: &mut [u8]) {
    crate::simd::dispatch_avx2!(rows_direct_impl, (src: GrayView<'_>, k: usize, op: Op, dst: &mut [u8]))
}

#[inline(always)]
fn rows_direct_impl(src: GrayView<'_>, k: usize, op: Op, dst: &mut [u8]) {
    let w = src.width();
    for y in 0..src.height() {
        row_direct(src.row(y), k, op, &mut dst[y * w..(y + 1) * w]);
    }
}

/// Output row y = op over the rows y − r .. y − r + k of `src` that are inside the image (`w` wide).
fn columns_direct(src: &[u8], w: usize, k: usize, op: Op, dst: &mut [u8]) {
    crate::simd::dispatch_avx2!(columns_direct_impl, (src: &[u8], w: usize, k: usize, op: Op, dst: &mut [u8]))
}

#[inline(always)]
fn columns_direct_impl(src: &[u8], w: usize, k: usize, op: Op, dst: &mut [u8]) {
    let h = src.len() / w.max(1);
    let r = k / 2;
    for y in 0..h {
        let lo = y.saturating_sub(r);
        let hi = (y + k - r).min(h);
        let d = &mut dst[y * w..(y + 1) * w];
        // 32 columns at a time in registers: hi − lo loads, one store.
        let rows = &src[lo * w..hi * w];
        let x = chunks(op, rows, w, hi - lo, d, w);
        d[x..].copy_from_slice(&src[lo * w + x..lo * w + w]);
        for j in lo + 1..hi {
            accumulate(op, &mut d[x..], &src[j * w + x..j * w + w]);
        }
    }
}

/// `dst[i] = op(src[i], src[i + stride], …, src[i + (k − 1)·stride])` for whole 32-byte chunks of i < n
/// (a row's window: stride 1; a column's: the row length); returns where the chunks stop.
#[inline(always)]
fn chunks(op: Op, src: &[u8], stride: usize, k: usize, dst: &mut [u8], n: usize) -> usize {
    match k {
        0 | 1 => 0,
        2 => chunks_k::<2>(op, src, stride, dst, n),
        3 => chunks_k::<3>(op, src, stride, dst, n),
        4 => chunks_k::<4>(op, src, stride, dst, n),
        5 => chunks_k::<5>(op, src, stride, dst, n),
        6 => chunks_k::<6>(op, src, stride, dst, n),
        7 => chunks_k::<7>(op, src, stride, dst, n),
        _ => chunks_k::<8>(op, src, stride, dst, n),
    }
}

/// [`chunks`] for a window of `K` known at compile time (the loads stay in registers, no loop over j).
#[inline(always)]
fn chunks_k<const K: usize>(op: Op, src: &[u8], stride: usize, dst: &mut [u8], n: usize) -> usize {
    let mut i = 0;
    while i + LANES <= n {
        let mut m: [u8; LANES] = src[i..i + LANES].try_into().expect("32 bytes");
        for j in 1..K {
            let o = i + j * stride;
            let s: &[u8; LANES] = src[o..o + LANES].try_into().expect("32 bytes");
            fold(op, &mut m, s);
        }
        dst[i..i + LANES].copy_from_slice(&m);
        i += LANES;
    }
    i
}

/// Bytes per register-blocked chunk (one AVX2 register).
const LANES: usize = 32;

/// `m[i] = op(m[i], s[i])` on one chunk.
#[inline(always)]
fn fold(op: Op, m: &mut [u8; LANES], s: &[u8; LANES]) {
    match op {
        Op::Max => m.iter_mut().zip(s).for_each(|(a, &b)| *a = (*a).max(b)),
        Op::Min => m.iter_mut().zip(s).for_each(|(a, &b)| *a = (*a).min(b)),
    }
}

/// Running op of window `k` ≤ [`DIRECT_MAX_K`] (anchor `k / 2`) along one row, straight from `src`.
#[inline(always)]
fn row_direct(src: &[u8], k: usize, op: Op, dst: &mut [u8]) {
    let w = src.len();
    let r = k / 2;
    // Interior outputs i in [r, w − (k − 1 − r)): every shift j of the window is a whole slice.
    if w >= k {
        let n = w - k + 1;
        let inner = &mut dst[r..r + n];
        // 32 outputs at a time in registers: k shifted loads, one store.
        let i = chunks(op, src, 1, k, inner, n);
        inner[i..].copy_from_slice(&src[i..n]);
        for j in 1..k {
            accumulate(op, &mut inner[i..], &src[i + j..j + n]);
        }
    }
    // The borders, where the window leaves the row (outside pixels are neutral).
    let interior = if w >= k { r..w - (k - 1 - r) } else { 0..0 };
    for i in (0..w).filter(|i| !interior.contains(i)) {
        let lo = i.saturating_sub(r);
        let hi = (i + k - r).min(w);
        dst[i] = src[lo..hi]
            .iter()
            .copied()
            .fold(op.neutral(), |a, b| op.apply(a, b));
    }
}

/// `out[i] = op(a[i], b[i])` over the common length, written so that it vectorises.
#[inline]
fn combine(op: Op, a: &[u8], b: &[u8], out: &mut [u8]) {
    match op {
        Op::Max => {
            for ((o, &x), &y) in out.iter_mut().zip(a).zip(b) {
                *o = x.max(y);
            }
        }
        Op::Min => {
            for ((o, &x), &y) in out.iter_mut().zip(a).zip(b) {
                *o = x.min(y);
            }
        }
    }
}

impl Op {
    #[inline]
    fn apply(self, a: u8, b: u8) -> u8 {
        match self {
            Op::Max => a.max(b),
            Op::Min => a.min(b),
        }
    }
    fn neutral(self) -> u8 {
        match self {
            Op::Max => 0,
            Op::Min => 255,
        }
    }
}

impl Morphology {
    /// Running max/min of window `k` (anchor `k / 2`) over `src` into `dst` (same length).
    fn run_line(&mut self, src: &[u8], k: usize, op: Op, dst: &mut [u8]) {
        let n = src.len();
        if k <= 1 {
            dst.copy_from_slice(src);
            return;
        }
        let r = k / 2;
        let len = n + k - 1;
        self.pad.clear();
        self.pad.resize(len, op.neutral());
        self.pad[r..r + n].copy_from_slice(src);
        self.pre.resize(len, 0);
        self.suf.resize(len, 0);
        for start in (0..len).step_by(k) {
            let end = (start + k).min(len);
            self.pre[start] = self.pad[start];
            for i in start + 1..end {
                self.pre[i] = op.apply(self.pre[i - 1], self.pad[i]);
            }
            self.suf[end - 1] = self.pad[end - 1];
            for i in (start..end - 1).rev() {
                self.suf[i] = op.apply(self.suf[i + 1], self.pad[i]);
            }
        }
        for (i, d) in dst.iter_mut().enumerate() {
            *d = op.apply(self.suf[i], self.pre[i + k - 1]);
        }
    }

    /// Running max/min of height `k` down every column at once: van Herk / Gil–Werman on whole rows, so the
    /// inner loops run along contiguous memory.
    fn run_columns(&mut self, src: &GrayImage, k: usize, op: Op, out: &mut GrayImage) {
        let (w, h) = (src.width, src.height);
        if k <= 1 {
            out.data.copy_from_slice(&src.data);
            return;
        }
        let r = k / 2;
        let len = h + k - 1;
        let row = |j: usize| -> Option<&[u8]> {
            (j >= r && j - r < h).then(|| &src.data[(j - r) * w..(j - r + 1) * w])
        };
        self.pre.clear();
        self.pre.resize(len * w, op.neutral());
        self.suf.clear();
        self.suf.resize(len * w, op.neutral());
        for j in 0..len {
            let (done, cur) = self.pre.split_at_mut(j * w);
            let cur = &mut cur[..w];
            match row(j) {
                Some(s) => cur.copy_from_slice(s),
                None => cur.fill(op.neutral()),
            }
            if j % k != 0 {
                let prev = &done[(j - 1) * w..];
                for (c, &p) in cur.iter_mut().zip(prev) {
                    *c = op.apply(*c, p);
                }
            }
        }
        for j in (0..len).rev() {
            let (cur, after) = self.suf.split_at_mut((j + 1) * w);
            let cur = &mut cur[j * w..];
            match row(j) {
                Some(s) => cur.copy_from_slice(s),
                None => cur.fill(op.neutral()),
            }
            if j + 1 != len && (j + 1) % k != 0 {
                for (c, &n) in cur.iter_mut().zip(&after[..w]) {
                    *c = op.apply(*c, n);
                }
            }
        }
        for y in 0..h {
            let (s, p) = (
                &self.suf[y * w..(y + 1) * w],
                &self.pre[(y + k - 1) * w..(y + k) * w],
            );
            for ((o, &a), &b) in out.data[y * w..(y + 1) * w].iter_mut().zip(s).zip(p) {
                *o = op.apply(a, b);
            }
        }
    }

    /// Running op of window `k` over `items` items of `lane` bytes each (a row: lane 1; an image's columns:
    /// items = rows, lane = width) by doubling; `src` holds `items` items, the result goes to `dst`.
    fn run_doubling(&mut self, src: &[u8], lane: usize, k: usize, op: Op, dst: &mut [u8]) {
        let items = src.len() / lane;
        let r = k / 2;
        let len = items + k - 1;
        // pad: neutral r items before, k − 1 − r after.
        self.pad.clear();
        self.pad.resize(len * lane, op.neutral());
        self.pad[r * lane..(r + items) * lane].copy_from_slice(src);
        let mut p = 1;
        self.pre.clear();
        self.pre.resize(len * lane, op.neutral());
        while 2 * p <= k {
            // pre[i] = op(pad[i], pad[i + p]) for the items that have a partner; pad ← pre.
            let n = (len - p) * lane;
            combine(
                op,
                &self.pad[..n],
                &self.pad[p * lane..p * lane + n],
                &mut self.pre[..n],
            );
            std::mem::swap(&mut self.pad, &mut self.pre);
            p *= 2;
        }
        // pad[i] = op over items i .. i + p − 1; the window of k starting at i is op(pad[i], pad[i + k − p]).
        let n = items * lane;
        let off = (k - p) * lane;
        combine(op, &self.pad[..n], &self.pad[off..off + n], &mut dst[..n]);
    }

    /// The horizontal pass of every row at once by doubling: the rows, each padded to `w + k − 1` with the
    /// neutral element, laid end to end form one line; a window that starts at a row's valid output stays in
    /// that row's padded stretch, so one pass per doubling level covers the whole image.
    fn rows_doubling(&mut self, src: GrayView<'_>, k: usize, op: Op, dst: &mut [u8]) {
        let (w, h) = (src.width(), src.height());
        let (r, pw) = (k / 2, w + k - 1);
        self.pad.clear();
        self.pad.resize(pw * h + k, op.neutral());
        for y in 0..h {
            self.pad[y * pw + r..y * pw + r + w].copy_from_slice(src.row(y));
        }
        self.pre.clear();
        self.pre.resize(self.pad.len(), op.neutral());
        let len = self.pad.len();
        let mut p = 1;
        while 2 * p <= k {
            let n = len - p;
            combine(op, &self.pad[..n], &self.pad[p..p + n], &mut self.pre[..n]);
            std::mem::swap(&mut self.pad, &mut self.pre);
            p *= 2;
        }
        let off = k - p;
        for y in 0..h {
            let s = y * pw;
            combine(
                op,
                &self.pad[s..s + w],
                &self.pad[s + off..s + off + w],
                &mut dst[y * w..(y + 1) * w],
            );
        }
    }

    fn separable(&mut self, src: GrayView<'_>, kw: usize, kh: usize, op: Op, out: &mut GrayImage) {
        let (w, h) = (src.width(), src.height());
        if w == 0 || h == 0 {
            out.resize(w, h);
            return;
        }
        let mut tmp = std::mem::take(&mut self.tmp);
        tmp.resize(w, h);
        if kw > 1 && kw <= DIRECT_MAX_K {
            rows_direct(src, kw, op, &mut tmp.data);
        } else if kw > 1 && kw <= DOUBLING_MAX_K {
            self.rows_doubling(src, kw, op, &mut tmp.data);
        } else {
            let mut line = std::mem::take(&mut self.line);
            for y in 0..h {
                let (row, dst) = (src.row(y), &mut tmp.data[y * w..(y + 1) * w]);
                if kw <= 1 {
                    dst.copy_from_slice(row);
                } else {
                    line.resize(w, 0);
                    self.run_line(row, kw, op, &mut line);
                    dst.copy_from_slice(&line);
                }
            }
            self.line = line;
        }
        out.resize(w, h);
        if kh > 1 && kh <= DIRECT_MAX_K {
            columns_direct(&tmp.data, w, kh, op, &mut out.data);
        } else if kh > 1 && kh <= DOUBLING_MAX_K {
            self.run_doubling(&tmp.data, w, kh, op, &mut out.data);
        } else {
            self.run_columns(&tmp, kh, op, out);
        }
        self.tmp = tmp;
    }

    /// Dilation (maximum over a `kw × kh` rectangle). Two-level images go through packed bits
    /// (`bitmorph.rs`), others through the grey-level path; the results are the same.
    pub fn dilate(&mut self, src: GrayView<'_>, kw: usize, kh: usize, out: &mut GrayImage) {
        if !self.bits.run(src, &[Pass { or: true, kw, kh }], out) {
            self.separable(src, kw, kh, Op::Max, out);
        }
    }

    /// Erosion (minimum over a `kw × kh` rectangle).
    pub fn erode(&mut self, src: GrayView<'_>, kw: usize, kh: usize, out: &mut GrayImage) {
        if !self.bits.run(src, &[Pass { or: false, kw, kh }], out) {
            self.separable(src, kw, kh, Op::Min, out);
        }
    }

    /// Closing: dilation, then erosion.
    pub fn close(&mut self, src: GrayView<'_>, kw: usize, kh: usize, out: &mut GrayImage) {
        let passes = [Pass { or: true, kw, kh }, Pass { or: false, kw, kh }];
        if self.bits.run(src, &passes, out) {
            return;
        }
        let mut t = std::mem::take(&mut self.tmp2);
        self.dilate(src, kw, kh, &mut t);
        self.erode(t.view(), kw, kh, out);
        self.tmp2 = t;
    }

    /// Opening: erosion, then dilation.
    pub fn open(&mut self, src: GrayView<'_>, kw: usize, kh: usize, out: &mut GrayImage) {
        let passes = [Pass { or: false, kw, kh }, Pass { or: true, kw, kh }];
        if self.bits.run(src, &passes, out) {
            return;
        }
        let mut t = std::mem::take(&mut self.tmp2);
        self.erode(src, kw, kh, &mut t);
        self.dilate(t.view(), kw, kh, out);
        self.tmp2 = t;
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    /// The AVX2 build of the direct kernels (what `rows_direct` / `columns_direct` run on this CPU if it has
    /// AVX2) equals the baseline build, byte for byte.
    #[test]
    fn dispatched_kernels_equal_the_baseline_build() {
        let (w, h) = (157usize, 23usize);
        let data: Vec<u8> = (0..w * h)
            .map(|i| ((i * 2_654_435_761) >> 7) as u8)
            .collect();
        let v = GrayView::new(&data, w, h, w).unwrap();
        for k in 2..=DIRECT_MAX_K {
            for op in [Op::Max, Op::Min] {
                let (mut a, mut b) = (vec![0u8; w * h], vec![0u8; w * h]);
                rows_direct(v, k, op, &mut a);
                rows_direct_impl(v, k, op, &mut b);
                assert_eq!(a, b, "rows, k = {k}, {op:?}");
                columns_direct(&data, w, k, op, &mut a);
                columns_direct_impl(&data, w, k, op, &mut b);
                assert_eq!(a, b, "columns, k = {k}, {op:?}");
            }
        }
    }

    fn naive(data: &[u8], w: usize, h: usize, kw: usize, kh: usize, max: bool) -> Vec<u8> {
        let (rx, ry) = (kw / 2, kh / 2);
        let mut out = vec![0u8; w * h];
        for y in 0..h {
            for x in 0..w {
                let mut acc = if max { 0u8 } else { 255u8 };
                for yy in y.saturating_sub(ry)..(y + kh - ry).min(h) {
                    for xx in x.saturating_sub(rx)..(x + kw - rx).min(w) {
                        let v = data[yy * w + xx];
                        acc = if max { acc.max(v) } else { acc.min(v) };
                    }
                }
                out[y * w + x] = acc;
            }
        }
        out
    }

    proptest! {
        #[test]
        fn equals_the_naive_reference(w in 1usize..80, h in 1usize..40, kw in 1usize..40, kh in 1usize..40,
                                      seed in 0u64..10_000) {
            let data: Vec<u8> = (0..w * h).map(|i| ((i as u64 * 2_654_435_761 + seed * 97) % 256) as u8).collect();
            let v = GrayView::new(&data, w, h, w).unwrap();
            let mut m = Morphology::default();
            let mut out = GrayImage::default();
            m.dilate(v, kw, kh, &mut out);
            prop_assert_eq!(&out.data, &naive(&data, w, h, kw, kh, true));
            m.erode(v, kw, kh, &mut out);
            prop_assert_eq!(&out.data, &naive(&data, w, h, kw, kh, false));
            let d = naive(&data, w, h, kw, kh, true);
            m.close(v, kw, kh, &mut out);
            prop_assert_eq!(&out.data, &naive(&d, w, h, kw, kh, false));
            let e = naive(&data, w, h, kw, kh, false);
            m.open(v, kw, kh, &mut out);
            prop_assert_eq!(&out.data, &naive(&e, w, h, kw, kh, true));
        }
    }

    proptest! {
        /// Two-level images (the packed-bit path, several words per row, windows past 64 falling back),
        /// from a strided view: equal to the naive reference too.
        #[test]
        fn two_level_images_equal_the_naive_reference(w in 1usize..200, h in 1usize..30, kw in 1usize..70,
                                                       kh in 1usize..12, lo in 0u8..=255, hi in 0u8..=255,
                                                       density in 0u64..100, seed in 0u64..10_000) {
            let (lo, hi) = (lo.min(hi), lo.max(hi));
            let stride = w + 3;
            let data: Vec<u8> = (0..stride * h)
                .map(|i| if (i as u64 * 2_654_435_761 + seed * 97) % 100 < density { hi } else { lo })
                .collect();
            let v = GrayView::new(&data, w, h, stride).unwrap();
            let packed: Vec<u8> = (0..h).flat_map(|y| data[y * stride..y * stride + w].to_vec()).collect();
            let mut m = Morphology::default();
            let mut out = GrayImage::default();
            let d = naive(&packed, w, h, kw, kh, true);
            let e = naive(&packed, w, h, kw, kh, false);
            m.dilate(v, kw, kh, &mut out);
            prop_assert_eq!(&out.data, &d);
            m.erode(v, kw, kh, &mut out);
            prop_assert_eq!(&out.data, &e);
            m.close(v, kw, kh, &mut out);
            prop_assert_eq!(&out.data, &naive(&d, w, h, kw, kh, false));
            m.open(v, kw, kh, &mut out);
            prop_assert_eq!(&out.data, &naive(&e, w, h, kw, kh, true));
        }
    }

    #[test]
    fn closing_fills_a_gap() {
        let (w, h) = (20, 5);
        let mut data = vec![0u8; w * h];
        for x in (6..10).chain(12..16) {
            data[2 * w + x] = 255;
        }
        let mut m = Morphology::default();
        let mut out = GrayImage::default();
        m.close(GrayView::new(&data, w, h, w).unwrap(), 5, 1, &mut out);
        assert!((6..16).all(|x| out.get(x, 2) == 255));
        assert_eq!(out.get(19, 2), 0);
        assert_eq!(out.get(0, 2), 0);
    }
}
