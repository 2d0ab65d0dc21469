//! Criterion bench: the lockstep closed loop end to end — the harness's runner
//! (`runner::run`) and a flight software in its own process, over a real pty and
//! UDP loopback, as `skybench run` flies them.
//!
//! - `lockstep/round_trip_open_field_60s`: a flight software that only answers:
//!   each state is acknowledged with its stamp, after the serial line is drained,
//!   by `saa fly`'s own MAVLink client and serial reader and its idle wait
//!   (`MavClient::wait_readable`), with no avoidance behind them. An open field,
//!   60 s (3001 states, 601 shots into nothing): the hand-over between the two
//!   processes, the pty's settle wait, encoding and decoding a state, the
//!   simulation step. Its floor is the machine's scheduler (`docs/closed-loop.md`,
//!   "Numbers").
//! - `lockstep/fig14_saa_fly`: the same runner with `saa fly`'s whole loop
//!   (`skybench_saa::fly::run` with `saa fly`'s defaults) on
//!   `scenes/paper/fig14-short.toml` (2602 states): on top, the tower's beam hits
//!   (parry's GJK casts against a cylinder), the map updates of each return and
//!   the plans. `skybench run scenes/paper/fig14-short.toml` prints the same
//!   run's real-time factor.
//!
//! The flight software is this bench binary itself, started by the runner as
//! `lockstep-HASH --as-echo|--as-saa RS400 BAUD MAVLINK`, so it is always built
//! from the sources being measured (a separately built `saa` could be stale).
//! Each iteration is one whole run: FSW start, connect phase, flight, stop.
//! Throughput is in states (ticks). Run with
//! `cargo bench -p skybench-benches --bench lockstep`.
//! On the shared 2-core machine, compare builds interleaved: the hand-over
//! follows the neighbours' load more than our code.

use std::path::{Path, PathBuf};
use std::process::ExitCode;
use std::time::{Duration, Instant};

use criterion::{Criterion, SamplingMode, Throughput, criterion_group};
use skybench::scene::{Scene, load_file, load_str};
use skybench_harness::runner::{ClockChoice, EndReason, FswSpec, RunConfig, run};
use skybench_saa::fly::mavlink_client::MavClient;
use skybench_saa::fly::serial::SerialLine;
use skybench_saa::fly::{FlyConfig, run as fly};

/// The argument that makes this binary the answering flight software.
const AS_ECHO: &str = "--as-echo";
/// The argument that makes this binary `saa fly`.
const AS_SAA: &str = "--as-saa";

/// An open field: a straight mission, nothing for the beam to hit.
const OPEN_FIELD: &str = r#"
name = "open-field"
seed = 1
duration_s = 60
[vehicle]
position_m = [0, 0, -50]
heading_deg = 0
[[mission.waypoints]]
position_m = [2000, 0, -50]
"#;

fn repo() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .parent()
        .map(Path::to_path_buf)
        .unwrap_or_default()
}

/// A lockstep run of `scene` with this binary as the flight software (`role`).
fn config(role: &str) -> RunConfig {
    let exe = std::env::current_exe().expect("bench executable");
    let exe = shlex::try_quote(&exe.to_string_lossy())
        .expect("quotable path")
        .into_owned();
    RunConfig {
        clock: ClockChoice::Lockstep,
        fsw: Some(FswSpec {
            command: format!("{exe} {role} {{rs400}} {{baud}} {{mavlink}}"),
            log: None,
        }),
        ..RunConfig::default()
    }
}

/// One run; panics unless it flew to its natural end.
fn fly_once(scene: &Scene, cfg: &RunConfig, end: EndReason) -> u64 {
    let out = run(scene, cfg).expect("run starts");
    assert_eq!(out.reason, end, "{:?}", out.reason);
    out.poses.len() as u64
}

fn bench(c: &mut Criterion) {
    let open = load_str(OPEN_FIELD, "open-field", Path::new(".")).expect("scene");
    let fig14 = load_file(&repo().join("scenes/paper/fig14-short.toml")).expect("fig14");
    let echo = config(AS_ECHO);
    let saa = config(AS_SAA);
    // One run each first: the tick counts for the throughput, and a check that both
    // fly to their end before anything is timed.
    let open_ticks = fly_once(&open, &echo, EndReason::Duration);
    let fig14_ticks = fly_once(&fig14, &saa, EndReason::MissionComplete);

    let mut g = c.benchmark_group("lockstep");
    g.sampling_mode(SamplingMode::Flat);
    g.sample_size(10);
    g.measurement_time(Duration::from_secs(8));
    g.throughput(Throughput::Elements(open_ticks));
    g.bench_function("round_trip_open_field_60s", |b| {
        b.iter(|| fly_once(&open, &echo, EndReason::Duration))
    });
    g.throughput(Throughput::Elements(fig14_ticks));
    g.bench_function("fig14_saa_fly", |b| {
        b.iter(|| fly_once(&fig14, &saa, EndReason::MissionComplete))
    });
    g.finish();
}

criterion_group!(benches, bench);

/// The answering flight software: every new state is acknowledged with its stamp
/// (SYSTEM_TIME) after the RS400 line is drained, as `saa fly` does, with nothing
/// computed in between. Ends when the runner stops it (SIGTERM) or the bench is
/// silent for 5 s.
fn echo(rs400: &str, baud: u32, mavlink: &str) -> ExitCode {
    let (Ok(mut serial), Ok(mut mav)) = (
        SerialLine::open(Path::new(rs400), baud),
        MavClient::open(mavlink),
    ) else {
        eprintln!("lockstep bench: cannot open {rs400} or {mavlink}");
        return ExitCode::FAILURE;
    };
    let started = Instant::now();
    let (mut last_ack, mut last_hb, mut last_rx) = (None::<u32>, None::<Instant>, Instant::now());
    let mut line = Vec::new();
    while last_rx.elapsed() < Duration::from_secs(5) {
        if last_hb.is_none_or(|t| t.elapsed() >= Duration::from_secs(1)) {
            mav.send_heartbeat();
            last_hb = Some(Instant::now());
        }
        let polled = mav.poll(started.elapsed().as_millis() as u64);
        if polled.any {
            last_rx = Instant::now();
        }
        match polled.max_time_boot_ms {
            Some(t) if last_ack.is_none_or(|a| t > a) => {
                line.clear();
                let _ = serial.read_available(&mut line);
                mav.send_ack(t);
                last_ack = Some(t);
            }
            _ if !polled.any => mav.wait_readable(10),
            _ => {}
        }
    }
    ExitCode::SUCCESS
}

fn main() -> ExitCode {
    let args: Vec<String> = std::env::args().collect();
    if let [_, role, rs400, baud, mavlink] = args.as_slice()
        && (role == AS_ECHO || role == AS_SAA)
    {
        let Ok(baud) = baud.parse() else {
            eprintln!("lockstep bench: bad baud {baud:?}");
            return ExitCode::FAILURE;
        };
        if role == AS_ECHO {
            return echo(rs400, baud, mavlink);
        }
        return match fly(&FlyConfig::new(rs400.into(), baud, mavlink.clone())) {
            Ok(()) => ExitCode::SUCCESS,
            Err(e) => {
                eprintln!("lockstep bench: saa fly: {e}");
                ExitCode::FAILURE
            }
        };
    }
    benches();
    Criterion::default().configure_from_args().final_summary();
    ExitCode::SUCCESS
}
