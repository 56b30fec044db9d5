//! `rowpilot sim` as a process: a small field file, the output files, the summary's keys, bad arguments.

use std::process::Command;

const ROWPILOT: &str = env!("CARGO_BIN_EXE_rowpilot");

#[test]
fn sim_writes_summary_recording_and_plots() {
    let dir = tempfile::tempdir().unwrap();
    let field = dir.path().join("small.toml");
    std::fs::write(
        &field,
        "name = \"small\"\nbeds = 2\nrow_length_m = 3.0\nheadland_m = 4.0\n",
    )
    .unwrap();
    let out = dir.path().join("run");
    let o = Command::new(ROWPILOT)
        .args([
            "sim",
            "--field",
            field.to_str().unwrap(),
            "--robot",
            "asterix",
            "--seed",
            "2",
            "-q",
            "--out",
            out.to_str().unwrap(),
        ])
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let s: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("summary.json")).unwrap()).unwrap();
    for key in [
        "robot",
        "field",
        "seed",
        "success",
        "rows_total",
        "rows_completed",
        "lateral_rms_m",
        "lateral_max_m",
        "heading_rms_rad",
        "crop_damage",
        "turns",
        "sim_time_s",
        "wall_time_s",
        "rtf",
    ] {
        assert!(s.get(key).is_some(), "summary.json has no `{key}`");
    }
    assert_eq!(s["success"], true);
    assert_eq!(s["robot"], "asterix");
    assert_eq!(s["rows_completed"], 2);
    for f in ["run.mcap", "trajectory.png", "states.png"] {
        assert!(out.join(f).metadata().unwrap().len() > 100, "{f} missing");
    }
    let stdout = String::from_utf8_lossy(&o.stdout);
    assert!(stdout.contains("rows completed   2 / 2"), "{stdout}");
}

#[test]
fn bad_arguments_are_clear_errors() {
    let o = Command::new(ROWPILOT)
        .args(["sim", "--field", "potato", "-q"])
        .output()
        .unwrap();
    assert!(!o.status.success());
    assert!(String::from_utf8_lossy(&o.stderr).contains("unknown field `potato`"));
    let o = Command::new(ROWPILOT)
        .args(["sim", "--robot", "/no/robot.urdf", "-q", "--no-record"])
        .output()
        .unwrap();
    assert!(!o.status.success());
    assert!(String::from_utf8_lossy(&o.stderr).contains("/no/robot.urdf"));
    let dir = tempfile::tempdir().unwrap();
    let bad = dir.path().join("bad.toml");
    std::fs::write(&bad, "[plants]\ngrowht = 1\n").unwrap();
    let o = Command::new(ROWPILOT)
        .args(["sim", "--field", bad.to_str().unwrap(), "-q"])
        .output()
        .unwrap();
    let e = String::from_utf8_lossy(&o.stderr);
    assert!(
        !o.status.success() && e.contains("bad.toml:2:1") && e.contains("plants.growht"),
        "{e}"
    );
    let o = Command::new(ROWPILOT)
        .args(["sim", "--speed", "-1", "-q"])
        .output()
        .unwrap();
    assert!(!o.status.success());
}
