//! Geometry of the graph at the current poses: crossing points of every contact, and the
//! exact area, centre-polygon centroid and class of every face.
//!
//! Area of a walk h₀ h₁ … (SPEC §4): the shoelace area of the polygon
//! c₀, X(h₀), c₁, X(h₁), … through the particle centres and the pore-side crossing points
//! — a segment contributes its crossing points only, which is the same polygon as using
//! any point of its line as its "centre" — minus, for every visit of a particle, the
//! sector swept clockwise about its centre from the entry point X(h_{k−1}) to the exit
//! point X(h_k), taken in [0, 2π) and zero when the two are the same point. Elliptical
//! sectors are `(ab/2)·Δt` in the eccentric anomaly.
//!
//! The shoelace sum runs about a local origin (the walk's last crossing point), which
//! keeps full relative precision for small pores far from the origin and makes a null
//! face — all crossing points the same ring vertex, bit for bit — exactly zero.
//!
//! Triple overlaps are detected here at no extra cost: around a particle the exposed
//! arcs and the lens arcs tile the outline once, so the swept angles of its visits sum
//! to less than 2π unless two lenses overlap (a crossing point inside a third body); on
//! a segment the exposed interval between two contacts must not be negative.

use std::f64::consts::TAU;

use glam::DVec2;
use poredem_geometry::{Ellipse, crossings, segment_crossings};

use crate::PoreError;
use crate::network::{FaceClass, PoreNetwork};

/// Clockwise angle about `body`'s centre from outline point `entry` to outline point
/// `exit`, in [0, 2π), measured in the eccentric anomaly (the unit-circle frame).
#[inline]
pub(crate) fn clockwise_sweep(body: &Ellipse, entry: DVec2, exit: DVec2) -> f64 {
    let (ve, vx) = if body.a() == body.b() {
        (entry - body.centre(), exit - body.centre())
    } else {
        (body.to_unit_frame(entry), body.to_unit_frame(exit))
    };
    let angle = vx.perp_dot(ve).atan2(vx.dot(ve));
    if angle < 0.0 { angle + TAU } else { angle }
}

/// What one pass over a walk measures.
#[derive(Clone, Copy, Debug)]
pub(crate) struct WalkMeasure {
    pub walk_area: f64,
    pub polygon_area: f64,
    pub centroid: DVec2,
    pub bbox: [f64; 4],
    pub all_same: bool,
    pub has_segment: bool,
    pub first_particle_area: f64,
}

impl PoreNetwork {
    /// End vertices of ring segment `k`, bit for bit the ring's vertices.
    #[inline]
    pub(crate) fn segment_ends(&self, k: u32) -> (DVec2, DVec2) {
        let n = self.ring.len();
        (self.ring[k as usize], self.ring[(k as usize + 1) % n])
    }

    /// Crossing points X(h) of every live half-edge at the current poses.
    pub(crate) fn compute_crossings(&mut self) -> Result<(), PoreError> {
        let space = self.space;
        for e in 0..self.edge_live.len() {
            if !self.edge_live[e] {
                continue;
            }
            let (u, v) = (self.he_to[2 * e + 1], self.he_to[2 * e]);
            if space.is_segment(u) {
                // Hinge segment k → segment k + 1: their shared vertex, p0 of segment k + 1.
                let vertex = self.ring[space.segment_of(v) as usize];
                self.cross[2 * e] = vertex;
                self.cross[2 * e + 1] = vertex;
                continue;
            }
            let body = &self.particles[u as usize];
            if space.is_segment(v) {
                let k = space.segment_of(v);
                let (p0, p1) = self.segment_ends(k);
                let Some(x) = segment_crossings(p0, p1, body) else {
                    return Err(PoreError::NoOverlap {
                        a: space.body_of(u),
                        b: space.body_of(v),
                    });
                };
                self.cross[2 * e] = x.body_to_segment;
                self.cross[2 * e + 1] = x.segment_to_body;
                if x.covers_p0 || x.covers_p1 {
                    self.check_vertex_contacts(u, k, x.covers_p0, x.covers_p1)?;
                }
            } else {
                let Some(x) = crossings(body, &self.particles[v as usize]) else {
                    return Err(PoreError::NoOverlap {
                        a: space.body_of(u),
                        b: space.body_of(v),
                    });
                };
                self.cross[2 * e] = x.a_to_b;
                self.cross[2 * e + 1] = x.b_to_a;
            }
        }
        Ok(())
    }

    /// A particle covering an end vertex of segment `k` must touch the adjoining segment.
    fn check_vertex_contacts(
        &self,
        particle: u32,
        k: u32,
        covers_p0: bool,
        covers_p1: bool,
    ) -> Result<(), PoreError> {
        let space = self.space;
        let n_s = space.n_segments;
        for (covers, other) in [(covers_p0, (k + n_s - 1) % n_s), (covers_p1, (k + 1) % n_s)] {
            if covers
                && self
                    .find_edge(particle, space.segment_node(other))
                    .is_none()
            {
                return Err(PoreError::MissingVertexContact {
                    particle: space.body_of(particle),
                    segment: space.body_of(space.segment_node(k)),
                    missing: space.body_of(space.segment_node(other)),
                });
            }
        }
        Ok(())
    }

    /// Measure one walk; adds each particle visit's sweep to `node_sweep` and checks
    /// segment visits for overlapping chords (skipped for the exterior).
    pub(crate) fn measure_walk(
        &self,
        walk: &[u32],
        node_sweep: &mut [f64],
        is_exterior: bool,
    ) -> Result<WalkMeasure, PoreError> {
        let space = self.space;
        let n = walk.len();
        let origin = self.cross[walk[n - 1] as usize];
        let mut entry = origin;
        let mut previous = DVec2::ZERO;
        let mut twice_area = 0.0;
        let (mut mx, mut my) = (0.0, 0.0);
        let mut sectors = 0.0;
        let mut all_same = true;
        let mut has_segment = false;
        let mut first_particle_area = 0.0;
        let mut lo = origin;
        let mut hi = origin;
        let mut edge = |p: DVec2, q: DVec2| {
            let c = p.perp_dot(q);
            twice_area += c;
            mx += (p.x + q.x) * c;
            my += (p.y + q.y) * c;
        };
        for (i, &h) in walk.iter().enumerate() {
            let node = self.he_to[(h ^ 1) as usize];
            let exit = self.cross[h as usize];
            if exit != origin {
                all_same = false;
            }
            let x = exit - origin;
            if space.is_segment(node) {
                has_segment = true;
                edge(previous, x);
                if !is_exterior {
                    let (p0, p1) = self.segment_ends(space.segment_of(node));
                    let along = p1 - p0;
                    if (exit - entry).dot(along) < -1e-12 * along.length_squared() {
                        let h_in = walk[(i + n - 1) % n];
                        return Err(PoreError::TripleOverlap {
                            a: space.body_of(node),
                            b: space.body_of(self.he_to[(h_in ^ 1) as usize]),
                            c: space.body_of(self.he_to[h as usize]),
                        });
                    }
                }
            } else {
                let body = &self.particles[node as usize];
                let c = body.centre();
                if first_particle_area == 0.0 {
                    first_particle_area = body.area();
                }
                let cl = c - origin;
                edge(previous, cl);
                edge(cl, x);
                lo = lo.min(c);
                hi = hi.max(c);
                if entry != exit {
                    let sweep = clockwise_sweep(body, entry, exit);
                    sectors += 0.5 * body.a() * body.b() * sweep;
                    node_sweep[node as usize] += sweep;
                }
            }
            lo = lo.min(exit);
            hi = hi.max(exit);
            previous = x;
            entry = exit;
        }
        let polygon_area = 0.5 * twice_area;
        let centroid = if twice_area != 0.0 {
            origin + DVec2::new(mx, my) / (3.0 * twice_area)
        } else {
            origin
        };
        Ok(WalkMeasure {
            walk_area: polygon_area - sectors,
            polygon_area,
            centroid,
            bbox: [lo.x, lo.y, hi.x, hi.y],
            all_same,
            has_segment,
            first_particle_area,
        })
    }

    /// Measure every live face and check for triple overlaps.
    pub(crate) fn measure_all_faces(&mut self) -> Result<(), PoreError> {
        let mut node_sweep = std::mem::take(&mut self.scratch.node_sweep);
        node_sweep.clear();
        node_sweep.resize(self.space.n_nodes(), 0.0);
        let mut result = Ok(());
        for f in 0..self.faces.n_slots() {
            if !self.faces.live[f] {
                continue;
            }
            let is_exterior = f as u32 == self.exterior;
            let m = match self.measure_walk(self.faces.walk(f as u32), &mut node_sweep, is_exterior)
            {
                Ok(m) => m,
                Err(e) => {
                    result = Err(e);
                    break;
                }
            };
            let faces = &mut self.faces;
            faces.walk_area[f] = m.walk_area;
            faces.polygon_area[f] = m.polygon_area;
            faces.centroid[f] = m.centroid;
            faces.bbox[f] = m.bbox;
            faces.geometric_class[f] = if is_exterior {
                FaceClass::Exterior
            } else if m.all_same {
                FaceClass::Null
            } else if !m.has_segment && m.walk_area < -0.5 * m.first_particle_area {
                FaceClass::Hole
            } else {
                FaceClass::Pore
            };
        }
        if result.is_ok() {
            for node in 0..self.space.n_particles {
                if node_sweep[node as usize] > TAU + 1e-9 {
                    result = Err(self.triple_overlap_at(node));
                    break;
                }
            }
        }
        self.scratch.node_sweep = node_sweep;
        result
    }

    /// The error naming the particle whose lenses overlap and the two neighbours of the
    /// visit whose exposed arc wrapped round (the largest sweep).
    fn triple_overlap_at(&self, node: u32) -> PoreError {
        let rotation = &self.rotation[node as usize];
        let body = &self.particles[node as usize];
        let deg = rotation.len();
        let mut best = (0usize, -1.0);
        for i in 0..deg {
            let h_out = rotation[i];
            let h_in = rotation[(i + 1) % deg] ^ 1;
            let sweep =
                clockwise_sweep(body, self.cross[h_in as usize], self.cross[h_out as usize]);
            if sweep > best.1 {
                best = (i, sweep);
            }
        }
        let i = best.0;
        PoreError::TripleOverlap {
            a: self.space.body_of(node),
            b: self.space.body_of(self.he_to[rotation[i] as usize]),
            c: self
                .space
                .body_of(self.he_to[rotation[(i + 1) % deg] as usize]),
        }
    }

    /// The class the current geometry gives face `f`.
    #[inline]
    pub(crate) fn classify(&self, f: u32) -> FaceClass {
        self.faces.geometric_class[f as usize]
    }

    /// A surviving face whose class changed (a corner pocket closing into a null face as
    /// its particle comes to cover the ring vertex, or opening again) is re-created in a
    /// new slot, so the transition sees the old face end and a new one begin.
    pub(crate) fn reclassify_survivors(&mut self, generation: u32) {
        let n_slots = self.faces.n_slots();
        for f in 0..n_slots {
            if !self.faces.live[f] || self.faces.created_in[f] == generation {
                continue;
            }
            let class = self.faces.geometric_class[f];
            if class == self.faces.class[f] {
                continue;
            }
            let walk = self.faces.walk(f as u32).to_vec();
            let g = self.faces.allocate(&walk);
            let gi = g as usize;
            self.faces.created_in[gi] = generation;
            self.faces.class[gi] = class;
            self.faces.geometric_class[gi] = class;
            self.faces.walk_area[gi] = self.faces.walk_area[f];
            self.faces.polygon_area[gi] = self.faces.polygon_area[f];
            self.faces.centroid[gi] = self.faces.centroid[f];
            self.faces.bbox[gi] = self.faces.bbox[f];
            self.faces.live[f] = false;
            self.faces.retired_in[f] = generation;
            self.scratch.retired.push(f as u32);
            self.scratch.created.push(g);
            for &h in &walk {
                self.scratch.he_stamp[h as usize] = generation;
                self.scratch.he_old_face[h as usize] = f as u32;
                self.he_face[h as usize] = g;
            }
            if self.exterior == f as u32 {
                self.exterior = g;
            }
        }
    }
}
