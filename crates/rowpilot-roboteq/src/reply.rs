//! What the controller sends back: framing of the byte stream into lines, and parsing of one line
//! (roboteq.md §1.3, §1.5, §1.15).
//!
//! The controller ends every line with CR only; other control characters are ignored (an LF is a
//! no-op). There is no checksum, so integrity comes from strict syntax: a line is accepted only if
//! every field has the expected form (letters, `=`, colon-separated decimal integers that fit the
//! controller's 32-bit registers, the exact field count of a script line). Anything else is an
//! error the caller counts and drops; the decoder resynchronises at the next CR. Lines longer than
//! [`MAX_LINE_LEN`] (g/roboteq's 128) are discarded whole, never truncated into a valid-looking
//! prefix.

use crate::command::Name;
use thiserror::Error;

/// Longest line accepted (roboteq.md §1.3: g/roboteq reads at most 128 bytes).
pub const MAX_LINE_LEN: usize = 128;
/// Most values in one `NAME=v:v:…` reply.
pub const MAX_VALUES: usize = 6;

/// Why a framed line was not accepted.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Error)]
pub enum LineError {
    /// More than [`MAX_LINE_LEN`] bytes before a CR.
    #[error("line longer than {MAX_LINE_LEN} bytes")]
    TooLong,
    /// A byte ≥ 0x80 (the protocol is 7-bit ASCII).
    #[error("non-ASCII byte in line")]
    NotAscii,
    /// A `NAME=` line whose values are not decimal integers in range.
    #[error("malformed value")]
    BadValue,
    /// A script line with the wrong number of fields.
    #[error("wrong field count")]
    FieldCount,
}

/// Splits a byte stream into lines (CR-terminated), across any split or coalescing of reads.
#[derive(Clone)]
pub struct LineDecoder {
    buf: [u8; MAX_LINE_LEN],
    len: usize,
    overflow: bool,
    not_ascii: bool,
}

impl Default for LineDecoder {
    fn default() -> Self {
        LineDecoder {
            buf: [0; MAX_LINE_LEN],
            len: 0,
            overflow: false,
            not_ascii: false,
        }
    }
}

impl LineDecoder {
    /// Feed bytes; `on_line` is called for every complete non-empty line (without its CR), or
    /// with the framing error of a line that had to be dropped.
    pub fn feed<F: FnMut(Result<&[u8], LineError>)>(&mut self, bytes: &[u8], mut on_line: F) {
        for &b in bytes {
            if b == b'\r' {
                if self.overflow {
                    on_line(Err(LineError::TooLong));
                } else if self.not_ascii {
                    on_line(Err(LineError::NotAscii));
                } else if self.len > 0 {
                    on_line(Ok(&self.buf[..self.len]));
                }
                self.len = 0;
                self.overflow = false;
                self.not_ascii = false;
            } else if b < 0x20 {
                // Ignored, as the controller itself ignores them (§1.3).
            } else if self.len == MAX_LINE_LEN {
                self.overflow = true;
            } else {
                if b >= 0x80 {
                    self.not_ascii = true;
                }
                self.buf[self.len] = b;
                self.len += 1;
            }
        }
    }

    /// Bytes of an unfinished line held back.
    pub fn pending(&self) -> usize {
        self.len
    }

    /// Forget an unfinished line (after a reconnect).
    pub fn clear(&mut self) {
        self.len = 0;
        self.overflow = false;
        self.not_ascii = false;
    }
}

/// Up to [`MAX_VALUES`] integers of one reply.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Default)]
pub struct Values {
    v: [i64; MAX_VALUES],
    n: u8,
}

impl Values {
    /// From a slice (at most [`MAX_VALUES`] are kept).
    pub fn from_slice(s: &[i64]) -> Values {
        let mut v = Values::default();
        for &x in s.iter().take(MAX_VALUES) {
            v.v[v.n as usize] = x;
            v.n += 1;
        }
        v
    }
    /// The values.
    pub fn as_slice(&self) -> &[i64] {
        &self.v[..self.n as usize]
    }
    /// Number of values.
    pub fn len(&self) -> usize {
        self.n as usize
    }
    /// True if there are none.
    pub fn is_empty(&self) -> bool {
        self.n == 0
    }
    /// Value `i` (0-based).
    pub fn get(&self, i: usize) -> Option<i64> {
        self.as_slice().get(i).copied()
    }
}

/// One `&f` feedback line of the 2015 g/roboteq MicroBasic script (§1.15), raw integer fields.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct ScriptFeedback {
    /// Channel (1-based).
    pub channel: u8,
    /// Motor amps ×10.
    pub motor_amps_x10: i64,
    /// Motor command applied.
    pub motor_command: i64,
    /// Motor power ±1000.
    pub motor_power: i64,
    /// Encoder speed (RPM).
    pub speed_rpm: i64,
    /// Absolute encoder counter.
    pub counter: i64,
    /// Battery volts ×10.
    pub battery_v_x10: i64,
    /// Battery amps ×10.
    pub battery_amps_x10: i64,
    /// Analog input (thermistor).
    pub analog_in: i64,
    /// Temperature (°C).
    pub temperature_c: i64,
}

/// One `&s` status line of the 2015 script (§1.15).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct ScriptStatus {
    /// Script version (8 in g/roboteq 0.1.2, 28 in 0.2.0).
    pub version: i64,
    /// Fault flags (FF).
    pub fault_flags: i64,
    /// Status flags (FS).
    pub status_flags: i64,
    /// Internal volts ×10.
    pub internal_v_x10: i64,
    /// 5 V output (mV).
    pub five_v_mv: i64,
    /// MCU temperature (°C).
    pub mcu_temperature_c: i64,
}

/// One parsed line.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Reply<'a> {
    /// `+`: the last command was accepted.
    Ack,
    /// `-`: the last command was not recognised or not accepted.
    Nak,
    /// `HLD`: script download mode.
    Hld,
    /// A copy of a command (echo on): starts with one of `! ? ^ ~ % #`.
    Echo(&'a [u8]),
    /// `NAME=v[:v]…` with integer values.
    Values(Name, Values),
    /// `NAME=text` for the text replies (`FID`, `TRN`).
    Text(Name, &'a str),
    /// `&f:…`.
    Feedback(ScriptFeedback),
    /// `&s:…`.
    Status(ScriptStatus),
    /// Anything else that is printable (another script's output, a banner).
    Unknown(&'a [u8]),
}

fn is_text_name(name: &Name) -> bool {
    matches!(name.as_str(), "FID" | "TRN" | "UID")
}

/// Parse a decimal integer that fits a 32-bit register (signed, or unsigned for flags/ids).
fn parse_int(b: &[u8]) -> Option<i64> {
    let (neg, d) = match b.strip_prefix(b"-") {
        Some(d) => (true, d),
        None => (false, b),
    };
    if d.is_empty() || d.len() > 10 || !d.iter().all(u8::is_ascii_digit) {
        return None;
    }
    let mut v: i64 = 0;
    for &c in d {
        v = v * 10 + (c - b'0') as i64;
    }
    let v = if neg { -v } else { v };
    (i32::MIN as i64..=u32::MAX as i64)
        .contains(&v)
        .then_some(v)
}

fn parse_fields<const N: usize>(body: &[u8]) -> Result<[i64; N], LineError> {
    let mut out = [0i64; N];
    let mut n = 0;
    for f in body.split(|&c| c == b':') {
        if n == N {
            return Err(LineError::FieldCount);
        }
        out[n] = parse_int(f).ok_or(LineError::BadValue)?;
        n += 1;
    }
    if n != N {
        return Err(LineError::FieldCount);
    }
    Ok(out)
}

/// Parse one framed line (without its CR).
pub fn parse_line(line: &[u8]) -> Result<Reply<'_>, LineError> {
    if line.len() > MAX_LINE_LEN {
        return Err(LineError::TooLong);
    }
    if !line.is_ascii() {
        return Err(LineError::NotAscii);
    }
    match line {
        b"+" => return Ok(Reply::Ack),
        b"-" => return Ok(Reply::Nak),
        b"HLD" => return Ok(Reply::Hld),
        _ => {}
    }
    if let Some(&c) = line.first()
        && b"!?^~%#".contains(&c)
    {
        return Ok(Reply::Echo(line));
    }
    if let Some(rest) = line.strip_prefix(b"&f:") {
        let f = parse_fields::<10>(rest)?;
        let channel = u8::try_from(f[0])
            .ok()
            .filter(|c| (1..=2).contains(c))
            .ok_or(LineError::BadValue)?;
        return Ok(Reply::Feedback(ScriptFeedback {
            channel,
            motor_amps_x10: f[1],
            motor_command: f[2],
            motor_power: f[3],
            speed_rpm: f[4],
            counter: f[5],
            battery_v_x10: f[6],
            battery_amps_x10: f[7],
            analog_in: f[8],
            temperature_c: f[9],
        }));
    }
    if let Some(rest) = line.strip_prefix(b"&s:") {
        let f = parse_fields::<6>(rest)?;
        return Ok(Reply::Status(ScriptStatus {
            version: f[0],
            fault_flags: f[1],
            status_flags: f[2],
            internal_v_x10: f[3],
            five_v_mv: f[4],
            mcu_temperature_c: f[5],
        }));
    }
    if let Some(eq) = line.iter().position(|&c| c == b'=')
        && let Some(name) = Name::from_bytes(&line[..eq])
    {
        let rest = &line[eq + 1..];
        if is_text_name(&name) {
            // Printable ASCII, checked above.
            return Ok(Reply::Text(name, std::str::from_utf8(rest).unwrap_or("")));
        }
        let mut values = Values::default();
        for f in rest.split(|&c| c == b':') {
            if values.len() == MAX_VALUES {
                return Err(LineError::FieldCount);
            }
            let v = parse_int(f).ok_or(LineError::BadValue)?;
            values.v[values.len()] = v;
            values.n += 1;
        }
        return Ok(Reply::Values(name, values));
    }
    Ok(Reply::Unknown(line))
}

/// Format a reply line the way the controller prints it, CR included (used by the emulator and
/// by the round-trip tests).
pub fn format_reply(reply: &Reply<'_>, out: &mut Vec<u8>) {
    use std::io::Write;
    match reply {
        Reply::Ack => out.push(b'+'),
        Reply::Nak => out.push(b'-'),
        Reply::Hld => out.extend_from_slice(b"HLD"),
        Reply::Echo(b) | Reply::Unknown(b) => out.extend_from_slice(b),
        Reply::Values(name, v) => {
            out.extend_from_slice(name.as_str().as_bytes());
            out.push(b'=');
            for (i, x) in v.as_slice().iter().enumerate() {
                if i > 0 {
                    out.push(b':');
                }
                let _ = write!(out, "{x}");
            }
        }
        Reply::Text(name, t) => {
            let _ = write!(out, "{name}={t}");
        }
        Reply::Feedback(f) => {
            let _ = write!(
                out,
                "&f:{}:{}:{}:{}:{}:{}:{}:{}:{}:{}",
                f.channel,
                f.motor_amps_x10,
                f.motor_command,
                f.motor_power,
                f.speed_rpm,
                f.counter,
                f.battery_v_x10,
                f.battery_amps_x10,
                f.analog_in,
                f.temperature_c
            );
        }
        Reply::Status(s) => {
            let _ = write!(
                out,
                "&s:{}:{}:{}:{}:{}:{}",
                s.version,
                s.fault_flags,
                s.status_flags,
                s.internal_v_x10,
                s.five_v_mv,
                s.mcu_temperature_c
            );
        }
    }
    out.push(b'\r');
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::command::names;
    use proptest::prelude::*;

    fn lines_of(decoder: &mut LineDecoder, bytes: &[u8]) -> Vec<Result<Vec<u8>, LineError>> {
        let mut out = Vec::new();
        decoder.feed(bytes, |l| out.push(l.map(<[u8]>::to_vec)));
        out
    }

    #[test]
    fn parses_the_manual_replies() {
        assert_eq!(parse_line(b"+"), Ok(Reply::Ack));
        assert_eq!(parse_line(b"-"), Ok(Reply::Nak));
        assert_eq!(
            parse_line(b"A=100:200"),
            Ok(Reply::Values(names::A, Values::from_slice(&[100, 200])))
        );
        assert_eq!(
            parse_line(b"V=135:246:4730"),
            Ok(Reply::Values(
                names::V,
                Values::from_slice(&[135, 246, 4730])
            ))
        );
        assert_eq!(
            parse_line(b"C=-2147483648"),
            Ok(Reply::Values(
                names::C,
                Values::from_slice(&[i32::MIN as i64])
            ))
        );
        assert_eq!(
            parse_line(b"FID=Roboteq v1.3 RCB400 03/11/2014"),
            Ok(Reply::Text(names::FID, "Roboteq v1.3 RCB400 03/11/2014"))
        );
        assert!(matches!(parse_line(b"!G 1 500"), Ok(Reply::Echo(_))));
        assert!(
            matches!(parse_line(b"&f:1:12:500:250:1200:-3400:246:5:2000:31"), Ok(Reply::Feedback(f)) if f.counter == -3400)
        );
        assert!(
            matches!(parse_line(b"&s:28:16:129:135:4730:35"), Ok(Reply::Status(s)) if s.fault_flags == 16)
        );
        assert_eq!(parse_line(b"&f:1:12:500"), Err(LineError::FieldCount));
        assert_eq!(
            parse_line(b"&f:3:1:1:1:1:1:1:1:1:1"),
            Err(LineError::BadValue)
        );
        assert_eq!(parse_line(b"C=12a4"), Err(LineError::BadValue));
        assert_eq!(parse_line(b"C=99999999999"), Err(LineError::BadValue));
        assert_eq!(parse_line(b"C="), Err(LineError::BadValue));
        assert_eq!(parse_line(b"C=1::2"), Err(LineError::BadValue));
        assert!(matches!(parse_line(b"hello world"), Ok(Reply::Unknown(_))));
    }

    #[test]
    fn framing_ignores_lf_and_drops_overlong_lines_whole() {
        let mut d = LineDecoder::default();
        let mut input = b"A=1\r\n+\r".to_vec();
        input.extend(std::iter::repeat_n(b'9', 200));
        input.extend(b"\rC=5\r\xffC=6\r");
        let got = lines_of(&mut d, &input);
        assert_eq!(
            got,
            vec![
                Ok(b"A=1".to_vec()),
                Ok(b"+".to_vec()),
                Err(LineError::TooLong),
                Ok(b"C=5".to_vec()),
                Err(LineError::NotAscii)
            ]
        );
    }

    fn any_reply_line() -> impl Strategy<Value = Vec<u8>> {
        let v = -2_147_483_648i64..=2_147_483_647;
        prop_oneof![
            Just(b"+".to_vec()),
            Just(b"-".to_vec()),
            (
                prop::sample::select(vec!["A", "C", "S", "V", "FF", "BA"]),
                prop::collection::vec(v.clone(), 1..4)
            )
                .prop_map(|(n, vs)| {
                    let mut out = Vec::new();
                    format_reply(
                        &Reply::Values(Name::new(n).unwrap(), Values::from_slice(&vs)),
                        &mut out,
                    );
                    out.pop();
                    out
                }),
            (1u8..=2, prop::collection::vec(v.clone(), 9)).prop_map(|(c, f)| {
                let mut out = Vec::new();
                format_reply(
                    &Reply::Feedback(ScriptFeedback {
                        channel: c,
                        motor_amps_x10: f[0],
                        motor_command: f[1],
                        motor_power: f[2],
                        speed_rpm: f[3],
                        counter: f[4],
                        battery_v_x10: f[5],
                        battery_amps_x10: f[6],
                        analog_in: f[7],
                        temperature_c: f[8],
                    }),
                    &mut out,
                );
                out.pop();
                out
            }),
            "[a-z ]{1,20}".prop_map(|s| s.into_bytes()),
        ]
    }

    proptest! {
        /// R4: random split points and coalesced lines give exactly the unsplit line sequence.
        #[test]
        fn r4_partial_and_coalesced_lines(lines in prop::collection::vec(any_reply_line(), 1..40),
                                          cuts in prop::collection::vec(1usize..17, 1..200)) {
            let mut stream = Vec::new();
            for l in &lines {
                stream.extend_from_slice(l);
                stream.push(b'\r');
            }
            let mut d = LineDecoder::default();
            let mut got = Vec::new();
            let mut rest = &stream[..];
            let mut i = 0;
            while !rest.is_empty() {
                let n = cuts[i % cuts.len()].min(rest.len());
                i += 1;
                d.feed(&rest[..n], |l| got.push(l.unwrap().to_vec()));
                rest = &rest[n..];
            }
            prop_assert_eq!(got, lines);
            prop_assert_eq!(d.pending(), 0);
        }

        /// R18 (round trip): parse(format(x)) == x for every reply type.
        #[test]
        fn round_trip(line in any_reply_line()) {
            let r = parse_line(&line).unwrap();
            let mut out = Vec::new();
            format_reply(&r, &mut out);
            prop_assert_eq!(&out[..out.len() - 1], &line[..]);
            prop_assert_eq!(parse_line(&out[..out.len() - 1]).unwrap(), r);
        }

        /// R5: arbitrary bytes never panic the decoder or the parser.
        #[test]
        fn r5_garbage_never_panics(bytes in prop::collection::vec(any::<u8>(), 0..600)) {
            let mut d = LineDecoder::default();
            d.feed(&bytes, |l| {
                if let Ok(l) = l {
                    assert!(l.len() <= MAX_LINE_LEN && !l.contains(&b'\r'));
                    let _ = parse_line(l);
                }
            });
            let _ = parse_line(&bytes);
        }
    }
}
