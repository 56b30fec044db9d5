//! `rowpilot bench-vision`: per-stage timings of the thesis pipeline and of our detector on given frames, for
//! `tests/bench/vs_opencv.py`, which times OpenCV's equivalents on the same frames in the same run.
//!
//! Stages (thesis Fig. 5.13): warp to a bird's-eye view (640×480 → 640×480 with a fixed ground homography),
//! RGB→HSV + backprojection of a reference histogram, Otsu threshold, 5×5 closing, probabilistic Hough. Each is
//! timed as the median of `--runs` repetitions per frame, after one warm-up, with all buffers reused.

use clap::Args;
use nalgebra::Matrix3;
use rowpilot_vision::geometry::Homography;
use rowpilot_vision::histogram::HsHistogram;
use rowpilot_vision::hough::{Hough, HoughConfig};
use rowpilot_vision::plants::ExgGrid;
use rowpilot_vision::threshold::{fixed, otsu};
use rowpilot_vision::{GrayImage, Morphology, RgbView, VpConfig, VpDetector};
use std::path::PathBuf;
use std::time::Instant;

/// Arguments of `rowpilot bench-vision`.
#[derive(Args, Debug)]
pub struct BenchArgs {
    /// Frames (any size; resized to 640×480 by nearest neighbour before timing).
    #[arg(required = true)]
    pub frames: Vec<PathBuf>,
    /// Repetitions per frame and stage.
    #[arg(long, default_value_t = 20)]
    pub runs: usize,
}

/// The fixed bird's-eye homography (output → input) used by both sides of the comparison.
pub const WARP: [f64; 9] = [0.8, -0.35, 190.0, 0.0, 0.55, 215.0, 0.0, -0.0009, 1.0];

/// The JSON keys, in the order the timed intervals follow each other in a run.
const STAGES: [&str; 9] = [
    "warp",
    "hsv_backproject",
    "threshold",
    "close",
    "hough_p",
    "ours_total",
    "hsv_backproject_lut",
    "ours_learned_total",
    "ours_horizon_total",
];

fn median(v: &mut [f64]) -> f64 {
    v.sort_by(f64::total_cmp);
    v[v.len() / 2]
}

/// Runs the benchmark and prints one JSON object with the median milliseconds per stage.
pub fn run(a: &BenchArgs) -> Result<(), Box<dyn std::error::Error>> {
    let runs = a.runs.max(1);
    let h = Homography(Matrix3::from_row_slice(&WARP));
    let mut bp_lut = GrayImage::default();
    let (mut warped, mut bp, mut bin, mut closed) = (
        Vec::new(),
        GrayImage::default(),
        GrayImage::default(),
        GrayImage::default(),
    );
    let mut morph = Morphology::default();
    let mut hough = Hough::default();
    let mut segs = Vec::new();
    // Our detector with ExG evidence (the robot's), and with the learned evidence (the default on photos).
    let mut vp = VpDetector::new(VpConfig {
        evidence: rowpilot_vision::plants::Evidence::Exg,
        ..VpConfig::default()
    });
    // And as the robot's vision node runs it: V searched on the camera's horizon (`set_horizon`). These
    // frames have no calibration, so each frame's horizon is the image row through the V of the plane
    // search above (found outside the timing; a frame without one is timed on the plane): the cost of the
    // robot's path on real frames.
    let mut on_horizon = VpDetector::new(VpConfig {
        evidence: rowpilot_vision::plants::Evidence::Exg,
        ..VpConfig::default()
    });
    let mut learned = VpDetector::new(VpConfig {
        evidence: rowpilot_vision::plants::Evidence::Learned,
        ..VpConfig::default()
    });
    let hc = HoughConfig {
        theta_bins: 180,
        rho_res: 1.0,
        threshold: 50,
        min_length: 50.0,
        max_gap: 10.0,
        seed: 1,
    };
    let mut times: [Vec<f64>; STAGES.len()] = Default::default();
    for f in &a.frames {
        let img = rowpilot_nodes::camera::open_upright(f)
            .map_err(|e| format!("{}: {e}", f.display()))?
            .to_rgb8();
        let img = image::imageops::resize(&img, 640, 480, image::imageops::FilterType::Nearest);
        let view = RgbView::packed(img.as_raw(), 640, 480)?;
        // Reference histogram of the frame's green pixels (outside the timing, like the thesis's offline tool).
        let mut grid = ExgGrid::default();
        grid.compute(view, 1);
        let mut mask = GrayImage::default();
        grid.mask(grid.clone().otsu_threshold(10).unwrap_or(10), &mut mask);
        let hist = HsHistogram::from_masked(view, mask.view(), 30, 32).unwrap_or_else(|_| {
            let all = GrayImage {
                data: vec![255; 640 * 480],
                width: 640,
                height: 480,
            };
            HsHistogram::from_masked(view, all.view(), 30, 32).expect("non-empty")
        });
        // Its RGB lookup table, built once like the histogram itself.
        let lut = hist.lut();
        on_horizon.set_horizon(vp.detect(view).vanishing_point.map(|v| [0.0, 1.0, -v[1]]));
        let mut per: [Vec<f64>; STAGES.len()] = Default::default();
        for k in 0..=runs {
            let t0 = Instant::now();
            rowpilot_vision::warp::warp_rgb(view, &h, 640, 480, &mut warped);
            let t1 = Instant::now();
            let wv = RgbView::packed(&warped, 640, 480)?;
            hist.backproject(wv, &mut bp);
            let t2 = Instant::now();
            let hg = rowpilot_vision::threshold::histogram(bp.view());
            let t = otsu(&hg).unwrap_or(127) as u8;
            fixed(bp.view(), t, &mut bin);
            let t3 = Instant::now();
            morph.close(bin.view(), 5, 5, &mut closed);
            let t4 = Instant::now();
            hough.probabilistic(closed.view(), &hc, &mut segs);
            let t5 = Instant::now();
            std::hint::black_box(vp.detect(view));
            let t6 = Instant::now();
            lut.backproject(wv, &mut bp_lut);
            let t7 = Instant::now();
            std::hint::black_box(learned.detect(view));
            let t8 = Instant::now();
            std::hint::black_box(on_horizon.detect(view));
            let t9 = Instant::now();
            if k > 0 {
                for (i, (a, b)) in [
                    (t0, t1),
                    (t1, t2),
                    (t2, t3),
                    (t3, t4),
                    (t4, t5),
                    (t5, t6),
                    (t6, t7),
                    (t7, t8),
                    (t8, t9),
                ]
                .iter()
                .enumerate()
                {
                    per[i].push((*b - *a).as_secs_f64() * 1e3);
                }
            }
        }
        for (t, p) in times.iter_mut().zip(&mut per) {
            t.push(median(p));
        }
    }
    let mean = |v: &Vec<f64>| v.iter().sum::<f64>() / v.len() as f64;
    let obj: serde_json::Map<String, serde_json::Value> = STAGES
        .iter()
        .zip(times.iter())
        .map(|(n, t)| (n.to_string(), serde_json::json!(mean(t))))
        .collect();
    println!("{}", serde_json::Value::Object(obj));
    Ok(())
}
