//! Plant evidence: the excess-green index averaged over square cells, and its Otsu threshold.
//!
//! Averaging over `cell × cell` pixels before thresholding suppresses JPEG and soil speckle and shrinks the work
//! of everything downstream by cell²; rows are tens of pixels wide, so little is lost.

use crate::color::exg;
use crate::image::{GrayImage, RgbView};
use crate::threshold::otsu;

/// Mean ExG per cell, reused between frames.
#[derive(Clone, Debug, Default)]
pub struct ExgGrid {
    /// Cell means, row-major, `width × height`.
    pub data: Vec<i32>,
    /// Cells across.
    pub width: usize,
    /// Cells down.
    pub height: usize,
    /// Cell size (px).
    pub cell: usize,
    hist: Vec<u64>,
}

impl ExgGrid {
    /// Computes the cell means of `img` (the right and bottom remainders are ignored).
    pub fn compute(&mut self, img: RgbView<'_>, cell: usize) {
        let cell = cell.max(1);
        let (gw, gh) = (img.width() / cell, img.height() / cell);
        self.width = gw;
        self.height = gh;
        self.cell = cell;
        self.data.clear();
        self.data.resize(gw * gh, 0);
        for gy in 0..gh {
            for dy in 0..cell {
                let row = img.row(gy * cell + dy);
                for gx in 0..gw {
                    let px = &row[gx * cell * 3..(gx + 1) * cell * 3];
                    let mut acc = 0i32;
                    for p in px.chunks_exact(3) {
                        acc += exg(p[0], p[1], p[2]);
                    }
                    self.data[gy * gw + gx] += acc;
                }
            }
        }
        let n = (cell * cell) as i32;
        for v in self.data.iter_mut() {
            *v /= n;
        }
    }

    /// Otsu's threshold of the cell means, never below `min`; `None` when the cells do not split (one colour).
    pub fn otsu_threshold(&mut self, min: i32) -> Option<i32> {
        self.hist.clear();
        self.hist.resize(511, 0);
        for &v in &self.data {
            self.hist[(v + 255).clamp(0, 510) as usize] += 1;
        }
        otsu(&self.hist).map(|t| (t as i32 - 255).max(min))
    }

    /// A binary mask (255 = plant) of the cells above `t`.
    pub fn mask(&self, t: i32, out: &mut GrayImage) {
        out.resize(self.width, self.height);
        for (o, &v) in out.data.iter_mut().zip(&self.data) {
            *o = if v > t { 255 } else { 0 };
        }
    }
}
