//! Elastic moduli of a bonded skeleton, measured by small drained stress steps.
//!
//! A bonded sample ([`Simulation::bond_contacts`]) is a network of linear springs with a
//! fixed topology, so its response to a small change of boundary stress is linear: the
//! ratio of stress step to strain does not depend on the step (tested). The poroelastic
//! checks of the coupled model need two such moduli of the *drained* skeleton:
//! - the 2D bulk modulus `K_s = Δp / Δε_v` from an isotropic step in the ring under mode 1
//!   ([`measure_bulk_modulus`]), `p = (σ11 + σ22)/2`, `ε_v = −ΔA/A` — the `K_s` of the
//!   Skempton coefficient `B = (B_f/n) / (K_s + B_f/n)`;
//! - the constrained modulus `M = Δσ_v / Δε_v` of the oedometer
//!   ([`crate::measure_constrained_modulus`]), for Terzaghi's `c_v`.
//!
//! Both read the stress the boundary measured (the total boundary stress, averaged over
//! the last check interval of an equilibrium run), not the servo's target, and the
//! strain from the exact wall geometry; equilibrium is the criterion of
//! [`EquilibriumCriterion`], tightened so its residual is far below the step.

use serde::{Deserialize, Serialize};

use crate::params::check_positive;
use crate::preparation::{CompactionSettings, quasi_static_servo, settle};
use crate::{DemError, EquilibriumCriterion, Ring, ServoSettings, Simulation};

/// Settings of [`measure_bulk_modulus`].
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct BulkModulusSettings {
    /// Isotropic total stress before the step (Pa), > 0.
    pub base_stress: f64,
    /// Stress step Δσ (Pa), non-zero (negative: unloading), `|Δσ| < base_stress`.
    pub stress_step: f64,
    /// Mode-1 servo for both stress levels.
    pub servo: ServoSettings,
    /// Equilibrium at each level.
    pub equilibrium: EquilibriumCriterion,
}

impl BulkModulusSettings {
    /// Settings for `simulation`: the quasi-static servo of [`quasi_static_servo`] at
    /// `base_stress` (inertial number 1e-2; the step is small, the rate cap rarely acts)
    /// and an equilibrium tight against the step — unbalanced-force ratio ≤ 1e-4, kinetic
    /// / elastic energy ≤ 1e-10, stress within 1e-3 of the step.
    ///
    /// # Errors
    /// [`DemError::InvalidParameter`] naming `base_stress` or `stress_step`.
    pub fn for_sample(
        simulation: &Simulation<Ring>,
        base_stress: f64,
        stress_step: f64,
    ) -> Result<Self, DemError> {
        check_positive("base_stress", base_stress)?;
        let settings = Self {
            base_stress,
            stress_step,
            servo: quasi_static_servo(simulation, base_stress, 1e-2)?,
            equilibrium: tight_equilibrium(stress_step / base_stress),
        };
        settings.validate()?;
        Ok(settings)
    }

    /// Check every field.
    ///
    /// # Errors
    /// [`DemError::InvalidParameter`] naming the field.
    pub fn validate(&self) -> Result<(), DemError> {
        check_positive("base_stress", self.base_stress)?;
        check_step("stress_step", self.stress_step, self.base_stress)?;
        self.servo.validate()?;
        self.equilibrium.validate()
    }
}

/// An equilibrium criterion whose stress residual is 1e-3 of a relative step.
pub(crate) fn tight_equilibrium(relative_step: f64) -> EquilibriumCriterion {
    EquilibriumCriterion {
        max_unbalanced_force_ratio: 1e-4,
        max_kinetic_energy_ratio: 1e-10,
        stress_tolerance: (1e-3 * relative_step.abs()).max(1e-9),
        check_interval: 200,
        max_steps: 2_000_000,
    }
}

/// `step` non-zero, finite and smaller in magnitude than `base`.
pub(crate) fn check_step(field: &'static str, step: f64, base: f64) -> Result<(), DemError> {
    if step.is_finite() && step != 0.0 && step.abs() < base {
        Ok(())
    } else {
        Err(DemError::InvalidParameter {
            field,
            value: step,
            allowed: "non-zero and smaller in magnitude than the base stress",
        })
    }
}

/// What [`measure_bulk_modulus`] measured.
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct BulkModulusReport {
    /// `K_s = Δp / ε_v` (Pa), 2D: p = (σ11 + σ22)/2, ε_v the area contraction.
    pub bulk_modulus: f64,
    /// Mean total boundary stress at equilibrium before the step (Pa).
    pub mean_stress_before: f64,
    /// Mean total boundary stress at equilibrium after the step (Pa).
    pub mean_stress_after: f64,
    /// Enclosed area before (m²).
    pub area_before: f64,
    /// Enclosed area after (m²).
    pub area_after: f64,
    /// `ε_v = (A_before − A_after)/A_before`.
    pub volumetric_strain: f64,
    /// Bonds (constant through the measurement).
    pub bonds: usize,
    /// Steps run (both equilibria).
    pub steps: u64,
}

/// Drained 2D bulk modulus of a bonded sample in the ring: mode 1 at `base_stress` to
/// equilibrium, then at `base_stress + stress_step` to equilibrium, `K_s = Δp / ε_v` from
/// the measured mean boundary stresses and ring areas. The sample is left at the second
/// level (clone it to keep the original).
///
/// # Errors
/// [`DemError::NotBonded`] unless [`Simulation::is_bonded`]; validation errors naming the
/// field; [`DemError::NotInEquilibrium`]; [`DemError::Diverged`].
pub fn measure_bulk_modulus(
    simulation: &mut Simulation<Ring>,
    settings: &BulkModulusSettings,
) -> Result<BulkModulusReport, DemError> {
    const PROCEDURE: &str = "measure_bulk_modulus";
    if !simulation.is_bonded() {
        return Err(DemError::NotBonded {
            procedure: PROCEDURE,
        });
    }
    settings.validate()?;
    let level = |stress: f64| CompactionSettings {
        stress,
        servo: settings.servo,
        equilibrium: settings.equilibrium,
        affine_until: 0.0,
    };
    let before = settle(simulation, &level(settings.base_stress), PROCEDURE)?;
    let area_before = simulation.boundary().area();
    let after = settle(
        simulation,
        &level(settings.base_stress + settings.stress_step),
        PROCEDURE,
    )?;
    let area_after = simulation.boundary().area();
    let volumetric_strain = (area_before - area_after) / area_before;
    let (p0, p1) = (before.stress.mean(), after.stress.mean());
    Ok(BulkModulusReport {
        bulk_modulus: (p1 - p0) / volumetric_strain,
        mean_stress_before: p0,
        mean_stress_after: p1,
        area_before,
        area_after,
        volumetric_strain,
        bonds: simulation.contacts().len(),
        steps: before.steps + after.steps,
    })
}
