//! Fluid conservation and equalization (thesis 3.8.2, SPEC §5 and §8).

mod common;

use common::{Rng, disordered_grid, rel};
use glam::DVec2;
use poredem_fluid::{
    Conduit, Fluid, FluidParams, LinearSolver, Network, SolverOptions, TimeScheme,
};
use proptest::prelude::*;

const SPACING: f64 = 1e-4;
const AREA: f64 = 5e-9;

fn options(scheme: TimeScheme) -> SolverOptions {
    SolverOptions {
        scheme,
        ..SolverOptions::default()
    }
}

/// Characteristic relaxation time of one pore, V/(B_f k), s.
fn pore_time(fluid: &Fluid) -> f64 {
    let v = fluid.volumes()[0];
    v / (fluid.params().bulk_modulus * fluid.conductances()[0])
}

fn volume_weighted_mean(volumes: &[f64], u: &[f64]) -> f64 {
    let num: f64 = volumes.iter().zip(u).map(|(v, u)| v * u).sum();
    num / volumes.iter().sum::<f64>()
}

#[test]
fn equalization_converges_to_the_volume_weighted_mean_and_conserves_fluid_every_step() {
    let mut rng = Rng::new(7);
    let network = disordered_grid(40, 40, SPACING, AREA, &mut rng);
    let n = network.n_pores();
    let mut fluid = Fluid::new(network, FluidParams::default(), SolverOptions::default()).unwrap();
    let u0: Vec<f64> = (0..n).map(|_| rng.range(0.0, 50e3)).collect();
    fluid.set_pressures(&u0).unwrap();
    let target = volume_weighted_mean(fluid.volumes(), &u0);
    let total0 = fluid.total_fluid();
    // Implicit Euler is unconditionally stable: grow Δt geometrically from the single-pore
    // time τ to 1e4·τ, far beyond the slowest (network-scale, ~N²τ/π² ≈ 200τ) relaxation
    // time, then hold it. Not further: the default solver's contract (backward error
    // 2e-15) leaves each step's u within about 2e-15·(1 + 2Δt/τ)|u| of the solved one,
    // i.e. 4e-10 relative at 1e5·τ, the size of the 1e-9 checked here; at 1e4·τ the
    // converged u is within 1.5e-6 Pa (one-piece factor) and 3.1e-6 Pa (split factor).
    let tau = pore_time(&fluid);
    let mut dt = tau;
    let mut worst_drift: f64 = 0.0;
    for _ in 0..80 {
        fluid.step(dt).unwrap();
        worst_drift = worst_drift.max(rel(fluid.total_fluid(), total0));
        dt = (dt * 1.3).min(1e4 * tau);
    }
    assert!(worst_drift <= 1e-12, "Σw drifted by {worst_drift:e}");
    let u = fluid.pressures();
    let worst = u.iter().map(|u| (u - target).abs()).fold(0.0, f64::max);
    assert!(
        worst <= 1e-9 * 50e3,
        "max |u - ū_V| = {worst:e} Pa (ū_V = {target} Pa)"
    );
    // ū (eq 3.52) is area-weighted; with V = A·t it equals the converged value.
    assert!((fluid.mean_pressure() - target).abs() <= 1e-9 * 50e3);
}

/// Σw + outflow for each scheme on a drained, moving network (areas change every step).
fn drift_with_scheme(scheme: TimeScheme, steps: usize) -> f64 {
    let mut rng = Rng::new(11);
    let mut network = disordered_grid(12, 12, SPACING, AREA, &mut rng);
    network.drain_where(|i, _| i % 12 == 0);
    let n = network.n_pores();
    let base_areas = network.areas().to_vec();
    let mut fluid = Fluid::new(network, FluidParams::default(), options(scheme)).unwrap();
    let u0: Vec<f64> = (0..n).map(|_| rng.range(0.0, 50e3)).collect();
    fluid.set_pressures(&u0).unwrap();
    let total0 = fluid.total_fluid();
    let dt = 20.0 * pore_time(&fluid);
    let mut worst: f64 = 0.0;
    for s in 0..steps {
        let phase = s as f64 * 0.3;
        let areas: Vec<f64> = base_areas
            .iter()
            .enumerate()
            .map(|(i, a)| a * (1.0 + 0.01 * (phase + i as f64).sin()))
            .collect();
        fluid.update_geometry(&areas, None).unwrap();
        fluid.step(dt).unwrap();
        let conserved = fluid.total_fluid() + fluid.boundary_outflow();
        worst = worst.max(rel(conserved, total0));
    }
    assert!(fluid.boundary_outflow() > 0.0, "fluid should drain");
    worst
}

#[test]
fn fluid_plus_outflow_is_conserved_by_implicit_cholesky() {
    let drift = drift_with_scheme(TimeScheme::Implicit(LinearSolver::Cholesky), 200);
    assert!(drift <= 1e-12, "{drift:e}");
}

#[test]
fn fluid_plus_outflow_is_conserved_by_implicit_cg_even_with_a_loose_tolerance() {
    // The flux update makes conservation independent of the solver's residual.
    let drift = drift_with_scheme(
        TimeScheme::Implicit(LinearSolver::ConjugateGradient {
            tolerance: 1e-3,
            max_iterations: 10_000,
        }),
        200,
    );
    assert!(drift <= 1e-12, "{drift:e}");
}

#[test]
fn fluid_plus_outflow_is_conserved_by_explicit_subcycling() {
    let drift = drift_with_scheme(TimeScheme::Explicit { safety: 1.0 }, 50);
    assert!(drift <= 1e-12, "{drift:e}");
}

fn arbitrary_network() -> impl Strategy<Value = (Network, Vec<f64>, f64)> {
    (2usize..25).prop_flat_map(|n| {
        let areas = prop::collection::vec(1e-9f64..1e-8, n);
        let points = prop::collection::vec((0.0f64..1e-3, 0.0f64..1e-3), n);
        let pairs = prop::collection::vec((0..n, 0..n), 0..3 * n);
        let drained = prop::collection::vec(prop::bool::weighted(0.2), n);
        let u0 = prop::collection::vec(-2e4f64..5e4, n);
        let dt_scale = 0.1f64..1e3;
        (areas, points, pairs, drained, u0, dt_scale).prop_map(
            |(areas, points, pairs, drained, u0, dt_scale)| {
                let centroids: Vec<DVec2> = points.iter().map(|&(x, y)| DVec2::new(x, y)).collect();
                let conduits: Vec<Conduit> = pairs
                    .into_iter()
                    .filter(|(a, b)| a != b)
                    .map(|(a, b)| Conduit {
                        pores: [a, b],
                        length: centroids[a].distance(centroids[b]).max(1e-6),
                    })
                    .collect();
                let drained: Vec<usize> = (0..areas.len()).filter(|&i| drained[i]).collect();
                let network = Network::new(areas, centroids, conduits)
                    .unwrap()
                    .with_drained(&drained)
                    .unwrap();
                (network, u0, dt_scale)
            },
        )
    })
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(64))]

    #[test]
    fn fluid_plus_outflow_is_invariant_on_random_networks_for_every_scheme(
        (network, u0, dt_scale) in arbitrary_network()
    ) {
        for scheme in [
            TimeScheme::Implicit(LinearSolver::Cholesky),
            TimeScheme::Implicit(LinearSolver::ConjugateGradient { tolerance: 1e-8, max_iterations: 100_000 }),
            TimeScheme::Explicit { safety: 1.0 },
        ] {
            let mut fluid = Fluid::new(network.clone(), FluidParams::default(), options(scheme)).unwrap();
            fluid.set_pressures(&u0).unwrap();
            let total0 = fluid.total_fluid();
            // Σw runs over undrained pores only: when every pore is drained it is exactly 0
            // and stays 0, so the drift is measured against the total pore volume instead.
            let scale = if total0 != 0.0 { total0.abs() } else { fluid.volumes().iter().sum() };
            let drift = |conserved: f64| (conserved - total0).abs() / scale;
            // Explicit sub-cycling adds about one rounding per sub-step (see the next test),
            // so its step is capped at 100 sub-steps (1,000 over the 10 steps) to stay
            // within the 1e-12 bound; the implicit step is not capped.
            let mut dt = dt_scale * 1e-10;
            if let TimeScheme::Explicit { .. } = scheme {
                dt = dt.min(1e2 * fluid.explicit_step_limit());
            }
            let areas0 = network.areas().to_vec();
            for s in 0..10 {
                let areas: Vec<f64> = areas0.iter().map(|a| a * (1.0 - 0.002 * s as f64)).collect();
                fluid.update_geometry(&areas, None).unwrap();
                fluid.step(dt).unwrap();
                let conserved = fluid.total_fluid() + fluid.boundary_outflow();
                prop_assert!(drift(conserved) <= 1e-12, "{:?}: drift {:e}", scheme, drift(conserved));
                prop_assert!(fluid.pressures().iter().all(|u| u.is_finite()));
            }
        }
    }
}

#[test]
fn explicit_drift_grows_no_faster_than_one_rounding_per_substep() {
    // Many sub-steps: the drift of Σw + outflow stays below a few ε per sub-step.
    let mut rng = Rng::new(29);
    let mut network = disordered_grid(8, 8, SPACING, AREA, &mut rng);
    network.drain_where(|i, _| i < 8);
    let n = network.n_pores();
    let mut fluid = Fluid::new(
        network,
        FluidParams::default(),
        options(TimeScheme::Explicit { safety: 1.0 }),
    )
    .unwrap();
    let u0: Vec<f64> = (0..n).map(|_| rng.range(0.0, 50e3)).collect();
    fluid.set_pressures(&u0).unwrap();
    let total0 = fluid.total_fluid();
    let mut substeps = 0;
    for _ in 0..5 {
        substeps += fluid
            .step(2e4 * fluid.explicit_step_limit())
            .unwrap()
            .substeps;
    }
    let drift = rel(fluid.total_fluid() + fluid.boundary_outflow(), total0);
    assert!(substeps >= 100_000);
    assert!(
        drift <= 4.0 * f64::EPSILON * substeps as f64,
        "{drift:e} after {substeps} sub-steps"
    );
}
