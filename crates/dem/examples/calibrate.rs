//! Scratch calibration run: prepare a sample one of several ways and shear it drained.
use poredem_dem::*;
use std::time::Instant;

fn arg<T: std::str::FromStr>(k: usize, d: T) -> T {
    std::env::args()
        .nth(k)
        .and_then(|s| s.parse().ok())
        .unwrap_or(d)
}

fn main() -> Result<(), DemError> {
    let n: usize = arg(1, 1000);
    let kappa: f64 = arg(2, 1000.0);
    let alpha_ratio: f64 = arg(3, 0.05);
    let method: String = arg(4, "dense".to_string());
    let shear_i: f64 = arg(5, 2e-3);
    let prep_i: f64 = arg(6, 1e-2);
    let sigma = 1e5;
    let mut params = DemParameters::default();
    params.contact.normal_stiffness = kappa * sigma * params.thickness;
    let m = 2650.0 * std::f64::consts::PI * (0.22e-3f64).powi(2) * params.thickness;
    let omega0 = (params.contact.normal_stiffness / m).sqrt();
    params.global_damping = alpha_ratio * omega0;
    let spec = SampleSpec {
        particle_count: n,
        ..SampleSpec::default()
    };
    let t0 = Instant::now();
    let mut sim = generate_sample(&spec, &params)?;
    let mut settings = CompactionSettings::for_sample(&sim, sigma, prep_i)?;
    settings.equilibrium.max_steps = 400_000;
    match method.as_str() {
        "dense" => {
            sim.particles_mut().set_friction_all(0.0)?;
            if arg(7, 0) > 0 {
                let a = preparation::affine_approach(&mut sim, &settings, "x")?;
                println!("approach {a} steps e {:.4}", sim.void_ratio().unwrap());
                trace(&mut sim, &settings, 20, 1000)?;
            }
            let mut loose = settings;
            loose.affine_until = arg(8, 0.2);
            loose.equilibrium.max_kinetic_energy_ratio = 1e-2;
            loose.equilibrium.max_unbalanced_force_ratio = 5e-2;
            let r = isotropic_compaction(&mut sim, &loose)?;
            println!(
                "compaction μ=0: {} steps e {:.4} γ {:.3}",
                r.steps, r.void_ratio, r.gamma
            );
            sim.particles_mut().set_friction_all(0.5)?;
            let r = settle(&mut sim, &settings, "x")?;
            println!(
                "settle μ=0.5: {} steps e {:.4} γ {:.3} {:?}",
                r.steps, r.void_ratio, r.gamma, r.measures
            );
        }
        "medium" => {
            let r = isotropic_compaction(&mut sim, &settings)?;
            println!(
                "compaction μ=0.5: {} steps e {:.4} γ {:.3}",
                r.steps, r.void_ratio, r.gamma
            );
        }
        "rough" => {
            sim.particles_mut().set_friction_all(10.0)?;
            let r = isotropic_compaction(&mut sim, &settings)?;
            println!(
                "compaction μ=10: {} steps e {:.4} γ {:.3}",
                r.steps, r.void_ratio, r.gamma
            );
            sim.particles_mut().set_friction_all(0.5)?;
        }
        "pluviation" => {
            let ps = PluviationSettings::thesis(settings, 2000);
            let r = pluviation(&mut sim, &ps)?;
            println!(
                "pluviation: compaction e {:.4}, stages {:?}, final {} steps e {:.4} γ {:.3} nf {}",
                r.compaction.void_ratio,
                r.stage_void_ratios,
                r.sample.steps,
                r.sample.void_ratio,
                r.sample.gamma,
                r.sample.floaters
            );
        }
        "tamping" => {
            let mut ms = MoistTamping::default_for(settings);
            ms.cycles = arg(7, 1);
            let r = moist_tamping(&mut sim, &ms)?;
            println!(
                "tamping: compaction e {:.4}; cycles {:?}; floaters {} removed {}; sample e {:.4} γ {:.3} nf {}",
                r.compaction.void_ratio,
                r.cycles
                    .iter()
                    .map(|c| (c.steps, (c.void_ratio * 1e4).round() / 1e4, c.floaters))
                    .collect::<Vec<_>>(),
                r.floaters_before_removal,
                r.removed,
                r.sample.void_ratio,
                r.sample.gamma,
                r.sample.floaters
            );
        }
        _ => panic!("method"),
    }
    println!(
        "prepared in {:?}; contact vs boundary {:?} {:?}",
        t0.elapsed(),
        sim.contact_stress(),
        sim.boundary_stress()
    );
    let bs = BiaxialSettings::quasi_static(&sim, sigma, shear_i, 0.15)?;
    let t0 = Instant::now();
    let step0 = sim.step_count();
    let rec = drained_biaxial(&mut sim, &bs)?;
    println!(
        "biaxial in {:?}, {} steps",
        t0.elapsed(),
        rec.last().unwrap().step - step0
    );
    for r in rec.iter().step_by(10) {
        println!(
            "ea {:.4} ev {:+.4} q/p {:.3} p' {:.0} s2 {:.0} e {:.4} g {:.3} nf {}",
            r.axial_strain,
            r.volumetric_strain,
            r.deviator_stress / r.mean_effective_stress,
            r.mean_effective_stress,
            r.lateral_stress,
            r.void_ratio,
            r.gamma,
            r.floaters
        );
    }
    Ok(())
}

struct MoistTamping;
impl MoistTamping {
    fn default_for(c: CompactionSettings) -> MoistTampingSettings {
        MoistTampingSettings::thesis(c, FloaterRemoval::All)
    }
}

#[allow(dead_code)]
fn trace(
    sim: &mut Simulation<Ring>,
    s: &CompactionSettings,
    chunks: usize,
    every: u64,
) -> Result<(), DemError> {
    sim.boundary_mut()
        .set_control(RingControl::isotropic(s.stress, s.servo))?;
    for _ in 0..chunks {
        sim.run(every)?;
        let e = sim.equilibrium();
        let st = sim.boundary_stress();
        println!(
            "  steps {} sxx {:.4e} rate {:.2} ufr {:.3e} ker {:.3e} e {:.4} Z {:.3}",
            sim.step_count(),
            st.xx,
            sim.boundary().strain_rates().x,
            e.unbalanced_force_ratio,
            e.kinetic_energy_ratio,
            sim.void_ratio().unwrap(),
            sim.coordination().gamma
        );
    }
    Ok(())
}
