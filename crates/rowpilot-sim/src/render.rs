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
        if !(self.exposure > 0.0
            && self.exposure.is_finite()
            && self.noise >= 0.0
            && self.noise.is_finite())
        {
            return Err((
                "camera.exposure/noise".into(),
                "exposure must be > 0 and noise >= 0".into(),
            ));
        }
        if !(1..=16).contains(&self.motion_blur_samples) {
            return Err((
                "camera.motion_blur_samples".into(),
                "must be in 1..=16".into(),
            ));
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
    /// Exposure × brightness for the sky (the ground texture has it baked in, see `Ground::new`).
    lut: [u8; 256],
    /// Per-pixel noise, already scaled to the requested standard deviation.
    noise: Vec<i8>,
    accum: Vec<u16>,
}

/// The pinhole camera (optical frame in base_link) of `spec` mounted at `link_in_base`: what the renderer
/// draws with and what the vision node maps with.
pub fn camera_model(spec: &CameraSpec, link_in_base: &Isometry3<f64>) -> PinholeCamera {
    let intrinsics = Intrinsics::from_hfov(spec.width, spec.height, spec.hfov_deg.to_radians());
    PinholeCamera {
        intrinsics,
        pose: optical_from_link(link_in_base),
    }
}

impl Renderer {
    /// A renderer for `spec` mounted at `link_in_base` (the URDF's camera_link pose in base_link).
    pub fn new(spec: CameraSpec, link_in_base: &Isometry3<f64>, brightness: f64) -> Self {
        let camera = camera_model(&spec, link_in_base);
        let k = spec.exposure * brightness;
        let mut lut = [0u8; 256];
        for (i, v) in lut.iter_mut().enumerate() {
            *v = (i as f64 * k).round().clamp(0.0, 255.0) as u8;
        }
        let amp = spec.noise / 32.0;
        let noise = NOISE
            .iter()
            .map(|n| (*n as f64 * amp).round().clamp(-127.0, 127.0) as i8)
            .collect();
        Renderer {
            spec,
            camera,
            lut,
            noise,
            accum: Vec::new(),
        }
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
            self.render_one(ground, &base_pose_at(1.0), shadow, frame, out);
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

    fn render_one(
        &self,
        ground: &mut Ground,
        base_pose: &Isometry3<f64>,
        shadow: Option<&Quad>,
        frame: u64,
        out: &mut [u8],
    ) {
        let (w, h) = (self.spec.width, self.spec.height);
        assert!(out.len() >= w * h * 3, "output buffer too small");
        let cam = base_pose * self.camera.pose;
        let c = cam.translation.vector;
        let rot = cam.rotation.to_rotation_matrix();
        let k = self.camera.intrinsics;
        let ray = |u: f64, v: f64| {
            let yv = (v - k.cy) / k.fy;
            rot * Vector3::new((u - k.cx - k.skew * yv) / k.fx, yv, 1.0)
        };
        // Ground is drawn up to MAX_RANGE_M; farther is the outside colour, rays above the horizon the sky.
        const MAX_RANGE_M: f64 = 60.0;
        let hit = |d: Vector3<f64>| -> Option<[f64; 2]> {
            if d.z >= -1e-9 || c.z <= 0.0 {
                return None;
            }
            let s = -c.z / d.z;
            let g = [c.x + s * d.x, c.y + s * d.y];
            ((g[0] - c.x).powi(2) + (g[1] - c.y).powi(2) <= MAX_RANGE_M * MAX_RANGE_M).then_some(g)
        };
        // Phase 1: generate every tile the view can touch (the footprint's bounding box, sampled on a grid).
        let (mut x0, mut y0, mut x1, mut y1) = (
            f64::INFINITY,
            f64::INFINITY,
            f64::NEG_INFINITY,
            f64::NEG_INFINITY,
        );
        for j in 0..=16 {
            for i in 0..=16 {
                if let Some(g) = hit(ray(
                    i as f64 * (w - 1) as f64 / 16.0,
                    j as f64 * (h - 1) as f64 / 16.0,
                )) {
                    x0 = x0.min(g[0]);
                    y0 = y0.min(g[1]);
                    x1 = x1.max(g[0]);
                    y1 = y1.max(g[1]);
                }
            }
        }
        if x0.is_finite() {
            ground.ensure_rect(x0 - 0.1, y0 - 0.1, x1 + 0.1, y1 + 0.1);
        }
        let ground: &Ground = ground;
        // Phase 2: pixels.
        let origin = ground.origin();
        let outside = ground.outside_color();
        let sky_top = [150.0f32, 175.0, 205.0];
        let sky_bottom = [205.0f32, 215.0, 225.0];
        let lut = &self.lut;
        let inv_res = 1.0 / RES_M;
        let mask = TILE as i64 - 1;
        let shadow_bbox = shadow.map(|q| {
            let (mut a, mut b) = ([f64::INFINITY; 2], [f64::NEG_INFINITY; 2]);
            for p in q {
                a = [a[0].min(p[0]), a[1].min(p[1])];
                b = [b[0].max(p[0]), b[1].max(p[1])];
            }
            [a[0], a[1], b[0], b[1]]
        });
        // The robot's shadow as a convex quadrilateral in the image (a projective map keeps it convex when all
        // corners are in front of the camera): each row then darkens one interval of columns.
        let project = |p: &[f64; 2]| -> Option<[f64; 2]> {
            let q = cam.inverse_transform_point(&Point3::new(p[0], p[1], 0.0));
            (q.z > 1e-6).then(|| {
                let (x, y) = (q.x / q.z, q.y / q.z);
                [k.fx * x + k.skew * y + k.cx, k.fy * y + k.cy]
            })
        };
        let shadow_px: Option<[[f64; 2]; 4]> = shadow.and_then(|q| {
            let c: Vec<[f64; 2]> = q.iter().filter_map(project).collect();
            (c.len() == 4).then(|| [c[0], c[1], c[2], c[3]])
        });
        // Only a quadrilateral that could not be projected needs the per-pixel test on the ground.
        let shadow_bbox = if shadow_px.is_some() {
            None
        } else {
            shadow_bbox
        };
        for v in 0..h {
            let row = &mut out[v * w * 3..(v + 1) * w * 3];
            let level = match (
                hit(ray(k.cx, v as f64)),
                hit(ray(k.cx + 1.0, v as f64)),
                hit(ray(k.cx, v as f64 + 1.0)),
            ) {
                (Some(a), Some(b), Some(cc)) => {
                    let fp =
                        ((a[0] - b[0]).hypot(a[1] - b[1])).max((a[0] - cc[0]).hypot(a[1] - cc[1]));
                    ((fp / RES_M).max(1.0).log2().round() as usize).min(LEVELS - 1)
                }
                _ => LEVELS - 1,
            };
            let side = TILE >> level;
            let d0 = ray(0.0, v as f64);
            let dd = ray(1.0, v as f64) - d0;
            let sky = {
                let t = (v as f32 / h as f32).clamp(0.0, 1.0);
                [0, 1, 2].map(|i| lut[(sky_top[i] * (1.0 - t) + sky_bottom[i] * t) as usize])
            };
            let tx_a = (c.x - origin[0]) * inv_res;
            let ty_a = (c.y - origin[1]) * inv_res;
            let (cz, max2) = (c.z, (MAX_RANGE_M * inv_res).powi(2));
            let mut cached = (i64::MIN, i64::MIN);
            let mut texels: Option<&[u8]> = None;
            let row_in_shadow =
                shadow_bbox.is_some_and(|b| match (hit(d0), hit(d0 + dd * (w - 1) as f64)) {
                    (Some(a), Some(e)) => {
                        !(a[0].max(e[0]) < b[0]
                            || a[0].min(e[0]) > b[2]
                            || a[1].max(e[1]) < b[1]
                            || a[1].min(e[1]) > b[3])
                    }
                    _ => true,
                });
            let nidx = (crate::rng::hash2(frame, v as u64) as usize) % (NOISE_LEN - 3 * w);
            let noise = &self.noise[..];
            // Exact texel coordinates of pixel u, or None for sky / beyond the range.
            let exact = |u: f64| -> Option<(f64, f64)> {
                let dz = d0.z + dd.z * u;
                if dz >= -1e-9 || cz <= 0.0 {
                    return None;
                }
                let s = -cz / dz * inv_res;
                let fx = tx_a + s * (d0.x + dd.x * u);
                let fy = ty_a + s * (d0.y + dd.y * u);
                ((fx - tx_a).powi(2) + (fy - ty_a).powi(2) <= max2).then_some((fx, fy))
            };
            // The depth of a ray changes along an image row only with the camera's roll: over spans of 32 pixels
            // the chord's error is far below a texel.
            // The depth of a ray changes along an image row only with the camera's roll: within a span of 128
            // pixels the perspective mapping is replaced by its chord (exact at the ends; the error is far below
            // a texel), stepped in 16.16 fixed point: no division per pixel. The span is then cut where the chord
            // crosses a tile edge (computed, not searched), and each piece is one gather loop over one tile.
            let span = 128;
            const FRAC: f64 = 65536.0;
            let mut u = 0;
            while u < w {
                let n = span.min(w - u);
                let (a, b) = (exact(u as f64), exact((u + n) as f64));
                let (Some(a), Some(b)) = (a, b) else {
                    // Sky or beyond the range at an end: pixel by pixel.
                    for pu in u..u + n {
                        let px = match exact(pu as f64) {
                            Some((fx, fy)) => {
                                let (ix, iy) = (ffloor(fx), ffloor(fy));
                                let key = (ix >> 8, iy >> 8);
                                if key != cached {
                                    cached = key;
                                    texels = ground.get(key.0, key.1).map(|t| t.level(level));
                                }
                                let mut texel = match texels {
                                    Some(t) => {
                                        let o = crate::ground::block_index(
                                            side,
                                            ((ix & mask) >> level) as usize,
                                            ((iy & mask) >> level) as usize,
                                        ) * 4;
                                        [t[o], t[o + 1], t[o + 2]]
                                    }
                                    None => outside,
                                };
                                if row_in_shadow
                                    && let Some(q) = shadow
                                    && inside(
                                        q,
                                        origin[0] + (ix as f64 + 0.5) * RES_M,
                                        origin[1] + (iy as f64 + 0.5) * RES_M,
                                    )
                                {
                                    texel = texel.map(|t| (t as u32 * 140 / 256) as u8);
                                }
                                texel
                            }
                            None => {
                                if exact_dz_is_ground(d0.z + dd.z * pu as f64, cz) {
                                    outside
                                } else {
                                    sky
                                }
                            }
                        };
                        row[pu * 3..pu * 3 + 3].copy_from_slice(&px);
                    }
                    u += n;
                    continue;
                };
                let (x0, y0) = ((a.0 * FRAC) as i64, (a.1 * FRAC) as i64);
                let (sx, sy) = (
                    ((b.0 - a.0) * FRAC / n as f64) as i64,
                    ((b.1 - a.1) * FRAC / n as f64) as i64,
                );
                let mut k = 0usize;
                while k < n {
                    let (xk, yk) = (x0 + sx * k as i64, y0 + sy * k as i64);
                    let key = (xk >> 24, yk >> 24);
                    let m = steps_in_tile(xk, sx, key.0)
                        .min(steps_in_tile(yk, sy, key.1))
                        .min((n - k) as i64)
                        .max(1) as usize;
                    let out = &mut row[(u + k) * 3..];
                    match ground.get(key.0, key.1) {
                        Some(tile) => {
                            // Coordinates relative to the tile's corner fit in 24 bits (256 texels × 16.16).
                            let p = SpanParams {
                                x0: (xk - (key.0 << 24)) as i32,
                                y0: (yk - (key.1 << 24)) as i32,
                                sx: sx as i32,
                                sy: sy as i32,
                                shift: 16 + level as u32,
                                mask: (side - 1) as u32,
                                bshift: (side >> 3).trailing_zeros(),
                            };
                            fill_span(tile.level(level), out, m, &p);
                        }
                        None => {
                            for px in out[..m * 3].chunks_exact_mut(3) {
                                px.copy_from_slice(&outside);
                            }
                        }
                    }
                    if row_in_shadow && let Some(q) = shadow {
                        // Texel centres along the chord: p(j) = p0 + j·d (m).
                        let p0 = [
                            origin[0] + (xk as f64 / FRAC + 0.5) * RES_M,
                            origin[1] + (yk as f64 / FRAC + 0.5) * RES_M,
                        ];
                        let d = [sx as f64 / FRAC * RES_M, sy as f64 / FRAC * RES_M];
                        if let Some((lo, hi)) = interval_inside(q, p0, d, m) {
                            for px in out[lo * 3..hi * 3].iter_mut() {
                                *px = (*px as u32 * 140 / 256) as u8;
                            }
                        }
                    }
                    k += m;
                }
                u += n;
            }
            if let Some(poly) = &shadow_px {
                let y = v as f64;
                let (mut lo, mut hi) = (f64::INFINITY, f64::NEG_INFINITY);
                for e in 0..4 {
                    let (p, q) = (poly[e], poly[(e + 1) % 4]);
                    if (p[1] <= y && q[1] > y) || (q[1] <= y && p[1] > y) {
                        let x = p[0] + (y - p[1]) * (q[0] - p[0]) / (q[1] - p[1]);
                        lo = lo.min(x);
                        hi = hi.max(x);
                    }
                }
                if lo <= hi {
                    let (a, b) = (
                        lo.ceil().max(0.0) as usize,
                        (hi.floor() + 1.0).clamp(0.0, w as f64) as usize,
                    );
                    for px in row[a.min(w) * 3..b.max(a.min(w)) * 3].iter_mut() {
                        *px = (*px as u32 * 140 / 256) as u8;
                    }
                }
            }
            // Sensor noise, per byte, in one vectorised pass.
            if self.spec.noise > 0.0 {
                add_noise(row, &noise[nidx..nidx + row.len()]);
            }
        }
    }

    /// Where a ground point (world) appears in the image from `base_pose`, if in front of the camera.
    pub fn project_world(&self, base_pose: &Isometry3<f64>, p: [f64; 3]) -> Option<[f64; 2]> {
        let b = base_pose.inverse_transform_point(&Point3::new(p[0], p[1], p[2]));
        self.camera.project([b.x, b.y, b.z])
    }
}

/// `row[k] = clamp(row[k] + noise[k], 0, 255)`.
fn add_noise(row: &mut [u8], noise: &[i8]) {
    let mut k = 0;
    #[cfg(target_arch = "x86_64")]
    {
        if std::arch::is_x86_feature_detected!("avx2") {
            // SAFETY: AVX2 is present.
            k = unsafe { add_noise_avx2(row, noise) };
        }
    }
    for (o, n) in row[k..].iter_mut().zip(&noise[k..]) {
        *o = o.saturating_add_signed(*n);
    }
}

/// 32 bytes at a time: unsigned + signed with saturation via the signed domain (x ^ 0x80).
///
/// # Safety
/// The CPU must support AVX2. Loads and stores stay inside `row` and `noise` (k + 32 <= both lengths).
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2")]
unsafe fn add_noise_avx2(row: &mut [u8], noise: &[i8]) -> usize {
    use std::arch::x86_64::*;
    let bias = _mm256_set1_epi8(-128);
    let n = row.len().min(noise.len());
    let mut k = 0;
    while k + 32 <= n {
        // SAFETY: k + 32 <= n <= both lengths.
        unsafe {
            let p = _mm256_loadu_si256(row.as_ptr().add(k) as *const __m256i);
            let q = _mm256_loadu_si256(noise.as_ptr().add(k) as *const __m256i);
            let v = _mm256_xor_si256(_mm256_adds_epi8(_mm256_xor_si256(p, bias), q), bias);
            _mm256_storeu_si256(row.as_mut_ptr().add(k) as *mut __m256i, v);
        }
        k += 32;
    }
    k
}

/// A span of pixels inside one tile level: 16.16 fixed-point texel coordinates relative to the tile, steps,
/// and the level's addressing.
struct SpanParams {
    x0: i32,
    y0: i32,
    sx: i32,
    sy: i32,
    shift: u32,
    mask: u32,
    bshift: u32,
}

#[inline(always)]
fn texel_index(p: &SpanParams, k: i32) -> usize {
    let i = (((p.x0 + p.sx * k) >> p.shift) as u32 & p.mask) as usize;
    let j = (((p.y0 + p.sy * k) >> p.shift) as u32 & p.mask) as usize;
    (((j >> 3) << p.bshift) + (i >> 3)) << 6 | ((j & 7) << 3) | (i & 7)
}

/// Write `n` RGB pixels of a span to `out` (which may extend beyond the span: the row's rest).
fn fill_span(t: &[u8], out: &mut [u8], n: usize, p: &SpanParams) {
    let mut k = 0usize;
    #[cfg(target_arch = "x86_64")]
    {
        if std::arch::is_x86_feature_detected!("avx2") {
            // SAFETY: AVX2 is present (checked above); see `fill_span_avx2` for the bounds argument.
            k = unsafe { fill_span_avx2(t, out, n, p) };
        }
    }
    while k < n {
        let o = texel_index(p, k as i32) * 4;
        out[k * 3..k * 3 + 3].copy_from_slice(&t[o..o + 3]);
        k += 1;
    }
}

/// Eight pixels at a time: indices in 32-bit lanes, one gather of eight RGBX texels, a byte shuffle to RGB.
/// Returns how many pixels it wrote (a multiple of 8; the caller does the rest).
///
/// # Safety
/// The CPU must support AVX2. Bounds: every index is masked into the level (`i, j ≤ mask`), so the gather
/// reads inside `t` (asserted: `t` holds (mask + 1)² texels); each iteration stores 16 + 16 bytes at
/// `out[3k..3k + 28]`, and the loop only runs while that lies inside `out`.
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2")]
unsafe fn fill_span_avx2(t: &[u8], out: &mut [u8], n: usize, p: &SpanParams) -> usize {
    use std::arch::x86_64::*;
    let side = p.mask as usize + 1;
    assert!(t.len() >= side * side * 4);
    let lanes = _mm256_setr_epi32(0, 1, 2, 3, 4, 5, 6, 7);
    let (vsx, vsy) = (_mm256_set1_epi32(p.sx), _mm256_set1_epi32(p.sy));
    let shift = _mm_cvtsi32_si128(p.shift as i32);
    let bshift = _mm_cvtsi32_si128(p.bshift as i32);
    let mask = _mm256_set1_epi32(p.mask as i32);
    let seven = _mm256_set1_epi32(7);
    let shuf = _mm256_setr_epi8(
        0, 1, 2, 4, 5, 6, 8, 9, 10, 12, 13, 14, -1, -1, -1, -1, 0, 1, 2, 4, 5, 6, 8, 9, 10, 12, 13,
        14, -1, -1, -1, -1,
    );
    let mut k = 0usize;
    while k + 8 <= n && 3 * k + 28 <= out.len() {
        let kk = _mm256_add_epi32(_mm256_set1_epi32(k as i32), lanes);
        let x = _mm256_add_epi32(_mm256_set1_epi32(p.x0), _mm256_mullo_epi32(kk, vsx));
        let y = _mm256_add_epi32(_mm256_set1_epi32(p.y0), _mm256_mullo_epi32(kk, vsy));
        let i = _mm256_and_si256(_mm256_sra_epi32(x, shift), mask);
        let j = _mm256_and_si256(_mm256_sra_epi32(y, shift), mask);
        let block = _mm256_add_epi32(
            _mm256_sll_epi32(_mm256_srli_epi32(j, 3), bshift),
            _mm256_srli_epi32(i, 3),
        );
        let idx = _mm256_or_si256(
            _mm256_slli_epi32(block, 6),
            _mm256_or_si256(
                _mm256_slli_epi32(_mm256_and_si256(j, seven), 3),
                _mm256_and_si256(i, seven),
            ),
        );
        // SAFETY: idx < side² (masked), and t holds side² texels of 4 bytes.
        let texels = unsafe { _mm256_i32gather_epi32(t.as_ptr() as *const i32, idx, 4) };
        let rgb = _mm256_shuffle_epi8(texels, shuf);
        // SAFETY: 3k + 28 <= out.len() (loop condition).
        unsafe {
            let dst = out.as_mut_ptr().add(3 * k);
            _mm_storeu_si128(dst as *mut __m128i, _mm256_castsi256_si128(rgb));
            _mm_storeu_si128(
                dst.add(12) as *mut __m128i,
                _mm256_extracti128_si256(rgb, 1),
            );
        }
        k += 8;
    }
    k
}

/// A ray with this direction z-component hits the ground (beyond the drawn range) rather than the sky.
#[inline]
fn exact_dz_is_ground(dz: f64, cz: f64) -> bool {
    dz < -1e-9 && cz > 0.0
}

/// floor() without a libm call (x86-64's baseline has no SSE4.1 round instruction).
#[inline(always)]
fn ffloor(x: f64) -> i64 {
    let i = x as i64;
    if (i as f64) > x { i - 1 } else { i }
}

const NOISE_LEN: usize = 1 << 17;

/// Zero-mean noise with standard deviation 32 (triangular), a fixed table indexed from a per-row hash.
static NOISE: std::sync::LazyLock<Vec<i8>> = std::sync::LazyLock::new(|| {
    let mut r = crate::rng::Rng::new(0x401CE, 0);
    (0..NOISE_LEN)
        .map(|_| {
            ((r.uniform() + r.uniform() - 1.0) * 32.0 * 2.449)
                .round()
                .clamp(-127.0, 127.0) as i8
        })
        .collect()
});

/// How many steps from `x` (16.16 fixed point, tile edges every 2²⁴) with step `s` stay in tile `key`.
#[inline(always)]
fn steps_in_tile(x: i64, s: i64, key: i64) -> i64 {
    if s > 0 {
        let edge = (key + 1) << 24;
        (edge - x + s - 1) / s
    } else if s < 0 {
        (x - (key << 24)) / (-s) + 1
    } else {
        i64::MAX
    }
}

/// The pixels `j` in `0..m` whose ground point `p0 + j·d` is inside the convex quad `q` (the same
/// half-planes as [`inside`]), as a range; `None` if empty.
fn interval_inside(q: &Quad, p0: [f64; 2], d: [f64; 2], m: usize) -> Option<(usize, usize)> {
    let (mut lo, mut hi) = (0.0f64, (m - 1) as f64);
    for i in 0..4 {
        let (a, b) = (q[i], q[(i + 1) % 4]);
        let e = [b[0] - a[0], b[1] - a[1]];
        // f(j) = e × (p0 + j·d − a) = f0 + j·f1 ≥ 0.
        let f0 = e[0] * (p0[1] - a[1]) - e[1] * (p0[0] - a[0]);
        let f1 = e[0] * d[1] - e[1] * d[0];
        if f1 > 0.0 {
            lo = lo.max(-f0 / f1);
        } else if f1 < 0.0 {
            hi = hi.min(-f0 / f1);
        } else if f0 < 0.0 {
            return None;
        }
    }
    let (lo, hi) = (lo.ceil(), hi.floor());
    (lo <= hi).then(|| (lo as usize, (hi as usize + 1).min(m)))
}

fn inside(q: &Quad, x: f64, y: f64) -> bool {
    (0..4).all(|i| {
        let a = q[i];
        let b = q[(i + 1) % 4];
        (b[0] - a[0]) * (y - a[1]) - (b[1] - a[1]) * (x - a[0]) >= 0.0
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn shadow_interval_equals_the_per_point_test() {
        let q: Quad = [[0.0, 0.0], [1.0, 0.2], [0.9, 1.1], [-0.1, 0.8]];
        let mut r = crate::rng::Rng::new(5, 6);
        for _ in 0..2000 {
            let mut f = || (r.next_u64() % 10_000) as f64 / 10_000.0 * 3.0 - 1.0;
            let (p0, d, m) = (
                [f(), f()],
                [f() * 0.05, f() * 0.05],
                1 + (f() + 1.0) as usize * 40,
            );
            let want: Vec<usize> = (0..m)
                .filter(|&j| inside(&q, p0[0] + j as f64 * d[0], p0[1] + j as f64 * d[1]))
                .collect();
            let got: Vec<usize> = match interval_inside(&q, p0, d, m) {
                Some((a, b)) => (a..b).collect(),
                None => vec![],
            };
            assert_eq!(got, want, "{p0:?} {d:?} {m}");
        }
    }

    #[test]
    fn steps_in_tile_are_exact() {
        for &(x, s) in &[
            (5i64, 3i64),
            ((1 << 24) - 1, 1),
            (3 << 24, -7),
            (-5, -1),
            (-(1 << 24), 1 << 20),
            (7, 0),
        ] {
            let key = x >> 24;
            let m = steps_in_tile(x, s, key);
            if s == 0 {
                assert_eq!(m, i64::MAX);
                continue;
            }
            assert_eq!((x + s * (m - 1)) >> 24, key);
            assert_ne!((x + s * m) >> 24, key);
        }
    }

    #[test]
    fn vector_noise_equals_scalar_noise() {
        let mut r = crate::rng::Rng::new(3, 4);
        let row: Vec<u8> = (0..1000).map(|_| (r.next_u64() % 256) as u8).collect();
        let noise: Vec<i8> = (0..1000)
            .map(|_| (r.next_u64() % 256) as u8 as i8)
            .collect();
        let mut a = row.clone();
        add_noise(&mut a, &noise);
        let b: Vec<u8> = row
            .iter()
            .zip(&noise)
            .map(|(o, n)| (*o as i16 + *n as i16).clamp(0, 255) as u8)
            .collect();
        assert_eq!(a, b);
    }

    #[test]
    fn vector_span_equals_scalar_span() {
        let side = 64usize;
        let t: Vec<u8> = (0..side * side * 4).map(|k| (k * 7 % 251) as u8).collect();
        let mut r = crate::rng::Rng::new(1, 2);
        for _ in 0..200 {
            let p = SpanParams {
                x0: r.range(0.0, 255.0 * 65536.0) as i32,
                y0: r.range(0.0, 255.0 * 65536.0) as i32,
                sx: r.range(-3.0 * 65536.0, 3.0 * 65536.0) as i32,
                sy: r.range(-3.0 * 65536.0, 3.0 * 65536.0) as i32,
                shift: 18,
                mask: (side - 1) as u32,
                bshift: (side >> 3).trailing_zeros(),
            };
            let n = 1 + (r.next_u64() % 40) as usize;
            let mut fast = vec![0u8; 3 * n + 30];
            fill_span(&t, &mut fast, n, &p);
            let mut slow = vec![0u8; 3 * n + 30];
            for k in 0..n {
                let o = texel_index(&p, k as i32) * 4;
                slow[k * 3..k * 3 + 3].copy_from_slice(&t[o..o + 3]);
            }
            assert_eq!(&fast[..3 * n], &slow[..3 * n]);
        }
    }
}
