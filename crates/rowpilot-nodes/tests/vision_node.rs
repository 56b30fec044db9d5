//! The vision node on rendered frames of the simulated robots, against ground truth: the row in base_link,
//! the three rows of a bed with the field's row spacing, no row update once less than d_c of the row is in
//! view (5.7), the lab's tape through the reference histogram, and no row from a frame of static.

use rowpilot_core::Pose2;
use rowpilot_nodes::nodes::{VisionConfig, VisionNode, rgb_frame_header};
use rowpilot_nodes::run::{RunConfig, Setup};
use rowpilot_sim::{FieldSpec, Sim};

struct Bench {
    setup: Setup,
    config: RunConfig,
}

impl Bench {
    fn new(robot: &str, field: &str, vision: Option<VisionConfig>) -> Bench {
        let spec = FieldSpec::preset(field).unwrap();
        let config = RunConfig {
            robot: robot.into(),
            field_name: field.into(),
            vision: vision.unwrap_or_else(|| VisionConfig::for_field(&spec)),
            field: spec,
            seed: 1,
            ..Default::default()
        };
        Bench {
            setup: Setup::new(&config).unwrap(),
            config,
        }
    }

    /// The row the vision node reports at `pose` (world): (valid, error of the row's lateral offset in
    /// base_link against ground truth (m), error of its direction (rad, folded to ±π/2), rows seen).
    fn see(&self, pose: Pose2) -> (bool, f64, f64, u32) {
        let (sim, img) = self.frame(pose);
        let (w, h) = sim.image_size();
        let mut node = VisionNode::new(self.setup.vision.clone(), self.setup.camera);
        let rp = node.process(&rgb_frame_header(1, 0, w as u32, h as u32), &img);
        // Lateral offset of the row line at the robot: distance along the line's normal.
        let (s, c) = rp.yaw_rad.sin_cos();
        let lateral = -rp.x_m * s + rp.y_m * c;
        let mut yaw = rp.yaw_rad;
        while yaw > std::f64::consts::FRAC_PI_2 {
            yaw -= std::f64::consts::PI;
        }
        while yaw <= -std::f64::consts::FRAC_PI_2 {
            yaw += std::f64::consts::PI;
        }
        let t = sim.truth();
        let (e_lat, e_yaw) = (lateral + t.lateral_m, yaw + t.heading_rad);
        eprintln!(
            "{pose:?}: valid {} lateral error {e_lat:+.4} m, angle error {e_yaw:+.4} rad, rows {}",
            rp.valid, rp.rows_seen
        );
        (rp.valid == 1, e_lat, e_yaw, rp.rows_seen)
    }

    /// The simulator with the robot at `pose` (world), and its camera's frame there.
    fn frame(&self, pose: Pose2) -> (Sim, Vec<u8>) {
        let mut sim = Sim::with_options(
            self.setup.model.clone(),
            &self.config.field,
            self.config.seed,
            self.config.sim.clone(),
            Some(pose),
        )
        .unwrap();
        let mut img = sim.image_buffer();
        sim.render(&mut img);
        (sim, img)
    }
}

#[test]
fn the_row_in_base_link_matches_ground_truth_for_both_robots() {
    for robot in ["dogmatix", "asterix"] {
        let b = Bench::new(robot, "carrot", None);
        for (dy, yaw) in [(0.0, 0.0), (0.03, 0.04), (-0.04, -0.03)] {
            let (valid, lat, ang, rows) = b.see(Pose2::new(4.0, dy, yaw));
            assert!(valid, "{robot}: no row at dy {dy}");
            assert!(lat.abs() < 0.02, "{robot}: lateral error {lat}");
            assert!(ang.abs() < 0.01, "{robot}: angle error {ang}");
            assert!(
                rows >= 3,
                "{robot}: the bed's three rows (and the next beds'), saw {rows}"
            );
        }
    }
}

#[test]
fn no_row_update_once_less_than_d_c_of_the_row_is_in_view() {
    for robot in ["dogmatix", "asterix"] {
        let b = Bench::new(robot, "carrot", None);
        let d_b = b.setup.nav.end_of_row.axle_to_image_m;
        let d_c = b.setup.nav.end_of_row.min_line_length_m;
        let end = b.config.field.row_length_m;
        // With d_c + 0.2 m of the row in view it is a row update the filter's gate accepts (σ_lat 4 cm,
        // σ_α 0.05 rad); with d_c − 0.2 m it is none. Measured: Dogmatix 0.3 cm / 0.06°, Asterix 1.4 cm /
        // 0.75° (0.55 cm / 0.36° with `refine_with_horizon`, which costs more along whole rows).
        let (valid, lat, ang, _) = b.see(Pose2::new(end - d_b - d_c - 0.2, 0.0, 0.0));
        assert!(
            valid && lat.abs() < 0.02 && ang.abs() < 0.02,
            "{robot}: {lat} {ang}"
        );
        let (valid, ..) = b.see(Pose2::new(end - d_b - d_c + 0.2, 0.0, 0.0));
        assert!(
            !valid,
            "{robot}: a row update from the last {} m",
            d_c - 0.2
        );
    }
}

#[test]
fn the_lab_tape_is_followed_through_the_reference_histogram() {
    let b = Bench::new("dogmatix", "lab", None);
    let (valid, lat, ang, _) = b.see(Pose2::new(2.0, 0.02, 0.03));
    assert!(valid && lat.abs() < 0.01 && ang.abs() < 0.01, "{lat} {ang}");
    // Without the histogram (ExG on grey floor and red/white tape) there is no row.
    let plain = Bench::new("dogmatix", "lab", Some(VisionConfig::default()));
    assert!(!plain.see(Pose2::new(2.0, 0.02, 0.03)).0);
}

/// The measurement behind `MIN_ROW_LENGTH_M` (run with `--ignored --nocapture`): the row's errors as less
/// and less of it is in view. Ignored (it prints, it does not assert).
#[test]
#[ignore]
fn print_errors_against_visible_length() {
    for robot in ["dogmatix", "asterix"] {
        let b = Bench::new(robot, "carrot", None);
        let d_b = b.setup.nav.end_of_row.axle_to_image_m;
        let end = b.config.field.row_length_m;
        for vis in [
            3.0, 2.0, 1.5, 1.2, 1.0, 0.9, 0.8, 0.7, 0.6, 0.5, 0.4, 0.3, 0.2,
        ] {
            for y in [0.0, 0.02] {
                eprint!("{robot} visible {vis} ");
                b.see(Pose2::new(end - d_b - vis, y, 0.0));
            }
        }
    }
}

/// With `center_on_ground` and a heading error the centre row is still the robot's own: the row nearest
/// base_link on the ground, not the one the bottom image row, a metre or so ahead, crosses nearest the image
/// centre. On `furrows` (rows 15 cm apart) a robot on its row with a 5.7° heading error, as after a headland
/// turn, sees the neighbouring row nearer the bottom centre: the image rule reports that row (15 cm off,
/// both robots). Offsets here stay ≥ 3.5 cm from the midway point between two rows, where the choice is a
/// toss-up for any rule. (Off by default: see `VisionConfig::center_on_ground` for the whole-field runs.)
#[test]
fn a_heading_error_does_not_swap_the_row_for_its_neighbour() {
    let spec = FieldSpec::preset("furrows").unwrap();
    let vision = VisionConfig {
        center_on_ground: true,
        ..VisionConfig::for_field(&spec)
    };
    for robot in ["dogmatix", "asterix"] {
        let b = Bench::new(robot, "furrows", Some(vision.clone()));
        for (dy, yaw) in [
            (0.0, 0.1),
            (0.0, -0.1),
            (0.04, -0.09),
            (-0.04, 0.09),
            (0.03, 0.08),
        ] {
            let (valid, lat, _, _) = b.see(Pose2::new(4.0, dy, yaw));
            assert!(valid, "{robot}: no row at dy {dy}, yaw {yaw}");
            assert!(
                lat.abs() < 0.03,
                "{robot} at dy {dy}, yaw {yaw}: lateral error {lat:+.3} m (the neighbour is {} m away)",
                spec.row_spacing_m
            );
        }
    }
}

/// Thesis 5.7, state 1: when no rows are found in the first seconds, the field of view is widened. Here the
/// normal region of interest is a strip of the image that holds no row (the top of the frame, where no cell
/// votes): no row update; once the state machine asks for the wider view (`NavState::fov_widened`), the
/// node searches `roi_widened` (the whole frame) and reports the row as without a region. When the request
/// ends it keeps the wider view while the centre row lies outside the normal region, and narrows as soon as
/// a detection has it inside.
#[test]
fn the_widened_field_of_view_finds_the_row_the_normal_one_misses() {
    let spec = FieldSpec::preset("carrot").unwrap();
    let mut vision = VisionConfig::for_field(&spec);
    let strip = rowpilot_vision::Roi::rect([0.0, 1.0], [0.0, 0.06]).unwrap();
    vision.vp.roi = strip;
    let b = Bench::new("dogmatix", "carrot", Some(vision));
    let mut sim = Sim::with_options(
        b.setup.model.clone(),
        &b.config.field,
        b.config.seed,
        b.config.sim.clone(),
        Some(Pose2::new(4.0, 0.02, 0.03)),
    )
    .unwrap();
    let mut img = sim.image_buffer();
    sim.render(&mut img);
    let (w, h) = sim.image_size();
    let header = rgb_frame_header(1, 0, w as u32, h as u32);
    let with_roi = |roi| {
        VisionNode::new(
            VisionConfig {
                vp: rowpilot_vision::VpConfig {
                    roi,
                    ..b.setup.vision.vp.clone()
                },
                ..b.setup.vision.clone()
            },
            b.setup.camera,
        )
    };
    let wide = with_roi(rowpilot_vision::Roi::FULL).process(&header, &img);
    assert_eq!(wide.valid, 1, "the whole frame shows the row");
    let mut node = with_roi(strip);
    assert_eq!(
        node.process(&header, &img).valid,
        0,
        "the strip holds no row"
    );
    let mut state = rowpilot_msgs::NavState {
        fov_widened: 1,
        ..Default::default()
    };
    node.on_nav_state(&state);
    assert!(node.widened());
    let rp = node.process(&header, &img);
    assert_eq!(rp.valid, 1, "widened");
    assert_eq!(
        (rp.x_m, rp.y_m, rp.yaw_rad, rp.rows_seen),
        (wide.x_m, wide.y_m, wide.yaw_rad, wide.rows_seen)
    );
    state.fov_widened = 0;
    node.on_nav_state(&state);
    assert_eq!(node.process(&header, &img).valid, 1);
    assert!(
        node.widened(),
        "the row is not inside the strip: still widened"
    );
    // A normal region around the row ahead: the first detection after the request narrows the view.
    let ahead = rowpilot_vision::Roi::rect([0.3, 0.7], [0.3, 1.0]).unwrap();
    let mut node = with_roi(ahead);
    assert_eq!(
        node.process(&header, &img).valid,
        1,
        "the row is in the region"
    );
    node.on_nav_state(&rowpilot_msgs::NavState {
        fov_widened: 1,
        ..Default::default()
    });
    assert_eq!(node.process(&header, &img).valid, 1);
    assert!(node.widened(), "widened while asked");
    node.on_nav_state(&rowpilot_msgs::NavState::default());
    assert_eq!(node.process(&header, &img).valid, 1);
    assert!(
        !node.widened(),
        "narrowed once the row is inside the region"
    );
}

/// A camera that fails into static (a broken sensor, a cable fault): the vision node reports no row, so the
/// filter gets no update and the state machine searches, instead of steering at rows the evidence finds in
/// the noise. Without the detector's structure test (`min_structure = 0`) the same static gives a row.
#[test]
fn a_frame_of_static_gives_no_row() {
    for robot in ["dogmatix", "asterix"] {
        let b = Bench::new(robot, "carrot", None);
        let (valid, ..) = b.see(Pose2::new(4.0, 0.0, 0.0));
        assert!(valid, "{robot}: the rendered frame has its row");
        let (sim, frame) = b.frame(Pose2::new(4.0, 0.0, 0.0));
        let (w, h) = sim.image_size();
        let mut s = 0x2545_f491_4f6c_dd1du64;
        let noise: Vec<u8> = (0..frame.len())
            .map(|_| {
                s ^= s << 13;
                s ^= s >> 7;
                s ^= s << 17;
                (s >> 56) as u8
            })
            .collect();
        let header = rgb_frame_header(2, 0, w as u32, h as u32);
        let rp = VisionNode::new(b.setup.vision.clone(), b.setup.camera).process(&header, &noise);
        assert_eq!(rp.valid, 0, "{robot}: a row in static: {rp:?}");
        let mut off = b.setup.vision.clone();
        off.vp.min_structure = 0.0;
        let rp = VisionNode::new(off, b.setup.camera).process(&header, &noise);
        assert_eq!(
            rp.valid, 1,
            "{robot}: without the test the static gives a row"
        );
    }
}
