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
//! face — all crossing points the same ring vertex, bit for bit — exactly zero. A pocket
//! against the ring within rounding of zero area (its particle's outline through the
//! vertex) is classed null as well.
//!
//! Triple overlaps are detected here at no extra cost: around a particle the exposed
//! arcs and the lens arcs tile the outline once, so the swept angles of its visits sum
//! to less than 2π unless two lenses overlap (a crossing point inside a third body); on
//! a segment the exposed interval between two contacts must not be negative.

use std::f64::consts::TAU;

use glam::DVec2;
use poredem_geometry::{Crossings, Ellipse, contact, crossings, segment_crossings};

use crate::network::{FaceClass, PoreNetwork};

/// A face against the ring whose area is at most this fraction of its first particle's
/// is a pocket at the moment of closing (the particle's outline through a ring vertex):
/// its true area is zero and the computed one rounding, which may be negative. It is
/// classed null (no fluid), as when the particle covers the vertex, so that a pore never
/// has a zero or negative area; its fluid is merged into its neighbour by the transition.
const CLOSING_POCKET_AREA: f64 = 1e-12;
use crate::{MAX_OVERLAP_RATIO, PoreError};

/// Clockwise angle about `body`'s centre from outline point `entry` to outline point
/// `exit`, in [0, 2π), measured in the eccentric anomaly (the unit-circle frame).
///
/// Both points lie on the outline (to rounding). With u (exit) and v (entry) taken from
/// the centre in the unit-circle frame (a disc's own frame, scaled by r), the angle θ
/// from u to v has tan(θ/2) = (u×v)/(r² + u·v) = (r² − u·v)/(u×v), so one arctangent of
/// a well-conditioned argument replaces `atan2`: θ = 2 atan((u×v)/(r² + u·v)) for
/// u·v ≥ 0, and θ = ±π − 2 atan((u×v)/(r² − u·v)) otherwise. The error stays a few ulp
/// everywhere; with the argument reduction folded into the same quotient it costs one
/// division and one short polynomial.
#[inline(always)]
pub(crate) fn clockwise_sweep(body: &Ellipse, entry: DVec2, exit: DVec2) -> f64 {
    let (cross, dot, norm) = if body.a() == body.b() {
        let (ve, vx) = (entry - body.centre(), exit - body.centre());
        (vx.perp_dot(ve), vx.dot(ve), body.a() * body.a())
    } else {
        // Unit-circle frame: body axes scaled by 1/a and 1/b (one sin_cos for both points).
        let (e1, e2) = body.axes();
        let (ve, vx) = (entry - body.centre(), exit - body.centre());
        let to_unit = |v: DVec2| DVec2::new(v.dot(e1) / body.a(), v.dot(e2) / body.b());
        let (ue, ux) = (to_unit(ve), to_unit(vx));
        (ux.perp_dot(ue), ux.dot(ue), 1.0)
    };
    let obtuse = dot < 0.0;
    let q = if obtuse { norm - dot } else { norm + dot };
    let half = atan_of_ratio(cross, q);
    let angle = if obtuse {
        std::f64::consts::PI.copysign(cross) - 2.0 * half
    } else {
        2.0 * half
    };
    if angle < 0.0 { angle + TAU } else { angle }
}

/// `atan(c / q)` for `q > 0` and `|c| ≤ q` (the half-angle arguments above), in one
/// division: the classic odd minimax polynomial of fdlibm on `|t| ≤ 7/16`, and
/// `atan(a/q) = π/4 + atan((a − q)/(a + q))` above, with π/4 split in two parts. Within
/// 1 ulp of the correctly rounded value (checked against `f64::atan` in the tests).
#[inline(always)]
pub(crate) fn atan_of_ratio(c: f64, q: f64) -> f64 {
    // The coefficients as published (their nearest doubles are the intended values).
    #[allow(clippy::excessive_precision)]
    const AT: [f64; 11] = [
        3.333_333_333_333_293_18e-1,
        -1.999_999_999_987_648_32e-1,
        1.428_571_427_250_346_64e-1,
        -1.111_111_040_546_235_58e-1,
        9.090_887_133_436_506_56e-2,
        -7.691_876_205_044_829_99e-2,
        6.661_073_137_387_531_21e-2,
        -5.833_570_133_790_573_49e-2,
        4.976_877_994_615_932_36e-2,
        -3.653_157_274_421_691_55e-2,
        1.628_582_011_536_578_24e-2,
    ];
    // π/4 = QUARTER_PI_HI + QUARTER_PI_LO, the high part being the double nearest π/4.
    const QUARTER_PI_HI: f64 = std::f64::consts::FRAC_PI_4;
    #[allow(clippy::excessive_precision)]
    const QUARTER_PI_LO: f64 = 3.061_616_997_868_383_02e-17;
    let a = c.abs();
    let reduced = a > 0.4375 * q;
    let (numerator, denominator) = if reduced { (a - q, a + q) } else { (c, q) };
    let t = numerator / denominator;
    let t2 = t * t;
    let t4 = t2 * t2;
    let odd =
        t2 * (AT[0] + t4 * (AT[2] + t4 * (AT[4] + t4 * (AT[6] + t4 * (AT[8] + t4 * AT[10])))));
    let even = t4 * (AT[1] + t4 * (AT[3] + t4 * (AT[5] + t4 * (AT[7] + t4 * AT[9]))));
    let correction = t * (odd + even);
    if reduced {
        (QUARTER_PI_HI - ((correction - QUARTER_PI_LO) - t)).copysign(c)
    } else {
        t - correction
    }
}

/// Refuse an overlap of two particles, at least one a proper ellipse, deeper than
/// [`MAX_OVERLAP_RATIO`] of the smaller semi-minor axis; `Err((overlap, limit))`.
///
/// The overlap is `δ = min_n g(n)`, `g(n) = h_A(n) + h_B(−n)` over unit directions (SPEC
/// §2, what [`poredem_geometry::contact`] minimises), so `g` along any one direction is an
/// upper bound. The chord normal of the crossing points is within O(δ/b) of the minimiser:
/// when `g` along it is clearly within the limit, so is `δ` (one square root per body);
/// otherwise `δ` itself decides.
#[inline]
fn check_overlap_depth(a: &Ellipse, b: &Ellipse, x: &Crossings) -> Result<(), (f64, f64)> {
    let limit = MAX_OVERLAP_RATIO * a.b().min(b.b());
    let chord = x.a_to_b - x.b_to_a;
    if chord != DVec2::ZERO {
        let n = DVec2::new(chord.y, -chord.x).normalize();
        let bound = a.support_extent(n) + b.support_extent(n) - (b.centre() - a.centre()).dot(n);
        if bound <= limit * (1.0 - 1e-9) {
            return Ok(());
        }
    }
    let overlap = contact(a, b, None).map_or(f64::INFINITY, |c| c.overlap);
    if overlap > limit {
        Err((overlap, limit))
    } else {
        Ok(())
    }
}

/// What one pass over a walk measures.
#[derive(Clone, Copy, Debug)]
pub(crate) struct WalkMeasure {
    pub walk_area: f64,
    pub polygon_area: f64,
    pub centroid: DVec2,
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

    /// Crossing points X(h) of every live half-edge at the current poses, into `cross`
    /// and, when the faces are traced (`in_walk_order`), into the face pool's points.
    pub(crate) fn compute_crossings(&mut self, in_walk_order: bool) -> Result<(), PoreError> {
        for e in 0..self.edge_live.len() {
            if self.edge_live[e] {
                self.compute_edge_crossings(e)?;
                if !in_walk_order {
                    continue;
                }
                let faces = &mut self.faces;
                for h in [2 * e, 2 * e + 1] {
                    let position = faces.he_pos[h] as usize;
                    faces.pool_point[position] = self.cross[h];
                }
            }
        }
        Ok(())
    }

    /// Crossing points of the contacts of one node (before its rotation is sorted).
    pub(crate) fn compute_node_crossings(&mut self, node: u32) -> Result<(), PoreError> {
        for i in 0..self.rotation[node as usize].len() {
            let e = (self.rotation[node as usize][i] / 2) as usize;
            self.compute_edge_crossings(e)?;
        }
        Ok(())
    }

    /// Copy every crossing point into walk order (after a full trace).
    pub(crate) fn scatter_crossings(&mut self) {
        for h in 0..self.cross.len() {
            if self.edge_live[h / 2] {
                let position = self.faces.he_pos[h] as usize;
                self.faces.pool_point[position] = self.cross[h];
            }
        }
    }

    /// Crossing points of live edge `e`.
    #[inline]
    fn compute_edge_crossings(&mut self, e: usize) -> Result<(), PoreError> {
        let space = self.space;
        {
            let (u, v) = (self.he_to[2 * e + 1], self.he_to[2 * e]);
            if space.is_segment(u) {
                // Hinge segment k → segment k + 1: their shared vertex, p0 of segment k + 1.
                let vertex = self.ring[space.segment_of(v) as usize];
                self.cross[2 * e] = vertex;
                self.cross[2 * e + 1] = vertex;
                return Ok(());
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
                let other = &self.particles[v as usize];
                let Some(x) = crossings(body, other) else {
                    return Err(PoreError::NoOverlap {
                        a: space.body_of(u),
                        b: space.body_of(v),
                    });
                };
                if !(body.a() == body.b() && other.a() == other.b()) {
                    check_overlap_depth(body, other, &x).map_err(|(overlap, limit)| {
                        PoreError::OverlapTooDeep {
                            a: space.body_of(u),
                            b: space.body_of(v),
                            overlap,
                            limit,
                        }
                    })?;
                }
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
        tails: &[u32],
        points: &[DVec2],
        node_sweep: &mut [f64],
        is_exterior: bool,
    ) -> Result<WalkMeasure, PoreError> {
        let space = self.space;
        let n = walk.len();
        let origin = points[n - 1];
        let mut entry = origin;
        let mut previous = DVec2::ZERO;
        let (mut twice_area, mut mx, mut my, mut sectors) = (0.0, 0.0, 0.0, 0.0);
        let mut has_segment = false;
        for (i, (&node, &exit)) in tails.iter().zip(points).enumerate() {
            let x = exit - origin;
            if space.is_segment(node) {
                has_segment = true;
                let c = previous.perp_dot(x);
                twice_area += c;
                mx += (previous.x + x.x) * c;
                my += (previous.y + x.y) * c;
                if !is_exterior {
                    self.check_segment_visit(walk, i, node, entry, exit)?;
                }
            } else {
                let body = &self.particles[node as usize];
                let cl = body.centre() - origin;
                let c1 = previous.perp_dot(cl);
                let c2 = cl.perp_dot(x);
                twice_area += c1 + c2;
                mx += (previous.x + cl.x) * c1 + (cl.x + x.x) * c2;
                my += (previous.y + cl.y) * c1 + (cl.y + x.y) * c2;
                if entry != exit {
                    let sweep = clockwise_sweep(body, entry, exit);
                    sectors += 0.5 * body.a() * body.b() * sweep;
                    node_sweep[node as usize] += sweep;
                }
            }
            previous = x;
            entry = exit;
        }
        let polygon_area = 0.5 * twice_area;
        let walk_area = polygon_area - sectors;
        let centroid = if twice_area != 0.0 {
            origin + DVec2::new(mx, my) / (3.0 * twice_area)
        } else {
            origin
        };
        // Only a walk of zero area can be a null face, only a negative one a hole: the
        // rarely needed properties are found by a second pass.
        let all_same = walk_area == 0.0 && walk.iter().all(|&h| self.cross[h as usize] == origin);
        let first_particle_area = if walk_area < 0.0 {
            walk.iter()
                .map(|&h| self.he_to[(h ^ 1) as usize])
                .find(|&node| !space.is_segment(node))
                .map_or(0.0, |node| self.particles[node as usize].area())
        } else {
            0.0
        };
        Ok(WalkMeasure {
            walk_area,
            polygon_area,
            centroid,
            all_same,
            has_segment,
            first_particle_area,
        })
    }

    /// On a segment, the exposed interval between two contacts must not be negative:
    /// otherwise the two bodies' chords overlap, and a crossing point lies in the third.
    #[cold]
    fn check_segment_visit(
        &self,
        walk: &[u32],
        i: usize,
        node: u32,
        entry: DVec2,
        exit: DVec2,
    ) -> Result<(), PoreError> {
        let space = self.space;
        let (p0, p1) = self.segment_ends(space.segment_of(node));
        let along = p1 - p0;
        if (exit - entry).dot(along) < -1e-12 * along.length_squared() {
            let n = walk.len();
            let h_in = walk[(i + n - 1) % n];
            return Err(PoreError::TripleOverlap {
                a: space.body_of(node),
                b: space.body_of(self.he_to[(h_in ^ 1) as usize]),
                c: space.body_of(self.he_to[walk[i] as usize]),
            });
        }
        Ok(())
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
            let (walk, tails, points) = self.faces.walk_tails_points(f as u32);
            let m = match self.measure_walk(walk, tails, points, &mut node_sweep, is_exterior) {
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
            faces.geometric_class[f] = if is_exterior {
                FaceClass::Exterior
            } else if m.all_same
                || (m.has_segment && m.walk_area <= CLOSING_POCKET_AREA * m.first_particle_area)
            {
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
            let g = self.faces.allocate(&walk, &self.he_to);
            let gi = g as usize;
            self.faces.created_in[gi] = generation;
            self.faces.class[gi] = class;
            self.faces.geometric_class[gi] = class;
            self.faces.walk_area[gi] = self.faces.walk_area[f];
            self.faces.polygon_area[gi] = self.faces.polygon_area[f];
            self.faces.centroid[gi] = self.faces.centroid[f];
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

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn inline_atan_is_within_one_ulp_of_the_library_on_the_unit_interval() {
        let mut worst: f64 = 0.0;
        for k in 0..=200_000 {
            let z = -1.0 + 2.0 * k as f64 / 200_000.0;
            let (mine, reference) = (atan_of_ratio(z, 1.0), z.atan());
            let ulp = f64::EPSILON * reference.abs().max(f64::MIN_POSITIVE);
            worst = worst.max((mine - reference).abs() / ulp);
        }
        assert!(worst <= 1.0, "worst error {worst} ulp");
        assert_eq!(atan_of_ratio(1.0, 1.0), std::f64::consts::FRAC_PI_4);
        assert_eq!(atan_of_ratio(0.0, 1.0), 0.0);
        // Scaled arguments give the same angle.
        assert!((atan_of_ratio(0.3e-5, 1e-5) - 0.3_f64.atan()).abs() < 1e-16);
    }

    #[test]
    fn clockwise_sweep_matches_atan2_of_the_anomalies_all_round_the_circle() {
        let disc = Ellipse::disc(DVec2::new(0.3, -0.2), 0.7).unwrap();
        let ellipse = Ellipse::new(DVec2::new(-1.0, 2.0), 0.6, 2.0, 0.8).unwrap();
        for body in [disc, ellipse] {
            for i in 0..97 {
                for j in 0..97 {
                    let (te, tx) = (0.065 * i as f64 - 3.1, 0.065 * j as f64 - 3.1);
                    let (entry, exit) = (body.outline_point(te), body.outline_point(tx));
                    let expected = (te - tx).rem_euclid(TAU);
                    let got = clockwise_sweep(&body, entry, exit);
                    let distance = (got - expected).abs().min(TAU - (got - expected).abs());
                    assert!(distance < 1e-14, "sweep {got} vs {expected}");
                    assert!((0.0..TAU).contains(&got));
                }
            }
        }
    }
}
