//! Shared helpers of the integration tests: a small deterministic random generator,
//! synthetic lattice networks and the comparisons of two fluids' states.
#![allow(dead_code)]

use glam::DVec2;
use poredem_fluid::{Fluid, Network};

/// SplitMix64: deterministic, dependency-free, good enough for test inputs.
pub struct Rng(u64);

impl Rng {
    pub fn new(seed: u64) -> Self {
        Self(seed)
    }

    pub fn next_u64(&mut self) -> u64 {
        self.0 = self.0.wrapping_add(0x9E37_79B9_7F4A_7C15);
        let mut z = self.0;
        z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
        z ^ (z >> 31)
    }

    /// Uniform in [0, 1).
    pub fn uniform(&mut self) -> f64 {
        (self.next_u64() >> 11) as f64 / (1u64 << 53) as f64
    }

    /// Uniform in [lo, hi).
    pub fn range(&mut self, lo: f64, hi: f64) -> f64 {
        lo + (hi - lo) * self.uniform()
    }
}

/// Index of pore (column `c`, row `r`) in a grid with `nx` columns.
pub fn grid_index(nx: usize, c: usize, r: usize) -> usize {
    r * nx + c
}

/// Nearest-neighbour pairs of an `nx` × `ny` grid (horizontal then vertical).
pub fn grid_pairs(nx: usize, ny: usize) -> Vec<[usize; 2]> {
    let mut pairs = Vec::new();
    for r in 0..ny {
        for c in 0..nx {
            if c + 1 < nx {
                pairs.push([grid_index(nx, c, r), grid_index(nx, c + 1, r)]);
            }
            if r + 1 < ny {
                pairs.push([grid_index(nx, c, r), grid_index(nx, c, r + 1)]);
            }
        }
    }
    pairs
}

/// A regular square grid: spacing `a` (m), every pore of area `area` (m²), conduit lengths
/// equal to `a`.
pub fn regular_grid(nx: usize, ny: usize, a: f64, area: f64) -> Network {
    let centroids = (0..ny)
        .flat_map(|r| (0..nx).map(move |c| DVec2::new(c as f64 * a, r as f64 * a)))
        .collect();
    Network::from_centroids(vec![area; nx * ny], centroids, &grid_pairs(nx, ny))
        .expect("valid grid")
}

/// A disordered grid: centroids jittered by up to 30 % of the spacing, areas uniform in
/// [0.3, 1.7]·`area`, conduit lengths from the centroids.
pub fn disordered_grid(nx: usize, ny: usize, a: f64, area: f64, rng: &mut Rng) -> Network {
    let centroids = (0..ny)
        .flat_map(|r| (0..nx).map(move |c| (c, r)))
        .map(|(c, r)| {
            DVec2::new(
                (c as f64 + 0.3 * (rng.uniform() - 0.5) * 2.0) * a,
                (r as f64 + 0.3 * (rng.uniform() - 0.5) * 2.0) * a,
            )
        })
        .collect();
    let areas = (0..nx * ny).map(|_| area * rng.range(0.3, 1.7)).collect();
    Network::from_centroids(areas, centroids, &grid_pairs(nx, ny)).expect("valid grid")
}

/// A network on `centroids` whose conduits join `pairs` with lengths the centroid
/// distances, the listed pores drained.
pub fn network_with(
    areas: Vec<f64>,
    centroids: Vec<DVec2>,
    pairs: &[[usize; 2]],
    drained: &[usize],
) -> Network {
    let conduits = pairs
        .iter()
        .map(|&pores| poredem_fluid::Conduit {
            pores,
            length: centroids[pores[0]].distance(centroids[pores[1]]),
        })
        .collect();
    Network::new(areas, centroids, conduits)
        .unwrap()
        .with_drained(drained)
        .unwrap()
}

/// Relative difference |a − b| / |b|.
pub fn rel(a: f64, b: f64) -> f64 {
    ((a - b) / b).abs()
}

/// Fluid in the pores plus what left through drained pores: invariant under any step.
pub fn fluid_balance(fluid: &Fluid) -> f64 {
    fluid.total_fluid() + fluid.boundary_outflow()
}

/// The largest |other − reference| over the largest |reference|; the reference field
/// must not have vanished (max |u| > 1 kPa), or the ratio would mean nothing.
pub fn pressure_gap(reference: &[f64], other: &[f64]) -> f64 {
    let scale = reference.iter().map(|u| u.abs()).fold(0.0, f64::max);
    assert!(
        scale > 1e3,
        "the pressure field vanished: max |u| = {scale} Pa"
    );
    let gap = reference
        .iter()
        .zip(other)
        .map(|(x, y)| (x - y).abs())
        .fold(0.0, f64::max);
    gap / scale
}

/// A load plan of `arcs` built by [`poredem_fluid::LoadPlan::rebuild`], or by
/// [`poredem_fluid::LoadPlan::rebuild_in_outline_order`] when `outline_order` is set.
pub fn load_plan(
    arcs: impl IntoIterator<Item = poredem_fluid::ExposedArc>,
    references: &[DVec2],
    closed: &[bool],
    boundary: &[poredem_fluid::BoundarySegment],
    n_pores: usize,
    outline_order: bool,
) -> poredem_fluid::LoadPlan {
    let mut plan = poredem_fluid::LoadPlan::default();
    let (refs, closed) = (references.iter().copied(), closed.iter().copied());
    if outline_order {
        plan.rebuild_in_outline_order(arcs, refs, closed, boundary, n_pores)
    } else {
        plan.rebuild(arcs, refs, closed, boundary, n_pores)
    }
    .unwrap();
    plan
}
