//! The implicit step by conjugate gradients preconditioned by a stale Cholesky factor
//! ([`LinearSolver::StaleCholeskyPcg`], the default): the pressures of a fresh
//! factorisation every step to 1e-10 over long runs of a deforming skeleton, a
//! refactorisation when the matrix drifts too far for the iteration bound and when the
//! pattern changes, the exact fluid balance whatever the tolerance, and bit-for-bit resume
//! (the factor is part of the history).

mod common;

use common::{Rng, disordered_grid, fluid_balance, network_with, pressure_gap};
use poredem_fluid::{
    Fluid, FluidParams, LinearSolver, Network, PCG_MAX_ITERATIONS, SolverOptions, TimeScheme,
};

const NX: usize = 28;
const NY: usize = 28;

/// Δt·k / (V/B_f) ≈ 10² here: the matrix is dominated by the conduit Laplacian, as in
/// coupled runs.
const DT: f64 = 1e-8;

/// A disordered grid with one diagonal per cell, drained along the bottom and top rows.
fn grid(rng: &mut Rng) -> Network {
    grid_drained(rng, true)
}

/// The same grid, drained along the bottom and top rows or (`drained` false) sealed, as
/// in an undrained test.
fn grid_drained(rng: &mut Rng, drained: bool) -> Network {
    let base = disordered_grid(NX, NY, 1e-4, 5e-9, rng);
    let mut pairs: Vec<[usize; 2]> = base.conduits().iter().map(|c| c.pores).collect();
    for r in 0..NY - 1 {
        for c in 0..NX - 1 {
            pairs.push([r * NX + c, (r + 1) * NX + c + 1]);
        }
    }
    let drained: Vec<usize> = if drained {
        (0..NX).chain(NX * (NY - 1)..NX * NY).collect()
    } else {
        Vec::new()
    };
    network_with(
        base.areas().to_vec(),
        base.centroids().to_vec(),
        &pairs,
        &drained,
    )
}

fn fluid_with(network: Network, solver: LinearSolver, rng: &mut Rng) -> Fluid {
    let n = network.n_pores();
    let options = SolverOptions {
        scheme: TimeScheme::Implicit(solver),
        ..SolverOptions::default()
    };
    let mut fluid = Fluid::new(network, FluidParams::default(), options).unwrap();
    let u0: Vec<f64> = (0..n).map(|_| rng.range(1e4, 9e4)).collect();
    fluid.set_pressures(&u0).unwrap();
    fluid
}

/// A sealed sample at 100–300 kPa, the range of an undrained test: the pressures stay far
/// above the resolution of the stored state (w ≈ V holds u to about B_f·ε ≈ 2.4e-7 Pa).
fn sealed_fluid(network: Network, solver: LinearSolver) -> Fluid {
    let mut rng = Rng::new(5);
    let mut fluid = fluid_with(network, solver, &mut rng);
    let u0: Vec<f64> = (0..fluid.network().n_pores())
        .map(|_| rng.range(1e5, 3e5))
        .collect();
    fluid.set_pressures(&u0).unwrap();
    fluid
}

/// A skeleton that deforms slowly: pore areas and conduit lengths oscillate about their
/// initial values with per-pore phases (±0.05 % and ±0.5 %, periods of 400 and 300 steps),
/// so the step matrix drifts by up to ~10⁻⁴ per step and the squeezing keeps generating
/// pressure.
struct Skeleton {
    areas: Vec<f64>,
    lengths: Vec<f64>,
    area_phase: Vec<f64>,
    length_phase: Vec<f64>,
}

impl Skeleton {
    fn of(network: &Network, rng: &mut Rng) -> Self {
        let tau = std::f64::consts::TAU;
        Self {
            areas: network.areas().to_vec(),
            lengths: network.conduits().iter().map(|c| c.length).collect(),
            area_phase: (0..network.n_pores())
                .map(|_| tau * rng.uniform())
                .collect(),
            length_phase: (0..network.n_conduits())
                .map(|_| tau * rng.uniform())
                .collect(),
        }
    }

    fn at(&self, step: usize) -> (Vec<f64>, Vec<f64>) {
        let tau = std::f64::consts::TAU;
        let s = step as f64;
        let areas = self
            .areas
            .iter()
            .zip(&self.area_phase)
            .map(|(a, phi)| a * (1.0 + 5e-4 * (tau * s / 400.0 + phi).sin()))
            .collect();
        let lengths = self
            .lengths
            .iter()
            .zip(&self.length_phase)
            .map(|(l, phi)| l * (1.0 + 5e-3 * (tau * s / 300.0 + phi).sin()))
            .collect();
        (areas, lengths)
    }

    fn apply(&self, step: usize, fluids: &mut [&mut Fluid]) {
        let (areas, lengths) = self.at(step);
        for fluid in fluids {
            fluid.update_geometry(&areas, Some(&lengths)).unwrap();
        }
    }
}

fn bits(fluid: &Fluid) -> Vec<u64> {
    fluid
        .fluid_content()
        .iter()
        .chain([fluid.boundary_outflow(), fluid.time()].iter())
        .map(|v| v.to_bits())
        .collect()
}

/// 1,200 steps of a sealed, slowly deforming sample by both solvers: the pressures agree
/// to 1e-10 of max |u| at every step (measured 1.2e-11; the stored state resolves u to
/// B_f·ε ≈ 2.4e-7 Pa, 1e-12 of these pressures), while PCG solves nearly every step.
#[test]
fn stale_factor_pcg_gives_the_pressures_of_a_fresh_factorisation_every_step() {
    let mut rng = Rng::new(21);
    let network = grid_drained(&mut rng, false);
    let skeleton = Skeleton::of(&network, &mut rng);
    let mut direct = sealed_fluid(network.clone(), LinearSolver::Cholesky);
    let mut pcg = sealed_fluid(network, LinearSolver::STALE_CHOLESKY_PCG);
    let steps = 1200;
    let mut worst = 0.0f64;
    for step in 1..=steps {
        skeleton.apply(step, &mut [&mut direct, &mut pcg]);
        direct.step(DT).unwrap();
        let report = pcg.step(DT).unwrap();
        assert!(report.factorised || report.cg_iterations <= PCG_MAX_ITERATIONS);
        worst = worst.max(pressure_gap(&direct.pressures(), &pcg.pressures()));
    }
    println!(
        "worst gap {worst:.2e} of max |u|; {} factorisations, {} PCG solves, {} iterations over {steps} steps",
        pcg.numeric_factorisations(),
        pcg.pcg_solves(),
        pcg.pcg_iterations()
    );
    assert!(worst <= 1e-10, "PCG and direct steps differ by {worst:e}");
    // The comparison is only worth something if PCG did most of the steps.
    assert_eq!(direct.numeric_factorisations(), steps);
    assert!(
        pcg.pcg_solves() >= steps * 3 / 4,
        "only {} of {steps} steps solved by PCG",
        pcg.pcg_solves()
    );
    assert_eq!(pcg.pcg_solves() + pcg.numeric_factorisations(), steps);
}

#[test]
fn a_matrix_drifted_beyond_the_iteration_bound_is_refactorised_and_solved_directly() {
    let mut rng = Rng::new(22);
    let network = grid(&mut rng);
    let mut direct = fluid_with(network.clone(), LinearSolver::Cholesky, &mut Rng::new(6));
    let mut pcg = fluid_with(network.clone(), LinearSolver::STALE_CHOLESKY_PCG, &mut rng);
    // The first step has no factor yet.
    assert!(pcg.step(DT).unwrap().factorised);
    assert_eq!(pcg.numeric_factorisations(), 1);
    // A small change is solved by PCG with that factor.
    let areas: Vec<f64> = network.areas().iter().map(|a| a * (1.0 - 1e-5)).collect();
    pcg.update_geometry(&areas, None).unwrap();
    let report = pcg.step(DT).unwrap();
    assert!(!report.factorised);
    assert!((1..=PCG_MAX_ITERATIONS).contains(&report.cg_iterations));
    // Conductances changed by factors 1/2..2 independently: the stale factor's
    // preconditioned spectrum spreads over [~1/2, ~2] and PCG cannot reach 1e-14 within
    // the bound, so the step refactorises.
    let lengths: Vec<f64> = network
        .conduits()
        .iter()
        .map(|c| c.length * 2f64.powf(2.0 * rng.uniform() - 1.0))
        .collect();
    for fluid in [&mut direct, &mut pcg] {
        fluid.update_geometry(&areas, Some(&lengths)).unwrap();
    }
    let u0 = pcg.pressures();
    direct.set_pressures(&u0).unwrap();
    pcg.set_pressures(&u0).unwrap();
    let (iterations_before, solves_before) = (pcg.pcg_iterations(), pcg.pcg_solves());
    let report = pcg.step(DT).unwrap();
    direct.step(DT).unwrap();
    assert!(report.factorised);
    assert_eq!(report.cg_iterations, PCG_MAX_ITERATIONS);
    assert_eq!(pcg.numeric_factorisations(), 2);
    assert_eq!(pcg.pcg_solves(), solves_before);
    assert_eq!(pcg.pcg_iterations(), iterations_before + PCG_MAX_ITERATIONS);
    // The fallback is the direct step itself: the same bits as a fresh factorisation.
    let content_bits =
        |f: &Fluid| -> Vec<u64> { f.fluid_content().iter().map(|w| w.to_bits()).collect() };
    assert_eq!(content_bits(&pcg), content_bits(&direct));
    // The refreshed factor is exact for the unchanged matrix: PCG needs at most a
    // rounding-level correction.
    let report = pcg.step(DT).unwrap();
    assert!(!report.factorised, "the fresh factor fits the same matrix");
    assert!(
        report.cg_iterations <= 2,
        "{} iterations",
        report.cg_iterations
    );
}

#[test]
fn a_pattern_change_refactorises_and_an_equal_pattern_keeps_the_stale_factor() {
    let mut rng = Rng::new(23);
    let network = grid(&mut rng);
    let mut pcg = fluid_with(network.clone(), LinearSolver::STALE_CHOLESKY_PCG, &mut rng);
    pcg.step(DT).unwrap();
    let squeezed: Vec<f64> = network.areas().iter().map(|a| a * 0.9999).collect();
    pcg.update_geometry(&squeezed, None).unwrap();
    assert!(!pcg.step(DT).unwrap().factorised);
    // The same network again (a topology change that keeps the pattern): still PCG.
    let w = pcg.fluid_content().to_vec();
    pcg.replace_network(network.clone(), w, None).unwrap();
    assert!(!pcg.step(DT).unwrap().factorised);
    // One interior conduit fewer: a new pattern, a fresh factorisation.
    let pairs: Vec<[usize; 2]> = network.conduits().iter().map(|c| c.pores).collect();
    let victim = pairs
        .iter()
        .position(|p| !network.drained()[p[0]] && !network.drained()[p[1]])
        .unwrap();
    let mut fewer = pairs.clone();
    fewer.remove(victim);
    let drained: Vec<usize> = (0..network.n_pores())
        .filter(|&p| network.drained()[p])
        .collect();
    let other = network_with(
        network.areas().to_vec(),
        network.centroids().to_vec(),
        &fewer,
        &drained,
    );
    let before = fluid_balance(&pcg);
    let w = pcg.fluid_content().to_vec();
    let factorisations = pcg.numeric_factorisations();
    pcg.replace_network(other, w, None).unwrap();
    let report = pcg.step(DT).unwrap();
    assert!(report.factorised);
    assert_eq!(report.cg_iterations, 0);
    assert_eq!(pcg.numeric_factorisations(), factorisations + 1);
    pcg.update_geometry(&squeezed, None).unwrap();
    assert!(!pcg.step(DT).unwrap().factorised);
    let after = fluid_balance(&pcg);
    assert!(((after - before) / before).abs() <= 1e-12);
}

#[test]
fn fluid_is_conserved_to_rounding_by_stale_factor_steps_whatever_the_tolerance() {
    for tolerance in [1e-14, 1e-3] {
        let mut rng = Rng::new(24);
        let network = grid(&mut rng);
        let skeleton = Skeleton::of(&network, &mut rng);
        let solver = LinearSolver::StaleCholeskyPcg {
            tolerance,
            max_iterations: PCG_MAX_ITERATIONS,
        };
        let mut pcg = fluid_with(network, solver, &mut rng);
        let initial = fluid_balance(&pcg);
        let mut outflow_seen = false;
        for step in 1..=600 {
            skeleton.apply(step, &mut [&mut pcg]);
            let report = pcg.step(DT).unwrap();
            outflow_seen |= report.boundary_flux != 0.0;
            let drift = ((fluid_balance(&pcg) - initial) / initial).abs();
            assert!(
                drift <= 1e-12,
                "tolerance {tolerance:e}, step {step}: Σw + outflow drifted by {drift:e}"
            );
        }
        assert!(outflow_seen && pcg.boundary_outflow().abs() > 0.0);
        assert!(pcg.pcg_solves() > 500, "{} PCG solves", pcg.pcg_solves());
    }
}

#[test]
fn a_fluid_restored_with_its_stale_factor_continues_bit_for_bit() {
    let mut rng = Rng::new(25);
    let network = grid(&mut rng);
    let skeleton = Skeleton::of(&network, &mut rng);
    let mut original = fluid_with(network, LinearSolver::STALE_CHOLESKY_PCG, &mut rng);
    for step in 1..=150 {
        skeleton.apply(step, &mut [&mut original]);
        original.step(DT).unwrap();
    }
    // Saved between steps, with a factor several steps old.
    assert!(original.pcg_solves() > 100);
    let text = serde_json::to_string(&original).unwrap();
    let mut resumed: Fluid = serde_json::from_str(&text).unwrap();
    // The same state without the saved factor: its first step factorises the current
    // matrix instead of iterating with the stale factor, which gives other bits.
    let mut state: serde_json::Value = serde_json::from_str(&text).unwrap();
    assert!(state["factor_source"].is_array());
    state["factor_source"] = serde_json::Value::Null;
    let mut without_factor: Fluid = serde_json::from_value(state).unwrap();
    let (start_original, start_resumed) = (
        original.numeric_factorisations(),
        resumed.numeric_factorisations(),
    );
    assert_eq!(
        start_resumed, 1,
        "restoring refactorises the saved values once"
    );
    let mut differs = false;
    for step in 151..=400 {
        skeleton.apply(
            step,
            &mut [&mut original, &mut resumed, &mut without_factor],
        );
        let a = original.step(DT).unwrap();
        let b = resumed.step(DT).unwrap();
        let c = without_factor.step(DT).unwrap();
        assert_eq!(a, b, "step {step}");
        assert_eq!(bits(&original), bits(&resumed), "step {step}");
        if step == 151 {
            assert!(!a.factorised && c.factorised);
        }
        differs |= bits(&original) != bits(&without_factor);
    }
    assert!(differs, "the saved factor made no difference");
    assert_eq!(
        original.numeric_factorisations() - start_original,
        resumed.numeric_factorisations() - start_resumed
    );
    assert!(original.pcg_solves() > 300);
}
