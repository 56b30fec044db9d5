//! Commands the driver sends, and their encoding (roboteq.md §1.3–§1.8, §1.12).
//!
//! Every command is one ASCII line ending in exactly one CR, with single spaces between the name
//! and its arguments (`!G 1 500\r`). Names are upper case; `_` (which the controller reads as a CR)
//! and other control characters never appear inside a line. Encoding writes into a fixed
//! [`Line`] buffer: no allocation, so it can run in the control loop.

use std::fmt;

/// Longest line the driver ever writes (test R1: ≤ 64 bytes).
pub const MAX_COMMAND_LEN: usize = 64;

/// A short upper-case name of a command, query or configuration item (`G`, `FF`, `ECHOF`).
#[derive(Clone, Copy, PartialEq, Eq, Hash)]
pub struct Name {
    bytes: [u8; 8],
    len: u8,
}

impl Name {
    /// A name from ASCII letters (1–8 of them); lower case is folded to upper case.
    pub const fn new(s: &str) -> Option<Name> {
        let b = s.as_bytes();
        if b.is_empty() || b.len() > 8 {
            return None;
        }
        let mut bytes = [0u8; 8];
        let mut i = 0;
        while i < b.len() {
            let c = b[i].to_ascii_uppercase();
            if !c.is_ascii_uppercase() {
                return None;
            }
            bytes[i] = c;
            i += 1;
        }
        Some(Name {
            bytes,
            len: b.len() as u8,
        })
    }

    /// A name from raw bytes (letters only), as parsed from a reply.
    pub fn from_bytes(b: &[u8]) -> Option<Name> {
        if b.is_empty() || b.len() > 8 || !b.iter().all(u8::is_ascii_alphabetic) {
            return None;
        }
        let mut bytes = [0u8; 8];
        for (d, s) in bytes.iter_mut().zip(b) {
            *d = s.to_ascii_uppercase();
        }
        Some(Name {
            bytes,
            len: b.len() as u8,
        })
    }

    /// The name's letters.
    pub fn as_str(&self) -> &str {
        // Only ASCII letters are ever stored.
        std::str::from_utf8(&self.bytes[..self.len as usize]).unwrap_or("?")
    }
}

impl fmt::Debug for Name {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.as_str())
    }
}

impl fmt::Display for Name {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.as_str())
    }
}

macro_rules! names {
    ($($id:ident = $s:literal),* $(,)?) => {
        $(
            #[doc = concat!("`", $s, "`")]
            pub const $id: Name = match Name::new($s) { Some(n) => n, None => panic!() };
        )*
    };
}

/// The names the driver and the emulator use.
pub mod names {
    use super::Name;
    names! {
        G = "G", S = "S", MS = "MS", EX = "EX", MG = "MG", C = "C",
        A = "A", BA = "BA", V = "V", T = "T", SR = "SR", FF = "FF", FS = "FS", FM = "FM",
        FID = "FID", TRN = "TRN",
        ECHOF = "ECHOF", RWD = "RWD", MMOD = "MMOD", MXRPM = "MXRPM", EPPR = "EPPR",
        MAC = "MAC", MDEC = "MDEC",
    }
}

/// Which class of command (the line's first character, roboteq.md §1.4).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Class {
    /// `!`: runtime command; refreshes the watchdog; answered `+` or `-`.
    Runtime,
    /// `?`: runtime query; answered `NAME=v[:v]`.
    Query,
    /// `^`: set configuration; answered `+` or `-`.
    SetConfig,
    /// `~`: read configuration; answered `NAME=v[:v]`.
    GetConfig,
}

impl Class {
    /// The prefix character.
    pub const fn prefix(self) -> u8 {
        match self {
            Class::Runtime => b'!',
            Class::Query => b'?',
            Class::SetConfig => b'^',
            Class::GetConfig => b'~',
        }
    }
}

/// One command line.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Command {
    /// A named command with up to two integer arguments (`!G 1 500`, `?A`, `^RWD 250`, `~MXRPM 1`).
    Named {
        /// Class (prefix).
        class: Class,
        /// Name.
        name: Name,
        /// Arguments (the first `argc` are used).
        args: [i32; 2],
        /// Number of arguments, 0–2.
        argc: u8,
    },
    /// `# C`: clear the query history and stop auto-sending (no reply).
    HistoryClear,
    /// `# nn`: auto-send the history, one query every `nn` ms (1–32000; no reply).
    HistoryRepeat(u16),
}

impl Command {
    const fn named(class: Class, name: Name, args: [i32; 2], argc: u8) -> Command {
        Command::Named {
            class,
            name,
            args,
            argc,
        }
    }
    /// `!G ch v`: go to speed, v in −1000…1000 (fraction of MXRPM in closed-loop speed mode).
    pub const fn go(channel: u8, value: i32) -> Command {
        Command::named(Class::Runtime, names::G, [channel as i32, value], 2)
    }
    /// `!MS ch`: stop in all modes.
    pub const fn motor_stop(channel: u8) -> Command {
        Command::named(Class::Runtime, names::MS, [channel as i32, 0], 1)
    }
    /// `!EX`: emergency stop (the power stage is switched off; the wheels coast).
    pub const fn emergency_stop() -> Command {
        Command::named(Class::Runtime, names::EX, [0, 0], 0)
    }
    /// `!MG`: release the emergency stop. Only ever sent on an explicit operator reset.
    pub const fn release_emergency_stop() -> Command {
        Command::named(Class::Runtime, names::MG, [0, 0], 0)
    }
    /// `?NAME` (all channels) or `?NAME ch`.
    pub const fn query(name: Name, channel: Option<u8>) -> Command {
        match channel {
            Some(c) => Command::named(Class::Query, name, [c as i32, 0], 1),
            None => Command::named(Class::Query, name, [0, 0], 0),
        }
    }
    /// `^NAME v` or `^NAME ch v`.
    pub const fn set_config(name: Name, channel: Option<u8>, value: i32) -> Command {
        match channel {
            Some(c) => Command::named(Class::SetConfig, name, [c as i32, value], 2),
            None => Command::named(Class::SetConfig, name, [value, 0], 1),
        }
    }
    /// `~NAME` or `~NAME ch`.
    pub const fn get_config(name: Name, channel: Option<u8>) -> Command {
        match channel {
            Some(c) => Command::named(Class::GetConfig, name, [c as i32, 0], 1),
            None => Command::named(Class::GetConfig, name, [0, 0], 0),
        }
    }

    /// The name, for named commands.
    pub fn name(&self) -> Option<Name> {
        match self {
            Command::Named { name, .. } => Some(*name),
            _ => None,
        }
    }

    /// The class, for named commands.
    pub fn class(&self) -> Option<Class> {
        match self {
            Command::Named { class, .. } => Some(*class),
            _ => None,
        }
    }

    /// The reply the controller gives (§1.4): `+`/`-`, a `NAME=` line, or nothing.
    pub fn expects(&self) -> Expect {
        match self {
            Command::Named {
                class: Class::Runtime | Class::SetConfig,
                ..
            } => Expect::Ack,
            Command::Named { name, .. } => Expect::Value(*name),
            Command::HistoryClear | Command::HistoryRepeat(_) => Expect::Nothing,
        }
    }

    /// True for a runtime command that sets a non-zero motor target (`!G`/`!S` with v ≠ 0).
    pub fn is_motion(&self) -> bool {
        matches!(self, Command::Named { class: Class::Runtime, name, args, argc: 2 }
            if (*name == names::G || *name == names::S) && args[1] != 0)
    }

    /// Encode the command line, CR included.
    pub fn encode(&self) -> Line {
        let mut line = Line::new();
        match self {
            Command::Named {
                class,
                name,
                args,
                argc,
            } => {
                line.push(class.prefix());
                line.extend(name.as_str().as_bytes());
                for a in &args[..(*argc as usize).min(2)] {
                    line.push(b' ');
                    line.push_int(*a as i64);
                }
            }
            Command::HistoryClear => line.extend(b"# C"),
            Command::HistoryRepeat(ms) => {
                line.extend(b"# ");
                line.push_int((*ms).clamp(1, 32000) as i64);
            }
        }
        line.push(b'\r');
        line
    }
}

/// What a command is answered with.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Expect {
    /// `+` (accepted) or `-` (rejected).
    Ack,
    /// A `NAME=…` line.
    Value(Name),
    /// No reply.
    Nothing,
}

/// A fixed-capacity line buffer (no allocation).
#[derive(Clone, Copy)]
pub struct Line {
    buf: [u8; MAX_COMMAND_LEN],
    len: usize,
}

impl Line {
    const fn new() -> Line {
        Line {
            buf: [0; MAX_COMMAND_LEN],
            len: 0,
        }
    }
    fn push(&mut self, b: u8) {
        if self.len < MAX_COMMAND_LEN {
            self.buf[self.len] = b;
            self.len += 1;
        }
    }
    fn extend(&mut self, bs: &[u8]) {
        for &b in bs {
            self.push(b);
        }
    }
    fn push_int(&mut self, v: i64) {
        if v < 0 {
            self.push(b'-');
        }
        let mut digits = [0u8; 20];
        let mut n = v.unsigned_abs();
        let mut k = 0;
        loop {
            digits[k] = b'0' + (n % 10) as u8;
            k += 1;
            n /= 10;
            if n == 0 {
                break;
            }
        }
        for i in (0..k).rev() {
            self.push(digits[i]);
        }
    }
    /// The bytes, CR included.
    pub fn as_bytes(&self) -> &[u8] {
        &self.buf[..self.len]
    }
    /// The bytes without the final CR.
    pub fn body(&self) -> &[u8] {
        let b = self.as_bytes();
        b.strip_suffix(b"\r").unwrap_or(b)
    }
}

impl fmt::Debug for Line {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "{:?}", String::from_utf8_lossy(self.as_bytes()))
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    fn any_command() -> impl Strategy<Value = Command> {
        let channel = 1u8..=2;
        prop_oneof![
            (channel.clone(), -1000i32..=1000).prop_map(|(c, v)| Command::go(c, v)),
            channel.clone().prop_map(Command::motor_stop),
            Just(Command::emergency_stop()),
            Just(Command::release_emergency_stop()),
            (
                prop::sample::select(vec![
                    names::A,
                    names::BA,
                    names::V,
                    names::C,
                    names::S,
                    names::FF,
                    names::FS,
                    names::FM,
                    names::FID,
                    names::T
                ]),
                prop::option::of(1u8..=3)
            )
                .prop_map(|(n, c)| Command::query(n, c)),
            (
                prop::sample::select(vec![
                    names::ECHOF,
                    names::RWD,
                    names::MXRPM,
                    names::EPPR,
                    names::MAC,
                    names::MDEC
                ]),
                prop::option::of(1u8..=2),
                1i32..=65000
            )
                .prop_map(|(n, c, v)| Command::set_config(n, c, v)),
            (
                prop::sample::select(vec![names::ECHOF, names::RWD, names::MXRPM]),
                prop::option::of(1u8..=2)
            )
                .prop_map(|(n, c)| Command::get_config(n, c)),
            Just(Command::HistoryClear),
            (1u16..=32000).prop_map(Command::HistoryRepeat),
        ]
    }

    /// `^[!?^~%#][A-Z]+( -?\d+){0,2}\r$` or the `# C` / `# nn` forms, without a regex crate.
    fn well_formed(b: &[u8]) -> bool {
        if b == b"# C\r" {
            return true;
        }
        if let Some(rest) = b.strip_prefix(b"# ") {
            let d = rest.strip_suffix(b"\r").unwrap_or(b"x");
            return !d.is_empty() && d.iter().all(u8::is_ascii_digit);
        }
        let Some(body) = b.strip_suffix(b"\r") else {
            return false;
        };
        if body.is_empty() || !b"!?^~%".contains(&body[0]) {
            return false;
        }
        let mut parts = body[1..].split(|&c| c == b' ');
        let name = parts.next().unwrap_or(b"");
        if name.is_empty() || !name.iter().all(u8::is_ascii_uppercase) {
            return false;
        }
        let mut n = 0;
        for p in parts {
            let d = p.strip_prefix(b"-").unwrap_or(p);
            if d.is_empty() || !d.iter().all(u8::is_ascii_digit) {
                return false;
            }
            n += 1;
        }
        n <= 2
    }

    proptest! {
        /// R1: every command the driver can emit is framed correctly.
        #[test]
        fn r1_command_framing(cmd in any_command()) {
            let line = cmd.encode();
            let b = line.as_bytes();
            prop_assert!(b.len() <= MAX_COMMAND_LEN);
            prop_assert!(b.is_ascii());
            prop_assert_eq!(b.iter().filter(|&&c| c == b'\r').count(), 1);
            prop_assert_eq!(*b.last().unwrap(), b'\r');
            prop_assert!(!b.contains(&b'\n') && !b.contains(&b'_'));
            prop_assert!(well_formed(b), "{:?}", line);
        }
    }

    #[test]
    fn encodes_the_manual_examples() {
        assert_eq!(Command::go(1, 500).encode().as_bytes(), b"!G 1 500\r");
        assert_eq!(Command::go(2, -1000).encode().as_bytes(), b"!G 2 -1000\r");
        assert_eq!(Command::query(names::A, None).encode().as_bytes(), b"?A\r");
        assert_eq!(
            Command::query(names::V, Some(2)).encode().as_bytes(),
            b"?V 2\r"
        );
        assert_eq!(
            Command::set_config(names::RWD, None, 250)
                .encode()
                .as_bytes(),
            b"^RWD 250\r"
        );
        assert_eq!(
            Command::get_config(names::RWD, None).encode().as_bytes(),
            b"~RWD\r"
        );
        assert_eq!(Command::HistoryClear.encode().as_bytes(), b"# C\r");
        assert_eq!(Command::HistoryRepeat(10).encode().as_bytes(), b"# 10\r");
        assert_eq!(Command::emergency_stop().encode().as_bytes(), b"!EX\r");
        assert!(Command::go(1, 3).is_motion() && !Command::go(1, 0).is_motion());
        assert_eq!(Name::new("echof"), Some(names::ECHOF));
        assert_eq!(Name::new("E1"), None);
    }
}
