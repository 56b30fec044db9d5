//! Command arbitration above the motor driver, in the manner of ROS's twist_mux (reliability
//! test R20 of roboteq.md §2.3): several velocity sources with priorities and timeouts, and
//! heartbeat locks.
//!
//! - An input counts while `now − stamp ≤ timeout`; the highest-priority live input wins, and a
//!   lower one takes over again when the higher one times out (a teleop joystick preempts the
//!   navigation and hands back when released).
//! - A lock (a dead-man heartbeat, an operator pause) with priority P blocks every input of
//!   priority ≤ P while it is engaged **or while its heartbeat is older than its timeout**: if
//!   the publisher dies, the lock engages. A blocked mux outputs an explicit zero (twist_mux
//!   itself publishes nothing then and relies on a downstream timeout; we do both).
//! - With no live input there is no output ([`MuxOutput::Idle`]); the driver's own staleness rule
//!   then commands zero.
//!
//! Fixed capacity, no allocation; time is the caller's (seconds, monotonic).

/// Most inputs and locks.
pub const MAX_SOURCES: usize = 8;

/// A velocity source.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct MuxInput {
    /// Priority 0–255 (higher wins).
    pub priority: u8,
    /// Age after which the input no longer counts (s); 0 = never expires.
    pub timeout_s: f64,
}

/// A lock.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct MuxLock {
    /// Inputs with priority ≤ this are blocked while the lock is engaged.
    pub priority: u8,
    /// Heartbeat timeout (s): a lock not refreshed for this long engages. 0 = no heartbeat.
    pub timeout_s: f64,
}

/// What the mux passes on.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum MuxOutput {
    /// Input `source` wins with (u m/s, ω rad/s).
    Command {
        /// Index of the winning input.
        source: usize,
        /// Forward speed (m/s).
        u_mps: f64,
        /// Yaw rate (rad/s).
        omega_rad_s: f64,
        /// When the winning input's command arrived (s): downstream staleness rules age it from
        /// here, not from the mux's output.
        stamp_s: f64,
    },
    /// A lock blocks the live inputs: zero.
    Locked {
        /// Index of the engaged lock.
        lock: usize,
    },
    /// No live input.
    Idle,
}

impl MuxOutput {
    /// The (u, ω) to command, zero when locked; `None` when idle.
    pub fn twist(&self) -> Option<(f64, f64)> {
        match *self {
            MuxOutput::Command {
                u_mps, omega_rad_s, ..
            } => Some((u_mps, omega_rad_s)),
            MuxOutput::Locked { .. } => Some((0.0, 0.0)),
            MuxOutput::Idle => None,
        }
    }
}

#[derive(Clone, Copy, Debug)]
struct InputState {
    cfg: MuxInput,
    last: Option<(f64, f64, f64)>,
}

#[derive(Clone, Copy, Debug)]
struct LockState {
    cfg: MuxLock,
    engaged: bool,
    heard_at: Option<f64>,
}

/// The arbiter.
#[derive(Clone, Debug)]
pub struct CommandMux {
    inputs: [Option<InputState>; MAX_SOURCES],
    locks: [Option<LockState>; MAX_SOURCES],
}

/// Bad mux configuration.
#[derive(Clone, Debug, PartialEq, thiserror::Error)]
pub enum MuxError {
    /// More than [`MAX_SOURCES`] inputs or locks.
    #[error("at most {MAX_SOURCES} inputs and {MAX_SOURCES} locks")]
    TooMany,
    /// A negative or non-finite timeout.
    #[error("timeout must be finite and ≥ 0, got {0}")]
    BadTimeout(f64),
}

impl CommandMux {
    /// A mux with these inputs and locks (indices are their positions).
    pub fn new(inputs: &[MuxInput], locks: &[MuxLock]) -> Result<CommandMux, MuxError> {
        if inputs.len() > MAX_SOURCES || locks.len() > MAX_SOURCES {
            return Err(MuxError::TooMany);
        }
        let mut m = CommandMux {
            inputs: [None; MAX_SOURCES],
            locks: [None; MAX_SOURCES],
        };
        for (slot, c) in m.inputs.iter_mut().zip(inputs) {
            if !(c.timeout_s.is_finite() && c.timeout_s >= 0.0) {
                return Err(MuxError::BadTimeout(c.timeout_s));
            }
            *slot = Some(InputState {
                cfg: *c,
                last: None,
            });
        }
        for (slot, c) in m.locks.iter_mut().zip(locks) {
            if !(c.timeout_s.is_finite() && c.timeout_s >= 0.0) {
                return Err(MuxError::BadTimeout(c.timeout_s));
            }
            *slot = Some(LockState {
                cfg: *c,
                engaged: false,
                heard_at: None,
            });
        }
        Ok(m)
    }

    /// A command from input `i` at time `t_s` (ignored if `i` is unknown or values non-finite).
    pub fn input(&mut self, i: usize, u_mps: f64, omega_rad_s: f64, t_s: f64) {
        if let Some(Some(s)) = self.inputs.get_mut(i)
            && u_mps.is_finite()
            && omega_rad_s.is_finite()
        {
            s.last = Some((u_mps, omega_rad_s, t_s));
        }
    }

    /// A lock message (`engaged`) from lock `i` at time `t_s`; also its heartbeat.
    pub fn lock(&mut self, i: usize, engaged: bool, t_s: f64) {
        if let Some(Some(l)) = self.locks.get_mut(i) {
            l.engaged = engaged;
            l.heard_at = Some(t_s);
        }
    }

    /// The arbitration at time `t_s`.
    pub fn output(&self, t_s: f64) -> MuxOutput {
        let live = |s: &InputState| match s.last {
            Some((_, _, t)) => s.cfg.timeout_s == 0.0 || t_s - t <= s.cfg.timeout_s,
            None => false,
        };
        let best = self
            .inputs
            .iter()
            .enumerate()
            .filter_map(|(i, s)| s.as_ref().map(|s| (i, s)))
            .filter(|(_, s)| live(s))
            .max_by_key(|(i, s)| (s.cfg.priority, std::cmp::Reverse(*i)));
        let Some((i, s)) = best else {
            return MuxOutput::Idle;
        };
        for (li, l) in self.locks.iter().enumerate() {
            let Some(l) = l else { continue };
            let heartbeat_lost =
                l.cfg.timeout_s > 0.0 && l.heard_at.is_none_or(|h| t_s - h > l.cfg.timeout_s);
            if (l.engaged || heartbeat_lost) && s.cfg.priority <= l.cfg.priority {
                return MuxOutput::Locked { lock: li };
            }
        }
        let (u, w, stamp) = s.last.unwrap_or((0.0, 0.0, t_s));
        MuxOutput::Command {
            source: i,
            u_mps: u,
            omega_rad_s: w,
            stamp_s: stamp,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    const NAV: usize = 0;
    const TELEOP: usize = 1;

    fn mux() -> CommandMux {
        CommandMux::new(
            &[
                MuxInput {
                    priority: 10,
                    timeout_s: 0.5,
                },
                MuxInput {
                    priority: 100,
                    timeout_s: 0.3,
                },
            ],
            &[MuxLock {
                priority: 200,
                timeout_s: 0.5,
            }],
        )
        .unwrap()
    }

    /// R20 (twist_mux `test_basic_with_priorities`): no output without input; pass-through; a
    /// higher-priority input preempts and falls back after its timeout.
    #[test]
    fn r20_priorities_and_fallback() {
        let mut m = mux();
        m.lock(0, false, 0.0);
        assert_eq!(m.output(0.0), MuxOutput::Idle);
        m.input(NAV, 0.3, 0.1, 0.0);
        assert!(matches!(
            m.output(0.01),
            MuxOutput::Command {
                source: NAV,
                u_mps: 0.3,
                ..
            }
        ));
        m.input(TELEOP, -0.2, 0.0, 0.1);
        m.lock(0, false, 0.1);
        assert!(matches!(
            m.output(0.11),
            MuxOutput::Command { source: TELEOP, .. }
        ));
        // Navigation keeps publishing; the joystick is released at 0.1.
        let mut back = None;
        for k in 1..100 {
            let t = 0.1 + k as f64 * 0.02;
            m.input(NAV, 0.3, 0.0, t);
            m.lock(0, false, t);
            if back.is_none() && matches!(m.output(t), MuxOutput::Command { source: NAV, .. }) {
                back = Some(t - 0.1);
            }
        }
        let back = back.unwrap();
        // Falls back after its 0.3 s timeout (checked within one 20 ms period; twist_mux checks at 0.5 s).
        assert!(back > 0.3 - 1e-9 && back <= 0.3 + 0.02 + 1e-9, "{back}");
    }

    /// R20: losing the heartbeat lock ⇒ zero within the lock timeout + one period.
    #[test]
    fn r20_heartbeat_lock() {
        let mut m = mux();
        let mut t = 0.0;
        for _ in 0..50 {
            m.input(NAV, 0.3, 0.0, t);
            m.lock(0, false, t);
            t += 0.02;
        }
        assert!(matches!(m.output(t), MuxOutput::Command { .. }));
        let t_lost = t - 0.02;
        let mut zero_at = None;
        for _ in 0..60 {
            m.input(NAV, 0.3, 0.0, t);
            if zero_at.is_none() && m.output(t).twist() == Some((0.0, 0.0)) {
                zero_at = Some(t - t_lost);
            }
            t += 0.02;
        }
        let z = zero_at.expect("never locked");
        assert!(z <= 0.5 + 0.02 + 1e-9, "{z}");
        // An engaged lock blocks at once; releasing it restores the input.
        m.lock(0, true, t);
        assert_eq!(m.output(t), MuxOutput::Locked { lock: 0 });
        m.lock(0, false, t);
        assert!(matches!(m.output(t), MuxOutput::Command { .. }));
        // Garbage is ignored.
        m.input(NAV, f64::NAN, 0.0, t);
        assert!(matches!(m.output(t), MuxOutput::Command { u_mps, .. } if u_mps == 0.3));
        assert_eq!(
            CommandMux::new(
                &[MuxInput {
                    priority: 1,
                    timeout_s: -1.0
                }],
                &[]
            )
            .unwrap_err(),
            MuxError::BadTimeout(-1.0)
        );
    }
}
