//! Pore-pressure loads on bodies and the fluid's stiffness on them (thesis 3.3.3, SPEC §5
//! and §9).
//!
//! Owns the summation over exposed arcs: each [`ExposedArc`] is the part of one body's
//! outline (particle or ring segment) that bounds one pore, running counter-clockwise about
//! the body from `start` to `end`. The per-arc force and torque come from
//! [`poredem_geometry::arc_pressure_load`]: F = u·t·R₉₀(end − start),
//! τ = u·t·(|end − c|² − |start − c|²)/2 about the body's reference point c.
//!
//! Invariants: the result has one entry per body, bodies with no arc get zero; arcs that
//! close an outline under one uniform pressure sum to zero force and torque (to rounding);
//! a floater whose whole outline faces one pore (start = end) gets no load. Indices and
//! coordinates are checked, so the output is never NaN for finite pressures.

use glam::DVec2;
use poredem_geometry::{ArcLoad, arc_pressure_load};
use serde::{Deserialize, Serialize};

use crate::error::{FluidError, Result, require_len, require_positive};
use crate::transient::Fluid;

/// The part of one body's outline that bounds one pore.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct ExposedArc {
    /// Body (particle or ring segment) index.
    pub body: usize,
    /// Pore index.
    pub pore: usize,
    /// First point of the arc, counter-clockwise about the body, m.
    pub start: DVec2,
    /// Last point of the arc, m.
    pub end: DVec2,
}

fn validate_arcs(arcs: &[ExposedArc], n_bodies: usize, n_pores: usize) -> Result<()> {
    for (arc, a) in arcs.iter().enumerate() {
        if a.body >= n_bodies {
            return Err(FluidError::ArcIndexOutOfRange {
                arc,
                what: "body",
                index: a.body,
                count: n_bodies,
            });
        }
        if a.pore >= n_pores {
            return Err(FluidError::ArcIndexOutOfRange {
                arc,
                what: "pore",
                index: a.pore,
                count: n_pores,
            });
        }
        if !(a.start.is_finite() && a.end.is_finite()) {
            return Err(FluidError::NonFinitePoint {
                what: "exposed arc",
                index: arc,
            });
        }
    }
    Ok(())
}

/// Pressure force (N) and torque (N·m, counter-clockwise positive, about each body's
/// reference point) on every body: Σ over its arcs of
/// F = u_p·t·R₉₀(end − start), τ = u_p·t·(|end − c|² − |start − c|²)/2,
/// with u_p the excess pressure (Pa) of the arc's pore and t the thickness (m).
///
/// `reference_points` has one entry per body (its centre; for a segment any point on its
/// line); `pressures` one per pore. The driver adds the result to the DEM's external
/// forces.
///
/// # Errors
/// [`FluidError::ArcIndexOutOfRange`], [`FluidError::NonFinitePoint`],
/// [`FluidError::InvalidPoreValue`] for a non-finite pressure,
/// [`FluidError::InvalidParameter`] for t not > 0.
pub fn pressure_loads(
    arcs: &[ExposedArc],
    reference_points: &[DVec2],
    pressures: &[f64],
    thickness: f64,
) -> Result<Vec<ArcLoad>> {
    require_positive("thickness", thickness)?;
    validate_arcs(arcs, reference_points.len(), pressures.len())?;
    if let Some(index) = reference_points.iter().position(|c| !c.is_finite()) {
        return Err(FluidError::NonFinitePoint {
            what: "body reference point",
            index,
        });
    }
    if let Some((pore, &value)) = pressures.iter().enumerate().find(|(_, u)| !u.is_finite()) {
        return Err(FluidError::InvalidPoreValue {
            pore,
            name: "pressure",
            value,
            allowed: "finite",
        });
    }
    let mut loads = vec![ArcLoad::default(); reference_points.len()];
    for a in arcs {
        let load = arc_pressure_load(
            reference_points[a.body],
            a.start,
            a.end,
            pressures[a.pore],
            thickness,
        );
        let total = &mut loads[a.body];
        total.force += load.force;
        total.torque += load.torque;
    }
    Ok(loads)
}

/// Like [`pressure_loads`], and also loads the gaps between consecutive exposed arcs of
/// every body with `closed_outline[body]` (particles; not ring segments): the stretch of
/// outline hidden inside a contact lens, from one arc's `end` to the next arc's `start`
/// counter-clockwise, gets the mean pressure (u_p + u_q)/2 of the two arcs' pores (the
/// pressure in the conduit across that contact runs from u_p to u_q).
///
/// Why: DEM particles overlap, so the exposed arcs of an interior particle do not close
/// its outline; under a uniform pressure u they leave a spurious net force u·t·|chord|
/// per contact, pulling the particle towards its neighbour. The chord of a disc overlap
/// is ≈ 2√(rδ), so relative to u·D·t the spurious force is ≈ √(δ/r): 3–10 % for overlaps
/// δ/r = 0.1–1 %. Closing the gaps makes uniform
/// pressure load an interior particle with exactly zero force and torque, as a real grain
/// touching its neighbours at points would be. Arcs of one body are ordered by the polar
/// angle of their start point about the reference point (valid for convex outlines around
/// their centre). A body with one arc whose start equals its end (a floater) has no gap.
///
/// # Errors
/// As [`pressure_loads`], plus [`FluidError::LengthMismatch`] for `closed_outline`.
pub fn pressure_loads_closed(
    arcs: &[ExposedArc],
    reference_points: &[DVec2],
    closed_outline: &[bool],
    pressures: &[f64],
    thickness: f64,
) -> Result<Vec<ArcLoad>> {
    require_len(
        "closed_outline",
        reference_points.len(),
        closed_outline.len(),
    )?;
    let mut loads = pressure_loads(arcs, reference_points, pressures, thickness)?;
    let n_bodies = reference_points.len();
    // Group the arcs of closed bodies (counting sort by body).
    let mut start = vec![0usize; n_bodies + 1];
    for a in arcs.iter().filter(|a| closed_outline[a.body]) {
        start[a.body + 1] += 1;
    }
    for b in 0..n_bodies {
        start[b + 1] += start[b];
    }
    let mut next = start.clone();
    let mut grouped = vec![0usize; start[n_bodies]];
    for (i, a) in arcs
        .iter()
        .enumerate()
        .filter(|(_, a)| closed_outline[a.body])
    {
        grouped[next[a.body]] = i;
        next[a.body] += 1;
    }
    for body in 0..n_bodies {
        let group = &mut grouped[start[body]..start[body + 1]];
        if group.is_empty() {
            continue;
        }
        let c = reference_points[body];
        let angle = |i: usize| {
            let d = arcs[i].start - c;
            d.y.atan2(d.x)
        };
        group.sort_by(|&i, &j| angle(i).total_cmp(&angle(j)));
        let m = group.len();
        for k in 0..m {
            let (this, following) = (&arcs[group[k]], &arcs[group[(k + 1) % m]]);
            if this.end == following.start {
                continue;
            }
            let u = 0.5 * (pressures[this.pore] + pressures[following.pore]);
            let load = arc_pressure_load(c, this.end, following.start, u, thickness);
            loads[body].force += load.force;
            loads[body].torque += load.torque;
        }
    }
    Ok(loads)
}

/// The smallest pore met by [`fluid_stiffness`] and the stiffness it gives.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct SmallestPore {
    /// Pore index.
    pub pore: usize,
    /// Its area, m².
    pub area: f64,
    /// The largest k_f = B_f ℓ² t / A over its arcs, N/m.
    pub stiffness: f64,
}

/// Per-body fluid stiffness estimate for the DEM time step (SPEC §9).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct FluidStiffness {
    /// k_f per body, N/m.
    pub per_body: Vec<f64>,
    /// The smallest undrained pore with an arc, if any.
    pub smallest_pore: Option<SmallestPore>,
}

impl FluidStiffness {
    /// The largest per-body stiffness, N/m (0 if there are no bodies).
    pub fn max(&self) -> f64 {
        self.per_body.iter().copied().fold(0.0, f64::max)
    }
}

/// Fluid stiffness on every body: k_f,b = Σ over its arcs of B_f ℓ² t / A_p, with ℓ the
/// arc's chord |end − start| and A_p the area of its pore.
///
/// Why: moving the body by δ along the chord's normal changes the pore area by ≈ ℓδ, so
/// its undrained pressure by B_f ℓδ/A, and the force on the arc by that times ℓt. The sum
/// over a body's pores is an upper bound (drainage only softens it). Drained pores
/// (`drained[p]`) hold u = 0 and add nothing. Keep the DEM step below
/// FRAC·2·sqrt(m/(k_n + k_f)).
///
/// # Errors
/// Arc index and coordinate errors; [`FluidError::LengthMismatch`] for `drained`;
/// [`FluidError::InvalidPoreArea`]; [`FluidError::InvalidParameter`] for B_f or t.
pub fn fluid_stiffness(
    arcs: &[ExposedArc],
    n_bodies: usize,
    areas: &[f64],
    drained: &[bool],
    bulk_modulus: f64,
    thickness: f64,
) -> Result<FluidStiffness> {
    require_positive("bulk_modulus", bulk_modulus)?;
    require_positive("thickness", thickness)?;
    require_len("drained", areas.len(), drained.len())?;
    validate_arcs(arcs, n_bodies, areas.len())?;
    if let Some((pore, &value)) = areas
        .iter()
        .enumerate()
        .find(|(_, a)| !(a.is_finite() && **a > 0.0))
    {
        return Err(FluidError::InvalidPoreArea { pore, value });
    }
    let mut per_body = vec![0.0; n_bodies];
    let mut smallest: Option<SmallestPore> = None;
    for a in arcs {
        if drained[a.pore] {
            continue;
        }
        let area = areas[a.pore];
        let k = bulk_modulus * (a.end - a.start).length_squared() * thickness / area;
        per_body[a.body] += k;
        match &mut smallest {
            Some(s) if s.pore == a.pore => s.stiffness = s.stiffness.max(k),
            Some(s) if s.area <= area => {}
            _ => {
                smallest = Some(SmallestPore {
                    pore: a.pore,
                    area,
                    stiffness: k,
                })
            }
        }
    }
    Ok(FluidStiffness {
        per_body,
        smallest_pore: smallest,
    })
}

impl Fluid {
    /// Pressure loads of the current excess pressures on `reference_points.len()` bodies
    /// from their exposed arcs; see [`pressure_loads`].
    ///
    /// # Errors
    /// As [`pressure_loads`].
    pub fn pressure_loads(
        &self,
        arcs: &[ExposedArc],
        reference_points: &[DVec2],
    ) -> Result<Vec<ArcLoad>> {
        pressure_loads(
            arcs,
            reference_points,
            &self.pressures(),
            self.params().thickness,
        )
    }

    /// Pressure loads with contact gaps closed; see [`pressure_loads_closed`].
    ///
    /// # Errors
    /// As [`pressure_loads_closed`].
    pub fn pressure_loads_closed(
        &self,
        arcs: &[ExposedArc],
        reference_points: &[DVec2],
        closed_outline: &[bool],
    ) -> Result<Vec<ArcLoad>> {
        pressure_loads_closed(
            arcs,
            reference_points,
            closed_outline,
            &self.pressures(),
            self.params().thickness,
        )
    }

    /// Fluid stiffness on `n_bodies` bodies from their exposed arcs, with this fluid's
    /// B_f, t, pore areas and drained labels; see [`fluid_stiffness`].
    ///
    /// # Errors
    /// As [`fluid_stiffness`].
    pub fn fluid_stiffness(&self, arcs: &[ExposedArc], n_bodies: usize) -> Result<FluidStiffness> {
        fluid_stiffness(
            arcs,
            n_bodies,
            self.network().areas(),
            self.network().drained(),
            self.params().bulk_modulus,
            self.params().thickness,
        )
    }
}
