//! End-to-end benchmark of the coupled undrained step (issue "end-to-end performance").
//!
//! Prepares one moist-tamped loose sample (sample A; `POREDEM_BENCH_PARTICLES`, default
//! 10,000 discs; `POREDEM_BENCH_CYCLES` tamping cycles, default 1), then from clones of the
//! same state runs, for 1 and 2 threads, a fixed number of steps
//! (`POREDEM_BENCH_STEPS`, default 2,000) of
//! - the dry DEM under mode 3 (drained biaxial, no fluid), and
//! - the coupled undrained step (pores, fluid, pressure loads),
//!
//! at the default scaled rate (I = 1e-3, κ = 1000). It prints one table: steps/s,
//! particle-steps/s, the split of the coupled step's time by stage, the coupled/dry ratio,
//! the 2-thread/1-thread speed-up, peak memory per particle (VmHWM / particles), and the
//! projected wall time of a test to 10 % strain; and writes it as JSON to
//! `target/bench/driver.json`. Each timing is the median of `POREDEM_BENCH_REPEATS`
//! (default 3) runs of the step block. Run with `cargo xtask bench driver`.
//!
//! Memory is measured twice. The process's own high-water mark (VmHWM) includes the
//! preparation, the prepared sample kept for cloning and every block run, so it overstates
//! what a coupled run needs. The coupled run's own figure comes from a fresh child
//! process (this binary re-run with `POREDEM_BENCH_MEMORY_SAMPLE` set): it reads the
//! prepared sample from a checkpoint file, as `poredem resume` would, runs one block of
//! coupled steps on one thread and reports its VmHWM and its resident set after loading
//! the sample, after building the coupled test, after the first step, at the end and once
//! the test is dropped. With
//! `POREDEM_BENCH_KEEP_SAMPLE` set, the sample checkpoint is kept in `target/bench/` so the
//! child can be re-run alone under a heap profiler. Run alone
//! (`POREDEM_BENCH_MEMORY_SAMPLE=target/bench/driver-sample.ckpt` with the same
//! `POREDEM_BENCH_PARTICLES` and `POREDEM_BENCH_STEPS`), the child also prints on stderr its
//! coupled milliseconds per step, by stage, and the solver's counts: a quick way to
//! compare solver settings on one prepared sample without preparing it again.
//! `POREDEM_BENCH_CHILD_THREADS` (default 1) sets the child's pool size, to compare thread
//! counts the same way.

use std::time::Instant;

use poredem::checkpoint::{read_checkpoint, write_checkpoint};
use poredem::config::{ExperimentKind, RunConfig};
use poredem::experiment::{ShearTest, prepare};
use poredem::scaling::Scaling;
use poredem_dem::Stage;
use serde::Serialize;

fn env_or<T: std::str::FromStr>(name: &str, default: T) -> T {
    std::env::var(name)
        .ok()
        .and_then(|v| v.parse().ok())
        .unwrap_or(default)
}

/// A `/proc/self/status` field in bytes (`VmHWM`: peak resident set; `VmRSS`: current).
fn status_bytes(field: &str) -> Option<u64> {
    let status = std::fs::read_to_string("/proc/self/status").ok()?;
    let line = status
        .lines()
        .find(|l| l.strip_prefix(field).is_some_and(|r| r.starts_with(':')))?;
    let kib: u64 = line.split_whitespace().nth(1)?.parse().ok()?;
    Some(kib * 1024)
}

fn peak_rss_bytes() -> Option<u64> {
    status_bytes("VmHWM")
}

/// Environment variable naming the prepared-sample checkpoint the memory child runs from.
const MEMORY_SAMPLE_VAR: &str = "POREDEM_BENCH_MEMORY_SAMPLE";
/// Checkpoint kind of the prepared sample handed to the memory child.
const SAMPLE_KIND: &str = "bench-prepared-sample";

/// The benchmark's run configuration (the built-in default at the chosen size).
fn bench_config() -> RunConfig {
    config_with_particles(env_or("POREDEM_BENCH_PARTICLES", 10_000))
}

/// The benchmark's run configuration for `particles` discs before floater removal.
fn config_with_particles(particles: usize) -> RunConfig {
    let mut config = RunConfig::builtin();
    config.sample.particles = particles;
    config.sample.tamping_cycles = env_or("POREDEM_BENCH_CYCLES", 1);
    config.loading.axial_strain = 0.5;
    // Every block runs at the full strain rate from its first step, as the figures of
    // docs/performance.md were measured: a start ramp would fill a block of 2,000 steps at
    // 10,000 discs with steps at a fraction of the rate, and fewer topology changes.
    config.loading.ramp_crossings = 0.0;
    config.loading.lateral_start_rate = 0.0;
    config
}

/// Memory of one coupled run in a fresh process (the child's side).
#[derive(Clone, Debug, Serialize, serde::Deserialize)]
struct CoupledRunMemory {
    /// Resident set after reading the sample, before the coupled test is built [bytes].
    rss_after_loading_sample: u64,
    /// Resident set after the coupled test is built (pore network, fluid) [bytes].
    rss_after_building_test: u64,
    /// Resident set after the first coupled step [bytes].
    rss_after_first_step: u64,
    /// Resident set after the block of coupled steps [bytes].
    rss_at_end: u64,
    /// Resident set once the coupled test is dropped [bytes] (what the allocator kept).
    rss_after_dropping_test: u64,
    /// Peak resident set of the child process [bytes].
    peak_rss: u64,
    /// Steps run.
    steps: u64,
}

/// The child's side: run one coupled block from the sample checkpoint and print the
/// memory figures as one JSON line on stdout.
fn memory_child(sample_path: &str) {
    let config = bench_config();
    let steps: u64 = env_or("POREDEM_BENCH_STEPS", 2_000);
    let scaling = Scaling::of(&config);
    // Either the main table's sample or one the scaling mode kept.
    let path = std::path::Path::new(sample_path);
    let sample: poredem_dem::Simulation<poredem_dem::Ring> = read_checkpoint(path, SAMPLE_KIND)
        .or_else(|_| {
            read_checkpoint::<(poredem_dem::Simulation<poredem_dem::Ring>, f64, f64)>(
                path,
                SCALING_SAMPLE_KIND,
            )
            .map(|kept| kept.0)
        })
        .expect("prepared sample checkpoint");
    let rss_after_loading_sample = status_bytes("VmRSS").unwrap_or(0);
    let mut run_config = config.clone();
    run_config.experiment = ExperimentKind::Undrained;
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(env_or("POREDEM_BENCH_CHILD_THREADS", 1))
        .build()
        .expect("thread pool");
    let (rss_after_building_test, rss_after_first_step, rss_at_end) = pool.install(|| {
        let mut test = ShearTest::new(&run_config, scaling, sample).expect("shear");
        let built = status_bytes("VmRSS").unwrap_or(0);
        test.step().expect("step");
        let first = status_bytes("VmRSS").unwrap_or(0);
        if let Some(c) = test.coupling.as_mut() {
            c.reset_timers();
        }
        let t0 = Instant::now();
        for _ in 0..steps {
            test.step().expect("step");
        }
        let seconds = t0.elapsed().as_secs_f64();
        if let Some(c) = &test.coupling {
            // On stderr, for running the child alone (`POREDEM_BENCH_KEEP_SAMPLE`): the
            // parent reads only the JSON line on stdout.
            let per_step = |d: std::time::Duration| 1e3 * d.as_secs_f64() / steps as f64;
            let t = c.timers();
            let f = c.fluid();
            eprintln!(
                "child: {steps} coupled steps, {:.3} ms/step; solve {:.3}, pores {:.3} \
                 (areas {:.3}), transfer {:.3}, loads {:.3} ms/step; {} pattern changes, {} fresh AMD \
                 orderings, {} numeric factorisations ({} split in two subtree groups), \
                 {} PCG solves, {} PCG iterations; at the end {} pores, {} contacts, {} conduits",
                1e3 * seconds / steps as f64,
                per_step(t.flow),
                per_step(t.pores),
                per_step(t.pore_areas),
                per_step(t.transfer),
                per_step(t.loads),
                c.counts().pattern_rebuilds,
                f.amd_orderings(),
                f.numeric_factorisations(),
                f.split_factorisations(),
                f.pcg_solves(),
                f.pcg_iterations(),
                c.network().n_pores(),
                c.network().n_contacts(),
                f.network().conduits().len()
            );
        }
        (built, first, status_bytes("VmRSS").unwrap_or(0))
    });
    let memory = CoupledRunMemory {
        rss_after_loading_sample,
        rss_after_building_test,
        rss_after_first_step,
        rss_at_end,
        rss_after_dropping_test: status_bytes("VmRSS").unwrap_or(0),
        // The kernel updates VmHWM lazily; a reading above it is the better bound.
        peak_rss: peak_rss_bytes()
            .unwrap_or(0)
            .max(rss_at_end)
            .max(rss_after_first_step)
            .max(rss_after_building_test),
        steps,
    };
    println!(
        "{}",
        serde_json::to_string(&memory).expect("memory serialises")
    );
}

/// The parent's side: hand the sample to a fresh copy of this binary and read its figures.
fn measure_coupled_run_memory(
    sample: &poredem_dem::Simulation<poredem_dem::Ring>,
    config: &RunConfig,
    steps: u64,
    dir: &std::path::Path,
    file_name: &str,
) -> Option<CoupledRunMemory> {
    let path = dir.join(file_name);
    if let Err(e) = write_checkpoint(&path, SAMPLE_KIND, sample) {
        eprintln!("memory child skipped: cannot write {}: {e}", path.display());
        return None;
    }
    let exe = std::env::current_exe().ok()?;
    let output = std::process::Command::new(exe)
        .env(MEMORY_SAMPLE_VAR, &path)
        .env(
            "POREDEM_BENCH_PARTICLES",
            config.sample.particles.to_string(),
        )
        .env(
            "POREDEM_BENCH_CYCLES",
            config.sample.tamping_cycles.to_string(),
        )
        .env("POREDEM_BENCH_STEPS", steps.to_string())
        .arg("--bench")
        .output();
    if std::env::var_os("POREDEM_BENCH_KEEP_SAMPLE").is_none() {
        let _ = std::fs::remove_file(&path);
    }
    let output = match output {
        Ok(o) if o.status.success() => o,
        Ok(o) => {
            eprintln!(
                "memory child failed ({}): {}",
                o.status,
                String::from_utf8_lossy(&o.stderr)
            );
            return None;
        }
        Err(e) => {
            eprintln!("memory child could not start: {e}");
            return None;
        }
    };
    let stdout = String::from_utf8_lossy(&output.stdout);
    stdout
        .lines()
        .rev()
        .find_map(|line| serde_json::from_str(line).ok())
}

#[derive(Clone, Debug, Default, Serialize)]
struct StageSplit {
    broad_phase: f64,
    contacts_and_forces: f64,
    integration_and_boundary: f64,
    /// Pore topology: the update without its geometry pass.
    pore_topology: f64,
    /// Crossing points and face areas.
    pore_areas: f64,
    fluid_transfer: f64,
    fluid_solve: f64,
    pressure_loads: f64,
    other: f64,
}

#[derive(Clone, Debug, Serialize)]
struct Measurement {
    threads: usize,
    coupled: bool,
    steps: u64,
    median_seconds: f64,
    steps_per_second: f64,
    particle_steps_per_second: f64,
    /// Fractions of the step time (coupled runs).
    split: StageSplit,
    /// Axial strain per step.
    strain_per_step: f64,
}

#[derive(Serialize)]
struct Report {
    machine: String,
    particles: usize,
    preparation_seconds: f64,
    measurements: Vec<Measurement>,
    coupled_over_dry_1_thread: f64,
    coupled_speedup_2_over_1: f64,
    peak_rss_bytes_per_particle: Option<f64>,
    /// Memory of one coupled run in a fresh process.
    coupled_run_memory: Option<CoupledRunMemory>,
    /// `coupled_run_memory.peak_rss` per particle [bytes].
    coupled_run_peak_rss_bytes_per_particle: Option<f64>,
    projected_minutes_to_10_percent_2_threads: f64,
}

fn median(mut v: Vec<f64>) -> f64 {
    v.sort_by(f64::total_cmp);
    v[v.len() / 2]
}

/// Times `repeats` blocks of `steps` steps (after one untimed step) of the dry (mode 3, no
/// fluid) or coupled undrained test from clones of `sample`, on a pool of `threads`, and
/// returns the median with the stage split of the last block. With `verbose`, the coupled
/// runs print their topology and solver counts on stderr.
#[allow(clippy::too_many_arguments)]
fn measure_block(
    config: &RunConfig,
    scaling: &Scaling,
    sample: &poredem_dem::Simulation<poredem_dem::Ring>,
    threads: usize,
    coupled: bool,
    steps: u64,
    repeats: usize,
    verbose: bool,
) -> Measurement {
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(threads)
        .build()
        .expect("thread pool");
    let n = sample.particles().len();
    let mut times = Vec::new();
    let mut split = StageSplit::default();
    let mut strain_per_step = 0.0;
    for _ in 0..repeats {
        let mut run_config = config.clone();
        run_config.experiment = if coupled {
            ExperimentKind::Undrained
        } else {
            ExperimentKind::Drained
        };
        let mut test = pool.install(|| {
            ShearTest::new(&run_config, scaling.clone(), sample.clone()).expect("shear")
        });
        // The first step records the initial row; not timed.
        test.step().expect("step");
        test.simulation.timers_mut().reset();
        if let Some(c) = test.coupling.as_mut() {
            c.reset_timers();
        }
        let strain0 = test.axial_strain();
        let t0 = Instant::now();
        pool.install(|| {
            rayon::scope(|_| {
                for _ in 0..steps {
                    test.step().expect("step");
                }
            })
        });
        let seconds = t0.elapsed().as_secs_f64();
        times.push(seconds);
        strain_per_step = (test.axial_strain() - strain0) / steps as f64;
        let timers = test.simulation.timers();
        let mut s = StageSplit {
            broad_phase: timers.get(Stage::BroadPhase).as_secs_f64(),
            contacts_and_forces: (timers.get(Stage::Forces) + timers.get(Stage::Sums))
                .as_secs_f64(),
            integration_and_boundary: (timers.get(Stage::Integrate) + timers.get(Stage::Boundary))
                .as_secs_f64(),
            ..StageSplit::default()
        };
        if let Some(c) = &test.coupling {
            if verbose {
                eprintln!(
                    "coupled, {threads} thread(s): {} topology changes, {} pattern changes, \
                     {} symbolic factorisations, {} fresh AMD orderings, \
                     {} numeric factorisations, {} stale-factor PCG solves \
                     ({} PCG iterations) since the start",
                    c.counts().topology_changes,
                    c.counts().pattern_rebuilds,
                    c.fluid().symbolic_factorisations(),
                    c.fluid().amd_orderings(),
                    c.fluid().numeric_factorisations(),
                    c.fluid().pcg_solves(),
                    c.fluid().pcg_iterations()
                );
            }
            let t = c.timers();
            s.pore_areas = t.pore_areas.as_secs_f64();
            s.pore_topology = (t.pores.saturating_sub(t.pore_areas)).as_secs_f64();
            s.fluid_transfer = t.transfer.as_secs_f64();
            s.fluid_solve = t.flow.as_secs_f64();
            s.pressure_loads = t.loads.as_secs_f64();
        }
        let accounted = s.broad_phase
            + s.contacts_and_forces
            + s.integration_and_boundary
            + s.pore_topology
            + s.pore_areas
            + s.fluid_transfer
            + s.fluid_solve
            + s.pressure_loads;
        s.other = (seconds - accounted).max(0.0);
        for v in [
            &mut s.broad_phase,
            &mut s.contacts_and_forces,
            &mut s.integration_and_boundary,
            &mut s.pore_topology,
            &mut s.pore_areas,
            &mut s.fluid_transfer,
            &mut s.fluid_solve,
            &mut s.pressure_loads,
            &mut s.other,
        ] {
            *v /= seconds;
        }
        split = s;
    }
    let median_seconds = median(times);
    Measurement {
        threads,
        coupled,
        steps,
        median_seconds,
        steps_per_second: steps as f64 / median_seconds,
        particle_steps_per_second: (n as u64 * steps) as f64 / median_seconds,
        split,
        strain_per_step,
    }
}

/// Environment variable listing the sizes of the step-cost scaling series.
const SCALING_VAR: &str = "POREDEM_BENCH_SCALING";

/// One size of the scaling series.
#[derive(Serialize)]
struct ScalingPoint {
    /// Discs asked for before floater removal.
    requested: usize,
    /// Discs after floater removal (the step's particle count).
    particles: usize,
    void_ratio: f64,
    preparation_seconds: f64,
    dry_1_thread: Measurement,
    coupled_1_thread: Measurement,
    coupled_2_threads: Measurement,
    /// One coupled run in a fresh process (1 thread).
    coupled_run_memory: Option<CoupledRunMemory>,
}

/// Checkpoint kind of a scaling series' prepared sample (with its void ratio and
/// preparation time).
const SCALING_SAMPLE_KIND: &str = "bench-scaling-sample";

/// The prepared sample of one size of the scaling series, with its void ratio and
/// preparation time. With `POREDEM_BENCH_KEEP_SAMPLE` set it is kept at `path` and read
/// back from there by later runs of the same build (the checkpoint's version check refuses
/// a file from another format).
fn scaling_sample(
    config: &RunConfig,
    scaling: &Scaling,
    path: &std::path::Path,
) -> (poredem_dem::Simulation<poredem_dem::Ring>, f64, f64) {
    let keep = std::env::var_os("POREDEM_BENCH_KEEP_SAMPLE").is_some();
    if keep {
        match read_checkpoint(path, SCALING_SAMPLE_KIND) {
            Ok(kept) => {
                eprintln!("read the kept sample {}", path.display());
                return kept;
            }
            Err(e) if path.exists() => eprintln!("not using {}: {e}", path.display()),
            Err(_) => {}
        }
    }
    let started = Instant::now();
    let (sample, prepared) = prepare(config, scaling).expect("sample preparation");
    let kept = (sample, prepared.void_ratio, started.elapsed().as_secs_f64());
    if keep && let Err(e) = write_checkpoint(path, SCALING_SAMPLE_KIND, &kept) {
        eprintln!("could not keep {}: {e}", path.display());
    }
    kept
}

/// Least-squares slope of ln y against ln x: the exponent b of y ∝ xᵇ.
fn log_log_slope(points: &[(f64, f64)]) -> f64 {
    let n = points.len() as f64;
    let (lx, ly): (Vec<f64>, Vec<f64>) = points.iter().map(|&(x, y)| (x.ln(), y.ln())).unzip();
    let (mx, my) = (lx.iter().sum::<f64>() / n, ly.iter().sum::<f64>() / n);
    let sxy: f64 = lx.iter().zip(&ly).map(|(x, y)| (x - mx) * (y - my)).sum();
    let sxx: f64 = lx.iter().map(|x| (x - mx) * (x - mx)).sum();
    sxy / sxx
}

/// The step-cost scaling series (`POREDEM_BENCH_SCALING=1000,2500,…`): for each size,
/// prepare the benchmark's sample, time one block of dry and coupled steps on 1 thread
/// and of coupled steps on 2 threads (`POREDEM_BENCH_STEPS`, default 200;
/// `POREDEM_BENCH_REPEATS`, default 1), and measure one coupled run's memory in a fresh
/// process. Prints a table with the time per particle-step and the fitted exponent of
/// step time against particle count, and writes `target/bench/driver-scaling.json`.
fn scaling_series(sizes: &str) {
    let steps: u64 = env_or("POREDEM_BENCH_STEPS", 200);
    let repeats: usize = env_or("POREDEM_BENCH_REPEATS", 1);
    let sizes: Vec<usize> = sizes
        .split(',')
        .map(|s| {
            s.trim().parse().unwrap_or_else(|_| {
                panic!("{SCALING_VAR}: {s:?} is not a particle count (expected e.g. 1000,10000)")
            })
        })
        .collect();
    let dir = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../../target/bench");
    let _ = std::fs::create_dir_all(&dir);
    let mut points = Vec::new();
    for &requested in &sizes {
        let config = config_with_particles(requested);
        let scaling = Scaling::of(&config);
        let (sample, void_ratio, preparation_seconds) = scaling_sample(
            &config,
            &scaling,
            &dir.join(format!("driver-scaling-{requested}.ckpt")),
        );
        let block = |threads, coupled| {
            measure_block(
                &config, &scaling, &sample, threads, coupled, steps, repeats, false,
            )
        };
        let point = ScalingPoint {
            requested,
            particles: sample.particles().len(),
            void_ratio,
            preparation_seconds,
            dry_1_thread: block(1, false),
            coupled_1_thread: block(1, true),
            coupled_2_threads: block(2, true),
            coupled_run_memory: measure_coupled_run_memory(
                &sample,
                &config,
                steps,
                &dir,
                "driver-scaling-sample.ckpt",
            ),
        };
        eprintln!(
            "{} discs prepared in {preparation_seconds:.1} s: dry {:.3} ms/step, coupled {:.3} ms/step",
            point.particles,
            1e3 * point.dry_1_thread.median_seconds / steps as f64,
            1e3 * point.coupled_1_thread.median_seconds / steps as f64
        );
        points.push(point);
    }
    println!("driver step-cost scaling: {steps} steps per block, median of {repeats}");
    println!(
        "{:>9} {:>6} {:>8} | {:>9} {:>9} {:>9} | {:>8} {:>8} | {:>6} {:>6} | {:>9}",
        "particles",
        "e",
        "prep s",
        "dry ms",
        "coupl ms",
        "c 2thr ms",
        "dry us/N",
        "coupl/N",
        "c/dry",
        "2/1",
        "KiB/part"
    );
    let ms = |m: &Measurement| 1e3 * m.median_seconds / m.steps as f64;
    for p in &points {
        let n = p.particles as f64;
        println!(
            "{:>9} {:>6.3} {:>8.1} | {:>9.3} {:>9.3} {:>9.3} | {:>8.4} {:>8.4} | {:>6.2} {:>5.2}x | {:>9}",
            p.particles,
            p.void_ratio,
            p.preparation_seconds,
            ms(&p.dry_1_thread),
            ms(&p.coupled_1_thread),
            ms(&p.coupled_2_threads),
            1e3 * ms(&p.dry_1_thread) / n,
            1e3 * ms(&p.coupled_1_thread) / n,
            p.coupled_1_thread.median_seconds / p.dry_1_thread.median_seconds,
            p.coupled_1_thread.median_seconds / p.coupled_2_threads.median_seconds,
            p.coupled_run_memory
                .as_ref()
                .map_or("-".to_string(), |m| format!(
                    "{:.2}",
                    m.peak_rss as f64 / n / 1024.0
                ))
        );
    }
    let exponent = |pick: fn(&ScalingPoint) -> &Measurement| {
        log_log_slope(
            &points
                .iter()
                .map(|p| (p.particles as f64, pick(p).median_seconds))
                .collect::<Vec<_>>(),
        )
    };
    if points.len() >= 2 {
        println!(
            "step time ∝ N^b, least squares over the sizes: dry b = {:.3}, coupled (1 thread) b = {:.3}, \
             coupled (2 threads) b = {:.3} (b = 1 is linear)",
            exponent(|p| &p.dry_1_thread),
            exponent(|p| &p.coupled_1_thread),
            exponent(|p| &p.coupled_2_threads)
        );
    }
    let path = dir.join("driver-scaling.json");
    let json = serde_json::to_string_pretty(&points).expect("report serialises");
    match poredem::output::atomic::write_atomic(&path, json.as_bytes()) {
        Ok(()) => println!("written: {}", path.display()),
        Err(e) => eprintln!("could not write {}: {e}", path.display()),
    }
}

fn main() {
    // As the program does (`poredem::allocator`): the resident set follows the live heap.
    poredem::allocator::map_large_allocations();
    // `cargo bench` passes `--bench`; nothing else is accepted.
    if let Ok(sample_path) = std::env::var(MEMORY_SAMPLE_VAR) {
        memory_child(&sample_path);
        return;
    }
    if let Ok(sizes) = std::env::var(SCALING_VAR) {
        scaling_series(&sizes);
        return;
    }
    let steps: u64 = env_or("POREDEM_BENCH_STEPS", 2_000);
    let repeats: usize = env_or("POREDEM_BENCH_REPEATS", 3);
    let config = bench_config();
    let scaling = Scaling::of(&config);
    let started = Instant::now();
    let (sample, prepared) = prepare(&config, &scaling).expect("sample preparation");
    let preparation_seconds = started.elapsed().as_secs_f64();
    eprintln!(
        "prepared {} particles (e = {:.3}) in {preparation_seconds:.1} s",
        prepared.particles, prepared.void_ratio
    );
    let n = sample.particles().len();
    let mut measurements = Vec::new();
    for threads in [1usize, 2] {
        for coupled in [false, true] {
            measurements.push(measure_block(
                &config, &scaling, &sample, threads, coupled, steps, repeats, true,
            ));
        }
    }
    let find = |threads: usize, coupled: bool| {
        measurements
            .iter()
            .find(|m| m.threads == threads && m.coupled == coupled)
            .expect("measured")
            .clone()
    };
    let (dry1, coupled1, coupled2) = (find(1, false), find(1, true), find(2, true));
    let dir = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../../target/bench");
    let _ = std::fs::create_dir_all(&dir);
    let coupled_run_memory =
        measure_coupled_run_memory(&sample, &config, steps, &dir, "driver-sample.ckpt");
    let projected =
        0.1 / coupled2.strain_per_step.max(f64::MIN_POSITIVE) / coupled2.steps_per_second / 60.0;
    let report = Report {
        machine: format!(
            "{} cores, {}",
            std::thread::available_parallelism().map_or(0, |p| p.get()),
            std::env::consts::ARCH
        ),
        particles: n,
        preparation_seconds,
        coupled_over_dry_1_thread: coupled1.median_seconds / dry1.median_seconds,
        coupled_speedup_2_over_1: coupled1.median_seconds / coupled2.median_seconds,
        peak_rss_bytes_per_particle: peak_rss_bytes().map(|b| b as f64 / n as f64),
        coupled_run_peak_rss_bytes_per_particle: coupled_run_memory
            .as_ref()
            .map(|m| m.peak_rss as f64 / n as f64),
        coupled_run_memory,
        projected_minutes_to_10_percent_2_threads: projected,
        measurements,
    };
    println!(
        "driver end-to-end: {} particles, {} steps per block, median of {repeats}",
        report.particles, steps
    );
    println!(
        "{:<8} {:>7} {:>10} {:>16} | {:>6} {:>6} {:>6} {:>6} {:>6} {:>6} {:>6} {:>6} {:>6}",
        "run",
        "threads",
        "steps/s",
        "particle-steps/s",
        "broad",
        "forces",
        "integr",
        "topol",
        "areas",
        "transf",
        "solve",
        "loads",
        "other"
    );
    for m in &report.measurements {
        let s = &m.split;
        println!(
            "{:<8} {:>7} {:>10.1} {:>16.3e} | {:>5.1}% {:>5.1}% {:>5.1}% {:>5.1}% {:>5.1}% {:>5.1}% {:>5.1}% {:>5.1}% {:>5.1}%",
            if m.coupled { "coupled" } else { "dry" },
            m.threads,
            m.steps_per_second,
            m.particle_steps_per_second,
            100.0 * s.broad_phase,
            100.0 * s.contacts_and_forces,
            100.0 * s.integration_and_boundary,
            100.0 * s.pore_topology,
            100.0 * s.pore_areas,
            100.0 * s.fluid_transfer,
            100.0 * s.fluid_solve,
            100.0 * s.pressure_loads,
            100.0 * s.other
        );
    }
    println!(
        "coupled/dry (1 thread): {:.2} (target <= 2.0); coupled 2 threads / 1 thread: {:.2}x (target >= 1.7)",
        report.coupled_over_dry_1_thread, report.coupled_speedup_2_over_1
    );
    if let Some(b) = report.peak_rss_bytes_per_particle {
        println!(
            "peak RSS / particle, this process: {:.2} KiB (includes the preparation, the kept sample and every block)",
            b / 1024.0
        );
    }
    if let Some(m) = &report.coupled_run_memory {
        println!(
            "coupled run in a fresh process ({} steps, 1 thread): peak RSS {:.1} MiB = {:.2} KiB / particle \
             (target <= 2 KiB); resident after loading the sample {:.1} MiB, after building the test {:.1} MiB, \
             at the end {:.1} MiB, after dropping the test {:.1} MiB",
            m.steps,
            m.peak_rss as f64 / 1048576.0,
            m.peak_rss as f64 / n as f64 / 1024.0,
            m.rss_after_loading_sample as f64 / 1048576.0,
            m.rss_after_building_test as f64 / 1048576.0,
            m.rss_at_end as f64 / 1048576.0,
            m.rss_after_dropping_test as f64 / 1048576.0
        );
    }
    println!(
        "projected wall time to 10 % axial strain, coupled, 2 threads: {:.1} min (target <= 20)",
        report.projected_minutes_to_10_percent_2_threads
    );
    let path = dir.join("driver.json");
    let json = serde_json::to_string_pretty(&report).expect("report serialises");
    match poredem::output::atomic::write_atomic(&path, json.as_bytes()) {
        Ok(()) => println!("written: {}", path.display()),
        Err(e) => eprintln!("could not write {}: {e}", path.display()),
    }
}
