//! Video files as camera sources, and MJPEG decoding (shared with V4L2 MJPEG capture).
//!
//! * **YUV4MPEG2** (`.y4m`): uncompressed planar frames, 8-bit, chroma `420*` / `422` / `444` / `mono`,
//!   `XCOLORRANGE=FULL|LIMITED` (default limited). Read frame by frame, never all at once.
//! * **MJPEG AVI** (`.avi` with `MJPG` video): the frames are JPEGs in `##dc` chunks of the `movi` lists
//!   (RIFF `AVI ` and OpenDML `AVIX` continuation parts); indexed once at open, decoded on demand.
//!
//! Anything else (H.264 MP4, …) is refused with the command that converts it
//! (`ffmpeg -i in.mp4 -c:v mjpeg -q:v 3 out.avi` or `-pix_fmt yuv420p out.y4m`); the product carries no
//! video codec but JPEG.
//!
//! **MJPEG without Huffman tables**: many UVC cameras and AVI writers omit the DHT segment (the OpenDML
//! MJPEG convention: frames use the standard tables of JPEG Annex K.3). [`decode_mjpeg`] inserts that
//! segment when a frame reaches its SOS marker without one, so any JPEG decoder reads it.

use std::fs::File;
use std::io::{BufRead, BufReader, Read, Seek, SeekFrom};
use std::path::{Path, PathBuf};

// --- MJPEG ------------------------------------------------------------------------------------------

/// JPEG Annex K.3 standard Huffman tables as one DHT segment (DC luma, DC chroma, AC luma, AC chroma).
fn standard_dht() -> Vec<u8> {
    // K.3.3.1 / K.3.3.2: code counts per length 1..16 and the first values of the AC tables; the remaining
    // AC values are all other run/size symbols (run 0–15, size 1–10), ascending.
    const DC_L: [u8; 16] = [0, 1, 5, 1, 1, 1, 1, 1, 1, 0, 0, 0, 0, 0, 0, 0];
    const DC_C: [u8; 16] = [0, 3, 1, 1, 1, 1, 1, 1, 1, 1, 1, 0, 0, 0, 0, 0];
    const AC_L: [u8; 16] = [0, 2, 1, 3, 3, 2, 4, 3, 5, 5, 4, 4, 0, 0, 1, 0x7d];
    const AC_C: [u8; 16] = [0, 2, 1, 2, 4, 4, 3, 4, 7, 5, 4, 4, 0, 1, 2, 0x77];
    const AC_L_HEAD: &[u8] = &[
        0x01, 0x02, 0x03, 0x00, 0x04, 0x11, 0x05, 0x12, 0x21, 0x31, 0x41, 0x06, 0x13, 0x51, 0x61,
        0x07, 0x22, 0x71, 0x14, 0x32, 0x81, 0x91, 0xa1, 0x08, 0x23, 0x42, 0xb1, 0xc1, 0x15, 0x52,
        0xd1, 0xf0, 0x24, 0x33, 0x62, 0x72, 0x82, 0x09, 0x0a,
    ];
    const AC_C_HEAD: &[u8] = &[
        0x00, 0x01, 0x02, 0x03, 0x11, 0x04, 0x05, 0x21, 0x31, 0x06, 0x12, 0x41, 0x51, 0x07, 0x61,
        0x71, 0x13, 0x22, 0x32, 0x81, 0x08, 0x14, 0x42, 0x91, 0xa1, 0xb1, 0xc1, 0x09, 0x23, 0x33,
        0x52, 0xf0, 0x15, 0x62, 0x72, 0xd1, 0x0a, 0x16, 0x24, 0x34, 0xe1, 0x25, 0xf1,
    ];
    let ac_values = |head: &[u8]| {
        let mut v = head.to_vec();
        for run in 0..16u8 {
            for size in 1..=10u8 {
                let s = run << 4 | size;
                if !head.contains(&s) {
                    v.push(s);
                }
            }
        }
        v
    };
    let dc_values: Vec<u8> = (0..12).collect();
    let mut body = vec![];
    for (class_id, counts, values) in [
        (0x00u8, DC_L, dc_values.clone()),
        (0x01, DC_C, dc_values),
        (0x10, AC_L, ac_values(AC_L_HEAD)),
        (0x11, AC_C, ac_values(AC_C_HEAD)),
    ] {
        debug_assert_eq!(
            counts.iter().map(|&c| c as usize).sum::<usize>(),
            values.len()
        );
        body.push(class_id);
        body.extend_from_slice(&counts);
        body.extend_from_slice(&values);
    }
    let mut seg = vec![0xff, 0xc4];
    seg.extend_from_slice(&((body.len() + 2) as u16).to_be_bytes());
    seg.extend_from_slice(&body);
    seg
}

/// Where the standard DHT must go: `Some(offset of SOS)` if the JPEG reaches SOS without any DHT, `None` if
/// it has tables (or is not a parsable JPEG header; the decoder then reports the error).
fn missing_dht_at(data: &[u8]) -> Option<usize> {
    if data.len() < 4 || data[0] != 0xff || data[1] != 0xd8 {
        return None;
    }
    let mut i = 2;
    while i + 4 <= data.len() {
        if data[i] != 0xff {
            return None;
        }
        let m = data[i + 1];
        match m {
            0xff => i += 1, // fill byte
            0xc4 => return None,
            0xda => return Some(i),
            0xd0..=0xd9 | 0x01 => i += 2,
            _ => i += 2 + u16::from_be_bytes([data[i + 2], data[i + 3]]) as usize,
        }
    }
    None
}

/// Decode one (M)JPEG frame to packed RGB8 in `rgb` (resized); returns (width, height). Frames without
/// Huffman tables get the standard ones (see the module docs). Grey JPEGs are expanded to RGB.
pub fn decode_mjpeg(data: &[u8], rgb: &mut Vec<u8>) -> Result<(u32, u32), String> {
    use image::ImageDecoder;
    let patched;
    let data = match missing_dht_at(data) {
        Some(at) => {
            let mut v = Vec::with_capacity(data.len() + 432);
            v.extend_from_slice(&data[..at]);
            v.extend_from_slice(&standard_dht());
            v.extend_from_slice(&data[at..]);
            patched = v;
            &patched[..]
        }
        None => data,
    };
    let dec = image::codecs::jpeg::JpegDecoder::new(std::io::Cursor::new(data))
        .map_err(|e| format!("JPEG: {e}"))?;
    let (w, h) = dec.dimensions();
    let ct = dec.color_type();
    let n = dec.total_bytes() as usize;
    match ct {
        image::ColorType::Rgb8 => {
            rgb.resize(n, 0);
            dec.read_image(rgb).map_err(|e| format!("JPEG: {e}"))?;
        }
        image::ColorType::L8 => {
            let mut grey = vec![0u8; n];
            dec.read_image(&mut grey)
                .map_err(|e| format!("JPEG: {e}"))?;
            rgb.clear();
            rgb.extend(grey.iter().flat_map(|&g| [g, g, g]));
        }
        other => return Err(format!("JPEG colour type {other:?} (need RGB or grey)")),
    }
    Ok((w, h))
}

// --- YUV4MPEG2 --------------------------------------------------------------------------------------

use rowpilot_vision::pixfmt::{Chroma, Planar, Range, planar_to_rgb};

/// A YUV4MPEG2 file, read frame by frame (cycling to the start at the end).
pub struct Y4mReader {
    path: PathBuf,
    file: BufReader<File>,
    data_start: u64,
    /// Width.
    pub width: u32,
    /// Height.
    pub height: u32,
    /// Frames per second from the header (`F` tag), if any.
    pub fps: Option<f64>,
    chroma: Chroma,
    range: Range,
    planes: Vec<u8>,
}

fn video_err(path: &Path, m: impl std::fmt::Display) -> String {
    format!("{}: {m}", path.display())
}

impl Y4mReader {
    /// Open and parse the stream header.
    pub fn open(path: &Path) -> Result<Y4mReader, String> {
        let f = File::open(path).map_err(|e| video_err(path, e))?;
        let mut file = BufReader::new(f);
        let mut header = Vec::new();
        file.by_ref()
            .take(1024)
            .read_until(b'\n', &mut header)
            .map_err(|e| video_err(path, e))?;
        let text = String::from_utf8_lossy(&header);
        let text = text.trim_end_matches('\n');
        let mut tags = text.split(' ');
        if tags.next() != Some("YUV4MPEG2") || !header.ends_with(b"\n") {
            return Err(video_err(
                path,
                "not a YUV4MPEG2 file (no `YUV4MPEG2` header line)",
            ));
        }
        let (mut w, mut h, mut fps) = (0u32, 0u32, None);
        let (mut chroma, mut range) = (Chroma::C420, Range::Limited);
        for t in tags {
            let (k, v) = t.split_at(t.len().min(1));
            match k {
                "W" => {
                    w = v
                        .parse()
                        .map_err(|_| video_err(path, format!("bad width `{t}`")))?
                }
                "H" => {
                    h = v
                        .parse()
                        .map_err(|_| video_err(path, format!("bad height `{t}`")))?
                }
                "F" => {
                    let mut p = v.split(':').map(|x| x.parse::<f64>());
                    if let (Some(Ok(n)), Some(Ok(d))) = (p.next(), p.next())
                        && n > 0.0
                        && d > 0.0
                    {
                        fps = Some(n / d);
                    }
                }
                "C" => {
                    chroma = match v {
                        "420jpeg" | "420paldv" | "420mpeg2" | "420" => Chroma::C420,
                        "422" => Chroma::C422,
                        "444" => Chroma::C444,
                        "mono" => Chroma::Mono,
                        other => {
                            return Err(video_err(
                                path,
                                format!(
                                    "chroma `{other}` is not read (8-bit 420, 422, 444 or mono); convert \
                                     with: ffmpeg -i IN -pix_fmt yuv420p OUT.y4m"
                                ),
                            ));
                        }
                    }
                }
                "X" if v == "COLORRANGE=FULL" => range = Range::Full,
                _ => {}
            }
        }
        if w == 0 || h == 0 || w > 16384 || h > 16384 {
            return Err(video_err(
                path,
                format!("frame size {w}x{h} (W and H tags)"),
            ));
        }
        let data_start = header.len() as u64;
        Ok(Y4mReader {
            path: path.to_path_buf(),
            file,
            data_start,
            width: w,
            height: h,
            fps,
            chroma,
            range,
            planes: vec![],
        })
    }

    fn frame_bytes(&self) -> usize {
        let (w, h) = (self.width as usize, self.height as usize);
        let (cw, ch) = self.chroma.plane_size(w, h);
        w * h + 2 * cw * ch
    }

    /// The next frame as RGB8 (from the start again after the last one).
    pub fn next_frame(&mut self, rgb: &mut Vec<u8>) -> Result<(u32, u32), String> {
        let path = self.path.clone();
        let mut line = Vec::new();
        for attempt in 0..2 {
            line.clear();
            (&mut self.file)
                .take(1024)
                .read_until(b'\n', &mut line)
                .map_err(|e| video_err(&path, e))?;
            if !line.is_empty() {
                break;
            }
            if attempt == 1 {
                return Err(video_err(&path, "no frames"));
            }
            self.file
                .seek(SeekFrom::Start(self.data_start))
                .map_err(|e| video_err(&path, e))?;
        }
        if !line.starts_with(b"FRAME") || !line.ends_with(b"\n") {
            return Err(video_err(&path, "corrupt stream: expected a FRAME header"));
        }
        let n = self.frame_bytes();
        self.planes.resize(n, 0);
        self.file.read_exact(&mut self.planes).map_err(|e| {
            video_err(
                &path,
                format!("truncated frame ({e}); the file ends mid-frame"),
            )
        })?;
        let (w, h) = (self.width as usize, self.height as usize);
        let (cw, ch) = self.chroma.plane_size(w, h);
        let (y, rest) = self.planes.split_at(w * h);
        let (cb, cr) = rest.split_at(cw * ch);
        rgb.resize(w * h * 3, 0);
        let f = Planar {
            y,
            cb,
            cr,
            width: w,
            height: h,
            chroma: self.chroma,
        };
        planar_to_rgb(&f, self.range, rgb).map_err(|e| video_err(&path, e))?;
        Ok((self.width, self.height))
    }
}

// --- MJPEG AVI --------------------------------------------------------------------------------------

/// An MJPEG AVI: frame chunks indexed at open, decoded on demand (cycling).
pub struct AviReader {
    path: PathBuf,
    file: File,
    frames: Vec<(u64, u32)>,
    next: usize,
    /// Frames per second from the main header, if given.
    pub fps: Option<f64>,
    jpeg: Vec<u8>,
}

fn u32le(b: &[u8]) -> u32 {
    u32::from_le_bytes([b[0], b[1], b[2], b[3]])
}

impl AviReader {
    /// Open and index.
    pub fn open(path: &Path) -> Result<AviReader, String> {
        let mut file = File::open(path).map_err(|e| video_err(path, e))?;
        let len = file.metadata().map_err(|e| video_err(path, e))?.len();
        let mut frames = vec![];
        let mut fps = None;
        let mut codec: Option<[u8; 4]> = None;
        let mut pos = 0u64;
        let mut parts = 0;
        let mut hdr = [0u8; 12];
        // Top level: RIFF 'AVI ' then optional RIFF 'AVIX' parts.
        while pos + 12 <= len {
            file.seek(SeekFrom::Start(pos))
                .map_err(|e| video_err(path, e))?;
            file.read_exact(&mut hdr).map_err(|e| video_err(path, e))?;
            let size = u32le(&hdr[4..8]) as u64;
            let form = &hdr[8..12];
            if &hdr[0..4] != b"RIFF"
                || (parts == 0 && form != b"AVI ")
                || (parts > 0 && form != b"AVIX")
            {
                if parts == 0 {
                    return Err(video_err(path, "not an AVI file (no RIFF 'AVI ' header)"));
                }
                break;
            }
            let end = (pos + 8 + size).min(len);
            Self::walk(
                &mut file,
                path,
                pos + 12,
                end,
                &mut frames,
                &mut fps,
                &mut codec,
            )?;
            parts += 1;
            pos = pos + 8 + size + (size & 1);
        }
        if let Some(c) = codec
            && !matches!(
                &c.map(|b| b.to_ascii_uppercase()),
                b"MJPG" | b"JPEG" | b"AVRN" | b"DMB1"
            )
        {
            return Err(video_err(
                path,
                format!(
                    "video codec `{}` is not read (only MJPEG); convert with: \
                     ffmpeg -i IN -c:v mjpeg -q:v 3 OUT.avi",
                    String::from_utf8_lossy(&c)
                ),
            ));
        }
        if frames.is_empty() {
            return Err(video_err(path, "no video frames (no ##dc chunks in movi)"));
        }
        Ok(AviReader {
            path: path.to_path_buf(),
            file,
            frames,
            next: 0,
            fps,
            jpeg: vec![],
        })
    }

    /// Walk the chunks in [start, end): recurse into LISTs, read the headers we need, index frames.
    #[allow(clippy::too_many_arguments)]
    fn walk(
        file: &mut File,
        path: &Path,
        start: u64,
        end: u64,
        frames: &mut Vec<(u64, u32)>,
        fps: &mut Option<f64>,
        codec: &mut Option<[u8; 4]>,
    ) -> Result<(), String> {
        let mut pos = start;
        let mut h = [0u8; 12];
        while pos + 8 <= end {
            file.seek(SeekFrom::Start(pos))
                .map_err(|e| video_err(path, e))?;
            file.read_exact(&mut h[..8])
                .map_err(|e| video_err(path, e))?;
            let id = [h[0], h[1], h[2], h[3]];
            let size = u32le(&h[4..8]) as u64;
            let body = pos + 8;
            if &id == b"LIST" && size >= 4 {
                // A list cut off by the end of the file (a recording interrupted) keeps its complete chunks.
                Self::walk(
                    file,
                    path,
                    body + 4,
                    (body + size).min(end),
                    frames,
                    fps,
                    codec,
                )?;
                pos = body + size + (size & 1);
                continue;
            }
            if body + size > end {
                // A chunk cut off by the end of the file: stop indexing here.
                break;
            }
            match &id {
                b"avih" if size >= 4 => {
                    let mut b = [0u8; 4];
                    file.read_exact(&mut b).map_err(|e| video_err(path, e))?;
                    let us = u32le(&b);
                    if us > 0 {
                        *fps = Some(1e6 / us as f64);
                    }
                }
                b"strh" if size >= 8 && codec.is_none() => {
                    let mut b = [0u8; 8];
                    file.read_exact(&mut b).map_err(|e| video_err(path, e))?;
                    if &b[0..4] == b"vids" {
                        *codec = Some([b[4], b[5], b[6], b[7]]);
                    }
                }
                _ if (id[2..4] == *b"dc" || id[2..4] == *b"db") && size > 0 => {
                    frames.push((body, size as u32));
                }
                _ => {}
            }
            pos = body + size + (size & 1);
        }
        Ok(())
    }

    /// Number of frames.
    pub fn len(&self) -> usize {
        self.frames.len()
    }

    /// True if there are none (never, after a successful open).
    pub fn is_empty(&self) -> bool {
        self.frames.is_empty()
    }

    /// The next frame as RGB8.
    pub fn next_frame(&mut self, rgb: &mut Vec<u8>) -> Result<(u32, u32), String> {
        let (off, size) = self.frames[self.next % self.frames.len()];
        let index = self.next % self.frames.len();
        self.next += 1;
        self.jpeg.resize(size as usize, 0);
        self.file
            .seek(SeekFrom::Start(off))
            .and_then(|_| self.file.read_exact(&mut self.jpeg))
            .map_err(|e| video_err(&self.path, e))?;
        decode_mjpeg(&self.jpeg, rgb)
            .map_err(|e| video_err(&self.path, format!("frame {index}: {e}")))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn test_rgb(w: u32, h: u32, t: u32) -> image::RgbImage {
        image::RgbImage::from_fn(w, h, |x, y| {
            let g = if (x + t * 4) % 32 < 6 { 200 } else { 60 };
            image::Rgb([(x * 3 + y) as u8 / 2, g, (y * 2) as u8 / 3])
        })
    }

    fn jpeg(img: &image::RgbImage) -> Vec<u8> {
        let mut out = vec![];
        image::codecs::jpeg::JpegEncoder::new_with_quality(&mut out, 92)
            .encode_image(img)
            .unwrap();
        out
    }

    #[test]
    fn where_the_tables_go() {
        let full = jpeg(&test_rgb(16, 16, 0));
        assert_eq!(missing_dht_at(&full), None, "the encoder writes tables");
        assert_eq!(missing_dht_at(b"\xff\xd8\xff\xda\x00\x02"), Some(2));
        assert_eq!(
            missing_dht_at(b"\xff\xd8\xff\xe0\x00\x04ab\xff\xda\x00\x02"),
            Some(8)
        );
        assert_eq!(missing_dht_at(b"not a jpeg"), None);
        // The standard segment holds 12 + 12 + 162 + 162 symbols.
        let dht = standard_dht();
        assert_eq!(dht.len(), 4 + 4 * 17 + 12 + 12 + 162 + 162);
    }

    #[test]
    fn garbage_is_an_error_not_a_panic() {
        let mut rgb = vec![];
        for bad in [
            &b""[..],
            b"\xff\xd8",
            b"\xff\xd8\xff\xda\x00",
            b"not a jpeg at all",
        ] {
            assert!(decode_mjpeg(bad, &mut rgb).is_err());
        }
        let mut trunc = jpeg(&test_rgb(32, 32, 0));
        trunc.truncate(trunc.len() / 2);
        let _ = decode_mjpeg(&trunc, &mut rgb); // may decode partially; must not panic
    }
}
