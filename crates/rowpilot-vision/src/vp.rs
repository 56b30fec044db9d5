//! rowpilot's own row detector: all rows through one vanishing point.
//!
//! The thesis's detectors (5.5) find lines one by one with Hough and then pick the middle class. Tiny plants,
//! gaps and weeds break single lines but not the structure of the field: on flat ground the rows are parallel,
//! so in the camera image they are lines through one vanishing point V (2.3.6). This detector fits that model
//! to the whole image at once:
//!
//! 0. **Sky.** On a photo of an unknown camera whose top is sky for more than `top_skip` of its height
//!    (`sky_rows`: bright, not warm or green, smooth rows; `sky_cut`), the steps below run on the image
//!    under the sky, so that the parameters that are fractions of the image measure the field, and the
//!    rows are moved back into the whole image. Then **structure**: an image whose cell means are as
//!    independent as noise (`structure`: their lag-one autocorrelation, below `min_structure` in grey and
//!    twice that in ExG; a real field 0.46 or more in grey even under heavy sensor noise, static
//!    about 0) is "no rows" at once, since every evidence, the nets' most confidently, would otherwise
//!    find rows in it.
//! 1. **Plants.** The image is reduced to cells of `cell × cell` pixels; a cell's excess green ExG = 2G − R − B
//!    (colour.rs) is its mean. Cells above the Otsu threshold of the ExG histogram (never below
//!    `min_exg`) are plant evidence, weighted by how far above (capped at `max_weight`); ExG scales with
//!    the light, so both limits are scaled by the image's mean grey (`exg_reference_grey`), and a darker
//!    photo of a field gives the same plant cells. The other evidence is the row probability of
//!    a small learned net (`rownet.rs`, `evidence = "learned"`), thresholded and weighted the same way: it
//!    marks where the rows' centre lines run rather than where anything is green. On photos of an unknown
//!    camera the default (`exg_or_learned`) detects with ExG and keeps that detection when its comb is strong
//!    and the centre row one of its main teeth (`exg_trust`: a·S + b·T + c > 0, S the score of step 2, T the
//!    centre tooth's mass over the strongest tooth's, step 3); otherwise it detects again with the net. Each
//!    wins where the other fails: ExG on clean fields of small plants, the net in dense cover and weeds.
//! 2. **Vanishing point.** For a candidate V every plant cell (x, y) below V is projected along the ray from V
//!    to the bottom image row: x_b = V_x + (x − V_x)(Y − V_y)/(y − V_y). When V is right, the cells of one row
//!    all land on the same x_b, and the rows land at a common spacing (parallel rows at equal spacing on the
//!    ground meet the bottom row at equal spacing when the camera has no roll). The score is the strongest
//!    Fourier component of the weighted x_b histogram, max over spacings s of |Σ h(x) e^{2πi x/s}| / Σw
//!    (`VpScore::Periodicity`): a comb of rows scores high, a wrong V smears them; at the longest spacings it
//!    measures how compact the whole pattern is. (`VpScore::Concentration`, Σh²/Σw, is the older score.) Far
//!    cells weigh more (by their magnification (Y − V_y)/(y − V_y), capped; `far_weight_power`): near the
//!    bottom every V puts a cell in the same place, so only the far cells tell the candidates apart. V is
//!    searched on a polar grid around the bottom centre (angle ψ from the vertical, log-spaced distance r, so
//!    near-parallel rows with V far away are covered) on 3 × 3 blocks of cells and bins twice as wide, then
//!    refined from the `starts` best local maxima of that grid (one start is often caught by a false maximum:
//!    weeds, a headland edge), the best of them further on the cells themselves. With a calibrated camera V is
//!    searched along its horizon instead (`set_horizon`, 1-D).
//! 3. **Rows.** The teeth of the best comb (the strongest component's spacing and phase), each moved to the
//!    centroid of the histogram within a third of a spacing (`VpRows::Comb`; or the local maxima of the
//!    smoothed histogram, `VpRows::Peaks`); each row is the line from V through (x_b, Y). Rows are undirected
//!    by construction.
//! 4. **Centre row.** Among rows whose lowest image point lies in the bottom quarter, the one crossing the
//!    bottom row closest to the image centre (the row under the robot). Its bottom crossing moves to the
//!    weighted median of its own cells' crossings in shrinking windows (`center_median`), which a big leaf or
//!    a weed to one side moves less than the tooth's centroid. Each cell counts by the inverse of its
//!    crossing's variance (`median_weight`): its crossing is its own x error magnified by
//!    t = (Y − V_y)/(y − V_y), so a cell weighs 1/t² and the near cells, which V moves least, decide (with
//!    a calibrated camera's horizon the cells weigh their ExG instead: measured better in the simulator).
//!    Optionally (`exg_center`, off by default) with the learned evidence the crossing then moves to the
//!    same median of the *green plants'* cells (ExG) near it: the net says which row it is and where V
//!    lies, the plants where the row runs (better on new fields, worse on fields the net has seen: JOURNAL.md).
//!    With the learned evidence (`rectified`, the default since session 29) the crossing then moves once
//!    more, to the same median of a second net's evidence in the *rectified* frame: the cells warped about
//!    V so that every line through V is vertical (`RowNet::run_rectified`; t as above, each cell row keeps
//!    its y and is stretched by t about V_x), where a row is one column whatever its lean and the net was
//!    trained on rows that are columns. The plain net, which sees rows at every lean, places a leaning row's
//!    near end as if it leaned less (JOURNAL.md, sessions 20 and 28); in the rectified frame no row leans
//!    (measured: 2.1 points more upright centre rows on the blocked folds, JOURNAL.md, session 29). Only for
//!    centre rows within `rectified_max_deg` (20°) of the vertical. Since session 30 (`rectified_fit`) the
//!    centre row is then the weighted least-squares line through that pass's cells near the crossing, mapped
//!    back into the image, rather than the line from V: a V a little off turns the line from V about V,
//!    which is most of the upright misses whose angle is right (JOURNAL.md, session 30).
//!    (With a calibrated camera's ground homography, `set_ground`, the row nearest the robot on the ground
//!    instead.) Optionally (`refine_center`,
//!    `refine_with_horizon`) it is then refined by a weighted total least squares fit of the plant cells in a
//!    band around it (the thesis's Method 2 idea, 5.5.1); the refined line replaces the model line only if it
//!    stays within `max_refine_deg` of it. Measured, the free angle of that fit is worse than the line through
//!    V on real photos and along whole simulated rows, so it is off by default.
//!
//! Buffers are kept in the detector and reused: no allocation per frame after the first of a size.

use crate::image::RgbView;
use crate::lines::{Segment, fit_tls};
use crate::plants::{Evidence, ExgGrid};

/// Parameters of the vanishing-point detector. Lengths are in pixels of the input image unless noted.
/// In a configuration file every key is optional (the defaults below) and unknown keys are errors.
#[derive(Clone, Debug, PartialEq, serde::Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct VpConfig {
    /// Target number of cells across the shorter image side.
    pub cells_across: usize,
    /// Largest fraction of the voting cells that may be plants; above it there is no row structure.
    pub max_cover: f64,
    /// Lowest ExG threshold (cell mean) that counts as a plant.
    pub min_exg: i32,
    /// Cap on a cell's weight (ExG above threshold), so big bright leaves do not dominate.
    pub max_weight: f32,
    /// The mean grey level (0–255, R, G and B averaged) of an image for which `min_exg` and `max_weight`
    /// hold as they are: ExG = 2G − R − B scales with the light, so with ExG evidence both are scaled by the
    /// image's mean grey over this (within [¼, 2]), which makes the ExG detection the same on a darker or
    /// brighter copy of an image (up to rounding). The mean is taken inside the region of interest (`roi`;
    /// `plants::mean_grey_in`), so a sky or headland outside it does not set the light. 0 keeps them absolute (as before session 34). The default
    /// is the mean of the CRDLD photos (113; 5–95 % of them 98–123).
    pub exg_reference_grey: f64,
    /// Fraction of the image height at the top whose cells do not vote.
    pub top_skip: f64,
    /// Largest angle of V from the vertical through the bottom centre (degrees).
    pub psi_max_deg: f64,
    /// Angular steps of the coarse grid (16: 8° apart over ±60°; 31 scored the same on the CRDLD tuning
    /// half within 2 images and took 1.7× longer).
    pub psi_steps: usize,
    /// V must lie above this fraction of the image height (it is near the horizon, above the plants).
    pub vp_max_y: f64,
    /// Nearest V, as a multiple of the image height.
    pub r_min: f64,
    /// Farthest V, as a multiple of the image height.
    pub r_max: f64,
    /// Distance steps of the coarse grid (log-spaced).
    pub r_steps: usize,
    /// Histogram bin width at the bottom row, as a fraction of the image width.
    pub bin_frac: f64,
    /// A peak is a row if it is at least this fraction of the highest peak.
    pub peak_rel: f32,
    /// Half-width of the refinement band, as a fraction of the row spacing.
    pub band_frac: f64,
    /// The refined centre line is kept only within this angle of the model line (degrees).
    pub max_refine_deg: f64,
    /// How a vanishing point is scored: `periodicity` (default) or `concentration`.
    pub score: VpScore,
    /// Far cells weigh more in the score: weight × min((Y − V_y)/(y − V_y), cap)^power. Their intercepts are
    /// the ones that move with V; the near cells land in the same place whatever V is.
    pub far_weight_power: f64,
    /// Cap on the far-cell magnification factor.
    pub far_weight_cap: f64,
    /// Shortest row spacing at the bottom row tried by the periodicity score, as a fraction of the width.
    pub spacing_min_frac: f64,
    /// Longest row spacing tried, as a fraction of the width.
    pub spacing_max_frac: f64,
    /// Number of spacings tried (log-spaced).
    pub spacing_steps: usize,
    /// How the rows are read off the intercept histogram: `comb` (default) or `peaks`.
    pub rows: VpRows,
    /// Refine the centre row by a total-least-squares fit in a band around it.
    pub refine_center: bool,
    /// With a known horizon (a calibrated camera, [`VpDetector::set_horizon`]) refine the centre row by the
    /// band fit even if `refine_center` is off. Off by default, measured both ways on the simulated robots:
    /// along whole rows the line through V is better (carrot field runs, Asterix 0.24 cm / 0.15° without,
    /// 0.37 cm / 0.33° with), while on a frame with only 0.7 m of the row in view (a row's end) the fit of the
    /// row's own cells is (Asterix 1.4 cm / 0.75° without, 0.55 cm / 0.36° with). On photos of an unknown
    /// camera the fit's free angle is worse too (CRDLD 53.1 → 55.3 % without it).
    pub refine_with_horizon: bool,
    /// Move the centre row's bottom crossing to the weighted median of the plant cells near it
    /// (`center_median`, before any band fit).
    pub center_median: bool,
    /// How a plant cell counts in that median. Unset: `inverse_variance` on photos of an unknown camera, `exg`
    /// with a known horizon (a calibrated camera, [`VpDetector::set_horizon`]), each measured where it is the
    /// default: CRDLD photos 67.6 against 66.3 % ([`MedianWeight::InverseVariance`]); in the simulator with
    /// the robots' cameras `inverse_variance` lost the row on `curved`, Asterix seed 4 (15.6 cm lateral RMS).
    pub median_weight: Option<MedianWeight>,
    /// How many of the three local refinements of V still use the merged 2×2 cells of the coarse grid search
    /// (the rest use every cell).
    pub coarse_refinements: usize,
    /// The coarse search tries every n-th row spacing only.
    pub coarse_spacing_stride: usize,
    /// The plane search refines V from this many local maxima of the coarse grid (best first) and keeps the
    /// best; one start can be caught by a false maximum (weeds, a headland edge). 3 since session 32 (5
    /// before): on CRDLD's 750 images one detection in 750 differs, the same scores on the four blocked
    /// folds (73.7 %; 2 starts: 73.5 %), 4 % fewer instructions (JOURNAL.md).
    pub starts: usize,
    /// Half-width n of the (2n + 1)² local grids of the refinements on the fine cells (1: 3 × 3; 2 scored
    /// one CRDLD tuning image more and took 1.35× as long).
    pub fine_reach: usize,
    /// The coarse search's cells are blocks of `coarse_block` × `coarse_block` plant cells.
    pub coarse_block: usize,
    /// The coarse search's intercept histogram has bins this many times wider (half the Fourier work at 2).
    pub coarse_bin_factor: usize,
    /// What marks a row: `auto` (default: `exg_or_learned` on photos of an unknown camera, `exg` with a
    /// calibrated camera's horizon), `exg` (green plants), `learned` (the row probability of a small net
    /// trained on real sugar-beet photos, `rownet`), `exg_or_learned` (ExG, and the learned net where ExG's
    /// detection is weak, see `exg_trust`), `histogram` (backprojection of the reference histogram given to
    /// `set_histogram`, 2.5/5.4) or `dark_rows` (furrows, eq. 8.1, thesis 8.3).
    pub evidence: crate::plants::Evidence,
    /// `exg_or_learned`: the ExG detection is kept when a·S + b·T + c > 0 for `[a, b, c]`, where S is its
    /// periodicity score (|Z|/Σw of the winning vanishing point, unclamped) and T the centre row's share of
    /// the comb: its tooth's mass over the strongest tooth's; otherwise the learned evidence runs. A logistic
    /// regression of "ExG right" on (S, T) over the CRDLD images below `exg_max_cover` where ExG and the
    /// blocked-fold nets disagree (`tests/bench/crdld_select.py`): a strong comb whose centre row is one of its
    /// main teeth is a field ExG sees cleanly; a weak comb or a faint centre row is weeds, shadow or a skipped
    /// row, where the net is better. Cross-validated over the four index blocks: 70.7 % against 68.0 % for
    /// the net alone and 67.6 % for ExG alone.
    pub exg_trust: [f64; 3],
    /// `exg_or_learned`: when ExG's plant cells cover at least this fraction of the voting cells (dense cover,
    /// weeds), the learned evidence runs at once, without an ExG detection; fitted with `exg_trust`. On the
    /// CRDLD images 38.5 % go to the net at once, 51.9 % keep ExG and 9.6 % run both (the detector then takes
    /// ExG's and the net's time, ~2.9 ms on one core; 1.4–1.9 ms mean over the 750 images, this VM drifting).
    pub exg_max_cover: f64,
    /// Dark rows: the box of the adaptive mean, as a fraction of the shorter side.
    pub dark_kernel_frac: f64,
    /// Dark rows: C_o of (8.1), grey levels a cell must be darker than its surroundings by. 14, measured on
    /// the `furrows` field (thesis 8.3; `dark_offset` in `[vision.vp]`): with C_o = 10 the soil texture beyond
    /// a row's end still passed as dark cells and formed a comb, so the robot drove on past the end (Asterix,
    /// seed 1: 1 of 3 rows); 12 failed 2 of 6 runs (seeds 1–3, both robots), 13–15 completed all of them and
    /// 16 lost the middle row once. (Method 1 and 2's Hough needs long segments, which texture does not give:
    /// their C_o stays 10.)
    pub dark_offset: f64,
    /// With the learned evidence, move the centre row's bottom crossing to the weighted median (1/t², as
    /// `median_weight`) of the ExG plant cells whose crossings lie within this fraction of the row spacing of
    /// the net's (at most 1), V kept; 0 (the default) keeps the net's. The net tells which row and where V is (robust
    /// to weeds and dense cover); the green plants where the row runs: around the labelled CRDLD rows the
    /// plants lie within about 3 px of the line, the nets' probability 4–5 px to the side of less lean
    /// (JOURNAL.md, session 20). Measured in session 24 (JOURNAL.md) with 0.17 and one net per fold: on images of
    /// fields the net has not seen (blocked folds) the default's upright score 77.1 → 78.6 %, the net alone
    /// 75.4 → 77.5 %; on unseen images of fields it has seen (two interleaved folds) 79.2 → 77.5 % upright;
    /// on its training images 84.0 → 81.5 %. Off until a choice between the two is measured.
    pub exg_center: f64,
    /// With the learned evidence, move the centre row's bottom crossing to the weighted median of a second
    /// net's evidence in the *rectified* frame ([`crate::rownet::RowNet::run_rectified`]: the cells warped
    /// about the detected V so that every line through it is vertical; that net, `rownet_rectified.bin`, was
    /// trained on cells warped about their labelled rows' V or, half the time, the V a detector found). There
    /// a row is one column, whatever its lean,
    /// and a cell's column is its crossing: cells above `RECTIFIED_MIN_LEVEL`, weighted by probability / t²,
    /// three shrinking windows as `center_median`. One more net pass on the images that use the net.
    pub rectified: bool,
    /// `rectified` only for a centre row within this many degrees of the image's vertical (the line from V
    /// to its crossing): the rotated crops' rows (CRDLD's ±45° augmentations) warp into views the rectified
    /// net places worse than the plain one (JOURNAL.md, session 29: any limit from 10° to 25° gave the same
    /// scores on the blocked folds, 90° lost 2 points overall).
    pub rectified_max_deg: f64,
    /// `rectified`: zoom the rectified frame out about the image centre by the detected row spacing at the
    /// bottom row over this fraction of the image width, when that is more than 1, and at most
    /// `rectified_max_scale` ([`crate::rownet::Rectification`]; the rectified net must be trained so:
    /// `train_rownet.py --rectified-scale`, S = this × 512). 0 (the default): the bottom row as it is (the
    /// embedded net's frame). Tried in session 30 with 0.5 and 2.5 (JOURNAL.md): on the blocked folds the upright
    /// images whose rows lie 400 px or more apart at the bottom scored 68.2 % against 71.2 % without the zoom,
    /// 81.3 % against 81.9 % over all upright images; so off.
    pub rectified_spacing: f64,
    /// The largest zoom of `rectified_spacing`.
    pub rectified_max_scale: f64,
    /// `rectified`: the centre row becomes the weighted least-squares line x = a y + b through the image
    /// positions of the rectified pass's cells near its crossing (within this fraction of the row spacing,
    /// above `RECTIFIED_MIN_LEVEL`, weighted probability / t) instead of the line from V: the net marks the
    /// row where it runs, and a V a little off (most of the upright misses with the angle right, JOURNAL.md,
    /// session 30) turns the line from V about V. 0: the line from V.
    pub rectified_fit: f64,
    /// `rectified`: the centre row becomes this × the line from V through the median crossing (the row as
    /// the plain pass sees it) + (1 − this) × the rectified pass's line (x at the bottom and at the top of
    /// both, mixed), when their bottom crossings lie within `rectified_blend_gate` of the row spacing of each
    /// other: two readings of one row whose errors are partly independent. 0 (the default): the rectified
    /// line alone. Measured in session 35 (JOURNAL.md) and left off: on the blocked CRDLD folds 0.5 gives 75.2 %
    /// / 83.6 % upright against 74.4 / 82.4 % with the rectified line alone (a second seed's nets 73.5 / 80.3
    /// against 72.8 / 79.2 %), but on the same images darkened (× 0.6) 71.7 / 79.0 against 73.1 / 81.1 %,
    /// and under a warm cast 72.4 against 72.8 %: the plain pass's crossing is the one that suffers from
    /// another light, and the mix brings that back.
    pub rectified_blend: f64,
    /// `rectified_blend`: the largest distance between the two bottom crossings, as a fraction of the row
    /// spacing, at which they are mixed; farther apart they are readings of different rows, and the
    /// rectified one stays.
    pub rectified_blend_gate: f64,
    /// `exg_or_learned`: the rectified pass (and `rectified_fit`) also where ExG's detection is kept, about
    /// ExG's V and from its centre crossing (the rectified net runs on the image's cells; the plain net does
    /// not). Off: on the four blocked CRDLD folds 72.7 % (upright 79.6 %) against 73.7 % (81.3 %) without
    /// (JOURNAL.md, session 32).
    pub rectified_exg: bool,
    /// The region of interest (`crate::roi`): only evidence cells inside it are plants (the thesis's crop of
    /// the image around the rows, 5.5); `{ x = [0, 1], y = [0, 1] }`, the whole image, by default.
    pub roi: crate::roi::Roi,
    /// On a photo of an unknown camera (no horizon set) and without a region of interest: when more of the
    /// image's top than `top_skip` is sky ([`sky_rows`]), detect in the image below the sky, so that the
    /// parameters that are fractions of the image (`top_skip`, `vp_max_y`, `r_min`, the light of ExG's
    /// thresholds) apply to the field, and the nets, which never saw sky, do not see it. A band of sky
    /// that `top_skip` already keeps from voting is left alone. Rows are still reported in the whole
    /// image. With a band of sky a third of the photo's height added above each CRDLD photo
    /// (`crdld_robustness.py`, `sky above`): 66.4 % without, 78.1 % with (the photos as they are:
    /// 78.7 %); JOURNAL.md, session 39.
    pub sky_cut: bool,
    /// The least structure an image must show to be searched for rows ([`structure`]): the lag-one
    /// autocorrelation of its cell means must reach this in grey, or twice this in ExG (whose colour
    /// JPEG smooths: compressed noise reaches 0.37 there, 0.05 in grey). Below both the image is noise at
    /// the scale of the cells (a failed sensor, a frame of static) and the detection is "no rows" at once;
    /// the evidence would otherwise find rows in it, the nets' with the quality of a real field. 0.2 by
    /// default: CRDLD's 750 photos have 0.49–0.98 in grey (0.46 and more with Gaussian noise of σ = 50
    /// levels added to every pixel), 0.74 and more in ExG (a drawn field of green squares on soil as
    /// bright, 0.54 and more); noise of every kind tried at most 0.05 in grey
    /// (JOURNAL.md, session 40). 0 turns the test off.
    pub min_structure: f64,
}

/// The rows at the top of `img` that are sky: the longest run from the top row down in which, of every
/// fourth pixel of a row, at least 90 % are bright and not warm or green (max(R, G, B) ≥ 130, B ≥ R − 8,
/// G ≤ B + 30: blue sky and an overcast sky's grey-white; soil is warmer, plants greener) and the row is
/// smooth (the mean grey step between those pixels below 12 levels: on CRDLD's photos with sky 0–6 in the
/// sky, 16–34 on pale stony soil that passes the colour test). Never more than 60 % of the height.
pub fn sky_rows(img: RgbView<'_>) -> usize {
    const MAX_STEP: i32 = 12;
    let h = img.height();
    let max = h * 3 / 5;
    let mut k = 0;
    while k < max {
        let (mut n, mut sky, mut steps) = (0i32, 0i32, 0i32);
        let mut last = None;
        for p in img.row(k).chunks_exact(3).step_by(4) {
            let (r, g, b) = (p[0] as i32, p[1] as i32, p[2] as i32);
            n += 1;
            sky += i32::from(r.max(g).max(b) >= 130 && b >= r - 8 && g <= b + 30);
            let grey = r + g + b;
            if let Some(l) = last.replace(grey) {
                steps += (grey - l).abs();
            }
        }
        // steps / 3 over n − 1 steps below MAX_STEP, in integers.
        if sky * 10 < n * 9 || steps >= 3 * MAX_STEP * (n - 1).max(1) {
            break;
        }
        k += 1;
    }
    k
}

/// Pairs of neighbouring cell rows that [`structure`] samples, spread evenly down the image.
const STRUCTURE_PAIRS: usize = 8;

/// How much `img` looks like a scene rather than noise at the scale of cells of `cell` px: [grey, ExG],
/// each the lag-one autocorrelation of the cell means (the larger of across and down), on
/// `STRUCTURE_PAIRS` (8) pairs of neighbouring cell rows spread evenly from the top to the bottom. Near 1
/// for a smooth scene, near 0 for pixel noise, whose cell means are independent (JPEG's smoothing of
/// colour gives compressed noise up to 0.37 in ExG, not in grey), and 0 for a channel flat to within half
/// a level. `None` when the grid is smaller than 2 × 2 cells. What [`VpConfig::min_structure`] tests.
pub fn structure(img: RgbView<'_>, cell: usize) -> Option<[f32; 2]> {
    structure_into(img, cell, &mut StructureCells::default())
}

/// [`structure`] inside the bounding box of the region of interest `roi` (the whole image for the whole
/// region), as everything else the detectors see, in reused buffers.
pub(crate) fn structure_in(
    img: RgbView<'_>,
    roi: &crate::roi::Roi,
    cell: usize,
    buf: &mut StructureCells,
) -> Option<[f64; 2]> {
    let c = roi.corners();
    let span = |k: usize, side: usize| {
        let (lo, hi) = c
            .iter()
            .fold((f64::INFINITY, f64::NEG_INFINITY), |(lo, hi), p| {
                (lo.min(p[k]), hi.max(p[k]))
            });
        let a = (lo.clamp(0.0, 1.0) * side as f64).floor() as usize;
        (
            a,
            ((hi.clamp(0.0, 1.0) * side as f64).ceil() as usize).saturating_sub(a),
        )
    };
    let ((x, w), (y, h)) = (span(0, img.width()), span(1, img.height()));
    let region = img.window(x, y, w, h).unwrap_or(img);
    structure_into(region, cell, buf).map(|[g, e]| [g as f64, e as f64])
}

/// Whether a measured [`structure`] is static for `min_structure` (below it in grey and below twice it in
/// ExG). Not measured (`None`): no.
pub(crate) fn is_static(structure: Option<[f64; 2]>, min_structure: f64) -> bool {
    matches!(structure, Some([g, e]) if !(g >= min_structure || e >= 2.0 * min_structure))
}

/// [`structure`]'s buffers: the sampled cells' [grey, ExG] sums, and one cell row's pixels summed down.
#[derive(Clone, Debug, Default)]
pub(crate) struct StructureCells {
    cells: Vec<[i64; 2]>,
    line: Vec<u32>,
}

/// [`structure`] in reused buffers; its pixel loops compiled a second time with AVX2 and chosen at run time
/// (integer sums: the same result either way).
fn structure_into(img: RgbView<'_>, cell: usize, buf: &mut StructureCells) -> Option<[f32; 2]> {
    crate::simd::dispatch_avx2!(structure_impl, (img: RgbView<'_>, cell: usize, buf: &mut StructureCells) -> Option<[f32; 2]>)
}

#[inline(always)]
fn structure_impl(img: RgbView<'_>, cell: usize, buf: &mut StructureCells) -> Option<[f32; 2]> {
    let cell = cell.max(1);
    let (gw, gh) = (img.width() / cell, img.height() / cell);
    if gw < 2 || gh < 2 {
        return None;
    }
    let pairs = STRUCTURE_PAIRS.min(gh / 2);
    let StructureCells { cells, line } = buf;
    cells.clear();
    cells.resize(2 * pairs * gw, [0, 0]);
    line.resize(3 * gw * cell, 0);
    for (k, pair) in cells.chunks_exact_mut(2 * gw).enumerate() {
        // The pair's upper cell row, from the grid's first to its last but one.
        let gy = k * (gh - 2) / (pairs - 1).max(1);
        for (half, sums) in pair.chunks_exact_mut(gw).enumerate() {
            // The cell row's pixel rows summed down first (a loop the compiler vectorises), then each
            // cell's columns.
            line.fill(0);
            for y in (gy + half) * cell..(gy + half + 1) * cell {
                for (l, &p) in line.iter_mut().zip(img.row(y)) {
                    *l += p as u32;
                }
            }
            for (c, block) in sums.iter_mut().zip(line.chunks_exact(3 * cell)) {
                // At most 255 · cell² each: u32 up to cells of 4096 px (images 524 288 px on a side).
                let (mut r, mut g, mut b) = (0u32, 0u32, 0u32);
                for p in block.chunks_exact(3) {
                    r = r.wrapping_add(p[0]);
                    g = g.wrapping_add(p[1]);
                    b = b.wrapping_add(p[2]);
                }
                let (r, g, b) = (r as i64, g as i64, b as i64);
                *c = [r + g + b, 2 * g - r - b];
            }
        }
    }
    // Moments in integers (exact, and no chain of dependent float adds), then centred in f64:
    // Σ(x − μ)(y − μ) = Σxy − μ·Σ(x + y) + m·μ² over m pairs.
    let n = cells.len() as f64;
    let mut out = [0.0f32; 2];
    for (ch, o) in out.iter_mut().enumerate() {
        let (mut sum, mut sq) = (0i128, 0i128);
        for c in cells.iter() {
            let x = c[ch] as i128;
            sum += x;
            sq += x * x;
        }
        // [Σxy, Σ(x + y)] over the pairs across (each row's neighbours) and down (the pair's two rows).
        let (mut across, mut down) = ([0i128; 2], [0i128; 2]);
        for pair in cells.chunks_exact(2 * gw) {
            for row in pair.chunks_exact(gw) {
                for p in row.windows(2) {
                    let (x, y) = (p[0][ch] as i128, p[1][ch] as i128);
                    across[0] += x * y;
                    across[1] += x + y;
                }
            }
            for (a, b) in pair[..gw].iter().zip(&pair[gw..]) {
                let (x, y) = (a[ch] as i128, b[ch] as i128);
                down[0] += x * y;
                down[1] += x + y;
            }
        }
        let mean = sum as f64 / n;
        let var = sq as f64 / n - mean * mean;
        // One level of a cell mean, in the sums' units.
        let level = ((if ch == 0 { 3 } else { 1 }) * cell * cell) as f64;
        if var < (0.5 * level).powi(2) {
            continue;
        }
        let cov =
            |[xy, s]: [i128; 2], m: usize| (xy as f64 - mean * s as f64) / m as f64 + mean * mean;
        let rho = cov(across, 2 * pairs * (gw - 1)).max(cov(down, pairs * gw)) / var;
        *o = rho as f32;
    }
    Some(out)
}

/// `exg_or_learned`'s rule: keep the ExG detection whose comb (score S, tooth share T) has a·S + b·T + c > 0.
fn trusts([a, b, c]: [f64; 3], [s, t]: [f64; 2]) -> bool {
    a * s + b * t + c > 0.0
}

/// Least probability (of 255) of a rectified-pass cell that counts in the centre crossing (0.3).
const RECTIFIED_MIN_LEVEL: i32 = 77;

/// The vanishing-point score.
#[derive(Clone, Copy, Debug, PartialEq, Eq, serde::Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum VpScore {
    /// Σh²/Σw of the intercept histogram (scale-corrected).
    Concentration,
    /// The strongest Fourier component |Σ h e^{2πi x/s}| / Σw over the row spacings s: rows at a common
    /// spacing, and at long s the compactness of the whole pattern.
    Periodicity,
}

/// How a plant cell counts in the centre row's median ([`VpConfig::center_median`]).
#[derive(Clone, Copy, Debug, PartialEq, Eq, serde::Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum MedianWeight {
    /// By its ExG above the threshold (the weight it votes with; sessions 8–10).
    Exg,
    /// By 1/t², t = (Y − V_y)/(y − V_y) its magnification to the bottom row: a cell's crossing is its own x
    /// error times t, so this is the inverse of its variance for cells of equal error. Measured on the CRDLD
    /// tuning half (even images) against `exg`: 65.9 against 64.3 %; weights 1/t^p, p = 0.5 / 1 / 1.5 / 2 /
    /// 2.5 / 3: 65.1 / 65.1 / 65.6 / 65.9 / 64.3 / 64.3 %, ExG/t² 64.8 %. Validation half: 69.3 against 68.3 %.
    InverseVariance,
}

/// How rows are read off the intercept histogram.
#[derive(Clone, Copy, Debug, PartialEq, Eq, serde::Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum VpRows {
    /// Local maxima of the smoothed histogram above `peak_rel` of the highest.
    Peaks,
    /// The teeth of the best comb (spacing and phase of the strongest Fourier component), each moved to the
    /// centroid of the histogram within a third of a spacing: a missing or weak row does not shift the others,
    /// and weeds between rows do not make rows of their own.
    Comb,
}

impl Default for VpConfig {
    fn default() -> Self {
        VpConfig {
            cells_across: 128,
            min_exg: 10,
            max_cover: 0.8,
            max_weight: 10.0,
            exg_reference_grey: 113.0,
            top_skip: 0.1,
            psi_max_deg: 60.0,
            vp_max_y: 0.2,
            psi_steps: 16,
            r_min: 0.4,
            r_max: 20.0,
            r_steps: 14,
            bin_frac: 1.0 / 64.0,
            peak_rel: 0.3,
            band_frac: 0.3,
            max_refine_deg: 4.0,
            score: VpScore::Periodicity,
            far_weight_power: 1.0,
            far_weight_cap: 5.0,
            spacing_min_frac: 40.0 / 512.0,
            spacing_max_frac: 500.0 / 512.0,
            spacing_steps: 30,
            rows: VpRows::Comb,
            refine_center: false,
            refine_with_horizon: false,
            center_median: true,
            median_weight: None,
            coarse_refinements: 1,
            coarse_spacing_stride: 1,
            starts: 3,
            fine_reach: 1,
            coarse_block: 3,
            coarse_bin_factor: 2,
            evidence: crate::plants::Evidence::Auto,
            exg_trust: [1.08, 1.69, -2.25],
            exg_max_cover: 0.19,
            dark_kernel_frac: 0.3,
            dark_offset: 14.0,
            exg_center: 0.0,
            rectified: true,
            rectified_max_deg: 20.0,
            rectified_spacing: 0.0,
            rectified_max_scale: 2.5,
            rectified_fit: 0.25,
            rectified_blend: 0.0,
            rectified_blend_gate: 0.2,
            rectified_exg: false,
            roi: crate::roi::Roi::FULL,
            sky_cut: true,
            min_structure: 0.2,
        }
    }
}

/// What a detector found.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct Detection {
    /// Every row found, as segments in image pixels.
    pub rows: Vec<Segment>,
    /// The centre row, if any.
    pub center: Option<Segment>,
    /// The vanishing point (px), if the model was fitted.
    pub vanishing_point: Option<[f64; 2]>,
    /// Detection quality in [0, 1] (concentration of the plants on the rows).
    pub quality: f64,
    /// Image rows [far, near] between which the centre row has plant evidence (the nearest 90 % of its
    /// cells; our detector only): how much of the row is really seen, e.g. when its end is in view.
    pub center_extent: Option<[f64; 2]>,
    /// The evidence the detection was made with (our detector only; with `exg_or_learned` the one kept).
    pub evidence: Option<Evidence>,
    /// The fraction of the voting cells (below `top_skip`) that were plant cells (our detector only).
    pub cover: f64,
    /// With a centre row (our detector only): [S, T] of `VpConfig::exg_trust` for this detection's evidence,
    /// the unclamped periodicity score and the centre row's tooth mass over the strongest tooth's.
    pub comb: Option<[f64; 2]>,
    /// [grey, ExG] of [`structure`] for the image searched, inside the region of interest's bounding box
    /// (our detector and Methods 1 and 2, when their `min_structure` > 0 and that box is at least 2 × 2
    /// cells).
    pub structure: Option<[f64; 2]>,
}

impl Detection {
    /// Nothing found (the row buffer kept for reuse).
    fn clear(&mut self) {
        self.rows.clear();
        self.center = None;
        self.vanishing_point = None;
        self.quality = 0.0;
        self.center_extent = None;
        self.evidence = None;
        self.cover = 0.0;
        self.comb = None;
        self.structure = None;
    }

    /// The same detection in an image with `dy` more rows above (a detection in a window moved back).
    fn shift_down(&mut self, dy: f64) {
        let move_seg = |s: &mut Segment| {
            s.y1 += dy;
            s.y2 += dy;
        };
        self.rows.iter_mut().for_each(move_seg);
        self.center.iter_mut().for_each(move_seg);
        if let Some(v) = &mut self.vanishing_point {
            v[1] += dy;
        }
        if let Some(e) = &mut self.center_extent {
            e[0] += dy;
            e[1] += dy;
        }
    }
}

#[derive(Clone, Copy, Debug, Default)]
struct Cell {
    x: f32,
    y: f32,
    w: f32,
}

/// Cells that share one image row (so one y, one magnification per candidate V): `cells[start..end]`.
#[derive(Clone, Copy, Debug, Default)]
struct CellRow {
    y: f32,
    start: u32,
    end: u32,
}

/// Plant cells grouped by image row.
#[derive(Clone, Debug, Default)]
struct CellSet {
    cells: Vec<Cell>,
    /// The cells' x and w again, contiguous, for the vectorised histogram loop.
    xs: Vec<f32>,
    ws: Vec<f32>,
    rows: Vec<CellRow>,
}

impl CellSet {
    fn clear(&mut self) {
        self.cells.clear();
        self.xs.clear();
        self.ws.clear();
        self.rows.clear();
    }

    /// Appends a cell; cells must come row by row.
    fn push(&mut self, c: Cell) {
        let i = self.cells.len() as u32;
        match self.rows.last_mut() {
            Some(r) if r.y == c.y => r.end = i + 1,
            _ => self.rows.push(CellRow {
                y: c.y,
                start: i,
                end: i + 1,
            }),
        }
        self.cells.push(c);
        self.xs.push(c.x);
        self.ws.push(c.w);
    }
}

/// The detector with its reusable buffers.
#[derive(Clone, Debug, Default)]
pub struct VpDetector {
    /// Parameters.
    pub config: VpConfig,
    grid: ExgGrid,
    /// The ExG cells of the centre row's crossing under the learned evidence (`exg_center`).
    exg: ExgGrid,
    /// The rectified pass's probabilities (`rectified`), and its nets when not the embedded one.
    rect: Vec<i32>,
    rect_nets: Option<std::sync::Arc<crate::rownet::Ensemble>>,
    /// The plant cells by row, and merged 2×2 for the coarse search.
    fine: CellSet,
    coarse: CellSet,
    hist: Vec<f32>,
    /// The two interleaved halves of `hist` while it is filled (`fill`).
    halves: Vec<f32>,
    smooth: Vec<f32>,
    peaks: Vec<(f64, f32)>,
    gaps: Vec<f64>,
    /// cos/sin of 2π·x/s for every bin position x and spacing s (row-major by spacing), and the spacings.
    table: FourierTable,
    /// The same for the coarse search's wider bins (`coarse_bin_factor`).
    coarse_table: FourierTable,
    /// The known horizon `a·x + b·y + c = 0` of a calibrated camera (see [`VpDetector::set_horizon`]).
    horizon: Option<[f64; 3]>,
    /// Image → ground homography of a calibrated camera (see [`VpDetector::set_ground`]).
    ground: Option<crate::geometry::Homography>,
    extent: Vec<f32>,
    /// Coarse grid scores and the start points of the refinement (score, ψ, ln r).
    grid_scores: Vec<f32>,
    crossings: Crossings,
    starts: Vec<(f32, f64, f64)>,
    /// The cells [`structure`] samples (`min_structure`).
    structure_cells: StructureCells,
}

#[derive(Clone, Debug, Default)]
struct FourierTable {
    key: (usize, u64, u64, usize, u64, u64),
    spacing: Vec<f32>,
    cos: Vec<f32>,
    sin: Vec<f32>,
}

impl FourierTable {
    fn prepare(&mut self, fr: &Frame, cfg: &VpConfig) {
        let n = cfg.spacing_steps.max(1);
        let (s0, s1) = (cfg.spacing_min_frac * fr.w, cfg.spacing_max_frac * fr.w);
        let key = (
            fr.nbins,
            fr.bin.to_bits(),
            fr.xmin.to_bits(),
            n,
            s0.to_bits(),
            s1.to_bits(),
        );
        if key == self.key && !self.spacing.is_empty() {
            return;
        }
        self.key = key;
        self.spacing.clear();
        self.cos.clear();
        self.sin.clear();
        for k in 0..n {
            let s = if n == 1 {
                s0
            } else {
                (s0.ln() + (s1.ln() - s0.ln()) * k as f64 / (n - 1) as f64).exp()
            };
            self.spacing.push(s as f32);
            for i in 0..fr.nbins {
                let x = fr.xmin + i as f64 * fr.bin;
                let a = std::f64::consts::TAU * x / s;
                self.cos.push(a.cos() as f32);
                self.sin.push(a.sin() as f32);
            }
        }
    }

    /// The strongest component of `hist` over bins `lo..hi`: (|Z|, spacing index, phase).
    fn strongest(&self, hist: &[f32], lo: usize, hi: usize, stride: usize) -> (f32, usize, f32) {
        strongest(&self.cos, &self.sin, hist, lo, hi, stride)
    }
}

/// [`FourierTable::strongest`] on the tables (`cos`, `sin`: one row of `hist.len()` per spacing).
fn strongest(
    cos: &[f32],
    sin: &[f32],
    hist: &[f32],
    lo: usize,
    hi: usize,
    stride: usize,
) -> (f32, usize, f32) {
    #[cfg(target_arch = "x86_64")]
    if crate::simd::has_avx2() && lo <= hi && hi <= hist.len() && cos.len() == sin.len() {
        // SAFETY: the CPU supports AVX2, lo..hi lies in the histogram and the tables are equally long (all
        // checked): the requirements of `strongest_avx2`.
        return unsafe { strongest_avx2(cos, sin, hist, lo, hi, stride) };
    }
    strongest_impl(cos, sin, hist, lo, hi, stride)
}

/// The portable strongest component (the reference of the AVX2 kernel): eight partial sums per spacing over
/// chunks of eight bins (the last chunk's missing bins count as zero), the lanes added as a tree
/// ([`lane_sum`]); the first spacing of the largest |Z| wins.
fn strongest_impl(
    cos: &[f32],
    sin: &[f32],
    hist: &[f32],
    lo: usize,
    hi: usize,
    stride: usize,
) -> (f32, usize, f32) {
    let n = hist.len();
    let spacings = cos.len().checked_div(n).unwrap_or(0);
    // (|Z|², spacing index, Re Z, Im Z): the phase is taken once, at the end.
    let mut best = (0.0f32, 0usize, 0.0f32, 0.0f32);
    for k in (0..spacings).step_by(stride.max(1)) {
        let c = &cos[k * n + lo..k * n + hi];
        let sn = &sin[k * n + lo..k * n + hi];
        let h = &hist[lo..hi];
        let (mut re8, mut im8) = ([0.0f32; 8], [0.0f32; 8]);
        for i in (0..h.len()).step_by(8) {
            for l in 0..8 {
                let (hv, cv, sv) = match h.get(i + l) {
                    Some(&hv) => (hv, c[i + l], sn[i + l]),
                    None => (0.0, 0.0, 0.0),
                };
                re8[l] += hv * cv;
                im8[l] += hv * sv;
            }
        }
        let (re, im) = (lane_sum(re8), lane_sum(im8));
        let z2 = re * re + im * im;
        if z2 > best.0 {
            best = (z2, k, re, im);
        }
    }
    (best.0.sqrt(), best.1, best.3.atan2(best.2))
}

/// The eight lane sums of one spacing added as the AVX2 kernel adds them: the upper half onto the lower,
/// then lanes 2, 3 onto 0, 1, then lane 1 onto 0 (three dependent additions instead of seven).
#[inline(always)]
fn lane_sum(v: [f32; 8]) -> f32 {
    let a = [v[0] + v[4], v[1] + v[5], v[2] + v[6], v[3] + v[7]];
    (a[0] + a[2]) + (a[1] + a[3])
}

/// [`strongest_impl`] with four spacings at a time: each load of the histogram serves four spacings and
/// their eight sums are independent (one spacing alone waits on the latency of its two additions). The last
/// chunk of fewer than eight bins is read with masked loads (zeros past the end). Every spacing's sums are
/// formed in the same order as in the portable loop (multiply, then add, lane by lane; the lanes added as
/// [`lane_sum`] does), so the result is bit for bit the same.
///
/// # Safety
/// The CPU must support AVX2, `lo <= hi <= hist.len()` and `cos.len() == sin.len()`.
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2")]
unsafe fn strongest_avx2(
    cos: &[f32],
    sin: &[f32],
    hist: &[f32],
    lo: usize,
    hi: usize,
    stride: usize,
) -> (f32, usize, f32) {
    use std::arch::x86_64::*;
    let n = hist.len();
    let spacings = cos.len().checked_div(n).unwrap_or(0);
    let stride = stride.max(1);
    let h = &hist[lo..hi];
    let (chunks, rest) = (h.len() / 8, h.len() % 8);
    // Lanes below `rest` loaded, the others zero.
    let lane = _mm256_setr_epi32(0, 1, 2, 3, 4, 5, 6, 7);
    let mask = _mm256_cmpgt_epi32(_mm256_set1_epi32(rest as i32), lane);
    let mut best = (0.0f32, 0usize, 0.0f32, 0.0f32);
    let mut k = 0;
    while k < spacings {
        let group = if k + 3 * stride < spacings { 4 } else { 1 };
        let ks = [k, k + stride, k + 2 * stride, k + 3 * stride];
        // Rows of the tables for the group (a lone spacing repeats its own row; only the first is kept).
        let row = |g: usize| {
            if g < group {
                ks[g] * n + lo
            } else {
                ks[0] * n + lo
            }
        };
        let (r0, r1, r2, r3) = (row(0), row(1), row(2), row(3));
        // The rows hold h.len() values from each start (k < spacings, so within the tables).
        let (c, sn) = (cos.as_ptr(), sin.as_ptr());
        let hp = h.as_ptr();
        let z = _mm256_setzero_ps();
        let (mut re0, mut re1, mut re2, mut re3) = (z, z, z, z);
        let (mut im0, mut im1, mut im2, mut im3) = (z, z, z, z);
        for i in 0..chunks + (rest > 0) as usize {
            let o = 8 * i;
            // SAFETY: o + 8 <= h.len() for the whole chunks, and every row start r has r + h.len() <=
            // cos.len() = sin.len(); the last, partial chunk reads only its lanes below `rest` (masked).
            unsafe {
                // (Macros, not closures: the vector operations stay in this AVX2 function.)
                macro_rules! ld {
                    ($p:expr) => {
                        if i < chunks {
                            _mm256_loadu_ps($p)
                        } else {
                            _mm256_maskload_ps($p, mask)
                        }
                    };
                }
                let h8 = ld!(hp.add(o));
                re0 = _mm256_add_ps(re0, _mm256_mul_ps(h8, ld!(c.add(r0 + o))));
                im0 = _mm256_add_ps(im0, _mm256_mul_ps(h8, ld!(sn.add(r0 + o))));
                re1 = _mm256_add_ps(re1, _mm256_mul_ps(h8, ld!(c.add(r1 + o))));
                im1 = _mm256_add_ps(im1, _mm256_mul_ps(h8, ld!(sn.add(r1 + o))));
                re2 = _mm256_add_ps(re2, _mm256_mul_ps(h8, ld!(c.add(r2 + o))));
                im2 = _mm256_add_ps(im2, _mm256_mul_ps(h8, ld!(sn.add(r2 + o))));
                re3 = _mm256_add_ps(re3, _mm256_mul_ps(h8, ld!(c.add(r3 + o))));
                im3 = _mm256_add_ps(im3, _mm256_mul_ps(h8, ld!(sn.add(r3 + o))));
            }
        }
        // lane_sum in registers: halves, then lanes 2, 3 onto 0, 1, then lane 1 onto 0.
        macro_rules! sum {
            ($v:expr) => {{
                let v = $v;
                let a = _mm_add_ps(_mm256_castps256_ps128(v), _mm256_extractf128_ps::<1>(v));
                let b = _mm_add_ps(a, _mm_movehl_ps(a, a));
                _mm_cvtss_f32(_mm_add_ss(b, _mm_shuffle_ps::<1>(b, b)))
            }};
        }
        let sums = [
            (sum!(re0), sum!(im0)),
            (sum!(re1), sum!(im1)),
            (sum!(re2), sum!(im2)),
            (sum!(re3), sum!(im3)),
        ];
        for (g, &(re, im)) in sums.iter().enumerate().take(group) {
            let z2 = re * re + im * im;
            if z2 > best.0 {
                best = (z2, ks[g], re, im);
            }
        }
        k += group * stride;
    }
    (best.0.sqrt(), best.1, best.3.atan2(best.2))
}

/// How a candidate V maps plant cells to bins of the bottom-row intercept histogram.
#[derive(Clone, Copy, Debug)]
struct Projection {
    vx: f32,
    vy: f32,
    /// The bottom image row Y.
    yb: f32,
    inv_bin: f32,
    xmin: f32,
    /// Far-cell weight: min(magnification, cap)^power.
    cap: f32,
    power: f32,
    /// Positions must lie in [0, top) (top = bins − 1, so bin ⌊b⌋ + 1 exists).
    top: f32,
}

/// Adds the cells of `set` below V to the intercept histogram `h` and returns the bin range [lo, hi) touched.
/// `h` holds two interleaved histograms: bin i of half q at `h[2i + q]`, cell k of an image row into half
/// k mod 2 (neighbouring cells of a row land in neighbouring bins, and one histogram would chain every add on
/// the previous store; interleaved, the half is an index offset rather than a branch). One dispatch per
/// histogram, not per row.
fn fill(set: &CellSet, p: &Projection, h: &mut [f32]) -> (usize, usize) {
    #[cfg(target_arch = "x86_64")]
    {
        #[target_feature(enable = "avx2")]
        fn with_avx2(set: &CellSet, p: &Projection, h: &mut [f32]) -> (usize, usize) {
            fill_impl::<true>(set, p, h)
        }
        if crate::simd::has_avx2() {
            // SAFETY: the CPU supports AVX2 (checked just above), the only requirement of `with_avx2`.
            return unsafe { with_avx2(set, p, h) };
        }
    }
    fill_impl::<false>(set, p, h)
}

/// `AVX`: compute the cells' positions with AVX2 intrinsics; only instantiated inside an AVX2 function.
#[inline(always)]
fn fill_impl<const AVX: bool>(set: &CellSet, p: &Projection, h: &mut [f32]) -> (usize, usize) {
    let span = p.yb - p.vy;
    let eps = 0.02 * span;
    let (mut lo, mut hi) = (usize::MAX, 0usize);
    for row in &set.rows {
        let dy = row.y - p.vy;
        if dy <= eps {
            continue;
        }
        // One division and one weight per row: x_b = V_x + (x − V_x)·t is affine in x.
        let t = span / dy;
        let m = t.min(p.cap);
        let far = if p.power == 0.0 {
            1.0
        } else if p.power == 0.5 {
            m.sqrt()
        } else if p.power == 1.0 {
            m
        } else {
            m.powf(p.power)
        };
        let (a, b0) = (t * p.inv_bin, (p.vx - p.vx * t - p.xmin) * p.inv_bin);
        let xs = &set.xs[row.start as usize..row.end as usize];
        let ws = &set.ws[row.start as usize..row.end as usize];
        // A row's cells are sorted by x and b = x·a + b0 rises with x (a > 0, rounding is monotone): the
        // cells that land in [0, top) are one run, trimmed from both ends (usually nothing to trim)
        // instead of a test per cell. (NaN counts as outside, as a per-cell test `0 <= b < top` would.)
        let inside = |x: f32| (0.0..p.top).contains(&(x * a + b0));
        let (mut k0, mut k1) = (0, xs.len());
        while k0 < k1 && !inside(xs[k0]) {
            k0 += 1;
        }
        while k1 > k0 && !inside(xs[k1 - 1]) {
            k1 -= 1;
        }
        if k0 == k1 {
            continue;
        }
        lo = lo.min((xs[k0] * a + b0) as usize);
        hi = hi.max((xs[k1 - 1] * a + b0) as usize + 2);
        splat_impl::<AVX>(&xs[k0..k1], &ws[k0..k1], k0 % 2, a, b0, far, h);
    }
    (lo, hi)
}

/// Adds cells to the interleaved intercept histogram `h` (cell i into half (i + `parity`) mod 2): cell i
/// lands at b = x_i·a + b0 (0 ≤ b < bins − 1, which the caller has checked) split linearly between bins ⌊b⌋
/// and ⌊b⌋ + 1 with weight w_i·far. With `AVX` the positions, halves and weights are computed eight at a
/// time, then added one by one in cell order (the sums are those of the plain loop over cells).
#[inline(always)]
#[allow(clippy::too_many_arguments)]
fn splat_impl<const AVX: bool>(
    xs: &[f32],
    ws: &[f32],
    parity: usize,
    a: f32,
    b0: f32,
    far: f32,
    h: &mut [f32],
) {
    // One bounds check for both bins of a cell: [2i + q, 2i + q + 2].
    let mut add = |j: usize, lo: f32, up: f32| {
        let s = &mut h[j..j + 3];
        s[0] += lo;
        s[2] += up;
    };
    let n = xs.len().min(ws.len());
    let (xs, ws) = (&xs[..n], &ws[..n]);
    #[cfg_attr(not(target_arch = "x86_64"), allow(unused_mut))]
    let mut k = 0;
    #[cfg(target_arch = "x86_64")]
    if AVX {
        use std::arch::x86_64::*;
        let (mut idx, mut lo, mut up) = ([0i32; 8], [0.0f32; 8], [0.0f32; 8]);
        // Chunks start at multiples of 8, so lane l holds a cell of half (l + parity) mod 2.
        let q = parity as i32 & 1;
        let (q0, q1) = (q, 1 - q);
        // SAFETY: AVX is only true inside an AVX2 function (`fill`); setr only builds a register.
        let half = unsafe { _mm256_setr_epi32(q0, q1, q0, q1, q0, q1, q0, q1) };
        for (x8, w8) in xs.chunks_exact(8).zip(ws.chunks_exact(8)) {
            // SAFETY: AVX is only true inside an AVX2 function (`fill`), and every load and store is of
            // eight f32 / i32 from or into an array or chunk of eight. The truncating conversion equals
            // `as i32` for 0 <= b < 2^31, which the caller's trimming guarantees (an out-of-range value
            // would give i32::MIN: a wrapped index that the checked adds below reject with a panic).
            unsafe {
                let b = _mm256_add_ps(
                    _mm256_mul_ps(_mm256_loadu_ps(x8.as_ptr()), _mm256_set1_ps(a)),
                    _mm256_set1_ps(b0),
                );
                let i = _mm256_cvttps_epi32(b);
                let f = _mm256_sub_ps(b, _mm256_cvtepi32_ps(i));
                let wt = _mm256_mul_ps(_mm256_loadu_ps(w8.as_ptr()), _mm256_set1_ps(far));
                _mm256_storeu_si256(
                    idx.as_mut_ptr().cast(),
                    _mm256_add_epi32(_mm256_slli_epi32(i, 1), half),
                );
                _mm256_storeu_ps(
                    lo.as_mut_ptr(),
                    _mm256_mul_ps(wt, _mm256_sub_ps(_mm256_set1_ps(1.0), f)),
                );
                _mm256_storeu_ps(up.as_mut_ptr(), _mm256_mul_ps(wt, f));
            }
            for l in 0..8 {
                add(idx[l] as u32 as usize, lo[l], up[l]);
            }
            k += 8;
        }
    }
    // The portable path, and the AVX2 path's last cells: the same operations one cell at a time.
    for l in k..n {
        let b = xs[l] * a + b0;
        let i = b as i32;
        let f = b - i as f32;
        let wt = ws[l] * far;
        let j = (i as u32 as usize) * 2 + ((l + parity) & 1);
        add(j, wt * (1.0 - f), wt * f);
    }
}

#[derive(Clone, Copy)]
struct Frame {
    w: f64,
    h: f64,
    bottom: f64,
    xmin: f64,
    bin: f64,
    nbins: usize,
}

impl VpDetector {
    /// A detector with the given parameters.
    pub fn new(config: VpConfig) -> Self {
        VpDetector {
            config,
            ..Default::default()
        }
    }

    /// The reference hue–saturation histogram for `evidence = "histogram"` (the thesis's backprojection, 5.4;
    /// made with `rowpilot hist`). `None` removes it.
    pub fn set_histogram(&mut self, hist: Option<&crate::histogram::HsHistogram>) {
        self.grid.set_histogram(hist);
    }

    /// The nets of the learned evidence (`evidence = "learned"` and `exg_or_learned`'s second opinion), e.g.
    /// trained on one's own fields (`tests/bench/train_rownet.py`, parsed with
    /// [`crate::rownet::Ensemble::from_files`]); `None`: the embedded ones.
    pub fn set_rownet(&mut self, nets: Option<std::sync::Arc<crate::rownet::Ensemble>>) {
        self.grid.set_rownet(nets);
    }

    /// The nets of the rectified pass (`rectified`; `train_rownet.py --rectified`); `None`: the embedded one.
    pub fn set_rectified_rownet(&mut self, nets: Option<std::sync::Arc<crate::rownet::Ensemble>>) {
        self.rect_nets = nets;
    }

    /// The horizon of a calibrated camera over flat ground ([`crate::geometry::PinholeCamera::horizon`], in the
    /// pixels of the images to come). Parallel ground rows meet on it, so V is searched along it (one angle)
    /// instead of over the plane (angle and distance): a frame in which the rows are short — the end of a
    /// row in view, a gap, seedlings — can no longer trade a wrong distance for a wrong angle. `None`
    /// (an unknown camera, as for a folder of photos) searches the plane.
    pub fn set_horizon(&mut self, horizon: Option<[f64; 3]>) {
        self.horizon = horizon.filter(|l| l.iter().all(|v| v.is_finite()) && l[1].abs() > 1e-6);
    }

    /// The image → ground (`base_link`, z = 0) homography of a calibrated camera
    /// ([`crate::geometry::PinholeCamera::ground_homography`] inverted, in the pixels of the images to come).
    /// With it the centre row is the row nearest the robot on the ground (smallest distance of its ground
    /// line from `base_link`'s origin) instead of the row crossing the bottom image row nearest the image
    /// centre: with a heading error the bottom image row, a metre or so ahead, crosses a row beside the
    /// robot's own, and with rows 15 cm apart a 5° error is enough to pick the neighbour. But after a headland
    /// turn the robot enters between two rows heading into its own, nearer the neighbour: over whole simulated
    /// fields the image rule measured better, and the vision node leaves this off by default
    /// (`center_on_ground`). `None` (photos of an unknown camera) keeps the image rule.
    pub fn set_ground(&mut self, image_to_ground: Option<crate::geometry::Homography>) {
        self.ground = image_to_ground.filter(|h| h.0.iter().all(|v| v.is_finite()));
    }

    /// The plant mask of the last detection (cells above the threshold, before the top band is skipped).
    pub fn plant_mask(&self, out: &mut crate::image::GrayImage) {
        out.resize(self.grid.width, self.grid.height);
        out.data.fill(0);
        let c = self.grid.cell.max(1) as f32;
        for cell in &self.fine.cells {
            let (gx, gy) = (((cell.x + 0.5) / c) as usize, ((cell.y + 0.5) / c) as usize);
            if gx < out.width && gy < out.height {
                out.data[gy * out.width + gx] = 255;
            }
        }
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
        let sky = if self.config.sky_cut
            && self.horizon.is_none()
            && self.ground.is_none()
            && self.config.roi.is_full()
        {
            let k = sky_rows(img);
            if k as f64 > self.config.top_skip * img.height() as f64 {
                k
            } else {
                0
            }
        } else {
            0
        };
        match img.window(0, sky, img.width(), img.height() - sky) {
            Ok(field) if sky > 0 => {
                self.detect_field(field, out);
                out.shift_down(sky as f64);
            }
            _ => self.detect_field(img, out),
        }
    }

    /// [`VpDetector::detect_into`] on the image as it is.
    fn detect_field(&mut self, img: RgbView<'_>, out: &mut Detection) {
        out.clear();
        if self.config.min_structure > 0.0 {
            let cell = cell_size(img.width(), img.height(), self.config.cells_across);
            out.structure = structure_in(img, &self.config.roi, cell, &mut self.structure_cells);
            if is_static(out.structure, self.config.min_structure) {
                return;
            }
        }
        match self.resolved_evidence() {
            Evidence::ExgOrLearned => {
                let trust = self.config.exg_trust;
                let trusted = self
                    .detect_with(
                        img,
                        Evidence::Exg,
                        out,
                        self.config.exg_max_cover,
                        Some(trust),
                    )
                    .is_some_and(|comb| trusts(trust, comb));
                if !trusted {
                    self.detect_with(img, Evidence::Learned, out, f64::INFINITY, None);
                }
            }
            e => {
                self.detect_with(img, e, out, f64::INFINITY, None);
            }
        }
    }

    /// The evidence `detect_into` uses: `auto` resolved by whether the camera is calibrated.
    fn resolved_evidence(&self) -> Evidence {
        match self.config.evidence {
            Evidence::Auto if self.horizon.is_some() => Evidence::Exg,
            Evidence::Auto => Evidence::ExgOrLearned,
            e => e,
        }
    }

    /// One detection with `evidence` (not `auto` or `exg_or_learned`); returns `out.comb`. Stops after the
    /// plant cells (no rows) when they cover at least `max_cover` of the voting cells. `exg_trust`: the rule
    /// of `exg_or_learned`'s ExG detection, which `rectified_exg` applies to the detections it keeps.
    fn detect_with(
        &mut self,
        img: RgbView<'_>,
        evidence: Evidence,
        out: &mut Detection,
        max_cover: f64,
        exg_trust: Option<[f64; 3]>,
    ) -> Option<[f64; 2]> {
        let structure = out.structure;
        out.clear();
        out.structure = structure;
        out.evidence = Some(evidence);
        let (w, h) = (img.width(), img.height());
        let cell = cell_size(w, h, self.config.cells_across);
        out.cover = self.plant_cells(img, cell, evidence, max_cover);
        if self.fine.cells.len() < 8 || out.cover >= max_cover {
            return None;
        }
        let fr = Frame::new(w, h, self.config.bin_frac);
        self.table.prepare(&fr, &self.config);
        self.coarse_table
            .prepare(&fr.coarser(self.config.coarse_bin_factor), &self.config);
        let total: f32 = self.fine.cells.iter().map(|c| c.w).sum();

        let cfg = self.config.clone();
        let best = match self.horizon {
            Some(l) => self.search_on_horizon(&fr, l, total),
            None => self.search_plane(&fr, total),
        };
        let (score, vp) = best?;
        self.score(&fr, vp, total);
        match cfg.rows {
            VpRows::Peaks => self.find_peaks(&fr),
            VpRows::Comb => self.comb_rows(&fr),
        }
        if self.peaks.is_empty() {
            return None;
        }
        let spacing = median_gap(&self.peaks, &mut self.gaps).unwrap_or(fr.w / 6.0);
        out.rows
            .extend(self.peaks.iter().map(|&(xb, _)| row_segment(&fr, vp, xb)));

        // Centre row: eligible rows reach the bottom quarter; closest bottom crossing to the centre, or with
        // a calibrated camera the row nearest the robot on the ground.
        let xc = (fr.w - 1.0) / 2.0;
        let eligible = self
            .peaks
            .iter()
            .map(|&(xb, _)| xb)
            .filter(|&xb| lowest_y(&fr, vp, xb) >= 0.75 * fr.h - 1.0);
        let center_xb = match &self.ground {
            Some(g) => eligible
                .filter_map(|xb| Some((xb, ground_offset(g, &fr, vp, xb)?)))
                .min_by(|a, b| a.1.total_cmp(&b.1))
                .map(|(xb, _)| xb),
            None => eligible.min_by(|a, b| (a - xc).abs().total_cmp(&(b - xc).abs())),
        };
        let strongest = self.peaks.iter().map(|p| p.1).fold(0.0f32, f32::max);
        let tooth = center_xb.and_then(|xb0| {
            let m = self.peaks.iter().find(|p| p.0 == xb0)?.1;
            Some(if strongest > 0.0 {
                (m / strongest) as f64
            } else {
                0.0
            })
        });
        out.center = center_xb.map(|xb0| {
            let mut line = None;
            let xb = if self.config.center_median {
                let mut xb = self.center_median(&fr, vp, xb0, spacing);
                let plain = xb;
                if self.config.rectified
                    && (xb - vp[0]).atan2(fr.bottom - vp[1]).to_degrees().abs()
                        <= self.config.rectified_max_deg
                    && (evidence == Evidence::Learned
                        || (self.config.rectified_exg
                            && exg_trust
                                .zip(tooth)
                                .is_some_and(|(k, t)| trusts(k, [score as f64, t]))
                            && self.grid.prepare_rectified(img, cell)))
                    && let Some((x, r)) = self.rectified_crossing(&fr, vp, xb, spacing)
                {
                    xb = x;
                    if self.config.rectified_fit > 0.0 {
                        line =
                            self.rectified_line(&fr, &r, xb, self.config.rectified_fit * spacing);
                    }
                    let k = self.config.rectified_blend;
                    let rect = line.unwrap_or_else(|| row_segment(&fr, vp, xb));
                    if k > 0.0
                        && (rect.x1 - plain).abs() <= self.config.rectified_blend_gate * spacing
                    {
                        let blend = mix_segments(&row_segment(&fr, vp, plain), &rect, k);
                        xb = blend.x1;
                        line = Some(blend);
                    }
                }
                if evidence == Evidence::Learned
                    && self.config.exg_center > 0.0
                    && let Some(x) = self.exg_crossing(img, cell, &fr, vp, xb, spacing)
                {
                    xb = x;
                    line = None;
                }
                // The row list carries the same centre row.
                if let Some(k) = self.peaks.iter().position(|p| p.0 == xb0) {
                    out.rows[k] = line.unwrap_or_else(|| row_segment(&fr, vp, xb));
                }
                xb
            } else {
                xb0
            };
            let (refined, extent) = self.refine(&fr, vp, xb, spacing);
            out.center_extent = extent;
            if self.config.refine_center
                || (self.horizon.is_some() && self.config.refine_with_horizon)
            {
                refined
            } else {
                line.unwrap_or_else(|| row_segment(&fr, vp, xb))
            }
        });
        out.vanishing_point = Some(vp);
        out.quality = (score as f64).clamp(0.0, 1.0);
        out.comb = tooth.map(|t| [score as f64, t]);
        out.comb
    }

    /// V on the horizon `l` at angle ψ from the vertical through the bottom centre (`None` if the ray from
    /// the bottom centre does not meet the horizon above the image bottom).
    fn vp_on_horizon(fr: &Frame, l: [f64; 3], psi: f64) -> Option<[f64; 2]> {
        let (bx, by) = ((fr.w - 1.0) / 2.0, fr.bottom);
        let (dx, dy) = (psi.sin(), -psi.cos());
        let den = l[0] * dx + l[1] * dy;
        if den.abs() < 1e-12 {
            return None;
        }
        let r = -(l[0] * bx + l[1] * by + l[2]) / den;
        (r > 1.0 && r.is_finite()).then_some([bx + r * dx, by + r * dy])
    }

    /// The 1-D search along a known horizon: a coarse sweep of ψ (as many steps as the plane search's whole
    /// grid has angles × distances / 4), then three local refinements.
    fn search_on_horizon(
        &mut self,
        fr: &Frame,
        l: [f64; 3],
        total: f32,
    ) -> Option<(f32, [f64; 2])> {
        let cfg = self.config.clone();
        let psi_max = cfg.psi_max_deg.to_radians();
        let n = (cfg.psi_steps * cfg.r_steps / 4).max(9);
        let dpsi = 2.0 * psi_max / (n - 1) as f64;
        let mut best: Option<(f32, f64)> = None;
        for i in 0..n {
            let psi = -psi_max + i as f64 * dpsi;
            let Some(vp) = Self::vp_on_horizon(fr, l, psi) else {
                continue;
            };
            let s = self.score_set(fr, vp, total, true);
            if best.is_none_or(|b| s > b.0) {
                best = Some((s, psi));
            }
        }
        let (mut score, mut psi) = best?;
        let mut sp = dpsi;
        for it in 0..3 {
            sp /= 2.5;
            let coarse = it < cfg.coarse_refinements;
            if !coarse && (it == 0 || it == cfg.coarse_refinements) {
                score = self.score_set(fr, Self::vp_on_horizon(fr, l, psi)?, total, false);
            }
            let p0 = psi;
            for i in -2i32..=2 {
                let p = p0 + i as f64 * sp;
                if i == 0 || p.abs() > psi_max {
                    continue;
                }
                let Some(vp) = Self::vp_on_horizon(fr, l, p) else {
                    continue;
                };
                let s = self.score_set(fr, vp, total, coarse);
                if s > score {
                    (score, psi) = (s, p);
                }
            }
        }
        Some((score, Self::vp_on_horizon(fr, l, psi)?))
    }

    /// The search over the image plane: a coarse polar grid, then three local refinements from each of the
    /// `starts` best separated grid points (the best refined one wins).
    fn search_plane(&mut self, fr: &Frame, total: f32) -> Option<(f32, [f64; 2])> {
        let fr = *fr;
        let cfg = self.config.clone();
        let psi_max = cfg.psi_max_deg.to_radians();
        let dpsi = 2.0 * psi_max / (cfg.psi_steps.max(2) - 1) as f64;
        let (lr0, lr1) = ((cfg.r_min * fr.h).ln(), (cfg.r_max * fr.h).ln());
        let dlr = (lr1 - lr0) / (cfg.r_steps.max(2) - 1) as f64;
        let vy_max = cfg.vp_max_y * fr.h;
        let (np, nr) = (cfg.psi_steps, cfg.r_steps);
        self.grid_scores.clear();
        self.grid_scores.resize(np * nr, f32::MIN);
        for i in 0..np {
            let psi = -psi_max + i as f64 * dpsi;
            for j in 0..nr {
                let lr = lr0 + j as f64 * dlr;
                let vp = vp_of(&fr, psi, lr.exp());
                if vp[1] > vy_max {
                    continue;
                }
                self.grid_scores[i * nr + j] = self.score_set(&fr, vp, total, true);
            }
        }
        // Start points: the grid's local maxima (8-neighbourhood), best first.
        self.starts.clear();
        for i in 0..np {
            for j in 0..nr {
                let s = self.grid_scores[i * nr + j];
                if s == f32::MIN {
                    continue;
                }
                let mut is_max = true;
                for di in -1i64..=1 {
                    for dj in -1i64..=1 {
                        let (a, b) = (i as i64 + di, j as i64 + dj);
                        if (di, dj) == (0, 0) || a < 0 || b < 0 || a >= np as i64 || b >= nr as i64
                        {
                            continue;
                        }
                        let o = self.grid_scores[a as usize * nr + b as usize];
                        // Ties: the first in grid order is the maximum.
                        if o > s || (o == s && (a as usize * nr + (b as usize)) < i * nr + j) {
                            is_max = false;
                        }
                    }
                }
                if is_max {
                    self.starts
                        .push((s, -psi_max + i as f64 * dpsi, lr0 + j as f64 * dlr));
                }
            }
        }
        self.starts
            .sort_by(|a, b| b.0.total_cmp(&a.0).then(a.1.total_cmp(&b.1)));
        self.starts.truncate(cfg.starts.max(1));
        // Every start is refined on the coarse cells; the best of them on the fine cells goes on alone.
        let mut winner: Option<(f32, f64, f64, f64, f64)> = None;
        for k in 0..self.starts.len() {
            let mut best = self.starts[k];
            let (mut sp, mut sr) = (dpsi, dlr);
            for it in 0..3 {
                if it == cfg.coarse_refinements {
                    break;
                }
                sp /= 2.5;
                sr /= 2.5;
                best = self.refine_plane(&fr, total, best, sp, sr, true, 2);
            }
            let fine = self.score_set(&fr, vp_of(&fr, best.1, best.2.exp()), total, false);
            if winner.is_none_or(|w| fine > w.0) {
                winner = Some((fine, best.1, best.2, sp, sr));
            }
        }
        let (score, psi, lr, mut sp, mut sr) = winner?;
        let mut best = (score, psi, lr);
        for _ in cfg.coarse_refinements.min(3)..3 {
            sp /= 2.5;
            sr /= 2.5;
            best = self.refine_plane(
                &fr,
                total,
                best,
                sp,
                sr,
                false,
                cfg.fine_reach.max(1) as i32,
            );
        }
        let (s, psi, lr) = best;
        Some((s, vp_of(&fr, psi, lr.exp())))
    }

    /// One local refinement of V: the (2n + 1)² grid of steps `sp` (ψ) and `sr` (ln r) around `best`.
    #[allow(clippy::too_many_arguments)]
    fn refine_plane(
        &mut self,
        fr: &Frame,
        total: f32,
        mut best: (f32, f64, f64),
        sp: f64,
        sr: f64,
        coarse: bool,
        n: i32,
    ) -> (f32, f64, f64) {
        let psi_max = self.config.psi_max_deg.to_radians();
        let vy_max = self.config.vp_max_y * fr.h;
        let (_, p0, r0) = best;
        for i in -n..=n {
            for j in -n..=n {
                if (i, j) == (0, 0) {
                    continue;
                }
                let (psi, lr) = (p0 + i as f64 * sp, r0 + j as f64 * sr);
                let vp = vp_of(fr, psi, lr.exp());
                if vp[1] > vy_max || psi.abs() > psi_max {
                    continue;
                }
                let s = self.score_set(fr, vp, total, coarse);
                if s > best.0 {
                    best = (s, psi, lr);
                }
            }
        }
        best
    }

    /// The score of a vanishing point for `img` (for diagnostics and tests).
    pub fn score_at(&mut self, img: RgbView<'_>, vp: [f64; 2]) -> f32 {
        let (w, h) = (img.width(), img.height());
        let cell = cell_size(w, h, self.config.cells_across);
        let evidence = match self.resolved_evidence() {
            Evidence::ExgOrLearned => Evidence::Exg,
            e => e,
        };
        self.plant_cells(img, cell, evidence, f64::INFINITY);
        let fr = Frame::new(w, h, self.config.bin_frac);
        self.table.prepare(&fr, &self.config);
        self.coarse_table
            .prepare(&fr.coarser(self.config.coarse_bin_factor), &self.config);
        let total: f32 = self.fine.cells.iter().map(|c| c.w).sum();
        self.score(&fr, vp, total)
    }

    /// Fills the fine and coarse cell sets with the plant cells of `evidence`; returns their cover, the
    /// fraction of the voting cells that are plant cells (0 without evidence). At a cover of `limit` or more
    /// the sets stay empty (nothing is built that the caller would not use).
    fn plant_cells(
        &mut self,
        img: RgbView<'_>,
        cell: usize,
        evidence: Evidence,
        limit: f64,
    ) -> f64 {
        self.fine.clear();
        self.coarse.clear();
        let c = &self.config;
        let gain = match evidence {
            Evidence::Exg | Evidence::Auto | Evidence::ExgOrLearned
                if c.exg_reference_grey > 0.0 =>
            {
                (crate::plants::mean_grey_in(img, &c.roi) / c.exg_reference_grey).clamp(0.25, 2.0)
            }
            _ => 1.0,
        };
        let min_exg = (c.min_exg as f64 * gain).round() as i32;
        // The cap on a plant cell's weight in this detection, scaled by the light as `min_exg`.
        let max_weight = (c.max_weight as f64 * gain) as f32;
        self.grid.set_roi(self.config.roi);
        // No split between plants and soil (a one-coloured image): nothing to detect.
        let Some(t) = self.grid.evidence(
            img,
            cell,
            evidence,
            min_exg,
            c.dark_kernel_frac,
            c.dark_offset,
        ) else {
            return 0.0;
        };
        let (gw, gh) = (self.grid.width, self.grid.height);
        let c = cell as f32;
        // The far field, where the rows converge into one green band, says little about where they converge:
        // only the lower part of the image votes.
        let gy0 = (self.config.top_skip * gh as f64) as usize;
        // Plants everywhere is no row structure either (and would make every bin a peak). The voting cells
        // are those inside the region of interest.
        let voting = self.grid.inside_cells(gy0.min(gh));
        let plants = (self.grid.data.get(gy0.min(gh) * gw..).unwrap_or(&[]))
            .iter()
            .filter(|&&v| v > t)
            .count();
        let cover = plants as f64 / voting.max(1) as f64;
        if cover > self.config.max_cover || cover >= limit {
            return cover;
        }
        for gy in gy0..gh {
            for gx in 0..gw {
                let v = self.grid.data[gy * gw + gx];
                if v > t {
                    self.fine.push(Cell {
                        x: (gx as f32 + 0.5) * c - 0.5,
                        y: (gy as f32 + 0.5) * c - 0.5,
                        w: ((v - t) as f32).min(max_weight),
                    });
                }
            }
        }
        self.group_cells(t, gy0, c, max_weight);
        cover
    }

    /// Fills the coarse set: m × m blocks of the plant cells (m = `coarse_block`; weights summed, x weighted,
    /// y at the block centre) for the coarse grid, which needs 1/m² of the work for the same picture. Cell
    /// weights are capped at `max_weight`, as the fine cells' are.
    fn group_cells(&mut self, t: i32, gy0: usize, c: f32, max_weight: f32) {
        self.coarse.clear();
        if self.fine.cells.is_empty() {
            return;
        }
        let m = self.config.coarse_block.max(1);
        let (gw, gh) = (self.grid.width, self.grid.height);
        let mut gy = gy0;
        while gy + m <= gh {
            let y = (gy as f32 + m as f32 / 2.0) * c - 0.5;
            let mut gx = 0;
            while gx + m <= gw {
                let (mut sw, mut sx) = (0.0f32, 0.0f32);
                for dy in 0..m {
                    for dx in 0..m {
                        let v = self.grid.data[(gy + dy) * gw + gx + dx];
                        if v > t {
                            let w = ((v - t) as f32).min(max_weight);
                            sw += w;
                            sx += w * ((gx + dx) as f32 + 0.5);
                        }
                    }
                }
                if sw > 0.0 {
                    self.coarse.push(Cell {
                        x: sx / sw * c - 0.5,
                        y,
                        w: sw,
                    });
                }
                gx += m;
            }
            gy += m;
        }
    }

    /// Fills `hist` with the weighted bottom-row intercepts for V and returns its score (`VpScore`), from the
    /// fine or the coarse cell set.
    fn score(&mut self, fr: &Frame, vp: [f64; 2], total: f32) -> f32 {
        self.score_set(fr, vp, total, false)
    }

    fn score_set(&mut self, fr: &Frame, vp: [f64; 2], total: f32, coarse: bool) -> f32 {
        let frc;
        let fr = if coarse && self.config.coarse_bin_factor > 1 {
            frc = fr.coarser(self.config.coarse_bin_factor);
            &frc
        } else {
            fr
        };
        // Two interleaved histograms (cell k into half k mod 2, summed at the end): neighbouring cells of a
        // row land in neighbouring bins, and one histogram would chain every add on the previous store.
        let n = fr.nbins;
        self.halves.clear();
        self.halves.resize(2 * n, 0.0);
        self.hist.clear();
        self.hist.resize(n, 0.0);
        let (vx, vy) = (vp[0] as f32, vp[1] as f32);
        let proj = Projection {
            vx,
            vy,
            yb: fr.bottom as f32,
            inv_bin: 1.0 / fr.bin as f32,
            xmin: fr.xmin as f32,
            cap: self.config.far_weight_cap.max(1.0) as f32,
            power: self.config.far_weight_power as f32,
            top: (fr.nbins - 1) as f32,
        };
        let set = if coarse { &self.coarse } else { &self.fine };
        let (lo, hi) = fill(set, &proj, &mut self.halves);
        let hi = hi.min(n);
        if lo < hi {
            for (h, q) in self.hist[lo..hi]
                .iter_mut()
                .zip(self.halves[2 * lo..2 * hi].chunks_exact(2))
            {
                *h = q[0] + q[1];
            }
        }
        if lo >= hi || total <= 0.0 {
            return 0.0;
        }
        match self.config.score {
            VpScore::Periodicity => {
                let stride = if coarse {
                    self.config.coarse_spacing_stride
                } else {
                    1
                };
                let table = if coarse && self.config.coarse_bin_factor > 1 {
                    &self.coarse_table
                } else {
                    &self.table
                };
                table.strongest(&self.hist, lo, hi, stride).0 / total
            }
            VpScore::Concentration => self.concentration(fr, total),
        }
    }

    /// Σh²/Σw of the smoothed histogram, corrected for a pure change of scale.
    fn concentration(&self, fr: &Frame, total: f32) -> f32 {
        let mut s2 = 0.0f32;
        let mut prev = 0.0f32;
        let (mut m0, mut m1) = (0.0f32, 0.0f32);
        for i in 0..fr.nbins {
            let cur = self.hist[i];
            let next = if i + 1 < fr.nbins {
                self.hist[i + 1]
            } else {
                0.0
            };
            let v = 0.25 * prev + 0.5 * cur + 0.25 * next;
            s2 += v * v;
            prev = cur;
            m0 += cur;
            m1 += cur * i as f32;
        }
        if m0 <= 0.0 {
            return 0.0;
        }
        // Scale invariance: a wrong V also stretches or squeezes the whole histogram, and squeezing alone
        // raises Σh². Multiplying by the mean absolute deviation (in bins) cancels a pure change of scale, so
        // what is left rewards rows, not compression.
        let mean = m1 / m0;
        let mad: f32 = self
            .hist
            .iter()
            .enumerate()
            .map(|(i, &h)| h * (i as f32 - mean).abs())
            .sum::<f32>()
            / m0;
        s2 / total * mad.max(1.0) * (m0 / total)
    }

    /// The comb rows: teeth of the strongest Fourier component of `hist`, each moved to its local centroid.
    fn comb_rows(&mut self, fr: &Frame) {
        self.peaks.clear();
        let n = self.hist.len();
        let lo = self.hist.iter().position(|&h| h > 0.0).unwrap_or(n);
        let hi = self
            .hist
            .iter()
            .rposition(|&h| h > 0.0)
            .map_or(0, |i| i + 1);
        if lo >= hi {
            return;
        }
        let (_, k, phase) = self.table.strongest(&self.hist, lo, hi, 1);
        let s = self.table.spacing[k] as f64;
        // Teeth at x = u0 + j·s, u0 = phase·s/2π.
        let u0 = phase as f64 * s / std::f64::consts::TAU;
        let (x_lo, x_hi) = (fr.xmin, fr.xmin + (n - 1) as f64 * fr.bin);
        let j0 = ((x_lo - u0) / s).floor() as i64;
        let j1 = ((x_hi - u0) / s).ceil() as i64;
        let reach = s / 3.0;
        let mut strongest = 0.0f64;
        for j in j0..=j1 {
            let x = u0 + j as f64 * s;
            let b0 = (((x - reach - fr.xmin) / fr.bin).ceil().max(0.0)) as usize;
            let b1 = ((((x + reach - fr.xmin) / fr.bin).floor()) as i64).min(n as i64 - 1);
            if b1 < b0 as i64 {
                continue;
            }
            let (mut m0, mut m1) = (0.0f64, 0.0f64);
            for b in b0..=b1 as usize {
                let h = self.hist[b] as f64;
                m0 += h;
                m1 += h * (fr.xmin + b as f64 * fr.bin);
            }
            if m0 > 0.0 {
                self.peaks.push((m1 / m0, m0 as f32));
                strongest = strongest.max(m0);
            }
        }
        // A tooth with a few stray cells is not a row.
        let floor = (self.config.peak_rel as f64 * 0.25 * strongest) as f32;
        self.peaks.retain(|p| p.1 >= floor);
    }

    fn find_peaks(&mut self, fr: &Frame) {
        let n = self.hist.len();
        self.smooth.clear();
        self.smooth.resize(n, 0.0);
        let k = [1.0f32, 4.0, 6.0, 4.0, 1.0];
        for i in 0..n {
            let mut acc = 0.0;
            for (j, kj) in k.iter().enumerate() {
                let idx = i as isize + j as isize - 2;
                if idx >= 0 && (idx as usize) < n {
                    acc += kj * self.hist[idx as usize];
                }
            }
            self.smooth[i] = acc / 16.0;
        }
        let max = self.smooth.iter().copied().fold(0.0f32, f32::max);
        self.peaks.clear();
        if max <= 0.0 {
            return;
        }
        let reach = 3usize;
        for i in 1..n.saturating_sub(1) {
            let v = self.smooth[i];
            if v < self.config.peak_rel * max {
                continue;
            }
            let lo = i.saturating_sub(reach);
            let hi = (i + reach).min(n - 1);
            let is_max =
                (lo..=hi).all(|j| j == i || self.smooth[j] < v || (self.smooth[j] == v && j > i));
            if !is_max {
                continue;
            }
            // Parabolic sub-bin position.
            let (a, b, c) = (self.smooth[i - 1], v, self.smooth[i + 1]);
            let den = a - 2.0 * b + c;
            let off = if den.abs() > 1e-12 {
                0.5 * (a - c) / den
            } else {
                0.0
            };
            let xb = fr.xmin + (i as f64 + off.clamp(-0.5, 0.5) as f64) * fr.bin;
            self.peaks.push((xb, v));
        }
    }

    /// The centre row's bottom crossing moved to the weighted median of the plant cells' crossings near it
    /// (within a third of a spacing, then ×0.6 per step down to 20/512 of the width, three steps). A median
    /// of the cells, not of the far-weighted histogram: the far cells' crossings scatter most, and a big
    /// leaf or a weed to one side moves a centroid more than a median.
    fn center_median(&mut self, fr: &Frame, vp: [f64; 2], xb0: f64, spacing: f64) -> f64 {
        let (vx, vy) = (vp[0], vp[1]);
        let span = fr.bottom - vy;
        let min_reach = 20.0 / 512.0 * fr.w;
        let reach = (spacing / 3.0).max(min_reach);
        // The three windows lie within 3 reaches of the start (each step moves the centre by at most the
        // window's reach, which never grows): their cells' crossings go into a histogram of half-pixel bins
        // once, and each window's weighted median is read off its cumulative sum (no sorting).
        self.crossings.reset(xb0 - 3.0 * reach, 6.0 * reach);
        let weight = self
            .config
            .median_weight
            .unwrap_or(if self.horizon.is_some() {
                MedianWeight::Exg
            } else {
                MedianWeight::InverseVariance
            });
        for c in &self.fine.cells {
            let dy = c.y as f64 - vy;
            if dy <= 0.02 * span {
                continue;
            }
            let cxb = vx + (c.x as f64 - vx) * span / dy;
            self.crossings.add(
                cxb,
                match weight {
                    MedianWeight::Exg => c.w,
                    MedianWeight::InverseVariance => {
                        let inv_t = (dy / span) as f32;
                        inv_t * inv_t
                    }
                },
            );
        }
        self.crossings.median(xb0, reach, min_reach)
    }

    /// The centre row's bottom crossing from the ExG plant cells near the learned evidence's crossing `xb`
    /// (`exg_center`): their crossings through V within `exg_center · spacing` of `xb`, weighted 1/t², and
    /// their median in three shrinking windows as in `center_median`. `None` if the image has no ExG
    /// split or fewer than about three near cells' weight there (the net's crossing stays).
    fn exg_crossing(
        &mut self,
        img: RgbView<'_>,
        cell: usize,
        fr: &Frame,
        vp: [f64; 2],
        xb: f64,
        spacing: f64,
    ) -> Option<f64> {
        /// Least weight (Σ 1/t², a near cell counting 1) for the ExG crossing to replace the net's.
        const MIN_WEIGHT: f32 = 3.0;
        let c = &self.config;
        let t = self.exg.evidence(
            img,
            cell,
            Evidence::Exg,
            c.min_exg,
            c.dark_kernel_frac,
            c.dark_offset,
        )?;
        // At most a whole spacing (a larger value would reach the neighbouring rows' plants).
        let reach = c.exg_center.min(1.0) * spacing;
        let min_reach = (8.0 / 512.0 * fr.w).min(reach);
        let (gw, gh) = (self.exg.width, self.exg.height);
        let gy0 = (c.top_skip * gh as f64) as usize;
        let (vx, vy) = (vp[0], vp[1]);
        let span = fr.bottom - vy;
        let cs = cell as f64;
        self.crossings.reset(xb - reach, 2.0 * reach);
        let mut total = 0.0f32;
        for gy in gy0..gh {
            let dy = (gy as f64 + 0.5) * cs - 0.5 - vy;
            if dy <= 0.02 * span {
                continue;
            }
            let a = dy / span;
            for (gx, &v) in self.exg.data[gy * gw..(gy + 1) * gw].iter().enumerate() {
                if v <= t {
                    continue;
                }
                let cxb = vx + ((gx as f64 + 0.5) * cs - 0.5 - vx) / a;
                let w = (a * a) as f32;
                if (cxb - xb).abs() < reach && self.crossings.add(cxb, w) {
                    total += w;
                }
            }
        }
        (total >= MIN_WEIGHT).then(|| self.crossings.median(xb, reach, min_reach))
    }

    /// The centre row's bottom crossing from the rectified pass (`rectified`) near `xb0`: each cell of the
    /// rectified grid above [`RECTIFIED_MIN_LEVEL`] crosses the bottom row at its own x, weighted by its
    /// probability / t² (t its row's magnification, as `center_median`); the windowed median around `xb0`.
    /// `None` when the pass cannot run (no learned cells, other nets) or no cell is near.
    fn rectified_crossing(
        &mut self,
        fr: &Frame,
        vp: [f64; 2],
        xb0: f64,
        spacing: f64,
    ) -> Option<(f64, crate::rownet::Rectification)> {
        let nets = match &self.rect_nets {
            Some(n) => &**n,
            None => crate::rownet::Ensemble::embedded_rectified().ok()?,
        };
        let mut r = crate::rownet::Rectification::new(vp, fr.bottom);
        if self.config.rectified_spacing > 0.0 {
            // NaN-safe (no clamp): a NaN scale makes the pass refuse the frame.
            let s = (spacing / (self.config.rectified_spacing * fr.w))
                .min(self.config.rectified_max_scale)
                .max(1.0);
            r = r.zoomed((fr.w - 1.0) / 2.0, s);
        }
        if !self.grid.rectified(nets, &r, &mut self.rect) {
            return None;
        }
        let (gw, gh, cs) = (self.grid.width, self.grid.height, self.grid.cell as f64);
        let (vy, span) = (vp[1], fr.bottom - vp[1]);
        let min_reach = 20.0 / 512.0 * fr.w;
        let reach = (spacing / 3.0).max(min_reach);
        self.crossings.reset(xb0 - 3.0 * reach, 6.0 * reach);
        let mut total = 0.0f32;
        for gy in 0..gh {
            let dy = (gy as f64 + 0.5) * cs - 0.5 - vy;
            if dy <= 0.0 || span <= 0.0 {
                continue;
            }
            let inv_t = (dy / span) as f32;
            for (gx, &v) in self.rect[gy * gw..(gy + 1) * gw].iter().enumerate() {
                if v < RECTIFIED_MIN_LEVEL {
                    continue;
                }
                let w = v as f32 / 255.0 * inv_t * inv_t;
                if self
                    .crossings
                    .add(r.bottom_crossing((gx as f64 + 0.5) * cs - 0.5), w)
                {
                    total += w;
                }
            }
        }
        (total > 0.0).then(|| (self.crossings.median(xb0, reach, min_reach), r))
    }

    /// The centre row as the weighted least-squares line x = a y + b (`rectified_fit`) through the image
    /// positions of the last rectified pass's cells (frame `r`) above [`RECTIFIED_MIN_LEVEL`] whose column
    /// crosses the bottom row within `reach` of `xb`: the cell at x′ in image row y lies at
    /// x = V_x + (x_b(x′) − V_x) / t, weighted by its probability / t (the plain median's 1/t² would let the
    /// near end, where big plants blur the row, decide the angle as well). From the bottom row up to V (or
    /// the image top), as the line from V. `None` with 10 such cells or fewer, or all in one image row.
    fn rectified_line(
        &self,
        fr: &Frame,
        r: &crate::rownet::Rectification,
        xb: f64,
        reach: f64,
    ) -> Option<Segment> {
        const MIN_CELLS: usize = 10;
        let (gw, gh, cs) = (self.grid.width, self.grid.height, self.grid.cell as f64);
        let rect = &self.rect;
        let vx = r.vp[0];
        let mut n = 0usize;
        let pts = (0..gh)
            .filter_map(|gy| {
                let y = (gy as f64 + 0.5) * cs - 0.5;
                Some((gy, y, r.magnification(y)?))
            })
            .flat_map(|(gy, y, t)| {
                rect[gy * gw..(gy + 1) * gw]
                    .iter()
                    .enumerate()
                    .filter_map(move |(gx, &v)| {
                        let xbc = r.bottom_crossing((gx as f64 + 0.5) * cs - 0.5);
                        (v >= RECTIFIED_MIN_LEVEL && (xbc - xb).abs() < reach)
                            .then(|| (vx + (xbc - vx) / t, y - fr.bottom, v as f64 / 255.0 / t))
                    })
            })
            .inspect(|_| n += 1);
        let (a, b) = crate::lines::fit_x_of_y(pts)?;
        if n <= MIN_CELLS || !(a.is_finite() && b.is_finite()) {
            return None;
        }
        let y_top = r.vp[1].max(0.0);
        Some(Segment {
            x1: b,
            y1: fr.bottom,
            x2: b + a * (y_top - fr.bottom),
            y2: y_top,
        })
    }

    /// The centre row refined by a band fit, and the image-y extent [far, near] of the plant cells in the
    /// band (the far end is the 10 % quantile by count, so a stray weed far up the band does not stretch it).
    fn refine(
        &mut self,
        fr: &Frame,
        vp: [f64; 2],
        xb: f64,
        spacing: f64,
    ) -> (Segment, Option<[f64; 2]>) {
        let model = row_segment(fr, vp, xb);
        let band = (self.config.band_frac * spacing).max(2.0 * fr.bin);
        let (vx, vy) = (vp[0], vp[1]);
        let span = fr.bottom - vy;
        let in_band = |c: &Cell| {
            let dy = c.y as f64 - vy;
            if dy <= 0.02 * span {
                return false;
            }
            let cxb = vx + (c.x as f64 - vx) * span / dy;
            (cxb - xb).abs() < band
        };
        self.extent.clear();
        self.extent
            .extend(self.fine.cells.iter().filter(|c| in_band(c)).map(|c| c.y));
        let extent = (!self.extent.is_empty()).then(|| {
            let k = self.extent.len() / 10;
            let (_, far, _) = self.extent.select_nth_unstable_by(k, f32::total_cmp);
            let far = *far as f64;
            let near = self.extent.iter().copied().fold(f32::MIN, f32::max) as f64;
            [far, near]
        });
        let pts = self
            .fine
            .cells
            .iter()
            .filter(|c| in_band(c))
            .map(|c| (c.x as f64, c.y as f64, c.w as f64));
        let Some((m, d)) = fit_tls(pts) else {
            return (model, extent);
        };
        if d[1].abs() < 1e-6 {
            return (model, extent);
        }
        let fitted = Segment {
            x1: m[0] - d[0] / d[1] * m[1],
            y1: 0.0,
            x2: m[0] + d[0] / d[1] * (fr.bottom - m[1]),
            y2: fr.bottom,
        };
        let diff = (fitted.angle_to_vertical_deg() - model.angle_to_vertical_deg()).abs();
        let shift = fitted
            .x_at(fr.bottom)
            .map_or(f64::INFINITY, |x| (x - xb).abs());
        if diff <= self.config.max_refine_deg && shift <= band {
            (fitted, extent)
        } else {
            (model, extent)
        }
    }
}

impl Frame {
    /// The same frame with bins `factor` times wider (the coarse search's histogram).
    fn coarser(&self, factor: usize) -> Frame {
        let bin = self.bin * factor.max(1) as f64;
        Frame {
            bin,
            nbins: (3.0 * self.w / bin).ceil() as usize + 1,
            ..*self
        }
    }

    /// The intercept histogram covers x_b in [−w, 2w) in bins of `bin_frac · w`.
    fn new(w: usize, h: usize, bin_frac: f64) -> Self {
        let bin = (w as f64 * bin_frac).max(1.0);
        Frame {
            w: w as f64,
            h: h as f64,
            bottom: h as f64 - 1.0,
            xmin: -(w as f64),
            bin,
            nbins: (3.0 * w as f64 / bin).ceil() as usize + 1,
        }
    }
}

/// The distance on the ground (m) of `base_link`'s origin from the row through V and (xb, bottom), mapped with
/// the image → ground homography `g` (two points of the row below V); `None` if a point does not map.
fn ground_offset(
    g: &crate::geometry::Homography,
    fr: &Frame,
    vp: [f64; 2],
    xb: f64,
) -> Option<f64> {
    let p1 = [xb, fr.bottom];
    let p2 = [0.5 * (xb + vp[0]), 0.5 * (fr.bottom + vp[1])];
    let (a, b) = (g.apply(p1)?, g.apply(p2)?);
    let (dx, dy) = (b[0] - a[0], b[1] - a[1]);
    let len = dx.hypot(dy);
    (len > 1e-9 && len.is_finite()).then(|| (dx * a[1] - dy * a[0]).abs() / len)
}

/// The cell side in pixels: the shorter image side over `cells_across`, rounded (a 640 × 480 frame gets 4 px
/// cells like a 512 × 512 one, not 3).
fn cell_size(w: usize, h: usize, cells_across: usize) -> usize {
    ((w.min(h) as f64 / cells_across.max(1) as f64).round() as usize).max(1)
}

fn vp_of(fr: &Frame, psi: f64, r: f64) -> [f64; 2] {
    [
        (fr.w - 1.0) / 2.0 + r * psi.sin(),
        fr.bottom - r * psi.cos(),
    ]
}

/// `k` × `a` + (1 − `k`) × `b`, two segments of one row: their x at `a`'s two ends mixed (`b` extended
/// as a line to `a`'s y; `a` where `b` is horizontal).
fn mix_segments(a: &Segment, b: &Segment, k: f64) -> Segment {
    let (Some(b1), Some(b2)) = (b.x_at(a.y1), b.x_at(a.y2)) else {
        return *a;
    };
    Segment {
        x1: k * a.x1 + (1.0 - k) * b1,
        y1: a.y1,
        x2: k * a.x2 + (1.0 - k) * b2,
        y2: a.y2,
    }
}

/// The row line from V through (xb, bottom) as a segment from the bottom row to the top of its visible part.
fn row_segment(fr: &Frame, vp: [f64; 2], xb: f64) -> Segment {
    let y_top = vp[1].max(0.0);
    let t = (y_top - fr.bottom) / (vp[1] - fr.bottom);
    Segment {
        x1: xb,
        y1: fr.bottom,
        x2: xb + t * (vp[0] - xb),
        y2: y_top,
    }
}

/// The lowest y at which the row line is inside the image.
fn lowest_y(fr: &Frame, vp: [f64; 2], xb: f64) -> f64 {
    if (0.0..=fr.w - 1.0).contains(&xb) {
        return fr.bottom;
    }
    let edge = if xb < 0.0 { 0.0 } else { fr.w - 1.0 };
    // Where the line from (xb, bottom) to V crosses x = edge.
    let dx = vp[0] - xb;
    if dx.abs() < 1e-9 {
        return f64::NEG_INFINITY;
    }
    let t = (edge - xb) / dx;
    if !(0.0..=1.0).contains(&t) {
        return f64::NEG_INFINITY;
    }
    fr.bottom + t * (vp[1] - fr.bottom)
}

/// Bottom-row crossings binned for [`windowed_median`] (half-pixel bins from `x0`): the centre row's
/// median (`center_median`, `exg_crossing`, `rectified_crossing`) without sorting.
#[derive(Clone, Debug, Default)]
struct Crossings {
    x0: f64,
    hist: Vec<f32>,
}

impl Crossings {
    const BIN: f64 = 0.5;

    /// Empty bins over [x0, x0 + width] (one more bin than the width holds).
    fn reset(&mut self, x0: f64, width: f64) {
        self.x0 = x0;
        self.hist.clear();
        self.hist
            .resize((width / Self::BIN).ceil() as usize + 1, 0.0);
    }

    /// Adds `w` at the crossing `x`; `false` (nothing added) outside the bins.
    fn add(&mut self, x: f64, w: f32) -> bool {
        let b = ((x - self.x0) / Self::BIN).floor();
        let inside = b >= 0.0 && (b as usize) < self.hist.len();
        if inside {
            self.hist[b as usize] += w;
        }
        inside
    }

    /// [`windowed_median`] of the bins.
    fn median(&self, start: f64, reach: f64, min_reach: f64) -> f64 {
        windowed_median(&self.hist, self.x0, Self::BIN, start, reach, min_reach)
    }
}

/// The weighted median of the crossings binned in `hist` (bins of `bin` px from `x0`) in three windows:
/// the first `reach` either side of `start`, each next one around the last median and 0.6 times as wide,
/// never below `min_reach` (linear within a bin; no sorting). `start` if a window is empty.
fn windowed_median(hist: &[f32], x0: f64, bin: f64, start: f64, reach: f64, min_reach: f64) -> f64 {
    let nb = hist.len();
    let (mut xb, mut reach) = (start, reach);
    for _ in 0..3 {
        let lo = (((xb - reach - x0) / bin).ceil().max(0.0) as usize).min(nb);
        let hi = (((xb + reach - x0) / bin).floor().max(0.0) as usize + 1).clamp(lo, nb);
        let win = &hist[lo..hi];
        let total: f32 = win.iter().sum();
        if total <= 0.0 {
            break;
        }
        let (half, mut acc) = (0.5 * total, 0.0f32);
        for (i, &h) in win.iter().enumerate() {
            if h > 0.0 && acc + h >= half {
                let f = ((half - acc) / h) as f64;
                xb = x0 + ((lo + i) as f64 + f) * bin;
                break;
            }
            acc += h;
        }
        reach = (reach * 0.6).max(min_reach);
    }
    xb
}

fn median_gap(peaks: &[(f64, f32)], gaps: &mut Vec<f64>) -> Option<f64> {
    if peaks.len() < 2 {
        return None;
    }
    gaps.clear();
    gaps.extend(peaks.windows(2).map(|p| p[1].0 - p[0].0));
    gaps.sort_by(f64::total_cmp);
    Some(gaps[gaps.len() / 2])
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn mixed_segments_are_the_weighted_mean_at_the_first_ones_ends() {
        let a = Segment {
            x1: 100.0,
            y1: 500.0,
            x2: 200.0,
            y2: 0.0,
        };
        // b: x = 300 − 0.2 (500 − y), given by other ends (so it is extended to a's y).
        let b = Segment {
            x1: 280.0,
            y1: 400.0,
            x2: 220.0,
            y2: 100.0,
        };
        assert_eq!(mix_segments(&a, &b, 1.0), a);
        let m = mix_segments(&a, &b, 0.25);
        let want = [0.25 * 100.0 + 0.75 * 300.0, 0.25 * 200.0 + 0.75 * 200.0];
        assert!(
            (m.x1 - want[0]).abs() < 1e-9 && (m.x2 - want[1]).abs() < 1e-9,
            "{m:?}"
        );
        assert_eq!((m.y1, m.y2), (a.y1, a.y2));
        // A horizontal b has no x at a's ends: a stays.
        let flat = Segment {
            x1: 0.0,
            y1: 10.0,
            x2: 50.0,
            y2: 10.0,
        };
        assert_eq!(mix_segments(&a, &flat, 0.5), a);
    }

    /// The histograms of `fill` (eight cells' positions at a time, in AVX2 on such a CPU, trimmed runs) and
    /// of its portable path have the same bits as the plain loop over cells with a range test per cell, for
    /// rows of every length around a chunk, cells past both ends of the histogram and rows above V.
    #[test]
    fn dispatched_fill_equals_the_cell_loop() {
        let mut seed = 0x9e37_79b9_7f4a_7c15u64;
        let mut next = move || {
            seed ^= seed << 13;
            seed ^= seed >> 7;
            seed ^= seed << 17;
            (seed >> 40) as f32 / (1u64 << 24) as f32
        };
        let fr = Frame::new(320, 240, 1.0 / 64.0);
        for round in 0..20 {
            let mut set = CellSet::default();
            for y in (0..240).step_by(4) {
                let len = (next() * 40.0) as usize;
                let mut xs: Vec<f32> = (0..len).map(|_| -200.0 + 720.0 * next()).collect();
                xs.sort_by(f32::total_cmp);
                for x in xs {
                    set.push(Cell {
                        x,
                        y: y as f32 + 1.5,
                        w: 10.0 * next(),
                    });
                }
            }
            let p = Projection {
                vx: 160.0 + 400.0 * (next() - 0.5),
                vy: -300.0 + 400.0 * next(),
                yb: fr.bottom as f32,
                inv_bin: 1.0 / fr.bin as f32,
                xmin: fr.xmin as f32,
                cap: 5.0,
                power: [0.0, 0.5, 1.0, 1.5][round % 4],
                top: (fr.nbins - 1) as f32,
            };
            let n = fr.nbins;
            let mut want = vec![0.0f32; 2 * n];
            let span = p.yb - p.vy;
            for row in &set.rows {
                let dy = row.y - p.vy;
                if dy <= 0.02 * span {
                    continue;
                }
                let t = span / dy;
                let m = t.min(p.cap);
                let far = match p.power {
                    0.0 => 1.0,
                    0.5 => m.sqrt(),
                    1.0 => m,
                    q => m.powf(q),
                };
                let (a, b0) = (t * p.inv_bin, (p.vx - p.vx * t - p.xmin) * p.inv_bin);
                let cells = &set.cells[row.start as usize..row.end as usize];
                for (k, c) in cells.iter().enumerate() {
                    let b = c.x * a + b0;
                    if !(0.0..p.top).contains(&b) {
                        continue;
                    }
                    let i = b as i32 as usize;
                    let f = b - i as f32;
                    let wt = c.w * far;
                    let q = k % 2;
                    want[2 * i + q] += wt * (1.0 - f);
                    want[2 * (i + 1) + q] += wt * f;
                }
            }
            let mut got = vec![0.0f32; 2 * n];
            let (lo, hi) = fill(&set, &p, &mut got);
            let bits = |v: &[f32]| v.iter().map(|x| x.to_bits()).collect::<Vec<_>>();
            assert_eq!(bits(&got), bits(&want), "round {round}");
            // The portable path too (what a CPU without AVX2 runs).
            let mut portable = vec![0.0f32; 2 * n];
            assert_eq!(fill_impl::<false>(&set, &p, &mut portable), (lo, hi));
            assert_eq!(bits(&portable), bits(&want), "round {round}, portable");
            if let Some(first) = want.iter().position(|&h| h != 0.0).map(|j| j / 2) {
                assert!(
                    lo <= first && hi > first,
                    "range {lo}..{hi} misses bin {first}"
                );
            }
        }
    }

    /// The AVX2 kernel of the Fourier sums (what `strongest` runs on a CPU with AVX2: four spacings at a
    /// time) gives the same bits as the portable loop, for whole groups of four, leftover spacings, strides
    /// and ranges shorter than a chunk.
    #[test]
    fn dispatched_fourier_sums_equal_the_baseline_build() {
        let fr = Frame::new(512, 512, 1.0 / 64.0);
        let mut table = FourierTable::default();
        table.prepare(&fr, &VpConfig::default());
        let hist: Vec<f32> = (0..fr.nbins)
            .map(|i| ((i * 7919) % 101) as f32 * 0.37 + (i as f32 * 0.05).sin())
            .collect();
        for (lo, hi, stride) in [
            (0, fr.nbins, 1),
            (13, 150, 1),
            (5, 97, 2),
            (40, 41, 3),
            (3, 60, 4),
            (9, 9, 1),
            (20, 27, 7),
        ] {
            let a = strongest(&table.cos, &table.sin, &hist, lo, hi, stride);
            let b = strongest_impl(&table.cos, &table.sin, &hist, lo, hi, stride);
            assert_eq!(
                (a.0.to_bits(), a.1, a.2.to_bits()),
                (b.0.to_bits(), b.1, b.2.to_bits())
            );
            // And both are the strongest component, as sums in f64 over the bins give it.
            let n = fr.nbins;
            let naive = (0..table.cos.len() / n)
                .step_by(stride)
                .map(|k| {
                    let (re, im) = (lo..hi).fold((0.0f64, 0.0f64), |(re, im), i| {
                        let hv = hist[i] as f64;
                        (
                            re + hv * table.cos[k * n + i] as f64,
                            im + hv * table.sin[k * n + i] as f64,
                        )
                    });
                    re.hypot(im)
                })
                .fold(0.0f64, f64::max);
            assert!(
                (b.0 as f64 - naive).abs() <= 1e-4 * naive.max(1.0),
                "bins {lo}..{hi}, stride {stride}: {} against {naive}",
                b.0
            );
        }
    }
}
