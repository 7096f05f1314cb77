//! Scratch: find inward wall forces.
use glam::DVec2;
use poredem_dem::*;
use poredem_geometry::Ellipse;
fn main() {
    let text =
        std::fs::read_to_string("/tmp/poredem-bench/lammps/work/packed_particles.csv").unwrap();
    let mut rows = vec![];
    for line in text.lines().skip(2) {
        let v: Vec<f64> = line.split(',').map(|x| x.parse().unwrap()).collect();
        rows.push((DVec2::new(v[1], v[2]), v[3], v[4]));
    }
    let side = 0.044325838736660003;
    let mut tiled = vec![];
    for (ox, oy) in [(0.0, 0.0), (side, 0.0), (0.0, side), (side, side)] {
        for &(x, r, m) in &rows {
            tiled.push((x + DVec2::new(ox, oy) - DVec2::splat(side), r, m));
        }
    }
    tiled.sort_by(|a, b| a.0.length().total_cmp(&b.0.length()));
    tiled.truncate(10000);
    let mut p = DemParameters::default();
    p.contact.normal_stiffness = 1e8;
    p.contact.stiffness_ratio = 2.0 / 7.0;
    p.contact.damping = ContactDamping::MassProportional {
        normal_rate: 1e7,
        tangential_rate: 5e6,
    };
    p.global_damping = 0.0;
    p.time_step_fraction = 0.05;
    p.thickness = 1.0;
    p.verlet_skin = 1e-4;
    let mut set = ParticleSet::new();
    let mut reach: f64 = 0.0;
    for &(x, r, m) in &tiled {
        set.push_with_mass(Ellipse::disc(x, r).unwrap(), m, 0.4 * m * r * r, 0.5)
            .unwrap();
        reach = reach.max(x.length() + r);
    }
    let ring = Ring::new(
        DVec2::ZERO,
        reach / (std::f64::consts::PI / 278.0).cos() * 1.0005,
        278,
        0.5,
    )
    .unwrap();
    let mut sim = Simulation::new(p, set, ring).unwrap();
    let servo = preparation::quasi_static_servo(&sim, 1.17e6, 1e-2).unwrap();
    println!("{servo:?}");
    sim.boundary_mut()
        .set_control(RingControl::isotropic(1.17e6, servo))
        .unwrap();
    for k in 0..40 {
        sim.run(25).unwrap();
        let mut inward = 0;
        let mut outward = 0;
        let mut worst = (0.0, DVec2::ZERO, 0usize);
        for c in sim.contacts().iter() {
            if let Body::Wall(w) = c.pair.b {
                let d = c.force.dot(c.point);
                if d < 0.0 {
                    inward += 1;
                    if d < worst.0 {
                        let Body::Particle(i) = c.pair.a else {
                            continue;
                        };
                        worst = (d, c.force, i);
                        let _ = w;
                    }
                } else {
                    outward += 1;
                }
            }
        }
        let b = sim.boundary_stress();
        println!(
            "{k}: σb {:.3e} in {inward} out {outward} worst {:?} R {:.5e}",
            b.mean(),
            worst,
            sim.boundary().initial_radius() * sim.boundary().stretch().x
        );
        if worst.0 < 0.0 {
            let i = worst.2;
            let c = sim.particles().centres()[i];
            println!(
                "   particle {i} at |x| {:.5e} r {:.3e} v {:?}",
                c.length(),
                sim.particles().semi_major()[i],
                sim.particles().velocities()[i]
            );
        }
    }
}
