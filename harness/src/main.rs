//! `skybench`: the bench's command line.

use std::process::ExitCode;

use clap::{Parser, Subcommand};

mod cmd;

/// Physics-backed hardware-in-the-loop bench for laser-rangefinder sense-and-avoid flight software.
#[derive(Parser)]
#[command(name = "skybench", version, about)]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Subcommand)]
enum Command {
    /// Scene files: validate, print the JSON Schema.
    #[command(subcommand)]
    Scene(cmd::scene::SceneCommand),
    /// Open-loop simulation: fly the scene on the internal autopilot and fire the sensor.
    Sim(cmd::sim::SimArgs),
    /// Decode and print RS400 frames arriving on a serial device.
    Listen(cmd::listen::ListenArgs),
    /// Reproduce the paper's figures and tables (FIG. 5/6, 8, 11/12, 14/15, TAB. 2–4) into a directory.
    Paper(cmd::paper::PaperArgs),
    /// Closed-loop run with a flight software (lockstep or realtime).
    Run(cmd::run::RunArgs),
    /// Every scene under the paths, closed-loop and in parallel: summary, JUnit, JSON, evidence.
    Suite(cmd::suite::SuiteArgs),
    /// Re-score a run from its evidence file alone; compare with the recorded verdict and scene hash.
    Score(cmd::score::ScoreArgs),
    /// Pictures of a run from its evidence file (top view, clearance, safety time, ranges).
    Report(cmd::report::ReportArgs),
    /// Real-time bench without a flight software: RS400 line (and MAVLink) for an external one.
    Serve(cmd::serve::ServeArgs),
}

/// Warnings (and `SKYBENCH_LOG`'s choice, e.g. `SKYBENCH_LOG=info`) from the bench's
/// parts reach stderr: a run that stops trusting its flight software's stamps, or a
/// line that gives up waiting, says so.
fn init_logging() {
    let filter = tracing_subscriber::EnvFilter::try_from_env("SKYBENCH_LOG")
        .unwrap_or_else(|_| tracing_subscriber::EnvFilter::new("warn"));
    let _ = tracing_subscriber::fmt()
        .with_env_filter(filter)
        .with_writer(std::io::stderr)
        .with_target(false)
        .try_init();
}

fn main() -> ExitCode {
    let cli = Cli::parse();
    init_logging();
    let result = match cli.command {
        Command::Scene(c) => cmd::scene::run(c),
        Command::Sim(a) => cmd::sim::run(a),
        Command::Listen(a) => cmd::listen::run(a),
        Command::Paper(a) => cmd::paper::run(a),
        Command::Run(a) => cmd::run::run(a),
        Command::Suite(a) => cmd::suite::run(a),
        Command::Score(a) => cmd::score::run(a),
        Command::Report(a) => cmd::report::run(a),
        Command::Serve(a) => cmd::serve::run(a),
    };
    match result {
        Ok(code) => code,
        Err(err) => {
            eprintln!("skybench: error: {err:#}");
            // An output that could not be written is not the user's bad input.
            let output = err
                .chain()
                .any(|c| c.is::<skybench_harness::output::OutputError>());
            ExitCode::from(if output {
                skybench_harness::output::EXIT_OUTPUT
            } else {
                2
            })
        }
    }
}
