//! Coordination counts on hand-built packings, and bad input answered with typed errors
//! (never NaN output).

use glam::DVec2;
use poredem_micro::{
    AnalysisConfig, Analyzer, Assembly, ContactRecord, MAX_PARTICLES, MicroError, analyze,
};

fn contact(a: usize, b: usize, angle: f64) -> ContactRecord {
    let n = DVec2::from_angle(angle);
    ContactRecord::between(a, b, n, 1e-3 * n, 5.0, 0.5)
}

#[test]
fn coordination_counts_contacts_floaters_and_rattlers() {
    // 0-1-2 triangle (0 also touches a wall), 3 hangs on 2, 4 touches only a wall, 5 floats,
    // 6 and 7 touch only each other.
    let contacts = [
        contact(0, 1, 0.0),
        contact(1, 2, 2.1),
        contact(2, 0, 4.2),
        contact(2, 3, 1.0),
        ContactRecord::with_boundary(0, -DVec2::Y, -5e-4 * DVec2::Y, 2.0, 0.0),
        ContactRecord::with_boundary(4, DVec2::Y, 5e-4 * DVec2::Y, 2.0, 0.0),
        contact(6, 7, 0.4),
    ];
    let area = 2e-5;
    let c = analyze(&contacts, &Assembly::new(8, area))
        .unwrap()
        .coordination;
    assert_eq!(
        (c.particle_count, c.particle_contacts, c.boundary_contacts),
        (8, 5, 2)
    );
    assert_eq!(c.coordination_number, 2.0 * 5.0 / 8.0);
    assert_eq!(c.floaters, 1);
    assert_eq!(c.coordination_without_floaters, 2.0 * 5.0 / 7.0);
    // Rattlers 3, 4, 5, 6, 7; removing them takes contacts 2-3 and 6-7 (named twice) away.
    assert_eq!(c.rattlers, 5);
    assert_eq!(c.coordination_without_rattlers, Some(2.0 * 3.0 / 3.0));
    assert!((c.contact_density - 5.0 / area).abs() < 1e-6);
}

#[test]
fn an_isolated_pair_has_no_rattler_free_coordination() {
    let c = analyze(&[contact(0, 1, 0.3)], &Assembly::new(2, 1e-5))
        .unwrap()
        .coordination;
    assert_eq!((c.rattlers, c.coordination_without_rattlers), (2, None));
    assert_eq!(c.coordination_number, 1.0);
}

#[test]
fn zero_forces_give_undefined_ratios_not_nan() {
    let contacts: Vec<ContactRecord> = (0..12)
        .map(|k| {
            let n = DVec2::from_angle(0.4 * k as f64);
            ContactRecord::between(k, (k + 1) % 12, n, 1e-3 * n, 0.0, 0.0)
        })
        .collect();
    let d = analyze(&contacts, &Assembly::new(12, 1e-4)).unwrap();
    assert_eq!(d.stress.sin_phi, None);
    assert_eq!(d.moment_fit.forces, None);
    assert_eq!(d.binned_fit.forces, None);
    assert_eq!(d.stress_force_fabric.sin_phi_general, None);
    assert_eq!(d.stress_force_fabric.sin_phi_coaxial, None);
    let numbers = [
        d.stress.tensor.xx,
        d.stress.tensor.yy,
        d.stress.tensor.xy,
        d.stress.skew,
        d.stress.major,
        d.stress.minor,
        d.stress.major_direction,
        d.stress.mean_effective_stress,
        d.stress.deviatoric_stress,
        d.moment_fit.fabric.a_n,
        d.moment_fit.fabric.theta_a,
        d.moment_fit.fabric.b_n,
        d.moment_fit.fabric.theta_b,
        d.binned_fit.fabric.a_n,
        d.binned_fit.fabric.b_n,
        d.mean_branch_length,
        d.coordination.coordination_number,
        d.coordination.contact_density,
    ];
    assert!(numbers.iter().all(|v| v.is_finite()), "{numbers:?}");
    assert!(d.histogram.density.iter().all(|v| v.is_finite()));
    assert!(
        d.histogram
            .mean_normal_force
            .iter()
            .flatten()
            .all(|v| v.is_finite())
    );
}

#[test]
fn empty_or_boundary_only_contact_sets_are_refused() {
    let assembly = Assembly::new(3, 1e-4);
    assert_eq!(
        analyze(&[], &assembly),
        Err(MicroError::NoParticleContacts {
            boundary_contacts: 0
        })
    );
    let wall = ContactRecord::with_boundary(0, DVec2::X, 1e-3 * DVec2::X, 1.0, 0.0);
    assert_eq!(
        analyze(&[wall], &assembly),
        Err(MicroError::NoParticleContacts {
            boundary_contacts: 1
        })
    );
}

#[test]
fn bad_assembly_values_are_refused_with_the_field_and_value() {
    let contacts = [contact(0, 1, 0.0)];
    for area in [0.0, -1.0, f64::NAN, f64::INFINITY] {
        let err = analyze(&contacts, &Assembly::new(2, area)).unwrap_err();
        assert!(
            matches!(err, MicroError::InvalidArea { area: a } if a.to_bits() == area.to_bits())
        );
        assert!(err.to_string().contains("area"));
    }
    let err = analyze(&contacts, &Assembly::new(2, 1.0).with_thickness(0.0)).unwrap_err();
    assert_eq!(err, MicroError::InvalidThickness { thickness: 0.0 });
    let err = analyze(&contacts, &Assembly::new(MAX_PARTICLES + 1, 1.0)).unwrap_err();
    assert!(matches!(err, MicroError::TooManyParticles { .. }));
}

#[test]
fn non_finite_contact_values_are_named() {
    let assembly = Assembly::new(4, 1e-4);
    let good = contact(0, 1, 0.5);
    let cases: [(ContactRecord, &str); 4] = [
        (
            ContactRecord {
                normal_force: f64::NAN,
                ..good
            },
            "normal_force",
        ),
        (
            ContactRecord {
                tangential_force: f64::NEG_INFINITY,
                ..good
            },
            "tangential_force",
        ),
        (
            ContactRecord {
                branch: DVec2::new(1e-3, f64::INFINITY),
                ..good
            },
            "branch.y",
        ),
        (
            ContactRecord {
                normal: DVec2::new(f64::NAN, 0.0),
                ..good
            },
            "normal.x",
        ),
    ];
    for (bad, name) in cases {
        let err = analyze(&[good, contact(1, 2, 1.0), bad], &assembly).unwrap_err();
        match &err {
            MicroError::NonFiniteContact { contact, field, .. } => {
                assert_eq!((*contact, *field), (2, name));
            }
            other => panic!("expected NonFiniteContact, got {other:?}"),
        }
        assert!(err.to_string().contains(name) && err.to_string().contains("contact 2"));
    }
    // Huge but finite values overflow the quick sum check and must still be accepted.
    let huge = ContactRecord {
        normal_force: 1e308,
        tangential_force: 1e308,
        ..good
    };
    assert!(analyze(&[huge], &assembly).is_ok());
    // ... unless a sum over contacts overflows, which is refused rather than reported as ∞.
    let many = [
        huge,
        ContactRecord {
            particle_a: 2,
            ..huge
        },
    ];
    assert!(matches!(
        analyze(&many, &assembly),
        Err(MicroError::Overflow { .. })
    ));
}

#[test]
fn inconsistent_geometry_is_refused() {
    let assembly = Assembly::new(3, 1e-4);
    let good = contact(0, 1, 0.5);
    let not_unit = ContactRecord {
        normal: 1.01 * good.normal,
        ..good
    };
    assert!(matches!(
        analyze(&[not_unit], &assembly),
        Err(MicroError::NormalNotUnit { contact: 0, length }) if (length - 1.01).abs() < 1e-12
    ));
    let reversed = ContactRecord {
        branch: -good.branch,
        ..good
    };
    assert!(matches!(
        analyze(&[reversed], &assembly),
        Err(MicroError::BranchAgainstNormal { contact: 0, .. })
    ));
    let out_of_range = ContactRecord {
        particle_b: Some(3),
        ..good
    };
    assert_eq!(
        analyze(&[out_of_range], &assembly),
        Err(MicroError::ParticleOutOfRange {
            contact: 0,
            particle: 3,
            particle_count: 3
        })
    );
    let self_contact = ContactRecord {
        particle_b: Some(0),
        ..good
    };
    assert_eq!(
        analyze(&[self_contact], &assembly),
        Err(MicroError::SelfContact {
            contact: 0,
            particle: 0
        })
    );
}

#[test]
fn bin_counts_must_be_even_and_at_least_ten() {
    for bins in [0, 8, 9, 11, 37] {
        assert_eq!(
            Analyzer::new(AnalysisConfig { bins }).unwrap_err(),
            MicroError::InvalidBinCount { bins }
        );
    }
    for bins in [10, 12, 36, 360] {
        assert_eq!(
            Analyzer::new(AnalysisConfig { bins })
                .unwrap()
                .config()
                .bins,
            bins
        );
    }
}

#[test]
fn an_analyzer_reused_across_assemblies_gives_fresh_results() {
    let mut analyzer = Analyzer::new(AnalysisConfig::default()).unwrap();
    let big: Vec<ContactRecord> = (0..50).map(|k| contact(k, k + 1, 0.1 * k as f64)).collect();
    analyzer.analyze(&big, &Assembly::new(60, 1e-3)).unwrap();
    let small = [contact(0, 1, 0.0), contact(1, 2, 1.0), contact(2, 0, 2.0)];
    let reused = analyzer.analyze(&small, &Assembly::new(4, 1e-4)).unwrap();
    assert_eq!(reused, analyze(&small, &Assembly::new(4, 1e-4)).unwrap());
}
