//! Camera sources for the real-robot mode, published on the bus as the camera node (thesis 4.7, 5.7.1: the
//! camera node feeds the vision node): a V4L2 camera (`/dev/video*`, YUYV or MJPEG, [`crate::v4l2`]), a video
//! file (`.y4m`, MJPEG `.avi`, [`crate::video`]), a folder of images, or the camera frames of an MCAP recording.
//!
//! A live camera paces itself: each frame is published when the driver delivers it, stamped with the driver's
//! CLOCK_MONOTONIC timestamp. Files are published at a fixed rate (`--rate`), stamped with CLOCK_MONOTONIC at
//! publication (the same timeline as the motor node's odometry), cycling at their end. Frames are tightly
//! packed RGB8. When a camera fails (unplugged, stalled, a driver error) the node publishes nothing — the
//! controller node then holds the robot at zero within its 300 ms staleness limit — and reopens the device
//! with exponential backoff (0.1 s doubling to 2 s) until it streams again.

use crate::nodes::rgb_frame_header;
use crate::run::RunError;
use crate::v4l2::{CaptureConfig, V4l2Camera};
use crate::video::{AviReader, Y4mReader};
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
    /// A YUV4MPEG2 video.
    Y4m(Y4mReader),
    /// An MJPEG AVI video.
    Avi(AviReader),
    /// A V4L2 camera (`None` while it is being reopened after a failure).
    Camera {
        /// The device.
        device: PathBuf,
        /// What to ask it for.
        config: CaptureConfig,
        /// The open camera.
        camera: Option<V4l2Camera>,
    },
}

/// One frame's metadata from [`FrameSource::next_frame`].
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct FrameMeta {
    /// Width.
    pub width: u32,
    /// Height.
    pub height: u32,
    /// The capture time (CLOCK_MONOTONIC, ns) for live cameras; `None` for files.
    pub stamp_ns: Option<u64>,
}

/// Decodes an image file (PNG or JPEG, the format from its content) the way up a viewer shows it: its
/// EXIF orientation (a phone's portrait photo is stored sideways with a tag saying so) applied to the
/// pixels, so that rows, seeds and corners are in the coordinates the user sees. A missing or unreadable
/// orientation tag leaves the pixels as stored.
pub fn open_upright(path: &Path) -> image::ImageResult<image::DynamicImage> {
    use image::ImageDecoder;
    let mut decoder = image::ImageReader::open(path)?
        .with_guessed_format()?
        .into_decoder()?;
    let orientation = decoder
        .orientation()
        .unwrap_or(image::metadata::Orientation::NoTransforms);
    let mut img = image::DynamicImage::from_decoder(decoder)?;
    img.apply_orientation(orientation);
    Ok(img)
}

fn err(m: String) -> RunError {
    RunError::Camera(m)
}

impl FrameSource {
    /// Open `spec` with the default capture settings (640×480, 30 Hz, YUYV then MJPEG).
    pub fn open(spec: &Path) -> Result<FrameSource, RunError> {
        Self::open_with(spec, &CaptureConfig::default())
    }

    /// Open `spec`: a V4L2 device (`/dev/video*` or any character device), a `.y4m` or `.avi` video, a folder of
    /// images, or an `.mcap` recording.
    pub fn open_with(spec: &Path, capture: &CaptureConfig) -> Result<FrameSource, RunError> {
        use std::os::unix::fs::FileTypeExt;
        let s = spec.to_string_lossy();
        let is_char_device = std::fs::metadata(spec).is_ok_and(|m| m.file_type().is_char_device());
        if s.starts_with("/dev/video") || is_char_device {
            let camera = V4l2Camera::open(spec, capture).map_err(|e| err(e.to_string()))?;
            return Ok(FrameSource::Camera {
                device: spec.to_path_buf(),
                config: capture.clone(),
                camera: Some(camera),
            });
        }
        let ext = spec
            .extension()
            .and_then(|x| x.to_str())
            .map(|x| x.to_ascii_lowercase())
            .unwrap_or_default();
        match ext.as_str() {
            "y4m" => return Ok(FrameSource::Y4m(Y4mReader::open(spec).map_err(err)?)),
            "avi" => return Ok(FrameSource::Avi(AviReader::open(spec).map_err(err)?)),
            "mp4" | "mkv" | "mov" | "webm" | "h264" | "mjpeg" | "mjpg" => {
                return Err(err(format!(
                    "{s}: `.{ext}` videos are not read; convert with `ffmpeg -i {s} -c:v mjpeg -q:v 3 \
                     out.avi` (or `-pix_fmt yuv420p out.y4m`)"
                )));
            }
            _ => {}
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
            "{s}: not a camera device, a .y4m or .avi video, a folder of images or an .mcap recording"
        )))
    }

    /// True for a live camera (paced by the device, not by a rate).
    pub fn is_live(&self) -> bool {
        matches!(self, FrameSource::Camera { .. })
    }

    /// True unless this is a live camera that was closed after a failure.
    pub fn is_open(&self) -> bool {
        !matches!(self, FrameSource::Camera { camera: None, .. })
    }

    /// The next frame as RGB8 into `buf` (files cycle at their end). A live camera that fails returns the
    /// error once and is reopened by later calls ([`FrameSource::reopen`]).
    pub fn next_frame(&mut self, buf: &mut Vec<u8>) -> Result<FrameMeta, RunError> {
        let file = |(width, height)| FrameMeta {
            width,
            height,
            stamp_ns: None,
        };
        match self {
            FrameSource::Y4m(r) => r.next_frame(buf).map(file).map_err(err),
            FrameSource::Avi(r) => r.next_frame(buf).map(file).map_err(err),
            FrameSource::Camera { device, camera, .. } => {
                let Some(cam) = camera.as_mut() else {
                    return Err(err(format!("{}: camera not open", device.display())));
                };
                match cam.next_frame(buf) {
                    Ok(i) => Ok(FrameMeta {
                        width: i.width,
                        height: i.height,
                        stamp_ns: Some(i.stamp_ns),
                    }),
                    Err(e @ crate::v4l2::V4l2Error::Frame { .. }) => Err(err(e.to_string())),
                    Err(e) => {
                        *camera = None; // close it; reopen() brings it back
                        Err(err(e.to_string()))
                    }
                }
            }
            FrameSource::Folder { .. } | FrameSource::Mcap { .. } => {
                self.next_stored(buf).map(file)
            }
        }
    }

    /// For a live camera that was closed after a failure: try to open it again (Ok(true) when streaming).
    pub fn reopen(&mut self) -> Result<bool, RunError> {
        match self {
            FrameSource::Camera {
                device,
                config,
                camera,
            } => {
                if camera.is_none() {
                    *camera =
                        Some(V4l2Camera::open(device, config).map_err(|e| err(e.to_string()))?);
                }
                Ok(true)
            }
            _ => Ok(true),
        }
    }

    fn next_stored(&mut self, buf: &mut Vec<u8>) -> Result<(u32, u32), RunError> {
        match self {
            FrameSource::Folder { files, next } => {
                let p = &files[*next % files.len()];
                *next += 1;
                let img = open_upright(p)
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
            _ => Err(err("not a folder or a recording".into())),
        }
    }
}

/// The camera node: publish frames of `source` until `stop()` or the bus shuts down — files at `rate_hz`,
/// a live camera as it delivers them. Returns the number of frames published. Errors of a live camera are
/// reported on stderr and the camera is reopened (see the module docs); a file that cannot be read ends the
/// node with its error.
pub fn run_camera_node(
    mut source: FrameSource,
    rate_hz: f64,
    bus_config: &rowpilot_bus::BusConfig,
    stop: &dyn Fn() -> bool,
) -> Result<u64, RunError> {
    use rowpilot_msgs::topics::CAMERA_IMAGE;
    if !(rate_hz.is_finite() && rate_hz > 0.0 && rate_hz <= 200.0) {
        return Err(RunError::Config(format!(
            "camera rate {rate_hz} Hz: must be in (0, 200]"
        )));
    }
    let bus = rowpilot_bus::Bus::<rowpilot_bus::Ipc>::new(&rowpilot_bus::BusConfig {
        node_name: "camera".into(),
        namespace: bus_config.namespace.clone(),
    })
    .map_err(RunError::from_bus)?;
    let live = source.is_live();
    let mut buf = vec![];
    let mut meta = source.next_frame(&mut buf)?;
    // Room for a frame of the first size; a larger frame later (a camera reopened at another size) is
    // published by a publisher of the new size.
    let mut capacity = (meta.width * meta.height * 3) as usize;
    let mut publisher = bus
        .image_publisher(&CAMERA_IMAGE, capacity)
        .map_err(RunError::from_bus)?;
    let period = Duration::from_secs_f64(1.0 / rate_hz);
    let mut next = crate::roboteq_node::monotonic_now();
    let mut seq = 0u64;
    let mut backoff = Duration::from_millis(100);
    let mut have = true;
    let mut bad_frames = 0u64;
    while !stop() && !bus.shutdown_requested() {
        if !have {
            match source.next_frame(&mut buf) {
                Ok(m) => {
                    meta = m;
                    have = true;
                    backoff = Duration::from_millis(100);
                    bad_frames = 0;
                }
                Err(e) if live && source.is_open() => {
                    // One bad frame (a corrupt MJPEG, a buffer the driver flagged): skip it, report the
                    // first of a run.
                    if bad_frames == 0 {
                        eprintln!("camera: {e}; skipping bad frames");
                    }
                    bad_frames += 1;
                    continue;
                }
                Err(e) if live => {
                    eprintln!("camera: {e}; reopening in {} ms", backoff.as_millis());
                    sleep_unless(backoff, stop, &bus);
                    backoff = (backoff * 2).min(Duration::from_secs(2));
                    if let Err(e) = source.reopen() {
                        eprintln!("camera: {e}");
                    }
                    continue;
                }
                Err(e) => return Err(e),
            }
        }
        let now = crate::roboteq_node::monotonic_now();
        if !live {
            if now < next {
                std::thread::sleep((next - now).min(Duration::from_millis(20)));
                continue;
            }
            next += period;
        }
        let need = (meta.width * meta.height * 3) as usize;
        if need > capacity || buf.len() < need {
            if buf.len() < need {
                have = false;
                continue;
            }
            capacity = need;
            publisher = bus
                .image_publisher(&CAMERA_IMAGE, capacity)
                .map_err(RunError::from_bus)?;
        }
        let stamp = meta.stamp_ns.unwrap_or(now.as_nanos() as u64);
        let header = rgb_frame_header(stamp, seq, meta.width, meta.height);
        let mut loan = publisher.loan(header).map_err(RunError::from_bus)?;
        let px = loan.pixels_mut();
        let n = px.len().min(need);
        px[..n].copy_from_slice(&buf[..n]);
        loan.send().map_err(RunError::from_bus)?;
        seq += 1;
        have = false;
    }
    Ok(seq)
}

fn sleep_unless(d: Duration, stop: &dyn Fn() -> bool, bus: &rowpilot_bus::Bus<rowpilot_bus::Ipc>) {
    let end = std::time::Instant::now() + d;
    while std::time::Instant::now() < end && !stop() && !bus.shutdown_requested() {
        std::thread::sleep(Duration::from_millis(10));
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use image::ImageEncoder;

    /// A little-endian EXIF block with one entry: the orientation tag (0x0112, a SHORT) = `o`.
    fn exif_orientation(o: u8) -> Vec<u8> {
        let mut e = b"II\x2a\0\x08\0\0\0\x01\0\x12\x01\x03\0\x01\0\0\0".to_vec();
        e.extend_from_slice(&[o, 0, 0, 0, 0, 0, 0, 0]);
        e
    }

    /// 3 × 2 pixels, each its own grey level, stored with the EXIF orientation `o` (none when 0).
    fn write(path: &Path, o: u8) {
        let px: Vec<u8> = [0u8, 40, 80, 120, 160, 200]
            .iter()
            .flat_map(|&v| [v, v, v])
            .collect();
        let f = std::io::BufWriter::new(std::fs::File::create(path).unwrap());
        let mut enc = image::codecs::png::PngEncoder::new(f);
        if o > 0 {
            enc.set_exif_metadata(exif_orientation(o)).unwrap();
        }
        enc.write_image(&px, 3, 2, image::ExtendedColorType::Rgb8)
            .unwrap();
    }

    #[test]
    fn files_are_read_the_way_up_their_exif_orientation_says() {
        let dir = tempfile::tempdir().unwrap();
        let grey = |img: &image::DynamicImage| -> (u32, u32, Vec<u8>) {
            let g = img.to_luma8();
            (g.width(), g.height(), g.into_raw())
        };
        // Stored:  0  40  80 / 120 160 200.
        for (o, want) in [
            (0u8, (3, 2, vec![0, 40, 80, 120, 160, 200])),
            (1, (3, 2, vec![0, 40, 80, 120, 160, 200])),
            // 3: turned by 180°.
            (3, (3, 2, vec![200, 160, 120, 80, 40, 0])),
            // 6: turned 90° clockwise to be shown (a phone held upright).
            (6, (2, 3, vec![120, 0, 160, 40, 200, 80])),
            // 8: turned 90° counter-clockwise.
            (8, (2, 3, vec![80, 200, 40, 160, 0, 120])),
        ] {
            let p = dir.path().join(format!("o{o}.png"));
            write(&p, o);
            assert_eq!(grey(&open_upright(&p).unwrap()), want, "orientation {o}");
        }
        // The format comes from the content, not the name; a file that is no image is an error.
        let renamed = dir.path().join("really_a_png.jpg");
        std::fs::copy(dir.path().join("o6.png"), &renamed).unwrap();
        assert_eq!(grey(&open_upright(&renamed).unwrap()).0, 2);
        let junk = dir.path().join("junk.png");
        std::fs::write(&junk, b"not an image").unwrap();
        assert!(open_upright(&junk).is_err());
        assert!(open_upright(&dir.path().join("missing.png")).is_err());
    }
}
