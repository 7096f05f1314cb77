//! Areas cut from an ellipse: sectors between two outline points, caps beyond a line,
//! regions beyond several lines (the corner at a covered ring vertex), and the lens two
//! bodies share.
//!
//! Every formula works in the body's unit-circle frame, where the ellipse is the unit
//! circle and areas scale by `a·b`; the eccentric anomaly is then the polar angle, so a
//! sector spanning anomalies `t1 → t2` has area `(ab/2)(t2 − t1)` for any unwrapped span.
//! A segment has no area: all of these are zero for it.

use std::f64::consts::{PI, TAU};

use glam::DVec2;

use crate::{Crossings, Ellipse};

/// Area of the elliptical sector between polar angles `theta1 → theta2` measured from the
/// major axis (counter-clockwise, any unwrapped span; negative when `theta2 < theta1`):
///
/// `A = (ab/2)[(θ2 − θ1) − atan2((b−a) sin 2θ2, (a+b) + (b−a) cos 2θ2)
///      + atan2((b−a) sin 2θ1, (a+b) + (b−a) cos 2θ1)]` (SPEC §2; replaces thesis eq 3.35,
/// which only holds on [0, π/2)).
pub fn sector_area_polar(a: f64, b: f64, theta1: f64, theta2: f64) -> f64 {
    let correction =
        |theta: f64| ((b - a) * (2.0 * theta).sin()).atan2((a + b) + (b - a) * (2.0 * theta).cos());
    0.5 * a * b * ((theta2 - theta1) - correction(theta2) + correction(theta1))
}

/// Area of the sector between eccentric anomalies `t1 → t2`, `(ab/2)(t2 − t1)`.
#[inline]
pub fn sector_area_anomaly(a: f64, b: f64, t1: f64, t2: f64) -> f64 {
    0.5 * a * b * (t2 - t1)
}

/// Clockwise sweep from anomaly `entry` to anomaly `exit`, in [0, 2π).
#[inline]
pub fn clockwise_sweep(entry: f64, exit: f64) -> f64 {
    let sweep = (entry - exit).rem_euclid(TAU);
    // rem_euclid can return TAU itself for tiny negative arguments.
    if sweep >= TAU { 0.0 } else { sweep }
}

impl Ellipse {
    /// Area of the sector swept clockwise about the centre from outline point `entry` to
    /// outline point `exit`, taken in [0, 2π) — the long way round when needed (a dangling
    /// body). Zero when the two points are the same point, and for a segment.
    pub fn clockwise_sector_area(&self, entry: DVec2, exit: DVec2) -> f64 {
        if entry == exit || self.is_segment() {
            return 0.0;
        }
        let sweep = clockwise_sweep(self.anomaly_of(entry), self.anomaly_of(exit));
        0.5 * self.a() * self.b() * sweep
    }

    /// Area of the part of the shape strictly to the right of the directed line through
    /// `point` along `direction` (for a ring segment with the interior on its left, the cap
    /// of a body poking outside the ring).
    pub fn cap_area(&self, point: DVec2, direction: DVec2) -> f64 {
        if self.is_segment() {
            return 0.0;
        }
        let p = self.to_unit_frame(point);
        let local = self.to_body_frame(direction);
        let d = DVec2::new(local.x / self.a(), local.y / self.b());
        // Right normal of the mapped line, and the origin's distance to it.
        let right = DVec2::new(d.y, -d.x).normalize();
        let h = p.dot(right);
        self.a() * self.b() * unit_disc_cap(h)
    }

    /// Area of the part of the shape to the right of every directed line `(point,
    /// direction)` given (an empty list gives the whole area). Used for the corner region
    /// of a body covering a ring vertex: the part beyond both segments' lines.
    pub fn area_right_of_lines(&self, lines: &[(DVec2, DVec2)]) -> f64 {
        if self.is_segment() {
            return 0.0;
        }
        // Clip a square enclosing the unit circle by each half-plane in the unit frame,
        // then intersect the convex polygon with the unit disc.
        let mut polygon = vec![
            DVec2::new(-2.0, -2.0),
            DVec2::new(2.0, -2.0),
            DVec2::new(2.0, 2.0),
            DVec2::new(-2.0, 2.0),
        ];
        for &(point, direction) in lines {
            let p = self.to_unit_frame(point);
            let local = self.to_body_frame(direction);
            let d = DVec2::new(local.x / self.a(), local.y / self.b());
            polygon = clip_right_of(&polygon, p, d);
            if polygon.is_empty() {
                return 0.0;
            }
        }
        self.a() * self.b() * unit_disc_polygon_area(&polygon)
    }
}

/// Area of the unit disc beyond a line at signed distance `h` from the centre:
/// `acos h − h √(1 − h²)`, 0 for `h ≥ 1`, π for `h ≤ −1`.
#[inline]
pub fn unit_disc_cap(h: f64) -> f64 {
    if h >= 1.0 {
        0.0
    } else if h <= -1.0 {
        PI
    } else {
        h.acos() - h * ((1.0 - h) * (1.0 + h)).sqrt()
    }
}

/// Sutherland–Hodgman clip of a convex polygon to the right of the line `p + s·d`.
fn clip_right_of(polygon: &[DVec2], p: DVec2, d: DVec2) -> Vec<DVec2> {
    let side = |x: DVec2| d.perp_dot(x - p); // > 0 left, < 0 right
    let mut out = Vec::with_capacity(polygon.len() + 1);
    for k in 0..polygon.len() {
        let current = polygon[k];
        let next = polygon[(k + 1) % polygon.len()];
        let (sc, sn) = (side(current), side(next));
        if sc <= 0.0 {
            out.push(current);
        }
        if (sc < 0.0 && sn > 0.0) || (sc > 0.0 && sn < 0.0) {
            out.push(current + (next - current) * (sc / (sc - sn)));
        }
    }
    out
}

/// Area of the unit disc intersected with a simple counter-clockwise polygon, as the sum of
/// the signed areas of the disc ∩ triangle (origin, v_k, v_{k+1}).
pub fn unit_disc_polygon_area(polygon: &[DVec2]) -> f64 {
    let mut total = 0.0;
    for k in 0..polygon.len() {
        total += unit_disc_triangle_area(polygon[k], polygon[(k + 1) % polygon.len()]);
    }
    total
}

/// Signed area of the unit disc ∩ triangle (origin, p, q).
fn unit_disc_triangle_area(p: DVec2, q: DVec2) -> f64 {
    let sector = |u: DVec2, v: DVec2| 0.5 * u.perp_dot(v).atan2(u.dot(v));
    let triangle = |u: DVec2, v: DVec2| 0.5 * u.perp_dot(v);
    let d = q - p;
    let (aa, bb, cc) = (d.length_squared(), p.dot(d), p.length_squared() - 1.0);
    if aa == 0.0 {
        return 0.0;
    }
    let discriminant = bb * bb - aa * cc;
    let p_inside = cc <= 0.0;
    let q_inside = q.length_squared() <= 1.0;
    if discriminant <= 0.0 {
        // The line misses the circle: the whole edge is outside.
        return sector(p, q);
    }
    let root = discriminant.sqrt();
    let s1 = ((-bb - root) / aa).clamp(0.0, 1.0);
    let s2 = ((-bb + root) / aa).clamp(0.0, 1.0);
    let (x1, x2) = (p + s1 * d, p + s2 * d);
    match (p_inside, q_inside) {
        (true, true) => triangle(p, q),
        (true, false) => triangle(p, x2) + sector(x2, q),
        (false, true) => sector(p, x1) + triangle(x1, q),
        (false, false) => {
            if s1 < s2 {
                sector(p, x1) + triangle(x1, x2) + sector(x2, q)
            } else {
                sector(p, q)
            }
        }
    }
}

/// Area of the lens two overlapping solid bodies share, from their outline crossings:
/// the sum of the two "circular segments" cut off by the chord, each `(ab/2)(Δt − sin Δt)`
/// in its body's anomaly. Zero if either is a segment; `None` if they do not cross.
pub fn lens_area(a: &Ellipse, b: &Ellipse) -> Option<f64> {
    if a.is_segment() || b.is_segment() {
        return Some(0.0);
    }
    let x: Crossings = crate::crossings(a, b)?;
    let segment = |e: &Ellipse, from: DVec2, to: DVec2| {
        let span = (e.anomaly_of(to) - e.anomaly_of(from)).rem_euclid(TAU);
        0.5 * e.a() * e.b() * (span - span.sin())
    };
    // A's arc inside B runs counter-clockwise from X(B→A) to X(A→B); B's the other way.
    Some(segment(a, x.b_to_a, x.a_to_b) + segment(b, x.a_to_b, x.b_to_a))
}

#[cfg(test)]
mod tests {
    use super::*;
    use approx::assert_relative_eq;

    #[test]
    fn polar_and_anomaly_sectors_agree_and_sum_to_the_full_area() {
        let (a, b) = (2.0, 0.7);
        let mut total = 0.0;
        let n = 37;
        for k in 0..n {
            let (t1, t2) = (TAU * k as f64 / n as f64, TAU * (k + 1) as f64 / n as f64);
            total += sector_area_polar(a, b, t1, t2);
        }
        assert_relative_eq!(total, PI * a * b, max_relative = 1e-14);
        // Polar angle θ ↔ anomaly t: tan θ = (b/a) tan t.
        for k in 0..20 {
            let t = -3.0 + 0.3 * k as f64;
            let theta = (b * t.sin()).atan2(a * t.cos());
            let unwrapped = theta + TAU * ((t - theta) / TAU).round();
            assert_relative_eq!(
                sector_area_polar(a, b, 0.0, unwrapped),
                sector_area_anomaly(a, b, 0.0, t),
                epsilon = 1e-12
            );
        }
    }

    #[test]
    fn clockwise_sector_takes_the_long_way_round_when_asked() {
        let e = Ellipse::new(DVec2::new(1.0, 1.0), 0.4, 1.5, 1.0).unwrap();
        let p = e.outline_point(0.3);
        let q = e.outline_point(0.5);
        let short = e.clockwise_sector_area(q, p);
        let long = e.clockwise_sector_area(p, q);
        assert_relative_eq!(short, 0.5 * 1.5 * 0.2, max_relative = 1e-12);
        assert_relative_eq!(short + long, e.area(), max_relative = 1e-14);
        assert_eq!(e.clockwise_sector_area(p, p), 0.0);
    }

    #[test]
    fn cap_of_a_disc_matches_the_circular_segment() {
        let disc = Ellipse::disc(DVec2::ZERO, 2.0).unwrap();
        // Line y = -1 along +x: the right side is below it.
        let cap = disc.cap_area(DVec2::new(0.0, -1.0), DVec2::X);
        let h: f64 = 0.5;
        assert_relative_eq!(
            cap,
            4.0 * (h.acos() - h * (1.0 - h * h).sqrt()),
            max_relative = 1e-14
        );
        // Reversed direction: the complement.
        let other = disc.cap_area(DVec2::new(0.0, -1.0), -DVec2::X);
        assert_relative_eq!(cap + other, disc.area(), max_relative = 1e-14);
    }

    #[test]
    fn region_beyond_two_perpendicular_lines_through_the_centre_is_a_quarter() {
        let e = Ellipse::new(DVec2::new(0.2, 0.1), 0.3, 1.2, 0.5).unwrap();
        let (e1, e2) = e.axes();
        let quarter = e.area_right_of_lines(&[(e.centre(), e1), (e.centre(), -e2)]);
        // Right of +e1 is the −e2 half; right of −e2 is the −e1 half → third quadrant.
        assert_relative_eq!(quarter, e.area() / 4.0, max_relative = 1e-13);
        let half = e.area_right_of_lines(&[(e.centre(), e1)]);
        assert_relative_eq!(half, e.area() / 2.0, max_relative = 1e-13);
        let single = e.area_right_of_lines(&[(e.centre() + 0.3 * e2, e1)]);
        assert_relative_eq!(
            single,
            e.cap_area(e.centre() + 0.3 * e2, e1),
            max_relative = 1e-12
        );
    }

    #[test]
    fn lens_of_two_discs_matches_the_closed_form() {
        let (r1, r2, d) = (1.0_f64, 0.8_f64, 1.5_f64);
        let a = Ellipse::disc(DVec2::ZERO, r1).unwrap();
        let b = Ellipse::disc(DVec2::new(d, 0.0), r2).unwrap();
        let expected = r1 * r1 * ((d * d + r1 * r1 - r2 * r2) / (2.0 * d * r1)).acos()
            + r2 * r2 * ((d * d + r2 * r2 - r1 * r1) / (2.0 * d * r2)).acos()
            - 0.5 * ((-d + r1 + r2) * (d + r1 - r2) * (d - r1 + r2) * (d + r1 + r2)).sqrt();
        assert_relative_eq!(lens_area(&a, &b).unwrap(), expected, max_relative = 1e-13);
    }
}
