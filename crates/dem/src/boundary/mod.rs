//! Boundaries: walls made of straight segments, and the [`Boundary`] trait through which
//! the step moves them.
//!
//! A boundary owns a [`WallSet`] — exact vertex positions and velocities, segments as
//! vertex pairs, one friction coefficient — and decides how it moves from the
//! [`BoundaryReading`] the step hands it (total stress, force on each segment). The step
//! itself knows nothing of servo modes: a new kind of boundary (a rectangle with fixed
//! side walls and a loaded platen, the [`Oedometer`]) is a new type implementing
//! [`Boundary`], not a new branch in the step.
//!
//! Invariants of a [`WallSet`]: segments have positive length; for a closed polygon the
//! vertices run counter-clockwise, segment `k` goes from vertex `k` to vertex `k + 1`
//! (mod n) and the interior is on its left, which is the geometry crate's inner side of a
//! segment; consecutive segments share their vertex exactly (hinges). Velocities vary
//! linearly along a segment between its two vertices.

mod fixed;
mod oedometer;
mod ring;

pub use fixed::FixedWalls;
pub use oedometer::{
    OEDOMETER_BOTTOM, OEDOMETER_LEFT, OEDOMETER_PLATEN, OEDOMETER_RIGHT, Oedometer, PlatenControl,
};
pub use ring::{AntiWindup, Ring, RingControl, RingStrain, ServoSettings, THESIS_RING_SEGMENTS};

use glam::DVec2;
use poredem_geometry::Ellipse;

use crate::{DemError, Tensor2};

/// Straight wall segments with exact vertices, velocities and a friction coefficient.
#[derive(Clone, Debug, serde::Serialize, serde::Deserialize)]
pub struct WallSet {
    vertices: Vec<DVec2>,
    velocities: Vec<DVec2>,
    segments: Vec<[u32; 2]>,
    closed: bool,
    friction: f64,
    shapes: Vec<Ellipse>,
    directions: Vec<DVec2>,
}

impl WallSet {
    /// A closed polygon through `vertices` in counter-clockwise order (segment `k` from
    /// vertex `k` to `k + 1`, the last back to vertex 0), at rest.
    ///
    /// # Errors
    /// [`DemError::InvalidBoundary`] for fewer than three vertices, a zero-length segment,
    /// non-finite points or a clockwise (negative-area) polygon; [`DemError::InvalidParameter`]
    /// for a negative friction.
    pub fn closed_polygon(vertices: Vec<DVec2>, friction: f64) -> Result<Self, DemError> {
        let n = vertices.len();
        if n < 3 {
            return Err(DemError::InvalidBoundary {
                field: "boundary.vertices",
                reason: format!("a closed polygon needs at least 3 vertices; got {n}"),
            });
        }
        let segments = (0..n).map(|k| [k as u32, ((k + 1) % n) as u32]).collect();
        let walls = Self::from_parts(vertices, segments, true, friction)?;
        let area = walls.signed_area();
        if area <= 0.0 {
            return Err(DemError::InvalidBoundary {
                field: "boundary.vertices",
                reason: format!(
                    "vertices must run counter-clockwise (interior on the left); signed area is {area} m²"
                ),
            });
        }
        Ok(walls)
    }

    /// No walls at all (free bodies; two-body tests).
    pub fn empty() -> Self {
        Self {
            vertices: Vec::new(),
            velocities: Vec::new(),
            segments: Vec::new(),
            closed: false,
            friction: 0.0,
            shapes: Vec::new(),
            directions: Vec::new(),
        }
    }

    /// Independent segments `(p0, p1)`, each with its own two vertices, at rest; the inner
    /// (contact) side of each is the left of `p0 → p1`. Not closed: no enclosed area.
    ///
    /// # Errors
    /// As [`WallSet::closed_polygon`], without the orientation check.
    pub fn open_segments(segments: &[(DVec2, DVec2)], friction: f64) -> Result<Self, DemError> {
        if segments.is_empty() {
            return Err(DemError::InvalidBoundary {
                field: "boundary.segments",
                reason: "at least one segment is needed".into(),
            });
        }
        let vertices = segments.iter().flat_map(|&(p0, p1)| [p0, p1]).collect();
        let pairs = (0..segments.len())
            .map(|k| [2 * k as u32, 2 * k as u32 + 1])
            .collect();
        Self::from_parts(vertices, pairs, false, friction)
    }

    /// Vertices and explicit segments (vertex pairs); `closed` makes the vertex list,
    /// in order, a polygon for the area and centroid (coincident consecutive vertices add
    /// nothing), whether or not every consecutive pair is a segment.
    pub(crate) fn from_parts(
        vertices: Vec<DVec2>,
        segments: Vec<[u32; 2]>,
        closed: bool,
        friction: f64,
    ) -> Result<Self, DemError> {
        crate::params::check_non_negative("boundary.friction", friction)?;
        if let Some(p) = vertices.iter().find(|p| !p.is_finite()) {
            return Err(DemError::InvalidBoundary {
                field: "boundary.vertices",
                reason: format!("vertex ({}, {}) is not finite", p.x, p.y),
            });
        }
        let mut walls = Self {
            velocities: vec![DVec2::ZERO; vertices.len()],
            vertices,
            segments,
            closed,
            friction,
            shapes: Vec::new(),
            directions: Vec::new(),
        };
        walls.rebuild_shapes()?;
        Ok(walls)
    }

    fn rebuild_shapes(&mut self) -> Result<(), DemError> {
        self.shapes.clear();
        self.directions.clear();
        for (k, &[v0, v1]) in self.segments.iter().enumerate() {
            let (p0, p1) = (self.vertices[v0 as usize], self.vertices[v1 as usize]);
            let shape = Ellipse::segment(p0, p1).map_err(|_| DemError::InvalidBoundary {
                field: "boundary.vertices",
                reason: format!("segment {k} has zero length at ({}, {})", p0.x, p0.y),
            })?;
            self.shapes.push(shape);
            self.directions.push((p1 - p0) / (2.0 * shape.a()));
        }
        Ok(())
    }

    /// Move the vertices and set their velocities (same length as before). Shapes are
    /// rebuilt from the new vertices.
    ///
    /// # Errors
    /// [`DemError::InvalidBoundary`] if a segment collapses to zero length or a vertex is
    /// not finite; the wall set is unchanged then.
    pub fn set_vertices(
        &mut self,
        vertices: &[DVec2],
        velocities: &[DVec2],
    ) -> Result<(), DemError> {
        if vertices.len() != self.vertices.len() || velocities.len() != self.vertices.len() {
            return Err(DemError::InvalidBoundary {
                field: "boundary.vertices",
                reason: format!(
                    "expected {} vertices and velocities; got {} and {}",
                    self.vertices.len(),
                    vertices.len(),
                    velocities.len()
                ),
            });
        }
        if let Some(p) = vertices.iter().chain(velocities).find(|p| !p.is_finite()) {
            return Err(DemError::InvalidBoundary {
                field: "boundary.vertices",
                reason: format!("vertex or velocity ({}, {}) is not finite", p.x, p.y),
            });
        }
        let old = std::mem::replace(&mut self.vertices, vertices.to_vec());
        if let Err(e) = self.rebuild_shapes() {
            self.vertices = old;
            self.rebuild_shapes()?;
            return Err(e);
        }
        self.velocities.copy_from_slice(velocities);
        Ok(())
    }

    /// Exact vertex positions (m). For a closed polygon: counter-clockwise, segment `k` from
    /// vertex `k` to vertex `k + 1` (mod n).
    #[inline]
    pub fn vertices(&self) -> &[DVec2] {
        &self.vertices
    }

    /// Vertex velocities (m/s) over the current step.
    #[inline]
    pub fn velocities(&self) -> &[DVec2] {
        &self.velocities
    }

    /// Segments as `[start vertex, end vertex]`.
    #[inline]
    pub fn segments(&self) -> &[[u32; 2]] {
        &self.segments
    }

    /// Number of segments.
    #[inline]
    pub fn segment_count(&self) -> usize {
        self.segments.len()
    }

    /// `true` for a closed polygon (consecutive segments hinged).
    #[inline]
    pub fn is_closed(&self) -> bool {
        self.closed
    }

    /// Wall friction coefficient μ (a contact uses the smaller of it and the particle's).
    #[inline]
    pub fn friction(&self) -> f64 {
        self.friction
    }

    /// Set the wall friction coefficient.
    ///
    /// # Errors
    /// [`DemError::InvalidParameter`] naming `boundary.friction` when negative.
    pub fn set_friction(&mut self, friction: f64) -> Result<(), DemError> {
        crate::params::check_non_negative("boundary.friction", friction)?;
        self.friction = friction;
        Ok(())
    }

    /// Segment `k` as a geometry-crate segment (`b = 0`), inner side on the left.
    #[inline]
    pub fn shape(&self, k: usize) -> &Ellipse {
        &self.shapes[k]
    }

    /// Unit direction `(p1 − p0)/|p1 − p0|` of segment `k` (its inner side is on the left).
    #[inline]
    pub fn direction(&self, k: usize) -> DVec2 {
        self.directions[k]
    }

    /// All segment shapes.
    #[inline]
    pub fn shapes(&self) -> &[Ellipse] {
        &self.shapes
    }

    /// End points `(p0, p1)` of segment `k`, the exact vertices.
    #[inline]
    pub fn segment_end_points(&self, k: usize) -> (DVec2, DVec2) {
        let [v0, v1] = self.segments[k];
        (self.vertices[v0 as usize], self.vertices[v1 as usize])
    }

    /// Velocity of the wall material at `point` on segment `k`, interpolated linearly
    /// between the two vertex velocities (exact for affine and rigid motions).
    #[inline]
    pub fn velocity_at(&self, k: usize, point: DVec2) -> DVec2 {
        let [v0, v1] = self.segments[k];
        let (p0, p1) = (self.vertices[v0 as usize], self.vertices[v1 as usize]);
        let along = p1 - p0;
        let s = ((point - p0).dot(along) / along.length_squared()).clamp(0.0, 1.0);
        let (u0, u1) = (self.velocities[v0 as usize], self.velocities[v1 as usize]);
        u0 + s * (u1 - u0)
    }

    /// Shoelace signed area of the closed polygon (m²); 0 for open walls.
    pub fn signed_area(&self) -> f64 {
        if !self.closed {
            return 0.0;
        }
        let n = self.vertices.len();
        0.5 * (0..n)
            .map(|k| self.vertices[k].perp_dot(self.vertices[(k + 1) % n]))
            .sum::<f64>()
    }

    /// Area enclosed by a closed polygon (m²), `None` for open walls.
    pub fn enclosed_area(&self) -> Option<f64> {
        self.closed.then(|| self.signed_area())
    }

    /// Area centroid of a closed polygon; for open walls the mean of the vertices.
    pub fn centroid(&self) -> DVec2 {
        let n = self.vertices.len();
        if self.closed {
            let mut sum = DVec2::ZERO;
            let mut twice_area = 0.0;
            for k in 0..n {
                let (p, q) = (self.vertices[k], self.vertices[(k + 1) % n]);
                let cross = p.perp_dot(q);
                twice_area += cross;
                sum += cross * (p + q);
            }
            if twice_area != 0.0 {
                return sum / (3.0 * twice_area);
            }
        }
        if n == 0 {
            return DVec2::ZERO;
        }
        self.vertices.iter().copied().sum::<DVec2>() / n as f64
    }
}

/// What the step measured on the walls this step, handed to [`Boundary::advance`].
#[derive(Clone, Copy, Debug)]
pub struct BoundaryReading<'a> {
    /// Total boundary stress `σ_ij = (1/(A t)) Σ_β f_i^β r_j^β` (eq 2.12), compression
    /// positive, from contact forces and external (pore-pressure) loads on the walls, with
    /// `r` measured from the polygon's centroid. Zero for open walls.
    pub total_stress: Tensor2,
    /// Force on each segment from the particles and external loads (N).
    pub segment_forces: &'a [DVec2],
    /// Enclosed area (m²), 0 for open walls.
    pub area: f64,
    /// Slice thickness `t` (m): a stress on a wall is its force / (length · t).
    pub thickness: f64,
}

/// A boundary: walls plus the rule that moves them.
///
/// The step calls [`Boundary::advance`] once per step, after the particles moved, with the
/// forces the walls carried during that step; the boundary then moves its walls to their
/// pose for the next step (and sets the vertex velocities used for contact velocities).
pub trait Boundary: Send + Sync {
    /// The walls in their current pose.
    fn walls(&self) -> &WallSet;

    /// Move the walls over one time step `time_step` (s) given this step's `reading`.
    ///
    /// # Errors
    /// [`DemError::InvalidBoundary`] when the motion would collapse a segment.
    fn advance(&mut self, reading: &BoundaryReading<'_>, time_step: f64) -> Result<(), DemError>;

    /// The affine velocity field the walls moved with over the last step, if they move
    /// affinely (the ring); `None` (the default) otherwise. Used by
    /// [`crate::DampingFrame::Affine`].
    fn affine_velocity(&self) -> Option<AffineVelocity> {
        None
    }
}

/// A velocity field `v(x) = L·(x − origin)`: the mean motion of an affinely deforming
/// boundary.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct AffineVelocity {
    /// The fixed point of the map (m).
    pub origin: DVec2,
    /// The velocity gradient `L` (1/s), rows `(L_11, L_12)` and `(L_21, L_22)`.
    pub gradient: [[f64; 2]; 2],
}

impl AffineVelocity {
    /// The velocity of the field at `point` (m/s).
    #[inline]
    pub fn at(&self, point: DVec2) -> DVec2 {
        let r = point - self.origin;
        let l = &self.gradient;
        DVec2::new(l[0][0] * r.x + l[0][1] * r.y, l[1][0] * r.x + l[1][1] * r.y)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn square_area_centroid_and_orientation() {
        let square = vec![
            DVec2::new(0.0, 0.0),
            DVec2::new(2.0, 0.0),
            DVec2::new(2.0, 1.0),
            DVec2::new(0.0, 1.0),
        ];
        let walls = WallSet::closed_polygon(square.clone(), 0.3).unwrap();
        assert_eq!(walls.enclosed_area(), Some(2.0));
        assert!((walls.centroid() - DVec2::new(1.0, 0.5)).length() < 1e-15);
        // The interior is on the left of every segment: the geometry crate's inner side.
        for k in 0..4 {
            let (p0, p1) = walls.segment_end_points(k);
            assert!((p1 - p0).perp().dot(DVec2::new(1.0, 0.5) - p0) > 0.0);
        }
        let mut clockwise = square;
        clockwise.reverse();
        assert!(matches!(
            WallSet::closed_polygon(clockwise, 0.3),
            Err(DemError::InvalidBoundary { .. })
        ));
    }

    #[test]
    fn wall_velocity_interpolates_between_vertices() {
        let mut walls =
            WallSet::open_segments(&[(DVec2::ZERO, DVec2::new(2.0, 0.0))], 0.0).unwrap();
        walls
            .set_vertices(
                &[DVec2::ZERO, DVec2::new(2.0, 0.0)],
                &[DVec2::new(0.0, 1.0), DVec2::new(0.0, 3.0)],
            )
            .unwrap();
        let v = walls.velocity_at(0, DVec2::new(0.5, 0.0));
        assert!((v - DVec2::new(0.0, 1.5)).length() < 1e-15);
    }
}
