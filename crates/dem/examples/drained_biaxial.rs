//! Prepare a sample of discs and shear it in drained biaxial compression, printing the
//! time series as CSV:
//! `cargo run --release -p poredem-dem --example drained_biaxial [dense|loose|tamped] [N]`.
//!
//! - dense: frictionless compaction to 100 kPa, then friction 0.5 (densest random packing);
//! - loose: the pluviation procedure (friction 10 → 0.5 under 100 kPa, thesis 6.2.2);
//! - tamped: two moist-tamping cycles, all floaters removed (sample A, thesis 4.2.3).

use poredem_dem::{
    BiaxialSettings, CompactionSettings, DemError, DemParameters, FloaterRemoval,
    MoistTampingSettings, PluviationSettings, SampleSpec, drained_biaxial, generate_sample,
    isotropic_compaction, moist_tamping, pluviation, settle,
};

fn main() -> Result<(), DemError> {
    let method = std::env::args().nth(1).unwrap_or_else(|| "dense".into());
    let count = std::env::args()
        .nth(2)
        .and_then(|n| n.parse().ok())
        .unwrap_or(1000);
    let confining = 1e5;
    let mut params = DemParameters::default();
    // Stiffness number κ = k_n/(σ t) = 1000 (E·t would give 8e5 and 30× more steps).
    params.contact.normal_stiffness = 1000.0 * confining * params.thickness;
    let spec = SampleSpec {
        particle_count: count,
        ..SampleSpec::default()
    };
    let mut sim = generate_sample(&spec, &params)?;
    let settings = CompactionSettings::for_sample(&sim, confining, 1e-2)?;
    match method.as_str() {
        "loose" => {
            let report = pluviation(&mut sim, &PluviationSettings::thesis(settings, 1000))?;
            eprintln!("pluviated: {:?}", report.sample);
        }
        "tamped" => {
            let mut tamping = MoistTampingSettings::thesis(settings, FloaterRemoval::All);
            tamping.cycles = 2;
            let report = moist_tamping(&mut sim, &tamping)?;
            eprintln!(
                "tamped: {} floaters, {} removed, {:?}",
                report.floaters_before_removal, report.removed, report.sample
            );
        }
        _ => {
            sim.particles_mut().set_friction_all(0.0)?;
            let mut frictionless = settings;
            frictionless.equilibrium.max_kinetic_energy_ratio = 1e-2;
            frictionless.equilibrium.max_unbalanced_force_ratio = 5e-2;
            isotropic_compaction(&mut sim, &frictionless)?;
            sim.particles_mut().set_friction_all(0.5)?;
            eprintln!("dense: {:?}", settle(&mut sim, &settings, "dense")?);
        }
    }
    let shear = BiaxialSettings::quasi_static(&sim, confining, 2e-3, 0.15)?;
    let records = drained_biaxial(&mut sim, &shear)?;
    println!("axial_strain,volumetric_strain,q,p_effective,void_ratio,gamma,floaters");
    for r in &records {
        println!(
            "{:.5},{:.5},{:.1},{:.1},{:.4},{:.3},{}",
            r.axial_strain,
            r.volumetric_strain,
            r.deviator_stress,
            r.mean_effective_stress,
            r.void_ratio,
            r.gamma,
            r.floaters
        );
    }
    eprintln!("stage split: {}", sim.timers());
    Ok(())
}
