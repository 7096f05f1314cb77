//! Pore-pressure dissipation in the fixed rectangular assembly against Terzaghi's
//! one-dimensional consolidation (thesis 3.8.1, fig 3.14): u0 = 50 kPa in every pore, the
//! pores against the top and bottom walls drained (u = 0).
//!
//! `cargo run --release -p poredem-fluid --example consolidation -- [--particles N] [--out DIR]`

#[allow(dead_code)] // each example uses its part of the shared module
mod common;

use std::time::Instant;

use clap::Parser;
use common::assembly::{AssemblySpec, build_assembly};
use common::experiments::consolidation;
use common::output::{Args, Chart, Series, Style, write_csv};
use poredem_fluid::FluidParams;
use poredem_fluid::terzaghi::terzaghi_excess_pressure;

/// Initial excess pore pressure (Pa), thesis 3.8.1.
const INITIAL: f64 = 50e3;
/// Time factors of the comparison.
const TIME_FACTORS: [f64; 5] = [0.05, 0.1, 0.2, 0.5, 0.8];
/// Implicit Euler step in T_v.
const STEP: f64 = 1e-3;
/// Height bins of the profiles.
const BINS: usize = 20;

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let args = Args::parse();
    let out = args.out_dir("consolidation")?;
    let assembly = build_assembly(&AssemblySpec::new(args.particles, args.seed))?;
    println!("{}", assembly.summary());
    let params = FluidParams::default();
    let clock = Instant::now();
    let result = consolidation(&assembly, &params, INITIAL, &TIME_FACTORS, STEP, BINS)?;
    let elapsed = clock.elapsed();
    let s = &result.scale;
    println!(
        "time scale: κ = {:.4e} m² (K = {:.4e} m/s at d = 80 µm), porosity n = {:.4}, \
         c_v = κ B_f/(μ n) = {:.4e} m²/s, H_d = {:.3} mm, T_v = 1 at t = {:.4e} s",
        s.permeability,
        s.hydraulic_conductivity,
        s.porosity,
        s.consolidation_coefficient,
        s.drainage_length * 1e3,
        s.time_of(1.0)
    );
    println!(
        "consolidation: u0 = {} kPa, {} drained pores, {} undrained pores outside [0, 2H_d] and {} in sealed clusters left out, \
         {} implicit steps of ΔT_v = {STEP} in {:.2} s, |Σw + outflow − Σw₀|/Σw₀ = {:.1e}",
        INITIAL / 1e3,
        result.drained,
        result.outside,
        result.sealed,
        result.steps,
        elapsed.as_secs_f64(),
        result.mass_balance_error
    );
    println!(
        "  T_v    max |ū_bin − u_T|/u0   rms |u − u_T|/u0 per pore   U simulated   U Terzaghi"
    );
    for p in &result.profiles {
        println!(
            "  {:<5}  {:>10.3} %             {:>10.3} %                 {:.4}        {:.4}",
            p.time_factor,
            100.0 * p.max_bin_error,
            100.0 * p.rms_pore_error,
            p.degree_simulated,
            p.degree_terzaghi
        );
    }

    write_csv(
        &out.join("profiles.csv"),
        &[
            "time_factor",
            "z_m",
            "pores",
            "u_simulated_pa",
            "u_terzaghi_pa",
        ],
        result.profiles.iter().flat_map(|p| {
            p.bins
                .iter()
                .map(move |b| vec![p.time_factor, b.z, b.count as f64, b.simulated, b.terzaghi])
        }),
    )?;
    write_csv(
        &out.join("pores.csv"),
        &["time_factor", "z_m", "u_pa"],
        result
            .profiles
            .iter()
            .flat_map(|p| p.pores.iter().map(move |&(z, u)| vec![p.time_factor, z, u])),
    )?;
    let hd = s.drainage_length;
    let mut series = Vec::new();
    for (k, p) in result.profiles.iter().enumerate() {
        // Every pore would be tens of thousands of dots; every fourth shows the scatter.
        series.push(Series {
            label: String::new(),
            points: p
                .pores
                .iter()
                .step_by(4)
                .map(|&(z, u)| (u / 1e3, z * 1e3))
                .collect(),
            style: Style::Dots,
            colour: k,
        });
        series.push(Series {
            label: format!("binned pores, T_v = {}", p.time_factor),
            points: p
                .bins
                .iter()
                .map(|b| (b.simulated / 1e3, b.z * 1e3))
                .collect(),
            style: Style::Markers,
            colour: k,
        });
        let curve: Result<Vec<(f64, f64)>, _> = (0..=200)
            .map(|i| {
                let z = 2.0 * hd * i as f64 / 200.0;
                terzaghi_excess_pressure(INITIAL, z, hd, p.time_factor).map(|u| (u / 1e3, z * 1e3))
            })
            .collect();
        series.push(Series {
            label: format!("Terzaghi, T_v = {}", p.time_factor),
            points: curve?,
            style: Style::Line,
            colour: k,
        });
    }
    Chart {
        title: format!(
            "Consolidation of {} discs, drained top and bottom",
            assembly.particles.len()
        ),
        x_label: "excess pore pressure u (kPa)".into(),
        y_label: "height above the bottom drained pores z (mm)".into(),
        x_log: false,
        y_log: false,
        series,
    }
    .write(&out.join("consolidation.svg"))?;
    println!(
        "wrote {0}/profiles.csv, {0}/pores.csv and {0}/consolidation.svg",
        out.display()
    );
    Ok(())
}
