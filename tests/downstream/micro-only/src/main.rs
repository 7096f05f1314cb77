//! Uses `poredem-micro` from another project, with nothing else of poredem, on a contact
//! list built by hand, and checks it against closed forms.
//!
//! The assembly is one grain with 2K neighbours at distance ℓ in the directions
//! θ_k = kπ/K (k = 0..2K), pushed by normal forces f_n(θ) = f₀(1 + a_f cos 2θ) and no
//! tangential force (the grain is in equilibrium since f_n(θ + π) = f_n(θ)). With
//! Σ_k cos²θ_k = K and Σ_k cos 2θ_k cos²θ_k = K/2, the contact stress
//! σ = (1/A) Σ f_n ℓ n⊗n is diagonal with
//!
//!   σ_xx = (f₀ℓK/A)(1 + a_f/2),  σ_yy = (f₀ℓK/A)(1 − a_f/2),
//!
//! so p' = f₀ℓK/A, q = f₀ℓK a_f/(2A), sin φ = a_f/2 — which is also the stress–force–fabric
//! prediction (eq 2.25) for the isotropic fabric a_n = 0 of equally spaced contacts. The
//! per-contact moment fit recovers f₀ and a_f exactly. Turning every contact by θ₀ turns
//! the principal direction by θ₀ and changes no magnitude. γ = 2M/N with M = 2K, N = 2K + 1.
//!
//! Prints one line per check and exits with a failure status at the first that fails.

use std::error::Error;
use std::process::ExitCode;

use glam::DVec2;
use poredem_micro::{AnalysisConfig, Analyzer, Assembly, ContactRecord, MicroError};

/// Half the number of neighbours: 2K = 24 contacts.
const K: usize = 12;
/// f₀, N.
const MEAN_FORCE: f64 = 20.0;
/// a_f.
const FORCE_ANISOTROPY: f64 = 0.4;
/// ℓ, m (a grain of radius 0.22 mm touching equal neighbours).
const BRANCH_LENGTH: f64 = 0.44e-3;
/// A, m² (unit thickness).
const AREA: f64 = 4.0e-6;

fn main() -> ExitCode {
    match run() {
        Ok(()) => {
            println!("micro-only: every check passed");
            ExitCode::SUCCESS
        }
        Err(failure) => {
            eprintln!("micro-only: FAILED: {failure}");
            ExitCode::FAILURE
        }
    }
}

/// The star of contacts around grain 0, every direction turned by `turn` (radians).
fn star(turn: f64) -> Vec<ContactRecord> {
    (0..2 * K)
        .map(|k| {
            let theta = k as f64 * std::f64::consts::PI / K as f64;
            let n = DVec2::from_angle(theta + turn);
            let normal_force = MEAN_FORCE * (1.0 + FORCE_ANISOTROPY * (2.0 * theta).cos());
            ContactRecord::between(0, k + 1, n, BRANCH_LENGTH * n, normal_force, 0.0)
        })
        .collect()
}

fn run() -> Result<(), Box<dyn Error>> {
    let assembly = Assembly::new(2 * K + 1, AREA);
    let mut analyzer = Analyzer::new(AnalysisConfig::default())?; // reused every "step"
    let d = analyzer.analyze(&star(0.0), &assembly)?;

    let scale = MEAN_FORCE * BRANCH_LENGTH * K as f64 / AREA; // f₀ℓK/A, Pa
    let p = scale;
    let q = 0.5 * scale * FORCE_ANISOTROPY;
    let tol = 1e-12 * scale;
    close(
        "sigma_xx (Pa)",
        d.stress.tensor.xx,
        scale * (1.0 + 0.5 * FORCE_ANISOTROPY),
        tol,
    )?;
    close(
        "sigma_yy (Pa)",
        d.stress.tensor.yy,
        scale * (1.0 - 0.5 * FORCE_ANISOTROPY),
        tol,
    )?;
    close("sigma_xy (Pa)", d.stress.tensor.xy, 0.0, tol)?;
    close(
        "p' = f0 l K / A (Pa)",
        d.stress.mean_effective_stress,
        p,
        tol,
    )?;
    close(
        "q = f0 l K a_f / 2A (Pa)",
        d.stress.deviatoric_stress,
        q,
        tol,
    )?;
    let sin_phi = d.stress.sin_phi.ok_or("sin phi undefined for p' > 0")?;
    close("sin phi = a_f / 2", sin_phi, 0.5 * FORCE_ANISOTROPY, 1e-12)?;
    close(
        "major principal direction (rad)",
        d.stress.major_direction,
        0.0,
        1e-12,
    )?;

    let fit = d.moment_fit;
    close(
        "fabric a_n of equally spaced contacts",
        fit.fabric.a_n,
        0.0,
        1e-12,
    )?;
    let forces = fit
        .forces
        .ok_or("no force fit for 12 distinct directions")?;
    close(
        "force fit f_0 (N)",
        forces.f_0,
        MEAN_FORCE,
        1e-12 * MEAN_FORCE,
    )?;
    close("force fit a_f", forces.a_f, FORCE_ANISOTROPY, 1e-12)?;
    close(
        "force fit a_t (no tangential force)",
        forces.a_t,
        0.0,
        1e-12,
    )?;
    let predicted = d
        .stress_force_fabric
        .sin_phi_coaxial
        .ok_or("no eq 2.25 prediction")?;
    close("eq 2.25 sin phi = measured", predicted, sin_phi, 1e-12)?;

    let c = d.coordination;
    close(
        "coordination 2M/N",
        c.coordination_number,
        2.0 * (2 * K) as f64 / (2 * K + 1) as f64,
        1e-15,
    )?;
    if (c.particle_contacts, c.floaters, c.rattlers) != (2 * K, 0, 2 * K) {
        return Err(format!("contacts, floaters, rattlers: {c:?}").into());
    }
    println!("ok   M = 2K, no floaters, the 2K neighbours are rattlers");

    // The same assembly turned by θ₀: directions turn with it, magnitudes do not change.
    let turn = 0.5;
    let turned = analyzer.analyze(&star(turn), &assembly)?;
    close(
        "turned: major direction (rad)",
        turned.stress.major_direction,
        turn,
        1e-12,
    )?;
    close(
        "turned: p' (Pa)",
        turned.stress.mean_effective_stress,
        p,
        tol,
    )?;
    close("turned: q (Pa)", turned.stress.deviatoric_stress, q, tol)?;

    // Bad input is a typed error, never NaN: a normal that is not a unit vector.
    let mut bad = star(0.0);
    bad[3].normal *= 2.0;
    match analyzer.analyze(&bad, &assembly) {
        Err(error @ MicroError::NormalNotUnit { .. }) => println!("ok   non-unit normal: {error}"),
        other => {
            return Err(format!("non-unit normal: expected NormalNotUnit, got {other:?}").into());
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
