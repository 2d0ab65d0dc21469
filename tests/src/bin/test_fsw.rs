//! `test_fsw`: a minimal flight software for the end-to-end tests. It is a
//! separate process that knows the bench only through the RS400 serial line
//! (its own parser of `DIST:XXXX.YYM\r\n`) and MAVLink (common dialect). It
//! fetches the mission, reads range frames, and answers every state in
//! lockstep: it drains the serial port, then sends one message stamped with
//! the state's `time_boot_ms` (a setpoint, or SYSTEM_TIME when it has none).
//! All its timing uses sim time from the bench's messages.

use std::io::Write;
use std::net::UdpSocket;
use std::os::fd::{AsFd, OwnedFd};
use std::time::{Duration, Instant};

use clap::{Parser, ValueEnum};
use mavlink::dialects::common::{
    GLOBAL_POSITION_INT_DATA, HEARTBEAT_DATA, MISSION_ACK_DATA, MISSION_REQUEST_INT_DATA,
    MISSION_REQUEST_LIST_DATA, MavAutopilot, MavFrame, MavMessage, MavMissionResult, MavModeFlag,
    MavState, MavType, PositionTargetTypemask, SET_POSITION_TARGET_LOCAL_NED_DATA,
    SYSTEM_TIME_DATA,
};
use mavlink::{MavHeader, MavlinkVersion, Message};

/// What the test FSW does.
#[derive(Debug, Clone, Copy, PartialEq, Eq, ValueEnum)]
enum Mode {
    /// From t1 for t2 seconds command a yaw rate (type_mask 1535), then stop sending setpoints.
    Turn,
    /// Only acknowledge (SYSTEM_TIME): the autopilot flies the mission.
    FollowMission,
    /// A velocity setpoint along the initial heading, forever.
    Straight,
    /// Exit 3 at once.
    CrashAtStart,
    /// Exit 0 at sim time t1.
    ExitMid,
    /// Stop answering at sim time t1 and stay alive.
    Hang,
    /// Follow the mission while flooding random bytes at MAVLink and the pty.
    Garbage,
    /// Never open anything; sleep.
    NeverConnect,
    /// From t1 on, yaw-rate setpoints whose rate is NaN (the bench must reject them).
    NanSetpoints,
    /// From t1 on, yaw-rate setpoints of rate-dps far beyond the airframe's limit (clamped).
    WildSetpoints,
    /// Follow the mission; close the RS400 line at t1 and open it again t2 seconds later.
    Reopen,
    /// Talk MAVLink (follow the mission) but never open the RS400 line.
    NoSensor,
    /// From t1 on, a yaw rate taken from the wall clock: a flight software whose
    /// lockstep runs cannot repeat.
    WallClock,
    /// A flight software that knows nothing of lockstep (as a MAVSDK offboard app):
    /// a velocity setpoint along the initial heading at 20 Hz of its wall clock,
    /// stamped with its own uptime (starting at `t1` seconds).
    OwnClock,
    /// Follow the mission and never stamp anything (a MAVSDK app before
    /// `Offboard.start()`): only HEARTBEATs and the mission download.
    Silent,
    /// Never a valid frame: garbage datagrams as fast as it can, from the start (a
    /// broken serial bridge before connect).
    Flood,
    /// A velocity setpoint along the initial heading, descending at 10 m/s, forever
    /// (into the ground: below ground must be a collision).
    Dive,
}

#[derive(Parser, Debug)]
#[command(
    name = "test_fsw",
    about = "Minimal flight software for skybench end-to-end tests"
)]
struct Args {
    /// RS400 serial device (pty slave).
    #[arg(long)]
    rs400: Option<String>,
    /// Baud (a pty ignores it; kept for the command-line shape).
    #[arg(long, default_value_t = 9600)]
    baud: u32,
    /// MAVLink address: udpout:HOST:PORT (send to the bench) or udpin:HOST:PORT.
    #[arg(long)]
    mavlink: Option<String>,
    /// Behaviour.
    #[arg(long, value_enum, default_value_t = Mode::FollowMission)]
    mode: Mode,
    /// Start time of the behaviour, sim seconds.
    #[arg(long, default_value_t = 2.0)]
    t1: f64,
    /// Duration of the turn, sim seconds.
    #[arg(long, default_value_t = 5.0)]
    t2: f64,
    /// Commanded yaw rate, degrees per second.
    #[arg(long, default_value_t = 10.0)]
    rate_dps: f64,
    /// Read the RS400 port on every loop turn, as bytes arrive (a reader thread's
    /// behaviour), instead of only when a state arrives.
    #[arg(long)]
    eager_serial: bool,
    /// Once, at this sim time (seconds): also send SYSTEM_TIME stamped 4294967295 (a
    /// buggy flight software's wall-clock stamp) from its own socket.
    #[arg(long)]
    forge_stamp_at: Option<f64>,
    /// Once, at this sim time (seconds): close the MAVLink socket and open a new one (a
    /// new source port; udpout only), as a flight software restarting its link does.
    #[arg(long)]
    reopen_mavlink_at: Option<f64>,
}

/// Our MAVLink ids: same system as the autopilot, the obstacle-avoidance component.
const SYSTEM: u8 = 1;
const COMPONENT: u8 = 196;

struct Mav {
    sock: UdpSocket,
    peer: Option<std::net::SocketAddr>,
    seq: u8,
}

impl Mav {
    fn open(addr: &str) -> std::io::Result<Mav> {
        let (scheme, rest) = addr
            .split_once(':')
            .ok_or_else(|| std::io::Error::other(format!("bad address {addr}")))?;
        let (sock, peer) = match scheme {
            "udpout" => {
                let s = UdpSocket::bind("127.0.0.1:0")?;
                let peer: std::net::SocketAddr = rest
                    .parse()
                    .map_err(|e| std::io::Error::other(format!("{rest}: {e}")))?;
                (s, Some(peer))
            }
            "udpin" => (UdpSocket::bind(rest)?, None),
            other => return Err(std::io::Error::other(format!("unsupported scheme {other}"))),
        };
        sock.set_read_timeout(Some(Duration::from_millis(50)))?;
        Ok(Mav { sock, peer, seq: 0 })
    }

    fn send(&mut self, msg: &MavMessage) {
        let Some(peer) = self.peer else { return };
        let header = MavHeader {
            system_id: SYSTEM.into(),
            component_id: COMPONENT,
            sequence: self.seq,
        };
        self.seq = self.seq.wrapping_add(1);
        let mut buf = Vec::with_capacity(64);
        if mavlink::write_v2_msg(&mut buf, header, msg).is_ok() {
            let _ = self.sock.send_to(&buf, peer);
        }
    }

    fn send_raw(&mut self, bytes: &[u8]) {
        if let Some(peer) = self.peer {
            let _ = self.sock.send_to(bytes, peer);
        }
    }

    /// Messages of one datagram (CRC not checked: loopback from a trusted bench).
    fn recv(&mut self) -> Vec<MavMessage> {
        let mut buf = [0u8; 4096];
        let Ok((n, from)) = self.sock.recv_from(&mut buf) else {
            return Vec::new();
        };
        if self.peer.is_none() {
            self.peer = Some(from);
        }
        let mut out = Vec::new();
        let mut at = 0;
        let data = &buf[..n];
        while at + 12 <= n {
            if data[at] != 0xFD {
                at += 1;
                continue;
            }
            let len = usize::from(data[at + 1]);
            let signed = data[at + 2] & 1 != 0;
            let id = u32::from(data[at + 7])
                | u32::from(data[at + 8]) << 8
                | u32::from(data[at + 9]) << 16;
            let end = at + 10 + len + 2 + if signed { 13 } else { 0 };
            if end > n {
                break;
            }
            if let Ok(m) = MavMessage::parse(MavlinkVersion::V2, id, &data[at + 10..at + 10 + len])
            {
                out.push(m);
            }
            at = end;
        }
        out
    }
}

/// The serial side: a raw 8N1 pty, read without blocking, frames parsed by hand.
struct Serial {
    fd: OwnedFd,
    pending: Vec<u8>,
    frames: u64,
    no_target: u64,
    bad: u64,
    last_range_m: Option<f64>,
}

impl Serial {
    fn open(path: &str) -> nix::Result<Serial> {
        use nix::fcntl::{OFlag, open};
        use nix::sys::stat::Mode as FMode;
        use nix::sys::termios::{SetArg, cfmakeraw, tcgetattr, tcsetattr};
        let fd = open(
            path,
            OFlag::O_RDWR | OFlag::O_NOCTTY | OFlag::O_NONBLOCK,
            FMode::empty(),
        )?;
        let mut t = tcgetattr(fd.as_fd())?;
        cfmakeraw(&mut t);
        tcsetattr(fd.as_fd(), SetArg::TCSANOW, &t)?;
        Ok(Serial {
            fd,
            pending: Vec::new(),
            frames: 0,
            no_target: 0,
            bad: 0,
            last_range_m: None,
        })
    }

    /// Reads everything waiting and parses complete lines.
    fn drain(&mut self) {
        let mut buf = [0u8; 4096];
        loop {
            match nix::unistd::read(self.fd.as_fd(), &mut buf) {
                Ok(0) | Err(_) => break,
                Ok(n) => self.pending.extend_from_slice(&buf[..n]),
            }
        }
        while let Some(i) = self.pending.windows(2).position(|w| w == b"\r\n") {
            let line: Vec<u8> = self.pending.drain(..i + 2).collect();
            self.parse(&line[..i]);
        }
        if self.pending.len() > 256 {
            self.bad += 1;
            self.pending.clear();
        }
    }

    /// `DIST:XXXX.YYM` (metres), or the no-target frame `DIST:----.--M`.
    fn parse(&mut self, line: &[u8]) {
        let Some(body) = line.strip_prefix(b"DIST:") else {
            self.bad += 1;
            return;
        };
        let Some(value) = body.strip_suffix(b"M") else {
            self.bad += 1;
            return;
        };
        let text = String::from_utf8_lossy(value);
        if text.contains('-') {
            self.frames += 1;
            self.no_target += 1;
            self.last_range_m = None;
        } else if let Ok(v) = text.parse::<f64>() {
            self.frames += 1;
            self.last_range_m = Some(v);
        } else {
            self.bad += 1;
        }
    }

    fn write(&mut self, bytes: &[u8]) {
        let _ = nix::unistd::write(self.fd.as_fd(), bytes);
    }
}

/// Random bytes from a process-wide generator (the flood mode).
fn noise_bytes(n: usize) -> Vec<u8> {
    static STATE: std::sync::atomic::AtomicU64 = std::sync::atomic::AtomicU64::new(0x2545_F491);
    let mut noise = Noise(STATE.load(std::sync::atomic::Ordering::Relaxed));
    let out = noise.bytes(n);
    STATE.store(noise.0, std::sync::atomic::Ordering::Relaxed);
    out
}

/// xorshift64: random bytes for the garbage mode without a dependency.
struct Noise(u64);
impl Noise {
    fn bytes(&mut self, n: usize) -> Vec<u8> {
        (0..n)
            .map(|_| {
                self.0 ^= self.0 << 13;
                self.0 ^= self.0 >> 7;
                self.0 ^= self.0 << 17;
                (self.0 >> 24) as u8
            })
            .collect()
    }
}

fn heartbeat() -> MavMessage {
    MavMessage::HEARTBEAT(HEARTBEAT_DATA {
        custom_mode: 0,
        mavtype: MavType::MAV_TYPE_ONBOARD_CONTROLLER,
        autopilot: MavAutopilot::MAV_AUTOPILOT_INVALID,
        base_mode: MavModeFlag::empty(),
        system_status: MavState::MAV_STATE_ACTIVE,
        mavlink_version: 3,
    })
}

fn ack(t: u32) -> MavMessage {
    MavMessage::SYSTEM_TIME(SYSTEM_TIME_DATA {
        time_unix_usec: 0,
        time_boot_ms: t,
    })
}

fn setpoint(t: u32, mask: u16, v: [f32; 3], yaw_rate: f32) -> MavMessage {
    MavMessage::SET_POSITION_TARGET_LOCAL_NED(SET_POSITION_TARGET_LOCAL_NED_DATA {
        time_boot_ms: t,
        vx: v[0],
        vy: v[1],
        vz: v[2],
        yaw_rate,
        type_mask: PositionTargetTypemask::from_bits_retain(mask),
        target_system: 1,
        target_component: 1,
        coordinate_frame: MavFrame::MAV_FRAME_LOCAL_NED,
        ..Default::default()
    })
}

fn main() {
    let a = Args::parse();
    eprintln!("test_fsw: mode {:?}", a.mode);
    match a.mode {
        Mode::CrashAtStart => {
            eprintln!("test_fsw: crashing at start (exit 3)");
            std::process::exit(3);
        }
        Mode::NeverConnect => loop {
            std::thread::sleep(Duration::from_secs(1));
        },
        _ => {}
    }
    let Some(addr) = a.mavlink.as_deref() else {
        eprintln!("test_fsw: --mavlink is required");
        std::process::exit(2);
    };
    let mut mav = match Mav::open(addr) {
        // A reader thread sees bytes within a millisecond: poll that often.
        Ok(m) if a.eager_serial => match m.sock.set_read_timeout(Some(Duration::from_millis(1))) {
            Ok(()) => m,
            Err(e) => {
                eprintln!("test_fsw: mavlink {addr}: {e}");
                std::process::exit(2);
            }
        },
        Ok(m) => m,
        Err(e) => {
            eprintln!("test_fsw: mavlink {addr}: {e}");
            std::process::exit(2);
        }
    };
    if a.mode == Mode::Flood {
        // No 0xFE (a MAVLink 1 start byte: its 1-byte ids and CRC let random bytes
        // form a valid frame now and then), so the flood never connects.
        loop {
            let mut junk = noise_bytes(1400);
            for b in &mut junk {
                if *b == 0xFE {
                    *b = 0xFD;
                }
            }
            mav.send_raw(&junk);
        }
    }
    let rs400 = a.rs400.as_deref().filter(|_| a.mode != Mode::NoSensor);
    let mut serial = match rs400.map(Serial::open) {
        Some(Ok(s)) => Some(s),
        Some(Err(e)) => {
            eprintln!("test_fsw: rs400: {e}");
            std::process::exit(2);
        }
        None => None,
    };
    let _ = a.baud;
    let mut noise = Noise(0x9E37_79B9_7F4A_7C15);
    let mut mission_count: Option<u16> = None;
    let mut mission: Vec<(i32, i32, f32)> = Vec::new();
    let mut mission_done = false;
    let mut last_hb = Instant::now() - Duration::from_secs(10);
    let mut last_list = Instant::now() - Duration::from_secs(10);
    let mut heading: Option<f32> = None;
    let mut last_log_s = -1.0;
    let mut hung = false;
    let mut forge_at_ms = a.forge_stamp_at.map(|s| (s * 1000.0) as u32);
    let mut reopen_at_ms = a.reopen_mavlink_at.map(|s| (s * 1000.0) as u32);
    let t1_ms = (a.t1 * 1000.0) as u32;
    let t2_ms = ((a.t1 + a.t2) * 1000.0) as u32;
    let started = Instant::now();
    let mut last_own_setpoint = Instant::now() - Duration::from_secs(1);
    loop {
        if a.mode == Mode::OwnClock
            && let Some(h) = heading
            && last_own_setpoint.elapsed() >= Duration::from_millis(50)
        {
            let uptime_ms = t1_ms.saturating_add(started.elapsed().as_millis() as u32);
            let h = h.to_radians();
            mav.send(&setpoint(
                uptime_ms,
                4039,
                [15.0 * h.cos(), 15.0 * h.sin(), 0.0],
                0.0,
            ));
            last_own_setpoint = Instant::now();
        }
        if last_hb.elapsed() >= Duration::from_secs(1) {
            mav.send(&heartbeat());
            last_hb = Instant::now();
        }
        // Not before the vehicle is known (udpin): a request sent to nobody would wait
        // 300 ms of wall time to be repeated, longer than a short lockstep run lasts.
        if mission_count.is_none()
            && mav.peer.is_some()
            && last_list.elapsed() >= Duration::from_millis(300)
        {
            mav.send(&MavMessage::MISSION_REQUEST_LIST(
                MISSION_REQUEST_LIST_DATA {
                    target_system: 1,
                    target_component: 1,
                    ..Default::default()
                },
            ));
            last_list = Instant::now();
        }
        if a.eager_serial
            && let Some(s) = serial.as_mut()
        {
            s.drain();
        }
        for msg in mav.recv() {
            match msg {
                MavMessage::MISSION_COUNT(c) if mission_count.is_none() => {
                    eprintln!("test_fsw: mission has {} items", c.count);
                    mission_count = Some(c.count);
                    if c.count > 0 {
                        mav.send(&MavMessage::MISSION_REQUEST_INT(MISSION_REQUEST_INT_DATA {
                            seq: 0,
                            target_system: 1,
                            target_component: 1,
                            ..Default::default()
                        }));
                    }
                }
                MavMessage::MISSION_ITEM_INT(it) if !mission_done => {
                    if usize::from(it.seq) == mission.len() {
                        mission.push((it.x, it.y, it.z));
                    }
                    let count = mission_count.unwrap_or(0);
                    if mission.len() >= usize::from(count) {
                        mission_done = true;
                        eprintln!("test_fsw: mission fetched: {mission:?}");
                        mav.send(&MavMessage::MISSION_ACK(MISSION_ACK_DATA {
                            target_system: 1,
                            target_component: 1,
                            mavtype: MavMissionResult::MAV_MISSION_ACCEPTED,
                            ..Default::default()
                        }));
                    } else {
                        mav.send(&MavMessage::MISSION_REQUEST_INT(MISSION_REQUEST_INT_DATA {
                            seq: mission.len() as u16,
                            target_system: 1,
                            target_component: 1,
                            ..Default::default()
                        }));
                    }
                }
                MavMessage::GLOBAL_POSITION_INT(GLOBAL_POSITION_INT_DATA {
                    time_boot_ms: t,
                    hdg,
                    ..
                }) => {
                    if hung {
                        continue;
                    }
                    // Lockstep: everything the bench sent up to this state is on the line now.
                    if let Some(s) = serial.as_mut() {
                        s.drain();
                    }
                    let t_s = f64::from(t) / 1000.0;
                    if t_s - last_log_s >= 1.0 {
                        last_log_s = t_s;
                        if let Some(s) = &serial {
                            eprintln!(
                                "test_fsw: t={t_s:.1}s frames={} no_target={} bad={} range={:?}",
                                s.frames, s.no_target, s.bad, s.last_range_m
                            );
                        }
                    }
                    let heading = *heading.get_or_insert(f32::from(hdg) / 100.0);
                    if let Some(at) = reopen_at_ms
                        && t >= at
                    {
                        reopen_at_ms = None;
                        match UdpSocket::bind("127.0.0.1:0").and_then(|s| {
                            s.set_read_timeout(Some(Duration::from_millis(50)))?;
                            Ok(s)
                        }) {
                            Ok(s) => {
                                eprintln!(
                                    "test_fsw: reopened the mavlink socket at t={t_s}s: {:?}",
                                    s.local_addr()
                                );
                                mav.sock = s;
                            }
                            Err(e) => eprintln!("test_fsw: reopening mavlink: {e}"),
                        }
                    }
                    if let Some(at) = forge_at_ms
                        && t >= at
                    {
                        eprintln!("test_fsw: forged stamp 4294967295 at t={t_s}s");
                        mav.send(&ack(u32::MAX));
                        forge_at_ms = None;
                    }
                    if a.mode == Mode::Reopen {
                        if (t1_ms..t2_ms).contains(&t)
                            && let Some(s) = serial.take()
                        {
                            eprintln!(
                                "test_fsw: closed the rs400 line at t={t_s}s after {} frames",
                                s.frames
                            );
                        } else if t >= t2_ms
                            && serial.is_none()
                            && let Some(path) = a.rs400.as_deref()
                        {
                            match Serial::open(path) {
                                Ok(s) => {
                                    eprintln!("test_fsw: reopened the rs400 line at t={t_s}s");
                                    serial = Some(s);
                                }
                                Err(e) => eprintln!("test_fsw: reopening {path}: {e}"),
                            }
                        }
                    }
                    match a.mode {
                        Mode::ExitMid if t >= t1_ms => {
                            eprintln!("test_fsw: exiting at t={t_s}s");
                            std::process::exit(0);
                        }
                        Mode::Hang if t >= t1_ms => {
                            eprintln!("test_fsw: hanging at t={t_s}s");
                            hung = true;
                        }
                        Mode::Turn if (t1_ms..t2_ms).contains(&t) => {
                            // 1535: everything ignored but the yaw rate.
                            mav.send(&setpoint(t, 1535, [0.0; 3], a.rate_dps.to_radians() as f32));
                        }
                        Mode::NanSetpoints if t >= t1_ms => {
                            mav.send(&setpoint(t, 1535, [0.0; 3], f32::NAN));
                            // A rejected setpoint may not count as an answer: acknowledge too.
                            mav.send(&ack(t));
                        }
                        Mode::WallClock if t >= t1_ms => {
                            let nanos = std::time::SystemTime::now()
                                .duration_since(std::time::UNIX_EPOCH)
                                .map_or(0, |d| d.subsec_nanos());
                            let rate = f64::from(nanos % 1000) / 1000.0 * a.rate_dps;
                            mav.send(&setpoint(t, 1535, [0.0; 3], rate.to_radians() as f32));
                        }
                        Mode::WildSetpoints if t >= t1_ms => {
                            mav.send(&setpoint(t, 1535, [0.0; 3], a.rate_dps.to_radians() as f32));
                        }
                        Mode::Dive => {
                            let h = heading.to_radians();
                            mav.send(&setpoint(
                                t,
                                4039,
                                [15.0 * h.cos(), 15.0 * h.sin(), 10.0],
                                0.0,
                            ));
                        }
                        Mode::Straight => {
                            let h = heading.to_radians();
                            // 4039: velocity only (position, accel, force, yaw, yaw rate ignored).
                            mav.send(&setpoint(
                                t,
                                4039,
                                [15.0 * h.cos(), 15.0 * h.sin(), 0.0],
                                0.0,
                            ));
                        }
                        // Answers nothing itself: its setpoints (OwnClock) go out on
                        // its own clock above, or it says nothing stamped at all.
                        Mode::OwnClock | Mode::Silent => {}
                        Mode::Garbage => {
                            mav.send_raw(&noise.bytes(48));
                            let junk = noise.bytes(24);
                            if let Some(s) = serial.as_mut() {
                                s.write(&junk);
                            }
                            mav.send(&ack(t));
                        }
                        _ => mav.send(&ack(t)),
                    }
                }
                _ => {}
            }
        }
        let _ = std::io::stderr().flush();
    }
}
