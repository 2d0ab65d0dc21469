//! `skybench`'s command line: argument parsing, one module per subcommand, and the
//! exit codes. It lives in the library so that every binary that is the bench runs
//! the same code (`skybench` here, and the end-to-end tests' `skybench-e2e-cli`).

use std::process::ExitCode;

use clap::{Parser, Subcommand};

mod campaign;
mod clock;
mod faults;
mod flight;
mod listen;
mod paper;
mod report;
mod run;
mod scene;
mod score;
mod serve;
mod sim;
mod suite;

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
    Scene(scene::SceneCommand),
    /// Open-loop simulation: fly the scene on the internal autopilot and fire the sensor.
    Sim(sim::SimArgs),
    /// Decode and print RS400 frames arriving on a serial device.
    Listen(listen::ListenArgs),
    /// Reproduce the paper's figures and tables (FIG. 5/6, 8, 11/12, 14/15, TAB. 2–4) into a directory.
    Paper(paper::PaperArgs),
    /// Closed-loop run with a flight software (lockstep or realtime).
    Run(run::RunArgs),
    /// Every scene under the paths, closed-loop and in parallel: summary, JUnit, JSON, evidence;
    /// `suite merge` puts the shares of a partitioned suite together.
    // `suite merge DIR…` is a subcommand while `suite PATHS…` stays as it was: a first
    // argument `merge` is the subcommand (a scene directory of that name is `./merge`).
    #[command(args_conflicts_with_subcommands = true)]
    Suite(suite::SuiteArgs),
    /// Encounter campaigns: parameters swept or drawn over a base scene, flown, and summed up
    /// as P(pass) with confidence intervals per parameter bin.
    #[command(subcommand)]
    Campaign(campaign::CampaignCommand),
    /// Re-score a run from its evidence file alone; compare with the recorded verdict and scene hash.
    Score(score::ScoreArgs),
    /// Pictures of a run from its evidence file (top view, clearance, safety time, ranges).
    Report(report::ReportArgs),
    /// Real-time bench without a flight software: RS400 line (and MAVLink) for an external one.
    Serve(serve::ServeArgs),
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

/// Runs `skybench` on the process's own arguments: the whole program behind the
/// `skybench` binary (and the end-to-end tests' copy of it, `skybench-e2e-cli`).
pub fn main() -> ExitCode {
    let cli = Cli::parse();
    init_logging();
    let result = match cli.command {
        Command::Scene(c) => scene::run(c),
        Command::Sim(a) => sim::run(a),
        Command::Listen(a) => listen::run(a),
        Command::Paper(a) => paper::run(a),
        Command::Run(a) => run::run(a),
        Command::Suite(a) => suite::run(a),
        Command::Campaign(c) => campaign::run(c),
        Command::Score(a) => score::run(a),
        Command::Report(a) => report::run(a),
        Command::Serve(a) => serve::run(a),
    };
    match result {
        Ok(code) => code,
        Err(err) => {
            eprintln!("skybench: error: {err:#}");
            // An output that could not be written is not the user's bad input.
            let output = err.chain().any(|c| c.is::<crate::output::OutputError>());
            ExitCode::from(if output {
                crate::output::EXIT_OUTPUT
            } else {
                2
            })
        }
    }
}
