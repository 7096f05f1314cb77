//! # poredem-pores
//!
//! The pore network of a 2D packing of discs and ellipses inside a ring of segments
//! (thesis 3.3.1 and 3.7, made exact in SPEC §4): pores are the faces of the contact
//! graph; their areas are exact; conduits cross the contacts; and when contacts form and
//! break, pores are related between steps in groups that conserve the fluid exactly.
//!
//! ## What it owns
//! A [`PoreNetwork`] holds one step: the contact graph with the ring's hinges as
//! permanent edges, its rotation system and faces, each face's exact area and centroid,
//! the floaters and floating clusters and the pores holding them, and the
//! [`Transition`] from the previous step. It takes particles and contacts as plain
//! slices ([`poredem_geometry::Ellipse`] and [`Body`] pairs) from any source and knows
//! nothing of the DEM.
//!
//! ## Construction (SPEC §4)
//! 1. **Graph.** Vertices are the particles and the ring segments, edges the contacts
//!    and the hinges between consecutive segments.
//! 2. **Rotation system.** Around a particle, its contacts are ordered counter-clockwise
//!    by the eccentric anomaly of the middle of each lens arc (for a disc: the polar
//!    angle). Around segment `k`: the hinge to segment `k+1`, then its contacts by
//!    *decreasing* position along it, then the hinge to segment `k−1`.
//! 3. **Faces** are traced with the face on the left: `next(u→v) = v→w`, `w` the
//!    predecessor of `u` around `v`. The walk of the reversed hinges is the exterior.
//! 4. **Crossing points.** X(u→v) is the crossing of the two outlines on the left of
//!    u→v (the counter-clockwise end, about u, of u's arc inside v). With a segment S,
//!    X(u→S) is the crossing with the larger position along S, X(S→u) the smaller, both
//!    clipped to the segment — a covered ring vertex is used bit for bit.
//! 5. **Area** of a walk `h₀ h₁ … h_{m−1}` visiting bodies `n₀ n₁ …`:
//!
//!    `A = ½ Σ (p_i × p_{i+1})  −  Σ_{particle visits k} (a_k b_k / 2) · Δt_k`
//!
//!    over the polygon `c₀, X(h₀), c₁, X(h₁), …` (a segment contributes its crossing
//!    points only), where `Δt_k ∈ [0, 2π)` is the eccentric-anomaly angle swept
//!    *clockwise* from the entry point `X(h_{k−1})` to the exit point `X(h_k)` (zero when
//!    they are the same point). A dangling particle is simply a visit with `Δt > π`.
//! 6. **Classes.** A face whose crossing points are all one point (a particle covering a
//!    ring vertex) is a *null face*: area exactly 0, no fluid. A walk with negative area
//!    not touching the ring is the outer walk of a floating cluster — a *hole*. Every
//!    other interior face is a *pore*; its area is its walk's area plus its holes' (negative)
//!    walk areas minus its floaters' areas. Holes and floaters are placed in the
//!    innermost pore whose walk polygon winds around them.
//!
//! ## Invariants (tested)
//! - **Area identity:** `Σ pores + Σ particles − Σ lenses − Σ caps beyond segment lines +
//!   Σ corner regions = ring area`, to 1e-9 relative.
//! - **Euler:** `V − E + F = 1 + C` ([`PoreNetwork::euler_counts`]).
//! - **Mass balance:** [`Transition::transfer`] conserves `Σ w` to rounding.
//! - [`PoreNetwork::update`] gives the same faces, areas and groups as a fresh
//!   [`PoreNetwork::build`] followed by [`track_groups`].
//!
//! ## Units and conventions
//! SI units, 2D: areas in m² (multiply by the thickness `t` for volumes). `f64` and
//! [`glam::DVec2`] throughout. Pores are numbered `0..n_pores()` per step; the
//! [`Transition`] relates consecutive numberings. Ring segment `k` runs from ring
//! vertex `k` to vertex `k+1`, interior on its left.
//!
//! ## Example
//! Three discs in mutual contact inside a square ring: one triangular pore between them
//! and one pore around them.
//! ```
//! use glam::DVec2;
//! use poredem_geometry::Ellipse;
//! use poredem_pores::{Body, PoreNetwork};
//!
//! let r = 0.51; // radius slightly above half the spacing: neighbours overlap
//! let particles = [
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
//! let contacts = [[p(0), p(1)], [p(1), p(2)], [p(2), p(0)]];
//! let network = PoreNetwork::build(&particles, &ring, &contacts)?;
//! assert_eq!(network.n_pores(), 2);
//! assert!(network.euler_counts().holds());
//! // The pore around the triangle is the ring minus the union of the discs.
//! let union = 3.0 * std::f64::consts::PI * r * r
//!     - 3.0 * poredem_geometry::lens_area(&particles[0], &particles[1]).unwrap();
//! let total: f64 = network.pore_areas().iter().sum();
//! assert!((total + union - 25.0).abs() < 1e-12);
//! # Ok::<(), Box<dyn std::error::Error>>(())
//! ```
//!
//! ## Dependencies
//! `poredem-geometry` (crossings, sectors), `glam` (vectors), `serde` (output types the
//! driver writes), `thiserror` (the one error enum).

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

pub use body::Body;
pub use error::{PoreError, RingDefect};
pub use groups::track_groups;
pub use labels::DrainedBoundary;
pub use network::{FaceClass, PoreNetwork};
pub use sum::{CompensatedSum, compensated_sum};
pub use transition::{Churn, Group, GroupKind, PoreSource, Transition};
pub use views::{Conduit, EulerCounts, ExposedArc, ExposedArcs, FaceView, HalfEdge, PoreView};
