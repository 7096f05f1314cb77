//! Two-body mechanics against closed forms: energy conservation and its convergence order,
//! the global-damping update, Coulomb sliding and sticking, a particle pressed into a
//! wedge of two segments, and the moment of an eccentric normal force on an ellipse.

use glam::DVec2;
use poredem_dem::{ContactDamping, DemParameters, FixedWalls, ParticleSet, Simulation, WallSet};
use poredem_geometry::Ellipse;

const RADIUS: f64 = 1e-3;
const STIFFNESS: f64 = 1e5;

fn params(frac: f64) -> DemParameters {
    let mut p = DemParameters::default();
    p.contact.normal_stiffness = STIFFNESS;
    p.contact.damping = ContactDamping::StiffnessProportional { beta: 0.0 };
    p.global_damping = 0.0;
    p.time_step_fraction = frac;
    p.thickness = 1e-3;
    p.verlet_skin = 0.2 * RADIUS;
    p
}

/// Head-on impact of two equal discs at ±v0, the gap closing `3 + phase` steps after the
/// start (`phase` in [0, 1) moves the instant of first touch within a step). Returns
/// (relative energy error after separation, largest relative error of the synchronous
/// energy during contact).
fn impact_energy_error(frac: f64, phase: f64) -> (f64, f64) {
    let p = params(frac);
    let v0 = 0.05;
    let mut set = ParticleSet::new();
    let probe = Ellipse::disc(DVec2::ZERO, RADIUS).unwrap();
    let m = probe.mass(p.density, p.thickness);
    let dt = frac * 2.0 * (m / STIFFNESS).sqrt();
    let gap = 2.0 * v0 * dt * (3.0 + phase);
    for (x, v) in [(-(RADIUS + 0.5 * gap), v0), (RADIUS + 0.5 * gap, -v0)] {
        let i = set
            .push(
                Ellipse::disc(DVec2::new(x, 0.0), RADIUS).unwrap(),
                p.density,
                p.thickness,
                0.5,
            )
            .unwrap();
        set.set_velocity(i, DVec2::new(v, 0.0), 0.0).unwrap();
    }
    let mut sim = Simulation::new(p, set, FixedWalls::none()).unwrap();
    assert!((sim.time_step() / dt - 1.0).abs() < 1e-12);
    let initial = 2.0 * 0.5 * m * v0 * v0;
    // Contact lasts π sqrt(m_eff/k) with m_eff = m/2.
    let duration = std::f64::consts::PI * (0.5 * m / STIFFNESS).sqrt();
    let steps = (duration / dt) as u64 + 12;
    let mut worst_during = 0.0f64;
    let mut previous: Vec<DVec2> = sim.particles().velocities().to_vec();
    for _ in 0..steps {
        // Energy at integer time N: positions x_N, velocity (v_{N−½} + v_{N+½})/2.
        let overlap =
            2.0 * RADIUS - sim.particles().centres()[0].distance(sim.particles().centres()[1]);
        sim.step().unwrap();
        let now = sim.particles().velocities();
        let kinetic: f64 = (0..2)
            .map(|i| 0.5 * m * (0.5 * (previous[i] + now[i])).length_squared())
            .sum();
        let potential = 0.5 * STIFFNESS * overlap.max(0.0).powi(2);
        worst_during = worst_during.max(((kinetic + potential) / initial - 1.0).abs());
        previous = now.to_vec();
    }
    assert!(sim.contacts().is_empty(), "discs still in contact");
    assert!(sim.particles().velocities()[0].x < 0.0, "they bounced");
    let after = sim.kinetic_energy();
    ((after / initial - 1.0).abs(), worst_during)
}

#[test]
fn undamped_impact_conserves_energy_to_second_order_in_the_time_step() {
    // The error of one impact depends on where contact starts within a step, so take the
    // envelope over 16 such phases at each Δt.
    let envelope = |frac: f64| {
        (0..16).fold((0.0f64, 0.0f64), |(after, during), k| {
            let (a, d) = impact_energy_error(frac, k as f64 / 16.0);
            (after.max(a), during.max(d))
        })
    };
    let errors: Vec<(f64, f64)> = [0.08, 0.04, 0.02].iter().map(|&f| envelope(f)).collect();
    println!("energy error envelopes (after, during) at FRAC 0.08, 0.04, 0.02: {errors:?}");
    for (after, during) in &errors {
        assert!(*after < 2e-2 && *during < 2e-2, "errors {errors:?}");
    }
    // Halving Δt divides the energy error during contact by 4: second order.
    for pair in errors.windows(2) {
        let order = (pair[0].1 / pair[1].1).log2();
        assert!((order - 2.0).abs() < 0.25, "order {order} from {errors:?}");
    }
    // After separation the error stays inside that O(Δt²) envelope. (Its own value jumps
    // with the phase at which contact ends within a step, so it has no clean ratio.)
    for (after, during) in &errors {
        assert!(after <= during, "{errors:?}");
    }
    assert!(errors[2].0 < errors[0].0 / 4.0, "{errors:?}");
}

#[test]
fn global_damping_decays_velocities_exactly_as_the_corrected_update() {
    let mut p = params(0.1);
    p.global_damping = 2e3;
    p.rotational_damping_factor = 3.0;
    let mut set = ParticleSet::new();
    let shape = Ellipse::new(DVec2::ZERO, 0.3, 2.0 * RADIUS, RADIUS).unwrap();
    let i = set.push(shape, p.density, p.thickness, 0.5).unwrap();
    set.set_velocity(i, DVec2::new(0.3, -0.1), 20.0).unwrap();
    let mut sim = Simulation::new(p, set, FixedWalls::none()).unwrap();
    let dt = sim.time_step();
    let steps = 2000;
    sim.run(steps).unwrap();
    let alpha = p.global_damping;
    let factor = |a: f64| (1.0 - 0.5 * a * dt) / (1.0 + 0.5 * a * dt);
    let expected_v = DVec2::new(0.3, -0.1) * factor(alpha).powi(steps as i32);
    let expected_w = 20.0 * factor(3.0 * alpha).powi(steps as i32);
    let v = sim.particles().velocities()[0];
    let w = sim.particles().angular_velocities()[0];
    assert!(
        (v - expected_v).length() <= 1e-12 * expected_v.length(),
        "{v} vs {expected_v}"
    );
    assert!((w / expected_w - 1.0).abs() < 1e-12, "{w} vs {expected_w}");
    // And the update tracks exp(−α t) to O((αΔt)²) per unit time.
    let t = steps as f64 * dt;
    let continuous = 0.3 * (-alpha * t).exp();
    let relative = (v.x / continuous - 1.0).abs();
    assert!(relative < (alpha * dt).powi(2) * alpha * t, "{relative}");
    assert!(v.x < 0.3 * 0.5, "the velocity decayed");
}

/// A disc on a horizontal frictional segment, pressed down by `press` (N) and pushed
/// along +x by `push` (N). `locked` gives it a huge inertia so it cannot roll.
fn block_on_segment(push: f64, press: f64, locked: bool, beta: f64) -> Simulation<FixedWalls> {
    let mut p = params(0.1);
    p.contact.damping = ContactDamping::StiffnessProportional { beta };
    let walls = WallSet::open_segments(
        &[(
            DVec2::new(-50.0 * RADIUS, 0.0),
            DVec2::new(50.0 * RADIUS, 0.0),
        )],
        0.4,
    )
    .unwrap();
    let overlap = press / STIFFNESS;
    let shape = Ellipse::disc(DVec2::new(0.0, RADIUS - overlap), RADIUS).unwrap();
    let mut set = ParticleSet::new();
    let mass = shape.mass(p.density, p.thickness);
    let inertia = if locked {
        1e12 * shape.inertia(mass)
    } else {
        shape.inertia(mass)
    };
    set.push_with_mass(shape, mass, inertia, 0.6).unwrap();
    let mut sim = Simulation::new(p, set, FixedWalls::new(walls)).unwrap();
    sim.external_forces_mut()[0] = DVec2::new(push, -press);
    sim
}

#[test]
fn a_block_sliding_on_a_segment_feels_exactly_coulomb_friction() {
    let (press, mu) = (0.02, 0.4); // wall μ 0.4 < particle μ 0.6: the smaller one applies
    let push = 5.0 * mu * press; // above 3 μ F_n, so a free disc slides while it spins up
    let mut sim = block_on_segment(push, press, false, 0.0);
    let (m, inertia) = (sim.particles().masses()[0], sim.particles().inertias()[0]);
    let dt = sim.time_step();
    // The tangential spring loads up to μ F_n in the first few steps, then the block slides.
    let mut loading = 0;
    while !sim.contacts().iter().next().is_some_and(|c| c.sliding) {
        sim.step().unwrap();
        loading += 1;
        assert!(loading < 100, "never started sliding");
    }
    let v_start = sim.particles().velocities()[0];
    let w_start = sim.particles().angular_velocities()[0];
    let steps = 400u64;
    for _ in 0..steps {
        sim.step().unwrap();
        let Some(c) = sim.contacts().iter().next() else {
            panic!(
                "lost contact at {:?}, v {:?}, candidates {}",
                sim.particles().centres(),
                sim.particles().velocities(),
                sim.contacts().candidate_count()
            );
        };
        assert!(c.sliding);
        // (δ = F/k_n is 2e-4 r, so r − y carries ~1e-12 relative rounding.)
        assert!(
            (c.normal_force - press).abs() < 1e-10 * press,
            "{}",
            c.normal_force
        );
        // Force on the wall is +μ F_n along +x (the block drags it), i.e. −μ F_n on the block.
        assert_eq!(c.force.x, mu * c.normal_force, "exactly μ F_n");
        assert_eq!(c.tangential_force.abs(), mu * c.normal_force);
    }
    // While sliding: m dv/dt = push − μ F_n, I dω/dt = −μ F_n r (clockwise), exactly.
    let t = steps as f64 * dt;
    let dv = sim.particles().velocities()[0] - v_start;
    let dw = sim.particles().angular_velocities()[0] - w_start;
    let expected_v = (push - mu * press) / m * t;
    // The lever is centre to contact point, the midpoint of the two support points:
    // r − δ/2.
    let lever = RADIUS - 0.5 * press / STIFFNESS;
    let expected_w = -mu * press * lever / inertia * t;
    assert!(
        (dv.x / expected_v - 1.0).abs() < 1e-9,
        "{} vs {expected_v}",
        dv.x
    );
    assert!(dv.y.abs() < 1e-12 * expected_v);
    assert!((dw / expected_w - 1.0).abs() < 1e-9, "{dw} vs {expected_w}");
}

#[test]
fn a_block_pushed_below_the_friction_limit_sticks_with_the_pushing_force() {
    let (press, mu) = (2.0, 0.4);
    let push = 0.5 * mu * press;
    let mut sim = block_on_segment(push, press, true, 0.0);
    // A contact dashpot bleeds the tangential oscillation; β = 0.2 of its period.
    let m = sim.particles().masses()[0];
    let period = std::f64::consts::TAU * (m / (0.5 * STIFFNESS)).sqrt();
    let beta = 0.2 * period;
    let mut p = *sim.params();
    p.contact.damping = ContactDamping::StiffnessProportional { beta };
    sim.set_params(p).unwrap();
    let steps = (60.0 * period / sim.time_step()) as u64;
    sim.run(steps).unwrap();
    let c = sim.contacts().iter().next().unwrap();
    assert!(!c.sliding);
    assert!(
        (c.force.x - push).abs() < 1e-6 * push,
        "{} vs {push}",
        c.force.x
    );
    assert!(sim.particles().velocities()[0].length() < 1e-9);
    // The static tangential displacement is F/k_s.
    let x = sim.particles().centres()[0].x;
    assert!((x / (push / (0.5 * STIFFNESS)) - 1.0).abs() < 1e-3, "{x}");
}

#[test]
fn a_disc_pressed_into_a_frictionless_wedge_reaches_the_static_solution() {
    let mut p = params(0.1);
    p.global_damping = 0.0;
    let half_angle = 35f64.to_radians(); // each wall's angle from the horizontal
    let (c, s) = (half_angle.cos(), half_angle.sin());
    let reach = 20.0 * RADIUS;
    // Left wall from upper-left down to the apex, right wall from the apex up: the inner
    // sides (left of p0 → p1) face the disc above the apex.
    let walls = WallSet::open_segments(
        &[
            (DVec2::new(-c, s) * reach, DVec2::ZERO),
            (DVec2::ZERO, DVec2::new(c, s) * reach),
        ],
        0.0,
    )
    .unwrap();
    let press = 3.0;
    // Height of the centre when just touching both walls: r / cos(half_angle).
    let touching = RADIUS / c;
    let shape = Ellipse::disc(DVec2::new(0.1 * RADIUS, touching + 0.05 * RADIUS), RADIUS).unwrap();
    let mut set = ParticleSet::new();
    set.push(shape, p.density, p.thickness, 0.5).unwrap();
    let mut sim = Simulation::new(p, set, FixedWalls::new(walls)).unwrap();
    let m = sim.particles().masses()[0];
    let period = std::f64::consts::TAU * (m / STIFFNESS).sqrt();
    let mut settled = *sim.params();
    settled.global_damping = 4.0 / period;
    sim.set_params(settled).unwrap();
    sim.external_forces_mut()[0] = DVec2::new(0.0, -press);
    sim.run((200.0 * period / sim.time_step()) as u64).unwrap();
    // Statics: 2 N cos(half_angle) = F, and each overlap is N/k_n.
    let normal = press / (2.0 * c);
    let overlap = normal / STIFFNESS;
    let expected_height = (RADIUS - overlap) / c;
    let centre = sim.particles().centres()[0];
    assert!(centre.x.abs() < 1e-9 * RADIUS, "{centre}");
    assert!(
        (centre.y - expected_height).abs() < 1e-9 * RADIUS,
        "{} vs {expected_height}",
        centre.y
    );
    let forces: Vec<f64> = sim.contacts().iter().map(|c| c.normal_force).collect();
    assert_eq!(forces.len(), 2);
    for f in forces {
        assert!((f / normal - 1.0).abs() < 1e-7, "{f} vs {normal}");
    }
}

/// Lowest point of an ellipse, from the parametric outline (independent of the contact
/// routine): minimise y(t) = a cos t e1y + b sin t e2y.
fn lowest_point(e: &Ellipse) -> DVec2 {
    let (e1, e2) = e.axes();
    let t = (e.b() * e2.y).atan2(e.a() * e1.y) + std::f64::consts::PI;
    e.centre() + e.a() * t.cos() * e1 + e.b() * t.sin() * e2
}

#[test]
fn an_eccentric_normal_force_turns_a_tilted_ellipse_flat_with_the_lever_arm_torque() {
    let mut p = params(0.1);
    p.friction = 0.0;
    let walls = WallSet::open_segments(
        &[(
            DVec2::new(-50.0 * RADIUS, 0.0),
            DVec2::new(50.0 * RADIUS, 0.0),
        )],
        0.0,
    )
    .unwrap();
    let tilt = 30f64.to_radians();
    let (a, b) = (2.0 * RADIUS, RADIUS);
    let probe = Ellipse::new(DVec2::ZERO, tilt, a, b).unwrap();
    let bottom = lowest_point(&probe);
    let overlap = 1e-3 * b;
    let centre = DVec2::new(0.0, -bottom.y - overlap);
    let shape = Ellipse::new(centre, tilt, a, b).unwrap();
    let mut set = ParticleSet::new();
    set.push(shape, p.density, p.thickness, 0.0).unwrap();
    let mut sim = Simulation::new(p, set, FixedWalls::new(walls)).unwrap();
    sim.step().unwrap();
    let c = sim.contacts().iter().next().unwrap();
    let force = STIFFNESS * overlap;
    assert!((c.normal_force / force - 1.0).abs() < 1e-9);
    // Torque l × F with l the horizontal offset of the contact point and F = (0, F_n).
    let lever = bottom.x;
    assert!(
        lever < 0.0,
        "contact point left of the centre for a +30° tilt"
    );
    let inertia = sim.particles().inertias()[0];
    let expected = lever * force * sim.time_step() / inertia;
    let w = sim.particles().angular_velocities()[0];
    assert!(w < 0.0, "turns clockwise, towards lying flat");
    assert!((w / expected - 1.0).abs() < 1e-9, "{w} vs {expected}");

    // Pressed down with damping, it ends flat on its major axis with overlap F/k_n.
    let m = sim.particles().masses()[0];
    let period = std::f64::consts::TAU * (m / STIFFNESS).sqrt();
    let mut damped = *sim.params();
    damped.global_damping = 2.0 / period;
    sim.set_params(damped).unwrap();
    let press = 1.0;
    sim.external_forces_mut()[0] = DVec2::new(0.0, -press);
    sim.run((400.0 * period / sim.time_step()) as u64).unwrap();
    let angle = sim.particles().angles()[0].rem_euclid(std::f64::consts::PI);
    let off_flat = angle.min(std::f64::consts::PI - angle);
    assert!(off_flat < 1e-6, "angle {angle}");
    let height = sim.particles().centres()[0].y;
    assert!(
        (height - (b - press / STIFFNESS)).abs() < 1e-9 * b,
        "{height}"
    );
}

/// Linear and angular momentum `Σ m v`, `Σ (m x × v + I ω)` (about the origin).
fn momenta(sim: &Simulation<FixedWalls>) -> (DVec2, f64) {
    let p = sim.particles();
    let mut linear = DVec2::ZERO;
    let mut angular = 0.0;
    for i in 0..p.len() {
        let momentum = p.masses()[i] * p.velocities()[i];
        linear += momentum;
        angular += p.centres()[i].perp_dot(momentum) + p.inertias()[i] * p.angular_velocities()[i];
    }
    (linear, angular)
}

proptest::proptest! {
    #![proptest_config(proptest::prelude::ProptestConfig::with_cases(16))]

    /// With forces ±F at a common contact point and moments l × F, every contact conserves
    /// linear and angular momentum — for ellipses too, whose normal forces have lever arms
    /// — with friction and contact damping on. (Leap-frog: the change of
    /// Σ m x_N × v_{N+½} + I ω over a step is Δt Σ (x × F + l × F) = 0.)
    #[test]
    fn collisions_of_discs_and_ellipses_conserve_linear_and_angular_momentum(
        bodies in proptest::collection::vec(
            (0.0..1.0f64, 1.0..1.8f64, -3.0..3.0f64, -0.5..0.5f64, -0.5..0.5f64, -200.0..200.0f64),
            2..12,
        ),
        seed_angle in 0.0..6.0f64,
    ) {
        let mut p = params(0.05);
        p.contact.damping = ContactDamping::StiffnessProportional { beta: 1e-6 };
        let mut set = ParticleSet::new();
        // A cluster on a lattice just wider than the largest body, converging on its
        // centre, so the bodies collide many times within the run.
        let spacing = 2.0 * RADIUS * 1.8f64.sqrt() * 1.02;
        let lattice = |k: usize| DVec2::new((k % 4) as f64, (k / 4) as f64) * spacing;
        let centre = (0..bodies.len()).map(lattice).sum::<DVec2>() / bodies.len() as f64;
        for (k, &(size, aspect, angle, vx, vy, w)) in bodies.iter().enumerate() {
            let r = RADIUS * (0.6 + 0.4 * size);
            let (a, b) = if k % 2 == 0 { (r, r) } else { (r * aspect.sqrt(), r / aspect.sqrt()) };
            let x = lattice(k);
            let shape = Ellipse::new(x, angle + seed_angle, a, b).unwrap();
            let i = set.push(shape, p.density, p.thickness, 0.5).unwrap();
            let inward = (centre - x) * 4000.0;
            set.set_velocity(i, DVec2::new(vx, vy) + inward, w).unwrap();
        }
        let mut sim = Simulation::new(p, set, FixedWalls::none()).unwrap();
        let (linear0, angular0) = momenta(&sim);
        let scale = sim.particles().masses().iter().sum::<f64>() * 0.5;
        let mut contact_steps = 0;
        let mut ellipse_contacts = 0;
        for _ in 0..400 {
            sim.step().unwrap();
            contact_steps += usize::from(!sim.contacts().is_empty());
            ellipse_contacts += sim
                .contacts()
                .iter()
                .filter(|c| {
                    [c.pair.a, c.pair.b]
                        .iter()
                        .any(|b| matches!(b, poredem_dem::Body::Particle(i) if i % 2 == 1))
                })
                .count();
        }
        proptest::prop_assert!(contact_steps >= 10, "only {contact_steps} steps with contacts");
        proptest::prop_assert!(ellipse_contacts > 0, "no ellipse was hit");
        let (linear, angular) = momenta(&sim);
        proptest::prop_assert!((linear - linear0).length() <= 1e-12 * scale, "{linear} vs {linear0}");
        proptest::prop_assert!((angular - angular0).abs() <= 1e-12 * scale * 10.0 * RADIUS, "{angular} vs {angular0}");
    }
}

/// `step_with` with a hook that does nothing is `step`, bit for bit; a force the hook writes
/// acts in the same step, with the contacts of that step visible to the hook.
#[test]
fn a_load_written_between_forces_and_integration_acts_in_the_same_step() {
    let build = || {
        let p = params(0.1);
        let mut set = ParticleSet::new();
        for x in [-0.999 * RADIUS, 0.999 * RADIUS] {
            set.push(
                Ellipse::disc(DVec2::new(x, 0.0), RADIUS).unwrap(),
                p.density,
                p.thickness,
                0.5,
            )
            .unwrap();
        }
        Simulation::new(p, set, FixedWalls::none()).unwrap()
    };
    let (mut plain, mut hooked) = (build(), build());
    for _ in 0..20 {
        plain.step().unwrap();
        hooked
            .step_with(|_| Ok::<(), poredem_dem::DemError>(()))
            .unwrap();
    }
    assert_eq!(plain.particles().centres(), hooked.particles().centres());
    assert_eq!(
        plain.particles().velocities(),
        hooked.particles().velocities()
    );
    assert_eq!(plain.step_count(), hooked.step_count());

    // A hook that applies minus the
    // contact force of this very step to the two overlapping discs leaves both at rest
    // (no damping, no other load).
    let mut balanced = build();
    let mut seen = 0;
    for _ in 0..5 {
        balanced
            .step_with(|sim| {
                let contacts: Vec<_> = sim.contacts().iter().collect();
                seen = contacts.len();
                let f = contacts[0].force; // on body B = particle 1
                let ext = sim.external_forces_mut();
                ext[0] = f;
                ext[1] = -f;
                Ok::<(), poredem_dem::DemError>(())
            })
            .unwrap();
    }
    assert_eq!(seen, 1);
    for v in balanced.particles().velocities() {
        assert!(v.length() < 1e-15, "velocity {v} of a balanced disc");
    }
}
