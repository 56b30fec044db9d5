//! V4L2 capture (Linux): the real robot's USB camera (thesis 4.7) as a frame source.
//!
//! Streaming I/O with memory-mapped driver buffers, straight on the kernel's ioctl interface
//! (`linux/videodev2.h`; the structures below are laid out as the kernel's, sizes and request numbers are
//! tested against the header's values for 64-bit Linux):
//!
//! 1. `VIDIOC_QUERYCAP`: the device must capture video and stream;
//! 2. `VIDIOC_S_FMT`: ask for the wanted size in YUYV or MJPEG (in the order of [`PixelFormat`] preference);
//!    the driver answers with what it will really deliver (size, format, bytes per line), which we use;
//! 3. `VIDIOC_S_PARM`: ask for the frame rate (drivers may round it);
//! 4. `VIDIOC_REQBUFS` (4 buffers) + `VIDIOC_QUERYBUF` + `mmap`, queue them all, `VIDIOC_STREAMON`;
//! 5. per frame: `poll` with a timeout, `VIDIOC_DQBUF`, convert to RGB8 (YUYV BT.601 limited range →
//!    [`rowpilot_vision::pixfmt`]; MJPEG → [`crate::video::decode_mjpeg`]), `VIDIOC_QBUF` the buffer back.
//!
//! Frames are stamped with the driver's timestamp when it is CLOCK_MONOTONIC (the same clock as the motor
//! node's odometry), else with the time of dequeueing. Dropping the camera stops streaming and unmaps.

use std::ffi::c_void;
use std::os::fd::{AsRawFd, OwnedFd};
use std::path::{Path, PathBuf};
use std::time::Duration;

/// Pixel formats we read.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum PixelFormat {
    /// YUYV 4:2:2 (`YUYV`).
    Yuyv,
    /// Motion JPEG (`MJPG`), one JPEG per frame.
    Mjpeg,
}

impl PixelFormat {
    /// The V4L2 fourcc.
    pub fn fourcc(self) -> u32 {
        match self {
            PixelFormat::Yuyv => fourcc(b"YUYV"),
            PixelFormat::Mjpeg => fourcc(b"MJPG"),
        }
    }
}

/// `v4l2_fourcc(a, b, c, d)`.
pub const fn fourcc(c: &[u8; 4]) -> u32 {
    (c[0] as u32) | (c[1] as u32) << 8 | (c[2] as u32) << 16 | (c[3] as u32) << 24
}

fn fourcc_text(f: u32) -> String {
    f.to_le_bytes()
        .iter()
        .map(|&b| if b.is_ascii_graphic() { b as char } else { '?' })
        .collect()
}

/// What to ask the camera for.
#[derive(Debug, Clone)]
pub struct CaptureConfig {
    /// Wanted width (the driver may choose another; the real one is used).
    pub width: u32,
    /// Wanted height.
    pub height: u32,
    /// Wanted frames per second.
    pub fps: u32,
    /// Formats in order of preference.
    pub formats: Vec<PixelFormat>,
    /// A frame must arrive within this time, or [`V4l2Error::Timeout`].
    pub timeout: Duration,
}

impl Default for CaptureConfig {
    fn default() -> Self {
        CaptureConfig {
            width: 640,
            height: 480,
            fps: 30,
            formats: vec![PixelFormat::Yuyv, PixelFormat::Mjpeg],
            timeout: Duration::from_millis(1000),
        }
    }
}

/// Capture errors, each naming the device.
#[derive(Debug, thiserror::Error)]
pub enum V4l2Error {
    /// open/ioctl/mmap failed.
    #[error("{}: {what}: {err}", .device.display())]
    Os {
        /// Device path.
        device: PathBuf,
        /// The call.
        what: &'static str,
        /// errno.
        err: std::io::Error,
    },
    /// Not a capture device, or no format we read.
    #[error("{}: {why}", .device.display())]
    Unsupported {
        /// Device path.
        device: PathBuf,
        /// Why.
        why: UnsupportedWhy,
    },
    /// No frame within the timeout (camera unplugged or stalled).
    #[error("{}: no frame within {ms} ms", .device.display())]
    Timeout {
        /// Device path.
        device: PathBuf,
        /// Timeout in ms.
        ms: u128,
    },
    /// A frame could not be converted.
    #[error("{}: bad frame: {why}", .device.display())]
    Frame {
        /// Device path.
        device: PathBuf,
        /// Why.
        why: String,
    },
}

/// Why a device cannot be used.
#[derive(Debug, thiserror::Error)]
pub enum UnsupportedWhy {
    /// `VIDIOC_QUERYCAP` failed with ENOTTY/EINVAL.
    #[error("not a V4L2 device")]
    NotV4l2,
    /// No capture or no streaming capability.
    #[error("the device cannot stream video capture (capabilities {0:#x})")]
    NoCapture(u32),
    /// The driver offers none of the wanted formats.
    #[error("the camera offers none of {wanted}; it proposed {offered}")]
    Format {
        /// Wanted.
        wanted: String,
        /// What S_FMT returned.
        offered: String,
    },
}

// --- kernel ABI (linux/videodev2.h) ---------------------------------------------------------------------

const BUF_TYPE_VIDEO_CAPTURE: u32 = 1;
const MEMORY_MMAP: u32 = 1;
const FIELD_NONE: u32 = 1;
const CAP_VIDEO_CAPTURE: u32 = 0x0000_0001;
const CAP_STREAMING: u32 = 0x0400_0000;
const CAP_DEVICE_CAPS: u32 = 0x8000_0000;
const BUF_FLAG_TIMESTAMP_MASK: u32 = 0x0000_e000;
const BUF_FLAG_TIMESTAMP_MONOTONIC: u32 = 0x0000_2000;
const BUF_FLAG_ERROR: u32 = 0x0000_0040;

#[repr(C)]
#[derive(Clone, Copy)]
struct Capability {
    driver: [u8; 16],
    card: [u8; 32],
    bus_info: [u8; 32],
    version: u32,
    capabilities: u32,
    device_caps: u32,
    reserved: [u32; 3],
}

#[repr(C)]
#[derive(Clone, Copy)]
struct PixFormat {
    width: u32,
    height: u32,
    pixelformat: u32,
    field: u32,
    bytesperline: u32,
    sizeimage: u32,
    colorspace: u32,
    priv_: u32,
    flags: u32,
    ycbcr_enc: u32,
    quantization: u32,
    xfer_func: u32,
}

#[repr(C)]
#[derive(Clone, Copy)]
union FormatUnion {
    pix: PixFormat,
    raw: [u8; 200],
    // The kernel's union holds pointers (v4l2_window): pointer alignment.
    _align: *const c_void,
}

#[repr(C)]
#[derive(Clone, Copy)]
struct Format {
    type_: u32,
    fmt: FormatUnion,
}

#[repr(C)]
#[derive(Clone, Copy)]
struct Fract {
    numerator: u32,
    denominator: u32,
}

#[repr(C)]
#[derive(Clone, Copy)]
struct CaptureParm {
    capability: u32,
    capturemode: u32,
    timeperframe: Fract,
    extendedmode: u32,
    readbuffers: u32,
    reserved: [u32; 4],
}

#[repr(C)]
#[derive(Clone, Copy)]
union ParmUnion {
    capture: CaptureParm,
    raw: [u8; 200],
}

#[repr(C)]
#[derive(Clone, Copy)]
struct StreamParm {
    type_: u32,
    parm: ParmUnion,
}

#[repr(C)]
#[derive(Clone, Copy)]
struct RequestBuffers {
    count: u32,
    type_: u32,
    memory: u32,
    capabilities: u32,
    flags: u8,
    reserved: [u8; 3],
}

#[repr(C)]
#[derive(Clone, Copy)]
struct Timecode {
    type_: u32,
    flags: u32,
    frames: u8,
    seconds: u8,
    minutes: u8,
    hours: u8,
    userbits: [u8; 4],
}

#[repr(C)]
#[derive(Clone, Copy)]
union BufferM {
    offset: u32,
    userptr: libc::c_ulong,
    planes: *mut c_void,
    fd: i32,
}

#[repr(C)]
#[derive(Clone, Copy)]
struct Buffer {
    index: u32,
    type_: u32,
    bytesused: u32,
    flags: u32,
    field: u32,
    timestamp: libc::timeval,
    timecode: Timecode,
    sequence: u32,
    memory: u32,
    m: BufferM,
    length: u32,
    reserved2: u32,
    request_fd: i32,
}

const IOC_WRITE: u32 = 1;
const IOC_READ: u32 = 2;

const fn ioc(dir: u32, nr: u32, size: usize) -> u32 {
    (dir << 30) | ((size as u32) << 16) | ((b'V' as u32) << 8) | nr
}

const VIDIOC_QUERYCAP: u32 = ioc(IOC_READ, 0, std::mem::size_of::<Capability>());
const VIDIOC_S_FMT: u32 = ioc(IOC_READ | IOC_WRITE, 5, std::mem::size_of::<Format>());
const VIDIOC_REQBUFS: u32 = ioc(
    IOC_READ | IOC_WRITE,
    8,
    std::mem::size_of::<RequestBuffers>(),
);
const VIDIOC_QUERYBUF: u32 = ioc(IOC_READ | IOC_WRITE, 9, std::mem::size_of::<Buffer>());
const VIDIOC_QBUF: u32 = ioc(IOC_READ | IOC_WRITE, 15, std::mem::size_of::<Buffer>());
const VIDIOC_DQBUF: u32 = ioc(IOC_READ | IOC_WRITE, 17, std::mem::size_of::<Buffer>());
const VIDIOC_STREAMON: u32 = ioc(IOC_WRITE, 18, std::mem::size_of::<i32>());
const VIDIOC_STREAMOFF: u32 = ioc(IOC_WRITE, 19, std::mem::size_of::<i32>());
const VIDIOC_S_PARM: u32 = ioc(IOC_READ | IOC_WRITE, 22, std::mem::size_of::<StreamParm>());

fn zeroed<T: Copy>() -> T {
    // SAFETY: only used for the plain-old-data kernel structures above, for which all-zero is valid.
    unsafe { std::mem::zeroed() }
}

/// ioctl, retried on EINTR.
fn xioctl<T>(fd: i32, req: u32, arg: &mut T) -> std::io::Result<()> {
    loop {
        // SAFETY: `arg` is a live, exclusively borrowed structure of the size encoded in `req`.
        let r = unsafe { libc::ioctl(fd, req as _, arg as *mut T as *mut c_void) };
        if r != -1 {
            return Ok(());
        }
        let e = std::io::Error::last_os_error();
        if e.raw_os_error() != Some(libc::EINTR) {
            return Err(e);
        }
    }
}

struct Mapping {
    ptr: *mut c_void,
    len: usize,
}

/// An open, streaming V4L2 camera.
pub struct V4l2Camera {
    device: PathBuf,
    fd: OwnedFd,
    maps: Vec<Mapping>,
    width: u32,
    height: u32,
    stride: u32,
    format: PixelFormat,
    timeout: Duration,
    card: String,
    streaming: bool,
}

// SAFETY: the mappings are owned by this value alone and only touched through `&mut self`.
unsafe impl Send for V4l2Camera {}

/// One captured frame's metadata.
#[derive(Debug, Clone, Copy)]
pub struct FrameInfo {
    /// Width.
    pub width: u32,
    /// Height.
    pub height: u32,
    /// CLOCK_MONOTONIC stamp (ns).
    pub stamp_ns: u64,
    /// The driver's frame sequence number (gaps = dropped frames).
    pub sequence: u32,
}

impl V4l2Camera {
    /// Open `device` and start streaming with `cfg`.
    pub fn open(device: &Path, cfg: &CaptureConfig) -> Result<V4l2Camera, V4l2Error> {
        let dev = device.to_path_buf();
        let os = |what: &'static str, err: std::io::Error| V4l2Error::Os {
            device: dev.clone(),
            what,
            err,
        };
        let unsupported = |why| V4l2Error::Unsupported {
            device: dev.clone(),
            why,
        };
        let file = std::fs::OpenOptions::new()
            .read(true)
            .write(true)
            .custom_flags_nonblock()
            .open(device)
            .map_err(|e| os("open", e))?;
        let fd: OwnedFd = file.into();
        let raw = fd.as_raw_fd();

        let mut cap: Capability = zeroed();
        if let Err(e) = xioctl(raw, VIDIOC_QUERYCAP, &mut cap) {
            return Err(match e.raw_os_error() {
                Some(libc::ENOTTY) | Some(libc::EINVAL) => unsupported(UnsupportedWhy::NotV4l2),
                _ => os("VIDIOC_QUERYCAP", e),
            });
        }
        let caps = if cap.capabilities & CAP_DEVICE_CAPS != 0 {
            cap.device_caps
        } else {
            cap.capabilities
        };
        if caps & CAP_VIDEO_CAPTURE == 0 || caps & CAP_STREAMING == 0 {
            return Err(unsupported(UnsupportedWhy::NoCapture(caps)));
        }
        let card = String::from_utf8_lossy(&cap.card)
            .trim_end_matches('\0')
            .to_string();

        // Format: the first preferred format the driver accepts as is.
        let mut chosen = None;
        let mut offered = String::new();
        for &want in &cfg.formats {
            let mut f: Format = zeroed();
            f.type_ = BUF_TYPE_VIDEO_CAPTURE;
            f.fmt.pix = PixFormat {
                width: cfg.width,
                height: cfg.height,
                pixelformat: want.fourcc(),
                field: FIELD_NONE,
                ..zeroed()
            };
            match xioctl(raw, VIDIOC_S_FMT, &mut f) {
                Ok(()) => {
                    // SAFETY: S_FMT on a capture type fills `pix`.
                    let pix = unsafe { f.fmt.pix };
                    if pix.pixelformat == want.fourcc() {
                        chosen = Some((want, pix));
                        break;
                    }
                    offered = format!(
                        "{} {}x{}",
                        fourcc_text(pix.pixelformat),
                        pix.width,
                        pix.height
                    );
                }
                Err(e) if e.raw_os_error() == Some(libc::EINVAL) => continue,
                Err(e) => return Err(os("VIDIOC_S_FMT", e)),
            }
        }
        let Some((format, pix)) = chosen else {
            let wanted = cfg
                .formats
                .iter()
                .map(|f| fourcc_text(f.fourcc()))
                .collect::<Vec<_>>()
                .join(", ");
            return Err(unsupported(UnsupportedWhy::Format { wanted, offered }));
        };
        let stride = match format {
            PixelFormat::Yuyv => pix.bytesperline.max(pix.width * 2),
            PixelFormat::Mjpeg => 0,
        };

        // Frame rate: best effort (not every driver supports it).
        if cfg.fps > 0 {
            let mut p: StreamParm = zeroed();
            p.type_ = BUF_TYPE_VIDEO_CAPTURE;
            p.parm.capture = CaptureParm {
                timeperframe: Fract {
                    numerator: 1,
                    denominator: cfg.fps,
                },
                ..zeroed()
            };
            let _ = xioctl(raw, VIDIOC_S_PARM, &mut p);
        }

        let mut req: RequestBuffers = zeroed();
        req.count = 4;
        req.type_ = BUF_TYPE_VIDEO_CAPTURE;
        req.memory = MEMORY_MMAP;
        xioctl(raw, VIDIOC_REQBUFS, &mut req).map_err(|e| os("VIDIOC_REQBUFS", e))?;
        if req.count < 2 {
            return Err(os(
                "VIDIOC_REQBUFS",
                std::io::Error::other(format!("only {} buffer(s)", req.count)),
            ));
        }
        let mut cam = V4l2Camera {
            device: dev.clone(),
            fd,
            maps: vec![],
            width: pix.width,
            height: pix.height,
            stride,
            format,
            timeout: cfg.timeout,
            card,
            streaming: false,
        };
        for i in 0..req.count {
            let mut b: Buffer = zeroed();
            b.index = i;
            b.type_ = BUF_TYPE_VIDEO_CAPTURE;
            b.memory = MEMORY_MMAP;
            xioctl(raw, VIDIOC_QUERYBUF, &mut b).map_err(|e| os("VIDIOC_QUERYBUF", e))?;
            // SAFETY: mapping the driver buffer at the offset QUERYBUF returned, for its length.
            let ptr = unsafe {
                libc::mmap(
                    std::ptr::null_mut(),
                    b.length as usize,
                    libc::PROT_READ | libc::PROT_WRITE,
                    libc::MAP_SHARED,
                    raw,
                    b.m.offset as libc::off_t,
                )
            };
            if ptr == libc::MAP_FAILED {
                return Err(os("mmap", std::io::Error::last_os_error()));
            }
            cam.maps.push(Mapping {
                ptr,
                len: b.length as usize,
            });
            xioctl(raw, VIDIOC_QBUF, &mut b).map_err(|e| os("VIDIOC_QBUF", e))?;
        }
        let mut t = BUF_TYPE_VIDEO_CAPTURE as i32;
        xioctl(raw, VIDIOC_STREAMON, &mut t).map_err(|e| os("VIDIOC_STREAMON", e))?;
        cam.streaming = true;
        Ok(cam)
    }

    /// The card name the driver reports, the format and size in use.
    pub fn describe(&self) -> String {
        format!(
            "{} ({}, {}x{})",
            self.card,
            fourcc_text(self.format.fourcc()),
            self.width,
            self.height
        )
    }

    /// Frame size.
    pub fn size(&self) -> (u32, u32) {
        (self.width, self.height)
    }

    /// Wait for the next frame and write it as packed RGB8 into `rgb` (resized to fit).
    pub fn next_frame(&mut self, rgb: &mut Vec<u8>) -> Result<FrameInfo, V4l2Error> {
        let raw = self.fd.as_raw_fd();
        let dev = self.device.clone();
        let os = |what: &'static str, err: std::io::Error| V4l2Error::Os {
            device: dev.clone(),
            what,
            err,
        };
        let mut b: Buffer = zeroed();
        b.type_ = BUF_TYPE_VIDEO_CAPTURE;
        b.memory = MEMORY_MMAP;
        loop {
            let mut pfd = libc::pollfd {
                fd: raw,
                events: libc::POLLIN,
                revents: 0,
            };
            let ms = self.timeout.as_millis().min(i32::MAX as u128) as i32;
            // SAFETY: one valid pollfd.
            let r = unsafe { libc::poll(&mut pfd, 1, ms) };
            if r < 0 {
                let e = std::io::Error::last_os_error();
                if e.raw_os_error() == Some(libc::EINTR) {
                    continue;
                }
                return Err(os("poll", e));
            }
            if r == 0 {
                return Err(V4l2Error::Timeout {
                    device: self.device.clone(),
                    ms: self.timeout.as_millis(),
                });
            }
            if pfd.revents & (libc::POLLERR | libc::POLLHUP | libc::POLLNVAL) != 0
                && pfd.revents & libc::POLLIN == 0
            {
                return Err(os("poll", std::io::Error::from_raw_os_error(libc::ENODEV)));
            }
            match xioctl(raw, VIDIOC_DQBUF, &mut b) {
                Ok(()) => break,
                Err(e) if e.raw_os_error() == Some(libc::EAGAIN) => continue,
                Err(e) => return Err(os("VIDIOC_DQBUF", e)),
            }
        }
        let stamp_ns = if b.flags & BUF_FLAG_TIMESTAMP_MASK == BUF_FLAG_TIMESTAMP_MONOTONIC {
            b.timestamp.tv_sec as u64 * 1_000_000_000 + b.timestamp.tv_usec as u64 * 1000
        } else {
            crate::roboteq_node::monotonic_now().as_nanos() as u64
        };
        let result = self.convert(&b, rgb);
        // The buffer goes back to the driver whatever the conversion said.
        let mut q = b;
        xioctl(raw, VIDIOC_QBUF, &mut q).map_err(|e| os("VIDIOC_QBUF", e))?;
        let (width, height) = result?;
        Ok(FrameInfo {
            width,
            height,
            stamp_ns,
            sequence: b.sequence,
        })
    }

    fn convert(&self, b: &Buffer, rgb: &mut Vec<u8>) -> Result<(u32, u32), V4l2Error> {
        let bad = |why: String| V4l2Error::Frame {
            device: self.device.clone(),
            why,
        };
        if b.flags & BUF_FLAG_ERROR != 0 {
            return Err(bad("the driver flagged the buffer as corrupted".into()));
        }
        let m = self
            .maps
            .get(b.index as usize)
            .ok_or_else(|| bad(format!("buffer index {} out of range", b.index)))?;
        let used = (b.bytesused as usize).min(m.len);
        // SAFETY: the mapping is live for `m.len` bytes; the driver does not write a dequeued buffer.
        let data = unsafe { std::slice::from_raw_parts(m.ptr as *const u8, used) };
        match self.format {
            PixelFormat::Yuyv => {
                let (w, h) = (self.width as usize, self.height as usize);
                rgb.resize(w * h * 3, 0);
                rowpilot_vision::pixfmt::yuyv_to_rgb(
                    data,
                    self.stride as usize,
                    w,
                    h,
                    rowpilot_vision::pixfmt::Range::Limited,
                    rgb,
                )
                .map_err(|e| bad(e.to_string()))?;
                Ok((self.width, self.height))
            }
            PixelFormat::Mjpeg => crate::video::decode_mjpeg(data, rgb).map_err(bad),
        }
    }
}

impl Drop for V4l2Camera {
    fn drop(&mut self) {
        let raw = self.fd.as_raw_fd();
        if self.streaming {
            let mut t = BUF_TYPE_VIDEO_CAPTURE as i32;
            let _ = xioctl(raw, VIDIOC_STREAMOFF, &mut t);
        }
        for m in &self.maps {
            // SAFETY: unmapping what open() mapped, once.
            unsafe { libc::munmap(m.ptr, m.len) };
        }
    }
}

trait NonBlock {
    fn custom_flags_nonblock(&mut self) -> &mut Self;
}

impl NonBlock for std::fs::OpenOptions {
    fn custom_flags_nonblock(&mut self) -> &mut Self {
        use std::os::unix::fs::OpenOptionsExt;
        self.custom_flags(libc::O_NONBLOCK | libc::O_CLOEXEC)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The structures and request numbers equal `linux/videodev2.h`'s on 64-bit Linux (printed by a C program
    /// against the header: sizeof and the VIDIOC_* macros).
    #[test]
    #[cfg(target_pointer_width = "64")]
    fn abi_matches_the_kernel_header() {
        use std::mem::{offset_of, size_of};
        assert_eq!(size_of::<Capability>(), 104);
        assert_eq!(size_of::<PixFormat>(), 48);
        assert_eq!(size_of::<Format>(), 208);
        assert_eq!(offset_of!(Format, fmt), 8);
        assert_eq!(size_of::<RequestBuffers>(), 20);
        assert_eq!(size_of::<Buffer>(), 88);
        assert_eq!(offset_of!(Buffer, timestamp), 24);
        assert_eq!(offset_of!(Buffer, sequence), 56);
        assert_eq!(offset_of!(Buffer, memory), 60);
        assert_eq!(offset_of!(Buffer, m), 64);
        assert_eq!(offset_of!(Buffer, length), 72);
        assert_eq!(size_of::<StreamParm>(), 204);
        assert_eq!(VIDIOC_QUERYCAP, 0x8068_5600);
        assert_eq!(VIDIOC_S_FMT, 0xc0d0_5605);
        assert_eq!(VIDIOC_REQBUFS, 0xc014_5608);
        assert_eq!(VIDIOC_QUERYBUF, 0xc058_5609);
        assert_eq!(VIDIOC_QBUF, 0xc058_560f);
        assert_eq!(VIDIOC_DQBUF, 0xc058_5611);
        assert_eq!(VIDIOC_STREAMON, 0x4004_5612);
        assert_eq!(VIDIOC_STREAMOFF, 0x4004_5613);
        assert_eq!(VIDIOC_S_PARM, 0xc0cc_5616);
        assert_eq!(fourcc(b"YUYV"), 0x5659_5559);
        assert_eq!(fourcc_text(fourcc(b"MJPG")), "MJPG");
    }

    #[test]
    fn things_that_are_not_cameras_are_clear_errors() {
        let cfg = CaptureConfig::default();
        let e = V4l2Camera::open(Path::new("/dev/null"), &cfg)
            .err()
            .unwrap();
        assert!(
            e.to_string().contains("/dev/null: not a V4L2 device"),
            "{e}"
        );
        let f = tempfile::NamedTempFile::new().unwrap();
        let e = V4l2Camera::open(f.path(), &cfg).err().unwrap();
        assert!(e.to_string().contains("not a V4L2 device"), "{e}");
        let e = V4l2Camera::open(Path::new("/dev/video-none"), &cfg)
            .err()
            .unwrap();
        assert!(e.to_string().contains("/dev/video-none: open:"), "{e}");
    }
}
