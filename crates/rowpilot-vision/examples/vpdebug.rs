use rowpilot_vision::{RgbView, VpConfig, VpDetector};
fn main() {
    let a: Vec<String> = std::env::args().collect();
    let img = image::open(&a[1]).unwrap().to_rgb8();
    let (w, h) = (img.width() as usize, img.height() as usize);
    let v = RgbView::packed(img.as_raw(), w, h).unwrap();
    let mut d = VpDetector::new(VpConfig::default());
    let det = d.detect(v);
    println!("found vp {:?} q {}", det.vanishing_point, det.quality);
    let vp = det.vanishing_point.unwrap();
    println!("score at found {}", d.score_at(v, vp));
    let gx: f64 = a[2].parse().unwrap();
    let gy: f64 = a[3].parse().unwrap();
    println!("score at gt {}", d.score_at(v, [gx, gy]));
}
