//! `rowpilot roboteq-emulator`, `rowpilot roboteq check|drive` as processes, and R10 for real:
//! SIGKILL the driver process with the wheels at speed.

use rowpilot_roboteq::serial::EmulatorHost;
use rowpilot_roboteq::{EmulatorConfig, Mdc2230};
use std::io::{BufRead, BufReader};
use std::process::{Command, Stdio};
use std::time::{Duration, Instant};

const ROWPILOT: &str = env!("CARGO_BIN_EXE_rowpilot");

struct Kill(std::process::Child);
impl Drop for Kill {
    fn drop(&mut self) {
        let _ = self.0.kill();
        let _ = self.0.wait();
    }
}

#[test]
fn emulator_check_and_drive_as_processes() {
    let dir = tempfile::tempdir().unwrap();
    let link = dir.path().join("rq");
    let mut emu = Kill(
        Command::new(ROWPILOT)
            .args(["roboteq-emulator", "--link", link.to_str().unwrap()])
            .stdout(Stdio::piped())
            .stderr(Stdio::null())
            .spawn()
            .unwrap(),
    );
    let mut first = String::new();
    // Keep the pipe open for the whole test: the emulator prints more lines.
    let mut out = BufReader::new(emu.0.stdout.take().unwrap());
    out.read_line(&mut first).unwrap();
    assert_eq!(first.trim(), format!("pty: {}", link.display()));
    let port = link.to_str().unwrap();

    let o = Command::new(ROWPILOT)
        .args(["roboteq", "check", "--port", port])
        .output()
        .unwrap();
    let text = String::from_utf8_lossy(&o.stdout);
    assert!(
        o.status.success(),
        "{text}{}",
        String::from_utf8_lossy(&o.stderr)
    );
    assert!(text.contains("firmware:    Roboteq"), "{text}");
    assert!(text.contains("watchdog:    250 ms"), "{text}");
    assert!(text.contains("fault flags: none"), "{text}");

    let o = Command::new(ROWPILOT)
        .args([
            "roboteq", "drive", "--port", port, "--left", "2", "--right", "-1", "--for", "0.8",
        ])
        .output()
        .unwrap();
    let text = String::from_utf8_lossy(&o.stdout);
    assert!(
        o.status.success(),
        "{text}{}",
        String::from_utf8_lossy(&o.stderr)
    );
    assert!(text.contains("stopped: wheels at rest"), "{text}");

    // Bad input: clear errors, non-zero exit, no panic.
    for (args, want) in [
        (
            vec![
                "roboteq", "drive", "--port", port, "--left", "1", "--right", "1", "--for", "-1",
            ],
            "--for",
        ),
        (
            vec!["roboteq", "check", "--port", "/nonexistent/tty"],
            "/nonexistent/tty",
        ),
    ] {
        let o = Command::new(ROWPILOT).args(&args).output().unwrap();
        let err = String::from_utf8_lossy(&o.stderr);
        assert_eq!(o.status.code(), Some(1), "{err}");
        assert!(err.contains(want) && !err.contains("panicked"), "{err}");
    }
    drop(out);
}

/// R10: SIGKILL the driver process with the wheels at speed: the controller's watchdog trips
/// within RWD (250 ms) + a tick and the wheels ramp to zero, with no restart.
#[test]
fn r10_sigkill_the_driver_process() {
    let dir = tempfile::tempdir().unwrap();
    let link = dir.path().join("rq");
    let host =
        EmulatorHost::start(Mdc2230::new(EmulatorConfig::default()), Some(&link), 5).unwrap();
    let mut drive = Kill(
        Command::new(ROWPILOT)
            .args([
                "roboteq",
                "drive",
                "--port",
                link.to_str().unwrap(),
                "--left",
                "3",
                "--right",
                "3",
                "--for",
                "30",
            ])
            .stdout(Stdio::null())
            .stderr(Stdio::null())
            .spawn()
            .unwrap(),
    );
    let t0 = Instant::now();
    while host.with_model(|m| m.rpm(0)) < 150.0 {
        assert!(
            t0.elapsed() < Duration::from_secs(10),
            "the wheels never turned"
        );
        std::thread::sleep(Duration::from_millis(10));
    }
    // SAFETY: kill(2) on our own child's pid.
    unsafe { libc::kill(drive.0.id() as i32, libc::SIGKILL) };
    let _ = drive.0.wait();
    std::thread::sleep(Duration::from_millis(800));
    let (trip, bang) = host
        .with_model(|m| m.last_trip())
        .expect("the watchdog never tripped");
    println!(
        "R10 (SIGKILL): watchdog tripped {:.1} ms after the last command",
        trip - bang
    );
    assert!(trip - bang <= 250.0 + 10.0, "{}", trip - bang);
    host.with_model(|m| assert_eq!((m.rpm(0), m.rpm(1)), (0.0, 0.0)));
}

/// `rowpilot roboteq-node` as a process on the bus: wheel commands in → the emulated controller
/// turns the wheels; wheel speeds, odometry and motor status come back; when the commands stop
/// the wheels are commanded to zero within 350 ms; Ctrl-C leaves them at zero.
#[test]
fn roboteq_node_on_the_bus() {
    use rowpilot_bus::{Bus, BusConfig, Ipc};
    use rowpilot_msgs::topics::{MOTOR_STATUS, ODOMETRY, WHEEL_COMMANDS, WHEEL_SPEEDS};
    use rowpilot_msgs::{MotorStatus, WheelOdometry, WheelSpeeds};
    let dir = tempfile::tempdir().unwrap();
    let link = dir.path().join("rq");
    let host =
        EmulatorHost::start(Mdc2230::new(EmulatorConfig::default()), Some(&link), 9).unwrap();
    let ns = format!(
        "rqnode_{}_{}",
        std::process::id(),
        Instant::now().elapsed().as_nanos() % 1000
    );
    let bus = Bus::<Ipc>::new(&BusConfig {
        node_name: "test".into(),
        namespace: ns.clone(),
    })
    .unwrap();
    let cmd = bus.publisher::<WheelSpeeds>(&WHEEL_COMMANDS).unwrap();
    let speeds = bus.subscriber::<WheelSpeeds>(&WHEEL_SPEEDS).unwrap();
    let odom = bus.subscriber::<WheelOdometry>(&ODOMETRY).unwrap();
    let status = bus.subscriber::<MotorStatus>(&MOTOR_STATUS).unwrap();
    let mut node = Kill(
        Command::new(ROWPILOT)
            .args([
                "roboteq-node",
                "--port",
                link.to_str().unwrap(),
                "--ns",
                &ns,
            ])
            .stdout(Stdio::null())
            .stderr(Stdio::piped())
            .spawn()
            .unwrap(),
    );
    let t0 = Instant::now();
    let (mut n_speeds, mut n_odom, mut last_status, mut last_odom) = (0, 0, None, None);
    while t0.elapsed() < Duration::from_secs(4) {
        let _ = cmd.send(&WheelSpeeds {
            stamp_ns: 0,
            left_radps: 2.0,
            right_radps: 2.0,
        });
        while let Ok(Some(_)) = speeds.take() {
            n_speeds += 1;
        }
        while let Ok(Some(o)) = odom.take() {
            n_odom += 1;
            last_odom = Some(o);
        }
        while let Ok(Some(s)) = status.take() {
            last_status = Some(s);
        }
        std::thread::sleep(Duration::from_millis(20));
    }
    assert!(
        host.with_model(|m| m.rpm(0)) > 100.0,
        "the wheels did not turn"
    );
    let o = last_odom.expect("no odometry");
    assert!(
        n_speeds > 20 && n_odom > 20,
        "{n_speeds} speeds, {n_odom} odometry"
    );
    // ~2 rad/s × 0.2698 m, ramped by the wheel limits, for a few seconds.
    assert!(o.x_m > 0.5 && o.y_m.abs() < 0.05, "{o:?}");
    let s = last_status.expect("no motor status");
    assert_eq!(s.link_ok, 1);
    assert!((s.battery_v - 24.6).abs() < 0.05);
    // Commands stop: zero on the wire within the staleness budget.
    let t_stop = host.with_model(|m| m.now_ms());
    std::thread::sleep(Duration::from_millis(1200));
    let zero = host.with_model(|m| {
        m.log()
            .find(|l| l.t_ms >= t_stop && l.line == "!G 2 0")
            .map(|l| l.t_ms)
    });
    let dt = zero.expect("no zero command") - t_stop;
    // Node's 300 ms + the mux's own 0.5 s navigation timeout do not add: the driver's rule fires first.
    assert!(dt <= 350.0, "zero after {dt} ms");
    // Ctrl-C: clean exit.
    unsafe { libc::kill(node.0.id() as i32, libc::SIGINT) };
    let st = node.0.wait().unwrap();
    assert!(st.success(), "{st:?}");
    assert_eq!(host.with_model(|m| (m.command(0), m.command(1))), (0, 0));
}

/// `rowpilot robot` against the emulated controller, with rendered images as the camera: the real robot's
/// processes (camera, motor, vision, filter, controller) drive the wheels; Ctrl-C stops everything and the
/// wheels are left commanded to zero. A bad camera source is a clear error.
#[test]
fn robot_mode_drives_through_the_emulator() {
    let dir = tempfile::tempdir().unwrap();
    // Camera frames: the carrot field seen from the row, rendered by the simulator.
    let frames = dir.path().join("frames");
    std::fs::create_dir_all(&frames).unwrap();
    let field = rowpilot_sim::FieldSpec::preset("carrot").unwrap();
    for (k, x) in [2.0, 2.3, 2.6].iter().enumerate() {
        let mut sim = rowpilot_sim::Sim::with_options(
            rowpilot_sim::load_robot("dogmatix").unwrap(),
            &field,
            1,
            rowpilot_sim::SimOptions::default(),
            Some(rowpilot_core::Pose2::new(*x, 0.0, 0.0)),
        )
        .unwrap();
        sim.step(rowpilot_sim::WheelCommand::default(), 0.2);
        let mut img = sim.image_buffer();
        sim.render(&mut img);
        let (w, h) = sim.image_size();
        image::RgbImage::from_raw(w as u32, h as u32, img)
            .unwrap()
            .save(frames.join(format!("{k}.png")))
            .unwrap();
    }
    let link = dir.path().join("rq");
    let host =
        EmulatorHost::start(Mdc2230::new(EmulatorConfig::default()), Some(&link), 11).unwrap();
    let ns = format!("robot_{}", std::process::id());
    let mut robot = Kill(
        Command::new(ROWPILOT)
            .args([
                "robot",
                "--camera",
                frames.to_str().unwrap(),
                "--port",
                link.to_str().unwrap(),
                "--ns",
                &ns,
            ])
            .stdout(Stdio::null())
            .stderr(Stdio::piped())
            .spawn()
            .unwrap(),
    );
    let t0 = Instant::now();
    while host.with_model(|m| m.rpm(0)) < 50.0 {
        assert!(
            t0.elapsed() < Duration::from_secs(20),
            "the robot never drove"
        );
        std::thread::sleep(Duration::from_millis(50));
    }
    let moving = host.with_model(|m| {
        m.log()
            .filter(|l| l.line.starts_with("!G") && !l.line.ends_with(" 0"))
            .count()
    });
    assert!(moving > 5);
    unsafe { libc::kill(robot.0.id() as i32, libc::SIGINT) };
    let st = robot.0.wait().unwrap();
    assert!(st.success(), "{st:?}");
    std::thread::sleep(Duration::from_millis(200));
    assert_eq!(
        host.with_model(|m| (m.command(0), m.command(1))),
        (0, 0),
        "wheels left at zero"
    );

    // Cameras that are not there or are not cameras: clear errors before anything starts.
    for (camera, says) in [
        (
            "/dev/video-rowpilot-none",
            "camera: /dev/video-rowpilot-none: open:",
        ),
        ("/dev/null", "camera: /dev/null: not a V4L2 device"),
    ] {
        let o = Command::new(ROWPILOT)
            .args([
                "robot",
                "--camera",
                camera,
                "--port",
                link.to_str().unwrap(),
            ])
            .output()
            .unwrap();
        let err = String::from_utf8_lossy(&o.stderr);
        assert_eq!(o.status.code(), Some(1), "{err}");
        assert!(err.contains(says), "{err}");
    }
}
