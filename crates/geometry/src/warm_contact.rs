//! Warm-started common-normal contact of two solid bodies without trigonometry, for
//! explicit DEM loops where the normal of the last step is an excellent first guess; and
//! the contact of a solid body with a segment by the same candidates as
//! [`crate::contact`], skipping those that provably lose ([`segment_contact`]).
//!
//! The problem is the one of [`crate::contact`] (SPEC §2): minimise
//! `g(u) = s_A(u) + s_B(u) − d·u` over unit vectors `u`, with `s(u) = sqrt(uᵀ M u)` and
//! `M = a² e1 e1ᵀ + b² e2 e2ᵀ` the body's [`SupportForm`]. Here the unknown is the unit
//! normal itself: each Newton step `δ = −g'/g''` (derivatives along the rotation of `u`)
//! moves `u` to `normalize(u + δ u⊥)`, a rotation by `atan δ` — the same Newton direction,
//! with an `O(δ³)` change of step that keeps the convergence quadratic. No `sin`, `cos` or
//! `atan2` is evaluated, and the forms are computed once per body and step by the caller.
//!
//! The routine trusts only the regime it is built for: a positive curvature `g'' > 0` and
//! steps below [`MAX_WARM_STEP`]. Outside it (no previous normal, a large rotation since
//! the last call) it returns `None`, and the caller uses the safeguarded [`crate::contact`].
//! Results agree with [`crate::contact`] to rounding at a tight tolerance, and within
//! 1e-10 at the DEM tolerance 1e-6 (both tested).

use glam::DVec2;

use crate::Ellipse;

/// The quadratic form `M = a² e1 e1ᵀ + b² e2 e2ᵀ` of a body's support function
/// `h(n) = n·c + sqrt(nᵀ M n)`, as its three distinct entries.
#[derive(Clone, Copy, Debug, Default, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct SupportForm {
    xx: f64,
    xy: f64,
    yy: f64,
}

impl SupportForm {
    /// The form of a body with major-axis angle `angle` and semi-axes `a`, `b`.
    #[inline]
    pub fn new(angle: f64, a: f64, b: f64) -> Self {
        let (a2, b2) = (a * a, b * b);
        if a == b {
            return Self {
                xx: a2,
                xy: 0.0,
                yy: a2,
            };
        }
        let (s, c) = angle.sin_cos();
        Self {
            xx: a2 * c * c + b2 * s * s,
            xy: (a2 - b2) * c * s,
            yy: a2 * s * s + b2 * c * c,
        }
    }

    /// The form of a body whose major axis is the unit vector `axis` = (cos θ, sin θ),
    /// semi-axes `a`, `b`: no trigonometry, for callers that track the axis directly.
    #[inline]
    pub fn from_axis(axis: DVec2, a: f64, b: f64) -> Self {
        let (a2, b2) = (a * a, b * b);
        let (c, s) = (axis.x, axis.y);
        Self {
            xx: a2 * c * c + b2 * s * s,
            xy: (a2 - b2) * c * s,
            yy: a2 * s * s + b2 * c * c,
        }
    }

    /// The form of `shape`.
    #[inline]
    pub fn of(shape: &Ellipse) -> Self {
        Self::new(shape.angle(), shape.a(), shape.b())
    }

    /// `M v`.
    #[inline]
    pub fn apply(&self, v: DVec2) -> DVec2 {
        DVec2::new(self.xx * v.x + self.xy * v.y, self.xy * v.x + self.yy * v.y)
    }

    /// The inverse form `M⁻¹ = R diag(1/a², 1/b²) Rᵀ`: `(x − c)ᵀ M⁻¹ (x − c)` is the
    /// level `(x/a)² + (y/b)²` of a point in the body frame. Needs `b > 0`.
    #[inline]
    pub fn inverse(&self) -> Self {
        let det = self.xx * self.yy - self.xy * self.xy;
        Self {
            xx: self.yy / det,
            xy: -self.xy / det,
            yy: self.xx / det,
        }
    }

    /// `sqrt(uᵀ M u)`: the support function minus `u·c`.
    #[inline]
    pub fn extent(&self, u: DVec2) -> f64 {
        self.apply(u).dot(u).sqrt()
    }
}

/// Largest Newton step (rad) the warm routine accepts before handing over to the
/// safeguarded solver.
pub const MAX_WARM_STEP: f64 = 0.05;

/// Result of [`warm_contact`]: the common normal and the two support points.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct WarmContact {
    /// Unit normal from A to B.
    pub normal: DVec2,
    /// Overlap δ (negative: minus the gap).
    pub overlap: f64,
    /// A's support point along the normal.
    pub support_a: DVec2,
    /// B's support point along minus the normal.
    pub support_b: DVec2,
}

impl WarmContact {
    /// Contact point: the midpoint of the two support points (as [`crate::Contact`]).
    #[inline]
    pub fn point(&self) -> DVec2 {
        0.5 * (self.support_a + self.support_b)
    }
}

/// Common-normal contact of solid bodies A (centre `centre_a`, form `form_a`) and B, by
/// Newton on the unit normal from `previous_normal` (unit, A → B), iterated until the
/// Newton step is below `tolerance` (rad). The last, sub-tolerance step is applied to
/// second order — overlap `g + g'δ/2`, normal and support points moved along their
/// derivatives — so the result is within `O(tolerance²)` of the exact minimiser. A DEM loop
/// passes about 1e-6: one evaluation per step when the normal turns by less than that,
/// two otherwise, with errors near 1e-12. `None` when the warm start is not trustworthy
/// (`g'' ≤ 0` or a step above [`MAX_WARM_STEP`]); then use [`crate::contact`]. Both bodies
/// must be solid (`b > 0`): a segment's support function has a kink.
#[inline]
pub fn warm_contact(
    centre_a: DVec2,
    form_a: &SupportForm,
    centre_b: DVec2,
    form_b: &SupportForm,
    previous_normal: DVec2,
    tolerance: f64,
) -> Option<WarmContact> {
    let separation = centre_b - centre_a;
    let mut u = previous_normal;
    for _ in 0..8 {
        let across = u.perp();
        let (ma, mb) = (form_a.apply(u), form_b.apply(u));
        let (ma_across, mb_across) = (form_a.apply(across), form_b.apply(across));
        let (qa, qb) = (ma.dot(u), mb.dot(u));
        let (sa, sb) = (qa.sqrt(), qb.sqrt());
        let (ia, ib) = (1.0 / sa, 1.0 / sb);
        let (qa1, qb1) = (ma.dot(across), mb.dot(across));
        let (qa2, qb2) = (ma_across.dot(across), mb_across.dot(across));
        let (sa1, sb1) = (qa1 * ia, qb1 * ib);
        let g = sa + sb - separation.dot(u);
        let g1 = sa1 + sb1 - separation.dot(across);
        let g2 =
            (qa2 - qa) * ia - sa1 * sa1 * ia + (qb2 - qb) * ib - sb1 * sb1 * ib + separation.dot(u);
        if g2.is_nan() || g2 <= 0.0 {
            return None;
        }
        let step = -g1 / g2;
        if step.abs() > MAX_WARM_STEP {
            return None;
        }
        if step.abs() < tolerance {
            // d/dφ (M u / s) = (M u⊥ − M u · q1/q) / s.
            let turn_a = (ma_across - ma * (qa1 / qa)) * ia;
            let turn_b = (mb_across - mb * (qb1 / qb)) * ib;
            return Some(WarmContact {
                // |u + δ u⊥| = 1 + δ²/2 + O(δ⁴): rescale without a square root.
                normal: (u + step * across) * (1.0 - 0.5 * step * step),
                overlap: g + 0.5 * g1 * step,
                support_a: centre_a + ma * ia + step * turn_a,
                support_b: centre_b - mb * ib - step * turn_b,
            });
        }
        // |u + δ u⊥| = sqrt(1 + δ²): a series for small steps saves the square root.
        u = if step.abs() < 1e-3 {
            (u + step * across) * (1.0 - 0.5 * step * step)
        } else {
            (u + step * across).normalize()
        };
    }
    None
}

/// Contact of a solid body A (centre `centre`, form `form`, semi-minor axis `b > 0`) with a
/// segment B running from `start` along the unit `direction` for `2 · half_length` (inner
/// side on the left), by the candidates of [`crate::contact`] — the two face normals and
/// the common normal of each end vertex with the body — without trigonometry:
/// - the face candidates are closed forms;
/// - a vertex candidate is skipped when it provably loses: the face is valid (the body's
///   deepest point towards the line projects onto the segment) and the vertex lies outside
///   the body by more than the face overlap. In the configuration space of the body's
///   centre, the obstacle is the segment swept by the body, a convex set whose flat sides
///   come from the face and whose caps lie on the outlines centred at the vertices; a
///   cap is then farther from the centre than the flat side. The vertex's gap is bounded
///   below by `b (√L − 1)`, `L` its level in the body's unit-circle frame;
/// - otherwise the vertex problem `min_n s(n) − (p − c)·n` is solved by Newton on the
///   unit normal from the gradient direction `M⁻¹ (p − c)` of the body's level function
///   at the vertex (exact for a vertex on the outline).
///
/// The candidate with the smallest true `g(n) = s(n) + a|n·e| − (m − c)·n` wins, so the
/// result is that of [`crate::contact`] (tested to 1e-12). `None` when a vertex problem
/// leaves the Newton regime; then use [`crate::contact`].
#[inline]
pub fn segment_contact(
    centre: DVec2,
    form: &SupportForm,
    b: f64,
    start: DVec2,
    direction: DVec2,
    half_length: f64,
) -> Option<WarmContact> {
    let middle = start + half_length * direction;
    let offset = middle - centre;
    let true_g = |n: DVec2| form.extent(n) + half_length * n.dot(direction).abs() - offset.dot(n);
    let inner = direction.perp();
    // Face with the body on the inner side: n = −ν, closed form.
    let reach = form.apply(inner);
    let extent = reach.dot(inner).sqrt();
    let deepest = centre - reach / extent;
    let face_valid = (deepest - middle).dot(direction).abs() <= half_length;
    let face_g = extent + offset.dot(inner);
    let mut best_normal = -inner;
    let mut best_g = face_g;
    let mut best_vertex = None;
    let outer_g = true_g(inner);
    if outer_g < best_g {
        best_normal = inner;
        best_g = outer_g;
    }
    let inverse = form.inverse();
    for vertex in [start, start + 2.0 * half_length * direction] {
        let local = vertex - centre;
        let gradient = inverse.apply(local);
        let level = gradient.dot(local);
        if face_valid && level > 1.0 && face_g <= b * (level.sqrt() - 1.0) {
            continue;
        }
        let n = vertex_normal(form, local, gradient.normalize())?;
        let g = true_g(n);
        if g < best_g {
            (best_normal, best_g, best_vertex) = (n, g, Some(vertex));
        }
    }
    let reach = form.apply(best_normal);
    let support_a = centre + reach / reach.dot(best_normal).sqrt();
    Some(WarmContact {
        normal: best_normal,
        overlap: best_g,
        support_a,
        support_b: best_vertex.unwrap_or(support_a - best_g * best_normal),
    })
}

/// Common normal (body → point) of a solid body and the point at `separation` from its
/// centre: the minimiser of `g(n) = s(n) − separation·n`, by the trigonometry-free Newton
/// of [`warm_contact`] from the unit `start`, safeguarded: steps are capped at 0.5 rad, and
/// where `g'' ≤ 0` (far from the minimum) a fixed 0.25 rad descent step is taken.
#[inline]
fn vertex_normal(form: &SupportForm, separation: DVec2, start: DVec2) -> Option<DVec2> {
    let mut n = start;
    for _ in 0..40 {
        let across = n.perp();
        let m = form.apply(n);
        let q = m.dot(n);
        let inverse = 1.0 / q.sqrt();
        let q1 = m.dot(across);
        let q2 = form.apply(across).dot(across);
        let s1 = q1 * inverse;
        let g1 = s1 - separation.dot(across);
        let g2 = (q2 - q) * inverse - s1 * s1 * inverse + separation.dot(n);
        if g2.is_nan() || g1.is_nan() {
            return None;
        }
        let step = if g2 > 0.0 {
            (-g1 / g2).clamp(-0.5, 0.5)
        } else {
            -0.25 * g1.signum()
        };
        n = (n + step * across).normalize();
        if g2 > 0.0 && step.abs() < 1e-12 {
            return Some(n);
        }
    }
    None
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::contact;

    fn pair(k: u32) -> (Ellipse, Ellipse) {
        // A deterministic spread of shapes, orientations, overlaps and gaps.
        let t = k as f64;
        let a = Ellipse::new(
            DVec2::new(0.1 * (t * 0.7).sin(), 0.2 * (t * 1.3).cos()),
            t * 0.37,
            1.0 + 0.8 * (t * 0.11).sin().abs(),
            0.6 + 0.3 * (t * 0.23).cos().abs(),
        )
        .unwrap();
        let b_axes = (
            1.2 + 0.5 * (t * 0.17).cos().abs(),
            0.5 + 0.4 * (t * 0.29).sin().abs(),
        );
        let (a_b, b_b) = if b_axes.0 >= b_axes.1 {
            b_axes
        } else {
            (b_axes.1, b_axes.0)
        };
        let direction = DVec2::from_angle(t * 0.91);
        let reach = a.support_extent(direction) + (a_b * a_b * 0.5 + b_b * b_b * 0.5).sqrt();
        let distance = reach * (0.85 + 0.25 * (t * 0.53).sin());
        let b = Ellipse::new(a.centre() + distance * direction, t * 0.61, a_b, b_b).unwrap();
        (a, b)
    }

    #[test]
    fn warm_newton_agrees_with_the_safeguarded_solver() {
        let mut checked = 0;
        for k in 0..400 {
            let (a, b) = pair(k);
            let reference = contact(&a, &b, None).unwrap();
            // Warm start from a normal turned by up to 0.02 rad, as after a DEM step.
            let turn = 0.02 * ((k as f64) * 0.77).sin();
            let start = DVec2::from_angle(reference.normal_angle + turn);
            let scale = a.a() + b.a();
            // A tight tolerance reproduces the safeguarded solver to rounding; the DEM
            // tolerance 1e-6 stays within 1e-10 thanks to the second-order last step.
            for (tolerance, normal_error, point_error) in
                [(1e-12, 1e-11, 1e-11), (1e-6, 1e-10, 1e-10)]
            {
                let warm = warm_contact(
                    a.centre(),
                    &SupportForm::of(&a),
                    b.centre(),
                    &SupportForm::of(&b),
                    start,
                    tolerance,
                )
                .expect("a small rotation is within the warm regime");
                assert!(
                    (warm.overlap - reference.overlap).abs() < 1e-12 * scale,
                    "{k}"
                );
                assert!(
                    (warm.normal - reference.normal).length() < normal_error,
                    "{k}"
                );
                assert!(
                    (warm.point() - reference.point).length() < point_error * scale,
                    "{k}"
                );
            }
            checked += 1;
        }
        assert_eq!(checked, 400);
    }

    #[test]
    fn a_form_from_the_axis_vector_equals_the_form_from_the_angle() {
        for k in 0..50 {
            let angle = -3.0 + 0.13 * k as f64;
            let from_angle = SupportForm::new(angle, 2.0, 0.7);
            let from_axis = SupportForm::from_axis(DVec2::from_angle(angle), 2.0, 0.7);
            for (x, y) in [
                (from_angle.xx, from_axis.xx),
                (from_angle.xy, from_axis.xy),
                (from_angle.yy, from_axis.yy),
            ] {
                assert!((x - y).abs() < 1e-14, "{k}");
            }
        }
    }

    #[test]
    fn segment_contacts_agree_with_the_general_routine() {
        for k in 0..400 {
            let t = k as f64;
            let p0 = DVec2::new(0.3 * t.sin(), -0.2 * t.cos());
            let direction = DVec2::from_angle(t * 0.7);
            let half_length = 0.3 + 0.6 * (t * 0.3).sin().abs();
            let segment = Ellipse::segment(p0, p0 + 2.0 * half_length * direction).unwrap();
            let (a, b) = if k % 3 == 0 {
                (0.4, 0.4) // discs too
            } else {
                (
                    0.4 + 0.2 * (t * 0.9).cos().abs(),
                    0.2 + 0.1 * (t * 0.4).sin().abs(),
                )
            };
            // Along the segment and past both ends; small overlaps and gaps, as in a DEM.
            let along = half_length * (1.6 * (t * 1.1).sin());
            let body = Ellipse::new(DVec2::ZERO, t * 0.37, a, b).unwrap();
            let reach = body.support_extent(direction.perp());
            let height = reach * (0.97 + 0.06 * (t * 0.6).cos());
            let centre = p0 + (half_length + along) * direction + height * direction.perp();
            let body = body.with_pose(centre, t * 0.37);
            let reference = contact(&body, &segment, None).unwrap();
            let warm = segment_contact(
                centre,
                &SupportForm::of(&body),
                body.b(),
                p0,
                direction,
                half_length,
            )
            .expect("Newton regime");
            assert!((warm.overlap - reference.overlap).abs() < 1e-12, "{k}");
            assert!(
                (warm.normal - reference.normal).length() < 1e-9,
                "{k}: {warm:?} {reference:?}"
            );
            assert!((warm.point() - reference.point).length() < 1e-9, "{k}");
        }
    }

    #[test]
    fn discs_give_the_closed_form_and_large_turns_are_refused() {
        let a = Ellipse::disc(DVec2::ZERO, 1.0).unwrap();
        let b = Ellipse::disc(DVec2::new(1.5, 0.5), 0.7).unwrap();
        let d = b.centre() - a.centre();
        let warm = warm_contact(
            a.centre(),
            &SupportForm::of(&a),
            b.centre(),
            &SupportForm::of(&b),
            DVec2::from_angle(d.y.atan2(d.x) + 0.01),
            1e-12,
        )
        .unwrap();
        assert!((warm.overlap - (1.7 - d.length())).abs() < 1e-14);
        assert!((warm.normal - d.normalize()).length() < 1e-12);
        // A normal a quarter turn off is outside the warm regime.
        let refused = warm_contact(
            a.centre(),
            &SupportForm::of(&a),
            b.centre(),
            &SupportForm::of(&b),
            d.normalize().perp(),
            1e-12,
        );
        assert!(refused.is_none());
    }
}
