//! The crate's one error type. Every variant carries the values needed to act on it.

use glam::DVec2;

/// Errors from constructing shapes or evaluating geometry on them.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum GeometryError {
    /// Semi-axes outside `a ≥ b ≥ 0`, `a > 0`, both finite.
    #[error(
        "ellipse semi-axes must be finite with a > 0 and a >= b >= 0 (a disc has a = b, a segment b = 0); got a = {a}, b = {b}"
    )]
    InvalidAxes {
        /// Semi-major axis given.
        a: f64,
        /// Semi-minor axis given.
        b: f64,
    },
    /// A position, angle or other scalar input that is NaN or infinite.
    #[error("{quantity} must be finite; got {value}")]
    NonFinite {
        /// Which input was not finite.
        quantity: &'static str,
        /// Its value (one non-finite component).
        value: f64,
    },
    /// A segment whose two end points coincide.
    #[error("segment end points coincide at ({}, {}): a segment needs a positive length", point.x, point.y)]
    DegenerateSegment {
        /// The repeated end point.
        point: DVec2,
    },
    /// Two segments were given to a routine that needs at least one solid body.
    #[error(
        "contact between two segments is not defined: boundary segments only meet solid bodies (and each other at hinges)"
    )]
    SegmentPair,
    /// A broad-phase parameter outside its allowed range.
    #[error("broad phase: {parameter} must be {allowed}; got {value}")]
    InvalidBroadPhase {
        /// Parameter name.
        parameter: &'static str,
        /// Allowed range in words.
        allowed: &'static str,
        /// Value given.
        value: f64,
    },
}
