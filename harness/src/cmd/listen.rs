//! `skybench listen`: decode RS400 frames from a serial device.

use std::process::ExitCode;

/// Arguments of `skybench listen`.
#[derive(clap::Args)]
pub struct ListenArgs {}

/// Runs `skybench listen`.
pub fn run(_a: ListenArgs) -> anyhow::Result<ExitCode> {
    anyhow::bail!("listen is being built")
}
