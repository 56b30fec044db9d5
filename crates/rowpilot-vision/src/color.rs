//! Colour indices.
//!
//! * HSV with OpenCV's 8-bit ranges (the thesis uses OpenCV, 2.1.3): H in [0, 180) (degrees / 2), S and V in
//!   [0, 255].
//! * Excess green ExG = 2G − R − B in [−510, 510] and ExG − ExR with ExR = 1.4R − G (Woebbecke, Meyer): plants
//!   are green, soil and stones are grey or brown, so both separate them without a reference histogram.

/// RGB → HSV, OpenCV 8-bit convention (H in [0, 180), S and V in [0, 255]).
#[inline]
pub fn rgb_to_hsv(r: u8, g: u8, b: u8) -> [u8; 3] {
    let (r, g, b) = (r as i32, g as i32, b as i32);
    let v = r.max(g).max(b);
    let min = r.min(g).min(b);
    let delta = v - min;
    let s = if v == 0 { 0 } else { (255 * delta + v / 2) / v };
    if delta == 0 {
        return [0, s as u8, v as u8];
    }
    // Hue in degrees ×2 resolution: OpenCV computes h = 60·(…)/delta, then /2.
    let h60 = if v == r {
        60.0 * (g - b) as f32 / delta as f32
    } else if v == g {
        120.0 + 60.0 * (b - r) as f32 / delta as f32
    } else {
        240.0 + 60.0 * (r - g) as f32 / delta as f32
    };
    let h = if h60 < 0.0 { h60 + 360.0 } else { h60 };
    let h = ((h / 2.0).round() as i32) % 180;
    [h as u8, s as u8, v as u8]
}

/// Excess green 2G − R − B.
#[inline]
pub fn exg(r: u8, g: u8, b: u8) -> i32 {
    2 * g as i32 - r as i32 - b as i32
}

/// ExG − ExR = (2G − R − B) − (1.4R − G) = 3G − 2.4R − B, scaled by 5 to stay integral: 15G − 12R − 5B.
#[inline]
pub fn exg_minus_exr_x5(r: u8, g: u8, b: u8) -> i32 {
    15 * g as i32 - 12 * r as i32 - 5 * b as i32
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn hsv_matches_opencv_on_primaries() {
        assert_eq!(rgb_to_hsv(255, 0, 0), [0, 255, 255]);
        assert_eq!(rgb_to_hsv(0, 255, 0), [60, 255, 255]);
        assert_eq!(rgb_to_hsv(0, 0, 255), [120, 255, 255]);
        assert_eq!(rgb_to_hsv(0, 0, 0), [0, 0, 0]);
        assert_eq!(rgb_to_hsv(128, 128, 128), [0, 0, 128]);
        assert_eq!(rgb_to_hsv(255, 0, 255)[0], 150);
        for r in (0..=255).step_by(17) {
            for g in (0..=255).step_by(17) {
                for b in (0..=255).step_by(17) {
                    let [h, _, v] = rgb_to_hsv(r, g, b);
                    assert!(h < 180);
                    assert_eq!(v, r.max(g).max(b));
                }
            }
        }
    }

    #[test]
    fn exg_separates_green_from_grey() {
        assert!(exg(60, 140, 50) > 100);
        assert_eq!(exg(120, 120, 120), 0);
        assert!(exg_minus_exr_x5(60, 140, 50) > 0);
        assert!(exg_minus_exr_x5(140, 100, 60) < 0);
    }
}
