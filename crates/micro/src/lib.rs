//! # poredem-micro
//!
//! Micromechanical descriptors of 2D granular packings (thesis 2.4, ch. 6; SPEC §6), computed
//! from a plain list of contacts so that any DEM — poredem's own or another code — can use
//! them at every output step.
//!
//! This crate owns:
//!
//! * **coordination**: γ = 2M/N, γ without floaters 2M/(N − n_f), the floaters n_f (no contact),
//!   rattlers (≤ 1 contact), γ without rattlers, and the contact density m_v = M/A
//!   ([`Coordination`]);
//! * **contact stress** (eq 3.50), its principal values and direction, p', q, sin φ, and the
//!   antisymmetric part as a diagnostic ([`ContactStress`]);
//! * **Fourier fabric and force fits**: S(θ) with a_n, θ_a, b_n, θ_b; f_n(θ) with f_0, a_f, θ_n;
//!   f_t(θ) with a_t, θ_t — each from per-contact moments and by least squares on binned
//!   averages, with the binned histograms returned for rose diagrams ([`AnisotropyFit`],
//!   [`RoseHistogram`]);
//! * **stress–force–fabric**: eqs 2.25 and 2.26 and a general non-coaxial prediction beside the
//!   measured sin φ ([`StressForceFabric`]);
//! * **state lines**: ultimate states of runs, e = e_Γ − λ ln p' and γ against ln p', and the
//!   comparison of the critical and steady state lines ([`state_lines`]).
//!
//! It knows nothing of how the contacts were computed: it reads [`ContactRecord`]s and an
//! [`Assembly`] (particle count, area, thickness) and returns plain data (every result type
//! is `serde`-serialisable for JSON/CSV output).
//!
//! ## Example
//!
//! ```
//! use glam::DVec2;
//! use poredem_micro::{Analyzer, AnalysisConfig, Assembly, ContactRecord};
//!
//! // Three equal discs (radius 1 mm) in a row along y, squeezed vertically by 10 N contacts,
//! // plus one disc that touches nothing.
//! let up = DVec2::Y;
//! let contacts = [
//!     ContactRecord::between(0, 1, up, 2e-3 * up, 10.0, 0.0),
//!     ContactRecord::between(1, 2, up, 2e-3 * up, 10.0, 0.0),
//! ];
//! let assembly = Assembly::new(4, 1e-5); // 4 particles in 10 mm², unit thickness
//! let mut analyzer = Analyzer::new(AnalysisConfig::default())?;
//! let d = analyzer.analyze(&contacts, &assembly)?;
//!
//! assert_eq!(d.coordination.floaters, 1);
//! assert_eq!(d.coordination.coordination_number, 1.0); // 2·2/4
//! // σ_yy = (1/A) Σ f_y d_y = 2 · 10 N · 2 mm / 10 mm² = 4 kPa, compression-positive.
//! assert!((d.stress.tensor.yy - 4000.0).abs() < 1e-9);
//! assert!((d.stress.major_direction - std::f64::consts::FRAC_PI_2).abs() < 1e-12);
//! // Every contact is vertical: a_n = 2|⟨e^{2iθ}⟩| = 2 and θ_a = π/2.
//! assert!((d.moment_fit.fabric.a_n - 2.0).abs() < 1e-12);
//! assert!((d.moment_fit.fabric.theta_a - std::f64::consts::FRAC_PI_2).abs() < 1e-12);
//! // Two contacts share one orientation, which cannot separate f_0 from a_f: no force fit.
//! assert!(d.moment_fit.forces.is_none());
//! # Ok::<(), poredem_micro::MicroError>(())
//! ```
//!
//! ## Units and sign conventions
//!
//! SI throughout (m, N, Pa); angles in radians, anticlockwise from +x (horizontal), so a
//! vertical direction is π/2. Directions of second-order quantities (θ_a, θ_n, θ_t, the
//! principal stress direction) lie in [0, π) because a contact normal and its opposite are the
//! same orientation; θ_b lies in [0, π/2) because cos 4(θ − θ_b) has period π/2.
//!
//! A contact's normal **n** points from particle A to body B, **t** = (−n_y, n_x), and the
//! force **f** = f_n **n** + f_t **t** is the force *on B from A*: **f_n > 0 in compression**.
//! The branch vector **d** goes from A's centre to B's centre. The contact stress is
//!
//! σ_ij = (1/(A t)) Σ_c f_i^c d_j^c,
//!
//! which is **compression-positive**: the Love–Weber average over particles,
//! (1/(A t)) Σ_p Σ_c l^{c,p} ⊗ f^{c→p}, is tension-positive and counts every contact twice,
//! once from A (vector **l**_A, force −**f**) and once from B (vector **l**_B, force +**f**);
//! together (**l**_B − **l**_A) ⊗ **f** = −**d** ⊗ **f**, and the compression-positive stress
//! is its negative. So eq 3.50's "sum over contacts of f l" must count both ends of each
//! contact (equivalently, each physical contact once with its branch vector): this crate
//! takes the branch vector, because it is one field per contact, exact for any particle shape,
//! and directly available in a DEM. For a contact with a boundary body outside the assembly,
//! `branch` is **l**_A alone, so the contact stress of an equilibrated assembly equals the
//! stress computed from the boundary forces.
//!
//! SPEC §1 reports σ1 = vertical, σ2 = lateral: the tensor's `yy` and `xx`. p' = (σ_1 + σ_2)/2
//! and q = (σ_1 − σ_2)/2 ≥ 0 are taken from the principal values.
//!
//! Counting conventions (SPEC §1 wins over the thesis' eq 2.4): M is the number of physical
//! particle–particle contacts, γ = 2M/N, m_v = M/A. Contacts with boundary bodies enter the
//! stress and each particle's own contact number (floaters, rattlers) but not M, the fabric or
//! the force distributions.
//!
//! ## Fourier estimates
//!
//! S(θ) = (1/2π)[1 + a_n cos 2(θ − θ_a) + b_n cos 4(θ − θ_b)], f_n(θ) = f_0[1 + a_f cos 2(θ − θ_n)]
//! and f_t(θ) = −f_0 a_t sin 2(θ − θ_t) (eqs 2.8, 2.10, 2.11), with ⟨·⟩ the mean over the M
//! particle–particle contacts:
//!
//! * **Moments** ([`Descriptors::moment_fit`]). Since ∫ S(θ) cos 2θ dθ = ½ a_n cos 2θ_a,
//!   a_n cos 2θ_a = 2⟨cos 2θ⟩, a_n sin 2θ_a = 2⟨sin 2θ⟩, b_n cos 4θ_b = 2⟨cos 4θ⟩,
//!   b_n sin 4θ_b = 2⟨sin 4θ⟩. The force laws, linear in (f_0, f_0 a_f cos 2θ_n,
//!   f_0 a_f sin 2θ_n) and in (f_0 a_t sin 2θ_t, −f_0 a_t cos 2θ_t), are fitted by least
//!   squares over the contacts; the normal equations hold only the moments ⟨cos kθ⟩,
//!   ⟨sin kθ⟩ (k = 2, 4) and ⟨f cos 2θ⟩, ⟨f sin 2θ⟩, so one pass of sums suffices. For an
//!   isotropic fabric they reduce to f_0 = ⟨f_n⟩, f_0 a_f cos 2θ_n = 2⟨f_n cos 2θ⟩. f_0 is the
//!   average over *directions* (Rothenburg and Bathurst 1989), so ⟨f_n⟩ =
//!   f_0[1 + ½ a_n a_f cos 2(θ_a − θ_n)], which is what makes eq 2.23 carry its a_n a_f term.
//! * **Binned** ([`Descriptors::binned_fit`]). Least squares (faer) on the histogram of
//!   `bins` sectors of [0, 2π), each contact counted at θ and θ + π, with every basis function
//!   averaged over its bin so that an exact histogram is fitted exactly.
//!
//! `docs/micro.md` (in the repository) writes out the normal equations and the derivation.
//!
//! ## Invariants
//!
//! * Bad input — no particle–particle contact, non-positive area or thickness, NaN or infinite
//!   values, a non-unit normal, a branch vector against the normal, a particle index out of
//!   range, sums that overflow — gives a typed [`MicroError`] naming the field and value; no
//!   result holds NaN.
//! * Quantities that are undefined for valid input (sin φ when p' ≤ 0, a force fit when
//!   f_0 ≤ 0 or all contacts share at most two directions modulo π) are `None`.
//! * The moment estimates are rotation-equivariant (to rounding): rotating every normal and
//!   branch by θ_0 shifts every direction by θ_0 and leaves every coefficient unchanged.
//!
//! ## Cost
//!
//! One pass over the contacts validates every record and accumulates every sum: the stress
//! products, the trigonometric moments (from the normal's components, without trigonometric
//! calls), the histogram (binned by a pseudo-angle, again without trigonometry) and per-particle
//! tallies from which floaters and rattlers follow. Nothing is allocated per contact; an
//! [`Analyzer`] keeps its scratch buffers between calls. The crate README quotes the measured
//! time for 20,000 contacts (`cargo xtask bench micro`).
//!
//! ## Dependencies
//!
//! glam (the workspace's `DVec2`), serde (plain-data results), thiserror (the error enum),
//! faer (least squares: column-pivoted QR with a rank test, for the binned fits and the state
//! lines).

/// The README's example, compiled and run as a doctest so it cannot go stale.
#[cfg(doctest)]
#[doc = include_str!("../README.md")]
pub struct ReadmeDoctests;

mod analysis;
mod angles;
mod contact;
mod error;
mod fourier;
mod lstsq;
mod sff;
mod state;
mod stress;

pub use analysis::{AnalysisConfig, Analyzer, Coordination, Descriptors, analyze};
pub use angles::direction_difference;
pub use contact::{Assembly, ContactRecord, MAX_PARTICLES};
pub use error::MicroError;
pub use fourier::{AnisotropyFit, FabricFit, ForceFit, RoseHistogram};
pub use sff::StressForceFabric;
pub use state::{
    Exclusion, LineFit, LineGap, MeanSpread, RunSeries, ShearCondition, StateLine,
    StateLineComparison, StateLineConfig, StateLineReport, StatePoint, UltimateState,
    compare_state_lines, fit_state_line, state_lines, ultimate_state,
};
pub use stress::{ContactStress, SymmetricTensor2};
