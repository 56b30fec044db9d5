//! The ground as a lazily generated top-down texture.
//!
//! The field is cut into tiles of 256 × 256 texels at 4 mm per texel (1.024 m square). A tile is generated the
//! first time the camera sees it: soil (two octaves of value noise around the soil colour), tyre tracks in the
//! wheel tracks, stones, the plants' shadows (when the sun shines), the plants (leaves as ellipses radiating
//! from the stem, crop and weed colours with per-plant tint), or the lab's striped bands. Each tile keeps a
//! mip pyramid (4, 8, 16, 32, 64 mm) built by 2 × 2 box filtering, so the renderer can sample far ground
//! without aliasing. Everything is a pure function of the field and its seed: the same seed gives the same
//! texels.

use crate::field::{Field, PlantKind};
use crate::rng::hash2;

/// Texel size at level 0 (m).
pub const RES_M: f64 = 0.004;
/// Texels per tile side at level 0.
pub const TILE: usize = 256;
/// Mip levels (0 = full resolution).
pub const LEVELS: usize = 5;

/// One tile's texels, level after level, as RGBX (4 bytes) in 8 × 8-texel blocks, so that both image rows
/// (which run across the field) and image columns read neighbouring texels from the same cache lines.
pub struct Tile {
    data: Vec<u8>,
    offsets: [usize; LEVELS],
}

impl Tile {
    /// The texels of level `level` (see [`block_index`]).
    #[inline]
    pub fn level(&self, level: usize) -> &[u8] {
        let side = TILE >> level;
        &self.data[self.offsets[level]..self.offsets[level] + side * side * 4]
    }

    /// The RGB of texel (i, j) of level `level` (i along x, j along y).
    #[inline]
    pub fn texel(&self, level: usize, i: usize, j: usize) -> [u8; 3] {
        let o = self.offsets[level] + block_index(TILE >> level, i, j) * 4;
        [self.data[o], self.data[o + 1], self.data[o + 2]]
    }
}

/// Index of texel (i, j) in a level of `side` texels stored in 8 × 8 blocks.
#[inline(always)]
pub fn block_index(side: usize, i: usize, j: usize) -> usize {
    (((j >> 3) * (side >> 3) + (i >> 3)) << 6) | ((j & 7) << 3) | (i & 7)
}

/// The texture of a field.
pub struct Ground {
    field: Field,
    origin: [f64; 2],
    nx: usize,
    ny: usize,
    tiles: Vec<Option<Box<Tile>>>,
    plant_buckets: Vec<Vec<u32>>,
    stone_buckets: Vec<Vec<u32>>,
    outside: [u8; 3],
    shadow: Option<[f64; 2]>,
    generated: usize,
    gain: f32,
}

/// Lattice values of [`value_noise`] over a rectangle, so a tile hashes each lattice point once instead of four
/// times per texel.
struct Lattice {
    seed: u64,
    ix0: i64,
    iy0: i64,
    nx: usize,
    vals: Vec<f32>,
}

impl Lattice {
    fn new(seed: u64, x0: f64, y0: f64, x1: f64, y1: f64) -> Self {
        let (ix0, iy0) = (x0.floor() as i64, y0.floor() as i64);
        let (ix1, iy1) = (x1.floor() as i64 + 2, y1.floor() as i64 + 2);
        let nx = (ix1 - ix0 + 1) as usize;
        let ny = (iy1 - iy0 + 1) as usize;
        let mut vals = Vec::with_capacity(nx * ny);
        for j in 0..ny as i64 {
            for i in 0..nx as i64 {
                vals.push(lattice_value(seed, ix0 + i, iy0 + j));
            }
        }
        Lattice {
            seed,
            ix0,
            iy0,
            nx,
            vals,
        }
    }

    #[inline]
    fn at(&self, ix: i64, iy: i64) -> f32 {
        let (i, j) = (ix - self.ix0, iy - self.iy0);
        if i >= 0
            && j >= 0
            && (i as usize) < self.nx
            && ((j as usize) * self.nx + i as usize) < self.vals.len()
        {
            self.vals[j as usize * self.nx + i as usize]
        } else {
            lattice_value(self.seed, ix, iy)
        }
    }

    /// The same value as `value_noise(seed, x, y)`.
    #[inline]
    #[cfg(test)]
    fn noise(&self, x: f64, y: f64) -> f32 {
        let mut row = Vec::new();
        self.row(y, &mut row);
        self.noise_in_row(&row, y, x)
    }

    /// The lattice interpolated in y at `y` for every lattice column of the rectangle, so the noise at any x
    /// of that row is one interpolation in x ([`Lattice::noise_in_row`]).
    fn row(&self, y: f64, out: &mut Vec<f32>) {
        let yf = fl(y);
        let iy = yf as i64;
        let sy = smooth((y - yf) as f32);
        out.clear();
        for i in 0..self.nx as i64 {
            let (a, b) = (self.at(self.ix0 + i, iy), self.at(self.ix0 + i, iy + 1));
            out.push(a + sy * (b - a));
        }
    }

    /// The noise at (x, y) from the row values of `y` (bit-identical to `value_noise`).
    #[inline]
    fn noise_in_row(&self, row: &[f32], y: f64, x: f64) -> f32 {
        let xf = fl(x);
        let ix = xf as i64;
        let sx = smooth((x - xf) as f32);
        let i = ix - self.ix0;
        if i >= 0 && (i as usize + 1) < row.len() {
            let (l, r) = (row[i as usize], row[i as usize + 1]);
            l + sx * (r - l)
        } else {
            // Outside the rectangle (never for the tile it was made for): the direct form.
            let yf = fl(y);
            let iy = yf as i64;
            let sy = smooth((y - yf) as f32);
            let col = |ix: i64| {
                let (a, b) = (self.at(ix, iy), self.at(ix, iy + 1));
                a + sy * (b - a)
            };
            let (l, r) = (col(ix), col(ix + 1));
            l + sx * (r - l)
        }
    }
}

/// floor() without the libm call (no SSE4.1 in the x86-64 baseline).
#[inline(always)]
fn fl(v: f64) -> f64 {
    let t = v as i64 as f64;
    if t > v { t - 1.0 } else { t }
}

/// The smoothstep weight of value noise.
#[inline(always)]
fn smooth(f: f32) -> f32 {
    f * f * (3.0 - 2.0 * f)
}

#[inline]
fn lattice_value(seed: u64, a: i64, b: i64) -> f32 {
    (hash2(seed, (a as u64) << 32 ^ (b as u64 & 0xFFFF_FFFF)) >> 40) as f32 / (1u64 << 24) as f32
}

#[cfg(test)]
fn value_noise(seed: u64, x: f64, y: f64) -> f32 {
    let (xf, yf) = (x.floor(), y.floor());
    let (ix, iy) = (xf as i64, yf as i64);
    let (fx, fy) = ((x - xf) as f32, (y - yf) as f32);
    let h = |a: i64, b: i64| {
        (hash2(seed, (a as u64) << 32 ^ (b as u64 & 0xFFFF_FFFF)) >> 40) as f32
            / (1u64 << 24) as f32
    };
    let (sx, sy) = (fx * fx * (3.0 - 2.0 * fx), fy * fy * (3.0 - 2.0 * fy));
    // Interpolated in y first, then in x (the order the tile generator's row form uses).
    let left = h(ix, iy) + sy * (h(ix, iy + 1) - h(ix, iy));
    let right = h(ix + 1, iy) + sy * (h(ix + 1, iy + 1) - h(ix + 1, iy));
    left + sx * (right - left)
}

impl Ground {
    /// The texture of `field` (nothing generated yet), with the camera's exposure × the scene's brightness
    /// `gain` applied to every texel (so the renderer does not have to, per pixel).
    pub fn new(field: Field, gain: f64) -> Self {
        let [xmin, ymin, xmax, ymax] = field.bounds;
        let side = TILE as f64 * RES_M;
        let nx = ((xmax - xmin) / side).ceil().max(1.0) as usize;
        let ny = ((ymax - ymin) / side).ceil().max(1.0) as usize;
        let mut plant_buckets = vec![Vec::new(); nx * ny];
        let mut stone_buckets = vec![Vec::new(); nx * ny];
        let l = &field.spec.lighting;
        let shadow = l.sun.then(|| {
            // Shadow of a unit height falls away from the sun.
            let az = l.sun_azimuth_deg.to_radians();
            let len = 1.0 / l.sun_elevation_deg.to_radians().tan();
            [-az.cos() * len, -az.sin() * len]
        });
        let reach = |r: f64| r + shadow.map(|s| (s[0].hypot(s[1])) * r * 0.8).unwrap_or(0.0);
        let bucket = |buckets: &mut Vec<Vec<u32>>, k: usize, x: f64, y: f64, r: f64| {
            let t0 = (((x - r - xmin) / side).floor().max(0.0)) as usize;
            let t1 = (((x + r - xmin) / side).floor().max(0.0) as usize).min(nx - 1);
            let u0 = (((y - r - ymin) / side).floor().max(0.0)) as usize;
            let u1 = (((y + r - ymin) / side).floor().max(0.0) as usize).min(ny - 1);
            for ty in u0..=u1.min(ny - 1) {
                for tx in t0..=t1 {
                    buckets[ty * nx + tx].push(k as u32);
                }
            }
        };
        for (k, p) in field.plants.iter().enumerate() {
            bucket(&mut plant_buckets, k, p.x, p.y, reach(p.radius));
        }
        for (k, s) in field.stones.iter().enumerate() {
            bucket(&mut stone_buckets, k, s.0, s.1, s.2);
        }
        let gain = gain as f32;
        let outside = field
            .spec
            .soil
            .color
            .map(|c| (c as f32 * gain).clamp(0.0, 255.0) as u8);
        Ground {
            field,
            origin: [xmin, ymin],
            nx,
            ny,
            tiles: (0..nx * ny).map(|_| None).collect(),
            plant_buckets,
            stone_buckets,
            outside,
            shadow,
            generated: 0,
            gain,
        }
    }

    /// The field.
    pub fn field(&self) -> &Field {
        &self.field
    }

    /// Tiles generated so far.
    pub fn tiles_generated(&self) -> usize {
        self.generated
    }

    /// Texture origin (m): the world position of texel (0, 0)'s corner.
    pub fn origin(&self) -> [f64; 2] {
        self.origin
    }

    /// The colour of the ground outside the generated area.
    pub fn outside_color(&self) -> [u8; 3] {
        self.outside
    }

    /// Make sure tile (tx, ty) exists (generating it on first use) and return its slot; `None` outside the
    /// field.
    #[inline]
    pub fn ensure(&mut self, tx: i64, ty: i64) -> Option<usize> {
        if tx < 0 || ty < 0 || tx as usize >= self.nx || ty as usize >= self.ny {
            return None;
        }
        let k = ty as usize * self.nx + tx as usize;
        if self.tiles[k].is_none() {
            let t = self.generate(tx as usize, ty as usize);
            self.tiles[k] = Some(Box::new(t));
            self.generated += 1;
        }
        Some(k)
    }

    /// Generate every tile overlapping the world rectangle [x0, x1] × [y0, y1].
    pub fn ensure_rect(&mut self, x0: f64, y0: f64, x1: f64, y1: f64) {
        let side = TILE as f64 * RES_M;
        let t = |v: f64, o: f64, n: usize| (((v - o) / side).floor().clamp(-1.0, n as f64)) as i64;
        for ty in t(y0, self.origin[1], self.ny)..=t(y1, self.origin[1], self.ny) {
            for tx in t(x0, self.origin[0], self.nx)..=t(x1, self.origin[0], self.nx) {
                self.ensure(tx, ty);
            }
        }
    }

    /// The tile (tx, ty) if it has been generated.
    #[inline]
    pub fn get(&self, tx: i64, ty: i64) -> Option<&Tile> {
        if tx < 0 || ty < 0 || tx as usize >= self.nx || ty as usize >= self.ny {
            return None;
        }
        self.tiles[ty as usize * self.nx + tx as usize].as_deref()
    }

    /// The tile in `slot` (from [`Ground::ensure`]).
    #[inline]
    pub fn slot(&self, slot: usize) -> &Tile {
        self.tiles[slot].as_deref().expect("slot from ensure()")
    }

    /// The tile with index (tx, ty), generated on first use; `None` outside the field.
    pub fn tile(&mut self, tx: i64, ty: i64) -> Option<&Tile> {
        let k = self.ensure(tx, ty)?;
        Some(self.slot(k))
    }

    /// The colour at world point (x, y) at mip `level` (nearest texel).
    pub fn sample(&mut self, x: f64, y: f64, level: usize) -> [u8; 3] {
        let ix = ((x - self.origin[0]) / RES_M).floor() as i64;
        let iy = ((y - self.origin[1]) / RES_M).floor() as i64;
        let outside = self.outside;
        match self.tile(ix >> 8, iy >> 8) {
            Some(t) => t.texel(
                level,
                ((ix & 255) as usize) >> level,
                ((iy & 255) as usize) >> level,
            ),
            None => outside,
        }
    }

    fn generate(&self, tx: usize, ty: usize) -> Tile {
        let f = &self.field;
        let spec = &f.spec;
        let seed = f.seed;
        let mut img = vec![0f32; TILE * TILE * 3];
        let x0 = self.origin[0] + (tx * TILE) as f64 * RES_M;
        let y0 = self.origin[1] + (ty * TILE) as f64 * RES_M;
        let soil = spec.soil.color.map(|c| c as f32);
        let tex = spec.soil.texture as f32;
        let bed = f.bed_spacing_m;
        // Soil, tyre tracks.
        let side_m = TILE as f64 * RES_M;
        let coarse = Lattice::new(
            seed,
            x0 / 0.06,
            y0 / 0.06,
            (x0 + side_m) / 0.06,
            (y0 + side_m) / 0.06,
        );
        let fine = Lattice::new(
            seed ^ 1,
            x0 / 0.012,
            y0 / 0.012,
            (x0 + side_m) / 0.012,
            (y0 + side_m) / 0.012,
        );
        let (mut crow, mut frow) = (Vec::new(), Vec::new());
        for j in 0..TILE {
            let y = y0 + (j as f64 + 0.5) * RES_M;
            coarse.row(y / 0.06, &mut crow);
            fine.row(y / 0.012, &mut frow);
            let track_dark = if spec.soil.tyre_tracks {
                // Wheel tracks at the bed edges: y = (b − ½)·bed.
                let d = ((y / bed + 0.5) - (y / bed + 0.5).round()).abs() * bed;
                if d < 0.16 { 0.82 } else { 1.0 }
            } else {
                1.0
            };
            for i in 0..TILE {
                let x = x0 + (i as f64 + 0.5) * RES_M;
                let n = 0.6 * coarse.noise_in_row(&crow, y / 0.06, x / 0.06)
                    + 0.4 * fine.noise_in_row(&frow, y / 0.012, x / 0.012)
                    - 0.5;
                let mut k = (1.0 + 2.0 * tex * n) * track_dark;
                if track_dark < 1.0 && ((x / 0.09).fract() < 0.3) {
                    k *= 0.93; // tread marks
                }
                let o = (j * TILE + i) * 3;
                img[o] = soil[0] * k;
                img[o + 1] = soil[1] * k;
                img[o + 2] = soil[2] * k;
            }
        }
        // Furrows (8.3): darker soil along the rows, a raised-cosine profile across the strip.
        if spec.furrows.enabled {
            let (half, dark) = (spec.furrows.width_m / 2.0, spec.furrows.darkness as f32);
            for row in &f.rows {
                for j in 0..TILE {
                    let y = y0 + (j as f64 + 0.5) * RES_M;
                    for i in 0..TILE {
                        let x = x0 + (i as f64 + 0.5) * RES_M;
                        if x < row.x0 || x > row.x1 {
                            continue;
                        }
                        let d = (y - row.y_at(x)).abs();
                        if d >= half {
                            continue;
                        }
                        let p = 0.5 * (1.0 + (std::f64::consts::PI * d / half).cos()) as f32;
                        let o = (j * TILE + i) * 3;
                        for v in &mut img[o..o + 3] {
                            *v *= 1.0 - dark * p;
                        }
                    }
                }
            }
        }
        let bucket = ty * self.nx + tx;
        // Stones.
        for &s in &self.stone_buckets[bucket] {
            let (sx, sy, sr, shade) = f.stones[s as usize];
            self.fill(&mut img, x0, y0, sx, sy, sr, |_, _, d2| {
                let k = shade * (0.9 + 0.2 * (1.0 - d2 as f32));
                Some([122.0 * k, 117.0 * k, 108.0 * k])
            });
        }
        // Bands (lab).
        if spec.bands.enabled {
            let b = &spec.bands;
            for row in &f.rows {
                for j in 0..TILE {
                    let y = y0 + (j as f64 + 0.5) * RES_M;
                    for i in 0..TILE {
                        let x = x0 + (i as f64 + 0.5) * RES_M;
                        if x < row.x0 || x > row.x1 || (y - row.y_at(x)).abs() > b.width_m / 2.0 {
                            continue;
                        }
                        let c = b.colors[((x / b.stripe_m).floor() as i64).rem_euclid(2) as usize];
                        let o = (j * TILE + i) * 3;
                        img[o..o + 3].copy_from_slice(&c.map(|v| v as f32));
                    }
                }
            }
        }
        // Shadows, then plants.
        if let Some(sh) = self.shadow {
            for &p in &self.plant_buckets[bucket] {
                let p = &f.plants[p as usize];
                let h = 0.8 * p.radius;
                self.fill(
                    &mut img,
                    x0,
                    y0,
                    p.x + sh[0] * h,
                    p.y + sh[1] * h,
                    p.radius * 0.9,
                    |_, _, _| Some([-0.55; 3]),
                );
            }
        }
        for &pi in &self.plant_buckets[bucket] {
            let p = f.plants[pi as usize];
            let base = match p.kind {
                PlantKind::Crop => [
                    58.0 + 12.0 * p.tint,
                    128.0 + 18.0 * p.tint,
                    38.0 + 6.0 * p.tint,
                ],
                PlantKind::Weed => [
                    84.0 + 16.0 * p.tint,
                    136.0 + 14.0 * p.tint,
                    52.0 + 10.0 * p.tint,
                ],
            };
            let n = p.leaves.max(1) as usize;
            let (leaf_a, leaf_b) = match p.kind {
                PlantKind::Crop => (0.5, 0.2),
                PlantKind::Weed => (0.5, 0.32),
            };
            let mut dirs = [(0.0f64, 0.0f64); 12];
            for (k, d) in dirs.iter_mut().enumerate().take(n) {
                let a = p.angle + std::f64::consts::TAU * k as f64 / n as f64;
                *d = (a.cos(), a.sin());
            }
            let r = p.radius;
            self.fill(&mut img, x0, y0, p.x, p.y, r, |dx, dy, _| {
                for d in dirs.iter().take(n) {
                    // Leaf k: ellipse centred at 0.5 r along its direction.
                    let u = dx * d.0 + dy * d.1 - leaf_a * r;
                    let v = -dx * d.1 + dy * d.0;
                    let e = (u / (leaf_a * r)).powi(2) + (v / (leaf_b * r)).powi(2);
                    if e <= 1.0 {
                        let shade = (0.85 + 0.3 * (u / (leaf_a * r) + 1.0) * 0.5) as f32;
                        return Some([base[0] * shade, base[1] * shade, base[2] * shade]);
                    }
                }
                None
            });
        }
        // Pack level 0 and the mip pyramid.
        let mut offsets = [0usize; LEVELS];
        let mut total = 0;
        for (l, o) in offsets.iter_mut().enumerate() {
            *o = total;
            total += (TILE >> l) * (TILE >> l) * 4;
        }
        let mut data = vec![0u8; total];
        let mut cur = img;
        let mut side = TILE;
        for (l, off) in offsets.iter().enumerate() {
            for j in 0..side {
                for i in 0..side {
                    let src = (j * side + i) * 3;
                    let dst = off + block_index(side, i, j) * 4;
                    for c in 0..3 {
                        data[dst + c] = (cur[src + c] * self.gain).clamp(0.0, 255.0) as u8;
                    }
                }
            }
            if l + 1 < LEVELS {
                let half = side / 2;
                let mut next = vec![0f32; half * half * 3];
                for j in 0..half {
                    for i in 0..half {
                        for c in 0..3 {
                            let a = |ii: usize, jj: usize| cur[(jj * side + ii) * 3 + c];
                            next[(j * half + i) * 3 + c] = 0.25
                                * (a(2 * i, 2 * j)
                                    + a(2 * i + 1, 2 * j)
                                    + a(2 * i, 2 * j + 1)
                                    + a(2 * i + 1, 2 * j + 1));
                        }
                    }
                }
                cur = next;
                side = half;
            }
        }
        Tile { data, offsets }
    }

    /// Paint the texels of this tile within radius `r` of (cx, cy): `paint(dx, dy, (d/r)²)` returns the new
    /// colour, or `[-k, _, _]` to multiply the existing colour by k (a shadow).
    #[allow(clippy::too_many_arguments)]
    fn fill(
        &self,
        img: &mut [f32],
        x0: f64,
        y0: f64,
        cx: f64,
        cy: f64,
        r: f64,
        mut paint: impl FnMut(f64, f64, f64) -> Option<[f32; 3]>,
    ) {
        let i0 = (((cx - r - x0) / RES_M).floor().max(0.0)) as usize;
        let i1 = (((cx + r - x0) / RES_M).ceil().max(0.0) as usize).min(TILE);
        let j0 = (((cy - r - y0) / RES_M).floor().max(0.0)) as usize;
        let j1 = (((cy + r - y0) / RES_M).ceil().max(0.0) as usize).min(TILE);
        for j in j0..j1 {
            let dy = y0 + (j as f64 + 0.5) * RES_M - cy;
            for i in i0..i1 {
                let dx = x0 + (i as f64 + 0.5) * RES_M - cx;
                let d2 = (dx * dx + dy * dy) / (r * r);
                if d2 > 1.0 {
                    continue;
                }
                if let Some(c) = paint(dx, dy, d2) {
                    let o = (j * TILE + i) * 3;
                    if c[0] < 0.0 {
                        let k = -c[0];
                        img[o] *= k;
                        img[o + 1] *= k;
                        img[o + 2] *= k;
                    } else {
                        img[o..o + 3].copy_from_slice(&c);
                    }
                }
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn lattice_noise_equals_direct_noise() {
        let l = Lattice::new(9, -3.3, 2.1, 1.7, 6.0);
        for k in 0..500 {
            let (x, y) = (
                -3.3 + 5.0 * (k as f64 * 0.618).fract(),
                2.1 + 3.9 * (k as f64 * 0.377).fract(),
            );
            assert_eq!(l.noise(x, y).to_bits(), value_noise(9, x, y).to_bits());
        }
        // Outside the precomputed rectangle it still answers (hashing directly).
        assert_eq!(
            l.noise(40.5, -7.25).to_bits(),
            value_noise(9, 40.5, -7.25).to_bits()
        );
    }
}
