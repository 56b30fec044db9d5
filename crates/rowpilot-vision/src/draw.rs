//! Drawing on owned RGB buffers, for overlays and debug mosaics.

/// Draws a line of the given thickness (px) into a packed RGB8 buffer of `width × height`.
pub fn line(
    buf: &mut [u8],
    width: usize,
    height: usize,
    seg: [f64; 4],
    color: [u8; 3],
    thickness: usize,
) {
    let [x1, y1, x2, y2] = seg;
    if ![x1, y1, x2, y2].iter().all(|v| v.is_finite()) {
        return;
    }
    let steps = ((x2 - x1).abs().max((y2 - y1).abs()).ceil() as usize).clamp(1, 100_000);
    let r = thickness as isize / 2;
    for i in 0..=steps {
        let t = i as f64 / steps as f64;
        let (x, y) = (
            (x1 + t * (x2 - x1)).round() as isize,
            (y1 + t * (y2 - y1)).round() as isize,
        );
        for dy in -r..=r {
            for dx in -r..=r {
                let (px, py) = (x + dx, y + dy);
                if px >= 0 && py >= 0 && (px as usize) < width && (py as usize) < height {
                    let o = (py as usize * width + px as usize) * 3;
                    buf[o..o + 3].copy_from_slice(&color);
                }
            }
        }
    }
}
