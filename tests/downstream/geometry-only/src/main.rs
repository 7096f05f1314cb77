//! Uses `poredem-geometry` from another project, with nothing else of poredem, and checks
//! its answers against closed forms: the overlap of two discs is r₁ + r₂ − d along the line
//! of centres; their outlines cross on both circles; their lens has the circular-segment
//! area; an ellipse touching a disc along one of its axes overlaps by that semi-axis plus the
//! radius minus the distance; a uniform pore pressure on a disc's exposed arc pushes it
//! towards its neighbour with u·t·(chord); and bad shapes are typed errors, not panics.
//!
//! Prints one line per check and exits with a failure status at the first that fails.

use std::error::Error;
use std::f64::consts::FRAC_PI_2;
use std::process::ExitCode;

use glam::DVec2;
use poredem_geometry::{Ellipse, GeometryError, arc_pressure_load, contact, crossings, lens_area};

fn main() -> ExitCode {
    match run() {
        Ok(()) => {
            println!("geometry-only: every check passed");
            ExitCode::SUCCESS
        }
        Err(failure) => {
            eprintln!("geometry-only: FAILED: {failure}");
            ExitCode::FAILURE
        }
    }
}

fn run() -> Result<(), Box<dyn Error>> {
    two_discs()?;
    ellipse_and_disc_along_its_axes()?;
    bad_shapes_are_typed_errors()?;
    Ok(())
}

/// Two discs of radii r₁, r₂ with centres d apart along an oblique direction.
fn two_discs() -> Result<(), Box<dyn Error>> {
    let (r1, r2, d) = (1.0e-3, 0.6e-3, 1.5e-3); // m: overlap 0.1 mm
    let direction = DVec2::from_angle(0.7);
    let a = Ellipse::disc(DVec2::new(0.2e-3, -0.1e-3), r1)?;
    let b = Ellipse::disc(a.centre() + d * direction, r2)?;

    let c = contact(&a, &b, None)?;
    close(
        "disc-disc overlap = r1 + r2 - d (m)",
        c.overlap,
        r1 + r2 - d,
        1e-18,
    )?;
    close(
        "normal along the line of centres",
        (c.normal - direction).length(),
        0.0,
        1e-14,
    )?;
    // The contact point is the midpoint of A's support point c_A + r₁n and B's c_B − r₂n.
    let midpoint = a.centre() + 0.5 * (r1 + d - r2) * direction;
    close(
        "contact point (m)",
        (c.point - midpoint).length(),
        0.0,
        1e-18,
    )?;
    close(
        "lever arms differ by the branch vector (m)",
        (c.lever_a - c.lever_b - (b.centre() - a.centre())).length(),
        0.0,
        1e-18,
    )?;

    // Apart by a gap g, the same call returns the overlap −g (one routine for a contact skin).
    let gap = 0.05e-3;
    let b_apart = Ellipse::disc(a.centre() + (r1 + r2 + gap) * direction, r2)?;
    close(
        "disc-disc apart: overlap = -gap (m)",
        contact(&a, &b_apart, None)?.overlap,
        -gap,
        1e-18,
    )?;

    // Crossings: on both circles, X(A→B) on the left of A→B and X(B→A) on its right.
    let x = crossings(&a, &b).ok_or("overlapping discs have no crossings")?;
    for (name, p) in [("X(A->B)", x.a_to_b), ("X(B->A)", x.b_to_a)] {
        close(
            &format!("{name} on disc A (m)"),
            p.distance(a.centre()),
            r1,
            1e-18,
        )?;
        close(
            &format!("{name} on disc B (m)"),
            p.distance(b.centre()),
            r2,
            1e-18,
        )?;
    }
    let side = |p: DVec2| direction.perp_dot(p - a.centre());
    if !(side(x.a_to_b) > 0.0 && side(x.b_to_a) < 0.0) {
        return Err(format!("crossings on the wrong sides of A->B: {x:?}").into());
    }

    // Lens: the two circular segments cut off by the common chord (closed form).
    let along = (d * d + r1 * r1 - r2 * r2) / (2.0 * d); // chord's distance from c_A
    let half_chord = (r1 * r1 - along * along).sqrt();
    let segment = |r: f64, h: f64| r * r * (h / r).acos() - h * (r * r - h * h).sqrt();
    let lens = segment(r1, along) + segment(r2, d - along);
    let computed = lens_area(&a, &b).ok_or("overlapping discs have no lens")?;
    close("lens area (m^2)", computed, lens, 1e-12 * lens)?;

    // A uniform pore pressure u on A's exposed arc, counter-clockwise from X(A→B) to X(B→A):
    // the hidden part inside B carries none, so A is pushed towards B with u·t·(chord
    // length), and a disc's pressure passes through its centre (no torque).
    let (pressure, thickness) = (2.0e4, 0.44e-3); // Pa, m
    let load = arc_pressure_load(a.centre(), x.a_to_b, x.b_to_a, pressure, thickness);
    let expected = pressure * thickness * 2.0 * half_chord * direction;
    close(
        "pressure force on the exposed arc (N)",
        (load.force - expected).length(),
        0.0,
        1e-12 * expected.length(),
    )?;
    close("pressure torque on a disc (N m)", load.torque, 0.0, 1e-20)?;
    Ok(())
}

/// An ellipse (a = 0.3 mm, b = 0.2 mm, turned by 0.3 rad) and a disc centred on one of its
/// axes: by symmetry the normal is that axis and the overlap is semi-axis + r − distance.
fn ellipse_and_disc_along_its_axes() -> Result<(), Box<dyn Error>> {
    let (semi_major, semi_minor, angle, r) = (0.3e-3, 0.2e-3, 0.3, 0.2e-3);
    let grain = Ellipse::new(DVec2::new(1e-3, 2e-3), angle, semi_major, semi_minor)?;
    for (axis, semi_axis, distance) in [
        (DVec2::from_angle(angle), semi_major, 0.45e-3),
        (DVec2::from_angle(angle + FRAC_PI_2), semi_minor, 0.38e-3),
    ] {
        let disc = Ellipse::disc(grain.centre() + distance * axis, r)?;
        let c = contact(&grain, &disc, None)?;
        let overlap = semi_axis + r - distance;
        close(
            "ellipse-disc overlap on an axis (m)",
            c.overlap,
            overlap,
            1e-12 * overlap,
        )?;
        close(
            "ellipse-disc normal = the axis",
            (c.normal - axis).length(),
            0.0,
            1e-9,
        )?;
        // Warm start from the previous normal angle (the next DEM step): the same contact.
        let next = contact(&grain, &disc, Some(c.normal_angle))?;
        close("warm-started overlap (m)", next.overlap, c.overlap, 1e-15)?;
        // Seen from the disc, the same contact with the normal reversed.
        let reverse = contact(&disc, &grain, None)?;
        close(
            "overlap symmetric in A, B (m)",
            reverse.overlap,
            c.overlap,
            1e-12 * overlap,
        )?;
        close(
            "normal reverses with A, B",
            (reverse.normal + c.normal).length(),
            0.0,
            1e-9,
        )?;
    }
    Ok(())
}

fn bad_shapes_are_typed_errors() -> Result<(), Box<dyn Error>> {
    match Ellipse::new(DVec2::ZERO, 0.0, 1e-3, 2e-3) {
        Err(GeometryError::InvalidAxes { a, b }) if a == 1e-3 && b == 2e-3 => {
            println!("ok   b > a is GeometryError::InvalidAxes naming both");
        }
        other => return Err(format!("b > a: expected InvalidAxes, got {other:?}").into()),
    }
    match Ellipse::disc(DVec2::new(f64::NAN, 0.0), 1e-3) {
        Err(GeometryError::NonFinite { .. }) => {
            println!("ok   a NaN centre is GeometryError::NonFinite")
        }
        other => return Err(format!("NaN centre: expected NonFinite, got {other:?}").into()),
    }
    let wall = Ellipse::segment(DVec2::ZERO, DVec2::X)?;
    match contact(&wall, &wall, None) {
        Err(GeometryError::SegmentPair) => {
            println!("ok   segment-segment is GeometryError::SegmentPair")
        }
        other => return Err(format!("two segments: expected SegmentPair, got {other:?}").into()),
    }
    Ok(())
}

/// `Ok` when `got` is within `tolerance` of `expected`; prints the check either way.
fn close(what: &str, got: f64, expected: f64, tolerance: f64) -> Result<(), Box<dyn Error>> {
    if (got - expected).abs() <= tolerance {
        println!("ok   {what}: {got:e} (expected {expected:e})");
        Ok(())
    } else {
        Err(format!("{what}: got {got:e}, expected {expected:e} within {tolerance:e}").into())
    }
}
