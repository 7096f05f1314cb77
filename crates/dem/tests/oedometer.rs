//! The oedometer box: its geometry and platen kinematics are exact, the platen stress is
//! the sum of the contact forces on it over W·t, and a bonded sample in it has a
//! constrained modulus M independent of the stress step (settlement proportional to the
//! applied stress).

use std::sync::OnceLock;

use glam::DVec2;
use poredem_dem::{
    Body, CompactionSettings, ConstrainedModulusSettings, ContactPair, DemError, DemParameters,
    EquilibriumCriterion, OEDOMETER_PLATEN, Oedometer, PlatenControl, SampleSpec, Simulation,
    generate_oedometer_sample, measure_constrained_modulus, oedometer_compaction,
    preparation::oedometer_servo,
};
use poredem_geometry::contact;

const STRESS: f64 = 1e5;
const KAPPA: f64 = 1000.0;

fn params() -> DemParameters {
    let mut p = DemParameters::default();
    p.contact.normal_stiffness = KAPPA * STRESS * p.thickness;
    let mass = 2650.0 * std::f64::consts::PI * 0.22e-3f64.powi(2) * p.thickness;
    p.global_damping = 0.05 * (p.contact.normal_stiffness / mass).sqrt();
    p
}

/// 400 discs compacted one-dimensionally to a platen stress of 100 kPa (μ = 0.5, smooth
/// walls); not bonded.
fn compacted() -> &'static Simulation<Oedometer> {
    static SAMPLE: OnceLock<Simulation<Oedometer>> = OnceLock::new();
    SAMPLE.get_or_init(|| {
        let spec = SampleSpec {
            particle_count: 400,
            seed: 5,
            ..SampleSpec::default()
        };
        let mut sim = generate_oedometer_sample(&spec, &params(), 1.5).unwrap();
        let settings = CompactionSettings {
            stress: STRESS,
            servo: oedometer_servo(&sim, STRESS, 1e-2).unwrap(),
            equilibrium: EquilibriumCriterion {
                stress_tolerance: 2e-3,
                ..EquilibriumCriterion::default()
            },
            affine_until: 0.2,
        };
        let report = oedometer_compaction(&mut sim, &settings).unwrap();
        println!(
            "compacted: {} steps, e {:.3}, γ {:.2}, H/W {:.3}, lateral/vertical {:.3}",
            report.steps,
            report.void_ratio,
            report.gamma,
            sim.boundary().height() / sim.boundary().width(),
            sim.boundary().lateral_stress() / sim.boundary().platen_stress()
        );
        sim
    })
}

/// `Σ f_y / (W t)` over the contacts on the platen.
fn platen_contact_stress(sim: &Simulation<Oedometer>) -> f64 {
    let sum: f64 = sim
        .contacts()
        .iter()
        .filter(|c| c.pair.b == Body::Wall(OEDOMETER_PLATEN))
        .map(|c| c.force.y)
        .sum();
    sum / (sim.boundary().width() * sim.params().thickness)
}

#[test]
fn the_platen_stress_is_the_sum_of_its_contact_forces_over_width_and_thickness() {
    let mut sim = compacted().clone();
    for bonded in [false, true] {
        if bonded {
            sim.bond_contacts();
        }
        sim.run(10).unwrap();
        let (platen, contacts) = (sim.boundary().platen_stress(), platen_contact_stress(&sim));
        assert!(
            (platen / contacts - 1.0).abs() < 1e-12,
            "{platen} {contacts}"
        );
        assert!((platen / STRESS - 1.0).abs() < 1e-2);
        // The bottom carries the same load at equilibrium; the side walls balance.
        let bottom = sim.boundary().bottom_force().y;
        let platen_force = sim.boundary().platen_force().y;
        assert!(
            (bottom / platen_force + 1.0).abs() < 1e-2,
            "{bottom} {platen_force}"
        );
        let [right, left] = sim.boundary().side_forces();
        assert!((right.x / left.x + 1.0).abs() < 1e-2);
    }
}

#[test]
fn every_overlap_with_a_long_wall_is_a_contact_after_compaction() {
    // The box's walls bypass the cell grid (they are far longer than a grain); the
    // contact set must still hold exactly the overlapping particle–wall pairs.
    let sim = compacted();
    let walls = sim.boundary().walls();
    let mut checked = 0;
    for i in 0..sim.particles().len() {
        let shape = sim.particles().shape(i);
        for k in 0..walls.segment_count() {
            let overlap = contact(&shape, walls.shape(k), None).unwrap().overlap;
            let pair = ContactPair {
                a: Body::Particle(i),
                b: Body::Wall(k),
            };
            let active = sim.contacts().get(pair).is_some();
            // Positions moved by one step since the contacts were evaluated.
            if overlap > 1e-9 {
                assert!(active, "particle {i} overlaps wall {k} by {overlap}");
                checked += 1;
            } else if overlap < -1e-9 {
                assert!(!active, "particle {i} is {overlap} from wall {k}");
            }
        }
    }
    assert!(checked > 20, "{checked} wall contacts");
}

#[test]
fn bonded_oedometer_settlement_is_proportional_to_the_applied_stress() {
    let mut base = compacted().clone();
    let bonds = base.bond_contacts();
    // The bonded box relaxes through a slow, overdamped mode (grains that roll or slide
    // along the smooth walls carry no stiffness against it): its decay rate is
    // k_soft/(α m), so a lighter global damping reaches equilibrium sooner (measured:
    // α/4 needs about 3× fewer steps than α for the same residual).
    let mut p = *base.params();
    p.global_damping *= 0.25;
    base.set_params(p).unwrap();
    let mut moduli = Vec::new();
    let mut compliance = Vec::new();
    for relative in [0.005, 0.01, 0.02, -0.02] {
        let mut sim = base.clone();
        let settings =
            ConstrainedModulusSettings::for_sample(&sim, STRESS, relative * STRESS).unwrap();
        let report = measure_constrained_modulus(&mut sim, &settings).unwrap();
        println!("step {relative:+}: {report:?}");
        assert_eq!(report.bonds, bonds);
        moduli.push(report.constrained_modulus);
        compliance.push(report.settlement / (relative * STRESS));
    }
    // Stress proportional to strain, loading and unloading.
    for (m, c) in moduli.iter().zip(&compliance) {
        assert!((m / moduli[0] - 1.0).abs() < 1e-3, "{moduli:?}");
        assert!((c / compliance[0] - 1.0).abs() < 1e-3, "{compliance:?}");
    }
}

#[test]
fn the_box_is_exact_and_only_the_platen_moves() {
    let mut box_ = Oedometer::new(DVec2::new(-1e-3, 0.0), 2e-3, 3e-3, 0.0).unwrap();
    box_.set_control(PlatenControl::StrainRate { rate: 10.0 })
        .unwrap();
    let params = DemParameters::default();
    let mut sim = Simulation::new(params, poredem_dem::ParticleSet::new(), box_).unwrap();
    sim.set_time_step(1e-4).unwrap();
    sim.run(100).unwrap();
    let b = sim.boundary();
    // H = H0 exp(−ε̇ t) at t = 1e-2 s.
    let expected = 3e-3 * (-0.1f64).exp();
    assert!((b.height() / expected - 1.0).abs() < 1e-13);
    assert!((b.walls().enclosed_area().unwrap() / (2e-3 * b.height()) - 1.0).abs() < 1e-13);
    assert!((b.settlement() - (3e-3 - b.height())).abs() < 1e-18);
    let velocities = b.walls().velocities();
    for (k, v) in velocities.iter().enumerate() {
        if k == 3 || k == 4 {
            assert!(v.y < 0.0 && v.x == 0.0);
        } else {
            assert_eq!(*v, DVec2::ZERO);
        }
    }
    assert!(matches!(
        Oedometer::new(DVec2::ZERO, -1.0, 1.0, 0.0),
        Err(DemError::InvalidParameter {
            field: "oedometer.width",
            ..
        })
    ));
    assert!(matches!(
        sim.boundary_mut()
            .set_control(PlatenControl::StrainRate { rate: f64::NAN }),
        Err(DemError::InvalidParameter {
            field: "platen.rate",
            ..
        })
    ));
}
