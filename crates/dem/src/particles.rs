//! The particles as a struct of arrays: pose, shape, mass properties, velocities and
//! friction of every disc or ellipse, one index per particle.
//!
//! Invariants: all arrays have the same length; every shape satisfies the geometry
//! crate's `a ≥ b > 0` (particles are never segments); masses and inertias are finite and
//! positive and their stored reciprocals match them. Velocities are the half-step values
//! `v_{N−½}` of the leap-frog scheme (SPEC §3). Angles are radians, counter-clockwise.
//! Particle indices are dense; removing particles compacts the arrays (see
//! [`crate::Simulation::remove_particles`]) so no hot loop tests a "removed" flag.

use glam::DVec2;
use poredem_geometry::Ellipse;

use crate::DemError;
use crate::params::{check_non_negative, check_positive};

/// Struct-of-arrays store of particles (discs and ellipses mixed).
#[derive(Clone, Debug, Default, serde::Serialize, serde::Deserialize)]
pub struct ParticleSet {
    centre: Vec<DVec2>,
    angle: Vec<f64>,
    a: Vec<f64>,
    b: Vec<f64>,
    mass: Vec<f64>,
    inertia: Vec<f64>,
    velocity: Vec<DVec2>,
    angular_velocity: Vec<f64>,
    friction: Vec<f64>,
}

impl ParticleSet {
    /// An empty set.
    pub fn new() -> Self {
        Self::default()
    }

    /// Number of particles.
    #[inline]
    pub fn len(&self) -> usize {
        self.centre.len()
    }

    /// `true` when there are no particles.
    #[inline]
    pub fn is_empty(&self) -> bool {
        self.centre.is_empty()
    }

    /// Add a particle of shape `shape` (a disc or ellipse, not a segment), uniform density
    /// `density` (kg/m³) and thickness `thickness` (m), so mass `ρπab·t` and inertia
    /// `m(a²+b²)/4`; friction coefficient `friction`; at rest. Returns its index.
    ///
    /// # Errors
    /// [`DemError::InvalidParameter`] for a segment shape (`particle.b`), a non-positive
    /// density or thickness, or a negative friction.
    pub fn push(
        &mut self,
        shape: Ellipse,
        density: f64,
        thickness: f64,
        friction: f64,
    ) -> Result<usize, DemError> {
        check_positive("particle.b", shape.b())?;
        check_positive("density", density)?;
        check_positive("thickness", thickness)?;
        let mass = shape.mass(density, thickness);
        let inertia = shape.inertia(mass);
        self.push_with_mass(shape, mass, inertia, friction)
    }

    /// Add a particle with explicit mass (kg) and moment of inertia (kg·m²), e.g. to
    /// reproduce another code's sphere masses on discs. At rest. Returns its index.
    ///
    /// # Errors
    /// [`DemError::InvalidParameter`] for a segment shape, a non-positive mass or inertia,
    /// or a negative friction.
    pub fn push_with_mass(
        &mut self,
        shape: Ellipse,
        mass: f64,
        inertia: f64,
        friction: f64,
    ) -> Result<usize, DemError> {
        check_positive("particle.b", shape.b())?;
        check_positive("particle.mass", mass)?;
        check_positive("particle.inertia", inertia)?;
        check_non_negative("particle.friction", friction)?;
        self.centre.push(shape.centre());
        self.angle.push(shape.angle());
        self.a.push(shape.a());
        self.b.push(shape.b());
        self.mass.push(mass);
        self.inertia.push(inertia);
        self.velocity.push(DVec2::ZERO);
        self.angular_velocity.push(0.0);
        self.friction.push(friction);
        Ok(self.len() - 1)
    }

    /// Shape of particle `i` in its current pose.
    #[inline]
    pub fn shape(&self, i: usize) -> Ellipse {
        Ellipse::from_parts_unchecked(self.centre[i], self.angle[i], self.a[i], self.b[i])
    }

    /// All shapes in their current poses.
    pub fn shapes(&self) -> Vec<Ellipse> {
        (0..self.len()).map(|i| self.shape(i)).collect()
    }

    /// `true` when particle `i` is a disc (`a = b`), which takes the closed-form contact path.
    #[inline]
    pub fn is_disc(&self, i: usize) -> bool {
        self.a[i] == self.b[i]
    }

    /// Centres (m).
    #[inline]
    pub fn centres(&self) -> &[DVec2] {
        &self.centre
    }
    /// Major-axis angles (rad).
    #[inline]
    pub fn angles(&self) -> &[f64] {
        &self.angle
    }
    /// Semi-major axes (m); the radius of a disc.
    #[inline]
    pub fn semi_major(&self) -> &[f64] {
        &self.a
    }
    /// Semi-minor axes (m).
    #[inline]
    pub fn semi_minor(&self) -> &[f64] {
        &self.b
    }
    /// Masses (kg).
    #[inline]
    pub fn masses(&self) -> &[f64] {
        &self.mass
    }
    /// Moments of inertia about the centres (kg·m²).
    #[inline]
    pub fn inertias(&self) -> &[f64] {
        &self.inertia
    }
    /// Half-step velocities `v_{N−½}` (m/s).
    #[inline]
    pub fn velocities(&self) -> &[DVec2] {
        &self.velocity
    }
    /// Half-step angular velocities `ω_{N−½}` (rad/s, counter-clockwise).
    #[inline]
    pub fn angular_velocities(&self) -> &[f64] {
        &self.angular_velocity
    }
    /// Friction coefficients μ.
    #[inline]
    pub fn frictions(&self) -> &[f64] {
        &self.friction
    }

    /// Solid area of particle `i`, `π a b` (m²).
    #[inline]
    pub fn area(&self, i: usize) -> f64 {
        std::f64::consts::PI * self.a[i] * self.b[i]
    }

    /// Total solid area `Σ π a b` (m²).
    pub fn total_area(&self) -> f64 {
        (0..self.len()).map(|i| self.area(i)).sum()
    }

    /// Set the velocity (m/s) and angular velocity (rad/s) of particle `i`.
    ///
    /// # Errors
    /// [`DemError::IndexOutOfRange`], or [`DemError::InvalidParameter`] for non-finite values.
    pub fn set_velocity(
        &mut self,
        i: usize,
        velocity: DVec2,
        angular_velocity: f64,
    ) -> Result<(), DemError> {
        self.check_index("particle", i)?;
        for (field, value) in [
            ("particle.velocity", velocity.x),
            ("particle.velocity", velocity.y),
            ("particle.angular_velocity", angular_velocity),
        ] {
            if !value.is_finite() {
                return Err(DemError::InvalidParameter {
                    field,
                    value,
                    allowed: "finite",
                });
            }
        }
        self.velocity[i] = velocity;
        self.angular_velocity[i] = angular_velocity;
        Ok(())
    }

    /// Set every velocity and angular velocity to zero.
    pub fn stop(&mut self) {
        self.velocity.fill(DVec2::ZERO);
        self.angular_velocity.fill(0.0);
    }

    /// Set the friction coefficient of every particle.
    ///
    /// # Errors
    /// [`DemError::InvalidParameter`] naming `friction` when negative or non-finite.
    pub fn set_friction_all(&mut self, friction: f64) -> Result<(), DemError> {
        check_non_negative("friction", friction)?;
        self.friction.fill(friction);
        Ok(())
    }

    /// Scale every particle's size by `factor` about its centre: semi-axes × factor, mass
    /// × factor² (same density and thickness), inertia × factor⁴. Used by the
    /// moist-tamping expand/shrink cycles.
    ///
    /// # Errors
    /// [`DemError::InvalidParameter`] naming `size_factor` unless finite and > 0.
    pub fn scale_sizes(&mut self, factor: f64) -> Result<(), DemError> {
        check_positive("size_factor", factor)?;
        let f2 = factor * factor;
        for i in 0..self.len() {
            self.a[i] *= factor;
            self.b[i] *= factor;
            self.mass[i] *= f2;
            self.inertia[i] *= f2 * f2;
        }
        Ok(())
    }

    /// Map every centre affinely, `x ← c + diag(factors)(x − c)` (an affine remap of the
    /// positions with a boundary, as in homogeneous compaction). Velocities are unchanged.
    ///
    /// # Errors
    /// [`DemError::InvalidParameter`] naming `position_factors` unless both are finite and > 0.
    pub fn scale_positions(&mut self, centre: DVec2, factors: DVec2) -> Result<(), DemError> {
        check_positive("position_factors", factors.x)?;
        check_positive("position_factors", factors.y)?;
        for x in &mut self.centre {
            *x = centre + factors * (*x - centre);
        }
        Ok(())
    }

    fn check_index(&self, field: &'static str, index: usize) -> Result<(), DemError> {
        if index < self.len() {
            Ok(())
        } else {
            Err(DemError::IndexOutOfRange {
                field,
                index,
                len: self.len(),
            })
        }
    }

    /// Keep the particles with `keep[i]`, compacting the arrays in order. Returns the map
    /// old index → new index (`None` for removed particles).
    pub(crate) fn retain(&mut self, keep: &[bool]) -> Vec<Option<u32>> {
        debug_assert_eq!(keep.len(), self.len());
        let mut map = Vec::with_capacity(keep.len());
        let mut next = 0usize;
        for (old, &k) in keep.iter().enumerate() {
            if k {
                map.push(Some(next as u32));
                self.centre[next] = self.centre[old];
                self.angle[next] = self.angle[old];
                self.a[next] = self.a[old];
                self.b[next] = self.b[old];
                self.mass[next] = self.mass[old];
                self.inertia[next] = self.inertia[old];
                self.velocity[next] = self.velocity[old];
                self.angular_velocity[next] = self.angular_velocity[old];
                self.friction[next] = self.friction[old];
                next += 1;
            } else {
                map.push(None);
            }
        }
        self.centre.truncate(next);
        self.angle.truncate(next);
        self.a.truncate(next);
        self.b.truncate(next);
        self.mass.truncate(next);
        self.inertia.truncate(next);
        self.velocity.truncate(next);
        self.angular_velocity.truncate(next);
        self.friction.truncate(next);
        map
    }

    /// Read-only view of the arrays the force kernel needs.
    #[inline]
    pub(crate) fn kinematics(&self) -> ParticleKinematics<'_> {
        ParticleKinematics {
            centre: &self.centre,
            angle: &self.angle,
            a: &self.a,
            b: &self.b,
            mass: &self.mass,
            velocity: &self.velocity,
            angular_velocity: &self.angular_velocity,
            friction: &self.friction,
        }
    }

    /// Mutable views for the integrator: (centre, angle, velocity, angular velocity) and
    /// the masses and inertias (the integrator divides by them as it goes: no array of
    /// reciprocals is kept, and `1/m` computed there has the bits a stored one had).
    #[allow(clippy::type_complexity)]
    #[inline]
    pub(crate) fn integrator_view(
        &mut self,
    ) -> (
        &mut [DVec2],
        &mut [f64],
        &mut [DVec2],
        &mut [f64],
        &[f64],
        &[f64],
        &[f64],
        &[f64],
    ) {
        (
            &mut self.centre,
            &mut self.angle,
            &mut self.velocity,
            &mut self.angular_velocity,
            &self.mass,
            &self.inertia,
            &self.a,
            &self.b,
        )
    }
}

/// Borrowed arrays read by the contact kernel.
#[derive(Clone, Copy)]
pub(crate) struct ParticleKinematics<'a> {
    pub centre: &'a [DVec2],
    pub angle: &'a [f64],
    pub a: &'a [f64],
    pub b: &'a [f64],
    pub mass: &'a [f64],
    pub velocity: &'a [DVec2],
    pub angular_velocity: &'a [f64],
    pub friction: &'a [f64],
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn mass_properties_follow_the_shape_and_scale_consistently() {
        let mut set = ParticleSet::new();
        let disc = Ellipse::disc(DVec2::ZERO, 2e-4).unwrap();
        set.push(disc, 2650.0, 4e-4, 0.5).unwrap();
        let m = 2650.0 * std::f64::consts::PI * 4e-8 * 4e-4;
        assert!((set.masses()[0] - m).abs() < 1e-12 * m);
        assert!((set.inertias()[0] - 0.5 * m * 4e-8).abs() < 1e-12 * m * 4e-8);
        set.scale_sizes(1.05).unwrap();
        // Scaling keeps density: the same as pushing the scaled disc.
        let mut fresh = ParticleSet::new();
        fresh
            .push(
                Ellipse::disc(DVec2::ZERO, 2e-4 * 1.05).unwrap(),
                2650.0,
                4e-4,
                0.5,
            )
            .unwrap();
        assert!((set.masses()[0] / fresh.masses()[0] - 1.0).abs() < 1e-14);
        assert!((set.inertias()[0] / fresh.inertias()[0] - 1.0).abs() < 1e-14);
    }

    #[test]
    fn segments_and_bad_values_are_rejected_by_name() {
        let mut set = ParticleSet::new();
        let seg = Ellipse::segment(DVec2::ZERO, DVec2::X).unwrap();
        match set.push(seg, 2650.0, 1.0, 0.5) {
            Err(DemError::InvalidParameter { field, .. }) => assert_eq!(field, "particle.b"),
            other => panic!("{other:?}"),
        }
        let disc = Ellipse::disc(DVec2::ZERO, 1.0).unwrap();
        assert!(matches!(
            set.push(disc, 2650.0, 1.0, -0.5),
            Err(DemError::InvalidParameter {
                field: "particle.friction",
                ..
            })
        ));
        assert!(set.set_velocity(3, DVec2::ZERO, 0.0).is_err());
    }

    #[test]
    fn retain_compacts_in_order_and_maps_indices() {
        let mut set = ParticleSet::new();
        for k in 0..5 {
            let disc = Ellipse::disc(DVec2::new(k as f64, 0.0), 0.4).unwrap();
            set.push(disc, 1.0, 1.0, 0.1 * k as f64).unwrap();
        }
        let map = set.retain(&[true, false, true, false, true]);
        assert_eq!(map, vec![Some(0), None, Some(1), None, Some(2)]);
        assert_eq!(set.len(), 3);
        assert_eq!(set.centres()[1].x, 2.0);
        assert!((set.frictions()[2] - 0.4).abs() < 1e-15);
    }
}
