//! Camera sources for the real-robot mode: a folder of images or the camera frames of an MCAP recording,
//! published on the bus as the camera node (thesis 4.7, 5.7.1: the camera node feeds the vision node).
//!
//! Frames are published at a fixed rate, stamped with CLOCK_MONOTONIC at publication (the same timeline as
//! the motor node's odometry), as tightly packed RGB8. A V4L2 device (`/dev/video*`) is refused with a clear
//! error: capture from a real camera is not built yet.

use crate::nodes::rgb_frame_header;
use crate::run::RunError;
use std::path::{Path, PathBuf};
use std::time::Duration;

/// Where frames come from.
pub enum FrameSource {
    /// Image files of a folder (PNG or JPEG), in name order.
    Folder {
        /// The files.
        files: Vec<PathBuf>,
        /// Next index.
        next: usize,
    },
    /// The `/camera/image_raw` frames of a recording.
    Mcap {
        /// (width, height, RGB pixels).
        frames: Vec<(u32, u32, Vec<u8>)>,
        /// Next index.
        next: usize,
    },
}

fn err(m: String) -> RunError {
    RunError::Config(m)
}

impl FrameSource {
    /// Open `spec`: a folder, an `.mcap` file, or (refused) a V4L2 device.
    pub fn open(spec: &Path) -> Result<FrameSource, RunError> {
        let s = spec.to_string_lossy();
        if s.starts_with("/dev/video") {
            return Err(err(format!(
                "{s}: V4L2 capture is not built yet; use a folder of images or an MCAP recording"
            )));
        }
        if spec.is_dir() {
            let mut files: Vec<PathBuf> = std::fs::read_dir(spec)
                .map_err(|e| err(format!("{s}: {e}")))?
                .filter_map(|e| e.ok().map(|e| e.path()))
                .filter(|p| {
                    p.extension().and_then(|x| x.to_str()).is_some_and(|x| {
                        matches!(x.to_ascii_lowercase().as_str(), "png" | "jpg" | "jpeg")
                    })
                })
                .collect();
            files.sort();
            if files.is_empty() {
                return Err(err(format!("{s}: no .png or .jpg images")));
            }
            return Ok(FrameSource::Folder { files, next: 0 });
        }
        if s.ends_with(".mcap") {
            let mut frames = vec![];
            let mut bad = None;
            let truncated = rowpilot_log::read_messages(spec, Some("/camera/image_raw"), |m| {
                match rowpilot_log::decode_raw_image(&m.data) {
                    Ok(img) if img.encoding == "rgb8" => {
                        let (w, h, step) =
                            (img.width as usize, img.height as usize, img.step as usize);
                        let mut px = Vec::with_capacity(w * h * 3);
                        for r in 0..h {
                            if let Some(row) = img.data.get(r * step..r * step + w * 3) {
                                px.extend_from_slice(row);
                            }
                        }
                        if px.len() == w * h * 3 {
                            frames.push((img.width, img.height, px));
                        }
                    }
                    Ok(img) => bad = Some(format!("encoding {}", img.encoding)),
                    Err(e) => bad = Some(e),
                }
            })
            .map_err(|e| err(e.to_string()))?;
            if frames.is_empty() {
                return Err(err(format!(
                    "{s}: no rgb8 frames on /camera/image_raw{}",
                    bad.map(|b| format!(" ({b})")).unwrap_or_default()
                )));
            }
            let _ = truncated;
            return Ok(FrameSource::Mcap { frames, next: 0 });
        }
        Err(err(format!(
            "{s}: not a folder of images, an .mcap recording or a /dev/video device"
        )))
    }

    /// Number of frames.
    pub fn len(&self) -> usize {
        match self {
            FrameSource::Folder { files, .. } => files.len(),
            FrameSource::Mcap { frames, .. } => frames.len(),
        }
    }

    /// True if there are none.
    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }

    /// The next frame as RGB8 into `buf` (cycling through the source); returns (width, height).
    pub fn next_frame(&mut self, buf: &mut Vec<u8>) -> Result<(u32, u32), RunError> {
        match self {
            FrameSource::Folder { files, next } => {
                let p = &files[*next % files.len()];
                *next += 1;
                let img = image::open(p)
                    .map_err(|e| err(format!("{}: {e}", p.display())))?
                    .to_rgb8();
                buf.clear();
                buf.extend_from_slice(img.as_raw());
                Ok((img.width(), img.height()))
            }
            FrameSource::Mcap { frames, next } => {
                let (w, h, px) = &frames[*next % frames.len()];
                *next += 1;
                buf.clear();
                buf.extend_from_slice(px);
                Ok((*w, *h))
            }
        }
    }
}

/// The camera node: publish frames of `source` at `rate_hz` until `stop()` or the bus shuts down. Returns the
/// number of frames published.
pub fn run_camera_node(
    mut source: FrameSource,
    rate_hz: f64,
    bus_config: &rowpilot_bus::BusConfig,
    stop: &dyn Fn() -> bool,
) -> Result<u64, RunError> {
    use rowpilot_msgs::topics::CAMERA_IMAGE;
    if !(rate_hz.is_finite() && rate_hz > 0.0 && rate_hz <= 200.0) {
        return Err(err(format!(
            "camera rate {rate_hz} Hz: must be in (0, 200]"
        )));
    }
    let bus = rowpilot_bus::Bus::<rowpilot_bus::Ipc>::new(&rowpilot_bus::BusConfig {
        node_name: "camera".into(),
        namespace: bus_config.namespace.clone(),
    })
    .map_err(RunError::from_bus)?;
    let mut buf = vec![];
    let (w, h) = source.next_frame(&mut buf)?;
    let mut publisher = bus
        .image_publisher(&CAMERA_IMAGE, (w * h * 3) as usize)
        .map_err(RunError::from_bus)?;
    let period = Duration::from_secs_f64(1.0 / rate_hz);
    let mut next = crate::roboteq_node::monotonic_now();
    let mut seq = 0u64;
    let mut dims = (w, h);
    while !stop() && !bus.shutdown_requested() {
        let now = crate::roboteq_node::monotonic_now();
        if now < next {
            std::thread::sleep((next - now).min(Duration::from_millis(20)));
            continue;
        }
        next += period;
        let header = rgb_frame_header(now.as_nanos() as u64, seq, dims.0, dims.1);
        let mut loan = publisher.loan(header).map_err(RunError::from_bus)?;
        let px = loan.pixels_mut();
        let n = px.len().min(buf.len());
        px[..n].copy_from_slice(&buf[..n]);
        loan.send().map_err(RunError::from_bus)?;
        seq += 1;
        dims = source.next_frame(&mut buf)?;
    }
    Ok(seq)
}
