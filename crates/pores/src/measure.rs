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

use rayon::prelude::*;

use crate::network::{FaceClass, PoreNetwork, reserve_eighth};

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
    let (cross, dot, norm) = sweep_terms(body, entry, exit);
    sweep_from_terms(cross, dot, norm)
}

/// `(u×v, u·v, r²)` of [`clockwise_sweep`]: u (exit) and v (entry) from the centre in the
/// unit-circle frame scaled by r (r = a for a disc, 1 for an ellipse).
#[inline(always)]
fn sweep_terms(body: &Ellipse, entry: DVec2, exit: DVec2) -> (f64, f64, f64) {
    if body.a() == body.b() {
        let (ve, vx) = (entry - body.centre(), exit - body.centre());
        (vx.perp_dot(ve), vx.dot(ve), body.a() * body.a())
    } else {
        // Unit-circle frame: body axes scaled by 1/a and 1/b (one sin_cos for both points).
        let (e1, e2) = body.axes();
        let (ve, vx) = (entry - body.centre(), exit - body.centre());
        let to_unit = |v: DVec2| DVec2::new(v.dot(e1) / body.a(), v.dot(e2) / body.b());
        let (ue, ux) = (to_unit(ve), to_unit(vx));
        (ux.perp_dot(ue), ux.dot(ue), 1.0)
    }
}

/// The clockwise angle in [0, 2π) from `(cross, dot, norm)` of [`sweep_terms`]. Written
/// without branches (every `if` is a select of two computed values), so that a loop over
/// slices of these terms compiles to vector code.
#[inline(always)]
fn sweep_from_terms(cross: f64, dot: f64, norm: f64) -> f64 {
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

/// [`sweep_from_terms`] of every visit, in one pass over contiguous arrays (the terms of
/// a visit without a sweep are `(0, 1, 1)`, whose angle is exactly 0). Compiled for the
/// widest vector unit the processor has (`pulp` dispatch: AVX2 where present); the
/// operations are the same IEEE ones in the same order in every lane — Rust never fuses
/// a multiply and an add — so the angles are bit for bit those of the scalar code.
fn sweeps_from_terms(cross: &[f64], dot: &[f64], norm: &[f64], sweep: &mut [f64]) {
    struct Sweeps<'a> {
        cross: &'a [f64],
        dot: &'a [f64],
        norm: &'a [f64],
        sweep: &'a mut [f64],
    }
    impl pulp::WithSimd for Sweeps<'_> {
        type Output = ();
        #[inline(always)]
        fn with_simd<S: pulp::Simd>(self, _: S) {
            let terms = self.cross.iter().zip(self.dot).zip(self.norm);
            for (s, ((&c, &d), &n)) in self.sweep.iter_mut().zip(terms) {
                *s = sweep_from_terms(c, d, n);
            }
        }
    }
    pulp::Arch::new().dispatch(Sweeps {
        cross,
        dot,
        norm,
        sweep,
    });
}

/// Per-visit and per-face buffers of the area pass (pure scratch, refilled by every pass):
/// the sweep of each visit of every live face in slot order (for the triple-overlap
/// check that follows the pass, which takes each visit's node from the walk pool); per
/// face slot whether its walk visits a segment. The sweep terms live only in each piece's [`ChunkTerms`].
#[derive(Clone, Debug, Default)]
pub(crate) struct AreaScratch {
    sweep: Vec<f64>,
    has_segment: Vec<bool>,
}

impl AreaScratch {
    /// Room for `n` visits and `n_slots` faces; entries are overwritten, not cleared.
    /// The capacities grow to an eighth more than asked (`reserve_eighth`), not by
    /// doubling: the live visits grow by a few at a time over a run.
    fn reserve(&mut self, n: usize, n_slots: usize) {
        fn grow<T: Clone>(v: &mut Vec<T>, n: usize, fill: T) {
            if v.len() < n {
                reserve_eighth(v, n - v.len());
                v.resize(n, fill);
            }
        }
        grow(&mut self.sweep, n, 0.0);
        grow(&mut self.has_segment, n_slots, false);
    }

    /// The per-visit buffers as one splittable set of slices, and the per-slot segment
    /// flags.
    fn visits_and_flags(&mut self) -> (Visits<'_>, &mut [bool]) {
        let visits = Visits {
            sweep: &mut self.sweep,
        };
        (visits, &mut self.has_segment)
    }
}

/// A contiguous run of the per-visit buffers of [`AreaScratch`], indexed from 0.
struct Visits<'a> {
    sweep: &'a mut [f64],
}

impl<'a> Visits<'a> {
    /// The first `k` visits and the rest.
    fn split_at(self, k: usize) -> (Visits<'a>, Visits<'a>) {
        let (sweep, sweep_rest) = self.sweep.split_at_mut(k);
        (Visits { sweep }, Visits { sweep: sweep_rest })
    }
}

/// Visits one chunk of a piece holds (a longer face gets a chunk of its own): the area
/// pass measures a piece's faces a chunk at a time, so its per-visit terms stay small
/// (and in cache) instead of spanning every visit of the network.
const CHUNK_VISITS: usize = 1024;

/// The sweep terms, sector weight `ab/2` and sweep of the visits of one chunk of
/// consecutive live faces, indexed from the chunk's first visit.
struct ChunkTerms {
    cross: Vec<f64>,
    dot: Vec<f64>,
    norm: Vec<f64>,
    half_ab: Vec<f64>,
    sweep: Vec<f64>,
}

impl ChunkTerms {
    fn new() -> Self {
        let zeros = || vec![0.0; CHUNK_VISITS];
        Self {
            cross: zeros(),
            dot: zeros(),
            norm: zeros(),
            half_ab: zeros(),
            sweep: zeros(),
        }
    }

    /// Room for `n` visits (a face longer than a chunk gets a chunk of its own).
    fn fit(&mut self, n: usize) {
        if self.cross.len() < n {
            for v in [
                &mut self.cross,
                &mut self.dot,
                &mut self.norm,
                &mut self.half_ab,
                &mut self.sweep,
            ] {
                v.resize(n, 0.0);
            }
        }
    }

    #[inline(always)]
    fn set_visit(&mut self, k: usize, (cross, dot, norm): (f64, f64, f64), half_ab: f64) {
        self.cross[k] = cross;
        self.dot[k] = dot;
        self.norm[k] = norm;
        self.half_ab[k] = half_ab;
    }
}

/// The per-face results of the area pass for a contiguous run of face slots (taken out of
/// [`crate::network::Faces`] for the pass, so the pieces can write them while the walks
/// are read), indexed from the run's first slot.
struct FaceResults<'a> {
    polygon_area: &'a mut [f64],
    centroid: &'a mut [DVec2],
    walk_area: &'a mut [f64],
    geometric_class: &'a mut [FaceClass],
    has_segment: &'a mut [bool],
}

impl<'a> FaceResults<'a> {
    /// The first `k` slots and the rest.
    fn split_at(self, k: usize) -> (FaceResults<'a>, FaceResults<'a>) {
        let (polygon_area, polygon_area_rest) = self.polygon_area.split_at_mut(k);
        let (centroid, centroid_rest) = self.centroid.split_at_mut(k);
        let (walk_area, walk_area_rest) = self.walk_area.split_at_mut(k);
        let (geometric_class, geometric_class_rest) = self.geometric_class.split_at_mut(k);
        let (has_segment, has_segment_rest) = self.has_segment.split_at_mut(k);
        (
            FaceResults {
                polygon_area,
                centroid,
                walk_area,
                geometric_class,
                has_segment,
            },
            FaceResults {
                polygon_area: polygon_area_rest,
                centroid: centroid_rest,
                walk_area: walk_area_rest,
                geometric_class: geometric_class_rest,
                has_segment: has_segment_rest,
            },
        )
    }
}

/// Fewest face visits (live half-edges, 3.0–3.4 per disc in a packed assembly) for which
/// the area pass is split across the rayon pool; below it the pass runs as one piece on
/// the calling thread. Chosen by measurement on the project machine (2 AMD EPYC cores):
/// with the split forced at every size, 2 threads timed the update 0.71–0.98× of 1 thread
/// at 250–500 discs, 0.74–1.06× at 1,000–1,500 discs and 1.04–1.22× from 2,000 to
/// 10,000 discs (6,770–30,756 visits); in the coupled driver at 9,353 discs the split
/// cut the area pass by about a sixth on 2 threads (docs/pores.md, Performance).
pub const PARALLEL_AREA_MIN_VISITS: usize = 8_192;

/// Pieces per thread of the parallel crossing and area passes: contiguous runs of edges,
/// or of face slots with about the same number of visits, handed out one by one, so a
/// thread that gets its core for longer takes the pieces the other has not started.
const PIECES_PER_THREAD: usize = 4;

/// Edges whose crossing points one block of the parallel crossing pass computes before
/// writing them to the face pool: the block's buffer (64 KiB of points) stays small,
/// where one for every edge would be as large as the pool's points themselves.
pub(crate) const CROSSING_BLOCK_EDGES: usize = 2048;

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

/// The polygon sums of one walk (first pass of the area pass).
#[derive(Clone, Copy, Debug)]
struct WalkPolygon {
    polygon_area: f64,
    centroid: DVec2,
    has_segment: bool,
}

impl PoreNetwork {
    /// End vertices of ring segment `k`, bit for bit the ring's vertices.
    #[inline]
    pub(crate) fn segment_ends(&self, k: u32) -> (DVec2, DVec2) {
        let n = self.ring.len();
        (self.ring[k as usize], self.ring[(k as usize + 1) % n])
    }

    /// Crossing points X(h) of every live half-edge at the current poses, into the face
    /// pool's entry of each (`Faces::pool_point` at `Faces::he_pos`), so the faces must be
    /// traced. The entries of the faces an update retires are not written: they keep the
    /// previous step's points for the arc rule. With two or more pool threads and at least
    /// [`PARALLEL_AREA_MIN_VISITS`] half-edge slots, blocks of [`CROSSING_BLOCK_EDGES`]
    /// edges are computed in contiguous runs on the caller's rayon pool and then written
    /// to the pool in edge order; each edge's points come from its own bodies alone, so
    /// they are bitwise those of the sequential pass, and the error reported is the first
    /// in edge order, as there.
    pub(crate) fn compute_crossings(&mut self) -> Result<(), PoreError> {
        let n_edges = self.edge_live.len();
        let threads = rayon::current_num_threads();
        if threads > 1 && 2 * n_edges >= PARALLEL_AREA_MIN_VISITS {
            let mut block = std::mem::take(&mut self.scratch.crossing_block);
            block.resize(2 * CROSSING_BLOCK_EDGES, DVec2::ZERO);
            let result = self.compute_crossings_in_blocks(&mut block, threads);
            self.scratch.crossing_block = block;
            result
        } else {
            for e in 0..n_edges {
                if self.edge_live[e] {
                    let points = self.edge_crossings(e)?;
                    self.store_crossings(e, points);
                }
            }
            Ok(())
        }
    }

    /// The parallel crossing pass of [`Self::compute_crossings`], a block of edges at a
    /// time through `block` (room for the points of [`CROSSING_BLOCK_EDGES`] edges).
    fn compute_crossings_in_blocks(
        &mut self,
        block: &mut [DVec2],
        threads: usize,
    ) -> Result<(), PoreError> {
        let n_edges = self.edge_live.len();
        let edges_per_piece = CROSSING_BLOCK_EDGES.div_ceil(threads * PIECES_PER_THREAD);
        for first in (0..n_edges).step_by(CROSSING_BLOCK_EDGES) {
            let points = &mut block[..2 * (n_edges - first).min(CROSSING_BLOCK_EDGES)];
            let this = &*self;
            let outcomes: Vec<Result<(), PoreError>> = points
                .par_chunks_mut(2 * edges_per_piece)
                .enumerate()
                .with_max_len(1)
                .map(|(piece, points)| {
                    let piece_first = first + piece * edges_per_piece;
                    for (k, pair) in points.chunks_exact_mut(2).enumerate() {
                        if this.edge_live[piece_first + k] {
                            [pair[0], pair[1]] = this.edge_crossings(piece_first + k)?;
                        }
                    }
                    Ok(())
                })
                .collect();
            outcomes.into_iter().collect::<Result<(), PoreError>>()?;
            for (k, pair) in points.chunks_exact(2).enumerate() {
                if self.edge_live[first + k] {
                    self.store_crossings(first + k, [pair[0], pair[1]]);
                }
            }
        }
        Ok(())
    }

    /// Write the crossing points of live edge `e` into its half-edges' pool entries.
    #[inline]
    fn store_crossings(&mut self, e: usize, points: [DVec2; 2]) {
        let faces = &mut self.faces;
        faces.pool_point[faces.he_pos[2 * e] as usize] = points[0];
        faces.pool_point[faces.he_pos[2 * e + 1] as usize] = points[1];
    }

    /// The crossing point X(h) of live half-edge `h` at the current poses, once the
    /// step's crossing pass has run: its entry in the face pool.
    #[inline]
    pub(crate) fn crossing(&self, h: u32) -> DVec2 {
        self.faces.pool_point[self.faces.he_pos[h as usize] as usize]
    }

    /// Crossing points X(2e) and X(2e + 1) of live edge `e` (reads the poses, the ring
    /// and which edges exist, never the stored points).
    #[inline]
    pub(crate) fn edge_crossings(&self, e: usize) -> Result<[DVec2; 2], PoreError> {
        let space = self.space;
        let (u, v) = (self.he_to[2 * e + 1], self.he_to[2 * e]);
        if space.is_segment(u) {
            // Hinge segment k → segment k + 1: their shared vertex, p0 of segment k + 1.
            let vertex = self.ring[space.segment_of(v) as usize];
            return Ok([vertex, vertex]);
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
            if x.covers_p0 || x.covers_p1 {
                self.check_vertex_contacts(u, k, x.covers_p0, x.covers_p1)?;
            }
            Ok([x.body_to_segment, x.segment_to_body])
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
            Ok([x.a_to_b, x.b_to_a])
        }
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

    /// Polygon sums of one walk, and the sweep terms of its visits into `visits` (the
    /// sectors follow in [`Self::measure_all_faces`]); checks segment visits for
    /// overlapping chords (skipped for the exterior).
    fn measure_walk_polygon(
        &self,
        walk: &[u32],
        tails: &[u32],
        points: &[DVec2],
        visits: &mut ChunkTerms,
        first_visit: usize,
        is_exterior: bool,
    ) -> Result<WalkPolygon, PoreError> {
        let space = self.space;
        let n = walk.len();
        let origin = points[n - 1];
        let mut entry = origin;
        let mut previous = DVec2::ZERO;
        let (mut twice_area, mut mx, mut my) = (0.0, 0.0, 0.0);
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
                visits.set_visit(first_visit + i, (0.0, 1.0, 1.0), 0.0);
            } else {
                let body = &self.particles[node as usize];
                let cl = body.centre() - origin;
                let c1 = previous.perp_dot(cl);
                let c2 = cl.perp_dot(x);
                twice_area += c1 + c2;
                mx += (previous.x + cl.x) * c1 + (cl.x + x.x) * c2;
                my += (previous.y + cl.y) * c1 + (cl.y + x.y) * c2;
                // Entry = exit sweeps nothing: terms (0, 1, 1) give exactly 0, which adds
                // nothing to the sums below.
                let terms = if entry != exit {
                    sweep_terms(body, entry, exit)
                } else {
                    (0.0, 1.0, 1.0)
                };
                visits.set_visit(first_visit + i, terms, 0.5 * body.a() * body.b());
            }
            previous = x;
            entry = exit;
        }
        let polygon_area = 0.5 * twice_area;
        let centroid = if twice_area != 0.0 {
            origin + DVec2::new(mx, my) / (3.0 * twice_area)
        } else {
            origin
        };
        Ok(WalkPolygon {
            polygon_area,
            centroid,
            has_segment,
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

    /// Measure every live face and check for triple overlaps. The face slots are cut into
    /// contiguous pieces (one, below [`PARALLEL_AREA_MIN_VISITS`] visits or on one
    /// thread), each measured a chunk of faces at a time in three passes: polygon sums and
    /// sweep terms face by face, every sweep angle in one branch-free loop, then each
    /// face's sectors and class. A face's numbers come from its own walk by the same
    /// operations whatever the pieces and the chunks;
    /// the per-particle sweep sums of the triple-overlap check then run over all visits in
    /// slot order, on the calling thread. So the results, and the error reported (that of
    /// the first face in slot order), do not depend on the split or the thread count.
    pub(crate) fn measure_all_faces(&mut self) -> Result<(), PoreError> {
        let mut visits = std::mem::take(&mut self.scratch.area);
        let mut results = (
            std::mem::take(&mut self.faces.polygon_area),
            std::mem::take(&mut self.faces.centroid),
            std::mem::take(&mut self.faces.walk_area),
            std::mem::take(&mut self.faces.geometric_class),
        );
        let result = self.measure_all_faces_with(&mut visits, &mut results);
        (
            self.faces.polygon_area,
            self.faces.centroid,
            self.faces.walk_area,
            self.faces.geometric_class,
        ) = results;
        self.scratch.area = visits;
        result
    }

    fn measure_all_faces_with(
        &mut self,
        scratch: &mut AreaScratch,
        (polygon_area, centroid, walk_area, geometric_class): &mut (
            Vec<f64>,
            Vec<DVec2>,
            Vec<f64>,
            Vec<FaceClass>,
        ),
    ) -> Result<(), PoreError> {
        let n_slots = self.faces.n_slots();
        // One visit per entry of a live walk (the pool also keeps retired walks).
        scratch.reserve(self.faces.live_entries(), n_slots);
        let (mut visits, has_segment) = scratch.visits_and_flags();
        let mut results = FaceResults {
            polygon_area: &mut polygon_area[..n_slots],
            centroid: &mut centroid[..n_slots],
            walk_area: &mut walk_area[..n_slots],
            geometric_class: &mut geometric_class[..n_slots],
            has_segment: &mut has_segment[..n_slots],
        };
        let threads = rayon::current_num_threads();
        let n_visits = if threads > 1 {
            // Piece boundaries: runs of slots with about the same number of visits.
            let n_visits: usize = (0..n_slots)
                .filter(|&f| self.faces.live[f])
                .map(|f| self.faces.len[f] as usize)
                .sum();
            if n_visits >= PARALLEL_AREA_MIN_VISITS {
                let n_pieces = threads * PIECES_PER_THREAD;
                let mut pieces = Vec::with_capacity(n_pieces);
                let (mut first_slot, mut done, mut in_piece, mut cut) = (0, 0, 0, 1);
                for f in 0..n_slots {
                    if self.faces.live[f] {
                        in_piece += self.faces.len[f] as usize;
                    }
                    if f + 1 == n_slots || (done + in_piece) * n_pieces >= n_visits * cut {
                        let (r, r_rest) = results.split_at(f + 1 - first_slot);
                        let (v, v_rest) = visits.split_at(in_piece);
                        (results, visits) = (r_rest, v_rest);
                        pieces.push((first_slot..f + 1, r, v));
                        (first_slot, done, in_piece) = (f + 1, done + in_piece, 0);
                        while done * n_pieces >= n_visits * cut {
                            cut += 1;
                        }
                    }
                }
                let outcomes: Vec<Result<usize, PoreError>> = pieces
                    .into_par_iter()
                    .with_max_len(1)
                    .map(|(slots, results, visits)| self.measure_faces(slots, results, visits))
                    .collect();
                for outcome in outcomes {
                    outcome?;
                }
                n_visits
            } else {
                self.measure_faces(0..n_slots, results, visits)?
            }
        } else {
            self.measure_faces(0..n_slots, results, visits)?
        };

        let mut node_sweep = std::mem::take(&mut self.scratch.node_sweep);
        node_sweep.clear();
        node_sweep.resize(self.space.n_nodes(), 0.0);
        // The visits of the live faces in slot order, their nodes from the walk pool.
        let mut sweeps = scratch.sweep[..n_visits].iter();
        for f in 0..n_slots {
            if self.faces.live[f] {
                let (_, tails, _) = self.faces.walk_tails_points(f as u32);
                for (&node, &sweep) in tails.iter().zip(sweeps.by_ref()) {
                    node_sweep[node as usize] += sweep;
                }
            }
        }
        let mut result = Ok(());
        for node in 0..self.space.n_particles {
            if node_sweep[node as usize] > TAU + 1e-9 {
                result = Err(self.triple_overlap_at(node));
                break;
            }
        }
        self.scratch.node_sweep = node_sweep;
        result
    }

    /// The area pass over the live faces among `slots` (one piece): their visits' sweeps
    /// fill `visits` from its start, their results go to `results` (indexed
    /// from `slots.start`). The faces are measured a chunk of about [`CHUNK_VISITS`]
    /// visits at a time, each chunk in three passes: polygon sums and sweep terms face by
    /// face, every sweep angle in one branch-free loop, then each face's sectors and class.
    /// Every visit's and every face's numbers come from the same operations in the same
    /// order whatever the chunks. Returns the number of visits.
    fn measure_faces(
        &self,
        slots: std::ops::Range<usize>,
        mut results: FaceResults<'_>,
        mut visits: Visits<'_>,
    ) -> Result<usize, PoreError> {
        let first_slot = slots.start;
        let mut chunk = ChunkTerms::new();
        // The chunk holds the `in_chunk` visits of the live faces in slots
        // `chunk_start_slot..f`.
        let (mut chunk_start_slot, mut in_chunk, mut n_visits) = (first_slot, 0, 0);
        // One step past the last slot flushes the last chunk.
        for f in slots.start..=slots.end {
            let at_end = f == slots.end;
            if !at_end && !self.faces.live[f] {
                continue;
            }
            let len = if at_end {
                0
            } else {
                self.faces.len[f] as usize
            };
            if in_chunk > 0 && (at_end || in_chunk + len > CHUNK_VISITS) {
                self.finish_chunk(
                    chunk_start_slot..f,
                    first_slot,
                    &mut chunk,
                    in_chunk,
                    &mut results,
                    &mut visits,
                    n_visits - in_chunk,
                );
                (chunk_start_slot, in_chunk) = (f, 0);
            }
            if at_end {
                break;
            }
            chunk.fit(in_chunk + len);
            let is_exterior = f as u32 == self.exterior;
            let (walk, tails, points) = self.faces.walk_tails_points(f as u32);
            let m =
                self.measure_walk_polygon(walk, tails, points, &mut chunk, in_chunk, is_exterior)?;
            in_chunk += len;
            n_visits += len;
            let i = f - first_slot;
            results.polygon_area[i] = m.polygon_area;
            results.centroid[i] = m.centroid;
            results.has_segment[i] = m.has_segment;
        }
        Ok(n_visits)
    }

    /// The sweeps of a chunk's `n` visits, then the sectors, walk area and class of its
    /// live faces among `slots` (results indexed from `first_slot`); the visits' sweeps are
    /// copied to `visits` from `first_visit`.
    #[allow(clippy::too_many_arguments)]
    fn finish_chunk(
        &self,
        slots: std::ops::Range<usize>,
        first_slot: usize,
        chunk: &mut ChunkTerms,
        n: usize,
        results: &mut FaceResults<'_>,
        visits: &mut Visits<'_>,
        first_visit: usize,
    ) {
        sweeps_from_terms(
            &chunk.cross[..n],
            &chunk.dot[..n],
            &chunk.norm[..n],
            &mut chunk.sweep[..n],
        );
        let mut start = 0;
        for f in slots {
            if !self.faces.live[f] {
                continue;
            }
            let end = start + self.faces.len[f] as usize;
            let mut sectors = 0.0;
            for (&half_ab, &sweep) in chunk.half_ab[start..end]
                .iter()
                .zip(&chunk.sweep[start..end])
            {
                sectors += half_ab * sweep;
            }
            start = end;
            let i = f - first_slot;
            let walk_area = results.polygon_area[i] - sectors;
            results.walk_area[i] = walk_area;
            results.geometric_class[i] =
                self.class_of_walk(f as u32, walk_area, results.has_segment[i]);
        }
        visits.sweep[first_visit..first_visit + n].copy_from_slice(&chunk.sweep[..n]);
    }

    /// The class of live face `f` with walk area `walk_area`. Only a walk of zero area can
    /// be a null face, only a negative one a hole: the rarely needed properties are found
    /// by a second look at the walk.
    #[inline]
    fn class_of_walk(&self, f: u32, walk_area: f64, has_segment: bool) -> FaceClass {
        if f == self.exterior {
            return FaceClass::Exterior;
        }
        let walk = self.faces.walk(f);
        let all_same = walk_area == 0.0 && {
            let points = self.faces.walk_tails_points(f).2;
            let origin = points[points.len() - 1];
            points.iter().all(|&x| x == origin)
        };
        let first_particle_area = if walk_area < 0.0 {
            walk.iter()
                .map(|&h| self.he_to[(h ^ 1) as usize])
                .find(|&node| !self.space.is_segment(node))
                .map_or(0.0, |node| self.particles[node as usize].area())
        } else {
            0.0
        };
        if all_same || (has_segment && walk_area <= CLOSING_POCKET_AREA * first_particle_area) {
            FaceClass::Null
        } else if !has_segment && walk_area < -0.5 * first_particle_area {
            FaceClass::Hole
        } else {
            FaceClass::Pore
        }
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
            let sweep = clockwise_sweep(body, self.crossing(h_in), self.crossing(h_out));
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
            // The crossing pass has written this step's points into the survivor's
            // entries: the new slot's entries take them.
            let source = self.faces.offset[f] as usize;
            self.faces
                .pool_point
                .copy_within(source..source + walk.len(), self.faces.offset[gi] as usize);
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
    use std::f64::consts::{FRAC_PI_2, PI};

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

    /// The angle θ from u to v by `atan2(u×v, u·v)`, taken in [0, 2π).
    fn reference_sweep(cross: f64, dot: f64) -> f64 {
        cross.atan2(dot).rem_euclid(TAU)
    }

    #[test]
    fn vectorised_sweeps_equal_the_scalar_kernel_bit_for_bit_and_atan2_within_3_ulp_of_pi() {
        let disc = Ellipse::disc(DVec2::new(3.3, -1.2), 0.7).unwrap();
        let ellipse = Ellipse::new(DVec2::new(-1.0, 2.0), 0.6, 2.0, 0.8).unwrap();
        // Angles all round the circle, and clustered at the branch points: 0 and 2π (wrap),
        // π/2 and 3π/2 (u·v changes sign), π (u×v changes sign), and where the half-angle
        // argument crosses the reduction threshold 7/16 (θ = 2 atan(7/16) and its mirror
        // images for the obtuse branch).
        let threshold = 2.0 * 0.4375_f64.atan();
        let mut angles: Vec<f64> = (0..20_000).map(|k| TAU * k as f64 / 20_000.0).collect();
        for centre in [
            0.0,
            FRAC_PI_2,
            PI,
            3.0 * FRAC_PI_2,
            TAU,
            threshold,
            PI - threshold,
            PI + threshold,
            TAU - threshold,
        ] {
            for k in 1..=60 {
                let offset = 1e-16 * 1.5_f64.powi(k);
                angles.push(centre + offset);
                angles.push(centre - offset);
            }
        }
        for body in [disc, ellipse] {
            let (mut cross, mut dot, mut norm) = (Vec::new(), Vec::new(), Vec::new());
            let mut reference = Vec::new();
            for (i, &theta) in angles.iter().enumerate() {
                // Exit at anomaly t, entry θ clockwise from it (entry anomaly t − θ).
                let t = -3.0 + 0.37 * (i % 17) as f64;
                let (entry, exit) = (body.outline_point(t - theta), body.outline_point(t));
                let terms = sweep_terms(&body, entry, exit);
                cross.push(terms.0);
                dot.push(terms.1);
                norm.push(terms.2);
                reference.push(reference_sweep(terms.0, terms.1));
            }
            let mut sweep = vec![0.0; angles.len()];
            sweeps_from_terms(&cross, &dot, &norm, &mut sweep);
            let mut worst: f64 = 0.0;
            for i in 0..angles.len() {
                let scalar = sweep_from_terms(cross[i], dot[i], norm[i]);
                assert_eq!(sweep[i].to_bits(), scalar.to_bits(), "lane {i} differs");
                // [0, 2π) up to rounding: θ + 2π for θ a few ulp below zero rounds to 2π
                // (as `rem_euclid` does).
                assert!((0.0..=TAU).contains(&sweep[i]), "{} out of range", sweep[i]);
                let error = (sweep[i] - reference[i]).abs();
                worst = worst.max(error.min(TAU - error));
            }
            let ulp_of_pi = PI * f64::EPSILON;
            println!("worst error {:.2} ulp of π", worst / ulp_of_pi);
            assert!(
                worst <= 3.0 * ulp_of_pi,
                "worst error {:.2} ulp of π against atan2",
                worst / ulp_of_pi
            );
        }
        // A visit without a sweep, terms (0, 1, 1), is exactly zero.
        let mut zero = [1.0];
        sweeps_from_terms(&[0.0], &[1.0], &[1.0], &mut zero);
        assert_eq!(zero[0].to_bits(), 0.0_f64.to_bits());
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
