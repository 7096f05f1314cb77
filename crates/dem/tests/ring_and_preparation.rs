//! The ring boundary and the sample preparation procedures: the stress servo reaches its
//! target, contact and boundary stresses agree at equilibrium, pore-pressure loads on the
//! ring enter the total stress exactly, results do not depend on the thread count or on
//! where the net forces are completed (`run` or `step_with`), the
//! contact events track the contact set exactly, floater removal loosens a sample, and bad
//! input is rejected with the field named.

use std::collections::BTreeSet;
use std::sync::OnceLock;

use glam::DVec2;
use poredem_dem::{
    Body, CompactionSettings, ContactPair, DemError, DemParameters, EquilibriumReport, FixedWalls,
    FloaterRemoval, Gradation, MoistTampingSettings, ParticleSet, Recompaction, Ring, RingControl,
    SampleSpec, Simulation, generate_sample, isotropic_compaction, moist_tamping,
};
use poredem_geometry::Ellipse;

const CONFINING: f64 = 1e5;
/// Stiffness number κ = k_n/(σ t) of these tests: soft enough for short runs.
const KAPPA: f64 = 1000.0;

fn params() -> DemParameters {
    let mut p = DemParameters::default();
    p.contact.normal_stiffness = KAPPA * CONFINING * p.thickness;
    // Global damping at 5 % of the contact frequency of a median grain.
    let mass = 2650.0 * std::f64::consts::PI * 0.22e-3f64.powi(2) * p.thickness;
    p.global_damping = 0.05 * (p.contact.normal_stiffness / mass).sqrt();
    p
}

fn spec(count: usize, seed: u64) -> SampleSpec {
    SampleSpec {
        particle_count: count,
        seed,
        ..SampleSpec::default()
    }
}

/// A 500-particle sample compacted to 100 kPa by mode 1 (shared by several tests).
fn compacted() -> &'static (Simulation<Ring>, EquilibriumReport) {
    static SAMPLE: OnceLock<(Simulation<Ring>, EquilibriumReport)> = OnceLock::new();
    SAMPLE.get_or_init(|| {
        let mut sim = generate_sample(&spec(500, 3), &params()).unwrap();
        let mut settings = CompactionSettings::for_sample(&sim, CONFINING, 1e-2).unwrap();
        settings.equilibrium.stress_tolerance = 2e-3;
        let report = isotropic_compaction(&mut sim, &settings).unwrap();
        (sim, report)
    })
}

#[test]
fn mode_1_reaches_the_target_isotropic_stress_within_one_percent() {
    let (sim, report) = compacted();
    assert_eq!(sim.particles().len(), 500);
    // The criterion itself (interval mean) and the last step's reading.
    for stress in [report.stress, sim.boundary_stress()] {
        assert!((stress.xx / CONFINING - 1.0).abs() < 0.01, "{stress:?}");
        assert!((stress.yy / CONFINING - 1.0).abs() < 0.01, "{stress:?}");
    }
    assert!(report.measures.unbalanced_force_ratio <= 1e-2);
    assert!(report.measures.kinetic_energy_ratio <= 1e-4);
    assert!(
        report.void_ratio > 0.1 && report.void_ratio < 0.5,
        "{report:?}"
    );
    // Jammed: the load-bearing particles have more than 3 contacts on average.
    let coordination = sim.coordination();
    assert!(
        coordination.gamma_without_floaters > 3.0,
        "{coordination:?}"
    );
}

#[test]
fn contact_and_boundary_stresses_agree_within_two_percent_at_equilibrium() {
    let (sim, _) = compacted();
    let boundary = sim.boundary_stress();
    let contact = sim.contact_stress();
    let scale = boundary.mean();
    for (b, c) in [
        (boundary.xx, contact.xx),
        (boundary.yy, contact.yy),
        (boundary.xy, contact.xy),
        (boundary.yx, contact.yx),
    ] {
        assert!((b - c).abs() < 0.02 * scale, "{boundary:?} vs {contact:?}");
    }
}

#[test]
fn pore_pressure_on_the_ring_enters_the_total_stress_exactly() {
    // A ring with one particle far from the walls: only the external loads act on them.
    let mut p = params();
    p.thickness = 2e-3;
    let ring = Ring::thesis(DVec2::new(1e-3, -2e-3), 0.01, 0.5).unwrap();
    let mut set = ParticleSet::new();
    set.push(
        Ellipse::disc(DVec2::new(1e-3, -2e-3), 1e-4).unwrap(),
        p.density,
        p.thickness,
        0.5,
    )
    .unwrap();
    let mut sim = Simulation::new(p, set, ring).unwrap();
    let centroid = sim.boundary().walls().centroid();
    // A linearly varying pressure u(x) = u0 + g·(x − centroid) on the inner side. The
    // divergence theorem gives (1/A) ∮ u n ⊗ (x − centroid) ds = u0 δ_ij exactly: the
    // gradient part cancels about the centroid only if each segment's moment is included.
    let (u0, gradient) = (5e4, DVec2::new(3e6, -2e6));
    let walls = sim.boundary().walls().clone();
    for k in 0..walls.segment_count() {
        let (p0, p1) = walls.segment_end_points(k);
        let length = p0.distance(p1);
        let along = (p1 - p0) / length;
        let outward = -along.perp();
        let middle = 0.5 * (p0 + p1);
        let u_mid = u0 + gradient.dot(middle - centroid);
        let t = sim.params().thickness;
        sim.wall_external_forces_mut()[k] = t * u_mid * length * outward;
        // Moment about the midpoint: ∫ s e × (u(s) n_out) ds = −(g·e) L³/12 per thickness.
        sim.wall_external_torques_mut()[k] = -t * gradient.dot(along) * length.powi(3) / 12.0;
    }
    sim.step().unwrap();
    let stress = sim.boundary_stress();
    assert!((stress.xx / u0 - 1.0).abs() < 1e-12, "{stress:?}");
    assert!((stress.yy / u0 - 1.0).abs() < 1e-12, "{stress:?}");
    assert!(stress.xy.abs() < 1e-12 * u0 && stress.yx.abs() < 1e-12 * u0);
    // It is total stress: the contacts carry nothing.
    assert_eq!(sim.contact_stress().max_abs(), 0.0);
}

fn mixed_sample() -> Simulation<Ring> {
    let spec = SampleSpec {
        particle_count: 2500,
        aspect_ratio: 1.5,
        ellipse_fraction: 0.5,
        seed: 11,
        ..SampleSpec::default()
    };
    let mut sim = generate_sample(&spec, &params()).unwrap();
    let settings = CompactionSettings::for_sample(&sim, CONFINING, 5e-2).unwrap();
    let servo = settings.servo;
    sim.boundary_mut()
        .set_control(RingControl::StrainRate {
            lateral_rate: servo.max_strain_rate,
            vertical_rate: servo.max_strain_rate,
        })
        .unwrap();
    sim
}

#[test]
fn one_and_two_threads_give_bitwise_identical_results() {
    let start = mixed_sample();
    let discs = (0..start.particles().len())
        .filter(|&i| start.particles().is_disc(i))
        .count();
    assert!(
        discs > 1000 && discs < 1500,
        "discs and ellipses mixed: {discs}"
    );
    let run = |threads: usize| {
        let mut sim = start.clone();
        pool_of(threads).install(|| sim.run(1500)).unwrap();
        sim
    };
    let one = run(1);
    let two = run(2);
    assert!(one.contacts().len() > 1000, "the test exercises contacts");
    let bits = |v: &[DVec2]| {
        v.iter()
            .flat_map(|x| [x.x.to_bits(), x.y.to_bits()])
            .collect::<Vec<_>>()
    };
    assert_eq!(
        bits(one.particles().centres()),
        bits(two.particles().centres())
    );
    assert_eq!(
        bits(one.particles().velocities()),
        bits(two.particles().velocities())
    );
    assert_eq!(one.particles().angles(), two.particles().angles());
    assert_eq!(
        one.particles().angular_velocities(),
        two.particles().angular_velocities()
    );
    let forces = |s: &Simulation<Ring>| s.contacts().iter().collect::<Vec<_>>();
    assert_eq!(forces(&one), forces(&two));
    assert_eq!(one.boundary_stress(), two.boundary_stress());
}

/// The usual step completes each particle's net force inside the integrator's pass;
/// `step_with` completes it in a pass of its own before its callback. Both add the same
/// terms in the same order (first-body slots, second-body slots, external load), so with
/// external loads on particles and walls they give the same bits, on 2 threads as on 1.
/// A rayon pool of `threads` threads.
fn pool_of(threads: usize) -> rayon::ThreadPool {
    rayon::ThreadPoolBuilder::new()
        .num_threads(threads)
        .build()
        .unwrap()
}

#[test]
fn run_and_step_with_sum_the_forces_in_the_same_order() {
    let mut start = mixed_sample();
    let n = start.particles().len();
    let scale = 1e-3 * start.params().contact.normal_stiffness * 1e-6;
    for (i, f) in start.external_forces_mut().iter_mut().enumerate() {
        let phase = i as f64 * 0.37;
        *f = DVec2::new(phase.cos(), phase.sin()) * scale;
    }
    for (i, t) in start.external_torques_mut().iter_mut().enumerate() {
        *t = (i as f64 * 0.11).sin() * scale * 1e-4;
    }
    for (k, f) in start.wall_external_forces_mut().iter_mut().enumerate() {
        *f = DVec2::new(0.0, (k as f64).cos()) * scale;
    }
    let steps = 1000;
    let bits = |v: &[DVec2]| {
        v.iter()
            .flat_map(|x| [x.x.to_bits(), x.y.to_bits()])
            .collect::<Vec<_>>()
    };
    for threads in [1, 2] {
        let pool = pool_of(threads);
        let mut plain = start.clone();
        let mut hooked = start.clone();
        pool.install(|| plain.run(steps)).unwrap();
        pool.install(|| {
            for _ in 0..steps {
                hooked.step_with(|_| Ok::<(), DemError>(())).unwrap();
            }
        });
        let active = plain.contacts().len();
        assert!(active > n, "the test exercises contacts: {active}");
        // The first particle where the two differ, if any (a short message on failure).
        let first_difference = |a: &[u64], b: &[u64]| a.iter().zip(b).position(|(x, y)| x != y);
        let torques = |s: &Simulation<Ring>| {
            s.net_torques()
                .iter()
                .map(|t| t.to_bits())
                .collect::<Vec<_>>()
        };
        let spins = |s: &Simulation<Ring>| {
            s.particles()
                .angular_velocities()
                .iter()
                .map(|w| w.to_bits())
                .collect::<Vec<_>>()
        };
        for (name, a, b) in [
            (
                "net force",
                bits(plain.net_forces()),
                bits(hooked.net_forces()),
            ),
            ("net torque", torques(&plain), torques(&hooked)),
            (
                "centre",
                bits(plain.particles().centres()),
                bits(hooked.particles().centres()),
            ),
            (
                "velocity",
                bits(plain.particles().velocities()),
                bits(hooked.particles().velocities()),
            ),
            ("angular velocity", spins(&plain), spins(&hooked)),
        ] {
            assert_eq!(
                first_difference(&a, &b),
                None,
                "{name} differs on {threads} thread(s)"
            );
        }
        assert_eq!(plain.boundary_stress(), hooked.boundary_stress());
    }
}

#[test]
fn step_with_contacts_gives_the_bits_of_step_with_when_between_sets_the_loads() {
    // `between` sets every particle's and wall's external load from the step's contacts
    // and positions, as the fluid coupling does; both entry points must then integrate the
    // same loads in the same order.
    let start = mixed_sample();
    let scale = 1e-3 * start.params().contact.normal_stiffness * 1e-6;
    fn set_loads(sim: &mut Simulation<Ring>, scale: f64) {
        let mut contacts_of = vec![0usize; sim.particles().len()];
        for c in sim.contacts().iter() {
            for body in [c.pair.a, c.pair.b] {
                if let Body::Particle(i) = body {
                    contacts_of[i] += 1;
                }
            }
        }
        let centres = sim.particles().centres().to_vec();
        for (i, f) in sim.external_forces_mut().iter_mut().enumerate() {
            let phase = 1e4 * centres[i].x + contacts_of[i] as f64;
            *f = DVec2::new(phase.cos(), phase.sin()) * scale;
        }
        for (i, t) in sim.external_torques_mut().iter_mut().enumerate() {
            *t = (1e4 * centres[i].y).sin() * scale * 1e-4;
        }
        let walls = sim.wall_external_forces_mut();
        for (k, f) in walls.iter_mut().enumerate() {
            *f = DVec2::new(0.0, (k as f64 + contacts_of.len() as f64).cos()) * scale;
        }
    }
    let bits = |s: &Simulation<Ring>| {
        let p = s.particles();
        p.centres()
            .iter()
            .chain(p.velocities())
            .chain(s.net_forces())
            .flat_map(|x| [x.x.to_bits(), x.y.to_bits()])
            .chain(p.angular_velocities().iter().map(|w| w.to_bits()))
            .chain(s.net_torques().iter().map(|t| t.to_bits()))
            .collect::<Vec<_>>()
    };
    for threads in [1, 2] {
        let pool = pool_of(threads);
        let mut summed_first = start.clone();
        let mut summed_in_pass = start.clone();
        pool.install(|| {
            for _ in 0..600 {
                summed_first
                    .step_with(|sim| {
                        set_loads(sim, scale);
                        Ok::<(), DemError>(())
                    })
                    .unwrap();
                summed_in_pass
                    .step_with_contacts(|sim| {
                        set_loads(sim, scale);
                        Ok::<(), DemError>(())
                    })
                    .unwrap();
            }
        });
        let (active, n) = (summed_first.contacts().len(), start.particles().len());
        eprintln!("{threads} thread(s): {active} contacts for {n} particles after 600 steps");
        assert!(
            active > n / 2,
            "the test exercises contacts: {active} for {n} particles"
        );
        assert_eq!(
            bits(&summed_first),
            bits(&summed_in_pass),
            "{threads} thread(s)"
        );
        assert_eq!(
            summed_first.boundary_stress(),
            summed_in_pass.boundary_stress()
        );
    }
}

#[test]
fn appeared_and_vanished_lists_track_the_contact_set_exactly() {
    let mut sim = mixed_sample();
    let active = |s: &Simulation<Ring>| {
        s.contacts()
            .iter()
            .map(|c| c.pair)
            .collect::<BTreeSet<ContactPair>>()
    };
    let mut tracked = active(&sim);
    let (mut appeared, mut vanished) = (0, 0);
    for _ in 0..600 {
        sim.step().unwrap();
        for pair in sim.contacts().vanished() {
            assert!(tracked.remove(pair), "vanished but not tracked: {pair:?}");
            vanished += 1;
        }
        for pair in sim.contacts().appeared() {
            assert!(tracked.insert(*pair), "appeared twice: {pair:?}");
            appeared += 1;
        }
        assert_eq!(tracked, active(&sim));
    }
    assert!(
        appeared > 500 && vanished > 10,
        "{appeared} appeared, {vanished} vanished"
    );
}

#[test]
fn an_alternating_recompaction_that_cannot_reach_the_stress_in_its_budget_is_a_typed_error() {
    // Phases longer than the whole step budget: after the first relaxation the shrunk
    // sample carries (almost) no stress, and the budget is already spent.
    let mut sim = generate_sample(&spec(60, 3), &params()).unwrap();
    let mut settings = CompactionSettings::for_sample(&sim, CONFINING, 1e-2).unwrap();
    settings.equilibrium.max_kinetic_energy_ratio = 1e-3;
    settings.equilibrium.max_steps = 200_000;
    let mut tamping = MoistTampingSettings::thesis(settings, FloaterRemoval::None);
    tamping.cycles = 1;
    tamping.ramp_steps = 200;
    // 3,000 crossings of this 60-disc sample are about 270,000 steps.
    tamping.recompaction = Recompaction::Alternating {
        phase_crossings: 3e3,
    };
    match moist_tamping(&mut sim, &tamping) {
        Err(DemError::NotInEquilibrium {
            procedure, steps, ..
        }) => {
            assert_eq!(procedure, "moist_tamping (alternating recompaction)");
            assert!(steps >= 200_000, "{steps} steps");
        }
        other => panic!("expected the alternating recompaction to run out: {other:?}"),
    }
    // The state is finite: the error is a diagnosis, not a blow-up.
    assert!(sim.void_ratio().unwrap().is_finite());
}

#[test]
fn removing_floaters_loosens_a_moist_tamped_sample() {
    let mut base = generate_sample(&spec(400, 5), &params()).unwrap();
    let mut settings = CompactionSettings::for_sample(&base, CONFINING, 1e-2).unwrap();
    settings.equilibrium.max_kinetic_energy_ratio = 1e-3;
    let mut tamping = MoistTampingSettings::thesis(settings, FloaterRemoval::None);
    tamping.cycles = 1;
    tamping.ramp_steps = 500;
    let kept = moist_tamping(&mut base, &tamping).unwrap();
    assert_eq!(kept.cycles.len(), 2);
    assert_eq!(kept.removed, 0);
    let floaters = base.floaters();
    assert!(!floaters.is_empty(), "tamping leaves floaters");
    // Removing every floater (sample A) from the same structure raises the void ratio by
    // exactly their solid area, and leaves (almost) no floaters.
    let mut sample_a = base.clone();
    let solid_before = sample_a.particles().total_area();
    let removed_area: f64 = floaters.iter().map(|&i| sample_a.particles().area(i)).sum();
    let map = sample_a.remove_particles(&floaters).unwrap();
    assert_eq!(map.iter().filter(|m| m.is_none()).count(), floaters.len());
    assert!((sample_a.particles().total_area() - (solid_before - removed_area)).abs() < 1e-15);
    let area = sample_a.boundary().area();
    let expected = (area - (solid_before - removed_area)) / (solid_before - removed_area);
    assert!((sample_a.void_ratio().unwrap() - expected).abs() < 1e-12);
    assert!(sample_a.void_ratio().unwrap() > base.void_ratio().unwrap());
    // Contacts among the remaining particles survive the renumbering.
    assert_eq!(sample_a.contacts().len(), base.contacts().len());
    sample_a.step().unwrap();
    assert!(sample_a.coordination().floaters <= 3);
    // One floater per void removes at least one and at most all of them.
    let per_pore = poredem_dem::preparation::select_floaters(
        &base,
        &floaters,
        FloaterRemoval::PerPore { count: 1 },
    );
    assert!(!per_pore.is_empty() && per_pore.len() <= floaters.len());
    // A fraction removes round(f·n) distinct floaters, spread over the list: every gap
    // between two picks is within one of n/count.
    let n = floaters.len();
    for fraction in [0.0, 0.1, 0.098, 0.5, 0.9, 1.0] {
        let picked = poredem_dem::preparation::select_floaters(
            &base,
            &floaters,
            FloaterRemoval::Fraction { fraction },
        );
        let count = (fraction * n as f64).round() as usize;
        assert_eq!(picked.len(), count, "fraction {fraction} of {n}");
        let positions: Vec<usize> = picked
            .iter()
            .map(|p| floaters.iter().position(|f| f == p).unwrap())
            .collect();
        assert!(positions.windows(2).all(|w| w[0] < w[1]), "{positions:?}");
        let spacing = n as f64 / count.max(1) as f64;
        for w in positions.windows(2) {
            assert!(
                ((w[1] - w[0]) as f64 - spacing).abs() < 1.0,
                "{positions:?}"
            );
        }
    }
    assert_eq!(
        poredem_dem::preparation::select_floaters(
            &base,
            &floaters,
            FloaterRemoval::Fraction { fraction: 1.0 }
        ),
        floaters
    );
}

#[test]
fn an_extra_stiffness_shortens_the_time_step_as_eq_3_33() {
    let mut sim = generate_sample(&spec(50, 2), &params()).unwrap();
    let p = *sim.params();
    let masses = sim.particles().masses().to_vec();
    let k = p.max_contact_stiffness();
    let plain = masses
        .iter()
        .map(|m| (m / k).sqrt())
        .fold(f64::INFINITY, f64::min);
    assert!((sim.time_step() / (0.2 * plain) - 1.0).abs() < 1e-14);
    // Stiffen the heaviest grain by 99 k_n: it now sets Δt.
    let heavy = (0..masses.len())
        .max_by(|&a, &b| masses[a].total_cmp(&masses[b]))
        .unwrap();
    sim.extra_stiffness_mut()[heavy] = 99.0 * k;
    sim.check_extra_stiffness().unwrap();
    sim.update_time_step();
    let expected = 0.2 * (masses[heavy] / (100.0 * k)).sqrt();
    assert!((sim.time_step() / expected.min(0.2 * plain) - 1.0).abs() < 1e-14);
    sim.extra_stiffness_mut()[0] = -1.0;
    assert!(matches!(
        sim.check_extra_stiffness(),
        Err(DemError::InvalidParameter {
            field: "extra_stiffness",
            ..
        })
    ));
}

#[test]
fn bad_input_is_rejected_with_the_field_named() {
    let field_of = |result: Result<Simulation<Ring>, DemError>| match result {
        Err(DemError::InvalidParameter { field, .. }) => field.to_string(),
        Err(DemError::EmptyGradation { field }) => field.to_string(),
        Err(DemError::CannotGenerate { .. }) => "sample.particle_count".to_string(),
        Err(other) => format!("{other}"),
        Ok(_) => "accepted".to_string(),
    };
    let mut p = params();
    p.contact.normal_stiffness = -1e5;
    assert_eq!(
        field_of(generate_sample(&spec(10, 1), &p)),
        "contact.normal_stiffness"
    );
    let mut p = params();
    p.time_step_fraction = 1.0;
    assert_eq!(
        field_of(generate_sample(&spec(10, 1), &p)),
        "time_step_fraction"
    );
    let mut p = params();
    p.friction = -0.2;
    assert_eq!(field_of(generate_sample(&spec(10, 1), &p)), "friction");
    let empty = SampleSpec {
        gradation: Gradation::Table {
            diameters: vec![],
            fraction_finer: vec![],
        },
        ..spec(10, 1)
    };
    assert_eq!(
        field_of(generate_sample(&empty, &params())),
        "gradation.diameters"
    );
    // Random placement cannot reach a packing fraction of 0.8.
    let dense = SampleSpec {
        packing_fraction: 0.8,
        attempts_per_particle: 200,
        ..spec(300, 1)
    };
    let error = generate_sample(&dense, &params()).err().unwrap();
    assert!(
        matches!(error, DemError::CannotGenerate { requested: 300, .. }),
        "{error}"
    );
    assert!(error.to_string().contains("sample.packing_fraction"));
    // A simulation refuses bad parameters too, and a servo needs a positive target.
    let mut p = params();
    p.contact.stiffness_ratio = f64::NAN;
    assert!(matches!(
        Simulation::new(p, ParticleSet::new(), FixedWalls::none()),
        Err(DemError::InvalidParameter {
            field: "contact.stiffness_ratio",
            ..
        })
    ));
    let sim = generate_sample(&spec(10, 1), &params()).unwrap();
    assert!(matches!(
        CompactionSettings::for_sample(&sim, -1.0, 1e-2),
        Err(DemError::InvalidParameter {
            field: "stress",
            ..
        })
    ));
    // Moist tamping's alternating recompaction needs phases of at least one step.
    let compaction = CompactionSettings::for_sample(&sim, CONFINING, 1e-2).unwrap();
    let mut tamping = MoistTampingSettings::thesis(compaction, FloaterRemoval::None);
    for bad in [0.0, -1.0, f64::NAN, f64::INFINITY, 1.0001e4] {
        tamping.recompaction = Recompaction::Alternating {
            phase_crossings: bad,
        };
        assert!(
            matches!(
                tamping.validate(),
                Err(DemError::InvalidParameter {
                    field: "moist_tamping.recompaction.phase_crossings",
                    ..
                })
            ),
            "{bad}"
        );
    }
    // A removed fraction lies in [0, 1].
    for bad in [-0.1, 1.5, f64::NAN] {
        let mut fraction = tamping;
        fraction.recompaction = Recompaction::Alternating {
            phase_crossings: 1e-3,
        };
        fraction.removal = FloaterRemoval::Fraction { fraction: bad };
        assert!(
            matches!(
                fraction.validate(),
                Err(DemError::InvalidParameter {
                    field: "moist_tamping.removal.fraction",
                    ..
                })
            ),
            "{bad}"
        );
    }
    tamping.recompaction = Recompaction::Alternating {
        phase_crossings: 1e-3,
    };
    assert!(tamping.validate().is_ok());
}
