//! Verdicts: a [`Score`] judged against the scene's `[expect]` block, one
//! [`Criterion`] per expectation with value and threshold side by side.

use std::fmt;

use serde::{Deserialize, Serialize};
use skybench::scene::Expect;

use super::Score;
use super::attribution::{Attribution, ObstacleDetectability};

/// How a criterion's value is compared with its threshold.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub enum Comparison {
    /// value ≥ threshold passes.
    #[serde(rename = ">=")]
    AtLeast,
    /// value ≤ threshold passes.
    #[serde(rename = "<=")]
    AtMost,
}

impl fmt::Display for Comparison {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(match self {
            Comparison::AtLeast => "≥",
            Comparison::AtMost => "≤",
        })
    }
}

/// One pass criterion of a verdict.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Criterion {
    /// Stable name: `fsw_ran`, `no_collision`, `min_safety_time`, `min_clearance`, `all_waypoints`, `max_time`.
    pub name: String,
    /// The criterion holds.
    pub passed: bool,
    /// Measured value (`None` when there is nothing to measure, e.g. no obstacle seen).
    pub value: Option<f64>,
    /// Threshold.
    pub threshold: Option<f64>,
    /// How value and threshold compare when passing.
    pub comparison: Comparison,
    /// Unit of value and threshold.
    pub unit: String,
    /// Human explanation: what, when, against which obstacle.
    pub detail: String,
    /// A failed criterion's cause, flight software or sensor, with the numbers
    /// (`None` when passed, or not attributed).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub attribution: Option<Attribution>,
}

/// Overall result of a run.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Outcome {
    /// Every criterion holds.
    Passed,
    /// At least one criterion fails.
    Failed,
    /// The flight software failed (crash at start, never connected, stalled): no judgement of the flight.
    CouldNotRun,
}

/// The verdict of a run.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Verdict {
    /// The run passed.
    pub passed: bool,
    /// Passed, failed or could not run.
    pub outcome: Outcome,
    /// Every criterion checked, in a fixed order.
    pub criteria: Vec<Criterion>,
    /// Every obstacle's first detectable shot along the flown path (empty when
    /// not computed).
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub detectability: Vec<ObstacleDetectability>,
    /// Why the attribution could not be computed, if it could not.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub attribution_error: Option<String>,
}

fn fmt_num(v: f64) -> String {
    if v.fract() == 0.0 && v.abs() < 1e9 {
        format!("{v:.0}")
    } else {
        format!("{v:.2}")
    }
}

impl Verdict {
    /// Judges a score against the expectations; `duration_s` (the scene's) is the default max time.
    pub fn judge(score: &Score, expect: &Expect, duration_s: f64) -> Verdict {
        let mut criteria = Vec::new();
        criteria.push(Criterion {
            name: "fsw_ran".into(),
            passed: !score.fsw_failed,
            value: None,
            threshold: None,
            comparison: Comparison::AtMost,
            unit: String::new(),
            attribution: None,
            detail: if score.fsw_failed {
                format!("flight software failed: {}", score.end_reason)
            } else {
                format!("run ended: {}", score.end_reason)
            },
        });
        if expect.no_collision {
            let c = score.collision.as_ref();
            criteria.push(Criterion {
                name: "no_collision".into(),
                passed: c.is_none(),
                value: Some(if c.is_some() { 1.0 } else { 0.0 }),
                threshold: Some(0.0),
                comparison: Comparison::AtMost,
                unit: "collisions".into(),
                attribution: None,
                detail: match c {
                    Some(c) => format!(
                        "hull hit `{}` at {:.3} s ({:?}) at NED ({:.1}, {:.1}, {:.1})",
                        c.obstacle,
                        c.t_s,
                        c.source,
                        c.vehicle_position[0],
                        c.vehicle_position[1],
                        c.vehicle_position[2]
                    ),
                    None => "no contact, per tick or between ticks".into(),
                },
            });
        }
        if expect.min_safety_time_s > 0.0 {
            let m = score.min_safety_time.as_ref();
            criteria.push(Criterion {
                name: "min_safety_time".into(),
                passed: m.is_none_or(|m| m.safety_time_s >= expect.min_safety_time_s),
                value: m.map(|m| m.safety_time_s),
                threshold: Some(expect.min_safety_time_s),
                comparison: Comparison::AtLeast,
                unit: "s".into(),
                attribution: None,
                detail: match m {
                    Some(m) => format!(
                        "{:.2} m from `{}` at {:.2} m/s, t = {:.2} s",
                        m.clearance_m, m.obstacle, m.ground_speed_mps, m.t_s
                    ),
                    None => "never moving with an obstacle in the scene".into(),
                },
            });
        }
        if expect.min_clearance_m > 0.0 {
            let m = score.min_clearance.as_ref();
            criteria.push(Criterion {
                name: "min_clearance".into(),
                passed: m.is_none_or(|m| m.clearance_m >= expect.min_clearance_m),
                value: m.map(|m| m.clearance_m),
                threshold: Some(expect.min_clearance_m),
                comparison: Comparison::AtLeast,
                unit: "m".into(),
                attribution: None,
                detail: match m {
                    Some(m) => format!("closest to `{}` at t = {:.2} s", m.obstacle, m.t_s),
                    None => "no obstacle in the scene".into(),
                },
            });
        }
        let total = score.waypoints.len();
        if expect.all_waypoints {
            let missed: Vec<String> = score
                .waypoints
                .iter()
                .filter(|w| w.reached_t_s.is_none())
                .map(|w| match w.min_distance_m {
                    Some(d) => format!(
                        "WP{} (closest {:.1} m, radius {:.1} m)",
                        w.index, d, w.radius_m
                    ),
                    None => format!("WP{} (not attempted, radius {:.1} m)", w.index, w.radius_m),
                })
                .collect();
            criteria.push(Criterion {
                name: "all_waypoints".into(),
                passed: missed.is_empty(),
                value: Some(score.waypoints_reached as f64),
                threshold: Some(total as f64),
                comparison: Comparison::AtLeast,
                unit: "waypoints".into(),
                attribution: None,
                detail: if missed.is_empty() {
                    format!(
                        "all {total} reached (runner: {})",
                        score.waypoints_reached_runner
                    )
                } else {
                    format!(
                        "missed {} (runner: {} reached)",
                        missed.join(", "),
                        score.waypoints_reached_runner
                    )
                },
            });
        }
        if total > 0 && (expect.all_waypoints || expect.max_time_s.is_some()) {
            let max = expect.max_time_s.unwrap_or(duration_s);
            let t = score.time_to_complete_s;
            criteria.push(Criterion {
                name: "max_time".into(),
                passed: t.is_some_and(|t| t <= max),
                value: t,
                threshold: Some(max),
                comparison: Comparison::AtMost,
                unit: "s".into(),
                attribution: None,
                detail: match t {
                    Some(t) => format!("mission complete at {t:.2} s"),
                    None => "mission not completed".into(),
                },
            });
        }
        let outcome = if score.fsw_failed {
            Outcome::CouldNotRun
        } else if criteria.iter().all(|c| c.passed) {
            Outcome::Passed
        } else {
            Outcome::Failed
        };
        Verdict {
            passed: outcome == Outcome::Passed,
            outcome,
            criteria,
            detectability: Vec::new(),
            attribution_error: None,
        }
    }

    /// The criteria that failed.
    pub fn failed(&self) -> impl Iterator<Item = &Criterion> {
        self.criteria.iter().filter(|c| !c.passed)
    }

    /// The causes of the failed criteria, short ("fsw", "sensor"), distinct, in
    /// criterion order: what a table's "cause" column shows ("" when none).
    pub fn cause_short(&self) -> String {
        let mut words: Vec<&str> = Vec::new();
        for a in self.failed().filter_map(|c| c.attribution.as_ref()) {
            let w = a.cause.short();
            if !words.contains(&w) {
                words.push(w);
            }
        }
        words.join("+")
    }

    /// A criterion by name.
    pub fn criterion(&self, name: &str) -> Option<&Criterion> {
        self.criteria.iter().find(|c| c.name == name)
    }
}

impl fmt::Display for Criterion {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        let mark = if self.passed { "PASS" } else { "FAIL" };
        write!(f, "{mark} {}", self.name)?;
        match (self.value, self.threshold) {
            (Some(v), Some(t)) => write!(
                f,
                ": {} {} (required {} {} {})",
                fmt_num(v),
                self.unit,
                self.comparison,
                fmt_num(t),
                self.unit
            )?,
            (None, Some(t)) => write!(
                f,
                ": — (required {} {} {})",
                self.comparison,
                fmt_num(t),
                self.unit
            )?,
            _ => {}
        }
        write!(f, " — {}", self.detail)
    }
}

impl fmt::Display for Verdict {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self.outcome {
            Outcome::Passed => writeln!(f, "PASSED")?,
            Outcome::CouldNotRun => writeln!(f, "COULD NOT RUN")?,
            Outcome::Failed => {
                let names: Vec<&str> = self.failed().map(|c| c.name.as_str()).collect();
                writeln!(f, "FAILED: {}", names.join(", "))?
            }
        }
        for c in &self.criteria {
            writeln!(f, "  {c}")?;
            if let Some(a) = &c.attribution {
                writeln!(f, "    cause: {a}")?;
            }
        }
        if let Some(e) = &self.attribution_error {
            writeln!(f, "  attribution: not computed: {e}")?;
        }
        Ok(())
    }
}
