//! The particle–fluid coupling of one step (thesis 3.5 fig 3.9, SPEC §5, §7, §9).
//!
//! Owns the pore network and the pore fluid of a running DEM simulation and the schedule
//! that ties them to it. Called inside [`Simulation::step_with_contacts`] (or
//! [`Simulation::step_with`]), i.e. after the step's contact forces are known and before
//! the particles are integrated, it does, in order (it reads contacts, positions and the
//! boundary, never the particles' net forces, so the cheaper `step_with_contacts` serves):
//!
//! 1. **pores** — the DEM contacts that appeared and vanished this step (overlap > 0 is
//!    a contact in both crates) go to [`PoreNetwork::update`] with the particle poses and
//!    ring vertices `x_N`;
//! 2. **fluid transfer** — on a topology change the fluid contents `w` move to the new
//!    pores through the pore groups ([`PoreNetwork::transfer_fluid`], Σw conserved to
//!    rounding) and the fluid takes the new network ([`Fluid::replace_network_tracked`]:
//!    symbolic factorisation kept when the pattern is unchanged, the elimination order
//!    carried over through the pore groups when it changed); otherwise only the pore volumes
//!    and conduit lengths change ([`Fluid::update_geometry`]), so squeezing a pore raises
//!    its pressure at once. Beside the transfer, on a second pool thread when there is
//!    one, the pressure-independent part of the loads is planned ([`LoadPlan`]: each
//!    body's arcs in the order of its rotation, so the gaps inside its contacts lie
//!    between consecutive arcs; the boundary's covered stretches). The plan keeps no copy
//!    of the arcs: it reads them from the network again when it sums ([`NetworkArcs`]).
//!    Both read the pore network only, so the results are bitwise those of running them
//!    in sequence;
//! 3. **stiffness** — on a topology change (and every [`STIFFNESS_REFRESH_STEPS`]) the
//!    fluid stiffness `k_f = Σ B_f ℓ² t / A` per particle becomes the DEM's extra
//!    stiffness and Δt is recomputed (SPEC §9), so the coupled run is stable by
//!    construction; this comes before the flow so that fluid and DEM advance by the same Δt.
//!    On a topology change `k_f` is computed in stage 2's second branch, in the load
//!    plan's pass over the arcs, from the pore areas and drained labels the fluid is
//!    taking (the same bits as computing it from the fluid afterwards);
//! 4. **flow** — every `flow_interval` steps one implicit step of the accumulated time
//!    (sub-cycling amortises the factorisation; between flow steps each pore is locally
//!    undrained, which is exact for w);
//! 5. **loads** — the plan summed with the new pressures: pressure forces and torques on
//!    every particle (closed outlines: the lens arcs inside contacts carry the mean of the
//!    two pores' pressures, so a uniform pressure gives no net force) and every ring
//!    segment, written into the DEM's external inputs. The stretches of the boundary
//!    under grains (wall contacts, covered corners) carry the mean pressure of the pores
//!    either side too, so the fluid loads the whole boundary and the ring reads the
//!    *total* stress `p′ + u`; its servo controls it.
//!
//! Bonded samples ([`Simulation::bond_contacts`]): a bond is a permanent spring that
//! carries tension, so a bonded pair may stand a few nanometres apart while the DEM still
//! lists it. The pore network needs outlines that cross, so it holds the bonds with
//! overlap > 0; a bond that goes into tension leaves it (its two pores merge, their fluid
//! combined exactly) and rejoins it when compressed again. The DEM's appeared/vanished
//! lists stay empty in bonded mode, so the coupling derives these changes itself from the
//! sign of each bond's overlap. The simulation must be bonded (or not) for the whole life
//! of the coupling.
//!
//! Invariants: after every call, `Σ w (undrained pores) + outflow` equals its initial
//! value to rounding ([`PoreFluidCoupling::fluid_balance_error`]); the fluid network is
//! the pore network of the DEM state the forces were computed at; the loads written are
//! those of the pressures after this step's flow.

use std::collections::HashSet;
use std::time::{Duration, Instant};

use glam::DVec2;
use poredem_dem::{Body as DemBody, Boundary, ContactPair, Simulation};
use poredem_fluid::{
    ArcLoad, BoundarySegment, Conduit, ExposedArc, Fluid, FluidParams, FluidStiffness,
    FluidStiffnessSum, LoadPlan, Network, NetworkParts, OutlineArcs, SolverOptions,
};
use poredem_geometry::Ellipse;
use poredem_pores::{Body, Churn, DrainedBoundary, PoreNetwork};
use serde::{Deserialize, Serialize};

use crate::DriverError;

/// Steps between refreshes of the fluid stiffness while the topology does not change
/// (pore areas drift slowly, so k_f ∝ 1/A does too).
pub const STIFFNESS_REFRESH_STEPS: u64 = 200;

/// Shortest conduit length used, as a fraction of the mean particle radius: two pore
/// centroids can come arbitrarily close in a degenerate pore pair, and a zero length
/// would make an infinite conductance.
pub const MIN_CONDUIT_LENGTH_FRACTION: f64 = 1e-3;

/// Bonded mode: a bond leaves the pore network when its overlap falls below this fraction
/// of the mean particle radius and rejoins it above twice that. Outlines that barely
/// overlap may not cross in floating point (the two crates compute the overlap and the
/// crossing points differently), and the hysteresis keeps a bond hovering at the limit
/// from changing the topology every step.
pub const BOND_OVERLAP_FRACTION: f64 = 1e-6;

/// Wall-clock time of each coupling stage since the last reset.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct CouplingTimers {
    /// Pore topology and areas ([`PoreNetwork::update`]), `pore_areas` included.
    pub pores: Duration,
    /// The part of `pores` spent on the crossing points and face areas
    /// ([`poredem_pores::UpdateTimes::geometry`]); the rest is the pore topology.
    pub pore_areas: Duration,
    /// Fluid transfer and network replacement or geometry update.
    pub transfer: Duration,
    /// Implicit flow solves.
    pub flow: Duration,
    /// Exposed arcs and the load plan, the fluid stiffness, and the pressure forces and
    /// torques. The arcs and the plan run beside the transfer: on a pool of two or more
    /// threads the two overlap, so the stages can add up to more than the wall-clock time.
    pub loads: Duration,
}

impl CouplingTimers {
    /// Sum of all stages (more than the wall-clock time when transfer and load plan
    /// overlapped).
    pub fn total(&self) -> Duration {
        self.pores + self.transfer + self.flow + self.loads
    }
}

/// Counters of what the coupling did since it was created.
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct CouplingCounts {
    /// Steps coupled.
    pub steps: u64,
    /// Steps on which the pore topology changed.
    pub topology_changes: u64,
    /// Topology changes that also changed the solver's sparsity pattern.
    pub pattern_rebuilds: u64,
    /// Implicit flow solves.
    pub flow_solves: u64,
    /// Pore-group counts accumulated over all steps.
    pub churn: Churn,
}

/// Where the fluid may leave the sample.
#[derive(Clone, Debug, PartialEq)]
pub enum DrainageCondition {
    /// Closed: truly undrained.
    Undrained,
    /// u = 0 in the pores whose walk visits one of these ring segments.
    Segments(Vec<u32>),
}

/// The pore network and pore fluid of a running simulation, and the coupling schedule.
/// Works with any closed boundary polygon (the ring, an oedometer, fixed walls): its
/// segments are the pore network's ring, counter-clockwise. See the module docs.
#[derive(Serialize, Deserialize)]
pub struct PoreFluidCoupling {
    network: PoreNetwork,
    fluid: Fluid,
    drainage: Vec<DrainedBoundary>,
    flow_interval: u32,
    steps_since_flow: u32,
    pending_flow_time: f64,
    min_conduit_length: f64,
    initial_fluid: f64,
    stiffness: FluidStiffness,
    steps_since_stiffness: u64,
    counts: CouplingCounts,
    /// Wall-clock timings: not part of the state, restarted on deserialisation.
    #[serde(skip)]
    timers: CouplingTimers,
    /// Bonded mode: the bonds now in the pore network (those with overlap > 0); `None`
    /// for an unbonded simulation.
    bonds_in_network: Option<HashSet<ContactPair>>,
    // Scratch, reused every step.
    ring: Vec<DVec2>,
    appeared: Vec<[Body; 2]>,
    vanished: Vec<[Body; 2]>,
    /// The boundary polygon's segments in chain order (scratch, refilled every step).
    boundary_chain: Vec<BoundarySegment>,
    /// The ring segments' reference points (scratch, refilled every step).
    #[serde(skip)]
    segment_centres: Vec<DVec2>,
    /// The exposed arcs of every body and the pressure-independent part of their loads,
    /// rebuilt every step from the pore network.
    #[serde(skip)]
    load_plan: LoadPlan,
    /// The pressure loads of every body (scratch, refilled every step).
    #[serde(skip)]
    loads: Vec<ArcLoad>,
    new_content: Vec<f64>,
    lengths: Vec<f64>,
    /// For each new pore, an old pore it descends from (scratch of a topology change).
    #[serde(skip)]
    predecessors: Vec<u32>,
    #[serde(skip)]
    previous_pore: Vec<usize>,
    /// The conduits' pore pairs, in conduit order (scratch of a topology change).
    #[serde(skip)]
    conduit_pairs: Vec<[u32; 2]>,
}

fn pores_body(body: DemBody) -> Body {
    match body {
        DemBody::Particle(i) => Body::particle(i),
        DemBody::Wall(k) => Body::segment(k),
    }
}

fn pores_pair(pair: &ContactPair) -> [Body; 2] {
    [pores_body(pair.a), pores_body(pair.b)]
}

fn particle_shapes<B: Boundary>(simulation: &Simulation<B>, shapes: &mut Vec<Ellipse>) {
    let particles = simulation.particles();
    shapes.clear();
    shapes.reserve_exact(particles.len());
    shapes.extend((0..particles.len()).map(|i| particles.shape(i)));
}

impl PoreFluidCoupling {
    /// The pore network of the simulation's current state (from its complete contact
    /// list). Call it inside [`Simulation::step_with`], where contacts and positions belong
    /// to one state: between steps the particles have already moved on from the positions
    /// the contacts were found at, and a contact that just opened no longer overlaps
    /// ([`DriverError::Pores`] with `NoOverlap`). Bonded samples, whose contacts do not
    /// change, may also call it between steps. The pores are filled with fluid at zero
    /// excess pressure; `flow_interval` DEM steps make one implicit flow step (1 = every
    /// step).
    /// Sets the DEM's extra stiffness and time step from the fluid stiffness.
    ///
    /// # Errors
    /// [`DriverError::Pores`] if the contact graph cannot be traced (e.g. a triple
    /// overlap), [`DriverError::Fluid`] for invalid fluid parameters,
    /// [`DriverError::InvalidConfig`] for `flow_interval = 0`.
    pub fn new<B: Boundary>(
        simulation: &mut Simulation<B>,
        params: FluidParams,
        options: SolverOptions,
        drainage: DrainageCondition,
        flow_interval: u32,
    ) -> Result<Self, DriverError> {
        if flow_interval == 0 {
            return Err(DriverError::InvalidConfig {
                file: "coupling".into(),
                problems: vec![
                    "flow_interval = 0: allowed 1 to 1e6 DEM steps per flow step".into(),
                ],
            });
        }
        let mut shapes = Vec::new();
        particle_shapes(simulation, &mut shapes);
        let mean_radius =
            shapes.iter().map(|e| (e.a() * e.b()).sqrt()).sum::<f64>() / shapes.len().max(1) as f64;
        let bond_overlap = if simulation.is_bonded() {
            2.0 * BOND_OVERLAP_FRACTION * mean_radius
        } else {
            0.0
        };
        // Only crossing outlines make pores: in bonded mode a bond in tension is left out.
        let contacts: Vec<[Body; 2]> = simulation
            .contacts()
            .iter()
            .filter(|c| c.overlap > bond_overlap)
            .map(|c| pores_pair(&c.pair))
            .collect();
        let bonds_in_network = simulation.is_bonded().then(|| {
            simulation
                .contacts()
                .iter()
                .filter(|c| c.overlap > bond_overlap)
                .map(|c| c.pair)
                .collect()
        });
        let mut ring = Vec::new();
        ring_points(simulation.boundary().walls(), &mut ring)?;
        let network = PoreNetwork::build(&shapes, &ring, &contacts)?;
        let drainage = match drainage {
            DrainageCondition::Undrained => Vec::new(),
            DrainageCondition::Segments(s) => vec![DrainedBoundary::Segments(s)],
        };
        let min_conduit_length = MIN_CONDUIT_LENGTH_FRACTION * mean_radius;
        let mut lengths = Vec::new();
        let fluid_network = fluid_network(&network, &drainage, min_conduit_length, &mut lengths)?;
        let fluid = Fluid::new(fluid_network, params, options)?;
        let initial_fluid = fluid.total_fluid();
        let mut coupling = Self {
            network,
            fluid,
            drainage,
            flow_interval,
            steps_since_flow: 0,
            pending_flow_time: 0.0,
            min_conduit_length,
            initial_fluid,
            stiffness: FluidStiffness {
                per_body: Vec::new(),
                smallest_pore: None,
            },
            steps_since_stiffness: 0,
            counts: CouplingCounts::default(),
            timers: CouplingTimers::default(),
            bonds_in_network,
            ring,
            appeared: Vec::new(),
            vanished: Vec::new(),
            boundary_chain: Vec::new(),
            segment_centres: Vec::new(),
            load_plan: LoadPlan::default(),
            loads: Vec::new(),
            new_content: Vec::new(),
            lengths,
            predecessors: Vec::new(),
            previous_pore: Vec::new(),
            conduit_pairs: Vec::new(),
        };
        coupling.gather_boundary(simulation);
        plan_loads(
            &coupling.network,
            &coupling.segment_centres,
            &coupling.boundary_chain,
            &mut coupling.load_plan,
            None,
        )?;
        coupling.refresh_stiffness(simulation)?;
        Ok(coupling)
    }

    /// Couple one step: call it inside [`Simulation::step_with_contacts`] or
    /// [`Simulation::step_with`] (see the module docs).
    ///
    /// # Errors
    /// [`DriverError::Pores`] when the network cannot follow the contacts (the message
    /// names the bodies), [`DriverError::Fluid`] when the flow step fails, and
    /// [`DriverError::Dem`] for an invalid extra stiffness; [`DriverError::InvalidConfig`]
    /// when the simulation was bonded or released since the coupling was created.
    pub fn couple<B: Boundary>(
        &mut self,
        simulation: &mut Simulation<B>,
    ) -> Result<(), DriverError> {
        let start = Instant::now();
        let contacts = simulation.contacts();
        self.appeared.clear();
        self.appeared
            .extend(contacts.appeared().iter().map(pores_pair));
        self.vanished.clear();
        self.vanished
            .extend(contacts.vanished().iter().map(pores_pair));
        if simulation.is_bonded() != self.bonds_in_network.is_some() {
            return Err(DriverError::InvalidConfig {
                file: "coupling".into(),
                problems: vec![format!(
                    "bonded = {}: the coupling was created with bonded = {}; bond or release \
                     the contacts before creating it",
                    simulation.is_bonded(),
                    self.bonds_in_network.is_some()
                )],
            });
        }
        if let Some(in_network) = &mut self.bonds_in_network {
            let leave =
                self.min_conduit_length / MIN_CONDUIT_LENGTH_FRACTION * BOND_OVERLAP_FRACTION;
            for c in contacts.iter() {
                if c.overlap > 2.0 * leave {
                    if in_network.insert(c.pair) {
                        self.appeared.push(pores_pair(&c.pair));
                    }
                } else if c.overlap < leave && in_network.remove(&c.pair) {
                    self.vanished.push(pores_pair(&c.pair));
                }
            }
        }
        ring_points(simulation.boundary().walls(), &mut self.ring)?;
        let ring = &self.ring;
        let churn = self.network.update_filling(
            |shapes| particle_shapes(simulation, shapes),
            ring,
            &self.appeared,
            &self.vanished,
        )?;
        self.counts.churn.accumulate(&churn);
        self.timers.pores += start.elapsed();
        self.timers.pore_areas += self.network.last_update_times().geometry;

        let topology_changed = !self.appeared.is_empty()
            || !self.vanished.is_empty()
            || !self.network.transition().is_identity();
        // The fluid takes the new network while the exposed arcs are gathered, the load
        // plan is built and, on a topology change, the fluid stiffness is computed from
        // the areas and drained labels the fluid is being given: the branches read the
        // pore network only and write disjoint state, so on a pool of two or more threads
        // they run side by side, with the same bits as in sequence (each branch is
        // sequential and reads the same inputs).
        self.gather_boundary(simulation);
        let stiffness_constants = topology_changed.then(|| {
            let params = self.fluid.params();
            (params.bulk_modulus, params.thickness)
        });
        let Self {
            network,
            fluid,
            drainage,
            min_conduit_length,
            lengths,
            conduit_pairs,
            new_content,
            predecessors,
            previous_pore,
            counts,
            timers,
            boundary_chain,
            segment_centres,
            load_plan,
            ..
        } = self;
        let (transfer, plan) = rayon::join(
            || {
                let start = Instant::now();
                let result = transfer_to_fluid(
                    network,
                    fluid,
                    topology_changed,
                    drainage,
                    *min_conduit_length,
                    lengths,
                    conduit_pairs,
                    new_content,
                    predecessors,
                    previous_pore,
                    counts,
                );
                (result, start.elapsed())
            },
            || {
                let start = Instant::now();
                let result = plan_loads(
                    network,
                    segment_centres,
                    boundary_chain,
                    load_plan,
                    stiffness_constants
                        .map(|(bulk_modulus, thickness)| (&drainage[..], bulk_modulus, thickness)),
                );
                (result, start.elapsed())
            },
        );
        timers.transfer += transfer.1;
        timers.loads += plan.1;
        transfer.0?;
        let new_stiffness = plan.0?;

        // The stiffness (and with it Δt) is refreshed before the flow step, so the flow
        // advances by the Δt this DEM step integrates with and the two clocks agree.
        let start = Instant::now();
        self.steps_since_stiffness += 1;
        if let Some(stiffness) = new_stiffness {
            self.install_stiffness(simulation, stiffness)?;
        } else if self.steps_since_stiffness >= STIFFNESS_REFRESH_STEPS {
            self.refresh_stiffness(simulation)?;
        }
        self.timers.loads += start.elapsed();

        let start = Instant::now();
        self.pending_flow_time += simulation.time_step();
        self.steps_since_flow += 1;
        if self.steps_since_flow >= self.flow_interval {
            self.fluid.step(self.pending_flow_time)?;
            self.counts.flow_solves += 1;
            self.pending_flow_time = 0.0;
            self.steps_since_flow = 0;
        }
        self.timers.flow += start.elapsed();

        let start = Instant::now();
        self.apply_loads(simulation)?;
        self.counts.steps += 1;
        self.timers.loads += start.elapsed();
        Ok(())
    }

    /// Refills the boundary chain and the ring segments' reference points from the
    /// simulation's current state.
    fn gather_boundary<B: Boundary>(&mut self, simulation: &Simulation<B>) {
        let n = self.network.particles().len();
        let walls = simulation.boundary().walls();
        self.segment_centres.clear();
        self.segment_centres
            .extend((0..walls.segment_count()).map(|k| walls.shape(k).centre()));
        self.boundary_chain.clear();
        self.boundary_chain
            .extend((0..walls.segment_count()).map(|k| {
                let (start, end) = walls.segment_end_points(k);
                BoundarySegment {
                    body: n + k,
                    start,
                    end,
                }
            }));
    }

    fn apply_loads<B: Boundary>(
        &mut self,
        simulation: &mut Simulation<B>,
    ) -> Result<(), DriverError> {
        let n = self.network.particles().len();
        self.fluid.planned_loads_with_arcs_into(
            &self.load_plan,
            &NetworkArcs::new(&self.network),
            &mut self.loads,
        )?;
        let (particles, walls) = self.loads.split_at(n);
        for (f, l) in simulation.external_forces_mut().iter_mut().zip(particles) {
            *f = l.force;
        }
        for (t, l) in simulation.external_torques_mut().iter_mut().zip(particles) {
            *t = l.torque;
        }
        for (f, l) in simulation.wall_external_forces_mut().iter_mut().zip(walls) {
            *f = l.force;
        }
        for (t, l) in simulation.wall_external_torques_mut().iter_mut().zip(walls) {
            *t = l.torque;
        }
        Ok(())
    }

    fn refresh_stiffness<B: Boundary>(
        &mut self,
        simulation: &mut Simulation<B>,
    ) -> Result<(), DriverError> {
        let stiffness = self
            .fluid
            .planned_fluid_stiffness(&self.load_plan, &NetworkArcs::new(&self.network))?;
        self.install_stiffness(simulation, stiffness)
    }

    /// Makes `stiffness` the DEM's extra stiffness and recomputes Δt.
    fn install_stiffness<B: Boundary>(
        &mut self,
        simulation: &mut Simulation<B>,
        stiffness: FluidStiffness,
    ) -> Result<(), DriverError> {
        self.stiffness = stiffness;
        let n = self.network.particles().len();
        simulation
            .extra_stiffness_mut()
            .copy_from_slice(&self.stiffness.per_body[..n]);
        simulation.check_extra_stiffness()?;
        simulation.update_time_step();
        self.steps_since_stiffness = 0;
        Ok(())
    }

    /// The load plan of the last coupled step: its exposed arcs (particles first, then
    /// the ring segments, in the fluid crate's body numbering), the reference points and
    /// the gaps inside the contacts that [`PoreFluidCoupling::couple`] loads.
    pub fn load_plan(&self) -> &LoadPlan {
        &self.load_plan
    }

    /// The pore network of the last coupled step.
    pub fn network(&self) -> &PoreNetwork {
        &self.network
    }

    /// The pore fluid.
    pub fn fluid(&self) -> &Fluid {
        &self.fluid
    }

    /// Replace the conduit law of the fluid (e.g. wider pipes); the fluid contents, and
    /// with them the pressures and the fluid balance, are untouched.
    ///
    /// # Errors
    /// [`DriverError::Fluid`] for an invalid law (the fluid is then unchanged).
    pub fn set_conduit_law(&mut self, law: poredem_fluid::ConduitLaw) -> Result<(), DriverError> {
        Ok(self.fluid.set_conduit_law(law)?)
    }

    /// Area-weighted mean excess pore pressure ū (thesis eq 3.52), Pa.
    pub fn mean_pressure(&self) -> f64 {
        self.fluid.mean_pressure()
    }

    /// `|Σw + outflow − initial| / initial`: the fluid mass balance, rounding-level.
    pub fn fluid_balance_error(&self) -> f64 {
        let now = self.fluid.total_fluid() + self.fluid.boundary_outflow();
        (now - self.initial_fluid).abs() / self.initial_fluid.max(f64::MIN_POSITIVE)
    }

    /// The last fluid stiffness (per body, smallest pore).
    pub fn stiffness(&self) -> &FluidStiffness {
        &self.stiffness
    }

    /// What the coupling did so far.
    pub fn counts(&self) -> &CouplingCounts {
        &self.counts
    }

    /// Time spent per coupling stage.
    pub fn timers(&self) -> &CouplingTimers {
        &self.timers
    }

    /// Zero the stage timers.
    pub fn reset_timers(&mut self) {
        self.timers = CouplingTimers::default();
    }
}

/// The pore network's ring: the start point of each wall segment in segment order, so
/// the network's segment k is the DEM's wall k. A boundary may repeat a point as two
/// vertices (the oedometer's platen ends coincide with the side walls' top ends, so the
/// platen slides along them); the segments skip such pairs, and so does this ring.
///
/// # Errors
/// [`DriverError::InvalidConfig`] unless the segments form a closed chain (each ends
/// where the next starts).
fn ring_points(walls: &poredem_dem::WallSet, ring: &mut Vec<DVec2>) -> Result<(), DriverError> {
    let vertices = walls.vertices();
    let segments = walls.segments();
    ring.clear();
    ring.extend(segments.iter().map(|s| vertices[s[0] as usize]));
    let n = segments.len();
    for (k, s) in segments.iter().enumerate() {
        let end = vertices[s[1] as usize];
        let next = vertices[segments[(k + 1) % n][0] as usize];
        let scale = end.length().max(next.length()).max(f64::MIN_POSITIVE);
        if !walls.is_closed() || end.distance(next) > 1e-12 * scale {
            return Err(DriverError::InvalidConfig {
                file: "coupling".into(),
                problems: vec![format!(
                    "boundary segment {k} ends at {end} but segment {} starts at {next}: \
                     the pore fluid needs a closed chain of wall segments",
                    (k + 1) % n
                )],
            });
        }
    }
    Ok(())
}

/// Rebuilds `plan` from the exposed arcs of `network` with the fluid crate's body
/// numbering: the particles (closed outlines, about their centres), then the ring
/// segments (open, about `segment_centres`), loaded along `boundary`. Given the drainage,
/// B_f and t, it sums in the same pass their fluid stiffness with the areas and drained labels [`fluid_network`]
/// gives the fluid (so the same bits as [`Fluid::fluid_stiffness`] once the fluid has
/// taken that network), computed without the fluid so that it can run beside the
/// transfer.
fn plan_loads(
    network: &PoreNetwork,
    segment_centres: &[DVec2],
    boundary: &[BoundarySegment],
    plan: &mut LoadPlan,
    stiffness: Option<(&[DrainedBoundary], f64, f64)>,
) -> Result<Option<FluidStiffness>, DriverError> {
    let shapes = network.particles();
    let n = shapes.len();
    // The network lists each body's arcs in the order of its rotation, so the plan finds
    // the gaps inside the contacts without grouping or sorting, and reads the arcs from
    // the network again when it sums instead of keeping a copy.
    let source = NetworkArcs::new(network);
    let reference_points = shapes
        .iter()
        .map(|e| e.centre())
        .chain(segment_centres.iter().copied());
    let closed_outline =
        std::iter::repeat_n(true, n).chain(std::iter::repeat_n(false, segment_centres.len()));
    let areas = network.pore_areas();
    let Some((drainage, bulk_modulus, thickness)) = stiffness else {
        plan.rebuild_from_outline_arcs(
            &source,
            reference_points,
            closed_outline,
            boundary,
            areas.len(),
        )?;
        return Ok(None);
    };
    let drained = if drainage.is_empty() {
        vec![false; areas.len()]
    } else {
        network.drained_pores(drainage)
    };
    let mut sum = FluidStiffnessSum::new(
        n + segment_centres.len(),
        areas,
        &drained,
        bulk_modulus,
        thickness,
    )?;
    let mut added = Ok(());
    plan.rebuild_from_outline_arcs_observed(
        &source,
        reference_points,
        closed_outline,
        boundary,
        areas.len(),
        |arc| {
            if added.is_ok() {
                added = sum.add(arc);
            }
        },
    )?;
    added?;
    Ok(Some(sum.finish()))
}

/// A pore network's exposed arcs in outline order, in the fluid crate's body numbering
/// (particles, then the ring segments: the network's node numbering), as the load plan
/// reads them.
pub struct NetworkArcs<'a> {
    network: &'a PoreNetwork,
    n_particles: usize,
}

impl<'a> NetworkArcs<'a> {
    /// The arcs of `network`.
    pub fn new(network: &'a PoreNetwork) -> Self {
        Self {
            network,
            n_particles: network.n_particles(),
        }
    }

    /// Every arc, in order.
    pub fn to_vec(&self) -> Vec<ExposedArc> {
        let mut arcs = Vec::new();
        self.for_each_arc(0..usize::MAX, |a| arcs.push(a));
        arcs
    }
}

impl OutlineArcs for NetworkArcs<'_> {
    fn for_each_arc(&self, bodies: std::ops::Range<usize>, mut visit: impl FnMut(ExposedArc)) {
        self.network
            .for_each_exposed_arc_in_outline_order(bodies, |a| {
                visit(ExposedArc {
                    body: match a.body {
                        Body::Particle(i) => i as usize,
                        Body::Segment(k) => self.n_particles + k as usize,
                    },
                    pore: a.pore as usize,
                    start: a.start,
                    end: a.end,
                })
            });
    }
}

/// Stage 2 of the module docs: on a topology change the fluid contents move to the new
/// pores and the fluid takes the new network; otherwise only its pore volumes and conduit
/// lengths change.
#[allow(clippy::too_many_arguments)]
fn transfer_to_fluid(
    network: &PoreNetwork,
    fluid: &mut Fluid,
    topology_changed: bool,
    drainage: &[DrainedBoundary],
    min_conduit_length: f64,
    lengths: &mut Vec<f64>,
    pairs: &mut Vec<[u32; 2]>,
    new_content: &mut Vec<f64>,
    predecessors: &mut Vec<u32>,
    previous_pore: &mut Vec<usize>,
    counts: &mut CouplingCounts,
) -> Result<(), DriverError> {
    if topology_changed {
        network.transfer_fluid(fluid.fluid_content(), new_content)?;
        // One walk over the network's conduits; the fluid reads these twice (to check,
        // then to copy), and sequential pairs cost less than a second walk.
        lengths.clear();
        lengths.reserve_exact(network.n_contacts());
        pairs.clear();
        pairs.reserve_exact(network.n_contacts());
        for c in network.conduits() {
            lengths.push(c.length.max(min_conduit_length));
            pairs.push(c.pores);
        }
        let drained = if drainage.is_empty() {
            Vec::new()
        } else {
            network.drained_pores(drainage)
        };
        // The pore groups tell which old pore each new one comes from, so the solver can
        // carry its elimination order over instead of reordering from scratch.
        network.transition().predecessors_into(predecessors);
        previous_pore.clear();
        // An eighth of headroom: `extend` would double a capacity that falls short.
        poredem_geometry::capacity::grow_capacity_to(previous_pore, predecessors.len());
        previous_pore.extend(predecessors.iter().map(|&p| {
            if p == u32::MAX {
                usize::MAX
            } else {
                p as usize
            }
        }));
        // The fluid checks the parts and copies them over its network's buffers, so the
        // old and the new network never live at once.
        let (lengths, pairs) = (&*lengths, &*pairs);
        let parts = NetworkParts {
            areas: network.pore_areas(),
            centroids: network.pore_centroids(),
            conduits: || {
                pairs.iter().zip(lengths).map(|(&[a, b], &length)| Conduit {
                    pores: [a as usize, b as usize],
                    length,
                })
            },
            drained: &drained,
        };
        let change =
            fluid.refill_network_tracked(parts, std::mem::take(new_content), previous_pore)?;
        counts.topology_changes += 1;
        if change == poredem_fluid::PatternChange::Rebuilt {
            counts.pattern_rebuilds += 1;
        }
    } else {
        lengths.clear();
        lengths.reserve_exact(network.n_contacts());
        lengths.extend(network.conduits().map(|c| c.length.max(min_conduit_length)));
        fluid.update_geometry(network.pore_areas(), Some(lengths))?;
    }
    Ok(())
}

/// The fluid's view of a pore network: areas, centroids, conduits (lengths floored at
/// `min_length`), drained labels. Leaves the conduit lengths in `lengths`.
fn fluid_network(
    network: &PoreNetwork,
    drainage: &[DrainedBoundary],
    min_length: f64,
    lengths: &mut Vec<f64>,
) -> Result<Network, DriverError> {
    lengths.clear();
    lengths.reserve_exact(network.n_contacts());
    // Every conduit crosses a contact, so the contact count bounds the conduit count. The
    // iterator filters (its lower size bound is 0), so `collect` would grow the vector by
    // doubling and leave up to half of it unused for as long as the fluid keeps the
    // network: 0.4 MB on 10,000 discs.
    let mut conduits: Vec<Conduit> = Vec::with_capacity(network.n_contacts());
    conduits.extend(network.conduits().map(|c| {
        let length = c.length.max(min_length);
        lengths.push(length);
        Conduit {
            pores: [c.pores[0] as usize, c.pores[1] as usize],
            length,
        }
    }));
    let mut fluid_network = Network::new(
        network.pore_areas().to_vec(),
        network.pore_centroids().to_vec(),
        conduits,
    )?;
    if !drainage.is_empty() {
        let drained: Vec<usize> = network
            .drained_pores(drainage)
            .iter()
            .enumerate()
            .filter_map(|(j, &d)| d.then_some(j))
            .collect();
        fluid_network.set_drained(&drained)?;
    }
    Ok(fluid_network)
}
