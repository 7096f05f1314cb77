//! The sample's hydraulics at the start of a coupled run (SPEC §9): the Darcy
//! permeability of its pore network for the chosen thickness, its porosity, the
//! consolidation coefficient and the loading-to-drainage ratio `Π = ε̇·H²/c_v` that the
//! scaling keeps.
//!
//! Owns the measurement and its report, nothing else. The permeability is a steady
//! Darcy test on the run's own network, clipped to the square inscribed in the ring
//! (flow from its top band to its bottom band, impermeable sides), with the physical
//! viscosity, so the figure is the one a laboratory would measure on the physical sample.
//! Invariants: nothing here changes the run (the network is only read), and every figure
//! is physical; the simulated loading-to-drainage ratio equals the physical one by the
//! scaling's construction (`μ_sim = μ/(X·S)`, `B_f,sim = B_f/S`, `ε̇_sim = X·ε̇`), which
//! [`Hydraulics::simulated_ratio`] recomputes from the simulated values as a check.
//!
//! `c_v` is the rigid-skeleton value of SPEC §5, `c_v = κ B_f/(μ n)`. A compliant skeleton
//! of constrained modulus `M` stores more water per unit of pressure, `c_v = κ/(μ (n/B_f +
//! 1/M))`, so the ratio reported is a lower bound, reached when `M ≫ B_f/n`; the skeleton
//! raises it by the factor `1 + B_f/(n M)` (docs/driver.md, "Scaling").

use glam::DVec2;
use poredem_fluid::{Conduit, ConduitLaw, DarcyTest, Network};
use serde::{Deserialize, Serialize};

use crate::DriverError;
use crate::scaling::Scaling;

/// Height of the inlet and outlet bands of the Darcy test, in median diameters: thick
/// enough to hold a row of pores across the whole width, thin next to the sample.
pub const BAND_DIAMETERS: f64 = 2.0;

/// Pressure drop of the Darcy test (Pa). The network is linear, so K does not depend on it.
const PRESSURE_DROP: f64 = 1e3;

/// What `run.json` reports under `hydraulics` for a coupled run (physical values).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Hydraulics {
    /// Out-of-plane thickness t of the slice (m).
    pub thickness: f64,
    /// Porosity n: the pores' area over the area inside the ring.
    pub porosity: f64,
    /// Side of the square inscribed in the ring that the Darcy test runs on (m).
    pub darcy_square_side: f64,
    /// Distance between the mean centroid heights of the inlet and outlet bands (m).
    pub darcy_length: f64,
    /// Pores of the network inside the square that the test's flow can reach.
    pub darcy_pores: usize,
    /// Hydraulic conductivity K = Q/(i·W·t) with the physical viscosity (m/s).
    pub hydraulic_conductivity: f64,
    /// Intrinsic permeability κ = K μ/(ρ_w g) (m²).
    pub intrinsic_permeability: f64,
    /// Consolidation coefficient of a rigid skeleton, c_v = κ B_f/(μ n) (m²/s).
    pub consolidation_coefficient: f64,
    /// Sample height H: the ring's diameter (m).
    pub sample_height: f64,
    /// Loading-to-drainage ratio Π = ε̇·H²/c_v with the physical ε̇ and c_v: the strain the
    /// loading adds while a pressure difference across the sample equalises. A lower bound
    /// (rigid skeleton, see the module docs).
    pub loading_to_drainage_ratio: f64,
}

impl Hydraulics {
    /// The same ratio from the simulated strain rate, viscosity and bulk modulus of
    /// `scaling` (equal to [`Hydraulics::loading_to_drainage_ratio`] up to rounding).
    pub fn simulated_ratio(&self, scaling: &Scaling) -> f64 {
        let c_v = self.intrinsic_permeability * scaling.bulk_modulus
            / (scaling.viscosity * self.porosity);
        scaling.strain_rate * self.sample_height.powi(2) / c_v
    }
}

/// Measures the hydraulics of `network` (the coupled run's fluid network) inside a ring of
/// the given centre and area, with conduit law `law` at the physical values of `scaling`.
///
/// # Errors
/// [`DriverError::Fluid`] when the square holds no path from the top band to the bottom
/// band (a sample too small for the bands) or the law is invalid for the network.
pub fn measure(
    network: &Network,
    law: &ConduitLaw,
    centre: DVec2,
    ring_area: f64,
    scaling: &Scaling,
) -> Result<Hydraulics, DriverError> {
    let radius = (ring_area / std::f64::consts::PI).sqrt();
    let side = radius * std::f64::consts::SQRT_2;
    let darcy = darcy_in_square(
        network,
        law,
        centre,
        side,
        BAND_DIAMETERS * scaling.d50,
        scaling.thickness,
        scaling.physical_viscosity,
    )?;
    let pore_area: f64 = network.areas().iter().sum();
    let porosity = pore_area / ring_area;
    let consolidation_coefficient = darcy.permeability.intrinsic_permeability
        * scaling.physical_bulk_modulus
        / (scaling.physical_viscosity * porosity);
    let sample_height = 2.0 * radius;
    Ok(Hydraulics {
        thickness: scaling.thickness,
        porosity,
        darcy_square_side: side,
        darcy_length: darcy.length,
        darcy_pores: darcy.pores,
        hydraulic_conductivity: darcy.permeability.hydraulic_conductivity,
        intrinsic_permeability: darcy.permeability.intrinsic_permeability,
        consolidation_coefficient,
        sample_height,
        loading_to_drainage_ratio: scaling.physical_strain_rate * sample_height.powi(2)
            / consolidation_coefficient,
    })
}

/// A Darcy test clipped to a square: what it measured, over how many pores and what length.
#[derive(Clone, Debug)]
pub struct SquareDarcy {
    /// The test's result.
    pub permeability: poredem_fluid::Permeability,
    /// Distance between the mean centroid heights of the inlet and outlet pores (m).
    pub length: f64,
    /// Pores in the solved sub-network.
    pub pores: usize,
}

/// Steady Darcy test on the pores of `network` whose centroids lie in the axis-aligned
/// square of side `side` centred at `centre`: the pores within `band` of its top held at
/// Δp, those within `band` of its bottom at 0, conduits leaving the square closed (the
/// sides are impermeable). Pores the bands cannot reach through the square are left out
/// (they carry no flow). The hydraulic gradient is taken over the distance between the
/// two bands' mean centroid heights, the cross-section is the square's side times
/// `thickness`.
///
/// # Errors
/// [`DriverError::Fluid`] when no conduit path joins the two bands, or for an invalid
/// law or parameter.
pub fn darcy_in_square(
    network: &Network,
    law: &ConduitLaw,
    centre: DVec2,
    side: f64,
    band: f64,
    thickness: f64,
    viscosity: f64,
) -> Result<SquareDarcy, DriverError> {
    let half = 0.5 * side;
    let inside = |p: DVec2| (p - centre).abs().max_element() <= half;
    let top = centre.y + half - band;
    let bottom = centre.y - half + band;
    let centroids = network.centroids();
    let all_k = law.conductances(network.conduits().iter().map(|c| c.length), viscosity)?;

    // Components of the square's sub-network: its pores joined by the conduits inside it.
    // One takes part when it touches both bands; one touching a single band carries no
    // flow, and one touching neither would leave the steady system singular.
    let n = network.n_pores();
    let is_inside: Vec<bool> = centroids.iter().map(|&c| inside(c)).collect();
    let labels = poredem_fluid::cluster_labels(
        n,
        network
            .conduits()
            .iter()
            .map(|c| c.pores)
            .filter(|&[a, b]| is_inside[a] && is_inside[b]),
    );
    let mut reaches_top = vec![false; n];
    let mut reaches_bottom = vec![false; n];
    for pore in (0..n).filter(|&p| is_inside[p]) {
        reaches_top[labels[pore]] |= centroids[pore].y >= top;
        reaches_bottom[labels[pore]] |= centroids[pore].y <= bottom;
    }
    let mut index = vec![usize::MAX; n];
    let mut kept = 0;
    for pore in 0..n {
        if is_inside[pore] {
            let r = labels[pore];
            if reaches_top[r] && reaches_bottom[r] {
                index[pore] = kept;
                kept += 1;
            }
        }
    }
    let mut conduits = Vec::new();
    let mut conductances = Vec::new();
    for (c, &k) in network.conduits().iter().zip(&all_k) {
        let [a, b] = c.pores;
        if index[a] != usize::MAX && index[b] != usize::MAX {
            conduits.push(Conduit {
                pores: [index[a], index[b]],
                length: c.length,
            });
            conductances.push(k);
        }
    }
    let (mut inlet, mut outlet) = (Vec::new(), Vec::new());
    let (mut top_sum, mut bottom_sum) = (0.0, 0.0);
    for pore in (0..n).filter(|&p| index[p] != usize::MAX) {
        let y = centroids[pore].y;
        if y >= top {
            inlet.push(index[pore]);
            top_sum += y;
        } else if y <= bottom {
            outlet.push(index[pore]);
            bottom_sum += y;
        }
    }
    // Every kept cluster reaches both bands, so the two sets are empty only together (no
    // cluster kept); the test then names the empty set, and any positive length serves.
    let length = if inlet.is_empty() || outlet.is_empty() {
        side
    } else {
        top_sum / inlet.len() as f64 - bottom_sum / outlet.len() as f64
    };
    let test = DarcyTest::new(
        inlet,
        outlet,
        PRESSURE_DROP,
        side,
        length,
        thickness,
        viscosity,
    );
    let permeability = test.run(kept, &conduits, &conductances)?;
    Ok(SquareDarcy {
        permeability,
        length,
        pores: kept,
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::config::{ExperimentKind, RunConfig};

    /// An `nx × ny` square lattice of pores, spacing `h`, lower-left pore at `origin`, every
    /// neighbour pair joined by a conduit of length `h`.
    fn lattice(nx: usize, ny: usize, h: f64, origin: DVec2) -> (Vec<DVec2>, Vec<[usize; 2]>) {
        let id = |i: usize, j: usize| j * nx + i;
        let mut centroids = Vec::new();
        let mut pairs = Vec::new();
        for j in 0..ny {
            for i in 0..nx {
                centroids.push(origin + h * DVec2::new(i as f64, j as f64));
                if i + 1 < nx {
                    pairs.push([id(i, j), id(i + 1, j)]);
                }
                if j + 1 < ny {
                    pairs.push([id(i, j), id(i, j + 1)]);
                }
            }
        }
        (centroids, pairs)
    }

    #[test]
    fn a_square_lattice_has_the_conductivity_of_its_columns_whatever_lies_outside_the_square() {
        // Columns of conduits of conductance k, spacing h, across a width W: Q = (W/h)·k·Δp/
        // (H/h) = W k Δp/H, so K = Q ρ g H/(Δp W t) = k ρ g / t, whatever h, W and H.
        let h = 1e-4;
        let thickness = 4e-4;
        let viscosity = 1e-3;
        let diameter = 5e-5;
        let law = ConduitLaw::pipe(diameter);
        let k = poredem_fluid::pipe_conductance(diameter, viscosity, h);
        // A 21 × 21 lattice centred on the square, plus a ring of outside pores joined to it
        // and an island inside the square with no path to the bands.
        let (mut centroids, mut pairs) = lattice(21, 21, h, DVec2::new(-10.0 * h, -10.0 * h));
        let n_lattice = centroids.len();
        for j in 0..21 {
            // A pore to the right of the square, joined to the lattice's right column.
            centroids.push(DVec2::new(14.0 * h, (j as f64 - 10.0) * h));
            pairs.push([j * 21 + 20, n_lattice + j]);
        }
        let island = centroids.len();
        centroids.push(DVec2::new(0.35 * h, 0.35 * h));
        centroids.push(DVec2::new(0.65 * h, 0.35 * h));
        pairs.push([island, island + 1]);
        let areas = vec![1e-9; centroids.len()];
        let network = Network::from_centroids(areas, centroids, &pairs).unwrap();
        // Side 21 h: the lattice (20 h across) inside with each of its 21 columns owning a
        // width h, the outside column beyond it; bands of 0.6 h hold one row each.
        let darcy = darcy_in_square(
            &network,
            &law,
            DVec2::ZERO,
            21.0 * h,
            0.6 * h,
            thickness,
            viscosity,
        )
        .unwrap();
        assert_eq!(
            darcy.pores, n_lattice,
            "the island and the outside pores are left out"
        );
        assert!((darcy.length - 20.0 * h).abs() < 1e-15);
        // 21 columns of 20 conduits in series across W = 21 h over H = 20 h: K = k ρ g / t.
        let expected = k * 1000.0 * 9.81 / thickness;
        let relative = (darcy.permeability.hydraulic_conductivity / expected - 1.0).abs();
        assert!(
            relative < 1e-10,
            "K {} against k ρ g/t {expected} ({relative:e})",
            darcy.permeability.hydraulic_conductivity
        );
        // Inflow and outflow balance.
        let p = &darcy.permeability;
        assert!((p.inflow - p.outflow).abs() <= 1e-12 * p.inflow.abs());
    }

    #[test]
    fn a_square_without_a_path_between_its_bands_is_an_error_not_a_number() {
        let (centroids, pairs) = lattice(5, 1, 1e-4, DVec2::ZERO);
        let network = Network::from_centroids(vec![1e-9; 5], centroids, &pairs).unwrap();
        // One row of pores across the middle of the square: no pore in either band.
        let result = darcy_in_square(
            &network,
            &ConduitLaw::pipe(5e-5),
            DVec2::new(2e-4, 0.0),
            4.2e-4,
            0.5e-4,
            4e-4,
            1e-3,
        );
        assert!(result.is_err(), "{result:?}");
    }

    #[test]
    fn the_simulated_loading_to_drainage_ratio_is_the_physical_one() {
        let (centroids, pairs) = lattice(30, 30, 2e-4, DVec2::new(-2.9e-3, -2.9e-3));
        let network = Network::from_centroids(vec![2e-8; 900], centroids, &pairs).unwrap();
        for (inertial, kappa) in [(1e-3, 1000.0), (1e-4, 0.0)] {
            let mut config = RunConfig::default_for(ExperimentKind::Undrained);
            config.loading.inertial_number = inertial;
            config.material.stiffness_number = kappa;
            let scaling = Scaling::of(&config);
            let ring_area = std::f64::consts::PI * 4.3e-3f64.powi(2);
            let h = measure(
                &network,
                &ConduitLaw::pipe(8e-5),
                DVec2::ZERO,
                ring_area,
                &scaling,
            )
            .unwrap();
            let pi = h.loading_to_drainage_ratio;
            assert!(pi.is_finite() && pi > 0.0);
            assert!(
                (h.simulated_ratio(&scaling) / pi - 1.0).abs() < 1e-12,
                "{h:?}"
            );
            // Π = ε̇ H² μ n/(κ B_f): the closed form of the parts reported.
            let closed = scaling.physical_strain_rate
                * h.sample_height.powi(2)
                * scaling.physical_viscosity
                * h.porosity
                / (h.intrinsic_permeability * scaling.physical_bulk_modulus);
            assert!((closed / pi - 1.0).abs() < 1e-12);
            assert!((h.porosity / (900.0 * 2e-8 / ring_area) - 1.0).abs() < 1e-12);
        }
    }
}
