//! `rowpilot detect` writes the evaluator's JSON format and reports bad inputs clearly.

use std::process::Command;

const ROWPILOT: &str = env!("CARGO_BIN_EXE_rowpilot");

/// Soil with three converging green rows; the centre row crosses the bottom at x = 200.
fn write_field(path: &std::path::Path) {
    let (w, h) = (400u32, 300u32);
    let vp = (200.0f64, -200.0f64);
    let img = image::RgbImage::from_fn(w, h, |x, y| {
        let t = (y as f64 - vp.1) / (h as f64 - 1.0 - vp.1);
        for xb in [60.0, 200.0, 340.0] {
            let xr = vp.0 + (xb - vp.0) * t;
            // Plants in clumps along the row.
            if (x as f64 - xr).abs() < 2.0 + 8.0 * t && (y / 9) % 3 != 2 {
                return image::Rgb([50, 150, 40]);
            }
        }
        image::Rgb([120 + (x * 7 % 13) as u8, 100, 85])
    });
    img.save(path).unwrap();
}

#[test]
fn writes_rows_center_and_time_in_the_evaluator_format() {
    let dir = tempfile::tempdir().unwrap();
    let input = dir.path().join("in");
    std::fs::create_dir(&input).unwrap();
    write_field(&input.join("field.png"));
    let out = dir.path().join("out");
    let r = Command::new(ROWPILOT)
        .arg("detect")
        .arg(&input)
        .arg("--out")
        .arg(&out)
        .arg("--overlay")
        .arg("--mosaic")
        .output()
        .unwrap();
    assert!(r.status.success(), "{}", String::from_utf8_lossy(&r.stderr));
    let v: serde_json::Value =
        serde_json::from_slice(&std::fs::read(out.join("field.json")).unwrap()).unwrap();
    assert!(v["time_ms"].as_f64().unwrap() >= 0.0);
    assert!(!v["rows"].as_array().unwrap().is_empty());
    // The default evidence on photos keeps ExG on a clean drawn field.
    assert_eq!(v["evidence"], "exg");
    let c: Vec<f64> = v["center"]
        .as_array()
        .unwrap()
        .iter()
        .map(|x| x.as_f64().unwrap())
        .collect();
    assert_eq!(c.len(), 4);
    // x at the bottom row (y = 299) of the centre line.
    let xb = c[0] + (299.0 - c[1]) * (c[2] - c[0]) / (c[3] - c[1]);
    assert!(
        (xb - 200.0).abs() < 5.0,
        "centre crosses the bottom at {xb}"
    );
    assert!(out.join("field.png").exists(), "overlay written");
    let mosaic = image::open(out.join("field.mosaic.png")).unwrap();
    assert_eq!(
        (mosaic.width(), mosaic.height()),
        (3 * 400, 300),
        "input, plant mask, detection"
    );
}

/// A phone's portrait photo is stored sideways with an EXIF orientation tag; `rowpilot detect` reads it the
/// way up a viewer shows it, so the rows come out in the coordinates the user sees.
#[test]
fn photos_are_detected_the_way_up_their_exif_orientation_shows_them() {
    use image::ImageEncoder;
    let dir = tempfile::tempdir().unwrap();
    let input = dir.path().join("in");
    std::fs::create_dir(&input).unwrap();
    write_field(&input.join("upright.png"));
    // The same field stored turned 90° counter-clockwise, tagged "turn 90° clockwise to show" (EXIF 6).
    let upright = image::open(input.join("upright.png")).unwrap().to_rgb8();
    let stored = image::imageops::rotate270(&upright);
    let f = std::io::BufWriter::new(std::fs::File::create(input.join("sideways.png")).unwrap());
    let mut enc = image::codecs::png::PngEncoder::new(f);
    let mut exif = b"II\x2a\0\x08\0\0\0\x01\0\x12\x01\x03\0\x01\0\0\0".to_vec();
    exif.extend_from_slice(&[6, 0, 0, 0, 0, 0, 0, 0]);
    enc.set_exif_metadata(exif).unwrap();
    enc.write_image(
        stored.as_raw(),
        stored.width(),
        stored.height(),
        image::ExtendedColorType::Rgb8,
    )
    .unwrap();
    let out = dir.path().join("out");
    let r = Command::new(ROWPILOT)
        .arg("detect")
        .arg(&input)
        .arg("--out")
        .arg(&out)
        .output()
        .unwrap();
    assert!(r.status.success(), "{}", String::from_utf8_lossy(&r.stderr));
    let read = |name: &str| -> serde_json::Value {
        serde_json::from_slice(&std::fs::read(out.join(name)).unwrap()).unwrap()
    };
    let (a, b) = (read("upright.json"), read("sideways.json"));
    assert_eq!(
        (b["width"].as_u64(), b["height"].as_u64()),
        (Some(400), Some(300))
    );
    assert!(a["center"].is_array());
    assert_eq!(a["center"], b["center"]);
    assert_eq!(a["rows"], b["rows"]);
}

#[test]
fn unreadable_inputs_are_named_and_fail_when_nothing_is_readable() {
    let dir = tempfile::tempdir().unwrap();
    let bad = dir.path().join("broken.jpg");
    std::fs::write(&bad, b"not a jpeg").unwrap();
    let r = Command::new(ROWPILOT)
        .arg("detect")
        .arg(&bad)
        .arg("--out")
        .arg(dir.path().join("o"))
        .output()
        .unwrap();
    assert!(!r.status.success());
    assert!(String::from_utf8_lossy(&r.stderr).contains("broken.jpg"));
    let r = Command::new(ROWPILOT)
        .arg("detect")
        .arg(dir.path().join("missing"))
        .arg("--out")
        .arg(dir.path())
        .output()
        .unwrap();
    assert!(!r.status.success());
    let r = Command::new(ROWPILOT)
        .args(["detect", "x.png", "--out", "o", "--method", "hough"])
        .output()
        .unwrap();
    assert!(!r.status.success());
}

/// `rowpilot detect DIR/f.png --out DIR/o --config DIR/vision.toml` with `text` as the configuration.
fn detect_with_config(dir: &std::path::Path, text: &str) -> std::process::Output {
    let cfg = dir.join("vision.toml");
    std::fs::write(&cfg, text).unwrap();
    Command::new(ROWPILOT)
        .arg("detect")
        .arg(dir.join("f.png"))
        .args([
            "--out",
            dir.join("o").to_str().unwrap(),
            "--config",
            cfg.to_str().unwrap(),
        ])
        .output()
        .unwrap()
}

/// `exg_or_learned` with a trust that never holds asks the net, and the JSON says so; a trust of the wrong
/// length is an error naming the key.
#[test]
fn the_json_names_the_evidence_and_exg_trust_is_checked() {
    let dir = tempfile::tempdir().unwrap();
    write_field(&dir.path().join("f.png"));
    let r = detect_with_config(
        dir.path(),
        "evidence = \"exg_or_learned\"\nexg_trust = [0.0, 0.0, -1.0]\n",
    );
    assert!(r.status.success(), "{}", String::from_utf8_lossy(&r.stderr));
    let v: serde_json::Value =
        serde_json::from_slice(&std::fs::read(dir.path().join("o/f.json")).unwrap()).unwrap();
    assert_eq!(v["evidence"], "learned");
    assert!((0.0..=1.0).contains(&v["cover"].as_f64().unwrap()), "{v}");
    let r = detect_with_config(dir.path(), "exg_trust = [1.0, 2.0]\n");
    assert!(!r.status.success());
    let e = String::from_utf8_lossy(&r.stderr);
    assert!(
        e.contains("vision.toml:1:") && e.contains("exg_trust"),
        "{e}"
    );
}

#[test]
fn detector_config_errors_name_the_key() {
    let dir = tempfile::tempdir().unwrap();
    write_field(&dir.path().join("f.png"));
    let r = detect_with_config(dir.path(), "psi_stepz = 3\n");
    assert!(!r.status.success());
    let e = String::from_utf8_lossy(&r.stderr);
    assert!(
        e.contains("vision.toml:1:") && e.contains("psi_stepz"),
        "{e}"
    );
}

#[test]
fn hist_tool_builds_a_histogram_from_seeds_mask_or_auto() {
    let dir = tempfile::tempdir().unwrap();
    let img = dir.path().join("f.png");
    write_field(&img);
    let out = dir.path().join("h.txt");
    let preview = dir.path().join("p.png");
    for args in [vec!["--seed", "200,280"], vec!["--auto"]] {
        let r = Command::new(ROWPILOT)
            .arg("hist")
            .arg(&img)
            .arg("--out")
            .arg(&out)
            .arg("--preview")
            .arg(&preview)
            .args(&args)
            .output()
            .unwrap();
        assert!(
            r.status.success(),
            "{args:?}: {}",
            String::from_utf8_lossy(&r.stderr)
        );
        let text = std::fs::read_to_string(&out).unwrap();
        let h = rowpilot_vision::histogram::HsHistogram::from_text(&text).unwrap();
        // The plants' colour (50, 150, 40) is in the histogram's brightest bin; soil is not.
        let [ph, ps, _] = rowpilot_vision::color::rgb_to_hsv(50, 150, 40);
        let [sh, ss, _] = rowpilot_vision::color::rgb_to_hsv(120, 100, 85);
        assert_eq!(h.value(ph, ps), 1.0, "{args:?}");
        assert_eq!(h.value(sh, ss), 0.0, "{args:?}");
        assert!(preview.exists());
    }
    // Bad use is a clear error.
    let r = Command::new(ROWPILOT)
        .arg("hist")
        .arg(&img)
        .arg("--out")
        .arg(&out)
        .output()
        .unwrap();
    assert!(!r.status.success());
    assert!(String::from_utf8_lossy(&r.stderr).contains("exactly one of"));
    let r = Command::new(ROWPILOT)
        .arg("hist")
        .arg(&img)
        .args(["--out", "x.txt", "--seed", "9999,1"])
        .output()
        .unwrap();
    assert!(String::from_utf8_lossy(&r.stderr).contains("outside"));
}

#[test]
fn calibrate_fits_the_ground_homography_of_a_board() {
    let dir = tempfile::tempdir().unwrap();
    let img = dir.path().join("board.png");
    // An 8×6-square board, 40 px squares, from (100, 80); 4× supersampled edges.
    let board = image::GrayImage::from_fn(520, 400, |x, y| {
        let mut acc = 0u32;
        for s in 0..16u32 {
            let (fx, fy) = (
                x as f64 + (s % 4) as f64 / 4.0 - 0.375 - 100.0,
                y as f64 + (s / 4) as f64 / 4.0 - 0.375 - 80.0,
            );
            let (i, j) = ((fx / 40.0).floor(), (fy / 40.0).floor());
            let inside = (0.0..8.0).contains(&i) && (0.0..6.0).contains(&j);
            acc += if inside && (i as i64 + j as i64) % 2 == 1 {
                20
            } else {
                235
            };
        }
        image::Luma([(acc / 16) as u8])
    });
    board.save(&img).unwrap();
    let out = dir.path().join("h.toml");
    let r = Command::new(ROWPILOT)
        .arg("calibrate")
        .arg(&img)
        .args([
            "--pattern",
            "7x5",
            "--square",
            "0.05",
            "--origin",
            "1.2,0.15",
            "--out",
        ])
        .arg(&out)
        .output()
        .unwrap();
    assert!(r.status.success(), "{}", String::from_utf8_lossy(&r.stderr));
    let text = std::fs::read_to_string(&out).unwrap();
    let v: toml::Table = toml::from_str(&text).unwrap();
    assert!(v["rms_m"].as_float().unwrap() < 1e-3, "{text}");
    let h: Vec<f64> = v["homography"]
        .as_array()
        .unwrap()
        .iter()
        .flat_map(|r| r.as_array().unwrap().iter().map(|x| x.as_float().unwrap()))
        .collect();
    // The top-left inner corner (pixel 140, 120) maps to the given origin.
    let (px, py) = (139.5, 119.5);
    let w = h[6] * px + h[7] * py + h[8];
    let (gx, gy) = (
        (h[0] * px + h[1] * py + h[2]) / w,
        (h[3] * px + h[4] * py + h[5]) / w,
    );
    assert!(
        (gx - 1.2).abs() < 0.005 && (gy - 0.15).abs() < 0.005,
        "({gx}, {gy})"
    );
    // No board: a clear error naming the file.
    let blank = dir.path().join("blank.png");
    image::GrayImage::from_pixel(200, 100, image::Luma([128]))
        .save(&blank)
        .unwrap();
    let r = Command::new(ROWPILOT)
        .arg("calibrate")
        .arg(&blank)
        .args([
            "--pattern",
            "7x5",
            "--square",
            "0.05",
            "--origin",
            "1,0",
            "--out",
            "x.toml",
        ])
        .output()
        .unwrap();
    assert!(!r.status.success());
    assert!(String::from_utf8_lossy(&r.stderr).contains("blank.png"));
}

/// `--rownet` runs the learned evidence with the nets of the given weight files: the embedded file given
/// explicitly detects what the embedded net does, and the nets shipped before run (session 26's student alone,
/// sessions 19–25's pair averaged); a missing or
/// truncated file, or `--rownet` with a thesis method, is an error naming the file or the flag.
#[test]
fn rownet_flag_loads_weight_files_and_names_bad_ones() {
    let dir = tempfile::tempdir().unwrap();
    write_field(&dir.path().join("f.png"));
    let src =
        std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../../crates/rowpilot-vision/src");
    let shipped = src.join("rownet_context.bin");
    let student = src.join("rownet_student.bin");
    let (w0, w1) = (src.join("rownet.bin"), src.join("rownet_seed1.bin"));
    let cfg = dir.path().join("vision.toml");
    std::fs::write(&cfg, "evidence = \"learned\"\n").unwrap();
    let run = |out: &str, extra: &[&std::ffi::OsStr]| {
        Command::new(ROWPILOT)
            .arg("detect")
            .arg(dir.path().join("f.png"))
            .arg("--out")
            .arg(dir.path().join(out))
            .arg("--config")
            .arg(&cfg)
            .args(extra)
            .output()
            .unwrap()
    };
    let json = |out: &str| -> serde_json::Value {
        serde_json::from_slice(&std::fs::read(dir.path().join(out).join("f.json")).unwrap())
            .unwrap()
    };
    let r = run("embedded", &[]);
    assert!(r.status.success(), "{}", String::from_utf8_lossy(&r.stderr));
    let flag = std::ffi::OsStr::new("--rownet");
    let r = run("files", &[flag, shipped.as_os_str()]);
    assert!(r.status.success(), "{}", String::from_utf8_lossy(&r.stderr));
    let (a, b) = (json("embedded"), json("files"));
    assert_eq!(a["evidence"], "learned");
    assert_eq!((&a["rows"], &a["center"]), (&b["rows"], &b["center"]));
    let r = run("student", &[flag, student.as_os_str()]);
    assert!(r.status.success(), "{}", String::from_utf8_lossy(&r.stderr));
    assert_eq!(json("student")["evidence"], "learned");
    let r = run("teachers", &[flag, w0.as_os_str(), flag, w1.as_os_str()]);
    assert!(r.status.success(), "{}", String::from_utf8_lossy(&r.stderr));
    assert_eq!(json("teachers")["evidence"], "learned");
    let r = run("one", &[flag, w0.as_os_str()]);
    assert!(r.status.success(), "{}", String::from_utf8_lossy(&r.stderr));
    assert_eq!(json("one")["evidence"], "learned");
    // Errors.
    let short = dir.path().join("short.bin");
    std::fs::write(&short, &std::fs::read(&w0).unwrap()[..100]).unwrap();
    let r = run("bad", &[flag, w0.as_os_str(), flag, short.as_os_str()]);
    assert!(!r.status.success());
    let e = String::from_utf8_lossy(&r.stderr);
    assert!(e.contains("short.bin") && e.contains("bytes"), "{e}");
    let missing = dir.path().join("missing.bin");
    let r = run("bad", &[flag, missing.as_os_str()]);
    assert!(!r.status.success());
    let e = String::from_utf8_lossy(&r.stderr);
    assert!(e.contains("missing.bin"), "{e}");
    let r = Command::new(ROWPILOT)
        .arg("detect")
        .arg(dir.path().join("f.png"))
        .args([
            "--out",
            dir.path().join("t").to_str().unwrap(),
            "--method",
            "1",
        ])
        .arg(flag)
        .arg(&w0)
        .output()
        .unwrap();
    assert!(!r.status.success());
    let e = String::from_utf8_lossy(&r.stderr);
    assert!(e.contains("--rownet") && e.contains("--method ours"), "{e}");
    assert!(!dir.path().join("bad").join("f.json").exists());
}

/// `rowpilot bench-vision` (what `tests/bench/vs_opencv.py` reads) times every stage and detector on a frame
/// and names an unreadable one.
#[test]
fn bench_vision_reports_every_stage_and_names_bad_frames() {
    let dir = tempfile::tempdir().unwrap();
    let frame = dir.path().join("field.png");
    write_field(&frame);
    let r = Command::new(ROWPILOT)
        .args(["bench-vision", "--runs", "1"])
        .arg(&frame)
        .output()
        .unwrap();
    assert!(r.status.success(), "{}", String::from_utf8_lossy(&r.stderr));
    let v: serde_json::Value = serde_json::from_slice(&r.stdout).unwrap();
    for k in [
        "warp",
        "hsv_backproject",
        "threshold",
        "close",
        "hough_p",
        "ours_total",
        "hsv_backproject_lut",
        "ours_learned_total",
        "ours_horizon_total",
    ] {
        let t = v[k].as_f64().unwrap_or(f64::NAN);
        assert!(t.is_finite() && t > 0.0, "{k}: {t}");
    }
    let bad = dir.path().join("bad.png");
    std::fs::write(&bad, b"not a png").unwrap();
    let r = Command::new(ROWPILOT)
        .args(["bench-vision", "--runs", "1"])
        .arg(&bad)
        .output()
        .unwrap();
    assert!(!r.status.success());
    let err = String::from_utf8_lossy(&r.stderr);
    assert!(err.contains("bad.png"), "{err}");
}
