//! Avoidance decisions: the paper's TCAS-like `pattern` strategy (turn at the
//! TAB. 5 category rate while obstacles are sensed, then a Bézier back to the
//! waypoint that keeps the 2 s safety zone from every mapped point) and the
//! `astar` strategy (replan on the occupancy map with the clearance cost of
//! the distance transform, smoothed with Bézier sections). Both follow their
//! curves by pure pursuit with velocity setpoints.
//!
//! Turn direction: the free side of the map when one side's turn arc runs
//! near something mapped or unseen-but-possible and the other does not;
//! otherwise away from the obstacle's side of the planned path (the sign of
//! its lateral offset from the leg); when it lies within `side_deadband_m` of
//! the path, toward the side with fewer mapped points within 300 m ahead; on
//! a tie, toward the waypoint's side, then to the right (χ increasing).

use std::collections::VecDeque;

use serde::Serialize;

use crate::astar::{Costs, GridView, Heuristic, Options, Searcher};
use crate::bezier::{ArcLengthTable, CubicBezier, Vec2};
use crate::pattern::{self, Choice, Scenario, Side, TurnCategory};

use super::confirm::ConfirmConfig;
use super::history::Pose;
use super::mapper::{Mapper, surface_of};
use super::points::PointSet;

/// Which strategy flies.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
pub enum Strategy {
    /// The paper's turn pattern and Bézier return.
    Pattern,
    /// A* on the occupancy map with clearance cost, smoothed with Bézier.
    Astar,
}

/// Tunables of the avoider.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct AvoidConfig {
    /// Strategy.
    pub strategy: Strategy,
    /// Design safety time for plans, s (≥ the 2 s threshold, margin for the hull and noise).
    pub safety_s: f64,
    /// A return counts when its point lies within this distance of the path ahead, m.
    pub corridor_m: f64,
    /// Only returns closer than this trigger, m.
    pub trigger_range_m: f64,
    /// No new return in the corridor for this long ends the turn, s.
    pub clear_s: f64,
    /// Pure-pursuit look-ahead, s of flight (at least 20 m).
    pub lookahead_s: f64,
    /// Hand back to the mission this far (s of flight) before the end of a plan.
    pub handback_s: f64,
    /// Lateral offsets below this count as "on the path" for the side choice, m.
    pub side_deadband_m: f64,
    /// Abeam clearance of the pattern's abeam point, s of flight.
    pub abeam_s: f64,
    /// Vehicle's maximum turn rate, rad/s.
    pub max_turn_rate: f64,
    /// Cruise airspeed, m/s, for the wind estimate of [`design_speed`]
    /// (the P 200's 55 km/h, the bench's default).
    pub airspeed_mps: f64,
    /// Detection confirmation (M-of-N, `confirm.rs`) applied before returns reach the avoider.
    pub confirm: ConfirmConfig,
}

impl Default for AvoidConfig {
    fn default() -> Self {
        Self {
            strategy: Strategy::Pattern,
            safety_s: 2.6,
            corridor_m: 45.0,
            trigger_range_m: 360.0,
            clear_s: 1.0,
            lookahead_s: 1.6,
            handback_s: 3.0,
            side_deadband_m: 3.0,
            abeam_s: pattern::ABEAM_CLEARANCE_S,
            max_turn_rate: 18f64.to_radians(),
            airspeed_mps: 15.278,
            confirm: ConfirmConfig::default(),
        }
    }
}

/// The current mission leg, in the horizontal plane.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Leg {
    /// Where the leg starts (previous waypoint, or the vehicle at mission start).
    pub from: Vec2,
    /// The current waypoint.
    pub to: Vec2,
    /// Altitude (NED z) of the waypoint.
    pub z: f64,
}

impl Leg {
    /// Unit direction of the leg (north if degenerate).
    pub fn dir(&self) -> Vec2 {
        let d = self.to - self.from;
        let n = d.norm();
        if n > 1e-6 {
            d * (1.0 / n)
        } else {
            Vec2::new(1.0, 0.0)
        }
    }
}

/// What the avoider asks for this step.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub enum Output {
    /// Let the bench's autopilot fly the mission (only acknowledge lockstep).
    Mission,
    /// Turn at this rate, keeping speed and altitude (yaw-rate setpoint).
    TurnRate {
        /// rad/s, positive right.
        rate: f64,
        /// NED vz, m/s.
        vz: f64,
    },
    /// Fly this NED velocity (its course; the bench's course loop turns).
    Velocity {
        /// NED velocity, m/s.
        v: [f64; 3],
        /// Feed-forward yaw rate, rad/s.
        yaw_rate: f64,
    },
}

/// A decision worth logging.
#[derive(Debug, Clone, PartialEq, Serialize)]
#[serde(tag = "event", rename_all = "snake_case")]
pub enum Event {
    /// A return near the planned path.
    Detection {
        /// Time, s.
        t_s: f64,
        /// Range, m.
        range_m: f64,
        /// World point (NED).
        point: [f64; 3],
        /// Offset from the path, m (signed, right positive).
        lateral_m: f64,
    },
    /// An avoidance turn begins (or its category changes).
    Turn {
        /// Time, s.
        t_s: f64,
        /// TAB. 5 category.
        category: TurnCategory,
        /// Turn rate, °/s.
        rate_deg_s: f64,
        /// Side.
        side: Side,
        /// Distance that set the category, m.
        distance_m: f64,
    },
    /// A plan back to the waypoint.
    Plan {
        /// Time, s.
        t_s: f64,
        /// Strategy that planned.
        strategy: Strategy,
        /// Pattern choice (whole or two sections), if the pattern planned.
        choice: Option<Choice>,
        /// Bézier sections.
        sections: usize,
        /// Minimum distance to any mapped point, m.
        min_distance_m: f64,
        /// min_distance / V, s.
        safety_time_s: f64,
        /// Length, m.
        length_m: f64,
    },
    /// A plan was tried and refused (too close, or no path); the turn goes on.
    PlanRejected {
        /// Time, s.
        t_s: f64,
        /// Why.
        reason: String,
    },
    /// A tentative return left the confirmation window unconfirmed
    /// (`confirm.rs`): treated as clutter, neither mapped nor acted on.
    Clutter {
        /// Measurement time, s.
        t_s: f64,
        /// Range, m.
        range_m: f64,
        /// World point (NED).
        point: [f64; 3],
    },
    /// Control goes back to the mission.
    Handback {
        /// Time, s.
        t_s: f64,
        /// Where, NED.
        position: [f64; 3],
    },
}

/// A path of Bézier sections followed by arc length.
#[derive(Debug, Clone)]
pub struct FollowPath {
    sections: Vec<(CubicBezier, ArcLengthTable)>,
    total: f64,
    progress: f64,
    /// The last progress search's points, `(s, point_at(s))` in the order looked at.
    searched: VecDeque<(f64, Vec2)>,
}

impl FollowPath {
    /// A path from sections (degenerate sections are dropped).
    pub fn new(sections: &[CubicBezier]) -> Option<Self> {
        let mut v = Vec::new();
        let mut total = 0.0;
        for s in sections {
            if let Ok(t) = ArcLengthTable::new(s, 64) {
                total += t.length();
                v.push((*s, t));
            }
        }
        (!v.is_empty() && total > 0.0).then_some(Self {
            sections: v,
            total,
            progress: 0.0,
            searched: VecDeque::new(),
        })
    }

    /// Total length, m.
    pub fn length(&self) -> f64 {
        self.total
    }

    /// Point at arc length `s` (clamped).
    pub fn point_at(&self, s: f64) -> Vec2 {
        let mut s = s.clamp(0.0, self.total);
        for (c, t) in &self.sections {
            if s <= t.length() {
                return c.point(t.t_at(s));
            }
            s -= t.length();
        }
        self.sections
            .last()
            .map_or(Vec2::new(0.0, 0.0), |(c, _)| c.point(1.0))
    }

    /// Points every `step` metres.
    pub fn samples(&self, step: f64) -> Vec<Vec2> {
        let n = (self.total / step.max(0.5)).ceil() as usize;
        (0..=n)
            .map(|i| self.point_at(i as f64 * self.total / n.max(1) as f64))
            .collect()
    }

    /// Moves the progress to the closest point within the next `window` metres
    /// (looked at every metre).
    ///
    /// Called every state while following, it looked up some 60 points by arc
    /// length each time, the most expensive part of `saa fly`'s tick. A search
    /// starts at the progress the last one chose, which is one of the sums it
    /// formed (`progress + 1 + 1 …`), so it forms the same sums again from
    /// there: the points it shares with the last search are taken from it
    /// (bit-equal arc lengths, so bit-equal points), and only the new end of
    /// the window is looked up.
    pub fn update_progress(&mut self, p: Vec2, window: f64) {
        while self
            .searched
            .front()
            .is_some_and(|(s, _)| s.to_bits() != self.progress.to_bits())
        {
            self.searched.pop_front();
        }
        let mut best = (self.progress, f64::INFINITY);
        let mut s = self.progress;
        let mut k = 0;
        while s <= (self.progress + window).min(self.total) {
            let point = match self.searched.get(k) {
                Some(&(ks, kp)) if ks.to_bits() == s.to_bits() => kp,
                _ => {
                    let kp = self.point_at(s);
                    self.searched.truncate(k);
                    self.searched.push_back((s, kp));
                    kp
                }
            };
            let d = point.dist(p);
            if d < best.1 {
                best = (s, d);
            }
            s += 1.0;
            k += 1;
        }
        self.progress = best.0;
    }

    /// Remaining length, m.
    pub fn remaining(&self) -> f64 {
        self.total - self.progress
    }

    /// Progress, m.
    pub fn progress(&self) -> f64 {
        self.progress
    }
}

#[derive(Debug, Clone)]
enum Phase {
    Mission,
    Turn {
        side: Side,
        category: TurnCategory,
        last_sensed_s: f64,
        obstacle: Vec2,
    },
    Follow {
        path: FollowPath,
    },
}

/// The decision maker.
#[derive(Debug, Clone)]
pub struct Avoider {
    cfg: AvoidConfig,
    phase: Phase,
    speed: f64,
    /// The fastest ground speed a plan may be flown at, m/s ([`design_speed`]).
    design_speed: f64,
    /// Where the returns of the present turn fell, in order (the sweep).
    turn_points: Vec<Vec2>,
    /// Whether the present turn has already been reversed toward a surface's
    /// receding end (once per turn: no see-saw).
    turn_reversed: bool,
    /// Vertical avoidance: while avoiding a surface, the altitude (NED z) to
    /// climb to — the highest return of it plus the design safety distance.
    /// Dropped at hand-back (the mission's altitude is the autopilot's).
    climb_floor_z: Option<f64>,
    /// Where and when turns were started by a return that has not lined up
    /// into a surface: compact objects, which a fixed beam cannot tell from
    /// crossing movers (see [`MOVER_SPEED_MPS`]).
    compact_sightings: Vec<(Vec2, f64)>,
}

/// A compact object may be a mover crossing the beam at up to this speed,
/// m/s: a plan must keep its safety distance from where such a mover could
/// be by the time the plan passes, not only from where it was seen.
/// ASSUMPTION: walkers, vehicles and slow aircraft crossing at 1.5–4 m/s;
/// a fixed beam sees a crosser for a few shots, all on its own line, so the
/// direction it crosses in is not known and both sides pay.
pub const MOVER_SPEED_MPS: f64 = 3.0;

/// The farthest a compact sighting is taken to have moved, m: about 7 s of
/// crossing — the plans of these encounters pass it within that — and a
/// bound, so an old sighting does not grow until no plan passes it.
const MOVER_MAX_DRIFT_M: f64 = 20.0;

/// A compact sighting is lone when nothing is mapped between
/// [`LONE_RADIUS_OWN_M`] (its own returns) and this distance of it, m
/// (two 2 s zones: a group closer than that is flown round as one).
const LONE_RADIUS_M: f64 = 60.0;

/// Mapped points this near a sighting are its own object's, m.
const LONE_RADIUS_OWN_M: f64 = 10.0;

/// A compact object first seen closer than this may be a mover that has
/// crossed into the beam, m: the P_d 0.9 range of ρ·cos i = 0.16 (a dark
/// vehicle or a bird, docs/beam-model.md). A static object on a line the beam
/// has watched is seen from further out unless darker than that; a mover
/// steps into the beam wherever it crosses. Farther first sightings (a tower
/// at 250 m, a trunk at 170 m) are static and get no allowance.
const MOVER_FIRST_SEEN_M: f64 = 150.0;

/// Sightings older than this no longer shape plans, s.
const SIGHTING_MEMORY_S: f64 = 30.0;

/// How many design safety distances the climb floor lies above the highest
/// return of the surface: the beam, pitched up by the climb, stops finding
/// the surface before it has seen its top, so one zone above the last return
/// is not one zone above the crest (a 25° slope rises 19 m in the 41 m zone).
const CLIMB_MARGIN_ZONES: f64 = 2.0;

/// The highest the climb floor goes above the leg's altitude, m.
const MAX_CLIMB_ABOVE_LEG_M: f64 = 150.0;

/// The climb angle of vertical avoidance, rad: the P 200's limit (the
/// bench's default airframe).
const CLIMB_RAD: f64 = 15.0 * std::f64::consts::PI / 180.0;

/// A surface swept by the turn decides the side only when it lies between
/// these angles from the course, rad: nearer parallel (a dead end's side
/// wall) there is nothing to turn toward, nearer square (a wall across the
/// track) neither end recedes.
const SURFACE_SIDE_MIN_RAD: f64 = 10.0 * std::f64::consts::PI / 180.0;
/// See [`SURFACE_SIDE_MIN_RAD`].
const SURFACE_SIDE_MAX_RAD: f64 = 70.0 * std::f64::consts::PI / 180.0;

/// The side that turns the course toward the receding end of the surface
/// through the swept `points` (the end whose direction is within 90° of the
/// course `u`), when they are a surface ([`surface_of`]) met at an angle
/// between [`SURFACE_SIDE_MIN_RAD`] and [`SURFACE_SIDE_MAX_RAD`].
pub fn receding_side(points: &[Vec2], u: Vec2) -> Option<Side> {
    let run: Vec<[f64; 2]> = points.iter().map(|p| [p.x, p.y]).collect();
    let (a, b) = surface_of(&run)?;
    receding_side_of(a, b, u)
}

/// [`receding_side`] of the surface with seen ends `a` and `b`.
fn receding_side_of(a: [f64; 2], b: [f64; 2], u: Vec2) -> Option<Side> {
    let mut d = Vec2::new(b[0] - a[0], b[1] - a[1]);
    d = d * (1.0 / d.norm());
    if d.dot(u) < 0.0 {
        d = d * -1.0;
    }
    let angle = d.dot(u).clamp(-1.0, 1.0).acos();
    if !(SURFACE_SIDE_MIN_RAD..=SURFACE_SIDE_MAX_RAD).contains(&angle) {
        return None;
    }
    // Right positive, as the lateral offsets.
    Some(if -d.cross(u) > 0.0 {
        Side::ChiIncreasing
    } else {
        Side::ChiDecreasing
    })
}

/// Margin added to the design safety distance for the hull and range noise, m.
const HULL_MARGIN_M: f64 = 2.0;

fn side_sign(s: Side) -> f64 {
    match s {
        Side::ChiIncreasing => 1.0,
        Side::ChiDecreasing => -1.0,
    }
}

/// Minimum distance from `samples` to the mapped points, m.
pub fn min_distance_to_map(samples: &[Vec2], mapper: &Mapper) -> f64 {
    samples
        .iter()
        .map(|q| mapper.nearest_point_distance(q.x, q.y))
        .fold(f64::INFINITY, f64::min)
}

impl Avoider {
    /// An avoider in the mission phase.
    pub fn new(cfg: AvoidConfig) -> Self {
        Self {
            cfg,
            phase: Phase::Mission,
            speed: 15.0,
            design_speed: 15.0,
            turn_points: Vec::new(),
            turn_reversed: false,
            climb_floor_z: None,
            compact_sightings: Vec::new(),
        }
    }

    /// The configuration.
    pub fn config(&self) -> &AvoidConfig {
        &self.cfg
    }

    /// Whether the avoider currently commands the vehicle.
    pub fn is_avoiding(&self) -> bool {
        !matches!(self.phase, Phase::Mission)
    }

    /// Name of the phase (for logs).
    pub fn phase_name(&self) -> &'static str {
        match self.phase {
            Phase::Mission => "mission",
            Phase::Turn { .. } => "turn",
            Phase::Follow { .. } => "follow",
        }
    }

    /// The ahead distance and signed lateral offset of `p` from the path the
    /// vehicle is flying: the active plan while following, else the course
    /// line (while turning) or the mission leg.
    fn path_offset(&self, pose: &Pose, leg: &Leg, p: Vec2) -> Option<(f64, f64)> {
        let here = Vec2::new(pose.position[0], pose.position[1]);
        match &self.phase {
            Phase::Follow { path } => {
                let samples: Vec<(f64, Vec2)> = {
                    let mut v = Vec::new();
                    let mut s = path.progress();
                    while s <= path.length() {
                        v.push((s - path.progress(), path.point_at(s)));
                        s += 2.0;
                    }
                    v
                };
                let (ahead, q) = samples
                    .iter()
                    .min_by(|a, b| a.1.dist(p).total_cmp(&b.1.dist(p)))
                    .copied()?;
                let d = q.dist(p);
                // Beyond the end, or behind us: not on the path.
                if ahead <= 0.0 && (p - here).dot(Vec2::from_heading(pose.course())) < 0.0 {
                    return None;
                }
                Some((ahead, d))
            }
            // The predicted path: the course line while turning; the mission
            // leg, or the course when it leaves the leg (intercepting it again
            // after a hand-back), in the mission phase. Beyond the waypoint the
            // path continues on the next leg, which the FSW does not know here;
            // the straight extension is a fair proxy.
            Phase::Turn { .. } => Some(corridor_offset(
                here,
                &[Vec2::from_heading(pose.course())],
                p,
            )),
            Phase::Mission => Some(corridor_offset(
                here,
                &[leg.dir(), Vec2::from_heading(pose.course())],
                p,
            )),
        }
    }

    /// How far beyond `corridor_m` a return `ahead` metres out may lie and
    /// still count: the beam looks along the heading, the aircraft goes along
    /// its track, and in a crosswind they differ by the crab angle
    /// asin(w⊥/V) (23° at 6 m/s): a wall across the track is met by the beam
    /// `ahead · tan(crab)` beside it (127 m at 300 m). Zero while following a
    /// plan (whose own check is the distance to the plan).
    fn crab_allowance(&self, pose: &Pose, ahead: f64) -> f64 {
        if matches!(self.phase, Phase::Follow { .. }) {
            return 0.0;
        }
        crab_allowance_m(pose.attitude[2], pose.course(), ahead)
    }

    /// A new return (world point `point`, range `range_m`) measured at `pose`.
    pub fn on_return(
        &mut self,
        pose: &Pose,
        point: [f64; 3],
        range_m: f64,
        leg: &Leg,
        mapper: &Mapper,
    ) -> Vec<Event> {
        self.speed = pose.ground_speed().max(1.0);
        self.design_speed = design_speed(pose, self.cfg.airspeed_mps);
        let mut ev = Vec::new();
        if range_m > self.cfg.trigger_range_m || !range_m.is_finite() {
            return ev;
        }
        let p = Vec2::new(point[0], point[1]);
        let Some((ahead, lateral)) = self.path_offset(pose, leg, p) else {
            return ev;
        };
        if ahead <= 0.0 || lateral.abs() > self.cfg.corridor_m + self.crab_allowance(pose, ahead) {
            return ev;
        }
        // While following a plan, a return that the rest of the plan already
        // passes outside the design safety zone needs no new turn: it is mapped,
        // and any later plan is checked against it.
        let mut lateral = lateral;
        if let Phase::Follow { .. } = self.phase {
            if lateral >= self.cfg.safety_s * self.design_speed + HULL_MARGIN_M {
                return ev;
            }
            // The side of the course the point lies on (right positive).
            let u = Vec2::from_heading(pose.course());
            lateral = -(p - Vec2::new(pose.position[0], pose.position[1])).cross(u);
        }
        ev.push(Event::Detection {
            t_s: pose.t_s,
            range_m,
            point,
            lateral_m: lateral,
        });
        // Climbing over a surface: every return of it ahead, higher on it as
        // the climbing beam rises, raises the floor.
        if let Some(f) = self.climb_floor_z {
            let above = point[2]
                - CLIMB_MARGIN_ZONES * (self.cfg.safety_s * self.design_speed + HULL_MARGIN_M);
            self.climb_floor_z = Some(f.min(above.max(leg.z - MAX_CLIMB_ABOVE_LEG_M)));
        }
        let category = TurnCategory::from_distance(range_m).unwrap_or(TurnCategory::I);
        // The turn sweeps the beam: when its returns line up into a surface
        // met obliquely, the way round is along it, toward the end that
        // recedes. A head-on oblique wall shows one spot until the sweep, so
        // the first side was a guess. The reversal must also be the freer
        // turn on the map (a corner of two walls lines up too, and inside a
        // dead end neither way is free), and comes once per turn.
        let mut reverse_to = None;
        if let Phase::Turn {
            side, category: c, ..
        } = self.phase
        {
            self.turn_points.push(p);
            // The turn's returns so far, if (five or more) they line up.
            let surface = if self.turn_points.len() >= 5 {
                let run: Vec<[f64; 2]> = self.turn_points.iter().map(|q| [q.x, q.y]).collect();
                surface_of(&run)
            } else {
                None
            };
            // Vertical avoidance: a surface may be terrain or a wall too long
            // to go round; climb over the highest of it seen so far plus the
            // design safety distance, and keep climbing while the rising beam
            // finds more of it.
            if surface.is_some() {
                // Not compact after all: a surface does not cross.
                if let Some(first) = self.turn_points.first() {
                    let first = *first;
                    self.compact_sightings.retain(|(q, _)| q.dist(first) > 1e-6);
                }
                let above = point[2]
                    - CLIMB_MARGIN_ZONES * (self.cfg.safety_s * self.design_speed + HULL_MARGIN_M);
                let floor = above.max(leg.z - MAX_CLIMB_ABOVE_LEG_M);
                self.climb_floor_z = Some(self.climb_floor_z.map_or(floor, |f| f.min(floor)));
            }
            let c = if category.turn_rate_deg_s() > c.turn_rate_deg_s() {
                category
            } else {
                c
            };
            if let Some(toward) = surface
                .filter(|_| !self.turn_reversed)
                .and_then(|(a, b)| receding_side_of(a, b, Vec2::from_heading(pose.course())))
                .filter(|toward| *toward != side)
            {
                let radius = self.design_speed / c.turn_rate_rad_s();
                let (right, left) = self.arc_clearances(pose, p, radius, mapper);
                let (to, from) = match toward {
                    Side::ChiIncreasing => (right, left),
                    Side::ChiDecreasing => (left, right),
                };
                if to > from {
                    reverse_to = Some(toward);
                }
            }
        }
        match &mut self.phase {
            Phase::Turn {
                category: c,
                last_sensed_s,
                obstacle,
                side,
            } => {
                *last_sensed_s = pose.t_s;
                let mut changed = false;
                if category.turn_rate_deg_s() > c.turn_rate_deg_s() {
                    *c = category;
                    *obstacle = p;
                    changed = true;
                }
                if let Some(toward) = reverse_to {
                    *side = toward;
                    self.turn_reversed = true;
                    changed = true;
                }
                if changed {
                    ev.push(Event::Turn {
                        t_s: pose.t_s,
                        category: *c,
                        rate_deg_s: c.turn_rate_deg_s(),
                        side: *side,
                        distance_m: range_m,
                    });
                }
            }
            _ => {
                let side = self.choose_side(pose, leg, p, lateral, mapper);
                ev.push(Event::Turn {
                    t_s: pose.t_s,
                    category,
                    rate_deg_s: category.turn_rate_deg_s(),
                    side,
                    distance_m: range_m,
                });
                self.phase = Phase::Turn {
                    side,
                    category,
                    last_sensed_s: pose.t_s,
                    obstacle: p,
                };
                self.turn_points.clear();
                self.turn_points.push(p);
                self.turn_reversed = false;
                self.compact_sightings
                    .retain(|(_, t)| pose.t_s - t <= SIGHTING_MEMORY_S);
                // Only an object that appears late: the beam has been looking
                // along this line, and a static object of ordinary brightness
                // would have shown from further out.
                if range_m < MOVER_FIRST_SEEN_M {
                    self.compact_sightings.push((p, pose.t_s));
                }
            }
        }
        ev
    }

    /// The side to turn to on a new return at `p` (lateral offset `lateral`
    /// from the path, right positive). First the map: the turn is flown on
    /// both sides, at the rate the range calls for, through
    /// [`SIDE_ARC_RAD`] of heading, against every mapped point and the
    /// unseen continuations and bridges (`mapper.rs`); when one side's arc
    /// comes nearer to any of them than [`SIDE_NEAR_S`] of flight and the
    /// other keeps [`SIDE_MARGIN_M`] more, that other side wins — the free
    /// side. Otherwise the paper's rule: away from the obstacle's side of the
    /// path; on the path, toward the side with fewer mapped points within
    /// 300 m ahead; on a tie, toward the waypoint's side; on the waypoint's
    /// line, to the right (χ increasing).
    fn choose_side(&self, pose: &Pose, leg: &Leg, p: Vec2, lateral: f64, mapper: &Mapper) -> Side {
        let here = Vec2::new(pose.position[0], pose.position[1]);
        let range = p.dist(here);
        let category = TurnCategory::from_distance(range).unwrap_or(TurnCategory::I);
        let radius = self.design_speed / category.turn_rate_rad_s();
        let (right, left) = self.arc_clearances(pose, p, radius, mapper);
        let near = SIDE_NEAR_S * self.design_speed;
        if right.min(left) < near && (right - left).abs() > SIDE_MARGIN_M {
            return if right > left {
                Side::ChiIncreasing
            } else {
                Side::ChiDecreasing
            };
        }
        if lateral.abs() > self.cfg.side_deadband_m {
            // Obstacle to the right (lateral > 0) → turn left (χ decreasing).
            return if lateral > 0.0 {
                Side::ChiDecreasing
            } else {
                Side::ChiIncreasing
            };
        }
        let u = match self.phase {
            Phase::Mission => leg.dir(),
            _ => Vec2::from_heading(pose.course()),
        };
        let (mut left_n, mut right_n) = (0usize, 0usize);
        for q in mapper.points() {
            let r = Vec2::new(q[0], q[1]) - here;
            let off = -r.cross(u);
            // A point on the path itself is on neither side.
            if r.norm() > 300.0 || r.dot(u) < 0.0 || off.abs() <= self.cfg.side_deadband_m {
                continue;
            }
            if off > 0.0 {
                right_n += 1;
            } else {
                left_n += 1;
            }
        }
        if right_n != left_n {
            return if right_n > left_n {
                Side::ChiDecreasing
            } else {
                Side::ChiIncreasing
            };
        }
        // Toward the waypoint: the way back is shorter on its side.
        let to_wp = leg.to - here;
        if -to_wp.cross(u) < -self.cfg.side_deadband_m {
            Side::ChiDecreasing
        } else {
            Side::ChiIncreasing
        }
    }

    /// How near a turn of radius `radius` from `pose`, through
    /// [`SIDE_ARC_RAD`] of heading, comes to anything mapped, the new return
    /// `p`, or the unseen continuations and bridges, m: (right, left).
    fn arc_clearances(&self, pose: &Pose, p: Vec2, radius: f64, mapper: &Mapper) -> (f64, f64) {
        let here = Vec2::new(pose.position[0], pose.position[1]);
        let mut obstacles = PointSet::from_points(
            mapper
                .points()
                .iter()
                .filter(|q| (q[0] - here.x).hypot(q[1] - here.y) <= 400.0)
                .map(|q| [q[0], q[1]]),
        );
        obstacles.extend([[p.x, p.y]]);
        obstacles.extend(mapper.surface_extensions([here.x, here.y], 400.0));
        obstacles.extend(mapper.unseen_bridges([here.x, here.y], 400.0));
        let arc = |side: Side| {
            let samples = arc_samples(here, pose.course(), side, radius, SIDE_ARC_RAD);
            obstacles.min_distance(&samples, QUERY_CAP_M)
        };
        (arc(Side::ChiIncreasing), arc(Side::ChiDecreasing))
    }

    /// The nearest `samples` (flown in order at `v` from `now`) come to
    /// where a compact sighting could be by the time each is reached, if it
    /// crosses at [`MOVER_SPEED_MPS`], m.
    fn mover_margin(&self, samples: &[Vec2], v: f64, now: f64, mapper: &Mapper) -> f64 {
        // A lone compact object may be a mover; one with other objects
        // mapped round it (a forest, a row, a second tower) is taken to be
        // part of a static group: there the wider detour the allowance asks
        // for leads into what has not been seen.
        let lone: Vec<(Vec2, f64)> = self
            .compact_sightings
            .iter()
            .filter(|(seen, _)| {
                !mapper.points().iter().any(|p| {
                    let d = Vec2::new(p[0], p[1]).dist(*seen);
                    d > LONE_RADIUS_OWN_M && d <= LONE_RADIUS_M
                })
            })
            .copied()
            .collect();
        if lone.is_empty() {
            return f64::INFINITY;
        }
        let mut best = f64::INFINITY;
        let mut along = 0.0;
        let mut prev: Option<Vec2> = None;
        for q in samples {
            if let Some(p) = prev {
                along += p.dist(*q);
            }
            prev = Some(*q);
            let t = now + along / v.max(1.0);
            for (seen, t_seen) in &lone {
                let drift = (MOVER_SPEED_MPS * (t - t_seen).max(0.0)).min(MOVER_MAX_DRIFT_M);
                best = best.min(q.dist(*seen) - drift);
            }
        }
        best
    }

    /// One control step at `pose`: returns what to command and the events.
    pub fn step(&mut self, pose: &Pose, leg: &Leg, mapper: &Mapper) -> (Output, Vec<Event>) {
        self.speed = pose.ground_speed().max(1.0);
        self.design_speed = design_speed(pose, self.cfg.airspeed_mps);
        let mut ev = Vec::new();
        let here = Vec2::new(pose.position[0], pose.position[1]);
        let climb_vz = -self.speed * CLIMB_RAD.sin();
        let below_floor = self
            .climb_floor_z
            .is_some_and(|f| pose.position[2] > f + 1.0);
        let vz = if below_floor {
            climb_vz
        } else if self.climb_floor_z.is_some() {
            // At the floor: hold it.
            0.0
        } else {
            ((pose.position[2] - leg.z) * -0.2).clamp(-2.0, 2.0)
        };
        // Replace a finished plan or decide to plan.
        let mut next: Option<Phase> = None;
        if let Phase::Turn {
            side,
            last_sensed_s,
            obstacle,
            ..
        } = self.phase
            && pose.t_s - last_sensed_s >= self.cfg.clear_s
        {
            match self.plan(pose, leg, side, obstacle, mapper) {
                Ok((path, e)) => {
                    ev.push(e);
                    next = Some(Phase::Follow { path });
                }
                Err(reason) => {
                    // Try again after another clear interval; keep turning meanwhile.
                    if let Phase::Turn { last_sensed_s, .. } = &mut self.phase {
                        *last_sensed_s = pose.t_s;
                    }
                    ev.push(Event::PlanRejected {
                        t_s: pose.t_s,
                        reason,
                    });
                }
            }
        }
        match &mut self.phase {
            Phase::Mission | Phase::Turn { .. } => {}
            Phase::Follow { path } => {
                path.update_progress(here, 60.0);
                if path.remaining() <= self.cfg.handback_s * self.speed {
                    ev.push(Event::Handback {
                        t_s: pose.t_s,
                        position: pose.position,
                    });
                    next = Some(Phase::Mission);
                    self.climb_floor_z = None;
                }
            }
        }
        if let Some(n) = next {
            self.phase = n;
        }
        match &self.phase {
            Phase::Follow { path } => {
                let look = (self.cfg.lookahead_s * self.speed).max(20.0);
                let target = path.point_at(path.progress() + look);
                let d = target - here;
                let bearing = d.heading();
                let eta = wrap_pi(bearing - pose.course());
                let yaw_rate = (2.0 * self.speed * eta.sin() / look)
                    .clamp(-self.cfg.max_turn_rate, self.cfg.max_turn_rate);
                let u = Vec2::from_heading(bearing);
                (
                    Output::Velocity {
                        v: [u.x * self.speed, u.y * self.speed, vz],
                        yaw_rate,
                    },
                    ev,
                )
            }
            // A level turn holds altitude in the bench (vz 0: yaw rate only).
            Phase::Turn { side, category, .. } => (
                Output::TurnRate {
                    rate: side_sign(*side) * category.turn_rate_rad_s(),
                    vz: if below_floor { climb_vz } else { 0.0 },
                },
                ev,
            ),
            Phase::Mission => (Output::Mission, ev),
        }
    }

    /// Plans the way back (strategy-specific) and checks it against the map.
    fn plan(
        &self,
        pose: &Pose,
        leg: &Leg,
        side: Side,
        obstacle: Vec2,
        mapper: &Mapper,
    ) -> Result<(FollowPath, Event), String> {
        match self.cfg.strategy {
            Strategy::Pattern => self.plan_pattern(pose, leg, side, obstacle, mapper),
            Strategy::Astar => self.plan_astar(pose, leg, mapper),
        }
    }

    fn plan_pattern(
        &self,
        pose: &Pose,
        leg: &Leg,
        side: Side,
        obstacle: Vec2,
        mapper: &Mapper,
    ) -> Result<(FollowPath, Event), String> {
        let v = self.speed;
        let here = Vec2::new(pose.position[0], pose.position[1]);
        let u = leg.dir();
        // Candidate critical points: the obstacle that started the turn and
        // one representative (the first seen) of every 10 m cluster of mapped
        // points between us and the waypoint. For each, both sides and several
        // abeam clearances are planned with `pattern::plan`; every candidate
        // is checked against *all* mapped points and the shortest that keeps
        // the design safety time wins (the current side breaks ties), so a
        // gap between obstacles is used when it is wide enough.
        // Unseen space is not free: the unseen continuations of the surfaces
        // seen (mapper.rs) count as mapped points for the check, and their
        // far ends are critical points to plan around.
        let extensions = mapper.surface_extensions([here.x, here.y], PLAN_RADIUS_M);
        let unseen = PointSet::from_points(
            extensions
                .iter()
                .copied()
                .chain(mapper.unseen_bridges([here.x, here.y], PLAN_RADIUS_M)),
        );
        let mut criticals: Vec<Vec2> = vec![obstacle];
        for q in extensions
            .iter()
            .map(|e| [e[0], e[1], 0.0])
            .chain(mapper.points().iter().copied())
        {
            let qv = Vec2::new(q[0], q[1]);
            let along = (qv - here).dot(u);
            let to_wp = (leg.to - qv).dot(u);
            if along < -50.0 || to_wp < -50.0 || qv.dist(here) > PLAN_RADIUS_M {
                continue;
            }
            if criticals.iter().all(|c| c.dist(qv) > 10.0) && criticals.len() < 24 {
                criticals.push(qv);
            }
        }
        let mut best: Option<(f64, FollowPath, Event)> = None;
        let mut closest = (f64::INFINITY, f64::NEG_INFINITY, String::new());
        // First with the allowance for compact sightings that may be
        // crossing movers; when no plan keeps it (an obstacle met late, as in
        // FIG. 14), the paper's check alone.
        for with_movers in [true, false] {
            if best.is_some() || (!with_movers && self.compact_sightings.is_empty()) {
                break;
            }
            closest = (f64::INFINITY, f64::NEG_INFINITY, String::new());
            for critical in &criticals {
                for s in [side, opposite(side)] {
                    for factor in [0.55, 0.75, 1.0, 1.4, 2.0] {
                        let mut sc = Scenario::new(here, pose.course(), *critical, leg.to, v);
                        sc.leg_heading_rad = u.heading();
                        sc.side = s;
                        sc.abeam_clearance_m = self.cfg.abeam_s * v * factor;
                        let Ok(plan) = pattern::plan(&sc) else {
                            continue;
                        };
                        // Fly the rest of the turn too: it is part of the path. It is
                        // followed as Bézier arcs, not left to the pursuit: a long
                        // turn's chord cuts across the inside of the turn, which is
                        // where the pattern has not checked.
                        let mut sections = arc_sections(
                            here,
                            pose.course(),
                            plan.turn_end_heading_rad,
                            s,
                            v / plan.category.turn_rate_rad_s(),
                        );
                        sections.extend(plan.sections.iter().copied());
                        let Some(path) = FollowPath::new(&sections) else {
                            continue;
                        };
                        let omega = plan.category.turn_rate_rad_s();
                        let mut samples =
                            turn_samples(here, pose.course(), plan.turn_end, s, v / omega);
                        samples.extend(path.samples(3.0));
                        let d = min_distance_to_map(&samples, mapper)
                            .min(unseen.min_distance(&samples, QUERY_CAP_M))
                            .min(if with_movers {
                                self.mover_margin(&samples, v, pose.t_s, mapper)
                            } else {
                                f64::INFINITY
                            });
                        // Judged at the fastest ground speed the plan may see: a
                        // leg flown downwind is faster than the present one.
                        let t = d / self.design_speed;
                        if t < self.cfg.safety_s {
                            if t > closest.1 {
                                closest = (d, t, format!("{:?}", plan.choice));
                            }
                            continue;
                        }
                        // Prefer the side already turning to: switching costs a reversal.
                        let cost = plan.length_m + if s == side { 0.0 } else { 60.0 };
                        if best.as_ref().is_some_and(|b| b.0 <= cost) {
                            continue;
                        }
                        best = Some((
                            cost,
                            path,
                            Event::Plan {
                                t_s: pose.t_s,
                                strategy: Strategy::Pattern,
                                choice: Some(plan.choice),
                                sections: plan.sections.len(),
                                min_distance_m: d,
                                safety_time_s: t,
                                length_m: plan.length_m,
                            },
                        ));
                    }
                }
            }
        }
        let pattern_failed = match best {
            Some((_, path, ev)) => return Ok((path, ev)),
            None if closest.1.is_finite() => format!(
                "best {} plan of {} critical point(s) passes {:.1} m ({:.2} s) from a mapped point, below {:.1} s",
                closest.2,
                criticals.len(),
                closest.0,
                closest.1,
                self.cfg.safety_s
            ),
            None => "no pattern plan from here".into(),
        };
        // The pattern goes round one critical point, abeam across the leg:
        // along a long wall oblique to the leg every such plan crosses the
        // wall's seen or unseen stretch. A* on the map, with the unseen
        // stretches blocked as the mapped cells are, finds the way round
        // the end.
        if unseen.is_empty() {
            return Err(pattern_failed);
        }
        self.plan_astar_with(pose, leg, mapper, &unseen)
            .map_err(|astar| format!("{pattern_failed}; A* with the unseen stretches: {astar}"))
    }

    fn plan_astar(
        &self,
        pose: &Pose,
        leg: &Leg,
        mapper: &Mapper,
    ) -> Result<(FollowPath, Event), String> {
        self.plan_astar_with(pose, leg, mapper, &PointSet::new())
    }

    /// A* on the map, with the cells near `unseen` (points of unseen
    /// stretches that may be surface) blocked like mapped ones.
    fn plan_astar_with(
        &self,
        pose: &Pose,
        leg: &Leg,
        mapper: &Mapper,
        unseen: &PointSet,
    ) -> Result<(FollowPath, Event), String> {
        let v = self.speed;
        let g = mapper.grid();
        let res = g.resolution();
        let (rows, cols) = (g.rows(), g.cols());
        // The map holds only what the beam has met: an obstacle extends past
        // its mapped points, so the blocked radius adds half a second of
        // flight to the design safety distance.
        let safe = (self.cfg.safety_s + 0.5) * self.design_speed;
        // Blocked within the hard safety radius; a cost that falls off up to
        // twice that radius keeps the path well clear where it can.
        let sq = mapper.edt().squared_distances();
        let mut blocked = vec![false; rows * cols];
        let mut penalty = vec![0f32; rows * cols];
        for (i, d2) in sq.iter().enumerate() {
            let d = if *d2 == u32::MAX {
                f64::INFINITY
            } else {
                f64::from(*d2).sqrt() * res
            };
            if let (Some(b), Some(p)) = (blocked.get_mut(i), penalty.get_mut(i)) {
                *b = d < safe;
                if d < 2.0 * safe {
                    *p = (40.0 * (2.0 * safe - d) / safe) as f32;
                }
            }
        }
        for q in unseen.points() {
            stamp_disc(g, &mut blocked, q, safe);
        }
        let here = Vec2::new(pose.position[0], pose.position[1]);
        // Start a little ahead: the aircraft cannot turn on the spot.
        let start_pt = here + Vec2::from_heading(pose.course()) * (v * 1.0);
        let start = g
            .world_to_cell(start_pt.x, start_pt.y)
            .ok_or("start outside the map")?;
        let goal = g
            .world_to_cell(leg.to.x, leg.to.y)
            .ok_or("waypoint outside the map")?;
        for c in [start, goal] {
            if let Some(b) = blocked.get_mut(c.0 * cols + c.1) {
                *b = false;
            }
        }
        let view = GridView::new(rows, cols, &blocked)
            .map_err(|e| e.to_string())?
            .with_clearance(&penalty)
            .map_err(|e| e.to_string())?;
        let mut searcher = Searcher::new();
        let opts = Options {
            heuristic: Heuristic::Octile,
            costs: Costs::default(),
            ..Default::default()
        };
        let result = searcher
            .search(&view, start, goal, &opts)
            .map_err(|e| e.to_string())?
            .path
            .ok_or("no path on the map")?;
        // Cells → world points, thinned to every ~40 m.
        let mut pts: Vec<Vec2> = vec![here];
        let step = (40.0 / res).max(1.0) as usize;
        for (i, (r, c)) in result.cells.iter().enumerate() {
            if (i % step == 0 || i + 1 == result.cells.len())
                && let Some([x, y]) = g.cell_center(*r, *c)
            {
                pts.push(Vec2::new(x, y));
            }
        }
        if let Some(last) = pts.last_mut() {
            *last = leg.to;
        }
        let kappa = self.cfg.max_turn_rate / v;
        let mut sections = Vec::new();
        let mut heading = pose.course();
        for w in pts.windows(2) {
            let (a, b) = match w {
                [a, b] => (*a, *b),
                _ => continue,
            };
            if a.dist(b) < 1.0 {
                continue;
            }
            let end_heading = (b - a).heading();
            if let Ok(pc) = CubicBezier::from_pose(a, heading, b, Some(end_heading), kappa) {
                heading = end_heading;
                sections.push(pc.curve);
            }
        }
        let path = FollowPath::new(&sections).ok_or("degenerate A* path")?;
        let samples = path.samples(3.0);
        let d =
            min_distance_to_map(&samples, mapper).min(unseen.min_distance(&samples, QUERY_CAP_M));
        let t = d / self.design_speed;
        if t < pattern::SAFETY_THRESHOLD_S {
            return Err(format!(
                "A* path passes {d:.1} m ({t:.2} s) from a mapped point"
            ));
        }
        Ok((
            path.clone(),
            Event::Plan {
                t_s: pose.t_s,
                strategy: Strategy::Astar,
                choice: None,
                sections: sections.len(),
                min_distance_m: d,
                safety_time_s: t,
                length_m: path.length(),
            },
        ))
    }
}

/// The fastest ground speed the aircraft may fly at in the present wind, m/s:
/// V + |w|, with the wind w = g − V·ĥ from the ground velocity g, the heading
/// ĥ and the airspeed `airspeed` (ASSUMPTION: the configured cruise airspeed,
/// since `saa fly` hears no airspeed sensor; a slower aircraft only makes the
/// estimate conservative). Turned downwind the aircraft flies at V + |w|
/// (21.3 m/s in a 6 m/s wind), so a plan's distances are judged at that
/// speed. Never below the present ground speed.
pub fn design_speed(pose: &Pose, airspeed: f64) -> f64 {
    let h = Vec2::from_heading(pose.attitude[2]);
    let g = Vec2::new(pose.velocity[0], pose.velocity[1]);
    let w = g - h * airspeed;
    (airspeed + w.norm()).max(g.norm())
}

/// Largest crab angle credited to wind, rad. ASSUMPTION: crosswinds up to
/// half the airspeed (7.6 m/s at the P 200's 15.3 m/s, above the 3–8 m/s the
/// encounter scenes fly in); a beam further off the velocity than asin(½) =
/// 30° is a mount or a manoeuvre, not crab, and gets no allowance beyond it.
pub const MAX_CRAB_RAD: f64 = std::f64::consts::FRAC_PI_6;

/// The extra corridor half-width, m, for a return `ahead` metres out when
/// the heading is `heading` and the ground course `course` (rad): `ahead ·
/// tan(min(|heading − course|, MAX_CRAB_RAD))`.
pub fn crab_allowance_m(heading: f64, course: f64, ahead: f64) -> f64 {
    let crab = wrap_pi(heading - course).abs().min(MAX_CRAB_RAD);
    ahead.max(0.0) * crab.tan()
}

/// Ahead distance and signed lateral offset (right positive) of `p` from the
/// nearest of the lines through `here` along the unit directions `dirs`
/// (first one wins ties). A line the point lies behind counts only if none
/// has it ahead. `dirs` must not be empty (it returns an infinite offset).
pub fn corridor_offset(here: Vec2, dirs: &[Vec2], p: Vec2) -> (f64, f64) {
    let r = p - here;
    let mut best = (f64::NEG_INFINITY, f64::INFINITY);
    for u in dirs {
        let (ahead, lateral) = (r.dot(*u), -r.cross(*u));
        let better = match (ahead > 0.0, best.0 > 0.0) {
            (true, false) => true,
            (false, true) => false,
            _ => lateral.abs() < best.1.abs(),
        };
        if better {
            best = (ahead, lateral);
        }
    }
    best
}

/// Marks the cells of `blocked` (row-major over `g`) within `radius` of `q`.
fn stamp_disc(g: &crate::grid::OccupancyGrid, blocked: &mut [bool], q: [f64; 2], radius: f64) {
    let res = g.resolution();
    let n = (radius / res).ceil() as i64;
    let cols = g.cols();
    for i in -n..=n {
        for j in -n..=n {
            let (dx, dy) = (i as f64 * res, j as f64 * res);
            if dx * dx + dy * dy > radius * radius {
                continue;
            }
            if let Some((r, c)) = g.world_to_cell(q[0] + dx, q[1] + dy)
                && let Some(b) = blocked.get_mut(r * cols + c)
            {
                *b = true;
            }
        }
    }
}

/// The pattern plans around what is mapped within this distance, m: the
/// whole of a 500–600 m wall met near its middle (its far end is what a plan
/// has to go round), more than the 360 m the sensor reaches.
const PLAN_RADIUS_M: f64 = 600.0;

/// Distance queries against the unseen points look this far, m: beyond it a
/// plan or an arc is as good as clear of them (the design safety zone is
/// 40–55 m, the side choice's nearness 46–60 m).
const QUERY_CAP_M: f64 = 80.0;

/// Heading change over which [`Avoider::choose_side`] flies each side's turn,
/// rad: 120°, more than the turns of the encounters take before the return
/// is planned (the whole turn of TAB. 5's patterns is 90°).
const SIDE_ARC_RAD: f64 = 2.0 * std::f64::consts::FRAC_PI_3;

/// A side's turn arc passing nearer than this to anything mapped (s of flight
/// at the design speed) makes the side choice the map's, not the paper's
/// rule: 3 s, beyond the design safety zone.
const SIDE_NEAR_S: f64 = 3.0;

/// The map picks the side only when the two arcs' clearances differ by more
/// than this, m (two grid cells and the hull: less is noise in the points).
const SIDE_MARGIN_M: f64 = 6.0;

/// The turn from `here` at `course` to the heading `to_heading` on the circle
/// of `radius` to `side`, as cubic Bézier arcs of at most 90° each (control
/// arms 4/3·tan(φ/4)·R: the standard circle approximation, within 0.03 % of
/// the radius). Empty for a turn under 1°.
fn arc_sections(
    here: Vec2,
    course: f64,
    to_heading: f64,
    side: Side,
    radius: f64,
) -> Vec<CubicBezier> {
    let sign = side_sign(side);
    let sweep = (sign * wrap_pi(to_heading - course)).rem_euclid(std::f64::consts::TAU);
    if sweep < 1f64.to_radians() || !radius.is_finite() || radius <= 0.0 {
        return Vec::new();
    }
    let centre = here + Vec2::from_heading(course).perp() * (sign * radius);
    let n = (sweep / std::f64::consts::FRAC_PI_2).ceil().max(1.0) as usize;
    let phi = sweep / n as f64;
    let arm = 4.0 / 3.0 * (phi / 4.0).tan() * radius;
    let a0 = (here - centre).heading();
    let mut out = Vec::with_capacity(n);
    for i in 0..n {
        let (h0, h1) = (
            course + sign * phi * i as f64,
            course + sign * phi * (i + 1) as f64,
        );
        let p0 = centre + Vec2::from_heading(a0 + sign * phi * i as f64) * radius;
        let p3 = centre + Vec2::from_heading(a0 + sign * phi * (i + 1) as f64) * radius;
        let p1 = p0 + Vec2::from_heading(h0) * arm;
        let p2 = p3 - Vec2::from_heading(h1) * arm;
        match CubicBezier::new(p0, p1, p2, p3) {
            Ok(c) => out.push(c),
            Err(_) => return Vec::new(),
        }
    }
    out
}

/// Points every 3 m along a turn of `sweep` rad from `here` at `course` on
/// the circle of `radius` to `side`.
fn arc_samples(here: Vec2, course: f64, side: Side, radius: f64, sweep: f64) -> Vec<Vec2> {
    let sign = side_sign(side);
    let centre = here + Vec2::from_heading(course).perp() * (sign * radius);
    let a0 = (here - centre).heading();
    let n = ((sweep * radius) / 3.0).ceil().max(1.0) as usize;
    (0..=n)
        .map(|i| centre + Vec2::from_heading(a0 + sign * sweep * i as f64 / n as f64) * radius)
        .collect()
}

fn opposite(s: Side) -> Side {
    match s {
        Side::ChiIncreasing => Side::ChiDecreasing,
        Side::ChiDecreasing => Side::ChiIncreasing,
    }
}

/// Points along the rest of the turn from `here` (course `course`) to
/// `turn_end` on the circle of `radius` to the side `side`.
fn turn_samples(here: Vec2, course: f64, turn_end: Vec2, side: Side, radius: f64) -> Vec<Vec2> {
    let sign = side_sign(side);
    let centre = here + Vec2::from_heading(course).perp() * (sign * radius);
    let a0 = (here - centre).heading();
    let a1 = (turn_end - centre).heading();
    let sweep = (sign * wrap_pi(a1 - a0)).rem_euclid(std::f64::consts::TAU);
    arc_samples(here, course, side, radius, sweep)
}

fn wrap_pi(a: f64) -> f64 {
    (a + std::f64::consts::PI).rem_euclid(std::f64::consts::TAU) - std::f64::consts::PI
}
