//! Planar cubic Bézier curves (paper §4.1.3) in the true Bernstein form
//! B(t) = (1−t)³P0 + 3(1−t)²t P1 + 3(1−t)t² P2 + t³P3, t ∈ [0, 1]:
//! derivatives, curvature, arc length (adaptive Gauss–Legendre), sampling at
//! equal arc length, the turn-rate curvature check κ ≤ ω_max / V, and a
//! constructor from a pose to a waypoint.
//!
//! The plane is the paper's x_g–y_g plane; a heading χ is measured from the
//! x axis towards the y axis, so the direction is (cos χ, sin χ) as in eq. (1)
//! (in NED, x north and y east, χ is the azimuth clockwise from north).
//! The paper's eq. (11) is misprinted (its P1 term lacks the factor t, its P2
//! term is written t²(1−t) correctly, and its last term repeats (1−t)³ instead
//! of t³); this module uses the Bernstein form above.

use std::ops::{Add, Mul, Sub};

/// Errors of the Bézier helpers.
#[derive(Debug, thiserror::Error, PartialEq)]
pub enum BezierError {
    /// A control point or parameter is NaN or infinite.
    #[error("bezier: {what} is not finite")]
    NotFinite {
        /// What was not finite.
        what: &'static str,
    },
    /// Start and end of a constructed curve coincide.
    #[error("bezier: start and end points coincide; no curve to build")]
    Degenerate,
    /// A non-positive sample count, speed or limit.
    #[error("bezier: {what} must be positive, got {value}")]
    NotPositive {
        /// Which quantity.
        what: &'static str,
        /// Its value.
        value: f64,
    },
}

/// A point or vector in the x_g–y_g plane, metres.
#[derive(Debug, Clone, Copy, PartialEq, Default, serde::Serialize)]
pub struct Vec2 {
    /// x component.
    pub x: f64,
    /// y component.
    pub y: f64,
}

impl Vec2 {
    /// A vector from components.
    pub const fn new(x: f64, y: f64) -> Self {
        Self { x, y }
    }

    /// The unit vector of heading `chi` (radians from x towards y).
    pub fn from_heading(chi: f64) -> Self {
        Self::new(chi.cos(), chi.sin())
    }

    /// Euclidean length.
    pub fn norm(self) -> f64 {
        // Not hypot: libm's is several times slower, and these are metres and
        // m/s, nowhere near overflow. Planning calls this millions of times.
        (self.x * self.x + self.y * self.y).sqrt()
    }

    /// Dot product.
    pub fn dot(self, o: Self) -> f64 {
        self.x * o.x + self.y * o.y
    }

    /// z component of the cross product (positive: `o` is counter-clockwise
    /// from `self` in the x–y plane).
    pub fn cross(self, o: Self) -> f64 {
        self.x * o.y - self.y * o.x
    }

    /// Distance to another point.
    pub fn dist(self, o: Self) -> f64 {
        (self - o).norm()
    }

    /// Heading (radians) of this vector.
    pub fn heading(self) -> f64 {
        self.y.atan2(self.x)
    }

    /// Rotated by +90° (from x towards y).
    pub fn perp(self) -> Self {
        Self::new(-self.y, self.x)
    }

    /// Whether both components are finite.
    pub fn is_finite(self) -> bool {
        self.x.is_finite() && self.y.is_finite()
    }
}

impl Add for Vec2 {
    type Output = Vec2;
    fn add(self, o: Vec2) -> Vec2 {
        Vec2::new(self.x + o.x, self.y + o.y)
    }
}

impl Sub for Vec2 {
    type Output = Vec2;
    fn sub(self, o: Vec2) -> Vec2 {
        Vec2::new(self.x - o.x, self.y - o.y)
    }
}

impl Mul<f64> for Vec2 {
    type Output = Vec2;
    fn mul(self, k: f64) -> Vec2 {
        Vec2::new(self.x * k, self.y * k)
    }
}

/// 8-point Gauss–Legendre nodes on [−1, 1] (positive half) and weights.
const GL_X: [f64; 4] = [
    0.183_434_642_495_649_8,
    0.525_532_409_916_329,
    0.796_666_477_413_626_7,
    0.960_289_856_497_536_3,
];
const GL_W: [f64; 4] = [
    0.362_683_783_378_362,
    0.313_706_645_877_887_3,
    0.222_381_034_453_374_5,
    0.101_228_536_290_376_3,
];

/// A planar cubic Bézier curve.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize)]
pub struct CubicBezier {
    /// Control points P0..P3.
    pub p: [Vec2; 4],
}

/// The place of maximum curvature on a curve.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct CurvaturePeak {
    /// Parameter where |κ| is largest.
    pub t: f64,
    /// |κ| there, 1/m.
    pub curvature: f64,
}

/// A violated curvature limit.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct CurvatureViolation {
    /// Parameter of the worst point.
    pub t: f64,
    /// |κ| there, 1/m.
    pub curvature: f64,
    /// The limit ω_max / V, 1/m.
    pub limit: f64,
}

impl CubicBezier {
    /// A curve from its control points; all must be finite.
    pub fn new(p0: Vec2, p1: Vec2, p2: Vec2, p3: Vec2) -> Result<Self, BezierError> {
        if ![p0, p1, p2, p3].iter().all(|p| p.is_finite()) {
            return Err(BezierError::NotFinite {
                what: "control point",
            });
        }
        Ok(Self {
            p: [p0, p1, p2, p3],
        })
    }

    /// B(t).
    pub fn point(&self, t: f64) -> Vec2 {
        let s = 1.0 - t;
        let [p0, p1, p2, p3] = self.p;
        p0 * (s * s * s) + p1 * (3.0 * s * s * t) + p2 * (3.0 * s * t * t) + p3 * (t * t * t)
    }

    /// B'(t) = 3(1−t)²(P1−P0) + 6(1−t)t(P2−P1) + 3t²(P3−P2).
    pub fn derivative(&self, t: f64) -> Vec2 {
        let s = 1.0 - t;
        let [p0, p1, p2, p3] = self.p;
        (p1 - p0) * (3.0 * s * s) + (p2 - p1) * (6.0 * s * t) + (p3 - p2) * (3.0 * t * t)
    }

    /// B''(t) = 6(1−t)(P2 − 2P1 + P0) + 6t(P3 − 2P2 + P1).
    pub fn second_derivative(&self, t: f64) -> Vec2 {
        let [p0, p1, p2, p3] = self.p;
        (p2 - p1 * 2.0 + p0) * (6.0 * (1.0 - t)) + (p3 - p2 * 2.0 + p1) * (6.0 * t)
    }

    /// Signed curvature κ = (x'y'' − y'x'') / |B'|³ (positive: turning from
    /// x towards y); infinite where B' vanishes.
    pub fn curvature(&self, t: f64) -> f64 {
        let d = self.derivative(t);
        let dd = self.second_derivative(t);
        let n = d.norm();
        if n == 0.0 {
            return f64::INFINITY;
        }
        d.cross(dd) / (n * n * n)
    }

    /// Heading of the tangent at `t`, radians.
    pub fn heading(&self, t: f64) -> f64 {
        self.derivative(t).heading()
    }

    /// Arc length between parameters `a` and `b` (adaptive Gauss–Legendre).
    pub fn length_between(&self, a: f64, b: f64) -> f64 {
        let whole = self.gl(a, b);
        self.adaptive(a, b, whole, 1e-10, 24)
    }

    /// Total arc length.
    pub fn length(&self) -> f64 {
        self.length_between(0.0, 1.0)
    }

    fn gl(&self, a: f64, b: f64) -> f64 {
        let (m, h) = (0.5 * (a + b), 0.5 * (b - a));
        let mut sum = 0.0;
        for (x, w) in GL_X.iter().zip(GL_W.iter()) {
            sum += w * (self.derivative(m - h * x).norm() + self.derivative(m + h * x).norm());
        }
        sum * h
    }

    fn adaptive(&self, a: f64, b: f64, whole: f64, tol: f64, depth: u32) -> f64 {
        let m = 0.5 * (a + b);
        let (l, r) = (self.gl(a, m), self.gl(m, b));
        if depth == 0 || (l + r - whole).abs() <= tol * (1.0 + whole.abs()) {
            return l + r;
        }
        self.adaptive(a, m, l, tol, depth - 1) + self.adaptive(m, b, r, tol, depth - 1)
    }

    /// The largest |κ| on [0, 1]: dense sampling, then golden-section refinement.
    pub fn max_curvature(&self) -> CurvaturePeak {
        const N: usize = 256;
        let k = |t: f64| self.curvature(t).abs();
        let mut best = (0.0, k(0.0));
        for i in 1..=N {
            let t = i as f64 / N as f64;
            let v = k(t);
            if v > best.1 || v.is_nan() {
                best = (t, v);
            }
        }
        if !best.1.is_finite() {
            return CurvaturePeak {
                t: best.0,
                curvature: f64::INFINITY,
            };
        }
        let (t, v) = golden_max(
            k,
            (best.0 - 1.0 / N as f64).max(0.0),
            (best.0 + 1.0 / N as f64).min(1.0),
        );
        if v > best.1 {
            CurvaturePeak { t, curvature: v }
        } else {
            CurvaturePeak {
                t: best.0,
                curvature: best.1,
            }
        }
    }

    /// Checks κ ≤ ω_max / V: `None` if the curve is flyable at speed `v`
    /// (m/s) with turn rate `omega_max` (rad/s), else the worst point.
    pub fn turn_rate_violation(
        &self,
        omega_max: f64,
        v: f64,
    ) -> Result<Option<CurvatureViolation>, BezierError> {
        positive("turn rate", omega_max)?;
        positive("speed", v)?;
        let limit = omega_max / v;
        let peak = self.max_curvature();
        // A relative slack absorbs the refinement's rounding.
        Ok(
            (peak.curvature > limit * (1.0 + 1e-9)).then_some(CurvatureViolation {
                t: peak.t,
                curvature: peak.curvature,
                limit,
            }),
        )
    }

    /// Minimum distance from the curve to `q`: (t, distance), by dense
    /// sampling refined with golden-section search.
    pub fn min_distance(&self, q: Vec2) -> (f64, f64) {
        const N: usize = 512;
        let d = |t: f64| -self.point(t).dist(q);
        let mut best = (0.0, d(0.0));
        for i in 1..=N {
            let t = i as f64 / N as f64;
            let v = d(t);
            if v > best.1 {
                best = (t, v);
            }
        }
        let (t, v) = golden_max(
            d,
            (best.0 - 1.0 / N as f64).max(0.0),
            (best.0 + 1.0 / N as f64).min(1.0),
        );
        if v > best.1 {
            (t, -v)
        } else {
            (best.0, -best.1)
        }
    }

    /// A curve from pose (`start`, heading `chi0`) to `end` with heading
    /// `chi1` (or, if `None`, the heading a circular arc from the start pose
    /// would have there). Tangent lengths λ·chord are chosen so the curvature
    /// stays ≤ `kappa_max` where possible, preferring λ close to 1/3.
    pub fn from_pose(
        start: Vec2,
        chi0: f64,
        end: Vec2,
        chi1: Option<f64>,
        kappa_max: f64,
    ) -> Result<PoseCurve, BezierError> {
        if !start.is_finite()
            || !end.is_finite()
            || !chi0.is_finite()
            || !chi1.unwrap_or(0.0).is_finite()
        {
            return Err(BezierError::NotFinite { what: "pose" });
        }
        positive("curvature limit", kappa_max)?;
        let chord = end - start;
        let c = chord.norm();
        if c <= f64::EPSILON * (1.0 + start.norm()) {
            return Err(BezierError::Degenerate);
        }
        // Free end: mirror the start heading about the chord, as a circular arc does.
        let chi1 = chi1.unwrap_or(2.0 * chord.heading() - chi0);
        let (u0, u1) = (Vec2::from_heading(chi0), Vec2::from_heading(chi1));
        let make = |lambda: f64| CubicBezier {
            p: [
                start,
                start + u0 * (lambda * c),
                end - u1 * (lambda * c),
                end,
            ],
        };
        let mut feasible: Option<(f64, CubicBezier, f64)> = None;
        let mut least: Option<(CubicBezier, f64)> = None;
        for i in 1..=40 {
            let lambda = i as f64 * 0.025;
            let curve = make(lambda);
            let k = curve.max_curvature().curvature;
            if least.is_none_or(|(_, lk)| k < lk) {
                least = Some((curve, k));
            }
            let pref = (lambda - 1.0 / 3.0).abs();
            if k <= kappa_max && feasible.is_none_or(|(fl, _, _)| pref < (fl - 1.0 / 3.0).abs()) {
                feasible = Some((lambda, curve, k));
            }
        }
        Ok(match (feasible, least) {
            (Some((_, curve, k)), _) => PoseCurve {
                curve,
                max_curvature: k,
                within_limit: true,
            },
            (None, Some((curve, k))) => PoseCurve {
                curve,
                max_curvature: k,
                within_limit: false,
            },
            (None, None) => PoseCurve {
                curve: make(1.0 / 3.0),
                max_curvature: f64::INFINITY,
                within_limit: false,
            },
        })
    }
}

/// A curve built by [`CubicBezier::from_pose`].
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PoseCurve {
    /// The curve.
    pub curve: CubicBezier,
    /// Its largest |κ|, 1/m.
    pub max_curvature: f64,
    /// Whether the curvature limit could be met.
    pub within_limit: bool,
}

fn positive(what: &'static str, value: f64) -> Result<(), BezierError> {
    if value.is_finite() && value > 0.0 {
        Ok(())
    } else {
        Err(BezierError::NotPositive { what, value })
    }
}

/// Golden-section search for the maximum of `f` on [a, b].
fn golden_max(f: impl Fn(f64) -> f64, mut a: f64, mut b: f64) -> (f64, f64) {
    let r = (5f64.sqrt() - 1.0) / 2.0;
    let mut c = b - r * (b - a);
    let mut d = a + r * (b - a);
    let (mut fc, mut fd) = (f(c), f(d));
    for _ in 0..60 {
        if fc > fd {
            b = d;
            d = c;
            fd = fc;
            c = b - r * (b - a);
            fc = f(c);
        } else {
            a = c;
            c = d;
            fc = fd;
            d = a + r * (b - a);
            fd = f(d);
        }
    }
    let t = 0.5 * (a + b);
    (t, f(t))
}

/// Cumulative arc-length table of a curve for arc-length parameterisation.
#[derive(Debug, Clone)]
pub struct ArcLengthTable {
    curve: CubicBezier,
    /// s at t = i / (len − 1).
    s: Vec<f64>,
}

impl ArcLengthTable {
    /// Builds the table with `segments` uniform parameter intervals.
    pub fn new(curve: &CubicBezier, segments: usize) -> Result<Self, BezierError> {
        if segments == 0 {
            return Err(BezierError::NotPositive {
                what: "segments",
                value: 0.0,
            });
        }
        let mut s = Vec::with_capacity(segments + 1);
        s.push(0.0);
        let mut acc = 0.0;
        for i in 0..segments {
            let (a, b) = (i as f64 / segments as f64, (i + 1) as f64 / segments as f64);
            acc += curve.length_between(a, b);
            s.push(acc);
        }
        Ok(Self { curve: *curve, s })
    }

    /// Total length.
    pub fn length(&self) -> f64 {
        self.s.last().copied().unwrap_or(0.0)
    }

    /// The parameter t where the arc length from t = 0 is `target`
    /// (clamped to [0, length]): table lookup, then safeguarded Newton.
    pub fn t_at(&self, target: f64) -> f64 {
        let total = self.length();
        let target = if target.is_nan() {
            0.0
        } else {
            target.clamp(0.0, total)
        };
        let n = self.s.len() - 1;
        let k = self.s.partition_point(|&v| v < target).clamp(1, n);
        let t0 = (k - 1) as f64 / n as f64;
        let (mut lo, mut hi) = (t0, k as f64 / n as f64);
        let (base, top) = (self.s[k - 1], self.s[k]);
        let frac = if top > base {
            (target - base) / (top - base)
        } else {
            0.0
        };
        let mut t = lo + (hi - lo) * frac;
        for _ in 0..50 {
            let err = base + self.curve.length_between(t0, t) - target;
            if err.abs() <= 1e-12 * (1.0 + total) {
                break;
            }
            if err > 0.0 {
                hi = t;
            } else {
                lo = t;
            }
            let speed = self.curve.derivative(t).norm();
            let newton = if speed > 0.0 {
                t - err / speed
            } else {
                f64::NAN
            };
            // Newton inside the bracket, else bisect: always converges.
            t = if newton > lo && newton < hi {
                newton
            } else {
                0.5 * (lo + hi)
            };
        }
        t
    }

    /// `n + 1` points at equal arc-length spacing, ends included: (t, point).
    pub fn sample_equal(&self, n: usize) -> Result<Vec<(f64, Vec2)>, BezierError> {
        if n == 0 {
            return Err(BezierError::NotPositive {
                what: "sample count",
                value: 0.0,
            });
        }
        let total = self.length();
        Ok((0..=n)
            .map(|i| {
                let t = self.t_at(total * i as f64 / n as f64);
                (t, self.curve.point(t))
            })
            .collect())
    }
}
