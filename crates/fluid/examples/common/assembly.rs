//! The fixed rectangular assembly of discs of thesis 3.8 (fig 3.12), prepared with the
//! `dem` crate, its pore network from the `pores` crate and the `fluid::Network` on it.
//!
//! Preparation, in order (each stage timed):
//! 1. `dem::generate_sample`: random non-overlapping discs (thesis gradation,
//!    D50 = 0.44 mm) in a ring at a packing fraction of 0.5;
//! 2. the `n` discs that lie wholly inside the largest centred square are kept, and the
//!    square becomes four fixed walls (`WallSet::closed_polygon` + `FixedWalls`);
//! 3. radius expansion inside the fixed walls: every disc grows or shrinks by the same
//!    factor each step, a servo on the mean contact stress (frictionless, global damping
//!    on), until the stress holds the target and the packing is in equilibrium;
//! 4. the complete list of overlapping pairs (disc–disc and disc–wall) is computed from
//!    the final shapes themselves, so the pore network sees exactly the overlaps of the
//!    geometry it is given (the DEM's own contact list lags the positions by one step).
//!
//! Invariants: walls run counter-clockwise from the bottom-left corner, so segment 0 is
//! the bottom wall and segment 2 the top wall; the fluid network has one pore per pore of
//! the `PoreNetwork`, in the same order, with the conduit lengths it computed; `bottom`
//! and `top` are the pores against those walls.

use std::time::{Duration, Instant};

use glam::DVec2;
use poredem_dem::{
    DemParameters, FixedWalls, ParticleSet, SampleSpec, Simulation, WallSet, generate_sample,
};
use poredem_fluid::{Conduit, Network};
use poredem_geometry::{BroadPhase, Ellipse};
use poredem_pores::{Body, DrainedBoundary, PoreNetwork};

/// Index of the bottom wall (from the bottom-left to the bottom-right corner).
pub const BOTTOM_WALL: u32 = 0;
/// Index of the top wall (from the top-right to the top-left corner).
pub const TOP_WALL: u32 = 2;

/// How to prepare the assembly.
#[derive(Clone, Debug)]
pub struct AssemblySpec {
    /// Number of discs (thesis: 10,000).
    pub particles: usize,
    /// Seed of the random placement.
    pub seed: u64,
    /// Mean contact stress at which the growth stops (Pa).
    pub stress: f64,
    /// Stiffness number κ = k_n/(σ t) of the preparation: sets the overlaps, ~1/κ of D.
    pub stiffness_number: f64,
    /// Packing fraction of the random placement.
    pub initial_packing_fraction: f64,
    /// Steps over which the discs would grow from the placement to a packing fraction of
    /// 0.9 at the servo's full rate (sets the rate; the budget is ten times this).
    pub growth_steps: u64,
    /// The servo stops once the mean contact stress has stayed within this fraction of
    /// the target over two check intervals of 100 steps...
    pub stress_tolerance: f64,
    /// ... with the unbalanced-force ratio below this at both checks. The skeleton is
    /// held fixed afterwards, so a jammed packing near equilibrium is all that is needed.
    pub max_unbalanced_force_ratio: f64,
}

impl AssemblySpec {
    /// Defaults sized for a preparation of a few seconds per 10,000 discs.
    pub fn new(particles: usize, seed: u64) -> Self {
        Self {
            particles,
            seed,
            stress: 1e5,
            stiffness_number: 1000.0,
            initial_packing_fraction: 0.5,
            growth_steps: 2000,
            stress_tolerance: 0.05,
            max_unbalanced_force_ratio: 0.1,
        }
    }
}

/// Wall-clock time of each preparation stage.
#[derive(Clone, Copy, Debug, Default)]
pub struct Timings {
    /// Random placement (`generate_sample`).
    pub generate: Duration,
    /// Radius expansion and relaxation inside the walls.
    pub compact: Duration,
    /// Overlapping pairs from the final shapes.
    pub contacts: Duration,
    /// `PoreNetwork::build`.
    pub pores: Duration,
    /// `fluid::Network` from the pore network.
    pub network: Duration,
}

impl Timings {
    /// Sum of the stages.
    pub fn total(&self) -> Duration {
        self.generate + self.compact + self.contacts + self.pores + self.network
    }
}

/// What the preparation reached.
#[derive(Clone, Copy, Debug)]
pub struct PreparationReport {
    /// Discs generated in the ring before the square was cut out.
    pub generated: usize,
    /// DEM steps of the size servo.
    pub growth_steps: u64,
    /// Solid area over the square's area at the end.
    pub packing_fraction: f64,
    /// Mean contact stress at the end (Pa).
    pub mean_stress: f64,
    /// Unbalanced-force ratio at the end.
    pub unbalanced_force_ratio: f64,
    /// Coordination number 2M/N of the disc–disc contacts.
    pub coordination: f64,
    /// Discs with no contact.
    pub floaters: usize,
    /// Largest overlap over the smaller diameter of the pair.
    pub max_relative_overlap: f64,
    /// Stage timings.
    pub timings: Timings,
}

/// The prepared assembly and its networks.
pub struct Assembly {
    /// The discs, as the pore network saw them.
    pub particles: Vec<Ellipse>,
    /// The four wall vertices, counter-clockwise from the bottom-left corner.
    pub walls: Vec<DVec2>,
    /// Every overlapping pair.
    pub contacts: Vec<[Body; 2]>,
    /// The pore network of the fixed skeleton.
    pub pores: PoreNetwork,
    /// The fluid network on it (no pore drained).
    pub network: Network,
    /// Pores against the bottom wall.
    pub bottom: Vec<usize>,
    /// Pores against the top wall.
    pub top: Vec<usize>,
    /// How it was made.
    pub report: PreparationReport,
    /// The DEM simulation at the end of the preparation (the benchmark times its dry
    /// step against the fluid's).
    pub simulation: Simulation<FixedWalls>,
}

impl Assembly {
    /// Width of the square between its side walls (m).
    pub fn width(&self) -> f64 {
        self.walls[1].x - self.walls[0].x
    }

    /// Height of the square between bottom and top walls (m).
    pub fn height(&self) -> f64 {
        self.walls[2].y - self.walls[1].y
    }

    /// Mean centroid height of the bottom and of the top pores: where u = 0 holds when
    /// they are drained, the two ends of the drainage length.
    pub fn drained_levels(&self) -> (f64, f64) {
        let mean_y = |pores: &[usize]| {
            pores
                .iter()
                .map(|&p| self.network.centroids()[p].y)
                .sum::<f64>()
                / pores.len() as f64
        };
        (mean_y(&self.bottom), mean_y(&self.top))
    }

    /// A few lines describing the assembly and how long each stage took.
    pub fn summary(&self) -> String {
        let r = &self.report;
        let t = &r.timings;
        let ms = |d: Duration| d.as_secs_f64() * 1e3;
        format!(
            "assembly: {} discs (of {} generated in a ring), square {:.2} mm wide, packing fraction {:.4}, \
             porosity {:.4}\n  size servo: {} DEM steps, mean contact stress {:.1} kPa, unbalanced-force ratio {:.3}, \
             γ = {:.3}, {} floaters, largest overlap {:.2} % of D\n  network: {} pores, {} conduits, {} bottom and {} top pores\n  \
             time: generate {:.0} ms, compact {:.0} ms, contacts {:.1} ms, pores {:.1} ms, network {:.1} ms, total {:.2} s",
            self.particles.len(),
            r.generated,
            self.width() * 1e3,
            r.packing_fraction,
            self.porosity(),
            r.growth_steps,
            r.mean_stress / 1e3,
            r.unbalanced_force_ratio,
            r.coordination,
            r.floaters,
            100.0 * r.max_relative_overlap,
            self.network.n_pores(),
            self.network.n_conduits(),
            self.bottom.len(),
            self.top.len(),
            ms(t.generate),
            ms(t.compact),
            ms(t.contacts),
            ms(t.pores),
            ms(t.network),
            t.total().as_secs_f64(),
        )
    }

    /// Storage porosity of the layer between the drained levels: the area of the pores
    /// that are neither bottom nor top pores and whose centroids lie between the two
    /// levels, over the layer's area W·(top − bottom). The drained pores hold u = 0 and
    /// store nothing, so they are not part of the continuum's storage.
    pub fn layer_porosity(&self) -> f64 {
        let (bottom, top) = self.drained_levels();
        let mut drained = vec![false; self.network.n_pores()];
        for &p in self.bottom.iter().chain(&self.top) {
            drained[p] = true;
        }
        let area: f64 = self
            .network
            .areas()
            .iter()
            .zip(self.network.centroids())
            .zip(&drained)
            .filter(|((_, c), d)| !**d && (bottom..=top).contains(&c.y))
            .map(|((a, _), _)| a)
            .sum();
        area / (self.width() * (top - bottom))
    }

    /// Porosity n = Σ pore areas / square area.
    pub fn porosity(&self) -> f64 {
        self.network.areas().iter().sum::<f64>() / (self.width() * self.height())
    }
}

/// Prepare the assembly (see the module docs).
///
/// # Errors
/// Any DEM, pore-network or fluid-network error, and a spec that cannot give `particles`
/// discs.
pub fn build_assembly(spec: &AssemblySpec) -> Result<Assembly, Box<dyn std::error::Error>> {
    let mut timings = Timings::default();
    let mut params = DemParameters {
        friction: 0.0,
        ..DemParameters::default()
    };
    params.contact.normal_stiffness = spec.stiffness_number * spec.stress * params.thickness;

    // 1. Random placement in a ring. The largest centred square holds 2/π of the ring's
    // inscribed disc; generate enough that it holds `particles` discs.
    let clock = Instant::now();
    let generated = (spec.particles as f64 * std::f64::consts::FRAC_PI_2 * 1.06).ceil() as usize;
    let sample = SampleSpec {
        particle_count: generated,
        aspect_ratio: 1.0,
        ellipse_fraction: 0.0,
        packing_fraction: spec.initial_packing_fraction,
        seed: spec.seed,
        ..SampleSpec::default()
    };
    let ring_sim = generate_sample(&sample, &params)?;
    timings.generate = clock.elapsed();

    // 2. Keep the `particles` discs of smallest reach max(|x|, |y|) + r: exactly those
    // wholly inside the square of half-side `half` = the largest kept reach.
    let clock = Instant::now();
    let source = ring_sim.particles();
    let mut reach: Vec<(f64, usize)> = (0..source.len())
        .map(|i| {
            let c = source.centres()[i];
            (c.x.abs().max(c.y.abs()) + source.semi_major()[i], i)
        })
        .collect();
    reach.sort_by(|a, b| a.0.total_cmp(&b.0));
    if reach.len() < spec.particles {
        return Err(format!(
            "generated {} discs, fewer than the {} requested",
            reach.len(),
            spec.particles
        )
        .into());
    }
    let half = reach[spec.particles - 1].0;
    let mut kept: Vec<usize> = reach[..spec.particles].iter().map(|&(_, i)| i).collect();
    kept.sort_unstable(); // keep the generator's spatial numbering
    let mut particles = ParticleSet::new();
    for &i in &kept {
        particles.push(source.shape(i), params.density, params.thickness, 0.0)?;
    }
    let walls = vec![
        DVec2::new(-half, -half),
        DVec2::new(half, -half),
        DVec2::new(half, half),
        DVec2::new(-half, half),
    ];
    let boundary = FixedWalls::new(WallSet::closed_polygon(walls.clone(), 0.0)?);
    let mut sim = Simulation::new(params, particles, boundary)?;

    // 3. Radius expansion: a servo on the sizes. Each step every radius changes by the
    // factor exp(r·e), e = (σ_target − σ)/σ_target clamped to ±1, r the rate that would
    // take the placement to a packing fraction of 0.9 in `growth_steps`; it stops once
    // the stress has stayed within 2 % of the target, with the unbalanced-force ratio
    // below 2 %, over a check interval.
    let square = 4.0 * half * half;
    let solid = sim.particles().total_area();
    let rate = (0.9 * square / solid).sqrt().ln() / spec.growth_steps as f64;
    let check_interval = 100;
    let budget = 10 * spec.growth_steps;
    let mut steps = 0;
    let mut settled_checks = 0;
    loop {
        let mut worst_error: f64 = 0.0;
        for _ in 0..check_interval {
            let error =
                ((spec.stress - sim.contact_stress().mean()) / spec.stress).clamp(-1.0, 1.0);
            worst_error = worst_error.max(error.abs());
            sim.particles_mut().scale_sizes((rate * error).exp())?;
            sim.update_time_step();
            sim.step()?;
        }
        steps += check_interval;
        let balanced = sim.equilibrium().unbalanced_force_ratio < spec.max_unbalanced_force_ratio;
        settled_checks = if worst_error < spec.stress_tolerance && balanced {
            settled_checks + 1
        } else {
            0
        };
        if settled_checks >= 2 {
            break;
        }
        if steps >= budget {
            return Err(format!(
                "the size servo did not settle at {} Pa in {} steps (mean stress {} Pa)",
                spec.stress,
                steps,
                sim.contact_stress().mean()
            )
            .into());
        }
    }
    let growth_steps = steps;
    timings.compact = clock.elapsed();
    let equilibrium = sim.equilibrium();
    let mean_stress = sim.contact_stress().mean();

    // 4. Overlapping pairs of the final geometry.
    let clock = Instant::now();
    let shapes = sim.particles().shapes();
    let contacts = overlapping_pairs(&shapes, &walls)?;
    timings.contacts = clock.elapsed();

    let clock = Instant::now();
    let pores = PoreNetwork::build(&shapes, &walls, &contacts)?;
    timings.pores = clock.elapsed();

    let clock = Instant::now();
    let conduits: Vec<Conduit> = pores
        .conduits()
        .map(|c| Conduit {
            pores: [c.pores[0] as usize, c.pores[1] as usize],
            length: c.length,
        })
        .collect();
    let network = Network::new(
        pores.pore_areas().to_vec(),
        pores.pore_centroids().to_vec(),
        conduits,
    )?;
    let flagged = |wall: u32| -> Vec<usize> {
        pores
            .drained_pores(&[DrainedBoundary::Segments(vec![wall])])
            .iter()
            .enumerate()
            .filter_map(|(p, &d)| d.then_some(p))
            .collect()
    };
    let (bottom, top) = (flagged(BOTTOM_WALL), flagged(TOP_WALL));
    timings.network = clock.elapsed();

    let disc_contacts = contacts.iter().filter(|c| !c[1].is_segment()).count();
    let mut touched = vec![false; shapes.len()];
    let mut max_relative_overlap: f64 = 0.0;
    for c in &contacts {
        if let [Body::Particle(a), Body::Particle(b)] = *c {
            let (pa, pb) = (&shapes[a as usize], &shapes[b as usize]);
            let overlap = pa.a() + pb.a() - pa.centre().distance(pb.centre());
            max_relative_overlap = max_relative_overlap.max(overlap / (2.0 * pa.a().min(pb.a())));
        }
        for body in c {
            if let Body::Particle(p) = *body {
                touched[p as usize] = true;
            }
        }
    }
    let solid: f64 = shapes.iter().map(|e| e.area()).sum();
    let report = PreparationReport {
        generated,
        growth_steps,
        packing_fraction: solid / square,
        mean_stress,
        unbalanced_force_ratio: equilibrium.unbalanced_force_ratio,
        coordination: 2.0 * disc_contacts as f64 / shapes.len() as f64,
        floaters: touched.iter().filter(|&&t| !t).count(),
        max_relative_overlap,
        timings,
    };
    Ok(Assembly {
        particles: shapes,
        walls,
        contacts,
        pores,
        network,
        bottom,
        top,
        report,
        simulation: sim,
    })
}

/// Every overlapping pair of discs (centre distance below the sum of the radii) and every
/// disc overlapping a wall segment (centre closer to the segment than its radius), with
/// a cell-grid broad phase.
fn overlapping_pairs(
    discs: &[Ellipse],
    walls: &[DVec2],
) -> Result<Vec<[Body; 2]>, Box<dyn std::error::Error>> {
    let centres: Vec<DVec2> = discs.iter().map(|d| d.centre()).collect();
    let radii: Vec<f64> = discs.iter().map(|d| d.a()).collect();
    let smallest = radii.iter().copied().fold(f64::INFINITY, f64::min);
    let mut broad = BroadPhase::new(1e-6 * smallest)?;
    broad.try_rebuild(&centres, &radii)?;
    let mut contacts: Vec<[Body; 2]> = broad
        .candidate_pairs()
        .iter()
        .filter(|&&[i, j]| {
            let (i, j) = (i as usize, j as usize);
            let reach = radii[i] + radii[j];
            centres[i].distance_squared(centres[j]) < reach * reach
        })
        .map(|&[i, j]| [Body::particle(i as usize), Body::particle(j as usize)])
        .collect();
    for (k, &p0) in walls.iter().enumerate() {
        let p1 = walls[(k + 1) % walls.len()];
        let along = p1 - p0;
        for (i, (&c, &r)) in centres.iter().zip(&radii).enumerate() {
            let s = ((c - p0).dot(along) / along.length_squared()).clamp(0.0, 1.0);
            if c.distance_squared(p0 + s * along) < r * r {
                contacts.push([Body::particle(i), Body::segment(k)]);
            }
        }
    }
    Ok(contacts)
}
