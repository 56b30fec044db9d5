//! A driver wired to the emulator through the in-memory loopback, on a virtual clock.
#![allow(dead_code)]

use rowpilot_roboteq::emulator::Loopback;
use rowpilot_roboteq::{Connector, Driver, DriverConfig, EmulatorConfig, Mdc2230, Status};
use std::io;
use std::time::Duration;

pub struct LoopConnector(pub Loopback, pub bool);

impl Connector for LoopConnector {
    type Port = Loopback;
    fn connect(&mut self) -> io::Result<Loopback> {
        if self.1 {
            Ok(self.0.clone())
        } else {
            Err(io::ErrorKind::NotFound.into())
        }
    }
}

pub struct Rig {
    pub link: Loopback,
    pub driver: Driver<LoopConnector>,
    pub t_ms: f64,
    pub last: Option<Status>,
}

pub fn ms(t: f64) -> Duration {
    Duration::from_secs_f64(t / 1000.0)
}

impl Rig {
    pub fn new(emu: EmulatorConfig) -> Rig {
        Rig::with(emu, DriverConfig::default())
    }
    pub fn with(emu: EmulatorConfig, cfg: DriverConfig) -> Rig {
        let link = Loopback::new(Mdc2230::new(emu));
        let driver = Driver::new(cfg, LoopConnector(link.clone(), true));
        Rig {
            link,
            driver,
            t_ms: 0.0,
            last: None,
        }
    }
    /// One driver spin after `dt_ms` of virtual time.
    pub fn step(&mut self, dt_ms: f64) -> Status {
        self.t_ms += dt_ms;
        self.link.advance(self.t_ms);
        let s = self.driver.spin(ms(self.t_ms));
        self.last = Some(s);
        s
    }
    /// Spin every ms until `pred` holds or `max_ms` pass; returns the time it took.
    pub fn run_until(
        &mut self,
        max_ms: f64,
        mut pred: impl FnMut(&mut Rig, &Status) -> bool,
    ) -> Option<f64> {
        let t0 = self.t_ms;
        while self.t_ms - t0 < max_ms {
            let s = self.step(1.0);
            if pred(self, &s) {
                return Some(self.t_ms - t0);
            }
        }
        None
    }
    /// Spin for `dur_ms`, feeding the upstream command every 50 ms if `cmd` is given.
    pub fn drive_for(&mut self, dur_ms: f64, cmd: Option<[f64; 2]>) {
        let t0 = self.t_ms;
        let mut next = self.t_ms;
        while self.t_ms - t0 < dur_ms {
            if let Some(c) = cmd
                && self.t_ms >= next
            {
                self.driver.set_command(c[0], c[1], ms(self.t_ms));
                next += 50.0;
            }
            self.step(1.0);
        }
    }
    pub fn ready(&mut self) -> f64 {
        self.run_until(2000.0, |_, s| s.state == rowpilot_roboteq::LinkState::Ready)
            .expect("driver did not reach READY")
    }
    /// Every line the emulator received: (t_ms, line).
    pub fn log(&self) -> Vec<(f64, String)> {
        self.link
            .with_model(|m| m.log().map(|r| (r.t_ms, r.line.clone())).collect())
    }
    pub fn bangs_since(&self, t_ms: f64) -> Vec<(f64, String)> {
        self.log()
            .into_iter()
            .filter(|(t, l)| *t >= t_ms && l.starts_with('!'))
            .collect()
    }
}

/// True for a `!` line that cannot move the motors: zero speed, motor stop, e-stop.
pub fn is_stop_command(line: &str) -> bool {
    let p: Vec<&str> = line.split_whitespace().collect();
    matches!(
        p.as_slice(),
        ["!G", _, "0"] | ["!S", _, "0"] | ["!MS", _] | ["!EX"]
    )
}

/// The value of a `!G ch v` line.
pub fn go_value(line: &str) -> Option<(u8, i32)> {
    let p: Vec<&str> = line.split_whitespace().collect();
    match p.as_slice() {
        ["!G", c, v] => Some((c.parse().ok()?, v.parse().ok()?)),
        _ => None,
    }
}
