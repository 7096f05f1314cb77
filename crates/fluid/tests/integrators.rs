//! Time integrators against the exact solution of the linear pore-pressure ODE, and the
//! squeezed-pore rate du/dt = −(B_f/V) dV/dt (SPEC §5).

mod common;

use common::{Rng, disordered_grid, rel};
use faer::{Mat, Side};
use glam::DVec2;
use poredem_fluid::{
    Fluid, FluidParams, LinearSolver, MIN_COMPLIANT_AREA_RATIO, Network, SolverOptions, TimeScheme,
};

const SPACING: f64 = 1e-4;
const AREA: f64 = 5e-9;

fn fluid_with(network: &Network, scheme: TimeScheme, u0: &[f64]) -> Fluid {
    let options = SolverOptions {
        scheme,
        ..SolverOptions::default()
    };
    let mut fluid = Fluid::new(network.clone(), FluidParams::default(), options).unwrap();
    fluid.set_pressures(u0).unwrap();
    fluid
}

/// Exact u(T) of C du/dt = −L u on the undrained pores (drained at u = 0), with
/// C = diag(V/B_f): u(T) = C^{-1/2} Q exp(−ΛT) Qᵀ C^{1/2} u0 for C^{-1/2} L C^{-1/2} = QΛQᵀ.
/// Returns u(T) per pore and the smallest eigenvalue (1/s).
fn exact_solution(fluid: &Fluid, u0: &[f64], time: f64) -> (Vec<f64>, f64) {
    let network = fluid.network();
    let bf = fluid.params().bulk_modulus;
    let free: Vec<usize> = (0..network.n_pores())
        .filter(|&i| !network.drained()[i])
        .collect();
    let mut row = vec![usize::MAX; network.n_pores()];
    for (r, &p) in free.iter().enumerate() {
        row[p] = r;
    }
    let n = free.len();
    let mut l = Mat::<f64>::zeros(n, n);
    for (c, &k) in network.conduits().iter().zip(fluid.conductances()) {
        let (a, b) = (row[c.pores[0]], row[c.pores[1]]);
        if a != usize::MAX {
            l[(a, a)] += k;
        }
        if b != usize::MAX {
            l[(b, b)] += k;
        }
        if a != usize::MAX && b != usize::MAX {
            l[(a, b)] -= k;
            l[(b, a)] -= k;
        }
    }
    let sqrt_c: Vec<f64> = free
        .iter()
        .map(|&p| (fluid.volumes()[p] / bf).sqrt())
        .collect();
    let s = Mat::<f64>::from_fn(n, n, |i, j| l[(i, j)] / (sqrt_c[i] * sqrt_c[j]));
    let eig = s.self_adjoint_eigen(Side::Lower).unwrap();
    let (q, lambda) = (eig.U(), eig.S().column_vector());
    let y0: Vec<f64> = (0..n).map(|i| sqrt_c[i] * u0[free[i]]).collect();
    let mut u = vec![0.0; network.n_pores()];
    for m in 0..n {
        let coeff: f64 = (0..n).map(|i| q[(i, m)] * y0[i]).sum::<f64>() * (-lambda[m] * time).exp();
        for i in 0..n {
            u[free[i]] += q[(i, m)] * coeff / sqrt_c[i];
        }
    }
    (u, lambda[0])
}

fn max_abs_diff(a: &[f64], b: &[f64]) -> f64 {
    a.iter()
        .zip(b)
        .map(|(x, y)| (x - y).abs())
        .fold(0.0, f64::max)
}

fn run(fluid: &mut Fluid, time: f64, steps: usize) -> Vec<f64> {
    for _ in 0..steps {
        fluid.step(time / steps as f64).unwrap();
    }
    fluid.pressures()
}

struct Case {
    network: Network,
    u0: Vec<f64>,
    time: f64,
    exact: Vec<f64>,
}

fn case() -> Case {
    let mut rng = Rng::new(3);
    let network = disordered_grid(8, 8, SPACING, AREA, &mut rng)
        .with_drained(&[0])
        .unwrap();
    let u0: Vec<f64> = (0..network.n_pores())
        .map(|_| rng.range(0.0, 50e3))
        .collect();
    let probe = fluid_with(&network, TimeScheme::default(), &u0);
    let (_, slowest) = exact_solution(&probe, &u0, 0.0);
    // One slowest-mode time constant: the solution is far from both u0 and equilibrium.
    let time = 1.0 / slowest;
    let (exact, _) = exact_solution(&probe, &u0, time);
    Case {
        network,
        u0,
        time,
        exact,
    }
}

#[test]
fn implicit_euler_is_first_order_in_dt_against_the_exact_solution() {
    let c = case();
    let errors: Vec<f64> = [16, 32, 64, 128, 256]
        .iter()
        .map(|&steps| {
            let mut f = fluid_with(&c.network, TimeScheme::default(), &c.u0);
            max_abs_diff(&run(&mut f, c.time, steps), &c.exact) / 50e3
        })
        .collect();
    eprintln!("implicit errors (16..256 steps): {errors:?}");
    for pair in errors.windows(2) {
        let order = (pair[0] / pair[1]).log2();
        assert!(
            (0.9..1.1).contains(&order),
            "observed order {order} from errors {errors:?}"
        );
    }
    assert!(errors[4] < 1e-2, "{errors:?}");
}

#[test]
fn explicit_subcycling_converges_to_the_exact_solution_at_first_order() {
    let c = case();
    // The explicit error is set by its sub-step h = safety·h_max, so halve `safety`.
    let errors: Vec<f64> = [1.0, 0.5, 0.25]
        .iter()
        .map(|&safety| {
            let mut f = fluid_with(&c.network, TimeScheme::Explicit { safety }, &c.u0);
            max_abs_diff(&run(&mut f, c.time, 4), &c.exact) / 50e3
        })
        .collect();
    for pair in errors.windows(2) {
        let order = (pair[0] / pair[1]).log2();
        assert!(
            (0.9..1.1).contains(&order),
            "order {order}, errors {errors:?}"
        );
    }
}

#[test]
fn implicit_and_explicit_agree_as_dt_shrinks() {
    let c = case();
    let mut explicit = fluid_with(&c.network, TimeScheme::Explicit { safety: 0.05 }, &c.u0);
    let reference = run(&mut explicit, c.time, 4);
    let gaps: Vec<f64> = [32, 64, 128, 256]
        .iter()
        .map(|&steps| {
            let mut f = fluid_with(&c.network, TimeScheme::default(), &c.u0);
            max_abs_diff(&run(&mut f, c.time, steps), &reference) / 50e3
        })
        .collect();
    // The gap halves with Δt (down to the explicit reference's own small error).
    for pair in gaps.windows(2) {
        let ratio = pair[0] / pair[1];
        assert!((1.7..2.3).contains(&ratio), "gaps {gaps:?}");
    }
}

#[test]
fn conjugate_gradients_and_cholesky_give_the_same_step() {
    let c = case();
    let mut direct = fluid_with(&c.network, TimeScheme::default(), &c.u0);
    let mut iterative = fluid_with(
        &c.network,
        TimeScheme::Implicit(LinearSolver::ConjugateGradient {
            tolerance: 1e-13,
            max_iterations: 10_000,
        }),
        &c.u0,
    );
    for _ in 0..20 {
        direct.step(c.time / 20.0).unwrap();
        let report = iterative.step(c.time / 20.0).unwrap();
        assert!(report.cg_iterations > 0);
    }
    let gap = max_abs_diff(&direct.pressures(), &iterative.pressures());
    assert!(gap < 1e-6 * 50e3, "gap {gap} Pa");
}

/// Sealed pore squeezed at a constant rate: w is constant, so u = B_f (w/V − 1) exactly and
/// du/dt = −(B_f w/V²) dV/dt, which is −(B_f/V) dV/dt at u = 0.
#[test]
fn a_sealed_squeezed_pore_follows_du_dt_equal_minus_bf_over_v_dv_dt() {
    let params = FluidParams::default();
    let (bf, t) = (params.bulk_modulus, params.thickness);
    let a0 = 1e-8;
    let network = Network::new(vec![a0], vec![DVec2::ZERO], vec![]).unwrap();
    let mut fluid = Fluid::new(network, params, SolverOptions::default()).unwrap();
    let rate = -1e-3 * a0; // dA/dt, m²/s: 1e-3 volumetric strain per second
    let dt = 1e-3;
    let w = fluid.fluid_content()[0];
    for n in 1..=100 {
        let area = a0 + rate * dt * n as f64;
        let u_before = fluid.pressure(0).unwrap();
        fluid.update_geometry(&[area], None).unwrap();
        fluid.step(dt).unwrap();
        let v = area * t;
        let exact = bf * (w / v - 1.0);
        // u is stored as w − V, so its absolute precision is a few B_f·ε ≈ 1e-6 Pa.
        assert!(
            (fluid.pressure(0).unwrap() - exact).abs() < 1e-5,
            "step {n}"
        );
        // Rate over the step against the midpoint value of −(B_f w/V²) dV/dt.
        let v_mid = (area - 0.5 * rate * dt) * t;
        let predicted = -bf * w / (v_mid * v_mid) * rate * t;
        let measured = (fluid.pressure(0).unwrap() - u_before) / dt;
        assert!(
            rel(measured, predicted) < 1e-6,
            "step {n}: {measured} vs {predicted}"
        );
    }
    // At u ≪ B_f this is the SPEC's du/dt = −(B_f/V) dV/dt.
    let v0 = a0 * t;
    let first_rate = -bf / v0 * rate * t;
    assert!(rel(fluid.pressure(0).unwrap() / (100.0 * dt), first_rate) < 1e-3);
}

/// A sealed sliver pore (a particle closing a ring corner) collapsing far below the
/// resolved area: its pressure is bounded by the compliant-volume floor, its fluid content
/// is untouched (Σ w exact), and above the floor the law is bit for bit B_f (w − V)/V.
#[test]
fn a_sealed_sliver_pore_collapsing_below_the_floor_keeps_a_bounded_pressure_and_its_fluid() {
    let params = FluidParams::default();
    let (bf, t) = (params.bulk_modulus, params.thickness);
    let floor = MIN_COMPLIANT_AREA_RATIO * t * t;
    // Formed at 50 kPa with half the floor's area, then closed in two steps to the
    // 4.5e-22 m² of the corner pore that once gave u = 1.5e11 Pa (at B_f = 2.5 MPa).
    let a0 = 0.5 * floor;
    let network = Network::new(vec![a0], vec![DVec2::ZERO], vec![]).unwrap();
    let mut fluid = Fluid::new(network, params, SolverOptions::default()).unwrap();
    fluid.set_pressures(&[50e3]).unwrap();
    assert!(rel(fluid.pressure(0).unwrap(), 50e3) < 1e-9);
    let w = fluid.fluid_content()[0];
    for area in [0.2 * floor, 4.5e-22] {
        fluid.update_geometry(&[area], None).unwrap();
        fluid.step(1e-7).unwrap();
        assert_eq!(
            fluid.fluid_content()[0].to_bits(),
            w.to_bits(),
            "w is conserved"
        );
        let v = area * t;
        let expected = bf * (w - v) / (floor * t);
        let u = fluid.pressure(0).unwrap();
        assert!(
            rel(u, expected) < 1e-12,
            "area {area:e}: u = {u} vs {expected}"
        );
    }
    // Closed, the pore's excess is bounded by its fluid over the floor's compliance,
    // B_f·a0/floor + 50 kPa; the plain law would give B_f·w/V, 5e8 times more.
    let u = fluid.pressure(0).unwrap();
    let bound = bf * a0 / floor + 50e3;
    assert!(u <= bound * (1.0 + 1e-12), "u = {u}, bound {bound}");
    let plain = bf * (w - 4.5e-22 * t) / (4.5e-22 * t);
    assert!(plain > 1e8 * u, "plain law {plain} against {u}");
    // Back above the floor the law is the plain one, bit for bit.
    let a0 = 2.0 * floor;
    fluid.update_geometry(&[a0], None).unwrap();
    let v = a0 * t;
    assert_eq!(
        fluid.pressure(0).unwrap().to_bits(),
        (bf * (w - v) / v).to_bits()
    );
}

/// A squeezed pore inside a connected network: as Δt → 0 the first-step rate tends to the
/// sealed-pore rate −(B_f/V) dV/dt (flow only starts once pressures differ), with an O(Δt)
/// error.
#[test]
fn a_squeezed_pore_in_a_network_starts_at_the_undrained_rate() {
    let mut rng = Rng::new(5);
    let network = disordered_grid(6, 6, SPACING, AREA, &mut rng);
    let params = FluidParams::default();
    let (bf, t) = (params.bulk_modulus, params.thickness);
    let target = 14;
    let areas0 = network.areas().to_vec();
    let tau = areas0[target] * t / (bf * 1e-11);
    let rate = -1e-3 * areas0[target] / tau; // dA/dt
    let predicted = -bf / (areas0[target] * t) * rate * t;
    let errors: Vec<f64> = [0.01, 0.005, 0.0025, 0.00125]
        .iter()
        .map(|&fraction| {
            let dt = fraction * tau;
            let mut fluid =
                Fluid::new(network.clone(), params.clone(), SolverOptions::default()).unwrap();
            let mut areas = areas0.clone();
            areas[target] += rate * dt;
            fluid.update_geometry(&areas, None).unwrap();
            fluid.step(dt).unwrap();
            rel(fluid.pressure(target).unwrap() / dt, predicted)
        })
        .collect();
    for pair in errors.windows(2) {
        let ratio = pair[0] / pair[1];
        assert!((1.8..2.2).contains(&ratio), "errors {errors:?}");
    }
    assert!(errors[3] < 0.01, "{errors:?}");
}
