//! MCAP write throughput for 640×480 RGB camera frames, on one core.
//!
//! `cargo bench -p rowpilot-log --bench mcap_write`. Criterion reports frames per second (elements) and
//! bytes per second; the target is ≥ 10× a 30 Hz camera, i.e. ≥ 300 frames/s, with the default options
//! (no compression) and, for comparison, LZ4 and Zstandard.

use criterion::{Criterion, Throughput, criterion_group, criterion_main};
use rowpilot_log::{Compression, Recorder, RecorderOptions};
use rowpilot_msgs::{ImageEncoding, ImageHeader};

fn frames(c: &mut Criterion) {
    let dir = tempfile::tempdir().unwrap();
    let header = ImageHeader {
        width: 640,
        height: 480,
        step: 1920,
        encoding: ImageEncoding::Rgb8.code(),
        ..Default::default()
    };
    // A field-like frame: smooth gradients plus noise, so compression has realistic work to do.
    let mut px = vec![0u8; 640 * 480 * 3];
    let mut x: u32 = 12345;
    for (i, p) in px.iter_mut().enumerate() {
        x = x.wrapping_mul(1_664_525).wrapping_add(1_013_904_223);
        *p = ((i / 1920) as u32 / 3 + (x >> 28)) as u8;
    }
    let mut g = c.benchmark_group("mcap_write_640x480_rgb");
    g.throughput(Throughput::Elements(1));
    g.sample_size(30);
    for (name, compression) in [
        ("none", Compression::None),
        ("lz4", Compression::Lz4),
        ("zstd", Compression::Zstd),
    ] {
        let path = dir.path().join(format!("{name}.mcap"));
        let mut rec = Recorder::create(
            &path,
            RecorderOptions {
                compression,
                ..Default::default()
            },
        )
        .unwrap();
        let mut t = 0u64;
        g.bench_function(name, |b| {
            b.iter(|| {
                t += 33_333_333;
                rec.write_image(
                    "/camera/image_raw",
                    &ImageHeader {
                        stamp_ns: t,
                        ..header
                    },
                    &px,
                )
                .unwrap();
            })
        });
        rec.finish().unwrap();
        std::fs::remove_file(&path).ok();
    }
    g.finish();
}

criterion_group!(benches, frames);
criterion_main!(benches);
