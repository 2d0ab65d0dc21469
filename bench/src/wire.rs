//! Bytes on a link and which way they went — one vocabulary for the RS400 line,
//! the MAVLink vehicle link and the evidence, always seen from the flight
//! software under test.

use serde::{Deserialize, Serialize};

use crate::time::SimTimeUs;

/// Which way bytes travelled on a link, seen from the flight software under test.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Direction {
    /// From the bench to the flight software (range frames, replies, vehicle state).
    ToFsw,
    /// From the flight software to the bench (host commands, setpoints, commands).
    FromFsw,
}

impl Direction {
    /// The name used in evidence records (`to_fsw`, `from_fsw`).
    pub fn as_str(self) -> &'static str {
        match self {
            Direction::ToFsw => "to_fsw",
            Direction::FromFsw => "from_fsw",
        }
    }
}

/// Bytes that passed a line at one sim time, as they passed.
#[derive(Debug, Clone, PartialEq, Eq, Serialize)]
pub struct WireChunk {
    /// Sim time of the first byte, µs.
    pub t_us: SimTimeUs,
    /// Which way.
    pub direction: Direction,
    /// The bytes.
    pub bytes: Vec<u8>,
}
