//! Stress–force–fabric relations (thesis 2.4.5): the friction angle predicted from the
//! anisotropy coefficients, beside the one measured from the contact stress.
//!
//! For a stress built as σ_ij = m_v ℓ̄ ∫ [f_n(θ) n_i n_j + f_t(θ) t_i n_j] S(θ) dθ
//! (eq 2.21 with the branch length ℓ̄ of one physical contact; the thesis writes m_v l_0 with
//! both contact ends counted, the same number), the Fourier forms of S, f_n and f_t give, with
//! A = a_n e^{2iθ_a}, B = b_n e^{4iθ_b}, C = f_0 a_f e^{2iθ_n}, T = f_0 a_t e^{2iθ_t}:
//!
//! * p' = (m_v ℓ̄/2)[f_0 + ½ Re(C Ā)]
//! * (σ_xx − σ_yy)/2 + i σ_xy = (m_v ℓ̄/2)[f_0 A/2 + C/2 + T/2 + (C̄ − T̄) B/4]
//!
//! With θ_a = θ_n = θ_t and b_n = 0 these reduce to eqs 2.23–2.24, hence eq 2.25
//! sin φ = ½(a_n + a_f + a_t)/(1 + ½ a_n a_f), and dropping the product a_n a_f, eq 2.26
//! sin φ = ½(a_n + a_f + a_t). Invariant: each prediction is `None` exactly when its
//! denominator is not positive or no force fit exists; nothing here returns NaN.

use serde::{Deserialize, Serialize};

use crate::angles::{half_angle, wrap_pi};
use crate::fourier::AnisotropyFit;

/// Measured and predicted mobilised friction.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct StressForceFabric {
    /// q/p' of the contact stress.
    pub sin_phi_measured: Option<f64>,
    /// Eq 2.25: ½(a_n + a_f + a_t)/(1 + ½ a_n a_f), assuming coaxial anisotropies and b_n = 0.
    pub sin_phi_coaxial: Option<f64>,
    /// Eq 2.26: ½(a_n + a_f + a_t), eq 2.25 without the a_n a_f product.
    pub sin_phi_linear: Option<f64>,
    /// The full second/fourth-order prediction with every direction and b_n kept (module
    /// docs). With the per-contact moment fits of a packing whose branch vectors are all
    /// ℓ̄ **n** it equals the measured value to rounding.
    pub sin_phi_general: Option<f64>,
    /// Major principal direction of the predicted stress, in [0, π).
    pub predicted_major_direction: Option<f64>,
    /// p' of the predicted stress (Pa), using m_v and ℓ̄ of the particle contacts.
    pub predicted_mean_stress: Option<f64>,
    /// q of the predicted stress (Pa).
    pub predicted_deviatoric_stress: Option<f64>,
}

impl StressForceFabric {
    /// Predictions from `fit`, beside `measured_sin_phi`.
    ///
    /// `stress_scale` is m_v ℓ̄ / t (1/m², m, m): contact density times mean branch length over
    /// thickness, which turns forces (N) into stresses (Pa).
    pub fn predict(fit: &AnisotropyFit, measured_sin_phi: Option<f64>, stress_scale: f64) -> Self {
        let mut out = Self {
            sin_phi_measured: measured_sin_phi,
            sin_phi_coaxial: None,
            sin_phi_linear: None,
            sin_phi_general: None,
            predicted_major_direction: None,
            predicted_mean_stress: None,
            predicted_deviatoric_stress: None,
        };
        let Some(forces) = fit.forces else {
            return out;
        };
        let (a_n, a_f, a_t) = (fit.fabric.a_n, forces.a_f, forces.a_t);
        let sum = 0.5 * (a_n + a_f + a_t);
        let denominator = 1.0 + 0.5 * a_n * a_f;
        out.sin_phi_linear = Some(sum);
        out.sin_phi_coaxial = (denominator > 0.0).then(|| sum / denominator);

        let a = fit.fabric.second_order();
        let b = fit.fabric.fourth_order();
        let c = forces.normal_second_order();
        let t = forces.tangential_second_order();
        let f_0 = forces.f_0;
        // Re(C Ā) = c.re a.re + c.im a.im.
        let mean = 0.5 * stress_scale * (f_0 + 0.5 * (c.0 * a.0 + c.1 * a.1));
        // (C̄ − T̄) B with C̄ − T̄ = (c.re − t.re) − i (c.im − t.im).
        let (w_re, w_im) = (c.0 - t.0, -(c.1 - t.1));
        let wb = (w_re * b.0 - w_im * b.1, w_re * b.1 + w_im * b.0);
        let dev_re = 0.5 * stress_scale * (0.5 * f_0 * a.0 + 0.5 * c.0 + 0.5 * t.0 + 0.25 * wb.0);
        let dev_im = 0.5 * stress_scale * (0.5 * f_0 * a.1 + 0.5 * c.1 + 0.5 * t.1 + 0.25 * wb.1);
        let radius = dev_re.hypot(dev_im);
        if mean.is_finite() && radius.is_finite() {
            out.predicted_mean_stress = Some(mean);
            out.predicted_deviatoric_stress = Some(radius);
            out.predicted_major_direction = Some(wrap_pi(half_angle(dev_im, dev_re)));
            out.sin_phi_general = (mean > 0.0).then(|| radius / mean);
        }
        out
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::fourier::{FabricFit, ForceFit};

    fn coaxial_fit(theta: f64) -> AnisotropyFit {
        AnisotropyFit {
            fabric: FabricFit {
                a_n: 0.3,
                theta_a: theta,
                b_n: 0.0,
                theta_b: 0.0,
            },
            forces: Some(ForceFit {
                f_0: 10.0,
                a_f: 0.4,
                theta_n: theta,
                a_t: 0.1,
                theta_t: theta,
            }),
        }
    }

    #[test]
    fn general_prediction_reduces_to_eq_2_25_for_coaxial_anisotropy() {
        let sff = StressForceFabric::predict(&coaxial_fit(1.3), None, 2.0);
        let eq_2_25 = 0.5 * (0.3 + 0.4 + 0.1) / (1.0 + 0.5 * 0.3 * 0.4);
        assert!((sff.sin_phi_coaxial.unwrap() - eq_2_25).abs() < 1e-15);
        assert!((sff.sin_phi_general.unwrap() - eq_2_25).abs() < 1e-14);
        assert!((sff.sin_phi_linear.unwrap() - 0.4).abs() < 1e-15);
        assert!((sff.predicted_major_direction.unwrap() - 1.3).abs() < 1e-12);
        // Eq 2.23: p' = (m_v ℓ̄ f_0 / 2)(1 + a_n a_f / 2) with m_v ℓ̄ = 2.
        assert!((sff.predicted_mean_stress.unwrap() - 10.0 * 1.06).abs() < 1e-12);
        // Eq 2.24: q = (m_v ℓ̄ f_0 / 4)(a_n + a_f + a_t).
        assert!((sff.predicted_deviatoric_stress.unwrap() - 5.0 * 0.8).abs() < 1e-12);
    }

    #[test]
    fn tangential_anisotropy_at_right_angles_reduces_the_prediction() {
        let mut fit = coaxial_fit(0.0);
        if let Some(f) = fit.forces.as_mut() {
            f.theta_t = std::f64::consts::FRAC_PI_2;
        }
        let sff = StressForceFabric::predict(&fit, None, 1.0);
        let expected = 0.5 * (0.3 + 0.4 - 0.1) / (1.0 + 0.5 * 0.3 * 0.4);
        assert!((sff.sin_phi_general.unwrap() - expected).abs() < 1e-14);
    }

    #[test]
    fn no_force_fit_gives_no_prediction() {
        let fit = AnisotropyFit {
            forces: None,
            ..coaxial_fit(0.0)
        };
        let sff = StressForceFabric::predict(&fit, Some(0.2), 1.0);
        assert_eq!(sff.sin_phi_measured, Some(0.2));
        assert!(sff.sin_phi_coaxial.is_none() && sff.sin_phi_general.is_none());
    }
}
