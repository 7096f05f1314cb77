//! Pressure forces and torques on bodies from their exposed arcs, and the fluid stiffness
//! estimate (SPEC §5, §9).

mod common;

use common::{Rng, rel};
use glam::DVec2;
use poredem_fluid::{
    ArcLoad, BoundarySegment, ExposedArc, Fluid, FluidError, FluidParams, LoadPlan, Network,
    OutlineArcs, PARALLEL_LOADS_MIN_ARCS, SolverOptions, fluid_stiffness, pressure_loads,
    pressure_loads_closed, pressure_loads_closed_with_boundary,
};
use poredem_geometry::{Ellipse, crossings};

const T: f64 = 4.4e-4;

/// Splits the outline of `shape` into `pieces` arcs at random eccentric anomalies, each
/// facing a pore numbered from `first_pore`.
/// Asserts that `load` on `shape` under a uniform pressure `u` vanishes: force below
/// `tol` of u·t·a and torque below `tol` of u·t·a² (a = the semi-major axis).
fn assert_unloaded(body: usize, load: &ArcLoad, shape: &Ellipse, u: f64, tol: f64) {
    let scale = u * T * shape.a();
    assert!(
        load.force.length() < tol * scale,
        "body {body}: {}",
        load.force
    );
    assert!(
        load.torque.abs() < tol * scale * shape.a(),
        "body {body}: {}",
        load.torque
    );
}

fn closed_arcs(
    shape: &Ellipse,
    body: usize,
    pieces: usize,
    first_pore: usize,
    rng: &mut Rng,
) -> Vec<ExposedArc> {
    let mut cuts: Vec<f64> = (0..pieces)
        .map(|_| rng.range(0.0, std::f64::consts::TAU))
        .collect();
    cuts.sort_by(f64::total_cmp);
    (0..pieces)
        .map(|k| ExposedArc {
            body,
            pore: first_pore + k,
            start: shape.outline_point(cuts[k]),
            end: shape.outline_point(cuts[(k + 1) % pieces]),
        })
        .collect()
}

#[test]
fn uniform_pressure_gives_zero_net_force_and_torque_on_every_closed_outline() {
    let mut rng = Rng::new(1);
    let mut shapes = Vec::new();
    let mut arcs = Vec::new();
    for body in 0..50 {
        let centre = DVec2::new(rng.range(-1e-3, 1e-3), rng.range(-1e-3, 1e-3));
        let a = rng.range(1e-4, 3e-4);
        let b = if body % 2 == 0 {
            a
        } else {
            a * rng.range(0.4, 1.0)
        };
        let shape = Ellipse::new(centre, rng.range(0.0, 3.0), a, b).unwrap();
        let pieces = 2 + body % 6;
        arcs.extend(closed_arcs(&shape, body, pieces, 0, &mut rng));
        shapes.push(shape);
    }
    let centres: Vec<DVec2> = shapes.iter().map(|s| s.centre()).collect();
    let u = 5e4;
    let loads = pressure_loads(&arcs, &centres, &[u; 8], T).unwrap();
    for (body, load) in loads.iter().enumerate() {
        assert_unloaded(body, load, &shapes[body], u, 1e-13);
    }
    // Different pressures on the same arcs do load the bodies.
    let varied: Vec<f64> = (0..8).map(|p| 1e4 * p as f64).collect();
    let loads = pressure_loads(&arcs, &centres, &varied, T).unwrap();
    assert!(loads.iter().all(|l| l.force.length() > 0.0));
}

#[test]
fn a_pressure_difference_across_a_disc_pushes_it_from_high_to_low() {
    // Upper half faces pore 0 (u = 3e4), lower half pore 1 (u = 1e4): net force
    // (u1 − u0)·2r·t along +y, i.e. downwards, and no torque about the centre.
    let r = 2e-4;
    let c = DVec2::new(1e-3, -2e-3);
    let arcs = [
        ExposedArc {
            body: 0,
            pore: 0,
            start: c + DVec2::X * r,
            end: c - DVec2::X * r,
        },
        ExposedArc {
            body: 0,
            pore: 1,
            start: c - DVec2::X * r,
            end: c + DVec2::X * r,
        },
    ];
    let load = pressure_loads(&arcs, &[c], &[3e4, 1e4], T).unwrap()[0];
    assert!(rel(load.force.y, -(3e4 - 1e4) * 2.0 * r * T) < 1e-12);
    assert!(load.force.x.abs() < 1e-18 && load.torque.abs() < 1e-20);
}

#[test]
fn the_arc_load_equals_the_integrated_pressure_traction_on_an_ellipse() {
    // Midpoint-rule integral of F = −u t ∫ n ds and τ = −u t ∫ (x − c) × n ds along an
    // off-axis arc of an ellipse, about an off-centre reference point.
    let shape = Ellipse::new(DVec2::new(3e-4, 1e-4), 0.7, 3e-4, 1.2e-4).unwrap();
    let reference = DVec2::new(2.5e-4, 1.6e-4);
    let (t0, t1) = (0.4, 2.9);
    let u = 2e4;
    let arc = ExposedArc {
        body: 0,
        pore: 0,
        start: shape.outline_point(t0),
        end: shape.outline_point(t1),
    };
    let load = pressure_loads(&[arc], &[reference], &[u], T).unwrap()[0];
    let n = 200_000;
    let (mut force, mut torque) = (DVec2::ZERO, 0.0);
    for k in 0..n {
        let (ta, tb) = (
            t0 + (t1 - t0) * k as f64 / n as f64,
            t0 + (t1 - t0) * (k + 1) as f64 / n as f64,
        );
        let (pa, pb) = (shape.outline_point(ta), shape.outline_point(tb));
        let ds = pb - pa; // counter-clockwise tangent × length
        let outward = DVec2::new(ds.y, -ds.x);
        let mid = 0.5 * (pa + pb) - reference;
        force -= u * T * outward;
        torque -= u * T * mid.perp_dot(outward);
    }
    assert!(
        (load.force - force).length() < 1e-9 * force.length(),
        "{} vs {force}",
        load.force
    );
    assert!(
        rel(load.torque, torque) < 1e-8,
        "{} vs {torque}",
        load.torque
    );
}

/// A jittered hexagonal patch of overlapping discs: exposed arcs run between crossing
/// points, so each interior outline has a gap inside every contact lens, and the jitter
/// breaks the symmetry that would otherwise cancel the gaps' effect.
fn hexagonal_patch(overlap: f64) -> (Vec<Ellipse>, Vec<ExposedArc>, Vec<usize>) {
    let r = 2e-4;
    let spacing = 2.0 * r - overlap * r;
    let mut rng = Rng::new(17);
    let mut discs = Vec::new();
    for row in -3i32..=3 {
        for col in -3i32..=3 {
            let x = (col as f64 + 0.5 * (row.rem_euclid(2)) as f64) * spacing;
            let y = row as f64 * spacing * 3f64.sqrt() / 2.0;
            let jitter = DVec2::new(rng.range(-1.0, 1.0), rng.range(-1.0, 1.0)) * 0.003 * r;
            discs.push(Ellipse::disc(DVec2::new(x, y) + jitter, r).unwrap());
        }
    }
    let mut arcs = Vec::new();
    let mut interior = Vec::new();
    for (i, a) in discs.iter().enumerate() {
        let mut neighbours: Vec<(f64, DVec2, DVec2)> = discs
            .iter()
            .enumerate()
            .filter(|(j, _)| *j != i)
            .filter_map(|(_, b)| {
                crossings(a, b).map(|x| {
                    let d = b.centre() - a.centre();
                    (d.y.atan2(d.x), x.a_to_b, x.b_to_a)
                })
            })
            .collect();
        if neighbours.len() == 6 {
            interior.push(i);
        }
        neighbours.sort_by(|p, q| p.0.total_cmp(&q.0));
        let m = neighbours.len();
        for k in 0..m {
            // Counter-clockwise about A: leave lens k at X(A→B_k), enter lens k+1 at X(B_{k+1}→A).
            arcs.push(ExposedArc {
                body: i,
                pore: (i * 7 + k) % 5,
                start: neighbours[k].1,
                end: neighbours[(k + 1) % m].2,
            });
        }
    }
    (discs, arcs, interior)
}

#[test]
fn closing_contact_gaps_makes_uniform_pressure_exactly_self_balanced_on_overlapping_discs() {
    let (discs, arcs, interior) = hexagonal_patch(0.02);
    assert_eq!(interior.len(), 25);
    let centres: Vec<DVec2> = discs.iter().map(|d| d.centre()).collect();
    let closed = vec![true; discs.len()];
    let u = 5e4;
    let scale = u * T * 2e-4;
    let open = pressure_loads(&arcs, &centres, &[u; 5], T).unwrap();
    let shut = pressure_loads_closed(&arcs, &centres, &closed, &[u; 5], T).unwrap();
    let chord = 2.0 * (2e-4f64 * 2e-4 - (2e-4 - 0.01 * 2e-4f64).powi(2)).sqrt();
    for &i in &interior {
        assert!(
            shut[i].force.length() < 1e-12 * scale,
            "disc {i}: {}",
            shut[i].force
        );
        assert!(shut[i].torque.abs() < 1e-12 * scale * 2e-4);
        // The open arcs alone leave a spurious force on the disordered interior discs.
        assert!(open[i].force.length() > 1e-3 * u * T * chord, "disc {i}");
    }
    // Without closing, a disc with its neighbours removed on one side shows the lens
    // chords' spurious pull: on a corner disc the open force is of order u·t·chord.
    let corner = 0;
    let spurious = open[corner].force.length();
    assert!(
        spurious > 0.3 * u * T * chord && spurious < 3.0 * u * T * chord,
        "{spurious}"
    );
    // Non-uniform pressures: the gap loads are a small correction of the arc loads.
    let varied = [1e4, 2e4, 3e4, 4e4, 5e4];
    let open = pressure_loads(&arcs, &centres, &varied, T).unwrap();
    let shut = pressure_loads_closed(&arcs, &centres, &closed, &varied, T).unwrap();
    for &i in &interior {
        let diff = (open[i].force - shut[i].force).length();
        assert!(diff < 6.0 * 5e4 * T * chord, "disc {i}");
    }
}

#[test]
fn a_floater_whose_whole_outline_faces_one_pore_gets_no_load() {
    let p = DVec2::new(2e-4, 0.0);
    let arc = ExposedArc {
        body: 0,
        pore: 0,
        start: p,
        end: p,
    };
    let loads = pressure_loads_closed(&[arc], &[DVec2::ZERO], &[true], &[7e4], T).unwrap();
    assert_eq!(loads[0].force, DVec2::ZERO);
    assert_eq!(loads[0].torque, 0.0);
}

#[test]
fn the_stiffness_estimate_matches_the_measured_undrained_force_per_displacement() {
    // A sealed pore of area A bounded on one side by a flat face of length ℓ of body 0.
    // Pushing the face into the pore by δ removes ℓδ of area; the force on the face grows
    // by k_f δ with k_f = B_f ℓ² t / A (to first order in δ).
    let params = FluidParams {
        thickness: T,
        ..FluidParams::default()
    };
    let (area, ell) = (4e-8, 2e-4);
    let network = Network::new(vec![area], vec![DVec2::ZERO], vec![]).unwrap();
    let mut fluid = Fluid::new(network, params.clone(), SolverOptions::default()).unwrap();
    // The face runs counter-clockwise about the body (centre below it), facing +y.
    let arc = ExposedArc {
        body: 0,
        pore: 0,
        start: DVec2::new(ell / 2.0, 0.0),
        end: DVec2::new(-ell / 2.0, 0.0),
    };
    let centre = DVec2::new(0.0, -1e-4);
    let estimate = fluid.fluid_stiffness(&[arc], 1).unwrap();
    let expected = params.bulk_modulus * ell * ell * T / area;
    assert!(rel(estimate.per_body[0], expected) < 1e-14);
    let delta = 1e-10;
    fluid.update_geometry(&[area - ell * delta], None).unwrap();
    fluid.step(1e-6).unwrap();
    let moved = ExposedArc {
        start: arc.start + DVec2::Y * delta,
        end: arc.end + DVec2::Y * delta,
        ..arc
    };
    let force = fluid.pressure_loads(&[moved], &[centre]).unwrap()[0].force;
    // The pressure pushes the body back, away from the pore (−y).
    assert!(force.y < 0.0);
    assert!(
        rel(-force.y / delta, expected) < 1e-4,
        "{} vs {expected}",
        -force.y / delta
    );
    let smallest = estimate.smallest_pore.unwrap();
    assert_eq!((smallest.pore, smallest.area), (0, area));
}

#[test]
fn drained_pores_add_no_stiffness_and_the_smallest_pore_is_reported() {
    let seg = |body, pore, x: f64| ExposedArc {
        body,
        pore,
        start: DVec2::new(x, 0.0),
        end: DVec2::new(x - 1e-4, 0.0),
    };
    let arcs = [
        seg(0, 0, 0.0),
        seg(0, 1, 1e-3),
        seg(1, 1, 2e-3),
        seg(1, 2, 3e-3),
    ];
    let areas = [1e-8, 2e-9, 5e-10];
    let drained = [false, false, true];
    let s = fluid_stiffness(&arcs, 2, &areas, &drained, 2.2e9, T).unwrap();
    let k = |a: f64| 2.2e9 * 1e-8 * T / a;
    assert!(rel(s.per_body[0], k(1e-8) + k(2e-9)) < 1e-14);
    assert!(
        rel(s.per_body[1], k(2e-9)) < 1e-14,
        "drained pore 2 ignored"
    );
    let smallest = s.smallest_pore.unwrap();
    assert_eq!(smallest.pore, 1);
    assert!(rel(smallest.stiffness, k(2e-9)) < 1e-14);
    assert!(rel(s.max(), s.per_body[0]) < 1e-15);
}

#[test]
fn arcs_naming_missing_bodies_or_pores_are_typed_errors() {
    let arc = ExposedArc {
        body: 3,
        pore: 0,
        start: DVec2::ZERO,
        end: DVec2::X,
    };
    assert!(matches!(
        pressure_loads(&[arc], &[DVec2::ZERO; 2], &[0.0], T),
        Err(FluidError::ArcIndexOutOfRange {
            arc: 0,
            what: "body",
            index: 3,
            count: 2
        })
    ));
    let arc = ExposedArc {
        body: 0,
        pore: 4,
        ..arc
    };
    assert!(matches!(
        pressure_loads(&[arc], &[DVec2::ZERO], &[0.0], T),
        Err(FluidError::ArcIndexOutOfRange {
            what: "pore",
            index: 4,
            ..
        })
    ));
    let arc = ExposedArc {
        body: 0,
        pore: 0,
        start: DVec2::NAN,
        end: DVec2::X,
    };
    assert!(matches!(
        pressure_loads(&[arc], &[DVec2::ZERO], &[0.0], T),
        Err(FluidError::NonFinitePoint { .. })
    ));
    let arc = ExposedArc {
        body: 0,
        pore: 0,
        start: DVec2::ZERO,
        end: DVec2::X,
    };
    assert!(matches!(
        pressure_loads(&[arc], &[DVec2::ZERO], &[f64::NAN], T),
        Err(FluidError::InvalidPoreValue { pore: 0, .. })
    ));
    assert!(matches!(
        fluid_stiffness(&[arc], 1, &[0.0], &[false], 2.2e9, T),
        Err(FluidError::InvalidPoreArea { pore: 0, .. })
    ));
}

/// A counter-clockwise 3 mm × 2 mm rectangle as four boundary segments (bodies 0–3), and
/// exposed arcs on it that leave covered stretches: inside segments and across two
/// corners. Arcs run against the chain (counter-clockwise about each segment).
fn covered_rectangle() -> (Vec<BoundarySegment>, Vec<ExposedArc>) {
    let v = [
        DVec2::new(0.0, 0.0),
        DVec2::new(3e-3, 0.0),
        DVec2::new(3e-3, 2e-3),
        DVec2::new(0.0, 2e-3),
    ];
    let boundary: Vec<BoundarySegment> = (0..4)
        .map(|k| BoundarySegment {
            body: k,
            start: v[k],
            end: v[(k + 1) % 4],
        })
        .collect();
    // (segment, from, to) as fractions along the chain direction; pores numbered in order.
    let pieces = [
        (0, 0.1, 0.4),
        (0, 0.45, 0.9),
        (1, 0.2, 0.7),
        (1, 0.7, 1.0),
        (2, 0.0, 0.5),
        (2, 0.55, 0.8),
        (3, 0.3, 0.95),
    ];
    let arcs = pieces
        .iter()
        .enumerate()
        .map(|(pore, &(k, a, b))| {
            let s: &BoundarySegment = &boundary[k];
            let at = |f: f64| s.start + (s.end - s.start) * f;
            ExposedArc {
                body: k,
                pore,
                start: at(b),
                end: at(a),
            }
        })
        .collect();
    (boundary, arcs)
}

#[test]
fn uniform_pressure_loads_every_boundary_segment_over_its_whole_length_also_under_grains() {
    let (boundary, arcs) = covered_rectangle();
    let refs: Vec<DVec2> = boundary.iter().map(|s| 0.5 * (s.start + s.end)).collect();
    let closed = vec![false; 4];
    let u = 3.7e4;
    let pressures = vec![u; 7];
    let open = pressure_loads_closed(&arcs, &refs, &closed, &pressures, T).unwrap();
    let sealed =
        pressure_loads_closed_with_boundary(&arcs, &refs, &closed, &boundary, &pressures, T)
            .unwrap();
    for (k, s) in boundary.iter().enumerate() {
        let d = s.end - s.start;
        // Outward normal of a counter-clockwise polygon: the fluid pushes the wall out.
        let expected = u * T * DVec2::new(d.y, -d.x);
        assert!(
            (sealed[k].force - expected).length() < 1e-12 * expected.length(),
            "segment {k}: {:?} vs {expected:?}",
            sealed[k].force
        );
        assert!(sealed[k].torque.abs() < 1e-12 * expected.length() * d.length());
        // Without the covered stretches the segment carries less: the exposed fraction.
        assert!(open[k].force.length() < 0.95 * expected.length());
    }
}

#[test]
fn a_covered_stretch_carries_the_mean_pressure_of_the_pores_either_side() {
    let (boundary, arcs) = covered_rectangle();
    let refs: Vec<DVec2> = boundary.iter().map(|s| 0.5 * (s.start + s.end)).collect();
    let closed = vec![false; 4];
    let pressures: Vec<f64> = (0..7).map(|p| 1e3 * (p as f64 + 1.0)).collect();
    let open = pressure_loads_closed(&arcs, &refs, &closed, &pressures, T).unwrap();
    let sealed =
        pressure_loads_closed_with_boundary(&arcs, &refs, &closed, &boundary, &pressures, T)
            .unwrap();
    // Segment 0 (bottom, 3 mm, normal −y): covered 0–0.1 (pores 6 and 0, across the
    // corner from segment 3), 0.4–0.45 (pores 0, 1) and 0.9–1.0 (pores 1, 2, across the
    // corner to segment 1).
    let length = 3e-3;
    let extra = T
        * length
        * (0.1 * 0.5 * (pressures[6] + pressures[0])
            + 0.05 * 0.5 * (pressures[0] + pressures[1])
            + 0.1 * 0.5 * (pressures[1] + pressures[2]));
    let added = sealed[0].force - open[0].force;
    assert!(rel(added.y, -extra) < 1e-12, "{added:?} vs {extra}");
    assert!(added.x.abs() < 1e-12 * extra);
}

#[test]
fn closed_outline_gaps_carry_the_mean_pressure_of_their_neighbours_in_any_listing_order() {
    // Each disc's outline is cut into arcs separated by gaps (hidden contact lenses); the
    // arcs are then listed shuffled across bodies. The closed loads must equal the direct
    // sum: every arc at its pore's pressure plus every gap, taken in angular order about
    // the centre, at the mean of the two arcs beside it.
    use poredem_geometry::arc_pressure_load;
    let mut rng = Rng::new(7);
    let mut centres = Vec::new();
    let mut arcs = Vec::new();
    let mut expected = Vec::new();
    let pressures: Vec<f64> = (0..11).map(|p| 1e4 * (1.0 + p as f64)).collect();
    for body in 0..40 {
        let centre = DVec2::new(rng.range(-1e-3, 1e-3), rng.range(-1e-3, 1e-3));
        let r = rng.range(1e-4, 3e-4);
        let shape = Ellipse::new(centre, 0.0, r, r).unwrap();
        let pieces = 1 + body % 6;
        let mut cuts: Vec<f64> = (0..pieces)
            .map(|_| rng.range(0.0, std::f64::consts::TAU))
            .collect();
        cuts.sort_by(f64::total_cmp);
        let gap = 0.02;
        let body_arcs: Vec<ExposedArc> = (0..pieces)
            .map(|k| {
                let next = if k + 1 == pieces {
                    cuts[0] + std::f64::consts::TAU
                } else {
                    cuts[k + 1]
                };
                ExposedArc {
                    body,
                    pore: (body + 3 * k) % pressures.len(),
                    start: shape.outline_point(cuts[k]),
                    end: shape.outline_point(next - gap),
                }
            })
            .collect();
        let mut force = DVec2::ZERO;
        let mut torque = 0.0;
        for (k, a) in body_arcs.iter().enumerate() {
            let following = &body_arcs[(k + 1) % pieces];
            for (from, to, u) in [
                (a.start, a.end, pressures[a.pore]),
                (
                    a.end,
                    following.start,
                    0.5 * (pressures[a.pore] + pressures[following.pore]),
                ),
            ] {
                let load = arc_pressure_load(centre, from, to, u, T);
                force += load.force;
                torque += load.torque;
            }
        }
        expected.push((force, torque, r));
        centres.push(centre);
        arcs.extend(body_arcs);
    }
    // Fisher–Yates shuffle of the arc list.
    for i in (1..arcs.len()).rev() {
        let j = (rng.uniform() * (i + 1) as f64) as usize;
        arcs.swap(i, j.min(i));
    }
    let closed = vec![true; centres.len()];
    let loads = pressure_loads_closed(&arcs, &centres, &closed, &pressures, T).unwrap();
    for (body, (load, (force, torque, r))) in loads.iter().zip(&expected).enumerate() {
        let scale = 1.1e5 * T * r;
        assert!(
            (load.force - *force).length() < 1e-12 * scale,
            "body {body}: {} vs {force}",
            load.force
        );
        assert!(
            (load.torque - torque).abs() < 1e-12 * scale * r,
            "body {body}"
        );
        // The gaps matter: without them the force differs by far more than rounding.
        assert!(
            force.length() > 1e-6 * scale || body % 6 == 0,
            "body {body}"
        );
    }
}

/// Loads of `arcs` on a pool of `threads` threads.
fn closed_loads_on(
    threads: usize,
    arcs: &[ExposedArc],
    centres: &[DVec2],
    closed: &[bool],
    pressures: &[f64],
) -> Vec<poredem_fluid::ArcLoad> {
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(threads)
        .build()
        .unwrap();
    pool.install(|| pressure_loads_closed(arcs, centres, closed, pressures, T).unwrap())
}

/// `n` bodies (discs and ellipses), 2–7 arcs each with gaps between them (the contact
/// lenses) facing random pores among 1,000, listed interleaved across bodies as a face
/// walk lists them; every fifth body open (a segment: its arcs only, no gaps). Returns the
/// shapes, the arcs and the closed-outline flags.
fn gapped_bodies(n: usize, seed: u64) -> (Vec<Ellipse>, Vec<ExposedArc>, Vec<bool>) {
    let (shapes, mut arcs, closed) = gapped_bodies_in_outline_order(n, seed);
    let mut rng = Rng::new(seed ^ 0x5eed);
    // Interleave the bodies' arcs (a fixed shuffle).
    for i in (1..arcs.len()).rev() {
        arcs.swap(i, rng.next_u64() as usize % (i + 1));
    }
    (shapes, arcs, closed)
}

/// The bodies of [`gapped_bodies`] with their arcs grouped by body in ascending order,
/// each body's counter-clockwise along its outline, starting from its `body % pieces`-th
/// arc (not from the one nearest angle 0), as a pore network's rotation lists them.
fn gapped_bodies_in_outline_order(
    n: usize,
    seed: u64,
) -> (Vec<Ellipse>, Vec<ExposedArc>, Vec<bool>) {
    let mut rng = Rng::new(seed);
    let (mut shapes, mut arcs, mut closed) = (Vec::new(), Vec::new(), Vec::new());
    for body in 0..n {
        let centre = DVec2::new(rng.range(-0.1, 0.1), rng.range(-0.1, 0.1));
        let a = rng.range(1e-4, 3e-4);
        let b = if body % 3 == 0 {
            a
        } else {
            a * rng.range(0.4, 1.0)
        };
        let shape = Ellipse::new(centre, rng.range(0.0, 3.0), a, b).unwrap();
        let pieces = 2 + body % 6;
        let mut own = Vec::with_capacity(pieces);
        for mut arc in closed_arcs(&shape, body, pieces, 0, &mut rng) {
            // End a little before the next arc starts: a gap.
            let (t0, t1) = (shape.anomaly_of(arc.start), shape.anomaly_of(arc.end));
            let sweep = (t1 - t0).rem_euclid(std::f64::consts::TAU);
            arc.end = shape.outline_point(t0 + 0.8 * sweep);
            arc.pore = rng.next_u64() as usize % 1_000;
            own.push(arc);
        }
        own.rotate_left(body % pieces);
        arcs.extend(own);
        shapes.push(shape);
        closed.push(body % 5 != 4);
    }
    (shapes, arcs, closed)
}

/// The bits of every load (force x, y, torque).
fn bits(loads: &[ArcLoad]) -> Vec<[u64; 3]> {
    loads
        .iter()
        .map(|l| [l.force.x.to_bits(), l.force.y.to_bits(), l.torque.to_bits()])
        .collect()
}

#[test]
fn closed_loads_are_bitwise_the_same_on_one_thread_and_on_two_and_balance_uniform_pressure() {
    // 4,000 bodies: enough arcs for the parallel path.
    let (shapes, arcs, closed) = gapped_bodies(4_000, 31);
    let mut rng = Rng::new(32);
    assert!(
        arcs.len() >= PARALLEL_LOADS_MIN_ARCS,
        "{} arcs: the parallel path is not taken",
        arcs.len()
    );
    let centres: Vec<DVec2> = shapes.iter().map(|s| s.centre()).collect();
    let varied: Vec<f64> = (0..1_000).map(|_| rng.range(-2e4, 8e4)).collect();
    let one = closed_loads_on(1, &arcs, &centres, &closed, &varied);
    let two = closed_loads_on(2, &arcs, &centres, &closed, &varied);
    assert_eq!(bits(&one), bits(&two));
    // An open body's load is its arcs' sum in their listed order, as `pressure_loads`.
    let plain = pressure_loads(&arcs, &centres, &varied, T).unwrap();
    for body in (0..shapes.len()).filter(|&b| !closed[b]) {
        assert_eq!(
            bits(&one[body..=body]),
            bits(&plain[body..=body]),
            "body {body}"
        );
    }
    // Under one uniform pressure the gaps close every closed outline: no net load.
    let u = 5e4;
    let uniform = closed_loads_on(2, &arcs, &centres, &closed, &[u; 1_000]);
    assert_closed_bodies_unloaded(&uniform, &shapes, &closed, u);
}

/// Every closed body of `loads` (a uniform pressure `u`) carries no net force or torque.
fn assert_closed_bodies_unloaded(loads: &[ArcLoad], shapes: &[Ellipse], closed: &[bool], u: f64) {
    for body in (0..shapes.len()).filter(|&b| closed[b]) {
        assert_unloaded(body, &loads[body], &shapes[body], u, 1e-12);
    }
}

#[test]
fn one_load_plan_rebuilt_for_each_geometry_gives_any_pressures_the_one_shot_loads_bit_for_bit_and_is_linear_in_them()
 {
    // A plan reused across assemblies of different sizes (growing, shrinking, one with a
    // boundary polygon) keeps nothing of the earlier ones: its loads equal a fresh
    // computation's, for several pressure fields on one build.
    let mut plan = LoadPlan::default();
    let mut rng = Rng::new(7);
    for (n, seed) in [(300, 1), (1_500, 2), (40, 3)] {
        let (shapes, arcs, closed) = gapped_bodies(n, seed);
        let centres: Vec<DVec2> = shapes.iter().map(|s| s.centre()).collect();
        plan.rebuild(
            arcs.iter().copied(),
            centres.iter().copied(),
            closed.iter().copied(),
            &[],
            1_000,
        )
        .unwrap();
        assert_eq!(plan.arcs(), &arcs[..]);
        let p1: Vec<f64> = (0..1_000).map(|_| rng.range(-2e4, 8e4)).collect();
        let p2: Vec<f64> = (0..1_000).map(|_| rng.range(0.0, 3e4)).collect();
        for p in [&p1, &p2] {
            let one_shot = pressure_loads_closed(&arcs, &centres, &closed, p, T).unwrap();
            assert_eq!(
                bits(&plan.loads(p, T).unwrap()),
                bits(&one_shot),
                "{n} bodies"
            );
        }
        // Loads are linear in the pressures: L(2 p1 − 3 p2) = 2 L(p1) − 3 L(p2).
        let combined: Vec<f64> = p1.iter().zip(&p2).map(|(a, b)| 2.0 * a - 3.0 * b).collect();
        let (l1, l2, lc) = (
            plan.loads(&p1, T).unwrap(),
            plan.loads(&p2, T).unwrap(),
            plan.loads(&combined, T).unwrap(),
        );
        for (body, shape) in shapes.iter().enumerate() {
            let scale = 2e5 * T * shape.a();
            let force = 2.0 * l1[body].force - 3.0 * l2[body].force;
            let torque = 2.0 * l1[body].torque - 3.0 * l2[body].torque;
            assert!(
                (lc[body].force - force).length() < 1e-12 * scale,
                "body {body}"
            );
            assert!(
                (lc[body].torque - torque).abs() < 1e-12 * scale * shape.a(),
                "body {body}"
            );
        }
    }
    let (boundary, arcs) = covered_rectangle();
    let refs: Vec<DVec2> = boundary.iter().map(|s| 0.5 * (s.start + s.end)).collect();
    let closed = vec![false; 4];
    plan.rebuild(
        arcs.iter().copied(),
        refs.iter().copied(),
        closed.iter().copied(),
        &boundary,
        7,
    )
    .unwrap();
    let pressures: Vec<f64> = (0..7).map(|p| 1e3 * (p as f64 + 1.0)).collect();
    let one_shot =
        pressure_loads_closed_with_boundary(&arcs, &refs, &closed, &boundary, &pressures, T)
            .unwrap();
    assert_eq!(bits(&plan.loads(&pressures, T).unwrap()), bits(&one_shot));
}

/// Loads of a plan built from arcs in outline order, on a pool of `threads` threads.
fn outline_loads_on(
    threads: usize,
    arcs: &[ExposedArc],
    centres: &[DVec2],
    closed: &[bool],
    pressures: &[f64],
) -> Vec<ArcLoad> {
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(threads)
        .build()
        .unwrap();
    pool.install(|| {
        let mut plan = LoadPlan::default();
        plan.rebuild_in_outline_order(
            arcs.iter().copied(),
            centres.iter().copied(),
            closed.iter().copied(),
            &[],
            pressures.len(),
        )
        .unwrap();
        plan.loads(pressures, T).unwrap()
    })
}

#[test]
fn a_plan_of_arcs_in_outline_order_finds_the_gaps_the_angular_sort_finds() {
    // 4,000 bodies: enough arcs for the parallel path. The same arcs, grouped and in
    // outline order, then shuffled for the general build.
    let (shapes, arcs, closed) = gapped_bodies_in_outline_order(4_000, 51);
    assert!(arcs.len() >= PARALLEL_LOADS_MIN_ARCS);
    let centres: Vec<DVec2> = shapes.iter().map(|s| s.centre()).collect();
    let mut rng = Rng::new(52);
    let varied: Vec<f64> = (0..1_000).map(|_| rng.range(-2e4, 8e4)).collect();
    let ordered = outline_loads_on(1, &arcs, &centres, &closed, &varied);
    // Bitwise the same on two threads.
    assert_eq!(
        bits(&ordered),
        bits(&outline_loads_on(2, &arcs, &centres, &closed, &varied))
    );
    // The general build sums the same chords in another order: equal to rounding, with
    // the gaps (without them the loads differ by far more, see the test above).
    let mut shuffled = arcs.clone();
    for i in (1..shuffled.len()).rev() {
        shuffled.swap(i, rng.next_u64() as usize % (i + 1));
    }
    let sorted = pressure_loads_closed(&shuffled, &centres, &closed, &varied, T).unwrap();
    for (body, shape) in shapes.iter().enumerate() {
        let scale = 8e4 * T * shape.a();
        assert!(
            (ordered[body].force - sorted[body].force).length() < 1e-12 * scale,
            "body {body}: {} vs {}",
            ordered[body].force,
            sorted[body].force
        );
        assert!(
            (ordered[body].torque - sorted[body].torque).abs() < 1e-12 * scale * shape.a(),
            "body {body}"
        );
    }
    // A uniform pressure closes every closed outline: no net load.
    let u = 5e4;
    let uniform = outline_loads_on(2, &arcs, &centres, &closed, &[u; 1_000]);
    assert_closed_bodies_unloaded(&uniform, &shapes, &closed, u);
}

#[test]
fn a_plan_in_outline_order_loads_the_boundary_stretches_as_the_general_plan_does() {
    // Boundary arcs grouped by body: both builds see the same arcs in the same order, so
    // the stretches under grains and every load are the same bits.
    let (boundary, mut arcs) = covered_rectangle();
    arcs.sort_by_key(|a| a.body);
    let refs: Vec<DVec2> = boundary.iter().map(|s| 0.5 * (s.start + s.end)).collect();
    let pressures: Vec<f64> = (0..7).map(|p| 1e3 * (p as f64 + 1.0)).collect();
    let build = |outline_order: bool| {
        common::load_plan(
            arcs.iter().copied(),
            &refs,
            &[false; 4],
            &boundary,
            7,
            outline_order,
        )
    };
    let (general, ordered) = (build(false), build(true));
    let loads = ordered.loads(&pressures, T).unwrap();
    assert_eq!(bits(&general.loads(&pressures, T).unwrap()), bits(&loads));
    // A uniform pressure loads each segment over its whole length, grains or not.
    let uniform = ordered.loads(&[2e3; 7], T).unwrap();
    for (k, s) in boundary.iter().enumerate() {
        // Outward: the pore fluid pushes the wall away from the sample.
        let expected = -2e3 * T * (s.end - s.start).perp();
        assert!(
            (uniform[k].force - expected).length() < 1e-12 * expected.length(),
            "segment {k}: {} vs {expected}",
            uniform[k].force
        );
    }
}

/// Arcs held by their owner, which counts how often a plan reads them.
struct ArcOwner {
    arcs: Vec<ExposedArc>,
    reads: std::sync::atomic::AtomicUsize,
}

impl ArcOwner {
    fn new(arcs: Vec<ExposedArc>) -> Self {
        Self {
            arcs,
            reads: Default::default(),
        }
    }

    fn reads(&self) -> usize {
        self.reads.load(std::sync::atomic::Ordering::Relaxed)
    }
}

impl OutlineArcs for ArcOwner {
    fn for_each_arc(&self, bodies: std::ops::Range<usize>, visit: impl FnMut(ExposedArc)) {
        self.reads
            .fetch_add(1, std::sync::atomic::Ordering::Relaxed);
        self.arcs[..].for_each_arc(bodies, visit);
    }
}

#[test]
fn a_plan_reading_its_arcs_from_their_owner_gives_the_copying_plans_loads_and_stiffness_bit_for_bit()
 {
    // 4,000 bodies, enough arcs for the parallel path, and the covered rectangle's
    // boundary stretches, each once through a plan that copies the arcs and once through
    // one that keeps none and reads them from their owner.
    let (shapes, arcs, closed) = gapped_bodies_in_outline_order(4_000, 61);
    assert!(arcs.len() >= PARALLEL_LOADS_MIN_ARCS);
    let centres: Vec<DVec2> = shapes.iter().map(|s| s.centre()).collect();
    let mut rng = Rng::new(62);
    let varied: Vec<f64> = (0..1_000).map(|_| rng.range(-2e4, 8e4)).collect();
    let owner = ArcOwner::new(arcs.clone());
    for threads in [1, 2] {
        let pool = rayon::ThreadPoolBuilder::new()
            .num_threads(threads)
            .build()
            .unwrap();
        pool.install(|| {
            let mut sourced = LoadPlan::default();
            sourced
                .rebuild_from_outline_arcs(
                    &owner,
                    centres.iter().copied(),
                    closed.iter().copied(),
                    &[],
                    varied.len(),
                )
                .unwrap();
            assert!(sourced.arcs().is_empty(), "the plan keeps no copy");
            assert_eq!(sourced.arc_count(), arcs.len());
            let reads = owner.reads();
            let loads = sourced.loads_with_arcs(&owner, &varied, T).unwrap();
            assert!(owner.reads() > reads, "the sum reads the owner's arcs");
            assert_eq!(
                bits(&loads),
                bits(&outline_loads_on(
                    threads, &arcs, &centres, &closed, &varied
                )),
                "{threads} threads"
            );
            // The stiffness of the same arcs, the same bits as the slice function's.
            let areas: Vec<f64> = (0..varied.len()).map(|j| 1e-8 * (1.0 + j as f64)).collect();
            let drained: Vec<bool> = (0..varied.len()).map(|j| j % 7 == 0).collect();
            assert_eq!(
                sourced
                    .fluid_stiffness_with_arcs(&owner, &areas, &drained, 2e9, T)
                    .unwrap(),
                fluid_stiffness(&arcs, shapes.len(), &areas, &drained, 2e9, T).unwrap()
            );
        });
    }
    // Boundary stretches: the same bits as the copying plan in outline order.
    let (boundary, mut arcs) = covered_rectangle();
    arcs.sort_by_key(|a| a.body);
    let refs: Vec<DVec2> = boundary.iter().map(|s| 0.5 * (s.start + s.end)).collect();
    let pressures: Vec<f64> = (0..7).map(|p| 1e3 * (p as f64 + 1.0)).collect();
    let copying = common::load_plan(arcs.iter().copied(), &refs, &[false; 4], &boundary, 7, true);
    let owner = ArcOwner::new(arcs);
    let mut sourced = LoadPlan::default();
    sourced
        .rebuild_from_outline_arcs(&owner, refs.iter().copied(), [false; 4], &boundary, 7)
        .unwrap();
    assert_eq!(
        bits(&sourced.loads_with_arcs(&owner, &pressures, T).unwrap()),
        bits(&copying.loads(&pressures, T).unwrap())
    );
    // Into a reused buffer, longer than needed and holding other values: cleared and
    // refilled, the same bits.
    let mut buffer = vec![ArcLoad::default(); 11];
    buffer[0].force = DVec2::new(1.0, 2.0);
    sourced
        .loads_with_arcs_into(&owner, &pressures, T, &mut buffer)
        .unwrap();
    assert_eq!(bits(&buffer), bits(&copying.loads(&pressures, T).unwrap()));
}

#[test]
fn a_plan_reading_its_arcs_from_their_owner_rejects_a_source_that_changed() {
    let (shapes, arcs, closed) = gapped_bodies_in_outline_order(30, 63);
    let centres: Vec<DVec2> = shapes.iter().map(|s| s.centre()).collect();
    let owner = ArcOwner::new(arcs.clone());
    let mut plan = LoadPlan::default();
    plan.rebuild_from_outline_arcs(
        &owner,
        centres.iter().copied(),
        closed.iter().copied(),
        &[],
        1_000,
    )
    .unwrap();
    let pressures = vec![1e4; 1_000];
    // Without its source the plan cannot sum.
    assert_eq!(plan.loads(&pressures, T), Err(FluidError::PlanKeepsNoArcs));
    // One arc fewer, one body's arc moved to another body, a pore out of range: each a
    // typed error, not a load on the wrong stretch.
    let k = arcs.iter().position(|a| a.body == 3).unwrap();
    let mut fewer = arcs.clone();
    fewer.remove(k);
    let mut moved = arcs.clone();
    moved[k].body = 2;
    let mut far = arcs.clone();
    far[k].pore = 5_000;
    for changed in [fewer, moved, far] {
        let err = plan
            .loads_with_arcs(&ArcOwner::new(changed.clone()), &pressures, T)
            .unwrap_err();
        assert!(matches!(err, FluidError::ArcSourceChanged { .. }), "{err}");
        assert!(err.to_string().contains("rebuild the plan"), "{err}");
        let err = plan
            .fluid_stiffness_with_arcs(
                &ArcOwner::new(changed),
                &[1e-8; 1_000],
                &[false; 1_000],
                2e9,
                T,
            )
            .unwrap_err();
        assert!(matches!(err, FluidError::ArcSourceChanged { .. }), "{err}");
    }
    // A source that lists arcs out of body order is refused when the plan is built.
    let mut unordered = arcs.clone();
    let last = unordered.remove(k);
    unordered.push(last);
    let err = plan
        .rebuild_from_outline_arcs(
            &ArcOwner::new(unordered),
            centres.iter().copied(),
            closed.iter().copied(),
            &[],
            1_000,
        )
        .unwrap_err();
    assert!(
        matches!(err, FluidError::ArcsNotGroupedByBody { body: 3, .. }),
        "{err}"
    );
    assert_eq!(plan.arc_count(), 0);
    // The failed plan has no bodies, and reading it stays safe.
    let none = plan
        .fluid_stiffness_with_arcs(&ArcOwner::new(arcs), &[], &[], 2e9, T)
        .unwrap();
    assert!(none.per_body.is_empty());
}

#[test]
fn a_plan_in_outline_order_rejects_arcs_not_grouped_by_body() {
    let (shapes, mut arcs, closed) = gapped_bodies_in_outline_order(30, 53);
    let centres: Vec<DVec2> = shapes.iter().map(|s| s.centre()).collect();
    // Move one of body 3's arcs to the end, after the last body's.
    let k = arcs.iter().position(|a| a.body == 3).unwrap();
    let moved = arcs.remove(k);
    arcs.push(moved);
    let mut plan = LoadPlan::default();
    let err = plan
        .rebuild_in_outline_order(
            arcs.iter().copied(),
            centres.iter().copied(),
            closed.iter().copied(),
            &[],
            1_000,
        )
        .unwrap_err();
    assert!(
        matches!(
            err,
            FluidError::ArcsNotGroupedByBody {
                body: 3,
                previous: 29,
                ..
            }
        ),
        "{err}"
    );
    assert!(err.to_string().contains("grouped by body"), "{err}");
    assert!(plan.arcs().is_empty());
    // The general build takes the same arcs.
    plan.rebuild(
        arcs.iter().copied(),
        centres.iter().copied(),
        closed.iter().copied(),
        &[],
        1_000,
    )
    .unwrap();
}

#[test]
fn a_load_plan_rejects_bad_pressures_and_is_empty_after_a_failed_rebuild() {
    let (boundary, arcs) = covered_rectangle();
    let refs: Vec<DVec2> = boundary.iter().map(|s| 0.5 * (s.start + s.end)).collect();
    let mut plan = LoadPlan::default();
    plan.rebuild(
        arcs.iter().copied(),
        refs.iter().copied(),
        [false; 4],
        &boundary,
        7,
    )
    .unwrap();
    assert!(matches!(
        plan.loads(&[1e3; 6], T),
        Err(FluidError::LengthMismatch { .. })
    ));
    let mut nan = vec![1e3; 7];
    nan[4] = f64::NAN;
    assert!(matches!(
        plan.loads(&nan, T),
        Err(FluidError::InvalidPoreValue { pore: 4, .. })
    ));
    assert!(matches!(
        plan.loads(&[1e3; 7], 0.0),
        Err(FluidError::InvalidParameter { .. })
    ));
    // An arc naming pore 7 of 7: a typed error, and the plan keeps nothing of it.
    let mut bad = arcs.clone();
    bad[2].pore = 7;
    let err = plan
        .rebuild(bad, refs.iter().copied(), [false; 4], &boundary, 7)
        .unwrap_err();
    assert!(matches!(
        err,
        FluidError::ArcIndexOutOfRange {
            arc: 2,
            what: "pore",
            ..
        }
    ));
    assert!(plan.arcs().is_empty() && plan.reference_points().is_empty());
    assert!(plan.loads(&[], T).unwrap().is_empty());
}
