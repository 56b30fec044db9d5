//! `rowpilot experiment <name>|all --out DIR [--quick]`: the thesis's experiments, written as CSV files, PNG
//! plots and a markdown report per experiment (`DIR/<name>/report.md`) plus an index (`DIR/README.md`).

use clap::Args;
use image::{Rgb, RgbImage};
use rowpilot_nodes::experiments::{ALL, Experiment, Plot, Series, run_experiment};
use std::fmt::Write as _;
use std::path::{Path, PathBuf};

/// `rowpilot experiment`.
#[derive(Args, Debug)]
pub struct ExperimentArgs {
    /// `6.1`, `6.2`, `6.3`, `6.4`, `6.5`, `8.3`, `fig8` or `all`.
    pub name: String,
    /// Output directory.
    #[arg(long)]
    pub out: PathBuf,
    /// Shorter runs (what CI uses).
    #[arg(long)]
    pub quick: bool,
}

const COLORS: [Rgb<u8>; 6] = [
    Rgb([30, 100, 220]),
    Rgb([220, 60, 30]),
    Rgb([20, 160, 60]),
    Rgb([150, 60, 190]),
    Rgb([235, 130, 20]),
    Rgb([90, 90, 90]),
];

fn put(img: &mut RgbImage, x: i64, y: i64, c: Rgb<u8>) {
    if x >= 0 && y >= 0 && (x as u32) < img.width() && (y as u32) < img.height() {
        img.put_pixel(x as u32, y as u32, c);
    }
}

fn segment(img: &mut RgbImage, a: (f64, f64), b: (f64, f64), c: Rgb<u8>) {
    let n = ((b.0 - a.0).abs().max((b.1 - a.1).abs()).ceil() as usize).max(1);
    for k in 0..=n {
        let t = k as f64 / n as f64;
        let (x, y) = (a.0 + t * (b.0 - a.0), a.1 + t * (b.1 - a.1));
        for (dx, dy) in [(0, 0), (1, 0), (0, 1)] {
            put(img, x.round() as i64 + dx, y.round() as i64 + dy, c);
        }
    }
}

/// y against x for several series, with reference lines; axes through zero when in range.
fn xy_plot(series: &[&Series], p: &Plot, path: &Path) -> Result<(), String> {
    let (w, h) = (900u32, 500u32);
    let mut img = RgbImage::from_pixel(w, h, Rgb([250, 248, 240]));
    let pts = |s: &Series| -> Vec<(f64, f64)> {
        s.data
            .iter()
            .filter_map(|r| Some((*r.get(p.x)?, *r.get(p.y)?)))
            .filter(|(a, b)| a.is_finite() && b.is_finite())
            .collect()
    };
    let all: Vec<(f64, f64)> = series.iter().flat_map(|s| pts(s)).collect();
    if all.is_empty() {
        return Err(format!("{}: nothing to plot", p.name));
    }
    let (mut x0, mut x1, mut y0, mut y1) = (f64::MAX, f64::MIN, f64::MAX, f64::MIN);
    for &(x, y) in all.iter().chain(
        p.hlines
            .iter()
            .map(|v| (all[0].0, *v))
            .collect::<Vec<_>>()
            .iter(),
    ) {
        x0 = x0.min(x);
        x1 = x1.max(x);
        y0 = y0.min(y);
        y1 = y1.max(y);
    }
    let (mx, my) = ((x1 - x0).max(1e-9) * 0.05, (y1 - y0).max(1e-9) * 0.08);
    let (x0, x1, y0, y1) = (x0 - mx, x1 + mx, y0 - my, y1 + my);
    let to = |x: f64, y: f64| {
        (
            (x - x0) / (x1 - x0) * (w - 1) as f64,
            (h - 1) as f64 - (y - y0) / (y1 - y0) * (h - 1) as f64,
        )
    };
    let grey = Rgb([200, 200, 200]);
    if y0 < 0.0 && y1 > 0.0 {
        segment(&mut img, to(x0, 0.0), to(x1, 0.0), grey);
    }
    if x0 < 0.0 && x1 > 0.0 {
        segment(&mut img, to(0.0, y0), to(0.0, y1), grey);
    }
    for &v in &p.hlines {
        let (a, b) = (to(x0, v), to(x1, v));
        let mut x = a.0;
        while x < b.0 {
            segment(
                &mut img,
                (x, a.1),
                ((x + 6.0).min(b.0), a.1),
                Rgb([120, 120, 120]),
            );
            x += 12.0;
        }
    }
    for (i, s) in series.iter().enumerate() {
        let c = COLORS[i % COLORS.len()];
        for pair in pts(s).windows(2) {
            segment(
                &mut img,
                to(pair[0].0, pair[0].1),
                to(pair[1].0, pair[1].1),
                c,
            );
        }
    }
    img.save(path)
        .map_err(|e| format!("{}: {e}", path.display()))
}

fn write_csv(s: &Series, path: &Path) -> Result<(), String> {
    let mut out = s.columns.join(",");
    out.push('\n');
    for r in &s.data {
        let cells: Vec<String> = r.iter().map(|v| format!("{v}")).collect();
        out.push_str(&cells.join(","));
        out.push('\n');
    }
    std::fs::write(path, out).map_err(|e| format!("{}: {e}", path.display()))
}

fn color_name(i: usize) -> &'static str {
    ["blue", "red", "green", "purple", "orange", "grey"][i % 6]
}

fn write_experiment(e: &Experiment, dir: &Path) -> Result<String, String> {
    std::fs::create_dir_all(dir).map_err(|err| format!("{}: {err}", dir.display()))?;
    let mut md = String::new();
    let _ = writeln!(md, "# {} — {}\n", e.name, e.title);
    for t in &e.tables {
        let _ = writeln!(md, "**{}**\n", t.title);
        let _ = writeln!(md, "| {} |", t.columns.join(" | "));
        let _ = writeln!(md, "|{}|", vec!["---"; t.columns.len()].join("|"));
        for r in &t.rows {
            let _ = writeln!(md, "| {} |", r.join(" | "));
        }
        md.push('\n');
    }
    for s in &e.series {
        write_csv(s, &dir.join(format!("{}.csv", s.name)))?;
    }
    for (rel, bytes) in &e.files {
        let path = dir.join(rel);
        if let Some(parent) = path.parent() {
            std::fs::create_dir_all(parent)
                .map_err(|err| format!("{}: {err}", parent.display()))?;
        }
        std::fs::write(&path, bytes).map_err(|err| format!("{}: {err}", path.display()))?;
    }
    for p in &e.plots {
        let ss: Vec<&Series> = p.series.iter().filter_map(|&i| e.series.get(i)).collect();
        xy_plot(&ss, p, &dir.join(format!("{}.png", p.name)))?;
        let legend: Vec<String> = ss
            .iter()
            .enumerate()
            .map(|(i, s)| format!("{} = `{}.csv`", color_name(i), s.name))
            .collect();
        let _ = writeln!(
            md,
            "![{}]({}.png)\n\n{} ({}).\n",
            p.caption,
            p.name,
            p.caption,
            legend.join(", ")
        );
    }
    for (label, spec, report) in &e.runs {
        let field = rowpilot_sim::Field::generate(spec, report.seed, 1.0);
        let stem = format!("trajectory_{}", label.replace(' ', "_").to_lowercase());
        // The field's beds depend on the robot's track: regenerate with the robot's, when it loads.
        let field = match rowpilot_sim::load_robot(&report.robot) {
            Ok(m) => rowpilot_sim::Field::generate(spec, report.seed, m.geometry().track_m),
            Err(_) => field,
        };
        crate::plot::trajectory(&field, &report.samples, &dir.join(format!("{stem}.png")))
            .map_err(|err| err.to_string())?;
        crate::plot::states(
            &report.samples,
            &dir.join(format!(
                "states_{}.png",
                label.replace(' ', "_").to_lowercase()
            )),
        )
        .map_err(|err| err.to_string())?;
        let _ = writeln!(
            md,
            "![{label}: trajectory coloured by state]({stem}.png)\n\n{label}: trajectory coloured by state (grey 1 \
             start, blue 2 follow, orange 3 turn, purple 4 detect new row); `states_{}.png`: state over time.\n",
            label.replace(' ', "_").to_lowercase()
        );
    }
    for n in &e.notes {
        let _ = writeln!(md, "> {n}\n");
    }
    let path = dir.join("report.md");
    std::fs::write(&path, &md).map_err(|err| format!("{}: {err}", path.display()))?;
    Ok(md)
}

/// Run and write.
pub fn run(a: &ExperimentArgs) -> Result<(), String> {
    let names: Vec<&str> = if a.name == "all" {
        ALL.to_vec()
    } else if ALL.contains(&a.name.as_str()) {
        vec![a.name.as_str()]
    } else {
        return Err(format!(
            "unknown experiment `{}` (known: {}, all)",
            a.name,
            ALL.join(", ")
        ));
    };
    std::fs::create_dir_all(&a.out).map_err(|e| format!("{}: {e}", a.out.display()))?;
    let mut index = String::from(
        "# rowpilot experiments\n\nThe thesis's chapter 6 and its appended paper, reproduced (`rowpilot experiment all`).\n\n",
    );
    for n in names {
        let t0 = std::time::Instant::now();
        eprintln!("experiment {n} …");
        let e = run_experiment(n, a.quick).map_err(|err| format!("experiment {n}: {err}"))?;
        let dir = a.out.join(n.replace('.', "_"));
        let md = write_experiment(&e, &dir)?;
        eprintln!(
            "experiment {n}: {:.1} s → {}",
            t0.elapsed().as_secs_f64(),
            dir.join("report.md").display()
        );
        let _ = writeln!(
            index,
            "- [{} — {}]({}/report.md)",
            e.name,
            e.title,
            n.replace('.', "_")
        );
        println!("{md}");
    }
    std::fs::write(a.out.join("README.md"), index).map_err(|e| e.to_string())?;
    Ok(())
}
