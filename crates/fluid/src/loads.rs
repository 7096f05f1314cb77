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
//! a pore network's rotation lists them) need neither the grouping nor the sort, and the
//! plan need not even copy them: built from an [`OutlineArcs`] source
//! ([`LoadPlan::rebuild_from_outline_arcs`]) it keeps each body's arc count only and reads
//! the arcs from the source again when it sums, with the same bits.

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
        validate_arc(arc, a, n_bodies, n_pores)?;
    }
    Ok(())
}

/// Arc number `arc`: its body and pore in range and its points finite.
fn validate_arc(arc: usize, a: &ExposedArc, n_bodies: usize, n_pores: usize) -> Result<()> {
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

/// Exposed arcs that a [`LoadPlan`] reads again from their owner whenever it needs them,
/// instead of keeping a copy ([`LoadPlan::rebuild_from_outline_arcs`]): a pore network
/// already holds every arc's points, so a coupled run need not hold them twice.
///
/// Contract: [`OutlineArcs::for_each_arc`] lists the arcs grouped by body in ascending
/// body order, each closed body's counter-clockwise along its outline (the order of
/// [`LoadPlan::rebuild_in_outline_order`]), and every call lists the same arcs while a
/// plan built from the source is in use. The plan checks the grouping and each body's
/// count against what it planned ([`FluidError::ArcSourceChanged`]).
pub trait OutlineArcs: Sync {
    /// Calls `visit` on every arc of the bodies in `bodies`, in order.
    fn for_each_arc(&self, bodies: std::ops::Range<usize>, visit: impl FnMut(ExposedArc));
}

/// Every arc of a list, whatever the bodies asked for: a copying plan's build reads its own
/// arcs through it, so that it checks them all (an arc out of range or out of order
/// included).
struct EveryArc<'a>(&'a [ExposedArc]);

impl OutlineArcs for EveryArc<'_> {
    fn for_each_arc(&self, _: std::ops::Range<usize>, visit: impl FnMut(ExposedArc)) {
        self.0.iter().copied().for_each(visit);
    }
}

/// Arcs already grouped by body in outline order (found by binary search on the body).
impl OutlineArcs for [ExposedArc] {
    fn for_each_arc(&self, bodies: std::ops::Range<usize>, mut visit: impl FnMut(ExposedArc)) {
        let first = self.partition_point(|a| a.body < bodies.start);
        for a in &self[first..] {
            if a.body >= bodies.end {
                break;
            }
            visit(*a);
        }
    }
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
/// A plan of arcs in outline order can also leave the arcs with their owner
/// ([`LoadPlan::rebuild_from_outline_arcs`] with an [`OutlineArcs`] source): it then keeps
/// only each body's arc count, and its sum ([`LoadPlan::loads_with_arcs`]) reads the
/// arcs again from the source, with the same bits as a plan that copied them.
///
/// The buffers are kept between rebuilds, so a step allocates only when the plan grows.
#[derive(Clone, Debug, Default)]
pub struct LoadPlan {
    /// The arcs, unless the plan reads them from a source.
    arcs: Vec<ExposedArc>,
    reference_points: Vec<DVec2>,
    closed_outline: Vec<bool>,
    n_pores: usize,
    /// The gaps of contiguous runs of bodies, for arcs in any order (one piece unless the
    /// build was split over threads); arcs in outline order have their gaps found as they
    /// are summed.
    pieces: Vec<PlanPiece>,
    /// First body of each piece of the build and the sum, and the body count after the
    /// last.
    piece_start: Vec<usize>,
    /// Boundary stretches, added after the pieces' sums in this order.
    boundary: Vec<BoundaryStretch>,
    /// The start of each body's run of arcs in `order` (in the arcs themselves when they
    /// came in outline order).
    start: Vec<u32>,
    /// Scratch of the build: the arcs grouped by body (a stable counting sort).
    order: Vec<u32>,
    /// How the plan holds its arcs.
    layout: PlanLayout,
    /// Scratch of a build from a source: which bodies are boundary segments, their arcs
    /// and the runs of those arcs.
    is_boundary_body: Vec<bool>,
    boundary_arcs: Vec<ExposedArc>,
    boundary_runs: Vec<u32>,
}

/// How a [`LoadPlan`] holds its arcs.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
enum PlanLayout {
    /// A copy of arcs in any order, with the gaps found by angle.
    #[default]
    Any,
    /// A copy of arcs in outline order.
    Outline,
    /// No copy: arcs in outline order, read from an [`OutlineArcs`] source.
    Sourced,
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

    /// Like [`LoadPlan::rebuild_in_outline_order`] on the arcs `arcs` lists for bodies
    /// `0..reference_points.len()`, without copying them: the plan keeps each body's arc
    /// count and the boundary's stretches, and [`LoadPlan::loads_with_arcs`] and
    /// [`LoadPlan::fluid_stiffness_with_arcs`] read the arcs again from the same source.
    /// Their results are bitwise those of a plan built by
    /// [`LoadPlan::rebuild_in_outline_order`] from the same arcs. A coupled run saves the
    /// copy (48 bytes an arc, about 1.7 MB on 10,000 discs).
    ///
    /// # Errors
    /// As [`LoadPlan::rebuild_in_outline_order`]; the arc index in an error counts the
    /// arcs in the source's order.
    pub fn rebuild_from_outline_arcs<S: OutlineArcs + ?Sized>(
        &mut self,
        arcs: &S,
        reference_points: impl IntoIterator<Item = DVec2>,
        closed_outline: impl IntoIterator<Item = bool>,
        boundary: &[BoundarySegment],
        n_pores: usize,
    ) -> Result<()> {
        self.rebuild_from_outline_arcs_observed(
            arcs,
            reference_points,
            closed_outline,
            boundary,
            n_pores,
            |_| {},
        )
    }

    /// [`LoadPlan::rebuild_from_outline_arcs`], handing `observe` every arc the build reads,
    /// in the source's order, once it has passed the checks (body and pore in range,
    /// finite points, grouped by body), so another pass over the arcs can share the
    /// build's (a coupled step sums the fluid stiffness there with a
    /// [`FluidStiffnessSum`]). After an error `observe` has seen the arcs before the
    /// offending one.
    ///
    /// # Errors
    /// As [`LoadPlan::rebuild_from_outline_arcs`].
    pub fn rebuild_from_outline_arcs_observed<S: OutlineArcs + ?Sized>(
        &mut self,
        arcs: &S,
        reference_points: impl IntoIterator<Item = DVec2>,
        closed_outline: impl IntoIterator<Item = bool>,
        boundary: &[BoundarySegment],
        n_pores: usize,
        mut observe: impl FnMut(&ExposedArc),
    ) -> Result<()> {
        self.arcs.clear();
        self.reference_points.clear();
        self.reference_points.extend(reference_points);
        self.closed_outline.clear();
        self.closed_outline.extend(closed_outline);
        self.n_pores = n_pores;
        self.layout = PlanLayout::Sourced;
        let result = self.plan_grouped(boundary, &mut observe, arcs);
        self.finish_rebuild(result)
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
        let result = match order {
            ArcOrder::Any => {
                self.layout = PlanLayout::Any;
                self.plan(boundary)
            }
            ArcOrder::Outline => {
                self.layout = PlanLayout::Outline;
                let arcs = std::mem::take(&mut self.arcs);
                let result = self.plan_grouped(boundary, |_: &ExposedArc| {}, &EveryArc(&arcs));
                self.arcs = arcs;
                result
            }
        };
        self.finish_rebuild(result)
    }

    /// Leaves a plan that failed to build with no bodies.
    fn finish_rebuild(&mut self, result: Result<()>) -> Result<()> {
        if result.is_err() {
            self.n_pores = 0;
            self.reference_points.clear();
            self.closed_outline.clear();
            self.arcs.clear();
            self.pieces.clear();
            self.piece_start.clear();
            self.boundary.clear();
            self.start.clear();
        }
        result
    }

    /// The plan of arcs in any order: grouped by body (a stable counting sort), each
    /// closed body's gaps by angle.
    fn plan(&mut self, boundary: &[BoundarySegment]) -> Result<()> {
        let arcs = &self.arcs;
        let n_bodies = self.reference_points.len();
        require_len("closed_outline", n_bodies, self.closed_outline.len())?;
        require_below_u32_max(arcs.len())?;
        validate_arcs(arcs, n_bodies, self.n_pores)?;
        validate_reference_points(&self.reference_points)?;
        let start = &mut self.start;
        start.clear();
        start.resize(n_bodies + 1, 0);
        for a in arcs {
            start[a.body + 1] += 1;
        }
        for b in 0..n_bodies {
            start[b + 1] += start[b];
        }
        // Group the arcs by body (counting sort, stable: each body's arcs stay in their
        // order in `arcs`, the order `pressure_loads` adds them in).
        self.order.clear();
        self.order.resize(arcs.len(), 0);
        let mut next = start.clone();
        for (i, a) in arcs.iter().enumerate() {
            self.order[next[a.body] as usize] = i as u32;
            next[a.body] += 1;
        }
        let n_pieces = split_into_pieces(&self.start, &mut self.piece_start);
        self.pieces.resize_with(n_pieces, PlanPiece::default);
        let inputs = PlanInputs {
            arcs,
            reference_points: &self.reference_points,
            closed_outline: &self.closed_outline,
            start: &self.start,
            order: &self.order,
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
        plan_boundary(
            arcs,
            None,
            &self.reference_points,
            boundary,
            &mut self.boundary,
        )
    }

    /// The plan of arcs in outline order, read from `arcs`: each body's arc count and the boundary's stretches. The gaps
    /// are found as the plan is summed (between consecutive arcs of a body), so nothing
    /// per arc is kept.
    fn plan_grouped<S: OutlineArcs + ?Sized>(
        &mut self,
        boundary: &[BoundarySegment],
        mut observe: impl FnMut(&ExposedArc),
        arcs: &S,
    ) -> Result<()> {
        let n_bodies = self.reference_points.len();
        require_len("closed_outline", n_bodies, self.closed_outline.len())?;
        self.pieces.clear();
        self.order.clear();
        let is_boundary_body = &mut self.is_boundary_body;
        is_boundary_body.clear();
        is_boundary_body.resize(n_bodies, false);
        for s in boundary {
            if let Some(flag) = is_boundary_body.get_mut(s.body) {
                *flag = true;
            }
        }
        let start = &mut self.start;
        start.clear();
        start.resize(n_bodies + 1, 0);
        let boundary_arcs = &mut self.boundary_arcs;
        boundary_arcs.clear();
        let n_pores = self.n_pores;
        let mut count = 0;
        let mut previous = 0;
        let mut error = None;
        arcs.for_each_arc(0..n_bodies, |a| {
            if error.is_some() {
                return;
            }
            let arc = count;
            count += 1;
            let checked = require_below_u32_max(count)
                .and_then(|()| validate_arc(arc, &a, n_bodies, n_pores))
                .and_then(|()| {
                    if a.body < previous {
                        return Err(FluidError::ArcsNotGroupedByBody {
                            arc,
                            body: a.body,
                            previous,
                        });
                    }
                    Ok(())
                });
            if let Err(e) = checked {
                error = Some(e);
                return;
            }
            previous = a.body;
            start[a.body + 1] += 1;
            if is_boundary_body[a.body] {
                boundary_arcs.push(a);
            }
            observe(&a);
        });
        if let Some(e) = error {
            return Err(e);
        }
        validate_reference_points(&self.reference_points)?;
        // The boundary bodies' runs in their own list, for the boundary's stretches.
        let runs = &mut self.boundary_runs;
        runs.clear();
        runs.push(0);
        for b in 0..n_bodies {
            let own = if is_boundary_body[b] { start[b + 1] } else { 0 };
            runs.push(runs[b] + own);
        }
        for b in 0..n_bodies {
            start[b + 1] += start[b];
        }
        split_into_pieces(&self.start, &mut self.piece_start);
        self.boundary.clear();
        plan_boundary(
            &self.boundary_arcs,
            Some(&self.boundary_runs),
            &self.reference_points,
            boundary,
            &mut self.boundary,
        )
    }

    /// The exposed arcs the plan was built from (empty for a plan that reads them from a
    /// source, [`LoadPlan::rebuild_from_outline_arcs`]).
    pub fn arcs(&self) -> &[ExposedArc] {
        &self.arcs
    }

    /// The number of exposed arcs the plan was built from (also for a plan that reads them
    /// from a source).
    pub fn arc_count(&self) -> usize {
        self.start.last().map_or(0, |&n| n as usize)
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
    /// pressure that is not finite; [`FluidError::PlanKeepsNoArcs`] for a plan built from
    /// a source.
    pub fn loads(&self, pressures: &[f64], thickness: f64) -> Result<Vec<ArcLoad>> {
        match self.layout {
            PlanLayout::Sourced => Err(FluidError::PlanKeepsNoArcs),
            _ => self.loads_with_arcs(&self.arcs[..], pressures, thickness),
        }
    }

    /// [`LoadPlan::loads`] of a plan built from the source `arcs`
    /// ([`LoadPlan::rebuild_from_outline_arcs`]), reading the arcs from it again. A plan
    /// that keeps its arcs sums those, and `arcs` is not read.
    ///
    /// # Errors
    /// As [`LoadPlan::loads`], and [`FluidError::ArcSourceChanged`] if the source lists
    /// other arcs than the plan was built from (another count for a body, a body out of
    /// its run or order, a pore out of range).
    pub fn loads_with_arcs<S: OutlineArcs + ?Sized>(
        &self,
        arcs: &S,
        pressures: &[f64],
        thickness: f64,
    ) -> Result<Vec<ArcLoad>> {
        let mut loads = Vec::new();
        self.loads_with_arcs_into(arcs, pressures, thickness, &mut loads)?;
        Ok(loads)
    }

    /// [`LoadPlan::loads_with_arcs`] into `loads` (cleared, then one entry per body), so a
    /// caller that sums every step reuses one buffer: on 9,353 discs the loads are
    /// 228 KB, which glibc maps afresh for every step once its mmap threshold is fixed
    /// (`poredem::allocator`). Same bits.
    ///
    /// # Errors
    /// As [`LoadPlan::loads_with_arcs`]; `loads` then holds no meaningful values.
    pub fn loads_with_arcs_into<S: OutlineArcs + ?Sized>(
        &self,
        arcs: &S,
        pressures: &[f64],
        thickness: f64,
        loads: &mut Vec<ArcLoad>,
    ) -> Result<()> {
        require_positive("thickness", thickness)?;
        require_len("pressures", self.n_pores, pressures.len())?;
        validate_pressures(pressures)?;
        loads.clear();
        loads.resize(self.reference_points.len(), ArcLoad::default());
        match self.layout {
            PlanLayout::Any => self.sum_any(pressures, thickness, loads),
            PlanLayout::Outline => self.sum_outline(&self.arcs[..], pressures, thickness, loads)?,
            PlanLayout::Sourced => self.sum_outline(arcs, pressures, thickness, loads)?,
        }
        self.add_boundary_stretches(pressures, thickness, loads);
        Ok(())
    }

    /// [`fluid_stiffness`] of the plan's arcs, read from `arcs` for a plan built from that
    /// source (a plan that keeps its arcs uses those), with one area and one drained label
    /// per pore of the plan. Bitwise [`fluid_stiffness`] on the same arcs in the same
    /// order.
    ///
    /// # Errors
    /// As [`fluid_stiffness`], [`FluidError::LengthMismatch`] for `areas`, and
    /// [`FluidError::ArcSourceChanged`] as in [`LoadPlan::loads_with_arcs`].
    pub fn fluid_stiffness_with_arcs<S: OutlineArcs + ?Sized>(
        &self,
        arcs: &S,
        areas: &[f64],
        drained: &[bool],
        bulk_modulus: f64,
        thickness: f64,
    ) -> Result<FluidStiffness> {
        let n_bodies = self.reference_points.len();
        if self.layout != PlanLayout::Sourced {
            return fluid_stiffness(
                &self.arcs,
                n_bodies,
                areas,
                drained,
                bulk_modulus,
                thickness,
            );
        }
        require_len("areas", self.n_pores, areas.len())?;
        let mut sum = FluidStiffnessSum::new(n_bodies, areas, drained, bulk_modulus, thickness)?;
        self.for_each_planned_body(arcs, 0..n_bodies, |_, body_arcs| {
            for a in body_arcs {
                sum.add_checked(a);
            }
        })?;
        Ok(sum.finish())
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

    /// The bodies' own sums of a plan of arcs in any order: every exposed arc in its order
    /// in `arcs`, streaming through them (each body's accumulator sees its own arcs in the
    /// order of the stable grouping), then each closed body's gaps by angle.
    fn sum_any(&self, pressures: &[f64], thickness: f64, loads: &mut [ArcLoad]) {
        for a in &self.arcs {
            let c = self.reference_points[a.body];
            let load = arc_pressure_load(c, a.start, a.end, pressures[a.pore], thickness);
            loads[a.body].force += load.force;
            loads[a.body].torque += load.torque;
        }
        let work = self.piece_work(loads);
        let sum_piece = |(first_body, piece, loads): (usize, &PlanPiece, &mut [ArcLoad])| {
            for (k, total) in loads.iter_mut().enumerate() {
                self.add_gaps(first_body + k, piece, k, total, pressures, thickness);
            }
        };
        if work.len() == 1 {
            work.into_iter().for_each(sum_piece);
        } else {
            work.into_par_iter().with_max_len(1).for_each(sum_piece);
        }
    }

    /// The bodies' own sums of a plan of arcs in outline order, read from `arcs`: body by
    /// body, its arcs, then the gaps between consecutive arcs (cyclically) of a closed
    /// body, in one pass per piece of bodies (on the caller's rayon pool when the plan was
    /// built in several; each body's sum stays on one thread and in one order, so the bits
    /// do not depend on the thread count).
    fn sum_outline<S: OutlineArcs + ?Sized>(
        &self,
        arcs: &S,
        pressures: &[f64],
        thickness: f64,
        loads: &mut [ArcLoad],
    ) -> Result<()> {
        let work = self.piece_work(loads);
        let sum_piece = |(first_body, _, loads): (usize, &PlanPiece, &mut [ArcLoad])| {
            self.sum_outline_piece(arcs, first_body, loads, pressures, thickness)
        };
        if work.len() == 1 {
            work.into_iter().try_for_each(sum_piece)
        } else {
            work.into_par_iter().with_max_len(1).try_for_each(sum_piece)
        }
    }

    /// [`LoadPlan::sum_outline`] on the bodies from `first_body` on, one per entry of
    /// `loads`.
    fn sum_outline_piece<S: OutlineArcs + ?Sized>(
        &self,
        arcs: &S,
        first_body: usize,
        loads: &mut [ArcLoad],
        pressures: &[f64],
        thickness: f64,
    ) -> Result<()> {
        let bodies = first_body..first_body + loads.len();
        self.for_each_planned_body(arcs, bodies, |body, body_arcs| {
            let total = &mut loads[body - first_body];
            self.add_outline(body, body_arcs, total, pressures, thickness);
        })
    }

    /// Reads the arcs of `bodies` from the source `arcs` and calls `visit(body, its arcs)`
    /// for each body that has some, in body order, once its run is complete. Checks the
    /// source against the plan: bodies in the run and in order, pores in range, each
    /// body's count as planned; a mismatch is [`FluidError::ArcSourceChanged`] (the bodies
    /// visited before it have been visited).
    fn for_each_planned_body<S: OutlineArcs + ?Sized>(
        &self,
        arcs: &S,
        bodies: std::ops::Range<usize>,
        mut visit: impl FnMut(usize, &[ExposedArc]),
    ) -> Result<()> {
        // A plan that failed to build has no runs: it planned no arcs.
        let run_start = |b: usize| self.start.get(b).map_or(0, |&s| s as usize);
        let planned = run_start(bodies.end) - run_start(bodies.start);
        // The arcs of the body being read (a handful: one per contact).
        let mut body_arcs: Vec<ExposedArc> = Vec::with_capacity(16);
        let mut current = None;
        let mut found = 0;
        let mut in_order = true;
        let mut close_body = |body: usize, body_arcs: &[ExposedArc]| {
            let count = (self.start[body + 1] - self.start[body]) as usize;
            if count != body_arcs.len() {
                return false;
            }
            visit(body, body_arcs);
            true
        };
        arcs.for_each_arc(bodies.clone(), |a| {
            if !in_order {
                return;
            }
            let after_current = current.is_none_or(|c| a.body >= c);
            if !(bodies.contains(&a.body) && after_current && a.pore < self.n_pores) {
                in_order = false;
                return;
            }
            if current != Some(a.body) {
                if let Some(body) = current {
                    in_order = close_body(body, &body_arcs);
                }
                body_arcs.clear();
                current = Some(a.body);
            }
            body_arcs.push(a);
            found += 1;
        });
        if let (true, Some(body)) = (in_order, current) {
            in_order = close_body(body, &body_arcs);
        }
        if !in_order || found != planned {
            return Err(FluidError::ArcSourceChanged {
                first: bodies.start,
                end: bodies.end,
                found,
                planned,
            });
        }
        Ok(())
    }

    /// Adds to `total` the loads of `arcs`, the arcs of `body` in outline order, then of
    /// the gaps between consecutive ones (cyclically) if the body's outline is closed.
    fn add_outline(
        &self,
        body: usize,
        arcs: &[ExposedArc],
        total: &mut ArcLoad,
        pressures: &[f64],
        thickness: f64,
    ) {
        let c = self.reference_points[body];
        for a in arcs {
            let load = arc_pressure_load(c, a.start, a.end, pressures[a.pore], thickness);
            total.force += load.force;
            total.torque += load.torque;
        }
        if !self.closed_outline[body] {
            return;
        }
        let m = arcs.len();
        for k in 0..m {
            let (this, following) = (&arcs[k], &arcs[if k + 1 == m { 0 } else { k + 1 }]);
            if this.end == following.start {
                continue;
            }
            let u = 0.5 * (pressures[this.pore] + pressures[following.pore]);
            let load = arc_pressure_load(c, this.end, following.start, u, thickness);
            total.force += load.force;
            total.torque += load.torque;
        }
    }

    /// Adds to `total` the loads of the gaps of `body`, the `k`-th body of `piece`, in plan
    /// order (arcs in any order).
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

    /// The plan's pieces of bodies, each with its first body, its gaps (an empty piece for
    /// arcs in outline order) and its part of `loads`.
    fn piece_work<'a>(
        &'a self,
        loads: &'a mut [ArcLoad],
    ) -> Vec<(usize, &'a PlanPiece, &'a mut [ArcLoad])> {
        static NO_GAPS: PlanPiece = PlanPiece {
            gap_start: Vec::new(),
            gaps: Vec::new(),
            keyed: Vec::new(),
        };
        let n_pieces = self.piece_start.len().saturating_sub(1);
        let mut work = Vec::with_capacity(n_pieces);
        let mut rest = loads;
        for k in 0..n_pieces {
            let first_body = self.piece_start[k];
            let (l, l_rest) =
                std::mem::take(&mut rest).split_at_mut(self.piece_start[k + 1] - first_body);
            rest = l_rest;
            work.push((first_body, self.pieces.get(k).unwrap_or(&NO_GAPS), l));
        }
        work
    }
}

/// [`FluidError::InvalidParameter`] for 2³² − 1 arcs or more (a plan numbers them in `u32`).
fn require_below_u32_max(arcs: usize) -> Result<()> {
    if arcs >= u32::MAX as usize {
        return Err(FluidError::InvalidParameter {
            name: "exposed arcs of a load plan",
            value: arcs as f64,
            allowed: "below 2^32 - 1",
        });
    }
    Ok(())
}

/// Splits the bodies into contiguous runs with about the same number of arcs (`start` the
/// prefix sums of the bodies' arc counts): one run, or [`LOADS_PIECES_PER_THREAD`] per
/// thread of the caller's rayon pool from [`PARALLEL_LOADS_MIN_ARCS`] arcs on. Writes
/// each run's first body and the body count after the last into `piece_start`, and
/// returns the number of runs.
fn split_into_pieces(start: &[u32], piece_start: &mut Vec<usize>) -> usize {
    let n_bodies = start.len() - 1;
    let n_arcs = start[n_bodies] as usize;
    let threads = rayon::current_num_threads();
    let n_pieces = if threads > 1 && n_arcs >= PARALLEL_LOADS_MIN_ARCS {
        threads * LOADS_PIECES_PER_THREAD
    } else {
        1
    };
    piece_start.clear();
    piece_start.push(0);
    for k in 1..n_pieces {
        let target = (n_arcs * k / n_pieces) as u32;
        let previous = *piece_start.last().expect("starts at 0");
        piece_start.push(
            start
                .partition_point(|&s| s < target)
                .clamp(previous, n_bodies),
        );
    }
    piece_start.push(n_bodies);
    n_pieces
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
    /// The arcs grouped by body.
    order: &'a [u32],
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
    /// pieces does not change a bit. (Arcs in outline order need no plan of their gaps:
    /// [`LoadPlan::add_outline`] finds them as it sums.)
    fn plan_bodies(&self, bodies: std::ops::Range<usize>, piece: &mut PlanPiece) {
        piece.gap_start.clear();
        piece.gaps.clear();
        piece.gap_start.push(0);
        for body in bodies {
            let run = self.start[body] as usize..self.start[body + 1] as usize;
            let group = &self.order[run];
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
    let mut sum = FluidStiffnessSum::new(n_bodies, areas, drained, bulk_modulus, thickness)?;
    for a in arcs {
        sum.add_checked(a);
    }
    Ok(sum.finish())
}

/// [`fluid_stiffness`] summed arc by arc, for a caller that meets the arcs one at a time,
/// such as the build of a load plan from an arc source
/// ([`LoadPlan::rebuild_from_outline_arcs_observed`]): the same bits as [`fluid_stiffness`]
/// on the same arcs in the same order, without a list of them.
pub struct FluidStiffnessSum<'a> {
    arcs: usize,
    areas: &'a [f64],
    drained: &'a [bool],
    bulk_modulus: f64,
    thickness: f64,
    per_body: Vec<f64>,
    smallest: Option<SmallestPore>,
}

impl<'a> FluidStiffnessSum<'a> {
    /// An empty sum on `n_bodies` bodies, with one area and drained label per pore.
    ///
    /// # Errors
    /// The checks of [`fluid_stiffness`] on everything but the arcs, in its order.
    pub fn new(
        n_bodies: usize,
        areas: &'a [f64],
        drained: &'a [bool],
        bulk_modulus: f64,
        thickness: f64,
    ) -> Result<Self> {
        require_positive("bulk_modulus", bulk_modulus)?;
        require_positive("thickness", thickness)?;
        require_len("drained", areas.len(), drained.len())?;
        if let Some((pore, &value)) = areas
            .iter()
            .enumerate()
            .find(|(_, a)| !(a.is_finite() && **a > 0.0))
        {
            return Err(FluidError::InvalidPoreArea { pore, value });
        }
        Ok(Self {
            arcs: 0,
            areas,
            drained,
            bulk_modulus,
            thickness,
            per_body: vec![0.0; n_bodies],
            smallest: None,
        })
    }

    /// Adds the next arc.
    ///
    /// # Errors
    /// [`FluidError::ArcIndexOutOfRange`] for a body or pore out of range (the arc index
    /// counts the arcs added); the sum is then unchanged.
    #[inline]
    pub fn add(&mut self, a: &ExposedArc) -> Result<()> {
        let arc = self.arcs;
        if a.body >= self.per_body.len() || a.pore >= self.areas.len() {
            let (what, index, count) = if a.body >= self.per_body.len() {
                ("body", a.body, self.per_body.len())
            } else {
                ("pore", a.pore, self.areas.len())
            };
            return Err(FluidError::ArcIndexOutOfRange {
                arc,
                what,
                index,
                count,
            });
        }
        self.arcs += 1;
        self.add_checked(a);
        Ok(())
    }

    /// [`FluidStiffnessSum::add`] of an arc whose body and pore are in range.
    #[inline]
    fn add_checked(&mut self, a: &ExposedArc) {
        if self.drained[a.pore] {
            return;
        }
        let area = self.areas[a.pore];
        // The pressure law's compliant area (MIN_COMPLIANT_AREA_RATIO): a sliver pore below
        // it is as stiff as one at it, not stiffer.
        let compliant_area = area.max(crate::transient::min_compliant_area(self.thickness));
        let k = self.bulk_modulus * (a.end - a.start).length_squared() * self.thickness
            / compliant_area;
        self.per_body[a.body] += k;
        match &mut self.smallest {
            Some(s) if s.pore == a.pore => s.stiffness = s.stiffness.max(k),
            Some(s) if s.area <= area => {}
            _ => {
                self.smallest = Some(SmallestPore {
                    pore: a.pore,
                    area,
                    stiffness: k,
                })
            }
        }
    }

    /// The stiffness of the arcs added.
    pub fn finish(self) -> FluidStiffness {
        FluidStiffness {
            per_body: self.per_body,
            smallest_pore: self.smallest,
        }
    }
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

    /// [`Fluid::planned_loads`] of a plan that reads its arcs from `arcs`; see
    /// [`LoadPlan::loads_with_arcs`].
    ///
    /// # Errors
    /// As [`LoadPlan::loads_with_arcs`].
    pub fn planned_loads_with_arcs<S: OutlineArcs + ?Sized>(
        &self,
        plan: &LoadPlan,
        arcs: &S,
    ) -> Result<Vec<ArcLoad>> {
        plan.loads_with_arcs(arcs, &self.pressures(), self.params().thickness)
    }

    /// [`Fluid::planned_loads_with_arcs`] into a caller's buffer; see
    /// [`LoadPlan::loads_with_arcs_into`].
    ///
    /// # Errors
    /// As [`LoadPlan::loads_with_arcs`].
    pub fn planned_loads_with_arcs_into<S: OutlineArcs + ?Sized>(
        &self,
        plan: &LoadPlan,
        arcs: &S,
        loads: &mut Vec<ArcLoad>,
    ) -> Result<()> {
        plan.loads_with_arcs_into(arcs, &self.pressures(), self.params().thickness, loads)
    }

    /// [`Fluid::fluid_stiffness`] on the arcs of `plan`, read from `arcs` for a plan built
    /// from that source; see [`LoadPlan::fluid_stiffness_with_arcs`].
    ///
    /// # Errors
    /// As [`LoadPlan::fluid_stiffness_with_arcs`].
    pub fn planned_fluid_stiffness<S: OutlineArcs + ?Sized>(
        &self,
        plan: &LoadPlan,
        arcs: &S,
    ) -> Result<FluidStiffness> {
        plan.fluid_stiffness_with_arcs(
            arcs,
            self.network().areas(),
            self.network().drained(),
            self.params().bulk_modulus,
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
