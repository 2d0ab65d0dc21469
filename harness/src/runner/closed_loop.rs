//! The loop of a closed-loop run. The vehicle side is the bench's
//! [`skybench::rig::Rig`]; this loop adds the flight software, the clock, the
//! end conditions and the recording. Each tick at sim time `t`:
//!
//! 1. paced: wait until the paced clock reaches `t`, applying what the FSW sends;
//! 2. the state of `t` leaves, after the RS400 frames measured up to `t` are
//!    readable by the FSW ([`Rig::publish_state`]);
//! 3. lockstep: wait for the FSW's acknowledgment of that state (a watchdog
//!    names a stall); paced: take what has arrived; `auto`, at the first state:
//!    decide which of the two the run is (`clock.rs`);
//! 4. RS400 host commands ([`Rig::service_line`]);
//! 5. record the tick, check the end conditions, tell the observer;
//! 6. advance to the next tick ([`Rig::step`]): the offboard policy, the
//!    simulation, its shots onto the line.

use std::path::{Path, PathBuf};
use std::time::{Duration, Instant};

use skybench::faults::FaultEvent;
use skybench::link::RawRecord;
use skybench::rig::{Drained, Rig, RigConfig, RigReport};
use skybench::rs400::LinkState;
use skybench::scene::Scene;
use skybench::sim::{PoseRecord, ShotRecord};
use skybench::time::{SimTimeUs, US_PER_S, seconds};
use skybench::wire::WireChunk;

use super::clock::{Keepalive, Probe, await_ack, decided_up_front, fsw_end, probe, wait_for_clock};
use super::config::{ClockMode, RunConfig};
use super::fsw::{FswProcess, Placeholders, describe_exit, expand_command};
use super::outcome::{
    ClockDecision, EndReason, LineTiming, Observer, Ready, Recorded, RunError, RunOutcome, Status,
};
use crate::signals;
use skybench::world::query::ContactTest;

/// How often the loop looks for the flight software's exit, in wall time.
const EXIT_LOOK_EVERY: Duration = Duration::from_millis(1);

/// Runs `scene` with `cfg` to its end.
pub fn run(scene: &Scene, cfg: &RunConfig) -> Result<RunOutcome, RunError> {
    struct NoObserver;
    impl Observer for NoObserver {}
    run_observed(scene, cfg, &mut NoObserver)
}

/// Runs `scene` with `cfg`, reporting to `obs`.
pub fn run_observed(
    scene: &Scene,
    cfg: &RunConfig,
    obs: &mut dyn Observer,
) -> Result<RunOutcome, RunError> {
    let end_us = end_of_run(scene, cfg)?;
    let mut rig = Rig::new(scene, &rig_config(cfg))?;
    let mut fsw = start_fsw(cfg, &rig)?;
    if let Some(f) = &fsw {
        // Its sockets (and its children's) may become the link's peer again if it
        // reopens them; nobody else's.
        rig.set_fsw_pid(f.pid().unsigned_abs());
    }
    obs.ready(&Ready {
        rs400_path: rig.rs400_path().to_path_buf(),
        baud: rig.baud(),
        mavlink_peer: rig.mavlink_peer(),
        fsw_argv: fsw.as_ref().map(|f| f.argv().to_vec()),
    });
    let mut p = Progress::new(cfg);
    let active_faults = rig.active_faults().to_vec();
    if let Some(f) = fsw.as_mut()
        && rig.mavlink_peer().is_some()
    {
        p.reason = connect(&mut rig, f, cfg, &mut p, obs);
    }
    let started = Instant::now();
    if p.reason.is_none() {
        rig = rig.start()?;
    }
    let mut clock = decided_up_front(cfg);
    if let Some(d) = &clock {
        announce(d, obs);
    }
    let mut paced = rig.paced_clock();
    let mut keep = Keepalive::new();
    let contact = ContactTest::new(&scene.vehicle.hull);
    let mut t: SimTimeUs = 0;
    let mut exit_looked = Instant::now();
    while p.reason.is_none() {
        if let Some(c) = &paced {
            wait_for_clock(&mut rig, c, t, &mut keep);
        }
        let awaited = rig.publish_state();
        match (clock.as_ref().map(|d| d.used), awaited) {
            (None, Some(ms)) => match probe(&mut rig, ms, t, &mut fsw, cfg, &mut keep) {
                Probe::Provisional => {}
                Probe::Lockstep(d) => clock = Some(announce(&d, obs)),
                Probe::Paced(d) => {
                    rig = rig.go_paced()?;
                    paced = rig.paced_clock();
                    clock = Some(announce(&d, obs));
                }
                Probe::End(r) => p.reason = Some(r),
            },
            (Some(ClockMode::Lockstep), Some(ms)) => {
                p.reason = await_ack(&mut rig, ms, &mut fsw, cfg, &mut keep);
            }
            _ => {
                rig.poll_link(Duration::ZERO);
            }
        }
        rig.service_line();
        p.absorb(rig.drain());
        if cfg.keep_streams {
            p.poses.push((t, PoseRecord::of(rig.state())));
        }
        if p.collision.is_none()
            && let Some(name) = contact.first_contact(rig.sim().world(), rig.state())
        {
            p.collision = Some((seconds(t), name));
            p.reason.get_or_insert(EndReason::Collision);
        }
        // Looking for the FSW's exit is a syscall: once a millisecond of wall time is
        // enough (the lockstep wait looks too whenever an answer is slow).
        if exit_looked.elapsed() >= EXIT_LOOK_EVERY {
            exit_looked = Instant::now();
            if let Some(r) = fsw.as_mut().and_then(fsw_end) {
                p.reason.get_or_insert(r);
            }
        }
        if signals::stop_requested() {
            p.reason.get_or_insert(EndReason::Interrupted);
        }
        if t >= end_us {
            p.reason.get_or_insert(EndReason::Duration);
        }
        obs.status(&status(&rig, t, started));
        p.hand(obs);
        if p.reason.is_some() {
            break;
        }
        t = (t + cfg.tick_us).min(end_us.max(t + 1));
        rig.step(t);
        p.absorb(rig.drain());
        if !cfg.stop_on_mission_complete && p.reason == Some(EndReason::MissionComplete) {
            p.reason = None;
        }
    }
    let wall_time_s = started.elapsed().as_secs_f64();
    // A run that ended inside the last advance (mission complete) has not sampled the pose
    // of its end time yet; the scorer needs it (the waypoint is reached there).
    if p.poses.last().is_some_and(|(last, _)| *last < t) {
        p.poses.push((t, PoseRecord::of(rig.state())));
    }
    let fsw_status = fsw.as_mut().and_then(FswProcess::stop);
    let baud = rig.baud();
    let (report, last) = rig.finish();
    let line_timing = line_timing(&report, baud);
    p.absorb(last);
    p.hand(obs);
    let sim_time_s = seconds(t);
    Ok(RunOutcome {
        scene: scene.name.clone(),
        clock: clock
            .as_ref()
            .map_or(skybench::rig::initial_mode(cfg.clock), |d| d.used),
        clock_requested: cfg.clock,
        clock_decision: clock,
        reason: p.reason.unwrap_or(EndReason::Interrupted),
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
        link_peer: report.link.as_ref().map(|l| l.peer.clone()),
        fsw_leftovers: fsw
            .as_ref()
            .map(|f| f.leftovers().to_vec())
            .unwrap_or_default(),
        link_stats: report.link,
        line_timing,
        device_stats: report.device,
        offboard_time_s: seconds(report.offboard_us),
        poses: p.poses,
        shots: p.shots,
        mavlink_raw: p.raw,
        fsw_output: fsw.as_ref().map(|f| f.output()).unwrap_or_default(),
        rs400_raw: p.wire.unwrap_or_default(),
        active_faults,
        faults: p.faults,
    })
}

/// The run's end in sim time, after checking the options that bound it.
fn end_of_run(scene: &Scene, cfg: &RunConfig) -> Result<SimTimeUs, RunError> {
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
    Ok((duration_s * US_PER_S as f64)
        .min(u64::MAX as f64 / 2.0)
        .round() as SimTimeUs)
}

/// The rig's part of the run's configuration.
fn rig_config(cfg: &RunConfig) -> RigConfig {
    RigConfig {
        clock: skybench::rig::initial_mode(cfg.clock),
        rs400: cfg.rs400.clone(),
        baud: cfg.baud,
        mavlink: cfg.mavlink.clone(),
        record: cfg.raw_log,
        offboard_timeout_s: cfg.offboard_timeout_s,
        speed: cfg.speed,
        timesync_each_state: cfg.timesync,
        autopilot: cfg.autopilot,
        signing_key: cfg.signing_key.clone(),
    }
}

/// Starts the flight software, if the run has one, pointed at the rig's ports.
fn start_fsw(cfg: &RunConfig, rig: &Rig) -> Result<Option<FswProcess>, RunError> {
    let Some(spec) = &cfg.fsw else {
        return Ok(None);
    };
    let argv = expand_command(
        &spec.command,
        &Placeholders {
            rs400: rig.rs400_path().display().to_string(),
            baud: rig.baud().to_string(),
            mavlink: rig.mavlink_peer().unwrap_or_default(),
            scene: cfg
                .scene_path
                .as_deref()
                .map(|p| p.display().to_string())
                .unwrap_or_default(),
        },
    )?;
    Ok(Some(FswProcess::spawn(&argv, spec.log.as_deref())?))
}

/// Waits for the FSW's first MAVLink message and for it to open the range finder's line
/// before sim time starts (both clocks: a realtime run must not fly half its mission
/// while the FSW boots; a sense-and-avoid FSW that never reads its sensor is named as
/// such instead of flying blind into the first obstacle). `None` when both happened.
fn connect(
    rig: &mut Rig,
    fsw: &mut FswProcess,
    cfg: &RunConfig,
    p: &mut Progress,
    obs: &mut dyn Observer,
) -> Option<EndReason> {
    let t0 = Instant::now();
    // HEARTBEAT from the start: a client that only listens (`udpout:` to a MAVSDK app
    // on 14540) finds the vehicle, as it finds a booting PX4.
    rig.keepalive();
    let mut keep = Keepalive::new();
    while !rig.mavlink_connected() || rig.line_state() != LinkState::Connected {
        rig.connect_poll(Duration::from_millis(10));
        // The connect phase's traffic (a flood, capped in the link) reaches the evidence.
        p.absorb(rig.drain());
        p.hand(obs);
        keep.tick(rig);
        if let Some(r) = fsw_end(fsw) {
            return Some(r);
        }
        if signals::stop_requested() {
            return Some(EndReason::Interrupted);
        }
        if t0.elapsed() > cfg.connect_timeout {
            return Some(if rig.mavlink_connected() {
                EndReason::FswNeverOpenedLine
            } else {
                EndReason::FswNeverConnected
            });
        }
    }
    None
}

/// States the clock on the console and tells the observer (the evidence records it).
fn announce(d: &ClockDecision, obs: &mut dyn Observer) -> ClockDecision {
    tracing::info!("clock: {}", d.describe());
    obs.clock(d);
    d.clone()
}

/// The observer's snapshot of the tick at `t_us`.
fn status(rig: &Rig, t_us: SimTimeUs, started: Instant) -> Status {
    Status {
        sim_time_s: seconds(t_us),
        wall_s: started.elapsed().as_secs_f64(),
        device: rig.device_stats(),
        line: rig.line_state(),
        mavlink_connected: rig.mavlink_connected(),
        offboard: rig.offboard_active(),
    }
}

/// The realtime line thread's timing, in the outcome's terms.
fn line_timing(report: &RigReport, baud: u32) -> Option<LineTiming> {
    let s = report.line_thread.as_ref()?;
    let p = &s.pacer;
    Some(LineTiming {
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
    })
}

/// What the run has gathered so far, and how much of it the observer has been handed.
struct Progress {
    reason: Option<EndReason>,
    waypoints: Vec<usize>,
    collision: Option<(f64, String)>,
    poses: Vec<(SimTimeUs, PoseRecord)>,
    shots: Vec<ShotRecord>,
    keep_streams: bool,
    raw: Vec<RawRecord>,
    /// RS400 line bytes, when recording (`RunConfig::raw_log`).
    wire: Option<Vec<WireChunk>>,
    faults: Vec<FaultEvent>,
    handed: Handed,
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

impl Progress {
    fn new(cfg: &RunConfig) -> Self {
        Self {
            reason: None,
            waypoints: Vec::new(),
            collision: None,
            poses: Vec::new(),
            shots: Vec::new(),
            keep_streams: cfg.keep_streams,
            raw: Vec::new(),
            wire: cfg.raw_log.then(Vec::new),
            faults: Vec::new(),
            handed: Handed::default(),
        }
    }

    /// Takes what the rig did since the last look.
    fn absorb(&mut self, d: Drained) {
        if self.keep_streams {
            self.shots.extend(d.shots);
        }
        if let Some(w) = self.wire.as_mut() {
            w.extend(d.wire);
        }
        self.raw.extend(d.mavlink);
        self.faults.extend(d.faults);
        self.waypoints.extend(d.waypoints);
        if d.mission_complete {
            self.reason.get_or_insert(EndReason::MissionComplete);
        }
    }

    /// Hands `obs` the entries added since the last call.
    fn hand(&mut self, obs: &mut dyn Observer) {
        let h = &self.handed;
        let wire = self.wire.as_deref().unwrap_or(&[]);
        obs.record(&Recorded {
            poses: self.poses.get(h.poses..).unwrap_or(&[]),
            shots: self.shots.get(h.shots..).unwrap_or(&[]),
            wire: wire.get(h.wire..).unwrap_or(&[]),
            mavlink: self.raw.get(h.mavlink..).unwrap_or(&[]),
            faults: self.faults.get(h.faults..).unwrap_or(&[]),
        });
        self.handed = Handed {
            poses: self.poses.len(),
            shots: self.shots.len(),
            wire: wire.len(),
            mavlink: self.raw.len(),
            faults: self.faults.len(),
        };
    }
}

/// The directory of the running executable (where a bundled `saa` would be).
pub fn exe_dir() -> Option<PathBuf> {
    std::env::current_exe()
        .ok()
        .and_then(|p| p.parent().map(Path::to_path_buf))
}
