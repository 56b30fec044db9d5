//! `rowpilot sim` (and `rowpilot` with no arguments): the whole system drives a simulated field in lock-step
//! and reports. Writes `summary.json`, `run.mcap`, `trajectory.png` and `states.png` to `--out`.

use crate::config::SystemConfig;
use std::io::Write;
use std::path::PathBuf;
use std::sync::atomic::{AtomicBool, Ordering};

/// Options of a simulated field run.
#[derive(clap::Args, Debug, Clone)]
pub struct SimArgs {
    /// Robot: dogmatix, asterix or a URDF file.
    #[arg(long, default_value = "dogmatix")]
    pub robot: String,
    /// Field: carrot, lab, tiny, weedy, curved, furrows or a TOML file.
    #[arg(long, default_value = "carrot")]
    pub field: String,
    /// Seed of the field and the sensor noise.
    #[arg(long, default_value_t = 1)]
    pub seed: u64,
    /// Forward speed while following (m/s); default from the configuration (0.3).
    #[arg(long)]
    pub speed: Option<f64>,
    /// Output directory (default runs/TIMESTAMP/).
    #[arg(long)]
    pub out: Option<PathBuf>,
    /// Do not write run.mcap.
    #[arg(long)]
    pub no_record: bool,
    /// Do not tell the state machine how many rows there are (the thesis's behaviour: after the last turn it
    /// searches, then stops on the search timeout).
    #[arg(long)]
    pub rows_unknown: bool,
    /// Longest simulated time (s).
    #[arg(long, default_value_t = 1800.0)]
    pub max_sim_s: f64,
    /// No progress bar.
    #[arg(long, short)]
    pub quiet: bool,
    /// Record every camera frame (large: ~0.9 MB per frame), so that `rowpilot replay` can re-run the nodes.
    #[arg(long)]
    pub record_all_images: bool,
}

impl Default for SimArgs {
    fn default() -> Self {
        SimArgs {
            robot: "dogmatix".into(),
            field: "carrot".into(),
            seed: 1,
            speed: None,
            out: None,
            no_record: false,
            rows_unknown: false,
            max_sim_s: 1800.0,
            quiet: false,
            record_all_images: false,
        }
    }
}

static STOP: AtomicBool = AtomicBool::new(false);

extern "C" fn on_signal(_: libc::c_int) {
    STOP.store(true, Ordering::SeqCst);
}

fn timestamp_dir() -> PathBuf {
    let secs = std::time::SystemTime::now()
        .duration_since(std::time::UNIX_EPOCH)
        .map(|d| d.as_secs())
        .unwrap_or(0);
    // UTC date-time from the epoch seconds (civil-from-days).
    let (days, rem) = (secs / 86_400, secs % 86_400);
    let z = days as i64 + 719_468;
    let era = z.div_euclid(146_097);
    let doe = z - era * 146_097;
    let yoe = (doe - doe / 1460 + doe / 36_524 - doe / 146_096) / 365;
    let doy = doe - (365 * yoe + yoe / 4 - yoe / 100);
    let mp = (5 * doy + 2) / 153;
    let d = doy - (153 * mp + 2) / 5 + 1;
    let m = if mp < 10 { mp + 3 } else { mp - 9 };
    let y = yoe + era * 400 + (m <= 2) as i64;
    PathBuf::from(format!(
        "runs/{y:04}{m:02}{d:02}-{:02}{:02}{:02}",
        rem / 3600,
        rem / 60 % 60,
        rem % 60
    ))
}

/// The vision configuration of a simulated run: the user's `[vision]` with what the simulator knows about
/// the field filled in where the file leaves it open (the seeder's row spacing; the lab's tape histogram
/// when the evidence is `histogram` and no file is given), or without a `[vision]` section the field's
/// defaults (`VisionConfig::for_field`). A file that sets `[vision.vp] evidence = "dark_rows"` for the
/// furrows means the rest as usual: without the spacing window Dogmatix once followed a neighbouring furrow.
fn vision_for(
    user: Option<&rowpilot_nodes::nodes::VisionConfig>,
    field: &rowpilot_sim::FieldSpec,
) -> rowpilot_nodes::nodes::VisionConfig {
    use rowpilot_vision::plants::Evidence;
    let defaults = rowpilot_nodes::nodes::VisionConfig::for_field(field);
    let Some(user) = user else {
        return defaults;
    };
    let mut v = user.clone();
    v.row_spacing_m = v.row_spacing_m.or(defaults.row_spacing_m);
    let wants_histogram =
        v.vp.evidence == Evidence::Histogram || v.thesis.evidence == Evidence::Histogram;
    if v.histogram_data.is_none() && wants_histogram {
        v.histogram_data = defaults.histogram_data;
    }
    v
}

/// The run configuration the arguments and the system configuration describe (identical in every process of a
/// launch).
pub fn run_config(
    args: &SimArgs,
    cfg: &SystemConfig,
) -> Result<rowpilot_nodes::RunConfig, Box<dyn std::error::Error>> {
    let field = rowpilot_sim::FieldSpec::from_name_or_path(&args.field)?;
    let mut nav = cfg.nav;
    if let Some(s) = args.speed {
        if !(s.is_finite() && s > 0.0 && s <= 2.0) {
            return Err(format!("--speed must be in (0, 2] m/s, got {s}").into());
        }
        nav.speed_mps = s;
    }
    if !(args.max_sim_s.is_finite() && args.max_sim_s > 0.0) {
        return Err(format!("--max-sim-s must be > 0, got {}", args.max_sim_s).into());
    }
    rowpilot_sim::load_robot(&args.robot)?;
    let vision = vision_for(cfg.vision.as_ref(), &field);
    Ok(rowpilot_nodes::RunConfig {
        robot: args.robot.clone(),
        field_name: field.name.clone(),
        field,
        seed: args.seed,
        filter: cfg.filter.clone(),
        odometry: cfg.odometry,
        nav,
        rows_known: !args.rows_unknown,
        max_sim_s: args.max_sim_s,
        vision,
        ..Default::default()
    })
}

/// Install the Ctrl-C / SIGTERM flag.
pub fn install_signals() {
    // SAFETY: installing a handler that only stores to an atomic is async-signal-safe.
    unsafe {
        libc::signal(libc::SIGINT, on_signal as *const () as libc::sighandler_t);
        libc::signal(libc::SIGTERM, on_signal as *const () as libc::sighandler_t);
    }
}

/// True after Ctrl-C or SIGTERM.
pub fn stopped() -> bool {
    STOP.load(Ordering::Relaxed)
}

/// Run and report; returns an error if the run could not start, and `Ok(false)` when it did not complete.
pub fn run(args: &SimArgs, cfg: &SystemConfig) -> Result<bool, Box<dyn std::error::Error>> {
    let mut config = run_config(args, cfg)?;
    let out = args.out.clone().unwrap_or_else(timestamp_dir);
    std::fs::create_dir_all(&out)
        .map_err(|e| format!("{}: cannot create the output directory: {e}", out.display()))?;
    config.record = (!args.no_record).then(|| out.join("run.mcap"));
    config.record_all_images = args.record_all_images;
    install_signals();
    if !args.quiet {
        eprintln!(
            "rowpilot: {} in the `{}` field (seed {}), output in {}",
            args.robot,
            config.field_name,
            args.seed,
            out.display()
        );
    }
    let quiet = args.quiet;
    let mut progress = |f: f64, t: f64| {
        if !quiet {
            let n = (f * 40.0).round() as usize;
            eprint!(
                "\r[{}{}] {:3.0} %  t = {:6.1} s",
                "#".repeat(n),
                " ".repeat(40 - n.min(40)),
                f * 100.0,
                t
            );
            let _ = std::io::stderr().flush();
        }
    };
    let report = rowpilot_nodes::run(&config, &mut progress, &stopped)?;
    if !quiet {
        eprintln!();
    }
    write_report(&report, &config, &out, !args.no_record)
}

/// Write `summary.json` and the plots to `out` and print the summary; returns the run's success.
pub fn write_report(
    report: &rowpilot_nodes::Report,
    config: &rowpilot_nodes::RunConfig,
    out: &std::path::Path,
    recorded: bool,
) -> Result<bool, Box<dyn std::error::Error>> {
    std::fs::write(
        out.join("summary.json"),
        serde_json::to_string_pretty(report)? + "\n",
    )?;
    let track = rowpilot_sim::load_robot(&config.robot)?.geometry().track_m;
    let f = rowpilot_sim::Field::generate(&config.field, config.seed, track);
    crate::plot::trajectory(&f, &report.samples, &out.join("trajectory.png"))?;
    crate::plot::states(&report.samples, &out.join("states.png"))?;
    println!("robot            {}", report.robot);
    println!("field            {} (seed {})", report.field, report.seed);
    println!("success          {}", report.success);
    println!(
        "rows completed   {} / {}",
        report.rows_completed, report.rows_total
    );
    println!(
        "lateral error    RMS {:.2} cm, mean {:.2} cm, max {:.2} cm (while following, ground truth)",
        report.lateral_rms_m * 100.0,
        report.lateral_mean_m * 100.0,
        report.lateral_max_m * 100.0
    );
    println!(
        "heading error    RMS {:.2}°",
        report.heading_rms_rad.to_degrees()
    );
    println!(
        "crop damage      {} of {} plants ({} under the caster)",
        report.crop_damage, report.crop_plants, report.crop_damage_caster
    );
    println!("turns            {}", report.turns);
    println!("ended            {}", report.end_reason);
    println!(
        "time             {:.1} s simulated in {:.1} s (RTF {:.1}); vision {:.2} ms/frame",
        report.sim_time_s, report.wall_time_s, report.rtf, report.vision_ms_mean
    );
    println!(
        "output           {}/{{summary.json, {}trajectory.png, states.png}}",
        out.display(),
        if recorded { "run.mcap, " } else { "" }
    );
    Ok(report.success)
}

#[cfg(test)]
mod tests {
    use super::*;
    use rowpilot_sim::FieldSpec;

    #[test]
    fn a_vision_section_keeps_what_the_simulator_knows_about_the_field() {
        let furrows = FieldSpec::preset("furrows").unwrap();
        let mut user = rowpilot_nodes::nodes::VisionConfig::default();
        user.vp.evidence = rowpilot_vision::plants::Evidence::DarkRows;
        let v = vision_for(Some(&user), &furrows);
        assert_eq!(v.row_spacing_m, Some(furrows.row_spacing_m));
        assert_eq!(v.vp.evidence, rowpilot_vision::plants::Evidence::DarkRows);
        // A spacing in the file wins, also 0 (unknown: no spacing window).
        for s in [0.3, 0.0] {
            user.row_spacing_m = Some(s);
            assert_eq!(vision_for(Some(&user), &furrows).row_spacing_m, Some(s));
        }
        // The lab's tape: the embedded histogram when the file asks for histogram evidence without one.
        let lab = FieldSpec::preset("lab").unwrap();
        let mut user = rowpilot_nodes::nodes::VisionConfig::default();
        assert!(vision_for(Some(&user), &lab).histogram_data.is_none());
        user.vp.evidence = rowpilot_vision::plants::Evidence::Histogram;
        assert!(vision_for(Some(&user), &lab).histogram_data.is_some());
        // No section: the field's defaults.
        assert_eq!(
            vision_for(None, &furrows),
            rowpilot_nodes::nodes::VisionConfig::for_field(&furrows)
        );
    }
}
