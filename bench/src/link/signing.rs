//! MAVLink 2 message signing on the vehicle link: the secret key, signing what
//! the bench sends, and verifying what its peer sends (signature and freshness).
//!
//! The peer lock (`peer.rs`) is by address: a process that can send from the
//! peer's address is the peer. With a shared key the link also asks that every
//! frame prove it was made by someone holding the key, and that it is new — a
//! captured frame sent again is refused. The format is the MAVLink 2 spec's
//! (and pymavlink's, MAVProxy's, PX4's, ArduPilot's):
//!
//! ```text
//! frame     = header (incompat flag 0x01 set) ‖ payload ‖ CRC ‖ link_id ‖ timestamp[6] ‖ signature[6]
//! signature = SHA-256(key[32] ‖ header ‖ payload ‖ CRC ‖ link_id ‖ timestamp)[..6]
//! timestamp = 10 µs units since 2015-01-01 00:00:00 UTC, 48 bits, little-endian
//! ```
//!
//! The timestamps follow the **wall clock**, not sim time: a receiver such as
//! pymavlink compares them with its own clock and refuses a new stream more than
//! a minute behind it. This is the one place the link reads a clock; nothing of
//! it reaches the link's sim-time behaviour.

use std::collections::BTreeMap;
use std::fmt;
use std::path::{Path, PathBuf};
use std::time::{SystemTime, UNIX_EPOCH};

use mavlink::Message;
use mavlink::dialects::common::MavMessage;
use serde::Serialize;
use sha2::{Digest, Sha256};

/// MAVLink 2 header length (start byte included).
const V2_HEADER: usize = 10;
/// link_id ‖ timestamp ‖ signature.
const SIGNATURE_BLOCK: usize = 13;
/// The incompatibility flag of a signed frame.
const IFLAG_SIGNED: u8 = 0x01;
/// 2015-01-01 00:00:00 UTC in Unix seconds: the signing timestamp's epoch.
const EPOCH_2015_UNIX_S: u64 = 1_420_070_400;
/// How far behind the newest timestamp a new stream may start, in 10 µs units
/// (one minute: the spec's, and pymavlink's `6000*1000`).
const NEW_STREAM_WINDOW: u64 = 6_000_000;
/// Streams (sysid, compid, link_id) whose last timestamp is remembered. Only the
/// peer's input is checked, and a flight software has a handful; past this a new
/// stream is refused rather than forgetting one (forgetting would open a replay).
const STREAMS_TRACKED: usize = 64;

/// A 32-byte MAVLink 2 signing secret. Its `Debug` shows only the fingerprint,
/// and it is never serialised: the key must not reach JSON, evidence or logs.
#[derive(Clone, PartialEq, Eq)]
pub struct SigningKey([u8; 32]);

impl fmt::Debug for SigningKey {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "SigningKey({})", self.fingerprint())
    }
}

/// Why a key file could not be used; the message names the file.
#[derive(Debug, thiserror::Error)]
#[error("MAVLink signing key file {}: {why}", path.display())]
pub struct KeyFileError {
    /// The file.
    pub path: PathBuf,
    /// What is wrong with it.
    pub why: String,
}

impl SigningKey {
    /// The key itself.
    pub fn from_bytes(key: [u8; 32]) -> Self {
        SigningKey(key)
    }

    /// MAVProxy's `signing setup PASSPHRASE`: the key is SHA-256 of the passphrase.
    pub fn from_passphrase(passphrase: &str) -> Self {
        SigningKey(Sha256::digest(passphrase.as_bytes()).into())
    }

    /// A key file's text: exactly 64 hex digits are the key itself; anything else
    /// is a passphrase (MAVProxy's convention). Surrounding whitespace and the final
    /// newline are not part of either.
    pub fn parse(text: &str) -> Result<Self, String> {
        let t = text.trim();
        if t.is_empty() {
            return Err("empty: expected 64 hex digits (the 32-byte key) or a passphrase".into());
        }
        if t.lines().nth(1).is_some() {
            return Err(
                "more than one line: expected 64 hex digits (the 32-byte key) or a one-line \
                 passphrase"
                    .into(),
            );
        }
        if t.len() == 64 && t.bytes().all(|b| b.is_ascii_hexdigit()) {
            let mut key = [0u8; 32];
            for (i, k) in key.iter_mut().enumerate() {
                // Two ASCII hex digits: checked above, so this cannot fail.
                *k = u8::from_str_radix(&t[2 * i..2 * i + 2], 16).unwrap_or(0);
            }
            return Ok(SigningKey(key));
        }
        Ok(Self::from_passphrase(t))
    }

    /// Reads a key file (a regular file of at most 4 KiB of UTF-8; see [`Self::parse`]).
    pub fn from_file(path: &Path) -> Result<Self, KeyFileError> {
        let fail = |why: String| KeyFileError {
            path: path.to_path_buf(),
            why,
        };
        let bytes = crate::input_file::read(path, crate::input_file::InputKind::SigningKey)
            .map_err(|e| fail(e.to_string()))?;
        let text = std::str::from_utf8(&bytes)
            .map_err(|e| fail(format!("not UTF-8 text ({e}): a passphrase must be text")))?;
        Self::parse(text).map_err(fail)
    }

    /// What may be shown of the key: the first 8 hex digits of SHA-256(key).
    pub fn fingerprint(&self) -> String {
        Sha256::digest(self.0)[..4]
            .iter()
            .map(|b| format!("{b:02x}"))
            .collect()
    }

    /// The 6-byte signature of `signed` (the frame up to and including the timestamp).
    pub fn signature(&self, signed: &[u8]) -> [u8; 6] {
        let mut h = Sha256::new();
        h.update(self.0);
        h.update(signed);
        let d = h.finalize();
        let mut s = [0u8; 6];
        s.copy_from_slice(&d[..6]);
        s
    }

    /// Whether `frame` (one whole MAVLink frame) is a MAVLink 2 frame signed with this
    /// key. The timestamp is not judged (see [`Signer::check`]).
    pub fn signs(&self, frame: &[u8]) -> bool {
        signed_parts(frame).is_some_and(|(signed, sig)| self.signature(signed) == sig)
    }
}

/// A signed frame's signed part and its signature; `None` when it is not a signed
/// MAVLink 2 frame.
fn signed_parts(frame: &[u8]) -> Option<(&[u8], [u8; 6])> {
    if frame.len() < V2_HEADER + 2 + SIGNATURE_BLOCK
        || frame[0] != 0xFD
        || frame[2] & IFLAG_SIGNED == 0
    {
        return None;
    }
    let n = frame.len();
    let mut sig = [0u8; 6];
    sig.copy_from_slice(&frame[n - 6..]);
    Some((&frame[..n - 6], sig))
}

/// What signing saw on the link: the evidence's counters (the key appears only as
/// its fingerprint).
#[derive(Debug, Clone, Default, PartialEq, Eq, Serialize)]
pub struct SigningStats {
    /// The key's fingerprint (first 8 hex digits of SHA-256(key)); `None`: the link
    /// does not sign (signed frames are then accepted unverified).
    pub key_fingerprint: Option<String>,
    /// Frames from the peer whose signature and timestamp were good.
    pub verified: u64,
    /// Frames dropped because they were not signed (MAVLink 1, or MAVLink 2 without
    /// the signature).
    pub unsigned: u64,
    /// Frames dropped because their signature is not the key's.
    pub bad_signature: u64,
    /// Frames dropped because their timestamp is not newer than their stream's last
    /// (a replay), or a new stream starts more than a minute in the past.
    pub replayed: u64,
}

impl SigningStats {
    /// Frames refused by signing, all kinds.
    pub fn refused(&self) -> u64 {
        self.unsigned + self.bad_signature + self.replayed
    }

    /// One line for a summary: `key 1a2b3c4d: 120 verified; dropped 3 unsigned, …`;
    /// `None` without a key.
    pub fn describe(&self) -> Option<String> {
        let key = self.key_fingerprint.as_deref()?;
        Some(format!(
            "key {key}: {} frames verified; dropped {} unsigned, {} bad signature, {} replayed",
            self.verified, self.unsigned, self.bad_signature, self.replayed
        ))
    }
}

/// The verdict on one received frame.
#[derive(Debug, Clone, PartialEq, Eq)]
pub(super) enum Check {
    /// Signed with the key, fresh.
    Verified,
    /// Not signed.
    Unsigned,
    /// Signed, but not with the key (or altered).
    BadSignature,
    /// Signed with the key, but not fresh: why.
    Replayed(String),
}

/// The link's signing state: the key, our outgoing timestamp, and the last
/// timestamp of each incoming stream.
#[derive(Debug)]
pub(super) struct Signer {
    key: SigningKey,
    /// Our link id in the signature block.
    link_id: u8,
    /// The last timestamp we signed with (ours strictly increase).
    sent: u64,
    /// The newest timestamp accepted from the peer.
    newest_in: u64,
    /// Last timestamp by (sysid, compid, link_id).
    streams: BTreeMap<(u8, u8, u8), u64>,
}

/// Now, in signing units (10 µs since 2015-01-01 UTC); 0 for a clock before 2015.
fn wall_timestamp() -> u64 {
    let us = SystemTime::now()
        .duration_since(UNIX_EPOCH)
        .map_or(0, |d| d.as_micros());
    let since = us.saturating_sub(u128::from(EPOCH_2015_UNIX_S) * 1_000_000) / 10;
    u64::try_from(since).unwrap_or(u64::MAX) & 0xFFFF_FFFF_FFFF
}

impl Signer {
    pub(super) fn new(key: SigningKey, link_id: u8) -> Self {
        Signer {
            key,
            link_id,
            sent: 0,
            newest_in: 0,
            streams: BTreeMap::new(),
        }
    }

    pub(super) fn key(&self) -> &SigningKey {
        &self.key
    }

    /// Our next timestamp: the wall clock, but always past the last one (several
    /// frames per 10 µs, or a clock stepped back, must not repeat a timestamp).
    fn next_timestamp(&mut self) -> u64 {
        self.sent = wall_timestamp().max(self.sent + 1);
        self.sent
    }

    /// `frame` (an unsigned MAVLink 2 frame of ours) signed: the incompat flag set, the
    /// CRC recomputed over the new header, the signature block appended. Anything that
    /// is not such a frame is returned as it is.
    pub(super) fn sign(&mut self, frame: &[u8]) -> Vec<u8> {
        if frame.len() < V2_HEADER + 2 || frame[0] != 0xFD || frame[2] & IFLAG_SIGNED != 0 {
            return frame.to_vec();
        }
        let crc_end = V2_HEADER + usize::from(frame[1]);
        if frame.len() < crc_end + 2 {
            return frame.to_vec();
        }
        let id = u32::from(frame[7]) | u32::from(frame[8]) << 8 | u32::from(frame[9]) << 16;
        let mut out = Vec::with_capacity(crc_end + 2 + SIGNATURE_BLOCK);
        out.extend_from_slice(&frame[..crc_end]);
        // The flag is part of the CRC'd header.
        out[2] |= IFLAG_SIGNED;
        let crc = mavlink::calculate_crc(&out[1..crc_end], MavMessage::extra_crc(id));
        out.extend_from_slice(&crc.to_le_bytes());
        out.push(self.link_id);
        let ts = self.next_timestamp();
        out.extend_from_slice(&ts.to_le_bytes()[..6]);
        let sig = self.key.signature(&out);
        out.extend_from_slice(&sig);
        out
    }

    /// Judges one received frame (the whole frame, CRC already checked) and, when it
    /// is verified, records its timestamp (a second copy is then a replay).
    pub(super) fn check(&mut self, frame: &[u8]) -> Check {
        match self.judge(frame) {
            Ok((stream, ts)) => {
                self.streams.insert(stream, ts);
                self.newest_in = self.newest_in.max(ts);
                Check::Verified
            }
            Err(c) => c,
        }
    }

    /// Whether [`Self::check`] would verify `frame`, without recording anything: the
    /// test a source must pass to become the peer (a stale captured frame does not).
    pub(super) fn would_verify(&self, frame: &[u8]) -> bool {
        self.judge(frame).is_ok()
    }

    /// The verdict on `frame`: its stream and timestamp when it is signed with the key
    /// and fresh. The signature is checked before the timestamp, so a forged frame
    /// cannot move a stream's timestamp forward and lock the real sender out.
    fn judge(&self, frame: &[u8]) -> Result<((u8, u8, u8), u64), Check> {
        let Some((signed, sig)) = signed_parts(frame) else {
            return Err(Check::Unsigned);
        };
        if self.key.signature(signed) != sig {
            return Err(Check::BadSignature);
        }
        let n = signed.len();
        let link_id = signed[n - 7];
        let mut ts = [0u8; 8];
        ts[..6].copy_from_slice(&signed[n - 6..]);
        let ts = u64::from_le_bytes(ts);
        let stream = (frame[5], frame[6], link_id);
        match self.streams.get(&stream) {
            Some(last) if ts <= *last => Err(Check::Replayed(format!(
                "timestamp {ts} is not newer than the last of stream sys {} comp {} \
                 link {link_id} ({last})",
                stream.0, stream.1
            ))),
            Some(_) => Ok((stream, ts)),
            None => {
                // A new stream must start near now: within a minute of the newest
                // timestamp seen and of our own clock (pymavlink's rule).
                let reference = self.newest_in.max(wall_timestamp()).max(self.sent);
                if ts + NEW_STREAM_WINDOW < reference {
                    return Err(Check::Replayed(format!(
                        "a new stream (sys {} comp {} link {link_id}) starting at timestamp \
                         {ts}, more than a minute before {reference}",
                        stream.0, stream.1
                    )));
                }
                if self.streams.len() >= STREAMS_TRACKED {
                    return Err(Check::Replayed(format!(
                        "a new stream (sys {} comp {} link {link_id}) beyond the \
                         {STREAMS_TRACKED} tracked",
                        stream.0, stream.1
                    )));
                }
                Ok((stream, ts))
            }
        }
    }
}

/// The name of a message id (for the raw log of a refused frame).
pub(super) fn frame_name(frame: &[u8]) -> &'static str {
    let id = match frame.first() {
        Some(0xFD) if frame.len() >= V2_HEADER => {
            u32::from(frame[7]) | u32::from(frame[8]) << 8 | u32::from(frame[9]) << 16
        }
        Some(0xFE) if frame.len() >= 6 => u32::from(frame[5]),
        _ => return "?",
    };
    MavMessage::default_message_from_id(id).map_or("?", |m| m.message_name())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_hex_key_is_the_key_and_anything_else_a_passphrase() {
        let hex = "00112233445566778899aabbccddeeff00112233445566778899AABBCCDDEEFF\n";
        let k = SigningKey::parse(hex).expect("hex key");
        assert_eq!(k.0[1], 0x11);
        assert_eq!(k.0[31], 0xFF);
        // MAVProxy: sha256(passphrase).
        let p = SigningKey::parse("correct horse\n").expect("passphrase");
        assert_eq!(p, SigningKey::from_passphrase("correct horse"));
        assert!(SigningKey::parse(" \n").is_err());
        assert!(SigningKey::parse("a\nb").is_err());
        assert_eq!(format!("{k:?}").len(), "SigningKey()".len() + 8);
    }

    #[test]
    fn own_frames_verify_and_a_replay_does_not() {
        let key = SigningKey::from_passphrase("k");
        let mut tx = Signer::new(key.clone(), 7);
        let mut rx = Signer::new(key, 0);
        let frame = super::super::codec::encode_v2(
            mavlink::MavHeader::default(),
            &MavMessage::HEARTBEAT(Default::default()),
        );
        let signed = tx.sign(&frame);
        assert_eq!(signed.len(), frame.len() + SIGNATURE_BLOCK);
        assert_eq!(rx.check(&signed), Check::Verified);
        assert!(matches!(rx.check(&signed), Check::Replayed(_)));
        assert_eq!(rx.check(&frame), Check::Unsigned);
        let mut other = Signer::new(SigningKey::from_passphrase("other"), 7);
        assert_eq!(rx.check(&other.sign(&frame)), Check::BadSignature);
    }
}
