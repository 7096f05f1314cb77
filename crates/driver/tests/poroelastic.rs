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

/// Discs of both samples: the acceptance size of issue 11 (1,000–3,000).
const PARTICLES: usize = 1000;

/// The bonded 1,000-disc ring sample with its K_s and n.
fn ring() -> &'static (Simulation<Ring>, f64, f64) {
    static SAMPLE: OnceLock<(Simulation<Ring>, f64, f64)> = OnceLock::new();
    SAMPLE.get_or_init(|| {
        let spec = BondedSampleSpec {
            particles: PARTICLES,
            ..BondedSampleSpec::default()
        };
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
    // Measured K_s of this sample (`cargo run --release -p poredem --example skempton --
    // 1000`: 26.26 MPa, 1,543 bonds).
    assert!((bulk / 26.26e6 - 1.0).abs() < 0.01, "K_s = {bulk}");
    for target in [0.2, 0.5, 0.9, 0.99] {
        let b_f = fluid_bulk_modulus_for(target, *bulk, *porosity);
        let point = skempton_point(sample, stress, *bulk, b_f, STEP).unwrap();
        println!("{point:?}");
        // n is re-measured after 200 more steps on the clone: equal to ~1e-6.
        assert!((point.predicted / target - 1.0).abs() < 1e-4);
        // The fluid loads the whole ring, also where grains overlap it (4.3 % of its
        // length here; unloaded, B would tend to 1/0.957 = 1.045), so the ring reads
        // p′ + ū and the continuum prediction holds within 3 % at every B_f. Measured
        // −2.4 % (B = 0.2) to −0.1 % (0.99): the pores lose λ ≈ 0.97 of the ring's area
        // change, since the grains' overlaps grow as the sample is compressed.
        assert!(
            point.relative_error().abs() < 0.03,
            "B_f {b_f}: measured {} predicted {}",
            point.measured,
            point.predicted
        );
        // With the measured λ, λ(B_f/n)/(K_s + λ B_f/n) is met to 8e-4 (measured); the
        // residual is what the equilibrium criterion leaves of the slowest mode.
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
        particles: PARTICLES,
        seed: 5,
        ..BondedSampleSpec::default()
    };
    let sample = bonded_oedometer_sample(&spec, 1.5).unwrap();
    // H_d²/c_v = 10 ms keeps the run to ~6.8e4 steps to T_v = 1 (the example's default
    // is 50 ms); then conductances ×10 to the drained end state.
    let settings = ConsolidationSettings {
        consolidation_time: 0.01,
        ..ConsolidationSettings::default()
    };
    let result = consolidation(&sample, &settings).unwrap();
    let s = &result.scale;
    println!("{s:?}");
    println!(
        "ramp T_v {}, {} steps + {} to the end state",
        result.ramp_time_factor, result.steps, result.tail_steps
    );
    // The platen carries the step within 1 % before the first compared time factor
    // (measured T_v = 0.040: the servo approaches without its integral part, which
    // would overshoot) and stays there.
    assert!(
        result.ramp_time_factor < settings.time_factors[0],
        "{}",
        result.ramp_time_factor
    );
    let target = settings.stress * (1.0 + settings.relative_step);
    let worst_platen = result
        .series
        .iter()
        .filter(|r| r.time_factor >= settings.time_factors[0])
        .map(|r| (r.platen_stress - target).abs() / s.stress_step)
        .fold(0.0, f64::max);
    println!("largest |σ_p − target|/Δσ from T_v = 0.05 on: {worst_platen:.4}");
    assert!(worst_platen < 0.01, "{worst_platen}");
    // Σw + outflow, checked every 100 steps, at every profile and in the tail.
    assert!(result.fluid_balance_error < 1e-12);
    // The drained M of this sample (the example at 1,000 discs: 36.92 MPa).
    assert!((s.constrained_modulus / 36.92e6 - 1.0).abs() < 0.01);
    // u0 is measured on an undrained clone; the pores lose λ ≈ 0.97 of the box's area
    // change, so it lies ~2 % below the continuum's (measured 0.712 Δσ against 0.724).
    assert!(
        (s.initial_pressure / s.continuum_initial_pressure - 0.98).abs() < 0.02,
        "{} {}",
        s.initial_pressure,
        s.continuum_initial_pressure
    );
    assert_eq!(result.profiles.len(), settings.time_factors.len());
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
    // At the drained end state (mean excess pressure within 1e-3 of u0) the settlement is
    // final: Δσ H/M within 2 %.
    assert!(result.final_mean_pressure.abs() <= 1e-3 * s.initial_pressure);
    let final_settlement = s.stress_step * s.height / s.constrained_modulus;
    println!(
        "final settlement {:.4e} / {final_settlement:.4e}",
        result.final_settlement
    );
    assert!(
        (result.final_settlement / final_settlement - 1.0).abs() < 0.02,
        "{} {final_settlement}",
        result.final_settlement
    );
}
