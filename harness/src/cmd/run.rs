//! `skybench run`: a closed-loop run of a scene with a flight software
//! (lockstep by default), a summary, and the outcome as JSON.

use std::path::{Path, PathBuf};
use std::process::ExitCode;
use std::time::Duration;

use anyhow::Context;
use skybench::scene;
use skybench::time::ClockChoice;
use skybench_harness::runner::{
    self, ClockDecision, FswSpec, Observer, Rs400Port, RunConfig, RunOutcome,
};
use skybench_harness::signals;

use super::clock::ClockArgs;
use super::faults::FaultArgs;

/// Arguments of `skybench run`.
#[derive(clap::Args)]
pub struct RunArgs {
    /// Scene file (TOML).
    pub scene: PathBuf,
    /// Flight software command line; placeholders {rs400} {baud} {mavlink} {scene}
    /// (default: the bundled `saa fly` next to skybench).
    #[arg(long)]
    pub fsw: Option<String>,
    #[command(flatten)]
    pub clock: ClockArgs,
    /// The autopilot the bench poses as: px4 (MAV_AUTOPILOT_PX4, PX4 modes and
    /// parameters) or ardupilot (ArduPlane).
    #[arg(long, value_parser = super::clock::parse_autopilot, default_value = "px4")]
    pub autopilot: skybench::link::Autopilot,
    /// MAVLink address the bench opens (default: udpin on 127.0.0.1, ephemeral port).
    #[arg(long)]
    pub mavlink: Option<String>,
    /// Write the run's evidence (MCAP: poses, truth, beams, MAVLink both ways, FSW log, scene, metadata).
    #[arg(long)]
    pub record: Option<PathBuf>,
    /// Write the outcome as JSON (without the pose and shot streams unless --json-full).
    #[arg(long)]
    pub json: Option<PathBuf>,
    /// Include the pose and shot streams in --json.
    #[arg(long)]
    pub json_full: bool,
    /// Lockstep watchdog: seconds to wait for one answer before "stalled".
    #[arg(long, default_value_t = 5.0)]
    pub stall_timeout: f64,
    /// Seconds to wait for the FSW's first MAVLink message.
    #[arg(long, default_value_t = 10.0)]
    pub connect_timeout: f64,
    /// Sim seconds without setpoints before the autopilot returns to the mission.
    #[arg(long, default_value_t = 1.0)]
    pub offboard_timeout: f64,
    /// Simulated duration, seconds (default: the scene's).
    #[arg(long)]
    pub duration: Option<f64>,
    /// Also write the FSW's output to this file.
    #[arg(long)]
    pub fsw_log: Option<PathBuf>,
    #[command(flatten)]
    pub faults: FaultArgs,
}

/// The default FSW: `saa fly` in the directory of the running skybench.
pub fn default_fsw() -> anyhow::Result<String> {
    let dir = runner::exe_dir().unwrap_or_else(|| PathBuf::from("."));
    let saa = dir.join("saa");
    if !saa.is_file() {
        anyhow::bail!(
            "no --fsw given and the bundled flight software was not found at {} — pass --fsw CMD",
            saa.display()
        );
    }
    let quoted = shlex::try_quote(&saa.to_string_lossy())
        .map(|q| q.into_owned())
        .unwrap_or_else(|_| saa.display().to_string());
    Ok(format!(
        "{quoted} fly --rs400 {{rs400}} --baud {{baud}} --mavlink {{mavlink}}"
    ))
}

pub fn seconds(what: &str, s: f64) -> anyhow::Result<Duration> {
    if !(s.is_finite() && s > 0.0 && s < 1e6) {
        anyhow::bail!("--{what} {s}: expected a positive number of seconds");
    }
    Ok(Duration::from_secs_f64(s))
}

/// Runs `skybench run`.
pub fn run(a: RunArgs) -> anyhow::Result<ExitCode> {
    if let Err(why) = a.clock.check() {
        eprintln!("{why}");
        return Ok(ExitCode::from(2));
    }
    let scene = match scene::load_file(&a.scene).and_then(|mut s| {
        a.faults.apply(&mut s)?;
        Ok(s)
    }) {
        Ok(s) => s,
        Err(e) => {
            eprintln!("{}", skybench::error_chain(&e));
            return Ok(ExitCode::from(2));
        }
    };
    let command = match &a.fsw {
        Some(c) => c.clone(),
        None => default_fsw()?,
    };
    signals::install().context("installing the Ctrl-C handler")?;
    let mut cfg = RunConfig {
        fsw: Some(FswSpec {
            command,
            log: a.fsw_log.clone(),
        }),
        mavlink: Some(
            a.mavlink
                .clone()
                .unwrap_or_else(|| runner::DEFAULT_MAVLINK.to_string()),
        ),
        rs400: Rs400Port::Pty { link: None },
        duration_s: a.duration,
        stall_timeout: seconds("stall-timeout", a.stall_timeout)?,
        connect_timeout: seconds("connect-timeout", a.connect_timeout)?,
        offboard_timeout_s: seconds("offboard-timeout", a.offboard_timeout)?.as_secs_f64(),
        scene_path: Some(a.scene.clone()),
        raw_log: a.record.is_some(),
        ..RunConfig::default()
    };
    a.clock.apply(&scene.bench, &mut cfg);
    cfg.autopilot = a.autopilot;
    let mut console = ClockConsole;
    // The evidence is written as the run goes: a power cut keeps all but the last chunk.
    let mut recorder = match &a.record {
        Some(path) => Some(
            runner::record::StreamRecorder::create(
                path,
                &a.scene,
                &scene,
                cfg.clock,
                None,
                a.faults.metadata(),
                Some(&mut console),
            )
            .with_context(|| format!("{}: cannot record", path.display()))?,
        ),
        None => None,
    };
    let result = match recorder.as_mut() {
        Some(r) => runner::run_observed(&scene, &cfg, r),
        None => runner::run_observed(&scene, &cfg, &mut ClockConsole),
    };
    let outcome = match result {
        Ok(o) => o,
        Err(e) => {
            drop(recorder);
            return run_failed(e, a.record.as_deref(), &a.scene, &scene, cfg.clock, "run");
        }
    };
    print_summary(&outcome);
    let judged = runner::record::judge(&scene, &outcome);
    match &judged {
        Ok(j) => print_verdict(&j.verdict),
        Err(e) => println!("  verdict:    not computed: {}", skybench::error_chain(e)),
    }
    if let (Some(path), Some(rec)) = (&a.record, recorder) {
        let summary = rec
            .finish(&outcome, &judged)
            .with_context(|| format!("{}: writing evidence", path.display()))?;
        println!(
            "  evidence:   {} ({} messages, {} chunks, {} attachments, {} bytes)",
            path.display(),
            summary.messages,
            summary.chunks,
            summary.attachments,
            summary.bytes
        );
    }
    if let Some(path) = &a.json {
        write_json(path, &outcome, a.json_full)?;
    }
    // A clean end that fails the scene's [expect] is still a failed run.
    let code = match (outcome.exit_code(), &judged) {
        // Ctrl-C after the loop ended (while the FSW was stopped or the run scored)
        // is still an interrupted run for the caller's shell.
        _ if signals::stop_signal().is_some() => 130,
        (0, Ok(j)) if !j.verdict.passed => 1,
        (c, _) => c,
    };
    Ok(ExitCode::from(code))
}

/// Ends a `run` or `serve` whose loop could not start: every attempt still
/// leaves its evidence; bad input (scene, profile, device) exits 2, anything
/// else is an error naming the scene.
pub fn run_failed(
    e: runner::RunError,
    record: Option<&Path>,
    scene_path: &Path,
    scene: &scene::Scene,
    clock: ClockChoice,
    verb: &str,
) -> anyhow::Result<ExitCode> {
    if let Some(path) = record
        && let Err(w) = runner::record::write_error_evidence(
            path,
            scene_path,
            Some(scene),
            clock,
            &skybench::error_chain(&e),
        )
    {
        eprintln!("{w}");
    }
    if e.is_bad_scene() {
        eprintln!("{}: {}", scene_path.display(), skybench::error_chain(&e));
        return Ok(ExitCode::from(2));
    }
    Err(e).context(format!("{}: cannot {verb}", scene_path.display()))
}

/// States the clock on stderr the moment it is decided (a paced run announces itself
/// before it flies, a lockstep one before it races).
pub struct ClockConsole;

impl Observer for ClockConsole {
    fn clock(&mut self, d: &ClockDecision) {
        eprintln!("skybench: clock: {}", d.describe());
    }
}

/// Prints the verdict: pass/fail and every failed criterion with value and threshold.
pub fn print_verdict(v: &skybench_harness::score::Verdict) {
    println!(
        "  verdict:    {}",
        match v.outcome {
            skybench_harness::score::Outcome::Passed => "PASS",
            skybench_harness::score::Outcome::Failed => "FAIL",
            skybench_harness::score::Outcome::CouldNotRun => "COULD NOT RUN",
        }
    );
    for c in v.failed() {
        println!("    ✗ {c}");
    }
}

/// Writes the outcome as pretty JSON; the bulky streams only if `full`.
pub fn write_json(path: &Path, o: &RunOutcome, full: bool) -> anyhow::Result<()> {
    let mut v = serde_json::to_value(o)?;
    if !full && let Some(m) = v.as_object_mut() {
        m.remove("poses");
        m.remove("shots");
    }
    let text = serde_json::to_string_pretty(&v)?;
    std::fs::write(path, text + "\n").with_context(|| format!("{}: cannot write", path.display()))
}

/// Prints the run's summary on stdout.
pub fn print_summary(o: &RunOutcome) {
    println!("run {} ({})", o.scene, o.clock.name());
    println!("  end:        {}", o.reason.describe());
    match &o.clock_decision {
        Some(d) => println!("  clock:      {}", d.describe()),
        None => println!("  clock:      not decided (the run ended before its first state)"),
    }
    if let Some(l) = &o.link_stats
        && l.acks_untrusted > 0
    {
        let first = l
            .first_untrusted_ack
            .as_ref()
            .map_or_else(String::new, |f| {
                format!(
                    " — first: {} stamped {} ms: {}",
                    f.message, f.stamp_ms, f.why
                )
            });
        println!(
            "  acks:       {} time_boot_ms stamps not trusted as lockstep acknowledgements{first}",
            l.acks_untrusted
        );
    }
    println!(
        "  sim time:   {:.2} s   wall: {:.2} s   real-time factor: {:.1}x",
        o.sim_time_s, o.wall_time_s, o.real_time_factor
    );
    println!("  waypoints:  {:?}", o.waypoints_reached);
    println!(
        "  offboard:   {:.2} s following setpoints",
        o.offboard_time_s
    );
    match &o.collision {
        Some((t, name)) => println!("  collision:  {name} at {t:.2} s"),
        None => println!("  collision:  none"),
    }
    if let Some(e) = &o.fsw_exit {
        println!("  fsw:        {e}");
    }
    for l in &o.fsw_leftovers {
        println!("  fsw tree:   {l}");
    }
    if let Some(l) = &o.link_stats {
        let n_in: u64 = l.messages_in.values().sum();
        let n_out: u64 = l.messages_out.values().sum();
        println!(
            "  mavlink:    {n_in} in, {n_out} out, {} setpoints ({} rejected), {} mission downloads, \
             {} garbage bytes, {} bad CRC, {} unknown ids",
            l.setpoints_accepted,
            l.setpoints_rejected,
            l.mission_downloads,
            l.garbage_bytes,
            l.bad_crc,
            l.unknown_ids
        );
    }
    if !o.active_faults.is_empty() {
        println!(
            "  faults:     {} ({} injected)",
            o.active_faults.join(", "),
            o.faults.len()
        );
    }
    let d = &o.device_stats;
    println!(
        "  rs400:      {} frames ({} no-target), {} host commands, {} garbage bytes, {} bytes dropped, {} line errors",
        d.frames_sent,
        d.no_target_frames,
        d.host_commands,
        d.garbage_bytes,
        d.bytes_dropped,
        d.line_errors
    );
    if o.reason.is_failure() && !o.fsw_output_tail.is_empty() {
        println!("  fsw output (last lines):");
        for l in o.fsw_output_tail.iter().rev().take(10).rev() {
            println!("    | {l}");
        }
    }
}
