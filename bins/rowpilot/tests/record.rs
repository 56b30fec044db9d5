//! `rowpilot log record` as a real process: Ctrl-C finalises the file; SIGKILL leaves a readable prefix.
//! With `ROWPILOT_TEST_ARTIFACTS=DIR` the recordings and the expected counts are copied there, for the
//! independent Python reader in CI (`tests/python/check_mcap.py`).

use rowpilot_bus::{Bus, BusConfig, Ipc};
use rowpilot_core::{Clock, SystemClock};
use rowpilot_msgs::topics::{CAMERA_IMAGE, NAV_STATE, ODOMETRY, ROW_POSE};
use rowpilot_msgs::{ImageEncoding, ImageHeader, NavState, RowPose, WheelOdometry};
use std::path::{Path, PathBuf};
use std::process::{Child, Command, Stdio};
use std::time::{Duration, Instant};

const ROWPILOT: &str = env!("CARGO_BIN_EXE_rowpilot");

fn ns(tag: &str) -> String {
    format!("rec_{tag}_{}", std::process::id())
}

fn start_recorder(ns: &str, out: &Path) -> Child {
    Command::new(ROWPILOT)
        .args(["log", "record", "--ns", ns, "--out"])
        .arg(out)
        .stderr(Stdio::null())
        .spawn()
        .unwrap()
}

struct Counts {
    images: u64,
    poses: u64,
    odom: u64,
    nav: u64,
}

/// Publishes 30 Hz 640×480 images, 100 Hz poses and odometry for `secs` seconds once the recorder listens.
fn publish(ns: &str, secs: f64) -> Counts {
    let bus = Bus::<Ipc>::new(&BusConfig {
        node_name: "rec-src".into(),
        namespace: ns.into(),
    })
    .unwrap();
    let mut cam = bus.image_publisher(&CAMERA_IMAGE, 640 * 480 * 3).unwrap();
    let pose = bus.publisher::<RowPose>(&ROW_POSE).unwrap();
    let odom = bus.publisher::<WheelOdometry>(&ODOMETRY).unwrap();
    let nav = bus.publisher::<NavState>(&NAV_STATE).unwrap();
    let t0 = Instant::now();
    while pose.subscriber_count() == 0
        || odom.subscriber_count() == 0
        || nav.subscriber_count() == 0
    {
        assert!(
            t0.elapsed() < Duration::from_secs(20),
            "recorder did not subscribe"
        );
        std::thread::sleep(Duration::from_millis(10));
    }
    // The image subscriber is created first by the recorder; give it a moment to be fully connected.
    std::thread::sleep(Duration::from_millis(100));
    let mut c = Counts {
        images: 0,
        poses: 0,
        odom: 0,
        nav: 0,
    };
    let h = ImageHeader {
        width: 640,
        height: 480,
        step: 1920,
        encoding: ImageEncoding::Rgb8.code(),
        ..Default::default()
    };
    let start = Instant::now();
    let mut k = 0u64;
    while start.elapsed().as_secs_f64() < secs {
        let t = SystemClock.now().as_ns();
        pose.send(&RowPose {
            stamp_ns: t,
            x_m: k as f64,
            valid: 1,
            ..Default::default()
        })
        .unwrap();
        odom.send(&WheelOdometry {
            stamp_ns: t,
            x_m: 0.005 * k as f64,
            ..Default::default()
        })
        .unwrap();
        c.poses += 1;
        c.odom += 1;
        if k.is_multiple_of(3) {
            cam.publish_with(ImageHeader { stamp_ns: t, ..h }, |px| px.fill(k as u8))
                .unwrap();
            c.images += 1;
        }
        if k.is_multiple_of(10) {
            nav.send(&NavState {
                stamp_ns: t,
                state: 2,
                ..Default::default()
            })
            .unwrap();
            c.nav += 1;
        }
        k += 1;
        std::thread::sleep(Duration::from_millis(10));
    }
    // Let the recorder drain its queues.
    std::thread::sleep(Duration::from_millis(300));
    c
}

fn signal(child: &Child, sig: i32) {
    // SAFETY: kill(2) on our own child.
    unsafe { libc::kill(child.id() as i32, sig) };
}

fn info_json(file: &Path) -> serde_json::Value {
    let out = Command::new(ROWPILOT)
        .args(["log", "info", "--json"])
        .arg(file)
        .output()
        .unwrap();
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    serde_json::from_slice(&out.stdout).unwrap()
}

fn count(info: &serde_json::Value, topic: &str) -> u64 {
    info["channels"]
        .as_array()
        .unwrap()
        .iter()
        .find(|c| c["topic"] == topic)
        .map_or(0, |c| c["count"].as_u64().unwrap())
}

fn artifacts() -> Option<PathBuf> {
    std::env::var_os("ROWPILOT_TEST_ARTIFACTS").map(PathBuf::from)
}

#[test]
fn ctrl_c_finalises_the_recording() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("run.mcap");
    let ns = ns("int");
    let mut rec = start_recorder(&ns, &out);
    let c = publish(&ns, 1.5);
    signal(&rec, libc::SIGINT);
    assert!(
        rec.wait().unwrap().success(),
        "recorder exits cleanly on Ctrl-C"
    );
    let info = info_json(&out);
    assert!(info["truncated"].is_null(), "{info}");
    // Small messages are queued 64 deep per topic and drained on every wake-up: none is lost.
    assert_eq!(count(&info, "/row/pose"), c.poses);
    assert_eq!(count(&info, "/odom"), c.odom);
    assert_eq!(
        count(&info, "/tf"),
        c.odom,
        "one transform per odometry message"
    );
    assert_eq!(count(&info, "/nav/state"), c.nav);
    // Camera frames queue 2 deep (a slow consumer drops old frames by design); at 30 Hz the recorder keeps up.
    let images = count(&info, "/camera/image_raw");
    assert!(
        images >= c.images * 9 / 10 && images <= c.images,
        "{images} of {}",
        c.images
    );
    if let Some(dir) = artifacts() {
        std::fs::create_dir_all(&dir).unwrap();
        std::fs::copy(&out, dir.join("interrupted.mcap")).unwrap();
        let expect = serde_json::json!({
            "/row/pose": c.poses, "/odom": c.odom, "/tf": c.odom, "/nav/state": c.nav, "/camera/image_raw": images,
        });
        std::fs::write(dir.join("interrupted.expected.json"), expect.to_string()).unwrap();
    }
}

#[test]
fn sigkill_leaves_a_file_readable_to_its_last_complete_chunk() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("killed.mcap");
    let ns = ns("kill");
    let mut rec = start_recorder(&ns, &out);
    let c = publish(&ns, 2.5);
    signal(&rec, libc::SIGKILL);
    rec.wait().unwrap();
    let info = info_json(&out);
    let why = info["truncated"].as_str().expect("reported as truncated");
    assert!(why.contains("no footer"), "{why}");
    // Chunks close every second of log time (the default), so at most the last ~1.3 s are lost.
    let poses = count(&info, "/row/pose");
    assert!(poses >= c.poses / 3, "read {poses} of {} poses", c.poses);
    assert!(poses <= c.poses);
    // The human-readable form says so too.
    let text = Command::new(ROWPILOT)
        .args(["log", "info"])
        .arg(&out)
        .output()
        .unwrap();
    assert!(text.status.success());
    assert!(String::from_utf8_lossy(&text.stdout).contains("truncated:"));
    if let Some(dir) = artifacts() {
        std::fs::create_dir_all(&dir).unwrap();
        std::fs::copy(&out, dir.join("killed.mcap")).unwrap();
    }
}

#[test]
fn log_info_on_garbage_is_a_clear_error() {
    let dir = tempfile::tempdir().unwrap();
    let p = dir.path().join("x.mcap");
    std::fs::write(&p, "not mcap").unwrap();
    let out = Command::new(ROWPILOT)
        .args(["log", "info"])
        .arg(&p)
        .output()
        .unwrap();
    assert!(!out.status.success());
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(
        err.contains("not an MCAP file") && err.contains("x.mcap"),
        "{err}"
    );
}

#[test]
fn every_shipped_config_file_loads() {
    let root = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../sim-assets/config");
    let mut n = 0;
    for e in std::fs::read_dir(&root).unwrap() {
        let p = e.unwrap().path();
        if p.extension().is_some_and(|x| x == "toml") {
            let out = Command::new(ROWPILOT)
                .arg("check-config")
                .arg(&p)
                .output()
                .unwrap();
            assert!(
                out.status.success(),
                "{}: {}",
                p.display(),
                String::from_utf8_lossy(&out.stderr)
            );
            n += 1;
        }
    }
    assert!(n >= 1);
}

#[test]
fn malformed_config_names_file_line_and_key() {
    let dir = tempfile::tempdir().unwrap();
    let p = dir.path().join("bad.toml");
    std::fs::write(
        &p,
        "[bus]\nnamespace = \"a\"\n\n[recorder]\nflush_interval_s = \"soon\"\n",
    )
    .unwrap();
    let out = Command::new(ROWPILOT)
        .arg("check-config")
        .arg(&p)
        .output()
        .unwrap();
    assert!(!out.status.success());
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(
        err.contains("bad.toml:5:") && err.contains("recorder.flush_interval_s"),
        "{err}"
    );
}
