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
    /// Message name, or GARBAGE / BAD_CRC / UNKNOWN_ID / MALFORMED / STRANGER /
    /// UNSIGNED / BAD_SIGNATURE / REPLAYED (…).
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
    /// Who talked to the link: the flight software's peer, changes of peer, strangers.
    pub peer: super::PeerReport,
    /// MAVLink 2 signing: the key's fingerprint and the frames refused, by kind.
    pub signing: super::SigningStats,
    /// Raw-log records not kept (a cap of [`RawBudget`] was reached), and their bytes.
    pub raw_log_dropped: u64,
    /// Bytes of the records not kept.
    pub raw_log_dropped_bytes: u64,
}

/// Raw-log records of rejected input (garbage, bad CRC, unknown ids, malformed frames,
/// strangers) kept over the whole run, in bytes (record overhead included). A flood of
/// junk is evidence, but not evidence worth unbounded memory: past this it is counted.
pub const RAW_REJECTED_CAP_BYTES: usize = 8 << 20;
/// Raw-log records kept before the first state (the connect phase, when a flight
/// software that has not connected yet can only be flooding), in bytes.
pub const RAW_BEFORE_START_CAP_BYTES: usize = 8 << 20;
/// Raw-log records held between two drains, in bytes: the backstop for a caller that
/// drains rarely.
pub const RAW_HELD_CAP_BYTES: usize = 32 << 20;

/// What the raw log has used of its caps.
#[derive(Debug, Default)]
pub(super) struct RawBudget {
    /// Bytes held since the last drain.
    held: usize,
    /// Bytes of rejected-input records kept in the run.
    rejected: usize,
    /// Bytes kept before the first state.
    before_start: usize,
    /// Records (and bytes) dropped since the last announcement.
    dropped_since_drain: (u64, u64),
    /// Sim time of the last announcement (at most one a second: a flood that lasts the
    /// whole run must not fill the log with announcements either).
    announced_ms: Option<u32>,
}

/// Names of the records of rejected input.
fn is_rejected(name: &str) -> bool {
    matches!(
        name,
        "GARBAGE"
            | "BAD_CRC"
            | "UNKNOWN_ID"
            | "MALFORMED"
            | "STRANGER"
            | "UNSIGNED"
            | "BAD_SIGNATURE"
            | "REPLAYED"
    )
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
        if !self.cfg.raw_log {
            return;
        }
        let size = std::mem::size_of::<RawRecord>() + bytes.len() + name.len() + decoded.len();
        let b = &mut self.raw_budget;
        let rejected = is_rejected(name);
        let started = self.telemetry.is_some();
        if b.held + size > RAW_HELD_CAP_BYTES
            || (rejected && b.rejected + size > RAW_REJECTED_CAP_BYTES)
            || (!started && b.before_start + size > RAW_BEFORE_START_CAP_BYTES)
        {
            if self.stats.raw_log_dropped == 0 {
                tracing::warn!(
                    "vehicle link: raw log cap reached ({name} record at {} ms): further \
                     records of its kind are counted, not kept",
                    self.now_ms
                );
            }
            self.stats.raw_log_dropped += 1;
            self.stats.raw_log_dropped_bytes += bytes.len() as u64;
            b.dropped_since_drain.0 += 1;
            b.dropped_since_drain.1 += bytes.len() as u64;
            return;
        }
        b.held += size;
        if rejected {
            b.rejected += size;
        }
        if !started {
            b.before_start += size;
        }
        self.raw.push(RawRecord {
            direction,
            time_boot_ms: self.now_ms,
            bytes: bytes.to_vec(),
            name: name.to_string(),
            decoded,
        });
    }

    /// The raw log is being drained: says in it what was dropped since the last note
    /// (so the evidence shows the gap), and frees the held budget.
    pub(super) fn raw_drained(&mut self) {
        let b = &mut self.raw_budget;
        b.held = 0;
        let due = b
            .announced_ms
            .is_none_or(|t| self.now_ms >= t.saturating_add(1000));
        if b.dropped_since_drain.0 > 0 && due {
            b.announced_ms = Some(self.now_ms);
            let (n, bytes) = std::mem::take(&mut b.dropped_since_drain);
            self.raw.push(RawRecord {
                direction: Direction::FromFsw,
                time_boot_ms: self.now_ms,
                bytes: Vec::new(),
                name: "RAW_LOG_DROPPED".into(),
                decoded: format!(
                    "{n} records ({bytes} bytes on the wire) not kept: raw-log caps \
                     {RAW_REJECTED_CAP_BYTES} B of rejected input per run, \
                     {RAW_BEFORE_START_CAP_BYTES} B before the first state, \
                     {RAW_HELD_CAP_BYTES} B between drains (all drops are counted in \
                     raw_log_dropped; this note comes at most once a second of sim time)"
                ),
            });
        }
    }
}
