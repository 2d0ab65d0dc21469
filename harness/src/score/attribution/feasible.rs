//! Feasibility: from a pose of the flown path, does some manoeuvre within the
//! airframe's limits keep the safety zone? The family is flown with the bench's
//! own `skybench::airframe::Airframe` (the scene's vehicle limits, turn lag and
//! mean wind) and scored with the run's own [`Scorer`]; the latest start that
//! still works is found by stepping back from the failure and bisecting.

use skybench::airframe::{Airframe, FlightCommand, Lateral, Vertical, wrap_pi};
use skybench::scene::{Expect, Scene, Wind};

use super::FeasibleStart;
use crate::score::{PoseSample, ScoreError, Scorer};

/// Heading changes of the turning manoeuvres, degrees (15° is the smallest turn
/// that clears a compact obstacle from a few hundred metres; 180° reverses the course).
const TURN_DEG: [f64; 8] = [15.0, 30.0, 45.0, 60.0, 90.0, 120.0, 150.0, 180.0];

/// Period of the trial flights' samples, seconds (ASSUMPTION: 20 Hz; the
/// airframe integrates on its own 10 ms grid inside, the scorer's shape casts
/// catch contacts between samples, and the safety time at 15 m/s moves ≤ 0.05 s
/// between them).
const TRIAL_DT_S: f64 = 0.05;

/// Straight flight kept after the turn inside the horizon, seconds
/// (ASSUMPTION: 10 s ≈ 150 m at the P 200's 15 m/s, past any obstacle the turn
/// avoided; the horizon also always reaches past the failure time).
const AFTER_TURN_S: f64 = 10.0;

/// Backwards search: first step before the failure, seconds; later steps double.
const FIRST_STEP_S: f64 = 0.25;

/// Resolution of the bisection of the latest feasible start, seconds
/// (ASSUMPTION: 50 ms, below one 10 Hz sensor period).
const RESOLUTION_S: f64 = 0.05;

/// One manoeuvre of the family.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Manoeuvre {
    /// Heading change, radians, positive right (0: hold the heading).
    pub turn_rad: f64,
    /// Hold the maximum climb angle throughout.
    pub climb: bool,
}

impl Manoeuvre {
    /// The manoeuvre in words, with the airframe's limits.
    pub fn describe(&self, scene: &Scene) -> String {
        let v = &scene.vehicle;
        let climb = format!("max climb {:.1}°", v.climb_angle_limits_rad.1.to_degrees());
        if self.turn_rad == 0.0 {
            if self.climb {
                climb
            } else {
                "hold heading".to_string()
            }
        } else {
            format!(
                "turn {} {:.0}° at {:.1} °/s then straight{}",
                if self.turn_rad > 0.0 { "right" } else { "left" },
                self.turn_rad.abs().to_degrees(),
                v.max_turn_rate_rps.to_degrees(),
                if self.climb {
                    format!(", {climb}")
                } else {
                    String::new()
                }
            )
        }
    }
}

/// The family, in the order tried (the first that works is the one reported):
/// hold heading (the run's own deviation caused the failure), then turns from the
/// smallest heading change up, right before left, level before climbing, then a
/// straight climb. Without a turn rate or a climb margin those members drop out.
pub fn family(scene: &Scene) -> Vec<Manoeuvre> {
    let can_turn = scene.vehicle.max_turn_rate_rps > 0.0;
    let can_climb = scene.vehicle.climb_angle_limits_rad.1 > 0.0;
    let mut out = vec![Manoeuvre {
        turn_rad: 0.0,
        climb: false,
    }];
    if can_turn {
        for deg in TURN_DEG {
            for climb in [false, true] {
                if climb && !can_climb {
                    continue;
                }
                for sign in [1.0, -1.0] {
                    out.push(Manoeuvre {
                        turn_rad: sign * deg.to_radians(),
                        climb,
                    });
                }
            }
        }
    }
    if can_climb {
        out.push(Manoeuvre {
            turn_rad: 0.0,
            climb: true,
        });
    }
    out
}

/// A trial flight of one manoeuvre, flown on demand (the airframe's turn lag
/// makes every step many exact sub-arcs: a trial that fails early is not flown
/// to its end). The airframe starts at the sample's position, air-relative
/// heading and airspeed (ground velocity less the mean wind), level and not
/// turning, in the scene's mean wind without gusts (ASSUMPTION: the bench's
/// airframe has no setter for the turn rate and climb angle, and a gust draw
/// would make feasibility depend on a seed).
pub struct Flight {
    af: Airframe,
    start_us: u64,
    turn_rad: f64,
    /// Heading change after which the rate command drops to 0.
    stop_at: f64,
    climb_rad: f64,
    turned: f64,
    /// The samples flown so far, one per [`TRIAL_DT_S`] from the start.
    pub samples: Vec<PoseSample>,
}

impl Flight {
    /// The flight of `m` from `start` (its first sample is the start itself).
    pub fn new(scene: &Scene, start: &PoseSample, m: &Manoeuvre) -> Self {
        let wind = Wind {
            mean: scene.wind.mean,
            gust_sigma_mps: 0.0,
            gust_tau_s: 0.0,
        };
        let (_, _, heading) = start.attitude.euler_angles();
        let mut vehicle = scene.vehicle.clone();
        vehicle.position = start.position;
        vehicle.heading_rad = heading;
        let air = (start.ground_velocity - wind.mean).norm();
        let (lo, hi) = vehicle.airspeed_range_mps;
        vehicle.airspeed_mps = if lo <= hi { air.max(lo).min(hi) } else { air };
        let af = Airframe::new(&vehicle, &wind, scene.seed);
        // The lag keeps turning for ≈ ω·τ after the rate command drops to 0.
        let stop_at = (m.turn_rad.abs() - af.max_turn_rate_rps() * af.turn_lag_s()).max(0.0);
        let climb_rad = if m.climb {
            scene.vehicle.climb_angle_limits_rad.1
        } else {
            0.0
        };
        let mut f = Self {
            af,
            start_us: start.t_us,
            turn_rad: m.turn_rad,
            stop_at,
            climb_rad,
            turned: 0.0,
            samples: Vec::new(),
        };
        f.record();
        f
    }

    fn record(&mut self) {
        let s = self.af.state();
        let k = self.samples.len() as f64;
        self.samples.push(PoseSample {
            t_us: self.start_us + (k * TRIAL_DT_S * 1e6).round() as u64,
            position: s.position,
            attitude: s.attitude(),
            ground_velocity: s.ground_velocity,
        });
    }

    /// Flies on until `n` samples exist.
    pub fn extend_to(&mut self, n: usize) {
        let w = self.af.max_turn_rate_rps();
        while self.samples.len() < n {
            let rate = if self.turn_rad != 0.0 && self.turned < self.stop_at {
                w * self.turn_rad.signum()
            } else {
                0.0
            };
            let cmd = FlightCommand {
                lateral: Lateral::TurnRate { rps: rate },
                vertical: Vertical::ClimbAngle {
                    rad: self.climb_rad,
                },
                airspeed_mps: None,
            };
            let before = self.af.state().heading_rad;
            self.af.step(&cmd, TRIAL_DT_S);
            self.turned += wrap_pi(self.af.state().heading_rad - before).abs();
            self.record();
        }
    }
}

/// The whole trial flight of `m` from `start` over `horizon_s` seconds.
pub fn fly(scene: &Scene, start: &PoseSample, m: &Manoeuvre, horizon_s: f64) -> Vec<PoseSample> {
    let mut f = Flight::new(scene, start, m);
    f.extend_to(samples_for(horizon_s));
    f.samples
}

/// Samples of a trial over `horizon_s` seconds (both ends included).
fn samples_for(horizon_s: f64) -> usize {
    (horizon_s / TRIAL_DT_S).ceil().max(1.0) as usize + 1
}

/// Samples of the first prefix [`keeps_safety`] scores (3.2 s at 20 Hz); each
/// further prefix is four times longer.
const FIRST_PREFIX: usize = 64;

/// Whether the trial of `m` from `start` over `horizon_s` keeps the safety zone
/// of `expect`: no contact, safety-zone time ≥ its minimum, clearance ≥ its
/// minimum (each when required). A failing trial mostly fails early, so it is
/// flown and scored in prefixes of growing length (a prefix that fails decides;
/// the whole trial decides a pass).
pub fn keeps_safety(
    scorer: &Scorer,
    scene: &Scene,
    start: &PoseSample,
    m: &Manoeuvre,
    horizon_s: f64,
) -> Result<bool, ScoreError> {
    let total = samples_for(horizon_s);
    let mut flight = Flight::new(scene, start, m);
    let mut n = FIRST_PREFIX;
    while n < total {
        flight.extend_to(n);
        if !keeps_safety_all(scorer, &scene.expect, &flight.samples)? {
            return Ok(false);
        }
        n *= 4;
    }
    flight.extend_to(total);
    keeps_safety_all(scorer, &scene.expect, &flight.samples)
}

/// [`keeps_safety`] over every sample at once.
fn keeps_safety_all(
    scorer: &Scorer,
    expect: &Expect,
    trial: &[PoseSample],
) -> Result<bool, ScoreError> {
    let m = scorer.minima(trial)?;
    if m.collision.is_some() {
        return Ok(false);
    }
    if expect.min_safety_time_s > 0.0
        && m.min_safety_time
            .as_ref()
            .is_some_and(|t| t.safety_time_s < expect.min_safety_time_s)
    {
        return Ok(false);
    }
    if expect.min_clearance_m > 0.0
        && m.min_clearance
            .as_ref()
            .is_some_and(|c| c.clearance_m < expect.min_clearance_m)
    {
        return Ok(false);
    }
    Ok(true)
}

/// The searcher of one run: scene, scorer, flown samples and the failure time.
pub struct Search<'a> {
    /// The scene.
    pub scene: &'a Scene,
    /// The run's scorer (its world and hull).
    pub scorer: &'a Scorer,
    /// The flown samples.
    pub samples: &'a [PoseSample],
    /// Time the safety zone was first lost, seconds.
    pub failure_t_s: f64,
}

impl Search<'_> {
    /// The horizon of a trial from `t0`: past the failure time, a 180° turn at
    /// the turn-rate limit with its lag, and [`AFTER_TURN_S`] of straight flight.
    fn horizon_s(&self, t0: f64) -> f64 {
        let v = &self.scene.vehicle;
        let turn = if v.max_turn_rate_rps > 0.0 {
            std::f64::consts::PI / v.max_turn_rate_rps + 3.0 * v.turn_lag_s.max(0.0)
        } else {
            0.0
        };
        (self.failure_t_s - t0).max(0.0) + turn + AFTER_TURN_S
    }

    /// The sample at or just before `t_s` (the first one before the run).
    fn sample_at(&self, t_s: f64) -> Option<&PoseSample> {
        let t_us = (t_s.max(0.0) * 1e6).round() as u64;
        let k = self.samples.partition_point(|s| s.t_us <= t_us);
        self.samples.get(k.saturating_sub(1))
    }

    /// The first manoeuvre of the family that works from the sample at `t0`.
    pub fn works_from(&self, t0: f64) -> Result<Option<(f64, Manoeuvre)>, ScoreError> {
        let Some(start) = self.sample_at(t0) else {
            return Ok(None);
        };
        let t = start.t_us as f64 * 1e-6;
        let horizon = self.horizon_s(t);
        for m in family(self.scene) {
            if keeps_safety(self.scorer, self.scene, start, &m, horizon)? {
                return Ok(Some((t, m)));
            }
        }
        Ok(None)
    }

    /// The latest start on the flown path, before the failure, from which a
    /// manoeuvre of the family works: steps back 0.25, 0.5, 1, 2 … s from the
    /// failure until one works (or the run's start), then bisects to
    /// [`RESOLUTION_S`] between that start and the later one that did not.
    /// `None`: nothing works from any start tried (down to the first sample).
    pub fn latest_feasible(&self) -> Result<Option<FeasibleStart>, ScoreError> {
        let t_first = self.samples.first().map_or(0.0, |s| s.t_us as f64 * 1e-6);
        let mut late = self.failure_t_s; // no manoeuvre works from here on
        let mut step = FIRST_STEP_S;
        let mut tried = 0usize;
        let found = loop {
            let t0 = (self.failure_t_s - step).max(t_first);
            tried += 1;
            if let Some(hit) = self.works_from(t0)? {
                break Some(hit);
            }
            late = t0;
            if t0 <= t_first {
                break None;
            }
            step *= 2.0;
        };
        let Some((mut early, mut m)) = found else {
            return Ok(None);
        };
        while late - early > RESOLUTION_S {
            let mid = 0.5 * (early + late);
            tried += 1;
            match self.works_from(mid)? {
                // A sample at or before `mid` that is not later than `early`: no progress.
                Some((t, _)) if t <= early => break,
                Some((t, mm)) => {
                    early = t;
                    m = mm;
                }
                None => late = mid,
            }
        }
        Ok(Some(FeasibleStart {
            t_s: early,
            manoeuvre: m.describe(self.scene),
            starts_tried: tried,
        }))
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::path::Path;

    /// A tower dead ahead of a flight north along y = 0 at 15 m/s.
    fn tower_scene() -> Scene {
        skybench::scene::load_str(
            r#"
name = "feasible-unit"
duration_s = 40
[vehicle]
position_m = [0, 0, -50]
heading_deg = 0
airspeed_mps = 15
[sensor]
rate_hz = 10
[[mission.waypoints]]
position_m = [600, 0, -50]
[[obstacles]]
name = "tower"
reflectivity = 0.9
cylinder = { radius_m = 3, height_m = 100 }
position_m = [300, 0, -50]
[expect]
no_collision = true
min_safety_time_s = 2
all_waypoints = false
"#,
            "feasible-unit.toml",
            Path::new("."),
        )
        .expect("scene")
    }

    /// Straight and level north along y = 0 at 15 m/s, 50 Hz, `secs` seconds.
    fn straight(secs: f64) -> Vec<PoseSample> {
        (0..=(secs * 50.0) as u64)
            .map(|k| {
                let t = k as f64 * 0.02;
                PoseSample::from_euler(
                    k * 20_000,
                    skybench::scene::Vec3::new(15.0 * t, 0.0, -50.0),
                    0.0,
                    0.0,
                    0.0,
                    15.0,
                )
            })
            .collect()
    }

    #[test]
    fn the_family_turns_both_ways_and_climbs() {
        let f = family(&tower_scene());
        assert_eq!(
            f[0],
            Manoeuvre {
                turn_rad: 0.0,
                climb: false
            }
        );
        assert!(f.iter().any(|m| m.turn_rad > 0.0) && f.iter().any(|m| m.turn_rad < 0.0));
        assert!(f.iter().any(|m| m.climb && m.turn_rad == 0.0));
        assert_eq!(f.len(), 1 + TURN_DEG.len() * 4 + 1);
    }

    #[test]
    fn a_trial_turn_ends_on_the_new_heading_at_the_rate_limit() {
        let s = tower_scene();
        let start = straight(0.0)[0];
        let m = Manoeuvre {
            turn_rad: 90f64.to_radians(),
            climb: false,
        };
        let trial = fly(&s, &start, &m, 15.0);
        let last = trial.last().expect("samples");
        let (_, _, heading) = last.attitude.euler_angles();
        // 90° at 18 °/s with a 0.3 s lag: on heading east within a few degrees.
        assert!(
            (heading.to_degrees() - 90.0).abs() < 3.0,
            "{}",
            heading.to_degrees()
        );
        // A right turn of radius V/ω = 15/0.314 = 47.7 m then east: y grows, x stops near R.
        assert!(
            last.position.y > 150.0 && (last.position.x - 47.7).abs() < 8.0,
            "{:?}",
            last.position
        );
        let up = fly(
            &s,
            &start,
            &Manoeuvre {
                turn_rad: 0.0,
                climb: true,
            },
            10.0,
        );
        assert!(up.last().expect("samples").position.z < -50.0 - 10.0);
    }

    #[test]
    fn the_latest_feasible_start_brackets_the_feasibility_of_the_flown_path() {
        let s = tower_scene();
        let scorer = Scorer::new(&s).expect("scorer");
        let samples = straight(25.0);
        // Contact with the tower (x = 297 − 1 m hull) at ≈ 19.7 s; the zone (30 m) is lost at ≈ 17.7 s.
        let failure_t_s = (297.0 - 1.0 - 30.0) / 15.0;
        let search = Search {
            scene: &s,
            scorer: &scorer,
            samples: &samples,
            failure_t_s,
        };
        assert!(search.works_from(0.0).expect("search").is_some());
        assert!(search.works_from(failure_t_s).expect("search").is_none());
        let l = search.latest_feasible().expect("search").expect("feasible");
        assert!(l.t_s < failure_t_s && l.t_s > 0.0, "{l:?}");
        assert!(l.manoeuvre.starts_with("turn"), "{l:?}");
        // The bracket holds on both sides of the answer.
        assert!(search.works_from(l.t_s).expect("search").is_some());
        assert!(
            search
                .works_from(l.t_s + 2.0 * RESOLUTION_S)
                .expect("search")
                .is_none()
        );
        // At 18 °/s a 15 m/s aircraft needs well over a second to clear 34 m abeam.
        assert!(failure_t_s - l.t_s > 1.0, "{l:?}");
    }
}
