//! Every case of the reference test vectors (`tests/data/`, copied from the shared
//! testdata; schema in `tests/data/README.md`): pore counts, each pore's exact area
//! against the reference construction and inside the shapely oracle's rigorous bound,
//! centroids, null faces, floaters, holes, Euler's formula, the area identity, and for the
//! two-step cases the groups (geometric truth) and every new pore's fluid content.

mod common;

use std::collections::{BTreeSet, HashMap};

use common::{Case, IdKey, json_key, load_file, parse_case, pore_id_key, walk_id_key};
use poredem_pores::{Body, PoreNetwork, track_groups};

const FILES: [&str; 8] = [
    "random_discs_500.json",
    "floaters_clusters_400.json",
    "dangling_300.json",
    "ring_wall_cases.json",
    "thesis_3_10a.json",
    "thesis_3_10b.json",
    "thesis_3_11.json",
    "churn_two_step_400.json",
];

fn ids(v: &serde_json::Value) -> Vec<i64> {
    let mut ids: Vec<i64> = v
        .as_array()
        .unwrap()
        .iter()
        .map(|x| x.as_i64().unwrap())
        .collect();
    ids.sort_unstable();
    ids
}

/// The test-vector ids of `particles`, sorted.
fn particle_ids(particles: impl Iterator<Item = u32>, case: &Case) -> Vec<i64> {
    let mut ids: Vec<i64> = particles.map(|p| case.id_of[&Body::Particle(p)]).collect();
    ids.sort_unstable();
    ids
}

/// Check one configuration; returns the largest relative area error against the
/// reference construction and the area identity's relative residual.
fn check_configuration(file: &str, case: &Case, net: &PoreNetwork) -> (f64, f64) {
    let e = &case.expected;
    let label = format!("{file}:{}", case.name);
    let euler = net.euler_counts();
    let counts = [
        ("pores", net.n_pores(), &e["n_pores"]),
        ("null faces", net.null_faces().count(), &e["n_null_faces"]),
        (
            "floating clusters",
            net.holes().count(),
            &e["n_floating_clusters"],
        ),
        (
            "dangling particles",
            net.dangling_particles().count(),
            &e["n_dangling"],
        ),
        ("V", euler.vertices, &e["euler"]["V"]),
        ("E", euler.edges, &e["euler"]["E"]),
        ("F", euler.faces, &e["euler"]["F"]),
        ("C", euler.components, &e["euler"]["C"]),
    ];
    for (what, count, expected) in counts {
        assert_eq!(
            count,
            expected.as_u64().unwrap() as usize,
            "{label}: {what}"
        );
    }
    let floaters = particle_ids(net.floaters().map(|(p, _)| p), case);
    assert_eq!(floaters, ids(&e["floaters"]), "{label}: floaters");
    assert!(euler.holds(), "{label}: Euler");

    let mine: HashMap<IdKey, usize> = (0..net.n_pores())
        .map(|j| (pore_id_key(net, j, &case.id_of), j))
        .collect();
    assert_eq!(mine.len(), net.n_pores(), "{label}: duplicate keys");
    let mut worst: f64 = 0.0;
    for p in e["pores"].as_array().unwrap() {
        let key = json_key(&p["key"]);
        let j = *mine
            .get(&key)
            .unwrap_or_else(|| panic!("{label}: pore {key:?} not traced"));
        let area = net.pore_areas()[j];
        let reference = p["area"].as_f64().unwrap();
        let error = (area - reference).abs() / reference.abs();
        worst = worst.max(error);
        assert!(error < 1e-11, "{label}: area {area} vs {reference}");
        // Rigorous oracle bound: 0 ≤ area_shapely − area ≤ bound (rounding slack).
        let shapely = p["area_shapely"].as_f64().unwrap();
        let bound = p["shapely_minus_exact_max"].as_f64().unwrap();
        let slack = 1e-12 * reference.abs().max(1.0);
        assert!(
            shapely - area >= -slack && shapely - area <= bound + slack,
            "{label}: area {area} outside the oracle bound (shapely {shapely}, bound {bound})"
        );
        let centroid = net.pore_centroids()[j];
        let expected = p["centre_polygon_centroid"].as_array().unwrap();
        let (cx, cy) = (expected[0].as_f64().unwrap(), expected[1].as_f64().unwrap());
        assert!(
            (centroid.x - cx).abs() < 1e-9 && (centroid.y - cy).abs() < 1e-9,
            "{label}: centroid {centroid} vs ({cx}, {cy})"
        );
        let pore_floaters = particle_ids(net.pore(j).floaters(), case);
        let expected_floaters = p.get("floaters").map(ids).unwrap_or_default();
        assert_eq!(
            pore_floaters, expected_floaters,
            "{label}: floaters of a pore"
        );
        let mut holes: Vec<IdKey> = net
            .pore(j)
            .holes()
            .map(|h| walk_id_key(h.boundary(), &case.id_of))
            .collect();
        holes.sort();
        let mut expected_holes: Vec<IdKey> = p
            .get("hole_walks")
            .map(|v| v.as_array().unwrap().iter().map(json_key).collect())
            .unwrap_or_default();
        expected_holes.sort();
        assert_eq!(holes, expected_holes, "{label}: holes of a pore");
    }
    // Null faces: walks and exact zero area.
    let mut nulls: Vec<IdKey> = net
        .null_faces()
        .map(|f| {
            assert_eq!(f.walk_area(), 0.0, "{label}: null face area");
            walk_id_key(f.boundary(), &case.id_of)
        })
        .collect();
    nulls.sort();
    let mut expected_nulls: Vec<IdKey> = e["null_faces"]
        .as_array()
        .unwrap()
        .iter()
        .map(|n| json_key(&n["walk"]))
        .collect();
    expected_nulls.sort();
    assert_eq!(nulls, expected_nulls, "{label}: null faces");
    // Area identity with cap and corner terms.
    let packing = common::Packing {
        particles: case.particles.clone(),
        ring: case.ring.clone(),
        contacts: case.contacts.clone(),
    };
    let (ring_area, total) = common::area_identity(net, &packing);
    let reference_ring = e["identity"]["ring_area"].as_f64().unwrap();
    assert!((ring_area - reference_ring).abs() < 1e-12 * reference_ring);
    let residual = (total - ring_area) / ring_area;
    assert!(
        residual.abs() < 1e-12,
        "{label}: identity residual {residual:e}"
    );
    (worst, residual)
}

struct Loaded {
    cases: Vec<Case>,
    networks: Vec<PoreNetwork>,
    file: serde_json::Value,
}

impl Loaded {
    /// The indices of the cases `transition` goes from and to, found by name.
    fn transition_ends(&self, transition: &serde_json::Value) -> (usize, usize) {
        let index_of = |end: &str| {
            let name = transition[end].as_str().unwrap();
            self.cases
                .iter()
                .position(|c| c.name == name)
                .unwrap_or_else(|| panic!("transition {end}: no case named {name}"))
        };
        (index_of("from"), index_of("to"))
    }
}

fn load(file: &str) -> Loaded {
    let json = load_file(file);
    let cases: Vec<Case> = json["configurations"]
        .as_array()
        .unwrap()
        .iter()
        .map(parse_case)
        .collect();
    let networks = cases
        .iter()
        .map(|c| {
            PoreNetwork::build(&c.particles, &c.ring, &c.contacts)
                .unwrap_or_else(|e| panic!("{file}:{}: {e}", c.name))
        })
        .collect();
    Loaded {
        cases,
        networks,
        file: json,
    }
}

#[test]
fn every_reference_configuration_matches_pores_areas_holes_null_faces_and_euler() {
    for file in FILES {
        let loaded = load(file);
        for (case, net) in loaded.cases.iter().zip(&loaded.networks) {
            let (worst, residual) = check_configuration(file, case, net);
            eprintln!(
                "{file}:{}: {} pores, max relative area error vs reference {worst:.2e}, \
                 identity residual {residual:.1e}",
                case.name,
                net.n_pores()
            );
        }
    }
}

type KeyGroups = BTreeSet<(Vec<IdKey>, Vec<IdKey>)>;

fn id_groups(
    transition: &poredem_pores::Transition,
    old: &PoreNetwork,
    new: &PoreNetwork,
    old_case: &Case,
    new_case: &Case,
) -> KeyGroups {
    transition
        .groups()
        .map(|g| {
            let mut o: Vec<IdKey> = g
                .old
                .iter()
                .map(|&i| pore_id_key(old, i as usize, &old_case.id_of))
                .collect();
            let mut n: Vec<IdKey> = g
                .new
                .iter()
                .map(|&j| pore_id_key(new, j as usize, &new_case.id_of))
                .collect();
            o.sort();
            n.sort();
            (o, n)
        })
        .collect()
}

fn expected_groups(transition: &serde_json::Value) -> KeyGroups {
    transition["groups"]
        .as_array()
        .unwrap()
        .iter()
        .map(|g| {
            let mut o: Vec<IdKey> = g["old"].as_array().unwrap().iter().map(json_key).collect();
            let mut n: Vec<IdKey> = g["new"].as_array().unwrap().iter().map(json_key).collect();
            o.sort();
            n.sort();
            (o, n)
        })
        .collect()
}

/// The network of `to`, reached by an incremental update from `from`.
fn updated(from_net: &PoreNetwork, from: &Case, to: &Case) -> PoreNetwork {
    let (appeared, vanished) = common::contact_changes(&from.contacts, &to.contacts);
    let mut net = from_net.clone();
    net.update(&to.particles, &to.ring, &appeared, &vanished)
        .expect("incremental update");
    net
}

#[test]
fn two_step_cases_give_the_geometric_truth_groups_both_from_scratch_and_incrementally() {
    for file in FILES {
        let loaded = load(file);
        let Some(transitions) = loaded.file["transitions"].as_array() else {
            continue;
        };
        for t in transitions {
            let (a, b) = loaded.transition_ends(t);
            let (old, new) = (&loaded.networks[a], &loaded.networks[b]);
            let (old_case, new_case) = (&loaded.cases[a], &loaded.cases[b]);
            let expected = expected_groups(t);
            let scratch = track_groups(old, new).unwrap();
            let label = format!("{file}: {} -> {}", old_case.name, new_case.name);
            assert_eq!(
                id_groups(&scratch, old, new, old_case, new_case),
                expected,
                "{label}: groups from two independent networks"
            );
            let incremental = updated(old, old_case, new_case);
            common::assert_same_network(&incremental, new, 1.0, 1e-12);
            assert_eq!(
                id_groups(
                    incremental.transition(),
                    old,
                    &incremental,
                    old_case,
                    new_case
                ),
                expected,
                "{label}: groups of the incremental update"
            );
            let churn = incremental.churn();
            assert_eq!(
                churn.contacts_made,
                t["contacts_made"].as_u64().unwrap() as usize
            );
            assert_eq!(
                churn.contacts_broken,
                t["contacts_broken"].as_u64().unwrap() as usize
            );
            let nontrivial = churn.split + churn.merged + churn.regrouped + churn.reshaped;
            assert_eq!(
                nontrivial,
                t["n_nontrivial_groups"].as_u64().unwrap() as usize,
                "{label}: non-trivial groups"
            );
        }
    }
}

#[test]
fn fluid_contents_of_the_churn_case_match_the_reference_and_conserve_the_total() {
    let loaded = load("churn_two_step_400.json");
    let t = &loaded.file["transitions"][0];
    let (old_case, new_case) = (&loaded.cases[0], &loaded.cases[1]);
    let old = &loaded.networks[0];
    let fluid = &t["fluid"];
    let w_by_key: HashMap<IdKey, f64> = fluid["w_old"]
        .as_array()
        .unwrap()
        .iter()
        .map(|x| (json_key(&x["key"]), x["w"].as_f64().unwrap()))
        .collect();
    let old_w: Vec<f64> = (0..old.n_pores())
        .map(|i| w_by_key[&pore_id_key(old, i, &old_case.id_of)])
        .collect();
    let expected_new: HashMap<IdKey, f64> = fluid["w_new"]
        .as_array()
        .unwrap()
        .iter()
        .map(|x| (json_key(&x["key"]), x["w"].as_f64().unwrap()))
        .collect();
    let thickness = fluid["thickness"].as_f64().unwrap();
    for (how, new) in [
        ("from scratch", loaded.networks[1].clone()),
        ("incremental", updated(old, old_case, new_case)),
    ] {
        let transition = if how == "incremental" {
            new.transition().clone()
        } else {
            track_groups(old, &new).unwrap()
        };
        let sizes: Vec<f64> = new.pore_areas().iter().map(|a| a * thickness).collect();
        let mut new_w = Vec::new();
        transition.transfer(&old_w, &sizes, &mut new_w).unwrap();
        for (j, &w) in new_w.iter().enumerate() {
            let key = pore_id_key(&new, j, &new_case.id_of);
            let reference = expected_new[&key];
            assert!(
                (w - reference).abs() <= 1e-12 * reference,
                "{how}: w {w} vs {reference}"
            );
        }
        let before = poredem_pores::compensated_sum(&old_w);
        let after = poredem_pores::compensated_sum(&new_w);
        assert!((before - fluid["sum_w_old"].as_f64().unwrap()).abs() < 1e-12 * before);
        assert!(
            (after - before).abs() <= 1e-15 * before,
            "{how}: Σw {before} -> {after}"
        );
    }
}

/// The groups of the incremental update between the hand-built cases of one thesis
/// figure, by the thesis' pore names, must be exactly those section 3.7 describes; the
/// fluid (w = pore area at zero pressure, scaled to make it non-trivial) is conserved.
fn check_thesis_figure(file: &str) {
    let loaded = load(file);
    for t in loaded.file["transitions"].as_array().unwrap() {
        let (a, b) = loaded.transition_ends(t);
        let (old_case, new_case) = (&loaded.cases[a], &loaded.cases[b]);
        let old = &loaded.networks[a];
        let new = updated(old, old_case, new_case);
        let name_of = |names: &serde_json::Value| -> HashMap<IdKey, String> {
            names
                .as_object()
                .unwrap()
                .iter()
                .map(|(name, key)| (json_key(key), name.clone()))
                .collect()
        };
        let (old_names, new_names) = (name_of(&t["names"]["old"]), name_of(&t["names"]["new"]));
        let mut named: BTreeSet<(Vec<String>, Vec<String>)> = BTreeSet::new();
        for g in new.transition().groups() {
            let mut o: Vec<String> = g
                .old
                .iter()
                .map(|&i| {
                    let key = pore_id_key(old, i as usize, &old_case.id_of);
                    old_names.get(&key).cloned().unwrap_or_default()
                })
                .collect();
            let mut n: Vec<String> = g
                .new
                .iter()
                .map(|&j| {
                    let key = pore_id_key(&new, j as usize, &new_case.id_of);
                    new_names.get(&key).cloned().unwrap_or_default()
                })
                .collect();
            o.sort();
            n.sort();
            // Small pores the thesis does not name (empty names) must be unchanged
            // one-to-one groups on their own.
            if o.iter().chain(&n).any(String::is_empty) {
                assert_eq!((o.len(), n.len()), (1, 1), "{file}: unnamed pore regrouped");
                assert!(
                    o[0].is_empty() && n[0].is_empty(),
                    "{file}: unnamed with named"
                );
                assert_eq!(g.kind, poredem_pores::GroupKind::Unchanged);
                continue;
            }
            named.insert((o, n));
        }
        let expected: BTreeSet<(Vec<String>, Vec<String>)> = t["thesis_groups_named"]
            .as_array()
            .unwrap()
            .iter()
            .map(|g| {
                let list = |v: &serde_json::Value| {
                    let mut names: Vec<String> = v
                        .as_array()
                        .unwrap()
                        .iter()
                        .map(|s| s.as_str().unwrap().to_string())
                        .collect();
                    names.sort();
                    names
                };
                (list(&g["old"]), list(&g["new"]))
            })
            .collect();
        assert_eq!(
            named, expected,
            "{file}: {} -> {}",
            old_case.name, new_case.name
        );
        let old_w: Vec<f64> = old.pore_areas().iter().map(|a| 1.01 * a).collect();
        let mut new_w = Vec::new();
        new.transfer_fluid(&old_w, &mut new_w).unwrap();
        let (before, after) = (
            poredem_pores::compensated_sum(&old_w),
            poredem_pores::compensated_sum(&new_w),
        );
        assert!(
            (after - before).abs() <= 1e-15 * before,
            "{file}: Σw {before} -> {after}"
        );
    }
}

#[test]
fn thesis_fig_3_10a_pores_i_and_ii_merge_into_iv_while_iii_splits_into_v_and_vi() {
    check_thesis_figure("thesis_3_10a.json");
}

#[test]
fn thesis_fig_3_10b_pores_vi_and_vii_regroup_into_viii_ix_and_x() {
    check_thesis_figure("thesis_3_10b.json");
}

#[test]
fn thesis_fig_3_11_floating_triangle_pore_iv_inside_v_then_vi_vii_or_viii() {
    check_thesis_figure("thesis_3_11.json");
}
