//! `skybench scene check|schema`.

use std::process::ExitCode;

/// `skybench scene …` subcommands.
#[derive(clap::Subcommand)]
pub enum SceneCommand {}

/// Runs a `scene` subcommand.
pub fn run(c: SceneCommand) -> anyhow::Result<ExitCode> {
    match c {}
}
