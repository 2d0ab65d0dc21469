//! The bench's MAVLink 2 vehicle link: the bench plays autopilot and airframe
//! to unmodified flight software. It streams the vehicle's state, serves the
//! mission, accepts setpoints and commands, and answers TIMESYNC — all driven
//! by [`VehicleLink::tick`] at sim time (it never reads a clock) and
//! [`VehicleLink::poll`] (never blocks unless asked to wait).
//!
//! Types here are link-side only; the closed-loop runner maps them to the
//! airframe in a few lines. See `docs/vehicle-link.md`.

// Deprecated messages and frames (MISSION_ITEM, MISSION_REQUEST, SET_MODE,
// MAV_FRAME_GLOBAL_INT, …) are handled on purpose: flight software in the
// field still sends them, and the bench must not be stricter than PX4.
#![allow(deprecated)]

mod address;
mod codec;
mod error;
mod mission;
mod setpoint;
mod transport;

use std::collections::{BTreeMap, VecDeque};
use std::time::Duration;

use mavlink::dialects::common::{
    ATTITUDE_DATA, AUTOPILOT_VERSION_DATA, COMMAND_ACK_DATA, COMMAND_ACK_DATA as AckData,
    GLOBAL_POSITION_INT_DATA, HEARTBEAT_DATA, LOCAL_POSITION_NED_DATA, MESSAGE_INTERVAL_DATA,
    MISSION_ACK_DATA, MISSION_COUNT_DATA, MISSION_CURRENT_DATA, MISSION_ITEM_REACHED_DATA,
    MISSION_REQUEST_DATA, MISSION_REQUEST_INT_DATA, MavAutopilot, MavCmd, MavFrame, MavMessage,
    MavMissionResult, MavModeFlag, MavProtocolCapability, MavResult, MavState, MavType,
    SYSTEM_TIME_DATA, TIMESYNC_DATA, VFR_HUD_DATA,
};
use mavlink::{MavHeader, Message, MessageData};
use serde::Serialize;

pub use crate::wire::Direction;

pub use address::{DEFAULT_ADDRESS, LinkAddress, peer_address};
pub use error::LinkError;
pub use mission::{MAV_CMD_NAV_WAYPOINT, MissionFrame, MissionItem};
pub use setpoint::{Setpoint, SetpointFrame, SetpointLimits};

use codec::Scanned;
use mission::Upload;
use transport::{Chunk, SendOutcome, Transport};

/// PX4 custom main mode AUTO (bits 16–23 of `custom_mode`).
const PX4_MAIN_AUTO: u32 = 4;
/// PX4 custom main mode OFFBOARD.
const PX4_MAIN_OFFBOARD: u32 = 6;
/// PX4 AUTO sub mode MISSION (bits 24–31).
const PX4_SUB_MISSION: u32 = 4;
/// Sim time without an answer after which a mission-upload request is repeated, ms.
const UPLOAD_RETRY_MS: u32 = 250;
/// Re-requests of one item before an upload is abandoned.
const UPLOAD_MAX_RETRIES: u8 = 5;
/// TIMESYNC requests remembered for matching replies.
const TIMESYNC_REMEMBERED: usize = 64;

/// What the bench hands the link each tick: the vehicle's true state at sim time.
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize)]
pub struct VehicleTelemetry {
    /// Sim time since start, ms (MAVLink `time_boot_ms`).
    pub time_boot_ms: u32,
    /// Position, world NED, metres from the scene origin.
    pub position_ned: [f64; 3],
    /// Velocity, world NED, m/s.
    pub velocity_ned: [f64; 3],
    /// Roll (bank), rad.
    pub roll_rad: f64,
    /// Pitch, rad.
    pub pitch_rad: f64,
    /// Yaw (heading), rad from north, clockwise.
    pub yaw_rad: f64,
    /// Body roll rate, rad/s.
    pub rollspeed: f64,
    /// Body pitch rate, rad/s.
    pub pitchspeed: f64,
    /// Body yaw rate, rad/s.
    pub yawspeed: f64,
    /// True airspeed, m/s.
    pub airspeed_mps: f64,
    /// Ground speed, m/s.
    pub groundspeed_mps: f64,
    /// Climb rate (positive up), m/s.
    pub climb_mps: f64,
    /// Heading, degrees 0–360.
    pub heading_deg: f64,
    /// Latitude, degrees.
    pub lat_deg: f64,
    /// Longitude, degrees.
    pub lon_deg: f64,
    /// Altitude above MSL, metres.
    pub alt_msl_m: f64,
    /// Altitude above home, metres.
    pub rel_alt_m: f64,
    /// Unix time, µs (sim epoch + sim time; 0 if unknown).
    pub time_unix_usec: u64,
}

/// The mode the autopilot reports in HEARTBEAT (and the FSW may request).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
pub enum FlightMode {
    /// Flying the mission (PX4 AUTO.MISSION).
    Auto,
    /// Following the flight software's setpoints (PX4 OFFBOARD / GUIDED).
    Offboard,
}

/// Which speed a DO_CHANGE_SPEED sets.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
pub enum SpeedKind {
    /// Speed type 0.
    Airspeed,
    /// Speed type 1.
    Groundspeed,
}

/// A command from the flight software, already validated and acknowledged.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub enum Command {
    /// MAV_CMD_DO_CHANGE_SPEED.
    ChangeSpeed {
        /// New speed, m/s.
        speed_mps: f64,
        /// Which speed.
        kind: SpeedKind,
    },
    /// MAV_CMD_DO_REPOSITION: fly to (and loiter at) a point.
    Reposition {
        /// Latitude, degrees.
        lat_deg: f64,
        /// Longitude, degrees.
        lon_deg: f64,
        /// Altitude above MSL, metres.
        alt_msl_m: f64,
        /// Ground speed, if given.
        ground_speed_mps: Option<f64>,
        /// Yaw, if given.
        yaw_rad: Option<f64>,
    },
    /// MAV_CMD_DO_SET_MODE or SET_MODE.
    SetMode(FlightMode),
    /// MISSION_SET_CURRENT or MAV_CMD_DO_SET_MISSION_CURRENT.
    MissionSetCurrent {
        /// Item to fly to next.
        seq: u16,
    },
    /// MAV_CMD_MISSION_START (the link also switches its reported mode to Auto).
    MissionStart {
        /// First item.
        first_seq: u16,
    },
    /// A complete mission upload (or MISSION_CLEAR_ALL: an empty list).
    MissionUploaded(Vec<MissionItem>),
}

/// What [`VehicleLink::poll`] returns.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub enum LinkEvent {
    /// An accepted setpoint.
    Setpoint(Setpoint),
    /// An accepted command.
    Command(Command),
}

/// One message (or rejected byte run) on the wire, for the evidence writer.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct RawRecord {
    /// Direction.
    pub direction: Direction,
    /// Sim time of the last tick when it passed, ms.
    pub time_boot_ms: u32,
    /// The exact bytes.
    pub bytes: Vec<u8>,
    /// Message name, or GARBAGE / BAD_CRC / UNKNOWN_ID / MALFORMED.
    pub name: String,
    /// Decoded content (Debug form) or the reason it was rejected.
    pub decoded: String,
}

/// Counters (serialisable into the run's evidence).
#[derive(Debug, Clone, Default, PartialEq, Serialize)]
pub struct LinkStats {
    /// Valid messages received, by name.
    pub messages_in: BTreeMap<String, u64>,
    /// Messages sent, by name.
    pub messages_out: BTreeMap<String, u64>,
    /// Setpoints passed on.
    pub setpoints_accepted: u64,
    /// Setpoints rejected (NaN, out of range, unsupported mask or frame).
    pub setpoints_rejected: u64,
    /// The last rejection's reason.
    pub last_reject_reason: Option<String>,
    /// Frames of known ids with a wrong CRC.
    pub bad_crc: u64,
    /// Bytes outside any frame.
    pub garbage_bytes: u64,
    /// Frames with ids outside the common dialect.
    pub unknown_ids: u64,
    /// CRC-valid frames whose payload did not decode.
    pub malformed: u64,
    /// Messages addressed to another system or component.
    pub not_for_us: u64,
    /// Commands answered, by result name.
    pub command_results: BTreeMap<String, u64>,
    /// Messages not sent because no peer was known yet.
    pub dropped_no_peer: u64,
    /// Sends the OS refused.
    pub send_errors: u64,
    /// Mission downloads the peer completed with MISSION_ACK.
    pub mission_downloads: u64,
    /// Mission uploads completed.
    pub mission_uploads: u64,
    /// Mission uploads abandoned or refused.
    pub mission_upload_failures: u64,
    /// MISSION_SET_CURRENT for an item the mission does not have.
    pub mission_set_current_rejected: u64,
    /// TIMESYNC replies that matched no request of ours.
    pub timesync_unmatched: u64,
    /// Sim time (ms, of the last tick) when the last valid message arrived.
    pub last_message_time_boot_ms: Option<u32>,
    /// Highest `time_boot_ms` the flight software sent.
    pub fsw_time_boot_ms: Option<u32>,
}

/// Stream rates in Hz (0 disables a stream).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, serde::Deserialize)]
pub struct StreamRates {
    /// HEARTBEAT.
    pub heartbeat_hz: f64,
    /// SYSTEM_TIME.
    pub system_time_hz: f64,
    /// ATTITUDE.
    pub attitude_hz: f64,
    /// LOCAL_POSITION_NED.
    pub local_position_hz: f64,
    /// GLOBAL_POSITION_INT.
    pub global_position_hz: f64,
    /// VFR_HUD.
    pub vfr_hud_hz: f64,
    /// MISSION_CURRENT (also sent at once on change).
    pub mission_current_hz: f64,
    /// TIMESYNC requests from the bench (for lockstep with FSWs that answer them).
    pub timesync_hz: f64,
}

impl Default for StreamRates {
    fn default() -> Self {
        StreamRates {
            heartbeat_hz: 1.0,
            system_time_hz: 1.0,
            attitude_hz: 50.0,
            local_position_hz: 50.0,
            global_position_hz: 50.0,
            vfr_hud_hz: 10.0,
            mission_current_hz: 1.0,
            timesync_hz: 0.0,
        }
    }
}

/// Link configuration.
#[derive(Debug, Clone, PartialEq, Serialize, serde::Deserialize)]
pub struct LinkConfig {
    /// Address the bench opens (see [`LinkAddress`]).
    pub address: String,
    /// Our MAVLink system id.
    pub system_id: u8,
    /// Our MAVLink component id (1 = autopilot).
    pub component_id: u8,
    /// Default stream rates.
    pub rates: StreamRates,
    /// Setpoint bounds.
    pub limits: SetpointLimits,
    /// Record every message in and out for [`VehicleLink::drain_raw_log`].
    pub raw_log: bool,
}

impl Default for LinkConfig {
    fn default() -> Self {
        LinkConfig {
            address: DEFAULT_ADDRESS.to_string(),
            system_id: 1,
            component_id: 1,
            rates: StreamRates::default(),
            limits: SetpointLimits::default(),
            raw_log: false,
        }
    }
}

/// The streamed messages.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Stream {
    Heartbeat,
    SystemTime,
    Attitude,
    LocalPosition,
    GlobalPosition,
    VfrHud,
    MissionCurrent,
    Timesync,
}

/// All streams, in send order within a tick.
const STREAMS: [Stream; 8] = [
    Stream::Heartbeat,
    Stream::SystemTime,
    Stream::Attitude,
    Stream::LocalPosition,
    Stream::GlobalPosition,
    Stream::VfrHud,
    Stream::MissionCurrent,
    Stream::Timesync,
];

impl Stream {
    fn message_id(self) -> u32 {
        match self {
            Stream::Heartbeat => HEARTBEAT_DATA::ID,
            Stream::SystemTime => SYSTEM_TIME_DATA::ID,
            Stream::Attitude => ATTITUDE_DATA::ID,
            Stream::LocalPosition => LOCAL_POSITION_NED_DATA::ID,
            Stream::GlobalPosition => GLOBAL_POSITION_INT_DATA::ID,
            Stream::VfrHud => VFR_HUD_DATA::ID,
            Stream::MissionCurrent => MISSION_CURRENT_DATA::ID,
            Stream::Timesync => TIMESYNC_DATA::ID,
        }
    }

    fn from_message_id(id: u32) -> Option<Stream> {
        STREAMS.iter().copied().find(|s| s.message_id() == id)
    }

    fn default_hz(self, r: &StreamRates) -> f64 {
        match self {
            Stream::Heartbeat => r.heartbeat_hz,
            Stream::SystemTime => r.system_time_hz,
            Stream::Attitude => r.attitude_hz,
            Stream::LocalPosition => r.local_position_hz,
            Stream::GlobalPosition => r.global_position_hz,
            Stream::VfrHud => r.vfr_hud_hz,
            Stream::MissionCurrent => r.mission_current_hz,
            Stream::Timesync => r.timesync_hz,
        }
    }
}

/// Interval in µs for a rate in Hz (None = disabled).
fn interval_of(hz: f64) -> Option<u64> {
    if hz.is_finite() && hz > 0.0 {
        Some((1e6 / hz).round().max(1.0) as u64)
    } else {
        None
    }
}

/// Schedule of one stream.
#[derive(Debug, Clone, Copy)]
struct Schedule {
    interval_us: Option<u64>,
    next_due_us: u64,
}

/// Arguments of COMMAND_LONG and COMMAND_INT in one shape.
struct CommandArgs {
    command: MavCmd,
    p: [f32; 4],
    /// param5/x: latitude degrees for positional commands.
    x: f64,
    /// param6/y: longitude degrees.
    y: f64,
    /// param7/z.
    z: f32,
    /// COMMAND_INT's frame (None for COMMAND_LONG).
    frame: Option<MavFrame>,
}

/// The vehicle link. See the module docs.
pub struct VehicleLink {
    transport: Transport,
    address: LinkAddress,
    cfg: LinkConfig,
    sequence: u8,
    schedules: [Schedule; STREAMS.len()],
    telemetry: Option<VehicleTelemetry>,
    now_ms: u32,
    mode: FlightMode,
    mission: Vec<MissionItem>,
    mission_current: u16,
    mission_current_changed: bool,
    upload: Option<Upload>,
    rx_stream: Vec<u8>,
    events: Vec<LinkEvent>,
    stats: LinkStats,
    raw: Vec<RawRecord>,
    timesync_sent: VecDeque<i64>,
    timesync_acked_ms: Option<u32>,
    requested: Vec<u32>,
    last_peer: (u8, u8),
    /// While a tick sends its streams: the frames (and their names), sent together at the end.
    batch: Option<Vec<(Vec<u8>, &'static str)>>,
}

/// Largest datagram a tick's batch fills before starting another (well under any MTU).
const BATCH_DATAGRAM_BYTES: usize = 1200;

impl VehicleLink {
    /// Opens the link at `cfg.address`.
    pub fn open(cfg: LinkConfig) -> Result<Self, LinkError> {
        let addr = LinkAddress::parse(&cfg.address)?;
        let (transport, address) = Transport::open(&addr)?;
        let schedules = STREAMS.map(|s| Schedule {
            interval_us: interval_of(s.default_hz(&cfg.rates)),
            next_due_us: 0,
        });
        Ok(VehicleLink {
            transport,
            address,
            cfg,
            sequence: 0,
            schedules,
            telemetry: None,
            now_ms: 0,
            mode: FlightMode::Auto,
            mission: Vec::new(),
            mission_current: 0,
            mission_current_changed: false,
            upload: None,
            rx_stream: Vec::new(),
            events: Vec::new(),
            stats: LinkStats::default(),
            raw: Vec::new(),
            timesync_sent: VecDeque::new(),
            timesync_acked_ms: None,
            requested: Vec::new(),
            last_peer: (0, 0),
            batch: None,
        })
    }

    /// The address as opened (ephemeral ports resolved).
    pub fn address(&self) -> &LinkAddress {
        &self.address
    }

    /// What the flight software should open to reach this link.
    pub fn peer_address(&self) -> String {
        self.address.peer()
    }

    /// Counters so far.
    pub fn stats(&self) -> &LinkStats {
        &self.stats
    }

    /// The mode reported in HEARTBEAT.
    pub fn mode(&self) -> FlightMode {
        self.mode
    }

    /// Sets the mode reported in HEARTBEAT (the runner's offboard policy decides it).
    pub fn set_mode(&mut self, mode: FlightMode) {
        self.mode = mode;
    }

    /// Replaces the mission the link serves (current item reset to 0).
    pub fn set_mission(&mut self, items: Vec<MissionItem>) {
        self.mission = items
            .into_iter()
            .enumerate()
            .map(|(i, mut it)| {
                it.seq = i as u16;
                it
            })
            .collect();
        self.set_mission_current(0);
    }

    /// The mission as served.
    pub fn mission(&self) -> &[MissionItem] {
        &self.mission
    }

    /// The current mission item.
    pub fn mission_current(&self) -> u16 {
        self.mission_current
    }

    /// Sets the current mission item (the autopilot advanced); MISSION_CURRENT goes out at the next tick.
    pub fn set_mission_current(&mut self, seq: u16) {
        if seq != self.mission_current {
            self.mission_current_changed = true;
        }
        self.mission_current = seq;
    }

    /// Reports a waypoint reached: sends MISSION_ITEM_REACHED now.
    pub fn mission_item_reached(&mut self, seq: u16) {
        self.send(MavMessage::MISSION_ITEM_REACHED(
            MISSION_ITEM_REACHED_DATA { seq },
        ));
    }

    /// Takes the raw log recorded since the last call (empty unless `raw_log`).
    pub fn drain_raw_log(&mut self) -> Vec<RawRecord> {
        std::mem::take(&mut self.raw)
    }

    /// Lockstep rule: the flight software has answered the state stamped
    /// `state_time_boot_ms` — it sent a message carrying `time_boot_ms ≥` that
    /// time, or answered one of our TIMESYNC requests stamped at or after it.
    pub fn fsw_acknowledged(&self, state_time_boot_ms: u32) -> bool {
        self.stats
            .fsw_time_boot_ms
            .is_some_and(|t| t >= state_time_boot_ms)
            || self
                .timesync_acked_ms
                .is_some_and(|t| t >= state_time_boot_ms)
    }

    /// Sends a TIMESYNC request stamped with the current sim time (lockstep helper).
    pub fn send_timesync_request(&mut self) {
        let ts1 = i64::from(self.now_ms) * 1_000_000;
        if self.timesync_sent.len() >= TIMESYNC_REMEMBERED {
            self.timesync_sent.pop_front();
        }
        self.timesync_sent.push_back(ts1);
        self.send(MavMessage::TIMESYNC(TIMESYNC_DATA { tc1: 0, ts1 }));
    }

    /// Advances the link to the telemetry's sim time and sends whatever streams are due.
    ///
    /// A tick's messages leave together (one UDP datagram up to
    /// `BATCH_DATAGRAM_BYTES`, one write on a stream), so a flight software never sees
    /// half a state: the attitude of time t with the position of the tick before.
    pub fn tick(&mut self, telemetry: &VehicleTelemetry) {
        self.batch = Some(Vec::new());
        self.tick_streams(telemetry);
        self.flush_batch();
        self.transport.flush();
    }

    fn tick_streams(&mut self, telemetry: &VehicleTelemetry) {
        self.now_ms = telemetry.time_boot_ms;
        self.telemetry = Some(*telemetry);
        let now_us = u64::from(telemetry.time_boot_ms) * 1000;
        for (i, stream) in STREAMS.iter().enumerate() {
            let Some(iv) = self.schedules[i].interval_us else {
                continue;
            };
            if now_us < self.schedules[i].next_due_us {
                continue;
            }
            let next = self.schedules[i].next_due_us + iv;
            // A late tick (or a long pause) must not trigger a burst of catch-up sends.
            self.schedules[i].next_due_us = if next > now_us { next } else { now_us + iv };
            if *stream == Stream::MissionCurrent {
                self.mission_current_changed = false;
            }
            self.send_stream(*stream, telemetry);
        }
        if self.mission_current_changed {
            self.mission_current_changed = false;
            self.send_stream(Stream::MissionCurrent, telemetry);
        }
        for id in std::mem::take(&mut self.requested) {
            self.send_by_id(id);
        }
        self.upload_timeouts();
    }

    /// Sends the batch of the tick, in datagrams of at most `BATCH_DATAGRAM_BYTES`.
    fn flush_batch(&mut self) {
        let Some(frames) = self.batch.take() else {
            return;
        };
        let mut datagram = Vec::new();
        let mut names = Vec::new();
        for (frame, name) in frames {
            if !datagram.is_empty() && datagram.len() + frame.len() > BATCH_DATAGRAM_BYTES {
                self.send_together(&datagram, &names);
                datagram.clear();
                names.clear();
            }
            datagram.extend_from_slice(&frame);
            names.push(name);
        }
        if !datagram.is_empty() {
            self.send_together(&datagram, &names);
        }
    }

    /// One datagram (or write) holding the frames `names`.
    fn send_together(&mut self, bytes: &[u8], names: &[&'static str]) {
        let outcome = self.transport.send(bytes);
        for name in names {
            self.count_sent(&outcome, name);
        }
    }

    fn count_sent(&mut self, outcome: &SendOutcome, name: &str) {
        match outcome {
            SendOutcome::Sent => {
                *self.stats.messages_out.entry(name.to_string()).or_default() += 1;
            }
            SendOutcome::NoPeer => self.stats.dropped_no_peer += 1,
            SendOutcome::Failed => self.stats.send_errors += 1,
        }
    }

    /// Reads everything available without blocking and returns the accepted events.
    pub fn poll(&mut self) -> Vec<LinkEvent> {
        self.poll_timeout(Duration::ZERO)
    }

    /// Like [`Self::poll`], but waits up to `timeout` for the first bytes when none are pending.
    pub fn poll_timeout(&mut self, timeout: Duration) -> Vec<LinkEvent> {
        let mut chunks = Vec::new();
        self.transport.read_available(&mut chunks);
        if chunks.is_empty() && !timeout.is_zero() {
            self.transport.wait_readable(timeout);
            self.transport.read_available(&mut chunks);
        }
        for chunk in chunks {
            match chunk {
                Chunk::Datagram(bytes) => self.scan(&bytes, true),
                Chunk::Stream(bytes) => {
                    let mut buf = std::mem::take(&mut self.rx_stream);
                    buf.extend_from_slice(&bytes);
                    let used = self.scan_prefix(&buf);
                    buf.drain(..used);
                    self.rx_stream = buf;
                }
            }
        }
        self.transport.flush();
        std::mem::take(&mut self.events)
    }

    /// Handles `bytes` as if just received — one datagram, or the next piece of a
    /// byte stream — exactly as [`Self::poll`] does, and returns the accepted
    /// events. For fuzzing (`fuzz/`) and socket-free tests.
    pub fn ingest(&mut self, bytes: &[u8], datagram: bool) -> Vec<LinkEvent> {
        if datagram {
            self.scan(bytes, true);
        } else {
            let mut buf = std::mem::take(&mut self.rx_stream);
            buf.extend_from_slice(bytes);
            let used = self.scan_prefix(&buf);
            buf.drain(..used);
            self.rx_stream = buf;
        }
        self.transport.flush();
        std::mem::take(&mut self.events)
    }

    /// Frames one datagram; a trailing partial frame is garbage.
    fn scan(&mut self, bytes: &[u8], datagram: bool) {
        let used = self.scan_prefix(bytes);
        if datagram && used < bytes.len() {
            self.stats.garbage_bytes += (bytes.len() - used) as u64;
            self.log_in(
                &bytes[used..],
                "GARBAGE",
                "truncated frame at end of datagram".to_string(),
            );
        }
    }

    /// Handles every complete item at the front of `buf`; returns the bytes consumed.
    fn scan_prefix(&mut self, buf: &[u8]) -> usize {
        let mut at = 0;
        while at < buf.len() {
            let Some(item) = codec::next_item(&buf[at..]) else {
                break;
            };
            let n = codec::consumed(&item).min(buf.len() - at);
            let bytes = &buf[at..at + n];
            match item {
                Scanned::Message { header, msg, .. } => {
                    let name = msg.message_name();
                    if self.cfg.raw_log {
                        self.log_in(bytes, name, format!("{msg:?}"));
                    }
                    self.handle(header, *msg);
                }
                Scanned::Garbage(k) => {
                    self.stats.garbage_bytes += k.max(1) as u64;
                    self.log_in(bytes, "GARBAGE", String::new());
                }
                Scanned::BadCrc { id } => {
                    self.stats.bad_crc += 1;
                    self.stats.garbage_bytes += 1;
                    self.log_in(
                        bytes,
                        "BAD_CRC",
                        format!("frame with id {id} fails its CRC"),
                    );
                }
                Scanned::UnknownId { id, .. } => {
                    self.stats.unknown_ids += 1;
                    self.log_in(
                        bytes,
                        "UNKNOWN_ID",
                        format!("message id {id} is not in the common dialect"),
                    );
                }
                Scanned::Malformed {
                    id,
                    reason,
                    header,
                    payload,
                    ..
                } => {
                    self.stats.malformed += 1;
                    self.log_in(bytes, "MALFORMED", format!("id {id}: {reason}"));
                    self.unsupported_command_fallback(id, header, &payload);
                }
            }
            at += n;
        }
        at
    }

    fn log_in(&mut self, bytes: &[u8], name: &str, decoded: String) {
        if self.cfg.raw_log {
            self.raw.push(RawRecord {
                direction: Direction::FromFsw,
                time_boot_ms: self.now_ms,
                bytes: bytes.to_vec(),
                name: name.to_string(),
                decoded,
            });
        }
    }

    /// A COMMAND_LONG/COMMAND_INT whose command number the dialect does not
    /// know still deserves COMMAND_ACK UNSUPPORTED; the generated types cannot
    /// carry that number, so the ACK is built from raw bytes.
    fn unsupported_command_fallback(&mut self, id: u32, header: MavHeader, payload: &[u8]) {
        use mavlink::dialects::common::{COMMAND_INT_DATA, COMMAND_LONG_DATA};
        if id != COMMAND_LONG_DATA::ID && id != COMMAND_INT_DATA::ID {
            return;
        }
        // Both messages put `command` (u16) at byte 28 and the target at 30/31.
        let mut p = payload.to_vec();
        p.resize(32, 0);
        let (target_sys, target_comp) = (p[30], p[31]);
        if !self.is_for_us(Some(target_sys), Some(target_comp)) {
            return;
        }
        let ack = [p[28], p[29], MavResult::MAV_RESULT_UNSUPPORTED as u8];
        let hdr = self.next_header();
        let frame = codec::encode_raw_v2(hdr, COMMAND_ACK_DATA::ID, &ack, AckData::EXTRA_CRC);
        let _ = header;
        self.put_out(
            &frame,
            "COMMAND_ACK",
            format!(
                "COMMAND_ACK {{ command: {}, result: UNSUPPORTED }}",
                u16::from_le_bytes([p[28], p[29]])
            ),
        );
        *self
            .stats
            .command_results
            .entry("MAV_RESULT_UNSUPPORTED".to_string())
            .or_default() += 1;
    }

    fn is_for_us(&self, sys: Option<u8>, comp: Option<u8>) -> bool {
        sys.is_none_or(|s| s == 0 || s == self.cfg.system_id)
            && comp.is_none_or(|c| c == 0 || c == self.cfg.component_id)
    }

    /// Dispatches one valid message.
    fn handle(&mut self, header: MavHeader, msg: MavMessage) {
        *self
            .stats
            .messages_in
            .entry(msg.message_name().to_string())
            .or_default() += 1;
        self.stats.last_message_time_boot_ms = Some(self.now_ms);
        if !self.is_for_us(msg.target_system_id(), msg.target_component_id()) {
            self.stats.not_for_us += 1;
            return;
        }
        let peer = (header.system_id.min(255) as u8, header.component_id);
        if !matches!(msg, MavMessage::HEARTBEAT(_)) || self.last_peer == (0, 0) {
            self.last_peer = peer;
        }
        if let Some(t) = fsw_time_boot_ms(&msg) {
            self.stats.fsw_time_boot_ms = Some(self.stats.fsw_time_boot_ms.map_or(t, |m| m.max(t)));
        }
        match msg {
            MavMessage::SET_POSITION_TARGET_LOCAL_NED(d) => {
                let r = setpoint::decode_local(&d, self.telemetry.as_ref(), &self.cfg.limits);
                self.setpoint_result(r);
            }
            MavMessage::SET_POSITION_TARGET_GLOBAL_INT(d) => {
                let r = setpoint::decode_global(&d, self.telemetry.as_ref(), &self.cfg.limits);
                self.setpoint_result(r);
            }
            MavMessage::COMMAND_LONG(d) => {
                let args = CommandArgs {
                    command: d.command,
                    p: [d.param1, d.param2, d.param3, d.param4],
                    x: f64::from(d.param5),
                    y: f64::from(d.param6),
                    z: d.param7,
                    frame: None,
                };
                let result = self.command(&args);
                self.ack(d.command, result);
            }
            MavMessage::COMMAND_INT(d) => {
                let args = CommandArgs {
                    command: d.command,
                    p: [d.param1, d.param2, d.param3, d.param4],
                    x: f64::from(d.x) * 1e-7,
                    y: f64::from(d.y) * 1e-7,
                    z: d.z,
                    frame: Some(d.frame),
                };
                let result = self.command(&args);
                self.ack(d.command, result);
            }
            MavMessage::SET_MODE(d) => {
                if let Some(m) =
                    mode_from(u32::from(d.base_mode.bits()), d.custom_mode >> 16 & 0xFF)
                {
                    self.mode = m;
                    self.events.push(LinkEvent::Command(Command::SetMode(m)));
                }
            }
            MavMessage::TIMESYNC(d) => self.timesync(d),
            MavMessage::MISSION_REQUEST_LIST(_) => {
                let count = self.mission.len().min(u16::MAX as usize) as u16;
                self.send(MavMessage::MISSION_COUNT(MISSION_COUNT_DATA {
                    count,
                    target_system: peer.0,
                    target_component: peer.1,
                }));
            }
            MavMessage::MISSION_REQUEST_INT(MISSION_REQUEST_INT_DATA { seq, .. }) => {
                self.serve_item(seq, peer, false)
            }
            MavMessage::MISSION_REQUEST(MISSION_REQUEST_DATA { seq, .. }) => {
                self.serve_item(seq, peer, true)
            }
            MavMessage::MISSION_ACK(d) => {
                if self.upload.as_ref().is_some_and(|u| u.peer == peer) {
                    // The uploader cancelled.
                    self.upload = None;
                    self.stats.mission_upload_failures += 1;
                } else if d.mavtype == MavMissionResult::MAV_MISSION_ACCEPTED {
                    self.stats.mission_downloads += 1;
                }
            }
            MavMessage::MISSION_COUNT(d) => self.upload_start(d.count, peer),
            MavMessage::MISSION_ITEM_INT(d) => {
                let r = mission::from_item_int(&d);
                self.upload_item(d.seq, r, peer, false);
            }
            MavMessage::MISSION_ITEM(d) => {
                let r = mission::from_item_float(&d);
                self.upload_item(d.seq, r, peer, true);
            }
            MavMessage::MISSION_CLEAR_ALL(_) => {
                self.upload = None;
                self.mission_ack(peer, MavMissionResult::MAV_MISSION_ACCEPTED);
                self.events
                    .push(LinkEvent::Command(Command::MissionUploaded(Vec::new())));
            }
            MavMessage::MISSION_SET_CURRENT(d) if usize::from(d.seq) < self.mission.len() => {
                self.set_mission_current(d.seq);
                self.mission_current_changed = true;
                self.events
                    .push(LinkEvent::Command(Command::MissionSetCurrent {
                        seq: d.seq,
                    }));
            }
            MavMessage::MISSION_SET_CURRENT(_) => self.stats.mission_set_current_rejected += 1,
            _ => {}
        }
    }

    fn setpoint_result(&mut self, r: Result<Setpoint, String>) {
        match r {
            Ok(sp) => {
                self.stats.setpoints_accepted += 1;
                self.events.push(LinkEvent::Setpoint(sp));
            }
            Err(reason) => {
                self.stats.setpoints_rejected += 1;
                tracing::debug!(%reason, "setpoint rejected");
                self.stats.last_reject_reason = Some(reason);
            }
        }
    }

    fn timesync(&mut self, d: TIMESYNC_DATA) {
        if d.tc1 == 0 {
            // A request: answer with our (sim) time.
            let tc1 = i64::from(self.now_ms) * 1_000_000;
            self.send(MavMessage::TIMESYNC(TIMESYNC_DATA { tc1, ts1: d.ts1 }));
        } else if self.timesync_sent.contains(&d.ts1) {
            let ms = (d.ts1 / 1_000_000).clamp(0, i64::from(u32::MAX)) as u32;
            self.timesync_acked_ms = Some(self.timesync_acked_ms.map_or(ms, |m| m.max(ms)));
        } else {
            self.stats.timesync_unmatched += 1;
        }
    }

    /// Executes a command; the result goes into COMMAND_ACK.
    fn command(&mut self, a: &CommandArgs) -> MavResult {
        use MavResult::*;
        match a.command {
            MavCmd::MAV_CMD_DO_CHANGE_SPEED => {
                let kind = match a.p[0] {
                    0.0 => SpeedKind::Airspeed,
                    1.0 => SpeedKind::Groundspeed,
                    _ => return MAV_RESULT_DENIED,
                };
                let s = f64::from(a.p[1]);
                if s == -1.0 {
                    return MAV_RESULT_ACCEPTED; // "no change"
                }
                if !s.is_finite() || s <= 0.0 || s > self.cfg.limits.max_speed_mps {
                    return MAV_RESULT_DENIED;
                }
                self.events.push(LinkEvent::Command(Command::ChangeSpeed {
                    speed_mps: s,
                    kind,
                }));
                MAV_RESULT_ACCEPTED
            }
            MavCmd::MAV_CMD_DO_REPOSITION => self.reposition(a),
            MavCmd::MAV_CMD_DO_SET_MODE => {
                if !a.p[0].is_finite() || !a.p[1].is_finite() {
                    return MAV_RESULT_DENIED;
                }
                match mode_from(a.p[0] as u32, a.p[1] as u32) {
                    Some(m) => {
                        self.mode = m;
                        self.events.push(LinkEvent::Command(Command::SetMode(m)));
                        MAV_RESULT_ACCEPTED
                    }
                    None => MAV_RESULT_DENIED,
                }
            }
            MavCmd::MAV_CMD_MISSION_START => {
                let first = if a.p[0].is_finite() && a.p[0] >= 0.0 {
                    a.p[0] as u16
                } else {
                    0
                };
                if usize::from(first) >= self.mission.len() {
                    return MAV_RESULT_DENIED;
                }
                self.mode = FlightMode::Auto;
                self.set_mission_current(first);
                self.events.push(LinkEvent::Command(Command::MissionStart {
                    first_seq: first,
                }));
                MAV_RESULT_ACCEPTED
            }
            MavCmd::MAV_CMD_DO_SET_MISSION_CURRENT => {
                let seq = a.p[0];
                if !seq.is_finite() || seq < 0.0 || seq as usize >= self.mission.len() {
                    return MAV_RESULT_DENIED;
                }
                self.set_mission_current(seq as u16);
                self.mission_current_changed = true;
                self.events
                    .push(LinkEvent::Command(Command::MissionSetCurrent {
                        seq: seq as u16,
                    }));
                MAV_RESULT_ACCEPTED
            }
            MavCmd::MAV_CMD_SET_MESSAGE_INTERVAL => {
                let (id, iv) = (a.p[0], a.p[1]);
                if !id.is_finite() || !iv.is_finite() || id < 0.0 {
                    return MAV_RESULT_DENIED;
                }
                let Some(stream) = Stream::from_message_id(id as u32) else {
                    return MAV_RESULT_DENIED;
                };
                let i = stream as usize;
                self.schedules[i].interval_us = if iv == -1.0 {
                    None
                } else if iv == 0.0 {
                    interval_of(stream.default_hz(&self.cfg.rates))
                } else if iv > 0.0 {
                    Some(iv as u64)
                } else {
                    return MAV_RESULT_DENIED;
                };
                // Start the new rhythm at the next tick.
                self.schedules[i].next_due_us = 0;
                MAV_RESULT_ACCEPTED
            }
            MavCmd::MAV_CMD_GET_MESSAGE_INTERVAL => {
                let id = a.p[0];
                let Some(stream) = (id.is_finite() && id >= 0.0)
                    .then(|| Stream::from_message_id(id as u32))
                    .flatten()
                else {
                    return MAV_RESULT_DENIED;
                };
                let interval_us = self.schedules[stream as usize]
                    .interval_us
                    .map_or(-1, |v| v.min(i32::MAX as u64) as i32);
                self.send(MavMessage::MESSAGE_INTERVAL(MESSAGE_INTERVAL_DATA {
                    interval_us,
                    message_id: id as u16,
                }));
                MAV_RESULT_ACCEPTED
            }
            MavCmd::MAV_CMD_REQUEST_MESSAGE => {
                let id = a.p[0];
                if !id.is_finite() || id < 0.0 {
                    return MAV_RESULT_DENIED;
                }
                let id = id as u32;
                if Stream::from_message_id(id).is_none() && id != AUTOPILOT_VERSION_DATA::ID {
                    return MAV_RESULT_DENIED;
                }
                self.requested.push(id);
                MAV_RESULT_ACCEPTED
            }
            MavCmd::MAV_CMD_REQUEST_AUTOPILOT_CAPABILITIES => {
                self.requested.push(AUTOPILOT_VERSION_DATA::ID);
                MAV_RESULT_ACCEPTED
            }
            _ => MAV_RESULT_UNSUPPORTED,
        }
    }

    fn reposition(&mut self, a: &CommandArgs) -> MavResult {
        use MavResult::*;
        if !a.x.is_finite() || !a.y.is_finite() || a.x.abs() > 90.0 || a.y.abs() > 180.0 {
            return MAV_RESULT_DENIED;
        }
        let home = self.telemetry.map(|t| t.alt_msl_m - t.rel_alt_m);
        let z = f64::from(a.z);
        let alt_msl_m = if !z.is_finite() {
            match self.telemetry {
                Some(t) => t.alt_msl_m,
                None => return MAV_RESULT_DENIED,
            }
        } else {
            match a.frame {
                None | Some(MavFrame::MAV_FRAME_GLOBAL) | Some(MavFrame::MAV_FRAME_GLOBAL_INT) => z,
                Some(MavFrame::MAV_FRAME_GLOBAL_RELATIVE_ALT)
                | Some(MavFrame::MAV_FRAME_GLOBAL_RELATIVE_ALT_INT) => match home {
                    Some(h) => z + h,
                    None => return MAV_RESULT_DENIED,
                },
                Some(_) => return MAV_RESULT_DENIED,
            }
        };
        let gs = f64::from(a.p[0]);
        let ground_speed_mps = (gs.is_finite() && gs > 0.0).then_some(gs);
        if ground_speed_mps.is_some_and(|g| g > self.cfg.limits.max_speed_mps) {
            return MAV_RESULT_DENIED;
        }
        let yaw = f64::from(a.p[3]);
        let yaw_rad = yaw.is_finite().then_some(yaw);
        self.events.push(LinkEvent::Command(Command::Reposition {
            lat_deg: a.x,
            lon_deg: a.y,
            alt_msl_m,
            ground_speed_mps,
            yaw_rad,
        }));
        MAV_RESULT_ACCEPTED
    }

    fn ack(&mut self, command: MavCmd, result: MavResult) {
        *self
            .stats
            .command_results
            .entry(format!("{result:?}"))
            .or_default() += 1;
        self.send(MavMessage::COMMAND_ACK(COMMAND_ACK_DATA {
            command,
            result,
        }));
    }

    fn mission_ack(&mut self, peer: (u8, u8), result: MavMissionResult) {
        self.send(MavMessage::MISSION_ACK(MISSION_ACK_DATA {
            target_system: peer.0,
            target_component: peer.1,
            mavtype: result,
        }));
    }

    fn serve_item(&mut self, seq: u16, peer: (u8, u8), legacy: bool) {
        let current = seq == self.mission_current;
        let msg = self.mission.get(usize::from(seq)).map(|it| {
            if legacy {
                it.to_item_float(current, peer)
            } else {
                it.to_item_int(current, peer)
            }
        });
        match msg {
            Some(m) => self.send(m),
            None => self.mission_ack(peer, MavMissionResult::MAV_MISSION_INVALID_SEQUENCE),
        }
    }

    fn upload_start(&mut self, count: u16, peer: (u8, u8)) {
        if count == 0 {
            self.upload = None;
            self.stats.mission_uploads += 1;
            self.mission_ack(peer, MavMissionResult::MAV_MISSION_ACCEPTED);
            self.events
                .push(LinkEvent::Command(Command::MissionUploaded(Vec::new())));
            return;
        }
        // A new MISSION_COUNT restarts any upload in progress (the uploader retried).
        self.upload = Some(Upload {
            peer,
            count,
            items: Vec::with_capacity(usize::from(count)),
            last_request_ms: self.now_ms,
            retries: 0,
            legacy: false,
        });
        self.request_next();
    }

    fn request_next(&mut self) {
        let Some(u) = self.upload.as_mut() else {
            return;
        };
        u.last_request_ms = self.now_ms;
        let (seq, peer, legacy) = (u.next(), u.peer, u.legacy);
        let msg = if legacy {
            MavMessage::MISSION_REQUEST(MISSION_REQUEST_DATA {
                seq,
                target_system: peer.0,
                target_component: peer.1,
            })
        } else {
            MavMessage::MISSION_REQUEST_INT(MISSION_REQUEST_INT_DATA {
                seq,
                target_system: peer.0,
                target_component: peer.1,
            })
        };
        self.send(msg);
    }

    fn upload_item(
        &mut self,
        seq: u16,
        item: Result<MissionItem, MavMissionResult>,
        peer: (u8, u8),
        legacy: bool,
    ) {
        let Some(u) = self.upload.as_mut() else {
            return;
        };
        if u.peer != peer {
            return;
        }
        if seq != u.next() {
            // Duplicate or skipped: ask again for the one we need.
            self.request_next();
            return;
        }
        match item {
            Ok(it) => {
                u.items.push(it);
                u.retries = 0;
                u.legacy = legacy;
                if u.next() >= u.count {
                    let items = std::mem::take(&mut u.items);
                    self.upload = None;
                    self.stats.mission_uploads += 1;
                    self.mission_ack(peer, MavMissionResult::MAV_MISSION_ACCEPTED);
                    self.events
                        .push(LinkEvent::Command(Command::MissionUploaded(items)));
                } else {
                    self.request_next();
                }
            }
            Err(code) => {
                self.upload = None;
                self.stats.mission_upload_failures += 1;
                self.mission_ack(peer, code);
            }
        }
    }

    fn upload_timeouts(&mut self) {
        let Some(u) = self.upload.as_mut() else {
            return;
        };
        if self.now_ms.saturating_sub(u.last_request_ms) < UPLOAD_RETRY_MS {
            return;
        }
        u.retries += 1;
        if u.retries > UPLOAD_MAX_RETRIES {
            let peer = u.peer;
            self.upload = None;
            self.stats.mission_upload_failures += 1;
            self.mission_ack(peer, MavMissionResult::MAV_MISSION_OPERATION_CANCELLED);
        } else {
            self.request_next();
        }
    }

    fn send_by_id(&mut self, id: u32) {
        if id == AUTOPILOT_VERSION_DATA::ID {
            let caps = MavProtocolCapability::MAV_PROTOCOL_CAPABILITY_MISSION_INT
                | MavProtocolCapability::MAV_PROTOCOL_CAPABILITY_COMMAND_INT
                | MavProtocolCapability::MAV_PROTOCOL_CAPABILITY_SET_POSITION_TARGET_LOCAL_NED
                | MavProtocolCapability::MAV_PROTOCOL_CAPABILITY_SET_POSITION_TARGET_GLOBAL_INT
                | MavProtocolCapability::MAV_PROTOCOL_CAPABILITY_MAVLINK2;
            self.send(MavMessage::AUTOPILOT_VERSION(AUTOPILOT_VERSION_DATA {
                capabilities: caps,
                ..Default::default()
            }));
        } else if let (Some(s), Some(t)) = (Stream::from_message_id(id), self.telemetry) {
            self.send_stream(s, &t);
        }
    }

    fn send_stream(&mut self, stream: Stream, t: &VehicleTelemetry) {
        let f = |v: f64| v as f32;
        let msg = match stream {
            Stream::Heartbeat => {
                let (flags, custom) = match self.mode {
                    FlightMode::Auto => (
                        MavModeFlag::MAV_MODE_FLAG_AUTO_ENABLED
                            | MavModeFlag::MAV_MODE_FLAG_GUIDED_ENABLED,
                        PX4_MAIN_AUTO << 16 | PX4_SUB_MISSION << 24,
                    ),
                    FlightMode::Offboard => (
                        MavModeFlag::MAV_MODE_FLAG_GUIDED_ENABLED,
                        PX4_MAIN_OFFBOARD << 16,
                    ),
                };
                MavMessage::HEARTBEAT(HEARTBEAT_DATA {
                    custom_mode: custom,
                    mavtype: MavType::MAV_TYPE_FIXED_WING,
                    autopilot: MavAutopilot::MAV_AUTOPILOT_GENERIC,
                    base_mode: flags
                        | MavModeFlag::MAV_MODE_FLAG_CUSTOM_MODE_ENABLED
                        | MavModeFlag::MAV_MODE_FLAG_SAFETY_ARMED
                        | MavModeFlag::MAV_MODE_FLAG_STABILIZE_ENABLED,
                    system_status: MavState::MAV_STATE_ACTIVE,
                    mavlink_version: 3,
                })
            }
            Stream::SystemTime => MavMessage::SYSTEM_TIME(SYSTEM_TIME_DATA {
                time_unix_usec: t.time_unix_usec,
                time_boot_ms: t.time_boot_ms,
            }),
            Stream::Attitude => MavMessage::ATTITUDE(ATTITUDE_DATA {
                time_boot_ms: t.time_boot_ms,
                roll: f(t.roll_rad),
                pitch: f(t.pitch_rad),
                yaw: f(t.yaw_rad),
                rollspeed: f(t.rollspeed),
                pitchspeed: f(t.pitchspeed),
                yawspeed: f(t.yawspeed),
            }),
            Stream::LocalPosition => MavMessage::LOCAL_POSITION_NED(LOCAL_POSITION_NED_DATA {
                time_boot_ms: t.time_boot_ms,
                x: f(t.position_ned[0]),
                y: f(t.position_ned[1]),
                z: f(t.position_ned[2]),
                vx: f(t.velocity_ned[0]),
                vy: f(t.velocity_ned[1]),
                vz: f(t.velocity_ned[2]),
            }),
            Stream::GlobalPosition => {
                let cm = |v: f64| {
                    (v * 100.0)
                        .round()
                        .clamp(f64::from(i16::MIN), f64::from(i16::MAX)) as i16
                };
                let e7 = |v: f64, lim: f64| (v * 1e7).round().clamp(-lim * 1e7, lim * 1e7) as i32;
                let mm = |v: f64| {
                    (v * 1000.0)
                        .round()
                        .clamp(f64::from(i32::MIN), f64::from(i32::MAX)) as i32
                };
                MavMessage::GLOBAL_POSITION_INT(GLOBAL_POSITION_INT_DATA {
                    time_boot_ms: t.time_boot_ms,
                    lat: e7(t.lat_deg, 90.0),
                    lon: e7(t.lon_deg, 180.0),
                    alt: mm(t.alt_msl_m),
                    relative_alt: mm(t.rel_alt_m),
                    vx: cm(t.velocity_ned[0]),
                    vy: cm(t.velocity_ned[1]),
                    vz: cm(t.velocity_ned[2]),
                    hdg: if t.heading_deg.is_finite() {
                        ((t.heading_deg.rem_euclid(360.0) * 100.0).round() as u16) % 36000
                    } else {
                        u16::MAX
                    },
                })
            }
            Stream::VfrHud => MavMessage::VFR_HUD(VFR_HUD_DATA {
                airspeed: f(t.airspeed_mps),
                groundspeed: f(t.groundspeed_mps),
                alt: f(t.alt_msl_m),
                climb: f(t.climb_mps),
                heading: if t.heading_deg.is_finite() {
                    (t.heading_deg.rem_euclid(360.0).round() as i16) % 360
                } else {
                    0
                },
                throttle: 0,
            }),
            Stream::MissionCurrent => {
                if self.mission.is_empty() {
                    return;
                }
                MavMessage::MISSION_CURRENT(MISSION_CURRENT_DATA {
                    seq: self.mission_current,
                })
            }
            Stream::Timesync => {
                self.send_timesync_request();
                return;
            }
        };
        self.send(msg);
    }

    fn next_header(&mut self) -> MavHeader {
        let h = MavHeader {
            system_id: u32::from(self.cfg.system_id),
            component_id: self.cfg.component_id,
            sequence: self.sequence,
        };
        self.sequence = self.sequence.wrapping_add(1);
        h
    }

    fn send(&mut self, msg: MavMessage) {
        let header = self.next_header();
        let frame = codec::encode_v2(header, &msg);
        let decoded = if self.cfg.raw_log {
            format!("{msg:?}")
        } else {
            String::new()
        };
        self.put_out(&frame, msg.message_name(), decoded);
    }

    fn put_out(&mut self, frame: &[u8], name: &'static str, decoded: String) {
        if let Some(frames) = self.batch.as_mut() {
            frames.push((frame.to_vec(), name));
        } else {
            let outcome = self.transport.send(frame);
            self.count_sent(&outcome, name);
        }
        if self.cfg.raw_log {
            self.raw.push(RawRecord {
                direction: Direction::ToFsw,
                time_boot_ms: self.now_ms,
                bytes: frame.to_vec(),
                name: name.to_string(),
                decoded,
            });
        }
    }
}

/// Mode from a base mode and PX4 custom main mode (as in DO_SET_MODE param1/param2).
fn mode_from(base: u32, custom_main: u32) -> Option<FlightMode> {
    let custom_enabled =
        base & u32::from(MavModeFlag::MAV_MODE_FLAG_CUSTOM_MODE_ENABLED.bits()) != 0;
    if custom_enabled {
        return match custom_main {
            PX4_MAIN_AUTO => Some(FlightMode::Auto),
            PX4_MAIN_OFFBOARD => Some(FlightMode::Offboard),
            _ => None,
        };
    }
    if base & u32::from(MavModeFlag::MAV_MODE_FLAG_AUTO_ENABLED.bits()) != 0 {
        Some(FlightMode::Auto)
    } else if base & u32::from(MavModeFlag::MAV_MODE_FLAG_GUIDED_ENABLED.bits()) != 0 {
        Some(FlightMode::Offboard)
    } else {
        None
    }
}

/// The `time_boot_ms` a message from the flight software carries, if any.
fn fsw_time_boot_ms(msg: &MavMessage) -> Option<u32> {
    match msg {
        MavMessage::SET_POSITION_TARGET_LOCAL_NED(d) => Some(d.time_boot_ms),
        MavMessage::SET_POSITION_TARGET_GLOBAL_INT(d) => Some(d.time_boot_ms),
        MavMessage::SET_ATTITUDE_TARGET(d) => Some(d.time_boot_ms),
        MavMessage::SYSTEM_TIME(d) => Some(d.time_boot_ms),
        MavMessage::NAMED_VALUE_FLOAT(d) => Some(d.time_boot_ms),
        MavMessage::NAMED_VALUE_INT(d) => Some(d.time_boot_ms),
        MavMessage::DEBUG(d) => Some(d.time_boot_ms),
        MavMessage::POSITION_TARGET_LOCAL_NED(d) => Some(d.time_boot_ms),
        MavMessage::POSITION_TARGET_GLOBAL_INT(d) => Some(d.time_boot_ms),
        _ => None,
    }
}
