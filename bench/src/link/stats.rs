//! What the link reports about itself for the run's evidence: counters and
//! the raw record of every message (or rejected byte run) on the wire.

use std::collections::BTreeMap;

use serde::Serialize;

use super::VehicleLink;
use crate::wire::Direction;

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
    /// Highest trusted `time_boot_ms` the flight software sent (a stamp of a state the
    /// link sent).
    pub fsw_time_boot_ms: Option<u32>,
    /// Stamps not trusted as acknowledgements (ahead of sim time, or from another clock).
    pub acks_untrusted: u64,
    /// The first of them, with the reason.
    pub first_untrusted_ack: Option<super::UntrustedAck>,
    /// Setpoints (and attitude targets) rejected, by kind (`non-finite`, `frame`, `mode`, …).
    pub setpoint_rejects: BTreeMap<String, u64>,
    /// SET_ATTITUDE_TARGET messages passed on (also counted in `setpoints_accepted`).
    pub attitude_targets_accepted: u64,
    /// Accepted setpoints whose acceleration part was not flown.
    pub setpoint_acceleration_ignored: u64,
    /// Rate-limited STATUSTEXTs held back (announced with the next of their kind).
    pub statustexts_held_back: u64,
    /// Mode requests refused (a mode the bench does not fly, unknown, or not available now).
    pub mode_requests_refused: u64,
    /// PARAM_SETs applied (the value held changed, or already was the one asked for).
    pub param_sets_accepted: u64,
    /// PARAM_SETs refused (wrong type, NaN, out of range, read-only); reason in `last_reject_reason`.
    pub param_sets_rejected: u64,
    /// PARAM_REQUEST_READs and PARAM_SETs for a name or index the autopilot does not have.
    pub param_unknown: u64,
    /// MAVLink FTP requests refused with a NAK.
    pub ftp_refused: u64,
}

impl VehicleLink {
    /// Records one message (or rejected byte run) in the raw log, if `raw_log` is on.
    pub(super) fn log_raw(
        &mut self,
        direction: Direction,
        bytes: &[u8],
        name: &str,
        decoded: String,
    ) {
        if self.cfg.raw_log {
            self.raw.push(RawRecord {
                direction,
                time_boot_ms: self.now_ms,
                bytes: bytes.to_vec(),
                name: name.to_string(),
                decoded,
            });
        }
    }
}
