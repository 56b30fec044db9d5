//! The vanishing-point detector on synthetic fields with known rows, and on degenerate images.

use rowpilot_vision::plants::Evidence;
use rowpilot_vision::{RgbView, VpConfig, VpDetector};

/// A field: soil with speckle, rows of plant blobs along lines from `vp` through the bottom-row intercepts.
fn field(
    w: usize,
    h: usize,
    vp: [f64; 2],
    xbs: &[f64],
    gap_every: usize,
    weeds: usize,
    seed: u64,
) -> Vec<u8> {
    let mut img = vec![0u8; w * h * 3];
    let mut s = seed | 1;
    let mut rnd = || {
        s ^= s << 13;
        s ^= s >> 7;
        s ^= s << 17;
        (s >> 11) as f64 / (1u64 << 53) as f64
    };
    for p in img.chunks_exact_mut(3) {
        let n = (rnd() * 30.0) as u8;
        p.copy_from_slice(&[110 + n, 95 + n, 80 + n]);
    }
    let bottom = h as f64 - 1.0;
    let blob = |img: &mut Vec<u8>, cx: f64, cy: f64, r: f64| {
        let r2 = r * r;
        for y in (cy - r).floor().max(0.0) as usize..((cy + r).ceil() as usize).min(h) {
            for x in (cx - r).floor().max(0.0) as usize..((cx + r).ceil() as usize).min(w) {
                if (x as f64 - cx).powi(2) + (y as f64 - cy).powi(2) <= r2 {
                    let o = (y * w + x) * 3;
                    img[o..o + 3].copy_from_slice(&[55, 150, 45]);
                }
            }
        }
    };
    for &xb in xbs {
        // Plants every few pixels along the row; size shrinks with distance (perspective), some gaps.
        let mut k = 0;
        let mut y = bottom;
        while y > vp[1].max(0.0) + 5.0 {
            let t = (y - vp[1]) / (bottom - vp[1]);
            let x = vp[0] + (xb - vp[0]) * t;
            if gap_every == 0 || k % gap_every != gap_every - 1 {
                blob(&mut img, x, y, 2.0 + 9.0 * t);
            }
            y -= 3.0 + 14.0 * t;
            k += 1;
        }
    }
    for _ in 0..weeds {
        let (x, y) = (rnd() * w as f64, rnd() * h as f64);
        blob(&mut img, x, y, 2.0 + 3.0 * rnd());
    }
    img
}

/// The detector with `evidence` on a synthetic field: the centre row within `max_dx` px at the bottom (4 px for
/// ExG) and 1.5°.
#[allow(clippy::too_many_arguments)]
fn check(
    evidence: Evidence,
    w: usize,
    h: usize,
    vp: [f64; 2],
    xbs: &[f64],
    gap_every: usize,
    weeds: usize,
    want_xb: f64,
    max_dx: f64,
) {
    let img = field(w, h, vp, xbs, gap_every, weeds, 7);
    // The plain net's evidence (the rectified pass on rendered rows: `rectified_pass_on_rendered_rows`).
    let mut det = VpDetector::new(VpConfig {
        evidence,
        rectified: false,
        ..VpConfig::default()
    });
    let d = det.detect(RgbView::packed(&img, w, h).unwrap());
    let c = d.center.expect("centre row found");
    let bottom = h as f64 - 1.0;
    let xb = c.x_at(bottom).unwrap();
    let truth = rowpilot_vision::Segment {
        x1: want_xb,
        y1: bottom,
        x2: vp[0],
        y2: vp[1],
    };
    let dtheta = (c.angle_to_vertical_deg() - truth.angle_to_vertical_deg()).abs();
    assert!(
        (xb - want_xb).abs() < max_dx,
        "bottom intercept {xb} vs {want_xb}"
    );
    assert!(dtheta < 1.5, "angle off by {dtheta}°");
    assert!(d.rows.len() >= 2, "rows: {}", d.rows.len());
}

#[test]
fn straight_rows_converging_ahead() {
    check(
        Evidence::Exg,
        512,
        512,
        [256.0, -120.0],
        &[86.0, 256.0, 426.0],
        0,
        0,
        256.0,
        4.0,
    );
}

#[test]
fn rows_seen_at_an_angle() {
    check(
        Evidence::Exg,
        512,
        512,
        [520.0, -80.0],
        &[40.0, 200.0, 360.0],
        0,
        0,
        200.0,
        4.0,
    );
}

#[test]
fn gaps_and_weeds_between_rows() {
    check(
        Evidence::Exg,
        640,
        480,
        [330.0, -150.0],
        &[130.0, 320.0, 510.0],
        4,
        40,
        320.0,
        4.0,
    );
}

/// The learned evidence (`rownet`), trained on real sugar-beet photos only; on these rendered rows (plain green
/// discs on speckled soil) it finds the centre row as the ExG evidence does, less precisely (the nets trained
/// on all 750 CRDLD images: 4.7 px at the bottom on the first field, 1.7 px on the second; ExG 1.6 and 0.1
/// px), hence 6 px here (with `exg_center` the crossing comes from the plants: held to 2 px below). The
/// default on photos (`exg_or_learned`) is held to ExG's 4 px on both.
#[test]
fn learned_evidence_on_synthetic_rows() {
    check(
        Evidence::Learned,
        512,
        512,
        [256.0, -120.0],
        &[86.0, 256.0, 426.0],
        0,
        0,
        256.0,
        6.0,
    );
    check(
        Evidence::Learned,
        512,
        512,
        [520.0, -80.0],
        &[40.0, 200.0, 360.0],
        0,
        0,
        200.0,
        6.0,
    );
    for (vp, xbs, want) in [
        ([256.0, -120.0], [86.0, 256.0, 426.0], 256.0),
        ([520.0, -80.0], [40.0, 200.0, 360.0], 200.0),
    ] {
        check(Evidence::ExgOrLearned, 512, 512, vp, &xbs, 0, 0, want, 4.0);
    }
}

/// With the learned evidence and `exg_center` the centre row's bottom crossing comes from the green plants
/// near the net's (V kept): on rendered rows, whose discs sit exactly on the lines, that is ExG's precision.
/// Shown with session 26's net (`rownet_student.bin`, still runnable through `--rownet`), whose own crossing is
/// further off here, which the default (`exg_center = 0`) keeps; the shipped net's crossing is within 2 px
/// either way.
#[test]
fn learned_evidence_takes_the_centre_crossing_from_the_plants() {
    let (w, h, vp, xbs, want) = (512, 512, [256.0, -120.0], [86.0, 256.0, 426.0], 256.0);
    let img = field(w, h, vp, &xbs, 0, 0, 7);
    let bottom = h as f64 - 1.0;
    let student = std::sync::Arc::new(
        rowpilot_vision::rownet::Ensemble::from_files(&[(
            "rownet_student.bin",
            include_bytes!("../src/rownet_student.bin"),
        )])
        .unwrap(),
    );
    let crossing = |exg_center: f64, nets: Option<std::sync::Arc<_>>| {
        let mut det = VpDetector::new(VpConfig {
            evidence: Evidence::Learned,
            exg_center,
            rectified: false,
            ..VpConfig::default()
        });
        det.set_rownet(nets);
        let d = det.detect(RgbView::packed(&img, w, h).unwrap());
        d.center.expect("centre row found").x_at(bottom).unwrap()
    };
    let off = VpConfig::default().exg_center;
    let (net, plants) = (
        crossing(off, Some(student.clone())),
        crossing(0.17, Some(student)),
    );
    assert!(
        (plants - want).abs() < 2.0,
        "crossing from the plants {plants} vs {want}"
    );
    assert!(
        (plants - want).abs() < (net - want).abs(),
        "from the plants {plants}, the net's own {net}, truth {want}"
    );
    for exg_center in [off, 0.17] {
        let got = crossing(exg_center, None);
        assert!(
            (got - want).abs() < 2.0,
            "shipped net, exg_center {exg_center}: {got} vs {want}"
        );
    }
}

/// The rectified pass (`rectified`, on by default) on rendered rows (green discs on brown soil, which the
/// nets have never been trained on), with the learned evidence. Beyond `rectified_max_deg` (here 1°) the
/// plain crossing stays exactly. How far the crossings are off on these drawings is the embedded nets'
/// luck out of their domain, pinned here so that a change shows (JOURNAL.md, sessions 29 and 34): with session
/// 34's nets (trained with colour jitter, better on real photos) the centre row leaning by −6° is 5.0 px off
/// with the plain net and 0.5 px with the pass (asserted: within 3.5 px and closer), the one leaning by +6°
/// 9.3 and 9.7 px (asserted within 11), the straight one 1.7 and 9.5 px (asserted within 2 and 11; session
/// 29's nets: 6–7 px and within 3.5 for both leaning rows, 1 and 6.5 px for the straight one). The crossing
/// itself, the line from V (`rectified_fit = 0`; the fit is `rectified_fit_on_rendered_rows`).
#[test]
fn rectified_pass_on_rendered_rows() {
    let (w, h) = (512, 512);
    let bottom = h as f64 - 1.0;
    assert!(VpConfig::default().rectified);
    let crossing = |img: &[u8], rectified: bool, max_deg: f64| {
        let mut det = VpDetector::new(VpConfig {
            evidence: Evidence::Learned,
            rectified,
            rectified_max_deg: max_deg,
            rectified_fit: 0.0,
            ..VpConfig::default()
        });
        let d = det.detect(RgbView::packed(img, w, h).unwrap());
        d.center.expect("centre row found").x_at(bottom).unwrap()
    };
    // (V, bottom crossings, centre crossing, largest plain and pass errors, whether the pass must be closer)
    for (vp, xbs, want, max_plain, max_rect, closer) in [
        (
            [330.0, -150.0],
            [90.0, 260.0, 430.0],
            260.0,
            11.0,
            11.0,
            false,
        ),
        (
            [180.0, -150.0],
            [100.0, 250.0, 400.0],
            250.0,
            7.0,
            3.5,
            true,
        ),
        (
            [256.0, -120.0],
            [86.0, 256.0, 426.0],
            256.0,
            2.0,
            11.0,
            false,
        ),
    ] {
        let img = field(w, h, vp, &xbs, 0, 0, 3);
        let (plain, rect) = (crossing(&img, false, 20.0), crossing(&img, true, 20.0));
        assert!(
            (plain - want).abs() < max_plain && (rect - want).abs() < max_rect,
            "V {vp:?}: rectified {rect}, plain {plain}, rendered {want}"
        );
        assert!(
            !closer || (rect - want).abs() < (plain - want).abs(),
            "V {vp:?}: the pass {rect} no closer than the plain net {plain} to {want}"
        );
        if vp[0] != 256.0 {
            assert_eq!(
                crossing(&img, true, 1.0),
                plain,
                "V {vp:?}: beyond the limit"
            );
        }
    }
}

/// `rectified_fit` (on by default): the centre row is the least-squares line through the rectified pass's
/// cells, not the line from V; it is the row list's centre row too. With `rectified_fit = 0` the centre row
/// is the line from the detected V. On rendered rows leaning about 6° either way and on a straight one the
/// fitted line's crossing and angle are the embedded nets' luck on drawings (see
/// `rectified_pass_on_rendered_rows`): with session 34's nets 11.7, 4.3 and 7.6 px and 1.3°, 0.7° and
/// 0.7° off (asserted within 13 px and 1.5°; session 30's nets: 0.7, 2.2 and 0.4 px, within 0.5°).
#[test]
fn rectified_fit_on_rendered_rows() {
    let (w, h) = (512, 512);
    let bottom = h as f64 - 1.0;
    assert!(VpConfig::default().rectified_fit > 0.0);
    let detect = |img: &[u8], fit: f64| {
        let mut det = VpDetector::new(VpConfig {
            evidence: Evidence::Learned,
            rectified_fit: fit,
            ..VpConfig::default()
        });
        det.detect(RgbView::packed(img, w, h).unwrap())
    };
    for (vp, xbs, want) in [
        ([330.0, -150.0], [90.0, 260.0, 430.0], 260.0),
        ([180.0, -150.0], [100.0, 250.0, 400.0], 250.0),
        ([256.0, -120.0], [86.0, 256.0, 426.0], 256.0),
    ] {
        let img = field(w, h, vp, &xbs, 0, 0, 3);
        let angle = |x1: f64, y1: f64, x2: f64, y2: f64| (x2 - x1).atan2(y1 - y2).to_degrees();
        let truth = angle(want, bottom, vp[0], vp[1]);
        let d = detect(&img, 0.25);
        let c = d.center.expect("centre row found");
        let (xb, dir) = (c.x_at(bottom).unwrap(), angle(c.x1, c.y1, c.x2, c.y2));
        assert!(
            (xb - want).abs() < 13.0 && (dir - truth).abs() < 1.5,
            "V {vp:?}: fitted crossing {xb:.2} ({want}), angle {dir:.2}° ({truth:.2}°)"
        );
        assert!(
            d.rows.contains(&c),
            "V {vp:?}: the row list carries the fitted row"
        );
        let d0 = detect(&img, 0.0);
        let (c0, v) = (d0.center.unwrap(), d0.vanishing_point.unwrap());
        let through_v = c0.x_at(v[1].max(0.0)).unwrap();
        let on_v_line = c0.x1 + (v[0] - c0.x1) * (bottom - v[1].max(0.0)) / (bottom - v[1]);
        assert!(
            (through_v - on_v_line).abs() < 1e-6,
            "V {vp:?}: without the fit the centre row is the line from V"
        );
    }
}

/// `rectified_blend` (off by default): the centre row mixes the line from V through the plain pass's median
/// crossing with the rectified pass's line. Mixed all the way to the plain line (1, any distance) it is the
/// centre row without the pass; at ½ its bottom crossing lies halfway between the two, and a gate of zero
/// leaves the rectified line (the two never coincide to the last bit on these drawings).
#[test]
fn rectified_blend_mixes_the_two_readings() {
    let (w, h) = (512, 512);
    let bottom = h as f64 - 1.0;
    assert_eq!(VpConfig::default().rectified_blend, 0.0);
    let detect = |img: &[u8], rectified: bool, blend: f64, gate: f64| {
        let mut det = VpDetector::new(VpConfig {
            evidence: Evidence::Learned,
            rectified,
            rectified_blend: blend,
            rectified_blend_gate: gate,
            ..VpConfig::default()
        });
        let d = det.detect(RgbView::packed(img, w, h).unwrap());
        let c = d.center.expect("centre row found");
        assert!(d.rows.contains(&c), "the row list carries the centre row");
        c
    };
    for (vp, xbs) in [
        ([330.0, -150.0], [90.0, 260.0, 430.0]),
        ([256.0, -120.0], [86.0, 256.0, 426.0]),
    ] {
        let img = field(w, h, vp, &xbs, 0, 0, 3);
        let plain = detect(&img, false, 0.0, 0.0);
        let rect = detect(&img, true, 0.0, 0.0);
        let xb = |c: rowpilot_vision::Segment| c.x_at(bottom).unwrap();
        assert!(
            (xb(plain) - xb(rect)).abs() > 1e-6,
            "V {vp:?}: the two readings differ"
        );
        let all_plain = detect(&img, true, 1.0, 1e9);
        assert!(
            (xb(all_plain) - xb(plain)).abs() < 1e-9
                && (all_plain.x_at(100.0).unwrap() - plain.x_at(100.0).unwrap()).abs() < 1e-9,
            "V {vp:?}: mixed all the way, the plain pass's row ({all_plain:?} against {plain:?})"
        );
        let half = detect(&img, true, 0.5, 1e9);
        let want = 0.5 * (xb(plain) + xb(rect));
        assert!(
            (xb(half) - want).abs() < 1e-9,
            "V {vp:?}: at ½ the crossing {} lies halfway ({want})",
            xb(half)
        );
        assert_eq!(
            detect(&img, true, 0.5, 0.0),
            rect,
            "V {vp:?}: a zero gate keeps the rectified line"
        );
    }
}

#[test]
fn degenerate_images_give_no_rows_and_never_panic() {
    let mut det = VpDetector::new(VpConfig::default());
    for (w, h, fill) in [
        (1usize, 1usize, 0u8),
        (3, 2, 255),
        (64, 64, 0),
        (64, 64, 255),
        (7, 300, 128),
        (513, 17, 90),
    ] {
        let img = vec![fill; w * h * 3];
        let d = det.detect(RgbView::packed(&img, w, h).unwrap());
        assert!(
            d.center.is_none() && d.rows.is_empty(),
            "{w}x{h} fill {fill}"
        );
    }
    // Saturated green everywhere: no structure, no row.
    let img: Vec<u8> = (0..200 * 200).flat_map(|_| [0u8, 255, 0]).collect();
    let d = det.detect(RgbView::packed(&img, 200, 200).unwrap());
    assert!(d.center.is_none(), "{d:?}");
}

/// Pure noise (a failed sensor, a frame of static) is "no rows" with every evidence (`min_structure`),
/// while the same field with strong sensor noise on every pixel keeps its rows. Without the test each kind
/// of noise gives rows (checked below), the nets' with the quality of a real field.
#[test]
fn pure_noise_gives_no_rows() {
    use rowpilot_vision::vp::structure;
    let mut s = 0x9e37_79b9_7f4a_7c15u64;
    let mut rnd = move || {
        s ^= s << 13;
        s ^= s >> 7;
        s ^= s << 17;
        (s >> 11) as f64 / (1u64 << 53) as f64
    };
    // A normal deviate from twelve uniform ones.
    let mut normal = move || (0..12).map(|_| rnd()).sum::<f64>() - 6.0;
    let noise = |w: usize, h: usize, mean: [f64; 3], sd: f64, normal: &mut dyn FnMut() -> f64| {
        (0..w * h * 3)
            .map(|i| (mean[i % 3] + sd * normal()).clamp(0.0, 255.0) as u8)
            .collect::<Vec<u8>>()
    };
    let images = [
        (
            "uniform static",
            512,
            512,
            noise(512, 512, [128.0; 3], 75.0, &mut normal),
        ),
        (
            "soil and noise",
            640,
            480,
            noise(640, 480, [120.0, 95.0, 70.0], 30.0, &mut normal),
        ),
        (
            "green and noise",
            512,
            384,
            noise(512, 384, [60.0, 140.0, 70.0], 40.0, &mut normal),
        ),
        (
            "night at high gain",
            512,
            512,
            noise(512, 512, [10.0; 3], 8.0, &mut normal),
        ),
    ];
    let evidences = [
        Evidence::Auto,
        Evidence::Exg,
        Evidence::Learned,
        Evidence::DarkRows,
    ];
    for (name, w, h, img) in &images {
        let view = RgbView::packed(img, *w, *h).unwrap();
        let [g, e] = structure(view, 4).unwrap();
        assert!(
            g.abs() < 0.05 && e.abs() < 0.05,
            "{name}: structure {g} {e}"
        );
        let mut found_without = 0;
        for evidence in evidences {
            let config = VpConfig {
                evidence,
                ..VpConfig::default()
            };
            let d = VpDetector::new(config.clone()).detect(view);
            assert!(
                d.rows.is_empty() && d.center.is_none(),
                "{name}, {evidence:?}: {d:?}"
            );
            assert!(d.structure.is_some(), "{name}");
            let off = VpDetector::new(VpConfig {
                min_structure: 0.0,
                ..config
            })
            .detect(view);
            assert!(off.structure.is_none());
            found_without += usize::from(!off.rows.is_empty());
        }
        assert!(
            found_without >= 2,
            "{name}: the evidences find rows in noise without the test"
        );
    }
    // A field under strong sensor noise (σ ≈ 40 levels per pixel and channel) is not noise.
    let (w, h) = (512usize, 512usize);
    let (vp, xbs) = ([256.0, -120.0], [86.0, 256.0, 426.0]);
    let mut img = field(w, h, vp, &xbs, 5, 40, 3);
    for p in img.iter_mut() {
        *p = (*p as f64 + 40.0 * normal()).clamp(0.0, 255.0) as u8;
    }
    let view = RgbView::packed(&img, w, h).unwrap();
    let [g, e] = structure(view, 4).unwrap();
    assert!(g > 0.3 || e > 0.6, "structure {g} {e}");
    for evidence in [Evidence::Auto, Evidence::Exg, Evidence::Learned] {
        let d = VpDetector::new(VpConfig {
            evidence,
            ..VpConfig::default()
        })
        .detect(view);
        let xb = d.center.and_then(|c| c.x_at(h as f64 - 1.0));
        assert!(
            xb.is_some_and(|x| (x - 256.0).abs() < 8.0),
            "{evidence:?}: {xb:?}"
        );
    }
    // A grid smaller than 2 × 2 cells is not measured (the detector's own tests say "no rows" there).
    assert_eq!(
        structure(RgbView::packed(&[9u8; 3 * 7 * 3], 7, 3).unwrap(), 4),
        None
    );
}

/// `sky` rows of sky (blue at the top, whitish at the horizon, ±3 levels of noise) above `field` (`w` wide).
fn with_sky(field: &[u8], w: usize, sky: usize) -> Vec<u8> {
    let mut s = 99u64;
    let mut out = Vec::with_capacity(field.len() + sky * w * 3);
    for y in 0..sky {
        let t = y as f64 / sky.max(2) as f64;
        for _ in 0..w {
            s ^= s << 13;
            s ^= s >> 7;
            s ^= s << 17;
            let n = (s % 7) as f64 - 3.0;
            for (top, horizon) in [(150.0, 222.0), (200.0, 228.0), (235.0, 232.0)] {
                out.push((top + (horizon - top) * t + n) as u8);
            }
        }
    }
    out.extend_from_slice(field);
    out
}

/// A photo whose top third is sky is detected in the field below it (`sky_cut`): exactly the detection of
/// the field alone, moved down by the sky's rows, with ExG and with the nets. A sky that `top_skip` already
/// hides is left alone, and so are soil and plants at the top.
#[test]
fn the_sky_above_a_field_is_cut_off() {
    use rowpilot_vision::vp::sky_rows;
    let (w, h, sky) = (512usize, 512usize, 171usize);
    let (vp, xbs) = ([256.0, -120.0], [86.0, 256.0, 426.0]);
    let plain = field(w, h, vp, &xbs, 0, 0, 7);
    let photo = with_sky(&plain, w, sky);
    let (pv, fv) = (
        RgbView::packed(&photo, w, h + sky).unwrap(),
        RgbView::packed(&plain, w, h).unwrap(),
    );
    assert_eq!(sky_rows(pv), sky);
    assert_eq!(sky_rows(fv), 0);
    // Pale stony soil passes the colour test but not the smoothness one; an overcast white sky over
    // everything is cut at 60 % of the height.
    let mut s = 5u64;
    let stony: Vec<u8> = (0..64 * 64)
        .flat_map(|_| {
            s ^= s << 13;
            s ^= s >> 7;
            s ^= s << 17;
            let v = 160 + (s % 60) as u8;
            [v, v, v + 2]
        })
        .collect();
    assert_eq!(sky_rows(RgbView::packed(&stony, 64, 64).unwrap()), 0);
    let white = vec![225u8; 64 * 50 * 3];
    assert_eq!(sky_rows(RgbView::packed(&white, 64, 50).unwrap()), 30);
    for evidence in [Evidence::Exg, Evidence::Learned, Evidence::Auto] {
        let mut det = VpDetector::new(VpConfig {
            evidence,
            ..VpConfig::default()
        });
        let mut want = det.detect(fv);
        let got = det.detect(pv);
        // The centre row, not a neighbour 170 px away (how close each evidence gets is tested above).
        let c = want.center.expect("centre row found");
        let xb = c.x_at(h as f64 - 1.0).unwrap();
        assert!((xb - 256.0).abs() < 12.0, "{evidence:?}: {c:?}");
        for s in want.rows.iter_mut().chain(want.center.iter_mut()) {
            s.y1 += sky as f64;
            s.y2 += sky as f64;
        }
        if let Some(v) = &mut want.vanishing_point {
            v[1] += sky as f64;
        }
        if let Some(e) = &mut want.center_extent {
            e[0] += sky as f64;
            e[1] += sky as f64;
        }
        assert_eq!(got, want, "{evidence:?}");
        // Off, or a band of sky within `top_skip` (here 0.4 of the height): the photo as it is.
        for config in [
            VpConfig {
                evidence,
                sky_cut: false,
                ..VpConfig::default()
            },
            VpConfig {
                evidence,
                top_skip: 0.4,
                ..VpConfig::default()
            },
        ] {
            let mut whole = VpDetector::new(config.clone());
            let mut off = VpDetector::new(VpConfig {
                sky_cut: false,
                ..config
            });
            assert_eq!(whole.detect(pv), off.detect(pv), "{evidence:?}");
        }
    }
}

/// Every evidence on fields of odd sizes, rows padded to a wider stride: grids of cells that are not
/// multiples of 8 (the nets run on their bottom-middle window), too narrow or too low for the net, a row
/// or a column of cells, with the rectified pass on the net's and on ExG's detections. No panic, and
/// whatever is reported is finite and near the image.
#[test]
fn odd_sizes_and_strides_never_panic_with_any_evidence() {
    let configs = [
        VpConfig::default(),
        VpConfig {
            evidence: Evidence::Learned,
            ..VpConfig::default()
        },
        VpConfig {
            evidence: Evidence::ExgOrLearned,
            rectified_exg: true,
            ..VpConfig::default()
        },
        VpConfig {
            evidence: Evidence::DarkRows,
            ..VpConfig::default()
        },
    ];
    let mut dets: Vec<VpDetector> = configs.into_iter().map(VpDetector::new).collect();
    for (k, &(w, h)) in [
        (540usize, 540usize),
        (541, 539),
        (517, 300),
        (300, 517),
        (33, 700),
        (700, 33),
        (36, 36),
        (28, 400),
        (131, 67),
        (640, 4),
        (5, 640),
    ]
    .iter()
    .enumerate()
    {
        let xbs = [0.2 * w as f64, 0.5 * w as f64, 0.8 * w as f64];
        let px = field(
            w,
            h,
            [0.45 * w as f64, -0.3 * h as f64],
            &xbs,
            5,
            40,
            k as u64 + 1,
        );
        let stride = 3 * w + 5;
        let mut padded = vec![7u8; stride * h];
        for y in 0..h {
            padded[y * stride..y * stride + 3 * w].copy_from_slice(&px[y * 3 * w..][..3 * w]);
        }
        let view = RgbView::new(&padded, w, h, stride).unwrap();
        for det in &mut dets {
            let d = det.detect(view);
            let (fw, fh) = (w as f64, h as f64);
            for s in d.rows.iter().chain(d.center.iter()) {
                for (x, y) in [(s.x1, s.y1), (s.x2, s.y2)] {
                    assert!(x.is_finite() && y.is_finite(), "{w}x{h}: {s:?}");
                    assert!(
                        (-2.0 * fw..=3.0 * fw).contains(&x) && (-2.0 * fh..=fh).contains(&y),
                        "{w}x{h}: {s:?}"
                    );
                }
            }
        }
    }
}

/// Soil with speckle and no plants; each row is a darker strip (a furrow) along the line from `vp` through
/// its bottom intercept, as wide as `width_b` px at the bottom and narrower with distance.
fn furrows(w: usize, h: usize, vp: [f64; 2], xbs: &[f64], width_b: f64, seed: u64) -> Vec<u8> {
    let mut img = vec![0u8; w * h * 3];
    let mut s = seed | 1;
    let bottom = h as f64 - 1.0;
    for y in 0..h {
        let t = (y as f64 - vp[1]) / (bottom - vp[1]);
        for x in 0..w {
            s ^= s << 13;
            s ^= s >> 7;
            s ^= s << 17;
            let n = ((s >> 11) as f64 / (1u64 << 53) as f64) * 30.0;
            let mut k = 1.0;
            for &xb in xbs {
                let xr = vp[0] + (xb - vp[0]) * t;
                let d = (x as f64 - xr).abs() / (0.5 * width_b * t).max(0.5);
                if d < 1.0 {
                    k *= 1.0 - 0.3 * 0.5 * (1.0 + (std::f64::consts::PI * d).cos());
                }
            }
            let o = (y * w + x) * 3;
            img[o] = ((115.0 + n) * k) as u8;
            img[o + 1] = ((92.0 + n) * k) as u8;
            img[o + 2] = ((70.0 + n) * k) as u8;
        }
    }
    img
}

#[test]
fn furrows_without_plants_need_the_dark_rows_evidence() {
    use rowpilot_vision::plants::Evidence;
    let (w, h, vp) = (640usize, 480usize, [320.0, -200.0]);
    let xbs = [120.0, 320.0, 520.0];
    let img = furrows(w, h, vp, &xbs, 40.0, 3);
    let view = RgbView::packed(&img, w, h).unwrap();
    let mut dark = VpDetector::new(VpConfig {
        evidence: Evidence::DarkRows,
        ..VpConfig::default()
    });
    let d = dark.detect(view);
    let c = d.center.expect("the middle furrow is found");
    let xb = c.x_at(h as f64 - 1.0).unwrap();
    assert!((xb - 320.0).abs() < 6.0, "bottom intercept {xb}");
    let dtheta = angle_error(&c, 320.0, h, vp);
    assert!(dtheta < 2.0, "angle off by {dtheta}°");
    // Method 2 with the same evidence finds it too.
    let mut m2 = rowpilot_vision::ThesisDetector::new(
        rowpilot_vision::ThesisMethod::Method2,
        rowpilot_vision::ThesisConfig {
            evidence: Evidence::DarkRows,
            ..Default::default()
        },
    );
    let d2 = m2.detect(view);
    let c2 = d2.center.expect("Method 2 finds the middle furrow");
    let xb2 = c2.x_at(h as f64 - 1.0).unwrap();
    assert!(
        (xb2 - 320.0).abs() < 15.0,
        "Method 2 bottom intercept {xb2}"
    );
}

/// Angle (°) between `c` and the true row from (xb, bottom) to `vp`.
fn angle_error(c: &rowpilot_vision::Segment, xb: f64, h: usize, vp: [f64; 2]) -> f64 {
    let truth = rowpilot_vision::Segment {
        x1: xb,
        y1: h as f64 - 1.0,
        x2: vp[0],
        y2: vp[1],
    };
    (c.angle_to_vertical_deg() - truth.angle_to_vertical_deg()).abs()
}

/// The end of the rows in view: plants only below `y_end`. With the camera's horizon known, V is searched on
/// it (and lands on it), the centre row keeps its direction, and the detection says how far up the row's
/// plants reach.
#[test]
fn rows_ending_in_view_with_the_horizon_known() {
    let (w, h) = (640usize, 480usize);
    let vp = [300.0, -290.0];
    let y_end = 330.0;
    let mut img = field(w, h, vp, &[150.0, 320.0, 490.0], 0, 0, 11);
    for y in 0..y_end as usize - 6 {
        for x in 0..w {
            let o = (y * w + x) * 3;
            img[o..o + 3].copy_from_slice(&[120, 105, 90]);
        }
    }
    let view = RgbView::packed(&img, w, h).unwrap();
    let mut det = VpDetector::new(VpConfig::default());
    // A horizon tilted by a tiny roll through the true V: V must come out on it.
    let (a, b) = (0.002f64, 1.0f64);
    let n = a.hypot(b);
    let horizon = [a / n, b / n, -(a * vp[0] + b * vp[1]) / n];
    det.set_horizon(Some(horizon));
    let d = det.detect(view);
    let v = d.vanishing_point.expect("V");
    assert!(
        (horizon[0] * v[0] + horizon[1] * v[1] + horizon[2]).abs() < 1e-6,
        "V {v:?} is not on the horizon"
    );
    let c = d.center.expect("centre row");
    let dtheta = angle_error(&c, 320.0, h, vp);
    assert!(dtheta < 0.5, "angle off by {dtheta}°");
    assert!((c.x_at(h as f64 - 1.0).unwrap() - 320.0).abs() < 3.0);
    let [far, near] = d.center_extent.expect("extent");
    assert!((far - y_end).abs() < 25.0, "far end {far} vs {y_end}");
    assert!(near > 0.9 * h as f64, "near end {near}");
    // Nonsense horizons are ignored (the plane search runs).
    det.set_horizon(Some([f64::NAN, 1.0, 0.0]));
    assert!(det.detect(view).center.is_some());
}

/// Among small plants with gaps, a weed patch beside the centre row far up the image (where each pixel of x
/// error is magnified 2–3× at the bottom row) does not pull the centre row's bottom crossing when the cells
/// count by the inverse of their crossing's variance (`MedianWeight::InverseVariance`); counted by ExG it
/// does. Unset, the weight is the inverse variance without a horizon and ExG with one. The evidence is ExG (the
/// robot's), so that the test is about the weights and not about what the learned net makes of drawn plants.
#[test]
fn a_far_weed_patch_beside_the_row_does_not_pull_the_centre_row() {
    use rowpilot_vision::vp::MedianWeight;
    let (w, h, vp) = (512usize, 512usize, [256.0, -120.0]);
    let mut img = field(w, h, vp, &[86.0, 256.0, 426.0], 2, 0, 7);
    // Green 6–20 px right of the centre row between y = 60 and 300.
    for y in 60..300usize {
        let xr = vp[0] + (256.0 - vp[0]) * (y as f64 - vp[1]) / (511.0 - vp[1]);
        for x in (xr + 6.0) as usize..(xr + 20.0) as usize {
            if (x * 7 + y * 3) % 5 != 0 {
                let o = (y * w + x) * 3;
                img[o..o + 3].copy_from_slice(&[50, 160, 40]);
            }
        }
    }
    let view = RgbView::packed(&img, w, h).unwrap();
    let crossing = |weight, horizon: Option<[f64; 3]>| {
        let cfg = VpConfig {
            median_weight: weight,
            evidence: Evidence::Exg,
            ..VpConfig::default()
        };
        let mut det = VpDetector::new(cfg);
        det.set_horizon(horizon);
        det.detect(view)
            .center
            .expect("centre row found")
            .x_at(511.0)
            .unwrap()
    };
    let err = |weight| (crossing(Some(weight), None) - 256.0).abs();
    let (iv, exg) = (err(MedianWeight::InverseVariance), err(MedianWeight::Exg));
    assert_eq!(
        crossing(None, None),
        crossing(Some(MedianWeight::InverseVariance), None)
    );
    // The horizon through V (the line y = -120).
    let horizon = Some([0.0, 1.0, 120.0]);
    assert_eq!(
        crossing(None, horizon),
        crossing(Some(MedianWeight::Exg), horizon)
    );
    assert!(iv < 3.0, "inverse variance: bottom crossing {iv:.1} px off");
    assert!(
        exg > iv + 2.0,
        "ExG weights: {exg:.1} px off, inverse variance {iv:.1} px"
    );
}

/// The default on photos of an unknown camera (`exg_or_learned`): on a clean field ExG's comb is strong and
/// its detection is kept unchanged; buried in weeds (3000 blobs) ExG's plants cover more than `exg_max_cover`
/// and the learned evidence's detection comes out unchanged instead. Below that cover the rule decides.
#[test]
fn exg_or_learned_keeps_a_strong_exg_detection_and_otherwise_asks_the_net() {
    let (w, h) = (512, 512);
    let only = |evidence| {
        VpDetector::new(VpConfig {
            evidence,
            ..VpConfig::default()
        })
    };
    let mut default = VpDetector::new(VpConfig::default());
    assert_eq!(default.config.evidence, Evidence::Auto);
    for (weeds, kept) in [(0, Evidence::Exg), (3000, Evidence::Learned)] {
        let img = field(w, h, [256.0, -120.0], &[86.0, 256.0, 426.0], 0, weeds, 7);
        let view = RgbView::packed(&img, w, h).unwrap();
        let d = default.detect(view);
        assert_eq!(d.evidence, Some(kept), "{weeds} weeds");
        assert_eq!(d, only(kept).detect(view), "{weeds} weeds");
        assert!(d.center.is_some(), "{weeds} weeds");
        let cover = only(Evidence::Exg).detect(view).cover;
        let limit = default.config.exg_max_cover;
        assert_eq!(
            cover >= limit,
            weeds > 0,
            "{weeds} weeds: ExG cover {cover}"
        );
    }
    // Without the cover limit, a trust that always (never) holds keeps ExG (asks the net) on either field.
    for (trust, kept) in [
        ([0.0, 0.0, 1.0], Evidence::Exg),
        ([0.0, 0.0, -1.0], Evidence::Learned),
    ] {
        let mut det = VpDetector::new(VpConfig {
            exg_trust: trust,
            exg_max_cover: f64::INFINITY,
            ..VpConfig::default()
        });
        for weeds in [0, 3000] {
            let img = field(w, h, [256.0, -120.0], &[86.0, 256.0, 426.0], 0, weeds, 7);
            let view = RgbView::packed(&img, w, h).unwrap();
            assert_eq!(
                det.detect(view).evidence,
                Some(kept),
                "{trust:?}, {weeds} weeds"
            );
        }
    }
}

/// ExG = 2G − R − B scales with the light, so the ExG thresholds `min_exg` and `max_weight` are scaled by the
/// image's mean grey (`exg_reference_grey`): a field photographed in a third of the light gives the same
/// plant cells (cover) and the same centre row as in full light, where absolute thresholds lose faint plants
/// (measured: cover 6.6 % against 6.7 % in full light, the crossing 0.001 px apart; absolute, 5.5 %).
/// Faint plants: the crop only a little greener than the soil, every channel with its own noise.
#[test]
fn exg_thresholds_follow_the_light() {
    let (w, h) = (512, 512);
    let mut img = field(w, h, [256.0, -120.0], &[86.0, 256.0, 426.0], 3, 60, 11);
    let mut s = 99u64;
    for p in img.chunks_exact_mut(3) {
        if p == [55, 150, 45] {
            p.copy_from_slice(&[100, 118, 90]);
        }
        for c in p.iter_mut() {
            s = s
                .wrapping_mul(6364136223846793005)
                .wrapping_add(1442695040888963407);
            *c = (*c as i32 + (s >> 59) as i32 - 16).clamp(0, 255) as u8;
        }
    }
    let dark: Vec<u8> = img
        .iter()
        .map(|&v| (v as f64 * 0.35).round() as u8)
        .collect();
    let detect = |px: &[u8], reference: f64| {
        VpDetector::new(VpConfig {
            evidence: Evidence::Exg,
            exg_reference_grey: reference,
            ..VpConfig::default()
        })
        .detect(RgbView::packed(px, w, h).unwrap())
    };
    let xb = |d: &rowpilot_vision::Detection| {
        d.center
            .expect("a centre row")
            .x_at(h as f64 - 1.0)
            .unwrap()
    };
    let reference = VpConfig::default().exg_reference_grey;
    let (full, low) = (detect(&img, reference), detect(&dark, reference));
    assert!(
        (low.cover / full.cover - 1.0).abs() < 0.05,
        "cover {} in a third of the light, {} in full light",
        low.cover,
        full.cover
    );
    assert!(
        (xb(&low) - xb(&full)).abs() < 0.05,
        "{} vs {}",
        xb(&low),
        xb(&full)
    );
    // Absolute thresholds (`exg_reference_grey = 0`): the faint plants fall below `min_exg` in the dark.
    let (full_abs, low_abs) = (detect(&img, 0.0), detect(&dark, 0.0));
    assert!(
        low_abs.cover < 0.9 * full_abs.cover,
        "absolute thresholds: cover {} against {}",
        low_abs.cover,
        full_abs.cover
    );
}

/// The region of interest (the thesis's crop around the rows, 5.5): evidence outside it takes no part. A field
/// whose left quarter is buried in green clutter gives, with the region on the rest, exactly the detection of
/// the same field without the clutter (the same plant cells, threshold and cover); without the region the
/// clutter changes the detection. A region with no plants in it gives no rows, and the rows come out in the
/// whole image's coordinates. (`exg_reference_grey = 0`: the light that scales ExG's thresholds is measured
/// on the whole image, and the clutter changes it.)
/// With the light scaling on (the default `exg_reference_grey`), the light is that of the region: a white
/// sky above it leaves the detection in the region as it is, while over the whole image the same sky
/// changes the light and so the detection.
#[test]
fn the_light_of_a_region_of_interest_is_measured_inside_it() {
    let (w, h) = (512, 512);
    let clean = field(w, h, [256.0, -120.0], &[86.0, 256.0, 426.0], 0, 0, 7);
    let mut sky = clean.clone();
    sky[..(0.3 * h as f64) as usize * w * 3].fill(255);
    let detect = |px: &[u8], roi: rowpilot_vision::Roi| {
        VpDetector::new(VpConfig {
            evidence: Evidence::Exg,
            roi,
            ..VpConfig::default()
        })
        .detect(RgbView::packed(px, w, h).unwrap())
    };
    let ground = rowpilot_vision::Roi::rect([0.0, 1.0], [0.35, 1.0]).unwrap();
    let (a, b) = (detect(&clean, ground), detect(&sky, ground));
    assert!(a.center.is_some(), "{a:?}");
    assert_eq!(a, b, "the sky outside the region changed the detection");
    let full = rowpilot_vision::Roi::FULL;
    assert_ne!(
        detect(&clean, full),
        detect(&sky, full),
        "over the whole image the sky must change the light"
    );
}

#[test]
fn a_region_of_interest_ignores_everything_outside_it() {
    let (w, h) = (512, 512);
    let clean = field(w, h, [256.0, -120.0], &[86.0, 256.0, 426.0], 0, 0, 7);
    let mut cluttered = clean.clone();
    let mut s = 5u64;
    for y in 0..h {
        // Up to x = 120: the cells of 4 px whose centres lie left of 0.25 · 512 end at x = 127.
        for x in 0..120 {
            s = s
                .wrapping_mul(6364136223846793005)
                .wrapping_add(1442695040888963407);
            let g = 100 + (s >> 58) as u8;
            let o = (y * w + x) * 3;
            cluttered[o..o + 3].copy_from_slice(&[40, g, 30]);
        }
    }
    let detect = |px: &[u8], roi: rowpilot_vision::Roi| {
        VpDetector::new(VpConfig {
            evidence: Evidence::Exg,
            exg_reference_grey: 0.0,
            roi,
            ..VpConfig::default()
        })
        .detect(RgbView::packed(px, w, h).unwrap())
    };
    let right = rowpilot_vision::Roi::rect([0.25, 1.0], [0.0, 1.0]).unwrap();
    let (a, b) = (detect(&clean, right), detect(&cluttered, right));
    assert_eq!(a, b, "the clutter outside the region changed the detection");
    let xb = b
        .center
        .expect("a centre row")
        .x_at(h as f64 - 1.0)
        .unwrap();
    assert!((xb - 256.0).abs() < 4.0, "centre row at {xb}");
    let full = rowpilot_vision::Roi::FULL;
    let (c, d) = (detect(&clean, full), detect(&cluttered, full));
    assert!(
        d.cover > c.cover + 0.1,
        "the clutter must matter without the region: cover {} against {}",
        d.cover,
        c.cover
    );
    assert_ne!(c, d);
    // The top strip, above the cells that vote (`top_skip`): nothing to detect.
    let sky = rowpilot_vision::Roi::rect([0.0, 1.0], [0.0, 0.08]).unwrap();
    let e = detect(&clean, sky);
    assert!(e.center.is_none() && e.rows.is_empty(), "{e:?}");
    // A trapezoid around the centre row only (the image of a strip of ground), with the learned evidence
    // too: the centre row is found, and no row outside it.
    let strip =
        rowpilot_vision::Roi::quad([[0.45, 0.2], [0.55, 0.2], [0.6, 1.0], [0.4, 1.0]]).unwrap();
    for evidence in [Evidence::Exg, Evidence::Learned] {
        let mut det = VpDetector::new(VpConfig {
            evidence,
            roi: strip,
            ..VpConfig::default()
        });
        let f = det.detect(RgbView::packed(&cluttered, w, h).unwrap());
        let xb = f
            .center
            .expect("a centre row")
            .x_at(h as f64 - 1.0)
            .unwrap();
        assert!((xb - 256.0).abs() < 6.0, "{evidence:?}: centre row at {xb}");
    }
}
