//! The bench's MAVLink 2 vehicle link: the bench plays autopilot and airframe
//! to unmodified flight software. It streams the vehicle's state, serves the
//! mission, accepts setpoints and commands, and answers TIMESYNC — all driven
//! by [`VehicleLink::tick`] at sim time (it never reads a clock) and
//! [`VehicleLink::poll`] (never blocks unless asked to wait).
//!
//! Types here are link-side only; the closed-loop runner maps them to the
//! airframe in a few lines. See `docs/vehicle-link.md`.
//!
//! This file holds [`VehicleLink`], its public API and the wiring; each job
//! has its own module, all of them `impl VehicleLink` blocks over the state
//! below:
//!
//! | module | owns |
//! | --- | --- |
//! | `streams` | the stream scheduler: which telemetry message goes when |
//! | `outbox` | how frames leave: sequence numbers, the tick's batch, send counters |
//! | `inbound` | framing received bytes, rejects, dispatch of valid messages |
//! | `command` | COMMAND_LONG/INT and SET_MODE execution and COMMAND_ACK |
//! | `mission_server` | mission download, upload (retries, timeouts), current item |
//! | `timesync` | TIMESYNC answers and matching replies to our requests |
//! | `statustext` | STATUSTEXT out: chunking and the per-kind rate limit |
//! | `params` | the parameter protocol over the typed [`VehicleParams`] |
//! | `health` | SYS_STATUS, GPS_RAW_INT, HOME_POSITION, EXTENDED_SYS_STATE, AUTOPILOT_VERSION, PING |
//! | `ftp` | MAVLink FTP, refused with NAKs the clients fall back on |
//! | `telemetry`, `mode`, `mission`, `setpoint` | the message contents each job sends or decodes |
//! | `signing` | MAVLink 2 signing: the key, signing what leaves, verifying what arrives |
//! | `address`, `transport`, `codec` | where bytes go and how frames are cut |

// Deprecated messages and frames (MISSION_ITEM, MISSION_REQUEST, SET_MODE,
// MAV_FRAME_GLOBAL_INT, …) are handled on purpose: flight software in the
// field still sends them, and the bench must not be stricter than PX4.
#![allow(deprecated)]

mod acks;
mod address;
mod codec;
mod command;
mod config;
mod error;
mod ftp;
mod health;
mod inbound;
mod mission;
mod mission_server;
mod mode;
mod outbox;
mod params;
mod peer;
mod personality;
mod setpoint;
mod signing;
mod stats;
mod statustext;
mod streams;
mod telemetry;
mod timesync;
mod transport;

use std::time::Duration;

use mavlink::dialects::common::{MISSION_ITEM_REACHED_DATA, MavMessage};
use serde::Serialize;

pub use crate::wire::Direction;

pub use acks::UntrustedAck;
pub use address::{DEFAULT_ADDRESS, LinkAddress, peer_address};
pub use command::{Command, SpeedKind};
pub use config::{LinkConfig, StreamRates};
pub use error::LinkError;
pub use health::{GNSS_HEALTHY_EPH_M, GnssAccuracy, capabilities};
pub use mission::{MAV_CMD_NAV_WAYPOINT, MissionFrame, MissionItem};
pub use mode::{FlightMode, mode_name};
pub use params::{
    PARAM_SLICE, ParamChange, VehicleParam, VehicleParams, decode_value, encode_value, param_name,
};
pub use peer::{PeerChange, PeerReport, Stranger};
pub use personality::Autopilot;
pub use setpoint::{AttitudeTarget, Setpoint, SetpointFrame, SetpointLimits};
pub use signing::{KeyFileError, SigningKey, SigningStats};
pub use stats::{
    LinkStats, RAW_BEFORE_START_CAP_BYTES, RAW_HELD_CAP_BYTES, RAW_REJECTED_CAP_BYTES, RawRecord,
};
pub use statustext::STATUSTEXT_INTERVAL_MS;
pub use telemetry::VehicleTelemetry;

use acks::SentStamps;
use health::Home;
use mission_server::Upload;
use outbox::Batch;
use params::ParamState;
use peer::PeerLock;
use signing::Signer;
use streams::Scheduler;
use timesync::Timesync;
use transport::Transport;

/// The link id in the signature block of the frames the bench signs.
const SIGNING_LINK_ID: u8 = 0;

/// What [`VehicleLink::poll`] returns.
#[derive(Debug, Clone, PartialEq, Serialize)]
#[non_exhaustive]
pub enum LinkEvent {
    /// An accepted setpoint.
    Setpoint(Setpoint),
    /// An accepted SET_ATTITUDE_TARGET.
    AttitudeTarget(AttitudeTarget),
    /// An accepted command.
    Command(Command),
    /// A parameter the flight software set to a new value (PARAM_SET).
    ParamChanged(ParamChange),
}

/// The vehicle link. See the module docs.
pub struct VehicleLink {
    transport: Transport,
    address: LinkAddress,
    cfg: LinkConfig,
    /// Sim time of the last tick, ms: the clock of every reply and timeout.
    now_ms: u32,
    /// The last tick's state (for requested messages and relative commands).
    telemetry: Option<VehicleTelemetry>,
    /// Reported in HEARTBEAT; set by the runner and by mode commands.
    mode: FlightMode,
    // streams
    scheduler: Scheduler,
    // outbox
    sequence: u8,
    /// While a tick sends its streams: the frames it collects, sent together at the end.
    batch: Option<Batch>,
    // inbound
    /// Bytes of a stream transport not yet forming a whole frame.
    rx_stream: Vec<u8>,
    /// Scratch for one read from the transport (a whole datagram fits).
    rx_buf: Box<[u8]>,
    events: Vec<LinkEvent>,
    last_peer: (u8, u8),
    // peer
    /// Whose input is parsed and where replies go (`peer`).
    peers: PeerLock,
    /// tcpin: the client just refused; its bytes already read are a stranger's.
    tcp_refusing: Option<std::net::SocketAddr>,
    // mission_server
    mission: Vec<MissionItem>,
    mission_current: u16,
    mission_current_changed: bool,
    upload: Option<Upload>,
    // timesync
    timesync: Timesync,
    // acks
    /// Stamps of the states sent: what a trusted acknowledgement may carry.
    sent_stamps: SentStamps,
    // params, health
    params: ParamState,
    /// Where the vehicle was at the first tick.
    home: Option<Home>,
    gnss: GnssAccuracy,
    // evidence
    stats: LinkStats,
    raw: Vec<RawRecord>,
    /// What the raw log may still hold (`stats`: caps against floods).
    raw_budget: stats::RawBudget,
    // statustext
    texts: statustext::TextLimiter,
    // setpoint / command: when the last setpoint was accepted, and how long a stream lives
    last_setpoint_ms: Option<u32>,
    offboard_timeout_ms: u32,
    // mission_server: ArduPilot's item 0
    mission_home: Option<MissionItem>,
    // signing
    /// With a key: signs what we send, verifies what the peer sends (`signing`).
    signer: Option<Signer>,
}

impl VehicleLink {
    /// Opens the link at `cfg.address`.
    pub fn open(cfg: LinkConfig) -> Result<Self, LinkError> {
        let addr = LinkAddress::parse(&cfg.address)?;
        let (transport, address) = Transport::open(&addr)?;
        let peers = transport
            .fixed_peer()
            .map_or_else(PeerLock::default, |d| PeerLock::fixed(d, "udp"));
        let signer = cfg
            .signing_key
            .clone()
            .map(|k| Signer::new(k, SIGNING_LINK_ID));
        let stats = LinkStats {
            signing: SigningStats {
                key_fingerprint: signer.as_ref().map(|s| s.key().fingerprint()),
                ..SigningStats::default()
            },
            ..LinkStats::default()
        };
        Ok(VehicleLink {
            signer,
            peers,
            tcp_refusing: None,
            transport,
            address,
            scheduler: Scheduler::new(&cfg.rates),
            params: ParamState::new(cfg.params),
            home: None,
            gnss: GnssAccuracy::default(),
            cfg,
            now_ms: 0,
            telemetry: None,
            mode: FlightMode::Auto,
            sequence: 0,
            batch: None,
            rx_stream: Vec::new(),
            rx_buf: vec![0; 65536].into_boxed_slice(),
            events: Vec::new(),
            last_peer: (0, 0),
            mission: Vec::new(),
            mission_current: 0,
            mission_current_changed: false,
            upload: None,
            timesync: Timesync::default(),
            sent_stamps: SentStamps::default(),
            stats,
            raw: Vec::new(),
            texts: statustext::TextLimiter::default(),
            last_setpoint_ms: None,
            offboard_timeout_ms: 1000,
            mission_home: None,
            raw_budget: stats::RawBudget::default(),
        }
        .with_peer_report_synced())
    }

    fn with_peer_report_synced(mut self) -> Self {
        self.sync_peer_report();
        self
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

    /// Who talked to the link: the flight software's peer and the strangers (also in
    /// [`LinkStats::peer`]).
    pub fn peer_report(&self) -> &PeerReport {
        &self.stats.peer
    }

    /// The flight software's process: a socket of it (or of a descendant) may become
    /// the peer again when the flight software reopens its socket (`link/peer.rs`).
    /// Without it, a UDP peer is kept for the whole run.
    pub fn set_peer_owner(&mut self, pid: u32) {
        self.peers.set_owner(pid);
    }

    /// The mode reported in HEARTBEAT.
    pub fn mode(&self) -> FlightMode {
        self.mode
    }

    /// Sets the mode reported in HEARTBEAT (the runner's offboard policy decides it).
    pub fn set_mode(&mut self, mode: FlightMode) {
        self.mode = mode;
    }

    /// How long after the last accepted setpoint OFFBOARD may still be entered, ms of
    /// sim time (PX4's `COM_OF_LOSS_T`; the rig sets its offboard timeout here).
    pub fn set_offboard_timeout_ms(&mut self, ms: u32) {
        self.offboard_timeout_ms = ms;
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
        let seq = seq.saturating_add(self.wire_offset());
        self.send(MavMessage::MISSION_ITEM_REACHED(
            MISSION_ITEM_REACHED_DATA { seq },
        ));
    }

    /// Takes the raw log recorded since the last call (empty unless `raw_log`).
    pub fn drain_raw_log(&mut self) -> Vec<RawRecord> {
        self.raw_drained();
        std::mem::take(&mut self.raw)
    }

    /// Copies the peer lock's report into the stats when it changed.
    fn sync_peer_report(&mut self) {
        if self.peers.take_dirty() {
            self.stats.peer.clone_from(&self.peers.report);
        }
    }

    /// Lockstep rule: the flight software has answered the state stamped
    /// `state_time_boot_ms` — it sent a message carrying a trusted `time_boot_ms ≥`
    /// that time (one the link sent, see `acks`), or answered one of our TIMESYNC
    /// requests stamped at or after it.
    pub fn fsw_acknowledged(&self, state_time_boot_ms: u32) -> bool {
        self.stats
            .fsw_time_boot_ms
            .is_some_and(|t| t >= state_time_boot_ms)
            || self.timesync.acknowledged(state_time_boot_ms)
    }

    /// Sends HEARTBEAT now, outside the streams (the loop is waiting: the connect
    /// phase, a lockstep wait): a client's heartbeat watchdog runs on its wall clock,
    /// and a client that only listens must find the vehicle.
    pub fn send_heartbeat_now(&mut self) {
        self.send(mode::heartbeat(self.cfg.autopilot, self.mode));
        self.transport.flush();
    }

    /// Sends a TIMESYNC request stamped with the current sim time (lockstep helper).
    pub fn send_timesync_request(&mut self) {
        self.timesync_request();
    }

    /// Advances the link to the telemetry's sim time and sends whatever streams are due.
    ///
    /// A tick's messages leave together (one UDP datagram up to
    /// `BATCH_DATAGRAM_BYTES`, one write on a stream), so a flight software never sees
    /// half a state: the attitude of time t with the position of the tick before.
    pub fn tick(&mut self, telemetry: &VehicleTelemetry) {
        self.batch = Some(Vec::new());
        self.now_ms = telemetry.time_boot_ms;
        self.telemetry = Some(*telemetry);
        self.sent_stamps.sent(telemetry.time_boot_ms);
        self.send_due_streams(telemetry);
        self.send_requested();
        self.upload_timeouts();
        self.flush_batch();
        self.transport.flush();
    }

    /// Reads everything available without blocking and returns the accepted events.
    pub fn poll(&mut self) -> Vec<LinkEvent> {
        self.poll_timeout(Duration::ZERO)
    }

    /// Like [`Self::poll`], but waits up to `timeout` for the first bytes when none are pending.
    pub fn poll_timeout(&mut self, timeout: Duration) -> Vec<LinkEvent> {
        let mut chunks = Vec::new();
        self.transport.read_available(&mut self.rx_buf, &mut chunks);
        if chunks.is_empty() && !timeout.is_zero() {
            self.transport.wait_readable(timeout);
            self.transport.read_available(&mut self.rx_buf, &mut chunks);
        }
        for chunk in chunks {
            self.receive(chunk);
        }
        self.sync_peer_report();
        self.send_param_slice();
        self.transport.flush();
        std::mem::take(&mut self.events)
    }

    /// Handles `bytes` as if just received — one datagram, or the next piece of a
    /// byte stream — exactly as [`Self::poll`] does, and returns the accepted
    /// events. For fuzzing (`fuzz/`) and socket-free tests.
    pub fn ingest(&mut self, bytes: &[u8], datagram: bool) -> Vec<LinkEvent> {
        self.receive_bytes(bytes, datagram);
        self.send_param_slice();
        self.transport.flush();
        std::mem::take(&mut self.events)
    }
}
