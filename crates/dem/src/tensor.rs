//! A plain 2×2 tensor for stresses and strains, with the soil-mechanics invariants.
//!
//! Index convention: component `ij` is row `i`, column `j`, with 1 = x (lateral) and
//! 2 = y (vertical), so the thesis' σ11 is [`Tensor2::xx`]. Stresses built by this crate
//! are compression positive (SPEC §1): σ1 = vertical = `yy`, σ2 = lateral = `xx`.

use glam::DVec2;
use serde::{Deserialize, Serialize};

/// A 2×2 tensor `[[xx, xy], [yx, yy]]`.
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct Tensor2 {
    /// Component 11 (x, lateral).
    pub xx: f64,
    /// Component 12.
    pub xy: f64,
    /// Component 21.
    pub yx: f64,
    /// Component 22 (y, vertical).
    pub yy: f64,
}

impl Tensor2 {
    /// The zero tensor.
    pub const ZERO: Self = Self {
        xx: 0.0,
        xy: 0.0,
        yx: 0.0,
        yy: 0.0,
    };

    /// Isotropic tensor `value · δ_ij`.
    #[inline]
    pub fn isotropic(value: f64) -> Self {
        Self {
            xx: value,
            xy: 0.0,
            yx: 0.0,
            yy: value,
        }
    }

    /// Dyadic product `f_i r_j`.
    #[inline]
    pub fn outer(f: DVec2, r: DVec2) -> Self {
        Self {
            xx: f.x * r.x,
            xy: f.x * r.y,
            yx: f.y * r.x,
            yy: f.y * r.y,
        }
    }

    /// Every component times `factor`.
    #[inline]
    pub fn scaled(self, factor: f64) -> Self {
        Self {
            xx: self.xx * factor,
            xy: self.xy * factor,
            yx: self.yx * factor,
            yy: self.yy * factor,
        }
    }

    /// Symmetric part `(T + Tᵀ)/2`.
    #[inline]
    pub fn symmetric(self) -> Self {
        let shear = 0.5 * (self.xy + self.yx);
        Self {
            xx: self.xx,
            xy: shear,
            yx: shear,
            yy: self.yy,
        }
    }

    /// Mean of the diagonal, `(xx + yy)/2`: p (or p') for a stress.
    #[inline]
    pub fn mean(&self) -> f64 {
        0.5 * (self.xx + self.yy)
    }

    /// `(yy − xx)/2`: the deviator q = (σ1 − σ2)/2 of SPEC §1 (vertical minus lateral).
    #[inline]
    pub fn deviator(&self) -> f64 {
        0.5 * (self.yy - self.xx)
    }

    /// Principal values of the symmetric part, larger first.
    pub fn principal_values(&self) -> (f64, f64) {
        let s = self.symmetric();
        let centre = s.mean();
        let radius = (0.25 * (s.xx - s.yy).powi(2) + s.xy * s.xy).sqrt();
        (centre + radius, centre - radius)
    }

    /// Largest absolute component (for relative comparisons).
    pub fn max_abs(&self) -> f64 {
        self.xx
            .abs()
            .max(self.xy.abs())
            .max(self.yx.abs())
            .max(self.yy.abs())
    }
}

impl std::ops::Add for Tensor2 {
    type Output = Self;
    #[inline]
    fn add(self, rhs: Self) -> Self {
        Self {
            xx: self.xx + rhs.xx,
            xy: self.xy + rhs.xy,
            yx: self.yx + rhs.yx,
            yy: self.yy + rhs.yy,
        }
    }
}

impl std::ops::AddAssign for Tensor2 {
    #[inline]
    fn add_assign(&mut self, rhs: Self) {
        *self = *self + rhs;
    }
}

impl std::ops::Sub for Tensor2 {
    type Output = Self;
    #[inline]
    fn sub(self, rhs: Self) -> Self {
        self + rhs.scaled(-1.0)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn principal_values_of_a_rotated_diagonal_tensor() {
        // diag(3, 1) rotated by 30°: principal values stay 3 and 1.
        let (s, c) = (30f64.to_radians()).sin_cos();
        let t = Tensor2::outer(DVec2::new(c, s), DVec2::new(c, s)).scaled(3.0)
            + Tensor2::outer(DVec2::new(-s, c), DVec2::new(-s, c));
        let (p1, p2) = t.principal_values();
        assert!((p1 - 3.0).abs() < 1e-14 && (p2 - 1.0).abs() < 1e-14);
        assert!((t.mean() - 2.0).abs() < 1e-14);
    }
}
