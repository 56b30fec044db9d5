//! The driver: connects, initialises the controller safely, commands wheel speeds, reads
//! telemetry, and stops when anything upstream or downstream goes quiet (roboteq.md §2.3).
//!
//! It is a `step`-style state machine: the caller owns the clock and calls [`Driver::spin`] in
//! its loop (each call reads what has arrived, with the port's short timeout as the loop's
//! sleep). The port comes from a [`Connector`] (a serial port, a pty, or an in-memory pipe in
//! tests), so disconnects are handled by dropping the port and reconnecting with backoff.
//!
//! Safety rules, each tested against the emulator:
//! - the first `!` after every connect is zero speed on both channels (R2, R11, R22);
//! - init: zero, `# C`, `^ECHOF 1`, `^RWD n` (never 0), read back `~RWD` and `~ECHOF`, check
//!   `?FID`, read `~MXRPM` per channel (no hard-coded scaling), start the telemetry stream; only
//!   then READY;
//! - motion needs a fresh upstream command stamped after READY; a command older than
//!   `cmd_stale` becomes zero (R8), and while stale only zero commands are sent, never a
//!   keep-alive (R9), so the controller's watchdog still guards a dead driver (R10);
//! - telemetry silence longer than `tel_stale` → TELEMETRY_STALE and a stop demand (R13);
//! - `Ok(0)` or any I/O error other than a timeout is a disconnect (R12);
//! - e-stop: `!EX` is written at once, ahead of anything queued; `!MG` only on an explicit
//!   operator reset with the e-stop input released, followed by zero commands (R14);
//! - one request on the wire at a time, each matched to its own reply (`+`/`-` or `NAME=`), so
//!   echo, stream lines and lost replies never misattribute a reply (R3, R6, R7).

use crate::command::{Command, Expect, Name, names};
use crate::encoder::{CounterTrack, MotorScale};
use crate::flags::{FaultFlags, StatusFlags};
use crate::reply::{LineDecoder, LineError, Reply, Values, parse_line};
use std::io::{self, Read, Write};
use std::time::Duration;

/// Opens the port (again after a disconnect).
pub trait Connector {
    /// The open port.
    type Port: Read + Write;
    /// Open it; errors are retried with backoff.
    fn connect(&mut self) -> io::Result<Self::Port>;
}

/// One wheel's motor channel.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ChannelConfig {
    /// Controller channel (1 or 2).
    pub channel: u8,
    /// Units of this motor.
    pub scale: MotorScale,
}

/// Driver settings; defaults are roboteq.md §2.3's proposals.
#[derive(Clone, Debug, PartialEq)]
pub struct DriverConfig {
    /// How often wheel commands are sent (50 ms = 20 Hz).
    pub command_period: Duration,
    /// Upstream command age after which the target is zero (300 ms).
    pub cmd_stale: Duration,
    /// Controller serial watchdog (ms, 1…65000; 250).
    pub rwd_ms: u16,
    /// Telemetry stream: one history query every this many ms (`# nn`).
    pub telemetry_ms: u16,
    /// Telemetry silence after which the link is stale (≥ 3 nominal periods; 150 ms).
    pub tel_stale: Duration,
    /// Reply timeout of one request.
    pub reply_timeout: Duration,
    /// Retries of an unanswered or rejected idempotent command (2).
    pub max_retries: u8,
    /// First reconnect delay; doubles up to `backoff_max`.
    pub backoff_min: Duration,
    /// Longest reconnect delay.
    pub backoff_max: Duration,
    /// `?FID` must start with this.
    pub fid_prefix: String,
    /// Left wheel.
    pub left: ChannelConfig,
    /// Right wheel.
    pub right: ChannelConfig,
    /// Largest plausible motor speed as a multiple of MXRPM (for rejecting corrupted counters).
    pub plausible_rpm_factor: f64,
}

impl Default for DriverConfig {
    fn default() -> Self {
        DriverConfig {
            command_period: Duration::from_millis(50),
            cmd_stale: Duration::from_millis(300),
            rwd_ms: 250,
            telemetry_ms: 5,
            tel_stale: Duration::from_millis(150),
            reply_timeout: Duration::from_millis(30),
            max_retries: 2,
            backoff_min: Duration::from_millis(100),
            backoff_max: Duration::from_secs(2),
            fid_prefix: "Roboteq".into(),
            left: ChannelConfig {
                channel: 1,
                scale: MotorScale::default(),
            },
            right: ChannelConfig {
                channel: 2,
                scale: MotorScale::default(),
            },
            plausible_rpm_factor: 1.5,
        }
    }
}

/// Link state (published as a number: the discriminant).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum LinkState {
    /// No port; reconnecting with backoff.
    Disconnected = 0,
    /// Running the init sequence; no motion.
    Initialising = 1,
    /// Commanding and receiving telemetry.
    Ready = 2,
    /// Telemetry silent: stop demanded, zero commanded, re-initialising.
    TelemetryStale = 3,
    /// A fault (see [`Status::fault`]): stop demanded, zero commanded.
    Fault = 4,
}

/// Why the driver is in [`LinkState::Fault`] or why init failed.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Fault {
    /// An init step failed (its index in the sequence).
    InitFailed(u8),
    /// A configuration read back a different value (the step).
    ConfigMismatch(u8),
    /// The firmware id did not match.
    WrongFirmware,
    /// Motion commands were rejected for two command periods.
    CommandRejected,
    /// The controller reports a fault that forbids motion.
    Controller(FaultFlags),
}

/// Latest telemetry, in SI units per wheel [left, right].
#[derive(Clone, Copy, Debug, PartialEq, Default)]
pub struct Telemetry {
    /// Time of the last accepted telemetry line.
    pub stamp: Duration,
    /// Absolute encoder counters as reported.
    pub counters: [i32; 2],
    /// Accepted count increments since connect (after the plausibility gate).
    pub counts: [i64; 2],
    /// Wheel angle turned since connect (rad).
    pub wheel_angle_rad: [f64; 2],
    /// Wheel speed from `?S` (rad/s).
    pub wheel_rad_s: [f64; 2],
    /// Motor currents (A).
    pub current_a: [f64; 2],
    /// Battery voltage (V).
    pub battery_v: f64,
    /// Fault flags.
    pub fault_flags: FaultFlags,
    /// Status flags.
    pub status_flags: StatusFlags,
    /// Counter readings received since connect (both channels in one line count once).
    pub counter_readings: u64,
}

/// Counters of what the driver saw (all monotonic).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Stats {
    /// Lines framed.
    pub lines: u64,
    /// Lines dropped as malformed (framing, syntax, range).
    pub malformed: u64,
    /// Printable lines nobody consumes (another script's output).
    pub unknown: u64,
    /// Echoed command lines ignored.
    pub echoes: u64,
    /// `-` replies.
    pub naks: u64,
    /// Requests re-sent.
    pub retries: u64,
    /// Requests with no reply in time.
    pub timeouts: u64,
    /// Connections made.
    pub connects: u64,
    /// Disconnects detected.
    pub disconnects: u64,
    /// Counter readings rejected as implausible.
    pub rejected_counters: u64,
    /// Bytes written.
    pub bytes_out: u64,
    /// Bytes read.
    pub bytes_in: u64,
    /// `!` commands written with a non-zero motor target.
    pub motion_commands: u64,
    /// Delay from a command period's start to its wheel commands on the wire, in 0.5 ms bins
    /// (the last bin collects everything ≥ 31.5 ms).
    pub command_delay_hist: [u32; 64],
}

impl Stats {
    /// The `q` quantile (0–1) of the command-to-wire delay, in ms (upper bin edge).
    pub fn command_delay_quantile_ms(&self, q: f64) -> f64 {
        let total: u64 = self.command_delay_hist.iter().map(|&c| c as u64).sum();
        if total == 0 {
            return 0.0;
        }
        let want = (q * total as f64).ceil() as u64;
        let mut acc = 0u64;
        for (i, &c) in self.command_delay_hist.iter().enumerate() {
            acc += c as u64;
            if acc >= want {
                return (i + 1) as f64 * 0.5;
            }
        }
        32.0
    }
}

impl Default for Stats {
    fn default() -> Self {
        Stats {
            lines: 0,
            malformed: 0,
            unknown: 0,
            echoes: 0,
            naks: 0,
            retries: 0,
            timeouts: 0,
            connects: 0,
            disconnects: 0,
            rejected_counters: 0,
            bytes_out: 0,
            bytes_in: 0,
            motion_commands: 0,
            command_delay_hist: [0; 64],
        }
    }
}

/// The result of an ad-hoc request ([`Driver::request`]).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum RequestResult {
    /// `+`.
    Ack,
    /// `-` after the retries.
    Nak,
    /// `NAME=v…`.
    Values(Values),
    /// `NAME=text` (truncated to 64 bytes).
    Text([u8; 64], u8),
    /// No reply after the retries.
    TimedOut,
    /// The link went down first.
    Dropped,
}

impl RequestResult {
    /// The text of a `Text` result.
    pub fn text(&self) -> Option<&str> {
        match self {
            RequestResult::Text(b, n) => std::str::from_utf8(&b[..*n as usize]).ok(),
            _ => None,
        }
    }
}

/// Why [`Driver::request`] refused a command.
#[derive(Clone, Copy, Debug, PartialEq, Eq, thiserror::Error)]
pub enum RequestError {
    /// No port is open.
    #[error("the controller link is down")]
    LinkDown,
    /// 16 requests are already queued.
    #[error("request queue full")]
    QueueFull,
    /// A `?` query would displace the telemetry stream from the controller's query history.
    #[error("runtime queries would displace the telemetry stream from the query history")]
    WouldDisturbStream,
}

/// What the driver reports every spin.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Status {
    /// Link state.
    pub state: LinkState,
    /// The fault, if any.
    pub fault: Option<Fault>,
    /// The robot must stop: link not ready, telemetry stale, fault or e-stop.
    pub stop_demanded: bool,
    /// The e-stop is active in the controller (we sent `!EX`; FF 0x10 when reported).
    pub estop_active: bool,
    /// The upstream command is stale (or none arrived since READY).
    pub upstream_stale: bool,
    /// Wheel targets last commanded (rad/s) [left, right].
    pub commanded_rad_s: [f64; 2],
}

#[derive(Clone, Copy, Debug, PartialEq, Eq)]
enum Purpose {
    Init(u8),
    Motion,
    User(u32),
    EStop,
    Reset,
}

/// One request on the wire: a command, or the two wheel commands written in one write (so a
/// controller whose watchdog tripped sees both channels' new targets together: with the
/// manual's "any `!` resumes the old speed", a lone `!G 1 0` would resume channel 2's old
/// speed until `!G 2 0` arrives).
#[derive(Clone, Copy, Debug)]
struct Request {
    cmd: Command,
    pair: Option<Command>,
    purpose: Purpose,
}

impl Request {
    fn one(cmd: Command, purpose: Purpose) -> Request {
        Request {
            cmd,
            pair: None,
            purpose,
        }
    }
    fn replies(&self) -> u8 {
        match (self.cmd.expects(), self.pair) {
            (Expect::Nothing, _) => 0,
            (_, Some(_)) => 2,
            _ => 1,
        }
    }
}

#[derive(Clone, Copy, Debug)]
struct Outstanding {
    req: Request,
    sent_at: Duration,
    tries: u8,
    replies_left: u8,
    nak: bool,
}

const QUEUE: usize = 16;

/// A fixed ring of requests (no allocation in the loop).
#[derive(Clone, Copy, Debug)]
struct Queue {
    items: [Option<Request>; QUEUE],
    head: usize,
    len: usize,
}

impl Queue {
    const fn new() -> Queue {
        Queue {
            items: [None; QUEUE],
            head: 0,
            len: 0,
        }
    }
    fn push(&mut self, r: Request) -> bool {
        if self.len == QUEUE {
            return false;
        }
        self.items[(self.head + self.len) % QUEUE] = Some(r);
        self.len += 1;
        true
    }
    fn push_front(&mut self, r: Request) {
        if self.len == QUEUE {
            // Drop the newest to make room: the front request is more important.
            self.len -= 1;
        }
        self.head = (self.head + QUEUE - 1) % QUEUE;
        self.items[self.head] = Some(r);
        self.len += 1;
    }
    fn pop(&mut self) -> Option<Request> {
        if self.len == 0 {
            return None;
        }
        let r = self.items[self.head].take();
        self.head = (self.head + 1) % QUEUE;
        self.len -= 1;
        r
    }
    fn retain(&mut self, keep: impl Fn(&Request) -> bool) {
        let mut n = Queue::new();
        while let Some(r) = self.pop() {
            if keep(&r) {
                n.push(r);
            }
        }
        *self = n;
    }
    fn clear(&mut self) {
        *self = Queue::new();
    }
}

/// The init sequence (R2). Index = step number reported in [`Fault::InitFailed`].
fn init_step(i: u8, cfg: &DriverConfig) -> Option<Request> {
    let (l, r) = (cfg.left.channel, cfg.right.channel);
    let purpose = Purpose::Init(i);
    Some(Request::one(
        match i {
            0 => {
                return Some(Request {
                    cmd: Command::go(l, 0),
                    pair: Some(Command::go(r, 0)),
                    purpose,
                });
            }
            1 => Command::HistoryClear,
            2 => Command::set_config(names::ECHOF, None, 1),
            3 => Command::set_config(names::RWD, None, cfg.rwd_ms.max(1) as i32),
            4 => Command::get_config(names::RWD, None),
            5 => Command::get_config(names::ECHOF, None),
            6 => Command::query(names::FID, None),
            7 => Command::get_config(names::MXRPM, Some(l)),
            8 => Command::get_config(names::MXRPM, Some(r)),
            STREAM_CLEAR => Command::HistoryClear,
            10 => Command::query(names::C, None),
            11 => Command::query(names::S, None),
            12 => Command::query(names::A, None),
            13 => Command::query(names::V, None),
            14 => Command::query(names::FF, None),
            15 => Command::query(names::FS, None),
            16 => Command::HistoryRepeat(cfg.telemetry_ms.max(1)),
            _ => return None,
        },
        purpose,
    ))
}

/// The init step that (re)builds the telemetry history.
const STREAM_CLEAR: u8 = 9;

/// The driver (see the module docs).
pub struct Driver<C: Connector> {
    cfg: DriverConfig,
    connector: C,
    port: Option<C::Port>,
    next_connect: Duration,
    backoff: Duration,
    decoder: LineDecoder,
    state: LinkState,
    fault: Option<Fault>,
    init_next: u8,
    init_retry_at: Option<Duration>,
    motion_after: Duration,
    /// Replies owed to `!EX` written out of band, and until when to wait for them.
    oob_replies: u8,
    oob_deadline: Duration,
    queue: Queue,
    outstanding: Option<Outstanding>,
    next_command_at: Duration,
    upstream: Option<([f64; 2], Duration)>,
    estop_input: bool,
    estop_sent: bool,
    mxrpm: [u32; 2],
    firmware: ([u8; 64], u8),
    telemetry: Telemetry,
    last_telemetry: Duration,
    tracks: [CounterTrack; 2],
    stats: Stats,
    motion_failures_since: Option<Duration>,
    commanded: [f64; 2],
    period_started: Option<Duration>,
    next_ticket: u32,
    results: [(u32, Option<RequestResult>); 16],
    now: Duration,
}

impl<C: Connector> Driver<C> {
    /// A driver that will connect on the first spin.
    pub fn new(cfg: DriverConfig, connector: C) -> Driver<C> {
        Driver {
            backoff: cfg.backoff_min,
            tracks: [CounterTrack::new(0.0); 2],
            cfg,
            connector,
            port: None,
            next_connect: Duration::ZERO,
            decoder: LineDecoder::default(),
            state: LinkState::Disconnected,
            fault: None,
            init_next: 0,
            init_retry_at: None,
            motion_after: Duration::ZERO,
            oob_replies: 0,
            oob_deadline: Duration::ZERO,
            queue: Queue::new(),
            outstanding: None,
            next_command_at: Duration::ZERO,
            upstream: None,
            estop_input: false,
            estop_sent: false,
            mxrpm: [0; 2],
            firmware: ([0; 64], 0),
            telemetry: Telemetry::default(),
            last_telemetry: Duration::ZERO,
            stats: Stats::default(),
            motion_failures_since: None,
            commanded: [0.0; 2],
            period_started: None,
            next_ticket: 1,
            results: [(0, None); 16],
            now: Duration::ZERO,
        }
    }

    /// Settings.
    pub fn config(&self) -> &DriverConfig {
        &self.cfg
    }

    /// The upstream wheel-speed command (rad/s) with the time it was issued.
    pub fn set_command(&mut self, left_rad_s: f64, right_rad_s: f64, stamp: Duration) {
        if left_rad_s.is_finite() && right_rad_s.is_finite() {
            self.upstream = Some(([left_rad_s, right_rad_s], stamp));
        }
    }

    /// The e-stop input (true = pressed). Pressing writes `!EX` on the next spin, first in line.
    pub fn set_estop(&mut self, pressed: bool) {
        if pressed && !self.estop_input {
            self.estop_sent = false;
        }
        self.estop_input = pressed;
    }

    /// Explicit operator reset of the e-stop: sends `!MG` then zero commands, only if the e-stop
    /// input is released and the link is up. Returns whether it was queued.
    pub fn operator_reset(&mut self) -> bool {
        let latched = self.estop_sent || self.telemetry.fault_flags.has(FaultFlags::EMERGENCY_STOP);
        if self.estop_input || self.port.is_none() || !latched {
            return false;
        }
        self.queue.retain(|r| r.purpose != Purpose::Motion);
        self.queue.push_front(Request::one(
            Command::release_emergency_stop(),
            Purpose::Reset,
        ));
        true
    }

    /// Queue an ad-hoc command (a configuration read for `roboteq check`, say); its result is
    /// fetched with [`Driver::take_result`].
    ///
    /// Runtime queries (`?`) are refused once the telemetry stream runs: the controller stores
    /// every executed `?` in its 16-entry history and auto-sends the history, so ad-hoc queries
    /// would push the telemetry queries out and silence the stream (roboteq.md §1.12; found by
    /// test R3). Use `~` reads, or the telemetry itself.
    pub fn request(&mut self, cmd: Command) -> Result<u32, RequestError> {
        if self.port.is_none() {
            return Err(RequestError::LinkDown);
        }
        if cmd.class() == Some(crate::command::Class::Query) && self.init_next > STREAM_CLEAR {
            return Err(RequestError::WouldDisturbStream);
        }
        let t = self.next_ticket;
        if !self.queue.push(Request::one(cmd, Purpose::User(t))) {
            return Err(RequestError::QueueFull);
        }
        self.next_ticket = self.next_ticket.wrapping_add(1).max(1);
        Ok(t)
    }

    /// The result of a request, once.
    pub fn take_result(&mut self, ticket: u32) -> Option<RequestResult> {
        self.results
            .iter_mut()
            .find(|(t, r)| *t == ticket && r.is_some())
            .and_then(|(_, r)| r.take())
    }

    /// Latest telemetry.
    pub fn telemetry(&self) -> &Telemetry {
        &self.telemetry
    }

    /// Counters.
    pub fn stats(&self) -> &Stats {
        &self.stats
    }

    /// The firmware id read at init (`?FID`), if any.
    pub fn firmware(&self) -> Option<&str> {
        let (b, n) = &self.firmware;
        (*n > 0).then(|| std::str::from_utf8(&b[..*n as usize]).unwrap_or("?"))
    }

    /// MXRPM read from the controller [left, right] (0 before init).
    pub fn mxrpm(&self) -> [u32; 2] {
        self.mxrpm
    }

    /// True while telemetry is fresh.
    pub fn telemetry_fresh(&self) -> bool {
        matches!(self.state, LinkState::Ready)
            && self.now.saturating_sub(self.last_telemetry) <= self.cfg.tel_stale
    }

    /// How long the caller may sleep before the next spin: while disconnected, until the next
    /// reconnect attempt (at most 10 ms, so inputs are still seen); otherwise zero (the open
    /// port's read timeout paces the loop). Keeps a disconnected driver from busy-looping.
    pub fn idle_wait(&self, now: Duration) -> Duration {
        if self.port.is_some() {
            Duration::ZERO
        } else {
            self.next_connect
                .saturating_sub(now)
                .min(Duration::from_millis(10))
        }
    }

    /// Status now.
    pub fn status(&self) -> Status {
        let upstream_stale = match self.upstream {
            Some((_, t)) => {
                t < self.motion_after || self.now.saturating_sub(t) > self.cfg.cmd_stale
            }
            None => true,
        };
        Status {
            state: self.state,
            fault: self.fault,
            stop_demanded: self.state != LinkState::Ready || self.estop_input || self.estop_sent,
            estop_active: self.estop_sent
                || self.telemetry.fault_flags.has(FaultFlags::EMERGENCY_STOP),
            upstream_stale,
            commanded_rad_s: self.commanded,
        }
    }

    fn disconnect(&mut self, now: Duration) {
        if self.port.take().is_some() {
            self.stats.disconnects += 1;
        }
        if let Some(o) = self.outstanding.take() {
            self.finish(o.req, RequestResult::Dropped);
        }
        while let Some(r) = self.queue.pop() {
            self.finish(r, RequestResult::Dropped);
        }
        self.state = LinkState::Disconnected;
        self.oob_replies = 0;
        self.decoder.clear();
        self.next_connect = now + self.backoff;
        self.backoff = (self.backoff * 2).min(self.cfg.backoff_max);
        self.commanded = [0.0; 2];
    }

    fn start_init(&mut self, now: Duration) {
        self.state = LinkState::Initialising;
        self.init_next = 0;
        self.init_retry_at = None;
        self.queue.retain(|r| matches!(r.purpose, Purpose::User(_)));
        self.enqueue_init(now);
    }

    fn enqueue_init(&mut self, _now: Duration) {
        if let Some(req) = init_step(self.init_next, &self.cfg) {
            self.queue.push_front(req);
        }
    }

    fn init_failed(&mut self, fault: Fault, now: Duration) {
        self.fault = Some(fault);
        self.state = LinkState::Fault;
        self.init_retry_at = Some(now + self.backoff);
        self.backoff = (self.backoff * 2).min(self.cfg.backoff_max);
    }

    fn finish(&mut self, req: Request, result: RequestResult) {
        if let Purpose::User(t) = req.purpose {
            let slot = (t as usize) % self.results.len();
            self.results[slot] = (t, Some(result));
        }
    }

    fn init_step_done(&mut self, step: u8, result: RequestResult, now: Duration) {
        let ok = match (step, result) {
            (0..=3, RequestResult::Ack) => Ok(()),
            (4, RequestResult::Values(v)) if v.as_slice() == [self.cfg.rwd_ms.max(1) as i64] => {
                Ok(())
            }
            (5, RequestResult::Values(v)) if v.as_slice() == [1] => Ok(()),
            (4 | 5, RequestResult::Values(_)) => Err(Fault::ConfigMismatch(step)),
            (6, r @ RequestResult::Text(b, n)) => {
                self.firmware = (b, n);
                if r.text()
                    .is_some_and(|t| t.starts_with(&self.cfg.fid_prefix))
                {
                    Ok(())
                } else {
                    Err(Fault::WrongFirmware)
                }
            }
            (7 | 8, RequestResult::Values(v)) => match v.as_slice() {
                [m] if (10..=65000).contains(m) => {
                    self.mxrpm[(step - 7) as usize] = *m as u32;
                    Ok(())
                }
                _ => Err(Fault::ConfigMismatch(step)),
            },
            (10..=15, RequestResult::Values(_)) => Ok(()),
            _ => Err(Fault::InitFailed(step)),
        };
        match ok {
            Ok(()) => {
                self.init_next = step + 1;
                self.advance_init(now);
            }
            Err(f) => self.init_failed(f, now),
        }
    }

    /// Steps without a reply (`# C`, `# nn`) complete when written.
    fn advance_init(&mut self, now: Duration) {
        match init_step(self.init_next, &self.cfg) {
            Some(_) => self.enqueue_init(now),
            None => {
                self.state = LinkState::Ready;
                self.fault = None;
                self.motion_after = now;
                self.last_telemetry = now;
                self.backoff = self.cfg.backoff_min;
                self.next_command_at = now;
                for i in 0..2 {
                    self.tracks[i].max_rpm = self.mxrpm[i] as f64 * self.cfg.plausible_rpm_factor;
                }
            }
        }
    }

    fn write_line(&mut self, cmd: &Command, now: Duration) -> bool {
        self.write_request(&Request::one(*cmd, Purpose::EStop), now)
    }

    /// Write a request's line(s) in one write.
    fn write_request(&mut self, req: &Request, now: Duration) -> bool {
        let Some(port) = self.port.as_mut() else {
            return false;
        };
        let mut buf = [0u8; 2 * crate::command::MAX_COMMAND_LEN];
        let a = req.cmd.encode();
        let mut n = a.as_bytes().len();
        buf[..n].copy_from_slice(a.as_bytes());
        if let Some(p) = req.pair {
            let b = p.encode();
            buf[n..n + b.as_bytes().len()].copy_from_slice(b.as_bytes());
            n += b.as_bytes().len();
        }
        match port.write_all(&buf[..n]).and_then(|_| port.flush()) {
            Ok(()) => {
                self.stats.bytes_out += n as u64;
                for c in std::iter::once(&req.cmd).chain(req.pair.as_ref()) {
                    if c.is_motion() {
                        self.stats.motion_commands += 1;
                    }
                }
                true
            }
            Err(e) if e.kind() == io::ErrorKind::Interrupted => false,
            Err(_) => {
                self.disconnect(now);
                false
            }
        }
    }

    fn send_next(&mut self, now: Duration) {
        // The out-of-band `!EX`'s reply comes next: wait for it so it is not taken for the
        // next request's.
        if self.oob_replies > 0 && now < self.oob_deadline {
            return;
        }
        self.oob_replies = 0;
        while self.outstanding.is_none() {
            let Some(req) = self.queue.pop() else { return };
            if !self.write_request(&req, now) {
                self.finish(req, RequestResult::Dropped);
                return;
            }
            if req.purpose == Purpose::Motion
                && let Some(t) = self.period_started.take()
            {
                let bin = (now.saturating_sub(t).as_secs_f64() * 2000.0) as usize;
                self.stats.command_delay_hist[bin.min(63)] += 1;
            }
            if req.replies() == 0 {
                if let Purpose::Init(step) = req.purpose {
                    self.init_next = step + 1;
                    self.advance_init(now);
                }
                continue;
            }
            self.outstanding = Some(Outstanding {
                req,
                sent_at: now,
                tries: 1,
                replies_left: req.replies(),
                nak: false,
            });
        }
    }

    fn resolve(&mut self, result: RequestResult, now: Duration) {
        let Some(o) = self.outstanding.take() else {
            return;
        };
        let retry = matches!(result, RequestResult::Nak | RequestResult::TimedOut)
            && o.tries <= self.cfg.max_retries
            && o.req.purpose != Purpose::EStop;
        if retry {
            self.stats.retries += 1;
            if self.write_request(&o.req, now) {
                self.outstanding = Some(Outstanding {
                    req: o.req,
                    sent_at: now,
                    tries: o.tries + 1,
                    replies_left: o.req.replies(),
                    nak: false,
                });
            }
            return;
        }
        match o.req.purpose {
            Purpose::Init(step) => self.init_step_done(step, result, now),
            Purpose::Motion => {
                if result == RequestResult::Ack {
                    self.motion_failures_since = None;
                    if self.fault == Some(Fault::CommandRejected) {
                        self.fault = None;
                        self.state = LinkState::Ready;
                    }
                } else {
                    let since = *self.motion_failures_since.get_or_insert(now);
                    if now.saturating_sub(since) >= self.cfg.command_period
                        && self.state == LinkState::Ready
                    {
                        self.fault = Some(Fault::CommandRejected);
                        self.state = LinkState::Fault;
                    }
                }
            }
            Purpose::User(_) => self.finish(o.req, result),
            Purpose::EStop => {}
            Purpose::Reset => {
                if result == RequestResult::Ack {
                    self.estop_sent = false;
                    self.telemetry.fault_flags.0 &= !FaultFlags::EMERGENCY_STOP;
                    // Motion again only on a command issued after the reset.
                    self.motion_after = now;
                    // Zero commands right after `!MG`, in case the controller kept the old one.
                    self.queue_zero_first();
                }
            }
        }
    }

    fn queue_zero_first(&mut self) {
        let (l, r) = (self.cfg.left.channel, self.cfg.right.channel);
        self.queue.push_front(Request {
            cmd: Command::go(l, 0),
            pair: Some(Command::go(r, 0)),
            purpose: Purpose::Motion,
        });
    }

    fn on_line(&mut self, line: Result<&[u8], LineError>, now: Duration) {
        self.stats.lines += 1;
        let reply = match line.and_then(parse_line) {
            Ok(r) => r,
            Err(_) => {
                self.stats.malformed += 1;
                return;
            }
        };
        let expects = self.outstanding.map(|o| o.req.cmd.expects());
        match reply {
            Reply::Echo(_) => self.stats.echoes += 1,
            Reply::Ack | Reply::Nak => {
                if reply == Reply::Nak {
                    self.stats.naks += 1;
                }
                if expects == Some(Expect::Ack) {
                    // A pair is resolved when both of its replies are in.
                    let mut done = None;
                    if let Some(o) = self.outstanding.as_mut() {
                        o.nak |= reply == Reply::Nak;
                        o.replies_left = o.replies_left.saturating_sub(1);
                        if o.replies_left == 0 {
                            done = Some(if o.nak {
                                RequestResult::Nak
                            } else {
                                RequestResult::Ack
                            });
                        }
                    }
                    if let Some(r) = done {
                        self.resolve(r, now);
                    }
                } else if self.oob_replies > 0 {
                    self.oob_replies -= 1;
                } else {
                    self.stats.unknown += 1;
                }
            }
            Reply::Values(name, v) => {
                if expects == Some(Expect::Value(name)) {
                    // A reply to our own query is also fresh telemetry.
                    self.telemetry_values(name, v, now);
                    self.resolve(RequestResult::Values(v), now);
                } else if !self.telemetry_values(name, v, now) {
                    self.stats.unknown += 1;
                }
            }
            Reply::Text(name, t) => {
                if expects == Some(Expect::Value(name)) {
                    let mut b = [0u8; 64];
                    let n = t.len().min(64);
                    b[..n].copy_from_slice(&t.as_bytes()[..n]);
                    self.resolve(RequestResult::Text(b, n as u8), now);
                } else {
                    self.stats.unknown += 1;
                }
            }
            Reply::Feedback(f) => {
                let i = self.wheel_of(f.channel);
                match (i, i32::try_from(f.counter)) {
                    (Some(i), Ok(c)) => {
                        self.counter_reading(i, c, now);
                        let s = self.scale(i);
                        self.telemetry.wheel_rad_s[i] = s.rad_s_from_rpm(f.speed_rpm as f64);
                        self.telemetry.current_a[i] = f.motor_amps_x10 as f64 / 10.0;
                        self.telemetry.battery_v = f.battery_v_x10 as f64 / 10.0;
                        self.fresh(now);
                    }
                    _ => self.stats.malformed += 1,
                }
            }
            Reply::Status(s) => match (u8::try_from(s.fault_flags), u8::try_from(s.status_flags)) {
                (Ok(ff), Ok(fs)) => {
                    self.telemetry.fault_flags = FaultFlags(ff);
                    self.telemetry.status_flags = StatusFlags(fs);
                    self.fresh(now);
                }
                _ => self.stats.malformed += 1,
            },
            Reply::Hld | Reply::Unknown(_) => self.stats.unknown += 1,
        }
    }

    fn wheel_of(&self, channel: u8) -> Option<usize> {
        if channel == self.cfg.left.channel {
            Some(0)
        } else if channel == self.cfg.right.channel {
            Some(1)
        } else {
            None
        }
    }

    fn scale(&self, i: usize) -> MotorScale {
        if i == 0 {
            self.cfg.left.scale
        } else {
            self.cfg.right.scale
        }
    }

    fn fresh(&mut self, now: Duration) {
        self.telemetry.stamp = now;
        self.last_telemetry = now;
        if self.state == LinkState::TelemetryStale {
            self.state = LinkState::Ready;
        }
    }

    fn counter_reading(&mut self, i: usize, c: i32, now: Duration) {
        let s = self.scale(i);
        self.telemetry.counters[i] = c;
        match self.tracks[i].update(c, now.as_secs_f64(), &s) {
            Some(d) => {
                self.telemetry.counts[i] += d as i64;
                self.telemetry.wheel_angle_rad[i] += d as f64 * s.rad_per_count();
            }
            None => self.stats.rejected_counters += 1,
        }
    }

    /// Apply a `NAME=` telemetry line; false if the name is not telemetry. Values out of range
    /// (wrong field count, channel values outside the registers' ranges) are counted as
    /// malformed and dropped whole.
    fn telemetry_values(&mut self, name: Name, v: Values, now: Duration) -> bool {
        let two = |v: &Values| -> Option<[i64; 2]> {
            match v.as_slice() {
                [a, b] => Some([*a, *b]),
                _ => None,
            }
        };
        // Two-channel replies are in controller channel order (1, 2).
        let order = |this: &Self, pair: [i64; 2]| -> [i64; 2] {
            if this.cfg.left.channel == 1 {
                pair
            } else {
                [pair[1], pair[0]]
            }
        };
        let ok = match name.as_str() {
            "C" => match two(&v).filter(|p| p.iter().all(|x| i32::try_from(*x).is_ok())) {
                Some(p) => {
                    let p = order(self, p);
                    self.telemetry.counter_readings += 1;
                    self.counter_reading(0, p[0] as i32, now);
                    self.counter_reading(1, p[1] as i32, now);
                    true
                }
                None => false,
            },
            "S" => match two(&v).filter(|p| p.iter().all(|x| x.abs() <= 65535)) {
                Some(p) => {
                    let p = order(self, p);
                    for (i, x) in p.iter().enumerate() {
                        self.telemetry.wheel_rad_s[i] = self.scale(i).rad_s_from_rpm(*x as f64);
                    }
                    true
                }
                None => false,
            },
            "A" => match two(&v).filter(|p| p.iter().all(|x| x.abs() <= 10_000)) {
                Some(p) => {
                    let p = order(self, p);
                    self.telemetry.current_a = [p[0] as f64 / 10.0, p[1] as f64 / 10.0];
                    true
                }
                None => false,
            },
            "V" => match v.as_slice() {
                [_, bat, _] if (0..=1000).contains(bat) => {
                    self.telemetry.battery_v = *bat as f64 / 10.0;
                    true
                }
                _ => false,
            },
            "FF" => match v.as_slice() {
                [f] if (0..=255).contains(f) => {
                    self.telemetry.fault_flags = FaultFlags(*f as u8);
                    true
                }
                _ => false,
            },
            "FS" => match v.as_slice() {
                [f] if (0..=255).contains(f) => {
                    self.telemetry.status_flags = StatusFlags(*f as u8);
                    true
                }
                _ => false,
            },
            _ => return false,
        };
        if ok {
            self.fresh(now);
        } else {
            self.stats.malformed += 1;
        }
        true
    }

    fn read_available(&mut self, now: Duration) {
        let mut buf = [0u8; 512];
        for _ in 0..8 {
            let Some(port) = self.port.as_mut() else {
                return;
            };
            match port.read(&mut buf) {
                Ok(0) => {
                    self.disconnect(now);
                    return;
                }
                Ok(n) => {
                    self.stats.bytes_in += n as u64;
                    let mut decoder = std::mem::take(&mut self.decoder);
                    decoder.feed(&buf[..n], |line| self.on_line(line, now));
                    self.decoder = decoder;
                    if n < buf.len() {
                        return;
                    }
                }
                Err(e)
                    if matches!(
                        e.kind(),
                        io::ErrorKind::TimedOut
                            | io::ErrorKind::WouldBlock
                            | io::ErrorKind::Interrupted
                    ) =>
                {
                    return;
                }
                Err(_) => {
                    self.disconnect(now);
                    return;
                }
            }
        }
    }

    fn wheel_targets(&self) -> [f64; 2] {
        let st = self.status();
        let may_move = self.state == LinkState::Ready
            && self.fault.is_none()
            && !self.estop_input
            && !self.estop_sent
            && !st.upstream_stale
            && !self.telemetry.fault_flags.blocks_motion();
        match (may_move, self.upstream) {
            (true, Some((w, _))) => w,
            _ => [0.0; 2],
        }
    }

    /// One step of the driver at time `now` (monotonic). Reads what has arrived, runs the state
    /// machine and writes what is due.
    pub fn spin(&mut self, now: Duration) -> Status {
        self.now = now;
        if self.port.is_none() {
            if now >= self.next_connect {
                match self.connector.connect() {
                    Ok(p) => {
                        self.port = Some(p);
                        self.stats.connects += 1;
                        self.decoder.clear();
                        self.telemetry = Telemetry::default();
                        self.tracks = [CounterTrack::new(0.0); 2];
                        self.outstanding = None;
                        self.queue.clear();
                        self.fault = None;
                        // A reconnect re-issues the e-stop if its input is still pressed.
                        self.estop_sent = false;
                        self.start_init(now);
                    }
                    Err(_) => {
                        self.next_connect = now + self.backoff;
                        self.backoff = (self.backoff * 2).min(self.cfg.backoff_max);
                        return self.status();
                    }
                }
            } else {
                return self.status();
            }
        }
        self.read_available(now);
        if self.port.is_none() {
            return self.status();
        }
        // E-stop first, ahead of anything outstanding: written at once (R14).
        if self.estop_input && !self.estop_sent {
            let ex = Command::emergency_stop();
            if self.write_line(&ex, now) {
                self.estop_sent = true;
                self.oob_replies += 1;
                self.oob_deadline = now + self.cfg.reply_timeout;
                self.queue.retain(|r| r.purpose != Purpose::Motion);
                self.queue_zero_first();
            }
        }
        // Reply timeout.
        if let Some(o) = self.outstanding
            && now.saturating_sub(o.sent_at) > self.cfg.reply_timeout
        {
            self.stats.timeouts += 1;
            self.resolve(RequestResult::TimedOut, now);
        }
        // Init retry after a failure.
        if let Some(t) = self.init_retry_at
            && now >= t
            && matches!(
                self.fault,
                Some(Fault::InitFailed(_) | Fault::ConfigMismatch(_) | Fault::WrongFirmware)
            )
        {
            self.start_init(now);
        }
        // Telemetry silence.
        if self.state == LinkState::Ready
            && now.saturating_sub(self.last_telemetry) > self.cfg.tel_stale
        {
            self.state = LinkState::TelemetryStale;
            self.init_retry_at = Some(now + 4 * self.cfg.tel_stale);
        }
        if self.state == LinkState::TelemetryStale && self.init_retry_at.is_some_and(|t| now >= t) {
            // The controller may have been reset (stream gone, echo back on): start over.
            self.start_init(now);
        }
        // Controller faults.
        let ff = self.telemetry.fault_flags;
        if matches!(self.state, LinkState::Ready) && ff.blocks_motion() && !self.estop_sent {
            self.fault = Some(Fault::Controller(ff));
            self.state = LinkState::Fault;
        } else if self
            .fault
            .is_some_and(|f| matches!(f, Fault::Controller(_)))
            && !ff.blocks_motion()
        {
            self.fault = None;
            self.state = LinkState::Ready;
        }
        // Periodic wheel commands (zero unless everything is fine), once READY or faulted.
        let commanding = matches!(
            self.state,
            LinkState::Ready | LinkState::TelemetryStale | LinkState::Fault
        ) && self.init_next > 0;
        if commanding && now >= self.next_command_at {
            self.next_command_at = now + self.cfg.command_period;
            self.period_started = Some(now);
            let w = self.wheel_targets();
            self.commanded = w;
            let (lc, rc) = (self.cfg.left, self.cfg.right);
            let lv = lc.scale.go_value(w[0], self.mxrpm[0].max(10));
            let rv = rc.scale.go_value(w[1], self.mxrpm[1].max(10));
            // Latest wins: drop motion commands still queued from the previous period.
            self.queue.retain(|r| r.purpose != Purpose::Motion);
            self.queue.push(Request {
                cmd: Command::go(lc.channel, lv),
                pair: Some(Command::go(rc.channel, rv)),
                purpose: Purpose::Motion,
            });
        }
        self.send_next(now);
        self.status()
    }
}

/// A connector over an existing port value, handed out once (tests, one-shot tools).
pub struct Once<P>(pub Option<P>);

impl<P: Read + Write> Connector for Once<P> {
    type Port = P;
    fn connect(&mut self) -> io::Result<P> {
        self.0
            .take()
            .ok_or_else(|| io::Error::new(io::ErrorKind::NotConnected, "port already used"))
    }
}
