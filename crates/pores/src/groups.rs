//! Pore groups between two steps by the arc rule (SPEC §4), and the fluid transfer that
//! conserves Σw.
//!
//! **Arc rule.** Every visit of a body on a face's boundary exposes an arc of that body
//! to the face's fluid: for a particle, the part of its outline swept clockwise from the
//! entry to the exit crossing point (the eccentric-anomaly interval, in the particle's
//! own frame, so it rotates with the particle); for a segment, an interval of its inner
//! side (as a fraction of its length); for a floater, its whole outline, owned by the
//! pore holding it; a cluster's outer walk belongs to the pore holding the cluster. In a
//! union-find over old ∪ new pores, an old pore and a new pore are united whenever an
//! exposed arc of a body in the old step overlaps (in positive measure) one of the same
//! body in the new step. Each component is a group: old pores O, new pores P.
//!
//! **Empty groups.** A group with no new pores (its pores closed — a corner pocket whose
//! particle came to cover the ring vertex) or no old pores (one opened) is merged into
//! the neighbouring group with which it shares the most contacts (ties: the group whose
//! smallest new pore index is smallest), repeatedly, so no fluid is lost or created. A
//! group with no neighbour at all (cannot happen in a connected packing) joins the group
//! of the nearest pore of the other step.
//!
//! **Transfer.** Fluid is carried as `w`, the fluid volume at zero excess pressure. For a
//! group, `W = Σ_O w` (compensated sum); every new pore gets the common pressure
//! `u_g = B_f (W − V_P)/V_P`, i.e. `w_j = V_j (1 + u_g/B_f) = V_j W / V_P`; a group with
//! one new pore gives it `W` exactly, and the rounding residual of a larger group is
//! added to its largest pore, so `Σ w` is conserved to rounding.
//!
//! The incremental path (inside [`crate::PoreNetwork::update`]) applies the rule to the
//! faces that changed and unites every surviving face with itself; [`track_groups`]
//! applies it to every face of two independent networks. The tests check they agree.

use std::f64::consts::TAU;

use glam::DVec2;
use poredem_geometry::Ellipse;

use crate::PoreError;
use crate::body::{NONE, NodeSpace};
use crate::measure::clockwise_sweep;
use crate::network::{FaceClass, PoreNetwork};
use crate::sum::CompensatedSum;

/// How a group's pores changed between the two steps.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, serde::Serialize, serde::Deserialize)]
pub enum GroupKind {
    /// One old pore, one new pore, the same boundary walk (holes and floaters inside may
    /// differ).
    Unchanged,
    /// One old pore, one new pore, a different boundary walk (a floater joined the wall,
    /// a dangling particle attached or left, …).
    Reshaped,
    /// One old pore became several (contacts formed across it).
    Split,
    /// Several old pores became one (contacts between them broke).
    Merged,
    /// Several old pores became several new ones (splits and merges at once).
    Regrouped,
}

/// Topology churn of one step.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
pub struct Churn {
    /// Contacts that appeared.
    pub contacts_made: usize,
    /// Contacts that vanished.
    pub contacts_broken: usize,
    /// Pores in the previous step.
    pub pores_before: usize,
    /// Pores in this step.
    pub pores_after: usize,
    /// Groups of kind [`GroupKind::Unchanged`].
    pub unchanged: usize,
    /// Groups of kind [`GroupKind::Reshaped`].
    pub reshaped: usize,
    /// Groups of kind [`GroupKind::Split`].
    pub split: usize,
    /// Groups of kind [`GroupKind::Merged`].
    pub merged: usize,
    /// Groups of kind [`GroupKind::Regrouped`].
    pub regrouped: usize,
    /// Groups with no new pore (pores that closed) merged into a neighbouring group.
    pub closed_merged_away: usize,
    /// Groups with no old pore (pores that opened) merged into a neighbouring group.
    pub opened_merged_away: usize,
}

/// One group of a [`Transition`]: pore indices of the previous step and of this step.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Group<'a> {
    /// Old pore indices (the previous step's numbering), ascending.
    pub old: &'a [u32],
    /// New pore indices (this step's numbering), ascending.
    pub new: &'a [u32],
    /// How the group changed.
    pub kind: GroupKind,
}

/// The map from one step's pores to the next: groups, their kinds, churn counts, and the
/// fluid transfer.
///
/// Every old pore and every new pore is in exactly one group, and (after empty groups
/// are merged) every group has at least one old and one new pore, unless one of the two
/// steps has no pores at all.
#[derive(Clone, Debug, Default)]
pub struct Transition {
    n_old: usize,
    n_new: usize,
    identity: bool,
    old_start: Vec<u32>,
    old_members: Vec<u32>,
    new_start: Vec<u32>,
    new_members: Vec<u32>,
    kinds: Vec<GroupKind>,
    group_of_old: Vec<u32>,
    group_of_new: Vec<u32>,
    churn: Churn,
    iota: Vec<u32>,
}

impl Transition {
    /// Each of `n` pores maps to itself.
    pub(crate) fn identity(n: usize, contacts_made: usize, contacts_broken: usize) -> Self {
        let mut t = Transition::default();
        t.set_identity(n, contacts_made, contacts_broken);
        t
    }

    pub(crate) fn set_identity(&mut self, n: usize, contacts_made: usize, contacts_broken: usize) {
        self.n_old = n;
        self.n_new = n;
        self.identity = true;
        while self.iota.len() < n {
            self.iota.push(self.iota.len() as u32);
        }
        self.churn = Churn {
            contacts_made,
            contacts_broken,
            pores_before: n,
            pores_after: n,
            unchanged: n,
            ..Churn::default()
        };
    }

    /// `true` when every pore maps to the pore of the same index.
    pub fn is_identity(&self) -> bool {
        self.identity
    }

    /// Number of pores in the previous step.
    pub fn n_old_pores(&self) -> usize {
        self.n_old
    }

    /// Number of pores in this step.
    pub fn n_new_pores(&self) -> usize {
        self.n_new
    }

    /// Number of groups.
    pub fn n_groups(&self) -> usize {
        if self.identity {
            self.n_new
        } else {
            self.kinds.len()
        }
    }

    /// Group `g` (`g < n_groups()`).
    pub fn group(&self, g: usize) -> Group<'_> {
        if self.identity {
            let member = &self.iota[g..g + 1];
            return Group {
                old: member,
                new: member,
                kind: GroupKind::Unchanged,
            };
        }
        Group {
            old: &self.old_members[self.old_start[g] as usize..self.old_start[g + 1] as usize],
            new: &self.new_members[self.new_start[g] as usize..self.new_start[g + 1] as usize],
            kind: self.kinds[g],
        }
    }

    /// All groups, in ascending order of their smallest new pore.
    pub fn groups(&self) -> impl Iterator<Item = Group<'_>> + '_ {
        (0..self.n_groups()).map(|g| self.group(g))
    }

    /// The group of new pore `j`.
    pub fn group_of_new_pore(&self, j: usize) -> usize {
        if self.identity {
            j
        } else {
            self.group_of_new[j] as usize
        }
    }

    /// The group of old pore `i`.
    pub fn group_of_old_pore(&self, i: usize) -> usize {
        if self.identity {
            i
        } else {
            self.group_of_old[i] as usize
        }
    }

    /// Churn counts of this step.
    pub fn churn(&self) -> &Churn {
        &self.churn
    }

    /// New fluid contents from old ones: `new_w[j] = V_j · W_g / V_P` for the group `g`
    /// of new pore `j` (see the module docs), where `new_sizes` are the new pores' areas
    /// or volumes (only their ratios within a group matter). `Σ new_w = Σ old_w` to
    /// rounding.
    ///
    /// # Errors
    /// [`PoreError::LengthMismatch`] when `old_w` does not have one value per old pore or
    /// `new_sizes` one per new pore; [`PoreError::InvalidValue`] for NaN, infinite or
    /// negative values.
    pub fn transfer(
        &self,
        old_w: &[f64],
        new_sizes: &[f64],
        new_w: &mut Vec<f64>,
    ) -> Result<(), PoreError> {
        check_values("old fluid contents", old_w, self.n_old)?;
        check_values("new pore sizes", new_sizes, self.n_new)?;
        new_w.clear();
        if self.identity {
            new_w.extend_from_slice(old_w);
            return Ok(());
        }
        new_w.resize(self.n_new, 0.0);
        for g in 0..self.n_groups() {
            let group = self.group(g);
            let mut total = CompensatedSum::default();
            for &i in group.old {
                total.add(old_w[i as usize]);
            }
            let w_group = total.value();
            match group.new {
                [] => {}
                [j] => new_w[*j as usize] = w_group,
                members => {
                    let mut size = CompensatedSum::default();
                    let mut largest = members[0];
                    for &j in members {
                        size.add(new_sizes[j as usize]);
                        if new_sizes[j as usize] > new_sizes[largest as usize] {
                            largest = j;
                        }
                    }
                    let size = size.value();
                    let mut given = CompensatedSum::default();
                    for &j in members {
                        let w = if size > 0.0 {
                            new_sizes[j as usize] * (w_group / size)
                        } else {
                            w_group / members.len() as f64
                        };
                        new_w[j as usize] = w;
                        given.add(w);
                    }
                    let mut residual = CompensatedSum::default();
                    residual.add(w_group);
                    residual.add(-given.value());
                    new_w[largest as usize] += residual.value();
                }
            }
        }
        Ok(())
    }
}

fn check_values(what: &'static str, values: &[f64], expected: usize) -> Result<(), PoreError> {
    if values.len() != expected {
        return Err(PoreError::LengthMismatch {
            what,
            expected,
            found: values.len(),
        });
    }
    for (index, &value) in values.iter().enumerate() {
        if !(value.is_finite() && value >= 0.0) {
            return Err(PoreError::InvalidValue { what, index, value });
        }
    }
    Ok(())
}

/// Union-find with path halving and union by size.
#[derive(Clone, Debug, Default)]
pub(crate) struct UnionFind {
    parent: Vec<u32>,
    size: Vec<u32>,
}

impl UnionFind {
    pub fn reset(&mut self, n: usize) {
        self.parent.clear();
        self.parent.extend(0..n as u32);
        self.size.clear();
        self.size.resize(n, 1);
    }

    #[inline]
    pub fn find(&mut self, mut x: u32) -> u32 {
        while self.parent[x as usize] != x {
            let grand = self.parent[self.parent[x as usize] as usize];
            self.parent[x as usize] = grand;
            x = grand;
        }
        x
    }

    /// Unite the sets of `a` and `b`; `true` if they were different.
    pub fn union(&mut self, a: u32, b: u32) -> bool {
        let (mut ra, mut rb) = (self.find(a), self.find(b));
        if ra == rb {
            return false;
        }
        if self.size[ra as usize] < self.size[rb as usize] {
            std::mem::swap(&mut ra, &mut rb);
        }
        self.parent[rb as usize] = ra;
        self.size[ra as usize] += self.size[rb as usize];
        true
    }
}

/// An exposed arc of a body, owned by a pore: an anomaly interval `[start, start +
/// length]` (mod 2π) for a particle, a fraction-of-length interval for a segment.
#[derive(Clone, Copy, Debug)]
pub(crate) struct Arc {
    pub node: u32,
    pub pore: u32,
    pub start: f64,
    pub length: f64,
}

/// The geometry of one step, enough to turn visits into arcs.
#[derive(Clone, Copy)]
pub(crate) struct StepGeometry<'a> {
    pub space: NodeSpace,
    pub particles: &'a [Ellipse],
    pub ring: &'a [DVec2],
    pub cross: &'a [DVec2],
    pub he_to: &'a [u32],
}

impl StepGeometry<'_> {
    /// Append the exposed arcs of every visit of `walk`, owned by `pore`.
    pub fn walk_arcs(&self, walk: &[u32], pore: u32, out: &mut Vec<Arc>) {
        let n = walk.len();
        let n_ring = self.ring.len();
        for i in 0..n {
            let h_in = walk[(i + n - 1) % n];
            let h_out = walk[i];
            let node = self.he_to[(h_out ^ 1) as usize];
            let (entry, exit) = (self.cross[h_in as usize], self.cross[h_out as usize]);
            if entry == exit {
                continue;
            }
            if self.space.is_segment(node) {
                let k = self.space.segment_of(node) as usize;
                let (p0, p1) = (self.ring[k], self.ring[(k + 1) % n_ring]);
                let along = p1 - p0;
                let scale = 1.0 / along.length_squared();
                let lo = (entry - p0).dot(along) * scale;
                let hi = (exit - p0).dot(along) * scale;
                if hi > lo {
                    out.push(Arc {
                        node,
                        pore,
                        start: lo,
                        length: hi - lo,
                    });
                }
            } else {
                let body = &self.particles[node as usize];
                let length = clockwise_sweep(body, entry, exit);
                if length > 0.0 {
                    out.push(Arc {
                        node,
                        pore,
                        start: body.anomaly_of(exit).rem_euclid(TAU),
                        length,
                    });
                }
            }
        }
    }
}

/// A floater's whole outline.
fn whole_outline(node: u32, pore: u32) -> Arc {
    Arc {
        node,
        pore,
        start: 0.0,
        length: TAU,
    }
}

#[inline]
fn arcs_overlap(segment: bool, a: &Arc, b: &Arc) -> bool {
    if segment {
        a.start < b.start + b.length && b.start < a.start + a.length
    } else {
        let d = (b.start - a.start).rem_euclid(TAU);
        d < a.length || (TAU - d).rem_euclid(TAU) < b.length
    }
}

/// Unite old pore `a.pore` with new pore `b.pore` (offset by `n_old`) for every
/// overlapping pair of arcs of the same body. Sorts both lists by body.
fn unite_overlapping(
    space: NodeSpace,
    old: &mut [Arc],
    new: &mut [Arc],
    n_old: usize,
    uf: &mut UnionFind,
) {
    old.sort_unstable_by_key(|a| a.node);
    new.sort_unstable_by_key(|a| a.node);
    let (mut i, mut j) = (0, 0);
    while i < old.len() && j < new.len() {
        let (ni, nj) = (old[i].node, new[j].node);
        if ni < nj {
            i += 1;
        } else if nj < ni {
            j += 1;
        } else {
            let i_end = i + old[i..].iter().take_while(|a| a.node == ni).count();
            let j_end = j + new[j..].iter().take_while(|a| a.node == ni).count();
            let segment = space.is_segment(ni);
            for a in &old[i..i_end] {
                for b in &new[j..j_end] {
                    if arcs_overlap(segment, a, b) {
                        uf.union(a.pore, n_old as u32 + b.pore);
                    }
                }
            }
            i = i_end;
            j = j_end;
        }
    }
}

/// Scratch for group finishing.
#[derive(Clone, Debug, Default)]
pub(crate) struct GroupScratch {
    root_of: Vec<u32>,
    old_count: Vec<u32>,
    new_count: Vec<u32>,
    canonical: Vec<u32>,
    members_start: Vec<u32>,
    members: Vec<u32>,
    neighbours: Vec<u32>,
    tally: Vec<(u32, u32)>,
    empties: Vec<u32>,
    group_index: Vec<u32>,
}

/// What finishing needs to know about the two steps.
pub(crate) trait StepPair {
    /// Old pores adjacent (across one contact each, with multiplicity) to old pore `i`.
    fn old_neighbours(&self, i: u32, out: &mut Vec<u32>);
    /// New pores adjacent to new pore `j`.
    fn new_neighbours(&self, j: u32, out: &mut Vec<u32>);
    /// Whether the 1–1 group (old `i`, new `j`) has the same boundary walk.
    fn same_walk(&self, i: u32, j: u32) -> bool;
    /// Centroid of old pore `i`, for the no-neighbour fallback.
    fn old_centroid(&self, i: u32) -> DVec2;
    /// Centroid of new pore `j`, for the no-neighbour fallback.
    fn new_centroid(&self, j: u32) -> DVec2;
}

/// Merge empty groups, then write the groups, kinds and churn into `out`.
pub(crate) fn finish_groups(
    pair: &impl StepPair,
    uf: &mut UnionFind,
    n_old: usize,
    n_new: usize,
    scratch: &mut GroupScratch,
    out: &mut Transition,
    (contacts_made, contacts_broken): (usize, usize),
) {
    let n = n_old + n_new;
    let mut churn = Churn {
        contacts_made,
        contacts_broken,
        pores_before: n_old,
        pores_after: n_new,
        ..Churn::default()
    };
    // Merge groups with an empty side into neighbours until none is left (bounded: each
    // round merges at least one group, or stops).
    for _round in 0..n.max(1) {
        tally_groups(uf, n_old, n_new, scratch);
        scratch.empties.clear();
        for r in 0..n {
            if scratch.root_of[r] == r as u32
                && (scratch.old_count[r] == 0 || scratch.new_count[r] == 0)
            {
                scratch.empties.push(r as u32);
            }
        }
        if scratch.empties.is_empty() || n_old == 0 || n_new == 0 {
            break;
        }
        scratch
            .empties
            .sort_unstable_by_key(|&r| scratch.canonical[r as usize]);
        let mut progress = false;
        for e in 0..scratch.empties.len() {
            let r = scratch.empties[e];
            let closed = scratch.new_count[r as usize] == 0;
            // Members of the group on its non-empty side.
            let start = scratch.members_start[r as usize] as usize;
            let end = scratch.members_start[r as usize + 1] as usize;
            scratch.tally.clear();
            for m in start..end {
                let member = scratch.members[m];
                scratch.neighbours.clear();
                if closed {
                    pair.old_neighbours(member, &mut scratch.neighbours);
                } else {
                    pair.new_neighbours(member - n_old as u32, &mut scratch.neighbours);
                }
                for k in 0..scratch.neighbours.len() {
                    let node = if closed {
                        scratch.neighbours[k]
                    } else {
                        scratch.neighbours[k] + n_old as u32
                    };
                    let root = scratch.root_of[node as usize];
                    if root == r {
                        continue;
                    }
                    match scratch.tally.iter_mut().find(|t| t.0 == root) {
                        Some(t) => t.1 += 1,
                        None => scratch.tally.push((root, 1)),
                    }
                }
            }
            let choice = scratch
                .tally
                .iter()
                .max_by(|a, b| {
                    a.1.cmp(&b.1)
                        .then(scratch.canonical[b.0 as usize].cmp(&scratch.canonical[a.0 as usize]))
                })
                .map(|t| t.0);
            let target = match choice {
                Some(root) => root,
                None => {
                    // No contact links this group to another: the nearest pore of the other
                    // step decides.
                    let member = scratch.members[start];
                    nearest_other(pair, member, closed, n_old, n_new)
                }
            };
            if uf.union(r, target) {
                progress = true;
                if closed {
                    churn.closed_merged_away += 1;
                } else {
                    churn.opened_merged_away += 1;
                }
            }
        }
        if !progress {
            break;
        }
    }
    tally_groups(uf, n_old, n_new, scratch);
    write_groups(pair, n_old, n_new, scratch, out, &mut churn);
    out.churn = churn;
}

fn nearest_other(
    pair: &impl StepPair,
    member: u32,
    closed: bool,
    n_old: usize,
    n_new: usize,
) -> u32 {
    if closed {
        let c = pair.old_centroid(member);
        let j = (0..n_new as u32)
            .min_by(|&a, &b| {
                c.distance_squared(pair.new_centroid(a))
                    .total_cmp(&c.distance_squared(pair.new_centroid(b)))
            })
            .unwrap_or(0);
        n_old as u32 + j
    } else {
        let c = pair.new_centroid(member - n_old as u32);
        (0..n_old as u32)
            .min_by(|&a, &b| {
                c.distance_squared(pair.old_centroid(a))
                    .total_cmp(&c.distance_squared(pair.old_centroid(b)))
            })
            .unwrap_or(0)
    }
}

/// Roots, side counts, canonical ids (smallest new pore, else n_new + smallest old) and
/// member lists (the non-empty side's members for each root; all members otherwise).
fn tally_groups(uf: &mut UnionFind, n_old: usize, n_new: usize, s: &mut GroupScratch) {
    let n = n_old + n_new;
    s.root_of.clear();
    s.root_of.extend((0..n as u32).map(|x| uf.find(x)));
    s.old_count.clear();
    s.old_count.resize(n, 0);
    s.new_count.clear();
    s.new_count.resize(n, 0);
    s.canonical.clear();
    s.canonical.resize(n, u32::MAX);
    for x in 0..n {
        let r = s.root_of[x] as usize;
        let id = if x >= n_old {
            s.new_count[r] += 1;
            (x - n_old) as u32
        } else {
            s.old_count[r] += 1;
            (n_new + x) as u32
        };
        s.canonical[r] = s.canonical[r].min(id);
    }
    // Bucket members by root (counting sort).
    s.members_start.clear();
    s.members_start.resize(n + 1, 0);
    for x in 0..n {
        s.members_start[s.root_of[x] as usize + 1] += 1;
    }
    for r in 0..n {
        s.members_start[r + 1] += s.members_start[r];
    }
    s.members.clear();
    s.members.resize(n, 0);
    s.group_index.clear();
    s.group_index.extend_from_slice(&s.members_start[..n]);
    for x in 0..n {
        let r = s.root_of[x] as usize;
        s.members[s.group_index[r] as usize] = x as u32;
        s.group_index[r] += 1;
    }
}

fn write_groups(
    pair: &impl StepPair,
    n_old: usize,
    n_new: usize,
    s: &mut GroupScratch,
    out: &mut Transition,
    churn: &mut Churn,
) {
    let n = n_old + n_new;
    out.identity = false;
    out.n_old = n_old;
    out.n_new = n_new;
    // Groups in ascending canonical order.
    s.empties.clear();
    for r in 0..n {
        if s.root_of[r] == r as u32 {
            s.empties.push(r as u32);
        }
    }
    s.empties.sort_unstable_by_key(|&r| s.canonical[r as usize]);
    s.group_index.clear();
    s.group_index.resize(n, NONE);
    out.old_start.clear();
    out.old_members.clear();
    out.new_start.clear();
    out.new_members.clear();
    out.kinds.clear();
    out.group_of_old.clear();
    out.group_of_old.resize(n_old, NONE);
    out.group_of_new.clear();
    out.group_of_new.resize(n_new, NONE);
    for (g, &r) in s.empties.iter().enumerate() {
        s.group_index[r as usize] = g as u32;
        out.old_start.push(out.old_members.len() as u32);
        out.new_start.push(out.new_members.len() as u32);
        let start = s.members_start[r as usize] as usize;
        let end = s.members_start[r as usize + 1] as usize;
        // Members are in ascending node order: old pores first, then new ones.
        for m in start..end {
            let x = s.members[m] as usize;
            if x < n_old {
                out.old_members.push(x as u32);
                out.group_of_old[x] = g as u32;
            } else {
                out.new_members.push((x - n_old) as u32);
                out.group_of_new[x - n_old] = g as u32;
            }
        }
        let n_o = out.old_members.len() - *out.old_start.last().unwrap() as usize;
        let n_p = out.new_members.len() - *out.new_start.last().unwrap() as usize;
        let kind = match (n_o, n_p) {
            (1, 1) => {
                let i = out.old_members[out.old_members.len() - 1];
                let j = out.new_members[out.new_members.len() - 1];
                if pair.same_walk(i, j) {
                    GroupKind::Unchanged
                } else {
                    GroupKind::Reshaped
                }
            }
            (o, p) if o <= 1 && p > 1 => GroupKind::Split,
            (o, p) if o > 1 && p <= 1 => GroupKind::Merged,
            (o, p) if o > 1 && p > 1 => GroupKind::Regrouped,
            _ => GroupKind::Reshaped,
        };
        match kind {
            GroupKind::Unchanged => churn.unchanged += 1,
            GroupKind::Reshaped => churn.reshaped += 1,
            GroupKind::Split => churn.split += 1,
            GroupKind::Merged => churn.merged += 1,
            GroupKind::Regrouped => churn.regrouped += 1,
        }
        out.kinds.push(kind);
    }
    out.old_start.push(out.old_members.len() as u32);
    out.new_start.push(out.new_members.len() as u32);
}

/// Pore of a face in one step: itself for a pore, its host for a hole, none otherwise.
#[inline]
fn resolve(class: FaceClass, index: u32, host_index: u32) -> u32 {
    match class {
        FaceClass::Pore => index,
        FaceClass::Hole => host_index,
        _ => NONE,
    }
}

/// Groups between the previous step and this one, for [`PoreNetwork::update`].
struct IncrementalPair<'a> {
    net: &'a PoreNetwork,
}

impl IncrementalPair<'_> {
    /// Old pore of the face a half-edge belonged to before the update.
    fn old_pore_of_face(&self, f: u32) -> u32 {
        let net = self.net;
        let faces = &net.faces;
        let class = faces.class[f as usize];
        if class == FaceClass::Hole {
            // A surviving hole whose host changed records its previous host.
            let host = net
                .scratch
                .hole_changes
                .iter()
                .find(|record| record.0 == f)
                .map_or(faces.host[f as usize], |record| record.1);
            if host == NONE {
                return NONE;
            }
            return faces.prev_pore_index[host as usize];
        }
        resolve(class, faces.prev_pore_index[f as usize], NONE)
    }
}

impl StepPair for IncrementalPair<'_> {
    fn old_neighbours(&self, i: u32, out: &mut Vec<u32>) {
        let net = self.net;
        let f = net.prev_pore_face[i as usize];
        for &h in net.faces.walk(f) {
            let twin_face = net.old_face_of(h ^ 1);
            if twin_face != NONE {
                let p = self.old_pore_of_face(twin_face);
                if p != NONE {
                    out.push(p);
                }
            }
        }
    }

    fn new_neighbours(&self, j: u32, out: &mut Vec<u32>) {
        self.net.new_neighbours_of(j, out);
    }

    fn same_walk(&self, i: u32, j: u32) -> bool {
        let net = self.net;
        let f = net.pore_face[j as usize];
        net.faces.created_in[f as usize] != net.scratch.generation
            && net.faces.prev_pore_index[f as usize] == i
    }

    fn old_centroid(&self, i: u32) -> DVec2 {
        self.net.faces.centroid[self.net.prev_pore_face[i as usize] as usize]
    }

    fn new_centroid(&self, j: u32) -> DVec2 {
        self.net.pore_centroids[j as usize]
    }
}

impl PoreNetwork {
    /// New pores adjacent to new pore `j` across the contacts of its boundary walk.
    fn new_neighbours_of(&self, j: u32, out: &mut Vec<u32>) {
        let f = self.pore_face[j as usize];
        for &h in self.faces.walk(f) {
            let g = self.he_face[(h ^ 1) as usize] as usize;
            let host = self.faces.host[g];
            let host_index = if host == NONE {
                NONE
            } else {
                self.faces.pore_index[host as usize]
            };
            let p = resolve(self.faces.class[g], self.faces.pore_index[g], host_index);
            if p != NONE {
                out.push(p);
            }
        }
    }

    /// The geometry of the current step.
    pub(crate) fn geometry(&self) -> StepGeometry<'_> {
        StepGeometry {
            space: self.space,
            particles: &self.particles,
            ring: &self.ring,
            cross: &self.cross,
            he_to: &self.he_to,
        }
    }

    /// Groups and churn of the update just applied (incremental arc rule).
    pub(crate) fn build_transition(&mut self, contacts_made: usize, contacts_broken: usize) {
        let generation = self.scratch.generation;
        let n_old = self.prev_pore_face.len();
        let n_new = self.pore_face.len();
        let scratch = &self.scratch;
        if scratch.retired.is_empty()
            && scratch.created.is_empty()
            && scratch.floater_changes.is_empty()
            && scratch.hole_changes.is_empty()
        {
            self.transition
                .set_identity(n_new, contacts_made, contacts_broken);
            return;
        }
        let mut uf = std::mem::take(&mut self.scratch.union_find);
        let mut old_arcs = std::mem::take(&mut self.scratch.old_arcs);
        let mut new_arcs = std::mem::take(&mut self.scratch.new_arcs);
        uf.reset(n_old + n_new);
        old_arcs.clear();
        new_arcs.clear();
        let faces = &self.faces;
        // Surviving pores map to themselves.
        for (j, &f) in self.pore_face.iter().enumerate() {
            let i = faces.prev_pore_index[f as usize];
            if faces.created_in[f as usize] != generation && i != NONE {
                uf.union(i, (n_old + j) as u32);
            }
        }
        // Surviving holes that moved to another pore join the two hosts.
        for &(_, old_host, new_host) in &self.scratch.hole_changes {
            let i = faces.prev_pore_index[old_host as usize];
            let j = faces.pore_index[new_host as usize];
            if i != NONE && j != NONE {
                uf.union(i, (n_old as u32) + j);
            }
        }
        // Arcs of the retired and revived faces in the previous step, and of the created
        // and revived ones in this step: the arc rule at every body where the graph changed.
        let old_geometry = StepGeometry {
            space: self.space,
            particles: &self.prev_particles,
            ring: &self.prev_ring,
            cross: &self.prev_cross,
            he_to: &self.he_to,
        };
        let old_pair = IncrementalPair { net: self };
        for &f in self.scratch.retired.iter().chain(&self.scratch.revived) {
            let pore = old_pair.old_pore_of_face(f);
            if pore != NONE {
                old_geometry.walk_arcs(faces.walk(f), pore, &mut old_arcs);
            }
        }
        let new_geometry = self.geometry();
        for &f in self.scratch.created.iter().chain(&self.scratch.revived) {
            let pore = self.pore_of_face(f);
            if pore != NONE {
                new_geometry.walk_arcs(faces.walk(f), pore, &mut new_arcs);
            }
        }
        for &(p, old_host, new_host) in &self.scratch.floater_changes {
            if old_host != NONE {
                let i = faces.prev_pore_index[old_host as usize];
                if i != NONE {
                    old_arcs.push(whole_outline(p, i));
                }
            }
            if new_host != NONE {
                let j = faces.pore_index[new_host as usize];
                if j != NONE {
                    new_arcs.push(whole_outline(p, j));
                }
            }
        }
        unite_overlapping(self.space, &mut old_arcs, &mut new_arcs, n_old, &mut uf);
        let mut group_scratch = std::mem::take(&mut self.scratch.groups);
        let mut transition = std::mem::take(&mut self.transition);
        finish_groups(
            &IncrementalPair { net: self },
            &mut uf,
            n_old,
            n_new,
            &mut group_scratch,
            &mut transition,
            (contacts_made, contacts_broken),
        );
        self.transition = transition;
        self.scratch.groups = group_scratch;
        self.scratch.union_find = uf;
        self.scratch.old_arcs = old_arcs;
        self.scratch.new_arcs = new_arcs;
    }

    /// Every exposed arc of this step's pores (holes to their hosts, floaters whole).
    fn all_arcs(&self, out: &mut Vec<Arc>) {
        let geometry = self.geometry();
        let faces = &self.faces;
        for f in 0..faces.n_slots() {
            if !faces.live[f] {
                continue;
            }
            let host = faces.host[f];
            let host_index = if host == NONE {
                NONE
            } else {
                faces.pore_index[host as usize]
            };
            let pore = resolve(faces.class[f], faces.pore_index[f], host_index);
            if pore != NONE {
                geometry.walk_arcs(faces.walk(f as u32), pore, out);
            }
        }
        for &p in &self.floaters {
            out.push(whole_outline(
                p,
                faces.pore_index[self.floater_host[p as usize] as usize],
            ));
        }
    }

    /// The boundary walk of pore `j` as sorted (from, to) node pairs.
    fn walk_key(&self, j: u32) -> Vec<(u32, u32)> {
        let f = self.pore_face[j as usize];
        let mut key: Vec<(u32, u32)> = self
            .faces
            .walk(f)
            .iter()
            .map(|&h| (self.tail_node(h), self.he_to[h as usize]))
            .collect();
        key.sort_unstable();
        key
    }
}

/// Two independent networks of the same bodies.
struct IndependentPair<'a> {
    old: &'a PoreNetwork,
    new: &'a PoreNetwork,
}

impl StepPair for IndependentPair<'_> {
    fn old_neighbours(&self, i: u32, out: &mut Vec<u32>) {
        self.old.new_neighbours_of(i, out);
    }
    fn new_neighbours(&self, j: u32, out: &mut Vec<u32>) {
        self.new.new_neighbours_of(j, out);
    }
    fn same_walk(&self, i: u32, j: u32) -> bool {
        self.old.walk_key(i) == self.new.walk_key(j)
    }
    fn old_centroid(&self, i: u32) -> DVec2 {
        self.old.pore_centroids[i as usize]
    }
    fn new_centroid(&self, j: u32) -> DVec2 {
        self.new.pore_centroids[j as usize]
    }
}

/// Pore groups between two independently built networks of the same bodies (same
/// particle count and ring size), by the arc rule applied to every face. This is the
/// reference for the groups [`PoreNetwork::update`] reports, and lets a user relate
/// networks built from any source. Contact counts in the churn are left at zero.
///
/// # Errors
/// [`PoreError::NetworksDiffer`] when the two networks describe different bodies.
pub fn track_groups(old: &PoreNetwork, new: &PoreNetwork) -> Result<Transition, PoreError> {
    if old.space != new.space {
        return Err(PoreError::NetworksDiffer {
            old_particles: old.space.n_particles,
            new_particles: new.space.n_particles,
            old_segments: old.space.n_segments,
            new_segments: new.space.n_segments,
        });
    }
    let (n_old, n_new) = (old.n_pores(), new.n_pores());
    let mut uf = UnionFind::default();
    uf.reset(n_old + n_new);
    let mut old_arcs = Vec::new();
    let mut new_arcs = Vec::new();
    old.all_arcs(&mut old_arcs);
    new.all_arcs(&mut new_arcs);
    unite_overlapping(old.space, &mut old_arcs, &mut new_arcs, n_old, &mut uf);
    let mut transition = Transition::default();
    finish_groups(
        &IndependentPair { old, new },
        &mut uf,
        n_old,
        n_new,
        &mut GroupScratch::default(),
        &mut transition,
        (0, 0),
    );
    Ok(transition)
}
