//! Time: [`Stamp`] is monotonic nanoseconds (`CLOCK_MONOTONIC` on Linux), so stamps taken in different processes on
//! one machine compare directly, which the cross-process bus relies on. Simulation runs on a [`SimClock`] that the
//! simulator sets, so a lock-step run is deterministic whatever the wall clock does.

use std::sync::Arc;
use std::sync::atomic::{AtomicU64, Ordering};
use std::time::Duration;

/// A point in monotonic time, in nanoseconds.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, PartialOrd, Ord, Hash)]
pub struct Stamp(pub u64);

impl Stamp {
    /// Time zero.
    pub const ZERO: Stamp = Stamp(0);

    /// From nanoseconds.
    pub const fn from_ns(ns: u64) -> Self {
        Stamp(ns)
    }

    /// From seconds; negative or non-finite input saturates to zero, huge input to `u64::MAX` ns.
    pub fn from_secs_f64(s: f64) -> Self {
        if !s.is_finite() || s <= 0.0 {
            return Stamp(0);
        }
        let ns = s * 1e9;
        if ns >= u64::MAX as f64 {
            Stamp(u64::MAX)
        } else {
            Stamp(ns.round() as u64)
        }
    }

    /// Nanoseconds.
    pub const fn as_ns(self) -> u64 {
        self.0
    }

    /// Seconds.
    pub fn as_secs_f64(self) -> f64 {
        self.0 as f64 * 1e-9
    }

    /// `self - earlier` in seconds (negative when `earlier` is later).
    pub fn secs_since(self, earlier: Stamp) -> f64 {
        if self.0 >= earlier.0 {
            (self.0 - earlier.0) as f64 * 1e-9
        } else {
            -((earlier.0 - self.0) as f64 * 1e-9)
        }
    }

    /// `self + d`, saturating.
    pub fn saturating_add(self, d: Duration) -> Stamp {
        let ns = u64::try_from(d.as_nanos()).unwrap_or(u64::MAX);
        Stamp(self.0.saturating_add(ns))
    }

    /// `self - earlier`, zero when `earlier` is later.
    pub fn saturating_duration_since(self, earlier: Stamp) -> Duration {
        Duration::from_nanos(self.0.saturating_sub(earlier.0))
    }
}

/// A source of the current time.
pub trait Clock: Send + Sync {
    /// The current time.
    fn now(&self) -> Stamp;
}

/// The machine's monotonic clock (`CLOCK_MONOTONIC`): the same timeline in every process.
#[derive(Clone, Copy, Debug, Default)]
pub struct SystemClock;

impl Clock for SystemClock {
    fn now(&self) -> Stamp {
        let mut ts = libc::timespec {
            tv_sec: 0,
            tv_nsec: 0,
        };
        // SAFETY: `ts` is a valid, writable timespec; CLOCK_MONOTONIC is always available on Linux.
        let rc = unsafe { libc::clock_gettime(libc::CLOCK_MONOTONIC, &mut ts) };
        if rc != 0 {
            return Stamp(0);
        }
        Stamp((ts.tv_sec as u64).saturating_mul(1_000_000_000) + ts.tv_nsec as u64)
    }
}

/// A settable clock for simulation. Clones share the same time.
#[derive(Clone, Debug, Default)]
pub struct SimClock {
    ns: Arc<AtomicU64>,
}

impl SimClock {
    /// A clock at `start`.
    pub fn new(start: Stamp) -> Self {
        SimClock {
            ns: Arc::new(AtomicU64::new(start.0)),
        }
    }

    /// Sets the time. Time never runs backwards: an earlier stamp is ignored and `false` returned.
    pub fn set(&self, t: Stamp) -> bool {
        let prev = self.ns.fetch_max(t.0, Ordering::AcqRel);
        prev <= t.0
    }

    /// Advances the time by `d` and returns the new time.
    pub fn advance(&self, d: Duration) -> Stamp {
        let add = u64::try_from(d.as_nanos()).unwrap_or(u64::MAX);
        let prev = self
            .ns
            .fetch_update(Ordering::AcqRel, Ordering::Acquire, |v| {
                Some(v.saturating_add(add))
            })
            .unwrap_or_else(|v| v);
        Stamp(prev.saturating_add(add))
    }
}

impl Clock for SimClock {
    fn now(&self) -> Stamp {
        Stamp(self.ns.load(Ordering::Acquire))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn system_clock_is_monotonic() {
        let c = SystemClock;
        let a = c.now();
        let b = c.now();
        assert!(b >= a);
        assert!(a.as_ns() > 0);
    }

    #[test]
    fn sim_clock_is_settable_and_never_goes_back() {
        let c = SimClock::new(Stamp(10));
        let shared = c.clone();
        assert!(c.set(Stamp(100)));
        assert_eq!(shared.now(), Stamp(100));
        assert!(!c.set(Stamp(50)));
        assert_eq!(c.now(), Stamp(100));
        assert_eq!(c.advance(Duration::from_millis(5)), Stamp(5_000_100));
    }

    #[test]
    fn stamp_conversions() {
        assert_eq!(Stamp::from_secs_f64(1.5).as_ns(), 1_500_000_000);
        assert_eq!(Stamp::from_secs_f64(f64::NAN), Stamp::ZERO);
        assert_eq!(Stamp::from_secs_f64(-3.0), Stamp::ZERO);
        assert!((Stamp(3_000).secs_since(Stamp(1_000)) - 2e-6).abs() < 1e-18);
        assert!((Stamp(1_000).secs_since(Stamp(3_000)) + 2e-6).abs() < 1e-18);
        assert_eq!(Stamp(5).saturating_duration_since(Stamp(9)), Duration::ZERO);
    }
}
