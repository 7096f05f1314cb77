//! `poredem`: the command line. With no argument it runs the built-in default (a small
//! undrained biaxial test that writes its plots); `run CONFIG` runs a TOML experiment,
//! `check CONFIG` validates one without running, `template KIND` prints a complete config.

use std::path::PathBuf;
use std::process::ExitCode;

use clap::{Parser, Subcommand};
use poredem::DriverError;
use poredem::config::{ExperimentKind, RunConfig};

/// Fluid-coupled DEM of saturated granular media in 2D.
#[derive(Parser, Debug)]
#[command(name = "poredem", version, about, long_about = None)]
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
    let summary = poredem::run::run(config, &dir, !quiet)?;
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
    Ok(())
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
