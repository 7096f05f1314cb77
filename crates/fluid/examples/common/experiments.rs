//! The three checks of thesis 3.8 on a prepared [`Assembly`], as functions returning
//! plain results, so the examples print and plot them and the tests assert on them:
//! - [`permeability_sweep`]: Darcy's K against the conduit diameter (3.8.3);
//! - [`consolidation`]: u(z) from a uniform u0 with the top and bottom pores drained,
//!   against the Terzaghi series (3.8.1);
//! - [`equalization`]: random initial pressures, no drainage, towards the exact
//!   volume-weighted mean (3.8.2).
//!
//! Conventions: z is the height above the mean centroid level of the bottom-wall pores;
//! the drainage length H_d is half the distance between that level and the top pores'
//! (u = 0 holds at the drained centroids). The Darcy test uses the same two pore sets as
//! inlet and outlet and the same distance as its height, and c_v = κ B_f/(μ n) with the
//! measured κ and the storage porosity n of the layer between the drained levels (SPEC §5),
//! so T_v = c_v t/H_d² is defined
//! by measured quantities only.

use poredem_fluid::terzaghi::{
    consolidation_coefficient, degree_of_consolidation, terzaghi_excess_pressure,
};
use poredem_fluid::{ConduitLaw, DarcyTest, Fluid, FluidParams, SolverOptions};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

use super::assembly::Assembly;

/// Boxed error of the examples.
pub type Error = Box<dyn std::error::Error>;

/// Pressure drop of the Darcy tests (Pa); K does not depend on it.
pub const DARCY_PRESSURE_DROP: f64 = 1e3;

/// The thesis' conduit diameters (m): tests I–V of chapter 5.
pub const THESIS_DIAMETERS: [f64; 5] = [320e-6, 160e-6, 80e-6, 32e-6, 16e-6];

/// The Darcy test between the top and bottom pores of `assembly`.
pub fn darcy_test(assembly: &Assembly, params: &FluidParams) -> DarcyTest {
    let (bottom, top) = assembly.drained_levels();
    DarcyTest::new(
        assembly.top.clone(),
        assembly.bottom.clone(),
        DARCY_PRESSURE_DROP,
        assembly.width(),
        top - bottom,
        params.thickness,
        params.viscosity,
    )
}

/// One point of the permeability sweep.
#[derive(Clone, Copy, Debug)]
pub struct PermeabilityPoint {
    /// Conduit diameter d (m).
    pub diameter: f64,
    /// Flow in through the top pores (m³/s).
    pub inflow: f64,
    /// Flow out through the bottom pores (m³/s).
    pub outflow: f64,
    /// Hydraulic conductivity K (m/s).
    pub hydraulic_conductivity: f64,
    /// Intrinsic permeability κ (m²).
    pub intrinsic_permeability: f64,
}

/// Darcy's K for each diameter (Hagen–Poiseuille pipes of one diameter), one steady
/// solver reused for all of them.
///
/// # Errors
/// Fluid errors (a pore cluster reaching neither the top nor the bottom, bad sizes).
pub fn permeability_sweep(
    assembly: &Assembly,
    params: &FluidParams,
    diameters: &[f64],
) -> Result<Vec<PermeabilityPoint>, Error> {
    let test = darcy_test(assembly, params);
    let network = &assembly.network;
    let mut solver = test.solver(network.n_pores(), network.conduits().to_vec())?;
    let mut points = Vec::with_capacity(diameters.len());
    for &diameter in diameters {
        let k = ConduitLaw::pipe(diameter).conductances(
            network.conduits().iter().map(|c| c.length),
            params.viscosity,
        )?;
        let result = test.run_with(&mut solver, &k)?;
        points.push(PermeabilityPoint {
            diameter,
            inflow: result.inflow,
            outflow: result.outflow,
            hydraulic_conductivity: result.hydraulic_conductivity,
            intrinsic_permeability: result.intrinsic_permeability,
        });
    }
    Ok(points)
}

/// d ln K / d ln d between consecutive points of a sweep.
pub fn log_slopes(points: &[PermeabilityPoint]) -> Vec<f64> {
    points
        .windows(2)
        .map(|w| {
            (w[1].hydraulic_conductivity / w[0].hydraulic_conductivity).ln()
                / (w[1].diameter / w[0].diameter).ln()
        })
        .collect()
}

/// Connected cluster of every pore (pores joined by conduits), labelled by its smallest
/// pore index.
pub fn cluster_labels(network: &poredem_fluid::Network) -> Vec<usize> {
    poredem_fluid::cluster_labels(
        network.n_pores(),
        network.conduits().iter().map(|c| c.pores),
    )
}

/// The quantities that turn time into the time factor T_v.
#[derive(Clone, Copy, Debug)]
pub struct TimeScale {
    /// Intrinsic permeability κ from the Darcy test at the parameters' conduit law (m²).
    pub permeability: f64,
    /// Hydraulic conductivity K of the same test (m/s).
    pub hydraulic_conductivity: f64,
    /// Porosity n of the layer between the drained levels: area of the undrained pores
    /// whose centroids lie in it over its area W·2H_d (the storage of the continuum
    /// problem).
    pub porosity: f64,
    /// c_v = κ B_f/(μ n) (m²/s).
    pub consolidation_coefficient: f64,
    /// Height of the bottom drained level (m).
    pub base: f64,
    /// Drainage length H_d (m).
    pub drainage_length: f64,
}

impl TimeScale {
    /// Measured on `assembly` with `params`.
    ///
    /// # Errors
    /// As [`DarcyTest::run_on_network`] and [`consolidation_coefficient`].
    pub fn measure(assembly: &Assembly, params: &FluidParams) -> Result<Self, Error> {
        let darcy =
            darcy_test(assembly, params).run_on_network(&assembly.network, &params.conduit_law)?;
        let porosity = assembly.layer_porosity();
        let (bottom, top) = assembly.drained_levels();
        Ok(Self {
            permeability: darcy.intrinsic_permeability,
            hydraulic_conductivity: darcy.hydraulic_conductivity,
            porosity,
            consolidation_coefficient: consolidation_coefficient(
                darcy.intrinsic_permeability,
                params.bulk_modulus,
                params.viscosity,
                porosity,
            )?,
            base: bottom,
            drainage_length: 0.5 * (top - bottom),
        })
    }

    /// Time (s) of time factor `time_factor`.
    pub fn time_of(&self, time_factor: f64) -> f64 {
        time_factor * self.drainage_length * self.drainage_length / self.consolidation_coefficient
    }
}

/// One height bin of a consolidation profile.
#[derive(Clone, Copy, Debug)]
pub struct Bin {
    /// Bin centre z (m).
    pub z: f64,
    /// Undrained pores in the bin.
    pub count: usize,
    /// Mean simulated u of those pores (Pa).
    pub simulated: f64,
    /// Mean Terzaghi u at those pores' heights (Pa).
    pub terzaghi: f64,
}

/// The state at one time factor.
#[derive(Clone, Debug)]
pub struct Profile {
    /// Time factor T_v.
    pub time_factor: f64,
    /// Height bins from bottom to top.
    pub bins: Vec<Bin>,
    /// Largest |simulated − Terzaghi| over the bins, over u0.
    pub max_bin_error: f64,
    /// Root-mean-square over the undrained pores of |u − Terzaghi at its z|, over u0.
    pub rms_pore_error: f64,
    /// Average degree of consolidation 1 − Σ V u/(u0 Σ V) over the undrained pores.
    pub degree_simulated: f64,
    /// Terzaghi's U(T_v).
    pub degree_terzaghi: f64,
    /// (z, u) of every undrained pore between the drained levels.
    pub pores: Vec<(f64, f64)>,
}

/// Result of [`consolidation`].
#[derive(Clone, Debug)]
pub struct Consolidation {
    /// The time scale used.
    pub scale: TimeScale,
    /// Initial excess pressure u0 (Pa).
    pub initial: f64,
    /// Drained pores (top and bottom).
    pub drained: usize,
    /// Undrained pores outside [0, 2H_d] (below the bottom level or above the top one),
    /// left out of the comparison.
    pub outside: usize,
    /// Undrained pores in clusters with no drained pore: sealed, they keep u0 and are
    /// left out of the comparison.
    pub sealed: usize,
    /// Implicit steps taken.
    pub steps: usize,
    /// |Σw + outflow − Σw₀| / Σw₀ at the end.
    pub mass_balance_error: f64,
    /// Profiles at the requested time factors.
    pub profiles: Vec<Profile>,
}

/// Consolidation from u0 everywhere with the top and bottom pores drained, by implicit
/// Euler steps of ΔT_v = `step`, sampled at each of `time_factors` (ascending) into
/// `bins` height bins.
///
/// # Errors
/// Fluid errors; time factors not ascending and positive.
pub fn consolidation(
    assembly: &Assembly,
    params: &FluidParams,
    initial: f64,
    time_factors: &[f64],
    step: f64,
    bins: usize,
) -> Result<Consolidation, Error> {
    let scale = TimeScale::measure(assembly, params)?;
    let mut network = assembly.network.clone();
    let drained: Vec<usize> = assembly
        .bottom
        .iter()
        .chain(&assembly.top)
        .copied()
        .collect();
    network.set_drained(&drained)?;
    let labels = cluster_labels(&network);
    let mut drains = vec![false; network.n_pores()];
    for &p in &drained {
        drains[labels[p]] = true;
    }
    let is_sealed: Vec<bool> = labels.iter().map(|&l| !drains[l]).collect();
    let sealed = is_sealed.iter().filter(|&&s| s).count();
    let mut fluid = Fluid::new(network, params.clone(), SolverOptions::default())?;
    fluid.set_uniform_pressure(initial)?;
    let start_fluid = fluid.total_fluid();
    let hd = scale.drainage_length;
    let mut profiles = Vec::new();
    let (mut steps, mut now) = (0, 0.0);
    let mut outside = 0;
    for &target in time_factors {
        if target.is_nan() || target <= now {
            return Err(format!(
                "time factors must be positive and ascending; got {target} after {now}"
            )
            .into());
        }
        while now < target {
            let next = (now + step).min(target);
            let next = if target - next < 1e-9 * step {
                target
            } else {
                next
            };
            fluid.step(scale.time_of(next) - scale.time_of(now))?;
            now = next;
            steps += 1;
        }
        let u = fluid.pressures();
        let net = fluid.network();
        let mut sums = vec![(0usize, 0.0, 0.0); bins];
        let mut pores = Vec::new();
        let (mut square_error, mut volume, mut pressure_volume) = (0.0, 0.0, 0.0);
        outside = 0;
        for (p, &u_p) in u.iter().enumerate() {
            if net.drained()[p] || is_sealed[p] {
                continue;
            }
            let z = net.centroids()[p].y - scale.base;
            if !(0.0..=2.0 * hd).contains(&z) {
                outside += 1;
                continue;
            }
            let theory = terzaghi_excess_pressure(initial, z, hd, target)?;
            let bin = ((z / (2.0 * hd) * bins as f64) as usize).min(bins - 1);
            sums[bin].0 += 1;
            sums[bin].1 += u_p;
            sums[bin].2 += theory;
            square_error += (u_p - theory).powi(2);
            let v = fluid.volumes()[p];
            volume += v;
            pressure_volume += v * u_p;
            pores.push((z, u_p));
        }
        let bins: Vec<Bin> = sums
            .iter()
            .enumerate()
            .filter(|(_, s)| s.0 > 0)
            .map(|(b, &(count, u_sum, t_sum))| Bin {
                z: (b as f64 + 0.5) / bins as f64 * 2.0 * hd,
                count,
                simulated: u_sum / count as f64,
                terzaghi: t_sum / count as f64,
            })
            .collect();
        let max_bin_error = bins
            .iter()
            .map(|b| (b.simulated - b.terzaghi).abs() / initial)
            .fold(0.0, f64::max);
        profiles.push(Profile {
            time_factor: target,
            max_bin_error,
            rms_pore_error: (square_error / pores.len() as f64).sqrt() / initial,
            degree_simulated: 1.0 - pressure_volume / (initial * volume),
            degree_terzaghi: degree_of_consolidation(target)?,
            bins,
            pores,
        });
    }
    let mass_balance_error =
        ((fluid.total_fluid() + fluid.boundary_outflow()) - start_fluid).abs() / start_fluid;
    Ok(Consolidation {
        scale,
        initial,
        drained: drained.len(),
        outside,
        sealed,
        steps,
        mass_balance_error,
        profiles,
    })
}

/// One sample of an equalization history.
#[derive(Clone, Debug)]
pub struct Sample {
    /// Time factor T_v.
    pub time_factor: f64,
    /// Pressures of the tracked pores (Pa).
    pub tracked: Vec<f64>,
    /// Largest |u − ū*| over all pores, ū* the exact final pressure of the pore's own
    /// cluster (Pa).
    pub max_deviation: f64,
    /// Volume-weighted mean pressure Σ V u / Σ V (Pa).
    pub mean_pressure: f64,
}

/// Result of [`equalization`].
#[derive(Clone, Debug)]
pub struct Equalization {
    /// The time scale used for T_v.
    pub scale: TimeScale,
    /// Tracked pores.
    pub tracked: Vec<usize>,
    /// Their initial pressures (Pa).
    pub initial: Vec<f64>,
    /// The exact final pressure of the largest cluster, which holds the tracked pores:
    /// the volume-weighted mean of its initial pressures (Pa).
    pub exact_mean: f64,
    /// Pores in the largest cluster.
    pub main_cluster: usize,
    /// Pores in other clusters (each tends to its own volume-weighted mean).
    pub other_clusters: usize,
    /// History, starting at T_v = 0.
    pub history: Vec<Sample>,
    /// Largest |Σw − Σw₀| / Σw₀ over the run.
    pub max_mass_error: f64,
    /// Largest |ū − ū₀| / ū₀ over the run, ū the volume-weighted mean pressure of all
    /// pores (conserved with Σw).
    pub max_mean_drift: f64,
}

/// Pressures uniform at random in [0, `max_pressure`], no drained pore; implicit steps
/// geometrically spaced in T_v from `first_step` up to `end`. Tracks the six pores of the
/// largest cluster nearest to six points spread over the square (thesis fig 3.15).
///
/// # Errors
/// Fluid errors.
pub fn equalization(
    assembly: &Assembly,
    params: &FluidParams,
    max_pressure: f64,
    seed: u64,
    first_step: f64,
    end: f64,
    steps: usize,
) -> Result<Equalization, Error> {
    let scale = TimeScale::measure(assembly, params)?;
    let network = assembly.network.clone();
    let (w, h) = (assembly.width(), assembly.height());
    let corner = assembly.walls[0];
    let labels = cluster_labels(&network);
    let mut sizes = vec![0usize; network.n_pores()];
    labels.iter().for_each(|&l| sizes[l] += 1);
    let main = (0..sizes.len()).max_by_key(|&l| sizes[l]).unwrap_or(0);
    let tracked: Vec<usize> = [
        (0.2, 0.15),
        (0.75, 0.3),
        (0.35, 0.5),
        (0.8, 0.65),
        (0.15, 0.8),
        (0.55, 0.9),
    ]
    .iter()
    .map(|&(fx, fy)| {
        let point = corner + glam::DVec2::new(fx * w, fy * h);
        (0..network.n_pores())
            .filter(|&p| labels[p] == main)
            .min_by(|&a, &b| {
                let da = network.centroids()[a].distance_squared(point);
                let db = network.centroids()[b].distance_squared(point);
                da.total_cmp(&db)
            })
            .unwrap_or(0)
    })
    .collect();
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let start: Vec<f64> = (0..network.n_pores())
        .map(|_| max_pressure * rng.random::<f64>())
        .collect();
    let mut fluid = Fluid::new(network, params.clone(), SolverOptions::default())?;
    fluid.set_pressures(&start)?;
    let volumes = fluid.volumes().to_vec();
    let total_volume: f64 = volumes.iter().sum();
    let mut cluster_volume = vec![0.0; labels.len()];
    let mut cluster_moment = vec![0.0; cluster_volume.len()];
    for (p, &l) in labels.iter().enumerate() {
        cluster_volume[l] += volumes[p];
        cluster_moment[l] += volumes[p] * start[p];
    }
    let target: Vec<f64> = labels
        .iter()
        .map(|&l| cluster_moment[l] / cluster_volume[l])
        .collect();
    let exact_mean = cluster_moment[main] / cluster_volume[main];
    let whole_mean = start.iter().zip(&volumes).map(|(u, v)| u * v).sum::<f64>() / total_volume;
    let start_fluid = fluid.total_fluid();
    let sample = |fluid: &Fluid, time_factor: f64| {
        let u = fluid.pressures();
        Sample {
            time_factor,
            tracked: tracked.iter().map(|&p| u[p]).collect(),
            max_deviation: u
                .iter()
                .zip(&target)
                .map(|(x, t)| (x - t).abs())
                .fold(0.0, f64::max),
            mean_pressure: u.iter().zip(&volumes).map(|(u, v)| u * v).sum::<f64>() / total_volume,
        }
    };
    let mut history = vec![sample(&fluid, 0.0)];
    let ratio = (end / first_step).powf(1.0 / (steps.max(2) - 1) as f64);
    let (mut now, mut max_mass_error, mut max_mean_drift) = (0.0, 0.0f64, 0.0f64);
    for k in 0..steps {
        let next = if k + 1 == steps {
            end
        } else {
            first_step * ratio.powi(k as i32)
        };
        fluid.step(scale.time_of(next) - scale.time_of(now))?;
        now = next;
        let s = sample(&fluid, now);
        max_mass_error =
            max_mass_error.max((fluid.total_fluid() - start_fluid).abs() / start_fluid);
        max_mean_drift = max_mean_drift.max((s.mean_pressure - whole_mean).abs() / whole_mean);
        history.push(s);
    }
    Ok(Equalization {
        scale,
        initial: tracked.iter().map(|&p| start[p]).collect(),
        tracked,
        exact_mean,
        main_cluster: sizes[main],
        other_clusters: labels.len() - sizes[main],
        history,
        max_mass_error,
        max_mean_drift,
    })
}
