//! Property tests on random packings (discs, ellipses up to aspect 3, and mixes): the area
//! identity (also across many chunks of the area pass, and for a face longer than a
//! chunk), Euler's formula, fluid mass balance under motions that make and break
//! contacts, and the incremental update against the full rebuild.

mod common;

use common::{Packing, PackingSpec, generate, random_motion};
use poredem_pores::{Churn, PoreNetwork, PoreSource, Transition, compensated_sum, track_groups};
use proptest::prelude::*;
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;

fn spec(kind: u8, n: usize, remove_fraction: f64, seed: u64) -> PackingSpec {
    let mut spec = PackingSpec::discs(n, seed);
    spec.remove_fraction = remove_fraction;
    match kind {
        0 => {}
        1 => {
            spec.max_aspect = 3.0;
            spec.ellipse_fraction = 1.0;
            spec.solid_fraction = 0.8;
        }
        _ => {
            spec.max_aspect = 3.0;
            spec.ellipse_fraction = 0.5;
            spec.solid_fraction = 0.82;
        }
    }
    spec
}

fn build(packing: &Packing) -> PoreNetwork {
    PoreNetwork::build(&packing.particles, &packing.ring, &packing.contacts)
        .expect("generated packings build")
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 12, failure_persistence: None, ..ProptestConfig::default() })]

    /// Σ pores + Σ bodies − Σ lenses − Σ caps + Σ corners = ring area (SPEC §4).
    #[test]
    fn area_identity_holds_to_1e_9_on_random_packings_of_discs_ellipses_and_mixes(
        kind in 0u8..3,
        n in 40usize..160,
        remove in prop_oneof![Just(0.0), Just(0.15)],
        seed in any::<u64>(),
    ) {
        let packing = generate(&spec(kind, n, remove, seed));
        let net = build(&packing);
        let (ring_area, total) = common::area_identity(&net, &packing);
        let residual = (total - ring_area) / ring_area;
        prop_assert!(residual.abs() < 1e-9, "residual {residual:e}");
        // Every pore has positive area; null faces exactly zero.
        prop_assert!(net.pore_areas().iter().all(|&a| a > 0.0));
        prop_assert!(net.null_faces().all(|f| f.walk_area() == 0.0));
    }

    /// V − E + F = 1 + C for every traced graph, including loose packings with floaters,
    /// dangling particles and floating clusters.
    #[test]
    fn euler_formula_holds_for_every_traced_graph(
        kind in 0u8..3,
        n in 30usize..150,
        remove in prop_oneof![Just(0.0), Just(0.1), Just(0.25)],
        seed in any::<u64>(),
    ) {
        let packing = generate(&spec(kind, n, remove, seed));
        let net = build(&packing);
        let counts = net.euler_counts();
        prop_assert!(counts.holds(), "{counts:?}");
        prop_assert_eq!(counts.edges, packing.contacts.len() + packing.ring.len());
    }

    /// Σw is invariant (1e-12 relative) through random sequences of motions that make and
    /// break contacts, move floaters in and out of pores and split and merge pores.
    #[test]
    fn fluid_mass_is_conserved_through_random_motions_that_make_and_break_contacts(
        kind in 0u8..3,
        n in 40usize..120,
        remove in prop_oneof![Just(0.05), Just(0.2)],
        seed in any::<u64>(),
    ) {
        let mut packing = generate(&spec(kind, n, remove, seed));
        let mut net = build(&packing);
        let mut w: Vec<f64> = net.pore_areas().to_vec();
        let total = compensated_sum(&w);
        let mut rng = ChaCha8Rng::seed_from_u64(seed ^ 0x5eed);
        let mut new_w = Vec::new();
        for _ in 0..25 {
            let Some(next) = random_motion(&packing, &mut rng) else { continue };
            let (appeared, vanished) = common::contact_changes(&packing.contacts, &next.contacts);
            net.update(&next.particles, &next.ring, &appeared, &vanished)
                .expect("update of a buildable state");
            // Even after these large motions the faces, holes and areas are those of a
            // fresh build (groups may differ: crossing points may jump across lenses).
            common::assert_same_network(&net, &build(&next), 1.0, 1e-12);
            net.transfer_fluid(&w, &mut new_w).unwrap();
            std::mem::swap(&mut w, &mut new_w);
            let now = compensated_sum(&w);
            prop_assert!((now - total).abs() <= 1e-12 * total, "Σw {total} -> {now}");
            prop_assert!(w.iter().all(|&x| x > 0.0));
            packing = next;
        }
    }
}

/// Every new pore's predecessor is where its fluid comes from: its kept old pore, or the
/// first old pore of its group.
fn assert_predecessors_are_sources(transition: &Transition) {
    let mut predecessors = Vec::new();
    transition.predecessors_into(&mut predecessors);
    assert_eq!(predecessors.len(), transition.n_new_pores());
    for (j, &p) in predecessors.iter().enumerate() {
        let expected = match transition.source_of(j) {
            PoreSource::Kept(i) => i,
            PoreSource::Group(g) => transition.listed_group(g as usize).old[0],
        };
        assert_eq!(p, expected, "new pore {j}");
        assert!((p as usize) < transition.n_old_pores(), "new pore {j}");
    }
}

/// One long random run: after every step the incremental network must equal a fresh
/// build (same pores, holes, floaters, null faces, areas, centroids), and its groups must
/// equal the arc rule applied to every face of the two fresh networks.
fn incremental_run(kind: u8, n: usize, remove: f64, seed: u64, steps: usize) -> Churn {
    let mut packing = generate(&spec(kind, n, remove, seed));
    let mut net = build(&packing);
    let mut previous_full = build(&packing);
    let mut motion = common::QuasiStatic::new(seed.wrapping_mul(31));
    let mut total = Churn::default();
    let scale = packing.particles.iter().map(|p| p.a()).fold(0.0, f64::max);
    for step in 0..steps {
        let Some(next) = motion.next(&packing) else {
            continue;
        };
        let (appeared, vanished) = common::contact_changes(&packing.contacts, &next.contacts);
        let previous = net.clone();
        net.update(&next.particles, &next.ring, &appeared, &vanished)
            .unwrap_or_else(|e| panic!("seed {seed} step {step}: {e}"));
        let full = build(&next);
        common::assert_same_network(&net, &full, scale, 1e-12);
        let reference = track_groups(&previous_full, &full).unwrap();
        let mine = common::group_set(net.transition(), &previous, &net);
        let theirs = common::group_set(&reference, &previous_full, &full);
        if mine != theirs {
            let only_mine: Vec<_> = mine
                .difference(&theirs)
                .map(|g| (g.0.len(), g.1.len()))
                .collect();
            let only_theirs: Vec<_> = theirs
                .difference(&mine)
                .map(|g| (g.0.len(), g.1.len()))
                .collect();
            panic!(
                "seed {seed} step {step}: groups differ: incremental-only (old, new) sizes {only_mine:?}, reference-only {only_theirs:?}"
            );
        }
        assert_predecessors_are_sources(net.transition());
        assert_predecessors_are_sources(&reference);
        let churn = *net.churn();
        assert_eq!(churn.split, reference.churn().split);
        assert_eq!(churn.merged, reference.churn().merged);
        assert_eq!(churn.regrouped, reference.churn().regrouped);
        assert_eq!(churn.unchanged, reference.churn().unchanged);
        total.accumulate(&churn);
        packing = next;
        previous_full = full;
    }
    total
}

/// A corner pocket opens between two pores at step 236 of this run (a new pore with no
/// old one, merged into a neighbour group). Both neighbours meet it once; the merge used
/// to break that tie by pore number, which an update and a rebuild assign differently,
/// so the two chose different neighbours. It now takes the nearer pore (centroids).
#[test]
fn incremental_groups_equal_the_rebuilds_when_a_pocket_opens_between_two_pores() {
    let churn = incremental_run(2, 100, 0.0, 111, 240);
    assert!(churn.opened_merged_away >= 1, "{churn:?}");
}

/// The same check on 24 more runs (about a minute); opt-in:
/// `cargo test -p poredem-pores --release --test properties -- --ignored`
/// (`SEED_BASE=n` picks another set of seeds).
#[test]
#[ignore]
fn incremental_update_equals_full_rebuild_many_seeds() {
    let mut total = Churn::default();
    let base: u64 = std::env::var("SEED_BASE")
        .ok()
        .and_then(|s| s.parse().ok())
        .unwrap_or(100);
    for s in 0..24u64 {
        let kind = (s % 3) as u8;
        let remove = [0.0, 0.1, 0.25][(s / 3 % 3) as usize];
        let churn = incremental_run(kind, 100, remove, base + s, 400);
        total.accumulate(&churn);
    }
    eprintln!("churn over the runs: {total:?}");
}

#[test]
fn incremental_update_equals_full_rebuild_over_long_random_runs() {
    let mut total = Churn::default();
    for (kind, n, remove, seed) in [
        (0u8, 150, 0.0, 1u64),
        (0, 150, 0.15, 2),
        (1, 100, 0.1, 3),
        (2, 120, 0.2, 4),
    ] {
        let churn = incremental_run(kind, n, remove, seed, 600);
        total.accumulate(&churn);
    }
    eprintln!("churn over the runs: {total:?}");
    // The runs exercised every kind of change.
    assert!(
        total.contacts_made > 50 && total.contacts_broken > 50,
        "{total:?}"
    );
    assert!(total.split > 10 && total.merged > 10, "{total:?}");
    assert!(total.reshaped > 0, "{total:?}");
}

/// The area pass measures the faces a chunk of about a thousand visits at a time (a longer
/// face gets a chunk of its own): the identity must hold when a packing spans many chunks,
/// and a face of thousands of visits must get its exact area.
#[test]
fn area_identity_holds_across_many_chunks_and_for_a_face_longer_than_a_chunk() {
    for (kind, seed) in [(0u8, 21u64), (2, 22)] {
        let packing = generate(&spec(kind, 1500, 0.15, seed));
        let net = build(&packing);
        let (ring_area, total) = common::area_identity(&net, &packing);
        let residual = (total - ring_area) / ring_area;
        assert!(residual.abs() < 1e-9, "kind {kind}: residual {residual:e}");
        assert!(net.pore_areas().iter().all(|&a| a > 0.0));
    }
    // A 3,000-gon ring holding two floating discs and nothing else: one pore, walked over
    // all 3,000 segments, of area polygon − π(r₁² + r₂²).
    let n = 3000;
    let radius = 10.0;
    let ring = common::ring_polygon(radius, n);
    let discs = [
        poredem_geometry::Ellipse::disc(glam::DVec2::new(-2.0, 1.0), 1.5).unwrap(),
        poredem_geometry::Ellipse::disc(glam::DVec2::new(3.0, -0.5), 0.75).unwrap(),
    ];
    let net = PoreNetwork::build(&discs, &ring, &[]).unwrap();
    let polygon = 0.5 * n as f64 * radius * radius * (std::f64::consts::TAU / n as f64).sin();
    let expected = polygon - std::f64::consts::PI * (1.5f64.powi(2) + 0.75f64.powi(2));
    assert_eq!(net.pore_areas().len(), 1);
    let area = net.pore_areas()[0];
    assert!(
        (area / expected - 1.0).abs() < 1e-12,
        "area {area} against {expected}"
    );
}

/// The groups of the last update as comparable data: per new pore its source, and per
/// listed group its old and new pores and the fluid weights of its new ones.
fn transition_key(t: &Transition) -> String {
    let sources: Vec<String> = (0..t.n_new_pores())
        .map(|j| format!("{:?}", t.source_of(j)))
        .collect();
    let groups: Vec<String> = (0..t.n_listed_groups())
        .map(|g| format!("{:?}", t.listed_group(g)))
        .collect();
    format!("{sources:?} {groups:?} {:?}", t.churn())
}

/// The error of an `update_filling` that must fail.
fn refused(
    network: &mut poredem_pores::PoreNetwork,
    fill: impl FnOnce(&mut Vec<poredem_geometry::Ellipse>),
    ring: &[glam::DVec2],
    appeared: &[[poredem_pores::Body; 2]],
    vanished: &[[poredem_pores::Body; 2]],
) -> poredem_pores::PoreError {
    network
        .update_filling(fill, ring, appeared, vanished)
        .unwrap_err()
}

#[test]
fn an_update_filling_the_networks_own_poses_equals_an_update_from_a_slice_and_refuses_bad_input() {
    for (kind, seed) in [(0u8, 21u64), (2, 22)] {
        let mut packing = generate(&spec(kind, 100, 0.1, seed));
        let mut given = build(&packing);
        let mut filled = build(&packing);
        let mut motion = common::QuasiStatic::new(seed);
        let mut steps = 0;
        for step in 0..150 {
            let Some(next) = motion.next(&packing) else {
                continue;
            };
            let (appeared, vanished) = common::contact_changes(&packing.contacts, &next.contacts);
            if step % 10 == 3 {
                // A bad ring is refused before `fill` runs, with nothing changed.
                let short_ring = &next.ring[..next.ring.len() - 1];
                let err = refused(
                    &mut filled,
                    |_| panic!("fill runs only after the ring and contacts are checked"),
                    short_ring,
                    &appeared,
                    &vanished,
                );
                assert!(
                    matches!(
                        err,
                        poredem_pores::PoreError::SizeChanged {
                            what: "ring vertices",
                            ..
                        }
                    ),
                    "{err}"
                );
                common::assert_same_network(&filled, &given, 1.0, 0.0);
                // A NaN pose from `fill` is refused by name; the old poses are gone, so
                // the network then asks to be rebuilt.
                let mut spoiled = filled.clone();
                let nan_pose = |buffer: &mut Vec<poredem_geometry::Ellipse>| {
                    buffer.extend_from_slice(&next.particles);
                    let p = buffer[7];
                    buffer[7] = p.with_pose(glam::DVec2::new(f64::NAN, 0.0), p.angle());
                };
                let err = refused(&mut spoiled, nan_pose, &next.ring, &appeared, &vanished);
                assert!(
                    matches!(
                        err,
                        poredem_pores::PoreError::InvalidParticle { particle: 7, .. }
                    ),
                    "{err}"
                );
                let good = |buffer: &mut Vec<poredem_geometry::Ellipse>| {
                    buffer.extend_from_slice(&next.particles)
                };
                let err = refused(&mut spoiled, good, &next.ring, &appeared, &vanished);
                assert!(
                    matches!(err, poredem_pores::PoreError::NeedsRebuild),
                    "{err}"
                );
            }
            let a = given
                .update(&next.particles, &next.ring, &appeared, &vanished)
                .unwrap();
            let b = filled
                .update_filling(
                    |buffer| buffer.extend_from_slice(&next.particles),
                    &next.ring,
                    &appeared,
                    &vanished,
                )
                .unwrap();
            assert_eq!(a, b, "step {step}");
            assert_eq!(filled.particles(), &next.particles[..], "step {step}");
            common::assert_same_network(&filled, &given, 1.0, 0.0);
            assert_eq!(
                transition_key(filled.transition()),
                transition_key(given.transition()),
                "step {step}"
            );
            packing = next;
            steps += 1;
        }
        assert!(steps > 100, "{steps} steps");
    }
}
