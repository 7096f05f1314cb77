//! The parallel area pass: a network large enough to be split across the rayon pool
//! comes out bit for bit the same on one thread and on two, through a build and a run of
//! updates that change the topology.

mod common;

use common::Packing;
use glam::DVec2;
use poredem_geometry::Ellipse;
use poredem_pores::{Body, PARALLEL_AREA_MIN_VISITS, PoreNetwork};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

/// Poses jittered by a small fraction of a radius: the same contacts, new areas.
fn jittered(particles: &[Ellipse], seed: u64) -> Vec<Ellipse> {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    particles
        .iter()
        .map(|p| {
            let s = 1e-6 * p.a();
            let d = DVec2::new(rng.random_range(-s..s), rng.random_range(-s..s));
            p.with_pose(p.centre() + d, p.angle() + rng.random_range(-1e-4..1e-4))
        })
        .collect()
}

/// Every byte of the network after a build and four updates (areas, centroids, classes,
/// crossing points, the transition), run on a pool of `threads` threads; each update
/// toggles 25 particle–particle contacts (they vanish, then reappear).
fn run_on(threads: usize, packing: &Packing) -> Vec<String> {
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(threads)
        .build()
        .unwrap();
    pool.install(|| {
        let mut net =
            PoreNetwork::build(&packing.particles, &packing.ring, &packing.contacts).unwrap();
        let toggled: Vec<[Body; 2]> = packing
            .contacts
            .iter()
            .copied()
            .filter(|c| !c[0].is_segment() && !c[1].is_segment())
            .step_by(97)
            .take(25)
            .collect();
        let mut states = vec![serde_json::to_string(&net).unwrap()];
        for step in 0..4u64 {
            let poses = jittered(&packing.particles, step);
            let (appeared, vanished): (&[[Body; 2]], &[[Body; 2]]) = if step % 2 == 0 {
                (&[], &toggled)
            } else {
                (&toggled, &[])
            };
            net.update(&poses, &packing.ring, appeared, vanished)
                .unwrap();
            states.push(serde_json::to_string(&net).unwrap());
        }
        states
    })
}

#[test]
fn area_pass_gives_the_same_bits_on_one_thread_and_on_two() {
    let packing = common::lattice_assembly(11_000, 278, 5);
    let net = PoreNetwork::build(&packing.particles, &packing.ring, &packing.contacts).unwrap();
    // Every live half-edge (contacts and hinges, two each) is one visit of a face walk.
    let visits = 2 * (net.n_contacts() + net.n_segments());
    assert!(
        visits >= PARALLEL_AREA_MIN_VISITS,
        "{visits} visits: too few for the parallel path to split in several pieces"
    );
    let one = run_on(1, &packing);
    let two = run_on(2, &packing);
    assert_eq!(one.len(), two.len());
    for (step, (a, b)) in one.iter().zip(&two).enumerate() {
        assert!(
            a == b,
            "state after step {step} differs between 1 and 2 threads"
        );
    }
    // The updates did change the pores (so the comparison covers re-traced faces).
    assert_ne!(one[0], one[1]);
}
