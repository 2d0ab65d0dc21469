//! The loop: per tick, advance the simulation, put the tick's range frames on
//! the line, send the state over MAVLink, take the flight software's answers
//! and apply them; pace to the wall clock (realtime) or to the flight
//! software's acknowledgments (lockstep); stop on the first end condition.

use std::path::{Path, PathBuf};
use std::time::{Duration, Instant};

use serde::Serialize;
use skybench::airframe::{Autopilot, AutopilotEvent};
use skybench::faults::{FaultEvent, FaultSet, LineFaultModel};
use skybench::frames::{Geodetic, geodetic_to_ned};
use skybench::link::{
    Command, FlightMode, LinkConfig, LinkError, LinkEvent, LinkStats, RawRecord, VehicleLink,
};
use skybench::rs400::transport::{
    LineRunner, LinkState, MeasurementSource, Transport, TransportError,
};
use skybench::rs400::{
    DeviceError, DeviceStats, Profile, ProfileError, Rs400Device, check_line_capacity,
};
use skybench::scene::{Scene, Vec3};
use skybench::sim::{PoseRecord, ShotRecord, SimError, SimOptions, Simulation};
use skybench::time::{SimTimeUs, US_PER_S};
use skybench::wire::{Direction, WireChunk};

use super::contact::ContactTest;
use super::fsw::{FswError, FswProcess, OutputLine, Placeholders, describe_exit, expand_command};
use super::offboard::Offboard;
use super::vehicle::{mission_from_items, mission_items, seconds, telemetry};
use crate::signals;

/// How sim time relates to wall time.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
pub enum ClockMode {
    /// One sim second per wall second (the only mode for a real flight computer).
    Realtime,
    /// A tick advances only after the FSW acknowledged the last state.
    Lockstep,
}

/// Where the RS400 line goes.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum Rs400Port {
    /// A new pseudo-terminal, optionally with a stable symlink to its slave.
    Pty {
        /// Symlink path (`--link`).
        link: Option<PathBuf>,
    },
    /// A real serial device.
    Serial(PathBuf),
}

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
    /// Clock mode.
    pub clock: ClockMode,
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
}

impl Default for RunConfig {
    fn default() -> Self {
        Self {
            clock: ClockMode::Lockstep,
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
        }
    }
}

/// Most realtime line traffic held between two drains (one tick): far above any line's rate.
const TAP_LIMIT_BYTES: usize = 16 << 20;

/// Longest a lockstep tick waits for its RS400 frames to reach the FSW's side of the pty.
pub const SETTLE_TIMEOUT: Duration = Duration::from_millis(50);
/// Consecutive waits that time out before the run stops waiting (see the loop).
const SETTLE_MISSES_BEFORE_GIVING_UP: u32 = 3;

/// Default bench address: UDP on loopback, an ephemeral port per run (parallel runs never collide).
pub const DEFAULT_MAVLINK: &str = "udpin:127.0.0.1:0";

/// Errors that prevent a run from starting.
#[derive(Debug, thiserror::Error)]
pub enum RunError {
    /// The simulation could not be built.
    #[error("run")]
    Sim(#[from] SimError),
    /// The sensor's protocol profile.
    #[error("run")]
    Profile(#[from] ProfileError),
    /// The device refuses the scene's rate (range or line capacity).
    #[error("run")]
    Device(#[from] DeviceError),
    /// The RS400 transport.
    #[error("run")]
    Transport(#[from] TransportError),
    /// The vehicle link.
    #[error("run")]
    Link(#[from] LinkError),
    /// The flight software could not be started.
    #[error("run")]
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

/// Why a run ended.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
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

/// The result of a run.
#[derive(Debug, Clone, Serialize)]
pub struct RunOutcome {
    /// Scene name.
    pub scene: String,
    /// Clock mode.
    pub clock: ClockMode,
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
    /// Vehicle-link counters.
    pub link_stats: Option<LinkStats>,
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

/// How much of each stream the observer has been handed.
#[derive(Default)]
struct Handed {
    poses: usize,
    shots: usize,
    wire: usize,
    mavlink: usize,
    faults: usize,
}

impl Handed {
    /// Hands `obs` the entries added since the last call.
    fn hand(&mut self, p: &Progress, obs: &mut dyn Observer) {
        let wire = p.wire.as_deref().unwrap_or(&[]);
        obs.record(&Recorded {
            poses: p.poses.get(self.poses..).unwrap_or(&[]),
            shots: p.shots.get(self.shots..).unwrap_or(&[]),
            wire: wire.get(self.wire..).unwrap_or(&[]),
            mavlink: p.raw.get(self.mavlink..).unwrap_or(&[]),
            faults: p.faults.events.get(self.faults..).unwrap_or(&[]),
        });
        *self = Handed {
            poses: p.poses.len(),
            shots: p.shots.len(),
            wire: wire.len(),
            mavlink: p.raw.len(),
            faults: p.faults.events.len(),
        };
    }
}

struct NoObserver;
impl Observer for NoObserver {}

/// Runs `scene` with `cfg` to its end.
pub fn run(scene: &Scene, cfg: &RunConfig) -> Result<RunOutcome, RunError> {
    run_observed(scene, cfg, &mut NoObserver)
}

/// The RS400 line: written by the loop itself (lockstep) or by the paced line thread (realtime).
enum Line {
    Direct {
        transport: Transport,
        device: Rs400Device,
    },
    Threaded(LineRunner),
    /// Between setup and the loop start (the thread starts with the clock).
    Pending {
        transport: Transport,
        device: Rs400Device,
    },
}

impl Line {
    /// Realtime: start the paced thread now (its epoch is sim time 0), tapping the line's
    /// traffic when `tap` (recording); the thread applies the line faults `faults`.
    /// The thread takes the model over; lockstep lines leave it where it is.
    fn start(self, tap: bool, faults: &mut LineFaultModel) -> Result<Line, RunError> {
        match self {
            Line::Pending { transport, device } => {
                let model = std::mem::replace(faults, LineFaultModel::disabled());
                let r = LineRunner::spawn_with_faults(
                    transport,
                    device,
                    MeasurementSource::Channel,
                    Some(model),
                )?;
                if tap {
                    r.enable_tap(TAP_LIMIT_BYTES);
                }
                Ok(Line::Threaded(r))
            }
            other => Ok(other),
        }
    }

    /// Realtime: the line thread's traffic since the last call into `wire` (its clock is
    /// sim time), and the faults it injected into `faults`.
    fn drain_tap(&self, wire: Option<&mut Vec<WireChunk>>, faults: &mut Vec<FaultEvent>) {
        if let Line::Threaded(r) = self {
            faults.extend(r.drain_fault_events());
        }
        if let (Line::Threaded(r), Some(w)) = (self, wire) {
            w.extend(r.drain_tap());
        }
    }

    /// Lockstep: host bytes that arrived are applied at `now_us`; returns a new rate, if any.
    fn host(&mut self, now_us: SimTimeUs, wire: Option<&mut Vec<WireChunk>>) -> Option<f64> {
        let Line::Direct { transport, device } = self else {
            return None;
        };
        let before = device.rate_hz();
        let mut buf = [0u8; 1024];
        let mut wire = wire;
        // Bounded: a flood cannot keep the loop here forever.
        for _ in 0..64 {
            let n = transport.read(&mut buf);
            if n == 0 {
                break;
            }
            let got = buf.get(..n).unwrap_or(&[]);
            record_wire(&mut wire, now_us, Direction::FromFsw, got);
            let reply = device.on_host_bytes(now_us, got);
            if !reply.is_empty() {
                record_wire(&mut wire, now_us, Direction::ToFsw, &reply);
                write_counted(transport, device, &reply);
            }
        }
        let after = device.rate_hz();
        (after != before).then_some(after)
    }

    /// A shot's measurement at `t_us`.
    fn shot(
        &mut self,
        t_us: SimTimeUs,
        range_m: Option<f64>,
        wire: Option<&mut Vec<WireChunk>>,
        faults: &mut FaultSet,
    ) {
        match self {
            Line::Direct { transport, device } => {
                if let Some(frame) = device.measurement(t_us, range_m) {
                    let mut wire = wire;
                    if faults.line.enabled() {
                        // The faulted line: what the FSW receives, as it receives it.
                        faults.line.submit(t_us, &frame, &mut faults.events);
                        let due = faults.line.due(t_us);
                        if !due.is_empty() {
                            record_wire(&mut wire, t_us, Direction::ToFsw, &due);
                            write_counted(transport, device, &due);
                        }
                    } else {
                        record_wire(&mut wire, t_us, Direction::ToFsw, &frame);
                        write_counted(transport, device, &frame);
                    }
                }
            }
            Line::Threaded(r) => {
                r.submit(t_us, range_m);
            }
            Line::Pending { .. } => {}
        }
    }

    /// Lockstep: line bytes held back by latency faults that are due by `now_us`.
    fn release(
        &mut self,
        now_us: SimTimeUs,
        wire: Option<&mut Vec<WireChunk>>,
        faults: &mut FaultSet,
    ) {
        if let Line::Direct { transport, device } = self {
            let due = faults.line.due(now_us);
            if !due.is_empty() {
                let mut wire = wire;
                record_wire(&mut wire, now_us, Direction::ToFsw, &due);
                write_counted(transport, device, &due);
            }
        }
    }

    /// Lockstep: waits until the frames written since the last call are readable by the
    /// FSW (a pty delivers asynchronously), so a state never overtakes its frames. False
    /// when they were not within [`SETTLE_TIMEOUT`].
    fn settle(&mut self) -> bool {
        match self {
            Line::Direct { transport, .. } => transport.settle(SETTLE_TIMEOUT),
            _ => true,
        }
    }

    fn refresh(&mut self) {
        if let Line::Direct { transport, device } | Line::Pending { transport, device } = self
            && transport.refresh() == Some(LinkState::Connected)
        {
            device.stats_mut().reconnects += 1;
        }
    }

    fn state(&self) -> LinkState {
        match self {
            Line::Direct { transport, .. } | Line::Pending { transport, .. } => transport.state(),
            Line::Threaded(r) => r.stats().link,
        }
    }

    fn device_stats(&self) -> DeviceStats {
        match self {
            Line::Direct { device, .. } | Line::Pending { device, .. } => device.stats().clone(),
            Line::Threaded(r) => r.stats().device,
        }
    }

    fn finish(self, baud: u32) -> (DeviceStats, Option<LineTiming>) {
        match self {
            Line::Direct { device, .. } | Line::Pending { device, .. } => {
                (device.stats().clone(), None)
            }
            Line::Threaded(r) => {
                let s = r.stop();
                let p = &s.pacer;
                let timing = LineTiming {
                    baud,
                    frames: p.frames,
                    bytes: p.bytes,
                    effective_baud: p.effective_baud(),
                    mean_deviation_ns: if p.bytes > 0 {
                        p.sum_deviation_ns as f64 / p.bytes as f64
                    } else {
                        0.0
                    },
                    p50_deviation_ns: p.deviations.quantile_ns(0.5),
                    p99_deviation_ns: p.deviations.quantile_ns(0.99),
                    max_deviation_ns: p.max_deviation_ns,
                    max_start_late_ns: s.max_start_late_ns,
                };
                (s.device, Some(timing))
            }
        }
    }
}

/// Keeps a copy of line bytes for the evidence when recording is on.
fn record_wire(
    wire: &mut Option<&mut Vec<WireChunk>>,
    t_us: SimTimeUs,
    direction: Direction,
    bytes: &[u8],
) {
    if let Some(w) = wire.as_deref_mut() {
        w.push(WireChunk {
            t_us,
            direction,
            bytes: bytes.to_vec(),
        });
    }
}

fn write_counted(transport: &mut Transport, device: &mut Rs400Device, bytes: &[u8]) {
    let out = transport.write(bytes);
    let st = device.stats_mut();
    st.bytes_dropped += out.dropped as u64;
    if out.error {
        st.line_errors += 1;
    }
}

/// Mutable state of one run besides the big parts.
struct Progress {
    reason: Option<EndReason>,
    waypoints: Vec<usize>,
    collision: Option<(f64, String)>,
    poses: Vec<(SimTimeUs, PoseRecord)>,
    shots: Vec<ShotRecord>,
    /// Copy of [`RunConfig::keep_streams`] for the shot handler.
    keep_streams: bool,
    offboard_ticks: u64,
    raw: Vec<RawRecord>,
    /// RS400 line bytes, when recording (`RunConfig::raw_log`).
    wire: Option<Vec<WireChunk>>,
    /// The scene's fault models and the faults injected so far.
    faults: FaultSet,
}

/// Runs `scene` with `cfg`, reporting to `obs`.
pub fn run_observed(
    scene: &Scene,
    cfg: &RunConfig,
    obs: &mut dyn Observer,
) -> Result<RunOutcome, RunError> {
    let duration_s = cfg.duration_s.unwrap_or(scene.duration_s);
    if !(duration_s.is_finite() && duration_s > 0.0) {
        return Err(RunError::Option {
            what: "duration",
            why: format!("{duration_s} s is not a positive duration"),
        });
    }
    if !(1_000..=1_000_000).contains(&cfg.tick_us) {
        return Err(RunError::Option {
            what: "tick",
            why: format!("{} µs is outside 1 ms – 1 s", cfg.tick_us),
        });
    }
    let end_us = (duration_s * US_PER_S as f64)
        .min(u64::MAX as f64 / 2.0)
        .round() as SimTimeUs;

    // The line: profile merged with the scene's serial settings, the baud override last.
    let profile_path = scene.sensor.line.profile.as_ref().map(|p| {
        if p.is_absolute() {
            p.clone()
        } else {
            scene.base_dir.join(p)
        }
    });
    let mut line_settings = scene.sensor.line.clone();
    if let Some(b) = cfg.baud {
        line_settings.baud = b;
    }
    let profile = Profile::load(profile_path.as_deref())?.with_line(&line_settings);
    check_line_capacity(
        scene.sensor.rate_hz,
        skybench::rs400::max_frame_len(&profile),
        &line_settings,
    )
    .map_err(DeviceError::from)?;
    let device = Rs400Device::new(&profile, scene.sensor.rate_hz)?;
    let mut sim = Simulation::new(scene, &SimOptions::default())?;
    let transport = match &cfg.rs400 {
        Rs400Port::Pty { link } => Transport::pty(link.as_deref())?,
        Rs400Port::Serial(path) => Transport::serial(path, &line_settings)?,
    };
    let rs400_path = transport.device_path().to_path_buf();
    let mut line = match cfg.clock {
        ClockMode::Lockstep => Line::Direct { transport, device },
        ClockMode::Realtime => Line::Pending { transport, device },
    };

    let mut link = match &cfg.mavlink {
        Some(address) => {
            let mut l = VehicleLink::open(LinkConfig {
                address: address.clone(),
                raw_log: cfg.raw_log,
                ..LinkConfig::default()
            })?;
            l.set_mission(mission_items(&scene.origin, &scene.mission));
            Some(l)
        }
        None => None,
    };
    let mavlink_peer = link.as_ref().map(|l| l.peer_address());

    let mut fsw = match &cfg.fsw {
        Some(spec) => {
            let argv = expand_command(
                &spec.command,
                &Placeholders {
                    rs400: rs400_path.display().to_string(),
                    baud: line_settings.baud.to_string(),
                    mavlink: mavlink_peer.clone().unwrap_or_default(),
                    scene: cfg
                        .scene_path
                        .as_deref()
                        .map(|p| p.display().to_string())
                        .unwrap_or_default(),
                },
            )?;
            Some(FswProcess::spawn(&argv, spec.log.as_deref())?)
        }
        None => None,
    };
    obs.ready(&Ready {
        rs400_path: rs400_path.clone(),
        baud: line_settings.baud,
        mavlink_peer,
        fsw_argv: fsw.as_ref().map(|f| f.argv().to_vec()),
    });

    let mut p = Progress {
        reason: None,
        waypoints: Vec::new(),
        collision: None,
        poses: Vec::new(),
        shots: Vec::new(),
        keep_streams: cfg.keep_streams,
        offboard_ticks: 0,
        raw: Vec::new(),
        wire: cfg.raw_log.then(Vec::new),
        faults: FaultSet::new(scene),
    };
    let contact = ContactTest::new(&scene.vehicle.hull);
    let mut offboard = Offboard::new(cfg.offboard_timeout_s);

    // Wait for the FSW's first message and for it to open the range finder's line
    // before sim time starts (both clocks: a realtime run must not fly half its
    // mission while the FSW boots; a sense-and-avoid FSW that never reads its sensor
    // is named as such instead of flying blind into the first obstacle).
    if let (Some(l), Some(f)) = (link.as_mut(), fsw.as_mut()) {
        let t0 = Instant::now();
        while l.stats().messages_in.is_empty() || line.state() != LinkState::Connected {
            line.refresh();
            for ev in l.poll_timeout(Duration::from_millis(10)) {
                // Setpoints before t = 0 are not applied; commands (uploads) are.
                if let LinkEvent::Command(c) = ev {
                    apply_command(c, 0, scene, &mut sim, l, &mut offboard);
                }
            }
            if let Some(r) = fsw_end(f) {
                p.reason = Some(r);
                break;
            }
            if signals::stop_requested() {
                p.reason = Some(EndReason::Interrupted);
                break;
            }
            if t0.elapsed() > cfg.connect_timeout {
                p.reason = Some(if l.stats().messages_in.is_empty() {
                    EndReason::FswNeverConnected
                } else {
                    EndReason::FswNeverOpenedLine
                });
                break;
            }
        }
    }

    let started = Instant::now();
    let (mut settling, mut settle_misses) = (true, 0u32);
    line = line.start(p.wire.is_some(), &mut p.faults.line)?;
    let mut t: SimTimeUs = 0;
    if p.reason.is_none() {
        // The FSW may have opened the line just now: see it before frame 0.
        line.refresh();
        let adv = sim.advance_to(0);
        on_advance(adv, &mut p, &mut line, link.as_mut(), &sim);
    }
    let keep_flying = !cfg.stop_on_mission_complete;
    let mut handed = Handed::default();
    while p.reason.is_none() {
        // Realtime: the state of time t leaves when the wall clock reaches t.
        if cfg.clock == ClockMode::Realtime {
            loop {
                let now = started.elapsed();
                let due = Duration::from_micros(t);
                if now >= due {
                    break;
                }
                let wait = (due - now).min(Duration::from_millis(5));
                match link.as_mut() {
                    Some(l) => {
                        for ev in l.poll_timeout(wait) {
                            apply_event(ev, t, scene, &mut sim, l, &mut offboard);
                        }
                    }
                    None => std::thread::sleep(wait),
                }
            }
        }
        line.refresh();
        line.release(t, p.wire.as_mut(), &mut p.faults);
        if settling {
            settle_misses = if line.settle() { 0 } else { settle_misses + 1 };
            // An FSW that reads its port as bytes arrive (a reader thread) keeps the
            // slave's queue below what was written: every wait would time out. Stop
            // waiting after a few misses in a row rather than slow every tick.
            if settle_misses >= SETTLE_MISSES_BEFORE_GIVING_UP {
                settling = false;
                tracing::warn!(
                    "rs400 pty: frames not seen in the FSW's input queue within \
                     {SETTLE_TIMEOUT:?}, {settle_misses} ticks in a row (it reads as bytes \
                     arrive, or its port is canonical): no longer waiting for delivery \
                     before each state"
                );
            }
        }
        if let Some(l) = link.as_mut() {
            let mut tel = telemetry(&scene.origin, t, sim.state());
            let ev = &mut p.faults.events;
            p.faults.gnss.apply(t, &mut tel, &scene.origin, ev);
            // MAVLink faults act on the state stream: a lost state is never sent (and
            // never awaited), a delayed or reordered one leaves at a later tick.
            let sent = if p.faults.mavlink.enabled() {
                p.faults.mavlink.offer(t, tel, ev);
                p.faults.mavlink.due(t)
            } else {
                vec![tel]
            };
            for s in &sent {
                l.tick(s);
            }
            let awaited = sent.last().map(|s| s.time_boot_ms);
            let mut ack_wait = Instant::now();
            loop {
                for ev in l.poll() {
                    apply_event(ev, t, scene, &mut sim, l, &mut offboard);
                }
                if cfg.clock == ClockMode::Realtime
                    || awaited.is_none_or(|ms| l.fsw_acknowledged(ms))
                {
                    break;
                }
                if let Some(f) = fsw.as_mut()
                    && let Some(r) = fsw_end(f)
                {
                    p.reason = Some(r);
                    break;
                }
                if signals::stop_requested() {
                    p.reason = Some(EndReason::Interrupted);
                    break;
                }
                if ack_wait.elapsed() > cfg.stall_timeout {
                    p.reason = Some(EndReason::FswStalled);
                    break;
                }
                // Returns on the first bytes: the wait is as short as the FSW's answer.
                for ev in l.poll_timeout(Duration::from_millis(20)) {
                    apply_event(ev, t, scene, &mut sim, l, &mut offboard);
                    ack_wait = ack_wait.min(Instant::now());
                }
            }
        }
        if cfg.raw_log
            && let Some(l) = link.as_mut()
        {
            p.raw.extend(l.drain_raw_log());
        }
        if let Some(rate) = line.host(t, p.wire.as_mut()) {
            sim.set_shot_rate(rate);
        }
        line.drain_tap(p.wire.as_mut(), &mut p.faults.events);
        if cfg.keep_streams {
            p.poses.push((t, PoseRecord::of(sim.state())));
        }
        if p.collision.is_none()
            && let Some(name) = contact.first_contact(sim.world(), sim.state())
        {
            p.collision = Some((seconds(t), name));
            p.reason.get_or_insert(EndReason::Collision);
        }
        if let Some(f) = fsw.as_mut()
            && let Some(r) = fsw_end(f)
        {
            p.reason.get_or_insert(r);
        }
        if signals::stop_requested() {
            p.reason.get_or_insert(EndReason::Interrupted);
        }
        if t >= end_us {
            p.reason.get_or_insert(EndReason::Duration);
        }
        obs.status(&Status {
            sim_time_s: seconds(t),
            wall_s: started.elapsed().as_secs_f64(),
            device: line.device_stats(),
            line: line.state(),
            mavlink_connected: link
                .as_ref()
                .is_some_and(|l| !l.stats().messages_in.is_empty()),
            offboard: offboard.active(),
        });
        handed.hand(&p, obs);
        if p.reason.is_some() {
            break;
        }

        // Offboard policy for the next step.
        if offboard.expire(t)
            && let Some(l) = link.as_mut()
        {
            tracing::info!(
                t_s = seconds(t),
                "offboard: setpoints lost, back to the mission"
            );
            l.set_mode(FlightMode::Auto);
        }
        match offboard.command(sim.state()) {
            Some(cmd) => {
                p.offboard_ticks += 1;
                sim.autopilot_mut().set_override(cmd);
            }
            None => sim.autopilot_mut().resume(),
        }

        t = (t + cfg.tick_us).min(end_us.max(t + 1));
        let adv = sim.advance_to(t);
        on_advance(adv, &mut p, &mut line, link.as_mut(), &sim);
        if keep_flying && p.reason == Some(EndReason::MissionComplete) {
            p.reason = None;
        }
    }
    let wall_time_s = started.elapsed().as_secs_f64();
    // A run that ended inside the last advance (mission complete) has not sampled the pose
    // of its end time yet; the scorer needs it (the waypoint is reached there).
    if p.poses.last().is_some_and(|(last, _)| *last < t) {
        p.poses.push((t, PoseRecord::of(sim.state())));
    }

    let fsw_status = fsw.as_mut().and_then(|f| f.stop());
    line.drain_tap(p.wire.as_mut(), &mut p.faults.events);
    handed.hand(&p, obs);
    let (device_stats, line_timing) = line.finish(line_settings.baud);
    let sim_time_s = seconds(t);
    let reason = p.reason.unwrap_or(EndReason::Interrupted);
    Ok(RunOutcome {
        scene: scene.name.clone(),
        clock: cfg.clock,
        reason,
        sim_time_s,
        wall_time_s,
        real_time_factor: if wall_time_s > 0.0 {
            sim_time_s / wall_time_s
        } else {
            0.0
        },
        waypoints_reached: p.waypoints,
        collision: p.collision,
        fsw_exit: fsw_status.as_ref().map(describe_exit),
        fsw_command: fsw.as_ref().map(|f| f.argv().to_vec()),
        fsw_output_tail: fsw.as_ref().map(|f| f.tail(20)).unwrap_or_default(),
        link_stats: link.as_ref().map(|l| l.stats().clone()),
        device_stats,
        line_timing,
        offboard_time_s: seconds(p.offboard_ticks * cfg.tick_us),
        poses: p.poses,
        shots: p.shots,
        mavlink_raw: p.raw,
        fsw_output: fsw.as_ref().map(|f| f.output()).unwrap_or_default(),
        rs400_raw: p.wire.unwrap_or_default(),
        active_faults: p.faults.active().to_vec(),
        faults: p.faults.events,
    })
}

/// The FSW's exit as an end reason (exit 0 before the end is "exited early").
fn fsw_end(f: &mut FswProcess) -> Option<EndReason> {
    f.try_exit().map(|s| {
        if s.success() {
            EndReason::FswExitedEarly
        } else {
            EndReason::FswCrashed
        }
    })
}

/// Shots to the line (in sim-time order, before the state of the tick leaves)
/// and autopilot events to the link.
fn on_advance(
    adv: skybench::sim::Advance,
    p: &mut Progress,
    line: &mut Line,
    mut link: Option<&mut VehicleLink>,
    sim: &Simulation,
) {
    for (t_us, state, shot) in &adv.shots {
        // Sensor faults: `None` is a silent sensor (no frame at all).
        if let Some(range_m) =
            p.faults
                .sensor
                .apply(*t_us, shot.reported_range_m, &mut p.faults.events)
        {
            line.shot(*t_us, range_m, p.wire.as_mut(), &mut p.faults);
        }
        if p.keep_streams {
            let index = p.shots.len() as u64;
            p.shots.push(ShotRecord::new(index, *t_us, state, shot));
        }
    }
    for e in adv.events {
        match e {
            AutopilotEvent::WaypointReached { index, .. } => {
                p.waypoints.push(index);
                if let Some(l) = link.as_deref_mut() {
                    l.mission_item_reached(u16::try_from(index).unwrap_or(u16::MAX));
                    if let Some(c) = sim.autopilot().current_waypoint() {
                        l.set_mission_current(u16::try_from(c).unwrap_or(u16::MAX));
                    }
                }
            }
            AutopilotEvent::MissionComplete { .. } => {
                p.reason.get_or_insert(EndReason::MissionComplete);
            }
        }
    }
}

fn apply_event(
    ev: LinkEvent,
    t_us: SimTimeUs,
    scene: &Scene,
    sim: &mut Simulation,
    link: &mut VehicleLink,
    offboard: &mut Offboard,
) {
    match ev {
        LinkEvent::Setpoint(sp) => {
            offboard.on_setpoint(t_us, sp, sim.state());
            link.set_mode(FlightMode::Offboard);
        }
        LinkEvent::Command(c) => apply_command(c, t_us, scene, sim, link, offboard),
    }
}

fn apply_command(
    c: Command,
    t_us: SimTimeUs,
    scene: &Scene,
    sim: &mut Simulation,
    link: &mut VehicleLink,
    offboard: &mut Offboard,
) {
    tracing::debug!(?c, t_s = seconds(t_us), "vehicle link command");
    match c {
        Command::ChangeSpeed { speed_mps, .. } => offboard.on_change_speed(speed_mps),
        Command::Reposition {
            lat_deg,
            lon_deg,
            alt_msl_m,
            ..
        } => {
            let ned = geodetic_to_ned(
                &scene.origin,
                &Geodetic {
                    lat_rad: lat_deg.to_radians(),
                    lon_rad: lon_deg.to_radians(),
                    alt_m: alt_msl_m,
                },
            );
            offboard.on_reposition(Vec3::new(ned.x, ned.y, ned.z));
            link.set_mode(FlightMode::Offboard);
        }
        Command::SetMode(FlightMode::Auto) => {
            offboard.to_mission();
            link.set_mode(FlightMode::Auto);
        }
        // Offboard without setpoints would fly nothing: the mode follows the setpoints.
        Command::SetMode(FlightMode::Offboard) => {
            if !offboard.active() {
                link.set_mode(FlightMode::Auto);
            }
        }
        Command::MissionSetCurrent { seq } => {
            if sim.autopilot_mut().set_current(usize::from(seq)).is_ok() {
                link.set_mission_current(seq);
            }
        }
        Command::MissionStart { first_seq } => {
            offboard.to_mission();
            if sim
                .autopilot_mut()
                .set_current(usize::from(first_seq))
                .is_ok()
            {
                link.set_mission_current(first_seq);
            }
        }
        Command::MissionUploaded(items) => {
            let mission = mission_from_items(&scene.origin, &items);
            *sim.autopilot_mut() = Autopilot::new(&mission, None, &scene.vehicle);
            link.set_mission(items);
        }
    }
}

/// The directory of the running executable (where a bundled `saa` would be).
pub fn exe_dir() -> Option<PathBuf> {
    std::env::current_exe()
        .ok()
        .and_then(|p| p.parent().map(Path::to_path_buf))
}
