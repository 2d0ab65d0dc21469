//! The RS400 byte protocol, its profiles, line timing and transports.
//!
//! - [`profile`]: the protocol as data (built-in `bench/profiles/rs400.toml`, user overrides).
//! - [`codec`]: frame encoding and the tolerant streaming decoder.
//! - `load`: [`Profile::load`] and [`Profile::validate`] — merge over the built-in profile,
//!   the profile's rules and the codec's frame round trip (above both, so neither imports the other).
//! - [`host`]: parser of host commands.
//! - [`device`]: the emulated device's state machine (no I/O).
//! - [`SerialLine`]: the line's settings (baud, framing) that a scene gives and a profile defaults.
//! - [`line`]: baud pacing and the line-capacity check.
//! - [`transport`]: pty and real serial ports and their reconnects (what to write, and when, is the pump's: [`crate::rig`]).

mod codec;
mod device;
mod host;
mod line;
mod load;
mod profile;
mod serial_line;
mod transport;

pub use codec::*;
pub use device::*;
pub use host::*;
pub use line::*;
pub use profile::*;
pub use serial_line::{Parity, SerialLine};
pub use transport::*;
