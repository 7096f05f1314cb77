//! DEM throughput benchmark (`cargo xtask bench dem`), a custom harness so one run can
//! drive LAMMPS on the same system and print both codes side by side.
//!
//! 1. LAMMPS baseline: runs `run.sh` of the LAMMPS bench directory (default
//!    `/work/shared/bench/lammps`, override with `POREDEM_LAMMPS_DIR`; skip with
//!    `POREDEM_BENCH_LAMMPS=0`) with `SKIP_PACK=1` and `NSTEPS` = our step count, and reads
//!    its 1- and 2-rank summaries.
//! 2. The same system in our ring: the 10,000 discs LAMMPS packed (its
//!    `work/packed_particles.csv`, tiled 2×2 over the periodic box and cut to the 10,000
//!    nearest the centre), the same masses (spheres, `I = 0.4 m r²`), `k_n = 1e8 N/m`,
//!    `k_t = 2/7 k_n`, `μ = 0.5`, mass-proportional dashpots `γ_n = 1e7 /s`,
//!    `γ_t = γ_n/2`, `Δt = 0.1 sqrt(m_min/k_n)` (FRAC = 0.05), Verlet skin 0.1 mm;
//!    re-seated against the ring by the servo at the LAMMPS pressure, then timed under the
//!    LAMMPS strain (constant area, ε̇ = 200 /s) on 1 and 2 rayon threads from identical
//!    clones (and checked bitwise equal).
//! 3. Ellipses of aspect 1.5 against discs: two generated samples of the same size and
//!    gradation, compacted the same way, timed per step under the same strain.
//!
//! Environment: `POREDEM_BENCH_STEPS` (default 10000) timed steps per measurement;
//! `POREDEM_BENCH_SHAPE_PARTICLES` (default 10000) particles of the shape comparison;
//! `POREDEM_BENCH_PARTS` (default `lammps,ring,shapes`) which parts to run;
//! `POREDEM_BENCH_RING_ROUNDS` (default 1) rounds of the 1- and 2-thread ring measurements,
//! back to back (the round with the median speed-up is reported in full).
//!
//! Beside wall time each measurement reports the CPU time of the process (and of each
//! worker thread) over the timed block and its context switches, so the scaling can be
//! judged on a loaded machine: speed-up = wall(1)/wall(2), CPU overhead = CPU(2)/CPU(1).

use std::path::PathBuf;
use std::process::Command;
use std::time::Instant;

use glam::DVec2;
use poredem_dem::{
    CompactionSettings, ContactDamping, DemParameters, ParticleSet, Ring, RingControl, SampleSpec,
    Simulation, Stage, generate_sample,
    preparation::{affine_approach, quasi_static_servo},
};
use poredem_geometry::Ellipse;

const LAMMPS_KN: f64 = 1e8;
const LAMMPS_RATE: f64 = 200.0;
const LAMMPS_SKIN: f64 = 0.1e-3;
const LAMMPS_PRESSURE: f64 = 1.17e6; // N/m, the packed state's 2D pressure
const TARGET_PARTICLES: usize = 10_000;

fn env_or<T: std::str::FromStr>(name: &str, default: T) -> T {
    std::env::var(name)
        .ok()
        .and_then(|v| v.parse().ok())
        .unwrap_or(default)
}

fn lammps_params() -> DemParameters {
    let mut p = DemParameters::default();
    p.contact.normal_stiffness = LAMMPS_KN;
    p.contact.stiffness_ratio = 2.0 / 7.0;
    p.contact.damping = ContactDamping::MassProportional {
        normal_rate: 1e7,
        tangential_rate: 0.5e7,
    };
    p.friction = 0.5;
    p.global_damping = 0.0;
    p.time_step_fraction = 0.05; // Δt = 0.1 sqrt(m_min/k_n), the LAMMPS rule
    p.thickness = 1.0; // forces per metre: stresses read in N/m like LAMMPS' 2D pressure
    p.verlet_skin = LAMMPS_SKIN;
    p
}

struct LammpsRun {
    label: String,
    ranks: f64,
    cpu_share: f64,
    particle_steps: f64,
    contact_updates: f64,
    mean_z: f64,
    loop_s: f64,
}

fn field(line: &str, key: &str) -> Option<f64> {
    line.split_whitespace()
        .find_map(|w| w.strip_prefix(key).and_then(|v| v.strip_prefix('=')))
        .and_then(|v| v.parse().ok())
}

fn run_lammps(steps: u64) -> (Vec<LammpsRun>, Option<PathBuf>) {
    let dir = PathBuf::from(
        std::env::var("POREDEM_LAMMPS_DIR").unwrap_or_else(|_| "/work/shared/bench/lammps".into()),
    );
    let work =
        PathBuf::from(std::env::var("WORK").unwrap_or_else(|_| "/tmp/poredem-bench/lammps".into()));
    let csv = work.join("work/packed_particles.csv");
    if env_or("POREDEM_BENCH_LAMMPS", 1u32) == 0 {
        println!("lammps: skipped (POREDEM_BENCH_LAMMPS=0)");
        return (Vec::new(), csv.exists().then_some(csv));
    }
    let script = dir.join("run.sh");
    if !script.exists() {
        println!("lammps: {} not found; skipped", script.display());
        return (Vec::new(), csv.exists().then_some(csv));
    }
    let start = Instant::now();
    let output = Command::new("bash")
        .arg(&script)
        .env("SKIP_PACK", "1")
        .env("NSTEPS", steps.to_string())
        .env("WORK", &work)
        .output();
    let Ok(output) = output else {
        println!("lammps: could not start {}", script.display());
        return (Vec::new(), csv.exists().then_some(csv));
    };
    let text = String::from_utf8_lossy(&output.stdout).to_string()
        + &String::from_utf8_lossy(&output.stderr);
    let mut runs = Vec::new();
    for line in text.lines() {
        for label in ["np1:", "np2:"] {
            if let Some(rest) = line.split(label).nth(1) {
                let log = work.join(format!("work/bench_{}.log", &label[..3]));
                let cpu_share = std::fs::read_to_string(&log)
                    .ok()
                    .and_then(|text| {
                        text.lines()
                            .find(|l| l.contains("% CPU use"))
                            .and_then(|l| l.split('%').next())
                            .and_then(|v| v.trim().parse::<f64>().ok())
                    })
                    .map_or(f64::NAN, |percent| percent / 100.0);
                runs.push(LammpsRun {
                    ranks: if label == "np1:" { 1.0 } else { 2.0 },
                    cpu_share,
                    label: format!(
                        "LAMMPS {} rank{}",
                        &label[2..3],
                        if label == "np1:" { "" } else { "s" }
                    ),
                    particle_steps: field(rest, "particle_steps_per_s").unwrap_or(f64::NAN),
                    contact_updates: field(rest, "contact_updates_per_s").unwrap_or(f64::NAN),
                    mean_z: field(rest, "mean_Z").unwrap_or(f64::NAN),
                    loop_s: field(rest, "loop_s").unwrap_or(f64::NAN),
                });
            }
        }
    }
    println!(
        "lammps: {} ({} steps each) in {:.0} s",
        text.lines().next().unwrap_or("").trim(),
        steps,
        start.elapsed().as_secs_f64()
    );
    if runs.is_empty() {
        println!("lammps: no summary lines; output was:\n{text}");
    }
    (runs, csv.exists().then_some(csv))
}

/// The LAMMPS packing tiled 2×2 over its periodic box, cut to the `count` particles
/// nearest the tiling's centre, centred at the origin: `(centre, radius, mass, velocity, ω)`.
fn load_lammps_packing(path: &PathBuf, count: usize) -> Vec<(DVec2, f64, f64, DVec2, f64)> {
    let text = std::fs::read_to_string(path).expect("read packed_particles.csv");
    let mut side = 0.0;
    let mut rows = Vec::new();
    for line in text.lines() {
        if let Some(header) = line.strip_prefix('#') {
            let words: Vec<&str> = header.split_whitespace().collect();
            let hi: f64 = words[2].parse().unwrap();
            let lo: f64 = words[1].parse().unwrap();
            side = hi - lo;
            continue;
        }
        if line.starts_with("id") || line.trim().is_empty() {
            continue;
        }
        let v: Vec<f64> = line.split(',').map(|x| x.parse().unwrap()).collect();
        rows.push((
            DVec2::new(v[1], v[2]),
            v[3],
            v[4],
            DVec2::new(v[5], v[6]),
            v[7],
        ));
    }
    let centre = DVec2::splat(side);
    let mut tiled = Vec::with_capacity(4 * rows.len());
    for (ox, oy) in [(0.0, 0.0), (side, 0.0), (0.0, side), (side, side)] {
        for &(x, r, m, v, w) in &rows {
            tiled.push((x + DVec2::new(ox, oy) - centre, r, m, v, w));
        }
    }
    tiled.sort_by(|a, b| a.0.length().total_cmp(&b.0.length()));
    tiled.truncate(count);
    // Spatial numbering (rows of 1 mm), for memory locality.
    tiled.sort_by(|a, b| {
        let key = |p: DVec2| ((p.y / 1e-3).floor() as i64, p.x);
        let (ka, kb) = (key(a.0), key(b.0));
        ka.0.cmp(&kb.0).then(ka.1.total_cmp(&kb.1))
    });
    tiled
}

fn lammps_system(path: &PathBuf) -> Simulation<Ring> {
    let params = lammps_params();
    let grains = load_lammps_packing(path, TARGET_PARTICLES);
    let mut particles = ParticleSet::new();
    let mut reach: f64 = 0.0;
    for &(x, r, m, v, w) in &grains {
        let i = particles
            .push_with_mass(
                Ellipse::disc(x, r).unwrap(),
                m,
                0.4 * m * r * r,
                params.friction,
            )
            .unwrap();
        particles.set_velocity(i, v, w).unwrap();
        reach = reach.max(x.length() + r);
    }
    let segments = 278;
    let radius = reach / (std::f64::consts::PI / segments as f64).cos() * 1.0005;
    let ring = Ring::new(DVec2::ZERO, radius, segments, params.friction).unwrap();
    Simulation::new(params, particles, ring).unwrap()
}

/// Servo to `stress` for `steps` steps (re-seats the cut edge against the ring).
fn seat(sim: &mut Simulation<Ring>, stress: f64, inertial_number: f64, steps: u64) {
    let servo = quasi_static_servo(sim, stress, inertial_number).unwrap();
    sim.boundary_mut()
        .set_control(RingControl::isotropic(stress, servo))
        .unwrap();
    sim.run(steps).unwrap();
}

/// The 1-minute load average of the machine (other processes compete for the cores).
fn load_average() -> f64 {
    std::fs::read_to_string("/proc/loadavg")
        .ok()
        .and_then(|t| t.split_whitespace().next().and_then(|v| v.parse().ok()))
        .unwrap_or(f64::NAN)
}

/// CPU time of this process so far (user + system, s), from `/proc/self/stat`; `None`
/// where that file does not exist.
fn process_cpu_seconds() -> Option<f64> {
    stat_cpu_seconds("/proc/self/stat")
}

/// User + system CPU seconds of a `/proc/.../stat` file (fields 14 and 15).
fn stat_cpu_seconds(path: &str) -> Option<f64> {
    let stat = std::fs::read_to_string(path).ok()?;
    let after = stat.rsplit_once(')')?.1;
    let fields: Vec<&str> = after.split_whitespace().collect();
    let utime: f64 = fields.get(11)?.parse().ok()?;
    let stime: f64 = fields.get(12)?.parse().ok()?;
    Some((utime + stime) / 100.0) // USER_HZ = 100 on Linux
}

/// The kernel's id of the calling thread (from the `/proc/thread-self` link).
fn thread_id() -> Option<u64> {
    let link = std::fs::read_link("/proc/thread-self").ok()?;
    link.file_name()?.to_str()?.parse().ok()
}

/// CPU seconds of each listed thread of this process.
fn threads_cpu_seconds(threads: &[Option<u64>]) -> Vec<f64> {
    threads
        .iter()
        .map(|tid| {
            tid.and_then(|t| stat_cpu_seconds(&format!("/proc/self/task/{t}/stat")))
                .unwrap_or(f64::NAN)
        })
        .collect()
}

/// Voluntary and involuntary context switches summed over the threads of this process
/// (`/proc/self/task/*/status`). A voluntary switch is a thread going to sleep (a rayon
/// worker that found no work for a while), an involuntary one a thread preempted by
/// another process.
fn context_switches() -> (u64, u64) {
    let mut total = (0, 0);
    let Ok(tasks) = std::fs::read_dir("/proc/self/task") else {
        return total;
    };
    for task in tasks.flatten() {
        let Ok(status) = std::fs::read_to_string(task.path().join("status")) else {
            continue;
        };
        for line in status.lines() {
            let value = |prefix: &str| {
                line.strip_prefix(prefix)
                    .and_then(|v| v.trim().parse::<u64>().ok())
            };
            if let Some(v) = value("voluntary_ctxt_switches:") {
                total.0 += v;
            } else if let Some(v) = value("nonvoluntary_ctxt_switches:") {
                total.1 += v;
            }
        }
    }
    total
}

/// A checksum of the bits of the particle centres (FNV-1a), to compare binaries.
fn state_checksum(centres: &[DVec2]) -> u64 {
    let mut hash = 0xcbf2_9ce4_8422_2325_u64;
    for c in centres {
        for bits in [c.x.to_bits(), c.y.to_bits()] {
            for byte in bits.to_le_bytes() {
                hash = (hash ^ u64::from(byte)).wrapping_mul(0x0100_0000_01b3);
            }
        }
    }
    hash
}

struct Measurement {
    label: String,
    seconds: f64,
    cpu_seconds: f64,
    /// CPU seconds of each worker thread of the pool.
    thread_cpu_seconds: Vec<f64>,
    /// Voluntary and involuntary context switches of the process.
    switches: (u64, u64),
    load: f64,
    steps: u64,
    particles: usize,
    mean_contacts: f64,
    mean_candidates: f64,
    z: f64,
    split: String,
    state: Vec<DVec2>,
}

fn measure(sim: &Simulation<Ring>, steps: u64, threads: usize, label: &str) -> Measurement {
    let mut sim = sim.clone();
    sim.boundary_mut()
        .set_control(RingControl::constant_volume(-LAMMPS_RATE))
        .unwrap();
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(threads)
        .build()
        .unwrap();
    sim.timers_mut().reset();
    let chunks = 10;
    let mut contacts = 0.0;
    let mut candidates = 0.0;
    let mut z = 0.0;
    let mut seconds = 0.0;
    let workers: Vec<Option<u64>> = pool.broadcast(|_| thread_id());
    let switches_start = context_switches();
    let threads_start = threads_cpu_seconds(&workers);
    let cpu_start = process_cpu_seconds().unwrap_or(f64::NAN);
    for _ in 0..chunks {
        let start = Instant::now();
        pool.install(|| sim.run(steps / chunks)).unwrap();
        seconds += start.elapsed().as_secs_f64();
        contacts += sim.contacts().len() as f64;
        candidates += sim.contacts().candidate_count() as f64;
        z += sim.coordination().gamma;
    }
    let cpu_seconds = process_cpu_seconds().unwrap_or(f64::NAN) - cpu_start;
    let thread_cpu_seconds = threads_cpu_seconds(&workers)
        .iter()
        .zip(&threads_start)
        .map(|(end, start)| end - start)
        .collect();
    let switches_end = context_switches();
    let switches = (
        switches_end.0.saturating_sub(switches_start.0),
        switches_end.1.saturating_sub(switches_start.1),
    );
    let load = load_average();
    let timers = *sim.timers();
    let split = Stage::ALL
        .iter()
        .map(|&s| {
            format!(
                "{} {:.0}%",
                s.name(),
                100.0 * timers.get(s).as_secs_f64() / timers.total().as_secs_f64()
            )
        })
        .collect::<Vec<_>>()
        .join(", ");
    Measurement {
        label: label.to_string(),
        seconds,
        cpu_seconds,
        thread_cpu_seconds,
        switches,
        load,
        steps: (steps / chunks) * chunks,
        particles: sim.particles().len(),
        mean_contacts: contacts / chunks as f64,
        mean_candidates: candidates / chunks as f64,
        z: z / chunks as f64,
        split,
        state: sim.particles().centres().to_vec(),
    }
}

fn print_row(label: &str, ps: f64, cu: f64, z: f64, note: &str) {
    println!("{label:<28} {ps:>14.3e} {cu:>16.3e} {z:>7.3} {note}");
}

fn shape_sample(count: usize, aspect_ratio: f64, steps: u64) -> Simulation<Ring> {
    let mut params = lammps_params();
    params.thickness = 0.45e-3;
    let spec = SampleSpec {
        particle_count: count,
        gradation: poredem_dem::Gradation::Uniform {
            min_diameter: 0.3e-3,
            max_diameter: 0.6e-3,
        },
        aspect_ratio,
        packing_fraction: if aspect_ratio > 1.0 { 0.40 } else { 0.45 },
        seed: 7,
        ..SampleSpec::default()
    };
    let mut sim = generate_sample(&spec, &params).unwrap();
    let stress = LAMMPS_PRESSURE / params.thickness;
    let mut settings = CompactionSettings::for_sample(&sim, stress, 3e-2).unwrap();
    settings.affine_until = 0.5;
    let approach = affine_approach(&mut sim, &settings, "bench approach").unwrap();
    // Servo until packed like the LAMMPS state (Z ≥ 3.5), at most 4 × `steps`.
    let mut servo_steps = 0;
    while servo_steps < 4 * steps && (servo_steps == 0 || sim.coordination().gamma < 3.5) {
        seat(&mut sim, stress, 3e-2, 1000);
        servo_steps += 1000;
    }
    let steps = servo_steps;
    println!(
        "    {} particles, aspect {aspect_ratio}: approach {approach} steps + {steps} servo steps, Z {:.3}, e {:.3}, {} broad-phase rebuilds",
        sim.particles().len(),
        sim.coordination().gamma,
        sim.void_ratio().unwrap(),
        sim.broad_phase_rebuilds()
    );
    sim
}

fn main() {
    // `cargo bench` passes `--bench`; ignore arguments.
    let steps: u64 = env_or("POREDEM_BENCH_STEPS", 10_000);
    let parts =
        std::env::var("POREDEM_BENCH_PARTS").unwrap_or_else(|_| "lammps,ring,shapes".into());
    println!(
        "dem benchmark: {steps} timed steps per measurement; load average {:.1} on {} cores",
        load_average(),
        std::thread::available_parallelism().map_or(0, |n| n.get())
    );

    let (lammps, csv) = if parts.contains("lammps") {
        run_lammps(steps)
    } else {
        (Vec::new(), None)
    };

    println!();
    println!(
        "{:<28} {:>14} {:>16} {:>7} note",
        "code", "particle-st/s", "contact-upd/s", "mean Z"
    );
    for run in &lammps {
        print_row(
            &run.label,
            run.particle_steps,
            run.contact_updates,
            run.mean_z,
            &format!(
                "loop {:.1} s, {:.0} % CPU per rank (per CPU-second: {:.3e})",
                run.loop_s,
                100.0 * run.cpu_share,
                run.particle_steps / (run.cpu_share * run.ranks)
            ),
        );
    }
    if parts.contains("ring") {
        let Some(csv) = csv.clone().or_else(|| {
            let p = PathBuf::from("/tmp/poredem-bench/lammps/work/packed_particles.csv");
            p.exists().then_some(p)
        }) else {
            println!("ring: no LAMMPS packing (run the LAMMPS bench's run.sh once); skipped");
            return;
        };
        let start = Instant::now();
        let mut sim = lammps_system(&csv);
        let seat_steps: u64 = env_or("POREDEM_BENCH_SEAT_STEPS", 4000);
        seat(&mut sim, LAMMPS_PRESSURE, 1e-2, seat_steps);
        let (b, c) = (sim.boundary_stress(), sim.contact_stress());
        println!(
            "    ring system seated ({seat_steps} servo steps): boundary σ {:.3e} N/m, contact σ {:.3e} N/m, Z {:.3}, {} wall contacts",
            b.mean(),
            c.mean(),
            sim.coordination().gamma,
            sim.coordination().wall_contacts,
        );
        let prep = start.elapsed().as_secs_f64();
        // Rounds of (1 thread, 2 threads), back to back so both see about the same load;
        // the round with the median speed-up is the one reported.
        let rounds: usize = env_or("POREDEM_BENCH_RING_ROUNDS", 1).max(1);
        let mut pairs = Vec::with_capacity(rounds);
        for round in 0..rounds {
            let one = measure(&sim, steps, 1, "poredem 1 thread");
            let two = measure(&sim, steps, 2, "poredem 2 threads");
            println!(
                "    round {}: 1 thread {:.3} s wall {:.2} CPU-s, 2 threads {:.3} s wall {:.2} CPU-s, speed-up {:.2}x, CPU overhead {:.2}x, load {:.1}",
                round + 1,
                one.seconds,
                one.cpu_seconds,
                two.seconds,
                two.cpu_seconds,
                one.seconds / two.seconds,
                two.cpu_seconds / one.cpu_seconds,
                two.load
            );
            pairs.push((one, two));
        }
        pairs.sort_by(|a, b| (a.0.seconds / a.1.seconds).total_cmp(&(b.0.seconds / b.1.seconds)));
        let (one, two) = pairs.swap_remove(rounds / 2);
        let identical = one.state == two.state;
        for m in [&one, &two] {
            let ps = m.particles as f64 * m.steps as f64 / m.seconds;
            let cu = m.mean_contacts * m.steps as f64 / m.seconds;
            print_row(
                &m.label,
                ps,
                cu,
                m.z,
                &format!(
                    "loop {:.2} s, CPU {:.2} s (per CPU-second: {:.3e}), {:.0} candidates, load {:.1}",
                    m.seconds,
                    m.cpu_seconds,
                    m.particles as f64 * m.steps as f64 / m.cpu_seconds,
                    m.mean_candidates,
                    m.load
                ),
            );
        }
        println!(
            "    (ring system prepared in {prep:.1} s, Δt = {:.4e} s, {} particles, 278 segments)",
            sim.time_step(),
            sim.particles().len()
        );
        println!("    1-thread stage split: {}", one.split);
        println!("    2-thread stage split: {}", two.split);
        for m in [&one, &two] {
            let per_worker = m
                .thread_cpu_seconds
                .iter()
                .map(|s| format!("{s:.2}"))
                .collect::<Vec<_>>()
                .join(" + ");
            println!(
                "    {}: CPU-s per worker {per_worker}; context switches per step {:.3} voluntary, {:.3} involuntary",
                m.label,
                m.switches.0 as f64 / m.steps as f64,
                m.switches.1 as f64 / m.steps as f64,
            );
        }
        println!(
            "    1 and 2 threads bitwise identical: {identical}; state checksum {:016x}",
            state_checksum(&one.state)
        );
        let speedup = one.seconds / two.seconds;
        println!(
            "    2-thread speed-up (wall 1 / wall 2): {speedup:.2}x (target >= 1.7x); CPU overhead (CPU 2 / CPU 1): {:.2}x{}",
            two.cpu_seconds / one.cpu_seconds,
            if rounds > 1 {
                format!(" (median of {rounds} rounds)")
            } else {
                String::new()
            }
        );
        if let Some(base) = lammps.first() {
            let ps = one.particles as f64 * one.steps as f64 / one.seconds;
            println!(
                "    1 thread vs LAMMPS 1 rank: {:.2}x (target >= 1)",
                ps / base.particle_steps
            );
        }
    }
    if parts.contains("shapes") {
        let count: usize = env_or("POREDEM_BENCH_SHAPE_PARTICLES", 10_000);
        let prep_steps = env_or("POREDEM_BENCH_SHAPE_SEAT_STEPS", 3000);
        let start = Instant::now();
        let discs = shape_sample(count, 1.0, prep_steps);
        let ellipses = shape_sample(count, 1.5, prep_steps);
        println!(
            "shapes: {count} discs and {count} ellipses (aspect 1.5) generated and compacted in {:.0} s",
            start.elapsed().as_secs_f64()
        );
        let shape_steps = (steps / 4).max(100);
        // Alternate the two, three rounds each, and keep the median per-step time: the
        // machine's load changes less between neighbouring measurements.
        let mut rounds: Vec<(Measurement, Measurement)> = Vec::new();
        for _ in 0..3 {
            let d = measure(&discs, shape_steps, 1, "generated discs");
            let e = measure(&ellipses, shape_steps, 1, "generated ellipses 1.5");
            rounds.push((d, e));
        }
        let per_step = |m: &Measurement| m.seconds / m.steps as f64;
        let median = |mut v: Vec<f64>| {
            v.sort_by(f64::total_cmp);
            v[v.len() / 2]
        };
        let disc_step = median(rounds.iter().map(|r| per_step(&r.0)).collect());
        let ellipse_step = median(rounds.iter().map(|r| per_step(&r.1)).collect());
        let (d, e) = rounds.pop().unwrap();
        for (m, seconds) in [(&d, disc_step), (&e, ellipse_step)] {
            let ps = m.particles as f64 / seconds;
            let cu = m.mean_contacts / seconds;
            print_row(
                &m.label,
                ps,
                cu,
                m.z,
                &format!("{:.3} ms/step (median of 3)", 1e3 * seconds),
            );
        }
        let ratio = ellipse_step / disc_step;
        println!(
            "    ellipse/disc cost per step: {ratio:.2}x (target <= 3x); per contact: {:.2}x",
            ratio * d.mean_contacts / e.mean_contacts
        );
        println!("    ellipse stage split: {}", e.split);
    }
}
