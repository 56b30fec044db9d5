//! PNG plots of a run: the trajectory coloured by state over the field's rows (like thesis Fig. 6.10 / 7.10
//! top) and the state over time (Fig. 7.10 bottom). Plain pixels with the `image` crate.

use image::{Rgb, RgbImage};
use rowpilot_nodes::run::Sample;
use rowpilot_sim::Field;

fn state_color(state: u32) -> Rgb<u8> {
    match state {
        1 => Rgb([110, 110, 110]),
        2 => Rgb([30, 100, 220]),
        3 => Rgb([235, 130, 20]),
        4 => Rgb([150, 60, 190]),
        5 => Rgb([20, 160, 60]),
        _ => Rgb([220, 30, 30]),
    }
}

fn line(img: &mut RgbImage, a: (f64, f64), b: (f64, f64), c: Rgb<u8>, thick: i32) {
    let n = ((b.0 - a.0).abs().max((b.1 - a.1).abs()).ceil() as usize).max(1);
    for k in 0..=n {
        let t = k as f64 / n as f64;
        let (x, y) = (
            (a.0 + t * (b.0 - a.0)).round() as i32,
            (a.1 + t * (b.1 - a.1)).round() as i32,
        );
        for dy in -thick / 2..=thick / 2 {
            for dx in -thick / 2..=thick / 2 {
                let (px, py) = (x + dx, y + dy);
                if px >= 0 && py >= 0 && (px as u32) < img.width() && (py as u32) < img.height() {
                    img.put_pixel(px as u32, py as u32, c);
                }
            }
        }
    }
}

/// The trajectory over the rows, coloured by state (grey start, blue follow, orange turn, purple detect).
pub fn trajectory(
    field: &Field,
    samples: &[Sample],
    path: &std::path::Path,
) -> Result<(), image::ImageError> {
    let [mut x0, mut y0, mut x1, mut y1] = field.bounds;
    for s in samples {
        x0 = x0.min(s.x_m - 0.5);
        x1 = x1.max(s.x_m + 0.5);
        y0 = y0.min(s.y_m - 0.5);
        y1 = y1.max(s.y_m + 0.5);
    }
    let scale = (1400.0 / (x1 - x0)).min(900.0 / (y1 - y0));
    let (w, h) = (
        ((x1 - x0) * scale).ceil() as u32 + 20,
        ((y1 - y0) * scale).ceil() as u32 + 20,
    );
    let mut img = RgbImage::from_pixel(w, h, Rgb([250, 248, 240]));
    let to = |x: f64, y: f64| (10.0 + (x - x0) * scale, h as f64 - 10.0 - (y - y0) * scale);
    for r in &field.rows {
        let c = if r.followed {
            Rgb([40, 150, 40])
        } else {
            Rgb([170, 215, 160])
        };
        let mut prev = to(r.x0, r.y_at(r.x0));
        let mut x = r.x0;
        while x < r.x1 {
            x = (x + 0.2).min(r.x1);
            let p = to(x, r.y_at(x));
            line(&mut img, prev, p, c, 2);
            prev = p;
        }
    }
    for pair in samples.windows(2) {
        line(
            &mut img,
            to(pair[0].x_m, pair[0].y_m),
            to(pair[1].x_m, pair[1].y_m),
            state_color(pair[0].state),
            3,
        );
    }
    img.save(path)
}

/// The state (1–4; 5 done, 6 aborted) over time.
pub fn states(samples: &[Sample], path: &std::path::Path) -> Result<(), image::ImageError> {
    let (w, h) = (1200u32, 260u32);
    let mut img = RgbImage::from_pixel(w, h, Rgb([250, 248, 240]));
    let t1 = samples.last().map(|s| s.t_s).unwrap_or(1.0).max(1e-3);
    let y_of = |s: u32| 20.0 + (4.0 - s.min(4) as f64) * 60.0;
    for s in 1..=4 {
        line(
            &mut img,
            (0.0, y_of(s)),
            (w as f64, y_of(s)),
            Rgb([225, 225, 225]),
            1,
        );
    }
    for pair in samples.windows(2) {
        let (a, b) = (&pair[0], &pair[1]);
        let (xa, xb) = (a.t_s / t1 * (w - 1) as f64, b.t_s / t1 * (w - 1) as f64);
        line(
            &mut img,
            (xa, y_of(a.state)),
            (xb, y_of(a.state)),
            state_color(a.state),
            4,
        );
        if b.state != a.state {
            line(
                &mut img,
                (xb, y_of(a.state)),
                (xb, y_of(b.state)),
                Rgb([90, 90, 90]),
                1,
            );
        }
    }
    img.save(path)
}
