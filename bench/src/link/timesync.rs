//! TIMESYNC in sim time: the link answers the flight software's requests,
//! and matches replies to its own requests — a lockstep acknowledgement for
//! flight software that stamps nothing else with `time_boot_ms`.

use std::collections::VecDeque;

use mavlink::dialects::common::{MavMessage, TIMESYNC_DATA};

use super::VehicleLink;

/// TIMESYNC requests remembered for matching replies.
const TIMESYNC_REMEMBERED: usize = 64;

/// Our outstanding requests and the latest sim time a reply acknowledged.
#[derive(Debug, Default)]
pub(super) struct Timesync {
    /// `ts1` of our recent requests (ns of sim time), oldest first.
    sent: VecDeque<i64>,
    /// Latest sim time (ms) whose request the flight software answered.
    acked_ms: Option<u32>,
}

impl Timesync {
    /// Whether a reply to a request stamped at or after `time_boot_ms` has arrived.
    pub(super) fn acknowledged(&self, time_boot_ms: u32) -> bool {
        self.acked_ms.is_some_and(|t| t >= time_boot_ms)
    }
}

impl VehicleLink {
    /// Sends a TIMESYNC request stamped with the current sim time and remembers it.
    pub(super) fn timesync_request(&mut self) {
        let ts1 = i64::from(self.now_ms) * 1_000_000;
        if self.timesync.sent.len() >= TIMESYNC_REMEMBERED {
            self.timesync.sent.pop_front();
        }
        self.timesync.sent.push_back(ts1);
        self.send(MavMessage::TIMESYNC(TIMESYNC_DATA {
            tc1: 0,
            ts1,
            ..Default::default()
        }));
    }

    /// TIMESYNC from the flight software: a request to answer, or a reply to match.
    pub(super) fn timesync_received(&mut self, d: TIMESYNC_DATA) {
        if d.tc1 == 0 {
            // A request: answer with our (sim) time.
            let tc1 = i64::from(self.now_ms) * 1_000_000;
            self.send(MavMessage::TIMESYNC(TIMESYNC_DATA {
                tc1,
                ts1: d.ts1,
                ..Default::default()
            }));
        } else if self.timesync.sent.contains(&d.ts1) {
            let ms = (d.ts1 / 1_000_000).clamp(0, i64::from(u32::MAX)) as u32;
            self.timesync.acked_ms = Some(self.timesync.acked_ms.map_or(ms, |m| m.max(ms)));
        } else {
            self.stats.timesync_unmatched += 1;
        }
    }
}
