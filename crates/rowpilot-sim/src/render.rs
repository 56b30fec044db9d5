//! The camera renderer: the RGB image the robot's camera sees of the flat ground.
//!
//! For every pixel the viewing ray through the pinhole (thesis 2.2) is intersected with the ground plane z = 0
//! and the ground texture ([`crate::ground`]) is sampled there, at the mip level that matches the ground
//! footprint of a pixel in that image row (no aliasing of far plants). Along an image row the ray direction is
//! linear in the column, so a pixel costs one division, a texel fetch and the colour transform. Rays that do
//! not reach the ground see the sky. Options: exposure, per-pixel noise (deterministic per frame), motion blur
//! (the average of sub-frames over the exposure time), and the robot's own shadow.
//!
//! The camera pose comes from the URDF's `camera_link` (REP-103: x forward, z up) turned into the optical frame
//! (z forward, x right, y down) that `rowpilot_vision::PinholeCamera` uses, so the vision code and the renderer
//! share one camera model.

use crate::ground::{Ground, LEVELS, RES_M, TILE};
use crate::rng::hash2;
use nalgebra::{Isometry3, Point3, UnitQuaternion, Vector3};
use rowpilot_vision::geometry::{Intrinsics, PinholeCamera};

/// Camera options.
#[derive(Clone, Debug, PartialEq, serde::Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct CameraSpec {
    /// Image width (px).
    pub width: usize,
    /// Image height (px).
    pub height: usize,
    /// Horizontal field of view (degrees): 56 or 75 for the PlayStation Eye.
    pub hfov_deg: f64,
    /// Frame rate (Hz).
    pub rate_hz: f64,
    /// Exposure factor (1 = nominal).
    pub exposure: f64,
    /// Standard deviation of per-pixel noise (grey levels).
    pub noise: f64,
    /// Sub-frames averaged for motion blur (1 = none).
    pub motion_blur_samples: u32,
    /// Exposure time for motion blur (s).
    pub exposure_time_s: f64,
}

impl Default for CameraSpec {
    fn default() -> Self {
        CameraSpec {
            width: 640,
            height: 480,
            hfov_deg: 56.0,
            rate_hz: 30.0,
            exposure: 1.0,
            noise: 2.0,
            motion_blur_samples: 1,
            exposure_time_s: 0.01,
        }
    }
}

impl CameraSpec {
    /// Range checks, naming the key.
    pub fn validate(&self) -> Result<(), (String, String)> {
        if !(16..=4096).contains(&self.width) || !(16..=4096).contains(&self.height) {
            return Err(("camera.width/height".into(), "must be in 16..=4096".into()));
        }
        if !(10.0..=170.0).contains(&self.hfov_deg) {
            return Err(("camera.hfov_deg".into(), "must be in [10, 170]".into()));
        }
        if !(self.rate_hz > 0.0 && self.rate_hz <= 1000.0) {
            return Err(("camera.rate_hz".into(), "must be in (0, 1000]".into()));
        }
        if !(self.exposure > 0.0 && self.exposure.is_finite()) || !(self.noise >= 0.0 && self.noise.is_finite()) {
            return Err(("camera.exposure/noise".into(), "exposure must be > 0 and noise >= 0".into()));
        }
        if !(1..=16).contains(&self.motion_blur_samples) {
            return Err(("camera.motion_blur_samples".into(), "must be in 1..=16".into()));
        }
        Ok(())
    }
}

/// The optical frame (z forward, x right, y down) of a REP-103 camera link (x forward, y left, z up).
pub fn optical_from_link(link_in_base: &Isometry3<f64>) -> Isometry3<f64> {
    let r = nalgebra::Matrix3::new(0.0, 0.0, 1.0, -1.0, 0.0, 0.0, 0.0, -1.0, 0.0);
    let q = UnitQuaternion::from_matrix(&r);
    link_in_base * Isometry3::from_parts(nalgebra::Translation3::identity(), q)
}

/// A convex quadrilateral on the ground (the robot's shadow), counter-clockwise.
pub type Quad = [[f64; 2]; 4];

/// The renderer for one camera.
pub struct Renderer {
    /// Options.
    pub spec: CameraSpec,
    /// The camera (optical frame in base_link).
    pub camera: PinholeCamera,
    lut: [u8; 256],
    accum: Vec<u16>,
}

impl Renderer {
    /// A renderer for `spec` mounted at `link_in_base` (the URDF's camera_link pose in base_link).
    pub fn new(spec: CameraSpec, link_in_base: &Isometry3<f64>, brightness: f64) -> Self {
        let intrinsics = Intrinsics::from_hfov(spec.width, spec.height, spec.hfov_deg.to_radians());
        let camera = PinholeCamera { intrinsics, pose: optical_from_link(link_in_base) };
        let k = spec.exposure * brightness;
        let mut lut = [0u8; 256];
        for (i, v) in lut.iter_mut().enumerate() {
            *v = (i as f64 * k).round().clamp(0.0, 255.0) as u8;
        }
        Renderer { spec, camera, lut, accum: Vec::new() }
    }

    /// Bytes of one RGB frame.
    pub fn frame_len(&self) -> usize {
        self.spec.width * self.spec.height * 3
    }

    /// Render the view from `base_pose` (base_link in the world; the ground is z = 0) into `out` (RGB8,
    /// row-major). With motion blur, `base_pose_at(t)` gives the pose over the exposure (t in [0, 1]).
    pub fn render(
        &mut self,
        ground: &mut Ground,
        base_pose_at: &dyn Fn(f64) -> Isometry3<f64>,
        shadow: Option<&Quad>,
        frame: u64,
        out: &mut [u8],
    ) {
        let n = self.spec.motion_blur_samples.max(1) as usize;
        if n == 1 {
            self.render_one(ground, &base_pose_at(0.5), shadow, frame, out);
            return;
        }
        let len = self.frame_len();
        let mut accum = std::mem::take(&mut self.accum);
        accum.clear();
        accum.resize(len, 0);
        for k in 0..n {
            let t = (k as f64 + 0.5) / n as f64;
            self.render_one(ground, &base_pose_at(t), shadow, frame, out);
            for (a, v) in accum.iter_mut().zip(out.iter()) {
                *a += *v as u16;
            }
        }
        for (o, a) in out.iter_mut().zip(accum.iter()) {
            *o = ((*a as usize + n / 2) / n) as u8;
        }
        self.accum = accum;
    }

    fn render_one(&self, ground: &mut Ground, base_pose: &Isometry3<f64>, shadow: Option<&Quad>, frame: u64, out: &mut [u8]) {
        let (w, h) = (self.spec.width, self.spec.height);
        assert!(out.len() >= w * h * 3, "output buffer too small");
        let cam = base_pose * self.camera.pose;
        let c = cam.translation.vector;
        let rot = cam.rotation.to_rotation_matrix();
        let k = &self.camera.intrinsics;
        // Ray of pixel (u, v) in the optical frame: ((u − cx − s·(v − cy)/fy)/fx, (v − cy)/fy, 1).
        let du = rot * Vector3::new(1.0 / k.fx, 0.0, 0.0);
        let origin = ground.origin();
        let outside = ground.outside_color();
        let sky_top = [150u8, 175, 205];
        let sky_bottom = [205u8, 215, 225];
        let noise = self.spec.noise;
        let lut = &self.lut;
        let ray = |u: f64, v: f64| {
            let yv = (v - k.cy) / k.fy;
            rot * Vector3::new((u - k.cx - k.skew * yv) / k.fx, yv, 1.0)
        };
        let hit = |d: Vector3<f64>| (d.z < -1e-9).then(|| {
            let s = -c.z / d.z;
            [c.x + s * d.x, c.y + s * d.y]
        });
        for v in 0..h {
            let row = &mut out[v * w * 3..(v + 1) * w * 3];
            // Mip level from the ground footprint of a pixel at the row's centre.
            let level = {
                let (g0, gu, gv) = (hit(ray(k.cx, v as f64)), hit(ray(k.cx + 1.0, v as f64)), hit(ray(k.cx, v as f64 + 1.0)));
                match (g0, gu, gv) {
                    (Some(a), Some(b), Some(cc)) => {
                        let fp = ((a[0] - b[0]).hypot(a[1] - b[1])).max((a[0] - cc[0]).hypot(a[1] - cc[1]));
                        ((fp / RES_M).max(1.0).log2().round() as usize).min(LEVELS - 1)
                    }
                    _ => LEVELS - 1,
                }
            };
            let d0 = ray(0.0, v as f64);
            let mut rng = hash2(frame, v as u64) | 1;
            let mut cached: (i64, i64) = (i64::MIN, i64::MIN);
            let mut slot: Option<usize> = None;
            for u in 0..w {
                let d = d0 + du * u as f64;
                let mut px = if d.z < -1e-9 {
                    let s = -c.z / d.z;
                    let gx = c.x + s * d.x;
                    let gy = c.y + s * d.y;
                    let ix = ((gx - origin[0]) / RES_M).floor() as i64;
                    let iy = ((gy - origin[1]) / RES_M).floor() as i64;
                    let key = (ix >> 8, iy >> 8);
                    if key != cached {
                        cached = key;
                        slot = ground.ensure(key.0, key.1);
                    }
                    let mask = TILE as i64 - 1;
                    let mut texel = match slot {
                        Some(t) => ground.slot(t).texel(level, ((ix & mask) as usize) >> level, ((iy & mask) as usize) >> level),
                        None => outside,
                    };
                    if let Some(q) = shadow
                        && inside(q, gx, gy)
                    {
                        texel = texel.map(|t| (t as u32 * 140 / 256) as u8);
                    }
                    texel
                } else {
                    let t = (v as f64 / h as f64).clamp(0.0, 1.0);
                    [0, 1, 2].map(|i| (sky_top[i] as f64 * (1.0 - t) + sky_bottom[i] as f64 * t) as u8)
                };
                px = px.map(|p| lut[p as usize]);
                if noise > 0.0 {
                    // Two uniforms summed: triangular noise with the requested standard deviation.
                    rng ^= rng << 13;
                    rng ^= rng >> 7;
                    rng ^= rng << 17;
                    let a = (rng & 0xFFFF) as f64 / 65536.0 + ((rng >> 16) & 0xFFFF) as f64 / 65536.0 - 1.0;
                    let n = a * noise * 2.449;
                    px = px.map(|p| (p as f64 + n).round().clamp(0.0, 255.0) as u8);
                }
                row[u * 3..u * 3 + 3].copy_from_slice(&px);
            }
        }
    }

    /// Where a ground point (world) appears in the image from `base_pose`, if in front of the camera.
    pub fn project_world(&self, base_pose: &Isometry3<f64>, p: [f64; 3]) -> Option<[f64; 2]> {
        let b = base_pose.inverse_transform_point(&Point3::new(p[0], p[1], p[2]));
        self.camera.project([b.x, b.y, b.z])
    }
}

fn inside(q: &Quad, x: f64, y: f64) -> bool {
    (0..4).all(|i| {
        let a = q[i];
        let b = q[(i + 1) % 4];
        (b[0] - a[0]) * (y - a[1]) - (b[1] - a[1]) * (x - a[0]) >= 0.0
    })
}
