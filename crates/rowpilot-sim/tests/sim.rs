//! The simulator's issue-5 tests: determinism, the camera model, the thesis's Table 6.1 done better, the
//! shipped field files, sensors.

use rowpilot_core::Pose2;
use rowpilot_sim::{FieldSpec, Sim, SimOptions, WheelCommand, load_robot};
use std::path::Path;

fn drive(sim: &mut Sim, steps: usize) -> Vec<u64> {
    let mut trace = vec![];
    for k in 0..steps {
        let w = 1.0 + 0.5 * ((k as f64) * 0.05).sin();
        sim.step(
            WheelCommand {
                left_rad_s: w,
                right_rad_s: 1.2,
            },
            0.05,
        );
        let p = sim.pose3();
        trace.extend([
            p.translation.x.to_bits(),
            p.translation.y.to_bits(),
            p.rotation.quaternion().w.to_bits(),
        ]);
        trace.extend(sim.readings().encoder_counts.map(|c| c as u64));
        trace.push(sim.readings().gyro_z_rad_s.to_bits());
    }
    trace
}

#[test]
fn same_seed_gives_bit_identical_trajectories_and_images() {
    let spec = FieldSpec::preset("carrot").unwrap();
    let mut a = Sim::new(load_robot("dogmatix").unwrap(), &spec, 5).unwrap();
    let mut b = Sim::new(load_robot("dogmatix").unwrap(), &spec, 5).unwrap();
    assert_eq!(drive(&mut a, 120), drive(&mut b, 120));
    let (mut ia, mut ib) = (a.image_buffer(), b.image_buffer());
    a.render(&mut ia);
    b.render(&mut ib);
    assert!(ia == ib, "images differ");
    let mut c = Sim::new(load_robot("dogmatix").unwrap(), &spec, 6).unwrap();
    drive(&mut c, 120);
    let mut ic = c.image_buffer();
    c.render(&mut ic);
    assert!(ia != ic, "another seed must give another field");
}

/// A field with one straight green line along y = 0 on a plain floor.
fn green_line() -> FieldSpec {
    // The thesis's 6.2 field, 30 m long as this test always used.
    FieldSpec {
        row_length_m: 30.0,
        headland_m: 6.0,
        ..FieldSpec::green_line()
    }
}

fn quiet() -> SimOptions {
    let mut o = SimOptions::default();
    o.camera.noise = 0.0;
    o
}

fn green_pixels(img: &[u8], w: usize) -> Vec<(f64, f64)> {
    img.chunks_exact(3)
        .enumerate()
        .filter(|(_, p)| 2 * p[1] as i32 - p[0] as i32 - p[2] as i32 > 100)
        .map(|(i, _)| ((i % w) as f64, (i / w) as f64))
        .collect()
}

#[test]
fn a_ground_line_lands_where_the_camera_model_says() {
    let mut sim = Sim::with_options(
        load_robot("dogmatix").unwrap(),
        &green_line(),
        1,
        quiet(),
        Some(Pose2::new(2.0, 0.3, -0.2)),
    )
    .unwrap();
    sim.step(WheelCommand::default(), 0.5); // settle on the suspension-free contacts
    let (w, h) = sim.image_size();
    let mut img = sim.image_buffer();
    sim.render(&mut img);
    let (a, b) = (sim.project([2.0, 0.0, 0.0]), sim.project([6.0, 0.0, 0.0]));
    let (a, b) = (a.unwrap(), b.unwrap());
    let px = green_pixels(&img, w);
    let mut checked = 0;
    for row in (20..h - 20).step_by(20) {
        let xs: Vec<f64> = px
            .iter()
            .filter(|p| p.1 == row as f64)
            .map(|p| p.0)
            .collect();
        if xs.len() < 3 {
            continue;
        }
        let measured = xs.iter().sum::<f64>() / xs.len() as f64;
        let model = a[0] + (row as f64 - a[1]) * (b[0] - a[0]) / (b[1] - a[1]);
        assert!(
            (measured - model).abs() < 1.0,
            "row {row}: line at {measured:.2} px, camera model says {model:.2} px"
        );
        checked += 1;
    }
    assert!(
        checked >= 10,
        "the line should cross most of the image ({checked} rows)"
    );
}

/// Thesis Table 6.1: the line y = 0 seen by the camera alone, mapped to base_link through the ground
/// homography (eq. 5.5) and fitted by least squares, then to the world with the exact pose.
#[test]
fn table_6_1_line_pose_from_the_camera_within_1_cm_and_half_a_degree() {
    // The thesis's third pose (0, 2.0, π/4) faces away from y = 0 with y to the left (REP-103); its own
    // Fig. 6.4 starts at the mirror image (0, −2, π/4), which is used here.
    for start in [
        Pose2::new(0.0, 0.0, 0.0),
        Pose2::new(0.0, 0.5, 0.0),
        Pose2::new(0.0, -2.0, std::f64::consts::FRAC_PI_4),
    ] {
        let mut sim = Sim::with_options(
            load_robot("dogmatix").unwrap(),
            &green_line(),
            1,
            quiet(),
            Some(start),
        )
        .unwrap();
        sim.step(WheelCommand::default(), 0.5);
        let (w, _) = sim.image_size();
        let mut img = sim.image_buffer();
        sim.render(&mut img);
        let cam = *sim.camera();
        let ground: Vec<[f64; 2]> = green_pixels(&img, w)
            .iter()
            .filter_map(|p| cam.pixel_to_ground([p.0, p.1]))
            .collect();
        assert!(ground.len() > 500, "line not seen from {start:?}");
        let (c, d) =
            rowpilot_vision::lines::fit_tls(ground.iter().map(|g| (g[0], g[1], 1.0))).unwrap();
        // To the world with the simulator's pose (exact, as in the thesis's test).
        let pose = sim.pose();
        let line = rowpilot_core::Line2::new(c[0], c[1], d[1].atan2(d[0])).transformed(&pose);
        let angle_err = rowpilot_core::angle::undirected_diff(line.yaw, 0.0).to_degrees();
        // Distance error: the line's y where the robot is.
        let y_at_robot = line.point.y + (pose.x - line.point.x) * line.yaw.tan();
        println!(
            "robot {start:?}: angle error {angle_err:.3}°, distance error {:.2} cm",
            y_at_robot * 100.0
        );
        assert!(angle_err.abs() < 0.5, "angle error {angle_err}°");
        assert!(y_at_robot.abs() < 0.01, "distance error {y_at_robot} m");
    }
}

#[test]
fn shipped_field_files_are_the_presets() {
    let dir = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../sim-assets/fields");
    for name in rowpilot_sim::field::PRESETS {
        let file = FieldSpec::load(&dir.join(format!("{name}.toml"))).unwrap();
        assert_eq!(
            file,
            FieldSpec::preset(name).unwrap(),
            "{name}.toml differs from the preset"
        );
    }
}

#[test]
fn sensors_report_encoders_and_a_biased_gyro() {
    let mut sim = Sim::new(
        load_robot("dogmatix").unwrap(),
        &FieldSpec::preset("carrot").unwrap(),
        3,
    )
    .unwrap();
    let mut gyro = 0.0;
    for _ in 0..40 {
        sim.step(WheelCommand::default(), 0.05);
        gyro += sim.readings().gyro_z_rad_s;
    }
    assert!(
        (gyro / 40.0 - sim.options().sensors.gyro_bias).abs() < 0.002,
        "standing still the gyro shows its bias"
    );
    let c0 = sim.readings().encoder_counts;
    for _ in 0..20 {
        sim.step(
            WheelCommand {
                left_rad_s: 1.0,
                right_rad_s: 1.0,
            },
            0.05,
        );
    }
    let c1 = sim.readings().encoder_counts;
    // About (1 s minus the ramp) of one rad/s: 4096/2π counts per rad.
    for k in 0..2 {
        let d = (c1[k] - c0[k]) as f64 / (4096.0 / std::f64::consts::TAU);
        assert!(d > 0.6 && d < 1.0, "wheel {k} turned {d} rad");
    }
}

#[test]
fn bad_options_are_refused_with_the_key() {
    let mut o = SimOptions::default();
    o.camera.hfov_deg = 500.0;
    let e = Sim::with_options(
        load_robot("dogmatix").unwrap(),
        &FieldSpec::default(),
        1,
        o,
        None,
    )
    .err()
    .unwrap();
    assert!(e.to_string().contains("camera.hfov_deg"), "{e}");
    let mut o = SimOptions::default();
    o.motors.physics_hz = 1.0;
    let e = Sim::with_options(
        load_robot("dogmatix").unwrap(),
        &FieldSpec::default(),
        1,
        o,
        None,
    )
    .err()
    .unwrap();
    assert!(e.to_string().contains("physics_hz"), "{e}");
    assert!(load_robot("/no/such/robot.urdf").is_err());
}
