//! The debug mosaic (thesis Fig. 5.13): the stages of a detection side by side, each tile scaled to the input's
//! size by nearest neighbour, with the detected lines drawn on the last tile.

use crate::draw;
use crate::image::{GrayImage, RgbView};
use crate::vp::Detection;

/// One tile of the mosaic.
pub enum Tile<'a> {
    /// A colour image.
    Rgb(RgbView<'a>),
    /// A grey image (e.g. a mask or probability image), of any size: it is stretched to the tile.
    Gray(&'a GrayImage),
}

/// Composes `tiles` in a row at `w × h` each, then draws `det` (rows blue, centre red) on a copy of the first
/// tile appended at the end. Writes a packed RGB8 buffer and returns its width and height.
pub fn compose(
    tiles: &[Tile<'_>],
    w: usize,
    h: usize,
    det: &Detection,
    out: &mut Vec<u8>,
) -> (usize, usize) {
    let n = tiles.len() + 1;
    let total_w = n * w;
    out.clear();
    out.resize(total_w * h * 3, 0);
    let mut put = |k: usize, x: usize, y: usize, c: [u8; 3]| {
        let o = (y * total_w + k * w + x) * 3;
        out[o..o + 3].copy_from_slice(&c);
    };
    for (k, t) in tiles.iter().enumerate() {
        for y in 0..h {
            for x in 0..w {
                let c = match t {
                    Tile::Rgb(v) => v.pixel(x * v.width() / w, y * v.height() / h),
                    Tile::Gray(g) if g.width > 0 && g.height > 0 => {
                        let v = g.get(x * g.width / w, y * g.height / h);
                        [v, v, v]
                    }
                    Tile::Gray(_) => [0, 0, 0],
                };
                put(k, x, y, c);
            }
        }
    }
    // Last tile: the first tile again with the detection drawn.
    let mut last = vec![0u8; w * h * 3];
    for y in 0..h {
        let src = &out[(y * total_w) * 3..(y * total_w + w) * 3];
        last[y * w * 3..(y + 1) * w * 3].copy_from_slice(src);
    }
    for r in &det.rows {
        draw::line(&mut last, w, h, r.to_array(), [40, 140, 255], 2);
    }
    if let Some(c) = det.center {
        draw::line(&mut last, w, h, c.to_array(), [255, 40, 20], 3);
    }
    for y in 0..h {
        let o = (y * total_w + (n - 1) * w) * 3;
        out[o..o + w * 3].copy_from_slice(&last[y * w * 3..(y + 1) * w * 3]);
    }
    (total_w, h)
}

/// Outlines the region of interest `roi` (yellow) on tile `tile` of a mosaic of `total_w × h` made by
/// [`compose`] with tiles `w` wide; nothing is drawn for the whole image.
pub fn outline_roi(
    out: &mut [u8],
    total_w: usize,
    w: usize,
    h: usize,
    tile: usize,
    roi: &crate::roi::Roi,
) {
    if roi.is_full() {
        return;
    }
    let c = roi.corners();
    let x0 = (tile * w) as f64;
    for k in 0..4 {
        let (a, b) = (c[k], c[(k + 1) % 4]);
        // Clipped to the tile, so a region past the image's edge does not draw on the next tile.
        let px = |p: [f64; 2]| {
            [
                x0 + (p[0] * w as f64).clamp(0.0, w as f64 - 1.0),
                p[1] * h as f64,
            ]
        };
        let (pa, pb) = (px(a), px(b));
        draw::line(
            out,
            total_w,
            h,
            [pa[0], pa[1], pb[0], pb[1]],
            [250, 220, 0],
            1,
        );
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::lines::Segment;

    #[test]
    fn tiles_are_placed_and_lines_drawn() {
        let rgb = vec![200u8; 4 * 4 * 3];
        let mask = GrayImage {
            data: vec![0, 255, 255, 0],
            width: 2,
            height: 2,
        };
        let det = Detection {
            center: Some(Segment {
                x1: 1.0,
                y1: 0.0,
                x2: 1.0,
                y2: 3.0,
            }),
            ..Default::default()
        };
        let mut out = Vec::new();
        let (w, h) = compose(
            &[
                Tile::Rgb(RgbView::packed(&rgb, 4, 4).unwrap()),
                Tile::Gray(&mask),
            ],
            4,
            4,
            &det,
            &mut out,
        );
        assert_eq!((w, h), (12, 4));
        let px = |x: usize, y: usize| {
            [
                out[(y * w + x) * 3],
                out[(y * w + x) * 3 + 1],
                out[(y * w + x) * 3 + 2],
            ]
        };
        assert_eq!(px(0, 0), [200, 200, 200]);
        assert_eq!(px(4, 0), [0, 0, 0]);
        assert_eq!(px(6, 0), [255, 255, 255]);
        assert_eq!(px(9, 2), [255, 40, 20]);
    }

    #[test]
    fn the_region_is_outlined_on_its_tile_only() {
        let (w, h, n) = (20, 10, 3);
        let mut out = vec![0u8; n * w * h * 3];
        let full = crate::roi::Roi::FULL;
        outline_roi(&mut out, n * w, w, h, 2, &full);
        assert!(out.iter().all(|&v| v == 0), "the whole image: no outline");
        let roi = crate::roi::Roi::rect([0.25, 0.75], [0.5, 1.0]).unwrap();
        outline_roi(&mut out, n * w, w, h, 2, &roi);
        let px = |x: usize, y: usize| &out[(y * n * w + x) * 3..(y * n * w + x) * 3 + 3];
        assert_eq!(
            px(2 * w + 5, 7),
            [250, 220, 0],
            "left edge at x = 5 of tile 2"
        );
        assert_eq!(px(2 * w + 10, 7), [0, 0, 0], "inside");
        assert!((0..2 * w).all(|x| (0..h).all(|y| px(x, y) == [0, 0, 0])));
    }
}
