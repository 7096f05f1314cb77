//! The contact stress reproduces known stress tensors and boundary stresses, its
//! antisymmetric part measures the net contact moment, and the stress–force–fabric relations
//! reproduce the measured friction.

mod common;

use std::f64::consts::PI;

use common::{Draw, Truth, angle_error, synthetic_contacts};
use glam::DVec2;
use poredem_micro::{Assembly, ContactRecord, FabricFit, ForceFit, SymmetricTensor2, analyze};
use proptest::prelude::*;

/// Contacts whose forces are f = A t σ G d with G = (Σ d dᵀ)⁻¹, so that
/// (1/(A t)) Σ f ⊗ d = σ exactly, for any directions and branch vectors.
fn contacts_with_stress(
    sigma: &SymmetricTensor2,
    directions: &[(f64, f64, f64)],
    assembly: &Assembly,
) -> Vec<ContactRecord> {
    let branches: Vec<(DVec2, DVec2)> = directions
        .iter()
        .map(|&(theta, tilt, length)| {
            let normal = DVec2::from_angle(theta);
            // A branch vector off the normal, as for ellipses, still with d · n > 0.
            (normal, length * DVec2::from_angle(theta + tilt))
        })
        .collect();
    let (mut dxx, mut dxy, mut dyy) = (0.0, 0.0, 0.0);
    for (_, d) in &branches {
        dxx += d.x * d.x;
        dxy += d.x * d.y;
        dyy += d.y * d.y;
    }
    let det = dxx * dyy - dxy * dxy;
    let g = [[dyy / det, -dxy / det], [-dxy / det, dxx / det]];
    let volume = assembly.area * assembly.thickness;
    branches
        .iter()
        .enumerate()
        .map(|(k, &(normal, d))| {
            let gd = DVec2::new(g[0][0] * d.x + g[0][1] * d.y, g[1][0] * d.x + g[1][1] * d.y);
            let force = volume
                * DVec2::new(
                    sigma.xx * gd.x + sigma.xy * gd.y,
                    sigma.xy * gd.x + sigma.yy * gd.y,
                );
            ContactRecord::from_force_vector(k, Some(k + 1), normal, d, force)
        })
        .collect()
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(64))]

    #[test]
    fn contact_stress_of_a_set_built_from_a_known_tensor_returns_it(
        (xx, yy, xy) in (-1e5..1e6f64, -1e5..1e6f64, -5e5..5e5f64),
        directions in prop::collection::vec((0.0..2.0 * PI, -1.0..1.0f64, 1e-4..1e-3f64), 3..200),
        thickness in 0.01..2.0f64,
    ) {
        let sigma = SymmetricTensor2 { xx, yy, xy };
        let assembly = Assembly::new(directions.len() + 1, 3e-4).with_thickness(thickness);
        let contacts = contacts_with_stress(&sigma, &directions, &assembly);
        // Skip the rare draws whose directions make Σ d dᵀ nearly singular.
        prop_assume!(contacts.iter().all(|c| c.normal_force.is_finite()));
        let stress = analyze(&contacts, &assembly).unwrap().stress;
        let scale = sigma.radius() + sigma.mean().abs() + 1.0;
        prop_assert!((stress.tensor.xx - xx).abs() < 1e-9 * scale);
        prop_assert!((stress.tensor.yy - yy).abs() < 1e-9 * scale);
        prop_assert!((stress.tensor.xy - xy).abs() < 1e-9 * scale);
        prop_assert!(stress.skew.abs() < 1e-9 * scale);
        // Principal values and invariants in closed form.
        let (p, q) = (0.5 * (xx + yy), (0.5 * (xx - yy)).hypot(xy));
        prop_assert!((stress.mean_effective_stress - p).abs() < 1e-9 * scale);
        prop_assert!((stress.deviatoric_stress - q).abs() < 1e-9 * scale);
        prop_assert!((stress.major - (p + q)).abs() < 1e-9 * scale);
        prop_assert!((stress.minor - (p - q)).abs() < 1e-9 * scale);
        prop_assert_eq!(stress.sin_phi.is_some(), p > 0.0);
        if q > 1e-6 * scale {
            let expected = 0.5 * (2.0 * xy).atan2(xx - yy);
            prop_assert!(angle_error(stress.major_direction, expected, PI) < 1e-6);
        }
    }

    #[test]
    fn skew_part_is_half_the_net_contact_moment_over_the_volume(
        pairs in prop::collection::vec(
            ((0.0..2.0 * PI), (0.3e-3..1e-3f64, 0.3e-3..1e-3f64), (-0.3..0.3f64, -0.3..0.3f64), (0.0..50.0f64, -20.0..20.0f64)),
            1..60,
        ),
    ) {
        // Particle A at the origin of each pair, contact point along a tilted normal, B beyond.
        let assembly = Assembly::new(2 * pairs.len(), 1e-4);
        let mut net_moment = 0.0;
        let contacts: Vec<ContactRecord> = pairs
            .iter()
            .enumerate()
            .map(|(k, &(theta, (ra, rb), (tilt_a, tilt_b), (fn_, ft)))| {
                let normal = DVec2::from_angle(theta);
                let l_a = ra * DVec2::from_angle(theta + tilt_a);
                let l_b = -rb * DVec2::from_angle(theta + tilt_b);
                let c = ContactRecord::from_contact_vectors(2 * k, 2 * k + 1, normal, l_a, l_b, fn_, ft);
                let f = c.force();
                // Moments about each particle's own centre: l_B × f on B, l_A × (−f) on A.
                net_moment += l_b.perp_dot(f) - l_a.perp_dot(f);
                c
            })
            .collect();
        let stress = analyze(&contacts, &assembly).unwrap().stress;
        let expected = net_moment / (2.0 * assembly.area * assembly.thickness);
        prop_assert!((stress.skew - expected).abs() < 1e-9 * (expected.abs() + 1.0));
    }

    #[test]
    fn eq_2_25_reproduces_the_stress_ratio_of_a_coaxial_synthetic_set(
        (a_n, a_f, a_t) in (0.05..0.5f64, 0.05..0.6f64, 0.0..0.3f64),
        theta in 0.0..PI,
        seed in any::<u64>(),
    ) {
        let contacts = 20_000;
        let truth = Truth::coaxial(a_n, a_f, a_t, theta);
        let (records, assembly) = synthetic_contacts(&truth, &Draw { contacts, seed, ..Draw::default() });
        let d = analyze(&records, &assembly).unwrap();
        let sff = d.stress_force_fabric;
        let measured = sff.sin_phi_measured.unwrap();
        let tol = 3.0 / (contacts as f64).sqrt();
        // From the fitted coefficients of the same contacts.
        prop_assert!((sff.sin_phi_coaxial.unwrap() - measured).abs() < tol,
            "eq 2.25 {:?} vs measured {measured}", sff.sin_phi_coaxial);
        // From the coefficients the set was drawn with.
        let eq_2_25 = 0.5 * (a_n + a_f + a_t) / (1.0 + 0.5 * a_n * a_f);
        prop_assert!((eq_2_25 - measured).abs() < tol, "truth {eq_2_25} vs measured {measured}");
        // Eq 2.26 differs from eq 2.25 by exactly the dropped product term.
        let linear = sff.sin_phi_linear.unwrap();
        let fit = d.moment_fit;
        let product = 1.0 + 0.5 * fit.fabric.a_n * fit.forces.unwrap().a_f;
        prop_assert!((linear - sff.sin_phi_coaxial.unwrap() * product).abs() < 1e-12);
        // The principal directions coincide.
        prop_assert!(angle_error(d.stress.major_direction, theta, PI) * (a_n + a_f + a_t) < 10.0 * tol);
    }

    #[test]
    fn general_prediction_equals_the_measured_stress_for_equal_discs(
        (a_n, theta_a, b_n, theta_b) in (0.0..0.6f64, 0.0..PI, 0.0..0.3f64, 0.0..PI),
        (a_f, theta_n, a_t, theta_t) in (0.0..0.6f64, 0.0..PI, 0.0..0.4f64, 0.0..PI),
        seed in any::<u64>(),
    ) {
        // With branch vectors ℓ n and the per-contact fits, the Fourier prediction is an
        // identity: it uses exactly the moments the measured stress is made of.
        let truth = Truth {
            fabric: FabricFit { a_n, theta_a, b_n, theta_b },
            forces: ForceFit { f_0: 7.0, a_f, theta_n, a_t, theta_t },
        };
        let (records, assembly) = synthetic_contacts(&truth, &Draw { contacts: 3_000, seed, ..Draw::default() });
        let d = analyze(&records, &assembly).unwrap();
        let sff = d.stress_force_fabric;
        let p = d.stress.mean_effective_stress;
        prop_assert!((sff.predicted_mean_stress.unwrap() - p).abs() < 1e-10 * p);
        prop_assert!((sff.predicted_deviatoric_stress.unwrap() - d.stress.deviatoric_stress).abs() < 1e-10 * p);
        prop_assert!((sff.sin_phi_general.unwrap() - sff.sin_phi_measured.unwrap()).abs() < 1e-10);
        if d.stress.deviatoric_stress > 1e-3 * p {
            prop_assert!(angle_error(sff.predicted_major_direction.unwrap(), d.stress.major_direction, PI) < 1e-7);
        }
    }
}

#[test]
fn boundary_contacts_give_the_stress_of_the_wall_forces() {
    // Two discs of radius r stacked in a 2r × 4r box, in equilibrium: vertical load f_v through
    // the stack, lateral load f_h on each disc from the side walls.
    let (r, f_v, f_h) = (1e-3, 30.0, 12.0);
    let centres = [DVec2::new(0.0, -r), DVec2::new(0.0, r)];
    let mut contacts = vec![
        ContactRecord::between(0, 1, DVec2::Y, centres[1] - centres[0], f_v, 0.0),
        ContactRecord::with_boundary(0, -DVec2::Y, -r * DVec2::Y, f_v, 0.0),
        ContactRecord::with_boundary(1, DVec2::Y, r * DVec2::Y, f_v, 0.0),
    ];
    for particle in 0..2 {
        contacts.push(ContactRecord::with_boundary(
            particle,
            DVec2::X,
            r * DVec2::X,
            f_h,
            0.0,
        ));
        contacts.push(ContactRecord::with_boundary(
            particle,
            -DVec2::X,
            -r * DVec2::X,
            f_h,
            0.0,
        ));
    }
    let assembly = Assembly::new(2, 2.0 * r * 4.0 * r);
    let d = analyze(&contacts, &assembly).unwrap();
    // Top wall: f_v over width 2r; side walls: 2 f_h over height 4r.
    assert!((d.stress.tensor.yy - f_v / (2.0 * r)).abs() < 1e-9);
    assert!((d.stress.tensor.xx - 2.0 * f_h / (4.0 * r)).abs() < 1e-9);
    assert!(d.stress.tensor.xy.abs() < 1e-12 && d.stress.skew.abs() < 1e-12);
    assert_eq!(d.coordination.particle_contacts, 1);
    assert_eq!(d.coordination.boundary_contacts, 6);
}

#[test]
fn swapping_the_two_ends_of_every_contact_changes_nothing() {
    let truth = Truth::coaxial(0.3, 0.4, 0.2, 0.7);
    let (records, assembly) = synthetic_contacts(
        &truth,
        &Draw {
            contacts: 5_000,
            seed: 11,
            ..Draw::default()
        },
    );
    let swapped: Vec<ContactRecord> = records
        .iter()
        .map(|c| ContactRecord {
            particle_a: c.particle_b.unwrap(),
            particle_b: Some(c.particle_a),
            normal: -c.normal,
            branch: -c.branch,
            ..*c
        })
        .collect();
    let (a, b) = (
        analyze(&records, &assembly).unwrap(),
        analyze(&swapped, &assembly).unwrap(),
    );
    assert_eq!(a.coordination, b.coordination);
    assert_eq!(a.histogram.counts, b.histogram.counts);
    let close = |x: f64, y: f64| (x - y).abs() <= 1e-12 * (1.0 + x.abs());
    assert!(
        close(a.stress.tensor.xx, b.stress.tensor.xx)
            && close(a.stress.tensor.xy, b.stress.tensor.xy)
    );
    assert!(close(a.moment_fit.fabric.a_n, b.moment_fit.fabric.a_n));
    let (fa, fb) = (a.moment_fit.forces.unwrap(), b.moment_fit.forces.unwrap());
    assert!(close(fa.a_f, fb.a_f) && close(fa.a_t, fb.a_t) && close(fa.theta_t, fb.theta_t));
}
