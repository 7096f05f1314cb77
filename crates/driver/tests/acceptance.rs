//! Acceptance of the undrained biaxial test against the thesis' qualitative results
//! (SPEC §8, thesis ch. 4–5): a loose moist-tamped sample liquefies (ū/σ_c ≥ 0.9 and
//! q(ε_a = 10 %) ≤ 0.25 q_peak), a dense sample dilates (ū < 0 after a few per cent of strain,
//! q still rising), narrower conduits give a higher peak q, and the coupled test is stronger
//! at its peak than the constant-volume test without fluid on the same loose sample, a
//! compressibility effect: with a stiffer fluid the coupled test closes on the
//! constant-volume one.
//!
//! Sizes: 400 discs (the suites' default scale) at stiffness number κ = 1000 and inertial
//! number I = 1e-3 (`scaling`: Skempton's B and the loading-to-drainage ratio ε̇·H²/c_v are
//! the physical ones). The loose sample is the thesis' sample A: moist-tamped at 100 kPa
//! with the mode-2 (alternating) recompaction after each shrink, every floater removed
//! (e = 0.370). Measured on 2026-12-25 (with the default start ramp and lateral start
//! rate): ū/σ_c = 0.964, q(10 %) = 0.12 q_peak; 1 µm conduits 25.8 kPa at the peak against
//! 17.7 kPa with 80 µm; constant volume 14.8 kPa. With the
//! servo recompaction (the former default) the same sample only softened, to q(8 %) =
//! 0.40 q_peak with ū/σ_c = 0.86, and the tests used sample A at 400 kPa instead. The
//! prepared samples and the loose coupled run are shared between the tests through
//! `OnceLock`. Every assertion prints the measured values. Moist tamping with the thesis'
//! mode-2 recompaction leaves more floaters than with the servo, at the same void ratio.

use std::sync::OnceLock;

use poredem::config::{ExperimentKind, FloaterRemoval, RunConfig, TampingRecompaction};
use poredem::experiment::{Row, ShearTest, dem_parameters, gradation, prepare};
use poredem::scaling::Scaling;
use poredem::suite::THESIS_C_REMOVED_FRACTION;
use poredem_dem::{
    CompactionSettings, PluviationSettings, Ring, SampleSpec, Simulation, generate_sample,
    pluviation,
};

/// 400 discs of the built-in default (moist-tamped sample A, every floater removed,
/// κ = 1000, 80 µm conduits, closed), sheared to 8 % axial strain.
fn small_config(experiment: ExperimentKind) -> RunConfig {
    let mut config = RunConfig::builtin();
    config.experiment = experiment;
    config.sample.particles = 400;
    config.loading.axial_strain = 0.08;
    config.output.progress = false;
    config
}

/// The loose sample: sample A (the built-in preparation) at σ_c = 100 kPa.
fn loose_config(experiment: ExperimentKind) -> RunConfig {
    small_config(experiment)
}

/// The dense sample's config: σ_c = 100 kPa, sheared to 4 %.
fn dense_config() -> RunConfig {
    let mut config = small_config(ExperimentKind::Undrained);
    config.loading.axial_strain = 0.04;
    config
}

fn loose_sample() -> &'static Simulation<Ring> {
    static SAMPLE: OnceLock<Simulation<Ring>> = OnceLock::new();
    SAMPLE.get_or_init(|| {
        let config = loose_config(ExperimentKind::Undrained);
        prepare(&config, &Scaling::of(&config)).unwrap().0
    })
}

/// A dense sample: isotropic compaction to σ_c without inter-particle friction (the
/// grains slide into a dense packing), then the working friction 0.5 switched on under
/// σ_c and the sample relaxed to equilibrium.
fn dense_sample() -> &'static Simulation<Ring> {
    static SAMPLE: OnceLock<Simulation<Ring>> = OnceLock::new();
    SAMPLE.get_or_init(|| {
        let config = dense_config();
        let scaling = Scaling::of(&config);
        let params = dem_parameters(&config, &scaling).unwrap();
        let spec = SampleSpec {
            particle_count: config.sample.particles,
            gradation: gradation(&config),
            aspect_ratio: 1.0,
            ellipse_fraction: 0.0,
            seed: config.seed,
            ..SampleSpec::default()
        };
        let mut simulation = generate_sample(&spec, &params).unwrap();
        let compaction = CompactionSettings::for_sample(
            &simulation,
            config.sample.confining_stress,
            scaling.inertial_number,
        )
        .unwrap();
        let settings = PluviationSettings {
            compaction,
            initial_friction: 0.0,
            final_friction: config.material.friction,
            stages: 1,
            steps_per_stage: 1000,
        };
        pluviation(&mut simulation, &settings).unwrap();
        simulation
    })
}

fn shear(config: &RunConfig, sample: &Simulation<Ring>) -> Vec<Row> {
    let mut test = ShearTest::new(config, Scaling::of(config), sample.clone()).unwrap();
    let mut rows = Vec::new();
    while !test.is_done() {
        if let Some(row) = test.step().unwrap() {
            rows.push(row);
        }
    }
    rows
}

/// The loose sample sheared undrained (80 µm conduits, closed) to 10 %, the strain of
/// SPEC §8's liquefaction criterion.
fn loose_coupled() -> &'static [Row] {
    static ROWS: OnceLock<Vec<Row>> = OnceLock::new();
    ROWS.get_or_init(|| {
        let mut config = loose_config(ExperimentKind::Undrained);
        config.loading.axial_strain = 0.10;
        shear(&config, loose_sample())
    })
}

fn peak_deviator(rows: &[Row]) -> (f64, f64) {
    rows.iter()
        .map(|r| (r.deviator_stress, r.axial_strain))
        .fold(
            (f64::NEG_INFINITY, 0.0),
            |a, b| if b.0 > a.0 { b } else { a },
        )
}

/// Mean of `f` over the rows with ε_a in [from, to].
fn mean_between(rows: &[Row], from: f64, to: f64, f: impl Fn(&Row) -> f64) -> f64 {
    let picked: Vec<f64> = rows
        .iter()
        .filter(|r| (from..=to).contains(&r.axial_strain))
        .map(f)
        .collect();
    assert!(!picked.is_empty(), "no rows between {from} and {to}");
    picked.iter().sum::<f64>() / picked.len() as f64
}

/// The row closest to axial strain `strain`.
fn at_strain(rows: &[Row], strain: f64) -> &Row {
    rows.iter()
        .min_by(|a, b| {
            (a.axial_strain - strain)
                .abs()
                .total_cmp(&(b.axial_strain - strain).abs())
        })
        .unwrap()
}

#[test]
fn a_loose_sample_liquefies_undrained() {
    let sigma = loose_config(ExperimentKind::Undrained)
        .sample
        .confining_stress;
    let rows = loose_coupled();
    let u_max = rows
        .iter()
        .map(|r| r.pore_pressure)
        .fold(f64::NEG_INFINITY, f64::max);
    let (q_peak, at_peak) = peak_deviator(rows);
    let q8 = at_strain(rows, 0.08);
    let q10 = at_strain(rows, 0.10);
    eprintln!(
        "loose sample e0 = {:.3}: largest ū/σ_c = {:.3}; q_peak = {:.1} kPa at {:.2} %, q(8 %) = {:.1} kPa = {:.2} q_peak, q(10 %) = {:.1} kPa = {:.2} q_peak",
        loose_sample().void_ratio().unwrap(),
        u_max / sigma,
        q_peak / 1e3,
        100.0 * at_peak,
        q8.deviator_stress / 1e3,
        q8.deviator_stress / q_peak,
        q10.deviator_stress / 1e3,
        q10.deviator_stress / q_peak
    );
    assert!(
        u_max / sigma >= 0.9,
        "largest ū/σ_c = {:.3} (ū = {:.1} kPa)",
        u_max / sigma,
        u_max / 1e3
    );
    // SPEC §8 takes q at 10 %: at 8 % the sample is still softening, and rounding-level
    // differences (another elimination order in the fluid solve) moved q(8 %) between
    // 0.245 and 0.26 q_peak around the 0.25 bound.
    assert!(
        q10.deviator_stress <= 0.25 * q_peak,
        "q(ε_a = {:.2} %) = {:.1} kPa = {:.2} q_peak (q_peak = {:.1} kPa at {:.2} %); p′ = {:.1} kPa, ū = {:.1} kPa",
        100.0 * q10.axial_strain,
        q10.deviator_stress / 1e3,
        q10.deviator_stress / q_peak,
        q_peak / 1e3,
        100.0 * at_peak,
        q10.mean_effective_stress / 1e3,
        q10.pore_pressure / 1e3
    );
}

#[test]
fn a_dense_sample_dilates_undrained_and_keeps_hardening() {
    let config = dense_config();
    let sample = dense_sample();
    let e0 = sample.void_ratio().unwrap();
    let rows = shear(&config, sample);
    // Beyond a few per cent the dense skeleton wants to dilate; the closed fluid resists
    // with suction, which raises p′ and with it the strength.
    let u_late = mean_between(&rows, 0.03, 0.04, |r| r.pore_pressure);
    let q_mid = mean_between(&rows, 0.015, 0.025, |r| r.deviator_stress);
    let q_late = mean_between(&rows, 0.03, 0.04, |r| r.deviator_stress);
    let p_late = mean_between(&rows, 0.03, 0.04, |r| r.mean_effective_stress);
    let report = format!(
        "dense sample e0 = {e0:.3}: mean ū over 3–4 % = {:.1} kPa, q over 1.5–2.5 % = {:.1} kPa, \
         q over 3–4 % = {:.1} kPa, p′ over 3–4 % = {:.1} kPa",
        u_late / 1e3,
        q_mid / 1e3,
        q_late / 1e3,
        p_late / 1e3
    );
    eprintln!("{report}");
    assert!(u_late < 0.0, "{report}");
    assert!(q_late > 1.05 * q_mid, "q is not rising: {report}");
    assert!(p_late > config.sample.confining_stress, "{report}");
}

#[test]
fn sample_c_with_the_thesis_share_of_floaters_is_denser_than_a_and_hardens() {
    // Sample C as table 4.3 counts it: D's floaters less 9.8 %. Measured on 2026-12-25 at
    // 400 discs: 3 of 27 floaters removed, e0 = 0.275 (sample A: 0.370), q over 1–2 %
    // 21.1 kPa and over 6–8 % 37.2 kPa, ū at most 42 kPa and falling by 8 %.
    let mut config = small_config(ExperimentKind::Undrained);
    config.sample.floater_removal = FloaterRemoval::Fraction(THESIS_C_REMOVED_FRACTION);
    let (sample, prepared) = prepare(&config, &Scaling::of(&config)).unwrap();
    let e_a = loose_sample().void_ratio().unwrap();
    let rows = shear(&config, &sample);
    let q_early = mean_between(&rows, 0.01, 0.02, |r| r.deviator_stress);
    let q_late = mean_between(&rows, 0.06, 0.08, |r| r.deviator_stress);
    let p_late = mean_between(&rows, 0.07, 0.08, |r| r.mean_effective_stress);
    let report = format!(
        "C: {} floaters removed, e0 = {:.3} (A: {e_a:.3}); q over 1–2 % = {:.1} kPa, over \
         6–8 % = {:.1} kPa; p′ over 7–8 % = {:.1} kPa",
        prepared.floaters_removed,
        prepared.void_ratio,
        q_early / 1e3,
        q_late / 1e3,
        p_late / 1e3
    );
    eprintln!("{report}");
    assert!(prepared.floaters_removed >= 1, "{report}");
    assert!(prepared.void_ratio < e_a - 0.05, "{report}");
    // Where sample A liquefies (p′ → a few kPa), C keeps its effective stress and its
    // strength grows.
    assert!(q_late > 1.2 * q_early, "{report}");
    assert!(p_late > 0.6 * config.sample.confining_stress, "{report}");
}

/// The loose sample sheared undrained to 4 % with a lateral servo gain of 8/s, below the
/// axial rate, its wall started at `−lateral_start_rate` times the axial rate and the
/// axial walls at full rate (no start ramp), so that the servo alone is tested.
fn slow_lateral_servo(lateral_start_rate: f64) -> (RunConfig, Vec<Row>) {
    let mut config = loose_config(ExperimentKind::Undrained);
    config.loading.axial_strain = 0.04;
    config.loading.servo_gain = 8.0;
    config.loading.lateral_start_rate = lateral_start_rate;
    config.loading.ramp_crossings = 0.0;
    let rows = shear(&config, loose_sample());
    (config, rows)
}

#[test]
fn the_lateral_servo_holds_the_confining_stress_with_a_gain_below_the_axial_rate() {
    // With g = 8/s against ε̇ = 14/s a proportional servo would need the wall to lag by
    // ε̇/g = 1.7 σ_c. Its start-up overshoot leaves the band |e| < 0.5 in which the former
    // rule let the integral act; measured on 2026-12-24 with that rule, σ11 then stayed
    // 100 % above σ_c over 2–4 % (largest row 1.07 σ_c above). Integrating unless the
    // output is capped: largest 0.55 above, then 2.2 % above on average over 2–4 %
    // (6.7 % mean absolute).
    let (config, rows) = slow_lateral_servo(0.0);
    let scaling = Scaling::of(&config);
    let sigma = config.sample.confining_stress;
    let relative = |r: &Row| (r.lateral_stress - sigma) / sigma;
    let late = mean_between(&rows, 0.02, 0.04, relative);
    let late_abs = mean_between(&rows, 0.02, 0.04, |r| relative(r).abs());
    let early = rows.iter().map(relative).fold(f64::NEG_INFINITY, f64::max);
    let report = format!(
        "ε̇/g = {:.2}; largest (σ11 − σ_c)/σ_c = {early:.2}; over 2–4 %: mean {late:.3}, \
         mean |·| {late_abs:.3}",
        scaling.strain_rate / config.loading.servo_gain
    );
    eprintln!("{report}");
    assert!(
        scaling.strain_rate / config.loading.servo_gain > 1.0,
        "{report}"
    );
    assert!(early > 0.3, "a large start-up overshoot: {report}");
    assert!(late.abs() < 0.05 && late_abs < 0.15, "{report}");
}

#[test]
fn a_lateral_wall_started_at_the_constant_volume_rate_does_not_overshoot() {
    // The same slow servo (g = 8/s against ε̇ = 14/s) started at ε̇11 = −ε̇22: no lag to
    // build up first. Measured on 2026-12-24: σ11 within 11.8 % of σ_c throughout, 0.7 %
    // above it on average over 2–4 % (started at rest, the test above: 55 % above).
    let (config, rows) = slow_lateral_servo(1.0);
    let sigma = config.sample.confining_stress;
    let largest = rows
        .iter()
        .map(|r| ((r.lateral_stress - sigma) / sigma).abs())
        .fold(0.0, f64::max);
    let late = mean_between(&rows, 0.02, 0.04, |r| (r.lateral_stress - sigma) / sigma);
    let report = format!("largest |σ11 − σ_c|/σ_c = {largest:.3}; mean over 2–4 % {late:.3}");
    eprintln!("{report}");
    assert!(largest < 0.2, "{report}");
    assert!(late.abs() < 0.05, "{report}");
}

#[test]
fn a_start_ramp_raises_the_axial_rate_linearly() {
    // Over a ramp of duration T the rate is R t/T, so ε_a = 1 − exp(−R t²/(2T)) (the ring
    // integrates log strains); afterwards the rate is R. At constant volume (no fluid, a
    // constant time step). What the ramp is for, the stress wave that the walls' jump to
    // full rate sends through a sample of thousands of discs, was measured at 10,000
    // discs (docs/guide.md, "The start of shearing"); at 400 discs the first row already
    // spans several wave-crossing times.
    let mut config = loose_config(ExperimentKind::ConstantVolume);
    config.loading.axial_strain = 0.01;
    config.loading.ramp_crossings = 4.0;
    let scaling = Scaling::of(&config);
    let full = scaling.strain_rate;
    let duration = 4.0 * poredem_dem::wave_crossing_time(loose_sample());
    let ramped = shear(&config, loose_sample());
    let mut checked = 0;
    for row in ramped.iter().filter(|r| r.time > 0.25 * duration) {
        let t = row.time;
        let expected = if t <= duration {
            1.0 - (-full * t * t / (2.0 * duration)).exp()
        } else {
            1.0 - (-full * (t - 0.5 * duration)).exp()
        };
        // The step-end rule runs ahead of the continuous ramp by R Δt t/(2T).
        let tolerance = full * row.time_step * t / duration + 1e-12;
        assert!(
            (row.axial_strain - expected).abs() <= tolerance,
            "t = {t:e} s: ε_a = {:e}, closed form {expected:e}",
            row.axial_strain
        );
        checked += 1;
    }
    assert!(checked >= 5, "{checked} rows checked");
}

#[test]
fn a_run_checkpointed_mid_ramp_resumes_to_the_same_rows() {
    // The ramp and the lateral servo's integral are state: a checkpoint halfway up the
    // ramp, undrained with the lateral start rate, continues bit for bit.
    let mut config = loose_config(ExperimentKind::Undrained);
    config.loading.axial_strain = 0.004;
    config.loading.ramp_crossings = 4.0;
    config.loading.lateral_start_rate = 1.0;
    let halfway = 2.0 * poredem_dem::wave_crossing_time(loose_sample());
    let mut test = ShearTest::new(&config, Scaling::of(&config), loose_sample().clone()).unwrap();
    let mut before = Vec::new();
    while test.simulation.time() - loose_sample().time() < halfway {
        if let Some(row) = test.step().unwrap() {
            before.push(row);
        }
    }
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("mid-ramp.ckpt");
    poredem::checkpoint::write_checkpoint(&path, "shear", &test).unwrap();
    let mut resumed: ShearTest = poredem::checkpoint::read_checkpoint(&path, "shear").unwrap();
    let finish = |test: &mut ShearTest| {
        let mut rows = Vec::new();
        while !test.is_done() {
            if let Some(row) = test.step().unwrap() {
                rows.push(row);
            }
        }
        rows
    };
    let straight = finish(&mut test);
    let again = finish(&mut resumed);
    assert!(
        !before.is_empty() && straight.len() > 2,
        "{} and {} rows",
        before.len(),
        straight.len()
    );
    assert_eq!(straight, again);
}

#[test]
fn narrower_conduits_give_a_higher_peak_strength() {
    // The thesis' 16 µm is not narrow enough here: on this sample (400 discs, sample A,
    // 100 kPa; the permeability suite of docs/guide.md) 16 µm and 80 µm give the same
    // peak, 17.603 kPa, the pores equalising far faster than the loading. At 1 µm
    // (conductance ∝ d⁴ another 6.6e4 times lower) the pore-to-pore flow lags the loading
    // and the strength rises, as in thesis fig 5.1.
    let wide = loose_coupled();
    let mut config = loose_config(ExperimentKind::Undrained);
    config.fluid.conduit_diameter = 1e-6;
    let narrow = shear(&config, loose_sample());
    let (q_wide, at_wide) = peak_deviator(wide);
    let (q_narrow, at_narrow) = peak_deviator(&narrow);
    let report = format!(
        "peak q with d = 1 µm: {:.1} kPa at {:.2} %; with d = 80 µm: {:.1} kPa at {:.2} %",
        q_narrow / 1e3,
        100.0 * at_narrow,
        q_wide / 1e3,
        100.0 * at_wide
    );
    eprintln!("{report}");
    assert!(q_narrow > q_wide, "{report}");
}

/// The loose sample sheared at constant volume, without fluid, to 8 %.
fn loose_constant_volume() -> &'static [Row] {
    static ROWS: OnceLock<Vec<Row>> = OnceLock::new();
    ROWS.get_or_init(|| {
        shear(
            &loose_config(ExperimentKind::ConstantVolume),
            loose_sample(),
        )
    })
}

#[test]
fn the_coupled_test_is_stronger_at_its_peak_than_constant_volume() {
    let coupled = loose_coupled();
    let constant_volume = loose_constant_volume();
    let (q_coupled, at_coupled) = peak_deviator(coupled);
    let (q_cv, at_cv) = peak_deviator(constant_volume);
    let report = format!(
        "peak q coupled {:.1} kPa at {:.2} %, constant volume {:.1} kPa at {:.2} %",
        q_coupled / 1e3,
        100.0 * at_coupled,
        q_cv / 1e3,
        100.0 * at_cv
    );
    eprintln!("{report}");
    // The fluid is compressible (B_f/n against the skeleton's stiffness), so the coupled
    // sample contracts a little and ū lags the constant-volume sample's loss of p′.
    assert!(q_coupled > 1.1 * q_cv, "{report}");
}

/// The largest differences between a coupled run and the constant-volume run, over the
/// constant-volume run's rows (at the same strains): in q, in p′, and the largest |ε_v|
/// of the coupled run.
fn gaps_to_constant_volume(coupled: &[Row]) -> (f64, f64, f64) {
    let mut gaps = (0.0f64, 0.0f64, 0.0f64);
    for cv in loose_constant_volume() {
        let c = at_strain(coupled, cv.axial_strain);
        gaps.0 = gaps.0.max((c.deviator_stress - cv.deviator_stress).abs());
        gaps.1 = gaps
            .1
            .max((c.mean_effective_stress - cv.mean_effective_stress).abs());
        gaps.2 = gaps.2.max(c.volumetric_strain.abs());
    }
    gaps
}

#[test]
fn a_stiffer_pore_fluid_takes_the_coupled_test_to_the_constant_volume_limit() {
    // Undrained with an incompressible fluid is constant volume. The built-in fluid is not
    // stiff against this skeleton: k_n = E·t with E = 80 GPa gives B_f/(n K) ≈ 0.44, so the
    // coupled sample contracts (Skempton's B ≈ 0.4). A smaller E for the same stiffness
    // number only makes the scaled fluid stiffer (B_f/S with S = E·t/k_n; the DEM is
    // unchanged), and the coupled curves must close on the constant-volume ones.
    // Measured on 2026-12-25: largest |Δq| 9.71, 1.48 and 0.36 kPa, largest |Δp′| 65.1,
    // 9.1 and 1.18 kPa, largest |ε_v| 9.9e-3, 9.7e-4 and 1.6e-5 for E = 80, 8 and 0.8 GPa.
    let q_peak = peak_deviator(loose_constant_volume()).0;
    let mut by_modulus = Vec::new();
    for young_modulus in [8e9, 0.8e9] {
        let mut config = loose_config(ExperimentKind::Undrained);
        config.material.young_modulus = young_modulus;
        by_modulus.push(gaps_to_constant_volume(&shear(&config, loose_sample())));
    }
    let built_in = gaps_to_constant_volume(loose_coupled());
    let report = format!(
        "largest |Δq|, |Δp′| (kPa) and |ε_v| against constant volume (peak {:.2} kPa): \
         E = 80 GPa {:.2}, {:.2}, {:.1e}; 8 GPa {:.2}, {:.2}, {:.1e}; 0.8 GPa {:.2}, {:.2}, {:.1e}",
        q_peak / 1e3,
        built_in.0 / 1e3,
        built_in.1 / 1e3,
        built_in.2,
        by_modulus[0].0 / 1e3,
        by_modulus[0].1 / 1e3,
        by_modulus[0].2,
        by_modulus[1].0 / 1e3,
        by_modulus[1].1 / 1e3,
        by_modulus[1].2
    );
    eprintln!("{report}");
    // Every gap closes as the fluid stiffens, ...
    for (k, name) in [(0, "q"), (1, "p′"), (2, "ε_v")] {
        let gap = |g: (f64, f64, f64)| [g.0, g.1, g.2][k];
        assert!(
            gap(built_in) > gap(by_modulus[0]) && gap(by_modulus[0]) > gap(by_modulus[1]),
            "{name}: {report}"
        );
    }
    // ... and with the fluid 100 times stiffer the coupled run is the constant-volume run
    // to a few per cent of its peak.
    let stiffest = by_modulus[1];
    assert!(stiffest.0 < 0.05 * q_peak, "{report}");
    assert!(stiffest.1 < 2e3, "{report}");
    assert!(stiffest.2 < 1e-4, "{report}");
}

#[test]
fn mode_2_recompaction_leaves_more_floaters_than_the_servo_at_the_same_void_ratio() {
    // Sample D (no floater removed) at 2,000 discs and 100 kPa, tamped twice from the same
    // random assembly (the two preparations run side by side). Measured on 2026-12-23:
    // 153 floaters with the alternating recompaction against 26 with the servo, void
    // ratios 0.238 and 0.240. At 400 discs the two differ less and by seed (seeds 1–4:
    // 27, 45, 27, 29 against 19, 16, 16, 17), too little for a robust test.
    let mut config = small_config(ExperimentKind::Prepare);
    config.sample.particles = 2000;
    config.sample.floater_removal = FloaterRemoval::None;
    let mut servo_config = config.clone();
    servo_config.sample.tamping_recompaction = TampingRecompaction::Servo;
    config.sample.tamping_recompaction = TampingRecompaction::Alternating;
    let (servo, alternating) = std::thread::scope(|scope| {
        let servo = scope.spawn(|| prepare(&servo_config, &Scaling::of(&servo_config)));
        let alternating = prepare(&config, &Scaling::of(&config)).unwrap().1;
        (servo.join().unwrap().unwrap().1, alternating)
    });
    eprintln!(
        "2,000 discs: {} floaters, e = {:.3} alternating; {} floaters, e = {:.3} servo",
        alternating.floaters, alternating.void_ratio, servo.floaters, servo.void_ratio
    );
    assert!(
        alternating.floaters >= 3 * servo.floaters,
        "floaters: {} alternating, {} servo",
        alternating.floaters,
        servo.floaters
    );
    assert!(
        (alternating.void_ratio - servo.void_ratio).abs() < 0.02,
        "e: {} alternating, {} servo",
        alternating.void_ratio,
        servo.void_ratio
    );
    // Both end in equilibrium at σ_c.
    for sample in [&servo, &alternating] {
        let error = (sample.mean_stress - config.sample.confining_stress).abs();
        assert!(error < 0.02 * config.sample.confining_stress, "{sample:?}");
    }
}
