//! Sector areas and arc pressure loads against independent numerical integration.
//!
//! The closed forms of `sector.rs` and `pressure.rs` telescope when summed, so sums alone
//! cannot catch a wrong correction term; here every piece is compared with quadrature of
//! its defining integral (½∫r(θ)² dθ for sectors, −u·t∮n̂ ds for loads).

use std::f64::consts::{PI, TAU};

use glam::DVec2;
use poredem_geometry::{Ellipse, arc_pressure_load, sector_area_anomaly, sector_area_polar};
use proptest::prelude::*;

/// Composite Gauss–Legendre (5 points) of `f` over `[lo, hi]` in `pieces` panels.
fn integrate(f: impl Fn(f64) -> f64, lo: f64, hi: f64, pieces: usize) -> f64 {
    const NODES: [f64; 5] = [
        0.0,
        -0.538_469_310_105_683,
        0.538_469_310_105_683,
        -0.906_179_845_938_664,
        0.906_179_845_938_664,
    ];
    const WEIGHTS: [f64; 5] = [
        0.568_888_888_888_889,
        0.478_628_670_499_366,
        0.478_628_670_499_366,
        0.236_926_885_056_189,
        0.236_926_885_056_189,
    ];
    let h = (hi - lo) / pieces as f64;
    let mut total = 0.0;
    for k in 0..pieces {
        let mid = lo + (k as f64 + 0.5) * h;
        for (x, w) in NODES.iter().zip(WEIGHTS) {
            total += w * f(mid + 0.5 * h * x);
        }
    }
    0.5 * h * total
}

/// Polar radius of the ellipse at angle θ from its major axis.
fn polar_radius(a: f64, b: f64, theta: f64) -> f64 {
    a * b / ((b * theta.cos()).powi(2) + (a * theta.sin()).powi(2)).sqrt()
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(256))]

    /// The polar-angle form equals ½∫r² dθ for any unwrapped span, including spans beyond
    /// a full turn and reversed spans (negative area), where thesis eq 3.35 fails.
    #[test]
    fn polar_sector_equals_the_integral_of_half_r_squared(
        b in 0.1..1.0f64,
        aspect in 1.0..4.0f64,
        theta1 in -7.0..7.0f64,
        span in -8.0..8.0f64,
    ) {
        let a = aspect * b;
        let theta2 = theta1 + span;
        let quadrature = integrate(|t| 0.5 * polar_radius(a, b, t).powi(2), theta1, theta2, 400);
        let closed = sector_area_polar(a, b, theta1, theta2);
        prop_assert!((closed - quadrature).abs() <= 1e-12 * a * b, "{closed} vs {quadrature}");
    }

    /// Sectors over any partition of a full turn, starting anywhere, add up to π a b; and
    /// each piece is the anomaly form (ab/2)Δt of the same span.
    #[test]
    fn sectors_around_a_full_turn_sum_to_pi_a_b(
        b in 0.1..1.0f64,
        aspect in 1.0..4.0f64,
        start in -PI..PI,
        cuts in prop::collection::vec(0.0..1.0f64, 1..20),
    ) {
        let a = aspect * b;
        let mut fractions = cuts;
        fractions.push(0.0);
        fractions.push(1.0);
        fractions.sort_by(f64::total_cmp);
        let mut total = 0.0;
        for pair in fractions.windows(2) {
            let (t1, t2) = (start + TAU * pair[0], start + TAU * pair[1]);
            // Anomaly t ↔ polar angle θ: tan θ = (b/a) tan t, unwrapped to follow t.
            let polar = |t: f64| {
                let theta = (b * t.sin()).atan2(a * t.cos());
                theta + TAU * ((t - theta) / TAU).round()
            };
            let piece = sector_area_polar(a, b, polar(t1), polar(t2));
            prop_assert!((piece - sector_area_anomaly(a, b, t1, t2)).abs() <= 1e-13 * a * b);
            total += piece;
        }
        prop_assert!((total - PI * a * b).abs() <= 1e-13 * a * b, "{total} vs {}", PI * a * b);
    }

    /// The arc load of a uniform pressure equals −u·t ∫ n̂ ds (force) and
    /// −u·t ∫ (x − c) × n̂ ds (torque) along the actual ellipse arc, and the loads of arcs
    /// that close the outline cancel.
    #[test]
    fn arc_load_equals_the_integrated_pressure_and_vanishes_on_a_closed_outline(
        b in 0.1..1.0f64,
        aspect in 1.0..4.0f64,
        angle in -PI..PI,
        centre in (-2.0..2.0f64, -2.0..2.0f64),
        reference in (-0.5..0.5f64, -0.5..0.5f64),
        cuts in prop::collection::vec(0.0..TAU, 1..8),
        pressure in -1e5..1e5f64,
    ) {
        let body = Ellipse::new(DVec2::new(centre.0, centre.1), angle, aspect * b, b).unwrap();
        // Torque about an arbitrary reference point, not only the centre.
        let pivot = body.centre() + DVec2::new(reference.0, reference.1);
        let thickness = 0.01;
        let mut anomalies = cuts;
        anomalies.sort_by(f64::total_cmp);
        let first = anomalies[0];
        anomalies.push(first + TAU);
        let (mut force, mut torque) = (DVec2::ZERO, 0.0);
        for pair in anomalies.windows(2) {
            let (t1, t2) = (pair[0], pair[1]);
            let load = arc_pressure_load(pivot, body.outline_point(t1), body.outline_point(t2), pressure, thickness);
            // n̂ ds = outline_normal(t) dt: the outward normal (b cos t e1 + a sin t e2) has
            // length |dp/dt|, so it is the unit normal times the arc-length element.
            let fx = integrate(|t| -pressure * thickness * body.outline_normal(t).x, t1, t2, 64);
            let fy = integrate(|t| -pressure * thickness * body.outline_normal(t).y, t1, t2, 64);
            let tz = integrate(
                |t| -pressure * thickness * (body.outline_point(t) - pivot).perp_dot(body.outline_normal(t)),
                t1, t2, 64,
            );
            let scale = pressure.abs() * thickness * aspect * b;
            prop_assert!((load.force - DVec2::new(fx, fy)).length() <= 1e-12 * scale);
            prop_assert!((load.torque - tz).abs() <= 1e-12 * scale * aspect * b);
            force += load.force;
            torque += load.torque;
        }
        let scale = pressure.abs() * thickness * aspect * b;
        prop_assert!(force.length() <= 1e-13 * scale, "net force {force}");
        prop_assert!(torque.abs() <= 1e-13 * scale * aspect * b, "net torque {torque}");
    }
}

#[test]
fn a_positive_pressure_on_the_upper_half_of_an_ellipse_pushes_it_down() {
    // Fluid above the body (compression positive) pushes it away from the pore: −y.
    let body = Ellipse::new(DVec2::ZERO, 0.0, 2.0, 1.0).unwrap();
    let load = arc_pressure_load(
        body.centre(),
        body.outline_point(0.0),
        body.outline_point(PI),
        1e3,
        0.1,
    );
    // Projected width 2a = 4: force = u·t·2a downwards, no torque by symmetry.
    assert!((load.force - DVec2::new(0.0, -1e3 * 0.1 * 4.0)).length() < 1e-10);
    assert!(load.torque.abs() < 1e-10);
}
