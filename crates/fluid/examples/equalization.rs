//! Pore-pressure equalization in the fixed rectangular assembly (thesis 3.8.2, fig 3.15):
//! pressures drawn uniformly in 0–50 kPa, no drainage; every pore tends to the
//! volume-weighted mean of the initial pressures, which the fluid content conserves.
//!
//! `cargo run --release -p poredem-fluid --example equalization -- [--particles N] [--out DIR]`

#[allow(dead_code)] // each example uses its part of the shared module
mod common;

use std::time::Instant;

use clap::Parser;
use common::assembly::{AssemblySpec, build_assembly};
use common::experiments::equalization;
use common::output::{Args, Chart, Series, Style, write_csv};
use poredem_fluid::FluidParams;

/// Upper end of the random initial pressures (Pa).
const MAX_PRESSURE: f64 = 50e3;
/// First implicit step and end of the run, in T_v; steps grow geometrically between them.
const FIRST_STEP: f64 = 1e-5;
const END: f64 = 2.0;
const STEPS: usize = 300;

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let args = Args::parse();
    let out = args.out_dir("equalization")?;
    let assembly = build_assembly(&AssemblySpec::new(args.particles, args.seed))?;
    println!("{}", assembly.summary());
    let params = FluidParams::default();
    let clock = Instant::now();
    let result = equalization(
        &assembly,
        &params,
        MAX_PRESSURE,
        args.seed,
        FIRST_STEP,
        END,
        STEPS,
    )?;
    let elapsed = clock.elapsed();
    println!(
        "equalization: {} implicit steps to T_v = {END} (c_v = {:.4e} m²/s, H_d = {:.3} mm) in {:.2} s",
        STEPS,
        result.scale.consolidation_coefficient,
        result.scale.drainage_length * 1e3,
        elapsed.as_secs_f64()
    );
    println!(
        "  largest cluster: {} pores ({} pores in other clusters, each tending to its own mean)",
        result.main_cluster, result.other_clusters
    );
    println!(
        "  exact final pressure of the largest cluster (volume-weighted mean of its initial \
         pressures): {:.6} kPa",
        result.exact_mean / 1e3
    );
    let at = |tv: f64| {
        result
            .history
            .iter()
            .find(|s| s.time_factor >= tv)
            .unwrap_or(
                result
                    .history
                    .last()
                    .expect("history has the initial sample"),
            )
    };
    println!("  pore    u(0) kPa   u(0.01)   u(0.1)    u(0.8)    u({END}) kPa");
    for (k, &pore) in result.tracked.iter().enumerate() {
        println!(
            "  {:<6}  {:>8.3}   {:>7.3}   {:>7.3}   {:>7.3}   {:>9.5}",
            pore,
            result.initial[k] / 1e3,
            at(0.01).tracked[k] / 1e3,
            at(0.1).tracked[k] / 1e3,
            at(0.8).tracked[k] / 1e3,
            at(END).tracked[k] / 1e3
        );
    }
    for tv in [0.1, 0.8, END] {
        println!(
            "  largest |u − its cluster's exact mean| over all pores at T_v = {tv}: {:.3e} Pa",
            at(tv).max_deviation
        );
    }
    println!(
        "  largest |Σw − Σw₀|/Σw₀ over the run: {:.1e}; largest relative drift of the volume-weighted mean pressure: {:.1e}",
        result.max_mass_error, result.max_mean_drift
    );

    let mut header = vec!["time_factor".to_string()];
    header.extend(result.tracked.iter().map(|p| format!("u_pore_{p}_pa")));
    header.extend(["max_deviation_pa".into(), "mean_pressure_pa".into()]);
    let header: Vec<&str> = header.iter().map(String::as_str).collect();
    write_csv(
        &out.join("histories.csv"),
        &header,
        result.history.iter().map(|s| {
            let mut row = vec![s.time_factor];
            row.extend(&s.tracked);
            row.extend([s.max_deviation, s.mean_pressure]);
            row
        }),
    )?;
    let mut series: Vec<Series> = result
        .tracked
        .iter()
        .enumerate()
        .map(|(k, &pore)| Series {
            label: format!("pore {pore}"),
            points: result
                .history
                .iter()
                .map(|s| (s.time_factor, s.tracked[k] / 1e3))
                .collect(),
            style: Style::Line,
            colour: k,
        })
        .collect();
    series.push(Series {
        label: "exact mean".into(),
        points: vec![
            (0.0, result.exact_mean / 1e3),
            (END, result.exact_mean / 1e3),
        ],
        style: Style::Line,
        colour: 6,
    });
    Chart {
        title: format!(
            "Equalization in {} discs, no drainage",
            assembly.particles.len()
        ),
        x_label: "time factor T_v".into(),
        y_label: "excess pore pressure u (kPa)".into(),
        x_log: false,
        y_log: false,
        series,
    }
    .write(&out.join("equalization.svg"))?;
    println!(
        "wrote {0}/histories.csv and {0}/equalization.svg",
        out.display()
    );
    Ok(())
}
