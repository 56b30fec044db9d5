//! `rowpilot calibrate`: the image → ground homography from a chessboard lying on the ground (thesis 5.3.1).

use clap::Args;
use rowpilot_vision::GrayView;
use rowpilot_vision::chessboard::{find_corners, fit_ground};
use std::path::PathBuf;

/// Arguments of `rowpilot calibrate`.
#[derive(Args, Debug)]
pub struct CalibrateArgs {
    /// Image of the chessboard lying flat on the ground in front of the robot.
    pub image: PathBuf,
    /// Inner corners `COLSxROWS` (e.g. 7x5 for an 8×6-square board).
    #[arg(long, value_parser = parse_pattern)]
    pub pattern: (usize, usize),
    /// Square size (m).
    #[arg(long)]
    pub square: f64,
    /// Ground position `X,Y` (m, base_link) of the top-left inner corner as seen in the image. Image columns run
    /// towards the robot's right (−y), image rows towards the robot (−x).
    #[arg(long, value_parser = parse_xy, allow_hyphen_values = true)]
    pub origin: (f64, f64),
    /// Corner detector quadrant size (px), about a third of a square's size in the image.
    #[arg(long, default_value_t = 8)]
    pub radius: usize,
    /// Output TOML with the homography (image px → ground m) and the fit error.
    #[arg(long, short)]
    pub out: PathBuf,
}

fn parse_pattern(s: &str) -> Result<(usize, usize), String> {
    let (a, b) = s
        .split_once('x')
        .ok_or_else(|| format!("`{s}`: expected COLSxROWS, e.g. 7x5"))?;
    let (c, r) = (
        a.parse().map_err(|_| format!("`{a}` is not a number"))?,
        b.parse().map_err(|_| format!("`{b}` is not a number"))?,
    );
    if c < 2 || r < 2 {
        return Err("the pattern needs at least 2x2 inner corners".into());
    }
    Ok((c, r))
}

fn parse_xy(s: &str) -> Result<(f64, f64), String> {
    let (a, b) = s
        .split_once(',')
        .ok_or_else(|| format!("`{s}`: expected X,Y"))?;
    Ok((
        a.trim()
            .parse()
            .map_err(|_| format!("`{a}` is not a number"))?,
        b.trim()
            .parse()
            .map_err(|_| format!("`{b}` is not a number"))?,
    ))
}

/// Finds the board, fits the homography, writes it.
pub fn run(a: &CalibrateArgs) -> Result<(), Box<dyn std::error::Error>> {
    if !(a.square.is_finite() && a.square > 0.0) {
        return Err(format!(
            "--square must be a positive length in metres, got {}",
            a.square
        )
        .into());
    }
    let img = rowpilot_nodes::camera::open_upright(&a.image)
        .map_err(|e| format!("{}: {e}", a.image.display()))?
        .to_luma8();
    let (w, h) = (img.width() as usize, img.height() as usize);
    let view = GrayView::new(img.as_raw(), w, h, w)?;
    let corners = find_corners(view, a.pattern.0, a.pattern.1, a.radius)
        .map_err(|e| format!("{}: {e}", a.image.display()))?;
    let (hm, rms) = fit_ground(
        &corners,
        [a.origin.0, a.origin.1],
        [0.0, -a.square],
        [-a.square, 0.0],
    )?;
    let m = hm.0;
    let text = format!(
        "# rowpilot calibrate: image (px) -> ground (m, base_link) homography from {}\n\
         # {}x{} inner corners, square {} m; RMS fit error on the ground {:.6} m\n\
         homography = [\n  [{:e}, {:e}, {:e}],\n  [{:e}, {:e}, {:e}],\n  [{:e}, {:e}, {:e}],\n]\nrms_m = {:e}\n",
        a.image.display(),
        a.pattern.0,
        a.pattern.1,
        a.square,
        rms,
        m[(0, 0)],
        m[(0, 1)],
        m[(0, 2)],
        m[(1, 0)],
        m[(1, 1)],
        m[(1, 2)],
        m[(2, 0)],
        m[(2, 1)],
        m[(2, 2)],
        rms
    );
    std::fs::write(&a.out, text).map_err(|e| format!("{}: {e}", a.out.display()))?;
    eprintln!(
        "{}: {} corners, RMS {:.2} mm on the ground",
        a.out.display(),
        corners.points.len(),
        rms * 1e3
    );
    Ok(())
}
