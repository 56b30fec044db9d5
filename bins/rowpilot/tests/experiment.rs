//! `rowpilot experiment all --quick`: every experiment runs, writes its report, CSV files and plots, and the
//! numbers that the thesis states are reproduced.

use std::process::Command;

const ROWPILOT: &str = env!("CARGO_BIN_EXE_rowpilot");

/// The table rows of a report whose first cell starts with `first` (cells trimmed).
fn rows(report: &str, first: &str) -> Vec<Vec<String>> {
    report
        .lines()
        .filter(|l| l.starts_with('|'))
        .map(|l| {
            l.trim_matches('|')
                .split('|')
                .map(|c| c.trim().to_string())
                .collect::<Vec<_>>()
        })
        .filter(|r| r.first().is_some_and(|c| c.starts_with(first)))
        .collect()
}

fn num(s: &str) -> f64 {
    s.parse().unwrap_or_else(|_| panic!("not a number: {s}"))
}

#[test]
fn every_experiment_runs_and_reproduces_the_thesis() {
    let dir = tempfile::tempdir().unwrap();
    let o = Command::new(ROWPILOT)
        .args([
            "experiment",
            "all",
            "--quick",
            "--out",
            dir.path().to_str().unwrap(),
        ])
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let index = std::fs::read_to_string(dir.path().join("README.md")).unwrap();
    for sub in [
        "6_1",
        "6_2",
        "6_3",
        "6_4",
        "6_5",
        "8_3",
        "fig8",
        "sim-vs-real",
    ] {
        let d = dir.path().join(sub);
        let report = std::fs::read_to_string(d.join("report.md")).unwrap();
        assert!(index.contains(&format!("{sub}/report.md")));
        assert!(report.contains("|---|"), "{sub}: no table");
        // Every image the report links exists.
        for link in report.split("](").skip(1) {
            let file = link.split(')').next().unwrap();
            assert!(d.join(file).exists(), "{sub}: {file} missing");
        }
    }
    let r61 = std::fs::read_to_string(dir.path().join("6_1/report.md")).unwrap();
    for r in rows(&r61, "(0, 0, 0)") {
        // Approach angle sin⁻¹(k₂) = 15.07° while far; overshoot about 2 cm.
        assert!((14.0..16.5).contains(&num(&r[2])), "{r:?}");
        assert!(num(&r[4]) < 2.5, "{r:?}");
    }
    assert!(
        std::fs::read_to_string(dir.path().join("6_1/fig6_1_kinematic.csv"))
            .unwrap()
            .starts_with("t_s,x_m,y_m")
    );
    let r62 = std::fs::read_to_string(dir.path().join("6_2/report.md")).unwrap();
    let table61 = rows(&r62, "(0,");
    assert_eq!(table61.len(), 6, "{table61:?}");
    for r in &table61 {
        // Better than the thesis's up to 7.4 cm and 1.4°: within 1 cm and 0.5°.
        assert!(num(&r[2]) < 0.5 && num(&r[4]) < 1.0, "{r:?}");
    }
    for r in rows(&r62, "dogmatix")
        .iter()
        .chain(rows(&r62, "asterix").iter())
    {
        // Following the line with the camera: on it at the end.
        assert!(num(&r[3]) < 3.0, "{r:?}");
    }
    let r64 = std::fs::read_to_string(dir.path().join("6_4/report.md")).unwrap();
    for r in rows(&r64, "Method").iter().chain(rows(&r64, "ours").iter()) {
        assert_eq!(r[2], "yes", "{r:?}");
        assert!(
            num(&r[3]) < 2.0,
            "with the Kalman filter every detector follows the row: {r:?}"
        );
    }
    let r65 = std::fs::read_to_string(dir.path().join("6_5/report.md")).unwrap();
    let dog = &rows(&r65, "dogmatix")[0];
    assert!(dog[7].starts_with("1 2 3 4 1 2"), "{dog:?}");
    // 8.3 (Fig. 8.7): on the field without visible plants, Method 2 on the dark-row evidence with the
    // Kalman filter completes the field.
    let r83 = std::fs::read_to_string(dir.path().join("8_3/report.md")).unwrap();
    let m2 = rows(&r83, "asterix")
        .into_iter()
        .find(|r| r[1] == "Method 2")
        .expect("an Asterix Method 2 row");
    assert_eq!(m2[4], "yes", "{m2:?}");
    assert!(num(&m2[6]) < 2.0, "{m2:?}");
    // Sim versus real: every preset's frames, ground-truth labels and predictions in CRDLD's layout, and
    // our detector finds the centre row of rendered carrot and lab frames.
    let svr = dir.path().join("sim-vs-real");
    for preset in ["carrot", "lab", "tiny", "weedy", "curved", "furrows"] {
        for (sub, ext) in [("images", "png"), ("label", "png"), ("pred", "json")] {
            assert!(
                svr.join(format!("{preset}/{sub}/0.{ext}")).exists(),
                "{preset}/{sub}"
            );
        }
    }
    let pred: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(svr.join("carrot/pred/0.json")).unwrap())
            .unwrap();
    assert_eq!(pred["width"], 512);
    let rsv = std::fs::read_to_string(svr.join("report.md")).unwrap();
    for preset in ["carrot", "lab"] {
        let r = &rows(&rsv, preset)[0];
        assert!(num(&r[2]) >= 66.0, "{preset}: success {r:?}");
    }
    let r8 = std::fs::read_to_string(dir.path().join("fig8/report.md")).unwrap();
    let kin = &rows(&r8, "kinematic")[0];
    let ada = &rows(&r8, "adaptive dynamic")[0];
    assert!(
        num(&ada[2]) < num(&kin[2]),
        "adaptive beats kinematic on slow motors: {ada:?} {kin:?}"
    );
}

#[test]
fn unknown_experiment_is_a_clear_error() {
    let dir = tempfile::tempdir().unwrap();
    let o = Command::new(ROWPILOT)
        .args(["experiment", "6.9", "--out", dir.path().to_str().unwrap()])
        .output()
        .unwrap();
    assert_eq!(o.status.code(), Some(1));
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(
        err.contains("unknown experiment `6.9`") && err.contains("6.1"),
        "{err}"
    );
}
