//! Which of the flight software's stamps the lockstep rule may trust. A
//! lockstep-aware flight software copies the `time_boot_ms` of the state it
//! acted on; a flight software that knows nothing of the bench stamps its own
//! uptime (MAVSDK does), which looks like an answer to every state and would
//! silently stop the gating. So a stamp counts only if it is one the link
//! sent: not ahead of the latest state, and (within the recent window) equal
//! to a state's stamp. Anything else is counted, and the first one is kept
//! with the reason, so the run can say why it stopped trusting.

use std::collections::VecDeque;

use mavlink::Message;
use mavlink::dialects::common::MavMessage;
use serde::Serialize;

use super::VehicleLink;

/// State stamps remembered for matching (5 s of 50 Hz ticks).
const STAMPS_REMEMBERED: usize = 256;

/// The first acknowledgement the link refused to trust, for the run's report.
#[derive(Debug, Clone, PartialEq, Eq, Serialize)]
pub struct UntrustedAck {
    /// The message that carried it.
    pub message: String,
    /// Its `time_boot_ms`.
    pub stamp_ms: u32,
    /// The latest state's stamp when it arrived (`None`: no state sent yet).
    pub sim_ms: Option<u32>,
    /// Why it was not trusted.
    pub why: String,
}

/// The stamps of the states sent recently, oldest first.
#[derive(Debug, Default)]
pub(super) struct SentStamps {
    recent: VecDeque<u32>,
}

impl SentStamps {
    /// A state stamped `ms` left.
    pub(super) fn sent(&mut self, ms: u32) {
        if self.recent.back() == Some(&ms) {
            return;
        }
        if self.recent.len() >= STAMPS_REMEMBERED {
            self.recent.pop_front();
        }
        self.recent.push_back(ms);
    }

    /// Why `stamp` is not an answer to a state the link sent, or `None` if it is.
    fn distrust(&self, stamp: u32) -> Option<String> {
        let Some(&latest) = self.recent.back() else {
            return Some("no state has been sent yet".into());
        };
        if stamp > latest {
            return Some(format!(
                "ahead of the bench's sim time ({latest} ms): the flight software stamps \
                 its own clock"
            ));
        }
        let oldest = self.recent.front().copied().unwrap_or(latest);
        if stamp >= oldest && !self.recent.contains(&stamp) {
            return Some(
                "not the stamp of any state the bench sent: the flight software stamps its \
                 own clock"
                    .into(),
            );
        }
        None
    }
}

impl VehicleLink {
    /// Takes the `time_boot_ms` a message carries as an acknowledgement if it can be
    /// trusted; counts (and keeps the first of) those that cannot.
    pub(super) fn judge_stamp(&mut self, msg: &MavMessage) {
        let Some(stamp) = fsw_time_boot_ms(msg) else {
            return;
        };
        match self.sent_stamps.distrust(stamp) {
            None => {
                self.stats.fsw_time_boot_ms =
                    Some(self.stats.fsw_time_boot_ms.map_or(stamp, |m| m.max(stamp)));
            }
            Some(why) => {
                self.stats.acks_untrusted += 1;
                if self.stats.first_untrusted_ack.is_none() {
                    tracing::warn!(
                        message = msg.message_name(),
                        stamp_ms = stamp,
                        "vehicle link: time_boot_ms {stamp} not trusted as a lockstep \
                         acknowledgement: {why}"
                    );
                    self.stats.first_untrusted_ack = Some(UntrustedAck {
                        message: msg.message_name().to_string(),
                        stamp_ms: stamp,
                        sim_ms: self.sent_stamps.recent.back().copied(),
                        why,
                    });
                }
            }
        }
    }
}

/// The `time_boot_ms` a message from the flight software carries, if any.
fn fsw_time_boot_ms(msg: &MavMessage) -> Option<u32> {
    match msg {
        MavMessage::SET_POSITION_TARGET_LOCAL_NED(d) => Some(d.time_boot_ms),
        MavMessage::SET_POSITION_TARGET_GLOBAL_INT(d) => Some(d.time_boot_ms),
        MavMessage::SET_ATTITUDE_TARGET(d) => Some(d.time_boot_ms),
        MavMessage::SYSTEM_TIME(d) => Some(d.time_boot_ms),
        MavMessage::NAMED_VALUE_FLOAT(d) => Some(d.time_boot_ms),
        MavMessage::NAMED_VALUE_INT(d) => Some(d.time_boot_ms),
        MavMessage::DEBUG(d) => Some(d.time_boot_ms),
        MavMessage::POSITION_TARGET_LOCAL_NED(d) => Some(d.time_boot_ms),
        MavMessage::POSITION_TARGET_GLOBAL_INT(d) => Some(d.time_boot_ms),
        _ => None,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn only_stamps_of_sent_states_are_trusted() {
        let mut s = SentStamps::default();
        assert!(s.distrust(0).is_some(), "nothing sent yet");
        for ms in (0..=100).step_by(20) {
            s.sent(ms);
        }
        assert_eq!(s.distrust(100), None);
        assert_eq!(s.distrust(40), None);
        assert!(s.distrust(120).unwrap().contains("ahead"));
        assert!(s.distrust(57).unwrap().contains("not the stamp"));
    }

    #[test]
    fn stamps_older_than_the_window_are_stale_not_untrusted() {
        let mut s = SentStamps::default();
        for i in 0..(STAMPS_REMEMBERED as u32 + 10) {
            s.sent(i * 20);
        }
        // Older than anything remembered: an old answer, not another clock.
        assert_eq!(s.distrust(3), None);
        assert!(s.distrust(u32::MAX).is_some());
    }
}
