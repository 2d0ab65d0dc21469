//! `saa map`: distance transform of a grid file.

use std::process::ExitCode;

/// Arguments of `saa map`.
#[derive(clap::Args)]
pub struct MapArgs {}

/// Runs `saa map`.
pub fn run(_args: MapArgs) -> anyhow::Result<ExitCode> {
    anyhow::bail!("saa map is being built")
}
