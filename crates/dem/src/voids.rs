//! Which void each floater sits in, by a raster flood fill — the grouping the "remove two
//! floaters per pore" preparation rule needs, without the pore-network crate.
//!
//! The region inside a closed wall polygon is rasterised with cell size `h`; a cell is
//! solid when its centre lies inside a load-bearing particle (one with contacts) grown
//! by `h` on both semi-axes, or outside the polygon. Growing by `h` closes every contact
//! neck at raster resolution, so two 4-connected free cells can never straddle a
//! contact; it also closes throats narrower than about `2h`, which is why this is an
//! approximation of the exact pore network (the `pores` crate), documented as such. Each
//! 4-connected free component is one void; a floater belongs to the void of the free
//! cells under its outline (the most common label there).

use glam::DVec2;

use crate::Simulation;
use crate::boundary::Boundary;

/// Void label of each listed floater (`None` if no free cell lies under it), for a
/// simulation whose walls are a closed polygon. `cell` is the raster size (m).
pub fn floater_voids<B: Boundary>(
    simulation: &Simulation<B>,
    floaters: &[usize],
    cell: f64,
) -> Vec<Option<u32>> {
    let walls = simulation.boundary().walls();
    let particles = simulation.particles();
    if !walls.is_closed() || floaters.is_empty() || cell.is_nan() || cell <= 0.0 {
        return vec![None; floaters.len()];
    }
    let (mut lo, mut hi) = (walls.vertices()[0], walls.vertices()[0]);
    for v in walls.vertices() {
        lo = lo.min(*v);
        hi = hi.max(*v);
    }
    let nx = ((hi.x - lo.x) / cell).ceil() as usize + 1;
    let ny = ((hi.y - lo.y) / cell).ceil() as usize + 1;
    let centre_of = |ix: usize, iy: usize| lo + DVec2::new(ix as f64 + 0.5, iy as f64 + 0.5) * cell;

    // 0 = free, u32::MAX = solid; labels 1.. after the fill.
    const SOLID: u32 = u32::MAX;
    let mut grid = vec![0u32; nx * ny];
    // Outside the polygon: a cell centre is inside iff it is left of every segment of a
    // convex ring; for general polygons use the crossing rule.
    let vertices = walls.vertices();
    let inside_polygon = |p: DVec2| {
        let mut inside = false;
        let n = vertices.len();
        for k in 0..n {
            let (a, b) = (vertices[k], vertices[(k + 1) % n]);
            if (a.y > p.y) != (b.y > p.y) {
                let x = a.x + (p.y - a.y) * (b.x - a.x) / (b.y - a.y);
                if p.x < x {
                    inside = !inside;
                }
            }
        }
        inside
    };
    for iy in 0..ny {
        for ix in 0..nx {
            if !inside_polygon(centre_of(ix, iy)) {
                grid[iy * nx + ix] = SOLID;
            }
        }
    }
    let is_floater = {
        let mut flags = vec![false; particles.len()];
        for &f in floaters {
            flags[f] = true;
        }
        flags
    };
    let cell_range = |centre: DVec2, reach: f64| {
        let x0 = (((centre.x - reach - lo.x) / cell).floor().max(0.0)) as usize;
        let y0 = (((centre.y - reach - lo.y) / cell).floor().max(0.0)) as usize;
        let x1 = (((centre.x + reach - lo.x) / cell).ceil() as usize).min(nx - 1);
        let y1 = (((centre.y + reach - lo.y) / cell).ceil() as usize).min(ny - 1);
        (x0, y0, x1, y1)
    };
    for (i, &floater) in is_floater.iter().enumerate() {
        if floater {
            continue;
        }
        let grown = poredem_geometry::Ellipse::from_parts_unchecked(
            particles.centres()[i],
            particles.angles()[i],
            particles.semi_major()[i] + cell,
            particles.semi_minor()[i] + cell,
        );
        let (x0, y0, x1, y1) = cell_range(grown.centre(), grown.a());
        for iy in y0..=y1 {
            for ix in x0..=x1 {
                if grown.contains(centre_of(ix, iy)) {
                    grid[iy * nx + ix] = SOLID;
                }
            }
        }
    }

    // Flood fill with an explicit stack (4-connectivity).
    let mut next_label = 1u32;
    let mut stack = Vec::new();
    for start in 0..grid.len() {
        if grid[start] != 0 {
            continue;
        }
        grid[start] = next_label;
        stack.push(start);
        while let Some(k) = stack.pop() {
            let (ix, iy) = (k % nx, k / nx);
            let mut visit = |j: usize| {
                if grid[j] == 0 {
                    grid[j] = next_label;
                    stack.push(j);
                }
            };
            if ix > 0 {
                visit(k - 1);
            }
            if ix + 1 < nx {
                visit(k + 1);
            }
            if iy > 0 {
                visit(k - nx);
            }
            if iy + 1 < ny {
                visit(k + nx);
            }
        }
        next_label += 1;
    }

    floaters
        .iter()
        .map(|&f| {
            let shape = particles.shape(f);
            let (x0, y0, x1, y1) = cell_range(shape.centre(), shape.a());
            let mut counts: Vec<(u32, u32)> = Vec::new();
            for iy in y0..=y1 {
                for ix in x0..=x1 {
                    let label = grid[iy * nx + ix];
                    if label == SOLID || !shape.contains(centre_of(ix, iy)) {
                        continue;
                    }
                    match counts.iter_mut().find(|(l, _)| *l == label) {
                        Some(entry) => entry.1 += 1,
                        None => counts.push((label, 1)),
                    }
                }
            }
            counts
                .iter()
                .max_by_key(|(label, count)| (*count, std::cmp::Reverse(*label)))
                .map(|(label, _)| *label)
        })
        .collect()
}
