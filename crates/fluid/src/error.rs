//! The crate's one error type, [`FluidError`]. Every variant names the offending input
//! (field, index, value) and, where there is one, the allowed range, so a caller can act on
//! it without reading the source.

/// Errors from building a network, configuring the fluid, stepping it, solving a steady
/// flow, computing pressure loads, or reading and writing network files.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum FluidError {
    /// A scalar parameter outside its allowed range (viscosity, bulk modulus, thickness,
    /// time step, a uniform conduit size, a pressure drop, ...).
    #[error("{name} must be {allowed}; got {value}")]
    InvalidParameter {
        /// Parameter name, as in the API (`viscosity`, `bulk_modulus`, ...).
        name: &'static str,
        /// Value given.
        value: f64,
        /// Allowed range in words.
        allowed: &'static str,
    },
    /// A per-conduit size (pipe diameter or slit aperture) outside its allowed range.
    #[error("conduit {conduit}: {name} must be finite and > 0 m; got {value}")]
    InvalidConduitSize {
        /// Conduit index.
        conduit: usize,
        /// `diameter` or `aperture`.
        name: &'static str,
        /// Value given.
        value: f64,
    },
    /// A pore area that is not finite and strictly positive.
    #[error("pore {pore}: area must be finite and > 0 m^2; got {value}")]
    InvalidPoreArea {
        /// Pore index.
        pore: usize,
        /// Area given, m².
        value: f64,
    },
    /// A pore centroid with a NaN or infinite coordinate.
    #[error("pore {pore}: centroid must be finite; got ({x}, {y})")]
    InvalidCentroid {
        /// Pore index.
        pore: usize,
        /// x coordinate given.
        x: f64,
        /// y coordinate given.
        y: f64,
    },
    /// A conduit naming a pore that does not exist.
    #[error("conduit {conduit}: pore index {pore} out of range (the network has {n_pores} pores)")]
    ConduitPoreOutOfRange {
        /// Conduit index.
        conduit: usize,
        /// Pore index given.
        pore: usize,
        /// Number of pores.
        n_pores: usize,
    },
    /// A conduit joining a pore to itself.
    #[error("conduit {conduit} joins pore {pore} to itself: a conduit needs two distinct pores")]
    SelfConduit {
        /// Conduit index.
        conduit: usize,
        /// The repeated pore.
        pore: usize,
    },
    /// A conduit length that is not finite and strictly positive.
    #[error("conduit {conduit}: length must be finite and > 0 m; got {value}")]
    InvalidConduitLength {
        /// Conduit index.
        conduit: usize,
        /// Length given, m.
        value: f64,
    },
    /// An input array whose length does not match the network.
    #[error("{what}: expected {expected} entries, got {got}")]
    LengthMismatch {
        /// Which input (`areas`, `fluid_content`, `diameters`, ...).
        what: &'static str,
        /// Length the network requires.
        expected: usize,
        /// Length given.
        got: usize,
    },
    /// A per-pore value (excess pressure or fluid content) outside its allowed range.
    #[error("pore {pore}: {name} must be {allowed}; got {value}")]
    InvalidPoreValue {
        /// Pore index.
        pore: usize,
        /// `pressure` or `fluid_content`.
        name: &'static str,
        /// Value given.
        value: f64,
        /// Allowed range in words.
        allowed: &'static str,
    },
    /// A steady flow problem whose matrix is singular: the cluster containing `pore` has
    /// no pore with a prescribed pressure, so its pressure level is undetermined.
    #[error(
        "steady flow is singular: pore {pore} lies in a cluster of {cluster_size} pores with no fixed-pressure pore (no fluid path to a boundary); fix a pressure in that cluster or remove it"
    )]
    NoFixedPressurePath {
        /// Lowest-numbered pore of the offending cluster.
        pore: usize,
        /// Number of pores in that cluster.
        cluster_size: usize,
    },
    /// A pore listed both as inlet and as outlet of a steady flow problem.
    #[error("pore {pore} is listed both as an inlet and as an outlet")]
    InletIsOutlet {
        /// Pore index.
        pore: usize,
    },
    /// A set of pores (inlet, outlet) that must not be empty.
    #[error(
        "the {which} pore set is empty: a Darcy test needs at least one inlet and one outlet pore"
    )]
    EmptyPoreSet {
        /// `inlet` or `outlet`.
        which: &'static str,
    },
    /// A pore index (drained label, inlet, outlet) out of range.
    #[error("{what}: pore index {pore} out of range (the network has {n_pores} pores)")]
    PoreOutOfRange {
        /// Which input named the pore.
        what: &'static str,
        /// Pore index given.
        pore: usize,
        /// Number of pores.
        n_pores: usize,
    },
    /// An exposed arc naming a body or pore that does not exist.
    #[error("exposed arc {arc}: {what} index {index} out of range (there are {count})")]
    ArcIndexOutOfRange {
        /// Arc index in the slice given.
        arc: usize,
        /// `body` or `pore`.
        what: &'static str,
        /// Index given.
        index: usize,
        /// Number of bodies or pores.
        count: usize,
    },
    /// Arcs given in outline order ([`crate::LoadPlan::rebuild_in_outline_order`]) that are
    /// not grouped by body in ascending body order.
    #[error(
        "exposed arc {arc}: body {body} after body {previous}; arcs in outline order must be grouped by body in ascending body order"
    )]
    ArcsNotGroupedByBody {
        /// Arc index in the sequence given.
        arc: usize,
        /// Its body.
        body: usize,
        /// The body of the arc before it.
        previous: usize,
    },
    /// The arc source handed to a load plan's sum ([`crate::LoadPlan::loads_with_arcs`])
    /// lists other arcs than the plan was built from.
    #[error(
        "the exposed arcs of bodies {first}..{end} are not the ones the load plan was built from ({found} listed, {planned} planned, or a body or pore out of order or range); rebuild the plan from this source"
    )]
    ArcSourceChanged {
        /// First body of the run read.
        first: usize,
        /// One past its last body.
        end: usize,
        /// Arcs the source listed for the run (up to the first one out of place).
        found: usize,
        /// Arcs the plan counted for the run.
        planned: usize,
    },
    /// A load plan built from an arc source ([`crate::LoadPlan::rebuild_from_outline_arcs`])
    /// keeps no arcs, so it is summed with the source ([`crate::LoadPlan::loads_with_arcs`]).
    #[error(
        "this load plan keeps no arcs (it was built from an arc source); sum it with loads_with_arcs and that source"
    )]
    PlanKeepsNoArcs,
    /// An exposed arc or body reference point with a NaN or infinite coordinate.
    #[error("{what} {index}: coordinates must be finite")]
    NonFinitePoint {
        /// `exposed arc` or `body reference point`.
        what: &'static str,
        /// Index in the slice given.
        index: usize,
    },
    /// The sparse Cholesky factorisation met a non-positive pivot. With valid inputs the
    /// implicit matrix is symmetric positive definite, so this signals values so extreme
    /// that the matrix is numerically singular (e.g. conductances 10¹⁶× the storage term
    /// on a cluster with no drained pore).
    #[error(
        "sparse Cholesky met a non-positive pivot at row {row}: the system is not numerically positive definite"
    )]
    NotPositiveDefinite {
        /// Row (in the factorisation's ordering) of the failing pivot.
        row: usize,
    },
    /// The linear algebra backend failed for a reason other than a pivot (out of memory).
    #[error("sparse linear algebra failed: {message}")]
    LinearAlgebra {
        /// Backend message.
        message: String,
    },
    /// Preconditioned conjugate gradients stopped before reaching its tolerance.
    #[error(
        "conjugate gradients did not converge in {iterations} iterations: relative residual {residual:e} > tolerance {tolerance:e}"
    )]
    CgNotConverged {
        /// Iterations performed.
        iterations: usize,
        /// Relative residual reached.
        residual: f64,
        /// Tolerance asked for.
        tolerance: f64,
    },
    /// A file could not be read or written.
    #[error("{path}: {message}")]
    Io {
        /// File path.
        path: String,
        /// Operating-system message.
        message: String,
    },
    /// A CSV file is malformed, misses a required column, or holds a value that does not
    /// parse.
    #[error("{path}: {message}")]
    Csv {
        /// File path.
        path: String,
        /// What is wrong, with the line and column where known.
        message: String,
    },
}

/// Shorthand for results of this crate.
pub type Result<T, E = FluidError> = std::result::Result<T, E>;

/// Checks that `value` is finite and strictly positive.
pub(crate) fn require_positive(name: &'static str, value: f64) -> Result<f64> {
    if value.is_finite() && value > 0.0 {
        Ok(value)
    } else {
        Err(FluidError::InvalidParameter {
            name,
            value,
            allowed: "finite and > 0",
        })
    }
}

/// Checks that `value` is finite and non-negative.
pub(crate) fn require_non_negative(name: &'static str, value: f64) -> Result<f64> {
    if value.is_finite() && value >= 0.0 {
        Ok(value)
    } else {
        Err(FluidError::InvalidParameter {
            name,
            value,
            allowed: "finite and >= 0",
        })
    }
}

/// Checks that a slice has the length the network requires.
pub(crate) fn require_len(what: &'static str, expected: usize, got: usize) -> Result<()> {
    if expected == got {
        Ok(())
    } else {
        Err(FluidError::LengthMismatch {
            what,
            expected,
            got,
        })
    }
}
