//! The divergence guard: periodic checks that the state is physical, so a run stops with
//! a diagnosis naming the particle, pore or quantity instead of writing NaNs.
//!
//! Checks every `numerics.check_every_steps` steps: finite positions and velocities,
//! kinetic energy below [`MAX_KINETIC_ENERGY_FRACTION`] of σ_c·V, the largest overlap against `numerics.max_overlap_ratio` of the smaller radius, every
//! pore area positive and the fluid mass balance at rounding level (undrained runs); and
//! for every recorded row, that all values are finite (NaN-valued descriptors that are
//! undefined for the state, such as a force fit with too few contacts, are allowed).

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
        for (i, (x, v)) in particles
            .centres()
            .iter()
            .zip(particles.velocities())
            .enumerate()
        {
            if !(x.is_finite() && v.is_finite()) {
                return Err(format!(
                    "particle {i}: position {x} or velocity {v} is not finite"
                ));
            }
        }
        let simulation = &test.simulation;
        let volume = simulation.boundary().area() * simulation.params().thickness;
        let limit = MAX_KINETIC_ENERGY_FRACTION * self.confining_stress * volume;
        let kinetic = simulation.equilibrium().kinetic_energy;
        if kinetic.is_nan() || kinetic > limit {
            let (fastest, speed) = particles
                .velocities()
                .iter()
                .map(|v| v.length())
                .enumerate()
                .fold(
                    (0, 0.0),
                    |best, (i, s)| if s > best.1 { (i, s) } else { best },
                );
            return Err(format!(
                "kinetic energy {kinetic:.3e} J exceeds {MAX_KINETIC_ENERGY_FRACTION} σ_c·V =                  {limit:.3e} J (fastest: particle {fastest} at {speed:.3e} m/s): the motion is                  no longer quasi-static"
            ));
        }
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
            if let Some((j, a)) = coupling
                .network()
                .pore_areas()
                .iter()
                .enumerate()
                .find(|(_, a)| !(a.is_finite() && **a > 0.0))
            {
                return Err(format!("pore {j}: area {a:e} m² is not positive"));
            }
            let balance = coupling.fluid_balance_error();
            if balance.is_nan() || balance > MAX_FLUID_BALANCE_ERROR {
                return Err(format!(
                    "fluid mass balance error {balance:.3e} exceeds {MAX_FLUID_BALANCE_ERROR:e}"
                ));
            }
        }
        Ok(())
    }

    /// Check a row before it is written.
    pub fn check_row(&self, row: &Row) -> Result<(), String> {
        let values = row.values();
        for (k, column) in crate::experiment::COLUMNS.iter().enumerate() {
            let optional = matches!(
                column.name,
                "a_f" | "a_t" | "sin_phi" | "sin_phi_predicted" | "theta_a" | "void_ratio"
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
