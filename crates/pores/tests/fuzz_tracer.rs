//! Fuzzing of the face tracer ([`PoreNetwork::build`] and [`PoreNetwork::update`]) with
//! arbitrary and damaged input: random contact lists (random pairs, duplicates,
//! self-pairs, segment pairs, out-of-range indices, pairs that do not overlap), particles
//! with NaN/infinite/huge positions and zero, negative or non-finite semi-axes (built with
//! `Ellipse::from_parts_unchecked`, as a DEM's arrays would), degenerate rings, and
//! single mutations of valid packings from the shared generator.
//!
//! What it proves: every input gives a network or a typed [`PoreError`] — never a panic,
//! never an endless walk (each case finishes; the tracer bounds its walks) — and on valid
//! random packings the area identity holds to 1e-9 whatever the order and orientation of
//! the contact list. An update refused for bad input leaves the network usable. A network
//! built from arbitrary overlaps satisfies Euler's formula with non-negative pore areas,
//! or the build is refused; overlaps of ellipses deeper than the limit are always refused.
//!
//! Case counts are sized so the file runs in a few seconds in release mode;
//! `POREDEM_FUZZ_CASES=<n>` runs `n` cases per property instead.

mod common;

use std::sync::OnceLock;

use common::{Packing, PackingSpec, generate};
use glam::DVec2;
use poredem_geometry::Ellipse;
use poredem_pores::{Body, PoreError, PoreNetwork};
use proptest::prelude::*;
use proptest::test_runner::TestCaseError;

/// Cases per property: `POREDEM_FUZZ_CASES` if set, else `default`.
fn cases(default: u32) -> u32 {
    std::env::var("POREDEM_FUZZ_CASES")
        .ok()
        .and_then(|s| s.parse().ok())
        .unwrap_or(default)
}

fn config(default: u32) -> ProptestConfig {
    ProptestConfig {
        cases: cases(default),
        failure_persistence: None,
        ..ProptestConfig::default()
    }
}

/// A float that is usually ordinary, sometimes extreme or non-finite.
fn wild(ordinary: std::ops::Range<f64>) -> impl Strategy<Value = f64> {
    prop_oneof![
        12 => ordinary,
        1 => Just(f64::NAN),
        1 => Just(f64::INFINITY),
        1 => Just(f64::NEG_INFINITY),
        1 => Just(0.0),
        1 => Just(-0.5),
        1 => Just(1e300),
        1 => Just(1e-300),
        1 => any::<f64>(),
    ]
}

/// Particles (discs and ellipses) with possibly invalid poses and semi-axes.
fn particles() -> impl Strategy<Value = Vec<Ellipse>> {
    prop::collection::vec(
        (
            wild(-3.0..3.0),
            wild(-3.0..3.0),
            wild(-4.0..4.0),
            wild(0.1..1.5),
            prop_oneof![Just(None), wild(0.1..1.5).prop_map(Some)],
        ),
        0..14,
    )
    .prop_map(|v| {
        v.into_iter()
            .map(|(x, y, angle, a, b)| {
                Ellipse::from_parts_unchecked(DVec2::new(x, y), angle, a, b.unwrap_or(a))
            })
            .collect()
    })
}

/// Rings: a square, or random vertices (often clockwise, self-intersecting, repeated or
/// non-finite).
fn ring() -> impl Strategy<Value = Vec<DVec2>> {
    prop_oneof![
        3 => Just(vec![
            DVec2::new(-4.0, -4.0),
            DVec2::new(4.0, -4.0),
            DVec2::new(4.0, 4.0),
            DVec2::new(-4.0, 4.0),
        ]),
        2 => prop::collection::vec((wild(-5.0..5.0), wild(-5.0..5.0)), 0..8)
            .prop_map(|v| v.into_iter().map(|(x, y)| DVec2::new(x, y)).collect()),
        1 => (3usize..6).prop_map(|n| vec![DVec2::new(1.0, 2.0); n]),
        1 => (3usize..6).prop_map(|n| (0..n).map(|k| DVec2::new(k as f64, k as f64)).collect()),
    ]
}

/// Contacts naming bodies in and out of range, in any orientation.
fn contacts() -> impl Strategy<Value = Vec<[Body; 2]>> {
    let body = prop_oneof![
        4 => (0u32..16).prop_map(Body::Particle),
        2 => (0u32..10).prop_map(Body::Segment),
        1 => any::<u32>().prop_map(Body::Particle),
        1 => any::<u32>().prop_map(Body::Segment),
    ];
    prop::collection::vec([body.clone(), body], 0..30)
}

/// A built network's invariants: Euler's formula, finite non-negative pore areas.
fn check_network(net: &PoreNetwork) -> Result<(), TestCaseError> {
    let counts = net.euler_counts();
    prop_assert!(counts.holds(), "{counts:?}");
    prop_assert!(
        net.pore_areas().iter().all(|a| a.is_finite() && *a >= 0.0),
        "{:?}",
        net.pore_areas()
    );
    prop_assert!(net.pore_centroids().iter().all(|c| c.is_finite()));
    Ok(())
}

/// A typed error names something that exists in the input (or a bad value).
fn check_error(e: &PoreError, n_particles: usize, n_segments: usize) -> Result<(), TestCaseError> {
    let exists = |b: &Body| match *b {
        Body::Particle(i) => (i as usize) < n_particles,
        Body::Segment(k) => (k as usize) < n_segments,
    };
    match e {
        PoreError::InvalidParticle { particle, .. } => {
            prop_assert!((*particle as usize) < n_particles, "{e}")
        }
        PoreError::UnknownBody { body, .. } => prop_assert!(!exists(body), "{e}"),
        PoreError::SelfContact { body } => prop_assert!(exists(body), "{e}"),
        PoreError::SegmentPair { a, b }
        | PoreError::DuplicateContact { a, b }
        | PoreError::UnknownContact { a, b }
        | PoreError::NoOverlap { a, b } => prop_assert!(exists(a) && exists(b), "{e}"),
        PoreError::TripleOverlap { a, b, c } => {
            prop_assert!(exists(a) && exists(b) && exists(c), "{e}")
        }
        PoreError::MissingVertexContact {
            particle,
            segment,
            missing,
        } => prop_assert!(
            exists(particle) && exists(segment) && exists(missing),
            "{e}"
        ),
        PoreError::Unlocated { body } => prop_assert!(exists(body), "{e}"),
        PoreError::OverlapTooDeep {
            a,
            b,
            overlap,
            limit,
        } => {
            prop_assert!(exists(a) && exists(b), "{e}");
            prop_assert!(*limit > 0.0 && overlap > limit, "{e}");
        }
        _ => {}
    }
    prop_assert!(!e.to_string().is_empty());
    Ok(())
}

/// A few valid packings from the shared generator (discs, ellipses, mixes, loose ones
/// with floaters), made once.
fn packings() -> &'static [Packing] {
    static PACKINGS: OnceLock<Vec<Packing>> = OnceLock::new();
    PACKINGS.get_or_init(|| {
        (0..6u64)
            .map(|seed| {
                let mut spec = PackingSpec::discs(40 + 10 * seed as usize, seed);
                if seed % 3 == 1 {
                    spec.max_aspect = 3.0;
                    spec.ellipse_fraction = 1.0;
                    spec.solid_fraction = 0.8;
                }
                if seed % 2 == 1 {
                    spec.remove_fraction = 0.15;
                }
                generate(&spec)
            })
            .collect()
    })
}

/// One damage done to a valid packing.
#[derive(Clone, Debug)]
enum Damage {
    DropContact(usize),
    DuplicateContact(usize),
    SelfContact(usize),
    PairOutOfRange(u32),
    /// A contact between two particles that do not overlap (or do: then it is missing).
    ExtraPair(usize, usize),
    /// Particle `i` centre set to a value.
    Move(usize, f64, f64),
    /// Particle `i` semi-axes scaled (possibly to zero, negative or non-finite).
    Scale(usize, f64),
    /// Particle `i` moved onto particle `j` (deep or triple overlaps).
    Stack(usize, usize),
    /// Ring vertex `k` moved.
    MoveVertex(usize, f64, f64),
    ReverseRing,
}

fn damage() -> impl Strategy<Value = Damage> {
    let index = 0usize..400;
    prop_oneof![
        (index.clone()).prop_map(Damage::DropContact),
        (index.clone()).prop_map(Damage::DuplicateContact),
        (index.clone()).prop_map(Damage::SelfContact),
        any::<u32>().prop_map(Damage::PairOutOfRange),
        (index.clone(), index.clone()).prop_map(|(i, j)| Damage::ExtraPair(i, j)),
        (index.clone(), wild(-20.0..20.0), wild(-20.0..20.0))
            .prop_map(|(i, x, y)| Damage::Move(i, x, y)),
        (index.clone(), wild(0.5..3.0)).prop_map(|(i, s)| Damage::Scale(i, s)),
        (index.clone(), index.clone()).prop_map(|(i, j)| Damage::Stack(i, j)),
        (index, wild(-30.0..30.0), wild(-30.0..30.0))
            .prop_map(|(k, x, y)| Damage::MoveVertex(k, x, y)),
        Just(Damage::ReverseRing),
    ]
}

fn apply(packing: &Packing, damage: &Damage) -> Packing {
    let mut p = packing.clone();
    let (n, m, nc) = (p.particles.len(), p.ring.len(), p.contacts.len());
    match *damage {
        Damage::DropContact(c) => {
            p.contacts.remove(c % nc);
        }
        Damage::DuplicateContact(c) => {
            let c = p.contacts[c % nc];
            p.contacts.push([c[1], c[0]]);
        }
        Damage::SelfContact(i) => p.contacts.push([Body::particle(i % n); 2]),
        Damage::PairOutOfRange(i) => p
            .contacts
            .push([Body::particle(n + i as usize % 1000), Body::segment(0)]),
        Damage::ExtraPair(i, j) => p
            .contacts
            .push([Body::particle(i % n), Body::particle(j % n)]),
        Damage::Move(i, x, y) => {
            let q = p.particles[i % n];
            p.particles[i % n] = q.with_pose(DVec2::new(x, y), q.angle());
        }
        Damage::Scale(i, s) => {
            let q = p.particles[i % n];
            p.particles[i % n] =
                Ellipse::from_parts_unchecked(q.centre(), q.angle(), s * q.a(), s * q.b());
        }
        Damage::Stack(i, j) => {
            let (q, r) = (p.particles[i % n], p.particles[j % n]);
            p.particles[i % n] = q.with_pose(r.centre() + 0.3 * r.b() * DVec2::X, q.angle());
        }
        Damage::MoveVertex(k, x, y) => p.ring[k % m] = DVec2::new(x, y),
        Damage::ReverseRing => p.ring.reverse(),
    }
    if matches!(
        damage,
        Damage::Move(..) | Damage::Scale(..) | Damage::Stack(..) | Damage::MoveVertex(..)
    ) && p
        .particles
        .iter()
        .all(|q| q.centre().is_finite() && q.a() > 0.0 && q.a().is_finite() && q.b() > 0.0)
        && p.ring.iter().all(|v| v.is_finite())
    {
        // Geometry damage with the contact list kept complete: the construction's
        // assumption holds, so a network it returns must be consistent.
        p.contacts = common::find_contacts(&p.particles, &p.ring);
    }
    p
}

proptest! {
    #![proptest_config(config(4000))]

    /// Arbitrary particles, rings and contact lists: a network or a typed error naming
    /// bodies that exist — never a panic, never an endless walk.
    // Builds shapes that break `Ellipse::from_parts_unchecked`'s preconditions, which
    // debug builds assert at construction (as they would in a DEM's loop): these run
    // in optimised profiles (`--profile ci`, the README's test command, or `--release`).
    #[cfg_attr(
        debug_assertions,
        ignore = "invalid shapes trip from_parts_unchecked's debug assertions; run with --profile ci"
    )]
    #[test]
    fn arbitrary_input_gives_a_network_or_a_typed_error(
        particles in particles(),
        ring in ring(),
        contacts in contacts(),
    ) {
        // (Damaged contact lists may make a wrong network; the consistency of networks
        // from complete contact lists is the property further below.)
        if let Err(e) = PoreNetwork::build(&particles, &ring, &contacts) {
            check_error(&e, particles.len(), ring.len())?;
        }
    }

    /// The complete contact list of arbitrary overlapping discs and ellipses (valid
    /// values, any overlaps: deep, triple, covering ring vertices, outside the ring).
    #[test]
    fn arbitrary_overlaps_with_the_complete_contact_list_give_a_network_or_a_typed_error(
        shapes in prop::collection::vec((-3.5f64..3.5, -3.5f64..3.5, 0.0f64..3.2, 0.1f64..1.5, 0.3f64..=1.0), 1..14),
    ) {
        let particles: Vec<Ellipse> = shapes
            .iter()
            .map(|&(x, y, angle, a, ratio)| Ellipse::new(DVec2::new(x, y), angle, a, ratio * a).unwrap())
            .collect();
        let ring = vec![
            DVec2::new(-4.0, -4.0),
            DVec2::new(4.0, -4.0),
            DVec2::new(4.0, 4.0),
            DVec2::new(-4.0, 4.0),
        ];
        let contacts = common::find_contacts(&particles, &ring);
        if let Err(e) = PoreNetwork::build(&particles, &ring, &contacts) {
            check_error(&e, particles.len(), ring.len())?;
        }
    }
}

proptest! {
    #![proptest_config(config(600))]

    /// One damage to a valid packing (a contact dropped, duplicated or added, a particle
    /// moved to a wild place or resized to a wild size, stacked on another, a ring vertex
    /// moved, the ring reversed): build and update give a network or a typed error.
    /// An update refused before it changes anything leaves the network usable.
    // Builds shapes that break `Ellipse::from_parts_unchecked`'s preconditions, which
    // debug builds assert at construction (as they would in a DEM's loop): these run
    // in optimised profiles (`--profile ci`, the README's test command, or `--release`).
    #[cfg_attr(
        debug_assertions,
        ignore = "invalid shapes trip from_parts_unchecked's debug assertions; run with --profile ci"
    )]
    #[test]
    fn a_damaged_valid_packing_gives_a_network_or_a_typed_error(
        which in 0usize..6,
        damage in damage(),
    ) {
        let packing = &packings()[which];
        let damaged = apply(packing, &damage);
        let (n, m) = (damaged.particles.len(), damaged.ring.len());
        if let Err(e) = PoreNetwork::build(&damaged.particles, &damaged.ring, &damaged.contacts) {
            check_error(&e, n, m)?;
        }
        // The same damage arriving through an update of the valid network.
        let mut net = PoreNetwork::build(&packing.particles, &packing.ring, &packing.contacts).unwrap();
        let (appeared, mut vanished) = common::contact_changes(&packing.contacts, &damaged.contacts);
        let mut appeared = appeared;
        match damage {
            // Duplicates and bad pairs go in as they are, not deduplicated.
            Damage::DuplicateContact(c) => {
                let c = packing.contacts[c % packing.contacts.len()];
                vanished.push(c);
                vanished.push([c[1], c[0]]);
            }
            Damage::SelfContact(_) | Damage::PairOutOfRange(_) | Damage::ExtraPair(..) => {
                appeared.push(*damaged.contacts.last().unwrap());
            }
            _ => {}
        }
        match net.update(&damaged.particles, &damaged.ring, &appeared, &vanished) {
            Ok(_) => {}
            Err(e) => {
                check_error(&e, n, m)?;
                match net.update(&packing.particles, &packing.ring, &[], &[]) {
                    // Refused up front: the network is as it was and takes the next step.
                    Ok(_) => check_network(&net)?,
                    // Failed part-way: it says it must be rebuilt, and a rebuild works.
                    Err(again) => {
                        prop_assert_eq!(again, PoreError::NeedsRebuild, "after {}", e);
                        let net = PoreNetwork::build(&packing.particles, &packing.ring, &packing.contacts).unwrap();
                        check_network(&net)?;
                    }
                }
            }
        }
    }
}

proptest! {
    #![proptest_config(config(200))]

    /// Valid packings with the contact list shuffled and each contact in either
    /// orientation: the same network, and Σ pores + Σ particles − Σ lenses − Σ caps +
    /// Σ corners = ring area to 1e-9.
    #[test]
    fn valid_packings_satisfy_the_area_identity_whatever_the_contact_order(
        which in 0usize..6,
        order in any::<prop::sample::Index>(),
        flips in prop::collection::vec(any::<bool>(), 400),
    ) {
        let packing = &packings()[which];
        let mut shuffled = packing.clone();
        let nc = shuffled.contacts.len();
        shuffled.contacts.rotate_left(order.index(nc));
        for (c, &flip) in shuffled.contacts.iter_mut().zip(&flips) {
            if flip {
                c.swap(0, 1);
            }
        }
        shuffled.contacts.reverse();
        let net = PoreNetwork::build(&shuffled.particles, &shuffled.ring, &shuffled.contacts)
            .expect("a valid packing builds in any contact order");
        check_network(&net)?;
        let (ring_area, total) = common::area_identity(&net, &shuffled);
        let residual = (total - ring_area) / ring_area;
        prop_assert!(residual.abs() < 1e-9, "residual {residual:e}");
        let reference = PoreNetwork::build(&packing.particles, &packing.ring, &packing.contacts).unwrap();
        common::assert_same_network(&net, &reference, 1.0, 1e-12);
    }
}

/// Arbitrary ellipses in the square ring of half-width 4.
fn arbitrary_ellipses(
    shapes: &[(f64, f64, f64, f64, f64)],
) -> (Vec<Ellipse>, Vec<DVec2>, Vec<[Body; 2]>) {
    let particles: Vec<Ellipse> = shapes
        .iter()
        .map(|&(x, y, angle, a, ratio)| {
            Ellipse::new(DVec2::new(x, y), angle, a, ratio * a).unwrap()
        })
        .collect();
    let ring = vec![
        DVec2::new(-4.0, -4.0),
        DVec2::new(4.0, -4.0),
        DVec2::new(4.0, 4.0),
        DVec2::new(-4.0, 4.0),
    ];
    let contacts = common::find_contacts(&particles, &ring);
    (particles, ring, contacts)
}

/// Whether every contact's overlap is within the geometry's documented range (at most
/// 0.1 of the smaller semi-minor axis of the pair).
fn overlaps_within_range(particles: &[Ellipse], ring: &[DVec2], contacts: &[[Body; 2]]) -> bool {
    let n = ring.len();
    let body = |b: Body| match b {
        Body::Particle(i) => particles[i as usize],
        Body::Segment(k) => Ellipse::segment(ring[k as usize], ring[(k as usize + 1) % n]).unwrap(),
    };
    contacts.iter().all(|c| {
        let (x, y) = (body(c[0]), body(c[1]));
        let b_min = [x.b(), y.b()]
            .into_iter()
            .filter(|b| *b > 0.0)
            .fold(f64::INFINITY, f64::min);
        matches!(poredem_geometry::contact(&x, &y, None), Ok(k) if k.overlap <= 0.1 * b_min)
    })
}

proptest! {
    #![proptest_config(config(4000))]

    /// Arbitrary ellipses whose overlaps all lie within the geometry's documented range
    /// (about a quarter of the cases; the rest are skipped): a network built from their
    /// complete contact list satisfies Euler's formula with non-negative pore areas.
    #[test]
    fn a_network_built_from_overlaps_within_the_documented_range_is_consistent(
        shapes in prop::collection::vec((-3.5f64..3.5, -3.5f64..3.5, 0.0f64..3.2, 0.1f64..1.5, 0.3f64..=1.0), 1..14),
    ) {
        let (particles, ring, contacts) = arbitrary_ellipses(&shapes);
        if !overlaps_within_range(&particles, &ring, &contacts) {
            return Ok(());
        }
        match PoreNetwork::build(&particles, &ring, &contacts) {
            Ok(net) => check_network(&net)?,
            Err(e) => check_error(&e, particles.len(), ring.len())?,
        }
    }
}

/// The overlap depth of contact `c` and its limit (0.1 of the smaller semi-minor axis of
/// a pair of particles, at least one a proper ellipse), by the geometry crate's contact;
/// `None` for the pairs that are not limited (disc–disc, particle–segment).
fn limited_overlap(particles: &[Ellipse], c: [Body; 2]) -> Option<(f64, f64)> {
    let (Body::Particle(i), Body::Particle(j)) = (c[0], c[1]) else {
        return None;
    };
    let (x, y) = (particles[i as usize], particles[j as usize]);
    if x.a() == x.b() && y.a() == y.b() {
        return None;
    }
    let overlap = poredem_geometry::contact(&x, &y, None).unwrap().overlap;
    Some((overlap, poredem_pores::MAX_OVERLAP_RATIO * x.b().min(y.b())))
}

proptest! {
    #![proptest_config(config(2000))]

    /// Arbitrary overlaps of arbitrary ellipses (deep, triple, covering ring vertices)
    /// with the complete contact list: either a network satisfying Euler's formula with
    /// non-negative pore areas, or a typed error. A pair of ellipses deeper than the
    /// limit (where outlines can cross in four points) never builds: the build refuses
    /// it, naming a contact whose overlap the geometry's contact confirms is too deep.
    #[test]
    fn a_network_built_from_arbitrary_overlaps_is_consistent_or_refused(
        shapes in prop::collection::vec((-3.5f64..3.5, -3.5f64..3.5, 0.0f64..3.2, 0.1f64..1.5, 0.3f64..=1.0), 1..14),
    ) {
        let (particles, ring, contacts) = arbitrary_ellipses(&shapes);
        let too_deep = contacts
            .iter()
            .any(|&c| limited_overlap(&particles, c).is_some_and(|(overlap, limit)| overlap > limit));
        match PoreNetwork::build(&particles, &ring, &contacts) {
            Ok(net) => {
                prop_assert!(!too_deep, "a too-deep overlap built");
                check_network(&net)?;
            }
            Err(e) => {
                check_error(&e, particles.len(), ring.len())?;
                if let PoreError::OverlapTooDeep { a, b, overlap, limit } = e {
                    let (expected, expected_limit) = limited_overlap(&particles, [a, b])
                        .or_else(|| limited_overlap(&particles, [b, a]))
                        .expect("a limited pair");
                    prop_assert!((overlap - expected).abs() <= 1e-9 * expected.abs().max(limit), "{e}");
                    prop_assert_eq!(limit, expected_limit);
                }
            }
        }
    }
}

/// Two ellipses stacked across each other, deeper than the limit: the build names the
/// contact, its overlap and the limit, and the same pair within the limit builds.
#[test]
fn ellipses_overlapping_beyond_the_limit_are_refused_naming_the_contact_and_depth() {
    let ring = vec![
        DVec2::new(-4.0, -4.0),
        DVec2::new(4.0, -4.0),
        DVec2::new(4.0, 4.0),
        DVec2::new(-4.0, 4.0),
    ];
    let (a, b) = (1.0, 0.4);
    // Crossed at right angles: the overlap along x is a + b − spacing.
    for (spacing, refused) in [(1.3, true), (1.38, false)] {
        let particles = vec![
            Ellipse::new(DVec2::ZERO, 0.0, a, b).unwrap(),
            Ellipse::new(DVec2::new(spacing, 0.0), 0.5 * std::f64::consts::PI, a, b).unwrap(),
        ];
        let contacts = [[Body::particle(0), Body::particle(1)]];
        let result = PoreNetwork::build(&particles, &ring, &contacts);
        if !refused {
            let net = result.unwrap();
            assert!(net.euler_counts().holds());
            continue;
        }
        let err = result.unwrap_err();
        let PoreError::OverlapTooDeep {
            a: first,
            b: second,
            overlap,
            limit,
        } = err
        else {
            panic!("expected OverlapTooDeep, got {err}");
        };
        assert_eq!((first, second), (Body::particle(0), Body::particle(1)));
        assert!((limit - 0.1 * b).abs() < 1e-15, "{limit}");
        assert!((overlap - (a + b - spacing)).abs() < 1e-9, "{overlap}");
        let message = err.to_string();
        assert!(
            message.contains("particle 0") && message.contains("particle 1"),
            "{message}"
        );
        assert!(message.contains(&format!("{limit:e}")), "{message}");
    }
}

/// A tiny ellipse entirely inside a larger one (no crossing, so no contact) used to be
/// taken for a floater in the pore around it, whose area then went negative. (The
/// fuzzed case had two more ellipses, overlapping beyond the limit; the ring's top
/// cutting into the large one stands in for them.)
#[test]
fn a_particle_inside_another_is_refused_not_counted_as_a_floater() {
    let shapes = [
        (
            -1.0406018106597632,
            0.44688421263801875,
            0.0,
            0.10690227943694264,
            0.40587896489611686,
        ),
        (
            -0.4793391727538355,
            1.0586129702409928,
            1.1010710594092858,
            1.1273370001357346,
            0.9567692511455438,
        ),
    ];
    let particles: Vec<Ellipse> = shapes
        .iter()
        .map(|&(x, y, angle, a, ratio)| {
            Ellipse::new(DVec2::new(x, y), angle, a, ratio * a).unwrap()
        })
        .collect();
    assert!(particles[1].contains(particles[0].centre()));
    // The top of the ring cuts 0.005 into the large ellipse, so that it bounds the pore
    // around the small one, as its cluster did in the fuzzed case.
    let host = particles[1];
    let top = host.centre().y + host.support_extent(DVec2::Y) - 0.005;
    let ring = vec![
        DVec2::new(-4.0, -4.0),
        DVec2::new(4.0, -4.0),
        DVec2::new(4.0, top),
        DVec2::new(-4.0, top),
    ];
    let contacts = common::find_contacts(&particles, &ring);
    let err = PoreNetwork::build(&particles, &ring, &contacts).unwrap_err();
    assert_eq!(
        err,
        PoreError::Unlocated {
            body: Body::Particle(0)
        }
    );
    assert!(err.to_string().contains("inside another particle"), "{err}");
    // Without the enclosed particle the rest builds.
    let rest = &particles[1..];
    let net = PoreNetwork::build(rest, &ring, &common::find_contacts(rest, &ring)).unwrap();
    assert!(net.pore_areas().iter().all(|&a| a > 0.0));
}

/// Semi-axes of 1e300 are finite but their area π a b is not: refused by name, where the
/// build used to return a pore of area −∞.
#[test]
fn semi_axes_whose_area_overflows_are_refused_naming_the_particle() {
    let packing = &packings()[0];
    let mut particles = packing.particles.clone();
    let q = particles[0];
    particles[0] =
        Ellipse::from_parts_unchecked(q.centre(), q.angle(), 1e300 * q.a(), 1e300 * q.b());
    let contacts = common::find_contacts(&particles, &packing.ring);
    let err = PoreNetwork::build(&particles, &packing.ring, &contacts).unwrap_err();
    assert!(
        matches!(
            err,
            PoreError::InvalidParticle {
                particle: 0,
                field: "a",
                ..
            }
        ),
        "{err}"
    );
    // And through an update of the valid network.
    let mut net = PoreNetwork::build(&packing.particles, &packing.ring, &packing.contacts).unwrap();
    let err = net.update(&particles, &packing.ring, &[], &[]).unwrap_err();
    assert!(
        matches!(err, PoreError::InvalidParticle { particle: 0, .. }),
        "{err}"
    );
    net.update(&packing.particles, &packing.ring, &[], &[])
        .unwrap();
}
