//! The half-edge contact graph: edges, the rotation system and face tracing.
//!
//! Edge `e` owns half-edges `2e` and `2e + 1` (twins differ in the last bit). A hinge is
//! edge `k` for `k < n_segments`, running segment `k` → segment `k + 1`; a contact runs
//! from the lower node to the higher one (the particle first for a particle–segment
//! contact). Faces are traced with the face on the left:
//! `next(u→v) = v→w` with `w` the predecessor of `u` in `v`'s counter-clockwise order.
//!
//! Rotation keys (SPEC §4 and the test-vector conventions): about a particle, the
//! eccentric anomaly of the middle of the lens arc (the arc of its outline inside the
//! neighbour, counter-clockwise from X(v→u) to X(u→v)); about segment `k`, first the
//! hinge to segment `k + 1`, then contacts by decreasing position of the middle of the
//! clipped chord, then the hinge to segment `k − 1`.

use std::f64::consts::{PI, TAU};

use crate::PoreError;
use crate::body::NONE;
use crate::network::PoreNetwork;

impl PoreNetwork {
    /// Add edge `u → v` (a hinge or a normalised contact) and append its half-edges to
    /// both rotations (unsorted). Returns the edge index.
    pub(crate) fn add_edge(&mut self, u: u32, v: u32) -> u32 {
        let e = match self.free_edges.pop() {
            Some(e) => e,
            None => {
                let e = self.edge_live.len() as u32;
                self.edge_live.push(false);
                for _ in 0..2 {
                    self.he_to.push(NONE);
                    self.he_slot.push(NONE);
                    self.he_face.push(NONE);
                    self.scratch.he_stamp.push(0);
                    self.scratch.he_old_face.push(NONE);
                }
                e
            }
        };
        let (a, b) = (2 * e as usize, 2 * e as usize + 1);
        self.edge_live[e as usize] = true;
        self.he_to[a] = v;
        self.he_to[b] = u;
        self.he_face[a] = NONE;
        self.he_face[b] = NONE;
        self.he_slot[a] = self.rotation[u as usize].len() as u32;
        self.rotation[u as usize].push(a as u32);
        self.he_slot[b] = self.rotation[v as usize].len() as u32;
        self.rotation[v as usize].push(b as u32);
        if !(self.space.is_segment(u) && self.space.is_segment(v)) {
            self.n_contacts += 1;
        }
        e
    }

    /// Take edge `e` out of the graph (its half-edges keep their endpoints until the end
    /// of the update, for the previous step's arcs).
    pub(crate) fn remove_edge(&mut self, e: u32) {
        self.edge_live[e as usize] = false;
        for h in [2 * e, 2 * e + 1] {
            let from = self.he_to[(h ^ 1) as usize] as usize;
            if let Some(position) = self.rotation[from].iter().position(|&x| x == h) {
                self.rotation[from].remove(position);
            }
        }
        self.n_contacts -= 1;
    }

    /// The live edge between nodes `u` and `v`, if any.
    pub(crate) fn find_edge(&self, u: u32, v: u32) -> Option<u32> {
        let (a, b) = if self.rotation[u as usize].len() <= self.rotation[v as usize].len() {
            (u, v)
        } else {
            (v, u)
        };
        self.rotation[a as usize]
            .iter()
            .find(|&&h| self.he_to[h as usize] == b)
            .map(|&h| h / 2)
    }

    #[inline]
    pub(crate) fn tail_node(&self, h: u32) -> u32 {
        self.he_to[(h ^ 1) as usize]
    }

    /// The next half-edge of the face on the left of `h`.
    #[inline]
    pub(crate) fn next_half_edge(&self, h: u32) -> u32 {
        let v = self.he_to[h as usize] as usize;
        let rotation = &self.rotation[v];
        let slot = self.he_slot[(h ^ 1) as usize] as usize;
        let deg = rotation.len();
        rotation[if slot == 0 { deg - 1 } else { slot - 1 }]
    }

    /// Rotation key of half-edge `h` about its tail node (see the module docs), from the
    /// crossing points `x_out` = X(h) and `x_in` = X(twin of h) at the current poses.
    fn rotation_key(&self, node: u32, h: u32, x_out: glam::DVec2, x_in: glam::DVec2) -> f64 {
        let space = self.space;
        let to = self.he_to[h as usize];
        if space.is_segment(node) {
            let k = space.segment_of(node);
            let n_s = space.n_segments;
            if space.is_segment(to) {
                let next = space.segment_node((k + 1) % n_s);
                return if to == next {
                    f64::NEG_INFINITY
                } else {
                    f64::INFINITY
                };
            }
            let (p0, p1) = self.segment_ends(k);
            let middle = 0.5 * (x_out + x_in);
            return -(middle - p0).dot(p1 - p0);
        }
        let body = &self.particles[node as usize];
        let t_in = body.anomaly_of(x_in);
        let t_out = body.anomaly_of(x_out);
        let span = (t_out - t_in).rem_euclid(TAU);
        let mut key = t_in + 0.5 * span;
        if key > PI {
            key -= TAU;
        }
        key
    }

    /// Sort `node`'s rotation counter-clockwise by the current geometry and renumber the
    /// slots. The crossing points of the node's contacts are computed here, not read
    /// from the face pool: the faces through a node whose rotation changes are traced
    /// again only after it is sorted.
    ///
    /// # Errors
    /// The crossing errors of [`PoreNetwork::edge_crossings`], for the first of the node's
    /// contacts in rotation order that has one; the rotation is then unchanged.
    pub(crate) fn sort_rotation(&mut self, node: u32) -> Result<(), PoreError> {
        let mut keys = std::mem::take(&mut self.scratch.sort_keys);
        keys.clear();
        for &h in &self.rotation[node as usize] {
            let points = match self.edge_crossings((h / 2) as usize) {
                Ok(points) => points,
                Err(error) => {
                    self.scratch.sort_keys = keys;
                    return Err(error);
                }
            };
            let (x_out, x_in) = (points[(h & 1) as usize], points[((h & 1) ^ 1) as usize]);
            keys.push((
                self.rotation_key(node, h, x_out, x_in),
                self.he_to[h as usize],
                h,
            ));
        }
        keys.sort_unstable_by(|a, b| a.0.total_cmp(&b.0).then(a.1.cmp(&b.1)));
        let rotation = &mut self.rotation[node as usize];
        for (slot, &(_, _, h)) in keys.iter().enumerate() {
            rotation[slot] = h;
            self.he_slot[h as usize] = slot as u32;
        }
        self.scratch.sort_keys = keys;
        Ok(())
    }

    /// Walk the face of `start` into `scratch.walk`, bounded by the number of half-edges.
    fn walk_from(&mut self, start: u32) -> Result<(), PoreError> {
        let bound = self.he_to.len() + 1;
        let mut walk = std::mem::take(&mut self.scratch.walk);
        walk.clear();
        let mut h = start;
        loop {
            walk.push(h);
            h = self.next_half_edge(h);
            if h == start {
                break;
            }
            if walk.len() > bound {
                self.scratch.walk = walk;
                return Err(PoreError::TracingFailed {
                    from: self.space.body_of(self.tail_node(start)),
                    to: self.space.body_of(self.he_to[start as usize]),
                    bound,
                });
            }
        }
        self.scratch.walk = walk;
        Ok(())
    }

    /// Trace every face of the graph (build).
    pub(crate) fn trace_all(&mut self) -> Result<(), PoreError> {
        for h in 0..self.he_to.len() as u32 {
            if !self.edge_live[(h / 2) as usize] || self.he_face[h as usize] != NONE {
                continue;
            }
            self.walk_from(h)?;
            let walk = std::mem::take(&mut self.scratch.walk);
            let f = self.faces.allocate(&walk, &self.he_to);
            for &g in &walk {
                self.he_face[g as usize] = f;
            }
            self.scratch.walk = walk;
        }
        self.exterior = self.he_face[1];
        Ok(())
    }

    /// Trace the faces through the queued half-edges (retired faces' and new ones). A
    /// walk identical to a retired face revives that face (same slot, same identity);
    /// any other walk becomes a created face.
    pub(crate) fn retrace(&mut self, generation: u32) -> Result<(), PoreError> {
        let retrace = std::mem::take(&mut self.scratch.retrace);
        self.scratch.revived.clear();
        for &h in &retrace {
            self.he_face[h as usize] = NONE;
        }
        let mut result = Ok(());
        for &h in &retrace {
            if !self.edge_live[(h / 2) as usize] || self.he_face[h as usize] != NONE {
                continue;
            }
            if let Err(e) = self.walk_from(h) {
                result = Err(e);
                break;
            }
            let walk = std::mem::take(&mut self.scratch.walk);
            let mut consistent = true;
            let old = self.scratch.he_old_face[walk[0] as usize];
            let mut identical = old != NONE && self.faces.len[old as usize] as usize == walk.len();
            for &g in &walk {
                if self.scratch.he_stamp[g as usize] != generation {
                    consistent = false;
                }
                if self.scratch.he_old_face[g as usize] != old {
                    identical = false;
                }
            }
            if !consistent {
                self.scratch.walk = walk;
                result = Err(PoreError::TracingFailed {
                    from: self.space.body_of(self.tail_node(h)),
                    to: self.space.body_of(self.he_to[h as usize]),
                    bound: self.he_to.len(),
                });
                break;
            }
            let f = if identical {
                self.faces.live[old as usize] = true;
                self.scratch.revived.push(old);
                old
            } else {
                let f = self.faces.allocate(&walk, &self.he_to);
                self.faces.created_in[f as usize] = generation;
                self.scratch.created.push(f);
                f
            };
            for &g in &walk {
                self.he_face[g as usize] = f;
            }
            self.scratch.walk = walk;
        }
        self.scratch.retrace = retrace;
        result?;
        let faces = &self.faces;
        self.scratch.retired.retain(|&f| !faces.live[f as usize]);
        self.exterior = self.he_face[1];
        Ok(())
    }

    /// Copy the revived faces' crossing points of the previous step out of their pool
    /// entries, which the next crossing pass overwrites (a revived face keeps its slot and
    /// its walk's place in the pool). A retired face's entries need no copy: no live walk
    /// points at them until the update releases the face.
    pub(crate) fn keep_revived_points(&mut self) {
        let mut points = std::mem::take(&mut self.scratch.revived_points);
        points.clear();
        for &f in &self.scratch.revived {
            points.extend_from_slice(self.faces.walk_tails_points(f).2);
        }
        self.scratch.revived_points = points;
    }
}
