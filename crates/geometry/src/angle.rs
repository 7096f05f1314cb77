//! Angle arithmetic for the hot paths: a branch-light `atan2`, `(cos, sin)` of an angle and
//! of a small rotation without calling `sin_cos`, the sixteen scan directions, and
//! wrapping to (−π, π].
//!
//! Why not `f64::atan2` / `f64::sin_cos`: the contact routines are benchmarked at tens of
//! nanoseconds a pair, and glibc's `atan2` alone took ~80 % of a disc–disc contact. The
//! replacements are accurate to a few units in the last place (tested against the
//! standard functions), which is far below every tolerance the contacts promise.
//!
//! Invariants: [`atan2`] returns values in [−π, π] with the signs of `f64::atan2` for
//! signed zeros; [`small_rotation`] is only called with |x| ≤ π/4 (checked in debug
//! builds); [`unit_vector`] agrees with `sin_cos` to a few 1e-16 at any finite angle;
//! [`wrap_angle`] returns values in (−π, π].

use std::f64::consts::{FRAC_PI_2, FRAC_PI_4, PI, TAU};

use glam::DVec2;

/// `atan(small/large)` for `0 ≤ small ≤ large`, `large > 0`: Cephes' range reduction
/// (above 0.66 the ratio is mapped by `(t − 1)/(t + 1)` around π/4, here written as
/// `(small − large)/(small + large)` so the ratio and the reduction cost one division) and
/// its degree-4/5 rational approximation, whose peak relative error on the reduced range
/// is 2.6·10⁻¹⁸. Written with selects rather than branches: which way a pair goes is
/// random, and mispredicted branches cost more than the arithmetic.
#[inline]
#[allow(
    clippy::excessive_precision,
    reason = "Cephes' published minimax coefficients, kept digit for digit"
)]
fn atan_ratio(small: f64, large: f64) -> f64 {
    const P: [f64; 5] = [
        -8.750608600031904122785e-1,
        -1.615753718733365076637e1,
        -7.500855792314704667340e1,
        -1.228866684490136173410e2,
        -6.485021904942025371773e1,
    ];
    const Q: [f64; 5] = [
        2.485846490142306297962e1,
        1.650270098316988542046e2,
        4.328810604912902668951e2,
        4.853903996359136964868e2,
        1.945506571482613964425e2,
    ];
    /// π/4 − fl(π/4): restores the bits lost when π/4 is rounded to f64.
    const FRAC_PI_4_LOW: f64 = 3.061616997868382943065e-17;
    let reduce = small > 0.66 * large;
    let shift = if reduce { 1.0 } else { 0.0 };
    let x = (small - shift * large) / (large + shift * small);
    let z = x * x;
    let numerator = (((P[0] * z + P[1]) * z + P[2]) * z + P[3]) * z + P[4];
    let denominator = ((((z + Q[0]) * z + Q[1]) * z + Q[2]) * z + Q[3]) * z + Q[4];
    shift * FRAC_PI_4 + (x + (x * z * numerator / denominator + shift * FRAC_PI_4_LOW))
}

/// Four-quadrant arctangent of `y/x`, as `f64::atan2` (falls back to it for zeros and
/// non-finite input).
#[inline]
pub(crate) fn atan2(y: f64, x: f64) -> f64 {
    /// π/2 − fl(π/2) and π − fl(π), so the reflections lose no more than rounding.
    const FRAC_PI_2_LOW: f64 = 6.123_233_995_736_766e-17;
    const PI_LOW: f64 = 1.224_646_799_147_353_2e-16;
    let (ax, ay) = (x.abs(), y.abs());
    let steep = ay > ax;
    let (small, large) = if steep { (ax, ay) } else { (ay, ax) };
    if !(large > 0.0 && large < f64::INFINITY) {
        return y.atan2(x);
    }
    let first = atan_ratio(small, large);
    let octant = if steep {
        (FRAC_PI_2 - first) + FRAC_PI_2_LOW
    } else {
        first
    };
    let half = if x < 0.0 {
        (PI - octant) + PI_LOW
    } else {
        octant
    };
    half.copysign(y)
}

/// `(cos x, sin x)` for |x| ≤ π/4 by Taylor polynomials to x¹⁸ and x¹⁷, whose truncation
/// errors are below 10⁻¹⁹: for turning a unit vector by a Newton step, and the kernel of
/// [`unit_vector`].
#[inline]
pub(crate) fn small_rotation(x: f64) -> DVec2 {
    debug_assert!(x.abs() <= FRAC_PI_4 + 1e-12, "small_rotation({x})");
    let z = x * x;
    // Coefficients ±1/n!, Horner in z = x².
    let sin = x
        * (1.0
            + z * (-1.0 / 6.0
                + z * (1.0 / 120.0
                    + z * (-1.0 / 5_040.0
                        + z * (1.0 / 362_880.0
                            + z * (-1.0 / 39_916_800.0
                                + z * (1.0 / 6_227_020_800.0
                                    + z * (-1.0 / 1_307_674_368_000.0
                                        + z * (1.0 / 355_687_428_096_000.0)))))))));
    let cos = 1.0
        + z * (-0.5
            + z * (1.0 / 24.0
                + z * (-1.0 / 720.0
                    + z * (1.0 / 40_320.0
                        + z * (-1.0 / 3_628_800.0
                            + z * (1.0 / 479_001_600.0
                                + z * (-1.0 / 87_178_291_200.0
                                    + z * (1.0 / 20_922_789_888_000.0
                                        + z * (-1.0 / 6_402_373_705_728_000.0)))))))));
    DVec2::new(cos, sin)
}

/// `(cos x, sin x)`, as `DVec2::from_angle`: Cody–Waite reduction by π/2 split in three
/// parts with trailing zeros (fdlibm's), exact for |x| < 2²⁰·π/2, then [`small_rotation`]
/// and the quadrant. Falls back to `sin_cos` beyond 10⁵ rad and for non-finite input.
#[inline]
pub(crate) fn unit_vector(x: f64) -> DVec2 {
    /// π/2 as a sum of three doubles of 33 significant bits (products with n < 2²⁰ exact).
    const PIO2_1: f64 = f64::from_bits(0x3FF9_21FB_5440_0000);
    const PIO2_2: f64 = f64::from_bits(0x3DD0_B461_1A60_0000);
    const PIO2_3: f64 = f64::from_bits(0x3BA3_198A_2E00_0000);
    /// 1.5·2⁵²: adding and subtracting it rounds to the nearest integer.
    const ROUNDER: f64 = 6_755_399_441_055_744.0;
    if x.abs() >= 1e5 || x.is_nan() {
        let (s, c) = x.sin_cos();
        return DVec2::new(c, s);
    }
    let n = (x * std::f64::consts::FRAC_2_PI + ROUNDER) - ROUNDER;
    let r = ((x - n * PIO2_1) - n * PIO2_2) - n * PIO2_3;
    let v = small_rotation(r);
    match (n as i64) & 3 {
        0 => v,
        1 => DVec2::new(-v.y, v.x),
        2 => -v,
        _ => DVec2::new(v.y, -v.x),
    }
}

/// cos and sin of π/8, π/4 and 3π/8.
const C1: f64 = 0.923_879_532_511_286_7;
const S1: f64 = 0.382_683_432_365_089_8;
const R2: f64 = std::f64::consts::FRAC_1_SQRT_2;

/// `(cos, sin)` of `k·π/8` for `k = 0..16`: the cold-start scan directions relative to the
/// centre-to-centre direction, exact to rounding (no accumulated rotation error).
pub(crate) const SCAN_DIRECTIONS: [DVec2; 16] = [
    DVec2::new(1.0, 0.0),
    DVec2::new(C1, S1),
    DVec2::new(R2, R2),
    DVec2::new(S1, C1),
    DVec2::new(0.0, 1.0),
    DVec2::new(-S1, C1),
    DVec2::new(-R2, R2),
    DVec2::new(-C1, S1),
    DVec2::new(-1.0, 0.0),
    DVec2::new(-C1, -S1),
    DVec2::new(-R2, -R2),
    DVec2::new(-S1, -C1),
    DVec2::new(0.0, -1.0),
    DVec2::new(S1, -C1),
    DVec2::new(R2, -R2),
    DVec2::new(C1, -S1),
];

/// Wrap an angle to (−π, π].
#[inline]
pub(crate) fn wrap_angle(phi: f64) -> f64 {
    // Newton iterates stay within a few turns of the hint: two compares instead of fmod.
    if phi > -PI && phi <= PI {
        return phi;
    }
    if phi > -3.0 * PI && phi <= 3.0 * PI {
        let x = if phi > PI { phi - TAU } else { phi + TAU };
        if x > -PI && x <= PI {
            return x;
        }
    }
    let mut x = phi.rem_euclid(TAU);
    if x > PI {
        x -= TAU;
    }
    x
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::{Rng, SeedableRng};
    use rand_chacha::ChaCha8Rng;

    #[test]
    fn atan2_matches_the_standard_function_to_a_few_ulps() {
        let mut rng = ChaCha8Rng::seed_from_u64(1);
        let mut worst = 0.0f64;
        for k in 0..2_000_000 {
            let (y, x) = if k % 2 == 0 {
                let phi: f64 = rng.random_range(-PI..PI);
                let r = 10f64.powf(rng.random_range(-12.0..12.0));
                (r * phi.sin(), r * phi.cos())
            } else {
                (rng.random_range(-1.0..1.0), rng.random_range(-1.0..1.0))
            };
            let exact = y.atan2(x);
            let error = (atan2(y, x) - exact).abs();
            // Relative to the angle's ulp, at least the ulp of 1e-300 for tiny angles.
            worst = worst.max(error / (exact.abs().max(1e-300) * f64::EPSILON));
        }
        assert!(worst <= 2.0, "worst error {worst} ulp");
        for (y, x) in [
            (0.0, 1.0),
            (-0.0, 1.0),
            (0.0, -1.0),
            (-0.0, -1.0),
            (1.0, 0.0),
            (-1.0, 0.0),
            (0.0, 0.0),
            (1e-310, 1.0),
            (f64::INFINITY, 1.0),
        ] {
            assert_eq!(
                atan2(y, x).to_bits(),
                y.atan2(x).to_bits(),
                "atan2({y}, {x})"
            );
        }
        assert!(atan2(f64::NAN, 1.0).is_nan());
        for (y, x) in [(1.0_f64, 1.0), (-1.0, -1.0), (1.0, -1.0), (3.0, 4.0)] {
            let exact: f64 = y.atan2(x);
            assert!(
                (atan2(y, x) - exact).abs() <= exact.abs() * f64::EPSILON,
                "atan2({y}, {x})"
            );
        }
    }

    #[test]
    fn small_rotation_matches_sin_cos_on_the_allowed_range() {
        for k in -10_000..=10_000 {
            let x = FRAC_PI_4 * k as f64 / 10_000.0;
            let r = small_rotation(x);
            let (s, c) = x.sin_cos();
            assert!(
                (r.x - c).abs() <= 2.3e-16 && (r.y - s).abs() <= 2.3e-16,
                "x = {x}"
            );
        }
        assert_eq!(small_rotation(1e-12).y, 1e-12);
    }

    #[test]
    fn unit_vector_matches_sin_cos_at_any_angle() {
        let mut rng = ChaCha8Rng::seed_from_u64(2);
        let mut worst = 0.0f64;
        for k in 0..2_000_000 {
            let x: f64 = match k % 3 {
                0 => rng.random_range(-7.0..7.0),
                1 => rng.random_range(-2e5..2e5),
                // Near multiples of π/2, where the reduction cancels most.
                _ => {
                    (rng.random_range(-400i32..400) as f64) * FRAC_PI_2
                        + rng.random_range(-1e-6..1e-6)
                }
            };
            let (s, c) = x.sin_cos();
            let u = unit_vector(x);
            worst = worst.max((u.x - c).abs()).max((u.y - s).abs());
        }
        assert!(worst <= 4.5e-16, "worst absolute error {worst:e}");
        for x in [0.0, -0.0, FRAC_PI_2, PI, -PI, 1e6, f64::NAN] {
            let (s, c) = x.sin_cos();
            let u = unit_vector(x);
            assert!(
                (u.x - c).abs() <= 4.5e-16 && (u.y - s).abs() <= 4.5e-16 || x.is_nan(),
                "x = {x}"
            );
        }
        assert!(unit_vector(f64::NAN).is_nan());
    }

    #[test]
    fn scan_directions_are_the_sixteenth_turns() {
        for (k, u) in SCAN_DIRECTIONS.iter().enumerate() {
            let exact = DVec2::from_angle(TAU * k as f64 / 16.0);
            // from_angle rounds k·π/8 (up to ~4e-16 absolute at k = 15) before the sine.
            assert!(u.distance(exact) < 1e-15, "k = {k}");
            assert!((u.length() - 1.0).abs() <= f64::EPSILON, "k = {k}");
        }
    }

    #[test]
    fn wrapped_angles_lie_in_the_half_open_interval() {
        for phi in [
            0.0,
            PI,
            -PI,
            3.0 * PI,
            -3.0 * PI,
            7.0,
            -7.0,
            1e6,
            -1e6,
            1e300,
        ] {
            let w = wrap_angle(phi);
            assert!(w > -PI && w <= PI, "{phi} → {w}");
            assert!(((phi - w) / TAU - ((phi - w) / TAU).round()).abs() < 1e-9);
        }
    }
}
