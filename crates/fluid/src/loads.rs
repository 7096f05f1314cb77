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
//!
//! **Plan, then sum.** The closed-outline loads split into a pressure-independent
//! [`LoadPlan`] (the arcs grouped by body, the gaps between them found by sorting each
//! body's arcs by angle, the boundary's covered stretches) and one pass that multiplies in
//! the pressures ([`LoadPlan::loads`]). The one-shot functions build a plan and sum it; a
//! coupled step builds the plan while the fluid is still taking the new network and only
//! sums once the pressures are solved. Both give the same bits: the sum calls
//! [`arc_pressure_load`] on the same points and pressures in the same order. Arcs that
//! come grouped by body and in outline order ([`LoadPlan::rebuild_in_outline_order`], as
//! a pore network's rotation lists them) need neither the grouping nor the sort.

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
    validate_reference_points(reference_points)?;
    validate_pressures(pressures)
}

/// Every body reference point finite, or [`FluidError::NonFinitePoint`] for the first.
fn validate_reference_points(reference_points: &[DVec2]) -> Result<()> {
    match reference_points.iter().position(|c| !c.is_finite()) {
        Some(index) => Err(FluidError::NonFinitePoint {
            what: "body reference point",
            index,
        }),
        None => Ok(()),
    }
}

/// Every pressure finite, or [`FluidError::InvalidPoreValue`] for the first.
fn validate_pressures(pressures: &[f64]) -> Result<()> {
    match pressures.iter().enumerate().find(|(_, u)| !u.is_finite()) {
        Some((pore, &value)) => Err(FluidError::InvalidPoreValue {
            pore,
            name: "pressure",
            value,
            allowed: "finite",
        }),
        None => Ok(()),
    }
}

/// Fewest exposed arcs for which [`pressure_loads_closed`] sums the bodies' loads on the
/// rayon pool; below it one piece runs on the calling thread. Chosen by measurement on
/// the project machine: with the split forced at every size, 2 threads gained nothing up
/// to 13,500 arcs (0.76–1.03×), 1.03–1.10× at 22,496 and 1.20–1.39× at 44,996 (docs/fluid.md,
/// Performance), so the split starts between the last size without and the first with a
/// gain.
pub const PARALLEL_LOADS_MIN_ARCS: usize = 16_384;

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
    pressure_loads_closed_with_boundary(
        arcs,
        reference_points,
        closed_outline,
        &[],
        pressures,
        thickness,
    )
}

/// Pieces per thread of the parallel load plans and sums: contiguous runs of bodies with
/// about the same number of arcs, handed out one by one.
const LOADS_PIECES_PER_THREAD: usize = 4;

/// The gap inside a contact on a body's outline, from the end of arc `first` to the start
/// of arc `second` (indices into the plan's arcs), loaded by the mean pressure of their
/// pores.
#[derive(Clone, Copy, Debug)]
struct Gap {
    first: u32,
    second: u32,
}

/// A stretch of the boundary under a grain: its body, end points and the two pores whose
/// mean pressure loads it.
#[derive(Clone, Copy, Debug)]
struct BoundaryStretch {
    body: usize,
    start: DVec2,
    end: DVec2,
    pores: [usize; 2],
}

/// The gaps of a contiguous run of bodies, each body's by angle.
#[derive(Clone, Debug, Default)]
struct PlanPiece {
    /// `gaps[gap_start[k]..gap_start[k + 1]]` belong to the piece's body k.
    gap_start: Vec<u32>,
    gaps: Vec<Gap>,
    /// Scratch: (angular key, arc) of one body's arcs.
    keyed: Vec<(f64, u32)>,
}

/// The pressure-independent part of [`pressure_loads_closed_with_boundary`], holding its
/// inputs: the exposed arcs and the bodies' reference points and closed-outline flags,
/// each body's chords in summation order (its arcs as listed, then the gaps between them
/// by angle, or in the given order for arcs in outline order) and the stretches of the
/// boundary under grains. Built from the geometry
/// alone, so a caller can build it while the pressures are still being solved for, then
/// turn any pressures into loads with [`LoadPlan::loads`] (one pass, no sorting). The
/// loads are bitwise those of [`pressure_loads_closed_with_boundary`] on the same inputs,
/// whatever the thread count.
///
/// The buffers are kept between rebuilds, so a step allocates only when the plan grows.
#[derive(Clone, Debug, Default)]
pub struct LoadPlan {
    arcs: Vec<ExposedArc>,
    reference_points: Vec<DVec2>,
    closed_outline: Vec<bool>,
    n_pores: usize,
    /// Contiguous runs of bodies (one unless the build was split over threads).
    pieces: Vec<PlanPiece>,
    /// First body of each piece, and the body count after the last.
    piece_start: Vec<usize>,
    /// Boundary stretches, added after the pieces' sums in this order.
    boundary: Vec<BoundaryStretch>,
    /// The start of each body's run of arcs in `order` (in `arcs` itself when the arcs
    /// came in outline order).
    start: Vec<u32>,
    /// Scratch of the build: the arcs grouped by body (a stable counting sort).
    order: Vec<u32>,
    /// Whether the arcs came grouped by body in outline order ([`LoadPlan::loads`] then
    /// sums each body's arcs and gaps in one pass).
    grouped: bool,
}

impl LoadPlan {
    /// Rebuilds the plan for `n_pores` pores from `arcs`, one reference point and one
    /// closed-outline flag per body, and the boundary polygon in chain order (empty for
    /// none); see [`pressure_loads_closed`] and [`pressure_loads_closed_with_boundary`]
    /// for what each part loads. From [`PARALLEL_LOADS_MIN_ARCS`] arcs on, the bodies are
    /// planned on the caller's rayon pool in contiguous runs.
    ///
    /// # Errors
    /// [`FluidError::LengthMismatch`] for `closed_outline`; [`FluidError::ArcIndexOutOfRange`]
    /// and [`FluidError::NonFinitePoint`] for an arc, a reference point or a boundary
    /// segment (body or pore out of range, non-finite point); [`FluidError::InvalidParameter`]
    /// for 2³² − 1 arcs or more. On error the plan has no bodies.
    pub fn rebuild(
        &mut self,
        arcs: impl IntoIterator<Item = ExposedArc>,
        reference_points: impl IntoIterator<Item = DVec2>,
        closed_outline: impl IntoIterator<Item = bool>,
        boundary: &[BoundarySegment],
        n_pores: usize,
    ) -> Result<()> {
        self.rebuild_with(
            arcs,
            reference_points,
            closed_outline,
            boundary,
            n_pores,
            ArcOrder::Any,
        )
    }

    /// Like [`LoadPlan::rebuild`], for arcs that come grouped by body in ascending body
    /// order, each closed body's arcs counter-clockwise along its outline (starting from
    /// any of them), as a pore network lists them from its rotation system. The plan then
    /// needs no grouping and no sort: each closed body's gaps lie between its consecutive
    /// arcs, cyclically, and are summed in that order. The gaps are the same as
    /// [`LoadPlan::rebuild`] finds by angle (for outlines star-shaped about their reference
    /// point, such as ellipses about their centres); the loads differ from its loads by the
    /// order of rounding only, and are bitwise the same on any number of threads.
    ///
    /// The grouping is checked. The counter-clockwise order within a body is the caller's
    /// promise and is not checked: arcs out of that order load the wrong stretches of the
    /// outline (finite values, never NaN).
    ///
    /// # Errors
    /// As [`LoadPlan::rebuild`], plus [`FluidError::ArcsNotGroupedByBody`].
    pub fn rebuild_in_outline_order(
        &mut self,
        arcs: impl IntoIterator<Item = ExposedArc>,
        reference_points: impl IntoIterator<Item = DVec2>,
        closed_outline: impl IntoIterator<Item = bool>,
        boundary: &[BoundarySegment],
        n_pores: usize,
    ) -> Result<()> {
        self.rebuild_with(
            arcs,
            reference_points,
            closed_outline,
            boundary,
            n_pores,
            ArcOrder::Outline,
        )
    }

    fn rebuild_with(
        &mut self,
        arcs: impl IntoIterator<Item = ExposedArc>,
        reference_points: impl IntoIterator<Item = DVec2>,
        closed_outline: impl IntoIterator<Item = bool>,
        boundary: &[BoundarySegment],
        n_pores: usize,
        order: ArcOrder,
    ) -> Result<()> {
        self.arcs.clear();
        self.arcs.extend(arcs);
        trim_excess(&mut self.arcs);
        self.reference_points.clear();
        self.reference_points.extend(reference_points);
        self.closed_outline.clear();
        self.closed_outline.extend(closed_outline);
        self.n_pores = n_pores;
        self.grouped = order == ArcOrder::Outline;
        let result = self.plan(boundary, order);
        if result.is_err() {
            self.n_pores = 0;
            self.reference_points.clear();
            self.closed_outline.clear();
            self.arcs.clear();
            self.pieces.clear();
            self.piece_start.clear();
            self.boundary.clear();
        }
        result
    }

    fn plan(&mut self, boundary: &[BoundarySegment], arc_order: ArcOrder) -> Result<()> {
        let arcs = &self.arcs;
        let n_bodies = self.reference_points.len();
        require_len("closed_outline", n_bodies, self.closed_outline.len())?;
        if arcs.len() >= u32::MAX as usize {
            return Err(FluidError::InvalidParameter {
                name: "exposed arcs of a load plan",
                value: arcs.len() as f64,
                allowed: "below 2^32 - 1",
            });
        }
        validate_arcs(arcs, n_bodies, self.n_pores)?;
        validate_reference_points(&self.reference_points)?;
        let start = &mut self.start;
        start.clear();
        start.resize(n_bodies + 1, 0);
        if arc_order == ArcOrder::Outline {
            // Already grouped: each body's run is where its arcs are.
            let mut previous = 0;
            for (i, a) in arcs.iter().enumerate() {
                if a.body < previous {
                    return Err(FluidError::ArcsNotGroupedByBody {
                        arc: i,
                        body: a.body,
                        previous,
                    });
                }
                previous = a.body;
                start[a.body + 1] += 1;
            }
        } else {
            for a in arcs {
                start[a.body + 1] += 1;
            }
        }
        for b in 0..n_bodies {
            start[b + 1] += start[b];
        }
        self.order.clear();
        if arc_order == ArcOrder::Any {
            // Group the arcs by body (counting sort, stable: each body's arcs stay in
            // their order in `arcs`, the order `pressure_loads` adds them in).
            self.order.resize(arcs.len(), 0);
            let mut next = start.clone();
            for (i, a) in arcs.iter().enumerate() {
                self.order[next[a.body] as usize] = i as u32;
                next[a.body] += 1;
            }
        }
        let threads = rayon::current_num_threads();
        let n_pieces = if threads > 1 && arcs.len() >= PARALLEL_LOADS_MIN_ARCS {
            threads * LOADS_PIECES_PER_THREAD
        } else {
            1
        };
        // Contiguous runs of bodies with about the same number of arcs.
        self.piece_start.clear();
        self.piece_start.push(0);
        for k in 1..n_pieces {
            let target = (arcs.len() * k / n_pieces) as u32;
            let previous = *self.piece_start.last().expect("starts at 0");
            self.piece_start.push(
                start
                    .partition_point(|&s| s < target)
                    .clamp(previous, n_bodies),
            );
        }
        self.piece_start.push(n_bodies);
        self.pieces.resize_with(n_pieces, PlanPiece::default);
        let inputs = PlanInputs {
            arcs,
            reference_points: &self.reference_points,
            closed_outline: &self.closed_outline,
            start: &self.start,
            order: (arc_order == ArcOrder::Any).then_some(&self.order[..]),
        };
        let piece_start = &self.piece_start;
        if n_pieces == 1 {
            inputs.plan_bodies(0..n_bodies, &mut self.pieces[0]);
        } else {
            self.pieces
                .par_iter_mut()
                .with_max_len(1)
                .enumerate()
                .for_each(|(k, piece)| {
                    inputs.plan_bodies(piece_start[k]..piece_start[k + 1], piece)
                });
        }
        self.boundary.clear();
        // Grouped arcs: a segment's arcs are its run, so the boundary reads only those.
        let runs = (arc_order == ArcOrder::Outline).then_some(&self.start[..]);
        plan_boundary(
            arcs,
            runs,
            &self.reference_points,
            boundary,
            &mut self.boundary,
        )
    }

    /// The exposed arcs the plan was built from.
    pub fn arcs(&self) -> &[ExposedArc] {
        &self.arcs
    }

    /// The bodies' reference points the plan was built from (one per body).
    pub fn reference_points(&self) -> &[DVec2] {
        &self.reference_points
    }

    /// The loads of `pressures` (one per pore, Pa) through thickness `thickness` (m), one
    /// per body: each body's arcs in their order in the plan's arcs, then its gaps by angle
    /// (on the caller's rayon pool when the plan was built in pieces), then the boundary
    /// stretches.
    ///
    /// # Errors
    /// [`FluidError::InvalidParameter`] for t not > 0; [`FluidError::LengthMismatch`]
    /// unless there is one pressure per pore; [`FluidError::InvalidPoreValue`] for a
    /// pressure that is not finite.
    pub fn loads(&self, pressures: &[f64], thickness: f64) -> Result<Vec<ArcLoad>> {
        require_positive("thickness", thickness)?;
        require_len("pressures", self.n_pores, pressures.len())?;
        validate_pressures(pressures)?;
        let mut loads = vec![ArcLoad::default(); self.reference_points.len()];
        if self.grouped {
            self.sum_grouped(pressures, thickness, &mut loads);
            self.add_boundary_stretches(pressures, thickness, &mut loads);
            return Ok(loads);
        }
        // Every exposed arc in its order in `arcs`, streaming through them: each body's
        // accumulator sees its own arcs in the order of the (stable) grouping.
        for a in &self.arcs {
            let c = self.reference_points[a.body];
            let load = arc_pressure_load(c, a.start, a.end, pressures[a.pore], thickness);
            loads[a.body].force += load.force;
            loads[a.body].torque += load.torque;
        }
        // Then each closed body's gaps by angle.
        self.for_each_body(&mut loads, |body, k, piece, total| {
            self.add_gaps(body, piece, k, total, pressures, thickness);
        });
        self.add_boundary_stretches(pressures, thickness, &mut loads);
        Ok(loads)
    }

    /// The boundary stretches under grains, after every body's own sum, in plan order.
    fn add_boundary_stretches(&self, pressures: &[f64], thickness: f64, loads: &mut [ArcLoad]) {
        for s in &self.boundary {
            let u = 0.5 * (pressures[s.pores[0]] + pressures[s.pores[1]]);
            let load =
                arc_pressure_load(self.reference_points[s.body], s.start, s.end, u, thickness);
            loads[s.body].force += load.force;
            loads[s.body].torque += load.torque;
        }
    }

    /// [`LoadPlan::loads`] of a plan of arcs in outline order: body by body, its run of
    /// arcs then its gaps, in one pass (the same additions in the same order as the
    /// two-pass sum, so the same bits), then the boundary stretches. Pieces of bodies go to
    /// the caller's rayon pool as the plan was built.
    fn sum_grouped(&self, pressures: &[f64], thickness: f64, loads: &mut [ArcLoad]) {
        self.for_each_body(loads, |body, k, piece, total| {
            let c = self.reference_points[body];
            let run = self.start[body] as usize..self.start[body + 1] as usize;
            for a in &self.arcs[run] {
                let load = arc_pressure_load(c, a.start, a.end, pressures[a.pore], thickness);
                total.force += load.force;
                total.torque += load.torque;
            }
            self.add_gaps(body, piece, k, total, pressures, thickness);
        });
    }

    /// Adds to `total` the loads of the gaps of `body`, the `k`-th body of `piece`, in plan
    /// order.
    fn add_gaps(
        &self,
        body: usize,
        piece: &PlanPiece,
        k: usize,
        total: &mut ArcLoad,
        pressures: &[f64],
        thickness: f64,
    ) {
        let c = self.reference_points[body];
        let gaps = piece.gap_start[k] as usize..piece.gap_start[k + 1] as usize;
        for gap in &piece.gaps[gaps] {
            let (this, following) = (
                &self.arcs[gap.first as usize],
                &self.arcs[gap.second as usize],
            );
            let u = 0.5 * (pressures[this.pore] + pressures[following.pore]);
            let load = arc_pressure_load(c, this.end, following.start, u, thickness);
            total.force += load.force;
            total.torque += load.torque;
        }
    }

    /// Calls `add(body, k, piece, total)` for every body, `k` being its place in its
    /// piece, handing the pieces to the caller's rayon pool when the plan was built in
    /// several (each body's sum stays on one thread and in one order, so the bits do not
    /// depend on the thread count).
    fn for_each_body(
        &self,
        loads: &mut [ArcLoad],
        add: impl Fn(usize, usize, &PlanPiece, &mut ArcLoad) + Sync,
    ) {
        let sum_piece = |first_body: usize, piece: &PlanPiece, loads: &mut [ArcLoad]| {
            for (k, total) in loads.iter_mut().enumerate() {
                add(first_body + k, k, piece, total);
            }
        };
        if self.pieces.len() == 1 {
            sum_piece(0, &self.pieces[0], loads);
        } else {
            let mut work = Vec::with_capacity(self.pieces.len());
            let mut rest = loads;
            for (k, piece) in self.pieces.iter().enumerate() {
                let first_body = self.piece_start[k];
                let (l, l_rest) =
                    std::mem::take(&mut rest).split_at_mut(self.piece_start[k + 1] - first_body);
                rest = l_rest;
                work.push((first_body, piece, l));
            }
            work.into_par_iter()
                .with_max_len(1)
                .for_each(|(first_body, piece, loads)| sum_piece(first_body, piece, loads));
        }
    }
}

/// Gives back a reused buffer's excess capacity once it is more than a quarter above its
/// length, keeping an eighth as headroom. The arcs may come from an iterator of unknown
/// length, so `Vec`'s doubling would otherwise leave up to half of the buffer (one of a
/// coupled run's largest, about 2 MB on 10,000 discs) unused for the whole run; the count
/// changes by a few arcs per step, so the trim reallocates rarely.
fn trim_excess<T>(buffer: &mut Vec<T>) {
    let len = buffer.len();
    if buffer.capacity() > len + len / 4 {
        buffer.shrink_to(len + len / 8);
    }
}

/// The inputs of a [`LoadPlan`] build, the start of each body's run in `order` and the
/// arcs grouped by body.
struct PlanInputs<'a> {
    arcs: &'a [ExposedArc],
    reference_points: &'a [DVec2],
    closed_outline: &'a [bool],
    start: &'a [u32],
    /// The arcs grouped by body, or `None` when `arcs` is grouped and in outline order.
    order: Option<&'a [u32]>,
}

/// How the arcs of a [`LoadPlan`] build are ordered.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
enum ArcOrder {
    /// Any order: the plan groups them by body and sorts each body's by angle.
    Any,
    /// Grouped by body in ascending order, each body's counter-clockwise along its outline.
    Outline,
}

impl PlanInputs<'_> {
    /// The gaps of `bodies` with closed outlines: between consecutive arcs by increasing
    /// angle of their start. Each body's gaps involve its own arcs only, so the split into
    /// pieces does not change a bit.
    fn plan_bodies(&self, bodies: std::ops::Range<usize>, piece: &mut PlanPiece) {
        piece.gap_start.clear();
        piece.gaps.clear();
        piece.gap_start.push(0);
        for body in bodies {
            let run = self.start[body] as usize..self.start[body + 1] as usize;
            let Some(order) = self.order else {
                // Outline order: the gaps lie between consecutive arcs, cyclically.
                if self.closed_outline[body] && !run.is_empty() {
                    let (first, last) = (run.start, run.end - 1);
                    for k in run {
                        let next = if k == last { first } else { k + 1 };
                        if self.arcs[k].end == self.arcs[next].start {
                            continue;
                        }
                        piece.gaps.push(Gap {
                            first: k as u32,
                            second: next as u32,
                        });
                    }
                }
                piece.gap_start.push(piece.gaps.len() as u32);
                continue;
            };
            let group = &order[run];
            if self.closed_outline[body] && !group.is_empty() {
                // The angular key of each arc's start, computed once per arc (evaluated
                // inside the comparator, `atan2` cost two calls per comparison). The sort
                // is stable, so arcs with the same key keep their order in `arcs`.
                let c = self.reference_points[body];
                let keyed = &mut piece.keyed;
                keyed.clear();
                keyed.extend(
                    group
                        .iter()
                        .map(|&i| (pseudo_angle(self.arcs[i as usize].start - c), i)),
                );
                keyed.sort_by(|x, y| x.0.total_cmp(&y.0));
                let m = keyed.len();
                for k in 0..m {
                    let (first, second) = (keyed[k].1, keyed[(k + 1) % m].1);
                    if self.arcs[first as usize].end == self.arcs[second as usize].start {
                        continue;
                    }
                    piece.gaps.push(Gap { first, second });
                }
            }
            piece.gap_start.push(piece.gaps.len() as u32);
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
    require_positive("thickness", thickness)?;
    let mut plan = LoadPlan::default();
    plan.rebuild(
        arcs.iter().copied(),
        reference_points.iter().copied(),
        closed_outline.iter().copied(),
        boundary,
        pressures.len(),
    )?;
    plan.loads(pressures, thickness)
}

/// The boundary stretches of [`pressure_loads_closed_with_boundary`], in their summation
/// order.
///
/// `runs`, for arcs grouped by body in ascending order, gives each body's run of arcs
/// (`runs[b]..runs[b + 1]`): then only the segments' runs are read, in body order, which is
/// the order the filter over all arcs meets them in, so the stretches are the same.
fn plan_boundary(
    arcs: &[ExposedArc],
    runs: Option<&[u32]>,
    reference_points: &[DVec2],
    boundary: &[BoundarySegment],
    stretches: &mut Vec<BoundaryStretch>,
) -> Result<()> {
    let n_bodies = reference_points.len();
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
    }
    let segments = boundary.len();
    if segments == 0 {
        return Ok(());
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
    let interval = |k: usize, a: &ExposedArc| {
        let (x, y) = (parameter(k, a.start), parameter(k, a.end));
        (x.min(y), x.max(y), a.pore)
    };
    let mut intervals: Vec<(f64, f64, usize)> = match runs {
        Some(runs) => {
            // The segments in body order, each with its position in the chain.
            let mut by_body: Vec<(usize, usize)> = boundary
                .iter()
                .enumerate()
                .map(|(k, s)| (s.body, k))
                .collect();
            // A body listed twice keeps its last position, as in the filter below.
            by_body.sort_unstable_by_key(|&(body, k)| (body, usize::MAX - k));
            by_body.dedup_by_key(|entry| entry.0);
            by_body
                .iter()
                .flat_map(|&(body, k)| {
                    let run = runs[body] as usize..runs[body + 1] as usize;
                    arcs[run].iter().map(move |a| interval(k, a))
                })
                .collect()
        }
        None => {
            let mut position_of = vec![usize::MAX; n_bodies];
            for (k, s) in boundary.iter().enumerate() {
                position_of[s.body] = k;
            }
            arcs.iter()
                .filter(|a| position_of[a.body] != usize::MAX)
                .map(|a| interval(position_of[a.body], a))
                .collect()
        }
    };
    if intervals.is_empty() {
        return Ok(());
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
        let mut x = from;
        while x < to {
            let segment_end = x.floor() + 1.0;
            let y = to.min(segment_end);
            let s = &boundary[(x.floor() as usize) % segments];
            if s.start != s.end {
                let d = s.end - s.start;
                let (p, q) = (s.start + d * (x - x.floor()), s.start + d * (y - x.floor()));
                let (m_point, n_point) = if against_chain { (q, p) } else { (p, q) };
                stretches.push(BoundaryStretch {
                    body: s.body,
                    start: m_point,
                    end: n_point,
                    pores: [this.2, following.2],
                });
            }
            x = segment_end;
        }
    }
    Ok(())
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
/// arc's chord |end − start| and A_p the area of its pore, floored like the pressure law's
/// compliant volume at [`crate::MIN_COMPLIANT_AREA_RATIO`]·t² (the smallest pore is
/// reported with its true area).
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
        // The pressure law's compliant area (MIN_COMPLIANT_AREA_RATIO): a sliver pore below
        // it is as stiff as one at it, not stiffer.
        let compliant_area = area.max(crate::transient::min_compliant_area(thickness));
        let k = bulk_modulus * (a.end - a.start).length_squared() * thickness / compliant_area;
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

    /// The loads of the current excess pressures through `plan` (built for this fluid's
    /// pores); see [`LoadPlan::loads`].
    ///
    /// # Errors
    /// As [`LoadPlan::loads`].
    pub fn planned_loads(&self, plan: &LoadPlan) -> Result<Vec<ArcLoad>> {
        plan.loads(&self.pressures(), self.params().thickness)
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
