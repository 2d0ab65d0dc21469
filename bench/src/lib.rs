//! skybench: the bench library — scene format, the Rapier/Parry world, the real
//! RS400 beam, the airframe and its autopilot, the RS400 protocol and its
//! transports, the MAVLink vehicle link, and the [`rig`] that puts them on one
//! clock as the vehicle side of a closed loop. The CLI lives in
//! `skybench-harness`.
//!
//! Frames and units are fixed in [`frames`]: NED world frame, SI units,
//! radians inside; degrees only in scene files and on the command line. Sim
//! time is integer microseconds ([`time`]).
//!
//! # Embedding the bench
//!
//! A program with its own loop, supervisor or clock drives a [`rig::Rig`]
//! directly (the whole program is `examples/own_loop.rs`):
//!
//! ```no_run
//! use std::time::Duration;
//! use skybench::rig::{Rig, RigConfig};
//!
//! # fn main() -> Result<(), Box<dyn std::error::Error>> {
//! let scene = skybench::scene::load_file("scenes/paper/fig14-short.toml".as_ref())?;
//! let rig = Rig::new(&scene, &RigConfig::default())?; // lockstep, a new pty, UDP link
//! let _fsw = std::process::Command::new("my_fsw")
//!     .arg(rig.rs400_path())
//!     .arg(rig.mavlink_peer().unwrap_or_default())
//!     .spawn()?;
//! let mut rig = rig; // … wait for rig.mavlink_connected() with rig.connect_poll(…)
//! rig = rig.start()?;
//! for tick in 1..=1_000u64 {
//!     if let Some(stamp) = rig.publish_state() {
//!         while !rig.acknowledged(stamp) {
//!             rig.poll_link(Duration::from_millis(20));
//!         }
//!     }
//!     rig.service_line();
//!     let happened = rig.drain(); // shots with truth, traffic, faults, waypoints
//!     if happened.mission_complete {
//!         break;
//!     }
//!     rig.step(tick * 20_000);
//! }
//! let (report, _) = rig.finish();
//! println!("{} frames on the line", report.device.frames_sent);
//! # Ok(())
//! # }
//! ```
//!
//! The geometry, maths and MAVLink crates in this API are re-exported, so a user
//! needs no version of their own: [`parry3d`], [`nalgebra`], [`mavlink`].

#![warn(missing_docs)]

pub use mavlink;
pub use nalgebra;
pub use parry3d;

pub mod airframe;
pub mod beam;
mod errors;
pub mod faults;
pub mod frames;
pub mod input_file;
pub mod link;
pub mod mesh;
pub mod rig;
pub mod rs400;
pub mod scene;
pub mod sim;
pub mod time;
pub mod wire;
pub mod world;

pub use errors::error_chain;
