//! Diagnostic: where our detector puts the vanishing point, and how its score compares with another point's.
//!
//!     cargo run --release -p rowpilot-vision --example vpdebug -- IMAGE VX VY
//!     cargo run --release -p rowpilot-vision --example vpdebug -- --list FILE   (lines "IMAGE VX VY")
//!
//! Prints, per image, `IMAGE found_vx found_vy score_at_found score_at_given` (found: `-` if no V was fitted),
//! as `tests/bench/crdld_vp_census.py` reads it.
use rowpilot_vision::{RgbView, VpConfig, VpDetector};

fn one(d: &mut VpDetector, path: &str, given: [f64; 2]) -> Result<String, String> {
    let img = image::open(path)
        .map_err(|e| format!("{path}: {e}"))?
        .to_rgb8();
    let (w, h) = (img.width() as usize, img.height() as usize);
    let v = RgbView::packed(img.as_raw(), w, h).map_err(|e| format!("{path}: {e}"))?;
    let det = d.detect(v);
    let at_given = d.score_at(v, given);
    Ok(match det.vanishing_point {
        Some(vp) => format!(
            "{path} {} {} {} {at_given}",
            vp[0],
            vp[1],
            d.score_at(v, vp)
        ),
        None => format!("{path} - - - {at_given}"),
    })
}

fn parse(line: &str) -> Result<(String, [f64; 2]), String> {
    let f: Vec<&str> = line.split_whitespace().collect();
    let num = |s: &str| {
        s.parse::<f64>()
            .map_err(|e| format!("{line:?}: {s:?}: {e}"))
    };
    match f.as_slice() {
        [p, x, y] => Ok((p.to_string(), [num(x)?, num(y)?])),
        _ => Err(format!("{line:?}: expected IMAGE VX VY")),
    }
}

fn main() {
    let a: Vec<String> = std::env::args().skip(1).collect();
    let jobs = match a.as_slice() {
        [flag, file] if flag == "--list" => std::fs::read_to_string(file)
            .map_err(|e| format!("{file}: {e}"))
            .and_then(|t| {
                t.lines()
                    .filter(|l| !l.trim().is_empty())
                    .map(parse)
                    .collect()
            }),
        [p, x, y] => parse(&format!("{p} {x} {y}")).map(|j| vec![j]),
        _ => Err("usage: vpdebug IMAGE VX VY | vpdebug --list FILE".into()),
    };
    let jobs = jobs.unwrap_or_else(|e| {
        eprintln!("vpdebug: {e}");
        std::process::exit(2)
    });
    let mut d = VpDetector::new(VpConfig::default());
    let mut failed = false;
    for (path, given) in jobs {
        match one(&mut d, &path, given) {
            Ok(line) => println!("{line}"),
            Err(e) => {
                eprintln!("vpdebug: {e}");
                failed = true;
            }
        }
    }
    std::process::exit(failed as i32);
}
