//! The thesis' test programs as suites of runs (thesis ch. 4–6, SPEC §7).
//!
//! Owns the list of cases of each suite (which config fields vary), running them in
//! parallel into `<dir>/<case>/`, the comparison figures in `<dir>/plots/`, every suite's
//! case summaries ([`SUMMARY_FILE`]) and three suites' reports: the state lines of
//! `state-lines` ([`STATE_LINES_FILE`]), the peak strength against confining stress of
//! `confining` and `confining-count` ([`PEAK_STRENGTH_FILE`], thesis fig 4.22) and the
//! peaks against conduit diameter of `permeability` ([`PERMEABILITY_FILE`], fig 5.1),
//! beside the record of how the suite was
//! started ([`SUITE_FILE`]), from which a stopped suite continues ([`resume_suite`]). A
//! suite's
//! `--scale` sets the particle count and the final strain, so that it runs in minutes at
//! small scale or at the thesis' 10,000 particles. Cases whose preparation is the same (the
//! `permeability` suite's eight diameters, the two experiments of `cv-vs-coupled`) start
//! from one sample prepared once in `<dir>/prepared-K/`, which gives each the very state
//! its own preparation would have. Invariant: every case is an ordinary run
//! ([`crate::run::run`]) of a config that passed validation, so each case directory is
//! complete on its own and can be re-plotted with `poredem plot` or resumed.

use std::path::{Path, PathBuf};

use rayon::prelude::*;

use crate::DriverError;
use crate::config::{ExperimentKind, FloaterRemoval, Preparation, RunConfig};
use crate::experiment::Row;
use crate::output::plots::{Chart, Series};
use poredem_micro::{
    LineFit, RunSeries, ShearCondition, StateLineConfig, StateLineReport, StatePoint,
};
use serde::{Deserialize, Serialize};

/// The suites, by name.
pub const SUITES: [&str; 6] = [
    "void-ratio",
    "confining",
    "confining-count",
    "cv-vs-coupled",
    "permeability",
    "state-lines",
];

/// The `permeability` suite's cases and conduit diameters (m). I–V are the thesis'
/// (5.2: 320, 160, 80, 32 and 16 µm; III is the diameter of its chapter 4 and of the
/// built-in run). With the thesis' fluid and loading rate the pore flow evens the
/// pressures out far faster than the loading builds them at all five: the loading-to-
/// drainage ratio Π = ε̇H²/c_v stays below 1e-3, and the five give one curve
/// (docs/guide.md). VI–VIII (4, 2 and 1 µm) take Π to about 0.1–20 at 10,000 discs and
/// 0.005–1 at 400, where a narrower conduit gives a higher peak as the thesis' fig 5.1
/// shows. Metres as literals: `80.0 * 1e-6` is not the f64 `80e-6` of the default
/// config, and III must be sample A's undrained test bit for bit.
pub const PERMEABILITY_DIAMETERS: [(&str, f64); 8] = [
    ("I", 320e-6),
    ("II", 160e-6),
    ("III", 80e-6),
    ("IV", 32e-6),
    ("V", 16e-6),
    ("VI", 4e-6),
    ("VII", 2e-6),
    ("VIII", 1e-6),
];

/// The `permeability` case the others' peaks are compared with: the thesis' 80 µm.
pub const PERMEABILITY_REFERENCE: &str = "III";

/// How big the cases of a suite are.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct SuiteScale {
    /// Particles before floater removal.
    pub particles: usize,
    /// Final axial strain.
    pub axial_strain: f64,
}

impl Default for SuiteScale {
    /// Minutes on this machine: 400 particles to 5 %.
    fn default() -> Self {
        Self {
            particles: 400,
            axial_strain: 0.05,
        }
    }
}

/// One case: its name (the sub-directory) and config.
#[derive(Clone, Debug)]
pub struct Case {
    /// Label in plots and the directory name.
    pub name: String,
    /// The config of the run.
    pub config: RunConfig,
}

fn base(template: &RunConfig, scale: SuiteScale, experiment: ExperimentKind) -> RunConfig {
    let mut config = template.clone();
    config.experiment = experiment;
    config.sample.particles = scale.particles;
    config.loading.axial_strain = scale.axial_strain;
    config.output.progress = false;
    config.output.snapshots = 1;
    config
}

/// Confining stresses of the `confining` suite's cases B, E, F and G (kPa); B's is the
/// preparation stress of all four.
const CONFINING_SUITE_KPA: [f64; 4] = [100.0, 200.0, 300.0, 400.0];

/// The fraction of sample D's floaters the `void-ratio` suite's case `C-count` removes:
/// the thesis' table 4.3 lists 1,380 floaters in D and 1,245 in C, so C is D less
/// 135/1,380 = 9.8 % of them. Its own rule (one floater per void) removes 72 % of them at
/// 10,000 discs here, where the floaters sit one or two to a void (docs/guide.md).
pub const THESIS_C_REMOVED_FRACTION: f64 = 0.098;

/// The fraction of the floaters the `confining-count` suite's sample B removes: the
/// thesis' table 4.3 lists 1,380 floaters in sample D and 705 in B, so B is D less
/// 1 − 705/1,380 = 48.9 % of them. The `confining` suite's rule for B (two floaters per
/// void) removes 715 of 778 at 10,000 discs here, which leaves its B nearly sample A
/// (docs/guide.md).
pub const THESIS_B_REMOVED_FRACTION: f64 = 0.489;

/// The cases of suite `name`, each starting from the built-in run's config.
///
/// # Errors
/// [`DriverError::InvalidConfig`] for an unknown suite (listing the known ones) or a
/// case config out of range.
pub fn cases(name: &str, scale: SuiteScale) -> Result<Vec<Case>, DriverError> {
    cases_from(name, scale, &RunConfig::builtin())
}

/// The cases of suite `name`, each starting from `template`: the suite then sets the
/// experiment, the fields it varies, the particle count and the final strain, and keeps
/// every other value (material, fluid, preparation settings, numerics).
///
/// # Errors
/// As [`cases`], plus [`DriverError::InvalidConfig`] naming `sample.file` when the
/// template starts from a prepared sample (each case prepares its own).
pub fn cases_from(
    name: &str,
    scale: SuiteScale,
    template: &RunConfig,
) -> Result<Vec<Case>, DriverError> {
    if !template.sample.file.as_os_str().is_empty() {
        return Err(DriverError::InvalidConfig {
            file: format!("suite {name}"),
            problems: vec![format!(
                "sample.file = {:?}: a suite's template must not name a prepared sample \
                 (allowed: empty; each case prepares its own)",
                template.sample.file
            )],
        });
    }
    let undrained = || base(template, scale, ExperimentKind::Undrained);
    let mut cases = Vec::new();
    match name {
        // Samples A–D: floaters all / two per pore / one per pore / none removed
        // (thesis 4.2, figs 4.2–4.8), and sample C as the thesis' table 4.3 counts it
        // (D's floaters less 9.8 %), which the per-void rule does not give here.
        "void-ratio" => {
            for (label, removal) in [
                ("A", FloaterRemoval::All),
                ("B", FloaterRemoval::TwoPerPore),
                ("C", FloaterRemoval::OnePerPore),
                ("D", FloaterRemoval::None),
                (
                    "C-count",
                    FloaterRemoval::Fraction(THESIS_C_REMOVED_FRACTION),
                ),
            ] {
                let mut config = undrained();
                config.sample.floater_removal = removal;
                cases.push(Case {
                    name: label.into(),
                    config,
                });
            }
        }
        // Sample B at σ_c = 100/200/300/400 kPa (B, E, F, G; figs 4.9–4.15). As in the
        // thesis (4.3.2), E, F and G are sample B prepared at 100 kPa and consolidated.
        // `confining` makes B by its rule (two floaters per void), `confining-count` by
        // the thesis' floater count.
        "confining" | "confining-count" => {
            let removal = if name == "confining" {
                FloaterRemoval::TwoPerPore
            } else {
                FloaterRemoval::Fraction(THESIS_B_REMOVED_FRACTION)
            };
            let stress_ratio = CONFINING_SUITE_KPA[3] / CONFINING_SUITE_KPA[0];
            for (label, kpa) in ["B", "E", "F", "G"].into_iter().zip(CONFINING_SUITE_KPA) {
                let mut config = undrained();
                config.sample.floater_removal = removal;
                // The grains keep their stiffness through the consolidation, so κ falls as
                // σ_c rises. They are made stiff enough that the template's κ holds at the
                // highest σ_c (κ = 4,000 at 100 kPa by default): with κ = 1,000 at 100 kPa
                // (250 at 400 kPa) the consolidated samples compacted, and F and G did
                // not liquefy, where the thesis' physically stiff grains hardly compact
                // and all four liquefy (docs/guide.md). A template with physical
                // stiffness (κ = 0) keeps it.
                config.material.stiffness_number *= stress_ratio;
                config.sample.confining_stress = kpa * 1e3;
                if kpa > CONFINING_SUITE_KPA[0] {
                    config.sample.preparation_stress = CONFINING_SUITE_KPA[0] * 1e3;
                }
                cases.push(Case {
                    name: label.into(),
                    config,
                });
            }
        }
        // Constant volume without fluid against the coupled undrained test on the same
        // sample (figs 4.24–4.29).
        "cv-vs-coupled" => {
            cases.push(Case {
                name: "coupled".into(),
                config: undrained(),
            });
            cases.push(Case {
                name: "constant-volume".into(),
                config: base(template, scale, ExperimentKind::ConstantVolume),
            });
        }
        // Conduit diameters I–V = 320/160/80/32/16 µm (figs 5.1–5.7): closed undrained
        // tests of sample A, as in the thesis (5.2); VI–VIII go below its range, to where
        // the flow no longer keeps up with the loading (see PERMEABILITY_DIAMETERS).
        "permeability" => {
            for (label, diameter) in PERMEABILITY_DIAMETERS {
                let mut config = undrained();
                config.fluid.conduit_diameter = diameter;
                cases.push(Case {
                    name: label.into(),
                    config,
                });
            }
        }
        // The critical state line from drained tests of pluviated samples (D1–D13 style,
        // thesis 6.2) and the steady state line from undrained tests of sample A
        // prepared at 100 kPa and consolidated to higher stresses (U1–U3 of table 6.2; the
        // grains keep their stiffness, so κ falls to 100 at 1,000 kPa),
        // figs 6.17 and 6.19.
        "state-lines" => {
            for kpa in [50.0, 100.0, 200.0, 400.0] {
                let mut config = base(template, scale, ExperimentKind::Drained);
                config.sample.preparation = Preparation::Pluviated;
                config.sample.confining_stress = kpa * 1e3;
                cases.push(Case {
                    name: format!("drained-{kpa:.0}kPa"),
                    config,
                });
            }
            for (label, kpa) in [("A", 100.0), ("U1", 350.0), ("U2", 650.0), ("U3", 1000.0)] {
                let mut config = undrained();
                config.sample.confining_stress = kpa * 1e3;
                if kpa > 100.0 {
                    config.sample.preparation_stress = 100e3;
                }
                cases.push(Case {
                    name: format!("undrained-{label}-{kpa:.0}kPa"),
                    config,
                });
            }
        }
        other => {
            return Err(DriverError::InvalidConfig {
                file: "command line".into(),
                problems: vec![format!(
                    "unknown suite `{other}`; allowed: {}",
                    SUITES.join(", ")
                )],
            });
        }
    }
    for case in &mut cases {
        case.config.output.directory = PathBuf::from(&case.name);
        case.config
            .validate(&format!("suite {name}, case {}", case.name))?;
    }
    Ok(cases)
}

/// What a suite produced: per case, its rows (or the error that stopped it).
pub struct SuiteResult {
    /// Case name and its rows.
    pub cases: Vec<(String, Result<Vec<Row>, String>)>,
    /// Comparison figures and reports written.
    pub files: Vec<String>,
    /// The ultimate states and state lines (suite `state-lines` only).
    pub state_lines: Option<StateLineReport>,
    /// Each case's summary (cases that failed or wrote no row are left out), in suite
    /// order; also in [`SUMMARY_FILE`].
    pub summaries: Vec<CaseSummary>,
    /// The line of peak strength against confining stress through the cases' peaks
    /// (suites `confining` and `confining-count` only).
    pub peak_strength: Option<PeakStrengthReport>,
    /// The peaks against conduit diameter and Π (suite `permeability` only).
    pub permeability: Option<PermeabilityReport>,
}

/// One case's summary: its start, its peak and where it ended, the figures the suite
/// tables of docs/guide.md show (the thesis' fig 4.22 plots the peak against σ_c).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct CaseSummary {
    /// Case name.
    pub name: String,
    /// σ_c (Pa).
    pub confining_stress: f64,
    /// Void ratio of the first row (the sheared sample's e₀).
    pub initial_void_ratio: f64,
    /// Coordination number of the first row (γ₀).
    pub initial_coordination: f64,
    /// The largest deviator stress q of the run (Pa), the first row if several share it.
    pub peak_deviator_stress: f64,
    /// Axial strain at that row.
    pub axial_strain_at_peak: f64,
    /// The largest q over the rows up to [`EARLY_PEAK_STRAIN`] of axial strain (Pa; the
    /// first row if none is that early). A loose sample often peaks there, dips and
    /// hardens again to a later, larger q (docs/guide.md, "The suites at small scale").
    pub early_peak_deviator_stress: f64,
    /// Axial strain at that row.
    pub axial_strain_at_early_peak: f64,
    /// The largest ū (Pa; 0 for a test without fluid).
    pub max_pore_pressure: f64,
    /// The largest ū over σ_c.
    pub max_pore_pressure_ratio: f64,
    /// Axial strain of the last row.
    pub final_axial_strain: f64,
    /// q at the last row (Pa).
    pub final_deviator_stress: f64,
    /// q at the last row over the peak q (how far the sample softened).
    pub final_over_peak: f64,
    /// p′ at the last row (Pa).
    pub final_mean_effective_stress: f64,
    /// e at the last row.
    pub final_void_ratio: f64,
    /// The largest |σ11 − σ_c|/σ_c after 1 % of axial strain (runs that hold σ11, with
    /// that much strain; `RunSummary::lateral_stress_error`).
    pub lateral_stress_error: Option<f64>,
    /// The loading-to-drainage ratio ε̇H²/c_v, the rigid-skeleton lower bound (coupled
    /// runs; `Hydraulics::loading_to_drainage_ratio`).
    pub loading_to_drainage_ratio: Option<f64>,
}

/// A case's rows and its run checks, or why it has none.
type CaseRun = Result<(Vec<Row>, RunChecks), String>;

/// What a case's run summary adds to its rows.
#[derive(Clone, Copy, Debug)]
struct RunChecks {
    lateral_stress_error: Option<f64>,
    loading_to_drainage_ratio: Option<f64>,
}

impl CaseSummary {
    /// The summary of a case at σ_c (Pa) from its rows, without the run summary's checks
    /// (`lateral_stress_error` and `loading_to_drainage_ratio` are `None`); `None` without
    /// rows.
    pub fn of<'a>(name: &str, confining_stress: f64, rows: &'a [Row]) -> Option<Self> {
        let (first, last) = (rows.first()?, rows.last()?);
        let largest_q = |best: &'a Row, r: &'a Row| {
            if r.deviator_stress > best.deviator_stress {
                r
            } else {
                best
            }
        };
        let peak = rows.iter().fold(first, largest_q);
        let early_peak = rows
            .iter()
            // A row is written at the first step past its strain, so the row of 1 %
            // reads a little more (1.0002 % at 400 discs): it counts.
            .take_while(|r| r.axial_strain <= EARLY_PEAK_STRAIN * (1.0 + 1e-3))
            .fold(first, largest_q);
        let max_pore_pressure = rows
            .iter()
            .map(|r| r.pore_pressure)
            .fold(f64::NEG_INFINITY, f64::max);
        Some(Self {
            name: name.to_owned(),
            confining_stress,
            initial_void_ratio: first.void_ratio,
            initial_coordination: first.gamma,
            peak_deviator_stress: peak.deviator_stress,
            axial_strain_at_peak: peak.axial_strain,
            early_peak_deviator_stress: early_peak.deviator_stress,
            axial_strain_at_early_peak: early_peak.axial_strain,
            max_pore_pressure,
            max_pore_pressure_ratio: max_pore_pressure / confining_stress,
            final_axial_strain: last.axial_strain,
            final_deviator_stress: last.deviator_stress,
            final_over_peak: last.deviator_stress / peak.deviator_stress,
            final_mean_effective_stress: last.mean_effective_stress,
            final_void_ratio: last.void_ratio,
            lateral_stress_error: None,
            loading_to_drainage_ratio: None,
        })
    }
}

/// The strain up to which [`CaseSummary`] looks for the early peak: the first 1 %.
pub const EARLY_PEAK_STRAIN: f64 = 0.01;

/// File of every suite's case summaries, in the suite directory.
pub const SUMMARY_FILE: &str = "summary.csv";

/// The columns of [`SUMMARY_FILE`] after `case`, with their units.
const SUMMARY_COLUMNS: [&str; 16] = [
    "confining_stress [Pa]",
    "initial_void_ratio [-]",
    "initial_gamma [-]",
    "peak_q [Pa]",
    "axial_strain_at_peak [-]",
    "early_peak_q [Pa]",
    "axial_strain_at_early_peak [-]",
    "max_pore_pressure [Pa]",
    "max_pore_pressure_ratio [-]",
    "final_axial_strain [-]",
    "final_q [Pa]",
    "final_over_peak_q [-]",
    "final_p_effective [Pa]",
    "final_void_ratio [-]",
    "lateral_stress_error [-]",
    "loading_to_drainage_ratio [-]",
];

/// The summaries as CSV: a header naming each column with its unit, one line per case,
/// numbers in Rust's shortest round-trip form, an empty field for a check a case has not.
fn summary_csv(summaries: &[CaseSummary]) -> String {
    let mut text = format!("case,{}\n", SUMMARY_COLUMNS.join(","));
    for c in summaries {
        let values = [
            c.confining_stress,
            c.initial_void_ratio,
            c.initial_coordination,
            c.peak_deviator_stress,
            c.axial_strain_at_peak,
            c.early_peak_deviator_stress,
            c.axial_strain_at_early_peak,
            c.max_pore_pressure,
            c.max_pore_pressure_ratio,
            c.final_axial_strain,
            c.final_deviator_stress,
            c.final_over_peak,
            c.final_mean_effective_stress,
            c.final_void_ratio,
        ];
        let optional = [c.lateral_stress_error, c.loading_to_drainage_ratio];
        let numbers: Vec<String> = values
            .iter()
            .map(|v| v.to_string())
            .chain(
                optional
                    .iter()
                    .map(|v| v.map_or(String::new(), |v| v.to_string())),
            )
            .collect();
        text.push_str(&format!("{},{}\n", c.name, numbers.join(",")));
    }
    text
}

/// The peaks of the cases and the least-squares line q_peak = intercept + slope·σ_c
/// through them (intercept in Pa, slope dimensionless; the thesis' fig 4.22 has slope
/// 0.38 and R² = 0.99).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct PeakStrengthReport {
    /// The cases with at least one row, in suite order.
    pub cases: Vec<CaseSummary>,
    /// The line, `None` with fewer than two distinct confining stresses.
    pub line: Option<LineFit>,
    /// The same line through the early peaks (the largest q of the first
    /// [`EARLY_PEAK_STRAIN`]), for samples that dip after a first peak and harden again.
    pub early_line: Option<LineFit>,
}

/// File of the peak-strength report of the `confining` suites, in the suite directory.
pub const PEAK_STRENGTH_FILE: &str = "peak_strength.json";

/// The line of peak q against σ_c through the cases' peaks.
pub fn peak_strength_report(cases: &[CaseSummary]) -> PeakStrengthReport {
    let xs: Vec<f64> = cases.iter().map(|p| p.confining_stress).collect();
    let ys: Vec<f64> = cases.iter().map(|p| p.peak_deviator_stress).collect();
    let early: Vec<f64> = cases.iter().map(|p| p.early_peak_deviator_stress).collect();
    PeakStrengthReport {
        line: LineFit::least_squares(&xs, &ys),
        early_line: LineFit::least_squares(&xs, &early),
        cases: cases.to_vec(),
    }
}

/// How a chart reads a peak from a case summary.
type PeakOf = fn(&CaseSummary) -> f64;

/// The two peaks the suite charts draw: the largest q, and the largest q of the first
/// [`EARLY_PEAK_STRAIN`].
const PEAKS: [(&str, PeakOf); 2] = [
    ("peak q", |c| c.peak_deviator_stress),
    ("early peak q (first 1 %)", |c| c.early_peak_deviator_stress),
];

/// Peak q against σ_c (kPa): the cases' peaks and early peaks as points, each with its
/// fitted line over their span.
fn write_peak_strength_chart(
    dir: &Path,
    suite: &str,
    report: &PeakStrengthReport,
) -> Result<Vec<String>, DriverError> {
    let (lo, hi) = report
        .cases
        .iter()
        .fold((f64::INFINITY, f64::NEG_INFINITY), |(lo, hi), c| {
            (lo.min(c.confining_stress), hi.max(c.confining_stress))
        });
    let mut series = Vec::new();
    let lines = [&report.line, &report.early_line];
    for ((what, peak), line) in PEAKS.into_iter().zip(lines) {
        let points = report
            .cases
            .iter()
            .map(|c| (1e-3 * c.confining_stress, 1e-3 * peak(c)))
            .collect();
        series.push(Series::scatter(format!("{what} of each case"), points));
        if let Some(line) = line {
            let fit = match line.r_squared {
                Some(r2) => format!("slope {:.3}, R² = {r2:.3}", line.slope),
                None => format!("slope {:.3}", line.slope),
            };
            series.push(Series::line(
                format!("{what}, least squares: {fit}"),
                [lo, hi]
                    .iter()
                    .map(|&x| (1e-3 * x, 1e-3 * line.at(x)))
                    .collect(),
            ));
        }
    }
    let chart = Chart {
        title: format!("Peak strength against confining stress — suite {suite}"),
        x_label: "σ_c [kPa]".into(),
        y_label: "peak q [kPa]".into(),
        series,
    };
    Ok(crate::run::write_chart(dir, "peak_strength_confining_stress", &chart)?.to_vec())
}

/// One case of the `permeability` suite: its conduit diameter, its summary (which holds
/// Π, the loading-to-drainage ratio) and its peaks over those of
/// [`PERMEABILITY_REFERENCE`].
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct PermeabilityCase {
    /// Conduit diameter d (m).
    pub conduit_diameter: f64,
    /// Peak q over the reference case's (`None` without the reference case).
    pub peak_over_reference: Option<f64>,
    /// Early peak q (the first [`EARLY_PEAK_STRAIN`]) over the reference case's.
    pub early_peak_over_reference: Option<f64>,
    /// The case's summary.
    pub summary: CaseSummary,
}

/// The peaks of the `permeability` suite against conduit diameter and Π (the thesis'
/// fig 5.1 trend: the narrower the conduits, the higher the peak).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct PermeabilityReport {
    /// The case the ratios divide by.
    pub reference: String,
    /// The cases with at least one row, in suite order (widest conduits first).
    pub cases: Vec<PermeabilityCase>,
}

/// File of the `permeability` suite's report, in the suite directory.
pub const PERMEABILITY_FILE: &str = "permeability.json";

/// The report of `cases` (diameter, summary), the ratios taken against the case named
/// [`PERMEABILITY_REFERENCE`].
pub fn permeability_report(cases: &[(f64, CaseSummary)]) -> PermeabilityReport {
    let reference = cases
        .iter()
        .find(|(_, s)| s.name == PERMEABILITY_REFERENCE)
        .map(|(_, s)| s);
    let ratio = |s: &CaseSummary, of: PeakOf| reference.map(|r| of(s) / of(r));
    PermeabilityReport {
        reference: PERMEABILITY_REFERENCE.into(),
        cases: cases
            .iter()
            .map(|(d, s)| PermeabilityCase {
                conduit_diameter: *d,
                peak_over_reference: ratio(s, |c| c.peak_deviator_stress),
                early_peak_over_reference: ratio(s, |c| c.early_peak_deviator_stress),
                summary: s.clone(),
            })
            .collect(),
    }
}

/// Peak and early peak q (kPa) against log₁₀ Π, one point per case that reports Π.
fn write_permeability_chart(
    dir: &Path,
    report: &PermeabilityReport,
) -> Result<Vec<String>, DriverError> {
    let series = PEAKS
        .into_iter()
        .map(|(what, peak)| {
            let points = report
                .cases
                .iter()
                .filter_map(|c| {
                    let pi = c.summary.loading_to_drainage_ratio?;
                    (pi > 0.0).then(|| (pi.log10(), 1e-3 * peak(&c.summary)))
                })
                .collect();
            Series::scatter(format!("{what} of each case"), points)
        })
        .collect();
    let chart = Chart {
        title: "Peak strength against the loading-to-drainage ratio — suite permeability".into(),
        x_label: "log₁₀ Π, Π = (dε_a/dt)·H²/c_v (narrower conduits to the right)".into(),
        y_label: "peak q [kPa]".into(),
        series,
    };
    Ok(crate::run::write_chart(dir, "peak_strength_loading_to_drainage", &chart)?.to_vec())
}

/// Run suite `name` at `scale` into `dir`, cases in parallel.
///
/// # Errors
/// Unknown suite, unwritable directory; a failing case is reported in the result (the
/// others still run) and makes the whole call an error only when every case failed.
pub fn run_suite(name: &str, scale: SuiteScale, dir: &Path) -> Result<SuiteResult, DriverError> {
    run_suite_from(name, scale, &RunConfig::builtin(), dir, false)
}

/// Like [`run_suite`], with every case starting from `template` (see [`cases_from`]).
/// With `progress`, a line on standard error as each shared preparation and each case
/// ends (a suite at the thesis' size runs for tens of minutes).
///
/// # Errors
/// As [`run_suite`] and [`cases_from`].
pub fn run_suite_from(
    name: &str,
    scale: SuiteScale,
    template: &RunConfig,
    dir: &Path,
    progress: bool,
) -> Result<SuiteResult, DriverError> {
    run_suite_with(
        name,
        scale,
        template,
        dir,
        SuiteOptions {
            progress,
            ..SuiteOptions::default()
        },
    )
}

/// How [`run_suite_with`] runs a suite.
#[derive(Clone, Debug, Default, PartialEq, Eq)]
pub struct SuiteOptions {
    /// A line on standard error as each shared preparation and each case ends.
    pub progress: bool,
    /// Continue a stopped suite in its directory: a case (or shared preparation) whose
    /// `run.json` records this very config and a finished run is kept as it is, one that
    /// stopped is resumed from its last checkpoint ([`crate::run::resume`], bit for bit an
    /// uninterrupted run's), and every other one runs afresh. Without it every case runs
    /// afresh.
    pub resume: bool,
    /// Run only these cases, by name, in suite order (empty: every case). Each must be a
    /// case of the suite. The reports then cover these cases alone (the `permeability`
    /// ratios need case III among them).
    pub only: Vec<String>,
}

/// File recording how a suite was run (name, scale, template), in the suite directory:
/// what [`resume_suite`] reads.
pub const SUITE_FILE: &str = "suite.json";

/// What [`SUITE_FILE`] holds.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct SuiteRecord {
    /// Version of the program that started the suite.
    pub version: String,
    /// Suite name.
    pub name: String,
    /// Particles before floater removal, per case.
    pub particles: usize,
    /// Final axial strain, per case.
    pub axial_strain: f64,
    /// The config every case started from.
    pub template: RunConfig,
    /// The cases run, when only some were ([`SuiteOptions::only`]); empty: every case.
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub cases: Vec<String>,
}

/// Continues the suite recorded in `dir` ([`SUITE_FILE`]) with the options of
/// [`SuiteOptions::resume`]; returns its name and result.
///
/// # Errors
/// [`DriverError::Checkpoint`] naming the file when `dir` holds no readable suite
/// record; otherwise as [`run_suite_with`].
pub fn resume_suite(dir: &Path, progress: bool) -> Result<(String, SuiteResult), DriverError> {
    let (record, scale) = read_record(dir)?;
    let result = run_suite_with(
        &record.name,
        scale,
        &record.template,
        dir,
        SuiteOptions {
            progress,
            resume: true,
            only: record.cases.clone(),
        },
    )?;
    Ok((record.name, result))
}

/// Redraws a suite in `dir` (one with [`SUITE_FILE`]) from what its cases wrote, running
/// nothing: each case's figures from its `timeseries.csv` (as
/// [`crate::run::plot_directory`]; a stopped case's rows so far), then the comparison
/// figures, [`SUMMARY_FILE`] and the suite's report. A case with no time series yet is
/// reported as failed, and the others are still drawn. Returns the suite's name and what
/// it drew.
///
/// # Errors
/// [`DriverError::Io`] / [`DriverError::Checkpoint`] for a missing or unreadable
/// [`SUITE_FILE`]; [`DriverError::InvalidConfig`] when no case has a time series.
pub fn plot_suite(dir: &Path, progress: bool) -> Result<(String, SuiteResult), DriverError> {
    let (record, scale) = read_record(dir)?;
    let result = suite_in(
        &record.name,
        scale,
        &record.template,
        dir,
        progress,
        CaseMode::Read,
        &record.cases,
    )?;
    Ok((record.name, result))
}

/// The record of the suite in `dir` and its scale.
fn read_record(dir: &Path) -> Result<(SuiteRecord, SuiteScale), DriverError> {
    let path = dir.join(SUITE_FILE);
    let text = std::fs::read_to_string(&path).map_err(|e| DriverError::io(&path, e))?;
    let record: SuiteRecord = serde_json::from_str(&text).map_err(|e| DriverError::Checkpoint {
        path: path.clone(),
        reason: format!("not a suite record: {e}"),
    })?;
    let scale = SuiteScale {
        particles: record.particles,
        axial_strain: record.axial_strain,
    };
    Ok((record, scale))
}

/// What a case directory holds for a given config.
enum Recorded {
    /// A finished run of that config, with its `run.json`.
    Finished(serde_json::Value),
    /// A run of that config that stopped before its end.
    Stopped,
    /// Nothing usable: no `run.json`, or one of another config.
    Other,
}

fn recorded(dir: &Path, config: &RunConfig) -> Recorded {
    let Ok(text) = std::fs::read_to_string(dir.join("run.json")) else {
        return Recorded::Other;
    };
    let Ok(value) = serde_json::from_str::<serde_json::Value>(&text) else {
        return Recorded::Other;
    };
    let same_file = |a: &Path, b: &Path| {
        a == b
            || matches!(
                (std::fs::canonicalize(a), std::fs::canonicalize(b)),
                (Ok(a), Ok(b)) if a == b
            )
    };
    let Ok(mut recorded) = serde_json::from_value::<RunConfig>(value["config"].clone()) else {
        return Recorded::Other;
    };
    // The shared sample's path is spelled by the suite directory's path: another spelling
    // of the same file is the same config.
    if same_file(&recorded.sample.file, &config.sample.file) {
        recorded.sample.file.clone_from(&config.sample.file);
    }
    if recorded != *config {
        Recorded::Other
    } else if value["finished"] == serde_json::Value::Bool(true) {
        Recorded::Finished(value)
    } else {
        Recorded::Stopped
    }
}

/// How a case's run went, for the progress line and its summary.
struct CaseRunReport {
    how: &'static str,
    steps: u64,
    shearing_seconds: f64,
    checks: RunChecks,
}

/// What a case in `dir` wrote, its figures redrawn from its time series: the steps and
/// checks its `run.json` records (none if it has none yet).
fn read_case(dir: &Path) -> Result<CaseRunReport, DriverError> {
    crate::run::plot_directory(dir)?;
    let value: serde_json::Value = std::fs::read_to_string(dir.join("run.json"))
        .ok()
        .and_then(|text| serde_json::from_str(&text).ok())
        .unwrap_or_default();
    let finished = value["finished"] == serde_json::Value::Bool(true);
    let how = if finished {
        "redrawn"
    } else {
        "redrawn (not finished)"
    };
    Ok(recorded_report(how, &value))
}

/// The report of a case from what its `run.json` (`value`) records.
fn recorded_report(how: &'static str, value: &serde_json::Value) -> CaseRunReport {
    CaseRunReport {
        how,
        steps: value["steps"].as_u64().unwrap_or(0),
        shearing_seconds: value["shearing_seconds"].as_f64().unwrap_or(0.0),
        checks: RunChecks {
            lateral_stress_error: value["lateral_stress_error"]["largest"].as_f64(),
            loading_to_drainage_ratio: value["hydraulics"]["loading_to_drainage_ratio"].as_f64(),
        },
    }
}

/// Runs one case into `dir`, or with `resume` keeps or resumes what `dir` holds of it.
fn run_case(config: &RunConfig, dir: &Path, resume: bool) -> Result<CaseRunReport, DriverError> {
    let from_summary = |how, summary: crate::run::RunSummary| CaseRunReport {
        how,
        steps: summary.steps,
        shearing_seconds: summary.shearing_seconds,
        checks: RunChecks {
            lateral_stress_error: summary.lateral_stress_error.map(|e| e.largest),
            loading_to_drainage_ratio: summary.hydraulics.map(|h| h.loading_to_drainage_ratio),
        },
    };
    if resume {
        match recorded(dir, config) {
            Recorded::Finished(value) => {
                return Ok(recorded_report("kept (finished before)", &value));
            }
            Recorded::Stopped => {
                return crate::run::resume(dir, false).map(|s| from_summary("resumed", s));
            }
            Recorded::Other => {}
        }
    }
    crate::run::run(config, dir, false).map(|s| from_summary("done", s))
}

/// Like [`run_suite_from`], with the options of [`SuiteOptions`]. Writes [`SUITE_FILE`]
/// first.
///
/// # Errors
/// As [`run_suite`] and [`cases_from`].
pub fn run_suite_with(
    name: &str,
    scale: SuiteScale,
    template: &RunConfig,
    dir: &Path,
    options: SuiteOptions,
) -> Result<SuiteResult, DriverError> {
    let mode = if options.resume {
        CaseMode::Resume
    } else {
        CaseMode::Run
    };
    suite_in(
        name,
        scale,
        template,
        dir,
        options.progress,
        mode,
        &options.only,
    )
}

/// The cases of suite `name` named in `only`, in suite order (all of them when `only` is
/// empty).
///
/// # Errors
/// [`DriverError::InvalidConfig`] naming a case the suite does not have, with the cases
/// it has.
fn select_cases(name: &str, cases: Vec<Case>, only: &[String]) -> Result<Vec<Case>, DriverError> {
    if only.is_empty() {
        return Ok(cases);
    }
    let names: Vec<&str> = cases.iter().map(|c| c.name.as_str()).collect();
    let unknown: Vec<String> = only
        .iter()
        .filter(|o| !names.contains(&o.as_str()))
        .map(|o| {
            format!(
                "cases: `{o}` is not a case of suite {name}; allowed: {}",
                names.join(", ")
            )
        })
        .collect();
    if !unknown.is_empty() {
        return Err(DriverError::InvalidConfig {
            file: "command line".into(),
            problems: unknown,
        });
    }
    Ok(cases
        .into_iter()
        .filter(|c| only.contains(&c.name))
        .collect())
}

/// What a suite does with each of its cases.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
enum CaseMode {
    /// Run it afresh.
    Run,
    /// Keep it if finished with the same config, resume it if stopped, else run it.
    Resume,
    /// Read what it wrote and redraw its figures; run nothing.
    Read,
}

/// The suite `name` in `dir`, each case handled as `mode` says, then its comparison
/// figures, summaries and report.
fn suite_in(
    name: &str,
    scale: SuiteScale,
    template: &RunConfig,
    dir: &Path,
    progress: bool,
    mode: CaseMode,
    only: &[String],
) -> Result<SuiteResult, DriverError> {
    let mut cases = select_cases(name, cases_from(name, scale, template)?, only)?;
    crate::output::atomic::ensure_writable_dir(dir).map_err(|e| DriverError::io(dir, e))?;
    let started = std::time::Instant::now();
    let preparation_errors = if mode == CaseMode::Read {
        vec![None; cases.len()]
    } else {
        let record = SuiteRecord {
            version: env!("CARGO_PKG_VERSION").into(),
            name: name.into(),
            particles: scale.particles,
            axial_strain: scale.axial_strain,
            template: template.clone(),
            cases: only.to_vec(),
        };
        crate::run::write_json(dir, SUITE_FILE, &record)?;
        share_preparations(&mut cases, dir, progress, mode == CaseMode::Resume)
    };
    // Each case's rows, and from its run summary the checks its summary reports.
    let runs: Vec<(String, CaseRun)> = cases
        .par_iter()
        .zip(&preparation_errors)
        .map(|(case, preparation_error)| {
            if let Some(error) = preparation_error {
                return (case.name.clone(), Err(error.clone()));
            }
            let case_dir = dir.join(&case.name);
            let result = match mode {
                CaseMode::Read => read_case(&case_dir),
                _ => run_case(&case.config, &case_dir, mode == CaseMode::Resume),
            };
            if progress {
                let elapsed = started.elapsed().as_secs_f64();
                match &result {
                    Ok(report) => eprintln!(
                        "case {} {} at {elapsed:.1} s ({} steps, shearing {:.1} s)",
                        case.name, report.how, report.steps, report.shearing_seconds
                    ),
                    Err(e) => eprintln!("case {} failed at {elapsed:.1} s: {e}", case.name),
                }
            }
            let result = result.map_err(|e| e.to_string()).and_then(|report| {
                crate::run::read_rows(&case_dir.join("timeseries.csv"))
                    .map(|rows| (rows, report.checks))
                    .map_err(|e| e.to_string())
            });
            (case.name.clone(), result)
        })
        .collect();
    let checks: Vec<Option<RunChecks>> = runs
        .iter()
        .map(|(_, r)| r.as_ref().ok().map(|(_, c)| *c))
        .collect();
    let outcomes: Vec<(String, Result<Vec<Row>, String>)> = runs
        .into_iter()
        .map(|(n, r)| (n, r.map(|(rows, _)| rows)))
        .collect();
    if outcomes.iter().all(|(_, r)| r.is_err()) {
        let problems = outcomes
            .iter()
            .map(|(n, r)| {
                format!(
                    "case {n}: {}",
                    r.as_ref().err().cloned().unwrap_or_default()
                )
            })
            .collect();
        return Err(DriverError::InvalidConfig {
            file: format!("suite {name}"),
            problems,
        });
    }
    let plot_dir = dir.join("plots");
    std::fs::create_dir_all(&plot_dir).map_err(|e| DriverError::io(&plot_dir, e))?;
    let ok: Vec<(&str, &[Row])> = outcomes
        .iter()
        .filter_map(|(n, r)| r.as_ref().ok().map(|rows| (n.as_str(), rows.as_slice())))
        .collect();
    let mut files = write_comparison(&plot_dir, name, &ok)?;
    let mut state_lines = None;
    if name == "state-lines" {
        let conditions: Vec<(&str, ShearCondition, &[Row])> = ok
            .iter()
            .filter_map(|&(n, rows)| {
                let case = cases.iter().find(|c| c.name == n)?;
                Some((n, shear_condition(case.config.experiment), rows))
            })
            .collect();
        let report = state_line_report(&conditions, scale.axial_strain)?;
        crate::run::write_json(dir, STATE_LINES_FILE, &report)?;
        files.push(STATE_LINES_FILE.into());
        files.extend(write_state_line_chart(&plot_dir, &report)?);
        state_lines = Some(report);
    }
    let summaries: Vec<CaseSummary> = outcomes
        .iter()
        .zip(&checks)
        .filter_map(|((n, r), checks)| {
            let rows = r.as_ref().ok()?;
            let case = cases.iter().find(|c| &c.name == n)?;
            let mut summary = CaseSummary::of(n, case.config.sample.confining_stress, rows)?;
            if let Some(checks) = checks {
                summary.lateral_stress_error = checks.lateral_stress_error;
                summary.loading_to_drainage_ratio = checks.loading_to_drainage_ratio;
            }
            Some(summary)
        })
        .collect();
    let path = dir.join(SUMMARY_FILE);
    crate::output::atomic::write_atomic(&path, summary_csv(&summaries).as_bytes())
        .map_err(|e| DriverError::io(&path, e))?;
    files.push(SUMMARY_FILE.into());
    let mut peak_strength = None;
    if name == "confining" || name == "confining-count" {
        let report = peak_strength_report(&summaries);
        crate::run::write_json(dir, PEAK_STRENGTH_FILE, &report)?;
        files.push(PEAK_STRENGTH_FILE.into());
        files.extend(write_peak_strength_chart(&plot_dir, name, &report)?);
        peak_strength = Some(report);
    }
    let mut permeability = None;
    if name == "permeability" {
        let cases: Vec<(f64, CaseSummary)> = summaries
            .iter()
            .filter_map(|s| {
                let case = cases.iter().find(|c| c.name == s.name)?;
                Some((case.config.fluid.conduit_diameter, s.clone()))
            })
            .collect();
        let report = permeability_report(&cases);
        crate::run::write_json(dir, PERMEABILITY_FILE, &report)?;
        files.push(PERMEABILITY_FILE.into());
        files.extend(write_permeability_chart(&plot_dir, &report)?);
        permeability = Some(report);
    }
    Ok(SuiteResult {
        cases: outcomes,
        files,
        state_lines,
        summaries,
        peak_strength,
        permeability,
    })
}

/// File of the `state-lines` suite's report, in the suite directory.
pub const STATE_LINES_FILE: &str = "state_lines.json";

/// Ultimate states enter the state-line fits only with p′ in this range (Pa), the
/// thesis' 75 kPa – 3 MPa (6.4): a sample that has nearly liquefied has a steady state
/// whose stress ratio and void ratio the low p′ leaves uncertain. Those outside are
/// listed as excluded, with their p′.
pub const STATE_LINE_PRESSURE_RANGE: [f64; 2] = [75e3, 3e6];

/// Drained runs end at critical states, undrained and constant-volume runs at steady
/// states.
fn shear_condition(experiment: ExperimentKind) -> ShearCondition {
    match experiment {
        ExperimentKind::Drained => ShearCondition::Drained,
        _ => ShearCondition::Undrained,
    }
}

/// The ultimate states of the cases and the critical (drained) and steady (undrained)
/// state lines through them, `e = e_Γ − λ ln(p′/1 kPa)` and `γ = γ_Γ + λ_γ ln(p′/1 kPa)`
/// (`poredem_micro::state_lines`). Each ultimate state is the mean over the last eighth of
/// the suite's final strain (1 % of 8 %, 5 % of 40 %), and only those with p′ in
/// [`STATE_LINE_PRESSURE_RANGE`] enter the fits.
///
/// # Errors
/// [`DriverError::Simulation`] (stage "state lines") when a case has too few rows in its
/// window.
pub fn state_line_report(
    cases: &[(&str, ShearCondition, &[Row])],
    final_strain: f64,
) -> Result<StateLineReport, DriverError> {
    let runs: Vec<RunSeries> = cases
        .iter()
        .map(|&(name, condition, rows)| RunSeries {
            name: name.to_owned(),
            condition,
            points: rows
                .iter()
                .map(|r| StatePoint {
                    axial_strain: r.axial_strain,
                    void_ratio: r.void_ratio,
                    mean_effective_stress: r.mean_effective_stress,
                    deviatoric_stress: r.deviator_stress,
                    coordination_number: r.gamma,
                })
                .collect(),
        })
        .collect();
    let config = StateLineConfig {
        strain_window: final_strain / 8.0,
        min_window_points: 2,
        reference_pressure: 1e3,
        pressure_range: Some(STATE_LINE_PRESSURE_RANGE),
    };
    poredem_micro::state_lines(&runs, &config).map_err(|e| DriverError::Simulation {
        stage: "state lines",
        message: e.to_string(),
    })
}

/// e against ln(p′/1 kPa): the ultimate states as points, the fitted lines over the span
/// of their points.
fn write_state_line_chart(
    dir: &Path,
    report: &StateLineReport,
) -> Result<Vec<String>, DriverError> {
    let ln_kpa = |p: f64| (p / 1e3).ln();
    let mut series = Vec::new();
    let excluded = |name: &str| report.excluded.iter().any(|(n, _)| n == name);
    for (condition, fitted, label) in [
        (ShearCondition::Drained, true, "critical states (drained)"),
        (ShearCondition::Undrained, true, "steady states (undrained)"),
        (
            ShearCondition::Drained,
            false,
            "drained, not fitted (p′ out of range)",
        ),
        (
            ShearCondition::Undrained,
            false,
            "undrained, not fitted (p′ out of range)",
        ),
    ] {
        let points: Vec<(f64, f64)> = report
            .ultimate_states
            .iter()
            .filter(|s| s.condition == condition && excluded(&s.name) != fitted)
            .filter(|s| s.mean_effective_stress.mean > 0.0)
            .map(|s| (ln_kpa(s.mean_effective_stress.mean), s.void_ratio.mean))
            .collect();
        if !points.is_empty() {
            series.push(Series::scatter(label, points));
        }
    }
    for (line, label) in [
        (&report.critical_state_line, "critical state line"),
        (&report.steady_state_line, "steady state line"),
    ] {
        if let Some(line) = line {
            let [lo, hi] = line.pressure_span;
            let at = |p: f64| {
                let x = (p / line.reference_pressure).ln();
                (ln_kpa(p), line.void_ratio.at(x))
            };
            series.push(Series::line(label, vec![at(lo), at(hi)]));
        }
    }
    let chart = Chart {
        title: "Ultimate states and state lines — suite state-lines".into(),
        x_label: "ln(p′ / 1 kPa)".into(),
        y_label: "e [-]".into(),
        series,
    };
    Ok(crate::run::write_chart(dir, "state_lines", &chart)?.to_vec())
}

/// Cases that prepare the same sample: indices into `cases`, grouped by everything the
/// preparation reads (the seed and the `[sample]`, `[material]`, `[loading]` and
/// `[numerics]` tables of the preparation before any consolidation,
/// [`crate::experiment::preparation_config`]), in the order of their first case. Only
/// groups of two or more.
pub fn shared_preparations(cases: &[Case]) -> Vec<Vec<usize>> {
    let key = |c: &RunConfig| {
        let c = crate::experiment::preparation_config(c);
        serde_json::to_string(&(c.seed, &c.sample, &c.material, &c.loading, &c.numerics))
            .unwrap_or_default()
    };
    let mut groups: Vec<(String, Vec<usize>)> = Vec::new();
    for (i, case) in cases.iter().enumerate() {
        let k = key(&case.config);
        match groups.iter_mut().find(|(g, _)| *g == k) {
            Some((_, members)) => members.push(i),
            None => groups.push((k, vec![i])),
        }
    }
    groups
        .into_iter()
        .map(|(_, members)| members)
        .filter(|members| members.len() > 1)
        .collect()
}

/// Prepares each shared sample once, in `dir/prepared-K/` (a `prepare` run: `run.json`,
/// `sample.bin` and the picture of the sample), and points its cases' `sample.file` at
/// it. A case loading the file starts from the very state its own preparation would have
/// made (`sample.file`, docs/driver.md; a case with a preparation stress consolidates the
/// shared sample to its σ_c), so its results are the same bit for bit; only the
/// preparation's wall time is saved. Returns, per case, the error of its group's
/// preparation (`None` where it succeeded or the case prepares its own sample).
fn share_preparations(
    cases: &mut [Case],
    dir: &Path,
    progress: bool,
    resume: bool,
) -> Vec<Option<String>> {
    let groups = shared_preparations(cases);
    let prepared: Vec<Result<PathBuf, String>> = groups
        .par_iter()
        .enumerate()
        .map(|(k, members)| {
            let mut config = crate::experiment::preparation_config(&cases[members[0]].config);
            config.experiment = ExperimentKind::Prepare;
            let name = format!("prepared-{}", k + 1);
            config.output.directory = PathBuf::from(&name);
            let prepared_dir = dir.join(&name);
            let names: Vec<&str> = members.iter().map(|&i| cases[i].name.as_str()).collect();
            let sample_file = prepared_dir.join(crate::experiment::SAMPLE_FILE);
            if resume
                && sample_file.is_file()
                && matches!(recorded(&prepared_dir, &config), Recorded::Finished(_))
            {
                if progress {
                    eprintln!(
                        "{name} for cases {}: kept (finished before)",
                        names.join(", ")
                    );
                }
                return Ok(sample_file);
            }
            config
                .validate(&format!(
                    "suite preparation {name} (cases {})",
                    names.join(", ")
                ))
                .and_then(|()| crate::run::run(&config, &prepared_dir, false))
                .map(|summary| {
                    if progress && let Some(sample) = &summary.sample {
                        eprintln!(
                            "{name} for cases {}: {} particles ({} floaters removed), \
                             e = {:.3}, in {:.1} s",
                            names.join(", "),
                            sample.particles,
                            sample.floaters_removed,
                            sample.void_ratio,
                            summary.preparation_seconds
                        );
                    }
                    prepared_dir.join(crate::experiment::SAMPLE_FILE)
                })
                .map_err(|e| format!("the shared preparation {name} failed: {e}"))
        })
        .collect();
    let mut errors = vec![None; cases.len()];
    for (members, result) in groups.iter().zip(prepared) {
        for &i in members {
            match &result {
                Ok(file) => cases[i].config.sample.file = file.clone(),
                Err(e) => errors[i] = Some(e.clone()),
            }
        }
    }
    errors
}

fn curve(rows: &[Row], f: impl Fn(&Row) -> (f64, f64)) -> Vec<(f64, f64)> {
    rows.iter()
        .map(f)
        .filter(|(x, y)| x.is_finite() && y.is_finite())
        .collect()
}

/// Overlay of every case: q–ε_a, ū–ε_a, stress path, e–p′, γ–ε_a.
fn write_comparison(
    dir: &Path,
    suite: &str,
    cases: &[(&str, &[Row])],
) -> Result<Vec<String>, DriverError> {
    type Pick = fn(&Row) -> (f64, f64);
    let figures: [(&str, &str, &str, &str, Pick); 5] = [
        (
            "q_axial_strain",
            "Deviator stress",
            "axial strain ε_a [%]",
            "q [kPa]",
            |r| (100.0 * r.axial_strain, 1e-3 * r.deviator_stress),
        ),
        (
            "pore_pressure_axial_strain",
            "Excess pore pressure",
            "axial strain ε_a [%]",
            "ū [kPa]",
            |r| (100.0 * r.axial_strain, 1e-3 * r.pore_pressure),
        ),
        (
            "stress_path",
            "Effective stress path",
            "p′ [kPa]",
            "q′ [kPa]",
            |r| {
                (
                    1e-3 * r.mean_effective_stress,
                    1e-3 * r.effective_deviator_stress,
                )
            },
        ),
        (
            "void_ratio_p_effective",
            "State path (critical and steady state lines at the end points)",
            "p′ [kPa]",
            "e [-]",
            |r| (1e-3 * r.mean_effective_stress, r.void_ratio),
        ),
        (
            "gamma_axial_strain",
            "Coordination number",
            "axial strain ε_a [%]",
            "γ [-]",
            |r| (100.0 * r.axial_strain, r.gamma),
        ),
    ];
    let mut files = Vec::new();
    for (stem, title, x, y, pick) in figures {
        let chart = Chart {
            title: format!("{title} — suite {suite}"),
            x_label: x.into(),
            y_label: y.into(),
            series: cases
                .iter()
                .map(|(name, rows)| Series::line(*name, curve(rows, pick)))
                .collect(),
        };
        files.extend(crate::run::write_chart(dir, stem, &chart)?);
    }
    Ok(files)
}

#[cfg(test)]
mod tests {
    use super::*;

    /// 161 rows from 0 to 8 % axial strain, each with the columns `fill` gives for its
    /// strain (the others zero).
    fn rows_to_8_percent(fill: impl Fn(f64) -> Vec<(&'static str, f64)>) -> Vec<Row> {
        let at = |name: &str| {
            crate::experiment::COLUMNS
                .iter()
                .position(|c| c.name == name)
                .unwrap()
        };
        (0..=160)
            .map(|k| {
                let strain = 0.0005 * k as f64;
                let mut v = [0.0; 30];
                v[at("axial_strain")] = strain;
                for (name, value) in fill(strain) {
                    v[at(name)] = value;
                }
                Row::from_values(&v).unwrap()
            })
            .collect()
    }

    /// A run whose rows settle at (p′, e, γ) over the last half of 8 % strain.
    fn settled(p: f64, e: f64, gamma: f64) -> Vec<Row> {
        rows_to_8_percent(|strain| {
            let approach = (1.0 - strain / 0.04).max(0.0);
            vec![
                ("p_effective", p * (1.0 + approach)),
                ("void_ratio", e + 0.01 * approach),
                ("q", 0.3 * p),
                ("gamma", gamma),
            ]
        })
    }

    #[test]
    fn the_state_lines_go_through_the_settled_states_and_a_liquefied_one_is_left_out() {
        let (d1, d2) = (settled(100e3, 0.300, 3.0), settled(400e3, 0.290, 3.2));
        let (u1, u2) = (settled(150e3, 0.310, 3.1), settled(600e3, 0.296, 3.3));
        let liquefied = settled(5e3, 0.356, 2.5);
        let cases: Vec<(&str, ShearCondition, &[Row])> = vec![
            ("D100", ShearCondition::Drained, &d1),
            ("D400", ShearCondition::Drained, &d2),
            ("U1", ShearCondition::Undrained, &u1),
            ("U2", ShearCondition::Undrained, &u2),
            ("A", ShearCondition::Undrained, &liquefied),
        ];
        let report = state_line_report(&cases, 0.08).unwrap();
        let csl = report.critical_state_line.as_ref().unwrap();
        let ssl = report.steady_state_line.as_ref().unwrap();
        // λ = Δe / Δln p′ through two exact points; e_Γ at p′ = 1 kPa.
        assert!((csl.lambda - 0.010 / 4f64.ln()).abs() < 1e-12, "{csl:?}");
        assert!((csl.e_gamma - (0.300 + csl.lambda * 100f64.ln())).abs() < 1e-12);
        assert!((ssl.lambda - 0.014 / 4f64.ln()).abs() < 1e-12, "{ssl:?}");
        assert_eq!(ssl.points, 2, "the liquefied run is not fitted");
        assert_eq!(report.excluded.len(), 1);
        assert_eq!(report.excluded[0].0, "A");
        assert!(report.comparison.unwrap().void_ratio_gap.mean > 0.0);
        // The window is the last eighth of the strain: 1 % of 8 %, where the rows have settled.
        let state = &report.ultimate_states[0];
        assert!((state.strain_window[1] - state.strain_window[0] - 0.01).abs() < 1e-12);
        assert!((state.mean_effective_stress.mean / 100e3 - 1.0).abs() < 1e-12);
    }

    #[test]
    fn cases_that_differ_only_after_their_preparation_share_one() {
        let groups = |name| shared_preparations(&cases(name, SuiteScale::default()).unwrap());
        // The eight diameters and the two experiments of one sample A each share it; samples
        // that differ in floaters or in stress prepare their own.
        assert_eq!(
            groups("permeability"),
            vec![(0..PERMEABILITY_DIAMETERS.len()).collect::<Vec<_>>()]
        );
        assert_eq!(groups("cv-vs-coupled"), vec![vec![0, 1]]);
        assert!(groups("void-ratio").is_empty());
        // B and the samples consolidated from it (E, F, G) share B's preparation; so do
        // sample A and U1–U3 in state-lines, where the drained samples prepare their own.
        assert_eq!(groups("confining"), vec![vec![0, 1, 2, 3]]);
        assert_eq!(groups("confining-count"), vec![vec![0, 1, 2, 3]]);
        assert_eq!(groups("state-lines"), vec![vec![4, 5, 6, 7]]);
    }

    #[test]
    fn confining_count_is_the_confining_suite_with_b_made_by_the_thesis_floater_count() {
        let by_rule = cases("confining", SuiteScale::default()).unwrap();
        let by_count = cases("confining-count", SuiteScale::default()).unwrap();
        assert_eq!(by_rule.len(), by_count.len());
        for (rule, count) in by_rule.iter().zip(&by_count) {
            assert_eq!(rule.name, count.name);
            assert_eq!(
                rule.config.sample.floater_removal,
                FloaterRemoval::TwoPerPore
            );
            assert_eq!(
                count.config.sample.floater_removal,
                FloaterRemoval::Fraction(THESIS_B_REMOVED_FRACTION)
            );
            // Every other field is the same: σ_c, the preparation stress, the grains.
            let mut same = count.config.clone();
            same.sample.floater_removal = FloaterRemoval::TwoPerPore;
            assert_eq!(same, rule.config, "case {}", rule.name);
        }
        // 1 − 705/1,380 of the floaters, to the three digits the constant keeps.
        assert!((THESIS_B_REMOVED_FRACTION - (1.0 - 705.0 / 1380.0)).abs() < 5e-4);
    }

    /// Rows of a test at σ_c whose q rises linearly to `peak` at `peak_strain`, then falls
    /// linearly to `end` at 8 %, with ū rising to `u_max` at the end.
    fn peaked(peak: f64, peak_strain: f64, end: f64, u_max: f64) -> Vec<Row> {
        rows_to_8_percent(|strain| {
            let q = if strain <= peak_strain {
                peak * strain / peak_strain
            } else {
                peak + (end - peak) * (strain - peak_strain) / (0.08 - peak_strain)
            };
            vec![("q", q), ("pore_pressure", u_max * strain / 0.08)]
        })
    }

    #[test]
    fn the_peak_strength_line_goes_through_peaks_linear_in_the_confining_stress() {
        // The thesis' fig 4.22 line, q_peak = 0.38 σ_c − 9 kPa, at σ_c = 100–400 kPa.
        let stresses = [100e3, 200e3, 300e3, 400e3];
        let runs: Vec<Vec<Row>> = stresses
            .iter()
            .zip([0.0075, 0.0080, 0.0100, 0.0095])
            .map(|(&s, strain)| {
                let peak = 0.38 * s - 9e3;
                peaked(peak, strain, 0.1 * peak, 0.95 * s)
            })
            .collect();
        let names = ["B", "E", "F", "G"];
        let summaries: Vec<CaseSummary> = names
            .iter()
            .zip(stresses)
            .zip(&runs)
            .map(|((&n, s), rows)| CaseSummary::of(n, s, rows).unwrap())
            .collect();
        let report = peak_strength_report(&summaries);
        let line = report.line.unwrap();
        assert!((line.slope - 0.38).abs() < 1e-12, "{line:?}");
        assert!((line.intercept + 9e3).abs() < 1e-6, "{line:?}");
        assert!(line.r_squared.unwrap() > 1.0 - 1e-12);
        for (case, (s, strain)) in report
            .cases
            .iter()
            .zip(stresses.iter().zip([0.0075, 0.0080, 0.0100, 0.0095]))
        {
            assert_eq!(case.confining_stress, *s);
            assert!((case.peak_deviator_stress - (0.38 * s - 9e3)).abs() < 1e-6);
            assert!(
                (case.axial_strain_at_peak - strain).abs() < 1e-12,
                "{case:?}"
            );
            assert!((case.final_over_peak - 0.1).abs() < 1e-12);
            assert!((case.max_pore_pressure_ratio - 0.95).abs() < 1e-12);
        }
        // A case without rows has no summary; one case gives no line.
        assert!(CaseSummary::of("empty", 100e3, &[]).is_none());
        let one = peak_strength_report(&summaries[..1]);
        assert_eq!(one.cases.len(), 1);
        assert!(one.line.is_none());
        // The CSV: a header with units, one line per case, values that read back exactly.
        let text = summary_csv(&summaries);
        let lines: Vec<&str> = text.lines().collect();
        assert_eq!(lines.len(), 5);
        assert!(lines[0].starts_with("case,confining_stress [Pa],"));
        assert_eq!(lines[0].split(',').count(), 1 + SUMMARY_COLUMNS.len());
        let g: Vec<&str> = lines[4].split(',').collect();
        assert_eq!(g[0], "G");
        let peak: f64 = g[4].parse().unwrap();
        assert_eq!(peak, summaries[3].peak_deviator_stress);
        // Rows alone carry no run checks: their fields stay empty.
        assert_eq!(&g[15..], ["", ""]);
        // Start and end: the first and the last row.
        assert_eq!(
            summaries[0].final_axial_strain,
            runs[0].last().unwrap().axial_strain
        );
        assert_eq!(summaries[0].initial_void_ratio, runs[0][0].void_ratio);
    }

    /// Rows whose q rises to `early` at 0.5 %, dips to half of it at 1.5 % and rises
    /// again to `late` at 4 %, then stays there; ū rises to `u_max` at the end.
    fn twice_peaked(early: f64, late: f64, u_max: f64) -> Vec<Row> {
        rows_to_8_percent(|strain| {
            let q = if strain <= 0.005 {
                early * strain / 0.005
            } else if strain <= 0.015 {
                early * (1.0 - 0.5 * (strain - 0.005) / 0.01)
            } else if strain <= 0.04 {
                0.5 * early + (late - 0.5 * early) * (strain - 0.015) / 0.025
            } else {
                late
            };
            vec![("q", q), ("pore_pressure", u_max * strain / 0.08)]
        })
    }

    #[test]
    fn the_early_peak_is_the_first_percent_s_and_the_permeability_report_divides_by_iii() {
        // An early peak of 20 kPa at 0.5 %, a dip, then 25 kPa from 4 % on.
        let rows = twice_peaked(20e3, 25e3, 90e3);
        let s = CaseSummary::of("A", 100e3, &rows).unwrap();
        assert!((s.early_peak_deviator_stress - 20e3).abs() < 1e-9, "{s:?}");
        assert!((s.axial_strain_at_early_peak - 0.005).abs() < 1e-12);
        assert!((s.peak_deviator_stress - 25e3).abs() < 1e-9);
        assert!(
            (s.axial_strain_at_peak - 0.04).abs() < 1e-12,
            "the first of the ties"
        );
        // A sample that rises through the first 1 % has its early peak at the 1 % row,
        // also when that row's strain reads a little more.
        let mut rising = peaked(30e3, 0.03, 10e3, 50e3);
        for row in &mut rising {
            row.axial_strain *= 1.0002;
        }
        let s = CaseSummary::of("D", 100e3, &rising).unwrap();
        assert!(
            (s.axial_strain_at_early_peak - 0.010002).abs() < 1e-12,
            "{s:?}"
        );
        assert!((s.early_peak_deviator_stress - 10e3).abs() < 1e-6);
        // The confining report fits both lines: early peaks 0.2 σ_c, late ones 0.3 σ_c.
        let summaries: Vec<CaseSummary> = [100e3, 200e3, 300e3]
            .iter()
            .map(|&sc| CaseSummary::of("c", sc, &twice_peaked(0.2 * sc, 0.3 * sc, sc)).unwrap())
            .collect();
        let report = peak_strength_report(&summaries);
        assert!((report.line.unwrap().slope - 0.3).abs() < 1e-12);
        assert!((report.early_line.unwrap().slope - 0.2).abs() < 1e-12);
        // Permeability: peaks that rise as d falls, divided by case III's.
        let cases: Vec<(f64, CaseSummary)> = PERMEABILITY_DIAMETERS
            .iter()
            .enumerate()
            .map(|(k, &(name, d))| {
                let early = 20e3 * (1.0 + 0.1 * k as f64);
                let mut s =
                    CaseSummary::of(name, 100e3, &twice_peaked(early, 1.2 * early, 9e4)).unwrap();
                s.loading_to_drainage_ratio = Some(1e-9 * (80e-6 / d).powi(4));
                (d, s)
            })
            .collect();
        let report = permeability_report(&cases);
        assert_eq!(report.reference, "III");
        assert_eq!(report.cases.len(), PERMEABILITY_DIAMETERS.len());
        for (k, c) in report.cases.iter().enumerate() {
            let expected = (1.0 + 0.1 * k as f64) / 1.2;
            assert!((c.peak_over_reference.unwrap() - expected).abs() < 1e-12);
            assert!((c.early_peak_over_reference.unwrap() - expected).abs() < 1e-12);
            assert_eq!(c.conduit_diameter, PERMEABILITY_DIAMETERS[k].1);
        }
        // Without case III there is nothing to divide by.
        let without: Vec<(f64, CaseSummary)> = cases
            .iter()
            .filter(|(_, s)| s.name != "III")
            .cloned()
            .collect();
        let report = permeability_report(&without);
        assert!(report.cases.iter().all(|c| c.peak_over_reference.is_none()));
        // The chart draws a point per case with Π, on log₁₀ Π.
        let dir = std::env::temp_dir().join(format!("poredem-perm-chart-{}", std::process::id()));
        let plots = dir.join("plots");
        std::fs::create_dir_all(&plots).unwrap();
        let files = write_permeability_chart(&plots, &permeability_report(&cases)).unwrap();
        assert_eq!(files.len(), 2);
        for f in &files {
            assert!(std::fs::metadata(dir.join(f)).unwrap().len() > 0, "{f}");
        }
        std::fs::remove_dir_all(&dir).unwrap();
    }

    #[test]
    fn a_selection_keeps_the_named_cases_in_suite_order_and_names_an_unknown_one() {
        let all = || cases("permeability", SuiteScale::default()).unwrap();
        let names = |cases: &[Case]| cases.iter().map(|c| c.name.clone()).collect::<Vec<_>>();
        assert_eq!(
            names(&select_cases("permeability", all(), &[]).unwrap()),
            names(&all())
        );
        let only = ["VIII".to_owned(), "III".to_owned()];
        let picked = select_cases("permeability", all(), &only).unwrap();
        assert_eq!(names(&picked), ["III", "VIII"]);
        // The picked cases are the suite's own, config and all.
        assert_eq!(picked[1].config, all()[7].config);
        let error = select_cases("permeability", all(), &["IX".to_owned()])
            .unwrap_err()
            .to_string();
        assert!(
            error.contains("`IX`") && error.contains("permeability") && error.contains("VIII"),
            "{error}"
        );
    }

    #[test]
    fn every_suite_has_valid_distinct_cases_and_an_unknown_one_is_named() {
        for name in SUITES {
            let cases = cases(name, SuiteScale::default()).unwrap();
            assert!(cases.len() >= 2, "{name}");
            let mut names: Vec<&str> = cases.iter().map(|c| c.name.as_str()).collect();
            names.sort_unstable();
            names.dedup();
            assert_eq!(names.len(), cases.len(), "{name}: duplicate case names");
        }
        let diameters: Vec<f64> = cases("permeability", SuiteScale::default())
            .unwrap()
            .iter()
            .map(|c| c.config.fluid.conduit_diameter)
            .collect();
        assert_eq!(
            diameters,
            [320e-6, 160e-6, 80e-6, 32e-6, 16e-6, 4e-6, 2e-6, 1e-6]
        );
        // Test III is the default undrained test of sample A, bit for bit.
        assert_eq!(
            diameters[2].to_bits(),
            RunConfig::builtin().fluid.conduit_diameter.to_bits()
        );
        // A template's values reach every case; the suite's own fields override it.
        let mut template = RunConfig::builtin();
        template.sample.tamping_recompaction = crate::config::TampingRecompaction::Servo;
        template.material.friction = 0.3;
        template.sample.floater_removal = FloaterRemoval::None;
        for case in cases_from("void-ratio", SuiteScale::default(), &template).unwrap() {
            let c = &case.config;
            assert_eq!(
                c.sample.tamping_recompaction,
                crate::config::TampingRecompaction::Servo
            );
            assert_eq!(c.material.friction, 0.3);
            assert_eq!(c.sample.particles, SuiteScale::default().particles);
            c.validate("case").unwrap();
        }
        let removals: Vec<FloaterRemoval> =
            cases_from("void-ratio", SuiteScale::default(), &template)
                .unwrap()
                .iter()
                .map(|c| c.config.sample.floater_removal)
                .collect();
        assert_eq!(
            removals,
            [
                FloaterRemoval::All,
                FloaterRemoval::TwoPerPore,
                FloaterRemoval::OnePerPore,
                FloaterRemoval::None,
                FloaterRemoval::Fraction(THESIS_C_REMOVED_FRACTION),
            ]
        );
        // The confining suite's grains: the template's κ at the highest σ_c, the same
        // grains (κ at the 100 kPa preparation stress) in every case.
        let confining = cases("confining", SuiteScale::default()).unwrap();
        let builtin = RunConfig::builtin();
        for case in &confining {
            let c = &case.config;
            assert_eq!(
                c.material.stiffness_number,
                4.0 * builtin.material.stiffness_number
            );
            let scaling = crate::scaling::Scaling::of(c);
            let expected =
                4.0 * builtin.material.stiffness_number * 100e3 / c.sample.confining_stress;
            assert!((scaling.stiffness_number / expected - 1.0).abs() < 1e-12);
        }
        let highest = &confining[3].config;
        assert_eq!(highest.sample.confining_stress, 400e3);
        let kappa = crate::scaling::Scaling::of(highest).stiffness_number;
        assert!((kappa / builtin.material.stiffness_number - 1.0).abs() < 1e-12);
        template.sample.file = "prepared/sample.bin".into();
        let error = cases_from("void-ratio", SuiteScale::default(), &template)
            .unwrap_err()
            .to_string();
        assert!(error.contains("sample.file"), "{error}");
        let error = cases("void-ratios", SuiteScale::default())
            .unwrap_err()
            .to_string();
        assert!(
            error.contains("void-ratio") && error.contains("void-ratios"),
            "{error}"
        );
    }
}
