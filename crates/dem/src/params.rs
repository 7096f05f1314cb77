//! Material and numerical parameters (SPEC §3, §9) and their validation.
//!
//! Invariant: a [`DemParameters`] that passed [`DemParameters::validate`] has every value
//! finite and inside its documented range, so the hot loops never check again. Units are
//! SI: stiffness N/m, damping rates 1/s, β in s, lengths m, density kg/m³.

use serde::{Deserialize, Serialize};

use crate::DemError;

/// How contact dashpots are scaled.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, rename_all = "snake_case")]
pub enum ContactDamping {
    /// Thesis eqs 3.19–3.20: `D_n = −β k_n v_n`, `D_s = −β k_s v_s` (β in s).
    StiffnessProportional {
        /// β (s), ≥ 0. Table 4.4 of the thesis uses 0.
        beta: f64,
    },
    /// The form of LAMMPS `gran/hooke/history`: `D_n = −γ_n m_eff v_n`,
    /// `D_s = −γ_t m_eff v_s`, `m_eff = m_A m_B/(m_A + m_B)` (a wall counts as infinitely
    /// heavy, so `m_eff` is the particle's mass). Rates in 1/s, ≥ 0.
    MassProportional {
        /// γ_n (1/s).
        normal_rate: f64,
        /// γ_t (1/s).
        tangential_rate: f64,
    },
}

impl Default for ContactDamping {
    fn default() -> Self {
        Self::StiffnessProportional { beta: 0.0 }
    }
}

/// The velocity the global damping of eqs 3.31–3.32 pulls each particle towards.
///
/// The thesis (and SPEC §3) damp the absolute velocity, "connecting each particle to a fixed
/// reference". Under a deforming boundary that drag opposes the affine motion the boundary
/// imposes, so the boundary must also push the drag `α m ε̇·(x − x_c)` of every particle:
/// the total boundary stress then exceeds the contact stress of eq 3.50 by a viscous
/// stress that grows with α, the strain rate and the square of the sample's size.
/// [`DampingFrame::Affine`] damps the velocity relative to the boundary's mean velocity
/// field instead, which leaves the rigid-body and affine motion undamped and removes that
/// stress; for a boundary without an affine field (fixed walls, an oedometer) both frames
/// are the same.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum DampingFrame {
    /// Damp `v` (thesis eq 3.31, SPEC §3; the default).
    #[default]
    Rest,
    /// Damp `v − L·(x − x_c)`, `L` the velocity gradient of the boundary's affine map
    /// ([`crate::Boundary::affine_velocity`]).
    Affine,
}

/// Contact law parameters: linear springs, Coulomb cap, dashpots (SPEC §3).
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct ContactParameters {
    /// Normal stiffness k_n (N/m), > 0. SPEC §9 default: `E·t` with E = 80 GPa (Table 4.1)
    /// and t = D50 = 0.44 mm.
    pub normal_stiffness: f64,
    /// k_s/k_n, ≥ 0 (default 0.5).
    pub stiffness_ratio: f64,
    /// Contact dashpots.
    pub damping: ContactDamping,
}

impl Default for ContactParameters {
    fn default() -> Self {
        Self {
            normal_stiffness: DEFAULT_YOUNGS_MODULUS * DEFAULT_THICKNESS,
            stiffness_ratio: 0.5,
            damping: ContactDamping::default(),
        }
    }
}

impl ContactParameters {
    /// Tangential stiffness `k_s = ratio · k_n` (N/m).
    #[inline]
    pub fn tangential_stiffness(&self) -> f64 {
        self.stiffness_ratio * self.normal_stiffness
    }
}

/// Young's modulus of quartzite, Table 4.1 of the thesis (Pa).
pub const DEFAULT_YOUNGS_MODULUS: f64 = 80e9;
/// Default slice thickness t = D50 of the default gradation (m), SPEC §9.
pub const DEFAULT_THICKNESS: f64 = 0.44e-3;
/// Grain density of quartz (kg/m³).
pub const DEFAULT_DENSITY: f64 = 2650.0;

/// Everything the integrator needs besides the bodies themselves.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct DemParameters {
    /// Contact law.
    pub contact: ContactParameters,
    /// Global (mass-proportional) damping α (1/s), ≥ 0, eq 3.31. Default: Table 4.4,
    /// 0.76e5 /s.
    pub global_damping: f64,
    /// The velocity the global damping acts on (default [`DampingFrame::Rest`], the thesis).
    pub global_damping_frame: DampingFrame,
    /// ω of eq 3.32: the rotational global damping is `ω·α`, ≥ 0 (default 1).
    pub rotational_damping_factor: f64,
    /// FRAC of eq 3.33, in (0, 1): `Δt = FRAC · 2 · min_i sqrt(m_i / (k_max + k_extra,i))`.
    pub time_step_fraction: f64,
    /// Out-of-plane thickness t (m), > 0. Converts forces to stresses and shapes to masses.
    pub thickness: f64,
    /// Grain density ρ (kg/m³), > 0.
    pub density: f64,
    /// Default inter-particle friction coefficient μ, ≥ 0 (Table 4.1: 0.5).
    pub friction: f64,
    /// Verlet skin of the broad phase (m), > 0. Candidates are rebuilt when a body has
    /// moved by half of it.
    pub verlet_skin: f64,
}

impl Default for DemParameters {
    fn default() -> Self {
        Self {
            contact: ContactParameters::default(),
            global_damping: 0.76e5,
            global_damping_frame: DampingFrame::Rest,
            rotational_damping_factor: 1.0,
            time_step_fraction: 0.1,
            thickness: DEFAULT_THICKNESS,
            density: DEFAULT_DENSITY,
            friction: 0.5,
            verlet_skin: 0.2 * DEFAULT_THICKNESS,
        }
    }
}

fn check(
    field: &'static str,
    value: f64,
    allowed: &'static str,
    ok: impl Fn(f64) -> bool,
) -> Result<(), DemError> {
    if value.is_finite() && ok(value) {
        Ok(())
    } else {
        Err(DemError::InvalidParameter {
            field,
            value,
            allowed,
        })
    }
}

/// Check that `value` is finite and strictly positive.
pub(crate) fn check_positive(field: &'static str, value: f64) -> Result<(), DemError> {
    check(field, value, "finite and > 0", |v| v > 0.0)
}

/// Check that a count is at least 1.
pub(crate) fn check_at_least_one(field: &'static str, value: u64) -> Result<(), DemError> {
    if value == 0 {
        return Err(DemError::InvalidCount {
            field,
            value: 0,
            allowed: ">= 1",
        });
    }
    Ok(())
}

/// Check that `value` is finite and non-negative.
pub(crate) fn check_non_negative(field: &'static str, value: f64) -> Result<(), DemError> {
    check(field, value, "finite and >= 0", |v| v >= 0.0)
}

/// Check that `value` lies in the open interval (0, 1).
pub(crate) fn check_unit_open(field: &'static str, value: f64) -> Result<(), DemError> {
    check(field, value, "in the open interval (0, 1)", |v| {
        v > 0.0 && v < 1.0
    })
}

impl DemParameters {
    /// Parameters with `k_n = E·t` for Young's modulus `youngs_modulus` (Pa) and thickness
    /// `thickness` (m), everything else default (SPEC §9); the Verlet skin scales with t.
    ///
    /// # Errors
    /// [`DemError::InvalidParameter`] naming `youngs_modulus` or `thickness`.
    pub fn from_youngs_modulus(youngs_modulus: f64, thickness: f64) -> Result<Self, DemError> {
        check_positive("youngs_modulus", youngs_modulus)?;
        check_positive("thickness", thickness)?;
        let mut params = Self {
            thickness,
            verlet_skin: 0.2 * thickness,
            ..Self::default()
        };
        params.contact.normal_stiffness = youngs_modulus * thickness;
        Ok(params)
    }

    /// Check every field; the error names the first bad one with its value and range.
    ///
    /// # Errors
    /// [`DemError::InvalidParameter`].
    pub fn validate(&self) -> Result<(), DemError> {
        check_positive("contact.normal_stiffness", self.contact.normal_stiffness)?;
        check_non_negative("contact.stiffness_ratio", self.contact.stiffness_ratio)?;
        match self.contact.damping {
            ContactDamping::StiffnessProportional { beta } => {
                check_non_negative("contact.damping.beta", beta)?;
            }
            ContactDamping::MassProportional {
                normal_rate,
                tangential_rate,
            } => {
                check_non_negative("contact.damping.normal_rate", normal_rate)?;
                check_non_negative("contact.damping.tangential_rate", tangential_rate)?;
            }
        }
        check_non_negative("global_damping", self.global_damping)?;
        check_non_negative("rotational_damping_factor", self.rotational_damping_factor)?;
        check_unit_open("time_step_fraction", self.time_step_fraction)?;
        check_positive("thickness", self.thickness)?;
        check_positive("density", self.density)?;
        check_non_negative("friction", self.friction)?;
        check_positive("verlet_skin", self.verlet_skin)?;
        Ok(())
    }

    /// The larger of the two contact stiffnesses, `k_max` of eq 3.33 (N/m).
    #[inline]
    pub fn max_contact_stiffness(&self) -> f64 {
        self.contact
            .normal_stiffness
            .max(self.contact.tangential_stiffness())
    }

    /// Stiffness number κ = k_n/(p'·t) at mean effective stress `mean_stress` (Pa), SPEC §9.
    #[inline]
    pub fn stiffness_number(&self, mean_stress: f64) -> f64 {
        self.contact.normal_stiffness / (mean_stress * self.thickness)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn defaults_are_valid_and_follow_spec_section_9() {
        let p = DemParameters::default();
        p.validate().unwrap();
        assert_eq!(p.contact.normal_stiffness, 80e9 * 0.44e-3);
        assert_eq!(p.contact.stiffness_ratio, 0.5);
        assert_eq!(p.time_step_fraction, 0.1);
        assert_eq!(p.density, 2650.0);
        assert_eq!(p.thickness, 0.44e-3);
    }

    #[test]
    fn each_bad_value_is_named_with_its_value_and_range() {
        type Spoil = fn(&mut DemParameters);
        let cases: [(Spoil, &str); 6] = [
            (
                |p| p.contact.normal_stiffness = -1.0,
                "contact.normal_stiffness",
            ),
            (|p| p.time_step_fraction = 1.0, "time_step_fraction"),
            (|p| p.friction = -0.1, "friction"),
            (|p| p.thickness = 0.0, "thickness"),
            (|p| p.global_damping = f64::NAN, "global_damping"),
            (
                |p| p.contact.damping = ContactDamping::StiffnessProportional { beta: -1.0 },
                "contact.damping.beta",
            ),
        ];
        for (spoil, name) in cases {
            let mut p = DemParameters::default();
            spoil(&mut p);
            match p.validate() {
                Err(DemError::InvalidParameter { field, .. }) => assert_eq!(field, name),
                other => panic!("{name}: expected an error, got {other:?}"),
            }
        }
        let message = DemParameters {
            time_step_fraction: 1.5,
            ..DemParameters::default()
        }
        .validate()
        .unwrap_err()
        .to_string();
        assert!(message.contains("time_step_fraction") && message.contains("1.5"));
        assert!(message.contains("(0, 1)"));
    }
}
