//! `skybench suite`: every scene under the paths, closed-loop, in parallel; a summary table,
//! JUnit XML, a JSON summary and evidence per scene; `suite merge`, the shares of a
//! partitioned suite put together. See `docs/suites.md`.

use std::path::PathBuf;
use std::process::ExitCode;

use crate::runner::ClockChoice;
use crate::suite::{self, SceneStatus};
use crate::{output, signals};
use anyhow::Context;

use super::flight::{FlightArgs, parse_partition};

/// Arguments of `skybench suite`.
#[derive(clap::Args)]
pub struct SuiteArgs {
    /// `suite merge` (none: run the suite).
    #[command(subcommand)]
    pub command: Option<SuiteCommand>,
    /// Scene files or directories (searched recursively for *.toml; default: scenes).
    pub paths: Vec<PathBuf>,
    /// Run only share K of N (`K/N` or `count:K/N`): scene i of the sorted list goes to share i mod N + 1.
    #[arg(long)]
    pub partition: Option<String>,
    /// Write JUnit XML here (with --out, DIR/junit.xml is written as well).
    #[arg(long)]
    pub junit: Option<PathBuf>,
    /// Write the JSON summary here (with --out, DIR/suite.json is written as well).
    #[arg(long)]
    pub json: Option<PathBuf>,
    /// Write one evidence file per scene, DIR/<scene>.mcap, its pictures, index.html,
    /// junit.xml, suite.json and SHA256SUMS.
    #[arg(long)]
    pub out: Option<PathBuf>,
    /// MAVLink 2 signing on every run's vehicle link: FILE holds the 32-byte key as 64
    /// hex digits, or a passphrase (key = SHA-256 of it, as MAVProxy's `signing setup`).
    #[arg(long, value_name = "FILE")]
    pub mavlink_signing_key: Option<PathBuf>,
    #[command(flatten)]
    pub flight: FlightArgs,
    /// Simulated duration of every scene, seconds (default: each scene's).
    #[arg(long)]
    pub duration: Option<f64>,
    /// List the scenes (after partitioning) and exit.
    #[arg(long)]
    pub list: bool,
    /// Run every scene N times (lockstep only): a scene whose runs differ fails as not
    /// reproducible, naming when they diverge.
    #[arg(long, default_value_t = 1, value_name = "N")]
    pub repeat: usize,
    /// Run every scene once per seed, each in place of the scene's `seed`: integers and
    /// inclusive ranges, `1-5` or `1,4,9` (runs are named `<scene>-seedN`).
    #[arg(long, value_name = "LIST")]
    pub seeds: Option<String>,
}

/// Subcommands of `skybench suite`.
#[derive(clap::Subcommand)]
pub enum SuiteCommand {
    /// Put the shares of a partitioned suite back together: the output directories of
    /// `suite --partition K/N --out DIR`, every K of N once, merged into one directory as
    /// the suite writes it on one machine (checked against each share's SHA256SUMS).
    Merge(MergeArgs),
}

/// Arguments of `skybench suite merge`.
#[derive(clap::Args)]
pub struct MergeArgs {
    /// The shares' output directories (each a `suite --partition K/N --out DIR`).
    #[arg(required = true, value_name = "DIR")]
    pub partials: Vec<PathBuf>,
    /// The merged output directory: evidence, pictures, index.html, junit.xml,
    /// suite.json, SHA256SUMS.
    #[arg(long, value_name = "OUT")]
    pub out: PathBuf,
    /// Also write the merged JUnit XML here.
    #[arg(long)]
    pub junit: Option<PathBuf>,
    /// Also write the merged JSON summary here.
    #[arg(long)]
    pub json: Option<PathBuf>,
}

/// Runs `skybench suite merge`: the merged table and the suite's exit code; a refused
/// merge exits 2 naming the files, an output that cannot be written 3.
pub fn run_merge(a: MergeArgs) -> anyhow::Result<ExitCode> {
    // Refused before the lock creates OUT, which could be inside a partial.
    if let Err(e) = suite::merge::check_output(&a.partials, &a.out) {
        eprintln!("skybench: error: {}", skybench::error_chain(&e));
        return Ok(ExitCode::from(2));
    }
    let lock = match output::lock_dir(&a.out) {
        Ok(l) => l,
        Err(e) => {
            eprintln!("skybench: error: {}", skybench::error_chain(&e));
            return Ok(ExitCode::from(output::EXIT_OUTPUT));
        }
    };
    let merged = suite::merge::merge_locked(
        &a.partials,
        &a.out,
        &lock,
        a.junit.as_deref(),
        a.json.as_deref(),
    );
    let (report, written) = match merged {
        Ok(m) => m,
        Err(e) => {
            eprintln!("skybench: error: {}", skybench::error_chain(&e));
            return Ok(ExitCode::from(if e.is_output() {
                output::EXIT_OUTPUT
            } else {
                2
            }));
        }
    };
    eprintln!(
        "suite merge: {} shares of {} scenes into {}",
        a.partials.len(),
        report.discovered,
        a.out.display()
    );
    Ok(print_report(&report, &written))
}

/// The summary table, the outputs not written, where the index and checksums went; the
/// suite's exit code.
fn print_report(report: &suite::SuiteReport, written: &suite::SuiteOutputs) -> ExitCode {
    print!("{}", suite::summary_table(report));
    for e in &report.output_errors {
        eprintln!("skybench: error: {e}");
    }
    if let Some(index) = &written.index {
        println!("report: {}", index.display());
    }
    if let Some(sums) = &written.checksums {
        println!("checksums: {}", sums.display());
    }
    ExitCode::from(report.exit_code())
}

/// Runs `skybench suite` (or `suite merge`).
pub fn run(a: SuiteArgs) -> anyhow::Result<ExitCode> {
    if let Some(SuiteCommand::Merge(m)) = a.command {
        return run_merge(m);
    }
    if let Err(why) = a.flight.check() {
        eprintln!("{why}");
        return Ok(ExitCode::from(2));
    }
    if a.repeat == 0
        || (a.repeat > 1 && a.flight.clock.fixed_choice() == Some(ClockChoice::Realtime))
    {
        eprintln!(
            "--repeat {}: expected at least 1, and more than 1 only with a lockstep clock \
             (realtime runs never repeat exactly)",
            a.repeat
        );
        return Ok(ExitCode::from(2));
    }
    let seeds = match a.seeds.as_deref().map(suite::parse_seeds) {
        None => Vec::new(),
        Some(Ok(v)) => v,
        Some(Err(e)) => {
            eprintln!("{}", skybench::error_chain(&e));
            return Ok(ExitCode::from(2));
        }
    };
    let paths = if a.paths.is_empty() {
        vec![PathBuf::from("scenes")]
    } else {
        a.paths.clone()
    };
    let all = match suite::discover(&paths) {
        Ok(v) => v,
        Err(e) => {
            eprintln!("{}", skybench::error_chain(&e));
            return Ok(ExitCode::from(2));
        }
    };
    let partition = match parse_partition(a.partition.as_deref()) {
        Ok(p) => p,
        Err(why) => {
            eprintln!("{why}");
            return Ok(ExitCode::from(2));
        }
    };
    let scenes = match partition {
        Some(p) => p.select(&all),
        None => all.clone(),
    };
    if a.list {
        for s in &scenes {
            println!("{}", s.display());
        }
        return Ok(ExitCode::SUCCESS);
    }
    // The command line's key, for every scene (a scene's own is read when it runs).
    let signing_key = match a.mavlink_signing_key.as_deref() {
        Some(path) => match skybench::link::SigningKey::from_file(path) {
            Ok(k) => {
                eprintln!(
                    "skybench: MAVLink 2 signing on the vehicle link, key {}",
                    k.fingerprint()
                );
                Some(k)
            }
            Err(e) => {
                eprintln!("skybench: error: --mavlink-signing-key: {e}");
                return Ok(ExitCode::from(2));
            }
        },
        None => None,
    };
    let mut cfg = match a.flight.suite_config() {
        Ok(c) => c,
        Err(why) => {
            eprintln!("{why}");
            return Ok(ExitCode::from(2));
        }
    };
    // One writer per output directory for the whole suite: a second suite (or the same
    // one started twice) on this --out is refused before it touches anything there.
    let _lock = match &a.out {
        Some(dir) => match output::lock_dir(dir) {
            Ok(l) => Some(l),
            Err(e) => {
                eprintln!("skybench: error: {}", skybench::error_chain(&e));
                return Ok(ExitCode::from(output::EXIT_OUTPUT));
            }
        },
        None => None,
    };
    signals::install().context("installing the Ctrl-C handler")?;
    cfg.out_dir = a.out.clone();
    cfg.duration_s = a.duration;
    cfg.repeat = a.repeat;
    cfg.signing_key = signing_key;
    cfg.seeds = seeds;
    cfg.all_scenes = all.clone();
    let seeds_note = match cfg.seeds.len() {
        0 => String::new(),
        n => format!(" × {n} seeds"),
    };
    eprintln!(
        "suite: {} scenes{seeds_note}{} with {} job(s): {}",
        scenes.len(),
        partition
            .map(|p| format!(" (partition {}/{} of {})", p.index, p.count, all.len()))
            .unwrap_or_default(),
        cfg.jobs.min(scenes.len().max(1)),
        cfg.fsw_command
    );
    let on_done = |r: &suite::SceneResult| {
        if r.status != SceneStatus::Passed {
            tracing::info!("{}: {:?}: {}", r.path.display(), r.status, r.message);
        }
    };
    let mut report = match suite::run_suite(&scenes, &cfg, partition, all.len(), &on_done) {
        Ok(r) => r,
        Err(e @ (suite::SuiteError::OutDir { .. } | suite::SuiteError::Output(_))) => {
            eprintln!("skybench: error: {}", skybench::error_chain(&e));
            return Ok(ExitCode::from(output::EXIT_OUTPUT));
        }
        Err(e) => return Err(e.into()),
    };
    // Every output first (evidence per scene is already written), then the verdicts: the
    // table says which outputs are NOT written.
    let written = suite::finish_outputs(
        &mut report,
        a.out.as_deref(),
        a.junit.as_deref(),
        a.json.as_deref(),
    );
    Ok(print_report(&report, &written))
}
