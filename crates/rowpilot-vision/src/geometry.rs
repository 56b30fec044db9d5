//! Projective geometry (thesis 2.2–2.3, 5.3): homographies, the ground-plane homography of a pinhole camera, and
//! mapping image points and lines onto the ground in `base_link`.
//!
//! * [`Homography::from_correspondences`]: the normalised direct linear transform (Hartley): both point sets are
//!   translated to their centroid and scaled to mean distance √2, each pair gives two rows of A h = 0, and h is
//!   the eigenvector of AᵀA with the smallest eigenvalue (so exactly four pairs work too); then de-normalised.
//! * [`PinholeCamera::ground_homography`]: for a camera with intrinsics K (with skew) whose optical frame has pose
//!   (R, t) in `base_link`, a ground point (X, Y, 0) projects to K [Rᵀe₁ | Rᵀe₂ | −Rᵀt] (X, Y, 1)ᵀ (eq. 2.x, the
//!   full pinhole model with Z = 0). Its inverse maps pixels to the ground (eq. 5.5 does the same with a
//!   calibrated H).

use nalgebra::{Matrix3, SMatrix, Vector3};
use rowpilot_core::Pose3;

/// A plane-to-plane projective map.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Homography(pub Matrix3<f64>);

/// Why a homography could not be computed.
#[derive(Clone, Debug, PartialEq, Eq, thiserror::Error)]
pub enum GeometryError {
    /// Fewer than four pairs, or the two lists differ in length.
    #[error("need at least 4 point pairs of equal count, got {0} and {1}")]
    TooFew(usize, usize),
    /// The points are degenerate (collinear, repeated, non-finite).
    #[error("degenerate point configuration")]
    Degenerate,
    /// The matrix cannot be inverted.
    #[error("singular homography")]
    Singular,
}

fn normaliser(pts: &[[f64; 2]]) -> Option<Matrix3<f64>> {
    let n = pts.len() as f64;
    let (mx, my) = pts
        .iter()
        .fold((0.0, 0.0), |(a, b), p| (a + p[0], b + p[1]));
    let (mx, my) = (mx / n, my / n);
    let d = pts
        .iter()
        .map(|p| ((p[0] - mx).powi(2) + (p[1] - my).powi(2)).sqrt())
        .sum::<f64>()
        / n;
    if !(d.is_finite() && d > 1e-12) {
        return None;
    }
    let s = std::f64::consts::SQRT_2 / d;
    Some(Matrix3::new(
        s,
        0.0,
        -s * mx,
        0.0,
        s,
        -s * my,
        0.0,
        0.0,
        1.0,
    ))
}

impl Homography {
    /// The identity.
    pub fn identity() -> Self {
        Homography(Matrix3::identity())
    }

    /// Normalised DLT from ≥ 4 correspondences `src[i] → dst[i]`.
    pub fn from_correspondences(src: &[[f64; 2]], dst: &[[f64; 2]]) -> Result<Self, GeometryError> {
        if src.len() != dst.len() || src.len() < 4 {
            return Err(GeometryError::TooFew(src.len(), dst.len()));
        }
        let ts = normaliser(src).ok_or(GeometryError::Degenerate)?;
        let td = normaliser(dst).ok_or(GeometryError::Degenerate)?;
        let mut ata = SMatrix::<f64, 9, 9>::zeros();
        for (s, d) in src.iter().zip(dst) {
            let p = ts * Vector3::new(s[0], s[1], 1.0);
            let q = td * Vector3::new(d[0], d[1], 1.0);
            let (x, y, w) = (p.x, p.y, p.z);
            let (u, v, z) = (q.x, q.y, q.z);
            let r1 = [0.0, 0.0, 0.0, -z * x, -z * y, -z * w, v * x, v * y, v * w];
            let r2 = [z * x, z * y, z * w, 0.0, 0.0, 0.0, -u * x, -u * y, -u * w];
            for r in [r1, r2] {
                for i in 0..9 {
                    for j in 0..9 {
                        ata[(i, j)] += r[i] * r[j];
                    }
                }
            }
        }
        if !ata.iter().all(|v| v.is_finite()) {
            return Err(GeometryError::Degenerate);
        }
        let eig = ata.symmetric_eigen();
        let (imin, _) = eig
            .eigenvalues
            .iter()
            .enumerate()
            .min_by(|a, b| a.1.total_cmp(b.1))
            .ok_or(GeometryError::Degenerate)?;
        // The second-smallest eigenvalue must be clearly non-zero, or the solution is not unique.
        let mut ev: Vec<f64> = eig.eigenvalues.iter().copied().collect();
        ev.sort_by(f64::total_cmp);
        if ev[1] <= 1e-12 * ev[8].max(1e-300) {
            return Err(GeometryError::Degenerate);
        }
        let h = eig.eigenvectors.column(imin);
        let hn = Matrix3::new(h[0], h[1], h[2], h[3], h[4], h[5], h[6], h[7], h[8]);
        let tdi = td.try_inverse().ok_or(GeometryError::Singular)?;
        let m = tdi * hn * ts;
        let scale = if m[(2, 2)].abs() > 1e-12 {
            m[(2, 2)]
        } else {
            m.norm()
        };
        Ok(Homography(m / scale))
    }

    /// Maps a point; `None` when it maps to infinity.
    pub fn apply(&self, p: [f64; 2]) -> Option<[f64; 2]> {
        let q = self.0 * Vector3::new(p[0], p[1], 1.0);
        (q.z.abs() > 1e-12).then(|| [q.x / q.z, q.y / q.z])
    }

    /// The inverse map.
    pub fn inverse(&self) -> Result<Self, GeometryError> {
        self.0
            .try_inverse()
            .map(Homography)
            .ok_or(GeometryError::Singular)
    }
}

/// Pinhole intrinsics (px) with skew, as in thesis 2.2.1.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Intrinsics {
    /// Focal length in x (px).
    pub fx: f64,
    /// Focal length in y (px).
    pub fy: f64,
    /// Principal point x (px).
    pub cx: f64,
    /// Principal point y (px).
    pub cy: f64,
    /// Skew (px).
    pub skew: f64,
}

impl Intrinsics {
    /// Intrinsics of a `width × height` camera with horizontal field of view `hfov_rad`, square pixels, centred.
    pub fn from_hfov(width: usize, height: usize, hfov_rad: f64) -> Self {
        let f = width as f64 / 2.0 / (hfov_rad / 2.0).tan();
        Intrinsics {
            fx: f,
            fy: f,
            cx: (width as f64 - 1.0) / 2.0,
            cy: (height as f64 - 1.0) / 2.0,
            skew: 0.0,
        }
    }

    /// The matrix K.
    pub fn matrix(&self) -> Matrix3<f64> {
        Matrix3::new(
            self.fx, self.skew, self.cx, 0.0, self.fy, self.cy, 0.0, 0.0, 1.0,
        )
    }
}

/// A pinhole camera mounted on the robot.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct PinholeCamera {
    /// Intrinsics.
    pub intrinsics: Intrinsics,
    /// Pose of the optical frame (z forward, x right, y down) in `base_link`.
    pub pose: Pose3,
}

impl PinholeCamera {
    /// Projects a point given in `base_link` to pixels; `None` behind the camera.
    pub fn project(&self, p: [f64; 3]) -> Option<[f64; 2]> {
        let pc = self
            .pose
            .inverse_transform_point(&nalgebra::Point3::new(p[0], p[1], p[2]));
        if pc.z <= 1e-9 {
            return None;
        }
        let q = self.intrinsics.matrix() * Vector3::new(pc.x, pc.y, pc.z);
        Some([q.x / q.z, q.y / q.z])
    }

    /// The homography from the ground plane (x, y in `base_link`, z = 0) to the image.
    pub fn ground_homography(&self) -> Homography {
        let rt = self.pose.rotation.to_rotation_matrix().matrix().transpose();
        let t = -(rt * self.pose.translation.vector);
        let m = Matrix3::from_columns(&[rt.column(0).into_owned(), rt.column(1).into_owned(), t]);
        Homography(self.intrinsics.matrix() * m)
    }

    /// The horizon: the image line `a·x + b·y + c = 0` (with a² + b² = 1) on which the vanishing points of all
    /// ground directions lie (2.3.6): the images of (cos φ, sin φ, 0) at infinity, H·e₁ cos φ + H·e₂ sin φ, span
    /// the line H·e₁ × H·e₂. Parallel rows on flat ground meet on it, wherever the robot points. `None` for a
    /// camera looking straight down (no horizon).
    pub fn horizon(&self) -> Option<[f64; 3]> {
        let h = self.ground_homography().0;
        let l = h.column(0).cross(&h.column(1));
        let n = (l.x * l.x + l.y * l.y).sqrt();
        (n > 1e-12 * l.norm()).then(|| [l.x / n, l.y / n, l.z / n])
    }

    /// The ground point (x, y in `base_link`) seen at pixel `px`, `None` above the horizon.
    pub fn pixel_to_ground(&self, px: [f64; 2]) -> Option<[f64; 2]> {
        let h = self.ground_homography().0.try_inverse()?;
        let q = h * Vector3::new(px[0], px[1], 1.0);
        // A ground point in front of the camera has w of the same sign as the pixel ray's depth.
        if q.z.abs() < 1e-12 {
            return None;
        }
        let g = [q.x / q.z, q.y / q.z];
        self.project([g[0], g[1], 0.0]).map(|_| g)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;
    use rowpilot_core::geometry::pose3_from_xyz_rpy;

    fn random_h(a: [f64; 8]) -> Homography {
        Homography(Matrix3::new(
            1.0 + a[0],
            a[1],
            50.0 * a[2],
            a[3],
            1.0 + a[4],
            50.0 * a[5],
            1e-3 * a[6],
            1e-3 * a[7],
            1.0,
        ))
    }

    proptest! {
        #[test]
        fn dlt_recovers_a_homography(a in proptest::array::uniform8(-0.3f64..0.3),
                                     pts in proptest::collection::vec((0.0f64..640.0, 0.0f64..480.0), 4..30)) {
            let h = random_h(a);
            let src: Vec<[f64; 2]> = pts.iter().map(|&(x, y)| [x, y]).collect();
            let dst: Vec<[f64; 2]> = src.iter().map(|&p| h.apply(p).unwrap()).collect();
            match Homography::from_correspondences(&src, &dst) {
                Ok(est) => {
                    for (s, d) in src.iter().zip(&dst) {
                        let e = est.apply(*s).unwrap();
                        prop_assert!((e[0] - d[0]).abs() < 1e-4 && (e[1] - d[1]).abs() < 1e-4, "{e:?} vs {d:?}");
                    }
                    // Round trip through the inverse.
                    let inv = est.inverse().unwrap();
                    let back = inv.apply(est.apply(src[0]).unwrap()).unwrap();
                    prop_assert!((back[0] - src[0][0]).abs() < 1e-6 && (back[1] - src[0][1]).abs() < 1e-6);
                }
                // Random points can be (nearly) collinear; that must be reported, not mis-solved.
                Err(e) => prop_assert_eq!(e, GeometryError::Degenerate),
            }
        }
    }

    #[test]
    fn dlt_on_noisy_points_is_close() {
        let h = random_h([0.1, -0.05, 0.2, 0.03, -0.1, 0.4, 0.2, -0.1]);
        let mut src = Vec::new();
        for i in 0..10 {
            for j in 0..8 {
                src.push([30.0 + 60.0 * i as f64, 30.0 + 55.0 * j as f64]);
            }
        }
        let mut k = 0u64;
        let dst: Vec<[f64; 2]> = src
            .iter()
            .map(|&p| {
                let q = h.apply(p).unwrap();
                k = k
                    .wrapping_mul(6364136223846793005)
                    .wrapping_add(1442695040888963407);
                let n = ((k >> 33) as f64 / (1u64 << 31) as f64 - 0.5) * 1.0; // ±0.5 px
                [q[0] + n, q[1] - n]
            })
            .collect();
        let est = Homography::from_correspondences(&src, &dst).unwrap();
        for (s, d) in src.iter().zip(&dst) {
            let e = est.apply(*s).unwrap();
            assert!((e[0] - d[0]).hypot(e[1] - d[1]) < 1.5);
        }
        assert!(Homography::from_correspondences(&src[..3], &dst[..3]).is_err());
        let line: Vec<[f64; 2]> = (0..6).map(|i| [i as f64, 2.0 * i as f64]).collect();
        assert_eq!(
            Homography::from_correspondences(&line, &line),
            Err(GeometryError::Degenerate)
        );
    }

    #[test]
    fn ground_homography_matches_the_pinhole_projection() {
        // Dogmatix-like: camera 1 m up, 0.5 m ahead, pitched 45° down; optical frame z forward, x right, y down.
        let body = pose3_from_xyz_rpy([0.5, 0.0, 1.0], [0.0, std::f64::consts::FRAC_PI_4, 0.0]);
        let optical_in_body = pose3_from_xyz_rpy(
            [0.0; 3],
            [
                -std::f64::consts::FRAC_PI_2,
                0.0,
                -std::f64::consts::FRAC_PI_2,
            ],
        );
        let cam = PinholeCamera {
            intrinsics: Intrinsics::from_hfov(640, 480, 75f64.to_radians()),
            pose: body * optical_in_body,
        };
        let h = cam.ground_homography();
        for &(x, y) in &[(1.5, 0.0), (2.0, 0.5), (1.2, -0.4), (3.0, 1.0)] {
            let direct = cam.project([x, y, 0.0]).unwrap();
            let via_h = h.apply([x, y]).unwrap();
            assert!((direct[0] - via_h[0]).abs() < 1e-9 && (direct[1] - via_h[1]).abs() < 1e-9);
            let back = cam.pixel_to_ground(direct).unwrap();
            assert!((back[0] - x).abs() < 1e-9 && (back[1] - y).abs() < 1e-9);
        }
        // The point straight ahead on the ground is in the middle column; left of the robot is left in the image.
        let ahead = cam.project([1.5, 0.0, 0.0]).unwrap();
        assert!((ahead[0] - 319.5).abs() < 1e-9);
        assert!(cam.project([1.5, 0.5, 0.0]).unwrap()[0] < ahead[0]);
        // A pixel above the horizon has no ground point.
        assert!(cam.pixel_to_ground([319.5, -2000.0]).is_none());
    }

    /// Far points of ground lines in any direction project onto the horizon; with a pitched camera it is
    /// horizontal at y = c_y − f·tan(pitch), and a rolled camera tilts it by the roll.
    #[test]
    fn ground_directions_vanish_on_the_horizon() {
        use std::f64::consts::{FRAC_PI_2, FRAC_PI_4};
        for roll in [0.0, 0.05] {
            let body = pose3_from_xyz_rpy([0.5, 0.1, 1.0], [roll, FRAC_PI_4, 0.0]);
            let optical = pose3_from_xyz_rpy([0.0; 3], [-FRAC_PI_2, 0.0, -FRAC_PI_2]);
            let cam = PinholeCamera {
                intrinsics: Intrinsics::from_hfov(640, 480, 56f64.to_radians()),
                pose: body * optical,
            };
            let [a, b, c] = cam.horizon().unwrap();
            assert!((a * a + b * b - 1.0).abs() < 1e-12);
            for phi in [-0.5f64, -0.1, 0.0, 0.3] {
                let (dx, dy) = (phi.cos(), phi.sin());
                let far = cam.project([1.0 + 1e6 * dx, 1e6 * dy, 0.0]).unwrap();
                assert!(
                    (a * far[0] + b * far[1] + c).abs() < 0.05,
                    "phi {phi}: {far:?}"
                );
            }
            if roll == 0.0 {
                let f = cam.intrinsics.fy;
                let y = cam.intrinsics.cy - f * FRAC_PI_4.tan();
                assert!(a.abs() < 1e-9 && (-c / b - y).abs() < 1e-6);
            } else {
                assert!((a / b).abs() > 0.04, "a rolled camera tilts the horizon");
            }
        }
        // Straight down: no horizon.
        let down = PinholeCamera {
            intrinsics: Intrinsics::from_hfov(640, 480, 56f64.to_radians()),
            pose: pose3_from_xyz_rpy([0.0, 0.0, 1.0], [std::f64::consts::PI, 0.0, 0.0]),
        };
        assert!(down.horizon().is_none());
    }
}
