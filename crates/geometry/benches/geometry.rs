//! Geometry benchmarks (criterion), run by `cargo xtask bench geometry`.
//!
//! - `narrow_phase`: contact evaluations per second on 4096 pairs per iteration: disc–disc,
//!   ellipse–ellipse of aspect 1.5 and 3 (cold, and warm-started from the previous step's
//!   normal angle), disc–segment; the baseline is a plain loop computing the centre
//!   distance of the same disc pairs.
//! - `crossings`: outline crossings per second, disc–disc and ellipse–ellipse.
//! - `broad_phase`: candidate search for 10⁴ discs (D ~ U[0.3, 0.6] mm on a jittered
//!   lattice): the crate's cell grid (rebuild, and the per-step staleness check) against the
//!   same search with parry2d's BVH (build + self-traversal, and refit + self-traversal);
//!   the baseline is one pass over the bodies computing their AABBs.
//!
//! After criterion's own report, a summary prints every median with its throughput and its
//! ratio to the group's baseline, and the issue-2 targets (disc–disc ≥ 5·10⁷ pairs/s,
//! warm ellipse–ellipse ≥ 5·10⁶ pairs/s on one core).
//!
//! Times are the benchmark thread's CPU time (`CLOCK_THREAD_CPUTIME_ID`, through the
//! `cpu-time` crate), not wall time: the machines these run on are shared, and wall time
//! would count the time the thread waits for a core. Everything runs on one thread.

use std::hint::black_box;
use std::path::{Path, PathBuf};
use std::time::Duration;

use cpu_time::ThreadTime;
use criterion::measurement::{Measurement, ValueFormatter, WallTime};
use criterion::{BenchmarkGroup, Criterion, Throughput};
use glam::DVec2;
use parry2d_f64::bounding_volume::Aabb;
use parry2d_f64::partitioning::{Bvh, BvhBuildStrategy, BvhWorkspace};
use poredem_geometry::{BroadPhase, Contact, Ellipse, contact, crossings};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

/// Pairs evaluated per benchmark iteration (enough to hide loop overhead, small enough
/// to stay in L1/L2 cache like a DEM's contact list traversal).
const PAIRS: usize = 4096;
/// Bodies in the broad-phase assembly.
const BODIES: usize = 10_000;
/// Mean grain diameter of the assembly (m).
const D50: f64 = 0.45e-3;

/// A pair of bodies and the warm-start hint from the previous step.
#[derive(Clone, Copy)]
struct Pair {
    a: Ellipse,
    b: Ellipse,
    hint: f64,
}

/// Shape of aspect `aspect` with the area of a disc of diameter `diameter`.
fn grain(rng: &mut ChaCha8Rng, aspect: f64) -> Ellipse {
    let diameter = rng.random_range(0.3e-3..0.6e-3);
    let b = 0.5 * diameter / aspect.sqrt();
    Ellipse::new(
        DVec2::ZERO,
        rng.random_range(-std::f64::consts::PI..std::f64::consts::PI),
        aspect * b,
        b,
    )
    .unwrap()
}

/// Pairs in contact as in a packing: B placed at overlap U[0, 0.02]·b_min along a random
/// direction from A. The hint is the normal angle of the same pair one DEM step earlier
/// (B displaced by 1e-3·b and turned by 1e-3 rad: a generous step).
fn contact_pairs(aspect: f64, seed: u64) -> Vec<Pair> {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    (0..PAIRS)
        .map(|_| {
            let a = grain(&mut rng, aspect).with_pose(
                DVec2::new(rng.random_range(0.0..0.05), rng.random_range(0.0..0.05)),
                rng.random_range(-3.0..3.0),
            );
            let shape_b = grain(&mut rng, aspect);
            let direction = DVec2::from_angle(rng.random_range(-3.2..3.2));
            let probe = shape_b.with_pose(a.centre() + 10.0 * a.a() * direction, shape_b.angle());
            let c0 = contact(&a, &probe, None).unwrap();
            let overlap = rng.random_range(0.0..0.02) * a.b().min(probe.b());
            let b = probe.with_pose(
                probe.centre() + (c0.overlap - overlap) * c0.normal,
                probe.angle(),
            );
            let step = 1e-3 * b.b();
            let previous = b.with_pose(
                b.centre()
                    + DVec2::new(rng.random_range(-step..step), rng.random_range(-step..step)),
                b.angle() + rng.random_range(-1e-3..1e-3),
            );
            let hint = contact(&a, &previous, None).unwrap().normal_angle;
            Pair { a, b, hint }
        })
        .collect()
}

/// Discs resting on ring segments of length ~D50 at overlap U[0, 0.02]·r; both face and
/// end-vertex contacts occur.
fn segment_pairs(seed: u64) -> Vec<Pair> {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    (0..PAIRS)
        .map(|_| {
            let p0 = DVec2::new(rng.random_range(0.0..0.05), rng.random_range(0.0..0.05));
            let wall = Ellipse::segment(
                p0,
                p0 + D50 * DVec2::from_angle(rng.random_range(-3.2..3.2)),
            )
            .unwrap();
            let disc = grain(&mut rng, 1.0);
            let (e1, e2) = wall.axes();
            let foot = wall.centre() + rng.random_range(-1.2..1.2) * wall.a() * e1;
            let probe = disc.with_pose(foot + 10.0 * D50 * e2, 0.0);
            let c0 = contact(&wall, &probe, None).unwrap();
            let overlap = rng.random_range(0.0..0.02) * disc.a();
            let b = probe.with_pose(probe.centre() + (c0.overlap - overlap) * c0.normal, 0.0);
            Pair {
                a: wall,
                b,
                hint: c0.normal_angle,
            }
        })
        .collect()
}

fn sum_overlaps(pairs: &[Pair], warm: bool) -> f64 {
    let mut total = 0.0;
    for p in pairs {
        let hint = if warm { Some(p.hint) } else { None };
        let c: Contact = contact(&p.a, &p.b, hint).unwrap();
        total += c.overlap + c.point.x;
    }
    total
}

fn narrow_phase(c: &mut Bench) {
    let discs = contact_pairs(1.0, 1);
    let aspect_15 = contact_pairs(1.5, 2);
    let aspect_3 = contact_pairs(3.0, 3);
    let walls = segment_pairs(4);
    let mut group = c.benchmark_group("narrow_phase");
    configure(&mut group);
    group.throughput(Throughput::Elements(PAIRS as u64));
    group.bench_function("baseline_centre_distance", |b| {
        b.iter(|| {
            let pairs = black_box(&discs);
            let mut total = 0.0;
            for p in pairs {
                total += (p.b.centre() - p.a.centre()).length();
            }
            total
        })
    });
    group.bench_function("disc_disc", |b| {
        b.iter(|| sum_overlaps(black_box(&discs), false))
    });
    for (name, pairs) in [("aspect_1.5", &aspect_15), ("aspect_3", &aspect_3)] {
        group.bench_function(format!("ellipse_ellipse_{name}_cold"), |b| {
            b.iter(|| sum_overlaps(black_box(pairs), false))
        });
        group.bench_function(format!("ellipse_ellipse_{name}_warm"), |b| {
            b.iter(|| sum_overlaps(black_box(pairs), true))
        });
    }
    group.bench_function("disc_segment", |b| {
        b.iter(|| sum_overlaps(black_box(&walls), false))
    });
    group.finish();
}

fn crossing_benches(c: &mut Bench) {
    let discs = contact_pairs(1.0, 5);
    let ellipses = contact_pairs(1.5, 6);
    // Overlaps are U[0, 0.02]·b, so all but the rare zero-overlap pair cross.
    for pairs in [&discs, &ellipses] {
        let crossing = pairs
            .iter()
            .filter(|p| crossings(&p.a, &p.b).is_some())
            .count();
        assert!(
            crossing + 8 >= PAIRS,
            "only {crossing} of {PAIRS} pairs cross"
        );
    }
    let mut group = c.benchmark_group("crossings");
    configure(&mut group);
    group.throughput(Throughput::Elements(PAIRS as u64));
    group.bench_function("baseline_centre_distance", |b| {
        b.iter(|| {
            let mut total = 0.0;
            for p in black_box(&discs) {
                total += (p.b.centre() - p.a.centre()).length();
            }
            total
        })
    });
    for (name, pairs) in [
        ("disc_disc", &discs),
        ("ellipse_ellipse_aspect_1.5", &ellipses),
    ] {
        group.bench_function(name, |b| {
            b.iter(|| {
                let mut total = 0.0;
                for p in black_box(pairs) {
                    if let Some(x) = crossings(&p.a, &p.b) {
                        total += x.a_to_b.x + x.b_to_a.y;
                    }
                }
                total
            })
        });
    }
    group.finish();
}

/// A packed assembly: 100 × 100 jittered lattice of discs D ~ U[0.3, 0.6] mm with
/// spacing D50, so neighbours overlap or nearly touch as in a dense packing.
fn assembly(seed: u64) -> (Vec<DVec2>, Vec<f64>) {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let side = (BODIES as f64).sqrt() as usize;
    let mut centres = Vec::with_capacity(BODIES);
    let mut radii = Vec::with_capacity(BODIES);
    for row in 0..side {
        for column in 0..side {
            let jitter = DVec2::new(rng.random_range(-0.1..0.1), rng.random_range(-0.1..0.1));
            centres.push(D50 * (DVec2::new(column as f64, row as f64) + jitter));
            radii.push(0.5 * rng.random_range(0.3e-3..0.6e-3));
        }
    }
    (centres, radii)
}

/// AABB of each bounding circle grown by half the skin: two boxes overlap whenever the
/// circles are closer than `skin` (and sometimes when they are not; pairs are filtered).
fn skin_boxes(centres: &[DVec2], radii: &[f64], skin: f64) -> Vec<Aabb> {
    centres
        .iter()
        .zip(radii)
        .map(|(c, r)| Aabb::from_half_extents(*c, DVec2::splat(r + 0.5 * skin)))
        .collect()
}

/// The BVH search with exactly the grid's output: pairs closer than r_i + r_j + skin,
/// `[i, j]` with `i < j`, sorted.
fn bvh_pairs(
    bvh: &Bvh,
    workspace: &mut BvhWorkspace,
    centres: &[DVec2],
    radii: &[f64],
    skin: f64,
    pairs: &mut Vec<[u32; 2]>,
) {
    pairs.clear();
    bvh.traverse_bvtt_single_tree::<false>(workspace, &mut |i, j| {
        let reach = radii[i as usize] + radii[j as usize] + skin;
        if centres[i as usize].distance_squared(centres[j as usize]) < reach * reach {
            pairs.push(if i < j { [i, j] } else { [j, i] });
        }
    });
    pairs.sort_unstable();
}

fn broad_phase(c: &mut Bench) {
    let (centres, radii) = assembly(7);
    let skin = 0.1 * D50;
    // A later step: every body moved by up to 0.2·skin (no rebuild due yet).
    let mut rng = ChaCha8Rng::seed_from_u64(8);
    let moved: Vec<DVec2> = centres
        .iter()
        .map(|c| {
            *c + 0.2
                * skin
                * DVec2::from_angle(rng.random_range(-3.2..3.2))
                * rng.random_range(0.0..1.0)
        })
        .collect();

    // Both searches give the same candidates.
    let mut grid = BroadPhase::new(skin).unwrap();
    grid.rebuild(&centres, &radii);
    let mut workspace = BvhWorkspace::default();
    let tree = Bvh::from_leaves(
        BvhBuildStrategy::Binned,
        &skin_boxes(&centres, &radii, skin),
    );
    let mut from_tree = Vec::new();
    bvh_pairs(
        &tree,
        &mut workspace,
        &centres,
        &radii,
        skin,
        &mut from_tree,
    );
    assert_eq!(
        grid.candidate_pairs(),
        &from_tree[..],
        "grid and BVH disagree"
    );
    assert!(!grid.needs_rebuild(&moved, &radii));
    println!(
        "broad phase: {BODIES} bodies, {} candidate pairs ({:.2} per body), skin {skin:e} m",
        from_tree.len(),
        from_tree.len() as f64 / BODIES as f64
    );

    let mut group = c.benchmark_group("broad_phase_10k");
    configure(&mut group);
    group.throughput(Throughput::Elements(BODIES as u64));
    group.bench_function("baseline_aabbs", |b| {
        b.iter(|| skin_boxes(black_box(&centres), black_box(&radii), skin))
    });
    group.bench_function("grid_rebuild", |b| {
        let mut grid = BroadPhase::new(skin).unwrap();
        b.iter(|| {
            grid.rebuild(black_box(&centres), black_box(&radii));
            grid.candidate_pairs().len()
        })
    });
    group.bench_function("grid_update_no_rebuild_due", |b| {
        let mut grid = BroadPhase::new(skin).unwrap();
        grid.rebuild(&centres, &radii);
        b.iter(|| grid.update(black_box(&moved), black_box(&radii)))
    });
    for (name, strategy) in [
        ("bvh_binned_build_and_pairs", BvhBuildStrategy::Binned),
        ("bvh_ploc_build_and_pairs", BvhBuildStrategy::Ploc),
    ] {
        group.bench_function(name, |b| {
            let mut workspace = BvhWorkspace::default();
            let mut pairs = Vec::new();
            b.iter(|| {
                let boxes = skin_boxes(black_box(&centres), black_box(&radii), skin);
                let tree = Bvh::from_leaves(strategy, &boxes);
                bvh_pairs(&tree, &mut workspace, &centres, &radii, skin, &mut pairs);
                pairs.len()
            })
        });
    }
    group.bench_function("bvh_refit_and_pairs", |b| {
        let mut workspace = BvhWorkspace::default();
        let mut tree = Bvh::from_leaves(
            BvhBuildStrategy::Binned,
            &skin_boxes(&centres, &radii, skin),
        );
        let mut pairs = Vec::new();
        let mut flip = false;
        b.iter(|| {
            // Alternate between the two configurations so every refit has work to do.
            flip = !flip;
            let now = if flip { &moved } else { &centres };
            for (k, (c, r)) in now.iter().zip(&radii).enumerate() {
                tree.insert_or_update_partially(
                    Aabb::from_half_extents(*c, DVec2::splat(r + 0.5 * skin)),
                    k as u32,
                    0.0,
                );
            }
            tree.refit(&mut workspace);
            bvh_pairs(&tree, &mut workspace, now, &radii, skin, &mut pairs);
            pairs.len()
        })
    });
    group.finish();
}

/// Criterion measurement by the thread's CPU time, formatted like wall time.
struct ThreadCpuTime;

/// Source of the duration formatter ([`WallTime`]'s own).
static WALL_TIME: WallTime = WallTime;

impl Measurement for ThreadCpuTime {
    type Intermediate = ThreadTime;
    type Value = Duration;

    fn start(&self) -> ThreadTime {
        ThreadTime::now()
    }
    fn end(&self, start: ThreadTime) -> Duration {
        start.elapsed()
    }
    fn add(&self, v1: &Duration, v2: &Duration) -> Duration {
        *v1 + *v2
    }
    fn zero(&self) -> Duration {
        Duration::ZERO
    }
    fn to_f64(&self, value: &Duration) -> f64 {
        value.as_nanos() as f64
    }
    fn formatter(&self) -> &dyn ValueFormatter {
        WALL_TIME.formatter()
    }
}

type Bench = Criterion<ThreadCpuTime>;

fn configure(group: &mut BenchmarkGroup<'_, ThreadCpuTime>) {
    group
        .warm_up_time(Duration::from_secs(1))
        .measurement_time(Duration::from_secs(3))
        .sample_size(60);
}

/// Criterion's results directory: `<target>/criterion`, the target directory taken from
/// this executable's path (`<target>/<profile>/deps/<bench>`).
fn results_directory() -> PathBuf {
    std::env::current_exe()
        .ok()
        .and_then(|exe| exe.ancestors().nth(3).map(Path::to_path_buf))
        .unwrap_or_else(|| PathBuf::from("target"))
        .join("criterion")
}

/// Median time per iteration (ns) of a finished benchmark, from criterion's estimates.
fn median_ns(group: &str, name: &str) -> Option<f64> {
    let path = results_directory()
        .join(group)
        .join(name)
        .join("new/estimates.json");
    let text = std::fs::read_to_string(path).ok()?;
    let json: serde_json::Value = serde_json::from_str(&text).ok()?;
    json["median"]["point_estimate"].as_f64()
}

fn summary() {
    let groups: [(&str, usize, &[&str]); 3] = [
        (
            "narrow_phase",
            PAIRS,
            &[
                "baseline_centre_distance",
                "disc_disc",
                "ellipse_ellipse_aspect_1.5_cold",
                "ellipse_ellipse_aspect_1.5_warm",
                "ellipse_ellipse_aspect_3_cold",
                "ellipse_ellipse_aspect_3_warm",
                "disc_segment",
            ],
        ),
        (
            "crossings",
            PAIRS,
            &[
                "baseline_centre_distance",
                "disc_disc",
                "ellipse_ellipse_aspect_1.5",
            ],
        ),
        (
            "broad_phase_10k",
            BODIES,
            &[
                "baseline_aabbs",
                "grid_rebuild",
                "grid_update_no_rebuild_due",
                "bvh_binned_build_and_pairs",
                "bvh_ploc_build_and_pairs",
                "bvh_refit_and_pairs",
            ],
        ),
    ];
    println!(
        "\nsummary (medians of thread CPU time; ratio = median / the group's baseline median)"
    );
    for (group, elements, names) in groups {
        let Some(baseline) = median_ns(group, names[0]) else {
            continue;
        };
        for name in names {
            let Some(median) = median_ns(group, name) else {
                continue;
            };
            let per_element = median / elements as f64;
            println!(
                "  {group}/{name}: {:>10.1} µs per iteration, {:>8.2} ns per item, {:.3e} items/s, ratio {:.1}",
                median / 1e3,
                per_element,
                1e9 / per_element,
                median / baseline
            );
        }
    }
    let rate = |name: &str| median_ns("narrow_phase", name).map(|m| 1e9 * PAIRS as f64 / m);
    for (name, target) in [
        ("disc_disc", 5e7),
        ("ellipse_ellipse_aspect_1.5_warm", 5e6),
        ("ellipse_ellipse_aspect_3_warm", 5e6),
    ] {
        if let Some(r) = rate(name) {
            let verdict = if r >= target { "met" } else { "MISSED" };
            println!("  target {name} ≥ {target:.0e} pairs/s: {r:.3e} pairs/s, {verdict}");
        }
    }
}

fn main() {
    let mut criterion = Criterion::default()
        .with_measurement(ThreadCpuTime)
        .output_directory(&results_directory())
        .configure_from_args();
    narrow_phase(&mut criterion);
    crossing_benches(&mut criterion);
    broad_phase(&mut criterion);
    criterion.final_summary();
    summary();
}
