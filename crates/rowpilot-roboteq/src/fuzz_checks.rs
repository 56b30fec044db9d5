//! The properties the fuzz targets check (`fuzz/`), as plain functions so the normal test suite
//! replays the committed corpus through them too (`tests/fuzz_corpus.rs`).

use crate::driver::{Connector, Driver, DriverConfig};
use crate::emulator::{EmulatorConfig, Loopback, Mdc2230};
use crate::reply::{LineDecoder, MAX_LINE_LEN, Reply, format_reply, parse_line};
use std::time::Duration;

/// The line decoder on arbitrary bytes: no panic; framed lines are ≤ 128 bytes without CR;
/// every accepted reply formats to a line that parses to the same reply.
pub fn decode_line(data: &[u8]) {
    let _ = parse_line(data);
    let mut d = LineDecoder::default();
    d.feed(data, |l| {
        let Ok(l) = l else { return };
        assert!(l.len() <= MAX_LINE_LEN && !l.contains(&b'\r'));
        let Ok(r) = parse_line(l) else { return };
        let mut out = Vec::new();
        format_reply(&r, &mut out);
        assert_eq!(out.last(), Some(&b'\r'));
        let again = parse_line(&out[..out.len() - 1]).expect("a formatted reply parses");
        match (r, again) {
            (Reply::Echo(a), Reply::Echo(b)) | (Reply::Unknown(a), Reply::Unknown(b)) => {
                assert_eq!(a, b)
            }
            (a, b) => assert_eq!(a, b),
        }
    });
}

struct Conn(Loopback);
impl Connector for Conn {
    type Port = Loopback;
    fn connect(&mut self) -> std::io::Result<Loopback> {
        Ok(self.0.clone())
    }
}

/// The driver reading arbitrary bytes as controller output, interleaved with a real emulator's
/// replies, on a virtual clock: no panic; every wheel command written is zero or the upstream
/// command (nothing from the stream reaches the motors); every accepted counter increment is
/// physically possible (≤ 1.5 × MXRPM over the gate's longest 100 ms window).
pub fn stream_decoder(data: &[u8]) {
    let link = Loopback::new(Mdc2230::new(EmulatorConfig::default()));
    let cfg = DriverConfig::default();
    let allowed = cfg.left.scale.go_value(1.5, 3000);
    let mut d = Driver::new(cfg, Conn(link.clone()));
    let mut t = 0.0f64;
    let mut last = [0i64; 2];
    // The first byte of each chunk sets its length, so the input controls the splitting too.
    let mut rest = data;
    for step in 0..3000 {
        if !rest.is_empty() && step % 3 == 0 {
            let n = (rest[0] as usize % 48 + 1).min(rest.len());
            link.inject(&rest[1..n]);
            rest = &rest[n..];
        }
        t += 1.0;
        link.advance(t);
        let now = Duration::from_secs_f64(t / 1000.0);
        d.set_command(1.5, 1.5, now);
        d.spin(now);
        let c = d.telemetry().counts;
        for i in 0..2 {
            // 4500 RPM / 60 × 2000 counts × 0.1 s + 2.
            assert!((c[i] - last[i]).abs() <= 15_002, "{last:?} → {c:?}");
        }
        last = c;
    }
    link.with_model(|m| {
        for l in m.log() {
            let p: Vec<&str> = l.line.split_whitespace().collect();
            if let ["!G", _, v] = p.as_slice() {
                let v: i32 = v.parse().expect("the driver writes integers");
                assert!(v == 0 || v == allowed, "{}", l.line);
            }
        }
    });
}
