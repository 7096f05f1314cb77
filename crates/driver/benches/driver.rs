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

use std::time::Instant;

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

fn peak_rss_bytes() -> Option<u64> {
    let status = std::fs::read_to_string("/proc/self/status").ok()?;
    let line = status.lines().find(|l| l.starts_with("VmHWM:"))?;
    let kib: u64 = line.split_whitespace().nth(1)?.parse().ok()?;
    Some(kib * 1024)
}

#[derive(Clone, Debug, Default, Serialize)]
struct StageSplit {
    broad_phase: f64,
    contacts_and_forces: f64,
    integration_and_boundary: f64,
    pore_topology_and_areas: f64,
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
    projected_minutes_to_10_percent_2_threads: f64,
}

fn median(mut v: Vec<f64>) -> f64 {
    v.sort_by(f64::total_cmp);
    v[v.len() / 2]
}

fn main() {
    // `cargo bench` passes `--bench`; nothing else is accepted.
    let particles: usize = env_or("POREDEM_BENCH_PARTICLES", 10_000);
    let steps: u64 = env_or("POREDEM_BENCH_STEPS", 2_000);
    let repeats: usize = env_or("POREDEM_BENCH_REPEATS", 3);
    let cycles: u32 = env_or("POREDEM_BENCH_CYCLES", 1);
    let mut config = RunConfig::builtin();
    config.sample.particles = particles;
    config.sample.tamping_cycles = cycles;
    config.loading.axial_strain = 0.5;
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
        let pool = rayon::ThreadPoolBuilder::new()
            .num_threads(threads)
            .build()
            .expect("thread pool");
        for coupled in [false, true] {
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
                    integration_and_boundary: (timers.get(Stage::Integrate)
                        + timers.get(Stage::Boundary))
                    .as_secs_f64(),
                    ..StageSplit::default()
                };
                if let Some(c) = &test.coupling {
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
                    let t = c.timers();
                    s.pore_topology_and_areas = t.pores.as_secs_f64();
                    s.fluid_transfer = t.transfer.as_secs_f64();
                    s.fluid_solve = t.flow.as_secs_f64();
                    s.pressure_loads = t.loads.as_secs_f64();
                }
                let accounted = s.broad_phase
                    + s.contacts_and_forces
                    + s.integration_and_boundary
                    + s.pore_topology_and_areas
                    + s.fluid_transfer
                    + s.fluid_solve
                    + s.pressure_loads;
                s.other = (seconds - accounted).max(0.0);
                for v in [
                    &mut s.broad_phase,
                    &mut s.contacts_and_forces,
                    &mut s.integration_and_boundary,
                    &mut s.pore_topology_and_areas,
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
            measurements.push(Measurement {
                threads,
                coupled,
                steps,
                median_seconds,
                steps_per_second: steps as f64 / median_seconds,
                particle_steps_per_second: (n as u64 * steps) as f64 / median_seconds,
                split,
                strain_per_step,
            });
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
        projected_minutes_to_10_percent_2_threads: projected,
        measurements,
    };
    println!(
        "driver end-to-end: {} particles, {} steps per block, median of {repeats}",
        report.particles, steps
    );
    println!(
        "{:<8} {:>7} {:>10} {:>16} | {:>6} {:>6} {:>6} {:>6} {:>6} {:>6} {:>6} {:>6}",
        "run",
        "threads",
        "steps/s",
        "particle-steps/s",
        "broad",
        "forces",
        "integr",
        "pores",
        "transf",
        "solve",
        "loads",
        "other"
    );
    for m in &report.measurements {
        let s = &m.split;
        println!(
            "{:<8} {:>7} {:>10.1} {:>16.3e} | {:>5.1}% {:>5.1}% {:>5.1}% {:>5.1}% {:>5.1}% {:>5.1}% {:>5.1}% {:>5.1}%",
            if m.coupled { "coupled" } else { "dry" },
            m.threads,
            m.steps_per_second,
            m.particle_steps_per_second,
            100.0 * s.broad_phase,
            100.0 * s.contacts_and_forces,
            100.0 * s.integration_and_boundary,
            100.0 * s.pore_topology_and_areas,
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
            "peak RSS / particle: {:.2} KiB (target <= 2 KiB; includes the preparation and both thread counts)",
            b / 1024.0
        );
    }
    println!(
        "projected wall time to 10 % axial strain, coupled, 2 threads: {:.1} min (target <= 20)",
        report.projected_minutes_to_10_percent_2_threads
    );
    let dir = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../../target/bench");
    let _ = std::fs::create_dir_all(&dir);
    let path = dir.join("driver.json");
    let json = serde_json::to_string_pretty(&report).expect("report serialises");
    match poredem::output::atomic::write_atomic(&path, json.as_bytes()) {
        Ok(()) => println!("written: {}", path.display()),
        Err(e) => eprintln!("could not write {}: {e}", path.display()),
    }
}
