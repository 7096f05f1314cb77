//! Which pore holds each floater and each floating cluster (hole).
//!
//! A pore's walk polygon (centres and crossing points) winds once around every point of
//! its void and not around any other point outside all particles, so "the pore holding
//! point x" is exact for any x outside every particle of the candidate walks: the
//! innermost (smallest polygon area) pore whose polygon winds around x. A floater is
//! located by its centre; a cluster by the middle of the longest exposed arc of its outer
//! walk, a point on its own outline that no other body covers.
//!
//! Incrementally, a floater or hole keeps its host unless the host was retired, a hole in
//! the host was retired (a cluster changed and may now enclose it), or a new hole appeared
//! in the host (a new cluster may enclose it); those are located again.

use glam::DVec2;
use poredem_geometry::Ellipse;

use crate::PoreError;
use crate::body::NONE;
use crate::measure::clockwise_sweep;
use crate::network::{FaceClass, PoreNetwork};

/// [`Ellipse::contains`], answered without the rotation into the body frame (a sine and a
/// cosine) when `point` is outside the circumscribed circle by far more than rounding:
/// there `|p − c|² ≥ a²(1 + 1e-9)` and the body-frame level `x²/a² + y²/b² − 1 ≥
/// |p − c|²/a² − 1` is positive too, so the answer is the same bit for bit.
#[inline]
fn may_contain_then_contains(body: &Ellipse, point: DVec2) -> bool {
    let reach = body.a() * body.a() * (1.0 + 1e-9);
    (point - body.centre()).length_squared() < reach && body.contains(point)
}

/// Whether `point` lies in the box `[x0, y0, x1, y1]` (edges included).
#[inline]
fn bbox_holds(&[x0, y0, x1, y1]: &[f64; 4], point: DVec2) -> bool {
    point.x >= x0 && point.x <= x1 && point.y >= y0 && point.y <= y1
}

/// One pore of an update's nearby pool: its bounding box, |polygon area| and slot.
#[derive(Clone, Copy, Debug)]
pub(crate) struct NearbyCandidate {
    bbox: [f64; 4],
    size: f64,
    face: u32,
}

impl PoreNetwork {
    /// Winding number of face `f`'s walk polygon about `point`.
    pub(crate) fn winding_number(&self, f: u32, point: DVec2) -> i32 {
        let (_, tails, points) = self.faces.walk_tails_points(f);
        let mut winding = 0;
        let mut previous = points[points.len() - 1];
        let mut step = |p: DVec2, q: DVec2| {
            let is_left = (q - p).perp_dot(point - p);
            if p.y <= point.y {
                if q.y > point.y && is_left > 0.0 {
                    winding += 1;
                }
            } else if q.y <= point.y && is_left < 0.0 {
                winding -= 1;
            }
        };
        for (&node, &x) in tails.iter().zip(points) {
            if !self.space.is_segment(node) {
                let c = self.particles[node as usize].centre();
                step(previous, c);
                step(c, x);
            } else {
                step(previous, x);
            }
            previous = x;
        }
        winding
    }

    /// Bounding boxes of every live pore walk (conservative: each particle's bounding
    /// circle), computed at most once per update and only when something is located.
    pub(crate) fn prepare_locate(&mut self) {
        if self.scratch.bboxes_fresh {
            return;
        }
        for f in 0..self.faces.n_slots() as u32 {
            if self.faces.live[f as usize] && self.faces.class[f as usize] == FaceClass::Pore {
                self.compute_bbox(f);
            }
        }
        self.scratch.bboxes_fresh = true;
        self.scratch.created_bboxes_fresh = true;
    }

    /// Bounding boxes of the faces created in this update (for [`Self::locate_nearby`]).
    fn prepare_nearby(&mut self) {
        if self.scratch.created_bboxes_fresh {
            return;
        }
        for i in 0..self.scratch.created.len() {
            let f = self.scratch.created[i];
            self.compute_bbox(f);
        }
        self.scratch.created_bboxes_fresh = true;
    }

    /// Face `f`'s bounding box, computed unless this update already did.
    fn ensure_bbox(&mut self, f: u32) {
        if self.scratch.bbox_in.get(f as usize) != Some(&self.scratch.generation) {
            self.compute_bbox(f);
        }
    }

    /// Conservative bounding box of face `f`'s walk (each particle's bounding circle),
    /// stamped with the update's generation (the poses do not change within an update).
    fn compute_bbox(&mut self, f: u32) {
        let (mut lo, mut hi) = (DVec2::INFINITY, DVec2::NEG_INFINITY);
        let (_, tails, points) = self.faces.walk_tails_points(f);
        for (&node, &x) in tails.iter().zip(points) {
            if self.space.is_segment(node) {
                lo = lo.min(x);
                hi = hi.max(x);
            } else {
                let body = &self.particles[node as usize];
                let reach = DVec2::splat(body.a());
                lo = lo.min(body.centre() - reach);
                hi = hi.max(body.centre() + reach);
            }
        }
        self.faces.bbox[f as usize] = [lo.x, lo.y, hi.x, hi.y];
        let stamps = &mut self.scratch.bbox_in;
        if stamps.len() < self.faces.n_slots() {
            stamps.resize(self.faces.n_slots(), 0);
        }
        stamps[f as usize] = self.scratch.generation;
    }

    /// Whether `point` lies in face `f`'s bounding box.
    #[inline]
    fn in_bbox(&self, f: u32, point: DVec2) -> bool {
        bbox_holds(&self.faces.bbox[f as usize], point)
    }

    /// The innermost pore whose walk winds around `point` (other than `skip`); needs
    /// [`PoreNetwork::prepare_locate`] first.
    pub(crate) fn locate(&self, point: DVec2, skip: u32) -> Option<u32> {
        let faces = &self.faces;
        let mut best: Option<(u32, f64)> = None;
        for f in 0..faces.n_slots() {
            if !faces.live[f] || faces.class[f] != FaceClass::Pore || f as u32 == skip {
                continue;
            }
            if !self.in_bbox(f as u32, point) {
                continue;
            }
            let size = faces.polygon_area[f].abs();
            if best.is_some_and(|(_, s)| s <= size) {
                continue;
            }
            if self.winding_number(f as u32, point) != 0 {
                best = Some((f as u32, size));
            }
        }
        best.map(|(f, _)| f)
    }

    /// A point on the outline of a hole's cluster that lies in the void around it: the
    /// middle of the longest exposed arc of the outer walk. Also returns that particle.
    pub(crate) fn hole_query_point(&self, hole: u32) -> (DVec2, u32) {
        let walk = self.faces.walk(hole);
        let n = walk.len();
        let mut best = (walk[0], DVec2::ZERO, DVec2::ZERO, -1.0);
        for i in 0..n {
            let h_in = walk[(i + n - 1) % n];
            let h_out = walk[i];
            let node = self.tail_node(h_out);
            let body = &self.particles[node as usize];
            let (entry, exit) = (self.crossing(h_in), self.crossing(h_out));
            let sweep = clockwise_sweep(body, entry, exit);
            if sweep > best.3 {
                best = (node, entry, exit, sweep);
            }
        }
        let (node, _, exit, sweep) = best;
        let body = &self.particles[node as usize];
        // The exposed arc runs counter-clockwise from the exit point by `sweep`.
        let start = body.to_unit_frame(exit).normalize();
        let middle = DVec2::from_angle(0.5 * sweep).rotate(start);
        (body.from_unit_frame(middle), node)
    }

    /// Among the pores created in this update, the current host and the previous hosts of
    /// the clusters and floaters this update changed ([`Self::extend_nearby_pool`]),
    /// the innermost whose walk winds around `point`: a floater or cluster that has not
    /// crossed a boundary lies in one of these. Its old host, if retired, was re-traced
    /// into created faces; a particle or cluster that broke away from a floating cluster,
    /// or a cluster that two floaters formed, lies in the pore that held them, which the
    /// change did not retire. (Without those hosts each such event cost a search over
    /// every pore: about once per step at 40,000 discs.)
    /// Candidates are filtered by bounding box and tested from the smallest up, so the
    /// largest — typically a big pore with a long walk — is tested last and only when no
    /// other one holds the point. `None` sends the caller to the search over every pore.
    fn locate_nearby(&mut self, point: DVec2, skip: u32, current: u32) -> Option<u32> {
        self.extend_nearby_pool();
        let mut candidates = std::mem::take(&mut self.scratch.candidates);
        candidates.clear();
        for c in &self.scratch.nearby_pool {
            if c.face != skip && bbox_holds(&c.bbox, point) {
                candidates.push((c.size, c.face));
            }
        }
        let generation = self.scratch.generation;
        if current != NONE
            && current != skip
            && self.faces.live[current as usize]
            && self.faces.class[current as usize] == FaceClass::Pore
            && self.scratch.nearby_pool_in[current as usize] != generation
        {
            self.ensure_bbox(current);
            if self.in_bbox(current, point) {
                candidates.push((self.faces.polygon_area[current as usize].abs(), current));
            }
        }
        candidates.sort_unstable_by(|a, b| a.0.total_cmp(&b.0).then(a.1.cmp(&b.1)));
        let found = candidates
            .iter()
            .find(|c| self.winding_number(c.1, point) != 0)
            .map(|c| c.1);
        self.scratch.candidates = candidates;
        found
    }

    /// Brings this update's pool of nearby candidates ([`Self::locate_nearby`]) up to
    /// date: on the first call the pores created in the update and the previous hosts of
    /// the floating clusters (holes) it retired; on every call the previous hosts of the
    /// floaters changed since the last one (the list grows as floaters are located). The
    /// pool is a set (one entry per face, with its box and size), so each member's search
    /// scans one contiguous array instead of gathering the same faces again.
    fn extend_nearby_pool(&mut self) {
        let generation = self.scratch.generation;
        if self.scratch.nearby_pool_built != generation {
            self.prepare_nearby();
            self.scratch.nearby_pool.clear();
            self.scratch.nearby_hints_seen = 0;
            self.scratch.nearby_pool_built = generation;
            let n_slots = self.faces.n_slots();
            if self.scratch.nearby_pool_in.len() < n_slots {
                self.scratch.nearby_pool_in.resize(n_slots, 0);
            }
            for i in 0..self.scratch.created.len() {
                let f = self.scratch.created[i];
                self.add_to_nearby_pool(f);
            }
            for i in 0..self.scratch.retired.len() {
                let f = self.scratch.retired[i] as usize;
                if self.faces.class[f] == FaceClass::Hole {
                    let host = self.faces.host[f];
                    self.add_to_nearby_pool(host);
                }
            }
        }
        while self.scratch.nearby_hints_seen < self.scratch.floater_changes.len() {
            let former_host = self.scratch.floater_changes[self.scratch.nearby_hints_seen].1;
            self.scratch.nearby_hints_seen += 1;
            self.add_to_nearby_pool(former_host);
        }
    }

    /// Adds live pore `f` to the nearby pool unless it is there already.
    fn add_to_nearby_pool(&mut self, f: u32) {
        if f == NONE
            || !self.faces.live[f as usize]
            || self.faces.class[f as usize] != FaceClass::Pore
        {
            return;
        }
        let generation = self.scratch.generation;
        if self.scratch.nearby_pool_in[f as usize] == generation {
            return;
        }
        self.scratch.nearby_pool_in[f as usize] = generation;
        self.ensure_bbox(f);
        self.scratch.nearby_pool.push(NearbyCandidate {
            bbox: self.faces.bbox[f as usize],
            size: self.faces.polygon_area[f as usize].abs(),
            face: f,
        });
    }

    /// Host of floater `p`: nearby first (update), then every pore.
    fn locate_floater(&mut self, p: u32, nearby: bool) -> Result<u32, PoreError> {
        let point = self.particles[p as usize].centre();
        if nearby && let Some(f) = self.locate_nearby(point, NONE, self.floater_host[p as usize]) {
            self.check_not_enclosed(p, f)?;
            return Ok(f);
        }
        self.scratch.full_searches += u64::from(nearby);
        self.prepare_locate();
        let host = self.locate(point, NONE).ok_or(PoreError::Unlocated {
            body: self.space.body_of(p),
        })?;
        self.check_not_enclosed(p, host)?;
        Ok(host)
    }

    /// A floater whose centre is inside a particle of its host's boundary lies inside that
    /// particle, not in the pore (its outline crosses no other, so it has no contacts):
    /// the pore construction is not defined there, and its area would go negative.
    fn check_not_enclosed(&self, p: u32, host: u32) -> Result<(), PoreError> {
        let point = self.particles[p as usize].centre();
        let (_, tails, _) = self.faces.walk_tails_points(host);
        for &node in tails {
            if !self.space.is_segment(node)
                && node != p
                && may_contain_then_contains(&self.particles[node as usize], point)
            {
                return Err(PoreError::Unlocated {
                    body: self.space.body_of(p),
                });
            }
        }
        Ok(())
    }

    /// A floater or floating cluster wholly inside another floater, or inside a particle
    /// of another floating cluster, crosses no outline and shares its host pore with the
    /// body around it, so locating it by a point cannot tell: its area would be taken
    /// from the pore twice. Checked among the members of each host only (floaters by
    /// their centre, clusters by their query point, which lies on their own outline)
    /// against the other floaters and the outer-walk particles of the other clusters.
    /// Quadratic in the members of each host (a host with a single member is skipped);
    /// a pair farther apart than the outer body's circumscribed circle costs one distance.
    pub(crate) fn check_members_not_nested(&mut self) -> Result<(), PoreError> {
        let n_floaters = self.floaters.len();
        let n_members = n_floaters + self.holes.len();
        if n_members < 2 {
            return Ok(());
        }
        let mut head = std::mem::take(&mut self.scratch.nest_head);
        let mut head_stamp = std::mem::take(&mut self.scratch.nest_head_stamp);
        let mut next = std::mem::take(&mut self.scratch.nest_next);
        let n_slots = self.faces.n_slots();
        head.resize(n_slots, NONE);
        head_stamp.resize(n_slots, 0);
        self.scratch.nest_stamp = self.scratch.nest_stamp.wrapping_add(1);
        if self.scratch.nest_stamp == 0 {
            head_stamp.iter_mut().for_each(|s| *s = 0);
            self.scratch.nest_stamp = 1;
        }
        let stamp = self.scratch.nest_stamp;
        let host_of = |net: &Self, member: usize| {
            if member < n_floaters {
                net.floater_host[net.floaters[member] as usize]
            } else {
                net.faces.host[net.holes[member - n_floaters] as usize]
            }
        };
        next.clear();
        next.resize(n_members, NONE);
        for (member, next_member) in next.iter_mut().enumerate() {
            let host = host_of(self, member);
            if host == NONE {
                continue;
            }
            if head_stamp[host as usize] != stamp {
                head_stamp[host as usize] = stamp;
                head[host as usize] = NONE;
            }
            *next_member = head[host as usize];
            head[host as usize] = member as u32;
        }
        let mut result = Ok(());
        'members: for member in 0..n_members {
            let host = host_of(self, member);
            if host == NONE || (head[host as usize] == member as u32 && next[member] == NONE) {
                continue;
            }
            let (point, particle) = if member < n_floaters {
                let p = self.floaters[member];
                (self.particles[p as usize].centre(), p)
            } else {
                self.hole_query_point(self.holes[member - n_floaters])
            };
            let mut other = head[host as usize];
            while other != NONE {
                let o = other as usize;
                let inside = if o == member {
                    false
                } else if o < n_floaters {
                    may_contain_then_contains(&self.particles[self.floaters[o] as usize], point)
                } else {
                    let (_, tails, _) = self.faces.walk_tails_points(self.holes[o - n_floaters]);
                    tails.iter().any(|&node| {
                        !self.space.is_segment(node)
                            && may_contain_then_contains(&self.particles[node as usize], point)
                    })
                };
                if inside {
                    result = Err(PoreError::Unlocated {
                        body: self.space.body_of(particle),
                    });
                    break 'members;
                }
                other = next[o];
            }
        }
        self.scratch.nest_head = head;
        self.scratch.nest_head_stamp = head_stamp;
        self.scratch.nest_next = next;
        result
    }

    /// Check again that no floater or floating cluster lies inside another floater, or
    /// inside a particle of another cluster, held by the same pore — the check
    /// [`PoreNetwork::build`] and [`PoreNetwork::update`] run after locating them. For
    /// benchmarks, and for a network restored from a checkpoint.
    ///
    /// # Errors
    /// [`PoreError::Unlocated`] naming a particle of the nested member.
    pub fn check_nesting(&mut self) -> Result<(), PoreError> {
        self.check_members_not_nested()
    }

    /// Host of hole `hole`: nearby first (update), then every pore.
    fn locate_hole(&mut self, hole: u32, nearby: bool) -> Result<u32, PoreError> {
        let (point, particle) = self.hole_query_point(hole);
        if nearby && let Some(f) = self.locate_nearby(point, hole, self.faces.host[hole as usize]) {
            return Ok(f);
        }
        self.scratch.full_searches += u64::from(nearby);
        self.prepare_locate();
        self.locate(point, hole).ok_or(PoreError::Unlocated {
            body: self.space.body_of(particle),
        })
    }

    /// Find every floater and hole and its host (build).
    pub(crate) fn locate_all(&mut self) -> Result<(), PoreError> {
        self.floaters.clear();
        for p in 0..self.space.n_particles {
            if self.rotation[p as usize].is_empty() {
                self.floater_position[p as usize] = self.floaters.len() as u32;
                self.floaters.push(p);
            } else {
                self.floater_position[p as usize] = NONE;
            }
        }
        for i in 0..self.floaters.len() {
            let p = self.floaters[i];
            self.floater_host[p as usize] = self.locate_floater(p, false)?;
        }
        self.holes.clear();
        for f in 0..self.faces.n_slots() {
            if self.faces.live[f] && self.faces.class[f] == FaceClass::Hole {
                self.holes.push(f as u32);
            }
        }
        for i in 0..self.holes.len() {
            let h = self.holes[i];
            self.faces.host[h as usize] = self.locate_hole(h, false)?;
        }
        Ok(())
    }

    fn add_floater(&mut self, p: u32) {
        self.floater_position[p as usize] = self.floaters.len() as u32;
        self.floaters.push(p);
        self.floater_host[p as usize] = NONE;
    }

    fn remove_floater(&mut self, p: u32) {
        let position = self.floater_position[p as usize] as usize;
        self.floaters.swap_remove(position);
        if position < self.floaters.len() {
            let moved = self.floaters[position];
            self.floater_position[moved as usize] = position as u32;
        }
        self.floater_position[p as usize] = NONE;
    }

    /// Bring floaters and holes up to date after re-tracing (update).
    pub(crate) fn update_floaters_and_holes(&mut self, generation: u32) -> Result<(), PoreError> {
        // Floaters that started or stopped floating.
        for i in 0..self.scratch.touched.len() {
            let p = self.scratch.touched[i];
            if self.space.is_segment(p) {
                continue;
            }
            let floating = self.rotation[p as usize].is_empty();
            let listed = self.floater_position[p as usize] != NONE;
            if floating && !listed {
                self.add_floater(p);
            } else if !floating && listed {
                let old = self.floater_host[p as usize];
                self.scratch.floater_changes.push((p, old, NONE));
                self.floater_host[p as usize] = NONE;
                self.remove_floater(p);
            }
        }
        // Holes: drop retired ones, add created ones.
        let faces = &self.faces;
        self.holes.retain(|&h| faces.live[h as usize]);
        for i in 0..self.scratch.created.len() {
            let f = self.scratch.created[i];
            if self.faces.class[f as usize] == FaceClass::Hole {
                self.holes.push(f);
            }
        }
        // Hosts whose members must be located again: retired faces, and hosts of retired
        // holes (`dirty_in`), then hosts receiving a new hole (`gained_in`).
        let n_slots = self.faces.n_slots();
        self.scratch.dirty_in.resize(n_slots, 0);
        self.scratch.gained_in.resize(n_slots, 0);
        for i in 0..self.scratch.retired.len() {
            let f = self.scratch.retired[i] as usize;
            self.scratch.dirty_in[f] = generation;
            if self.faces.class[f] == FaceClass::Hole {
                let host = self.faces.host[f];
                if host != NONE {
                    self.scratch.dirty_in[host as usize] = generation;
                }
            }
        }
        let needs_host = |net: &PoreNetwork, host: u32| {
            host == NONE
                || !net.faces.live[host as usize]
                || net.faces.class[host as usize] != FaceClass::Pore
                || net.scratch.dirty_in[host as usize] == generation
        };
        // Pass 1.
        for i in 0..self.floaters.len() {
            let p = self.floaters[i];
            let old = self.floater_host[p as usize];
            if needs_host(self, old) {
                let new = self.locate_floater(p, true)?;
                self.set_floater_host(p, old, new);
            }
        }
        for i in 0..self.holes.len() {
            let h = self.holes[i];
            let old = self.faces.host[h as usize];
            if needs_host(self, old) {
                let new = self.locate_hole(h, true)?;
                self.set_hole_host(h, old, new, generation);
                if self.faces.created_in[h as usize] == generation {
                    self.scratch.gained_in[new as usize] = generation;
                }
            }
        }
        // Pass 2: members of hosts that gained a new cluster may now lie inside it.
        for i in 0..self.floaters.len() {
            let p = self.floaters[i];
            let old = self.floater_host[p as usize];
            if self.scratch.gained_in[old as usize] == generation {
                let new = self.locate_floater(p, true)?;
                self.set_floater_host(p, old, new);
            }
        }
        for i in 0..self.holes.len() {
            let h = self.holes[i];
            let old = self.faces.host[h as usize];
            if self.faces.created_in[h as usize] != generation
                && self.scratch.gained_in[old as usize] == generation
            {
                let new = self.locate_hole(h, true)?;
                self.set_hole_host(h, old, new, generation);
            }
        }
        Ok(())
    }

    fn set_floater_host(&mut self, p: u32, old: u32, new: u32) {
        if old != new {
            // `old` is the previous step's host unless this floater was already moved in
            // this update (pass 2 after pass 1): then amend its change record.
            if let Some(record) = self
                .scratch
                .floater_changes
                .iter_mut()
                .find(|record| record.0 == p)
            {
                record.2 = new;
            } else {
                self.scratch.floater_changes.push((p, old, new));
            }
        }
        self.floater_host[p as usize] = new;
    }

    fn set_hole_host(&mut self, h: u32, old: u32, new: u32, generation: u32) {
        if old != new && self.faces.created_in[h as usize] != generation {
            if let Some(record) = self
                .scratch
                .hole_changes
                .iter_mut()
                .find(|record| record.0 == h)
            {
                record.2 = new;
            } else {
                self.scratch.hole_changes.push((h, old, new));
            }
        }
        self.faces.host[h as usize] = new;
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::Body;

    /// A square ring cut in two pores by a chain of discs from the bottom segment to the
    /// top one, and three floaters in the right-hand pore at the given centres.
    fn split_box(floaters: [DVec2; 3]) -> (Vec<Ellipse>, Vec<DVec2>, Vec<[Body; 2]>) {
        let ring = vec![
            DVec2::new(-3.0, -3.0),
            DVec2::new(3.0, -3.0),
            DVec2::new(3.0, 3.0),
            DVec2::new(-3.0, 3.0),
        ];
        let mut particles = Vec::new();
        let mut contacts = Vec::new();
        let links = 8;
        for k in 0..links {
            let y = -2.7 + 5.4 * k as f64 / (links - 1) as f64;
            particles.push(Ellipse::disc(DVec2::new(-1.5, y), 0.4).unwrap());
            if k > 0 {
                contacts.push([Body::particle(k - 1), Body::particle(k)]);
            }
        }
        contacts.push([Body::particle(0), Body::segment(0)]);
        contacts.push([Body::particle(links - 1), Body::segment(2)]);
        for centre in floaters {
            particles.push(Ellipse::disc(centre, 0.4).unwrap());
        }
        (particles, ring, contacts)
    }

    /// Floaters (particle, pore area bits) and holes (walk length, pore area bits).
    type Members = (Vec<(u32, u64)>, Vec<(usize, u64)>);

    /// Every floater's and hole's pore, sorted (pore numbers are the network's own, so
    /// they are compared through the pores' areas, which are exact).
    fn members(net: &PoreNetwork) -> Members {
        let area = |pore: u32| net.pore_areas()[pore as usize].to_bits();
        let mut floaters: Vec<_> = net.floaters().map(|(p, pore)| (p, area(pore))).collect();
        let mut holes: Vec<_> = net
            .holes()
            .map(|(face, pore)| (face.len(), area(pore)))
            .collect();
        floaters.sort_unstable();
        holes.sort_unstable();
        (floaters, holes)
    }

    #[test]
    fn floaters_joining_into_clusters_and_clusters_breaking_up_are_located_without_a_full_search() {
        // Floaters 8, 9, 10 in the right-hand pore: 8 and 9 touch (a new cluster from two
        // floaters), 10 joins it (a cluster retired, a bigger one created), 8 leaves (a
        // floater out of a cluster), then 9 and 10 part (a cluster into two floaters).
        let (left, right, top) = (
            DVec2::new(0.4, 0.0),
            DVec2::new(1.4, 0.0),
            DVec2::new(1.4, 1.4),
        );
        let steps = [
            [left, right, top],
            [DVec2::new(0.63, 0.0), right, top],
            [DVec2::new(0.63, 0.0), right, DVec2::new(1.4, 0.77)],
            [DVec2::new(0.5, 0.0), right, DVec2::new(1.4, 0.77)],
            [DVec2::new(0.5, 0.0), right, DVec2::new(1.4, 0.9)],
        ];
        let contacts_at = |floaters: [DVec2; 3]| {
            let (particles, ring, mut contacts) = split_box(floaters);
            for a in 8..11 {
                for b in a + 1..11 {
                    let (p, q) = (&particles[a], &particles[b]);
                    if p.centre().distance(q.centre()) < p.a() + q.a() {
                        contacts.push([Body::particle(a), Body::particle(b)]);
                    }
                }
            }
            (particles, ring, contacts)
        };
        let (particles, ring, contacts) = contacts_at(steps[0]);
        let mut net = PoreNetwork::build(&particles, &ring, &contacts).unwrap();
        assert_eq!((net.n_pores(), net.floaters().len()), (2, 3));
        let mut previous = contacts;
        let expected_holes = [0, 1, 1, 1, 0];
        let expected_floaters = [3, 1, 0, 1, 3];
        for (k, floaters) in steps.iter().enumerate().skip(1) {
            let (particles, ring, contacts) = contacts_at(*floaters);
            let appeared: Vec<_> = contacts
                .iter()
                .filter(|c| !previous.contains(c))
                .copied()
                .collect();
            let vanished: Vec<_> = previous
                .iter()
                .filter(|c| !contacts.contains(c))
                .copied()
                .collect();
            assert_eq!(appeared.len() + vanished.len(), 1, "step {k}");
            net.update(&particles, &ring, &appeared, &vanished).unwrap();
            assert_eq!(net.scratch.full_searches, 0, "step {k}");
            let full = PoreNetwork::build(&particles, &ring, &contacts).unwrap();
            assert_eq!(members(&net), members(&full), "step {k}");
            assert_eq!(net.holes().len(), expected_holes[k], "step {k}");
            assert_eq!(net.floaters().len(), expected_floaters[k], "step {k}");
            // Every member is in the right-hand pore, the one without the chain's left side.
            let right_pore = net.pores().position(|p| p.centroid().x > -1.5).unwrap() as u32;
            assert!(net.floaters().all(|(_, pore)| pore == right_pore));
            assert!(net.holes().all(|(_, pore)| pore == right_pore));
            previous = contacts;
        }
    }

    #[test]
    fn the_circumscribed_circle_shortcut_answers_as_contains_near_every_boundary() {
        let disc = Ellipse::disc(DVec2::new(1e3, -2e3), 0.37).unwrap();
        let ellipse = Ellipse::new(DVec2::new(-0.5, 4.0), 0.7, 1.5, 0.6).unwrap();
        let (mut inside, mut outside) = (0, 0);
        for body in [disc, ellipse] {
            for i in 0..360 {
                let direction = DVec2::from_angle(i as f64 * std::f64::consts::TAU / 360.0);
                // Points about the outline, about the circumscribed circle (radius a) and
                // far away, each nudged by relative steps from 1e-16 to 1e-6.
                let outline = body.outline_point(i as f64 * 0.0174);
                for k in -10_i32..=10 {
                    let nudge = if k == 0 {
                        0.0
                    } else {
                        (k as f64).signum() * 10f64.powi(-16 + k.abs())
                    };
                    for point in [
                        body.centre() + (outline - body.centre()) * (1.0 + nudge),
                        body.centre() + direction * body.a() * (1.0 + nudge),
                        body.centre() + direction * 3.0 * body.a() * (1.0 + nudge),
                    ] {
                        let expected = body.contains(point);
                        assert_eq!(may_contain_then_contains(&body, point), expected);
                        if expected {
                            inside += 1;
                        } else {
                            outside += 1;
                        }
                    }
                }
            }
        }
        assert!(
            inside > 1000 && outside > 1000,
            "{inside} inside, {outside} outside"
        );
    }
}
