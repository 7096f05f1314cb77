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
//!   ([`measure_constrained_modulus`]), for Terzaghi's `c_v`.
//!
//! Both read the stress the boundary measured (the total boundary stress, averaged over
//! the last check interval of an equilibrium run), not the servo's target, and the
//! strain from the exact wall geometry; equilibrium is the criterion of
//! [`EquilibriumCriterion`], tightened so its residual is far below the step. The two
//! settings types have the same fields and one private `StressStep` carries their
//! validation and the two-level procedure, so the measurements differ only in what they
//! read at each level.

use serde::{Deserialize, Serialize};

use crate::params::check_positive;
use crate::preparation::{
    CompactionSettings, oedometer_servo, quasi_static_servo, settle, settle_oedometer,
};
use crate::{
    Boundary, DemError, EquilibriumCriterion, EquilibriumReport, ObserverAction, Oedometer, Ring,
    ServoSettings, Simulation,
};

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
        StressStep::for_sample(base_stress, stress_step, |stress| {
            quasi_static_servo(simulation, stress, 1e-2)
        })
        .map(Self::from_step)
    }

    /// Check every field.
    ///
    /// # Errors
    /// [`DemError::InvalidParameter`] naming the field.
    pub fn validate(&self) -> Result<(), DemError> {
        self.step().validate()
    }
}

/// The fields both settings types share — a base stress, a step, the servo for both
/// levels and the equilibrium at each — with the procedure around them.
#[derive(Clone, Copy, Debug)]
struct StressStep {
    base_stress: f64,
    stress_step: f64,
    servo: ServoSettings,
    equilibrium: EquilibriumCriterion,
}

/// One level of a [`StressStep`] at equilibrium: the report of the settle and what the
/// measurement read there.
struct SettledLevel<T> {
    report: EquilibriumReport,
    reading: T,
}

impl StressStep {
    /// The servo `servo_at(base_stress)` and an equilibrium tight against the step;
    /// `base_stress` is checked before the servo is derived from it.
    fn for_sample(
        base_stress: f64,
        stress_step: f64,
        servo_at: impl FnOnce(f64) -> Result<ServoSettings, DemError>,
    ) -> Result<Self, DemError> {
        check_positive("base_stress", base_stress)?;
        let step = Self {
            base_stress,
            stress_step,
            servo: servo_at(base_stress)?,
            equilibrium: tight_equilibrium(stress_step / base_stress),
        };
        step.validate()?;
        Ok(step)
    }

    fn validate(&self) -> Result<(), DemError> {
        check_positive("base_stress", self.base_stress)?;
        check_step("stress_step", self.stress_step, self.base_stress)?;
        self.servo.validate()?;
        self.equilibrium.validate()
    }

    /// The settle settings of the level at `stress` (no affine approach: the sample is
    /// already dense).
    fn level(&self, stress: f64) -> CompactionSettings {
        CompactionSettings {
            stress,
            servo: self.servo,
            equilibrium: self.equilibrium,
            affine_until: 0.0,
        }
    }

    /// Refuse an unbonded sample, validate, then `settle_at` the base stress and at base
    /// plus step, calling `read` at each equilibrium.
    fn measure<B: Boundary, T>(
        &self,
        simulation: &mut Simulation<B>,
        procedure: &'static str,
        settle_at: impl Fn(
            &mut Simulation<B>,
            &CompactionSettings,
            &'static str,
        ) -> Result<EquilibriumReport, DemError>,
        mut read: impl FnMut(&mut Simulation<B>) -> Result<T, DemError>,
    ) -> Result<[SettledLevel<T>; 2], DemError> {
        if !simulation.is_bonded() {
            return Err(DemError::NotBonded { procedure });
        }
        self.validate()?;
        let mut settle_and_read = |stress: f64| -> Result<SettledLevel<T>, DemError> {
            let report = settle_at(simulation, &self.level(stress), procedure)?;
            let reading = read(simulation)?;
            Ok(SettledLevel { report, reading })
        };
        let before = settle_and_read(self.base_stress)?;
        let after = settle_and_read(self.base_stress + self.stress_step)?;
        Ok([before, after])
    }
}

/// Conversions between a public settings type and its [`StressStep`]; the types have
/// the same fields.
macro_rules! stress_step_conversions {
    ($settings:ty) => {
        impl $settings {
            fn from_step(step: StressStep) -> Self {
                let StressStep {
                    base_stress,
                    stress_step,
                    servo,
                    equilibrium,
                } = step;
                Self {
                    base_stress,
                    stress_step,
                    servo,
                    equilibrium,
                }
            }

            fn step(&self) -> StressStep {
                let Self {
                    base_stress,
                    stress_step,
                    servo,
                    equilibrium,
                } = *self;
                StressStep {
                    base_stress,
                    stress_step,
                    servo,
                    equilibrium,
                }
            }
        }
    };
}

stress_step_conversions!(BulkModulusSettings);
stress_step_conversions!(ConstrainedModulusSettings);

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
    let [before, after] =
        settings
            .step()
            .measure(simulation, "measure_bulk_modulus", settle, |sim| {
                Ok(sim.boundary().area())
            })?;
    let (area_before, area_after) = (before.reading, after.reading);
    let volumetric_strain = (area_before - area_after) / area_before;
    let (p0, p1) = (before.report.stress.mean(), after.report.stress.mean());
    Ok(BulkModulusReport {
        bulk_modulus: (p1 - p0) / volumetric_strain,
        mean_stress_before: p0,
        mean_stress_after: p1,
        area_before,
        area_after,
        volumetric_strain,
        bonds: simulation.contacts().len(),
        steps: before.report.steps + after.report.steps,
    })
}

/// Settings of [`measure_constrained_modulus`].
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ConstrainedModulusSettings {
    /// Platen stress before the step (Pa), > 0.
    pub base_stress: f64,
    /// Stress step Δσ (Pa), non-zero (negative: unloading), `|Δσ| < base_stress`.
    pub stress_step: f64,
    /// Platen servo for both levels.
    pub servo: ServoSettings,
    /// Equilibrium at each level.
    pub equilibrium: EquilibriumCriterion,
}

impl ConstrainedModulusSettings {
    /// Settings for `simulation`: the platen servo of [`oedometer_servo`] at
    /// `base_stress` (inertial number 1e-2) and the tight equilibrium of
    /// [`BulkModulusSettings::for_sample`].
    ///
    /// # Errors
    /// [`DemError::InvalidParameter`] naming `base_stress` or `stress_step`.
    pub fn for_sample(
        simulation: &Simulation<Oedometer>,
        base_stress: f64,
        stress_step: f64,
    ) -> Result<Self, DemError> {
        StressStep::for_sample(base_stress, stress_step, |stress| {
            oedometer_servo(simulation, stress, 1e-2)
        })
        .map(Self::from_step)
    }

    /// Check every field.
    ///
    /// # Errors
    /// [`DemError::InvalidParameter`] naming the field.
    pub fn validate(&self) -> Result<(), DemError> {
        self.step().validate()
    }
}

/// What [`measure_constrained_modulus`] measured.
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct ConstrainedModulusReport {
    /// `M = Δσ_p / ε` (Pa): platen stress step over vertical strain.
    pub constrained_modulus: f64,
    /// Platen stress at equilibrium before the step, averaged over the last check
    /// interval (Pa).
    pub platen_stress_before: f64,
    /// Platen stress at equilibrium after the step (Pa).
    pub platen_stress_after: f64,
    /// Side-wall stress before the step, averaged likewise (Pa).
    pub lateral_stress_before: f64,
    /// Side-wall stress after the step (Pa).
    pub lateral_stress_after: f64,
    /// Height before the step, averaged likewise (m).
    pub height_before: f64,
    /// Height after the step (m).
    pub height_after: f64,
    /// Settlement `H_before − H_after` (m).
    pub settlement: f64,
    /// Vertical strain `settlement / H_before`.
    pub vertical_strain: f64,
    /// Bonds (constant through the measurement).
    pub bonds: usize,
    /// Steps run (both equilibria).
    pub steps: u64,
}

/// Platen stress, side-wall stress and height averaged over one more check interval at
/// equilibrium (the servo holds the target; what is left is a small oscillation).
fn average_platen_state(
    simulation: &mut Simulation<Oedometer>,
    criterion: EquilibriumCriterion,
) -> Result<(f64, f64, f64), DemError> {
    let (mut platen, mut lateral, mut height, mut count) = (0.0, 0.0, 0.0, 0u64);
    let mut average = |sim: &Simulation<Oedometer>| {
        platen += sim.boundary().platen_stress();
        lateral += sim.boundary().lateral_stress();
        height += sim.boundary().height();
        count += 1;
        Ok(ObserverAction::Continue)
    };
    simulation.run_with(criterion.check_interval, &mut [&mut average])?;
    let scale = 1.0 / count.max(1) as f64;
    Ok((platen * scale, lateral * scale, height * scale))
}

/// Drained constrained modulus of a bonded sample in the oedometer: the platen servoed
/// to `base_stress`, then to `base_stress + stress_step`, each to equilibrium;
/// `M = Δσ_p / ε` from the platen stresses averaged over the last check interval and the
/// exact platen heights. The sample is left at the second level.
///
/// # Errors
/// [`DemError::NotBonded`] unless [`Simulation::is_bonded`]; validation errors naming the
/// field; [`DemError::NotInEquilibrium`]; [`DemError::Diverged`].
pub fn measure_constrained_modulus(
    simulation: &mut Simulation<Oedometer>,
    settings: &ConstrainedModulusSettings,
) -> Result<ConstrainedModulusReport, DemError> {
    let equilibrium = settings.equilibrium;
    let [before, after] = settings.step().measure(
        simulation,
        "measure_constrained_modulus",
        settle_oedometer,
        |sim| average_platen_state(sim, equilibrium),
    )?;
    let (stress0, lateral0, height_before) = before.reading;
    let (stress1, lateral1, height_after) = after.reading;
    let settlement = height_before - height_after;
    let vertical_strain = settlement / height_before;
    Ok(ConstrainedModulusReport {
        constrained_modulus: (stress1 - stress0) / vertical_strain,
        platen_stress_before: stress0,
        platen_stress_after: stress1,
        lateral_stress_before: lateral0,
        lateral_stress_after: lateral1,
        height_before,
        height_after,
        settlement,
        vertical_strain,
        bonds: simulation.contacts().len(),
        steps: before.report.steps + after.report.steps,
    })
}
