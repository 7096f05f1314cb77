//! Pore-pressure loads on bodies and the fluid's stiffness on them (thesis 3.3.3, SPEC §5
//! and §9).
//!
//! Owns the summation over exposed arcs: each [`ExposedArc`] is the part of one body's
//! outline (particle or ring segment) that bounds one pore, running counter-clockwise about
//! the body from `start` to `end`. The per-arc force and torque come from
//! [`poredem_geometry::arc_pressure_load`]: F = u·t·R₉₀(end − start),
//! τ = u·t·(|end − c|² − |start − c|²)/2 about the body's reference point c.
//!
//! Invariants: the result has one entry per body, bodies with no arc get zero; arcs that
//! close an outline under one uniform pressure sum to zero force and torque (to rounding);
//! a floater whose whole outline faces one pore (start = end) gets no load. Indices and
//! coordinates are checked, so the output is never NaN for finite pressures. Every body's
//! load is summed in a fixed order (its arcs as listed, then its gaps by angle), so it is
//! bitwise independent of the thread count of the parallel sums.

use glam::DVec2;
use poredem_geometry::{ArcLoad, arc_pressure_load};
use rayon::prelude::*;
use serde::{Deserialize, Serialize};

use crate::error::{FluidError, Result, require_len, require_positive};
use crate::transient::Fluid;

/// The part of one body's outline that bounds one pore.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct ExposedArc {
    /// Body (particle or ring segment) index.
    pub body: usize,
    /// Pore index.
    pub pore: usize,
    /// First point of the arc, counter-clockwise about the body, m.
    pub start: DVec2,
    /// Last point of the arc, m.
    pub end: DVec2,
}

fn validate_arcs(arcs: &[ExposedArc], n_bodies: usize, n_pores: usize) -> Result<()> {
    for (arc, a) in arcs.iter().enumerate() {
        if a.body >= n_bodies {
            return Err(FluidError::ArcIndexOutOfRange {
                arc,
                what: "body",
                index: a.body,
                count: n_bodies,
            });
        }
        if a.pore >= n_pores {
            return Err(FluidError::ArcIndexOutOfRange {
                arc,
                what: "pore",
                index: a.pore,
                count: n_pores,
            });
        }
        if !(a.start.is_finite() && a.end.is_finite()) {
            return Err(FluidError::NonFinitePoint {
                what: "exposed arc",
                index: arc,
            });
        }
    }
    Ok(())
}

/// Pressure force (N) and torque (N·m, counter-clockwise positive, about each body's
/// reference point) on every body: Σ over its arcs of
/// F = u_p·t·R₉₀(end − start), τ = u_p·t·(|end − c|² − |start − c|²)/2,
/// with u_p the excess pressure (Pa) of the arc's pore and t the thickness (m).
///
/// `reference_points` has one entry per body (its centre; for a segment any point on its
/// line); `pressures` one per pore. The driver adds the result to the DEM's external
/// forces.
///
/// # Errors
/// [`FluidError::ArcIndexOutOfRange`], [`FluidError::NonFinitePoint`],
/// [`FluidError::InvalidPoreValue`] for a non-finite pressure,
/// [`FluidError::InvalidParameter`] for t not > 0.
pub fn pressure_loads(
    arcs: &[ExposedArc],
    reference_points: &[DVec2],
    pressures: &[f64],
    thickness: f64,
) -> Result<Vec<ArcLoad>> {
    validate_load_inputs(arcs, reference_points, pressures, thickness)?;
    let mut loads = vec![ArcLoad::default(); reference_points.len()];
    for a in arcs {
        let load = arc_pressure_load(
            reference_points[a.body],
            a.start,
            a.end,
            pressures[a.pore],
            thickness,
        );
        let total = &mut loads[a.body];
        total.force += load.force;
        total.torque += load.torque;
    }
    Ok(loads)
}

/// The checks of [`pressure_loads`], in its order.
fn validate_load_inputs(
    arcs: &[ExposedArc],
    reference_points: &[DVec2],
    pressures: &[f64],
    thickness: f64,
) -> Result<()> {
    require_positive("thickness", thickness)?;
    validate_arcs(arcs, reference_points.len(), pressures.len())?;
    if let Some(index) = reference_points.iter().position(|c| !c.is_finite()) {
        return Err(FluidError::NonFinitePoint {
            what: "body reference point",
            index,
        });
    }
    if let Some((pore, &value)) = pressures.iter().enumerate().find(|(_, u)| !u.is_finite()) {
        return Err(FluidError::InvalidPoreValue {
            pore,
            name: "pressure",
            value,
            allowed: "finite",
        });
    }
    Ok(())
}

/// Fewest exposed arcs for which [`pressure_loads_closed`] sums the bodies' loads on the
/// rayon pool; below it one piece runs on the calling thread. Chosen by measurement on
/// the project machine: with the split forced at every size, 2 threads gained nothing up
/// to 13,500 arcs (0.76–1.03×), 1.03–1.10× at 22,496 and 1.20–1.39× at 44,996 (docs/fluid.md,
/// Performance), so the split starts between the last size without and the first with a
/// gain.
pub const PARALLEL_LOADS_MIN_ARCS: usize = 16_384;

/// Pieces per thread of the parallel load sums: contiguous runs of bodies with about the
/// same number of arcs, handed out one by one.
const LOADS_PIECES_PER_THREAD: usize = 4;

/// Like [`pressure_loads`], and also loads the gaps between consecutive exposed arcs of
/// every body with `closed_outline[body]` (particles; not ring segments): the stretch of
/// outline hidden inside a contact lens, from one arc's `end` to the next arc's `start`
/// counter-clockwise, gets the mean pressure (u_p + u_q)/2 of the two arcs' pores (the
/// pressure in the conduit across that contact runs from u_p to u_q).
///
/// Why: DEM particles overlap, so the exposed arcs of an interior particle do not close
/// its outline; under a uniform pressure u they leave a spurious net force u·t·|chord|
/// per contact, pulling the particle towards its neighbour. The chord of a disc overlap
/// is ≈ 2√(rδ), so relative to u·D·t the spurious force is ≈ √(δ/r): 3–10 % for overlaps
/// δ/r = 0.1–1 %. Closing the gaps makes uniform
/// pressure load an interior particle with exactly zero force and torque, as a real grain
/// touching its neighbours at points would be. Arcs of one body are ordered by the polar
/// angle of their start point about the reference point (valid for convex outlines around
/// their centre), through a monotone key of the angle rather than the angle itself. A body
/// with one arc whose start equals its end (a floater) has no gap.
///
/// From [`PARALLEL_LOADS_MIN_ARCS`] arcs on, the bodies are summed on the caller's rayon
/// pool in contiguous runs; each body's arcs are added in their order in `arcs` (as
/// [`pressure_loads`] adds them), then its gaps in angular order, so the result is bitwise
/// the same on any number of threads.
///
/// # Errors
/// As [`pressure_loads`], plus [`FluidError::LengthMismatch`] for `closed_outline`.
pub fn pressure_loads_closed(
    arcs: &[ExposedArc],
    reference_points: &[DVec2],
    closed_outline: &[bool],
    pressures: &[f64],
    thickness: f64,
) -> Result<Vec<ArcLoad>> {
    require_len(
        "closed_outline",
        reference_points.len(),
        closed_outline.len(),
    )?;
    validate_load_inputs(arcs, reference_points, pressures, thickness)?;
    let n_bodies = reference_points.len();
    // Group the arcs by body (counting sort, stable: each body's arcs stay in their order
    // in `arcs`, the order `pressure_loads` adds them in).
    let mut start = vec![0usize; n_bodies + 1];
    for a in arcs {
        start[a.body + 1] += 1;
    }
    for b in 0..n_bodies {
        start[b + 1] += start[b];
    }
    let mut next = start.clone();
    let mut grouped = vec![(0.0, 0usize); arcs.len()];
    for (i, a) in arcs.iter().enumerate() {
        grouped[next[a.body]] = (0.0, i);
        next[a.body] += 1;
    }
    let mut loads = vec![ArcLoad::default(); n_bodies];
    let inputs = LoadInputs {
        arcs,
        reference_points,
        closed_outline,
        pressures,
        thickness,
        start: &start,
    };
    let threads = rayon::current_num_threads();
    if threads > 1 && arcs.len() >= PARALLEL_LOADS_MIN_ARCS {
        // Contiguous runs of bodies with about the same number of arcs.
        let n_pieces = threads * LOADS_PIECES_PER_THREAD;
        let mut pieces = Vec::with_capacity(n_pieces);
        let (mut loads_rest, mut grouped_rest) = (&mut loads[..], &mut grouped[..]);
        let mut first_body = 0;
        for piece in 1..=n_pieces {
            let target = arcs.len() * piece / n_pieces;
            let end_body = if piece == n_pieces {
                n_bodies
            } else {
                start
                    .partition_point(|&s| s < target)
                    .clamp(first_body, n_bodies)
            };
            let (l, l_rest) = std::mem::take(&mut loads_rest).split_at_mut(end_body - first_body);
            let count = start[end_body] - start[first_body];
            let (g, g_rest) = std::mem::take(&mut grouped_rest).split_at_mut(count);
            (loads_rest, grouped_rest) = (l_rest, g_rest);
            pieces.push((first_body, l, g));
            first_body = end_body;
        }
        pieces
            .into_par_iter()
            .with_max_len(1)
            .for_each(|(first_body, loads, grouped)| inputs.sum_bodies(first_body, loads, grouped));
    } else {
        inputs.sum_bodies(0, &mut loads, &mut grouped);
    }
    Ok(loads)
}

/// The inputs of [`pressure_loads_closed`] and the start of each body's run of arcs in
/// the grouped order.
struct LoadInputs<'a> {
    arcs: &'a [ExposedArc],
    reference_points: &'a [DVec2],
    closed_outline: &'a [bool],
    pressures: &'a [f64],
    thickness: f64,
    start: &'a [usize],
}

impl LoadInputs<'_> {
    /// The loads of bodies `first_body..first_body + loads.len()`, whose arcs (indices
    /// into `arcs`, in their order there) fill `grouped` (the key slot is scratch): each
    /// body's arcs added one by one in that order, then, for a closed outline, the gaps
    /// between its arcs by increasing angle of their start. Each body's sums involve its
    /// own arcs only, so the split into pieces does not change a bit.
    fn sum_bodies(&self, first_body: usize, loads: &mut [ArcLoad], grouped: &mut [(f64, usize)]) {
        let offset = self.start[first_body];
        for (k, total) in loads.iter_mut().enumerate() {
            let body = first_body + k;
            let group = &mut grouped[self.start[body] - offset..self.start[body + 1] - offset];
            let c = self.reference_points[body];
            for &(_, i) in group.iter() {
                let a = &self.arcs[i];
                let load =
                    arc_pressure_load(c, a.start, a.end, self.pressures[a.pore], self.thickness);
                total.force += load.force;
                total.torque += load.torque;
            }
            if !self.closed_outline[body] || group.is_empty() {
                continue;
            }
            // The angular key of each arc's start, computed once per arc (evaluated inside
            // the comparator, `atan2` cost two calls per comparison). The sort is stable,
            // so arcs with the same key keep their order in `arcs`.
            for entry in group.iter_mut() {
                entry.0 = pseudo_angle(self.arcs[entry.1].start - c);
            }
            group.sort_by(|x, y| x.0.total_cmp(&y.0));
            let m = group.len();
            for k in 0..m {
                let (this, following) = (&self.arcs[group[k].1], &self.arcs[group[(k + 1) % m].1]);
                if this.end == following.start {
                    continue;
                }
                let u = 0.5 * (self.pressures[this.pore] + self.pressures[following.pore]);
                let load = arc_pressure_load(c, this.end, following.start, u, self.thickness);
                total.force += load.force;
                total.torque += load.torque;
            }
        }
    }
}

/// A key in [0, 4) that increases with the polar angle of `d` measured counter-clockwise
/// from +x over [0, 2π) (the "diamond angle": 1 − x/(|x| + |y|) above the x axis,
/// 3 + x/(|x| + |y|) below). It orders directions as `atan2` does, with one division and
/// no transcendental function; only the cyclic order matters to the gap loads. 0 for d = 0.
#[inline]
fn pseudo_angle(d: DVec2) -> f64 {
    let l1 = d.x.abs() + d.y.abs();
    if l1 == 0.0 {
        return 0.0;
    }
    let p = d.x / l1;
    if d.y >= 0.0 { 1.0 - p } else { 3.0 + p }
}

/// One straight segment of a closed boundary polygon, for
/// [`pressure_loads_closed_with_boundary`]: its body index and end points in chain order
/// (each segment's `end` is the next one's `start`, the last one's the first one's).
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct BoundarySegment {
    /// Body index of the segment (its exposed arcs carry this body).
    pub body: usize,
    /// First end point, m.
    pub start: DVec2,
    /// Second end point (the next segment's start), m.
    pub end: DVec2,
}

/// Like [`pressure_loads_closed`], and also loads the stretches of a closed boundary
/// polygon that lie under grains: walking along `boundary` (segments in chain order), the
/// stretch between one exposed arc and the next — where a grain overlaps the wall, or
/// across a corner covered by a grain — gets the mean pressure (u_p + u_q)/2 of the two
/// arcs' pores, split at the polygon's vertices so each segment gets its own piece.
///
/// Why: a grain overlapping a wall hides a chord ~2√(rδ) of it from every pore, so
/// without this the fluid loads only the exposed fraction β of the boundary (0.96 on a
/// 400-disc ring at 100 kPa, κ = 1000) and the boundary reads p = p′ + βu instead of
/// p′ + u: an undrained sample's B tends to 1/β, not 1. The grain's own side of that
/// contact is already loaded by [`pressure_loads_closed`] with the same mean pressure, so
/// the fluid's pushes on grain and wall balance there, and a uniform pressure u loads
/// each segment with exactly u·t·(length) along its inward normal and no torque about its
/// midpoint. The arcs on a segment run against the chain direction for a counter-clockwise
/// polygon (with the interior on the left, counter-clockwise about the segment means
/// along its inner face from `end` to `start`), with it for a clockwise one; the filled
/// pieces follow the same rule. Zero-length segments are skipped. A boundary with no
/// exposed arc gets nothing.
///
/// # Errors
/// As [`pressure_loads_closed`], plus [`FluidError::ArcIndexOutOfRange`] (arc = the
/// segment's position in `boundary`) for a segment body out of range and
/// [`FluidError::NonFinitePoint`] for a non-finite end point.
pub fn pressure_loads_closed_with_boundary(
    arcs: &[ExposedArc],
    reference_points: &[DVec2],
    closed_outline: &[bool],
    boundary: &[BoundarySegment],
    pressures: &[f64],
    thickness: f64,
) -> Result<Vec<ArcLoad>> {
    let mut loads =
        pressure_loads_closed(arcs, reference_points, closed_outline, pressures, thickness)?;
    let n_bodies = reference_points.len();
    let mut position_of = vec![usize::MAX; n_bodies];
    for (k, s) in boundary.iter().enumerate() {
        if s.body >= n_bodies {
            return Err(FluidError::ArcIndexOutOfRange {
                arc: k,
                what: "boundary segment body",
                index: s.body,
                count: n_bodies,
            });
        }
        if !(s.start.is_finite() && s.end.is_finite()) {
            return Err(FluidError::NonFinitePoint {
                what: "boundary segment",
                index: k,
            });
        }
        position_of[s.body] = k;
    }
    let segments = boundary.len();
    if segments == 0 {
        return Ok(loads);
    }
    // Chain parameter of a point on segment k: k + its fraction along the segment.
    let parameter = |k: usize, p: DVec2| {
        let s = &boundary[k];
        let d = s.end - s.start;
        let length_squared = d.length_squared();
        let f = if length_squared > 0.0 {
            ((p - s.start).dot(d) / length_squared).clamp(0.0, 1.0)
        } else {
            0.0
        };
        k as f64 + f
    };
    let mut intervals: Vec<(f64, f64, usize)> = arcs
        .iter()
        .filter(|a| position_of[a.body] != usize::MAX)
        .map(|a| {
            let k = position_of[a.body];
            let (x, y) = (parameter(k, a.start), parameter(k, a.end));
            (x.min(y), x.max(y), a.pore)
        })
        .collect();
    if intervals.is_empty() {
        return Ok(loads);
    }
    intervals.sort_by(|a, b| a.0.total_cmp(&b.0));
    let signed_area: f64 = boundary
        .iter()
        .map(|s| s.start.perp_dot(s.end))
        .sum::<f64>();
    let against_chain = signed_area > 0.0;
    let m = intervals.len();
    for i in 0..m {
        let (this, following) = (intervals[i], intervals[(i + 1) % m]);
        let from = this.1;
        let mut to = following.0;
        if i + 1 == m {
            to += segments as f64;
        }
        if to <= from {
            continue;
        }
        let u = 0.5 * (pressures[this.2] + pressures[following.2]);
        let mut x = from;
        while x < to {
            let segment_end = x.floor() + 1.0;
            let y = to.min(segment_end);
            let s = &boundary[(x.floor() as usize) % segments];
            if s.start != s.end {
                let d = s.end - s.start;
                let (p, q) = (s.start + d * (x - x.floor()), s.start + d * (y - x.floor()));
                let (m_point, n_point) = if against_chain { (q, p) } else { (p, q) };
                let load =
                    arc_pressure_load(reference_points[s.body], m_point, n_point, u, thickness);
                loads[s.body].force += load.force;
                loads[s.body].torque += load.torque;
            }
            x = segment_end;
        }
    }
    Ok(loads)
}

/// The smallest pore met by [`fluid_stiffness`] and the stiffness it gives.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct SmallestPore {
    /// Pore index.
    pub pore: usize,
    /// Its area, m².
    pub area: f64,
    /// The largest k_f = B_f ℓ² t / A over its arcs, N/m.
    pub stiffness: f64,
}

/// Per-body fluid stiffness estimate for the DEM time step (SPEC §9).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct FluidStiffness {
    /// k_f per body, N/m.
    pub per_body: Vec<f64>,
    /// The smallest undrained pore with an arc, if any.
    pub smallest_pore: Option<SmallestPore>,
}

impl FluidStiffness {
    /// The largest per-body stiffness, N/m (0 if there are no bodies).
    pub fn max(&self) -> f64 {
        self.per_body.iter().copied().fold(0.0, f64::max)
    }
}

/// Fluid stiffness on every body: k_f,b = Σ over its arcs of B_f ℓ² t / A_p, with ℓ the
/// arc's chord |end − start| and A_p the area of its pore.
///
/// Why: moving the body by δ along the chord's normal changes the pore area by ≈ ℓδ, so
/// its undrained pressure by B_f ℓδ/A, and the force on the arc by that times ℓt. The sum
/// over a body's pores is an upper bound (drainage only softens it). Drained pores
/// (`drained[p]`) hold u = 0 and add nothing. Keep the DEM step below
/// FRAC·2·sqrt(m/(k_n + k_f)).
///
/// # Errors
/// Arc index and coordinate errors; [`FluidError::LengthMismatch`] for `drained`;
/// [`FluidError::InvalidPoreArea`]; [`FluidError::InvalidParameter`] for B_f or t.
pub fn fluid_stiffness(
    arcs: &[ExposedArc],
    n_bodies: usize,
    areas: &[f64],
    drained: &[bool],
    bulk_modulus: f64,
    thickness: f64,
) -> Result<FluidStiffness> {
    require_positive("bulk_modulus", bulk_modulus)?;
    require_positive("thickness", thickness)?;
    require_len("drained", areas.len(), drained.len())?;
    validate_arcs(arcs, n_bodies, areas.len())?;
    if let Some((pore, &value)) = areas
        .iter()
        .enumerate()
        .find(|(_, a)| !(a.is_finite() && **a > 0.0))
    {
        return Err(FluidError::InvalidPoreArea { pore, value });
    }
    let mut per_body = vec![0.0; n_bodies];
    let mut smallest: Option<SmallestPore> = None;
    for a in arcs {
        if drained[a.pore] {
            continue;
        }
        let area = areas[a.pore];
        let k = bulk_modulus * (a.end - a.start).length_squared() * thickness / area;
        per_body[a.body] += k;
        match &mut smallest {
            Some(s) if s.pore == a.pore => s.stiffness = s.stiffness.max(k),
            Some(s) if s.area <= area => {}
            _ => {
                smallest = Some(SmallestPore {
                    pore: a.pore,
                    area,
                    stiffness: k,
                })
            }
        }
    }
    Ok(FluidStiffness {
        per_body,
        smallest_pore: smallest,
    })
}

impl Fluid {
    /// Pressure loads of the current excess pressures on `reference_points.len()` bodies
    /// from their exposed arcs; see [`pressure_loads`].
    ///
    /// # Errors
    /// As [`pressure_loads`].
    pub fn pressure_loads(
        &self,
        arcs: &[ExposedArc],
        reference_points: &[DVec2],
    ) -> Result<Vec<ArcLoad>> {
        pressure_loads(
            arcs,
            reference_points,
            &self.pressures(),
            self.params().thickness,
        )
    }

    /// Pressure loads with contact gaps closed; see [`pressure_loads_closed`].
    ///
    /// # Errors
    /// As [`pressure_loads_closed`].
    pub fn pressure_loads_closed(
        &self,
        arcs: &[ExposedArc],
        reference_points: &[DVec2],
        closed_outline: &[bool],
    ) -> Result<Vec<ArcLoad>> {
        pressure_loads_closed(
            arcs,
            reference_points,
            closed_outline,
            &self.pressures(),
            self.params().thickness,
        )
    }

    /// Pressure loads with contact gaps and the boundary's covered stretches closed; see
    /// [`pressure_loads_closed_with_boundary`].
    ///
    /// # Errors
    /// As [`pressure_loads_closed_with_boundary`].
    pub fn pressure_loads_closed_with_boundary(
        &self,
        arcs: &[ExposedArc],
        reference_points: &[DVec2],
        closed_outline: &[bool],
        boundary: &[BoundarySegment],
    ) -> Result<Vec<ArcLoad>> {
        pressure_loads_closed_with_boundary(
            arcs,
            reference_points,
            closed_outline,
            boundary,
            &self.pressures(),
            self.params().thickness,
        )
    }

    /// Fluid stiffness on `n_bodies` bodies from their exposed arcs, with this fluid's
    /// B_f, t, pore areas and drained labels; see [`fluid_stiffness`].
    ///
    /// # Errors
    /// As [`fluid_stiffness`].
    pub fn fluid_stiffness(&self, arcs: &[ExposedArc], n_bodies: usize) -> Result<FluidStiffness> {
        fluid_stiffness(
            arcs,
            n_bodies,
            self.network().areas(),
            self.network().drained(),
            self.params().bulk_modulus,
            self.params().thickness,
        )
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_pseudo_angle_orders_directions_as_their_polar_angle() {
        // Directions at known angles, including the axes and both sides of the ±π cut.
        let mut angles: Vec<f64> = (0..720)
            .map(|k| k as f64 * std::f64::consts::TAU / 720.0)
            .collect();
        angles.extend([
            1e-9,
            std::f64::consts::PI - 1e-9,
            std::f64::consts::PI + 1e-9,
            std::f64::consts::TAU - 1e-9,
        ]);
        angles.sort_by(f64::total_cmp);
        let keys: Vec<f64> = angles
            .iter()
            .map(|&t| pseudo_angle(3.7 * DVec2::new(t.cos(), t.sin())))
            .collect();
        for (k, pair) in keys.windows(2).enumerate() {
            assert!(
                pair[0] < pair[1],
                "angles {} and {}: keys {pair:?}",
                angles[k],
                angles[k + 1]
            );
        }
        assert!(keys.iter().all(|&k| (0.0..4.0).contains(&k)));
        assert_eq!(pseudo_angle(DVec2::ZERO), 0.0);
    }
}
