//! Line primitives and fits (thesis 2.6.2).
//!
//! Image lines are often near-vertical (rows run away from the camera), so the natural parametrisation in the
//! image is `x = a·y + b`; the fits here are total least squares (perpendicular distances), which does not
//! care about orientation.

/// A segment `[x1, y1, x2, y2]` in pixels (x right, y down).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Segment {
    /// First end point x.
    pub x1: f64,
    /// First end point y.
    pub y1: f64,
    /// Second end point x.
    pub x2: f64,
    /// Second end point y.
    pub y2: f64,
}

impl Segment {
    /// As `[x1, y1, x2, y2]`.
    pub fn to_array(&self) -> [f64; 4] {
        [self.x1, self.y1, self.x2, self.y2]
    }

    /// Angle to the image vertical in degrees (atan(dx/dy), the evaluator's convention).
    pub fn angle_to_vertical_deg(&self) -> f64 {
        let (mut dx, mut dy) = (self.x2 - self.x1, self.y2 - self.y1);
        if dy < 0.0 {
            dx = -dx;
            dy = -dy;
        }
        dx.atan2(dy).to_degrees()
    }

    /// x where the infinite line crosses image row `y` (`None` for a horizontal line).
    pub fn x_at(&self, y: f64) -> Option<f64> {
        let dy = self.y2 - self.y1;
        if dy.abs() < 1e-12 {
            return None;
        }
        Some(self.x1 + (y - self.y1) * (self.x2 - self.x1) / dy)
    }
}

/// Weighted total-least-squares line through points: returns (centroid, unit direction), or `None` when the
/// weights vanish or the points coincide.
pub fn fit_tls(points: impl Iterator<Item = (f64, f64, f64)>) -> Option<([f64; 2], [f64; 2])> {
    let (mut sw, mut sx, mut sy, mut sxx, mut syy, mut sxy) = (0.0, 0.0, 0.0, 0.0, 0.0, 0.0);
    for (x, y, w) in points {
        sw += w;
        sx += w * x;
        sy += w * y;
        sxx += w * x * x;
        syy += w * y * y;
        sxy += w * x * y;
    }
    if sw <= 0.0 {
        return None;
    }
    let (mx, my) = (sx / sw, sy / sw);
    let cxx = sxx / sw - mx * mx;
    let cyy = syy / sw - my * my;
    let cxy = sxy / sw - mx * my;
    if cxx + cyy <= 1e-12 {
        return None;
    }
    // Principal direction of the 2×2 covariance.
    let theta = 0.5 * (2.0 * cxy).atan2(cxx - cyy);
    Some(([mx, my], [theta.cos(), theta.sin()]))
}

/// Ordinary least squares `x = a·y + b` (weighted); `None` when all y coincide.
pub fn fit_x_of_y(points: impl Iterator<Item = (f64, f64, f64)>) -> Option<(f64, f64)> {
    let (mut sw, mut sx, mut sy, mut syy, mut sxy) = (0.0, 0.0, 0.0, 0.0, 0.0);
    for (x, y, w) in points {
        sw += w;
        sx += w * x;
        sy += w * y;
        syy += w * y * y;
        sxy += w * x * y;
    }
    let den = sw * syy - sy * sy;
    if sw <= 0.0 || den.abs() < 1e-12 {
        return None;
    }
    let a = (sw * sxy - sx * sy) / den;
    Some((a, (sx - a * sy) / sw))
}

type Pt = (f64, f64);

/// RANSAC line fit (thesis 2.6.2): `iterations` random pairs (seeded, deterministic) propose lines; the one with
/// the most points within `tol` px wins and is refitted by total least squares on its inliers. Returns
/// (centroid, unit direction, inlier count), or `None` with fewer than two distinct points.
pub fn ransac_line(
    points: &[(f64, f64)],
    iterations: usize,
    tol: f64,
    seed: u64,
) -> Option<([f64; 2], [f64; 2], usize)> {
    let n = points.len();
    if n < 2 {
        return None;
    }
    let mut s = seed | 1;
    let mut next = |m: usize| {
        s ^= s << 13;
        s ^= s >> 7;
        s ^= s << 17;
        (s % m as u64) as usize
    };
    let count = |a: (f64, f64), b: (f64, f64)| -> usize {
        let (dx, dy) = (b.0 - a.0, b.1 - a.1);
        let norm = dx.hypot(dy);
        points
            .iter()
            .filter(|p| ((p.0 - a.0) * dy - (p.1 - a.1) * dx).abs() / norm <= tol)
            .count()
    };
    // (first point, second point, inliers) of the best proposal.
    let mut best: Option<(Pt, Pt, usize)> = None;
    for _ in 0..iterations.max(1) {
        let (i, j) = (next(n), next(n));
        let (a, b) = (points[i], points[j]);
        if (b.0 - a.0).hypot(b.1 - a.1) < 1e-9 {
            continue;
        }
        let c = count(a, b);
        if best.is_none_or(|(_, _, bc)| c > bc) {
            best = Some((a, b, c));
        }
    }
    let (a, b, _) = best?;
    let (dx, dy) = (b.0 - a.0, b.1 - a.1);
    let norm = dx.hypot(dy);
    let inliers = points
        .iter()
        .filter(|p| ((p.0 - a.0) * dy - (p.1 - a.1) * dx).abs() / norm <= tol);
    let (m, d) = fit_tls(inliers.clone().map(|&(x, y)| (x, y, 1.0)))?;
    Some((m, d, inliers.count()))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn ransac_ignores_outliers() {
        // 70 points on x = 0.5 y + 20 (±0.5 px), 30 gross outliers.
        let mut pts = Vec::new();
        for i in 0..70 {
            let y = i as f64 * 3.0;
            pts.push((0.5 * y + 20.0 + if i % 2 == 0 { 0.4 } else { -0.4 }, y));
        }
        for i in 0..30 {
            pts.push(((i * 37 % 200) as f64, (i * 53 % 200) as f64));
        }
        let (m, d, inl) = ransac_line(&pts, 200, 1.5, 7).unwrap();
        assert!(inl >= 70, "{inl}");
        assert!((d[0] / d[1] - 0.5).abs() < 0.01, "{d:?}");
        assert!((m[0] - (0.5 * m[1] + 20.0)).abs() < 0.5);
        // The plain fit is pulled off by the outliers.
        let (a, _) = fit_x_of_y(pts.iter().map(|&(x, y)| (x, y, 1.0))).unwrap();
        assert!((a - 0.5).abs() > 0.05, "{a}");
        assert!(ransac_line(&[(1.0, 1.0)], 10, 1.0, 1).is_none());
        assert!(ransac_line(&[(1.0, 1.0), (1.0, 1.0)], 10, 1.0, 1).is_none());
    }

    #[test]
    fn fits_recover_a_line() {
        let pts: Vec<_> = (0..50)
            .map(|i| (10.0 + 0.3 * i as f64, i as f64, 1.0))
            .collect();
        let (a, b) = fit_x_of_y(pts.iter().copied()).unwrap();
        assert!((a - 0.3).abs() < 1e-9 && (b - 10.0).abs() < 1e-9);
        let (c, d) = fit_tls(pts.iter().copied()).unwrap();
        assert!((d[0] / d[1] - 0.3).abs() < 1e-9);
        assert!((c[0] - (10.0 + 0.3 * c[1])).abs() < 1e-9);
        assert!(fit_tls(std::iter::empty()).is_none());
        let s = Segment {
            x1: 0.0,
            y1: 0.0,
            x2: 1.0,
            y2: 1.0,
        };
        assert!((s.angle_to_vertical_deg() - 45.0).abs() < 1e-9);
        assert_eq!(s.x_at(3.0), Some(3.0));
    }
}
