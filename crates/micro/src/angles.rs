//! Angle conventions shared by every descriptor.
//!
//! All angles are anticlockwise from the +x axis, in radians. Directions of second-order
//! (π-periodic) quantities are reported in [0, π); the fourth-order direction θ_b of
//! S(θ) is π/2-periodic and reported in [0, π/2).

use std::f64::consts::{FRAC_PI_2, PI};

/// `x` wrapped into [0, π).
pub(crate) fn wrap_pi(x: f64) -> f64 {
    wrap(x, PI)
}

/// `x` wrapped into [0, π/2).
pub(crate) fn wrap_half_pi(x: f64) -> f64 {
    wrap(x, FRAC_PI_2)
}

fn wrap(x: f64, period: f64) -> f64 {
    let r = x.rem_euclid(period);
    // rem_euclid can round up to `period` itself for tiny negative inputs.
    if r >= period { 0.0 } else { r }
}

/// Half the polar angle of (cos, sin) = (c, s): the θ with 2θ = atan2(s, c).
pub(crate) fn half_angle(s: f64, c: f64) -> f64 {
    0.5 * s.atan2(c)
}

/// Signed difference a − b of two π-periodic directions, in [−π/2, π/2).
pub fn direction_difference(a: f64, b: f64) -> f64 {
    (a - b + FRAC_PI_2).rem_euclid(PI) - FRAC_PI_2
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn wrapped_angles_stay_in_their_half_open_ranges() {
        for x in [-1e-18, -PI, -0.3, 0.0, 0.3, PI, 2.0 * PI + 0.1, 1e3] {
            let w = wrap_pi(x);
            assert!((0.0..PI).contains(&w), "{x} -> {w}");
            let h = wrap_half_pi(x);
            assert!((0.0..FRAC_PI_2).contains(&h), "{x} -> {h}");
        }
        assert!((wrap_pi(PI + 0.25) - 0.25).abs() < 1e-15);
    }

    #[test]
    fn direction_difference_is_antisymmetric_modulo_pi() {
        assert!((direction_difference(0.1, PI - 0.1) - 0.2).abs() < 1e-12);
        assert!((direction_difference(PI - 0.1, 0.1) + 0.2).abs() < 1e-12);
    }
}
