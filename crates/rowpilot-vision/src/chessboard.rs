//! Chessboard calibration (thesis 5.3.1): find the inner corners of a printed chessboard lying on the ground,
//! to sub-pixel accuracy, order them as a grid, and fit the image → ground homography.
//!
//! 1. **Corner response.** An inner corner is a saddle: of the four quadrants around it, the diagonal pairs are
//!    alike and the two pairs differ. With quadrant means A (top-left), B (top-right), C (bottom-left),
//!    D (bottom-right) over an integral image, R = |A + D − B − C| − |A − D| − |B − C|.
//! 2. **Candidates.** Local maxima of R (non-maximum suppression over a window), strongest first, as many as the
//!    pattern has corners.
//! 3. **Sub-pixel.** The classic gradient-orthogonality refinement: at the true corner q every gradient g(p) in a
//!    window is orthogonal to p − q, so q = (Σ g gᵀ)⁻¹ Σ g gᵀ p, iterated.
//! 4. **Grid.** The four extreme corners (min/max of x + y and x − y) fix a homography from the ideal grid;
//!    every corner is mapped back and rounded to its (column, row); each grid position must be taken exactly once.
//! 5. **Homography.** The normalised DLT from pixels to ground positions (origin + index × square size).

use crate::geometry::Homography;
use crate::image::GrayView;
use crate::threshold::IntegralImage;

/// Why a chessboard was not found.
#[derive(Clone, Debug, PartialEq, Eq, thiserror::Error)]
pub enum ChessboardError {
    /// Too few saddle points.
    #[error("found {found} corner candidates, the pattern has {want}")]
    TooFew {
        /// Found.
        found: usize,
        /// Needed.
        want: usize,
    },
    /// The candidates do not form the pattern's grid.
    #[error("the corners do not form a {0}x{1} grid")]
    NotAGrid(usize, usize),
    /// The homography fit failed.
    #[error("homography: {0}")]
    Geometry(#[from] crate::geometry::GeometryError),
}

/// Detected inner corners, row-major (`cols` per row), in pixels.
#[derive(Clone, Debug, PartialEq)]
pub struct Corners {
    /// Inner corners across.
    pub cols: usize,
    /// Inner corners down.
    pub rows: usize,
    /// Positions, row-major.
    pub points: Vec<[f64; 2]>,
}

/// Finds the `cols × rows` inner corners; `r` is the quadrant half-size in pixels (about a third of a square).
pub fn find_corners(
    img: GrayView<'_>,
    cols: usize,
    rows: usize,
    r: usize,
) -> Result<Corners, ChessboardError> {
    let (w, h) = (img.width(), img.height());
    let want = cols * rows;
    let r = r.max(2);
    let mut ii = IntegralImage::default();
    ii.compute(img);
    let mean = |x0: usize, y0: usize, x1: usize, y1: usize| {
        ii.box_sum(x0, y0, x1, y1) as f64 / ((x1 - x0) * (y1 - y0)) as f64
    };
    let mut resp = vec![0f64; w * h];
    for y in r..h.saturating_sub(r) {
        for x in r..w.saturating_sub(r) {
            let a = mean(x - r, y - r, x, y);
            let b = mean(x, y - r, x + r, y);
            let c = mean(x - r, y, x, y + r);
            let d = mean(x, y, x + r, y + r);
            resp[y * w + x] = (a + d - b - c).abs() - (a - d).abs() - (b - c).abs();
        }
    }
    // Non-maximum suppression.
    let max = resp.iter().copied().fold(0.0, f64::max);
    let mut cands: Vec<(f64, usize, usize)> = Vec::new();
    for y in r..h.saturating_sub(r) {
        for x in r..w.saturating_sub(r) {
            let v = resp[y * w + x];
            if v < 0.2 * max || v <= 0.0 {
                continue;
            }
            let is_max = (y.saturating_sub(r)..(y + r + 1).min(h)).all(|yy| {
                (x.saturating_sub(r)..(x + r + 1).min(w)).all(|xx| {
                    let u = resp[yy * w + xx];
                    // Ties go to the first position in raster order.
                    u < v || (u == v && (yy, xx) >= (y, x))
                })
            });
            if is_max {
                cands.push((v, x, y));
            }
        }
    }
    cands.sort_by(|a, b| b.0.total_cmp(&a.0));
    if cands.len() < want {
        return Err(ChessboardError::TooFew {
            found: cands.len(),
            want,
        });
    }
    cands.truncate(want);
    let pts: Vec<[f64; 2]> = cands
        .iter()
        .map(|&(_, x, y)| refine(img, x as f64, y as f64, r))
        .collect();
    order(&pts, cols, rows)
}

/// Gradient-orthogonality sub-pixel refinement in a (2r+1)² window.
fn refine(img: GrayView<'_>, x0: f64, y0: f64, r: usize) -> [f64; 2] {
    let (w, h) = (img.width() as isize, img.height() as isize);
    let px =
        |x: isize, y: isize| img.row(y.clamp(0, h - 1) as usize)[x.clamp(0, w - 1) as usize] as f64;
    let (mut qx, mut qy) = (x0, y0);
    for _ in 0..20 {
        let (cx, cy) = (qx.round() as isize, qy.round() as isize);
        let (mut a, mut b, mut c, mut bx, mut by) = (0.0, 0.0, 0.0, 0.0, 0.0);
        let ri = r as isize;
        for y in cy - ri..=cy + ri {
            for x in cx - ri..=cx + ri {
                let gx = (px(x + 1, y) - px(x - 1, y)) / 2.0;
                let gy = (px(x, y + 1) - px(x, y - 1)) / 2.0;
                let (gxx, gxy, gyy) = (gx * gx, gx * gy, gy * gy);
                a += gxx;
                b += gxy;
                c += gyy;
                bx += gxx * x as f64 + gxy * y as f64;
                by += gxy * x as f64 + gyy * y as f64;
            }
        }
        let det = a * c - b * b;
        if det.abs() < 1e-9 {
            break;
        }
        let (nx, ny) = ((c * bx - b * by) / det, (a * by - b * bx) / det);
        let moved = (nx - qx).hypot(ny - qy);
        if (nx - x0).hypot(ny - y0) > r as f64 {
            break;
        }
        qx = nx;
        qy = ny;
        if moved < 1e-3 {
            break;
        }
    }
    [qx, qy]
}

fn order(pts: &[[f64; 2]], cols: usize, rows: usize) -> Result<Corners, ChessboardError> {
    let pick = |f: &dyn Fn(&[f64; 2]) -> f64| -> [f64; 2] {
        *pts.iter()
            .min_by(|a, b| f(a).total_cmp(&f(b)))
            .expect("non-empty")
    };
    let tl = pick(&|p| p[0] + p[1]);
    let br = pick(&|p| -(p[0] + p[1]));
    let tr = pick(&|p| p[1] - p[0]);
    let bl = pick(&|p| p[0] - p[1]);
    let (cm, rm) = ((cols - 1) as f64, (rows - 1) as f64);
    let ideal = [[0.0, 0.0], [cm, 0.0], [cm, rm], [0.0, rm]];
    let h = Homography::from_correspondences(&ideal, &[tl, tr, br, bl])?.inverse()?;
    let mut grid: Vec<Option<[f64; 2]>> = vec![None; cols * rows];
    for p in pts {
        let q = h.apply(*p).ok_or(ChessboardError::NotAGrid(cols, rows))?;
        let (i, j) = (q[0].round(), q[1].round());
        if (q[0] - i).abs() > 0.3
            || (q[1] - j).abs() > 0.3
            || i < 0.0
            || j < 0.0
            || i > cm
            || j > rm
        {
            return Err(ChessboardError::NotAGrid(cols, rows));
        }
        let k = j as usize * cols + i as usize;
        if grid[k].replace(*p).is_some() {
            return Err(ChessboardError::NotAGrid(cols, rows));
        }
    }
    let points = grid
        .into_iter()
        .collect::<Option<Vec<_>>>()
        .ok_or(ChessboardError::NotAGrid(cols, rows))?;
    Ok(Corners { cols, rows, points })
}

/// Fits the image → ground homography: corner (i, j) lies at `origin + (i · col_step, j · row_step)` on the
/// ground (metres, base_link). Returns the homography and the RMS reprojection error on the ground (m).
pub fn fit_ground(
    corners: &Corners,
    origin: [f64; 2],
    col_step: [f64; 2],
    row_step: [f64; 2],
) -> Result<(Homography, f64), ChessboardError> {
    let ground: Vec<[f64; 2]> = (0..corners.rows)
        .flat_map(|j| (0..corners.cols).map(move |i| (i, j)))
        .map(|(i, j)| {
            [
                origin[0] + i as f64 * col_step[0] + j as f64 * row_step[0],
                origin[1] + i as f64 * col_step[1] + j as f64 * row_step[1],
            ]
        })
        .collect();
    let h = Homography::from_correspondences(&corners.points, &ground)?;
    let se: f64 = corners
        .points
        .iter()
        .zip(&ground)
        .map(|(p, g)| {
            h.apply(*p).map_or(f64::INFINITY, |q| {
                (q[0] - g[0]).powi(2) + (q[1] - g[1]).powi(2)
            })
        })
        .sum();
    Ok((h, (se / ground.len() as f64).sqrt()))
}

#[cfg(test)]
mod tests {
    use super::*;
    use nalgebra::Matrix3;

    /// Renders a chessboard of `sq`-pixel squares (board coordinates) through `h` (board → image), 4×4
    /// supersampled. Inner corners are at board (sq·(i+1), sq·(j+1)).
    fn render(w: usize, hgt: usize, h: &Homography, cols: usize, rows: usize, sq: f64) -> Vec<u8> {
        let inv = h.inverse().unwrap();
        let mut img = vec![0u8; w * hgt];
        for y in 0..hgt {
            for x in 0..w {
                let mut acc = 0.0f64;
                for sy in 0..4 {
                    for sx in 0..4 {
                        let p = [
                            x as f64 + (sx as f64 + 0.5) / 4.0 - 0.5,
                            y as f64 + (sy as f64 + 0.5) / 4.0 - 0.5,
                        ];
                        let b = inv.apply(p).unwrap();
                        let (i, j) = ((b[0] / sq).floor(), (b[1] / sq).floor());
                        let inside = i >= 0.0 && j >= 0.0 && i <= cols as f64 && j <= rows as f64;
                        let white = !inside || (i as i64 + j as i64) % 2 == 0;
                        acc += if white { 230.0 } else { 25.0 };
                    }
                }
                img[y * w + x] = (acc / 16.0).round() as u8;
            }
        }
        img
    }

    #[test]
    fn corners_of_a_rendered_board_within_0_2_px() {
        let (w, hgt) = (640, 480);
        let (cols, rows, sq) = (7, 5, 40.0);
        // A board seen in perspective, like one lying on the ground in front of the robot.
        let h = Homography(Matrix3::new(
            1.1, 0.25, 120.0, -0.05, 0.9, 100.0, 0.0002, 0.0006, 1.0,
        ));
        let img = render(w, hgt, &h, cols, rows, sq);
        let c = find_corners(GrayView::new(&img, w, hgt, w).unwrap(), cols, rows, 8).unwrap();
        let mut worst: f64 = 0.0;
        for j in 0..rows {
            for i in 0..cols {
                let truth = h.apply([sq * (i + 1) as f64, sq * (j + 1) as f64]).unwrap();
                let got = c.points[j * cols + i];
                worst = worst.max((got[0] - truth[0]).hypot(got[1] - truth[1]));
            }
        }
        assert!(worst < 0.2, "worst corner error {worst} px");
        // The ground homography from these corners maps them back onto the board within 1 mm.
        let (_, rms) = fit_ground(&c, [1.0, 0.3], [0.0, -0.05], [-0.05, 0.0]).unwrap();
        assert!(rms < 1e-3, "rms {rms} m");
    }

    #[test]
    fn no_board_is_an_error() {
        let img = vec![128u8; 100 * 80];
        assert!(find_corners(GrayView::new(&img, 100, 80, 100).unwrap(), 7, 5, 6).is_err());
    }
}
