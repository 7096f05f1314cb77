//! The global damping's frame (`DampingFrame`): a free disc relaxes onto the ring's
//! affine velocity field along the closed-form solution of `ẍ = −α(ẋ − λx)`, and in a
//! sheared packing damping the absolute velocity adds the predicted viscous stress
//! `(α/(A t)) Σ m L(x − c) ⊗ (x − c)` to the boundary stress while damping relative to the
//! affine field does not.

use glam::DVec2;
use poredem_dem::{
    CompactionSettings, DampingFrame, DemParameters, ParticleSet, Ring, RingControl, SampleSpec,
    Simulation, Tensor2, generate_sample, isotropic_compaction,
};
use poredem_geometry::Ellipse;

const RATE: f64 = 20.0;

/// Position at time `t` of `ẍ = −α(ẋ − λx)` from rest at `x0`.
fn relaxed_position(x0: f64, alpha: f64, lambda: f64, t: f64) -> f64 {
    let root = (alpha * alpha + 4.0 * alpha * lambda).sqrt();
    let (s1, s2) = (0.5 * (-alpha + root), 0.5 * (-alpha - root));
    x0 * (s2 * (s1 * t).exp() - s1 * (s2 * t).exp()) / (s2 - s1)
}

fn free_disc(frame: DampingFrame) -> (Simulation<Ring>, DVec2, f64) {
    let params = DemParameters {
        global_damping: 5e3,
        global_damping_frame: frame,
        ..DemParameters::default()
    };
    let start = DVec2::new(3e-3, 2e-3);
    let mut set = ParticleSet::new();
    set.push(
        Ellipse::disc(start, 0.2e-3).unwrap(),
        params.density,
        params.thickness,
        0.5,
    )
    .unwrap();
    let mut ring = Ring::new(DVec2::ZERO, 10e-3, 64, 0.5).unwrap();
    ring.set_control(RingControl::constant_volume(RATE))
        .unwrap();
    let mut sim = Simulation::new(params, set, ring).unwrap();
    let steps = 20_000;
    let duration = 0.01;
    sim.set_time_step(duration / steps as f64).unwrap();
    sim.run(steps).unwrap();
    (sim, start, duration)
}

#[test]
fn a_free_disc_follows_the_affine_field_along_the_closed_form() {
    let (sim, start, duration) = free_disc(DampingFrame::Affine);
    let alpha = sim.params().global_damping;
    let x = sim.particles().centres()[0];
    // Compression-positive rates (−ε̇, ε̇): the field extends x and shortens y.
    let expected = DVec2::new(
        relaxed_position(start.x, alpha, RATE, duration),
        relaxed_position(start.y, alpha, -RATE, duration),
    );
    let moved = expected - start;
    assert!(moved.x > 5e-4 * start.x && moved.y < -5e-4 * start.y);
    let error = (x - expected).abs() / moved.abs();
    // The field lags the ring by one step of 20,000 and leapfrog is second order.
    assert!(error.max_element() < 2e-3, "{x} vs {expected}: {error}");
}

#[test]
fn a_free_disc_stays_put_when_the_absolute_velocity_is_damped() {
    let (sim, start, _) = free_disc(DampingFrame::Rest);
    assert_eq!(sim.particles().centres()[0], start);
}

/// `(α/(A t)) Σ m L r ⊗ r` with `r = x − c`: the stress the walls must add to drag every
/// particle along the affine field against damping of its absolute velocity.
fn predicted_drag_stress(sim: &Simulation<Ring>) -> Tensor2 {
    let ring = sim.boundary();
    let rates = ring.strain_rates();
    let particles = sim.particles();
    let mut sum = Tensor2::ZERO;
    for i in 0..particles.len() {
        let r = particles.centres()[i] - ring.centre();
        let pull = DVec2::new(-rates.x * r.x, -rates.y * r.y) * particles.masses()[i];
        sum += Tensor2::outer(pull, r);
    }
    let area = ring.area() * sim.params().thickness;
    // Compression positive: a wall pushing a particle inward along −r adds compression.
    sum.scaled(-sim.params().global_damping / area)
}

fn sheared(frame: DampingFrame) -> (f64, f64) {
    const CONFINING: f64 = 1e5;
    let mut params = DemParameters::default();
    params.contact.normal_stiffness = 1000.0 * CONFINING * params.thickness;
    let spec = SampleSpec {
        particle_count: 300,
        seed: 5,
        ..SampleSpec::default()
    };
    let mut sim = generate_sample(&spec, &params).unwrap();
    let settings = CompactionSettings::for_sample(&sim, CONFINING, 1e-2).unwrap();
    isotropic_compaction(&mut sim, &settings).unwrap();
    params.global_damping_frame = frame;
    sim.set_params(params).unwrap();
    // Inertial number 1e-3 at σ_c = 100 kPa, D50 = 0.44 mm.
    let rate = 1e-3 / (0.44e-3 * (2650.0 / CONFINING).sqrt());
    sim.boundary_mut()
        .set_control(RingControl::constant_volume(rate))
        .unwrap();
    // 0.5 % to reach the steady drag, then average over the next 0.5 %.
    let step_strain = rate * sim.time_step();
    let steps = (0.005 / step_strain) as u64;
    sim.run(steps).unwrap();
    let (mut measured, mut predicted) = (0.0, 0.0);
    let samples = 200;
    for _ in 0..samples {
        sim.run(steps / samples).unwrap();
        let total = sim.boundary_stress();
        let contact = sim.contact_stress();
        measured += (total.deviator() - contact.deviator()) / samples as f64;
        predicted += predicted_drag_stress(&sim).deviator() / samples as f64;
    }
    (measured, predicted)
}

#[test]
fn affine_damping_removes_the_viscous_boundary_stress_of_a_sheared_packing() {
    let (rest, predicted) = sheared(DampingFrame::Rest);
    let (affine, _) = sheared(DampingFrame::Affine);
    eprintln!(
        "q_ring − q_contact: rest {rest:.1} Pa (predicted {predicted:.1}), affine {affine:.1} Pa"
    );
    assert!(predicted > 500.0, "{predicted}");
    assert!(
        (rest / predicted - 1.0).abs() < 0.2,
        "{rest} vs {predicted}"
    );
    assert!(affine.abs() < 0.15 * predicted, "{affine} vs {predicted}");
}
