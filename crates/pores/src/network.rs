//! The [`PoreNetwork`]: the contact graph of one step, its faces (pores, null faces, the
//! holes left by floating clusters, the exterior), their exact areas, and the transition
//! from the previous step.
//!
//! Owns all per-step state in flat arrays indexed by half-edge, face slot or node, so an
//! update allocates nothing once the arrays have grown to the assembly's size. Invariants
//! after every successful [`PoreNetwork::build`] or [`PoreNetwork::update`]:
//! - every live half-edge belongs to exactly one live face, and following `next` from it
//!   returns to it (the faces are the orbits of `next`);
//! - `rotation[n]` lists the half-edges leaving node `n` counter-clockwise by position
//!   along its outline (SPEC §4), and `he_slot[h]` is `h`'s position in that list;
//! - every pore-class face has a compact pore index `0..n_pores`, in ascending slot order;
//! - every floater and every hole (a floating cluster's outer walk) has a host pore.

use glam::DVec2;
use poredem_geometry::Ellipse;

use crate::body::{NONE, NodeSpace};
use crate::error::RingDefect;
use crate::transition::Transition;
use crate::{Body, PoreError};

/// What a traced face is.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, serde::Serialize, serde::Deserialize)]
pub enum FaceClass {
    /// The outside of the ring (the walk of the reversed hinges). Not a pore.
    Exterior,
    /// A face of area zero: a particle covering a ring vertex, or a pocket against the
    /// ring within rounding of zero area (the particle's outline through the vertex).
    /// Counted in Euler's formula, carries no fluid.
    Null,
    /// The outer walk of a floating cluster (clockwise, negative area): a hole in the pore
    /// that contains the cluster. Not a face for Euler's formula.
    Hole,
    /// A pore: void bounded by particles (and segments), carrying fluid.
    Pore,
}

/// Runs `|v| body`, or a generic function `f`, on `&mut` each per-slot array of [`Faces`]
/// (arrays of different element types, hence a macro): the one list of them that
/// `Faces::reserve_slot` and `Faces::trim` share.
macro_rules! per_slot_arrays {
    ($faces:expr, |$v:ident| $body:expr) => {{
        per_slot_arrays!(@each $faces, |$v| $body; offset, len, live, class, walk_area,
            polygon_area, area, centroid, bbox, host, pore_index, prev_pore_index,
            geometric_class, created_in, retired_in);
    }};
    ($faces:expr, $f:ident) => {
        per_slot_arrays!($faces, |v| $f(v))
    };
    (@each $faces:expr, |$v:ident| $body:expr; $($field:ident),*) => {
        $({
            let $v = &mut $faces.$field;
            $body;
        })*
    };
}

/// Per-face data in slots. A slot is live, retired during the current update (its data
/// still describes the previous step), or free for reuse.
#[derive(Clone, Debug, Default, serde::Serialize, serde::Deserialize)]
pub(crate) struct Faces {
    pub offset: Vec<u32>,
    pub len: Vec<u32>,
    pub pool: Vec<u32>,
    /// Tail node of each pool entry (parallel to `pool`), so the area pass reads walks
    /// sequentially.
    pub pool_tail: Vec<u32>,
    /// Crossing point X(h) of each pool entry (parallel to `pool`), written by the
    /// crossing pass so the area pass reads every walk's points sequentially.
    pub pool_point: Vec<DVec2>,
    /// Per half-edge: its position in `pool` (in its live face's walk).
    pub he_pos: Vec<u32>,
    pub garbage: usize,
    pub live: Vec<bool>,
    pub class: Vec<FaceClass>,
    pub walk_area: Vec<f64>,
    pub polygon_area: Vec<f64>,
    pub area: Vec<f64>,
    pub centroid: Vec<DVec2>,
    pub bbox: Vec<[f64; 4]>,
    pub host: Vec<u32>,
    pub pore_index: Vec<u32>,
    pub prev_pore_index: Vec<u32>,
    /// Class the current geometry gives the walk (see `PoreNetwork::measure_all_faces`).
    pub geometric_class: Vec<FaceClass>,
    /// Generation of the update that created the slot's face (0: none).
    pub created_in: Vec<u32>,
    /// Generation of the update that retired the slot's face (0: none).
    pub retired_in: Vec<u32>,
    pub free: Vec<u32>,
}

impl Faces {
    pub fn n_slots(&self) -> usize {
        self.live.len()
    }

    #[inline]
    pub fn walk(&self, f: u32) -> &[u32] {
        let start = self.offset[f as usize] as usize;
        &self.pool[start..start + self.len[f as usize] as usize]
    }

    /// The walk of face `f` and the tail node of each of its half-edges.
    #[inline]
    pub fn walk_tails_points(&self, f: u32) -> (&[u32], &[u32], &[DVec2]) {
        let start = self.offset[f as usize] as usize;
        let end = start + self.len[f as usize] as usize;
        (
            &self.pool[start..end],
            &self.pool_tail[start..end],
            &self.pool_point[start..end],
        )
    }

    /// A new live face with the given walk (`he_to` gives the half-edges' tails).
    pub fn allocate(&mut self, walk: &[u32], he_to: &[u32]) -> u32 {
        let offset = self.pool.len() as u32;
        reserve_eighth(&mut self.pool, walk.len());
        reserve_eighth(&mut self.pool_tail, walk.len());
        reserve_eighth(&mut self.pool_point, walk.len());
        self.pool.extend_from_slice(walk);
        self.pool_tail
            .extend(walk.iter().map(|&h| he_to[(h ^ 1) as usize]));
        self.pool_point.resize(self.pool.len(), DVec2::ZERO);
        if self.he_pos.len() < he_to.len() {
            let additional = he_to.len() - self.he_pos.len();
            reserve_eighth(&mut self.he_pos, additional);
            self.he_pos.resize(he_to.len(), NONE);
        }
        for (k, &h) in walk.iter().enumerate() {
            self.he_pos[h as usize] = offset + k as u32;
        }
        let f = match self.free.pop() {
            Some(f) => f,
            None => {
                self.reserve_slot();
                self.offset.push(0);
                self.len.push(0);
                self.live.push(false);
                self.class.push(FaceClass::Pore);
                self.walk_area.push(0.0);
                self.polygon_area.push(0.0);
                self.area.push(0.0);
                self.centroid.push(DVec2::ZERO);
                self.bbox.push([0.0; 4]);
                self.host.push(NONE);
                self.pore_index.push(NONE);
                self.prev_pore_index.push(NONE);
                self.geometric_class.push(FaceClass::Pore);
                self.created_in.push(0);
                self.retired_in.push(0);
                (self.live.len() - 1) as u32
            }
        };
        let i = f as usize;
        self.offset[i] = offset;
        self.len[i] = walk.len() as u32;
        self.live[i] = true;
        self.class[i] = FaceClass::Pore;
        self.host[i] = NONE;
        self.pore_index[i] = NONE;
        self.prev_pore_index[i] = NONE;
        self.created_in[i] = 0;
        self.retired_in[i] = 0;
        f
    }

    /// Room for one more slot in every per-slot array, grown by an eighth at a time.
    fn reserve_slot(&mut self) {
        per_slot_arrays!(self, |v| reserve_eighth(v, 1));
    }

    /// Entries of the walk pool that belong to live faces (the others are walks of
    /// retired faces, kept until the next compaction).
    pub fn live_entries(&self) -> usize {
        self.pool.len() - self.garbage
    }

    /// Return retired slots to the free list, and compact the walk pool once more than an
    /// eighth of it is garbage.
    pub fn release(&mut self, retired: &[u32]) {
        for &f in retired {
            self.garbage += self.len[f as usize] as usize;
            self.free.push(f);
        }
        if self.garbage * 8 > self.pool.len() && self.pool.len() > 1024 {
            self.compact();
        }
    }

    /// Move the live walks down over the garbage, in pool order, so the pool keeps its
    /// capacity instead of being allocated anew. A walk keeps its order, so the area
    /// pass visits every face's points in the same order as before: only the positions
    /// (`offset`, `he_pos`) change.
    fn compact(&mut self) {
        let mut by_offset: Vec<u32> = (0..self.n_slots() as u32)
            .filter(|&f| self.live[f as usize])
            .collect();
        by_offset.sort_unstable_by_key(|&f| self.offset[f as usize]);
        let mut next = 0usize;
        for f in by_offset {
            let start = self.offset[f as usize] as usize;
            let len = self.len[f as usize] as usize;
            if start != next {
                self.pool.copy_within(start..start + len, next);
                self.pool_tail.copy_within(start..start + len, next);
                self.pool_point.copy_within(start..start + len, next);
            }
            self.offset[f as usize] = next as u32;
            for k in next..next + len {
                self.he_pos[self.pool[k] as usize] = k as u32;
            }
            next += len;
        }
        self.pool.truncate(next);
        self.pool_tail.truncate(next);
        self.pool_point.truncate(next);
        self.garbage = 0;
    }

    /// After a full trace, whose pushes doubled the capacities: keep an eighth of
    /// headroom over what is used and return the rest.
    fn trim(&mut self) {
        fn fit<T>(v: &mut Vec<T>) {
            v.shrink_to(v.len() + v.len() / 8);
        }
        fit(&mut self.pool);
        fit(&mut self.pool_tail);
        fit(&mut self.pool_point);
        per_slot_arrays!(self, fit);
    }
}

/// Make room for `additional` more entries of `v` under the workspace's capacity policy
/// (`poredem_geometry::capacity`): the network's arrays grow by a few entries at a time
/// once built, and `Vec`'s doubling would leave up to half of them unused for the run.
pub(crate) fn reserve_eighth<T>(v: &mut Vec<T>, additional: usize) {
    poredem_geometry::capacity::grow_capacity_to(v, v.len() + additional);
}

/// The particles of an update: borrowed from the caller, or already written over the
/// network's own ([`PoreNetwork::update_filling`]).
enum NewPoses<'a> {
    Given(&'a [Ellipse]),
    InPlace,
}

/// Where the last [`PoreNetwork::update`] spent its wall-clock time.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct UpdateTimes {
    /// The whole update, checks included.
    pub total: std::time::Duration,
    /// The geometry pass: the crossing points of every contact at the new poses, then every
    /// face's area, centroid and class. The rest of `total` is the topology (checks,
    /// rotations, re-tracing, floaters and holes, pore numbering, the transition).
    pub geometry: std::time::Duration,
}

/// Reusable buffers of the update path, so a step allocates nothing in steady state.
#[derive(Clone, Debug, Default, serde::Serialize, serde::Deserialize)]
pub(crate) struct Scratch {
    pub walk: Vec<u32>,
    /// Per half-edge: `generation` when it is to be re-traced in this update.
    pub he_stamp: Vec<u32>,
    /// Per half-edge: its face before this update (valid where `he_stamp == generation`).
    pub he_old_face: Vec<u32>,
    pub node_stamp: Vec<u32>,
    pub generation: u32,
    pub touched: Vec<u32>,
    pub retired: Vec<u32>,
    pub created: Vec<u32>,
    /// Retired faces traced again unchanged (same slot); the arc rule still looks at them.
    pub revived: Vec<u32>,
    /// The previous step's crossing points of the revived faces' walks, one walk after
    /// the other in `revived` order: the crossing pass overwrites their pool entries, and
    /// the arc rule reads them afterwards (within one update only).
    #[serde(skip)]
    pub revived_points: Vec<DVec2>,
    /// The poses before this update of the particles whose rotation it changes (the
    /// touched ones), sorted by node: all of the previous poses that the arc rule reads.
    #[serde(skip)]
    pub touched_poses: Vec<(u32, Ellipse)>,
    pub retrace: Vec<u32>,
    pub removed_edges: Vec<u32>,
    pub node_sweep: Vec<f64>,
    /// Per-visit buffers of the area pass.
    #[serde(skip)]
    pub area: crate::measure::AreaScratch,
    /// One block of the parallel crossing pass (`PoreNetwork::compute_crossings`).
    #[serde(skip)]
    pub crossing_block: Vec<DVec2>,
    pub vanished_edges: Vec<u32>,
    pub appeared_pairs: Vec<(u32, u32)>,
    /// Floaters whose host changed or that started/stopped floating:
    /// (particle, host face before, host face after), NONE = not floating then.
    pub floater_changes: Vec<(u32, u32, u32)>,
    /// Surviving holes whose host changed: (hole face, host before, host after).
    pub hole_changes: Vec<(u32, u32, u32)>,
    pub sort_keys: Vec<(f64, u32, u32)>,
    pub candidates: Vec<(f64, u32)>,
    /// The update's candidate pores of the nearby search (`PoreNetwork::locate_nearby`):
    /// the pool, per face slot the generation that added it, the generation that built
    /// the pool, and how many of `floater_changes` it has taken in.
    #[serde(skip)]
    pub nearby_pool: Vec<crate::locate::NearbyCandidate>,
    #[serde(skip)]
    pub nearby_pool_in: Vec<u32>,
    #[serde(skip)]
    pub nearby_pool_built: u32,
    #[serde(skip)]
    pub nearby_hints_seen: usize,
    /// Searches over every pore that an update's nearby search could not spare (tests).
    #[serde(skip)]
    pub full_searches: u64,
    /// Wall-clock split of the last update (not part of the state).
    #[serde(skip)]
    pub times: UpdateTimes,
    /// Whether `Faces::bbox` is up to date for this step's geometry.
    pub bboxes_fresh: bool,
    /// Whether the bounding boxes of this update's created faces are up to date.
    pub created_bboxes_fresh: bool,
    /// Per face slot: generation of the update that computed `Faces::bbox` (the nearby
    /// search computes a host's box once per update, not once per member it locates).
    #[serde(skip)]
    pub bbox_in: Vec<u32>,
    /// Per face slot: generation in which the face's members must be located again.
    pub dirty_in: Vec<u32>,
    /// Per face slot: generation in which the face gained a new hole.
    pub gained_in: Vec<u32>,
    pub groups: crate::groups::GroupScratch,
    /// Kept pores renumbered by this update: (new index, old index).
    pub moved: Vec<(u32, u32)>,
    pub free_indices: Vec<u32>,
    /// Pore indices whose face changed in this update, and faces whose index changed.
    pub changed_indices: Vec<u32>,
    pub changed_faces: Vec<u32>,
    /// Members (floaters, then holes) grouped by host for the nesting check: per face slot
    /// the first member (valid where `nest_head_stamp == nest_stamp`), per member the next.
    pub nest_head: Vec<u32>,
    pub nest_head_stamp: Vec<u32>,
    pub nest_next: Vec<u32>,
    pub nest_stamp: u32,
}

impl Scratch {
    pub fn next_generation(&mut self) -> u32 {
        self.generation = self.generation.wrapping_add(1);
        if self.generation == 0 {
            self.he_stamp.iter_mut().for_each(|s| *s = 0);
            self.node_stamp.iter_mut().for_each(|s| *s = 0);
            self.generation = 1;
        }
        self.generation
    }
}

/// The half-edges leaving one node, counter-clockwise (its rotation). Most particles
/// touch at most six others, so the list lives inside the network's array of rotations
/// rather than in an allocation of its own: the load sum and the arc listings read every
/// node's rotation each step, in node order, and a pointer per node made that a cache
/// miss per node. Serialized as a sequence, like the `Vec` it replaced.
pub(crate) type Rotation = smallvec::SmallVec<[u32; 6]>;
// Six inline entries and the length in one 32-byte slot (smallvec's `union` feature).
const _: () = assert!(std::mem::size_of::<Rotation>() == 32);

/// The pore network of one step of a 2D packing inside a ring of segments.
///
/// Built from plain data by [`PoreNetwork::build`] and brought to the next step by
/// [`PoreNetwork::update`] with the contacts that appeared and vanished; see the crate
/// documentation for the construction, the conventions and an example.
#[derive(Clone, Debug, serde::Serialize, serde::Deserialize)]
pub struct PoreNetwork {
    pub(crate) space: NodeSpace,
    pub(crate) particles: Vec<Ellipse>,
    pub(crate) ring: Vec<DVec2>,
    pub(crate) prev_ring: Vec<DVec2>,
    // Half-edges: edge e owns half-edges 2e (lower node → higher node) and 2e + 1.
    pub(crate) he_to: Vec<u32>,
    pub(crate) he_slot: Vec<u32>,
    pub(crate) he_face: Vec<u32>,
    pub(crate) edge_live: Vec<bool>,
    pub(crate) free_edges: Vec<u32>,
    pub(crate) rotation: Vec<Rotation>,
    pub(crate) n_contacts: usize,
    pub(crate) faces: Faces,
    pub(crate) exterior: u32,
    pub(crate) holes: Vec<u32>,
    pub(crate) floaters: Vec<u32>,
    pub(crate) floater_host: Vec<u32>,
    pub(crate) floater_position: Vec<u32>,
    pub(crate) pore_face: Vec<u32>,
    pub(crate) prev_pore_face: Vec<u32>,
    pub(crate) pore_areas: Vec<f64>,
    pub(crate) pore_centroids: Vec<DVec2>,
    pub(crate) transition: Transition,
    pub(crate) scratch: Scratch,
    pub(crate) poisoned: bool,
}

pub(crate) fn check_particles(particles: &[Ellipse]) -> Result<(), PoreError> {
    // Fast pass without early exits; the detailed pass only runs to name a culprit.
    let mut all_valid = true;
    for p in particles {
        let c = p.centre();
        let sum = c.x + c.y + p.angle() + p.a() + p.b();
        all_valid &= sum.is_finite() & p.area().is_finite() & (p.b() > 0.0) & (p.b() <= p.a());
    }
    if all_valid {
        return Ok(());
    }
    for (i, p) in particles.iter().enumerate() {
        let bad = |field: &'static str, value: f64| PoreError::InvalidParticle {
            particle: i as u32,
            field,
            value,
        };
        let c = p.centre();
        if !c.x.is_finite() {
            return Err(bad("centre.x", c.x));
        }
        if !c.y.is_finite() {
            return Err(bad("centre.y", c.y));
        }
        if !p.angle().is_finite() {
            return Err(bad("angle", p.angle()));
        }
        if !(p.a().is_finite() && p.a() > 0.0) {
            return Err(bad("a", p.a()));
        }
        if !(p.b().is_finite() && p.b() > 0.0 && p.b() <= p.a()) {
            return Err(bad("b", p.b()));
        }
        if !p.area().is_finite() {
            // Semi-axes so large that the area π a b overflows.
            return Err(bad("a", p.a()));
        }
    }
    Ok(())
}

/// Ring checks done every step: size, finite vertices, no zero-length segment, positive
/// (counter-clockwise) signed area.
pub(crate) fn check_ring(ring: &[DVec2]) -> Result<(), PoreError> {
    let n = ring.len();
    let defect = |defect, segment: usize| PoreError::InvalidRing {
        defect,
        segment: segment as u32,
    };
    if n < 3 {
        return Err(defect(RingDefect::TooFewVertices, 0));
    }
    let mut twice_area = 0.0;
    for k in 0..n {
        let (p, q) = (ring[k], ring[(k + 1) % n]);
        if !p.is_finite() {
            return Err(defect(RingDefect::NonFiniteVertex, k));
        }
        if p == q {
            return Err(defect(RingDefect::ZeroLengthSegment, k));
        }
        twice_area += (p - ring[0]).perp_dot(q - ring[0]);
    }
    if twice_area.partial_cmp(&0.0) != Some(std::cmp::Ordering::Greater) {
        return Err(defect(RingDefect::NotCounterClockwise, 0));
    }
    Ok(())
}

/// O(n²) check that no two non-adjacent ring segments intersect (build time only).
pub(crate) fn check_ring_simple(ring: &[DVec2]) -> Result<(), PoreError> {
    let n = ring.len();
    let orient = |a: DVec2, b: DVec2, c: DVec2| (b - a).perp_dot(c - a);
    for i in 0..n {
        let (a, b) = (ring[i], ring[(i + 1) % n]);
        let (lo, hi) = (a.min(b), a.max(b));
        for j in i + 2..n {
            if i == 0 && j == n - 1 {
                continue; // adjacent through the closing vertex
            }
            let (c, d) = (ring[j], ring[(j + 1) % n]);
            if c.max(d).x < lo.x || c.min(d).x > hi.x || c.max(d).y < lo.y || c.min(d).y > hi.y {
                continue;
            }
            let (o1, o2) = (orient(a, b, c), orient(a, b, d));
            let (o3, o4) = (orient(c, d, a), orient(c, d, b));
            if o1 * o2 <= 0.0 && o3 * o4 <= 0.0 {
                return Err(PoreError::InvalidRing {
                    defect: RingDefect::SelfIntersecting,
                    segment: i as u32,
                });
            }
        }
    }
    Ok(())
}

impl PoreNetwork {
    /// Build the network of one step from scratch (the reference construction).
    ///
    /// - `particles`: the solid bodies (discs `a = b` or ellipses `a > b > 0`);
    /// - `ring`: the boundary's vertices, counter-clockwise; segment `k` runs from
    ///   `ring[k]` to `ring[k + 1]` (cyclically) with the interior on its left, and
    ///   consecutive segments are joined by implicit hinges;
    /// - `contacts`: every overlapping pair, particle–particle or particle–segment, each
    ///   once, in any order and either orientation. Hinges are not listed.
    ///
    /// The contact list must be complete: every pair of overlapping bodies listed (the
    /// construction trusts it; a missing contact makes the faces wrong, and where that
    /// is detectable — a covered ring vertex, a crossing point inside a third body —
    /// the build fails with a typed error).
    ///
    /// # Errors
    /// Invalid particles or ring, malformed contacts ([`PoreError::UnknownBody`],
    /// [`PoreError::SelfContact`], [`PoreError::SegmentPair`],
    /// [`PoreError::DuplicateContact`]), a listed pair that does not overlap
    /// ([`PoreError::NoOverlap`]), a pair with an ellipse overlapping deeper than
    /// [`crate::MAX_OVERLAP_RATIO`] of the smaller semi-minor axis
    /// ([`PoreError::OverlapTooDeep`]), [`PoreError::TripleOverlap`],
    /// [`PoreError::MissingVertexContact`], [`PoreError::Unlocated`].
    pub fn build(
        particles: &[Ellipse],
        ring: &[DVec2],
        contacts: &[[Body; 2]],
    ) -> Result<Self, PoreError> {
        check_particles(particles)?;
        check_ring(ring)?;
        check_ring_simple(ring)?;
        let space = NodeSpace {
            n_particles: particles.len() as u32,
            n_segments: ring.len() as u32,
        };
        let mut pairs = Vec::with_capacity(contacts.len());
        for &contact in contacts {
            pairs.push(normalise_contact(space, contact)?);
        }
        pairs.sort_unstable();
        for w in pairs.windows(2) {
            if w[0] == w[1] {
                return Err(PoreError::DuplicateContact {
                    a: space.body_of(w[0].0),
                    b: space.body_of(w[0].1),
                });
            }
        }
        let n_nodes = space.n_nodes();
        let mut net = PoreNetwork {
            space,
            particles: particles.to_vec(),
            ring: ring.to_vec(),
            prev_ring: ring.to_vec(),
            he_to: Vec::new(),
            he_slot: Vec::new(),
            he_face: Vec::new(),
            edge_live: Vec::new(),
            free_edges: Vec::new(),
            rotation: vec![Rotation::new(); n_nodes],
            n_contacts: 0,
            faces: Faces::default(),
            exterior: NONE,
            holes: Vec::new(),
            floaters: Vec::new(),
            floater_host: vec![NONE; space.n_particles as usize],
            floater_position: vec![NONE; space.n_particles as usize],
            pore_face: Vec::new(),
            prev_pore_face: Vec::new(),
            pore_areas: Vec::new(),
            pore_centroids: Vec::new(),
            transition: Transition::default(),
            scratch: Scratch::default(),
            poisoned: false,
        };
        net.scratch.node_stamp = vec![0; n_nodes];
        net.scratch.node_sweep = vec![0.0; n_nodes];
        let n_s = space.n_segments;
        net.reserve_edges(n_s as usize + pairs.len());
        for k in 0..n_s {
            net.add_edge(space.segment_node(k), space.segment_node((k + 1) % n_s));
        }
        for &(u, v) in &pairs {
            net.add_edge(u, v);
        }
        for node in 0..n_nodes as u32 {
            net.sort_rotation(node)?;
        }
        net.trace_all()?;
        net.faces.trim();
        net.compute_crossings()?;
        net.measure_all_faces()?;
        for f in 0..net.faces.n_slots() as u32 {
            if net.faces.live[f as usize] {
                net.faces.class[f as usize] = net.classify(f);
            }
        }
        net.scratch.bboxes_fresh = false;
        net.locate_all()?;
        net.check_members_not_nested()?;
        net.compute_pore_areas();
        net.number_pores();
        net.gather_pore_arrays();
        net.transition.set_identity(net.pore_face.len(), 0, 0);
        Ok(net)
    }

    /// Reserve the per-edge and per-half-edge arrays for `edges` edges and an eighth more.
    /// Removed edges are recycled, so the arrays only grow when the contact count passes
    /// its highest so far; reserving at build time instead of letting each `push` double
    /// the capacity keeps up to half of them from lying unused for a whole run (about
    /// 1 MB on 10,000 discs).
    fn reserve_edges(&mut self, edges: usize) {
        let edges = edges + edges / 8;
        let half_edges = 2 * edges;
        self.edge_live.reserve_exact(edges);
        for v in [
            &mut self.he_to,
            &mut self.he_slot,
            &mut self.he_face,
            &mut self.scratch.he_stamp,
            &mut self.scratch.he_old_face,
        ] {
            v.reserve_exact(half_edges);
        }
    }

    /// Bring the network to the next step: new particle poses and ring vertices, and the
    /// contacts that `appeared` and `vanished` since the last call (particle–particle or
    /// particle–segment, either orientation). Only the faces through bodies of changed
    /// contacts are traced again; every face's area is recomputed. Returns the step's
    /// [`Churn`](crate::Churn) counts; [`PoreNetwork::transition`] then gives the groups from the
    /// previous step's pores to the new ones, and [`PoreNetwork::transfer_fluid`] the new
    /// fluid contents.
    ///
    /// The result equals [`PoreNetwork::build`] on the new state (the tests check this on
    /// long random runs) as long as, between two calls, no crossing point travels across
    /// a whole lens (the quasi-static regime a DEM step is in).
    ///
    /// # Errors
    /// The errors of [`PoreNetwork::build`], plus [`PoreError::SizeChanged`] and
    /// [`PoreError::UnknownContact`]. Input errors (sizes, indices, duplicates, unknown
    /// vanished contacts, invalid values) leave the network unchanged; geometric errors
    /// found part-way (no overlap, triple overlap, …) leave it unusable
    /// ([`PoreError::NeedsRebuild`] on the next call) and it must be rebuilt.
    pub fn update(
        &mut self,
        particles: &[Ellipse],
        ring: &[DVec2],
        appeared: &[[Body; 2]],
        vanished: &[[Body; 2]],
    ) -> Result<crate::Churn, PoreError> {
        self.check_update(Some(particles), ring, appeared, vanished)?;
        self.keep_touched_poses();
        self.poisoned = true;
        self.apply_checked_update(NewPoses::Given(particles), ring)
    }

    /// [`PoreNetwork::update`] with the new particles written by `fill` over the
    /// network's own (into its emptied vector, one [`Ellipse`] per particle in order)
    /// instead of given as a slice, so that neither the caller nor the network keeps a
    /// second copy of the particles (40 bytes per particle, 0.37 MB on 10,000 discs). Same
    /// result and same errors as `update`. The ring and the changed contacts are checked
    /// before `fill` runs, and an error there leaves the network unchanged. A wrong count
    /// or an invalid pose from `fill` is found after it has overwritten the old poses, so
    /// it leaves the network unusable, as a geometric error does
    /// ([`PoreError::NeedsRebuild`] on the next call).
    ///
    /// # Errors
    /// As [`PoreNetwork::update`].
    pub fn update_filling(
        &mut self,
        fill: impl FnOnce(&mut Vec<Ellipse>),
        ring: &[DVec2],
        appeared: &[[Body; 2]],
        vanished: &[[Body; 2]],
    ) -> Result<crate::Churn, PoreError> {
        self.check_update(None, ring, appeared, vanished)?;
        self.keep_touched_poses();
        self.poisoned = true;
        let expected = self.particles.len();
        self.particles.clear();
        fill(&mut self.particles);
        if self.particles.len() != expected {
            return Err(PoreError::SizeChanged {
                what: "particles",
                expected,
                found: self.particles.len(),
            });
        }
        let start = std::time::Instant::now();
        check_particles(&self.particles)?;
        self.scratch.times.total += start.elapsed();
        self.apply_checked_update(NewPoses::InPlace, ring)
    }

    /// The update after its checks, with the network marked unusable until it succeeds.
    fn apply_checked_update(
        &mut self,
        poses: NewPoses<'_>,
        ring: &[DVec2],
    ) -> Result<crate::Churn, PoreError> {
        let start = std::time::Instant::now();
        self.apply_update(poses, ring)?;
        self.poisoned = false;
        self.scratch.times.total += start.elapsed();
        Ok(*self.transition.churn())
    }

    /// The previous poses of the particles this update touches (the bodies of the
    /// changed contacts, which `validate_changes` listed), sorted by node.
    fn keep_touched_poses(&mut self) {
        let mut poses = std::mem::take(&mut self.scratch.touched_poses);
        poses.clear();
        let space = self.space;
        let ends = self
            .scratch
            .vanished_edges
            .iter()
            .flat_map(|&e| [self.he_to[2 * e as usize], self.he_to[2 * e as usize + 1]])
            .chain(
                self.scratch
                    .appeared_pairs
                    .iter()
                    .flat_map(|&(u, v)| [u, v]),
            );
        for node in ends {
            if !space.is_segment(node) {
                poses.push((node, self.particles[node as usize]));
            }
        }
        poses.sort_unstable_by_key(|&(node, _)| node);
        poses.dedup_by_key(|&mut (node, _)| node);
        self.scratch.touched_poses = poses;
    }

    /// The input checks of an update, which leave the network unchanged: the new poses
    /// when given (`None` for [`PoreNetwork::update_filling`], which checks them after its
    /// `fill`), the ring and the changed contacts.
    fn check_update(
        &mut self,
        particles: Option<&[Ellipse]>,
        ring: &[DVec2],
        appeared: &[[Body; 2]],
        vanished: &[[Body; 2]],
    ) -> Result<(), PoreError> {
        let start = std::time::Instant::now();
        self.scratch.times = UpdateTimes::default();
        if self.poisoned {
            return Err(PoreError::NeedsRebuild);
        }
        if let Some(particles) = particles
            && particles.len() != self.particles.len()
        {
            return Err(PoreError::SizeChanged {
                what: "particles",
                expected: self.particles.len(),
                found: particles.len(),
            });
        }
        if ring.len() != self.ring.len() {
            return Err(PoreError::SizeChanged {
                what: "ring vertices",
                expected: self.ring.len(),
                found: ring.len(),
            });
        }
        if let Some(particles) = particles {
            check_particles(particles)?;
        }
        check_ring(ring)?;
        self.validate_changes(appeared, vanished)?;
        self.scratch.times.total = start.elapsed();
        Ok(())
    }

    /// Where the last [`PoreNetwork::update`] spent its time: the geometry pass (crossing
    /// points and face areas) and the whole update. Zero before the first update and after
    /// a failed one.
    pub fn last_update_times(&self) -> UpdateTimes {
        self.scratch.times
    }

    /// Check the changed contacts against the current graph without modifying it; fills
    /// `scratch.vanished_edges` and `scratch.appeared_pairs`.
    fn validate_changes(
        &mut self,
        appeared: &[[Body; 2]],
        vanished: &[[Body; 2]],
    ) -> Result<(), PoreError> {
        let space = self.space;
        let mut vanished_edges = std::mem::take(&mut self.scratch.vanished_edges);
        let mut appeared_pairs = std::mem::take(&mut self.scratch.appeared_pairs);
        vanished_edges.clear();
        appeared_pairs.clear();
        let result = (|| {
            for &contact in vanished {
                let (u, v) = normalise_contact(space, contact)?;
                match self.find_edge(u, v) {
                    Some(e) => vanished_edges.push(e),
                    None => {
                        return Err(PoreError::UnknownContact {
                            a: space.body_of(u),
                            b: space.body_of(v),
                        });
                    }
                }
            }
            vanished_edges.sort_unstable();
            for w in vanished_edges.windows(2) {
                if w[0] == w[1] {
                    let h = 2 * w[0] as usize;
                    return Err(PoreError::DuplicateContact {
                        a: space.body_of(self.he_to[h + 1]),
                        b: space.body_of(self.he_to[h]),
                    });
                }
            }
            for &contact in appeared {
                let (u, v) = normalise_contact(space, contact)?;
                if let Some(e) = self.find_edge(u, v)
                    && vanished_edges.binary_search(&e).is_err()
                {
                    return Err(PoreError::DuplicateContact {
                        a: space.body_of(u),
                        b: space.body_of(v),
                    });
                }
                appeared_pairs.push((u, v));
            }
            appeared_pairs.sort_unstable();
            for w in appeared_pairs.windows(2) {
                if w[0] == w[1] {
                    return Err(PoreError::DuplicateContact {
                        a: space.body_of(w[0].0),
                        b: space.body_of(w[0].1),
                    });
                }
            }
            Ok(())
        })();
        self.scratch.vanished_edges = vanished_edges;
        self.scratch.appeared_pairs = appeared_pairs;
        result
    }

    /// The update proper, after validation.
    fn apply_update(&mut self, particles: NewPoses<'_>, ring: &[DVec2]) -> Result<(), PoreError> {
        if let NewPoses::Given(particles) = particles {
            self.particles.copy_from_slice(particles);
        }
        std::mem::swap(&mut self.ring, &mut self.prev_ring);
        self.ring.copy_from_slice(ring);
        let generation = self.scratch.next_generation();
        if generation == 1 {
            // Stamps wrapped round (or the first update): clear the face stamps too.
            self.faces.created_in.iter_mut().for_each(|s| *s = 0);
            self.faces.retired_in.iter_mut().for_each(|s| *s = 0);
            self.scratch.bbox_in.iter_mut().for_each(|s| *s = 0);
            self.scratch.nearby_pool_in.iter_mut().for_each(|s| *s = 0);
            self.scratch.nearby_pool_built = 0;
            self.scratch.dirty_in.iter_mut().for_each(|s| *s = 0);
            self.scratch.gained_in.iter_mut().for_each(|s| *s = 0);
        }
        self.scratch.bboxes_fresh = false;
        self.scratch.created_bboxes_fresh = false;
        let n_made = self.scratch.appeared_pairs.len();
        let n_broken = self.scratch.vanished_edges.len();

        // 1. Bodies whose rotation changes; every face through them is retired.
        let mut touched = std::mem::take(&mut self.scratch.touched);
        touched.clear();
        for i in 0..n_broken {
            let e = self.scratch.vanished_edges[i] as usize;
            for node in [self.he_to[2 * e], self.he_to[2 * e + 1]] {
                self.touch(node, generation, &mut touched);
            }
        }
        for i in 0..n_made {
            let (u, v) = self.scratch.appeared_pairs[i];
            self.touch(u, generation, &mut touched);
            self.touch(v, generation, &mut touched);
        }
        self.scratch.retired.clear();
        self.scratch.retrace.clear();
        self.scratch.created.clear();
        self.scratch.floater_changes.clear();
        self.scratch.hole_changes.clear();
        for &node in &touched {
            for i in 0..self.rotation[node as usize].len() {
                let h = self.rotation[node as usize][i];
                for half in [h, h ^ 1] {
                    let f = self.he_face[half as usize];
                    self.retire_face(f, generation);
                }
            }
        }
        // 2. Remove vanished edges, add appeared ones.
        self.scratch.removed_edges.clear();
        for i in 0..n_broken {
            let e = self.scratch.vanished_edges[i];
            self.remove_edge(e);
            self.scratch.removed_edges.push(e);
        }
        for i in 0..n_made {
            let (u, v) = self.scratch.appeared_pairs[i];
            let e = self.add_edge(u, v);
            for h in [2 * e, 2 * e + 1] {
                self.scratch.he_stamp[h as usize] = generation;
                self.scratch.he_old_face[h as usize] = NONE;
                self.scratch.retrace.push(h);
            }
        }
        // 3. The changed rotations, from the new geometry of the contacts there.
        for &node in &touched {
            if let Err(error) = self.sort_rotation(node) {
                self.scratch.touched = touched;
                return Err(error);
            }
        }
        self.scratch.touched = touched;
        // 4. Trace the faces through the retired half-edges again, then the geometry of
        //    every contact at the new poses (also written in walk order).
        self.retrace(generation)?;
        self.keep_revived_points();
        let geometry = std::time::Instant::now();
        self.compute_crossings()?;
        // 5. Areas of every face; class changes of surviving faces become re-creations.
        self.measure_all_faces()?;
        self.scratch.times.geometry = geometry.elapsed();
        for i in 0..self.scratch.created.len() {
            let f = self.scratch.created[i];
            self.faces.class[f as usize] = self.classify(f);
        }
        self.reclassify_survivors(generation);
        // 6. Floaters and holes, then areas of the pores holding them.
        self.update_floaters_and_holes(generation)?;
        self.check_members_not_nested()?;
        self.compute_pore_areas();
        self.renumber_pores();
        self.gather_pore_arrays();
        // 7. The transition from the previous step, then the previous numbering is
        //    brought level with the new one.
        self.build_transition(n_made, n_broken);
        self.sync_previous_numbering();
        // 8. Free what the previous step needed.
        for i in 0..self.scratch.removed_edges.len() {
            let e = self.scratch.removed_edges[i];
            self.he_to[2 * e as usize] = NONE;
            self.he_to[2 * e as usize + 1] = NONE;
            self.free_edges.push(e);
        }
        let retired = std::mem::take(&mut self.scratch.retired);
        self.faces.release(&retired);
        self.scratch.retired = retired;
        Ok(())
    }

    #[inline]
    fn touch(&mut self, node: u32, generation: u32, touched: &mut Vec<u32>) {
        if self.scratch.node_stamp[node as usize] != generation {
            self.scratch.node_stamp[node as usize] = generation;
            touched.push(node);
        }
    }

    /// Mark a live face as retired in this update and queue its half-edges for tracing.
    pub(crate) fn retire_face(&mut self, f: u32, generation: u32) {
        if f == NONE || self.faces.retired_in[f as usize] == generation {
            return;
        }
        self.faces.retired_in[f as usize] = generation;
        self.faces.live[f as usize] = false;
        self.scratch.retired.push(f);
        let start = self.faces.offset[f as usize] as usize;
        let len = self.faces.len[f as usize] as usize;
        for i in start..start + len {
            let h = self.faces.pool[i];
            self.scratch.he_stamp[h as usize] = generation;
            self.scratch.he_old_face[h as usize] = f;
            self.scratch.retrace.push(h);
        }
    }

    /// The face a half-edge belonged to before the current update.
    #[inline]
    pub(crate) fn old_face_of(&self, h: u32) -> u32 {
        if self.scratch.he_stamp[h as usize] == self.scratch.generation {
            self.scratch.he_old_face[h as usize]
        } else {
            self.he_face[h as usize]
        }
    }

    /// Copy the per-face pore data into the compact per-pore arrays.
    pub(crate) fn gather_pore_arrays(&mut self) {
        self.pore_areas.clear();
        self.pore_centroids.clear();
        for &f in &self.pore_face {
            self.pore_areas.push(self.faces.area[f as usize]);
            self.pore_centroids.push(self.faces.centroid[f as usize]);
        }
    }

    /// Number pores `0..n` in ascending slot order (build).
    pub(crate) fn number_pores(&mut self) {
        self.pore_face.clear();
        for f in 0..self.faces.n_slots() {
            self.faces.pore_index[f] = NONE;
            if self.faces.live[f] && self.faces.class[f] == FaceClass::Pore {
                self.faces.pore_index[f] = self.pore_face.len() as u32;
                self.pore_face.push(f as u32);
            }
            self.faces.prev_pore_index[f] = self.faces.pore_index[f];
        }
        self.prev_pore_face.clone_from(&self.pore_face);
    }

    /// Keep the indices of surviving pores; free the retired pores' indices, give created
    /// pores free indices, then fill the remaining holes with the last pores so the
    /// numbering stays `0..n`. Renumbered survivors are recorded in `scratch.moved`.
    /// Work is proportional to the number of retired and created faces.
    pub(crate) fn renumber_pores(&mut self) {
        let scratch = &mut self.scratch;
        let faces = &mut self.faces;
        scratch.moved.clear();
        scratch.free_indices.clear();
        scratch.changed_indices.clear();
        scratch.changed_faces.clear();
        for &f in &scratch.retired {
            let i = faces.pore_index[f as usize];
            if i != NONE {
                faces.pore_index[f as usize] = NONE;
                self.pore_face[i as usize] = NONE;
                scratch.free_indices.push(i);
                scratch.changed_indices.push(i);
                scratch.changed_faces.push(f);
            }
        }
        scratch.free_indices.sort_unstable_by(|a, b| b.cmp(a));
        for &f in &scratch.created {
            if faces.class[f as usize] != FaceClass::Pore {
                continue;
            }
            // The smallest free index (the list is in descending order), else a new one.
            let i = match scratch.free_indices.pop() {
                Some(i) => i,
                None => {
                    self.pore_face.push(NONE);
                    (self.pore_face.len() - 1) as u32
                }
            };
            self.pore_face[i as usize] = f;
            faces.pore_index[f as usize] = i;
            scratch.changed_indices.push(i);
            scratch.changed_faces.push(f);
        }
        // Fill the holes left (ascending) with the pores at the end.
        scratch.free_indices.reverse();
        for &hole in &scratch.free_indices {
            while self.pore_face.last() == Some(&NONE) {
                self.pore_face.pop();
            }
            if hole as usize >= self.pore_face.len() {
                break;
            }
            let last = (self.pore_face.len() - 1) as u32;
            let f = self.pore_face[last as usize];
            self.pore_face.pop();
            self.pore_face[hole as usize] = f;
            faces.pore_index[f as usize] = hole;
            scratch.changed_indices.push(hole);
            scratch.changed_indices.push(last);
            scratch.changed_faces.push(f);
            if faces.created_in[f as usize] != scratch.generation {
                scratch.moved.push((hole, last));
            }
        }
        while self.pore_face.last() == Some(&NONE) {
            self.pore_face.pop();
        }
    }

    /// After the transition: the previous numbering becomes the current one (only the
    /// entries this update changed are touched).
    pub(crate) fn sync_previous_numbering(&mut self) {
        self.prev_pore_face.resize(self.pore_face.len(), NONE);
        for &i in &self.scratch.changed_indices {
            if (i as usize) < self.pore_face.len() {
                self.prev_pore_face[i as usize] = self.pore_face[i as usize];
            }
        }
        for &f in &self.scratch.changed_faces {
            self.faces.prev_pore_index[f as usize] = self.faces.pore_index[f as usize];
        }
    }

    /// New fluid contents `new_w` (one per pore of this step) from the previous step's
    /// `old_w`, through the last transition and this step's pore areas (see
    /// [`Transition::transfer`]).
    ///
    /// # Errors
    /// As [`Transition::transfer`].
    pub fn transfer_fluid(&self, old_w: &[f64], new_w: &mut Vec<f64>) -> Result<(), PoreError> {
        self.transition.transfer(old_w, &self.pore_areas, new_w)
    }

    /// Pore area = its walk's area + its holes' walk areas (negative) − its floaters'
    /// areas (SPEC §4).
    pub(crate) fn compute_pore_areas(&mut self) {
        for f in 0..self.faces.n_slots() {
            if self.faces.live[f] {
                self.faces.area[f] = if self.faces.class[f] == FaceClass::Pore {
                    self.faces.walk_area[f]
                } else {
                    0.0
                };
            }
        }
        for &h in &self.holes {
            let host = self.faces.host[h as usize];
            self.faces.area[host as usize] += self.faces.walk_area[h as usize];
        }
        for &p in &self.floaters {
            let host = self.floater_host[p as usize];
            self.faces.area[host as usize] -= self.particles[p as usize].area();
        }
    }
}

/// A contact as an ordered node pair `(lower, higher)`, validated.
pub(crate) fn normalise_contact(
    space: NodeSpace,
    contact: [Body; 2],
) -> Result<(u32, u32), PoreError> {
    let node = |body: Body| {
        space.node_of(body).ok_or(PoreError::UnknownBody {
            body,
            n_particles: space.n_particles,
            n_segments: space.n_segments,
        })
    };
    let (u, v) = (node(contact[0])?, node(contact[1])?);
    if u == v {
        return Err(PoreError::SelfContact { body: contact[0] });
    }
    if space.is_segment(u) && space.is_segment(v) {
        return Err(PoreError::SegmentPair {
            a: contact[0],
            b: contact[1],
        });
    }
    Ok((u.min(v), u.max(v)))
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A face slot and its walk: each entry's half-edge, tail node and crossing point.
    type Walk = (u32, Vec<(u32, u32, DVec2)>);

    /// The walk of every live face.
    fn live_walks(faces: &Faces) -> Vec<Walk> {
        (0..faces.n_slots() as u32)
            .filter(|&f| faces.live[f as usize])
            .map(|f| {
                let (walk, tails, points) = faces.walk_tails_points(f);
                let entries = walk
                    .iter()
                    .zip(tails)
                    .zip(points)
                    .map(|((&h, &t), &p)| (h, t, p))
                    .collect();
                (f, entries)
            })
            .collect()
    }

    #[test]
    fn compaction_keeps_every_live_walk_in_place_of_the_garbage_without_reallocating() {
        // 500 faces of 8 half-edges; half-edge h ends at node h / 2 and crosses at (h, 0).
        let he_to: Vec<u32> = (0..4000u32).map(|h| h / 2).collect();
        let mut faces = Faces::default();
        for k in 0..500u32 {
            let walk: Vec<u32> = (8 * k..8 * k + 8).collect();
            faces.allocate(&walk, &he_to);
        }
        for (k, p) in faces.pool_point.iter_mut().enumerate() {
            *p = DVec2::new(faces.pool[k] as f64, 0.0);
        }
        let before = live_walks(&faces);
        let capacity = faces.pool.capacity();
        // Retire every third face: a third of the pool becomes garbage, past the eighth
        // that triggers the compaction.
        let retired: Vec<u32> = (0..500u32).filter(|f| f % 3 == 0).collect();
        for &f in &retired {
            faces.live[f as usize] = false;
        }
        faces.release(&retired);
        assert_eq!(faces.garbage, 0, "compacted");
        assert_eq!(faces.pool.len(), 8 * (500 - retired.len()));
        assert_eq!(faces.live_entries(), faces.pool.len());
        assert_eq!(faces.pool.capacity(), capacity, "moved in place");
        let after = live_walks(&faces);
        let kept: Vec<_> = before.into_iter().filter(|(f, _)| f % 3 != 0).collect();
        assert_eq!(after, kept, "same faces, same walks, tails and points");
        for (k, &h) in faces.pool.iter().enumerate() {
            assert_eq!(faces.he_pos[h as usize], k as u32, "half-edge {h}");
        }
        // A new face reuses a freed slot and appends its walk.
        let f = faces.allocate(&[1, 2, 3], &he_to);
        assert!(retired.contains(&f));
        assert_eq!(faces.walk(f), &[1, 2, 3]);
        assert_eq!(faces.pool.len(), 8 * (500 - retired.len()) + 3);
    }

    #[test]
    fn a_buffer_grows_by_an_eighth_not_by_doubling() {
        let mut v: Vec<u64> = vec![0; 800];
        reserve_eighth(&mut v, 1);
        assert!(
            v.capacity() >= 801 && v.capacity() < 1000,
            "{}",
            v.capacity()
        );
        let capacity = v.capacity();
        reserve_eighth(&mut v, 1);
        assert_eq!(v.capacity(), capacity, "room left: no reallocation");
    }
}
