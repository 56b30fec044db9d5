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
    /// Schema name (e.g. `foxglove.RawImage`, `rowpilot.msgs.RowPose.v1`).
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
