//! Biot–Terzaghi consolidation of the coupled model: a bonded sample in the oedometer, a
//! constant total stress step on the platen, the platen's pores drained, bottom and sides
//! impermeable; prints the scale, ū(z)/u0 against Terzaghi at each time factor and the
//! settlement against `H (Δσ − u0 + u0 U(T_v)) / M`.
//!
//! `cargo run --release -p poredem --example consolidation_bonded [-- PARTICLES [SEED]]`

use poredem::poroelastic::{
    BondedSampleSpec, ConsolidationSettings, bonded_oedometer_sample, consolidation,
};

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let mut args = std::env::args().skip(1);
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
    let settings = ConsolidationSettings::default();
    let result = consolidation(&sample, &settings)?;
    let s = &result.scale;
    println!(
        "M = {:.4} MPa, n = {:.4}, B_f = {:.3e} Pa, S = 1/M + n/B_f = {:.4e} 1/Pa, κ = {:.4e} m², μ = {:.4e} Pa·s, c_v = {:.4e} m²/s, H_d = {:.4e} m, H = {:.4e} m, u0/Δσ = {:.4}",
        s.constrained_modulus / 1e6,
        s.porosity,
        settings.fluid_bulk_modulus,
        s.storage,
        s.permeability,
        s.viscosity,
        s.consolidation_coefficient,
        s.drainage_length,
        s.height,
        s.initial_pressure / s.stress_step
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
    let last = result.profiles.last().ok_or("no profile")?;
    let final_settlement = s.stress_step * s.height / s.constrained_modulus;
    println!(
        "final: settlement {:.4e} m against Δσ H/M = {:.4e} m ({:+.2} %)",
        last.settlement,
        final_settlement,
        100.0 * (last.settlement / final_settlement - 1.0)
    );
    Ok(())
}
