//! The targets on whole simulated fields, in lock-step (deterministic), as `rowpilot sim` runs them:
//! every preset with both robots at 0.5 m/s, three seeds of `carrot` and one of each other preset.
//!
//! * every row followed to its end, no abort;
//! * lateral RMS against ground truth ≤ 1.0 cm on `carrot` and `lab`, ≤ 2.0 cm on `tiny`, `weedy`, `curved`
//!   (and `furrows`); heading RMS ≤ 0.5° on `carrot`;
//! * Asterix never damages a crop; Dogmatix's wheels neither (its centred caster rides on the middle row by
//!   design, thesis 7: counted, not a failure).
//!
//! The 20-seed sweep behind the README's table is `tests/bench/field_sweep.py`.

use rowpilot_nodes::nodes::VisionConfig;
use rowpilot_nodes::{RunConfig, run};
use rowpilot_sim::FieldSpec;

fn check(preset: &str, robot: &str, seed: u64) {
    let field = FieldSpec::preset(preset).unwrap();
    check_with(preset, robot, seed, VisionConfig::for_field(&field), 0.5);
}

fn check_with(preset: &str, robot: &str, seed: u64, vision: VisionConfig, speed_mps: f64) {
    let field = FieldSpec::preset(preset).unwrap();
    let mut config = RunConfig {
        robot: robot.into(),
        field_name: preset.into(),
        vision,
        field,
        seed,
        ..Default::default()
    };
    config.nav.speed_mps = speed_mps;
    let r = run(&config, &mut |_, _| {}, &|| false).unwrap();
    let (lat_cm, head_deg) = (100.0 * r.lateral_rms_m, r.heading_rms_rad.to_degrees());
    eprintln!(
        "{preset}/{robot}/seed {seed}: success {} rows {}/{} lateral {lat_cm:.2} cm heading {head_deg:.2}° \
         damage {} (caster {})",
        r.success, r.rows_completed, r.rows_total, r.crop_damage, r.crop_damage_caster
    );
    let what = format!("{preset}/{robot}/seed {seed}");
    assert!(
        r.success,
        "{what}: did not complete the field ({})",
        r.end_reason
    );
    assert_eq!(r.rows_completed, r.rows_total, "{what}");
    let lat_max = match preset {
        "carrot" | "lab" => 1.0,
        _ => 2.0,
    };
    assert!(
        lat_cm <= lat_max,
        "{what}: lateral RMS {lat_cm:.2} cm > {lat_max} cm"
    );
    if preset == "carrot" {
        assert!(head_deg <= 0.5, "{what}: heading RMS {head_deg:.2}° > 0.5°");
    }
    assert_eq!(
        r.crop_damage, r.crop_damage_caster,
        "{what}: a wheel ran over plants"
    );
    if robot == "asterix" {
        assert_eq!(r.crop_damage, 0, "{what}: Asterix damaged crops");
    }
}

#[test]
fn carrot_seed_1() {
    check("carrot", "dogmatix", 1);
    check("carrot", "asterix", 1);
}

#[test]
fn carrot_seed_2() {
    check("carrot", "dogmatix", 2);
    check("carrot", "asterix", 2);
}

#[test]
fn carrot_seed_3() {
    check("carrot", "dogmatix", 3);
    check("carrot", "asterix", 3);
}

#[test]
fn lab() {
    check("lab", "dogmatix", 4);
    check("lab", "asterix", 4);
}

#[test]
fn tiny() {
    check("tiny", "dogmatix", 4);
    check("tiny", "asterix", 4);
}

#[test]
fn weedy() {
    check("weedy", "dogmatix", 4);
    check("weedy", "asterix", 4);
}

#[test]
fn curved() {
    check("curved", "dogmatix", 4);
    check("curved", "asterix", 4);
}

#[test]
fn furrows() {
    check("furrows", "dogmatix", 4);
    check("furrows", "asterix", 4);
}

/// Thesis 8.3 with our detector on the dark-row evidence (8.1) instead of the seedlings' ExG, at the
/// configuration's 0.3 m/s: the robot must stop at each row's end although the bare soil beyond has texture.
/// Seed 1 is the run that drove on past the first row's end with C_o = 10 (1 of 3 rows); seed 8 without the
/// spacing window the run that followed the neighbouring furrow.
#[test]
fn furrows_on_dark_rows() {
    let field = FieldSpec::preset("furrows").unwrap();
    let mut vision = VisionConfig::for_field(&field);
    vision.vp.evidence = rowpilot_vision::plants::Evidence::DarkRows;
    check_with("furrows", "asterix", 1, vision.clone(), 0.3);
    check_with("furrows", "dogmatix", 2, vision.clone(), 0.3);
    // Without the spacing window (an operator who did not set it) Dogmatix's first measurement of the second
    // row was the headland's texture, and the gate refused the right row for the rest of it (12 cm on the
    // neighbouring furrow) until a young estimate was allowed to give way.
    let no_window = VisionConfig {
        row_spacing_m: None,
        ..vision
    };
    check_with("furrows", "dogmatix", 8, no_window, 0.3);
}
