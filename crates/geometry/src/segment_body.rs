//! Segment–disc and segment–ellipse pairs: contact by the segment's face or one of its
//! end vertices, and the crossings of a body's outline with a segment, clipped to it.
//!
//! A segment's support function `h_S(u) = n·c + a|u·e1|` has a kink at the face normals,
//! so Newton on `g` cannot be used there. Instead `g = max(g_0, g_1)` over the two end
//! vertices, whose minimum lies either at a face normal (where `g_0 = g_1`) or at a
//! vertex's own minimum; the smallest true `g` over these candidates is the answer. For a
//! disc both candidates reduce to the closest point of the segment to the centre.

use glam::DVec2;

use crate::ellipse_ellipse::{CommonNormal, ShapeForm};
use crate::{Contact, Ellipse, ShapeKind, angle};

/// Contact of segment `segment` (body A) with solid body `body` (body B).
#[inline]
pub(crate) fn contact(segment: &Ellipse, body: &Ellipse, hint: Option<f64>) -> Contact {
    debug_assert!(segment.is_segment() && !body.is_segment());
    if body.kind() == ShapeKind::Disc {
        disc_contact(segment, body)
    } else {
        ellipse_contact(segment, body, hint)
    }
}

/// Segment–ellipse contact (out of line, like the ellipse–ellipse one).
#[inline(never)]
fn ellipse_contact(segment: &Ellipse, body: &Ellipse, hint: Option<f64>) -> Contact {
    let (p0, p1) = segment.segment_end_points();
    let e1 = segment.major_axis();
    let half = segment.a();
    let form = ShapeForm::of(body);
    let separation = body.centre() - segment.centre();
    // True g(φ) for the segment–body pair.
    let true_g = |u: DVec2| half * u.dot(e1).abs() + form.extent(u) - separation.dot(u);

    // Candidates: the two face normals, then each end vertex's own minimum of g.
    let face = e1.perp();
    let mut best_u = face;
    let mut best_g = true_g(face);
    let mut best_vertex = None;
    if true_g(-face) < best_g {
        best_u = -face;
        best_g = true_g(-face);
    }
    for vertex in [p0, p1] {
        let problem = CommonNormal::new(None, form, body.centre() - vertex);
        let u = problem.minimise(hint).normal;
        let g = true_g(u);
        if g < best_g {
            (best_u, best_g, best_vertex) = (u, g, Some(vertex));
        }
    }
    let body_support = body.centre() - form.support_offset(best_u);
    // On a face contact the segment's support point is the point of its line straight
    // across from the body's support point; otherwise the winning end vertex.
    let segment_support = best_vertex.unwrap_or(body_support + best_g * best_u);
    Contact::from_support_points(
        segment,
        body,
        angle::atan2(best_u.y, best_u.x),
        best_u,
        best_g,
        segment_support,
        body_support,
    )
}

/// Segment–disc contact: the closest point of the segment to the disc centre.
#[inline]
fn disc_contact(segment: &Ellipse, disc: &Ellipse) -> Contact {
    let e1 = segment.major_axis();
    let offset = disc.centre() - segment.centre();
    let along = offset.dot(e1).clamp(-segment.a(), segment.a());
    let closest = segment.centre() + along * e1;
    let to_centre = disc.centre() - closest;
    let distance = to_centre.length();
    let (normal, normal_angle) = if distance > 0.0 {
        (
            to_centre * distance.recip(),
            angle::atan2(to_centre.y, to_centre.x),
        )
    } else {
        let face = e1.perp();
        (face, angle::atan2(face.y, face.x))
    };
    Contact::from_support_points(
        segment,
        disc,
        normal_angle,
        normal,
        disc.a() - distance,
        closest,
        disc.centre() - disc.a() * normal,
    )
}

/// Where a body's outline crosses a segment's line, clipped to the segment.
///
/// Positions are measured from `p0` towards `p1` (0 … L). `body_to_segment` is X(u→S), the
/// crossing with the larger position; `segment_to_body` is X(S→u), the smaller (SPEC §4).
/// A crossing beyond an end is replaced by that end point itself, bit for bit, and the
/// matching `covers_*` flag is set: the body then contains that end vertex.
#[derive(Clone, Copy, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct SegmentCrossings {
    /// X(u→S): crossing with the larger position along the segment (or `p1`).
    pub body_to_segment: DVec2,
    /// X(S→u): crossing with the smaller position along the segment (or `p0`).
    pub segment_to_body: DVec2,
    /// Position of `body_to_segment` from `p0` (m), clipped to `[0, L]`.
    pub position_high: f64,
    /// Position of `segment_to_body` from `p0` (m), clipped to `[0, L]`.
    pub position_low: f64,
    /// The body contains `p0` (the low crossing was clipped).
    pub covers_p0: bool,
    /// The body contains `p1` (the high crossing was clipped).
    pub covers_p1: bool,
}

/// Crossings of `body`'s outline with the segment `p0 → p1`, or `None` if the body's outline
/// does not reach the segment (its chord on the line misses `[p0, p1]`, or it only touches).
pub fn segment_crossings(p0: DVec2, p1: DVec2, body: &Ellipse) -> Option<SegmentCrossings> {
    let along = p1 - p0;
    let length = along.length();
    if length == 0.0 || body.is_segment() {
        return None;
    }
    let dir = along / length;
    // Line p0 + s·dir in the body's unit-circle frame: |P + s D|² = 1.
    let big_p = body.to_unit_frame(p0);
    let local_dir = body.to_body_frame(dir);
    let big_d = DVec2::new(local_dir.x / body.a(), local_dir.y / body.b());
    let qa = big_d.length_squared();
    let qb = big_p.dot(big_d);
    let qc = big_p.length_squared() - 1.0;
    let discriminant = qb * qb - qa * qc;
    if discriminant <= 0.0 {
        return None;
    }
    let root = discriminant.sqrt();
    // Stable pair of roots of qa s² + 2 qb s + qc = 0.
    let q = -(qb + root.copysign(qb));
    let (r1, r2) = if q != 0.0 {
        (q / qa, qc / q)
    } else {
        (-root / qa, root / qa)
    };
    let (low, high) = if r1 < r2 { (r1, r2) } else { (r2, r1) };
    if high <= 0.0 || low >= length {
        return None;
    }
    let covers_p0 = low <= 0.0;
    let covers_p1 = high >= length;
    let position_low = low.max(0.0);
    let position_high = high.min(length);
    Some(SegmentCrossings {
        body_to_segment: if covers_p1 {
            p1
        } else {
            p0 + position_high * dir
        },
        segment_to_body: if covers_p0 {
            p0
        } else {
            p0 + position_low * dir
        },
        position_high,
        position_low,
        covers_p0,
        covers_p1,
    })
}
