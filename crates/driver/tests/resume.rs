//! Checkpoints and exact resume: a run killed with SIGKILL at a random moment and resumed
//! writes the very bytes of an uninterrupted run; a run stopped before its first
//! checkpoint starts again and does the same; a diverging run stops with its last good
//! checkpoint, from which a resume meets the same failure at the same step; grains set
//! flying trip the kinetic-energy check; a write failure mid-run stops the run cleanly and
//! keeps what was written; prepared samples are reused bit for bit; and every mismatched
//! or corrupt file is refused by name.

use std::path::{Path, PathBuf};
use std::process::{Child, Command, Stdio};
use std::sync::OnceLock;
use std::time::{Duration, Instant};

use poredem::DriverError;
use poredem::config::{ExperimentKind, RunConfig};
use poredem::experiment::{SAMPLE_FILE, ShearTest, prepare_or_load};
use poredem::run::{CHECKPOINT_FILE, resume, run};
use poredem::scaling::Scaling;

fn scratch(name: &str) -> PathBuf {
    let dir = Path::new(env!("CARGO_TARGET_TMPDIR"))
        .join("resume")
        .join(name);
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).unwrap();
    dir
}

fn base_config(experiment: ExperimentKind) -> RunConfig {
    let mut config = RunConfig::default_for(experiment);
    config.sample.particles = 120;
    // Moist tamping (the default): a loose sample whose contacts load up while it is
    // sheared, so overlaps grow (the divergence test needs that).
    config.material.stiffness_number = 1000.0;
    config.loading.axial_strain = 0.02;
    config.output.rows_per_percent = 20;
    config.output.snapshots = 3;
    config.output.checkpoint_every_rows = 2;
    config.output.plots = false;
    config.output.progress = false;
    config
}

/// The sample file of one `prepare` run, shared by the tests.
fn sample_file() -> &'static Path {
    static FILE: OnceLock<PathBuf> = OnceLock::new();
    FILE.get_or_init(|| {
        let dir = scratch("prepared");
        run(&base_config(ExperimentKind::Prepare), &dir, false).unwrap();
        dir.join(SAMPLE_FILE)
    })
}

/// An undrained run of the shared sample.
fn undrained() -> RunConfig {
    let mut config = base_config(ExperimentKind::Undrained);
    config.sample.file = sample_file().to_path_buf();
    config
}

/// Every file of a run directory but run.json (its wall times differ), by relative path.
fn outputs(dir: &Path) -> Vec<(PathBuf, Vec<u8>)> {
    let mut files = Vec::new();
    let mut stack = vec![dir.to_path_buf()];
    while let Some(d) = stack.pop() {
        for entry in std::fs::read_dir(&d).unwrap() {
            let path = entry.unwrap().path();
            if path.is_dir() {
                stack.push(path);
            } else if path.file_name().unwrap() != "run.json" {
                let bytes = std::fs::read(&path).unwrap();
                files.push((path.strip_prefix(dir).unwrap().to_path_buf(), bytes));
            }
        }
    }
    files.sort();
    files
}

fn assert_same_outputs(reference: &Path, other: &Path) {
    let (a, b) = (outputs(reference), outputs(other));
    let names = |f: &[(PathBuf, Vec<u8>)]| f.iter().map(|(p, _)| p.clone()).collect::<Vec<_>>();
    assert_eq!(
        names(&a),
        names(&b),
        "the two run directories hold other files"
    );
    for ((path, x), (_, y)) in a.iter().zip(&b) {
        assert!(
            x == y,
            "{} differs from the uninterrupted run's",
            path.display()
        );
    }
    // run.json differs in its wall times, but the hydraulics measured as the shearing
    // started are carried through a resume.
    let hydraulics = |dir: &Path| {
        let text = std::fs::read_to_string(dir.join("run.json")).unwrap();
        serde_json::from_str::<serde_json::Value>(&text).unwrap()["hydraulics"].clone()
    };
    assert_eq!(
        hydraulics(reference),
        hydraulics(other),
        "run.json's hydraulics"
    );
}

fn finished(dir: &Path) -> bool {
    let text = std::fs::read_to_string(dir.join("run.json")).unwrap();
    let value: serde_json::Value = serde_json::from_str(&text).unwrap();
    value["finished"] == serde_json::Value::Bool(true)
}

fn poredem(args: &[&str]) -> Command {
    let mut command = Command::new(env!("CARGO_BIN_EXE_poredem"));
    command
        .args(args)
        .stdout(Stdio::null())
        .stderr(Stdio::piped());
    command
}

/// Spawn `poredem run` and wait until its first checkpoint exists; `None` if the run
/// ended before writing one.
fn spawn_until_first_checkpoint(config_path: &Path, dir: &Path) -> Option<Child> {
    let args = [
        "run",
        config_path.to_str().unwrap(),
        "--out",
        dir.to_str().unwrap(),
        "--quiet",
    ];
    spawn_until_a_checkpoint(&args, &[dir.to_path_buf()])
}

/// Spawn `poredem ARGS` and wait until a checkpoint exists in one of `run_dirs`; `None` if
/// the program ended before.
fn spawn_until_a_checkpoint(args: &[&str], run_dirs: &[PathBuf]) -> Option<Child> {
    let mut child: Child = poredem(args).spawn().unwrap();
    let started = Instant::now();
    while !run_dirs.iter().any(|d| d.join(CHECKPOINT_FILE).exists()) {
        if child.try_wait().unwrap().is_some() {
            return None;
        }
        assert!(
            started.elapsed() < Duration::from_secs(120),
            "no checkpoint after 2 minutes"
        );
        std::thread::sleep(Duration::from_millis(1));
    }
    Some(child)
}

/// Spawn `poredem run` and SIGKILL it `delay` after its first checkpoint appears.
/// Returns whether the kill landed while the run was still going.
fn run_and_kill(config_path: &Path, dir: &Path, delay: Duration) -> bool {
    let Some(mut child) = spawn_until_first_checkpoint(config_path, dir) else {
        return false;
    };
    std::thread::sleep(delay);
    let running = child.try_wait().unwrap().is_none();
    child.kill().unwrap(); // SIGKILL on Unix: no destructor, no flush runs.
    child.wait().unwrap();
    running
}

#[test]
fn a_run_killed_with_sigkill_at_a_random_moment_resumes_to_the_same_bytes() {
    let config = undrained();
    let reference = scratch("reference");
    let summary = run(&config, &reference, false).unwrap();
    assert!(
        summary.hydraulics.is_some(),
        "an undrained run reports its hydraulics"
    );
    let work = scratch("killed");
    let config_path = work.join("config.toml");
    std::fs::write(&config_path, config.to_toml()).unwrap();
    // A random moment after the first checkpoint: the kill may land mid-step, mid-row,
    // mid-snapshot or mid-checkpoint. Halve the delay until it lands before the end.
    let nanos = std::time::SystemTime::now()
        .duration_since(std::time::UNIX_EPOCH)
        .unwrap()
        .subsec_nanos();
    let mut delay = Duration::from_micros(u64::from(nanos % 300_000));
    let dir = work.join("run");
    let mut landed = false;
    for _ in 0..8 {
        let _ = std::fs::remove_dir_all(&dir);
        if run_and_kill(&config_path, &dir, delay) {
            landed = true;
            break;
        }
        delay /= 2;
    }
    assert!(landed, "every kill came after the run had finished");
    assert!(!finished(&dir), "a killed run must not say it finished");
    let output = poredem(&["resume", dir.to_str().unwrap(), "--quiet"])
        .output()
        .unwrap();
    assert!(
        output.status.success(),
        "resume after a kill {delay:?} past the first checkpoint failed: {}",
        String::from_utf8_lossy(&output.stderr)
    );
    assert!(finished(&dir));
    assert!(
        !dir.join(CHECKPOINT_FILE).exists(),
        "a finished run keeps no checkpoint"
    );
    assert_same_outputs(&reference, &dir);
}

#[test]
fn a_run_stopped_before_its_first_checkpoint_starts_again_to_the_same_bytes() {
    let config = undrained();
    let reference = scratch("reference-early");
    run(&config, &reference, false).unwrap();
    // The state a kill during the first rows leaves: run.json not finished, a partial
    // time series (here a torn line), no checkpoint.
    let dir = scratch("early");
    run(&config, &dir, false).unwrap();
    let summary = std::fs::read_to_string(dir.join("run.json")).unwrap();
    std::fs::write(
        dir.join("run.json"),
        summary.replace("\"finished\": true", "\"finished\": false"),
    )
    .unwrap();
    let series = std::fs::read_to_string(dir.join("timeseries.csv")).unwrap();
    std::fs::write(dir.join("timeseries.csv"), &series[..series.len() / 3]).unwrap();
    std::fs::remove_dir_all(dir.join("snapshots")).unwrap();
    let summary = resume(&dir, false).unwrap();
    assert!(summary.finished);
    assert_same_outputs(&reference, &dir);
}

#[test]
fn a_finished_run_is_not_resumed() {
    let dir = scratch("finished");
    run(&undrained(), &dir, false).unwrap();
    match resume(&dir, false) {
        Err(DriverError::NothingToResume { dir: named }) => assert_eq!(named, dir),
        other => panic!("expected NothingToResume, got {other:?}"),
    }
}

/// Largest overlap over the smaller semi-minor axis, as the divergence guard measures it.
fn max_overlap_ratio(test: &ShearTest) -> f64 {
    let minor = test.simulation.particles().semi_minor();
    test.simulation
        .contacts()
        .iter()
        .filter_map(|c| {
            let radius = match (c.pair.a, c.pair.b) {
                (poredem_dem::Body::Particle(a), poredem_dem::Body::Particle(b)) => {
                    minor[a].min(minor[b])
                }
                (poredem_dem::Body::Particle(a), _) => minor[a],
                _ => return None,
            };
            Some(c.overlap / radius)
        })
        .fold(0.0, f64::max)
}

#[test]
fn a_diverging_run_stops_with_its_last_good_checkpoint_and_resume_meets_the_same_failure() {
    let mut config = undrained();
    config.numerics.check_every_steps = 1;
    // Find an overlap limit the run exceeds only after its second checkpoint (row 4):
    // the largest overlap ratio over every step up to row 4, and over the whole run.
    let scaling = Scaling::of(&config);
    let (simulation, _) = prepare_or_load(&config, &scaling).unwrap();
    let mut test = ShearTest::new(&config, scaling, simulation).unwrap();
    let (mut early, mut overall, mut rows) = (0.0_f64, 0.0_f64, 0);
    while !test.is_done() {
        if test.step().unwrap().is_some() {
            rows += 1;
        }
        let ratio = max_overlap_ratio(&test);
        overall = overall.max(ratio);
        if rows <= 4 {
            early = early.max(ratio);
        }
    }
    assert!(
        overall > 1.02 * early,
        "overlaps do not grow during shearing (≤ row 4: {early:.4}, all: {overall:.4})"
    );
    config.numerics.max_overlap_ratio = 0.5 * (early + overall);
    let dir = scratch("diverging");
    let first = run(&config, &dir, false).unwrap_err();
    let DriverError::Diverged {
        step,
        ref diagnosis,
        checkpoint: Some(ref checkpoint),
        snapshot: Some(ref snapshot),
    } = first
    else {
        panic!("expected a divergence with a checkpoint and a snapshot, got {first}")
    };
    assert!(
        diagnosis.contains("numerics.max_overlap_ratio"),
        "{diagnosis}"
    );
    assert!(checkpoint.exists() && snapshot.exists());
    assert_eq!(checkpoint, &dir.join(CHECKPOINT_FILE));
    // The failure is reproducible from the checkpoint: same step, same diagnosis.
    match resume(&dir, false) {
        Err(DriverError::Diverged {
            step: again,
            diagnosis: ref said,
            ..
        }) => {
            assert_eq!(again, step);
            assert_eq!(said, diagnosis);
        }
        other => panic!("expected the same divergence, got {other:?}"),
    }
    // A run.json that describes another run does not adopt this checkpoint.
    let summary_path = dir.join("run.json");
    let summary = std::fs::read_to_string(&summary_path).unwrap();
    let mut edited: serde_json::Value = serde_json::from_str(&summary).unwrap();
    edited["config"]["seed"] = serde_json::json!(config.seed + 1);
    std::fs::write(&summary_path, edited.to_string()).unwrap();
    match resume(&dir, false) {
        Err(DriverError::Checkpoint { path, reason }) => {
            assert_eq!(&path, checkpoint);
            assert!(reason.contains("another run"), "{reason}");
        }
        other => panic!("expected the checkpoint to be refused, got {other:?}"),
    }
    std::fs::write(&summary_path, summary).unwrap();
    // A corrupted checkpoint is refused by name, never half-loaded.
    let mut bytes = std::fs::read(checkpoint).unwrap();
    let last = bytes.len() - 1;
    bytes[last] ^= 0x40;
    std::fs::write(checkpoint, &bytes).unwrap();
    match resume(&dir, false) {
        Err(DriverError::Checkpoint { path, reason }) => {
            assert_eq!(&path, checkpoint);
            assert!(reason.contains("checksum"), "{reason}");
        }
        other => panic!("expected a refused checkpoint, got {other:?}"),
    }
}

#[test]
fn a_prepared_sample_is_reused_bit_for_bit_and_a_mismatched_config_is_refused() {
    // Shearing the reused sample equals shearing a freshly prepared one.
    let mut inline = base_config(ExperimentKind::Undrained);
    inline.loading.axial_strain = 0.005;
    let mut reused = inline.clone();
    reused.sample.file = sample_file().to_path_buf();
    let (a, b) = (scratch("inline"), scratch("reused"));
    run(&inline, &a, false).unwrap();
    run(&reused, &b, false).unwrap();
    assert_same_outputs(&a, &b);
    // Keys that differ from the preparing config are named with both values.
    let mut wrong = reused.clone();
    wrong.sample.particles = 121;
    wrong.material.friction = 0.3;
    wrong.seed = 7;
    match run(&wrong, &scratch("wrong"), false) {
        Err(DriverError::InvalidConfig { problems, .. }) => {
            let text = problems.join("\n");
            assert_eq!(problems.len(), 3, "{text}");
            assert!(text.contains("sample.particles = 121"), "{text}");
            assert!(text.contains("sample.particles = 120"), "{text}");
            assert!(text.contains("material.friction = 0.3"), "{text}");
            assert!(text.contains("seed = 7"), "{text}");
        }
        other => panic!("expected the mismatch to be refused, got {other:?}"),
    }
    // A file that is not a sample is refused by name.
    let mut missing = reused;
    missing.sample.file = scratch("missing").join("sample.bin");
    match run(&missing, &scratch("missing-run"), false) {
        Err(DriverError::Io { path, .. }) => assert_eq!(path, missing.sample.file),
        other => panic!("expected an I/O error naming the file, got {other:?}"),
    }
}

#[test]
fn grains_set_flying_are_stopped_by_the_kinetic_energy_check_naming_the_fastest() {
    let config = undrained();
    let scaling = Scaling::of(&config);
    let (simulation, _) = prepare_or_load(&config, &scaling).unwrap();
    let mut test = ShearTest::new(&config, scaling, simulation).unwrap();
    let guard = poredem::guard::Guard::new(&config);
    assert_eq!(
        guard.check(&test),
        Ok(()),
        "the prepared sample is quasi-static"
    );
    // One grain at 100 m/s, ~1,000 times the boundary's speed: its kinetic energy alone is
    // ~100 times 1e-2 σ_c·V for this 120-grain sample.
    let fast = 17;
    test.simulation
        .particles_mut()
        .set_velocity(fast, glam::DVec2::new(100.0, 0.0), 0.0)
        .unwrap();
    let diagnosis = guard.check(&test).unwrap_err();
    assert!(diagnosis.contains("kinetic energy"), "{diagnosis}");
    assert!(
        diagnosis.contains(&format!("particle {fast} at")),
        "{diagnosis}"
    );
    // A row with a NaN where a value must exist is refused naming its column.
    let mut row = test
        .step()
        .unwrap()
        .expect("the first call gives the initial row");
    assert_eq!(guard.check_row(&row), Ok(()));
    row.pore_pressure = f64::NAN;
    let diagnosis = guard.check_row(&row).unwrap_err();
    assert!(diagnosis.contains("`pore_pressure`"), "{diagnosis}");
}

/// Spawn `poredem run`, and once its first checkpoint exists put a file where the
/// snapshot directory is, so the next snapshot write fails mid-run. Returns the exit
/// status and stderr, or `None` if the run ended before the trap was set.
fn run_into_a_write_failure(config_path: &Path, dir: &Path) -> Option<(bool, String)> {
    let child = spawn_until_first_checkpoint(config_path, dir)?;
    // (Set aside, not deleted: the snapshots already written are results.)
    let snapshots = dir.join("snapshots");
    let blocked = std::fs::rename(&snapshots, dir.join("snapshots.aside")).is_ok()
        && std::fs::write(&snapshots, b"not a directory").is_ok();
    let output = child.wait_with_output().unwrap();
    if !blocked || output.status.success() {
        return None;
    }
    Some((
        output.status.success(),
        String::from_utf8_lossy(&output.stderr).into_owned(),
    ))
}

#[test]
fn a_write_failure_mid_run_stops_cleanly_keeps_the_results_and_resumes_to_the_same_bytes() {
    let mut config = undrained();
    config.loading.axial_strain = 0.03;
    config.output.snapshots = 2; // the second snapshot is due at 1.5 % strain
    let reference = scratch("write-failure-reference");
    run(&config, &reference, false).unwrap();
    let work = scratch("write-failure");
    let config_path = work.join("config.toml");
    std::fs::write(&config_path, config.to_toml()).unwrap();
    let dir = work.join("run");
    let mut failure = None;
    for _ in 0..4 {
        let _ = std::fs::remove_dir_all(&dir);
        failure = run_into_a_write_failure(&config_path, &dir);
        if failure.is_some() {
            break;
        }
    }
    let (_, stderr) = failure.expect("the run always ended before the trap was set");
    assert!(
        stderr.contains("snapshots"),
        "the error must name the path: {stderr}"
    );
    // What was written is kept: the checkpoint, run.json and complete rows.
    assert!(dir.join(CHECKPOINT_FILE).exists());
    assert!(!finished(&dir));
    let series = std::fs::read_to_string(dir.join("timeseries.csv")).unwrap();
    assert!(series.lines().count() > 2, "{series}");
    // Clear the obstacle; resume gives the uninterrupted run's bytes.
    std::fs::remove_file(dir.join("snapshots")).unwrap();
    std::fs::rename(dir.join("snapshots.aside"), dir.join("snapshots")).unwrap();
    resume(&dir, false).unwrap();
    assert_same_outputs(&reference, &dir);
}

#[test]
fn a_sample_prepared_at_a_lower_stress_and_consolidated_is_denser_and_carries_the_new_stress() {
    // The thesis' U samples: sample A prepared at 100 kPa, then consolidated under mode 1.
    let base = undrained();
    let (_, loose) = prepare_or_load(&base, &Scaling::of(&base)).unwrap();
    // The stiffness number refers to the preparation stress, so the sample is made exactly
    // as `loose` before it is consolidated.
    let mut config = base_config(ExperimentKind::Undrained);
    config.sample.preparation_stress = config.sample.confining_stress;
    config.sample.confining_stress *= 4.0;
    let (simulation, consolidated) = prepare_or_load(&config, &Scaling::of(&config)).unwrap();
    let target = config.sample.confining_stress;
    assert!(
        (consolidated.mean_stress - target).abs() <= 0.02 * target,
        "mean stress {:.1} kPa after consolidation to {:.1} kPa",
        consolidated.mean_stress / 1e3,
        target / 1e3
    );
    let before = consolidated
        .void_ratio_before_consolidation
        .expect("a consolidated sample records its void ratio before");
    assert_eq!(
        before, loose.void_ratio,
        "the same preparation as the loose sample"
    );
    assert!(
        consolidated.void_ratio < before,
        "e = {:.4} after consolidation, {before:.4} at the preparation stress",
        consolidated.void_ratio,
    );
    assert_eq!(loose.void_ratio_before_consolidation, None);
    assert!((simulation.boundary_stress().mean() - target).abs() <= 0.05 * target);
}

#[test]
fn a_suite_killed_at_a_random_moment_resumes_to_the_same_bytes_and_keeps_its_finished_cases() {
    use poredem::suite::{SUITE_FILE, SuiteOptions, SuiteScale, resume_suite, run_suite_with};
    // cv-vs-coupled: one shared preparation, then two cases side by side.
    let mut template = RunConfig::builtin();
    template.output.plots = false;
    template.output.checkpoint_every_rows = 2;
    let scale = SuiteScale {
        particles: 100,
        axial_strain: 0.01,
    };
    let reference = scratch("suite-reference");
    let expected = run_suite_with(
        "cv-vs-coupled",
        scale,
        &template,
        &reference,
        SuiteOptions::default(),
    )
    .unwrap();
    assert!(expected.cases.iter().all(|(_, r)| r.is_ok()));
    let work = scratch("suite-killed");
    let template_path = work.join("template.toml");
    std::fs::write(&template_path, template.to_toml()).unwrap();
    let dir = work.join("suite");
    let nanos = std::time::SystemTime::now()
        .duration_since(std::time::UNIX_EPOCH)
        .unwrap()
        .subsec_nanos();
    let mut delay = Duration::from_micros(u64::from(nanos % 300_000));
    let mut landed = false;
    for _ in 0..8 {
        let _ = std::fs::remove_dir_all(&dir);
        // The first checkpoint of either case, then a random moment more.
        let args = [
            "suite",
            "cv-vs-coupled",
            "--scale",
            "100,0.01",
            "--base",
            template_path.to_str().unwrap(),
            "--out",
            dir.to_str().unwrap(),
            "--quiet",
        ];
        let cases = [dir.join("coupled"), dir.join("constant-volume")];
        let Some(mut child) = spawn_until_a_checkpoint(&args, &cases) else {
            delay /= 2;
            continue;
        };
        std::thread::sleep(delay);
        let running = child.try_wait().unwrap().is_none();
        child.kill().unwrap();
        child.wait().unwrap();
        if running {
            landed = true;
            break;
        }
        delay /= 2;
    }
    assert!(landed, "every kill came after the suite had finished");
    assert!(dir.join(SUITE_FILE).is_file());
    let output = poredem(&["resume", dir.to_str().unwrap(), "--quiet"])
        .output()
        .unwrap();
    assert!(
        output.status.success(),
        "suite resume after a kill {delay:?} past the first checkpoint failed: {}",
        String::from_utf8_lossy(&output.stderr)
    );
    let bytes = |d: &Path, file: &str| std::fs::read(d.join(file)).unwrap();
    for (case, _) in &expected.cases {
        let series = format!("{case}/timeseries.csv");
        assert!(
            bytes(&reference, &series) == bytes(&dir, &series),
            "case {case}: the resumed suite's time series differs from an uninterrupted one's \
             (killed {delay:?} after the first checkpoint)"
        );
        assert!(finished(&dir.join(case)), "case {case} is not finished");
    }
    assert!(bytes(&reference, "summary.csv") == bytes(&dir, "summary.csv"));
    // Resuming a finished suite keeps every case as it is.
    let modified = |case: &str| {
        std::fs::metadata(dir.join(case).join("timeseries.csv"))
            .unwrap()
            .modified()
            .unwrap()
    };
    let before: Vec<_> = expected.cases.iter().map(|(c, _)| modified(c)).collect();
    // Under another path to its directory, too (a symbolic link: the cases' recorded
    // sample paths are then spelled differently).
    let link = work.join("link-to-suite");
    std::os::unix::fs::symlink(&dir, &link).unwrap();
    let (name, again) = resume_suite(&link, false).unwrap();
    assert_eq!(name, "cv-vs-coupled");
    let after: Vec<_> = expected.cases.iter().map(|(c, _)| modified(c)).collect();
    assert_eq!(before, after, "a finished case was run again");
    assert_eq!(again.summaries, expected.summaries);
    // A case whose recorded config differs from the suite's runs afresh.
    let mut other = template.clone();
    other.material.friction = 0.4;
    let changed = run_suite_with(
        "cv-vs-coupled",
        scale,
        &other,
        &dir,
        SuiteOptions {
            resume: true,
            ..SuiteOptions::default()
        },
    )
    .unwrap();
    assert!(changed.cases.iter().all(|(_, r)| r.is_ok()));
    assert_ne!(changed.summaries, expected.summaries);
    let recorded: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(dir.join("coupled/run.json")).unwrap())
            .unwrap();
    assert_eq!(
        recorded["config"]["material"]["friction"].as_f64(),
        Some(0.4)
    );
}
