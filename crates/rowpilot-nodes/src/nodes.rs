//! The nodes of thesis 5.7.1 as plain structs: wire messages in, wire messages out, no I/O.
//!
//! The same structs run inside `rowpilot sim` (one process, lock-step, called in order) and behind iceoryx2
//! in separate processes (`rowpilot launch`), so the simulator swaps processes, not code.
//!
//! * [`VisionNode`] (`vision_hough_node`): camera image → [`RowPose`] in base_link (detector + ground
//!   homography of the camera, eq. 5.5).
//! * [`FilterNode`] (`row_global_kalman_filter_node`): row poses + odometry → [`RowEstimate`] in odom.
//! * [`ControllerNode`] (`row_global_controller_node`): row estimates + odometry → the state machine →
//!   [`VelocityCommand`], wheel speed references and [`NavState`].
//! * [`OdometryNode`]: measured wheel speeds (and the gyro) → [`WheelOdometry`].

use rowpilot_control::{NavConfig, NavInput, NavOutput, Navigator, WheelLimits};
use rowpilot_core::{Frame, Line2, Pose2, Stamp, TransformBuffer};
use rowpilot_estimation::{
    Odometry, OdometryConfig, RowFilter, RowFilterConfig, row_in_odom_fresh,
};
use rowpilot_msgs::{
    DetectionMethod, ImageHeader, MAX_ROWS, NavState, NavStateCode, RowEstimate, RowPose,
    VelocityCommand, WheelOdometry, WheelSpeeds,
};
use rowpilot_vision::geometry::PinholeCamera;
use rowpilot_vision::{Detection, RgbView, VpConfig, VpDetector};

/// The header of an RGB8 camera frame of `width × height` taken at `stamp_ns` (sequence number `seq`).
pub fn rgb_frame_header(stamp_ns: u64, seq: u64, width: u32, height: u32) -> ImageHeader {
    ImageHeader {
        stamp_ns,
        seq,
        width,
        height,
        step: width * 3,
        encoding: rowpilot_msgs::ImageEncoding::Rgb8.code(),
        frame: Frame::CameraOptical.code(),
        reserved: 0,
    }
}

/// Which row detector the vision node runs.
#[derive(Clone, Copy, Debug, PartialEq, Eq, serde::Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum VisionMethod {
    /// Our vanishing-point detector (`rowpilot_vision::vp`).
    Ours,
    /// The thesis's Method 1 (5.5: Hough → classes → middle class).
    Method1,
    /// The thesis's Method 2 (5.5.1: Method 1 → band → least squares).
    Method2,
}

/// Vision node parameters.
#[derive(Clone, Debug, PartialEq, serde::Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct VisionConfig {
    /// The detector.
    pub method: VisionMethod,
    /// Our vanishing-point detector's parameters.
    pub vp: VpConfig,
    /// Methods 1 and 2's parameters.
    pub thesis: rowpilot_vision::thesis::ThesisConfig,
    /// Detections below this quality are reported as invalid.
    pub min_quality: f64,
    /// d_c of (5.7), the shortest row the detector reports (m on the ground): a centre row whose plant
    /// evidence spans less (its end is in view) is no row update, so the end of the row is detected where
    /// (5.7) expects it and the last short stubs do not steer the robot. `None`: the state machine's d_c.
    pub min_row_length_m: Option<f64>,
    /// The crop's row spacing on the ground (m), if known (the seeder's setting): our detector then looks for
    /// combs of rows within a factor [`ROW_SPACING_TOLERANCE`] of it only, instead of any spacing from 8 % of
    /// the image width to the whole width, so a few rows seen together are not taken for one wide row.
    /// 0 = unknown (as `None`; in a file, where `None` cannot be written and `rowpilot sim` fills in the
    /// field's).
    pub row_spacing_m: Option<f64>,
    /// Our detector searches the vanishing point on the calibrated camera's horizon (flat ground) instead
    /// of over the whole image plane (`VpDetector::set_horizon`).
    pub horizon: bool,
    /// Our detector's centre row is the row nearest the robot on the ground (through the calibrated camera,
    /// `VpDetector::set_ground`) instead of the row crossing the bottom image row nearest the image centre.
    /// Off by default, measured both ways: on a rendered frame of a robot on its own row with a 5.7° heading
    /// error (`furrows`, rows 15 cm apart) the image rule reports the neighbour and this one the right row
    /// (test `a_heading_error_does_not_swap_the_row_for_its_neighbour`); but over whole fields (the 20-seed
    /// sweep at 0.5 m/s) it lost the row on 3 of 40 `weedy` runs — after a headland turn the robot enters
    /// between two rows, nearer the neighbour but heading into its row, which the bottom image row, a metre
    /// ahead, crosses — and changed nothing elsewhere.
    pub center_on_ground: bool,
    /// The reference hue–saturation histogram file (`rowpilot hist`) for `evidence = "histogram"`, relative to
    /// the configuration file. The loader reads it into [`VisionConfig::histogram_data`].
    pub histogram: Option<std::path::PathBuf>,
    /// The loaded histogram (not a key: filled from `histogram`, or by [`VisionConfig::for_field`]).
    #[serde(skip)]
    pub histogram_data: Option<rowpilot_vision::histogram::HsHistogram>,
    /// The region of interest once state 1 has widened the field of view (thesis 5.7: no rows within
    /// `nav.widen_fov_after_s`; [`NavState::fov_widened`]), in image fractions like the detector's own
    /// `roi` (`[vision.vp] roi` or `[vision.thesis] roi`, the normal view), which it replaces while state 1
    /// asks for it and then until the centre row is back inside the normal region
    /// ([`VisionNode::request_widened`]). The whole image by default.
    pub roi_widened: rowpilot_vision::Roi,
}

impl Default for VisionConfig {
    fn default() -> Self {
        VisionConfig {
            method: VisionMethod::Ours,
            // ExG, measured on the simulated fields; the learned evidence (`rownet`, trained on real
            // sugar-beet photos) is the detector's default only on photos of an unknown camera.
            vp: VpConfig {
                evidence: rowpilot_vision::plants::Evidence::Exg,
                ..VpConfig::default()
            },
            thesis: rowpilot_vision::thesis::ThesisConfig::default(),
            min_quality: 0.05,
            min_row_length_m: None,
            row_spacing_m: None,
            horizon: true,
            center_on_ground: false,
            histogram: None,
            histogram_data: None,
            roi_widened: rowpilot_vision::Roi::FULL,
        }
    }
}

/// How far the row spacing of an image may differ from `row_spacing_m` (a factor, both ways): perspective
/// and heading change the spacing at the bottom image row by far less.
pub const ROW_SPACING_TOLERANCE: f64 = 1.5;

/// The reference histogram of the lab's red cordoning tape, made with
/// `rowpilot hist` on a rendered lab frame (see sim-assets/vision/README.md).
pub const LAB_TAPE_HISTOGRAM: &str = include_str!("../../../sim-assets/vision/lab-tape.hist");

impl VisionConfig {
    /// The vision configuration an operator would use on `field` when none is given: the defaults (ExG on
    /// plants) with the field's row spacing (what the seeder was set to), except for a field of cordoning tape instead of plants (the lab, thesis chapter 7), which the
    /// thesis followed by backprojecting a reference histogram of the tape (5.4): there the embedded
    /// [`LAB_TAPE_HISTOGRAM`] with `evidence = "histogram"` for every detector.
    pub fn for_field(field: &rowpilot_sim::FieldSpec) -> VisionConfig {
        use rowpilot_vision::plants::Evidence;
        let mut v = VisionConfig {
            row_spacing_m: Some(field.row_spacing_m),
            ..VisionConfig::default()
        };
        if field.bands.enabled {
            v.vp.evidence = Evidence::Histogram;
            v.thesis.evidence = Evidence::Histogram;
            v.histogram_data =
                rowpilot_vision::histogram::HsHistogram::from_text(LAB_TAPE_HISTOGRAM).ok();
        }
        v
    }
}

enum Detector {
    Ours(Box<VpDetector>),
    Thesis(Box<rowpilot_vision::thesis::ThesisDetector>),
}

/// Camera image → row in base_link.
pub struct VisionNode {
    detector: Detector,
    camera: PinholeCamera,
    config: VisionConfig,
    detection: Detection,
    /// Frame size the spacing window was last converted for.
    spacing_for: (usize, usize),
    /// The field of view is widened (`roi_widened` in use), and the state machine asks for that.
    widened: bool,
    requested: bool,
}

impl VisionNode {
    /// A vision node for `camera` (optical frame in base_link).
    pub fn new(config: VisionConfig, camera: PinholeCamera) -> Self {
        use rowpilot_vision::thesis::{ThesisDetector, ThesisMethod};
        let detector = match config.method {
            VisionMethod::Ours => {
                let mut d = VpDetector::new(config.vp.clone());
                d.set_histogram(config.histogram_data.as_ref());
                if config.horizon {
                    d.set_horizon(camera.horizon());
                }
                if config.center_on_ground {
                    d.set_ground(camera.ground_homography().inverse().ok());
                }
                Detector::Ours(Box::new(d))
            }
            VisionMethod::Method1 | VisionMethod::Method2 => {
                let m = if config.method == VisionMethod::Method1 {
                    ThesisMethod::Method1
                } else {
                    ThesisMethod::Method2
                };
                let mut d = ThesisDetector::new(m, config.thesis.clone());
                d.set_histogram(config.histogram_data.as_ref());
                Detector::Thesis(Box::new(d))
            }
        };
        VisionNode {
            detector,
            camera,
            config,
            detection: Detection::default(),
            spacing_for: (0, 0),
            widened: false,
            requested: false,
        }
    }

    /// The state machine asks for the widened field of view (`true`: the detector searches `roi_widened`
    /// from the next frame on) or no longer asks for it. The wider view is kept after the request ends until
    /// a detection in it has its centre row inside the normal region (the row's points at a quarter and at
    /// three quarters of the image rows where it has plant evidence): state 1 asks for it only until the rows
    /// are found, and the robot may still be off its row then, with the row outside the normal view.
    pub fn request_widened(&mut self, on: bool) {
        self.requested = on;
        if on {
            self.use_widened(true);
        }
    }

    /// Whether the field of view is widened now.
    pub fn widened(&self) -> bool {
        self.widened
    }

    /// The state machine's state: its request for the widened field of view (`fov_widened`).
    pub fn on_nav_state(&mut self, s: &NavState) {
        self.request_widened(s.fov_widened != 0);
    }

    /// The normal region of interest: the detector's configured `roi`.
    fn normal_roi(&self) -> rowpilot_vision::Roi {
        match self.config.method {
            VisionMethod::Ours => self.config.vp.roi,
            VisionMethod::Method1 | VisionMethod::Method2 => self.config.thesis.roi,
        }
    }

    fn use_widened(&mut self, widened: bool) {
        if widened == self.widened {
            return;
        }
        self.widened = widened;
        let roi = if widened {
            self.config.roi_widened
        } else {
            self.normal_roi()
        };
        match &mut self.detector {
            Detector::Ours(d) => d.config.roi = roi,
            Detector::Thesis(d) => d.config.roi = roi,
        }
    }

    /// After a detection in the widened view with no request for it: back to the normal view once the
    /// centre row lies inside it.
    fn maybe_narrow(&mut self, w: usize, h: usize) {
        if !self.widened || self.requested {
            return;
        }
        let Some(c) = self.detection.center else {
            return;
        };
        // Where the centre row has plant evidence (our detector), or its segment (Methods 1 and 2).
        let [far, near] = self
            .detection
            .center_extent
            .unwrap_or([c.y1.min(c.y2), c.y1.max(c.y2)]);
        let roi = self.normal_roi();
        let inside = [0.25, 0.75].iter().all(|k| {
            let y = far + k * (near - far);
            c.x_at(y)
                .is_some_and(|x| roi.contains(x / w as f64, y / h as f64))
        });
        if inside {
            self.use_widened(false);
        }
    }

    /// The row-spacing window of `row_spacing_m` as our detector's spacing fractions for `w × h` frames: the
    /// comb's spacing is measured where the rows cross the bottom image row, so the ground spacing is scaled
    /// by the pixels per metre across the ground seen at the bottom centre.
    fn apply_spacing_window(&mut self, w: usize, h: usize) {
        if self.spacing_for == (w, h) {
            return;
        }
        self.spacing_for = (w, h);
        let spacing = self.config.row_spacing_m.filter(|&s| s > 0.0);
        let (Some(s), Detector::Ours(d)) = (spacing, &mut self.detector) else {
            return;
        };
        let Some(g) = self
            .camera
            .pixel_to_ground([(w as f64 - 1.0) / 2.0, h as f64 - 1.0])
        else {
            return;
        };
        let (Some(a), Some(b)) = (
            self.camera.project([g[0], g[1] + 0.5, 0.0]),
            self.camera.project([g[0], g[1] - 0.5, 0.0]),
        ) else {
            return;
        };
        let px_per_m = (a[0] - b[0]).hypot(a[1] - b[1]);
        let k = ROW_SPACING_TOLERANCE;
        d.config.spacing_min_frac = s / k * px_per_m / w as f64;
        d.config.spacing_max_frac = s * k * px_per_m / w as f64;
    }

    /// The last detection (image coordinates), for overlays.
    pub fn detection(&self) -> &Detection {
        &self.detection
    }

    /// Process one RGB frame. An image that cannot be read, or no centre row, gives `valid = 0`.
    pub fn process(&mut self, header: &ImageHeader, pixels: &[u8]) -> RowPose {
        let mut out = RowPose {
            stamp_ns: header.stamp_ns,
            frame: Frame::BaseLink.code(),
            method: match self.config.method {
                VisionMethod::Ours => DetectionMethod::Ours,
                VisionMethod::Method1 => DetectionMethod::Method1,
                VisionMethod::Method2 => DetectionMethod::Method2,
            }
            .code(),
            image_seq: header.seq,
            ..Default::default()
        };
        let Ok(view) = RgbView::new(
            pixels,
            header.width as usize,
            header.height as usize,
            header.step as usize,
        ) else {
            self.detection = Detection::default();
            return out;
        };
        self.apply_spacing_window(view.width(), view.height());
        match &mut self.detector {
            Detector::Ours(d) => d.detect_into(view, &mut self.detection),
            Detector::Thesis(d) => d.detect_into(view, &mut self.detection),
        }
        self.maybe_narrow(view.width(), view.height());
        out.rows_seen = self.detection.rows.len() as u32;
        out.quality = self.detection.quality;
        let Some(center) = self.detection.center else {
            return out;
        };
        if self.detection.quality < self.config.min_quality {
            return out;
        }
        if let (Some(min), Some([far, near])) =
            (self.config.min_row_length_m, self.detection.center_extent)
        {
            let on_row = |y: f64| {
                let t = (y - center.y1) / (center.y2 - center.y1);
                self.camera
                    .pixel_to_ground([center.x1 + t * (center.x2 - center.x1), y])
            };
            if let (Some(a), Some(b)) = (on_row(far), on_row(near))
                && (a[0] - b[0]).hypot(a[1] - b[1]) < min
            {
                return out;
            }
        }
        let Some(line) = self.ground_line(&center) else {
            return out;
        };
        out.x_m = line.point.x;
        out.y_m = line.point.y;
        out.yaw_rad = line.yaw;
        out.valid = 1;
        // Every row seen, nearest the centre row first (where the robot is), for the filter's association.
        let mut best = [(f64::INFINITY, line); MAX_ROWS];
        let mut n = 0;
        for seg in &self.detection.rows {
            let Some(r) = self.ground_line(seg) else {
                continue;
            };
            let d = line.signed_distance(r.point).abs();
            // Insertion into the sorted, fixed-size list.
            let mut i = n.min(MAX_ROWS);
            while i > 0 && best[i - 1].0 > d {
                if i < MAX_ROWS {
                    best[i] = best[i - 1];
                }
                i -= 1;
            }
            if i < MAX_ROWS {
                best[i] = (d, r);
                n = (n + 1).min(MAX_ROWS);
            }
        }
        for (k, (_, r)) in best[..n].iter().enumerate() {
            out.rows_x_m[k] = r.point.x;
            out.rows_y_m[k] = r.point.y;
            out.rows_yaw_rad[k] = r.yaw;
        }
        out.rows_reported = n as u32;
        out
    }

    /// An image segment as a row on the ground in base_link (eq. 5.5): points along it mapped to the ground (a
    /// line in the image is a line on the ground) and fitted, reported at its point nearest base_link's
    /// origin.
    fn ground_line(&self, seg: &rowpilot_vision::Segment) -> Option<Line2> {
        let mut pts = [[0.0f64; 2]; 5];
        let mut n = 0;
        for k in 0..5 {
            let t = k as f64 / 4.0;
            let px = [
                seg.x1 + t * (seg.x2 - seg.x1),
                seg.y1 + t * (seg.y2 - seg.y1),
            ];
            if let Some(g) = self.camera.pixel_to_ground(px) {
                pts[n] = g;
                n += 1;
            }
        }
        let (c, d) = rowpilot_vision::lines::fit_tls(pts[..n].iter().map(|p| (p[0], p[1], 1.0)))
            .filter(|_| n >= 2)?;
        let line = Line2::new(c[0], c[1], d[1].atan2(d[0])).canonical();
        let foot = rowpilot_estimation::line_state::foot_of(&line, nalgebra::Point2::new(0.0, 0.0));
        Some(Line2::new(foot.x, foot.y, line.yaw))
    }
}

/// Row poses + odometry + the state machine's state → filtered row in odom.
///
/// The measurement is the detected row [`rowpilot_estimation::association`] picks among the rows the vision
/// node reports: for a new row the one that is, without doubt, the row the state machine expects (its
/// odometry-carried position after the turn); for a young estimate whose centre row fails the gate the one
/// that is the estimate; otherwise the detector's centre row.
pub struct FilterNode {
    filter: RowFilter,
    tf: TransformBuffer,
    /// Row poses older than this at arrival are refused (s).
    pub max_age_s: f64,
    expected: Option<Line2>,
    last_state: u32,
}

impl FilterNode {
    /// A filter node.
    pub fn new(config: RowFilterConfig) -> Self {
        FilterNode {
            filter: RowFilter::new(config),
            tf: TransformBuffer::new(512)
                .with_max_extrapolation(std::time::Duration::from_millis(100)),
            max_age_s: 0.5,
            expected: None,
            last_state: NavStateCode::Start.code(),
        }
    }

    /// The controller's state arrived: entering 3 (turn) or 4 (detect new row) resets the row, as the
    /// state machine asks (thesis 5.7), and the expected row, while one is given, guides the next start.
    pub fn on_nav_state(&mut self, s: &NavState) {
        let (turn, search) = (NavStateCode::Turn.code(), NavStateCode::DetectNewRow.code());
        if s.state != self.last_state && (s.state == turn || s.state == search) {
            self.reset();
        }
        self.last_state = s.state;
        self.expected = (s.expected_row_valid == 1)
            .then(|| {
                Line2::new(
                    s.expected_row_x_m,
                    s.expected_row_y_m,
                    s.expected_row_yaw_rad,
                )
            })
            .filter(Line2::is_finite);
    }

    /// Store an odometry pose (for mapping measurements at their own time).
    pub fn on_odometry(&mut self, odom: &WheelOdometry) {
        let _ = self.tf.insert(
            Stamp::from_ns(odom.stamp_ns),
            Pose2::new(odom.x_m, odom.y_m, odom.yaw_rad),
        );
    }

    /// Forget the row (the controller entered a new one).
    pub fn reset(&mut self) {
        self.filter.reset();
    }

    /// Fold in a row pose received at `now_ns`; returns the estimate to publish.
    pub fn on_row_pose(&mut self, rp: &RowPose, now_ns: u64) -> RowEstimate {
        let mut accepted = false;
        let mut nis = 0.0;
        if rp.valid == 1 && rp.frame == Frame::BaseLink.code() {
            let line = Line2::new(rp.x_m, rp.y_m, rp.yaw_rad);
            if let Ok(m) = row_in_odom_fresh(
                &line,
                Stamp::from_ns(rp.stamp_ns),
                Stamp::from_ns(now_ns),
                self.max_age_s,
                &self.tf,
            ) {
                // The centre row first, then the other rows seen, all in odom at the image's time.
                let mut rows = [m.line; 1 + MAX_ROWS];
                let mut n = 1;
                for k in 0..(rp.rows_reported as usize).min(MAX_ROWS) {
                    let r = Line2::new(rp.rows_x_m[k], rp.rows_y_m[k], rp.rows_yaw_rad[k]);
                    if r.is_finite() {
                        rows[n] = r.transformed(&m.pose);
                        n += 1;
                    }
                }
                let pick = rowpilot_estimation::association::choose(
                    &self.filter,
                    &rows[..n],
                    0,
                    self.expected.as_ref(),
                    m.anchor,
                    &self.filter.config().association,
                );
                let u = self.filter.step(&rows[pick], m.anchor);
                accepted = u.outcome.accepted();
                nis = u.nis;
            }
        }
        self.estimate(rp.stamp_ns, accepted, nis)
    }

    fn estimate(&self, stamp_ns: u64, accepted: bool, nis: f64) -> RowEstimate {
        let h = self.filter.health();
        let mut e = RowEstimate {
            stamp_ns,
            frame: Frame::Odom.code(),
            nis,
            accepted: accepted as u32,
            rejected: h.rejected.min(u32::MAX as u64) as u32,
            ..Default::default()
        };
        if let Some(s) = self.filter.state() {
            e.state = [s.0[0], s.0[1], s.0[2], s.0[3]];
            e.yaw_rad = s.yaw();
            e.valid = 1;
            let p = self.filter.covariance();
            for r in 0..4 {
                for c in 0..4 {
                    e.covariance[r * 4 + c] = p[(r, c)];
                }
            }
        }
        e
    }
}

/// Measured wheel speeds → odometry.
pub struct OdometryNode {
    odom: Odometry,
    last_ns: Option<u64>,
}

impl OdometryNode {
    /// Starting at the identity pose of odom.
    pub fn new(config: OdometryConfig) -> Self {
        OdometryNode {
            odom: Odometry::new(config, Pose2::IDENTITY),
            last_ns: None,
        }
    }

    /// Integrate measured speeds (and the gyro, if given) up to their stamp.
    pub fn on_wheel_speeds(&mut self, w: &WheelSpeeds, gyro_rad_s: Option<f64>) -> WheelOdometry {
        let mut twist = rowpilot_estimation::Twist::default();
        if let Some(last) = self.last_ns
            && w.stamp_ns > last
            && let Ok(t) = self.odom.step_speeds(
                w.left_radps,
                w.right_radps,
                gyro_rad_s,
                (w.stamp_ns - last) as f64 * 1e-9,
            )
        {
            twist = t;
        }
        if self.last_ns.is_none_or(|l| w.stamp_ns > l) {
            self.last_ns = Some(w.stamp_ns);
        }
        odometry_message(w.stamp_ns, &self.odom, twist)
    }
}

/// The odometry message of `odom`'s current pose and distance with the body velocities `twist`.
pub fn odometry_message(
    stamp_ns: u64,
    odom: &Odometry,
    twist: rowpilot_estimation::Twist,
) -> WheelOdometry {
    let p = odom.pose();
    WheelOdometry {
        stamp_ns,
        x_m: p.x,
        y_m: p.y,
        yaw_rad: p.yaw,
        u_mps: twist.u_mps,
        omega_radps: twist.omega_rad_s,
        distance_m: odom.distance_m(),
        frame: Frame::Odom.code(),
        child_frame: Frame::BaseLink.code(),
    }
}

/// What the controller node produces each step.
#[derive(Clone, Copy, Debug)]
pub struct ControllerOutput {
    /// (u, ω) reference.
    pub command: VelocityCommand,
    /// Wheel speed references after the limits.
    pub wheels: WheelSpeeds,
    /// The state.
    pub state: NavState,
    /// The state machine's full output (transitions, filter reset, line error).
    pub nav: NavOutput,
}

/// Row estimates + odometry → state machine → commands.
pub struct ControllerNode {
    nav: Navigator,
    limits: WheelLimits,
    wheel_radius_m: f64,
    track_m: f64,
    row: Option<Line2>,
    updated: bool,
    last_wheels: (f64, f64),
    last_ns: Option<u64>,
    last_perception_ns: Option<u64>,
    perception_timeout_ns: u64,
    /// Row estimates dropped as invalid (non-finite values).
    pub invalid_estimates: u64,
}

/// Perception older than this (by its stamp, against the odometry clock) stops the robot
/// (reliability test R21: 2 frames ≤ 300 ms).
pub const PERCEPTION_TIMEOUT_S: f64 = 0.3;

impl ControllerNode {
    /// A controller for a robot with the given wheel radius and track.
    pub fn new(config: NavConfig, limits: WheelLimits, wheel_radius_m: f64, track_m: f64) -> Self {
        ControllerNode {
            nav: Navigator::new(config),
            limits,
            wheel_radius_m,
            track_m,
            row: None,
            updated: false,
            last_wheels: (0.0, 0.0),
            last_ns: None,
            last_perception_ns: None,
            perception_timeout_ns: (PERCEPTION_TIMEOUT_S * 1e9) as u64,
            invalid_estimates: 0,
        }
    }

    /// True when a row estimate (valid or "no row") stamped within the perception timeout of
    /// `now_ns` has arrived.
    pub fn perception_fresh(&self, now_ns: u64) -> bool {
        self.last_perception_ns
            .is_some_and(|t| now_ns.saturating_sub(t) <= self.perception_timeout_ns)
    }

    /// The state machine.
    pub fn navigator(&self) -> &Navigator {
        &self.nav
    }

    /// A filtered row arrived. Non-finite values are dropped (and do not count as perception).
    pub fn on_row_estimate(&mut self, e: &RowEstimate) {
        let finite = e.state.iter().all(|v| v.is_finite()) && e.yaw_rad.is_finite();
        if !finite {
            self.invalid_estimates += 1;
            return;
        }
        self.last_perception_ns = Some(
            self.last_perception_ns
                .map_or(e.stamp_ns, |t| t.max(e.stamp_ns)),
        );
        if e.valid == 1 {
            self.row = Some(Line2::new(e.state[0], e.state[1], e.yaw_rad));
        }
        if e.accepted == 1 {
            self.updated = true;
        }
    }

    /// One control step at odometry `odom` (its stamp is the time); `estop` stops everything.
    pub fn step(&mut self, odom: &WheelOdometry, estop: bool) -> ControllerOutput {
        let t_s = odom.stamp_ns as f64 * 1e-9;
        let pose = Pose2::new(odom.x_m, odom.y_m, odom.yaw_rad);
        // Perception gone (publisher dead, stale stamps, garbage): hold at zero until it is back;
        // the wheels ramp down at the acceleration limit (a controlled stop).
        let nav = if !estop && !self.nav.state().is_final() && !self.perception_fresh(odom.stamp_ns)
        {
            self.nav.hold(rowpilot_control::nav::Reason::Stale)
        } else {
            self.nav.step(&NavInput {
                t_s,
                pose,
                row: self.row,
                row_updated: self.updated,
                estop,
            })
        };
        self.updated = false;
        if nav.reset_row_filter {
            self.row = None;
        }
        let dt = self
            .last_ns
            .map(|l| (odom.stamp_ns.saturating_sub(l)) as f64 * 1e-9)
            .unwrap_or(0.0);
        self.last_ns = Some(odom.stamp_ns);
        let request = rowpilot_control::wheels::wheels_from_twist(
            self.wheel_radius_m,
            self.track_m,
            nav.u_mps,
            nav.omega_rad_s,
        );
        let wheels = self.limits.apply(request, self.last_wheels, dt);
        self.last_wheels = wheels;
        ControllerOutput {
            command: VelocityCommand {
                stamp_ns: odom.stamp_ns,
                u_mps: nav.u_mps,
                omega_radps: nav.omega_rad_s,
                source: 0,
                reserved: 0,
            },
            wheels: WheelSpeeds {
                stamp_ns: odom.stamp_ns,
                left_radps: wheels.0,
                right_radps: wheels.1,
            },
            state: NavState {
                stamp_ns: odom.stamp_ns,
                distance_in_state_m: nav.distance_in_state_m,
                state: nav.state.code(),
                reason: nav.reason.code(),
                row_index: nav.row_index,
                turn_direction: match nav.turn_direction {
                    rowpilot_control::TurnDirection::Left => {
                        rowpilot_msgs::TurnDirection::Left.code()
                    }
                    rowpilot_control::TurnDirection::Right => {
                        rowpilot_msgs::TurnDirection::Right.code()
                    }
                },
                expected_row_valid: nav.expected_row.is_some() as u32,
                fov_widened: nav.widen_fov as u32,
                expected_row_x_m: nav.expected_row.map_or(0.0, |l| l.point.x),
                expected_row_y_m: nav.expected_row.map_or(0.0, |l| l.point.y),
                expected_row_yaw_rad: nav.expected_row.map_or(0.0, |l| l.yaw),
            },
            nav,
        }
    }
}
