//! Ultimate (critical and steady) states of sheared runs and the state lines through them
//! (thesis ch. 6).
//!
//! From each run's time series the ultimate state is the mean over a final axial-strain
//! window, with its spread. Drained runs give critical states, undrained (or constant-volume)
//! runs steady states. Through each set the crate fits, by least squares (faer),
//!
//! * e = e_Γ − λ ln(p'/p_ref)          (void ratio line)
//! * γ = γ_Γ + λ_γ ln(p'/p_ref)       (coordination line)
//!
//! and compares the critical state line (CSL) with the steady state line (SSL) as the thesis
//! does in 6.4: the gap SSL − CSL over the common range of p', the difference of slopes, and
//! the gap in units of the lines' scatter.
//!
//! Invariants: every reported number is finite; a run whose ultimate p' is not positive (a
//! fully liquefied sample) or lies outside the configured pressure range is listed as excluded
//! with its reason instead of entering a fit.

use serde::{Deserialize, Serialize};

use crate::MicroError;
use crate::lstsq::least_squares;

/// How a run was sheared.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum ShearCondition {
    /// Drained: its ultimate state is a critical state.
    Drained,
    /// Undrained (fluid-coupled or constant volume): its ultimate state is a steady state.
    Undrained,
}

/// One output step of a run.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct StatePoint {
    /// ε_a, compression-positive.
    pub axial_strain: f64,
    /// e.
    pub void_ratio: f64,
    /// p' (Pa).
    pub mean_effective_stress: f64,
    /// q (Pa).
    pub deviatoric_stress: f64,
    /// γ.
    pub coordination_number: f64,
}

/// The time series of one run.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct RunSeries {
    /// A name for reports.
    pub name: String,
    /// Drained or undrained.
    pub condition: ShearCondition,
    /// Output steps, in any order.
    pub points: Vec<StatePoint>,
}

/// Settings for ultimate states and state lines.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct StateLineConfig {
    /// Width of the final axial-strain window: the points with ε_a ≥ max ε_a − width are
    /// averaged. Default 0.02 (the last 2 % of strain). Must be finite and ≥ 0.
    pub strain_window: f64,
    /// Fewest points the window must hold. Default 2; must be ≥ 1.
    pub min_window_points: usize,
    /// p_ref of the semi-logarithmic lines (Pa). Default 1000 (e_Γ is the void ratio at
    /// p' = 1 kPa). Must be finite and > 0.
    pub reference_pressure: f64,
    /// Only ultimate states with p' in [min, max] (Pa) enter the fits (the thesis uses
    /// 75 kPa – 3 MPa). Default: all.
    pub pressure_range: Option<[f64; 2]>,
}

impl Default for StateLineConfig {
    fn default() -> Self {
        Self {
            strain_window: 0.02,
            min_window_points: 2,
            reference_pressure: 1000.0,
            pressure_range: None,
        }
    }
}

impl StateLineConfig {
    fn validate(&self) -> Result<(), MicroError> {
        let bad = |field, value, allowed| {
            Err(MicroError::InvalidStateLineConfig {
                field,
                value,
                allowed,
            })
        };
        if !(self.strain_window.is_finite() && self.strain_window >= 0.0) {
            return bad("strain_window", self.strain_window, "finite and >= 0");
        }
        if self.min_window_points == 0 {
            return bad("min_window_points", 0.0, ">= 1");
        }
        if !(self.reference_pressure.is_finite() && self.reference_pressure > 0.0) {
            return bad(
                "reference_pressure",
                self.reference_pressure,
                "finite and > 0",
            );
        }
        if let Some([lo, hi]) = self.pressure_range {
            if !(lo.is_finite() && lo >= 0.0) {
                return bad(
                    "pressure_range[0]",
                    lo,
                    "finite, >= 0 and <= pressure_range[1]",
                );
            }
            if !(hi.is_finite() && hi >= lo) {
                return bad("pressure_range[1]", hi, "finite and >= pressure_range[0]");
            }
        }
        Ok(())
    }
}

/// Mean and sample standard deviation of a quantity over the final window.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct MeanSpread {
    /// Mean.
    pub mean: f64,
    /// Sample standard deviation (n − 1 in the denominator; 0 for a single point).
    pub std_dev: f64,
}

impl MeanSpread {
    fn of(values: impl Iterator<Item = f64> + Clone) -> Self {
        let (n, sum) = values
            .clone()
            .fold((0usize, 0.0), |(n, s), v| (n + 1, s + v));
        let mean = sum / n as f64;
        let squares: f64 = values.map(|v| (v - mean) * (v - mean)).sum();
        let std_dev = if n > 1 {
            (squares / (n - 1) as f64).sqrt()
        } else {
            0.0
        };
        Self { mean, std_dev }
    }
}

/// The ultimate state of one run.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct UltimateState {
    /// The run's name.
    pub name: String,
    /// Drained (critical state) or undrained (steady state).
    pub condition: ShearCondition,
    /// Axial strain range of the window, [max ε_a − width, max ε_a].
    pub strain_window: [f64; 2],
    /// Points averaged.
    pub points: usize,
    /// e.
    pub void_ratio: MeanSpread,
    /// p' (Pa).
    pub mean_effective_stress: MeanSpread,
    /// q (Pa).
    pub deviatoric_stress: MeanSpread,
    /// γ.
    pub coordination_number: MeanSpread,
}

/// The ultimate state of `run`: means and spreads over its final strain window.
pub fn ultimate_state(
    run: &RunSeries,
    config: &StateLineConfig,
) -> Result<UltimateState, MicroError> {
    config.validate()?;
    if run.points.is_empty() {
        return Err(MicroError::EmptyRun {
            run: run.name.clone(),
        });
    }
    for (point, p) in run.points.iter().enumerate() {
        for (field, value) in [
            ("axial_strain", p.axial_strain),
            ("void_ratio", p.void_ratio),
            ("mean_effective_stress", p.mean_effective_stress),
            ("deviatoric_stress", p.deviatoric_stress),
            ("coordination_number", p.coordination_number),
        ] {
            if !value.is_finite() {
                return Err(MicroError::NonFiniteStatePoint {
                    run: run.name.clone(),
                    point,
                    field,
                    value,
                });
            }
        }
    }
    let to = run
        .points
        .iter()
        .map(|p| p.axial_strain)
        .fold(f64::NEG_INFINITY, f64::max);
    let from = to - config.strain_window;
    let window = run.points.iter().filter(|p| p.axial_strain >= from);
    let points = window.clone().count();
    if points < config.min_window_points {
        return Err(MicroError::TooFewWindowPoints {
            run: run.name.clone(),
            from,
            to,
            found: points,
            required: config.min_window_points,
        });
    }
    Ok(UltimateState {
        name: run.name.clone(),
        condition: run.condition,
        strain_window: [from, to],
        points,
        void_ratio: MeanSpread::of(window.clone().map(|p| p.void_ratio)),
        mean_effective_stress: MeanSpread::of(window.clone().map(|p| p.mean_effective_stress)),
        deviatoric_stress: MeanSpread::of(window.clone().map(|p| p.deviatoric_stress)),
        coordination_number: MeanSpread::of(window.map(|p| p.coordination_number)),
    })
}

/// A straight line y = intercept + slope·x fitted by least squares. The state lines take
/// x = ln(p'/p_ref); [`LineFit::least_squares`] fits any x.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct LineFit {
    /// Value at x = 0 (for a state line, at p' = p_ref).
    pub intercept: f64,
    /// dy/dx (for a state line, dy/d ln p').
    pub slope: f64,
    /// Root-mean-square residual.
    pub rms_residual: f64,
    /// Coefficient of determination; `None` when every y is equal.
    pub r_squared: Option<f64>,
    /// Sum of squared residuals.
    pub residual_sum_of_squares: f64,
}

impl LineFit {
    /// The line's value at `x` (for a state line, x = ln(p'/p_ref)).
    pub fn at(&self, x: f64) -> f64 {
        self.intercept + self.slope * x
    }

    /// The least-squares line through the points (`xs[i]`, `ys[i]`).
    ///
    /// `None` when the slices differ in length, fewer than two points have distinct x
    /// (the design has no full column rank), or a value is not finite.
    pub fn least_squares(xs: &[f64], ys: &[f64]) -> Option<Self> {
        if xs.len() != ys.len() {
            return None;
        }
        let design: Vec<f64> = xs.iter().flat_map(|&x| [1.0, x]).collect();
        let beta = least_squares(&design, 2, ys)?;
        let (intercept, slope) = (beta[0], beta[1]);
        let ss_res: f64 = xs
            .iter()
            .zip(ys)
            .map(|(&x, &y)| (y - intercept - slope * x).powi(2))
            .sum();
        let mean = ys.iter().sum::<f64>() / ys.len() as f64;
        let ss_tot: f64 = ys.iter().map(|y| (y - mean).powi(2)).sum();
        Some(Self {
            intercept,
            slope,
            rms_residual: (ss_res / ys.len() as f64).sqrt(),
            r_squared: (ss_tot > 0.0).then(|| 1.0 - ss_res / ss_tot),
            residual_sum_of_squares: ss_res,
        })
    }
}

/// A state line in the e–ln p' and γ–ln p' planes.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct StateLine {
    /// p_ref (Pa).
    pub reference_pressure: f64,
    /// e_Γ: void ratio at p' = p_ref.
    pub e_gamma: f64,
    /// λ: e = e_Γ − λ ln(p'/p_ref).
    pub lambda: f64,
    /// The void-ratio fit (intercept = e_Γ, slope = −λ).
    pub void_ratio: LineFit,
    /// The coordination fit, γ = intercept + slope·ln(p'/p_ref).
    pub coordination: LineFit,
    /// Ultimate states used.
    pub points: usize,
    /// Smallest and largest p' among them (Pa).
    pub pressure_span: [f64; 2],
}

/// Fits a state line through `states` (all of them, whatever their condition).
///
/// Errors with [`MicroError::TooFewStatePoints`] unless at least two states have distinct
/// p' > 0.
pub fn fit_state_line(
    states: &[UltimateState],
    reference_pressure: f64,
) -> Result<StateLine, MicroError> {
    if !(reference_pressure.is_finite() && reference_pressure > 0.0) {
        return Err(MicroError::InvalidStateLineConfig {
            field: "reference_pressure",
            value: reference_pressure,
            allowed: "finite and > 0",
        });
    }
    let usable: Vec<&UltimateState> = states
        .iter()
        .filter(|s| s.mean_effective_stress.mean > 0.0)
        .collect();
    let too_few = MicroError::TooFewStatePoints {
        found: usable.len(),
    };
    let xs: Vec<f64> = usable
        .iter()
        .map(|s| (s.mean_effective_stress.mean / reference_pressure).ln())
        .collect();
    let es: Vec<f64> = usable.iter().map(|s| s.void_ratio.mean).collect();
    let gs: Vec<f64> = usable.iter().map(|s| s.coordination_number.mean).collect();
    let void_ratio = LineFit::least_squares(&xs, &es).ok_or(too_few.clone())?;
    let coordination = LineFit::least_squares(&xs, &gs).ok_or(too_few)?;
    let pressures = usable.iter().map(|s| s.mean_effective_stress.mean);
    Ok(StateLine {
        reference_pressure,
        e_gamma: void_ratio.intercept,
        lambda: -void_ratio.slope,
        void_ratio,
        coordination,
        points: usable.len(),
        pressure_span: [
            pressures.clone().fold(f64::INFINITY, f64::min),
            pressures.fold(f64::NEG_INFINITY, f64::max),
        ],
    })
}

/// The gap between two lines, steady minus critical, over a range of p'.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct LineGap {
    /// Gap at the lower end of the range.
    pub at_low_pressure: f64,
    /// Gap at the upper end.
    pub at_high_pressure: f64,
    /// Mean gap over the range in ln p' (the gap at its logarithmic centre).
    pub mean: f64,
    /// Slope of SSL minus slope of CSL (per unit ln p').
    pub slope_difference: f64,
    /// |mean gap| over the pooled residual standard deviation of the two fits: well below 1,
    /// the two lines cannot be told apart from their own scatter. `None` without residual
    /// degrees of freedom or scatter.
    pub gap_over_scatter: Option<f64>,
}

impl LineGap {
    fn between(
        critical: &LineFit,
        n_c: usize,
        steady: &LineFit,
        n_s: usize,
        range: [f64; 2],
    ) -> Self {
        let gap = |x: f64| steady.at(x) - critical.at(x);
        let mean = gap(0.5 * (range[0] + range[1]));
        let dof = (n_c + n_s).saturating_sub(4);
        let pooled = ((critical.residual_sum_of_squares + steady.residual_sum_of_squares)
            / dof as f64)
            .sqrt();
        Self {
            at_low_pressure: gap(range[0]),
            at_high_pressure: gap(range[1]),
            mean,
            slope_difference: steady.slope - critical.slope,
            gap_over_scatter: (dof > 0 && pooled > 0.0).then(|| mean.abs() / pooled),
        }
    }
}

/// CSL against SSL (thesis 6.4).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct StateLineComparison {
    /// p' range (Pa) over which the gaps are evaluated: the overlap of the two lines' spans,
    /// or, when they do not overlap, the span of both together.
    pub pressure_range: [f64; 2],
    /// Whether the spans do not overlap, so the gaps extrapolate at least one line.
    pub extrapolated: bool,
    /// e_SSL − e_CSL (the thesis finds it positive: steady states lie slightly above).
    pub void_ratio_gap: LineGap,
    /// λ_SSL − λ_CSL (the thesis finds the SSL somewhat steeper).
    pub lambda_difference: f64,
    /// γ_SSL − γ_CSL (the thesis finds the two nearly merge).
    pub coordination_gap: LineGap,
}

/// Why an ultimate state was left out of the fits.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Exclusion {
    /// p' ≤ 0: the sample carries no effective stress (full liquefaction); ln p' is undefined.
    NonPositivePressure {
        /// The mean p' found (Pa).
        mean_effective_stress: f64,
    },
    /// p' outside `StateLineConfig::pressure_range`.
    OutsidePressureRange {
        /// The mean p' found (Pa).
        mean_effective_stress: f64,
    },
}

/// The outcome of [`state_lines`].
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct StateLineReport {
    /// Every run's ultimate state, in input order.
    pub ultimate_states: Vec<UltimateState>,
    /// Runs left out of the fits, by name, with the reason.
    pub excluded: Vec<(String, Exclusion)>,
    /// Line through the drained runs; `None` with fewer than two usable ones.
    pub critical_state_line: Option<StateLine>,
    /// Line through the undrained runs; `None` with fewer than two usable ones.
    pub steady_state_line: Option<StateLine>,
    /// Present when both lines are.
    pub comparison: Option<StateLineComparison>,
}

/// Ultimate states of all `runs`, the CSL and SSL through them, and their comparison.
///
/// ```
/// use poredem_micro::{RunSeries, ShearCondition, StateLineConfig, StatePoint, state_lines};
///
/// // A run that has settled at (p', e, γ) over its last 2 % of strain.
/// let settled = |name: &str, condition, p: f64, e: f64, gamma: f64| RunSeries {
///     name: name.into(),
///     condition,
///     points: (0..=20)
///         .map(|k| StatePoint {
///             axial_strain: 0.01 * k as f64,
///             void_ratio: e,
///             mean_effective_stress: p,
///             deviatoric_stress: 0.4 * p,
///             coordination_number: gamma,
///         })
///         .collect(),
/// };
/// let runs = [
///     settled("DB", ShearCondition::Drained, 100e3, 0.245, 3.20),
///     settled("DD", ShearCondition::Drained, 400e3, 0.235, 3.35),
///     settled("U1", ShearCondition::Undrained, 150e3, 0.250, 3.25),
///     settled("U4", ShearCondition::Undrained, 600e3, 0.237, 3.40),
/// ];
/// let report = state_lines(&runs, &StateLineConfig::default())?;
/// let csl = report.critical_state_line.as_ref().unwrap();
/// // λ = Δe / Δln p' = 0.010 / ln 4.
/// assert!((csl.lambda - 0.010 / 4f64.ln()).abs() < 1e-12);
/// let cmp = report.comparison.unwrap();
/// assert!(cmp.void_ratio_gap.mean > 0.0); // steady states above critical states
/// # Ok::<(), poredem_micro::MicroError>(())
/// ```
pub fn state_lines(
    runs: &[RunSeries],
    config: &StateLineConfig,
) -> Result<StateLineReport, MicroError> {
    config.validate()?;
    if runs.is_empty() {
        return Err(MicroError::NoRuns);
    }
    let ultimate_states = runs
        .iter()
        .map(|run| ultimate_state(run, config))
        .collect::<Result<Vec<_>, _>>()?;
    let mut excluded = Vec::new();
    let mut usable = |condition: ShearCondition| -> Vec<UltimateState> {
        ultimate_states
            .iter()
            .filter(|s| s.condition == condition)
            .filter(|s| {
                let p = s.mean_effective_stress.mean;
                let reason = if p <= 0.0 {
                    Some(Exclusion::NonPositivePressure {
                        mean_effective_stress: p,
                    })
                } else if config
                    .pressure_range
                    .is_some_and(|[lo, hi]| p < lo || p > hi)
                {
                    Some(Exclusion::OutsidePressureRange {
                        mean_effective_stress: p,
                    })
                } else {
                    None
                };
                if let Some(reason) = reason {
                    excluded.push((s.name.clone(), reason));
                }
                reason.is_none()
            })
            .cloned()
            .collect()
    };
    let drained = usable(ShearCondition::Drained);
    let undrained = usable(ShearCondition::Undrained);
    let p_ref = config.reference_pressure;
    let critical_state_line = fit_state_line(&drained, p_ref).ok();
    let steady_state_line = fit_state_line(&undrained, p_ref).ok();
    let comparison = match (&critical_state_line, &steady_state_line) {
        (Some(csl), Some(ssl)) => Some(compare_state_lines(csl, ssl)),
        _ => None,
    };
    Ok(StateLineReport {
        ultimate_states,
        excluded,
        critical_state_line,
        steady_state_line,
        comparison,
    })
}

/// Compares two state lines over their common range of p'.
pub fn compare_state_lines(csl: &StateLine, ssl: &StateLine) -> StateLineComparison {
    let lo = csl.pressure_span[0].max(ssl.pressure_span[0]);
    let hi = csl.pressure_span[1].min(ssl.pressure_span[1]);
    let extrapolated = lo > hi;
    let pressure_range = if extrapolated {
        [
            csl.pressure_span[0].min(ssl.pressure_span[0]),
            csl.pressure_span[1].max(ssl.pressure_span[1]),
        ]
    } else {
        [lo, hi]
    };
    // Both lines share p_ref only if configured alike; evaluate each in its own x.
    let x = |line: &StateLine, p: f64| (p / line.reference_pressure).ln();
    let shift = |line: &StateLine, fit: &LineFit| LineFit {
        // Re-express the fit in x = ln(p'/p_ref,CSL).
        intercept: fit.at(x(line, csl.reference_pressure)),
        ..*fit
    };
    let range = [x(csl, pressure_range[0]), x(csl, pressure_range[1])];
    let void_ratio_gap = LineGap::between(
        &csl.void_ratio,
        csl.points,
        &shift(ssl, &ssl.void_ratio),
        ssl.points,
        range,
    );
    let coordination_gap = LineGap::between(
        &csl.coordination,
        csl.points,
        &shift(ssl, &ssl.coordination),
        ssl.points,
        range,
    );
    StateLineComparison {
        pressure_range,
        extrapolated,
        void_ratio_gap,
        lambda_difference: ssl.lambda - csl.lambda,
        coordination_gap,
    }
}
