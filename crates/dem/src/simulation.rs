//! The simulation and its step: an ordered list of stages, each timed.
//!
//! How a step works ([`Simulation::step`]):
//! 1. [`Stage::BroadPhase`] — if any body moved (or grew) by more than half the Verlet
//!    skin since the last build, rebuild the candidate pairs; the [`ContactSet`] carries
//!    the history over.
//! 2. [`Stage::Forces`] — narrow phase and force law for every candidate at positions
//!    `x_N` and velocities `v_{N−½}`; contacts appear and vanish here only.
//!    [`Stage::Sums`] — each wall segment sums its load; each particle's sums (its
//!    first-body slots come with the force stage, its second-body slots are added in
//!    slot order) are completed inside the integrator's pass in [`Simulation::step`]
//!    and [`Simulation::run`], and in a pass of their own here in
//!    [`Simulation::step_with`], whose callback may read them. Same order, same bits.
//! 3. [`Stage::ExternalLoads`] — add the caller's per-particle forces and torques and
//!    per-segment wall loads (the hook where the driver adds pore-pressure forces); the
//!    particles' loads are added in the integrator's pass where it completes the sums.
//! 4. [`Stage::Integrate`] — the damped leap-frog update of SPEC §3 (eqs 3.31–3.32
//!    corrected) to `v_{N+½}`, `ω_{N+½}`, `x_{N+1}`, `θ_{N+1}`.
//! 5. [`Stage::Boundary`] — total boundary stress (eq 2.12) from this step's wall loads;
//!    the boundary moves its walls (servo modes live in the boundary).
//! 6. [`Stage::Observers`] — end-of-step observers ([`Simulation::run_with`]).
//!
//! The simulation owns its state; stages are private methods in that order, each wrapped
//! in a timer ([`StageTimers`]). Results are bitwise independent of the number of rayon
//! threads: every parallel loop writes per-element outputs, and every sum runs in a fixed
//! order.
//!
//! Units: SI. Forces are per slice of thickness `t`: stress = force/(length·t).

use std::time::{Duration, Instant};

use glam::DVec2;
use poredem_geometry::{BroadPhase, SupportForm};
use rayon::prelude::*;

use crate::boundary::{Boundary, BoundaryReading, WallSet};
use crate::contacts::{ContactSet, ForceContext, pieces_for};
use crate::params::{DampingFrame, DemParameters, check_non_negative, check_positive};
use crate::{DemError, ParticleSet, Tensor2};

/// The stages of a step, in execution order.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum Stage {
    /// Candidate pairs (rebuilt only when the Verlet skin is exceeded).
    BroadPhase,
    /// Narrow phase, force law, contact lifecycle.
    Forces,
    /// Per-body sums of the contact forces and moments, in a fixed order.
    Sums,
    /// Caller-supplied forces and torques on particles and walls.
    ExternalLoads,
    /// Damped leap-frog update of the particles.
    Integrate,
    /// Boundary stress reading and wall motion.
    Boundary,
    /// End-of-step observers.
    Observers,
}

impl Stage {
    /// All stages in execution order.
    pub const ALL: [Stage; 7] = [
        Stage::BroadPhase,
        Stage::Forces,
        Stage::Sums,
        Stage::ExternalLoads,
        Stage::Integrate,
        Stage::Boundary,
        Stage::Observers,
    ];

    /// Short name for reports.
    pub fn name(self) -> &'static str {
        match self {
            Stage::BroadPhase => "broad phase",
            Stage::Forces => "contacts and forces",
            Stage::Sums => "sums per body",
            Stage::ExternalLoads => "external loads",
            Stage::Integrate => "integrate",
            Stage::Boundary => "boundary",
            Stage::Observers => "observers",
        }
    }

    fn index(self) -> usize {
        self as usize
    }
}

/// Wall-clock time spent in each stage since the last reset.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct StageTimers {
    totals: [Duration; 7],
}

impl StageTimers {
    /// Time spent in `stage`.
    pub fn get(&self, stage: Stage) -> Duration {
        self.totals[stage.index()]
    }

    /// Time spent in all stages.
    pub fn total(&self) -> Duration {
        self.totals.iter().sum()
    }

    /// Zero every timer.
    pub fn reset(&mut self) {
        *self = Self::default();
    }

    fn add(&mut self, stage: Stage, since: Instant) {
        self.totals[stage.index()] += since.elapsed();
    }

    fn add_duration(&mut self, stage: Stage, duration: Duration) {
        self.totals[stage.index()] += duration;
    }
}

impl std::fmt::Display for StageTimers {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        let total = self.total().as_secs_f64().max(f64::MIN_POSITIVE);
        for (k, stage) in Stage::ALL.iter().enumerate() {
            let t = self.totals[k].as_secs_f64();
            if k > 0 {
                write!(f, ", ")?;
            }
            write!(f, "{} {:.1} %", stage.name(), 100.0 * t / total)?;
        }
        Ok(())
    }
}

/// What an end-of-step observer asks for.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum ObserverAction {
    /// Keep stepping.
    Continue,
    /// Stop after this step.
    Stop,
}

/// An end-of-step observer (output, checks), called after every step of
/// [`Simulation::run_with`].
pub trait Observer<B: Boundary>: Send {
    /// Look at the state after a step.
    ///
    /// # Errors
    /// Any [`DemError`]; it stops the run and is returned by `run_with`.
    fn end_of_step(&mut self, simulation: &Simulation<B>) -> Result<ObserverAction, DemError>;
}

impl<B: Boundary, F> Observer<B> for F
where
    F: FnMut(&Simulation<B>) -> Result<ObserverAction, DemError> + Send,
{
    fn end_of_step(&mut self, simulation: &Simulation<B>) -> Result<ObserverAction, DemError> {
        self(simulation)
    }
}

/// Caller-supplied loads, applied at every step until changed.
#[derive(Clone, Debug, Default, serde::Serialize, serde::Deserialize)]
struct ExternalLoads {
    force: Vec<DVec2>,
    torque: Vec<f64>,
    wall_force: Vec<DVec2>,
    wall_torque: Vec<f64>,
    /// The particle arrays were handed out (may be non-zero); otherwise the stage skips
    /// its pass over the particles.
    particles_used: bool,
    /// The wall arrays were handed out.
    walls_used: bool,
}

/// Equilibrium measures of the current state (SPEC §3).
#[derive(Clone, Copy, Debug, Default, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct EquilibriumMeasures {
    /// Mean |net force| over particles with contacts, divided by the mean contact force.
    pub unbalanced_force_ratio: f64,
    /// Kinetic energy `Σ ½ m v² + ½ I ω²` (J).
    pub kinetic_energy: f64,
    /// Kinetic energy divided by the elastic energy stored in the contacts.
    pub kinetic_energy_ratio: f64,
}

/// Coordination and floaters (SPEC §1).
#[derive(Clone, Copy, Debug, Default, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct Coordination {
    /// Particle–particle contacts M.
    pub particle_contacts: usize,
    /// Particle–wall contacts.
    pub wall_contacts: usize,
    /// Floaters n_f: particles with no contact at all.
    pub floaters: usize,
    /// γ = 2M/N over all N particles.
    pub gamma: f64,
    /// γ with the floaters left out, 2M/(N − n_f).
    pub gamma_without_floaters: f64,
}

/// A DEM simulation: particles, contacts and a boundary, stepped by [`Simulation::step`].
#[derive(Clone, serde::Serialize, serde::Deserialize)]
pub struct Simulation<B: Boundary> {
    params: DemParameters,
    particles: ParticleSet,
    boundary: B,
    contacts: ContactSet,
    broad_phase: BroadPhase,
    reference_centres: Vec<DVec2>,
    reference_radii: Vec<f64>,
    /// Walls much longer than a grain, tested against the particles directly at each
    /// rebuild instead of through the grid (see [`Simulation::stage_broad_phase`]).
    long_walls: Vec<usize>,
    /// End points of the long walls at the last rebuild.
    reference_wall_ends: Vec<(DVec2, DVec2)>,
    rebuild_pending: bool,
    /// Particles may have changed outside the step (sizes, poses): the next broad phase
    /// checks every particle instead of trusting the integrator's displacement flag.
    particles_touched: bool,
    /// Set by the integrator: some particle moved more than half the skin.
    particle_moved_far: bool,
    external: ExternalLoads,
    extra_stiffness: Vec<f64>,
    net_force: Vec<DVec2>,
    net_torque: Vec<f64>,
    wall_force: Vec<DVec2>,
    total_stress: Tensor2,
    time_step: f64,
    time: f64,
    steps: u64,
    /// Wall-clock timings: not part of the physical state, restarted on deserialisation.
    #[serde(skip)]
    timers: StageTimers,
    /// Support forms of the particles (ellipse solver input), kept current by the
    /// integrator and rebuilt when particles were touched from outside.
    forms: Vec<SupportForm>,
    /// Unit major axes `(cos θ, sin θ)` of the particles, rotated incrementally by the
    /// integrator (re-synchronised from θ every [`AXIS_RESYNC_STEPS`] steps).
    axes: Vec<DVec2>,
}

/// A wall segment whose half-length exceeds this many times the largest grain's
/// semi-major axis is paired with the particles directly, not through the cell grid.
const LONG_WALL_FACTOR: f64 = 4.0;
/// Steps between exact re-synchronisations of the tracked particle axes from their angles.
const AXIS_RESYNC_STEPS: u64 = 256;
/// Rotations per step (rad) above which the axis is recomputed from the angle.
const AXIS_TAYLOR_LIMIT: f64 = 1e-3;

impl<B: Boundary> Simulation<B> {
    /// A simulation of `particles` inside `boundary` with parameters `params`; the time
    /// step is the critical one of eq 3.33 ([`Simulation::critical_time_step`]).
    ///
    /// # Errors
    /// [`DemError::InvalidParameter`] from [`DemParameters::validate`].
    pub fn new(
        params: DemParameters,
        particles: ParticleSet,
        boundary: B,
    ) -> Result<Self, DemError> {
        params.validate()?;
        let broad_phase = BroadPhase::new(params.verlet_skin)?;
        let n = particles.len();
        let walls = boundary.walls().segment_count();
        let mut simulation = Self {
            params,
            contacts: ContactSet::new(n, walls),
            particles,
            boundary,
            broad_phase,
            reference_centres: Vec::new(),
            reference_radii: Vec::new(),
            long_walls: Vec::new(),
            reference_wall_ends: Vec::new(),
            rebuild_pending: true,
            particles_touched: true,
            particle_moved_far: false,
            external: ExternalLoads {
                force: vec![DVec2::ZERO; n],
                torque: vec![0.0; n],
                wall_force: vec![DVec2::ZERO; walls],
                wall_torque: vec![0.0; walls],
                particles_used: false,
                walls_used: false,
            },
            extra_stiffness: vec![0.0; n],
            net_force: vec![DVec2::ZERO; n],
            net_torque: vec![0.0; n],
            wall_force: vec![DVec2::ZERO; walls],
            total_stress: Tensor2::ZERO,
            time_step: 0.0,
            time: 0.0,
            steps: 0,
            timers: StageTimers::default(),
            forms: Vec::new(),
            axes: Vec::new(),
        };
        simulation.time_step = simulation.critical_time_step();
        Ok(simulation)
    }

    /// Parameters in use.
    pub fn params(&self) -> &DemParameters {
        &self.params
    }

    /// Replace the parameters (validated). The time step is recomputed by eq 3.33.
    ///
    /// # Errors
    /// [`DemError::InvalidParameter`] from [`DemParameters::validate`].
    pub fn set_params(&mut self, params: DemParameters) -> Result<(), DemError> {
        params.validate()?;
        if params.verlet_skin != self.params.verlet_skin {
            self.broad_phase = BroadPhase::new(params.verlet_skin)?;
            self.rebuild_pending = true;
        }
        self.params = params;
        self.update_time_step();
        Ok(())
    }

    /// The particles.
    pub fn particles(&self) -> &ParticleSet {
        &self.particles
    }

    /// The particles, mutable (velocities, friction, sizes). Particle count changes go
    /// through [`Simulation::remove_particles`]. After changing sizes call
    /// [`Simulation::update_time_step`].
    pub fn particles_mut(&mut self) -> &mut ParticleSet {
        self.particles_touched = true;
        // Angles or sizes may change: the support forms are rebuilt at the next step.
        self.forms.clear();
        &mut self.particles
    }

    /// The boundary.
    pub fn boundary(&self) -> &B {
        &self.boundary
    }

    /// The boundary, mutable (control modes).
    pub fn boundary_mut(&mut self) -> &mut B {
        &mut self.boundary
    }

    /// The contacts and their history.
    pub fn contacts(&self) -> &ContactSet {
        &self.contacts
    }

    /// Time step Δt (s).
    pub fn time_step(&self) -> f64 {
        self.time_step
    }

    /// Simulated time (s).
    pub fn time(&self) -> f64 {
        self.time
    }

    /// Steps taken.
    pub fn step_count(&self) -> u64 {
        self.steps
    }

    /// Per-stage wall-clock timers.
    pub fn timers(&self) -> &StageTimers {
        &self.timers
    }

    /// Per-stage timers, mutable (to reset them).
    pub fn timers_mut(&mut self) -> &mut StageTimers {
        &mut self.timers
    }

    /// Broad-phase rebuilds so far.
    pub fn broad_phase_rebuilds(&self) -> u64 {
        self.broad_phase.rebuilds()
    }

    /// Eq 3.33 with the extra-stiffness hook:
    /// `Δt = FRAC · 2 · min_i sqrt(m_i / (k_max + k_extra,i))`, `k_max = max(k_n, k_s)`.
    /// Infinite for an empty set.
    pub fn critical_time_step(&self) -> f64 {
        let k_max = self.params.max_contact_stiffness();
        let min_ratio = self
            .particles
            .masses()
            .iter()
            .zip(&self.extra_stiffness)
            .map(|(m, extra)| m / (k_max + extra))
            .fold(f64::INFINITY, f64::min);
        self.params.time_step_fraction * 2.0 * min_ratio.sqrt()
    }

    /// Set Δt to [`Simulation::critical_time_step`] (after changing masses or the extra
    /// stiffness).
    pub fn update_time_step(&mut self) {
        self.time_step = self.critical_time_step();
    }

    /// Override the time step (s).
    ///
    /// # Errors
    /// [`DemError::InvalidParameter`] naming `time_step` unless finite and > 0.
    pub fn set_time_step(&mut self, time_step: f64) -> Result<(), DemError> {
        check_positive("time_step", time_step)?;
        self.time_step = time_step;
        Ok(())
    }

    /// Extra stiffness per particle (N/m) entering eq 3.33, e.g. the pore fluid's
    /// `k_f ≈ B_f ℓ² t / A` (SPEC §9). Call [`Simulation::update_time_step`] after filling.
    pub fn extra_stiffness_mut(&mut self) -> &mut [f64] {
        &mut self.extra_stiffness
    }

    /// Validate the extra stiffness array: every entry finite and ≥ 0.
    ///
    /// # Errors
    /// [`DemError::InvalidParameter`] naming `extra_stiffness`.
    pub fn check_extra_stiffness(&self) -> Result<(), DemError> {
        for &k in &self.extra_stiffness {
            check_non_negative("extra_stiffness", k)?;
        }
        Ok(())
    }

    /// External force on each particle (N), applied every step until changed.
    pub fn external_forces_mut(&mut self) -> &mut [DVec2] {
        self.external.particles_used = true;
        &mut self.external.force
    }

    /// External torque on each particle (N·m, counter-clockwise), every step until changed.
    pub fn external_torques_mut(&mut self) -> &mut [f64] {
        self.external.particles_used = true;
        &mut self.external.torque
    }

    /// External force on each wall segment (N): enters the total boundary stress.
    pub fn wall_external_forces_mut(&mut self) -> &mut [DVec2] {
        self.external.walls_used = true;
        &mut self.external.wall_force
    }

    /// External torque on each wall segment about its midpoint (N·m): with the force, the
    /// first moment of a normal line load (e.g. from `arc_pressure_load` on the segment).
    pub fn wall_external_torques_mut(&mut self) -> &mut [f64] {
        self.external.walls_used = true;
        &mut self.external.wall_torque
    }

    /// Zero every external load.
    pub fn clear_external_loads(&mut self) {
        self.external.force.fill(DVec2::ZERO);
        self.external.torque.fill(0.0);
        self.external.wall_force.fill(DVec2::ZERO);
        self.external.wall_torque.fill(0.0);
        self.external.particles_used = false;
        self.external.walls_used = false;
    }

    /// Net force on each particle at the last step (contacts, dashpots, external), N.
    pub fn net_forces(&self) -> &[DVec2] {
        &self.net_force
    }

    /// Net torque on each particle at the last step (N·m).
    pub fn net_torques(&self) -> &[f64] {
        &self.net_torque
    }

    /// Force on each wall segment at the last step (N).
    pub fn wall_forces(&self) -> &[DVec2] {
        &self.wall_force
    }

    /// Total boundary stress of the last step, `(1/(A t)) Σ f ⊗ r` over contact and
    /// external forces on the walls (eq 2.12), compression positive. This is what the
    /// servo reads: `σ' + ū δ` in a coupled run.
    pub fn boundary_stress(&self) -> Tensor2 {
        self.total_stress
    }

    /// Effective stress from the contacts, eq 3.50, `σ'_ij = (1/(A t)) Σ_c f_i l_j`,
    /// compression positive (zero for open walls).
    pub fn contact_stress(&self) -> Tensor2 {
        let area = self.boundary.walls().enclosed_area().unwrap_or(0.0);
        if area <= 0.0 {
            return Tensor2::ZERO;
        }
        self.contacts
            .contact_moment(self.particles.centres())
            .scaled(1.0 / (area * self.params.thickness))
    }

    /// Unbalanced-force ratio and kinetic energies of the current state.
    pub fn equilibrium(&self) -> EquilibriumMeasures {
        let counts = self.contacts.contact_counts();
        let mut sum = 0.0;
        let mut loaded = 0usize;
        for (p, &(pp, pw)) in counts.iter().enumerate() {
            if pp + pw > 0 {
                sum += self.net_force[p].length();
                loaded += 1;
            }
        }
        let mean_contact = self.contacts.mean_force();
        let unbalanced_force_ratio = if loaded == 0 || mean_contact == 0.0 {
            0.0
        } else {
            sum / loaded as f64 / mean_contact
        };
        let kinetic_energy = self.kinetic_energy();
        let elastic = self.contacts.elastic_energy(&self.params.contact);
        EquilibriumMeasures {
            unbalanced_force_ratio,
            kinetic_energy,
            kinetic_energy_ratio: if elastic > 0.0 {
                kinetic_energy / elastic
            } else if kinetic_energy == 0.0 {
                0.0
            } else {
                f64::INFINITY
            },
        }
    }

    /// Kinetic energy `Σ ½ m v² + ½ I ω²` at the half-step velocities (J).
    pub fn kinetic_energy(&self) -> f64 {
        let p = &self.particles;
        (0..p.len())
            .map(|i| {
                0.5 * p.masses()[i] * p.velocities()[i].length_squared()
                    + 0.5 * p.inertias()[i] * p.angular_velocities()[i].powi(2)
            })
            .sum()
    }

    /// Coordination numbers and floaters (SPEC §1).
    pub fn coordination(&self) -> Coordination {
        let counts = self.contacts.contact_counts();
        let particle_ends: u32 = counts.iter().map(|c| c.0).sum();
        let wall_contacts: u32 = counts.iter().map(|c| c.1).sum();
        let floaters = counts.iter().filter(|c| c.0 + c.1 == 0).count();
        let n = self.particles.len();
        let m = (particle_ends / 2) as usize;
        let ratio = |count: usize| {
            if count == 0 {
                0.0
            } else {
                2.0 * m as f64 / count as f64
            }
        };
        Coordination {
            particle_contacts: m,
            wall_contacts: wall_contacts as usize,
            floaters,
            gamma: ratio(n),
            gamma_without_floaters: ratio(n - floaters),
        }
    }

    /// Indices of floaters: particles without any contact.
    pub fn floaters(&self) -> Vec<usize> {
        self.contacts
            .contact_counts()
            .iter()
            .enumerate()
            .filter(|(_, c)| c.0 + c.1 == 0)
            .map(|(i, _)| i)
            .collect()
    }

    /// Void ratio e = (A − A_s)/A_s with A the enclosed area and A_s = Σ π a b (overlaps
    /// not subtracted); `None` for open walls or no particles.
    pub fn void_ratio(&self) -> Option<f64> {
        let area = self.boundary.walls().enclosed_area()?;
        let solid = self.particles.total_area();
        (solid > 0.0).then(|| (area - solid) / solid)
    }

    /// Remove the listed particles (indices into the current set). The remaining particles
    /// are renumbered in order; returns the map old index → new index. Their contacts
    /// disappear; event lists are cleared, since every index after a removed one changed.
    ///
    /// # Errors
    /// [`DemError::IndexOutOfRange`] naming `remove`.
    pub fn remove_particles(&mut self, remove: &[usize]) -> Result<Vec<Option<u32>>, DemError> {
        let n = self.particles.len();
        let mut keep = vec![true; n];
        for &i in remove {
            if i >= n {
                return Err(DemError::IndexOutOfRange {
                    field: "remove",
                    index: i,
                    len: n,
                });
            }
            keep[i] = false;
        }
        let map = self.particles.retain(&keep);
        let new_n = self.particles.len();
        self.contacts.remap(&map, new_n);
        retain_flagged(&mut self.external.force, &keep);
        retain_flagged(&mut self.net_force, &keep);
        retain_flagged(&mut self.external.torque, &keep);
        retain_flagged(&mut self.extra_stiffness, &keep);
        retain_flagged(&mut self.net_torque, &keep);
        self.rebuild_pending = true;
        self.update_time_step();
        Ok(map)
    }

    /// Bonded mode: make the contacts active now (those of the last step's force stage)
    /// permanent linear springs, and form no new ones. Returns the number of bonds.
    ///
    /// Every bond, particle–particle and particle–wall alike: the normal spring `k_n δ`
    /// acts in compression and in tension (δ < 0 is a gap, not a separation); the
    /// tangential spring `F_s ← F_s − k_s v_s Δt` keeps turning with the contact frame but
    /// has no Coulomb cap, so nothing slides; a bond whose friction `min(μ_A, μ_B)` is
    /// exactly 0 (a particle on a smooth wall) carries no shear. No bond breaks and no
    /// contact forms: the broad phase stops and the force stage evaluates the bonds only,
    /// so [`ContactSet::len`] stays constant and the event lists stay empty. The skeleton
    /// is then linear elastic for displacements small against the grain size; a
    /// particle that was not touching a wall when bonded does not see it afterwards.
    /// Forces are continuous: a bond starts from the contact's current spring forces.
    /// [`Simulation::release_bonds`] returns to the usual law.
    pub fn bond_contacts(&mut self) -> usize {
        self.contacts.bond()
    }

    /// Leave bonded mode: bonds become ordinary contacts again (those in tension vanish
    /// at the next step, the Coulomb cap applies) and the broad phase resumes.
    pub fn release_bonds(&mut self) {
        self.contacts.release_bonds();
        self.rebuild_pending = true;
    }

    /// `true` in bonded mode ([`Simulation::bond_contacts`]).
    pub fn is_bonded(&self) -> bool {
        self.contacts.is_bonded()
    }

    /// Forget all contact history (tangential springs, warm starts); contacts re-form on
    /// the next step from the overlaps. Used after instantaneous size changes. Ends
    /// bonded mode.
    pub fn reset_contacts(&mut self) {
        self.contacts.clear_history();
        self.rebuild_pending = true;
    }

    /// Advance one time step through the six stages.
    ///
    /// # Errors
    /// [`DemError::Diverged`] when a particle state became non-finite;
    /// [`DemError::InvalidBoundary`] when the boundary cannot move.
    pub fn step(&mut self) -> Result<(), DemError> {
        self.run(1)
    }

    /// Run `steps` steps.
    ///
    /// # Errors
    /// As [`Simulation::step`].
    pub fn run(&mut self, steps: u64) -> Result<(), DemError> {
        // Inside a pool worker, the parallel loops of a small system run inline instead of
        // paying a cross-thread hand-off per loop and step.
        rayon::scope(|_| {
            for _ in 0..steps {
                self.step_stages()?;
                self.advance_clock();
            }
            Ok(())
        })
    }

    /// Run up to `steps` steps, calling each observer at the end of every step; stops
    /// early when one returns [`ObserverAction::Stop`]. Returns the steps taken.
    ///
    /// # Errors
    /// As [`Simulation::step`], or the first error an observer returns.
    pub fn run_with(
        &mut self,
        steps: u64,
        observers: &mut [&mut dyn Observer<B>],
    ) -> Result<u64, DemError> {
        rayon::scope(|_| self.run_observed(steps, observers))
    }

    fn run_observed(
        &mut self,
        steps: u64,
        observers: &mut [&mut dyn Observer<B>],
    ) -> Result<u64, DemError> {
        for taken in 1..=steps {
            self.step_stages()?;
            self.advance_clock();
            let start = Instant::now();
            let mut stop = false;
            for observer in observers.iter_mut() {
                if observer.end_of_step(self)? == ObserverAction::Stop {
                    stop = true;
                }
            }
            self.timers.add(Stage::Observers, start);
            if stop {
                return Ok(taken);
            }
        }
        Ok(steps)
    }

    fn advance_clock(&mut self) {
        self.time += self.time_step;
        self.steps += 1;
    }

    /// Advance one time step like [`Simulation::step`], calling `between` once the step's
    /// contacts and contact forces are known (after [`Stage::Sums`]) and before the external
    /// loads are added and the particles integrated.
    ///
    /// This is the coupling point for a driver whose loads depend on this step's contacts
    /// and positions (pore pressures): inside `between`, [`Simulation::contacts`] (with
    /// [`ContactSet::appeared`] and [`ContactSet::vanished`]), [`Simulation::particles`]
    /// and [`Simulation::boundary`] describe the state `x_N` the forces were computed at,
    /// and whatever `between` writes through [`Simulation::external_forces_mut`] and its
    /// siblings acts in this very step. `between` must not move particles or walls.
    /// Its time is counted in [`Stage::ExternalLoads`].
    ///
    /// # Errors
    /// As [`Simulation::step`] (converted into `E`), or the error `between` returns; after
    /// an error from `between` the step is abandoned before integration (positions are
    /// those at which the forces were computed, the clock is not advanced).
    pub fn step_with<E: From<DemError>>(
        &mut self,
        between: impl FnOnce(&mut Self) -> Result<(), E>,
    ) -> Result<(), E> {
        // `between` sees complete contact sums, so the particles' sums run as a pass of
        // their own here.
        self.step_around(ParticleSums::InSumsStage, between)
    }

    /// Advance one time step like [`Simulation::step_with`], for a `between` that reads the
    /// step's contacts, positions and boundary but not the particles' net forces: the
    /// particles' sums then complete inside the integrator's pass, as in
    /// [`Simulation::step`], which saves the separate sums pass and one fork–join per step.
    /// Inside `between`, [`Simulation::net_forces`] and [`Simulation::net_torques`] hold
    /// only each particle's first-body contact sums; after the step they are complete.
    /// Everything `between` writes through [`Simulation::external_forces_mut`] and its
    /// siblings acts in this very step, summed in the same order as by
    /// [`Simulation::step_with`], so the two give the same bits.
    ///
    /// # Errors
    /// As [`Simulation::step_with`].
    pub fn step_with_contacts<E: From<DemError>>(
        &mut self,
        between: impl FnOnce(&mut Self) -> Result<(), E>,
    ) -> Result<(), E> {
        self.step_around(ParticleSums::InIntegrator, between)
    }

    /// One step with `between` run after the force stages (and, with
    /// [`ParticleSums::InSumsStage`], the sums) and before the external loads and the
    /// integration.
    fn step_around<E: From<DemError>>(
        &mut self,
        particle_sums: ParticleSums,
        between: impl FnOnce(&mut Self) -> Result<(), E>,
    ) -> Result<(), E> {
        let (origin, moment) = self.force_stages(particle_sums);
        let start = Instant::now();
        between(self)?;
        self.timers.add(Stage::ExternalLoads, start);
        self.finish_stages(origin, moment, particle_sums)?;
        self.advance_clock();
        Ok(())
    }

    fn step_stages(&mut self) -> Result<(), DemError> {
        let (origin, moment) = self.force_stages(ParticleSums::InIntegrator);
        self.finish_stages(origin, moment, ParticleSums::InIntegrator)
    }

    /// Stages 1–2: broad phase, forces, and with [`ParticleSums::InSumsStage`] the sums.
    /// Returns the wall-load origin and the first moment of the wall contact forces about
    /// it (zero when the sums are left to the integrator's region).
    fn force_stages(&mut self, particle_sums: ParticleSums) -> (DVec2, Tensor2) {
        self.contacts.begin_step();
        let start = Instant::now();
        self.stage_broad_phase();
        self.timers.add(Stage::BroadPhase, start);

        let start = Instant::now();
        self.stage_forces();
        self.timers.add(Stage::Forces, start);

        let origin = self.boundary.walls().centroid();
        if particle_sums == ParticleSums::InIntegrator {
            return (origin, Tensor2::ZERO);
        }
        let start = Instant::now();
        let moment = self.stage_sums(origin);
        self.timers.add(Stage::Sums, start);
        (origin, moment)
    }

    /// Stages 3–5: external loads, integration, boundary. With
    /// [`ParticleSums::InIntegrator`] the walls' part of stages 2b–5 (sums, external loads,
    /// boundary) runs beside the integrator's parallel pass, which does the particles'
    /// part; the stage timers then count the walls' work in their stages and the rest of
    /// that region as [`Stage::Integrate`].
    fn finish_stages(
        &mut self,
        origin: DVec2,
        mut moment: Tensor2,
        particle_sums: ParticleSums,
    ) -> Result<(), DemError> {
        if particle_sums == ParticleSums::InIntegrator {
            let start = Instant::now();
            let (finite, walls) = self.stage_integrate(Some(origin));
            let walls = walls.expect("the walls ran beside the integrator");
            let region = start.elapsed();
            self.timers.add_duration(Stage::Sums, walls.sums);
            self.timers
                .add_duration(Stage::ExternalLoads, walls.external_loads);
            self.timers.add_duration(Stage::Boundary, walls.boundary);
            self.timers.add_duration(
                Stage::Integrate,
                region.saturating_sub(walls.sums + walls.external_loads + walls.boundary),
            );
            if !finite {
                return Err(self.diverged());
            }
            return walls.result;
        }
        let start = Instant::now();
        moment += self.stage_external_loads(origin);
        self.timers.add(Stage::ExternalLoads, start);

        let start = Instant::now();
        let (finite, _) = self.stage_integrate(None);
        self.timers.add(Stage::Integrate, start);
        if !finite {
            return Err(self.diverged());
        }

        let start = Instant::now();
        let result = self.stage_boundary(moment);
        self.timers.add(Stage::Boundary, start);
        result
    }

    fn diverged(&self) -> DemError {
        DemError::Diverged {
            step: self.steps,
            quantity: "particle position or velocity",
            time_step: self.time_step,
        }
    }

    /// Stage 1. Bonded mode keeps its slots: no candidates to find.
    ///
    /// Walls longer than [`LONG_WALL_FACTOR`] times the largest grain (the sides of an
    /// oedometer box) would make the grid's cells as large as the box and every rebuild
    /// test all pairs; they are kept out of the grid, and each is paired with the
    /// particles within `a_i + skin` of the segment itself. The invariant is the grid's:
    /// a pair left out was at least a skin apart, so a rebuild is due when a particle or
    /// one of the wall's end points (every point of a segment moves by at most the larger
    /// of its ends' displacements) has moved by half the skin.
    fn stage_broad_phase(&mut self) {
        if self.contacts.is_bonded() {
            return;
        }
        let n = self.particles.len();
        let walls = self.boundary.walls();
        let limit = 0.5 * self.params.verlet_skin;
        let stale = self.rebuild_pending
            || self.particle_moved_far
            || self.reference_centres.len() != n + walls.segment_count()
            || {
                let refs = &self.reference_centres;
                let ref_radii = &self.reference_radii;
                let moved = |c: DVec2, r: f64, c0: DVec2, r0: f64| {
                    c.distance(c0) + (r - r0).max(0.0) > limit
                };
                // The integrator flags particle displacements; sizes or poses set from
                // outside the step need the full check.
                (self.particles_touched && {
                    let centres = self.particles.centres();
                    let radii = self.particles.semi_major();
                    (0..n)
                        .into_par_iter()
                        .with_min_len(1024)
                        .any(|i| moved(centres[i], radii[i], refs[i], ref_radii[i]))
                }) || walls
                    .shapes()
                    .iter()
                    .enumerate()
                    .any(|(k, s)| moved(s.centre(), s.a(), refs[n + k], ref_radii[n + k]))
                    || self.long_walls.iter().zip(&self.reference_wall_ends).any(
                        |(&k, &(p0, p1))| {
                            let (q0, q1) = walls.segment_end_points(k);
                            q0.distance(p0) > limit || q1.distance(p1) > limit
                        },
                    )
            };
        self.particles_touched = false;
        self.particle_moved_far = false;
        if !stale {
            return;
        }
        let largest_grain = self
            .particles
            .semi_major()
            .iter()
            .copied()
            .fold(0.0_f64, f64::max);
        self.long_walls.clear();
        self.reference_wall_ends.clear();
        // Grid bodies: the particles, then the short walls in order.
        let mut short_walls = Vec::new();
        for (k, s) in walls.shapes().iter().enumerate() {
            if s.a() > LONG_WALL_FACTOR * largest_grain {
                self.long_walls.push(k);
                self.reference_wall_ends.push(walls.segment_end_points(k));
            } else {
                short_walls.push(k as u32);
            }
        }
        // The search's input goes into the reference arrays, which hold the last
        // rebuild's positions until now and this one's after it: no second copy. Room
        // for every body up front: pushing the walls after the particles would otherwise
        // double the capacity.
        let bodies = n + walls.segment_count();
        self.reference_centres.clear();
        self.reference_centres.reserve_exact(bodies);
        self.reference_centres
            .extend_from_slice(self.particles.centres());
        self.reference_radii.clear();
        self.reference_radii.reserve_exact(bodies);
        self.reference_radii
            .extend_from_slice(self.particles.semi_major());
        for &k in &short_walls {
            let s = walls.shape(k as usize);
            self.reference_centres.push(s.centre());
            self.reference_radii.push(s.a());
        }
        let n32 = n as u32;
        // Into the buffer of the list before the last one, so a rebuild allocates nothing
        // once the count settles; the broad phase keeps no copy of the list or of the
        // references (this simulation has its own, `reference_centres`).
        let mut pairs = self.contacts.take_candidate_buffer();
        self.broad_phase
            .rebuild_into(&self.reference_centres, &self.reference_radii, &mut pairs);
        // Wall–wall pairs go; the grid's wall numbers become the walls' own. Short walls
        // keep their order, so the list stays sorted.
        pairs.retain(|&[i, _]| i < n32);
        for pair in &mut pairs {
            if pair[1] >= n32 {
                pair[1] = n32 + short_walls[(pair[1] - n32) as usize];
            }
        }
        if !self.long_walls.is_empty() {
            let skin = self.params.verlet_skin;
            let centres = self.particles.centres();
            let radii = self.particles.semi_major();
            for &k in &self.long_walls {
                let (p0, p1) = walls.segment_end_points(k);
                let along = p1 - p0;
                let length_squared = along.length_squared();
                for i in 0..n {
                    let s = ((centres[i] - p0).dot(along) / length_squared).clamp(0.0, 1.0);
                    let reach = radii[i] + skin;
                    if centres[i].distance_squared(p0 + s * along) < reach * reach {
                        pairs.push([i as u32, n32 + k as u32]);
                    }
                }
            }
            pairs.sort_unstable();
        }
        self.contacts.set_candidates(pairs);
        // References for the staleness check: every body, long walls included (their
        // end points are checked as well).
        self.reference_centres.truncate(n);
        self.reference_radii.truncate(n);
        for s in walls.shapes() {
            self.reference_centres.push(s.centre());
            self.reference_radii.push(s.a());
        }
        self.rebuild_pending = false;
    }

    /// Stage 2.
    fn stage_forces(&mut self) {
        if self.forms.len() != self.particles.len() {
            self.refresh_forms();
        }
        let ctx = ForceContext {
            particles: self.particles.kinematics(),
            forms: &self.forms,
            walls: self.boundary.walls(),
            contact: self.params.contact,
            time_step: self.time_step,
        };
        self.contacts
            .compute_forces(&ctx, &mut self.net_force, &mut self.net_torque);
    }

    fn refresh_forms(&mut self) {
        let p = &self.particles;
        self.axes.clear();
        self.axes
            .extend(p.angles().iter().map(|&angle| DVec2::from_angle(angle)));
        self.forms.clear();
        self.forms.extend(
            (0..p.len()).map(|i| {
                SupportForm::from_axis(self.axes[i], p.semi_major()[i], p.semi_minor()[i])
            }),
        );
    }

    /// Stage 2b as a stage of its own ([`ParticleSums::InSumsStage`]): the particles'
    /// second-body sums and the wall sums. Returns `Σ f ⊗ (x_c − origin)` over wall
    /// contacts.
    fn stage_sums(&mut self, origin: DVec2) -> Tensor2 {
        self.contacts
            .add_second_body_loads(&mut self.net_force, &mut self.net_torque);
        self.contacts
            .gather_wall_loads(&mut self.wall_force, origin)
    }

    /// Stage 3 as a stage of its own ([`ParticleSums::InSumsStage`]): particle and wall
    /// loads. Returns the first moment of the external wall loads about `origin`.
    fn stage_external_loads(&mut self, origin: DVec2) -> Tensor2 {
        let ext = &self.external;
        if ext.particles_used {
            self.net_force
                .par_iter_mut()
                .zip(self.net_torque.par_iter_mut())
                .zip(ext.force.par_iter().zip(ext.torque.par_iter()))
                .with_min_len(2048)
                .for_each(|((f, t), (ef, et))| {
                    *f += *ef;
                    *t += *et;
                });
        }
        external_wall_loads(ext, self.boundary.walls(), &mut self.wall_force, origin)
    }

    /// Stage 4. Returns `false` if any new state is non-finite; flags a particle that
    /// moved more than half the skin from its broad-phase reference.
    ///
    /// With [`ParticleSums::InIntegrator`] each particle first completes its own net force
    /// and torque — first-body sum (from the force stage), then its second-body slots in
    /// slot order, then the external load: the order of the separate stages, so the same
    /// bits — in the same parallel pass that updates it, which saves a pass over the
    /// particles and a fork–join per step.
    ///
    /// `walls_beside: Some(origin)` is the usual step ([`ParticleSums::InIntegrator`]): the
    /// particles' sums are completed here, and the walls' part of the step ([`WallWork`])
    /// runs as a second task of the same region (rayon's `join`), on the other thread if
    /// it is free — the walls' sums and the boundary's motion need the contact loads but
    /// not the particles' update, and the particles need the walls only through the
    /// affine velocity, read here before the walls move. Returns whether the particles'
    /// new state is finite, and the walls' outcome.
    fn stage_integrate(&mut self, walls_beside: Option<DVec2>) -> (bool, Option<WallOutcome>) {
        if self.forms.len() != self.particles.len() {
            self.refresh_forms();
        }
        let limit = 0.5 * self.params.verlet_skin;
        let limit_squared = limit * limit;
        let references = &self.reference_centres;
        let dt = self.time_step;
        let alpha = self.params.global_damping;
        let rotational = alpha * self.params.rotational_damping_factor;
        let (keep, scale) = ((1.0 - 0.5 * alpha * dt), 1.0 / (1.0 + 0.5 * alpha * dt));
        let (keep_w, scale_w) = (
            (1.0 - 0.5 * rotational * dt),
            1.0 / (1.0 + 0.5 * rotational * dt),
        );
        // Damping relative to the boundary's affine field adds `αΔt·v_a(x_N)` to the
        // numerator of eq 3.31: m(v⁺ − v⁻)/Δt = F − αm((v⁺ + v⁻)/2 − v_a).
        let affine = match self.params.global_damping_frame {
            DampingFrame::Rest => None,
            DampingFrame::Affine => self.boundary.affine_velocity(),
        };
        let affine_pull = alpha * dt;
        let forms = &mut self.forms;
        let axes = &mut self.axes;
        let resync = self.steps.is_multiple_of(AXIS_RESYNC_STEPS);
        let (centre, angle, velocity, omega, mass, inertia, a, b) =
            self.particles.integrator_view();
        let gather = walls_beside.is_some().then_some(&self.contacts);
        let external = (self.external.particles_used && gather.is_some())
            .then_some((&self.external.force[..], &self.external.torque[..]));
        let have_references = references.len() >= centre.len();
        // Contiguous pieces as in the force stage (each thread starts on the same particles).
        let piece_len = centre.len().div_ceil(pieces_for(centre.len())).max(1);
        let (net_force, net_torque) = (&mut self.net_force, &mut self.net_torque);
        let walls = walls_beside.map(|origin| WallWork {
            contacts: &self.contacts,
            external: &self.external,
            boundary: &mut self.boundary,
            wall_force: &mut self.wall_force,
            total_stress: &mut self.total_stress,
            origin,
            thickness: self.params.thickness,
            time_step: dt,
        });
        let mut particles = move || {
            centre
                .par_iter_mut()
                .zip(angle.par_iter_mut())
                .zip(velocity.par_iter_mut())
                .zip(omega.par_iter_mut())
                .zip(forms.par_iter_mut().zip(axes.par_iter_mut()))
                .zip(net_force.par_iter_mut().zip(net_torque.par_iter_mut()))
                .enumerate()
                .with_min_len(piece_len)
                .with_max_len(piece_len)
                .map(
                    |(i, (((((x, theta), v), w), (form, axis)), (force, torque)))| {
                        if let Some(contacts) = gather {
                            let (mut f, mut t) =
                                contacts.with_second_body_loads(i, *force, *torque);
                            if let Some((external_force, external_torque)) = external {
                                f += external_force[i];
                                t += external_torque[i];
                            }
                            (*force, *torque) = (f, t);
                        }
                        let (force, torque) = (*force, *torque);
                        // Eqs 3.31–3.32 as corrected in SPEC §3.
                        let impulse = force * (dt * (1.0 / mass[i]));
                        *v = match &affine {
                            Some(field) => {
                                (*v * keep + impulse + field.at(*x) * affine_pull) * scale
                            }
                            None => (*v * keep + impulse) * scale,
                        };
                        *w = (*w * keep_w + torque * (dt * (1.0 / inertia[i]))) * scale_w;
                        *x += *v * dt;
                        *theta += *w * dt;
                        if a[i] != b[i] {
                            // Rotate the tracked axis by ωΔt (Taylor series, no sin/cos) and
                            // rebuild the ellipse's support form from it.
                            let turn = *w * dt;
                            if resync || turn.abs() > AXIS_TAYLOR_LIMIT {
                                *axis = DVec2::from_angle(*theta);
                            } else {
                                let t2 = turn * turn;
                                let c = 1.0 - t2 * (0.5 - t2 / 24.0);
                                let s = turn * (1.0 - t2 * (1.0 / 6.0 - t2 / 120.0));
                                *axis =
                                    DVec2::new(axis.x * c - axis.y * s, axis.x * s + axis.y * c);
                            }
                            *form = SupportForm::from_axis(*axis, a[i], b[i]);
                        }
                        let far =
                            have_references && x.distance_squared(references[i]) > limit_squared;
                        (x.is_finite() && theta.is_finite(), far)
                    },
                )
                // Not `all`/`any`: they may stop early and leave particles unmoved.
                .reduce(|| (true, false), |a, b| (a.0 && b.0, a.1 || b.1))
        };
        // The particles' pass first: the calling thread starts on it (on the same pieces
        // as in the force stage) and a free thread takes the walls, then particle pieces.
        let ((finite, moved_far), walls) = match walls {
            Some(work) => {
                let (particles, walls) = rayon::join(particles, || work.run());
                (particles, Some(walls))
            }
            None => (particles(), None),
        };
        self.particle_moved_far = moved_far || !have_references;
        (finite, walls)
    }

    /// Stage 5.
    fn stage_boundary(&mut self, moment: Tensor2) -> Result<(), DemError> {
        advance_boundary(
            &mut self.boundary,
            &mut self.total_stress,
            moment,
            &self.wall_force,
            self.params.thickness,
            self.time_step,
        )
    }
}

/// Add the caller's wall loads to `wall_force`; returns their first moment about `origin`.
fn external_wall_loads(
    ext: &ExternalLoads,
    walls: &WallSet,
    wall_force: &mut [DVec2],
    origin: DVec2,
) -> Tensor2 {
    let mut moment = Tensor2::ZERO;
    if !ext.walls_used {
        return moment;
    }
    debug_assert_eq!(wall_force.len(), walls.segment_count());
    for (k, total) in wall_force.iter_mut().enumerate() {
        let (force, torque) = (ext.wall_force[k], ext.wall_torque[k]);
        if force == DVec2::ZERO && torque == 0.0 {
            continue;
        }
        *total += force;
        let shape = walls.shape(k);
        let along = walls.direction(k);
        let inward = along.perp();
        // A line load q(s)·ν normal to the segment (ν = e⊥, s from the midpoint m)
        // has resultant `force` and moment `torque` = ∫ s q ds about m, so
        // ∫ t ⊗ (x − o) ds = force ⊗ (m − o) + torque · (ν ⊗ e).
        moment += Tensor2::outer(force, shape.centre() - origin)
            + Tensor2::outer(inward, along).scaled(torque);
    }
    moment
}

/// The total boundary stress from the first moment of the wall loads (eq 2.12), and the
/// boundary's move over the step.
fn advance_boundary<B: Boundary>(
    boundary: &mut B,
    total_stress: &mut Tensor2,
    moment: Tensor2,
    wall_force: &[DVec2],
    thickness: f64,
    time_step: f64,
) -> Result<(), DemError> {
    let area = boundary.walls().enclosed_area().unwrap_or(0.0);
    *total_stress = if area > 0.0 {
        moment.scaled(1.0 / (area * thickness))
    } else {
        Tensor2::ZERO
    };
    let reading = BoundaryReading {
        total_stress: *total_stress,
        segment_forces: wall_force,
        area,
        thickness,
    };
    boundary.advance(&reading, time_step)
}

/// The walls' part of a step after the force stage — sums of the contact loads, the
/// caller's wall loads, the boundary's move — over the fields it touches only, so that it
/// can run beside the integrator's pass over the particles.
struct WallWork<'a, B> {
    contacts: &'a ContactSet,
    external: &'a ExternalLoads,
    boundary: &'a mut B,
    wall_force: &'a mut [DVec2],
    total_stress: &'a mut Tensor2,
    origin: DVec2,
    thickness: f64,
    time_step: f64,
}

/// What [`WallWork::run`] did: the boundary's result and the time of each part.
struct WallOutcome {
    result: Result<(), DemError>,
    sums: Duration,
    external_loads: Duration,
    boundary: Duration,
}

impl<B: Boundary> WallWork<'_, B> {
    /// The same operations, in the same order, as stages 2b, 3 and 5 for the walls.
    fn run(self) -> WallOutcome {
        let start = Instant::now();
        let mut moment = self
            .contacts
            .gather_wall_loads(self.wall_force, self.origin);
        let sums = start.elapsed();
        let start = Instant::now();
        moment += external_wall_loads(
            self.external,
            self.boundary.walls(),
            self.wall_force,
            self.origin,
        );
        let external_loads = start.elapsed();
        let start = Instant::now();
        let result = advance_boundary(
            self.boundary,
            self.total_stress,
            moment,
            self.wall_force,
            self.thickness,
            self.time_step,
        );
        WallOutcome {
            result,
            sums,
            external_loads,
            boundary: start.elapsed(),
        }
    }
}

/// Where a step completes the particles' net forces and torques from the per-slot loads
/// (the first-body sums come with the force stage either way).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
enum ParticleSums {
    /// A pass of their own in [`Stage::Sums`], external loads added in
    /// [`Stage::ExternalLoads`]: the net forces are complete before the integrator runs
    /// ([`Simulation::step_with`], whose callback may read them).
    InSumsStage,
    /// Inside the integrator's pass, particle by particle, external loads included (the
    /// usual step; timed as [`Stage::Integrate`]).
    InIntegrator,
}

/// Keep `values[i]` where `keep[i]`, in order.
fn retain_flagged<T>(values: &mut Vec<T>, keep: &[bool]) {
    let mut k = 0;
    values.retain(|_| {
        k += 1;
        keep[k - 1]
    });
}
