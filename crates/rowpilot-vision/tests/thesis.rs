//! The thesis's Methods 1 and 2 on a synthetic bird's-eye view of three parallel rows (thesis Fig. 5.13).

use rowpilot_vision::{RgbView, ThesisConfig, ThesisDetector, ThesisMethod};

fn birdseye(w: usize, h: usize, xs: &[f64], slope: f64) -> Vec<u8> {
    let mut img = vec![0u8; w * h * 3];
    for y in 0..h {
        for x in 0..w {
            let o = (y * w + x) * 3;
            let soil = 100 + ((x * 7 + y * 13) % 23) as u8;
            img[o..o + 3].copy_from_slice(&[soil + 10, soil, soil - 15]);
            for &x0 in xs {
                let xc = x0 + slope * (y as f64 - h as f64 / 2.0);
                // Plants 10 px wide, 30 px long, with 10 px gaps.
                if (x as f64 - xc).abs() < 5.0 && (y / 10) % 4 != 3 {
                    img[o..o + 3].copy_from_slice(&[50, 150, 40]);
                }
            }
        }
    }
    img
}

fn centre_error(method: ThesisMethod, slope: f64) -> f64 {
    let (w, h) = (320, 320);
    let img = birdseye(w, h, &[80.0, 160.0, 240.0], slope);
    let mut d = ThesisDetector::new(method, ThesisConfig::default());
    let det = d.detect(RgbView::packed(&img, w, h).unwrap());
    assert_eq!(det.rows.len(), 3, "{det:?}");
    let c = det.center.expect("middle row");
    // Largest deviation from the true middle line over the image height.
    (0..h)
        .step_by(20)
        .map(|y| {
            let truth = 160.0 + slope * (y as f64 - h as f64 / 2.0);
            (c.x_at(y as f64).unwrap() - truth).abs()
        })
        .fold(0.0, f64::max)
}

#[test]
fn method_1_finds_the_middle_row() {
    for slope in [0.0, 0.15, -0.1] {
        let e = centre_error(ThesisMethod::Method1, slope);
        assert!(e < 8.0, "slope {slope}: {e} px");
    }
}

#[test]
fn method_2_centres_the_middle_row() {
    for slope in [0.0, 0.15, -0.1] {
        let e = centre_error(ThesisMethod::Method2, slope);
        assert!(e < 2.0, "slope {slope}: {e} px");
    }
}

#[test]
fn fewer_than_three_rows_is_no_row() {
    let (w, h) = (320, 320);
    let img = birdseye(w, h, &[160.0], 0.0);
    let mut d = ThesisDetector::new(ThesisMethod::Method1, ThesisConfig::default());
    assert!(
        d.detect(RgbView::packed(&img, w, h).unwrap())
            .center
            .is_none()
    );
    let black = vec![0u8; w * h * 3];
    assert!(
        d.detect(RgbView::packed(&black, w, h).unwrap())
            .center
            .is_none()
    );
    let tiny = vec![0u8; 3];
    assert!(
        d.detect(RgbView::packed(&tiny, 1, 1).unwrap())
            .center
            .is_none()
    );
}

/// The thesis crops the bird's-eye image around the rows (5.5, Fig. 5.13 image 3): with five rows in view,
/// "the middle of the three largest classes" is a toss-up; with the region of interest on the middle three it
/// is the middle row, and every row reported lies inside the region.
#[test]
fn the_region_of_interest_crops_the_mask_around_the_rows() {
    let (w, h) = (320, 320);
    let img = birdseye(w, h, &[16.0, 80.0, 160.0, 240.0, 304.0], 0.0);
    let roi = rowpilot_vision::Roi::rect([0.15, 0.85], [0.0, 1.0]).unwrap();
    for method in [ThesisMethod::Method1, ThesisMethod::Method2] {
        let mut d = ThesisDetector::new(
            method,
            ThesisConfig {
                roi,
                ..ThesisConfig::default()
            },
        );
        let det = d.detect(RgbView::packed(&img, w, h).unwrap());
        let c = det.center.expect("middle row");
        for y in [0.0, 160.0, 319.0] {
            let x = c.x_at(y).unwrap();
            assert!(
                (x - 160.0).abs() < 8.0,
                "{method:?}: middle row at {x} (y {y})"
            );
        }
        for r in &det.rows {
            let mx = (r.x1 + r.x2) / 2.0;
            assert!(
                (0.15 * w as f64..=0.85 * w as f64).contains(&mx),
                "{method:?}: a row outside the region at x {mx}"
            );
        }
        // A region with no rows in it: no rows.
        d.config.roi = rowpilot_vision::Roi::rect([0.3, 0.45], [0.0, 1.0]).unwrap();
        assert!(
            d.detect(RgbView::packed(&img, w, h).unwrap())
                .center
                .is_none()
        );
    }
}

/// Pure noise is "no rows" for Methods 1 and 2 too (`min_structure`), while the bird's-eye rows are found.
/// Without the test, Hough finds segments in the static's plant mask (checked below).
#[test]
fn pure_noise_gives_no_rows() {
    let (w, h) = (320, 320);
    let mut s = 0x853c_49e6_748f_ea9bu64;
    let noise: Vec<u8> = (0..w * h * 3)
        .map(|_| {
            s ^= s << 13;
            s ^= s >> 7;
            s ^= s << 17;
            (s >> 56) as u8
        })
        .collect();
    let rows = birdseye(w, h, &[80.0, 160.0, 240.0], 0.1);
    for method in [ThesisMethod::Method1, ThesisMethod::Method2] {
        let mut d = ThesisDetector::new(method, ThesisConfig::default());
        let det = d.detect(RgbView::packed(&noise, w, h).unwrap());
        assert!(det.rows.is_empty() && det.center.is_none(), "{det:?}");
        let [g, e] = det.structure.expect("measured");
        assert!(g.abs() < 0.1 && e.abs() < 0.1, "{g} {e}");
        assert!(
            d.detect(RgbView::packed(&rows, w, h).unwrap())
                .center
                .is_some()
        );
        let mut off = ThesisDetector::new(
            method,
            ThesisConfig {
                min_structure: 0.0,
                ..ThesisConfig::default()
            },
        );
        let det = off.detect(RgbView::packed(&noise, w, h).unwrap());
        assert!(
            !det.rows.is_empty(),
            "{method:?}: rows in static without the test"
        );
    }
}
