//! The detector allocates nothing per frame after warm-up (buffers are reused).

use rowpilot_vision::plants::Evidence;
use rowpilot_vision::{
    Detection, RgbView, Roi, ThesisConfig, ThesisDetector, ThesisMethod, VpConfig, VpDetector,
};
use std::alloc::{GlobalAlloc, Layout, System};
use std::sync::atomic::{AtomicUsize, Ordering};

struct Counting;
static ALLOCS: AtomicUsize = AtomicUsize::new(0);

unsafe impl GlobalAlloc for Counting {
    unsafe fn alloc(&self, l: Layout) -> *mut u8 {
        ALLOCS.fetch_add(1, Ordering::Relaxed);
        unsafe { System.alloc(l) }
    }
    unsafe fn dealloc(&self, p: *mut u8, l: Layout) {
        unsafe { System.dealloc(p, l) }
    }
    unsafe fn realloc(&self, p: *mut u8, l: Layout, n: usize) -> *mut u8 {
        ALLOCS.fetch_add(1, Ordering::Relaxed);
        unsafe { System.realloc(p, l, n) }
    }
}

#[global_allocator]
static GLOBAL: Counting = Counting;

fn frame(w: usize, h: usize, shift: f64) -> Vec<u8> {
    let mut img = vec![0u8; w * h * 3];
    for y in 0..h {
        for x in 0..w {
            let t = (y as f64 + 150.0) / (h as f64 + 150.0);
            let green = [0.2, 0.5, 0.8].iter().any(|f| {
                let xb = f * w as f64 + shift;
                let xr = w as f64 / 2.0 + (xb - w as f64 / 2.0) * t;
                (x as f64 - xr).abs() < 3.0 + 10.0 * t && (y / 7) % 3 != 0
            });
            let o = (y * w + x) * 3;
            img[o..o + 3].copy_from_slice(if green {
                &[50, 150, 40]
            } else {
                &[120, 100, 85]
            });
        }
    }
    img
}

#[test]
fn no_allocation_per_frame_after_warm_up() {
    let (w, h) = (640, 480);
    let frames: Vec<Vec<u8>> = (0..4).map(|k| frame(w, h, k as f64 * 5.0)).collect();
    let mut thesis = ThesisDetector::new(
        ThesisMethod::Method2,
        ThesisConfig {
            roi: Roi::rect([0.05, 0.95], [0.0, 1.0]).unwrap(),
            ..ThesisConfig::default()
        },
    );
    let mut out = Detection::default();
    let mut out2 = Detection::default();
    // Our detector with each evidence that has buffers of its own (the learned net's layers; with
    // `exg_center`, the ExG grid of the centre row's crossing).
    // And with a region of interest (its cell mask is built once per frame size).
    let roi = Roi::rect([0.1, 0.9], [0.2, 1.0]).unwrap();
    for (evidence, exg_center, roi) in [
        (Evidence::Exg, 0.0, Roi::FULL),
        (Evidence::Learned, 0.0, Roi::FULL),
        (Evidence::Learned, 0.17, Roi::FULL),
        (Evidence::ExgOrLearned, 0.0, Roi::FULL),
        (Evidence::ExgOrLearned, 0.0, roi),
    ] {
        let mut det = VpDetector::new(VpConfig {
            evidence,
            exg_center,
            roi,
            ..VpConfig::default()
        });
        // Warm up on the workload so every buffer has its final size.
        for f in &frames {
            det.detect_into(RgbView::packed(f, w, h).unwrap(), &mut out);
        }
        let before = ALLOCS.load(Ordering::Relaxed);
        for _ in 0..3 {
            for f in &frames {
                det.detect_into(RgbView::packed(f, w, h).unwrap(), &mut out);
            }
        }
        let after = ALLOCS.load(Ordering::Relaxed);
        if evidence == Evidence::Exg {
            assert!(out.center.is_some());
        }
        assert_eq!(
            after - before,
            0,
            "{evidence:?}, exg_center {exg_center}, {roi:?}: allocations per 12 frames after warm-up"
        );
    }
    for f in &frames {
        thesis.detect_into(RgbView::packed(f, w, h).unwrap(), &mut out2);
    }
    let before = ALLOCS.load(Ordering::Relaxed);
    for _ in 0..3 {
        for f in &frames {
            thesis.detect_into(RgbView::packed(f, w, h).unwrap(), &mut out2);
        }
    }
    let after = ALLOCS.load(Ordering::Relaxed);
    assert!(out2.center.is_some(), "{out2:?}");
    assert_eq!(
        after - before,
        0,
        "Method 2 allocations per 12 frames after warm-up"
    );
}
