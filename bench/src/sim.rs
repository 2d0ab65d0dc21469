//! The simulation core: the world, the airframe on its autopilot and the range
//! finder, advanced together on one integer-microsecond clock.
//!
//! [`Simulation`] is shared by every clock mode: `skybench sim` drives it as
//! fast as possible ([`run_open_loop`]), `serve` paces it to the wall clock and
//! the closed-loop runner steps it in lockstep. Events happen at exact
//! microseconds — control updates on a fixed grid, sensor shots at
//! `k · 10⁶ / rate` — so a run is a pure function of the scene and its seed.

use std::collections::BTreeMap;

use serde::Serialize;

use crate::airframe::{
    Airframe, AirframeError, AirframeState, Autopilot, AutopilotEvent, FlightCommand,
};
use crate::beam::{Beam, BeamError, Shot};
use crate::scene::{Scene, Vec3};
use crate::time::{SimTimeUs, US_PER_S, derive_seed};
use crate::world::{World, WorldError};

/// Default rate of the autopilot's control updates, Hz. Commands are held
/// between updates; the airframe integrates exact arcs within them.
pub const DEFAULT_CONTROL_HZ: u32 = 50;

/// Errors building a simulation from a scene.
#[derive(Debug, thiserror::Error)]
pub enum SimError {
    /// The world could not be built (mesh, shape).
    #[error(transparent)]
    World(#[from] WorldError),
    /// The beam parameters are out of range.
    #[error(transparent)]
    Beam(#[from] BeamError),
    /// The vehicle parameters are out of range.
    #[error(transparent)]
    Airframe(#[from] AirframeError),
    /// An option is out of range.
    #[error("simulation option {what}: {why}")]
    Option {
        /// The option.
        what: &'static str,
        /// What is wrong.
        why: String,
    },
}

/// How to run a simulation.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SimOptions {
    /// Simulated duration, seconds (default: the scene's).
    pub duration_s: Option<f64>,
    /// Autopilot update rate, Hz.
    pub control_hz: u32,
}

impl Default for SimOptions {
    fn default() -> Self {
        Self {
            duration_s: None,
            control_hz: DEFAULT_CONTROL_HZ,
        }
    }
}

/// One shot as `skybench sim --out` writes it: time, vehicle pose, what the
/// device reported and what the beam really met.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct ShotRecord {
    /// Shot number from 0.
    pub index: u64,
    /// Simulated time of the shot, seconds.
    pub t_s: f64,
    /// Vehicle pose at the shot.
    pub vehicle: PoseRecord,
    /// Reported range, metres (two decimals as on the wire), or `null` for no target.
    pub range_m: Option<f64>,
    /// True range of the echo the beam met, or `null` if it met nothing.
    pub truth_range_m: Option<f64>,
    /// World NED point the echo came from.
    pub hit_point: Option<[f64; 3]>,
    /// Obstacle the echo came from.
    pub obstacle: Option<String>,
    /// Fraction of the footprint on that obstacle, 0–1.
    pub coverage: Option<f64>,
    /// The echo was detected.
    pub detected: bool,
    /// The reported range is a false alarm (noise over the threshold, no echo).
    pub false_alarm: bool,
    /// Beam origin (exit aperture), world NED.
    pub beam_origin: [f64; 3],
    /// Nominal beam direction, world NED unit vector.
    pub beam_direction: [f64; 3],
    /// Sub-rays that met anything, of those cast.
    pub sub_ray_hits: usize,
    /// Sub-rays cast.
    pub sub_rays: usize,
}

/// Vehicle pose in a record.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct PoseRecord {
    /// Position, NED metres.
    pub position: [f64; 3],
    /// Heading ψ, degrees from north.
    pub heading_deg: f64,
    /// Climb angle γ, degrees.
    pub climb_deg: f64,
    /// Bank angle, degrees.
    pub bank_deg: f64,
    /// Ground speed, m/s.
    pub ground_speed_mps: f64,
}

impl PoseRecord {
    /// The pose of an airframe state.
    pub fn of(s: &AirframeState) -> Self {
        Self {
            position: arr(&s.position),
            heading_deg: s.heading_rad.to_degrees(),
            climb_deg: s.climb_rad.to_degrees(),
            bank_deg: s.bank_rad.to_degrees(),
            ground_speed_mps: s.ground_speed(),
        }
    }
}

fn arr(v: &Vec3) -> [f64; 3] {
    [v.x, v.y, v.z]
}

impl ShotRecord {
    /// Builds the record of a shot fired at `t_us` from state `s`.
    pub fn new(index: u64, t_us: SimTimeUs, s: &AirframeState, shot: &Shot) -> Self {
        let truth = shot.truth.as_ref();
        Self {
            index,
            t_s: t_us as f64 / US_PER_S as f64,
            vehicle: PoseRecord::of(s),
            range_m: shot.reported_range_m,
            truth_range_m: truth.map(|t| t.range_m),
            hit_point: truth.map(|t| arr(&t.hit_point)),
            obstacle: truth.map(|t| t.obstacle_name.to_string()),
            coverage: truth.map(|t| t.coverage),
            detected: truth.is_some_and(|t| t.detected),
            false_alarm: shot.false_alarm,
            beam_origin: arr(&shot.origin),
            beam_direction: arr(&shot.direction),
            sub_ray_hits: shot.sub_ray_hits,
            sub_rays: shot.sub_rays,
        }
    }
}

/// The world, the airframe, its autopilot and the range finder on one clock.
pub struct Simulation {
    world: World,
    airframe: Airframe,
    autopilot: Autopilot,
    beam: Beam,
    now_us: SimTimeUs,
    control_period_us: SimTimeUs,
    next_control_us: SimTimeUs,
    shot_period_us: f64,
    next_shot_index: u64,
    /// The command held until the next control update.
    command: FlightCommand,
}

/// What happened in one call of [`Simulation::advance_to`].
#[derive(Debug, Default)]
pub struct Advance {
    /// Shots fired, in time order, with the state at each.
    pub shots: Vec<(SimTimeUs, AirframeState, Shot)>,
    /// Autopilot events (waypoints reached, mission complete).
    pub events: Vec<AutopilotEvent>,
}

impl Simulation {
    /// Builds the simulation of a scene at t = 0. Seeds: the beam's noise
    /// from the scene seed, the gust field from a seed derived from it, so the
    /// two streams never share draws.
    pub fn new(scene: &Scene, opts: &SimOptions) -> Result<Self, SimError> {
        if !(1..=10_000).contains(&opts.control_hz) {
            return Err(SimError::Option {
                what: "control_hz",
                why: format!("{} is outside 1–10000 Hz", opts.control_hz),
            });
        }
        Airframe::check_vehicle(&scene.vehicle)?;
        let world = World::build(scene)?;
        let airframe = Airframe::new(&scene.vehicle, &scene.wind, derive_seed(scene.seed, 1));
        let autopilot = Autopilot::new(&scene.mission, scene.manoeuvre, &scene.vehicle);
        let beam = Beam::new(&scene.sensor, derive_seed(scene.seed, 2))?;
        let control_period_us = US_PER_S / opts.control_hz as u64;
        Ok(Self {
            world,
            airframe,
            autopilot,
            beam,
            now_us: 0,
            control_period_us,
            next_control_us: 0,
            shot_period_us: US_PER_S as f64 / scene.sensor.rate_hz,
            next_shot_index: 0,
            command: FlightCommand::straight(),
        })
    }

    /// Current simulated time.
    pub fn now_us(&self) -> SimTimeUs {
        self.now_us
    }

    /// The vehicle's state now.
    pub fn state(&self) -> &AirframeState {
        self.airframe.state()
    }

    /// The world (obstacles at the current time).
    pub fn world(&self) -> &World {
        &self.world
    }

    /// The autopilot (mission progress, overrides).
    pub fn autopilot(&self) -> &Autopilot {
        &self.autopilot
    }

    /// The autopilot, to set overrides or the current waypoint.
    pub fn autopilot_mut(&mut self) -> &mut Autopilot {
        &mut self.autopilot
    }

    /// The airframe, to change its limits (a parameter set by the flight software).
    pub fn airframe_mut(&mut self) -> &mut Airframe {
        &mut self.airframe
    }

    /// Time of the next scheduled shot.
    pub fn next_shot_us(&self) -> SimTimeUs {
        (self.next_shot_index as f64 * self.shot_period_us).round() as SimTimeUs
    }

    /// Changes the sensor rate from now on (a host `set rate` command).
    pub fn set_shot_rate(&mut self, rate_hz: f64) {
        if rate_hz.is_finite() && rate_hz > 0.0 {
            // Re-anchor the schedule so the next shot is one new period after the last.
            let last = self
                .next_shot_us()
                .saturating_sub(self.shot_period_us.round() as u64);
            self.shot_period_us = US_PER_S as f64 / rate_hz;
            let next = (last as f64 + self.shot_period_us).max(self.now_us as f64 + 1.0);
            self.next_shot_index = (next / self.shot_period_us).ceil() as u64;
        }
    }

    /// Advances to `t_us`, firing every shot scheduled in (now, t_us] (and at
    /// t = 0 on the first call), updating the autopilot on its grid.
    pub fn advance_to(&mut self, t_us: SimTimeUs) -> Advance {
        let mut out = Advance::default();
        if t_us < self.now_us {
            return out;
        }
        loop {
            let shot_at = self.next_shot_us();
            let switch_at = self
                .autopilot
                .next_switch_s(self.now_us as f64 / US_PER_S as f64)
                .map(|s| (s * US_PER_S as f64).round() as SimTimeUs)
                .filter(|&s| s > self.now_us);
            let next = shot_at
                .min(self.next_control_us)
                .min(switch_at.unwrap_or(SimTimeUs::MAX))
                .min(t_us);
            self.fly_to(next);
            let control_due = next == self.next_control_us;
            if control_due || Some(next) == switch_at {
                self.command = self.autopilot.command(self.airframe.state());
            }
            if control_due {
                self.next_control_us += self.control_period_us;
            }
            if next == shot_at && shot_at <= t_us {
                self.world.set_time(next as f64 / US_PER_S as f64);
                let s = *self.airframe.state();
                let shot = self.beam.fire(&self.world, &s.position, &s.attitude());
                out.shots.push((next, s, shot));
                self.next_shot_index += 1;
            }
            if next >= t_us && self.next_shot_us() > t_us && self.next_control_us > t_us {
                break;
            }
        }
        out.events = self.autopilot.take_events();
        out
    }

    /// Integrates the airframe to `t_us` holding the command of the last
    /// control update (scripted switches are events of their own, so a held
    /// command never spans one).
    fn fly_to(&mut self, t_us: SimTimeUs) {
        if t_us > self.now_us {
            let dt = (t_us - self.now_us) as f64 / US_PER_S as f64;
            self.airframe.step(&self.command, dt);
            self.now_us = t_us;
        }
    }
}

/// Closest true range of a run.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Closest {
    /// True range, metres.
    pub range_m: f64,
    /// Obstacle.
    pub obstacle: String,
    /// Time of the shot, seconds.
    pub t_s: f64,
}

/// Summary of an open-loop run.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct SimSummary {
    /// Scene name.
    pub scene: String,
    /// Simulated duration, seconds.
    pub duration_s: f64,
    /// Shots fired.
    pub shots: u64,
    /// Shots with a reported range.
    pub returns: u64,
    /// Shots reporting no target.
    pub no_target: u64,
    /// Shots whose beam met something that stayed under the detection threshold.
    pub undetected_contacts: u64,
    /// Reported ranges that were false alarms (counted in `returns`, never per obstacle).
    pub false_alarms: u64,
    /// The closest true range among detected echoes.
    pub closest: Option<Closest>,
    /// Reported returns per obstacle name.
    pub hits_per_obstacle: BTreeMap<String, u64>,
    /// Waypoints reached (indices, in order).
    pub waypoints_reached: Vec<usize>,
    /// The mission was completed.
    pub mission_complete: bool,
    /// Vehicle positions sampled every control update (north, east, down).
    #[serde(skip)]
    pub path: Vec<[f64; 3]>,
}

/// Flies the scene open-loop as fast as possible, calling `on_shot` for every shot.
pub fn run_open_loop(
    scene: &Scene,
    opts: &SimOptions,
    mut on_shot: impl FnMut(&ShotRecord, &Shot),
) -> Result<SimSummary, SimError> {
    let duration_s = opts.duration_s.unwrap_or(scene.duration_s);
    if !(duration_s.is_finite() && duration_s > 0.0 && duration_s < 1.0e7) {
        return Err(SimError::Option {
            what: "duration",
            why: format!("{duration_s} s is not a positive duration"),
        });
    }
    let mut sim = Simulation::new(scene, opts)?;
    let end_us = (duration_s * US_PER_S as f64).round() as SimTimeUs;
    let mut summary = SimSummary {
        scene: scene.name.clone(),
        duration_s,
        shots: 0,
        returns: 0,
        no_target: 0,
        undetected_contacts: 0,
        false_alarms: 0,
        closest: None,
        hits_per_obstacle: BTreeMap::new(),
        waypoints_reached: Vec::new(),
        mission_complete: false,
        path: vec![arr(&sim.state().position)],
    };
    let step_us = sim.control_period_us;
    let mut t = 0;
    while t < end_us {
        t = (t + step_us).min(end_us);
        let adv = sim.advance_to(t);
        summary.path.push(arr(&sim.state().position));
        for (t_us, state, shot) in &adv.shots {
            let rec = ShotRecord::new(summary.shots, *t_us, state, shot);
            summary.shots += 1;
            if shot.false_alarm {
                summary.false_alarms += 1;
            }
            match (&shot.reported_range_m, &shot.truth) {
                (Some(_), Some(truth)) if truth.detected && !shot.false_alarm => {
                    summary.returns += 1;
                    *summary
                        .hits_per_obstacle
                        .entry(truth.obstacle_name.to_string())
                        .or_default() += 1;
                    if summary
                        .closest
                        .as_ref()
                        .is_none_or(|c| truth.range_m < c.range_m)
                    {
                        summary.closest = Some(Closest {
                            range_m: truth.range_m,
                            obstacle: truth.obstacle_name.to_string(),
                            t_s: rec.t_s,
                        });
                    }
                }
                (Some(_), _) => summary.returns += 1,
                (None, truth) => {
                    summary.no_target += 1;
                    if truth.is_some() {
                        summary.undetected_contacts += 1;
                    }
                }
            }
            on_shot(&rec, shot);
        }
        for e in adv.events {
            match e {
                AutopilotEvent::WaypointReached { index, .. } => {
                    summary.waypoints_reached.push(index)
                }
                AutopilotEvent::MissionComplete { .. } => summary.mission_complete = true,
            }
        }
    }
    Ok(summary)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn derived_seeds_differ_per_stream_and_seed() {
        assert_ne!(derive_seed(1, 1), derive_seed(1, 2));
        assert_ne!(derive_seed(1, 1), derive_seed(2, 1));
        assert_eq!(derive_seed(7, 3), derive_seed(7, 3));
    }
}
