//! skybench: the bench library — scene format, the Rapier/Parry world, the real
//! RS400 beam, the airframe and its autopilot, the RS400 protocol and its
//! transports. The CLI lives in `skybench-harness`.
//!
//! Frames and units are fixed in [`frames`]: NED world frame, SI units,
//! radians inside; degrees only in scene files and on the command line.

pub mod airframe;
pub mod beam;
mod errors;
pub mod faults;
pub mod frames;
pub mod link;
pub mod mesh;
pub mod rs400;
pub mod scene;
pub mod sim;
pub mod time;
pub mod wire;
pub mod world;

pub use errors::error_chain;
