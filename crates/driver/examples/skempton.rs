//! Skempton's B of the coupled model: a bonded ring sample, undrained, an isotropic
//! total-stress step under mode 1, for a sweep of fluid bulk moduli chosen so that the
//! 2D prediction `B = (B_f/n)/(K_s + B_f/n)` spans 0.2–0.99; prints the table.
//!
//! `cargo run --release -p poredem --example skempton [-- PARTICLES [SEED]]`

use poredem::poroelastic::{
    BondedSampleSpec, bonded_ring_sample, drained_bulk_modulus, fluid_bulk_modulus_for,
    ring_porosity, skempton_point,
};

/// Relative size of the stress steps (drained and undrained).
const STEP: f64 = 0.01;

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let mut args = std::env::args().skip(1);
    let mut spec = BondedSampleSpec::default();
    if let Some(n) = args.next() {
        spec.particles = n.parse()?;
    }
    if let Some(s) = args.next() {
        spec.seed = s.parse()?;
    }
    let started = std::time::Instant::now();
    let sample = bonded_ring_sample(&spec)?;
    let bulk = drained_bulk_modulus(&sample, spec.stress, STEP)?;
    let porosity = ring_porosity(&sample)?;
    println!(
        "{} discs, κ = {}, p = {} kPa, {} bonds: K_s = {:.4} MPa (drained +{} % step), n = {:.4}  [{:.1} s]",
        spec.particles,
        spec.stiffness_number,
        spec.stress / 1e3,
        sample.contacts().len(),
        bulk / 1e6,
        STEP * 100.0,
        porosity,
        started.elapsed().as_secs_f64()
    );
    println!(
        "| B target | B_f (MPa) | B predicted | B measured | error | β wetted | B with β | error with β | λ | B with β, λ | error with β, λ | Δp (Pa) | Δū (Pa) | steps | fluid balance |"
    );
    println!(
        "| --- | --- | --- | --- | --- | --- | --- | --- | --- | --- | --- | --- | --- | --- | --- |"
    );
    for target in [0.2, 0.5, 0.8, 0.9, 0.95, 0.99] {
        let b_f = fluid_bulk_modulus_for(target, bulk, porosity);
        let point = skempton_point(&sample, spec.stress, bulk, b_f, STEP)?;
        println!(
            "| {target} | {:.4} | {:.4} | {:.4} | {:+.2} % | {:.4} | {:.4} | {:+.2} % | {:.4} | {:.4} | {:+.2} % | {:.1} | {:.1} | {} | {:.1e} |  [{:.1} s]",
            b_f / 1e6,
            point.predicted,
            point.measured,
            100.0 * point.relative_error(),
            point.wetted_fraction,
            point.predicted_wetted,
            100.0 * point.relative_error_wetted(),
            point.pore_area_ratio,
            point.predicted_discrete,
            100.0 * point.relative_error_discrete(),
            point.stress_change,
            point.pressure_change,
            point.steps,
            point.fluid_balance_error,
            started.elapsed().as_secs_f64()
        );
    }
    Ok(())
}
