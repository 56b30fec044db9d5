//! The driver against the emulator over a real pseudo-terminal, in real time: the harness shared by
//! `pty.rs` (the reliability tests) and `soak.rs` (R19, alone in its own process so that its RSS
//! check measures nothing but the soak).

#![allow(dead_code)]

use rowpilot_roboteq::serial::{EmulatorHost, SerialConnector};
use rowpilot_roboteq::{Driver, DriverConfig, EmulatorConfig, LinkState, Mdc2230, Status};
use std::time::{Duration, Instant};

pub struct Live {
    pub host: EmulatorHost,
    pub driver: Option<Driver<SerialConnector>>,
    pub t0: Instant,
    pub last: Option<Status>,
    _dir: tempfile::TempDir,
}

impl Live {
    pub fn new(emu: EmulatorConfig) -> Live {
        let dir = tempfile::tempdir().unwrap();
        let link = dir.path().join("roboteq");
        let host = EmulatorHost::start(Mdc2230::new(emu), Some(&link), 7).unwrap();
        let driver = Driver::new(DriverConfig::default(), SerialConnector::new(&link));
        Live {
            host,
            driver: Some(driver),
            t0: Instant::now(),
            last: None,
            _dir: dir,
        }
    }
    pub fn now(&self) -> Duration {
        self.t0.elapsed()
    }
    pub fn d(&mut self) -> &mut Driver<SerialConnector> {
        self.driver.as_mut().unwrap()
    }
    pub fn spin(&mut self) -> Status {
        let now = self.now();
        let d = self.driver.as_mut().unwrap();
        let s = d.spin(now);
        let w = d.idle_wait(now);
        if !w.is_zero() {
            std::thread::sleep(w);
        }
        self.last = Some(s);
        s
    }
    pub fn run_until(
        &mut self,
        max: Duration,
        mut pred: impl FnMut(&mut Live, &Status) -> bool,
    ) -> Option<Duration> {
        let t0 = Instant::now();
        while t0.elapsed() < max {
            let s = self.spin();
            if pred(self, &s) {
                return Some(t0.elapsed());
            }
        }
        None
    }
    pub fn drive_for(&mut self, dur: Duration, cmd: Option<[f64; 2]>) {
        let t0 = Instant::now();
        while t0.elapsed() < dur {
            if let Some(c) = cmd {
                let now = self.now();
                self.d().set_command(c[0], c[1], now);
            }
            self.spin();
        }
    }
    pub fn ready(&mut self) {
        self.run_until(Duration::from_secs(3), |_, s| s.state == LinkState::Ready)
            .expect("driver did not reach READY");
    }
    pub fn emu_ms(&self) -> f64 {
        self.host.with_model(|m| m.now_ms())
    }
    pub fn log_since(&self, t: f64) -> Vec<(f64, String)> {
        self.host.with_model(|m| {
            m.log()
                .filter(|r| r.t_ms >= t)
                .map(|r| (r.t_ms, r.line.clone()))
                .collect()
        })
    }
    pub fn bangs_since(&self, t: f64) -> Vec<(f64, String)> {
        self.log_since(t)
            .into_iter()
            .filter(|(_, l)| l.starts_with('!'))
            .collect()
    }
}

pub fn thread_cpu_s() -> f64 {
    let mut ts = libc::timespec {
        tv_sec: 0,
        tv_nsec: 0,
    };
    // SAFETY: clock_gettime writes into the timespec we own.
    unsafe { libc::clock_gettime(libc::CLOCK_THREAD_CPUTIME_ID, &mut ts) };
    ts.tv_sec as f64 + ts.tv_nsec as f64 * 1e-9
}

pub fn rss_kb() -> u64 {
    let s = std::fs::read_to_string("/proc/self/statm").unwrap_or_default();
    let pages: u64 = s
        .split_whitespace()
        .nth(1)
        .and_then(|p| p.parse().ok())
        .unwrap_or(0);
    pages * 4
}

pub fn secs_from_env(var: &str, default: f64) -> Duration {
    Duration::from_secs_f64(
        std::env::var(var)
            .ok()
            .and_then(|v| v.parse().ok())
            .unwrap_or(default),
    )
}
