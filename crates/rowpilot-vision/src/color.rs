//! Colour indices.
//!
//! * HSV with OpenCV's 8-bit ranges (the thesis uses OpenCV, 2.1.3): H in [0, 180) (degrees / 2), S and V in
//!   [0, 255].
//! * Excess green ExG = 2G − R − B in [−510, 510] and ExG − ExR with ExR = 1.4R − G (Woebbecke, Meyer): plants
//!   are green, soil and stones are grey or brown, so both separate them without a reference histogram.

/// Fixed-point shift of the HSV division tables.
const HSV_SHIFT: u32 = 12;

/// round((255 << 12) / v) for v in 1..=255 (0 for 0): S = Δ·255/V as a multiplication.
static SDIV: [i32; 256] = div_table(255 << HSV_SHIFT, 1);
/// round((180 << 12) / (6Δ)) for Δ in 1..=255: H = 30·(…)/Δ as a multiplication.
static HDIV: [i32; 256] = div_table(180 << HSV_SHIFT, 6);

/// round(num / (k·i)) for i in 1..=255 (no ties occur for these numerators), 0 at i = 0.
const fn div_table(num: i32, k: i32) -> [i32; 256] {
    let mut t = [0i32; 256];
    let mut i = 1;
    while i < 256 {
        let d = k * i as i32;
        t[i] = (2 * num + d) / (2 * d);
        i += 1;
    }
    t
}

/// RGB → HSV, OpenCV 8-bit convention (H in [0, 180), S and V in [0, 255]), computed exactly as OpenCV's
/// `cvtColor(…, COLOR_RGB2HSV)` does for 8-bit images: V = max, S = Δ·255/V and H = 30·(…)/Δ through
/// 12-bit reciprocal tables (so the thesis's histograms, made with OpenCV, bin the same pixels), no division
/// per pixel. The hue sector is chosen in the order R, G, B when channels tie.
#[inline]
pub fn rgb_to_hsv(r: u8, g: u8, b: u8) -> [u8; 3] {
    let (r, g, b) = (r as i32, g as i32, b as i32);
    let v = r.max(g).max(b);
    let diff = v - r.min(g).min(b);
    let half = 1 << (HSV_SHIFT - 1);
    let s = (diff * SDIV[v as usize] + half) >> HSV_SHIFT;
    let h = if v == r {
        g - b
    } else if v == g {
        b - r + 2 * diff
    } else {
        r - g + 4 * diff
    };
    let mut h = (h * HDIV[diff as usize] + half) >> HSV_SHIFT;
    if h < 0 {
        h += 180;
    }
    [h as u8, s as u8, v as u8]
}

/// `out[i] = table[H << 8 | S]` of the HSV of pixel i of the packed RGB row `rgb` ([`rgb_to_hsv`]; `table`
/// indexed by (H, S), 180 · 256 bytes, plus 3 bytes of padding for the AVX2 path's 4-byte reads), for as
/// many pixels as `out` holds. With AVX2 (chosen at run time) eight pixels at a time: the same integer
/// arithmetic and the same reciprocal tables, read by gathers, so the same bytes (tested on every colour).
pub(crate) fn hs_lookup_row(rgb: &[u8], table: &[u8], out: &mut [u8]) {
    let n = out.len().min(rgb.len() / 3);
    assert!(
        table.len() >= 180 * 256 + 3,
        "the (H, S) table needs 3 bytes of padding"
    );
    let mut done = 0;
    #[cfg(target_arch = "x86_64")]
    if crate::simd::has_avx2() {
        // SAFETY: the CPU has AVX2 (checked); `table` has the padding the 4-byte gathers read (asserted).
        done = unsafe { avx2::hs_lookup(&rgb[..3 * n], table, &mut out[..n]) };
    }
    for (d, p) in out[done..n].iter_mut().zip(rgb[3 * done..].chunks_exact(3)) {
        let [h, s, _] = rgb_to_hsv(p[0], p[1], p[2]);
        *d = table[(h as usize) << 8 | s as usize];
    }
}

#[cfg(target_arch = "x86_64")]
mod avx2 {
    use super::{HDIV, HSV_SHIFT, SDIV};
    use std::arch::x86_64::*;

    /// The AVX2 part of [`super::hs_lookup_row`]: whole groups of 8 pixels while 32 bytes can be read
    /// (the last group's 24 bytes and 8 more); returns how many pixels it did.
    ///
    /// # Safety
    /// The CPU must support AVX2 and `table` must hold at least 180 · 256 + 3 bytes.
    #[target_feature(enable = "avx2")]
    pub(super) unsafe fn hs_lookup(rgb: &[u8], table: &[u8], out: &mut [u8]) -> usize {
        // Per 128-bit lane (four pixels, 12 bytes): R, G and B bytes into the four 32-bit lanes.
        let pick = |c: i32| {
            // Byte c + 3k of the lane into the low byte of 32-bit lane k, zeros above (-1 selects zero).
            let k = |k: i32| (c + 3 * k) | !0xff;
            _mm256_setr_epi32(k(0), k(1), k(2), k(3), k(0), k(1), k(2), k(3))
        };
        let (pr, pg, pb) = (pick(0), pick(1), pick(2));
        let half = _mm256_set1_epi32(1 << (HSV_SHIFT - 1));
        let c180 = _mm256_set1_epi32(180);
        let low = _mm256_set1_epi32(0xff);
        let mut i = 0;
        while 3 * i + 32 <= rgb.len() && i + 8 <= out.len() {
            // SAFETY: bytes 3i .. 3i + 32 are in `rgb` (loop condition); the gathers index SDIV and HDIV by
            // values in 0..=255 and `table` by H << 8 | S <= 179 · 256 + 255, reading 4 bytes (padding).
            unsafe {
                let p = rgb.as_ptr().add(3 * i);
                let px = _mm256_loadu2_m128i(p.add(12) as *const __m128i, p as *const __m128i);
                let r = _mm256_shuffle_epi8(px, pr);
                let g = _mm256_shuffle_epi8(px, pg);
                let b = _mm256_shuffle_epi8(px, pb);
                let v = _mm256_max_epi32(_mm256_max_epi32(r, g), b);
                let diff = _mm256_sub_epi32(v, _mm256_min_epi32(_mm256_min_epi32(r, g), b));
                let sdiv = _mm256_i32gather_epi32::<4>(SDIV.as_ptr(), v);
                let s = _mm256_srai_epi32::<{ HSV_SHIFT as i32 }>(_mm256_add_epi32(
                    _mm256_mullo_epi32(diff, sdiv),
                    half,
                ));
                // Sector in the order R, G, B when channels tie, as `rgb_to_hsv`.
                let vr = _mm256_cmpeq_epi32(v, r);
                let vg = _mm256_andnot_si256(vr, _mm256_cmpeq_epi32(v, g));
                let d2 = _mm256_add_epi32(diff, diff);
                let hb = _mm256_add_epi32(_mm256_sub_epi32(r, g), _mm256_add_epi32(d2, d2));
                let hg = _mm256_add_epi32(_mm256_sub_epi32(b, r), d2);
                let hr = _mm256_sub_epi32(g, b);
                let num = _mm256_blendv_epi8(_mm256_blendv_epi8(hb, hg, vg), hr, vr);
                let hdiv = _mm256_i32gather_epi32::<4>(HDIV.as_ptr(), diff);
                let h = _mm256_srai_epi32::<{ HSV_SHIFT as i32 }>(_mm256_add_epi32(
                    _mm256_mullo_epi32(num, hdiv),
                    half,
                ));
                let h = _mm256_add_epi32(
                    h,
                    _mm256_and_si256(_mm256_cmpgt_epi32(_mm256_setzero_si256(), h), c180),
                );
                let idx = _mm256_or_si256(_mm256_slli_epi32::<8>(h), s);
                let val = _mm256_and_si256(
                    _mm256_i32gather_epi32::<1>(table.as_ptr() as *const i32, idx),
                    low,
                );
                // Eight 32-bit values to eight bytes.
                let w16 = _mm256_packus_epi32(val, val);
                let w8 = _mm256_packus_epi16(w16, w16);
                let lo = _mm256_castsi256_si128(w8);
                let hi = _mm256_extracti128_si256::<1>(w8);
                let bytes = _mm_unpacklo_epi32(lo, hi);
                _mm_storel_epi64(out.as_mut_ptr().add(i) as *mut __m128i, bytes);
            }
            i += 8;
        }
        i
    }
}

/// Excess green 2G − R − B.
#[inline]
pub fn exg(r: u8, g: u8, b: u8) -> i32 {
    2 * g as i32 - r as i32 - b as i32
}

/// ExG − ExR = (2G − R − B) − (1.4R − G) = 3G − 2.4R − B, scaled by 5 to stay integral: 15G − 12R − 5B.
#[inline]
pub fn exg_minus_exr_x5(r: u8, g: u8, b: u8) -> i32 {
    15 * g as i32 - 12 * r as i32 - 5 * b as i32
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The AVX2 lookup equals the scalar one on every 24-bit colour (rows of 4096 colours, so every lane of
    /// a group of eight is exercised; a table of pseudo-random bytes, so a wrong H or S almost always shows).
    #[test]
    fn dispatched_hs_lookup_equals_the_scalar_loop_on_every_colour() {
        let table: Vec<u8> = (0..180 * 256 + 3)
            .map(|i: usize| (i.wrapping_mul(2_654_435_761) >> 13) as u8)
            .collect();
        let mut rgb = vec![0u8; 3 * 4096];
        let mut out = vec![0u8; 4096];
        for start in (0u32..1 << 24).step_by(4096) {
            for (k, p) in rgb.chunks_exact_mut(3).enumerate() {
                let c = start + k as u32;
                p.copy_from_slice(&[(c >> 16) as u8, (c >> 8) as u8, c as u8]);
            }
            hs_lookup_row(&rgb, &table, &mut out);
            for (k, p) in rgb.chunks_exact(3).enumerate() {
                let [h, s, _] = rgb_to_hsv(p[0], p[1], p[2]);
                assert_eq!(
                    out[k],
                    table[(h as usize) << 8 | s as usize],
                    "colour {:?}",
                    p
                );
            }
        }
        // Odd lengths: the tail (and a row shorter than one group) takes the scalar loop.
        for n in [0, 1, 7, 8, 9, 11, 13] {
            let mut o = vec![0u8; n];
            hs_lookup_row(&rgb[..3 * n], &table, &mut o);
            for (k, p) in rgb[..3 * n].chunks_exact(3).enumerate() {
                let [h, s, _] = rgb_to_hsv(p[0], p[1], p[2]);
                assert_eq!(o[k], table[(h as usize) << 8 | s as usize]);
            }
        }
    }

    #[test]
    fn hsv_matches_opencv_on_primaries() {
        assert_eq!(rgb_to_hsv(255, 0, 0), [0, 255, 255]);
        assert_eq!(rgb_to_hsv(0, 255, 0), [60, 255, 255]);
        assert_eq!(rgb_to_hsv(0, 0, 255), [120, 255, 255]);
        assert_eq!(rgb_to_hsv(0, 0, 0), [0, 0, 0]);
        assert_eq!(rgb_to_hsv(128, 128, 128), [0, 0, 128]);
        assert_eq!(rgb_to_hsv(255, 0, 255)[0], 150);
        // Values cv2.cvtColor(…, COLOR_RGB2HSV) gives (opencv-python 4.x).
        assert_eq!(rgb_to_hsv(60, 140, 50), [57, 164, 140]);
        assert_eq!(rgb_to_hsv(200, 100, 50), [10, 191, 200]);
        assert_eq!(rgb_to_hsv(10, 20, 200), [118, 242, 200]);
        assert_eq!(rgb_to_hsv(255, 254, 0), [30, 255, 255]);
        for r in (0..=255).step_by(17) {
            for g in (0..=255).step_by(17) {
                for b in (0..=255).step_by(17) {
                    let [h, _, v] = rgb_to_hsv(r, g, b);
                    assert!(h < 180);
                    assert_eq!(v, r.max(g).max(b));
                }
            }
        }
    }

    #[test]
    fn exg_separates_green_from_grey() {
        assert!(exg(60, 140, 50) > 100);
        assert_eq!(exg(120, 120, 120), 0);
        assert!(exg_minus_exr_x5(60, 140, 50) > 0);
        assert!(exg_minus_exr_x5(140, 100, 60) < 0);
    }
}
