//! Workspace automation for poredem, run as `cargo xtask <command>`.
//!
//! - `cargo xtask ci` — the checks every commit must pass: `cargo fmt --check`,
//!   `cargo clippy --workspace --all-targets -- -D warnings`, then the README's test command.
//! - `cargo xtask bench [CRATE...]` — the benchmarks of every crate (or of the named ones),
//!   printed with the machine line; each benchmark reports its own medians and ratios.
//! - `cargo xtask doc` — `cargo doc --workspace --no-deps` with warnings as errors.
//! - `cargo xtask package [--allow-dirty] [CRATE...]` — `cargo package --no-verify` of every
//!   published crate (or of the named ones), which checks each manifest's metadata and the
//!   files it ships (README included), then `cargo xtask doc`.
//!
//! It shells out to `cargo` only, so it needs nothing beyond the toolchain.

use std::process::{Command, ExitCode};

/// The test command the README gives; `.ci/run` runs exactly this line too.
const TEST_COMMAND: &[&str] = &["test", "--workspace", "--profile", "ci"];

/// Crates with a criterion benchmark target named after the crate.
const BENCH_CRATES: &[&str] = &["geometry", "dem", "pores", "fluid", "micro", "driver"];

/// Crates published to crates.io (folder names under `crates/`), dependencies first.
const PUBLISHED_CRATES: &[&str] = &["geometry", "micro", "pores", "fluid", "dem", "driver"];

fn main() -> ExitCode {
    let args: Vec<String> = std::env::args().skip(1).collect();
    let result = match args.first().map(String::as_str) {
        Some("ci") => ci(),
        Some("bench") => bench(&args[1..]),
        Some("doc") => doc(),
        Some("package") => package(&args[1..]),
        _ => {
            eprintln!(
                "usage: cargo xtask <ci | bench [CRATE...] | doc | package [--allow-dirty] [CRATE...]>\n\
                 \n  ci       fmt check, clippy -D warnings, and the test command\
                 \n  bench    every crate's benchmarks (or the named crates': {})\
                 \n  doc      rustdoc of the workspace with warnings as errors\
                 \n  package  `cargo package --no-verify` of every published crate (or the\
                 \n           named ones: {}), then `doc`",
                BENCH_CRATES.join(", "),
                PUBLISHED_CRATES.join(", ")
            );
            Err("no command given".to_string())
        }
    };
    match result {
        Ok(()) => ExitCode::SUCCESS,
        Err(message) => {
            eprintln!("xtask: {message}");
            ExitCode::FAILURE
        }
    }
}

fn cargo(args: &[&str]) -> Result<(), String> {
    let cargo = std::env::var("CARGO").unwrap_or_else(|_| "cargo".to_string());
    eprintln!("xtask: cargo {}", args.join(" "));
    let status = Command::new(&cargo)
        .args(args)
        .status()
        .map_err(|e| format!("could not start `{cargo}`: {e}"))?;
    if status.success() {
        Ok(())
    } else {
        Err(format!("`cargo {}` failed ({status})", args.join(" ")))
    }
}

fn ci() -> Result<(), String> {
    cargo(&["fmt", "--all", "--", "--check"])?;
    cargo(&[
        "clippy",
        "--workspace",
        "--all-targets",
        "--",
        "-D",
        "warnings",
    ])?;
    cargo(TEST_COMMAND)
}

fn doc() -> Result<(), String> {
    let status = Command::new(std::env::var("CARGO").unwrap_or_else(|_| "cargo".into()))
        .args(["doc", "--workspace", "--no-deps"])
        .env("RUSTDOCFLAGS", "-D warnings")
        .status()
        .map_err(|e| format!("could not start cargo doc: {e}"))?;
    if status.success() {
        Ok(())
    } else {
        Err("cargo doc reported warnings or errors".into())
    }
}

/// `cargo package --no-verify` of the selected published crates (all by default), then
/// [`doc`]. One `cargo package` call takes every `-p`, so a crate whose poredem
/// dependencies are not on crates.io yet resolves them against the packages of the same
/// call; packaging it alone would look for them on crates.io and fail.
fn package(args: &[String]) -> Result<(), String> {
    let allow_dirty = args.iter().any(|a| a == "--allow-dirty");
    let selected: Vec<&str> = args
        .iter()
        .map(String::as_str)
        .filter(|a| *a != "--allow-dirty")
        .collect();
    for name in &selected {
        if !PUBLISHED_CRATES.contains(name) {
            return Err(format!(
                "unknown crate `{name}`; choose from: {}",
                PUBLISHED_CRATES.join(", ")
            ));
        }
    }
    let crates = if selected.is_empty() {
        PUBLISHED_CRATES.to_vec()
    } else {
        selected
    };
    let packages: Vec<String> = crates.iter().map(|name| package_name(name)).collect();
    let mut command = vec!["package", "--no-verify"];
    if allow_dirty {
        command.push("--allow-dirty");
    }
    for package in &packages {
        command.extend(["-p", package.as_str()]);
    }
    cargo(&command)?;
    doc()
}

/// The package name of the crate in `crates/<name>`.
fn package_name(name: &str) -> String {
    if name == "driver" {
        "poredem".to_string()
    } else {
        format!("poredem-{name}")
    }
}

fn bench(selected: &[String]) -> Result<(), String> {
    for name in selected {
        if !BENCH_CRATES.contains(&name.as_str()) {
            return Err(format!(
                "unknown benchmark `{name}`; choose from: {}",
                BENCH_CRATES.join(", ")
            ));
        }
    }
    print_machine_line();
    let crates: Vec<&str> = if selected.is_empty() {
        BENCH_CRATES.to_vec()
    } else {
        selected.iter().map(String::as_str).collect()
    };
    for name in crates {
        let bench_file = format!("crates/{name}/benches/{name}.rs");
        if !std::path::Path::new(&bench_file).exists() {
            println!("{name}: no benchmark yet ({bench_file} is missing)");
            continue;
        }
        if name == "fluid" {
            run_openpnm_baseline();
        }
        cargo(&["bench", "--package", &package_name(name), "--bench", name])?;
    }
    Ok(())
}

/// Runs the OpenPNM baseline (`bench/openpnm/run.sh` of the shared baselines: installs
/// OpenPNM from PyPI into a venv on first use, solves the same 5,002-pore network and
/// writes `/tmp/poredem-bench/openpnm/out/summary.json`) just before the fluid benchmark,
/// which reads that summary, so the two are timed in the same run on the same machine
/// state. The baselines are looked for in `$POREDEM_BASELINES`, then `../shared/bench`
/// beside the workspace; if neither exists, or the script fails (no network, no
/// python3), the benchmark says so and falls back to its recorded figures.
fn run_openpnm_baseline() {
    let candidates: Vec<std::path::PathBuf> = std::env::var_os("POREDEM_BASELINES")
        .map(std::path::PathBuf::from)
        .into_iter()
        .chain(std::iter::once(std::path::PathBuf::from("../shared/bench")))
        .collect();
    let Some(script) = candidates
        .iter()
        .map(|dir| dir.join("openpnm/run.sh"))
        .find(|p| p.exists())
    else {
        println!("openpnm baseline: no bench/openpnm/run.sh found (set POREDEM_BASELINES)");
        return;
    };
    // A summary left by an earlier run must not pass for this run's.
    let work = std::env::var("WORK").unwrap_or_else(|_| "/tmp/poredem-bench/openpnm".into());
    let _ = std::fs::remove_file(std::path::Path::new(&work).join("out/summary.json"));
    println!("openpnm baseline: bash {}", script.display());
    match Command::new("bash").arg(&script).status() {
        Ok(status) if status.success() => {}
        Ok(status) => println!("openpnm baseline failed ({status}); recorded figures used"),
        Err(e) => println!("openpnm baseline could not start ({e}); recorded figures used"),
    }
}

/// One line naming the machine the figures come from: CPU model, cores, memory.
fn print_machine_line() {
    let cpu = std::fs::read_to_string("/proc/cpuinfo")
        .ok()
        .and_then(|text| {
            text.lines()
                .find(|l| l.starts_with("model name"))
                .and_then(|l| l.split(':').nth(1))
                .map(|s| s.trim().to_string())
        })
        .unwrap_or_else(|| "unknown CPU".to_string());
    let cores = std::thread::available_parallelism()
        .map(|n| n.get())
        .unwrap_or(1);
    let memory = std::fs::read_to_string("/proc/meminfo")
        .ok()
        .and_then(|text| {
            text.lines()
                .find(|l| l.starts_with("MemTotal"))
                .and_then(|l| l.split_whitespace().nth(1))
                .and_then(|kib| kib.parse::<f64>().ok())
        })
        .map(|kib| format!("{:.1} GiB", kib / 1024.0 / 1024.0))
        .unwrap_or_else(|| "unknown memory".to_string());
    println!("machine: {cpu}, {cores} cores, {memory}");
}
