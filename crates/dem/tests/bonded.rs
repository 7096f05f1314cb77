//! Bonded contacts make the skeleton linear elastic: a load–unload cycle returns to the
//! start, stress is proportional to strain, nothing slides, the contact count is constant,
//! and the drained 2D bulk modulus measured by an isotropic step does not depend on the
//! step size.

use std::sync::OnceLock;

use glam::DVec2;
use poredem_dem::{
    BulkModulusSettings, CompactionSettings, DemError, DemParameters, ObserverAction, Ring,
    SampleSpec, Simulation, generate_sample, isotropic_compaction, measure_bulk_modulus, settle,
};

const CONFINING: f64 = 1e5;
const KAPPA: f64 = 1000.0;

fn params() -> DemParameters {
    let mut p = DemParameters::default();
    p.contact.normal_stiffness = KAPPA * CONFINING * p.thickness;
    let mass = 2650.0 * std::f64::consts::PI * 0.22e-3f64.powi(2) * p.thickness;
    p.global_damping = 0.05 * (p.contact.normal_stiffness / mass).sqrt();
    p
}

/// 400 discs compacted to 100 kPa (μ = 0.5), then bonded.
fn bonded_sample() -> &'static Simulation<Ring> {
    static SAMPLE: OnceLock<Simulation<Ring>> = OnceLock::new();
    SAMPLE.get_or_init(|| {
        let spec = SampleSpec {
            particle_count: 400,
            seed: 11,
            ..SampleSpec::default()
        };
        let mut sim = generate_sample(&spec, &params()).unwrap();
        let mut settings = CompactionSettings::for_sample(&sim, CONFINING, 1e-2).unwrap();
        settings.equilibrium.stress_tolerance = 2e-3;
        isotropic_compaction(&mut sim, &settings).unwrap();
        let bonds = sim.bond_contacts();
        assert_eq!(bonds, sim.contacts().len());
        sim
    })
}

#[test]
fn bulk_modulus_is_independent_of_the_step_size() {
    let base = bonded_sample();
    let mut moduli = Vec::new();
    for relative in [0.005, 0.01, 0.02, -0.02] {
        let mut sim = base.clone();
        let settings =
            BulkModulusSettings::for_sample(&sim, CONFINING, relative * CONFINING).unwrap();
        let report = measure_bulk_modulus(&mut sim, &settings).unwrap();
        println!("step {relative:+}: {report:?}");
        moduli.push(report.bulk_modulus);
        assert_eq!(report.bonds, base.contacts().len());
    }
    let reference = moduli[0];
    for k in &moduli {
        assert!((k / reference - 1.0).abs() < 1e-3, "{moduli:?}");
    }
}

#[test]
fn measuring_the_bulk_modulus_needs_a_bonded_sample() {
    let mut sim = bonded_sample().clone();
    sim.release_bonds();
    let settings = BulkModulusSettings::for_sample(&sim, CONFINING, 0.01 * CONFINING).unwrap();
    assert!(matches!(
        measure_bulk_modulus(&mut sim, &settings),
        Err(DemError::NotBonded { .. })
    ));
    assert!(matches!(
        BulkModulusSettings::for_sample(&sim, CONFINING, 2.0 * CONFINING),
        Err(DemError::InvalidParameter {
            field: "stress_step",
            ..
        })
    ));
}

/// Settle the bonded sample at isotropic `stress` tightly (residual 1e-3 of a 2 % step),
/// checking at every step that no contact appears, vanishes or slides.
fn settle_checked(sim: &mut Simulation<Ring>, stress: f64) {
    let settings = BulkModulusSettings::for_sample(sim, CONFINING, 0.02 * CONFINING).unwrap();
    let level = CompactionSettings {
        stress,
        servo: settings.servo,
        equilibrium: settings.equilibrium,
        affine_until: 0.0,
    };
    let bonds = sim.contacts().len();
    settle(sim, &level, "test").unwrap();
    let mut check = |s: &Simulation<Ring>| {
        assert!(s.contacts().appeared().is_empty() && s.contacts().vanished().is_empty());
        assert_eq!(s.contacts().len(), bonds);
        assert!(s.contacts().iter().all(|c| !c.sliding));
        Ok(ObserverAction::Continue)
    };
    sim.run_with(200, &mut [&mut check]).unwrap();
}

#[test]
fn a_bonded_sample_is_linear_elastic_and_returns_to_the_start_after_unloading() {
    let mut sim = bonded_sample().clone();
    let bonds = sim.contacts().len();
    settle_checked(&mut sim, CONFINING);
    let start: Vec<DVec2> = sim.particles().centres().to_vec();
    let (area0, p0) = (sim.boundary().area(), sim.boundary_stress().mean());
    // Some bonds carry tension once loaded: the normal spring acts both ways.
    settle_checked(&mut sim, 1.02 * CONFINING);
    let loaded: Vec<DVec2> = sim.particles().centres().to_vec();
    let (area1, p1) = (sim.boundary().area(), sim.boundary_stress().mean());
    let tension = sim
        .contacts()
        .iter()
        .filter(|c| c.normal_force < 0.0)
        .count();
    settle_checked(&mut sim, CONFINING);
    let (area2, p2) = (sim.boundary().area(), sim.boundary_stress().mean());
    let max_move = |a: &[DVec2], b: &[DVec2]| {
        a.iter()
            .zip(b)
            .map(|(x, y)| x.distance(*y))
            .fold(0.0, f64::max)
    };
    let excursion = max_move(&start, &loaded);
    let drift = max_move(&start, sim.particles().centres());
    let loading = (p1 - p0) / ((area0 - area1) / area0);
    let unloading = (p1 - p2) / ((area2 - area1) / area0);
    println!(
        "bonds {bonds}, in tension when loaded {tension}; excursion {excursion:.3e} m, drift {drift:.3e} m ({:.2e}); area drift {:.2e}; K loading {loading:.6e}, unloading {unloading:.6e}",
        drift / excursion,
        area2 / area0 - 1.0
    );
    assert_eq!(sim.contacts().len(), bonds);
    assert!(
        drift < 1e-3 * excursion,
        "drift {drift} excursion {excursion}"
    );
    assert!((area2 / area0 - 1.0).abs() < 1e-3 * (area1 / area0 - 1.0).abs());
    // Stress proportional to strain: loading and unloading moduli agree.
    assert!((unloading / loading - 1.0).abs() < 1e-3);
}
