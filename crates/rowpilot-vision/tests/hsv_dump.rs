//! Writes our HSV of every 24-bit colour for `tests/bench/hsv_vs_opencv.py`, which compares it with OpenCV's
//! `cvtColor(…, COLOR_RGB2HSV)` (ignored: run by the script).

#[test]
#[ignore = "writes 48 MiB; run by tests/bench/hsv_vs_opencv.py"]
fn dump_hsv_of_every_colour() {
    let Ok(path) = std::env::var("ROWPILOT_HSV_DUMP") else {
        panic!("set ROWPILOT_HSV_DUMP to the output file");
    };
    let mut v = Vec::with_capacity(3 << 24);
    for r in 0..=255u8 {
        for g in 0..=255u8 {
            for b in 0..=255u8 {
                v.extend_from_slice(&rowpilot_vision::color::rgb_to_hsv(r, g, b));
            }
        }
    }
    std::fs::write(path, v).unwrap();
}
