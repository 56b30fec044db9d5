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

/// The system as five processes over iceoryx2 in lock-step gives exactly the in-process run's results: the
/// simulator swaps processes, not code.
#[test]
fn launch_in_separate_processes_equals_the_in_process_run() {
    let dir = tempfile::tempdir().unwrap();
    let field = dir.path().join("small.toml");
    std::fs::write(
        &field,
        "name = \"small\"\nbeds = 2\nrow_length_m = 3.0\nheadland_m = 4.0\n",
    )
    .unwrap();
    let args = |cmd: &str, out: &str| {
        let mut v: Vec<String> = vec![cmd.into()];
        if cmd == "launch" {
            v.push("--sim".into());
        }
        v.extend(
            [
                "--field",
                field.to_str().unwrap(),
                "--seed",
                "4",
                "-q",
                "--out",
            ]
            .map(String::from),
        );
        v.push(dir.path().join(out).to_str().unwrap().into());
        v
    };
    let a = Command::new(ROWPILOT)
        .args(args("sim", "a"))
        .arg("--no-record")
        .output()
        .unwrap();
    assert!(a.status.success(), "{}", String::from_utf8_lossy(&a.stderr));
    let ns = format!("test-launch-{}", std::process::id());
    let b = Command::new(ROWPILOT)
        .args(args("launch", "b"))
        .args(["--ns", &ns])
        .output()
        .unwrap();
    assert!(b.status.success(), "{}", String::from_utf8_lossy(&b.stderr));
    let read = |d: &str| -> serde_json::Value {
        serde_json::from_str(
            &std::fs::read_to_string(dir.path().join(d).join("summary.json")).unwrap(),
        )
        .unwrap()
    };
    let (sa, sb) = (read("a"), read("b"));
    assert_eq!(sa["success"], true);
    for key in [
        "success",
        "rows_completed",
        "lateral_rms_m",
        "lateral_max_m",
        "heading_rms_rad",
        "crop_damage",
        "turns",
        "sim_time_s",
        "frames",
        "end_reason",
        "row_entries",
    ] {
        assert_eq!(
            sa[key], sb[key],
            "`{key}` differs between `rowpilot sim` and `rowpilot launch --sim`"
        );
    }
    let seq = |s: &serde_json::Value| {
        s["transitions"]
            .as_array()
            .unwrap()
            .iter()
            .map(|t| (t["to"].clone(), t["reason"].clone()))
            .collect::<Vec<_>>()
    };
    assert_eq!(seq(&sa), seq(&sb));
}

#[test]
fn replay_of_a_recording_matches_and_a_partial_recording_is_refused() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("run");
    // A short run (it does not finish the field, so it exits non-zero) recording every frame.
    let o = Command::new(ROWPILOT)
        .args([
            "sim",
            "--max-sim-s",
            "1.5",
            "-q",
            "--record-all-images",
            "--out",
            out.to_str().unwrap(),
        ])
        .output()
        .unwrap();
    assert!(
        out.join("run.mcap").exists(),
        "{}",
        String::from_utf8_lossy(&o.stderr)
    );
    let r = Command::new(ROWPILOT)
        .args(["replay", out.join("run.mcap").to_str().unwrap()])
        .output()
        .unwrap();
    let stdout = String::from_utf8_lossy(&r.stdout);
    assert!(
        r.status.success(),
        "{stdout}{}",
        String::from_utf8_lossy(&r.stderr)
    );
    assert!(stdout.contains(" 0 different"), "{stdout}");
    // Without every frame: a clear refusal.
    let out2 = dir.path().join("run2");
    Command::new(ROWPILOT)
        .args([
            "sim",
            "--max-sim-s",
            "1",
            "-q",
            "--out",
            out2.to_str().unwrap(),
        ])
        .output()
        .unwrap();
    let r = Command::new(ROWPILOT)
        .args(["replay", out2.join("run.mcap").to_str().unwrap()])
        .output()
        .unwrap();
    assert!(!r.status.success());
    assert!(String::from_utf8_lossy(&r.stderr).contains("--record-all-images"));
}
