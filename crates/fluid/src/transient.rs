//! The transient pore fluid: per-pore fluid content w, excess pressure u, and the
//! integrators that advance them (thesis 3.3.2, SPEC §5 with the physical sign).
//!
//! Owns the state [`Fluid`]: the network, the conductances, w, the cumulative boundary
//! outflow and the time. The equations, for pore i with volume V_i = A_i·t:
//!
//! - u_i = B_f (w_i − V_i)/V_i (excess pressure, compression positive);
//! - dw_i/dt = −Σ_j k_ij (u_i − u_j) (flow from high u to low u);
//! - drained pores hold u = 0; fluid entering them leaves the sample and is added to
//!   [`Fluid::boundary_outflow`].
//!
//! **Implicit step with a stale factor** ([`LinearSolver::StaleCholeskyPcg`], the
//! default). The step matrix A = diag(V/B_f) + Δt·L changes a little every step (pore
//! volumes and conduit lengths follow the skeleton), but its sparsity pattern only at a
//! topology change. While the pattern is unchanged since the last numeric Cholesky
//! factorisation, the step solves A u = w − V by conjugate gradients preconditioned by that
//! (stale) factor, warm-started from the last solved pressures. It refactorises, and solves
//! directly with the fresh factor, when the pattern changed (or there is no factor yet) and
//! when PCG has not met its contract within `max_iterations` (then the PCG work is
//! discarded). Counts: [`Fluid::numeric_factorisations`], [`Fluid::pcg_solves`],
//! [`Fluid::pcg_iterations`].
//!
//! *Accuracy contract.* PCG stops at the first iterate whose true residual r = b − A u
//! meets |r_i| ≤ tol·(|A||u| + |b|)_i in every row, tol = [`PCG_TOLERANCE`] = 2e-15 ≈ 9ε
//! by default (componentwise backward error; see `system.rs`). What this means for the
//! step:
//!
//! - the solved u is the exact solution for volumes, conductances and right-hand side each
//!   perturbed by at most 2e-15 relative — far below the accuracy of the geometry they
//!   come from, and the size of the perturbation rounding alone makes in a direct solve;
//! - the step commits w ← w − Δt·L u, and since A u = b − r this gives w − V = C u − r
//!   (C = diag(V/B_f)): the reported pressure B_f (w − V)/V differs from the solved one by
//!   B_f r_i/V_i ≤ tol·B_f (|A||u| + |b|)_i/V_i ≈ tol·(1 + 2Δt/τ_i)·|u|, τ_i = V_i/(B_f Σk)
//!   the pore time: 4e-10 relative at Δt/τ = 10⁵, the upper end of coupled runs. A direct
//!   solve leaves the same term with its own residual, which rounding makes a few ε in the
//!   same units (the round-off note of docs/fluid.md); the stored state itself resolves u
//!   only to B_f·ε ≈ 2.4e-7 Pa, because w ≈ V. Measured: the PCG and direct steps agree to
//!   2e-11 of max |u| over 1,200 steps of a deforming sealed sample (`tests/stale_factor.rs`);
//!   a tolerance of 1e-13 gave 2e-10 there, 1e-15 no better than 2e-15, at 7 % more
//!   iterations than 2e-15 — the floor. Both steps are many orders more accurate than the
//!   Euler step's own O(Δt) truncation;
//! - in the storage (energy) norm ‖e‖_C = (eᵀ C e)^½ the solve error e = A⁻¹ r is at most
//!   ‖C⁻¹ r‖_C, since eᵀ C e ≤ eᵀ A e = eᵀ r; so the committed pressure error is at most
//!   2‖C⁻¹ r‖_C;
//! - Σw + outflow does not depend on the residual at all (antisymmetric fluxes, below).
//!
//! Invariants: w is changed only by antisymmetric conduit fluxes (what leaves pore i enters
//! pore j or the boundary), so Σ_{undrained} w + outflow is conserved to rounding whatever
//! the linear solver's residual; a drained pore always has w = V (u = 0); every stored
//! number is finite.

use serde::{Deserialize, Serialize};

use crate::conduit::ConduitLaw;
use crate::error::{FluidError, Result, require_len, require_positive};
use crate::network::{Conduit, Network, NetworkParts};
use crate::system::{
    CgWork, EliminationOrder, Pattern, SpdSystem, clear_fitted, free_row, parallelism,
    resize_fitted,
};

/// Physical parameters of the pore fluid and the slice.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct FluidParams {
    /// Fluid bulk modulus B_f, Pa (water: 2.2e9).
    pub bulk_modulus: f64,
    /// Dynamic viscosity μ, Pa·s (water at 20 °C: 1.0e-3).
    pub viscosity: f64,
    /// Out-of-plane thickness t of the 2D slice, m; pore volume V = A·t.
    pub thickness: f64,
    /// Conduit law and sizes.
    pub conduit_law: ConduitLaw,
}

/// The smallest pore area the pressure law resolves, as a fraction of t² (t the
/// thickness, one D50 by default): 1e-6, so 0.44 µm × 0.44 µm at D50 = 0.44 mm, four orders
/// below the smallest pores of the 400–10,000-disc runs (about 1e-9 m² = 5e-3 t²).
///
/// Why: a pore between a particle and the two ring segments of a corner it is about to
/// cover has no conduit (conduits cross particle–particle contacts only), so its fluid
/// cannot leave, and its area can fall by orders of magnitude in one step as the particle
/// closes the corner. The law u = B_f (w − V)/V then gave u = 1.5e11 Pa (area 2.6e-17 →
/// 4.5e-22 m² in one step at 2,000 discs, B_f = 2.5 MPa), and the closed-outline load of the particle's
/// hidden stretch at that contact launched it at 189 m/s. Below the floor the pore keeps
/// its exact volume V (Σ w and the flow are unchanged) but its compliance is that of the
/// floor: u = B_f (w − V)/max(V, V_min) with V_min = [`MIN_COMPLIANT_AREA_RATIO`]·t³.
/// Above it nothing changes, bit for bit.
pub const MIN_COMPLIANT_AREA_RATIO: f64 = 1e-6;

/// The area below which a pore's compliance is floored, [`MIN_COMPLIANT_AREA_RATIO`]·t²
/// (m²), for thickness `thickness` (m).
#[inline]
pub(crate) fn min_compliant_area(thickness: f64) -> f64 {
    MIN_COMPLIANT_AREA_RATIO * thickness * thickness
}

impl FluidParams {
    /// The compliant volume max(V, V_min) of a pore of volume `volume` (m³): the volume
    /// the pressure law divides by ([`MIN_COMPLIANT_AREA_RATIO`]).
    #[inline]
    pub fn compliant_volume(&self, volume: f64) -> f64 {
        volume.max(min_compliant_area(self.thickness) * self.thickness)
    }

    /// The excess pressure u = B_f (w − V)/max(V, V_min) (Pa) of an undrained pore with
    /// fluid content `fluid_content` and volume `volume` (m³).
    #[inline]
    pub fn excess_pressure(&self, fluid_content: f64, volume: f64) -> f64 {
        self.bulk_modulus * (fluid_content - volume) / self.compliant_volume(volume)
    }
}

impl Default for FluidParams {
    /// Water (B_f = 2.2 GPa, μ = 1 mPa·s), a slice one D50 = 0.44 mm thick (SPEC §9) and
    /// the thesis' 80 µm Hagen–Poiseuille conduits.
    fn default() -> Self {
        Self {
            bulk_modulus: 2.2e9,
            viscosity: 1.0e-3,
            thickness: 0.44e-3,
            conduit_law: ConduitLaw::default(),
        }
    }
}

impl FluidParams {
    /// Checks B_f, μ and t (finite, > 0).
    ///
    /// # Errors
    /// [`FluidError::InvalidParameter`] naming the first offending field.
    pub fn validate(&self) -> Result<()> {
        require_positive("bulk_modulus", self.bulk_modulus)?;
        require_positive("viscosity", self.viscosity)?;
        require_positive("thickness", self.thickness)?;
        Ok(())
    }
}

/// Default componentwise backward-error tolerance of [`LinearSolver::StaleCholeskyPcg`]
/// (about 9ε; the module docs say what it guarantees).
pub const PCG_TOLERANCE: f64 = 2e-15;

/// Default iteration bound of [`LinearSolver::StaleCholeskyPcg`]: past it the step
/// refactorises. Chosen by measurement (docs/fluid.md "Performance"): one PCG iteration
/// costs about a twentieth of a numeric factorisation here, and a factor that needs more
/// iterations is drifting away fast enough that refreshing it pays.
pub const PCG_MAX_ITERATIONS: usize = 6;

/// Linear solver of the implicit step.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub enum LinearSolver {
    /// Sparse Cholesky (faer), a fresh numeric factorisation every step, the symbolic
    /// factorisation reused while the pattern is unchanged. Exact to rounding.
    Cholesky,
    /// Jacobi-preconditioned conjugate gradients, warm-started from the previous step's
    /// pressures, stopped at ‖b − A u‖ ≤ `tolerance`·‖b‖.
    ConjugateGradient {
        /// Relative residual tolerance, in (0, 1).
        tolerance: f64,
        /// Iteration cap; exceeding it is [`FluidError::CgNotConverged`].
        max_iterations: usize,
    },
    /// Conjugate gradients preconditioned by the last numeric Cholesky factor, computed at
    /// an earlier step on the same pattern, warm-started from the previous pressures; a
    /// fresh factorisation and a direct solve when the pattern changed or PCG needs more
    /// than `max_iterations`. Stops at componentwise backward error ≤ `tolerance` (module
    /// docs). The default, [`LinearSolver::STALE_CHOLESKY_PCG`]; fastest in
    /// `benches/fluid.rs`.
    StaleCholeskyPcg {
        /// Componentwise backward-error tolerance, in (0, 1); well above ε (the residual's
        /// own rounding), e.g. [`PCG_TOLERANCE`].
        tolerance: f64,
        /// Iterations before refactorising, ≥ 1.
        max_iterations: usize,
    },
}

impl LinearSolver {
    /// The default implicit solver: stale-factor PCG with [`PCG_TOLERANCE`] and
    /// [`PCG_MAX_ITERATIONS`].
    pub const STALE_CHOLESKY_PCG: LinearSolver = LinearSolver::StaleCholeskyPcg {
        tolerance: PCG_TOLERANCE,
        max_iterations: PCG_MAX_ITERATIONS,
    };
}

/// Time integrator.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub enum TimeScheme {
    /// Implicit (backward) Euler: (diag(V/B_f) + Δt·L) u^{n+1} = w^n − V^{n+1}.
    /// Unconditionally stable, first order in Δt. The default.
    Implicit(LinearSolver),
    /// Explicit (forward) Euler, sub-cycled automatically: the step is split into n equal
    /// sub-steps h ≤ `safety`·h_max with h_max = min_i V_i/(B_f Σ_j k_ij), the limit below
    /// which every update is a convex combination (stable and free of over-shoot).
    Explicit {
        /// Fraction of h_max to use, in (0, 1].
        safety: f64,
    },
}

impl Default for TimeScheme {
    fn default() -> Self {
        TimeScheme::Implicit(LinearSolver::STALE_CHOLESKY_PCG)
    }
}

/// Numerical options of a [`Fluid`].
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct SolverOptions {
    /// Time integrator.
    pub scheme: TimeScheme,
    /// Parallelism handed to faer's sparse triangular solves: 1 = sequential (the
    /// default), 0 = all rayon threads, n = n threads. faer 0.24 runs those solves
    /// sequentially whatever it is given, so this changes neither the results nor the
    /// threads used today. The factorisation splits into two subtree groups on the
    /// caller's rayon pool regardless (docs/fluid.md, "Two-thread factorisation").
    pub threads: usize,
}

impl Default for SolverOptions {
    fn default() -> Self {
        Self {
            scheme: TimeScheme::default(),
            threads: 1,
        }
    }
}

impl SolverOptions {
    fn validate(&self) -> Result<()> {
        match self.scheme {
            TimeScheme::Implicit(
                LinearSolver::ConjugateGradient {
                    tolerance,
                    max_iterations,
                }
                | LinearSolver::StaleCholeskyPcg {
                    tolerance,
                    max_iterations,
                },
            ) => {
                if !(tolerance.is_finite() && tolerance > 0.0 && tolerance < 1.0) {
                    return Err(FluidError::InvalidParameter {
                        name: "cg tolerance",
                        value: tolerance,
                        allowed: "in (0, 1)",
                    });
                }
                if max_iterations == 0 {
                    return Err(FluidError::InvalidParameter {
                        name: "cg max_iterations",
                        value: 0.0,
                        allowed: ">= 1",
                    });
                }
            }
            TimeScheme::Explicit { safety } => {
                if !(safety.is_finite() && safety > 0.0 && safety <= 1.0) {
                    return Err(FluidError::InvalidParameter {
                        name: "explicit safety",
                        value: safety,
                        allowed: "in (0, 1]",
                    });
                }
            }
            TimeScheme::Implicit(LinearSolver::Cholesky) => {}
        }
        Ok(())
    }
}

/// What one [`Fluid::step`] did.
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct StepReport {
    /// Sub-steps taken (1 for the implicit scheme).
    pub substeps: usize,
    /// Conjugate-gradient iterations (0 unless a CG solver is selected; for
    /// [`LinearSolver::StaleCholeskyPcg`] including those of a solve that hit the bound).
    pub cg_iterations: usize,
    /// Whether the step computed a numeric Cholesky factorisation.
    pub factorised: bool,
    /// Fluid volume that left the sample through drained pores during the step, m³
    /// (negative if it entered).
    pub boundary_flux: f64,
}

/// How [`Fluid::replace_network`] treated the implicit solver.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
pub enum PatternChange {
    /// The sparsity pattern is unchanged: the symbolic factorisation was kept.
    Unchanged,
    /// The pattern changed: a new symbolic factorisation is computed at the next step.
    Rebuilt,
}

/// The pore fluid of one network: state, parameters and integrator.
///
/// ```
/// use glam::DVec2;
/// use poredem_fluid::{Conduit, Fluid, FluidParams, Network, SolverOptions};
///
/// // Three pores in a row, the last one drained, one pressurised pore in the middle.
/// let network = Network::from_centroids(
///     vec![1e-8; 3],
///     vec![DVec2::new(0.0, 0.0), DVec2::new(1e-4, 0.0), DVec2::new(2e-4, 0.0)],
///     &[[0, 1], [1, 2]],
/// )?
/// .with_drained(&[2])?;
/// let mut fluid = Fluid::new(network, FluidParams::default(), SolverOptions::default())?;
/// fluid.set_pressures(&[0.0, 5e4, 0.0])?;
/// let before = fluid.total_fluid();
/// for _ in 0..10 {
///     fluid.step(1e-11)?; // the pore time V/(B_f k) is ~2e-10 s here
/// }
/// let u = fluid.pressures();
/// assert!(u[1] < 5e4 && u[1] > 0.0); // drains towards pore 2
/// // Fluid is conserved: what left is in the boundary outflow.
/// let after = fluid.total_fluid() + fluid.boundary_outflow();
/// assert!(((after - before) / before).abs() < 1e-12);
/// # Ok::<(), poredem_fluid::FluidError>(())
/// ```
pub struct Fluid {
    params: FluidParams,
    options: SolverOptions,
    network: Network,
    conductances: Vec<f64>,
    /// Fluid content w per pore (volume at zero excess pressure), m³.
    fluid_content: Vec<f64>,
    /// Pore volumes V = A·t, m³.
    volumes: Vec<f64>,
    /// Cumulative boundary outflow (Neumaier-compensated sum), m³.
    outflow: f64,
    outflow_compensation: f64,
    time: f64,
    system: Option<SpdSystem>,
    /// Last solved pressures per free row (CG warm start); per pore for the explicit scheme.
    work_u: Vec<f64>,
    work_rhs: Vec<f64>,
    work_storage: Vec<f64>,
    /// PCG iterate (scratch).
    work_x: Vec<f64>,
    /// Work vectors of the plain CG solver, kept between its solves; a stale-factor PCG
    /// solve frees them after use (it is rare).
    cg: CgWork,
}

impl Fluid {
    /// A fluid at zero excess pressure everywhere (w = V) on `network`.
    ///
    /// # Errors
    /// [`FluidError::InvalidParameter`] for B_f, μ, t or solver options out of range;
    /// conduit-law errors from [`ConduitLaw::conductances`]; [`FluidError::LinearAlgebra`]
    /// for an implicit system too large for the factor's 32-bit indices.
    pub fn new(network: Network, params: FluidParams, options: SolverOptions) -> Result<Self> {
        params.validate()?;
        options.validate()?;
        let conductances = params.conduit_law.conductances(
            network.conduits().iter().map(|c| c.length),
            params.viscosity,
        )?;
        let volumes: Vec<f64> = network
            .areas()
            .iter()
            .map(|a| a * params.thickness)
            .collect();
        let mut fluid = Self {
            fluid_content: volumes.clone(),
            volumes,
            conductances,
            network,
            params,
            options,
            outflow: 0.0,
            outflow_compensation: 0.0,
            time: 0.0,
            system: None,
            work_u: Vec::new(),
            work_rhs: Vec::new(),
            work_storage: Vec::new(),
            work_x: Vec::new(),
            cg: CgWork::default(),
        };
        fluid.rebuild_pattern()?;
        Ok(fluid)
    }

    /// Whether the implicit step keeps a factor from one step to the next.
    fn reuses_stale_factor(&self) -> bool {
        matches!(
            self.options.scheme,
            TimeScheme::Implicit(LinearSolver::StaleCholeskyPcg { .. })
        )
    }

    /// The implicit system's pattern on `network`, or `None` for the explicit scheme (which
    /// has no system). Built before any state changes, so that a network too large for the
    /// factor's indices leaves the fluid as it was.
    fn pattern_for(&self, network: &Network) -> Result<Option<Pattern>> {
        if !matches!(self.options.scheme, TimeScheme::Implicit(_)) {
            return Ok(None);
        }
        Pattern::new(network.n_pores(), network.conduits(), network.drained()).map(Some)
    }

    fn rebuild_pattern(&mut self) -> Result<PatternChange> {
        let pattern = self.pattern_for(&self.network)?;
        Ok(self.install_pattern(pattern, None))
    }

    /// Installs the pattern of the current network (`None`: explicit scheme), carrying the
    /// elimination order over through `previous` (new pore → old pore) when given.
    fn install_pattern(
        &mut self,
        pattern: Option<Pattern>,
        previous: Option<&[usize]>,
    ) -> PatternChange {
        let n = self.network.n_pores();
        let Some(pattern) = pattern else {
            self.system = None;
            self.work_u.resize(n, 0.0);
            return PatternChange::Rebuilt;
        };
        let n_free = pattern.n();
        let change = match &mut self.system {
            Some(system) => {
                if system.set_pattern_tracked(pattern, previous) {
                    PatternChange::Unchanged
                } else {
                    PatternChange::Rebuilt
                }
            }
            None => {
                self.system = Some(SpdSystem::new(pattern, parallelism(self.options.threads)));
                PatternChange::Rebuilt
            }
        };
        // Warm start from the current pressures.
        self.refresh_warm_start();
        resize_fitted(&mut self.work_rhs, n_free, 0.0);
        resize_fitted(&mut self.work_storage, n_free, 0.0);
        change
    }

    #[inline]
    fn pore_pressure(&self, pore: usize) -> f64 {
        if self.network.is_drained(pore) {
            0.0
        } else {
            self.params
                .excess_pressure(self.fluid_content[pore], self.volumes[pore])
        }
    }

    /// Sets the excess pressures u_i (Pa) by setting w_i = V_i + u_i V_c,i/B_f, with V_c
    /// the compliant volume (V itself above [`MIN_COMPLIANT_AREA_RATIO`]). Entries of
    /// drained pores are ignored (they stay at u = 0).
    ///
    /// # Errors
    /// [`FluidError::LengthMismatch`]; [`FluidError::InvalidPoreValue`] for a u that is not
    /// finite or ≤ −B_f (which would make w ≤ 0).
    pub fn set_pressures(&mut self, pressures: &[f64]) -> Result<()> {
        require_len("pressures", self.network.n_pores(), pressures.len())?;
        let bf = self.params.bulk_modulus;
        if let Some((pore, &value)) = pressures
            .iter()
            .enumerate()
            .find(|(_, u)| !(u.is_finite() && **u > -bf))
        {
            return Err(FluidError::InvalidPoreValue {
                pore,
                name: "pressure",
                value,
                allowed: "finite and > -bulk_modulus",
            });
        }
        for (i, &u) in pressures.iter().enumerate() {
            self.fluid_content[i] = if self.network.is_drained(i) {
                self.volumes[i]
            } else {
                let v = self.volumes[i];
                let compliant = self.params.compliant_volume(v);
                // Above the floor, the plain law's form (and bits) w = V (1 + u/B_f).
                if compliant == v {
                    v * (1.0 + u / bf)
                } else {
                    v + compliant * (u / bf)
                }
            };
        }
        self.refresh_warm_start();
        Ok(())
    }

    /// Sets every undrained pore to excess pressure `pressure` (Pa).
    ///
    /// # Errors
    /// As [`Fluid::set_pressures`].
    pub fn set_uniform_pressure(&mut self, pressure: f64) -> Result<()> {
        let u = vec![pressure; self.network.n_pores()];
        self.set_pressures(&u)
    }

    /// Sets the fluid contents w_i (m³). Entries of drained pores are ignored (w = V).
    ///
    /// # Errors
    /// [`FluidError::LengthMismatch`]; [`FluidError::InvalidPoreValue`] for a w that is not
    /// finite and ≥ 0.
    pub fn set_fluid_content(&mut self, fluid_content: &[f64]) -> Result<()> {
        require_len("fluid_content", self.network.n_pores(), fluid_content.len())?;
        validate_fluid_content(fluid_content)?;
        for (i, &w) in fluid_content.iter().enumerate() {
            self.fluid_content[i] = if self.network.is_drained(i) {
                self.volumes[i]
            } else {
                w
            };
        }
        self.refresh_warm_start();
        Ok(())
    }

    fn refresh_warm_start(&mut self) {
        if let Some(system) = &self.system {
            // Refilled in place, with the fitted headroom (`extend` alone would double a
            // capacity that falls short).
            let mut values = std::mem::take(&mut self.work_u);
            clear_fitted(&mut values, system.pattern().n());
            values.extend(
                system
                    .pattern()
                    .free_pores
                    .iter()
                    .map(|&p| self.pore_pressure(p as usize)),
            );
            self.work_u = values;
        }
    }

    /// Replaces pore areas (m²) and optionally conduit lengths (m) of an unchanged topology:
    /// the per-step update of a moving skeleton. Volumes V = A·t change, w does not (so u
    /// responds: squeezing a pore raises its pressure); new lengths recompute the
    /// conductances. The symbolic factorisation is kept.
    ///
    /// # Errors
    /// As [`Network::set_areas`] and [`Network::set_lengths`].
    pub fn update_geometry(&mut self, areas: &[f64], lengths: Option<&[f64]>) -> Result<()> {
        self.network.set_areas(areas)?;
        if let Some(lengths) = lengths {
            self.network.set_lengths(lengths)?;
            self.params.conduit_law.conductances_into(
                self.network.conduits().iter().map(|c| c.length),
                self.params.viscosity,
                &mut self.conductances,
            )?;
        }
        let t = self.params.thickness;
        for (i, (v, &a)) in self.volumes.iter_mut().zip(areas).enumerate() {
            *v = a * t;
            if self.network.is_drained(i) {
                self.fluid_content[i] = *v;
            }
        }
        Ok(())
    }

    /// Installs a new network after a topology change, with the fluid contents w (m³) the
    /// pore-group transfer computed for all its pores, drained ones included, and
    /// optionally a new conduit law (needed when the law has per-conduit sizes).
    /// The symbolic factorisation is reused when the sparsity pattern is unchanged.
    /// Time and cumulative outflow carry over.
    ///
    /// A drained pore holds w = V and is not part of Σw; when the change moves fluid
    /// between drained and undrained pores (a pore that now touches a drained boundary, or
    /// one that no longer does, or a group merging both kinds), the difference
    /// `Σ w(new drained, as given) − Σ w(old drained)` is added to the boundary outflow, so
    /// `Σ w (undrained) + outflow` is unchanged whenever the given contents conserve the
    /// total Σ w over all pores (as the pore-group transfer does).
    ///
    /// # Errors
    /// Length and value checks of w; conduit-law errors; [`FluidError::LinearAlgebra`] for
    /// an implicit system too large for the factor's 32-bit indices (more than 2³¹ − 1
    /// undrained pores or 2³² − 1 stored entries). On error `self` is unchanged.
    pub fn replace_network(
        &mut self,
        network: Network,
        fluid_content: Vec<f64>,
        conduit_law: Option<ConduitLaw>,
    ) -> Result<PatternChange> {
        self.replace_network_inner(network, fluid_content, conduit_law, None)
    }

    /// Like [`Fluid::replace_network`], for a network that evolved from the current one:
    /// `previous[j]` is a pore of the current network that new pore `j` descends from
    /// (e.g. the first old pore of its pore group; `usize::MAX` for none). When the
    /// sparsity pattern changes, the Cholesky factorisation then carries the current
    /// elimination order over to the new pores instead of computing a fresh AMD ordering,
    /// as long as its fill stays within [`crate::REORDER_FILL_RATIO`] of the last fresh
    /// one (see [`Fluid::amd_orderings`]). The pressures are those of the other path to
    /// rounding (only the order of the elimination differs); Σw + outflow is conserved
    /// exactly as there.
    ///
    /// # Errors
    /// As [`Fluid::replace_network`], plus [`FluidError::LengthMismatch`] unless
    /// `previous` has one entry per new pore. On error `self` is unchanged.
    pub fn replace_network_tracked(
        &mut self,
        network: Network,
        fluid_content: Vec<f64>,
        conduit_law: Option<ConduitLaw>,
        previous: &[usize],
    ) -> Result<PatternChange> {
        require_len("previous", network.n_pores(), previous.len())?;
        self.replace_network_inner(network, fluid_content, conduit_law, Some(previous))
    }

    /// Like [`Fluid::replace_network_tracked`], with the new network given as borrowed
    /// parts that are checked and then copied over the current network's buffers, and
    /// the current conduit law. Same pressures, contents and counts as
    /// `replace_network_tracked(Network::new(..)?.with_drained(..)?, fluid_content, None,
    /// previous)` bit for bit; the old and the new network never live at once (about
    /// 0.5 MB of a 10,000-disc coupled run's peak).
    ///
    /// # Errors
    /// As [`Network::new`] and [`Network::with_drained`] for the parts (`drained` either
    /// empty or one entry per pore), and as [`Fluid::replace_network_tracked`]. On error
    /// `self` is unchanged.
    pub fn refill_network_tracked<C, I>(
        &mut self,
        parts: NetworkParts<'_, C>,
        fluid_content: Vec<f64>,
        previous: &[usize],
    ) -> Result<PatternChange>
    where
        C: Fn() -> I,
        I: Iterator<Item = Conduit>,
    {
        let n_conduits = parts.validate()?;
        let n_pores = parts.areas.len();
        require_len("previous", n_pores, previous.len())?;
        self.check_replacement(n_pores, n_conduits, &fluid_content)?;
        self.params.conduit_law.check_conductances(
            (parts.conduits)().map(|c| c.length),
            n_conduits,
            self.params.viscosity,
        )?;
        Ok(self.commit_network(
            |network, conductances, law, viscosity| {
                network.refill(&parts, n_conduits);
                let filled = law.conductances_into(
                    network.conduits().iter().map(|c| c.length),
                    viscosity,
                    conductances,
                );
                debug_assert!(filled.is_ok(), "checked before the network changed");
            },
            fluid_content,
            Some(previous),
        ))
    }

    fn replace_network_inner(
        &mut self,
        network: Network,
        fluid_content: Vec<f64>,
        conduit_law: Option<ConduitLaw>,
        previous: Option<&[usize]>,
    ) -> Result<PatternChange> {
        self.check_replacement(network.n_pores(), network.n_conduits(), &fluid_content)?;
        let law = conduit_law.as_ref().unwrap_or(&self.params.conduit_law);
        let conductances = law.conductances(
            network.conduits().iter().map(|c| c.length),
            self.params.viscosity,
        )?;
        if let Some(law) = conduit_law {
            self.params.conduit_law = law;
        }
        Ok(self.commit_network(
            |old, old_conductances, _, _| {
                *old = network;
                *old_conductances = conductances;
            },
            fluid_content,
            previous,
        ))
    }

    /// The checks of a network replacement that do not depend on how the network is
    /// given: the contents, and the pattern's size (the only way building it can fail).
    fn check_replacement(
        &self,
        n_pores: usize,
        n_conduits: usize,
        fluid_content: &[f64],
    ) -> Result<()> {
        require_len("fluid_content", n_pores, fluid_content.len())?;
        validate_fluid_content(fluid_content)?;
        if matches!(self.options.scheme, TimeScheme::Implicit(_)) {
            Pattern::check_size(n_pores, n_conduits)?;
        }
        Ok(())
    }

    /// The infallible part of a network replacement, once everything is checked: `put`
    /// installs the new network and its conductances (given the law and the viscosity),
    /// then the contents, volumes, outflow and pattern follow.
    fn commit_network(
        &mut self,
        put: impl FnOnce(&mut Network, &mut Vec<f64>, &ConduitLaw, f64),
        fluid_content: Vec<f64>,
        previous: Option<&[usize]>,
    ) -> PatternChange {
        let drained_before = compensated_sum(
            self.fluid_content
                .iter()
                .enumerate()
                .filter(|(i, _)| self.network.is_drained(*i))
                .map(|(_, &w)| w),
        );
        // The old network goes before the new pattern is built, and the new pattern is
        // built before the old one goes (the old one carries the elimination order over):
        // two networks never live at once, nor two patterns beside the old network.
        put(
            &mut self.network,
            &mut self.conductances,
            &self.params.conduit_law,
            self.params.viscosity,
        );
        let drained_after = compensated_sum(
            fluid_content
                .iter()
                .enumerate()
                .filter(|(i, _)| self.network.is_drained(*i))
                .map(|(_, &w)| w),
        );
        self.add_outflow(drained_after - drained_before);
        let network = &self.network;
        let t = self.params.thickness;
        clear_fitted(&mut self.volumes, network.n_pores());
        self.volumes.extend(network.areas().iter().map(|a| a * t));
        self.fluid_content = fluid_content;
        for (i, w) in self.fluid_content.iter_mut().enumerate() {
            if network.is_drained(i) {
                *w = self.volumes[i];
            }
        }
        let implicit = matches!(self.options.scheme, TimeScheme::Implicit(_));
        let pattern = implicit
            .then(|| Pattern::build(network.n_pores(), network.conduits(), network.drained()));
        self.install_pattern(pattern, previous)
    }

    /// Replaces the conduit law (e.g. a new diameter) and recomputes the conductances.
    ///
    /// # Errors
    /// Conduit-law errors; on error `self` is unchanged.
    pub fn set_conduit_law(&mut self, law: ConduitLaw) -> Result<()> {
        self.conductances = law.conductances(
            self.network.conduits().iter().map(|c| c.length),
            self.params.viscosity,
        )?;
        self.params.conduit_law = law;
        Ok(())
    }

    /// Advances the fluid by `dt` (s) with the selected scheme, the skeleton held at the
    /// current geometry (call [`Fluid::update_geometry`] first for a moving one).
    ///
    /// Implicit: solves (diag(V/B_f) + Δt·L) u^{n+1} = w^n − V on the undrained pores
    /// (drained ones at u = 0), then w_i ← w_i − Δt Σ_j k_ij (u_i − u_j) conduit by conduit.
    /// Explicit: the same flux update with u^n, repeated over sub-steps.
    ///
    /// # Errors
    /// [`FluidError::InvalidParameter`] for `dt` not finite and > 0;
    /// [`FluidError::NotPositiveDefinite`] / [`FluidError::CgNotConverged`] from the solver.
    /// On error the state is unchanged.
    pub fn step(&mut self, dt: f64) -> Result<StepReport> {
        require_positive("dt", dt)?;
        let report = match self.options.scheme {
            TimeScheme::Implicit(solver) => self.step_implicit(dt, solver)?,
            TimeScheme::Explicit { safety } => self.step_explicit(dt, safety),
        };
        self.time += dt;
        Ok(report)
    }

    fn step_implicit(&mut self, dt: f64, solver: LinearSolver) -> Result<StepReport> {
        let bf = self.params.bulk_modulus;
        let system = self.system.as_mut().expect("implicit scheme has a system");
        let free = &system.pattern().free_pores;
        let volumes = &self.volumes;
        for (r, &p) in self.work_rhs.iter_mut().zip(free) {
            *r = self.fluid_content[p as usize] - volumes[p as usize];
        }
        let params = &self.params;
        for (s, &p) in self.work_storage.iter_mut().zip(free) {
            *s = params.compliant_volume(volumes[p as usize]) / bf;
        }
        let storage = &self.work_storage;
        system.assemble(
            |row| storage[row],
            self.network.conduits(),
            &self.conductances,
            dt,
        );
        let mut cg_iterations = 0;
        let mut factorised = false;
        match solver {
            LinearSolver::Cholesky => {
                system.factorize()?;
                factorised = true;
                system.solve_in_place(&mut self.work_rhs);
                std::mem::swap(&mut self.work_u, &mut self.work_rhs);
            }
            LinearSolver::StaleCholeskyPcg {
                tolerance,
                max_iterations,
            } => {
                let converged = system.has_factor() && {
                    clear_fitted(&mut self.work_x, self.work_u.len());
                    self.work_x.extend_from_slice(&self.work_u);
                    let outcome = system.solve_pcg(
                        &self.work_rhs,
                        &mut self.work_x,
                        tolerance,
                        max_iterations,
                        &mut self.cg,
                    );
                    cg_iterations = outcome.unwrap_or(max_iterations);
                    // A stale-factor solve comes only between pattern changes (78 in
                    // 2,000 coupled steps on 9,353 discs): its six work vectors (0.27 MB)
                    // are not kept for the next one.
                    self.cg = CgWork::default();
                    outcome.is_some()
                };
                if converged {
                    std::mem::swap(&mut self.work_u, &mut self.work_x);
                } else {
                    system.factorize()?;
                    factorised = true;
                    system.solve_in_place(&mut self.work_rhs);
                    std::mem::swap(&mut self.work_u, &mut self.work_rhs);
                }
            }
            LinearSolver::ConjugateGradient {
                tolerance,
                max_iterations,
            } => {
                let mut u = self.work_u.clone();
                cg_iterations = system.solve_cg(
                    &self.work_rhs,
                    &mut u,
                    tolerance,
                    max_iterations,
                    &mut self.cg,
                )?;
                self.work_u = u;
            }
        }
        let free_index = &system.pattern().free_index;
        let u_of = |pore: usize| free_row(free_index, pore).map_or(0.0, |row| self.work_u[row]);
        let boundary = apply_fluxes(
            &self.network,
            &self.conductances,
            dt,
            u_of,
            &mut self.fluid_content,
        );
        self.add_outflow(boundary);
        Ok(StepReport {
            substeps: 1,
            cg_iterations,
            factorised,
            boundary_flux: boundary,
        })
    }

    fn step_explicit(&mut self, dt: f64, safety: f64) -> StepReport {
        let h_max = self.explicit_step_limit();
        let substeps = if h_max.is_finite() {
            ((dt / (safety * h_max)).ceil() as usize).max(1)
        } else {
            1
        };
        let h = dt / substeps as f64;
        let n = self.network.n_pores();
        self.work_u.resize(n, 0.0);
        let mut total_boundary = 0.0;
        for _ in 0..substeps {
            for i in 0..n {
                self.work_u[i] = if self.network.is_drained(i) {
                    0.0
                } else {
                    self.params
                        .excess_pressure(self.fluid_content[i], self.volumes[i])
                };
            }
            let u = &self.work_u;
            let boundary = apply_fluxes(
                &self.network,
                &self.conductances,
                h,
                |p| u[p],
                &mut self.fluid_content,
            );
            total_boundary += boundary;
            self.add_outflow(boundary);
        }
        StepReport {
            substeps,
            cg_iterations: 0,
            factorised: false,
            boundary_flux: total_boundary,
        }
    }

    /// The explicit scheme's sub-step limit h_max = min_i V_c,i/(B_f Σ_j k_ij) over undrained
    /// pores with conduits (s); infinite if there are none. Below it, forward Euler is a
    /// convex update (no over-shoot); the L² stability limit is at most 2·h_max.
    pub fn explicit_step_limit(&self) -> f64 {
        let mut sum_k = vec![0.0; self.network.n_pores()];
        for (c, &k) in self.network.conduits().iter().zip(&self.conductances) {
            sum_k[c.pores[0]] += k;
            sum_k[c.pores[1]] += k;
        }
        let bf = self.params.bulk_modulus;
        (0..self.network.n_pores())
            .filter(|&i| !self.network.is_drained(i) && sum_k[i] > 0.0)
            .map(|i| self.params.compliant_volume(self.volumes[i]) / (bf * sum_k[i]))
            .fold(f64::INFINITY, f64::min)
    }

    fn add_outflow(&mut self, q: f64) {
        // Neumaier summation: the cumulative outflow stays exact to rounding over millions
        // of small steps.
        let t = self.outflow + q;
        if self.outflow.abs() >= q.abs() {
            self.outflow_compensation += (self.outflow - t) + q;
        } else {
            self.outflow_compensation += (q - t) + self.outflow;
        }
        self.outflow = t;
    }

    /// Excess pore pressures u_i = B_f (w_i − V_i)/V_i, Pa (0 for drained pores).
    pub fn pressures(&self) -> Vec<f64> {
        (0..self.network.n_pores())
            .map(|i| self.pore_pressure(i))
            .collect()
    }

    /// Excess pressure of pore `pore`, Pa, or `None` if there is no such pore.
    pub fn pressure(&self, pore: usize) -> Option<f64> {
        (pore < self.network.n_pores()).then(|| self.pore_pressure(pore))
    }

    /// Area-weighted mean excess pressure ū = Σ u_i A_i / Σ A_i over all pores, drained
    /// ones included at u = 0 (thesis eq 3.52), Pa.
    pub fn mean_pressure(&self) -> f64 {
        let areas = self.network.areas();
        let (num, den) = (0..self.network.n_pores()).fold((0.0, 0.0), |(n, d), i| {
            (n + self.pore_pressure(i) * areas[i], d + areas[i])
        });
        if den > 0.0 { num / den } else { 0.0 }
    }

    /// Fluid contents w_i (fluid volume at zero excess pressure), m³.
    pub fn fluid_content(&self) -> &[f64] {
        &self.fluid_content
    }

    /// Pore volumes V_i = A_i·t, m³.
    pub fn volumes(&self) -> &[f64] {
        &self.volumes
    }

    /// Σ w over undrained pores (compensated sum), m³.
    pub fn total_fluid(&self) -> f64 {
        compensated_sum(
            self.fluid_content
                .iter()
                .enumerate()
                .filter(|(i, _)| !self.network.is_drained(*i))
                .map(|(_, &w)| w),
        )
    }

    /// Cumulative fluid volume that left the sample through drained pores, m³.
    pub fn boundary_outflow(&self) -> f64 {
        self.outflow + self.outflow_compensation
    }

    /// Elapsed time, s.
    pub fn time(&self) -> f64 {
        self.time
    }

    /// The network.
    pub fn network(&self) -> &Network {
        &self.network
    }

    /// Conduit conductances k, m³/(Pa·s), in conduit order.
    pub fn conductances(&self) -> &[f64] {
        &self.conductances
    }

    /// Physical parameters.
    pub fn params(&self) -> &FluidParams {
        &self.params
    }

    /// Numerical options.
    pub fn options(&self) -> &SolverOptions {
        &self.options
    }

    /// Symbolic Cholesky factorisations computed so far (one per distinct sparsity pattern
    /// met; stays constant while the pattern is unchanged).
    pub fn symbolic_factorisations(&self) -> usize {
        self.system.as_ref().map_or(0, |s| s.symbolic_count)
    }

    /// Fresh AMD orderings computed so far (at most one per symbolic factorisation; fewer
    /// when [`Fluid::replace_network_tracked`] carried the order over).
    pub fn amd_orderings(&self) -> usize {
        self.system.as_ref().map_or(0, |s| s.amd_count)
    }

    /// Numeric Cholesky factorisations computed so far: one per implicit step with
    /// [`LinearSolver::Cholesky`]; with [`LinearSolver::StaleCholeskyPcg`] one per pattern
    /// change and per PCG solve that hit its bound. Counted since construction or
    /// deserialization (which refactorises once to rebuild the saved factor).
    pub fn numeric_factorisations(&self) -> usize {
        self.system.as_ref().map_or(0, |s| s.numeric_count)
    }

    /// Numeric factorisations whose elimination order split into two subtree groups (run
    /// on two threads when the pool has them; see docs/fluid.md, "Two-thread
    /// factorisation").
    pub fn split_factorisations(&self) -> usize {
        self.system.as_ref().map_or(0, |s| s.split_count)
    }

    /// Implicit steps solved by stale-factor PCG within the iteration bound.
    pub fn pcg_solves(&self) -> usize {
        self.system.as_ref().map_or(0, |s| s.pcg_solves)
    }

    /// Stale-factor PCG iterations so far, those of solves that hit the bound included.
    pub fn pcg_iterations(&self) -> usize {
        self.system.as_ref().map_or(0, |s| s.pcg_iterations)
    }
}

/// Moves Δt·k·(u_a − u_b) from pore a to pore b for every conduit. Drained pores do not
/// store it: what reaches them is returned as boundary outflow. Each flux is added to one
/// pore and subtracted from the other, so Σ w + outflow is conserved to rounding.
fn apply_fluxes(
    network: &Network,
    conductances: &[f64],
    dt: f64,
    u: impl Fn(usize) -> f64,
    fluid_content: &mut [f64],
) -> f64 {
    let drained = network.drained();
    let mut boundary = 0.0;
    for (c, &k) in network.conduits().iter().zip(conductances) {
        let [a, b] = c.pores;
        let q = dt * k * (u(a) - u(b));
        match (drained[a], drained[b]) {
            (false, false) => {
                fluid_content[a] -= q;
                fluid_content[b] += q;
            }
            (false, true) => {
                fluid_content[a] -= q;
                boundary += q;
            }
            (true, false) => {
                fluid_content[b] += q;
                boundary -= q;
            }
            (true, true) => {}
        }
    }
    boundary
}

fn validate_fluid_content(w: &[f64]) -> Result<()> {
    match w
        .iter()
        .enumerate()
        .find(|(_, w)| !(w.is_finite() && **w >= 0.0))
    {
        Some((pore, &value)) => Err(FluidError::InvalidPoreValue {
            pore,
            name: "fluid_content",
            value,
            allowed: "finite and >= 0",
        }),
        None => Ok(()),
    }
}

/// Neumaier-compensated sum.
pub(crate) fn compensated_sum(values: impl Iterator<Item = f64>) -> f64 {
    let (mut sum, mut comp) = (0.0f64, 0.0f64);
    for v in values {
        let t = sum + v;
        if sum.abs() >= v.abs() {
            comp += (sum - t) + v;
        } else {
            comp += (v - t) + sum;
        }
        sum = t;
    }
    sum + comp
}

/// The state of a [`Fluid`] that determines its future, as serialized: everything but the
/// assembled system and the solver scratch, which are pure functions of it (the system is
/// re-assembled at every implicit step), plus two parts of the solver that depend on the
/// history: the elimination order the factorisation uses (a function of the history of
/// patterns) and, for the stale-factor solver, the assembled values the current factor was
/// computed from (restoring refactorises them into the identical factor). Restoring it and
/// stepping gives results bit for bit equal to stepping the original.
#[derive(Serialize)]
struct FluidStateRef<'a> {
    params: &'a FluidParams,
    options: &'a SolverOptions,
    network: &'a Network,
    conductances: &'a [f64],
    fluid_content: &'a [f64],
    volumes: &'a [f64],
    outflow: f64,
    outflow_compensation: f64,
    time: f64,
    /// The CG warm start (or the explicit scheme's per-pore pressures).
    work_u: &'a [f64],
    /// The Cholesky elimination order (a function of the history of patterns).
    elimination_order: EliminationOrder,
    /// The assembled values the current numeric factor was computed from, for the
    /// stale-factor solver (the factor is a function of them, the pattern and the order).
    factor_source: Option<Vec<f64>>,
}

#[derive(Deserialize)]
struct FluidState {
    params: FluidParams,
    options: SolverOptions,
    network: Network,
    conductances: Vec<f64>,
    fluid_content: Vec<f64>,
    volumes: Vec<f64>,
    outflow: f64,
    outflow_compensation: f64,
    time: f64,
    work_u: Vec<f64>,
    elimination_order: EliminationOrder,
    factor_source: Option<Vec<f64>>,
}

impl Serialize for Fluid {
    fn serialize<S: serde::Serializer>(
        &self,
        serializer: S,
    ) -> std::result::Result<S::Ok, S::Error> {
        FluidStateRef {
            params: &self.params,
            options: &self.options,
            network: &self.network,
            conductances: &self.conductances,
            fluid_content: &self.fluid_content,
            volumes: &self.volumes,
            outflow: self.outflow,
            outflow_compensation: self.outflow_compensation,
            time: self.time,
            work_u: &self.work_u,
            elimination_order: self
                .system
                .as_ref()
                .map(SpdSystem::elimination_order)
                .unwrap_or_default(),
            factor_source: self
                .system
                .as_ref()
                .filter(|_| self.reuses_stale_factor())
                .and_then(SpdSystem::factor_source),
        }
        .serialize(serializer)
    }
}

impl<'de> Deserialize<'de> for Fluid {
    fn deserialize<D: serde::Deserializer<'de>>(
        deserializer: D,
    ) -> std::result::Result<Self, D::Error> {
        use serde::de::Error;
        let state = FluidState::deserialize(deserializer)?;
        state.params.validate().map_err(D::Error::custom)?;
        state.options.validate().map_err(D::Error::custom)?;
        let n = state.network.n_pores();
        let per_pore = [
            ("fluid_content", state.fluid_content.len()),
            ("volumes", state.volumes.len()),
        ];
        for (field, len) in per_pore {
            if len != n {
                return Err(D::Error::custom(format!(
                    "fluid state: `{field}` has {len} entries for {n} pores"
                )));
            }
        }
        if state.conductances.len() != state.network.conduits().len() {
            return Err(D::Error::custom(format!(
                "fluid state: {} conductances for {} conduits",
                state.conductances.len(),
                state.network.conduits().len()
            )));
        }
        let mut fluid = Self {
            params: state.params,
            options: state.options,
            network: state.network,
            conductances: state.conductances,
            fluid_content: state.fluid_content,
            volumes: state.volumes,
            outflow: state.outflow,
            outflow_compensation: state.outflow_compensation,
            time: state.time,
            system: None,
            work_u: Vec::new(),
            work_rhs: Vec::new(),
            work_storage: Vec::new(),
            work_x: Vec::new(),
            cg: CgWork::default(),
        };
        fluid.rebuild_pattern().map_err(D::Error::custom)?;
        // The warm start is part of the state: a CG solve started elsewhere would converge
        // to other bits.
        if state.work_u.len() != fluid.work_u.len() {
            return Err(D::Error::custom(format!(
                "fluid state: warm start has {} entries, the system {}",
                state.work_u.len(),
                fluid.work_u.len()
            )));
        }
        fluid.work_u = state.work_u;
        if let Some(system) = &mut fluid.system {
            system
                .restore_elimination_order(state.elimination_order)
                .map_err(D::Error::custom)?;
            if let Some(source) = &state.factor_source {
                system.restore_factor(source).map_err(D::Error::custom)?;
            }
        }
        Ok(fluid)
    }
}
