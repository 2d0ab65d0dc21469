//! The closed-loop engine behind `skybench run` and `skybench serve`: the
//! bench's rig (simulation, RS400 line, vehicle link) on one clock (realtime or
//! lockstep), the flight software supervised as a child process, and the stop
//! conditions. See `docs/closed-loop.md`.

mod clock;
pub mod closed_loop;
pub mod config;
pub mod fsw;
pub mod outcome;
mod proctree;
pub mod record;

pub use closed_loop::{exe_dir, run, run_observed};
pub use config::{ClockChoice, ClockMode, DEFAULT_MAVLINK, FswSpec, Rs400Port, RunConfig};
pub use outcome::{
    ClockDecision, EndReason, LineTiming, Observer, Ready, Recorded, RunError, RunOutcome, Status,
};
