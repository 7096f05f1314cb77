//! Crossing points of two overlapping outlines, named by the pore-network convention:
//! X(A→B) is the counter-clockwise end (about A) of the arc of A's outline that lies inside
//! B; it lies on the left of the direction A → B. X(B→A) is the other one.
//!
//! These points are where a pore's boundary passes from one body to the next, so they
//! feed exact pore areas and the pressure arcs. Dispatch: closed form for two discs, the
//! clipped line–ellipse solution when one body is a segment, and bracketed roots of a
//! trigonometric polynomial otherwise (SPEC §2). Robust for overlaps from 1e-9·b to 0.1·b.

use glam::DVec2;

use crate::{Ellipse, ShapeKind, disc_disc, ellipse_ellipse, segment_crossings};

/// The two crossing points of two overlapping outlines.
#[derive(Clone, Copy, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct Crossings {
    /// X(A→B): counter-clockwise end, about A, of A's arc inside B.
    pub a_to_b: DVec2,
    /// X(B→A): counter-clockwise end, about B, of B's arc inside A.
    pub b_to_a: DVec2,
}

impl Crossings {
    /// The same crossings named from B's side.
    #[inline]
    pub fn swapped(self) -> Self {
        Self {
            a_to_b: self.b_to_a,
            b_to_a: self.a_to_b,
        }
    }

    /// Unit normal of the chord, pointing from A's side to B's side (the "chord
    /// construction" normal; it agrees with the common normal to O(δ/b)).
    #[inline]
    pub fn chord_normal(&self) -> DVec2 {
        // X(A→B) is on the left of A→B, so the chord X(B→A) → X(A→B) points left of the
        // normal, and the normal is that chord turned by −90°.
        let chord = self.a_to_b - self.b_to_a;
        DVec2::new(chord.y, -chord.x).normalize()
    }

    /// Chord midpoint (the "chord construction" contact point).
    #[inline]
    pub fn chord_midpoint(&self) -> DVec2 {
        0.5 * (self.a_to_b + self.b_to_a)
    }
}

/// Crossings of the outlines of `a` and `b`, or `None` when they do not cross. A segment's
/// crossings are clipped to it (see [`segment_crossings`]); two segments never cross here.
#[inline]
pub fn crossings(a: &Ellipse, b: &Ellipse) -> Option<Crossings> {
    // The disc pair, the common case of a packing's pore network, inlined into the
    // caller's loop over contacts; the other pairs behind one call.
    if a.kind() == ShapeKind::Disc && b.kind() == ShapeKind::Disc {
        return disc_disc::crossings(a, b);
    }
    crossings_other_than_two_discs(a, b)
}

/// [`crossings`] of a pair that is not two discs.
#[inline(never)]
fn crossings_other_than_two_discs(a: &Ellipse, b: &Ellipse) -> Option<Crossings> {
    match (a.kind(), b.kind()) {
        (ShapeKind::Disc, ShapeKind::Disc) => disc_disc::crossings(a, b),
        (ShapeKind::Segment, ShapeKind::Segment) => None,
        (ShapeKind::Segment, _) => {
            let (p0, p1) = a.segment_end_points();
            segment_crossings(p0, p1, b).map(|x| Crossings {
                a_to_b: x.segment_to_body,
                b_to_a: x.body_to_segment,
            })
        }
        (_, ShapeKind::Segment) => crossings(b, a).map(Crossings::swapped),
        _ => ellipse_ellipse::crossings(a, b),
    }
}
