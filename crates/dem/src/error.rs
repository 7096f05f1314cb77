//! The crate's one error type. Every variant names the field or procedure at fault and
//! carries the values needed to act on it; no routine of the crate panics on bad input or
//! lets a NaN through silently.

use poredem_geometry::GeometryError;

/// Errors from building, configuring or running a DEM simulation.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum DemError {
    /// A scalar parameter outside its allowed range.
    #[error("{field} must be {allowed}; got {value}")]
    InvalidParameter {
        /// The parameter, spelled as in the configuration (`contact.normal_stiffness`, …).
        field: &'static str,
        /// The value given.
        value: f64,
        /// The allowed range in words.
        allowed: &'static str,
    },
    /// A count parameter (number of particles, segments, cycles, …) outside its range.
    #[error("{field} must be {allowed}; got {value}")]
    InvalidCount {
        /// The parameter.
        field: &'static str,
        /// The value given.
        value: usize,
        /// The allowed range in words.
        allowed: &'static str,
    },
    /// A grain-size distribution without any size in it.
    #[error("{field} is empty: a gradation needs at least one diameter")]
    EmptyGradation {
        /// The gradation parameter.
        field: &'static str,
    },
    /// A grain-size table whose points are not increasing in size and fraction finer.
    #[error(
        "{field}: point {index} (diameter {diameter} m, fraction finer {fraction}) must be finite, positive, and increase in both diameter and fraction finer, from fraction 0 to 1"
    )]
    InvalidGradationPoint {
        /// The gradation parameter.
        field: &'static str,
        /// Index of the offending point.
        index: usize,
        /// Its diameter (m).
        diameter: f64,
        /// Its fraction finer (by number).
        fraction: f64,
    },
    /// Random placement could not fit the requested particles into the ring.
    #[error(
        "sample.particle_count: could place only {placed} of {requested} particles without overlap inside a ring of radius {ring_radius} m (packing fraction asked {packing_fraction}); lower sample.packing_fraction (random placement jams near 0.55) or enlarge the ring"
    )]
    CannotGenerate {
        /// Particles placed before giving up.
        placed: usize,
        /// Particles requested.
        requested: usize,
        /// Ring radius used (m).
        ring_radius: f64,
        /// Packing fraction the request implies.
        packing_fraction: f64,
    },
    /// A wall set that is not a valid boundary.
    #[error("{field}: {reason}")]
    InvalidBoundary {
        /// The boundary parameter.
        field: &'static str,
        /// What is wrong, in words.
        reason: String,
    },
    /// An index that does not name a particle.
    #[error("{field}: index {index} is out of range for {len} particles")]
    IndexOutOfRange {
        /// Which argument.
        field: &'static str,
        /// The index given.
        index: usize,
        /// Number of particles.
        len: usize,
    },
    /// A procedure that needs a bonded (linear elastic) skeleton ran on an unbonded one.
    #[error(
        "{procedure} needs a bonded sample (fixed contacts, linear springs); call Simulation::bond_contacts first"
    )]
    NotBonded {
        /// The procedure.
        procedure: &'static str,
    },
    /// A procedure did not reach equilibrium in its step budget.
    #[error(
        "{procedure}: no equilibrium after {steps} steps (unbalanced-force ratio {unbalanced_force_ratio:.3e}, kinetic-energy ratio {kinetic_energy_ratio:.3e}, stress error {stress_error:.3e}); raise the step budget or loosen the equilibrium tolerances"
    )]
    NotInEquilibrium {
        /// The procedure that gave up.
        procedure: &'static str,
        /// Steps run.
        steps: u64,
        /// Last unbalanced-force ratio.
        unbalanced_force_ratio: f64,
        /// Last kinetic-energy ratio.
        kinetic_energy_ratio: f64,
        /// Last relative stress error.
        stress_error: f64,
    },
    /// The state became non-finite: the time step is too large for the stiffness in use.
    #[error(
        "the simulation diverged at step {step} ({quantity} is not finite); the time step {time_step} s is too large for the stiffness, or an external force was NaN"
    )]
    Diverged {
        /// Step at which it was detected.
        step: u64,
        /// Which quantity was found non-finite.
        quantity: &'static str,
        /// Time step in use (s).
        time_step: f64,
    },
    /// A geometry construction failed (a shape outside its invariants).
    #[error("geometry: {0}")]
    Geometry(#[from] GeometryError),
}
