//! The coupled undrained test against the physics it must obey: exact fluid mass balance
//! while contacts form and break (of discs and of ellipses), Terzaghi's effective stress principle (p = p′ + ū), the
//! volume change of a closed sample equal to the fluid's compression, flow sub-cycling
//! that does not change the result, the same bits on one thread and on two, the fluid
//! stiffness computed beside the transfer equal to the fluid's own, and a run directory
//! with every promised file.

use std::sync::OnceLock;

use poredem::config::{Drainage, ExperimentKind, Preparation, RunConfig};
use poredem::coupling::NetworkArcs;
use poredem::experiment::{Row, ShearTest, prepare};
use poredem::scaling::Scaling;
use poredem_dem::{Ring, Simulation};

fn small_config(experiment: ExperimentKind) -> RunConfig {
    let mut config = RunConfig::default_for(experiment);
    config.sample.particles = 250;
    config.sample.preparation = Preparation::Compacted;
    config.material.stiffness_number = 1000.0;
    config.loading.axial_strain = 0.01;
    config.output.rows_per_percent = 20;
    config.output.progress = false;
    config
}

/// One prepared sample shared by the tests (preparation is the slow part).
fn prepared() -> &'static Simulation<Ring> {
    static SAMPLE: OnceLock<Simulation<Ring>> = OnceLock::new();
    SAMPLE.get_or_init(|| {
        let config = small_config(ExperimentKind::Undrained);
        prepare(&config, &Scaling::of(&config)).unwrap().0
    })
}

fn shear(config: &RunConfig) -> (ShearTest, Vec<Row>) {
    let mut test = ShearTest::new(config, Scaling::of(config), prepared().clone()).unwrap();
    let mut rows = Vec::new();
    while !test.is_done() {
        if let Some(row) = test.step().unwrap() {
            rows.push(row);
        }
    }
    (test, rows)
}

/// The largest |p − p′ − ū|/p over the rows past `from_strain` of axial strain, and those
/// rows (more than five of them).
fn effective_stress_gap(rows: &[Row], from_strain: f64) -> (f64, Vec<&Row>) {
    let late: Vec<&Row> = rows
        .iter()
        .filter(|r| r.axial_strain > from_strain)
        .collect();
    assert!(late.len() > 5, "{} rows past {from_strain}", late.len());
    let worst = late
        .iter()
        .map(|r| {
            (r.mean_total_stress - r.mean_effective_stress - r.pore_pressure).abs()
                / r.mean_total_stress
        })
        .fold(0.0, f64::max);
    (worst, late)
}

#[test]
fn undrained_shear_keeps_the_fluid_mass_exactly_while_contacts_form_and_break() {
    let config = small_config(ExperimentKind::Undrained);
    let (test, rows) = shear(&config);
    let coupling = test.coupling.as_ref().unwrap();
    let counts = coupling.counts();
    // The topology really changed many times (otherwise the test proves nothing).
    assert!(counts.topology_changes > 50, "{counts:?}");
    assert!(counts.churn.split + counts.churn.merged > 20, "{counts:?}");
    for row in &rows {
        assert!(row.fluid_balance_error < 1e-12, "{row:?}");
    }
    // A loose sample compressed undrained builds up excess pore pressure.
    let last = rows.last().unwrap();
    assert!(
        last.pore_pressure > 0.02 * config.sample.confining_stress,
        "{last:?}"
    );
}

#[test]
fn an_undrained_test_of_ellipses_keeps_the_fluid_mass_and_the_effective_stress_principle() {
    // The pores of ellipses are bounded by elliptical arcs, their crossing points come from
    // the ellipse–ellipse contact solver, and their pressure loads carry torques about the
    // centres even from a uniform pressure's arcs: the coupled scheme must hold for them as
    // for discs.
    let mut config = small_config(ExperimentKind::Undrained);
    config.sample.aspect_ratio = 1.6;
    config.loading.axial_strain = 0.006;
    let simulation = prepare(&config, &Scaling::of(&config)).unwrap().0;
    assert!(
        simulation
            .particles()
            .shapes()
            .iter()
            .all(|e| (e.a() / e.b() - 1.6).abs() < 1e-9)
    );
    let mut test = ShearTest::new(&config, Scaling::of(&config), simulation).unwrap();
    let mut rows = Vec::new();
    while !test.is_done() {
        if let Some(row) = test.step().unwrap() {
            rows.push(row);
        }
    }
    let counts = test.coupling.as_ref().unwrap().counts();
    // 409 topology changes with 132 splits and 139 merges when written.
    assert!(counts.topology_changes > 100, "{counts:?}");
    assert!(counts.churn.split + counts.churn.merged > 50, "{counts:?}");
    for row in &rows {
        assert!(row.fluid_balance_error < 1e-12, "{row:?}");
    }
    let (worst, late) = effective_stress_gap(&rows, 0.2e-2);
    // 1.4 % when written; rows average the boundary stress over their interval.
    assert!(worst < 0.05, "largest |p − p′ − ū|/p = {worst}");
    let last = late.last().unwrap();
    assert!(
        last.pore_pressure > 0.1 * config.sample.confining_stress,
        "{last:?}"
    );
}

#[test]
fn the_undrained_time_series_is_bitwise_the_same_on_one_thread_and_on_two() {
    // On two threads the fluid's network transfer and the load plan run side by side, and
    // the DEM's force pass is split: none of it may change a bit of the result.
    let config = small_config(ExperimentKind::Undrained);
    let on = |threads: usize| {
        let pool = rayon::ThreadPoolBuilder::new()
            .num_threads(threads)
            .build()
            .unwrap();
        pool.install(|| shear(&config).1)
    };
    let (one, two) = (on(1), on(2));
    assert!(one.len() > 10, "{} rows", one.len());
    // `Row` compares its floats with `==`: the same values, and no NaN, on both.
    assert_eq!(one, two);
    let last = one.last().unwrap();
    assert!(last.pore_pressure > 0.0, "{last:?}");
}

#[test]
fn total_stress_is_effective_stress_plus_pore_pressure() {
    let config = small_config(ExperimentKind::Undrained);
    let (_, rows) = shear(&config);
    // Terzaghi: p = p′ + ū, with p from the forces on the ring (contacts and fluid), p′
    // from the contacts and ū the area mean of the pore pressures — three independent
    // measurements. Rows average the boundary stress over their interval, the others are
    // instantaneous, so allow a few per cent of p.
    let (worst, late) = effective_stress_gap(&rows, 0.3e-2);
    assert!(worst < 0.05, "largest |p − p′ − ū|/p = {worst}");
    let u = late.last().unwrap().pore_pressure;
    assert!(u > 0.0);
}

#[test]
fn the_volume_change_of_the_closed_sample_is_the_compression_of_its_fluid() {
    let config = small_config(ExperimentKind::Undrained);
    let (test, rows) = shear(&config);
    let coupling = test.coupling.as_ref().unwrap();
    let fluid = coupling.fluid();
    let b_f = fluid.params().bulk_modulus;
    let t = fluid.params().thickness;
    // Σw is the pore volume at zero excess pressure, i.e. the initial pore volume; the
    // pores now hold V_i = w_i B_f/(B_f + u_i), so they lost Σ w_i u_i/(B_f + u_i).
    let u = fluid.pressures();
    let lost: f64 = fluid
        .fluid_content()
        .iter()
        .zip(&u)
        .map(|(w, u)| w * u / (b_f + u))
        .sum::<f64>()
        / t;
    let initial_area =
        test.simulation.boundary().area() / (1.0 - rows.last().unwrap().volumetric_strain);
    let measured = rows.last().unwrap().volumetric_strain * initial_area;
    // The ring area also changes with the particle overlaps (solids are rigid apart from
    // them); that part is small against the fluid's compression here.
    assert!(
        (measured - lost).abs() < 0.1 * lost.abs(),
        "ring area change {measured:.4e} m² against fluid compression {lost:.4e} m²"
    );
}

#[test]
fn flow_sub_cycling_does_not_change_the_undrained_response() {
    let every = small_config(ExperimentKind::Undrained);
    let mut sub = every.clone();
    sub.numerics.flow_interval = 10;
    let (_, a) = shear(&every);
    let (_, b) = shear(&sub);
    let (ua, ub) = (
        a.last().unwrap().pore_pressure,
        b.last().unwrap().pore_pressure,
    );
    assert!(ua > 0.0);
    assert!(
        (ua - ub).abs() < 0.05 * ua,
        "ū: every step {ua}, every 10 steps {ub}"
    );
    let (qa, qb) = (
        a.last().unwrap().deviator_stress,
        b.last().unwrap().deviator_stress,
    );
    assert!(
        (qa - qb).abs() < 0.1 * qa.abs().max(1e3),
        "q: {qa} against {qb}"
    );
}

#[test]
fn the_fluid_stiffness_computed_beside_the_transfer_is_the_fluids_own() {
    // On a topology change the coupling computes the fluid stiffness from the pore
    // network's areas and drained labels, beside the fluid's transfer, instead of from the
    // fluid afterwards. After every step it must be what the fluid itself gives, bit for
    // bit, on a closed sample and on one drained at the top and bottom.
    for drainage in [Drainage::None, Drainage::TopBottom] {
        let mut config = small_config(ExperimentKind::Undrained);
        config.fluid.drainage = drainage;
        config.loading.axial_strain = 0.004;
        let mut test = ShearTest::new(&config, Scaling::of(&config), prepared().clone()).unwrap();
        let (mut drained_seen, mut compared) = (false, 0);
        while !test.is_done() {
            let changes = test.coupling.as_ref().unwrap().counts().topology_changes;
            test.step().unwrap();
            let coupling = test.coupling.as_ref().unwrap();
            // The stiffness is refreshed on a topology change (and every 200 steps), from
            // the areas of that step; the flow step after it does not move the pores.
            if coupling.counts().topology_changes == changes {
                continue;
            }
            // The fluid's own stiffness on a copy of the network's arcs.
            let arcs = NetworkArcs::new(coupling.network()).to_vec();
            assert_eq!(arcs.len(), coupling.load_plan().arc_count());
            let own = coupling
                .fluid()
                .fluid_stiffness(&arcs, coupling.load_plan().reference_points().len())
                .unwrap();
            assert_eq!(coupling.stiffness(), &own, "{drainage:?}");
            drained_seen |= coupling.fluid().network().drained().contains(&true);
            compared += 1;
        }
        assert!(compared > 20, "{drainage:?}: {compared} steps compared");
        assert_eq!(drained_seen, drainage == Drainage::TopBottom);
    }
}

#[test]
fn drained_and_constant_volume_tests_carry_no_fluid() {
    for kind in [ExperimentKind::Drained, ExperimentKind::ConstantVolume] {
        let mut config = small_config(kind);
        config.loading.axial_strain = 0.003;
        let (test, rows) = shear(&config);
        assert!(test.coupling.is_none());
        assert!(rows.iter().all(|r| r.pore_pressure == 0.0));
        if kind == ExperimentKind::ConstantVolume {
            // Mode 2 with ε̇11 = −ε̇22: the area is constant to second order in strain.
            let last = rows.last().unwrap();
            assert!(
                last.volumetric_strain.abs() < 2.0 * last.axial_strain.powi(2),
                "{last:?}"
            );
        } else {
            // The servo holds the lateral total stress at σ_c.
            let late = &rows[rows.len() / 2..];
            let mean = late.iter().map(|r| r.lateral_stress).sum::<f64>() / late.len() as f64;
            assert!(
                (mean / config.sample.confining_stress - 1.0).abs() < 0.05,
                "{mean}"
            );
        }
    }
}

#[test]
fn a_run_writes_its_series_summary_snapshots_and_plots() {
    let dir = tempfile::tempdir().unwrap();
    let mut config = small_config(ExperimentKind::Undrained);
    config.sample.particles = 120;
    config.loading.axial_strain = 0.004;
    config.output.snapshots = 2;
    let summary = poredem::run::run(&config, dir.path(), false).unwrap();
    for file in &summary.files {
        let path = dir.path().join(file);
        assert!(path.is_file(), "{} listed but missing", path.display());
        assert!(std::fs::metadata(&path).unwrap().len() > 0);
    }
    for needed in [
        "run.json",
        "timeseries.csv",
        "plots/q_axial_strain.png",
        "plots/pore_pressure_axial_strain.svg",
        "plots/stress_path.png",
        "plots/rose_final.png",
        "plots/assembly_final.png",
        "snapshots/states.pvd",
    ] {
        assert!(
            summary.files.iter().any(|f| f == needed),
            "{needed} not written"
        );
    }
    let (header, rows) =
        poredem::output::timeseries::read_series(&dir.path().join("timeseries.csv")).unwrap();
    assert_eq!(header[3], "axial_strain [-]");
    assert_eq!(rows.len() as u64, summary.rows);
    // Every Fourier coefficient and direction of SPEC §6, and the rows read back through
    // the header to the values written.
    let column = |name: &str| {
        header
            .iter()
            .position(|h| h.split(' ').next() == Some(name))
            .unwrap_or_else(|| panic!("no column {name} in {header:?}"))
    };
    let read = poredem::run::read_rows(&dir.path().join("timeseries.csv")).unwrap();
    for (values, row) in rows.iter().zip(&read) {
        assert_eq!(values[column("b_n")], row.fabric_fourth_order);
        assert_eq!(values[column("theta_n")], row.normal_force_direction);
        assert_eq!(values[column("theta_t")], row.tangential_force_direction);
        assert_eq!(values[column("theta_b")], row.fabric_fourth_order_direction);
        // The fitted contact density 1 + a_n cos 2(θ−θ_a) + b_n cos 4(θ−θ_b) stays ≥ 0
        // only while |a_n| + |b_n| is below about 1 (a far looser bound than a packing
        // reaches), and the direction is an angle.
        assert!(row.fabric_fourth_order.is_finite());
        assert!(row.fabric_anisotropy.abs() + row.fabric_fourth_order.abs() < 1.2);
        let angle = row.normal_force_direction;
        assert!(
            angle.is_nan() || angle.abs() <= std::f64::consts::PI,
            "{angle}"
        );
    }
    let json: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(dir.path().join("run.json")).unwrap())
            .unwrap();
    assert_eq!(json["config"]["experiment"], "undrained");
    assert!(json["scaling"]["time_scale"].as_f64().unwrap() > 1.0);
    // The network's permeability for the chosen thickness and the loading-to-drainage
    // ratio (SPEC §9), measured as the shearing starts.
    let hydraulics = &json["hydraulics"];
    for key in [
        "hydraulic_conductivity",
        "intrinsic_permeability",
        "porosity",
        "consolidation_coefficient",
        "loading_to_drainage_ratio",
    ] {
        let value = hydraulics[key].as_f64().unwrap_or(f64::NAN);
        assert!(
            value.is_finite() && value > 0.0,
            "hydraulics.{key} = {value}"
        );
    }
    assert_eq!(
        hydraulics["thickness"].as_f64(),
        json["scaling"]["thickness"].as_f64()
    );
    // Every VTK file is well-formed XML of the right type, every PNG decodes.
    for file in &summary.files {
        let path = dir.path().join(file);
        if file.ends_with(".vtp") || file.ends_with(".pvd") || file.ends_with(".svg") {
            let text = std::fs::read_to_string(&path).unwrap();
            let doc = roxmltree::Document::parse(&text)
                .unwrap_or_else(|e| panic!("{file} is not well-formed XML: {e}"));
            let root = doc.root_element().tag_name().name();
            let expected = if file.ends_with(".svg") {
                "svg"
            } else {
                "VTKFile"
            };
            assert_eq!(root, expected, "{file}");
        }
        if file.ends_with(".png") {
            let bytes = std::fs::read(&path).unwrap();
            let mut reader = png::Decoder::new(std::io::Cursor::new(bytes))
                .read_info()
                .unwrap_or_else(|e| panic!("{file} does not decode: {e}"));
            let mut buffer = vec![0; reader.output_buffer_size().unwrap()];
            reader.next_frame(&mut buffer).unwrap();
        }
    }
}

#[test]
fn a_stiff_fluid_keeps_the_undrained_void_ratio_constant() {
    // B_f/S = 1.25e8 Pa against a skeleton bulk modulus of about 2.5e7 Pa: the closed
    // sample can hardly change volume, so e stays put while ū builds up.
    let mut config = small_config(ExperimentKind::Undrained);
    config.fluid.bulk_modulus = 1e11;
    let (_, rows) = shear(&config);
    let (first, last) = (rows.first().unwrap(), rows.last().unwrap());
    let change = (last.void_ratio - first.void_ratio).abs() / first.void_ratio;
    assert!(
        change < 0.005,
        "void ratio {} → {}",
        first.void_ratio,
        last.void_ratio
    );
    assert!(
        last.pore_pressure > 0.02 * config.sample.confining_stress,
        "{last:?}"
    );
}

#[test]
fn an_unwritable_run_directory_is_refused_before_any_work() {
    let dir = tempfile::tempdir().unwrap();
    let file = dir.path().join("not-a-directory");
    std::fs::write(&file, b"x").unwrap();
    let config = small_config(ExperimentKind::Undrained);
    let started = std::time::Instant::now();
    let error = poredem::run::run(&config, &file.join("run"), false).unwrap_err();
    assert!(matches!(error, poredem::DriverError::Io { .. }), "{error}");
    assert!(error.to_string().contains("not-a-directory"), "{error}");
    // No preparation happened (it takes seconds).
    assert!(started.elapsed().as_secs_f64() < 0.5);
}

/// Suite `name` at 80 particles to 0.2 % into `dir`, without plots; every case must
/// succeed. Returns the result, the scale and the template.
fn tiny_suite(
    name: &str,
    dir: &std::path::Path,
) -> (
    poredem::suite::SuiteResult,
    poredem::suite::SuiteScale,
    RunConfig,
) {
    let mut template = RunConfig::builtin();
    template.output.plots = false;
    let scale = poredem::suite::SuiteScale {
        particles: 80,
        axial_strain: 0.002,
    };
    let result = poredem::suite::run_suite_from(name, scale, &template, dir, false).unwrap();
    assert!(result.cases.iter().all(|(_, r)| r.is_ok()), "suite {name}");
    (result, scale, template)
}

#[test]
fn a_suite_runs_only_the_cases_asked_for_and_keeps_that_choice_when_redrawn_or_resumed() {
    use poredem::suite::{SUITE_FILE, SuiteOptions, SuiteScale, plot_suite, resume_suite};
    let dir = tempfile::tempdir().unwrap();
    let mut template = RunConfig::builtin();
    template.output.plots = false;
    let scale = SuiteScale {
        particles: 80,
        axial_strain: 0.002,
    };
    let options = SuiteOptions {
        only: vec!["constant-volume".into()],
        ..SuiteOptions::default()
    };
    let result =
        poredem::suite::run_suite_with("cv-vs-coupled", scale, &template, dir.path(), options)
            .unwrap();
    let names = |r: &poredem::suite::SuiteResult| {
        r.cases.iter().map(|(n, _)| n.clone()).collect::<Vec<_>>()
    };
    assert_eq!(names(&result), ["constant-volume"]);
    assert!(result.cases[0].1.is_ok());
    assert!(
        !dir.path().join("coupled").exists(),
        "the other case did not run"
    );
    let record: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(dir.path().join(SUITE_FILE)).unwrap())
            .unwrap();
    assert_eq!(record["cases"], serde_json::json!(["constant-volume"]));
    let (_, redrawn) = plot_suite(dir.path(), false).unwrap();
    assert_eq!(names(&redrawn), ["constant-volume"]);
    assert_eq!(redrawn.summaries, result.summaries);
    let (_, resumed) = resume_suite(dir.path(), false).unwrap();
    assert_eq!(names(&resumed), ["constant-volume"]);
    assert!(!dir.path().join("coupled").exists());
}

#[test]
fn a_suite_prepares_a_shared_sample_once_and_its_cases_match_runs_that_prepare_their_own() {
    let dir = tempfile::tempdir().unwrap();
    tiny_suite("cv-vs-coupled", dir.path());
    cases_match_their_own_preparations("cv-vs-coupled", dir.path());
}

/// Every case of suite `name` in `dir` gave the time series (and prepared-sample report)
/// of a run that prepares its own sample, and read its sample from the one shared
/// preparation, `prepared-1`.
fn cases_match_their_own_preparations(name: &str, dir: &std::path::Path) {
    use poredem::suite::cases_from;
    let mut template = RunConfig::builtin();
    template.output.plots = false;
    let scale = poredem::suite::SuiteScale {
        particles: 80,
        axial_strain: 0.002,
    };
    assert!(dir.join("prepared-1").join("sample.bin").is_file());
    assert!(!dir.join("prepared-2").exists());
    let json = |d: &std::path::Path| -> serde_json::Value {
        serde_json::from_str(&std::fs::read_to_string(d.join("run.json")).unwrap()).unwrap()
    };
    for case in cases_from(name, scale, &template).unwrap() {
        let own = tempfile::tempdir().unwrap();
        poredem::run::run(&case.config, own.path(), false).unwrap();
        let series = |d: &std::path::Path| std::fs::read(d.join("timeseries.csv")).unwrap();
        let shared = dir.join(&case.name);
        assert!(
            series(own.path()) == series(&shared),
            "case {}: the shared sample gave other results than its own preparation",
            case.name
        );
        assert_eq!(
            json(own.path())["sample"],
            json(&shared)["sample"],
            "case {}: prepared-sample report",
            case.name
        );
        let file = json(&shared)["config"]["sample"]["file"]
            .as_str()
            .unwrap()
            .to_owned();
        assert!(
            file.ends_with("sample.bin") && file.contains("prepared-1"),
            "{file}"
        );
    }
}

#[test]
fn the_confining_suite_shares_one_preparation_and_reports_each_case_peak_and_the_line_through_them()
{
    use poredem::suite::{PEAK_STRENGTH_FILE, PeakStrengthReport, SUMMARY_FILE};
    let dir = tempfile::tempdir().unwrap();
    let (result, _, _) = tiny_suite("confining", dir.path());
    // B at 100 kPa and E, F, G prepared at 100 kPa and consolidated to 200–400 kPa: one
    // preparation, which E, F and G consolidate after loading it, with the results of
    // their own preparations bit for bit.
    cases_match_their_own_preparations("confining", dir.path());
    let prepared: serde_json::Value = serde_json::from_str(
        &std::fs::read_to_string(dir.path().join("prepared-1").join("run.json")).unwrap(),
    )
    .unwrap();
    assert_eq!(
        prepared["config"]["sample"]["confining_stress"].as_f64(),
        Some(100e3)
    );
    let e: serde_json::Value = serde_json::from_str(
        &std::fs::read_to_string(dir.path().join("E").join("run.json")).unwrap(),
    )
    .unwrap();
    assert_eq!(
        e["sample"]["void_ratio_before_consolidation"].as_f64(),
        prepared["sample"]["void_ratio"].as_f64(),
        "E is consolidated from the shared sample"
    );
    let text = std::fs::read_to_string(dir.path().join(PEAK_STRENGTH_FILE)).unwrap();
    let report: PeakStrengthReport = serde_json::from_str(&text).unwrap();
    assert_eq!(Some(&report), result.peak_strength.as_ref());
    assert_eq!(report.cases, result.summaries);
    assert_eq!(report.cases.len(), 4);
    let summary = std::fs::read_to_string(dir.path().join(SUMMARY_FILE)).unwrap();
    assert_eq!(summary.lines().count(), 5, "{summary}");
    // Each peak is the largest q of the case's own time series, at that row's strain.
    for case in &report.cases {
        let rows =
            poredem::run::read_rows(&dir.path().join(&case.name).join("timeseries.csv")).unwrap();
        let peak = rows
            .iter()
            .map(|r| r.deviator_stress)
            .fold(f64::NEG_INFINITY, f64::max);
        assert_eq!(case.peak_deviator_stress, peak, "case {}", case.name);
        let row = rows.iter().find(|r| r.deviator_stress == peak).unwrap();
        assert_eq!(case.axial_strain_at_peak, row.axial_strain);
        let run: serde_json::Value = serde_json::from_str(
            &std::fs::read_to_string(dir.path().join(&case.name).join("run.json")).unwrap(),
        )
        .unwrap();
        assert_eq!(
            run["config"]["sample"]["confining_stress"].as_f64(),
            Some(case.confining_stress)
        );
        // The run summary's checks: Π of the coupled run; no σ11 check before 1 % strain.
        assert_eq!(
            case.loading_to_drainage_ratio,
            run["hydraulics"]["loading_to_drainage_ratio"].as_f64()
        );
        assert!(case.loading_to_drainage_ratio.unwrap() > 0.0);
        assert_eq!(case.lateral_stress_error, None);
    }
    // The line is the least-squares fit of those peaks: its residuals sum to zero and are
    // orthogonal to σ_c.
    let line = report.line.unwrap();
    let residuals: Vec<(f64, f64)> = report
        .cases
        .iter()
        .map(|c| {
            (
                c.confining_stress,
                c.peak_deviator_stress - line.at(c.confining_stress),
            )
        })
        .collect();
    let scale_q = report
        .cases
        .iter()
        .map(|c| c.peak_deviator_stress)
        .fold(0.0, f64::max);
    let sum: f64 = residuals.iter().map(|r| r.1).sum();
    let moment: f64 = residuals.iter().map(|r| r.1 * r.0 / 400e3).sum();
    assert!(
        sum.abs() < 1e-9 * scale_q && moment.abs() < 1e-9 * scale_q,
        "{residuals:?}"
    );
    // Higher confinement, stronger sample, as in the thesis.
    assert!(line.slope > 0.0, "{line:?}");

    // `plot_suite` redraws all of it from what the cases wrote, running nothing: the same
    // summary and report bytes, each case's figures, and a case without a time series
    // reported as failed while the others are still drawn.
    let bytes = |name: &str| std::fs::read(dir.path().join(name)).unwrap();
    let (summary_before, report_before) = (bytes(SUMMARY_FILE), bytes(PEAK_STRENGTH_FILE));
    let e_series = dir.path().join("E").join("timeseries.csv");
    let e_modified = std::fs::metadata(&e_series).unwrap().modified().unwrap();
    std::fs::remove_file(dir.path().join(SUMMARY_FILE)).unwrap();
    std::fs::remove_file(dir.path().join(PEAK_STRENGTH_FILE)).unwrap();
    std::fs::remove_dir_all(dir.path().join("plots")).unwrap();
    let (name, again) = poredem::suite::plot_suite(dir.path(), false).unwrap();
    assert_eq!(name, "confining");
    assert_eq!(bytes(SUMMARY_FILE), summary_before);
    assert_eq!(bytes(PEAK_STRENGTH_FILE), report_before);
    assert_eq!(again.summaries, result.summaries);
    assert!(
        dir.path()
            .join("plots")
            .join("q_axial_strain.png")
            .is_file()
    );
    assert!(
        dir.path()
            .join("G")
            .join("plots")
            .join("q_axial_strain.png")
            .is_file()
    );
    assert_eq!(
        std::fs::metadata(&e_series).unwrap().modified().unwrap(),
        e_modified,
        "nothing ran"
    );
    std::fs::remove_file(dir.path().join("F").join("timeseries.csv")).unwrap();
    let (_, partial) = poredem::suite::plot_suite(dir.path(), false).unwrap();
    let failed: Vec<&str> = partial
        .cases
        .iter()
        .filter(|(_, r)| r.is_err())
        .map(|(n, _)| n.as_str())
        .collect();
    assert_eq!(failed, ["F"]);
    assert_eq!(partial.summaries.len(), 3);
}
