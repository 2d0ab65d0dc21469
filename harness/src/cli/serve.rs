//! `skybench serve`: the bench in real time without a flight software of its
//! own — the RS400 line on a pty or a real port, optionally the vehicle link —
//! for a real flight computer or a hand-started FSW.

use super::faults::FaultArgs;
use std::io::Write;
use std::path::PathBuf;
use std::process::ExitCode;
use std::time::Instant;

use crate::runner::{self, ClockChoice, Observer, Ready, Recorded, Rs400Port, RunConfig, Status};
use crate::signals;
use anyhow::Context;
use skybench::rs400::LinkState;
use skybench::scene;

/// Arguments of `skybench serve`.
#[derive(clap::Args)]
pub struct ServeArgs {
    /// Scene file (TOML).
    pub scene: PathBuf,
    /// `pty` for a new pseudo-terminal, or a serial device path.
    #[arg(long, default_value = "pty")]
    pub rs400: String,
    /// Keep a stable symlink to the pty's slave here.
    #[arg(long)]
    pub link: Option<PathBuf>,
    /// Baud (default: the scene's line).
    #[arg(long)]
    pub baud: Option<u32>,
    /// Open the MAVLink vehicle link at this address (else the internal autopilot flies the mission).
    #[arg(long)]
    pub mavlink: Option<String>,
    /// MAVLink 2 signing on the vehicle link: FILE holds the 32-byte key as 64 hex
    /// digits, or a passphrase (key = SHA-256 of it, as MAVProxy's `signing setup`).
    /// The bench then signs all it sends and takes only frames signed with the key.
    #[arg(long, value_name = "FILE")]
    pub mavlink_signing_key: Option<PathBuf>,
    /// Stop after this many seconds (default: until Ctrl-C).
    #[arg(long)]
    pub duration: Option<f64>,
    /// Print the frame timing report at the end.
    #[arg(long)]
    pub stats: bool,
    /// Write the session's evidence (MCAP: poses, truth, beams, RS400 bytes and MAVLink both
    /// ways, scene, metadata), finalised on every exit including Ctrl-C.
    #[arg(long)]
    pub record: Option<PathBuf>,
    #[command(flatten)]
    pub faults: FaultArgs,
}

/// The FSW command line the evidence names for a serve session: the flight computer is
/// outside the bench.
pub const EXTERNAL_FSW: &str = "external";

/// Prints where to connect, then a status line on stderr about twice a second (with the
/// number of faults injected so far, and the latest one, when the scene has faults).
#[derive(Default)]
struct Console {
    last: Option<Instant>,
    faults: usize,
    last_fault: Option<String>,
}

impl Observer for Console {
    fn ready(&mut self, info: &Ready) {
        println!("rs400: {} ({} baud)", info.rs400_path.display(), info.baud);
        if let Some(peer) = &info.mavlink_peer {
            println!("mavlink: {peer}");
        }
        let _ = std::io::stdout().flush();
    }

    fn status(&mut self, s: &Status) {
        if self.last.is_some_and(|t| t.elapsed().as_millis() < 500) {
            return;
        }
        self.last = Some(Instant::now());
        let line = match s.line {
            LinkState::Connected => "connected",
            LinkState::NoReader => "no reader",
            LinkState::Disconnected => "disconnected",
        };
        let d = &s.device;
        let faults = match &self.last_fault {
            Some(f) => format!(" faults={} (last: {f})", self.faults),
            None => String::new(),
        };
        eprint!(
            "\rt={:8.1}s frames={} no-target={} host-cmds={} line-errors={} line={line}{}{faults}   ",
            s.sim_time_s,
            d.frames_sent,
            d.no_target_frames,
            d.host_commands,
            d.line_errors,
            if s.mavlink_connected {
                if s.offboard {
                    " mavlink=offboard"
                } else {
                    " mavlink=auto"
                }
            } else {
                ""
            }
        );
        let _ = std::io::stderr().flush();
    }

    fn record(&mut self, new: &Recorded<'_>) {
        if let Some(f) = new.faults.last() {
            self.faults += new.faults.len();
            self.last_fault = Some(format!("{:?} at {:.1} s", f.kind, f.t_us as f64 * 1e-6));
        }
    }
}

/// Runs `skybench serve`.
pub fn run(a: ServeArgs) -> anyhow::Result<ExitCode> {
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
    if let Some(d) = a.duration
        && !(d.is_finite() && d > 0.0)
    {
        anyhow::bail!("--duration {d}: expected a positive number of seconds");
    }
    if a.mavlink_signing_key.is_some() && a.mavlink.is_none() {
        eprintln!(
            "skybench: error: --mavlink-signing-key signs the vehicle link: it needs --mavlink ADDR"
        );
        return Ok(ExitCode::from(2));
    }
    // A scene's key without --mavlink: there is no vehicle link to sign.
    let signing_key = match a.mavlink {
        Some(_) => match super::run::load_signing_key(a.mavlink_signing_key.as_deref(), &scene) {
            Ok(k) => k,
            Err(code) => return Ok(code),
        },
        None => None,
    };
    signals::install().context("installing the Ctrl-C handler")?;
    let cfg = RunConfig {
        signing_key,
        clock: ClockChoice::Realtime,
        fsw: None,
        mavlink: a.mavlink.clone(),
        rs400: if a.rs400 == "pty" {
            Rs400Port::Pty {
                link: a.link.clone(),
            }
        } else {
            Rs400Port::Serial(PathBuf::from(&a.rs400))
        },
        baud: a.baud,
        // Until Ctrl-C: about 30 years of sim time.
        duration_s: Some(a.duration.unwrap_or(1e9)),
        stop_on_mission_complete: false,
        scene_path: Some(a.scene.clone()),
        raw_log: a.record.is_some(),
        // Hours of 200 Hz shots would grow without bound: keep them only for a recording.
        keep_streams: a.record.is_some(),
        ..RunConfig::default()
    };
    let mut console = Console::default();
    // The evidence is written as the session goes: a power cut keeps all but the last chunk.
    let _lock = match super::run::lock_record(a.record.as_deref()) {
        Ok(l) => l,
        Err(code) => return Ok(code),
    };
    let mut recorder = match &a.record {
        Some(path) => match runner::record::StreamRecorder::create(
            path,
            &a.scene,
            &scene,
            cfg.clock,
            Some(vec![EXTERNAL_FSW.to_string()]),
            a.faults.metadata(),
            Some(&mut console),
        ) {
            Ok(r) => Some(r),
            Err(e) => {
                eprintln!(
                    "skybench: error: cannot record: {}",
                    skybench::error_chain(&e)
                );
                return Ok(ExitCode::from(crate::output::EXIT_OUTPUT));
            }
        },
        None => None,
    };
    let result = match recorder.as_mut() {
        Some(r) => runner::run_observed(&scene, &cfg, r),
        None => runner::run_observed(&scene, &cfg, &mut Console::default()),
    };
    let mut outcome = match result {
        Ok(o) => o,
        Err(e) => {
            drop(recorder);
            return super::run::run_failed(
                e,
                a.record.as_deref(),
                &a.scene,
                &scene,
                cfg.clock,
                "serve",
            );
        }
    };
    eprintln!();
    outcome.fsw_command = Some(vec![EXTERNAL_FSW.to_string()]);
    super::run::print_summary(&outcome);
    let mut outputs_ok = true;
    if let (Some(path), Some(rec)) = (&a.record, recorder) {
        let judged = runner::record::judge(&scene, &outcome);
        outputs_ok = super::run::conclude(Some((path, rec)), &outcome, &judged, true);
    }
    if a.stats
        && let Some(t) = &outcome.line_timing
    {
        println!("frame timing ({} frames, {} bytes):", t.frames, t.bytes);
        let us =
            |ns: Option<u64>| ns.map_or("n/a".to_string(), |n| format!("{:.0} µs", n as f64 / 1e3));
        println!(
            "  deviation of bytes from their slot: p50 ≤ {}, p99 ≤ {}, max {:.1} µs, mean {:.1} µs",
            us(t.p50_deviation_ns),
            us(t.p99_deviation_ns),
            t.max_deviation_ns as f64 / 1e3,
            t.mean_deviation_ns / 1e3
        );
        println!(
            "  frame start after due: max {:.1} µs",
            t.max_start_late_ns as f64 / 1e3
        );
        match t.effective_baud {
            Some(b) => println!(
                "  effective baud: {b:.1} ({:+.2} % of {})",
                (b / f64::from(t.baud) - 1.0) * 100.0,
                t.baud
            ),
            None => println!("  effective baud: n/a (nothing paced)"),
        }
    }
    Ok(ExitCode::from(match outcome.exit_code() {
        130 => 130,
        _ if !outputs_ok => crate::output::EXIT_OUTPUT,
        c => c,
    }))
}
