//! Read-only views of a [`PoreNetwork`]: pores, their boundaries, holes and floaters,
//! null faces, conduits, exposed arcs for pressure forces, and Euler's formula.
//!
//! Everything here is computed from the network's flat arrays on the fly (iterators, no
//! allocation) so the fluid side can read a step's network without copying it.

use glam::DVec2;

use crate::Body;
use crate::body::NONE;
use crate::groups::UnionFind;
use crate::network::{FaceClass, PoreNetwork};
use crate::transition::{Churn, Transition};

/// One directed edge of a face's boundary walk (the face lies on its left).
#[derive(
    Clone, Copy, Debug, PartialEq, Eq, Hash, PartialOrd, Ord, serde::Serialize, serde::Deserialize,
)]
pub struct HalfEdge {
    /// Tail body.
    pub from: Body,
    /// Head body.
    pub to: Body,
}

/// A conduit (dual edge) across one particle–particle contact, between the pores on its
/// two sides.
#[derive(Clone, Copy, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct Conduit {
    /// The two pores (indices of this step), `pores[0]` on the left of
    /// `contact[0] → contact[1]`.
    pub pores: [u32; 2],
    /// Distance between the two pores' centre-polygon centroids (m).
    pub length: f64,
    /// The contact it crosses.
    pub contact: [Body; 2],
}

/// An arc of a body's outline exposed to one pore's fluid.
///
/// The arc runs counter-clockwise about the body from `start` to `end` (for a segment:
/// along its inner side, from the higher position to the lower). A uniform pressure `u`
/// on it gives the force `u·t·R₉₀(end − start)` and the torque
/// `u·t·(|end − c|² − |start − c|²)/2` about the body's centre `c` (SPEC §5). A floater's
/// whole outline is one arc with `start == end` and `whole_outline` set: its net force
/// and torque are zero by construction.
#[derive(Clone, Copy, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct ExposedArc {
    /// The body (particle or ring segment).
    pub body: Body,
    /// The pore whose fluid acts on the arc (index of this step).
    pub pore: u32,
    /// Counter-clockwise start point.
    pub start: DVec2,
    /// Counter-clockwise end point.
    pub end: DVec2,
    /// `true` for a floater's whole outline.
    pub whole_outline: bool,
}

/// Counts of Euler's formula `V − E + F = 1 + C` for the traced graph.
#[derive(Clone, Copy, Debug, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
pub struct EulerCounts {
    /// Vertices: particles + ring segments.
    pub vertices: usize,
    /// Edges: contacts + hinges.
    pub edges: usize,
    /// Faces: pores + null faces + the exterior (a cluster's outer walk is not a face).
    pub faces: usize,
    /// Connected components, floaters included.
    pub components: usize,
}

impl EulerCounts {
    /// Whether `V − E + F = 1 + C`.
    pub fn holds(&self) -> bool {
        self.vertices as i64 - self.edges as i64 + self.faces as i64 == 1 + self.components as i64
    }
}

/// A traced face: its walk and the area of the walk alone.
#[derive(Clone, Copy, Debug)]
pub struct FaceView<'a> {
    net: &'a PoreNetwork,
    face: u32,
}

impl<'a> FaceView<'a> {
    /// The boundary walk, face on the left.
    pub fn boundary(&self) -> impl ExactSizeIterator<Item = HalfEdge> + 'a {
        let net = self.net;
        net.faces
            .walk(self.face)
            .iter()
            .map(move |&h| net.half_edge(h))
    }

    /// What the face is (pore, hole, null face, exterior).
    pub fn class(&self) -> FaceClass {
        self.net.faces.class[self.face as usize]
    }

    /// Number of half-edges in the walk.
    pub fn len(&self) -> usize {
        self.net.faces.len[self.face as usize] as usize
    }

    /// Whether the walk is empty (never, for a traced face).
    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }

    /// Area of the walk by the construction of SPEC §4 (m²): positive for a pore's outer
    /// walk, exactly 0 for a null face, minus the enclosed area for a cluster's outer walk.
    pub fn walk_area(&self) -> f64 {
        self.net.faces.walk_area[self.face as usize]
    }

    /// Centroid of the walk's polygon (centres and crossing points).
    pub fn centroid(&self) -> DVec2 {
        self.net.faces.centroid[self.face as usize]
    }

    /// The crossing points X(h) of the walk, in order (the pore-side polygon vertices
    /// other than the particle centres).
    pub fn crossing_points(&self) -> impl ExactSizeIterator<Item = DVec2> + 'a {
        self.net
            .faces
            .walk_tails_points(self.face)
            .2
            .iter()
            .copied()
    }
}

/// A pore of this step.
#[derive(Clone, Copy, Debug)]
pub struct PoreView<'a> {
    net: &'a PoreNetwork,
    index: u32,
}

impl<'a> PoreView<'a> {
    /// Index of the pore in this step.
    pub fn index(&self) -> usize {
        self.index as usize
    }

    fn face(&self) -> u32 {
        self.net.pore_face[self.index as usize]
    }

    /// Void area (m²): walk area, minus the clusters and floaters inside.
    pub fn area(&self) -> f64 {
        self.net.pore_areas[self.index as usize]
    }

    /// Centroid of the outer walk's centre polygon (centres and crossing points).
    pub fn centroid(&self) -> DVec2 {
        self.net.pore_centroids[self.index as usize]
    }

    /// The outer boundary walk.
    pub fn boundary(&self) -> FaceView<'a> {
        FaceView {
            net: self.net,
            face: self.face(),
        }
    }

    /// Outer walks of the floating clusters inside this pore.
    pub fn holes(&self) -> impl Iterator<Item = FaceView<'a>> + 'a {
        let net = self.net;
        let face = self.face();
        net.holes
            .iter()
            .filter(move |&&h| net.faces.host[h as usize] == face)
            .map(move |&h| FaceView { net, face: h })
    }

    /// Floaters (particles without contacts) inside this pore.
    pub fn floaters(&self) -> impl Iterator<Item = u32> + 'a {
        let net = self.net;
        let face = self.face();
        net.floaters
            .iter()
            .copied()
            .filter(move |&p| net.floater_host[p as usize] == face)
    }
}

impl PoreNetwork {
    #[inline]
    pub(crate) fn half_edge(&self, h: u32) -> HalfEdge {
        HalfEdge {
            from: self.space.body_of(self.tail_node(h)),
            to: self.space.body_of(self.he_to[h as usize]),
        }
    }

    /// Pore index of face `f` in this step, holes resolved to their host; NONE for null
    /// faces and the exterior.
    #[inline]
    pub(crate) fn pore_of_face(&self, f: u32) -> u32 {
        let faces = &self.faces;
        match faces.class[f as usize] {
            FaceClass::Pore => faces.pore_index[f as usize],
            FaceClass::Hole => faces.pore_index[faces.host[f as usize] as usize],
            _ => NONE,
        }
    }

    /// Number of particles.
    pub fn n_particles(&self) -> usize {
        self.space.n_particles as usize
    }

    /// Number of ring segments (= ring vertices).
    pub fn n_segments(&self) -> usize {
        self.space.n_segments as usize
    }

    /// Number of contacts (particle–particle and particle–segment; hinges not counted).
    pub fn n_contacts(&self) -> usize {
        self.n_contacts
    }

    /// Number of pores.
    pub fn n_pores(&self) -> usize {
        self.pore_face.len()
    }

    /// Pore areas (m², 2D), one per pore. Multiply by the thickness for volumes.
    pub fn pore_areas(&self) -> &[f64] {
        &self.pore_areas
    }

    /// Centre-polygon centroid of each pore's outer walk.
    pub fn pore_centroids(&self) -> &[DVec2] {
        &self.pore_centroids
    }

    /// Pore `j` (`j < n_pores()`).
    pub fn pore(&self, j: usize) -> PoreView<'_> {
        assert!(j < self.n_pores(), "pore {j} of {}", self.n_pores());
        PoreView {
            net: self,
            index: j as u32,
        }
    }

    /// All pores in index order.
    pub fn pores(&self) -> impl ExactSizeIterator<Item = PoreView<'_>> + '_ {
        (0..self.n_pores() as u32).map(move |index| PoreView { net: self, index })
    }

    /// The null faces (a particle covering a ring vertex).
    pub fn null_faces(&self) -> impl Iterator<Item = FaceView<'_>> + '_ {
        (0..self.faces.n_slots() as u32)
            .filter(move |&f| {
                self.faces.live[f as usize] && self.faces.class[f as usize] == FaceClass::Null
            })
            .map(move |face| FaceView { net: self, face })
    }

    /// Floating clusters: each outer walk (a hole) with the pore holding it.
    pub fn holes(&self) -> impl ExactSizeIterator<Item = (FaceView<'_>, u32)> + '_ {
        self.holes.iter().map(move |&h| {
            (
                FaceView { net: self, face: h },
                self.faces.pore_index[self.faces.host[h as usize] as usize],
            )
        })
    }

    /// Floaters: each particle without contacts with the pore holding it.
    pub fn floaters(&self) -> impl ExactSizeIterator<Item = (u32, u32)> + '_ {
        self.floaters.iter().map(move |&p| {
            (
                p,
                self.faces.pore_index[self.floater_host[p as usize] as usize],
            )
        })
    }

    /// Number of contacts of a body (hinges included for a segment).
    pub fn degree(&self, body: Body) -> usize {
        self.space
            .node_of(body)
            .map_or(0, |n| self.rotation[n as usize].len())
    }

    /// Particles with exactly one contact (dangling).
    pub fn dangling_particles(&self) -> impl Iterator<Item = u32> + '_ {
        (0..self.space.n_particles).filter(move |&p| self.rotation[p as usize].len() == 1)
    }

    /// The contacts of this step (particle–particle and particle–segment), lower body
    /// first.
    pub fn contacts(&self) -> impl Iterator<Item = [Body; 2]> + '_ {
        let n_s = self.space.n_segments as usize;
        (0..self.edge_live.len()).filter_map(move |e| {
            if !self.edge_live[e] || (e < n_s) {
                return None;
            }
            Some([
                self.space.body_of(self.he_to[2 * e + 1]),
                self.space.body_of(self.he_to[2 * e]),
            ])
        })
    }

    /// One conduit across every particle–particle contact whose two sides are different
    /// pores (none across hinges, particle–segment contacts, to null faces, or across a
    /// dangling contact with the same pore on both sides). A cluster's outer walk counts
    /// as the pore holding it.
    pub fn conduits(&self) -> impl Iterator<Item = Conduit> + '_ {
        let n_s = self.space.n_segments as usize;
        (n_s..self.edge_live.len()).filter_map(move |e| {
            if !self.edge_live[e] {
                return None;
            }
            let (u, v) = (self.he_to[2 * e + 1], self.he_to[2 * e]);
            if self.space.is_segment(v) {
                return None;
            }
            let a = self.pore_of_face(self.he_face[2 * e]);
            let b = self.pore_of_face(self.he_face[2 * e + 1]);
            if a == NONE || b == NONE || a == b {
                return None;
            }
            Some(Conduit {
                pores: [a, b],
                length: self.pore_centroids[a as usize].distance(self.pore_centroids[b as usize]),
                contact: [self.space.body_of(u), self.space.body_of(v)],
            })
        })
    }

    /// Every exposed arc of this step (particles and segments on pore and hole walks,
    /// floaters' whole outlines), each with its pore. Summed per pore they are the
    /// pressure loads on the bodies; see [`ExposedArc`].
    pub fn exposed_arcs(&self) -> ExposedArcs<'_> {
        ExposedArcs {
            net: self,
            face: 0,
            visit: 0,
            tails: &[],
            points: &[],
            pore: NONE,
            floater: 0,
        }
    }

    /// The same arcs as [`PoreNetwork::exposed_arcs`], grouped by body (particles in index
    /// order, then the segments) and each body's counter-clockwise along its outline, in
    /// the order of its rotation (SPEC §4). Between two consecutive arcs of a particle lies
    /// the lens of one contact, or several contacts with null faces between them; a load
    /// summation that closes each outline over its contacts needs no sort then.
    pub fn exposed_arcs_in_outline_order(&self) -> OutlineArcs<'_> {
        self.exposed_arcs_in_outline_order_from(0)
    }

    /// The arcs of [`PoreNetwork::exposed_arcs_in_outline_order`] from the first arc of
    /// body node `node` on (node `i` is particle `i`, node `n_particles + k` segment `k`),
    /// so a caller can read the arcs of a run of bodies again without listing those
    /// before it. Empty from `node` at or past the number of bodies.
    pub fn exposed_arcs_in_outline_order_from(&self, node: usize) -> OutlineArcs<'_> {
        OutlineArcs {
            net: self,
            node,
            slot: 0,
        }
    }

    /// The transition from the previous step (identity right after [`PoreNetwork::build`]).
    pub fn transition(&self) -> &Transition {
        &self.transition
    }

    /// Churn counts of the last update.
    pub fn churn(&self) -> &Churn {
        self.transition.churn()
    }

    /// Counts of Euler's formula for the traced graph (components by union-find, O(N)).
    pub fn euler_counts(&self) -> EulerCounts {
        let n = self.space.n_nodes();
        let mut uf = UnionFind::default();
        uf.reset(n);
        let mut edges = 0;
        for e in 0..self.edge_live.len() {
            if self.edge_live[e] {
                edges += 1;
                uf.union(self.he_to[2 * e], self.he_to[2 * e + 1]);
            }
        }
        let components = (0..n as u32).filter(|&x| uf.find(x) == x).count();
        let faces = (0..self.faces.n_slots())
            .filter(|&f| self.faces.live[f] && self.faces.class[f] != FaceClass::Hole)
            .count();
        EulerCounts {
            vertices: n,
            edges,
            faces,
            components,
        }
    }

    /// The particles this network was built or last updated with.
    pub fn particles(&self) -> &[poredem_geometry::Ellipse] {
        &self.particles
    }

    /// The ring vertices this network was built or last updated with.
    pub fn ring(&self) -> &[DVec2] {
        &self.ring
    }
}

/// Iterator over [`PoreNetwork::exposed_arcs_in_outline_order`]: node by node, each
/// node's rotation in order. The walk through face f leaves node b by half-edge e and
/// arrived by the twin of e's counter-clockwise successor e′ in b's rotation (the walk's
/// `next` turns clockwise), so the arc on f runs counter-clockwise from X(e) to X(twin e′),
/// and the lens of contact e′ follows it.
#[derive(Clone, Debug)]
pub struct OutlineArcs<'a> {
    net: &'a PoreNetwork,
    /// Node being listed.
    node: usize,
    /// Next position in its rotation.
    slot: usize,
}

impl Iterator for OutlineArcs<'_> {
    type Item = ExposedArc;

    // Inlined into the caller's loop (the load plan's gathering, another crate).
    #[inline]
    fn next(&mut self) -> Option<ExposedArc> {
        let net = self.net;
        let n_nodes = net.space.n_nodes();
        while self.node < n_nodes {
            let node = self.node;
            let rotation = &net.rotation[node];
            if rotation.is_empty() {
                self.node += 1;
                self.slot = 0;
                match net.floater_arc(node) {
                    Some(arc) => return Some(arc),
                    None => continue,
                }
            }
            while self.slot < rotation.len() {
                let j = self.slot;
                self.slot += 1;
                if let Some(arc) = net.outline_arc(node, rotation, j) {
                    return Some(arc);
                }
            }
            self.node += 1;
            self.slot = 0;
        }
        None
    }
}

impl PoreNetwork {
    /// Calls `visit` on the arcs of [`PoreNetwork::exposed_arcs_in_outline_order`] of the
    /// body nodes in `nodes` (clamped to the bodies), in that order: the same arcs as the
    /// iterator, by internal iteration, which a caller that reads them every step (a load
    /// sum) runs as one loop per body.
    pub fn for_each_exposed_arc_in_outline_order(
        &self,
        nodes: std::ops::Range<usize>,
        mut visit: impl FnMut(ExposedArc),
    ) {
        let end = nodes.end.min(self.space.n_nodes());
        for node in nodes.start..end {
            let rotation = &self.rotation[node];
            if rotation.is_empty() {
                if let Some(arc) = self.floater_arc(node) {
                    visit(arc);
                }
                continue;
            }
            for j in 0..rotation.len() {
                if let Some(arc) = self.outline_arc(node, rotation, j) {
                    visit(arc);
                }
            }
        }
    }

    /// The whole outline of a floater (a particle without contacts, inside a pore), or
    /// `None` for a node without contacts outside any pore (an isolated segment cannot
    /// be one).
    #[inline(always)]
    fn floater_arc(&self, node: usize) -> Option<ExposedArc> {
        let host = match self.floater_host.get(node) {
            Some(&host) if host != NONE => host,
            _ => return None,
        };
        let point = self.particles[node].outline_point(0.0);
        Some(ExposedArc {
            body: Body::Particle(node as u32),
            pore: self.faces.pore_index[host as usize],
            start: point,
            end: point,
            whole_outline: true,
        })
    }

    /// The arc of `node` after position `j` of its (non-empty) `rotation`, if it bounds a
    /// pore or a hole and is not a single point.
    #[inline(always)]
    fn outline_arc(&self, node: usize, rotation: &[u32], j: usize) -> Option<ExposedArc> {
        let leaving = rotation[j];
        let successor = rotation[if j + 1 == rotation.len() { 0 } else { j + 1 }];
        let face = self.he_face[leaving as usize];
        if !matches!(
            self.faces.class[face as usize],
            FaceClass::Pore | FaceClass::Hole
        ) {
            return None;
        }
        let (start, end) = (self.crossing(leaving), self.crossing(successor ^ 1));
        if start == end {
            return None;
        }
        Some(ExposedArc {
            body: self.space.body_of(node as u32),
            pore: self.pore_of_face(face),
            start,
            end,
            whole_outline: false,
        })
    }
}

/// Iterator over [`PoreNetwork::exposed_arcs`]. It reads each walk's tails and crossing
/// points from the face pool in order (the copies the crossing pass keeps beside every
/// walk), so a face costs one sequential pass and one pore lookup.
#[derive(Clone, Debug)]
pub struct ExposedArcs<'a> {
    net: &'a PoreNetwork,
    /// Next face slot to open.
    face: usize,
    /// Next visit of the open face.
    visit: usize,
    /// Tail nodes and crossing points of the open face's walk (empty: none open).
    tails: &'a [u32],
    points: &'a [DVec2],
    /// Pore of the open face.
    pore: u32,
    floater: usize,
}

impl Iterator for ExposedArcs<'_> {
    type Item = ExposedArc;

    fn next(&mut self) -> Option<ExposedArc> {
        let net = self.net;
        let faces = &net.faces;
        loop {
            let n = self.points.len();
            while self.visit < n {
                let i = self.visit;
                self.visit += 1;
                // The arc of visit i runs from the crossing point where the walk leaves
                // the body (its own half-edge) back to where it arrived (the previous one).
                let start = self.points[i];
                let end = self.points[if i == 0 { n - 1 } else { i - 1 }];
                if start == end {
                    continue;
                }
                return Some(ExposedArc {
                    body: net.space.body_of(self.tails[i]),
                    pore: self.pore,
                    start,
                    end,
                    whole_outline: false,
                });
            }
            // Open the next pore or hole walk.
            let Some(f) = (self.face..faces.n_slots()).find(|&f| {
                faces.live[f] && matches!(faces.class[f], FaceClass::Pore | FaceClass::Hole)
            }) else {
                self.face = faces.n_slots();
                self.points = &[];
                self.tails = &[];
                break;
            };
            self.face = f + 1;
            self.visit = 0;
            let (_, tails, points) = faces.walk_tails_points(f as u32);
            self.tails = tails;
            self.points = points;
            self.pore = net.pore_of_face(f as u32);
        }
        if self.floater < net.floaters.len() {
            let p = net.floaters[self.floater];
            self.floater += 1;
            let point = net.particles[p as usize].outline_point(0.0);
            return Some(ExposedArc {
                body: Body::Particle(p),
                pore: faces.pore_index[net.floater_host[p as usize] as usize],
                start: point,
                end: point,
                whole_outline: true,
            });
        }
        None
    }
}
