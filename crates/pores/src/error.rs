//! The crate's one error type. Every variant names the bodies, indices or values involved,
//! so a caller can find the offending particle or contact.

use crate::Body;

/// What is wrong with a ring given as vertices.
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
pub enum RingDefect {
    /// Fewer than three vertices.
    TooFewVertices,
    /// A vertex with a NaN or infinite coordinate.
    NonFiniteVertex,
    /// Two consecutive vertices coincide (a segment of zero length).
    ZeroLengthSegment,
    /// The vertices run clockwise (or enclose no area): the interior must be on the left.
    NotCounterClockwise,
    /// Two non-adjacent segments intersect.
    SelfIntersecting,
}

/// Errors from building or updating a pore network, and from transferring fluid.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum PoreError {
    /// A particle with a NaN or infinite centre, angle or semi-axis, semi-axes outside
    /// `a ≥ b > 0`, or semi-axes so large that the area `π a b` is not finite.
    #[error(
        "particle {particle}: {field} must be finite (and semi-axes a >= b > 0 with a finite area π a b); got {value}"
    )]
    InvalidParticle {
        /// Index of the particle.
        particle: u32,
        /// Which field is wrong (`"centre.x"`, `"angle"`, `"a"`, …).
        field: &'static str,
        /// The value found.
        value: f64,
    },
    /// The ring is not a simple counter-clockwise polygon.
    #[error(
        "ring: {defect:?} at segment {segment} (need >= 3 distinct vertices, counter-clockwise, non-self-intersecting)"
    )]
    InvalidRing {
        /// What is wrong.
        defect: RingDefect,
        /// The segment (or vertex) where it was found.
        segment: u32,
    },
    /// The particle slice or the ring changed size between steps.
    #[error("{what}: the network was built with {expected}, the update gives {found}")]
    SizeChanged {
        /// `"particles"` or `"ring vertices"`.
        what: &'static str,
        /// Size at build time.
        expected: usize,
        /// Size given now.
        found: usize,
    },
    /// A contact names a body index outside the particle slice or the ring.
    #[error(
        "contact names {body}, but there are {n_particles} particles and {n_segments} ring segments"
    )]
    UnknownBody {
        /// The body named.
        body: Body,
        /// Number of particles.
        n_particles: u32,
        /// Number of ring segments.
        n_segments: u32,
    },
    /// A contact of a body with itself.
    #[error("contact of {body} with itself")]
    SelfContact {
        /// The body.
        body: Body,
    },
    /// A contact between two ring segments: hinges are implicit and other segment pairs
    /// cannot touch.
    #[error(
        "contact between {a} and {b}: segments meet only at the ring's hinges, which are implicit"
    )]
    SegmentPair {
        /// First segment.
        a: Body,
        /// Second segment.
        b: Body,
    },
    /// The same contact listed twice, or an appeared contact that already exists.
    #[error("contact {a} – {b} is already present")]
    DuplicateContact {
        /// First body.
        a: Body,
        /// Second body.
        b: Body,
    },
    /// A vanished contact that is not in the network.
    #[error("contact {a} – {b} vanished but is not in the network")]
    UnknownContact {
        /// First body.
        a: Body,
        /// Second body.
        b: Body,
    },
    /// A contact between bodies whose outlines do not cross (apart, touching at one point,
    /// or one inside the other).
    #[error("contact {a} – {b}: the outlines do not cross (the bodies do not overlap)")]
    NoOverlap {
        /// First body.
        a: Body,
        /// Second body.
        b: Body,
    },
    /// Two curved outlines, at least one of them a proper ellipse, overlap deeper than
    /// [`crate::MAX_OVERLAP_RATIO`] of the smaller semi-minor axis: there they may cross
    /// in four points, and the construction (two crossing points per contact) is not
    /// defined. Disc–disc and particle–segment contacts cross in at most two points at
    /// any depth and are not limited.
    #[error(
        "contact {a} – {b}: overlap {overlap:e} m exceeds the allowed {limit:e} m ({ratio} of the smaller semi-minor axis), where an ellipse's outline may cross the other in four points",
        ratio = crate::MAX_OVERLAP_RATIO
    )]
    OverlapTooDeep {
        /// First body.
        a: Body,
        /// Second body.
        b: Body,
        /// The overlap depth δ (m): the minimum over directions of the two bodies'
        /// overlap along that direction, as [`poredem_geometry::contact`] computes it.
        overlap: f64,
        /// The largest overlap allowed for this pair (m).
        limit: f64,
    },
    /// A particle covers a ring vertex but has no contact with one of the two segments
    /// meeting there (the contact list is incomplete).
    #[error(
        "{particle} covers the end vertex of {segment} but has no contact with the adjoining {missing}"
    )]
    MissingVertexContact {
        /// The particle.
        particle: Body,
        /// The segment whose end vertex it covers.
        segment: Body,
        /// The adjoining segment it should also touch.
        missing: Body,
    },
    /// A crossing point of two outlines lies inside a third body: the pore construction
    /// is not defined there (more overlap than the method allows).
    #[error(
        "triple overlap of {a}, {b} and {c}: a crossing point of two outlines lies inside the third"
    )]
    TripleOverlap {
        /// The body where the overlap was found.
        a: Body,
        /// One neighbour.
        b: Body,
        /// The other neighbour.
        c: Body,
    },
    /// A floater or floating cluster lies in no pore (it overlaps bodies it has no contact
    /// with, lies inside another particle, or lies outside the ring).
    #[error(
        "{body} floats but lies in no pore (missing contacts, inside another particle, or outside the ring)"
    )]
    Unlocated {
        /// The floater, or a particle of the floating cluster.
        body: Body,
    },
    /// A face walk did not close within the bound (corrupted rotation system).
    #[error("face tracing from {from} -> {to} did not close within {bound} steps")]
    TracingFailed {
        /// Start half-edge's tail.
        from: Body,
        /// Start half-edge's head.
        to: Body,
        /// The bound that was exceeded.
        bound: usize,
    },
    /// An earlier update failed part-way; the network must be rebuilt with
    /// [`crate::PoreNetwork::build`].
    #[error("the network is unusable after a failed update; rebuild it")]
    NeedsRebuild,
    /// Fluid-transfer input of the wrong length.
    #[error("{what}: expected {expected} values, got {found}")]
    LengthMismatch {
        /// Which input.
        what: &'static str,
        /// Expected length.
        expected: usize,
        /// Length given.
        found: usize,
    },
    /// A NaN, infinite or negative value in fluid-transfer input.
    #[error("{what}[{index}] must be finite and >= 0; got {value}")]
    InvalidValue {
        /// Which input.
        what: &'static str,
        /// Index of the value.
        index: usize,
        /// The value.
        value: f64,
    },
    /// Two networks compared by [`crate::track_groups`] describe different sets of bodies.
    #[error(
        "the two networks have {old_particles} / {new_particles} particles and {old_segments} / {new_segments} ring segments"
    )]
    NetworksDiffer {
        /// Particles in the old network.
        old_particles: u32,
        /// Particles in the new network.
        new_particles: u32,
        /// Segments in the old network.
        old_segments: u32,
        /// Segments in the new network.
        new_segments: u32,
    },
}
