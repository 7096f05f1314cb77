//! Physics of the network's outputs: exposed arcs tile every outline with the lenses,
//! uniform pressure exerts no net force on a pore's walls or on a floater, conduits cross
//! the contacts between different pores, drained-boundary labels, and the fluid of a corner
//! pocket that closes into a null face (or opens from one) is merged, not lost.

mod common;

use std::f64::consts::TAU;

use common::{PackingSpec, generate};
use glam::DVec2;
use poredem_geometry::{Ellipse, crossings, segment_crossings};
use poredem_pores::{Body, DrainedBoundary, GroupKind, PoreNetwork, compensated_sum};

fn loose_packing(kind: u8, seed: u64) -> common::Packing {
    let mut spec = PackingSpec::discs(120, seed);
    spec.remove_fraction = 0.15;
    if kind > 0 {
        spec.max_aspect = 3.0;
        spec.ellipse_fraction = if kind == 1 { 1.0 } else { 0.5 };
        spec.solid_fraction = 0.8;
    }
    generate(&spec)
}

#[test]
fn exposed_arcs_and_lens_arcs_tile_every_outline_exactly_once() {
    for (kind, seed) in [(0u8, 11u64), (1, 12), (2, 13)] {
        let packing = loose_packing(kind, seed);
        let net = PoreNetwork::build(&packing.particles, &packing.ring, &packing.contacts).unwrap();
        let n = packing.particles.len();
        let n_s = packing.ring.len();
        let mut particle_cover = vec![0.0; n];
        let mut segment_cover = vec![0.0; n_s];
        let ring_ends = |k: usize| (packing.ring[k], packing.ring[(k + 1) % n_s]);
        for arc in net.exposed_arcs() {
            match arc.body {
                Body::Particle(i) => {
                    let p = &packing.particles[i as usize];
                    particle_cover[i as usize] += if arc.whole_outline {
                        TAU
                    } else {
                        (p.anomaly_of(arc.end) - p.anomaly_of(arc.start)).rem_euclid(TAU)
                    };
                }
                Body::Segment(k) => {
                    let (p0, p1) = ring_ends(k as usize);
                    // Counter-clockwise along the inner side runs from p1 towards p0.
                    segment_cover[k as usize] +=
                        (arc.start - arc.end).dot(p1 - p0) / p0.distance(p1);
                }
            }
        }
        for c in &packing.contacts {
            match *c {
                [Body::Particle(a), Body::Particle(b)] => {
                    let (u, v) = (
                        &packing.particles[a as usize],
                        &packing.particles[b as usize],
                    );
                    let x = crossings(u, v).unwrap();
                    // u's arc inside v runs counter-clockwise from X(v→u) to X(u→v).
                    particle_cover[a as usize] +=
                        (u.anomaly_of(x.a_to_b) - u.anomaly_of(x.b_to_a)).rem_euclid(TAU);
                    particle_cover[b as usize] +=
                        (v.anomaly_of(x.b_to_a) - v.anomaly_of(x.a_to_b)).rem_euclid(TAU);
                }
                [Body::Particle(a), Body::Segment(k)] => {
                    let u = &packing.particles[a as usize];
                    let (p0, p1) = ring_ends(k as usize);
                    let x = segment_crossings(p0, p1, u).unwrap();
                    particle_cover[a as usize] += (u.anomaly_of(x.body_to_segment)
                        - u.anomaly_of(x.segment_to_body))
                    .rem_euclid(TAU);
                    segment_cover[k as usize] += x.position_high - x.position_low;
                }
                _ => unreachable!(),
            }
        }
        for (i, cover) in particle_cover.iter().enumerate() {
            assert!(
                (cover - TAU).abs() < 1e-11,
                "particle {i}: outline covered {cover}"
            );
        }
        for (k, cover) in segment_cover.iter().enumerate() {
            let (p0, p1) = ring_ends(k);
            let length = p0.distance(p1);
            assert!(
                (cover - length).abs() < 1e-11 * length,
                "segment {k}: {cover} of {length}"
            );
        }
    }
}

/// Sort key of an arc that compares every field exactly.
fn arc_key(arc: &poredem_pores::ExposedArc) -> (Body, u32, [u64; 4], bool) {
    (
        arc.body,
        arc.pore,
        [
            arc.start.x.to_bits(),
            arc.start.y.to_bits(),
            arc.end.x.to_bits(),
            arc.end.y.to_bits(),
        ],
        arc.whole_outline,
    )
}

/// Checks that `net.exposed_arcs_in_outline_order()` lists exactly the arcs of
/// `net.exposed_arcs()`, grouped by body (particles in index order, then segments), each
/// particle's counter-clockwise: the anomalies of its arcs' starts advance by exactly one
/// turn around the outline, and each arc ends before the next one starts.
fn assert_outline_order(net: &PoreNetwork, particles: &[Ellipse], what: &str) {
    let ordered: Vec<_> = net.exposed_arcs_in_outline_order().collect();
    let mut a: Vec<_> = ordered.iter().map(arc_key).collect();
    let mut b: Vec<_> = net.exposed_arcs().map(|arc| arc_key(&arc)).collect();
    a.sort_unstable();
    b.sort_unstable();
    assert_eq!(a, b, "{what}: not the same arcs");
    let rank = |body: Body| match body {
        Body::Particle(i) => i as u64,
        Body::Segment(k) => (1 << 32) + k as u64,
    };
    assert!(
        ordered
            .windows(2)
            .all(|w| rank(w[0].body) <= rank(w[1].body)),
        "{what}: not grouped by body in ascending order"
    );
    let mut runs = 0;
    for run in ordered.chunk_by(|x, y| x.body == y.body) {
        let Body::Particle(i) = run[0].body else {
            continue;
        };
        let p = &particles[i as usize];
        let m = run.len();
        if m < 2 {
            continue;
        }
        runs += 1;
        let mut turn = 0.0;
        for k in 0..m {
            let (this, next) = (&run[k], &run[(k + 1) % m]);
            let step = (p.anomaly_of(next.start) - p.anomaly_of(this.start)).rem_euclid(TAU);
            let own = (p.anomaly_of(this.end) - p.anomaly_of(this.start)).rem_euclid(TAU);
            assert!(
                own <= step + 1e-12,
                "{what}: particle {i}: arc {k} ends past the next arc's start"
            );
            turn += step;
        }
        assert!(
            (turn - TAU).abs() < 1e-9,
            "{what}: particle {i}: the arcs' starts go round {turn} rad"
        );
    }
    assert!(runs > 0, "{what}: no particle with two arcs");
}

#[test]
fn outline_order_lists_every_exposed_arc_once_grouped_by_body_and_counter_clockwise() {
    for (kind, seed) in [(0u8, 41u64), (1, 42), (2, 43)] {
        let mut packing = loose_packing(kind, seed);
        let mut net =
            PoreNetwork::build(&packing.particles, &packing.ring, &packing.contacts).unwrap();
        assert_outline_order(&net, &packing.particles, &format!("kind {kind}, built"));
        let mut motion = common::QuasiStatic::new(seed);
        let mut changed = 0;
        for step in 0..150 {
            let Some(next) = motion.next(&packing) else {
                continue;
            };
            let (appeared, vanished) = common::contact_changes(&packing.contacts, &next.contacts);
            changed += appeared.len() + vanished.len();
            net.update(&next.particles, &next.ring, &appeared, &vanished)
                .unwrap();
            packing = next;
            assert_outline_order(
                &net,
                &packing.particles,
                &format!("kind {kind}, step {step}"),
            );
        }
        assert!(changed > 0, "kind {kind}: no contact changed");
    }
}

#[test]
fn uniform_pressure_in_a_pore_exerts_no_net_force_on_its_walls_and_none_on_a_floater() {
    let packing = loose_packing(2, 21);
    let net = PoreNetwork::build(&packing.particles, &packing.ring, &packing.contacts).unwrap();
    assert!(
        net.floaters().count() > 0,
        "the packing should have floaters"
    );
    let mut force = vec![DVec2::ZERO; net.n_pores()];
    let mut scale = vec![0.0_f64; net.n_pores()];
    for arc in net.exposed_arcs() {
        // F = u·t·R90(end − start) with u·t = 1.
        let f = (arc.end - arc.start).perp();
        force[arc.pore as usize] += f;
        scale[arc.pore as usize] += f.length();
        if arc.whole_outline {
            assert_eq!(f, DVec2::ZERO);
        }
    }
    for (j, f) in force.iter().enumerate() {
        assert!(
            f.length() <= 1e-13 * scale[j].max(1.0),
            "pore {j}: net force {f}"
        );
    }
}

#[test]
fn conduits_cross_every_particle_contact_between_two_different_pores() {
    // Three discs in mutual contact: one triangular pore inside, one pore around it.
    let r = 0.51;
    let particles = [
        Ellipse::disc(DVec2::new(0.0, 0.0), r).unwrap(),
        Ellipse::disc(DVec2::new(1.0, 0.0), r).unwrap(),
        Ellipse::disc(DVec2::new(0.5, 0.75_f64.sqrt()), r).unwrap(),
    ];
    let ring = [
        DVec2::new(-2.0, -2.0),
        DVec2::new(3.0, -2.0),
        DVec2::new(3.0, 3.0),
        DVec2::new(-2.0, 3.0),
    ];
    let p = Body::particle;
    let net = PoreNetwork::build(
        &particles,
        &ring,
        &[[p(0), p(1)], [p(1), p(2)], [p(2), p(0)]],
    )
    .unwrap();
    let conduits: Vec<_> = net.conduits().collect();
    assert_eq!(conduits.len(), 3);
    let (a, b) = (net.pore_centroids()[0], net.pore_centroids()[1]);
    for c in &conduits {
        assert_ne!(c.pores[0], c.pores[1]);
        assert!((c.length - a.distance(b)).abs() < 1e-15);
    }
    // The inner pore's centroid is the triangle's centre by symmetry.
    let inner = net.pore_areas().iter().position(|&x| x < 1.0).unwrap();
    let centre = DVec2::new(0.5, 0.75_f64.sqrt() / 3.0);
    assert!(net.pore_centroids()[inner].distance(centre) < 1e-12);

    // On a random packing: exactly the particle–particle contacts with different pores on
    // their two sides carry a conduit.
    let packing = loose_packing(0, 31);
    let net = PoreNetwork::build(&packing.particles, &packing.ring, &packing.contacts).unwrap();
    let conduits: Vec<_> = net.conduits().collect();
    for c in &conduits {
        assert!(!c.contact[0].is_segment() && !c.contact[1].is_segment());
        assert!((c.pores[0] as usize) < net.n_pores() && (c.pores[1] as usize) < net.n_pores());
        let (x, y) = (
            net.pore_centroids()[c.pores[0] as usize],
            net.pore_centroids()[c.pores[1] as usize],
        );
        assert!((c.length - x.distance(y)).abs() < 1e-14);
    }
    let particle_contacts = packing
        .contacts
        .iter()
        .filter(|c| !c[0].is_segment() && !c[1].is_segment())
        .count();
    // Dangling and cluster-tree contacts have one pore on both sides: no conduit.
    let bridges: usize = net
        .pores()
        .map(|pore| {
            let walk: Vec<_> = pore.boundary().boundary().collect();
            walk.iter()
                .filter(|h| {
                    !h.from.is_segment()
                        && !h.to.is_segment()
                        && walk.iter().any(|g| g.from == h.to && g.to == h.from)
                })
                .count()
                / 2
        })
        .sum();
    assert!(conduits.len() + bridges <= particle_contacts);
    assert!(conduits.len() > particle_contacts / 2);
}

#[test]
fn drained_labels_mark_pores_against_chosen_segments_or_inside_a_band() {
    let packing = loose_packing(0, 41);
    let net = PoreNetwork::build(&packing.particles, &packing.ring, &packing.contacts).unwrap();
    let n_s = packing.ring.len() as u32;
    let top: Vec<u32> = (0..n_s / 2).collect();
    let drained = net.drained_pores(&[DrainedBoundary::Segments(top.clone())]);
    for (j, &flag) in drained.iter().enumerate() {
        let touches = net
            .pore(j)
            .boundary()
            .boundary()
            .any(|h| matches!(h.from, Body::Segment(k) if top.contains(&k)));
        assert_eq!(flag, touches, "pore {j}");
    }
    assert!(drained.iter().any(|&d| d));
    let band = net.drained_pores(&[DrainedBoundary::Band {
        direction: DVec2::Y,
        min: 2.0,
        max: f64::INFINITY,
    }]);
    for (j, &flag) in band.iter().enumerate() {
        assert_eq!(flag, net.pore_centroids()[j].y >= 2.0);
    }
}

/// A disc in the corner of a square ring touching both walls: a pocket pore between it
/// and the corner, which closes into a null face when the disc comes to cover the corner.
fn corner_case(centre: DVec2) -> (Vec<Ellipse>, Vec<DVec2>, Vec<[Body; 2]>) {
    let ring = vec![
        DVec2::new(-5.0, -5.0),
        DVec2::new(5.0, -5.0),
        DVec2::new(5.0, 5.0),
        DVec2::new(-5.0, 5.0),
    ];
    let particles = vec![
        Ellipse::disc(centre, 0.5).unwrap(),
        Ellipse::disc(DVec2::new(0.0, 0.0), 0.5).unwrap(),
    ];
    let contacts = vec![
        [Body::particle(0), Body::segment(1)],
        [Body::particle(0), Body::segment(2)],
    ];
    (particles, ring, contacts)
}

#[test]
fn fluid_of_a_corner_pocket_closing_into_a_null_face_is_merged_not_lost() {
    let (open, ring, contacts) = corner_case(DVec2::new(4.6, 4.6));
    let (closed, _, _) = corner_case(DVec2::new(4.7, 4.7));
    let mut net = PoreNetwork::build(&open, &ring, &contacts).unwrap();
    assert_eq!((net.n_pores(), net.null_faces().count()), (2, 0));
    let w: Vec<f64> = net.pore_areas().iter().map(|a| a * 1.05).collect();
    let total = compensated_sum(&w);
    // Same contacts, the disc now covers the vertex: the pocket is a null face.
    let churn = net.update(&closed, &ring, &[], &[]).unwrap();
    assert_eq!((net.n_pores(), net.null_faces().count()), (1, 1));
    assert_eq!(churn.closed_merged_away, 1);
    assert_eq!(churn.merged, 1);
    let group = net.transition().groups().next().unwrap();
    assert_eq!(
        (group.old.len(), group.new.len(), group.kind),
        (2, 1, GroupKind::Merged)
    );
    let mut new_w = Vec::new();
    net.transfer_fluid(&w, &mut new_w).unwrap();
    assert!((compensated_sum(&new_w) - total).abs() <= 1e-15 * total);
    common::assert_same_network(
        &net,
        &PoreNetwork::build(&closed, &ring, &contacts).unwrap(),
        1.0,
        1e-12,
    );
    // And back: the pocket opens from the null face, its fluid comes from the neighbour.
    let churn = net.update(&open, &ring, &[], &[]).unwrap();
    assert_eq!(churn.opened_merged_away, 1);
    assert_eq!(churn.split, 1);
    let mut back = Vec::new();
    net.transfer_fluid(&new_w, &mut back).unwrap();
    assert!((compensated_sum(&back) - total).abs() <= 1e-15 * total);
    // The opened pocket and the big pore share one pressure: w proportional to area.
    let ratio: Vec<f64> = back
        .iter()
        .zip(net.pore_areas())
        .map(|(w, a)| w / a)
        .collect();
    assert!((ratio[0] - ratio[1]).abs() < 1e-12 * ratio[0]);
}

/// At the position where the disc's outline passes through the corner, the pocket's area
/// is zero and its computed value only rounding: the pocket is then a null face, never a
/// pore of zero or negative area, and updates across that position keep the fluid.
#[test]
fn a_corner_pocket_at_the_closing_position_is_a_null_face_not_a_pore_of_rounding_area() {
    let critical = 5.0 - 0.5 * std::f64::consts::FRAC_1_SQRT_2;
    let positions: Vec<f64> = (-40..=40)
        .map(|k| critical + k as f64 * 2.0 * f64::EPSILON)
        .collect();
    let (first, ring, contacts) = corner_case(DVec2::splat(positions[0]));
    let mut net = PoreNetwork::build(&first, &ring, &contacts).unwrap();
    let mut w: Vec<f64> = net.pore_areas().iter().map(|a| a * 1.05).collect();
    let total = compensated_sum(&w);
    let mut closed_seen = false;
    for &c in &positions {
        let (particles, _, _) = corner_case(DVec2::splat(c));
        let built = PoreNetwork::build(&particles, &ring, &contacts).unwrap();
        for net in [&built, &net] {
            assert!(
                net.pore_areas().iter().all(|&a| a > 0.0),
                "c = {c}: {:?}",
                net.pore_areas()
            );
        }
        net.update(&particles, &ring, &[], &[]).unwrap();
        assert!(net.pore_areas().iter().all(|&a| a > 0.0), "c = {c}");
        let mut next = Vec::new();
        net.transfer_fluid(&w, &mut next).unwrap();
        assert!((compensated_sum(&next) - total).abs() <= 1e-15 * total);
        w = next;
        closed_seen |= net.null_faces().count() == 1;
    }
    assert!(closed_seen);
}
