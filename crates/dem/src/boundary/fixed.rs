//! Walls that never move: single segments or open chains for two-body tests (a block
//! sliding on a segment, a particle pressed into a wedge), or a fixed closed container.
//!
//! Invariant: vertex velocities are zero for all time.

use super::{Boundary, BoundaryReading, WallSet};
use crate::DemError;

/// A boundary whose walls stay where they were built.
#[derive(Clone, Debug, serde::Serialize, serde::Deserialize)]
pub struct FixedWalls {
    walls: WallSet,
    last_segment_forces: Vec<glam::DVec2>,
}

impl FixedWalls {
    /// Fixed walls from a wall set (its velocities are ignored and kept at zero).
    pub fn new(mut walls: WallSet) -> Self {
        walls.velocities.fill(glam::DVec2::ZERO);
        Self {
            last_segment_forces: vec![glam::DVec2::ZERO; walls.segment_count()],
            walls,
        }
    }

    /// No walls: bodies in free space.
    pub fn none() -> Self {
        Self::new(WallSet::empty())
    }

    /// The walls (also [`Boundary::walls`]).
    pub fn walls(&self) -> &WallSet {
        &self.walls
    }

    /// Force each segment carried in the last step (N), from particles and external loads.
    pub fn segment_forces(&self) -> &[glam::DVec2] {
        &self.last_segment_forces
    }
}

impl Boundary for FixedWalls {
    fn walls(&self) -> &WallSet {
        &self.walls
    }

    fn advance(&mut self, reading: &BoundaryReading<'_>, _time_step: f64) -> Result<(), DemError> {
        self.last_segment_forces
            .copy_from_slice(reading.segment_forces);
        Ok(())
    }
}
