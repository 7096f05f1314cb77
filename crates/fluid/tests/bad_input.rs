//! Bad input gives a typed error naming the field, the index and the value, never a panic
//! or a NaN pressure.

use glam::DVec2;
use poredem_fluid::io::read_network_csv;
use poredem_fluid::{
    Conduit, ConduitLaw, ConduitSize, DarcyTest, Fluid, FluidError, FluidParams, LinearSolver,
    Network, SolverOptions, SteadySolver, TimeScheme,
};

fn line(n: usize) -> Network {
    let centroids = (0..n).map(|i| DVec2::new(i as f64 * 1e-4, 0.0)).collect();
    let pairs: Vec<[usize; 2]> = (1..n).map(|i| [i - 1, i]).collect();
    Network::from_centroids(vec![1e-8; n], centroids, &pairs).unwrap()
}

fn params_with(f: impl FnOnce(&mut FluidParams)) -> FluidParams {
    let mut p = FluidParams::default();
    f(&mut p);
    p
}

#[test]
fn non_positive_physical_parameters_are_rejected_by_name() {
    let cases: [(FluidParams, &str); 6] = [
        (params_with(|p| p.viscosity = 0.0), "viscosity"),
        (params_with(|p| p.viscosity = -1e-3), "viscosity"),
        (params_with(|p| p.viscosity = f64::NAN), "viscosity"),
        (params_with(|p| p.bulk_modulus = -2.2e9), "bulk_modulus"),
        (params_with(|p| p.thickness = 0.0), "thickness"),
        (
            params_with(|p| p.conduit_law = ConduitLaw::pipe(0.0)),
            "diameter",
        ),
    ];
    for (params, field) in cases {
        match Fluid::new(line(3), params, SolverOptions::default()) {
            Err(FluidError::InvalidParameter { name, allowed, .. }) => {
                assert_eq!(name, field);
                assert_eq!(allowed, "finite and > 0");
            }
            Err(e) => panic!("{field}: wrong error {e}"),
            Ok(_) => panic!("{field}: accepted"),
        }
    }
    let err = Fluid::new(
        line(3),
        params_with(|p| p.conduit_law = ConduitLaw::pipe(-8e-5)),
        SolverOptions::default(),
    )
    .err()
    .unwrap();
    assert_eq!(
        err.to_string(),
        "diameter must be finite and > 0; got -0.00008"
    );
}

#[test]
fn a_bad_per_conduit_diameter_names_its_conduit() {
    let law = ConduitLaw::Pipe {
        diameter: ConduitSize::PerConduit(vec![8e-5, -1.0, 8e-5]),
    };
    let err = Fluid::new(
        line(4),
        params_with(|p| p.conduit_law = law),
        SolverOptions::default(),
    )
    .err()
    .unwrap();
    assert_eq!(
        err,
        FluidError::InvalidConduitSize {
            conduit: 1,
            name: "diameter",
            value: -1.0
        }
    );
    let short = ConduitLaw::Pipe {
        diameter: ConduitSize::PerConduit(vec![8e-5]),
    };
    assert!(matches!(
        Fluid::new(
            line(4),
            params_with(|p| p.conduit_law = short),
            SolverOptions::default()
        ),
        Err(FluidError::LengthMismatch {
            expected: 3,
            got: 1,
            ..
        })
    ));
}

#[test]
fn a_pore_with_non_positive_area_is_rejected_with_its_index() {
    for bad in [0.0, -1e-9, f64::NAN] {
        let err = Network::new(
            vec![1e-8, bad, 1e-8],
            vec![DVec2::ZERO, DVec2::X, DVec2::Y],
            vec![],
        )
        .unwrap_err();
        assert!(
            matches!(err, FluidError::InvalidPoreArea { pore: 1, .. }),
            "{err}"
        );
    }
    let mut network = line(3);
    assert!(matches!(
        network.set_areas(&[1e-8, 1e-8, -2.0]),
        Err(FluidError::InvalidPoreArea {
            pore: 2,
            value: -2.0
        })
    ));
}

#[test]
fn malformed_conduits_are_rejected() {
    let c = vec![DVec2::ZERO, DVec2::X];
    let conduit = |a, b, length| Conduit {
        pores: [a, b],
        length,
    };
    assert!(matches!(
        Network::new(vec![1.0; 2], c.clone(), vec![conduit(0, 2, 1.0)]),
        Err(FluidError::ConduitPoreOutOfRange {
            conduit: 0,
            pore: 2,
            n_pores: 2
        })
    ));
    assert!(matches!(
        Network::new(vec![1.0; 2], c.clone(), vec![conduit(1, 1, 1.0)]),
        Err(FluidError::SelfConduit {
            conduit: 0,
            pore: 1
        })
    ));
    assert!(matches!(
        Network::new(vec![1.0; 2], c.clone(), vec![conduit(0, 1, 0.0)]),
        Err(FluidError::InvalidConduitLength { conduit: 0, .. })
    ));
    // Coincident centroids give a zero length.
    assert!(matches!(
        Network::from_centroids(vec![1.0; 2], vec![DVec2::ZERO; 2], &[[0, 1]]),
        Err(FluidError::InvalidConduitLength { conduit: 0, .. })
    ));
    assert!(matches!(
        Network::new(vec![1.0; 2], vec![DVec2::ZERO, DVec2::NAN], vec![]),
        Err(FluidError::InvalidCentroid { pore: 1, .. })
    ));
}

#[test]
fn a_steady_solve_on_a_cluster_without_a_fixed_pore_is_a_typed_error_not_nan() {
    // Pores 0-1-2 connected to the fixed pore 0; pores 3-4 form an isolated cluster.
    let conduits = vec![
        Conduit {
            pores: [0, 1],
            length: 1e-4,
        },
        Conduit {
            pores: [1, 2],
            length: 1e-4,
        },
        Conduit {
            pores: [3, 4],
            length: 1e-4,
        },
    ];
    let err = SteadySolver::new(5, conduits.clone(), &[(0, 1e3), (2, 0.0)])
        .err()
        .unwrap();
    assert_eq!(
        err,
        FluidError::NoFixedPressurePath {
            pore: 3,
            cluster_size: 2
        }
    );
    // An isolated pore with no conduit at all.
    let err = SteadySolver::new(6, conduits, &[(0, 1e3), (3, 0.0)])
        .err()
        .unwrap();
    assert_eq!(
        err,
        FluidError::NoFixedPressurePath {
            pore: 5,
            cluster_size: 1
        }
    );
}

#[test]
fn an_undrained_isolated_cluster_stays_finite_and_equalizes_within_itself() {
    // Documented treatment: the implicit matrix diag(V/B_f) + Δt·L is SPD even for a cluster
    // with no drained pore, so the cluster keeps its fluid and equalizes.
    let network = Network::from_centroids(
        vec![1e-8; 4],
        (0..4).map(|i| DVec2::new(i as f64 * 1e-4, 0.0)).collect(),
        &[[0, 1], [2, 3]],
    )
    .unwrap()
    .with_drained(&[0])
    .unwrap();
    let mut fluid = Fluid::new(network, FluidParams::default(), SolverOptions::default()).unwrap();
    fluid.set_pressures(&[0.0, 1e4, 3e4, 1e4]).unwrap();
    for _ in 0..50 {
        fluid.step(1e-6).unwrap();
    }
    let u = fluid.pressures();
    assert!(u.iter().all(|u| u.is_finite()));
    assert!(u[1].abs() < 1e-6, "pore 1 drained through pore 0: {}", u[1]);
    assert!(
        (u[2] - 2e4).abs() < 1e-6 && (u[3] - 2e4).abs() < 1e-6,
        "{u:?}"
    );
}

#[test]
fn bad_steps_and_states_are_rejected_and_leave_the_state_unchanged() {
    let mut fluid = Fluid::new(line(3), FluidParams::default(), SolverOptions::default()).unwrap();
    fluid.set_pressures(&[1e3, 2e3, 3e3]).unwrap();
    let before = fluid.pressures();
    for dt in [0.0, -1e-6, f64::NAN, f64::INFINITY] {
        assert!(matches!(
            fluid.step(dt),
            Err(FluidError::InvalidParameter { name: "dt", .. })
        ));
    }
    assert!(matches!(
        fluid.set_pressures(&[0.0, f64::NAN, 0.0]),
        Err(FluidError::InvalidPoreValue {
            pore: 1,
            name: "pressure",
            ..
        })
    ));
    assert!(matches!(
        fluid.set_pressures(&[0.0, 0.0, -3e9]),
        Err(FluidError::InvalidPoreValue { pore: 2, .. })
    ));
    assert!(matches!(
        fluid.set_fluid_content(&[1e-12, -1e-12, 1e-12]),
        Err(FluidError::InvalidPoreValue {
            pore: 1,
            name: "fluid_content",
            ..
        })
    ));
    assert_eq!(fluid.pressures(), before);
}

#[test]
fn conjugate_gradients_that_stop_early_report_it_and_change_nothing() {
    let options = SolverOptions {
        scheme: TimeScheme::Implicit(LinearSolver::ConjugateGradient {
            tolerance: 1e-14,
            max_iterations: 1,
        }),
        ..SolverOptions::default()
    };
    let mut fluid = Fluid::new(
        line(30).with_drained(&[0]).unwrap(),
        FluidParams::default(),
        options,
    )
    .unwrap();
    fluid.set_uniform_pressure(1e4).unwrap();
    let before = fluid.pressures();
    assert!(matches!(
        fluid.step(1e-3),
        Err(FluidError::CgNotConverged { iterations: 1, .. })
    ));
    assert_eq!(fluid.pressures(), before);
    assert_eq!(fluid.time(), 0.0);
}

#[test]
fn darcy_tests_with_empty_or_overlapping_pore_sets_are_rejected() {
    let network = line(4);
    let law = ConduitLaw::default();
    let test = |inlet: Vec<usize>, outlet: Vec<usize>| {
        DarcyTest::new(inlet, outlet, 1e3, 1e-3, 1e-3, 4.4e-4, 1e-3).run_on_network(&network, &law)
    };
    assert!(matches!(
        test(vec![], vec![3]),
        Err(FluidError::EmptyPoreSet { which: "inlet" })
    ));
    assert!(matches!(
        test(vec![0], vec![]),
        Err(FluidError::EmptyPoreSet { which: "outlet" })
    ));
    assert!(matches!(
        test(vec![0, 2], vec![2, 3]),
        Err(FluidError::InletIsOutlet { pore: 2 })
    ));
    assert!(matches!(
        test(vec![0], vec![9]),
        Err(FluidError::PoreOutOfRange { pore: 9, .. })
    ));
    let mut bad = DarcyTest::new(vec![0], vec![3], -1.0, 1e-3, 1e-3, 4.4e-4, 1e-3);
    assert!(matches!(
        bad.run_on_network(&network, &law),
        Err(FluidError::InvalidParameter {
            name: "pressure_drop",
            ..
        })
    ));
    bad.pressure_drop = 1e3;
    bad.height = 0.0;
    assert!(matches!(
        bad.run_on_network(&network, &law),
        Err(FluidError::InvalidParameter { name: "height", .. })
    ));
}

#[test]
fn unreadable_or_malformed_csv_files_are_typed_errors() {
    let dir = std::env::temp_dir().join(format!("poredem-fluid-bad-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let (p, t) = (dir.join("pores.csv"), dir.join("throats.csv"));
    assert!(matches!(
        read_network_csv(&p, &t),
        Err(FluidError::Io { .. })
    ));
    std::fs::write(
        &p,
        "pore,x_m,y_m,is_top,is_bottom,is_xmin,is_xmax\n0,0,0,1,0,0,0\n1,1e-4,0,0,1,0,0\n",
    )
    .unwrap();
    std::fs::write(&t, "throat,pore1,pore2\n0,0,1\n").unwrap();
    let err = read_network_csv(&p, &t).unwrap_err();
    assert!(
        matches!(&err, FluidError::Csv { message, .. } if message.contains("length_m")),
        "{err}"
    );
    std::fs::write(&t, "throat,pore1,pore2,length_m\n0,0,1,abc\n").unwrap();
    let err = read_network_csv(&p, &t).unwrap_err();
    assert!(
        matches!(&err, FluidError::Csv { message, .. } if message.contains("line 2") && message.contains("abc")),
        "{err}"
    );
    std::fs::write(&t, "throat,pore1,pore2,length_m\n0,0,5,1e-4\n").unwrap();
    assert!(matches!(
        read_network_csv(&p, &t),
        Err(FluidError::ConduitPoreOutOfRange { pore: 5, .. })
    ));
    std::fs::write(&t, "throat,pore1,pore2,length_m\n0,0,1,1e-4\n0,1,0,1e-4\n").unwrap();
    assert!(matches!(
        read_network_csv(&p, &t),
        Err(FluidError::Csv { .. })
    ));
    // No areas: steady solves work, transient networks are refused with a clear message.
    std::fs::write(&t, "throat,pore1,pore2,length_m\n0,0,1,1e-4\n").unwrap();
    let file = read_network_csv(&p, &t).unwrap();
    assert!(
        matches!(file.to_network(), Err(FluidError::Csv { message, .. }) if message.contains("area_m2"))
    );
    std::fs::remove_dir_all(&dir).unwrap();
}
