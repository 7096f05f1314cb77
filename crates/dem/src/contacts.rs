//! The contact set: the only code that creates and removes contacts.
//!
//! It holds one *slot* per broad-phase candidate pair (a particle with a particle or a
//! wall segment), sorted by pair. Each step every slot is evaluated: the narrow phase
//! gives the overlap; a slot whose overlap turns positive becomes an active contact (with
//! zero tangential history), one whose overlap is no longer positive is removed (history
//! cleared). The appearances and disappearances of the step are listed in
//! [`ContactSet::appeared`] and [`ContactSet::vanished`] — the pore network's input.
//!
//! History per contact, keyed by the body pair: the tangential spring force `F_s` as a
//! scalar along the current tangent `t = n⊥`. Storing it in the contact frame *is* the
//! rotation of the tangential spring with that frame: the force vector `F_s t` turns with
//! the normal. Also kept: the last unit normal, the warm start of the ellipse solver
//! (`poredem_geometry::warm_contact`, a trigonometry-free Newton on the normal).
//! When the broad phase rebuilds, history moves to the new slot list by a merge on the
//! sorted pairs, so no active contact loses it.
//!
//! Force law (SPEC §3, per contact, force on B, normal `n` from A to B):
//! `F = (k_n δ + D_n) n + (F_s + D_s) t`, `F_s ← F_s − k_s v_s Δt` capped at
//! `|F_s| ≤ μ k_n δ` keeping its sign (μ the smaller of the two), with the dashpots of
//! [`ContactDamping`]; the tangential dashpot is off while sliding, so a sliding contact
//! carries exactly `μ F_n`. Relative velocity at the contact point
//! `v_rel = (v_B + ω_B × l_B) − (v_A + ω_A × l_A)`; moments `M = l × F` on each body —
//! valid for ellipses, where the normal force has a lever arm.
//!
//! Determinism: forces are computed per slot in parallel into a per-slot array; each
//! particle sums its run of slots as first body while computing them, then adds its slots
//! as second body through a compressed adjacency (CSR), each in increasing slot order —
//! a fixed order, so the result is bitwise the same for any number of threads.
//!
//! Internal body indices: `0..N` are particles, `N..N + S` wall segments; a slot's first
//! body is always a particle. The public API speaks [`Body`].
//!
//! Bonded mode ([`ContactSet::is_bonded`], entered through
//! [`crate::Simulation::bond_contacts`]): the slot list is cut to the contacts active at
//! that moment and frozen, and every slot becomes a permanent linear spring — the normal
//! spring `k_n δ` acts for δ of either sign (tension when the bodies separate), the
//! tangential spring has no Coulomb cap (a contact with friction exactly 0, e.g. against a
//! smooth wall, carries no shear at all, bonded or not), nothing vanishes and nothing
//! appears. The tangential spring still turns with the contact frame. The unbonded kernel
//! is a separate instance of the same generic code (`BONDED = false`), so the usual path
//! has no extra branch per contact.

use glam::DVec2;
use poredem_geometry::capacity::grow_capacity_to;
use poredem_geometry::{Ellipse, SupportForm, contact, segment_contact, warm_contact};
use rayon::prelude::*;
use serde::{Deserialize, Serialize};

use crate::Tensor2;
use crate::boundary::WallSet;
use crate::params::{ContactDamping, ContactParameters};
use crate::particles::ParticleKinematics;

/// A body of the simulation: a particle or a wall segment, by index.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, PartialOrd, Ord, Serialize, Deserialize)]
pub enum Body {
    /// Particle index into the [`crate::ParticleSet`].
    Particle(usize),
    /// Segment index into the boundary's [`WallSet`].
    Wall(usize),
}

/// The two bodies of a contact; `a` is always a particle, and `a < b` in body order
/// (particles before walls).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, PartialOrd, Ord, Serialize, Deserialize)]
pub struct ContactPair {
    /// First body (a particle).
    pub a: Body,
    /// Second body (a particle with a larger index, or a wall).
    pub b: Body,
}

/// One active contact, as read from the [`ContactSet`].
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct ContactView {
    /// The two bodies.
    pub pair: ContactPair,
    /// Unit normal from A to B.
    pub normal: DVec2,
    /// Contact point (midpoint of the two support points), m.
    pub point: DVec2,
    /// Overlap δ > 0 (m); a bond may have δ ≤ 0 (a gap, carried in tension).
    pub overlap: f64,
    /// Spring normal force `k_n δ` (N), ≥ 0 — except for a bond in tension (bonded mode),
    /// where δ and the force are negative.
    pub normal_force: f64,
    /// Tangential spring force `F_s` along `t = n⊥` on B (N).
    pub tangential_force: f64,
    /// Total force on B including dashpots (N); the force on A is its negative.
    pub force: DVec2,
    /// `true` when the contact slid this step (`|F_s| = μ k_n δ`).
    pub sliding: bool,
}

/// Per-slot state read and written every step: the contact's history.
#[derive(Clone, Copy, Debug, Default, serde::Serialize, serde::Deserialize)]
pub(crate) struct SlotState {
    tangential_force: f64,
    /// Unit normal of the last evaluation, zero if none: the warm start of the ellipse
    /// solver, and the normal of an active contact (every kind of pair writes it when it
    /// is in contact, so the geometry need not keep a second copy).
    normal_hint: DVec2,
}

/// Per-slot status, in an array of its own: two flags beside [`SlotState`]'s three
/// numbers would pad it from 24 bytes to 32.
#[derive(Clone, Copy, Debug, Default, serde::Serialize, serde::Deserialize)]
pub(crate) struct SlotFlags {
    active: bool,
    sliding: bool,
}

const _: () = assert!(std::mem::size_of::<SlotState>() == 24);
const _: () = assert!(std::mem::size_of::<SlotFlags>() == 2);

/// Per-slot geometry of an active contact, written each step it is active (reporting,
/// boundary stress); kept apart from [`SlotState`] so the hot loop reads less. Its
/// normal is the state's `normal_hint`.
#[derive(Clone, Copy, Debug, Default, serde::Serialize, serde::Deserialize)]
pub(crate) struct SlotGeometry {
    point: DVec2,
    overlap: f64,
}

/// Per-slot load of an active contact, kept for the second body's gather and for
/// reporting. The first body's torque is summed as the slot is evaluated and not kept.
#[derive(Clone, Copy, Debug, Default, serde::Serialize, serde::Deserialize)]
pub(crate) struct SlotLoad {
    force: DVec2,
    torque_b: f64,
}

/// Everything the force kernel reads.
pub(crate) struct ForceContext<'a> {
    pub particles: ParticleKinematics<'a>,
    /// Support forms of the particles at their current angles.
    pub forms: &'a [SupportForm],
    pub walls: &'a WallSet,
    pub contact: ContactParameters,
    pub time_step: f64,
}

/// Newton tolerance (rad) of the warm ellipse solver. A contact normal turns by much less
/// than this per quasi-static step, so it is one evaluation per contact and step; that
/// last Newton step is applied to second order, which leaves the normal within about
/// (step)² ≤ 1e-8 rad of the exact common normal (see `poredem_geometry::warm_contact`),
/// and each step starts afresh from the last normal, so the error does not accumulate.
const WARM_TOLERANCE: f64 = 1e-4;

/// The set of candidate pairs and active contacts with their history. See the module docs.
#[derive(Clone, Debug, Default, serde::Serialize, serde::Deserialize)]
pub struct ContactSet {
    particle_count: usize,
    wall_count: usize,
    pairs: Vec<[u32; 2]>,
    states: Vec<SlotState>,
    flags: Vec<SlotFlags>,
    geometry: Vec<SlotGeometry>,
    loads: Vec<SlotLoad>,
    normal_stiffness: f64,
    /// Slots whose first body is particle `p`: `first_start[p]..first_start[p + 1]`
    /// (contiguous, since slots are sorted by pair).
    first_start: Vec<u32>,
    /// Slots whose second body is body `b` (particle or wall), in increasing order:
    /// `second_slots[second_start[b]..second_start[b + 1]]`.
    second_start: Vec<u32>,
    second_slots: Vec<u32>,
    /// The pair list before the last rebuild, refilled by the next (scratch).
    #[serde(skip)]
    spare_pairs: Vec<[u32; 2]>,
    appeared: Vec<ContactPair>,
    vanished: Vec<ContactPair>,
    active_count: usize,
    /// Every slot is a permanent bond (see the module docs).
    bonded: bool,
}

impl ContactSet {
    /// An empty set for `particle_count` particles and `wall_count` wall segments.
    pub(crate) fn new(particle_count: usize, wall_count: usize) -> Self {
        let mut set = Self {
            particle_count,
            wall_count,
            ..Self::default()
        };
        set.rebuild_adjacency();
        set
    }

    /// Number of active contacts (particle–particle and particle–wall).
    #[inline]
    pub fn len(&self) -> usize {
        self.active_count
    }

    /// `true` when no contact is active.
    #[inline]
    pub fn is_empty(&self) -> bool {
        self.active_count == 0
    }

    /// `true` in bonded mode: the contacts are permanent linear springs, no contact
    /// appears or vanishes (see [`crate::Simulation::bond_contacts`]).
    #[inline]
    pub fn is_bonded(&self) -> bool {
        self.bonded
    }

    /// Cut the slot list to the active contacts and make each a permanent bond. Returns
    /// the number of bonds.
    pub(crate) fn bond(&mut self) -> usize {
        let keep: Vec<bool> = self.flags.iter().map(|f| f.active).collect();
        retain_by(&mut self.pairs, &keep);
        retain_by(&mut self.states, &keep);
        retain_by(&mut self.flags, &keep);
        retain_by(&mut self.geometry, &keep);
        retain_by(&mut self.loads, &keep);
        for flags in &mut self.flags {
            flags.sliding = false;
        }
        self.active_count = self.pairs.len();
        self.bonded = true;
        self.rebuild_adjacency();
        self.active_count
    }

    /// Leave bonded mode: from the next step contacts follow the usual law again (those
    /// in tension vanish, the Coulomb cap applies, the broad phase resumes).
    pub(crate) fn release_bonds(&mut self) {
        self.bonded = false;
    }

    /// Number of broad-phase candidate pairs evaluated each step.
    #[inline]
    pub fn candidate_count(&self) -> usize {
        self.pairs.len()
    }

    /// Contacts that became active in the last step. Lists run from the start of a step to
    /// the start of the next, so changes made between steps (e.g.
    /// [`crate::Simulation::reset_contacts`]) show until the next step begins.
    #[inline]
    pub fn appeared(&self) -> &[ContactPair] {
        &self.appeared
    }

    /// Contacts that ceased in the last step.
    #[inline]
    pub fn vanished(&self) -> &[ContactPair] {
        &self.vanished
    }

    fn body(&self, index: u32) -> Body {
        let index = index as usize;
        if index < self.particle_count {
            Body::Particle(index)
        } else {
            Body::Wall(index - self.particle_count)
        }
    }

    fn pair_of(&self, slot: usize) -> ContactPair {
        let [i, j] = self.pairs[slot];
        ContactPair {
            a: self.body(i),
            b: self.body(j),
        }
    }

    fn view(&self, slot: usize) -> ContactView {
        let s = &self.states[slot];
        let g = &self.geometry[slot];
        ContactView {
            pair: self.pair_of(slot),
            normal: s.normal_hint,
            point: g.point,
            overlap: g.overlap,
            normal_force: self.normal_stiffness * g.overlap,
            tangential_force: s.tangential_force,
            force: self.loads[slot].force,
            sliding: self.flags[slot].sliding,
        }
    }

    /// Active contacts in slot order (sorted by pair).
    pub fn iter(&self) -> impl Iterator<Item = ContactView> + '_ {
        (0..self.pairs.len())
            .filter(|&s| self.flags[s].active)
            .map(|s| self.view(s))
    }

    /// The active contact between `pair`'s bodies, if any (binary search on the slots).
    pub fn get(&self, pair: ContactPair) -> Option<ContactView> {
        let index = |body: Body| match body {
            Body::Particle(p) => p as u32,
            Body::Wall(w) => (self.particle_count + w) as u32,
        };
        let key = {
            let (i, j) = (index(pair.a), index(pair.b));
            if i < j { [i, j] } else { [j, i] }
        };
        let slot = self.pairs.binary_search(&key).ok()?;
        self.flags[slot].active.then(|| self.view(slot))
    }

    /// Number of active contacts of each particle with other particles and with walls:
    /// `(particle contacts, wall contacts)` per particle.
    pub fn contact_counts(&self) -> Vec<(u32, u32)> {
        let mut counts = vec![(0u32, 0u32); self.particle_count];
        for (slot, &[i, j]) in self.pairs.iter().enumerate() {
            if !self.flags[slot].active {
                continue;
            }
            if (j as usize) < self.particle_count {
                counts[i as usize].0 += 1;
                counts[j as usize].0 += 1;
            } else {
                counts[i as usize].1 += 1;
            }
        }
        counts
    }

    /// Replace the candidate list with `pairs` (internal indices, sorted, no wall–wall
    /// pair), carrying each surviving pair's history over by a merge of the sorted lists.
    pub(crate) fn set_candidates(&mut self, pairs: Vec<[u32; 2]>) {
        debug_assert!(pairs.windows(2).all(|w| w[0] < w[1]));
        // The merge runs in place, in two passes, so a rebuild allocates nothing and
        // never holds the old and the new slot arrays at once (2.5 MB each on 10,000
        // discs). First the slots whose pair is no longer a candidate go, the others
        // moving left in order.
        let mut kept = 0usize;
        let mut next = 0usize;
        for old in 0..self.pairs.len() {
            let pair = self.pairs[old];
            while next < pairs.len() && pairs[next] < pair {
                next += 1;
            }
            if next < pairs.len() && pairs[next] == pair {
                self.pairs[kept] = pair;
                self.states[kept] = self.states[old];
                self.flags[kept] = self.flags[old];
                self.geometry[kept] = self.geometry[old];
                self.loads[kept] = self.loads[old];
                kept += 1;
                next += 1;
            } else {
                // An active contact can only be dropped if its bodies are beyond the reach
                // of the broad phase, which the skin rules out; were it to happen, it is
                // still reported.
                debug_assert!(!self.flags[old].active, "active contact dropped");
                if self.flags[old].active {
                    self.vanished.push(self.pair_of(old));
                }
            }
        }
        // Then, from the back, each kept slot moves right to its new position (the kept
        // pairs are a subsequence of the new ones) and the new pairs get fresh slots.
        let n = pairs.len();
        grow_capacity_to(&mut self.states, n);
        self.states.resize(n, SlotState::default());
        grow_capacity_to(&mut self.flags, n);
        self.flags.resize(n, SlotFlags::default());
        grow_capacity_to(&mut self.geometry, n);
        self.geometry.resize(n, SlotGeometry::default());
        grow_capacity_to(&mut self.loads, n);
        self.loads.resize(n, SlotLoad::default());
        let mut remaining = kept;
        for k in (0..n).rev() {
            if remaining > 0 && self.pairs[remaining - 1] == pairs[k] {
                remaining -= 1;
                self.states[k] = self.states[remaining];
                self.flags[k] = self.flags[remaining];
                self.geometry[k] = self.geometry[remaining];
                self.loads[k] = self.loads[remaining];
            } else {
                self.states[k] = SlotState::default();
                self.flags[k] = SlotFlags::default();
                self.geometry[k] = SlotGeometry::default();
                self.loads[k] = SlotLoad::default();
            }
        }
        debug_assert_eq!(remaining, 0);
        // The old pair list becomes the buffer the next rebuild fills.
        self.spare_pairs = std::mem::replace(&mut self.pairs, pairs);
        self.active_count = self.flags.iter().filter(|f| f.active).count();
        self.rebuild_adjacency();
    }

    /// An empty buffer for the next candidate list (see [`ContactSet::set_candidates`]),
    /// with the capacity of an earlier one, and room for the current list's length and
    /// an eighth more: the next list is about as long, and filling it from empty (after a
    /// checkpoint, which does not keep the spare) or past a short capacity would double
    /// it.
    pub(crate) fn take_candidate_buffer(&mut self) -> Vec<[u32; 2]> {
        let mut buffer = std::mem::take(&mut self.spare_pairs);
        buffer.clear();
        grow_capacity_to(&mut buffer, self.pairs.len());
        buffer
    }

    /// Start a step: forget the previous step's appearances and disappearances.
    pub(crate) fn begin_step(&mut self) {
        self.appeared.clear();
        self.vanished.clear();
    }

    /// Renumber bodies after particles were removed (`particle_map[old] = new`), with
    /// `new_particle_count` particles left. Contacts of removed particles are dropped;
    /// the event lists are cleared (indices changed: consumers rebuild).
    pub(crate) fn remap(&mut self, particle_map: &[Option<u32>], new_particle_count: usize) {
        let old_n = self.particle_count as u32;
        let map = |index: u32| -> Option<u32> {
            if index < old_n {
                particle_map[index as usize]
            } else {
                Some(index - old_n + new_particle_count as u32)
            }
        };
        let mut pairs = Vec::with_capacity(self.pairs.len());
        let mut states = Vec::with_capacity(self.pairs.len());
        let mut flags = Vec::with_capacity(self.pairs.len());
        let mut geometry = Vec::with_capacity(self.pairs.len());
        let mut loads = Vec::with_capacity(self.pairs.len());
        for (slot, &[i, j]) in self.pairs.iter().enumerate() {
            if let (Some(i), Some(j)) = (map(i), map(j)) {
                pairs.push([i, j]);
                states.push(self.states[slot]);
                flags.push(self.flags[slot]);
                geometry.push(self.geometry[slot]);
                loads.push(self.loads[slot]);
            }
        }
        self.particle_count = new_particle_count;
        self.pairs = pairs;
        self.states = states;
        self.flags = flags;
        self.geometry = geometry;
        self.loads = loads;
        self.appeared.clear();
        self.vanished.clear();
        self.active_count = self.flags.iter().filter(|f| f.active).count();
        self.rebuild_adjacency();
    }

    /// Forget every contact (history included), e.g. after particle sizes jumped.
    pub(crate) fn clear_history(&mut self) {
        for (slot, flags) in self.flags.iter_mut().enumerate() {
            if flags.active {
                let [i, j] = self.pairs[slot];
                self.vanished.push(ContactPair {
                    a: Body::Particle(i as usize),
                    b: if (j as usize) < self.particle_count {
                        Body::Particle(j as usize)
                    } else {
                        Body::Wall(j as usize - self.particle_count)
                    },
                });
            }
            *flags = SlotFlags::default();
        }
        self.states.fill(SlotState::default());
        self.loads.fill(SlotLoad::default());
        self.active_count = 0;
        self.bonded = false;
    }

    fn rebuild_adjacency(&mut self) {
        let n = self.particle_count;
        let bodies = n + self.wall_count;
        self.first_start.clear();
        self.first_start.resize(n + 1, 0);
        self.second_start.clear();
        self.second_start.resize(bodies + 1, 0);
        for &[i, j] in &self.pairs {
            self.first_start[i as usize + 1] += 1;
            self.second_start[j as usize + 1] += 1;
        }
        for k in 0..n {
            self.first_start[k + 1] += self.first_start[k];
        }
        for k in 0..bodies {
            self.second_start[k + 1] += self.second_start[k];
        }
        let mut fill = self.second_start.clone();
        self.second_slots.clear();
        self.second_slots.resize(self.pairs.len(), 0);
        for (slot, &[_, j]) in self.pairs.iter().enumerate() {
            self.second_slots[fill[j as usize] as usize] = slot as u32;
            fill[j as usize] += 1;
        }
    }

    /// Stage 2a: evaluate every slot (narrow phase, force law, lifecycle) in parallel, and
    /// record this step's appearances and disappearances. Work is split by particles: each
    /// particle evaluates its run of slots as first body (contiguous, since slots are
    /// sorted by pair) and sums their loads on itself into `force` and `torque`, in slot
    /// order. [`ContactSet::add_second_body_loads`] then adds the other side.
    pub(crate) fn compute_forces(
        &mut self,
        ctx: &ForceContext<'_>,
        force: &mut [DVec2],
        torque: &mut [f64],
    ) {
        let n = self.particle_count;
        debug_assert_eq!(force.len(), n);
        self.normal_stiffness = ctx.contact.normal_stiffness;
        // Disjoint pieces of the slot arrays: contiguous blocks of particles balanced by slot
        // count, [`PIECES_PER_THREAD`] per thread, handed out one by one. Each thread starts
        // on its own contiguous share (rayon's split runs the first half on the calling
        // thread), so it keeps working on the same particles from stage to stage and step
        // to step, in its own cache; a thread that finishes early (or gets the core for
        // longer) takes the pieces the other has not started. The block boundaries do not
        // change any result: each particle's sums run over its own slots only.
        let first_start = &self.first_start;
        let blocks = pieces_for(n);
        let total = first_start[n] as usize;
        let mut bounds = Vec::with_capacity(blocks + 1);
        bounds.push(0usize);
        for b in 1..blocks {
            let target = (total * b / blocks) as u32;
            let at = first_start.partition_point(|&start| start < target).min(n);
            bounds.push(at.max(*bounds.last().unwrap_or(&0)));
        }
        bounds.push(n);
        let mut pieces = Vec::with_capacity(blocks);
        let (mut states, mut flags, mut geometry, mut loads, mut pairs) = (
            &mut self.states[..],
            &mut self.flags[..],
            &mut self.geometry[..],
            &mut self.loads[..],
            &self.pairs[..],
        );
        let (mut force, mut torque) = (force, torque);
        for window in bounds.windows(2) {
            let (p0, p1) = (window[0], window[1]);
            let (f, f_rest) = std::mem::take(&mut force).split_at_mut(p1 - p0);
            let (t, t_rest) = std::mem::take(&mut torque).split_at_mut(p1 - p0);
            (force, torque) = (f_rest, t_rest);
            let (force, torque) = (f, t);
            let count = (first_start[p1] - first_start[p0]) as usize;
            let (s, s_rest) = std::mem::take(&mut states).split_at_mut(count);
            let (b, b_rest) = std::mem::take(&mut flags).split_at_mut(count);
            let (g, g_rest) = std::mem::take(&mut geometry).split_at_mut(count);
            let (l, l_rest) = std::mem::take(&mut loads).split_at_mut(count);
            let (q, q_rest) = pairs.split_at(count);
            (states, flags, geometry, loads, pairs) = (s_rest, b_rest, g_rest, l_rest, q_rest);
            pieces.push(Block {
                first_body: p0,
                force,
                torque,
                states: s,
                flags: b,
                geometry: g,
                loads: l,
                pairs: q,
            });
        }
        let bonded = self.bonded;
        let events: Vec<(Vec<u32>, Vec<u32>)> = pieces
            .into_par_iter()
            .with_max_len(1)
            .map(|block| {
                if bonded {
                    evaluate_block::<true>(block, first_start, n, ctx)
                } else {
                    evaluate_block::<false>(block, first_start, n, ctx)
                }
            })
            .collect();
        let mut active = self.active_count as isize;
        for (appeared, vanished) in &events {
            active += appeared.len() as isize - vanished.len() as isize;
            for &slot in appeared {
                self.appeared.push(self.pair_of(slot as usize));
            }
            for &slot in vanished {
                self.vanished.push(self.pair_of(slot as usize));
            }
        }
        self.active_count = active as usize;
    }

    /// Stage 2b: each particle adds the loads of the slots where it is the second body, in
    /// increasing slot order, to the first-body sums of [`ContactSet::compute_forces`].
    /// No shared writes, so any number of threads gives the same bits. (The usual step
    /// does this inside the integrator's pass instead, through
    /// [`ContactSet::with_second_body_loads`], in the same order.)
    pub(crate) fn add_second_body_loads(&self, force: &mut [DVec2], torque: &mut [f64]) {
        debug_assert_eq!(force.len(), self.particle_count);
        force
            .par_iter_mut()
            .zip(torque.par_iter_mut())
            .enumerate()
            .with_min_len(
                self.particle_count
                    .div_ceil(rayon::current_num_threads())
                    .max(1),
            )
            .for_each(|(body, (f, t))| {
                (*f, *t) = self.with_second_body_loads(body, *f, *t);
            });
    }

    /// `(force, torque)` of particle `body` plus the loads of the slots where it is the
    /// second body, added one by one in increasing slot order (the fixed order that makes
    /// the sums independent of the thread count).
    #[inline]
    pub(crate) fn with_second_body_loads(
        &self,
        body: usize,
        force: DVec2,
        torque: f64,
    ) -> (DVec2, f64) {
        let second = &self.second_slots
            [self.second_start[body] as usize..self.second_start[body + 1] as usize];
        let mut sum_force = force;
        let mut sum_torque = torque;
        for &slot in second {
            let load = &self.loads[slot as usize];
            sum_force += load.force;
            sum_torque += load.torque_b;
        }
        (sum_force, sum_torque)
    }

    /// Stage 2c: force on each wall segment, and `Σ f ⊗ (x_c − origin)` over wall contacts.
    pub(crate) fn gather_wall_loads(&self, wall_force: &mut [DVec2], origin: DVec2) -> Tensor2 {
        let mut moment = Tensor2::ZERO;
        for (k, f) in wall_force.iter_mut().enumerate() {
            let body = self.particle_count + k;
            let slots = &self.second_slots
                [self.second_start[body] as usize..self.second_start[body + 1] as usize];
            let mut sum = DVec2::ZERO;
            for &slot in slots {
                let slot = slot as usize;
                if self.flags[slot].active {
                    let load = self.loads[slot].force;
                    sum += load;
                    moment += Tensor2::outer(load, self.geometry[slot].point - origin);
                }
            }
            *f = sum;
        }
        moment
    }

    /// `Σ_c f_i^c l_j^c` of eq 3.50 (compression positive, not yet divided by the volume):
    /// branch vector `c_B − c_A` for particle pairs, `x_c − c_A` for the particle side of
    /// a wall contact.
    pub(crate) fn contact_moment(&self, centres: &[DVec2]) -> Tensor2 {
        let mut moment = Tensor2::ZERO;
        for (slot, &[i, j]) in self.pairs.iter().enumerate() {
            if !self.flags[slot].active {
                continue;
            }
            let force = self.loads[slot].force;
            let branch = if (j as usize) < self.particle_count {
                centres[j as usize] - centres[i as usize]
            } else {
                self.geometry[slot].point - centres[i as usize]
            };
            moment += Tensor2::outer(force, branch);
        }
        moment
    }

    /// Elastic energy stored in the contact springs, `Σ F_n²/(2k_n) + F_s²/(2k_s)` (J).
    pub(crate) fn elastic_energy(&self, contact: &ContactParameters) -> f64 {
        let (kn, ks) = (contact.normal_stiffness, contact.tangential_stiffness());
        self.states
            .iter()
            .zip(&self.geometry)
            .zip(&self.flags)
            .filter(|(_, f)| f.active)
            .map(|((s, g), _)| {
                let shear = if ks > 0.0 {
                    s.tangential_force * s.tangential_force / (2.0 * ks)
                } else {
                    0.0
                };
                0.5 * kn * g.overlap * g.overlap + shear
            })
            .sum()
    }

    /// Mean magnitude of the contact forces over active contacts (N), 0 if none.
    pub(crate) fn mean_force(&self) -> f64 {
        if self.active_count == 0 {
            return 0.0;
        }
        let sum: f64 = self
            .flags
            .iter()
            .zip(&self.loads)
            .filter(|(f, _)| f.active)
            .map(|(_, l)| l.force.length())
            .sum();
        sum / self.active_count as f64
    }
}

/// Pieces per thread of the parallel passes over the particles (force stage, integrator).
/// Small pieces (about 12 µs of force-stage work each on the 10,000-grain ring system) keep
/// the idle tail of a region short: a rayon worker left without work spins only briefly
/// before it sleeps, and waking it costs more than a piece. Measured on that system, 32
/// per thread cut the sleeps from 2–4 to 0.3–1.4 per step against 8 per thread
/// (docs/dem.md, Performance).
pub(crate) const PIECES_PER_THREAD: usize = 32;

/// Number of pieces for a parallel pass over `n` particles on the current rayon pool: one
/// on a single thread, [`PIECES_PER_THREAD`] per thread otherwise, at most `n`.
pub(crate) fn pieces_for(n: usize) -> usize {
    match rayon::current_num_threads() {
        0 | 1 => 1,
        threads => threads * PIECES_PER_THREAD,
    }
    .clamp(1, n.max(1))
}

/// One piece of the force stage: a contiguous run of particles and their slots.
struct Block<'s> {
    first_body: usize,
    force: &'s mut [DVec2],
    torque: &'s mut [f64],
    states: &'s mut [SlotState],
    flags: &'s mut [SlotFlags],
    geometry: &'s mut [SlotGeometry],
    loads: &'s mut [SlotLoad],
    pairs: &'s [[u32; 2]],
}

/// Evaluate a block's slots and sum each particle's first-body loads in slot order;
/// returns the slots (global indices) that appeared and vanished. `BONDED` selects the
/// bond law at compile time, so the usual kernel carries no test for it.
fn evaluate_block<const BONDED: bool>(
    block: Block<'_>,
    first_start: &[u32],
    n: usize,
    ctx: &ForceContext<'_>,
) -> (Vec<u32>, Vec<u32>) {
    let Block {
        first_body: p0,
        force,
        torque,
        states,
        flags,
        geometry,
        loads,
        pairs,
    } = block;
    let base = first_start[p0] as usize;
    let mut appeared = Vec::new();
    let mut vanished = Vec::new();
    for (offset, (f, t)) in force.iter_mut().zip(torque.iter_mut()).enumerate() {
        let body = p0 + offset;
        let run = (first_start[body] as usize - base)..(first_start[body + 1] as usize - base);
        let mut sum_force = DVec2::ZERO;
        let mut sum_torque = 0.0;
        for k in run {
            let (status, load) = (&mut flags[k], &mut loads[k]);
            let was_active = status.active;
            let torque_a = evaluate_slot::<BONDED>(
                pairs[k],
                n,
                (&mut states[k], &mut *status),
                &mut geometry[k],
                load,
                ctx,
            );
            if status.active != was_active {
                let slot = (base + k) as u32;
                if status.active {
                    appeared.push(slot);
                } else {
                    vanished.push(slot);
                }
            }
            sum_force -= load.force;
            sum_torque += torque_a;
        }
        *f = sum_force;
        *t = sum_torque;
    }
    (appeared, vanished)
}

/// Keep `values[i]` where `keep[i]`, in order.
fn retain_by<T>(values: &mut Vec<T>, keep: &[bool]) {
    let mut k = 0;
    values.retain(|_| {
        k += 1;
        keep[k - 1]
    });
}

/// Geometry and kinematics of one pair at the contact point.
struct PairKinematics {
    normal: DVec2,
    overlap: f64,
    point: DVec2,
    lever_a: DVec2,
    lever_b: DVec2,
    velocity_a: DVec2,
    velocity_b: DVec2,
    friction: f64,
    effective_mass: f64,
    wall: bool,
}

#[inline]
fn particle_shape(p: &ParticleKinematics<'_>, i: usize) -> Ellipse {
    Ellipse::from_parts_unchecked(p.centre[i], p.angle[i], p.a[i], p.b[i])
}

/// Narrow phase of one slot; `None` when the bodies do not overlap (the slot's warm start
/// is still updated when the exact solver ran). With `BONDED` the pair is evaluated at
/// any distance and a gap comes back as a negative overlap.
#[inline]
fn pair_kinematics<const BONDED: bool>(
    pair: [u32; 2],
    particle_count: usize,
    state: &mut SlotState,
    ctx: &ForceContext<'_>,
) -> Option<PairKinematics> {
    let p = &ctx.particles;
    let i = pair[0] as usize;
    let j = pair[1] as usize;
    let ci = p.centre[i];
    if j < particle_count {
        let cj = p.centre[j];
        let d = cj - ci;
        let dist2 = d.length_squared();
        let reach = p.a[i] + p.a[j];
        if !BONDED && dist2 >= reach * reach {
            return None;
        }
        let (normal, overlap, lever_a, lever_b) = if p.a[i] == p.b[i] && p.a[j] == p.b[j] {
            // Disc–disc fast path: closed form, no trigonometry.
            let dist = dist2.sqrt();
            let normal = if dist > 0.0 { d / dist } else { DVec2::X };
            let lever_a = (0.5 * (dist + p.a[i] - p.a[j])) * normal;
            state.normal_hint = normal;
            (normal, reach - dist, lever_a, lever_a - d)
        } else {
            // Ellipses: trigonometry-free Newton from last step's normal, with the
            // safeguarded solver as the fallback (first contact, large rotations).
            let hint = state.normal_hint;
            let warm = if hint == DVec2::ZERO {
                None
            } else {
                warm_contact(ci, &ctx.forms[i], cj, &ctx.forms[j], hint, WARM_TOLERANCE)
            };
            let (normal, overlap, point) = match warm {
                Some(w) => (w.normal, w.overlap, w.point()),
                None => {
                    let angle = (hint != DVec2::ZERO).then(|| hint.y.atan2(hint.x));
                    let c = contact(&particle_shape(p, i), &particle_shape(p, j), angle).ok()?;
                    (c.normal, c.overlap, c.point)
                }
            };
            state.normal_hint = normal;
            if !BONDED && overlap <= 0.0 {
                return None;
            }
            (normal, overlap, point - ci, point - cj)
        };
        if !BONDED && overlap <= 0.0 {
            return None;
        }
        let (mi, mj) = (p.mass[i], p.mass[j]);
        Some(PairKinematics {
            normal,
            overlap,
            point: ci + lever_a,
            lever_a,
            lever_b,
            velocity_a: p.velocity[i] + p.angular_velocity[i] * lever_a.perp(),
            velocity_b: p.velocity[j] + p.angular_velocity[j] * lever_b.perp(),
            friction: p.friction[i].min(p.friction[j]),
            effective_mass: mi * mj / (mi + mj),
            wall: false,
        })
    } else {
        let k = j - particle_count;
        let wall = ctx.walls.shape(k);
        let reach = p.a[i] + wall.a();
        if !BONDED && ci.distance_squared(wall.centre()) >= reach * reach {
            return None;
        }
        // Closed-form faces and trigonometry-free vertex solves; the safeguarded general
        // routine only when a vertex problem leaves the Newton regime.
        let (start, _) = ctx.walls.segment_end_points(k);
        let fast = segment_contact(
            ci,
            &ctx.forms[i],
            p.b[i],
            start,
            ctx.walls.direction(k),
            wall.a(),
        );
        let (normal, overlap, point) = match fast {
            Some(w) => (w.normal, w.overlap, w.point()),
            None => {
                let hint = state.normal_hint;
                let angle = (hint != DVec2::ZERO).then(|| hint.y.atan2(hint.x));
                let c = contact(&particle_shape(p, i), wall, angle).ok()?;
                (c.normal, c.overlap, c.point)
            }
        };
        state.normal_hint = normal;
        if !BONDED && overlap <= 0.0 {
            return None;
        }
        let lever_a = point - ci;
        Some(PairKinematics {
            normal,
            overlap,
            point,
            lever_a,
            lever_b: point - wall.centre(),
            velocity_a: p.velocity[i] + p.angular_velocity[i] * lever_a.perp(),
            velocity_b: ctx.walls.velocity_at(k, point),
            friction: p.friction[i].min(ctx.walls.friction()),
            effective_mass: p.mass[i],
            wall: true,
        })
    }
}

/// Evaluate one slot: narrow phase, lifecycle, force law; returns the torque on the
/// first body (zero out of contact). See the module docs; `BONDED` is the bond law (no
/// cap, no separation).
#[inline]
fn evaluate_slot<const BONDED: bool>(
    pair: [u32; 2],
    particle_count: usize,
    (state, flags): (&mut SlotState, &mut SlotFlags),
    geometry: &mut SlotGeometry,
    load: &mut SlotLoad,
    ctx: &ForceContext<'_>,
) -> f64 {
    let Some(k) = pair_kinematics::<BONDED>(pair, particle_count, state, ctx) else {
        if flags.active {
            *flags = SlotFlags::default();
            state.tangential_force = 0.0;
            geometry.overlap = 0.0;
            *load = SlotLoad::default();
        }
        return 0.0;
    };
    let law = &ctx.contact;
    let (kn, ks) = (law.normal_stiffness, law.tangential_stiffness());
    let tangent = k.normal.perp();
    let relative = k.velocity_b - k.velocity_a;
    let normal_velocity = relative.dot(k.normal);
    let tangential_velocity = relative.dot(tangent);

    let normal_force = kn * k.overlap;
    let previous = if flags.active {
        state.tangential_force
    } else {
        0.0
    };
    let mut tangential_force = previous - ks * tangential_velocity * ctx.time_step;
    let sliding = if BONDED {
        // A bond never slides; a frictionless one (a smooth wall) carries no shear, as
        // it would unbonded. `sliding` doubles as "no tangential dashpot" below.
        if k.friction == 0.0 {
            tangential_force = 0.0;
        }
        k.friction == 0.0
    } else {
        let cap = k.friction * normal_force;
        let sliding = tangential_force.abs() > cap;
        if sliding {
            tangential_force = cap.copysign(tangential_force);
        }
        sliding
    };
    let (normal_dashpot, tangential_dashpot) = match law.damping {
        ContactDamping::StiffnessProportional { beta } => (beta * kn, beta * ks),
        ContactDamping::MassProportional {
            normal_rate,
            tangential_rate,
        } => (
            normal_rate * k.effective_mass,
            tangential_rate * k.effective_mass,
        ),
    };
    let damping_n = -normal_dashpot * normal_velocity;
    let damping_s = if sliding {
        0.0
    } else {
        -tangential_dashpot * tangential_velocity
    };
    let force = (normal_force + damping_n) * k.normal + (tangential_force + damping_s) * tangent;

    state.tangential_force = tangential_force;
    *flags = SlotFlags {
        active: true,
        sliding: !BONDED && sliding,
    };
    *geometry = SlotGeometry {
        point: k.point,
        overlap: k.overlap,
    };
    *load = SlotLoad {
        force,
        torque_b: if k.wall {
            0.0
        } else {
            k.lever_b.perp_dot(force)
        },
    };
    -k.lever_a.perp_dot(force)
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A set over `pairs` whose slot for pair `[i, j]` carries tangential force
    /// `100 i + j`, and is active where `active` says.
    fn marked(pairs: &[[u32; 2]], active: impl Fn([u32; 2]) -> bool) -> ContactSet {
        let mut set = ContactSet::new(20, 0);
        set.set_candidates(pairs.to_vec());
        for (slot, &pair) in pairs.iter().enumerate() {
            set.states[slot].tangential_force = f64::from(100 * pair[0] + pair[1]);
            set.flags[slot].active = active(pair);
            set.geometry[slot].overlap = f64::from(pair[1]);
            set.loads[slot].torque_b = f64::from(pair[0]);
        }
        set
    }

    #[test]
    fn a_rebuild_in_place_keeps_each_kept_pairs_history_and_gives_new_pairs_fresh_slots() {
        let old = [[0, 1], [0, 4], [1, 2], [2, 3], [3, 9], [5, 6], [7, 8]];
        // Drops [0, 4] and [3, 9], keeps the others, inserts pairs before, between and
        // after them: some move left, some right.
        let new = [
            [0, 1],
            [0, 2],
            [0, 3],
            [1, 2],
            [1, 5],
            [2, 3],
            [4, 5],
            [5, 6],
            [7, 8],
            [8, 9],
            [9, 10],
        ];
        // The dropped pairs are not in contact (the skin guarantees it).
        let mut set = marked(&old, |pair| pair != [0, 4] && pair != [3, 9]);
        set.set_candidates(new.to_vec());
        assert_eq!(set.pairs, new);
        assert_eq!(set.states.len(), new.len());
        assert_eq!(set.flags.len(), new.len());
        assert_eq!(set.geometry.len(), new.len());
        assert_eq!(set.loads.len(), new.len());
        for (slot, pair) in new.iter().enumerate() {
            if old.contains(pair) {
                assert_eq!(
                    set.states[slot].tangential_force,
                    f64::from(100 * pair[0] + pair[1]),
                    "{pair:?}"
                );
                assert!(set.flags[slot].active);
                assert_eq!(set.geometry[slot].overlap, f64::from(pair[1]));
                assert_eq!(set.loads[slot].torque_b, f64::from(pair[0]));
            } else {
                assert_eq!(set.states[slot].tangential_force, 0.0, "{pair:?}");
                assert!(!set.flags[slot].active);
                assert_eq!(set.geometry[slot].overlap, 0.0);
                assert_eq!(set.loads[slot].torque_b, 0.0);
            }
        }
        assert_eq!(set.active_count, 5);
        assert!(set.vanished.is_empty());
        // A shorter list: the arrays shrink with it and keep the survivors.
        set.flags.iter_mut().for_each(|f| f.active = false);
        set.set_candidates(vec![[2, 3], [9, 10]]);
        assert_eq!(set.pairs, [[2, 3], [9, 10]]);
        assert_eq!(set.states[0].tangential_force, 203.0);
        assert_eq!(set.states[1].tangential_force, 0.0);
        assert_eq!(set.states.len(), 2);
        // The replaced list is the next rebuild's buffer.
        assert!(set.take_candidate_buffer().capacity() >= new.len());
    }
}
