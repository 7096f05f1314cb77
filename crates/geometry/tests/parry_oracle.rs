//! `contact()` against parry2d-f64 0.31 as an independent oracle (SPEC §2).
//!
//! The oracle is parry's GJK/EPA (`contact_support_map_support_map`) on a wrapper type that
//! gives parry the ellipse's support map in its local frame. It shares no code with the
//! common-normal routine: EPA expands a polytope inside the configuration-space obstacle
//! A − B, and only ever asks for support points.
//!
//! What EPA can certify, and so what is asserted (numbers measured with these tests, see
//! `docs/geometry.md`):
//! - EPA stops when the best upper bound on the depth is within `100·ε` (absolute) of the
//!   current face, but reports the closest points of the face that produced the best upper
//!   bound, whose own distance can be a coarse lower bound (measured up to 4·10⁻⁸·b low). So
//!   EPA's *reported* depth is a lower bound, and the tight value is the CSO support along
//!   EPA's normal, `h_A(n) + h_B(−n)`, computed with parry's own support maps. Our overlap
//!   must lie in that bracket and agree with the upper end to 1e-9·b (measured ~1e-14·b).
//! - EPA's normal is accurate to ~√(8·100ε·b/ρ) ≈ 2·10⁻⁷ rad (the depth is flat in the
//!   angle), so the normal is checked to 1e-6 rad and the contact point to 1e-6·b.
//! - Its tolerances are absolute, so the oracle runs in units of the pair's smaller
//!   semi-minor axis: our routine runs at the physical scale (down to 0.1 mm grains) and
//!   the oracle on the same pair scaled to b = 1; the geometry is scale invariant.
//! - Separated pairs: GJK stops at a relative distance tolerance √(10ε) ≈ 4.7·10⁻⁸ and its
//!   normal is only good to ~10⁻⁴ rad, so gaps are also checked through EPA on both shapes
//!   inflated by a disc of radius r (`g_r(φ) = g(φ) + 2r` for every φ: same minimiser).

use std::f64::consts::PI;

use glam::DVec2;
use parry2d_f64::math::{Pose, Vector};
use parry2d_f64::query::contact::contact_support_map_support_map;
use parry2d_f64::query::gjk::CsoPoint;
use parry2d_f64::shape::{ConvexPolygon, Segment, SupportMap};
use poredem_geometry::{Contact, Ellipse, contact};
use proptest::prelude::*;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

/// An ellipse (or disc) centred at the origin of its local frame with its major axis on +x,
/// as parry sees it: only through its support map.
#[derive(Clone, Copy)]
struct LocalEllipse {
    a: f64,
    b: f64,
}

impl SupportMap for LocalEllipse {
    fn local_support_point(&self, dir: Vector) -> Vector {
        // argmax of dir·x over (x/a)² + (y/b)² ≤ 1: (a² dx, b² dy)/sqrt(a² dx² + b² dy²).
        let scaled = DVec2::new(self.a * self.a * dir.x, self.b * self.b * dir.y);
        let extent = (scaled.x * dir.x + scaled.y * dir.y).sqrt();
        if extent > 0.0 {
            scaled / extent
        } else {
            DVec2::ZERO
        }
    }
}

/// A shape grown by a disc of radius `radius` (Minkowski sum), so separated pairs
/// overlap and EPA, not GJK, answers.
struct Inflated<S> {
    shape: S,
    radius: f64,
}

impl<S: SupportMap> SupportMap for Inflated<S> {
    fn local_support_point(&self, dir: Vector) -> Vector {
        self.shape.local_support_point(dir) + self.radius * dir.normalize_or_zero()
    }
}

/// What the oracle says about a pair, in world coordinates and physical units.
#[derive(Debug)]
struct Oracle {
    /// EPA's normal, from A towards B.
    normal: DVec2,
    /// EPA's reported depth (−dist): a lower bound on the overlap.
    reported_overlap: f64,
    /// `h_A(n) + h_B(−n)` along EPA's normal from parry's support maps: an upper bound.
    overlap_along_normal: f64,
    /// Midpoint of parry's support points of A along n and of B along −n.
    point: DVec2,
}

/// The local support map of a shape of this crate, in units of `unit`.
enum LocalShape {
    Ellipse(LocalEllipse),
    Segment(Segment),
}

impl SupportMap for LocalShape {
    fn local_support_point(&self, dir: Vector) -> Vector {
        match self {
            Self::Ellipse(e) => e.local_support_point(dir),
            Self::Segment(s) => s.local_support_point(dir),
        }
    }
}

fn local_shape(e: &Ellipse, unit: f64) -> LocalShape {
    if e.is_segment() {
        LocalShape::Segment(Segment::new(
            DVec2::new(-e.a() / unit, 0.0),
            DVec2::new(e.a() / unit, 0.0),
        ))
    } else {
        LocalShape::Ellipse(LocalEllipse {
            a: e.a() / unit,
            b: e.b() / unit,
        })
    }
}

/// Parry's contact of `a` and `b`, run on the pair scaled by `1/unit`, with both shapes
/// inflated by `inflate·unit` (0: plain GJK/EPA).
fn oracle(a: &Ellipse, b: &Ellipse, unit: f64, inflate: f64) -> Option<Oracle> {
    let origin = a.centre();
    let pose_a = Pose::new(DVec2::ZERO, a.angle());
    let pose_b = Pose::new((b.centre() - origin) / unit, b.angle());
    let pos12 = pose_a.inv_mul(&pose_b);
    let g1 = Inflated {
        shape: local_shape(a, unit),
        radius: inflate,
    };
    let g2 = Inflated {
        shape: local_shape(b, unit),
        radius: inflate,
    };
    let c = contact_support_map_support_map(&pos12, &g1, &g2, 1e3)?;
    let n = c.normal1.normalize();
    let support = CsoPoint::from_shapes(&pos12, &g1, &g2, n);
    let depth = support.point.dot(n) - 2.0 * inflate;
    // Inflation moves both support points by ∓inflate·n: the midpoint stays. A segment's
    // support point along its face normal is any point of it (parry returns an end), but
    // at the common normal the two support points differ by exactly δ·n, so take the
    // solid body's and step δ/2 along the normal.
    let (p1, p2) = (support.orig1, support.orig2);
    let midpoint = if a.is_segment() {
        p2 + 0.5 * depth * n
    } else if b.is_segment() {
        p1 - 0.5 * depth * n
    } else {
        0.5 * (p1 + p2)
    };
    Some(Oracle {
        normal: pose_a.transform_vector(n),
        reported_overlap: (-c.dist - 2.0 * inflate) * unit,
        overlap_along_normal: depth * unit,
        point: origin + pose_a.transform_point(midpoint) * unit,
    })
}

/// Largest discrepancies of our contact against the oracle, in units of `unit` and rad.
#[derive(Debug, Default, Clone, Copy)]
struct Agreement {
    /// |δ − h(n_EPA)| / unit.
    overlap_vs_support: f64,
    /// (δ − δ_EPA) / unit; must be ≥ −tiny (EPA's reported depth is a lower bound).
    overlap_above_reported: f64,
    /// min over cases of (δ − δ_EPA)/unit, to check the lower bound.
    overlap_below_reported: f64,
    /// Angle between the normals (rad).
    normal: f64,
    /// |x_c − x_EPA| / unit.
    point: f64,
}

impl Agreement {
    fn add(&mut self, ours: &Contact, o: &Oracle, unit: f64) {
        self.overlap_vs_support = self
            .overlap_vs_support
            .max((ours.overlap - o.overlap_along_normal).abs() / unit);
        let above = (ours.overlap - o.reported_overlap) / unit;
        self.overlap_above_reported = self.overlap_above_reported.max(above);
        self.overlap_below_reported = self.overlap_below_reported.min(above);
        self.normal = self.normal.max(ours.normal.angle_to(o.normal).abs());
        self.point = self.point.max(ours.point.distance(o.point) / unit);
    }

    /// The tolerances EPA can certify (module docs).
    fn assert_within_epa_tolerance(&self, what: &str) {
        assert!(
            self.overlap_vs_support <= 1e-9
                && self.overlap_below_reported >= -1e-12
                && self.overlap_above_reported <= 1e-7
                && self.normal <= 1e-6
                && self.point <= 1e-6,
            "{what}: {self:?}"
        );
    }
}

/// Shape parameters `(b, aspect, angle)`; aspect 1 is a disc.
type ShapeParams = (f64, f64, f64);

/// Body A at the origin and body B placed along `direction` with overlap
/// `overlap_fraction·min(b_A, b_B)` (negative: a gap), all lengths times `scale`.
fn pair(
    a: ShapeParams,
    b: ShapeParams,
    direction: f64,
    overlap_fraction: f64,
    scale: f64,
) -> (Ellipse, Ellipse) {
    let first = Ellipse::new(DVec2::ZERO, a.2, scale * a.1 * a.0, scale * a.0).unwrap();
    let probe = Ellipse::new(
        DVec2::from_angle(direction) * 10.0 * scale,
        b.2,
        scale * b.1 * b.0,
        scale * b.0,
    )
    .unwrap();
    place(&first, &probe, overlap_fraction * scale * a.0.min(b.0))
}

/// Move `probe` along the common normal until its overlap with `first` is `overlap`.
fn place(first: &Ellipse, probe: &Ellipse, overlap: f64) -> (Ellipse, Ellipse) {
    let c0 = contact(first, probe, None).unwrap();
    let second = probe.with_pose(
        probe.centre() + (c0.overlap - overlap) * c0.normal,
        probe.angle(),
    );
    (*first, second)
}

/// The pair's length unit: the smaller semi-minor axis of the solid bodies.
fn unit_of(a: &Ellipse, b: &Ellipse) -> f64 {
    match (a.is_segment(), b.is_segment()) {
        (true, _) => b.b(),
        (_, true) => a.b(),
        _ => a.b().min(b.b()),
    }
}

fn compare(a: &Ellipse, b: &Ellipse, inflate: f64, agreement: &mut Agreement) {
    let unit = unit_of(a, b);
    let ours = contact(a, b, None).unwrap();
    let o = oracle(a, b, unit, inflate).expect("parry reports a contact");
    agreement.add(&ours, &o, unit);
}

fn random_shape(rng: &mut ChaCha8Rng, disc: bool) -> ShapeParams {
    let aspect = if disc {
        1.0
    } else {
        rng.random_range(1.0..3.0)
    };
    (
        rng.random_range(0.2..0.6),
        aspect,
        rng.random_range(-PI..PI),
    )
}

/// Deterministic sweep over many random pairs per class; prints the largest discrepancies
/// (quoted in docs/geometry.md) and asserts them.
#[test]
fn contact_agrees_with_parry_epa_over_random_pairs() {
    let mut rng = ChaCha8Rng::seed_from_u64(20_260_214);
    let classes: [(&str, bool, bool); 3] = [
        ("ellipse-ellipse", false, false),
        ("disc-ellipse", true, false),
        ("disc-disc", true, true),
    ];
    for (name, disc_a, disc_b) in classes {
        for (range_name, lo, hi) in [
            ("overlap 1e-3..0.2 b", 1e-3_f64, 0.2),
            ("overlap 1e-9..1e-6 b", 1e-9, 1e-6),
        ] {
            let mut agreement = Agreement::default();
            for _ in 0..1000 {
                let shape_a = random_shape(&mut rng, disc_a);
                let shape_b = random_shape(&mut rng, disc_b);
                let scale = 10f64.powf(rng.random_range(-4.0..0.0));
                let fraction = lo * (hi / lo).powf(rng.random_range(0.0..1.0));
                let (a, b) = pair(shape_a, shape_b, rng.random_range(-PI..PI), fraction, scale);
                compare(&a, &b, 0.0, &mut agreement);
                compare(&b, &a, 0.0, &mut agreement);
            }
            eprintln!("{name}, {range_name}: {agreement:?}");
            agreement.assert_within_epa_tolerance(name);
        }
    }
}

/// Separated pairs: raw GJK (loose: relative distance tolerance √(10ε)) and EPA on the pair
/// inflated by 0.25·b (tight). Our overlap is minus the gap; it must lie between GJK's
/// reported value and the CSO support along its normal.
#[test]
fn gaps_agree_with_parry_gjk_and_with_epa_on_inflated_shapes() {
    let mut rng = ChaCha8Rng::seed_from_u64(77);
    let mut gjk = Agreement::default();
    let mut inflated = Agreement::default();
    for _ in 0..1000 {
        let disc_a = rng.random_bool(0.3);
        let shape_a = random_shape(&mut rng, disc_a);
        let shape_b = random_shape(&mut rng, false);
        let scale = 10f64.powf(rng.random_range(-4.0..0.0));
        let fraction = -1e-9 * (0.2f64 / 1e-9).powf(rng.random_range(0.0..1.0));
        let (a, b) = pair(shape_a, shape_b, rng.random_range(-PI..PI), fraction, scale);
        compare(&a, &b, 0.0, &mut gjk);
        compare(&a, &b, 0.25, &mut inflated);
    }
    eprintln!("gaps 1e-9..0.2 b, GJK: {gjk:?}");
    eprintln!("gaps 1e-9..0.2 b, EPA on shapes inflated by 0.25 b: {inflated:?}");
    assert!(
        gjk.overlap_vs_support <= 1e-7
            && gjk.overlap_below_reported >= -1e-12
            && gjk.overlap_above_reported <= 1e-7
            && gjk.normal <= 1e-3,
        "GJK: {gjk:?}"
    );
    inflated.assert_within_epa_tolerance("inflated gaps");
}

/// Segments (ring walls) against discs and ellipses, face and end-vertex contacts, with
/// parry's own `Segment` support map on the oracle side.
#[test]
fn segment_contacts_agree_with_parry_epa() {
    let mut rng = ChaCha8Rng::seed_from_u64(5);
    let mut agreement = Agreement::default();
    for _ in 0..1000 {
        let disc = rng.random_bool(0.3);
        let shape = random_shape(&mut rng, disc);
        let scale = 10f64.powf(rng.random_range(-4.0..0.0));
        let half = scale * rng.random_range(0.3..3.0);
        let wall = Ellipse::new(DVec2::ZERO, rng.random_range(-PI..PI), half, 0.0).unwrap();
        // Aim at the face or past an end, so both kinds of contact occur.
        let along = rng.random_range(-1.5..1.5) * half;
        let (e1, e2) = wall.axes();
        let side = if rng.random_bool(0.5) { 1.0 } else { -1.0 };
        let probe = Ellipse::new(
            along * e1 + side * 10.0 * scale * e2,
            shape.2,
            scale * shape.1 * shape.0,
            scale * shape.0,
        )
        .unwrap();
        let fraction = 1e-6 * (0.2f64 / 1e-6).powf(rng.random_range(0.0..1.0));
        let (wall, body) = place(&wall, &probe, fraction * scale * shape.0);
        compare(&wall, &body, 0.0, &mut agreement);
        compare(&body, &wall, 0.0, &mut agreement);
    }
    eprintln!("segment-body, overlap 1e-6..0.2 b: {agreement:?}");
    agreement.assert_within_epa_tolerance("segment-body");
}

/// Overlaps from 1e-9·b to 0.1·b for aspects 1, 1.5 and 3, and exact grazing (δ = 0):
/// the oracle brackets our overlap, and our overlap is the one the pair was placed at.
#[test]
fn tiny_overlaps_and_grazing_contacts_agree_with_parry() {
    for aspect in [1.0, 1.5, 3.0] {
        let b_axis = 2e-4;
        let a = Ellipse::new(DVec2::new(1e-3, -2e-3), 0.3, aspect * b_axis, b_axis).unwrap();
        let probe = Ellipse::new(DVec2::new(3e-3, 1e-3), -1.0, aspect * b_axis, b_axis).unwrap();
        for exponent in 1..=9 {
            let delta = 10f64.powi(-exponent) * b_axis;
            let (a, b) = place(&a, &probe, delta);
            let ours = contact(&a, &b, None).unwrap();
            // Absolute rounding of g is ~ε·(a + b + |d|), i.e. ~1e-15·b here.
            assert!((ours.overlap - delta).abs() <= 1e-6 * delta + 1e-14 * b_axis);
            let mut agreement = Agreement::default();
            compare(&a, &b, 0.0, &mut agreement);
            compare(&a, &b, 0.25, &mut agreement);
            agreement.assert_within_epa_tolerance(&format!("aspect {aspect}, δ = 1e-{exponent} b"));
        }
        // Grazing: exactly touching (to rounding) and a 1e-9·b gap.
        for delta in [0.0, -1e-9 * b_axis] {
            let (a, b) = place(&a, &probe, delta);
            let ours = contact(&a, &b, None).unwrap();
            assert!((ours.overlap - delta).abs() <= 1e-14 * b_axis, "{ours:?}");
            let mut agreement = Agreement::default();
            compare(&a, &b, 0.25, &mut agreement);
            agreement.assert_within_epa_tolerance(&format!("aspect {aspect}, grazing {delta:e}"));
            // Plain GJK sees the pair touching: distance within its tolerance of zero.
            let o = oracle(&a, &b, b_axis, 0.0).expect("touching pairs are reported");
            assert!((o.reported_overlap - delta).abs() <= 1e-7 * b_axis, "{o:?}");
            assert!(ours.normal.angle_to(o.normal).abs() < 1e-3, "{o:?}");
        }
    }
}

fn shape_params() -> impl Strategy<Value = ShapeParams> {
    (0.2..0.6f64, prop_oneof![Just(1.0), 1.0..3.0f64], -PI..PI)
}

/// Vertices of `e`'s outline in its local frame (centre 0, major axis +x), scaled by 1/unit.
fn local_polygon(e: &Ellipse, unit: f64, vertices: usize) -> ConvexPolygon {
    let local = Ellipse::new(DVec2::ZERO, 0.0, e.a() / unit, e.b() / unit).unwrap();
    ConvexPolygon::from_convex_polyline_unmodified(local.polygonise(vertices))
        .expect("an ellipse outline is a convex polygon")
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(256))]

    #[test]
    fn ellipse_and_disc_contacts_agree_with_parry_epa(
        shape_a in shape_params(),
        shape_b in shape_params(),
        direction in -PI..PI,
        log_overlap in -9.0..-0.7f64,
        log_scale in -4.0..0.0f64,
    ) {
        let (a, b) = pair(shape_a, shape_b, direction, 10f64.powf(log_overlap), 10f64.powf(log_scale));
        let mut agreement = Agreement::default();
        compare(&a, &b, 0.0, &mut agreement);
        compare(&b, &a, 0.0, &mut agreement);
        agreement.assert_within_epa_tolerance("random pair");
    }
}

/// Vertices per polygonised outline. Inscribed polygons at evenly spaced anomalies are the
/// affine image of a regular N-gon, so each support function is low by at most
/// `a(1 − cos(π/N))`.
const POLYGON_VERTICES: usize = 16_384;

proptest! {
    #![proptest_config(ProptestConfig::with_cases(48))]

    /// On finely polygonised outlines the penetration depth δ_N parry converges to must satisfy
    /// δ − ε ≤ δ_N ≤ δ with ε = (a_A + a_B)(1 − cos(π/N)), and its normal (a face normal of
    /// the polygonal CSO, where g_N is least) is within √(2ε/g''), g'' ≥ b_A²/a_A + b_B²/a_B − δ,
    /// of ours: g(φ_N) − g(φ*) ≤ ε and g grows as g''Δφ²/2. For N = 16384 and aspect ≤ 3
    /// that bound is below 7·10⁻⁴ rad.
    #[test]
    fn ellipse_contacts_agree_with_parry_on_polygonised_outlines(
        shape_a in (0.2..0.6f64, 1.0..3.0f64, -PI..PI),
        shape_b in (0.2..0.6f64, 1.0..3.0f64, -PI..PI),
        direction in -PI..PI,
        log_overlap in -6.0..-0.7f64,
    ) {
        let (a, b) = pair(shape_a, shape_b, direction, 10f64.powf(log_overlap), 1e-3);
        let ours = contact(&a, &b, None).unwrap();
        let unit = a.b().min(b.b());
        let pose_a = Pose::new(DVec2::ZERO, a.angle());
        let pose_b = Pose::new((b.centre() - a.centre()) / unit, b.angle());
        let (poly_a, poly_b) = (
            local_polygon(&a, unit, POLYGON_VERTICES),
            local_polygon(&b, unit, POLYGON_VERTICES),
        );
        let c = parry2d_f64::query::contact(&pose_a, &poly_a, &pose_b, &poly_b, 1.0)
            .unwrap()
            .expect("overlapping polygons are in contact");
        // EPA's reported depth is the distance of the face that gave its best upper bound,
        // which can be a coarse face; the polygons' depth is within 100ε of the polygonal
        // CSO's support along EPA's normal (the upper bound it converged to).
        let pos12 = pose_a.inv_mul(&pose_b);
        let local_normal = pose_a.inverse_transform_vector(c.normal1);
        let overlap =
            CsoPoint::from_shapes(&pos12, &poly_a, &poly_b, local_normal).point.dot(local_normal) * unit;
        let epsilon = (a.a() + b.a()) * (1.0 - (PI / POLYGON_VERTICES as f64).cos());
        let rounding = 1e-12 * unit;
        prop_assert!(overlap <= ours.overlap + rounding, "δ_N {overlap:e} > δ {:e}", ours.overlap);
        prop_assert!(overlap >= ours.overlap - epsilon - rounding,
            "δ_N {overlap:e} < δ − ε = {:e}", ours.overlap - epsilon);
        let curvature = a.b() * a.b() / a.a() + b.b() * b.b() / b.a() - ours.overlap;
        let bound = (2.0 * epsilon / curvature).sqrt();
        prop_assert!(bound < 1e-3);
        let angle = ours.normal.angle_to(c.normal1).abs();
        prop_assert!(angle <= bound, "normal off by {angle:e} rad, bound {bound:e}");
    }
}
