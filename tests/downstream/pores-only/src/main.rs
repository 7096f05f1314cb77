//! Uses `poredem-pores` from another project — with only the `poredem-geometry` shapes it
//! takes as input — on three discs (radius r, centres s apart in an equilateral triangle,
//! neighbours overlapping) inside a square ring of side 5s, and checks it against closed
//! forms:
//!
//! - two pores: the triangle between the discs, of area √3 s²/4 − πr²/2 + (3/2)·lens
//!   (three 60° sectors overlap pairwise in half a lens each), and the rest of the ring;
//!   together they are the ring minus the union of the discs, 3πr² − 3·lens; Euler's
//!   formula V − E + F = 1 + C holds;
//! - the exposed arcs of each pore close around it, so a uniform pressure exerts no net
//!   force on a pore's walls;
//! - one conduit across each of the three contacts, between the two pores;
//! - when disc 2 moves off disc 0 the two pores merge into one whose area is the ring minus
//!   the new union, and the fluid transfer conserves Σw;
//! - a malformed contact is a typed error.
//!
//! Prints one line per check and exits with a failure status at the first that fails.

use std::error::Error;
use std::f64::consts::PI;
use std::process::ExitCode;

use glam::DVec2;
use poredem_geometry::{Ellipse, arc_pressure_load};
use poredem_pores::{Body, PoreError, PoreNetwork};

/// Spacing s of the disc centres, m.
const S: f64 = 1e-3;
/// Disc radius r, m: slightly above s/2, so neighbours overlap.
const R: f64 = 0.51e-3;

fn main() -> ExitCode {
    match run() {
        Ok(()) => {
            println!("pores-only: every check passed");
            ExitCode::SUCCESS
        }
        Err(failure) => {
            eprintln!("pores-only: FAILED: {failure}");
            ExitCode::FAILURE
        }
    }
}

/// Area of the lens of two discs of radius `R` whose centres are `d` apart.
fn lens(d: f64) -> f64 {
    2.0 * R * R * (d / (2.0 * R)).acos() - 0.5 * d * (4.0 * R * R - d * d).sqrt()
}

fn run() -> Result<(), Box<dyn Error>> {
    let disc = |x: f64, y: f64| Ellipse::disc(S * DVec2::new(x, y), R);
    let mut particles = vec![
        disc(0.0, 0.0)?,
        disc(1.0, 0.0)?,
        disc(0.5, 0.75_f64.sqrt())?,
    ];
    let ring =
        [(-2.0, -2.0), (3.0, -2.0), (3.0, 3.0), (-2.0, 3.0)].map(|(x, y)| S * DVec2::new(x, y));
    let ring_area = 25.0 * S * S;
    let p = Body::particle;
    let contacts = [[p(0), p(1)], [p(1), p(2)], [p(2), p(0)]];
    let mut network = PoreNetwork::build(&particles, &ring, &contacts)?;

    if network.n_pores() != 2 || !network.euler_counts().holds() {
        return Err(format!(
            "expected 2 pores and Euler's formula, got {} pores, {:?}",
            network.n_pores(),
            network.euler_counts()
        )
        .into());
    }
    println!("ok   two pores, V - E + F = 1 + C");

    let areas = network.pore_areas().to_vec();
    let tol = 1e-12 * ring_area;
    let triangle = 0.5 * 0.75_f64.sqrt() * S * S - 0.5 * PI * R * R + 1.5 * lens(S);
    let union = 3.0 * PI * R * R - 3.0 * lens(S);
    let (inner, outer) = if areas[0] < areas[1] { (0, 1) } else { (1, 0) };
    close("triangular pore area (m^2)", areas[inner], triangle, tol)?;
    close(
        "outer pore area (m^2)",
        areas[outer],
        ring_area - union - triangle,
        tol,
    )?;
    close(
        "pores + union of discs = ring (m^2)",
        areas.iter().sum::<f64>() + union,
        ring_area,
        tol,
    )?;

    // Uniform pressure u on every exposed arc of one pore: the walls' forces cancel.
    let (pressure, thickness) = (1e4, 0.44e-3);
    for pore in [inner, outer] {
        let mut force = DVec2::ZERO;
        let mut arcs = 0;
        for arc in network
            .exposed_arcs()
            .filter(|arc| arc.pore as usize == pore)
        {
            let centre = match arc.body {
                Body::Particle(k) => particles[k as usize].centre(),
                _ => arc.start, // a ring segment: any reference point gives the same force
            };
            force += arc_pressure_load(centre, arc.start, arc.end, pressure, thickness).force;
            arcs += 1;
        }
        let scale = pressure * thickness * S; // a typical wall force, N
        close(
            &format!("net pressure force on the {arcs} walls of pore {pore} (N)"),
            force.length(),
            0.0,
            1e-12 * scale,
        )?;
    }

    let conduits: Vec<_> = network.conduits().collect();
    let joins_both = |c: &poredem_pores::Conduit| {
        let mut pores = [c.pores[0] as usize, c.pores[1] as usize];
        pores.sort_unstable();
        pores == [0, 1]
    };
    if conduits.len() != 3 || !conduits.iter().all(joins_both) {
        return Err(format!("expected 3 conduits between pores 0 and 1, got {conduits:?}").into());
    }
    println!("ok   one conduit across each contact, between the two pores");

    // Disc 2 moves up and right: it leaves disc 0, keeps disc 1, and the pores merge.
    let w = network.pore_areas().to_vec(); // fluid contents (m² per unit thickness)
    particles[2] = particles[2].with_pose(S * DVec2::new(0.7, 0.9), 0.0);
    let churn = network.update(&particles, &ring, &[], &[[p(2), p(0)]])?;
    if (network.n_pores(), churn.merged) != (1, 1) {
        return Err(format!(
            "expected one merged pore, got {} pores, {churn:?}",
            network.n_pores()
        )
        .into());
    }
    println!("ok   the broken contact merges the two pores");
    let d12 = particles[1].centre().distance(particles[2].centre());
    let merged = ring_area - (3.0 * PI * R * R - lens(S) - lens(d12));
    close(
        "merged pore area (m^2)",
        network.pore_areas()[0],
        merged,
        tol,
    )?;
    let mut new_w = Vec::new();
    network.transfer_fluid(&w, &mut new_w)?;
    close(
        "fluid transfer conserves sum w (m^2)",
        new_w.iter().sum(),
        w.iter().sum(),
        1e-15 * ring_area,
    )?;

    match PoreNetwork::build(&particles, &ring, &[[p(1), p(1)]]) {
        Err(error @ PoreError::SelfContact { .. }) => println!("ok   a self contact: {error}"),
        other => {
            return Err(
                format!("self contact: expected SelfContact, got {:?}", other.err()).into(),
            );
        }
    }
    Ok(())
}

/// `Ok` when `got` is within `tolerance` of `expected`; prints the check either way.
fn close(what: &str, got: f64, expected: f64, tolerance: f64) -> Result<(), Box<dyn Error>> {
    if (got - expected).abs() <= tolerance {
        println!("ok   {what}: {got:e} (expected {expected:e})");
        Ok(())
    } else {
        Err(format!("{what}: got {got:e}, expected {expected:e} within {tolerance:e}").into())
    }
}
