//! Bad input gets a typed error naming the bodies or values involved — never a panic and
//! never an endless face walk — and an update that fails validation leaves the network as
//! it was.

mod common;

use glam::DVec2;
use poredem_geometry::Ellipse;
use poredem_pores::{Body, PoreError, PoreNetwork, RingDefect};
use proptest::prelude::*;

fn square_ring(half: f64) -> Vec<DVec2> {
    vec![
        DVec2::new(-half, -half),
        DVec2::new(half, -half),
        DVec2::new(half, half),
        DVec2::new(-half, half),
    ]
}

fn triangle_of_discs() -> (Vec<Ellipse>, Vec<[Body; 2]>) {
    let r = 0.51;
    let particles = vec![
        Ellipse::disc(DVec2::new(0.0, 0.0), r).unwrap(),
        Ellipse::disc(DVec2::new(1.0, 0.0), r).unwrap(),
        Ellipse::disc(DVec2::new(0.5, 0.75_f64.sqrt()), r).unwrap(),
    ];
    let p = Body::particle;
    (particles, vec![[p(0), p(1)], [p(1), p(2)], [p(2), p(0)]])
}

#[test]
fn a_contact_between_bodies_that_do_not_overlap_names_both() {
    let (mut particles, contacts) = triangle_of_discs();
    particles[2] = particles[2].with_pose(DVec2::new(0.5, 3.0), 0.0);
    let err = PoreNetwork::build(&particles, &square_ring(5.0), &contacts).unwrap_err();
    assert!(
        matches!(
            err,
            PoreError::NoOverlap {
                a: Body::Particle(0 | 1),
                b: Body::Particle(2)
            }
        ),
        "{err}"
    );
    assert!(err.to_string().contains("particle 2"));
    // A particle–segment contact far from the wall likewise.
    let (particles, mut contacts) = triangle_of_discs();
    contacts.push([Body::particle(0), Body::segment(2)]);
    let err = PoreNetwork::build(&particles, &square_ring(5.0), &contacts).unwrap_err();
    assert_eq!(
        err,
        PoreError::NoOverlap {
            a: Body::Particle(0),
            b: Body::Segment(2)
        }
    );
}

#[test]
fn nan_positions_and_bad_axes_are_rejected_with_the_particle_and_field() {
    let (particles, contacts) = triangle_of_discs();
    let ring = square_ring(5.0);
    let mut net = PoreNetwork::build(&particles, &ring, &contacts).unwrap();
    let mut moved = particles.clone();
    // A pose update does not validate: a NaN position reaches the network.
    moved[2] = moved[2].with_pose(DVec2::new(f64::NAN, 0.0), 0.0);
    let err = net.update(&moved, &ring, &[], &[]).unwrap_err();
    assert!(
        matches!(
            err,
            PoreError::InvalidParticle {
                particle: 2,
                field: "centre.x",
                ..
            }
        ),
        "{err}"
    );
    // Validation errors leave the network usable and unchanged, and no update timed.
    assert_eq!(net.n_pores(), 2);
    assert_eq!(
        net.last_update_times(),
        poredem_pores::UpdateTimes::default()
    );
    net.update(&particles, &ring, &[], &[]).unwrap();
    let times = net.last_update_times();
    assert!(times.total > std::time::Duration::ZERO && times.geometry <= times.total);
    // A segment is not a particle.
    let mut bad = particles.clone();
    bad[0] = Ellipse::segment(DVec2::ZERO, DVec2::X).unwrap();
    let err = PoreNetwork::build(&bad, &ring, &contacts).unwrap_err();
    assert!(
        matches!(
            err,
            PoreError::InvalidParticle {
                particle: 0,
                field: "b",
                ..
            }
        ),
        "{err}"
    );
}

#[test]
fn broken_rings_are_rejected_with_the_defect_and_segment() {
    let (particles, contacts) = triangle_of_discs();
    let check = |ring: Vec<DVec2>, defect: RingDefect| {
        let err = PoreNetwork::build(&particles, &ring, &contacts).unwrap_err();
        assert!(
            matches!(err, PoreError::InvalidRing { defect: d, .. } if d == defect),
            "{err}"
        );
    };
    check(square_ring(5.0)[..2].to_vec(), RingDefect::TooFewVertices);
    let mut repeated = square_ring(5.0);
    repeated.insert(2, repeated[1]);
    check(repeated, RingDefect::ZeroLengthSegment);
    let mut clockwise = square_ring(5.0);
    clockwise.reverse();
    check(clockwise, RingDefect::NotCounterClockwise);
    let bow_tie = vec![
        DVec2::new(-5.0, -5.0),
        DVec2::new(5.0, -5.0),
        DVec2::new(-5.0, 5.0),
        DVec2::new(5.0, 5.0),
        DVec2::new(0.0, 8.0),
        DVec2::new(-9.0, 0.0),
    ];
    check(bow_tie, RingDefect::SelfIntersecting);
    let mut nan = square_ring(5.0);
    nan[3].y = f64::NAN;
    check(nan, RingDefect::NonFiniteVertex);
}

#[test]
fn malformed_contact_lists_are_rejected_with_the_bodies() {
    let (particles, contacts) = triangle_of_discs();
    let ring = square_ring(5.0);
    let with = |extra: [Body; 2]| {
        let mut list = contacts.clone();
        list.push(extra);
        PoreNetwork::build(&particles, &ring, &list).unwrap_err()
    };
    assert!(matches!(
        with([Body::particle(0), Body::particle(7)]),
        PoreError::UnknownBody {
            body: Body::Particle(7),
            n_particles: 3,
            n_segments: 4
        }
    ));
    assert!(matches!(
        with([Body::particle(1), Body::particle(1)]),
        PoreError::SelfContact {
            body: Body::Particle(1)
        }
    ));
    assert!(matches!(
        with([Body::segment(0), Body::segment(1)]),
        PoreError::SegmentPair { .. }
    ));
    assert!(matches!(
        with([Body::particle(1), Body::particle(0)]),
        PoreError::DuplicateContact {
            a: Body::Particle(0),
            b: Body::Particle(1)
        }
    ));
    // In an update: a vanished contact that is not there, an appeared one that is.
    let mut net = PoreNetwork::build(&particles, &ring, &contacts).unwrap();
    let err = net
        .update(
            &particles,
            &ring,
            &[],
            &[[Body::particle(0), Body::segment(1)]],
        )
        .unwrap_err();
    assert!(matches!(err, PoreError::UnknownContact { .. }), "{err}");
    let err = net
        .update(
            &particles,
            &ring,
            &[[Body::particle(2), Body::particle(1)]],
            &[],
        )
        .unwrap_err();
    assert!(matches!(err, PoreError::DuplicateContact { .. }), "{err}");
    let err = net.update(&particles[..2], &ring, &[], &[]).unwrap_err();
    assert!(matches!(
        err,
        PoreError::SizeChanged {
            what: "particles",
            expected: 3,
            found: 2
        }
    ));
    // Still the same, still usable.
    assert_eq!(net.n_pores(), 2);
    net.update(&particles, &ring, &[], &[]).unwrap();
}

#[test]
fn a_crossing_point_inside_a_third_particle_is_a_triple_overlap_naming_all_three() {
    // Three discs pushed so close that each lens reaches into the third disc.
    let r = 0.6;
    let particles = vec![
        Ellipse::disc(DVec2::new(0.0, 0.0), r).unwrap(),
        Ellipse::disc(DVec2::new(1.0, 0.0), r).unwrap(),
        Ellipse::disc(DVec2::new(0.5, 0.75_f64.sqrt()), r).unwrap(),
    ];
    let p = Body::particle;
    let contacts = [[p(0), p(1)], [p(1), p(2)], [p(2), p(0)]];
    let err = PoreNetwork::build(&particles, &square_ring(5.0), &contacts).unwrap_err();
    match err {
        PoreError::TripleOverlap { a, b, c } => {
            let mut named = [a, b, c];
            named.sort();
            assert_eq!(named, [p(0), p(1), p(2)]);
        }
        other => panic!("expected a triple overlap, got {other}"),
    }
}

#[test]
fn a_particle_covering_a_ring_vertex_without_both_contacts_is_reported() {
    let ring = square_ring(5.0);
    let corner = Ellipse::disc(DVec2::new(4.8, 4.8), 0.5).unwrap();
    // It covers vertex 2 (between segments 1 and 2) but only segment 1 is listed.
    let err =
        PoreNetwork::build(&[corner], &ring, &[[Body::particle(0), Body::segment(1)]]).unwrap_err();
    assert!(
        matches!(
            err,
            PoreError::MissingVertexContact {
                particle: Body::Particle(0),
                segment: Body::Segment(1),
                missing: Body::Segment(2)
            }
        ),
        "{err}"
    );
    // With both contacts: one null face, one pore (the ring's interior around it).
    let net = PoreNetwork::build(
        &[corner],
        &ring,
        &[
            [Body::particle(0), Body::segment(1)],
            [Body::particle(0), Body::segment(2)],
        ],
    )
    .unwrap();
    assert_eq!(net.null_faces().count(), 1);
    assert_eq!(net.n_pores(), 1);
}

#[test]
fn a_floater_outside_the_ring_lies_in_no_pore() {
    let (mut particles, contacts) = triangle_of_discs();
    particles.push(Ellipse::disc(DVec2::new(20.0, 0.0), 0.4).unwrap());
    let err = PoreNetwork::build(&particles, &square_ring(5.0), &contacts).unwrap_err();
    assert_eq!(
        err,
        PoreError::Unlocated {
            body: Body::Particle(3)
        }
    );
}

#[test]
fn a_geometric_failure_part_way_through_an_update_asks_for_a_rebuild() {
    let (particles, contacts) = triangle_of_discs();
    let ring = square_ring(5.0);
    let mut net = PoreNetwork::build(&particles, &ring, &contacts).unwrap();
    let mut apart = particles.clone();
    apart[2] = apart[2].with_pose(DVec2::new(0.5, 3.0), 0.0);
    // The contacts of particle 2 were not reported as vanished: they no longer overlap.
    let err = net.update(&apart, &ring, &[], &[]).unwrap_err();
    assert!(matches!(err, PoreError::NoOverlap { .. }), "{err}");
    assert_eq!(
        net.update(&particles, &ring, &[], &[]).unwrap_err(),
        PoreError::NeedsRebuild
    );
}

#[test]
fn fluid_transfer_rejects_wrong_lengths_and_invalid_contents() {
    let (particles, contacts) = triangle_of_discs();
    let net = PoreNetwork::build(&particles, &square_ring(5.0), &contacts).unwrap();
    let mut out = Vec::new();
    assert!(matches!(
        net.transfer_fluid(&[1.0], &mut out),
        Err(PoreError::LengthMismatch {
            expected: 2,
            found: 1,
            ..
        })
    ));
    assert!(matches!(
        net.transfer_fluid(&[1.0, f64::NAN], &mut out),
        Err(PoreError::InvalidValue { index: 1, .. })
    ));
    net.transfer_fluid(&[1.0, 2.0], &mut out).unwrap();
    assert_eq!(out, [1.0, 2.0]);
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 64, failure_persistence: None, ..ProptestConfig::default() })]

    /// Random contact lists over random (possibly overlapping, possibly non-finite)
    /// particles: the build returns a network or a typed error — never a panic, never an
    /// endless walk — and a network it returns satisfies Euler's formula.
    #[test]
    fn arbitrary_input_gives_a_network_or_a_typed_error_never_a_panic(
        positions in prop::collection::vec((-3.0f64..3.0, -3.0f64..3.0, 0.2f64..1.5), 1..12),
        pairs in prop::collection::vec((0u32..16, 0u32..16), 0..30),
        poison in prop::option::of(0usize..12),
    ) {
        let mut particles: Vec<Ellipse> = positions
            .iter()
            .map(|&(x, y, r)| Ellipse::disc(DVec2::new(x, y), r).unwrap())
            .collect();
        if let Some(k) = poison && k < particles.len() {
            particles[k] = particles[k].with_pose(DVec2::new(f64::NAN, 0.0), 0.0);
        }
        let ring = square_ring(4.0);
        let n = particles.len() as u32;
        let contacts: Vec<[Body; 2]> = pairs
            .iter()
            .map(|&(a, b)| {
                let body = |x: u32| if x < n { Body::Particle(x) } else { Body::Segment(x % 6) };
                [body(a), body(b)]
            })
            .collect();
        if let Ok(net) = PoreNetwork::build(&particles, &ring, &contacts) {
            prop_assert!(net.euler_counts().holds());
        }
        // The complete contact list of the same particles also never panics.
        if poison.is_none() {
            let complete = common::find_contacts(&particles, &ring);
            if let Ok(net) = PoreNetwork::build(&particles, &ring, &complete) {
                prop_assert!(net.euler_counts().holds());
            }
        }
    }
}

/// The triangle of discs, a big floater in one corner of the ring and a floating pair of
/// discs in another; `small` is one more floater.
fn nested_scene(small: Ellipse) -> Vec<Ellipse> {
    let (mut particles, _) = triangle_of_discs();
    particles.push(Ellipse::disc(DVec2::new(-3.0, -3.0), 1.0).unwrap());
    particles.push(Ellipse::disc(DVec2::new(2.5, -3.0), 0.5).unwrap());
    particles.push(Ellipse::disc(DVec2::new(3.3, -3.0), 0.5).unwrap());
    particles.push(small);
    particles
}

/// `build` on the scene fails with particle `body` unlocated (nested in another member).
fn assert_build_refuses_unlocated(particles: &[Ellipse], ring: &[DVec2], body: u32) {
    let contacts = common::find_contacts(particles, ring);
    let err = PoreNetwork::build(particles, ring, &contacts).unwrap_err();
    assert_eq!(
        err,
        PoreError::Unlocated {
            body: Body::Particle(body)
        }
    );
}

#[test]
fn a_floater_inside_another_floater_is_refused_not_subtracted_twice() {
    let ring = square_ring(5.0);
    // Inside the big floater (centre 0.54 from its centre, radius 0.3 < 1 − 0.54).
    let particles = nested_scene(Ellipse::disc(DVec2::new(-3.5, -3.2), 0.3).unwrap());
    assert_build_refuses_unlocated(&particles, &ring, 6);
    // Beside it instead, the single pore around the triangle holds every floater and its
    // area is the ring's less each body once.
    let apart = nested_scene(Ellipse::disc(DVec2::new(-1.0, 3.0), 0.3).unwrap());
    let contacts = common::find_contacts(&apart, &ring);
    let net = PoreNetwork::build(&apart, &ring, &contacts).unwrap();
    assert_eq!(net.floaters().count(), 2);
    assert!(net.pore_areas().iter().all(|&a| a > 0.0));
}

#[test]
fn a_floater_inside_a_particle_of_a_floating_cluster_is_refused() {
    let ring = square_ring(5.0);
    let particles = nested_scene(Ellipse::disc(DVec2::new(2.4, -3.1), 0.15).unwrap());
    assert_build_refuses_unlocated(&particles, &ring, 6);
}

#[test]
fn an_update_that_moves_a_floater_inside_another_is_refused() {
    let ring = square_ring(5.0);
    let particles = nested_scene(Ellipse::disc(DVec2::new(-1.0, 3.0), 0.3).unwrap());
    let contacts = common::find_contacts(&particles, &ring);
    let mut net = PoreNetwork::build(&particles, &ring, &contacts).unwrap();
    let mut moved = particles.clone();
    moved[6] = moved[6].with_pose(DVec2::new(-3.5, -3.2), 0.0);
    assert_eq!(common::find_contacts(&moved, &ring), contacts);
    let err = net.update(&moved, &ring, &[], &[]).unwrap_err();
    assert_eq!(
        err,
        PoreError::Unlocated {
            body: Body::Particle(6)
        }
    );
}
