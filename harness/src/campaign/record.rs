//! What a campaign keeps of each run once it has flown: the parameter values it was
//! drawn with and the outcome the statistics count. Written to `campaign.json` by
//! every run or partition and read back by `skybench campaign merge`, so the
//! statistics of a merge are computed from exactly what a single machine would have.

use std::collections::BTreeMap;

use serde::{Deserialize, Serialize};

/// A parameter's value in one run: a number (grid step, random draw) or a text (a
/// discrete choice such as a side or a material name).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(untagged)]
pub enum ParamValue {
    /// A numeric value.
    Number(f64),
    /// A discrete, non-numeric choice.
    Text(String),
}

impl ParamValue {
    /// The number, if the value is one.
    pub fn as_number(&self) -> Option<f64> {
        match self {
            ParamValue::Number(x) => Some(*x),
            ParamValue::Text(_) => None,
        }
    }
}

impl std::fmt::Display for ParamValue {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            // Shortest form that reads back the same: 100, 0.012, 2.5.
            ParamValue::Number(x) => write!(f, "{x}"),
            ParamValue::Text(s) => f.write_str(s),
        }
    }
}

/// `a = 1, side = left`: a run's parameters in one line, for lists, captions and errors.
pub fn params_text(params: &BTreeMap<String, ParamValue>) -> String {
    params
        .iter()
        .map(|(k, v)| format!("{k} = {v}"))
        .collect::<Vec<_>>()
        .join(", ")
}

/// How the statistics group a parameter's values into bins. Decided from the whole
/// expansion (never from one partition's share), so every machine bins alike.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(tag = "kind", rename_all = "snake_case")]
pub enum Binning {
    /// One bin per listed value, in this order (grid sweeps, discrete choices).
    Values {
        /// The values, in sweep order.
        values: Vec<ParamValue>,
    },
    /// Numeric draws in equal-width bins: bin k holds `edges[k] ≤ x < edges[k+1]`, the
    /// last bin also `x == edges[last]`.
    Edges {
        /// Bin edges, ascending, at least two.
        edges: Vec<f64>,
    },
}

/// A varied parameter as the statistics and plots see it.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct ParamAxis {
    /// The parameter's name in the campaign file.
    pub name: String,
    /// Unit or short description for axis labels (`m`, `mm`, `deg`), may be empty.
    pub unit: String,
    /// How its values are binned.
    pub binning: Binning,
}

/// The outcome class of one run, as the suite judged it.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum RunStatus {
    /// Every criterion holds.
    Passed,
    /// A criterion fails, or the flight software failed.
    Failed,
    /// Not run (interrupted campaign).
    Skipped,
    /// Could not run or could not be scored.
    Error,
}

/// Whose a failure is, from the attribution (`docs/scoring.md`, "Attribution").
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum FailureCause {
    /// Some failed criterion was feasible for a flight software: its own failure.
    FlightSoftware,
    /// Every failed criterion was attributed to the sensor: no flight software could
    /// have kept the safety zone once the obstacle was detectable.
    SensorLimited,
}

/// One run of a campaign: what was varied and how it ended.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct RunRecord {
    /// Position in the whole campaign's expansion, 0-based (partition-independent).
    pub index: usize,
    /// Run name, also the stem of its scene and evidence files.
    pub name: String,
    /// The value of every varied parameter in this run.
    pub params: BTreeMap<String, ParamValue>,
    /// SHA-256 of the expanded scene file's bytes.
    pub scene_sha256: String,
    /// How it ended.
    pub status: RunStatus,
    /// For a failed run: whose failure it is.
    pub cause: Option<FailureCause>,
    /// Minimum safety-zone time, seconds (∞ is written as null and read as `None`).
    pub min_safety_time_s: Option<f64>,
    /// Minimum hull clearance, metres.
    pub min_clearance_m: Option<f64>,
    /// Obstacle of the minimum clearance.
    pub min_clearance_obstacle: Option<String>,
    /// Simulated time flown, seconds.
    pub sim_time_s: Option<f64>,
    /// One line: the failed criteria, the skip reason or the error.
    pub message: String,
    /// The run's evidence file, relative to the campaign's output directory.
    pub evidence: Option<String>,
    /// SHA-256 of the evidence file as written.
    pub evidence_sha256: Option<String>,
    /// The run's top view picture, relative to the campaign's output directory.
    pub top_view: Option<String>,
}
