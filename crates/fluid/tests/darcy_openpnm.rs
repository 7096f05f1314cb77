//! Steady Darcy flow through the OpenPNM baseline network (bench/openpnm, 5,002 pores,
//! 7,501 throats; copied into tests/data/openpnm), reproducing OpenPNM's Q, K and κ, and
//! the network CSV format round trip.

mod common;

use common::rel;
use poredem_fluid::io::{NetworkFile, read_network_csv, write_network_csv};
use poredem_fluid::{ConduitLaw, ConduitSize, DarcyTest, pipe_conductance, slit_conductance};

const DATA: &str = concat!(env!("CARGO_MANIFEST_DIR"), "/tests/data/openpnm");

struct Summary {
    q: f64,
    k_hydraulic: f64,
    k_intrinsic: f64,
    width: f64,
    height: f64,
    thickness: f64,
    diameter: f64,
    viscosity: f64,
    dp: f64,
}

fn summary() -> Summary {
    let text = std::fs::read_to_string(format!("{DATA}/summary.json")).unwrap();
    let v: serde_json::Value = serde_json::from_str(&text).unwrap();
    let f = |key: &str| {
        v[key]
            .as_f64()
            .unwrap_or_else(|| panic!("summary.json: {key}"))
    };
    Summary {
        q: f("Q_top_m3_per_s"),
        k_hydraulic: f("hydraulic_conductivity_K_m_per_s"),
        k_intrinsic: f("intrinsic_permeability_k_m2"),
        width: f("width_m"),
        height: f("height_m"),
        thickness: f("thickness_m"),
        diameter: f("d_throat_m"),
        viscosity: f("mu_pa_s"),
        dp: f("dp_pa"),
    }
}

fn network() -> NetworkFile {
    read_network_csv(format!("{DATA}/pores.csv"), format!("{DATA}/throats.csv")).unwrap()
}

fn darcy_test(file: &NetworkFile, s: &Summary) -> DarcyTest {
    DarcyTest::new(
        file.top_pores(),
        file.bottom_pores(),
        s.dp,
        s.width,
        s.height,
        s.thickness,
        s.viscosity,
    )
}

#[test]
fn steady_flow_reproduces_openpnm_permeability_to_1e_6() {
    let s = summary();
    let file = network();
    assert_eq!((file.n_pores(), file.conduits.len()), (5002, 7501));
    assert_eq!(
        (file.top_pores().len(), file.bottom_pores().len()),
        (45, 43)
    );
    let law = ConduitLaw::pipe(s.diameter);
    let k = law
        .conductances(file.conduits.iter().map(|c| c.length), s.viscosity)
        .unwrap();
    // Our Hagen–Poiseuille conductances are OpenPNM's.
    let theirs = file.conductances.as_ref().unwrap();
    let worst_k = k
        .iter()
        .zip(theirs)
        .map(|(a, b)| rel(*a, *b))
        .fold(0.0, f64::max);
    assert!(worst_k < 1e-12, "conductance mismatch {worst_k:e}");

    let result = darcy_test(&file, &s)
        .run(file.n_pores(), &file.conduits, &k)
        .unwrap();
    eprintln!(
        "Q = {:e} (OpenPNM {:e}), K = {:e} (OpenPNM {:e}), kappa = {:e} (OpenPNM {:e})",
        result.inflow,
        s.q,
        result.hydraulic_conductivity,
        s.k_hydraulic,
        result.intrinsic_permeability,
        s.k_intrinsic
    );
    assert!(rel(result.inflow, s.q) < 1e-6);
    assert!(rel(result.hydraulic_conductivity, s.k_hydraulic) < 1e-6);
    assert!(rel(result.intrinsic_permeability, s.k_intrinsic) < 1e-6);
    // Steady state: what enters at the top leaves at the bottom, and every interior pore
    // balances.
    assert!(rel(result.outflow, result.inflow) < 1e-10);
    let net = result.flow.net_outflow(&file.conduits);
    let is_fixed = |i: usize| file.is_top[i] || file.is_bottom[i];
    let worst_balance = (0..file.n_pores())
        .filter(|&i| !is_fixed(i))
        .map(|i| net[i].abs())
        .fold(0.0, f64::max);
    assert!(
        worst_balance < 1e-10 * result.inflow,
        "imbalance {worst_balance:e}"
    );
    // Pore pressures agree with OpenPNM's solution.
    let theirs = file.pressures.as_ref().unwrap();
    let worst_p = result
        .flow
        .pressures
        .iter()
        .zip(theirs)
        .map(|(a, b)| (a - b).abs())
        .fold(0.0, f64::max);
    eprintln!(
        "max |p - p_openpnm| = {worst_p:e} Pa; max interior imbalance {:e} of Q",
        worst_balance / result.inflow
    );
    assert!(
        worst_p < 1e-6 * s.dp,
        "max |p - p_openpnm| = {worst_p:e} Pa"
    );
}

#[test]
fn permeability_scales_as_d_to_the_fourth_on_a_fixed_network() {
    let s = summary();
    let file = network();
    let test = darcy_test(&file, &s);
    let mut solver = test.solver(file.n_pores(), file.conduits.clone()).unwrap();
    let lengths = || file.conduits.iter().map(|c| c.length);
    let base = ConduitLaw::pipe(s.diameter)
        .conductances(lengths(), s.viscosity)
        .unwrap();
    let k0 = test
        .run_with(&mut solver, &base)
        .unwrap()
        .hydraulic_conductivity;
    for factor in [0.2, 0.5, 2.0, 4.0] {
        let law = ConduitLaw::pipe(factor * s.diameter);
        let k = law.conductances(lengths(), s.viscosity).unwrap();
        let kh = test
            .run_with(&mut solver, &k)
            .unwrap()
            .hydraulic_conductivity;
        let expected = factor.powi(4);
        assert!(
            rel(kh / k0, expected) < 1e-9,
            "factor {factor}: {} vs {expected}",
            kh / k0
        );
    }
    // A per-conduit distribution with every diameter doubled is the same as a uniform 2d.
    let doubled = ConduitLaw::Pipe {
        diameter: ConduitSize::PerConduit(vec![2.0 * s.diameter; file.conduits.len()]),
    };
    let k = doubled.conductances(lengths(), s.viscosity).unwrap();
    let kh = test
        .run_with(&mut solver, &k)
        .unwrap()
        .hydraulic_conductivity;
    assert!(rel(kh / k0, 16.0) < 1e-9);
}

#[test]
fn conduit_laws_scale_as_d4_for_pipes_and_h3_for_slits() {
    let (mu, l) = (1e-3, 3e-4);
    for d in [1e-6, 8e-5, 3e-3] {
        assert!(
            rel(
                pipe_conductance(2.0 * d, mu, l) / pipe_conductance(d, mu, l),
                16.0
            ) < 1e-9
        );
        assert!(
            rel(
                slit_conductance(4e-4, 2.0 * d, mu, l) / slit_conductance(4e-4, d, mu, l),
                8.0
            ) < 1e-9
        );
    }
    // Closed forms: k = π d⁴/(128 μ L) and k = w h³/(12 μ L).
    let k = pipe_conductance(8e-5, 1e-3, 1e-3);
    assert!(rel(k, std::f64::consts::PI * 4.096e-17 / 1.28e-4) < 1e-12);
    let k = slit_conductance(4.4e-4, 1e-5, 1e-3, 1e-4);
    assert!(rel(k, 4.4e-4 * 1e-15 / 1.2e-6) < 1e-12);
    // Both are inverse in length and viscosity.
    let law = ConduitLaw::slit(1e-5, 4.4e-4);
    let k = law.conductances([1e-4, 2e-4].into_iter(), 1e-3).unwrap();
    assert!(rel(k[0] / k[1], 2.0) < 1e-14);
}

#[test]
fn network_csv_round_trip_is_exact() {
    let file = network();
    let dir = std::env::temp_dir().join(format!("poredem-fluid-csv-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let (p, t) = (dir.join("pores.csv"), dir.join("throats.csv"));
    write_network_csv(&file, &p, &t).unwrap();
    let back = read_network_csv(&p, &t).unwrap();
    assert_eq!(back, file, "every value reads back bit for bit");
    // No temporary files are left behind.
    let names: Vec<_> = std::fs::read_dir(&dir)
        .unwrap()
        .map(|e| e.unwrap().file_name())
        .collect();
    assert_eq!(names.len(), 2, "{names:?}");
    std::fs::remove_dir_all(&dir).unwrap();
}
