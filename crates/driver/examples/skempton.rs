//! Skempton's B of the coupled model: a bonded ring sample, undrained, an isotropic
//! total-stress step under mode 1, for a sweep of fluid bulk moduli chosen so that the
//! 2D prediction `B = (B_f/n)/(K_s + B_f/n)` spans 0.2–0.99; prints the table.
//!
//! Writes `skempton.png`/`.svg` (measured against predicted B) and
//! `skempton_error.png`/`.svg` (the departure in %, with the discrete prediction) to
//! `--out DIR` (default `target/examples/skempton`).
//!
//! `cargo run --release -p poredem --example skempton [-- [--out DIR] [--targets B,B,…]
//! [PARTICLES [SEED]]]`: `--targets` lists the predicted B of the sweep (default 0.2, 0.5,
//! 0.8, 0.9, 0.95, 0.99).

mod common;

use poredem::output::plots::{Chart, Series};
use poredem::poroelastic::{
    BondedSampleSpec, bonded_ring_sample, drained_bulk_modulus, fluid_bulk_modulus_for,
    ring_porosity, skempton_point,
};

/// Relative size of the stress steps (drained and undrained).
const STEP: f64 = 0.01;

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let arguments = common::arguments("target/examples/skempton")?;
    arguments.only(&["targets"])?;
    let targets: Vec<f64> = match arguments.option::<String>("targets")? {
        None => vec![0.2, 0.5, 0.8, 0.9, 0.95, 0.99],
        Some(list) => list
            .split(',')
            .map(|b| match b.trim().parse::<f64>() {
                Ok(b) if b > 0.0 && b < 1.0 => Ok(b),
                _ => Err(format!(
                    "--targets {list}: allowed a comma list of B in (0, 1)"
                )),
            })
            .collect::<Result<_, _>>()?,
    };
    let out = arguments.out.clone();
    let mut args = arguments.positional.into_iter();
    let mut spec = BondedSampleSpec::default();
    if let Some(n) = args.next() {
        spec.particles = n.parse()?;
    }
    if let Some(s) = args.next() {
        spec.seed = s.parse()?;
    }
    let started = std::time::Instant::now();
    let sample = bonded_ring_sample(&spec)?;
    let bulk = drained_bulk_modulus(&sample, spec.stress, STEP)?;
    let porosity = ring_porosity(&sample)?;
    println!(
        "{} discs, κ = {}, p = {} kPa, {} bonds: K_s = {:.4} MPa (drained +{} % step), n = {:.4}  [{:.1} s]",
        spec.particles,
        spec.stiffness_number,
        spec.stress / 1e3,
        sample.contacts().len(),
        bulk / 1e6,
        STEP * 100.0,
        porosity,
        started.elapsed().as_secs_f64()
    );
    println!(
        "| B target | B_f (MPa) | B predicted | B measured | error | β exposed | λ | B with λ | error with λ | Δp (Pa) | Δū (Pa) | steps | fluid balance |"
    );
    println!("| --- | --- | --- | --- | --- | --- | --- | --- | --- | --- | --- | --- | --- |");
    let (mut measured, mut discrete, mut predicted) = (Vec::new(), Vec::new(), Vec::new());
    for target in targets {
        let b_f = fluid_bulk_modulus_for(target, bulk, porosity);
        let point = skempton_point(&sample, spec.stress, bulk, b_f, STEP)?;
        predicted.push(point.predicted);
        measured.push((point.predicted, point.measured));
        discrete.push((point.predicted, point.predicted_discrete));
        println!(
            "| {target} | {:.4} | {:.4} | {:.4} | {:+.2} % | {:.4} | {:.4} | {:.4} | {:+.2} % | {:.1} | {:.1} | {} | {:.1e} |  [{:.1} s]",
            b_f / 1e6,
            point.predicted,
            point.measured,
            100.0 * point.relative_error(),
            point.wetted_fraction,
            point.pore_area_ratio,
            point.predicted_discrete,
            100.0 * point.relative_error_discrete(),
            point.stress_change,
            point.pressure_change,
            point.steps,
            point.fluid_balance_error,
            started.elapsed().as_secs_f64()
        );
    }
    let diagonal = vec![(0.0, 0.0), (1.0, 1.0)];
    let chart = Chart {
        title: format!(
            "Skempton B, bonded {}-disc ring, undrained +1 % isotropic step",
            spec.particles
        ),
        x_label: "B predicted, (B_f/n)/(K_s + B_f/n)".into(),
        y_label: "B measured, Δū/Δp".into(),
        series: vec![
            Series::line("measured = predicted", diagonal),
            Series::scatter("measured", measured.clone()),
        ],
    };
    std::fs::create_dir_all(&out)?;
    chart.write(&out, "skempton")?;
    let percent = |points: &[(f64, f64)]| -> Vec<(f64, f64)> {
        points
            .iter()
            .zip(&predicted)
            .map(|(&(_, b), &p)| (p, 100.0 * (b / p - 1.0)))
            .collect()
    };
    Chart {
        title: "Skempton B: departure from the continuum prediction".into(),
        x_label: "B predicted".into(),
        y_label: "B / B predicted − 1 (%)".into(),
        series: vec![
            Series::line("+3 %", vec![(0.2, 3.0), (1.0, 3.0)]),
            Series::line("−3 %", vec![(0.2, -3.0), (1.0, -3.0)]),
            Series::line("λ(B_f/n)/(K_s + λB_f/n), λ measured", percent(&discrete)),
            Series::scatter("measured", percent(&measured)),
        ],
    }
    .write(&out, "skempton_error")?;
    println!(
        "wrote {} and {}",
        out.join("skempton.png").display(),
        out.join("skempton_error.png").display()
    );
    Ok(())
}
