//! Morphology of two-level images on packed bits (the thesis pipeline closes a *binary* image, 5.4).
//!
//! On an image with only two grey values `lo < hi`, maximum and minimum are OR and AND of the indicator
//! `pixel == hi`, so a rectangle's dilation or erosion can run on rows packed 64 pixels to a word: a
//! horizontal window of k is k shifted ORs (or ANDs) of the row's words, a vertical one k word-wise ORs of
//! whole rows. Pixels outside the image take no part, as in [`crate::morphology`]: they are the operation's
//! neutral element (0 for OR, 1 for AND), and so are the unused bits of each row's last word. The results are
//! the grey-level path's, byte for byte (property test in `morphology.rs`).

use crate::image::{GrayImage, GrayView};

/// Widest window the shift path takes (a shift must stay below 64 bits).
pub(crate) const MAX_K: usize = 64;

/// Reusable packed planes.
#[derive(Clone, Debug, Default)]
pub(crate) struct BitPlanes {
    a: Vec<u64>,
    b: Vec<u64>,
    words: usize,
    w: usize,
    h: usize,
}

/// One operation of a sequence: OR (dilation) or AND (erosion) over a `kw × kh` window.
#[derive(Clone, Copy, Debug)]
pub(crate) struct Pass {
    pub or: bool,
    pub kw: usize,
    pub kh: usize,
}

/// The least and the greatest grey level of `src`.
fn levels(src: GrayView<'_>) -> (u8, u8) {
    let (mut lo, mut hi) = (255u8, 0u8);
    for y in 0..src.height() {
        let row = src.row(y);
        lo = lo.min(row.iter().copied().fold(255, u8::min));
        hi = hi.max(row.iter().copied().fold(0, u8::max));
    }
    (lo, hi)
}

/// Bit i = `px[i] == hi`, and whether some pixel is neither `lo` nor `hi`.
#[inline]
fn mask64(px: &[u8; 64], lo: u8, hi: u8) -> (u64, bool) {
    #[cfg(target_arch = "x86_64")]
    {
        use std::arch::x86_64::*;
        // SAFETY: SSE2 is part of x86-64 (these intrinsics need no other feature); the loads read the 16
        // bytes of each chunk of `px`, unaligned.
        unsafe {
            // 16 pixels per compare and byte mask.
            let (vl, vh) = (_mm_set1_epi8(lo as i8), _mm_set1_epi8(hi as i8));
            let (mut bits, mut either) = (0u64, 0u64);
            for (q, c) in px.chunks_exact(16).enumerate() {
                let v = _mm_loadu_si128(c.as_ptr() as *const __m128i);
                let eh = _mm_cmpeq_epi8(v, vh);
                let el = _mm_cmpeq_epi8(v, vl);
                bits |= (_mm_movemask_epi8(eh) as u32 as u64) << (16 * q);
                either |= (_mm_movemask_epi8(_mm_or_si128(eh, el)) as u32 as u64) << (16 * q);
            }
            (bits, either != u64::MAX)
        }
    }
    #[cfg(not(target_arch = "x86_64"))]
    {
        let (mut bits, mut other) = (0u64, false);
        for (i, &p) in px.iter().enumerate() {
            bits |= ((p == hi) as u64) << i;
            other |= p != hi && p != lo;
        }
        (bits, other)
    }
}

/// Packs one row into `dst` (bit = `pixel == hi`); `false` if a pixel is neither `lo` nor `hi`.
#[inline(always)]
fn pack_row(row: &[u8], lo: u8, hi: u8, dst: &mut [u64]) -> bool {
    for (word, px) in dst.iter_mut().zip(row.chunks(64)) {
        let (bits, other) = if let Ok(px) = <&[u8; 64]>::try_from(px) {
            mask64(px, lo, hi)
        } else {
            let mut t = [lo; 64];
            t[..px.len()].copy_from_slice(px);
            mask64(&t, lo, hi)
        };
        if other {
            return false;
        }
        *word = bits;
    }
    true
}

/// Unpacks one row from pixel `from` on (a multiple of 8), eight pixels per lookup in `table`.
#[inline(always)]
fn unpack_row(bits: &[u64], table: &[u64; 256], row: &mut [u8], from: usize) {
    for (i, chunk) in row[from..].chunks_mut(8).enumerate() {
        let i = i + from / 8;
        let byte = (bits[i / 8] >> (8 * (i % 8))) & 0xFF;
        let n = chunk.len();
        chunk.copy_from_slice(&table[byte as usize].to_le_bytes()[..n]);
    }
}

/// `b` op= the shifts of `a` that make a horizontal window of `k` (anchor `k / 2`), over all but the first
/// and the last word; `b` starts as a copy of `a`.
fn shifts(a: &[u64], b: &mut [u64], k: usize, or: bool) {
    crate::simd::dispatch_avx2!(shifts_impl, (a: &[u64], b: &mut [u64], k: usize, or: bool))
}

#[inline(always)]
fn shifts_impl(a: &[u64], b: &mut [u64], k: usize, or: bool) {
    let (n, r) = (a.len(), k / 2);
    let b = &mut b[1..n - 1];
    // Output bit x takes input bits x − r .. x + k − 1 − r: shifts towards bit 0 pull from the next word,
    // shifts the other way from the previous one.
    for s in 1..=(k - 1 - r) as u32 {
        let (cur, next) = (&a[1..n - 1], &a[2..n]);
        for ((d, &c), &nx) in b.iter_mut().zip(cur).zip(next) {
            let v = (c >> s) | (nx << (64 - s));
            *d = if or { *d | v } else { *d & v };
        }
    }
    for t in 1..=r as u32 {
        let (cur, prev) = (&a[1..n - 1], &a[..n - 2]);
        for ((d, &c), &p) in b.iter_mut().zip(cur).zip(prev) {
            let v = (c << t) | (p >> (64 - t));
            *d = if or { *d | v } else { *d & v };
        }
    }
}

#[cfg(target_arch = "x86_64")]
mod avx2 {
    use std::arch::x86_64::*;

    /// [`super::pack_row`], 32 pixels per compare.
    ///
    /// # Safety
    /// The CPU must support AVX2.
    #[target_feature(enable = "avx2")]
    pub(super) unsafe fn pack_row(row: &[u8], lo: u8, hi: u8, dst: &mut [u64]) -> bool {
        let (vl, vh) = (_mm256_set1_epi8(lo as i8), _mm256_set1_epi8(hi as i8));
        let full = row.len() / 64;
        let mut other = _mm256_setzero_si256();
        for (word, px) in dst[..full].iter_mut().zip(row.chunks_exact(64)) {
            // SAFETY: `px` holds 64 bytes; unaligned loads.
            let (a, b) = unsafe {
                (
                    _mm256_loadu_si256(px.as_ptr() as *const __m256i),
                    _mm256_loadu_si256(px.as_ptr().add(32) as *const __m256i),
                )
            };
            let (ha, hb) = (_mm256_cmpeq_epi8(a, vh), _mm256_cmpeq_epi8(b, vh));
            let (la, lb) = (_mm256_cmpeq_epi8(a, vl), _mm256_cmpeq_epi8(b, vl));
            *word = (_mm256_movemask_epi8(ha) as u32 as u64)
                | ((_mm256_movemask_epi8(hb) as u32 as u64) << 32);
            // Bytes that are neither level stay zero in both masks.
            let either = _mm256_and_si256(_mm256_or_si256(ha, la), _mm256_or_si256(hb, lb));
            other = _mm256_or_si256(other, _mm256_xor_si256(either, _mm256_set1_epi8(-1)));
        }
        _mm256_testz_si256(other, other) != 0
            && super::pack_row(&row[full * 64..], lo, hi, &mut dst[full..])
    }

    /// [`super::unpack_row`], 32 pixels per store.
    ///
    /// # Safety
    /// The CPU must support AVX2.
    #[target_feature(enable = "avx2")]
    pub(super) unsafe fn unpack_row(
        bits: &[u64],
        lo: u8,
        hi: u8,
        table: &[u64; 256],
        row: &mut [u8],
    ) {
        let (vl, vh) = (_mm256_set1_epi8(lo as i8), _mm256_set1_epi8(hi as i8));
        // Byte j of the 32 outputs takes bit j % 8 of byte j / 8 of the 32 bits.
        let spread = _mm256_setr_epi8(
            0, 0, 0, 0, 0, 0, 0, 0, 1, 1, 1, 1, 1, 1, 1, 1, 2, 2, 2, 2, 2, 2, 2, 2, 3, 3, 3, 3, 3,
            3, 3, 3,
        );
        let bit = _mm256_set1_epi64x(0x8040_2010_0804_0201u64 as i64);
        let full = row.len() / 32;
        for (q, px) in row.chunks_exact_mut(32).enumerate() {
            let b = (bits[q / 2] >> (32 * (q % 2))) as u32;
            let v = _mm256_shuffle_epi8(_mm256_set1_epi32(b as i32), spread);
            let set = _mm256_cmpeq_epi8(_mm256_and_si256(v, bit), bit);
            // SAFETY: `px` holds 32 bytes; unaligned store.
            unsafe {
                _mm256_storeu_si256(
                    px.as_mut_ptr() as *mut __m256i,
                    _mm256_blendv_epi8(vl, vh, set),
                )
            };
        }
        super::unpack_row(bits, table, row, full * 32);
    }
}

impl BitPlanes {
    /// Packs `src` (bit = `pixel == hi`); `None` (nothing packed) when it has more than two levels.
    fn pack(&mut self, src: GrayView<'_>) -> Option<(u8, u8)> {
        let (lo, hi) = levels(src);
        let (w, h) = (src.width(), src.height());
        let words = w.div_ceil(64);
        (self.words, self.w, self.h) = (words, w, h);
        self.a.clear();
        self.a.resize(self.len(), 0);
        let avx2 = crate::simd::has_avx2();
        for y in 0..h {
            let (row, dst) = (src.row(y), {
                let at = self.start(y);
                &mut self.a[at..at + words]
            });
            #[cfg(target_arch = "x86_64")]
            let ok = if avx2 {
                // SAFETY: the CPU has AVX2 (checked).
                unsafe { avx2::pack_row(row, lo, hi, dst) }
            } else {
                pack_row(row, lo, hi, dst)
            };
            #[cfg(not(target_arch = "x86_64"))]
            let ok = {
                let _ = avx2;
                pack_row(row, lo, hi, dst)
            };
            if !ok {
                return None;
            }
        }
        Some((lo, hi))
    }

    /// Sets the unused bits of every row's last word to `ones` (the coming operation's neutral element).
    fn pad(&mut self, ones: bool) {
        let used = self.w % 64;
        if used == 0 {
            return;
        }
        let mask = !0u64 << used;
        for y in 0..self.h {
            let at = self.start(y) + self.words - 1;
            let last = &mut self.a[at];
            if ones {
                *last |= mask;
            } else {
                *last &= !mask;
            }
        }
    }

    /// Words from one row's start to the next: the row and one guard word before it.
    #[inline]
    fn stride(&self) -> usize {
        self.words + 1
    }

    /// Index of row `y`'s first word.
    #[inline]
    fn start(&self, y: usize) -> usize {
        1 + y * self.stride()
    }

    /// Length of a plane: h rows, a guard word before each and one after the last.
    fn len(&self) -> usize {
        self.h * self.stride() + 1
    }

    /// Horizontal window `k` (anchor `k / 2`) along every row, `a` → `b`. The guard words between the rows
    /// are set to the neutral element first, so the whole plane is one line of words: a shift of less than
    /// 64 bits carries only the guard into a row's end words.
    fn rows(&mut self, k: usize, or: bool) {
        let neutral = if or { 0 } else { !0u64 };
        for y in 0..=self.h {
            let g = y * self.stride();
            self.a[g] = neutral;
        }
        self.b.clear();
        self.b.extend_from_slice(&self.a);
        shifts(&self.a, &mut self.b, k, or);
        std::mem::swap(&mut self.a, &mut self.b);
    }

    /// Vertical window `k` (anchor `k / 2`) down every column, `a` → `b`.
    fn columns(&mut self, k: usize, or: bool) {
        let (words, h, r) = (self.words, self.h, k / 2);
        self.b.clear();
        self.b.resize(self.a.len(), 0);
        for y in 0..h {
            let (lo, hi) = (y.saturating_sub(r), (y + k - r).min(h));
            let at = self.start(y);
            let first = self.start(lo);
            let dst = &mut self.b[at..at + words];
            dst.copy_from_slice(&self.a[first..first + words]);
            for j in lo + 1..hi {
                let sj = 1 + j * (words + 1);
                let s = &self.a[sj..sj + words];
                if or {
                    dst.iter_mut().zip(s).for_each(|(d, &v)| *d |= v);
                } else {
                    dst.iter_mut().zip(s).for_each(|(d, &v)| *d &= v);
                }
            }
        }
        std::mem::swap(&mut self.a, &mut self.b);
    }

    /// Runs `passes` on `src` if it is two-level and every window is at most [`MAX_K`]; writes `out` and
    /// returns `true`, else leaves `out` alone and returns `false`.
    pub(crate) fn run(&mut self, src: GrayView<'_>, passes: &[Pass], out: &mut GrayImage) -> bool {
        if passes
            .iter()
            .any(|p| p.kw > MAX_K || p.kh > MAX_K || p.kw == 0 || p.kh == 0)
        {
            return false;
        }
        let Some((lo, hi)) = self.pack(src) else {
            return false;
        };
        for p in passes {
            if p.kw > 1 {
                self.pad(!p.or);
                self.rows(p.kw, p.or);
            }
            if p.kh > 1 {
                self.columns(p.kh, p.or);
            }
        }
        let (w, h, words) = (self.w, self.h, self.words);
        out.resize(w, h);
        // Eight pixels per lookup: byte b of a word → the 8 grey levels of its bits.
        let table: [u64; 256] = std::array::from_fn(|b| {
            u64::from_le_bytes(std::array::from_fn(
                |i| if (b >> i) & 1 == 1 { hi } else { lo },
            ))
        });
        let avx2 = crate::simd::has_avx2();
        for y in 0..h {
            let (bits, row) = (
                &self.a[self.start(y)..self.start(y) + words],
                &mut out.data[y * w..(y + 1) * w],
            );
            #[cfg(target_arch = "x86_64")]
            if avx2 {
                // SAFETY: the CPU has AVX2 (checked).
                unsafe { avx2::unpack_row(bits, lo, hi, &table, row) };
                continue;
            }
            let _ = avx2;
            unpack_row(bits, &table, row, 0);
        }
        true
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The AVX2 pack / unpack / shift kernels equal the baseline ones (which CPUs without AVX2 run).
    #[test]
    fn avx2_kernels_equal_the_baseline() {
        let mut seed = 7u64;
        for w in [1usize, 31, 64, 65, 100, 640, 641] {
            let row: Vec<u8> = (0..w)
                .map(|_| {
                    seed = seed.wrapping_mul(6_364_136_223_846_793_005).wrapping_add(1);
                    if seed >> 63 == 1 { 200 } else { 10 }
                })
                .collect();
            let words = w.div_ceil(64);
            let (mut a, mut b) = (vec![0u64; words], vec![0u64; words]);
            assert!(pack_row(&row, 10, 200, &mut a));
            let mut bad = row.clone();
            bad[w / 2] = 11;
            assert!(!pack_row(&bad, 10, 200, &mut b));
            let table: [u64; 256] = std::array::from_fn(|b| {
                u64::from_le_bytes(std::array::from_fn(|i| {
                    if (b >> i) & 1 == 1 { 200 } else { 10 }
                }))
            });
            let mut back = vec![0u8; w];
            unpack_row(&a, &table, &mut back, 0);
            assert_eq!(back, row);
            let line: Vec<u64> = (0..words + 2)
                .map(|i| a[i % words].rotate_left(i as u32))
                .collect();
            for k in [2, 5, 9, 64] {
                for or in [true, false] {
                    let (mut s1, mut s2) = (line.clone(), line.clone());
                    shifts(&line, &mut s1, k, or);
                    shifts_impl(&line, &mut s2, k, or);
                    assert_eq!(s1, s2);
                }
            }
            #[cfg(target_arch = "x86_64")]
            if crate::simd::has_avx2() {
                // SAFETY: the CPU has AVX2 (checked).
                unsafe {
                    assert!(avx2::pack_row(&row, 10, 200, &mut b));
                    assert_eq!(a, b, "pack, w = {w}");
                    assert!(!avx2::pack_row(&bad, 10, 200, &mut b));
                    let mut back2 = vec![0u8; w];
                    avx2::unpack_row(&a, 10, 200, &table, &mut back2);
                    assert_eq!(back2, row, "unpack, w = {w}");
                }
            }
        }
    }
}
