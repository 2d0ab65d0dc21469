//! What a closed-loop run reports: why it ended, its counters and streams, and
//! the hooks an observer (the console, a streaming recorder) gets each tick.

use std::path::PathBuf;

use serde::Serialize;
use skybench::faults::FaultEvent;
use skybench::link::{LinkStats, PeerReport, RawRecord};
use skybench::rig::RigError;
use skybench::rs400::DeviceStats;
use skybench::rs400::LinkState;
use skybench::sim::{PoseRecord, ShotRecord};
use skybench::time::SimTimeUs;
use skybench::wire::WireChunk;

use super::config::{ClockChoice, ClockMode};
use super::fsw::{FswError, OutputLine};

/// Errors that prevent a run from starting.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum RunError {
    /// The rig (simulation, RS400 line, vehicle link) could not be built or started.
    #[error(transparent)]
    Rig(#[from] RigError),
    /// The flight software could not be started.
    #[error(transparent)]
    Fsw(#[from] FswError),
    /// An option is out of range.
    #[error("run: option {what}: {why}")]
    Option {
        /// The option.
        what: &'static str,
        /// What is wrong.
        why: String,
    },
}

impl RunError {
    /// The scene cannot be flown (bad input: exit code 2), as opposed to a port, the
    /// link or the flight software failing to start.
    pub fn is_bad_scene(&self) -> bool {
        matches!(self, RunError::Rig(e) if e.is_bad_scene())
    }
}

/// Why a run ended.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
#[non_exhaustive]
pub enum EndReason {
    /// The last waypoint was reached.
    MissionComplete,
    /// The scene's duration elapsed.
    Duration,
    /// The hull touched an obstacle.
    Collision,
    /// The FSW exited with a non-zero code or a signal.
    FswCrashed,
    /// The FSW exited with code 0 before the end.
    FswExitedEarly,
    /// Lockstep: the FSW did not acknowledge a state within the watchdog time.
    FswStalled,
    /// The FSW sent no MAVLink message within the connect timeout.
    FswNeverConnected,
    /// The FSW talked MAVLink but did not open the RS400 pty within the connect timeout.
    FswNeverOpenedLine,
    /// Ctrl-C / SIGTERM.
    Interrupted,
}

impl EndReason {
    /// Words for the summary.
    pub fn describe(self) -> &'static str {
        match self {
            EndReason::MissionComplete => "mission complete",
            EndReason::Duration => "scene duration reached",
            EndReason::Collision => "collision",
            EndReason::FswCrashed => "flight software crashed",
            EndReason::FswExitedEarly => "flight software exited early",
            EndReason::FswStalled => "flight software stalled",
            EndReason::FswNeverConnected => "flight software never connected",
            EndReason::FswNeverOpenedLine => "flight software never opened the RS400 line",
            EndReason::Interrupted => "interrupted",
        }
    }

    /// The run failed (anything but mission complete or duration).
    pub fn is_failure(self) -> bool {
        !matches!(self, EndReason::MissionComplete | EndReason::Duration)
    }
}

/// Frame timing of a realtime line, as the RS400 line runner measured it.
#[derive(Debug, Clone, Default, PartialEq, Serialize)]
pub struct LineTiming {
    /// Configured baud.
    pub baud: u32,
    /// Frames paced.
    pub frames: u64,
    /// Bytes paced.
    pub bytes: u64,
    /// Effective baud over the paced bytes.
    pub effective_baud: Option<f64>,
    /// Mean lateness of a byte after its slot, ns.
    pub mean_deviation_ns: f64,
    /// Median lateness of a byte after its slot, ns (to 1 µs below 1 ms).
    pub p50_deviation_ns: Option<u64>,
    /// 99th-percentile lateness of a byte after its slot, ns.
    pub p99_deviation_ns: Option<u64>,
    /// Largest lateness of a byte after its slot, ns.
    pub max_deviation_ns: u64,
    /// Largest delay of a frame's start after its due time, ns.
    pub max_start_late_ns: u64,
}

/// Which clock a run used, and why: stated on the console, in the JSON and JUnit, and
/// in the evidence metadata.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct ClockDecision {
    /// What was asked for (`auto` by default).
    pub requested: ClockChoice,
    /// What the run used.
    pub used: ClockMode,
    /// Paced runs: sim seconds per wall second.
    pub speed: f64,
    /// Sim time of the decision, seconds (0 unless a MAVLink fault lost the first states).
    pub at_sim_s: f64,
    /// Why, in words.
    pub reason: String,
}

impl ClockDecision {
    /// One line: `lockstep (auto: …)`, `realtime ×2 (asked for)`.
    pub fn describe(&self) -> String {
        let used = match self.used {
            ClockMode::Realtime if self.speed != 1.0 => format!("realtime ×{}", self.speed),
            m => m.name().to_string(),
        };
        format!("{used} ({}: {})", self.requested.name(), self.reason)
    }
}

/// The result of a run.
#[derive(Debug, Clone, Serialize)]
pub struct RunOutcome {
    /// Scene name.
    pub scene: String,
    /// The clock the run used.
    pub clock: ClockMode,
    /// The clock asked for.
    pub clock_requested: ClockChoice,
    /// The clock asked for, the one used and why (`None`: the run ended before its first
    /// state, so nothing was decided).
    pub clock_decision: Option<ClockDecision>,
    /// Why it ended.
    pub reason: EndReason,
    /// Sim time at the end, seconds.
    pub sim_time_s: f64,
    /// Wall time of the loop, seconds.
    pub wall_time_s: f64,
    /// Sim seconds per wall second.
    pub real_time_factor: f64,
    /// Waypoints reached, in order.
    pub waypoints_reached: Vec<usize>,
    /// First contact: sim time (s) and obstacle.
    pub collision: Option<(f64, String)>,
    /// How the FSW ended ("exit 3", "signal 15 (SIGTERM)"), if one ran.
    pub fsw_exit: Option<String>,
    /// The FSW's command line as started.
    pub fsw_command: Option<Vec<String>>,
    /// The FSW's last output lines.
    pub fsw_output_tail: Vec<String>,
    /// Processes of the FSW's tree its stop found outside its process group (escaped
    /// with `setsid`, or holding its output open), each with its pid and fate.
    pub fsw_leftovers: Vec<String>,
    /// Vehicle-link counters.
    pub link_stats: Option<LinkStats>,
    /// Who talked on the vehicle link: the flight software's peer, any change of it,
    /// and every stranger (ignored) with its datagram count and first sim time.
    pub link_peer: Option<PeerReport>,
    /// RS400 device and line counters.
    pub device_stats: DeviceStats,
    /// Realtime line timing.
    pub line_timing: Option<LineTiming>,
    /// Sim time spent following setpoints, seconds.
    pub offboard_time_s: f64,
    /// Vehicle pose each tick (µs, pose).
    pub poses: Vec<(SimTimeUs, PoseRecord)>,
    /// Every shot with its truth.
    pub shots: Vec<ShotRecord>,
    /// MAVLink traffic both ways (only with `RunConfig::raw_log`; for evidence).
    #[serde(skip)]
    pub mavlink_raw: Vec<RawRecord>,
    /// Every FSW output line kept (for evidence).
    #[serde(skip)]
    pub fsw_output: Vec<OutputLine>,
    /// Bytes on the RS400 line both ways (only with `RunConfig::raw_log`; for evidence).
    #[serde(skip)]
    pub rs400_raw: Vec<WireChunk>,
    /// Active fault families of the scene's `[faults]` ("preset default-mix", "sensor", …).
    pub active_faults: Vec<String>,
    /// Every injected fault with its sim time (see `docs/faults.md`).
    pub faults: Vec<FaultEvent>,
}

impl RunOutcome {
    /// The process exit code: 0 success, 1 failure, 130 interrupted.
    pub fn exit_code(&self) -> u8 {
        match self.reason {
            EndReason::Interrupted => 130,
            r if r.is_failure() => 1,
            _ => 0,
        }
    }
}

/// What a run announces before its loop starts.
#[derive(Debug, Clone, PartialEq)]
pub struct Ready {
    /// The RS400 device path to open.
    pub rs400_path: PathBuf,
    /// Its baud.
    pub baud: u32,
    /// The MAVLink address the far end should open.
    pub mavlink_peer: Option<String>,
    /// The FSW's command line, if one is started.
    pub fsw_argv: Option<Vec<String>>,
}

/// A snapshot handed to the observer every tick.
#[derive(Debug, Clone)]
pub struct Status {
    /// Sim time, seconds.
    pub sim_time_s: f64,
    /// Wall time since the loop started, seconds.
    pub wall_s: f64,
    /// Device counters.
    pub device: DeviceStats,
    /// The RS400 line's state.
    pub line: LinkState,
    /// A MAVLink peer has spoken.
    pub mavlink_connected: bool,
    /// Following setpoints.
    pub offboard: bool,
}

/// Hooks for a caller that shows progress (`serve`'s status line).
pub trait Observer {
    /// The ports are open (and the FSW started); called once.
    fn ready(&mut self, _info: &Ready) {}
    /// The clock is decided (at once for `lockstep`/`realtime`, at the first state for `auto`).
    fn clock(&mut self, _decision: &ClockDecision) {}
    /// Called once per tick.
    fn status(&mut self, _status: &Status) {}
    /// Called once per tick (and once at the end) with what the streams gained since the
    /// last call, for an observer that records as the run goes (a power cut keeps it).
    fn record(&mut self, _new: &Recorded<'_>) {}
}

/// The streams' entries added since the last [`Observer::record`] call.
#[derive(Debug, Clone, Copy)]
pub struct Recorded<'a> {
    /// Vehicle poses with their sim time.
    pub poses: &'a [(SimTimeUs, PoseRecord)],
    /// Shots with their truth.
    pub shots: &'a [ShotRecord],
    /// RS400 line bytes both ways (when recording).
    pub wire: &'a [WireChunk],
    /// MAVLink traffic both ways (when recording).
    pub mavlink: &'a [RawRecord],
    /// Faults injected (always kept: they are few and the verdict names them).
    pub faults: &'a [FaultEvent],
}
