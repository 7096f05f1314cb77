//! Pressure loads on outline arcs: the force and torque a uniform pore pressure exerts on
//! the part of a body's outline that bounds one pore.
//!
//! Owns no state. The formulas hold for any outline shape (disc, ellipse, segment side)
//! because they follow from integrating the pressure along the arc, which only needs the
//! arc's end points and the body's reference point (SPEC §5).
//!
//! Sign conventions: the arc runs counter-clockwise about the body from `start` to `end`;
//! a positive (compressive) pressure pushes the body away from the pore, i.e. along the
//! inward normal of its outline.

use glam::DVec2;

/// Force and torque on a body from a uniform pressure acting on one of its outline arcs.
#[derive(Clone, Copy, Debug, Default, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct ArcLoad {
    /// Force on the body, N.
    pub force: DVec2,
    /// Torque on the body about its reference point (counter-clockwise positive), N·m.
    pub torque: f64,
}

/// Load of pressure `pressure` (Pa, compression positive) acting over thickness `thickness`
/// (m) on the outline arc of a body with reference point `centre`, running
/// counter-clockwise about the body from `start` to `end`.
///
/// With the outward normal n̂ = R₋₉₀ τ̂ of a counter-clockwise arc,
/// F = −u·t ∫ n̂ ds = u·t·R₉₀(end − start) and
/// τ = −u·t ∫ (x − c) × n̂ ds = u·t·(|end − c|² − |start − c|²)/2.
/// Summed over arcs that close an outline, both vanish for a uniform pressure.
#[inline]
pub fn arc_pressure_load(
    centre: DVec2,
    start: DVec2,
    end: DVec2,
    pressure: f64,
    thickness: f64,
) -> ArcLoad {
    let scale = pressure * thickness;
    let chord = end - start;
    ArcLoad {
        force: scale * chord.perp(),
        torque: 0.5 * scale * ((end - centre).length_squared() - (start - centre).length_squared()),
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use approx::assert_relative_eq;

    #[test]
    fn uniform_pressure_on_a_closed_outline_gives_zero_force_and_torque() {
        // An off-centre reference point and an irregular closed chain of arcs.
        let centre = DVec2::new(0.3, -0.2);
        let points = [
            DVec2::new(1.0, 0.0),
            DVec2::new(0.4, 0.9),
            DVec2::new(-0.8, 0.5),
            DVec2::new(-0.6, -0.7),
            DVec2::new(0.5, -0.8),
        ];
        let mut force = DVec2::ZERO;
        let mut torque = 0.0;
        for k in 0..points.len() {
            let load =
                arc_pressure_load(centre, points[k], points[(k + 1) % points.len()], 5e4, 1e-3);
            force += load.force;
            torque += load.torque;
        }
        assert!(force.length() < 1e-12, "net force {force}");
        assert!(torque.abs() < 1e-14, "net torque {torque}");
    }

    #[test]
    fn pressure_on_a_half_disc_pushes_it_away_from_the_pore() {
        // Upper half of a unit disc, counter-clockwise from (1,0) to (-1,0): the fluid above
        // pushes the disc down with force u·t·2r, and no torque about the centre.
        let load = arc_pressure_load(DVec2::ZERO, DVec2::X, -DVec2::X, 100.0, 0.5);
        assert_relative_eq!(load.force.x, 0.0, epsilon = 1e-12);
        assert_relative_eq!(load.force.y, -100.0 * 0.5 * 2.0, epsilon = 1e-12);
        assert_relative_eq!(load.torque, 0.0, epsilon = 1e-12);
    }
}
