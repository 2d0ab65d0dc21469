//! The flight software's MAVLink 2 side: its own non-blocking transports
//! (`udpin:`, `udpout:`, `tcpin:`, `tcpout:`), a tolerant framer (v1 and v2,
//! CRC-checked, garbage counted), HEARTBEAT as an obstacle-avoidance
//! companion (component 196), the mission download
//! (REQUEST_LIST → COUNT → REQUEST_INT → ITEM_INT → ACK) and the state
//! messages turned into [`VehicleState`] samples.

use std::io::{ErrorKind, Read, Write};
use std::net::{SocketAddr, TcpListener, TcpStream, ToSocketAddrs, UdpSocket};

use mavlink::dialects::common::{
    HEARTBEAT_DATA, MISSION_ACK_DATA, MISSION_REQUEST_INT_DATA, MISSION_REQUEST_LIST_DATA,
    MavAutopilot, MavFrame, MavMessage, MavMissionResult, MavModeFlag, MavState, MavType,
    PositionTargetTypemask, SET_POSITION_TARGET_LOCAL_NED_DATA, SYSTEM_TIME_DATA,
};
use mavlink::{MavHeader, MavlinkVersion, Message};
use serde::Serialize;

/// Our system id (a companion computer on the vehicle's system).
pub const SYSTEM_ID: u8 = 1;
/// MAV_COMP_ID_OBSTACLE_AVOIDANCE.
pub const COMPONENT_ID: u8 = 196;
/// type_mask: velocity + yaw rate (ignore position, acceleration, force, yaw).
pub const MASK_VELOCITY_YAW_RATE: u16 = 1479;
/// type_mask: yaw rate only.
pub const MASK_YAW_RATE: u16 = 1535;

/// Errors of the MAVLink client.
#[derive(Debug, thiserror::Error)]
pub enum MavError {
    /// The address string is not `udpin:`, `udpout:`, `tcpin:` or `tcpout:` host:port.
    #[error("mavlink address `{0}`: expected udpin:|udpout:|tcpin:|tcpout: followed by host:port")]
    BadAddress(String),
    /// A socket could not be opened.
    #[error("mavlink {addr}")]
    Io {
        /// The address.
        addr: String,
        /// The OS error.
        source: std::io::Error,
    },
}

/// Framing and traffic counters.
#[derive(Debug, Clone, Default, Serialize)]
pub struct MavStats {
    /// Messages decoded.
    pub messages_in: u64,
    /// Messages sent.
    pub messages_out: u64,
    /// Bytes outside frames.
    pub garbage_bytes: u64,
    /// Frames with a wrong CRC.
    pub bad_crc: u64,
    /// Frames of ids the common dialect does not know.
    pub unknown_ids: u64,
    /// CRC-valid frames whose payload did not decode.
    pub malformed: u64,
    /// Send failures (no peer yet, socket errors).
    pub send_errors: u64,
    /// UDP datagrams from a source that is not the bench (never parsed).
    pub stranger_datagrams: u64,
    /// The first such source, if any.
    pub first_stranger: Option<String>,
}

enum Transport {
    /// Bound socket; `peer` is the bench: fixed (and the socket `connect`ed, so the
    /// kernel drops anyone else's datagrams) for udpout, the first source of a valid
    /// frame for udpin. Nobody else's datagrams are parsed.
    Udp {
        sock: UdpSocket,
        peer: Option<SocketAddr>,
        fixed: bool,
    },
    /// Client side: connect (retried).
    TcpOut {
        addr: SocketAddr,
        stream: Option<TcpStream>,
    },
    /// Server side: one client.
    TcpIn {
        listener: TcpListener,
        stream: Option<TcpStream>,
    },
}

/// The local address that routes to `peer`: loopback for a bench on this host;
/// otherwise the address the kernel would send from (a connected probe socket's).
fn route_to(peer: SocketAddr) -> std::io::Result<std::net::IpAddr> {
    use std::net::{IpAddr, Ipv4Addr, Ipv6Addr};
    let ip = peer.ip();
    if ip.is_loopback() {
        return Ok(ip);
    }
    if ip.is_unspecified() {
        // Sending to 0.0.0.0 reaches this host: over loopback.
        return Ok(if ip.is_ipv4() {
            IpAddr::V4(Ipv4Addr::LOCALHOST)
        } else {
            IpAddr::V6(Ipv6Addr::LOCALHOST)
        });
    }
    let any: SocketAddr = if ip.is_ipv4() {
        (Ipv4Addr::UNSPECIFIED, 0).into()
    } else {
        (Ipv6Addr::UNSPECIFIED, 0).into()
    };
    let probe = UdpSocket::bind(any)?;
    probe.connect(peer)?;
    Ok(probe.local_addr()?.ip())
}

/// Whether a datagram holds at least one CRC-valid frame (what makes its source the
/// bench on udpin).
fn holds_message(d: &[u8]) -> bool {
    let mut pos = 0;
    while pos < d.len() {
        match scan(d.get(pos..).unwrap_or(&[])) {
            Scan::Message(..) | Scan::Malformed(_) => return true,
            Scan::NeedMore => return false,
            Scan::Garbage(n) | Scan::Unknown(n) => pos += n.max(1),
            Scan::BadCrc => pos += 1,
        }
    }
    false
}

fn resolve(addr: &str, hostport: &str) -> Result<SocketAddr, MavError> {
    hostport
        .to_socket_addrs()
        .ok()
        .and_then(|mut a| a.next())
        .ok_or_else(|| MavError::BadAddress(addr.to_string()))
}

/// The vehicle's state at one instant, from the state messages.
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize)]
pub struct VehicleState {
    /// Sim (boot) time, ms.
    pub time_boot_ms: u32,
    /// NED position, m.
    pub position: [f64; 3],
    /// NED velocity, m/s.
    pub velocity: [f64; 3],
    /// Roll, pitch, yaw, rad.
    pub attitude: [f64; 3],
}

/// Geodetic reference of the local frame, derived from matching
/// GLOBAL_POSITION_INT and LOCAL_POSITION_NED samples.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct GeoRef {
    /// Latitude of the local origin, degrees.
    pub lat0_deg: f64,
    /// Longitude of the local origin, degrees.
    pub lon0_deg: f64,
    /// MSL altitude of the local origin, m.
    pub alt0_m: f64,
    /// Home altitude MSL (alt − relative alt), m.
    pub home_alt_m: f64,
}

const WGS84_A: f64 = 6_378_137.0;
const WGS84_E2: f64 = 6.694_379_990_14e-3;

/// Meridian and prime-vertical radii of curvature at a latitude (WGS-84).
fn radii(lat_rad: f64) -> (f64, f64) {
    let s = lat_rad.sin();
    let w = (1.0 - WGS84_E2 * s * s).sqrt();
    (WGS84_A * (1.0 - WGS84_E2) / (w * w * w), WGS84_A / w)
}

impl GeoRef {
    /// The origin from a vehicle at geodetic (lat, lon, alt MSL) and local NED `ned`
    /// (tangent plane at the origin; one fixed-point step is enough at our scales).
    pub fn from_pair(
        lat_deg: f64,
        lon_deg: f64,
        alt_m: f64,
        rel_alt_m: f64,
        ned: [f64; 3],
    ) -> Self {
        let mut lat0 = lat_deg.to_radians();
        let mut lon0 = lon_deg.to_radians();
        for _ in 0..3 {
            let (rn, re) = radii(lat0);
            lat0 = lat_deg.to_radians() - ned[0] / rn;
            lon0 = lon_deg.to_radians() - ned[1] / (re * lat0.cos());
        }
        Self {
            lat0_deg: lat0.to_degrees(),
            lon0_deg: lon0.to_degrees(),
            alt0_m: alt_m + ned[2],
            home_alt_m: alt_m - rel_alt_m,
        }
    }

    /// Local NED of a geodetic point (altitude MSL).
    pub fn to_ned(&self, lat_deg: f64, lon_deg: f64, alt_msl_m: f64) -> [f64; 3] {
        let lat0 = self.lat0_deg.to_radians();
        let (rn, re) = radii(lat0);
        [
            (lat_deg - self.lat0_deg).to_radians() * rn,
            (lon_deg - self.lon0_deg).to_radians() * re * lat0.cos(),
            self.alt0_m - alt_msl_m,
        ]
    }
}

/// A mission item as downloaded.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct MissionWaypoint {
    /// Sequence number.
    pub seq: u16,
    /// Latitude, degrees.
    pub lat_deg: f64,
    /// Longitude, degrees.
    pub lon_deg: f64,
    /// Altitude MSL, m (relative frames already converted when the home is known).
    pub alt_m: f64,
    /// Whether `alt_m` is relative to home (converted later).
    pub relative: bool,
    /// Acceptance radius (param2), m.
    pub radius_m: f64,
}

/// Progress of the mission download.
#[derive(Debug, Clone, PartialEq)]
enum Download {
    Idle,
    WaitCount {
        sent_ms: u64,
        tries: u32,
    },
    Items {
        count: u16,
        next: u16,
        items: Vec<MissionWaypoint>,
        sent_ms: u64,
        tries: u32,
    },
    Done(Vec<MissionWaypoint>),
}

/// What one poll produced.
#[derive(Debug, Default)]
pub struct Polled {
    /// New state samples (one per LOCAL_POSITION_NED), in arrival order.
    pub states: Vec<VehicleState>,
    /// Highest `time_boot_ms` seen in any state message of this poll.
    pub max_time_boot_ms: Option<u32>,
    /// The bench's reported mode: true when it says OFFBOARD.
    pub offboard: Option<bool>,
    /// MISSION_CURRENT seq, if one arrived.
    pub mission_current: Option<u16>,
    /// Any bytes arrived.
    pub any: bool,
}

/// The client.
pub struct MavClient {
    addr: String,
    transport: Transport,
    rx: Vec<u8>,
    seq: u8,
    stats: MavStats,
    target: (u8, u8),
    download: Download,
    attitude: [f64; 3],
    geo: Option<GeoRef>,
    last_global: Option<(u32, f64, f64, f64, f64)>,
    last_local: Option<VehicleState>,
    /// UDP datagrams read but not yet scanned (each is framed on its own), with their source.
    datagrams: Vec<(SocketAddr, Vec<u8>)>,
    /// The receive buffer, reused: a fresh 64 KiB one zeroed on every poll (twice a
    /// lockstep tick) cost more than the reads it served.
    buf: Box<[u8]>,
}

/// Size of the receive buffer: the largest UDP datagram.
const RECV_BUF: usize = 65_536;

impl MavClient {
    /// Opens the address (the bench's peer address).
    pub fn open(addr: &str) -> Result<Self, MavError> {
        let io = |source| MavError::Io {
            addr: addr.to_string(),
            source,
        };
        let (scheme, hostport) = addr
            .split_once(':')
            .ok_or_else(|| MavError::BadAddress(addr.to_string()))?;
        let transport = match scheme {
            "udpin" => {
                let sock = UdpSocket::bind(resolve(addr, hostport)?).map_err(io)?;
                sock.set_nonblocking(true).map_err(io)?;
                Transport::Udp {
                    sock,
                    peer: None,
                    fixed: false,
                }
            }
            "udpout" => {
                let peer = resolve(addr, hostport)?;
                // Bind only the address that reaches the bench (loopback for a bench
                // on this host), never every interface, and connect: the kernel then
                // delivers the bench's datagrams only.
                let sock =
                    UdpSocket::bind(SocketAddr::new(route_to(peer).map_err(io)?, 0)).map_err(io)?;
                sock.connect(peer).map_err(io)?;
                sock.set_nonblocking(true).map_err(io)?;
                Transport::Udp {
                    sock,
                    peer: Some(peer),
                    fixed: true,
                }
            }
            "tcpout" => Transport::TcpOut {
                addr: resolve(addr, hostport)?,
                stream: None,
            },
            "tcpin" => {
                let listener = TcpListener::bind(resolve(addr, hostport)?).map_err(io)?;
                listener.set_nonblocking(true).map_err(io)?;
                Transport::TcpIn {
                    listener,
                    stream: None,
                }
            }
            _ => return Err(MavError::BadAddress(addr.to_string())),
        };
        Ok(Self {
            addr: addr.to_string(),
            transport,
            rx: Vec::new(),
            seq: 0,
            stats: MavStats::default(),
            target: (1, 1),
            download: Download::Idle,
            attitude: [0.0; 3],
            geo: None,
            last_global: None,
            datagrams: Vec::new(),
            last_local: None,
            buf: vec![0; RECV_BUF].into_boxed_slice(),
        })
    }

    /// The address opened.
    pub fn address(&self) -> &str {
        &self.addr
    }

    /// The local address of a UDP or TCP-server socket (for tests and logs).
    pub fn local_addr(&self) -> Option<SocketAddr> {
        match &self.transport {
            Transport::Udp { sock, .. } => sock.local_addr().ok(),
            Transport::TcpIn { listener, .. } => listener.local_addr().ok(),
            Transport::TcpOut { stream, .. } => stream.as_ref()?.local_addr().ok(),
        }
    }

    /// The counters.
    pub fn stats(&self) -> &MavStats {
        &self.stats
    }

    /// The geodetic reference, once a GLOBAL/LOCAL pair arrived.
    pub fn geo(&self) -> Option<GeoRef> {
        self.geo
    }

    /// Reads what is waiting (never blocks) into the receive buffer.
    fn read_bytes(&mut self) -> bool {
        let buf = &mut self.buf[..];
        let mut any = false;
        match &mut self.transport {
            Transport::Udp { sock, .. } => {
                while let Ok((n, from)) = sock.recv_from(buf) {
                    self.datagrams
                        .push((from, buf.get(..n).unwrap_or(&[]).to_vec()));
                    any = true;
                }
            }
            Transport::TcpOut { addr, stream } => {
                if stream.is_none()
                    && let Ok(s) =
                        TcpStream::connect_timeout(addr, std::time::Duration::from_millis(20))
                {
                    let _ = s.set_nonblocking(true);
                    let _ = s.set_nodelay(true);
                    *stream = Some(s);
                }
                any |= read_stream(stream, buf, &mut self.rx);
            }
            Transport::TcpIn { listener, stream } => {
                if let Ok((s, _)) = listener.accept() {
                    let _ = s.set_nonblocking(true);
                    let _ = s.set_nodelay(true);
                    *stream = Some(s);
                }
                any |= read_stream(stream, buf, &mut self.rx);
            }
        }
        any
    }

    /// Sends one message (MAVLink 2).
    pub fn send(&mut self, msg: &MavMessage) {
        let header = MavHeader {
            system_id: u32::from(SYSTEM_ID),
            component_id: COMPONENT_ID,
            sequence: self.seq,
        };
        self.seq = self.seq.wrapping_add(1);
        let mut out = Vec::with_capacity(64);
        if mavlink::write_v2_msg(&mut out, header, msg).is_err() {
            self.stats.send_errors += 1;
            return;
        }
        let ok = match &mut self.transport {
            Transport::Udp { sock, peer, fixed } => match peer {
                Some(_) if *fixed => sock.send(&out).is_ok(),
                Some(p) => sock.send_to(&out, *p).is_ok(),
                None => false,
            },
            Transport::TcpOut { stream, .. } | Transport::TcpIn { stream, .. } => match stream {
                Some(s) => {
                    let ok = s.write_all(&out).is_ok();
                    if !ok {
                        *stream = None;
                    }
                    ok
                }
                None => false,
            },
        };
        if ok {
            self.stats.messages_out += 1;
        } else {
            self.stats.send_errors += 1;
        }
    }

    /// HEARTBEAT as an onboard obstacle-avoidance controller.
    pub fn send_heartbeat(&mut self) {
        self.send(&MavMessage::HEARTBEAT(HEARTBEAT_DATA {
            custom_mode: 0,
            mavtype: MavType::MAV_TYPE_ONBOARD_CONTROLLER,
            autopilot: MavAutopilot::MAV_AUTOPILOT_INVALID,
            base_mode: MavModeFlag::empty(),
            system_status: MavState::MAV_STATE_ACTIVE,
            mavlink_version: 3,
        }));
    }

    /// Lockstep acknowledgment without taking over: SYSTEM_TIME carrying the state's time.
    pub fn send_ack(&mut self, time_boot_ms: u32) {
        self.send(&MavMessage::SYSTEM_TIME(SYSTEM_TIME_DATA {
            time_unix_usec: 0,
            time_boot_ms,
        }));
    }

    /// A LOCAL_NED velocity + yaw-rate setpoint (type_mask 1479) stamped `time_boot_ms`.
    pub fn send_velocity(&mut self, time_boot_ms: u32, v: [f64; 3], yaw_rate: f64) {
        self.send_setpoint(time_boot_ms, MASK_VELOCITY_YAW_RATE, v, yaw_rate);
    }

    /// A LOCAL_NED yaw-rate-only setpoint (type_mask 1535): turn at `yaw_rate`,
    /// keeping speed and altitude.
    pub fn send_yaw_rate(&mut self, time_boot_ms: u32, yaw_rate: f64) {
        self.send_setpoint(time_boot_ms, MASK_YAW_RATE, [0.0; 3], yaw_rate);
    }

    /// A BODY_FRD velocity + yaw-rate setpoint (type_mask 1479): turn at
    /// `yaw_rate` (a body frame's yaw rate is the turn rate) at `forward_mps`
    /// while climbing at NED `vz` — the turn with a climb a yaw-rate-only
    /// setpoint cannot ask for.
    pub fn send_body_turn(&mut self, time_boot_ms: u32, forward_mps: f64, vz: f64, yaw_rate: f64) {
        self.send_setpoint_in(
            time_boot_ms,
            MASK_VELOCITY_YAW_RATE,
            [forward_mps, 0.0, vz],
            yaw_rate,
            MavFrame::MAV_FRAME_BODY_FRD,
        );
    }

    fn send_setpoint(&mut self, time_boot_ms: u32, mask: u16, v: [f64; 3], yaw_rate: f64) {
        self.send_setpoint_in(
            time_boot_ms,
            mask,
            v,
            yaw_rate,
            MavFrame::MAV_FRAME_LOCAL_NED,
        );
    }

    fn send_setpoint_in(
        &mut self,
        time_boot_ms: u32,
        mask: u16,
        v: [f64; 3],
        yaw_rate: f64,
        frame: MavFrame,
    ) {
        let (target_system, target_component) = self.target;
        self.send(&MavMessage::SET_POSITION_TARGET_LOCAL_NED(
            SET_POSITION_TARGET_LOCAL_NED_DATA {
                time_boot_ms,
                vx: v[0] as f32,
                vy: v[1] as f32,
                vz: v[2] as f32,
                yaw_rate: yaw_rate as f32,
                type_mask: PositionTargetTypemask::from_bits_retain(mask),
                target_system,
                target_component,
                coordinate_frame: frame,
                ..Default::default()
            },
        ));
    }

    /// Starts (or restarts) the mission download.
    pub fn request_mission(&mut self, now_ms: u64) {
        self.download = Download::WaitCount {
            sent_ms: now_ms,
            tries: 0,
        };
        self.send_request_list();
    }

    fn send_request_list(&mut self) {
        let (target_system, target_component) = self.target;
        self.send(&MavMessage::MISSION_REQUEST_LIST(
            MISSION_REQUEST_LIST_DATA {
                target_system,
                target_component,
                ..Default::default()
            },
        ));
    }

    fn send_request_item(&mut self, seq: u16) {
        let (target_system, target_component) = self.target;
        self.send(&MavMessage::MISSION_REQUEST_INT(MISSION_REQUEST_INT_DATA {
            seq,
            target_system,
            target_component,
            ..Default::default()
        }));
    }

    /// Retries a stalled download step (every 500 ms of wall time, `now_ms`).
    pub fn service_download(&mut self, now_ms: u64) {
        match &mut self.download {
            Download::WaitCount { sent_ms, tries } if now_ms >= *sent_ms + 500 => {
                *sent_ms = now_ms;
                *tries += 1;
                self.send_request_list();
            }
            Download::Items {
                next,
                sent_ms,
                tries,
                ..
            } if now_ms >= *sent_ms + 500 => {
                *sent_ms = now_ms;
                *tries += 1;
                let n = *next;
                self.send_request_item(n);
            }
            _ => {}
        }
    }

    /// The downloaded mission, once complete.
    pub fn mission(&self) -> Option<&[MissionWaypoint]> {
        match &self.download {
            Download::Done(items) => Some(items),
            _ => None,
        }
    }

    /// Blocks until the link has bytes (or a connection) waiting, or for at
    /// most `timeout_ms`: the idle wait of the loop, woken by the bench's
    /// next state the moment it arrives instead of after a fixed sleep (the
    /// sleep was most of a lockstep tick's round trip).
    pub fn wait_readable(&self, timeout_ms: u16) {
        use nix::poll::{PollFd, PollFlags, PollTimeout, poll};
        use std::os::fd::AsFd;
        let mut fds: Vec<PollFd<'_>> = Vec::with_capacity(2);
        match &self.transport {
            Transport::Udp { sock, .. } => fds.push(PollFd::new(sock.as_fd(), PollFlags::POLLIN)),
            Transport::TcpOut { stream, .. } => {
                if let Some(s) = stream {
                    fds.push(PollFd::new(s.as_fd(), PollFlags::POLLIN));
                }
            }
            Transport::TcpIn { listener, stream } => {
                fds.push(PollFd::new(listener.as_fd(), PollFlags::POLLIN));
                if let Some(s) = stream {
                    fds.push(PollFd::new(s.as_fd(), PollFlags::POLLIN));
                }
            }
        }
        if fds.is_empty() {
            // Not connected yet (tcpout retries its connect): nothing to wait on.
            std::thread::sleep(std::time::Duration::from_millis(1));
            return;
        }
        // EINTR (a signal: Ctrl-C) and errors just end the wait; the loop
        // checks its signals and polls again.
        let _ = poll(&mut fds, PollTimeout::from(timeout_ms));
    }

    /// Reads and decodes everything waiting.
    pub fn poll(&mut self, now_ms: u64) -> Polled {
        let mut out = Polled {
            any: self.read_bytes(),
            ..Default::default()
        };
        let mut msgs = Vec::new();
        if matches!(self.transport, Transport::Udp { .. }) {
            // A datagram never continues in the next one: a cut-off tail is
            // garbage rather than the start of the next datagram's frame.
            for (from, d) in std::mem::take(&mut self.datagrams) {
                if !self.is_from_bench(from, &d) {
                    continue;
                }
                let used = self.scan_buffer(&d, &mut msgs);
                self.stats.garbage_bytes += (d.len() - used) as u64;
            }
        } else {
            let rx = std::mem::take(&mut self.rx);
            let used = self.scan_buffer(&rx, &mut msgs);
            self.rx = rx.get(used..).unwrap_or(&[]).to_vec();
        }
        for (h, m) in msgs {
            self.handle(h, *m, now_ms, &mut out);
        }
        out
    }

    /// Whether a datagram is the bench's: from the fixed peer (udpout), or — udpin, no
    /// peer yet — the first datagram holding a valid frame, whose source becomes the
    /// peer. Anyone else's is counted (the first source named) and not parsed.
    fn is_from_bench(&mut self, from: SocketAddr, d: &[u8]) -> bool {
        let Transport::Udp { peer, .. } = &mut self.transport else {
            return true;
        };
        match peer {
            Some(p) if *p == from => true,
            None if holds_message(d) => {
                *peer = Some(from);
                true
            }
            // Before a peer, garbage is counted as such (nobody to attribute it to).
            None => true,
            Some(_) => {
                self.stats.stranger_datagrams += 1;
                if self.stats.first_stranger.is_none() {
                    self.stats.first_stranger = Some(from.to_string());
                }
                false
            }
        }
    }

    /// Scans `buf` into messages; returns the bytes consumed (the rest is an
    /// incomplete frame).
    fn scan_buffer(&mut self, buf: &[u8], msgs: &mut Vec<(MavHeader, Box<MavMessage>)>) -> usize {
        let mut pos = 0;
        while pos < buf.len() {
            match scan(buf.get(pos..).unwrap_or(&[])) {
                Scan::NeedMore => break,
                Scan::Garbage(n) => {
                    self.stats.garbage_bytes += n as u64;
                    pos += n;
                }
                Scan::BadCrc => {
                    self.stats.bad_crc += 1;
                    pos += 1;
                }
                Scan::Unknown(n) => {
                    self.stats.unknown_ids += 1;
                    pos += n;
                }
                Scan::Malformed(n) => {
                    self.stats.malformed += 1;
                    pos += n;
                }
                Scan::Message(h, m, n) => {
                    self.stats.messages_in += 1;
                    msgs.push((h, m));
                    pos += n;
                }
            }
        }
        pos
    }

    fn handle(&mut self, h: MavHeader, m: MavMessage, now_ms: u64, out: &mut Polled) {
        let stamp = |t: u32, out: &mut Polled| {
            out.max_time_boot_ms = Some(out.max_time_boot_ms.map_or(t, |x| x.max(t)));
        };
        match m {
            MavMessage::HEARTBEAT(d)
                if d.mavtype != MavType::MAV_TYPE_GCS
                    && d.mavtype != MavType::MAV_TYPE_ONBOARD_CONTROLLER =>
            {
                self.target = (u8::try_from(h.system_id).unwrap_or(1), h.component_id);
                let custom_main = (d.custom_mode >> 16) & 0xff;
                out.offboard = Some(custom_main == 6);
            }
            MavMessage::ATTITUDE(d) => {
                self.attitude = [f64::from(d.roll), f64::from(d.pitch), f64::from(d.yaw)];
                stamp(d.time_boot_ms, out);
            }
            MavMessage::GLOBAL_POSITION_INT(d) => {
                self.last_global = Some((
                    d.time_boot_ms,
                    f64::from(d.lat) * 1e-7,
                    f64::from(d.lon) * 1e-7,
                    f64::from(d.alt) * 1e-3,
                    f64::from(d.relative_alt) * 1e-3,
                ));
                self.try_geo();
                stamp(d.time_boot_ms, out);
            }
            MavMessage::LOCAL_POSITION_NED(d) => {
                let s = VehicleState {
                    time_boot_ms: d.time_boot_ms,
                    position: [f64::from(d.x), f64::from(d.y), f64::from(d.z)],
                    velocity: [f64::from(d.vx), f64::from(d.vy), f64::from(d.vz)],
                    attitude: self.attitude,
                };
                self.last_local = Some(s);
                self.try_geo();
                stamp(d.time_boot_ms, out);
                out.states.push(s);
            }
            MavMessage::SYSTEM_TIME(d) => stamp(d.time_boot_ms, out),
            MavMessage::MISSION_CURRENT(d) => out.mission_current = Some(d.seq),
            MavMessage::MISSION_COUNT(d) => {
                if matches!(self.download, Download::WaitCount { .. }) {
                    if d.count == 0 {
                        self.download = Download::Done(Vec::new());
                        self.send_mission_ack();
                    } else {
                        self.download = Download::Items {
                            count: d.count,
                            next: 0,
                            items: Vec::new(),
                            sent_ms: now_ms,
                            tries: 0,
                        };
                        self.send_request_item(0);
                    }
                }
            }
            MavMessage::MISSION_ITEM_INT(d) => {
                #[allow(deprecated)] // the bench sends the _INT frame names
                let relative = matches!(
                    d.frame,
                    MavFrame::MAV_FRAME_GLOBAL_RELATIVE_ALT_INT
                        | MavFrame::MAV_FRAME_GLOBAL_RELATIVE_ALT
                );
                let mut finished = None;
                let mut request = None;
                if let Download::Items {
                    count,
                    next,
                    items,
                    sent_ms,
                    ..
                } = &mut self.download
                    && d.seq == *next
                {
                    items.push(MissionWaypoint {
                        seq: d.seq,
                        lat_deg: f64::from(d.x) * 1e-7,
                        lon_deg: f64::from(d.y) * 1e-7,
                        alt_m: f64::from(d.z),
                        relative,
                        radius_m: f64::from(d.param2),
                    });
                    *next += 1;
                    *sent_ms = now_ms;
                    if *next >= *count {
                        finished = Some(std::mem::take(items));
                    } else {
                        request = Some(*next);
                    }
                }
                if let Some(items) = finished {
                    self.download = Download::Done(items);
                    self.send_mission_ack();
                } else if let Some(n) = request {
                    self.send_request_item(n);
                }
            }
            _ => {}
        }
    }

    /// Derives the geodetic reference once a GLOBAL and a LOCAL sample of the
    /// same instant are in (they arrive in either order).
    fn try_geo(&mut self) {
        if self.geo.is_some() {
            return;
        }
        if let (Some((t, lat, lon, alt, rel)), Some(l)) = (self.last_global, self.last_local)
            && t == l.time_boot_ms
        {
            self.geo = Some(GeoRef::from_pair(lat, lon, alt, rel, l.position));
        }
    }

    fn send_mission_ack(&mut self) {
        let (target_system, target_component) = self.target;
        self.send(&MavMessage::MISSION_ACK(MISSION_ACK_DATA {
            target_system,
            target_component,
            mavtype: MavMissionResult::MAV_MISSION_ACCEPTED,
            ..Default::default()
        }));
    }
}

fn read_stream(stream: &mut Option<TcpStream>, buf: &mut [u8], rx: &mut Vec<u8>) -> bool {
    let mut any = false;
    while let Some(s) = stream.as_mut() {
        match s.read(buf) {
            Ok(0) => {
                *stream = None;
            }
            Ok(n) => {
                rx.extend_from_slice(buf.get(..n).unwrap_or(&[]));
                any = true;
            }
            Err(e) if e.kind() == ErrorKind::WouldBlock => break,
            Err(e) if e.kind() == ErrorKind::Interrupted => continue,
            Err(_) => *stream = None,
        }
    }
    any
}

/// Result of scanning the start of a buffer.
enum Scan {
    NeedMore,
    Garbage(usize),
    BadCrc,
    Unknown(usize),
    Malformed(usize),
    Message(MavHeader, Box<MavMessage>, usize),
}

/// Finds the next frame at the start of `b` (v2 0xFD or v1 0xFE).
fn scan(b: &[u8]) -> Scan {
    let Some(&first) = b.first() else {
        return Scan::NeedMore;
    };
    if first != 0xFD && first != 0xFE {
        let n = b
            .iter()
            .position(|x| *x == 0xFD || *x == 0xFE)
            .unwrap_or(b.len());
        return Scan::Garbage(n);
    }
    let v2 = first == 0xFD;
    let hdr = if v2 { 10 } else { 6 };
    if b.len() < hdr {
        return Scan::NeedMore;
    }
    let plen = usize::from(b.get(1).copied().unwrap_or(0));
    let signed = v2 && b.get(2).is_some_and(|f| f & 1 != 0);
    let total = hdr + plen + 2 + if signed { 13 } else { 0 };
    if b.len() < total {
        return Scan::NeedMore;
    }
    let byte = |i: usize| b.get(i).copied().unwrap_or(0);
    let (id, sys, comp, seq) = if v2 {
        (
            u32::from(byte(7)) | u32::from(byte(8)) << 8 | u32::from(byte(9)) << 16,
            byte(5),
            byte(6),
            byte(4),
        )
    } else {
        (u32::from(byte(5)), byte(3), byte(4), byte(2))
    };
    if MavMessage::default_message_from_id(id).is_none() {
        return Scan::Unknown(total);
    }
    let crc_data = b.get(1..hdr + plen).unwrap_or(&[]);
    let crc = mavlink::calculate_crc(crc_data, MavMessage::extra_crc(id));
    let got = u16::from(byte(hdr + plen)) | u16::from(byte(hdr + plen + 1)) << 8;
    if crc != got {
        return Scan::BadCrc;
    }
    let payload = b.get(hdr..hdr + plen).unwrap_or(&[]);
    let version = if v2 {
        MavlinkVersion::V2
    } else {
        MavlinkVersion::V1
    };
    match MavMessage::parse(version, id, payload) {
        Ok(m) => Scan::Message(
            MavHeader {
                system_id: u32::from(sys),
                component_id: comp,
                sequence: seq,
            },
            Box::new(m),
            total,
        ),
        Err(_) => Scan::Malformed(total),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn georef_round_trip() {
        let g = GeoRef::from_pair(52.27, 10.53, 150.0, 50.0, [300.0, -200.0, -50.0]);
        let p = g.to_ned(52.27, 10.53, 150.0);
        assert!((p[0] - 300.0).abs() < 0.01 && (p[1] + 200.0).abs() < 0.01);
        assert!((p[2] + 50.0).abs() < 1e-9);
    }

    #[test]
    fn scan_frames_and_garbage() {
        let mut buf = vec![1u8, 2, 3];
        let h = MavHeader {
            system_id: 1,
            component_id: 1,
            sequence: 0,
        };
        let msg = MavMessage::SYSTEM_TIME(SYSTEM_TIME_DATA {
            time_unix_usec: 5,
            time_boot_ms: 77,
        });
        mavlink::write_v2_msg(&mut buf, h, &msg).expect("vec write");
        assert!(matches!(scan(&buf), Scan::Garbage(3)));
        let rest = buf.get(3..).expect("len");
        match scan(rest) {
            Scan::Message(_, m, n) => {
                assert_eq!(n, rest.len());
                assert!(matches!(*m, MavMessage::SYSTEM_TIME(d) if d.time_boot_ms == 77));
            }
            _ => panic!("expected a message"),
        }
        let mut bad = rest.to_vec();
        if let Some(b) = bad.get_mut(12) {
            *b ^= 0xff;
        }
        assert!(matches!(scan(&bad), Scan::BadCrc));
        assert!(matches!(scan(rest.get(..8).expect("len")), Scan::NeedMore));
    }
}
