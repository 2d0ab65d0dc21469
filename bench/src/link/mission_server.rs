//! The mission server: serving the mission to the flight software
//! (MISSION_REQUEST_LIST → COUNT → items → ACK), receiving uploads with their
//! re-requests and timeouts, and the current item (MISSION_SET_CURRENT,
//! DO_SET_MISSION_CURRENT, MISSION_START). The items themselves are in `mission`.

use mavlink::dialects::common::{
    MISSION_ACK_DATA, MISSION_COUNT_DATA, MISSION_REQUEST_DATA, MISSION_REQUEST_INT_DATA,
    MavMessage, MavMissionResult, MavResult,
};

use super::command::Command;
use super::mission::MissionItem;
use super::mode::FlightMode;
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
    /// MISSION_REQUEST_LIST: announce how many items we serve.
    pub(super) fn send_mission_count(&mut self, peer: (u8, u8)) {
        let count = self.mission.len().min(u16::MAX as usize) as u16;
        self.send(MavMessage::MISSION_COUNT(MISSION_COUNT_DATA {
            count,
            target_system: peer.0,
            target_component: peer.1,
            ..Default::default()
        }));
    }

    /// MISSION_REQUEST_INT (or legacy MISSION_REQUEST): one item, or INVALID_SEQUENCE.
    pub(super) fn serve_item(&mut self, seq: u16, peer: (u8, u8), legacy: bool) {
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

    /// MISSION_ACK from the peer: the end of its download, or it cancelled its upload.
    pub(super) fn mission_ack_received(&mut self, result: MavMissionResult, peer: (u8, u8)) {
        if self.upload.as_ref().is_some_and(|u| u.peer == peer) {
            // The uploader cancelled.
            self.upload = None;
            self.stats.mission_upload_failures += 1;
        } else if result == MavMissionResult::MAV_MISSION_ACCEPTED {
            self.stats.mission_downloads += 1;
        }
    }

    /// MISSION_COUNT: an upload begins (count 0 is an empty mission, accepted at once).
    pub(super) fn upload_start(&mut self, count: u16, peer: (u8, u8)) {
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

    /// MISSION_ITEM_INT (or legacy MISSION_ITEM) during an upload.
    pub(super) fn upload_item(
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

    /// MISSION_CLEAR_ALL: an empty mission, accepted (and any upload dropped).
    pub(super) fn mission_clear_all(&mut self, peer: (u8, u8)) {
        self.upload = None;
        self.mission_ack(peer, MavMissionResult::MAV_MISSION_ACCEPTED);
        self.events
            .push(LinkEvent::Command(Command::MissionUploaded(Vec::new())));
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
            self.mission_ack(peer, MavMissionResult::MAV_MISSION_OPERATION_CANCELLED);
        } else {
            self.request_next();
        }
    }

    /// MISSION_SET_CURRENT: accepted for an item we have, counted as rejected otherwise.
    pub(super) fn mission_set_current_received(&mut self, seq: u16) {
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
    pub(super) fn do_set_mission_current(&mut self, seq: f32) -> MavResult {
        if !seq.is_finite() || seq < 0.0 || seq as usize >= self.mission.len() {
            return MavResult::MAV_RESULT_DENIED;
        }
        self.set_mission_current(seq as u16);
        self.mission_current_changed = true;
        self.events
            .push(LinkEvent::Command(Command::MissionSetCurrent {
                seq: seq as u16,
            }));
        MavResult::MAV_RESULT_ACCEPTED
    }

    /// MAV_CMD_MISSION_START (param1 = first item): also switches the reported mode to Auto.
    pub(super) fn mission_start(&mut self, first: f32) -> MavResult {
        let first = if first.is_finite() && first >= 0.0 {
            first as u16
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
                ..Default::default()
            })
        } else {
            MavMessage::MISSION_REQUEST_INT(MISSION_REQUEST_INT_DATA {
                seq,
                target_system: peer.0,
                target_component: peer.1,
                ..Default::default()
            })
        };
        self.send(msg);
    }

    fn mission_ack(&mut self, peer: (u8, u8), result: MavMissionResult) {
        self.send(MavMessage::MISSION_ACK(MISSION_ACK_DATA {
            target_system: peer.0,
            target_component: peer.1,
            mavtype: result,
            ..Default::default()
        }));
    }
}
