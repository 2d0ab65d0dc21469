//! Serial line settings (baud, data bits, parity, stop bits) of the RS400 line:
//! the line's own concept, which the scene's `[sensor.line]` table fills and the
//! profile, pacer and ports read.

use std::path::PathBuf;

/// Parity of a serial line.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Parity {
    /// No parity bit.
    None,
    /// Even parity.
    Even,
    /// Odd parity.
    Odd,
}

/// Serial line settings (8N1 at 9600 baud by default).
#[derive(Debug, Clone, PartialEq)]
pub struct SerialLine {
    /// Baud rate, bit/s.
    pub baud: u32,
    /// Data bits per character (5–8).
    pub data_bits: u8,
    /// Parity.
    pub parity: Parity,
    /// Stop bits (1 or 2).
    pub stop_bits: u8,
    /// Protocol profile file, if not the built-in one (already resolved against the
    /// scene's directory by the loader, which also loads it into the scene's `sensor.protocol`).
    pub profile: Option<PathBuf>,
}
