//! MCAP round trip and truncation tolerance.

use prost::Message;
use rowpilot_core::{Frame, Pose2};
use rowpilot_log::{Recorder, RecorderOptions, read_info, read_messages};
use rowpilot_msgs::{ImageEncoding, ImageHeader, RowPose, WheelOdometry};

fn header(stamp_ns: u64) -> ImageHeader {
    ImageHeader {
        stamp_ns,
        width: 8,
        height: 4,
        step: 24,
        encoding: ImageEncoding::Rgb8.code(),
        frame: Frame::CameraOptical.code(),
        ..Default::default()
    }
}

fn write_sample(path: &std::path::Path, n: u64, options: RecorderOptions) -> Recorder {
    let mut rec = Recorder::create(path, options).unwrap();
    for i in 0..n {
        let t = 1_000_000_000 + i * 10_000_000;
        rec.write_json(
            "/row/pose",
            &RowPose {
                stamp_ns: t,
                x_m: i as f64,
                valid: 1,
                ..Default::default()
            },
        )
        .unwrap();
        let odom = WheelOdometry {
            stamp_ns: t,
            x_m: 0.1 * i as f64,
            ..Default::default()
        };
        rec.write_json("/odom", &odom).unwrap();
        rec.write_transform(
            t,
            Frame::Odom,
            Frame::BaseLink,
            &Pose2::new(odom.x_m, 0.0, 0.0).to_pose3(),
        )
        .unwrap();
        let px: Vec<u8> = (0..96).map(|k| (k as u64 + i) as u8).collect();
        rec.write_image("/camera/image_raw", &header(t), &px)
            .unwrap();
        rec.write_row_annotations(
            "/camera/rows",
            t,
            &[[0.0, 4.0, 3.0, 0.0]],
            Some([4.0, 4.0, 4.0, 0.0]),
        )
        .unwrap();
    }
    rec
}

#[test]
fn round_trip_decodes_every_message() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("a.mcap");
    let rec = write_sample(&path, 50, RecorderOptions::default());
    assert_eq!(rec.finish().unwrap(), 250);
    let info = read_info(&path).unwrap();
    assert_eq!(info.truncated, None);
    assert_eq!(info.messages, 250);
    let count = |t: &str| info.channels.iter().find(|c| c.topic == t).unwrap().count;
    assert_eq!(count("/row/pose"), 50);
    assert_eq!(count("/tf"), 50);
    assert!((info.duration_s() - 0.49).abs() < 1e-9);
    let rp = info
        .channels
        .iter()
        .find(|c| c.topic == "/row/pose")
        .unwrap();
    assert_eq!(
        (rp.schema.as_str(), rp.encoding.as_str()),
        ("rowpilot.msgs.RowPose.v2", "json")
    );

    let mut poses = Vec::new();
    read_messages(&path, Some("/row/pose"), |m| {
        let v: serde_json::Value = serde_json::from_slice(&m.data).unwrap();
        assert_eq!(v["stamp_ns"].as_u64().unwrap(), m.log_time_ns);
        poses.push(v["x_m"].as_f64().unwrap());
    })
    .unwrap();
    assert_eq!(poses, (0..50).map(|i| i as f64).collect::<Vec<_>>());

    let mut images = 0;
    read_messages(&path, Some("/camera/image_raw"), |m| {
        assert_eq!(m.schema, "foxglove.RawImage");
        let img = foxglove::schemas::RawImage::decode(m.data.as_slice()).unwrap();
        assert_eq!((img.width, img.height, img.step), (8, 4, 24));
        assert_eq!(img.encoding, "rgb8");
        assert_eq!(img.frame_id, "camera_optical");
        assert_eq!(img.data.len(), 96);
        assert_eq!(img.data[5], (5 + images) as u8);
        images += 1;
    })
    .unwrap();
    assert_eq!(images, 50);

    read_messages(&path, Some("/tf"), |m| {
        let tf = foxglove::schemas::FrameTransform::decode(m.data.as_slice()).unwrap();
        assert_eq!(
            (tf.parent_frame_id.as_str(), tf.child_frame_id.as_str()),
            ("odom", "base_link")
        );
    })
    .unwrap();
    read_messages(&path, Some("/camera/rows"), |m| {
        let a = foxglove::schemas::ImageAnnotations::decode(m.data.as_slice()).unwrap();
        assert_eq!(a.points.len(), 2);
        assert_eq!(a.points[0].points.len(), 2);
    })
    .unwrap();
}

#[test]
fn a_truncated_file_reads_up_to_its_last_complete_chunk() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("full.mcap");
    // Close a chunk every 50 ms of log time (5 iterations).
    let opts = RecorderOptions {
        flush_interval_ns: 50_000_000,
        ..Default::default()
    };
    write_sample(&path, 100, opts).finish().unwrap();
    let bytes = std::fs::read(&path).unwrap();
    let full = read_info(&path).unwrap().messages;
    let mut all = Vec::new();
    read_messages(&path, None, |m| all.push(m)).unwrap();
    for frac in [0.3, 0.5, 0.77, 0.95] {
        let cut = (bytes.len() as f64 * frac) as usize;
        let p = dir.path().join(format!("cut{frac}.mcap"));
        std::fs::write(&p, &bytes[..cut]).unwrap();
        let info = read_info(&p).unwrap();
        let why = info.truncated.expect("reported as truncated");
        assert!(why.contains("no footer"), "{why}");
        // A cut inside the summary section loses no message; a cut in the data section loses the open chunk.
        assert!(
            info.messages > 0 && info.messages <= full,
            "{frac}: {}",
            info.messages
        );
        if frac < 0.9 {
            assert!(info.messages < full, "{frac}: {}", info.messages);
        }
        // What is read is exactly the first messages of the complete file, intact.
        let mut got = Vec::new();
        read_messages(&p, None, |m| got.push(m)).unwrap();
        assert_eq!(got[..], all[..got.len()]);
        // Chunks close every 50 ms of log time, so at most about one chunk (26 messages) is lost before the cut.
        let cut_all = ((all.len() as f64 * frac) as usize).min(all.len());
        assert!(
            got.len() + 30 >= cut_all,
            "{frac}: read {} of about {cut_all}",
            got.len()
        );
    }
}

#[test]
fn garbage_is_an_error_not_a_panic() {
    let dir = tempfile::tempdir().unwrap();
    let p = dir.path().join("junk.mcap");
    std::fs::write(&p, b"hello, not an mcap").unwrap();
    let e = read_info(&p).unwrap_err();
    assert!(e.to_string().contains("not an MCAP file"), "{e}");
    assert!(read_info(dir.path().join("missing.mcap")).is_err());
    // A valid start followed by garbage: truncated, no panic.
    let good = dir.path().join("good.mcap");
    write_sample(&good, 3, RecorderOptions::default())
        .finish()
        .unwrap();
    let mut bytes = std::fs::read(&good).unwrap();
    bytes.truncate(40);
    bytes.extend_from_slice(&[0xff; 100]);
    std::fs::write(&p, &bytes).unwrap();
    let info = read_info(&p).unwrap();
    assert!(info.truncated.is_some());
}

#[test]
fn bad_image_is_refused() {
    let dir = tempfile::tempdir().unwrap();
    let mut rec = Recorder::create(dir.path().join("b.mcap"), RecorderOptions::default()).unwrap();
    assert!(
        rec.write_image("/camera/image_raw", &header(1), &[0u8; 10])
            .is_err()
    );
}
