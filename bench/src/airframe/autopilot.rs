//! The internal autopilot: flies the scene's mission (line-following of each
//! leg, altitude hold, waypoint acceptance) or its scripted manoeuvre, circles
//! a point when told to (Hold, Return home, reposition: a loiter circle of a
//! given radius), and yields to externally supplied commands in override mode.

use thiserror::Error;

use crate::scene::{Manoeuvre, Mission, Vec3, Vehicle, Waypoint};

use super::command::{FlightCommand, Lateral, Vertical};
use super::guidance::{self, course_to, horizontal_distance, leg_geometry};
use super::kinematics::{Airframe, AirframeConfig};
use super::state::AirframeState;

/// Times within this of a scripted switch count as at the switch, seconds
/// (absorbs the airframe clock's snapping to its 10 ms grid).
const SWITCH_EPS_S: f64 = 1e-6;

/// The line-following length scale is L = LINE_SCALE·V_g/k: the linearised
/// cross-track loop ë + k·ė + (2/3)·k·(V_g/L)·e = 0 then has the damping
/// ζ = √(3·LINE_SCALE/8) ≈ 1.06 for 3 (no overshoot, fast settling).
const LINE_SCALE: f64 = 3.0;

/// Something the autopilot did, for logs, MAVLink MISSION_ITEM_REACHED and scoring.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum AutopilotEvent {
    /// Waypoint `index` was reached at time `t_s`.
    WaypointReached {
        /// Index into the mission's waypoints.
        index: usize,
        /// Simulated time, seconds.
        t_s: f64,
    },
    /// The last waypoint (or the scripted manoeuvre) is done.
    MissionComplete {
        /// Simulated time, seconds.
        t_s: f64,
    },
}

/// A circle the autopilot flies: the centre (its `z` is the altitude held) and a
/// signed radius (positive = clockwise seen from above, as PX4's NAV_LOITER_RAD
/// and ArduPilot's WP_LOITER_RAD). A radius the airframe cannot turn is widened
/// to the smallest it can ([`Autopilot::min_orbit_radius_m`]).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Orbit {
    /// Centre, NED metres; z is the altitude flown.
    pub center: Vec3,
    /// Signed radius, metres.
    pub radius_m: f64,
}

/// Why the autopilot circles (what the vehicle reports as its mode).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum OrbitPurpose {
    /// Hold / loiter where the mode was entered.
    Hold,
    /// Fly to a commanded point and circle it (DO_REPOSITION, ArduPilot GUIDED).
    Reposition,
    /// Return home at the return altitude and circle there.
    Return,
}

/// What the autopilot navigates by when no external command overrides it.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Navigation {
    /// The mission (or the scene's manoeuvre).
    Mission,
    /// A loiter circle.
    Orbit {
        /// The circle.
        orbit: Orbit,
        /// Why.
        purpose: OrbitPurpose,
    },
}

/// Errors of autopilot requests.
#[derive(Debug, Clone, PartialEq, Eq, Error)]
pub enum AutopilotError {
    /// `set_current` asked for a waypoint the mission does not have.
    #[error("autopilot: set_current({index}): the mission has {count} waypoints")]
    NoSuchWaypoint {
        /// Requested index.
        index: usize,
        /// Number of waypoints in the mission.
        count: usize,
    },
}

/// Parameters of the guidance law; defaults in `docs/airframe.md`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct AutopilotConfig {
    /// Approach angle χ_∞ of the line-following law far from the leg, radians (60°).
    pub approach_angle_rad: f64,
    /// Lower bound of the law's length scale L, metres; L = max(this, 3·V_g/k).
    pub min_line_scale_m: f64,
    /// Heading gain the airframe uses (must match [`AirframeConfig::heading_gain_per_s`]), 1/s.
    pub heading_gain_per_s: f64,
}

impl Default for AutopilotConfig {
    fn default() -> Self {
        Self {
            approach_angle_rad: 60f64.to_radians(),
            min_line_scale_m: 20.0,
            heading_gain_per_s: AirframeConfig::default().heading_gain_per_s,
        }
    }
}

/// How the current leg is flown.
#[derive(Debug, Clone, Copy, PartialEq)]
enum Leg {
    /// Line-following from the previous waypoint.
    Line { from: Vec3 },
    /// Direct-to from where the leg began (first leg, after `set_current(0)` or a resume);
    /// `None` until the next `command` records the position.
    Direct { from: Option<Vec3> },
}

/// The internal autopilot.
#[derive(Debug, Clone)]
pub struct Autopilot {
    waypoints: Vec<Waypoint>,
    manoeuvre: Option<Manoeuvre>,
    config: AutopilotConfig,
    /// Effective heading gain k (capped by the vehicle's turn lag), 1/s.
    heading_gain: f64,
    current: Option<usize>,
    leg: Leg,
    /// Course and altitude held after the mission: set on completion.
    hold: Option<(f64, f64)>,
    complete: bool,
    override_cmd: Option<FlightCommand>,
    events: Vec<AutopilotEvent>,
    nav: Navigation,
    /// Airspeed target of every command the autopilot makes (DO_CHANGE_SPEED), m/s.
    airspeed_mps: Option<f64>,
    /// The vehicle's turn-rate limit, rad/s (for the smallest flyable circle).
    max_turn_rps: f64,
}

impl Autopilot {
    /// An autopilot for the mission; a manoeuvre, if given, is flown instead of it.
    pub fn new(mission: &Mission, manoeuvre: Option<Manoeuvre>, vehicle: &Vehicle) -> Self {
        Self::with_config(mission, manoeuvre, vehicle, AutopilotConfig::default())
    }

    /// As [`Autopilot::new`] with explicit guidance parameters.
    pub fn with_config(
        mission: &Mission,
        manoeuvre: Option<Manoeuvre>,
        vehicle: &Vehicle,
        config: AutopilotConfig,
    ) -> Self {
        let k = if config.heading_gain_per_s.is_finite() && config.heading_gain_per_s > 0.0 {
            config.heading_gain_per_s
        } else {
            1.0
        };
        let lag = if vehicle.turn_lag_s.is_finite() {
            vehicle.turn_lag_s.max(0.0)
        } else {
            0.0
        };
        let heading_gain = if lag > 0.0 { k.min(0.25 / lag) } else { k };
        let waypoints = mission.waypoints.clone();
        let current = if manoeuvre.is_none() && !waypoints.is_empty() {
            Some(0)
        } else {
            None
        };
        Self {
            waypoints,
            manoeuvre,
            config,
            heading_gain,
            current,
            leg: Leg::Direct { from: None },
            hold: None,
            complete: false,
            override_cmd: None,
            events: Vec::new(),
            nav: Navigation::Mission,
            airspeed_mps: None,
            max_turn_rps: if vehicle.max_turn_rate_rps.is_finite() {
                vehicle.max_turn_rate_rps.abs()
            } else {
                0.0
            },
        }
    }

    /// What the autopilot navigates by.
    pub fn navigation(&self) -> Navigation {
        self.nav
    }

    /// Circle `orbit` for `purpose` from now on (until [`Autopilot::fly_mission`]).
    /// Waypoints are not checked while circling (PX4 and ArduPilot leave the mission paused).
    pub fn orbit(&mut self, orbit: Orbit, purpose: OrbitPurpose) {
        if orbit.center.iter().all(|c| c.is_finite()) && orbit.radius_m.is_finite() {
            self.nav = Navigation::Orbit { orbit, purpose };
        }
    }

    /// Changes the altitude of the circle being flown; false when not circling.
    pub fn set_orbit_altitude(&mut self, z_m: f64) -> bool {
        match &mut self.nav {
            Navigation::Orbit { orbit, .. } if z_m.is_finite() => {
                orbit.center.z = z_m;
                true
            }
            _ => false,
        }
    }

    /// Back to the mission: direct-to the current waypoint from here.
    pub fn fly_mission(&mut self) {
        if self.nav != Navigation::Mission {
            self.nav = Navigation::Mission;
            if self.current.is_some() {
                self.leg = Leg::Direct { from: None };
            }
        }
    }

    /// Replaces the mission (an upload): flown from its first waypoint, direct-to
    /// from here, when the autopilot next flies the mission; the navigation mode is kept.
    pub fn set_mission(&mut self, mission: &Mission) {
        self.waypoints = mission.waypoints.clone();
        self.current = if self.manoeuvre.is_none() && !self.waypoints.is_empty() {
            Some(0)
        } else {
            None
        };
        self.leg = Leg::Direct { from: None };
        self.hold = None;
        self.complete = false;
    }

    /// The airspeed every autopilot command asks for (`None`: keep the current one).
    pub fn set_airspeed(&mut self, airspeed_mps: Option<f64>) {
        self.airspeed_mps = airspeed_mps.filter(|v| v.is_finite() && *v > 0.0);
    }

    /// The smallest circle the airframe can fly at `airspeed_mps`: V / (0.9 ω_max)
    /// (a 10 % margin leaves the guidance room to correct), metres.
    pub fn min_orbit_radius_m(&self, airspeed_mps: f64) -> f64 {
        if self.max_turn_rps > 0.0 && airspeed_mps.is_finite() {
            airspeed_mps.abs() / (0.9 * self.max_turn_rps)
        } else {
            0.0
        }
    }

    /// The radius actually flown for a requested signed radius (widened to the smallest flyable).
    pub fn flown_radius_m(&self, radius_m: f64, airspeed_mps: f64) -> f64 {
        let dir = if radius_m < 0.0 { -1.0 } else { 1.0 };
        dir * radius_m
            .abs()
            .max(self.min_orbit_radius_m(airspeed_mps))
            .max(1.0)
    }

    /// Index of the waypoint being flown to; `None` when complete or flying a manoeuvre.
    pub fn current_waypoint(&self) -> Option<usize> {
        self.current
    }

    /// Make `index` the current waypoint (MAVLink MISSION_SET_CURRENT): its leg
    /// starts at the previous waypoint, or direct-to from here for index 0.
    pub fn set_current(&mut self, index: usize) -> Result<(), AutopilotError> {
        if index >= self.waypoints.len() {
            return Err(AutopilotError::NoSuchWaypoint {
                index,
                count: self.waypoints.len(),
            });
        }
        self.current = Some(index);
        self.complete = false;
        self.hold = None;
        self.leg = match index.checked_sub(1).and_then(|i| self.waypoints.get(i)) {
            Some(prev) => Leg::Line {
                from: prev.position,
            },
            None => Leg::Direct { from: None },
        };
        Ok(())
    }

    /// The mission (or manoeuvre) is done.
    pub fn mission_complete(&self) -> bool {
        self.complete
    }

    /// Hand control to an external command (the FSW's setpoints); flown until [`Autopilot::resume`].
    /// While overridden, a waypoint counts as reached only inside its acceptance radius.
    pub fn set_override(&mut self, cmd: FlightCommand) {
        self.override_cmd = Some(cmd);
    }

    /// Commands come from outside.
    pub fn is_overridden(&self) -> bool {
        self.override_cmd.is_some()
    }

    /// Take control back and resume the mission: direct-to the current waypoint from here.
    pub fn resume(&mut self) {
        if self.override_cmd.take().is_some() && self.current.is_some() {
            self.leg = Leg::Direct { from: None };
        }
    }

    /// Drain the events since the last call.
    pub fn take_events(&mut self) -> Vec<AutopilotEvent> {
        std::mem::take(&mut self.events)
    }

    /// Time of the next scripted command change after `t_s`, seconds, so a
    /// caller can cut its step there ([`advance`] does).
    pub fn next_switch_s(&self, t_s: f64) -> Option<f64> {
        if self.override_cmd.is_some() || self.nav != Navigation::Mission {
            return None;
        }
        let Some(Manoeuvre::SteadyTurn {
            start_s,
            duration_s,
            ..
        }) = self.manoeuvre
        else {
            return None;
        };
        let end = start_s + duration_s.max(0.0);
        [start_s, end]
            .into_iter()
            .find(|&s| s.is_finite() && s > t_s + SWITCH_EPS_S)
    }

    /// The command for the coming step, given the current state.
    pub fn command(&mut self, state: &AirframeState) -> FlightCommand {
        if let Some(cmd) = self.override_cmd {
            if self.manoeuvre.is_none() {
                self.check_reached(state, true);
            }
            return cmd;
        }
        let cmd = self.own_command(state);
        match self.airspeed_mps {
            Some(v) => cmd.with_airspeed(v),
            None => cmd,
        }
    }

    /// The autopilot's own command: the circle, the manoeuvre or the mission.
    fn own_command(&mut self, state: &AirframeState) -> FlightCommand {
        if let Navigation::Orbit { orbit, .. } = self.nav {
            return self.orbit_command(&orbit, state);
        }
        if let Some(m) = self.manoeuvre {
            return self.manoeuvre_command(m, state);
        }
        self.check_reached(state, false);
        match (self.current, self.hold) {
            (Some(i), _) => self.leg_command(i, state),
            (None, Some((course, z))) => FlightCommand::course_at(course, z),
            (None, None) => {
                // Empty mission: hold what we have.
                let hold = (state.course_rad(), state.position.z);
                self.hold = Some(hold);
                self.finish(state.t_s);
                FlightCommand::course_at(hold.0, hold.1)
            }
        }
    }

    /// The loiter circle: the vector field's course plus its rate fed forward
    /// through the heading law (course + χ̇/k, so the P law turns at χ̇ on the
    /// circle with no steady offset), altitude held at the centre's z.
    fn orbit_command(&self, orbit: &Orbit, state: &AirframeState) -> FlightCommand {
        let r = self.flown_radius_m(orbit.radius_m, state.airspeed_mps);
        let v = state.ground_speed();
        let course = match guidance::orbit_course(&orbit.center, r, &state.position, v) {
            Some((course, rate)) => guidance::wrap_pi(course + rate / self.heading_gain),
            None => state.course_rad(),
        };
        FlightCommand::course_at(course, orbit.center.z)
    }

    fn finish(&mut self, t_s: f64) {
        if !self.complete {
            self.complete = true;
            self.events.push(AutopilotEvent::MissionComplete { t_s });
        }
    }

    /// Straight level flight, a turn at exactly the scripted rate, straight again.
    fn manoeuvre_command(&mut self, m: Manoeuvre, state: &AirframeState) -> FlightCommand {
        let Manoeuvre::SteadyTurn {
            rate_rps,
            start_s,
            duration_s,
        } = m;
        let t = state.t_s;
        let end = start_s + duration_s.max(0.0);
        if t + SWITCH_EPS_S >= end {
            self.finish(t);
            FlightCommand::straight()
        } else if t + SWITCH_EPS_S >= start_s {
            FlightCommand::turn_rate(rate_rps)
        } else {
            FlightCommand::straight()
        }
    }

    /// Where the current leg starts, recording the position for a fresh direct-to leg.
    fn leg_start(&mut self, state: &AirframeState) -> Vec3 {
        match self.leg {
            Leg::Line { from } | Leg::Direct { from: Some(from) } => from,
            Leg::Direct { from: None } => {
                self.leg = Leg::Direct {
                    from: Some(state.position),
                };
                state.position
            }
        }
    }

    /// Advance past every waypoint that counts as reached.
    fn check_reached(&mut self, state: &AirframeState, radius_only: bool) {
        // Each pass either stops or moves on by one waypoint: bounded by their number.
        for _ in 0..=self.waypoints.len() {
            let Some(i) = self.current else { return };
            let Some(wp) = self.waypoints.get(i).cloned() else {
                return;
            };
            let from = self.leg_start(state);
            let radius = if wp.acceptance_radius_m.is_finite() {
                wp.acceptance_radius_m
            } else {
                0.0
            };
            let inside = horizontal_distance(&state.position, &wp.position) <= radius;
            // Passing the plane through the waypoint perpendicular to the leg also counts,
            // so a slightly missed waypoint does not make the aircraft orbit it.
            let passed = leg_geometry(&from, &wp.position, &state.position)
                .is_none_or(|g| g.along_track_m >= g.length_m);
            if !(inside || (!radius_only && passed)) {
                return;
            }
            self.events.push(AutopilotEvent::WaypointReached {
                index: i,
                t_s: state.t_s,
            });
            if i + 1 < self.waypoints.len() {
                self.current = Some(i + 1);
                self.leg = Leg::Line { from: wp.position };
            } else {
                let course = course_to(&from, &wp.position).unwrap_or_else(|| state.course_rad());
                self.current = None;
                self.hold = Some((course, wp.position.z));
                self.finish(state.t_s);
            }
        }
    }

    /// Line-following (or direct-to) toward waypoint `i`, altitude hold at its z.
    fn leg_command(&mut self, i: usize, state: &AirframeState) -> FlightCommand {
        let Some(target) = self.waypoints.get(i).map(|w| w.position) else {
            return FlightCommand::straight();
        };
        let from = self.leg_start(state);
        let course = match self.leg {
            Leg::Line { .. } => match leg_geometry(&from, &target, &state.position) {
                Some(g) => {
                    let v = state.ground_speed().max(1.0);
                    let l = (LINE_SCALE * v / self.heading_gain).max(self.config.min_line_scale_m);
                    guidance::line_following_course(&g, self.config.approach_angle_rad, l)
                }
                None => course_to(&state.position, &target).unwrap_or_else(|| state.course_rad()),
            },
            Leg::Direct { .. } => {
                course_to(&state.position, &target).unwrap_or_else(|| state.course_rad())
            }
        };
        FlightCommand {
            lateral: Lateral::Course { rad: course },
            vertical: Vertical::Altitude { z_m: target.z },
            airspeed_mps: None,
        }
    }

    /// Sets every waypoint's acceptance radius (NAV_ACC_RAD / WP_RADIUS), metres;
    /// a non-finite or negative value is ignored.
    pub fn set_acceptance_radius_m(&mut self, radius_m: f64) {
        if radius_m.is_finite() && radius_m >= 0.0 {
            for w in &mut self.waypoints {
                w.acceptance_radius_m = radius_m;
            }
        }
    }
}

/// Fly `dt_s` seconds on the autopilot: command, step, and cut the step at
/// scripted switch times so a manoeuvre starts and ends exactly on time for
/// any tick length.
pub fn advance(airframe: &mut Airframe, autopilot: &mut Autopilot, dt_s: f64) {
    if !(dt_s.is_finite() && dt_s > 0.0) {
        return;
    }
    let mut remaining = dt_s;
    // A manoeuvre has two switches; the bound only guards against a pathological schedule.
    for _ in 0..8 {
        let cmd = autopilot.command(airframe.state());
        let t = airframe.state().t_s;
        let h = match autopilot.next_switch_s(t) {
            Some(ts) if ts - t < remaining - SWITCH_EPS_S => ts - t,
            _ => remaining,
        };
        airframe.step(&cmd, h);
        remaining -= h;
        if remaining <= SWITCH_EPS_S {
            return;
        }
    }
    let cmd = autopilot.command(airframe.state());
    airframe.step(&cmd, remaining);
}
