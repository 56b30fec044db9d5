//! The thesis's row detectors, Method 1 and Method 2 (section 5.5), on a binary plant mask.
//!
//! Mask: excess green averaged over cells, Otsu threshold, morphological closing (5.4, Fig. 5.13 image 5).
//!
//! **Method 1** (5.5): (1) probabilistic Hough segments, strongest first; (2) the strongest unclassified segment
//! l₁ opens a class, and every unclassified segment whose line passes within `class_dist` of l₁'s midpoint and
//! whose angle differs by less than `class_angle_deg` joins it; (3–4) repeat until all are classified; (5) fewer
//! than `rows` classes → no row; otherwise the `rows` classes with the most segments; (6) the strongest segment of
//! each; (7) the middle one by the mean x of its end points.
//!
//! **Method 2** (5.5.1): Method 1's middle line, then an ordinary least-squares fit x = a·y + b (eq. 2.27) of the
//! mask pixels within `band` of it.
//!
//! The thesis ran them on the bird's-eye image; they work on any image in which the rows are roughly straight,
//! so they are also scored directly on camera images. Pure noise is "no rows" before any of it, as for our
//! detector (`min_structure`).

use crate::hough::{Hough, HoughConfig, HoughSegment};
use crate::image::{GrayImage, RgbView};
use crate::lines::{Segment, fit_x_of_y};
use crate::morphology::Morphology;
use crate::plants::ExgGrid;
use crate::vp::Detection;

/// Method 1 or Method 2.
#[derive(Clone, Copy, Debug, PartialEq, Eq, serde::Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum ThesisMethod {
    /// Hough → classes → middle class.
    Method1,
    /// Method 1 → band → least squares.
    Method2,
}

/// Parameters of Methods 1 and 2; lengths are fractions of the image width unless noted.
#[derive(Clone, Debug, PartialEq, serde::Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct ThesisConfig {
    /// Cells across the shorter image side for the mask.
    pub cells_across: usize,
    /// Lowest ExG threshold.
    pub min_exg: i32,
    /// Closing kernel (cells).
    pub close_cells: usize,
    /// Hough votes needed.
    pub hough_threshold: u32,
    /// Shortest Hough segment (fraction of the height).
    pub min_length: f64,
    /// Largest gap bridged (fraction of the height).
    pub max_gap: f64,
    /// Class distance (fraction of the width).
    pub class_dist: f64,
    /// Class angle (degrees).
    pub class_angle_deg: f64,
    /// Number of rows to find; the middle one is followed.
    pub rows: usize,
    /// Method 2's band half-width (fraction of the width).
    pub band: f64,
    /// What marks a row: `exg` (green plants, default), `histogram` (backprojection of the reference histogram
    /// given to `set_histogram`, 2.5/5.4) or `dark_rows` (furrows, eq. 8.1, thesis 8.3).
    pub evidence: crate::plants::Evidence,
    /// Dark rows: the box of the adaptive mean, as a fraction of the shorter side.
    pub dark_kernel_frac: f64,
    /// Dark rows: C_o of (8.1), grey levels a cell must be darker than its surroundings by.
    pub dark_offset: f64,
    /// The region of interest (`crate::roi`): the mask is cleared outside it (the thesis's crop, 5.5, Fig.
    /// 5.13 image 3); the whole image by default.
    pub roi: crate::roi::Roi,
    /// Pure noise is "no rows": the image's structure ([`crate::vp::structure`]) must reach this in grey or
    /// twice this in ExG, as for our detector (`VpConfig::min_structure`, 0.2; 0 turns it off).
    pub min_structure: f64,
}

impl Default for ThesisConfig {
    fn default() -> Self {
        ThesisConfig {
            cells_across: 128,
            min_exg: 10,
            close_cells: 3,
            hough_threshold: 15,
            min_length: 0.2,
            max_gap: 0.05,
            class_dist: 0.05,
            class_angle_deg: 10.0,
            rows: 3,
            band: 0.04,
            evidence: crate::plants::Evidence::Exg,
            dark_kernel_frac: 0.3,
            dark_offset: 10.0,
            roi: crate::roi::Roi::FULL,
            min_structure: 0.2,
        }
    }
}

/// Method 1 / Method 2 with reusable buffers.
#[derive(Clone, Debug)]
pub struct ThesisDetector {
    /// Which method.
    pub method: ThesisMethod,
    /// Parameters.
    pub config: ThesisConfig,
    grid: ExgGrid,
    mask: GrayImage,
    closed: GrayImage,
    morph: Morphology,
    hough: Hough,
    segs: Vec<HoughSegment>,
    class_of: Vec<usize>,
    classes: Vec<(usize, usize)>,
    structure: crate::vp::StructureCells,
}

fn undirected_angle_deg(s: &Segment) -> f64 {
    s.angle_to_vertical_deg()
}

fn angle_diff_deg(a: f64, b: f64) -> f64 {
    let d = (a - b).rem_euclid(180.0);
    d.min(180.0 - d)
}

fn point_line_distance(px: f64, py: f64, s: &Segment) -> f64 {
    let (dx, dy) = (s.x2 - s.x1, s.y2 - s.y1);
    let n = dx.hypot(dy);
    if n < 1e-12 {
        return (px - s.x1).hypot(py - s.y1);
    }
    ((px - s.x1) * dy - (py - s.y1) * dx).abs() / n
}

impl ThesisDetector {
    /// A detector.
    pub fn new(method: ThesisMethod, config: ThesisConfig) -> Self {
        ThesisDetector {
            method,
            config,
            grid: ExgGrid::default(),
            mask: GrayImage::default(),
            closed: GrayImage::default(),
            morph: Morphology::default(),
            hough: Hough::default(),
            segs: Vec::new(),
            class_of: Vec::new(),
            classes: Vec::new(),
            structure: Default::default(),
        }
    }

    /// The plant mask of the last detection (cells).
    pub fn mask(&self) -> &GrayImage {
        &self.mask
    }

    /// The closed mask of the last detection (cells).
    pub fn closed(&self) -> &GrayImage {
        &self.closed
    }

    /// The reference hue–saturation histogram for `evidence = "histogram"` (the thesis's backprojection, 5.4;
    /// made with `rowpilot hist`). `None` removes it.
    pub fn set_histogram(&mut self, hist: Option<&crate::histogram::HsHistogram>) {
        self.grid.set_histogram(hist);
    }

    /// Detects the rows in `img`.
    pub fn detect(&mut self, img: RgbView<'_>) -> Detection {
        let mut d = Detection::default();
        self.detect_into(img, &mut d);
        d
    }

    /// Detects the rows in `img` into `out`, reusing its row buffer: after the first frame of a size this
    /// allocates nothing.
    pub fn detect_into(&mut self, img: RgbView<'_>, out: &mut Detection) {
        out.rows.clear();
        out.center = None;
        out.vanishing_point = None;
        out.quality = 0.0;
        out.structure = None;
        let cfg = self.config.clone();
        let cell = (img.width().min(img.height()) / cfg.cells_across.max(1)).max(1);
        if cfg.min_structure > 0.0 {
            out.structure = crate::vp::structure_in(img, &cfg.roi, cell, &mut self.structure);
            if crate::vp::is_static(out.structure, cfg.min_structure) {
                return;
            }
        }
        self.grid.set_roi(cfg.roi);
        let Some(t) = self.grid.evidence(
            img,
            cell,
            cfg.evidence,
            cfg.min_exg,
            cfg.dark_kernel_frac,
            cfg.dark_offset,
        ) else {
            return;
        };
        self.grid.mask(t, &mut self.mask);
        let (gw, gh) = (self.grid.width, self.grid.height);
        if gw < 4 || gh < 4 {
            return;
        }
        self.morph.close(
            self.mask.view(),
            cfg.close_cells,
            cfg.close_cells,
            &mut self.closed,
        );
        let hc = HoughConfig {
            theta_bins: 180,
            rho_res: 1.0,
            threshold: cfg.hough_threshold,
            min_length: cfg.min_length * gh as f64,
            max_gap: cfg.max_gap * gh as f64,
            seed: 1,
        };
        self.hough
            .probabilistic(self.closed.view(), &hc, &mut self.segs);
        // Steps 2–4: classes by distance and angle, seeded by the strongest unclassified segment.
        let n = self.segs.len();
        self.class_of.clear();
        self.class_of.resize(n, usize::MAX);
        self.classes.clear();
        let dist = cfg.class_dist * gw as f64;
        for i in 0..n {
            if self.class_of[i] != usize::MAX {
                continue;
            }
            let c = self.classes.len();
            self.class_of[i] = c;
            let l1 = self.segs[i].segment;
            let (mx, my) = ((l1.x1 + l1.x2) / 2.0, (l1.y1 + l1.y2) / 2.0);
            let mut count = 1;
            for j in i + 1..n {
                if self.class_of[j] != usize::MAX {
                    continue;
                }
                let s = self.segs[j].segment;
                if point_line_distance(mx, my, &s) < dist
                    && angle_diff_deg(undirected_angle_deg(&s), undirected_angle_deg(&l1))
                        < cfg.class_angle_deg
                {
                    self.class_of[j] = c;
                    count += 1;
                }
            }
            // (count, index of the class's strongest segment)
            self.classes.push((count, i));
        }
        // Step 5: enough classes? keep the largest.
        if self.classes.len() < cfg.rows.max(1) {
            return;
        }
        self.classes
            .sort_by(|a, b| b.0.cmp(&a.0).then(a.1.cmp(&b.1)));
        self.classes.truncate(cfg.rows.max(1));
        // Steps 6–7: strongest line per class, middle by the mean x of the end points.
        let scale = |s: Segment| Segment {
            x1: (s.x1 + 0.5) * cell as f64 - 0.5,
            y1: (s.y1 + 0.5) * cell as f64 - 0.5,
            x2: (s.x2 + 0.5) * cell as f64 - 0.5,
            y2: (s.y2 + 0.5) * cell as f64 - 0.5,
        };
        // The chosen rows, left to right, are built in place in `out.rows` (cell coordinates until scaled).
        out.rows
            .extend(self.classes.iter().map(|&(_, i)| self.segs[i].segment));
        out.rows
            .sort_by(|a, b| (a.x1 + a.x2).total_cmp(&(b.x1 + b.x2)));
        let middle = out.rows[out.rows.len() / 2];
        let center = match self.method {
            ThesisMethod::Method1 => middle,
            ThesisMethod::Method2 => self
                .band_fit(&middle, cfg.band * gw as f64)
                .unwrap_or(middle),
        };
        for r in out.rows.iter_mut() {
            *r = scale(*r);
        }
        out.center = Some(scale(center));
        out.quality = (self.segs.len().min(50) as f64) / 50.0;
    }

    /// Least-squares x = a·y + b over the closed mask within `band` of `line`.
    fn band_fit(&self, line: &Segment, band: f64) -> Option<Segment> {
        let (w, h) = (self.closed.width, self.closed.height);
        let pts = (0..h)
            .flat_map(|y| (0..w).map(move |x| (x, y)))
            .filter_map(|(x, y)| {
                (self.closed.data[y * w + x] != 0
                    && point_line_distance(x as f64, y as f64, line) < band)
                    .then_some((x as f64, y as f64, 1.0))
            });
        let (a, b) = fit_x_of_y(pts)?;
        let (y1, y2) = (line.y1.min(line.y2), line.y1.max(line.y2));
        Some(Segment {
            x1: a * y1 + b,
            y1,
            x2: a * y2 + b,
            y2,
        })
    }
}
