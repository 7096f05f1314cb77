//! The divergence guard: periodic checks that the state is physical, so a run stops with
//! a diagnosis naming the particle, pore or quantity instead of writing NaNs.
//!
//! Checks every `numerics.check_every_steps` steps: finite positions and velocities,
//! kinetic energy below [`MAX_KINETIC_ENERGY_FRACTION`] of σ_c·V, the largest overlap against `numerics.max_overlap_ratio` of the smaller radius, every
//! pore area positive and the fluid mass balance at rounding level (undrained runs); and
//! for every recorded row, that all values are finite (NaN-valued descriptors that are
//! undefined for the state, such as a force fit with too few contacts, are allowed).

use glam::DVec2;

use crate::config::RunConfig;
use crate::experiment::{Row, ShearTest};

/// Largest relative fluid mass balance error tolerated (rounding accumulates as √steps
/// times 1e-16 at most; anything near 1e-9 means a transfer lost fluid).
pub const MAX_FLUID_BALANCE_ERROR: f64 = 1e-9;

/// Largest kinetic energy tolerated, as a fraction of σ_c·V (the work the confining
/// stress does on a volumetric strain of 1, V = boundary area × thickness). A
/// quasi-static test moves its grains at about the boundary's speed, ε̇_sim·H, which is
/// ~1e-4 of this even at the inertial-number bound I = 1e-3; a blow-up turns the stored
/// contact energy into motion and passes it within a few hundred steps.
pub const MAX_KINETIC_ENERGY_FRACTION: f64 = 1e-2;

/// Limits of one run.
#[derive(Clone, Copy, Debug)]
pub struct Guard {
    max_overlap_ratio: f64,
    confining_stress: f64,
}

impl Guard {
    /// The guard of `config`.
    pub fn new(config: &RunConfig) -> Self {
        Self {
            max_overlap_ratio: config.numerics.max_overlap_ratio,
            confining_stress: config.sample.confining_stress,
        }
    }

    /// Check the state; `Err` carries the diagnosis.
    pub fn check(&self, test: &ShearTest) -> Result<(), String> {
        let particles = test.simulation.particles();
        finite_motion(particles.centres(), particles.velocities())?;
        let simulation = &test.simulation;
        let volume = simulation.boundary().area() * simulation.params().thickness;
        let limit = MAX_KINETIC_ENERGY_FRACTION * self.confining_stress * volume;
        bounded_kinetic_energy(
            simulation.equilibrium().kinetic_energy,
            limit,
            particles.velocities(),
        )?;
        let minor = particles.semi_minor();
        for c in test.simulation.contacts().iter() {
            let radius = match (c.pair.a, c.pair.b) {
                (poredem_dem::Body::Particle(a), poredem_dem::Body::Particle(b)) => {
                    minor[a].min(minor[b])
                }
                (poredem_dem::Body::Particle(a), _) => minor[a],
                _ => continue,
            };
            if c.overlap > self.max_overlap_ratio * radius {
                return Err(format!(
                    "contact {:?}–{:?}: overlap {:.3e} m is {:.3} of the smaller semi-minor axis, above numerics.max_overlap_ratio = {}",
                    c.pair.a,
                    c.pair.b,
                    c.overlap,
                    c.overlap / radius,
                    self.max_overlap_ratio
                ));
            }
        }
        if let Some(coupling) = &test.coupling {
            positive_pore_areas(coupling.network().pore_areas())?;
            balanced_fluid(coupling.fluid_balance_error())?;
        }
        Ok(())
    }

    /// Check a row before it is written.
    pub fn check_row(&self, row: &Row) -> Result<(), String> {
        let values = row.values();
        for (k, column) in crate::experiment::COLUMNS.iter().enumerate() {
            let optional = matches!(
                column.name,
                "a_f"
                    | "a_t"
                    | "sin_phi"
                    | "sin_phi_predicted"
                    | "theta_a"
                    | "theta_b"
                    | "theta_n"
                    | "theta_t"
                    | "void_ratio"
            );
            if !optional && !values[k].is_finite() {
                return Err(format!(
                    "time series column `{}` is {} at axial strain {}",
                    column.name, values[k], row.axial_strain
                ));
            }
        }
        Ok(())
    }
}

/// Every position and velocity finite, or the first particle that is not.
fn finite_motion(centres: &[DVec2], velocities: &[DVec2]) -> Result<(), String> {
    match centres
        .iter()
        .zip(velocities)
        .position(|(x, v)| !(x.is_finite() && v.is_finite()))
    {
        Some(i) => Err(format!(
            "particle {i}: position {} or velocity {} is not finite",
            centres[i], velocities[i]
        )),
        None => Ok(()),
    }
}

/// Kinetic energy (J) at most `limit` (J); the diagnosis names the fastest particle.
fn bounded_kinetic_energy(kinetic: f64, limit: f64, velocities: &[DVec2]) -> Result<(), String> {
    if !(kinetic.is_nan() || kinetic > limit) {
        return Ok(());
    }
    let (fastest, speed) =
        velocities
            .iter()
            .map(|v| v.length())
            .enumerate()
            .fold(
                (0, 0.0),
                |best, (i, s)| if s > best.1 { (i, s) } else { best },
            );
    Err(format!(
        "kinetic energy {kinetic:.3e} J exceeds {MAX_KINETIC_ENERGY_FRACTION} σ_c·V = \
         {limit:.3e} J (fastest: particle {fastest} at {speed:.3e} m/s): the motion is no \
         longer quasi-static"
    ))
}

/// Every pore area finite and positive, or the first pore that is not.
fn positive_pore_areas(areas: &[f64]) -> Result<(), String> {
    match areas.iter().position(|a| !(a.is_finite() && *a > 0.0)) {
        Some(j) => Err(format!("pore {j}: area {:e} m² is not positive", areas[j])),
        None => Ok(()),
    }
}

/// The relative fluid mass balance error within [`MAX_FLUID_BALANCE_ERROR`].
fn balanced_fluid(balance: f64) -> Result<(), String> {
    if balance.is_nan() || balance > MAX_FLUID_BALANCE_ERROR {
        return Err(format!(
            "fluid mass balance error {balance:.3e} exceeds {MAX_FLUID_BALANCE_ERROR:e}"
        ));
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_non_finite_position_or_velocity_is_named_by_particle() {
        let centres = [DVec2::ZERO, DVec2::new(1.0, f64::NAN), DVec2::ONE];
        let velocities = [DVec2::ZERO; 3];
        let why = finite_motion(&centres, &velocities).unwrap_err();
        assert!(why.starts_with("particle 1:"), "{why}");
        let velocities = [DVec2::ZERO, DVec2::ZERO, DVec2::new(f64::INFINITY, 0.0)];
        let why = finite_motion(&[DVec2::ZERO; 3], &velocities).unwrap_err();
        assert!(why.starts_with("particle 2:"), "{why}");
        assert_eq!(finite_motion(&[DVec2::ONE; 3], &[DVec2::ZERO; 3]), Ok(()));
    }

    #[test]
    fn kinetic_energy_above_the_limit_or_nan_names_the_fastest_particle() {
        let velocities = [DVec2::X, DVec2::new(0.0, -3.0), DVec2::Y];
        assert_eq!(bounded_kinetic_energy(1.0, 1.0, &velocities), Ok(()));
        for kinetic in [1.5, f64::NAN] {
            let why = bounded_kinetic_energy(kinetic, 1.0, &velocities).unwrap_err();
            assert!(why.contains("particle 1 at 3.000e0 m/s"), "{why}");
            assert!(why.contains("= 1.000e0 J (fastest"), "{why}");
        }
    }

    #[test]
    fn a_non_positive_or_nan_pore_area_and_a_lost_fluid_balance_are_named() {
        assert_eq!(positive_pore_areas(&[1e-9, 2e-9]), Ok(()));
        for bad in [0.0, -1e-12, f64::NAN] {
            let why = positive_pore_areas(&[1e-9, 2e-9, bad]).unwrap_err();
            assert!(why.starts_with("pore 2: area"), "{why}");
        }
        assert_eq!(balanced_fluid(1e-15), Ok(()));
        for bad in [1e-6, f64::NAN] {
            let why = balanced_fluid(bad).unwrap_err();
            assert!(why.contains("fluid mass balance error"), "{why}");
        }
    }
}
