//! Camera sources of the real-robot mode: video files (YUV4MPEG2, MJPEG AVI with and without Huffman tables),
//! refusals with the fix in the message, and the camera node publishing a video's frames on the bus.

use rowpilot_nodes::camera::{FrameSource, run_camera_node};
use std::io::Write;
use std::path::Path;
use std::time::{Duration, Instant};

/// Frame `t` of a small moving test pattern.
fn pattern(w: u32, h: u32, t: u32) -> image::RgbImage {
    image::RgbImage::from_fn(w, h, |x, y| {
        let g = if (x + 6 * t) % 24 < 8 { 190 } else { 70 };
        image::Rgb([(40 + x * 2 + t * 10) as u8, g, (30 + y * 3) as u8])
    })
}

fn mean_abs_diff(a: &[u8], b: &[u8]) -> f64 {
    assert_eq!(a.len(), b.len());
    a.iter()
        .zip(b)
        .map(|(&x, &y)| (x as f64 - y as f64).abs())
        .sum::<f64>()
        / a.len() as f64
}

/// BT.601 limited or full range, 4:2:0 by averaging 2×2 blocks.
fn write_y4m(path: &Path, frames: &[image::RgbImage], full: bool) {
    let (w, h) = frames[0].dimensions();
    let mut f = std::fs::File::create(path).unwrap();
    let range = if full { " XCOLORRANGE=FULL" } else { "" };
    writeln!(f, "YUV4MPEG2 W{w} H{h} F15:1 Ip A1:1 C420jpeg{range}").unwrap();
    let (ys, cs, yo) = if full {
        (1.0, 1.0, 0.0)
    } else {
        (219.0 / 255.0, 224.0 / 255.0, 16.0)
    };
    for img in frames {
        let mut yp = vec![];
        let (cw, ch) = (w.div_ceil(2), h.div_ceil(2));
        let (mut cb, mut cr) = (
            vec![0f64; (cw * ch) as usize],
            vec![0f64; (cw * ch) as usize],
        );
        let mut n = vec![0f64; (cw * ch) as usize];
        for y in 0..h {
            for x in 0..w {
                let p = img.get_pixel(x, y).0.map(|v| v as f64);
                let l = 0.299 * p[0] + 0.587 * p[1] + 0.114 * p[2];
                yp.push((yo + l * ys).round().clamp(0.0, 255.0) as u8);
                let i = ((y / 2) * cw + x / 2) as usize;
                cb[i] += 128.0 + (p[2] - l) / 1.772 * cs;
                cr[i] += 128.0 + (p[0] - l) / 1.402 * cs;
                n[i] += 1.0;
            }
        }
        f.write_all(b"FRAME\n").unwrap();
        f.write_all(&yp).unwrap();
        let q = |v: &[f64]| -> Vec<u8> {
            v.iter()
                .zip(&n)
                .map(|(s, n)| (s / n).round() as u8)
                .collect()
        };
        f.write_all(&q(&cb)).unwrap();
        f.write_all(&q(&cr)).unwrap();
    }
}

fn jpeg_without_tables(img: &image::RgbImage) -> Vec<u8> {
    let mut full = vec![];
    image::codecs::jpeg::JpegEncoder::new_with_quality(&mut full, 90)
        .encode_image(img)
        .unwrap();
    // Drop the DHT segments, as UVC cameras and many MJPEG AVI writers do.
    let mut out = full[..2].to_vec();
    let mut i = 2;
    loop {
        let m = full[i + 1];
        if m == 0xda {
            out.extend_from_slice(&full[i..]);
            return out;
        }
        let len = u16::from_be_bytes([full[i + 2], full[i + 3]]) as usize;
        if m != 0xc4 {
            out.extend_from_slice(&full[i..i + 2 + len]);
        }
        i += 2 + len;
    }
}

fn chunk(id: &[u8; 4], body: &[u8]) -> Vec<u8> {
    let mut c = id.to_vec();
    c.extend_from_slice(&(body.len() as u32).to_le_bytes());
    c.extend_from_slice(body);
    if body.len() % 2 == 1 {
        c.push(0);
    }
    c
}

fn list(kind: &[u8; 4], parts: &[Vec<u8>]) -> Vec<u8> {
    let mut body = kind.to_vec();
    for p in parts {
        body.extend_from_slice(p);
    }
    chunk(b"LIST", &body)
}

/// A minimal AVI: hdrl (avih with the frame period, strl/strh `vids` + codec) and movi with one `00dc`
/// chunk per frame.
fn avi(codec: &[u8; 4], frames: &[Vec<u8>], us_per_frame: u32) -> Vec<u8> {
    let mut avih = us_per_frame.to_le_bytes().to_vec();
    avih.resize(56, 0);
    let mut strh = b"vids".to_vec();
    strh.extend_from_slice(codec);
    strh.resize(56, 0);
    let hdrl = list(
        b"hdrl",
        &[
            chunk(b"avih", &avih),
            list(b"strl", &[chunk(b"strh", &strh)]),
        ],
    );
    let movi = list(
        b"movi",
        &frames.iter().map(|f| chunk(b"00dc", f)).collect::<Vec<_>>(),
    );
    let mut body = b"AVI ".to_vec();
    body.extend_from_slice(&hdrl);
    body.extend_from_slice(&chunk(b"JUNK", &[0; 7]));
    body.extend_from_slice(&movi);
    chunk(b"RIFF", &body)
}

fn read_all(src: &mut FrameSource, n: usize) -> Vec<Vec<u8>> {
    (0..n)
        .map(|_| {
            let mut buf = vec![];
            let m = src.next_frame(&mut buf).unwrap();
            assert_eq!(m.stamp_ns, None, "files are stamped at publication");
            assert_eq!(buf.len(), (m.width * m.height * 3) as usize);
            buf
        })
        .collect()
}

#[test]
fn y4m_frames_decode_to_the_encoded_pictures_and_cycle() {
    let dir = tempfile::tempdir().unwrap();
    let frames: Vec<_> = (0..3).map(|t| pattern(64, 48, t)).collect();
    for full in [false, true] {
        let p = dir.path().join(format!("v{full}.y4m"));
        write_y4m(&p, &frames, full);
        let mut src = FrameSource::open(&p).unwrap();
        assert!(!src.is_live());
        let got = read_all(&mut src, 4);
        for (i, g) in got.iter().enumerate() {
            let e = mean_abs_diff(g, frames[i % 3].as_raw());
            assert!(e < 6.0, "frame {i} (full {full}): mean error {e}");
        }
        assert_eq!(got[3], got[0], "cycles to the first frame");
    }
}

#[test]
fn mjpeg_avi_frames_decode_with_and_without_huffman_tables() {
    let dir = tempfile::tempdir().unwrap();
    let pics: Vec<_> = (0..3).map(|t| pattern(80, 64, t)).collect();
    let jpegs: Vec<_> = pics.iter().map(jpeg_without_tables).collect();
    let p = dir.path().join("cam.avi");
    std::fs::write(&p, avi(b"MJPG", &jpegs, 33_333)).unwrap();
    let mut src = FrameSource::open(&p).unwrap();
    let got = read_all(&mut src, 3);
    for (g, want) in got.iter().zip(&pics) {
        assert!(mean_abs_diff(g, want.as_raw()) < 6.0);
    }
    // Without its tables a frame decodes exactly like the same JPEG with them (the Annex K tables).
    let mut full = vec![];
    image::codecs::jpeg::JpegEncoder::new_with_quality(&mut full, 90)
        .encode_image(&pics[0])
        .unwrap();
    assert!(
        jpegs[0].len() < full.len() - 400,
        "the encoder wrote standard tables"
    );
    let mut with_tables = vec![];
    rowpilot_nodes::video::decode_mjpeg(&full, &mut with_tables).unwrap();
    assert_eq!(got[0], with_tables);
    let r = rowpilot_nodes::video::AviReader::open(&p).unwrap();
    assert_eq!(r.len(), 3);
    assert!((r.fps.unwrap() - 30.0).abs() < 0.01);

    // A recording cut off mid-frame: the complete frames are still read.
    let bytes = std::fs::read(&p).unwrap();
    let cut = dir.path().join("cut.avi");
    std::fs::write(&cut, &bytes[..bytes.len() - jpegs[2].len() / 2]).unwrap();
    assert_eq!(
        rowpilot_nodes::video::AviReader::open(&cut).unwrap().len(),
        2
    );
}

#[test]
fn unreadable_sources_are_clear_errors_naming_the_fix() {
    let dir = tempfile::tempdir().unwrap();
    let e = |p: &Path| FrameSource::open(p).err().unwrap().to_string();
    let h264 = dir.path().join("h264.avi");
    std::fs::write(&h264, avi(b"H264", &[vec![0u8; 10]], 40_000)).unwrap();
    let m = e(&h264);
    assert!(m.contains("`H264`") && m.contains("ffmpeg"), "{m}");
    let mp4 = dir.path().join("field.mp4");
    std::fs::write(&mp4, b"....").unwrap();
    assert!(e(&mp4).contains("ffmpeg -i"), "{}", e(&mp4));
    let bad = dir.path().join("bad.y4m");
    std::fs::write(&bad, b"YUV4MPEG2 W64 H48 C420p10\nFRAME\n").unwrap();
    assert!(e(&bad).contains("420p10"), "{}", e(&bad));
    std::fs::write(&bad, b"YUV4MPEG2 H48\n").unwrap();
    assert!(e(&bad).contains("frame size"), "{}", e(&bad));
    std::fs::write(&bad, b"RIFF....").unwrap();
    assert!(e(&bad).contains("YUV4MPEG2"), "{}", e(&bad));
    // A truncated frame is an error when it is read, not a panic.
    let trunc = dir.path().join("trunc.y4m");
    std::fs::write(&trunc, b"YUV4MPEG2 W64 H48\nFRAME\n\x10\x10").unwrap();
    let mut src = FrameSource::open(&trunc).unwrap();
    let m = src.next_frame(&mut vec![]).unwrap_err().to_string();
    assert!(m.contains("truncated frame"), "{m}");
    // Character devices are opened as V4L2 cameras; /dev/null is not one.
    let m = e(Path::new("/dev/null"));
    assert!(m.contains("/dev/null: not a V4L2 device"), "{m}");
    let m = e(Path::new("/dev/video-does-not-exist"));
    assert!(m.contains("/dev/video-does-not-exist: open"), "{m}");
    let m = e(&dir.path().join("nothing.bin"));
    assert!(m.contains("not a camera device"), "{m}");
}

#[test]
fn the_camera_node_publishes_a_videos_frames_in_order() {
    use rowpilot_bus::{Bus, BusConfig, HasPeers, Ipc};
    use rowpilot_msgs::topics::CAMERA_IMAGE;
    let dir = tempfile::tempdir().unwrap();
    let p = dir.path().join("v.y4m");
    let frames: Vec<_> = (0..3).map(|t| pattern(64, 48, t)).collect();
    write_y4m(&p, &frames, false);
    let ns = format!("camtest_{}", std::process::id());
    let cfg = BusConfig {
        node_name: "cam-rx".into(),
        namespace: ns.clone(),
    };
    let stop = std::sync::Arc::new(std::sync::atomic::AtomicBool::new(false));
    let bus = Bus::<Ipc>::new(&cfg).unwrap();
    let sub = bus.image_subscriber(&CAMERA_IMAGE).unwrap();
    let node = {
        let (stop, cfg, p) = (stop.clone(), cfg.clone(), p.clone());
        std::thread::spawn(move || {
            let src = FrameSource::open(&p).unwrap();
            run_camera_node(src, 50.0, &cfg, &|| {
                stop.load(std::sync::atomic::Ordering::Relaxed)
            })
        })
    };
    let start = Instant::now();
    let mut seen = vec![];
    while seen.len() < 6 && start.elapsed() < Duration::from_secs(20) {
        match sub.take().unwrap() {
            Some(img) => {
                let h = *img.header();
                assert_eq!((h.width, h.height, h.step), (64, 48, 64 * 3));
                let e = mean_abs_diff(img.pixels(), frames[(h.seq % 3) as usize].as_raw());
                assert!(e < 6.0, "frame {}: error {e}", h.seq);
                seen.push((h.seq, h.stamp_ns));
            }
            None => {
                let _ = sub.peers().wait(Duration::from_millis(20));
            }
        }
    }
    stop.store(true, std::sync::atomic::Ordering::Relaxed);
    let published = node.join().unwrap().unwrap();
    assert!(seen.len() >= 6, "only {} frames arrived", seen.len());
    assert!(published >= seen.len() as u64);
    for w in seen.windows(2) {
        assert!(w[1].0 > w[0].0, "in order");
        assert!(w[1].1 > w[0].1, "stamps increase");
    }
}
