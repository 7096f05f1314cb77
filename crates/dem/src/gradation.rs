//! Grain-size distributions by number: the diameters a generated sample draws from.
//!
//! Diameters of ellipses are area-equivalent (`d = 2 sqrt(a b)`). Fractions are by
//! *number* of grains, so "uniform" means diameters uniformly distributed; D50 is the
//! median diameter and Cu = D60/D10 (SPEC §3 default: D50 = 0.44 mm, Cu ≈ 1.4, like
//! thesis fig 3.13, which is U[0.3067, 0.5733] mm).
//!
//! Invariant after [`Gradation::validate`]: every diameter finite and > 0; a table's
//! diameters strictly increase and its fractions rise from 0 to 1 without decreasing.

use serde::{Deserialize, Serialize};

use crate::DemError;

/// A grain-size distribution (by number).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, rename_all = "snake_case")]
pub enum Gradation {
    /// All grains of one diameter (m).
    Single {
        /// Diameter (m).
        diameter: f64,
    },
    /// Diameters uniform on `[min_diameter, max_diameter]` (m).
    Uniform {
        /// Smallest diameter (m).
        min_diameter: f64,
        /// Largest diameter (m).
        max_diameter: f64,
    },
    /// A piecewise-linear cumulative curve: `fraction_finer[k]` of the grains (by number)
    /// are finer than `diameters[k]`. Must start at fraction 0 and end at 1.
    Table {
        /// Diameters (m), strictly increasing.
        diameters: Vec<f64>,
        /// Fraction finer at each diameter, from 0 to 1, non-decreasing.
        fraction_finer: Vec<f64>,
    },
}

impl Default for Gradation {
    fn default() -> Self {
        Self::thesis()
    }
}

impl Gradation {
    /// The default of SPEC §3: uniform diameters with D50 = 0.44 mm and Cu = 1.4, i.e.
    /// `U[0.3067, 0.5733]` mm (D50 = d_min + w/2, D60/D10 = (d_min + 0.6w)/(d_min + 0.1w)).
    pub fn thesis() -> Self {
        // d_min = 1.15 w and d_min + w/2 = 0.44 mm give Cu = 1.4 exactly.
        let width = 0.44e-3 / 1.65;
        Self::Uniform {
            min_diameter: 1.15 * width,
            max_diameter: 2.15 * width,
        }
    }

    /// Check the distribution.
    ///
    /// # Errors
    /// [`DemError::EmptyGradation`] for a table without points;
    /// [`DemError::InvalidGradationPoint`] for a bad table point;
    /// [`DemError::InvalidParameter`] for bad bounds.
    pub fn validate(&self) -> Result<(), DemError> {
        match self {
            Self::Single { diameter } => {
                crate::params::check_positive("gradation.diameter", *diameter)
            }
            Self::Uniform {
                min_diameter,
                max_diameter,
            } => {
                crate::params::check_positive("gradation.min_diameter", *min_diameter)?;
                if !(max_diameter.is_finite() && max_diameter >= min_diameter) {
                    return Err(DemError::InvalidParameter {
                        field: "gradation.max_diameter",
                        value: *max_diameter,
                        allowed: "finite and >= gradation.min_diameter",
                    });
                }
                Ok(())
            }
            Self::Table {
                diameters,
                fraction_finer,
            } => {
                if diameters.is_empty() {
                    return Err(DemError::EmptyGradation {
                        field: "gradation.diameters",
                    });
                }
                if diameters.len() != fraction_finer.len() {
                    return Err(DemError::InvalidCount {
                        field: "gradation.fraction_finer",
                        value: fraction_finer.len(),
                        allowed: "one fraction per diameter",
                    });
                }
                let last = diameters.len() - 1;
                for k in 0..diameters.len() {
                    let (d, f) = (diameters[k], fraction_finer[k]);
                    let ok = d.is_finite()
                        && d > 0.0
                        && f.is_finite()
                        && (0.0..=1.0).contains(&f)
                        && (k > 0 || f == 0.0 || last == 0)
                        && (k < last || f == 1.0)
                        && (k == 0 || (d > diameters[k - 1] && f >= fraction_finer[k - 1]));
                    if !ok {
                        return Err(DemError::InvalidGradationPoint {
                            field: "gradation",
                            index: k,
                            diameter: d,
                            fraction: f,
                        });
                    }
                }
                Ok(())
            }
        }
    }

    /// The diameter below which a fraction `u ∈ [0, 1]` of the grains lie (inverse
    /// cumulative curve). Assumes a validated gradation.
    pub fn quantile(&self, u: f64) -> f64 {
        let u = u.clamp(0.0, 1.0);
        match self {
            Self::Single { diameter } => *diameter,
            Self::Uniform {
                min_diameter,
                max_diameter,
            } => min_diameter + u * (max_diameter - min_diameter),
            Self::Table {
                diameters,
                fraction_finer,
            } => {
                if diameters.len() == 1 {
                    return diameters[0];
                }
                let k = fraction_finer
                    .windows(2)
                    .position(|w| u <= w[1] && w[1] > w[0])
                    .unwrap_or(diameters.len() - 2);
                let (f0, f1) = (fraction_finer[k], fraction_finer[k + 1]);
                let s = if f1 > f0 { (u - f0) / (f1 - f0) } else { 1.0 };
                diameters[k] + s.clamp(0.0, 1.0) * (diameters[k + 1] - diameters[k])
            }
        }
    }

    /// D50, the median diameter (m).
    pub fn median_diameter(&self) -> f64 {
        self.quantile(0.5)
    }

    /// Cu = D60/D10.
    pub fn uniformity_coefficient(&self) -> f64 {
        self.quantile(0.6) / self.quantile(0.1)
    }

    /// Largest diameter (m).
    pub fn max_diameter(&self) -> f64 {
        self.quantile(1.0)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn thesis_gradation_has_d50_0_44_mm_and_cu_1_4() {
        let g = Gradation::thesis();
        g.validate().unwrap();
        assert!((g.median_diameter() - 0.44e-3).abs() < 1e-15);
        assert!((g.uniformity_coefficient() - 1.4).abs() < 1e-12);
    }

    #[test]
    fn a_table_interpolates_its_cumulative_curve() {
        let g = Gradation::Table {
            diameters: vec![1e-4, 2e-4, 4e-4],
            fraction_finer: vec![0.0, 0.5, 1.0],
        };
        g.validate().unwrap();
        assert!((g.quantile(0.25) - 1.5e-4).abs() < 1e-18);
        assert!((g.quantile(0.75) - 3e-4).abs() < 1e-18);
        assert_eq!(g.quantile(1.0), 4e-4);
    }

    #[test]
    fn empty_and_malformed_gradations_are_named() {
        let empty = Gradation::Table {
            diameters: vec![],
            fraction_finer: vec![],
        };
        assert_eq!(
            empty.validate(),
            Err(DemError::EmptyGradation {
                field: "gradation.diameters"
            })
        );
        let decreasing = Gradation::Table {
            diameters: vec![2e-4, 1e-4],
            fraction_finer: vec![0.0, 1.0],
        };
        assert!(matches!(
            decreasing.validate(),
            Err(DemError::InvalidGradationPoint { index: 1, .. })
        ));
        let inverted = Gradation::Uniform {
            min_diameter: 2e-4,
            max_diameter: 1e-4,
        };
        assert!(matches!(
            inverted.validate(),
            Err(DemError::InvalidParameter {
                field: "gradation.max_diameter",
                ..
            })
        ));
    }
}
