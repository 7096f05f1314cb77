//! Disc–disc pairs in closed form: overlap `r_A + r_B − |d|`, normal along the centres,
//! and the two outline crossings from the radical line.
//!
//! Coincident centres have no defined normal; `+x` is used so the result stays finite.

use glam::DVec2;

use crate::{Contact, Crossings, Ellipse, angle};

/// Contact of two discs (both `a = b`).
#[inline]
pub(crate) fn contact(a: &Ellipse, b: &Ellipse) -> Contact {
    let (ra, rb) = (a.a(), b.a());
    let d = b.centre() - a.centre();
    let distance = d.length();
    // One reciprocal instead of two divisions; the angle from `d` itself so it does not
    // wait for the division.
    let (normal, normal_angle) = if distance > 0.0 {
        (d * distance.recip(), angle::atan2(d.y, d.x))
    } else {
        (DVec2::X, 0.0)
    };
    let overlap = ra + rb - distance;
    Contact::from_support_points(
        a,
        b,
        normal_angle,
        normal,
        overlap,
        a.centre() + ra * normal,
        b.centre() - rb * normal,
    )
}

/// Crossing points of two disc outlines, or `None` when they do not cross (apart, or one
/// inside the other).
#[inline]
pub(crate) fn crossings(a: &Ellipse, b: &Ellipse) -> Option<Crossings> {
    let (ra, rb) = (a.a(), b.a());
    let d = b.centre() - a.centre();
    let distance = d.length();
    if distance >= ra + rb || distance <= (ra - rb).abs() {
        return None;
    }
    let along = d / distance;
    // Distance x from A's centre to the chord and the chord's half-length sqrt(r_A² − x²).
    // r_A − x = δ (r_B + |d| − r_A) / (2|d|) with δ = r_A + r_B − |d| keeps full relative
    // precision for overlaps down to 1e-9 of the radius, where r_A − x would cancel.
    let overlap = ra + rb - distance;
    let depth_a = overlap * (rb + distance - ra) / (2.0 * distance);
    let x = ra - depth_a;
    let half_chord = (depth_a * (ra + x)).max(0.0).sqrt();
    let foot = a.centre() + x * along;
    let left = along.perp();
    Some(Crossings {
        a_to_b: foot + half_chord * left,
        b_to_a: foot - half_chord * left,
    })
}
