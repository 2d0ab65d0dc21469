//! The closed-loop engine behind `skybench run` and `skybench serve`: the
//! simulation, the RS400 line and the MAVLink vehicle link on one clock
//! (realtime or lockstep), the flight software supervised as a child process,
//! and the stop conditions. See `docs/closed-loop.md`.

pub mod closed_loop;
pub mod fsw;
pub mod offboard;
pub mod record;
pub mod vehicle;

pub use closed_loop::{
    ClockMode, EndReason, FswSpec, LineTiming, Observer, Ready, Recorded, Rs400Port, RunConfig,
    RunError, RunOutcome, Status, run, run_observed,
};
