//! Drained biaxial compression (mode 3, no fluid): vertical strain at a constant rate,
//! lateral total stress servoed at the confining stress, to large strain, recorded as a
//! time series of the soil-mechanics quantities (SPEC §1, §7).
//!
//! Conventions: strains and stresses compression positive; ε_a = vertical strain, ε_v =
//! area contraction, both from the ring map since the start of shearing; q = (σ1 − σ2)/2
//! from the total boundary stress (σ1 vertical), p' = (σ'1 + σ'2)/2 from the contacts
//! (eq 3.50); e, γ, n_f as in [`crate::Simulation`].

use serde::{Deserialize, Serialize};

use crate::params::check_positive;
use crate::preparation::quasi_static_servo;
use crate::{AntiWindup, DemError, Ring, RingControl, ServoSettings, Simulation, Tensor2};

/// Settings of [`drained_biaxial`].
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct BiaxialSettings {
    /// Lateral total stress σ11 held by the servo (Pa), > 0.
    pub confining_stress: f64,
    /// Vertical compression rate ε̇_22 (1/s), > 0.
    pub axial_strain_rate: f64,
    /// Stop at this axial strain, in (0, 1).
    pub final_axial_strain: f64,
    /// Record every this much axial strain, > 0.
    pub record_strain_interval: f64,
    /// Servo of the lateral stress.
    pub servo: ServoSettings,
}

impl BiaxialSettings {
    /// Quasi-static settings for a sample: rate `ε̇ = I / (D50 sqrt(ρ/σ_c))` from the
    /// inertial number `inertial_number` (SPEC §9 default 1e-3), the servo of
    /// [`quasi_static_servo`] with its cap raised to 4 ε̇ so the lateral wall can follow
    /// dilation, and 200 records over the run.
    ///
    /// The lateral servo integrates by [`AntiWindup::Saturation`]: it starts at its target
    /// and must follow the sample's lateral strain rate, about −ε̇ when undrained, which is
    /// more than `0.5 g` in large samples (the gain falls as one over the ring's
    /// circumference). With the error-band rule, a start-up overshoot past 50 % left such a
    /// servo proportional only, holding σ11 at `(1 + ε̇/g) σ_c` to the end.
    ///
    /// # Errors
    /// [`DemError::InvalidParameter`] naming the field.
    pub fn quasi_static(
        simulation: &Simulation<Ring>,
        confining_stress: f64,
        inertial_number: f64,
        final_axial_strain: f64,
    ) -> Result<Self, DemError> {
        let mut servo = quasi_static_servo(simulation, confining_stress, inertial_number)?;
        let axial_strain_rate = servo.max_strain_rate;
        servo.max_strain_rate *= 4.0;
        servo.anti_windup = AntiWindup::Saturation;
        let settings = Self {
            confining_stress,
            axial_strain_rate,
            final_axial_strain,
            record_strain_interval: final_axial_strain / 200.0,
            servo,
        };
        settings.validate()?;
        Ok(settings)
    }

    /// Check every field.
    ///
    /// # Errors
    /// [`DemError::InvalidParameter`] naming the field.
    pub fn validate(&self) -> Result<(), DemError> {
        check_positive("biaxial.confining_stress", self.confining_stress)?;
        check_positive("biaxial.axial_strain_rate", self.axial_strain_rate)?;
        crate::params::check_unit_open("biaxial.final_axial_strain", self.final_axial_strain)?;
        check_positive(
            "biaxial.record_strain_interval",
            self.record_strain_interval,
        )?;
        self.servo.validate()
    }
}

/// One row of the biaxial time series.
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct BiaxialRecord {
    /// Step number.
    pub step: u64,
    /// Simulated time since the start of shearing (s).
    pub time: f64,
    /// Axial (vertical) strain ε_a.
    pub axial_strain: f64,
    /// Volumetric strain ε_v (contraction positive).
    pub volumetric_strain: f64,
    /// Vertical total stress σ1 (Pa), averaged over the record interval.
    pub vertical_stress: f64,
    /// Lateral total stress σ2 (Pa), averaged over the record interval.
    pub lateral_stress: f64,
    /// q = (σ1 − σ2)/2 (Pa).
    pub deviator_stress: f64,
    /// p' = (σ'1 + σ'2)/2 from the contacts (Pa).
    pub mean_effective_stress: f64,
    /// Void ratio e.
    pub void_ratio: f64,
    /// Coordination number γ = 2M/N.
    pub gamma: f64,
    /// γ without floaters.
    pub gamma_without_floaters: f64,
    /// Floaters n_f.
    pub floaters: usize,
    /// Unbalanced-force ratio.
    pub unbalanced_force_ratio: f64,
    /// Kinetic energy (J).
    pub kinetic_energy: f64,
}

/// Shear a prepared sample in drained biaxial compression (mode 3) to
/// `settings.final_axial_strain`, recording every `record_strain_interval` of axial
/// strain (and once at the start). Strains count from the start of this call.
///
/// # Errors
/// Validation errors naming the field; [`DemError::Diverged`].
pub fn drained_biaxial(
    simulation: &mut Simulation<Ring>,
    settings: &BiaxialSettings,
) -> Result<Vec<BiaxialRecord>, DemError> {
    settings.validate()?;
    simulation.boundary_mut().reset_strain_reference();
    simulation
        .boundary_mut()
        .set_control(RingControl::Biaxial {
            vertical_rate: settings.axial_strain_rate,
            lateral_stress: settings.confining_stress,
            servo: settings.servo,
        })?;
    let start_time = simulation.time();
    let mut records = vec![record(simulation, simulation.boundary_stress(), start_time)];
    let mut next = settings.record_strain_interval;
    let mut sum = Tensor2::ZERO;
    let mut count = 0u32;
    while simulation.boundary().strain().vertical < settings.final_axial_strain {
        simulation.step()?;
        sum += simulation.boundary_stress();
        count += 1;
        if simulation.boundary().strain().vertical >= next {
            let mean = sum.scaled(1.0 / f64::from(count));
            records.push(record(simulation, mean, start_time));
            sum = Tensor2::ZERO;
            count = 0;
            next += settings.record_strain_interval;
        }
    }
    Ok(records)
}

fn record(simulation: &Simulation<Ring>, stress: Tensor2, start_time: f64) -> BiaxialRecord {
    let strain = simulation.boundary().strain();
    let coordination = simulation.coordination();
    let equilibrium = simulation.equilibrium();
    BiaxialRecord {
        step: simulation.step_count(),
        time: simulation.time() - start_time,
        axial_strain: strain.vertical,
        volumetric_strain: strain.volumetric,
        vertical_stress: stress.yy,
        lateral_stress: stress.xx,
        deviator_stress: stress.deviator(),
        mean_effective_stress: simulation.contact_stress().mean(),
        void_ratio: simulation.void_ratio().unwrap_or(f64::NAN),
        gamma: coordination.gamma,
        gamma_without_floaters: coordination.gamma_without_floaters,
        floaters: coordination.floaters,
        unbalanced_force_ratio: equilibrium.unbalanced_force_ratio,
        kinetic_energy: equilibrium.kinetic_energy,
    }
}
