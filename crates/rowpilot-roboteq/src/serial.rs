//! The wire: the serial-port transport of the driver, and the pseudo-terminal host that puts the
//! emulator behind a real tty with the faults of a real cable (roboteq.md §1.2, §1.18).
//!
//! Both ends of the pty are raw (a cooked pty echoes and turns CR into CRLF). Creating a pty
//! pair is not thread-safe in `serialport`, so every pair in this process is made under one
//! lock. A hang-up closes the master, which the driver sees as the USB-unplug signature (EOF or
//! EIO); the emulator then reappears on a *new* pty behind the same symlink, as udev would.

use crate::driver::Connector;
use crate::emulator::Mdc2230;
use serialport::{SerialPort, TTYPort};
use std::collections::VecDeque;
use std::io::{self, Read, Write};
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::{Arc, Mutex, MutexGuard};
use std::thread::JoinHandle;
use std::time::{Duration, Instant};

/// 115200 8N1 carries 11 520 bytes/s (§1.2).
pub const BYTES_PER_S: f64 = 11_520.0;

/// Open a controller port: 115200 8N1, no flow control, raw, with a short read timeout (the
/// driver loop's sleep).
pub fn open_port(path: &Path, read_timeout: Duration) -> io::Result<TTYPort> {
    let p = serialport::new(path.to_string_lossy(), 115_200)
        .data_bits(serialport::DataBits::Eight)
        .parity(serialport::Parity::None)
        .stop_bits(serialport::StopBits::One)
        .flow_control(serialport::FlowControl::None)
        .timeout(read_timeout)
        .open_native()
        .map_err(|e| io::Error::other(format!("{}: {e}", path.display())))?;
    Ok(p)
}

/// Connects to a port path (a device, a udev symlink, or the emulator's link).
#[derive(Clone, Debug)]
pub struct SerialConnector {
    /// The port path.
    pub path: PathBuf,
    /// Read timeout of the open port.
    pub read_timeout: Duration,
}

impl SerialConnector {
    /// A connector with a 2 ms read timeout.
    pub fn new(path: impl Into<PathBuf>) -> SerialConnector {
        SerialConnector {
            path: path.into(),
            read_timeout: Duration::from_millis(2),
        }
    }
}

impl Connector for SerialConnector {
    type Port = TTYPort;
    fn connect(&mut self) -> io::Result<TTYPort> {
        open_port(&self.path, self.read_timeout)
    }
}

static PAIR_LOCK: Mutex<()> = Mutex::new(());

/// Create a pty pair under the process-wide lock; returns the master and the slave's path
/// (the slave handle is closed so that the driver can open it exclusively).
pub fn pty_pair() -> io::Result<(TTYPort, PathBuf)> {
    let _guard = PAIR_LOCK.lock().unwrap_or_else(|e| e.into_inner());
    let (mut master, slave) = TTYPort::pair().map_err(|e| io::Error::other(e.to_string()))?;
    let name = slave
        .name()
        .ok_or_else(|| io::Error::other("pty slave without a name"))?;
    drop(slave);
    master
        .set_timeout(Duration::from_millis(1))
        .map_err(|e| io::Error::other(e.to_string()))?;
    Ok((master, PathBuf::from(name)))
}

/// Faults the host injects on the wire (seeded, deterministic per seed and timing).
#[derive(Clone, Debug, Default)]
pub struct Faults {
    /// Stop all output and ignore all input, keeping the fd open (a pulled cable).
    pub stall: bool,
    /// Probability per output byte of one flipped bit.
    pub bit_flip: f64,
    /// Probability per output byte of being dropped.
    pub drop_byte: f64,
    /// Probability per output byte of a random byte inserted before it.
    pub insert_byte: f64,
    /// Extra latency of every output byte (ms).
    pub latency_ms: f64,
    /// Pace output at 115200 baud (off: as fast as the pty takes it).
    pub throttle: bool,
}

struct Shared {
    model: Mdc2230,
    faults: Faults,
    hangup: Option<Instant>,
    inject: Vec<u8>,
    path: PathBuf,
    bytes_in: u64,
    bytes_out: u64,
    max_backlog: usize,
}

/// The emulator on a pseudo-terminal, run by a thread at 1 kHz.
pub struct EmulatorHost {
    shared: Arc<Mutex<Shared>>,
    stop: Arc<AtomicBool>,
    thread: Option<JoinHandle<()>>,
    link: Option<PathBuf>,
}

fn point_link(link: &Path, target: &Path) -> io::Result<()> {
    let tmp = link.with_extension("tmp-link");
    let _ = std::fs::remove_file(&tmp);
    std::os::unix::fs::symlink(target, &tmp)?;
    std::fs::rename(&tmp, link)
}

impl EmulatorHost {
    /// Start the emulator on a new pty; with `link`, a symlink there points at the slave.
    pub fn start(model: Mdc2230, link: Option<&Path>, seed: u64) -> io::Result<EmulatorHost> {
        let (master, path) = pty_pair()?;
        if let Some(l) = link {
            point_link(l, &path)?;
        }
        let shared = Arc::new(Mutex::new(Shared {
            model,
            faults: Faults::default(),
            hangup: None,
            inject: Vec::new(),
            path,
            bytes_in: 0,
            bytes_out: 0,
            max_backlog: 0,
        }));
        let stop = Arc::new(AtomicBool::new(false));
        let (s2, stop2, link2) = (shared.clone(), stop.clone(), link.map(Path::to_path_buf));
        let thread = std::thread::Builder::new()
            .name("mdc2230-emulator".into())
            .spawn(move || host_loop(master, s2, stop2, link2, seed))?;
        Ok(EmulatorHost {
            shared,
            stop,
            thread: Some(thread),
            link: link.map(Path::to_path_buf),
        })
    }

    fn lock(&self) -> MutexGuard<'_, Shared> {
        self.shared.lock().unwrap_or_else(|e| e.into_inner())
    }

    /// The path a driver opens: the link if one was given, else the current slave.
    pub fn path(&self) -> PathBuf {
        self.link
            .clone()
            .unwrap_or_else(|| self.lock().path.clone())
    }

    /// The current slave device.
    pub fn device(&self) -> PathBuf {
        self.lock().path.clone()
    }

    /// Inspect or change the emulated controller.
    pub fn with_model<R>(&self, f: impl FnOnce(&mut Mdc2230) -> R) -> R {
        f(&mut self.lock().model)
    }

    /// Set the wire faults.
    pub fn set_faults(&self, faults: Faults) {
        self.lock().faults = faults;
    }

    /// Write raw bytes to the driver (a foreign script line, an overlong line, a banner).
    pub fn inject(&self, bytes: &[u8]) {
        self.lock().inject.extend_from_slice(bytes);
    }

    /// Unplug: close the master and remove the link now; reappear on a new pty (and point the
    /// link at it) after `after`.
    pub fn hang_up(&self, after: Duration) {
        self.lock().hangup = Some(Instant::now() + after);
    }

    /// Bytes received and sent, and the largest output backlog seen (bytes).
    pub fn counters(&self) -> (u64, u64, usize) {
        let s = self.lock();
        (s.bytes_in, s.bytes_out, s.max_backlog)
    }
}

impl Drop for EmulatorHost {
    fn drop(&mut self) {
        self.stop.store(true, Ordering::Relaxed);
        if let Some(t) = self.thread.take() {
            let _ = t.join();
        }
        if let Some(l) = &self.link {
            let _ = std::fs::remove_file(l);
        }
    }
}

struct Rng(u64);
impl Rng {
    fn next(&mut self) -> f64 {
        self.0 ^= self.0 >> 12;
        self.0 ^= self.0 << 25;
        self.0 ^= self.0 >> 27;
        (self.0.wrapping_mul(0x2545_F491_4F6C_DD1D) >> 11) as f64 / (1u64 << 53) as f64
    }
}

fn host_loop(
    master: TTYPort,
    shared: Arc<Mutex<Shared>>,
    stop: Arc<AtomicBool>,
    link: Option<PathBuf>,
    seed: u64,
) {
    let t0 = Instant::now();
    let mut master = Some(master);
    let mut rng = Rng(seed.wrapping_mul(0x9E37_79B9_7F4A_7C15) | 1);
    let mut backlog: VecDeque<(f64, u8)> = VecDeque::new();
    let mut budget = 0.0f64;
    let mut last_ms = 0.0f64;
    let mut buf = [0u8; 1024];
    while !stop.load(Ordering::Relaxed) {
        let now_ms = t0.elapsed().as_secs_f64() * 1000.0;
        // Hang-up and reappearance.
        let hang = shared.lock().unwrap_or_else(|e| e.into_inner()).hangup;
        match hang {
            Some(at) if Instant::now() < at => {
                if master.take().is_some() {
                    backlog.clear();
                    // The device is gone, and so is its link (as udev removes a by-id link). Left in
                    // place it would point at the closed pty, whose number the kernel gives to the
                    // next pty opened: the driver would reconnect to a stranger.
                    if let Some(l) = &link {
                        let _ = std::fs::remove_file(l);
                    }
                }
                shared
                    .lock()
                    .unwrap_or_else(|e| e.into_inner())
                    .model
                    .tick(now_ms);
                std::thread::sleep(Duration::from_millis(1));
                continue;
            }
            Some(_) => {
                if let Ok((m, path)) = pty_pair() {
                    if let Some(l) = &link {
                        let _ = point_link(l, &path);
                    }
                    let mut s = shared.lock().unwrap_or_else(|e| e.into_inner());
                    s.path = path;
                    s.hangup = None;
                    master = Some(m);
                }
            }
            None => {}
        }
        let Some(port) = master.as_mut() else {
            std::thread::sleep(Duration::from_millis(1));
            continue;
        };
        // Input (the port's 1 ms timeout paces the loop).
        let n = match port.read(&mut buf) {
            Ok(n) => n,
            Err(e) if e.kind() == io::ErrorKind::TimedOut => 0,
            Err(_) => {
                // No slave open (EIO): nobody is connected; do not spin.
                std::thread::sleep(Duration::from_millis(1));
                0
            }
        };
        let now_ms = t0.elapsed().as_secs_f64() * 1000.0;
        let (faults, out) = {
            let mut s = shared.lock().unwrap_or_else(|e| e.into_inner());
            if !s.faults.stall && n > 0 {
                s.bytes_in += n as u64;
                s.model.receive(&buf[..n], now_ms);
            }
            s.model.tick(now_ms);
            let mut out = s.model.take_output();
            out.append(&mut s.inject);
            (s.faults.clone(), out)
        };
        if faults.stall {
            backlog.clear();
            continue;
        }
        for b in out {
            if faults.insert_byte > 0.0 && rng.next() < faults.insert_byte {
                backlog.push_back((now_ms + faults.latency_ms, (rng.next() * 256.0) as u8));
            }
            if faults.drop_byte > 0.0 && rng.next() < faults.drop_byte {
                continue;
            }
            let b = if faults.bit_flip > 0.0 && rng.next() < faults.bit_flip {
                b ^ (1 << ((rng.next() * 8.0) as u32).min(7))
            } else {
                b
            };
            backlog.push_back((now_ms + faults.latency_ms, b));
        }
        // Pacing.
        budget = if faults.throttle {
            (budget + (now_ms - last_ms) / 1000.0 * BYTES_PER_S).min(64.0)
        } else {
            f64::INFINITY
        };
        last_ms = now_ms;
        let mut chunk = Vec::new();
        while let Some(&(due, b)) = backlog.front() {
            if due > now_ms || budget < 1.0 {
                break;
            }
            backlog.pop_front();
            budget -= 1.0;
            chunk.push(b);
        }
        if !chunk.is_empty() {
            // With no slave open, the bytes are lost, as on an unplugged cable.
            let _ = port.write_all(&chunk);
            let mut s = shared.lock().unwrap_or_else(|e| e.into_inner());
            s.bytes_out += chunk.len() as u64;
            s.max_backlog = s.max_backlog.max(backlog.len());
        }
    }
}
