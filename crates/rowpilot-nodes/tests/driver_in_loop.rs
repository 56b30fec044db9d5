//! Driver in the loop: the real robot's whole path in real time, with the simulator standing in
//! for the motors and the field.
//!
//! camera render → vision → row filter → controller → Roboteq node (mux, limits, driver)
//! → pty → emulated MDC2230 → simulated wheel motors → encoders → emulator counters → driver
//! telemetry → odometry from counts → filter and controller.

use rowpilot_estimation::DiffDrive;
use rowpilot_nodes::RunConfig;
use rowpilot_nodes::nodes::{ControllerNode, FilterNode, VisionNode, rgb_frame_header};
use rowpilot_nodes::roboteq_node::RoboteqNode;
use rowpilot_nodes::run::Setup;
use rowpilot_roboteq::emulator::Drive;
use rowpilot_roboteq::serial::{EmulatorHost, SerialConnector};
use rowpilot_roboteq::{DriverConfig, EmulatorConfig, LinkState, Mdc2230};
use rowpilot_sim::WheelCommand;
use std::time::{Duration, Instant};

#[test]
fn controller_to_wheels_through_the_emulated_roboteq() {
    let config = RunConfig::default();
    let setup = Setup::new(&config).unwrap();
    let mut sim = setup.simulator(&config).unwrap();
    let g = setup.geometry;
    let host = EmulatorHost::start(
        Mdc2230::new(EmulatorConfig {
            external_plant: true,
            ..Default::default()
        }),
        None,
        3,
    )
    .unwrap();
    let driver_cfg = DriverConfig::default();
    let scale = driver_cfg.left.scale;
    let mut motor = RoboteqNode::new(
        driver_cfg,
        SerialConnector::new(host.path()),
        DiffDrive {
            wheel_radius_m: g.wheel_radius_m,
            track_m: g.track_m,
        },
        config.limits,
    );
    let mut vision = VisionNode::new(setup.vision.clone(), setup.camera);
    let mut filter = FilterNode::new(config.filter.clone());
    let mut controller = ControllerNode::new(setup.nav, config.limits, g.wheel_radius_m, g.track_m);
    let sim_cpr = config.sim.sensors.counts_per_rev;

    let dt = 1.0 / 60.0;
    let (w, h) = sim.image_size();
    let mut img = sim.image_buffer();
    let t0 = Instant::now();
    let mut odom = None;
    let mut tick = 0u64;
    let (mut lateral_sq, mut following_ticks) = (0.0, 0u64);
    let start = sim.truth().pose;
    let mut left_ready = false;
    let mut was_ready = false;
    while t0.elapsed() < Duration::from_secs(9) {
        tick += 1;
        let deadline = t0 + Duration::from_secs_f64(tick as f64 * dt);
        // The motor node runs until the tick's deadline (its port timeout paces it).
        while Instant::now() < deadline {
            let out = motor.spin(t0.elapsed());
            if let Some(o) = out.odometry {
                filter.on_odometry(&o);
                odom = Some(o);
            }
            was_ready |= out.status.state == LinkState::Ready;
            left_ready |= was_ready && out.status.state != LinkState::Ready;
        }
        // The emulated controller drives the simulated motors.
        let targets = host.with_model(|m| [m.drive(0), m.drive(1)]);
        let rad = |d: Drive| match d {
            Drive::Speed(rpm) => scale.rad_s_from_rpm(rpm),
            Drive::Coast => 0.0,
        };
        sim.step(
            WheelCommand {
                left_rad_s: rad(targets[0]),
                right_rad_s: rad(targets[1]),
            },
            dt,
        );
        let r = *sim.readings();
        host.with_model(|m| {
            for i in 0..2 {
                let wheel_rad = r.encoder_counts[i] as f64 / sim_cpr * std::f64::consts::TAU;
                let counter = (wheel_rad / scale.rad_per_count()).round() as i64 as i32;
                m.set_plant(i, scale.rpm_from_rad_s(r.wheel_speeds_rad_s[i]), counter);
            }
        });
        let now_ns = t0.elapsed().as_nanos() as u64;
        if tick.is_multiple_of(2) {
            sim.render(&mut img);
            let header = rgb_frame_header(now_ns, tick / 2, w as u32, h as u32);
            let rp = vision.process(&header, &img);
            let est = filter.on_row_pose(&rp, now_ns);
            controller.on_row_estimate(&est);
        }
        if let Some(o) = odom {
            let out = controller.step(&o, false);
            filter.on_nav_state(&out.state);
            motor.on_wheel_command(&out.wheels, t0.elapsed());
            if out.nav.state == rowpilot_control::nav::NavState::FollowRow {
                let tr = sim.truth();
                lateral_sq += tr.lateral_m * tr.lateral_m;
                following_ticks += 1;
            }
        }
    }
    let truth = sim.truth().pose;
    let true_dist = ((truth.x - start.x).powi(2) + (truth.y - start.y).powi(2)).sqrt();
    let odom_dist = odom.map(|o| o.distance_m).unwrap_or(0.0);
    let rms = (lateral_sq / following_ticks.max(1) as f64).sqrt();
    let moving = host.with_model(|m| {
        m.log()
            .filter(|l| l.line.starts_with("!G") && !l.line.ends_with(" 0"))
            .count()
    });
    println!(
        "driver in the loop: {following_ticks} ticks following, lateral RMS {:.2} cm, distance truth {true_dist:.3} m, odometry {odom_dist:.3} m, {moving} motion commands",
        rms * 100.0
    );
    assert!(was_ready && !left_ready, "the link left READY");
    assert!(following_ticks > 120, "never followed the row");
    assert!(true_dist > 1.0, "drove {true_dist} m");
    assert!(
        (odom_dist - true_dist).abs() < 0.03 * true_dist + 0.02,
        "odometry {odom_dist} vs {true_dist}"
    );
    assert!(rms < 0.03, "lateral RMS {rms}");
    assert!(moving > 50);
}
