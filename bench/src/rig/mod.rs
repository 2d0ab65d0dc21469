//! The rig: the vehicle side of the closed loop, as one object a loop drives.
//!
//! A [`Rig`] owns the simulation, the RS400 line (device → line faults → port,
//! through one sans-io [`pump`] that the lockstep loop and the realtime
//! [`realtime`] thread drive alike), the MAVLink vehicle link, the offboard
//! policy and the fault models. Its verbs are the steps of a tick:
//!
//! 1. [`Rig::publish_state`] — the frames measured up to now are readable at the
//!    pty slave, then the vehicle state (GNSS and MAVLink faults applied) leaves
//!    in one datagram;
//! 2. [`Rig::poll_link`] — the flight software's setpoints and commands are
//!    applied as they arrive (the caller decides how long to wait: that is the clock);
//! 3. [`Rig::service_line`] — host commands on the RS400 line (rate changes);
//! 4. [`Rig::step`] — the offboard policy chooses the command, the simulation
//!    advances, its shots go to the line and autopilot events to the link.
//!
//! What happened since the last look — shots with their truth, line and MAVLink
//! traffic, injected faults, waypoints — is handed out by [`Rig::drain`]. Who
//! runs the flight software, how long to wait for it, when to stop and what to
//! record is the caller's (`skybench-harness`'s runner).

mod clock;
mod commands;
mod line;
mod offboard;
mod params;
mod pump;
mod realtime;
mod vehicle;

use std::path::{Path, PathBuf};
use std::time::Duration;

use crate::airframe::{AirframeState, AutopilotEvent};
use crate::faults::{FaultEvent, FaultSet, LineFaultModel};
use crate::link::{
    Autopilot, LinkConfig, LinkError, LinkStats, RawRecord, UntrustedAck, VehicleLink,
};
use crate::rs400::{DeviceError, DeviceStats, Rs400Device, check_line_capacity, max_frame_len};
use crate::rs400::{LinkState, Transport, TransportError};
use crate::scene::{GeoOrigin, Scene};
use crate::sim::{Advance, ShotRecord, SimError, SimOptions, Simulation};
use crate::time::{SimTimeUs, seconds};
use crate::wire::WireChunk;

pub use clock::{ClockChoice, ClockMode, PacedClock, SPEED_RANGE, check_speed, initial_mode};
use line::Rs400Line;
pub use line::SETTLE_TIMEOUT;
pub use offboard::{Offboard, command_of};
pub use params::{climb_angle_limits_rad, gnss_accuracy, turn_rate_limit_rps, vehicle_params};
pub use pump::{Rs400Pump, write_to_port};
pub use realtime::{LineRunner, MeasurementSource, RunnerStats};
pub use vehicle::{mission_from_items, mission_items, telemetry};

/// Default bench address: UDP on loopback, an ephemeral port per run (parallel runs never collide).
pub const DEFAULT_MAVLINK: &str = "udpin:127.0.0.1:0";

/// Consecutive delivery waits that time out before the rig stops waiting.
const SETTLE_MISSES_BEFORE_GIVING_UP: u32 = 3;

/// Where the RS400 line goes.
#[derive(Debug, Clone, PartialEq, Eq)]
#[non_exhaustive]
pub enum Rs400Port {
    /// A new pseudo-terminal, optionally with a stable symlink to its slave.
    Pty {
        /// Symlink path (`--link`).
        link: Option<PathBuf>,
    },
    /// A real serial device.
    Serial(PathBuf),
}

/// How to build a rig besides the scene.
#[derive(Debug, Clone)]
pub struct RigConfig {
    /// Lockstep (the loop writes the line) or realtime (a paced thread does).
    pub clock: ClockMode,
    /// The RS400 line.
    pub rs400: Rs400Port,
    /// Baud override (default: the scene's line).
    pub baud: Option<u32>,
    /// MAVLink address the vehicle link opens; `None` = no link (mission on the autopilot).
    pub mavlink: Option<String>,
    /// Keep the traffic of both links for [`Rig::drain`] (evidence).
    pub record: bool,
    /// Sim time without setpoints before the autopilot returns to the mission, seconds.
    pub offboard_timeout_s: f64,
    /// Paced runs: sim seconds per wall second (1 = real time; a real serial line only
    /// runs at 1). See [`SPEED_RANGE`].
    pub speed: f64,
    /// Send a TIMESYNC request with every state and count the replies as
    /// acknowledgements (for a flight software whose library answers TIMESYNC).
    pub timesync_each_state: bool,
    /// The autopilot the vehicle link poses as (modes, mission numbering, defaults).
    pub autopilot: Autopilot,
    /// MAVLink 2 signing key of the vehicle link (`LinkConfig::signing_key`).
    pub signing_key: Option<crate::link::SigningKey>,
}

impl Default for RigConfig {
    fn default() -> Self {
        Self {
            clock: ClockMode::Lockstep,
            rs400: Rs400Port::Pty { link: None },
            baud: None,
            mavlink: Some(DEFAULT_MAVLINK.to_string()),
            record: false,
            offboard_timeout_s: 1.0,
            speed: 1.0,
            timesync_each_state: false,
            autopilot: Autopilot::default(),
            signing_key: None,
        }
    }
}

/// Errors building a rig.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum RigError {
    /// The simulation could not be built.
    #[error(transparent)]
    Sim(#[from] SimError),
    /// The device refuses the scene's rate (range or line capacity).
    #[error(transparent)]
    Device(#[from] DeviceError),
    /// The RS400 transport.
    #[error(transparent)]
    Transport(#[from] TransportError),
    /// The vehicle link.
    #[error(transparent)]
    Link(#[from] LinkError),
    /// A setting the rig cannot honour (a speed, a speed on a real serial line).
    #[error("rig: {what}: {why}")]
    Setting {
        /// The setting.
        what: &'static str,
        /// Why not.
        why: String,
    },
}

impl RigError {
    /// The scene itself cannot be flown (its meshes, vehicle or sensor rate): bad input rather than a failure of the bench's ports.
    pub fn is_bad_scene(&self) -> bool {
        matches!(
            self,
            RigError::Sim(_) | RigError::Device(_) | RigError::Setting { .. }
        )
    }
}

/// What the rig did since the last [`Rig::drain`].
#[derive(Debug, Default)]
pub struct Drained {
    /// Shots with their truth, in time order.
    pub shots: Vec<ShotRecord>,
    /// RS400 line bytes both ways (when recording).
    pub wire: Vec<WireChunk>,
    /// MAVLink traffic both ways (when recording).
    pub mavlink: Vec<RawRecord>,
    /// Faults injected, in the order they were.
    pub faults: Vec<FaultEvent>,
    /// Waypoints reached, in order.
    pub waypoints: Vec<usize>,
    /// The last waypoint was reached.
    pub mission_complete: bool,
}

/// The rig's final counters.
#[derive(Debug, Clone)]
pub struct RigReport {
    /// RS400 device and line counters.
    pub device: DeviceStats,
    /// The realtime line thread's counters and timing (realtime only).
    pub line_thread: Option<RunnerStats>,
    /// Vehicle-link counters.
    pub link: Option<LinkStats>,
    /// Sim time spent following setpoints, µs.
    pub offboard_us: SimTimeUs,
}

/// The vehicle side of a closed loop (see the module docs for a tick's steps).
pub struct Rig {
    sim: Simulation,
    line: Rs400Line,
    link: Option<VehicleLink>,
    offboard: Offboard,
    /// Home, loiter radius and return altitude (`commands`).
    nav: commands::NavSettings,
    faults: FaultSet,
    origin: GeoOrigin,
    rs400_path: PathBuf,
    baud: u32,
    record: bool,
    /// Pacing factor when the line is (or becomes) paced.
    speed: f64,
    timesync_each_state: bool,
    now_us: SimTimeUs,
    offboard_us: SimTimeUs,
    shot_index: u64,
    /// Still waiting for each tick's frames to be readable (see [`Rig::publish_state`]).
    settling: bool,
    settle_misses: u32,
    out: Drained,
}

impl std::fmt::Debug for Rig {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Rig")
            .field("now_us", &self.now_us)
            .field("rs400_path", &self.rs400_path)
            .field("line", &self.line)
            .finish_non_exhaustive()
    }
}

impl Rig {
    /// Builds the rig of `scene`: the simulation at t = 0, the RS400 device on its
    /// port (opened now, so the flight software can be pointed at it) and the
    /// vehicle link serving the scene's mission.
    pub fn new(scene: &Scene, cfg: &RigConfig) -> Result<Rig, RigError> {
        // The line: the scene's profile (already merged with its serial settings), the
        // baud override last.
        let mut line_settings = scene.sensor.line.clone();
        if let Some(b) = cfg.baud {
            line_settings.baud = b;
        }
        let profile = scene.sensor.protocol.clone().with_line(&line_settings);
        check_line_capacity(
            scene.sensor.rate_hz,
            max_frame_len(&profile),
            &line_settings,
        )
        .map_err(DeviceError::from)?;
        let device = Rs400Device::new(&profile, scene.sensor.rate_hz)?;
        let speed =
            check_speed(cfg.speed).map_err(|why| RigError::Setting { what: "speed", why })?;
        if speed != 1.0 && matches!(cfg.rs400, Rs400Port::Serial(_)) {
            return Err(RigError::Setting {
                what: "speed",
                why: format!(
                    "{speed}× on a real serial line: a flight computer's port runs at 1× the \
                     wall clock (use a pty)"
                ),
            });
        }
        let sim = Simulation::new(scene, &SimOptions::default())?;
        let port = match &cfg.rs400 {
            Rs400Port::Pty { link } => Transport::pty(link.as_deref())?,
            Rs400Port::Serial(path) => Transport::serial(path, &line_settings)?,
        };
        let rs400_path = port.device_path().to_path_buf();
        let mut faults = FaultSet::new(scene);
        // The line's fault model lives in the pump from here on.
        let line_faults = std::mem::replace(&mut faults.line, LineFaultModel::disabled());
        let pump = Rs400Pump::new(device, line_faults, cfg.record);
        let line = match cfg.clock {
            ClockMode::Lockstep => Rs400Line::Lockstep { port, pump },
            ClockMode::Realtime => Rs400Line::Pending { port, pump },
        };
        // Home: the t = 0 position at the origin's altitude (relative altitude 0).
        let start = sim.state().position;
        let home = crate::scene::Vec3::new(start.x, start.y, 0.0);
        let link = match &cfg.mavlink {
            Some(address) => {
                let mut l = VehicleLink::open(LinkConfig {
                    address: address.clone(),
                    raw_log: cfg.record,
                    autopilot: cfg.autopilot,
                    params: vehicle_params(scene, cfg.offboard_timeout_s, cfg.autopilot),
                    signing_key: cfg.signing_key.clone(),
                    ..LinkConfig::default()
                })?;
                l.set_gnss_accuracy(gnss_accuracy(scene));
                l.set_mission(mission_items(&scene.origin, &scene.mission));
                let g = crate::frames::ned_to_geodetic(&scene.origin, &home);
                l.set_mission_home(g.lat_rad.to_degrees(), g.lon_rad.to_degrees(), g.alt_m);
                l.set_offboard_timeout_ms((cfg.offboard_timeout_s * 1e3).clamp(0.0, 1e9) as u32);
                Some(l)
            }
            None => None,
        };
        let mut offboard = Offboard::new(cfg.offboard_timeout_s);
        let (gmin, gmax) = scene.vehicle.climb_angle_limits_rad;
        offboard.set_climb_limits(gmin, gmax);
        let mut rig = Rig {
            sim,
            line,
            link,
            offboard,
            nav: commands::NavSettings::new(cfg.autopilot, home),
            faults,
            origin: scene.origin,
            rs400_path,
            baud: line_settings.baud,
            record: cfg.record,
            speed,
            timesync_each_state: cfg.timesync_each_state,
            now_us: 0,
            offboard_us: 0,
            shot_index: 0,
            settling: true,
            settle_misses: 0,
            out: Drained::default(),
        };
        // The hold/RTL circle flies what the parameters say (NAV_LOITER_RAD, RTL_RETURN_ALT…).
        if let Some(p) = rig.vehicle_params().copied() {
            rig.set_loiter_radius_m(p.loiter_radius_m);
            rig.set_rtl_altitude_m(p.rtl_altitude_m);
        }
        Ok(rig)
    }

    /// The RS400 device path the flight software opens (pty slave, its link, or the port).
    pub fn rs400_path(&self) -> &Path {
        &self.rs400_path
    }

    /// The RS400 line's baud.
    pub fn baud(&self) -> u32 {
        self.baud
    }

    /// The MAVLink address the flight software should open, if there is a link.
    pub fn mavlink_peer(&self) -> Option<String> {
        self.link.as_ref().map(VehicleLink::peer_address)
    }

    /// The active fault families of the scene ("preset default-mix", "sensor", …).
    pub fn active_faults(&self) -> &[String] {
        self.faults.active()
    }

    /// Sim time now, µs.
    pub fn now_us(&self) -> SimTimeUs {
        self.now_us
    }

    /// The vehicle's true state now.
    pub fn state(&self) -> &AirframeState {
        self.sim.state()
    }

    /// The simulation (world, autopilot).
    pub fn sim(&self) -> &Simulation {
        &self.sim
    }

    /// The flight software has sent its first MAVLink message.
    pub fn mavlink_connected(&self) -> bool {
        self.link
            .as_ref()
            .is_some_and(|l| !l.stats().messages_in.is_empty())
    }

    /// Whether someone has the RS400 line open.
    pub fn line_state(&self) -> LinkState {
        self.line.state()
    }

    /// The RS400 device's counters now.
    pub fn device_stats(&self) -> DeviceStats {
        self.line.device_stats()
    }

    /// Following setpoints rather than the autopilot's own navigation (mission, Hold, Return, reposition).
    pub fn offboard_active(&self) -> bool {
        self.offboard.active()
    }

    /// Whether the flight software has answered the state stamped `time_boot_ms`.
    pub fn acknowledged(&self, time_boot_ms: u32) -> bool {
        self.link
            .as_ref()
            .is_none_or(|l| l.fsw_acknowledged(time_boot_ms))
    }

    /// Acknowledgements the link did not trust (stamps ahead of sim time or from another
    /// clock), and the first of them.
    pub fn untrusted_acks(&self) -> (u64, Option<&UntrustedAck>) {
        self.link.as_ref().map_or((0, None), |l| {
            let s = l.stats();
            (s.acks_untrusted, s.first_untrusted_ack.as_ref())
        })
    }

    /// HEARTBEATs the link has sent so far (streamed and keepalive).
    pub fn heartbeats_sent(&self) -> u64 {
        self.link.as_ref().map_or(0, |l| {
            l.stats()
                .messages_out
                .get("HEARTBEAT")
                .copied()
                .unwrap_or(0)
        })
    }

    /// Valid MAVLink messages received so far.
    pub fn messages_received(&self) -> u64 {
        self.link
            .as_ref()
            .map_or(0, |l| l.stats().messages_in.values().sum())
    }

    /// Sends a HEARTBEAT now, outside the sim-time streams: while the loop waits (the
    /// connect phase, a lockstep wait) a client's heartbeat watchdog must not fire, and a
    /// client that only listens (`udpout:`) must find the vehicle.
    pub fn keepalive(&mut self) {
        if let Some(l) = self.link.as_mut() {
            l.send_heartbeat_now();
        }
    }

    /// Hands the RS400 line to a paced thread at the current sim time (a run that started
    /// loop-driven and was decided paced, see [`ClockChoice::Auto`]). From here on the
    /// caller paces the ticks against [`Rig::paced_clock`].
    pub fn go_paced(mut self) -> Result<Rig, RigError> {
        let clock = PacedClock::starting_at(Duration::from_micros(self.now_us), self.speed);
        self.line = self.line.into_paced(self.record, clock)?;
        Ok(self)
    }

    /// The clock a paced run's ticks follow (the line thread's own); `None` while the loop
    /// drives the line.
    pub fn paced_clock(&self) -> Option<PacedClock> {
        self.line.clock()
    }

    /// Before sim time starts: looks at the RS400 line and takes the flight
    /// software's messages for up to `timeout`. Setpoints before t = 0 are not
    /// applied; commands (mission uploads) are.
    pub fn connect_poll(&mut self, timeout: Duration) {
        self.line.refresh();
        let Some(l) = self.link.as_mut() else {
            std::thread::sleep(timeout);
            return;
        };
        let events = l.poll_timeout(timeout);
        // What arrives before sim time starts is evidence too (a flood of it is capped
        // in the link's raw log): handed out now, not held until the first tick.
        if self.record {
            self.out.mavlink.extend(l.drain_raw_log());
        }
        for ev in events {
            match ev {
                crate::link::LinkEvent::Command(c) => self.apply_command(c),
                crate::link::LinkEvent::ParamChanged(c) => self.apply_param(c),
                _ => {}
            }
        }
    }

    /// The flight software's process id: a socket of it (or of a descendant) may become
    /// the link's peer again when the flight software reopens its socket; without it the
    /// first peer is kept (see `docs/vehicle-link.md`, "Who may talk to the link").
    pub fn set_fsw_pid(&mut self, pid: u32) {
        if let Some(l) = self.link.as_mut() {
            l.set_peer_owner(pid);
        }
    }

    /// Starts sim time: the realtime line thread starts its clock now, and the
    /// shots of t = 0 are measured (the FSW may have opened the line just now, so it
    /// is looked at first).
    pub fn start(mut self) -> Result<Rig, RigError> {
        let clock = PacedClock::starting_at(Duration::ZERO, self.speed);
        self.line = self.line.start(self.record, clock)?;
        self.line.refresh();
        let adv = self.sim.advance_to(0);
        self.on_advance(adv);
        Ok(self)
    }

    /// Step 1 of a tick: the state of now leaves, after the line frames measured up to
    /// now (and line bytes held back by latency that are due) are readable by the FSW.
    /// Returns the `time_boot_ms` stamp to await, or `None` when no state left (no
    /// link, or a MAVLink fault lost it).
    pub fn publish_state(&mut self) -> Option<u32> {
        let t = self.now_us;
        self.line.refresh();
        self.line.release(t);
        self.line.drain_faults(&mut self.out.faults);
        self.settle_line();
        let link = self.link.as_mut()?;
        let mut tel = telemetry(&self.origin, t, self.sim.state());
        let ev = &mut self.out.faults;
        self.faults.gnss.apply(t, &mut tel, &self.origin, ev);
        // MAVLink faults act on the state stream: a lost state is never sent (and never
        // awaited), a delayed or reordered one leaves at a later tick.
        let sent = if self.faults.mavlink.enabled() {
            self.faults.mavlink.offer(t, tel, ev);
            self.faults.mavlink.due(t)
        } else {
            vec![tel]
        };
        for s in &sent {
            link.tick(s);
        }
        if self.timesync_each_state && !sent.is_empty() {
            link.send_timesync_request();
        }
        sent.last().map(|s| s.time_boot_ms)
    }

    /// Step 2: takes what the flight software sent, waiting at most `timeout` for the
    /// first bytes (zero: only what is there), and applies it at the current sim time.
    /// Returns how many setpoints and commands were applied.
    pub fn poll_link(&mut self, timeout: Duration) -> usize {
        let Some(l) = self.link.as_mut() else {
            if !timeout.is_zero() {
                std::thread::sleep(timeout);
            }
            return 0;
        };
        let events = if timeout.is_zero() {
            l.poll()
        } else {
            l.poll_timeout(timeout)
        };
        let n = events.len();
        for ev in events {
            self.apply_event(ev);
        }
        n
    }

    /// Step 3: host commands on the RS400 line (a rate change reschedules the shots),
    /// and the traffic of both links into the outbox.
    pub fn service_line(&mut self) {
        if let Some(rate) = self.line.host(self.now_us) {
            self.sim.set_shot_rate(rate);
        }
        if self.record
            && let Some(l) = self.link.as_mut()
        {
            self.out.mavlink.extend(l.drain_raw_log());
        }
        self.line.drain(&mut self.out.wire, &mut self.out.faults);
    }

    /// Step 4: the offboard policy picks what to fly, and the simulation advances to
    /// `t_us`; its shots go to the line, autopilot events to the link.
    pub fn step(&mut self, t_us: SimTimeUs) {
        if self.offboard.expire(self.now_us) {
            tracing::info!(
                t_s = seconds(self.now_us),
                "offboard: setpoints lost, the autopilot takes over"
            );
            self.on_setpoints_lost();
        }
        let from = self.now_us;
        match self.offboard.command(self.sim.state()) {
            Some(cmd) => {
                self.offboard_us += t_us.saturating_sub(from);
                self.sim.autopilot_mut().set_override(cmd);
            }
            None => self.sim.autopilot_mut().resume(),
        }
        let adv = self.sim.advance_to(t_us);
        self.now_us = t_us;
        self.on_advance(adv);
    }

    /// What happened since the last call.
    pub fn drain(&mut self) -> Drained {
        std::mem::take(&mut self.out)
    }

    /// Stops the line (and its thread) and returns the final counters; the outbox's
    /// last contents are in `drained`.
    pub fn finish(mut self) -> (RigReport, Drained) {
        self.line.drain(&mut self.out.wire, &mut self.out.faults);
        if self.record
            && let Some(l) = self.link.as_mut()
        {
            self.out.mavlink.extend(l.drain_raw_log());
        }
        let drained = std::mem::take(&mut self.out);
        let (device, line_thread) = self.line.finish();
        let report = RigReport {
            device,
            line_thread,
            link: self.link.as_ref().map(|l| l.stats().clone()),
            offboard_us: self.offboard_us,
        };
        (report, drained)
    }

    /// Lockstep: waits until the tick's frames are readable at the slave. An FSW that
    /// reads its port as bytes arrive (a reader thread) keeps the slave's queue below
    /// what was written, so every wait would time out: stop waiting after a few misses
    /// in a row rather than slow every tick.
    fn settle_line(&mut self) {
        if !self.settling {
            return;
        }
        self.settle_misses = if self.line.settle() {
            0
        } else {
            self.settle_misses + 1
        };
        if self.settle_misses >= SETTLE_MISSES_BEFORE_GIVING_UP {
            self.settling = false;
            tracing::warn!(
                "rs400 pty: frames not seen in the FSW's input queue within \
                 {SETTLE_TIMEOUT:?}, {} ticks in a row (it reads as bytes arrive, or its \
                 port is canonical): no longer waiting for delivery before each state",
                self.settle_misses
            );
        }
    }

    /// Shots to the line in sim-time order (through the sensor faults), autopilot
    /// events to the link.
    fn on_advance(&mut self, adv: Advance) {
        for (t_us, state, shot) in &adv.shots {
            // Sensor faults: `None` is a silent sensor (no frame at all).
            if let Some(range_m) =
                self.faults
                    .sensor
                    .apply(*t_us, shot.reported_range_m, &mut self.out.faults)
            {
                self.line.shot(*t_us, range_m);
                // Line faults right after the sensor's, in shot order.
                self.line.drain_faults(&mut self.out.faults);
            }
            self.out
                .shots
                .push(ShotRecord::new(self.shot_index, *t_us, state, shot));
            self.shot_index += 1;
        }
        for e in adv.events {
            match e {
                AutopilotEvent::WaypointReached { index, .. } => {
                    self.out.waypoints.push(index);
                    if let Some(l) = self.link.as_mut() {
                        l.mission_item_reached(u16::try_from(index).unwrap_or(u16::MAX));
                        if let Some(c) = self.sim.autopilot().current_waypoint() {
                            l.set_mission_current(u16::try_from(c).unwrap_or(u16::MAX));
                        }
                    }
                }
                AutopilotEvent::MissionComplete { .. } => self.out.mission_complete = true,
            }
        }
    }
}
