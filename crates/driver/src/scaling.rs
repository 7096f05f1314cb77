//! The run's scaling: from the physical inputs of a config to the simulated parameters,
//! keeping the dimensionless groups that set the physics (SPEC §9).
//!
//! Owns the derivation and its report, nothing else. Three groups are kept:
//! - the **inertial number** `I = ε̇·D50·sqrt(ρ/p′)` (quasi-static when ≤ 1e-3) chooses the
//!   simulated strain rate `ε̇_sim`; the time-scale factor is `X = ε̇_sim/ε̇_phys`;
//! - the **stiffness number** `κ = k_n/(p′·t)`: by default `k_n = E·t` (κ = E/p′); a config
//!   may ask for a smaller κ to run faster, which softens the skeleton by `S = E·t/k_n`.
//!   The fluid bulk modulus is divided by the same `S`, so the ratio of fluid to skeleton
//!   compressibility (and with it Skempton's B and the undrained stress path) is the
//!   physical one;
//! - the **loading-to-drainage ratio** `Π = ε̇·H²/c_v`, with `c_v ∝ κ_perm/(μ·storage)` and
//!   the storage `n/B_f + 1/M ∝ S`: running `X` times faster with an `S` times softer system
//!   keeps Π when the viscosity is divided by `X·S`.
//!
//! Invariant: the simulated values are derived only here, and [`Scaling`] reports every
//! factor with the physical value it came from.

use serde::{Deserialize, Serialize};

use crate::config::RunConfig;

/// Inertial numbers above this are not quasi-static; the run warns (SPEC §9).
pub const QUASI_STATIC_INERTIAL_NUMBER: f64 = 1e-3;

/// Every derived quantity of a run, as written to `run.json`.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Scaling {
    /// Out-of-plane thickness t (m).
    pub thickness: f64,
    /// Median diameter D50 (m).
    pub d50: f64,
    /// Physical normal contact stiffness E·t (N/m).
    pub physical_normal_stiffness: f64,
    /// Simulated normal contact stiffness k_n (N/m).
    pub normal_stiffness: f64,
    /// Stiffness number κ = k_n/(σ_c·t) of the simulation at the confining stress (the
    /// configured κ times σ_p/σ_c for a sample prepared at σ_p).
    pub stiffness_number: f64,
    /// Softening factor S = E·t/k_n (1 when the physical stiffness is used).
    pub stiffness_scale: f64,
    /// Inertial number I of the simulated loading.
    pub inertial_number: f64,
    /// Simulated axial strain rate ε̇_sim (1/s).
    pub strain_rate: f64,
    /// Physical axial strain rate ε̇_phys (1/s).
    pub physical_strain_rate: f64,
    /// Time-scale factor X = ε̇_sim/ε̇_phys.
    pub time_scale: f64,
    /// Physical fluid bulk modulus (Pa).
    pub physical_bulk_modulus: f64,
    /// Simulated fluid bulk modulus B_f/S (Pa).
    pub bulk_modulus: f64,
    /// Physical viscosity (Pa·s).
    pub physical_viscosity: f64,
    /// Simulated viscosity μ/(X·S) (Pa·s).
    pub viscosity: f64,
}

impl Scaling {
    /// The scaling of `config` (assumed validated).
    pub fn of(config: &RunConfig) -> Self {
        let sample = &config.sample;
        let material = &config.material;
        let thickness = if sample.thickness > 0.0 {
            sample.thickness
        } else {
            sample.d50
        };
        let sigma = sample.confining_stress;
        // κ is set at the stress the sample is prepared at: a sample consolidated from σ_p
        // to σ_c keeps its grains' stiffness, as physical grains do, so that it is made
        // exactly as the sample prepared at σ_p and its stiffness number at σ_c is
        // κ σ_p/σ_c.
        let stiffness_stress = if sample.preparation_stress > 0.0 {
            sample.preparation_stress
        } else {
            sigma
        };
        let physical_normal_stiffness = material.young_modulus * thickness;
        let normal_stiffness = if material.stiffness_number > 0.0 {
            material.stiffness_number * stiffness_stress * thickness
        } else {
            physical_normal_stiffness
        };
        let stiffness_scale = physical_normal_stiffness / normal_stiffness;
        let inertial_number = config.loading.inertial_number;
        let strain_rate = inertial_number / (sample.d50 * (material.density / sigma).sqrt());
        let time_scale = strain_rate / config.loading.physical_strain_rate;
        Self {
            thickness,
            d50: sample.d50,
            physical_normal_stiffness,
            normal_stiffness,
            stiffness_number: normal_stiffness / (sigma * thickness),
            stiffness_scale,
            inertial_number,
            strain_rate,
            physical_strain_rate: config.loading.physical_strain_rate,
            time_scale,
            physical_bulk_modulus: config.fluid.bulk_modulus,
            bulk_modulus: config.fluid.bulk_modulus / stiffness_scale,
            physical_viscosity: config.fluid.viscosity,
            viscosity: config.fluid.viscosity / (time_scale * stiffness_scale),
        }
    }

    /// Physical-equivalent time of a simulated time span (s): `X · t_sim`.
    pub fn physical_time(&self, simulated: f64) -> f64 {
        self.time_scale * simulated
    }

    /// `true` when the loading is faster than quasi-static.
    pub fn is_inertial(&self) -> bool {
        self.inertial_number > QUASI_STATIC_INERTIAL_NUMBER
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::config::ExperimentKind;

    #[test]
    fn the_loading_to_drainage_ratio_is_the_physical_one() {
        // Π ∝ ε̇ μ · storage / κ_perm with storage ∝ 1/B_f (∝ 1/M): the simulated and physical
        // products ε̇·μ/B_f must agree, whatever I and κ are chosen.
        for (inertial, kappa) in [(1e-3, 0.0), (2e-3, 1000.0), (1e-4, 5e4)] {
            let mut config = RunConfig::default_for(ExperimentKind::Undrained);
            config.loading.inertial_number = inertial;
            config.material.stiffness_number = kappa;
            let s = Scaling::of(&config);
            let simulated = s.strain_rate * s.viscosity / s.bulk_modulus;
            let physical = s.physical_strain_rate * s.physical_viscosity / s.physical_bulk_modulus;
            assert!((simulated / physical - 1.0).abs() < 1e-12, "{s:?}");
            // And the fluid-to-skeleton stiffness ratio is kept.
            let ratio = s.bulk_modulus * s.thickness / s.normal_stiffness;
            let physical_ratio =
                s.physical_bulk_modulus * s.thickness / s.physical_normal_stiffness;
            assert!((ratio / physical_ratio - 1.0).abs() < 1e-12);
        }
    }

    #[test]
    fn the_inertial_number_gives_the_strain_rate() {
        let config = RunConfig::default_for(ExperimentKind::Undrained);
        let s = Scaling::of(&config);
        let sigma = config.sample.confining_stress;
        let i = s.strain_rate * s.d50 * (config.material.density / sigma).sqrt();
        assert!((i / config.loading.inertial_number - 1.0).abs() < 1e-12);
        assert!((s.physical_time(2.0) - 2.0 * s.time_scale).abs() < 1e-12);
    }
}
