//! Contact of two shapes: normal, overlap, contact point and contact vectors, dispatched
//! to one file per pair of limiting cases (`disc_disc`, `segment_body`, `ellipse_ellipse`).
//!
//! Definition (SPEC §2): with `d = c_B − c_A`, the common-normal function
//! `g(φ) = h_A(u) + h_B(−u) − d·u`, `u = (cos φ, sin φ)`, is minimised over φ. The
//! overlap is `δ = min g` (negative: minus the gap, so one routine also serves a contact
//! skin), the normal is `u(φ*)` pointing from A to B, and the contact point is the midpoint
//! of A's support point along `u` and B's along `−u`. Contact vectors are
//! `l_A = x_c − c_A`, `l_B = x_c − c_B`. For two discs `δ = r_A + r_B − |d|` exactly.
//!
//! Invariants: `normal` is a unit vector; swapping A and B flips `normal`, keeps `overlap`
//! and `point`, and swaps the contact vectors; every result is invariant under rigid motions.

use glam::DVec2;

use crate::{Ellipse, GeometryError, ShapeKind, disc_disc, ellipse_ellipse, segment_body};

/// Geometry of one contact (or near-contact) between bodies A and B.
#[derive(Clone, Copy, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct Contact {
    /// Unit normal pointing from A towards B.
    pub normal: DVec2,
    /// Overlap δ along the normal (m); negative values are minus the gap.
    pub overlap: f64,
    /// Contact point: midpoint of the two support points.
    pub point: DVec2,
    /// Contact vector of A, `l_A = point − c_A`.
    pub lever_a: DVec2,
    /// Contact vector of B, `l_B = point − c_B`.
    pub lever_b: DVec2,
    /// Polar angle φ* of the normal (radians); pass it back as the warm-start hint of the
    /// next evaluation of the same pair.
    pub normal_angle: f64,
}

impl Contact {
    /// Build from the normal angle, overlap and the two support points.
    #[inline]
    pub(crate) fn from_support_points(
        a: &Ellipse,
        b: &Ellipse,
        normal_angle: f64,
        normal: DVec2,
        overlap: f64,
        support_a: DVec2,
        support_b: DVec2,
    ) -> Self {
        let point = 0.5 * (support_a + support_b);
        Self {
            normal,
            overlap,
            point,
            lever_a: point - a.centre(),
            lever_b: point - b.centre(),
            normal_angle,
        }
    }

    /// The same contact seen from B: normal flipped, contact vectors swapped.
    #[inline]
    pub fn swapped(self) -> Self {
        let angle = self.normal_angle + std::f64::consts::PI;
        Self {
            normal: -self.normal,
            overlap: self.overlap,
            point: self.point,
            lever_a: self.lever_b,
            lever_b: self.lever_a,
            normal_angle: if angle > std::f64::consts::PI {
                angle - std::f64::consts::TAU
            } else {
                angle
            },
        }
    }

    /// Unit tangent `t = n` rotated by +90° (the thesis' `t_i`).
    #[inline]
    pub fn tangent(&self) -> DVec2 {
        self.normal.perp()
    }
}

/// Contact geometry of `a` and `b`, with an optional warm-start `hint` (the previous
/// step's [`Contact::normal_angle`] for this pair).
///
/// Closed forms for disc–disc and segment–disc; segment–ellipse by comparing the face
/// and end-vertex candidates of the (kinked) segment support function; ellipse–ellipse
/// and disc–ellipse by safeguarded Newton on `g(φ)`. Always returns a contact, with
/// negative overlap when the shapes are apart.
///
/// # Errors
/// [`GeometryError::SegmentPair`] when both shapes are segments.
#[inline]
pub fn contact(a: &Ellipse, b: &Ellipse, hint: Option<f64>) -> Result<Contact, GeometryError> {
    match (a.kind(), b.kind()) {
        (ShapeKind::Disc, ShapeKind::Disc) => Ok(disc_disc::contact(a, b)),
        (ShapeKind::Segment, ShapeKind::Segment) => Err(GeometryError::SegmentPair),
        (ShapeKind::Segment, _) => Ok(segment_body::contact(a, b, hint)),
        (_, ShapeKind::Segment) => {
            let flipped = hint.map(|phi| phi + std::f64::consts::PI);
            Ok(segment_body::contact(b, a, flipped).swapped())
        }
        _ => Ok(ellipse_ellipse::contact(a, b, hint)),
    }
}
