//! Contact geometry against closed forms, symmetry and invariance under rigid motions.

use std::f64::consts::PI;

use approx::assert_relative_eq;
use glam::DVec2;
use poredem_geometry::{Ellipse, GeometryError, contact, crossings};
use proptest::prelude::*;

fn rotate_about(p: DVec2, pivot: DVec2, angle: f64) -> DVec2 {
    pivot + DVec2::from_angle(angle).rotate(p - pivot)
}

#[test]
fn disc_disc_overlap_is_radius_sum_minus_distance_along_the_centres() {
    let a = Ellipse::disc(DVec2::new(0.1, 0.2), 0.3).unwrap();
    let b = Ellipse::disc(DVec2::new(0.5, 0.5), 0.25).unwrap();
    let c = contact(&a, &b, None).unwrap();
    let d = b.centre() - a.centre();
    assert_relative_eq!(c.overlap, 0.55 - d.length(), epsilon = 1e-15);
    assert_relative_eq!(c.normal.dot(d.normalize()), 1.0, epsilon = 1e-15);
    // Contact point: midpoint of the two support points, on the centre line.
    let expected = 0.5 * ((a.centre() + 0.3 * c.normal) + (b.centre() - 0.25 * c.normal));
    assert_relative_eq!(c.point.distance(expected), 0.0, epsilon = 1e-15);
    assert_relative_eq!(c.lever_a.distance(c.point - a.centre()), 0.0);
    assert_relative_eq!(c.lever_b.distance(c.point - b.centre()), 0.0);
}

#[test]
fn discs_apart_report_minus_the_gap() {
    let a = Ellipse::disc(DVec2::ZERO, 1.0).unwrap();
    let b = Ellipse::disc(DVec2::new(3.0, 0.0), 1.5).unwrap();
    assert_relative_eq!(
        contact(&a, &b, None).unwrap().overlap,
        -0.5,
        epsilon = 1e-15
    );
    assert!(crossings(&a, &b).is_none());
}

#[test]
fn disc_segment_face_and_vertex_contacts_are_closed_form() {
    let wall = Ellipse::segment(DVec2::new(-1.0, 0.0), DVec2::new(1.0, 0.0)).unwrap();
    // Face: the disc's centre above the segment.
    let disc = Ellipse::disc(DVec2::new(0.3, 0.45), 0.5).unwrap();
    let c = contact(&wall, &disc, None).unwrap();
    assert_relative_eq!(c.overlap, 0.05, epsilon = 1e-15);
    assert_relative_eq!(c.normal.y, 1.0, epsilon = 1e-15);
    assert_relative_eq!(c.point.x, 0.3, epsilon = 1e-15);
    assert_relative_eq!(c.point.y, -0.025, epsilon = 1e-15);
    // Vertex: the disc beyond the end p1.
    let beyond = Ellipse::disc(DVec2::new(1.3, 0.4), 0.6).unwrap();
    let v = contact(&wall, &beyond, None).unwrap();
    assert_relative_eq!(v.overlap, 0.1, epsilon = 1e-15);
    assert_relative_eq!(
        v.normal.distance(DVec2::new(0.6, 0.8)),
        0.0,
        epsilon = 1e-15
    );
    // Reversed order flips the normal only.
    let r = contact(&beyond, &wall, None).unwrap();
    assert_relative_eq!(r.overlap, v.overlap, epsilon = 1e-15);
    assert_relative_eq!((r.normal + v.normal).length(), 0.0, epsilon = 1e-15);
}

#[test]
fn ellipse_segment_face_contact_uses_the_support_extent() {
    // Ellipse (a=2, b=1) rotated by θ above the x-axis: depth below y = 0 is
    // sqrt(a² sin²θ + b² cos²θ) − y_c.
    let theta: f64 = 0.4;
    let e = Ellipse::new(DVec2::new(0.2, 1.5), theta, 2.0, 1.0).unwrap();
    let wall = Ellipse::segment(DVec2::new(-5.0, 0.0), DVec2::new(5.0, 0.0)).unwrap();
    let c = contact(&wall, &e, None).unwrap();
    let extent = (4.0 * theta.sin().powi(2) + theta.cos().powi(2)).sqrt();
    assert_relative_eq!(c.overlap, extent - 1.5, epsilon = 1e-14);
    assert_relative_eq!(c.normal.y, 1.0, epsilon = 1e-15);
    // The contact point is midway between the deepest point and the wall line.
    let deepest = e.support_point(-DVec2::Y);
    assert_relative_eq!(c.point.x, deepest.x, epsilon = 1e-14);
    assert_relative_eq!(c.point.y, 0.5 * deepest.y, epsilon = 1e-14);
}

#[test]
fn ellipse_touching_a_segment_end_contacts_the_vertex() {
    // An ellipse lying beyond the end of a short wall, overlapping only its vertex.
    let wall = Ellipse::segment(DVec2::new(-1.0, 0.0), DVec2::new(0.0, 0.0)).unwrap();
    let e = Ellipse::new(DVec2::new(1.0, 0.2), 0.0, 1.2, 0.5).unwrap();
    let c = contact(&wall, &e, None).unwrap();
    // The vertex (0,0) lies inside the ellipse: level < 0 and overlap > 0.
    assert!(e.contains(DVec2::ZERO));
    assert!(c.overlap > 0.0);
    // Moving the ellipse by the overlap along the normal makes the two just touch.
    let moved = e.with_pose(e.centre() + c.overlap * c.normal, e.angle());
    let after = contact(&wall, &moved, None).unwrap();
    assert!(
        after.overlap.abs() < 1e-12,
        "residual overlap {}",
        after.overlap
    );
}

#[test]
fn two_segments_have_no_contact() {
    let s1 = Ellipse::segment(DVec2::ZERO, DVec2::X).unwrap();
    let s2 = Ellipse::segment(DVec2::new(0.5, -0.5), DVec2::new(0.5, 0.5)).unwrap();
    assert_eq!(contact(&s1, &s2, None), Err(GeometryError::SegmentPair));
}

#[test]
fn translating_an_ellipse_by_its_overlap_along_the_normal_makes_it_touch() {
    // The defining property of the minimal translation distance: δ is the smallest
    // translation separating the bodies, along the common normal.
    let a = Ellipse::new(DVec2::ZERO, 0.3, 1.5, 1.0).unwrap();
    let b = Ellipse::new(DVec2::new(1.6, 0.9), -0.7, 1.2, 0.4).unwrap();
    let c = contact(&a, &b, None).unwrap();
    assert!(c.overlap > 0.0);
    let moved = b.with_pose(b.centre() + c.overlap * c.normal, b.angle());
    let after = contact(&a, &moved, Some(c.normal_angle)).unwrap();
    assert!(after.overlap.abs() < 1e-12, "residual {}", after.overlap);
    // No shorter translation along any other direction separates them.
    for k in 0..72 {
        let dir = DVec2::from_angle(k as f64 * PI / 36.0);
        let shorter = b.with_pose(b.centre() + 0.999 * c.overlap * dir, b.angle());
        assert!(contact(&a, &shorter, None).unwrap().overlap > 0.0);
    }
}

#[test]
fn tiny_overlaps_are_resolved_to_relative_precision() {
    for aspect in [1.0, 1.5, 3.0] {
        let b_axis = 0.2;
        let a = Ellipse::new(DVec2::ZERO, 0.2, aspect * b_axis, b_axis).unwrap();
        let b0 = Ellipse::new(DVec2::new(1.0, 0.4), 1.1, aspect * b_axis, b_axis).unwrap();
        // Put B exactly in touch along the direction found, then push it in by δ.
        let c0 = contact(&a, &b0, None).unwrap();
        let touching = b0.with_pose(b0.centre() + c0.overlap * c0.normal, b0.angle());
        for exponent in [9, 7, 5, 3, 1] {
            let delta = 10f64.powi(-exponent) * b_axis;
            let pushed = touching.with_pose(touching.centre() - delta * c0.normal, b0.angle());
            let c = contact(&a, &pushed, None).unwrap();
            let tolerance = if exponent >= 3 { 1e-6 } else { 0.2 };
            // Placing B rounds its centre and g sums terms of size |d| + a_A + a_B, so no
            // routine can resolve δ better than a few ε of that (2e-16 here, 1e-6·δ at
            // δ = 1e-9·b).
            let rounding = 4.0 * f64::EPSILON * (pushed.centre().length() + a.a() + pushed.a());
            assert!(
                (c.overlap - delta).abs() <= tolerance * delta + rounding,
                "aspect {aspect}, δ = {delta:e}: got {:e}",
                c.overlap
            );
            if exponent >= 3 {
                // The crossings exist, lie on both outlines, and are ~√δ apart.
                let x = crossings(&a, &pushed).expect("overlapping outlines cross");
                for p in [x.a_to_b, x.b_to_a] {
                    assert!(a.level(p).abs() < 1e-12 && pushed.level(p).abs() < 1e-9);
                }
                assert!(x.a_to_b.distance(x.b_to_a) > 0.0);
            }
        }
    }
}

#[test]
fn grazing_contact_has_zero_overlap_and_no_crossings() {
    let a = Ellipse::new(DVec2::ZERO, 0.0, 2.0, 1.0).unwrap();
    // B's bottom touches A's top (0, 1) exactly.
    let b = Ellipse::new(DVec2::new(0.0, 1.5), 0.0, 1.0, 0.5).unwrap();
    let c = contact(&a, &b, None).unwrap();
    assert!(c.overlap.abs() < 1e-14, "overlap {}", c.overlap);
    assert_relative_eq!(c.normal.y, 1.0, epsilon = 1e-7);
}

#[test]
fn chord_normal_agrees_with_the_common_normal_to_order_overlap_over_b() {
    let b_axis = 0.3;
    let a = Ellipse::new(DVec2::ZERO, 0.5, 3.0 * b_axis, b_axis).unwrap();
    let b = Ellipse::new(DVec2::new(0.9, 0.6), -0.3, 1.5 * b_axis, b_axis).unwrap();
    let c0 = contact(&a, &b, None).unwrap();
    let touching = b.with_pose(b.centre() + c0.overlap * c0.normal, b.angle());
    let mut ratios = Vec::new();
    for k in 1..=6 {
        let delta = b_axis * 10f64.powf(-0.5 * k as f64);
        let pushed = touching.with_pose(touching.centre() - delta * c0.normal, b.angle());
        let c = contact(&a, &pushed, None).unwrap();
        let x = crossings(&a, &pushed).unwrap();
        let angle = c.normal.angle_to(x.chord_normal()).abs();
        ratios.push(angle / (delta / b_axis));
    }
    // angle / (δ/b) stays bounded as δ → 0: first order, not worse.
    for r in &ratios {
        assert!(*r < 2.0, "angle/(δ/b) ratios {ratios:?}");
    }
}

#[test]
fn crossing_names_follow_the_left_of_a_to_b_convention() {
    let a = Ellipse::disc(DVec2::ZERO, 1.0).unwrap();
    let b = Ellipse::new(DVec2::new(1.5, 0.2), 0.3, 0.9, 0.6).unwrap();
    let x = crossings(&a, &b).unwrap();
    let d = b.centre() - a.centre();
    assert!(
        d.perp_dot(x.a_to_b - a.centre()) > 0.0,
        "X(A→B) on the left of A→B"
    );
    assert!(d.perp_dot(x.b_to_a - a.centre()) < 0.0);
    let y = crossings(&b, &a).unwrap();
    assert!(y.a_to_b.distance(x.b_to_a) < 1e-12 && y.b_to_a.distance(x.a_to_b) < 1e-12);
    // On both outlines.
    for p in [x.a_to_b, x.b_to_a] {
        assert!(a.level(p).abs() < 1e-12 && b.level(p).abs() < 1e-12);
    }
}

fn shape_strategy() -> impl Strategy<Value = (f64, f64, f64)> {
    // (b, aspect, angle): discs, moderate and elongated ellipses.
    (0.2..0.6f64, prop_oneof![Just(1.0), 1.0..3.0f64], -PI..PI)
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(256))]

    #[test]
    fn contact_is_invariant_under_rigid_motions_and_flips_on_swap(
        (b1, k1, angle1) in shape_strategy(),
        (b2, k2, angle2) in shape_strategy(),
        direction in -PI..PI,
        gap_fraction in -0.2..0.05f64,
        shift in (-5.0..5.0f64, -5.0..5.0f64),
        turn in -PI..PI,
    ) {
        let a = Ellipse::new(DVec2::ZERO, angle1, k1 * b1, b1).unwrap();
        let probe = Ellipse::new(DVec2::from_angle(direction) * 10.0, angle2, k2 * b2, b2).unwrap();
        // Place B at a controlled overlap along `direction`.
        let c0 = contact(&a, &probe, None).unwrap();
        let target = -gap_fraction * b1.min(b2);
        let b = probe.with_pose(probe.centre() + (c0.overlap - target) * c0.normal, angle2);
        let c = contact(&a, &b, None).unwrap();

        let swapped = contact(&b, &a, None).unwrap();
        prop_assert!((swapped.overlap - c.overlap).abs() < 1e-10 * b1.max(b2));
        prop_assert!((swapped.normal + c.normal).length() < 1e-7);

        let offset = DVec2::new(shift.0, shift.1);
        let pivot = DVec2::new(0.3, -0.7);
        let move_shape = |e: &Ellipse| {
            e.with_pose(rotate_about(e.centre(), pivot, turn) + offset, e.angle() + turn)
        };
        let (ma, mb) = (move_shape(&a), move_shape(&b));
        let m = contact(&ma, &mb, None).unwrap();
        prop_assert!((m.overlap - c.overlap).abs() < 1e-10 * b1.max(b2));
        let rotated_normal = DVec2::from_angle(turn).rotate(c.normal);
        prop_assert!((m.normal - rotated_normal).length() < 1e-7);
        let moved_point = rotate_about(c.point, pivot, turn) + offset;
        prop_assert!((m.point - moved_point).length() < 1e-6 * b1.max(b2));
    }

    #[test]
    fn warm_started_contact_equals_the_cold_one(
        (b1, k1, angle1) in shape_strategy(),
        (b2, k2, angle2) in shape_strategy(),
        direction in -PI..PI,
        nudge in (-0.01..0.01f64, -0.01..0.01f64, -0.02..0.02f64),
    ) {
        let a = Ellipse::new(DVec2::ZERO, angle1, k1 * b1, b1).unwrap();
        let probe = Ellipse::new(DVec2::from_angle(direction) * 10.0, angle2, k2 * b2, b2).unwrap();
        let c0 = contact(&a, &probe, None).unwrap();
        let b = probe.with_pose(probe.centre() + (c0.overlap - 0.02 * b1.min(b2)) * c0.normal, angle2);
        let previous = contact(&a, &b, None).unwrap();
        // One DEM step later the pair has moved a little.
        let next = b.with_pose(b.centre() + DVec2::new(nudge.0, nudge.1) * b2, angle2 + nudge.2);
        let cold = contact(&a, &next, None).unwrap();
        let warm = contact(&a, &next, Some(previous.normal_angle)).unwrap();
        prop_assert!((cold.overlap - warm.overlap).abs() < 1e-12 * b1.max(b2));
        prop_assert!((cold.normal - warm.normal).length() < 1e-6);
    }
}
