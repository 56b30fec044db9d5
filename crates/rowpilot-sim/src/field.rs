//! Procedurally generated fields from a TOML spec plus a seed (thesis 5.1.2 patched real images together; we
//! generate them, so every field is different, labelled and reproducible).
//!
//! A field is a set of **beds** between tractor wheel tracks (bed spacing = the robot's track unless set), each
//! with `rows_per_bed` crop rows; the robot follows each bed's middle row. Rows start at x = 0 and run along +x
//! for `row_length_m`; beds are stacked along +y (bed 0 at y = 0), so a left turn at the end of bed 0 goes to
//! bed 1. Around the rows is a headland. Plants (spacing, jitter, size by growth stage from seedling to closed
//! canopy, leaves), gaps, weeds, stones, tyre tracks, row curvature, the lab's cordoning bands (chapter 7),
//! soil colour and texture and the lighting are all in the spec.
//!
//! Presets: [`FieldSpec::preset`] `carrot` (chapters 5–6), `lab` (red/white bands on a floor, chapter 7),
//! `tiny` (early-May carrots, chapter 8), `weedy`, `curved`. The same presets ship as TOML files in
//! `sim-assets/fields/`. Unknown keys are errors that name the file and the key.

use crate::rng::Rng;
use std::path::Path;

/// Plants along the rows.
#[derive(Clone, Debug, PartialEq, serde::Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct PlantSpec {
    /// Mean distance between plants along a row (m).
    pub spacing_m: f64,
    /// Relative jitter of that spacing (0–1).
    pub spacing_jitter: f64,
    /// Standard deviation of a plant's offset across the row (m).
    pub lateral_jitter_m: f64,
    /// Growth stage: 0 = seedling (≈ 1 cm), 1 = closed canopy (≈ 10 cm radius).
    pub growth: f64,
    /// Relative standard deviation of plant size.
    pub size_variation: f64,
    /// Probability per metre that a gap starts.
    pub gaps_per_m: f64,
    /// Gap length range (m).
    pub gap_length_m: [f64; 2],
    /// Number of leaves range.
    pub leaves: [u32; 2],
}

impl Default for PlantSpec {
    fn default() -> Self {
        PlantSpec {
            spacing_m: 0.05,
            spacing_jitter: 0.4,
            lateral_jitter_m: 0.008,
            growth: 0.45,
            size_variation: 0.3,
            gaps_per_m: 0.05,
            gap_length_m: [0.15, 0.5],
            leaves: [3, 6],
        }
    }
}

/// Weeds, uniformly scattered.
#[derive(Clone, Debug, PartialEq, serde::Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct WeedSpec {
    /// Weeds per square metre.
    pub per_m2: f64,
    /// Radius range (m).
    pub radius_m: [f64; 2],
}

impl Default for WeedSpec {
    fn default() -> Self {
        WeedSpec {
            per_m2: 3.0,
            radius_m: [0.01, 0.04],
        }
    }
}

/// The ground.
#[derive(Clone, Debug, PartialEq, serde::Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct SoilSpec {
    /// Mean soil colour (sRGB 0–255).
    pub color: [u8; 3],
    /// Texture contrast (0 = flat colour).
    pub texture: f64,
    /// Stones per square metre.
    pub stones_per_m2: f64,
    /// Darker compacted tyre tracks in the wheel tracks.
    pub tyre_tracks: bool,
}

impl Default for SoilSpec {
    fn default() -> Self {
        SoilSpec {
            color: [112, 84, 62],
            texture: 0.18,
            stones_per_m2: 4.0,
            tyre_tracks: true,
        }
    }
}

/// Light.
#[derive(Clone, Debug, PartialEq, serde::Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct LightingSpec {
    /// Direct sun (shadows) or overcast.
    pub sun: bool,
    /// Overall brightness factor.
    pub brightness: f64,
    /// Direction the sunlight comes from, degrees from +x counter-clockwise.
    pub sun_azimuth_deg: f64,
    /// Sun elevation (degrees).
    pub sun_elevation_deg: f64,
    /// Draw the robot's own shadow.
    pub robot_shadow: bool,
}

impl Default for LightingSpec {
    fn default() -> Self {
        LightingSpec {
            sun: true,
            brightness: 1.0,
            sun_azimuth_deg: 200.0,
            sun_elevation_deg: 40.0,
            robot_shadow: true,
        }
    }
}

/// Row shape.
#[derive(Clone, Debug, PartialEq, serde::Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct CurvatureSpec {
    /// Lateral amplitude of the rows' sine wave (m); 0 = straight.
    pub amplitude_m: f64,
    /// Its wavelength along the rows (m).
    pub wavelength_m: f64,
}

impl Default for CurvatureSpec {
    fn default() -> Self {
        CurvatureSpec {
            amplitude_m: 0.0,
            wavelength_m: 30.0,
        }
    }
}

/// The lab's cordoning bands (chapter 7): rows drawn as red/white striped tape instead of plants.
#[derive(Clone, Debug, PartialEq, serde::Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct BandSpec {
    /// Bands instead of plants.
    pub enabled: bool,
    /// Tape width (m).
    pub width_m: f64,
    /// Length of one stripe (m).
    pub stripe_m: f64,
    /// The two stripe colours.
    pub colors: [[u8; 3]; 2],
}

impl Default for BandSpec {
    fn default() -> Self {
        BandSpec {
            enabled: false,
            width_m: 0.05,
            stripe_m: 0.1,
            colors: [[205, 30, 35], [235, 235, 230]],
        }
    }
}

/// Furrows (thesis 8.3): each row lies in a darker strip of soil, because the ridges on both sides catch more
/// light. For a field with almost no visible plants; the vision node then needs the dark-rows evidence (8.1).
#[derive(Clone, Debug, PartialEq, serde::Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct FurrowSpec {
    /// Darker strips along the rows.
    pub enabled: bool,
    /// Strip width (m).
    pub width_m: f64,
    /// Darkening at the strip's centre (0–1), falling off as a raised cosine to its edges.
    pub darkness: f64,
}

impl Default for FurrowSpec {
    fn default() -> Self {
        FurrowSpec {
            enabled: false,
            width_m: 0.07,
            darkness: 0.3,
        }
    }
}

/// A field description. Every key is optional (the defaults are the `carrot` preset).
#[derive(Clone, Debug, PartialEq, serde::Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct FieldSpec {
    /// Name (for reports).
    pub name: String,
    /// Number of beds (= rows the robot follows).
    pub beds: u32,
    /// Crop rows per bed (odd: the robot follows the middle one).
    pub rows_per_bed: u32,
    /// Distance between bed centres (m); default = the robot's track.
    pub bed_spacing_m: Option<f64>,
    /// Distance between rows within a bed (m).
    pub row_spacing_m: f64,
    /// Row length (m).
    pub row_length_m: f64,
    /// Headland around the rows (m).
    pub headland_m: f64,
    /// Plants.
    pub plants: PlantSpec,
    /// Weeds.
    pub weeds: WeedSpec,
    /// Ground.
    pub soil: SoilSpec,
    /// Light.
    pub lighting: LightingSpec,
    /// Row curvature.
    pub curvature: CurvatureSpec,
    /// Lab bands.
    pub bands: BandSpec,
    /// Darker furrows along the rows (thesis 8.3).
    pub furrows: FurrowSpec,
}

impl Default for FieldSpec {
    fn default() -> Self {
        FieldSpec {
            name: "carrot".into(),
            beds: 3,
            rows_per_bed: 3,
            bed_spacing_m: None,
            row_spacing_m: 0.2,
            row_length_m: 12.0,
            headland_m: 5.0,
            plants: PlantSpec::default(),
            weeds: WeedSpec::default(),
            soil: SoilSpec::default(),
            lighting: LightingSpec::default(),
            curvature: CurvatureSpec::default(),
            bands: BandSpec::default(),
            furrows: FurrowSpec::default(),
        }
    }
}

/// Why a field spec was refused.
#[derive(Debug, thiserror::Error)]
pub enum FieldError {
    /// Unreadable, malformed or out-of-range file content (names the file, line and key).
    #[error(transparent)]
    Spec(#[from] rowpilot_config::ConfigError),
    /// Unknown preset name.
    #[error(
        "unknown field `{0}` (presets: carrot, lab, tiny, weedy, curved, furrows; or a path to a .toml file)"
    )]
    UnknownPreset(String),
}

impl rowpilot_config::Validate for FieldSpec {
    fn validate(&self) -> Result<(), (String, String)> {
        FieldSpec::validate(self)
    }
}

/// The names of the presets.
pub const PRESETS: [&str; 6] = ["carrot", "lab", "tiny", "weedy", "curved", "furrows"];

impl FieldSpec {
    /// The thesis's 6.2 test field: one bright green line along y = 0 on plain soil, no weeds, stones, tyre
    /// tracks or sun (Table 6.1, Fig. 6.4).
    pub fn green_line() -> Self {
        FieldSpec {
            name: "green-line".into(),
            beds: 1,
            rows_per_bed: 1,
            row_length_m: 40.0,
            headland_m: 8.0,
            weeds: WeedSpec {
                per_m2: 0.0,
                ..Default::default()
            },
            soil: SoilSpec {
                color: [120, 110, 100],
                texture: 0.05,
                stones_per_m2: 0.0,
                tyre_tracks: false,
            },
            lighting: LightingSpec {
                sun: false,
                ..Default::default()
            },
            bands: BandSpec {
                enabled: true,
                width_m: 0.05,
                stripe_m: 1.0,
                colors: [[40, 200, 40], [40, 200, 40]],
            },
            ..FieldSpec::default()
        }
    }

    /// A preset by name.
    pub fn preset(name: &str) -> Result<Self, FieldError> {
        let base = FieldSpec::default();
        Ok(match name {
            "carrot" => base,
            "lab" => FieldSpec {
                name: "lab".into(),
                rows_per_bed: 3,
                row_spacing_m: 0.2,
                row_length_m: 6.0,
                headland_m: 4.0,
                weeds: WeedSpec {
                    per_m2: 0.0,
                    ..Default::default()
                },
                soil: SoilSpec {
                    color: [150, 150, 145],
                    texture: 0.05,
                    stones_per_m2: 0.0,
                    tyre_tracks: false,
                },
                lighting: LightingSpec {
                    sun: false,
                    ..Default::default()
                },
                bands: BandSpec {
                    enabled: true,
                    ..Default::default()
                },
                ..base
            },
            "tiny" => FieldSpec {
                name: "tiny".into(),
                plants: PlantSpec {
                    growth: 0.05,
                    size_variation: 0.4,
                    gaps_per_m: 0.15,
                    ..Default::default()
                },
                weeds: WeedSpec {
                    per_m2: 6.0,
                    radius_m: [0.005, 0.02],
                },
                ..base
            },
            "weedy" => FieldSpec {
                name: "weedy".into(),
                weeds: WeedSpec {
                    per_m2: 60.0,
                    radius_m: [0.01, 0.05],
                },
                ..base
            },
            "curved" => FieldSpec {
                name: "curved".into(),
                curvature: CurvatureSpec {
                    amplitude_m: 0.4,
                    wavelength_m: 24.0,
                },
                row_length_m: 16.0,
                ..base
            },
            // Thesis 8.3: the Rygge carrot field in early May, recreated: the plants are too small to see, the
            // rows are the darker furrows; rows closer together than in the lab.
            "furrows" => FieldSpec {
                name: "furrows".into(),
                row_spacing_m: 0.15,
                plants: PlantSpec {
                    growth: 0.003,
                    size_variation: 0.4,
                    ..Default::default()
                },
                weeds: WeedSpec {
                    per_m2: 0.0,
                    ..Default::default()
                },
                soil: SoilSpec {
                    tyre_tracks: false,
                    ..Default::default()
                },
                lighting: LightingSpec {
                    sun: false,
                    ..Default::default()
                },
                furrows: FurrowSpec {
                    enabled: true,
                    ..Default::default()
                },
                ..base
            },
            other => return Err(FieldError::UnknownPreset(other.into())),
        })
    }

    /// A preset name or a TOML file path.
    pub fn from_name_or_path(s: &str) -> Result<Self, FieldError> {
        if PRESETS.contains(&s) {
            return Self::preset(s);
        }
        if s.ends_with(".toml") || Path::new(s).exists() {
            return Self::load(Path::new(s));
        }
        Err(FieldError::UnknownPreset(s.into()))
    }

    /// Read a TOML field file.
    pub fn load(path: &Path) -> Result<Self, FieldError> {
        Ok(rowpilot_config::load_validated(path)?)
    }

    /// Parse TOML text; `file` names it in messages (`file:line:col: key `a.b`: reason`).
    pub fn from_toml(text: &str, file: &str) -> Result<Self, FieldError> {
        Ok(rowpilot_config::from_str_validated(text, file)?)
    }

    /// Range checks; the error names the key.
    pub fn validate(&self) -> Result<(), (String, String)> {
        let pos = |k: &str, v: f64| {
            if v.is_finite() && v > 0.0 {
                Ok(())
            } else {
                Err((k.to_string(), "must be a number > 0".to_string()))
            }
        };
        let nonneg = |k: &str, v: f64| {
            if v.is_finite() && v >= 0.0 {
                Ok(())
            } else {
                Err((k.to_string(), "must be a number >= 0".to_string()))
            }
        };
        if self.beds == 0 || self.beds > 200 {
            return Err(("beds".into(), "must be in 1..=200".into()));
        }
        if self.rows_per_bed.is_multiple_of(2) || self.rows_per_bed > 15 {
            return Err((
                "rows_per_bed".into(),
                "must be odd (the robot follows the middle row) and <= 15".into(),
            ));
        }
        if let Some(b) = self.bed_spacing_m {
            pos("bed_spacing_m", b)?;
        }
        pos("row_spacing_m", self.row_spacing_m)?;
        pos("row_length_m", self.row_length_m)?;
        if self.row_length_m > 2000.0 {
            return Err(("row_length_m".into(), "must be <= 2000".into()));
        }
        nonneg("headland_m", self.headland_m)?;
        pos("plants.spacing_m", self.plants.spacing_m)?;
        if !(0.0..=1.0).contains(&self.plants.growth) {
            return Err(("plants.growth".into(), "must be in [0, 1]".into()));
        }
        if !(0.0..=0.9).contains(&self.plants.spacing_jitter) {
            return Err(("plants.spacing_jitter".into(), "must be in [0, 0.9]".into()));
        }
        nonneg("plants.lateral_jitter_m", self.plants.lateral_jitter_m)?;
        nonneg("plants.size_variation", self.plants.size_variation)?;
        nonneg("plants.gaps_per_m", self.plants.gaps_per_m)?;
        if !(self.plants.gap_length_m[0] >= 0.0
            && self.plants.gap_length_m[1] >= self.plants.gap_length_m[0])
        {
            return Err((
                "plants.gap_length_m".into(),
                "must be [min, max] with 0 <= min <= max".into(),
            ));
        }
        if self.plants.leaves[0] == 0
            || self.plants.leaves[1] < self.plants.leaves[0]
            || self.plants.leaves[1] > 12
        {
            return Err((
                "plants.leaves".into(),
                "must be [min, max] with 1 <= min <= max <= 12".into(),
            ));
        }
        nonneg("weeds.per_m2", self.weeds.per_m2)?;
        if self.weeds.per_m2 > 1000.0 {
            return Err(("weeds.per_m2".into(), "must be <= 1000".into()));
        }
        if !(self.weeds.radius_m[0] > 0.0 && self.weeds.radius_m[1] >= self.weeds.radius_m[0]) {
            return Err((
                "weeds.radius_m".into(),
                "must be [min, max] with 0 < min <= max".into(),
            ));
        }
        nonneg("soil.texture", self.soil.texture)?;
        nonneg("soil.stones_per_m2", self.soil.stones_per_m2)?;
        pos("lighting.brightness", self.lighting.brightness)?;
        if !(5.0..=90.0).contains(&self.lighting.sun_elevation_deg) {
            return Err((
                "lighting.sun_elevation_deg".into(),
                "must be in [5, 90]".into(),
            ));
        }
        nonneg("curvature.amplitude_m", self.curvature.amplitude_m)?;
        pos("curvature.wavelength_m", self.curvature.wavelength_m)?;
        pos("bands.width_m", self.bands.width_m)?;
        pos("furrows.width_m", self.furrows.width_m)?;
        if !(0.0..=1.0).contains(&self.furrows.darkness) {
            return Err(("furrows.darkness".into(), "must be in [0, 1]".into()));
        }
        pos("bands.stripe_m", self.bands.stripe_m)?;
        Ok(())
    }
}

/// What a plant is.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum PlantKind {
    /// A crop plant of a row.
    Crop,
    /// A weed.
    Weed,
}

/// One plant.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Plant {
    /// Position (m, world).
    pub x: f64,
    /// Position (m, world).
    pub y: f64,
    /// Radius of its canopy (m).
    pub radius: f64,
    /// Orientation of the first leaf (rad).
    pub angle: f64,
    /// Number of leaves.
    pub leaves: u32,
    /// Colour variation in [−1, 1].
    pub tint: f32,
    /// Crop or weed.
    pub kind: PlantKind,
    /// Index of its row (crops).
    pub row: u32,
}

/// One crop row's centre line.
#[derive(Clone, Debug, PartialEq)]
pub struct Row {
    /// Bed index.
    pub bed: u32,
    /// The bed's middle row (the one the robot follows).
    pub followed: bool,
    /// Lateral position at x = 0 before curvature (m).
    pub y0: f64,
    /// Start and end along x (m).
    pub x0: f64,
    /// End (m).
    pub x1: f64,
    /// Curvature amplitude (m) and wavenumber (rad/m).
    pub amp: f64,
    /// Wavenumber (rad/m).
    pub k: f64,
}

impl Row {
    /// Centre line y at x.
    pub fn y_at(&self, x: f64) -> f64 {
        self.y0 + self.amp * (self.k * x).sin()
    }
    /// Direction of the centre line at x (rad).
    pub fn heading_at(&self, x: f64) -> f64 {
        (self.amp * self.k * (self.k * x).cos()).atan()
    }
}

/// A generated field.
#[derive(Clone, Debug)]
pub struct Field {
    /// The spec.
    pub spec: FieldSpec,
    /// The seed.
    pub seed: u64,
    /// Bed spacing used (m).
    pub bed_spacing_m: f64,
    /// Every crop row.
    pub rows: Vec<Row>,
    /// Every plant (crops first, then weeds).
    pub plants: Vec<Plant>,
    /// Stones (x, y, radius, shade).
    pub stones: Vec<(f64, f64, f64, f32)>,
    /// Bounds [xmin, ymin, xmax, ymax] of the generated area (m).
    pub bounds: [f64; 4],
}

impl Field {
    /// Generate a field for a robot with `track_m` (bed spacing default).
    pub fn generate(spec: &FieldSpec, seed: u64, track_m: f64) -> Field {
        let bed = spec.bed_spacing_m.unwrap_or(track_m);
        let mut rng = Rng::new(seed, 0xF1E1D);
        let (amp, k) = if spec.curvature.amplitude_m > 0.0 {
            (
                spec.curvature.amplitude_m,
                std::f64::consts::TAU / spec.curvature.wavelength_m,
            )
        } else {
            (0.0, 0.0)
        };
        let mut rows = vec![];
        let n = spec.rows_per_bed as i32;
        for b in 0..spec.beds {
            for r in 0..n {
                let off = (r - (n - 1) / 2) as f64 * spec.row_spacing_m;
                rows.push(Row {
                    bed: b,
                    followed: r == (n - 1) / 2,
                    y0: b as f64 * bed + off,
                    x0: 0.0,
                    x1: spec.row_length_m,
                    amp,
                    k,
                });
            }
        }
        let p = &spec.plants;
        let r_mean = 0.01 + 0.09 * p.growth;
        let mut plants = vec![];
        if !spec.bands.enabled {
            for (ri, row) in rows.iter().enumerate() {
                let mut x = row.x0 + rng.range(0.0, p.spacing_m);
                while x <= row.x1 {
                    if rng.uniform() < p.gaps_per_m * p.spacing_m {
                        x += rng.range(p.gap_length_m[0], p.gap_length_m[1]);
                        continue;
                    }
                    let radius = (r_mean * (1.0 + p.size_variation * rng.normal()))
                        .clamp(0.3 * r_mean, 2.5 * r_mean);
                    plants.push(Plant {
                        x,
                        y: row.y_at(x) + p.lateral_jitter_m * rng.normal(),
                        radius,
                        angle: rng.range(0.0, std::f64::consts::TAU),
                        leaves: p.leaves[0]
                            + (rng.next_u64() % (p.leaves[1] - p.leaves[0] + 1) as u64) as u32,
                        tint: rng.range(-1.0, 1.0) as f32,
                        kind: PlantKind::Crop,
                        row: ri as u32,
                    });
                    x += p.spacing_m * (1.0 + p.spacing_jitter * rng.range(-1.0, 1.0));
                }
            }
        }
        let xmin = -spec.headland_m;
        let xmax = spec.row_length_m + spec.headland_m;
        let ymin = -bed / 2.0 - spec.headland_m.min(3.0);
        let ymax = (spec.beds as f64 - 0.5) * bed + spec.headland_m.min(3.0);
        let area = (spec.row_length_m + 0.5) * (spec.beds as f64 * bed);
        let nweeds = rng.poisson(spec.weeds.per_m2 * area);
        for _ in 0..nweeds {
            plants.push(Plant {
                x: rng.range(-0.25, spec.row_length_m + 0.25),
                y: rng.range(-bed / 2.0, (spec.beds as f64 - 0.5) * bed),
                radius: rng.range(spec.weeds.radius_m[0], spec.weeds.radius_m[1]),
                angle: rng.range(0.0, std::f64::consts::TAU),
                leaves: 2 + (rng.next_u64() % 7) as u32,
                tint: rng.range(-1.0, 1.0) as f32,
                kind: PlantKind::Weed,
                row: u32::MAX,
            });
        }
        let nstones = rng.poisson(spec.soil.stones_per_m2 * (xmax - xmin) * (ymax - ymin));
        let stones = (0..nstones)
            .map(|_| {
                (
                    rng.range(xmin, xmax),
                    rng.range(ymin, ymax),
                    rng.range(0.008, 0.03),
                    rng.range(0.7, 1.2) as f32,
                )
            })
            .collect();
        Field {
            spec: spec.clone(),
            seed,
            bed_spacing_m: bed,
            rows,
            plants,
            stones,
            bounds: [xmin, ymin, xmax, ymax],
        }
    }

    /// The followed (middle) row of each bed, in bed order.
    pub fn followed_rows(&self) -> impl Iterator<Item = &Row> {
        self.rows.iter().filter(|r| r.followed)
    }

    /// The start pose of the robot: in bed 0, `before_m` before the row start, facing along the rows.
    pub fn start_pose(&self, before_m: f64) -> rowpilot_core::Pose2 {
        let r = self
            .followed_rows()
            .next()
            .expect("a field has at least one bed");
        rowpilot_core::Pose2::new(r.x0 - before_m, r.y_at(r.x0 - before_m), r.heading_at(r.x0))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn presets_generate_deterministically() {
        for name in PRESETS {
            let spec = FieldSpec::preset(name).unwrap();
            spec.validate().unwrap();
            let a = Field::generate(&spec, 7, 0.985);
            let b = Field::generate(&spec, 7, 0.985);
            assert_eq!(a.plants, b.plants, "{name}");
            let c = Field::generate(&spec, 8, 0.985);
            if !spec.bands.enabled {
                assert_ne!(
                    a.plants, c.plants,
                    "{name}: another seed gives another field"
                );
            }
            assert_eq!(a.followed_rows().count(), spec.beds as usize);
        }
    }

    #[test]
    fn bad_specs_name_the_key() {
        let e = FieldSpec::from_toml("beds = 3\nrows_per_bed = 2\n", "f.toml").unwrap_err();
        assert_eq!(
            e.to_string(),
            "f.toml: key `rows_per_bed`: must be odd (the robot follows the middle row) and <= 15"
        );
        let e = FieldSpec::load(Path::new("/nonexistent/field.toml")).unwrap_err();
        assert!(
            e.to_string()
                .starts_with("/nonexistent/field.toml: cannot read"),
            "{e}"
        );
        let e = FieldSpec::from_toml("[plants]\ngrowht = 0.5\n", "f.toml").unwrap_err();
        assert!(
            e.to_string().starts_with("f.toml:2:1: key `plants.growht`"),
            "{e}"
        );
        let e = FieldSpec::from_toml("[plants]\ngrowth = \"big\"\n", "f.toml").unwrap_err();
        assert!(e.to_string().contains("plants.growth"), "{e}");
        assert!(matches!(
            FieldSpec::from_name_or_path("potato"),
            Err(FieldError::UnknownPreset(_))
        ));
    }
}
