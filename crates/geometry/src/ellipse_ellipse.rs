//! Ellipse–ellipse (and disc–ellipse) pairs: the common normal by safeguarded Newton on
//! the 1-D function `g(φ)` of SPEC §2, and the outline crossings by bracketed root finding
//! on a degree-2 trigonometric polynomial.
//!
//! Why this form: `g` is smooth for solid bodies, so Newton converges quadratically and a
//! warm start from the previous step's angle needs 1–2 iterations. The crossings are found
//! from the deepest point of A's outline inside B outwards, so the two roots, which are only
//! ~√δ apart for tiny overlaps, stay simple and well separated — unlike the textbook quartic.

use glam::DVec2;

use crate::{Contact, Crossings, Ellipse, angle};

/// The quadratic form `M = a² e1 e1ᵀ + b² e2 e2ᵀ` of a body, as `(m_xx, m_xy, m_yy)`.
#[derive(Clone, Copy, Debug)]
pub(crate) struct ShapeForm {
    xx: f64,
    xy: f64,
    yy: f64,
}

impl ShapeForm {
    #[inline]
    pub(crate) fn of(e: &Ellipse) -> Self {
        let (a2, b2) = (e.a() * e.a(), e.b() * e.b());
        if a2 == b2 {
            // A disc: M = r² I in every orientation, no trigonometry needed.
            return Self {
                xx: a2,
                xy: 0.0,
                yy: a2,
            };
        }
        let DVec2 { x: c, y: s } = angle::unit_vector(e.angle());
        Self {
            xx: a2 * c * c + b2 * s * s,
            xy: (a2 - b2) * c * s,
            yy: a2 * s * s + b2 * c * c,
        }
    }

    #[inline]
    fn apply(&self, v: DVec2) -> DVec2 {
        DVec2::new(self.xx * v.x + self.xy * v.y, self.xy * v.x + self.yy * v.y)
    }

    /// `sqrt(uᵀ M u)`: the support function minus `u·c`.
    #[inline]
    pub(crate) fn extent(&self, u: DVec2) -> f64 {
        self.apply(u).dot(u).sqrt()
    }

    /// `s(φ) = sqrt(uᵀ M u)`, its first two derivatives with respect to φ, and the pieces
    /// the support point needs; `du = u'` is `u` turned by +90°.
    #[inline]
    fn extent_derivatives(&self, u: DVec2, du: DVec2) -> Extent {
        let mu = self.apply(u);
        let mdu = self.apply(du);
        let q = mu.dot(u);
        let q1 = mu.dot(du);
        let q2 = mdu.dot(du);
        let s = q.sqrt();
        let inv = 1.0 / s;
        let s1 = q1 * inv;
        let s2 = (q2 - q) * inv - s1 * s1 * inv;
        Extent {
            mu,
            mdu,
            inv,
            s,
            s1,
            s2,
        }
    }

    /// Support point offset from the centre along `u`: `M u / sqrt(uᵀ M u)`.
    #[inline]
    pub(crate) fn support_offset(&self, u: DVec2) -> DVec2 {
        let mu = self.apply(u);
        mu * mu.dot(u).sqrt().recip()
    }
}

/// One body's extent `s = sqrt(uᵀ M u)` at a direction, with `s'`, `s''`, `M u`, `M u'`
/// and `1/s`.
#[derive(Clone, Copy, Debug, Default)]
struct Extent {
    mu: DVec2,
    mdu: DVec2,
    inv: f64,
    s: f64,
    s1: f64,
    s2: f64,
}

impl Extent {
    /// Support offset `M u(φ + step)/s(φ + step)` to first order in `step`, from
    /// `d(Mu/s)/dφ = M u'/s − M u s'/s²`; the neglected term is `O(a·step²)`.
    #[inline]
    fn support_offset_after(&self, step: f64) -> DVec2 {
        (self.mu + step * (self.mdu - self.mu * (self.s1 * self.inv))) * self.inv
    }
}

/// `g(φ)` and its first two derivatives for a pair; `a_form = None` is a point at A's centre.
#[derive(Clone, Copy, Debug)]
pub(crate) struct CommonNormal {
    a_form: Option<ShapeForm>,
    b_form: ShapeForm,
    separation: DVec2,
}

/// The minimiser of `g`: angle, unit normal `u(φ)`, the minimum `g(φ)` and both support
/// points' offsets from their centres (A's along `u`, B's along `−u`, as `+M u/s`).
#[derive(Clone, Copy, Debug)]
pub(crate) struct Minimum {
    /// Normal angle, wrapped to (−π, π].
    pub(crate) phi: f64,
    /// Unit normal `(cos φ, sin φ)`.
    pub(crate) normal: DVec2,
    /// `g(φ)`: the overlap (negative: minus the gap).
    pub(crate) value: f64,
    /// `M_A u / s_A` (zero when A is a point).
    pub(crate) offset_a: DVec2,
    /// `M_B u / s_B`: B's support point along `−u` is `c_B −` this.
    pub(crate) offset_b: DVec2,
}

impl CommonNormal {
    pub(crate) fn new(a_form: Option<ShapeForm>, b_form: ShapeForm, separation: DVec2) -> Self {
        Self {
            a_form,
            b_form,
            separation,
        }
    }

    /// `(g, g', g'')` at the direction `u = (cos φ, sin φ)`, with both bodies' extents.
    #[inline]
    fn eval(&self, u: DVec2) -> (f64, f64, f64, Extent, Extent) {
        let du = u.perp();
        let b = self.b_form.extent_derivatives(u, du);
        let a = match &self.a_form {
            Some(form) => form.extent_derivatives(u, du),
            None => Extent::default(),
        };
        (
            a.s + b.s - self.separation.dot(u),
            a.s1 + b.s1 - self.separation.dot(du),
            a.s2 + b.s2 + self.separation.dot(u),
            a,
            b,
        )
    }

    #[inline]
    fn value(&self, u: DVec2) -> f64 {
        let sa = self.a_form.map_or(0.0, |f| f.extent(u));
        sa + self.b_form.extent(u) - self.separation.dot(u)
    }

    /// Minimiser of `g`, from `hint` (Newton only) or, without one, from the best of a
    /// 16-direction scan that includes the centre-to-centre direction.
    pub(crate) fn minimise(&self, hint: Option<f64>) -> Minimum {
        let (phi, u) = match hint {
            Some(phi) if phi.is_finite() => (phi, angle::unit_vector(phi)),
            _ => self.scan(),
        };
        self.newton(phi, u)
    }

    /// Best of the sixteen directions `k·π/8` from the centre-to-centre direction.
    fn scan(&self) -> (f64, DVec2) {
        let distance = self.separation.length();
        let (base_phi, base) = if distance > 0.0 {
            (
                angle::atan2(self.separation.y, self.separation.x),
                self.separation / distance,
            )
        } else {
            (0.0, DVec2::X)
        };
        let mut best = (0, base, self.value(base));
        for (k, turn) in angle::SCAN_DIRECTIONS.iter().enumerate().skip(1) {
            let u = turn.rotate(base);
            let g = self.value(u);
            if g < best.2 {
                best = (k, u, g);
            }
        }
        (
            base_phi + std::f64::consts::FRAC_PI_8 * best.0 as f64,
            best.1,
        )
    }

    /// Safeguarded Newton on φ, carrying the unit vector `u(φ)` along: each step turns `u`
    /// by a polynomial rotation instead of re-evaluating `sin_cos`. Newton steps where
    /// `g'' > 0`, a fixed descent step otherwise; each step at most 0.5 rad and halved
    /// until `g` does not increase. Stops once a Newton step is below 1e-8 rad: after it
    /// the angle is converged to ~1e-16 (quadratic convergence) and `g` follows from the
    /// local quadratic model `g + g'·s/2`, exact to third order in the step.
    fn newton(&self, mut phi: f64, mut u: DVec2) -> Minimum {
        const MAX_ITERATIONS: usize = 60;
        const CONVERGED_STEP: f64 = 1e-8;
        const LARGE_STEP: f64 = 1e-3;
        for _ in 0..MAX_ITERATIONS {
            let (g, g1, g2, extent_a, extent_b) = self.eval(u);
            let newton = g2 > 0.0;
            let mut step = if newton {
                (-g1 / g2).clamp(-0.5, 0.5)
            } else {
                -0.25 * g1.signum()
            };
            if newton && step.abs() < CONVERGED_STEP {
                // Every output follows from this evaluation to O(step²): no further sqrt.
                let normal = angle::small_rotation(step).rotate(u);
                return Minimum {
                    phi: angle::wrap_angle(phi + step),
                    normal: normal * (1.5 - 0.5 * normal.length_squared()),
                    value: g + 0.5 * g1 * step,
                    offset_a: if self.a_form.is_some() {
                        extent_a.support_offset_after(step)
                    } else {
                        DVec2::ZERO
                    },
                    offset_b: extent_b.support_offset_after(step),
                };
            }
            let mut next = angle::small_rotation(step).rotate(u);
            if step.abs() > LARGE_STEP || !newton {
                // Backtrack so a step far from the quadratic regime cannot climb.
                let mut halvings = 0;
                while self.value(next) > g && halvings < 40 {
                    step *= 0.5;
                    next = angle::small_rotation(step).rotate(u);
                    halvings += 1;
                }
            }
            phi += step;
            // Each rotation keeps |u| = 1 to a few ulps; one Newton step of 1/sqrt removes
            // the drift.
            u = next * (1.5 - 0.5 * next.length_squared());
        }
        Minimum {
            phi: angle::wrap_angle(phi),
            normal: u,
            value: self.value(u),
            offset_a: self.a_form.map_or(DVec2::ZERO, |f| f.support_offset(u)),
            offset_b: self.b_form.support_offset(u),
        }
    }
}

/// Contact of two solid bodies (neither a segment).
///
/// Kept out of line so that [`crate::contact`] stays small enough to inline into callers'
/// loops, where the closed-form disc paths then cost no call.
#[inline(never)]
pub(crate) fn contact(a: &Ellipse, b: &Ellipse, hint: Option<f64>) -> Contact {
    let problem = CommonNormal::new(
        Some(ShapeForm::of(a)),
        ShapeForm::of(b),
        b.centre() - a.centre(),
    );
    let minimum = problem.minimise(hint);
    Contact::from_support_points(
        a,
        b,
        minimum.phi,
        minimum.normal,
        minimum.value,
        a.centre() + minimum.offset_a,
        b.centre() - minimum.offset_b,
    )
}

/// `f(t) = level_B(p_A(t))`: B's level function along A's outline, written in B's
/// unit-circle frame as `|W + cos t·P + sin t·Q|² − 1`.
struct OutlineLevel {
    w: DVec2,
    p: DVec2,
    q: DVec2,
}

impl OutlineLevel {
    fn new(a: &Ellipse, b: &Ellipse) -> Self {
        let (e1, e2) = a.axes();
        let to_b_unit = |v: DVec2| {
            let local = b.to_body_frame(v);
            DVec2::new(local.x / b.a(), local.y / b.b())
        };
        Self {
            w: to_b_unit(a.centre() - b.centre()),
            p: to_b_unit(a.a() * e1),
            q: to_b_unit(a.b() * e2),
        }
    }

    /// `(f, f', f'')` at anomaly t.
    #[inline]
    fn eval(&self, t: f64) -> (f64, f64, f64) {
        let (s, c) = t.sin_cos();
        let r = self.w + c * self.p + s * self.q;
        let dr = -s * self.p + c * self.q;
        let ddr = -c * self.p - s * self.q;
        (
            r.length_squared() - 1.0,
            2.0 * r.dot(dr),
            2.0 * (dr.length_squared() + r.dot(ddr)),
        )
    }

    #[inline]
    fn value(&self, t: f64) -> f64 {
        let (s, c) = t.sin_cos();
        (self.w + c * self.p + s * self.q).length_squared() - 1.0
    }

    /// Anomaly of the deepest point of A's outline inside B (minimum of `f`).
    fn deepest(&self) -> (f64, f64) {
        const SAMPLES: usize = 16;
        let mut best = (0.0, self.value(0.0));
        for k in 1..SAMPLES {
            let t = std::f64::consts::TAU * k as f64 / SAMPLES as f64;
            let f = self.value(t);
            if f < best.1 {
                best = (t, f);
            }
        }
        let (mut t, mut f) = best;
        for _ in 0..50 {
            let (_, f1, f2) = self.eval(t);
            let mut step = if f2 > 0.0 {
                (-f1 / f2).clamp(-0.3, 0.3)
            } else {
                -0.1 * f1.signum()
            };
            let mut halvings = 0;
            while self.value(t + step) > f && halvings < 40 {
                step *= 0.5;
                halvings += 1;
            }
            if halvings == 40 {
                break;
            }
            t += step;
            f = self.value(t);
            if step.abs() < 1e-12 {
                break;
            }
        }
        (t, f)
    }

    /// The root of `f` between `inside` (f < 0) and `outside` (f > 0), by Newton steps kept
    /// inside a shrinking bracket (bisection when Newton leaves it).
    fn root(&self, inside: f64, outside: f64) -> f64 {
        let (mut lo, mut hi) = (inside, outside); // f(lo) < 0 < f(hi); lo may exceed hi.
        let mut t = 0.5 * (lo + hi);
        for _ in 0..100 {
            let (f, f1, _) = self.eval(t);
            if f == 0.0 {
                return t;
            }
            if f < 0.0 {
                lo = t;
            } else {
                hi = t;
            }
            let newton = t - f / f1;
            let within = (newton - lo) * (newton - hi) < 0.0;
            let next = if within && f1 != 0.0 {
                newton
            } else {
                0.5 * (lo + hi)
            };
            if (next - t).abs() <= 1e-15 * (1.0 + t.abs()) || (hi - lo).abs() < 1e-15 {
                return next;
            }
            t = next;
        }
        t
    }

    /// First sign change of `f` walking from `start` (f < 0) in direction `sign` by up to π.
    fn crossing_from(&self, start: f64, sign: f64) -> Option<f64> {
        const STEPS: usize = 32;
        let h = std::f64::consts::PI / STEPS as f64;
        let mut prev = start;
        for k in 1..=STEPS {
            let t = start + sign * h * k as f64;
            if self.value(t) > 0.0 {
                return Some(self.root(prev, t));
            }
            prev = t;
        }
        None
    }
}

/// Outline crossings of two solid bodies; `None` if the outlines do not cross (apart, or
/// one inside the other). When more than two crossings exist (deeply crossed ellipses),
/// those bounding the arc of A around its deepest point inside B are returned.
pub(crate) fn crossings(a: &Ellipse, b: &Ellipse) -> Option<Crossings> {
    let level = OutlineLevel::new(a, b);
    let (t0, f0) = level.deepest();
    if f0.partial_cmp(&0.0) != Some(std::cmp::Ordering::Less) {
        return None;
    }
    // Counter-clockwise end of A's arc inside B is X(A→B); the clockwise end is X(B→A).
    let end = level.crossing_from(t0, 1.0)?;
    let start = level.crossing_from(t0, -1.0)?;
    Some(Crossings {
        a_to_b: a.outline_point(end),
        b_to_a: a.outline_point(start),
    })
}
