//! Warping to a bird's-eye view (thesis 5.4.3): every output pixel looks up its source position through a
//! homography (output → input) and samples it bilinearly; positions outside the input are black.
//!
//! The thesis's lesson from tiny plants (8.1) is that warping the whole image at high resolution is expensive;
//! warping only the end points of detected lines ([`crate::geometry::Homography::apply`]) is the cheap
//! alternative, and both are available.

use crate::geometry::Homography;
use crate::image::RgbView;

/// Fractional bits of the bilinear weights (255 · 2²² fits an i32).
const BITS: i32 = 11;
const ONE: i32 = 1 << BITS;
const HALF: i32 = 1 << (2 * BITS - 1);

/// Warps `src` into a packed RGB8 `out` of `out_w × out_h`, with `dst_to_src` mapping output pixels to input
/// pixels. One division per pixel (the projective map is evaluated incrementally along each row), integer
/// bilinear interpolation with 11-bit weights.
pub fn warp_rgb(
    src: RgbView<'_>,
    dst_to_src: &Homography,
    out_w: usize,
    out_h: usize,
    out: &mut Vec<u8>,
) {
    out.clear();
    out.resize(out_w * out_h * 3, 0);
    let m = dst_to_src.0;
    let (sw, sh) = (src.width() as f64, src.height() as f64);
    for y in 0..out_h {
        // Incremental evaluation of the projective map along the row.
        let (mut px, mut py, mut pw) = (
            m[(0, 1)] * y as f64 + m[(0, 2)],
            m[(1, 1)] * y as f64 + m[(1, 2)],
            m[(2, 1)] * y as f64 + m[(2, 2)],
        );
        let orow = &mut out[y * out_w * 3..(y + 1) * out_w * 3];
        for o in orow.chunks_exact_mut(3) {
            if pw.abs() > 1e-12 {
                let inv = 1.0 / pw;
                let (u, v) = (px * inv, py * inv);
                if u >= 0.0 && v >= 0.0 && u <= sw - 1.0 && v <= sh - 1.0 {
                    // Fixed-point bilinear: 11-bit weights, one rounding at the end.
                    let (x0, y0) = (u as usize, v as usize);
                    let x1 = (x0 + 1).min(src.width() - 1);
                    let y1 = (y0 + 1).min(src.height() - 1);
                    let fx = ((u - x0 as f64) * ONE as f64) as i32;
                    let fy = ((v - y0 as f64) * ONE as f64) as i32;
                    let (r0, r1) = (src.row(y0), src.row(y1));
                    let (i0, i1) = (x0 * 3, x1 * 3);
                    for ch in 0..3 {
                        let top = r0[i0 + ch] as i32 * (ONE - fx) + r0[i1 + ch] as i32 * fx;
                        let bot = r1[i0 + ch] as i32 * (ONE - fx) + r1[i1 + ch] as i32 * fx;
                        o[ch] = ((top * (ONE - fy) + bot * fy + HALF) >> (2 * BITS)) as u8;
                    }
                }
            }
            px += m[(0, 0)];
            py += m[(1, 0)];
            pw += m[(2, 0)];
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
}
