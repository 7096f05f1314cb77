//! One run of a config, end to end: preparation, shearing, outputs.
//!
//! Owns the run directory's layout and the order in which files appear:
//! - `run.json` — the resolved config, the scaling (X, I, κ, S, simulated B_f and μ), the
//!   prepared sample, counts and timings; rewritten atomically at the start and the end;
//! - `timeseries.csv` — one [`Row`] per `1 %/rows_per_percent` of axial strain, header
//!   `name [unit]`, appended and made durable every `checkpoint_every_rows` rows, so a
//!   killed run loses at most that many rows and never leaves a half-written line;
//! - `snapshots/state_NNNN.vtp` and `snapshots/states.pvd` — ParaView snapshots (particles
//!   and pores as polygons, contacts as lines with their normal force, pores with u);
//! - `plots/` — q–ε_a, ū–ε_a, the stress path q–p′, descriptors against ε_a, the rose
//!   diagram of the final fabric and a picture of the final assembly coloured by pore
//!   pressure with its force chains (PNG and SVG); for `prepare`, `assembly_prepared`, the
//!   prepared sample with its force chains.
//!
//! Invariants: the run directory is checked for writability before any simulation work;
//! every file is written through a temporary file and a rename; a failed check stops the
//! run with a [`DriverError::Diverged`] naming the quantity, after writing the failing
//! state as a snapshot.

use std::path::Path;
use std::time::Instant;

use glam::DVec2;
use serde::Serialize;

use crate::DriverError;
use crate::checkpoint::{read_checkpoint, write_checkpoint};
use crate::config::{ExperimentKind, RunConfig};
use crate::coupling::CouplingCounts;
use crate::experiment::{
    COLUMNS, PreparedSample, Row, SAMPLE_FILE, ShearTest, descriptors, prepare_or_load,
    write_sample_file,
};
use crate::hydraulics::{self, Hydraulics};
use crate::output::atomic::{ensure_writable_dir, remove_stale_temporaries, write_atomic};
use crate::output::plots::{AssemblyPicture, Chart, Rose, Series};
use crate::output::progress::RunProgress;
use crate::output::timeseries::TimeSeriesWriter;
use crate::output::vtk::{PolyData, write_collection};
use crate::scaling::Scaling;

/// The largest relative error |σ11 − σ_c| / σ_c of a mode-3 run's row-averaged lateral
/// stress after the first 1 % of strain, and where it occurred.
#[derive(Clone, Copy, Debug, PartialEq, Serialize)]
pub struct LateralStressError {
    /// Largest |σ11 − σ_c| / σ_c (-).
    pub largest: f64,
    /// Axial strain of the row where it occurred (-).
    pub at_axial_strain: f64,
}

/// Above this [`LateralStressError::largest`] a run ends with a warning: the servo did
/// not hold σ_c, and the test was not the one asked for.
pub const LATERAL_STRESS_WARNING: f64 = 0.05;

impl LateralStressError {
    /// Over the rows after the first 1 % of axial strain, for the lateral target
    /// `target` (Pa, > 0); `None` without such rows.
    pub fn of(rows: &[Row], target: f64) -> Option<Self> {
        largest_after_first_percent(rows, |r| (r.lateral_stress - target).abs() / target).map(
            |(largest, at_axial_strain)| Self {
                largest,
                at_axial_strain,
            },
        )
    }
}

/// The largest `measure` over the rows after the first 1 % of axial strain (the start-up
/// the run's checks leave out), with the axial strain of its row; NaN measures are
/// skipped; `None` without such rows.
fn largest_after_first_percent(rows: &[Row], measure: impl Fn(&Row) -> f64) -> Option<(f64, f64)> {
    rows.iter()
        .filter(|r| r.axial_strain > 0.01)
        .map(|r| (measure(r), r.axial_strain))
        .filter(|(m, _)| !m.is_nan())
        .reduce(|a, b| if b.0 > a.0 { b } else { a })
}

/// What a finished run reports (also the body of `run.json`).
#[derive(Clone, Debug, Serialize)]
pub struct RunSummary {
    /// Program version.
    pub version: &'static str,
    /// `true` once the run reached its final strain (a run directory whose `run.json` says
    /// `false` was stopped and can be resumed).
    pub finished: bool,
    /// The resolved config.
    pub config: RunConfig,
    /// Derived scaling.
    pub scaling: Scaling,
    /// The prepared sample.
    pub sample: Option<PreparedSample>,
    /// Rows written.
    pub rows: u64,
    /// Shearing steps taken.
    pub steps: u64,
    /// Wall time of the preparation (s).
    pub preparation_seconds: f64,
    /// Wall time of the shearing (s), summed over the sessions of a resumed run.
    pub shearing_seconds: f64,
    /// Times the run was resumed from a checkpoint.
    pub resumed: u32,
    /// Coupling counters (undrained runs).
    pub coupling: Option<CouplingCounts>,
    /// The last row.
    pub last_row: Option<Row>,
    /// Largest |ū − (p − p′)| / p over the rows after the first 1 % of strain: how well
    /// total = effective + pore pressure holds (undrained runs).
    pub effective_stress_residual: Option<f64>,
    /// How far the row-averaged lateral (total) stress strayed from σ_c after the first
    /// 1 % of strain: how well the mode-3 servo held it (undrained and drained runs).
    pub lateral_stress_error: Option<LateralStressError>,
    /// The smallest pore at the end and the stiffness it adds (undrained runs).
    pub smallest_pore: Option<poredem_fluid::SmallestPore>,
    /// The pore network's permeability for the chosen thickness, the porosity and the
    /// loading-to-drainage ratio at the start of shearing (undrained runs; SPEC §9).
    pub hydraulics: Option<Hydraulics>,
    /// Files written, relative to the run directory.
    pub files: Vec<String>,
}

/// File name of the run's checkpoint inside the run directory.
pub const CHECKPOINT_FILE: &str = "checkpoint.bin";
/// State kind of a shearing checkpoint (see [`crate::checkpoint`]).
const CHECKPOINT_KIND: &str = "shear";

/// A shearing checkpoint: the shear test and the run loop's own state, taken right after
/// the time series was made durable, so the two always agree on the rows written.
/// Generic over the test so a borrowed one is written and an owned one read, with the same
/// bytes.
#[derive(Serialize, serde::Deserialize)]
struct RunCheckpoint<T> {
    config: RunConfig,
    sample: PreparedSample,
    preparation_seconds: f64,
    shearing_seconds: f64,
    resumed: u32,
    first_step: u64,
    rows: u64,
    next_snapshot: f64,
    snapshots: Vec<(f64, String)>,
    contact_snapshots: Vec<(f64, String)>,
    test: T,
}

/// The shearing in progress: the test, its outputs so far and the bookkeeping of the run
/// loop (everything a checkpoint holds besides the config).
struct Shearing {
    test: ShearTest,
    series: TimeSeriesWriter,
    rows: Vec<Row>,
    first_step: u64,
    next_snapshot: f64,
    snapshots: Vec<(f64, String)>,
    contact_snapshots: Vec<(f64, String)>,
    /// Shearing wall time of earlier sessions (resumed runs), s.
    earlier_seconds: f64,
    /// The last checkpoint written (or resumed from).
    checkpoint: Option<std::path::PathBuf>,
}

fn new_summary(config: &RunConfig, scaling: &Scaling) -> RunSummary {
    RunSummary {
        version: env!("CARGO_PKG_VERSION"),
        finished: false,
        config: config.clone(),
        scaling: scaling.clone(),
        sample: None,
        rows: 0,
        steps: 0,
        preparation_seconds: 0.0,
        shearing_seconds: 0.0,
        resumed: 0,
        coupling: None,
        last_row: None,
        effective_stress_residual: None,
        lateral_stress_error: None,
        smallest_pore: None,
        hydraulics: None,
        files: vec!["run.json".into()],
    }
}

/// Run `config` into `dir`; `progress` shows a bar on the terminal. A checkpoint is
/// written to `dir/checkpoint.bin` every `output.checkpoint_every_rows` rows; see
/// [`resume`].
///
/// # Errors
/// Unwritable directory (before any work), preparation or shearing failures, divergence,
/// I/O errors.
pub fn run(config: &RunConfig, dir: &Path, progress: bool) -> Result<RunSummary, DriverError> {
    ensure_writable_dir(dir).map_err(|e| DriverError::io(dir, e))?;
    let scaling = Scaling::of(config);
    let mut summary = new_summary(config, &scaling);
    // A checkpoint left by an earlier run in this directory belongs to other results.
    remove_if_present(&dir.join(CHECKPOINT_FILE))?;
    write_summary(dir, &summary)?;
    if scaling.is_inertial() {
        eprintln!(
            "warning: inertial number {:.1e} exceeds the quasi-static bound {:.0e}; results may depend on the rate",
            scaling.inertial_number,
            crate::scaling::QUASI_STATIC_INERTIAL_NUMBER
        );
    }
    if progress {
        eprintln!(
            "poredem {}: {} test, {} particles, σ_c = {:.0} kPa; κ = {:.3e}, I = {:.1e}, \
             ε̇ = {:.3e}/s (X = {:.3e}), B_f = {:.3e} Pa, μ = {:.3e} Pa·s",
            summary.version,
            config.experiment.name(),
            config.sample.particles,
            config.sample.confining_stress / 1e3,
            scaling.stiffness_number,
            scaling.inertial_number,
            scaling.strain_rate,
            scaling.time_scale,
            scaling.bulk_modulus,
            scaling.viscosity
        );
    }
    let started = Instant::now();
    let (simulation, sample) = prepare_or_load(config, &scaling)?;
    summary.preparation_seconds = started.elapsed().as_secs_f64();
    if progress {
        eprintln!(
            "prepared in {:.1} s: {} particles ({} floaters removed), e = {:.3}, γ = {:.2}",
            summary.preparation_seconds,
            sample.particles,
            sample.floaters_removed,
            sample.void_ratio,
            sample.gamma
        );
    }
    if config.experiment == ExperimentKind::Prepare {
        write_sample_file(&dir.join(SAMPLE_FILE), config, &sample, &simulation)?;
        summary.files.push(SAMPLE_FILE.into());
        if config.output.plots {
            let picture = write_prepared_picture(&dir.join("plots"), &simulation, &sample)?;
            summary.files.extend(picture);
        }
        summary.sample = Some(sample);
        summary.finished = true;
        write_summary(dir, &summary)?;
        return Ok(summary);
    }
    summary.sample = Some(sample);

    let test = ShearTest::new(config, scaling, simulation)?;
    summary.hydraulics = start_hydraulics(&test);
    // A resumed run reads them back from here: the checkpoints hold a later network.
    write_summary(dir, &summary)?;
    if progress && let Some(h) = &summary.hydraulics {
        eprintln!(
            "pore network: K = {:.3e} m/s (κ = {:.3e} m², t = {:.3e} m), n = {:.3}; rigid-skeleton \
             c_v = {:.3e} m²/s, loading-to-drainage ratio ε̇·H²/c_v ≥ {:.3e}",
            h.hydraulic_conductivity,
            h.intrinsic_permeability,
            h.thickness,
            h.porosity,
            h.consolidation_coefficient,
            h.loading_to_drainage_ratio
        );
    }
    let series_path = dir.join("timeseries.csv");
    let series = TimeSeriesWriter::create(&series_path, &COLUMNS)
        .map_err(|e| DriverError::io(&series_path, e))?;
    let shearing = Shearing {
        first_step: test.simulation.step_count(),
        test,
        series,
        rows: Vec::new(),
        next_snapshot: 0.0,
        snapshots: Vec::new(),
        contact_snapshots: Vec::new(),
        earlier_seconds: 0.0,
        checkpoint: None,
    };
    shear(config, dir, summary, shearing, progress)
}

/// `poredem resume DIR`: continue the run in `dir` from its last checkpoint. The time
/// series is cut back to the rows the checkpoint covers and continued; the result is bit
/// for bit the series of an uninterrupted run. A run stopped before its first checkpoint
/// starts again from its config (preparation is deterministic); a finished run is
/// reported as it is.
///
/// # Errors
/// [`DriverError::Checkpoint`] for a checkpoint that is corrupt, of another version, or
/// does not match the run directory's time series; a directory without `run.json`;
/// the errors of [`run`].
pub fn resume(dir: &Path, progress: bool) -> Result<RunSummary, DriverError> {
    let summary_path = dir.join("run.json");
    let text = std::fs::read_to_string(&summary_path).map_err(|e| {
        DriverError::io(
            &summary_path,
            std::io::Error::new(e.kind(), format!("not a run directory ({e})")),
        )
    })?;
    let recorded: serde_json::Value =
        serde_json::from_str(&text).map_err(|e| DriverError::Checkpoint {
            path: summary_path.clone(),
            reason: format!("run.json does not parse: {e}"),
        })?;
    let config: RunConfig = serde_json::from_value(recorded["config"].clone()).map_err(|e| {
        DriverError::Checkpoint {
            path: summary_path.clone(),
            reason: format!("run.json has no usable `config`: {e}"),
        }
    })?;
    config.validate(&summary_path.display().to_string())?;
    // Temporaries of writes a kill interrupted were never renamed into place.
    for place in [dir.to_path_buf(), dir.join("snapshots"), dir.join("plots")] {
        remove_stale_temporaries(&place).map_err(|e| DriverError::io(&place, e))?;
    }
    let checkpoint_path = dir.join(CHECKPOINT_FILE);
    if recorded["finished"] == serde_json::Value::Bool(true) {
        if progress {
            eprintln!("{}: the run is finished; nothing to resume", dir.display());
        }
        return Err(DriverError::NothingToResume {
            dir: dir.to_path_buf(),
        });
    }
    if !checkpoint_path.exists() {
        if progress {
            eprintln!(
                "{}: no checkpoint yet; running again from the config",
                dir.display()
            );
        }
        return run(&config, dir, progress);
    }
    let state: RunCheckpoint<ShearTest> = read_checkpoint(&checkpoint_path, CHECKPOINT_KIND)?;
    // run.json is parsed exactly (serde_json's float_roundtrip), so an untouched run
    // directory compares equal bit for bit; the checkpoint's own copy is used from here.
    if state.config != config {
        return Err(DriverError::Checkpoint {
            path: checkpoint_path,
            reason: "its config differs from the one in run.json; the checkpoint belongs to \
                     another run"
                .into(),
        });
    }
    let series_path = dir.join("timeseries.csv");
    let series = TimeSeriesWriter::resume(&series_path, &COLUMNS, state.rows)
        .map_err(|e| DriverError::io(&series_path, e))?;
    let rows = read_rows(&series_path).map_err(|e| DriverError::io(&series_path, e))?;
    if progress {
        eprintln!(
            "resuming {} at step {} (ε_a = {:.3} %, {} rows kept)",
            dir.display(),
            state.test.simulation.step_count(),
            100.0 * state.test.axial_strain(),
            state.rows
        );
    }
    let config = state.config;
    let scaling = Scaling::of(&config);
    let mut summary = new_summary(&config, &scaling);
    summary.sample = Some(state.sample);
    summary.preparation_seconds = state.preparation_seconds;
    summary.resumed = state.resumed + 1;
    // Measured on the network at the start of shearing, which the checkpoint no longer
    // holds: carried over from the run's own report (absent in reports written before it
    // existed).
    summary.hydraulics = serde_json::from_value(recorded["hydraulics"].clone()).unwrap_or(None);
    let shearing = Shearing {
        test: state.test,
        series,
        rows,
        first_step: state.first_step,
        next_snapshot: state.next_snapshot,
        snapshots: state.snapshots,
        contact_snapshots: state.contact_snapshots,
        earlier_seconds: state.shearing_seconds,
        checkpoint: Some(checkpoint_path),
    };
    write_summary(dir, &summary)?;
    shear(&config, dir, summary, shearing, progress)
}

/// The hydraulics of a coupled test's network as it starts shearing (`None` for a dry
/// test). A network the Darcy test cannot cross (too few pores for its bands) is reported
/// with a warning and leaves the run as it is: the measurement only informs.
fn start_hydraulics(test: &ShearTest) -> Option<Hydraulics> {
    let coupling = test.coupling.as_ref()?;
    let ring = test.simulation.boundary();
    let fluid = coupling.fluid();
    hydraulics::measure(
        fluid.network(),
        &fluid.params().conduit_law,
        ring.centre(),
        ring.area(),
        &test.scaling,
    )
    .map_err(|e| eprintln!("warning: the pore network's permeability was not measured: {e}"))
    .ok()
}

fn remove_if_present(path: &Path) -> Result<(), DriverError> {
    match std::fs::remove_file(path) {
        Ok(()) => Ok(()),
        Err(e) if e.kind() == std::io::ErrorKind::NotFound => Ok(()),
        Err(e) => Err(DriverError::io(path, e)),
    }
}

fn write_run_checkpoint(
    config: &RunConfig,
    dir: &Path,
    summary: &RunSummary,
    shearing: &Shearing,
    seconds: f64,
) -> Result<std::path::PathBuf, DriverError> {
    let path = dir.join(CHECKPOINT_FILE);
    let state = RunCheckpoint {
        config: config.clone(),
        sample: summary
            .sample
            .clone()
            .ok_or_else(|| DriverError::Simulation {
                stage: "checkpoint",
                message: "no prepared sample recorded".into(),
            })?,
        preparation_seconds: summary.preparation_seconds,
        shearing_seconds: shearing.earlier_seconds + seconds,
        resumed: summary.resumed,
        first_step: shearing.first_step,
        rows: shearing.series.rows(),
        next_snapshot: shearing.next_snapshot,
        snapshots: shearing.snapshots.clone(),
        contact_snapshots: shearing.contact_snapshots.clone(),
        test: &shearing.test,
    };
    write_checkpoint(&path, CHECKPOINT_KIND, &state)?;
    Ok(path)
}

/// The shearing loop of [`run`] and [`resume`]: steps, rows, snapshots, checkpoints, and
/// the final outputs.
fn shear(
    config: &RunConfig,
    dir: &Path,
    mut summary: RunSummary,
    mut shearing: Shearing,
    progress: bool,
) -> Result<RunSummary, DriverError> {
    let started = Instant::now();
    let series_path = dir.join("timeseries.csv");
    summary.files.push("timeseries.csv".into());
    let final_strain = shearing.test.final_axial_strain;
    let bar = RunProgress::new(config.experiment.name(), final_strain, progress);
    let snapshot_dir = dir.join("snapshots");
    let snapshot_interval = if config.output.snapshots > 0 {
        final_strain / f64::from(config.output.snapshots)
    } else {
        f64::INFINITY
    };
    let guard = crate::guard::Guard::new(config);
    let every_rows = u64::from(config.output.checkpoint_every_rows);
    while !shearing.test.is_done() {
        let test = &mut shearing.test;
        let row = match test.step() {
            Ok(row) => row,
            Err(error) => {
                return Err(diverged(
                    test,
                    &snapshot_dir,
                    error.to_string(),
                    shearing.checkpoint,
                ));
            }
        };
        if test
            .simulation
            .step_count()
            .is_multiple_of(config.numerics.check_every_steps)
            && let Err(diagnosis) = guard.check(test)
        {
            return Err(diverged(
                test,
                &snapshot_dir,
                diagnosis,
                shearing.checkpoint,
            ));
        }
        let Some(row) = row else { continue };
        if let Err(diagnosis) = guard.check_row(&row) {
            return Err(diverged(
                test,
                &snapshot_dir,
                diagnosis,
                shearing.checkpoint,
            ));
        }
        shearing
            .series
            .append(&row.values())
            .map_err(|e| DriverError::io(&series_path, e))?;
        bar.update(
            row.axial_strain,
            format!(
                "q {:.1} kPa  p' {:.1} kPa  u {:.1} kPa  γ {:.2}",
                row.deviator_stress / 1e3,
                row.mean_effective_stress / 1e3,
                row.pore_pressure / 1e3,
                row.gamma
            ),
        );
        if row.axial_strain >= shearing.next_snapshot || test.is_done() {
            std::fs::create_dir_all(&snapshot_dir)
                .map_err(|e| DriverError::io(&snapshot_dir, e))?;
            let stem = format!("state_{:04}", shearing.snapshots.len());
            write_snapshot(test, &snapshot_dir, &stem)?;
            shearing
                .snapshots
                .push((row.axial_strain, format!("{stem}.vtp")));
            shearing
                .contact_snapshots
                .push((row.axial_strain, format!("{stem}_contacts.vtp")));
            let pvd = snapshot_dir.join("states.pvd");
            write_collection(&pvd, &shearing.snapshots).map_err(|e| DriverError::io(&pvd, e))?;
            let pvd = snapshot_dir.join("contacts.pvd");
            write_collection(&pvd, &shearing.contact_snapshots)
                .map_err(|e| DriverError::io(&pvd, e))?;
            shearing.next_snapshot += snapshot_interval;
        }
        shearing.rows.push(row);
        if shearing.series.rows().is_multiple_of(every_rows) && !shearing.test.is_done() {
            shearing
                .series
                .commit()
                .map_err(|e| DriverError::io(&series_path, e))?;
            // Only a state that passes every check becomes the last good checkpoint.
            if let Err(diagnosis) = guard.check(&shearing.test) {
                return Err(diverged(
                    &shearing.test,
                    &snapshot_dir,
                    diagnosis,
                    shearing.checkpoint,
                ));
            }
            let seconds = started.elapsed().as_secs_f64();
            shearing.checkpoint = Some(write_run_checkpoint(
                config, dir, &summary, &shearing, seconds,
            )?);
        }
    }
    let Shearing {
        test,
        mut series,
        rows,
        first_step,
        snapshots,
        contact_snapshots,
        earlier_seconds,
        ..
    } = shearing;
    series
        .commit()
        .map_err(|e| DriverError::io(&series_path, e))?;
    bar.finish(format!(
        "done: {} rows, {} steps",
        series.rows(),
        test.simulation.step_count() - first_step
    ));
    summary.shearing_seconds = earlier_seconds + started.elapsed().as_secs_f64();
    summary.rows = series.rows();
    summary.steps = test.simulation.step_count() - first_step;
    summary.coupling = test.coupling.as_ref().map(|c| *c.counts());
    summary.smallest_pore = test
        .coupling
        .as_ref()
        .and_then(|c| c.stiffness().smallest_pore);
    summary.last_row = rows.last().copied();
    summary.effective_stress_residual = test.coupling.as_ref().map(|_| {
        largest_after_first_percent(&rows, |r| {
            (r.pore_pressure - (r.mean_total_stress - r.mean_effective_stress)).abs()
                / r.mean_total_stress.abs().max(f64::MIN_POSITIVE)
        })
        .map_or(0.0, |(largest, _)| largest)
    });
    if config.experiment != ExperimentKind::ConstantVolume {
        summary.lateral_stress_error =
            LateralStressError::of(&rows, config.sample.confining_stress);
        if let Some(error) = summary.lateral_stress_error
            && error.largest > LATERAL_STRESS_WARNING
        {
            eprintln!(
                "warning: {}: the lateral servo did not hold σ_c = {:.1} kPa: σ11 was {:.1} % off \
                 at ε_a = {:.2} % (run.json: lateral_stress_error; docs/guide.md, \
                 \"Reading the outputs\")",
                dir.display(),
                config.sample.confining_stress / 1e3,
                100.0 * error.largest,
                100.0 * error.at_axial_strain
            );
        }
    }
    for (_, name) in snapshots.iter().chain(&contact_snapshots) {
        summary.files.push(format!("snapshots/{name}"));
    }
    if !snapshots.is_empty() {
        summary.files.push("snapshots/states.pvd".into());
        summary.files.push("snapshots/contacts.pvd".into());
    }
    if config.output.plots {
        let plot_dir = dir.join("plots");
        summary.files.extend(write_plots(&plot_dir, &rows, &test)?);
    }
    summary.finished = true;
    write_summary(dir, &summary)?;
    // The run is complete: its checkpoint would only repeat the end of it.
    remove_if_present(&dir.join(CHECKPOINT_FILE))?;
    Ok(summary)
}

fn write_summary(dir: &Path, summary: &RunSummary) -> Result<(), DriverError> {
    write_json(dir, "run.json", summary)
}

/// Writes `value` as pretty-printed JSON to `dir/file`, atomically (a temporary file, then
/// a rename).
pub(crate) fn write_json<T: serde::Serialize>(
    dir: &Path,
    file: &'static str,
    value: &T,
) -> Result<(), DriverError> {
    let path = dir.join(file);
    let json = serde_json::to_vec_pretty(value).map_err(|e| DriverError::Simulation {
        stage: file,
        message: e.to_string(),
    })?;
    write_atomic(&path, &json).map_err(|e| DriverError::io(&path, e))
}

/// Write the failing state as a snapshot and build the divergence error.
fn diverged(
    test: &ShearTest,
    snapshot_dir: &Path,
    diagnosis: String,
    checkpoint: Option<std::path::PathBuf>,
) -> DriverError {
    let snapshot = std::fs::create_dir_all(snapshot_dir)
        .map_err(|e| DriverError::io(snapshot_dir, e))
        .and_then(|()| write_snapshot(test, snapshot_dir, "failing_state"))
        .ok()
        .map(|()| snapshot_dir.join("failing_state.vtp"));
    DriverError::Diverged {
        step: test.simulation.step_count(),
        diagnosis,
        checkpoint,
        snapshot,
    }
}

/// Polygon outlines of the particles and (if coupled) the pores, with the pore pressure.
/// Closed outlines, and pore outlines with their pressure (Pa).
type Outlines = (Vec<Vec<DVec2>>, Vec<(Vec<DVec2>, f64)>);

fn outlines(test: &ShearTest) -> Outlines {
    let (mut shapes, mut pores) = (Vec::new(), Vec::new());
    for_each_outline(test, |outline, pressure| match pressure {
        None => shapes.push(outline),
        Some(u) => pores.push((outline, u)),
    });
    (shapes, pores)
}

/// Calls `visit` with each particle's closed outline (and `None`), then with each pore's
/// outline of at least three points and its pressure in Pa, one outline at a time.
fn for_each_outline(test: &ShearTest, mut visit: impl FnMut(Vec<DVec2>, Option<f64>)) {
    let particles = test.simulation.particles();
    for i in 0..particles.len() {
        visit(particles.shape(i).polygonise(24), None);
    }
    if let Some(coupling) = &test.coupling {
        let u = coupling.fluid().pressures();
        for p in coupling.network().pores() {
            let outline: Vec<DVec2> = p.boundary().crossing_points().collect();
            if outline.len() >= 3 {
                visit(outline, Some(u[p.index()]));
            }
        }
    }
}

/// A ParaView snapshot of the current state: bodies and pores as polygons, force chains
/// as lines (VTK pieces carry one or the other).
fn snapshot(test: &ShearTest) -> (PolyData, PolyData) {
    // Outline by outline into the piece: a list of them all first would hold every
    // point twice (about 4 MB on 10,000 discs).
    let mut data = PolyData::new();
    let mut kind = Vec::new();
    let mut pressure = Vec::new();
    for_each_outline(test, |outline, u| {
        data.add_polygon(&outline);
        kind.push(if u.is_some() { 1.0 } else { 0.0 });
        pressure.push(u.unwrap_or(0.0));
    });
    let ring = test.simulation.boundary().walls().vertices();
    data.add_polygon(ring);
    kind.push(2.0);
    pressure.push(0.0);
    data.polygon_data("kind (0 particle, 1 pore, 2 ring)", kind);
    data.polygon_data("pore_pressure [Pa]", pressure);
    let centres = test.simulation.particles().centres();
    let mut chains = PolyData::new();
    let mut forces = Vec::new();
    for c in test.simulation.contacts().iter() {
        if let (poredem_dem::Body::Particle(a), poredem_dem::Body::Particle(b)) =
            (c.pair.a, c.pair.b)
        {
            chains.add_line(centres[a], centres[b]);
            forces.push(c.normal_force);
        }
    }
    chains.line_data("normal_force [N]", forces);
    (data, chains)
}

/// Write the snapshot pair `<stem>.vtp` (particles, pores, ring) and
/// `<stem>_contacts.vtp` (force chains) in `dir`.
fn write_snapshot(test: &ShearTest, dir: &Path, stem: &str) -> Result<(), DriverError> {
    let (bodies, chains) = snapshot(test);
    let path = dir.join(format!("{stem}.vtp"));
    bodies.write(&path).map_err(|e| DriverError::io(&path, e))?;
    let path = dir.join(format!("{stem}_contacts.vtp"));
    chains.write(&path).map_err(|e| DriverError::io(&path, e))
}

fn column(rows: &[Row], f: impl Fn(&Row) -> (f64, f64)) -> Vec<(f64, f64)> {
    rows.iter()
        .map(f)
        .filter(|(x, y)| x.is_finite() && y.is_finite())
        .collect()
}

/// The rows of a `timeseries.csv` written by a run.
///
/// # Errors
/// I/O errors; a header that is not this version's columns ([`std::io::ErrorKind::InvalidData`]).
pub fn read_rows(path: &Path) -> std::io::Result<Vec<Row>> {
    let (header, values) = crate::output::timeseries::read_series(path)?;
    let expected: Vec<String> = COLUMNS
        .iter()
        .map(|c| format!("{} [{}]", c.name, c.unit))
        .collect();
    if header != expected {
        return Err(std::io::Error::new(
            std::io::ErrorKind::InvalidData,
            format!(
                "{}: the columns are not those this version writes ({} columns, expected {})",
                path.display(),
                header.len(),
                expected.len()
            ),
        ));
    }
    Ok(values.iter().filter_map(|v| Row::from_values(v)).collect())
}

/// `poredem plot DIR`: redraw the time-series figures of a run directory from its
/// `timeseries.csv` into `DIR/plots/` (the final-state figures need the run itself).
///
/// # Errors
/// A directory without a readable time series; drawing or I/O errors.
pub fn plot_directory(dir: &Path) -> Result<Vec<String>, DriverError> {
    let series = dir.join("timeseries.csv");
    let rows = read_rows(&series).map_err(|e| DriverError::io(&series, e))?;
    let coupled = rows.iter().any(|r| r.pore_pressure != 0.0);
    write_series_plots(&dir.join("plots"), &rows, coupled)
}

fn write_plots(dir: &Path, rows: &[Row], test: &ShearTest) -> Result<Vec<String>, DriverError> {
    let mut files = write_series_plots(dir, rows, test.coupling.is_some())?;
    files.extend(write_state_plots(dir, test)?);
    Ok(files)
}

fn write_series_plots(dir: &Path, rows: &[Row], coupled: bool) -> Result<Vec<String>, DriverError> {
    std::fs::create_dir_all(dir).map_err(|e| DriverError::io(dir, e))?;
    let pct = 100.0;
    let kpa = 1e-3;
    let mut charts = vec![
        (
            "q_axial_strain",
            Chart {
                title: "Deviator stress".into(),
                x_label: "axial strain ε_a [%]".into(),
                y_label: "q = (σ1 − σ2)/2 [kPa]".into(),
                series: vec![Series::line(
                    "q",
                    column(rows, |r| (pct * r.axial_strain, kpa * r.deviator_stress)),
                )],
            },
        ),
        (
            "stress_path",
            Chart {
                title: "Effective stress path".into(),
                x_label: "p′ [kPa]".into(),
                y_label: "q [kPa]".into(),
                series: vec![Series::line(
                    "q–p′",
                    column(rows, |r| {
                        (
                            kpa * r.mean_effective_stress,
                            kpa * r.effective_deviator_stress,
                        )
                    }),
                )],
            },
        ),
        (
            "descriptors_axial_strain",
            Chart {
                title: "Micromechanical descriptors".into(),
                x_label: "axial strain ε_a [%]".into(),
                y_label: "[-]".into(),
                series: vec![
                    Series::line("γ", column(rows, |r| (pct * r.axial_strain, r.gamma))),
                    Series::line(
                        "a_n",
                        column(rows, |r| (pct * r.axial_strain, r.fabric_anisotropy)),
                    ),
                    Series::line(
                        "a_f",
                        column(rows, |r| (pct * r.axial_strain, r.normal_force_anisotropy)),
                    ),
                    Series::line("sin φ", column(rows, |r| (pct * r.axial_strain, r.sin_phi))),
                    Series::line(
                        "sin φ (a_n + a_f)/2",
                        column(rows, |r| (pct * r.axial_strain, r.sin_phi_predicted)),
                    ),
                ],
            },
        ),
        (
            "void_ratio_axial_strain",
            Chart {
                title: "Void ratio and floaters".into(),
                x_label: "axial strain ε_a [%]".into(),
                y_label: "e [-]".into(),
                series: vec![Series::line(
                    "e",
                    column(rows, |r| (pct * r.axial_strain, r.void_ratio)),
                )],
            },
        ),
    ];
    if coupled {
        charts.push((
            "pore_pressure_axial_strain",
            Chart {
                title: "Excess pore pressure".into(),
                x_label: "axial strain ε_a [%]".into(),
                y_label: "ū [kPa]".into(),
                series: vec![
                    Series::line(
                        "ū",
                        column(rows, |r| (pct * r.axial_strain, kpa * r.pore_pressure)),
                    ),
                    Series::line(
                        "p − p′",
                        column(rows, |r| {
                            (
                                pct * r.axial_strain,
                                kpa * (r.mean_total_stress - r.mean_effective_stress),
                            )
                        }),
                    ),
                ],
            },
        ));
    }
    let mut files = Vec::new();
    for (stem, chart) in &charts {
        files.extend(write_chart(dir, stem, chart)?);
    }
    Ok(files)
}

/// Write `chart` as `dir/<stem>.png` and `.svg`; returns their names as listed in
/// `run.json` (relative to the run directory, under `plots/`).
pub(crate) fn write_chart(
    dir: &Path,
    stem: &str,
    chart: &Chart,
) -> Result<[String; 2], DriverError> {
    chart
        .write(dir, stem)
        .map_err(|e| DriverError::io(dir, e))?;
    Ok([format!("plots/{stem}.png"), format!("plots/{stem}.svg")])
}

/// The picture of a prepared sample (`experiment = "prepare"`): particles, ring and force
/// chains (there is no fluid yet).
fn write_prepared_picture(
    dir: &Path,
    simulation: &poredem_dem::Simulation<poredem_dem::Ring>,
    sample: &PreparedSample,
) -> Result<Vec<String>, DriverError> {
    std::fs::create_dir_all(dir).map_err(|e| DriverError::io(dir, e))?;
    let particles = simulation.particles();
    let mut outlines: Vec<Vec<DVec2>> = (0..particles.len())
        .map(|i| particles.shape(i).polygonise(24))
        .collect();
    outlines.push(simulation.boundary().walls().vertices().to_vec());
    let chains = force_chains(simulation);
    let picture = AssemblyPicture {
        title: format!(
            "Prepared: {} particles, e = {:.3}, γ = {:.2}, {} floaters",
            sample.particles, sample.void_ratio, sample.gamma, sample.floaters
        ),
        outlines,
        pores: Vec::new(),
        chains,
        value_label: String::new(),
    };
    picture
        .write(dir, "assembly_prepared")
        .map_err(|e| DriverError::io(dir, e))?;
    Ok(vec![
        "plots/assembly_prepared.png".into(),
        "plots/assembly_prepared.svg".into(),
    ])
}

/// The particle–particle contacts as (centre, centre, normal force) for the pictures.
fn force_chains(
    simulation: &poredem_dem::Simulation<poredem_dem::Ring>,
) -> Vec<(DVec2, DVec2, f64)> {
    let centres = simulation.particles().centres();
    simulation
        .contacts()
        .iter()
        .filter_map(|c| match (c.pair.a, c.pair.b) {
            (poredem_dem::Body::Particle(a), poredem_dem::Body::Particle(b)) => {
                Some((centres[a], centres[b], c.normal_force))
            }
            _ => None,
        })
        .collect()
}

fn write_state_plots(dir: &Path, test: &ShearTest) -> Result<Vec<String>, DriverError> {
    let mut files = Vec::new();
    let mut analyzer = poredem_micro::Analyzer::new(poredem_micro::AnalysisConfig::default())
        .map_err(|e| DriverError::Simulation {
            stage: "micromechanics",
            message: e.to_string(),
        })?;
    let d = descriptors(&test.simulation, &mut analyzer)?;
    let half: Vec<f64> = d
        .histogram
        .bin_centres
        .iter()
        .zip(&d.histogram.density)
        .filter(|(c, _)| **c < std::f64::consts::PI)
        .map(|(_, v)| *v)
        .collect();
    let fabric = d.moment_fit.fabric;
    let rose = Rose {
        title: format!("Contact normals at the end (a_n = {:.3})", fabric.a_n),
        density: half,
        fit: Some(
            (0..360)
                .map(|k| fabric.density(k as f64 * std::f64::consts::TAU / 360.0))
                .collect(),
        ),
    };
    rose.write(dir, "rose_final")
        .map_err(|e| DriverError::io(dir, e))?;
    files.push("plots/rose_final.png".into());
    files.push("plots/rose_final.svg".into());
    let (mut shapes, pores) = outlines(test);
    shapes.push(test.simulation.boundary().walls().vertices().to_vec());
    let chains = force_chains(&test.simulation);
    let picture = AssemblyPicture {
        title: format!("Final state at ε_a = {:.2} %", 100.0 * test.axial_strain()),
        outlines: shapes,
        pores,
        chains,
        value_label: "pore pressure u [Pa]".into(),
    };
    picture
        .write(dir, "assembly_final")
        .map_err(|e| DriverError::io(dir, e))?;
    files.push("plots/assembly_final.png".into());
    files.push("plots/assembly_final.svg".into());
    Ok(files)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn row(axial_strain: f64, lateral_stress: f64) -> Row {
        Row {
            axial_strain,
            lateral_stress,
            ..Row::default()
        }
    }

    #[test]
    fn the_lateral_stress_error_is_the_largest_after_one_percent_of_strain() {
        // The start-up overshoot before 1 % does not count; the later, smaller one does.
        let rows = [
            row(0.0, 100e3),
            row(0.005, 160e3),
            row(0.012, 103e3),
            row(0.02, 92e3),
            row(0.03, 101e3),
        ];
        let error = LateralStressError::of(&rows, 100e3).unwrap();
        assert!((error.largest - 0.08).abs() < 1e-12, "{error:?}");
        assert_eq!(error.at_axial_strain, 0.02);
        assert!(error.largest > LATERAL_STRESS_WARNING);
        // No row after 1 %: nothing to report.
        assert_eq!(LateralStressError::of(&rows[..2], 100e3), None);
    }
}
