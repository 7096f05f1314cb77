//! Poroelastic validation of the coupled particle–fluid step (issue 11): a bonded, linear
//! elastic skeleton with a fixed contact topology, saturated and coupled through
//! [`PoreFluidCoupling`], must behave as a Biot–Terzaghi continuum.
//!
//! - [`skempton_point`]: an undrained isotropic total-stress step Δσ in the ring under
//!   mode 1; `B = Δū/Δσ` against the 2D prediction `B = (B_f/n)/(K_s + B_f/n)`, with `K_s`
//!   measured by a drained step on a clone of the same bonded sample
//!   ([`measure_bulk_modulus`]) and `n = Σ pore area / ring area`.
//! - [`consolidation`]: the bonded sample in the oedometer, a constant total stress step on
//!   the platen, the platen's pores drained, bottom and sides impermeable; the pores'
//!   pressures binned by height and the platen's settlement against Terzaghi's series with
//!   `c_v = κ / (μ S)`, `S = 1/M + n/B_f` (derived in docs/validation.md), `M` from a
//!   drained oedometric step on a clone ([`measure_constrained_modulus`]) and `κ` from the
//!   fluid crate's [`DarcyTest`] on the same pore network; after the last time factor, the
//!   settlement at the drained end state against `Δσ H/M`.
//!
//! Both compare measured quantities only with closed forms built from other measured
//! quantities; nothing is fitted. What only sets how fast an equilibrium is reached —
//! the servo's integral part, the damping of an undrained step, the viscosity of an
//! undrained run, the conductances on the way to the drained end state — is chosen for
//! speed, since a bonded skeleton and its fluid are linear elastic and their equilibria
//! do not depend on it (docs/validation.md, "Reaching equilibrium quickly"). Invariants: the samples are bonded before any coupling
//! (so the pore topology never changes), every run starts from a drained equilibrium at
//! zero excess pressure, and the fluid balance `Σw + outflow` is checked at every record.

use poredem_dem::{
    BulkModulusSettings, CompactionSettings, ConstrainedModulusSettings, DemParameters,
    EquilibriumCriterion, OEDOMETER_BOTTOM, OEDOMETER_PLATEN, ObserverAction, Oedometer,
    PlatenControl, Ring, RingControl, SampleSpec, ServoSettings, Simulation, Tensor2,
    generate_oedometer_sample, generate_sample, isotropic_compaction, measure_bulk_modulus,
    measure_constrained_modulus, oedometer_compaction, preparation::oedometer_servo,
    preparation::quasi_static_servo, settle, settle_oedometer,
};
use poredem_fluid::terzaghi::{degree_of_consolidation, terzaghi_excess_pressure};
use poredem_fluid::{ConduitLaw, ConduitSize, DarcyTest, FluidParams, SolverOptions};
use poredem_pores::DrainedBoundary;
use serde::{Deserialize, Serialize};

use crate::DriverError;
use crate::coupling::{DrainageCondition, PoreFluidCoupling};

/// Grain density of the samples (kg/m³), the DEM default.
const GRAIN_DENSITY: f64 = 2650.0;

/// Viscosity of the undrained equilibrium runs (Pa·s). An undrained equilibrium does not
/// depend on it, but the run must wait for the pores to equalise the uneven local
/// response of the grains, over the sample's size L in `L² μ S / κ` (S = 1/K + n/B_f,
/// κ ≈ 5e-12 m²). With water's 1e-3 that is ~1.9 ms ≈ 13,000 steps for the 1,000-disc
/// ring at B = 0.2, slower than the grains settle; at 1e-5 it is ~130 steps.
const EQUALISING_VISCOSITY: f64 = 1e-5;

/// Global damping of an undrained Skempton step, as a fraction of the sample's times
/// `sqrt(K_u/K_s)`, `K_u = K_s + B_f/n` the undrained bulk modulus. The bonded skeleton
/// and the fluid are linear elastic, so the equilibrium does not depend on the damping,
/// but the time to reach it does: the slowest modes scale with `sqrt(K_u)`, and the
/// sample's damping overdamps them when the fluid is soft and leaves them ringing when
/// it is stiff. Measured at 1,000 discs (steps to the tight criterion): B = 0.2 took
/// 12,800 steps at 1×, 6,600 at 0.25–0.4×; B = 0.99 took 10,000 at 1×, 2,200 at 4×.
const UNDRAINED_DAMPING: f64 = 0.5;

/// Fraction of the stress step within which the consolidation's platen servo takes its
/// integral part (see [`consolidation`]).
const APPROACH_BAND: f64 = 0.1;

/// The bonded sample: grains, stiffness and the stress it is bonded at.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct BondedSampleSpec {
    /// Number of discs.
    pub particles: usize,
    /// Seed of the sample generator.
    pub seed: u64,
    /// Stiffness number κ = k_n/(σ t).
    pub stiffness_number: f64,
    /// Stress the sample is compacted to, bonded at and loaded from (Pa).
    pub stress: f64,
}

impl Default for BondedSampleSpec {
    /// 400 discs, κ = 1000, 100 kPa (the samples of dem's bonded and oedometer tests).
    fn default() -> Self {
        Self {
            particles: 400,
            seed: 11,
            stiffness_number: 1000.0,
            stress: 1e5,
        }
    }
}

impl BondedSampleSpec {
    /// DEM parameters: defaults with `k_n = κ σ t` and a global damping of 5 % of the
    /// median grain's contact frequency.
    pub fn params(&self) -> DemParameters {
        let mut p = DemParameters::default();
        p.contact.normal_stiffness = self.stiffness_number * self.stress * p.thickness;
        let mass = GRAIN_DENSITY * std::f64::consts::PI * 0.22e-3f64.powi(2) * p.thickness;
        p.global_damping = 0.05 * (p.contact.normal_stiffness / mass).sqrt();
        p
    }

    fn check(&self) -> Result<(), DriverError> {
        let mut problems = Vec::new();
        if self.particles < 50 {
            problems.push(format!(
                "particles = {}: allowed 50 or more",
                self.particles
            ));
        }
        if !(self.stiffness_number.is_finite() && self.stiffness_number > 0.0) {
            problems.push(format!(
                "stiffness_number = {}: allowed finite and > 0",
                self.stiffness_number
            ));
        }
        if !(self.stress.is_finite() && self.stress > 0.0) {
            problems.push(format!("stress = {}: allowed finite and > 0", self.stress));
        }
        invalid("bonded sample", problems)
    }
}

fn invalid(file: &str, problems: Vec<String>) -> Result<(), DriverError> {
    if problems.is_empty() {
        Ok(())
    } else {
        Err(DriverError::InvalidConfig {
            file: file.into(),
            problems,
        })
    }
}

/// A tight equilibrium criterion for a step of relative size `relative_step`: stress within
/// 1e-3 of the step, unbalanced-force ratio 1e-4, kinetic/elastic energy 1e-10.
fn tight(relative_step: f64) -> EquilibriumCriterion {
    EquilibriumCriterion {
        max_unbalanced_force_ratio: 1e-4,
        max_kinetic_energy_ratio: 1e-10,
        stress_tolerance: 1e-3 * relative_step.abs(),
        check_interval: 200,
        max_steps: 2_000_000,
    }
}

/// `servo` without its integral part. A bonded skeleton is linear elastic and does not
/// creep, so a proportional servo alone takes the boundary stress to its target with no
/// steady error, at the loop's own rate `g K/σ`; the integral part, meant for samples
/// that keep deforming, adds a slow mode of its integral time that a tight stress
/// tolerance has to wait out (its error decayed by ~10 % per 200 steps at 1,000 discs).
fn proportional(servo: ServoSettings) -> ServoSettings {
    ServoSettings {
        integral_time: f64::INFINITY,
        ..servo
    }
}

/// Discs compacted isotropically in the ring to `spec.stress` (μ = 0.5), bonded, and
/// settled again tightly at the same stress (drained, no fluid).
///
/// # Errors
/// [`DriverError::InvalidConfig`] for a bad spec; [`DriverError::Dem`] if preparation
/// fails.
pub fn bonded_ring_sample(spec: &BondedSampleSpec) -> Result<Simulation<Ring>, DriverError> {
    spec.check()?;
    let sample = SampleSpec {
        particle_count: spec.particles,
        seed: spec.seed,
        ..SampleSpec::default()
    };
    let mut sim = generate_sample(&sample, &spec.params())?;
    let mut settings = CompactionSettings::for_sample(&sim, spec.stress, 1e-2)?;
    settings.equilibrium.stress_tolerance = 2e-3;
    isotropic_compaction(&mut sim, &settings)?;
    sim.bond_contacts();
    let level = CompactionSettings {
        stress: spec.stress,
        servo: proportional(quasi_static_servo(&sim, spec.stress, 1e-2)?),
        equilibrium: tight(0.01),
        affine_until: 0.0,
    };
    settle(&mut sim, &level, "bonded_ring_sample")?;
    sim.boundary_mut().reset_strain_reference();
    Ok(sim)
}

/// Discs compacted one-dimensionally in an oedometer of height/width `height_to_width` to
/// the platen stress `spec.stress`, bonded, with the global damping quartered (the
/// bonded box relaxes through a slow overdamped mode, see dem's oedometer tests), and
/// settled again tightly at the same stress. The settlement reference is reset.
///
/// # Errors
/// As [`bonded_ring_sample`].
pub fn bonded_oedometer_sample(
    spec: &BondedSampleSpec,
    height_to_width: f64,
) -> Result<Simulation<Oedometer>, DriverError> {
    spec.check()?;
    let sample = SampleSpec {
        particle_count: spec.particles,
        seed: spec.seed,
        ..SampleSpec::default()
    };
    let mut sim = generate_oedometer_sample(&sample, &spec.params(), height_to_width)?;
    let settings = CompactionSettings {
        stress: spec.stress,
        servo: oedometer_servo(&sim, spec.stress, 1e-2)?,
        equilibrium: EquilibriumCriterion {
            stress_tolerance: 2e-3,
            ..EquilibriumCriterion::default()
        },
        affine_until: 0.2,
    };
    oedometer_compaction(&mut sim, &settings)?;
    sim.bond_contacts();
    let mut p = *sim.params();
    p.global_damping *= 0.25;
    sim.set_params(p)?;
    let level = CompactionSettings {
        stress: spec.stress,
        servo: proportional(oedometer_servo(&sim, spec.stress, 1e-2)?),
        equilibrium: tight(0.01),
        affine_until: 0.0,
    };
    settle_oedometer(&mut sim, &level, "bonded_oedometer_sample")?;
    sim.boundary_mut().reset_settlement_reference();
    Ok(sim)
}

/// Fluid parameters for a sample: bulk modulus `bulk_modulus`, viscosity `viscosity`, the
/// DEM's slice thickness and the default 80 µm Hagen–Poiseuille conduits.
fn fluid_params<B: poredem_dem::Boundary>(
    sim: &Simulation<B>,
    bulk_modulus: f64,
    viscosity: f64,
) -> FluidParams {
    FluidParams {
        bulk_modulus,
        viscosity,
        thickness: sim.params().thickness,
        ..FluidParams::default()
    }
}

/// Porosity `n = Σ pore area / area` of the pore network of a coupling.
fn network_porosity(coupling: &PoreFluidCoupling, area: f64) -> f64 {
    coupling.network().pore_areas().iter().sum::<f64>() / area
}

/// Length of the boundary exposed to the pores over the boundary's perimeter (straight
/// segments: an exposed piece is the chord between its end points).
pub fn wetted_fraction<B: poredem_dem::Boundary>(
    coupling: &PoreFluidCoupling,
    sim: &Simulation<B>,
) -> f64 {
    let walls = sim.boundary().walls();
    let perimeter: f64 = (0..walls.segment_count())
        .map(|k| {
            let (a, b) = walls.segment_end_points(k);
            a.distance(b)
        })
        .sum();
    let wetted: f64 = coupling
        .network()
        .exposed_arcs()
        .filter(|a| matches!(a.body, poredem_pores::Body::Segment(_)))
        .map(|a| a.start.distance(a.end))
        .sum();
    wetted / perimeter
}

/// Porosity `n = Σ pore area / ring area` of the bonded ring sample's pore network.
///
/// # Errors
/// As [`PoreFluidCoupling::new`].
pub fn ring_porosity(sample: &Simulation<Ring>) -> Result<f64, DriverError> {
    let mut sim = sample.clone();
    let coupling = closed_coupling(&mut sim, sample, 2.2e9, 1e-3)?;
    Ok(network_porosity(&coupling, sim.boundary().area()))
}

/// A closed (undrained) pore fluid of bulk modulus `bulk_modulus` and viscosity
/// `viscosity` on `sim`, a clone of `sample`, flowing every step.
fn closed_coupling<B: poredem_dem::Boundary>(
    sim: &mut Simulation<B>,
    sample: &Simulation<B>,
    bulk_modulus: f64,
    viscosity: f64,
) -> Result<PoreFluidCoupling, DriverError> {
    PoreFluidCoupling::new(
        sim,
        fluid_params(sample, bulk_modulus, viscosity),
        SolverOptions::default(),
        DrainageCondition::Undrained,
        1,
    )
}

/// The drained 2D bulk modulus K_s of the bonded ring sample (a step of `relative_step`
/// of its stress on a clone).
///
/// # Errors
/// As [`measure_bulk_modulus`].
pub fn drained_bulk_modulus(
    sample: &Simulation<Ring>,
    stress: f64,
    relative_step: f64,
) -> Result<f64, DriverError> {
    let mut sim = sample.clone();
    let mut settings = BulkModulusSettings::for_sample(&sim, stress, relative_step * stress)?;
    settings.servo = proportional(settings.servo);
    Ok(measure_bulk_modulus(&mut sim, &settings)?.bulk_modulus)
}

/// Skempton's 2D prediction `B = (B_f/n)/(K_s + B_f/n)`.
pub fn skempton_prediction(bulk_modulus: f64, fluid_bulk_modulus: f64, porosity: f64) -> f64 {
    let fluid = fluid_bulk_modulus / porosity;
    fluid / (bulk_modulus + fluid)
}

/// The fluid bulk modulus that makes the prediction equal `b`: `B_f = n K_s B/(1 − B)`.
pub fn fluid_bulk_modulus_for(b: f64, bulk_modulus: f64, porosity: f64) -> f64 {
    porosity * bulk_modulus * b / (1.0 - b)
}

/// One undrained isotropic step.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct SkemptonPoint {
    /// Fluid bulk modulus B_f (Pa).
    pub fluid_bulk_modulus: f64,
    /// Porosity n of the pore network before the step.
    pub porosity: f64,
    /// Drained bulk modulus K_s used in the prediction (Pa).
    pub bulk_modulus: f64,
    /// `(B_f/n)/(K_s + B_f/n)`.
    pub predicted: f64,
    /// Exposed fraction β of the ring: the length of the ring facing the pores over its
    /// perimeter. The rest lies under grains and carries the mean pressure of the pores
    /// either side (see [`PoreFluidCoupling`]), so the ring reads `p = p′ + ū`.
    pub wetted_fraction: f64,
    /// λ = ΔΣ(pore area) / Δ(ring area) over the step: below 1 because the grains'
    /// overlaps grow as the sample is compressed (soft-contact solids lose area).
    pub pore_area_ratio: f64,
    /// `λ(B_f/n)/(K_s + λ B_f/n)`: the prediction with the pores' area change λ in place of
    /// the ring's (the continuum's incompressible grains make λ = 1).
    pub predicted_discrete: f64,
    /// `Δū/Δp` measured.
    pub measured: f64,
    /// Change of the mean total boundary stress Δp (Pa), measured.
    pub stress_change: f64,
    /// Change of the area-mean excess pore pressure Δū (Pa).
    pub pressure_change: f64,
    /// Area strain of the ring over the step.
    pub volumetric_strain: f64,
    /// Coupled steps to equilibrium.
    pub steps: u64,
    /// Largest `|Σw + outflow − initial|/initial` seen.
    pub fluid_balance_error: f64,
}

impl SkemptonPoint {
    /// `measured/predicted − 1`.
    pub fn relative_error(&self) -> f64 {
        self.measured / self.predicted - 1.0
    }

    /// `measured/predicted_discrete − 1`.
    pub fn relative_error_discrete(&self) -> f64 {
        self.measured / self.predicted_discrete - 1.0
    }
}

/// Mean total boundary stress `(σ11 + σ22)/2` averaged over `steps` undrained-free DEM
/// steps (no fluid), Pa.
fn averaged_mean_stress(sim: &mut Simulation<Ring>, steps: u64) -> Result<f64, DriverError> {
    let mut sum = Tensor2::ZERO;
    let mut count = 0u32;
    let mut average = |s: &Simulation<Ring>| {
        sum += s.boundary_stress();
        count += 1;
        Ok(ObserverAction::Continue)
    };
    sim.run_with(steps, &mut [&mut average])?;
    Ok(sum.scaled(1.0 / f64::from(count.max(1))).mean())
}

/// Undrained isotropic step of `relative_step · stress` on a clone of the bonded ring
/// `sample` saturated with fluid of bulk modulus `fluid_bulk_modulus`, coupled every step;
/// run under mode 1 until the boundary stress (averaged over 200 steps) is within 1e-3
/// of the step from its target, the unbalanced-force ratio is below 1e-4, the
/// kinetic/elastic energy ratio below 1e-10 and ū changed by less than 1e-4 of the step
/// over the last 200 steps. The servo is that of [`quasi_static_servo`] without its
/// integral part, its gain divided by the undrained/drained stiffness ratio
/// `1 + B_f/(n K_s)`, so the servo loop keeps its stability margin against the stiffer
/// undrained sample; the global damping is `UNDRAINED_DAMPING · sqrt(1 + B_f/(n K_s))`
/// of the sample's, and the viscosity `EQUALISING_VISCOSITY`.
///
/// # Errors
/// [`DriverError::InvalidConfig`] for a step outside (0, 0.5), mechanics and fluid
/// errors, and [`DriverError::Dem`] with `NotInEquilibrium` when 2e6 steps do not reach
/// equilibrium.
pub fn skempton_point(
    sample: &Simulation<Ring>,
    stress: f64,
    bulk_modulus: f64,
    fluid_bulk_modulus: f64,
    relative_step: f64,
) -> Result<SkemptonPoint, DriverError> {
    if !(relative_step > 0.0 && relative_step < 0.5) {
        return Err(DriverError::InvalidConfig {
            file: "skempton".into(),
            problems: vec![format!(
                "relative_step = {relative_step}: allowed in (0, 0.5)"
            )],
        });
    }
    let mut sim = sample.clone();
    let p0 = averaged_mean_stress(&mut sim, 200)?;
    let area0 = sim.boundary().area();
    let mut coupling = closed_coupling(&mut sim, sample, fluid_bulk_modulus, EQUALISING_VISCOSITY)?;
    let porosity = network_porosity(&coupling, area0);
    let pores0: f64 = coupling.network().pore_areas().iter().sum();
    let predicted = skempton_prediction(bulk_modulus, fluid_bulk_modulus, porosity);
    let u0 = coupling.mean_pressure();
    let target = stress * (1.0 + relative_step);
    let stiffening = 1.0 + fluid_bulk_modulus / (porosity * bulk_modulus);
    let mut params = *sim.params();
    params.global_damping *= UNDRAINED_DAMPING * stiffening.sqrt();
    sim.set_params(params)?;
    let mut servo = proportional(quasi_static_servo(&sim, stress, 1e-2)?);
    servo.gain /= stiffening;
    sim.boundary_mut()
        .set_control(RingControl::isotropic(target, servo))?;
    let criterion = tight(relative_step);
    let step = relative_step * stress;
    let (mut steps, mut worst_balance) = (0u64, 0.0f64);
    let mut last_u = u0;
    loop {
        let (mut sum, mut u_sum, mut count) = (Tensor2::ZERO, 0.0, 0u32);
        for _ in 0..criterion.check_interval {
            sim.step_with_contacts(|s| coupling.couple(s))?;
            sum += sim.boundary_stress();
            u_sum += coupling.mean_pressure();
            count += 1;
        }
        steps += criterion.check_interval;
        worst_balance = worst_balance.max(coupling.fluid_balance_error());
        let stress_avg = sum.scaled(1.0 / f64::from(count));
        let error = (stress_avg.xx - target)
            .abs()
            .max((stress_avg.yy - target).abs())
            / target;
        let u = coupling.mean_pressure();
        let measures = sim.equilibrium();
        let settled = error <= criterion.stress_tolerance
            && measures.unbalanced_force_ratio <= criterion.max_unbalanced_force_ratio
            && measures.kinetic_energy_ratio <= criterion.max_kinetic_energy_ratio
            && (u - last_u).abs() <= 1e-4 * step;
        last_u = u;
        if settled {
            let u_mean = u_sum / f64::from(count);
            let beta = wetted_fraction(&coupling, &sim);
            let fluid = fluid_bulk_modulus / porosity;
            let stress_change = stress_avg.mean() - p0;
            let pores1: f64 = coupling.network().pore_areas().iter().sum();
            let lambda = (pores1 - pores0) / (sim.boundary().area() - area0);
            return Ok(SkemptonPoint {
                fluid_bulk_modulus,
                porosity,
                bulk_modulus,
                predicted,
                wetted_fraction: beta,
                pore_area_ratio: lambda,
                predicted_discrete: lambda * fluid / (bulk_modulus + lambda * fluid),
                measured: (u_mean - u0) / stress_change,
                stress_change,
                pressure_change: u_mean - u0,
                volumetric_strain: (area0 - sim.boundary().area()) / area0,
                steps,
                fluid_balance_error: worst_balance,
            });
        }
        if steps >= criterion.max_steps {
            return Err(poredem_dem::DemError::NotInEquilibrium {
                procedure: "skempton_point",
                steps,
                unbalanced_force_ratio: measures.unbalanced_force_ratio,
                kinetic_energy_ratio: measures.kinetic_energy_ratio,
                stress_error: error,
            }
            .into());
        }
    }
}

/// Settings of [`consolidation`].
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct ConsolidationSettings {
    /// Stress the sample is at (Pa).
    pub stress: f64,
    /// Platen stress step Δσ / stress.
    pub relative_step: f64,
    /// Fluid bulk modulus B_f (Pa).
    pub fluid_bulk_modulus: f64,
    /// Consolidation time `H_d²/c_v` wanted (s); the viscosity is chosen to give it.
    pub consolidation_time: f64,
    /// Height bins of the pressure profile.
    pub bins: usize,
    /// Time factors at which the profile and the settlement are recorded (ascending).
    pub time_factors: Vec<f64>,
    /// DEM steps per implicit flow step.
    pub flow_interval: u32,
    /// Steps between rows of the settlement–time series.
    pub series_interval: u64,
    /// After the last time factor the conductances are multiplied by this (≥ 1) and the
    /// run continues to the drained end state, where the final settlement is read.
    pub tail_conductance_factor: f64,
    /// The drained end state: the undrained pores' mean excess pressure within this
    /// fraction of u0 and the platen stress within it of the step from its target.
    pub tail_pressure_tolerance: f64,
}

impl Default for ConsolidationSettings {
    /// 100 kPa, a 1 % step, B_f = 20 MPa (about 2.5 n M on the 400-disc box: u0 ≈ 0.72 Δσ),
    /// `H_d²/c_v = 0.05 s`, 6 bins, T_v = 0.05, 0.1, 0.2, 0.5, 1.0, then conductances ×10
    /// to the drained end state (mean excess pressure within 1e-3 of u0).
    fn default() -> Self {
        Self {
            stress: 1e5,
            relative_step: 0.01,
            fluid_bulk_modulus: 2e7,
            consolidation_time: 0.05,
            bins: 6,
            time_factors: vec![0.05, 0.1, 0.2, 0.5, 1.0],
            flow_interval: 1,
            series_interval: 100,
            tail_conductance_factor: 10.0,
            tail_pressure_tolerance: 1e-3,
        }
    }
}

impl ConsolidationSettings {
    fn check(&self) -> Result<(), DriverError> {
        let mut problems = Vec::new();
        if !(self.stress.is_finite() && self.stress > 0.0) {
            problems.push(format!("stress = {}: allowed finite and > 0", self.stress));
        }
        if !(self.relative_step > 0.0 && self.relative_step < 0.5) {
            problems.push(format!(
                "relative_step = {}: allowed in (0, 0.5)",
                self.relative_step
            ));
        }
        for (name, v) in [
            ("fluid_bulk_modulus", self.fluid_bulk_modulus),
            ("consolidation_time", self.consolidation_time),
        ] {
            if !(v.is_finite() && v > 0.0) {
                problems.push(format!("{name} = {v}: allowed finite and > 0"));
            }
        }
        if self.bins == 0 {
            problems.push("bins = 0: allowed 1 or more".into());
        }
        if self.time_factors.is_empty()
            || self.time_factors.windows(2).any(|w| w[1] <= w[0])
            || self
                .time_factors
                .iter()
                .any(|t| !(t.is_finite() && *t > 0.0))
        {
            problems.push(format!(
                "time_factors = {:?}: allowed a non-empty ascending list of positive values",
                self.time_factors
            ));
        }
        if self.flow_interval == 0 {
            problems.push("flow_interval = 0: allowed 1 or more".into());
        }
        if self.series_interval == 0 {
            problems.push("series_interval = 0: allowed 1 or more".into());
        }
        if !(self.tail_conductance_factor.is_finite() && self.tail_conductance_factor >= 1.0) {
            problems.push(format!(
                "tail_conductance_factor = {}: allowed finite and ≥ 1",
                self.tail_conductance_factor
            ));
        }
        if !(self.tail_pressure_tolerance > 0.0 && self.tail_pressure_tolerance < 1.0) {
            problems.push(format!(
                "tail_pressure_tolerance = {}: allowed in (0, 1)",
                self.tail_pressure_tolerance
            ));
        }
        invalid("consolidation", problems)
    }
}

/// The measured quantities that define the Terzaghi comparison.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct ConsolidationScale {
    /// Drained constrained modulus M (Pa).
    pub constrained_modulus: f64,
    /// Porosity n: Σ undrained pore area / (W · H_d).
    pub porosity: f64,
    /// Intrinsic permeability κ of the Darcy test between the platen and bottom pores,
    /// at unit viscosity's conductances (m², independent of μ).
    pub permeability: f64,
    /// Viscosity μ giving the wanted consolidation time (Pa·s).
    pub viscosity: f64,
    /// Storage `S = 1/M + n/B_f` (1/Pa).
    pub storage: f64,
    /// `c_v = κ/(μ S)` (m²/s).
    pub consolidation_coefficient: f64,
    /// Drainage length H_d: mean centroid height of the drained pores above the bottom
    /// wall (m).
    pub drainage_length: f64,
    /// Box height H at the start (m).
    pub height: f64,
    /// Box width W (m).
    pub width: f64,
    /// Initial excess pressure u0 (Pa), measured: the rise of the undrained pores' area-mean
    /// pressure under the same platen step on an undrained clone, at equilibrium
    /// ([`undrained_oedometer_response`]). The series and the settlement use it.
    pub initial_pressure: f64,
    /// The continuum's undrained response `Δσ (B_f/n)/(M + B_f/n)` (Pa), for comparison.
    pub continuum_initial_pressure: f64,
    /// Coupled steps the undrained clone took to equilibrium.
    pub undrained_steps: u64,
    /// Stress step Δσ (Pa).
    pub stress_step: f64,
}

/// One record of the profile at a requested time factor.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct ProfileRecord {
    /// Time factor reached (≥ the requested one, by less than one step).
    pub time_factor: f64,
    /// Bin centres as depth below the drained level over H_d.
    pub depth: Vec<f64>,
    /// Area-mean excess pressure of the pores in each bin over u0.
    pub measured: Vec<f64>,
    /// Area-mean Terzaghi pressure at the same pores' depths over u0.
    pub terzaghi: Vec<f64>,
    /// Settlement since the load was applied (m).
    pub settlement: f64,
    /// Terzaghi's settlement `H (Δσ − u0 + u0 U(T_v)) / M` (m).
    pub terzaghi_settlement: f64,
}

impl ProfileRecord {
    /// Largest `|measured − terzaghi|` over the bins, in units of u0.
    pub fn worst_pressure_error(&self) -> f64 {
        self.measured
            .iter()
            .zip(&self.terzaghi)
            .map(|(a, b)| (a - b).abs())
            .fold(0.0, f64::max)
    }
}

/// One row of the settlement–time series.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct SeriesRow {
    /// Time since the load was applied (s).
    pub time: f64,
    /// Time factor.
    pub time_factor: f64,
    /// Platen settlement since the load (m).
    pub settlement: f64,
    /// Terzaghi's settlement (m).
    pub terzaghi_settlement: f64,
    /// Area-mean excess pressure of the undrained pores (Pa).
    pub mean_pressure: f64,
    /// Platen total stress (Pa).
    pub platen_stress: f64,
}

/// What [`consolidation`] measured.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct ConsolidationResult {
    /// The comparison's measured scale.
    pub scale: ConsolidationScale,
    /// Profiles at the requested time factors.
    pub profiles: Vec<ProfileRecord>,
    /// Settlement–time series.
    pub series: Vec<SeriesRow>,
    /// Time factor at which the platen stress first came within 1 % of the step from its
    /// target: the servo's ramp, which must be small against the time factors compared.
    pub ramp_time_factor: f64,
    /// Largest `|Σw + outflow − initial|/initial` seen.
    pub fluid_balance_error: f64,
    /// Coupled steps run up to the last time factor.
    pub steps: u64,
    /// Coupled steps from there to the drained end state, conductances multiplied by
    /// [`ConsolidationSettings::tail_conductance_factor`].
    pub tail_steps: u64,
    /// Platen settlement at the drained end state (m): against `Δσ H/M`.
    pub final_settlement: f64,
    /// Mean excess pressure of the undrained pores there (Pa).
    pub final_mean_pressure: f64,
}

/// The undrained response of the bonded oedometer to a platen step.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct UndrainedResponse {
    /// Change of the platen's total stress, averaged over the last check interval (Pa).
    pub stress_change: f64,
    /// Change of the area-mean excess pressure of all pores (Pa).
    pub pressure_change: f64,
    /// Coupled steps to equilibrium.
    pub steps: u64,
    /// Largest `|Σw + outflow − initial|/initial` seen.
    pub fluid_balance_error: f64,
}

/// The platen step of `settings` on an undrained clone of the bonded oedometer `sample`
/// (no pore drained), coupled every step, run until the platen stress (averaged over 200
/// steps) is within 1e-3 of the step from its target, the unbalanced-force ratio is below
/// 1e-4, the kinetic/elastic energy ratio below 1e-10 and ū changed by less than 1e-4 of
/// the step over the last 200 steps: the initial condition of consolidation, measured.
/// The servo is [`oedometer_servo`]'s without its integral part, its gain divided by
/// `1 + B_f/(n M)`; the viscosity is `EQUALISING_VISCOSITY`.
///
/// # Errors
/// [`DriverError::InvalidConfig`] for bad settings; mechanics and fluid errors;
/// [`DriverError::Dem`] with `NotInEquilibrium` after 2e6 steps.
pub fn undrained_oedometer_response(
    sample: &Simulation<Oedometer>,
    settings: &ConsolidationSettings,
    constrained_modulus: f64,
    porosity: f64,
) -> Result<UndrainedResponse, DriverError> {
    settings.check()?;
    let mut sim = sample.clone();
    let b_f = settings.fluid_bulk_modulus;
    let mut coupling = closed_coupling(&mut sim, sample, b_f, EQUALISING_VISCOSITY)?;
    let step = settings.relative_step * settings.stress;
    let target = settings.stress + step;
    let mut servo = proportional(oedometer_servo(&sim, settings.stress, 1e-2)?);
    servo.gain /= 1.0 + b_f / (porosity * constrained_modulus);
    let criterion = tight(settings.relative_step);
    let (mut p0, mut u0) = (0.0, 0.0);
    for _ in 0..criterion.check_interval {
        sim.step_with_contacts(|s| coupling.couple(s))?;
        p0 += sim.boundary().platen_stress();
        u0 += coupling.mean_pressure();
    }
    p0 /= criterion.check_interval as f64;
    u0 /= criterion.check_interval as f64;
    sim.boundary_mut().set_control(PlatenControl::StressServo {
        stress: target,
        servo,
    })?;
    let (mut steps, mut worst_balance, mut last_u) = (0u64, 0.0f64, u0);
    loop {
        let (mut stress_sum, mut u_sum) = (0.0, 0.0);
        for _ in 0..criterion.check_interval {
            sim.step_with_contacts(|s| coupling.couple(s))?;
            stress_sum += sim.boundary().platen_stress();
            u_sum += coupling.mean_pressure();
        }
        steps += criterion.check_interval;
        worst_balance = worst_balance.max(coupling.fluid_balance_error());
        let n = criterion.check_interval as f64;
        let stress = stress_sum / n;
        let error = (stress - target).abs() / target;
        let u = coupling.mean_pressure();
        let measures = sim.equilibrium();
        if error <= criterion.stress_tolerance
            && measures.unbalanced_force_ratio <= criterion.max_unbalanced_force_ratio
            && measures.kinetic_energy_ratio <= criterion.max_kinetic_energy_ratio
            && (u - last_u).abs() <= 1e-4 * step
        {
            return Ok(UndrainedResponse {
                stress_change: stress - p0,
                pressure_change: u_sum / n - u0,
                steps,
                fluid_balance_error: worst_balance,
            });
        }
        last_u = u;
        if steps >= criterion.max_steps {
            return Err(poredem_dem::DemError::NotInEquilibrium {
                procedure: "undrained_oedometer_response",
                steps,
                unbalanced_force_ratio: measures.unbalanced_force_ratio,
                kinetic_energy_ratio: measures.kinetic_energy_ratio,
                stress_error: error,
            }
            .into());
        }
    }
}

/// Constant total stress step on the platen of a clone of the bonded oedometer `sample`,
/// the platen's pores drained, bottom and sides impermeable; see the module docs. The
/// scale is measured first: M by a drained step of the same size on another clone, n and
/// κ on the coupled pore network (the Darcy test between the platen and bottom pores,
/// over the distance between their mean centroid heights), then the viscosity is set to
/// `μ = κ T_c / (S H_d²)` for the wanted `T_c = H_d²/c_v`. The platen servo's gain is
/// [`oedometer_servo`]'s divided by the undrained/drained ratio `1 + B_f/(n M)`; it runs
/// without its integral part until the platen stress is within `APPROACH_BAND` of the
/// step from its target. After the last time factor the conductances are multiplied by
/// `tail_conductance_factor` and the run continues to the drained end state, where the
/// final settlement is read.
///
/// # Errors
/// [`DriverError::InvalidConfig`] for bad settings; mechanics and fluid errors;
/// [`DriverError::Dem`] with `NotInEquilibrium` if the end state is not reached in ten
/// times the steps to the last time factor.
pub fn consolidation(
    sample: &Simulation<Oedometer>,
    settings: &ConsolidationSettings,
) -> Result<ConsolidationResult, DriverError> {
    settings.check()?;
    let stress_step = settings.relative_step * settings.stress;
    let constrained_modulus = {
        let mut sim = sample.clone();
        let mut m = ConstrainedModulusSettings::for_sample(&sim, settings.stress, stress_step)?;
        m.servo = proportional(m.servo);
        measure_constrained_modulus(&mut sim, &m)?.constrained_modulus
    };
    let mut sim = sample.clone();
    sim.boundary_mut().reset_settlement_reference();
    // A provisional viscosity; the real one is set once κ is known (the network does not
    // depend on it).
    let mut coupling = PoreFluidCoupling::new(
        &mut sim,
        fluid_params(sample, settings.fluid_bulk_modulus, 1e-3),
        SolverOptions::default(),
        DrainageCondition::Segments(vec![OEDOMETER_PLATEN as u32]),
        settings.flow_interval,
    )?;
    let network = coupling.fluid().network().clone();
    let drained = network.drained();
    let bottom = coupling
        .network()
        .drained_pores(&[DrainedBoundary::Segments(vec![OEDOMETER_BOTTOM as u32])]);
    let mean_height = |flags: &[bool]| {
        let (sum, count) = network
            .centroids()
            .iter()
            .zip(flags)
            .filter(|(_, f)| **f)
            .fold((0.0, 0usize), |(s, c), (p, _)| (s + p.y, c + 1));
        sum / count.max(1) as f64
    };
    let base = sim.boundary().lower_left().y;
    let drained_level = mean_height(drained);
    let drainage_length = drained_level - base;
    let width = sim.boundary().width();
    let inlet: Vec<usize> = (0..network.n_pores()).filter(|&j| drained[j]).collect();
    let outlet: Vec<usize> = (0..network.n_pores())
        .filter(|&j| bottom[j] && !drained[j])
        .collect();
    let darcy = DarcyTest::new(
        inlet,
        outlet,
        1e3,
        width,
        drained_level - mean_height(&bottom),
        sample.params().thickness,
        1.0,
    )
    .run_on_network(&network, &FluidParams::default().conduit_law)?;
    let permeability = darcy.intrinsic_permeability;
    let undrained_area: f64 = network
        .areas()
        .iter()
        .zip(drained)
        .filter(|(_, d)| !**d)
        .map(|(a, _)| a)
        .sum();
    let porosity = undrained_area / (width * drainage_length);
    let b_f = settings.fluid_bulk_modulus;
    let storage = 1.0 / constrained_modulus + porosity / b_f;
    let viscosity =
        permeability * settings.consolidation_time / (storage * drainage_length.powi(2));
    let consolidation_coefficient = permeability / (viscosity * storage);
    let fluid = b_f / porosity;
    let undrained = undrained_oedometer_response(sample, settings, constrained_modulus, porosity)?;
    let scale = ConsolidationScale {
        constrained_modulus,
        porosity,
        permeability,
        viscosity,
        storage,
        consolidation_coefficient,
        drainage_length,
        height: sim.boundary().height(),
        width,
        initial_pressure: undrained.pressure_change,
        continuum_initial_pressure: stress_step * fluid / (constrained_modulus + fluid),
        undrained_steps: undrained.steps,
        stress_step,
    };
    // Rebuild the coupling with the chosen viscosity (same state, same network).
    coupling = PoreFluidCoupling::new(
        &mut sim,
        fluid_params(sample, b_f, viscosity),
        SolverOptions::default(),
        DrainageCondition::Segments(vec![OEDOMETER_PLATEN as u32]),
        settings.flow_interval,
    )?;
    let mut servo: ServoSettings = oedometer_servo(&sim, settings.stress, 1e-2)?;
    servo.gain /= 1.0 + fluid / constrained_modulus;
    let target = settings.stress + stress_step;
    // The platen approaches the new stress under the proportional servo alone and takes
    // the integral part only within APPROACH_BAND of the step: integrated over the ramp,
    // the integral winds up and overshoots, which showed as pressures 4–7 % above u0 at
    // T_v = 0.005–0.02 (1,000 discs). Past the ramp the integral removes the servo's lag
    // `ε̇/g` while the sample settles.
    sim.boundary_mut().set_control(PlatenControl::StressServo {
        stress: target,
        servo: proportional(servo),
    })?;
    let mut integral_on = false;
    let start = sim.time();
    let time_factor_of = |t: f64| (t - start) / settings.consolidation_time;
    let terzaghi_settlement = |tv: f64| -> Result<f64, DriverError> {
        let u0 = scale.initial_pressure;
        Ok(
            scale.height * (stress_step - u0 + u0 * degree_of_consolidation(tv)?)
                / constrained_modulus,
        )
    };
    let end = *settings.time_factors.last().unwrap_or(&1.0);
    let mut result = ConsolidationResult {
        scale,
        profiles: Vec::new(),
        series: Vec::new(),
        ramp_time_factor: f64::NAN,
        fluid_balance_error: 0.0,
        steps: 0,
        tail_steps: 0,
        final_settlement: f64::NAN,
        final_mean_pressure: f64::NAN,
    };
    let mut next = 0usize;
    while next < settings.time_factors.len() {
        sim.step_with_contacts(|s| coupling.couple(s))?;
        result.steps += 1;
        let tv = time_factor_of(sim.time());
        let platen = sim.boundary().platen_stress();
        if !integral_on && (platen - target).abs() < APPROACH_BAND * stress_step {
            integral_on = true;
            sim.boundary_mut().set_control(PlatenControl::StressServo {
                stress: target,
                servo,
            })?;
        }
        if result.ramp_time_factor.is_nan() && (platen - target).abs() < 0.01 * stress_step {
            result.ramp_time_factor = tv;
        }
        if result.steps.is_multiple_of(settings.series_interval) {
            result.fluid_balance_error = result
                .fluid_balance_error
                .max(coupling.fluid_balance_error());
            result.series.push(SeriesRow {
                time: sim.time() - start,
                time_factor: tv,
                settlement: sim.boundary().settlement(),
                terzaghi_settlement: terzaghi_settlement(tv)?,
                mean_pressure: undrained_mean_pressure(&coupling),
                platen_stress: platen,
            });
        }
        if tv >= settings.time_factors[next] {
            result.fluid_balance_error = result
                .fluid_balance_error
                .max(coupling.fluid_balance_error());
            let mut record = profile(&coupling, &scale, base, settings.bins, tv)?;
            record.settlement = sim.boundary().settlement();
            record.terzaghi_settlement = terzaghi_settlement(tv)?;
            result.profiles.push(record);
            next += 1;
        }
        if tv > 10.0 * end {
            break;
        }
    }
    // The drained end state does not depend on how fast the fluid leaves: wider conduits
    // take the same coupled system there in 1/factor of the steps.
    let law = scaled_conduit_law(
        &coupling.fluid().params().conduit_law,
        settings.tail_conductance_factor,
    );
    coupling.set_conduit_law(law)?;
    let tolerance = settings.tail_pressure_tolerance * result.scale.initial_pressure;
    let budget = 10 * result.steps.max(1);
    loop {
        for _ in 0..settings.series_interval {
            sim.step_with_contacts(|s| coupling.couple(s))?;
        }
        result.tail_steps += settings.series_interval;
        result.fluid_balance_error = result
            .fluid_balance_error
            .max(coupling.fluid_balance_error());
        let u = undrained_mean_pressure(&coupling);
        let platen = sim.boundary().platen_stress();
        if u.abs() <= tolerance
            && (platen - target).abs() <= settings.tail_pressure_tolerance * stress_step
        {
            result.final_settlement = sim.boundary().settlement();
            result.final_mean_pressure = u;
            return Ok(result);
        }
        if result.tail_steps >= budget {
            return Err(poredem_dem::DemError::NotInEquilibrium {
                procedure: "consolidation (drained end state)",
                steps: result.tail_steps,
                unbalanced_force_ratio: f64::NAN,
                kinetic_energy_ratio: f64::NAN,
                stress_error: (platen - target).abs() / target,
            }
            .into());
        }
    }
}

/// `law` with every conduit's conductance multiplied by `factor` (pipes: diameter by
/// `factor^¼`; slits: aperture by `factor^⅓`).
fn scaled_conduit_law(law: &ConduitLaw, factor: f64) -> ConduitLaw {
    let scale = |size: &ConduitSize, power: f64| match size {
        ConduitSize::Uniform(d) => ConduitSize::Uniform(d * factor.powf(power)),
        ConduitSize::PerConduit(d) => {
            ConduitSize::PerConduit(d.iter().map(|d| d * factor.powf(power)).collect())
        }
    };
    match law {
        ConduitLaw::Pipe { diameter } => ConduitLaw::Pipe {
            diameter: scale(diameter, 0.25),
        },
        ConduitLaw::Slit { aperture, width } => ConduitLaw::Slit {
            aperture: scale(aperture, 1.0 / 3.0),
            width: *width,
        },
    }
}

/// Area-mean excess pressure of the undrained pores (Pa).
fn undrained_mean_pressure(coupling: &PoreFluidCoupling) -> f64 {
    let fluid = coupling.fluid();
    let network = fluid.network();
    let u = fluid.pressures();
    let (num, den) = network
        .areas()
        .iter()
        .zip(network.drained())
        .zip(&u)
        .filter(|((_, d), _)| !**d)
        .fold((0.0, 0.0), |(n, d), ((a, _), u)| (n + a * u, d + a));
    num / den.max(f64::MIN_POSITIVE)
}

/// The pressures of the undrained pores binned by depth below the drained level, with
/// Terzaghi's series at the same pores' depths, both area-weighted, over u0.
fn profile(
    coupling: &PoreFluidCoupling,
    scale: &ConsolidationScale,
    base: f64,
    bins: usize,
    time_factor: f64,
) -> Result<ProfileRecord, DriverError> {
    let fluid = coupling.fluid();
    let network = fluid.network();
    let u = fluid.pressures();
    let h_d = scale.drainage_length;
    let top = base + h_d;
    let mut sums = vec![(0.0, 0.0, 0.0, 0.0); bins];
    for (j, centroid) in network.centroids().iter().enumerate() {
        if network.drained()[j] {
            continue;
        }
        let depth = (top - centroid.y).clamp(0.0, h_d);
        let bin = ((depth / h_d * bins as f64) as usize).min(bins - 1);
        let area = network.areas()[j];
        let theory = terzaghi_excess_pressure(scale.initial_pressure, depth, h_d, time_factor)?;
        let s = &mut sums[bin];
        s.0 += area;
        s.1 += area * u[j];
        s.2 += area * theory;
        s.3 += area * depth;
    }
    let u0 = scale.initial_pressure;
    let kept: Vec<_> = sums.into_iter().filter(|s| s.0 > 0.0).collect();
    Ok(ProfileRecord {
        time_factor,
        depth: kept.iter().map(|s| s.3 / s.0 / h_d).collect(),
        measured: kept.iter().map(|s| s.1 / s.0 / u0).collect(),
        terzaghi: kept.iter().map(|s| s.2 / s.0 / u0).collect(),
        settlement: 0.0,
        terzaghi_settlement: 0.0,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn scaled_conduit_law_multiplies_every_conductance_by_the_factor() {
        let lengths = [1e-4, 3e-4, 7e-4];
        let laws = [
            ConduitLaw::pipe(80e-6),
            ConduitLaw::Pipe {
                diameter: ConduitSize::PerConduit(vec![40e-6, 80e-6, 120e-6]),
            },
            ConduitLaw::slit(20e-6, 1e-3),
        ];
        for law in laws {
            let before = law.conductances(lengths.iter().copied(), 1e-3).unwrap();
            let after = scaled_conduit_law(&law, 10.0)
                .conductances(lengths.iter().copied(), 1e-3)
                .unwrap();
            for (a, b) in before.iter().zip(&after) {
                assert!((b / a / 10.0 - 1.0).abs() < 1e-12, "{law:?}: {a} {b}");
            }
        }
    }

    #[test]
    fn consolidation_settings_name_a_bad_tail() {
        for (settings, field) in [
            (
                ConsolidationSettings {
                    tail_conductance_factor: 0.5,
                    ..ConsolidationSettings::default()
                },
                "tail_conductance_factor",
            ),
            (
                ConsolidationSettings {
                    tail_pressure_tolerance: 0.0,
                    ..ConsolidationSettings::default()
                },
                "tail_pressure_tolerance",
            ),
        ] {
            match settings.check() {
                Err(DriverError::InvalidConfig { problems, .. }) => {
                    assert!(
                        problems.iter().any(|p| p.starts_with(field)),
                        "{problems:?}"
                    );
                }
                other => panic!("{field}: {other:?}"),
            }
        }
    }
}
