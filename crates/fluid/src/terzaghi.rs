//! Terzaghi's one-dimensional consolidation: the analytic series the consolidation test is
//! compared with (thesis 3.8.1, eqs 3.53–3.56, SPEC §5).
//!
//! For ∂u/∂t = c_v ∂²u/∂z² on 0 ≤ z ≤ 2H_d, drained (u = 0) at both ends, from a uniform
//! u_0:
//!
//! u(z, t) = Σ_{m≥0} (2u_0/M) sin(M z/H_d) exp(−M² T_v),  M = π(2m+1)/2,  T_v = c_v t/H_d².
//!
//! Owns closed forms only; every function validates its input and returns a
//! [`FluidError::InvalidParameter`] rather than a meaningless value.

use std::f64::consts::PI;

use crate::error::{FluidError, Result, require_non_negative, require_positive};

/// Exponent beyond which exp(−M²T_v) no longer changes a double-precision sum.
const SERIES_CUTOFF: f64 = 40.0;

/// Coefficient of consolidation of a rigid skeleton, c_v = κ B_f/(μ n), m²/s
/// (`permeability` κ in m², `bulk_modulus` B_f in Pa, `viscosity` μ in Pa·s, `porosity`
/// n in (0, 1]).
///
/// # Errors
/// [`FluidError::InvalidParameter`] for a value out of range.
pub fn consolidation_coefficient(
    permeability: f64,
    bulk_modulus: f64,
    viscosity: f64,
    porosity: f64,
) -> Result<f64> {
    require_positive("permeability", permeability)?;
    require_positive("bulk_modulus", bulk_modulus)?;
    require_positive("viscosity", viscosity)?;
    if !(porosity > 0.0 && porosity <= 1.0) {
        return Err(FluidError::InvalidParameter {
            name: "porosity",
            value: porosity,
            allowed: "in (0, 1]",
        });
    }
    Ok(permeability * bulk_modulus / (viscosity * porosity))
}

/// Time factor T_v = c_v t / H_d².
///
/// # Errors
/// [`FluidError::InvalidParameter`] for c_v or H_d not > 0, or t < 0.
pub fn time_factor(consolidation_coefficient: f64, time: f64, drainage_length: f64) -> Result<f64> {
    require_positive("consolidation_coefficient", consolidation_coefficient)?;
    require_non_negative("time", time)?;
    require_positive("drainage_length", drainage_length)?;
    Ok(consolidation_coefficient * time / (drainage_length * drainage_length))
}

/// Excess pressure u(z, T_v) of the Terzaghi series for an initial uniform `initial`
/// pressure u_0 (Pa), at distance `depth` z from a drained face (0 ≤ z ≤ 2H_d) with
/// drainage path `drainage_length` H_d (m), at time factor `time_factor` T_v ≥ 0.
///
/// The series is summed until exp(−M²T_v) < e⁻⁴⁰ (the remaining terms are below double
/// precision). At T_v = 0 it returns the initial condition (u_0 inside, 0 on the faces).
///
/// # Errors
/// [`FluidError::InvalidParameter`] for H_d not > 0, T_v < 0, z outside [0, 2H_d], or a
/// non-finite u_0.
pub fn terzaghi_excess_pressure(
    initial: f64,
    depth: f64,
    drainage_length: f64,
    time_factor: f64,
) -> Result<f64> {
    require_positive("drainage_length", drainage_length)?;
    require_non_negative("time_factor", time_factor)?;
    if !initial.is_finite() {
        return Err(FluidError::InvalidParameter {
            name: "initial pressure",
            value: initial,
            allowed: "finite",
        });
    }
    if !(depth >= 0.0 && depth <= 2.0 * drainage_length) {
        return Err(FluidError::InvalidParameter {
            name: "depth",
            value: depth,
            allowed: "in [0, 2 * drainage_length]",
        });
    }
    if depth == 0.0 || depth == 2.0 * drainage_length {
        return Ok(0.0);
    }
    if time_factor == 0.0 {
        return Ok(initial);
    }
    let z = depth / drainage_length;
    let mut sum = 0.0;
    for m in 0.. {
        let big_m = PI * (2 * m + 1) as f64 / 2.0;
        let exponent = big_m * big_m * time_factor;
        if exponent > SERIES_CUTOFF {
            break;
        }
        sum += 2.0 / big_m * (big_m * z).sin() * (-exponent).exp();
    }
    Ok(initial * sum)
}

/// Average degree of consolidation U(T_v) = 1 − Σ_{m≥0} (2/M²) exp(−M² T_v) (the fraction
/// of the initial excess pressure dissipated, averaged over the layer).
///
/// # Errors
/// [`FluidError::InvalidParameter`] for T_v < 0.
pub fn degree_of_consolidation(time_factor: f64) -> Result<f64> {
    require_non_negative("time_factor", time_factor)?;
    if time_factor == 0.0 {
        return Ok(0.0);
    }
    let mut sum = 0.0;
    for m in 0.. {
        let big_m = PI * (2 * m + 1) as f64 / 2.0;
        let exponent = big_m * big_m * time_factor;
        if exponent > SERIES_CUTOFF {
            break;
        }
        sum += 2.0 / (big_m * big_m) * (-exponent).exp();
    }
    Ok(1.0 - sum)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn series_is_symmetric_about_mid_depth_and_decays() {
        let hd = 2.0;
        for tv in [0.01, 0.1, 0.5] {
            for z in [0.1, 0.7, 1.5] {
                let a = terzaghi_excess_pressure(1.0, z, hd, tv).unwrap();
                let b = terzaghi_excess_pressure(1.0, 2.0 * hd - z, hd, tv).unwrap();
                assert!((a - b).abs() < 1e-13, "tv {tv} z {z}: {a} vs {b}");
            }
        }
        let early = terzaghi_excess_pressure(1.0, hd, hd, 0.05).unwrap();
        let late = terzaghi_excess_pressure(1.0, hd, hd, 0.8).unwrap();
        assert!(early > late && late > 0.0);
    }

    #[test]
    fn series_at_late_time_is_its_first_mode() {
        // At T_v = 2 the m ≥ 1 terms are below exp(−9π²/4·2) ≈ 5e-20.
        let tv = 2.0;
        let z = 0.6;
        let m0 = PI / 2.0;
        let first = 2.0 / m0 * (m0 * z).sin() * (-m0 * m0 * tv).exp();
        let u = terzaghi_excess_pressure(1.0, z, 1.0, tv).unwrap();
        assert!((u - first).abs() < 1e-15);
    }

    #[test]
    fn mid_plane_pressure_at_small_time_is_near_initial() {
        // Far from the faces the diffusion front has not arrived: u ≈ u0 with error
        // ~ erfc(1/(2√T_v)) ≈ 2e-6 at T_v = 0.01 (the sum must converge there).
        let u = terzaghi_excess_pressure(50e3, 1.0, 1.0, 0.01).unwrap();
        assert!((u - 50e3).abs() < 1e-3 * 50e3, "{u}");
    }

    #[test]
    fn degree_of_consolidation_matches_the_classic_table() {
        // Textbook values: T_v(U = 50 %) = 0.197, T_v(U = 90 %) = 0.848.
        assert!((degree_of_consolidation(0.197).unwrap() - 0.5).abs() < 1e-3);
        assert!((degree_of_consolidation(0.848).unwrap() - 0.9).abs() < 1e-3);
        // Early time: U = 2 sqrt(T_v/π).
        let tv: f64 = 1e-3;
        let u = degree_of_consolidation(tv).unwrap();
        assert!((u - 2.0 * (tv / PI).sqrt()).abs() < 1e-9);
    }

    #[test]
    fn out_of_range_input_is_a_typed_error() {
        assert!(matches!(
            terzaghi_excess_pressure(1.0, 3.0, 1.0, 0.1),
            Err(FluidError::InvalidParameter { name: "depth", .. })
        ));
        assert!(matches!(
            terzaghi_excess_pressure(1.0, 0.5, 0.0, 0.1),
            Err(FluidError::InvalidParameter {
                name: "drainage_length",
                ..
            })
        ));
        assert!(matches!(
            degree_of_consolidation(-1.0),
            Err(FluidError::InvalidParameter { .. })
        ));
        assert!(matches!(
            consolidation_coefficient(1e-12, 2.2e9, 1e-3, 1.5),
            Err(FluidError::InvalidParameter {
                name: "porosity",
                ..
            })
        ));
    }
}
