//! The pore network as plain data: pores (area, centroid, drained label) and conduits
//! (pore pair, length).
//!
//! Owns no physics. A [`Network`] can come from the `pores` crate, from a CSV pair
//! ([`crate::io`]), or be built by hand; the fluid solver needs nothing else.
//! Invariants kept by every constructor and setter: every area is finite and positive,
//! every centroid finite, every conduit joins two distinct existing pores and has a finite
//! positive length, and the drained mask has one entry per pore. Two pores may share
//! several conduits; their conductances add.

use glam::DVec2;
use serde::{Deserialize, Serialize};

use crate::error::{FluidError, Result, require_len};
use crate::system::clear_fitted;

/// A conduit: the fluid path between two pores (the dual edge of a particle contact).
///
/// Flow through it is q = k (u_a − u_b) from `pores[0]` = a to `pores[1]` = b.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct Conduit {
    /// The two pores it joins.
    pub pores: [usize; 2],
    /// Length L, m (thesis 3.3.2: the distance between the two pores' centroids).
    pub length: f64,
}

/// A pore network: pore areas A_i (m²), centroids, conduits and drained labels.
///
/// The pore volume is V_i = A_i·t with t the out-of-plane thickness of
/// [`crate::FluidParams`]. A drained pore keeps u = 0 (a boundary reservoir).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Network {
    areas: Vec<f64>,
    centroids: Vec<DVec2>,
    conduits: Vec<Conduit>,
    drained: Vec<bool>,
}

impl Network {
    /// A network from pore areas (m²), centroids and conduits with given lengths. No pore is
    /// drained; see [`Network::with_drained`].
    ///
    /// # Errors
    /// [`FluidError::LengthMismatch`] if `centroids` and `areas` differ in length,
    /// [`FluidError::InvalidPoreArea`], [`FluidError::InvalidCentroid`],
    /// [`FluidError::ConduitPoreOutOfRange`], [`FluidError::SelfConduit`],
    /// [`FluidError::InvalidConduitLength`].
    pub fn new(areas: Vec<f64>, centroids: Vec<DVec2>, conduits: Vec<Conduit>) -> Result<Self> {
        require_len("centroids", areas.len(), centroids.len())?;
        validate_areas(&areas)?;
        validate_centroids(&centroids)?;
        validate_conduits(areas.len(), &conduits)?;
        let drained = vec![false; areas.len()];
        Ok(Self {
            areas,
            centroids,
            conduits,
            drained,
        })
    }

    /// A network whose conduit lengths are the distances between the centroids of the
    /// pores they join, L_ab = |x_a − x_b| (thesis 3.3.2).
    ///
    /// # Errors
    /// As [`Network::new`]; two pores with the same centroid give a zero length and
    /// [`FluidError::InvalidConduitLength`].
    pub fn from_centroids(
        areas: Vec<f64>,
        centroids: Vec<DVec2>,
        pairs: &[[usize; 2]],
    ) -> Result<Self> {
        require_len("centroids", areas.len(), centroids.len())?;
        validate_centroids(&centroids)?;
        let n = centroids.len();
        let mut conduits = Vec::with_capacity(pairs.len());
        for (conduit, &[a, b]) in pairs.iter().enumerate() {
            for pore in [a, b] {
                if pore >= n {
                    return Err(FluidError::ConduitPoreOutOfRange {
                        conduit,
                        pore,
                        n_pores: n,
                    });
                }
            }
            conduits.push(Conduit {
                pores: [a, b],
                length: centroids[a].distance(centroids[b]),
            });
        }
        Self::new(areas, centroids, conduits)
    }

    /// The same network with the listed pores drained (u = 0) and all others not.
    ///
    /// # Errors
    /// [`FluidError::PoreOutOfRange`] for an index ≥ the number of pores.
    pub fn with_drained(mut self, pores: &[usize]) -> Result<Self> {
        self.set_drained(pores)?;
        Ok(self)
    }

    /// Drains exactly the listed pores (u = 0); every other pore becomes undrained.
    ///
    /// # Errors
    /// [`FluidError::PoreOutOfRange`] for an index ≥ the number of pores.
    pub fn set_drained(&mut self, pores: &[usize]) -> Result<()> {
        let n = self.n_pores();
        if let Some(&pore) = pores.iter().find(|&&p| p >= n) {
            return Err(FluidError::PoreOutOfRange {
                what: "drained pores",
                pore,
                n_pores: n,
            });
        }
        self.drained.iter_mut().for_each(|d| *d = false);
        for &p in pores {
            self.drained[p] = true;
        }
        Ok(())
    }

    /// Drains every pore whose centroid satisfies `predicate` (e.g. a top and a bottom
    /// band) and returns how many are drained.
    pub fn drain_where(&mut self, mut predicate: impl FnMut(usize, DVec2) -> bool) -> usize {
        for (i, (d, &c)) in self.drained.iter_mut().zip(&self.centroids).enumerate() {
            *d = predicate(i, c);
        }
        self.drained.iter().filter(|&&d| d).count()
    }

    /// Replaces the pore areas (m²), keeping the topology: the per-step geometry update of a
    /// moving skeleton.
    ///
    /// # Errors
    /// [`FluidError::LengthMismatch`], [`FluidError::InvalidPoreArea`].
    pub fn set_areas(&mut self, areas: &[f64]) -> Result<()> {
        require_len("areas", self.n_pores(), areas.len())?;
        validate_areas(areas)?;
        self.areas.copy_from_slice(areas);
        Ok(())
    }

    /// Replaces the conduit lengths (m), in conduit order, keeping the topology.
    ///
    /// # Errors
    /// [`FluidError::LengthMismatch`], [`FluidError::InvalidConduitLength`].
    pub fn set_lengths(&mut self, lengths: &[f64]) -> Result<()> {
        require_len("conduit lengths", self.conduits.len(), lengths.len())?;
        if let Some((conduit, &value)) = lengths
            .iter()
            .enumerate()
            .find(|(_, l)| !(l.is_finite() && **l > 0.0))
        {
            return Err(FluidError::InvalidConduitLength { conduit, value });
        }
        for (c, &l) in self.conduits.iter_mut().zip(lengths) {
            c.length = l;
        }
        Ok(())
    }

    /// Number of pores.
    #[inline]
    pub fn n_pores(&self) -> usize {
        self.areas.len()
    }

    /// Number of conduits.
    #[inline]
    pub fn n_conduits(&self) -> usize {
        self.conduits.len()
    }

    /// Pore areas A_i, m².
    #[inline]
    pub fn areas(&self) -> &[f64] {
        &self.areas
    }

    /// Pore centroids, m.
    #[inline]
    pub fn centroids(&self) -> &[DVec2] {
        &self.centroids
    }

    /// Conduits.
    #[inline]
    pub fn conduits(&self) -> &[Conduit] {
        &self.conduits
    }

    /// Drained mask, one entry per pore.
    #[inline]
    pub fn drained(&self) -> &[bool] {
        &self.drained
    }

    /// Whether pore `pore` (in range) is drained.
    #[inline]
    pub(crate) fn is_drained(&self, pore: usize) -> bool {
        self.drained[pore]
    }

    /// Whether `other` has the same topology: the same number of pores, the same conduit
    /// pore pairs in the same order and the same drained mask (so the implicit system has
    /// the same sparsity pattern).
    pub fn same_topology(&self, other: &Network) -> bool {
        self.n_pores() == other.n_pores()
            && self.drained == other.drained
            && self.conduits.len() == other.conduits.len()
            && self
                .conduits
                .iter()
                .zip(&other.conduits)
                .all(|(a, b)| a.pores == b.pores)
    }
}

/// A network given as borrowed parts, for [`crate::Fluid::refill_network_tracked`],
/// which checks them and then writes them over the fluid's current network in place
/// (instead of holding the old and the new network at once).
#[derive(Clone, Copy, Debug)]
pub struct NetworkParts<'a, C> {
    /// Pore areas (m²), one per pore.
    pub areas: &'a [f64],
    /// Pore centroids (m), one per pore.
    pub centroids: &'a [DVec2],
    /// The conduits, in conduit order. Called twice (once to check them, once to copy
    /// them), and must give the same conduits both times.
    pub conduits: C,
    /// The drained mask, one entry per pore; empty for no drained pore.
    pub drained: &'a [bool],
}

impl<C, I> NetworkParts<'_, C>
where
    C: Fn() -> I,
    I: Iterator<Item = Conduit>,
{
    /// Checks the parts as [`Network::new`] and [`Network::with_drained`] would; returns
    /// the conduit count.
    pub(crate) fn validate(&self) -> Result<usize> {
        let n = self.areas.len();
        require_len("centroids", n, self.centroids.len())?;
        if !self.drained.is_empty() {
            require_len("drained", n, self.drained.len())?;
        }
        validate_areas(self.areas)?;
        validate_centroids(self.centroids)?;
        let mut count = 0;
        for (conduit, c) in (self.conduits)().enumerate() {
            validate_conduit(n, conduit, &c)?;
            count += 1;
        }
        Ok(count)
    }
}

impl Network {
    /// Overwrites the network with `parts` (checked by [`NetworkParts::validate`]),
    /// keeping the buffers' capacity.
    /// `n_conduits` is the count [`NetworkParts::validate`] returned.
    pub(crate) fn refill<C, I>(&mut self, parts: &NetworkParts<'_, C>, n_conduits: usize)
    where
        C: Fn() -> I,
        I: Iterator<Item = Conduit>,
    {
        fn copy<T: Copy>(to: &mut Vec<T>, from: &[T]) {
            clear_fitted(to, from.len());
            to.extend_from_slice(from);
        }
        let n = parts.areas.len();
        copy(&mut self.areas, parts.areas);
        copy(&mut self.centroids, parts.centroids);
        clear_fitted(&mut self.conduits, n_conduits);
        self.conduits.extend((parts.conduits)());
        if parts.drained.is_empty() {
            clear_fitted(&mut self.drained, n);
            self.drained.resize(n, false);
        } else {
            copy(&mut self.drained, parts.drained);
        }
    }
}

/// The connected cluster of every pore of `n_pores` joined by the given conduit pore pairs,
/// labelled by its smallest pore index (so a pore no conduit reaches is its own label).
///
/// # Panics
/// If a pair names a pore ≥ `n_pores`.
pub fn cluster_labels(n_pores: usize, pairs: impl IntoIterator<Item = [usize; 2]>) -> Vec<usize> {
    let mut parent: Vec<usize> = (0..n_pores).collect();
    fn root(parent: &mut [usize], mut x: usize) -> usize {
        while parent[x] != x {
            parent[x] = parent[parent[x]];
            x = parent[x];
        }
        x
    }
    for [a, b] in pairs {
        let (a, b) = (root(&mut parent, a), root(&mut parent, b));
        parent[a.max(b)] = a.min(b);
    }
    (0..n_pores).map(|p| root(&mut parent, p)).collect()
}

fn validate_areas(areas: &[f64]) -> Result<()> {
    match areas
        .iter()
        .enumerate()
        .find(|(_, a)| !(a.is_finite() && **a > 0.0))
    {
        Some((pore, &value)) => Err(FluidError::InvalidPoreArea { pore, value }),
        None => Ok(()),
    }
}

fn validate_centroids(centroids: &[DVec2]) -> Result<()> {
    match centroids.iter().enumerate().find(|(_, c)| !c.is_finite()) {
        Some((pore, c)) => Err(FluidError::InvalidCentroid {
            pore,
            x: c.x,
            y: c.y,
        }),
        None => Ok(()),
    }
}

/// Checks conduit pore indices and lengths against a network of `n_pores` pores.
pub(crate) fn validate_conduits(n_pores: usize, conduits: &[Conduit]) -> Result<()> {
    for (conduit, c) in conduits.iter().enumerate() {
        validate_conduit(n_pores, conduit, c)?;
    }
    Ok(())
}

fn validate_conduit(n_pores: usize, conduit: usize, c: &Conduit) -> Result<()> {
    let [a, b] = c.pores;
    for pore in [a, b] {
        if pore >= n_pores {
            return Err(FluidError::ConduitPoreOutOfRange {
                conduit,
                pore,
                n_pores,
            });
        }
    }
    if a == b {
        return Err(FluidError::SelfConduit { conduit, pore: a });
    }
    if !(c.length.is_finite() && c.length > 0.0) {
        return Err(FluidError::InvalidConduitLength {
            conduit,
            value: c.length,
        });
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::cluster_labels;

    #[test]
    fn clusters_are_labelled_by_their_smallest_pore_and_a_lone_pore_by_itself() {
        // 4–1–3 and 0–2 (listed out of order), pore 5 alone.
        let labels = cluster_labels(6, [[3, 1], [2, 0], [4, 1]]);
        assert_eq!(labels, vec![0, 1, 0, 1, 1, 5]);
    }
}
