//! Pore-network benchmarks on a 10,000-disc assembly in a 278-segment ring (the thesis'
//! ring), run by `cargo xtask bench pores`:
//! - full build (trace + areas + holes) — the reference path;
//! - `update` with no contact change (the per-step area pass), and with k = 1, 10, 100
//!   contacts changed (areas + incremental re-tracing + groups by the arc rule);
//! - the nesting check of floaters and clusters (part of every update);
//! - `track_groups` on two independent networks k contact changes apart (the general
//!   group mapping), and the fluid transfer;
//! - a dry DEM step proxy on the same assembly as the baseline of the ratios: Verlet-skin
//!   broad-phase check, disc–disc and disc–segment contacts by `poredem_geometry::contact`,
//!   linear normal + incremental tangential springs, moments, and a leapfrog update —
//!   single-threaded, as the pore update is.
//!
//! `PORES_THREAD_SCAN=1` runs only the per-step update at 250 to 10,000 discs on pools of
//! one and two threads (the parallel area pass's threshold) and exits.
//!
//! After criterion's own report, a summary prints medians (std::time, 101 repetitions)
//! and the ratio of the per-step pore update to the DEM proxy, and to the 1.5 ms a dry
//! DEM step on 10,000 discs is expected to take (SPEC / issue 4).

#[path = "../tests/common/mod.rs"]
mod common;

use std::hint::black_box;
use std::time::Instant;

use common::Packing;
use criterion::{BatchSize, Criterion};
use glam::DVec2;
use poredem_geometry::{BroadPhase, Ellipse, contact};
use poredem_pores::{Body, PoreNetwork, track_groups};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

/// Expected single-threaded dry DEM step on 10,000 discs (issue 4), milliseconds.
const EXPECTED_DEM_STEP_MS: f64 = 1.5;

fn assembly() -> Packing {
    common::lattice_assembly(10_000, 278, 2024)
}

/// Poses jittered by a tiny fraction of a radius: same contacts, new areas.
fn jittered(particles: &[Ellipse], seed: u64) -> Vec<Ellipse> {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    particles
        .iter()
        .map(|p| {
            let s = 1e-7 * p.a();
            let d = DVec2::new(rng.random_range(-s..s), rng.random_range(-s..s));
            p.with_pose(p.centre() + d, p.angle())
        })
        .collect()
}

/// k particle–particle contacts to toggle.
fn chosen_contacts(packing: &Packing, k: usize, seed: u64) -> Vec<[Body; 2]> {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let pp: Vec<[Body; 2]> = packing
        .contacts
        .iter()
        .copied()
        .filter(|c| !c[0].is_segment() && !c[1].is_segment())
        .collect();
    let mut chosen = Vec::with_capacity(k);
    while chosen.len() < k {
        let c = pp[rng.random_range(0..pp.len())];
        if !chosen.contains(&c) {
            chosen.push(c);
        }
    }
    chosen
}

/// One step's worth of pore work with `changed` contacts toggled (vanish on odd calls,
/// reappear on even ones), between two jittered pose sets.
struct Stepper {
    net: PoreNetwork,
    poses: [Vec<Ellipse>; 2],
    ring: Vec<DVec2>,
    changed: Vec<[Body; 2]>,
    removed: bool,
    w: Vec<f64>,
    new_w: Vec<f64>,
}

impl Stepper {
    fn new(packing: &Packing, k: usize) -> Self {
        let net = PoreNetwork::build(&packing.particles, &packing.ring, &packing.contacts)
            .expect("assembly builds");
        let w = net.pore_areas().to_vec();
        Stepper {
            net,
            poses: [
                jittered(&packing.particles, 1),
                jittered(&packing.particles, 2),
            ],
            ring: packing.ring.clone(),
            changed: chosen_contacts(packing, k, 7 + k as u64),
            removed: false,
            w,
            new_w: Vec::new(),
        }
    }

    fn step(&mut self) {
        let poses = &self.poses[self.removed as usize];
        let empty: &[[Body; 2]] = &[];
        let (appeared, vanished) = if self.removed {
            (&self.changed[..], empty)
        } else {
            (empty, &self.changed[..])
        };
        self.net
            .update(poses, &self.ring, appeared, vanished)
            .expect("update");
        self.removed = !self.removed;
    }

    fn step_with_fluid(&mut self) {
        self.step();
        self.net.transfer_fluid(&self.w, &mut self.new_w).unwrap();
        std::mem::swap(&mut self.w, &mut self.new_w);
    }
}

/// A dry DEM step proxy (see the module docs).
struct DemProxy {
    centres: Vec<DVec2>,
    angles: Vec<f64>,
    radii: Vec<f64>,
    velocity: Vec<DVec2>,
    spin: Vec<f64>,
    force: Vec<DVec2>,
    moment: Vec<f64>,
    mass: Vec<f64>,
    inertia: Vec<f64>,
    broad: BroadPhase,
    shear: Vec<f64>,
    hints: Vec<f64>,
    walls: Vec<(u32, Ellipse)>,
    dt: f64,
}

impl DemProxy {
    fn new(packing: &Packing) -> Self {
        let centres: Vec<DVec2> = packing.particles.iter().map(|p| p.centre()).collect();
        let radii: Vec<f64> = packing.particles.iter().map(|p| p.a()).collect();
        let mut broad = BroadPhase::new(0.05 * radii[0]).unwrap();
        broad.rebuild(&centres, &radii);
        let n_pairs = broad.candidate_pairs().len();
        let walls = packing
            .contacts
            .iter()
            .filter_map(|c| match *c {
                [Body::Particle(i), Body::Segment(k)] => {
                    let n = packing.ring.len();
                    let (p0, p1) = (packing.ring[k as usize], packing.ring[(k as usize + 1) % n]);
                    Some((i, Ellipse::segment(p0, p1).unwrap()))
                }
                _ => None,
            })
            .collect();
        let mass: Vec<f64> = radii
            .iter()
            .map(|r| 2650.0 * std::f64::consts::PI * r * r)
            .collect();
        DemProxy {
            angles: vec![0.0; centres.len()],
            velocity: vec![DVec2::ZERO; centres.len()],
            spin: vec![0.0; centres.len()],
            force: vec![DVec2::ZERO; centres.len()],
            moment: vec![0.0; centres.len()],
            inertia: mass
                .iter()
                .zip(&radii)
                .map(|(m, r)| 0.5 * m * r * r)
                .collect(),
            mass,
            centres,
            radii,
            broad,
            shear: vec![0.0; n_pairs],
            hints: vec![f64::NAN; n_pairs],
            walls,
            dt: 1e-6,
        }
    }

    fn step(&mut self) {
        let (k_n, k_s, mu) = (1e7, 5e6, 0.5);
        self.broad.update(&self.centres, &self.radii);
        let n_pairs = self.broad.candidate_pairs().len();
        self.shear.resize(n_pairs, 0.0);
        self.hints.resize(n_pairs, f64::NAN);
        self.force.iter_mut().for_each(|f| *f = DVec2::ZERO);
        self.moment.iter_mut().for_each(|m| *m = 0.0);
        for (slot, &[i, j]) in self.broad.candidate_pairs().iter().enumerate() {
            let (i, j) = (i as usize, j as usize);
            let a = Ellipse::from_parts_unchecked(
                self.centres[i],
                self.angles[i],
                self.radii[i],
                self.radii[i],
            );
            let b = Ellipse::from_parts_unchecked(
                self.centres[j],
                self.angles[j],
                self.radii[j],
                self.radii[j],
            );
            let hint = self.hints[slot];
            let c = contact(&a, &b, hint.is_finite().then_some(hint)).unwrap();
            if c.overlap <= 0.0 {
                self.shear[slot] = 0.0;
                continue;
            }
            self.hints[slot] = c.normal_angle;
            let t = c.tangent();
            let v_rel = (self.velocity[j] + self.spin[j] * c.lever_b.perp())
                - (self.velocity[i] + self.spin[i] * c.lever_a.perp());
            let normal = k_n * c.overlap;
            let shear =
                (self.shear[slot] - k_s * v_rel.dot(t) * self.dt).clamp(-mu * normal, mu * normal);
            self.shear[slot] = shear;
            let f = -normal * c.normal + shear * t;
            self.force[j] -= f;
            self.force[i] += f;
            self.moment[i] += c.lever_a.perp_dot(f);
            self.moment[j] -= c.lever_b.perp_dot(f);
        }
        for &(i, segment) in &self.walls {
            let i = i as usize;
            let p = Ellipse::from_parts_unchecked(
                self.centres[i],
                self.angles[i],
                self.radii[i],
                self.radii[i],
            );
            let c = contact(&segment, &p, None).unwrap();
            if c.overlap > 0.0 {
                self.force[i] += k_n * c.overlap * c.normal;
            }
        }
        for i in 0..self.centres.len() {
            self.velocity[i] += self.force[i] / self.mass[i] * self.dt;
            self.spin[i] += self.moment[i] / self.inertia[i] * self.dt;
            self.centres[i] += self.velocity[i] * self.dt;
            self.angles[i] += self.spin[i] * self.dt;
        }
    }
}

fn median_micros(mut f: impl FnMut(), repetitions: usize) -> f64 {
    for _ in 0..5 {
        f();
    }
    let mut times: Vec<f64> = (0..repetitions)
        .map(|_| {
            let t = Instant::now();
            f();
            t.elapsed().as_secs_f64() * 1e6
        })
        .collect();
    times.sort_by(f64::total_cmp);
    times[times.len() / 2]
}

fn benches(c: &mut Criterion, packing: &Packing) {
    let mut group = c.benchmark_group("pores 10k discs");
    group.sample_size(20);
    group.bench_function("full build", |b| {
        b.iter(|| {
            PoreNetwork::build(
                black_box(&packing.particles),
                &packing.ring,
                &packing.contacts,
            )
            .unwrap()
        })
    });
    for k in [0usize, 1, 10, 100] {
        let mut stepper = Stepper::new(packing, k);
        group.bench_function(format!("update, {k} contacts changed"), |b| {
            b.iter(|| stepper.step())
        });
    }
    for k in [1usize, 10, 100] {
        let old = PoreNetwork::build(&packing.particles, &packing.ring, &packing.contacts).unwrap();
        let removed = chosen_contacts(packing, k, 7 + k as u64);
        let kept: Vec<[Body; 2]> = packing
            .contacts
            .iter()
            .copied()
            .filter(|c| !removed.contains(c))
            .collect();
        let new = PoreNetwork::build(&packing.particles, &packing.ring, &kept).unwrap();
        group.bench_function(format!("track_groups, {k} contacts changed"), |b| {
            b.iter(|| track_groups(black_box(&old), &new).unwrap())
        });
    }
    let mut checked =
        PoreNetwork::build(&packing.particles, &packing.ring, &packing.contacts).unwrap();
    group.bench_function("nesting check (floaters and clusters per pore)", |b| {
        b.iter(|| checked.check_nesting().unwrap())
    });
    let mut stepper = Stepper::new(packing, 1);
    group.bench_function("update + transfer_fluid, 1 contact changed", |b| {
        b.iter(|| stepper.step_with_fluid())
    });
    group.bench_function("dry DEM step proxy", |b| {
        b.iter_batched_ref(
            || DemProxy::new(packing),
            |dem| dem.step(),
            BatchSize::LargeInput,
        )
    });
    group.finish();
}

/// Medians of `repetitions` interleaved runs of the pore update and the DEM proxy, so a
/// change in machine load affects both alike.
fn interleaved(stepper: &mut Stepper, dem: &mut DemProxy, repetitions: usize) -> (f64, f64) {
    let (mut pore, mut proxy) = (Vec::new(), Vec::new());
    for _ in 0..5 {
        stepper.step();
        dem.step();
    }
    for _ in 0..repetitions {
        let t = Instant::now();
        stepper.step();
        pore.push(t.elapsed().as_secs_f64() * 1e6);
        let t = Instant::now();
        dem.step();
        proxy.push(t.elapsed().as_secs_f64() * 1e6);
    }
    pore.sort_by(f64::total_cmp);
    proxy.sort_by(f64::total_cmp);
    (pore[repetitions / 2], proxy[repetitions / 2])
}

fn summary(packing: &Packing) {
    let net = PoreNetwork::build(&packing.particles, &packing.ring, &packing.contacts).unwrap();
    println!(
        "\nassembly: {} discs, {} ring segments, {} contacts, {} pores, {} floaters, {} null faces",
        packing.particles.len(),
        packing.ring.len(),
        packing.contacts.len(),
        net.n_pores(),
        net.floaters().count(),
        net.null_faces().count()
    );
    let build_us = median_micros(
        || {
            black_box(
                PoreNetwork::build(&packing.particles, &packing.ring, &packing.contacts).unwrap(),
            );
        },
        21,
    );
    println!("medians (std::time), single thread, each update interleaved with a DEM proxy step:");
    println!("  full build                                 {build_us:>9.1} µs");
    let mut dem = DemProxy::new(packing);
    for k in [0usize, 1, 10, 100] {
        let mut stepper = Stepper::new(packing, k);
        let (us, dem_us) = interleaved(&mut stepper, &mut dem, 201);
        println!(
            "  update, {k:>3} contacts changed  {us:>9.1} µs | DEM proxy {dem_us:>7.1} µs | ratio {:>5.2} | {:>5.1} % of {EXPECTED_DEM_STEP_MS} ms",
            us / dem_us,
            100.0 * us / (1000.0 * EXPECTED_DEM_STEP_MS)
        );
    }
    let mut stepper = Stepper::new(packing, 1);
    let us = median_micros(|| stepper.step_with_fluid(), 101);
    println!("  update + transfer_fluid, 1 contact changed {us:>9.1} µs");
    let mut checked = net.clone();
    let us = median_micros(|| checked.check_nesting().unwrap(), 101);
    let mut members = vec![0usize; net.n_pores()];
    for (_, pore) in net.floaters() {
        members[pore as usize] += 1;
    }
    for (_, pore) in net.holes() {
        members[pore as usize] += 1;
    }
    let shared: Vec<usize> = members.into_iter().filter(|&m| m > 1).collect();
    println!(
        "  nesting check (run by every update)        {us:>9.1} µs | {} pores hold 2+ members, at most {}, {} member pairs",
        shared.len(),
        shared.iter().max().unwrap_or(&0),
        shared.iter().map(|m| m * m).sum::<usize>()
    );
}

/// Medians of 301 updates (7 blocks of 43) without contact changes on one and two threads, interleaved
/// step by step, at sizes from 250 to 10,000 discs.
fn thread_scan() {
    let pools: Vec<rayon::ThreadPool> = [1, 2]
        .iter()
        .map(|&n| {
            rayon::ThreadPoolBuilder::new()
                .num_threads(n)
                .build()
                .unwrap()
        })
        .collect();
    println!("discs  visits  update 1 thread (µs)  2 threads (µs)  2/1 speed-up");
    for n in [250, 500, 1_000, 1_500, 2_000, 3_000, 5_000, 10_000] {
        let packing = common::lattice_assembly(n, 278.min(n / 8).max(32), 2024);
        let mut steppers: Vec<Stepper> = (0..2).map(|_| Stepper::new(&packing, 0)).collect();
        let visits = 2 * (steppers[0].net.n_contacts() + steppers[0].net.n_segments());
        let mut times = [Vec::new(), Vec::new()];
        // Blocks of 43 steps, alternating pools, each block timed inside its pool (as the
        // driver runs a whole step inside its pool).
        for _ in 0..7 {
            for (k, pool) in pools.iter().enumerate() {
                let (stepper, times) = (&mut steppers[k], &mut times[k]);
                pool.install(|| {
                    for _ in 0..43 {
                        let t = Instant::now();
                        stepper.step();
                        times.push(t.elapsed().as_secs_f64() * 1e6);
                    }
                });
            }
        }
        for t in &mut times {
            t.sort_by(f64::total_cmp);
        }
        let (one, two) = (times[0][150], times[1][150]);
        println!(
            "{n:>5}  {visits:>6}  {one:>20.1}  {two:>14.1}  {:>12.2}",
            one / two
        );
    }
}

fn main() {
    let started = Instant::now();
    let packing = assembly();
    println!(
        "assembly generated in {:.1} s",
        started.elapsed().as_secs_f64()
    );
    // `PORES_PROFILE_K=k`: only step the update with k changes (for a profiler) and exit.
    if let Some(k) = std::env::var("PORES_PROFILE_K")
        .ok()
        .and_then(|s| s.parse().ok())
    {
        let mut stepper = Stepper::new(&packing, k);
        let mut dem = DemProxy::new(&packing);
        let (mut pore_times, mut dem_times) = (Vec::new(), Vec::new());
        for _ in 0..500 {
            let t = Instant::now();
            stepper.step();
            pore_times.push(t.elapsed().as_secs_f64() * 1e6);
            let t = Instant::now();
            dem.step();
            dem_times.push(t.elapsed().as_secs_f64() * 1e6);
        }
        pore_times.sort_by(f64::total_cmp);
        dem_times.sort_by(f64::total_cmp);
        let (p, d) = (pore_times[250], dem_times[250]);
        println!(
            "update with {k} changes: median {p:.1} µs; DEM proxy {d:.1} µs; ratio {:.2}",
            p / d
        );
        return;
    }
    // `PORES_THREAD_SCAN=1`: the per-step update (no contact changed) at several sizes on
    // pools of one and two threads, interleaved, and exit (the crossover that sets
    // `PARALLEL_AREA_MIN_VISITS`).
    if std::env::var_os("PORES_THREAD_SCAN").is_some() {
        thread_scan();
        return;
    }
    let mut criterion = Criterion::default().configure_from_args();
    benches(&mut criterion, &packing);
    criterion.final_summary();
    summary(&packing);
}
