//! Drained-boundary labels: which pores sit against chosen ring segments or inside given
//! bands, so the fluid side can fix their excess pressure to zero (SPEC §5).

use glam::DVec2;

use crate::network::PoreNetwork;

/// A drained boundary.
#[derive(Clone, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
pub enum DrainedBoundary {
    /// Pores whose boundary walk visits any of these ring segments (by index).
    Segments(Vec<u32>),
    /// Pores whose centroid `c` has `min ≤ c·direction ≤ max` (for example the top band
    /// `direction = +y`, `min = y_top − h`, `max = +∞`).
    Band {
        /// Direction the band is measured along (need not be unit; the bounds are in
        /// units of `c·direction`).
        direction: DVec2,
        /// Lower bound.
        min: f64,
        /// Upper bound.
        max: f64,
    },
}

impl PoreNetwork {
    /// One flag per pore: `true` when the pore belongs to any of the drained boundaries.
    pub fn drained_pores(&self, boundaries: &[DrainedBoundary]) -> Vec<bool> {
        let mut drained = vec![false; self.n_pores()];
        for boundary in boundaries {
            match boundary {
                DrainedBoundary::Segments(segments) => {
                    for (j, flag) in drained.iter_mut().enumerate() {
                        let f = self.pore_face[j];
                        if self.faces.walk(f).iter().any(|&h| {
                            let node = self.tail_node(h);
                            self.space.is_segment(node)
                                && segments.contains(&self.space.segment_of(node))
                        }) {
                            *flag = true;
                        }
                    }
                }
                DrainedBoundary::Band {
                    direction,
                    min,
                    max,
                } => {
                    for (flag, c) in drained.iter_mut().zip(&self.pore_centroids) {
                        let s = c.dot(*direction);
                        if s >= *min && s <= *max {
                            *flag = true;
                        }
                    }
                }
            }
        }
        drained
    }
}
