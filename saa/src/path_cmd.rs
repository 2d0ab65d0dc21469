//! `saa path`: A* on a text grid.

use std::process::ExitCode;

/// Arguments of `saa path`.
#[derive(clap::Args)]
pub struct PathArgs {}

/// Runs `saa path`.
pub fn run(_args: PathArgs) -> anyhow::Result<ExitCode> {
    anyhow::bail!("saa path is being built")
}
