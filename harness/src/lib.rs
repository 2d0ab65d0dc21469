//! `skybench-harness` library: the parts of the CLI that other binaries and tests reuse.

pub mod campaign;
pub mod cli;
pub mod evidence;
pub mod output;
pub mod paper;
pub mod plot;
pub mod report;
pub mod runner;
pub mod score;
pub mod signals;
pub mod suite;
