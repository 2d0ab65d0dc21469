//! The mission server: serving the mission to the flight software
//! (MISSION_REQUEST_LIST → COUNT → items → ACK), receiving uploads with their
//! re-requests and timeouts, and the current item (MISSION_SET_CURRENT,
//! DO_SET_MISSION_CURRENT, MISSION_START). The items themselves are in `mission`.
//!
//! `mission_type` is honoured: the bench has no geofence and no rally points,
//! so FENCE and RALLY downloads have 0 items, an empty upload or clear is
//! accepted and a non-empty one refused (MAV_MISSION_UNSUPPORTED), as PX4
//! answers without fences. The ArduPilot personality serves **home as item 0**
//! (as ArduPilot does): the wire's sequence numbers are the bench's plus one,
//! and an uploaded item 0 (home) is not a waypoint.

use mavlink::dialects::common::{
    MISSION_ACK_DATA, MISSION_COUNT_DATA, MISSION_CURRENT_DATA, MISSION_REQUEST_DATA,
    MISSION_REQUEST_INT_DATA, MavMessage, MavMissionResult, MavMissionType, MavResult, MavSeverity,
};

use super::command::Command;
use super::mission::MissionItem;
use super::mode::FlightMode;
use super::personality::Autopilot;
use super::{LinkEvent, VehicleLink};

/// Sim time without an answer after which a mission-upload request is repeated, ms.
const UPLOAD_RETRY_MS: u32 = 250;
/// Re-requests of one item before an upload is abandoned.
const UPLOAD_MAX_RETRIES: u8 = 5;

/// Upload in progress (flight software → link).
#[derive(Debug, Clone)]
pub(super) struct Upload {
    /// Who is uploading (system, component).
    peer: (u8, u8),
    /// Announced count.
    count: u16,
    /// Items received so far, in order.
    items: Vec<MissionItem>,
    /// Sim time (ms) of the last request we sent.
    last_request_ms: u32,
    /// Re-requests sent for the current item.
    retries: u8,
    /// Whether the peer spoke MISSION_ITEM (legacy) rather than MISSION_ITEM_INT.
    legacy: bool,
}

impl Upload {
    /// The next sequence number wanted.
    fn next(&self) -> u16 {
        self.items.len() as u16
    }
}

impl VehicleLink {
    /// Sequence numbers on the wire are the bench's plus this (1 when home is item 0).
    pub(super) fn wire_offset(&self) -> u16 {
        match self.cfg.autopilot {
            Autopilot::ArduPilot => 1,
            _ => 0,
        }
    }

    /// A wire sequence number as the bench's mission index (ArduPilot's home, 0, maps to 0).
    pub(super) fn bench_seq(&self, wire: u16) -> u16 {
        wire.saturating_sub(self.wire_offset())
    }

    /// Items on the wire: the mission, plus home for ArduPilot.
    fn wire_count(&self) -> u16 {
        let n = self.mission.len() + usize::from(self.wire_offset());
        n.min(usize::from(u16::MAX)) as u16
    }

    /// Sets the home the ArduPilot personality serves as mission item 0 (the
    /// rig gives the t = 0 position at home altitude). Without it, item 0 is
    /// the vehicle's current position at home altitude.
    pub fn set_mission_home(&mut self, lat_deg: f64, lon_deg: f64, alt_msl_m: f64) {
        self.mission_home = Some(MissionItem::waypoint(0, lat_deg, lon_deg, alt_msl_m, 0.0));
    }

    /// ArduPilot's item 0: home, NAV_WAYPOINT in frame GLOBAL (altitude MSL).
    fn home_item(&self) -> MissionItem {
        self.mission_home
            .clone()
            .unwrap_or_else(|| match self.telemetry {
                Some(t) => {
                    MissionItem::waypoint(0, t.lat_deg, t.lon_deg, t.alt_msl_m - t.rel_alt_m, 0.0)
                }
                None => MissionItem::waypoint(0, 0.0, 0.0, 0.0, 0.0),
            })
    }

    /// MISSION_CURRENT: the current item as the wire numbers it, and the wire's item count.
    pub(super) fn mission_current_message(&self) -> MavMessage {
        MavMessage::MISSION_CURRENT(MISSION_CURRENT_DATA {
            seq: self.mission_current.saturating_add(self.wire_offset()),
            total: self.wire_count(),
            ..Default::default()
        })
    }

    /// MISSION_REQUEST_LIST: announce how many items we serve (0 for fences and rally points).
    pub(super) fn send_mission_count(&mut self, peer: (u8, u8), mission_type: MavMissionType) {
        let count = match mission_type {
            MavMissionType::MAV_MISSION_TYPE_MISSION => self.wire_count(),
            _ => 0,
        };
        self.send(MavMessage::MISSION_COUNT(MISSION_COUNT_DATA {
            count,
            target_system: peer.0,
            target_component: peer.1,
            mission_type,
            ..Default::default()
        }));
    }

    /// MISSION_REQUEST_INT (or legacy MISSION_REQUEST): one item, or INVALID_SEQUENCE.
    pub(super) fn serve_item(
        &mut self,
        seq: u16,
        mission_type: MavMissionType,
        peer: (u8, u8),
        legacy: bool,
    ) {
        let off = self.wire_offset();
        let item = match mission_type {
            MavMissionType::MAV_MISSION_TYPE_MISSION if off == 1 && seq == 0 => {
                Some(self.home_item())
            }
            MavMissionType::MAV_MISSION_TYPE_MISSION => seq
                .checked_sub(off)
                .and_then(|i| self.mission.get(usize::from(i)))
                .cloned(),
            _ => None,
        };
        let Some(mut it) = item else {
            self.mission_ack(
                peer,
                MavMissionResult::MAV_MISSION_INVALID_SEQUENCE,
                mission_type,
            );
            return;
        };
        let current = seq >= off && seq - off == self.mission_current;
        it.seq = seq;
        let msg = if legacy {
            it.to_item_float(current, peer)
        } else {
            it.to_item_int(current, peer)
        };
        self.send(msg);
    }

    /// MISSION_ACK from the peer: the end of its download, or it cancelled its upload.
    pub(super) fn mission_ack_received(
        &mut self,
        result: MavMissionResult,
        mission_type: MavMissionType,
        peer: (u8, u8),
    ) {
        if self.upload.as_ref().is_some_and(|u| u.peer == peer) {
            // The uploader cancelled.
            self.upload = None;
            self.stats.mission_upload_failures += 1;
        } else if result == MavMissionResult::MAV_MISSION_ACCEPTED
            && mission_type == MavMissionType::MAV_MISSION_TYPE_MISSION
        {
            self.stats.mission_downloads += 1;
        }
    }

    /// MISSION_COUNT: an upload begins (count 0 is an empty mission, accepted at
    /// once). Fences and rally points: empty is accepted, anything else refused.
    pub(super) fn upload_start(
        &mut self,
        count: u16,
        mission_type: MavMissionType,
        peer: (u8, u8),
    ) {
        if mission_type != MavMissionType::MAV_MISSION_TYPE_MISSION {
            if count == 0 {
                self.mission_ack(peer, MavMissionResult::MAV_MISSION_ACCEPTED, mission_type);
            } else {
                self.stats.mission_upload_failures += 1;
                self.send_statustext(
                    MavSeverity::MAV_SEVERITY_WARNING,
                    &format!(
                        "{}: the bench has none; upload refused",
                        type_name(mission_type)
                    ),
                );
                self.mission_ack(
                    peer,
                    MavMissionResult::MAV_MISSION_UNSUPPORTED,
                    mission_type,
                );
            }
            return;
        }
        if count == 0 {
            self.upload = None;
            self.stats.mission_uploads += 1;
            self.mission_ack(peer, MavMissionResult::MAV_MISSION_ACCEPTED, mission_type);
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

    /// MISSION_ITEM_INT (or legacy MISSION_ITEM) during an upload.
    pub(super) fn upload_item(
        &mut self,
        seq: u16,
        mission_type: MavMissionType,
        item: Result<MissionItem, MavMissionResult>,
        peer: (u8, u8),
        legacy: bool,
    ) {
        let off = self.wire_offset();
        let Some(u) = self.upload.as_mut() else {
            return;
        };
        if u.peer != peer || mission_type != MavMissionType::MAV_MISSION_TYPE_MISSION {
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
                    let mut items = std::mem::take(&mut u.items);
                    self.upload = None;
                    self.stats.mission_uploads += 1;
                    self.mission_ack(
                        peer,
                        MavMissionResult::MAV_MISSION_ACCEPTED,
                        MavMissionType::MAV_MISSION_TYPE_MISSION,
                    );
                    // ArduPilot's item 0 is home, not a waypoint: the mission starts at 1.
                    let skip = usize::from(off).min(items.len());
                    items.drain(..skip);
                    for (i, it) in items.iter_mut().enumerate() {
                        it.seq = u16::try_from(i).unwrap_or(u16::MAX);
                    }
                    self.events
                        .push(LinkEvent::Command(Command::MissionUploaded(items)));
                } else {
                    self.request_next();
                }
            }
            Err(code) => {
                self.upload = None;
                self.stats.mission_upload_failures += 1;
                self.mission_ack(peer, code, MavMissionType::MAV_MISSION_TYPE_MISSION);
            }
        }
    }

    /// MISSION_CLEAR_ALL: an empty mission, accepted (and any upload dropped);
    /// fences and rally points are already empty; ALL clears the mission too.
    pub(super) fn mission_clear_all(&mut self, peer: (u8, u8), mission_type: MavMissionType) {
        self.mission_ack(peer, MavMissionResult::MAV_MISSION_ACCEPTED, mission_type);
        if matches!(
            mission_type,
            MavMissionType::MAV_MISSION_TYPE_MISSION | MavMissionType::MAV_MISSION_TYPE_ALL
        ) {
            self.upload = None;
            self.events
                .push(LinkEvent::Command(Command::MissionUploaded(Vec::new())));
        }
    }

    /// Each tick: repeat an unanswered upload request, or give up after the last retry.
    pub(super) fn upload_timeouts(&mut self) {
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
            self.mission_ack(
                peer,
                MavMissionResult::MAV_MISSION_OPERATION_CANCELLED,
                MavMissionType::MAV_MISSION_TYPE_MISSION,
            );
        } else {
            self.request_next();
        }
    }

    /// MISSION_SET_CURRENT: accepted for an item we have, counted as rejected otherwise.
    pub(super) fn mission_set_current_received(&mut self, wire_seq: u16) {
        let seq = self.bench_seq(wire_seq);
        if usize::from(seq) < self.mission.len() {
            self.set_mission_current(seq);
            self.mission_current_changed = true;
            self.events
                .push(LinkEvent::Command(Command::MissionSetCurrent { seq }));
        } else {
            self.stats.mission_set_current_rejected += 1;
        }
    }

    /// MAV_CMD_DO_SET_MISSION_CURRENT (param1 = item).
    pub(super) fn do_set_mission_current(&mut self, wire_seq: f32) -> MavResult {
        if !wire_seq.is_finite() || !(0.0..65536.0).contains(&wire_seq) {
            return MavResult::MAV_RESULT_DENIED;
        }
        let seq = self.bench_seq(wire_seq as u16);
        if usize::from(seq) >= self.mission.len() {
            return MavResult::MAV_RESULT_DENIED;
        }
        self.set_mission_current(seq);
        self.mission_current_changed = true;
        self.events
            .push(LinkEvent::Command(Command::MissionSetCurrent { seq }));
        MavResult::MAV_RESULT_ACCEPTED
    }

    /// MAV_CMD_MISSION_START (param1 = first item): also switches the reported mode to Auto.
    pub(super) fn mission_start(&mut self, first: f32) -> MavResult {
        let first = if first.is_finite() && (0.0..65536.0).contains(&first) {
            self.bench_seq(first as u16)
        } else {
            0
        };
        if usize::from(first) >= self.mission.len() {
            return MavResult::MAV_RESULT_DENIED;
        }
        self.mode = FlightMode::Auto;
        self.set_mission_current(first);
        self.events.push(LinkEvent::Command(Command::MissionStart {
            first_seq: first,
        }));
        MavResult::MAV_RESULT_ACCEPTED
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
                mission_type: MavMissionType::MAV_MISSION_TYPE_MISSION,
            })
        } else {
            MavMessage::MISSION_REQUEST_INT(MISSION_REQUEST_INT_DATA {
                seq,
                target_system: peer.0,
                target_component: peer.1,
                mission_type: MavMissionType::MAV_MISSION_TYPE_MISSION,
            })
        };
        self.send(msg);
    }

    fn mission_ack(
        &mut self,
        peer: (u8, u8),
        result: MavMissionResult,
        mission_type: MavMissionType,
    ) {
        self.send(MavMessage::MISSION_ACK(MISSION_ACK_DATA {
            target_system: peer.0,
            target_component: peer.1,
            mavtype: result,
            mission_type,
            ..Default::default()
        }));
    }
}

/// A plan type as STATUSTEXT names it.
fn type_name(t: MavMissionType) -> &'static str {
    match t {
        MavMissionType::MAV_MISSION_TYPE_FENCE => "Geofence",
        MavMissionType::MAV_MISSION_TYPE_RALLY => "Rally points",
        _ => "Plan",
    }
}
