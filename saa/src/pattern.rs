//! TCAS-like flight-path patterns (paper §4.1.3): the turn categories of
//! TAB. 5, the safety zone t = d_min / V with its 2 s threshold, and the
//! choice between one whole Bézier section and two separate sections back
//! to the waypoint (FIG. 14/15).
//!
//! Construction (documented in `docs/saa-planning.md`): the aircraft turns
//! at its category's rate, away to `side`, until it points at the abeam point
//! A = P + side·n·d_ab (n the leg normal, d_ab the abeam clearance). From that
//! turn end Q:
//! - two sections: Q → A (arriving parallel to the leg) and A → WP, each a
//!   pose-to-pose cubic whose tangent lengths respect κ ≤ ω/V where possible;
//! - one whole section: the single cubic with control polygon
//!   Q, A, WP − leg·|Q−WP|/3, WP (tangent at Q along the heading, at WP along
//!   the leg). It approximates A instead of passing it, so it is shorter but
//!   cuts towards the obstacle — much more so when WP is close behind it.

use crate::bezier::{BezierError, CubicBezier, Vec2};

/// Safety-zone threshold of the paper: a candidate is safe if d_min / V ≥ 2 s.
pub const SAFETY_THRESHOLD_S: f64 = 2.0;

/// Default abeam clearance, as flight time at the current speed (d_ab = 5 s · V).
pub const ABEAM_CLEARANCE_S: f64 = 5.0;

/// Errors of the pattern planner.
#[derive(Debug, thiserror::Error, PartialEq)]
pub enum PatternError {
    /// A distance, speed or position is NaN, infinite or negative.
    #[error("pattern: {what} = {value} is invalid (must be finite{})", if *.positive { " and > 0" } else { " and ≥ 0" })]
    BadValue {
        /// Which input.
        what: &'static str,
        /// Its value.
        value: f64,
        /// Whether it must be strictly positive.
        positive: bool,
    },
    /// The abeam point lies inside the turn circle: the turn never points at it.
    #[error(
        "pattern: abeam point ({x:.1}, {y:.1}) is inside the turn circle of radius {radius:.1} m"
    )]
    AbeamInsideTurn {
        /// Abeam point x.
        x: f64,
        /// Abeam point y.
        y: f64,
        /// Turn radius V/ω, m.
        radius: f64,
    },
    /// A Bézier construction failed.
    #[error("pattern")]
    Bezier(#[from] BezierError),
}

/// Turn category of TAB. 5 by distance D to the obstacle.
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Serialize)]
pub enum TurnCategory {
    /// D < 150 m: 18 °/s.
    I,
    /// 150 m ≤ D < 300 m: 9 °/s.
    II,
    /// D ≥ 300 m: 5 °/s (the paper leaves D = 300 m undefined; we put it here).
    III,
}

impl TurnCategory {
    /// The category for an obstacle at distance `d` metres.
    pub fn from_distance(d: f64) -> Result<Self, PatternError> {
        if !d.is_finite() || d < 0.0 {
            return Err(PatternError::BadValue {
                what: "obstacle distance D",
                value: d,
                positive: false,
            });
        }
        Ok(if d < 150.0 {
            TurnCategory::I
        } else if d < 300.0 {
            TurnCategory::II
        } else {
            TurnCategory::III
        })
    }

    /// Turn rate, degrees per second (the paper prints "%s" for °/s).
    pub fn turn_rate_deg_s(self) -> f64 {
        match self {
            TurnCategory::I => 18.0,
            TurnCategory::II => 9.0,
            TurnCategory::III => 5.0,
        }
    }

    /// Turn rate, radians per second.
    pub fn turn_rate_rad_s(self) -> f64 {
        self.turn_rate_deg_s().to_radians()
    }
}

/// Safety time t = d_min / V, seconds.
pub fn safety_time(d_min_m: f64, speed_m_s: f64) -> f64 {
    d_min_m / speed_m_s
}

/// Minimum distance from `curve` to `point`: (t, metres).
pub fn min_distance(curve: &CubicBezier, point: Vec2) -> (f64, f64) {
    curve.min_distance(point)
}

/// Side of the leg the aircraft avoids to.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, serde::Serialize)]
pub enum Side {
    /// Heading χ increases (towards +y of a leg along +x; a right turn in NED).
    #[default]
    ChiIncreasing,
    /// Heading χ decreases.
    ChiDecreasing,
}

impl Side {
    fn sign(self) -> f64 {
        match self {
            Side::ChiIncreasing => 1.0,
            Side::ChiDecreasing => -1.0,
        }
    }
}

/// The situation when the obstacle is detected.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Scenario {
    /// Where the avoidance turn starts (the paper's T).
    pub turn_start: Vec2,
    /// Heading at `turn_start`, radians.
    pub heading_rad: f64,
    /// The detected obstacle point (the paper's P).
    pub obstacle: Vec2,
    /// The waypoint to return to (the paper's WP).
    pub waypoint: Vec2,
    /// Heading of the leg at the waypoint, radians.
    pub leg_heading_rad: f64,
    /// Kinematic speed V, m/s.
    pub speed_m_s: f64,
    /// Lateral clearance of the abeam point from the obstacle, m.
    pub abeam_clearance_m: f64,
    /// Side to avoid to.
    pub side: Side,
}

impl Scenario {
    /// A scenario with the leg heading from `turn_start` to `waypoint`, the
    /// default abeam clearance (5 s · V) and side.
    pub fn new(
        turn_start: Vec2,
        heading_rad: f64,
        obstacle: Vec2,
        waypoint: Vec2,
        speed_m_s: f64,
    ) -> Self {
        Self {
            turn_start,
            heading_rad,
            obstacle,
            waypoint,
            leg_heading_rad: (waypoint - turn_start).heading(),
            speed_m_s,
            abeam_clearance_m: ABEAM_CLEARANCE_S * speed_m_s,
            side: Side::default(),
        }
    }
}

/// Which candidate was chosen.
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Serialize)]
pub enum Choice {
    /// One section turning point → waypoint (shorter; safe enough).
    WholeSection,
    /// Two sections via the abeam point (longer; the whole one was too close).
    TwoSections,
}

/// One candidate path and its numbers.
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub struct Candidate {
    /// Its Bézier sections, in flight order.
    pub sections: Vec<CubicBezier>,
    /// Minimum distance to the obstacle, m.
    pub min_distance_m: f64,
    /// min_distance / V, s.
    pub safety_time_s: f64,
    /// Total arc length, m.
    pub length_m: f64,
    /// Whether every section respects κ ≤ ω/V.
    pub within_turn_rate: bool,
}

/// The planner's decision with its numbers.
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub struct PatternPlan {
    /// Sections of the chosen candidate.
    pub sections: Vec<CubicBezier>,
    /// Chosen candidate's minimum distance to the obstacle, m.
    pub min_distance_m: f64,
    /// Chosen candidate's safety time, s.
    pub safety_time_s: f64,
    /// Chosen candidate's length, m.
    pub length_m: f64,
    /// Which candidate was chosen.
    pub choice: Choice,
    /// Turn category from D = |P − T|.
    pub category: TurnCategory,
    /// Where the turn ends and the Bézier starts (Q).
    pub turn_end: Vec2,
    /// Heading at Q, radians.
    pub turn_end_heading_rad: f64,
    /// The abeam point A.
    pub abeam_point: Vec2,
    /// The whole-section candidate.
    pub whole: Candidate,
    /// The two-section candidate.
    pub two: Candidate,
}

fn check(what: &'static str, value: f64, positive: bool) -> Result<(), PatternError> {
    let ok = value.is_finite() && if positive { value > 0.0 } else { value >= 0.0 };
    if ok {
        Ok(())
    } else {
        Err(PatternError::BadValue {
            what,
            value,
            positive,
        })
    }
}

fn wrap_pi(a: f64) -> f64 {
    let t = std::f64::consts::TAU;
    let r = (a + std::f64::consts::PI).rem_euclid(t);
    r - std::f64::consts::PI
}

fn candidate(
    sections: Vec<CubicBezier>,
    obstacle: Vec2,
    v: f64,
    omega: f64,
) -> Result<Candidate, PatternError> {
    let mut d = f64::INFINITY;
    let mut len = 0.0;
    let mut ok = true;
    for s in &sections {
        d = d.min(s.min_distance(obstacle).1);
        len += s.length();
        ok &= s.turn_rate_violation(omega, v)?.is_none();
    }
    Ok(Candidate {
        sections,
        min_distance_m: d,
        safety_time_s: safety_time(d, v),
        length_m: len,
        within_turn_rate: ok,
    })
}

/// Plans the return to the waypoint: builds both candidates and picks the
/// whole section when its safety time is ≥ [`SAFETY_THRESHOLD_S`].
pub fn plan(s: &Scenario) -> Result<PatternPlan, PatternError> {
    for (what, v) in [
        ("turn_start.x", s.turn_start.x),
        ("turn_start.y", s.turn_start.y),
        ("obstacle.x", s.obstacle.x),
        ("obstacle.y", s.obstacle.y),
        ("waypoint.x", s.waypoint.x),
        ("waypoint.y", s.waypoint.y),
    ] {
        if !v.is_finite() {
            return Err(PatternError::BadValue {
                what,
                value: v,
                positive: false,
            });
        }
    }
    check("heading", s.heading_rad.abs(), false)?;
    check("leg heading", s.leg_heading_rad.abs(), false)?;
    check("speed", s.speed_m_s, true)?;
    check("abeam clearance", s.abeam_clearance_m, true)?;
    let v = s.speed_m_s;
    let category = TurnCategory::from_distance(s.turn_start.dist(s.obstacle))?;
    let omega = category.turn_rate_rad_s();
    let radius = v / omega;
    let sign = s.side.sign();
    let leg = Vec2::from_heading(s.leg_heading_rad);
    let abeam = s.obstacle + leg.perp() * (sign * s.abeam_clearance_m);

    // Turn on a circle of radius V/ω until the heading points at A.
    let u0 = Vec2::from_heading(s.heading_rad);
    let centre = s.turn_start + u0.perp() * (sign * radius);
    let at = |theta: f64| -> (Vec2, f64) {
        let r0 = s.turn_start - centre;
        let a = sign * theta;
        let p = centre
            + Vec2::new(
                r0.x * a.cos() - r0.y * a.sin(),
                r0.x * a.sin() + r0.y * a.cos(),
            );
        (p, s.heading_rad + a)
    };
    let err = |theta: f64| -> f64 {
        let (p, chi) = at(theta);
        sign * wrap_pi((abeam - p).heading() - chi)
    };
    let theta = if err(0.0) <= 0.0 {
        0.0
    } else {
        if abeam.dist(centre) <= radius {
            return Err(PatternError::AbeamInsideTurn {
                x: abeam.x,
                y: abeam.y,
                radius,
            });
        }
        let (mut lo, mut hi) = (0.0, std::f64::consts::PI);
        for _ in 0..80 {
            let mid = 0.5 * (lo + hi);
            if err(mid) > 0.0 { lo = mid } else { hi = mid }
        }
        0.5 * (lo + hi)
    };
    let (q, chi_q) = at(theta);

    let kappa = omega / v;
    let s1 = CubicBezier::from_pose(q, chi_q, abeam, Some(s.leg_heading_rad), kappa)?;
    let s2 = CubicBezier::from_pose(
        abeam,
        s.leg_heading_rad,
        s.waypoint,
        Some(s.leg_heading_rad),
        kappa,
    )?;
    let two = candidate(vec![s1.curve, s2.curve], s.obstacle, v, omega)?;
    let p2 = s.waypoint - leg * (q.dist(s.waypoint) / 3.0);
    let whole_curve = CubicBezier::new(q, abeam, p2, s.waypoint)?;
    let whole = candidate(vec![whole_curve], s.obstacle, v, omega)?;

    let choice = if whole.safety_time_s >= SAFETY_THRESHOLD_S {
        Choice::WholeSection
    } else {
        Choice::TwoSections
    };
    let chosen = match choice {
        Choice::WholeSection => &whole,
        Choice::TwoSections => &two,
    };
    Ok(PatternPlan {
        sections: chosen.sections.clone(),
        min_distance_m: chosen.min_distance_m,
        safety_time_s: chosen.safety_time_s,
        length_m: chosen.length_m,
        choice,
        category,
        turn_end: q,
        turn_end_heading_rad: chi_q,
        abeam_point: abeam,
        whole,
        two,
    })
}
