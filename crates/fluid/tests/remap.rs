//! Topology changes: a new network and new fluid contents from the pore-group transfer,
//! with the symbolic factorisation reused exactly when the sparsity pattern is unchanged.

mod common;

use common::{Rng, disordered_grid, rel};
use poredem_fluid::{
    Conduit, Fluid, FluidParams, LinearSolver, Network, PatternChange, SolverOptions, TimeScheme,
};

/// A fresh numeric factorisation every step: the symbolic reuse these tests check then
/// gives the fresh result to the last bit (the default stale-factor solver agrees with it
/// to the resolution of the stored state, `tests/stale_factor.rs`).
fn direct() -> SolverOptions {
    SolverOptions {
        scheme: TimeScheme::Implicit(LinearSolver::Cholesky),
        ..SolverOptions::default()
    }
}

fn setup() -> (Fluid, Network) {
    let mut rng = Rng::new(21);
    let mut network = disordered_grid(10, 10, 1e-4, 5e-9, &mut rng);
    network.drain_where(|i, _| i < 10);
    let mut fluid = Fluid::new(network.clone(), FluidParams::default(), direct()).unwrap();
    let u0: Vec<f64> = (0..100).map(|_| rng.range(0.0, 5e4)).collect();
    fluid.set_pressures(&u0).unwrap();
    (fluid, network)
}

#[test]
fn an_unchanged_pattern_keeps_the_symbolic_factorisation_and_gives_the_fresh_result() {
    let (mut fluid, network) = setup();
    let dt = 1e-9;
    fluid.step(dt).unwrap();
    assert_eq!(fluid.symbolic_factorisations(), 1);
    // Same topology, new areas and lengths (particles moved), w from the transfer.
    let areas: Vec<f64> = network.areas().iter().map(|a| a * 0.99).collect();
    let lengths: Vec<f64> = network.conduits().iter().map(|c| c.length * 1.01).collect();
    let mut moved = network.clone();
    moved.set_areas(&areas).unwrap();
    moved.set_lengths(&lengths).unwrap();
    let w = fluid.fluid_content().to_vec();
    let change = fluid
        .replace_network(moved.clone(), w.clone(), None)
        .unwrap();
    assert_eq!(change, PatternChange::Unchanged);
    fluid.step(dt).unwrap();
    fluid.step(dt).unwrap();
    assert_eq!(
        fluid.symbolic_factorisations(),
        1,
        "symbolic analysis was redone"
    );

    let mut fresh = Fluid::new(moved, FluidParams::default(), direct()).unwrap();
    fresh.set_fluid_content(&w).unwrap();
    fresh.step(dt).unwrap();
    fresh.step(dt).unwrap();
    let gap = fluid
        .pressures()
        .iter()
        .zip(fresh.pressures())
        .map(|(a, b)| (a - b).abs())
        .fold(0.0, f64::max);
    assert!(
        gap <= 1e-9,
        "reused factorisation differs from a fresh one by {gap} Pa"
    );
}

#[test]
fn the_per_step_geometry_update_keeps_the_pattern_and_recomputes_conductances() {
    let (mut fluid, network) = setup();
    let k0 = fluid.conductances().to_vec();
    let lengths: Vec<f64> = network.conduits().iter().map(|c| 2.0 * c.length).collect();
    fluid
        .update_geometry(network.areas(), Some(&lengths))
        .unwrap();
    for (k, k0) in fluid.conductances().iter().zip(&k0) {
        assert!(rel(*k, 0.5 * k0) < 1e-14, "k ∝ 1/L");
    }
    for _ in 0..5 {
        fluid.step(1e-9).unwrap();
    }
    assert_eq!(fluid.symbolic_factorisations(), 1);
}

/// Merges pores 55 and 56 (a broken contact): the new pore takes both areas and both fluid
/// contents (as the pores crate's group transfer does), conduits are renumbered and the one
/// between them disappears.
fn merged(network: &Network, w: &[f64]) -> (Network, Vec<f64>) {
    let (keep, gone) = (55, 56);
    let new_index = |p: usize| match p {
        p if p == gone => keep,
        p if p > gone => p - 1,
        p => p,
    };
    let n = network.n_pores() - 1;
    let mut areas = Vec::with_capacity(n);
    let mut centroids = Vec::with_capacity(n);
    let mut contents = Vec::with_capacity(n);
    for p in (0..network.n_pores()).filter(|&p| p != gone) {
        let (a, mut c, mut wp) = (network.areas()[p], network.centroids()[p], w[p]);
        let mut a_total = a;
        if p == keep {
            a_total += network.areas()[gone];
            c = (c * a + network.centroids()[gone] * network.areas()[gone]) / a_total;
            wp += w[gone];
        }
        areas.push(a_total);
        centroids.push(c);
        contents.push(wp);
    }
    let conduits: Vec<Conduit> = network
        .conduits()
        .iter()
        .map(|c| [new_index(c.pores[0]), new_index(c.pores[1])])
        .filter(|[a, b]| a != b)
        .map(|pores| Conduit {
            pores,
            length: centroids[pores[0]].distance(centroids[pores[1]]),
        })
        .collect();
    let drained: Vec<usize> = (0..n).filter(|&p| p < 10).collect();
    let network = Network::new(areas, centroids, conduits)
        .unwrap()
        .with_drained(&drained)
        .unwrap();
    (network, contents)
}

#[test]
fn a_changed_pattern_is_rebuilt_and_the_transferred_fluid_is_conserved() {
    let (mut fluid, network) = setup();
    fluid.step(1e-9).unwrap();
    let before = fluid.total_fluid() + fluid.boundary_outflow();
    let (new_network, w) = merged(&network, fluid.fluid_content());
    let change = fluid.replace_network(new_network, w, None).unwrap();
    assert_eq!(change, PatternChange::Rebuilt);
    assert_eq!(fluid.network().n_pores(), 99);
    let after_remap = fluid.total_fluid() + fluid.boundary_outflow();
    assert!(rel(after_remap, before) < 1e-14);
    for _ in 0..10 {
        fluid.step(1e-9).unwrap();
        let now = fluid.total_fluid() + fluid.boundary_outflow();
        assert!(rel(now, before) < 1e-12);
    }
    assert_eq!(fluid.symbolic_factorisations(), 2);
    assert!(fluid.pressures().iter().all(|u| u.is_finite()));
}

#[test]
fn replace_network_rejects_mismatched_contents_and_leaves_the_state_unchanged() {
    let (mut fluid, network) = setup();
    let before = fluid.pressures();
    let err = fluid
        .replace_network(network.clone(), vec![1e-12; 3], None)
        .unwrap_err();
    assert!(matches!(
        err,
        poredem_fluid::FluidError::LengthMismatch {
            expected: 100,
            got: 3,
            ..
        }
    ));
    let mut w = fluid.fluid_content().to_vec();
    w[7] = f64::NAN;
    assert!(fluid.replace_network(network, w, None).is_err());
    assert_eq!(fluid.pressures(), before);
}

#[test]
fn fluid_crossing_into_or_out_of_the_drained_pores_is_counted_as_outflow() {
    // The same topology with the drained set moved: pore 10 now touches the drained
    // boundary, pore 0 no longer does. Σw over undrained pores changes by what pore 10
    // held minus what pore 0 holds; the outflow must absorb exactly that.
    let (mut fluid, network) = setup();
    fluid.step(1e-9).unwrap();
    let before = fluid.total_fluid() + fluid.boundary_outflow();
    let w = fluid.fluid_content().to_vec();
    let drained: Vec<usize> = (1..11).collect();
    let moved = network.clone().with_drained(&drained).unwrap();
    fluid.replace_network(moved, w.clone(), None).unwrap();
    let after = fluid.total_fluid() + fluid.boundary_outflow();
    assert!(rel(after, before) < 1e-14, "{after} against {before}");
    // Pore 0 was drained (w = V) and is now undrained at zero excess pressure.
    assert!(
        fluid.pressures()[0].abs() < 1e-3,
        "{}",
        fluid.pressures()[0]
    );
    for _ in 0..5 {
        fluid.step(1e-9).unwrap();
        let now = fluid.total_fluid() + fluid.boundary_outflow();
        assert!(rel(now, before) < 1e-12);
    }
}
