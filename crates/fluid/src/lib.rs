//! # poredem-fluid
//!
//! The pore fluid of a 2D granular packing: an elastic fluid stored in pores and flowing
//! through Hagen–Poiseuille (or slit) conduits between them (thesis 3.3.2–3.3.3 and 3.8,
//! SPEC §5 and §9).
//!
//! It owns the fluid state on a pore network given as plain data ([`Network`]: pore areas,
//! centroids, conduits, drained labels — from the `pores` crate, from a CSV pair written by
//! OpenPNM ([`io`]), or built by hand), the integrators that advance it ([`Fluid`]), the
//! pressure forces it exerts on the bodies around each pore ([`pressure_loads`]), the
//! stiffness it adds to them ([`fluid_stiffness`]), steady flow and the Darcy permeability
//! test ([`SteadySolver`], [`DarcyTest`]) and the Terzaghi series ([`terzaghi`]).
//! It knows nothing of particles beyond the exposed arcs it is given, and nothing of how
//! pores are found: the driver wires the `pores` crate (which also transfers fluid
//! contents across topology changes) to this one.
//!
//! ## Model
//! For pore i with area A_i, out-of-plane thickness t and volume V_i = A_i·t, fluid bulk
//! modulus B_f and viscosity μ:
//!
//! - fluid content w_i: the volume the pore's fluid would occupy at zero excess pressure;
//! - excess pressure u_i = B_f (w_i − V_i)/V_i;
//! - conduit conductance k_ij = π d⁴/(128 μ L_ij) (pipe, thesis eq 3.39) or
//!   k_ij = w h³/(12 μ L_ij) (slit), see [`ConduitLaw`];
//! - flow dw_i/dt = −Σ_j k_ij (u_i − u_j): squeezing a pore (dV < 0 at fixed w) raises its
//!   pressure, du/dt = −(B_f/V)(w/V) dV/dt, and fluid flows from high to low u;
//! - drained pores hold u = 0; fluid reaching them leaves the sample and is counted in
//!   [`Fluid::boundary_outflow`];
//! - implicit Euler step (the default): (diag(V/B_f) + Δt·L) u^{n+1} = w^n − V^{n+1} on the
//!   undrained pores, L the conduit Laplacian; the matrix is symmetric positive definite
//!   (the storage term keeps it so even for a cluster with no drained pore);
//! - mean pressure ū = Σ u_i A_i / Σ A_i (thesis eq 3.52, [`Fluid::mean_pressure`]);
//! - pressure load on a body from pore f over its exposed arc m → n (counter-clockwise
//!   about the body, reference point c): F = u_f·t·R₉₀(n − m),
//!   τ = u_f·t·(|n − c|² − |m − c|²)/2;
//! - fluid stiffness on a body: Σ over its arcs of B_f ℓ² t / A_f, ℓ the arc's chord.
//!
//! ## Units and signs
//! SI throughout: m, m², m³, s, Pa, Pa·s, N, N·m. `u` is the **excess** pore pressure
//! (no hydrostatic part), **compression positive**. Flow runs from high u to low u; the
//! flow through a [`Conduit`] is positive from `pores[0]` to `pores[1]`. Torques are
//! counter-clockwise positive.
//!
//! ## Invariants
//! - w changes only through antisymmetric conduit fluxes computed from the solved
//!   pressures, so Σ_{undrained} w + outflow is conserved to rounding every step, whatever
//!   the linear solver's residual (tests: 1e-12 relative, also with a CG tolerance of
//!   1e-3); a drained pore always has w = V.
//! - Inputs are validated: non-positive or non-finite sizes, lengths, areas, viscosity,
//!   bulk modulus, thickness or time step, out-of-range indices, and singular steady
//!   problems are [`FluidError`]s naming the field, index, value and allowed range. No
//!   routine returns NaN for valid input; a failed step leaves the state unchanged.
//! - The symbolic Cholesky factorisation is computed once per sparsity pattern and reused
//!   while the pattern (pores, conduit pairs, drained mask) is unchanged — across
//!   [`Fluid::update_geometry`] and across [`Fluid::replace_network`] with an equal
//!   pattern ([`PatternChange`] says which happened); with the default solver so is the
//!   last numeric factor, as a preconditioner, and it is serialized with the state.
//! - A network replacement checks everything first and then changes the state, so on
//!   error the fluid is unchanged. [`Fluid::refill_network_tracked`] takes the new
//!   network as borrowed [`NetworkParts`] and copies them over the old network's
//!   buffers; the old and the new network never live at once.
//!
//! ## Example
//! ```
//! use glam::DVec2;
//! use poredem_fluid::{ExposedArc, Fluid, FluidParams, Network, SolverOptions};
//!
//! // A 3 × 3 grid of pores (0.1 mm apart, 5e-9 m² each), bottom row drained.
//! let centroids: Vec<DVec2> = (0..9)
//!     .map(|i| DVec2::new((i % 3) as f64, (i / 3) as f64) * 1e-4)
//!     .collect();
//! let pairs = [[0, 1], [1, 2], [3, 4], [4, 5], [6, 7], [7, 8], [0, 3], [3, 6], [1, 4], [4, 7], [2, 5], [5, 8]];
//! let network = Network::from_centroids(vec![5e-9; 9], centroids, &pairs)?.with_drained(&[0, 1, 2])?;
//! let mut fluid = Fluid::new(network, FluidParams::default(), SolverOptions::default())?;
//! fluid.set_uniform_pressure(50e3)?; // undrained pores at 50 kPa
//! let total = fluid.total_fluid();
//! for _ in 0..10 {
//!     fluid.step(1e-9)?; // implicit Euler, sparse Cholesky with symbolic reuse
//! }
//! let u = fluid.pressures();
//! assert!(u[7] > u[4] && u[4] > 0.0); // pressure dissipates towards the drained row
//! let conserved = fluid.total_fluid() + fluid.boundary_outflow();
//! assert!((conserved - total).abs() <= 1e-12 * total);
//!
//! // Pressure load on a body whose lower outline arc, from (0, 2.5e-4) to (1e-4, 2.5e-4)
//! // counter-clockwise about its centre (0.5e-4, 3e-4), faces pore 7.
//! let arc = ExposedArc { body: 0, pore: 7, start: DVec2::new(0.0, 2.5e-4), end: DVec2::new(1e-4, 2.5e-4) };
//! let load = fluid.pressure_loads(&[arc], &[DVec2::new(0.5e-4, 3e-4)])?[0];
//! assert!(load.force.y > 0.0); // the pore below pushes the body up
//! # Ok::<(), poredem_fluid::FluidError>(())
//! ```
//!
//! ## Choice of linear solver
//! Measured by `cargo xtask bench fluid` (`benches/fluid.rs`) on the 5,002-pore OpenPNM
//! network and the 10,000-disc assembly: see `docs/fluid.md` for the figures. In coupled
//! runs Δt·k is 10²–10⁵ times the storage term V/B_f, so the implicit matrix is nearly the
//! (ill-conditioned) steady Laplacian: warm-started Jacobi CG needs hundreds of iterations
//! per step and is tens of times slower than a numeric Cholesky factorisation with the
//! symbolic analysis reused. Between topology changes, though, the matrix drifts only
//! slightly, so the default ([`LinearSolver::StaleCholeskyPcg`]) keeps the last numeric
//! factor and solves by CG preconditioned by it, to a componentwise backward error of
//! [`PCG_TOLERANCE`], refactorising when the pattern changes or PCG needs more than
//! [`PCG_MAX_ITERATIONS`]; [`LinearSolver::Cholesky`] factorises every step.
//! Jacobi CG stays available ([`LinearSolver::ConjugateGradient`]) for Δt comparable to
//! the pore time V/(B_f k), where it converges in a few iterations. The explicit scheme
//! needs Δt below min V/(B_f Σk) — for networks with very short conduits 10⁵–10⁶
//! sub-steps per DEM step.
//!
//! ## Dependencies
//! - `poredem-geometry`: [`poredem_geometry::arc_pressure_load`], the per-arc force and
//!   torque formula, kept in one place for the whole workspace.
//! - `glam`: `DVec2`, the workspace's vector type (shared with parry2d-f64).
//! - `faer` (sparse-linalg, rayon): sparse Cholesky with AMD ordering and a reusable
//!   symbolic factorisation, and the parallel factorisation option; pure Rust, no system
//!   BLAS/LAPACK.
//! - `serde`: derives on parameters and results so the driver can read configs and write
//!   outputs.
//! - `thiserror`: the one error enum, [`FluidError`].
//! - `csv`: the `pores.csv`/`throats.csv` reader and writer (quoting, headers, errors with
//!   positions), rather than hand-splitting lines.
//! - `rayon`: the per-body plans and sums of the closed-outline loads ([`LoadPlan`],
//!   [`pressure_loads_closed`]) on the caller's thread pool, in contiguous runs of bodies,
//!   above [`PARALLEL_LOADS_MIN_ARCS`] arcs; each body's sums keep their order, so the
//!   loads are bitwise independent of the thread count.
//!   Already in the workspace (the DEM's force stage, faer).
//!
//! Development only: `proptest` (mass-balance property tests on random networks),
//! `criterion` (benchmarks), `serde_json` (reading OpenPNM's `summary.json`);
//! `poredem-dem` and `poredem-pores` (the examples and `tests/rectangular_assembly.rs`
//! prepare a disc assembly and trace its pores), `clap` (the examples' command line),
//! `rand` + `rand_chacha` (seeded random initial pressures of the equalization).
//!
//! ## Examples
//! `consolidation`, `equalization` and `permeability` run the thesis' 3.8 checks on a
//! fixed square assembly of 10,000 discs; see the README and `docs/fluid.md`.

mod conduit;
mod error;

/// The README's example, compiled and run as a doctest.
#[cfg(doctest)]
#[doc = include_str!("../README.md")]
struct ReadmeExample;
pub mod io;
mod loads;
mod network;
mod steady;
mod system;
pub mod terzaghi;
mod transient;
mod uplooking;

pub use conduit::{ConduitLaw, ConduitSize, pipe_conductance, slit_conductance};
pub use error::{FluidError, Result};
pub use loads::{
    BoundarySegment, ExposedArc, FluidStiffness, FluidStiffnessSum, LoadPlan, OutlineArcs,
    PARALLEL_LOADS_MIN_ARCS, SmallestPore, fluid_stiffness, pressure_loads, pressure_loads_closed,
    pressure_loads_closed_with_boundary,
};
pub use network::{Conduit, Network, NetworkParts, cluster_labels};
pub use poredem_geometry::ArcLoad;
pub use steady::{DarcyTest, Permeability, SteadyFlow, SteadySolver};
pub use system::REORDER_FILL_RATIO;
pub use transient::{
    Fluid, FluidParams, LinearSolver, MIN_COMPLIANT_AREA_RATIO, PCG_MAX_ITERATIONS, PCG_TOLERANCE,
    PatternChange, SolverOptions, StepReport, TimeScheme,
};
