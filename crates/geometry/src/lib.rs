//! # poredem-geometry
//!
//! Exact 2D geometry for granular mechanics on one shape: the [`Ellipse`], of which discs
//! (`a = b`) and boundary segments (`b = 0`) are limiting cases. It owns pure functions and
//! small value types only; no simulation state beyond the [`BroadPhase`]'s candidate list
//! and the warm-start hint a caller passes back in.
//!
//! What it gives:
//! - [`contact`]: normal, overlap, contact point and contact vectors of two shapes from the
//!   1-D common-normal minimisation (SPEC §2), closed form for discs and segments;
//! - [`crossings`] / [`segment_crossings`]: where two outlines cross, named X(A→B), X(B→A)
//!   by the pore-network convention, robust for overlaps from 1e-9·b to 0.1·b;
//! - [`sector_area_polar`], [`Ellipse::clockwise_sector_area`], [`Ellipse::cap_area`],
//!   [`Ellipse::area_right_of_lines`], [`lens_area`]: the areas exact pore areas need;
//! - [`arc_pressure_load`]: force and torque of a uniform pressure on an outline arc;
//! - [`BroadPhase`]: a cell grid with a Verlet skin for 10⁴–10⁵ bodies;
//! - [`warm_contact`]: the same common normal by a trigonometry-free Newton warm-started
//!   from the previous normal, for explicit DEM loops (falls back to [`contact`]).
//!
//! ## Conventions
//! SI units; `f64` and [`glam::DVec2`] throughout. Angles in radians, counter-clockwise
//! from +x. Outlines are parametrised by the eccentric anomaly `t`
//! (`p(t) = c + a cos t e1 + b sin t e2`), increasing counter-clockwise. Contact normals
//! point from the first body to the second; overlap is positive when the shapes
//! interpenetrate and negative (minus the gap) when apart. A segment's inner side is the
//! left of its direction `p0 → p1`.
//!
//! ## Example
//! ```
//! use glam::DVec2;
//! use poredem_geometry::{Ellipse, contact, crossings};
//!
//! let disc = Ellipse::disc(DVec2::ZERO, 1.0)?;
//! let grain = Ellipse::new(DVec2::new(2.0, 0.3), 0.5, 1.5, 1.0)?;
//! let c = contact(&disc, &grain, None)?;
//! assert!(c.overlap > 0.0 && (c.normal.length() - 1.0).abs() < 1e-12);
//! // Warm start from the previous normal angle: converges in one or two Newton steps.
//! let again = contact(&disc, &grain, Some(c.normal_angle))?;
//! assert!((again.overlap - c.overlap).abs() < 1e-12);
//! let x = crossings(&disc, &grain).expect("overlapping outlines cross");
//! assert!((x.a_to_b.length() - 1.0).abs() < 1e-12); // on the disc's outline
//! # Ok::<(), poredem_geometry::GeometryError>(())
//! ```
//!
//! ## Dependencies
//! `glam` for vectors (shared with parry2d-f64, the test oracle), `serde` so results can be
//! written by the driver, `thiserror` for the one error enum.

#![warn(missing_docs)]

mod angle;
mod broad_phase;
pub mod capacity;
mod contact;
mod crossings;
mod disc_disc;
mod ellipse;
mod ellipse_ellipse;
mod error;
mod pressure;
mod sector;
mod segment_body;
mod warm_contact;

pub use broad_phase::{BroadPhase, brute_force_pairs};
pub use contact::{Contact, contact};
pub use crossings::{Crossings, crossings};
pub use ellipse::{Ellipse, ShapeKind};
pub use error::GeometryError;
pub use pressure::{ArcLoad, arc_pressure_load};
pub use sector::{
    clockwise_sweep, lens_area, sector_area_anomaly, sector_area_polar, unit_disc_cap,
    unit_disc_polygon_area,
};
pub use segment_body::{SegmentCrossings, segment_crossings};
pub use warm_contact::{MAX_WARM_STEP, SupportForm, WarmContact, segment_contact, warm_contact};

/// The README's example, compiled and run as a doctest so it cannot go stale.
#[cfg(doctest)]
#[doc = include_str!("../README.md")]
struct ReadmeDoctest;
