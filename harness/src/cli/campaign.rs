//! `skybench campaign schema|check|expand|run|merge`: encounter campaigns, expanded
//! into scenes, flown as a suite, summed up as statistics. See `docs/campaigns.md`.

use std::path::{Path, PathBuf};
use std::process::ExitCode;

use anyhow::Context;

use crate::campaign::expand::{self, Expansion, Run};
use crate::campaign::file::{self, Campaign};
use crate::campaign::output::{self as out, CampaignResults, RESULTS_FORMAT};
use crate::campaign::stats::CampaignStats;
use crate::suite;
use crate::{output, signals};

use super::flight::{FlightArgs, parse_partition};

/// `skybench campaign …` subcommands.
#[derive(clap::Subcommand)]
pub enum CampaignCommand {
    /// Print the JSON Schema of the campaign file format.
    Schema,
    /// Check a campaign file: expand it and check every scene (exit 2 on any error).
    Check {
        /// The campaign file (TOML).
        file: PathBuf,
    },
    /// Write every run's scene file (DIR/scenes/<name>.toml) and DIR/manifest.json.
    Expand {
        /// The campaign file (TOML).
        file: PathBuf,
        /// Output directory.
        #[arg(long)]
        out: PathBuf,
    },
    /// Expand and fly a campaign (or one share of it): statistics, plots, index, evidence.
    Run(Box<CampaignRunArgs>),
    /// Draw a campaign directory's statistics, plots and index again from its
    /// campaign.json (after a change of the report code, or of the [expect] criteria).
    Report {
        /// A `campaign run` or `campaign merge` output directory.
        dir: PathBuf,
    },
    /// Combine the output directories of `campaign run --partition K/N` into one.
    Merge {
        /// The partitions' output directories.
        #[arg(required = true)]
        dirs: Vec<PathBuf>,
        /// The merged output directory.
        #[arg(long)]
        out: PathBuf,
    },
}

/// Arguments of `skybench campaign run`.
#[derive(clap::Args)]
pub struct CampaignRunArgs {
    /// The campaign file (TOML).
    pub file: PathBuf,
    /// Output directory: statistics, plots, index.html, scenes, runs' evidence.
    #[arg(long)]
    pub out: PathBuf,
    /// Fly only share K of N (`K/N` or `count:K/N`): run i goes to share i mod N + 1.
    #[arg(long)]
    pub partition: Option<String>,
    #[command(flatten)]
    pub flight: FlightArgs,
    /// List the runs (after partitioning) with their parameters and exit.
    #[arg(long)]
    pub list: bool,
}

/// Runs a `campaign` subcommand.
pub fn run(c: CampaignCommand) -> anyhow::Result<ExitCode> {
    match c {
        CampaignCommand::Schema => {
            println!("{}", crate::campaign::json_schema());
            Ok(ExitCode::SUCCESS)
        }
        CampaignCommand::Check { file } => {
            let Some((c, exp)) = load_and_expand(&file) else {
                return Ok(ExitCode::from(2));
            };
            println!(
                "{}: ok: campaign `{}`, {} runs ({} parameters{}), every scene checks; sha256 {}",
                file.display(),
                c.name,
                exp.runs.len(),
                c.params.len(),
                rejected_note(&exp),
                c.sha256
            );
            Ok(ExitCode::SUCCESS)
        }
        CampaignCommand::Expand { file, out } => expand_cmd(&file, &out),
        CampaignCommand::Run(a) => run_cmd(*a),
        CampaignCommand::Merge { dirs, out } => merge_cmd(&dirs, &out),
        CampaignCommand::Report { dir } => report_cmd(&dir),
    }
}

fn rejected_note(exp: &Expansion) -> String {
    if exp.rejected > 0 {
        format!(", {} grid points left out by the constraints", exp.rejected)
    } else {
        String::new()
    }
}

/// Loads, expands and checks a campaign; prints the located error and returns `None`.
fn load_and_expand(path: &Path) -> Option<(Campaign, Expansion)> {
    let t0 = std::time::Instant::now();
    let result = file::load_file(path).and_then(|c| {
        let exp = expand::expand(&c)?;
        let t1 = std::time::Instant::now();
        expand::check_scenes(&c, &exp.runs)?;
        tracing::info!(
            "campaign {}: {} runs expanded in {:.3} s, checked in {:.3} s",
            c.name,
            exp.runs.len(),
            (t1 - t0).as_secs_f64(),
            t1.elapsed().as_secs_f64()
        );
        Ok((c, exp))
    });
    match result {
        Ok(v) => Some(v),
        Err(e) => {
            eprintln!("{}", skybench::error_chain(&e));
            None
        }
    }
}

fn expand_cmd(file: &Path, dir: &Path) -> anyhow::Result<ExitCode> {
    let t0 = std::time::Instant::now();
    let Some((c, exp)) = load_and_expand(file) else {
        return Ok(ExitCode::from(2));
    };
    let _lock = match lock_fresh(dir) {
        Ok(l) => l,
        Err(code) => return Ok(code),
    };
    let runs: Vec<&Run> = exp.runs.iter().collect();
    let written = expand::write_scenes(&runs, &dir.join("scenes"))
        .and_then(|_| write_manifest(&c, &exp, dir));
    if let Err(e) = written {
        eprintln!("skybench: error: {}", skybench::error_chain(&e));
        return Ok(ExitCode::from(output::EXIT_OUTPUT));
    }
    println!(
        "campaign `{}`: {} scenes in {}{} ({:.2} s)",
        c.name,
        exp.runs.len(),
        dir.join("scenes").display(),
        rejected_note(&exp),
        t0.elapsed().as_secs_f64()
    );
    Ok(ExitCode::SUCCESS)
}

/// `DIR/manifest.json`: every run's name, scene file, hash and parameters.
fn write_manifest(c: &Campaign, exp: &Expansion, dir: &Path) -> Result<(), output::OutputError> {
    let runs: Vec<serde_json::Value> = exp
        .runs
        .iter()
        .map(|r| {
            serde_json::json!({
                "index": r.index,
                "name": r.name,
                "scene": format!("scenes/{}.toml", r.name),
                "scene_sha256": r.sha256,
                "params": r.params,
            })
        })
        .collect();
    let doc = serde_json::json!({
        "campaign": c.name,
        "campaign_sha256": c.sha256,
        "total_runs": exp.runs.len(),
        "rejected": exp.rejected,
        "axes": exp.axes,
        "runs": runs,
    });
    let text = serde_json::to_string_pretty(&doc).unwrap_or_default() + "\n";
    output::write_atomic(&dir.join("manifest.json"), text.as_bytes())
}

fn run_cmd(a: CampaignRunArgs) -> anyhow::Result<ExitCode> {
    if let Err(why) = a.flight.check() {
        eprintln!("{why}");
        return Ok(ExitCode::from(2));
    }
    let partition = match parse_partition(a.partition.as_deref()) {
        Ok(p) => p,
        Err(why) => {
            eprintln!("{why}");
            return Ok(ExitCode::from(2));
        }
    };
    let t0 = std::time::Instant::now();
    let Some((c, exp)) = load_and_expand(&a.file) else {
        return Ok(ExitCode::from(2));
    };
    let expand_s = t0.elapsed().as_secs_f64();
    // The suite's own rule for a share (run i to share i mod N + 1), which its merge
    // relies on to put the shares back in order.
    let all: Vec<&Run> = exp.runs.iter().collect();
    let selected = match partition {
        Some(p) => p.select(&all),
        None => all,
    };
    if a.list {
        for r in &selected {
            println!("{}  {}", r.name, crate::campaign::params_text(&r.params));
        }
        return Ok(ExitCode::SUCCESS);
    }
    let mut cfg = match a.flight.suite_config() {
        Ok(c) => c,
        Err(why) => {
            eprintln!("{why}");
            return Ok(ExitCode::from(2));
        }
    };
    let _lock = match lock_fresh(&a.out) {
        Ok(l) => l,
        Err(code) => return Ok(code),
    };
    let scenes = match expand::write_scenes(&selected, &a.out.join("scenes")) {
        Ok(p) => p,
        Err(e) => {
            eprintln!("skybench: error: {}", skybench::error_chain(&e));
            return Ok(ExitCode::from(output::EXIT_OUTPUT));
        }
    };
    signals::install().context("installing the Ctrl-C handler")?;
    let runs_dir = a.out.join("runs");
    cfg.out_dir = Some(runs_dir.clone());
    cfg.name = c.name.clone();
    eprintln!(
        "campaign `{}`: {} runs{}{} with {} job(s), expanded and checked in {:.2} s: {}",
        c.name,
        selected.len(),
        partition
            .map(|p| format!(" (partition {}/{} of {})", p.index, p.count, exp.runs.len()))
            .unwrap_or_default(),
        rejected_note(&exp),
        cfg.jobs.min(selected.len().max(1)),
        expand_s,
        cfg.fsw_command
    );
    let started = std::time::Instant::now();
    let mut report = match suite::run_suite(&scenes, &cfg, partition, exp.runs.len(), &|_| {}) {
        Ok(r) => r,
        Err(e) => {
            eprintln!("skybench: error: {}", skybench::error_chain(&e));
            return Ok(ExitCode::from(output::EXIT_OUTPUT));
        }
    };
    let wall = started.elapsed().as_secs_f64();
    // A run's scene is named as in every share (`scenes/<name>.toml`, under the
    // campaign's directory), not by this share's output path: the suite's JSON and
    // JUnit are then the same on one machine or merged from N, and the merge can
    // check the shares' order.
    for r in &mut report.results {
        if let Some(name) = r.path.file_name() {
            r.path = Path::new("scenes").join(name);
        }
        r.group = c.name.clone();
    }
    // runs/ gets the suite's index, junit.xml, suite.json and SHA256SUMS.
    suite::finish_outputs(&mut report, Some(&runs_dir), None, None);
    let records = selected
        .iter()
        .zip(&report.results)
        .map(|(run, r)| out::record(run, r, &a.out))
        .collect();
    let res = CampaignResults {
        format: RESULTS_FORMAT,
        campaign: c.name.clone(),
        description: c.description.clone(),
        campaign_sha256: c.sha256.clone(),
        code_revision: crate::evidence::git_revision(),
        skybench_version: env!("CARGO_PKG_VERSION").to_string(),
        partition,
        total_runs: exp.runs.len(),
        rejected: exp.rejected,
        axes: exp.axes.clone(),
        heat_maps: c.heat_maps.clone(),
        expect: c.expect,
        runs: records,
    };
    let sim: f64 = report.results.iter().filter_map(|r| r.sim_time_s).sum();
    let st = out::statistics(&res);
    let code = finish(&a.out, &res, &st, &mut report.output_errors, &scenes);
    let verdict = verdict_code(&res, &st, report.exit_code());
    println!(
        "{} runs in {wall:.1} s: {:.2} runs/s, {:.0}× real time over all jobs",
        report.results.len(),
        report.results.len() as f64 / wall.max(1e-9),
        sim / wall.max(1e-9)
    );
    Ok(ExitCode::from(code.max(verdict)))
}

/// The exit code of the flights: with a campaign `[expect]`, 1 when it fails and 0
/// when it holds (a failed run is then a data point, not a failure); without one, the
/// suite's rule (1 on any failed run). Errors (2) and interrupts (130) always count.
fn verdict_code(res: &CampaignResults, st: &CampaignStats, suite_exit: u8) -> u8 {
    match out::judge(res, st) {
        None => suite_exit,
        Some((lines, holds)) => {
            for l in &lines {
                println!("expect: {l}");
            }
            match suite_exit {
                0 | 1 => u8::from(!holds),
                other => other,
            }
        }
    }
}

/// Writes the campaign's reports (`st` its statistics) and `SHA256SUMS`, prints the
/// summary; returns the exit code the outputs ask for (0, or 3 when one could not be
/// written).
fn finish(
    dir: &Path,
    res: &CampaignResults,
    st: &CampaignStats,
    errors: &mut Vec<String>,
    scenes: &[PathBuf],
) -> u8 {
    let (mut written, report_errors) = out::write_reports(dir, res, st);
    errors.extend(report_errors);
    print!("{}", out::summary_text(st));
    // SHA256SUMS covers the scenes, the reports and everything under runs/ (as the
    // suite's own SHA256SUMS lists it).
    for p in scenes {
        match std::fs::read(p) {
            Ok(bytes) => written.push((p.clone(), crate::evidence::sha256_hex(&bytes))),
            Err(e) => errors.push(format!("{}: cannot read back: {e}", p.display())),
        }
    }
    let runs = dir.join("runs");
    let runs_sums = runs.join(suite::CHECKSUMS_NAME);
    let listed = std::fs::read_to_string(&runs_sums)
        .map_err(|e| e.to_string())
        .and_then(|text| suite::parse_checksums(&text).map(|sums| (sums, text)));
    match listed {
        Ok((sums, text)) => {
            written.extend(sums.into_iter().map(|(rel, sha)| (runs.join(rel), sha)));
            written.push((runs_sums, crate::evidence::sha256_hex(text.as_bytes())));
        }
        Err(why) => errors.push(format!(
            "{}: {why}: the runs' outputs are incomplete",
            runs_sums.display()
        )),
    }
    for e in errors.iter() {
        eprintln!("skybench: error: {e}");
    }
    if !errors.is_empty() {
        eprintln!(
            "skybench: error: {}: NOT written: the campaign's outputs are incomplete (above)",
            dir.join(suite::CHECKSUMS_NAME).display()
        );
        return output::EXIT_OUTPUT;
    }
    match suite::write_checksums(dir, &written) {
        Ok(p) => {
            println!("report: {}", dir.join("index.html").display());
            println!("checksums: {}", p.display());
            0
        }
        Err(e) => {
            eprintln!("skybench: error: {}", skybench::error_chain(&e));
            output::EXIT_OUTPUT
        }
    }
}

fn merge_cmd(dirs: &[PathBuf], out_dir: &Path) -> anyhow::Result<ExitCode> {
    // Refused before the lock creates OUT, which could be inside a partial.
    if let Err(e) = suite::merge::check_output(dirs, out_dir) {
        eprintln!("skybench: error: {}", skybench::error_chain(&e));
        return Ok(ExitCode::from(2));
    }
    let _lock = match lock_fresh(out_dir) {
        Ok(l) => l,
        Err(code) => return Ok(code),
    };
    let merged = match crate::campaign::merge::merge(dirs, out_dir) {
        Ok(m) => m,
        Err(e) => {
            eprintln!("skybench: error: {}", skybench::error_chain(&e));
            return Ok(ExitCode::from(2));
        }
    };
    let mut errors = merged.errors;
    let st = out::statistics(&merged.results);
    let code = finish(out_dir, &merged.results, &st, &mut errors, &merged.scenes);
    let verdict = verdict_code(&merged.results, &st, merged.suite_exit);
    Ok(ExitCode::from(code.max(verdict)))
}

fn report_cmd(dir: &Path) -> anyhow::Result<ExitCode> {
    let res = match crate::campaign::merge::load_partial(dir) {
        Ok(r) => r,
        Err(e) => {
            eprintln!("skybench: error: {}", skybench::error_chain(&e));
            return Ok(ExitCode::from(2));
        }
    };
    let _lock = match lock_fresh(dir) {
        Ok(l) => l,
        Err(code) => return Ok(code),
    };
    let scenes: Vec<PathBuf> = res
        .runs
        .iter()
        .map(|r| dir.join("scenes").join(format!("{}.toml", r.name)))
        .collect();
    let mut errors = Vec::new();
    let st = out::statistics(&res);
    let code = finish(dir, &res, &st, &mut errors, &scenes);
    Ok(ExitCode::from(code))
}

/// The one writer's lock on an output directory (a second skybench on it is refused,
/// exit 3), with an earlier run's `SHA256SUMS` removed: it must not vouch for the
/// files this one is about to write.
fn lock_fresh(dir: &Path) -> Result<output::OutputLock, ExitCode> {
    let lock = output::lock_dir(dir).map_err(|e| {
        eprintln!("skybench: error: {}", skybench::error_chain(&e));
        ExitCode::from(output::EXIT_OUTPUT)
    })?;
    let _ = std::fs::remove_file(dir.join(suite::CHECKSUMS_NAME));
    Ok(lock)
}
