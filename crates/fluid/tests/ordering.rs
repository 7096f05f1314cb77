//! The Cholesky elimination order carried over a topology change
//! ([`Fluid::replace_network_tracked`]): the same pressures as a fresh AMD ordering to
//! rounding, the same exact fluid balance, fewer AMD orderings, a fresh one when the
//! carried order fills the factor, and bit-for-bit resume.

mod common;

use common::{Rng, disordered_grid, fluid_balance, network_with, pressure_gap, rel};
use glam::DVec2;
use poredem_fluid::{Conduit, Fluid, FluidParams, Network, NetworkParts, SolverOptions};

/// A 24 × 24 disordered grid with diagonals (a 2D pore graph with more than four
/// neighbours per pore, like a granular one), the bottom row drained.
fn start(rng: &mut Rng) -> Network {
    let (nx, ny) = (24, 24);
    let grid = disordered_grid(nx, ny, 1e-4, 5e-9, rng);
    let mut pairs: Vec<[usize; 2]> = grid.conduits().iter().map(|c| c.pores).collect();
    for r in 0..ny - 1 {
        for c in 0..nx - 1 {
            pairs.push([r * nx + c, (r + 1) * nx + c + 1]);
        }
    }
    rebuild(
        grid.areas().to_vec(),
        grid.centroids().to_vec(),
        &pairs,
        |p| p < nx,
    )
}

fn rebuild(
    areas: Vec<f64>,
    centroids: Vec<DVec2>,
    pairs: &[[usize; 2]],
    drained: impl Fn(usize) -> bool,
) -> Network {
    let drained: Vec<usize> = (0..areas.len()).filter(|&p| drained(p)).collect();
    network_with(areas, centroids, pairs, &drained)
}

/// How a [`change`] moves the fluid contents.
#[derive(Clone, Copy)]
enum Transfer {
    /// Pore `gone` joined pore `keep`; pores above `gone` shift down by one.
    Merge { keep: usize, gone: usize },
    /// Pore `pore` split in half; the new half is appended.
    Split { pore: usize },
}

impl Transfer {
    /// The new contents, Σw conserved exactly (as the pore-group transfer does: a merged
    /// pore gets the sum, a split one's halves get w/2 and w − w/2).
    fn apply(self, w: &[f64]) -> Vec<f64> {
        let mut out = w.to_vec();
        match self {
            Transfer::Merge { keep, gone } => {
                out[keep] += w[gone];
                out.remove(gone);
            }
            Transfer::Split { pore } => {
                out[pore] = 0.5 * w[pore];
                out.push(w[pore] - out[pore]);
            }
        }
        out
    }
}

/// One topology change of the kind a shearing assembly makes: either two neighbouring
/// pores merge (a contact broke) or a pore splits in two across its centroid (a contact
/// formed). Returns the new network, each new pore's predecessor and the transfer.
fn change(network: &Network, rng: &mut Rng) -> (Network, Vec<usize>, Transfer) {
    let n = network.n_pores();
    let pairs: Vec<[usize; 2]> = network.conduits().iter().map(|c| c.pores).collect();
    let drained = network.drained().to_vec();
    let mut areas = network.areas().to_vec();
    let mut centroids = network.centroids().to_vec();
    if rng.uniform() < 0.5 {
        let [keep, gone] = loop {
            let [a, b] = pairs[(rng.uniform() * pairs.len() as f64) as usize];
            if !drained[a] && !drained[b] {
                break [a.min(b), a.max(b)];
            }
        };
        let at = |p: usize| match p {
            p if p == gone => keep,
            p if p > gone => p - 1,
            p => p,
        };
        let a_total = areas[keep] + areas[gone];
        centroids[keep] = (centroids[keep] * areas[keep] + centroids[gone] * areas[gone]) / a_total;
        areas[keep] = a_total;
        areas.remove(gone);
        centroids.remove(gone);
        let mut new_pairs: Vec<[usize; 2]> = pairs
            .iter()
            .map(|&[a, b]| [at(a), at(b)])
            .filter(|[a, b]| a != b)
            .map(|[a, b]| [a.min(b), a.max(b)])
            .collect();
        new_pairs.sort_unstable();
        new_pairs.dedup();
        let previous = (0..n - 1)
            .map(|j| if j >= gone { j + 1 } else { j })
            .collect();
        let drained_new = |p: usize| drained[if p >= gone { p + 1 } else { p }];
        (
            rebuild(areas, centroids, &new_pairs, drained_new),
            previous,
            Transfer::Merge { keep, gone },
        )
    } else {
        let p = loop {
            let p = (rng.uniform() * n as f64) as usize;
            if !drained[p] {
                break p;
            }
        };
        let q = n;
        let (half, c) = (0.5 * areas[p], centroids[p]);
        areas[p] = half;
        areas.push(half);
        let offset = DVec2::new(2e-5, 0.0);
        centroids[p] = c - offset;
        centroids.push(c + offset);
        let mut new_pairs: Vec<[usize; 2]> = pairs
            .iter()
            .map(|&[a, b]| {
                let other = if a == p { b } else { a };
                if (a == p || b == p) && network.centroids()[other].x > c.x {
                    [other.min(q), other.max(q)]
                } else {
                    [a, b]
                }
            })
            .collect();
        new_pairs.push([p, q]);
        let previous = (0..=n).map(|j| if j == q { p } else { j }).collect();
        let drained_new = |j: usize| j < n && drained[j];
        (
            rebuild(areas, centroids, &new_pairs, drained_new),
            previous,
            Transfer::Split { pore: p },
        )
    }
}

fn fluid_on(network: Network) -> Fluid {
    let n = network.n_pores();
    let mut rng = Rng::new(9);
    let mut fluid = Fluid::new(network, FluidParams::default(), SolverOptions::default()).unwrap();
    let u0: Vec<f64> = (0..n).map(|_| rng.range(1e4, 9e4)).collect();
    fluid.set_pressures(&u0).unwrap();
    fluid
}

/// Δt·k / (V/B_f) ≈ 10³ here, the ill-conditioned regime of coupled runs.
const DT: f64 = 1e-7;

/// The skeleton moves between steps: every pore area changes by up to ±0.05 %, which
/// raises or lowers its pressure by up to ~1 MPa (B_f = 2.2 GPa), so the pressure field
/// stays far from uniform.
fn squeeze(fluids: &mut [&mut Fluid], rng: &mut Rng) {
    let areas: Vec<f64> = fluids[0]
        .network()
        .areas()
        .iter()
        .map(|a| a * (1.0 + 1e-3 * (rng.uniform() - 0.5)))
        .collect();
    for fluid in fluids {
        fluid.update_geometry(&areas, None).unwrap();
    }
}

#[test]
fn a_carried_elimination_order_gives_the_pressures_of_a_fresh_ordering_and_skips_amd() {
    let mut rng = Rng::new(5);
    let network = start(&mut rng);
    let mut fresh = fluid_on(network.clone());
    let mut carried = fluid_on(network);
    let initial = fluid_balance(&fresh);
    let changes = 60;
    let mut worst = 0.0f64;
    for step in 0..changes {
        let (next, previous, transfer) = change(fresh.network(), &mut rng);
        let w = transfer.apply(fresh.fluid_content());
        fresh.replace_network(next.clone(), w, None).unwrap();
        let w = transfer.apply(carried.fluid_content());
        carried
            .replace_network_tracked(next, w, None, &previous)
            .unwrap();
        squeeze(&mut [&mut fresh, &mut carried], &mut rng);
        fresh.step(DT).unwrap();
        carried.step(DT).unwrap();
        let gap = pressure_gap(&fresh.pressures(), &carried.pressures());
        worst = worst.max(gap);
        // Any elimination order solves the same system; they differ by rounding amplified
        // by the condition number (~10⁴ here) and carried through w = V(1 + u/B_f), whose
        // u/B_f ~ 10⁻⁴ loses four digits: measured 7e-10, allowed 1e-8.
        assert!(gap <= 1e-8, "step {step}: {gap:e} of max |u|");
        assert!(rel(fluid_balance(&carried), initial) < 1e-12, "step {step}");
        assert!(rel(fluid_balance(&fresh), initial) < 1e-12, "step {step}");
    }
    eprintln!(
        "largest pressure difference: {worst:.2e} of max |u|; {} fresh AMD orderings in {changes} pattern changes",
        carried.amd_orderings()
    );
    // Fluid::new factorises nothing; every change is a new pattern.
    assert_eq!(fresh.symbolic_factorisations(), changes);
    assert_eq!(carried.symbolic_factorisations(), changes);
    assert_eq!(fresh.amd_orderings(), changes);
    assert!(
        carried.amd_orderings() <= changes / 10,
        "{} fresh AMD orderings in {changes} pattern changes",
        carried.amd_orderings()
    );
}

#[test]
fn a_carried_order_that_fills_the_factor_is_replaced_by_a_fresh_amd_ordering() {
    // A predecessor map that scrambles the positions (new pore j said to come from a
    // pseudo-random old pore) yields an order with no locality: its factor fills far past
    // the bound, so the solver falls back to AMD, and the pressures are still right.
    let mut rng = Rng::new(6);
    let network = start(&mut rng);
    let mut fresh = fluid_on(network.clone());
    let mut scrambled = fluid_on(network);
    fresh.step(DT).unwrap();
    scrambled.step(DT).unwrap();
    let (next, previous, transfer) = change(fresh.network(), &mut rng);
    let n_old = fresh.network().n_pores();
    let lies: Vec<usize> = (0..previous.len()).map(|j| (j * 7919) % n_old).collect();
    let w = transfer.apply(fresh.fluid_content());
    fresh.replace_network(next.clone(), w, None).unwrap();
    let w = transfer.apply(scrambled.fluid_content());
    scrambled
        .replace_network_tracked(next, w, None, &lies)
        .unwrap();
    fresh.step(DT).unwrap();
    scrambled.step(DT).unwrap();
    assert_eq!(scrambled.amd_orderings(), 2, "the scrambled order was kept");
    assert!(pressure_gap(&fresh.pressures(), &scrambled.pressures()) <= 1e-8);
    // A predecessor list of the wrong length is a typed error.
    let (next, _, _) = change(scrambled.network(), &mut rng);
    let n = next.n_pores();
    let err = scrambled
        .replace_network_tracked(next, vec![1e-12; n], None, &[0; 3])
        .unwrap_err();
    assert!(matches!(
        err,
        poredem_fluid::FluidError::LengthMismatch { got: 3, .. }
    ));
}

#[test]
fn a_resumed_fluid_with_a_carried_order_steps_bit_for_bit_like_the_original() {
    let mut rng = Rng::new(8);
    let network = start(&mut rng);
    let mut original = fluid_on(network);
    for _ in 0..20 {
        let (next, previous, transfer) = change(original.network(), &mut rng);
        let w = transfer.apply(original.fluid_content());
        original
            .replace_network_tracked(next, w, None, &previous)
            .unwrap();
        squeeze(&mut [&mut original], &mut rng);
        original.step(DT).unwrap();
    }
    let text = serde_json::to_string(&original).unwrap();
    let mut resumed: Fluid = serde_json::from_str(&text).unwrap();
    // A fresh AMD ordering of the current pattern would give other rounding; the resumed
    // fluid must use the carried order it was saved with.
    let mut reordered = Fluid::new(
        original.network().clone(),
        FluidParams::default(),
        SolverOptions::default(),
    )
    .unwrap();
    reordered
        .set_fluid_content(original.fluid_content())
        .unwrap();
    for step in 0..20 {
        if step % 2 == 1 {
            let (next, previous, transfer) = change(original.network(), &mut rng);
            for fluid in [&mut original, &mut resumed, &mut reordered] {
                let w = transfer.apply(fluid.fluid_content());
                fluid
                    .replace_network_tracked(next.clone(), w, None, &previous)
                    .unwrap();
            }
        }
        squeeze(&mut [&mut original, &mut resumed, &mut reordered], &mut rng);
        original.step(DT).unwrap();
        resumed.step(DT).unwrap();
        reordered.step(DT).unwrap();
        let bits = |f: &Fluid| {
            f.pressures()
                .iter()
                .map(|u| u.to_bits())
                .collect::<Vec<_>>()
        };
        assert_eq!(bits(&original), bits(&resumed), "step {step}");
        assert_eq!(
            original.boundary_outflow().to_bits(),
            resumed.boundary_outflow().to_bits()
        );
        assert!(pressure_gap(&original.pressures(), &reordered.pressures()) <= 1e-8);
    }
}

/// The parts of `network` as [`Fluid::refill_network_tracked`] takes them, with the
/// conduits' pore pairs and lengths overridden by `edit` (to build bad parts).
fn refill(
    fluid: &mut Fluid,
    network: &Network,
    w: Vec<f64>,
    previous: &[usize],
    areas: Option<&[f64]>,
    drained: Option<&[bool]>,
    edit: impl Fn(usize, Conduit) -> Conduit,
) -> poredem_fluid::Result<poredem_fluid::PatternChange> {
    let parts = NetworkParts {
        areas: areas.unwrap_or(network.areas()),
        centroids: network.centroids(),
        conduits: || {
            network
                .conduits()
                .iter()
                .enumerate()
                .map(|(k, &c)| edit(k, c))
        },
        drained: drained.unwrap_or(network.drained()),
    };
    fluid.refill_network_tracked(parts, w, previous)
}

#[test]
fn a_network_refilled_in_place_steps_bit_for_bit_like_a_replaced_one_and_bad_parts_change_nothing()
{
    let mut rng = Rng::new(11);
    let network = start(&mut rng);
    let mut replaced = fluid_on(network.clone());
    let mut refilled = fluid_on(network);
    let bits = |f: &Fluid| {
        let mut b: Vec<u64> = f.pressures().iter().map(|u| u.to_bits()).collect();
        b.extend(f.fluid_content().iter().map(|w| w.to_bits()));
        b.push(f.boundary_outflow().to_bits());
        b
    };
    for step in 0..40 {
        let (next, previous, transfer) = change(replaced.network(), &mut rng);
        let w = transfer.apply(replaced.fluid_content());
        let a = replaced
            .replace_network_tracked(next.clone(), w, None, &previous)
            .unwrap();
        let w = transfer.apply(refilled.fluid_content());
        let b = refill(&mut refilled, &next, w, &previous, None, None, |_, c| c).unwrap();
        assert_eq!(a, b, "step {step}");
        assert_eq!(replaced.network(), refilled.network(), "step {step}");
        squeeze(&mut [&mut replaced, &mut refilled], &mut rng);
        replaced.step(DT).unwrap();
        refilled.step(DT).unwrap();
        assert_eq!(bits(&replaced), bits(&refilled), "step {step}");
    }
    assert_eq!(replaced.amd_orderings(), refilled.amd_orderings());
    assert_eq!(
        replaced.numeric_factorisations(),
        refilled.numeric_factorisations()
    );

    // Each bad part is refused with the error naming it, and the fluid is as it was.
    let (next, previous, transfer) = change(refilled.network(), &mut rng);
    let w = transfer.apply(refilled.fluid_content());
    let n = next.n_pores();
    let before = serde_json::to_string(&refilled).unwrap();
    let mut nan_area = next.areas().to_vec();
    nan_area[n / 2] = f64::NAN;
    let short_mask = vec![false; n - 1];
    type Case<'a> = (
        &'a str,
        Option<&'a [f64]>,
        Option<&'a [bool]>,
        Vec<f64>,
        &'a [usize],
        fn(usize, Conduit) -> Conduit,
    );
    let cases: [Case<'_>; 6] = [
        (
            "NaN area",
            Some(&nan_area),
            None,
            w.clone(),
            &previous,
            |_, c| c,
        ),
        (
            "short drained mask",
            None,
            Some(&short_mask),
            w.clone(),
            &previous,
            |_, c| c,
        ),
        (
            "contents of the wrong length",
            None,
            None,
            w[1..].to_vec(),
            &previous,
            |_, c| c,
        ),
        (
            "predecessors of the wrong length",
            None,
            None,
            w.clone(),
            &previous[1..],
            |_, c| c,
        ),
        (
            "a conduit to a pore that is not there",
            None,
            None,
            w.clone(),
            &previous,
            |k, c| {
                if k == 3 {
                    Conduit {
                        pores: [c.pores[0], usize::MAX / 2],
                        ..c
                    }
                } else {
                    c
                }
            },
        ),
        (
            "a conduit of zero length",
            None,
            None,
            w.clone(),
            &previous,
            |k, c| {
                if k == 7 {
                    Conduit { length: 0.0, ..c }
                } else {
                    c
                }
            },
        ),
    ];
    for (what, areas, drained, w, previous, edit) in cases {
        let err = refill(&mut refilled, &next, w, previous, areas, drained, edit).expect_err(what);
        let text = err.to_string();
        eprintln!("{what}: {text}");
        assert_eq!(serde_json::to_string(&refilled).unwrap(), before, "{what}");
    }
    // And the good parts are still taken afterwards.
    refill(&mut refilled, &next, w, &previous, None, None, |_, c| c).unwrap();
}
