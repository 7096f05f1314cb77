//! The one shape of the crate: an ellipse with semi-axes `a ≥ b ≥ 0`, of which a disc
//! (`a = b`) and a boundary segment (`b = 0`, half-length `a`) are the limiting cases.
//!
//! Invariants kept by construction ([`Ellipse::new`] and friends validate): `a > 0`,
//! `a ≥ b ≥ 0`, centre and angle finite. `angle` is the direction of the major axis
//! from +x (radians, counter-clockwise). The outline is parametrised by the eccentric
//! anomaly `t`: `p(t) = c + a·cos t·e1 + b·sin t·e2` with body axes
//! `e1 = (cos angle, sin angle)`, `e2 = (−sin angle, cos angle)`; increasing `t` runs
//! counter-clockwise. A segment's "inner side" is the `+e2` side (the left of its
//! direction `e1`), which is how a ring of segments encloses its interior.

use glam::DVec2;

use crate::GeometryError;

/// Which limiting case an [`Ellipse`] is.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, serde::Serialize, serde::Deserialize)]
pub enum ShapeKind {
    /// `a = b`: a disc of radius `a`.
    Disc,
    /// `a > b > 0`: a proper ellipse.
    Ellipse,
    /// `b = 0`: a straight segment of half-length `a`.
    Segment,
}

/// An ellipse, disc or segment in the plane. See the module docs for conventions.
#[derive(Clone, Copy, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct Ellipse {
    centre: DVec2,
    angle: f64,
    a: f64,
    b: f64,
}

fn check_finite(quantity: &'static str, value: f64) -> Result<(), GeometryError> {
    if value.is_finite() {
        Ok(())
    } else {
        Err(GeometryError::NonFinite { quantity, value })
    }
}

pub(crate) fn check_point(quantity: &'static str, p: DVec2) -> Result<(), GeometryError> {
    check_finite(quantity, p.x)?;
    check_finite(quantity, p.y)
}

impl Ellipse {
    /// An ellipse with centre `centre`, major-axis direction `angle` (radians from +x) and
    /// semi-axes `a ≥ b ≥ 0`, `a > 0`.
    ///
    /// # Errors
    /// [`GeometryError::InvalidAxes`] for axes out of range, [`GeometryError::NonFinite`]
    /// for a non-finite centre or angle.
    pub fn new(centre: DVec2, angle: f64, a: f64, b: f64) -> Result<Self, GeometryError> {
        check_point("ellipse centre", centre)?;
        check_finite("ellipse angle", angle)?;
        if !(a.is_finite() && b.is_finite() && a > 0.0 && b >= 0.0 && a >= b) {
            return Err(GeometryError::InvalidAxes { a, b });
        }
        Ok(Self {
            centre,
            angle,
            a,
            b,
        })
    }

    /// A disc of radius `radius > 0`.
    ///
    /// # Errors
    /// As [`Ellipse::new`]; a zero or negative radius is [`GeometryError::InvalidAxes`].
    pub fn disc(centre: DVec2, radius: f64) -> Result<Self, GeometryError> {
        Self::new(centre, 0.0, radius, radius)
    }

    /// The segment from `p0` to `p1` (its inner side is on the left of `p0 → p1`).
    ///
    /// # Errors
    /// [`GeometryError::DegenerateSegment`] when `p0 == p1`; non-finite points.
    pub fn segment(p0: DVec2, p1: DVec2) -> Result<Self, GeometryError> {
        check_point("segment end point", p0)?;
        check_point("segment end point", p1)?;
        let along = p1 - p0;
        let length = along.length();
        if length == 0.0 {
            return Err(GeometryError::DegenerateSegment { point: p0 });
        }
        Self::new(0.5 * (p0 + p1), along.y.atan2(along.x), 0.5 * length, 0.0)
    }

    /// Construct without validation, for hot loops that rebuild shapes from already
    /// validated arrays (a DEM's struct of arrays). The caller guarantees the invariants
    /// of [`Ellipse::new`]; they are checked in debug builds.
    #[inline]
    pub fn from_parts_unchecked(centre: DVec2, angle: f64, a: f64, b: f64) -> Self {
        debug_assert!(a > 0.0 && b >= 0.0 && a >= b, "axes a={a} b={b}");
        debug_assert!(centre.is_finite() && angle.is_finite());
        Self {
            centre,
            angle,
            a,
            b,
        }
    }

    /// The same shape moved to a new pose.
    #[inline]
    pub fn with_pose(self, centre: DVec2, angle: f64) -> Self {
        Self {
            centre,
            angle,
            ..self
        }
    }

    /// Centre (for a segment: its midpoint).
    #[inline]
    pub fn centre(&self) -> DVec2 {
        self.centre
    }
    /// Direction of the major axis, radians counter-clockwise from +x.
    #[inline]
    pub fn angle(&self) -> f64 {
        self.angle
    }
    /// Semi-major axis (a segment's half-length).
    #[inline]
    pub fn a(&self) -> f64 {
        self.a
    }
    /// Semi-minor axis (0 for a segment).
    #[inline]
    pub fn b(&self) -> f64 {
        self.b
    }

    /// Which limiting case this is.
    #[inline]
    pub fn kind(&self) -> ShapeKind {
        if self.b == 0.0 {
            ShapeKind::Segment
        } else if self.a == self.b {
            ShapeKind::Disc
        } else {
            ShapeKind::Ellipse
        }
    }

    /// `true` for `b = 0`.
    #[inline]
    pub fn is_segment(&self) -> bool {
        self.b == 0.0
    }

    /// Unit vector of the major axis, `e1 = (cos angle, sin angle)`.
    #[inline]
    pub fn major_axis(&self) -> DVec2 {
        crate::angle::unit_vector(self.angle)
    }

    /// Both body axes `(e1, e2)`, `e2 = e1` rotated by +90°.
    #[inline]
    pub fn axes(&self) -> (DVec2, DVec2) {
        let e1 = self.major_axis();
        (e1, e1.perp())
    }

    /// End points of a segment `(p0, p1) = c ∓ a·e1`. For a non-segment these are the
    /// ends of the major axis.
    #[inline]
    pub fn segment_end_points(&self) -> (DVec2, DVec2) {
        let half = self.a * self.major_axis();
        (self.centre - half, self.centre + half)
    }

    /// Area `π a b` (zero for a segment).
    #[inline]
    pub fn area(&self) -> f64 {
        std::f64::consts::PI * self.a * self.b
    }

    /// Mass `ρ π a b t` of a body of density `density` (kg/m³) and thickness `thickness` (m).
    #[inline]
    pub fn mass(&self, density: f64, thickness: f64) -> f64 {
        density * self.area() * thickness
    }

    /// Moment of inertia about the centre, `m (a² + b²)/4`, for mass `mass`.
    #[inline]
    pub fn inertia(&self, mass: f64) -> f64 {
        0.25 * mass * (self.a * self.a + self.b * self.b)
    }

    /// Radius of the smallest centred circle containing the shape (`a`).
    #[inline]
    pub fn bounding_radius(&self) -> f64 {
        self.a
    }

    /// A world vector expressed in the body frame `(e1, e2)`.
    #[inline]
    pub fn to_body_frame(&self, v: DVec2) -> DVec2 {
        let (e1, e2) = self.axes();
        DVec2::new(v.dot(e1), v.dot(e2))
    }

    /// A body-frame vector expressed in world axes.
    #[inline]
    pub fn from_body_frame(&self, v: DVec2) -> DVec2 {
        let (e1, e2) = self.axes();
        v.x * e1 + v.y * e2
    }

    /// `sqrt(nᵀ M n)` with `M = a² e1 e1ᵀ + b² e2 e2ᵀ`: the support function minus `n·c`,
    /// for a unit (or any) direction `n`.
    #[inline]
    pub fn support_extent(&self, n: DVec2) -> f64 {
        let local = self.to_body_frame(n);
        (self.a * self.a * local.x * local.x + self.b * self.b * local.y * local.y).sqrt()
    }

    /// Support function `h(n) = n·c + sqrt(a²(n·e1)² + b²(n·e2)²)` (SPEC §2): the largest
    /// value of `n·x` over the shape.
    #[inline]
    pub fn support_function(&self, n: DVec2) -> f64 {
        n.dot(self.centre) + self.support_extent(n)
    }

    /// The point of the shape farthest along `n` (`n` need not be unit; `n ≠ 0`).
    /// For a segment and `n ⟂ e1`, the midpoint.
    #[inline]
    pub fn support_point(&self, n: DVec2) -> DVec2 {
        let local = self.to_body_frame(n);
        let scaled = DVec2::new(self.a * self.a * local.x, self.b * self.b * local.y);
        let extent = (scaled.x * local.x + scaled.y * local.y).sqrt();
        if extent == 0.0 {
            return self.centre;
        }
        self.centre + self.from_body_frame(scaled / extent)
    }

    /// Outline point at eccentric anomaly `t`: `c + a cos t e1 + b sin t e2`.
    #[inline]
    pub fn outline_point(&self, t: f64) -> DVec2 {
        let (s, c) = t.sin_cos();
        self.centre + self.from_body_frame(DVec2::new(self.a * c, self.b * s))
    }

    /// Outward (non-unit) normal of the outline at anomaly `t`: `(b cos t) e1 + (a sin t) e2`.
    #[inline]
    pub fn outline_normal(&self, t: f64) -> DVec2 {
        let (s, c) = t.sin_cos();
        self.from_body_frame(DVec2::new(self.b * c, self.a * s))
    }

    /// Eccentric anomaly of point `p` (exact for points on the outline; for other points the
    /// anomaly of the outline point on the same ray in the unit-circle frame), in (−π, π].
    /// For a segment, the anomaly in [0, π] whose outline point projects onto `p`.
    #[inline]
    pub fn anomaly_of(&self, p: DVec2) -> f64 {
        let local = self.to_body_frame(p - self.centre);
        if self.b == 0.0 {
            return (local.x / self.a).clamp(-1.0, 1.0).acos();
        }
        (local.y / self.b).atan2(local.x / self.a)
    }

    /// Position of `p` along the major axis, `(p − c)·e1`; for a segment, from −a (at `p0`)
    /// to +a (at `p1`).
    #[inline]
    pub fn position_along(&self, p: DVec2) -> f64 {
        (p - self.centre).dot(self.major_axis())
    }

    /// Level function `(x/a)² + (y/b)² − 1` in body coordinates: negative strictly inside.
    /// For a segment it is not defined (returns +∞ off the segment and 0 on it is not
    /// attempted): segments contain no interior points.
    #[inline]
    pub fn level(&self, p: DVec2) -> f64 {
        if self.b == 0.0 {
            return f64::INFINITY;
        }
        let local = self.to_body_frame(p - self.centre);
        let (x, y) = (local.x / self.a, local.y / self.b);
        x * x + y * y - 1.0
    }

    /// `true` when `p` lies strictly inside the shape (never for a segment).
    #[inline]
    pub fn contains(&self, p: DVec2) -> bool {
        self.level(p) < 0.0
    }

    /// Map a world point into the unit-circle frame of this (non-segment) ellipse, in which
    /// the outline is the unit circle and areas are scaled by `1/(a b)`.
    #[inline]
    pub fn to_unit_frame(&self, p: DVec2) -> DVec2 {
        let local = self.to_body_frame(p - self.centre);
        DVec2::new(local.x / self.a, local.y / self.b)
    }

    /// Inverse of [`Ellipse::to_unit_frame`].
    #[inline]
    pub fn from_unit_frame(&self, q: DVec2) -> DVec2 {
        self.centre + self.from_body_frame(DVec2::new(q.x * self.a, q.y * self.b))
    }

    /// A closed polygon of `n` outline points at evenly spaced anomalies (counter-clockwise),
    /// for pictures and for polygon-based oracles in tests.
    pub fn polygonise(&self, n: usize) -> Vec<DVec2> {
        (0..n)
            .map(|k| self.outline_point(std::f64::consts::TAU * k as f64 / n as f64))
            .collect()
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use approx::assert_relative_eq;

    #[test]
    fn invalid_axes_are_rejected_with_the_values() {
        let err = Ellipse::new(DVec2::ZERO, 0.0, 1.0, 2.0).unwrap_err();
        assert_eq!(err, GeometryError::InvalidAxes { a: 1.0, b: 2.0 });
        assert!(err.to_string().contains("a = 1") && err.to_string().contains("b = 2"));
        assert!(Ellipse::new(DVec2::ZERO, 0.0, -1.0, -1.0).is_err());
        assert!(Ellipse::disc(DVec2::ZERO, 0.0).is_err());
        assert!(Ellipse::new(DVec2::ZERO, 0.0, f64::NAN, 0.5).is_err());
        assert!(matches!(
            Ellipse::new(DVec2::new(f64::NAN, 0.0), 0.0, 1.0, 0.5),
            Err(GeometryError::NonFinite { .. })
        ));
        assert!(matches!(
            Ellipse::segment(DVec2::ONE, DVec2::ONE),
            Err(GeometryError::DegenerateSegment { .. })
        ));
    }

    #[test]
    fn kinds_follow_the_axes() {
        assert_eq!(
            Ellipse::disc(DVec2::ZERO, 1.0).unwrap().kind(),
            ShapeKind::Disc
        );
        assert_eq!(
            Ellipse::new(DVec2::ZERO, 0.3, 2.0, 1.0).unwrap().kind(),
            ShapeKind::Ellipse
        );
        let s = Ellipse::segment(DVec2::ZERO, DVec2::new(0.0, 2.0)).unwrap();
        assert_eq!(s.kind(), ShapeKind::Segment);
        assert_relative_eq!(s.a(), 1.0);
        assert_relative_eq!(s.centre().y, 1.0);
        let (p0, p1) = s.segment_end_points();
        assert_relative_eq!(p0.distance(DVec2::ZERO), 0.0, epsilon = 1e-15);
        assert_relative_eq!(p1.distance(DVec2::new(0.0, 2.0)), 0.0, epsilon = 1e-15);
    }

    #[test]
    fn mass_and_inertia_of_a_uniform_ellipse() {
        let e = Ellipse::new(DVec2::ZERO, 1.0, 2.0, 0.5).unwrap();
        let m = e.mass(2650.0, 0.01);
        assert_relative_eq!(m, 2650.0 * std::f64::consts::PI * 1.0 * 0.01);
        // Disc: I = m r²/2.
        let d = Ellipse::disc(DVec2::ZERO, 0.3).unwrap();
        assert_relative_eq!(d.inertia(2.0), 2.0 * 0.09 / 2.0);
    }

    #[test]
    fn support_point_lies_on_the_outline_with_normal_along_the_direction() {
        let e = Ellipse::new(DVec2::new(1.0, -2.0), 0.7, 3.0, 1.2).unwrap();
        for k in 0..64 {
            let n = DVec2::from_angle(k as f64 * 0.1);
            let p = e.support_point(n);
            assert_relative_eq!(e.level(p), 0.0, epsilon = 1e-12);
            assert_relative_eq!(n.dot(p), e.support_function(n), epsilon = 1e-12);
            let t = e.anomaly_of(p);
            let normal = e.outline_normal(t).normalize();
            assert_relative_eq!(normal.dot(n), 1.0, epsilon = 1e-12);
        }
    }

    #[test]
    fn anomaly_round_trips_through_the_outline() {
        let e = Ellipse::new(DVec2::new(0.5, 0.5), -0.4, 2.0, 0.7).unwrap();
        for k in 0..50 {
            let t = -3.1 + k as f64 * 0.124;
            assert_relative_eq!(e.anomaly_of(e.outline_point(t)), t, epsilon = 1e-12);
        }
    }

    #[test]
    fn inside_test_matches_the_level_function() {
        let e = Ellipse::new(DVec2::ZERO, std::f64::consts::FRAC_PI_2, 2.0, 1.0).unwrap();
        assert!(e.contains(DVec2::new(0.0, 1.9)));
        assert!(!e.contains(DVec2::new(1.1, 0.0)));
        assert!(e.contains(DVec2::new(0.99, 0.0)));
        let s = Ellipse::segment(DVec2::ZERO, DVec2::X).unwrap();
        assert!(!s.contains(DVec2::new(0.5, 0.0)));
    }
}
