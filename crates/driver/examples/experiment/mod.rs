//! One experiment of the library from code, shared by the `prepare`, `undrained`,
//! `constant_volume` and `drained` examples: the built-in run's config (moist-tamped
//! sample A, σ_c = 100 kPa, κ = 1000) with the example's experiment, 400 discs to 8 % as in
//! the user guide's `docs/examples/*.toml`, run by [`poredem::run::run`] into `--out DIR`.
//!
//! Options: `--particles N`, `--strain S` (final axial strain, default 0.08), `--sample FILE` (start from
//! a `prepare` run's `sample.bin` instead of preparing), `--out DIR`.

use poredem::config::{ExperimentKind, RunConfig};

use super::common;

/// Runs `kind` with the options of the command line; prints the run directory, the final
/// state and the files written.
pub fn run(kind: ExperimentKind, default_out: &str) -> Result<(), Box<dyn std::error::Error>> {
    let arguments = common::arguments(default_out)?;
    arguments.only(&["particles", "strain", "sample"])?;
    if let Some(extra) = arguments.positional.first() {
        return Err(format!("unexpected argument `{extra}`; options: --particles N, --strain S, --sample FILE, --out DIR").into());
    }
    let mut config = RunConfig::builtin();
    config.experiment = kind;
    config.sample.particles = arguments.option("particles")?.unwrap_or(400);
    config.loading.axial_strain = arguments.option("strain")?.unwrap_or(0.08);
    config.output.snapshots = 4;
    if let Some(file) = arguments.option::<String>("sample")? {
        config.sample.file = file.into();
    }
    config.output.directory = arguments.out.clone();
    config.validate("command line")?;
    let summary = poredem::run::run(&config, &arguments.out, true)?;
    println!("run directory: {}", arguments.out.display());
    if let Some(sample) = &summary.sample {
        println!(
            "sample: {} particles ({} floaters removed), e = {:.3}, γ = {:.2}",
            sample.particles, sample.floaters_removed, sample.void_ratio, sample.gamma
        );
    }
    if let Some(row) = &summary.last_row {
        println!(
            "final state: ε_a = {:.2} %, q = {:.1} kPa, p' = {:.1} kPa, ū = {:.1} kPa, e = {:.3}",
            100.0 * row.axial_strain,
            row.deviator_stress / 1e3,
            row.mean_effective_stress / 1e3,
            row.pore_pressure / 1e3,
            row.void_ratio
        );
    }
    println!("files: {}", summary.files.join(", "));
    Ok(())
}
