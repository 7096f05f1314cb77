//! # poredem-pores
//!
//! The pore network of a 2D packing of discs and ellipses inside a ring of segments
//! (thesis 3.3.1 and 3.7, made exact in SPEC §4): pores are the faces of the contact
//! graph, their areas are exact, conduits cross the contacts, and when contacts form and
//! break the pores of consecutive steps are related in groups that conserve the fluid.
//!
//! ## What it owns
//! A [`PoreNetwork`] holds one step: the contact graph with the ring's hinges as
//! permanent edges, its rotation system and faces, every face's exact area and
//! centre-polygon centroid, the floaters and floating clusters with the pores holding
//! them, and the [`Transition`] from the previous step. Input is plain data from any
//! source: a slice of [`poredem_geometry::Ellipse`] particles, the ring as its
//! counter-clockwise vertices, and contacts as [`Body`] pairs. It knows nothing of the
//! DEM and computes no pressures (that is the fluid side's job, from [`ExposedArc`]s,
//! [`Conduit`]s and [`Transition::transfer`]).
//!
//! ## Use
//! 1. [`PoreNetwork::build`] once (the full construction, also the reference the tests
//!    hold the incremental path to);
//! 2. every DEM step (or every N), [`PoreNetwork::update`] with the new poses and the
//!    contacts that appeared and vanished since the last call: it re-traces only the
//!    faces through the bodies of changed contacts, recomputes every area, and builds the
//!    [`Transition`] by the arc rule, with work proportional to what changed
//!    ([`PoreNetwork::update_filling`] is the same with the poses written straight over
//!    the network's own, so no second copy of them exists);
//! 3. [`PoreNetwork::transfer_fluid`] maps the fluid contents `w` to the new pores,
//!    conserving `Σ w` to rounding; [`PoreNetwork::churn`] counts the step's unchanged,
//!    reshaped, split, merged and regrouped groups.
//!
//! ## Construction (SPEC §4)
//! 1. **Graph.** Vertices are the particles and the ring segments; edges the contacts and
//!    the hinges between consecutive segments. Segment `k` runs from ring vertex `k` to
//!    vertex `k+1`, interior on its left.
//! 2. **Rotation system.** Around a particle, its contacts in counter-clockwise order of
//!    the eccentric anomaly of the middle of each lens arc (for a disc, the polar angle).
//!    Around segment `k`: the hinge to segment `k+1`, then its contacts by *decreasing*
//!    position along it, then the hinge to segment `k−1`.
//! 3. **Faces**, traced with the face on the left: `next(u→v) = v→w`, `w` the predecessor
//!    of `u` around `v`. The walk of the reversed hinges is the exterior, not a pore.
//! 4. **Crossing points.** `X(u→v)` is the crossing of the two outlines on the left of
//!    `u→v` (the counter-clockwise end, about `u`, of `u`'s arc inside `v`). With a segment
//!    `S`, `X(u→S)` is the crossing with the larger position along `S`, `X(S→u)` the
//!    smaller, both clipped to the segment: a covered ring vertex is used bit for bit.
//! 5. **Area** of a walk `h₀ h₁ … h_{m−1}` (`h_k` leaving body `n_k`):
//!
//!    `A = ½ Σᵢ pᵢ × pᵢ₊₁ − Σ_k (a_k b_k / 2) Δt_k`
//!
//!    over the polygon `p = (c₀, X(h₀), c₁, X(h₁), …)` of particle centres and crossing
//!    points (a segment contributes its crossing points only — any point of its line would
//!    add nothing), where `Δt_k ∈ [0, 2π)` is the eccentric-anomaly angle swept
//!    *clockwise* about particle `n_k` from its entry point `X(h_{k−1})` to its exit point
//!    `X(h_k)`, zero when they are the same point. A dangling (degree-1) particle is a
//!    visit with `Δt > π`, no special case.
//! 6. **Classes.** A face whose crossing points are all one point (a particle covering a
//!    ring vertex) is a *null face*: area exactly 0, counted in Euler's formula, no fluid.
//!    A walk away from the ring with negative area (below half of its first particle's
//!    area, so rounding can never flip a pore) is the outer walk of a floating cluster, a
//!    *hole*. Every other interior face is a *pore*, of area
//!    `A_walk + Σ_holes A_hole − Σ_floaters π a b`. Holes and floaters belong to the
//!    innermost pore whose walk polygon winds around them (exact for any point outside all
//!    particles).
//!
//! ## Invariants (each is a test)
//! - **Area identity:** `Σ pores + Σ particles − Σ lenses − Σ caps beyond segment lines +
//!   Σ corner regions = ring area` to 1e-9 relative (measured: ≤ 1e-15 on the reference
//!   vectors).
//! - **Euler:** `V − E + F = 1 + C` ([`PoreNetwork::euler_counts`]).
//! - **Arcs:** per body, exposed arcs and lens arcs tile the outline exactly once; uniform
//!   pressure exerts no net force on a pore's walls, none on a floater.
//! - **Mass balance:** [`Transition::transfer`] conserves `Σ w` to rounding.
//! - **Incremental = full:** after every [`PoreNetwork::update`] the network equals a
//!   fresh [`PoreNetwork::build`] (faces, holes, floaters, areas, centroids) and its groups
//!   equal [`track_groups`] on the two fresh networks.
//!
//! ## Units and conventions
//! SI units, 2D: areas in m² (multiply by the thickness for volumes), lengths in m.
//! `f64` and [`glam::DVec2`] throughout. Pores are numbered `0..n_pores()`; an update
//! keeps a surviving pore's number where it can and [`Transition`] relates the two
//! numberings. Eccentric anomaly `t`: outline point `c + a cos t e₁ + b sin t e₂`.
//!
//! ## Assumptions
//! The contact list is complete (every overlapping pair listed): the construction trusts
//! it, and reports what it can detect — a listed pair that does not overlap, a crossing
//! point inside a third body ([`PoreError::TripleOverlap`]), a covered ring vertex
//! without both contacts. Between two updates no crossing point moves across a whole lens
//! (the quasi-static regime of a DEM step); the arc rule is defined for such steps.
//!
//! ## Example
//! Three discs in mutual contact inside a square ring: one triangular pore between them
//! and one pore around them; then one contact breaks and the two pores merge.
//! ```
//! use glam::DVec2;
//! use poredem_geometry::Ellipse;
//! use poredem_pores::{Body, GroupKind, PoreNetwork};
//!
//! let r = 0.51; // radius slightly above half the spacing: neighbours overlap
//! let mut particles = vec![
//!     Ellipse::disc(DVec2::new(0.0, 0.0), r)?,
//!     Ellipse::disc(DVec2::new(1.0, 0.0), r)?,
//!     Ellipse::disc(DVec2::new(0.5, 0.75_f64.sqrt()), r)?,
//! ];
//! let ring = [
//!     DVec2::new(-2.0, -2.0),
//!     DVec2::new(3.0, -2.0),
//!     DVec2::new(3.0, 3.0),
//!     DVec2::new(-2.0, 3.0),
//! ];
//! let p = Body::particle;
//! let mut network = PoreNetwork::build(&particles, &ring, &[[p(0), p(1)], [p(1), p(2)], [p(2), p(0)]])?;
//! assert_eq!(network.n_pores(), 2);
//! assert!(network.euler_counts().holds());
//! // The two pores together are the ring minus the union of the discs.
//! let lens = poredem_geometry::lens_area(&particles[0], &particles[1]).unwrap();
//! let union = 3.0 * std::f64::consts::PI * r * r - 3.0 * lens;
//! let total: f64 = network.pore_areas().iter().sum();
//! assert!((total + union - 25.0).abs() < 1e-12);
//!
//! // Disc 2 moves up: its contact with disc 0 breaks, the triangle's pore merges outward.
//! let w = network.pore_areas().to_vec(); // fluid contents at zero excess pressure
//! particles[2] = particles[2].with_pose(DVec2::new(0.7, 0.9), 0.0);
//! let churn = network.update(&particles, &ring, &[], &[[p(2), p(0)]])?;
//! assert_eq!((network.n_pores(), churn.merged), (1, 1));
//! let group = network.transition().groups().next().unwrap();
//! assert_eq!((group.old.len(), group.new.len(), group.kind), (2, 1, GroupKind::Merged));
//! let mut new_w = Vec::new();
//! network.transfer_fluid(&w, &mut new_w)?;
//! assert!((new_w[0] - (w[0] + w[1])).abs() <= 1e-15 * new_w[0]);
//! # Ok::<(), Box<dyn std::error::Error>>(())
//! ```
//!
//! ## Performance
//! Flat arrays indexed by half-edge, face slot and node; an update allocates nothing in
//! steady state. The per-step cost is one pass over all crossing points and face visits
//! (one division and a short polynomial per visit for the sector angle) plus work
//! proportional to the faces through changed contacts. The crossing pass (contiguous runs
//! of edges) and the area pass (areas, centroids and classes of every face, in contiguous
//! runs of faces) run on the caller's rayon pool once the network has
//! [`PARALLEL_AREA_MIN_VISITS`] face visits; each edge's points and each face's numbers
//! come from their own bodies and walk by the same operations, and the per-particle sums
//! run afterwards in slot order, so every result is bitwise independent of the thread
//! count.
//! `cargo xtask bench pores` measures it on 10,000 discs; the figures are in
//! `docs/pores.md`.
//!
//! ## Dependencies
//! `poredem-geometry` (outline crossings, sectors, caps), `glam` (vectors), `serde`
//! (output types the driver writes), `thiserror` (the one error enum), `pulp` (runtime
//! choice of the vector unit, AVX2 where present, for the sweep-angle loop of the area
//! pass without `unsafe`; already in the workspace through faer, with the same features),
//! `rayon` (the crossing and area passes in contiguous runs on the caller's thread pool, above
//! [`PARALLEL_AREA_MIN_VISITS`] face visits; already in the workspace through the DEM's
//! force stage and faer), `smallvec` (each node's rotation held inline in the array of
//! rotations, up to six half-edges, so the arc listings that a coupled step reads twice
//! walk the rotations without a pointer per node; already in the workspace through the
//! driver's `tracing-subscriber`).

#![warn(missing_docs)]

mod body;
mod error;
mod groups;
mod labels;
mod locate;
mod measure;
mod network;
mod sum;
mod topology;
mod transition;
mod views;

/// Deepest overlap the construction accepts between two curved outlines of which at least
/// one is a proper ellipse, as a fraction of the smaller semi-minor axis of the pair (the
/// range in which the geometry crate's crossing points are exact and two such outlines
/// cross in exactly two points). Deeper overlaps are refused with
/// [`PoreError::OverlapTooDeep`]. Disc–disc and particle–segment contacts cross in at
/// most two points at any depth and are not limited.
pub const MAX_OVERLAP_RATIO: f64 = 0.1;

pub use body::Body;
pub use error::{PoreError, RingDefect};
pub use groups::track_groups;
pub use labels::DrainedBoundary;

pub use measure::PARALLEL_AREA_MIN_VISITS;
pub use network::{FaceClass, PoreNetwork, UpdateTimes};
pub use sum::{CompensatedSum, compensated_sum};
pub use transition::{Churn, Group, GroupKind, PoreSource, Transition};
/// The README's example, compiled and run as a doctest.
#[cfg(doctest)]
#[doc = include_str!("../README.md")]
pub struct ReadmeExample;

pub use views::{
    Conduit, EulerCounts, ExposedArc, ExposedArcs, FaceView, HalfEdge, OutlineArcs, PoreView,
};
