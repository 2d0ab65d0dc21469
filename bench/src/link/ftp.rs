//! MAVLink FTP (FILE_TRANSFER_PROTOCOL), refused: the bench has no file
//! system to serve, and does not announce the FTP capability. Clients still
//! try it (MAVProxy fetches `@PARAM/param.pck` by FTP first whatever the
//! capabilities say), so every request is answered at once with a NAK the
//! clients understand, and they fall back to the PARAM_* protocol instead of
//! waiting for a timeout.
// Every MAVLink literal ends in `..Default::default()` (see `health.rs`).
#![allow(clippy::needless_update)]

use mavlink::dialects::common::{FILE_TRANSFER_PROTOCOL_DATA, MavMessage};

use super::VehicleLink;

/// Reply opcodes.
const OP_ACK: u8 = 128;
const OP_NAK: u8 = 129;

/// Request opcodes the refusal distinguishes (see the MAVLink FTP spec).
const OP_TERMINATE_SESSION: u8 = 1;
const OP_RESET_SESSIONS: u8 = 2;
const OP_LIST_DIRECTORY: u8 = 3;
const OP_OPEN_FILE_RO: u8 = 4;
const OP_READ_FILE: u8 = 5;
const OP_CREATE_FILE: u8 = 6;
const OP_WRITE_FILE: u8 = 7;
const OP_REMOVE_FILE: u8 = 8;
const OP_CREATE_DIRECTORY: u8 = 9;
const OP_REMOVE_DIRECTORY: u8 = 10;
const OP_OPEN_FILE_WO: u8 = 11;
const OP_TRUNCATE_FILE: u8 = 12;
const OP_RENAME: u8 = 13;
const OP_CALC_FILE_CRC32: u8 = 14;
const OP_BURST_READ_FILE: u8 = 15;

/// NAK error codes.
const ERR_INVALID_SESSION: u8 = 4;
const ERR_UNKNOWN_COMMAND: u8 = 7;
const ERR_FILE_NOT_FOUND: u8 = 10;

/// The answer to a request opcode: ACK (nothing to reset) or NAK with an error.
fn answer(opcode: u8) -> (u8, Option<u8>) {
    match opcode {
        // No session is ever open: resetting them all trivially succeeds.
        OP_RESET_SESSIONS => (OP_ACK, None),
        OP_TERMINATE_SESSION | OP_READ_FILE | OP_WRITE_FILE | OP_TRUNCATE_FILE
        | OP_BURST_READ_FILE => (OP_NAK, Some(ERR_INVALID_SESSION)),
        OP_LIST_DIRECTORY | OP_OPEN_FILE_RO | OP_CREATE_FILE | OP_REMOVE_FILE
        | OP_CREATE_DIRECTORY | OP_REMOVE_DIRECTORY | OP_OPEN_FILE_WO | OP_RENAME
        | OP_CALC_FILE_CRC32 => (OP_NAK, Some(ERR_FILE_NOT_FOUND)),
        _ => (OP_NAK, Some(ERR_UNKNOWN_COMMAND)),
    }
}

impl VehicleLink {
    /// FILE_TRANSFER_PROTOCOL: answered (to the sender, as clients match the
    /// reply's target) with the request's session, `seq + 1` and `req_opcode`.
    pub(super) fn ftp_received(&mut self, d: &FILE_TRANSFER_PROTOCOL_DATA, peer: (u8, u8)) {
        let p = &d.payload;
        let seq = u16::from_le_bytes([p[0], p[1]]);
        let (session, opcode) = (p[2], p[3]);
        // A reply of ours (opcodes ≥ 128) echoed back is not a request.
        if opcode >= OP_ACK {
            return;
        }
        let (reply, error) = answer(opcode);
        let mut payload = [0u8; 251];
        payload[..2].copy_from_slice(&seq.wrapping_add(1).to_le_bytes());
        payload[2] = session;
        payload[3] = reply;
        payload[5] = opcode;
        if let Some(e) = error {
            payload[4] = 1; // size: one byte of data, the error code
            payload[12] = e;
        }
        self.stats.ftp_refused += u64::from(reply == OP_NAK);
        self.send(MavMessage::FILE_TRANSFER_PROTOCOL(
            FILE_TRANSFER_PROTOCOL_DATA {
                target_network: 0,
                target_system: peer.0,
                target_component: peer.1,
                payload,
                ..Default::default()
            },
        ));
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn opens_are_not_found_and_unknown_opcodes_unknown() {
        assert_eq!(answer(OP_OPEN_FILE_RO), (OP_NAK, Some(ERR_FILE_NOT_FOUND)));
        assert_eq!(
            answer(OP_BURST_READ_FILE),
            (OP_NAK, Some(ERR_INVALID_SESSION))
        );
        assert_eq!(answer(OP_RESET_SESSIONS), (OP_ACK, None));
        assert_eq!(answer(99), (OP_NAK, Some(ERR_UNKNOWN_COMMAND)));
    }
}
