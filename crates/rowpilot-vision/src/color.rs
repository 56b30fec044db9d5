//! Colour indices.
//!
//! * HSV with OpenCV's 8-bit ranges (the thesis uses OpenCV, 2.1.3): H in [0, 180) (degrees / 2), S and V in
//!   [0, 255].
//! * Excess green ExG = 2G − R − B in [−510, 510] and ExG − ExR with ExR = 1.4R − G (Woebbecke, Meyer): plants
//!   are green, soil and stones are grey or brown, so both separate them without a reference histogram.

/// Fixed-point shift of the HSV division tables.
const HSV_SHIFT: u32 = 12;

/// round((255 << 12) / v) for v in 1..=255 (0 for 0): S = Δ·255/V as a multiplication.
const SDIV: [i32; 256] = div_table(255 << HSV_SHIFT, 1);
/// round((180 << 12) / (6Δ)) for Δ in 1..=255: H = 30·(…)/Δ as a multiplication.
const HDIV: [i32; 256] = div_table(180 << HSV_SHIFT, 6);

/// round(num / (k·i)) for i in 1..=255 (no ties occur for these numerators), 0 at i = 0.
const fn div_table(num: i32, k: i32) -> [i32; 256] {
    let mut t = [0i32; 256];
    let mut i = 1;
    while i < 256 {
        let d = k * i as i32;
        t[i] = (2 * num + d) / (2 * d);
        i += 1;
    }
    t
}

/// RGB → HSV, OpenCV 8-bit convention (H in [0, 180), S and V in [0, 255]), computed exactly as OpenCV's
/// `cvtColor(…, COLOR_RGB2HSV)` does for 8-bit images: V = max, S = Δ·255/V and H = 30·(…)/Δ through
/// 12-bit reciprocal tables (so the thesis's histograms, made with OpenCV, bin the same pixels), no division
/// per pixel. The hue sector is chosen in the order R, G, B when channels tie.
#[inline]
pub fn rgb_to_hsv(r: u8, g: u8, b: u8) -> [u8; 3] {
    let (r, g, b) = (r as i32, g as i32, b as i32);
    let v = r.max(g).max(b);
    let diff = v - r.min(g).min(b);
    let half = 1 << (HSV_SHIFT - 1);
    let s = (diff * SDIV[v as usize] + half) >> HSV_SHIFT;
    let h = if v == r {
        g - b
    } else if v == g {
        b - r + 2 * diff
    } else {
        r - g + 4 * diff
    };
    let mut h = (h * HDIV[diff as usize] + half) >> HSV_SHIFT;
    if h < 0 {
        h += 180;
    }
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
        // Values cv2.cvtColor(…, COLOR_RGB2HSV) gives (opencv-python 4.x).
        assert_eq!(rgb_to_hsv(60, 140, 50), [57, 164, 140]);
        assert_eq!(rgb_to_hsv(200, 100, 50), [10, 191, 200]);
        assert_eq!(rgb_to_hsv(10, 20, 200), [118, 242, 200]);
        assert_eq!(rgb_to_hsv(255, 254, 0), [30, 255, 255]);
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
