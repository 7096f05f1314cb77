//! Synthetic contact sets drawn from known S(θ), f_n(θ), f_t(θ), shared by the integration
//! tests and the benchmark.
//!
//! Contact normals are drawn over the full circle by rejection from S(θ); forces are the
//! fitted laws times a zero-mean multiplicative noise (normal) or plus a zero-mean additive
//! noise (tangential), so every estimator's expectation is the truth and its error falls as
//! 1/√M.

#![allow(dead_code)]

use std::f64::consts::PI;

use glam::DVec2;
use poredem_micro::{Assembly, ContactRecord, FabricFit, ForceFit};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

/// The distributions a synthetic set is drawn from.
#[derive(Debug, Clone, Copy)]
pub struct Truth {
    pub fabric: FabricFit,
    pub forces: ForceFit,
}

impl Truth {
    /// All anisotropies along one direction, b_n = 0.
    pub fn coaxial(a_n: f64, a_f: f64, a_t: f64, theta: f64) -> Self {
        Self {
            fabric: FabricFit {
                a_n,
                theta_a: theta,
                b_n: 0.0,
                theta_b: 0.0,
            },
            forces: ForceFit {
                f_0: 10.0,
                a_f,
                theta_n: theta,
                a_t,
                theta_t: theta,
            },
        }
    }
}

/// How to build the set.
#[derive(Debug, Clone, Copy)]
pub struct Draw {
    /// Number of particle–particle contacts M.
    pub contacts: usize,
    pub seed: u64,
    /// Relative amplitude of the uniform noise on f_n, and of the noise on f_t relative to f_0.
    pub noise: f64,
    /// Branch length of every contact (equal discs); `None` draws lengths in [0.5, 1.5] mm.
    pub branch_length: Option<f64>,
}

impl Default for Draw {
    fn default() -> Self {
        Self {
            contacts: 20_000,
            seed: 1,
            noise: 0.5,
            branch_length: Some(1e-3),
        }
    }
}

/// A synthetic set: M contacts among M/2 particles (γ ≈ 4) in an area with m_v = 2e6 /m².
pub fn synthetic_contacts(truth: &Truth, draw: &Draw) -> (Vec<ContactRecord>, Assembly) {
    let mut rng = ChaCha8Rng::seed_from_u64(draw.seed);
    let bound = 1.0 + truth.fabric.a_n + truth.fabric.b_n;
    let particles = (draw.contacts / 2).max(2);
    let mut contacts = Vec::with_capacity(draw.contacts);
    while contacts.len() < draw.contacts {
        let theta = 2.0 * PI * rng.random::<f64>();
        if rng.random::<f64>() * bound > 2.0 * PI * truth.fabric.density(theta) {
            continue;
        }
        let normal = DVec2::from_angle(theta);
        let length = draw
            .branch_length
            .unwrap_or_else(|| 1e-3 * (0.5 + rng.random::<f64>()));
        let normal_force = truth.forces.normal_force(theta)
            * (1.0 + draw.noise * (2.0 * rng.random::<f64>() - 1.0));
        let tangential_force = truth.forces.tangential_force(theta)
            + draw.noise * truth.forces.f_0 * (2.0 * rng.random::<f64>() - 1.0);
        let a = rng.random_range(0..particles);
        let b = (a + 1 + rng.random_range(0..particles - 1)) % particles;
        contacts.push(ContactRecord::between(
            a,
            b,
            normal,
            length * normal,
            normal_force,
            tangential_force,
        ));
    }
    let area = draw.contacts as f64 / 2e6;
    (contacts, Assembly::new(particles, area))
}

/// The same contacts turned anticlockwise by `angle` (normals and branches; the force
/// components in the contact frame are unchanged).
pub fn rotated(contacts: &[ContactRecord], angle: f64) -> Vec<ContactRecord> {
    let r = DVec2::from_angle(angle);
    contacts
        .iter()
        .map(|c| ContactRecord {
            normal: r.rotate(c.normal),
            branch: r.rotate(c.branch),
            ..*c
        })
        .collect()
}

/// |a − b| for two directions of period `period`.
pub fn angle_error(a: f64, b: f64, period: f64) -> f64 {
    let d = (a - b).rem_euclid(period);
    d.min(period - d)
}
