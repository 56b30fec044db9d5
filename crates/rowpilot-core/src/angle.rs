//! Angle helpers. All angles are radians.
//!
//! Crop rows are undirected: a row seen at α and at α + π is the same row (issue 4, thesis 3.4).
//! [`wrap_undirected`] maps such angles to one representative in [-π/2, π/2).

use std::f64::consts::{FRAC_PI_2, PI, TAU};

/// Wraps an angle to [-π, π).
#[inline]
pub fn wrap_pi(a: f64) -> f64 {
    if (-PI..PI).contains(&a) {
        return a;
    }
    let w = (a + PI).rem_euclid(TAU) - PI;
    // rem_euclid can return TAU for tiny negative inputs through rounding.
    if w >= PI { w - TAU } else { w }
}

/// Wraps an angle to [0, 2π).
#[inline]
pub fn wrap_two_pi(a: f64) -> f64 {
    let w = a.rem_euclid(TAU);
    if w >= TAU { 0.0 } else { w }
}

/// The signed smallest rotation from `b` to `a`, in [-π, π).
#[inline]
pub fn angle_diff(a: f64, b: f64) -> f64 {
    wrap_pi(a - b)
}

/// Maps the direction of an undirected line to [-π/2, π/2): α and α + π give the same value.
#[inline]
pub fn wrap_undirected(a: f64) -> f64 {
    let w = (a + FRAC_PI_2).rem_euclid(PI) - FRAC_PI_2;
    if w >= FRAC_PI_2 { w - PI } else { w }
}

/// The signed smallest rotation between two undirected line directions, in [-π/2, π/2).
#[inline]
pub fn undirected_diff(a: f64, b: f64) -> f64 {
    wrap_undirected(a - b)
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    #[test]
    fn known_values() {
        assert_eq!(wrap_pi(0.0), 0.0);
        assert!((wrap_pi(3.0 * PI) - (-PI)).abs() < 1e-12);
        assert!((wrap_pi(-3.0 * PI / 2.0) - PI / 2.0).abs() < 1e-12);
        assert!((angle_diff(0.1, TAU - 0.1) - 0.2).abs() < 1e-12);
        assert!((wrap_undirected(PI + 0.2) - 0.2).abs() < 1e-12);
        assert!((wrap_undirected(FRAC_PI_2) + FRAC_PI_2).abs() < 1e-12);
    }

    proptest! {
        #[test]
        fn wrap_pi_is_in_range_and_equivalent(a in -1e4f64..1e4) {
            let w = wrap_pi(a);
            prop_assert!((-PI..PI).contains(&w), "{w}");
            // Same direction: the difference is a whole number of turns.
            let turns = (a - w) / TAU;
            prop_assert!((turns - turns.round()).abs() < 1e-9);
        }

        #[test]
        fn wrap_two_pi_is_in_range(a in -1e4f64..1e4) {
            let w = wrap_two_pi(a);
            prop_assert!((0.0..TAU).contains(&w));
            prop_assert!(angle_diff(w, a).abs() < 1e-9);
        }

        #[test]
        fn diff_is_antisymmetric_and_small(a in -50.0f64..50.0, b in -50.0f64..50.0) {
            let d = angle_diff(a, b);
            prop_assert!(d.abs() <= PI);
            let back = angle_diff(b, a);
            prop_assert!((d + back).abs() < 1e-9 || (d.abs() - PI).abs() < 1e-9);
            prop_assert!(angle_diff(b + d, a).abs() < 1e-9);
        }

        #[test]
        fn undirected_identifies_opposite_directions(a in -50.0f64..50.0) {
            let w = wrap_undirected(a);
            prop_assert!((-FRAC_PI_2..FRAC_PI_2).contains(&w));
            prop_assert!(undirected_diff(wrap_undirected(a + PI), w).abs() < 1e-9);
        }
    }
}
