//! Broad phase: a uniform cell grid over bounding circles with a Verlet skin, so the narrow
//! phase runs only on candidate pairs and the grid is rebuilt only when some body has moved
//! (or grown) by more than half the skin since the last build.
//!
//! Invariant (the contract the DEM relies on): between rebuilds, every pair of bodies whose
//! bounding circles overlap is in [`BroadPhase::candidate_pairs`]. Candidates are the pairs
//! with `|c_i − c_j| < r_i + r_j + skin` at the last build; a pair not listed then was at
//! least `skin` apart, and closing that gap needs one of the two to move or grow by more
//! than `skin/2`, which triggers a rebuild. Pairs are `[i, j]` with `i < j`, sorted, so
//! the output does not depend on the order bodies sit in cells.
//!
//! Why a grid and not parry2d's BVH: `cargo xtask bench geometry` runs the same candidate
//! search both ways on 10⁴ discs (D ~ U[0.3, 0.6] mm on a jittered lattice, skin 0.1·D50,
//! 14 565 pairs; both give identical lists). Medians of thread CPU time, one core of a
//! 2-core Intel Xeon: grid rebuild 0.80 ms; parry2d BVH build + self-traversal 4.0 ms
//! (binned) or 10.1 ms (PLOC); refitting an existing BVH + traversal 1.4 ms; the per-step
//! staleness check 18 µs. The grid is 5× faster to rebuild than a new BVH and 1.8× faster
//! than a refit. See `docs/geometry.md`.

use glam::DVec2;

use crate::GeometryError;

/// Cell-grid broad phase with a Verlet skin. See the module docs for the contract.
#[derive(Clone, Debug, Default, serde::Serialize, serde::Deserialize)]
pub struct BroadPhase {
    skin: f64,
    reference_centres: Vec<DVec2>,
    reference_radii: Vec<f64>,
    pairs: Vec<[u32; 2]>,
    rebuilds: u64,
    // Scratch reused across rebuilds (not part of the state: rebuilt before use).
    #[serde(skip)]
    cell_of_body: Vec<u32>,
    #[serde(skip)]
    cell_start: Vec<u32>,
    #[serde(skip)]
    bodies_by_cell: Vec<u32>,
}

impl BroadPhase {
    /// A broad phase with Verlet skin `skin > 0` (m).
    ///
    /// # Errors
    /// [`GeometryError::InvalidBroadPhase`] for a non-positive or non-finite skin.
    pub fn new(skin: f64) -> Result<Self, GeometryError> {
        if !(skin.is_finite() && skin > 0.0) {
            return Err(GeometryError::InvalidBroadPhase {
                parameter: "skin",
                allowed: "finite and > 0",
                value: skin,
            });
        }
        Ok(Self {
            skin,
            ..Self::default()
        })
    }

    /// The Verlet skin (m).
    pub fn skin(&self) -> f64 {
        self.skin
    }

    /// Number of grid rebuilds so far.
    pub fn rebuilds(&self) -> u64 {
        self.rebuilds
    }

    /// Candidate pairs from the last build, `[i, j]` with `i < j`, sorted.
    pub fn candidate_pairs(&self) -> &[[u32; 2]] {
        &self.pairs
    }

    /// Whether the candidates are stale for bodies at `centres` with bounding radii `radii`
    /// (a different body count, or a body moved plus grew by more than half the skin).
    pub fn needs_rebuild(&self, centres: &[DVec2], radii: &[f64]) -> bool {
        if centres.len() != self.reference_centres.len() || radii.len() != centres.len() {
            return true;
        }
        let limit = 0.5 * self.skin;
        centres
            .iter()
            .zip(radii)
            .zip(self.reference_centres.iter().zip(&self.reference_radii))
            .any(|((c, r), (c0, r0))| c.distance(*c0) + (r - r0).max(0.0) > limit)
    }

    /// Rebuild if [`BroadPhase::needs_rebuild`]; returns whether it rebuilt.
    pub fn update(&mut self, centres: &[DVec2], radii: &[f64]) -> bool {
        if self.needs_rebuild(centres, radii) {
            self.rebuild(centres, radii);
            true
        } else {
            false
        }
    }

    /// [`BroadPhase::rebuild`] after checking the input: one finite centre and one finite,
    /// non-negative bounding radius per body.
    ///
    /// # Errors
    /// [`GeometryError::InvalidBroadPhase`] for a radius count that differs from the centre
    /// count or a bad radius, [`GeometryError::NonFinite`] for a non-finite centre; the
    /// candidates are then left as they were.
    pub fn try_rebuild(&mut self, centres: &[DVec2], radii: &[f64]) -> Result<(), GeometryError> {
        if radii.len() != centres.len() {
            return Err(GeometryError::InvalidBroadPhase {
                parameter: "number of bounding radii",
                allowed: "equal to the number of centres",
                value: radii.len() as f64,
            });
        }
        for c in centres {
            crate::ellipse::check_point("broad-phase centre", *c)?;
        }
        if let Some(&r) = radii.iter().find(|r| !(r.is_finite() && **r >= 0.0)) {
            return Err(GeometryError::InvalidBroadPhase {
                parameter: "bounding radius",
                allowed: "finite and >= 0",
                value: r,
            });
        }
        self.rebuild(centres, radii);
        Ok(())
    }

    /// Rebuild the candidate list now. Bodies with a non-finite centre or radius get no
    /// candidates (use [`BroadPhase::try_rebuild`] to have them reported instead).
    ///
    /// # Panics
    /// If `radii` and `centres` differ in length.
    pub fn rebuild(&mut self, centres: &[DVec2], radii: &[f64]) {
        assert_eq!(centres.len(), radii.len(), "one bounding radius per body");
        self.reference_centres.clear();
        self.reference_centres.extend_from_slice(centres);
        self.reference_radii.clear();
        self.reference_radii.extend_from_slice(radii);
        let mut pairs = std::mem::take(&mut self.pairs);
        self.search(centres, radii, &mut pairs);
        self.pairs = pairs;
    }

    /// The grid search of [`BroadPhase::rebuild`] alone, for a caller that keeps its own
    /// references and staleness check (the DEM does): the candidate pairs go into `pairs`
    /// (emptied first; the same list, `[i, j]` with `i < j`, sorted), and the broad phase
    /// keeps neither them nor the references. So afterwards
    /// [`BroadPhase::candidate_pairs`] is empty and [`BroadPhase::needs_rebuild`] is true.
    /// Counts as a rebuild. This saves a copy of the references and of the candidate list
    /// (about 0.4 MB on 10,000 discs).
    ///
    /// # Panics
    /// If `radii` and `centres` differ in length.
    pub fn rebuild_into(&mut self, centres: &[DVec2], radii: &[f64], pairs: &mut Vec<[u32; 2]>) {
        assert_eq!(centres.len(), radii.len(), "one bounding radius per body");
        // Dropped, not cleared: their buffers would stay allocated for nothing.
        self.reference_centres = Vec::new();
        self.reference_radii = Vec::new();
        self.pairs = Vec::new();
        self.search(centres, radii, pairs);
    }

    /// The candidate pairs of bodies at `centres` with bounding radii `radii` into
    /// `pairs`, sorted, with at most a quarter of headroom left in its capacity.
    fn search(&mut self, centres: &[DVec2], radii: &[f64], pairs: &mut Vec<[u32; 2]>) {
        self.rebuilds += 1;
        pairs.clear();
        let n = centres.len();
        if n < 2 {
            trim(pairs);
            return;
        }
        let max_radius = radii.iter().copied().fold(0.0_f64, f64::max);
        // The grid spans the finite centres only: a non-finite body lands in a clamped
        // cell and pairs with nothing (its distance test is false), instead of blowing up
        // the cell count.
        let (mut lo, mut hi) = (DVec2::splat(f64::INFINITY), DVec2::splat(f64::NEG_INFINITY));
        for c in centres.iter().filter(|c| c.is_finite()) {
            lo = lo.min(*c);
            hi = hi.max(*c);
        }
        if lo.x > hi.x {
            (lo, hi) = (DVec2::ZERO, DVec2::ZERO);
        }
        // Cells at least one interaction range wide, so only neighbouring cells can pair;
        // widened if needed so the grid holds at most ~4 cells per body.
        let range = 2.0 * max_radius + self.skin;
        let extent = hi - lo;
        let mut cell = range;
        let cells_for = |cell: f64| {
            (
                (extent.x / cell).floor() as usize + 1,
                (extent.y / cell).floor() as usize + 1,
            )
        };
        while {
            let (nx, ny) = cells_for(cell);
            nx.saturating_mul(ny) > 4 * n + 16
        } {
            cell *= 1.5;
        }
        let (nx, ny) = cells_for(cell);
        let inverse = 1.0 / cell;
        let cell_xy = |c: DVec2| {
            let x = (((c.x - lo.x) * inverse) as usize).min(nx - 1);
            let y = (((c.y - lo.y) * inverse) as usize).min(ny - 1);
            (x, y)
        };

        // Counting sort of bodies by cell (row-major), stable in body index.
        self.cell_of_body.clear();
        self.cell_of_body.reserve_exact(n);
        self.cell_start.clear();
        self.cell_start.resize(nx * ny + 1, 0);
        for c in centres {
            let (x, y) = cell_xy(*c);
            let id = (y * nx + x) as u32;
            self.cell_of_body.push(id);
            self.cell_start[id as usize + 1] += 1;
        }
        for k in 0..nx * ny {
            self.cell_start[k + 1] += self.cell_start[k];
        }
        self.bodies_by_cell.clear();
        self.bodies_by_cell.resize(n, 0);
        let mut fill = self.cell_start.clone();
        for (body, &id) in self.cell_of_body.iter().enumerate() {
            self.bodies_by_cell[fill[id as usize] as usize] = body as u32;
            fill[id as usize] += 1;
        }

        // Each body against later bodies in its own cell and all bodies in the four
        // "forward" neighbour cells: every unordered pair of neighbouring cells once.
        let skin = self.skin;
        for y in 0..ny {
            for x in 0..nx {
                let home = y * nx + x;
                let home_bodies = &self.bodies_by_cell
                    [self.cell_start[home] as usize..self.cell_start[home + 1] as usize];
                for (k, &i) in home_bodies.iter().enumerate() {
                    let (ci, ri) = (centres[i as usize], radii[i as usize]);
                    let mut test = |j: u32| {
                        let reach = ri + radii[j as usize] + skin;
                        if ci.distance_squared(centres[j as usize]) < reach * reach {
                            pairs.push(if i < j { [i, j] } else { [j, i] });
                        }
                    };
                    for &j in &home_bodies[k + 1..] {
                        test(j);
                    }
                    let forward: [(isize, isize); 4] = [(1, 0), (-1, 1), (0, 1), (1, 1)];
                    for (dx, dy) in forward {
                        let (xx, yy) = (x as isize + dx, y as isize + dy);
                        if xx < 0 || xx >= nx as isize || yy >= ny as isize {
                            continue;
                        }
                        let other = yy as usize * nx + xx as usize;
                        for &j in &self.bodies_by_cell
                            [self.cell_start[other] as usize..self.cell_start[other + 1] as usize]
                        {
                            test(j);
                        }
                    }
                }
            }
        }
        pairs.sort_unstable();
        trim(pairs);
    }
}

/// The pushes of a search double the capacity when the count passes it: keep an eighth of
/// headroom rather than up to half the list unused until the next rebuild.
fn trim(pairs: &mut Vec<[u32; 2]>) {
    crate::capacity::fit_capacity_to(pairs, pairs.len());
}

/// All pairs with `|c_i − c_j| < r_i + r_j + skin` by brute force, `O(N²)`: the reference
/// the grid is tested against.
pub fn brute_force_pairs(centres: &[DVec2], radii: &[f64], skin: f64) -> Vec<[u32; 2]> {
    let mut pairs = Vec::new();
    for i in 0..centres.len() {
        for j in i + 1..centres.len() {
            let reach = radii[i] + radii[j] + skin;
            if centres[i].distance_squared(centres[j]) < reach * reach {
                pairs.push([i as u32, j as u32]);
            }
        }
    }
    pairs
}
