//! A small transform buffer: "the pose of `base_link` in `odom` at time t" (thesis 5.2, 5.7.1).
//!
//! The camera image is exposed before the odometry for that instant has arrived, so the vision node asks for the
//! pose at the image's stamp. Poses are stored in a fixed-capacity ring (no allocation after construction) and
//! looked up by linear interpolation of position and shortest-path interpolation of yaw. Asking outside the stored
//! span is an error, except for a configurable small extrapolation tolerance at the newest end.

use crate::angle::angle_diff;
use crate::geometry::Pose2;
use crate::time::Stamp;

/// Why a lookup failed.
#[derive(Clone, Copy, Debug, PartialEq, Eq, thiserror::Error)]
pub enum LookupError {
    /// No pose stored yet.
    #[error("transform buffer is empty")]
    Empty,
    /// Older than the oldest stored pose.
    #[error("requested time {requested_ns} ns is older than the oldest stored pose {oldest_ns} ns")]
    TooOld {
        /// The requested time.
        requested_ns: u64,
        /// The oldest stored time.
        oldest_ns: u64,
    },
    /// Newer than the newest stored pose plus the tolerance.
    #[error("requested time {requested_ns} ns is newer than the newest stored pose {newest_ns} ns")]
    InFuture {
        /// The requested time.
        requested_ns: u64,
        /// The newest stored time.
        newest_ns: u64,
    },
}

/// Why an insert was refused.
#[derive(Clone, Copy, Debug, PartialEq, Eq, thiserror::Error)]
pub enum InsertError {
    /// Stamps must increase.
    #[error("stamp {0} ns is not newer than the newest stored pose")]
    OutOfOrder(u64),
    /// NaN or infinite pose.
    #[error("pose is not finite")]
    NotFinite,
}

/// A fixed-capacity, time-ordered buffer of planar poses.
#[derive(Clone, Debug)]
pub struct TransformBuffer {
    stamps: Vec<u64>,
    poses: Vec<Pose2>,
    head: usize,
    len: usize,
    /// How far past the newest pose a lookup may extrapolate (constant velocity), in ns.
    pub max_extrapolation_ns: u64,
}

impl TransformBuffer {
    /// A buffer of `capacity` poses (at least 2).
    pub fn new(capacity: usize) -> Self {
        let capacity = capacity.max(2);
        TransformBuffer {
            stamps: vec![0; capacity],
            poses: vec![Pose2::IDENTITY; capacity],
            head: 0,
            len: 0,
            max_extrapolation_ns: 0,
        }
    }

    /// Sets the extrapolation tolerance at the newest end.
    pub fn with_max_extrapolation(mut self, d: std::time::Duration) -> Self {
        self.max_extrapolation_ns = u64::try_from(d.as_nanos()).unwrap_or(u64::MAX);
        self
    }

    /// Number of stored poses.
    pub fn len(&self) -> usize {
        self.len
    }

    /// True when nothing is stored.
    pub fn is_empty(&self) -> bool {
        self.len == 0
    }

    /// Forgets everything.
    pub fn clear(&mut self) {
        self.len = 0;
        self.head = 0;
    }

    fn idx(&self, i: usize) -> usize {
        // i-th oldest element.
        let cap = self.stamps.len();
        (self.head + cap - self.len + i) % cap
    }

    /// The newest pose and its stamp.
    pub fn latest(&self) -> Option<(Stamp, Pose2)> {
        if self.len == 0 {
            return None;
        }
        let i = self.idx(self.len - 1);
        Some((Stamp(self.stamps[i]), self.poses[i]))
    }

    /// Stores a pose; stamps must be strictly increasing. The oldest pose is dropped when full.
    pub fn insert(&mut self, t: Stamp, pose: Pose2) -> Result<(), InsertError> {
        if !pose.is_finite() {
            return Err(InsertError::NotFinite);
        }
        if let Some((last, _)) = self.latest()
            && t.0 <= last.0
        {
            return Err(InsertError::OutOfOrder(t.0));
        }
        let cap = self.stamps.len();
        self.stamps[self.head] = t.0;
        self.poses[self.head] = pose;
        self.head = (self.head + 1) % cap;
        self.len = (self.len + 1).min(cap);
        Ok(())
    }

    /// The pose at time `t`, interpolated between the two stored poses around it.
    pub fn lookup(&self, t: Stamp) -> Result<Pose2, LookupError> {
        if self.len == 0 {
            return Err(LookupError::Empty);
        }
        let oldest = self.stamps[self.idx(0)];
        let (newest_t, newest) = self.latest().ok_or(LookupError::Empty)?;
        if t.0 < oldest {
            return Err(LookupError::TooOld {
                requested_ns: t.0,
                oldest_ns: oldest,
            });
        }
        if t.0 >= newest_t.0 {
            if t.0 - newest_t.0 > self.max_extrapolation_ns {
                return Err(LookupError::InFuture {
                    requested_ns: t.0,
                    newest_ns: newest_t.0,
                });
            }
            if t.0 == newest_t.0 || self.len < 2 {
                return Ok(newest);
            }
            // Constant-velocity extrapolation from the last two poses.
            let j = self.idx(self.len - 2);
            return Ok(interpolate(
                self.stamps[j],
                &self.poses[j],
                newest_t.0,
                &newest,
                t.0,
            ));
        }
        // Binary search for the first stamp > t among the stored (ordered) poses.
        let (mut lo, mut hi) = (0usize, self.len - 1);
        while lo + 1 < hi {
            let mid = (lo + hi) / 2;
            if self.stamps[self.idx(mid)] <= t.0 {
                lo = mid;
            } else {
                hi = mid;
            }
        }
        let (a, b) = (self.idx(lo), self.idx(hi));
        Ok(interpolate(
            self.stamps[a],
            &self.poses[a],
            self.stamps[b],
            &self.poses[b],
            t.0,
        ))
    }
}

fn interpolate(ta: u64, a: &Pose2, tb: u64, b: &Pose2, t: u64) -> Pose2 {
    let span = (tb - ta) as f64;
    let s = if t >= ta {
        (t - ta) as f64 / span
    } else {
        -((ta - t) as f64) / span
    };
    Pose2::new(
        a.x + s * (b.x - a.x),
        a.y + s * (b.y - a.y),
        a.yaw + s * angle_diff(b.yaw, a.yaw),
    )
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;
    use std::time::Duration;

    #[test]
    fn empty_and_out_of_range() {
        let mut tf = TransformBuffer::new(4);
        assert_eq!(tf.lookup(Stamp(5)), Err(LookupError::Empty));
        tf.insert(Stamp(10), Pose2::new(0.0, 0.0, 0.0)).unwrap();
        tf.insert(Stamp(20), Pose2::new(1.0, 0.0, 0.0)).unwrap();
        assert!(matches!(
            tf.lookup(Stamp(5)),
            Err(LookupError::TooOld { .. })
        ));
        assert!(matches!(
            tf.lookup(Stamp(25)),
            Err(LookupError::InFuture { .. })
        ));
        assert_eq!(
            tf.insert(Stamp(20), Pose2::IDENTITY),
            Err(InsertError::OutOfOrder(20))
        );
        assert_eq!(
            tf.insert(Stamp(30), Pose2::new(f64::NAN, 0.0, 0.0)),
            Err(InsertError::NotFinite)
        );
        let p = tf.lookup(Stamp(15)).unwrap();
        assert!((p.x - 0.5).abs() < 1e-12);
    }

    #[test]
    fn extrapolates_within_tolerance() {
        let mut tf = TransformBuffer::new(4).with_max_extrapolation(Duration::from_nanos(10));
        tf.insert(Stamp(10), Pose2::new(0.0, 0.0, 0.0)).unwrap();
        tf.insert(Stamp(20), Pose2::new(1.0, 0.0, 0.0)).unwrap();
        let p = tf.lookup(Stamp(30)).unwrap();
        assert!((p.x - 2.0).abs() < 1e-12);
        assert!(tf.lookup(Stamp(31)).is_err());
    }

    #[test]
    fn ring_drops_oldest() {
        let mut tf = TransformBuffer::new(3);
        for i in 0..10u64 {
            tf.insert(Stamp(i * 10), Pose2::new(i as f64, 0.0, 0.0))
                .unwrap();
        }
        assert_eq!(tf.len(), 3);
        assert!(tf.lookup(Stamp(60)).is_err());
        assert!((tf.lookup(Stamp(75)).unwrap().x - 7.5).abs() < 1e-12);
        assert_eq!(tf.latest().unwrap().0, Stamp(90));
    }

    #[test]
    fn yaw_interpolates_across_pi() {
        let mut tf = TransformBuffer::new(4);
        tf.insert(Stamp(0), Pose2::new(0.0, 0.0, 3.0)).unwrap();
        tf.insert(Stamp(100), Pose2::new(0.0, 0.0, -3.0)).unwrap();
        // Shortest path goes through π, not through 0.
        let mid = tf.lookup(Stamp(50)).unwrap();
        assert!(mid.yaw.abs() > 3.1, "{}", mid.yaw);
    }

    proptest! {
        /// A robot moving at constant velocity: every interpolated pose lies on the true trajectory, and stored
        /// poses are returned exactly.
        #[test]
        fn interpolation_matches_constant_motion(
            vx in -2.0f64..2.0, vy in -2.0f64..2.0, w in -3.0f64..3.0,
            dt_ns in 1_000u64..50_000_000, n in 2usize..40, q in 0.0f64..1.0, cap in 2usize..64,
        ) {
            let mut tf = TransformBuffer::new(cap);
            let truth = |t: f64| Pose2::new(vx * t, vy * t, w * t);
            for i in 0..n {
                let t = i as u64 * dt_ns;
                tf.insert(Stamp(t), truth(t as f64 * 1e-9)).unwrap();
            }
            let stored = n.min(cap.max(2));
            let first = (n - stored) as u64 * dt_ns;
            let last = (n - 1) as u64 * dt_ns;
            let t = first + ((last - first) as f64 * q) as u64;
            let p = tf.lookup(Stamp(t)).unwrap();
            let e = truth(t as f64 * 1e-9);
            // Position is linear in time; yaw is linear as long as one step turns less than π.
            prop_assert!((p.x - e.x).abs() < 1e-6 && (p.y - e.y).abs() < 1e-6);
            if (w * dt_ns as f64 * 1e-9).abs() < 3.0 {
                prop_assert!(angle_diff(p.yaw, e.yaw).abs() < 1e-6);
            }
            let exact = tf.lookup(Stamp(last)).unwrap();
            prop_assert_eq!(exact, truth(last as f64 * 1e-9));
        }
    }
}
