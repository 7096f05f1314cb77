//! # poredem-dem
//!
//! An explicit 2D discrete element method for discs and ellipses (thesis §3.2, corrected
//! as in SPEC §3): linear normal and tangential springs with a Coulomb cap, contact and
//! global damping, a servo-controlled ring of hinged segments (modes 1–3), the boundary and
//! contact stress measures, and the thesis' sample preparation procedures and drained
//! biaxial test. It knows nothing of pore fluid: a coupled driver adds pressure forces
//! through the per-particle and per-segment external-load arrays, and extra stiffness
//! through the time-step hook.
//!
//! ## What it owns
//! - [`ParticleSet`]: particles as a struct of arrays (pose, semi-axes, mass, inertia,
//!   half-step velocities, friction), discs and ellipses mixed.
//! - [`ContactSet`]: the only code that creates and removes contacts; per-contact history
//!   (tangential spring, warm-start normal) keyed by the body pair; the contacts that
//!   [appeared](ContactSet::appeared) and [vanished](ContactSet::vanished) in the last step.
//! - [`Boundary`]: walls made of segments ([`WallSet`], exact vertices) and the rule that
//!   moves them — the [`Ring`] of the thesis with its [`RingControl`] modes, the
//!   [`Oedometer`] (a rectangle with fixed bottom and sides and a servo-loaded platen,
//!   [`PlatenControl`]), or [`FixedWalls`]. A new boundary is a new type implementing the
//!   trait, not an edit to the step.
//! - [`Simulation`]: the state above plus the step, an ordered list of timed [`Stage`]s:
//!   broad phase (when the Verlet skin is exceeded) · contacts and forces · per-body sums ·
//!   external loads · integration · boundary · end-of-step observers.
//! - Bonded mode ([`Simulation::bond_contacts`]): the contacts of a moment become
//!   permanent linear springs (tension and compression, no sliding, no breakage, no new
//!   contacts), a linear elastic skeleton; [`measure_bulk_modulus`] (2D `K_s`, ring) and
//!   [`measure_constrained_modulus`] (`M`, oedometer) measure it by small drained steps.
//! - [`preparation`]: random generation from a [`Gradation`], isotropic compaction,
//!   moist tamping with floater removal, pluviation, and the equilibrium criterion;
//!   [`drained_biaxial`]: mode-3 shearing recorded as a time series.
//!
//! ## Invariants
//! - Parameters are validated once ([`DemParameters::validate`]); every bad value is a
//!   [`DemError`] naming the field, its value and the allowed range. No NaN passes
//!   silently: a non-finite state stops the run with [`DemError::Diverged`].
//! - Results are bitwise independent of the number of rayon threads: parallel loops write
//!   per-element outputs (one force per contact slot, one update per particle) and every
//!   sum runs in a fixed order.
//! - Ring vertices are recomputed each step from the accumulated affine map, so they are
//!   exact; the constant-volume mode keeps the enclosed area to rounding.
//!
//! ## Units and signs
//! SI throughout (m, s, kg, N, Pa); forces act on a slice of thickness `t`, so a stress is
//! force / (length · t). Angles are radians, counter-clockwise. Contact normals point from
//! the first body to the second; overlap is positive in contact. Reported stresses and
//! strains are **compression positive** (SPEC §1): index 1 = x = lateral, 2 = y =
//! vertical; σ1 is vertical, σ2 lateral; `p' = (σ'1 + σ'2)/2`, `q = (σ1 − σ2)/2`. The
//! *total* boundary stress (eq 2.12: contacts and external loads on the walls) is what the
//! servo reads; the *effective* stress comes from the contacts (eq 3.50).
//!
//! ## Example: a small sample compacted by mode 1
//! ```
//! use poredem_dem::{CompactionSettings, DemParameters, SampleSpec, generate_sample,
//!                   isotropic_compaction};
//!
//! let confining = 1e5; // Pa
//! let mut params = DemParameters::default();
//! // A soft stiffness number κ = k_n/(σ t) = 1000 keeps the example short.
//! params.contact.normal_stiffness = 1000.0 * confining * params.thickness;
//! let spec = SampleSpec { particle_count: 150, ..SampleSpec::default() };
//! let mut sim = generate_sample(&spec, &params)?;
//! let settings = CompactionSettings::for_sample(&sim, confining, 1e-2)?;
//! let report = isotropic_compaction(&mut sim, &settings)?;
//! // The servo holds the target, and the contacts carry the same stress (eq 2.13).
//! assert!((report.stress.xx / confining - 1.0).abs() < 0.01);
//! assert!((sim.contact_stress().mean() / confining - 1.0).abs() < 0.02);
//! println!("e = {:.3}, γ = {:.2} after {} steps", report.void_ratio, report.gamma, report.steps);
//! println!("stage split: {}", sim.timers());
//! # Ok::<(), poredem_dem::DemError>(())
//! ```
//!
//! ## Dependencies
//! `poredem-geometry` (contacts of ellipses, discs and segments; the cell-grid broad
//! phase), `glam` (vectors shared with it), `rayon` (the parallel force and integration
//! loops), `rand` + `rand_chacha` (seeded, platform-independent sample generation),
//! `serde` (settings and records the driver reads and writes), `thiserror` (the error
//! enum).

#![warn(missing_docs)]

mod biaxial;
pub mod boundary;
mod contacts;
mod elastic;
mod error;
mod gradation;
mod params;
mod particles;
pub mod preparation;
mod simulation;
mod tensor;
mod voids;

pub use biaxial::{BiaxialRecord, BiaxialSettings, drained_biaxial};
pub use boundary::{
    AffineVelocity, AntiWindup, Boundary, BoundaryReading, FixedWalls, OEDOMETER_BOTTOM,
    OEDOMETER_LEFT, OEDOMETER_PLATEN, OEDOMETER_RIGHT, Oedometer, PlatenControl, Ring, RingControl,
    RingStrain, ServoSettings, THESIS_RING_SEGMENTS, WallSet,
};
pub use contacts::{Body, ContactPair, ContactSet, ContactView};
pub use elastic::{
    BulkModulusReport, BulkModulusSettings, ConstrainedModulusReport, ConstrainedModulusSettings,
    measure_bulk_modulus, measure_constrained_modulus,
};
pub use error::DemError;
pub use gradation::Gradation;
pub use params::{
    ContactDamping, ContactParameters, DEFAULT_DENSITY, DEFAULT_THICKNESS, DEFAULT_YOUNGS_MODULUS,
    DampingFrame, DemParameters,
};
pub use particles::ParticleSet;
pub use preparation::{
    CompactionSettings, EquilibriumCriterion, EquilibriumReport, FloaterRemoval,
    MoistTampingReport, MoistTampingSettings, PluviationReport, PluviationSettings, Recompaction,
    SampleSpec, generate_oedometer_sample, generate_sample, isotropic_compaction, moist_tamping,
    oedometer_compaction, pluviation, settle, settle_oedometer, wave_crossing_time,
};
pub use simulation::{
    Coordination, EquilibriumMeasures, Observer, ObserverAction, Simulation, Stage, StageTimers,
};
pub use tensor::Tensor2;
pub use voids::floater_voids;
