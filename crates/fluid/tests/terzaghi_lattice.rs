//! One-dimensional consolidation on a synthetic lattice against the Terzaghi series
//! (thesis 3.8.1, SPEC §5 and §8: within 3 % of u0 at T_v = 0.05, 0.1, 0.2, 0.5, 0.8).
//!
//! The lattice: a regular square grid of pores, spacing a, every pore of area A
//! (V = A·t), every conduit of length a and conductance k. Rows 0 and N are drained.
//!
//! c_v of the lattice: a horizontally uniform state u(z) obeys, at every undrained pore,
//! (V/B_f) du_r/dt = k (u_{r+1} − 2u_r + u_{r−1}) (horizontal conduits carry no flow),
//! the central difference of (V/B_f) ∂u/∂t = k a² ∂²u/∂z². Hence
//! c_v = k a² B_f / V. Equivalently, Darcy through the lattice gives κ = μ k / t
//! (per column Q = k a ∂u/∂z through area a·t) and the porosity is n = A/a², so SPEC's
//! c_v = κ B_f/(μ n) = k a² B_f/(A t) — the test checks both routes agree.
//! The drainage path is H_d = N a / 2 and z is measured from row 0.

use poredem_fluid::terzaghi::{consolidation_coefficient, terzaghi_excess_pressure};
use poredem_fluid::{DarcyTest, Fluid, FluidParams, Network, SolverOptions};

mod common;
use common::{grid_index, regular_grid, rel};

#[test]
fn lattice_consolidation_matches_terzaghi_within_three_percent_of_u0() {
    let (nx, rows) = (6, 41); // rows 0 and 40 drained: N = 40 cells between drained rows
    let a = 1e-4;
    let area = 0.4 * a * a;
    let u0 = 50e3;
    let params = FluidParams::default();
    let mut network = regular_grid(nx, rows, a, area);
    network.drain_where(|_, c| c.y < 0.5 * a || c.y > (rows as f64 - 1.5) * a);
    let mut fluid = Fluid::new(network.clone(), params.clone(), SolverOptions::default()).unwrap();
    let k = fluid.conductances()[0];
    assert!(fluid.conductances().iter().all(|&ki| rel(ki, k) < 1e-14));
    let (bf, mu, t) = (params.bulk_modulus, params.viscosity, params.thickness);

    // c_v two ways: from the lattice equation, and from Darcy's κ with n = A/a².
    let cv_lattice = k * a * a * bf / (area * t);
    let undrained = Network::from_centroids(
        network.areas().to_vec(),
        network.centroids().to_vec(),
        &common::grid_pairs(nx, rows),
    )
    .unwrap();
    let top: Vec<usize> = (0..nx).map(|c| grid_index(nx, c, rows - 1)).collect();
    let bottom: Vec<usize> = (0..nx).map(|c| grid_index(nx, c, 0)).collect();
    let height = (rows - 1) as f64 * a;
    let darcy = DarcyTest::new(top, bottom, 1e3, nx as f64 * a, height, t, mu)
        .run_on_network(&undrained, &params.conduit_law)
        .unwrap();
    let cv_darcy =
        consolidation_coefficient(darcy.intrinsic_permeability, bf, mu, area / (a * a)).unwrap();
    assert!(
        rel(cv_darcy, cv_lattice) < 1e-12,
        "{cv_darcy} vs {cv_lattice}"
    );

    fluid.set_uniform_pressure(u0).unwrap();
    let hd = 0.5 * (rows - 1) as f64 * a;
    let time_of = |tv: f64| tv * hd * hd / cv_lattice;
    let dt = time_of(2e-4);
    let mut checkpoints = [0.05, 0.1, 0.2, 0.5, 0.8].into_iter().peekable();
    let mut step = 0usize;
    while let Some(&tv) = checkpoints.peek() {
        step += 1;
        fluid.step(dt).unwrap();
        if (step as f64 * dt - time_of(tv)).abs() > 0.5 * dt {
            continue;
        }
        checkpoints.next();
        let u = fluid.pressures();
        let mut worst: f64 = 0.0;
        for r in 0..rows {
            let z = r as f64 * a;
            let exact = terzaghi_excess_pressure(u0, z, hd, tv).unwrap();
            for c in 0..nx {
                worst = worst.max((u[grid_index(nx, c, r)] - exact).abs());
            }
        }
        eprintln!("T_v = {tv}: max |u - u_terzaghi| / u0 = {:.2e}", worst / u0);
        assert!(worst < 0.03 * u0, "T_v = {tv}: error {} of u0", worst / u0);
    }
}
