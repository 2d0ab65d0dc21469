//! What a closed-loop run is asked to do: the flight software to start, the
//! clock, the links and the limits (everything besides the scene).

use std::path::PathBuf;
use std::time::Duration;

pub use skybench::rig::{ClockChoice, ClockMode, DEFAULT_MAVLINK, Rs400Port};
use skybench::time::SimTimeUs;

/// The flight software to start.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct FswSpec {
    /// Command line with placeholders (`{rs400}`, `{baud}`, `{mavlink}`, `{scene}`).
    pub command: String,
    /// Also write its output to this file.
    pub log: Option<PathBuf>,
}

/// Everything a run needs besides the scene.
#[derive(Debug, Clone)]
pub struct RunConfig {
    /// The clock asked for; `Auto` decides at the first state (see `docs/closed-loop.md`).
    pub clock: ClockChoice,
    /// The autopilot the vehicle link poses as (`--autopilot`).
    pub autopilot: skybench::link::Autopilot,
    /// Paced runs: sim seconds per wall second (`--speed`; 1 = real time).
    pub speed: f64,
    /// Send a TIMESYNC request with every state and count the replies as acknowledgements.
    pub timesync: bool,
    /// `Auto`: wall time to wait for a trusted answer to the first state before pacing.
    pub clock_probe: Duration,
    /// Flight software; `None` runs the bench alone (`serve`).
    pub fsw: Option<FswSpec>,
    /// MAVLink address the bench opens; `None` = no vehicle link (mission on the internal autopilot).
    pub mavlink: Option<String>,
    /// The RS400 line.
    pub rs400: Rs400Port,
    /// Baud override (default: the scene's line).
    pub baud: Option<u32>,
    /// Simulated duration, seconds (default: the scene's); `serve` may pass a huge value.
    pub duration_s: Option<f64>,
    /// Tick (state period), µs; default 20 000 (50 Hz).
    pub tick_us: SimTimeUs,
    /// Lockstep: wall time to wait for one acknowledgment before "stalled".
    pub stall_timeout: Duration,
    /// Wall time to wait for the FSW's first MAVLink message.
    pub connect_timeout: Duration,
    /// Sim time without setpoints before the autopilot returns to the mission, seconds.
    pub offboard_timeout_s: f64,
    /// Path substituted for `{scene}`.
    pub scene_path: Option<PathBuf>,
    /// Keep the MAVLink raw log (for evidence).
    pub raw_log: bool,
    /// End the run when the mission is complete (`serve` keeps flying).
    pub stop_on_mission_complete: bool,
    /// Keep the pose and shot streams in the outcome (the scorer and the
    /// evidence need them). A long `serve` without a recording turns this off
    /// so its memory stays flat for hours.
    pub keep_streams: bool,
    /// MAVLink 2 signing on the vehicle link (`--mavlink-signing-key`): sign what the
    /// bench sends, take only frames signed with the key.
    pub signing_key: Option<skybench::link::SigningKey>,
}

impl Default for RunConfig {
    fn default() -> Self {
        Self {
            clock: ClockChoice::Auto,
            autopilot: skybench::link::Autopilot::default(),
            speed: 1.0,
            timesync: false,
            clock_probe: Duration::from_secs(2),
            fsw: None,
            mavlink: Some(DEFAULT_MAVLINK.to_string()),
            rs400: Rs400Port::Pty { link: None },
            baud: None,
            duration_s: None,
            tick_us: 20_000,
            stall_timeout: Duration::from_secs(5),
            connect_timeout: Duration::from_secs(10),
            offboard_timeout_s: 1.0,
            scene_path: None,
            raw_log: false,
            stop_on_mission_complete: true,
            keep_streams: true,
            signing_key: None,
        }
    }
}
