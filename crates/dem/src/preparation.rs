//! Sample preparation procedures (thesis 4.2.3, 6.2.2; SPEC §3), each a reusable function
//! on a [`Simulation`] inside a [`Ring`] — and, for the oedometer, inside an
//! [`Oedometer`] box ([`generate_oedometer_sample`], [`oedometer_compaction`],
//! [`settle_oedometer`], [`oedometer_servo`]):
//! - [`generate_sample`]: random non-overlapping placement from a [`Gradation`] in a ring
//!   sized for a requested packing fraction;
//! - [`isotropic_compaction`]: mode 1 to an isotropic stress σ_c, until equilibrium;
//! - [`moist_tamping`]: ±5 % diameter expand/shrink cycles under σ_c, each shrink
//!   followed by the servo or by mode-2 loading and relaxation in turn ([`Recompaction`]),
//!   then floater removal ([`FloaterRemoval`]: all / two per pore / one per pore / none →
//!   samples A–D);
//! - [`pluviation`]: compaction with friction 10, then friction lowered to 0.5 in stages
//!   under σ_c;
//! - [`settle`]: the equilibrium criterion — unbalanced-force ratio, kinetic-energy
//!   ratio and boundary-stress error all below tolerances — reported in an
//!   [`EquilibriumReport`].
//!
//! Every procedure validates its settings (errors name the field) and reports what it
//! reached; none silently returns a sample out of equilibrium: if the step budget runs out,
//! the error [`DemError::NotInEquilibrium`] carries the last measures.
//!
//! The ring and the oedometer differ only in their controls and in which stress they
//! servo: one equilibrium loop serves [`settle`] and [`settle_oedometer`], one rate-cap and
//! step-stiffness derivation serves [`quasi_static_servo`] and [`oedometer_servo`], and one
//! remapping loop serves both affine approaches.

use glam::DVec2;
use poredem_geometry::{Ellipse, contact};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use serde::{Deserialize, Serialize};

use crate::params::{check_at_least_one, check_non_negative, check_positive, check_unit_open};
use crate::{
    Boundary, ContactDamping, DemError, DemParameters, EquilibriumMeasures, Gradation,
    ObserverAction, Oedometer, ParticleSet, PlatenControl, Ring, RingControl, ServoSettings,
    Simulation, Tensor2,
};

/// What to generate: count, sizes, shapes, how densely, where.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct SampleSpec {
    /// Number of particles, ≥ 1.
    pub particle_count: usize,
    /// Grain-size distribution (area-equivalent diameters).
    pub gradation: Gradation,
    /// Aspect ratio a/b ≥ 1 of the ellipses (1: discs only). Ellipses get random
    /// orientations.
    pub aspect_ratio: f64,
    /// Fraction of the grains (chosen at random) that are ellipses of `aspect_ratio`, in
    /// [0, 1]; the rest are discs of the same equivalent diameter distribution.
    pub ellipse_fraction: f64,
    /// Solid area over ring area at generation, in (0, 1). Random placement jams near
    /// 0.55 for discs (lower for elongated ellipses): keep it at or below ~0.5.
    pub packing_fraction: f64,
    /// Segments of the ring (thesis: 278), ≥ 3.
    pub ring_segments: usize,
    /// Random placement attempts per particle before giving up, ≥ 1.
    pub attempts_per_particle: usize,
    /// Seed of the random generator (ChaCha8): the same seed gives the same sample.
    pub seed: u64,
}

impl Default for SampleSpec {
    fn default() -> Self {
        Self {
            particle_count: 1000,
            gradation: Gradation::thesis(),
            aspect_ratio: 1.0,
            ellipse_fraction: 1.0,
            packing_fraction: 0.45,
            ring_segments: crate::boundary::THESIS_RING_SEGMENTS,
            attempts_per_particle: 2000,
            seed: 1,
        }
    }
}

impl SampleSpec {
    /// Check every field.
    ///
    /// # Errors
    /// [`DemError::InvalidCount`], [`DemError::InvalidParameter`] or a gradation error,
    /// naming the field.
    pub fn validate(&self) -> Result<(), DemError> {
        check_at_least_one("sample.particle_count", self.particle_count as u64)?;
        self.gradation.validate()?;
        if !(self.aspect_ratio.is_finite() && self.aspect_ratio >= 1.0) {
            return Err(DemError::InvalidParameter {
                field: "sample.aspect_ratio",
                value: self.aspect_ratio,
                allowed: "finite and >= 1",
            });
        }
        if !(0.0..=1.0).contains(&self.ellipse_fraction) {
            return Err(DemError::InvalidParameter {
                field: "sample.ellipse_fraction",
                value: self.ellipse_fraction,
                allowed: "in [0, 1]",
            });
        }
        check_unit_open("sample.packing_fraction", self.packing_fraction)?;
        if self.ring_segments < 3 {
            return Err(DemError::InvalidCount {
                field: "sample.ring_segments",
                value: self.ring_segments,
                allowed: ">= 3",
            });
        }
        check_at_least_one(
            "sample.attempts_per_particle",
            self.attempts_per_particle as u64,
        )?;
        Ok(())
    }
}

/// Draw `spec.particle_count` grains and place them at random, without overlap, inside a
/// ring of `spec.ring_segments` segments centred at the origin whose area makes the solid
/// fraction `spec.packing_fraction`. Larger grains are placed first. Particles are then
/// numbered in a spatial (row-major cell) order, which keeps neighbours close in memory.
/// Density, thickness and friction (particles and walls) come from `params`.
///
/// # Errors
/// Validation errors naming the field; [`DemError::CannotGenerate`] when a grain finds
/// no free spot in `spec.attempts_per_particle` tries.
pub fn generate_sample(
    spec: &SampleSpec,
    params: &DemParameters,
) -> Result<Simulation<Ring>, DemError> {
    spec.validate()?;
    params.validate()?;
    let mut rng = ChaCha8Rng::seed_from_u64(spec.seed);
    let grains = draw_grains(spec, &mut rng);
    let solid = solid_area(&grains);
    let n = spec.ring_segments as f64;
    let sector = (std::f64::consts::TAU / n).sin();
    let ring_radius = (2.0 * solid / spec.packing_fraction / (n * sector)).sqrt();
    // Grains must lie inside the polygon: within the inscribed circle, less their reach.
    let inscribed = ring_radius * (std::f64::consts::PI / n).cos();
    let placed = place_grains(
        &grains,
        &mut rng,
        DVec2::splat(-inscribed),
        DVec2::splat(inscribed),
        spec.attempts_per_particle,
        |rng, a| {
            let limit = inscribed - a;
            let r = limit * rng.random::<f64>().sqrt();
            let phi = rng.random::<f64>() * std::f64::consts::TAU;
            r * DVec2::from_angle(phi)
        },
    )
    .map_err(|placed| DemError::CannotGenerate {
        placed,
        requested: spec.particle_count,
        ring_radius,
        packing_fraction: spec.packing_fraction,
    })?;
    let mut particles = ParticleSet::new();
    for shape in placed {
        particles.push(shape, params.density, params.thickness, params.friction)?;
    }
    let ring = Ring::new(
        DVec2::ZERO,
        ring_radius,
        spec.ring_segments,
        params.friction,
    )?;
    Simulation::new(*params, particles, ring)
}

/// Draw the grains of `spec` as `(a, b, angle)`, largest first.
fn draw_grains(spec: &SampleSpec, rng: &mut ChaCha8Rng) -> Vec<(f64, f64, f64)> {
    let root = spec.aspect_ratio.sqrt();
    let mut grains: Vec<(f64, f64, f64)> = (0..spec.particle_count)
        .map(|_| {
            let radius = 0.5 * spec.gradation.quantile(rng.random::<f64>());
            let elongated = rng.random::<f64>() < spec.ellipse_fraction;
            let angle = rng.random::<f64>() * std::f64::consts::PI;
            if spec.aspect_ratio > 1.0 && elongated {
                (radius * root, radius / root, angle)
            } else {
                (radius, radius, 0.0)
            }
        })
        .collect();
    grains.sort_by(|x, y| y.0.total_cmp(&x.0));
    grains
}

/// `Σ π a b` of the grains (m²).
fn solid_area(grains: &[(f64, f64, f64)]) -> f64 {
    grains
        .iter()
        .map(|g| std::f64::consts::PI * g.0 * g.1)
        .sum()
}

/// Place `grains` in order without overlap, each at the first free centre of up to
/// `attempts` drawn by `draw(rng, a)` (which keeps the grain inside its region, a subset
/// of `[lo, hi]`); the result is numbered row-major over the placement grid. `Err` holds
/// how many were placed before one found no spot.
fn place_grains(
    grains: &[(f64, f64, f64)],
    rng: &mut ChaCha8Rng,
    lo: DVec2,
    hi: DVec2,
    attempts: usize,
    mut draw: impl FnMut(&mut ChaCha8Rng, f64) -> DVec2,
) -> Result<Vec<Ellipse>, usize> {
    let max_reach = grains.first().map_or(0.0, |g| g.0);
    let cell = 2.0 * max_reach;
    let extent = hi - lo;
    let nx = (extent.x / cell).ceil() as usize + 1;
    let ny = (extent.y / cell).ceil() as usize + 1;
    let cell_of = |p: DVec2| {
        let x = (((p.x - lo.x) / cell).floor().max(0.0) as usize).min(nx - 1);
        let y = (((p.y - lo.y) / cell).floor().max(0.0) as usize).min(ny - 1);
        (x, y)
    };
    let mut grid: Vec<Vec<u32>> = vec![Vec::new(); nx * ny];
    let mut placed: Vec<Ellipse> = Vec::with_capacity(grains.len());
    for &(a, b, angle) in grains {
        let mut done = false;
        for _ in 0..attempts {
            let centre = draw(rng, a);
            let candidate = Ellipse::from_parts_unchecked(centre, angle, a, b);
            let (cx, cy) = cell_of(centre);
            let mut free = true;
            'search: for y in cy.saturating_sub(1)..=(cy + 1).min(ny - 1) {
                for x in cx.saturating_sub(1)..=(cx + 1).min(nx - 1) {
                    for &j in &grid[y * nx + x] {
                        let other = &placed[j as usize];
                        let reach = a + other.a();
                        if centre.distance_squared(other.centre()) >= reach * reach {
                            continue;
                        }
                        let touching = if a == b && other.a() == other.b() {
                            true
                        } else {
                            contact(&candidate, other, None).map_or(true, |c| c.overlap > 0.0)
                        };
                        if touching {
                            free = false;
                            break 'search;
                        }
                    }
                }
            }
            if free {
                grid[cy * nx + cx].push(placed.len() as u32);
                placed.push(candidate);
                done = true;
                break;
            }
        }
        if !done {
            return Err(placed.len());
        }
    }
    // Spatial numbering: row-major over the placement grid.
    placed.sort_by_key(|e| {
        let (x, y) = cell_of(e.centre());
        (y, x)
    });
    Ok(placed)
}

/// When a state counts as equilibrium, and how long to wait for it.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct EquilibriumCriterion {
    /// Largest mean-unbalanced-force / mean-contact-force ratio, > 0.
    pub max_unbalanced_force_ratio: f64,
    /// Largest kinetic energy / contact elastic energy, > 0.
    pub max_kinetic_energy_ratio: f64,
    /// Largest relative deviation of the boundary stress (averaged over a check interval)
    /// from the target, > 0.
    pub stress_tolerance: f64,
    /// Steps between checks, ≥ 1.
    pub check_interval: u64,
    /// Step budget, ≥ 1.
    pub max_steps: u64,
}

impl Default for EquilibriumCriterion {
    fn default() -> Self {
        Self {
            max_unbalanced_force_ratio: 1e-2,
            max_kinetic_energy_ratio: 1e-4,
            stress_tolerance: 5e-3,
            check_interval: 200,
            max_steps: 2_000_000,
        }
    }
}

impl EquilibriumCriterion {
    /// Check every field.
    ///
    /// # Errors
    /// [`DemError::InvalidParameter`] / [`DemError::InvalidCount`] naming the field.
    pub fn validate(&self) -> Result<(), DemError> {
        check_positive(
            "equilibrium.max_unbalanced_force_ratio",
            self.max_unbalanced_force_ratio,
        )?;
        check_positive(
            "equilibrium.max_kinetic_energy_ratio",
            self.max_kinetic_energy_ratio,
        )?;
        check_positive("equilibrium.stress_tolerance", self.stress_tolerance)?;
        check_at_least_one("equilibrium.check_interval", self.check_interval)?;
        check_at_least_one("equilibrium.max_steps", self.max_steps)?;
        Ok(())
    }
}

/// What a settling run reached.
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct EquilibriumReport {
    /// Steps run.
    pub steps: u64,
    /// Measures at the last check.
    pub measures: EquilibriumMeasures,
    /// Boundary stress averaged over the last check interval (Pa).
    pub stress: Tensor2,
    /// Relative deviation of that stress from the target.
    pub stress_error: f64,
    /// Void ratio at the end.
    pub void_ratio: f64,
    /// Floaters at the end.
    pub floaters: usize,
    /// Coordination number γ at the end.
    pub gamma: f64,
}

/// Mode-1 stress target and servo, plus the equilibrium to wait for.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct CompactionSettings {
    /// Isotropic target σ_c (Pa), > 0.
    pub stress: f64,
    /// Servo gain and rate cap.
    pub servo: ServoSettings,
    /// When to stop.
    pub equilibrium: EquilibriumCriterion,
    /// Approach phase of a compaction from a loose state, as a fraction of σ_c in [0, 1):
    /// until the boundary stress reaches it, the ring closes at the servo's rate cap and
    /// the particle centres are remapped with it (homogeneous compaction). Without it, a
    /// ring pressing on a granular gas builds a jammed annulus that carries σ_c as hoop
    /// stress around a loose interior and then creeps inward for tens of thousands of
    /// steps. 0 disables it.
    pub affine_until: f64,
}

impl CompactionSettings {
    /// Settings derived from the sample (see [`quasi_static_servo`]): a rate cap from the
    /// inertial number `inertial_number` and a gain from the sample's wave-crossing time;
    /// default equilibrium criterion.
    ///
    /// # Errors
    /// [`DemError::InvalidParameter`] naming `stress` or `inertial_number`.
    pub fn for_sample(
        simulation: &Simulation<Ring>,
        stress: f64,
        inertial_number: f64,
    ) -> Result<Self, DemError> {
        Ok(Self {
            stress,
            servo: quasi_static_servo(simulation, stress, inertial_number)?,
            equilibrium: EquilibriumCriterion::default(),
            affine_until: 0.2,
        })
    }

    /// Check every field.
    ///
    /// # Errors
    /// Naming the field.
    pub fn validate(&self) -> Result<(), DemError> {
        check_positive("compaction.stress", self.stress)?;
        if !(0.0..1.0).contains(&self.affine_until) {
            return Err(DemError::InvalidParameter {
                field: "compaction.affine_until",
                value: self.affine_until,
                allowed: "in [0, 1)",
            });
        }
        self.servo.validate()?;
        self.equilibrium.validate()
    }
}

/// A servo for the ring that loads quasi-statically at stress `stress` (Pa):
/// - rate cap `ε̇_max = I / (D50 sqrt(ρ/σ))` from the inertial number `I` (SPEC §9), with
///   D50 the median equivalent diameter and ρ the grain density;
/// - proportional gain from the stability of the wall itself: one step of the servo must
///   change the wall contact forces by less than 30 % of the stress error. With `N_c ≈ πR/D50`
///   particles against the ring, the boundary stress changes by `N_c k ε̇ Δt /(2π t)` per
///   step, so `g = 0.3 · 2π / (N_c κ Δt)` with κ = k/(σ t). The stiffness `k = k_n + c_n/Δt`
///   includes the normal dashpot `c_n` (for the median particle mass if mass-proportional):
///   a dashpot answers a change of wall velocity within the same step;
/// - integral time `T_i = 2 T_w`, twice the time `T_w = 2R/c` a pressure wave needs to cross
///   the sample (`c = sqrt(K/ρ_A)`, `K ≈ k_n/2` the 2D bulk stiffness per unit thickness,
///   ρ_A the areal mass density): slow enough not to fight the sample's own dynamics.
///
/// # Errors
/// [`DemError::InvalidParameter`] naming `stress` or `inertial_number`.
pub fn quasi_static_servo(
    simulation: &Simulation<Ring>,
    stress: f64,
    inertial_number: f64,
) -> Result<ServoSettings, DemError> {
    let basis = ServoBasis::of(simulation, stress, inertial_number)?;
    let d50 = basis.median_diameter;
    let wall_particles = (std::f64::consts::PI * ring_radius(simulation.boundary()) / d50).max(1.0);
    let gain =
        0.3 * std::f64::consts::TAU / (wall_particles * basis.kappa * simulation.time_step());
    ServoSettings::new(
        gain,
        2.0 * wave_crossing_time(simulation),
        basis.max_strain_rate,
    )
}

/// The ring's current largest radius (m).
fn ring_radius(ring: &Ring) -> f64 {
    ring.initial_radius() * ring.stretch().max_element()
}

/// Time `T_w = 2R/c` a pressure wave needs to cross the sample in the ring (s): R the
/// ring's largest radius, `c = sqrt(K/ρ_A)` with `K ≈ k_n/2` the 2D bulk stiffness per
/// unit thickness and ρ_A the particles' mass over the ring's area. It sets the servo's
/// integral time ([`quasi_static_servo`]) and the phases of
/// [`Recompaction::Alternating`]; it grows with the square root of the particle count.
pub fn wave_crossing_time(simulation: &Simulation<Ring>) -> f64 {
    let ring = simulation.boundary();
    let mass: f64 = simulation.particles().masses().iter().sum();
    let bulk_stiffness = 0.5 * simulation.params().contact.normal_stiffness;
    2.0 * ring_radius(ring) / wave_speed(bulk_stiffness, mass, ring.area())
}

/// Pressure-wave speed `c = sqrt(K/ρ_A)` of a 2D assembly with bulk stiffness `K` per unit
/// thickness (N/m) and `mass` (kg) spread over `area` (m²).
fn wave_speed(bulk_stiffness: f64, mass: f64, area: f64) -> f64 {
    let areal_density = mass / area.max(f64::MIN_POSITIVE);
    (bulk_stiffness / areal_density).sqrt()
}

/// What [`quasi_static_servo`] and [`oedometer_servo`] derive alike from the sample.
struct ServoBasis {
    /// Median equivalent diameter D50 (m).
    median_diameter: f64,
    /// Rate cap `ε̇_max = I / (D50 sqrt(ρ/σ))` (1/s).
    max_strain_rate: f64,
    /// `κ = (k_n + c_n/Δt)/(σ t)`: a wall contact's stiffness within one step, relative
    /// to the target stress (1/m).
    kappa: f64,
    /// Total particle mass (kg).
    mass: f64,
    /// `K ≈ k_n/2`, the 2D bulk stiffness per unit thickness (N/m).
    bulk_stiffness: f64,
}

impl ServoBasis {
    /// # Errors
    /// [`DemError::InvalidParameter`] naming `stress` or `inertial_number`.
    fn of<B: Boundary>(
        simulation: &Simulation<B>,
        stress: f64,
        inertial_number: f64,
    ) -> Result<Self, DemError> {
        check_positive("stress", stress)?;
        check_positive("inertial_number", inertial_number)?;
        let particles = simulation.particles();
        let params = simulation.params();
        let mass: f64 = particles.masses().iter().sum();
        let solid = particles.total_area().max(f64::MIN_POSITIVE);
        let d50 = median_equivalent_diameter(particles);
        let grain_density = mass / (solid * params.thickness);
        let max_strain_rate = inertial_number / (d50 * (grain_density / stress).sqrt());
        let step_stiffness = params.contact.normal_stiffness
            + normal_dashpot(particles, params) / simulation.time_step();
        Ok(Self {
            median_diameter: d50,
            max_strain_rate,
            kappa: step_stiffness / (stress * params.thickness),
            mass,
            bulk_stiffness: 0.5 * params.contact.normal_stiffness,
        })
    }

    /// Pressure-wave speed `c = sqrt(K/ρ_A)` with the areal mass density over `area`.
    fn wave_speed(&self, area: f64) -> f64 {
        wave_speed(self.bulk_stiffness, self.mass, area)
    }
}

/// Median area-equivalent diameter `2 sqrt(ab)` of the particles (m).
pub fn median_equivalent_diameter(particles: &ParticleSet) -> f64 {
    if particles.is_empty() {
        return 0.0;
    }
    let mut d: Vec<f64> = (0..particles.len())
        .map(|i| 2.0 * (particles.semi_major()[i] * particles.semi_minor()[i]).sqrt())
        .collect();
    d.sort_by(f64::total_cmp);
    d[d.len() / 2]
}

/// Run mode 1 at the isotropic target of `settings` until the equilibrium criterion holds.
///
/// # Errors
/// Validation errors; [`DemError::NotInEquilibrium`] when the budget runs out;
/// [`DemError::Diverged`].
pub fn settle(
    simulation: &mut Simulation<Ring>,
    settings: &CompactionSettings,
    procedure: &'static str,
) -> Result<EquilibriumReport, DemError> {
    settings.validate()?;
    simulation
        .boundary_mut()
        .set_control(RingControl::isotropic(settings.stress, settings.servo))?;
    let target = settings.stress;
    settle_at_control(
        simulation,
        settings.equilibrium,
        procedure,
        |_| 0.0,
        |stress, _| (stress.xx - target).abs().max((stress.yy - target).abs()) / target,
    )
}

/// Run check intervals of `criterion` under the control already set until the
/// unbalanced-force ratio, the kinetic-energy ratio and the stress error are all within
/// it. Over each interval the boundary stress and `control_stress` are averaged;
/// `stress_error` gets both means. The report carries the mean boundary stress.
///
/// # Errors
/// [`DemError::NotInEquilibrium`] naming `procedure` when the budget runs out;
/// [`DemError::Diverged`].
fn settle_at_control<B: Boundary>(
    simulation: &mut Simulation<B>,
    criterion: EquilibriumCriterion,
    procedure: &'static str,
    control_stress: impl Fn(&Simulation<B>) -> f64 + Sync,
    stress_error: impl Fn(Tensor2, f64) -> f64,
) -> Result<EquilibriumReport, DemError> {
    let mut steps = 0u64;
    loop {
        let mut sum = Tensor2::ZERO;
        let mut control_sum = 0.0;
        let mut count = 0u32;
        let mut average = |sim: &Simulation<B>| {
            sum += sim.boundary_stress();
            control_sum += control_stress(sim);
            count += 1;
            Ok(ObserverAction::Continue)
        };
        let interval = criterion.check_interval.min(criterion.max_steps - steps);
        steps += simulation.run_with(interval, &mut [&mut average])?;
        let scale = 1.0 / f64::from(count.max(1));
        let stress = sum.scaled(scale);
        let stress_error = stress_error(stress, control_sum * scale);
        let measures = simulation.equilibrium();
        if measures.unbalanced_force_ratio <= criterion.max_unbalanced_force_ratio
            && measures.kinetic_energy_ratio <= criterion.max_kinetic_energy_ratio
            && stress_error <= criterion.stress_tolerance
        {
            let coordination = simulation.coordination();
            return Ok(EquilibriumReport {
                steps,
                measures,
                stress,
                stress_error,
                void_ratio: simulation.void_ratio().unwrap_or(f64::NAN),
                floaters: coordination.floaters,
                gamma: coordination.gamma,
            });
        }
        if steps >= criterion.max_steps {
            return Err(DemError::NotInEquilibrium {
                procedure,
                steps,
                unbalanced_force_ratio: measures.unbalanced_force_ratio,
                kinetic_energy_ratio: measures.kinetic_energy_ratio,
                stress_error,
            });
        }
    }
}

/// The approach phase of [`CompactionSettings::affine_until`]: close the ring at the rate
/// cap, remapping the particle centres with it, until the mean boundary stress reaches
/// `affine_until · σ_c`. Returns the steps taken (0 if already there or disabled).
///
/// # Errors
/// [`DemError::NotInEquilibrium`] naming `procedure` if the step budget runs out first;
/// [`DemError::Diverged`].
pub fn affine_approach(
    simulation: &mut Simulation<Ring>,
    settings: &CompactionSettings,
    procedure: &'static str,
) -> Result<u64, DemError> {
    settings.validate()?;
    let threshold = settings.affine_until * settings.stress;
    if threshold <= 0.0 || simulation.boundary_stress().mean() >= threshold {
        return Ok(0);
    }
    simulation
        .boundary_mut()
        .set_control(RingControl::isotropic_strain_rate(
            settings.servo.max_strain_rate,
        ))?;
    let centre = simulation.boundary().centre();
    affine_steps(
        simulation,
        settings,
        procedure,
        centre,
        |sim| sim.boundary_stress().mean(),
        |sim| sim.boundary().stretch(),
    )
}

/// The loop of an affine approach under the strain-rate control already set: step,
/// scaling the particle positions about `origin` by the step's change of `stretch` (per
/// axis), until `loading_stress` reaches `affine_until · σ`. Returns the steps taken.
///
/// # Errors
/// [`DemError::NotInEquilibrium`] naming `procedure` if the step budget of
/// `settings.equilibrium` runs out first; [`DemError::Diverged`].
fn affine_steps<B: Boundary>(
    simulation: &mut Simulation<B>,
    settings: &CompactionSettings,
    procedure: &'static str,
    origin: DVec2,
    loading_stress: impl Fn(&Simulation<B>) -> f64,
    stretch: impl Fn(&Simulation<B>) -> DVec2,
) -> Result<u64, DemError> {
    let threshold = settings.affine_until * settings.stress;
    let mut steps = 0u64;
    while loading_stress(simulation) < threshold {
        if steps >= settings.equilibrium.max_steps {
            return Err(DemError::NotInEquilibrium {
                procedure,
                steps,
                unbalanced_force_ratio: f64::NAN,
                kinetic_energy_ratio: f64::NAN,
                stress_error: 1.0 - loading_stress(simulation) / settings.stress,
            });
        }
        let before = stretch(simulation);
        simulation.step()?;
        let ratio = stretch(simulation) / before;
        simulation.particles_mut().scale_positions(origin, ratio)?;
        steps += 1;
    }
    Ok(steps)
}

/// Isotropic compaction to σ_c (thesis 4.2.3 step 1, 6.2.2 step 1): the affine approach of
/// [`CompactionSettings::affine_until`], then mode 1 until equilibrium. The report counts
/// the steps of both; the strain reference of the ring is reset at the end.
///
/// # Errors
/// As [`settle`].
pub fn isotropic_compaction(
    simulation: &mut Simulation<Ring>,
    settings: &CompactionSettings,
) -> Result<EquilibriumReport, DemError> {
    let approach = affine_approach(simulation, settings, "isotropic_compaction (approach)")?;
    let mut report = settle(simulation, settings, "isotropic_compaction")?;
    report.steps += approach;
    simulation.boundary_mut().reset_strain_reference();
    Ok(report)
}

/// Which floaters the moist-tamping procedure removes (thesis 4.3.1.1, samples A–D).
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, rename_all = "snake_case")]
pub enum FloaterRemoval {
    /// Keep every floater (sample D).
    None,
    /// Remove up to `count` floaters from each void (two → sample B, one → sample C), the
    /// lowest-numbered first. Voids come from [`crate::floater_voids`].
    PerPore {
        /// Floaters removed per void, ≥ 1.
        count: usize,
    },
    /// Remove every floater (sample A).
    All,
    /// Remove this fraction of the floaters (rounded to the nearest count), spread evenly
    /// over them in index order. The thesis' table 4.3 gives its samples' floater counts
    /// rather than a rule: B keeps 705 and C 1,245 of D's 1,380, so C is D with 9.8 % of
    /// its floaters removed (docs/guide.md, "`void-ratio`").
    Fraction {
        /// Fraction removed, in [0, 1].
        fraction: f64,
    },
}

/// How [`moist_tamping`] shrinks the particles back and returns the sample to σ_c.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, rename_all = "snake_case")]
pub enum Recompaction {
    /// The shrink is ramped under the stress servo (mode 1), which closes the ring with
    /// the particles as they shrink, so few contacts open: at 2,000 discs it left 1.3 %
    /// floaters, too few for samples A–D to differ (docs/guide.md).
    Servo,
    /// Thesis 4.2.3 step 4–5 with mode 2: the ring is held still while the particles
    /// shrink, so contacts open and floaters form; then it alternates phases of isotropic
    /// compression at the servo's rate cap with phases held still (relaxation) until the
    /// mean boundary stress reaches σ_c, and the servo then settles the sample. Each phase
    /// lasts `phase_crossings` times the wave-crossing time [`wave_crossing_time`] of the
    /// shrunk sample, so a phase means the same to the sample at every size: in fixed
    /// steps, 3,000-step phases left 10 % floaters at 400 discs but 0.2 % at 10,000, where
    /// 3,000 steps are about 2.6 crossings (docs/guide.md). [`MoistTampingSettings::thesis`]
    /// uses [`Recompaction::THESIS_PHASE_CROSSINGS`].
    Alternating {
        /// Length of each loading and each relaxation phase in wave-crossing times,
        /// finite and in (0, 1e4].
        phase_crossings: f64,
    },
}

impl Recompaction {
    /// Phase length of [`MoistTampingSettings::thesis`], in wave-crossing times. Measured
    /// at σ_c = 100 kPa, κ = 1000, no floater removed (docs/guide.md, `prepare`): phases
    /// of about 2.6 crossings left 0.2 % floaters at 10,000 discs, 4.3 crossings 7.5 % on
    /// average at 400 discs, 5.7 crossings 7.1 % at 2,000 discs, about 8.5 crossings 8.0 %
    /// at 10,000 and 12.8 crossings 9.3 % at 400 discs; 10 crossings leave 6.5–8.0 % from
    /// 400 to 10,000 discs. (The crossing time was 234 steps at 400 discs and 522 at 2,000;
    /// the 10,000-disc figures assume its √particles growth, about 1,170 steps.)
    pub const THESIS_PHASE_CROSSINGS: f64 = 10.0;
}

/// Settings of [`moist_tamping`].
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct MoistTampingSettings {
    /// Target stress, servo and equilibrium for every relaxation.
    pub compaction: CompactionSettings,
    /// Expand/shrink cycles, ≥ 1.
    pub cycles: usize,
    /// Relative diameter increase of each expansion, in (0, 1) (thesis: 0.05).
    pub expansion: f64,
    /// Steps over which each size change is ramped, ≥ 1 (a gradual change reaches the
    /// same state without launching particles).
    pub ramp_steps: u64,
    /// Floaters removed at the end.
    pub removal: FloaterRemoval,
    /// How each shrink returns the sample to σ_c.
    pub recompaction: Recompaction,
}

impl MoistTampingSettings {
    /// Thesis values: 3 cycles of +5 %, ramped over 2,000 steps, the given removal; each
    /// shrink followed by the thesis' mode-2 recompaction ([`Recompaction::Alternating`]
    /// with [`Recompaction::THESIS_PHASE_CROSSINGS`]).
    pub fn thesis(compaction: CompactionSettings, removal: FloaterRemoval) -> Self {
        Self {
            compaction,
            cycles: 3,
            expansion: 0.05,
            ramp_steps: 2000,
            removal,
            recompaction: Recompaction::Alternating {
                phase_crossings: Recompaction::THESIS_PHASE_CROSSINGS,
            },
        }
    }

    /// Check every field.
    ///
    /// # Errors
    /// Naming the field.
    pub fn validate(&self) -> Result<(), DemError> {
        self.compaction.validate()?;
        check_at_least_one("moist_tamping.cycles", self.cycles as u64)?;
        check_unit_open("moist_tamping.expansion", self.expansion)?;
        check_at_least_one("moist_tamping.ramp_steps", self.ramp_steps)?;
        if let FloaterRemoval::PerPore { count } = self.removal {
            check_at_least_one("moist_tamping.removal.count", count as u64)?;
        }
        if let FloaterRemoval::Fraction { fraction } = self.removal
            && !(0.0..=1.0).contains(&fraction)
        {
            return Err(DemError::InvalidParameter {
                field: "moist_tamping.removal.fraction",
                value: fraction,
                allowed: "in [0, 1]",
            });
        }
        if let Recompaction::Alternating { phase_crossings } = self.recompaction
            && !(phase_crossings > 0.0 && phase_crossings <= 1e4)
        {
            return Err(DemError::InvalidParameter {
                field: "moist_tamping.recompaction.phase_crossings",
                value: phase_crossings,
                allowed: "in (0, 1e4]",
            });
        }
        Ok(())
    }
}

/// What [`moist_tamping`] did.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct MoistTampingReport {
    /// Equilibrium after the initial compaction.
    pub compaction: EquilibriumReport,
    /// Equilibrium after each expansion and each shrink, in order.
    pub cycles: Vec<EquilibriumReport>,
    /// Floaters before removal.
    pub floaters_before_removal: usize,
    /// Particles removed.
    pub removed: usize,
    /// Equilibrium after removal (the sample).
    pub sample: EquilibriumReport,
}

/// Change every particle's size by the total factor `factor` over `ramp_steps` steps
/// under the current control mode.
fn ramp_sizes(
    simulation: &mut Simulation<Ring>,
    factor: f64,
    ramp_steps: u64,
) -> Result<(), DemError> {
    let per_step = factor.powf(1.0 / ramp_steps as f64);
    let mut applied = 1.0;
    for k in 0..ramp_steps {
        // The last step lands exactly on the total factor.
        let step_factor = if k + 1 == ramp_steps {
            factor / applied
        } else {
            per_step
        };
        simulation.particles_mut().scale_sizes(step_factor)?;
        applied *= step_factor;
        simulation.update_time_step();
        simulation.step()?;
    }
    Ok(())
}

/// Mode 2 loading and relaxation in turn (thesis 4.2.3): phases of `phase_crossings`
/// wave-crossing times (at least one step) of isotropic compression at the servo's rate
/// cap, then as many steps with the ring held still, until the mean boundary stress at
/// the end of a relaxation reaches σ_c. The first relaxation comes before any loading.
///
/// # Errors
/// [`DemError::NotInEquilibrium`] when σ_c is not reached within the equilibrium
/// criterion's step budget; [`DemError::Diverged`].
fn alternate_to_stress(
    simulation: &mut Simulation<Ring>,
    compaction: &CompactionSettings,
    phase_crossings: f64,
) -> Result<(), DemError> {
    let phase_steps =
        (phase_crossings * wave_crossing_time(simulation) / simulation.time_step()).ceil();
    // The validated phase and a finite crossing time give a finite positive count; the
    // cast saturates, and the step budget below bounds the loop either way.
    let phase_steps = (phase_steps as u64).max(1);
    let rate = compaction.servo.max_strain_rate;
    let budget = compaction.equilibrium.max_steps;
    let mut steps = 0;
    simulation.boundary_mut().set_control(RingControl::Fixed)?;
    simulation.run(phase_steps)?;
    steps += phase_steps;
    loop {
        let stress = simulation.boundary_stress();
        if 0.5 * (stress.xx + stress.yy) >= compaction.stress {
            return Ok(());
        }
        if steps >= budget {
            let measures = simulation.equilibrium();
            return Err(DemError::NotInEquilibrium {
                procedure: "moist_tamping (alternating recompaction)",
                steps,
                unbalanced_force_ratio: measures.unbalanced_force_ratio,
                kinetic_energy_ratio: measures.kinetic_energy_ratio,
                stress_error: (compaction.stress - 0.5 * (stress.xx + stress.yy))
                    / compaction.stress,
            });
        }
        simulation
            .boundary_mut()
            .set_control(RingControl::isotropic_strain_rate(rate))?;
        simulation.run(phase_steps)?;
        simulation.boundary_mut().set_control(RingControl::Fixed)?;
        simulation.run(phase_steps)?;
        steps += 2 * phase_steps;
    }
}

/// The moist-tamping loose structure (thesis 4.2.3): compact to σ_c; then `cycles` times
/// grow every diameter by `expansion`, relax under σ_c, shrink back, relax; then remove
/// floaters by `removal` and relax again. The strain reference is reset at the end.
///
/// # Errors
/// Validation errors naming the field; as [`settle`].
pub fn moist_tamping(
    simulation: &mut Simulation<Ring>,
    settings: &MoistTampingSettings,
) -> Result<MoistTampingReport, DemError> {
    settings.validate()?;
    let compaction = &settings.compaction;
    let mut report = MoistTampingReport {
        compaction: isotropic_compaction(simulation, compaction)?,
        ..MoistTampingReport::default()
    };
    let grow = 1.0 + settings.expansion;
    for _ in 0..settings.cycles {
        ramp_sizes(simulation, grow, settings.ramp_steps)?;
        report
            .cycles
            .push(settle(simulation, compaction, "moist_tamping (expanded)")?);
        match settings.recompaction {
            Recompaction::Servo => ramp_sizes(simulation, 1.0 / grow, settings.ramp_steps)?,
            Recompaction::Alternating { phase_crossings } => {
                simulation.boundary_mut().set_control(RingControl::Fixed)?;
                ramp_sizes(simulation, 1.0 / grow, settings.ramp_steps)?;
                alternate_to_stress(simulation, compaction, phase_crossings)?;
            }
        }
        report
            .cycles
            .push(settle(simulation, compaction, "moist_tamping (shrunk)")?);
    }
    let floaters = simulation.floaters();
    report.floaters_before_removal = floaters.len();
    let remove = select_floaters(simulation, &floaters, settings.removal);
    report.removed = remove.len();
    if !remove.is_empty() {
        simulation.remove_particles(&remove)?;
    }
    report.sample = settle(
        simulation,
        compaction,
        "moist_tamping (after floater removal)",
    )?;
    simulation.boundary_mut().reset_strain_reference();
    Ok(report)
}

/// The floaters `removal` picks out of `floaters`.
pub fn select_floaters(
    simulation: &Simulation<Ring>,
    floaters: &[usize],
    removal: FloaterRemoval,
) -> Vec<usize> {
    match removal {
        FloaterRemoval::None => Vec::new(),
        FloaterRemoval::All => floaters.to_vec(),
        FloaterRemoval::PerPore { count } => {
            let cell = 0.1 * min_equivalent_diameter(simulation.particles());
            let voids = crate::floater_voids(simulation, floaters, cell);
            let mut taken: std::collections::HashMap<u32, usize> = Default::default();
            let mut remove = Vec::new();
            for (&floater, void) in floaters.iter().zip(&voids) {
                let Some(void) = void else { continue };
                let used = taken.entry(*void).or_insert(0);
                if *used < count {
                    *used += 1;
                    remove.push(floater);
                }
            }
            remove
        }
        FloaterRemoval::Fraction { fraction } => evenly_spaced(floaters, fraction),
    }
}

/// `round(fraction · n)` of the `n` items, evenly spaced: the one at the middle of each of
/// that many equal stretches of the list.
fn evenly_spaced(items: &[usize], fraction: f64) -> Vec<usize> {
    let n = items.len();
    let count = ((fraction.clamp(0.0, 1.0) * n as f64).round() as usize).min(n);
    // Positions ⌊(2j + 1) n / (2 count)⌋ differ by at least ⌊n / count⌋ ≥ 1: distinct.
    (0..count)
        .map(|j| items[(2 * j + 1) * n / (2 * count)])
        .collect()
}

fn min_equivalent_diameter(particles: &ParticleSet) -> f64 {
    (0..particles.len())
        .map(|i| 2.0 * (particles.semi_major()[i] * particles.semi_minor()[i]).sqrt())
        .fold(f64::INFINITY, f64::min)
}

/// Settings of [`pluviation`].
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct PluviationSettings {
    /// Target stress, servo and equilibrium for the compaction and the final relaxation.
    pub compaction: CompactionSettings,
    /// Friction during compaction (thesis: 10), ≥ 0.
    pub initial_friction: f64,
    /// Friction at the end (thesis: 0.5), ≥ 0.
    pub final_friction: f64,
    /// Friction is lowered geometrically in this many stages, ≥ 1.
    pub stages: usize,
    /// Steps under mode 1 at each intermediate friction, ≥ 1.
    pub steps_per_stage: u64,
}

impl PluviationSettings {
    /// Thesis values: friction 10 → 0.5 in 10 stages.
    pub fn thesis(compaction: CompactionSettings, steps_per_stage: u64) -> Self {
        Self {
            compaction,
            initial_friction: 10.0,
            final_friction: 0.5,
            stages: 10,
            steps_per_stage,
        }
    }

    /// Check every field.
    ///
    /// # Errors
    /// Naming the field.
    pub fn validate(&self) -> Result<(), DemError> {
        self.compaction.validate()?;
        check_non_negative("pluviation.initial_friction", self.initial_friction)?;
        check_non_negative("pluviation.final_friction", self.final_friction)?;
        check_at_least_one("pluviation.stages", self.stages as u64)?;
        check_at_least_one("pluviation.steps_per_stage", self.steps_per_stage)?;
        Ok(())
    }
}

/// What [`pluviation`] did.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct PluviationReport {
    /// Equilibrium after compaction at the initial friction.
    pub compaction: EquilibriumReport,
    /// Void ratio after each friction stage.
    pub stage_void_ratios: Vec<f64>,
    /// Equilibrium at the final friction (the sample).
    pub sample: EquilibriumReport,
}

/// The "pluviation" procedure of thesis 6.2.2: compact to σ_c at a very high particle
/// friction, lower the friction in stages to its final value under σ_c (mode 1), then
/// relax to equilibrium. The strain reference is reset at the end.
///
/// # Errors
/// Validation errors naming the field; as [`settle`].
pub fn pluviation(
    simulation: &mut Simulation<Ring>,
    settings: &PluviationSettings,
) -> Result<PluviationReport, DemError> {
    settings.validate()?;
    let compaction = &settings.compaction;
    simulation
        .particles_mut()
        .set_friction_all(settings.initial_friction)?;
    let mut report = PluviationReport {
        compaction: isotropic_compaction(simulation, compaction)?,
        ..PluviationReport::default()
    };
    let ratio = if settings.initial_friction > 0.0 {
        (settings.final_friction / settings.initial_friction).powf(1.0 / settings.stages as f64)
    } else {
        0.0
    };
    for stage in 1..=settings.stages {
        let friction = if stage == settings.stages {
            settings.final_friction
        } else {
            settings.initial_friction * ratio.powi(stage as i32)
        };
        simulation.particles_mut().set_friction_all(friction)?;
        simulation.run(settings.steps_per_stage)?;
        report
            .stage_void_ratios
            .push(simulation.void_ratio().unwrap_or(f64::NAN));
    }
    report.sample = settle(simulation, compaction, "pluviation (final)")?;
    simulation.boundary_mut().reset_strain_reference();
    Ok(report)
}

/// Draw `spec.particle_count` grains (as [`generate_sample`]; `spec.ring_segments` is
/// not used) and place them at random, without overlap, in an [`Oedometer`] box of
/// height / width `height_to_width` whose area makes the solid fraction
/// `spec.packing_fraction`. The box has its lower-left corner at `(−W/2, 0)` and smooth
/// walls (friction 0: the ideal oedometer, whose side walls carry no shear); the
/// particles get `params.friction`.
///
/// # Errors
/// Validation errors naming the field (`height_to_width` must be finite and > 0);
/// [`DemError::CannotGenerate`] when a grain finds no free spot.
pub fn generate_oedometer_sample(
    spec: &SampleSpec,
    params: &DemParameters,
    height_to_width: f64,
) -> Result<Simulation<Oedometer>, DemError> {
    spec.validate()?;
    params.validate()?;
    check_positive("height_to_width", height_to_width)?;
    let mut rng = ChaCha8Rng::seed_from_u64(spec.seed);
    let grains = draw_grains(spec, &mut rng);
    let area = solid_area(&grains) / spec.packing_fraction;
    let width = (area / height_to_width).sqrt();
    let height = height_to_width * width;
    let lower_left = DVec2::new(-0.5 * width, 0.0);
    let upper_right = lower_left + DVec2::new(width, height);
    let placed = place_grains(
        &grains,
        &mut rng,
        lower_left,
        upper_right,
        spec.attempts_per_particle,
        |rng, a| {
            let span = DVec2::new(width, height) - DVec2::splat(2.0 * a);
            let unit = DVec2::new(rng.random::<f64>(), rng.random::<f64>());
            lower_left + DVec2::splat(a) + unit * span.max(DVec2::ZERO)
        },
    )
    .map_err(|placed| DemError::CannotGenerate {
        placed,
        requested: spec.particle_count,
        ring_radius: (area / std::f64::consts::PI).sqrt(),
        packing_fraction: spec.packing_fraction,
    })?;
    let mut particles = ParticleSet::new();
    for shape in placed {
        particles.push(shape, params.density, params.thickness, params.friction)?;
    }
    let box_ = Oedometer::new(lower_left, width, height, 0.0)?;
    Simulation::new(*params, particles, box_)
}

/// A platen servo that loads quasi-statically at stress `stress` (Pa), derived as
/// [`quasi_static_servo`] is for the ring:
/// - rate cap `ε̇_max = I / (D50 sqrt(ρ/σ))` from the inertial number `I`;
/// - gain from the stability of the platen: `W/D50` grains under it each compressed by
///   `ε̇ H Δt` change its stress by `κ ε̇ H Δt / D50` relative; one step may change it by
///   30 % of the error, so `g = 0.3 D50 / (κ H Δt)`, `κ = (k_n + c_n/Δt)/(σ t)`;
/// - integral time `T_i = 4 H / c`, twice the time of a wave's round trip between platen
///   and bottom, `c = sqrt(K/ρ_A)`, `K ≈ k_n/2`.
///
/// # Errors
/// [`DemError::InvalidParameter`] naming `stress` or `inertial_number`.
pub fn oedometer_servo(
    simulation: &Simulation<Oedometer>,
    stress: f64,
    inertial_number: f64,
) -> Result<ServoSettings, DemError> {
    let basis = ServoBasis::of(simulation, stress, inertial_number)?;
    let box_ = simulation.boundary();
    let height = box_.height();
    let gain = 0.3 * basis.median_diameter / (basis.kappa * height * simulation.time_step());
    let crossing = height / basis.wave_speed(box_.area());
    ServoSettings::new(gain, 4.0 * crossing, basis.max_strain_rate)
}

/// Normal dashpot coefficient of a median particle's contact (N·s/m).
fn normal_dashpot(particles: &ParticleSet, params: &DemParameters) -> f64 {
    match params.contact.damping {
        ContactDamping::StiffnessProportional { beta } => beta * params.contact.normal_stiffness,
        ContactDamping::MassProportional { normal_rate, .. } => {
            let mut masses = particles.masses().to_vec();
            masses.sort_by(f64::total_cmp);
            normal_rate * masses.get(masses.len() / 2).copied().unwrap_or(0.0)
        }
    }
}

/// Servo the platen to `settings.stress` until the equilibrium criterion holds (the
/// platen stress averaged over a check interval within the tolerance of the target).
/// The report's `stress` is the averaged total boundary stress of the box (σ_yy there is
/// the area-weighted vertical stress, not the platen's alone).
///
/// # Errors
/// Validation errors; [`DemError::NotInEquilibrium`] naming `procedure` when the budget
/// runs out; [`DemError::Diverged`].
pub fn settle_oedometer(
    simulation: &mut Simulation<Oedometer>,
    settings: &CompactionSettings,
    procedure: &'static str,
) -> Result<EquilibriumReport, DemError> {
    settings.validate()?;
    simulation
        .boundary_mut()
        .set_control(PlatenControl::StressServo {
            stress: settings.stress,
            servo: settings.servo,
        })?;
    let target = settings.stress;
    settle_at_control(
        simulation,
        settings.equilibrium,
        procedure,
        |sim| sim.boundary().platen_stress(),
        |_, platen| (platen - target).abs() / target,
    )
}

/// One-dimensional compaction in the oedometer to the platen stress `settings.stress`:
/// an affine approach (the platen descends at the servo's rate cap and the particle
/// heights are remapped with it, until the platen carries `affine_until · σ`), then the
/// platen servo until equilibrium ([`settle_oedometer`]). The settlement reference is
/// reset at the end.
///
/// # Errors
/// As [`settle_oedometer`].
pub fn oedometer_compaction(
    simulation: &mut Simulation<Oedometer>,
    settings: &CompactionSettings,
) -> Result<EquilibriumReport, DemError> {
    const PROCEDURE: &str = "oedometer_compaction";
    settings.validate()?;
    let mut approach = 0u64;
    if settings.affine_until * settings.stress > 0.0 {
        let rate = settings.servo.max_strain_rate;
        simulation
            .boundary_mut()
            .set_control(PlatenControl::StrainRate { rate })?;
        let bottom = simulation.boundary().lower_left();
        approach = affine_steps(
            simulation,
            settings,
            PROCEDURE,
            bottom,
            |sim| sim.boundary().platen_stress(),
            |sim| DVec2::new(1.0, sim.boundary().height()),
        )?;
    }
    let mut report = settle_oedometer(simulation, settings, PROCEDURE)?;
    report.steps += approach;
    simulation.boundary_mut().reset_settlement_reference();
    Ok(report)
}
