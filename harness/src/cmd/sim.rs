//! `skybench sim`: open-loop simulation.

use std::process::ExitCode;

/// Arguments of `skybench sim`.
#[derive(clap::Args)]
pub struct SimArgs {}

/// Runs `skybench sim`.
pub fn run(_a: SimArgs) -> anyhow::Result<ExitCode> {
    anyhow::bail!("sim is being built")
}
