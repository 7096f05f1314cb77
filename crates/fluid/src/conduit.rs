//! Conduit laws: the hydraulic conductance k of one conduit from its size, its length and
//! the fluid viscosity.
//!
//! Owns the closed forms only. Invariant: every conductance this module returns is finite
//! and strictly positive; a size, length or viscosity that would break that is rejected
//! with a [`FluidError`] naming it.

use serde::{Deserialize, Serialize};

use crate::error::{FluidError, Result, require_positive};
use crate::system::clear_fitted;

/// Conductance of a Hagen–Poiseuille pipe (thesis eq 3.39):
/// k = π d⁴ / (128 μ L), in m³/(Pa·s).
///
/// `diameter` d in m, `viscosity` μ in Pa·s, `length` L in m. No validation: use
/// [`ConduitLaw::conductances`] for checked input.
#[inline]
pub fn pipe_conductance(diameter: f64, viscosity: f64, length: f64) -> f64 {
    let d2 = diameter * diameter;
    std::f64::consts::PI * d2 * d2 / (128.0 * viscosity * length)
}

/// Conductance of a plane slit (the cubic law): k = w h³ / (12 μ L), in m³/(Pa·s).
///
/// `width` w in m (the slit's extent across the flow, usually the out-of-plane thickness),
/// `aperture` h in m, `viscosity` μ in Pa·s, `length` L in m. No validation.
#[inline]
pub fn slit_conductance(width: f64, aperture: f64, viscosity: f64, length: f64) -> f64 {
    width * aperture * aperture * aperture / (12.0 * viscosity * length)
}

/// A conduit size: one value for every conduit, or one per conduit (in the network's
/// conduit order).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub enum ConduitSize {
    /// The same size for every conduit, m.
    Uniform(f64),
    /// One size per conduit, m.
    PerConduit(Vec<f64>),
}

impl ConduitSize {
    /// Size of conduit `conduit`.
    #[inline]
    fn get(&self, conduit: usize) -> f64 {
        match self {
            ConduitSize::Uniform(size) => *size,
            ConduitSize::PerConduit(sizes) => sizes[conduit],
        }
    }

    fn validate(&self, name: &'static str, n_conduits: usize) -> Result<()> {
        match self {
            ConduitSize::Uniform(size) => {
                require_positive(name, *size)?;
            }
            ConduitSize::PerConduit(sizes) => {
                crate::error::require_len(name, n_conduits, sizes.len())?;
                if let Some((conduit, &value)) = sizes
                    .iter()
                    .enumerate()
                    .find(|(_, s)| !(s.is_finite() && **s > 0.0))
                {
                    return Err(FluidError::InvalidConduitSize {
                        conduit,
                        name,
                        value,
                    });
                }
            }
        }
        Ok(())
    }
}

/// Which law turns a conduit's size and length into a conductance (SPEC §4).
///
/// The flow through conduit (i, j) is q = k (u_i − u_j) from pore i to pore j.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub enum ConduitLaw {
    /// Hagen–Poiseuille pipe of diameter d (the thesis' law, the default):
    /// k = π d⁴ / (128 μ L).
    Pipe {
        /// Pipe diameter d, m.
        diameter: ConduitSize,
    },
    /// Plane slit (cubic law) of aperture h and width w: k = w h³ / (12 μ L).
    Slit {
        /// Slit aperture h, m.
        aperture: ConduitSize,
        /// Slit width w across the flow, m (usually the out-of-plane thickness t).
        width: f64,
    },
}

impl ConduitLaw {
    /// Hagen–Poiseuille pipes of one diameter `diameter` (m).
    pub fn pipe(diameter: f64) -> Self {
        ConduitLaw::Pipe {
            diameter: ConduitSize::Uniform(diameter),
        }
    }

    /// Slits of one aperture `aperture` and width `width` (m).
    pub fn slit(aperture: f64, width: f64) -> Self {
        ConduitLaw::Slit {
            aperture: ConduitSize::Uniform(aperture),
            width,
        }
    }

    /// Checks the law's sizes for a network of `n_conduits` conduits: every size finite and
    /// positive, a per-conduit list of the right length.
    pub fn validate(&self, n_conduits: usize) -> Result<()> {
        match self {
            ConduitLaw::Pipe { diameter } => diameter.validate("diameter", n_conduits),
            ConduitLaw::Slit { aperture, width } => {
                aperture.validate("aperture", n_conduits)?;
                require_positive("slit width", *width)?;
                Ok(())
            }
        }
    }

    /// Conductance k of conduit `conduit` of length `length` (m) for viscosity
    /// `viscosity` (Pa·s); unchecked (the public, checked route is
    /// [`ConduitLaw::conductances`]).
    #[inline]
    pub(crate) fn conductance(&self, conduit: usize, length: f64, viscosity: f64) -> f64 {
        match self {
            ConduitLaw::Pipe { diameter } => {
                pipe_conductance(diameter.get(conduit), viscosity, length)
            }
            ConduitLaw::Slit { aperture, width } => {
                slit_conductance(*width, aperture.get(conduit), viscosity, length)
            }
        }
    }

    /// Conductances of all conduits, given their lengths (m) in conduit order, writing into
    /// `out` (resized). Validates the law, the viscosity and every length, so the result is
    /// finite and > 0 everywhere.
    pub fn conductances_into(
        &self,
        lengths: impl ExactSizeIterator<Item = f64>,
        viscosity: f64,
        out: &mut Vec<f64>,
    ) -> Result<()> {
        let count = lengths.len();
        require_positive("viscosity", viscosity)?;
        self.validate(count)?;
        clear_fitted(out, count);
        self.conductances_each(lengths, viscosity, |k| out.push(k))
    }

    /// Checks what [`ConduitLaw::conductances_into`] checks for `count` conduits of the
    /// given lengths, without storing the conductances.
    pub(crate) fn check_conductances(
        &self,
        lengths: impl Iterator<Item = f64>,
        count: usize,
        viscosity: f64,
    ) -> Result<()> {
        require_positive("viscosity", viscosity)?;
        self.validate(count)?;
        self.conductances_each(lengths, viscosity, |_| {})
    }

    /// The conductances of the given lengths, each checked, handed to `sink` in conduit
    /// order (up to the first error). The law and the viscosity are checked by the caller.
    fn conductances_each(
        &self,
        lengths: impl Iterator<Item = f64>,
        viscosity: f64,
        mut sink: impl FnMut(f64),
    ) -> Result<()> {
        for (conduit, length) in lengths.enumerate() {
            if !(length.is_finite() && length > 0.0) {
                return Err(FluidError::InvalidConduitLength {
                    conduit,
                    value: length,
                });
            }
            let k = self.conductance(conduit, length, viscosity);
            if !(k.is_finite() && k > 0.0) {
                // Only reachable by overflow/underflow of extreme but individually valid
                // inputs (e.g. d = 1e80); report the length, the one per-conduit input.
                return Err(FluidError::InvalidConduitLength {
                    conduit,
                    value: length,
                });
            }
            sink(k);
        }
        Ok(())
    }

    /// Conductances of all conduits, given their lengths (m); see
    /// [`ConduitLaw::conductances_into`].
    pub fn conductances(
        &self,
        lengths: impl ExactSizeIterator<Item = f64>,
        viscosity: f64,
    ) -> Result<Vec<f64>> {
        let mut out = Vec::new();
        self.conductances_into(lengths, viscosity, &mut out)?;
        Ok(out)
    }
}

impl Default for ConduitLaw {
    /// The thesis' choice: Hagen–Poiseuille pipes of d = 80 µm.
    fn default() -> Self {
        ConduitLaw::pipe(80e-6)
    }
}
