//! `skybench run`: a closed-loop run of a scene with a flight software
//! (lockstep by default), a summary, and the outcome as JSON.

use std::path::{Path, PathBuf};
use std::process::ExitCode;
use std::time::Duration;

use crate::runner::{self, ClockDecision, FswSpec, Observer, Rs400Port, RunConfig, RunOutcome};
use crate::{output, signals};
use anyhow::Context;
use skybench::scene;
use skybench::time::ClockChoice;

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
    /// MAVLink 2 signing on the vehicle link: FILE holds the 32-byte key as 64 hex
    /// digits, or a passphrase (key = SHA-256 of it, as MAVProxy's `signing setup`).
    /// The bench then signs all it sends and takes only frames signed with the key.
    #[arg(long, value_name = "FILE")]
    pub mavlink_signing_key: Option<PathBuf>,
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
    /// Fly with this seed in place of the scene's `seed` (e.g. to replay one run of
    /// `suite --seeds`).
    #[arg(long)]
    pub seed: Option<u64>,
    #[command(flatten)]
    pub faults: FaultArgs,
}

/// Evidence metadata with `seed_override` when `--seed` replaced the scene's seed (the
/// metadata's `seed` is the one flown).
fn seeded_metadata(
    mut extra: std::collections::BTreeMap<String, String>,
    seed: Option<u64>,
) -> std::collections::BTreeMap<String, String> {
    if let Some(seed) = seed {
        extra.insert("seed_override".to_string(), seed.to_string());
    }
    extra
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

/// Reads the key file of `--mavlink-signing-key FILE`, else of the scene's `[bench]
/// signing_key_file`; a bad file is printed (where it was named, its path and what is
/// wrong) and exits 2. Only the key's fingerprint is ever shown.
pub fn load_signing_key(
    cli: Option<&Path>,
    scene: &scene::Scene,
) -> Result<Option<skybench::link::SigningKey>, ExitCode> {
    let (path, place) = match (cli, scene.bench.signing_key_file.as_deref()) {
        (Some(p), _) => (p, "--mavlink-signing-key".to_string()),
        (None, Some(p)) => (
            p,
            format!("{}: [bench] signing_key_file", scene_label(scene)),
        ),
        (None, None) => return Ok(None),
    };
    match skybench::link::SigningKey::from_file(path) {
        Ok(k) => {
            eprintln!(
                "skybench: MAVLink 2 signing on the vehicle link, key {}",
                k.fingerprint()
            );
            Ok(Some(k))
        }
        Err(e) => {
            eprintln!("skybench: error: {place}: {e}");
            Err(ExitCode::from(2))
        }
    }
}

/// The scene's file for messages (its name when it was not read from a file).
fn scene_label(scene: &scene::Scene) -> String {
    scene
        .source_path
        .as_ref()
        .map_or_else(|| scene.name.clone(), |p| p.display().to_string())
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
        if let Some(seed) = a.seed {
            s.seed = seed;
        }
        Ok(s)
    }) {
        Ok(s) => s,
        Err(e) => {
            eprintln!("{}", skybench::error_chain(&e));
            return Ok(ExitCode::from(2));
        }
    };
    let signing_key = match load_signing_key(a.mavlink_signing_key.as_deref(), &scene) {
        Ok(k) => k,
        Err(code) => return Ok(code),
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
        signing_key,
        ..RunConfig::default()
    };
    a.clock.apply(&scene.bench, &mut cfg);
    cfg.autopilot = a.autopilot;
    let mut console = ClockConsole;
    // One writer per evidence file: a second run recording to it is refused at once.
    let _lock = match lock_record(a.record.as_deref()) {
        Ok(l) => l,
        Err(code) => return Ok(code),
    };
    // The evidence is written as the run goes: a power cut keeps all but the last chunk.
    let mut recorder = match &a.record {
        Some(path) => match runner::record::StreamRecorder::create(
            path,
            &a.scene,
            &scene,
            cfg.clock,
            None,
            seeded_metadata(a.faults.metadata(), a.seed),
            Some(&mut console),
        ) {
            Ok(r) => Some(r),
            Err(e) => {
                eprintln!(
                    "skybench: error: cannot record: {}",
                    skybench::error_chain(&e)
                );
                return Ok(ExitCode::from(output::EXIT_OUTPUT));
            }
        },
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
    let mut outputs_ok = conclude(a.record.as_deref().zip(recorder), &outcome, &judged, true);
    if let Some(path) = &a.json
        && let Err(e) = write_json(path, &outcome, a.json_full)
    {
        println!("  json:       NOT written: {e:#}");
        eprintln!("skybench: error: {e:#}");
        outputs_ok = false;
    }
    // A clean end that fails the scene's [expect] is still a failed run.
    let code = match (outcome.exit_code(), &judged) {
        (130, _) => 130,
        // Ctrl-C after the loop ended (while the FSW was stopped or the run scored)
        // is still an interrupted run for the caller's shell.
        _ if signals::stop_signal().is_some() => 130,
        // A verdict without its evidence (or JSON) is not a result to act on.
        _ if !outputs_ok => output::EXIT_OUTPUT,
        (0, Ok(j)) if !j.verdict.passed => 1,
        (c, _) => c,
    };
    Ok(ExitCode::from(code))
}

/// Takes the lock of the `--record` file, if any; a refusal is printed and becomes the
/// exit code.
pub fn lock_record(record: Option<&Path>) -> Result<Option<output::OutputLock>, ExitCode> {
    let Some(path) = record else {
        return Ok(None);
    };
    // A device (`--record /dev/null`) is written in place and needs no lock beside it
    // (that would be a file in /dev).
    if output::is_special(path) {
        return Ok(None);
    }
    match output::lock_file(path) {
        Ok(l) => Ok(Some(l)),
        Err(e) => {
            eprintln!("skybench: error: {}", skybench::error_chain(&e));
            Err(ExitCode::from(output::EXIT_OUTPUT))
        }
    }
}

/// Finalises the streamed evidence (if recording), then prints the verdict (if
/// `verdict`) and where the evidence is — or that it was NOT written, with the path and
/// the error, on the same screen as the verdict. The verdict is never printed before its
/// evidence is on disk. Returns false when the evidence could not be written.
pub fn conclude(
    record: Option<(&Path, runner::record::StreamRecorder<'_>)>,
    outcome: &RunOutcome,
    judged: &Result<runner::record::Judged, crate::score::ScoreError>,
    verdict: bool,
) -> bool {
    let finished = record.map(|(path, rec)| (path, rec.finish(outcome, judged)));
    // Even a grep for the verdict line sees that it stands without evidence.
    let note = match &finished {
        Some((_, Err(_))) => " (evidence NOT written, see below)",
        _ => "",
    };
    if verdict {
        match judged {
            Ok(j) => print_verdict_noted(&j.verdict, note),
            Err(e) => println!(
                "  verdict:    not computed: {}{note}",
                skybench::error_chain(e)
            ),
        }
    }
    match finished {
        None => true,
        Some((path, Ok(summary))) => {
            println!(
                "  evidence:   {} ({} messages, {} chunks, {} attachments, {} bytes)",
                path.display(),
                summary.messages,
                summary.chunks,
                summary.attachments,
                summary.bytes
            );
            true
        }
        Some((path, Err(e))) => {
            let partial = output::partial_path(path);
            let kept = if partial.is_file() {
                format!(" (what was written is in {})", partial.display())
            } else {
                String::new()
            };
            // The error names the file first (every evidence error does): `PATH: …`.
            let line = format!("evidence NOT written: {}{kept}", skybench::error_chain(&e));
            println!("  {line}");
            eprintln!("skybench: error: {line}");
            false
        }
    }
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
    let mut evidence_ok = true;
    if let Some(path) = record
        && let Err(w) = runner::record::write_error_evidence(
            path,
            scene_path,
            Some(scene),
            clock,
            &skybench::error_chain(&e),
        )
    {
        eprintln!(
            "skybench: error: evidence NOT written: {}",
            skybench::error_chain(&w)
        );
        evidence_ok = false;
    }
    if e.is_bad_scene() {
        eprintln!("{}: {}", scene_path.display(), skybench::error_chain(&e));
        return Ok(ExitCode::from(2));
    }
    if !evidence_ok {
        eprintln!(
            "skybench: error: {}: cannot {verb}: {}",
            scene_path.display(),
            skybench::error_chain(&e)
        );
        return Ok(ExitCode::from(output::EXIT_OUTPUT));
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

/// Prints the verdict: pass/fail (with `note` on that line) and every failed criterion
/// with value and threshold, and its cause (flight software or sensor-limited).
fn print_verdict_noted(v: &crate::score::Verdict, note: &str) {
    println!(
        "  verdict:    {}{note}",
        match v.outcome {
            crate::score::Outcome::Passed => "PASS",
            crate::score::Outcome::Failed => "FAIL",
            crate::score::Outcome::CouldNotRun => "COULD NOT RUN",
        }
    );
    for c in v.failed() {
        println!("    ✗ {c}");
        if let Some(a) = &c.attribution {
            println!("      cause: {a}");
        }
    }
    if let Some(e) = &v.attribution_error {
        println!("  attribution: not computed: {e}");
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
    // Complete under its name or not there at all: a full disk leaves no half a JSON.
    output::write_atomic(path, (text + "\n").as_bytes())?;
    Ok(())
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
    if let Some(line) = o.link_stats.as_ref().and_then(|l| l.signing.describe()) {
        println!("  signing:    {line}");
    }
    if let Some(peer) = &o.link_peer {
        let signed = o
            .link_stats
            .as_ref()
            .is_some_and(|l| l.signing.key_fingerprint.is_some());
        let who = peer.peer.as_deref().unwrap_or(if signed {
            "none (nobody sent a frame signed with the key)"
        } else {
            "none (nobody sent a valid frame)"
        });
        let changes = match peer.changes.len() {
            0 => String::new(),
            n => format!(", changed {n}× (the flight software reopened its socket)"),
        };
        println!("  peer:       {who}{changes}");
        if let Some(line) = peer.describe_strangers() {
            println!("  strangers:  {line}");
        }
    }
    if let Some(l) = &o.link_stats
        && l.raw_log_dropped > 0
    {
        println!(
            "  raw log:    {} MAVLink records ({} bytes) not kept: the raw log's caps were reached",
            l.raw_log_dropped, l.raw_log_dropped_bytes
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
