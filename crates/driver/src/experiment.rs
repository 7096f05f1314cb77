//! Experiments: sample preparation and the shearing tests (undrained with the pore fluid,
//! constant-volume, drained), recorded as time series (SPEC §7).
//!
//! Owns the translation of a validated [`RunConfig`] into the crates' settings and the
//! shearing loop: which boundary mode, how the walls start (at full rate, or ramped up
//! from rest with the lateral servo's integral following), when the fluid is coupled,
//! when a row is recorded.
//! Invariants: strains count from the start of shearing; each row's stresses are averages
//! over the steps since the previous row (the boundary stress of a single step is noisy);
//! every row's values are finite, or the run stops with a diagnosis ([`crate::guard`]).

use poredem_dem::{
    BiaxialSettings, CompactionSettings, ContactDamping, DemParameters, FloaterRemoval, Gradation,
    MoistTampingSettings, PluviationSettings, Recompaction, Ring, RingControl, SampleSpec,
    Simulation, Tensor2, generate_sample, isotropic_compaction, moist_tamping, pluviation,
    wave_crossing_time,
};
use poredem_fluid::{ConduitLaw, FluidParams, SolverOptions};
use poredem_micro::{AnalysisConfig, Analyzer, Assembly, ContactRecord, Descriptors};
use serde::{Deserialize, Serialize};

use crate::DriverError;
use crate::config::{
    ConduitLawKind, Drainage, ExperimentKind, FloaterRemoval as ConfigRemoval, Preparation,
    RunConfig, TampingRecompaction,
};
use crate::coupling::{DrainageCondition, PoreFluidCoupling};
use crate::scaling::Scaling;

/// What the preparation produced.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct PreparedSample {
    /// Particles after floater removal.
    pub particles: usize,
    /// Floaters removed by moist tamping.
    pub floaters_removed: usize,
    /// Void ratio e at the end.
    pub void_ratio: f64,
    /// Coordination number γ at the end.
    pub gamma: f64,
    /// Floaters n_f at the end.
    pub floaters: usize,
    /// Mean boundary stress at the end (Pa).
    pub mean_stress: f64,
    /// DEM steps the preparation took.
    pub steps: u64,
    /// Void ratio at the preparation stress, before the consolidation to σ_c (samples
    /// with `sample.preparation_stress` ≠ σ_c; else `None`).
    pub void_ratio_before_consolidation: Option<f64>,
}

/// The DEM parameters of a config under its scaling.
pub fn dem_parameters(config: &RunConfig, scaling: &Scaling) -> Result<DemParameters, DriverError> {
    let m = &config.material;
    let mut params = DemParameters::from_youngs_modulus(m.young_modulus, scaling.thickness)?;
    params.contact.normal_stiffness = scaling.normal_stiffness;
    params.contact.stiffness_ratio = m.stiffness_ratio;
    params.contact.damping = ContactDamping::StiffnessProportional {
        beta: m.contact_damping,
    };
    params.global_damping = m.global_damping;
    params.rotational_damping_factor = m.rotational_damping_factor;
    params.time_step_fraction = m.time_step_fraction;
    params.density = m.density;
    params.friction = m.friction;
    params.validate()?;
    Ok(params)
}

/// The gradation of a config: uniform by number with median D50 and uniformity Cu
/// (D60/D10 of a uniform distribution on [d_min, d_min + w]).
pub fn gradation(config: &RunConfig) -> Gradation {
    let (d50, cu) = (config.sample.d50, config.sample.uniformity);
    if cu <= 1.0 {
        return Gradation::Single { diameter: d50 };
    }
    // D60/D10 = (d_min + 0.6 w)/(d_min + 0.1 w) = cu with d_min = k w, and d_min + w/2 = d50.
    let k = (0.6 - 0.1 * cu) / (cu - 1.0);
    let w = d50 / (k + 0.5);
    Gradation::Uniform {
        min_diameter: k * w,
        max_diameter: (k + 1.0) * w,
    }
}

/// Generate and prepare the sample of `config` (thesis 4.2.3, 6.2.2).
///
/// # Errors
/// [`DriverError::Dem`] when generation or an equilibrium stage fails.
pub fn prepare(
    config: &RunConfig,
    scaling: &Scaling,
) -> Result<(Simulation<Ring>, PreparedSample), DriverError> {
    let params = dem_parameters(config, scaling)?;
    let s = &config.sample;
    let spec = SampleSpec {
        particle_count: s.particles,
        gradation: gradation(config),
        aspect_ratio: s.aspect_ratio,
        ellipse_fraction: if s.aspect_ratio > 1.0 { 1.0 } else { 0.0 },
        seed: config.seed,
        ..SampleSpec::default()
    };
    let mut simulation = generate_sample(&spec, &params)?;
    let sigma = if s.preparation_stress > 0.0 {
        s.preparation_stress
    } else {
        s.confining_stress
    };
    let compaction = CompactionSettings::for_sample(&simulation, sigma, scaling.inertial_number)?;
    let start = simulation.step_count();
    let mut removed = 0;
    let report = match s.preparation {
        Preparation::MoistTamped => {
            let removal = match s.floater_removal {
                ConfigRemoval::All => FloaterRemoval::All,
                ConfigRemoval::TwoPerPore => FloaterRemoval::PerPore { count: 2 },
                ConfigRemoval::OnePerPore => FloaterRemoval::PerPore { count: 1 },
                ConfigRemoval::None => FloaterRemoval::None,
                ConfigRemoval::Fraction(fraction) => FloaterRemoval::Fraction { fraction },
            };
            let mut settings = MoistTampingSettings::thesis(compaction, removal);
            settings.cycles = s.tamping_cycles as usize;
            settings.recompaction = match s.tamping_recompaction {
                TampingRecompaction::Servo => Recompaction::Servo,
                TampingRecompaction::Alternating => Recompaction::Alternating {
                    phase_crossings: s.tamping_phase_crossings,
                },
            };
            let report = moist_tamping(&mut simulation, &settings)?;
            removed = report.removed;
            report.sample
        }
        Preparation::Pluviated => {
            let settings = PluviationSettings::thesis(compaction, 1000);
            pluviation(&mut simulation, &settings)?.sample
        }
        Preparation::Compacted => isotropic_compaction(&mut simulation, &compaction)?,
    };
    let void_ratio_before_consolidation =
        (sigma != s.confining_stress).then_some(report.void_ratio);
    let report = if sigma == s.confining_stress {
        report
    } else {
        consolidate(&mut simulation, config, scaling)?
    };
    simulation.boundary_mut().reset_strain_reference();
    let steps = simulation.step_count() - start;
    let sample = prepared_sample(
        &simulation,
        &report,
        removed,
        steps,
        void_ratio_before_consolidation,
    );
    Ok((simulation, sample))
}

/// The summary of a sample whose preparation ended with `report`.
fn prepared_sample(
    simulation: &Simulation<Ring>,
    report: &poredem_dem::EquilibriumReport,
    floaters_removed: usize,
    steps: u64,
    void_ratio_before_consolidation: Option<f64>,
) -> PreparedSample {
    PreparedSample {
        particles: simulation.particles().len(),
        floaters_removed,
        void_ratio: report.void_ratio,
        gamma: report.gamma,
        floaters: report.floaters,
        mean_stress: report.stress.mean(),
        steps,
        void_ratio_before_consolidation,
    }
}

/// Consolidation (or unloading) of a prepared sample to σ_c under the stress servo, as the
/// thesis makes E–G from B and U1–U7 from sample A. The sample is already jammed, so there
/// is no affine approach phase.
fn consolidate(
    simulation: &mut Simulation<Ring>,
    config: &RunConfig,
    scaling: &Scaling,
) -> Result<poredem_dem::EquilibriumReport, DriverError> {
    let mut consolidation = CompactionSettings::for_sample(
        simulation,
        config.sample.confining_stress,
        scaling.inertial_number,
    )?;
    consolidation.affine_until = 0.0;
    Ok(isotropic_compaction(simulation, &consolidation)?)
}

/// The config of the preparation a config's sample goes through before any consolidation:
/// the same, with σ_c the preparation stress (`sample.preparation_stress` if set) and no
/// preparation stress of its own. A sample of that config (`sample.file`) serves this one:
/// [`prepare_or_load`] consolidates it to σ_c, which gives the very state [`prepare`]
/// reaches (the same operations on the same state), so samples consolidated to several
/// σ_c can share one preparation.
pub fn preparation_config(config: &RunConfig) -> RunConfig {
    let mut preparation = config.clone();
    let s = &mut preparation.sample;
    if s.preparation_stress > 0.0 {
        s.confining_stress = s.preparation_stress;
        s.preparation_stress = 0.0;
    }
    preparation
}

/// File name of the prepared sample a `prepare` run writes in its run directory.
pub const SAMPLE_FILE: &str = "sample.bin";
/// State kind of a prepared-sample file (see [`crate::checkpoint`]).
const SAMPLE_KIND: &str = "sample";

/// A prepared-sample file: the sample, its summary and the config it was prepared with.
/// Generic over the simulation so a borrowed one is written and an owned one read.
#[derive(Serialize, Deserialize)]
struct SampleFile<S> {
    config: RunConfig,
    sample: PreparedSample,
    simulation: S,
}

/// Write the prepared `simulation` of `config` to `path` (atomically, in the checkpoint
/// container, so every value is kept bit for bit).
///
/// # Errors
/// As [`crate::checkpoint::write_checkpoint`].
pub fn write_sample_file(
    path: &std::path::Path,
    config: &RunConfig,
    sample: &PreparedSample,
    simulation: &Simulation<Ring>,
) -> Result<(), DriverError> {
    let mut config = config.clone();
    config.sample.file = std::path::PathBuf::new();
    crate::checkpoint::write_checkpoint(
        path,
        SAMPLE_KIND,
        &SampleFile {
            config,
            sample: sample.clone(),
            simulation,
        },
    )
}

/// The prepared sample of `config`: read from `sample.file` when it is set, else prepared
/// ([`prepare`]).
///
/// # Errors
/// [`DriverError::Checkpoint`] for an unreadable or corrupt file;
/// [`DriverError::InvalidConfig`] naming every `[sample]`/`[material]` key (and `seed`) whose
/// value differs from the one the file was prepared with; the errors of [`prepare`].
pub fn prepare_or_load(
    config: &RunConfig,
    scaling: &Scaling,
) -> Result<(Simulation<Ring>, PreparedSample), DriverError> {
    if config.sample.file.as_os_str().is_empty() {
        return prepare(config, scaling);
    }
    let path = &config.sample.file;
    let file: SampleFile<Simulation<Ring>> = crate::checkpoint::read_checkpoint(path, SAMPLE_KIND)?;
    let mut wanted = config.clone();
    wanted.sample.file = std::path::PathBuf::new();
    // A sample prepared at this config's preparation stress, to be consolidated to σ_c
    // here (see `preparation_config`).
    let consolidating = config.sample.preparation_stress > 0.0
        && config.sample.preparation_stress != config.sample.confining_stress
        && file.config.sample == preparation_config(&wanted).sample;
    if consolidating {
        wanted = preparation_config(&wanted);
    }
    let mut problems = Vec::new();
    if file.config.seed != wanted.seed {
        problems.push(format!(
            "seed = {}: the sample in {} was prepared with seed = {}",
            wanted.seed,
            path.display(),
            file.config.seed
        ));
    }
    let value = |v: serde_json::Result<serde_json::Value>| v.unwrap_or_default();
    for (table, ours, theirs) in [
        (
            "sample",
            value(serde_json::to_value(&wanted.sample)),
            value(serde_json::to_value(&file.config.sample)),
        ),
        (
            "material",
            value(serde_json::to_value(&wanted.material)),
            value(serde_json::to_value(&file.config.material)),
        ),
    ] {
        differing_keys(table, &ours, &theirs, &mut |key, ours, theirs| {
            problems.push(format!(
                "{key} = {ours}: the sample in {} was prepared with {key} = {theirs}",
                path.display()
            ));
        });
    }
    if !problems.is_empty() {
        return Err(DriverError::InvalidConfig {
            file: "sample.file".into(),
            problems,
        });
    }
    if !consolidating {
        return Ok((file.simulation, file.sample));
    }
    let (mut simulation, prepared) = (file.simulation, file.sample);
    let steps_before = simulation.step_count();
    let report = consolidate(&mut simulation, config, scaling)?;
    simulation.boundary_mut().reset_strain_reference();
    let steps = prepared.steps + (simulation.step_count() - steps_before);
    let sample = prepared_sample(
        &simulation,
        &report,
        prepared.floaters_removed,
        steps,
        Some(prepared.void_ratio),
    );
    Ok((simulation, sample))
}

/// Call `report(key, ours, theirs)` for every leaf key under `prefix` whose values differ.
fn differing_keys(
    prefix: &str,
    ours: &serde_json::Value,
    theirs: &serde_json::Value,
    report: &mut dyn FnMut(&str, &serde_json::Value, &serde_json::Value),
) {
    match (ours, theirs) {
        (serde_json::Value::Object(a), serde_json::Value::Object(b)) => {
            for (key, value) in a {
                let nested = format!("{prefix}.{key}");
                let other = b.get(key).unwrap_or(&serde_json::Value::Null);
                differing_keys(&nested, value, other, report);
            }
        }
        _ if ours != theirs => report(prefix, ours, theirs),
        _ => {}
    }
}

/// The fluid parameters of a config under its scaling.
pub fn fluid_parameters(config: &RunConfig, scaling: &Scaling) -> FluidParams {
    let f = &config.fluid;
    FluidParams {
        bulk_modulus: scaling.bulk_modulus,
        viscosity: scaling.viscosity,
        thickness: scaling.thickness,
        conduit_law: match f.conduit_law {
            ConduitLawKind::HagenPoiseuille => ConduitLaw::pipe(f.conduit_diameter),
            ConduitLawKind::Slit => ConduitLaw::slit(f.conduit_diameter, scaling.thickness),
        },
    }
}

/// The ring segments whose pores drain for `drainage`: those whose midpoint lies in the
/// top or bottom 15 % of the ring's height (|y − y_c| > 0.7 of the half-height).
pub fn drained_segments(simulation: &Simulation<Ring>, drainage: Drainage) -> DrainageCondition {
    match drainage {
        Drainage::None => DrainageCondition::Undrained,
        Drainage::TopBottom => {
            let ring = simulation.boundary();
            let walls = ring.walls();
            let centre = ring.centre();
            let half_height = walls
                .vertices()
                .iter()
                .map(|v| (v.y - centre.y).abs())
                .fold(0.0, f64::max);
            let segments = (0..walls.segment_count())
                .filter(|&k| (walls.shape(k).centre().y - centre.y).abs() > 0.7 * half_height)
                .map(|k| k as u32)
                .collect();
            DrainageCondition::Segments(segments)
        }
    }
}

/// One row of a shearing test's time series.
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct Row {
    /// Step number since the start of the simulation.
    pub step: f64,
    /// Simulated time since the start of shearing (s).
    pub time: f64,
    /// Physical-equivalent time X·t (s).
    pub physical_time: f64,
    /// Axial strain ε_a (compression positive).
    pub axial_strain: f64,
    /// Volumetric strain ε_v (contraction positive).
    pub volumetric_strain: f64,
    /// Vertical total stress σ1 (Pa).
    pub vertical_stress: f64,
    /// Lateral total stress σ2 (Pa).
    pub lateral_stress: f64,
    /// Deviator q = (σ1 − σ2)/2 from the total boundary stress (Pa).
    pub deviator_stress: f64,
    /// Mean total stress p = (σ1 + σ2)/2 (Pa).
    pub mean_total_stress: f64,
    /// Mean effective stress p' from the contacts (Pa).
    pub mean_effective_stress: f64,
    /// Deviator q' = (σ'_yy − σ'_xx)/2 from the contacts (Pa), signed like q.
    pub effective_deviator_stress: f64,
    /// Area-weighted mean excess pore pressure ū (Pa).
    pub pore_pressure: f64,
    /// Void ratio e.
    pub void_ratio: f64,
    /// Coordination number γ.
    pub gamma: f64,
    /// γ without floaters.
    pub gamma_without_floaters: f64,
    /// Floaters n_f.
    pub floaters: f64,
    /// Fabric anisotropy a_n.
    pub fabric_anisotropy: f64,
    /// Fabric direction θ_a (rad).
    pub fabric_direction: f64,
    /// Fourth-order fabric coefficient b_n.
    pub fabric_fourth_order: f64,
    /// Direction θ_b of the fourth-order fabric term (rad).
    pub fabric_fourth_order_direction: f64,
    /// Normal-force anisotropy a_f.
    pub normal_force_anisotropy: f64,
    /// Direction θ_n of the normal-force anisotropy (rad).
    pub normal_force_direction: f64,
    /// Tangential-force anisotropy a_t.
    pub tangential_force_anisotropy: f64,
    /// Direction θ_t of the tangential-force anisotropy (rad).
    pub tangential_force_direction: f64,
    /// sin φ measured from the contact stress.
    pub sin_phi: f64,
    /// sin φ predicted by the stress–force–fabric relation (eq 2.26).
    pub sin_phi_predicted: f64,
    /// Kinetic energy (J).
    pub kinetic_energy: f64,
    /// Unbalanced-force ratio.
    pub unbalanced_force_ratio: f64,
    /// Relative fluid mass balance error |Σw + outflow − Σw₀|/Σw₀.
    pub fluid_balance_error: f64,
    /// Time step Δt (s).
    pub time_step: f64,
}

/// The columns of [`Row`], in order, with units.
pub const COLUMNS: [crate::output::timeseries::Column; 30] = {
    use crate::output::timeseries::Column as C;
    [
        C {
            name: "step",
            unit: "-",
        },
        C {
            name: "time",
            unit: "s",
        },
        C {
            name: "physical_time",
            unit: "s",
        },
        C {
            name: "axial_strain",
            unit: "-",
        },
        C {
            name: "volumetric_strain",
            unit: "-",
        },
        C {
            name: "vertical_stress",
            unit: "Pa",
        },
        C {
            name: "lateral_stress",
            unit: "Pa",
        },
        C {
            name: "q",
            unit: "Pa",
        },
        C {
            name: "p",
            unit: "Pa",
        },
        C {
            name: "p_effective",
            unit: "Pa",
        },
        C {
            name: "q_effective",
            unit: "Pa",
        },
        C {
            name: "pore_pressure",
            unit: "Pa",
        },
        C {
            name: "void_ratio",
            unit: "-",
        },
        C {
            name: "gamma",
            unit: "-",
        },
        C {
            name: "gamma_without_floaters",
            unit: "-",
        },
        C {
            name: "floaters",
            unit: "-",
        },
        C {
            name: "a_n",
            unit: "-",
        },
        C {
            name: "theta_a",
            unit: "rad",
        },
        C {
            name: "b_n",
            unit: "-",
        },
        C {
            name: "theta_b",
            unit: "rad",
        },
        C {
            name: "a_f",
            unit: "-",
        },
        C {
            name: "theta_n",
            unit: "rad",
        },
        C {
            name: "a_t",
            unit: "-",
        },
        C {
            name: "theta_t",
            unit: "rad",
        },
        C {
            name: "sin_phi",
            unit: "-",
        },
        C {
            name: "sin_phi_predicted",
            unit: "-",
        },
        C {
            name: "kinetic_energy",
            unit: "J",
        },
        C {
            name: "unbalanced_force_ratio",
            unit: "-",
        },
        C {
            name: "fluid_balance_error",
            unit: "-",
        },
        C {
            name: "time_step",
            unit: "s",
        },
    ]
};

impl Row {
    /// A row from values in [`COLUMNS`] order (as read back from `timeseries.csv`);
    /// `None` unless there are exactly as many values as columns.
    pub fn from_values(v: &[f64]) -> Option<Self> {
        let v: &[f64; 30] = v.try_into().ok()?;
        Some(Self {
            step: v[0],
            time: v[1],
            physical_time: v[2],
            axial_strain: v[3],
            volumetric_strain: v[4],
            vertical_stress: v[5],
            lateral_stress: v[6],
            deviator_stress: v[7],
            mean_total_stress: v[8],
            mean_effective_stress: v[9],
            effective_deviator_stress: v[10],
            pore_pressure: v[11],
            void_ratio: v[12],
            gamma: v[13],
            gamma_without_floaters: v[14],
            floaters: v[15],
            fabric_anisotropy: v[16],
            fabric_direction: v[17],
            fabric_fourth_order: v[18],
            fabric_fourth_order_direction: v[19],
            normal_force_anisotropy: v[20],
            normal_force_direction: v[21],
            tangential_force_anisotropy: v[22],
            tangential_force_direction: v[23],
            sin_phi: v[24],
            sin_phi_predicted: v[25],
            kinetic_energy: v[26],
            unbalanced_force_ratio: v[27],
            fluid_balance_error: v[28],
            time_step: v[29],
        })
    }

    /// The values in [`COLUMNS`] order.
    pub fn values(&self) -> [f64; 30] {
        [
            self.step,
            self.time,
            self.physical_time,
            self.axial_strain,
            self.volumetric_strain,
            self.vertical_stress,
            self.lateral_stress,
            self.deviator_stress,
            self.mean_total_stress,
            self.mean_effective_stress,
            self.effective_deviator_stress,
            self.pore_pressure,
            self.void_ratio,
            self.gamma,
            self.gamma_without_floaters,
            self.floaters,
            self.fabric_anisotropy,
            self.fabric_direction,
            self.fabric_fourth_order,
            self.fabric_fourth_order_direction,
            self.normal_force_anisotropy,
            self.normal_force_direction,
            self.tangential_force_anisotropy,
            self.tangential_force_direction,
            self.sin_phi,
            self.sin_phi_predicted,
            self.kinetic_energy,
            self.unbalanced_force_ratio,
            self.fluid_balance_error,
            self.time_step,
        ]
    }
}

/// The contacts of a simulation as `micro` records (branch vectors centre to centre, or
/// centre to contact point for a wall), one by one: the descriptors take them in one pass,
/// so they are never gathered (about 1 MB on 10,000 discs).
pub fn contact_records(simulation: &Simulation<Ring>) -> impl Iterator<Item = ContactRecord> + '_ {
    let centres = simulation.particles().centres();
    simulation.contacts().iter().map(move |c| {
        let a = match c.pair.a {
            poredem_dem::Body::Particle(i) => i,
            poredem_dem::Body::Wall(_) => unreachable!("body a of a contact is a particle"),
        };
        match c.pair.b {
            poredem_dem::Body::Particle(b) => ContactRecord::from_force_vector(
                a,
                Some(b),
                c.normal,
                centres[b] - centres[a],
                c.force,
            ),
            poredem_dem::Body::Wall(_) => {
                ContactRecord::from_force_vector(a, None, c.normal, c.point - centres[a], c.force)
            }
        }
    })
}

/// Micromechanical descriptors of the current state.
///
/// # Errors
/// [`DriverError::Simulation`] if the analysis rejects the contacts.
pub fn descriptors(
    simulation: &Simulation<Ring>,
    analyzer: &mut Analyzer,
) -> Result<Descriptors, DriverError> {
    let assembly = Assembly::new(simulation.particles().len(), simulation.boundary().area())
        .with_thickness(simulation.params().thickness);
    analyzer
        .analyze_stream(contact_records(simulation), &assembly)
        .map_err(|e| DriverError::Simulation {
            stage: "micromechanics",
            message: e.to_string(),
        })
}

/// The shearing test of a prepared sample: boundary mode, optional fluid, and the rows.
///
/// Serializable for checkpoints: everything that determines the following steps and rows
/// is kept (the micromechanics analyzer holds scratch only and is rebuilt).
#[derive(Serialize, Deserialize)]
pub struct ShearTest {
    /// The simulation being sheared.
    pub simulation: Simulation<Ring>,
    /// The pore fluid (undrained experiments only).
    pub coupling: Option<PoreFluidCoupling>,
    /// Scaling of the run.
    pub scaling: Scaling,
    /// Stop at this axial strain.
    pub final_axial_strain: f64,
    /// Record a row every this much axial strain.
    pub row_interval: f64,
    #[serde(skip, default = "default_analyzer")]
    analyzer: Analyzer,
    start_time: f64,
    next_row: f64,
    stress_sum: Tensor2,
    stress_count: u32,
    /// The walls' rise to full rate, while it lasts (`loading.ramp_crossings`).
    ramp: Option<StartRamp>,
}

/// Set the ring's axial rate to `rate` (1/s), in mode 3 or at constant volume, without
/// resetting the lateral servo; in mode 3 its integral moves by `−lateral_fraction` times
/// the change (compression positive: a widening wall has a negative rate).
fn set_axial_rate(ring: &mut Ring, rate: f64, lateral_fraction: f64) -> Result<(), DriverError> {
    let (previous, control, lateral_fraction) = match *ring.control() {
        RingControl::Biaxial {
            vertical_rate,
            lateral_stress,
            servo,
        } => (
            vertical_rate,
            RingControl::Biaxial {
                vertical_rate: rate,
                lateral_stress,
                servo,
            },
            lateral_fraction,
        ),
        RingControl::StrainRate { vertical_rate, .. } => {
            (vertical_rate, RingControl::constant_volume(rate), 0.0)
        }
        _ => return Ok(()),
    };
    ring.set_control(control)?;
    if lateral_fraction > 0.0 {
        let lateral = -lateral_fraction * (rate - previous);
        ring.preset_servo_integral(ring.servo_integral() + glam::DVec2::new(lateral, 0.0))?;
    }
    Ok(())
}

/// A linear rise of the axial rate from rest at the start of shearing.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
struct StartRamp {
    /// Time over which the rate rises (s).
    duration: f64,
    /// The axial rate after the ramp (1/s).
    full_rate: f64,
    /// `loading.lateral_start_rate`: the lateral servo's integral follows `−f` times the
    /// axial rate's rise.
    lateral_fraction: f64,
}

fn default_analyzer() -> Analyzer {
    // The default analysis settings are valid by construction.
    Analyzer::new(AnalysisConfig::default()).expect("default analysis settings are valid")
}

impl ShearTest {
    /// Set the boundary mode of `config.experiment` and, for `undrained`, couple the pore
    /// fluid (zero excess pressure at the start).
    ///
    /// # Errors
    /// Invalid settings; the pore network or fluid cannot be set up.
    pub fn new(
        config: &RunConfig,
        scaling: Scaling,
        mut simulation: Simulation<Ring>,
    ) -> Result<Self, DriverError> {
        let sigma = config.sample.confining_stress;
        let settings = BiaxialSettings::quasi_static(
            &simulation,
            sigma,
            scaling.inertial_number,
            config.loading.axial_strain,
        )?;
        let mut servo = settings.servo;
        if config.loading.servo_gain > 0.0 {
            servo.gain = config.loading.servo_gain;
        }
        let rate = scaling.strain_rate;
        let ramp = (config.loading.ramp_crossings > 0.0).then(|| StartRamp {
            duration: config.loading.ramp_crossings * wave_crossing_time(&simulation),
            full_rate: rate,
            lateral_fraction: config.loading.lateral_start_rate,
        });
        // The mode at rest; without a ramp it starts at full rate at once, else `step`
        // raises the rate.
        let control = match config.experiment {
            ExperimentKind::ConstantVolume => RingControl::constant_volume(0.0),
            _ => RingControl::Biaxial {
                vertical_rate: 0.0,
                lateral_stress: sigma,
                servo,
            },
        };
        simulation.boundary_mut().reset_strain_reference();
        simulation.boundary_mut().set_control(control)?;
        if ramp.is_none() {
            set_axial_rate(
                simulation.boundary_mut(),
                rate,
                config.loading.lateral_start_rate,
            )?;
        }
        if simulation.params().global_damping_frame != config.loading.damping_frame {
            let mut params = *simulation.params();
            params.global_damping_frame = config.loading.damping_frame;
            simulation.set_params(params)?;
        }
        let coupling = if config.experiment == ExperimentKind::Undrained {
            let drainage = drained_segments(&simulation, config.fluid.drainage);
            // The network is built inside a step, where the contact list and the positions
            // are those of one state (after a step the particles have moved on from the
            // positions the contacts were found at, and a contact that just opened would
            // not overlap). That first step carries no fluid load.
            let mut built = None;
            simulation.step_with(|sim| {
                built = Some(PoreFluidCoupling::new(
                    sim,
                    fluid_parameters(config, &scaling),
                    SolverOptions::default(),
                    drainage,
                    config.numerics.flow_interval,
                )?);
                Ok::<(), DriverError>(())
            })?;
            simulation.boundary_mut().reset_strain_reference();
            built
        } else {
            None
        };
        let start_time = simulation.time();
        let row_interval = 0.01 / f64::from(config.output.rows_per_percent);
        Ok(Self {
            simulation,
            coupling,
            scaling,
            final_axial_strain: config.loading.axial_strain,
            row_interval,
            analyzer: default_analyzer(),
            start_time,
            next_row: 0.0,
            stress_sum: Tensor2::ZERO,
            stress_count: 0,
            ramp,
        })
    }

    /// Axial strain since the start of shearing.
    pub fn axial_strain(&self) -> f64 {
        self.simulation.boundary().strain().vertical
    }

    /// `true` once the final axial strain is reached.
    pub fn is_done(&self) -> bool {
        self.axial_strain() >= self.final_axial_strain
    }

    /// Advance one step (coupled when there is a fluid); returns a row when one is due.
    ///
    /// # Errors
    /// As [`Simulation::step`] and [`PoreFluidCoupling::couple`].
    pub fn step(&mut self) -> Result<Option<Row>, DriverError> {
        if self.stress_count == 0 && self.next_row == 0.0 {
            // The first row: the state at the start of shearing.
            self.next_row = self.row_interval;
            let stress = self.simulation.boundary_stress();
            return self.row(stress).map(Some);
        }
        if let Some(ramp) = self.ramp {
            // The rate over this step: the ramp's value at the step's end.
            let elapsed = self.simulation.time() + self.simulation.time_step() - self.start_time;
            let fraction = (elapsed / ramp.duration).min(1.0);
            set_axial_rate(
                self.simulation.boundary_mut(),
                fraction * ramp.full_rate,
                ramp.lateral_fraction,
            )?;
            if fraction >= 1.0 {
                self.ramp = None;
            }
        }
        match &mut self.coupling {
            Some(coupling) => self
                .simulation
                .step_with_contacts(|simulation| coupling.couple(simulation))?,
            None => self.simulation.step()?,
        }
        self.stress_sum += self.simulation.boundary_stress();
        self.stress_count += 1;
        if self.axial_strain() >= self.next_row || self.is_done() {
            let mean = self.stress_sum.scaled(1.0 / f64::from(self.stress_count));
            self.stress_sum = Tensor2::ZERO;
            self.stress_count = 0;
            while self.next_row <= self.axial_strain() {
                self.next_row += self.row_interval;
            }
            return self.row(mean).map(Some);
        }
        Ok(None)
    }

    fn row(&mut self, stress: Tensor2) -> Result<Row, DriverError> {
        let simulation = &self.simulation;
        let strain = simulation.boundary().strain();
        let coordination = simulation.coordination();
        let equilibrium = simulation.equilibrium();
        let d = descriptors(simulation, &mut self.analyzer)?;
        let fit = &d.moment_fit;
        let forces = fit.forces;
        let time = simulation.time() - self.start_time;
        Ok(Row {
            step: simulation.step_count() as f64,
            time,
            physical_time: self.scaling.physical_time(time),
            axial_strain: strain.vertical,
            volumetric_strain: strain.volumetric,
            vertical_stress: stress.yy,
            lateral_stress: stress.xx,
            deviator_stress: 0.5 * (stress.yy - stress.xx),
            mean_total_stress: 0.5 * (stress.yy + stress.xx),
            mean_effective_stress: d.stress.mean_effective_stress,
            // Signed like q: vertical minus lateral.
            effective_deviator_stress: 0.5 * (d.stress.tensor.yy - d.stress.tensor.xx),
            pore_pressure: self.coupling.as_ref().map_or(0.0, |c| c.mean_pressure()),
            void_ratio: simulation.void_ratio().unwrap_or(f64::NAN),
            gamma: coordination.gamma,
            gamma_without_floaters: coordination.gamma_without_floaters,
            floaters: coordination.floaters as f64,
            fabric_anisotropy: fit.fabric.a_n,
            fabric_direction: fit.fabric.theta_a,
            fabric_fourth_order: fit.fabric.b_n,
            fabric_fourth_order_direction: fit.fabric.theta_b,
            normal_force_anisotropy: forces.map_or(f64::NAN, |f| f.a_f),
            normal_force_direction: forces.map_or(f64::NAN, |f| f.theta_n),
            tangential_force_anisotropy: forces.map_or(f64::NAN, |f| f.a_t),
            tangential_force_direction: forces.map_or(f64::NAN, |f| f.theta_t),
            sin_phi: d.stress_force_fabric.sin_phi_measured.unwrap_or(f64::NAN),
            sin_phi_predicted: d.stress_force_fabric.sin_phi_coaxial.unwrap_or(f64::NAN),
            kinetic_energy: equilibrium.kinetic_energy,
            unbalanced_force_ratio: equilibrium.unbalanced_force_ratio,
            fluid_balance_error: self
                .coupling
                .as_ref()
                .map_or(0.0, |c| c.fluid_balance_error()),
            time_step: simulation.time_step(),
        })
    }
}
