//! The one-pass analysis of a contact list: [`Analyzer`], its [`AnalysisConfig`] and the
//! [`Descriptors`] it returns.
//!
//! Invariants: the input is validated in the same pass that accumulates the sums, so a
//! returned [`Descriptors`] always comes from an input that satisfies every documented
//! invariant; the pass allocates nothing per contact (scratch buffers live in the
//! [`Analyzer`] and are reused across calls).

use serde::{Deserialize, Serialize};

use crate::MicroError;
use crate::contact::{Assembly, ContactRecord};
use crate::fourier::{AnisotropyFit, HalfHistogram, Moments, RoseHistogram};
use crate::sff::StressForceFabric;
use crate::stress::ContactStress;

/// Settings of the analysis.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct AnalysisConfig {
    /// Number of histogram bins over [0, 2π) for the binned fits and the rose diagrams;
    /// even and at least 10. Default 36 (10° bins, as in the thesis).
    pub bins: usize,
}

impl Default for AnalysisConfig {
    fn default() -> Self {
        Self { bins: 36 }
    }
}

/// Contact counts and the coordination numbers built from them.
///
/// A contact is a particle–particle contact when both ends are particles of the assembly;
/// contacts with boundary bodies count towards a particle's own contact number (deciding
/// floaters and rattlers) but not towards M.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Coordination {
    /// N: particles of the assembly.
    pub particle_count: usize,
    /// M: particle–particle contacts.
    pub particle_contacts: usize,
    /// Contacts between a particle and a boundary body.
    pub boundary_contacts: usize,
    /// γ = 2M/N.
    pub coordination_number: f64,
    /// n_f: particles with no contact at all.
    pub floaters: usize,
    /// γ with floaters excluded, 2M/(N − n_f).
    pub coordination_without_floaters: f64,
    /// Particles with at most one contact (floaters included): they carry no load in
    /// equilibrium.
    pub rattlers: usize,
    /// 2(M − M_r)/(N − n_r): γ after one removal of the rattlers and the M_r particle–particle
    /// contacts they take part in (not iterated); `None` when every particle is a rattler.
    pub coordination_without_rattlers: Option<f64>,
    /// m_v = M/A, particle–particle contacts per unit area (1/m²).
    pub contact_density: f64,
}

/// Everything the crate computes from one contact list.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Descriptors {
    /// γ, floaters, rattlers, m_v.
    pub coordination: Coordination,
    /// Contact stress (eq 3.50) over every record, boundary contacts included, so that at
    /// equilibrium it equals the stress from the boundary forces.
    pub stress: ContactStress,
    /// ℓ̄: mean branch length |**d**| of the particle–particle contacts (m).
    pub mean_branch_length: f64,
    /// S(θ), f_n(θ), f_t(θ) coefficients from per-contact moments.
    pub moment_fit: AnisotropyFit,
    /// The same coefficients by least squares on the binned histogram.
    pub binned_fit: AnisotropyFit,
    /// The binned histograms themselves, for rose diagrams.
    pub histogram: RoseHistogram,
    /// Stress–force–fabric predictions from the moment fit.
    pub stress_force_fabric: StressForceFabric,
    /// Stress–force–fabric predictions from the binned fit.
    pub stress_force_fabric_binned: StressForceFabric,
}

/// Reusable analysis state: holds the configuration and scratch buffers (per-particle
/// tallies, histogram accumulators) so repeated calls allocate only their results.
#[derive(Debug, Clone)]
pub struct Analyzer {
    config: AnalysisConfig,
    particles: Vec<ParticleTally>,
    histogram: HalfHistogram,
}

/// Per-particle scratch: the contact count and the XOR of (partner index + 1) over the
/// particle–particle contacts (boundary contacts add nothing). For a particle with exactly
/// one contact the XOR *is* its partner (or 0 for a boundary body), which gives the
/// rattler-free coordination without a second pass over the contacts.
#[derive(Debug, Clone, Copy, Default)]
struct ParticleTally {
    contacts: u32,
    partners: u32,
}

impl Default for Analyzer {
    /// An analyzer with the default configuration (36 bins).
    fn default() -> Self {
        Self {
            config: AnalysisConfig::default(),
            particles: Vec::new(),
            histogram: HalfHistogram::default(),
        }
    }
}

impl Analyzer {
    /// An analyzer with `config`; fails if `config.bins` is odd or below 10.
    pub fn new(config: AnalysisConfig) -> Result<Self, MicroError> {
        if config.bins < 10 || !config.bins.is_multiple_of(2) {
            return Err(MicroError::InvalidBinCount { bins: config.bins });
        }
        Ok(Self {
            config,
            particles: Vec::new(),
            histogram: HalfHistogram::default(),
        })
    }

    /// The configuration in use.
    pub fn config(&self) -> &AnalysisConfig {
        &self.config
    }

    /// All descriptors of `contacts` in `assembly`.
    ///
    /// Errors: [`MicroError::InvalidArea`], [`MicroError::InvalidThickness`],
    /// [`MicroError::TooManyParticles`], any per-contact validation error (the first
    /// offending contact is named), [`MicroError::NoParticleContacts`] when no record joins
    /// two particles, and [`MicroError::Overflow`] when finite but enormous values overflow a
    /// sum.
    pub fn analyze(
        &mut self,
        contacts: &[ContactRecord],
        assembly: &Assembly,
    ) -> Result<Descriptors, MicroError> {
        self.analyze_stream(contacts.iter().copied(), assembly)
    }

    /// [`Analyzer::analyze`] on contacts that arrive one by one, in one pass, so a caller
    /// that derives them from its own contact list (a DEM step) need not gather them into
    /// a slice first. The results and errors are those of [`Analyzer::analyze`] on the same
    /// contacts in the same order, bit for bit.
    pub fn analyze_stream(
        &mut self,
        contacts: impl IntoIterator<Item = ContactRecord>,
        assembly: &Assembly,
    ) -> Result<Descriptors, MicroError> {
        assembly.validate()?;
        let n = assembly.particle_count;
        self.particles.clear();
        self.particles.resize(n, ParticleTally::default());
        self.histogram.reset(self.config.bins / 2);

        let mut moments = Moments::default();
        let (mut sxx, mut sxy, mut syx, mut syy) = (0.0, 0.0, 0.0, 0.0);
        let mut branch_length_sum = 0.0;
        let mut boundary_contacts = 0usize;
        let mut all_contacts = 0usize;
        for (index, contact) in contacts.into_iter().enumerate() {
            all_contacts += 1;
            contact.validate(index, n)?;
            let force = contact.force();
            let d = contact.branch;
            sxx += force.x * d.x;
            sxy += force.x * d.y;
            syx += force.y * d.x;
            syy += force.y * d.y;
            // Indices are < n ≤ MAX_PARTICLES < u32::MAX, so `as u32 + 1` is exact.
            // Saturating counts: they only decide the zero/one thresholds.
            let a = contact.particle_a;
            let tally_a = &mut self.particles[a];
            tally_a.contacts = tally_a.contacts.saturating_add(1);
            match contact.particle_b {
                Some(b) => {
                    tally_a.partners ^= b as u32 + 1;
                    let tally_b = &mut self.particles[b];
                    tally_b.contacts = tally_b.contacts.saturating_add(1);
                    tally_b.partners ^= a as u32 + 1;
                    let (nx, ny) = (contact.normal.x, contact.normal.y);
                    moments.add(nx, ny, contact.normal_force, contact.tangential_force);
                    self.histogram
                        .add(nx, ny, contact.normal_force, contact.tangential_force);
                    branch_length_sum += d.length();
                }
                None => boundary_contacts += 1,
            }
        }
        let particle_contacts = all_contacts - boundary_contacts;
        if particle_contacts == 0 {
            return Err(MicroError::NoParticleContacts { boundary_contacts });
        }

        // Finite inputs of absurd size can still overflow a sum; refuse rather than report
        // infinities or NaN derived from them.
        let sums = [
            sxx,
            sxy,
            syx,
            syy,
            branch_length_sum,
            moments.fn_sum,
            moments.fn_c2,
            moments.fn_s2,
            moments.ft_c2,
            moments.ft_s2,
        ];
        if !sums.iter().all(|v| v.is_finite()) {
            return Err(MicroError::Overflow {
                quantity: "contact stress or force moment sums",
            });
        }
        let coordination = self.coordination(assembly, particle_contacts, boundary_contacts);
        let volume = assembly.area * assembly.thickness;
        let stress =
            ContactStress::from_components(sxx / volume, sxy / volume, syx / volume, syy / volume);
        let m = particle_contacts as f64;
        let mean_branch_length = branch_length_sum / m;
        let moment_fit = moments.fit();
        let binned_fit = self.histogram.fit(m);
        let stress_scale = coordination.contact_density * mean_branch_length / assembly.thickness;
        Ok(Descriptors {
            coordination,
            stress,
            mean_branch_length,
            moment_fit,
            binned_fit,
            histogram: self.histogram.rose(m),
            stress_force_fabric: StressForceFabric::predict(
                &moment_fit,
                stress.sin_phi,
                stress_scale,
            ),
            stress_force_fabric_binned: StressForceFabric::predict(
                &binned_fit,
                stress.sin_phi,
                stress_scale,
            ),
        })
    }

    fn coordination(
        &self,
        assembly: &Assembly,
        particle_contacts: usize,
        boundary_contacts: usize,
    ) -> Coordination {
        let tallies = &self.particles;
        let floaters = tallies.iter().filter(|t| t.contacts == 0).count();
        let rattlers = tallies.iter().filter(|t| t.contacts <= 1).count();
        // Particle–particle contacts of one-contact particles: each such particle names its
        // partner; a pair of one-contact particles touching only each other is named twice.
        let (mut named, mut named_twice) = (0usize, 0usize);
        for tally in tallies
            .iter()
            .filter(|t| t.contacts == 1 && t.partners != 0)
        {
            named += 1;
            if tallies[(tally.partners - 1) as usize].contacts == 1 {
                named_twice += 1;
            }
        }
        let rattler_contacts = named - named_twice / 2;
        let n = assembly.particle_count;
        let m = particle_contacts as f64;
        // M ≥ 1 implies at least two particles with a contact, so N − n_f ≥ 2.
        Coordination {
            particle_count: n,
            particle_contacts,
            boundary_contacts,
            coordination_number: 2.0 * m / n as f64,
            floaters,
            coordination_without_floaters: 2.0 * m / (n - floaters) as f64,
            rattlers,
            coordination_without_rattlers: (n > rattlers).then(|| {
                2.0 * (particle_contacts - rattler_contacts) as f64 / (n - rattlers) as f64
            }),
            contact_density: m / assembly.area,
        }
    }
}

/// All descriptors with the default configuration (36 bins).
///
/// For repeated calls (every output step of a run), keep an [`Analyzer`] instead: it reuses
/// its scratch buffers.
pub fn analyze(contacts: &[ContactRecord], assembly: &Assembly) -> Result<Descriptors, MicroError> {
    Analyzer::default().analyze(contacts, assembly)
}
