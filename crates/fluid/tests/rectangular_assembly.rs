//! The three checks of thesis 3.8 on a small fixed assembly of discs, through the same
//! code as the `consolidation`, `equalization` and `permeability` examples
//! (`examples/common`): a 2,000-disc square prepared with the DEM, its exact pore network,
//! and the fluid on it. Sized to a few seconds in release mode.

#[allow(dead_code)] // the examples' command line and charts are not used here
#[path = "../examples/common/mod.rs"]
mod examples_common;

use std::sync::OnceLock;

mod common;

use examples_common::assembly::{Assembly, AssemblySpec, build_assembly};
use examples_common::experiments::{
    THESIS_DIAMETERS, consolidation, equalization, log_slopes, permeability_sweep,
};
use poredem_fluid::FluidParams;

const PARTICLES: usize = 2000;

/// One assembly shared by the tests (preparing it is the slow part).
fn assembly() -> &'static Assembly {
    static ASSEMBLY: OnceLock<Result<Assembly, String>> = OnceLock::new();
    ASSEMBLY
        .get_or_init(|| build_assembly(&AssemblySpec::new(PARTICLES, 7)).map_err(|e| e.to_string()))
        .as_ref()
        .expect("the assembly is prepared")
}

#[test]
fn prepared_assembly_is_a_jammed_square_with_drained_faces() {
    let a = assembly();
    println!("{}", a.summary());
    assert_eq!(a.particles.len(), PARTICLES);
    let r = &a.report;
    // The size servo stops within 5 % of its 100 kPa target; a frictionless jammed disc
    // packing has γ near 4 and few floaters.
    assert!(
        (r.mean_stress / 1e5 - 1.0).abs() < 0.05,
        "{}",
        r.mean_stress
    );
    assert!(r.coordination > 3.2, "{}", r.coordination);
    assert!(r.floaters * 20 < PARTICLES, "{}", r.floaters);
    assert!(r.max_relative_overlap < 0.02, "{}", r.max_relative_overlap);
    // Every disc lies inside the walls, every pore too.
    let half = 0.5 * a.width();
    for p in &a.particles {
        assert!(p.centre().x.abs().max(p.centre().y.abs()) < half);
    }
    assert!(!a.bottom.is_empty() && !a.top.is_empty());
    let (bottom, top) = a.drained_levels();
    assert!(bottom < -0.8 * half && top > 0.8 * half, "{bottom} {top}");
}

#[test]
fn darcy_conductivity_scales_as_the_fourth_power_of_the_conduit_diameter() {
    let a = assembly();
    let points = permeability_sweep(a, &FluidParams::default(), &THESIS_DIAMETERS).unwrap();
    for p in &points {
        // Steady state: what enters at the top leaves at the bottom.
        assert!((p.inflow - p.outflow).abs() <= 1e-12 * p.inflow, "{p:?}");
    }
    // Only d changes, so K ∝ d⁴ holds to rounding.
    for slope in log_slopes(&points) {
        assert!((slope - 4.0).abs() < 1e-9, "{slope}");
    }
    // At the thesis' 80 µm the slice one D50 thick is fine sand, 1e-5 to 1e-4 m/s.
    let k80 = points[2].hydraulic_conductivity;
    assert!((1e-5..1e-4).contains(&k80), "{k80}");
}

#[test]
fn consolidation_of_the_disc_assembly_follows_terzaghi() {
    let a = assembly();
    let time_factors = [0.05, 0.1, 0.2, 0.5, 0.8];
    let result = consolidation(a, &FluidParams::default(), 50e3, &time_factors, 5e-4, 10).unwrap();
    assert!(
        result.mass_balance_error < 1e-12,
        "{}",
        result.mass_balance_error
    );
    for p in &result.profiles {
        println!(
            "T_v = {}: max bin error {:.3} %, rms pore error {:.3} %, U {:.4} vs {:.4}",
            p.time_factor,
            100.0 * p.max_bin_error,
            100.0 * p.rms_pore_error,
            p.degree_simulated,
            p.degree_terzaghi
        );
        // Height-binned means within 3 % of u0 of the series (SPEC §8), with c_v from the
        // measured κ and the storage porosity of the undrained layer; measured 2.1 % at
        // T_v = 0.05 falling to 0.25 % at 0.8 (ΔT_v = 5e-4).
        assert!(
            p.max_bin_error < 0.03,
            "T_v = {}: {}",
            p.time_factor,
            p.max_bin_error
        );
        assert!((p.degree_simulated - p.degree_terzaghi).abs() < 0.03);
    }
}

#[test]
fn equalization_reaches_the_exact_volume_weighted_mean_and_conserves_fluid() {
    let a = assembly();
    let u_max = 50e3;
    let result = equalization(a, &FluidParams::default(), u_max, 3, 1e-5, 5.0, 200).unwrap();
    // No drainage: Σw is changed only by antisymmetric fluxes, and with it Σ V u.
    assert!(result.max_mass_error < 1e-14, "{}", result.max_mass_error);
    assert!(result.max_mean_drift < 1e-9, "{}", result.max_mean_drift);
    let first = &result.history[0];
    let last = result.history.last().unwrap();
    assert!(first.max_deviation > 0.2 * u_max);
    // Every pore ends at its cluster's exact mean: by T_v = 5 the slowest mode of a closed
    // square has decayed by e^{-π²·5/4} ≈ 4e-6.
    assert!(last.max_deviation < 1e-3 * u_max, "{}", last.max_deviation);
    for (k, &u) in last.tracked.iter().enumerate() {
        assert!(
            (u - result.exact_mean).abs() < 1e-3 * u_max,
            "pore {k}: {u}"
        );
    }
    // The spread never grows (implicit Euler of a diffusion is a contraction in max norm
    // for an M-matrix).
    for w in result.history.windows(2) {
        assert!(w[1].max_deviation <= w[0].max_deviation * (1.0 + 1e-12) + 1e-6);
    }
}

#[test]
fn the_rotation_order_of_a_traced_assembly_gives_the_loads_of_the_angular_sort() {
    // The pore network's outline order feeds the load plan without a sort; on a real
    // assembly (wall contacts, corners, floaters) the plan must find the same gaps as the
    // general build, which sorts each body's arcs by angle.
    use glam::DVec2;
    use poredem_fluid::{BoundarySegment, ExposedArc};
    use poredem_pores::Body;

    let a = assembly();
    let (n, walls) = (a.particles.len(), &a.walls);
    let to_fluid = |arc: poredem_pores::ExposedArc| ExposedArc {
        body: match arc.body {
            Body::Particle(i) => i as usize,
            Body::Segment(k) => n + k as usize,
        },
        pore: arc.pore as usize,
        start: arc.start,
        end: arc.end,
    };
    let references: Vec<DVec2> = a
        .particles
        .iter()
        .map(|p| p.centre())
        .chain((0..walls.len()).map(|k| 0.5 * (walls[k] + walls[(k + 1) % walls.len()])))
        .collect();
    let closed: Vec<bool> = (0..references.len()).map(|b| b < n).collect();
    let boundary: Vec<BoundarySegment> = (0..walls.len())
        .map(|k| BoundarySegment {
            body: n + k,
            start: walls[k],
            end: walls[(k + 1) % walls.len()],
        })
        .collect();
    let n_pores = a.pores.n_pores();
    let build = |arcs: Vec<ExposedArc>, outline_order: bool| {
        common::load_plan(
            arcs,
            &references,
            &closed,
            &boundary,
            n_pores,
            outline_order,
        )
    };
    let sorted = build(a.pores.exposed_arcs().map(to_fluid).collect(), false);
    let ordered = build(
        a.pores
            .exposed_arcs_in_outline_order()
            .map(to_fluid)
            .collect(),
        true,
    );
    // Pressures varying from pore to pore, so a gap with the wrong neighbours shows.
    let pressures: Vec<f64> = (0..n_pores)
        .map(|j| 5e4 * (1.0 + ((j * 7919) % 1000) as f64 / 1000.0))
        .collect();
    let (x, y) = (
        sorted.loads(&pressures, 1e-3).unwrap(),
        ordered.loads(&pressures, 1e-3).unwrap(),
    );
    // u·t·r: the size of one arc's force (u ≤ 1e5 Pa, t = 1 mm); torques are that times r.
    let r_max = a.particles.iter().map(|p| p.a()).fold(0.0, f64::max);
    let scale = 1e5 * 1e-3 * r_max;
    for (body, (x, y)) in x.iter().zip(&y).enumerate() {
        assert!(
            (x.force - y.force).length() < 1e-12 * scale,
            "body {body}: {} vs {}",
            x.force,
            y.force
        );
        assert!(
            (x.torque - y.torque).abs() < 1e-12 * scale * r_max,
            "body {body}: {} vs {}",
            x.torque,
            y.torque
        );
    }
    assert_eq!(ordered.arcs().len(), sorted.arcs().len());
}
