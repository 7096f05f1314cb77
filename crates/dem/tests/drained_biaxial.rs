//! Drained biaxial compression (mode 3) of 1,000-disc samples: a dense sample shows a
//! stress-ratio peak and dilates, a loose one contracts — the classic critical-state
//! contrast (thesis ch. 6). Sized to run in well under a minute in release mode: stiffness
//! number κ = 1000, inertial number 2e-3 in shear, 12 % axial strain.

use poredem_dem::{
    BiaxialRecord, BiaxialSettings, CompactionSettings, DemParameters, PluviationSettings, Ring,
    SampleSpec, Simulation, drained_biaxial, generate_sample, isotropic_compaction, pluviation,
    settle,
};

const CONFINING: f64 = 1e5;
const FINAL_STRAIN: f64 = 0.12;

fn params() -> DemParameters {
    let mut p = DemParameters::default();
    p.contact.normal_stiffness = 1000.0 * CONFINING * p.thickness;
    let mass = 2650.0 * std::f64::consts::PI * 0.22e-3f64.powi(2) * p.thickness;
    p.global_damping = 0.05 * (p.contact.normal_stiffness / mass).sqrt();
    p
}

fn sample() -> Simulation<Ring> {
    let spec = SampleSpec {
        particle_count: 1000,
        seed: 21,
        ..SampleSpec::default()
    };
    generate_sample(&spec, &params()).unwrap()
}

fn shear(mut sim: Simulation<Ring>) -> Vec<BiaxialRecord> {
    let settings = BiaxialSettings::quasi_static(&sim, CONFINING, 2e-3, FINAL_STRAIN).unwrap();
    let records = drained_biaxial(&mut sim, &settings).unwrap();
    let last = records.last().unwrap();
    assert!(last.axial_strain >= FINAL_STRAIN);
    // The servo holds the lateral stress over the run (interval means within 15 %).
    for r in &records[10..] {
        assert!((r.lateral_stress / CONFINING - 1.0).abs() < 0.15, "{r:?}");
    }
    records
}

fn ratio(r: &BiaxialRecord) -> f64 {
    r.deviator_stress / r.mean_effective_stress
}

/// Mean stress ratio q/p' over the last quarter of the strain.
fn residual_ratio(records: &[BiaxialRecord]) -> f64 {
    let tail: Vec<f64> = records
        .iter()
        .filter(|r| r.axial_strain > 0.75 * FINAL_STRAIN)
        .map(ratio)
        .collect();
    tail.iter().sum::<f64>() / tail.len() as f64
}

#[test]
fn a_dense_sample_peaks_and_dilates_a_loose_sample_contracts() {
    std::thread::scope(|scope| {
        // Dense: frictionless compaction (the densest random packing), then μ = 0.5.
        let dense = scope.spawn(|| {
            let mut sim = sample();
            sim.particles_mut().set_friction_all(0.0).unwrap();
            let mut settings = CompactionSettings::for_sample(&sim, CONFINING, 1e-2).unwrap();
            let strict = settings;
            // Frictionless packings creep: accept a looser state, friction then locks it.
            settings.equilibrium.max_kinetic_energy_ratio = 1e-2;
            settings.equilibrium.max_unbalanced_force_ratio = 5e-2;
            isotropic_compaction(&mut sim, &settings).unwrap();
            sim.particles_mut().set_friction_all(0.5).unwrap();
            let report = settle(&mut sim, &strict, "dense sample").unwrap();
            (report.void_ratio, shear(sim))
        });
        // Loose: the pluviation procedure of thesis 6.2.2, friction 10 → 0.5 under σ_c.
        let loose = scope.spawn(|| {
            let mut sim = sample();
            let settings = CompactionSettings::for_sample(&sim, CONFINING, 1e-2).unwrap();
            let report = pluviation(&mut sim, &PluviationSettings::thesis(settings, 1000)).unwrap();
            (report.sample.void_ratio, shear(sim))
        });
        let (dense_e, dense) = dense.join().unwrap();
        let (loose_e, loose) = loose.join().unwrap();
        assert!(
            dense_e < loose_e - 0.03,
            "void ratios {dense_e} vs {loose_e}"
        );

        let peak = dense.iter().map(ratio).fold(f64::MIN, f64::max);
        let residual = residual_ratio(&dense);
        let dense_end = dense.last().unwrap();
        assert!(
            peak > 1.12 * residual,
            "dense peak {peak} vs residual {residual}"
        );
        assert!(
            dense_end.volumetric_strain < -0.02,
            "dense dilates: {dense_end:?}"
        );
        assert!(dense_end.void_ratio > dense_e);

        let loose_end = loose.last().unwrap();
        assert!(
            loose_end.volumetric_strain > 0.005,
            "loose contracts: {loose_end:?}"
        );
        assert!(loose_end.void_ratio < loose_e);
        // The loose sample's stress ratio never drops far below its largest value.
        let loose_peak = loose.iter().map(ratio).fold(f64::MIN, f64::max);
        assert!(loose_peak < 1.25 * residual_ratio(&loose), "{loose_peak}");
        // Both approach a similar stress ratio at large strain (critical state).
        assert!(
            (residual - residual_ratio(&loose)).abs() < 0.12,
            "{residual} vs {}",
            residual_ratio(&loose)
        );
    });
}
