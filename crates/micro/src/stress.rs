//! The contact (effective) stress tensor of eq 3.50 and its 2D invariants.
//!
//! Invariant: the reported tensor is the symmetric part of
//! σ_ij = (1/(A t)) Σ_c f_i d_j, compression-positive; the antisymmetric part is reported
//! separately as a diagnostic ([`ContactStress::skew`]) and never mixed into the invariants.

use serde::{Deserialize, Serialize};

use crate::angles::{half_angle, wrap_pi};

/// A symmetric 2×2 tensor (Pa), components in the global x (horizontal), y (vertical) frame.
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
pub struct SymmetricTensor2 {
    /// σ_xx.
    pub xx: f64,
    /// σ_yy.
    pub yy: f64,
    /// σ_xy = σ_yx.
    pub xy: f64,
}

impl SymmetricTensor2 {
    /// Mean of the principal values, (σ_xx + σ_yy)/2.
    pub fn mean(&self) -> f64 {
        0.5 * (self.xx + self.yy)
    }

    /// Radius of Mohr's circle, √(((σ_xx − σ_yy)/2)² + σ_xy²) ≥ 0.
    pub fn radius(&self) -> f64 {
        (0.5 * (self.xx - self.yy)).hypot(self.xy)
    }

    /// Anticlockwise angle of the major principal axis from +x, in [0, π).
    pub fn major_direction(&self) -> f64 {
        wrap_pi(half_angle(self.xy, 0.5 * (self.xx - self.yy)))
    }

    /// The tensor rotated anticlockwise by `angle`: R σ Rᵀ.
    pub fn rotated(&self, angle: f64) -> Self {
        let (s, c) = (2.0 * angle).sin_cos();
        let mean = self.mean();
        let half_diff = 0.5 * (self.xx - self.yy);
        let new_half_diff = half_diff * c - self.xy * s;
        Self {
            xx: mean + new_half_diff,
            yy: mean - new_half_diff,
            xy: half_diff * s + self.xy * c,
        }
    }
}

/// The contact stress and its invariants (compression-positive, Pa).
///
/// With p' = (σ_1 + σ_2)/2 and q = (σ_1 − σ_2)/2 from the principal values σ_1 ≥ σ_2 (the thesis'
/// σ_n and σ_t, eqs 2.23–2.24), sin φ_mob = q/p'.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct ContactStress {
    /// Symmetric part of σ_ij = (1/(A t)) Σ_c f_i d_j.
    pub tensor: SymmetricTensor2,
    /// Antisymmetric part (σ_xy − σ_yx)/2. It equals the net contact moment on all particles
    /// about their own centres divided by 2 A t, so it vanishes when every particle is in
    /// rotational equilibrium; a large value flags an unbalanced state.
    pub skew: f64,
    /// Major principal stress σ_1.
    pub major: f64,
    /// Minor principal stress σ_2.
    pub minor: f64,
    /// Anticlockwise angle of σ_1's axis from +x, in [0, π) (π/2 = vertical).
    pub major_direction: f64,
    /// p' = (σ_1 + σ_2)/2.
    pub mean_effective_stress: f64,
    /// q = (σ_1 − σ_2)/2 ≥ 0.
    pub deviatoric_stress: f64,
    /// sin φ_mob = q/p'; `None` when p' ≤ 0 (no compressive load carried).
    pub sin_phi: Option<f64>,
}

impl ContactStress {
    /// Invariants of the tensor with sums Σ f_i d_j already divided by A t.
    pub(crate) fn from_components(xx: f64, xy: f64, yx: f64, yy: f64) -> Self {
        let tensor = SymmetricTensor2 {
            xx,
            yy,
            xy: 0.5 * (xy + yx),
        };
        Self::from_tensor(tensor, 0.5 * (xy - yx))
    }

    /// Invariants of a symmetric tensor, with the given antisymmetric part.
    pub fn from_tensor(tensor: SymmetricTensor2, skew: f64) -> Self {
        let mean = tensor.mean();
        let radius = tensor.radius();
        Self {
            tensor,
            skew,
            major: mean + radius,
            minor: mean - radius,
            major_direction: tensor.major_direction(),
            mean_effective_stress: mean,
            deviatoric_stress: radius,
            sin_phi: (mean > 0.0).then(|| radius / mean),
        }
    }
}
