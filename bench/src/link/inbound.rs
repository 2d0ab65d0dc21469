//! The inbound side: framing received bytes (datagrams, or a byte stream
//! with a carry-over buffer), counting and logging what is rejected, and
//! dispatching each valid message to the part of the link that owns it.

use mavlink::dialects::common::MavMessage;
use mavlink::{MavHeader, Message};

use super::codec::{self, Scanned};
use super::peer::Verdict;
use super::setpoint::{self, Reject};
use super::signing::{self, Check};
use super::transport::Chunk;
use super::{VehicleLink, mission};
use crate::wire::Direction;

impl VehicleLink {
    /// Handles one received chunk: a whole datagram, the next piece of a byte stream, or
    /// a TCP connection. Only the peer's input is parsed (`link/peer.rs`).
    pub(super) fn receive(&mut self, chunk: Chunk) {
        match chunk {
            Chunk::Datagram { bytes, from } => self.receive_datagram(&bytes, from),
            Chunk::Stream(bytes) => match self.tcp_refusing {
                Some(from) => self.stranger_input(from, &bytes),
                None => self.receive_bytes(&bytes, false),
            },
            Chunk::Connected(from) => self.tcp_connected(from),
            Chunk::Refused(from) => {
                self.peers.stranger_connection(from, self.sim_ms());
                let peer = self.peers.report.peer.clone().unwrap_or_default();
                self.log_in(
                    &[],
                    "STRANGER",
                    format!(
                        "connection from {from} closed at once: the flight software's peer \
                         {peer} is connected"
                    ),
                );
            }
        }
    }

    /// Sim time of the latest state, ms (`None` before the first).
    pub(super) fn sim_ms(&self) -> Option<u32> {
        self.telemetry.as_ref().map(|t| t.time_boot_ms)
    }

    /// One UDP datagram: the peer's is parsed; before there is a peer, the first source
    /// with a valid frame becomes it; anyone else's is counted and recorded, not parsed.
    fn receive_datagram(&mut self, bytes: &[u8], from: std::net::SocketAddr) {
        match self.peers.classify(from) {
            Verdict::Peer => {}
            Verdict::Unlocked => {
                if self.holds_valid_frame(bytes) {
                    self.peers.lock(from, "udp", self.sim_ms());
                    self.transport.set_udp_peer(from);
                    tracing::info!("vehicle link: peer udp {from} (its first valid frame)");
                    self.log_in(
                        &[],
                        "PEER",
                        format!("locked to udp {from}: the first source of a valid frame"),
                    );
                }
            }
            Verdict::Stranger => {
                // The cheap test first: a /proc look only for a source that speaks MAVLink.
                if self.holds_valid_frame(bytes) && self.peers.owned(from, "udp") == Some(true) {
                    let why = "its socket is the spawned flight software's (or a \
                               descendant's): the flight software reopened its socket"
                        .to_string();
                    self.peers.change(from, "udp", self.sim_ms(), why.clone());
                    self.transport.set_udp_peer(from);
                    tracing::warn!("vehicle link: new peer udp {from}: {why}");
                    self.log_in(&[], "PEER", format!("changed to udp {from}: {why}"));
                } else {
                    self.stranger_input(from, bytes);
                    return;
                }
            }
        }
        self.receive_bytes(bytes, true);
    }

    /// tcpin: a client was accepted. The first is the peer; a later one (the old one
    /// closed) only if its socket is the flight software's, or when there is no process
    /// to check against.
    fn tcp_connected(&mut self, from: std::net::SocketAddr) {
        self.tcp_refusing = None;
        self.rx_stream.clear();
        let sim = self.sim_ms();
        match self.peers.peer() {
            None => {
                self.peers.lock(from, "tcp", sim);
                self.log_in(
                    &[],
                    "PEER",
                    format!("locked to tcp {from}: the first client"),
                );
            }
            Some(p) if p == from => {}
            Some(_) => {
                let why = match self.peers.owned(from, "tcp") {
                    Some(true) => "its socket is the spawned flight software's (or a \
                                   descendant's)"
                        .to_string(),
                    None => "the previous client closed its connection (no flight software \
                             process to check the new one against)"
                        .to_string(),
                    Some(false) => {
                        self.transport.drop_client();
                        self.tcp_refusing = Some(from);
                        self.peers.stranger_connection(from, sim);
                        self.log_in(
                            &[],
                            "STRANGER",
                            format!(
                                "connection from {from} closed: its socket is not the \
                                 flight software's"
                            ),
                        );
                        return;
                    }
                };
                self.peers.change(from, "tcp", sim, why.clone());
                tracing::warn!("vehicle link: new peer tcp {from}: {why}");
                self.log_in(&[], "PEER", format!("changed to tcp {from}: {why}"));
            }
        }
    }

    /// Whether a datagram may lock (or change) the peer: it holds a valid frame and, with
    /// a signing key, one signed with it and fresh (an unsigned sender, or one replaying a
    /// stale captured frame, cannot take the link on `udpin` before the flight software
    /// speaks).
    fn holds_valid_frame(&self, bytes: &[u8]) -> bool {
        match &self.signer {
            Some(s) => codec::holds_message(bytes, &|f| s.would_verify(f)),
            None => codec::holds_message(bytes, &|_| true),
        }
    }

    /// With a signing key: whether the frame `bytes` is refused (unsigned, badly signed,
    /// replayed), counted and recorded. Without a key nothing is refused.
    fn signing_refuses(&mut self, bytes: &[u8]) -> bool {
        let Some(signer) = self.signer.as_mut() else {
            return false;
        };
        let (kind, why) = match signer.check(bytes) {
            Check::Verified => {
                self.stats.signing.verified += 1;
                return false;
            }
            Check::Unsigned => {
                self.stats.signing.unsigned += 1;
                ("UNSIGNED", "not signed".to_string())
            }
            Check::BadSignature => {
                self.stats.signing.bad_signature += 1;
                (
                    "BAD_SIGNATURE",
                    "its signature is not the key's".to_string(),
                )
            }
            Check::Replayed(why) => {
                self.stats.signing.replayed += 1;
                ("REPLAYED", why)
            }
        };
        if self.stats.signing.refused() == 1 {
            tracing::warn!(
                "vehicle link: a {} frame dropped ({why}): the link requires \
                 MAVLink 2 signing with key {}; further refusals are counted",
                signing::frame_name(bytes),
                self.stats.signing.key_fingerprint.as_deref().unwrap_or("?")
            );
        }
        let decoded = format!(
            "{}: {why}; dropped (the link requires MAVLink 2 signing with key {})",
            signing::frame_name(bytes),
            self.stats.signing.key_fingerprint.as_deref().unwrap_or("?")
        );
        self.log_in(bytes, kind, decoded);
        true
    }

    /// Input from a stranger: counted, recorded with its source, never parsed.
    fn stranger_input(&mut self, from: std::net::SocketAddr, bytes: &[u8]) {
        self.peers
            .stranger_datagram(from, bytes.len(), self.sim_ms());
        if self.cfg.raw_log {
            let peer = self.peers.report.peer.clone().unwrap_or_default();
            self.log_in(
                bytes,
                "STRANGER",
                format!("from {from}: not the flight software's peer {peer}; ignored"),
            );
        }
    }

    /// Handles `bytes` as one datagram (`datagram`) or the next piece of the stream.
    pub(super) fn receive_bytes(&mut self, bytes: &[u8], datagram: bool) {
        if datagram {
            self.scan(bytes, true);
        } else {
            // A frame may straddle reads: keep the unfinished tail for the next piece.
            let mut buf = std::mem::take(&mut self.rx_stream);
            buf.extend_from_slice(bytes);
            let used = self.scan_prefix(&buf);
            buf.drain(..used);
            self.rx_stream = buf;
        }
    }

    /// Whether a message's target (None = broadcast, 0 = any) is this link.
    pub(super) fn is_for_us(&self, sys: Option<u8>, comp: Option<u8>) -> bool {
        sys.is_none_or(|s| s == 0 || s == self.cfg.system_id)
            && comp.is_none_or(|c| c == 0 || c == self.cfg.component_id)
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
                Scanned::Message { .. } | Scanned::Malformed { .. }
                    if self.signing_refuses(bytes) => {}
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
                    payload,
                    ..
                } => {
                    self.stats.malformed += 1;
                    self.log_in(bytes, "MALFORMED", format!("id {id}: {reason}"));
                    self.unsupported_command_fallback(id, &payload);
                }
            }
            at += n;
        }
        at
    }

    fn log_in(&mut self, bytes: &[u8], name: &str, decoded: String) {
        self.log_raw(Direction::FromFsw, bytes, name, decoded);
    }

    /// Counts one valid message, notes its sender and time, and dispatches it.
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
        self.judge_stamp(&msg);
        match msg {
            MavMessage::SET_POSITION_TARGET_LOCAL_NED(d) => {
                let r = setpoint::decode_local(&d, self.telemetry.as_ref(), &self.cfg.limits);
                self.setpoint_result(r, setpoint::uses_acceleration(d.type_mask.bits()));
            }
            MavMessage::SET_POSITION_TARGET_GLOBAL_INT(d) => {
                let r = setpoint::decode_global(&d, self.telemetry.as_ref(), &self.cfg.limits);
                self.setpoint_result(r, setpoint::uses_acceleration(d.type_mask.bits()));
            }
            MavMessage::SET_ATTITUDE_TARGET(d) => {
                let r = setpoint::decode_attitude(&d, &self.cfg.limits);
                self.attitude_result(r);
            }
            MavMessage::SET_ACTUATOR_CONTROL_TARGET(_) => self.reject_setpoint(Reject::new(
                "unsupported",
                "SET_ACTUATOR_CONTROL_TARGET is not flown: the bench's airframe has no actuators",
            )),
            MavMessage::COMMAND_LONG(d) => self.command_long(&d),
            MavMessage::COMMAND_INT(d) => self.command_int(&d),
            MavMessage::SET_MODE(d) => self.set_mode_message(&d),
            MavMessage::TIMESYNC(d) => self.timesync_received(d),
            MavMessage::MISSION_REQUEST_LIST(d) => self.send_mission_count(peer, d.mission_type),
            MavMessage::MISSION_REQUEST_INT(d) => {
                self.serve_item(d.seq, d.mission_type, peer, false)
            }
            MavMessage::MISSION_REQUEST(d) => self.serve_item(d.seq, d.mission_type, peer, true),
            MavMessage::MISSION_ACK(d) => {
                self.mission_ack_received(d.mavtype, d.mission_type, peer)
            }
            MavMessage::MISSION_COUNT(d) => self.upload_start(d.count, d.mission_type, peer),
            MavMessage::MISSION_ITEM_INT(d) => {
                let r = mission::from_item_int(&d);
                self.upload_item(d.seq, d.mission_type, r, peer, false);
            }
            MavMessage::MISSION_ITEM(d) => {
                let r = mission::from_item_float(&d);
                self.upload_item(d.seq, d.mission_type, r, peer, true);
            }
            MavMessage::MISSION_CLEAR_ALL(d) => self.mission_clear_all(peer, d.mission_type),
            MavMessage::MISSION_SET_CURRENT(d) => self.mission_set_current_received(d.seq),
            MavMessage::PARAM_REQUEST_LIST(_) => self.param_request_list(),
            MavMessage::PARAM_REQUEST_READ(d) => self.param_request_read(&d, peer),
            MavMessage::PARAM_SET(d) => self.param_set(&d, peer),
            MavMessage::FILE_TRANSFER_PROTOCOL(d) => self.ftp_received(&d, peer),
            MavMessage::PING(d) => self.ping_received(&d, peer),
            _ => {}
        }
    }
}
