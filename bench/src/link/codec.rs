//! MAVLink framing on byte buffers: finds frames (v1 and v2) in untrusted
//! bytes, checks CRCs, decodes the common dialect, and classifies the rest
//! (garbage, bad CRC, unknown id, malformed) so the link can count it.
//!
//! We frame ourselves instead of using `mavlink::MavlinkReader` because the
//! reader silently skips what it cannot decode; the bench must count every
//! kind of bad input and never block.

use mavlink::dialects::common::MavMessage;
use mavlink::{MavHeader, MavlinkVersion, Message};

/// MAVLink 2 start byte.
const STX_V2: u8 = 0xFD;
/// MAVLink 1 start byte.
const STX_V1: u8 = 0xFE;
/// MAVLink 2 header length including the start byte.
const V2_HEADER: usize = 10;
/// MAVLink 1 header length including the start byte.
const V1_HEADER: usize = 6;
/// MAVLink 2 signature length (present when incompat flag bit 0 is set).
const V2_SIGNATURE: usize = 13;
/// The only MAVLink 2 incompatibility flag defined (message is signed).
const IFLAG_SIGNED: u8 = 0x01;

/// One classified item found in a byte buffer.
#[derive(Debug)]
pub(crate) enum Scanned {
    /// A CRC-valid, decoded message.
    Message {
        header: MavHeader,
        msg: Box<MavMessage>,
        len: usize,
    },
    /// Bytes before any start marker (or a marker whose frame cannot be valid).
    Garbage(usize),
    /// A frame of a known id whose CRC does not match; only its start byte is consumed.
    BadCrc { id: u32 },
    /// A frame whose id the common dialect does not know (CRC cannot be checked).
    UnknownId { id: u32, len: usize },
    /// CRC valid but the payload does not decode (e.g. an enum value out of range).
    Malformed {
        id: u32,
        len: usize,
        reason: String,
        payload: Vec<u8>,
    },
}

/// Finds the next item at the start of `buf`. Returns `None` when `buf` holds
/// only the beginning of a frame (more bytes needed) or is empty.
pub(crate) fn next_item(buf: &[u8]) -> Option<Scanned> {
    let first = buf.first()?;
    if *first != STX_V2 && *first != STX_V1 {
        let skip = buf
            .iter()
            .position(|b| *b == STX_V2 || *b == STX_V1)
            .unwrap_or(buf.len());
        return Some(Scanned::Garbage(skip));
    }
    let (version, header_len, id, sig) = if *first == STX_V2 {
        if buf.len() < V2_HEADER {
            return None;
        }
        let incompat = buf[2];
        if incompat & !IFLAG_SIGNED != 0 {
            // Unknown incompatibility flags: the spec says drop the frame; we
            // cannot even trust its length, so resynchronise byte by byte.
            return Some(Scanned::Garbage(1));
        }
        let id = u32::from(buf[7]) | u32::from(buf[8]) << 8 | u32::from(buf[9]) << 16;
        let sig = if incompat & IFLAG_SIGNED != 0 {
            V2_SIGNATURE
        } else {
            0
        };
        (MavlinkVersion::V2, V2_HEADER, id, sig)
    } else {
        if buf.len() < V1_HEADER {
            return None;
        }
        (MavlinkVersion::V1, V1_HEADER, u32::from(buf[5]), 0)
    };
    let payload_len = usize::from(buf[1]);
    let crc_end = header_len + payload_len;
    let total = crc_end + 2 + sig;
    if buf.len() < total {
        return None;
    }
    if MavMessage::default_message_from_id(id).is_none() {
        return Some(Scanned::UnknownId { id, len: total });
    }
    let crc = mavlink::calculate_crc(&buf[1..crc_end], MavMessage::extra_crc(id));
    let got = u16::from_le_bytes([buf[crc_end], buf[crc_end + 1]]);
    if crc != got {
        return Some(Scanned::BadCrc { id });
    }
    let header = if version == MavlinkVersion::V2 {
        MavHeader {
            sequence: buf[4],
            system_id: u32::from(buf[5]),
            component_id: buf[6],
        }
    } else {
        MavHeader {
            sequence: buf[2],
            system_id: u32::from(buf[3]),
            component_id: buf[4],
        }
    };
    match MavMessage::parse(version, id, &buf[header_len..crc_end]) {
        Ok(msg) => Some(Scanned::Message {
            header,
            msg: Box::new(msg),
            len: total,
        }),
        Err(e) => Some(Scanned::Malformed {
            id,
            len: total,
            reason: e.to_string(),
            payload: buf[header_len..crc_end].to_vec(),
        }),
    }
}

/// Whether `buf` holds at least one CRC-valid frame of a known id (decodable or not:
/// a command number the dialect lacks is still MAVLink) that `accept` takes (with a
/// signing key: signed with it) — the test a source must pass to become the link's
/// peer: garbage or a port scan does not.
pub(crate) fn holds_message(buf: &[u8], accept: &dyn Fn(&[u8]) -> bool) -> bool {
    let mut at = 0;
    while at < buf.len() {
        match next_item(&buf[at..]) {
            Some(item @ (Scanned::Message { .. } | Scanned::Malformed { .. })) => {
                let n = consumed(&item).min(buf.len() - at);
                if accept(&buf[at..at + n]) {
                    return true;
                }
                at += n;
            }
            Some(item) => at += consumed(&item).min(buf.len() - at),
            None => return false,
        }
    }
    false
}

/// How many bytes of `buf` an item consumes.
pub(crate) fn consumed(item: &Scanned) -> usize {
    match item {
        Scanned::Message { len, .. }
        | Scanned::UnknownId { len, .. }
        | Scanned::Malformed { len, .. } => *len,
        Scanned::Garbage(n) => (*n).max(1),
        // Resynchronise just past the start byte: a corrupted length must not
        // swallow the good frames that follow.
        Scanned::BadCrc { .. } => 1,
    }
}

/// Serialises a message as a MAVLink 2 frame.
pub(crate) fn encode_v2(header: MavHeader, msg: &MavMessage) -> Vec<u8> {
    let mut out = Vec::with_capacity(64);
    // Writing to a Vec cannot fail; the error type only exists for real writers.
    if mavlink::write_v2_msg(&mut out, header, msg).is_err() {
        out.clear();
    }
    out
}

/// Serialises a raw payload as a MAVLink 2 frame. Used where the generated
/// types cannot represent the value (a COMMAND_ACK for a command number the
/// dialect does not know).
pub(crate) fn encode_raw_v2(header: MavHeader, id: u32, payload: &[u8], extra_crc: u8) -> Vec<u8> {
    // MAVLink 2 truncates trailing zero bytes of the payload (at least one byte stays).
    let mut len = payload.len().min(255);
    while len > 1 && payload[len - 1] == 0 {
        len -= 1;
    }
    let id_bytes = id.to_le_bytes();
    let mut out = Vec::with_capacity(V2_HEADER + len + 2);
    out.extend_from_slice(&[
        STX_V2,
        len as u8,
        0,
        0,
        header.sequence,
        header.system_id as u8,
        header.component_id,
        id_bytes[0],
        id_bytes[1],
        id_bytes[2],
    ]);
    out.extend_from_slice(&payload[..len]);
    let crc = mavlink::calculate_crc(&out[1..], extra_crc);
    out.extend_from_slice(&crc.to_le_bytes());
    out
}

#[cfg(test)]
mod tests {
    use super::*;
    use mavlink::dialects::common::HEARTBEAT_DATA;

    fn hb() -> Vec<u8> {
        encode_v2(
            MavHeader {
                system_id: 1,
                component_id: 1,
                sequence: 7,
            },
            &MavMessage::HEARTBEAT(HEARTBEAT_DATA::default()),
        )
    }

    #[test]
    fn decodes_own_frames_and_resyncs_after_garbage() {
        let mut buf = vec![0x00, 0x42, STX_V2];
        buf.extend(hb());
        let g = next_item(&buf).unwrap();
        assert!(matches!(g, Scanned::Garbage(2)));
        // A lone 0xFD followed by a valid frame: its "length" byte is 0xFD, so
        // the scanner waits for more or rejects it; never mistakes it for a message.
        let rest = &buf[2..];
        let it = next_item(rest);
        assert!(!matches!(it, Some(Scanned::Message { .. })));
        let m = next_item(&buf[3..]).unwrap();
        match m {
            Scanned::Message { header, msg, len } => {
                assert_eq!(header.sequence, 7);
                assert_eq!(len, buf.len() - 3);
                assert!(matches!(*msg, MavMessage::HEARTBEAT(_)));
            }
            other => panic!("expected a message, got {other:?}"),
        }
    }

    #[test]
    fn bad_crc_detected() {
        let mut f = hb();
        let n = f.len();
        f[n - 1] ^= 0xFF;
        assert!(matches!(next_item(&f), Some(Scanned::BadCrc { id: 0 })));
    }

    #[test]
    fn raw_encoder_matches_generated() {
        let header = MavHeader {
            system_id: 1,
            component_id: 1,
            sequence: 3,
        };
        let ours = encode_raw_v2(
            header,
            0,
            &[0, 0, 0, 0, 1, 0, 0, 4, 3],
            MavMessage::extra_crc(0),
        );
        assert!(matches!(next_item(&ours), Some(Scanned::Message { .. })));
    }
}
