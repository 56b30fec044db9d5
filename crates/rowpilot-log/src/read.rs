//! Reading recordings, tolerating truncation.
//!
//! A complete file ends with a footer and the magic bytes. A file whose recorder was killed ends somewhere
//! inside a chunk; everything before the last complete chunk is still there, and [`read_info`] /
//! [`read_messages`] return it and say the file was truncated instead of failing.

use crate::LogError;
use std::path::{Path, PathBuf};

const MAGIC: &[u8] = b"\x89MCAP0\r\n";

/// One channel of a recording.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct ChannelInfo {
    /// Topic.
    pub topic: String,
    /// Schema name (e.g. `foxglove.RawImage`, `rowpilot.msgs.RowPose.v2`).
    pub schema: String,
    /// Message encoding (`json`, `protobuf`).
    pub encoding: String,
    /// Messages read.
    pub count: u64,
}

/// What `rowpilot log info` shows.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct LogInfo {
    /// The file.
    pub file: PathBuf,
    /// Size in bytes.
    pub bytes: u64,
    /// Channels in order of first appearance.
    pub channels: Vec<ChannelInfo>,
    /// Messages read.
    pub messages: u64,
    /// Earliest log time (ns).
    pub start_ns: Option<u64>,
    /// Latest log time (ns).
    pub end_ns: Option<u64>,
    /// `None` for a complete file, otherwise why reading stopped early.
    pub truncated: Option<String>,
}

impl LogInfo {
    /// Recording duration in seconds.
    pub fn duration_s(&self) -> f64 {
        match (self.start_ns, self.end_ns) {
            (Some(a), Some(b)) => (b.saturating_sub(a)) as f64 * 1e-9,
            _ => 0.0,
        }
    }
}

/// A message read back.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct RecordedMessage {
    /// Topic.
    pub topic: String,
    /// Schema name.
    pub schema: String,
    /// Message encoding (`json`, `protobuf`).
    pub encoding: String,
    /// Log time (ns).
    pub log_time_ns: u64,
    /// Encoded bytes (JSON text or protobuf).
    pub data: Vec<u8>,
}

fn load(path: &Path) -> Result<Vec<u8>, LogError> {
    let buf = std::fs::read(path).map_err(|source| LogError::Io {
        file: path.to_path_buf(),
        source,
    })?;
    if buf.len() < MAGIC.len() || &buf[..MAGIC.len()] != MAGIC {
        return Err(LogError::NotMcap {
            file: path.to_path_buf(),
            reason: "missing MCAP magic at the start".into(),
        });
    }
    Ok(buf)
}

/// Iterates every message of the file (of `topic` only, when given), calling `f` for each. Returns whether and
/// why the file was truncated.
pub fn read_messages(
    path: impl AsRef<Path>,
    topic: Option<&str>,
    mut f: impl FnMut(RecordedMessage),
) -> Result<Option<String>, LogError> {
    let path = path.as_ref();
    let buf = load(path)?;
    let complete = buf.len() >= 2 * MAGIC.len() && buf.ends_with(MAGIC);
    let options = if complete {
        Default::default()
    } else {
        mcap::read::Options::IgnoreEndMagic.into()
    };
    let stream =
        mcap::MessageStream::new_with_options(&buf, options).map_err(|e| LogError::Mcap {
            file: path.to_path_buf(),
            reason: e.to_string(),
        })?;
    let mut truncated =
        (!complete).then(|| "no footer: the recorder did not finish (killed?)".to_string());
    for m in stream {
        match m {
            Ok(m) => {
                if topic.is_some_and(|t| t != m.channel.topic) {
                    continue;
                }
                f(RecordedMessage {
                    topic: m.channel.topic.clone(),
                    schema: m
                        .channel
                        .schema
                        .as_ref()
                        .map(|s| s.name.clone())
                        .unwrap_or_default(),
                    encoding: m.channel.message_encoding.clone(),
                    log_time_ns: m.log_time,
                    data: m.data.into_owned(),
                });
            }
            Err(e) => {
                if complete {
                    return Err(LogError::Mcap {
                        file: path.to_path_buf(),
                        reason: e.to_string(),
                    });
                }
                truncated = Some(format!(
                    "no footer: the recorder did not finish (killed?); read up to the last complete chunk ({e})"
                ));
                break;
            }
        }
    }
    Ok(truncated)
}

/// Summarises a recording: channels, message counts, time span, truncation.
pub fn read_info(path: impl AsRef<Path>) -> Result<LogInfo, LogError> {
    let path = path.as_ref();
    let bytes = std::fs::metadata(path)
        .map_err(|source| LogError::Io {
            file: path.to_path_buf(),
            source,
        })?
        .len();
    let mut channels: Vec<ChannelInfo> = Vec::new();
    let mut messages = 0;
    let mut start_ns: Option<u64> = None;
    let mut end_ns: Option<u64> = None;
    let truncated = read_messages(path, None, |m| {
        messages += 1;
        start_ns = Some(start_ns.map_or(m.log_time_ns, |s| s.min(m.log_time_ns)));
        end_ns = Some(end_ns.map_or(m.log_time_ns, |s| s.max(m.log_time_ns)));
        match channels.iter_mut().find(|c| c.topic == m.topic) {
            Some(c) => c.count += 1,
            None => channels.push(ChannelInfo {
                topic: m.topic,
                schema: m.schema,
                encoding: m.encoding,
                count: 1,
            }),
        }
    })?;
    Ok(LogInfo {
        file: path.to_path_buf(),
        bytes,
        channels,
        messages,
        start_ns,
        end_ns,
        truncated,
    })
}

/// The image of a `foxglove.RawImage` message as the recorder wrote it.
#[derive(Clone, Debug, PartialEq)]
pub struct DecodedImage<'a> {
    /// Width (px).
    pub width: u32,
    /// Height (px).
    pub height: u32,
    /// Row stride (bytes).
    pub step: u32,
    /// Foxglove encoding name (`rgb8`, ...).
    pub encoding: String,
    /// Pixels.
    pub data: &'a [u8],
}

/// Decode the fields of a `foxglove.RawImage` protobuf (timestamp 1, width 2, height 3 (fixed32), encoding 4,
/// step 5 (fixed32), data 6, frame_id 7) without copying the pixels. Malformed input is an error, not a panic.
pub fn decode_raw_image(buf: &[u8]) -> Result<DecodedImage<'_>, String> {
    fn varint(b: &[u8], i: &mut usize) -> Result<u64, String> {
        let mut v = 0u64;
        for shift in (0..64).step_by(7) {
            let byte = *b.get(*i).ok_or("truncated varint")?;
            *i += 1;
            v |= ((byte & 0x7f) as u64) << shift;
            if byte & 0x80 == 0 {
                return Ok(v);
            }
        }
        Err("varint too long".into())
    }
    let mut img = DecodedImage {
        width: 0,
        height: 0,
        step: 0,
        encoding: String::new(),
        data: &[],
    };
    let mut i = 0;
    while i < buf.len() {
        let key = varint(buf, &mut i)?;
        let (field, wire) = (key >> 3, key & 7);
        match wire {
            0 => {
                let v = varint(buf, &mut i)?;
                match field {
                    2 => img.width = v as u32,
                    3 => img.height = v as u32,
                    5 => img.step = v as u32,
                    _ => {}
                }
            }
            2 => {
                let len = varint(buf, &mut i)? as usize;
                let end = i
                    .checked_add(len)
                    .filter(|e| *e <= buf.len())
                    .ok_or("field runs past the end")?;
                match field {
                    4 => img.encoding = String::from_utf8_lossy(&buf[i..end]).into_owned(),
                    6 => img.data = &buf[i..end],
                    _ => {}
                }
                i = end;
            }
            1 => i += 8,
            5 => {
                let b: [u8; 4] = buf
                    .get(i..i + 4)
                    .ok_or("truncated fixed32")?
                    .try_into()
                    .map_err(|_| "fixed32")?;
                let v = u32::from_le_bytes(b);
                match field {
                    2 => img.width = v,
                    3 => img.height = v,
                    5 => img.step = v,
                    _ => {}
                }
                i += 4;
            }
            w => return Err(format!("unsupported wire type {w}")),
        }
    }
    if img.width == 0 || img.height == 0 || img.data.len() < img.step as usize * img.height as usize
    {
        return Err("image fields missing or data too short".into());
    }
    Ok(img)
}
