//! Biot–Terzaghi consolidation of the coupled model: a bonded sample in the oedometer, a
//! constant total stress step on the platen, the platen's pores drained, bottom and sides
//! impermeable; prints the scale, ū(z)/u0 against Terzaghi at each time factor and the
//! settlement against `H (Δσ − u0 + u0 U(T_v)) / M`, then the settlement at the drained
//! end state against `Δσ H/M`.
//!
//! Writes `consolidation_profiles.png`/`.svg` (ū/u0 against depth at each T_v, with the
//! series) and `consolidation_settlement.png`/`.svg` (settlement against T_v, with
//! Terzaghi's) to `--out DIR` (default `target/examples/consolidation_bonded`).
//!
//! `cargo run --release -p poredem --example consolidation_bonded [-- [--out DIR]
//! [--consolidation-time SECONDS] [PARTICLES [SEED]]]`: `--consolidation-time` is the
//! wanted `H_d²/c_v` (default 0.05 s; the test uses 0.01 s).

mod common;

use poredem::output::plots::{Chart, Series};
use poredem::poroelastic::{
    BondedSampleSpec, ConsolidationSettings, bonded_oedometer_sample, consolidation,
};

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let arguments = common::arguments("target/examples/consolidation_bonded")?;
    arguments.only(&["consolidation-time"])?;
    let out = arguments.out.clone();
    let mut settings = ConsolidationSettings::default();
    if let Some(t) = arguments.option("consolidation-time")? {
        settings.consolidation_time = t;
    }
    let mut args = arguments.positional.into_iter();
    let mut spec = BondedSampleSpec {
        seed: 5,
        ..BondedSampleSpec::default()
    };
    if let Some(n) = args.next() {
        spec.particles = n.parse()?;
    }
    if let Some(s) = args.next() {
        spec.seed = s.parse()?;
    }
    let started = std::time::Instant::now();
    let sample = bonded_oedometer_sample(&spec, 1.5)?;
    println!(
        "{} discs, κ = {}, σ = {} kPa, {} bonds  [{:.1} s]",
        spec.particles,
        spec.stiffness_number,
        spec.stress / 1e3,
        sample.contacts().len(),
        started.elapsed().as_secs_f64()
    );
    let result = consolidation(&sample, &settings)?;
    let s = &result.scale;
    println!(
        "M = {:.4} MPa, n = {:.4}, B_f = {:.3e} Pa, S = 1/M + n/B_f = {:.4e} 1/Pa, κ = {:.4e} m², μ = {:.4e} Pa·s, c_v = {:.4e} m²/s, H_d = {:.4e} m, H = {:.4e} m, u0/Δσ = {:.4} measured undrained ({} steps), {:.4} continuum",
        s.constrained_modulus / 1e6,
        s.porosity,
        settings.fluid_bulk_modulus,
        s.storage,
        s.permeability,
        s.viscosity,
        s.consolidation_coefficient,
        s.drainage_length,
        s.height,
        s.initial_pressure / s.stress_step,
        s.undrained_steps,
        s.continuum_initial_pressure / s.stress_step
    );
    println!(
        "servo ramp: T_v = {:.2e}; {} coupled steps; largest fluid balance error {:.1e}  [{:.1} s]",
        result.ramp_time_factor,
        result.steps,
        result.fluid_balance_error,
        started.elapsed().as_secs_f64()
    );
    for p in &result.profiles {
        println!(
            "T_v = {:.4}: settlement {:.4e} m, Terzaghi {:.4e} m ({:+.2} %); largest |ū − u_T|/u0 = {:.4}",
            p.time_factor,
            p.settlement,
            p.terzaghi_settlement,
            100.0 * (p.settlement / p.terzaghi_settlement - 1.0),
            p.worst_pressure_error()
        );
        println!("  | z/H_d | ū/u0 | Terzaghi |");
        for ((z, m), t) in p.depth.iter().zip(&p.measured).zip(&p.terzaghi) {
            println!("  | {z:.3} | {m:.4} | {t:.4} |");
        }
    }
    let final_settlement = s.stress_step * s.height / s.constrained_modulus;
    println!(
        "final (conductances ×{} after T_v = {}, {} steps to ū = {:.1e} u0): settlement {:.4e} m against Δσ H/M = {:.4e} m ({:+.2} %)  [{:.1} s]",
        settings.tail_conductance_factor,
        settings.time_factors.last().copied().unwrap_or(f64::NAN),
        result.tail_steps,
        result.final_mean_pressure / s.initial_pressure,
        result.final_settlement,
        final_settlement,
        100.0 * (result.final_settlement / final_settlement - 1.0),
        started.elapsed().as_secs_f64()
    );
    std::fs::create_dir_all(&out)?;
    let mut profiles = Vec::new();
    for p in &result.profiles {
        // The series through the bins' own depths, and finely in between.
        let curve: Vec<(f64, f64)> = (0..=100)
            .map(|k| {
                let depth = f64::from(k) / 100.0;
                let u = poredem_fluid::terzaghi::terzaghi_excess_pressure(
                    1.0,
                    depth,
                    1.0,
                    p.time_factor,
                )
                .unwrap_or(f64::NAN);
                (u, depth)
            })
            .collect();
        profiles.push(Series::line(
            format!("Terzaghi T_v = {:.2}", p.time_factor),
            curve,
        ));
        profiles.push(Series::scatter(
            format!("measured T_v = {:.2}", p.time_factor),
            p.measured
                .iter()
                .copied()
                .zip(p.depth.iter().copied())
                .collect(),
        ));
    }
    Chart {
        title: format!(
            "Bonded oedometer ({} discs): ū/u0 against depth below the drained platen",
            spec.particles
        ),
        x_label: "ū / u0 (u0 measured undrained)".into(),
        y_label: "depth / H_d".into(),
        series: profiles,
    }
    .write(&out, "consolidation_profiles")?;
    let micro = 1e6;
    let end = settings.time_factors.last().copied().unwrap_or(1.0);
    Chart {
        title: "Bonded oedometer: settlement against time factor".into(),
        x_label: "T_v = c_v t / H_d²".into(),
        y_label: "settlement (µm)".into(),
        series: vec![
            Series::line(
                "Terzaghi H (Δσ − u0 + u0 U(T_v)) / M",
                result
                    .series
                    .iter()
                    .map(|r| (r.time_factor, r.terzaghi_settlement * micro))
                    .collect(),
            ),
            Series::scatter(
                "measured",
                result
                    .series
                    .iter()
                    .step_by(50)
                    .map(|r| (r.time_factor, r.settlement * micro))
                    .collect(),
            ),
            Series::line(
                "Δσ H/M",
                vec![
                    (0.0, final_settlement * micro),
                    (end, final_settlement * micro),
                ],
            ),
            Series::line(
                "measured at the drained end state",
                vec![
                    (0.9 * end, result.final_settlement * micro),
                    (end, result.final_settlement * micro),
                ],
            ),
        ],
    }
    .write(&out, "consolidation_settlement")?;
    println!("wrote {}", out.display());
    Ok(())
}
