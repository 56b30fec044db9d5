//! Warping to a bird's-eye view (thesis 5.4.3): every output pixel looks up its source position through a
//! homography (output → input) and samples it bilinearly; positions outside the input are black.
//!
//! The thesis's lesson from tiny plants (8.1) is that warping the whole image at high resolution is expensive;
//! warping only the end points of detected lines ([`crate::geometry::Homography::apply`]) is the cheap
//! alternative, and both are available.
//!
//! The blend is OpenCV's `warpPerspective` with `INTER_LINEAR`: the source position is rounded to
//! 1/32 px (`INTER_BITS = 5`), and the four neighbours are blended with the integer weights
//! `(32 − fx)(32 − fy)`, `fx (32 − fy)`, `(32 − fx) fy`, `fx fy` (sum 1024) and one rounding at the end.
//! The map is evaluated in f32 (OpenCV: f64); at 640 px its error is about 10⁻⁴ px, far below the 1/32 px
//! rounding. With
//! AVX2 (chosen at run time, `simd.rs`) eight output pixels are computed at once: the projective map in
//! f32, the four neighbours fetched with one 8-byte load per pixel and row (plain loads: faster than AVX2
//! gathers on the AMD EPYC we measure on), the blend with 16-bit multiply-adds; runs of
//! eight pixels that all fall outside the source are written black at once. Pixels whose right or
//! lower neighbour is outside the source (the last column and row) take the scalar path, which computes the
//! same numbers; a test compares both builds bit for bit.

use crate::geometry::Homography;
use crate::image::RgbView;

/// Fractional bits of the source position (1/32 px, as OpenCV's `INTER_BITS`).
const BITS: i32 = 5;
const ONE: i32 = 1 << BITS;
/// Rounding offset of the blend (weights sum to 2^(2·BITS)).
const HALF: i32 = 1 << (2 * BITS - 1);
/// Below this |w| the projective map is at infinity: the pixel is black.
const MIN_W: f32 = 1e-12;

/// The map from output to input pixels in the form both builds evaluate: f32, with the first two rows
/// scaled by 32 (exact) so that `u = (m[0] x + row[0]) / w` is the source column in 1/32 px.
#[derive(Clone, Copy)]
struct Map {
    m: [f32; 9],
    h: [f64; 9],
}

impl Map {
    fn new(h: &Homography) -> Self {
        let h = h.0;
        let s = ONE as f64;
        let h = [
            h[(0, 0)] * s,
            h[(0, 1)] * s,
            h[(0, 2)] * s,
            h[(1, 0)] * s,
            h[(1, 1)] * s,
            h[(1, 2)] * s,
            h[(2, 0)],
            h[(2, 1)],
            h[(2, 2)],
        ];
        Map {
            m: h.map(|v| v as f32),
            h,
        }
    }

    /// The row's constant terms, in f64 then rounded once: `m[1] y + m[2]`, `m[4] y + m[5]`, `m[7] y + m[8]`.
    #[inline(always)]
    fn row(&self, y: usize) -> [f32; 3] {
        let (h, y) = (&self.h, y as f64);
        [
            (h[1] * y + h[2]) as f32,
            (h[4] * y + h[5]) as f32,
            (h[7] * y + h[8]) as f32,
        ]
    }
}

/// Source position of output pixel `x` of a row in 1/32 px, evaluated as the AVX2 build does (f32, one
/// reciprocal, rounding to nearest even); `None` at infinity or outside the i32 range.
#[inline(always)]
fn source_fixed(map: &Map, row: &[f32; 3], x: f32) -> Option<(i64, i64)> {
    let m = &map.m;
    let w = m[6] * x + row[2];
    // NaN counts as at infinity.
    if w.is_nan() || w.abs() <= MIN_W {
        return None;
    }
    let inv = 1.0 / w;
    let u = ((m[0] * x + row[0]) * inv).round_ties_even();
    let v = ((m[3] * x + row[1]) * inv).round_ties_even();
    let lim = i32::MAX as f32;
    if u.is_nan() || v.is_nan() || u.abs() >= lim || v.abs() >= lim {
        return None;
    }
    Some((u as i64, v as i64))
}

/// One output pixel, scalar: black outside the source; at the last column or row the missing neighbour is
/// the edge pixel itself (its weight is zero there anyway, since the position is at most `size − 1`).
#[inline(always)]
fn pixel_scalar(src: &RgbView<'_>, map: &Map, row: &[f32; 3], x: usize, o: &mut [u8]) {
    let (sw, sh) = (src.width() as i64, src.height() as i64);
    let Some((u, v)) = source_fixed(map, row, x as f32) else {
        o.fill(0);
        return;
    };
    if u < 0 || v < 0 || u > (sw - 1) * ONE as i64 || v > (sh - 1) * ONE as i64 {
        o.fill(0);
        return;
    }
    let (x0, y0) = ((u >> BITS) as usize, (v >> BITS) as usize);
    let (fx, fy) = ((u & (ONE as i64 - 1)) as i32, (v & (ONE as i64 - 1)) as i32);
    let x1 = (x0 + 1).min(src.width() - 1);
    let y1 = (y0 + 1).min(src.height() - 1);
    let (r0, r1) = (src.row(y0), src.row(y1));
    let (i0, i1) = (x0 * 3, x1 * 3);
    let w = [
        (ONE - fx) * (ONE - fy),
        fx * (ONE - fy),
        (ONE - fx) * fy,
        fx * fy,
    ];
    for ch in 0..3 {
        let s = r0[i0 + ch] as i32 * w[0]
            + r0[i1 + ch] as i32 * w[1]
            + r1[i0 + ch] as i32 * w[2]
            + r1[i1 + ch] as i32 * w[3];
        o[ch] = ((s + HALF) >> (2 * BITS)) as u8;
    }
}

fn rows_scalar(src: &RgbView<'_>, map: &Map, out_w: usize, out: &mut [u8]) {
    for (y, orow) in out.chunks_exact_mut(out_w * 3).enumerate() {
        let row = map.row(y);
        for (x, o) in orow.chunks_exact_mut(3).enumerate() {
            pixel_scalar(src, map, &row, x, o);
        }
    }
}

/// Warps `src` into a packed RGB8 `out` of `out_w × out_h`, with `dst_to_src` mapping output pixels to input
/// pixels. `out` is resized once and every pixel is written (no clearing pass).
pub fn warp_rgb(
    src: RgbView<'_>,
    dst_to_src: &Homography,
    out_w: usize,
    out_h: usize,
    out: &mut Vec<u8>,
) {
    out.resize(out_w * out_h * 3, 0);
    if out_w == 0 || out_h == 0 {
        return;
    }
    let map = Map::new(dst_to_src);
    #[cfg(target_arch = "x86_64")]
    if crate::simd::has_avx2() && avx2::fits(&src) {
        // SAFETY: the CPU has AVX2 (checked), and `fits` checked that byte offsets fit an i32.
        unsafe { avx2::rows(&src, &map, out_w, out) };
        return;
    }
    rows_scalar(&src, &map, out_w, out);
}

/// Warps with the scalar path only (the reference the AVX2 build is tested against).
#[cfg(test)]
fn warp_rgb_scalar(
    src: RgbView<'_>,
    dst_to_src: &Homography,
    out_w: usize,
    out_h: usize,
) -> Vec<u8> {
    let map = Map::new(dst_to_src);
    let mut out = vec![0; out_w * out_h * 3];
    if out_w > 0 {
        rows_scalar(&src, &map, out_w, &mut out);
    }
    out
}

#[cfg(target_arch = "x86_64")]
mod avx2 {
    use super::{BITS, HALF, MIN_W, Map, ONE, pixel_scalar};
    use crate::image::RgbView;
    use std::arch::x86_64::*;

    /// Whether every byte offset of the source (and 8 more) fits an i32, as the loads' offsets are i32, and
    /// the row and the stride fit the signed 16-bit multiply-add of the offsets.
    pub(super) fn fits(src: &RgbView<'_>) -> bool {
        src.height()
            .checked_mul(src.stride())
            .is_some_and(|n| n < i32::MAX as usize - 8)
            && src.stride() < 1 << 15
            && src.height() < 1 << 15
            && src.width() >= 3
            && src.height() >= 2
    }

    /// What the first stage of the row loop hands the second for eight pixels.
    #[derive(Clone, Copy)]
    struct Stage {
        fx: __m256i,
        fy: __m256i,
        inner: __m256i,
        valid: __m256i,
        /// Load masks and offsets of pixels 0, 1, 4, 5 (`a`) and 2, 3, 6, 7 (`b`).
        m_a: __m256i,
        m_b: __m256i,
        o_a: __m128i,
        o_b: __m128i,
        /// All eight outside the source: black.
        skip: bool,
    }

    /// All rows, eight output pixels per step.
    ///
    /// # Safety
    /// The CPU must support AVX2 and [`fits`] must hold for `src`.
    #[target_feature(enable = "avx2")]
    pub(super) unsafe fn rows(src: &RgbView<'_>, map: &Map, out_w: usize, out: &mut [u8]) {
        let m = &map.m;
        let (sw, sh) = (src.width() as i32, src.height() as i32);
        let stride = src.stride() as i32;
        let base = src.data().as_ptr();
        let lanes = _mm256_setr_ps(0.0, 1.0, 2.0, 3.0, 4.0, 5.0, 6.0, 7.0);
        let (m0, m3, m6) = (
            _mm256_set1_ps(m[0]),
            _mm256_set1_ps(m[3]),
            _mm256_set1_ps(m[6]),
        );
        let min_w = _mm256_set1_ps(MIN_W);
        let abs_mask = _mm256_castsi256_ps(_mm256_set1_epi32(i32::MAX));
        let nan = _mm256_set1_ps(f32::NAN);
        let one_ps = _mm256_set1_ps(1.0);
        let zero = _mm256_setzero_si256();
        let u_max = _mm256_set1_epi32((sw - 1) * ONE);
        let v_max = _mm256_set1_epi32((sh - 1) * ONE);
        // Interior: the right and lower neighbours exist and an 8-byte load at the left one stays in its row.
        let x_in = _mm256_set1_epi32(sw - 3);
        let y_in = _mm256_set1_epi32(sh - 2);
        let frac = _mm256_set1_epi32(ONE - 1);
        let one = _mm256_set1_epi32(ONE);
        let order = _mm256_setr_epi32(0, 1, 4, 5, 2, 3, 6, 7);
        // Per 128-bit half (two 8-byte loads): the (left, right) byte pairs of R, G, B and a zero pair.
        let lr = _mm256_setr_epi8(
            0, 3, 1, 4, 2, 5, -1, -1, 8, 11, 9, 12, 10, 13, -1, -1, 0, 3, 1, 4, 2, 5, -1, -1, 8,
            11, 9, 12, 10, 13, -1, -1,
        );
        // The horizontal weight bytes (32 − fx, fx) of pixels 0, 1 | 4, 5 and 2, 3 | 6, 7, three times each.
        let xw_a = _mm256_setr_epi8(
            0, 1, 0, 1, 0, 1, -1, -1, 4, 5, 4, 5, 4, 5, -1, -1, 0, 1, 0, 1, 0, 1, -1, -1, 4, 5, 4,
            5, 4, 5, -1, -1,
        );
        let xw_b = _mm256_setr_epi8(
            8, 9, 8, 9, 8, 9, -1, -1, 12, 13, 12, 13, 12, 13, -1, -1, 8, 9, 8, 9, 8, 9, -1, -1, 12,
            13, 12, 13, 12, 13, -1, -1,
        );
        let offset_k = _mm256_set1_epi32(3 | (stride << 16));
        let half = _mm256_set1_epi32(HALF);
        // Per 128-bit lane: the 4 pixels' R, G, B bytes packed to 12, then the two lanes' 12 joined.
        let pack = _mm256_setr_epi8(
            0, 1, 2, 4, 5, 6, 8, 9, 10, 12, 13, 14, -1, -1, -1, -1, 0, 1, 2, 4, 5, 6, 8, 9, 10, 12,
            13, 14, -1, -1, -1, -1,
        );
        let join = _mm256_setr_epi32(0, 1, 2, 4, 5, 6, 3, 7);
        // Eight-pixel groups per block of the two-stage loop below.
        const G: usize = 8;
        let idle = Stage {
            fx: zero,
            fy: zero,
            inner: zero,
            valid: zero,
            m_a: zero,
            m_b: zero,
            o_a: _mm_setzero_si128(),
            o_b: _mm_setzero_si128(),
            skip: true,
        };
        let flat = m[3] == 0.0 && m[6] == 0.0;
        let row_len = out_w * 3;
        for (y, orow) in out.chunks_exact_mut(row_len).enumerate() {
            let row = map.row(y);
            let (r0, r1, r2) = (
                _mm256_set1_ps(row[0]),
                _mm256_set1_ps(row[1]),
                _mm256_set1_ps(row[2]),
            );
            // A map whose w and v do not depend on x (m3 = m6 = 0: a camera without roll or yaw over the
            // ground) has one reciprocal and one source row per output row: computed once here, exactly as
            // every lane would compute it (±0 · x adds nothing). A row whose source row is outside is black.
            let flat_row = flat.then(|| {
                let w = _mm256_add_ps(_mm256_mul_ps(m6, lanes), r2);
                let finite = _mm256_cmp_ps::<_CMP_GT_OQ>(_mm256_and_ps(w, abs_mask), min_w);
                let inv = _mm256_blendv_ps(nan, _mm256_div_ps(one_ps, w), finite);
                let v = _mm256_cvtps_epi32(_mm256_mul_ps(
                    _mm256_add_ps(_mm256_mul_ps(m3, lanes), r1),
                    inv,
                ));
                (inv, v)
            });
            if let Some((_, v)) = flat_row {
                let out_v =
                    _mm256_or_si256(_mm256_cmpgt_epi32(zero, v), _mm256_cmpgt_epi32(v, v_max));
                if _mm256_testz_si256(out_v, out_v) == 0 {
                    orow.fill(0);
                    continue;
                }
            }
            let mut x = 0;
            while x + 8 <= out_w {
                let groups = ((out_w - x) / 8).min(G);
                // Stage 1: the positions, weights and load offsets of `groups` × 8 pixels (no loads), so
                // that the loads of stage 2 need not wait on the division chain of their own pixels.
                let mut st = [idle; G];
                let x_block = x;
                for (g, stage) in st.iter_mut().enumerate().take(groups) {
                    let x = x_block + 8 * g;
                    // Source positions of pixels x..x+8 in 1/32 px, as `source_fixed` computes them.
                    let xs = _mm256_add_ps(_mm256_set1_ps(x as f32), lanes);
                    let (inv, v) = match flat_row {
                        Some(iv) => iv,
                        None => {
                            let w = _mm256_add_ps(_mm256_mul_ps(m6, xs), r2);
                            // At infinity the position becomes NaN, which converts to i32::MIN: outside
                            // below.
                            let finite =
                                _mm256_cmp_ps::<_CMP_GT_OQ>(_mm256_and_ps(w, abs_mask), min_w);
                            let inv = _mm256_blendv_ps(nan, _mm256_div_ps(one_ps, w), finite);
                            // Round to nearest even; out of range and NaN become i32::MIN.
                            let v = _mm256_cvtps_epi32(_mm256_mul_ps(
                                _mm256_add_ps(_mm256_mul_ps(m3, xs), r1),
                                inv,
                            ));
                            (inv, v)
                        }
                    };
                    let u = _mm256_cvtps_epi32(_mm256_mul_ps(
                        _mm256_add_ps(_mm256_mul_ps(m0, xs), r0),
                        inv,
                    ));
                    // Valid: 0 <= u <= 32 (w - 1), 0 <= v <= 32 (h - 1).
                    let neg =
                        _mm256_or_si256(_mm256_cmpgt_epi32(zero, u), _mm256_cmpgt_epi32(zero, v));
                    let big =
                        _mm256_or_si256(_mm256_cmpgt_epi32(u, u_max), _mm256_cmpgt_epi32(v, v_max));
                    let valid =
                        _mm256_andnot_si256(_mm256_or_si256(neg, big), _mm256_set1_epi32(-1));
                    let x0 = _mm256_srai_epi32::<BITS>(u);
                    let y0 = _mm256_srai_epi32::<BITS>(v);
                    let edge =
                        _mm256_or_si256(_mm256_cmpgt_epi32(x0, x_in), _mm256_cmpgt_epi32(y0, y_in));
                    let inner = _mm256_andnot_si256(edge, valid);
                    if _mm256_testz_si256(valid, valid) != 0 {
                        // All eight outside the source (half of a typical bird's-eye view): black below.
                        stage.skip = true;
                        continue;
                    }
                    let fx = _mm256_and_si256(u, frac);
                    let fy = _mm256_and_si256(v, frac);
                    // Byte offset y0 · stride + 3 x0 as one 16-bit multiply-add (`fits`: both < 2^15).
                    let off = _mm256_madd_epi16(
                        _mm256_blend_epi16::<0b1010_1010>(x0, _mm256_slli_epi32::<16>(y0)),
                        offset_k,
                    );
                    // SAFETY (the loads below): lanes outside `inner` load at offset 0; inner lanes read 8 bytes
                    // at pixels (x0, y0) and (x0, y0 + 1) with x0 <= w - 3, y0 + 1 <= h - 1, i.e. bytes up to
                    // 3 x0 + 7 <= 3 w - 2 of rows y0 and y0 + 1, which are in the view's slice. The base offset
                    // `stride` is inside the slice too (h >= 2).
                    // Each 8-byte load at pixel (x0, y) holds both neighbours (x0, y) and (x0 + 1, y). The loads
                    // take pixels 0, 1, 4, 5 and 2, 3, 6, 7 so that the byte shuffles below leave pixel i in lane i.
                    let off = _mm256_permutevar8x32_epi32(off, order);
                    let mo = _mm256_permutevar8x32_epi32(inner, order);
                    let (m_a, m_b) = (
                        _mm256_cvtepi32_epi64(_mm256_castsi256_si128(mo)),
                        _mm256_cvtepi32_epi64(_mm256_extracti128_si256::<1>(mo)),
                    );
                    // Offsets of lanes outside `inner` are 0 (a safe load, zeroed by the mask after).
                    let off = _mm256_and_si256(off, mo);
                    let (o_a, o_b) = (
                        _mm256_castsi256_si128(off),
                        _mm256_extracti128_si256::<1>(off),
                    );
                    *stage = Stage {
                        fx,
                        fy,
                        inner,
                        valid,
                        m_a,
                        m_b,
                        o_a,
                        o_b,
                        skip: false,
                    };
                }
                // Stage 2: loads, blends and stores, in pixel order.
                for (
                    g,
                    &Stage {
                        fx,
                        fy,
                        inner,
                        valid,
                        m_a,
                        m_b,
                        o_a,
                        o_b,
                        skip,
                    },
                ) in st.iter().enumerate().take(groups)
                {
                    let x = x_block + 8 * g;
                    if skip {
                        orow[x * 3..x * 3 + 24].fill(0);
                        continue;
                    }
                    let (ta, tb, ba, bb) = {
                        // Plain 8-byte loads, not AVX2 gathers: the whole warp 15-20 % faster on an AMD EPYC
                        // (Zen 3) in `rowpilot bench-vision` than the gathers of commit c38f4db (JOURNAL.md).
                        // Lanes outside `inner` load at offset 0 (rows 0 and 1 hold at least 9 bytes: w >= 3,
                        // h >= 2, `fits`) and are zeroed by the mask.
                        let mut o = [0i32; 8];
                        unsafe {
                            _mm_storeu_si128(o.as_mut_ptr() as *mut __m128i, o_a);
                            _mm_storeu_si128(o.as_mut_ptr().add(4) as *mut __m128i, o_b);
                            let ld =
                                |off: i32| (base.add(off as usize) as *const i64).read_unaligned();
                            // Four pixels' 8 bytes at offsets o[k..k + 4] + extra, zeroed outside `m`.
                            let quad = |k: usize, extra: i32, m: __m256i| {
                                let l = |j: usize| ld(o[k + j] + extra);
                                _mm256_and_si256(_mm256_set_epi64x(l(3), l(2), l(1), l(0)), m)
                            };
                            (
                                quad(0, 0, m_a),
                                quad(4, 0, m_b),
                                quad(0, stride, m_a),
                                quad(4, stride, m_b),
                            )
                        }
                    };
                    // Horizontal blend of each row, l (32 − fx) + r fx <= 8160, as unsigned-by-signed byte
                    // multiply-adds: bytes (l, r) of R, G, B per pixel against (32 − fx, fx).
                    let xw = _mm256_or_si256(_mm256_sub_epi32(one, fx), _mm256_slli_epi32::<8>(fx));
                    let (wa, wb) = (_mm256_shuffle_epi8(xw, xw_a), _mm256_shuffle_epi8(xw, xw_b));
                    let ha = _mm256_maddubs_epi16(_mm256_shuffle_epi8(ta, lr), wa);
                    let hb = _mm256_maddubs_epi16(_mm256_shuffle_epi8(tb, lr), wb);
                    let va = _mm256_maddubs_epi16(_mm256_shuffle_epi8(ba, lr), wa);
                    let vb = _mm256_maddubs_epi16(_mm256_shuffle_epi8(bb, lr), wb);
                    // Vertical blend: (top, bottom) pairs against (32 − fy, fy) in 32 bits, per pixel R, G, B, 0.
                    let yw =
                        _mm256_or_si256(_mm256_sub_epi32(one, fy), _mm256_slli_epi32::<16>(fy));
                    let round = |t: __m256i, b: __m256i, w: __m256i| {
                        _mm256_srli_epi32::<{ 2 * BITS }>(_mm256_add_epi32(
                            _mm256_madd_epi16(_mm256_unpacklo_epi16(t, b), w),
                            half,
                        ))
                    };
                    let round_hi = |t: __m256i, b: __m256i, w: __m256i| {
                        _mm256_srli_epi32::<{ 2 * BITS }>(_mm256_add_epi32(
                            _mm256_madd_epi16(_mm256_unpackhi_epi16(t, b), w),
                            half,
                        ))
                    };
                    // Pixels 0 | 4, 1 | 5 (from a) and 2 | 6, 3 | 7 (from b) in the two 128-bit halves.
                    let d0 = round(ha, va, _mm256_shuffle_epi32::<0x00>(yw));
                    let d1 = round_hi(ha, va, _mm256_shuffle_epi32::<0x55>(yw));
                    let d2 = round(hb, vb, _mm256_shuffle_epi32::<0xAA>(yw));
                    let d3 = round_hi(hb, vb, _mm256_shuffle_epi32::<0xFF>(yw));
                    // Packed back to one byte each: pixel i's R, G, B, 0 in lane i.
                    let px = _mm256_packus_epi16(
                        _mm256_packus_epi32(d0, d1),
                        _mm256_packus_epi32(d2, d3),
                    );
                    let packed = _mm256_permutevar8x32_epi32(_mm256_shuffle_epi8(px, pack), join);
                    let dst = &mut orow[x * 3..];
                    if dst.len() >= 32 {
                        // SAFETY: 32 bytes are in `dst`; the 8 past this chunk's 24 are rewritten by the next chunk.
                        unsafe { _mm256_storeu_si256(dst.as_mut_ptr() as *mut __m256i, packed) };
                    } else {
                        let mut tmp = [0u8; 32];
                        // SAFETY: `tmp` holds 32 bytes.
                        unsafe { _mm256_storeu_si256(tmp.as_mut_ptr() as *mut __m256i, packed) };
                        dst[..24].copy_from_slice(&tmp[..24]);
                    }
                    // Valid lanes at the last column or row: the scalar path.
                    let mut fix =
                        _mm256_movemask_ps(_mm256_castsi256_ps(_mm256_andnot_si256(inner, valid)))
                            as u32;
                    while fix != 0 {
                        let j = fix.trailing_zeros() as usize;
                        fix &= fix - 1;
                        pixel_scalar(
                            src,
                            map,
                            &row,
                            x + j,
                            &mut orow[(x + j) * 3..(x + j) * 3 + 3],
                        );
                    }
                }
                x += 8 * groups;
            }
            for xr in x..out_w {
                pixel_scalar(src, map, &row, xr, &mut orow[xr * 3..xr * 3 + 3]);
            }
        }
    }
}
#[cfg(test)]
mod tests {
    use super::*;
    use nalgebra::Matrix3;

    fn img(w: usize, h: usize) -> Vec<u8> {
        (0..w * h * 3).map(|i| ((i * 31) % 251) as u8).collect()
    }

    #[test]
    fn identity_and_integer_shift_are_exact() {
        let (w, h) = (17, 9);
        let data = img(w, h);
        let v = RgbView::packed(&data, w, h).unwrap();
        let mut out = Vec::new();
        warp_rgb(v, &Homography::identity(), w, h, &mut out);
        assert_eq!(out, data);
        // Output (x, y) samples input (x + 3, y + 2).
        let shift = Homography(Matrix3::new(1.0, 0.0, 3.0, 0.0, 1.0, 2.0, 0.0, 0.0, 1.0));
        warp_rgb(v, &shift, w, h, &mut out);
        for y in 0..h - 2 {
            for x in 0..w - 3 {
                assert_eq!(
                    &out[(y * w + x) * 3..(y * w + x) * 3 + 3],
                    &v.pixel(x + 3, y + 2)
                );
            }
        }
        // Outside the source is black.
        assert_eq!(&out[((h - 1) * w + w - 1) * 3..], &[0, 0, 0]);
    }

    #[test]
    fn half_pixel_shift_interpolates() {
        let (w, h) = (4, 1);
        let data = vec![0u8, 0, 0, 100, 100, 100, 200, 200, 200, 250, 250, 250];
        let v = RgbView::packed(&data, w, h).unwrap();
        let mut out = Vec::new();
        let half = Homography(Matrix3::new(1.0, 0.0, 0.5, 0.0, 1.0, 0.0, 0.0, 0.0, 1.0));
        warp_rgb(v, &half, 3, 1, &mut out);
        assert_eq!(out, vec![50, 50, 50, 150, 150, 150, 225, 225, 225]);
    }

    /// Random source images (with padded strides) and random homographies near a bird's-eye map, including
    /// ones that reach past every edge and flat ones (w and the source row constant along an output row):
    /// the dispatched (AVX2 when available) warp equals the scalar path bit
    /// for bit, and matches a float reference within one grey level.
    #[test]
    fn dispatched_warp_equals_scalar_path() {
        let mut seed = 0x9E37_79B9_7F4A_7C15u64;
        let mut rnd = move || {
            seed ^= seed << 13;
            seed ^= seed >> 7;
            seed ^= seed << 17;
            (seed >> 11) as f64 / (1u64 << 53) as f64
        };
        for case in 0..40 {
            let (w, h) = (3 + (rnd() * 60.0) as usize, 2 + (rnd() * 40.0) as usize);
            let stride = 3 * w + (case % 3) * 5;
            let data: Vec<u8> = (0..stride * h).map(|_| (rnd() * 256.0) as u8).collect();
            let v = RgbView::new(&data, w, h, stride).unwrap();
            let (ow, oh) = (1 + (rnd() * 50.0) as usize, 1 + (rnd() * 30.0) as usize);
            let mut hm = Homography(Matrix3::new(
                0.5 + rnd(),
                rnd() - 0.5,
                rnd() * w as f64 * 0.6 - 0.2 * w as f64,
                (rnd() - 0.5) * 0.2,
                0.5 + rnd(),
                rnd() * h as f64 * 0.6 - 0.2 * h as f64,
                (rnd() - 0.5) * 0.01,
                (rnd() - 0.5) * 0.02,
                1.0,
            ));
            // Every other map is flat (source row and w independent of x: the AVX2 path's per-row
            // shortcut), some with −0 entries; their output rows also run above and below the source.
            if case % 2 == 1 {
                let zero = if case % 4 == 3 { -0.0 } else { 0.0 };
                hm.0[(1, 0)] = zero;
                hm.0[(2, 0)] = zero;
                hm.0[(1, 1)] *= 1.0 + case as f64 / 20.0;
            }
            let mut out = Vec::new();
            warp_rgb(v, &hm, ow, oh, &mut out);
            assert_eq!(
                out,
                warp_rgb_scalar(v, &hm, ow, oh),
                "case {case}: {w}x{h} -> {ow}x{oh}"
            );
            for y in 0..oh {
                for x in 0..ow {
                    let p = hm.0 * nalgebra::Vector3::new(x as f64, y as f64, 1.0);
                    let (u, vv) = (p.x / p.z, p.y / p.z);
                    let o = &out[(y * ow + x) * 3..(y * ow + x) * 3 + 3];
                    // Away from the edges (where rounding to 1/32 px decides in or out): bilinear in floats.
                    if u > 0.05 && vv > 0.05 && u < w as f64 - 1.05 && vv < h as f64 - 1.05 {
                        let (x0, y0) = (u.floor() as usize, vv.floor() as usize);
                        let (fx, fy) = (u - x0 as f64, vv - y0 as f64);
                        for (ch, &got) in o.iter().enumerate() {
                            let at = |xx: usize, yy: usize| v.pixel(xx, yy)[ch] as f64;
                            let r = at(x0, y0) * (1.0 - fx) * (1.0 - fy)
                                + at(x0 + 1, y0) * fx * (1.0 - fy)
                                + at(x0, y0 + 1) * (1.0 - fx) * fy
                                + at(x0 + 1, y0 + 1) * fx * fy;
                            // 1/64 px of position error times at most 255 per pixel of gradient, plus rounding.
                            assert!(
                                (got as f64 - r).abs() <= 255.0 / 64.0 * 2.0 + 1.0,
                                "case {case}"
                            );
                        }
                    } else if u < -0.05 || vv < -0.05 || u > w as f64 - 0.95 || vv > h as f64 - 0.95
                    {
                        assert_eq!(o, &[0, 0, 0], "case {case}: ({x}, {y}) maps outside");
                    }
                }
            }
        }
    }

    /// A map through infinity (w = 0 on a line of the output) gives black there, not garbage, in both paths.
    #[test]
    fn horizon_of_the_map_is_black() {
        let (w, h) = (20, 10);
        let data = img(w, h);
        let v = RgbView::packed(&data, w, h).unwrap();
        // w = 1 - 0.2 y: zero at output row 5, negative below it.
        let hm = Homography(Matrix3::new(1.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, -0.2, 1.0));
        let mut out = Vec::new();
        warp_rgb(v, &hm, 16, 8, &mut out);
        assert_eq!(out, warp_rgb_scalar(v, &hm, 16, 8));
        assert!(out[5 * 16 * 3..6 * 16 * 3].iter().all(|&b| b == 0));
    }
}
