//! Test helpers shared by the integration tests and the benchmark: loading the reference
//! test vectors, a small random-packing generator (discs, ellipses, mixes), contact
//! detection, random motions that make and break contacts, and canonical keys for
//! comparing networks built independently.
//!
//! The generator is test-only: random placement in a ring, then relaxation passes that
//! push overlapping pairs apart until no overlap exceeds a target, then contacts = every
//! overlapping pair. It is not part of the crate's API.

#![allow(dead_code)]

use std::collections::{BTreeMap, BTreeSet, HashMap};

use glam::DVec2;
use poredem_geometry::{Ellipse, contact, crossings, segment_crossings};
use poredem_pores::{Body, HalfEdge, PoreError, PoreNetwork};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

// ---------------------------------------------------------------------------------------
// Reference test vectors

/// One configuration of a test-vector file, in the crate's input form.
pub struct Case {
    pub name: String,
    pub particles: Vec<Ellipse>,
    pub ring: Vec<DVec2>,
    pub contacts: Vec<[Body; 2]>,
    /// Test-vector id of each body.
    pub id_of: HashMap<Body, i64>,
    pub body_of: HashMap<i64, Body>,
    pub expected: serde_json::Value,
}

pub fn load_file(name: &str) -> serde_json::Value {
    let path = format!("{}/tests/data/{name}", env!("CARGO_MANIFEST_DIR"));
    let text = std::fs::read_to_string(&path).unwrap_or_else(|e| panic!("{path}: {e}"));
    serde_json::from_str(&text).unwrap_or_else(|e| panic!("{path}: {e}"))
}

fn vec2(v: &serde_json::Value) -> DVec2 {
    DVec2::new(v[0].as_f64().unwrap(), v[1].as_f64().unwrap())
}

pub fn parse_case(config: &serde_json::Value) -> Case {
    let mut particles = Vec::new();
    let mut id_of = HashMap::new();
    let mut body_of = HashMap::new();
    let mut segments: HashMap<i64, (DVec2, DVec2)> = HashMap::new();
    for b in config["bodies"].as_array().unwrap() {
        let id = b["id"].as_i64().unwrap();
        match b["kind"].as_str().unwrap() {
            "disc" => {
                let body = Body::particle(particles.len());
                particles.push(
                    Ellipse::disc(vec2(&b["centre"]), b["radius"].as_f64().unwrap()).unwrap(),
                );
                id_of.insert(body, id);
                body_of.insert(id, body);
            }
            "ellipse" => {
                let body = Body::particle(particles.len());
                particles.push(
                    Ellipse::new(
                        vec2(&b["centre"]),
                        b["angle"].as_f64().unwrap(),
                        b["a"].as_f64().unwrap(),
                        b["b"].as_f64().unwrap(),
                    )
                    .unwrap(),
                );
                id_of.insert(body, id);
                body_of.insert(id, body);
            }
            "segment" => {
                segments.insert(id, (vec2(&b["p0"]), vec2(&b["p1"])));
            }
            other => panic!("unknown body kind {other}"),
        }
    }
    let mut ring = Vec::new();
    let order: Vec<i64> = config["ring"]
        .as_array()
        .unwrap()
        .iter()
        .map(|v| v.as_i64().unwrap())
        .collect();
    for (k, id) in order.iter().enumerate() {
        let (p0, p1) = segments[id];
        let next = segments[&order[(k + 1) % order.len()]];
        assert_eq!(p1, next.0, "ring vertices must match bit for bit");
        ring.push(p0);
        id_of.insert(Body::segment(k), *id);
        body_of.insert(*id, Body::segment(k));
    }
    let mut contacts = Vec::new();
    for c in config["contacts"].as_array().unwrap() {
        if c["kind"].as_str().unwrap() == "hinge" {
            continue;
        }
        let a = body_of[&c["a"].as_i64().unwrap()];
        let b = body_of[&c["b"].as_i64().unwrap()];
        contacts.push([a, b]);
    }
    Case {
        name: config["name"].as_str().unwrap().to_string(),
        particles,
        ring,
        contacts,
        id_of,
        body_of,
        expected: config["expected"].clone(),
    }
}

/// Key of a test-vector pore or walk: sorted list of half-edges as id pairs.
pub type IdKey = Vec<(i64, i64)>;

pub fn json_key(v: &serde_json::Value) -> IdKey {
    let mut key: IdKey = v
        .as_array()
        .unwrap()
        .iter()
        .map(|e| (e[0].as_i64().unwrap(), e[1].as_i64().unwrap()))
        .collect();
    key.sort_unstable();
    key
}

/// A walk's key in test-vector ids: its half-edges as sorted id pairs.
pub fn walk_id_key(walk: impl Iterator<Item = HalfEdge>, id_of: &HashMap<Body, i64>) -> IdKey {
    let mut key: IdKey = walk.map(|h| (id_of[&h.from], id_of[&h.to])).collect();
    key.sort_unstable();
    key
}

/// A pore's key in test-vector ids: its outer walk and its hole walks.
pub fn pore_id_key(net: &PoreNetwork, j: usize, id_of: &HashMap<Body, i64>) -> IdKey {
    let pore = net.pore(j);
    let mut key: IdKey = pore
        .boundary()
        .boundary()
        .map(|h| (id_of[&h.from], id_of[&h.to]))
        .collect();
    for hole in pore.holes() {
        key.extend(hole.boundary().map(|h| (id_of[&h.from], id_of[&h.to])));
    }
    key.sort_unstable();
    key
}

// ---------------------------------------------------------------------------------------
// Canonical comparison of networks

/// A pore described independently of numbering: its outer walk, hole walks, floaters.
#[derive(Clone, Debug, PartialEq, Eq, PartialOrd, Ord, Hash)]
pub struct PoreKey {
    pub walk: Vec<(Body, Body)>,
    pub holes: Vec<Vec<(Body, Body)>>,
    pub floaters: Vec<u32>,
}

/// The crossing point of each half-edge of a walk, by its bodies, as bits.
fn crossing_point_bits(face: poredem_pores::FaceView<'_>) -> BTreeMap<(Body, Body), [u64; 2]> {
    face.boundary()
        .map(|h| (h.from, h.to))
        .zip(
            face.crossing_points()
                .map(|x| [x.x.to_bits(), x.y.to_bits()]),
        )
        .collect()
}

fn walk_key(face: poredem_pores::FaceView<'_>) -> Vec<(Body, Body)> {
    let mut key: Vec<(Body, Body)> = face.boundary().map(|h| (h.from, h.to)).collect();
    key.sort_unstable();
    key
}

pub fn pore_key(net: &PoreNetwork, j: usize) -> PoreKey {
    let pore = net.pore(j);
    let mut holes: Vec<Vec<(Body, Body)>> = pore.holes().map(walk_key).collect();
    holes.sort_unstable();
    let mut floaters: Vec<u32> = pore.floaters().collect();
    floaters.sort_unstable();
    PoreKey {
        walk: walk_key(pore.boundary()),
        holes,
        floaters,
    }
}

/// Outer-walk key only (what group comparisons use).
pub fn outer_key(net: &PoreNetwork, j: usize) -> Vec<(Body, Body)> {
    walk_key(net.pore(j).boundary())
}

pub fn pore_keys(net: &PoreNetwork) -> Vec<PoreKey> {
    (0..net.n_pores()).map(|j| pore_key(net, j)).collect()
}

/// Groups as sets of outer-walk keys, comparable across numberings.
pub type GroupSet = BTreeSet<(Vec<Vec<(Body, Body)>>, Vec<Vec<(Body, Body)>>)>;

pub fn group_set(
    transition: &poredem_pores::Transition,
    old: &PoreNetwork,
    new: &PoreNetwork,
) -> GroupSet {
    transition
        .groups()
        .map(|g| {
            let mut o: Vec<_> = g.old.iter().map(|&i| outer_key(old, i as usize)).collect();
            let mut n: Vec<_> = g.new.iter().map(|&j| outer_key(new, j as usize)).collect();
            o.sort_unstable();
            n.sort_unstable();
            (o, n)
        })
        .collect()
}

/// Assert two networks of the same state have the same pores (walks, holes, floaters),
/// areas and centroids (to `tolerance` relative to `scale²`), and null faces.
pub fn assert_same_network(a: &PoreNetwork, b: &PoreNetwork, scale: f64, tolerance: f64) {
    let index = |net: &PoreNetwork| -> BTreeMap<PoreKey, usize> {
        (0..net.n_pores()).map(|j| (pore_key(net, j), j)).collect()
    };
    let (ia, ib) = (index(a), index(b));
    assert_eq!(a.n_pores(), b.n_pores(), "pore counts differ");
    assert_eq!(ia.len(), a.n_pores(), "duplicate pore keys");
    for (key, &ja) in &ia {
        let jb = *ib
            .get(key)
            .unwrap_or_else(|| panic!("pore {key:?} missing from the other network"));
        let (x, y) = (a.pore_areas()[ja], b.pore_areas()[jb]);
        assert!(
            (x - y).abs() <= tolerance * scale * scale,
            "areas {x} vs {y} for {key:?}"
        );
        let (cx, cy) = (a.pore_centroids()[ja], b.pore_centroids()[jb]);
        assert!(cx.distance(cy) <= 1e-9 * scale, "centroids {cx} vs {cy}");
        // Each crossing point comes from its two bodies alone, so an update and a
        // rebuild of the same state give it bit for bit.
        assert_eq!(
            crossing_point_bits(a.pore(ja).boundary()),
            crossing_point_bits(b.pore(jb).boundary()),
            "crossing points differ for {key:?}"
        );
    }
    type NullKey = (Vec<(Body, Body)>, BTreeMap<(Body, Body), [u64; 2]>);
    let nulls = |net: &PoreNetwork| -> BTreeSet<NullKey> {
        net.null_faces()
            .map(|f| (walk_key(f), crossing_point_bits(f)))
            .collect()
    };
    assert_eq!(nulls(a), nulls(b), "null faces differ");
}

// ---------------------------------------------------------------------------------------
// Random packings

/// A configuration: particles, ring and the complete contact list.
#[derive(Clone, Debug)]
pub struct Packing {
    pub particles: Vec<Ellipse>,
    pub ring: Vec<DVec2>,
    pub contacts: Vec<[Body; 2]>,
}

/// What to generate.
#[derive(Clone, Copy, Debug)]
pub struct PackingSpec {
    pub n: usize,
    /// Equivalent radius range (area π r²).
    pub radius: (f64, f64),
    /// Largest aspect ratio a/b of the ellipses.
    pub max_aspect: f64,
    /// Fraction of particles that are ellipses (the rest are discs).
    pub ellipse_fraction: f64,
    pub ring_segments: usize,
    /// Solid area / ring area before any particles are removed.
    pub solid_fraction: f64,
    /// Largest overlap left by relaxation, relative to the smaller semi-axis.
    pub max_overlap: f64,
    /// Fraction of particles removed after relaxation (makes floaters, dangling
    /// particles and large pores).
    pub remove_fraction: f64,
    pub seed: u64,
}

impl PackingSpec {
    pub fn discs(n: usize, seed: u64) -> Self {
        PackingSpec {
            n,
            radius: (0.3, 0.6),
            max_aspect: 1.0,
            ellipse_fraction: 0.0,
            ring_segments: 48,
            solid_fraction: 0.84,
            max_overlap: 0.03,
            remove_fraction: 0.0,
            seed,
        }
    }
}

/// Regular ring polygon of `n` vertices on a circle of radius `radius` (counter-clockwise).
pub fn ring_polygon(radius: f64, n: usize) -> Vec<DVec2> {
    (0..n)
        .map(|k| radius * DVec2::from_angle(std::f64::consts::TAU * k as f64 / n as f64))
        .collect()
}

/// Candidate pairs `i < j` with `|c_i − c_j| < a_i + a_j` (bounding circles overlapping),
/// sorted.
pub fn candidate_pairs(particles: &[Ellipse]) -> Vec<(usize, usize)> {
    let mut pairs = near_pairs(particles, 0.0);
    pairs.sort_unstable();
    pairs
}

/// Every overlapping pair (outlines crossing), particle–particle and particle–segment.
pub fn find_contacts(particles: &[Ellipse], ring: &[DVec2]) -> Vec<[Body; 2]> {
    let mut contacts = Vec::new();
    for (i, j) in candidate_pairs(particles) {
        if crossings(&particles[i], &particles[j]).is_some() {
            contacts.push([Body::particle(i), Body::particle(j)]);
        }
    }
    let n = ring.len();
    for (i, p) in particles.iter().enumerate() {
        for k in 0..n {
            let (p0, p1) = (ring[k], ring[(k + 1) % n]);
            // Quick reject by distance from the centre to the segment.
            let d = p1 - p0;
            let s = ((p.centre() - p0).dot(d) / d.length_squared()).clamp(0.0, 1.0);
            if (p0 + s * d).distance(p.centre()) >= p.a() {
                continue;
            }
            if segment_crossings(p0, p1, p).is_some() {
                contacts.push([Body::particle(i), Body::segment(k)]);
            }
        }
    }
    contacts
}

fn random_shape(spec: &PackingSpec, rng: &mut ChaCha8Rng, centre: DVec2) -> Ellipse {
    let r = rng.random_range(spec.radius.0..=spec.radius.1);
    if spec.max_aspect > 1.0 && rng.random::<f64>() < spec.ellipse_fraction {
        let aspect = rng.random_range(1.0..=spec.max_aspect);
        let angle = rng.random_range(0.0..std::f64::consts::PI);
        Ellipse::new(centre, angle, r * aspect.sqrt(), r / aspect.sqrt()).unwrap()
    } else {
        Ellipse::disc(centre, r).unwrap()
    }
}

/// Pairs `i < j` whose bounding circles come within `margin` of each other, found on a
/// uniform cell grid of cell size `2 max a + margin`.
pub fn near_pairs(particles: &[Ellipse], margin: f64) -> Vec<(usize, usize)> {
    let max_a = particles.iter().map(|p| p.a()).fold(0.0, f64::max);
    let cell = 2.0 * max_a + margin;
    let mut grid: HashMap<(i64, i64), Vec<usize>> = HashMap::new();
    let key = |p: DVec2| ((p.x / cell).floor() as i64, (p.y / cell).floor() as i64);
    for (i, p) in particles.iter().enumerate() {
        grid.entry(key(p.centre())).or_default().push(i);
    }
    let mut pairs = Vec::new();
    for (i, p) in particles.iter().enumerate() {
        let (kx, ky) = key(p.centre());
        for dx in -1..=1 {
            for dy in -1..=1 {
                if let Some(cell) = grid.get(&(kx + dx, ky + dy)) {
                    for &j in cell {
                        let q = &particles[j];
                        if j > i && p.centre().distance(q.centre()) < p.a() + q.a() + margin {
                            pairs.push((i, j));
                        }
                    }
                }
            }
        }
    }
    pairs
}

/// Relaxation passes over the given candidate pairs: each pair (and each particle
/// crossing the ring) whose overlap exceeds `max_overlap · b_min` is pushed apart by half
/// the excess. Returns the worst remaining overlap / allowed.
pub fn relax(
    particles: &mut [Ellipse],
    ring: &[DVec2],
    pairs: &[(usize, usize)],
    max_overlap: f64,
    passes: usize,
) -> f64 {
    let ring_radius = ring.iter().map(|v| v.length()).fold(0.0, f64::max);
    let n = particles.len();
    let mut displacement = vec![DVec2::ZERO; n];
    let mut worst: f64 = 0.0;
    for _ in 0..passes {
        displacement.iter_mut().for_each(|d| *d = DVec2::ZERO);
        worst = 0.0;
        for &(i, j) in pairs {
            let (a, b) = (&particles[i], &particles[j]);
            if a.centre().distance(b.centre()) >= a.a() + b.a() {
                continue;
            }
            let allowed = max_overlap * a.b().min(b.b());
            let c = contact(a, b, None).unwrap();
            if c.overlap > allowed {
                let push = 0.3 * (c.overlap - 0.5 * allowed);
                displacement[i] -= push * c.normal;
                displacement[j] += push * c.normal;
                worst = worst.max(c.overlap / allowed);
            }
        }
        for (i, p) in particles.iter().enumerate() {
            if p.centre().length() + p.a() < 0.95 * ring_radius {
                continue;
            }
            for k in 0..ring.len() {
                let (p0, p1) = (ring[k], ring[(k + 1) % ring.len()]);
                let d = p1 - p0;
                let t = ((p.centre() - p0).dot(d) / d.length_squared()).clamp(0.0, 1.0);
                if (p0 + t * d).distance(p.centre()) >= p.a() {
                    continue;
                }
                let segment = Ellipse::segment(p0, p1).unwrap();
                let c = contact(&segment, p, None).unwrap();
                let allowed = max_overlap * p.b();
                if c.overlap > allowed {
                    displacement[i] += 0.6 * (c.overlap - 0.5 * allowed) * c.normal;
                    worst = worst.max(c.overlap / allowed);
                }
            }
        }
        for (p, d) in particles.iter_mut().zip(&displacement) {
            *p = p.with_pose(p.centre() + *d, p.angle());
        }
        if worst <= 1.0 {
            break;
        }
    }
    worst
}

fn scaled(p: &Ellipse, a: f64, b: f64, s: f64) -> Ellipse {
    Ellipse::new(p.centre(), p.angle(), s * a, s * b).unwrap()
}

/// A random packing: random positions at small size, then growth to full size in stages
/// with relaxation at each, so overlaps stay small throughout; particles still overlapping
/// too much are shrunk, particles named in triple-overlap errors too, until it builds.
pub fn generate(spec: &PackingSpec) -> Packing {
    let mut rng = ChaCha8Rng::seed_from_u64(spec.seed);
    let shapes: Vec<Ellipse> = (0..spec.n)
        .map(|_| random_shape(spec, &mut rng, DVec2::ZERO))
        .collect();
    let axes: Vec<(f64, f64)> = shapes.iter().map(|p| (p.a(), p.b())).collect();
    let solid: f64 = shapes.iter().map(|p| p.area()).sum();
    let ring_radius = (solid / (std::f64::consts::PI * spec.solid_fraction)).sqrt();
    let ring = ring_polygon(ring_radius, spec.ring_segments);
    let mut particles: Vec<Ellipse> = shapes
        .iter()
        .map(|p| {
            let room = ring_radius - p.a();
            let centre = loop {
                let c = DVec2::new(rng.random_range(-room..room), rng.random_range(-room..room));
                if c.length() < room {
                    break c;
                }
            };
            p.with_pose(centre, p.angle())
        })
        .collect();
    let max_a = axes.iter().map(|x| x.0).fold(0.0, f64::max);
    let stages = 15;
    for stage in 0..=stages {
        let s = 0.4 + 0.6 * stage as f64 / stages as f64;
        for (p, &(a, b)) in particles.iter_mut().zip(&axes) {
            *p = scaled(p, a, b, s);
        }
        let pairs = near_pairs(&particles, 0.5 * max_a);
        let passes = if stage == stages { 200 } else { 20 };
        relax(&mut particles, &ring, &pairs, spec.max_overlap, passes);
    }
    // Inflate slightly so pairs left just apart by the relaxation touch (a contact skin),
    // then shrink any pair whose overlap exceeds twice the target (a locally jammed spot).
    for p in particles.iter_mut() {
        let grow = 1.0 + 0.5 * spec.max_overlap * p.b() / p.a();
        *p = scaled(p, p.a(), p.b(), grow);
    }
    for _ in 0..20 {
        let mut changed = false;
        for (i, j) in candidate_pairs(&particles) {
            let (a, b) = (particles[i], particles[j]);
            let allowed = 2.0 * spec.max_overlap * a.b().min(b.b());
            let c = contact(&a, &b, None).unwrap();
            if c.overlap > allowed {
                for k in [i, j] {
                    let p = particles[k];
                    let f =
                        (1.0 - (c.overlap - 0.5 * allowed) / (2.0 * p.a() + 2.0 * p.b())).max(0.8);
                    particles[k] = scaled(&p, p.a(), p.b(), f);
                }
                changed = true;
            }
        }
        if !changed {
            break;
        }
    }
    if spec.remove_fraction > 0.0 {
        particles.retain(|_| rng.random::<f64>() >= spec.remove_fraction);
    }
    make_buildable(particles, ring)
}

/// Shrink particles named in build errors until the configuration builds.
pub fn make_buildable(mut particles: Vec<Ellipse>, ring: Vec<DVec2>) -> Packing {
    for _ in 0..200 {
        let contacts = find_contacts(&particles, &ring);
        match PoreNetwork::build(&particles, &ring, &contacts) {
            Ok(_) => {
                return Packing {
                    particles,
                    ring,
                    contacts,
                };
            }
            Err(PoreError::TripleOverlap { a, b, c }) => {
                for body in [a, b, c] {
                    if let Body::Particle(i) = body {
                        let p = particles[i as usize];
                        particles[i as usize] =
                            Ellipse::new(p.centre(), p.angle(), 0.97 * p.a(), 0.97 * p.b())
                                .unwrap();
                        break;
                    }
                }
            }
            Err(PoreError::Unlocated {
                body: Body::Particle(i),
            }) => {
                particles.remove(i as usize);
            }
            Err(e) => panic!("generated packing does not build: {e}"),
        }
    }
    panic!("could not make the packing buildable");
}

/// Contact differences between two contact lists: (appeared, vanished).
pub fn contact_changes(old: &[[Body; 2]], new: &[[Body; 2]]) -> (Vec<[Body; 2]>, Vec<[Body; 2]>) {
    let norm = |c: &[Body; 2]| if c[0] <= c[1] { *c } else { [c[1], c[0]] };
    let old_set: BTreeSet<[Body; 2]> = old.iter().map(norm).collect();
    let new_set: BTreeSet<[Body; 2]> = new.iter().map(norm).collect();
    (
        new_set.difference(&old_set).copied().collect(),
        old_set.difference(&new_set).copied().collect(),
    )
}

/// The particles in contact with particle `i`, in the order of `contacts`.
pub fn contact_partners(contacts: &[[Body; 2]], i: usize) -> impl Iterator<Item = usize> + '_ {
    contacts.iter().filter_map(move |c| match c {
        [Body::Particle(a), Body::Particle(b)] if *a as usize == i => Some(*b as usize),
        [Body::Particle(a), Body::Particle(b)] if *b as usize == i => Some(*a as usize),
        _ => None,
    })
}

/// A random motion that tends to change the topology: move a particle towards its
/// nearest non-contact neighbour until they overlap slightly (a contact forms), away from
/// a contact partner until they separate (a contact breaks), or jitter a few particles.
/// Returns the moved configuration, or `None` if it would not build (rejected).
pub fn random_motion(packing: &Packing, rng: &mut ChaCha8Rng) -> Option<Packing> {
    let mut particles = packing.particles.clone();
    let n = particles.len();
    let choice = rng.random_range(0..10);
    let i = rng.random_range(0..n);
    let p = particles[i];
    let mut moved = vec![i];
    match choice {
        0..=3 => {
            // Make a contact with the nearest particle not in contact.
            let in_contact: BTreeSet<usize> = contact_partners(&packing.contacts, i).collect();
            let j = (0..n)
                .filter(|&j| j != i && !in_contact.contains(&j))
                .min_by(|&a, &b| {
                    p.centre()
                        .distance(particles[a].centre())
                        .total_cmp(&p.centre().distance(particles[b].centre()))
                })?;
            let c = contact(&p, &particles[j], None).ok()?;
            let target = 0.02 * p.b().min(particles[j].b());
            let shift = (-c.overlap + target) * c.normal;
            particles[i] = p.with_pose(
                p.centre() + shift,
                p.angle() + rng.random_range(-0.05..0.05),
            );
        }
        4..=6 => {
            // Break one of its contacts.
            let partner = packing.contacts.iter().find_map(|c| match c {
                [Body::Particle(a), Body::Particle(b)] if *a as usize == i => Some(*b as usize),
                [Body::Particle(a), Body::Particle(b)] if *b as usize == i => Some(*a as usize),
                _ => None,
            })?;
            let c = contact(&p, &particles[partner], None).ok()?;
            let shift = -(c.overlap + 0.01 * p.b()) * c.normal;
            particles[i] = p.with_pose(p.centre() + shift, p.angle());
        }
        _ => {
            for _ in 0..3 {
                let k = rng.random_range(0..n);
                moved.push(k);
                let q = particles[k];
                let step = 0.01 * q.b();
                let d = DVec2::new(rng.random_range(-step..step), rng.random_range(-step..step));
                particles[k] =
                    q.with_pose(q.centre() + d, q.angle() + rng.random_range(-0.02..0.02));
            }
        }
    }
    let contacts = find_contacts(&particles, &packing.ring);
    // Reject deep overlaps and anything the construction does not accept.
    for c in &contacts {
        if let [Body::Particle(a), Body::Particle(b)] = c {
            if !moved.contains(&(*a as usize)) && !moved.contains(&(*b as usize)) {
                continue;
            }
            let (x, y) = (&particles[*a as usize], &particles[*b as usize]);
            if contact(x, y, None).ok()?.overlap > 0.08 * x.b().min(y.b()) {
                return None;
            }
        }
    }
    PoreNetwork::build(&particles, &packing.ring, &contacts).ok()?;
    Some(Packing {
        particles,
        ring: packing.ring.clone(),
        contacts,
    })
}

/// The area identity of SPEC §4: returns (ring area, Σ pores + Σ bodies − Σ lenses −
/// Σ caps + Σ corners).
pub fn area_identity(net: &PoreNetwork, packing: &Packing) -> (f64, f64) {
    use poredem_pores::compensated_sum;
    let ring = &packing.ring;
    let n = ring.len();
    let mut ring_area = 0.0;
    for k in 0..n {
        ring_area += 0.5 * ring[k].perp_dot(ring[(k + 1) % n]);
    }
    let mut terms: Vec<f64> = net.pore_areas().to_vec();
    terms.extend(packing.particles.iter().map(|p| p.area()));
    let mut covered: BTreeSet<(usize, usize)> = BTreeSet::new();
    for c in &packing.contacts {
        match *c {
            [Body::Particle(a), Body::Particle(b)] => {
                let (x, y) = (
                    &packing.particles[a as usize],
                    &packing.particles[b as usize],
                );
                terms.push(-poredem_geometry::lens_area(x, y).unwrap());
            }
            [Body::Particle(a), Body::Segment(k)] | [Body::Segment(k), Body::Particle(a)] => {
                let p = &packing.particles[a as usize];
                let (p0, p1) = (ring[k as usize], ring[(k as usize + 1) % n]);
                terms.push(-p.cap_area(p0, p1 - p0));
                let x = segment_crossings(p0, p1, p).unwrap();
                if x.covers_p1 {
                    covered.insert((a as usize, (k as usize + 1) % n));
                }
                if x.covers_p0 {
                    covered.insert((a as usize, k as usize));
                }
            }
            _ => unreachable!(),
        }
    }
    for &(a, vertex) in &covered {
        let p = &packing.particles[a];
        let before = (
            ring[(vertex + n - 1) % n],
            ring[vertex] - ring[(vertex + n - 1) % n],
        );
        let after = (ring[vertex], ring[(vertex + 1) % n] - ring[vertex]);
        terms.push(p.area_right_of_lines(&[before, after]));
    }
    (ring_area, compensated_sum(&terms))
}

/// Quasi-static motions, as a DEM produces them: every step moves particles by a small
/// fraction of their size (well below the width of any lens), so groups between steps
/// are well defined. A plan drives one particle towards its nearest non-contact
/// neighbour (a contact forms) or away from a partner (a contact breaks) over many steps,
/// while a few others jitter.
pub struct QuasiStatic {
    rng: ChaCha8Rng,
    plan: Option<(usize, DVec2, usize)>,
    /// Step length relative to the moving particle's minor semi-axis.
    pub step: f64,
}

impl QuasiStatic {
    pub fn new(seed: u64) -> Self {
        QuasiStatic {
            rng: ChaCha8Rng::seed_from_u64(seed),
            plan: None,
            step: 2e-3,
        }
    }

    fn new_plan(&mut self, packing: &Packing) -> Option<(usize, DVec2, usize)> {
        let n = packing.particles.len();
        let i = self.rng.random_range(0..n);
        let p = packing.particles[i];
        let partners: Vec<usize> = contact_partners(&packing.contacts, i).collect();
        let step = self.step * p.b();
        if self.rng.random::<f64>() < 0.5 || partners.is_empty() {
            let j = (0..n)
                .filter(|&j| j != i && !partners.contains(&j))
                .min_by(|&a, &b| {
                    p.centre()
                        .distance(packing.particles[a].centre())
                        .total_cmp(&p.centre().distance(packing.particles[b].centre()))
                })?;
            let c = contact(&p, &packing.particles[j], None).ok()?;
            let distance = -c.overlap + 0.01 * p.b();
            if distance > 0.3 * p.b() {
                return None;
            }
            Some((i, step * c.normal, (distance / step).ceil() as usize + 1))
        } else {
            let j = partners[self.rng.random_range(0..partners.len())];
            let c = contact(&p, &packing.particles[j], None).ok()?;
            let distance = c.overlap + 0.01 * p.b();
            Some((i, -step * c.normal, (distance / step).ceil() as usize + 1))
        }
    }

    /// The next configuration, or `None` when the attempted step does not build (the
    /// plan is then dropped).
    pub fn next(&mut self, packing: &Packing) -> Option<Packing> {
        if self.plan.is_none() {
            self.plan = self.new_plan(packing);
        }
        let (i, d, left) = self.plan?;
        self.plan = if left > 1 {
            Some((i, d, left - 1))
        } else {
            None
        };
        let mut particles = packing.particles.clone();
        let p = particles[i];
        particles[i] = p.with_pose(
            p.centre() + d,
            p.angle() + 1e-3 * self.rng.random_range(-1.0..1.0),
        );
        for _ in 0..3 {
            let k = self.rng.random_range(0..particles.len());
            let q = particles[k];
            let s = 0.5 * self.step * q.b();
            let jitter = DVec2::new(self.rng.random_range(-s..s), self.rng.random_range(-s..s));
            particles[k] = q.with_pose(q.centre() + jitter, q.angle());
        }
        let contacts = find_contacts(&particles, &packing.ring);
        if PoreNetwork::build(&particles, &packing.ring, &contacts).is_err() {
            self.plan = None;
            return None;
        }
        Some(Packing {
            particles,
            ring: packing.ring.clone(),
            contacts,
        })
    }
}

/// A large packed assembly quickly: a jittered triangular lattice of discs with radii
/// varying ±4 % around half the spacing, so about half the lattice bonds are contacts
/// (coordination ≈ 3, about one pore per two discs), inside a ring of `ring_segments`
/// lined with a layer of discs pressed against it (as compaction would leave it).
pub fn lattice_assembly(n: usize, ring_segments: usize, seed: u64) -> Packing {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let spacing = 1.0;
    let radius =
        (n as f64 * 0.75_f64.sqrt() * spacing * spacing / std::f64::consts::PI).sqrt() + spacing;
    let ring = ring_polygon(radius, ring_segments);
    let inscribed = radius * (std::f64::consts::PI / ring_segments as f64).cos();
    let mut particles = Vec::new();
    // The wall layer: touching the ring and, nearly, each other.
    let r_wall = 0.5 * spacing;
    let layer = inscribed - 0.98 * r_wall;
    let count = (std::f64::consts::TAU * layer / (1.99 * r_wall)).floor() as usize;
    for k in 0..count {
        let angle = std::f64::consts::TAU * k as f64 / count as f64;
        particles.push(Ellipse::disc(layer * DVec2::from_angle(angle), r_wall).unwrap());
    }
    let wall_count = particles.len();
    let rows = (radius / (0.75_f64.sqrt() * spacing)).ceil() as i64 + 1;
    for row in -rows..=rows {
        for col in -rows..=rows {
            let x = (col as f64 + 0.5 * (row.rem_euclid(2)) as f64) * spacing;
            let y = row as f64 * 0.75_f64.sqrt() * spacing;
            let jitter = 0.01 * spacing;
            let c = DVec2::new(
                x + rng.random_range(-jitter..jitter),
                y + rng.random_range(-jitter..jitter),
            );
            let r = 0.5 * spacing * (1.0 + rng.random_range(-0.04..0.04));
            if c.length() + r > inscribed - 0.05 * r {
                continue;
            }
            let clear = particles[..wall_count]
                .iter()
                .all(|w| w.centre().distance(c) > w.a() + r - 0.04 * r);
            if clear {
                particles.push(Ellipse::disc(c, r).unwrap());
            }
        }
    }
    make_buildable(particles, ring)
}
