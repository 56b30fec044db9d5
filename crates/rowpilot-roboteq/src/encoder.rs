//! Encoder counts → RPM → wheel speed (roboteq.md §1.14, thesis eq. 4.1).
//!
//! The thesis converts the controller's speed reading (motor RPM) to wheel speed with one
//! constant, 0.0143 (rad/s)/RPM (eq. 4.1); it folds the gearbox into that number. Counts follow
//! from it: a quadrature encoder gives 4·EPPR counts per motor revolution, and one motor RPM is
//! `rad_s_per_rpm` of wheel speed, so one count is `rad_s_per_rpm · 60 / (4·EPPR)` rad of wheel
//! turn. Absolute counters (`?C`) are differenced with `wrapping_sub`, so the 32-bit rollover at
//! ±2³¹ is harmless; `?CR` (reset on read) is never used, so no second reader can steal counts.

/// Conversion between one motor channel's units and its wheel.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct MotorScale {
    /// Wheel rad/s per motor RPM (thesis eq. 4.1: 0.0143).
    pub rad_s_per_rpm: f64,
    /// Encoder pulses (lines) per motor revolution (`^EPPR`).
    pub eppr: u32,
    /// +1, or −1 for a motor mounted mirrored.
    pub direction: i8,
}

impl Default for MotorScale {
    fn default() -> Self {
        MotorScale {
            rad_s_per_rpm: 0.0143,
            eppr: 500,
            direction: 1,
        }
    }
}

impl MotorScale {
    /// Counts per motor revolution (quadrature: 4 per line).
    pub fn counts_per_motor_rev(&self) -> f64 {
        4.0 * self.eppr.max(1) as f64
    }
    /// Wheel angle (rad) per encoder count.
    pub fn rad_per_count(&self) -> f64 {
        self.direction as f64 * self.rad_s_per_rpm * 60.0 / self.counts_per_motor_rev()
    }
    /// Wheel speed (rad/s) of a motor speed (RPM).
    pub fn rad_s_from_rpm(&self, rpm: f64) -> f64 {
        self.direction as f64 * rpm * self.rad_s_per_rpm
    }
    /// Motor speed (RPM) for a wheel speed (rad/s).
    pub fn rpm_from_rad_s(&self, rad_s: f64) -> f64 {
        self.direction as f64 * rad_s / self.rad_s_per_rpm
    }
    /// Motor RPM from two absolute counter readings `dt_s` apart (`dt_s` > 0), across rollover.
    pub fn rpm_from_counts(&self, previous: i32, current: i32, dt_s: f64) -> f64 {
        let d = current.wrapping_sub(previous) as f64;
        d / self.counts_per_motor_rev() / dt_s * 60.0
    }
    /// The `!G` value (−1000…1000, a fraction of MXRPM) for a wheel speed, saturated.
    pub fn go_value(&self, rad_s: f64, mxrpm: u32) -> i32 {
        let v = self.rpm_from_rad_s(rad_s) / mxrpm.max(1) as f64 * 1000.0;
        if v.is_finite() {
            v.round().clamp(-1000.0, 1000.0) as i32
        } else {
            0
        }
    }
}

/// Absolute counter readings → wheel angle increments, with a plausibility gate.
///
/// - A reading implying a speed above `max_rpm` over the time since the last accepted one (taken as
///   at least 20 ms and at most 100 ms, so jitter cannot reject a true reading and a long gap cannot
///   excuse a wild one) is rejected; the next increment is taken from the last accepted reading, so
///   nothing is lost from the distance and a rejected value never reaches odometry.
/// - A baseline is never taken on trust: the first reading (after connect, after 0.5 s without
///   readings, or after 3 rejections in a row — a corrupted baseline, or a counter reset) is only a
///   candidate, and becomes the baseline when the next reading agrees with it. (Found by fuzzing:
///   a corrupted first reading accepted as the baseline shifted the odometry for good.)
#[derive(Clone, Copy, Debug)]
pub struct CounterTrack {
    last: Option<(i32, f64)>,
    candidate: Option<(i32, f64)>,
    in_a_row: u32,
    /// Largest plausible motor speed (RPM), e.g. 1.5 × MXRPM.
    pub max_rpm: f64,
    /// Readings rejected as implausible.
    pub rejected: u64,
    /// Times the baseline was re-established (silence, rejections in a row).
    pub rebaselines: u64,
}

impl CounterTrack {
    /// Longest gap between readings that still continues the baseline (s).
    pub const MAX_GAP_S: f64 = 0.5;
    /// Rejections in a row after which the baseline is re-established.
    pub const REBASELINE_AFTER: u32 = 3;

    /// A tracker with a speed bound.
    pub fn new(max_rpm: f64) -> CounterTrack {
        CounterTrack {
            last: None,
            candidate: None,
            in_a_row: 0,
            max_rpm,
            rejected: 0,
            rebaselines: 0,
        }
    }

    /// The largest plausible count change over `dt_s`.
    pub fn bound(&self, dt_s: f64, scale: &MotorScale) -> f64 {
        self.max_rpm / 60.0 * scale.counts_per_motor_rev() * dt_s.clamp(0.02, 0.1) + 2.0
    }

    fn plausible(
        &self,
        from: (i32, f64),
        counter: i32,
        t_s: f64,
        scale: &MotorScale,
    ) -> Option<i32> {
        let d = counter.wrapping_sub(from.0);
        ((d as f64).abs() <= self.bound(t_s - from.1, scale)).then_some(d)
    }

    /// Offer a reading taken at `t_s`; returns the accepted count increment, or `None` when the
    /// reading is rejected or only a baseline candidate.
    pub fn update(&mut self, counter: i32, t_s: f64, scale: &MotorScale) -> Option<i32> {
        match self.last {
            Some(last) if t_s - last.1 <= Self::MAX_GAP_S => {
                if let Some(d) = self.plausible(last, counter, t_s, scale) {
                    self.last = Some((counter, t_s));
                    self.in_a_row = 0;
                    return Some(d);
                }
                self.rejected += 1;
                self.in_a_row += 1;
                if self.in_a_row >= Self::REBASELINE_AFTER {
                    self.last = None;
                    self.candidate = Some((counter, t_s));
                    self.in_a_row = 0;
                    self.rebaselines += 1;
                }
                None
            }
            Some(_) => {
                // Silence: the wheels may have turned any amount; start over.
                self.last = None;
                self.candidate = Some((counter, t_s));
                self.rebaselines += 1;
                None
            }
            None => match self.candidate {
                Some(c) if t_s - c.1 <= Self::MAX_GAP_S => {
                    match self.plausible(c, counter, t_s, scale) {
                        Some(d) => {
                            self.last = Some((counter, t_s));
                            self.candidate = None;
                            Some(d)
                        }
                        None => {
                            self.candidate = Some((counter, t_s));
                            None
                        }
                    }
                }
                _ => {
                    self.candidate = Some((counter, t_s));
                    None
                }
            },
        }
    }

    /// Forget the readings (after a reconnect, the controller may have been reset).
    pub fn reset(&mut self) {
        self.last = None;
        self.candidate = None;
        self.in_a_row = 0;
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    proptest! {
        /// R16: RPM from counts is within one count-equivalent across rollover, for any EPPR and
        /// ±20 % jitter of the interval.
        #[test]
        fn r16_encoder_math(eppr in 1u32..=65535, rpm in -4000.0f64..4000.0, start in any::<i32>(),
                            dt_nominal in 0.005f64..0.1, jitter in -0.2f64..0.2) {
            let s = MotorScale { eppr, ..MotorScale::default() };
            let dt = dt_nominal * (1.0 + jitter);
            let counts = (rpm / 60.0 * s.counts_per_motor_rev() * dt).round() as i64;
            let current = (start as i64 + counts) as i32 as i64; // wraps like the 32-bit register
            let current = current as i32;
            let got = s.rpm_from_counts(start, current, dt);
            let one_count_rpm = 60.0 / s.counts_per_motor_rev() / dt;
            prop_assert!((got - rpm).abs() <= one_count_rpm, "{got} vs {rpm}");
        }
    }

    #[test]
    fn scale_matches_thesis_4_1_and_go_saturates() {
        let s = MotorScale::default();
        assert!((s.rad_s_from_rpm(100.0) - 1.43).abs() < 1e-12);
        assert!((s.rpm_from_rad_s(1.43) - 100.0).abs() < 1e-9);
        // 1 m/s on a 0.2698 m wheel is 3.706 rad/s → 259 RPM → 86 ‰ of 3000 RPM.
        assert_eq!(s.go_value(1.0 / 0.2698, 3000), 86);
        assert_eq!(s.go_value(1e9, 3000), 1000);
        assert_eq!(s.go_value(f64::NAN, 3000), 0);
        let m = MotorScale { direction: -1, ..s };
        assert_eq!(m.go_value(1.0, 3000), -s.go_value(1.0, 3000));
    }

    #[test]
    fn counter_track_rejects_jumps_and_loses_nothing() {
        let s = MotorScale::default();
        let mut t = CounterTrack::new(4500.0);
        let mut total = 0i64;
        let truth: Vec<i32> = (0..100)
            .map(|k| (i32::MAX - 500).wrapping_add(k * 20))
            .collect(); // rolls over
        for (k, &c) in truth.iter().enumerate() {
            let reading = if k == 40 { c ^ 0x0100_0000 } else { c }; // one corrupted digit
            if let Some(d) = t.update(reading, k as f64 * 0.02, &s) {
                total += d as i64;
            }
        }
        assert_eq!(t.rejected, 1);
        assert_eq!(total, truth[99].wrapping_sub(truth[0]) as i64);
    }

    /// Fuzzing found it: a corrupted first reading must not become the baseline.
    #[test]
    fn a_corrupted_baseline_is_not_trusted() {
        let s = MotorScale::default();
        let mut t = CounterTrack::new(4500.0);
        assert_eq!(t.update(9500, 0.00, &s), None); // garbage, first
        assert_eq!(t.update(0, 0.03, &s), None); // disagrees: a new candidate
        assert_eq!(t.update(10, 0.06, &s), Some(10)); // agrees: baseline, increment counted
        // A counter reset (or a corrupted baseline that slipped through) recovers after 3
        // rejections in a row, then two agreeing readings.
        let mut total = 0;
        for (k, c) in [5_000_000, 5_000_010, 5_000_020, 5_000_030]
            .iter()
            .enumerate()
        {
            if let Some(d) = t.update(*c, 0.09 + 0.03 * k as f64, &s) {
                total += d;
            }
        }
        assert_eq!((t.rejected, t.rebaselines, total), (3, 1, 10));
        // Silence: no increment across a long gap.
        assert_eq!(t.update(9_000_000, 2.0, &s), None);
        assert_eq!(t.rebaselines, 2);
    }
}
