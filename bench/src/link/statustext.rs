//! STATUSTEXT from the vehicle: how the bench says why it refused something
//! (a setpoint, a mode, a command), the way PX4's `mavlink_log_*` and
//! ArduPilot's `send_text` do. Long texts are cut into MAVLink 2 chunks
//! (`id`, `chunk_seq`); repeated texts of one kind are rate-limited in sim
//! time, so a 50 Hz stream of bad setpoints does not flood the link — the
//! next text of that kind says how many were held back.

use std::collections::BTreeMap;

use mavlink::dialects::common::{MavMessage, MavSeverity, STATUSTEXT_DATA};

use super::VehicleLink;

/// Bytes of text in one STATUSTEXT.
const CHUNK: usize = 50;
/// At most one rate-limited text per kind in this much sim time, ms.
pub const STATUSTEXT_INTERVAL_MS: u32 = 1000;

/// The rate limiter's memory: per kind, when its last text left and how many were held back since.
#[derive(Debug, Default)]
pub(super) struct TextLimiter {
    last_ms: BTreeMap<String, u32>,
    held: BTreeMap<String, u64>,
    /// Id of the last chunked text (0 = never chunked; wraps past 0).
    chunk_id: u16,
}

impl VehicleLink {
    /// Sends a STATUSTEXT now. Texts longer than 50 bytes go out in chunks
    /// that clients reassemble by `id`; a text is cut at character boundaries.
    pub fn send_statustext(&mut self, severity: MavSeverity, text: &str) {
        let chunks = split(text);
        let id = if chunks.len() > 1 {
            self.texts.chunk_id = self.texts.chunk_id.wrapping_add(1).max(1);
            self.texts.chunk_id
        } else {
            0
        };
        for (i, c) in chunks.iter().enumerate() {
            self.send(MavMessage::STATUSTEXT(STATUSTEXT_DATA {
                severity,
                text: c.as_str().into(),
                id,
                chunk_seq: u8::try_from(i).unwrap_or(u8::MAX),
            }));
        }
    }

    /// Sends a STATUSTEXT unless one of the same `kind` left less than
    /// [`STATUSTEXT_INTERVAL_MS`] of sim time ago; held-back texts are counted
    /// (`statustexts_held_back`) and announced with the next one of their kind.
    pub fn send_statustext_limited(&mut self, kind: &str, severity: MavSeverity, text: &str) {
        let now = self.now_ms;
        let due = self
            .texts
            .last_ms
            .get(kind)
            .is_none_or(|&t| now.saturating_sub(t) >= STATUSTEXT_INTERVAL_MS || now < t);
        if !due {
            *self.texts.held.entry(kind.to_string()).or_default() += 1;
            self.stats.statustexts_held_back += 1;
            return;
        }
        self.texts.last_ms.insert(kind.to_string(), now);
        match self.texts.held.remove(kind) {
            Some(n) if n > 0 => {
                self.send_statustext(severity, &format!("{text} (+{n} more)"));
            }
            _ => self.send_statustext(severity, text),
        }
    }
}

/// `text` cut into pieces of at most [`CHUNK`] bytes on character boundaries
/// (at least one piece).
fn split(text: &str) -> Vec<String> {
    let mut out = Vec::new();
    let mut cur = String::new();
    for ch in text.chars() {
        if cur.len() + ch.len_utf8() > CHUNK {
            out.push(std::mem::take(&mut cur));
        }
        cur.push(ch);
    }
    if !cur.is_empty() || out.is_empty() {
        out.push(cur);
    }
    // A chunked text whose last piece fills all 50 bytes has no NUL to end it:
    // an empty chunk tells the receiver it is complete.
    if out.len() > 1 && out.last().is_some_and(|c| c.len() == CHUNK) {
        out.push(String::new());
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn split_keeps_characters_whole() {
        assert_eq!(split(""), vec![String::new()]);
        assert_eq!(split("short").len(), 1);
        let long = "é".repeat(40); // 80 bytes
        let parts = split(&long);
        assert_eq!(parts.len(), 2);
        assert!(parts.iter().all(|p| p.len() <= CHUNK));
        assert_eq!(parts.concat(), long);
    }
}
