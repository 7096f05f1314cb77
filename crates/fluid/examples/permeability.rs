//! Darcy permeability of the fixed rectangular assembly against the conduit diameter
//! (thesis 3.8.3, fig 3.16): K ∝ d⁴ and the value at the thesis' d = 80 µm.
//!
//! `cargo run --release -p poredem-fluid --example permeability -- [--particles N] [--out DIR]`

#[allow(dead_code)] // each example uses its part of the shared module
mod common;

use std::time::Instant;

use clap::Parser;
use common::assembly::{AssemblySpec, build_assembly};
use common::experiments::{THESIS_DIAMETERS, log_slopes, permeability_sweep};
use common::output::{Args, Chart, Series, Style, write_csv};
use poredem_fluid::FluidParams;

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let args = Args::parse();
    let out = args.out_dir("permeability")?;
    let assembly = build_assembly(&AssemblySpec::new(args.particles, args.seed))?;
    println!("{}", assembly.summary());
    let params = FluidParams::default();
    let clock = Instant::now();
    let points = permeability_sweep(&assembly, &params, &THESIS_DIAMETERS)?;
    let elapsed = clock.elapsed();
    println!(
        "Darcy test: Δp = 1 kPa between the top and bottom pores, t = {} mm, μ = {} Pa·s",
        params.thickness * 1e3,
        params.viscosity
    );
    println!("  d (µm)   Q (m³/s)      K (m/s)       K (cm/s)      κ (m²)        |Q_in − Q_out|/Q");
    for p in &points {
        println!(
            "  {:>6.0}   {:.6e}  {:.6e}  {:.6e}  {:.6e}  {:.1e}",
            p.diameter * 1e6,
            p.inflow,
            p.hydraulic_conductivity,
            p.hydraulic_conductivity * 100.0,
            p.intrinsic_permeability,
            (p.inflow - p.outflow).abs() / p.inflow
        );
    }
    let slopes = log_slopes(&points);
    let worst = slopes.iter().map(|s| (s - 4.0).abs()).fold(0.0, f64::max);
    println!(
        "  d ln K / d ln d between consecutive diameters: {slopes:?} (largest |slope − 4| = {worst:.1e})"
    );
    if let Some(p) = points.iter().find(|p| (p.diameter - 80e-6).abs() < 1e-12) {
        println!(
            "  at d = 80 µm: K = {:.3e} cm/s; the thesis picks 80 µm as giving fine sand, \
             0.001–0.01 cm/s (Das & Sivakugan), from its fig 3.16",
            p.hydraulic_conductivity * 100.0
        );
    }
    println!(
        "  {} steady solves in {:.1} ms (one symbolic factorisation)",
        points.len(),
        elapsed.as_secs_f64() * 1e3
    );

    write_csv(
        &out.join("permeability.csv"),
        &[
            "diameter_m",
            "inflow_m3_per_s",
            "outflow_m3_per_s",
            "hydraulic_conductivity_m_per_s",
            "intrinsic_permeability_m2",
        ],
        points.iter().map(|p| {
            vec![
                p.diameter,
                p.inflow,
                p.outflow,
                p.hydraulic_conductivity,
                p.intrinsic_permeability,
            ]
        }),
    )?;
    let measured: Vec<(f64, f64)> = points
        .iter()
        .map(|p| (p.diameter * 1e6, p.hydraulic_conductivity * 100.0))
        .collect();
    let k80 = points[2].hydraulic_conductivity * 100.0;
    let fourth_power: Vec<(f64, f64)> = (0..=40)
        .map(|i| {
            let d = 16.0 * 20f64.powf(i as f64 / 40.0);
            (d, k80 * (d / 80.0).powi(4))
        })
        .collect();
    let band = |k: f64| vec![(16.0, k), (320.0, k)];
    Chart {
        title: format!(
            "Darcy permeability of {} discs against conduit diameter",
            assembly.particles.len()
        ),
        x_label: "conduit diameter d (µm)".into(),
        y_label: "hydraulic conductivity K (cm/s)".into(),
        x_log: true,
        y_log: true,
        series: vec![
            Series {
                label: "fine sand, lower (0.001 cm/s)".into(),
                points: band(1e-3),
                style: Style::Line,
                colour: 2,
            },
            Series {
                label: "fine sand, upper (0.01 cm/s)".into(),
                points: band(1e-2),
                style: Style::Line,
                colour: 2,
            },
            Series {
                label: "K(80 µm)·(d/80 µm)⁴".into(),
                points: fourth_power,
                style: Style::Line,
                colour: 0,
            },
            Series {
                label: "Darcy test".into(),
                points: measured,
                style: Style::Markers,
                colour: 1,
            },
        ],
    }
    .write(&out.join("permeability.svg"))?;
    println!(
        "wrote {}/permeability.csv and permeability.svg",
        out.display()
    );
    Ok(())
}
