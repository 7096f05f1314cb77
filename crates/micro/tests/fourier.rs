//! Fourier fabric and force fits recover the distributions a contact set was drawn from,
//! with errors falling as 1/√M, and transform correctly under rotation.

mod common;

use std::f64::consts::{FRAC_PI_2, PI};

use common::{Draw, Truth, angle_error, rotated, synthetic_contacts};
use glam::DVec2;
use poredem_micro::{AnisotropyFit, Assembly, ContactRecord, FabricFit, ForceFit, analyze};
use proptest::prelude::*;

/// Tolerances K/√M. The constants are about six standard deviations of each estimator for
/// the noise of `Draw::default()` (measured over 60 seeded draws of 5,000–35,000 contacts:
/// the largest errors·√M were 4.9 for a_n, 3.8 for b_n, 1.2 for a_f, 1.0 for a_t).
const K_FABRIC: f64 = 8.0;
const K_FORCE: f64 = 2.5;
/// Angle tolerances apply to (angle error)·(coefficient): the angle of a weak anisotropy is
/// poorly determined, so its error is bounded through the anisotropy it belongs to.
const K_FABRIC_ANGLE: f64 = 4.5;
const K_FORCE_ANGLE: f64 = 1.5;

fn check_fit(fit: &AnisotropyFit, truth: &Truth, contacts: usize) -> Result<(), TestCaseError> {
    let scale = 1.0 / (contacts as f64).sqrt();
    let (f, t) = (&fit.fabric, &truth.fabric);
    prop_assert!(
        (f.a_n - t.a_n).abs() < K_FABRIC * scale,
        "a_n {} vs {}",
        f.a_n,
        t.a_n
    );
    prop_assert!(
        (f.b_n - t.b_n).abs() < K_FABRIC * scale,
        "b_n {} vs {}",
        f.b_n,
        t.b_n
    );
    prop_assert!(
        angle_error(f.theta_a, t.theta_a, PI) * t.a_n < K_FABRIC_ANGLE * scale,
        "theta_a {} vs {}",
        f.theta_a,
        t.theta_a
    );
    prop_assert!(
        angle_error(f.theta_b, t.theta_b, FRAC_PI_2) * t.b_n < K_FABRIC_ANGLE * scale,
        "theta_b {} vs {}",
        f.theta_b,
        t.theta_b
    );
    let forces = fit.forces.expect("a drawn set determines the force fit");
    let truth_forces = &truth.forces;
    prop_assert!((forces.f_0 / truth_forces.f_0 - 1.0).abs() < K_FORCE * scale);
    prop_assert!(
        (forces.a_f - truth_forces.a_f).abs() < K_FORCE * scale,
        "a_f {forces:?}"
    );
    prop_assert!(
        (forces.a_t - truth_forces.a_t).abs() < K_FORCE * scale,
        "a_t {forces:?}"
    );
    prop_assert!(
        angle_error(forces.theta_n, truth_forces.theta_n, PI) * truth_forces.a_f
            < K_FORCE_ANGLE * scale,
        "theta_n {forces:?}"
    );
    prop_assert!(
        angle_error(forces.theta_t, truth_forces.theta_t, PI) * truth_forces.a_t
            < K_FORCE_ANGLE * scale,
        "theta_t {forces:?}"
    );
    Ok(())
}

fn truth_strategy() -> impl Strategy<Value = Truth> {
    (
        (0.05..0.6f64, 0.0..PI, 0.0..0.3f64, 0.0..FRAC_PI_2),
        (0.5..50.0f64, 0.0..0.6f64, 0.0..PI, 0.0..0.4f64, 0.0..PI),
    )
        .prop_map(
            |((a_n, theta_a, b_n, theta_b), (f_0, a_f, theta_n, a_t, theta_t))| Truth {
                fabric: FabricFit {
                    a_n,
                    theta_a,
                    b_n,
                    theta_b,
                },
                forces: ForceFit {
                    f_0,
                    a_f,
                    theta_n,
                    a_t,
                    theta_t,
                },
            },
        )
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(48))]

    #[test]
    fn moment_and_binned_fits_recover_the_drawn_distributions(
        truth in truth_strategy(),
        contacts in 4_000usize..40_000,
        seed in any::<u64>(),
    ) {
        let (records, assembly) =
            synthetic_contacts(&truth, &Draw { contacts, seed, ..Draw::default() });
        let d = analyze(&records, &assembly).unwrap();
        check_fit(&d.moment_fit, &truth, contacts)?;
        check_fit(&d.binned_fit, &truth, contacts)?;
    }

    #[test]
    fn rotating_all_contacts_shifts_every_direction_and_keeps_every_coefficient(
        truth in truth_strategy(),
        angle in -7.0..7.0f64,
        seed in any::<u64>(),
    ) {
        let (records, assembly) =
            synthetic_contacts(&truth, &Draw { contacts: 2_000, seed, ..Draw::default() });
        let before = analyze(&records, &assembly).unwrap();
        let after = analyze(&rotated(&records, angle), &assembly).unwrap();
        let tol = 1e-9;
        let (f0, f1) = (before.moment_fit.fabric, after.moment_fit.fabric);
        prop_assert!((f0.a_n - f1.a_n).abs() < tol && (f0.b_n - f1.b_n).abs() < tol);
        prop_assert!(angle_error(f1.theta_a, f0.theta_a + angle, PI) < tol);
        prop_assert!(angle_error(f1.theta_b, f0.theta_b + angle, FRAC_PI_2) < tol);
        let (g0, g1) = (before.moment_fit.forces.unwrap(), after.moment_fit.forces.unwrap());
        prop_assert!((g0.f_0 - g1.f_0).abs() < tol * g0.f_0);
        prop_assert!((g0.a_f - g1.a_f).abs() < tol && (g0.a_t - g1.a_t).abs() < tol);
        prop_assert!(angle_error(g1.theta_n, g0.theta_n + angle, PI) < tol);
        prop_assert!(angle_error(g1.theta_t, g0.theta_t + angle, PI) < tol);
        let (s0, s1) = (before.stress, after.stress);
        prop_assert!((s0.major - s1.major).abs() < tol * s0.major.abs());
        prop_assert!((s0.minor - s1.minor).abs() < tol * s0.major.abs());
        prop_assert!(angle_error(s1.major_direction, s0.major_direction + angle, PI) < tol);
        let (p0, p1) = (before.stress_force_fabric, after.stress_force_fabric);
        prop_assert!(angle_error(
            p1.predicted_major_direction.unwrap(),
            p0.predicted_major_direction.unwrap() + angle,
            PI
        ) < tol);
    }
}

#[test]
fn evenly_spaced_contacts_are_exactly_isotropic() {
    // 90 directions evenly spread over [0, π), offset by half a step so none sits on a bin
    // edge: every moment of order 2 and 4 vanishes.
    let m = 90;
    let contacts: Vec<ContactRecord> = (0..m)
        .map(|k| {
            let n = DVec2::from_angle((k as f64 + 0.5) * PI / m as f64);
            ContactRecord::between(k, (k + 1) % m, n, 1e-3 * n, 3.0, 0.0)
        })
        .collect();
    let d = analyze(&contacts, &Assembly::new(m, 1e-4)).unwrap();
    assert!(d.moment_fit.fabric.a_n < 1e-13 && d.moment_fit.fabric.b_n < 1e-13);
    let forces = d.moment_fit.forces.unwrap();
    assert!((forces.f_0 - 3.0).abs() < 1e-12 && forces.a_f < 1e-13 && forces.a_t < 1e-13);
    // Five directions per 10° bin, so the histogram is flat and the binned fit isotropic.
    assert!(
        d.histogram
            .density
            .iter()
            .all(|&s| (s - 1.0 / (2.0 * PI)).abs() < 1e-12)
    );
    assert!(d.binned_fit.fabric.a_n < 1e-12 && d.binned_fit.fabric.b_n < 1e-12);
    assert!(d.stress_force_fabric.sin_phi_measured.unwrap() < 1e-13);
}

#[test]
fn isotropic_draws_give_anisotropy_of_order_one_over_root_m() {
    let truth = Truth::coaxial(0.0, 0.0, 0.0, 0.0);
    for (contacts, seed) in [(2_000, 3), (20_000, 4), (200_000, 5)] {
        let (records, assembly) = synthetic_contacts(
            &truth,
            &Draw {
                contacts,
                seed,
                ..Draw::default()
            },
        );
        let d = analyze(&records, &assembly).unwrap();
        let bound = K_FABRIC / (contacts as f64).sqrt();
        assert!(
            d.moment_fit.fabric.a_n < bound,
            "M = {contacts}: a_n = {}",
            d.moment_fit.fabric.a_n
        );
        assert!(
            d.binned_fit.fabric.a_n < bound,
            "M = {contacts}: binned a_n"
        );
    }
}

#[test]
fn histogram_is_a_normalised_pi_periodic_density_with_bin_means() {
    let truth = Truth::coaxial(0.4, 0.3, 0.1, 1.0);
    let (records, assembly) = synthetic_contacts(&truth, &Draw::default());
    let d = analyze(&records, &assembly).unwrap();
    let h = &d.histogram;
    assert_eq!(h.counts.len(), 36);
    let total: f64 = h.density.iter().map(|s| s * h.bin_width).sum();
    assert!((total - 1.0).abs() < 1e-12);
    assert_eq!(h.counts.iter().sum::<usize>(), 2 * records.len());
    for k in 0..18 {
        assert_eq!(h.counts[k], h.counts[k + 18]);
        assert_eq!(h.mean_normal_force[k], h.mean_normal_force[k + 18]);
    }
    // Bin means follow the drawn f_n(θ) within the noise of a bin of ~550 contacts.
    for (k, mean) in h.mean_normal_force.iter().enumerate() {
        let theta = h.bin_centres[k];
        let expected = truth.forces.normal_force(theta);
        assert!(
            (mean.unwrap() - expected).abs() < 0.1 * truth.forces.f_0,
            "bin {k}"
        );
    }
}

#[test]
fn coarse_and_fine_binnings_agree_with_the_moment_fit() {
    let truth = Truth {
        fabric: FabricFit {
            a_n: 0.5,
            theta_a: 2.0,
            b_n: 0.2,
            theta_b: 0.3,
        },
        forces: ForceFit {
            f_0: 1.0,
            a_f: 0.4,
            theta_n: 1.8,
            a_t: 0.2,
            theta_t: 2.1,
        },
    };
    let (records, assembly) = synthetic_contacts(
        &truth,
        &Draw {
            contacts: 100_000,
            seed: 9,
            ..Draw::default()
        },
    );
    let moments = analyze(&records, &assembly).unwrap().moment_fit;
    for bins in [12, 36, 72, 360] {
        let mut analyzer =
            poredem_micro::Analyzer::new(poredem_micro::AnalysisConfig { bins }).unwrap();
        let binned = analyzer.analyze(&records, &assembly).unwrap().binned_fit;
        // The bin-averaged design removes the smoothing bias, so even 12 bins (30°) agree with
        // the moments to well within the sampling error (K_FABRIC/√M ≈ 0.025).
        assert!(
            (binned.fabric.a_n - moments.fabric.a_n).abs() < 0.01,
            "{bins}: {binned:?}"
        );
        assert!(
            (binned.fabric.b_n - moments.fabric.b_n).abs() < 0.01,
            "{bins}: {binned:?}"
        );
        let (bf, mf) = (binned.forces.unwrap(), moments.forces.unwrap());
        assert!(
            (bf.a_f - mf.a_f).abs() < 0.02 && (bf.a_t - mf.a_t).abs() < 0.02,
            "{bins}"
        );
    }
}
