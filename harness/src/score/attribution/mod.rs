//! Attribution of a failed run, from truth alone: for every obstacle, when the
//! bench's beam first could have shown it to the flight software
//! ([`detect`]); for the failure, the latest start on the flown path from which a
//! manoeuvre within the airframe's limits still kept the safety zone
//! ([`feasible`]); and from the two, whether each failed criterion is the
//! flight software's or the sensor's. The method and its assumptions are in
//! `docs/scoring.md`, section "Attribution".

pub mod detect;
pub mod feasible;

pub use detect::Casting;

use std::fmt;

use serde::{Deserialize, Serialize};
use skybench::scene::Scene;
use skybench::world::World;

use super::verdict::Verdict;
use super::{PoseSample, ScoreError, ScoredRun, Scorer};

/// Bytes of one range frame on the serial line (ASSUMPTION: the RS400's
/// `DIST:XXXX.YYM\r\n`, 15 characters).
const FRAME_BYTES: f64 = 15.0;

/// Who a failed criterion is put down to.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Cause {
    /// The obstacle was detectable in time for a feasible manoeuvre: the flight
    /// software's failure.
    FlightSoftware,
    /// The obstacle was never detectable, or only after the latest feasible
    /// manoeuvre start less the reaction allowance: no flight software with this
    /// sensor could have avoided it.
    SensorLimited,
}

impl Cause {
    /// The short word of tables ("fsw", "sensor").
    pub fn short(&self) -> &'static str {
        match self {
            Cause::FlightSoftware => "fsw",
            Cause::SensorLimited => "sensor",
        }
    }
}

impl fmt::Display for Cause {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(match self {
            Cause::FlightSoftware => "flight software",
            Cause::SensorLimited => "sensor-limited",
        })
    }
}

/// The first shot along the flown path from which an obstacle was detectable.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Detectable {
    /// Shot time, seconds.
    pub t_s: f64,
    /// Range of the obstacle's echo, metres.
    pub range_m: f64,
    /// Probability that the receiver reports that echo, 0–1 (≥ ½).
    pub p_report: f64,
    /// Shots in a row it stayed detectable, from the first.
    pub shots_in_a_row: u64,
    /// Shots of the run it was detectable in.
    pub shots_total: u64,
}

/// One obstacle's detectability over the run.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct ObstacleDetectability {
    /// Obstacle name.
    pub obstacle: String,
    /// Obstacle index (scene order, terrain last).
    pub obstacle_index: usize,
    /// The first detectable shot (`None`: never detectable).
    pub first: Option<Detectable>,
}

/// The latest feasible manoeuvre start found.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct FeasibleStart {
    /// Start time on the flown path, seconds.
    pub t_s: f64,
    /// The first manoeuvre of the family that works from there, in words.
    pub manoeuvre: String,
    /// Starts the search tried.
    pub starts_tried: usize,
}

/// Why a failed criterion is labelled as it is, with the numbers.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Attribution {
    /// The label.
    pub cause: Cause,
    /// The obstacle responsible (the contact's, or the minimum's).
    pub obstacle: String,
    /// Its index (scene order, terrain last; `None` for the plane z = 0).
    pub obstacle_index: Option<usize>,
    /// Time the safety zone was first lost, seconds (what the search starts from).
    pub failure_t_s: f64,
    /// The obstacle's first detectable shot (`None`: never detectable).
    pub first_detectable: Option<Detectable>,
    /// The latest feasible manoeuvre start (`None`: none works from any start tried).
    pub latest_feasible: Option<FeasibleStart>,
    /// One sensor period plus the link latency, seconds.
    pub reaction_allowance_s: f64,
    /// The rule that decided, in words.
    pub reason: String,
}

impl fmt::Display for Attribution {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "{} (`{}`: ", self.cause, self.obstacle)?;
        match &self.first_detectable {
            Some(d) => write!(
                f,
                "first detectable at t = {:.2} s, range {:.1} m, {} shots in a row",
                d.t_s, d.range_m, d.shots_in_a_row
            )?,
            None => write!(f, "never detectable")?,
        }
        match &self.latest_feasible {
            Some(l) => write!(
                f,
                "; latest feasible manoeuvre start t = {:.2} s ({})",
                l.t_s, l.manoeuvre
            )?,
            None => write!(f, "; no feasible manoeuvre start")?,
        }
        write!(
            f,
            "; safety zone lost at {:.2} s; reaction allowance {:.3} s) — {}",
            self.failure_t_s, self.reaction_allowance_s, self.reason
        )
    }
}

/// One sensor period plus the link latency, seconds: the frame on the serial line
/// (15 bytes at the scene's baud and framing), the line's added latency and the
/// MAVLink delay of the scene's faults (ASSUMPTION: the flight software's own
/// processing is not allowed for; one period is the wait for the next shot).
pub fn reaction_allowance_s(scene: &Scene) -> f64 {
    let s = &scene.sensor;
    let period = if s.rate_hz > 0.0 {
        1.0 / s.rate_hz
    } else {
        0.0
    };
    let l = &s.line;
    let bits = 1.0
        + f64::from(l.data_bits)
        + f64::from(u8::from(l.parity != skybench::rs400::Parity::None))
        + f64::from(l.stop_bits);
    let frame = if l.baud > 0 {
        FRAME_BYTES * bits / f64::from(l.baud)
    } else {
        0.0
    };
    let f = &scene.faults;
    let extra = f.line.latency_s.max(0.0) + f.mavlink.delay_s.max(0.0);
    let total = period + frame + if extra.is_finite() { extra } else { 0.0 };
    if total.is_finite() { total } else { 0.0 }
}

/// The label from the numbers: sensor-limited when never detectable, when no
/// manoeuvre works, or when first detectable after the latest feasible start
/// less the allowance; the flight software's otherwise.
pub fn decide(
    first: Option<&Detectable>,
    latest: Option<&FeasibleStart>,
    allowance_s: f64,
) -> (Cause, String) {
    match (first, latest) {
        (None, _) => (
            Cause::SensorLimited,
            "the beam never showed the obstacle along the flown path".into(),
        ),
        (Some(_), None) => (
            Cause::SensorLimited,
            "no manoeuvre of the family keeps the safety zone from any start tried".into(),
        ),
        (Some(d), Some(l)) => {
            let spare = l.t_s - allowance_s - d.t_s;
            if spare < 0.0 {
                (
                    Cause::SensorLimited,
                    format!(
                        "first detectable {:.2} s after the latest feasible start less the allowance",
                        -spare
                    ),
                )
            } else {
                (
                    Cause::FlightSoftware,
                    format!(
                        "detectable {spare:.2} s before the latest feasible start less the allowance"
                    ),
                )
            }
        }
    }
}

/// The first time the safety zone of `expect` was lost: the contact, or the
/// first exact per-tick record under the safety-time or clearance minimum.
fn failure_time(scene: &Scene, scored: &ScoredRun) -> Option<f64> {
    let e = &scene.expect;
    let mut t: Option<f64> = scored.score.collision.as_ref().map(|c| c.t_s);
    let mut earlier = |x: f64| t = Some(t.map_or(x, |t: f64| t.min(x)));
    for r in scored.ticks.iter().filter(|r| r.exact) {
        let low_t =
            e.min_safety_time_s > 0.0 && r.safety_time_s.is_some_and(|s| s < e.min_safety_time_s);
        let low_c = e.min_clearance_m > 0.0 && r.clearance_m.is_some_and(|c| c < e.min_clearance_m);
        if low_t || low_c {
            earlier(r.t_us as f64 * 1e-6);
            break;
        }
    }
    // Records may be bounds only (far ticks): the minima are exact in any case.
    let s = &scored.score;
    if let Some(m) = s.min_safety_time.as_ref()
        && e.min_safety_time_s > 0.0
        && m.safety_time_s < e.min_safety_time_s
    {
        earlier(m.t_s);
    }
    if let Some(m) = s.min_clearance.as_ref()
        && e.min_clearance_m > 0.0
        && m.clearance_m < e.min_clearance_m
    {
        earlier(m.t_s);
    }
    t
}

/// The latest time a failed safety criterion names: the contact, the minima.
fn last_failure_time(scored: &ScoredRun) -> f64 {
    let s = &scored.score;
    [
        s.collision.as_ref().map(|c| c.t_s),
        s.min_safety_time.as_ref().map(|m| m.t_s),
        s.min_clearance.as_ref().map(|m| m.t_s),
    ]
    .into_iter()
    .flatten()
    .fold(0.0, f64::max)
}

/// Whether a per-tick record breaks the safety zone of `expect`.
fn breaks_zone(e: &skybench::scene::Expect, r: &super::ClearanceRecord) -> bool {
    (e.min_safety_time_s > 0.0 && r.safety_time_s.is_some_and(|s| s < e.min_safety_time_s))
        || (e.min_clearance_m > 0.0 && r.clearance_m.is_some_and(|c| c < e.min_clearance_m))
}

/// When the safety zone was lost against obstacle `index` in the episode that
/// holds time `t_s` (a contact, a minimum): walking back from there over the
/// exact per-tick records whose nearest obstacle is this one and that break the
/// zone. A run that grazed another obstacle's zone earlier is judged against
/// this obstacle from its own episode, not from the first graze. `t_s` itself
/// when no record says more (the plane z = 0, records that are bounds only).
fn episode_start(scene: &Scene, scored: &ScoredRun, index: Option<usize>, t_s: f64) -> f64 {
    let Some(i) = index else {
        return t_s;
    };
    let ticks = &scored.ticks;
    let t_us = (t_s.max(0.0) * 1e6).round() as u64;
    let of_this = |k: usize| {
        ticks.get(k).is_some_and(|r| {
            r.exact && r.obstacle == Some(i as u32) && breaks_zone(&scene.expect, r)
        })
    };
    let at = ticks.partition_point(|r| r.t_us <= t_us).saturating_sub(1);
    // A contact between ticks is recorded on the tick after it.
    let Some(mut k) = [at, at + 1].into_iter().find(|&k| of_this(k)) else {
        return t_s;
    };
    while k > 0 && of_this(k - 1) {
        k -= 1;
    }
    ticks
        .get(k)
        .map_or(t_s, |r| (r.t_us as f64 * 1e-6).min(t_s))
}

/// Labels every failed criterion of `verdict`. When a safety criterion failed,
/// the detectability table is filled from the shots up to the failure (later
/// ones cannot change a label) and the latest feasible start searched; route
/// criteria alone need neither. The beam is cast in the scorer's world, or,
/// when the scene has movers, in one built here and moved through time.
pub fn attribute(
    verdict: &mut Verdict,
    scene: &Scene,
    scorer: &Scorer,
    samples: &[PoseSample],
    scored: &ScoredRun,
) -> Result<(), AttributionError> {
    let failed_safety = verdict.criteria.iter().any(|c| {
        !c.passed
            && matches!(
                c.name.as_str(),
                "no_collision" | "min_safety_time" | "min_clearance"
            )
    });
    // The beam is fired up to the last moment a failed safety criterion names
    // (later shots cannot change a label).
    let t_fail = failure_time(scene, scored)
        .filter(|_| failed_safety)
        .map(|t| last_failure_time(scored).max(t));
    let table = match t_fail {
        Some(t) => {
            let until_us = (t.max(0.0) * 1e6).ceil() as u64;
            if scene.obstacles.iter().any(|o| o.motion.is_some()) {
                let mut w = World::build(scene)?;
                detect::first_detectable(scene, Casting::Moving(&mut w), samples, until_us)?
            } else {
                detect::first_detectable(scene, Casting::Fixed(scorer.world()), samples, until_us)?
            }
        }
        None => Vec::new(),
    };
    let mut safety: Option<Attribution> = None;
    if t_fail.is_some() {
        let allowance = reaction_allowance_s(scene);
        // One search per distinct failure time (the criteria of one episode share it).
        let mut searched: Vec<(f64, Option<FeasibleStart>)> = Vec::new();
        let mut latest_for = |t: f64| -> Result<Option<FeasibleStart>, AttributionError> {
            if let Some((_, l)) = searched.iter().find(|(x, _)| *x == t) {
                return Ok(l.clone());
            }
            let l = feasible::Search {
                scene,
                scorer,
                samples,
                failure_t_s: t,
            }
            .latest_feasible()?;
            searched.push((t, l.clone()));
            Ok(l)
        };
        let index_of = |name: &str| {
            table
                .iter()
                .find(|d| d.obstacle == name)
                .map(|d| d.obstacle_index)
        };
        let s = &scored.score;
        for c in verdict.criteria.iter_mut().filter(|c| !c.passed) {
            // The obstacle responsible and when: the contact's, the minimum's.
            let who = match c.name.as_str() {
                "no_collision" => s.collision.as_ref().map(|x| {
                    let i = (x.obstacle_index < table.len()).then_some(x.obstacle_index);
                    (x.obstacle.clone(), i, x.t_s)
                }),
                "min_safety_time" => s
                    .min_safety_time
                    .as_ref()
                    .map(|x| (x.obstacle.clone(), index_of(&x.obstacle), x.t_s)),
                "min_clearance" => s
                    .min_clearance
                    .as_ref()
                    .map(|x| (x.obstacle.clone(), index_of(&x.obstacle), x.t_s)),
                _ => None,
            };
            let Some((name, index, t_c)) = who else {
                continue;
            };
            let failure_t_s = episode_start(scene, scored, index, t_c);
            let latest = latest_for(failure_t_s)?;
            let first = index
                .and_then(|i| table.get(i))
                .and_then(|d| d.first.clone());
            let (cause, reason) = match index {
                // The plane z = 0 is no obstacle the beam shows, but the flight
                // software knows its own altitude.
                None => (
                    Cause::FlightSoftware,
                    "the ground plane z = 0 is known to the flight software".into(),
                ),
                Some(_) => decide(first.as_ref(), latest.as_ref(), allowance),
            };
            let a = Attribution {
                cause,
                obstacle: name,
                obstacle_index: index,
                failure_t_s,
                first_detectable: first,
                latest_feasible: latest,
                reaction_allowance_s: allowance,
                reason,
            };
            if safety.is_none() {
                safety = Some(a.clone());
            }
            c.attribution = Some(a);
        }
    }
    // The route criteria: inherited from the safety failure that ended or bent
    // the flight, else the flight software's.
    for c in verdict
        .criteria
        .iter_mut()
        .filter(|c| !c.passed && matches!(c.name.as_str(), "all_waypoints" | "max_time"))
    {
        c.attribution = Some(match &safety {
            Some(a) => {
                let mut a = a.clone();
                a.reason = format!("follows the safety failure: {}", a.reason);
                a
            }
            None => Attribution {
                cause: Cause::FlightSoftware,
                obstacle: String::new(),
                obstacle_index: None,
                failure_t_s: scored.score.end_t_s,
                first_detectable: None,
                latest_feasible: None,
                reaction_allowance_s: reaction_allowance_s(scene),
                reason: "the safety zone was kept: the route is the flight software's".into(),
            },
        });
    }
    verdict.detectability = table;
    Ok(())
}

/// Errors of the attribution (the verdict itself stands; see `Verdict::attribution_error`).
#[derive(Debug, thiserror::Error)]
pub enum AttributionError {
    /// The world of the moving obstacles could not be built.
    #[error("attribution: building the world")]
    World(#[from] skybench::world::WorldError),
    /// The scene's sensor is not one the beam model takes.
    #[error("attribution: the beam")]
    Beam(#[from] skybench::beam::BeamError),
    /// A trial flight could not be scored.
    #[error("attribution: scoring a trial manoeuvre")]
    Score(#[from] ScoreError),
}

/// Judges a scored run with attribution: what the runner and `skybench score`
/// call. A passed (or could-not-run) verdict is left as judged, at no cost; an
/// attribution that cannot be computed leaves it as judged too and says why
/// (`attribution_error`).
pub fn judge(
    scene: &Scene,
    scorer: &Scorer,
    samples: &[PoseSample],
    scored: &ScoredRun,
) -> Verdict {
    let mut verdict = Verdict::judge(&scored.score, &scene.expect, scene.duration_s);
    if verdict.outcome != super::Outcome::Failed {
        return verdict;
    }
    let mut judged = verdict.clone();
    match attribute(&mut judged, scene, scorer, samples, scored) {
        Ok(()) => judged,
        Err(e) => {
            verdict.attribution_error = Some(skybench::error_chain(&e));
            verdict
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn seen(t_s: f64) -> Detectable {
        Detectable {
            t_s,
            range_m: 100.0,
            p_report: 0.9,
            shots_in_a_row: 3,
            shots_total: 3,
        }
    }

    fn start(t_s: f64) -> FeasibleStart {
        FeasibleStart {
            t_s,
            manoeuvre: "turn right 30°".into(),
            starts_tried: 1,
        }
    }

    #[test]
    fn the_label_follows_detection_against_the_latest_start_less_the_allowance() {
        assert_eq!(decide(None, Some(&start(5.0)), 0.1).0, Cause::SensorLimited);
        assert_eq!(decide(Some(&seen(1.0)), None, 0.1).0, Cause::SensorLimited);
        assert_eq!(
            decide(Some(&seen(4.0)), Some(&start(5.0)), 0.1).0,
            Cause::FlightSoftware
        );
        // Detectable after the latest start less the allowance: too late for anyone.
        assert_eq!(
            decide(Some(&seen(4.95)), Some(&start(5.0)), 0.1).0,
            Cause::SensorLimited
        );
        assert_eq!(
            decide(Some(&seen(6.0)), Some(&start(5.0)), 0.1).0,
            Cause::SensorLimited
        );
    }

    #[test]
    fn the_allowance_is_a_sensor_period_plus_the_line_and_link() {
        let mut s = skybench::scene::load_str(
            "name = \"a\"\nduration_s = 1\n[vehicle]\nposition_m = [0, 0, -50]\n[sensor]\nrate_hz = 10\n\
             [[mission.waypoints]]\nposition_m = [100, 0, -50]\n",
            "a.toml",
            std::path::Path::new("."),
        )
        .expect("scene");
        let base = reaction_allowance_s(&s);
        // 0.1 s period + 15 bytes of 10 bits at the default baud.
        let frame = 150.0 / f64::from(s.sensor.line.baud);
        assert!((base - 0.1 - frame).abs() < 1e-9, "{base}");
        s.faults.mavlink.delay_s = 0.05;
        assert!((reaction_allowance_s(&s) - base - 0.05).abs() < 1e-12);
    }
}
