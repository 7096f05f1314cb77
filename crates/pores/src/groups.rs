//! Pore groups between two steps by the arc rule (SPEC §4).
//!
//! **Arc rule.** Every visit of a body on a face's boundary exposes an arc of that body
//! to the face's fluid: for a particle, the part of its outline swept clockwise from the
//! entry to the exit crossing point (an eccentric-anomaly interval in the particle's own
//! frame, so it turns with the particle); for a segment, an interval of its inner side
//! (as a fraction of its length); for a floater, its whole outline, owned by the pore
//! holding it; a cluster's outer walk belongs to the pore holding the cluster. In a
//! union-find over old ∪ new pores, an old pore and a new pore are united whenever an
//! exposed arc of a body in the old step overlaps (in positive measure) one of the same
//! body in the new step. Each component is a group: old pores O, new pores P.
//!
//! **Empty groups.** A group with no new pores (its pores closed — a corner pocket whose
//! particle came to cover the ring vertex) or no old pores (one opened) is merged into
//! the neighbouring group with which it shares the most contacts (ties: the group holding
//! the lowest-numbered neighbouring pore), repeatedly, so no fluid is lost or created. A
//! group with no neighbour at all (not possible in a connected packing) joins the group of
//! the nearest pore of the other step.
//!
//! **Two paths.** Inside [`crate::PoreNetwork::update`] the rule is applied to the faces
//! the step retired, created or re-traced, plus the floaters and holes that moved between
//! pores; every other pore is kept one-to-one, so the work is proportional to the change.
//! [`track_groups`] applies it to every face of two independent networks; the tests check
//! the two agree. Both assume, as a DEM step ensures, that no crossing point moves across
//! a whole lens between the two steps.

use std::f64::consts::TAU;

use glam::DVec2;
use poredem_geometry::Ellipse;

use crate::PoreError;
use crate::body::{NONE, NodeSpace};
use crate::measure::clockwise_sweep;
use crate::network::{FaceClass, PoreNetwork};
use crate::transition::{Churn, GroupKind, Transition};

/// Union-find with path halving and union by size.
#[derive(Clone, Debug, Default, serde::Serialize, serde::Deserialize)]
pub(crate) struct UnionFind {
    parent: Vec<u32>,
    size: Vec<u32>,
}

impl UnionFind {
    /// Add one singleton set.
    pub fn push(&mut self) {
        self.parent.push(self.parent.len() as u32);
        self.size.push(1);
    }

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

/// An exposed arc of a body, owned by a pore (a local id): an anomaly interval `[start, start +
/// length]` (mod 2π) for a particle, a fraction-of-length interval for a segment.
#[derive(Clone, Copy, Debug, serde::Serialize, serde::Deserialize)]
pub(crate) struct Arc {
    pub node: u32,
    pub pore: u32,
    pub start: f64,
    pub length: f64,
}

/// The geometry of one step, enough to turn visits into arcs (with each walk's crossing
/// points of that step).
#[derive(Clone, Copy)]
pub(crate) struct StepGeometry<'a> {
    pub space: NodeSpace,
    pub particles: StepPoses<'a>,
    pub ring: &'a [DVec2],
    pub he_to: &'a [u32],
}

/// The particle poses of a [`StepGeometry`]: every particle's, or (for the previous step
/// inside an update) those of the touched particles only, sorted by node, which are all
/// the arc rule reads there.
#[derive(Clone, Copy)]
pub(crate) enum StepPoses<'a> {
    All(&'a [Ellipse]),
    Touched(&'a [(u32, Ellipse)]),
}

impl StepPoses<'_> {
    #[inline]
    fn get(&self, node: u32) -> &Ellipse {
        match self {
            StepPoses::All(particles) => &particles[node as usize],
            StepPoses::Touched(poses) => {
                let k = poses
                    .binary_search_by_key(&node, |&(n, _)| n)
                    .expect("the previous pose of every touched particle is kept");
                &poses[k].1
            }
        }
    }
}

impl StepGeometry<'_> {
    /// Append the exposed arcs of the visits of `walk` at bodies `at` accepts, owned by
    /// `pore`; `points[k]` is the crossing point X(`walk[k]`) of this step.
    pub fn walk_arcs(
        &self,
        walk: &[u32],
        points: &[DVec2],
        pore: u32,
        at: &impl Fn(u32) -> bool,
        out: &mut Vec<Arc>,
    ) {
        let n = walk.len();
        debug_assert_eq!(points.len(), n);
        let n_ring = self.ring.len();
        for i in 0..n {
            let h_out = walk[i];
            let node = self.he_to[(h_out ^ 1) as usize];
            if !at(node) {
                continue;
            }
            let (entry, exit) = (points[(i + n - 1) % n], points[i]);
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
                let body = self.particles.get(node);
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

/// Unite the (local) pores of every overlapping pair of an old and a new arc of the same
/// body. Sorts both lists by body.
fn unite_overlapping(space: NodeSpace, old: &mut [Arc], new: &mut [Arc], uf: &mut UnionFind) {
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
                        uf.union(a.pore, b.pore);
                    }
                }
            }
            i = i_end;
            j = j_end;
        }
    }
}

/// Local ids for the pores a group computation looks at: old pore `i` and new pore `j`
/// each get a union-find node on first use.
#[derive(Clone, Debug, Default, serde::Serialize, serde::Deserialize)]
pub(crate) struct Locals {
    uf: UnionFind,
    /// Per local id: (is a new pore, pore index).
    members: Vec<(bool, u32)>,
    old_local: Vec<u32>,
    old_stamp: Vec<u32>,
    new_local: Vec<u32>,
    new_stamp: Vec<u32>,
    stamp: u32,
}

impl Locals {
    pub fn reset(&mut self, n_old: usize, n_new: usize) {
        self.stamp = self.stamp.wrapping_add(1);
        if self.stamp == 0 {
            self.old_stamp.iter_mut().for_each(|s| *s = 0);
            self.new_stamp.iter_mut().for_each(|s| *s = 0);
            self.stamp = 1;
        }
        if self.old_local.len() < n_old {
            self.old_local.resize(n_old, 0);
            self.old_stamp.resize(n_old, 0);
        }
        if self.new_local.len() < n_new {
            self.new_local.resize(n_new, 0);
            self.new_stamp.resize(n_new, 0);
        }
        self.uf.reset(0);
        self.members.clear();
    }

    fn push(&mut self, member: (bool, u32)) -> u32 {
        let id = self.members.len() as u32;
        self.members.push(member);
        self.uf.push();
        id
    }

    pub fn has_old(&self, i: u32) -> bool {
        self.old_stamp[i as usize] == self.stamp
    }

    pub fn has_new(&self, j: u32) -> bool {
        self.new_stamp[j as usize] == self.stamp
    }

    /// Local id of old pore `i`, adding it (and its kept counterpart) if needed.
    pub fn old_pore(&mut self, pair: &impl StepPair, i: u32) -> u32 {
        if self.has_old(i) {
            return self.old_local[i as usize];
        }
        let id = self.push((false, i));
        self.old_local[i as usize] = id;
        self.old_stamp[i as usize] = self.stamp;
        if let Some(j) = pair.kept_new_of_old(i) {
            let other = self.new_pore(pair, j);
            self.uf.union(id, other);
        }
        id
    }

    /// Local id of new pore `j`, adding it (and its kept counterpart) if needed.
    pub fn new_pore(&mut self, pair: &impl StepPair, j: u32) -> u32 {
        if self.has_new(j) {
            return self.new_local[j as usize];
        }
        let id = self.push((true, j));
        self.new_local[j as usize] = id;
        self.new_stamp[j as usize] = self.stamp;
        if let Some(i) = pair.kept_old_of_new(j) {
            let other = self.old_pore(pair, i);
            self.uf.union(id, other);
        }
        id
    }

    pub fn union(&mut self, a: u32, b: u32) -> bool {
        self.uf.union(a, b)
    }
}

/// What the group computation needs to know about the two steps.
pub(crate) trait StepPair {
    /// Old pores adjacent (across one contact each, with multiplicity) to old pore `i`.
    fn old_neighbours(&self, i: u32, out: &mut Vec<u32>);
    /// New pores adjacent to new pore `j`.
    fn new_neighbours(&self, j: u32, out: &mut Vec<u32>);
    /// Whether the 1–1 group (old `i`, new `j`) has the same boundary walk.
    fn same_walk(&self, i: u32, j: u32) -> bool;
    /// Centroid of old pore `i` (where an empty group merges: the tie-break, and the
    /// fallback without neighbours).
    fn old_centroid(&self, i: u32) -> DVec2;
    /// Centroid of new pore `j` (as [`StepPair::old_centroid`]).
    fn new_centroid(&self, j: u32) -> DVec2;
    /// The new index of old pore `i` when it is kept unchanged (same face), else `None`.
    fn kept_new_of_old(&self, i: u32) -> Option<u32>;
    /// The old index of new pore `j` when it is kept unchanged, else `None`.
    fn kept_old_of_new(&self, j: u32) -> Option<u32>;
}

/// Scratch for group finishing.
#[derive(Clone, Debug, Default, serde::Serialize, serde::Deserialize)]
pub(crate) struct GroupScratch {
    pub locals: Locals,
    pub old_arcs: Vec<Arc>,
    pub new_arcs: Vec<Arc>,
    roots: Vec<u32>,
    root_of: Vec<u32>,
    old_count: Vec<u32>,
    new_count: Vec<u32>,
    neighbours: Vec<u32>,
    /// Neighbour groups of the group being merged: (root, times met, least squared
    /// centroid distance, least pore index). Cleared before each use, not checkpointed.
    #[serde(skip)]
    tally: Vec<(u32, u32, f64, u32)>,
    empties: Vec<(u32, u32)>,
    order: Vec<(u32, u32)>,
    old_buffer: Vec<u32>,
    new_buffer: Vec<u32>,
}

/// Roots and side counts of every local id.
fn tally(s: &mut GroupScratch) {
    let n = s.locals.members.len();
    s.root_of.clear();
    for x in 0..n as u32 {
        let r = s.locals.uf.find(x);
        s.root_of.push(r);
    }
    s.old_count.clear();
    s.old_count.resize(n, 0);
    s.new_count.clear();
    s.new_count.resize(n, 0);
    for x in 0..n {
        let r = s.root_of[x] as usize;
        if s.locals.members[x].0 {
            s.new_count[r] += 1;
        } else {
            s.old_count[r] += 1;
        }
    }
}

/// Merge groups with an empty side into neighbours, then write the listed groups, their
/// kinds and the churn counts into `out` (which the caller has cleared).
pub(crate) fn finish_groups(
    pair: &impl StepPair,
    s: &mut GroupScratch,
    out: &mut Transition,
    churn: &mut Churn,
) {
    let (n_old, n_new) = (out.n_old, out.n_new);
    // Each round merges the first empty group (by its lowest member) into a neighbour;
    // bounded by the number of groups.
    for _round in 0..s.locals.members.len() + 1 {
        tally(s);
        s.empties.clear();
        for x in 0..s.locals.members.len() {
            if s.root_of[x] == x as u32 && (s.old_count[x] == 0 || s.new_count[x] == 0) {
                let key = lowest_member(s, x as u32);
                s.empties.push((key, x as u32));
            }
        }
        if s.empties.is_empty() || n_old == 0 || n_new == 0 {
            break;
        }
        let r = s.empties.iter().min().unwrap().1;
        let closed = s.new_count[r as usize] == 0;
        // Neighbours of the members on the group's non-empty side.
        s.tally.clear();
        for x in 0..s.root_of.len() {
            if s.root_of[x] != r {
                continue;
            }
            let (is_new, index) = s.locals.members[x];
            s.neighbours.clear();
            let centroid = if is_new {
                pair.new_neighbours(index, &mut s.neighbours);
                pair.new_centroid(index)
            } else {
                pair.old_neighbours(index, &mut s.neighbours);
                pair.old_centroid(index)
            };
            for k in 0..s.neighbours.len() {
                let other = s.neighbours[k];
                let (local, other_centroid) = if closed {
                    (s.locals.old_pore(pair, other), pair.old_centroid(other))
                } else {
                    (s.locals.new_pore(pair, other), pair.new_centroid(other))
                };
                let other_root = s.locals.uf.find(local);
                if other_root == r {
                    continue;
                }
                let distance = centroid.distance_squared(other_centroid);
                match s.tally.iter_mut().find(|t| t.0 == other_root) {
                    Some(t) => {
                        t.1 += 1;
                        t.2 = t.2.min(distance);
                        t.3 = t.3.min(other);
                    }
                    None => s.tally.push((other_root, 1, distance, other)),
                }
            }
        }
        // The neighbour group met most often; among those, the one with the pore nearest
        // (centroid to centroid) to the group's own. Pore numbers decide only an exact
        // tie of both: an incremental update and a rebuild number the pores differently,
        // and a tie of counts is common (a corner pocket opening between two pores).
        let chosen = s
            .tally
            .iter()
            .max_by(|a, b| a.1.cmp(&b.1).then(b.2.total_cmp(&a.2)).then(b.3.cmp(&a.3)))
            .map(|t| t.0);
        let target = match chosen {
            Some(t) => t,
            None => {
                let member = (0..s.root_of.len())
                    .find(|&x| s.root_of[x] == r)
                    .map_or(0, |x| s.locals.members[x].1);
                let (is_new, other) = nearest_other(pair, member, closed, n_old, n_new);
                if is_new {
                    s.locals.new_pore(pair, other)
                } else {
                    s.locals.old_pore(pair, other)
                }
            }
        };
        if !s.locals.union(r, target) {
            break;
        }
        if closed {
            churn.closed_merged_away += 1;
        } else {
            churn.opened_merged_away += 1;
        }
    }
    tally(s);
    write_groups(pair, s, out, churn);
}

/// Sort key of a group: its lowest new pore index, or n_new + its lowest old pore index.
fn lowest_member(s: &GroupScratch, root: u32) -> u32 {
    let mut best = u32::MAX;
    for x in 0..s.root_of.len() {
        if s.root_of[x] == root {
            let (is_new, index) = s.locals.members[x];
            let key = if is_new {
                index
            } else {
                index.saturating_add(1 << 30)
            };
            best = best.min(key);
        }
    }
    best
}

fn nearest_other(
    pair: &impl StepPair,
    member: u32,
    closed: bool,
    n_old: usize,
    n_new: usize,
) -> (bool, u32) {
    if closed {
        let c = pair.old_centroid(member);
        let j = (0..n_new as u32)
            .min_by(|&a, &b| {
                c.distance_squared(pair.new_centroid(a))
                    .total_cmp(&c.distance_squared(pair.new_centroid(b)))
            })
            .unwrap_or(0);
        (true, j)
    } else {
        let c = pair.new_centroid(member);
        let i = (0..n_old as u32)
            .min_by(|&a, &b| {
                c.distance_squared(pair.old_centroid(a))
                    .total_cmp(&c.distance_squared(pair.old_centroid(b)))
            })
            .unwrap_or(0);
        (false, i)
    }
}

fn write_groups(
    pair: &impl StepPair,
    s: &mut GroupScratch,
    out: &mut Transition,
    churn: &mut Churn,
) {
    let n = s.locals.members.len();
    // Bucket members by root: (root, local) sorted, roots ordered by their lowest member.
    s.order.clear();
    for x in 0..n {
        s.order.push((s.root_of[x], x as u32));
    }
    s.order.sort_unstable();
    s.roots.clear();
    let mut k = 0;
    while k < s.order.len() {
        let root = s.order[k].0;
        let start = k;
        let mut key = u32::MAX;
        while k < s.order.len() && s.order[k].0 == root {
            let (is_new, index) = s.locals.members[s.order[k].1 as usize];
            key = key.min(if is_new {
                index
            } else {
                index.saturating_add(1 << 30)
            });
            k += 1;
        }
        s.roots.push(key);
        s.roots.push(start as u32);
        s.roots.push(k as u32);
    }
    let mut groups: Vec<[u32; 3]> = s.roots.chunks(3).map(|c| [c[0], c[1], c[2]]).collect();
    groups.sort_unstable();
    for [_, start, end] in groups {
        s.old_buffer.clear();
        s.new_buffer.clear();
        for &(_, x) in &s.order[start as usize..end as usize] {
            let (is_new, index) = s.locals.members[x as usize];
            if is_new {
                s.new_buffer.push(index);
            } else {
                s.old_buffer.push(index);
            }
        }
        s.old_buffer.sort_unstable();
        s.new_buffer.sort_unstable();
        let kind = match (s.old_buffer.len(), s.new_buffer.len()) {
            (1, 1) => {
                if pair.same_walk(s.old_buffer[0], s.new_buffer[0]) {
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
        out.push_group(&s.old_buffer, &s.new_buffer, kind);
    }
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

/// The previous step and this one, inside an update.
struct IncrementalPair<'a> {
    net: &'a PoreNetwork,
}

impl IncrementalPair<'_> {
    /// Old pore index of a face as it was before the update (holes: their old host's).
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
        self.net.neighbours_of_pore(j, out);
    }

    fn same_walk(&self, i: u32, j: u32) -> bool {
        self.kept_new_of_old(i) == Some(j)
    }

    fn old_centroid(&self, i: u32) -> DVec2 {
        self.net.faces.centroid[self.net.prev_pore_face[i as usize] as usize]
    }

    fn new_centroid(&self, j: u32) -> DVec2 {
        self.net.pore_centroids[j as usize]
    }

    fn kept_new_of_old(&self, i: u32) -> Option<u32> {
        let net = self.net;
        let f = net.prev_pore_face[i as usize] as usize;
        (net.faces.live[f] && net.faces.class[f] == FaceClass::Pore)
            .then(|| net.faces.pore_index[f])
    }

    fn kept_old_of_new(&self, j: u32) -> Option<u32> {
        let net = self.net;
        let f = net.pore_face[j as usize] as usize;
        let i = net.faces.prev_pore_index[f];
        (net.faces.created_in[f] != net.scratch.generation && i != NONE).then_some(i)
    }
}

impl PoreNetwork {
    /// Pores adjacent to pore `j` across the contacts of its boundary walk.
    pub(crate) fn neighbours_of_pore(&self, j: u32, out: &mut Vec<u32>) {
        let f = self.pore_face[j as usize];
        for &h in self.faces.walk(f) {
            let p = self.pore_of_face(self.he_face[(h ^ 1) as usize]);
            if p != NONE {
                out.push(p);
            }
        }
    }

    /// The geometry of the current step.
    pub(crate) fn geometry(&self) -> StepGeometry<'_> {
        StepGeometry {
            space: self.space,
            particles: StepPoses::All(&self.particles),
            ring: &self.ring,
            he_to: &self.he_to,
        }
    }

    /// Groups and churn of the update just applied (incremental arc rule).
    pub(crate) fn build_transition(&mut self, contacts_made: usize, contacts_broken: usize) {
        let n_old = self.prev_pore_face.len();
        let n_new = self.pore_face.len();
        let scratch = &self.scratch;
        let mut transition = std::mem::take(&mut self.transition);
        if scratch.retired.is_empty()
            && scratch.created.is_empty()
            && scratch.revived.is_empty()
            && scratch.floater_changes.is_empty()
            && scratch.hole_changes.is_empty()
        {
            transition.set_identity(n_new, contacts_made, contacts_broken);
            self.transition = transition;
            return;
        }
        let mut s = std::mem::take(&mut self.scratch.groups);
        transition.clear(n_old, n_new);
        transition.keeps_unlisted = true;
        s.locals.reset(n_old, n_new);
        s.old_arcs.clear();
        s.new_arcs.clear();
        let pair = IncrementalPair { net: self };
        let faces = &self.faces;
        // The arc rule at every body whose rotation changed (a touched body): geometric
        // arcs of the retired, revived and created faces there. At any other body the
        // rotation is the same in both steps, so a visit's arc lies between the same two
        // contacts before and after: the new face of a half-edge leaving it inherits from
        // the old face of that half-edge, which is the arc rule there without geometry.
        let old_geometry = StepGeometry {
            space: self.space,
            particles: StepPoses::Touched(&self.scratch.touched_poses),
            ring: &self.prev_ring,
            he_to: &self.he_to,
        };
        let generation = self.scratch.generation;
        let touched = |node: u32| self.scratch.node_stamp[node as usize] == generation;
        // The previous step's points: a retired walk's pool entries still hold them, a
        // revived walk's were copied before the crossing pass.
        for &f in &self.scratch.retired {
            let pore = pair.old_pore_of_face(f);
            if pore != NONE {
                let local = s.locals.old_pore(&pair, pore);
                let (walk, _, points) = faces.walk_tails_points(f);
                old_geometry.walk_arcs(walk, points, local, &touched, &mut s.old_arcs);
            }
        }
        let mut revived_points = &self.scratch.revived_points[..];
        for &f in &self.scratch.revived {
            let walk = faces.walk(f);
            let points;
            (points, revived_points) = revived_points.split_at(walk.len());
            let pore = pair.old_pore_of_face(f);
            if pore != NONE {
                let local = s.locals.old_pore(&pair, pore);
                old_geometry.walk_arcs(walk, points, local, &touched, &mut s.old_arcs);
            }
        }
        let new_geometry = self.geometry();
        for &f in self.scratch.created.iter().chain(&self.scratch.revived) {
            let pore = self.pore_of_face(f);
            if pore == NONE {
                continue;
            }
            let local = s.locals.new_pore(&pair, pore);
            let (walk, _, points) = faces.walk_tails_points(f);
            new_geometry.walk_arcs(walk, points, local, &touched, &mut s.new_arcs);
            for &h in walk {
                if touched(self.tail_node(h)) {
                    continue;
                }
                let old = pair.old_pore_of_face(self.old_face_of(h));
                if old != NONE {
                    let other = s.locals.old_pore(&pair, old);
                    s.locals.union(local, other);
                }
            }
        }
        // Floaters that moved between pores (or started or stopped floating): their whole
        // outline; surviving holes that moved: join the two hosts.
        for &(p, old_host, new_host) in &self.scratch.floater_changes {
            if old_host != NONE {
                let i = faces.prev_pore_index[old_host as usize];
                if i != NONE {
                    let local = s.locals.old_pore(&pair, i);
                    s.old_arcs.push(whole_outline(p, local));
                }
            }
            if new_host != NONE {
                let j = faces.pore_index[new_host as usize];
                if j != NONE {
                    let local = s.locals.new_pore(&pair, j);
                    s.new_arcs.push(whole_outline(p, local));
                }
            }
        }
        for &(_, old_host, new_host) in &self.scratch.hole_changes {
            let i = faces.prev_pore_index[old_host as usize];
            let j = faces.pore_index[new_host as usize];
            if i != NONE && j != NONE {
                let (a, b) = (s.locals.old_pore(&pair, i), s.locals.new_pore(&pair, j));
                s.locals.union(a, b);
            }
        }
        let (mut old_arcs, mut new_arcs) = (
            std::mem::take(&mut s.old_arcs),
            std::mem::take(&mut s.new_arcs),
        );
        unite_overlapping(self.space, &mut old_arcs, &mut new_arcs, &mut s.locals.uf);
        s.old_arcs = old_arcs;
        s.new_arcs = new_arcs;
        let mut churn = Churn {
            contacts_made,
            contacts_broken,
            pores_before: n_old,
            pores_after: n_new,
            ..Churn::default()
        };
        finish_groups(&pair, &mut s, &mut transition, &mut churn);
        // Kept pores outside the listed groups: unchanged, some renumbered.
        let listed_new = transition.new_members.len();
        churn.unchanged += n_new - listed_new;
        for &(new, old) in &self.scratch.moved {
            if !s.locals.has_new(new) {
                transition.moved.push((new, old));
            }
        }
        transition.seal();
        transition.churn = churn;
        self.transition = transition;
        self.scratch.groups = s;
    }

    /// Every exposed arc of this step's pores (holes to their hosts, floaters whole), with
    /// local ids from `locals`.
    fn all_arcs(
        &self,
        locals: &mut Locals,
        pair: &impl StepPair,
        is_new: bool,
        out: &mut Vec<Arc>,
    ) {
        let geometry = self.geometry();
        let faces = &self.faces;
        for f in 0..faces.n_slots() {
            if !faces.live[f] {
                continue;
            }
            let pore = self.pore_of_face(f as u32);
            if pore != NONE {
                let local = if is_new {
                    locals.new_pore(pair, pore)
                } else {
                    locals.old_pore(pair, pore)
                };
                let (walk, _, points) = faces.walk_tails_points(f as u32);
                geometry.walk_arcs(walk, points, local, &|_| true, out);
            }
        }
        for &p in &self.floaters {
            let pore = faces.pore_index[self.floater_host[p as usize] as usize];
            let local = if is_new {
                locals.new_pore(pair, pore)
            } else {
                locals.old_pore(pair, pore)
            };
            out.push(whole_outline(p, local));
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
        self.old.neighbours_of_pore(i, out);
    }
    fn new_neighbours(&self, j: u32, out: &mut Vec<u32>) {
        self.new.neighbours_of_pore(j, out);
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
    fn kept_new_of_old(&self, _: u32) -> Option<u32> {
        None
    }
    fn kept_old_of_new(&self, _: u32) -> Option<u32> {
        None
    }
}

/// Pore groups between two independently built networks of the same bodies (same
/// particle count and ring size), by the arc rule applied to every face. This is the
/// reference for the groups [`PoreNetwork::update`] reports, and lets a user relate
/// networks built from any source. Every group is listed; contact counts in the churn are
/// zero.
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
    let pair = IndependentPair { old, new };
    let mut s = GroupScratch::default();
    s.locals.reset(n_old, n_new);
    for i in 0..n_old as u32 {
        s.locals.old_pore(&pair, i);
    }
    for j in 0..n_new as u32 {
        s.locals.new_pore(&pair, j);
    }
    let (mut old_arcs, mut new_arcs) = (Vec::new(), Vec::new());
    old.all_arcs(&mut s.locals, &pair, false, &mut old_arcs);
    new.all_arcs(&mut s.locals, &pair, true, &mut new_arcs);
    unite_overlapping(old.space, &mut old_arcs, &mut new_arcs, &mut s.locals.uf);
    let mut transition = Transition::default();
    transition.clear(n_old, n_new);
    let mut churn = Churn {
        pores_before: n_old,
        pores_after: n_new,
        ..Churn::default()
    };
    finish_groups(&pair, &mut s, &mut transition, &mut churn);
    transition.seal();
    transition.churn = churn;
    Ok(transition)
}
