//! The crate's one error type, [`MicroError`].
//!
//! Every variant names the offending field, the value found and the range that is allowed, so
//! a caller can report bad input without decoding it further. Descriptors that are merely
//! undefined for a valid input (a friction angle when the mean stress is zero, a force fit when
//! every contact points the same way) are `None` in the results, not errors.

use thiserror::Error;

/// Why a micromechanical computation refused its input.
#[derive(Debug, Clone, PartialEq, Error)]
pub enum MicroError {
    /// The contact list holds no particle–particle contact, so no descriptor is defined.
    #[error(
        "the contact list holds no particle-particle contact ({boundary_contacts} boundary \
         contacts); at least one is required"
    )]
    NoParticleContacts {
        /// Contacts with a boundary body that were present.
        boundary_contacts: usize,
    },
    /// `Assembly::area` is not a finite positive number.
    #[error("area = {area} m^2 is invalid; it must be finite and > 0")]
    InvalidArea {
        /// The value found.
        area: f64,
    },
    /// `Assembly::particle_count` exceeds [`MAX_PARTICLES`](crate::MAX_PARTICLES).
    #[error("particle_count = {particle_count} is too large; it must be <= {max}")]
    TooManyParticles {
        /// The value found.
        particle_count: usize,
        /// The largest supported value.
        max: usize,
    },
    /// `Assembly::thickness` is not a finite positive number.
    #[error("thickness = {thickness} m is invalid; it must be finite and > 0")]
    InvalidThickness {
        /// The value found.
        thickness: f64,
    },
    /// A contact names a particle index outside `0..particle_count`.
    #[error(
        "contact {contact}: particle index {particle} is out of range; it must be < \
         particle_count = {particle_count}"
    )]
    ParticleOutOfRange {
        /// Position of the contact in the input slice.
        contact: usize,
        /// The index found.
        particle: usize,
        /// `Assembly::particle_count`.
        particle_count: usize,
    },
    /// A contact joins a particle to itself.
    #[error("contact {contact}: particle_a = particle_b = {particle}; a contact joins two bodies")]
    SelfContact {
        /// Position of the contact in the input slice.
        contact: usize,
        /// The repeated index.
        particle: usize,
    },
    /// A contact field holds NaN or an infinity.
    #[error("contact {contact}: {field} = {value} is not finite")]
    NonFiniteContact {
        /// Position of the contact in the input slice.
        contact: usize,
        /// Field name (`normal.x`, `branch.y`, `normal_force`, ...).
        field: &'static str,
        /// The value found.
        value: f64,
    },
    /// A contact normal is not a unit vector.
    #[error("contact {contact}: |normal| = {length}; it must be 1 within 1e-6")]
    NormalNotUnit {
        /// Position of the contact in the input slice.
        contact: usize,
        /// The length found.
        length: f64,
    },
    /// A contact's branch vector does not point along its normal (`branch · normal <= 0`).
    ///
    /// The normal must point from particle A towards particle B and the branch vector from A's
    /// centre towards B's centre (or to the contact point); a mismatch means one of the two was
    /// given in the opposite sense, which would flip the sign of the contact's stress.
    #[error(
        "contact {contact}: branch . normal = {dot} m; it must be > 0 (normal and branch both \
         point from particle A towards B)"
    )]
    BranchAgainstNormal {
        /// Position of the contact in the input slice.
        contact: usize,
        /// The dot product found.
        dot: f64,
    },
    /// Every value was finite but a sum over the contacts overflowed `f64`.
    #[error(
        "{quantity} overflowed f64 although every input was finite; rescale the input \
         (forces and lengths of order 1e150 or more)"
    )]
    Overflow {
        /// Which sums overflowed.
        quantity: &'static str,
    },
    /// `AnalysisConfig::bins` is odd or too small.
    #[error(
        "bins = {bins} is invalid; it must be even and >= 10 (the histogram covers [0, 2pi) and \
         the fit of S(theta) needs five independent directions in [0, pi))"
    )]
    InvalidBinCount {
        /// The value found.
        bins: usize,
    },
    /// `state_lines` was given no run.
    #[error("no run series was given; at least one is required")]
    NoRuns,
    /// A run series has no points.
    #[error("run `{run}` has no points")]
    EmptyRun {
        /// The run's name.
        run: String,
    },
    /// A run point holds NaN or an infinity.
    #[error("run `{run}`, point {point}: {field} = {value} is not finite")]
    NonFiniteStatePoint {
        /// The run's name.
        run: String,
        /// Position of the point in the run.
        point: usize,
        /// Field name.
        field: &'static str,
        /// The value found.
        value: f64,
    },
    /// The final strain window holds too few points.
    #[error(
        "run `{run}`: the final strain window [{from}, {to}] holds {found} points; at least \
         {required} are required"
    )]
    TooFewWindowPoints {
        /// The run's name.
        run: String,
        /// Lower end of the window (axial strain).
        from: f64,
        /// Upper end of the window (axial strain).
        to: f64,
        /// Points found in the window.
        found: usize,
        /// `StateLineConfig::min_window_points`.
        required: usize,
    },
    /// A state-line configuration value is out of range.
    #[error("state-line config: {field} = {value} is invalid; allowed: {allowed}")]
    InvalidStateLineConfig {
        /// Field name.
        field: &'static str,
        /// The value found.
        value: f64,
        /// The allowed range, in words.
        allowed: &'static str,
    },
    /// A state line needs at least two ultimate states at distinct mean effective stresses.
    #[error(
        "a state line needs at least 2 ultimate states at distinct p' > 0; {found} usable were \
         given"
    )]
    TooFewStatePoints {
        /// Usable ultimate states found.
        found: usize,
    },
}
