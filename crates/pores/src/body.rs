//! Naming the vertices of the contact graph: a [`Body`] is either a solid particle or a
//! ring segment, and internally both live in one index space ("nodes") where the
//! segments follow the particles: particle `i` is node `i`, segment `k` is node
//! `n_particles + k`.
//!
//! Invariant: a node index is valid when it is below `n_particles + n_segments`; the
//! conversion functions here are the only place the two spaces meet.

use std::fmt;

/// A vertex of the contact graph, as the caller names it.
///
/// `Particle(i)` is `particles[i]` of the slice given to the network; `Segment(k)` is the
/// ring segment from ring vertex `k` to ring vertex `k + 1` (cyclically).
#[derive(
    Clone, Copy, Debug, PartialEq, Eq, Hash, PartialOrd, Ord, serde::Serialize, serde::Deserialize,
)]
pub enum Body {
    /// A solid particle (disc or ellipse), by its index in the particle slice.
    Particle(u32),
    /// A ring segment, by its index along the ring (counter-clockwise).
    Segment(u32),
}

impl Body {
    /// `Body::Particle(index)`.
    #[inline]
    pub fn particle(index: usize) -> Self {
        Body::Particle(index as u32)
    }

    /// `Body::Segment(index)`.
    #[inline]
    pub fn segment(index: usize) -> Self {
        Body::Segment(index as u32)
    }

    /// `true` for a ring segment.
    #[inline]
    pub fn is_segment(self) -> bool {
        matches!(self, Body::Segment(_))
    }
}

impl fmt::Display for Body {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Body::Particle(i) => write!(f, "particle {i}"),
            Body::Segment(k) => write!(f, "ring segment {k}"),
        }
    }
}

/// Marker for "no index" in the flat arrays.
pub(crate) const NONE: u32 = u32::MAX;

/// The sizes of the two index spaces, and the conversions between them.
#[derive(Clone, Copy, Debug, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
pub(crate) struct NodeSpace {
    pub n_particles: u32,
    pub n_segments: u32,
}

impl NodeSpace {
    #[inline]
    pub fn n_nodes(self) -> usize {
        (self.n_particles + self.n_segments) as usize
    }

    #[inline]
    pub fn is_segment(self, node: u32) -> bool {
        node >= self.n_particles
    }

    /// Segment index of a segment node.
    #[inline]
    pub fn segment_of(self, node: u32) -> u32 {
        node - self.n_particles
    }

    #[inline]
    pub fn segment_node(self, k: u32) -> u32 {
        self.n_particles + k
    }

    /// The node of a body, or `None` when its index is out of range.
    #[inline]
    pub fn node_of(self, body: Body) -> Option<u32> {
        match body {
            Body::Particle(i) if i < self.n_particles => Some(i),
            Body::Segment(k) if k < self.n_segments => Some(self.n_particles + k),
            _ => None,
        }
    }

    #[inline]
    pub fn body_of(self, node: u32) -> Body {
        if node < self.n_particles {
            Body::Particle(node)
        } else {
            Body::Segment(node - self.n_particles)
        }
    }
}
