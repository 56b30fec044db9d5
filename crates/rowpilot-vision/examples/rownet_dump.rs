//! Diagnostic: the learned row evidence of an image, as a PGM of its cells (0–255), for
//! `tests/bench/rownet_vs_torch.py`, which compares it with the PyTorch net the weights came from.
//!
//!     cargo run --release -p rowpilot-vision --example rownet_dump -- IMAGE OUT.pgm [CELL]
//!
//! CELL defaults to a 128th of the shorter image side, as the detector's default grid. `ROWNET_FILES=A,B`
//! runs those weight files (an ensemble) instead of the embedded nets. With `ROWNET_REPS=N`
//! in the environment it also runs the net N more times and prints the median time per run (ms) to stderr.
//! `ROWNET_RECTIFIED=VX,VY[,SCALE]` writes the rectified pass's evidence instead (`RowNet::run_rectified`
//! about that vanishing point, px, zoomed out by SCALE about the image centre as `[vp] rectified_spacing`
//! does, with the embedded `rownet_rectified.bin` or `ROWNET_RECTIFIED_FILE`; `ROWNET_REPS` then times that
//! pass).
use rowpilot_vision::RgbView;
use rowpilot_vision::rownet::{Ensemble, RowNet};

fn run(args: &[String]) -> Result<(), String> {
    let [input, output, rest @ ..] = args else {
        return Err("usage: rownet_dump IMAGE OUT.pgm [CELL]".into());
    };
    let img = image::open(input)
        .map_err(|e| format!("{input}: {e}"))?
        .to_rgb8();
    let (w, h) = (img.width() as usize, img.height() as usize);
    let view = RgbView::packed(img.as_raw(), w, h).map_err(|e| format!("{input}: {e}"))?;
    let cell = match rest {
        [] => (w.min(h) / 128).max(1),
        [c, ..] => c.parse().map_err(|e| format!("CELL {c:?}: {e}"))?,
    };
    // ROWNET_FILES=a.bin,b.bin: other weight files instead of the embedded nets.
    let files: Vec<(String, Vec<u8>)> = match std::env::var("ROWNET_FILES") {
        Ok(list) => list
            .split(',')
            .map(|f| {
                std::fs::read(f)
                    .map(|b| (f.to_string(), b))
                    .map_err(|e| format!("{f}: {e}"))
            })
            .collect::<Result<_, _>>()?,
        Err(_) => Vec::new(),
    };
    let other;
    let weights = if files.is_empty() {
        Ensemble::embedded()?
    } else {
        let named: Vec<(&str, &[u8])> = files
            .iter()
            .map(|(n, b)| (n.as_str(), b.as_slice()))
            .collect();
        other = Ensemble::from_files(&named)?;
        &other
    };
    let mut out = Vec::new();
    let mut net = RowNet::default();
    if !net.run(weights, view, cell, &mut out) {
        eprintln!("{input}: nothing to see (one colour, or too small for the net): all cells 0");
    }
    if let Some(ms) = median_ms(|| {
        std::hint::black_box(net.run(weights, view, cell, &mut out));
    })? {
        eprintln!("{input}: {ms:.3} ms per run (median)");
    }
    let (gw, gh) = (w / cell, h / cell);
    if let Ok(v) = std::env::var("ROWNET_RECTIFIED") {
        let vp: Vec<f64> = v
            .split(',')
            .map(|x| {
                x.trim()
                    .parse()
                    .map_err(|e| format!("ROWNET_RECTIFIED {v:?}: {e}"))
            })
            .collect::<Result<_, _>>()?;
        let (vx, vy, scale) = match vp[..] {
            [vx, vy] => (vx, vy, 1.0),
            [vx, vy, s] => (vx, vy, s),
            _ => return Err(format!("ROWNET_RECTIFIED {v:?}: expected VX,VY[,SCALE]")),
        };
        let rect_file;
        let rect = match std::env::var("ROWNET_RECTIFIED_FILE") {
            Ok(f) => {
                let b = std::fs::read(&f).map_err(|e| format!("{f}: {e}"))?;
                rect_file = Ensemble::from_files(&[(f.as_str(), b.as_slice())])?;
                &rect_file
            }
            Err(_) => Ensemble::embedded_rectified()?,
        };
        let frame = rowpilot_vision::rownet::Rectification::new([vx, vy], h as f64 - 1.0)
            .zoomed((w as f64 - 1.0) / 2.0, scale);
        let mut rout = Vec::new();
        if !net.run_rectified(rect, &frame, gw, gh, &mut rout) {
            eprintln!("{input}: the rectified pass did not run: all cells 0");
        }
        if let Some(ms) = median_ms(|| {
            std::hint::black_box(net.run_rectified(rect, &frame, gw, gh, &mut rout));
        })? {
            eprintln!("{input}: rectified pass {ms:.3} ms (median)");
        }
        out = rout;
    }
    let mut pgm = format!("P5\n{gw} {gh}\n255\n").into_bytes();
    pgm.extend(out.iter().map(|&v| v.clamp(0, 255) as u8));
    std::fs::write(output, pgm).map_err(|e| format!("{output}: {e}"))
}

/// With `ROWNET_REPS=N` in the environment, the median time of N runs of `f` (ms); `None` without it.
fn median_ms(mut f: impl FnMut()) -> Result<Option<f64>, String> {
    let Ok(reps) = std::env::var("ROWNET_REPS") else {
        return Ok(None);
    };
    let reps: usize = reps
        .parse()
        .map_err(|e| format!("ROWNET_REPS {reps:?}: {e}"))?;
    let mut ms: Vec<f64> = (0..reps.max(1))
        .map(|_| {
            let t = std::time::Instant::now();
            f();
            t.elapsed().as_secs_f64() * 1e3
        })
        .collect();
    ms.sort_by(f64::total_cmp);
    Ok(Some(ms[ms.len() / 2]))
}

fn main() {
    let args: Vec<String> = std::env::args().skip(1).collect();
    if let Err(e) = run(&args) {
        eprintln!("rownet_dump: {e}");
        std::process::exit(2);
    }
}
