//! Steady flow on a fixed network and the Darcy permeability test (thesis 3.8.3, SPEC §5).
//!
//! Owns [`SteadySolver`] (pressures with some pores prescribed: Σ_j k_ij (p_i − p_j) = 0 at
//! every free pore) and [`DarcyTest`] (Δp between an inlet and an outlet band; hydraulic
//! conductivity K = Q/(i·A) with i = Δp/(ρ_w g H) and A = W·t; intrinsic permeability
//! κ = K μ/(ρ_w g) = Q μ H/(A Δp)).
//!
//! Invariants: the free-pore Laplacian is symmetric positive definite exactly when every
//! connected cluster of pores contains a prescribed pore; [`SteadySolver::new`] checks this
//! (union-find) and otherwise returns [`FluidError::NoFixedPressurePath`] rather than a
//! singular solve with NaN pressures. The symbolic factorisation is computed once per
//! solver and reused by every [`SteadySolver::solve`].

use serde::{Deserialize, Serialize};

use crate::conduit::ConduitLaw;
use crate::error::{FluidError, Result, require_len, require_positive};
use crate::network::{Conduit, Network, validate_conduits};
use crate::system::{Pattern, SpdSystem, free_row, parallelism};

/// A steady flow field.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct SteadyFlow {
    /// Pressure of every pore, Pa (prescribed ones included).
    pub pressures: Vec<f64>,
    /// Flow q_c = k_c (p_a − p_b) through every conduit from `pores[0]` to `pores[1]`,
    /// m³/s.
    pub conduit_flows: Vec<f64>,
}

impl SteadyFlow {
    /// Net flow out of each pore, Σ_j q_ij, m³/s: zero at free pores (to the solve's
    /// rounding), the boundary flux at prescribed ones.
    pub fn net_outflow(&self, conduits: &[Conduit]) -> Vec<f64> {
        let mut out = vec![0.0; self.pressures.len()];
        for (c, &q) in conduits.iter().zip(&self.conduit_flows) {
            out[c.pores[0]] += q;
            out[c.pores[1]] -= q;
        }
        out
    }
}

/// Steady-state pressure solver with prescribed pressures on some pores.
///
/// Solves L_ff p_f = −L_fd p_d (L the conduit Laplacian, f free pores, d prescribed) by
/// sparse Cholesky. The pattern and its symbolic factorisation are built once in
/// [`SteadySolver::new`]; [`SteadySolver::solve`] takes any conductances for the same
/// conduits.
pub struct SteadySolver {
    n_pores: usize,
    conduits: Vec<Conduit>,
    prescribed: Vec<f64>,
    is_fixed: Vec<bool>,
    system: SpdSystem,
}

impl SteadySolver {
    /// A solver for `n_pores` pores joined by `conduits`, with pressure `p` (Pa) prescribed
    /// at each `(pore, p)` of `fixed` (a repeated pore takes the last value).
    ///
    /// # Errors
    /// Conduit validation errors; [`FluidError::PoreOutOfRange`];
    /// [`FluidError::InvalidParameter`] for a non-finite prescribed pressure;
    /// [`FluidError::NoFixedPressurePath`] if some cluster has no prescribed pore;
    /// [`FluidError::LinearAlgebra`] for a system too large for the factor's 32-bit
    /// indices.
    pub fn new(n_pores: usize, conduits: Vec<Conduit>, fixed: &[(usize, f64)]) -> Result<Self> {
        validate_conduits(n_pores, &conduits)?;
        let mut is_fixed = vec![false; n_pores];
        let mut prescribed = vec![0.0; n_pores];
        for &(pore, p) in fixed {
            if pore >= n_pores {
                return Err(FluidError::PoreOutOfRange {
                    what: "fixed pressures",
                    pore,
                    n_pores,
                });
            }
            if !p.is_finite() {
                return Err(FluidError::InvalidParameter {
                    name: "prescribed pressure",
                    value: p,
                    allowed: "finite",
                });
            }
            is_fixed[pore] = true;
            prescribed[pore] = p;
        }
        check_every_cluster_fixed(n_pores, &conduits, &is_fixed)?;
        let pattern = Pattern::new(n_pores, &conduits, &is_fixed)?;
        Ok(Self {
            n_pores,
            conduits,
            prescribed,
            is_fixed,
            system: SpdSystem::new(pattern, parallelism(1)),
        })
    }

    /// Number of pores.
    pub fn n_pores(&self) -> usize {
        self.n_pores
    }

    /// The conduits.
    pub fn conduits(&self) -> &[Conduit] {
        &self.conduits
    }

    /// Solves for the pressures with conductances `conductances` (m³/(Pa·s), conduit order).
    ///
    /// # Errors
    /// [`FluidError::LengthMismatch`]; [`FluidError::InvalidParameter`] for a conductance
    /// that is not finite and > 0; [`FluidError::NotPositiveDefinite`] if the values are
    /// so extreme the matrix is numerically singular.
    pub fn solve(&mut self, conductances: &[f64]) -> Result<SteadyFlow> {
        require_len("conductances", self.conduits.len(), conductances.len())?;
        if let Some(&k) = conductances.iter().find(|k| !(k.is_finite() && **k > 0.0)) {
            return Err(FluidError::InvalidParameter {
                name: "conductance",
                value: k,
                allowed: "finite and > 0",
            });
        }
        self.system
            .assemble(|_| 0.0, &self.conduits, conductances, 1.0);
        let pattern = self.system.pattern();
        let mut rhs = vec![0.0; pattern.n()];
        for (c, &k) in self.conduits.iter().zip(conductances) {
            let [a, b] = c.pores;
            let (ra, rb) = (
                free_row(&pattern.free_index, a),
                free_row(&pattern.free_index, b),
            );
            match (ra, rb) {
                (Some(ra), None) => rhs[ra] += k * self.prescribed[b],
                (None, Some(rb)) => rhs[rb] += k * self.prescribed[a],
                _ => {}
            }
        }
        self.system.factorize()?;
        self.system.solve_in_place(&mut rhs);
        let pattern = self.system.pattern();
        let mut pressures = self.prescribed.clone();
        for (row, &pore) in pattern.free_pores.iter().enumerate() {
            pressures[pore as usize] = rhs[row];
        }
        let conduit_flows = self
            .conduits
            .iter()
            .zip(conductances)
            .map(|(c, &k)| k * (pressures[c.pores[0]] - pressures[c.pores[1]]))
            .collect();
        Ok(SteadyFlow {
            pressures,
            conduit_flows,
        })
    }

    /// Whether pore `pore` has a prescribed pressure (`None` if there is no such pore).
    pub fn is_fixed(&self, pore: usize) -> Option<bool> {
        self.is_fixed.get(pore).copied()
    }
}

/// Returns an error naming the first cluster (in pore order) without a prescribed pore.
fn check_every_cluster_fixed(n: usize, conduits: &[Conduit], fixed: &[bool]) -> Result<()> {
    let labels = crate::network::cluster_labels(n, conduits.iter().map(|c| c.pores));
    let mut has_fixed = vec![false; n];
    let mut size = vec![0usize; n];
    for (&r, &is_fixed) in labels.iter().zip(fixed) {
        has_fixed[r] |= is_fixed;
        size[r] += 1;
    }
    for (i, &r) in labels.iter().enumerate() {
        if !has_fixed[r] {
            return Err(FluidError::NoFixedPressurePath {
                pore: i,
                cluster_size: size[r],
            });
        }
    }
    Ok(())
}

/// A Darcy permeability test on a fixed skeleton: pressure `pressure_drop` on the inlet
/// pores, 0 on the outlet pores, no flow elsewhere (thesis 3.8.3).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct DarcyTest {
    /// Pores held at p = Δp (e.g. the top band).
    pub inlet: Vec<usize>,
    /// Pores held at p = 0 (e.g. the bottom band).
    pub outlet: Vec<usize>,
    /// Pressure drop Δp, Pa.
    pub pressure_drop: f64,
    /// Sample width W across the flow, m.
    pub width: f64,
    /// Sample height H along the flow (distance between the bands), m.
    pub height: f64,
    /// Out-of-plane thickness t, m (cross-section A = W·t).
    pub thickness: f64,
    /// Fluid viscosity μ, Pa·s (for the conductances and κ).
    pub viscosity: f64,
    /// Fluid density ρ_w, kg/m³ (default 1000).
    pub fluid_density: f64,
    /// Gravity g, m/s² (default 9.81).
    pub gravity: f64,
}

/// Result of a [`DarcyTest`].
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Permeability {
    /// Flow into the sample through the inlet pores, Q, m³/s.
    pub inflow: f64,
    /// Flow out through the outlet pores, m³/s (equals `inflow` to rounding).
    pub outflow: f64,
    /// Hydraulic gradient i = Δp/(ρ_w g H).
    pub hydraulic_gradient: f64,
    /// Cross-section A = W·t, m².
    pub area: f64,
    /// Hydraulic conductivity K = Q/(i A), m/s.
    pub hydraulic_conductivity: f64,
    /// Intrinsic permeability κ = K μ/(ρ_w g), m².
    pub intrinsic_permeability: f64,
    /// The steady flow field.
    pub flow: SteadyFlow,
}

impl DarcyTest {
    /// A test with ρ_w = 1000 kg/m³ and g = 9.81 m/s².
    #[allow(clippy::too_many_arguments)]
    pub fn new(
        inlet: Vec<usize>,
        outlet: Vec<usize>,
        pressure_drop: f64,
        width: f64,
        height: f64,
        thickness: f64,
        viscosity: f64,
    ) -> Self {
        Self {
            inlet,
            outlet,
            pressure_drop,
            width,
            height,
            thickness,
            viscosity,
            fluid_density: 1000.0,
            gravity: 9.81,
        }
    }

    fn validate(&self) -> Result<()> {
        require_positive("pressure_drop", self.pressure_drop)?;
        require_positive("width", self.width)?;
        require_positive("height", self.height)?;
        require_positive("thickness", self.thickness)?;
        require_positive("viscosity", self.viscosity)?;
        require_positive("fluid_density", self.fluid_density)?;
        require_positive("gravity", self.gravity)?;
        if self.inlet.is_empty() {
            return Err(FluidError::EmptyPoreSet { which: "inlet" });
        }
        if self.outlet.is_empty() {
            return Err(FluidError::EmptyPoreSet { which: "outlet" });
        }
        if let Some(&pore) = self.inlet.iter().find(|p| self.outlet.contains(p)) {
            return Err(FluidError::InletIsOutlet { pore });
        }
        Ok(())
    }

    /// A steady solver for this test's boundary conditions on the given conduits (reuse it
    /// to re-solve with other conductances).
    ///
    /// # Errors
    /// As [`SteadySolver::new`], plus the test's own parameter checks.
    pub fn solver(&self, n_pores: usize, conduits: Vec<Conduit>) -> Result<SteadySolver> {
        self.validate()?;
        let fixed: Vec<(usize, f64)> = self
            .inlet
            .iter()
            .map(|&p| (p, self.pressure_drop))
            .chain(self.outlet.iter().map(|&p| (p, 0.0)))
            .collect();
        SteadySolver::new(n_pores, conduits, &fixed)
    }

    /// Runs the test with a prepared solver and conductances (m³/(Pa·s)).
    ///
    /// # Errors
    /// As [`SteadySolver::solve`].
    pub fn run_with(
        &self,
        solver: &mut SteadySolver,
        conductances: &[f64],
    ) -> Result<Permeability> {
        self.validate()?;
        let flow = solver.solve(conductances)?;
        let mut is_inlet = vec![false; solver.n_pores()];
        let mut is_outlet = vec![false; solver.n_pores()];
        self.inlet.iter().for_each(|&p| is_inlet[p] = true);
        self.outlet.iter().for_each(|&p| is_outlet[p] = true);
        let (mut inflow, mut outflow) = (0.0, 0.0);
        for (c, &q) in solver.conduits().iter().zip(&flow.conduit_flows) {
            let [a, b] = c.pores;
            // Net flow out of the inlet set and into the outlet set; conduits inside a set
            // carry no flow (both ends at the same prescribed pressure).
            match (is_inlet[a], is_inlet[b]) {
                (true, false) => inflow += q,
                (false, true) => inflow -= q,
                _ => {}
            }
            match (is_outlet[a], is_outlet[b]) {
                (false, true) => outflow += q,
                (true, false) => outflow -= q,
                _ => {}
            }
        }
        let hydraulic_gradient =
            self.pressure_drop / (self.fluid_density * self.gravity * self.height);
        let area = self.width * self.thickness;
        let hydraulic_conductivity = inflow / (hydraulic_gradient * area);
        let intrinsic_permeability =
            hydraulic_conductivity * self.viscosity / (self.fluid_density * self.gravity);
        Ok(Permeability {
            inflow,
            outflow,
            hydraulic_gradient,
            area,
            hydraulic_conductivity,
            intrinsic_permeability,
            flow,
        })
    }

    /// Runs the test on `n_pores` pores joined by `conduits` with the given conductances.
    ///
    /// # Errors
    /// As [`DarcyTest::solver`] and [`SteadySolver::solve`].
    pub fn run(
        &self,
        n_pores: usize,
        conduits: &[Conduit],
        conductances: &[f64],
    ) -> Result<Permeability> {
        let mut solver = self.solver(n_pores, conduits.to_vec())?;
        self.run_with(&mut solver, conductances)
    }

    /// Runs the test on a [`Network`] with conductances from `law` and this test's
    /// viscosity (the network's drained labels are ignored: inlet and outlet are the
    /// test's).
    ///
    /// # Errors
    /// Conduit-law errors and those of [`DarcyTest::run`].
    pub fn run_on_network(&self, network: &Network, law: &ConduitLaw) -> Result<Permeability> {
        let k = law.conductances(network.conduits().iter().map(|c| c.length), self.viscosity)?;
        self.run(network.n_pores(), network.conduits(), &k)
    }
}
