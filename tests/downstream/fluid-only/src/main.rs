//! Uses `poredem-fluid` from another project, with nothing else of poredem, on pore
//! networks built from plain data (areas, centroids, pore pairs), and checks it against
//! closed forms.
//!
//! - **Darcy test** on a C × R lattice of pores s apart, inlet row at Δp, outlet row at 0,
//!   Hagen–Poiseuille conduits of diameter d: every column is R − 1 conduits in series and
//!   the rows are equipotentials, so Q = C·k·Δp/(R − 1) with k = πd⁴/(128 μ s), and the
//!   intrinsic permeability κ = Q μ H/(W t Δp) = πd⁴/(128 s t) — hence κ ∝ d⁴: doubling
//!   the conduits multiplies it by 16.
//! - **Pressure relaxation** between two closed pores of volume V joined by one conduit:
//!   the sum of the pressures is conserved (no drained pore) and implicit Euler shrinks
//!   their difference by exactly 1/(1 + 2kB_fΔt/V) per step.
//!
//! Prints one line per check and exits with a failure status at the first that fails.

use std::error::Error;
use std::process::ExitCode;

use glam::DVec2;
use poredem_fluid::{
    ConduitLaw, DarcyTest, Fluid, FluidError, FluidParams, Network, SolverOptions, pipe_conductance,
};

fn main() -> ExitCode {
    match run() {
        Ok(()) => {
            println!("fluid-only: every check passed");
            ExitCode::SUCCESS
        }
        Err(failure) => {
            eprintln!("fluid-only: FAILED: {failure}");
            ExitCode::FAILURE
        }
    }
}

fn run() -> Result<(), Box<dyn Error>> {
    darcy_permeability_scales_with_d4()?;
    two_pores_relax_at_the_implicit_euler_rate()?;
    bad_input_is_a_typed_error()?;
    Ok(())
}

/// Pore spacing s, m.
const SPACING: f64 = 0.2e-3;
/// Pore area, m².
const PORE_AREA: f64 = 5e-9;

fn darcy_permeability_scales_with_d4() -> Result<(), Box<dyn Error>> {
    let (columns, rows) = (6, 9);
    let index = |column: usize, row: usize| row * columns + column;
    let mut centroids = Vec::new();
    for row in 0..rows {
        for column in 0..columns {
            centroids.push(SPACING * DVec2::new(column as f64, row as f64));
        }
    }
    let mut pairs = Vec::new();
    for row in 0..rows {
        for column in 0..columns {
            if column + 1 < columns {
                pairs.push([index(column, row), index(column + 1, row)]);
            }
            if row + 1 < rows {
                pairs.push([index(column, row), index(column, row + 1)]);
            }
        }
    }
    let network = Network::from_centroids(vec![PORE_AREA; rows * columns], centroids, &pairs)?;

    let (pressure_drop, thickness, viscosity) = (1.0e3, 0.44e-3, 1.0e-3); // Pa, m, Pa·s
    let test = DarcyTest::new(
        (0..columns).map(|c| index(c, rows - 1)).collect(), // inlet: top row
        (0..columns).map(|c| index(c, 0)).collect(),        // outlet: bottom row
        pressure_drop,
        columns as f64 * SPACING,
        (rows - 1) as f64 * SPACING,
        thickness,
        viscosity,
    );

    let mut permeabilities = Vec::new();
    for diameter in [40e-6, 80e-6] {
        let result = test.run_on_network(&network, &ConduitLaw::pipe(diameter))?;
        let k = pipe_conductance(diameter, viscosity, SPACING);
        let inflow = columns as f64 * k * pressure_drop / (rows - 1) as f64;
        close(
            "Darcy inflow Q (m^3/s)",
            result.inflow,
            inflow,
            1e-10 * inflow,
        )?;
        close(
            "outflow = inflow (m^3/s)",
            result.outflow,
            result.inflow,
            1e-10 * inflow,
        )?;
        let kappa = std::f64::consts::PI * diameter.powi(4) / (128.0 * SPACING * thickness);
        close(
            "intrinsic permeability = pi d^4/(128 s t) (m^2)",
            result.intrinsic_permeability,
            kappa,
            1e-10 * kappa,
        )?;
        // The rows are equipotentials: p = Δp·row/(R − 1).
        for row in 0..rows {
            let expected = pressure_drop * row as f64 / (rows - 1) as f64;
            for column in 0..columns {
                let p = result.flow.pressures[index(column, row)];
                if (p - expected).abs() > 1e-9 * pressure_drop {
                    return Err(format!(
                        "pressure at row {row}, column {column}: {p} Pa, expected {expected} Pa"
                    )
                    .into());
                }
            }
        }
        println!("ok   pressures linear in height, rows equipotential");
        permeabilities.push(result.intrinsic_permeability);
    }
    close(
        "kappa(2d)/kappa(d) = 16",
        permeabilities[1] / permeabilities[0],
        16.0,
        1e-10,
    )?;
    Ok(())
}

fn two_pores_relax_at_the_implicit_euler_rate() -> Result<(), Box<dyn Error>> {
    let centroids = vec![DVec2::ZERO, DVec2::new(SPACING, 0.0)];
    let network = Network::from_centroids(vec![PORE_AREA; 2], centroids, &[[0, 1]])?;
    let params = FluidParams::default(); // water, 80 µm pipes
    let volume = PORE_AREA * params.thickness;
    let k = pipe_conductance(80e-6, params.viscosity, SPACING);
    let rate = 2.0 * k * params.bulk_modulus / volume; // 1/s, decay rate of u₀ − u₁
    let dt = 0.5 / rate;
    let factor = 1.0 / (1.0 + rate * dt);

    let mut fluid = Fluid::new(network, params, SolverOptions::default())?;
    let (u0, u1) = (80e3, 20e3); // Pa
    fluid.set_pressures(&[u0, u1])?;
    let total = fluid.total_fluid();
    let steps = 10;
    for _ in 0..steps {
        fluid.step(dt)?;
    }
    let u = fluid.pressures();
    let difference = (u0 - u1) * factor.powi(steps);
    close(
        "u0 - u1 after 10 implicit steps (Pa)",
        u[0] - u[1],
        difference,
        1e-9 * (u0 - u1),
    )?;
    close(
        "u0 + u1 conserved (Pa)",
        u[0] + u[1],
        u0 + u1,
        1e-9 * (u0 + u1),
    )?;
    close(
        "fluid volume conserved (m^3)",
        fluid.total_fluid(),
        total,
        1e-14 * total,
    )?;
    close(
        "nothing leaves a closed network (m^3)",
        fluid.boundary_outflow(),
        0.0,
        0.0,
    )?;
    Ok(())
}

fn bad_input_is_a_typed_error() -> Result<(), Box<dyn Error>> {
    let result = Network::from_centroids(
        vec![PORE_AREA, -1e-9],
        vec![DVec2::ZERO, DVec2::X],
        &[[0, 1]],
    );
    match result {
        Err(error @ FluidError::InvalidPoreArea { .. }) => {
            println!("ok   negative pore area: {error}")
        }
        other => {
            return Err(format!("negative area: expected InvalidPoreArea, got {other:?}").into());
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
