//! How frames leave the link: sequence numbers, the tick's batch (sent
//! together, one datagram of at most [`BATCH_DATAGRAM_BYTES`] at a time),
//! the sent/dropped counters and the outgoing half of the raw log.

use mavlink::dialects::common::MavMessage;
use mavlink::{MavHeader, Message};

use super::VehicleLink;
use super::codec;
use super::transport::SendOutcome;
use crate::wire::Direction;

/// Largest datagram a tick's batch fills before starting another (well under any MTU).
const BATCH_DATAGRAM_BYTES: usize = 1200;

/// The frames (and their names) a tick is collecting, sent together at its end.
pub(super) type Batch = Vec<(Vec<u8>, &'static str)>;

impl VehicleLink {
    /// Our header for the next frame (the sequence number wraps).
    pub(super) fn next_header(&mut self) -> MavHeader {
        let h = MavHeader {
            system_id: u32::from(self.cfg.system_id),
            component_id: self.cfg.component_id,
            sequence: self.sequence,
        };
        self.sequence = self.sequence.wrapping_add(1);
        h
    }

    /// Encodes and sends (or batches) one message.
    pub(super) fn send(&mut self, msg: MavMessage) {
        let header = self.next_header();
        let frame = codec::encode_v2(header, &msg);
        let decoded = if self.cfg.raw_log {
            format!("{msg:?}")
        } else {
            String::new()
        };
        self.put_out(&frame, msg.message_name(), decoded);
    }

    /// Sends (or batches) one encoded frame and records it in the raw log.
    pub(super) fn put_out(&mut self, frame: &[u8], name: &'static str, decoded: String) {
        // Every frame leaves here, so every frame is signed (with a key).
        let signed;
        let frame = match self.signer.as_mut() {
            Some(s) => {
                signed = s.sign(frame);
                &signed[..]
            }
            None => frame,
        };
        if let Some(frames) = self.batch.as_mut() {
            frames.push((frame.to_vec(), name));
        } else {
            let outcome = self.transport.send(frame);
            self.count_sent(&outcome, name);
        }
        self.log_raw(Direction::ToFsw, frame, name, decoded);
    }

    /// Sends the batch of the tick, in datagrams of at most `BATCH_DATAGRAM_BYTES`.
    pub(super) fn flush_batch(&mut self) {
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
}
