//! Camera pixel formats → packed RGB8 (thesis 4.7: the camera delivers frames the vision node reads as RGB).
//!
//! USB (UVC) cameras deliver **YUYV** 4:2:2 (`Y0 U Y1 V` per two pixels) or MJPEG (decoded at the node's
//! edge, not here); raw video files (YUV4MPEG2) deliver planar 4:2:0, 4:2:2 or 4:4:4. Both are Y′CbCr with
//! the ITU-R BT.601 matrix, which is what UVC specifies for YUYV and what JPEG uses:
//!
//! * **limited range** (Y′ in [16, 235], Cb/Cr in [16, 240]; UVC YUYV, Y4M by default):
//!   R = 1.164 (Y − 16) + 1.596 (Cr − 128), G = 1.164 (Y − 16) − 0.392 (Cb − 128) − 0.813 (Cr − 128),
//!   B = 1.164 (Y − 16) + 2.017 (Cb − 128);
//! * **full range** (JPEG/JFIF, Y4M with `XCOLORRANGE=FULL`): R = Y + 1.402 (Cr − 128),
//!   G = Y − 0.344 (Cb − 128) − 0.714 (Cr − 128), B = Y + 1.772 (Cb − 128).
//!
//! Fixed point with 14 fractional bits (error ≤ 1 grey level against the exact formula, tested), clamped to
//! [0, 255]. Chroma is taken from the sample co-sited with or covering the pixel (nearest, no interpolation:
//! the detector works on 8×8 cells, far coarser than a chroma sample). No allocation: the caller owns `dst`.

use crate::image::ImageError;

/// Y′CbCr quantisation range.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Range {
    /// Y′ in [16, 235], chroma in [16, 240] (video, UVC YUYV).
    Limited,
    /// Y′ and chroma in [0, 255] (JPEG).
    Full,
}

/// Chroma subsampling of a planar Y′CbCr frame.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Chroma {
    /// Chroma at half width and half height.
    C420,
    /// Chroma at half width.
    C422,
    /// Chroma at full resolution.
    C444,
    /// No chroma planes (grey).
    Mono,
}

impl Chroma {
    /// (horizontal, vertical) subsampling shifts.
    fn shifts(self) -> (usize, usize) {
        match self {
            Chroma::C420 => (1, 1),
            Chroma::C422 => (1, 0),
            Chroma::C444 | Chroma::Mono => (0, 0),
        }
    }

    /// Width and height of one chroma plane of a `width` × `height` frame (0 × 0 for grey).
    pub fn plane_size(self, width: usize, height: usize) -> (usize, usize) {
        if self == Chroma::Mono {
            return (0, 0);
        }
        let (sx, sy) = self.shifts();
        (width.div_ceil(1 << sx), height.div_ceil(1 << sy))
    }
}

const FRAC: i32 = 14;
const HALF: i32 = 1 << (FRAC - 1);

/// Fixed-point coefficients (y scale, y offset, cr→r, cb→g, cr→g, cb→b).
#[derive(Clone, Copy)]
struct Coeffs {
    ys: i32,
    yo: i32,
    rv: i32,
    gu: i32,
    gv: i32,
    bu: i32,
}

fn fix(x: f64) -> i32 {
    (x * (1 << FRAC) as f64).round() as i32
}

impl Coeffs {
    fn new(range: Range) -> Coeffs {
        match range {
            Range::Limited => Coeffs {
                ys: fix(255.0 / 219.0),
                yo: 16,
                rv: fix(255.0 / 224.0 * 1.402),
                gu: fix(255.0 / 224.0 * 1.772 * 0.114 / 0.587),
                gv: fix(255.0 / 224.0 * 1.402 * 0.299 / 0.587),
                bu: fix(255.0 / 224.0 * 1.772),
            },
            Range::Full => Coeffs {
                ys: fix(1.0),
                yo: 0,
                rv: fix(1.402),
                gu: fix(1.772 * 0.114 / 0.587),
                gv: fix(1.402 * 0.299 / 0.587),
                bu: fix(1.772),
            },
        }
    }

    #[inline(always)]
    fn rgb(&self, y: u8, u: u8, v: u8, out: &mut [u8]) {
        let yy = (y as i32 - self.yo) * self.ys + HALF;
        let (u, v) = (u as i32 - 128, v as i32 - 128);
        let c = |x: i32| (x >> FRAC).clamp(0, 255) as u8;
        out[0] = c(yy + self.rv * v);
        out[1] = c(yy - self.gu * u - self.gv * v);
        out[2] = c(yy + self.bu * u);
    }
}

/// The exact BT.601 conversion in floating point (the reference the fixed-point path is tested against).
pub fn ycbcr_to_rgb_exact(y: u8, cb: u8, cr: u8, range: Range) -> [u8; 3] {
    let (y, u, v) = (y as f64, cb as f64 - 128.0, cr as f64 - 128.0);
    let (y, cs) = match range {
        Range::Limited => ((y - 16.0) * 255.0 / 219.0, 255.0 / 224.0),
        Range::Full => (y, 1.0),
    };
    let (u, v) = (u * cs, v * cs);
    let c = |x: f64| x.round().clamp(0.0, 255.0) as u8;
    [
        c(y + 1.402 * v),
        c(y - 1.772 * 0.114 / 0.587 * u - 1.402 * 0.299 / 0.587 * v),
        c(y + 1.772 * u),
    ]
}

fn check_dst(dst: &[u8], width: usize, height: usize) -> Result<(), ImageError> {
    if width == 0 || height == 0 {
        return Err(ImageError::Empty { width, height });
    }
    let need = width * height * 3;
    if dst.len() < need {
        return Err(ImageError::Short {
            len: dst.len(),
            need,
        });
    }
    Ok(())
}

/// YUYV 4:2:2 (`Y0 Cb Y1 Cr`, V4L2 `YUYV`) with `stride` bytes per row → packed RGB8 in `dst`
/// (`width * height * 3` bytes). `width` must be even (YUYV codes pixel pairs).
pub fn yuyv_to_rgb(
    src: &[u8],
    stride: usize,
    width: usize,
    height: usize,
    range: Range,
    dst: &mut [u8],
) -> Result<(), ImageError> {
    check_dst(dst, width, height)?;
    if !width.is_multiple_of(2) {
        return Err(ImageError::Stride {
            stride: width,
            row: width + 1,
        });
    }
    let row = width * 2;
    if stride < row {
        return Err(ImageError::Stride { stride, row });
    }
    let need = stride * (height - 1) + row;
    if src.len() < need {
        return Err(ImageError::Short {
            len: src.len(),
            need,
        });
    }
    let k = Coeffs::new(range);
    for (y, out_row) in dst.chunks_exact_mut(width * 3).take(height).enumerate() {
        let in_row = &src[y * stride..y * stride + row];
        for (q, o) in in_row.chunks_exact(4).zip(out_row.chunks_exact_mut(6)) {
            k.rgb(q[0], q[1], q[3], &mut o[..3]);
            k.rgb(q[2], q[1], q[3], &mut o[3..]);
        }
    }
    Ok(())
}

/// A planar Y′CbCr frame: the Y plane, then Cb and Cr planes of [`Chroma::plane_size`], all tightly packed
/// (YUV4MPEG2, V4L2 `YU12`).
#[derive(Debug, Clone, Copy)]
pub struct Planar<'a> {
    /// Luma, `width * height` bytes.
    pub y: &'a [u8],
    /// Cb plane.
    pub cb: &'a [u8],
    /// Cr plane.
    pub cr: &'a [u8],
    /// Width in pixels.
    pub width: usize,
    /// Height in pixels.
    pub height: usize,
    /// Subsampling.
    pub chroma: Chroma,
}

/// A planar Y′CbCr frame → packed RGB8 in `dst`.
pub fn planar_to_rgb(f: &Planar<'_>, range: Range, dst: &mut [u8]) -> Result<(), ImageError> {
    let (y_plane, cb_plane, cr_plane) = (f.y, f.cb, f.cr);
    let (width, height, chroma) = (f.width, f.height, f.chroma);
    check_dst(dst, width, height)?;
    let short = |len: usize, need: usize| {
        if len < need {
            Err(ImageError::Short { len, need })
        } else {
            Ok(())
        }
    };
    short(y_plane.len(), width * height)?;
    let (cw, ch) = chroma.plane_size(width, height);
    short(cb_plane.len(), cw * ch)?;
    short(cr_plane.len(), cw * ch)?;
    let k = Coeffs::new(range);
    let (sx, sy) = chroma.shifts();
    for (y, out_row) in dst.chunks_exact_mut(width * 3).take(height).enumerate() {
        let yr = &y_plane[y * width..(y + 1) * width];
        if chroma == Chroma::Mono {
            for (&l, o) in yr.iter().zip(out_row.chunks_exact_mut(3)) {
                k.rgb(l, 128, 128, o);
            }
            continue;
        }
        let c0 = (y >> sy) * cw;
        let (cbr, crr) = (&cb_plane[c0..c0 + cw], &cr_plane[c0..c0 + cw]);
        for (x, (&l, o)) in yr.iter().zip(out_row.chunks_exact_mut(3)).enumerate() {
            k.rgb(l, cbr[x >> sx], crr[x >> sx], o);
        }
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    #[test]
    fn fixed_point_is_within_one_level_of_the_exact_formula_everywhere() {
        for range in [Range::Limited, Range::Full] {
            let k = Coeffs::new(range);
            let mut worst = 0;
            for y in 0..=255u8 {
                for u in (0..=255u8).step_by(3) {
                    for v in (0..=255u8).step_by(3) {
                        let mut o = [0u8; 3];
                        k.rgb(y, u, v, &mut o);
                        let e = ycbcr_to_rgb_exact(y, u, v, range);
                        for c in 0..3 {
                            worst = worst.max((o[c] as i32 - e[c] as i32).abs());
                        }
                    }
                }
            }
            assert!(worst <= 1, "{range:?}: worst {worst}");
        }
    }

    #[test]
    fn known_colours() {
        // Limited range: black (16,128,128), white (235,128,128), BT.601 green (145, 54, 34).
        let mut o = [0u8; 3];
        let k = Coeffs::new(Range::Limited);
        k.rgb(16, 128, 128, &mut o);
        assert_eq!(o, [0, 0, 0]);
        k.rgb(235, 128, 128, &mut o);
        assert_eq!(o, [255, 255, 255]);
        k.rgb(145, 54, 34, &mut o);
        assert!(o[0] <= 1 && o[1] >= 254 && o[2] <= 1, "{o:?}");
    }

    fn rgb_to_ycbcr(r: u8, g: u8, b: u8) -> [u8; 3] {
        let (r, g, b) = (r as f64, g as f64, b as f64);
        let y = 0.299 * r + 0.587 * g + 0.114 * b;
        let c = |x: f64| x.round().clamp(0.0, 255.0) as u8;
        [
            c(16.0 + y * 219.0 / 255.0),
            c(128.0 + (b - y) / 1.772 * 224.0 / 255.0),
            c(128.0 + (r - y) / 1.402 * 224.0 / 255.0),
        ]
    }

    proptest! {
        /// A frame encoded to YUYV (pairs of pixels share chroma) and decoded comes back close to its colours.
        #[test]
        fn yuyv_round_trip(w in 1usize..20, h in 1usize..10, pad in 0usize..8, seed: u64) {
            let w = w * 2;
            let mut s = seed | 1;
            let mut rnd = || { s ^= s << 13; s ^= s >> 7; s ^= s << 17; (s >> 24) as u8 };
            // Pixel pairs of one colour, so 4:2:2 loses nothing but quantisation.
            let rgb: Vec<[u8; 3]> = (0..w * h / 2).map(|_| [rnd(), rnd(), rnd()]).collect();
            let stride = w * 2 + pad;
            let mut yuyv = vec![0u8; stride * h];
            for y in 0..h {
                for p in 0..w / 2 {
                    let [r, g, b] = rgb[y * w / 2 + p];
                    let [l, cb, cr] = rgb_to_ycbcr(r, g, b);
                    yuyv[y * stride + 4 * p..y * stride + 4 * p + 4].copy_from_slice(&[l, cb, l, cr]);
                }
            }
            let mut out = vec![0u8; w * h * 3];
            yuyv_to_rgb(&yuyv, stride, w, h, Range::Limited, &mut out).unwrap();
            for (i, px) in out.chunks_exact(3).enumerate() {
                let want = rgb[i / 2];
                for c in 0..3 {
                    prop_assert!((px[c] as i32 - want[c] as i32).abs() <= 3, "{:?} vs {:?}", px, want);
                }
            }
        }

        /// Planar 4:2:0 / 4:2:2 / 4:4:4 take the chroma sample that covers each pixel.
        #[test]
        fn planar_uses_the_covering_chroma_sample(w in 1usize..17, h in 1usize..17, which in 0usize..4, seed: u64) {
            let chroma = [Chroma::C420, Chroma::C422, Chroma::C444, Chroma::Mono][which];
            let mut s = seed | 1;
            let mut rnd = || { s ^= s << 13; s ^= s >> 7; s ^= s << 17; (s >> 24) as u8 };
            let yp: Vec<u8> = (0..w * h).map(|_| rnd()).collect();
            let (cw, ch) = chroma.plane_size(w, h);
            let cb: Vec<u8> = (0..cw * ch).map(|_| rnd()).collect();
            let cr: Vec<u8> = (0..cw * ch).map(|_| rnd()).collect();
            let mut out = vec![0u8; w * h * 3];
            let f = Planar { y: &yp, cb: &cb, cr: &cr, width: w, height: h, chroma };
            planar_to_rgb(&f, Range::Full, &mut out).unwrap();
            let (sx, sy) = chroma.shifts();
            for y in 0..h {
                for x in 0..w {
                    let (u, v) = if chroma == Chroma::Mono { (128, 128) } else {
                        let i = (y >> sy) * cw + (x >> sx);
                        (cb[i], cr[i])
                    };
                    let e = ycbcr_to_rgb_exact(yp[y * w + x], u, v, Range::Full);
                    let o = &out[(y * w + x) * 3..(y * w + x) * 3 + 3];
                    for c in 0..3 {
                        prop_assert!((o[c] as i32 - e[c] as i32).abs() <= 1);
                    }
                }
            }
        }
    }

    #[test]
    fn bad_sizes_are_errors_not_panics() {
        let mut out = vec![0u8; 12];
        assert!(yuyv_to_rgb(&[0; 8], 4, 3, 1, Range::Limited, &mut out).is_err()); // odd width
        assert!(yuyv_to_rgb(&[0; 8], 2, 2, 2, Range::Limited, &mut out).is_err()); // stride < row
        assert!(yuyv_to_rgb(&[0; 5], 4, 2, 2, Range::Limited, &mut out).is_err()); // short source
        assert!(yuyv_to_rgb(&[0; 8], 4, 2, 2, Range::Limited, &mut [0; 3]).is_err()); // short dst
        assert!(yuyv_to_rgb(&[], 0, 0, 0, Range::Limited, &mut out).is_err());
        let p = |y: &'static [u8], cb: &'static [u8], chroma| Planar {
            y,
            cb,
            cr: &[0; 1],
            width: 2,
            height: 2,
            chroma,
        };
        assert!(planar_to_rgb(&p(&[0; 4], &[], Chroma::C420), Range::Full, &mut out).is_err());
        assert!(planar_to_rgb(&p(&[0; 3], &[0; 1], Chroma::C420), Range::Full, &mut out).is_err());
        assert!(planar_to_rgb(&p(&[0; 4], &[], Chroma::Mono), Range::Full, &mut out).is_ok());
        assert!(planar_to_rgb(&p(&[0; 4], &[0; 1], Chroma::C420), Range::Full, &mut out).is_ok());
    }
}
