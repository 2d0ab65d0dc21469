//! `saa`: the reference sense-and-avoid flight software and its tools.

use std::process::ExitCode;

use clap::{Parser, Subcommand};

mod fly_cmd;
mod map_cmd;
mod path_cmd;

/// The paper's sense-and-avoid system: occupancy maps, A*, and (soon) `saa fly`.
#[derive(Parser)]
#[command(name = "saa", version, about)]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Subcommand)]
enum Command {
    /// Distance transform of an occupancy grid (PGM/PNG image or text grid).
    Map(map_cmd::MapArgs),
    /// A* search on a text grid (`.` free, `#` obstacle, `S` start, `G` goal).
    Path(path_cmd::PathArgs),
    /// The reference sense-and-avoid flight software (RS400 serial + MAVLink).
    Fly(fly_cmd::FlyArgs),
}

fn main() -> ExitCode {
    let cli = Cli::parse();
    let result = match cli.command {
        Command::Map(args) => map_cmd::run(args),
        Command::Path(args) => path_cmd::run(args),
        Command::Fly(args) => fly_cmd::run_cmd(args),
    };
    match result {
        Ok(code) => code,
        Err(err) => {
            eprintln!("saa: error: {err:#}");
            // Bad input (unreadable grid, malformed file) exits 2, like the bench.
            ExitCode::from(2)
        }
    }
}
