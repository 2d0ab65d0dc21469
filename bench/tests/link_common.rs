//! Shared test peer for the vehicle-link tests: a minimal flight software
//! written with the mavlink crate's codec over a real loopback UDP socket.
#![allow(dead_code, deprecated)]

use std::net::{SocketAddr, UdpSocket};
use std::time::{Duration, Instant};

use mavlink::dialects::common::{COMMAND_LONG_DATA, MavCmd, MavMessage};
use mavlink::{MavHeader, MavlinkReader};
use skybench::link::{LinkConfig, LinkEvent, VehicleLink, VehicleTelemetry};

/// A peer posing as flight software (system 1, component 196 = obstacle avoidance).
pub struct Peer {
    pub sock: UdpSocket,
    pub link_addr: SocketAddr,
    seq: u8,
}

/// COMMAND_LONG to the bench's autopilot (system 1, component 1), params 1–7.
pub fn command_long(command: MavCmd, p: [f32; 7]) -> MavMessage {
    MavMessage::COMMAND_LONG(COMMAND_LONG_DATA {
        param1: p[0],
        param2: p[1],
        param3: p[2],
        param4: p[3],
        param5: p[4],
        param6: p[5],
        param7: p[6],
        command,
        target_system: 1,
        target_component: 1,
        confirmation: 0,
    })
}

/// Telemetry at a sim time, vehicle heading `yaw_rad`.
pub fn tel(t_ms: u32, yaw_rad: f64) -> VehicleTelemetry {
    VehicleTelemetry {
        time_boot_ms: t_ms,
        position_ned: [100.0, 50.0, -80.0],
        velocity_ned: [15.0 * yaw_rad.cos(), 15.0 * yaw_rad.sin(), 0.0],
        yaw_rad,
        airspeed_mps: 15.0,
        groundspeed_mps: 15.0,
        heading_deg: yaw_rad.to_degrees().rem_euclid(360.0),
        lat_deg: 52.27,
        lon_deg: 10.53,
        alt_msl_m: 160.0,
        rel_alt_m: 80.0,
        time_unix_usec: 1_700_000_000_000_000 + u64::from(t_ms) * 1000,
        ..Default::default()
    }
}

/// A link on an ephemeral `udpin` port and a peer talking to it.
pub fn pair(cfg: LinkConfig) -> (VehicleLink, Peer) {
    let cfg = LinkConfig {
        address: "udpin:127.0.0.1:0".into(),
        ..cfg
    };
    let link = VehicleLink::open(cfg).expect("open link");
    let port = match link.address() {
        skybench::link::LinkAddress::UdpIn { port, .. } => *port,
        other => panic!("unexpected address {other}"),
    };
    assert_ne!(port, 0, "ephemeral port must be resolved");
    let sock = UdpSocket::bind("127.0.0.1:0").expect("bind peer");
    sock.set_nonblocking(true).expect("nonblocking");
    let link_addr: SocketAddr = format!("127.0.0.1:{port}").parse().expect("addr");
    (
        link,
        Peer {
            sock,
            link_addr,
            seq: 0,
        },
    )
}

impl Peer {
    /// Another socket talking to the same link (a second local process).
    pub fn another(&self) -> Peer {
        let sock = UdpSocket::bind("127.0.0.1:0").expect("bind another");
        sock.set_nonblocking(true).expect("nonblocking");
        Peer {
            sock,
            link_addr: self.link_addr,
            seq: 0,
        }
    }

    /// The socket's own address.
    pub fn addr(&self) -> SocketAddr {
        self.sock.local_addr().expect("local addr")
    }

    /// Encodes and sends one message to the link.
    pub fn send(&mut self, msg: &MavMessage) {
        let mut buf = Vec::new();
        let header = MavHeader {
            system_id: 1,
            component_id: 196,
            sequence: self.seq,
        };
        self.seq = self.seq.wrapping_add(1);
        mavlink::write_v2_msg(&mut buf, header, msg).expect("encode");
        self.sock.send_to(&buf, self.link_addr).expect("send");
    }

    /// Sends raw bytes as one datagram.
    pub fn send_raw(&self, bytes: &[u8]) {
        self.sock.send_to(bytes, self.link_addr).expect("send raw");
    }

    /// Every message waiting in the peer's socket, decoded with the mavlink crate.
    pub fn drain(&self) -> Vec<MavMessage> {
        let mut out = Vec::new();
        let mut buf = [0u8; 65536];
        while let Ok((n, _)) = self.sock.recv_from(&mut buf) {
            let mut reader = MavlinkReader::new(&buf[..n]);
            while let Ok((_h, m)) = reader.read_any_message::<MavMessage>() {
                out.push(m);
            }
        }
        out
    }

    /// Everything that arrives within a few milliseconds (loopback delivery is immediate).
    pub fn settle(&self) -> Vec<MavMessage> {
        std::thread::sleep(Duration::from_millis(5));
        self.drain()
    }

    /// Waits (bounded) until a message matching `pred` arrives; returns all drained.
    pub fn wait_for(&self, pred: impl Fn(&MavMessage) -> bool) -> Vec<MavMessage> {
        let deadline = Instant::now() + Duration::from_millis(500);
        let mut all = Vec::new();
        loop {
            all.extend(self.drain());
            if all.iter().any(&pred) || Instant::now() > deadline {
                return all;
            }
            std::thread::sleep(Duration::from_millis(1));
        }
    }
}

/// Polls the link until it has read something (bounded) and returns the events.
pub fn poll(link: &mut VehicleLink) -> Vec<LinkEvent> {
    link.poll_timeout(Duration::from_millis(200))
}
