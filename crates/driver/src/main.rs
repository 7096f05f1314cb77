//! `poredem`: the command line. With no argument it runs the built-in default (a small
//! undrained biaxial test that writes its plots); `run CONFIG` runs a TOML experiment,
//! `check CONFIG` validates one without running, `template KIND` prints a complete config,
//! `resume DIR` continues a stopped run from its last checkpoint.

use std::path::PathBuf;
use std::process::ExitCode;

use clap::{Parser, Subcommand};
use poredem::DriverError;
use poredem::config::{ExperimentKind, RunConfig};
use poredem::suite::SuiteScale;

fn parse_scale(text: &str) -> Result<SuiteScale, String> {
    let (particles, strain) = text
        .split_once(',')
        .ok_or_else(|| format!("`{text}`: expected PARTICLES,STRAIN, e.g. 10000,0.1"))?;
    let particles: usize = particles
        .trim()
        .parse()
        .map_err(|e| format!("particles `{particles}`: {e}"))?;
    let axial_strain: f64 = strain
        .trim()
        .parse()
        .map_err(|e| format!("strain `{strain}`: {e}"))?;
    if !(50..=200_000).contains(&particles) {
        return Err(format!("particles = {particles}: allowed 50 to 200000"));
    }
    if !(axial_strain > 0.0 && axial_strain <= 0.5) {
        return Err(format!("strain = {axial_strain}: allowed (0, 0.5]"));
    }
    Ok(SuiteScale {
        particles,
        axial_strain,
    })
}

/// Size rayon's pool from `numerics.threads` (0 = all cores); results do not depend on it.
fn set_threads(threads: usize) {
    if threads > 0 {
        // Fails only if the pool was built already, which leaves the earlier size.
        let _ = rayon::ThreadPoolBuilder::new()
            .num_threads(threads)
            .build_global();
    }
}

/// Fluid-coupled DEM of saturated granular media in 2D.
#[derive(Parser, Debug)]
#[command(
    name = "poredem",
    version,
    about,
    long_about = None,
    after_help = "Examples:\n  \
    poredem                                   the built-in default: a small loose sample, undrained to 5 %\n  \
    poredem template undrained > my.toml      a complete config with every default\n  \
    poredem check my.toml                     validate it without running\n  \
    poredem run my.toml --out runs/my         run it (timeseries.csv, run.json, snapshots/, plots/)\n  \
    poredem resume runs/my                    continue it after a kill, bit for bit\n  \
    poredem suite void-ratio --scale 400,0.05 a thesis programme at small scale\n  \
    poredem suite void-ratio --base my.toml   every case starting from your config\n  \
    poredem plot runs/my                      redraw the figures from timeseries.csv"
)]
struct Cli {
    #[command(subcommand)]
    command: Option<Command>,
    /// Hide the progress bar.
    #[arg(long, global = true)]
    quiet: bool,
}

#[derive(Subcommand, Debug)]
enum Command {
    /// Run the experiment a TOML config describes.
    Run {
        /// The config file.
        config: PathBuf,
        /// Run directory (default: the config's `output.directory`, else runs/<experiment>).
        #[arg(long)]
        out: Option<PathBuf>,
    },
    /// Run one of the thesis' test programs: void-ratio (samples A–D, C-count), confining
    /// (B, E, F, G), confining-count (the same with B by the thesis' floater count),
    /// cv-vs-coupled, permeability (I–V, and VI–VIII below the thesis' range),
    /// state-lines. Cases run in parallel.
    Suite {
        /// Suite name.
        name: String,
        /// Particles and final axial strain of every case, e.g. `10000,0.1` for the
        /// thesis' size (default `400,0.05`: minutes).
        #[arg(long, value_parser = parse_scale)]
        scale: Option<SuiteScale>,
        /// Output directory (default runs/suite-<name>).
        #[arg(long)]
        out: Option<PathBuf>,
        /// A config every case starts from instead of the built-in run's (material,
        /// fluid, preparation settings, numerics); the suite still sets the experiment,
        /// the fields it varies, the particles and the strain.
        #[arg(long, value_name = "CONFIG")]
        base: Option<PathBuf>,
        /// Continue a stopped suite in its directory: finished cases are kept, stopped
        /// ones resume from their last checkpoint, the others run (a case whose recorded
        /// config differs from this suite's runs afresh).
        #[arg(long)]
        resume: bool,
        /// Run only these cases, comma-separated (e.g. `--cases III,VIII`); the reports
        /// then cover them alone. A resumed or redrawn suite keeps its selection.
        #[arg(long, value_delimiter = ',', value_name = "NAMES")]
        cases: Vec<String>,
    },
    /// Continue a stopped run (killed, crashed, out of time) from its last checkpoint;
    /// the time series comes out bit for bit as an uninterrupted run's. A suite directory
    /// (one with suite.json) continues the whole suite as `suite --resume` does.
    Resume {
        /// The run or suite directory.
        dir: PathBuf,
    },
    /// Redraw the time-series figures of a run directory from its timeseries.csv. On a
    /// suite directory (one with suite.json), redraw every case's figures, the comparison
    /// figures, summary.csv and the suite's report from what the cases wrote, running
    /// nothing.
    Plot {
        /// The run or suite directory.
        dir: PathBuf,
    },
    /// Validate a config without running it.
    Check {
        /// The config file.
        config: PathBuf,
    },
    /// Print a complete config of one experiment with every default (undrained,
    /// constant-volume, drained, prepare, or "default" for the built-in run).
    Template {
        /// Experiment name.
        experiment: String,
    },
}

fn main() -> ExitCode {
    poredem::allocator::map_large_allocations();
    let cli = Cli::parse();
    match execute(cli) {
        Ok(()) => ExitCode::SUCCESS,
        Err(error) => {
            eprintln!("error: {error}");
            ExitCode::FAILURE
        }
    }
}

fn run(config: &RunConfig, dir: PathBuf, quiet: bool) -> Result<(), DriverError> {
    set_threads(config.numerics.threads);
    let summary = poredem::run::run(config, &dir, !quiet)?;
    report(&dir, &summary);
    Ok(())
}

fn report(dir: &std::path::Path, summary: &poredem::run::RunSummary) {
    println!("run directory: {}", dir.display());
    if let Some(row) = &summary.last_row {
        println!(
            "final state: ε_a = {:.2} %, q = {:.1} kPa, p' = {:.1} kPa, ū = {:.1} kPa, e = {:.3}, γ = {:.2}",
            100.0 * row.axial_strain,
            row.deviator_stress / 1e3,
            row.mean_effective_stress / 1e3,
            row.pore_pressure / 1e3,
            row.void_ratio,
            row.gamma
        );
    }
    println!(
        "preparation {:.1} s, shearing {:.1} s ({} steps); files: {}",
        summary.preparation_seconds,
        summary.shearing_seconds,
        summary.steps,
        summary.files.join(", ")
    );
}

fn execute(cli: Cli) -> Result<(), DriverError> {
    match cli.command {
        None => {
            let config = RunConfig::builtin();
            let dir = config.run_directory();
            run(&config, dir, cli.quiet)
        }
        Some(Command::Run { config, out }) => {
            let config = RunConfig::load(&config)?;
            let dir = out.unwrap_or_else(|| config.run_directory());
            run(&config, dir, cli.quiet)
        }
        Some(Command::Suite {
            name,
            scale,
            out,
            base,
            resume,
            cases,
        }) => {
            let scale = scale.unwrap_or_default();
            let template = match &base {
                Some(path) => poredem::config::RunConfig::load(path)?,
                None => poredem::config::RunConfig::builtin(),
            };
            let dir = out.unwrap_or_else(|| PathBuf::from(format!("runs/suite-{name}")));
            if !cli.quiet {
                eprintln!(
                    "suite {name}: {} particles to {:.1} % axial strain per case, into {}{}",
                    scale.particles,
                    100.0 * scale.axial_strain,
                    dir.display(),
                    if resume { " (resuming)" } else { "" }
                );
            }
            let options = poredem::suite::SuiteOptions {
                progress: !cli.quiet,
                resume,
                only: cases,
            };
            let result = poredem::suite::run_suite_with(&name, scale, &template, &dir, options)?;
            print_suite(&result);
            Ok(())
        }
        Some(Command::Resume { dir }) => {
            if dir.join(poredem::suite::SUITE_FILE).is_file() {
                let suite = poredem::suite::resume_suite(&dir, !cli.quiet)?;
                report_suite(&dir, cli.quiet, "resumed", &suite);
                return Ok(());
            }
            // The thread count does not change the results; take the recorded one.
            let summary = poredem::run::resume(&dir, !cli.quiet)?;
            report(&dir, &summary);
            Ok(())
        }
        Some(Command::Plot { dir }) => {
            if dir.join(poredem::suite::SUITE_FILE).is_file() {
                let suite = poredem::suite::plot_suite(&dir, !cli.quiet)?;
                report_suite(&dir, cli.quiet, "redrawn", &suite);
                return Ok(());
            }
            let files = poredem::run::plot_directory(&dir)?;
            println!("{}: {}", dir.display(), files.join(", "));
            Ok(())
        }
        Some(Command::Check { config: path }) => {
            let config = RunConfig::load(&path)?;
            println!(
                "{}: valid {} config ({} particles, to {:.1} % axial strain)",
                path.display(),
                config.experiment.name(),
                config.sample.particles,
                100.0 * config.loading.axial_strain
            );
            Ok(())
        }
        Some(Command::Template { experiment }) => {
            let config = match experiment.as_str() {
                "default" => RunConfig::builtin(),
                "undrained" => RunConfig::default_for(ExperimentKind::Undrained),
                "constant-volume" => RunConfig::default_for(ExperimentKind::ConstantVolume),
                "drained" => RunConfig::default_for(ExperimentKind::Drained),
                "prepare" => RunConfig::default_for(ExperimentKind::Prepare),
                other => {
                    return Err(DriverError::InvalidConfig {
                        file: "command line".into(),
                        problems: vec![format!(
                            "`template {other}`: allowed are default, undrained, constant-volume, drained, prepare"
                        )],
                    });
                }
            };
            print!("{}", config.to_toml());
            Ok(())
        }
    }
}

/// The state lines of the `state-lines` suite, one line each (the whole report is in
/// `state_lines.json`).
fn print_state_lines(report: &poredem_micro::StateLineReport) {
    for (label, line) in [
        ("critical state line (drained)", &report.critical_state_line),
        ("steady state line (undrained)", &report.steady_state_line),
    ] {
        match line {
            Some(l) => println!(
                "{label}: e = {:.4} {} ln(p′/1 kPa), R² = {}; γ = {:.3} {} ln(p′/1 kPa); \
                 {} states, p′ = {:.0}–{:.0} kPa",
                l.e_gamma,
                signed(-l.lambda, 4),
                l.void_ratio
                    .r_squared
                    .map_or("–".to_owned(), |r| format!("{r:.3}")),
                l.coordination.intercept,
                signed(l.coordination.slope, 3),
                l.points,
                l.pressure_span[0] / 1e3,
                l.pressure_span[1] / 1e3
            ),
            None => println!("{label}: fewer than two usable ultimate states"),
        }
    }
    if let Some(c) = &report.comparison {
        println!(
            "SSL − CSL: e {:+.4} (mean), λ {:+.4}, γ {:+.3} over p′ = {:.0}–{:.0} kPa{}",
            c.void_ratio_gap.mean,
            c.lambda_difference,
            c.coordination_gap.mean,
            c.pressure_range[0] / 1e3,
            c.pressure_range[1] / 1e3,
            if c.extrapolated {
                " (extrapolated)"
            } else {
                ""
            }
        );
    }
    for (name, why) in &report.excluded {
        let p = match why {
            poredem_micro::Exclusion::NonPositivePressure {
                mean_effective_stress,
            }
            | poredem_micro::Exclusion::OutsidePressureRange {
                mean_effective_stress,
            } => mean_effective_stress,
        };
        println!(
            "not fitted: {name} (p′ = {:.1} kPa, outside {:.0} kPa – {:.0} MPa)",
            p / 1e3,
            poredem::suite::STATE_LINE_PRESSURE_RANGE[0] / 1e3,
            poredem::suite::STATE_LINE_PRESSURE_RANGE[1] / 1e6
        );
    }
}

/// A suite directory's line (what was done to it, unless `quiet`) and its results.
fn report_suite(
    dir: &std::path::Path,
    quiet: bool,
    done: &str,
    (name, result): &(String, poredem::suite::SuiteResult),
) {
    if !quiet {
        eprintln!("suite {name} in {}: {done}", dir.display());
    }
    print_suite(result);
}

/// Each case's peak and last row, and the suite's reports, on standard output.
fn print_suite(result: &poredem::suite::SuiteResult) {
    for (case, outcome) in &result.cases {
        match outcome {
            Ok(rows) => {
                let summary = result.summaries.iter().find(|s| &s.name == case);
                if let (Some(last), Some(s)) = (rows.last(), summary) {
                    let servo = s.lateral_stress_error.map_or(String::new(), |e| {
                        format!("; σ11 within {:.1} % of σ_c after 1 %", 100.0 * e)
                    });
                    println!(
                        "{case}: peak q = {:.1} kPa at ε_a = {:.2} %, ū_max = {:.1} kPa \
                         ({:.2} σ_c); at ε_a = {:.2} %: q = {:.1} kPa ({:.2} of the peak), \
                         p' = {:.1} kPa, ū = {:.1} kPa, e = {:.3}{servo}",
                        s.peak_deviator_stress / 1e3,
                        100.0 * s.axial_strain_at_peak,
                        s.max_pore_pressure / 1e3,
                        s.max_pore_pressure_ratio,
                        100.0 * last.axial_strain,
                        last.deviator_stress / 1e3,
                        s.final_over_peak,
                        last.mean_effective_stress / 1e3,
                        last.pore_pressure / 1e3,
                        last.void_ratio
                    );
                }
            }
            Err(e) => println!("{case}: failed: {e}"),
        }
    }
    if let Some(report) = &result.state_lines {
        print_state_lines(report);
    }
    if let Some(report) = &result.peak_strength {
        print_peak_strength(report);
    }
    if let Some(report) = &result.permeability {
        print_permeability(report);
    }
    println!("comparison plots: {}", result.files.join(", "));
}

/// The line of peak q against σ_c of a `confining` suite (the whole report is in
/// `peak_strength.json`).
fn print_peak_strength(report: &poredem::suite::PeakStrengthReport) {
    for (what, line) in [
        ("peak q", &report.line),
        ("early peak q", &report.early_line),
    ] {
        match line {
            Some(l) => println!(
                "{what} = {:.1} kPa {} σ_c, R² = {} ({} cases)",
                l.intercept / 1e3,
                signed(l.slope, 3),
                l.r_squared.map_or("–".to_owned(), |r| format!("{r:.3}")),
                report.cases.len()
            ),
            None => println!("{what} against σ_c: fewer than two confining stresses"),
        }
    }
}

/// Each `permeability` case's d, Π and peaks over the reference case's (the whole
/// report is in `permeability.json`).
fn print_permeability(report: &poredem::suite::PermeabilityReport) {
    println!(
        "peak q against conduit diameter (over case {}'s):",
        report.reference
    );
    let ratio = |r: Option<f64>| r.map_or("–".to_owned(), |r| format!("{r:.3}"));
    for c in &report.cases {
        let s = &c.summary;
        println!(
            "  {}: d = {:.0} µm, Π = {}; peak {:.2} kPa at {:.2} % ({}), early peak {:.2} kPa \
             at {:.2} % ({})",
            s.name,
            1e6 * c.conduit_diameter,
            s.loading_to_drainage_ratio
                .map_or("–".to_owned(), |p| format!("{p:.2e}")),
            s.peak_deviator_stress / 1e3,
            100.0 * s.axial_strain_at_peak,
            ratio(c.peak_over_reference),
            s.early_peak_deviator_stress / 1e3,
            100.0 * s.axial_strain_at_early_peak,
            ratio(c.early_peak_over_reference),
        );
    }
}

/// `x` as a term of a sum: "+ 0.181" or "− 0.112".
fn signed(x: f64, decimals: usize) -> String {
    let sign = if x < 0.0 { '−' } else { '+' };
    format!("{sign} {:.decimals$}", x.abs())
}
