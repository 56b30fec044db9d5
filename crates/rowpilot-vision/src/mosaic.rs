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
}
