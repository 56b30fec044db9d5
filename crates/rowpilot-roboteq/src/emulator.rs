//! A software MDC2230: the protocol, the watchdog, the e-stop and two motors, as specified in
//! roboteq.md §1.18. It is a pure state machine fed with bytes and ticked with time; the
//! pseudo-terminal host around it (feature `serial`) adds the wire: pacing and fault injection.
//!
//! Behaviours modelled on purpose, because the real unit may have them (§1.10–§1.11):
//! - echo is on at power-up, and every valid character is echoed;
//! - only `!` commands refresh the serial watchdog (RWD, default 1000 ms); a trip sets the motor
//!   targets to zero, and with [`ResumeAfterTrip::OnAnyBang`] (the default, the worst reading of
//!   the manual) *any* later `!` resumes the speed that was running before the trip;
//! - RWD is not enforced in MMOD 3 (closed-loop count position), as reported in g/roboteq PR #9;
//! - `!EX` switches the power stage off (the wheels coast, FF 0x10); `!MG` releases it and, with
//!   [`ResumeAfterMg::KeepCmd`], resumes the last command;
//! - the 16-entry query history with `# C`, `# nn` and `#`.

use crate::command::{Name, names};
use crate::reply::{Reply, Values, format_reply};
use std::collections::VecDeque;

/// What a `!` command does after a watchdog trip (§1.18).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum ResumeAfterTrip {
    /// The trip zeroes the stored commands; nothing resumes.
    None,
    /// Any valid `!` clears the trip and the pre-trip speed resumes (manual, read literally).
    OnAnyBang,
    /// Only a motion command (`!G`, `!S`, `!MS`) clears the trip.
    OnMotionCmd,
}

/// What `!MG` does to the stored command (§1.11, hardware check H4).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum ResumeAfterMg {
    /// The last command resumes.
    KeepCmd,
    /// The command is zeroed.
    ZeroCmd,
}

/// Emulator settings (defaults are the controller's power-up state).
#[derive(Clone, Debug)]
pub struct EmulatorConfig {
    /// `?FID` reply.
    pub fid: String,
    /// Echo at power-up (the real default: on).
    pub echo: bool,
    /// RWD at power-up (ms).
    pub rwd_ms: u32,
    /// Watchdog resume behaviour.
    pub resume_after_trip: ResumeAfterTrip,
    /// `!MG` behaviour.
    pub resume_after_mg: ResumeAfterMg,
    /// MXRPM per channel.
    pub mxrpm: [u32; 2],
    /// EPPR per channel.
    pub eppr: [u32; 2],
    /// Acceleration (0.1 RPM/s) per channel.
    pub mac: [u32; 2],
    /// Deceleration (0.1 RPM/s) per channel.
    pub mdec: [u32; 2],
    /// Time constant (s) of a coasting motor (power stage off).
    pub coast_tau_s: f64,
    /// Probability that a `!`/`^` command is answered `-` and not applied.
    pub nak_rate: f64,
    /// Probability that a reply is lost (the command is applied).
    pub drop_reply_rate: f64,
    /// Seed of the fault RNG.
    pub seed: u64,
    /// Print the 2015 g/roboteq script stream (`&f`/`&s`) every this many ms.
    pub script_stream_ms: Option<u32>,
    /// Queries preloaded in the history and auto-sent from power-up (`^TELS`), every this many ms.
    pub power_on_stream: Option<(Vec<String>, u16)>,
    /// Battery voltage (V).
    pub battery_v: f64,
    /// The motors are driven from outside (a simulator): the emulator reports targets and takes
    /// speeds and counters from [`Mdc2230::set_plant`].
    pub external_plant: bool,
}

impl Default for EmulatorConfig {
    fn default() -> Self {
        EmulatorConfig {
            fid: "Roboteq v1.3 RCB400 03/11/2014".into(),
            echo: true,
            rwd_ms: 1000,
            resume_after_trip: ResumeAfterTrip::OnAnyBang,
            resume_after_mg: ResumeAfterMg::KeepCmd,
            mxrpm: [3000; 2],
            eppr: [500; 2],
            mac: [20000; 2],
            mdec: [20000; 2],
            coast_tau_s: 0.8,
            nak_rate: 0.0,
            drop_reply_rate: 0.0,
            seed: 1,
            script_stream_ms: None,
            power_on_stream: None,
            battery_v: 24.6,
            external_plant: false,
        }
    }
}

/// How a channel's power stage is driven.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Drive {
    /// Closed-loop speed target (RPM).
    Speed(f64),
    /// Power stage off: the motor coasts.
    Coast,
}

#[derive(Clone, Debug)]
struct Channel {
    mmod: i32,
    mxrpm: u32,
    eppr: u32,
    mac: u32,
    mdec: u32,
    cmd: i32,
    rpm: f64,
    position: f64,
    counter: i32,
    fm: u8,
}

/// One line the emulator received, with its time (for tests and the log).
#[derive(Clone, Debug)]
pub struct Received {
    /// Time (ms) since the emulator started.
    pub t_ms: f64,
    /// The line (without CR), upper-cased.
    pub line: String,
    /// Whether it was accepted.
    pub accepted: bool,
}

/// The emulated controller.
pub struct Mdc2230 {
    cfg: EmulatorConfig,
    echo: bool,
    rwd_ms: u32,
    last_bang_ms: f64,
    tripped: bool,
    /// Number of watchdog trips.
    pub trips: u64,
    last_trip: Option<(f64, f64)>,
    last_moving_drive_ms: Option<f64>,
    estop: bool,
    ff_extra: u8,
    ch: [Channel; 2],
    history: VecDeque<Vec<u8>>,
    autorepeat: Option<(u16, f64, usize)>,
    script_next_ms: f64,
    script_loops: u64,
    input: Vec<u8>,
    out: Vec<u8>,
    rng: u64,
    now_ms: f64,
    log: VecDeque<Received>,
    /// Lines received in all (for throughput tests).
    pub lines_received: u64,
}

const LOG_CAP: usize = 200_000;
const SAFETY_KEY: &str = "321654987";

impl Mdc2230 {
    /// A controller at power-up.
    pub fn new(cfg: EmulatorConfig) -> Mdc2230 {
        let ch = |i: usize| Channel {
            mmod: 1,
            mxrpm: cfg.mxrpm[i],
            eppr: cfg.eppr[i],
            mac: cfg.mac[i],
            mdec: cfg.mdec[i],
            cmd: 0,
            rpm: 0.0,
            position: 0.0,
            counter: 0,
            fm: 0,
        };
        let mut m = Mdc2230 {
            echo: cfg.echo,
            rwd_ms: cfg.rwd_ms,
            last_bang_ms: 0.0,
            tripped: false,
            trips: 0,
            last_trip: None,
            last_moving_drive_ms: None,
            estop: false,
            ff_extra: 0,
            ch: [ch(0), ch(1)],
            history: VecDeque::new(),
            autorepeat: None,
            script_next_ms: 0.0,
            script_loops: 0,
            input: Vec::new(),
            out: Vec::new(),
            rng: cfg.seed.wrapping_mul(0x9E37_79B9_7F4A_7C15) | 1,
            now_ms: 0.0,
            log: VecDeque::new(),
            lines_received: 0,
            cfg,
        };
        m.power_up();
        m
    }

    fn power_up(&mut self) {
        if let Some((queries, ms)) = self.cfg.power_on_stream.clone() {
            for q in queries {
                self.history.push_back(q.into_bytes());
            }
            self.autorepeat = Some((ms, self.now_ms, 0));
        }
    }

    /// Simulate a controller reset (power cycle, `%RESET`): all runtime state is lost, echo and
    /// RWD return to their power-up values. Counters restart at zero.
    pub fn reset(&mut self) {
        let now = self.now_ms;
        let log = std::mem::take(&mut self.log);
        let lines = self.lines_received;
        let trips = self.trips;
        *self = Mdc2230::new(self.cfg.clone());
        self.now_ms = now;
        self.last_bang_ms = now;
        self.log = log;
        self.lines_received = lines;
        self.trips = trips;
    }

    fn rand(&mut self) -> f64 {
        // xorshift64*: deterministic per seed.
        self.rng ^= self.rng >> 12;
        self.rng ^= self.rng << 25;
        self.rng ^= self.rng >> 27;
        (self.rng.wrapping_mul(0x2545_F491_4F6C_DD1D) >> 11) as f64 / (1u64 << 53) as f64
    }

    /// Feed received bytes at time `now_ms`.
    pub fn receive(&mut self, bytes: &[u8], now_ms: f64) {
        self.now_ms = self.now_ms.max(now_ms);
        for &b in bytes {
            match b {
                0x05 => self.out.push(0x06),
                b'\r' | b'_' => {
                    if self.echo {
                        self.out.push(b'\r');
                    }
                    let line = std::mem::take(&mut self.input);
                    if !line.is_empty() {
                        self.dispatch(&line);
                    }
                }
                0..0x20 => {}
                _ => {
                    if self.echo {
                        self.out.push(b);
                    }
                    if self.input.len() < 256 {
                        self.input.push(b);
                    }
                }
            }
        }
    }

    /// Take everything the controller has written since the last call.
    pub fn take_output(&mut self) -> Vec<u8> {
        std::mem::take(&mut self.out)
    }

    fn reply(&mut self, r: Reply<'_>) {
        if self.cfg.drop_reply_rate > 0.0 && self.rand() < self.cfg.drop_reply_rate {
            return;
        }
        format_reply(&r, &mut self.out);
    }

    fn log_line(&mut self, line: &[u8], accepted: bool) {
        self.lines_received += 1;
        if self.log.len() == LOG_CAP {
            self.log.pop_front();
        }
        self.log.push_back(Received {
            t_ms: self.now_ms,
            line: String::from_utf8_lossy(line).to_ascii_uppercase(),
            accepted,
        });
    }

    /// The lines received so far (the most recent 200 000).
    pub fn log(&self) -> impl Iterator<Item = &Received> {
        self.log.iter()
    }

    /// Forget the log.
    pub fn clear_log(&mut self) {
        self.log.clear();
    }

    fn dispatch(&mut self, raw: &[u8]) {
        let line: Vec<u8> = raw.to_ascii_uppercase();
        let ok = self.dispatch_inner(&line);
        self.log_line(&line, ok);
    }

    fn args(rest: &[u8]) -> Option<(Name, Vec<i64>)> {
        let text = std::str::from_utf8(rest).ok()?;
        let mut it = text.split([' ', ':']).filter(|s| !s.is_empty());
        let name = Name::new(it.next()?)?;
        let mut args = Vec::new();
        for a in it {
            args.push(a.parse::<i64>().ok()?);
        }
        Some((name, args))
    }

    fn channel_index(c: i64) -> Option<usize> {
        (1..=2).contains(&c).then(|| (c - 1) as usize)
    }

    fn dispatch_inner(&mut self, line: &[u8]) -> bool {
        let (prefix, rest) = (line[0], &line[1..]);
        match prefix {
            b'!' => {
                if self.cfg.nak_rate > 0.0 && self.rand() < self.cfg.nak_rate {
                    self.reply(Reply::Nak);
                    return false;
                }
                let ok = Self::args(rest).is_some_and(|(n, a)| self.runtime(n, &a));
                self.reply(if ok { Reply::Ack } else { Reply::Nak });
                ok
            }
            b'?' => match Self::args(rest) {
                Some((n, a)) => {
                    let ok = self.query(n, &a);
                    if ok {
                        if self.history.len() == 16 {
                            self.history.pop_front();
                        }
                        self.history.push_back(line.to_vec());
                    } else {
                        self.reply(Reply::Nak);
                    }
                    ok
                }
                None => {
                    self.reply(Reply::Nak);
                    false
                }
            },
            b'^' => {
                if self.cfg.nak_rate > 0.0 && self.rand() < self.cfg.nak_rate {
                    self.reply(Reply::Nak);
                    return false;
                }
                let ok = Self::args(rest).is_some_and(|(n, a)| self.set_config(n, &a));
                self.reply(if ok { Reply::Ack } else { Reply::Nak });
                ok
            }
            b'~' => match Self::args(rest).and_then(|(n, a)| self.get_config(n, &a)) {
                Some((n, v)) => {
                    self.reply(Reply::Values(n, v));
                    true
                }
                None => {
                    self.reply(Reply::Nak);
                    false
                }
            },
            b'#' => {
                let arg = std::str::from_utf8(rest).unwrap_or("").trim();
                if arg == "C" {
                    self.history.clear();
                    self.autorepeat = None;
                    true
                } else if arg.is_empty() {
                    if self.autorepeat.take().is_none()
                        && let Some(q) = self.history.pop_front()
                    {
                        self.execute_history(&q);
                        self.history.push_back(q);
                    }
                    true
                } else if let Ok(ms) = arg.parse::<u16>()
                    && (1..=32000).contains(&ms)
                {
                    self.autorepeat = Some((ms, self.now_ms + ms as f64, 0));
                    true
                } else {
                    self.reply(Reply::Nak);
                    false
                }
            }
            b'%' => {
                let text = std::str::from_utf8(rest).unwrap_or("");
                let mut it = text.split_whitespace();
                match (it.next(), it.next()) {
                    (Some("RESET"), Some(SAFETY_KEY)) => {
                        self.reset();
                        true
                    }
                    (Some("EESAV"), None) => {
                        self.reply(Reply::Ack);
                        true
                    }
                    _ => {
                        self.reply(Reply::Nak);
                        false
                    }
                }
            }
            _ => {
                self.reply(Reply::Nak);
                false
            }
        }
    }

    fn runtime(&mut self, name: Name, a: &[i64]) -> bool {
        let n = name.as_str();
        let accepted = match (n, a) {
            ("G", [c, v]) if (-1000..=1000).contains(v) => match Self::channel_index(*c) {
                Some(i) => {
                    self.ch[i].cmd = *v as i32;
                    true
                }
                None => false,
            },
            ("S", [c, rpm]) => match Self::channel_index(*c) {
                Some(i) if rpm.unsigned_abs() <= 65535 => {
                    let mx = self.ch[i].mxrpm.max(1) as f64;
                    self.ch[i].cmd =
                        (*rpm as f64 / mx * 1000.0).round().clamp(-1000.0, 1000.0) as i32;
                    true
                }
                _ => false,
            },
            ("MS", [c]) => match Self::channel_index(*c) {
                Some(i) => {
                    self.ch[i].cmd = 0;
                    true
                }
                None => false,
            },
            ("EX", []) => {
                self.estop = true;
                true
            }
            ("MG", []) => {
                self.estop = false;
                if self.cfg.resume_after_mg == ResumeAfterMg::ZeroCmd {
                    self.ch[0].cmd = 0;
                    self.ch[1].cmd = 0;
                }
                true
            }
            ("C", [c, v]) => match Self::channel_index(*c) {
                Some(i) if i32::try_from(*v).is_ok() => {
                    self.ch[i].counter = *v as i32;
                    self.ch[i].position = *v as f64;
                    true
                }
                _ => false,
            },
            ("VAR", [_, _]) | ("B", [_, _]) | ("D0", [_]) | ("D1", [_]) | ("R", [] | [_]) => true,
            _ => false,
        };
        if accepted {
            self.last_bang_ms = self.now_ms;
            if self.tripped {
                let motion = matches!(n, "G" | "S" | "MS");
                match self.cfg.resume_after_trip {
                    ResumeAfterTrip::OnAnyBang | ResumeAfterTrip::None => self.tripped = false,
                    ResumeAfterTrip::OnMotionCmd if motion => self.tripped = false,
                    ResumeAfterTrip::OnMotionCmd => {}
                }
            }
        }
        accepted
    }

    fn fault_flags(&self) -> u8 {
        self.ff_extra | if self.estop { 0x10 } else { 0 }
    }

    fn status_flags(&self) -> u8 {
        let mut fs = 0x01; // serial mode
        if self.estop {
            fs |= 0x08;
        }
        if self.cfg.script_stream_ms.is_some() {
            fs |= 0x80;
        }
        fs
    }

    fn amps_x10(&self, i: usize) -> i64 {
        if self.estop {
            0
        } else {
            (20.0 + self.ch[i].rpm.abs() / 30.0).round() as i64
        }
    }

    fn per_channel(&mut self, name: Name, a: &[i64], f: impl Fn(&Self, usize) -> i64) -> bool {
        match a {
            [] => {
                let v = Values::from_slice(&[f(self, 0), f(self, 1)]);
                self.reply(Reply::Values(name, v));
                true
            }
            [c] => match Self::channel_index(*c) {
                Some(i) => {
                    let v = Values::from_slice(&[f(self, i)]);
                    self.reply(Reply::Values(name, v));
                    true
                }
                None => false,
            },
            _ => false,
        }
    }

    /// A reply of three values (`?V`, `?T`): all of them, or the one asked for (1–3).
    fn three(&mut self, name: Name, a: &[i64], all: [i64; 3]) -> bool {
        let v = match a {
            [] => Values::from_slice(&all),
            [e] if (1..=3).contains(e) => Values::from_slice(&[all[*e as usize - 1]]),
            _ => return false,
        };
        self.reply(Reply::Values(name, v));
        true
    }

    fn query(&mut self, name: Name, a: &[i64]) -> bool {
        match name.as_str() {
            "A" => self.per_channel(name, a, |m, i| m.amps_x10(i)),
            "M" => self.per_channel(name, a, |m, i| m.ch[i].cmd as i64),
            "S" => self.per_channel(name, a, |m, i| m.ch[i].rpm.round() as i64),
            "SR" => self.per_channel(name, a, |m, i| {
                (m.ch[i].rpm / m.ch[i].mxrpm.max(1) as f64 * 1000.0).round() as i64
            }),
            "C" => self.per_channel(name, a, |m, i| m.ch[i].counter as i64),
            "FM" => self.per_channel(name, a, |m, i| m.ch[i].fm as i64),
            "BA" => self.per_channel(name, a, |m, i| m.amps_x10(i) / 2),
            "V" => {
                let all = [135, (self.cfg.battery_v * 10.0).round() as i64, 4730];
                self.three(name, a, all)
            }
            "T" => self.three(name, a, [35, 31, 32]),
            "FF" if a.is_empty() => {
                let v = self.fault_flags() as i64;
                self.reply(Reply::Values(name, Values::from_slice(&[v])));
                true
            }
            "FS" if a.is_empty() => {
                let v = self.status_flags() as i64;
                self.reply(Reply::Values(name, Values::from_slice(&[v])));
                true
            }
            "FID" if a.is_empty() => {
                let fid = self.cfg.fid.clone();
                self.reply(Reply::Text(name, &fid));
                true
            }
            "TRN" if a.is_empty() => {
                self.reply(Reply::Text(name, "MDC2230:EMULATED"));
                true
            }
            _ => false,
        }
    }

    fn set_config(&mut self, name: Name, a: &[i64]) -> bool {
        let per = |a: &[i64]| -> Option<(usize, i64)> {
            match a {
                [c, v] => Self::channel_index(*c).map(|i| (i, *v)),
                _ => None,
            }
        };
        match name.as_str() {
            "ECHOF" => match a {
                [v @ (0 | 1)] => {
                    self.echo = *v == 0;
                    true
                }
                _ => false,
            },
            "RWD" => match a {
                [v] if (0..=65000).contains(v) => {
                    self.rwd_ms = *v as u32;
                    self.last_bang_ms = self.now_ms;
                    true
                }
                _ => false,
            },
            "MMOD" => match per(a) {
                Some((i, v)) if (0..=6).contains(&v) => {
                    self.ch[i].mmod = v as i32;
                    true
                }
                _ => false,
            },
            "MXRPM" => match per(a) {
                Some((i, v)) if (10..=65000).contains(&v) => {
                    self.ch[i].mxrpm = v as u32;
                    true
                }
                _ => false,
            },
            "EPPR" => match per(a) {
                Some((i, v)) if (1..=65535).contains(&v) => {
                    self.ch[i].eppr = v as u32;
                    true
                }
                _ => false,
            },
            "MAC" | "MDEC" => match per(a) {
                Some((i, v)) if (100..=500_000).contains(&v) => {
                    if name == names::MAC {
                        self.ch[i].mac = v as u32;
                    } else {
                        self.ch[i].mdec = v as u32;
                    }
                    true
                }
                _ => false,
            },
            _ => false,
        }
    }

    fn get_config(&self, name: Name, a: &[i64]) -> Option<(Name, Values)> {
        let per = |f: &dyn Fn(&Channel) -> i64| -> Option<Values> {
            match a {
                [] => Some(Values::from_slice(&[f(&self.ch[0]), f(&self.ch[1])])),
                [c] => Self::channel_index(*c).map(|i| Values::from_slice(&[f(&self.ch[i])])),
                _ => None,
            }
        };
        let v = match name.as_str() {
            "ECHOF" if a.is_empty() => Values::from_slice(&[if self.echo { 0 } else { 1 }]),
            "RWD" if a.is_empty() => Values::from_slice(&[self.rwd_ms as i64]),
            "MMOD" => per(&|c| c.mmod as i64)?,
            "MXRPM" => per(&|c| c.mxrpm as i64)?,
            "EPPR" => per(&|c| c.eppr as i64)?,
            "MAC" => per(&|c| c.mac as i64)?,
            "MDEC" => per(&|c| c.mdec as i64)?,
            _ => return None,
        };
        Some((name, v))
    }

    fn execute_history(&mut self, q: &[u8]) {
        if let Some((n, a)) = Self::args(&q[1..]) {
            self.query(n, &a);
        }
    }

    /// How channel `i` (0-based) is driven right now (trip, e-stop and command applied).
    pub fn drive(&self, i: usize) -> Drive {
        if self.estop {
            return Drive::Coast;
        }
        if self.tripped {
            return Drive::Speed(0.0);
        }
        let c = &self.ch[i];
        Drive::Speed(c.cmd as f64 / 1000.0 * c.mxrpm as f64)
    }

    /// For an external plant: the measured motor speed (RPM) and absolute counter of channel `i`.
    pub fn set_plant(&mut self, i: usize, rpm: f64, counter: i32) {
        self.ch[i].rpm = rpm;
        self.ch[i].counter = counter;
        self.ch[i].position = counter as f64;
    }

    /// Advance time to `now_ms`: watchdog, motors (unless external), auto-repeat and script stream.
    pub fn tick(&mut self, now_ms: f64) {
        let dt = ((now_ms - self.now_ms) / 1000.0).max(0.0);
        self.now_ms = now_ms.max(self.now_ms);
        // Serial watchdog (§1.10); not enforced in MMOD 3.
        let enforced = self.ch.iter().any(|c| c.mmod != 3);
        if self.rwd_ms > 0
            && !self.tripped
            && enforced
            && self.now_ms - self.last_bang_ms > self.rwd_ms as f64
        {
            self.tripped = true;
            self.trips += 1;
            self.last_trip = Some((self.now_ms, self.last_bang_ms));
            if self.cfg.resume_after_trip == ResumeAfterTrip::None {
                self.ch[0].cmd = 0;
                self.ch[1].cmd = 0;
            }
        }
        if (0..2).any(|i| matches!(self.drive(i), Drive::Speed(v) if v != 0.0)) {
            self.last_moving_drive_ms = Some(self.now_ms);
        }
        if !self.cfg.external_plant && dt > 0.0 {
            for i in 0..2 {
                let drive = self.drive(i);
                let c = &mut self.ch[i];
                match drive {
                    Drive::Coast => c.rpm *= (-dt / self.cfg.coast_tau_s).exp(),
                    Drive::Speed(target) => {
                        let speeding_up = target.abs() > c.rpm.abs() && target * c.rpm >= 0.0;
                        let rate = if speeding_up { c.mac } else { c.mdec } as f64 / 10.0;
                        let step = rate * dt;
                        c.rpm += (target - c.rpm).clamp(-step, step);
                    }
                }
                c.position += c.rpm / 60.0 * 4.0 * c.eppr as f64 * dt;
                // Wrap like the 32-bit register.
                c.counter = (c.position.round() as i64) as i32;
                if c.position.abs() > 1e15 {
                    c.position = c.counter as f64;
                }
            }
        }
        if let Some((ms, next, idx)) = self.autorepeat
            && self.now_ms >= next
            && !self.history.is_empty()
        {
            let i = idx % self.history.len();
            let q = self.history[i].clone();
            self.execute_history(&q);
            self.autorepeat = Some((ms, next.max(self.now_ms - ms as f64) + ms as f64, i + 1));
        }
        if let Some(ms) = self.cfg.script_stream_ms
            && self.now_ms >= self.script_next_ms
        {
            self.script_next_ms = self.now_ms + ms as f64;
            self.print_script_lines();
        }
    }

    fn print_script_lines(&mut self) {
        use crate::reply::{ScriptFeedback, ScriptStatus};
        for i in 0..2 {
            let f = ScriptFeedback {
                channel: i as u8 + 1,
                motor_amps_x10: self.amps_x10(i),
                motor_command: self.ch[i].cmd as i64,
                motor_power: self.ch[i].cmd as i64,
                speed_rpm: self.ch[i].rpm.round() as i64,
                counter: self.ch[i].counter as i64,
                battery_v_x10: (self.cfg.battery_v * 10.0).round() as i64,
                battery_amps_x10: self.amps_x10(i) / 2,
                analog_in: 2000,
                temperature_c: 31,
            };
            format_reply(&Reply::Feedback(f), &mut self.out);
        }
        if self.script_loops.is_multiple_of(5) {
            let s = ScriptStatus {
                version: 28,
                fault_flags: self.fault_flags() as i64,
                status_flags: self.status_flags() as i64,
                internal_v_x10: 135,
                five_v_mv: 4730,
                mcu_temperature_c: 35,
            };
            format_reply(&Reply::Status(s), &mut self.out);
        }
        self.script_loops += 1;
    }

    /// Change the probability that a `!`/`^` command is answered `-` (fault injection).
    pub fn set_nak_rate(&mut self, p: f64) {
        self.cfg.nak_rate = p;
    }

    /// Change the probability that a reply is lost (fault injection).
    pub fn set_drop_reply_rate(&mut self, p: f64) {
        self.cfg.drop_reply_rate = p;
    }

    /// Time (ms) of the last watchdog trip and of the `!` before it.
    pub fn last_trip(&self) -> Option<(f64, f64)> {
        self.last_trip
    }

    /// The last tick (ms) at which either channel had a non-zero speed target applied.
    pub fn last_moving_drive(&self) -> Option<f64> {
        self.last_moving_drive_ms
    }

    /// Set extra fault-flag bits (as a test would see an overheat, say).
    pub fn inject_fault_flags(&mut self, bits: u8) {
        self.ff_extra = bits & !0x10;
    }

    /// Force echo on again (as after a controller reset that kept the link).
    pub fn force_echo(&mut self, on: bool) {
        self.echo = on;
    }

    /// Motor speed (RPM) of channel `i`.
    pub fn rpm(&self, i: usize) -> f64 {
        self.ch[i].rpm
    }
    /// Stored command (−1000…1000) of channel `i`.
    pub fn command(&self, i: usize) -> i32 {
        self.ch[i].cmd
    }
    /// Absolute counter of channel `i`.
    pub fn counter(&self, i: usize) -> i32 {
        self.ch[i].counter
    }
    /// True while the watchdog has tripped.
    pub fn tripped(&self) -> bool {
        self.tripped
    }
    /// True while the e-stop is active.
    pub fn estopped(&self) -> bool {
        self.estop
    }
    /// Whether echo is on.
    pub fn echo(&self) -> bool {
        self.echo
    }
    /// Current RWD (ms).
    pub fn rwd_ms(&self) -> u32 {
        self.rwd_ms
    }
    /// Time (ms) of the last tick or input.
    pub fn now_ms(&self) -> f64 {
        self.now_ms
    }
}

/// A function that corrupts a chunk of controller output in place.
pub type Corruption = Box<dyn FnMut(&mut Vec<u8>)>;

/// The emulator as an in-memory port with a virtual clock: deterministic protocol tests and
/// property tests without a pty or threads. The test owns the clock ([`Loopback::advance`]).
#[derive(Clone)]
pub struct Loopback {
    inner: std::rc::Rc<std::cell::RefCell<LoopbackInner>>,
}

struct LoopbackInner {
    model: Mdc2230,
    rx: VecDeque<u8>,
    now_ms: f64,
    corrupt: Option<Corruption>,
    connected: bool,
}

impl Loopback {
    /// A link to a controller.
    pub fn new(model: Mdc2230) -> Loopback {
        Loopback {
            inner: std::rc::Rc::new(std::cell::RefCell::new(LoopbackInner {
                model,
                rx: VecDeque::new(),
                now_ms: 0.0,
                corrupt: None,
                connected: true,
            })),
        }
    }
    /// Advance the controller's clock to `now_ms` in 1 ms ticks, collecting its output.
    pub fn advance(&self, now_ms: f64) {
        let mut i = self.inner.borrow_mut();
        while i.now_ms < now_ms {
            i.now_ms = (i.now_ms + 1.0).min(now_ms);
            let t = i.now_ms;
            i.model.tick(t);
            i.flush();
        }
    }
    /// Inspect or change the controller.
    pub fn with_model<R>(&self, f: impl FnOnce(&mut Mdc2230) -> R) -> R {
        f(&mut self.inner.borrow_mut().model)
    }
    /// Corrupt every chunk the controller writes (bit flips, drops, insertions…).
    pub fn set_corruption(&self, f: Option<Corruption>) {
        self.inner.borrow_mut().corrupt = f;
    }
    /// Write raw bytes towards the driver.
    pub fn inject(&self, bytes: &[u8]) {
        self.inner.borrow_mut().rx.extend(bytes);
    }
    /// Unplug (reads return EOF, writes fail) or plug back in.
    pub fn set_connected(&self, on: bool) {
        let mut i = self.inner.borrow_mut();
        i.connected = on;
        if !on {
            i.rx.clear();
        }
    }
}

impl LoopbackInner {
    fn flush(&mut self) {
        let mut out = self.model.take_output();
        if let Some(c) = self.corrupt.as_mut() {
            c(&mut out);
        }
        if self.connected {
            self.rx.extend(out);
        }
    }
}

impl std::io::Read for Loopback {
    fn read(&mut self, buf: &mut [u8]) -> std::io::Result<usize> {
        let mut i = self.inner.borrow_mut();
        if !i.connected {
            return Ok(0);
        }
        if i.rx.is_empty() {
            return Err(std::io::ErrorKind::TimedOut.into());
        }
        let n = buf.len().min(i.rx.len());
        for (d, s) in buf.iter_mut().zip(i.rx.drain(..n)) {
            *d = s;
        }
        Ok(n)
    }
}

impl std::io::Write for Loopback {
    fn write(&mut self, buf: &[u8]) -> std::io::Result<usize> {
        let mut i = self.inner.borrow_mut();
        if !i.connected {
            return Err(std::io::Error::from_raw_os_error(5)); // EIO, as a dead pty
        }
        let t = i.now_ms;
        i.model.receive(buf, t);
        i.flush();
        Ok(buf.len())
    }
    fn flush(&mut self) -> std::io::Result<()> {
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn send(m: &mut Mdc2230, s: &str, t: f64) -> String {
        m.receive(s.as_bytes(), t);
        String::from_utf8(m.take_output()).unwrap()
    }

    #[test]
    fn echo_ack_queries_and_config() {
        let mut m = Mdc2230::new(EmulatorConfig::default());
        assert_eq!(send(&mut m, "?a\r", 0.0), "?a\rA=20:20\r");
        assert_eq!(send(&mut m, "^ECHOF 1\r", 1.0), "^ECHOF 1\r+\r");
        assert_eq!(send(&mut m, "!G 1 500\r", 2.0), "+\r");
        assert_eq!(send(&mut m, "!G 3 500\r", 2.0), "-\r");
        assert_eq!(send(&mut m, "!G 1 5000\r", 2.0), "-\r");
        assert_eq!(send(&mut m, "!MS 1\r", 2.0), "+\r");
        assert_eq!(send(&mut m, "~RWD\r", 3.0), "RWD=1000\r");
        assert_eq!(send(&mut m, "?V 2\r", 3.0), "V=246\r");
        assert_eq!(
            send(&mut m, "?FID\r", 3.0),
            "FID=Roboteq v1.3 RCB400 03/11/2014\r"
        );
        assert_eq!(send(&mut m, "?XYZ\r", 3.0), "-\r");
        assert_eq!(send(&mut m, "# C_?C_?FF_# 10\r", 4.0), "C=0:0\rFF=0\r");
        m.tick(20.0);
        m.tick(30.0);
        assert_eq!(String::from_utf8(m.take_output()).unwrap(), "C=0:0\rFF=0\r");
        assert_eq!(send(&mut m, "\x05", 31.0), "\x06");
    }

    #[test]
    fn motors_ramp_and_counters_count() {
        let mut m = Mdc2230::new(EmulatorConfig {
            rwd_ms: 0,
            ..Default::default()
        });
        send(&mut m, "!G 1 100\r", 0.0); // 300 RPM at 2000 RPM/s: 0.15 s
        for k in 1..=1000 {
            m.tick(k as f64);
        }
        assert!((m.rpm(0) - 300.0).abs() < 1e-6);
        // 1 s: ramp 0.15 s averages 150 RPM, then 0.85 s at 300: 277.5 rev/min·s → 4.625 rev.
        let expected = (0.15 * 150.0 + 0.85 * 300.0) / 60.0 * 2000.0;
        assert!(
            (m.counter(0) as f64 - expected).abs() < 10.0,
            "{}",
            m.counter(0)
        );
        assert_eq!(m.counter(1), 0);
    }

    #[test]
    fn watchdog_trips_and_resumes_on_any_bang() {
        let mut m = Mdc2230::new(EmulatorConfig::default());
        send(&mut m, "^RWD 250\r", 0.0);
        send(&mut m, "!G 1 200\r", 0.0);
        for k in 1..=400 {
            m.tick(k as f64);
        }
        assert!(m.tripped() && m.drive(0) == Drive::Speed(0.0));
        // A non-motion `!` resumes the pre-trip speed: the hazard the driver must avoid.
        send(&mut m, "!VAR 1 0\r", 401.0);
        assert_eq!(m.drive(0), Drive::Speed(600.0));
    }

    #[test]
    fn estop_coasts_and_mg_keeps_the_command() {
        let mut m = Mdc2230::new(EmulatorConfig {
            rwd_ms: 0,
            ..Default::default()
        });
        send(&mut m, "!G 1 200\r", 0.0);
        send(&mut m, "!EX\r", 0.0);
        assert_eq!(send(&mut m, "?FF\r", 0.0), "?FF\rFF=16\r");
        assert_eq!(m.drive(0), Drive::Coast);
        send(&mut m, "!MG\r", 0.0);
        assert_eq!(m.drive(0), Drive::Speed(600.0));
    }
}
