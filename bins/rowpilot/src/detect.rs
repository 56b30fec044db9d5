//! `rowpilot detect <image|dir>... --out DIR [--overlay]`: the format `crdld_eval.py` scores.

use clap::Args;
use rowpilot_vision::mosaic::Tile;
use rowpilot_vision::{
    Detection, RgbView, ThesisConfig, ThesisDetector, ThesisMethod, VpConfig, VpDetector,
};
use std::path::{Path, PathBuf};
use std::time::Instant;

/// Arguments of `rowpilot detect`.
#[derive(Args, Debug)]
pub struct DetectArgs {
    /// Images (JPEG or PNG) or directories of images.
    #[arg(required = true)]
    pub inputs: Vec<PathBuf>,
    /// Output directory.
    #[arg(long, short)]
    pub out: PathBuf,
    /// Detector: `1` (thesis Method 1), `2` (thesis Method 2) or `ours` (vanishing-point model).
    #[arg(long, default_value = "ours")]
    pub method: String,
    /// Detector configuration (TOML, keys of the detector's configuration; default: built in).
    #[arg(long)]
    pub config: Option<PathBuf>,
    /// The learned evidence's net instead of the embedded ones (`tests/bench/train_rownet.py` writes one);
    /// given more than once, an ensemble whose logits are averaged. Only with `--method ours`.
    #[arg(long, value_name = "WEIGHTS")]
    pub rownet: Vec<PathBuf>,
    /// The rectified pass's net instead of the embedded one (`[vp] rectified = true`; `train_rownet.py
    /// --rectified` writes one); given more than once, an ensemble. Only with `--method ours`.
    #[arg(long, value_name = "WEIGHTS")]
    pub rownet_rectified: Vec<PathBuf>,
    /// Also write STEM.png with the rows drawn.
    #[arg(long)]
    pub overlay: bool,
    /// Also write STEM.mosaic.png: input, masks and the detection side by side (thesis Fig. 5.13).
    #[arg(long)]
    pub mosaic: bool,
}

fn collect(inputs: &[PathBuf]) -> Result<Vec<PathBuf>, String> {
    let mut files = Vec::new();
    for p in inputs {
        if p.is_dir() {
            let mut v: Vec<PathBuf> = std::fs::read_dir(p)
                .map_err(|e| format!("{}: {e}", p.display()))?
                .filter_map(|e| e.ok().map(|e| e.path()))
                .filter(|f| {
                    f.extension().and_then(|x| x.to_str()).is_some_and(|x| {
                        matches!(x.to_ascii_lowercase().as_str(), "jpg" | "jpeg" | "png")
                    })
                })
                .collect();
            v.sort();
            files.extend(v);
        } else if p.is_file() {
            files.push(p.clone());
        } else {
            return Err(format!("{}: no such file or directory", p.display()));
        }
    }
    Ok(files)
}

/// The chosen detector (also what the Python bindings run, so both give the same rows).
pub enum Detector {
    /// Our vanishing-point detector.
    Ours(Box<VpDetector>),
    /// The thesis's Method 1 or 2.
    Thesis(Box<ThesisDetector>),
}

impl Detector {
    /// The detector for `method` (`1`, `2` or `ours`) with the configuration `config` = (TOML text, where it
    /// came from for error messages), or the defaults.
    pub fn new(method: &str, config: Option<(&str, &Path)>) -> Result<Self, String> {
        let err = |e: rowpilot_config::ConfigError| e.to_string();
        Ok(match method {
            "ours" => Detector::Ours(Box::new(VpDetector::new(match config {
                Some((t, o)) => rowpilot_config::from_str::<VpConfig>(t, o).map_err(err)?,
                None => VpConfig::default(),
            }))),
            m @ ("1" | "2") => {
                let cfg = match config {
                    Some((t, o)) => rowpilot_config::from_str::<ThesisConfig>(t, o).map_err(err)?,
                    None => ThesisConfig::default(),
                };
                let method = if m == "1" {
                    ThesisMethod::Method1
                } else {
                    ThesisMethod::Method2
                };
                Detector::Thesis(Box::new(ThesisDetector::new(method, cfg)))
            }
            other => return Err(format!("method {other}: expected 1, 2 or ours")),
        })
    }

    /// The learned evidence's nets from weight files (an ensemble if more than one; see `--rownet`).
    pub fn set_rownet(&mut self, files: &[PathBuf]) -> Result<(), String> {
        let nets = self.nets("--rownet", files)?;
        if let Detector::Ours(vp) = self {
            vp.set_rownet(Some(nets));
        }
        Ok(())
    }

    /// The rectified pass's nets from weight files (see `--rownet-rectified`).
    pub fn set_rectified_rownet(&mut self, files: &[PathBuf]) -> Result<(), String> {
        let nets = self.nets("--rownet-rectified", files)?;
        if let Detector::Ours(vp) = self {
            vp.set_rectified_rownet(Some(nets));
        }
        Ok(())
    }

    /// An ensemble from weight files, for the option `flag` (which only our detector has).
    fn nets(
        &self,
        flag: &str,
        files: &[PathBuf],
    ) -> Result<std::sync::Arc<rowpilot_vision::rownet::Ensemble>, String> {
        if !matches!(self, Detector::Ours(_)) {
            return Err(format!("{flag}: only with --method ours"));
        }
        let bytes = files
            .iter()
            .map(|f| {
                std::fs::read(f)
                    .map(|b| (f.display().to_string(), b))
                    .map_err(|e| format!("{flag} {}: {e}", f.display()))
            })
            .collect::<Result<Vec<_>, _>>()?;
        let named: Vec<(&str, &[u8])> = bytes.iter().map(|(n, b)| (n.as_str(), &b[..])).collect();
        let nets = rowpilot_vision::rownet::Ensemble::from_files(&named)
            .map_err(|e| format!("{flag} {e}"))?;
        Ok(std::sync::Arc::new(nets))
    }

    /// Detect the rows of one image.
    pub fn detect(&mut self, img: RgbView<'_>) -> Detection {
        match self {
            Detector::Ours(d) => d.detect(img),
            Detector::Thesis(d) => d.detect(img),
        }
    }
}

/// Runs the detector on every input.
pub fn run(a: &DetectArgs) -> Result<(), Box<dyn std::error::Error>> {
    let text = match &a.config {
        Some(p) => Some(rowpilot_config::read(p)?),
        None => None,
    };
    let config = text.as_deref().zip(a.config.as_deref());
    let mut det = Detector::new(&a.method, config).map_err(|e| {
        if e.starts_with("method ") {
            format!("--{e}")
        } else {
            e
        }
    })?;
    if !a.rownet.is_empty() {
        det.set_rownet(&a.rownet)?;
    }
    if !a.rownet_rectified.is_empty() {
        det.set_rectified_rownet(&a.rownet_rectified)?;
    }
    let files = collect(&a.inputs)?;
    std::fs::create_dir_all(&a.out).map_err(|e| format!("{}: {e}", a.out.display()))?;
    let (mut n, mut failed, mut total_ms) = (0usize, 0usize, 0.0f64);
    for f in &files {
        match detect_one(&mut det, f, &a.out, a.overlay, a.mosaic) {
            Ok(ms) => {
                n += 1;
                total_ms += ms;
            }
            Err(e) => {
                failed += 1;
                eprintln!("rowpilot detect: {}: {e}", f.display());
            }
        }
    }
    eprintln!(
        "{n} images, {failed} unreadable, mean detection time {:.3} ms",
        if n > 0 { total_ms / n as f64 } else { 0.0 }
    );
    if n == 0 && failed > 0 {
        return Err("no image could be read".into());
    }
    Ok(())
}

fn detect_one(
    det: &mut Detector,
    file: &Path,
    out: &Path,
    overlay: bool,
    mosaic: bool,
) -> Result<f64, String> {
    let img = rowpilot_nodes::camera::open_upright(file)
        .map_err(|e| e.to_string())?
        .to_rgb8();
    let (w, h) = (img.width() as usize, img.height() as usize);
    let view = RgbView::packed(img.as_raw(), w, h).map_err(|e| e.to_string())?;
    let t0 = Instant::now();
    let d = det.detect(view);
    let ms = t0.elapsed().as_secs_f64() * 1e3;
    let stem = file.file_stem().and_then(|s| s.to_str()).unwrap_or("image");
    let json = serde_json::json!({
        "rows": d.rows.iter().map(|s| s.to_array()).collect::<Vec<_>>(),
        "center": d.center.map(|s| s.to_array()),
        "width": w,
        "height": h,
        "time_ms": ms,
        "quality": d.quality,
        "vanishing_point": d.vanishing_point,
        "evidence": d.evidence.map(|e| e.name()),
        "comb": d.comb,
        "cover": d.cover,
        "structure": d.structure,
    });
    let path = out.join(format!("{stem}.json"));
    std::fs::write(&path, json.to_string()).map_err(|e| format!("{}: {e}", path.display()))?;
    if mosaic {
        let mut buf = Vec::new();
        let (mw, mh) = match &*det {
            Detector::Ours(vp) => {
                let mut m = rowpilot_vision::GrayImage::default();
                vp.plant_mask(&mut m);
                rowpilot_vision::mosaic::compose(
                    &[Tile::Rgb(view), Tile::Gray(&m)],
                    w,
                    h,
                    &d,
                    &mut buf,
                )
            }
            Detector::Thesis(t) => rowpilot_vision::mosaic::compose(
                &[
                    Tile::Rgb(view),
                    Tile::Gray(t.mask()),
                    Tile::Gray(t.closed()),
                ],
                w,
                h,
                &d,
                &mut buf,
            ),
        };
        // The region of interest on the last tile (the detection's), where the thesis's Fig. 5.13 shows
        // its crop.
        let roi = match &*det {
            Detector::Ours(vp) => vp.config.roi,
            Detector::Thesis(t) => t.config.roi,
        };
        rowpilot_vision::mosaic::outline_roi(&mut buf, mw, w, mh, mw / w - 1, &roi);
        let png = out.join(format!("{stem}.mosaic.png"));
        image::save_buffer(&png, &buf, mw as u32, mh as u32, image::ColorType::Rgb8)
            .map_err(|e| format!("{}: {e}", png.display()))?;
    }
    if overlay {
        let mut buf = img.into_raw();
        for r in &d.rows {
            rowpilot_vision::draw::line(&mut buf, w, h, r.to_array(), [40, 140, 255], 2);
        }
        if let Some(c) = d.center {
            rowpilot_vision::draw::line(&mut buf, w, h, c.to_array(), [255, 40, 20], 4);
        }
        let png = out.join(format!("{stem}.png"));
        image::save_buffer(&png, &buf, w as u32, h as u32, image::ColorType::Rgb8)
            .map_err(|e| format!("{}: {e}", png.display()))?;
    }
    Ok(ms)
}
