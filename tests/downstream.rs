//! Each poredem crate used on its own from another Rust project: builds and runs every
//! binary of the `tests/downstream` workspace, small crates outside this workspace that each
//! depend on ONE poredem crate by path and check physics through its public API only (they
//! exit non-zero when a check fails; their own docs state the closed forms).
//!
//! The binaries are built with `cargo run --manifest-path tests/downstream/Cargo.toml` in a
//! target directory of their own, `<target>/downstream` beside this build's profiles, so the
//! inner cargo never waits on the lock the outer `cargo test` holds on its own build
//! directory. They build in cargo's dev profile of that workspace: the first run compiles
//! the poredem crates and their normal dependencies once (dev-dependencies are not built for
//! a path dependency), later runs only what changed. The inner cargo inherits the
//! environment, so `CARGO_NET_OFFLINE=true` (or `net.offline`) works as for any build; the
//! committed `tests/downstream/Cargo.lock` pins the versions, and cargo adds to it only when
//! a poredem crate gains a dependency.
//!
//! The tests share one mutex so that the inner builds run one at a time: the first builds
//! what all of them need, the others find it built.

use std::path::{Path, PathBuf};
use std::process::Command;
use std::sync::Mutex;
use std::time::Instant;

use poredem_tests::workspace_root;

/// Serialises the inner cargo runs (they share one target directory).
static INNER_CARGO: Mutex<()> = Mutex::new(());

fn downstream_manifest() -> PathBuf {
    workspace_root().join("tests/downstream/Cargo.toml")
}

/// `<target>/downstream`: `CARGO_TARGET_TMPDIR` is `<target>/tmp` for whatever target
/// directory this test was built in (default, `CARGO_TARGET_DIR` or configuration).
fn downstream_target_dir() -> PathBuf {
    Path::new(env!("CARGO_TARGET_TMPDIR"))
        .parent()
        .expect("CARGO_TARGET_TMPDIR lies inside the target directory")
        .join("downstream")
}

/// Builds and runs `binary` of the downstream workspace; panics with its output unless it
/// exits successfully.
fn run_downstream(binary: &str) {
    let members = downstream_members();
    assert!(
        members.iter().any(|m| m == binary),
        "{binary} is not among {members:?}"
    );
    let _guard = INNER_CARGO
        .lock()
        .unwrap_or_else(|poisoned| poisoned.into_inner());
    let cargo = std::env::var_os("CARGO").unwrap_or_else(|| env!("CARGO").into());
    let started = Instant::now();
    let output = Command::new(&cargo)
        .arg("run")
        .arg("--manifest-path")
        .arg(downstream_manifest())
        .args(["--bin", binary])
        .env("CARGO_TARGET_DIR", downstream_target_dir())
        // A configured build directory (`build.build-dir`) would be shared with the outer
        // build and its lock: keep the intermediate artifacts in the same separate place.
        .env("CARGO_BUILD_BUILD_DIR", downstream_target_dir())
        .current_dir(workspace_root().join("tests/downstream"))
        .output()
        .unwrap_or_else(|e| panic!("could not start {}: {e}", cargo.to_string_lossy()));
    let stdout = String::from_utf8_lossy(&output.stdout);
    let stderr = String::from_utf8_lossy(&output.stderr);
    assert!(
        output.status.success(),
        "`cargo run --bin {binary}` in tests/downstream failed ({}):\n--- stdout\n{stdout}\n--- stderr\n{stderr}",
        output.status
    );
    // The binary prints one line per check and a final verdict; both must be there.
    assert!(
        stdout.contains(&format!("{binary}: every check passed")),
        "{binary} exited successfully without its verdict line:\n{stdout}"
    );
    println!(
        "{binary}: built and ran in {:.1} s, {} checks",
        started.elapsed().as_secs_f64(),
        stdout.lines().filter(|l| l.starts_with("ok ")).count()
    );
}

#[test]
fn geometry_alone_gives_disc_overlap_r1_plus_r2_minus_d_lens_areas_and_arc_loads() {
    run_downstream("geometry-only");
}

#[test]
fn micro_alone_gives_the_closed_form_stress_and_anisotropy_of_a_contact_star() {
    run_downstream("micro-only");
}

#[test]
fn fluid_alone_gives_darcy_permeability_proportional_to_d4_and_exact_relaxation() {
    run_downstream("fluid-only");
}

#[test]
fn pores_alone_gives_exact_pore_areas_closed_walls_and_mass_conserving_merges() {
    run_downstream("pores-only");
}

/// The members of `tests/downstream/Cargo.toml` (one binary each, named as the package).
fn downstream_members() -> Vec<String> {
    let manifest = std::fs::read_to_string(downstream_manifest()).expect("readable manifest");
    let members_line = manifest
        .lines()
        .find(|line| line.trim_start().starts_with("members"))
        .expect("a one-line `members = [...]` in tests/downstream/Cargo.toml");
    members_line
        .split('"')
        .skip(1)
        .step_by(2)
        .map(str::to_string)
        .collect()
}

/// A member added to `tests/downstream/Cargo.toml` without a test here would never run.
#[test]
fn every_downstream_member_is_run_by_a_test() {
    let members = downstream_members();
    assert!(members.len() >= 3, "members: {members:?}");
    let this_file = include_str!("downstream.rs");
    for member in &members {
        let call = format!("run_downstream(\"{member}\")");
        assert!(this_file.contains(&call), "no test calls {call}");
    }
}
