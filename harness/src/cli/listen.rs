//! `skybench listen`: decode RS400 frames from a serial device (a pty or a real
//! RS400 on a USB adapter) and print them with timestamps and intervals.

use std::io::Write;
use std::path::PathBuf;
use std::process::ExitCode;
use std::sync::atomic::{AtomicBool, Ordering};
use std::time::{Duration, Instant};

use anyhow::Context;
use skybench::rs400::Transport;
use skybench::rs400::Unit;
use skybench::rs400::{Decoder, Profile, Reading};

/// Set by SIGINT/SIGTERM: print the summary and exit.
static STOP: AtomicBool = AtomicBool::new(false);

extern "C" fn on_signal(_: nix::libc::c_int) {
    STOP.store(true, Ordering::SeqCst);
}

/// Arguments of `skybench listen`.
#[derive(clap::Args)]
pub struct ListenArgs {
    /// Serial device to read (e.g. /dev/ttyUSB0, /dev/pts/7, or a `--link` path).
    pub device: PathBuf,
    /// Protocol profile TOML, merged over the built-in profile.
    #[arg(long)]
    pub profile: Option<PathBuf>,
    /// Baud rate (overrides the profile's).
    #[arg(long)]
    pub baud: Option<u32>,
    /// Stop after this many frames.
    #[arg(long)]
    pub count: Option<u64>,
    /// Stop after this many seconds.
    #[arg(long)]
    pub duration: Option<f64>,
    /// Host command to send first (repeatable; the profile's terminator is appended), e.g. `--send C`.
    #[arg(long)]
    pub send: Vec<String>,
    /// Print only the summary.
    #[arg(long)]
    pub quiet: bool,
}

/// Runs `skybench listen`.
pub fn run(a: ListenArgs) -> anyhow::Result<ExitCode> {
    let mut profile = Profile::load(a.profile.as_deref())?;
    if let Some(b) = a.baud {
        anyhow::ensure!(b > 0, "--baud must be positive");
        profile.serial.baud = b;
    }
    if let Some(d) = a.duration {
        anyhow::ensure!(
            d.is_finite() && d > 0.0,
            "--duration must be a positive number of seconds, got {d}"
        );
    }
    install_signal_handlers()?;
    let line = profile.serial_line();
    let mut port = Transport::serial(&a.device, &line)
        .with_context(|| format!("opening {} for listening", a.device.display()))?;
    for cmd in &a.send {
        let bytes = format!("{cmd}{}", profile.commands.terminator);
        let out = port.write(bytes.as_bytes());
        anyhow::ensure!(
            out.dropped == 0,
            "could not send {cmd:?} to {}",
            a.device.display()
        );
    }
    eprintln!(
        "listening on {} ({} baud {}{}{}, profile {})",
        a.device.display(),
        line.baud,
        line.data_bits,
        match line.parity {
            skybench::rs400::Parity::None => 'N',
            skybench::rs400::Parity::Even => 'E',
            skybench::rs400::Parity::Odd => 'O',
        },
        line.stop_bits,
        profile.name
    );
    let mut dec = Decoder::new(&profile);
    let start = Instant::now();
    let deadline = a.duration.map(|d| start + Duration::from_secs_f64(d));
    let mut intervals_ms: Vec<f64> = Vec::new();
    let mut last: Option<Instant> = None;
    let (mut ranges, mut no_target, mut errors) = (0u64, 0u64, 0u64);
    let mut state = port.state();
    let mut buf = [0u8; 1024];
    let stdout = std::io::stdout();
    let mut out = stdout.lock();
    'outer: while !STOP.load(Ordering::SeqCst) {
        if deadline.is_some_and(|d| Instant::now() >= d) {
            break;
        }
        let _ = port.refresh();
        if port.state() != state {
            state = port.state();
            eprintln!(
                "[{:10.6} s] link {:?}",
                start.elapsed().as_secs_f64(),
                state
            );
        }
        let n = port.read(&mut buf);
        if n == 0 {
            std::thread::sleep(Duration::from_micros(500));
            continue;
        }
        let now = Instant::now();
        for r in dec.feed(buf.get(..n).unwrap_or(&[])) {
            let dt = last.map(|l| now.duration_since(l).as_secs_f64() * 1e3);
            last = Some(now);
            if let Some(dt) = dt {
                intervals_ms.push(dt);
            }
            let text = match r {
                Reading::Range { value, unit } => {
                    ranges += 1;
                    let u = match unit {
                        Unit::Metres => "m",
                        Unit::Feet => "ft",
                        Unit::Yards => "yd",
                    };
                    format!("{value:10.2} {u}")
                }
                Reading::NoTarget => {
                    no_target += 1;
                    "no target".to_string()
                }
                Reading::Error(c) => {
                    errors += 1;
                    format!("error {c:02}")
                }
            };
            if !a.quiet {
                let dt = dt.map_or_else(|| "         -".to_string(), |d| format!("{d:10.3}"));
                // A closed stdout (e.g. `| head`) ends listening, not with a panic.
                if writeln!(
                    out,
                    "{:12.6} s  Δ{dt} ms  {text}",
                    now.duration_since(start).as_secs_f64()
                )
                .is_err()
                {
                    break 'outer;
                }
            }
            if a.count.is_some_and(|c| dec.frames() >= c) {
                break 'outer;
            }
        }
    }
    let _ = out.flush();
    drop(out);
    print_summary(
        start.elapsed(),
        &dec,
        ranges,
        no_target,
        errors,
        &mut intervals_ms,
    );
    Ok(ExitCode::SUCCESS)
}

fn print_summary(
    elapsed: Duration,
    dec: &Decoder,
    ranges: u64,
    no_target: u64,
    errors: u64,
    iv: &mut [f64],
) {
    println!("--- {:.3} s", elapsed.as_secs_f64());
    println!(
        "frames {} (range {ranges}, no target {no_target}, error {errors}), garbage bytes {}",
        dec.frames(),
        dec.garbage_bytes()
    );
    if iv.is_empty() {
        println!("interval: n/a (fewer than two frames)");
        return;
    }
    iv.sort_by(f64::total_cmp);
    let mean = iv.iter().sum::<f64>() / iv.len() as f64;
    let p99_i = ((iv.len() as f64 * 0.99).ceil() as usize)
        .saturating_sub(1)
        .min(iv.len() - 1);
    let p99 = iv.get(p99_i).copied().unwrap_or(f64::NAN);
    let max = iv.last().copied().unwrap_or(f64::NAN);
    println!(
        "interval ms: mean {mean:.3} ({:.2} Hz), p99 {p99:.3}, max {max:.3}",
        if mean > 0.0 { 1e3 / mean } else { f64::NAN }
    );
}

fn install_signal_handlers() -> anyhow::Result<()> {
    use nix::sys::signal::{SaFlags, SigAction, SigHandler, SigSet, Signal, sigaction};
    let act = SigAction::new(
        SigHandler::Handler(on_signal),
        SaFlags::empty(),
        SigSet::empty(),
    );
    for sig in [Signal::SIGINT, Signal::SIGTERM] {
        // SAFETY: the handler only stores to an atomic, which is async-signal-safe.
        unsafe { sigaction(sig, &act) }.with_context(|| format!("installing a {sig} handler"))?;
    }
    Ok(())
}
