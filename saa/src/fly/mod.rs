//! `saa fly`: the reference sense-and-avoid flight software. It reads the
//! RS400's frames from a serial line, learns the mission and the vehicle's
//! state over MAVLink, maps every return at the pose of its timestamp, and
//! avoids by the paper's TCAS-like pattern or by A* on the map, commanding
//! velocity/yaw-rate setpoints. It answers every state message (lockstep).
//! See `docs/saa-fly.md`.

pub mod avoid;
pub mod confirm;
pub mod history;
pub mod mapper;
pub mod mavlink_client;
pub mod points;
pub mod rs400;
pub mod serial;

use std::io::Write;
use std::path::PathBuf;
use std::sync::atomic::{AtomicBool, Ordering};
use std::time::{Duration, Instant};

use serde::Serialize;

use crate::bezier::Vec2;
use avoid::{AvoidConfig, Avoider, Event, Leg, Output};
use confirm::{Confirmer, Return};
use history::{Pose, PoseHistory, frame_time};
use mapper::{Mapper, MapperError, Mount, range_point};
use mavlink_client::{MavClient, MavError};
use rs400::{Reading, Rs400Parser};
use serial::{SerialError, SerialLine};

/// Errors of `saa fly`.
#[derive(Debug, thiserror::Error)]
pub enum FlyError {
    /// The serial line.
    #[error(transparent)]
    Serial(#[from] SerialError),
    /// MAVLink.
    #[error(transparent)]
    Mavlink(#[from] MavError),
    /// The map.
    #[error(transparent)]
    Mapper(#[from] MapperError),
    /// The decision log file.
    #[error("fly: log {path}")]
    Log {
        /// The file.
        path: PathBuf,
        /// The I/O error.
        source: std::io::Error,
    },
    /// The bench stopped talking.
    #[error("fly: the bench went silent: no MAVLink message for {0:.1} s")]
    BenchGone(f64),
    /// Signal handlers could not be installed.
    #[error("fly: cannot install signal handlers: {0}")]
    Signals(nix::errno::Errno),
}

/// Everything `saa fly` is configured with.
#[derive(Debug, Clone)]
pub struct FlyConfig {
    /// Range finder device.
    pub rs400: PathBuf,
    /// Its baud rate.
    pub baud: u32,
    /// MAVLink address (the bench's peer address).
    pub mavlink: String,
    /// Decision log (JSON lines).
    pub log: Option<PathBuf>,
    /// Sensor mounting.
    pub mount: Mount,
    /// Map resolution, m.
    pub resolution_m: f64,
    /// Map padding around the mission, m.
    pub pad_m: f64,
    /// Returns this far above/below the vehicle are not mapped, m.
    pub vertical_band_m: f64,
    /// Exit when no MAVLink message arrived for this long (after the first), s.
    pub bench_timeout_s: f64,
    /// Exit when no MAVLink message arrives at all within this long, s.
    pub startup_timeout_s: f64,
    /// Avoider tunables (the detection confirmation's among them).
    pub avoid: AvoidConfig,
}

impl FlyConfig {
    /// `saa fly`'s defaults for the range finder at `rs400` (`baud`) and the bench at
    /// `mavlink`: the command line's, which starts from these (a program that runs
    /// the loop itself, such as the lockstep benchmark, flies what `saa fly` flies).
    pub fn new(rs400: PathBuf, baud: u32, mavlink: String) -> Self {
        Self {
            rs400,
            baud,
            mavlink,
            log: None,
            mount: Mount::default(),
            resolution_m: 2.0,
            pad_m: 400.0,
            vertical_band_m: 25.0,
            bench_timeout_s: 10.0,
            startup_timeout_s: 60.0,
            avoid: AvoidConfig::default(),
        }
    }
}

static STOP: AtomicBool = AtomicBool::new(false);

extern "C" fn on_signal(_sig: nix::libc::c_int) {
    // Only an atomic store: async-signal-safe.
    STOP.store(true, Ordering::SeqCst);
}

fn install_signals() -> Result<(), FlyError> {
    use nix::sys::signal::{SaFlags, SigAction, SigHandler, SigSet, Signal, sigaction};
    let act = SigAction::new(
        SigHandler::Handler(on_signal),
        SaFlags::empty(),
        SigSet::empty(),
    );
    for sig in [Signal::SIGINT, Signal::SIGTERM] {
        // SAFETY: the handler only stores to an atomic.
        unsafe { sigaction(sig, &act) }.map_err(FlyError::Signals)?;
    }
    Ok(())
}

/// The decision log: one line per event on stderr, JSON lines in a file.
struct DecisionLog {
    file: Option<std::io::BufWriter<std::fs::File>>,
    last_detection_print_s: f64,
}

#[derive(Serialize)]
struct Info<'a> {
    event: &'a str,
    message: String,
}

impl DecisionLog {
    fn open(path: Option<&PathBuf>) -> Result<Self, FlyError> {
        let file = match path {
            Some(p) => Some(std::io::BufWriter::new(std::fs::File::create(p).map_err(
                |source| FlyError::Log {
                    path: p.clone(),
                    source,
                },
            )?)),
            None => None,
        };
        Ok(Self {
            file,
            last_detection_print_s: f64::NEG_INFINITY,
        })
    }

    fn json<T: Serialize>(&mut self, v: &T) {
        if let Some(f) = self.file.as_mut()
            && let Ok(line) = serde_json::to_string(v)
        {
            let _ = writeln!(f, "{line}");
        }
    }

    fn info(&mut self, event: &str, message: String) {
        eprintln!("saa fly: {event}: {message}");
        self.json(&Info { event, message });
    }

    fn event(&mut self, e: &Event) {
        let line = match e {
            Event::Detection {
                t_s,
                range_m,
                point,
                lateral_m,
            } => {
                // Detections come at the sensor rate: print at most one a second.
                if *t_s - self.last_detection_print_s < 1.0 {
                    None
                } else {
                    self.last_detection_print_s = *t_s;
                    Some(format!(
                        "t={t_s:.2}s detection range {range_m:.1} m at ({:.1}, {:.1}, {:.1}) lateral {lateral_m:.1} m",
                        point[0], point[1], point[2]
                    ))
                }
            }
            Event::Turn {
                t_s,
                category,
                rate_deg_s,
                side,
                distance_m,
            } => Some(format!(
                "t={t_s:.2}s turn category {category:?} {rate_deg_s} deg/s {side:?} (D = {distance_m:.1} m)"
            )),
            Event::Plan {
                t_s,
                strategy,
                choice,
                sections,
                min_distance_m,
                safety_time_s,
                length_m,
            } => Some(format!(
                "t={t_s:.2}s plan {strategy:?} {choice:?} {sections} section(s) length {length_m:.0} m, min distance {min_distance_m:.1} m, safety time {safety_time_s:.2} s"
            )),
            Event::PlanRejected { t_s, reason } => {
                Some(format!("t={t_s:.2}s plan rejected: {reason}"))
            }
            Event::Clutter {
                t_s,
                range_m,
                point,
            } => Some(format!(
                "t={t_s:.2}s clutter: unconfirmed return {range_m:.1} m at ({:.1}, {:.1}, {:.1}) ignored",
                point[0], point[1], point[2]
            )),
            Event::Handback { t_s, position } => Some(format!(
                "t={t_s:.2}s hand back to the mission at ({:.1}, {:.1}, {:.1})",
                position[0], position[1], position[2]
            )),
        };
        if let Some(l) = line {
            eprintln!("saa fly: {l}");
        }
        self.json(e);
    }

    fn flush(&mut self) {
        if let Some(f) = self.file.as_mut() {
            let _ = f.flush();
        }
    }
}

/// How long, in wall time from the first state, `saa fly` holds its answers back
/// while its mission downloads (a bench serves it in milliseconds; this bounds a
/// bench that does not, well inside the bench's 5 s lockstep watchdog).
pub const MISSION_WAIT_S: f64 = 1.0;

/// Runs the flight software until SIGTERM/SIGINT (Ok) or a fatal error.
pub fn run(cfg: &FlyConfig) -> Result<(), FlyError> {
    install_signals()?;
    let mut log = DecisionLog::open(cfg.log.as_ref())?;
    let mut serial = SerialLine::open(&cfg.rs400, cfg.baud)?;
    let mut mav = MavClient::open(&cfg.mavlink)?;
    let mut parser = Rs400Parser::new();
    let mut history = PoseHistory::new();
    let mut avoider = Avoider::new(cfg.avoid);
    let mut confirmer = Confirmer::new(cfg.avoid.confirm);
    let mut mapper: Option<Mapper> = None;
    let mut waypoints: Vec<[f64; 3]> = Vec::new();
    let mut current: usize = 0;
    let mut start_pos: Option<[f64; 3]> = None;
    let mut last_ack: Option<u32> = None;
    let started = Instant::now();
    let mut last_rx = None::<Instant>;
    let mut last_hb = None::<Instant>;
    let mut mission_requested = false;
    let mut serial_buf = Vec::new();
    // A state held back until the mission is downloaded, and when the first came.
    let mut held: Option<u32> = None;
    let mut first_state_at: Option<Instant> = None;
    log.info(
        "start",
        format!(
            "rs400 {} at {} baud, mavlink {}, strategy {:?}",
            cfg.rs400.display(),
            cfg.baud,
            cfg.mavlink,
            cfg.avoid.strategy
        ),
    );
    let result = loop {
        if STOP.load(Ordering::SeqCst) {
            log.info("stop", "signal received, exiting".into());
            break Ok(());
        }
        let now_ms = started.elapsed().as_millis() as u64;
        if last_hb.is_none_or(|t| t.elapsed() >= Duration::from_secs(1)) {
            mav.send_heartbeat();
            last_hb = Some(Instant::now());
        }
        let polled = mav.poll(now_ms);
        if polled.any {
            last_rx = Some(Instant::now());
        }
        match last_rx {
            Some(t) if t.elapsed().as_secs_f64() > cfg.bench_timeout_s => {
                break Err(FlyError::BenchGone(t.elapsed().as_secs_f64()));
            }
            None if started.elapsed().as_secs_f64() > cfg.startup_timeout_s => {
                break Err(FlyError::BenchGone(started.elapsed().as_secs_f64()));
            }
            _ => {}
        }
        if polled.any && !mission_requested {
            mav.request_mission(now_ms);
            mission_requested = true;
        }
        mav.service_download(now_ms);
        if let Some(seq) = polled.mission_current {
            current = usize::from(seq);
        }
        for s in &polled.states {
            let p = Pose::from_state(s);
            start_pos.get_or_insert(p.position);
            history.push(p);
        }
        if waypoints.is_empty()
            && let (Some(items), Some(geo)) = (mav.mission(), mav.geo())
        {
            waypoints = items
                .iter()
                .map(|w| {
                    let alt = if w.relative {
                        w.alt_m + geo.home_alt_m
                    } else {
                        w.alt_m
                    };
                    geo.to_ned(w.lat_deg, w.lon_deg, alt)
                })
                .collect();
            for (i, w) in waypoints.iter().enumerate() {
                log.info(
                    "mission",
                    format!("waypoint {i} at ({:.1}, {:.1}, {:.1})", w[0], w[1], w[2]),
                );
            }
            let mut extent = waypoints.clone();
            extent.extend(start_pos);
            match Mapper::new(
                &extent,
                cfg.pad_m,
                cfg.resolution_m,
                cfg.mount,
                cfg.vertical_band_m,
            ) {
                Ok(m) => {
                    log.info(
                        "map",
                        format!(
                            "grid {} x {} cells at {:.2} m",
                            m.grid().rows(),
                            m.grid().cols(),
                            m.grid().resolution()
                        ),
                    );
                    mapper = Some(m);
                }
                Err(e) => log.info("map", format!("no map: {:#}", anyhow::Error::from(e))),
            }
        }
        // The state to answer: this poll's newest, or one held back for the mission
        // (`Option`'s order puts `None` below every state).
        let Some(t_state) = polled.max_time_boot_ms.max(held) else {
            if !polled.any {
                // Wait for the bench, at most 10 ms: heartbeats (1 Hz), the
                // mission download's retries (500 ms) and signals stay on time.
                mav.wait_readable(10);
            }
            continue;
        };
        if last_ack.is_some_and(|a| t_state <= a) {
            continue;
        }
        // No answer before the mission is in: without it the returns are neither
        // mapped nor avoided, so which state first saw the mission would decide the
        // flight, and in lockstep that is a race of wall-clock round trips (one run
        // in four of a wire 150 m ahead turned a tick late). A lockstep bench waits
        // for the answer, so holding it costs no sim time; a bench that never
        // serves the mission gets answers after MISSION_WAIT_S of wall time.
        let first_state = *first_state_at.get_or_insert_with(Instant::now);
        if mav.mission().is_none() && first_state.elapsed().as_secs_f64() < MISSION_WAIT_S {
            held = Some(t_state);
            if !polled.any {
                mav.wait_readable(10);
            }
            continue;
        }
        // Once the wait is over nothing is held again: this logs at most once.
        if held.take().is_some() && mav.mission().is_none() {
            log.info(
                "mission",
                format!("no mission after {MISSION_WAIT_S} s: flying without one"),
            );
        }
        // A state arrived: drain the serial line first (lockstep: the bench
        // wrote every frame measured up to this state before sending it).
        serial_buf.clear();
        if let Err(e) = serial.read_available(&mut serial_buf) {
            log.info("serial", format!("{:#}", anyhow::Error::from(e)));
        }
        let frames = parser.feed(&serial_buf);
        let t_drain = f64::from(t_state) / 1000.0;
        let leg = leg_of(&waypoints, current, start_pos);
        for f in &frames {
            let t = frame_time(t_drain, f.len, f.bytes_after, serial.byte_time_s());
            // Every return passes the M-of-N confirmation (confirm.rs) before
            // it is mapped or shown to the avoider: a lone bird or rain echo
            // must neither turn the aircraft nor pollute the map.
            let (confirmed, clutter) = match (f.reading, history.at(t)) {
                (Reading::Range { metres }, Some(pose)) => confirmer.on_return_swept(
                    Return {
                        pose,
                        range_m: metres,
                        point: range_point(&pose, &cfg.mount, metres),
                    },
                    history.yaw_rate_at(t),
                ),
                _ => (Vec::new(), confirmer.no_target(t)),
            };
            for c in &clutter {
                log.event(&Event::Clutter {
                    t_s: c.pose.t_s,
                    range_m: c.range_m,
                    point: c.point,
                });
            }
            // The visibility layer: every shot's beam, a return's up to it.
            if let (Some(m), Some(pose)) = (mapper.as_mut(), history.at(t)) {
                match f.reading {
                    Reading::Range { metres } => m.sweep(&pose, Some(metres)),
                    Reading::NoTarget => m.sweep(&pose, None),
                    Reading::Error { .. } => {}
                }
            }
            let (Some(m), Some(leg)) = (mapper.as_mut(), leg) else {
                continue;
            };
            for r in &confirmed {
                let (point, marked) = m.add_return(&r.pose, r.range_m);
                if marked {
                    for e in avoider.on_return(&r.pose, point, r.range_m, &leg, m) {
                        log.event(&e);
                    }
                }
            }
        }
        let output = match (history.latest(), mapper.as_ref(), leg) {
            (Some(pose), Some(m), Some(leg)) => {
                let (out, events) = avoider.step(pose, &leg, m);
                for e in &events {
                    log.event(e);
                }
                out
            }
            _ => Output::Mission,
        };
        match output {
            Output::Mission => mav.send_ack(t_state),
            // A turn that also climbs (vertical avoidance) needs the body
            // frame's velocity; a level one keeps the yaw-rate-only setpoint.
            Output::TurnRate { rate, vz } if vz != 0.0 => {
                let forward = history.latest().map_or(15.0, |p| p.ground_speed());
                mav.send_body_turn(t_state, forward, vz, rate)
            }
            Output::TurnRate { rate, .. } => mav.send_yaw_rate(t_state, rate),
            Output::Velocity { v, yaw_rate } => mav.send_velocity(t_state, v, yaw_rate),
        }
        last_ack = Some(t_state);
    };
    let st = parser.stats();
    log.info(
        "summary",
        format!(
            "rs400 ranges {} no-target {} errors {} garbage {} bad {}; confirmed {} clutter {}; mavlink in {} out {} garbage {} bad crc {} strangers {}{}",
            st.ranges,
            st.no_target,
            st.errors,
            st.garbage_bytes,
            st.bad_frames,
            confirmer.stats().confirmed,
            confirmer.stats().clutter,
            mav.stats().messages_in,
            mav.stats().messages_out,
            mav.stats().garbage_bytes,
            mav.stats().bad_crc,
            mav.stats().stranger_datagrams,
            mav.stats()
                .first_stranger
                .as_deref()
                .map_or(String::new(), |a| format!(" (first from {a}, ignored)"))
        ),
    );
    log.flush();
    result
}

/// The leg towards waypoint `current`: from the previous waypoint, or from the
/// start position for the first.
pub fn leg_of(waypoints: &[[f64; 3]], current: usize, start: Option<[f64; 3]>) -> Option<Leg> {
    let to = waypoints.get(current).or(waypoints.last())?;
    let idx = current.min(waypoints.len().saturating_sub(1));
    let from = match idx.checked_sub(1).and_then(|i| waypoints.get(i)) {
        Some(p) => *p,
        None => start?,
    };
    Some(Leg {
        from: Vec2::new(from[0], from[1]),
        to: Vec2::new(to[0], to[1]),
        z: to[2],
    })
}
