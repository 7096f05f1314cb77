//! Fourier descriptions of the contact normal distribution S(θ) and of the average normal
//! and tangential contact forces f_n(θ), f_t(θ) (thesis eqs 2.8, 2.10, 2.11):
//!
//! * S(θ) = (1/2π)[1 + a_n cos 2(θ − θ_a) + b_n cos 4(θ − θ_b)]
//! * f_n(θ) = f_0 [1 + a_f cos 2(θ − θ_n)]
//! * f_t(θ) = −f_0 a_t sin 2(θ − θ_t)
//!
//! Two estimators fill the same types: one from per-contact moments (exact for the empirical
//! distribution, rotation-equivariant, independent of any binning) and one by least squares on
//! binned averages (the polar histograms the thesis plots).
//!
//! Invariants: a_n, b_n, a_f, a_t ≥ 0; θ_a, θ_n, θ_t ∈ [0, π); θ_b ∈ [0, π/2); a force fit
//! exists only when f_0 > 0 and the contact directions determine it (at least three
//! directions distinct modulo π).

use std::f64::consts::PI;

use serde::{Deserialize, Serialize};

use crate::angles::{half_angle, wrap_half_pi, wrap_pi};
use crate::lstsq::least_squares;

/// Second- and fourth-order anisotropy of the contact normal distribution S(θ) (eq 2.8).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct FabricFit {
    /// a_n: second-order coefficient of contact normal anisotropy.
    pub a_n: f64,
    /// θ_a ∈ [0, π): direction in which contact normals concentrate.
    pub theta_a: f64,
    /// b_n: fourth-order coefficient.
    pub b_n: f64,
    /// θ_b ∈ [0, π/2): fourth-order direction (cos 4(θ − θ_b) is π/2-periodic).
    pub theta_b: f64,
}

impl FabricFit {
    /// S(θ) of the fit (1/rad); integrates to 1 over [0, 2π).
    pub fn density(&self, theta: f64) -> f64 {
        (1.0 + self.a_n * (2.0 * (theta - self.theta_a)).cos()
            + self.b_n * (4.0 * (theta - self.theta_b)).cos())
            / (2.0 * PI)
    }

    /// A = a_n e^{2iθ_a} as (re, im).
    pub(crate) fn second_order(&self) -> (f64, f64) {
        let (s, c) = (2.0 * self.theta_a).sin_cos();
        (self.a_n * c, self.a_n * s)
    }

    /// B = b_n e^{4iθ_b} as (re, im).
    pub(crate) fn fourth_order(&self) -> (f64, f64) {
        let (s, c) = (4.0 * self.theta_b).sin_cos();
        (self.b_n * c, self.b_n * s)
    }

    /// From A = a_n e^{2iθ_a} and B = b_n e^{4iθ_b}.
    fn from_complex(a: (f64, f64), b: (f64, f64)) -> Self {
        Self {
            a_n: a.0.hypot(a.1),
            theta_a: wrap_pi(half_angle(a.1, a.0)),
            b_n: b.0.hypot(b.1),
            theta_b: wrap_half_pi(0.25 * b.1.atan2(b.0)),
        }
    }
}

/// Anisotropy of the average normal and tangential contact forces (eqs 2.10, 2.11).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct ForceFit {
    /// f_0 (N): the average normal force over directions, (1/2π)∫ f_n(θ) dθ. It differs from
    /// the average over contacts, f_0 [1 + ½ a_n a_f cos 2(θ_a − θ_n)], when the fabric is
    /// anisotropic.
    pub f_0: f64,
    /// a_f: second-order coefficient of normal force anisotropy.
    pub a_f: f64,
    /// θ_n ∈ [0, π): direction of the largest average normal force.
    pub theta_n: f64,
    /// a_t: second-order coefficient of tangential force anisotropy.
    pub a_t: f64,
    /// θ_t ∈ [0, π): principal direction of tangential force anisotropy.
    pub theta_t: f64,
}

impl ForceFit {
    /// f_n(θ) of the fit (N).
    pub fn normal_force(&self, theta: f64) -> f64 {
        self.f_0 * (1.0 + self.a_f * (2.0 * (theta - self.theta_n)).cos())
    }

    /// f_t(θ) of the fit (N), along **t** = (−sin θ, cos θ).
    pub fn tangential_force(&self, theta: f64) -> f64 {
        -self.f_0 * self.a_t * (2.0 * (theta - self.theta_t)).sin()
    }

    /// C = f_0 a_f e^{2iθ_n} as (re, im).
    pub(crate) fn normal_second_order(&self) -> (f64, f64) {
        let (s, c) = (2.0 * self.theta_n).sin_cos();
        (self.f_0 * self.a_f * c, self.f_0 * self.a_f * s)
    }

    /// T = f_0 a_t e^{2iθ_t} as (re, im).
    pub(crate) fn tangential_second_order(&self) -> (f64, f64) {
        let (s, c) = (2.0 * self.theta_t).sin_cos();
        (self.f_0 * self.a_t * c, self.f_0 * self.a_t * s)
    }

    /// From f_n(θ) = f_0 + x cos 2θ + y sin 2θ and f_t(θ) = u cos 2θ + v sin 2θ;
    /// `None` unless f_0 > 0.
    fn from_linear(f_0: f64, x: f64, y: f64, u: f64, v: f64) -> Option<Self> {
        (f_0 > 0.0 && f_0.is_finite()).then(|| Self {
            f_0,
            a_f: x.hypot(y) / f_0,
            theta_n: wrap_pi(half_angle(y, x)),
            // −f_0 a_t sin(2θ − 2θ_t) = f_0 a_t sin 2θ_t cos 2θ − f_0 a_t cos 2θ_t sin 2θ.
            a_t: u.hypot(v) / f_0,
            theta_t: wrap_pi(half_angle(u, -v)),
        })
    }
}

/// Fabric and force anisotropy from one estimator.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct AnisotropyFit {
    /// S(θ) coefficients.
    pub fabric: FabricFit,
    /// f_n(θ), f_t(θ) coefficients; `None` when f_0 ≤ 0 or the contact directions do not
    /// determine them.
    pub forces: Option<ForceFit>,
}

/// Sums over the particle–particle contacts of the trigonometric moments, with
/// c_k = cos kθ, s_k = sin kθ of the contact normal.
#[derive(Debug, Clone, Copy, Default)]
pub(crate) struct Moments {
    pub count: f64,
    pub c2: f64,
    pub s2: f64,
    pub c4: f64,
    pub s4: f64,
    pub fn_sum: f64,
    pub fn_c2: f64,
    pub fn_s2: f64,
    pub ft_c2: f64,
    pub ft_s2: f64,
}

impl Moments {
    /// Adds one contact with unit normal (nx, ny); no trigonometric call is needed:
    /// cos 2θ = n_x² − n_y², sin 2θ = 2 n_x n_y, and the same doubling again for 4θ.
    #[inline(always)]
    pub fn add(&mut self, nx: f64, ny: f64, normal_force: f64, tangential_force: f64) {
        let c2 = nx * nx - ny * ny;
        let s2 = 2.0 * nx * ny;
        self.count += 1.0;
        self.c2 += c2;
        self.s2 += s2;
        self.c4 += c2 * c2 - s2 * s2;
        self.s4 += 2.0 * c2 * s2;
        self.fn_sum += normal_force;
        self.fn_c2 += normal_force * c2;
        self.fn_s2 += normal_force * s2;
        self.ft_c2 += tangential_force * c2;
        self.ft_s2 += tangential_force * s2;
    }

    /// The moment estimates.
    ///
    /// Fabric: a_n e^{2iθ_a} = 2⟨e^{2iθ}⟩ and b_n e^{4iθ_b} = 2⟨e^{4iθ}⟩ (the Fourier
    /// coefficients of the empirical distribution). Forces: least squares over contacts of
    /// f_n^c against (1, cos 2θ_c, sin 2θ_c) and of f_t^c against (cos 2θ_c, sin 2θ_c), whose
    /// normal equations involve only these moments.
    pub fn fit(&self) -> AnisotropyFit {
        let inv = 1.0 / self.count;
        let (m_c2, m_s2, m_c4, m_s4) = (self.c2 * inv, self.s2 * inv, self.c4 * inv, self.s4 * inv);
        let fabric = FabricFit::from_complex((2.0 * m_c2, 2.0 * m_s2), (2.0 * m_c4, 2.0 * m_s4));
        // Gram matrix of (1, cos 2θ, sin 2θ) under the empirical measure, using
        // cos² 2θ = (1 + cos 4θ)/2, sin² 2θ = (1 − cos 4θ)/2, cos 2θ sin 2θ = sin 4θ / 2.
        let g = [
            [1.0, m_c2, m_s2],
            [m_c2, 0.5 * (1.0 + m_c4), 0.5 * m_s4],
            [m_s2, 0.5 * m_s4, 0.5 * (1.0 - m_c4)],
        ];
        let rhs = [self.fn_sum * inv, self.fn_c2 * inv, self.fn_s2 * inv];
        let forces = solve3(&g, &rhs).and_then(|[f_0, x, y]| {
            let h = [[g[1][1], g[1][2]], [g[2][1], g[2][2]]];
            let [u, v] = solve2(&h, &[self.ft_c2 * inv, self.ft_s2 * inv])?;
            ForceFit::from_linear(f_0, x, y, u, v)
        });
        AnisotropyFit { fabric, forces }
    }
}

/// Below this determinant a Gram matrix (entries of order one) counts as singular.
const GRAM_SINGULAR: f64 = 1e-12;

fn solve3(g: &[[f64; 3]; 3], b: &[f64; 3]) -> Option<[f64; 3]> {
    let cof =
        |r0: usize, r1: usize, c0: usize, c1: usize| g[r0][c0] * g[r1][c1] - g[r0][c1] * g[r1][c0];
    let det = g[0][0] * cof(1, 2, 1, 2) - g[0][1] * cof(1, 2, 0, 2) + g[0][2] * cof(1, 2, 0, 1);
    if det.is_nan() || det <= GRAM_SINGULAR {
        return None;
    }
    // Cramer's rule: a Gram matrix this small and this well scaled needs nothing more.
    let with_column = |col: usize| {
        let mut m = *g;
        for (row, value) in m.iter_mut().zip(b) {
            row[col] = *value;
        }
        m[0][0] * (m[1][1] * m[2][2] - m[1][2] * m[2][1])
            - m[0][1] * (m[1][0] * m[2][2] - m[1][2] * m[2][0])
            + m[0][2] * (m[1][0] * m[2][1] - m[1][1] * m[2][0])
    };
    Some([
        with_column(0) / det,
        with_column(1) / det,
        with_column(2) / det,
    ])
}

fn solve2(h: &[[f64; 2]; 2], b: &[f64; 2]) -> Option<[f64; 2]> {
    let det = h[0][0] * h[1][1] - h[0][1] * h[1][0];
    if det.is_nan() || det <= GRAM_SINGULAR {
        return None;
    }
    Some([
        (b[0] * h[1][1] - h[0][1] * b[1]) / det,
        (h[0][0] * b[1] - h[1][0] * b[0]) / det,
    ])
}

/// Polar histograms over [0, 2π) of the contact normals and of the mean forces per bin,
/// ready for rose diagrams.
///
/// Every contact counts in two bins, at θ and θ + π (its normal seen from either particle),
/// so bin k and bin k + bins/2 hold the same values and Σ_k `density[k]`·`bin_width` = 1.
/// Bin k covers [k·Δθ, (k+1)·Δθ).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct RoseHistogram {
    /// Δθ = 2π/bins (rad).
    pub bin_width: f64,
    /// Bin centres (k + ½)Δθ (rad).
    pub bin_centres: Vec<f64>,
    /// Contact directions in each bin.
    pub counts: Vec<usize>,
    /// S_k = `counts[k]`/(2 M Δθ) (1/rad), the histogram estimate of S(θ).
    pub density: Vec<f64>,
    /// Mean normal force of the bin's contacts (N); `None` for an empty bin.
    pub mean_normal_force: Vec<Option<f64>>,
    /// Mean tangential force of the bin's contacts (N); `None` for an empty bin.
    pub mean_tangential_force: Vec<Option<f64>>,
}

/// Accumulators for the half-circle [0, π), `bins/2` bins.
///
/// The bin of a contact is found without trigonometry: the folded normal's pseudo-angle
/// p = 1 − n_x/(|n_x| + n_y) grows monotonically from 0 to 2 as θ goes from 0 to π, so the
/// bin edges kΔθ map to thresholds p_k computed by the same formula. A table over uniform
/// cells of p, finer than the narrowest bin, gives the bin at a cell's start; one comparison
/// with the next threshold finishes the job. The assignment is the same as comparing θ with
/// the edges, up to the rounding of the edge directions themselves.
#[derive(Debug, Clone, Default)]
pub(crate) struct HalfHistogram {
    pub counts: Vec<usize>,
    pub normal_force: Vec<f64>,
    pub tangential_force: Vec<f64>,
    /// p_k for k = 0..=bins/2 (p_0 = 0, p_{bins/2} = +∞).
    thresholds: Vec<f64>,
    /// Bin holding the start of each uniform cell of p.
    cell_bins: Vec<u32>,
    /// Cells per unit of p.
    cells_per_unit: f64,
}

/// Cells of p per bin; dp/dθ ≥ ½, so with more than 4/π cells per bin no cell holds two
/// thresholds.
const CELLS_PER_BIN: usize = 4;

/// Pseudo-angle of a direction in the closed upper half-plane (not both components zero).
#[inline(always)]
fn pseudo_angle(x: f64, y: f64) -> f64 {
    1.0 - x / (x.abs() + y)
}

impl HalfHistogram {
    pub fn reset(&mut self, half_bins: usize) {
        self.counts.clear();
        self.counts.resize(half_bins, 0);
        self.normal_force.clear();
        self.normal_force.resize(half_bins, 0.0);
        self.tangential_force.clear();
        self.tangential_force.resize(half_bins, 0.0);
        if self.thresholds.len() == half_bins + 1 {
            return;
        }
        let width = PI / half_bins as f64;
        self.thresholds = (0..=half_bins)
            .map(|k| match k {
                0 => 0.0,
                k if k == half_bins => f64::INFINITY,
                k => {
                    let (s, c) = (k as f64 * width).sin_cos();
                    pseudo_angle(c, s)
                }
            })
            .collect();
        let cells = CELLS_PER_BIN * half_bins;
        self.cells_per_unit = cells as f64 / 2.0;
        self.cell_bins = (0..cells)
            .map(|j| {
                let start = j as f64 / self.cells_per_unit;
                // Thresholds 1..half_bins-1 at or below the cell start.
                self.thresholds[1..half_bins].partition_point(|&t| t <= start) as u32
            })
            .collect();
    }

    /// Adds one contact. The normal is folded into the upper half-plane, θ ∈ [0, π); folding
    /// flips both **n** and **t** and the force is seen from the other particle, so f_n and
    /// f_t keep their values.
    ///
    /// Branch-free on purpose: the fold and the threshold test are data-dependent coin flips
    /// that a branch predictor would miss half the time.
    #[inline(always)]
    pub fn add(&mut self, nx: f64, ny: f64, normal_force: f64, tangential_force: f64) {
        // (x, y) = ±(n_x, n_y) with y = |n_y| ≥ 0: x keeps n_x's sign when n_y > 0 and flips it
        // when n_y < 0, which is the sign of n_x·n_y.
        let y = ny.abs();
        let x = nx.copysign(nx * ny);
        let p = pseudo_angle(x, y);
        // θ = π (p = 2, a horizontal normal pointing left) is the same orientation as θ = 0.
        let p = if p >= 2.0 { 0.0 } else { p };
        let cell = ((p * self.cells_per_unit) as usize).min(self.cell_bins.len() - 1);
        let mut bin = self.cell_bins[cell] as usize;
        bin += usize::from(p >= self.thresholds[bin + 1]);
        self.counts[bin] += 1;
        self.normal_force[bin] += normal_force;
        self.tangential_force[bin] += tangential_force;
    }

    /// Full-circle histogram for plotting.
    pub fn rose(&self, contacts: f64) -> RoseHistogram {
        let half = self.counts.len();
        let bins = 2 * half;
        let bin_width = 2.0 * PI / bins as f64;
        let mean =
            |sum: &[f64], k: usize| (self.counts[k] > 0).then(|| sum[k] / self.counts[k] as f64);
        RoseHistogram {
            bin_width,
            bin_centres: (0..bins).map(|k| (k as f64 + 0.5) * bin_width).collect(),
            counts: (0..bins).map(|k| self.counts[k % half]).collect(),
            density: (0..bins)
                .map(|k| self.counts[k % half] as f64 / (2.0 * contacts * bin_width))
                .collect(),
            mean_normal_force: (0..bins)
                .map(|k| mean(&self.normal_force, k % half))
                .collect(),
            mean_tangential_force: (0..bins)
                .map(|k| mean(&self.tangential_force, k % half))
                .collect(),
        }
    }

    /// Least-squares fits on the binned values.
    ///
    /// The design matrix uses each basis function averaged over its bin,
    /// (1/Δθ)∫ cos kθ dθ = cos kθ_c · sin(kΔθ/2)/(kΔθ/2), so a histogram that is exactly the
    /// bin integral of a Fourier series is fitted exactly (bin centres alone would shrink b_n
    /// by 2 % at 36 bins). S is fitted on every bin, the forces (unweighted, as in a plotted
    /// rose) on the non-empty bins.
    pub fn fit(&self, contacts: f64) -> AnisotropyFit {
        let half = self.counts.len();
        let width = PI / half as f64;
        let g2 = bin_average_factor(2.0, width);
        let g4 = bin_average_factor(4.0, width);
        let centre = |k: usize| (k as f64 + 0.5) * width;

        let mut design = Vec::with_capacity(half * 5);
        let mut density = Vec::with_capacity(half);
        for k in 0..half {
            let (s2, c2) = (2.0 * centre(k)).sin_cos();
            let (s4, c4) = (4.0 * centre(k)).sin_cos();
            design.extend_from_slice(&[1.0, g2 * c2, g2 * s2, g4 * c4, g4 * s4]);
            density.push(self.counts[k] as f64 / (2.0 * contacts * width));
        }
        // `bins >= 10` makes the five columns independent, so the fit always exists; the
        // isotropic fallback is never reached for a validated configuration.
        let fabric = match least_squares(&design, 5, &density) {
            Some(c) if c[0] > 0.0 => {
                FabricFit::from_complex((c[1] / c[0], c[2] / c[0]), (c[3] / c[0], c[4] / c[0]))
            }
            _ => FabricFit::from_complex((0.0, 0.0), (0.0, 0.0)),
        };

        let mut normal_design = Vec::with_capacity(half * 3);
        let mut tangential_design = Vec::with_capacity(half * 2);
        let mut normal_mean = Vec::with_capacity(half);
        let mut tangential_mean = Vec::with_capacity(half);
        for k in (0..half).filter(|&k| self.counts[k] > 0) {
            let (s2, c2) = (2.0 * centre(k)).sin_cos();
            normal_design.extend_from_slice(&[1.0, g2 * c2, g2 * s2]);
            tangential_design.extend_from_slice(&[g2 * c2, g2 * s2]);
            let n = self.counts[k] as f64;
            normal_mean.push(self.normal_force[k] / n);
            tangential_mean.push(self.tangential_force[k] / n);
        }
        let forces = least_squares(&normal_design, 3, &normal_mean).and_then(|nf| {
            let tf = least_squares(&tangential_design, 2, &tangential_mean)?;
            ForceFit::from_linear(nf[0], nf[1], nf[2], tf[0], tf[1])
        });
        AnisotropyFit { fabric, forces }
    }
}

/// sin(kΔ/2)/(kΔ/2): the mean of cos kθ over a bin of width Δ relative to its centre value.
fn bin_average_factor(k: f64, width: f64) -> f64 {
    let x = 0.5 * k * width;
    x.sin() / x
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The bin integral of S(θ) over [θ0, θ1], in closed form.
    fn s_integral(fit: &FabricFit, t0: f64, t1: f64) -> f64 {
        let second = |t: f64| fit.a_n * (2.0 * (t - fit.theta_a)).sin() / 2.0;
        let fourth = |t: f64| fit.b_n * (4.0 * (t - fit.theta_b)).sin() / 4.0;
        ((t1 - t0) + second(t1) - second(t0) + fourth(t1) - fourth(t0)) / (2.0 * PI)
    }

    #[test]
    fn binned_fit_is_exact_for_bin_integrals_of_a_fourier_series() {
        let truth = FabricFit {
            a_n: 0.37,
            theta_a: 1.2,
            b_n: 0.11,
            theta_b: 0.4,
        };
        let half = 18;
        let contacts = 1.0e9;
        let width = PI / half as f64;
        let mut hist = HalfHistogram::default();
        hist.reset(half);
        // Integer counts of 2e9 directions: rounding stays below 1e-8 relative.
        for k in 0..half {
            let p = s_integral(&truth, k as f64 * width, (k + 1) as f64 * width);
            hist.counts[k] = (2.0 * contacts * p).round() as usize;
        }
        let fit = hist.fit(contacts).fabric;
        assert!((fit.a_n - truth.a_n).abs() < 1e-7, "{fit:?}");
        assert!((fit.b_n - truth.b_n).abs() < 1e-7, "{fit:?}");
        assert!((fit.theta_a - truth.theta_a).abs() < 1e-7, "{fit:?}");
        assert!((fit.theta_b - truth.theta_b).abs() < 1e-6, "{fit:?}");
    }

    #[test]
    fn moment_force_fit_reproduces_an_exact_linear_force_law() {
        // Forces exactly f_0 + x cos 2θ + y sin 2θ on five directions: least squares is exact.
        let (f_0, x, y, u, v) = (2.0, 0.5, -0.3, 0.2, 0.1);
        let mut m = Moments::default();
        for k in 0..5 {
            let theta = 0.3 + 0.55 * k as f64 + 0.07 * (k * k) as f64;
            let (s, c) = theta.sin_cos();
            let (s2, c2) = (2.0 * theta).sin_cos();
            m.add(c, s, f_0 + x * c2 + y * s2, u * c2 + v * s2);
        }
        let fit = m.fit().forces.expect("determined");
        let expected = ForceFit::from_linear(f_0, x, y, u, v).unwrap();
        for (got, want) in [
            (fit.f_0, expected.f_0),
            (fit.a_f, expected.a_f),
            (fit.theta_n, expected.theta_n),
            (fit.a_t, expected.a_t),
            (fit.theta_t, expected.theta_t),
        ] {
            assert!((got - want).abs() < 1e-12, "{fit:?} vs {expected:?}");
        }
    }

    #[test]
    fn force_fit_is_undefined_when_all_contacts_share_two_directions() {
        let mut m = Moments::default();
        m.add(1.0, 0.0, 1.0, 0.0);
        m.add(0.0, 1.0, 2.0, 0.0);
        m.add(-1.0, 0.0, 1.5, 0.1);
        assert!(m.fit().forces.is_none());
    }

    #[test]
    fn pseudo_angle_binning_matches_binning_by_angle() {
        for half in [5, 18, 36, 180, 1800] {
            let mut hist = HalfHistogram::default();
            hist.reset(half);
            let width = PI / half as f64;
            // Directions all around the circle, including ones a hair either side of edges.
            let mut expected = vec![0usize; half];
            let mut add = |theta: f64, hist: &mut HalfHistogram| {
                let folded = theta.rem_euclid(PI);
                let bin = ((folded / width) as usize).min(half - 1);
                expected[bin] += 1;
                hist.add(theta.cos(), theta.sin(), 0.0, 0.0);
            };
            for k in 0..4 * half {
                let edge = k as f64 * width / 2.0;
                for offset in [1e-9, 0.25 * width, 0.37 * width] {
                    add(edge + offset, &mut hist);
                    add(-edge - offset, &mut hist);
                }
            }
            assert_eq!(hist.counts, expected, "{half} half-bins");
        }
    }

    #[test]
    fn fitted_density_integrates_to_one() {
        let fit = FabricFit {
            a_n: 0.5,
            theta_a: 0.3,
            b_n: 0.2,
            theta_b: 1.0,
        };
        let n = 720;
        let total: f64 = (0..n)
            .map(|k| fit.density((k as f64 + 0.5) * 2.0 * PI / n as f64) * 2.0 * PI / n as f64)
            .sum();
        assert!((total - 1.0).abs() < 1e-12);
    }
}
