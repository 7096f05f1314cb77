//! Typed experiment configs, read from TOML.
//!
//! One file describes one run: which experiment, the sample, the material, the pore fluid,
//! the loading and the outputs. Every field has a default (a file holding only
//! `experiment = "undrained"` is a complete config), a unit in its doc comment, and an
//! allowed range checked at load. Unknown keys are rejected with a "did you mean"
//! suggestion; out-of-range values are reported all at once, each naming the file, the
//! key, the value and the allowed range.
//!
//! Invariant: a [`RunConfig`] returned by [`RunConfig::from_toml_str`] or
//! [`RunConfig::load`] has passed [`RunConfig::validate`].

use std::path::{Path, PathBuf};

use poredem_dem::DampingFrame;
use serde::{Deserialize, Serialize};

use crate::DriverError;

/// Which experiment a config runs.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum ExperimentKind {
    /// Undrained biaxial compression with the pore fluid computed pore by pore (mode 3 +
    /// fluid): the main experiment.
    Undrained,
    /// Constant-volume "undrained" test without fluid (mode 2, ε̇11 = −ε̇22).
    ConstantVolume,
    /// Drained biaxial compression (mode 3, no fluid).
    Drained,
    /// Sample preparation only: writes the prepared sample for later runs.
    Prepare,
}

impl ExperimentKind {
    /// The name used in configs and run directories.
    pub fn name(self) -> &'static str {
        match self {
            Self::Undrained => "undrained",
            Self::ConstantVolume => "constant-volume",
            Self::Drained => "drained",
            Self::Prepare => "prepare",
        }
    }
}

/// How the sample's fabric is made (thesis 4.2.3, 6.2.2).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum Preparation {
    /// Moist tamping: ±5 % diameter expand/shrink cycles under σ_c, then floater removal.
    /// Loose, metastable fabrics with macropores (samples A–D).
    MoistTamped,
    /// Pluviation: compaction with inter-particle friction 10, then friction lowered to its
    /// working value under σ_c: the single-grained loose fabric of thesis 6.2.2 (samples D1–D13;
    /// at 400 discs and 100 kPa e = 0.290, against 0.319 for moist-tamped sample A).
    Pluviated,
    /// Random generation and isotropic compaction to σ_c only.
    Compacted,
}

/// How many floaters moist tamping removes (samples A–D of thesis table 4.3).
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum FloaterRemoval {
    /// Every floater (sample A, the loosest).
    All,
    /// Remove up to two floaters from each pore (sample B: the thesis' "removing two
    /// floaters per void"), the lowest-numbered first.
    TwoPerPore,
    /// Remove up to one floater from each pore (sample C).
    OnePerPore,
    /// Keep every floater (sample D).
    None,
    /// Remove this fraction of the floaters, in [0, 1], spread evenly over them:
    /// `floater_removal = { fraction = 0.098 }`. The thesis' table 4.3 lists its samples'
    /// floater counts (A 215, B 705, C 1,245, D 1,380), which its per-void rule does not
    /// reproduce here: with 0.098 sample C keeps C's share of D's floaters
    /// (docs/guide.md, "`void-ratio`").
    Fraction(f64),
}

/// How moist tamping returns the sample to σ_c after each shrink.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum TampingRecompaction {
    /// The shrink is ramped under the stress servo (mode 1); few floaters.
    Servo,
    /// The ring is held still while the particles shrink, then alternates mode-2
    /// compression and relaxation phases of `sample.tamping_phase_crossings` wave-crossing
    /// times until σ_c (thesis 4.2.3); more floaters (the default).
    Alternating,
}

/// Conduit law of the pore network.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum ConduitLawKind {
    /// Hagen–Poiseuille pipe, k = π d⁴ / (128 μ L) (the thesis').
    HagenPoiseuille,
    /// Slit (cubic law) of aperture d and width t, k = t d³ / (12 μ L).
    Slit,
}

/// Where the pore fluid may leave the sample.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum Drainage {
    /// Closed sample: truly undrained.
    None,
    /// u = 0 in the pores touching the top and bottom of the ring.
    TopBottom,
}

/// The sample: particles, gradation, preparation and the stress it is consolidated to.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct SampleConfig {
    /// Number of internal particles before floater removal (-); 50 to 200,000.
    pub particles: usize,
    /// Median particle diameter D50 (m); (0, 1].
    pub d50: f64,
    /// Uniformity coefficient Cu = D60/D10 of the uniform-by-number gradation (-); [1, 3].
    pub uniformity: f64,
    /// Aspect ratio a/b of the particles (-); 1 (discs) to 3.
    pub aspect_ratio: f64,
    /// Preparation method.
    pub preparation: Preparation,
    /// Floater removal after moist tamping (samples A–D).
    pub floater_removal: FloaterRemoval,
    /// Expand/shrink cycles of moist tamping (-); 1 to 50.
    pub tamping_cycles: u32,
    /// How moist tamping returns the sample to σ_c after each shrink.
    pub tamping_recompaction: TampingRecompaction,
    /// Length of each loading and each relaxation phase of the alternating recompaction,
    /// in wave-crossing times 2R/c of the sample (-); (0, 1e4]. Fixed step counts would
    /// mean less to a larger sample: the crossing time grows with √particles.
    pub tamping_phase_crossings: f64,
    /// Isotropic confining stress σ_c the sample is consolidated to (Pa); (0, 1e9].
    pub confining_stress: f64,
    /// Isotropic stress σ_p the sample is prepared at (Pa); 0 means σ_c, else (0, 1e9].
    /// With σ_p < σ_c the prepared sample is then consolidated to σ_c by the stress servo
    /// (mode 1), which lowers its void ratio: the thesis' samples U1–U7 are sample A
    /// prepared at 100 kPa and consolidated to 350–4,900 kPa (table 6.2).
    pub preparation_stress: f64,
    /// Out-of-plane thickness t (m); 0 means "one D50", else (0, 1].
    pub thickness: f64,
    /// A prepared sample to start from instead of preparing one: the `sample.bin` a
    /// `prepare` run writes in its run directory (a path relative to the working
    /// directory). Empty means "prepare". The file records the config it was prepared
    /// with; its `[sample]` keys (all but `file`), `[material]` and `seed` must equal this
    /// config's, or the run is refused naming each key that differs.
    pub file: PathBuf,
}

impl Default for SampleConfig {
    fn default() -> Self {
        Self {
            particles: 1000,
            d50: 0.44e-3,
            uniformity: 1.4,
            aspect_ratio: 1.0,
            preparation: Preparation::MoistTamped,
            floater_removal: FloaterRemoval::All,
            tamping_cycles: 3,
            tamping_recompaction: TampingRecompaction::Alternating,
            tamping_phase_crossings: poredem_dem::Recompaction::THESIS_PHASE_CROSSINGS,
            confining_stress: 100e3,
            preparation_stress: 0.0,
            thickness: 0.0,
            file: PathBuf::new(),
        }
    }
}

/// Particle material and contact model (thesis table 4.1; SPEC §3, §9).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct MaterialConfig {
    /// Young's modulus E of the grains (Pa); the normal contact stiffness is k_n = E·t.
    /// (0, 1e12].
    pub young_modulus: f64,
    /// Stiffness number κ = k_n/(σ·t) to run at (-), σ the stress the sample is prepared
    /// at (`sample.preparation_stress`, else σ_c): 0 means the physical k_n = E·t;
    /// otherwise [10, 1e7]. A sample consolidated from σ_p to σ_c keeps k_n, as physical
    /// grains keep their stiffness, so it is prepared exactly as the sample made at σ_p.
    /// A smaller κ softens the skeleton by S = E·t/k_n and runs faster
    /// (steps per unit strain ∝ sqrt(κ)); the fluid bulk modulus is divided by S and the
    /// viscosity by X·S so that Skempton's B and the loading-to-drainage ratio stay the
    /// physical ones (see `scaling`).
    pub stiffness_number: f64,
    /// Tangential to normal stiffness ratio k_s/k_n (-); (0, 1].
    pub stiffness_ratio: f64,
    /// Inter-particle friction coefficient μ (-); [0, 10].
    pub friction: f64,
    /// Grain density ρ (kg/m³); (0, 1e5].
    pub density: f64,
    /// Contact damping β (D = β k v) (s); [0, 1e-3].
    pub contact_damping: f64,
    /// Global (mass-proportional) damping α (1/s); [0, 1e9].
    pub global_damping: f64,
    /// Factor ω applied to α for rotations (-); [0, 100].
    pub rotational_damping_factor: f64,
    /// FRAC of the time step Δt = FRAC·2·sqrt(m/k) (-); (0, 1).
    pub time_step_fraction: f64,
}

impl Default for MaterialConfig {
    fn default() -> Self {
        Self {
            young_modulus: 80e9,
            stiffness_number: 0.0,
            stiffness_ratio: 0.5,
            friction: 0.5,
            density: 2650.0,
            contact_damping: 0.0,
            global_damping: 0.76e5,
            rotational_damping_factor: 1.0,
            time_step_fraction: 0.1,
        }
    }
}

/// The pore fluid and its conduits (thesis table 4.2; SPEC §5).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct FluidConfig {
    /// Fluid bulk modulus B_f (Pa); (0, 1e11].
    pub bulk_modulus: f64,
    /// Physical dynamic viscosity μ (Pa·s); (0, 1e3]. The run divides it by the time-scale
    /// factor X so that the loading-to-drainage ratio is the physical one (SPEC §9).
    pub viscosity: f64,
    /// Conduit diameter d (pipe) or aperture (slit) (m); (0, 1e-2].
    pub conduit_diameter: f64,
    /// Conduit law.
    pub conduit_law: ConduitLawKind,
    /// Drainage condition.
    pub drainage: Drainage,
}

impl Default for FluidConfig {
    fn default() -> Self {
        Self {
            bulk_modulus: 2.0e9,
            viscosity: 1.0e-3,
            conduit_diameter: 80e-6,
            conduit_law: ConduitLawKind::HagenPoiseuille,
            drainage: Drainage::None,
        }
    }
}

/// Shearing: how far and how fast.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct LoadingConfig {
    /// Axial strain to stop at (-); (0, 0.5].
    pub axial_strain: f64,
    /// Physical axial strain rate of the experiment being modelled (1/s); (0, 1e3].
    /// (The thesis: 0.01/s.)
    pub physical_strain_rate: f64,
    /// Target inertial number I = ε̇·D50·sqrt(ρ/p′) of the simulation (-); (0, 0.1].
    /// The simulated strain rate follows from it; a value above 1e-3 is warned about.
    pub inertial_number: f64,
    /// Servo gain g of the stress-controlled directions [1/s·(relative error)]; (0, 1e6].
    /// 0 means "choose from the strain rate".
    pub servo_gain: f64,
    /// The lateral wall's strain rate when shearing starts, as a fraction f of the axial
    /// rate (-); [0, 1]. The lateral servo starts as if it had already been following
    /// `ε̇11 = −f ε̇22`: 1 (default) starts the wall at the constant-volume rate an
    /// undrained sample follows, 0 at rest. At rest the servo has to lag by `ε̇/g` before
    /// it moves the wall, and the gain falls with the sample's size: at 10,000 discs and
    /// 100 kPa σ11 overshoots σ_c by 27–57 % in the first per cent of strain
    /// (docs/guide.md, "The start of shearing"). Not used at constant volume.
    pub lateral_start_rate: f64,
    /// The walls' rise to full rate at the start of shearing, in wave-crossing times
    /// `T_w = 2R/c` of the sample (-); [0, 100]. The axial rate rises linearly from 0
    /// over this time (default 2), and a lateral start rate follows it; 0 starts the
    /// walls at full rate at once. That jump sends a stress wave through the sample,
    /// which in samples of thousands of discs makes the first rows' q the largest of the
    /// run (docs/guide.md, "The start of shearing").
    pub ramp_crossings: f64,
    /// The velocity the global damping α acts on while shearing: `"affine"` (default: the
    /// velocity relative to the ring's affine motion) or `"rest"` (the absolute velocity,
    /// as the thesis). Damping the absolute velocity makes the ring push a viscous stress
    /// Δq ≈ α ε̇ ρ (1 − n) R²/4 on top of the contact stress (R the ring radius), which
    /// breaks σ = σ′ + ū and which the lateral servo adds to the skeleton's confinement;
    /// `"affine"` removes it (docs/dem.md). Preparation always damps the absolute velocity.
    pub damping_frame: DampingFrame,
}

impl Default for LoadingConfig {
    fn default() -> Self {
        Self {
            axial_strain: 0.05,
            physical_strain_rate: 0.01,
            inertial_number: 1e-3,
            servo_gain: 0.0,
            lateral_start_rate: 1.0,
            ramp_crossings: 2.0,
            damping_frame: DampingFrame::Affine,
        }
    }
}

/// What is written, where and how often.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct OutputConfig {
    /// Run directory; empty means `runs/<experiment>`.
    pub directory: PathBuf,
    /// Time-series rows per 1 % of axial strain (-); 1 to 10,000.
    pub rows_per_percent: u32,
    /// VTK snapshots over the whole test (-); 0 to 1,000.
    pub snapshots: u32,
    /// Checkpoint every this many rows of the time series (-); 1 to 1,000,000.
    pub checkpoint_every_rows: u32,
    /// Write PNG/SVG figures at the end.
    pub plots: bool,
    /// Show a progress bar on the terminal.
    pub progress: bool,
}

impl Default for OutputConfig {
    fn default() -> Self {
        Self {
            directory: PathBuf::new(),
            rows_per_percent: 20,
            snapshots: 5,
            checkpoint_every_rows: 10,
            plots: true,
            progress: true,
        }
    }
}

/// Numerical controls that do not change the physics.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct NumericsConfig {
    /// Worker threads; 0 means all cores (-); 0 to 1024. Results do not depend on it.
    pub threads: usize,
    /// Check for divergence every this many steps (-); 1 to 1e9.
    pub check_every_steps: u64,
    /// Largest overlap allowed, as a fraction of the smaller particle radius (-); (0, 1].
    pub max_overlap_ratio: f64,
    /// DEM steps per implicit flow step of the pore fluid (-); 1 to 1e6. Between flow
    /// steps each pore is locally undrained (its pressure follows its volume); the fluid
    /// mass balance is exact either way.
    pub flow_interval: u32,
}

impl Default for NumericsConfig {
    fn default() -> Self {
        Self {
            threads: 0,
            check_every_steps: 1000,
            max_overlap_ratio: 0.2,
            flow_interval: 1,
        }
    }
}

/// A whole run.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RunConfig {
    /// Which experiment.
    pub experiment: ExperimentKind,
    /// Seed of every random choice (particle sizes and positions) (-).
    #[serde(default = "default_seed")]
    pub seed: u64,
    /// Sample.
    #[serde(default)]
    pub sample: SampleConfig,
    /// Material and contacts.
    #[serde(default)]
    pub material: MaterialConfig,
    /// Pore fluid (used by `undrained`; ignored by the dry experiments).
    #[serde(default)]
    pub fluid: FluidConfig,
    /// Loading.
    #[serde(default)]
    pub loading: LoadingConfig,
    /// Outputs.
    #[serde(default)]
    pub output: OutputConfig,
    /// Numerics.
    #[serde(default)]
    pub numerics: NumericsConfig,
}

fn default_seed() -> u64 {
    1
}

impl RunConfig {
    /// The default config of `experiment`.
    pub fn default_for(experiment: ExperimentKind) -> Self {
        Self {
            experiment,
            seed: default_seed(),
            sample: SampleConfig::default(),
            material: MaterialConfig::default(),
            fluid: FluidConfig::default(),
            loading: LoadingConfig::default(),
            output: OutputConfig::default(),
            numerics: NumericsConfig::default(),
        }
    }

    /// The built-in default run of `poredem` with no arguments: a small undrained biaxial
    /// test (600 moist-tamped discs, sample A, σ_c = 100 kPa) sheared to 5 % axial strain
    /// at stiffness number κ = 1000, writing its plots to `runs/default`. Minutes on one core.
    pub fn builtin() -> Self {
        let mut config = Self::default_for(ExperimentKind::Undrained);
        config.sample.particles = 600;
        config.material.stiffness_number = 1000.0;
        config.output.directory = PathBuf::from("runs/default");
        config
    }

    /// Read and validate the config file at `path`.
    ///
    /// # Errors
    /// [`DriverError::Io`] if it cannot be read, otherwise as [`RunConfig::from_toml_str`].
    pub fn load(path: &Path) -> Result<Self, DriverError> {
        let text = std::fs::read_to_string(path).map_err(|e| DriverError::io(path, e))?;
        Self::from_toml_str(&text, &path.display().to_string())
    }

    /// Parse and validate a config; `file` names it in error messages.
    ///
    /// # Errors
    /// [`DriverError::UnknownKey`] (with a suggestion), [`DriverError::ConfigSyntax`], or
    /// [`DriverError::InvalidConfig`] listing every out-of-range value.
    pub fn from_toml_str(text: &str, file: &str) -> Result<Self, DriverError> {
        let config: Self = toml::from_str(text).map_err(|e| parse_error(&e, text, file))?;
        config.validate(file)?;
        Ok(config)
    }

    /// The config as TOML (every field resolved), e.g. for `run.json` and for writing a
    /// template.
    pub fn to_toml(&self) -> String {
        toml::to_string_pretty(self).expect("a validated config serialises")
    }

    /// Thickness t actually used (m): `sample.thickness`, or D50 when that is 0.
    pub fn thickness(&self) -> f64 {
        if self.sample.thickness > 0.0 {
            self.sample.thickness
        } else {
            self.sample.d50
        }
    }

    /// The run directory: `output.directory` or `runs/<experiment>`.
    pub fn run_directory(&self) -> PathBuf {
        if self.output.directory.as_os_str().is_empty() {
            PathBuf::from("runs").join(self.experiment.name())
        } else {
            self.output.directory.clone()
        }
    }

    /// Check every field against its allowed range.
    ///
    /// # Errors
    /// [`DriverError::InvalidConfig`] with one line per offending key.
    pub fn validate(&self, file: &str) -> Result<(), DriverError> {
        let mut v = Validator::default();
        let s = &self.sample;
        v.count("sample.particles", s.particles as f64, 50.0, 200_000.0);
        v.open_closed("sample.d50", s.d50, 0.0, 1.0, "m");
        v.closed("sample.uniformity", s.uniformity, 1.0, 3.0, "-");
        v.closed("sample.aspect_ratio", s.aspect_ratio, 1.0, 3.0, "-");
        if let FloaterRemoval::Fraction(fraction) = s.floater_removal {
            v.closed("sample.floater_removal.fraction", fraction, 0.0, 1.0, "-");
        }
        v.count("sample.tamping_cycles", s.tamping_cycles as f64, 1.0, 50.0);
        v.open_closed(
            "sample.tamping_phase_crossings",
            s.tamping_phase_crossings,
            0.0,
            1e4,
            "-",
        );
        v.open_closed(
            "sample.confining_stress",
            s.confining_stress,
            0.0,
            1e9,
            "Pa",
        );
        if s.preparation_stress != 0.0 {
            v.open_closed(
                "sample.preparation_stress",
                s.preparation_stress,
                0.0,
                1e9,
                "Pa",
            );
        }
        if s.thickness != 0.0 {
            v.open_closed("sample.thickness", s.thickness, 0.0, 1.0, "m");
        }
        let m = &self.material;
        v.open_closed("material.young_modulus", m.young_modulus, 0.0, 1e12, "Pa");
        if m.stiffness_number != 0.0 {
            v.closed(
                "material.stiffness_number",
                m.stiffness_number,
                10.0,
                1e7,
                "-",
            );
        }
        v.open_closed("material.stiffness_ratio", m.stiffness_ratio, 0.0, 1.0, "-");
        v.closed("material.friction", m.friction, 0.0, 10.0, "-");
        v.open_closed("material.density", m.density, 0.0, 1e5, "kg/m³");
        v.closed(
            "material.contact_damping",
            m.contact_damping,
            0.0,
            1e-3,
            "s",
        );
        v.closed("material.global_damping", m.global_damping, 0.0, 1e9, "1/s");
        v.closed(
            "material.rotational_damping_factor",
            m.rotational_damping_factor,
            0.0,
            100.0,
            "-",
        );
        v.open_open(
            "material.time_step_fraction",
            m.time_step_fraction,
            0.0,
            1.0,
            "-",
        );
        let f = &self.fluid;
        v.open_closed("fluid.bulk_modulus", f.bulk_modulus, 0.0, 1e11, "Pa");
        v.open_closed("fluid.viscosity", f.viscosity, 0.0, 1e3, "Pa·s");
        v.open_closed("fluid.conduit_diameter", f.conduit_diameter, 0.0, 1e-2, "m");
        let l = &self.loading;
        v.open_closed("loading.axial_strain", l.axial_strain, 0.0, 0.5, "-");
        v.open_closed(
            "loading.physical_strain_rate",
            l.physical_strain_rate,
            0.0,
            1e3,
            "1/s",
        );
        v.open_closed("loading.inertial_number", l.inertial_number, 0.0, 0.1, "-");
        if l.servo_gain != 0.0 {
            v.open_closed("loading.servo_gain", l.servo_gain, 0.0, 1e6, "1/s");
        }
        v.closed(
            "loading.lateral_start_rate",
            l.lateral_start_rate,
            0.0,
            1.0,
            "-",
        );
        v.closed("loading.ramp_crossings", l.ramp_crossings, 0.0, 100.0, "-");
        let o = &self.output;
        v.count(
            "output.rows_per_percent",
            o.rows_per_percent as f64,
            1.0,
            10_000.0,
        );
        v.count("output.snapshots", o.snapshots as f64, 0.0, 1000.0);
        v.count(
            "output.checkpoint_every_rows",
            o.checkpoint_every_rows as f64,
            1.0,
            1e6,
        );
        let n = &self.numerics;
        v.count("numerics.threads", n.threads as f64, 0.0, 1024.0);
        v.count(
            "numerics.check_every_steps",
            n.check_every_steps as f64,
            1.0,
            1e9,
        );
        v.count("numerics.flow_interval", n.flow_interval as f64, 1.0, 1e6);
        v.open_closed(
            "numerics.max_overlap_ratio",
            n.max_overlap_ratio,
            0.0,
            1.0,
            "-",
        );
        v.finish(file)
    }
}

/// Collects range violations so a user sees them all at once.
#[derive(Default)]
struct Validator {
    problems: Vec<String>,
}

impl Validator {
    fn check(&mut self, key: &str, value: f64, ok: bool, allowed: String) {
        let allowed = allowed.trim_end_matches(" -").to_string();
        if !ok || !value.is_finite() {
            self.problems.push(format!(
                "`{key}` = {value} is outside the allowed range {allowed}"
            ));
        }
    }
    fn closed(&mut self, key: &str, value: f64, lo: f64, hi: f64, unit: &str) {
        self.check(
            key,
            value,
            (lo..=hi).contains(&value),
            format!("[{lo}, {hi}] {unit}"),
        );
    }
    fn open_closed(&mut self, key: &str, value: f64, lo: f64, hi: f64, unit: &str) {
        self.check(
            key,
            value,
            value > lo && value <= hi,
            format!("({lo}, {hi}] {unit}"),
        );
    }
    fn open_open(&mut self, key: &str, value: f64, lo: f64, hi: f64, unit: &str) {
        self.check(
            key,
            value,
            value > lo && value < hi,
            format!("({lo}, {hi}) {unit}"),
        );
    }
    fn count(&mut self, key: &str, value: f64, lo: f64, hi: f64) {
        self.check(
            key,
            value,
            (lo..=hi).contains(&value),
            format!("{lo} to {hi} (whole number)"),
        );
    }
    fn finish(self, file: &str) -> Result<(), DriverError> {
        if self.problems.is_empty() {
            Ok(())
        } else {
            Err(DriverError::InvalidConfig {
                file: file.to_string(),
                problems: self.problems,
            })
        }
    }
}

/// Turn a TOML/serde error into a message naming the key, with a suggestion for a
/// misspelt one.
fn parse_error(error: &toml::de::Error, text: &str, file: &str) -> DriverError {
    let message = error.message().to_string();
    let location = error.span().map(|span| {
        let line = text[..span.start.min(text.len())].matches('\n').count() + 1;
        (line, table_at(text, span.start))
    });
    if let Some(rest) = message.strip_prefix("unknown variant `")
        && let Some((value, expected)) = rest.split_once('`')
    {
        let allowed = backquoted(expected);
        let (line, table) = location.clone().unwrap_or((0, String::new()));
        let hint = closest(value, &allowed)
            .map(|c| format!(" — did you mean `{c}`?"))
            .unwrap_or_default();
        let mut place = if table.is_empty() {
            format!("line {line}")
        } else {
            format!("line {line} (in [{table}])")
        };
        if let Some(key) = error.span().and_then(|span| key_at(text, span.start)) {
            place.push_str(&format!(", key `{key}`"));
        }
        return DriverError::ConfigSyntax {
            file: file.to_string(),
            message: format!(
                "{place}: unknown value `{value}`{hint} Allowed: {}.",
                allowed.join(", ")
            ),
        };
    }
    if let Some(rest) = message.strip_prefix("unknown field `")
        && let Some((key, expected)) = rest.split_once('`')
    {
        let allowed = backquoted(expected);
        let best = closest(key, &allowed);
        let (line, table) = location.clone().unwrap_or((0, String::new()));
        let full_key = if table.is_empty() {
            key.to_string()
        } else {
            format!("{table}.{key}")
        };
        let mut suggestion = String::new();
        if line > 0 {
            suggestion.push_str(&format!(" (line {line})"));
        }
        if let Some(candidate) = best {
            suggestion.push_str(&format!(" — did you mean `{candidate}`?"));
        }
        if !allowed.is_empty() {
            suggestion.push_str(&format!(" Allowed here: {}.", allowed.join(", ")));
        }
        return DriverError::UnknownKey {
            file: file.to_string(),
            key: full_key,
            suggestion,
        };
    }
    let key = error.span().and_then(|span| key_at(text, span.start));
    let place = location
        .map(|(line, table)| {
            let mut place = if table.is_empty() {
                format!("line {line}")
            } else {
                format!("line {line} (in [{table}])")
            };
            if let Some(key) = &key {
                place.push_str(&format!(", key `{key}`"));
            }
            place.push_str(": ");
            place
        })
        .unwrap_or_default();
    // Quote the value as written when the message does not already show it.
    let found = error
        .span()
        .and_then(|span| text.get(span))
        .map(str::trim)
        .filter(|v| !v.is_empty() && v.len() <= 60 && !v.contains('\n') && !message.contains(v))
        .map(|v| format!(" (found `{v}`)"))
        .unwrap_or_default();
    DriverError::ConfigSyntax {
        file: file.to_string(),
        message: format!("{place}{message}{found}"),
    }
}

/// The back-quoted words of a serde "expected one of `a`, `b`" list.
fn backquoted(list: &str) -> Vec<&str> {
    list.split('`')
        .enumerate()
        .filter(|(k, _)| k % 2 == 1)
        .map(|(_, s)| s)
        .collect()
}

/// The allowed word closest to `word`, if any is close enough to be a likely typo.
fn closest<'a>(word: &str, allowed: &[&'a str]) -> Option<&'a str> {
    allowed
        .iter()
        .map(|candidate| (strsim::jaro_winkler(word, candidate), *candidate))
        .filter(|(score, _)| *score > 0.75)
        .max_by(|a, b| a.0.total_cmp(&b.0))
        .map(|(_, c)| c)
}

/// The full key (`table.key`) of the value at byte offset `at`: for `key = value` on one
/// line the key before the `=`, with the key of an enclosing inline table and the
/// `(table)` in force in front; for a `(header)` line (a table given where a value
/// belongs) the header's name. `None` anywhere else (an array element, a key itself).
fn key_at(text: &str, at: usize) -> Option<String> {
    let before = text.get(..at.min(text.len()))?;
    let line_start = before.rfind('\n').map_or(0, |k| k + 1);
    let is_key_char = |c: char| c.is_ascii_alphanumeric() || matches!(c, '_' | '-' | '.' | '"');
    let clean = |key: &str| {
        let key: String = key.trim().chars().filter(|&c| c != '"').collect();
        (!key.is_empty() && key.chars().all(is_key_char)).then_some(key)
    };
    let line = text[line_start..].lines().next().unwrap_or("").trim();
    if let Some(header) = line.strip_prefix('[').and_then(|l| l.split(']').next()) {
        return clean(header.trim_matches('['));
    }
    let before = &before[line_start..];
    // The key right before this value's `=`.
    let head = before.trim_end().strip_suffix('=')?.trim_end();
    let start = head
        .char_indices()
        .rev()
        .find(|&(_, c)| !is_key_char(c))
        .map_or(0, |(k, c)| k + c.len_utf8());
    let inner = clean(&head[start..])?;
    // The key of the line, if this value sits in an inline table.
    let key = match before.split_once('=').and_then(|(k, _)| clean(k)) {
        Some(outer) if outer != inner => format!("{outer}.{inner}"),
        _ => inner,
    };
    let table = table_at(text, line_start);
    Some(if table.is_empty() {
        key
    } else {
        format!("{table}.{key}")
    })
}

/// The `(table)` header in force at byte offset `at`, or "" at top level.
fn table_at(text: &str, at: usize) -> String {
    let mut table = String::new();
    for line in text[..at.min(text.len())].lines() {
        let trimmed = line.trim();
        if trimmed.starts_with('[') && trimmed.ends_with(']') {
            table = trimmed
                .trim_matches(|c| c == '[' || c == ']')
                .trim()
                .to_string();
        }
    }
    table
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn every_example_config_of_the_user_guide_is_valid_and_names_its_experiment() {
        let dir = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../docs/examples");
        let mut seen = 0;
        for entry in std::fs::read_dir(&dir).unwrap() {
            let path = entry.unwrap().path();
            if path.extension().is_some_and(|e| e == "toml") {
                let config =
                    RunConfig::load(&path).unwrap_or_else(|e| panic!("{}: {e}", path.display()));
                let stem = path.file_stem().unwrap().to_string_lossy();
                assert_eq!(config.experiment.name(), stem, "{}", path.display());
                seen += 1;
            }
        }
        assert!(
            seen >= 4,
            "only {seen} example configs in {}",
            dir.display()
        );
    }

    #[test]
    fn a_one_line_config_is_complete() {
        let c = RunConfig::from_toml_str("experiment = \"undrained\"\n", "t.toml").unwrap();
        assert_eq!(c, RunConfig::default_for(ExperimentKind::Undrained));
        // And it round-trips through its own TOML.
        let again = RunConfig::from_toml_str(&c.to_toml(), "again.toml").unwrap();
        assert_eq!(again, c);
    }

    #[test]
    fn a_misspelt_key_is_rejected_with_a_suggestion_and_its_table() {
        let text = "experiment = \"undrained\"\n[fluid]\nviscocity = 1e-3\n";
        let e = RunConfig::from_toml_str(text, "run.toml").unwrap_err();
        let message = e.to_string();
        assert!(message.contains("run.toml"), "{message}");
        assert!(message.contains("fluid.viscocity"), "{message}");
        assert!(message.contains("did you mean `viscosity`"), "{message}");
        assert!(message.contains("line 3"), "{message}");
    }

    #[test]
    fn every_out_of_range_value_is_named_with_its_range() {
        let text = "experiment = \"drained\"\n[material]\nfriction = -0.1\ntime_step_fraction = 1.0\n[fluid]\nconduit_diameter = 0.0\n";
        let message = RunConfig::from_toml_str(text, "bad.toml")
            .unwrap_err()
            .to_string();
        assert!(message.contains("`material.friction` = -0.1"), "{message}");
        assert!(message.contains("[0, 10]"), "{message}");
        assert!(
            message.contains("`material.time_step_fraction` = 1"),
            "{message}"
        );
        assert!(
            message.contains("`fluid.conduit_diameter` = 0"),
            "{message}"
        );
    }

    #[test]
    fn a_removed_fraction_of_floaters_is_a_table_checked_against_its_range() {
        let text = "experiment = \"prepare\"\n[sample]\nfloater_removal = { fraction = 0.098 }\n";
        let c = RunConfig::from_toml_str(text, "c.toml").unwrap();
        assert_eq!(c.sample.floater_removal, FloaterRemoval::Fraction(0.098));
        // It round-trips through the resolved config a run writes.
        let again: RunConfig = toml::from_str(&toml::to_string(&c).unwrap()).unwrap();
        assert_eq!(again, c);
        let text = "experiment = \"prepare\"\n[sample]\nfloater_removal = { fraction = 1.5 }\n";
        let message = RunConfig::from_toml_str(text, "c.toml")
            .unwrap_err()
            .to_string();
        assert!(
            message.contains("`sample.floater_removal.fraction` = 1.5"),
            "{message}"
        );
        assert!(message.contains("[0, 1]"), "{message}");
    }

    #[test]
    fn an_unknown_experiment_names_the_allowed_ones() {
        let message = RunConfig::from_toml_str("experiment = \"undrainde\"\n", "x.toml")
            .unwrap_err()
            .to_string();
        assert!(message.contains("did you mean `undrained`"), "{message}");
    }

    #[test]
    fn wrong_types_are_syntax_errors_with_a_line() {
        let message = RunConfig::from_toml_str(
            "experiment = \"undrained\"\n[sample]\nparticles = \"many\"\n",
            "x.toml",
        )
        .unwrap_err()
        .to_string();
        assert!(message.contains("line 3"), "{message}");
        assert!(message.contains("key `sample.particles`"), "{message}");
        assert!(message.contains("\"many\""), "{message}");
    }

    #[test]
    fn an_error_after_multibyte_characters_is_reported_without_panicking() {
        for text in [
            "\u{e9}=]",
            "'''\u{e9}=",
            "experiment = \"undrained\"\n\u{1F600} = 1\n",
        ] {
            let e = RunConfig::from_toml_str(text, "x.toml").unwrap_err();
            assert!(e.to_string().starts_with("x.toml: "), "{e}");
        }
    }

    #[test]
    fn a_table_or_integer_given_for_a_word_names_the_key_and_the_value() {
        let text = "experiment = \"undrained\"\n[sample]\npreparation = 0\n";
        let message = RunConfig::from_toml_str(text, "x.toml")
            .unwrap_err()
            .to_string();
        assert!(message.contains("key `sample.preparation`"), "{message}");
        assert!(message.contains("(found `0`)"), "{message}");
        let text = "[experiment]\na = 1\n";
        let message = RunConfig::from_toml_str(text, "x.toml")
            .unwrap_err()
            .to_string();
        assert!(message.contains("[experiment]"), "{message}");
    }

    #[test]
    fn type_and_value_errors_name_the_key_even_inside_an_inline_table() {
        let text = "experiment = \"undrained\"\nsample = { d50 = \"q\" }\n";
        let message = RunConfig::from_toml_str(text, "x.toml")
            .unwrap_err()
            .to_string();
        assert!(message.contains("key `sample.d50`"), "{message}");
        let text = "experiment = \"undrained\"\n[fluid]\ndrainage = \"sides\"\n";
        let message = RunConfig::from_toml_str(text, "x.toml")
            .unwrap_err()
            .to_string();
        assert!(message.contains("key `fluid.drainage`"), "{message}");
        assert!(message.contains("`sides`"), "{message}");
    }
}
