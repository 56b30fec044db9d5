//! `rowpilot hist`: the reference-histogram tool (thesis 5.4.1).

use clap::Args;
use rowpilot_vision::histogram::{HsHistogram, flood_fill};
use rowpilot_vision::plants::ExgGrid;
use rowpilot_vision::{GrayImage, RgbView};
use std::path::PathBuf;

/// Arguments of `rowpilot hist`.
#[derive(Args, Debug)]
pub struct HistArgs {
    /// The field image (JPEG or PNG).
    pub image: PathBuf,
    /// Where to write the histogram.
    #[arg(long, short)]
    pub out: PathBuf,
    /// Seed pixel `X,Y` of a plant (repeatable): flood fill from it selects the crop's pixels.
    #[arg(long, value_parser = parse_xy)]
    pub seed: Vec<(usize, usize)>,
    /// Colour tolerance of the flood fill, per channel.
    #[arg(long, default_value_t = 18)]
    pub tol: u8,
    /// A mask image (non-zero = crop) instead of seeds.
    #[arg(long)]
    pub mask: Option<PathBuf>,
    /// Select the excess-green pixels (above their Otsu threshold), no clicking needed.
    #[arg(long)]
    pub auto: bool,
    /// Hue and saturation bins, `H,S`.
    #[arg(long, default_value = "30,32", value_parser = parse_xy)]
    pub bins: (usize, usize),
    /// Also write a PNG of the selected pixels (the rest darkened).
    #[arg(long)]
    pub preview: Option<PathBuf>,
}

fn parse_xy(s: &str) -> Result<(usize, usize), String> {
    let (a, b) = s
        .split_once(',')
        .ok_or_else(|| format!("`{s}`: expected two numbers `A,B`"))?;
    Ok((
        a.trim()
            .parse()
            .map_err(|_| format!("`{a}` is not a whole number"))?,
        b.trim()
            .parse()
            .map_err(|_| format!("`{b}` is not a whole number"))?,
    ))
}

/// Builds and writes the histogram.
pub fn run(a: &HistArgs) -> Result<(), Box<dyn std::error::Error>> {
    let sources = (!a.seed.is_empty()) as u8 + a.mask.is_some() as u8 + a.auto as u8;
    if sources != 1 {
        return Err("give exactly one of --seed X,Y (repeatable), --mask FILE or --auto".into());
    }
    let img = rowpilot_nodes::camera::open_upright(&a.image)
        .map_err(|e| format!("{}: {e}", a.image.display()))?
        .to_rgb8();
    let (w, h) = (img.width() as usize, img.height() as usize);
    let view = RgbView::packed(img.as_raw(), w, h)?;
    let mut mask = GrayImage::new(w, h);
    if let Some(m) = &a.mask {
        let mi = rowpilot_nodes::camera::open_upright(m)
            .map_err(|e| format!("{}: {e}", m.display()))?
            .to_luma8();
        if (mi.width() as usize, mi.height() as usize) != (w, h) {
            return Err(format!(
                "{}: mask is {}x{}, image is {w}x{h}",
                m.display(),
                mi.width(),
                mi.height()
            )
            .into());
        }
        mask.data.copy_from_slice(mi.as_raw());
    } else if a.auto {
        let mut grid = ExgGrid::default();
        grid.compute(view, 1);
        let t = grid
            .otsu_threshold(10)
            .ok_or("--auto: the image has no green to select")?;
        grid.mask(t, &mut mask);
    } else {
        let mut fill = GrayImage::new(w, h);
        for &(x, y) in &a.seed {
            if x >= w || y >= h {
                return Err(format!("--seed {x},{y} is outside the {w}x{h} image").into());
            }
            flood_fill(view, (x, y), a.tol, &mut fill);
        }
        mask = fill;
    }
    let hist = HsHistogram::from_masked(view, mask.view(), a.bins.0, a.bins.1)?;
    std::fs::write(&a.out, hist.to_text()).map_err(|e| format!("{}: {e}", a.out.display()))?;
    let selected = mask.data.iter().filter(|&&m| m != 0).count();
    eprintln!(
        "{}: {} of {} pixels selected",
        a.out.display(),
        selected,
        w * h
    );
    if let Some(p) = &a.preview {
        let mut buf = img.into_raw();
        for (px, &m) in buf.chunks_exact_mut(3).zip(&mask.data) {
            if m == 0 {
                for c in px.iter_mut() {
                    *c /= 4;
                }
            }
        }
        image::save_buffer(p, &buf, w as u32, h as u32, image::ColorType::Rgb8)
            .map_err(|e| format!("{}: {e}", p.display()))?;
    }
    Ok(())
}
