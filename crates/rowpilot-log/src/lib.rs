//! # rowpilot-log: MCAP recordings that open in Foxglove
//!
//! [`Recorder`] writes one MCAP file per run:
//!
//! * camera images as `foxglove.RawImage` (protobuf), pixels copied once from the bus sample into the chunk;
//! * poses as `foxglove.PoseInFrame` and the transform tree (odom → base_link → camera_link → camera_optical) as
//!   `foxglove.FrameTransform` on `/tf`, so the 3-D panel shows the robot;
//! * row lines in the image as `foxglove.ImageAnnotations` (line lists in pixel coordinates);
//! * every rowpilot message as JSON with a JSON Schema (from `rowpilot-msgs`), so the Plot panel can graph any
//!   field, e.g. `/row/kalman/pose.nis`.
//!
//! Robustness: the file is written without user-space buffering, and [`Recorder::write_json`] and friends close the
//! current chunk at least every [`RecorderOptions::flush_interval_ns`] of log time, so a recorder killed outright
//! (SIGKILL, power loss of the process) leaves a file that [`read_info`] reads up to the last complete chunk. A
//! recorder that is dropped or interrupted (Ctrl-C in `rowpilot log record`) writes the summary and footer.
//!
//! [`read_info`] and [`read_messages`] tolerate truncation and report it instead of failing.

use foxglove::Encode;
use foxglove::schemas::{
    Color, FrameTransform, ImageAnnotations, Point2, PointsAnnotation, Pose, PoseInFrame,
    Quaternion, RawImage, Timestamp, Vector3,
};
use mcap::records::MessageHeader;
use rowpilot_core::{Frame, Pose3};
use rowpilot_msgs::{ImageEncoding, ImageHeader, WireType};
use std::collections::{BTreeMap, HashMap};
use std::fs::File;
use std::path::{Path, PathBuf};

/// Errors of recording and reading, with the file they concern.
#[derive(Debug, thiserror::Error)]
pub enum LogError {
    /// File system error.
    #[error("{file}: {source}")]
    Io {
        /// The file.
        file: PathBuf,
        /// The OS error.
        source: std::io::Error,
    },
    /// MCAP encoding or decoding error.
    #[error("{file}: MCAP: {reason}")]
    Mcap {
        /// The file.
        file: PathBuf,
        /// What failed.
        reason: String,
    },
    /// Not an MCAP file at all.
    #[error("{file}: not an MCAP file ({reason})")]
    NotMcap {
        /// The file.
        file: PathBuf,
        /// Why.
        reason: String,
    },
    /// A message could not be encoded.
    #[error("topic {topic}: cannot encode: {reason}")]
    Encode {
        /// The topic.
        topic: String,
        /// Why.
        reason: String,
    },
}

/// Chunk compression.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Default)]
pub enum Compression {
    /// None: fastest, largest (camera images barely compress anyway).
    #[default]
    None,
    /// LZ4: fast.
    Lz4,
    /// Zstandard: small.
    Zstd,
}

impl std::str::FromStr for Compression {
    type Err = String;
    fn from_str(s: &str) -> Result<Self, String> {
        match s {
            "none" => Ok(Compression::None),
            "lz4" => Ok(Compression::Lz4),
            "zstd" => Ok(Compression::Zstd),
            other => Err(format!(
                "unknown compression `{other}` (expected none, lz4 or zstd)"
            )),
        }
    }
}

/// How a recording is written.
#[derive(Clone, Debug, PartialEq)]
pub struct RecorderOptions {
    /// Chunk compression.
    pub compression: Compression,
    /// Target chunk size in bytes; a chunk is closed when it grows past this.
    pub chunk_size: u64,
    /// A chunk is also closed when it spans more than this much log time (ns), bounding what a kill can lose.
    pub flush_interval_ns: u64,
}

impl Default for RecorderOptions {
    fn default() -> Self {
        RecorderOptions {
            compression: Compression::None,
            chunk_size: 4 * 1024 * 1024,
            flush_interval_ns: 1_000_000_000,
        }
    }
}

/// The MCAP profile and library written into the header.
pub const LIBRARY: &str = concat!("rowpilot-log ", env!("CARGO_PKG_VERSION"));

/// Topic of the transform tree.
pub const TF_TOPIC: &str = "/tf";

/// Writes an MCAP recording.
pub struct Recorder {
    writer: Option<mcap::Writer<File>>,
    path: PathBuf,
    channels: HashMap<String, u16>,
    sequence: u32,
    buf: Vec<u8>,
    chunk_start_ns: Option<u64>,
    options: RecorderOptions,
    messages: u64,
}

impl Recorder {
    /// Creates (truncates) the file at `path`.
    pub fn create(path: impl AsRef<Path>, options: RecorderOptions) -> Result<Self, LogError> {
        let path = path.as_ref().to_path_buf();
        let file = File::create(&path).map_err(|source| LogError::Io {
            file: path.clone(),
            source,
        })?;
        let compression = match options.compression {
            Compression::None => None,
            Compression::Lz4 => Some(mcap::Compression::Lz4),
            Compression::Zstd => Some(mcap::Compression::Zstd),
        };
        let writer = mcap::WriteOptions::new()
            .compression(compression)
            .chunk_size(Some(options.chunk_size))
            .profile("")
            .library(LIBRARY)
            .create(file)
            .map_err(|e| mcap_err(&path, e))?;
        Ok(Recorder {
            writer: Some(writer),
            path,
            channels: HashMap::new(),
            sequence: 0,
            buf: Vec::with_capacity(1 << 20),
            chunk_start_ns: None,
            options,
            messages: 0,
        })
    }

    /// The file being written.
    pub fn path(&self) -> &Path {
        &self.path
    }

    /// Messages written so far.
    pub fn messages(&self) -> u64 {
        self.messages
    }

    fn writer(&mut self) -> &mut mcap::Writer<File> {
        self.writer.as_mut().expect("recorder used after finish")
    }

    fn channel(
        &mut self,
        topic: &str,
        schema_name: &str,
        schema_encoding: &str,
        schema: &[u8],
        message_encoding: &str,
    ) -> Result<u16, LogError> {
        if let Some(&id) = self.channels.get(topic) {
            return Ok(id);
        }
        let path = self.path.clone();
        let w = self.writer();
        let schema_id = w
            .add_schema(schema_name, schema_encoding, schema)
            .map_err(|e| mcap_err(&path, e))?;
        let id = w
            .add_channel(schema_id, topic, message_encoding, &BTreeMap::new())
            .map_err(|e| mcap_err(&path, e))?;
        self.channels.insert(topic.to_string(), id);
        Ok(id)
    }

    fn write_raw(&mut self, channel: u16, log_time_ns: u64) -> Result<(), LogError> {
        self.sequence = self.sequence.wrapping_add(1);
        let header = MessageHeader {
            channel_id: channel,
            sequence: self.sequence,
            log_time: log_time_ns,
            publish_time: log_time_ns,
        };
        let path = self.path.clone();
        let buf = std::mem::take(&mut self.buf);
        let r = self.writer().write_to_known_channel(&header, &buf);
        self.buf = buf;
        r.map_err(|e| mcap_err(&path, e))?;
        self.messages += 1;
        // Close the chunk when it spans too much time, so a kill loses at most that much.
        let start = *self.chunk_start_ns.get_or_insert(log_time_ns);
        if log_time_ns.saturating_sub(start) >= self.options.flush_interval_ns {
            self.flush()?;
        }
        Ok(())
    }

    /// Registers the channel of a Foxglove message type and encodes `msg` into the reused buffer.
    fn encode_foxglove<T: Encode>(&mut self, topic: &str, msg: &T) -> Result<u16, LogError> {
        let schema = T::get_schema().ok_or_else(|| LogError::Encode {
            topic: topic.into(),
            reason: "no schema".into(),
        })?;
        let ch = self.channel(
            topic,
            &schema.name,
            &schema.encoding,
            &schema.data,
            &T::get_message_encoding(),
        )?;
        self.buf.clear();
        msg.encode(&mut self.buf).map_err(|e| LogError::Encode {
            topic: topic.into(),
            reason: e.to_string(),
        })?;
        Ok(ch)
    }

    fn write_foxglove<T: Encode>(
        &mut self,
        topic: &str,
        msg: &T,
        log_time_ns: u64,
    ) -> Result<(), LogError> {
        let ch = self.encode_foxglove(topic, msg)?;
        self.write_raw(ch, log_time_ns)
    }

    /// Writes a rowpilot message as JSON on `topic` (e.g. `/row/pose`), logged at its stamp.
    pub fn write_json<T: WireType>(&mut self, topic: &str, msg: &T) -> Result<(), LogError> {
        let ch = self.channel(
            topic,
            T::TYPE_NAME,
            "jsonschema",
            T::json_schema().as_bytes(),
            "json",
        )?;
        self.buf.clear();
        serde_json::to_writer(&mut self.buf, msg).map_err(|e| LogError::Encode {
            topic: topic.into(),
            reason: e.to_string(),
        })?;
        self.write_raw(ch, msg.stamp_ns())
    }

    /// Writes a camera image as `foxglove.RawImage`.
    ///
    /// The protobuf message is assembled in a reused buffer: the header fields are encoded by the Foxglove
    /// schema, and the pixel field (tag 6) is appended directly from `pixels`, so nothing but that one copy
    /// happens per frame.
    pub fn write_image(
        &mut self,
        topic: &str,
        header: &ImageHeader,
        pixels: &[u8],
    ) -> Result<(), LogError> {
        let enc = header
            .validate(pixels.len())
            .map_err(|reason| LogError::Encode {
                topic: topic.into(),
                reason,
            })?;
        let n = header.payload_len().unwrap_or(0);
        let meta = RawImage {
            timestamp: Some(stamp(header.stamp_ns)),
            frame_id: Frame::from_code(header.frame)
                .unwrap_or(Frame::CameraOptical)
                .name()
                .to_string(),
            width: header.width,
            height: header.height,
            encoding: foxglove_encoding(enc).to_string(),
            step: header.step,
            data: Default::default(),
        };
        let ch = self.encode_foxglove(topic, &meta)?;
        // Field 6 (`data`), wire type 2 (length-delimited).
        self.buf.push((6 << 3) | 2);
        let mut len = n as u64;
        loop {
            let byte = (len & 0x7f) as u8;
            len >>= 7;
            if len == 0 {
                self.buf.push(byte);
                break;
            }
            self.buf.push(byte | 0x80);
        }
        self.buf.extend_from_slice(&pixels[..n]);
        self.write_raw(ch, header.stamp_ns)
    }

    /// Writes `pose` (child in `frame`) as `foxglove.PoseInFrame`.
    pub fn write_pose(
        &mut self,
        topic: &str,
        stamp_ns: u64,
        frame: Frame,
        pose: &Pose3,
    ) -> Result<(), LogError> {
        let (position, orientation) = vec_quat(pose);
        let msg = PoseInFrame {
            timestamp: Some(stamp(stamp_ns)),
            frame_id: frame.name().to_string(),
            pose: Some(Pose {
                position: Some(position),
                orientation: Some(orientation),
            }),
        };
        self.write_foxglove(topic, &msg, stamp_ns)
    }

    /// Writes the transform `parent ← child` on [`TF_TOPIC`] as `foxglove.FrameTransform`.
    pub fn write_transform(
        &mut self,
        stamp_ns: u64,
        parent: Frame,
        child: Frame,
        pose: &Pose3,
    ) -> Result<(), LogError> {
        let (translation, rotation) = vec_quat(pose);
        let msg = FrameTransform {
            timestamp: Some(stamp(stamp_ns)),
            parent_frame_id: parent.name().to_string(),
            child_frame_id: child.name().to_string(),
            translation: Some(translation),
            rotation: Some(rotation),
        };
        self.write_foxglove(TF_TOPIC, &msg, stamp_ns)
    }

    /// Writes line segments `[x1, y1, x2, y2]` in image pixels as `foxglove.ImageAnnotations` (one line list
    /// per colour group: `rows` thin, `center` thick).
    pub fn write_row_annotations(
        &mut self,
        topic: &str,
        stamp_ns: u64,
        rows: &[[f64; 4]],
        center: Option<[f64; 4]>,
    ) -> Result<(), LogError> {
        let line_list = |lines: &[[f64; 4]], color: Color, thickness: f64| PointsAnnotation {
            timestamp: Some(stamp(stamp_ns)),
            r#type: foxglove::schemas::points_annotation::Type::LineList as i32,
            points: lines
                .iter()
                .flat_map(|l| [Point2 { x: l[0], y: l[1] }, Point2 { x: l[2], y: l[3] }])
                .collect(),
            outline_color: Some(color),
            outline_colors: Vec::new(),
            fill_color: None,
            thickness,
            metadata: Vec::new(),
        };
        let mut points = vec![line_list(
            rows,
            Color {
                r: 0.1,
                g: 0.6,
                b: 1.0,
                a: 1.0,
            },
            2.0,
        )];
        if let Some(c) = center {
            points.push(line_list(
                &[c],
                Color {
                    r: 1.0,
                    g: 0.2,
                    b: 0.1,
                    a: 1.0,
                },
                4.0,
            ));
        }
        let msg = ImageAnnotations {
            timestamp: Some(stamp(stamp_ns)),
            circles: Vec::new(),
            points,
            texts: Vec::new(),
            metadata: Vec::new(),
        };
        self.write_foxglove(topic, &msg, stamp_ns)
    }

    /// Closes the current chunk and pushes it to the file.
    pub fn flush(&mut self) -> Result<(), LogError> {
        let path = self.path.clone();
        self.writer().flush().map_err(|e| mcap_err(&path, e))?;
        self.chunk_start_ns = None;
        Ok(())
    }

    /// Writes the summary and footer and closes the file.
    pub fn finish(mut self) -> Result<u64, LogError> {
        self.finish_inner()?;
        Ok(self.messages)
    }

    fn finish_inner(&mut self) -> Result<(), LogError> {
        if let Some(mut w) = self.writer.take() {
            w.finish().map_err(|e| mcap_err(&self.path, e))?;
            let f = w.into_inner();
            f.sync_data().map_err(|source| LogError::Io {
                file: self.path.clone(),
                source,
            })?;
        }
        Ok(())
    }
}

impl Drop for Recorder {
    fn drop(&mut self) {
        // Best effort: a dropped recorder (error path, panic unwinding) still leaves a complete file.
        let _ = self.finish_inner();
    }
}

fn mcap_err(path: &Path, e: impl std::fmt::Display) -> LogError {
    LogError::Mcap {
        file: path.to_path_buf(),
        reason: e.to_string(),
    }
}

fn stamp(ns: u64) -> Timestamp {
    let sec = u32::try_from(ns / 1_000_000_000).unwrap_or(u32::MAX);
    Timestamp::new(sec, (ns % 1_000_000_000) as u32)
}

fn vec_quat(p: &Pose3) -> (Vector3, Quaternion) {
    let t = p.translation.vector;
    let q = p.rotation.quaternion();
    (
        Vector3 {
            x: t.x,
            y: t.y,
            z: t.z,
        },
        Quaternion {
            x: q.i,
            y: q.j,
            z: q.k,
            w: q.w,
        },
    )
}

fn foxglove_encoding(e: ImageEncoding) -> &'static str {
    match e {
        ImageEncoding::Rgb8 => "rgb8",
        ImageEncoding::Bgr8 => "bgr8",
        ImageEncoding::Mono8 => "mono8",
        ImageEncoding::Yuyv => "yuyv",
    }
}

pub mod read;
pub mod record;
pub use read::{
    ChannelInfo, DecodedImage, LogInfo, RecordedMessage, decode_raw_image, read_info, read_messages,
};
