//! The committed fuzz corpus (`fuzz/corpus/`) replayed through the fuzz targets' checks, so every
//! input the fuzzer ever kept (and every crash added as a regression) runs in `cargo test`.

use std::path::Path;

fn replay(target: &str, check: fn(&[u8])) {
    let dir = Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("fuzz/corpus")
        .join(target);
    let mut n = 0;
    for e in std::fs::read_dir(&dir).unwrap() {
        let p = e.unwrap().path();
        check(&std::fs::read(&p).unwrap());
        n += 1;
    }
    assert!(n >= 5, "{}: only {n} inputs", dir.display());
}

#[test]
fn decode_line_corpus() {
    replay("decode_line", rowpilot_roboteq::fuzz_checks::decode_line);
}

#[test]
fn stream_decoder_corpus() {
    replay(
        "stream_decoder",
        rowpilot_roboteq::fuzz_checks::stream_decoder,
    );
}
