//! From a row seen in `base_link` at the image's time to a measurement in `odom` (thesis 5.3.2, 5.7.1).
//!
//! The vision node reports the row in `base_link` (eq. 5.5) stamped with the image's exposure time. The robot
//! has moved since, so the row is mapped to `odom` with the pose of `base_link` *at that stamp* from the
//! transform buffer (interpolated), never with the latest pose; the same pose's position is the anchor at which
//! the filter compares rows ([`crate::RowFilter::step`]).

use nalgebra::Point2;
use rowpilot_core::{Line2, Pose2, Stamp, TransformBuffer, tf::LookupError};

/// A row measurement ready for the filter.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct OdomMeasurement {
    /// The row in odom.
    pub line: Line2,
    /// The robot's position in odom at the measurement's time.
    pub anchor: Point2<f64>,
    /// The robot's pose in odom at the measurement's time.
    pub pose: Pose2,
}

/// Why a measurement could not be used.
#[derive(Clone, Copy, Debug, PartialEq, thiserror::Error)]
pub enum MeasurementError {
    /// The row has NaN or infinite numbers.
    #[error("row measurement is not finite")]
    NotFinite,
    /// No pose for the measurement's time.
    #[error("no odometry pose at the measurement's time: {0}")]
    NoPose(#[from] LookupError),
    /// Older than the allowed age (or from the future).
    #[error("row measurement is {age_s:.3} s old, more than the allowed {max_age_s:.3} s")]
    Stale {
        /// Its age (s); negative if stamped in the future.
        age_s: f64,
        /// The limit (s).
        max_age_s: f64,
    },
}

/// `row_base` (in base_link) seen at `pose_odom_base`, expressed in odom.
pub fn row_in_odom(row_base: &Line2, pose_odom_base: &Pose2) -> OdomMeasurement {
    OdomMeasurement {
        line: row_base.transformed(pose_odom_base),
        anchor: Point2::new(pose_odom_base.x, pose_odom_base.y),
        pose: *pose_odom_base,
    }
}

/// `row_base` seen at time `stamp`, expressed in odom with the pose from `tf` at that time.
pub fn row_in_odom_at(
    row_base: &Line2,
    stamp: Stamp,
    tf: &TransformBuffer,
) -> Result<OdomMeasurement, MeasurementError> {
    if !row_base.is_finite() {
        return Err(MeasurementError::NotFinite);
    }
    let pose = tf.lookup(stamp)?;
    Ok(row_in_odom(row_base, &pose))
}

/// [`row_in_odom_at`], but refusing a measurement older than `max_age_s` at time `now` (a frame that sat in a
/// queue describes where the robot was, and a controller must not steer on it).
pub fn row_in_odom_fresh(
    row_base: &Line2,
    stamp: Stamp,
    now: Stamp,
    max_age_s: f64,
    tf: &TransformBuffer,
) -> Result<OdomMeasurement, MeasurementError> {
    let age_s = now.as_secs_f64() - stamp.as_secs_f64();
    if !(0.0..=max_age_s).contains(&age_s) {
        return Err(MeasurementError::Stale { age_s, max_age_s });
    }
    row_in_odom_at(row_base, stamp, tf)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn uses_the_pose_at_the_image_time_not_the_latest() {
        let mut tf = TransformBuffer::new(16);
        // Robot drives along +x at 1 m/s while turning its heading (yaw = 0.1 t).
        for i in 0..10u64 {
            let t = i as f64 * 0.1;
            tf.insert(Stamp::from_secs_f64(t), Pose2::new(t, 0.0, 0.1 * t))
                .unwrap();
        }
        // A row 0.5 m to the left of the robot, parallel to it, seen at t = 0.35 s.
        let m =
            row_in_odom_at(&Line2::new(0.0, 0.5, 0.0), Stamp::from_secs_f64(0.35), &tf).unwrap();
        let yaw = 0.035;
        assert!((m.anchor.x - 0.35).abs() < 1e-9);
        assert!((m.line.yaw - yaw).abs() < 1e-9);
        assert!((m.line.point.x - (0.35 - 0.5 * yaw.sin())).abs() < 1e-9);
        assert!((m.line.point.y - 0.5 * yaw.cos()).abs() < 1e-9);
        // Too old or in the future: a clear error, not a guess.
        assert!(matches!(
            row_in_odom_at(&Line2::new(0.0, 0.5, 0.0), Stamp::from_secs_f64(5.0), &tf),
            Err(MeasurementError::NoPose(LookupError::InFuture { .. }))
        ));
        assert_eq!(
            row_in_odom_at(
                &Line2::new(f64::NAN, 0.5, 0.0),
                Stamp::from_secs_f64(0.3),
                &tf
            ),
            Err(MeasurementError::NotFinite)
        );
    }
}
