//! The coupled particle–fluid system on a bonded (linear elastic, fixed topology) skeleton
//! behaves as a Biot–Terzaghi continuum: Skempton's B of an undrained isotropic step
//! matches the 2D prediction built from the measured drained bulk modulus and porosity,
//! and the consolidation of the bonded oedometer follows Terzaghi's series with the
//! measured constrained modulus, storage and network permeability.

use std::sync::OnceLock;

use poredem::poroelastic::{
    BondedSampleSpec, bonded_ring_sample, drained_bulk_modulus, fluid_bulk_modulus_for,
    ring_porosity, skempton_point,
};
use poredem_dem::{Ring, Simulation};

/// Relative stress step of the Skempton checks.
const STEP: f64 = 0.01;

/// The bonded 400-disc ring sample with its K_s and n.
fn ring() -> &'static (Simulation<Ring>, f64, f64) {
    static SAMPLE: OnceLock<(Simulation<Ring>, f64, f64)> = OnceLock::new();
    SAMPLE.get_or_init(|| {
        let spec = BondedSampleSpec::default();
        let sim = bonded_ring_sample(&spec).unwrap();
        let bulk = drained_bulk_modulus(&sim, spec.stress, STEP).unwrap();
        let porosity = ring_porosity(&sim).unwrap();
        (sim, bulk, porosity)
    })
}

#[test]
fn skempton_b_matches_the_2d_poroelastic_prediction_from_0_2_to_0_99() {
    let (sample, bulk, porosity) = ring();
    let stress = BondedSampleSpec::default().stress;
    // Measured K_s of this sample (docs/dem.md: 25.53 MPa).
    assert!((bulk / 25.53e6 - 1.0).abs() < 0.01, "K_s = {bulk}");
    for target in [0.2, 0.5, 0.9, 0.99] {
        let b_f = fluid_bulk_modulus_for(target, *bulk, *porosity);
        let point = skempton_point(sample, stress, *bulk, b_f, STEP).unwrap();
        println!("{point:?}");
        // n is re-measured after 200 more steps on the clone: equal to ~1e-6.
        assert!((point.predicted / target - 1.0).abs() < 1e-4);
        // The fluid loads the whole ring, also where grains overlap it (3.9 % of its
        // length here; unloaded, B would tend to 1/0.961 = 1.04), so the ring reads
        // p′ + ū and the continuum prediction holds within 3 % at every B_f. Measured
        // −2.4 % (B = 0.2) to −0.03 % (0.99): the pores lose λ ≈ 0.97 of the ring's area
        // change, since the grains' overlaps grow as the sample is compressed.
        assert!(
            point.relative_error().abs() < 0.03,
            "B_f {b_f}: measured {} predicted {}",
            point.measured,
            point.predicted
        );
        // With the measured λ, λ(B_f/n)/(K_s + λ B_f/n) is met to 2e-4 (measured); the
        // residual is the equilibrium tolerance, 1e-3 of the step.
        assert!(
            point.relative_error_discrete().abs() < 2e-3,
            "B_f {b_f}: measured {} discrete prediction {}",
            point.measured,
            point.predicted_discrete
        );
        assert!(point.wetted_fraction > 0.9 && point.wetted_fraction < 1.0);
        assert!(point.pore_area_ratio > 0.9 && point.pore_area_ratio < 1.0);
        assert!(point.fluid_balance_error < 1e-12, "{point:?}");
    }
}

#[test]
fn bonded_oedometer_consolidation_follows_terzaghi_from_the_measured_undrained_pressure() {
    use poredem::poroelastic::{ConsolidationSettings, bonded_oedometer_sample, consolidation};
    let spec = BondedSampleSpec {
        seed: 5,
        ..BondedSampleSpec::default()
    };
    let sample = bonded_oedometer_sample(&spec, 1.5).unwrap();
    // H_d²/c_v = 10 ms keeps the run to ~1.2e5 steps; the servo ramp then lasts
    // T_v ≈ 8e-3. The example uses 50 ms (ramp T_v = 1.6e-3).
    let settings = ConsolidationSettings {
        consolidation_time: 0.01,
        time_factors: vec![0.05, 0.1, 0.2, 0.5, 1.0, 2.0],
        ..ConsolidationSettings::default()
    };
    let result = consolidation(&sample, &settings).unwrap();
    let s = &result.scale;
    println!("{s:?}");
    println!("ramp T_v {}", result.ramp_time_factor);
    assert!(
        result.ramp_time_factor < 0.02,
        "{}",
        result.ramp_time_factor
    );
    // Σw + outflow, checked every 100 steps and at every profile.
    assert!(result.fluid_balance_error < 1e-12);
    // The drained M of this sample (docs/dem.md: 37.2 MPa).
    assert!((s.constrained_modulus / 37.2e6 - 1.0).abs() < 0.01);
    // u0 is measured on an undrained clone; the pores lose λ ≈ 0.97 of the box's area
    // change, so it lies ~2 % below the continuum's (measured 0.704 Δσ against 0.719).
    assert!(
        (s.initial_pressure / s.continuum_initial_pressure - 0.98).abs() < 0.02,
        "{} {}",
        s.initial_pressure,
        s.continuum_initial_pressure
    );
    for p in &result.profiles {
        println!(
            "T_v {:.3}: worst |ū − u_T|/u0 {:.4}, settlement {:.4e} / {:.4e}",
            p.time_factor,
            p.worst_pressure_error(),
            p.settlement,
            p.terzaghi_settlement
        );
        assert!(p.worst_pressure_error() < 0.05, "{p:?}");
        // Pressure decreases with depth towards the drained platen.
        assert!(p.measured.windows(2).all(|w| w[1] >= w[0] - 0.01), "{p:?}");
    }
    // Pressures dissipate monotonically.
    for w in result.profiles.windows(2) {
        let (a, b) = (&w[0].measured, &w[1].measured);
        assert!(a.iter().zip(b).all(|(x, y)| y < x), "{a:?} {b:?}");
    }
    // By T_v = 2 (U = 0.9993) the settlement is final: Δσ H/M within 2 %.
    let last = result.profiles.last().unwrap();
    let final_settlement = s.stress_step * s.height / s.constrained_modulus;
    println!(
        "final settlement {:.4e} / {final_settlement:.4e}",
        last.settlement
    );
    assert!(
        (last.settlement / final_settlement - 1.0).abs() < 0.02,
        "{} {final_settlement}",
        last.settlement
    );
}
