//! Scratch calibration run.
use poredem_dem::*;
use std::time::Instant;

fn main() -> Result<(), DemError> {
    let args: Vec<String> = std::env::args().collect();
    let n: usize = args.get(1).map(|s| s.parse().unwrap()).unwrap_or(500);
    let kappa: f64 = args.get(2).map(|s| s.parse().unwrap()).unwrap_or(2000.0);
    let alpha_ratio: f64 = args.get(3).map(|s| s.parse().unwrap()).unwrap_or(0.05);
    let prep_friction: f64 = args.get(4).map(|s| s.parse().unwrap()).unwrap_or(0.5);
    let sigma = 1e5;
    let mut params = DemParameters::default();
    params.contact.normal_stiffness = kappa * sigma * params.thickness;
    let m = 2650.0 * std::f64::consts::PI * (0.22e-3f64).powi(2) * params.thickness;
    let omega0 = (params.contact.normal_stiffness / m).sqrt();
    params.global_damping = alpha_ratio * omega0;
    params.friction = prep_friction;
    let spec = SampleSpec {
        particle_count: n,
        ..SampleSpec::default()
    };
    let t0 = Instant::now();
    let mut sim = generate_sample(&spec, &params)?;
    println!(
        "generated {} in {:?}, dt {:.3e}, ring R {:.3e}",
        n,
        t0.elapsed(),
        sim.time_step(),
        sim.boundary().initial_radius()
    );
    let mut settings = CompactionSettings::for_sample(&sim, sigma, 1e-2)?;
    println!("servo {:?}", settings.servo);
    settings.equilibrium.max_steps = 400_000;
    let t0 = Instant::now();
    let mut last = Instant::now();
    let r = settle_verbose(&mut sim, &settings, &mut last);
    println!("compaction: {:?} in {:?}", r, t0.elapsed());
    println!("timers: {}", sim.timers());
    println!("coord {:?} e {:?}", sim.coordination(), sim.void_ratio());
    let b = sim.boundary_stress();
    let c = sim.contact_stress();
    println!("boundary {:?}\ncontact {:?}", b, c);
    if prep_friction != 0.5 {
        sim.particles_mut().set_friction_all(0.5)?;
        let r = settle(&mut sim, &settings, "refriction");
        println!("refriction {:?}", r.map(|r| (r.steps, r.void_ratio)));
    }
    let bs = BiaxialSettings::quasi_static(&sim, sigma, 1e-3, 0.15)?;
    println!("biaxial {:?}", bs);
    let t0 = Instant::now();
    let rec = drained_biaxial(&mut sim, &bs)?;
    println!(
        "biaxial in {:?}, {} steps",
        t0.elapsed(),
        rec.last().unwrap().step
    );
    for r in rec.iter().step_by(10) {
        println!(
            "ea {:.4} ev {:+.4} q/p {:.3} p' {:.0} e {:.4} g {:.3} nf {}",
            r.axial_strain,
            r.volumetric_strain,
            r.deviator_stress / r.mean_effective_stress,
            r.mean_effective_stress,
            r.void_ratio,
            r.gamma,
            r.floaters
        );
    }
    Ok(())
}

fn settle_verbose(
    sim: &mut Simulation<Ring>,
    s: &CompactionSettings,
    _last: &mut Instant,
) -> Result<EquilibriumReport, DemError> {
    sim.boundary_mut()
        .set_control(RingControl::isotropic(s.stress, s.servo))?;
    for k in 0..40 {
        sim.run(5000)?;
        let e = sim.equilibrium();
        let st = sim.boundary_stress();
        println!(
            "{k}: steps {} sxx {:.4e} syy {:.4e} ufr {:.3e} ker {:.3e} e {:.4} Z {:.3}",
            sim.step_count(),
            st.xx,
            st.yy,
            e.unbalanced_force_ratio,
            e.kinetic_energy_ratio,
            sim.void_ratio().unwrap(),
            sim.coordination().gamma
        );
        if (st.xx / s.stress - 1.0).abs() < 0.01
            && e.unbalanced_force_ratio < 1e-2
            && e.kinetic_energy_ratio < 1e-4
        {
            break;
        }
    }
    settle(sim, s, "x")
}
