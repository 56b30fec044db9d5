//! Per-stage and whole-detector timings on a 640×480 synthetic field frame (`cargo bench -p rowpilot-vision`).
//! For the side-by-side comparison with OpenCV on real frames see `tests/bench/vs_opencv.py`.

use criterion::{Criterion, criterion_group, criterion_main};
use nalgebra::Matrix3;
use rowpilot_vision::geometry::Homography;
use rowpilot_vision::histogram::HsHistogram;
use rowpilot_vision::hough::{Hough, HoughConfig};
use rowpilot_vision::plants::Evidence;
use rowpilot_vision::{
    Detection, GrayImage, Morphology, RgbView, ThesisConfig, ThesisDetector, ThesisMethod,
    VpConfig, VpDetector,
};

fn frame(w: usize, h: usize) -> Vec<u8> {
    let mut img = vec![0u8; w * h * 3];
    for y in 0..h {
        for x in 0..w {
            let t = (y as f64 + 150.0) / (h as f64 + 150.0);
            let green = [0.2, 0.5, 0.8].iter().any(|f| {
                let xr = w as f64 / 2.0 + (f * w as f64 - w as f64 / 2.0) * t;
                (x as f64 - xr).abs() < 3.0 + 10.0 * t && (y / 7) % 3 != 0
            });
            let o = (y * w + x) * 3;
            let n = ((x * 7 + y * 13) % 17) as u8;
            let px: [u8; 3] = if green {
                [50, 150, 40]
            } else {
                [115 + n, 100 + n, 85 + n]
            };
            img[o..o + 3].copy_from_slice(&px);
        }
    }
    img
}

fn stages(c: &mut Criterion) {
    let (w, h) = (640, 480);
    let data = frame(w, h);
    let img = RgbView::packed(&data, w, h).unwrap();
    let mut g = c.benchmark_group("vision_640x480");
    let mut vp = VpDetector::new(VpConfig {
        evidence: Evidence::Exg,
        ..VpConfig::default()
    });
    let mut out = Detection::default();
    g.bench_function("ours_detect", |b| b.iter(|| vp.detect_into(img, &mut out)));
    // The learned evidence (rownet) alone.
    let mut learned = VpDetector::new(VpConfig {
        evidence: Evidence::Learned,
        ..VpConfig::default()
    });
    g.bench_function("ours_learned_detect", |b| {
        b.iter(|| learned.detect_into(img, &mut out))
    });
    // The default on photos of an unknown camera (`exg_or_learned`) at its worst: ExG's detection not trusted,
    // so both evidences run (on this clean frame the default itself keeps ExG: `ours_detect`'s time).
    let mut both = VpDetector::new(VpConfig {
        evidence: Evidence::ExgOrLearned,
        exg_trust: [0.0, 0.0, -1.0],
        exg_max_cover: f64::INFINITY,
        ..VpConfig::default()
    });
    g.bench_function("ours_exg_then_learned_detect", |b| {
        b.iter(|| both.detect_into(img, &mut out))
    });
    for (name, m) in [
        ("method1", ThesisMethod::Method1),
        ("method2", ThesisMethod::Method2),
    ] {
        let mut d = ThesisDetector::new(m, ThesisConfig::default());
        g.bench_function(name, |b| b.iter(|| d.detect(img)));
    }
    let hmat = Homography(Matrix3::new(
        0.8, -0.35, 190.0, 0.0, 0.55, 215.0, 0.0, -0.0009, 1.0,
    ));
    let mut warped = Vec::new();
    g.bench_function("warp", |b| {
        b.iter(|| rowpilot_vision::warp::warp_rgb(img, &hmat, w, h, &mut warped))
    });
    let all = GrayImage {
        data: vec![255; w * h],
        width: w,
        height: h,
    };
    let hist = HsHistogram::from_masked(img, all.view(), 30, 32).unwrap();
    let mut bp = GrayImage::default();
    g.bench_function("hsv_backproject", |b| {
        b.iter(|| hist.backproject(img, &mut bp))
    });
    // The later stages' inputs, computed here so that each bench can be run alone.
    hist.backproject(img, &mut bp);
    let mut bin = GrayImage::default();
    rowpilot_vision::threshold::fixed(bp.view(), 127, &mut bin);
    let mut m = Morphology::default();
    let mut closed = GrayImage::default();
    g.bench_function("close_5x5", |b| {
        b.iter(|| m.close(bin.view(), 5, 5, &mut closed))
    });
    m.close(bin.view(), 5, 5, &mut closed);
    let mut hough = Hough::default();
    let mut segs = Vec::new();
    let hc = HoughConfig {
        threshold: 50,
        min_length: 50.0,
        max_gap: 10.0,
        ..Default::default()
    };
    g.bench_function("hough_p", |b| {
        b.iter(|| hough.probabilistic(closed.view(), &hc, &mut segs))
    });
    g.finish();
}

criterion_group!(benches, stages);
criterion_main!(benches);
