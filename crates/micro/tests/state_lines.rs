//! Ultimate states, state-line fits and the CSL/SSL comparison on runs generated from known
//! lines.

use poredem_micro::{
    Exclusion, LineFit, MicroError, RunSeries, ShearCondition, StateLineConfig, StatePoint,
    fit_state_line, state_lines, ultimate_state,
};

const P_REF: f64 = 1000.0;

/// A known line y = intercept + slope ln(p'/p_ref).
#[derive(Clone, Copy)]
struct Line {
    intercept: f64,
    slope: f64,
}

impl Line {
    fn at(&self, p: f64) -> f64 {
        self.intercept + self.slope * (p / P_REF).ln()
    }
}

/// A run that approaches (p', e, γ) on the given lines and then oscillates about it by ±`wobble`
/// (relative) with exactly zero mean over the last 2 % of strain (ten points there).
fn run(
    name: &str,
    condition: ShearCondition,
    p: f64,
    e_line: Line,
    g_line: Line,
    wobble: f64,
) -> RunSeries {
    let (e, g, q) = (e_line.at(p), g_line.at(p), 0.5 * p);
    let mut points = Vec::new();
    // Approach: 0 to 18 % strain.
    for k in 0..90 {
        let strain = 0.002 * k as f64;
        let approach = (-strain / 0.03).exp();
        points.push(StatePoint {
            axial_strain: strain,
            void_ratio: e + 0.05 * approach,
            mean_effective_stress: p * (1.0 + 0.5 * approach),
            deviatoric_stress: q * (1.0 - approach),
            coordination_number: g - 0.3 * approach,
        });
    }
    // Window [0.18, 0.20]: 10 points at 0.182, ..., 0.200 with alternating signs.
    for k in 1..=10 {
        let sign = if k % 2 == 0 { 1.0 } else { -1.0 };
        let w = 1.0 + sign * wobble;
        points.push(StatePoint {
            axial_strain: 0.18 + 0.002 * k as f64,
            void_ratio: e * w,
            mean_effective_stress: p * w,
            deviatoric_stress: q * w,
            coordination_number: g * w,
        });
    }
    RunSeries {
        name: name.to_string(),
        condition,
        points,
    }
}

const CSL_E: Line = Line {
    intercept: 0.30,
    slope: -0.020,
};
/// Above the CSL and steeper, as the thesis finds (fig 6.17).
const SSL_E: Line = Line {
    intercept: 0.36,
    slope: -0.025,
};
const GAMMA: Line = Line {
    intercept: 2.6,
    slope: 0.15,
};

fn thesis_like_runs(wobble: f64) -> Vec<RunSeries> {
    let mut runs = Vec::new();
    for (k, p) in [100e3, 200e3, 400e3, 800e3].into_iter().enumerate() {
        runs.push(run(
            &format!("D{k}"),
            ShearCondition::Drained,
            p,
            CSL_E,
            GAMMA,
            wobble,
        ));
    }
    for (k, p) in [75e3, 150e3, 300e3, 600e3, 1200e3].into_iter().enumerate() {
        runs.push(run(
            &format!("U{k}"),
            ShearCondition::Undrained,
            p,
            SSL_E,
            GAMMA,
            wobble,
        ));
    }
    runs
}

#[test]
fn ultimate_state_is_the_window_mean_with_its_sample_spread() {
    let wobble = 0.01;
    let r = run("D", ShearCondition::Drained, 2e5, CSL_E, GAMMA, wobble);
    let u = ultimate_state(&r, &StateLineConfig::default()).unwrap();
    assert_eq!(u.points, 10);
    assert!((u.strain_window[0] - 0.18).abs() < 1e-12 && (u.strain_window[1] - 0.20).abs() < 1e-12);
    let e = CSL_E.at(2e5);
    assert!((u.void_ratio.mean - e).abs() < 1e-14);
    assert!((u.mean_effective_stress.mean - 2e5).abs() < 1e-8);
    // Ten values ±w about the mean: sample std = w √(10/9).
    let expected_std = wobble * e * (10.0f64 / 9.0).sqrt();
    assert!((u.void_ratio.std_dev - expected_std).abs() < 1e-14);
    assert!((u.deviatoric_stress.mean - 1e5).abs() < 1e-8);
}

#[test]
fn state_lines_recover_the_lines_the_runs_were_built_on() {
    let report = state_lines(&thesis_like_runs(0.01), &StateLineConfig::default()).unwrap();
    assert_eq!(report.ultimate_states.len(), 9);
    assert!(report.excluded.is_empty());
    let csl = report.critical_state_line.as_ref().unwrap();
    let ssl = report.steady_state_line.as_ref().unwrap();
    assert_eq!((csl.points, ssl.points), (4, 5));
    assert!((csl.e_gamma - 0.30).abs() < 1e-12 && (csl.lambda - 0.020).abs() < 1e-12);
    assert!((ssl.e_gamma - 0.36).abs() < 1e-12 && (ssl.lambda - 0.025).abs() < 1e-12);
    assert!((csl.coordination.slope - 0.15).abs() < 1e-12);
    assert!(csl.void_ratio.rms_residual < 1e-12);
    assert!((csl.void_ratio.r_squared.unwrap() - 1.0).abs() < 1e-12);
    assert_eq!(csl.pressure_span, [100e3, 800e3]);

    let cmp = report.comparison.unwrap();
    // Overlap of [100, 800] and [75, 1200] kPa.
    assert_eq!(cmp.pressure_range, [100e3, 800e3]);
    assert!(!cmp.extrapolated);
    let gap = |p: f64| SSL_E.at(p) - CSL_E.at(p);
    assert!((cmp.void_ratio_gap.at_low_pressure - gap(100e3)).abs() < 1e-12);
    assert!((cmp.void_ratio_gap.at_high_pressure - gap(800e3)).abs() < 1e-12);
    assert!((cmp.void_ratio_gap.mean - gap((100e3f64 * 800e3).sqrt())).abs() < 1e-12);
    assert!(
        cmp.void_ratio_gap.mean > 0.0,
        "steady states lie above the critical states"
    );
    assert!((cmp.lambda_difference - 0.005).abs() < 1e-12);
    assert!((cmp.void_ratio_gap.slope_difference + 0.005).abs() < 1e-12);
    // One γ line for both conditions: no gap at all.
    assert!(cmp.coordination_gap.mean.abs() < 1e-12);
    assert!(cmp.coordination_gap.slope_difference.abs() < 1e-12);
}

#[test]
fn gap_over_scatter_separates_a_real_offset_from_noise() {
    // Scatter the ultimate states about the lines by ±0.002 in e and γ.
    let mut runs = thesis_like_runs(0.0);
    for (k, r) in runs.iter_mut().enumerate() {
        let shift = if k % 2 == 0 { 0.002 } else { -0.002 };
        for p in &mut r.points {
            p.void_ratio += shift;
            p.coordination_number += shift;
        }
    }
    let cmp = state_lines(&runs, &StateLineConfig::default())
        .unwrap()
        .comparison
        .unwrap();
    // e lines 0.027–0.037 apart: many times the scatter; γ lines identical: within it.
    assert!(
        cmp.void_ratio_gap.gap_over_scatter.unwrap() > 5.0,
        "{cmp:?}"
    );
    assert!(
        cmp.coordination_gap.gap_over_scatter.unwrap() < 1.0,
        "{cmp:?}"
    );
}

#[test]
fn liquefied_and_out_of_range_runs_are_excluded_with_their_reason() {
    let mut runs = thesis_like_runs(0.0);
    let mut liquefied = run(
        "liquefied",
        ShearCondition::Undrained,
        1e5,
        SSL_E,
        GAMMA,
        0.0,
    );
    for p in &mut liquefied.points {
        p.mean_effective_stress = 0.0;
    }
    runs.push(liquefied);
    let config = StateLineConfig {
        pressure_range: Some([90e3, 3e6]),
        ..StateLineConfig::default()
    };
    let report = state_lines(&runs, &config).unwrap();
    assert_eq!(report.ultimate_states.len(), 10);
    assert_eq!(
        report.excluded,
        vec![
            (
                "U0".to_string(),
                Exclusion::OutsidePressureRange {
                    mean_effective_stress: 75e3
                }
            ),
            (
                "liquefied".to_string(),
                Exclusion::NonPositivePressure {
                    mean_effective_stress: 0.0
                }
            ),
        ]
    );
    assert_eq!(report.steady_state_line.unwrap().points, 4);
}

#[test]
fn a_different_reference_pressure_moves_e_gamma_along_the_same_line() {
    let runs = thesis_like_runs(0.0);
    let config = StateLineConfig {
        reference_pressure: 1e5,
        ..StateLineConfig::default()
    };
    let csl = state_lines(&runs, &config)
        .unwrap()
        .critical_state_line
        .unwrap();
    assert!((csl.lambda - 0.020).abs() < 1e-12);
    assert!((csl.e_gamma - CSL_E.at(1e5)).abs() < 1e-12);
}

#[test]
fn one_run_per_condition_gives_no_line_and_no_comparison() {
    let runs = [
        run("D", ShearCondition::Drained, 1e5, CSL_E, GAMMA, 0.0),
        run("U1", ShearCondition::Undrained, 1e5, SSL_E, GAMMA, 0.0),
        run("U2", ShearCondition::Undrained, 4e5, SSL_E, GAMMA, 0.0),
    ];
    let report = state_lines(&runs, &StateLineConfig::default()).unwrap();
    assert!(report.critical_state_line.is_none() && report.comparison.is_none());
    assert!(report.steady_state_line.is_some());
    let single = ultimate_state(&runs[0], &StateLineConfig::default()).unwrap();
    assert_eq!(
        fit_state_line(&[single.clone(), single], P_REF),
        Err(MicroError::TooFewStatePoints { found: 2 })
    );
}

#[test]
fn bad_runs_and_settings_are_refused() {
    let config = StateLineConfig::default();
    assert_eq!(state_lines(&[], &config), Err(MicroError::NoRuns));
    let empty = RunSeries {
        name: "E".into(),
        condition: ShearCondition::Drained,
        points: vec![],
    };
    assert_eq!(
        ultimate_state(&empty, &config),
        Err(MicroError::EmptyRun { run: "E".into() })
    );
    let mut nan = run("N", ShearCondition::Drained, 1e5, CSL_E, GAMMA, 0.0);
    nan.points[3].void_ratio = f64::NAN;
    let err = ultimate_state(&nan, &config).unwrap_err();
    assert!(matches!(
        &err,
        MicroError::NonFiniteStatePoint { run, point: 3, field: "void_ratio", .. } if run == "N"
    ));
    let narrow = StateLineConfig {
        strain_window: 0.0,
        ..config
    };
    assert!(matches!(
        ultimate_state(
            &run("W", ShearCondition::Drained, 1e5, CSL_E, GAMMA, 0.0),
            &narrow
        ),
        Err(MicroError::TooFewWindowPoints {
            found: 1,
            required: 2,
            ..
        })
    ));
    for bad in [
        StateLineConfig {
            strain_window: -0.1,
            ..config
        },
        StateLineConfig {
            min_window_points: 0,
            ..config
        },
        StateLineConfig {
            reference_pressure: 0.0,
            ..config
        },
        StateLineConfig {
            pressure_range: Some([2.0, 1.0]),
            ..config
        },
    ] {
        let err = state_lines(&thesis_like_runs(0.0), &bad).unwrap_err();
        assert!(
            matches!(err, MicroError::InvalidStateLineConfig { .. }),
            "{err}"
        );
    }
}

#[test]
fn a_least_squares_line_recovers_an_exact_line_and_its_scatter_gives_the_closed_form() {
    // Peak strength against confining stress, in Pa: q = 0.38 σ − 9 kPa exactly.
    let xs = [100e3, 200e3, 300e3, 400e3];
    let exact: Vec<f64> = xs.iter().map(|&x| 0.38 * x - 9e3).collect();
    let fit = LineFit::least_squares(&xs, &exact).expect("four distinct x");
    assert!((fit.slope - 0.38).abs() < 1e-12, "{}", fit.slope);
    assert!((fit.intercept + 9e3).abs() < 1e-6, "{}", fit.intercept);
    assert!(fit.r_squared.unwrap() > 1.0 - 1e-12);
    // Residuals +d, −d, −d, +d about that line are orthogonal to 1 and to x − x̄
    // (= −1.5, −0.5, 0.5, 1.5 × 100 kPa: d·(−1.5 + 0.5 − 0.5 + 1.5) = 0), so the fit
    // is unchanged and SS_res = 4 d², R² = 1 − 4 d² / Σ(y − ȳ)².
    let d = 2e3;
    let scattered: Vec<f64> = exact
        .iter()
        .zip([d, -d, -d, d])
        .map(|(y, r)| y + r)
        .collect();
    let fit = LineFit::least_squares(&xs, &scattered).unwrap();
    assert!((fit.slope - 0.38).abs() < 1e-12);
    assert!((fit.residual_sum_of_squares - 4.0 * d * d).abs() < 1e-3);
    let mean = scattered.iter().sum::<f64>() / 4.0;
    let ss_tot: f64 = scattered.iter().map(|y| (y - mean).powi(2)).sum();
    let expected_r2 = 1.0 - 4.0 * d * d / ss_tot;
    assert!((fit.r_squared.unwrap() - expected_r2).abs() < 1e-12);
    assert!((fit.at(250e3) - (0.38 * 250e3 - 9e3)).abs() < 1e-6);
    // No line: one distinct x, lengths that differ, a value that is not finite.
    assert!(LineFit::least_squares(&[1.0, 1.0], &[2.0, 3.0]).is_none());
    assert!(LineFit::least_squares(&xs, &exact[..3]).is_none());
    assert!(LineFit::least_squares(&[1.0, 2.0], &[f64::NAN, 3.0]).is_none());
}
