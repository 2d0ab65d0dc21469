//! Physics-backed scoring of a run: hull-to-obstacle clearance at every tick
//! (parry distance queries), a continuous check between ticks (shape casts), the
//! safety-zone time of the paper, CPA and TCAS tau for movers, waypoints, path
//! lengths, and the pass/fail [`Verdict`] against the scene's `[expect]` block.
//!
//! Input is plain data ([`PoseSample`], [`RunFacts`]) so the closed-loop runner,
//! `skybench score` (poses re-read from an MCAP file) and tests fill it alike.
//! Frames and units: NED metres, m/s, integer microseconds (see `skybench::frames`).
//! The definitions and the broad-phase argument are in `docs/scoring.md`.
//!
//! [`Scorer::score`] composes passes, one job each: `track` (checked samples),
//! `movers` (exact per tick, CPA, tau), `statics` (broad-phase passes 1 and 2,
//! sweeps), `records` (per-tick records, minima, collision), `route`
//! (waypoints, paths); `probe` counts every query and `tally` keeps what they
//! find. The geometry (distances, shape casts, bounds, hull) is
//! `skybench::world::query`'s. [`attribution`] then labels a failed verdict's
//! criteria flight software or sensor-limited ([`judge`]).

pub mod attribution;
mod ground;
mod movers;
mod probe;
mod records;
mod route;
mod scorer;
mod statics;
mod tally;
mod track;
mod verdict;

use nalgebra::UnitQuaternion;
use serde::{Deserialize, Serialize};
use skybench::scene::Vec3;

pub use attribution::{Attribution, Cause, judge};
pub use scorer::{Minima, ScoreOptions, Scorer};
pub use verdict::{Comparison, Criterion, Outcome, Verdict};

/// Errors of scoring; each names the input at fault.
#[derive(Debug, thiserror::Error)]
pub enum ScoreError {
    /// The world of the scene could not be built.
    #[error("score: building the world")]
    World(#[from] skybench::world::WorldError),
    /// A pose sample is not usable (non-finite number, time going backwards).
    #[error("score: pose sample {index} (t = {t_us} µs): {what}")]
    BadSample {
        /// Index of the sample in the input.
        index: usize,
        /// Its time, µs.
        t_us: u64,
        /// What is wrong.
        what: String,
    },
    /// A pose is not finite or too large for parry (f32); the query was not made.
    #[error(
        "score: obstacle `{obstacle}`: the {what} pose is not finite or not within ±{max:e} m (parry works in f32)",
        max = skybench::world::MAX_COORD_M
    )]
    OutOfRange {
        /// Obstacle name.
        obstacle: String,
        /// Whose pose ("vehicle", "obstacle").
        what: &'static str,
    },
    /// Parry has no query for the hull against this obstacle's shape.
    #[error("score: obstacle `{obstacle}`: parry cannot {query} the hull against its shape")]
    Unsupported {
        /// Obstacle name.
        obstacle: String,
        /// Which query.
        query: &'static str,
    },
}

impl From<skybench::world::query::QueryError> for ScoreError {
    fn from(e: skybench::world::query::QueryError) -> Self {
        use skybench::world::query::QueryError;
        match e {
            QueryError::Unsupported(u) => u.into(),
            QueryError::OutOfRange { obstacle, what } => ScoreError::OutOfRange { obstacle, what },
        }
    }
}

impl From<skybench::world::query::Unsupported> for ScoreError {
    fn from(e: skybench::world::query::Unsupported) -> Self {
        ScoreError::Unsupported {
            obstacle: e.obstacle,
            query: e.query,
        }
    }
}

/// One vehicle state of a run, as the runner samples it every tick.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct PoseSample {
    /// Simulated time, µs since the start.
    pub t_us: u64,
    /// Position of the vehicle reference point, NED metres.
    pub position: Vec3,
    /// Attitude, body (FRD) to world (NED).
    pub attitude: UnitQuaternion<f64>,
    /// Velocity over the ground, NED m/s.
    pub ground_velocity: Vec3,
}

impl PoseSample {
    /// A sample from heading, climb and bank (radians) with the velocity along
    /// the heading at `ground_speed_mps` (no wind drift: use the true ground
    /// velocity when the runner has it).
    pub fn from_euler(
        t_us: u64,
        position: Vec3,
        heading_rad: f64,
        climb_rad: f64,
        bank_rad: f64,
        ground_speed_mps: f64,
    ) -> Self {
        Self {
            t_us,
            position,
            attitude: skybench::frames::body_to_world(heading_rad, climb_rad, bank_rad),
            ground_velocity: skybench::frames::direction(heading_rad, climb_rad) * ground_speed_mps,
        }
    }

    /// A sample from a runner's pose record (angles in degrees; see [`PoseSample::from_euler`]).
    pub fn from_record(t_us: u64, r: &skybench::sim::PoseRecord) -> Self {
        Self::from_euler(
            t_us,
            Vec3::new(r.position[0], r.position[1], r.position[2]),
            r.heading_deg.to_radians(),
            r.climb_deg.to_radians(),
            r.bank_deg.to_radians(),
            r.ground_speed_mps,
        )
    }
}

/// A waypoint the runner (autopilot or FSW mission state) reports as reached.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub struct ReachedWaypoint {
    /// Mission index from 0.
    pub index: usize,
    /// When, µs, if the runner knows.
    pub t_us: Option<u64>,
}

/// Facts of a run that the poses do not contain, handed over by the runner.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
pub struct RunFacts {
    /// Why the run ended, as the runner words it (e.g. "duration", "fsw exited", "stalled").
    pub end_reason: String,
    /// The flight software failed (crash at start, never connected, stalled):
    /// the verdict is "could not run", whatever the poses say.
    pub fsw_failed: bool,
    /// The FSW's exit status, if it exited.
    pub fsw_exit: Option<String>,
    /// Number of lockstep stalls.
    pub stalls: u64,
    /// Waypoints the runner saw reached.
    pub waypoints_reached: Vec<ReachedWaypoint>,
    /// Sensor statistics, passed through unchanged.
    pub sensor: serde_json::Value,
    /// Link statistics (MAVLink, serial line), passed through unchanged.
    pub link: serde_json::Value,
    /// Further FSW health data, passed through unchanged.
    pub fsw: serde_json::Value,
}

/// A minimum clearance: how much, when, where and against what.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct ClearanceAt {
    /// Hull-to-obstacle distance, metres (0 = touching or intersecting).
    pub clearance_m: f64,
    /// Time, µs.
    pub t_us: u64,
    /// Time, seconds.
    pub t_s: f64,
    /// Obstacle name.
    pub obstacle: String,
    /// Obstacle index (scene order, terrain last).
    pub obstacle_index: usize,
    /// Vehicle reference point, NED.
    pub vehicle_position: [f64; 3],
    /// Closest point on the hull, NED (`None` when intersecting).
    pub hull_point: Option<[f64; 3]>,
    /// Closest point on the obstacle, NED (`None` when intersecting).
    pub obstacle_point: Option<[f64; 3]>,
}

/// The minimum safety-zone time t = clearance / ground speed.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct SafetyTimeAt {
    /// t, seconds.
    pub safety_time_s: f64,
    /// Time, µs.
    pub t_us: u64,
    /// Time, seconds.
    pub t_s: f64,
    /// Clearance at that tick, metres.
    pub clearance_m: f64,
    /// Ground speed at that tick, m/s.
    pub ground_speed_mps: f64,
    /// Nearest obstacle at that tick.
    pub obstacle: String,
}

/// How a contact was found.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum ContactSource {
    /// A per-tick distance query found the hull intersecting.
    Tick,
    /// The shape cast between two ticks hit.
    Sweep,
}

/// The first contact of the hull with an obstacle.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Collision {
    /// First contact time, µs (rounded down inside a tick).
    pub t_us: u64,
    /// First contact time, seconds (not rounded).
    pub t_s: f64,
    /// Obstacle name.
    pub obstacle: String,
    /// Obstacle index.
    pub obstacle_index: usize,
    /// Vehicle reference point at contact, NED (interpolated inside a tick).
    pub vehicle_position: [f64; 3],
    /// Tick query or sweep.
    pub source: ContactSource,
}

/// Closest point of approach and TCAS tau against one moving obstacle.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct MoverScore {
    /// Obstacle name.
    pub obstacle: String,
    /// Obstacle index.
    pub obstacle_index: usize,
    /// Smallest hull-to-obstacle distance over the run, metres.
    pub cpa_m: f64,
    /// When, seconds.
    pub cpa_t_s: f64,
    /// Smallest tau = −range / range-rate while closing, seconds (`None` if never closing).
    pub min_tau_s: Option<f64>,
    /// When, seconds.
    pub min_tau_t_s: Option<f64>,
}

/// One mission waypoint: reached per the poses and per the runner.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct WaypointScore {
    /// Mission index from 0.
    pub index: usize,
    /// Position, NED.
    pub position: [f64; 3],
    /// Horizontal acceptance radius used, metres.
    pub radius_m: f64,
    /// First time (s) the vehicle came within the radius, after the previous waypoint.
    pub reached_t_s: Option<f64>,
    /// Smallest horizontal distance over the run after the previous waypoint, metres.
    pub min_distance_m: Option<f64>,
    /// The runner reported this waypoint reached.
    pub runner_reached: bool,
    /// The runner's time, seconds, if known.
    pub runner_t_s: Option<f64>,
}

/// The score of one run: what the verdict is judged from and the evidence file stores.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Score {
    /// Scene name.
    pub scene: String,
    /// Number of pose samples scored.
    pub ticks: u64,
    /// First sample time, seconds.
    pub start_t_s: f64,
    /// Last sample time, seconds.
    pub end_t_s: f64,
    /// Minimum clearance over the run (`None` without obstacles or samples).
    pub min_clearance: Option<ClearanceAt>,
    /// Minimum safety-zone time (`None` if never moving near an obstacle).
    pub min_safety_time: Option<SafetyTimeAt>,
    /// First contact, if any.
    pub collision: Option<Collision>,
    /// Every moving obstacle.
    pub movers: Vec<MoverScore>,
    /// Every mission waypoint.
    pub waypoints: Vec<WaypointScore>,
    /// Waypoints reached per the poses.
    pub waypoints_reached: usize,
    /// Waypoints reached per the runner.
    pub waypoints_reached_runner: usize,
    /// Flown path length, metres.
    pub flown_path_m: f64,
    /// Planned path length (start → waypoints polyline), metres.
    pub planned_path_m: f64,
    /// Time the last waypoint was reached (per the poses), seconds.
    pub time_to_complete_s: Option<f64>,
    /// Why the run ended.
    pub end_reason: String,
    /// The FSW failed (verdict: could not run).
    pub fsw_failed: bool,
    /// FSW exit status.
    pub fsw_exit: Option<String>,
    /// Lockstep stalls.
    pub stalls: u64,
    /// Sensor statistics (pass-through).
    pub sensor: serde_json::Value,
    /// Link statistics (pass-through).
    pub link: serde_json::Value,
    /// FSW health data (pass-through).
    pub fsw: serde_json::Value,
    /// Exact distance queries made (the broad phase skipped the rest).
    pub exact_queries: u64,
    /// Shape casts made between ticks.
    pub sweep_casts: u64,
}

/// One tick's clearance, compact, for the `/score/clearance` topic and plots.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct ClearanceRecord {
    /// Time, µs.
    pub t_us: u64,
    /// Clearance to the nearest obstacle, metres (`None` without obstacles).
    pub clearance_m: Option<f64>,
    /// `clearance_m` is exact; when false it is a proven lower bound (far from everything).
    pub exact: bool,
    /// Nearest obstacle index (when exact).
    pub obstacle: Option<u32>,
    /// Closest point on the hull, NED (when exact and not intersecting).
    pub hull_point: Option<[f64; 3]>,
    /// Closest point on the obstacle, NED (when exact and not intersecting).
    pub obstacle_point: Option<[f64; 3]>,
    /// Ground speed, m/s.
    pub ground_speed_mps: f64,
    /// Safety-zone time clearance / ground speed, s (`None` at rest or without obstacles).
    pub safety_time_s: Option<f64>,
    /// Smallest TCAS tau over the movers closing at this tick, s.
    pub tau_s: Option<f64>,
}

/// A score with its per-tick records.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct ScoredRun {
    /// The per-run score.
    pub score: Score,
    /// One record per pose sample.
    pub ticks: Vec<ClearanceRecord>,
}

/// `[x, y, z]` of a vector.
fn arr(v: &Vec3) -> [f64; 3] {
    [v.x, v.y, v.z]
}
