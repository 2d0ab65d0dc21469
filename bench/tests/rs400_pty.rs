//! RS400 end to end over a real pty: a scripted measurement sequence through
//! the paced line, host commands changing the output, and a garbage flood
//! that changes only the counters. Timing is asserted loosely (counts in
//! windows with generous tolerance), never tightly.

use std::sync::Arc;
use std::sync::atomic::{AtomicUsize, Ordering};
use std::time::{Duration, Instant};

use rand::{RngExt, SeedableRng};
use rand_chacha::ChaCha8Rng;
use skybench::rig::{LineRunner, MeasurementSource};
use skybench::rs400::{Decoder, Profile, Reading, Rs400Device};
use skybench::rs400::{HostEvent, HostParser};
use skybench::rs400::{LinkState, Transport};

/// The scripted measurement k: a range in metres, `None` (no target) every 7th.
fn script(k: usize) -> Option<f64> {
    (k % 7 != 3).then(|| 5.0 + (k as f64 * 3.217) % 350.0)
}

/// A device that starts silent (so no frame is lost before the reader is there) and a runner
/// whose source plays `script`; returns the runner, the reader and the shot counter.
fn setup(rate_hz: f64) -> (LineRunner, Transport, Arc<AtomicUsize>, Profile) {
    let profile = Profile::from_toml_over_builtin("[device]\npower_on = \"stopped\"\n", "test")
        .expect("profile");
    let device = Rs400Device::new(&profile, rate_hz).expect("device");
    let shots = Arc::new(AtomicUsize::new(0));
    let s = shots.clone();
    let source =
        MeasurementSource::Function(Box::new(move |_t| script(s.fetch_add(1, Ordering::SeqCst))));
    let runner =
        LineRunner::spawn(Transport::pty(None).expect("pty"), device, source).expect("runner");
    // The flight-software side: the slave opened as an ordinary serial port (raw termios via serialport).
    let reader =
        Transport::serial(runner.device_path(), &profile.serial_line()).expect("open slave");
    let t0 = Instant::now();
    while runner.stats().link != LinkState::Connected {
        assert!(
            t0.elapsed() < Duration::from_secs(5),
            "runner never saw the reader"
        );
        std::thread::sleep(Duration::from_millis(5));
    }
    (runner, reader, shots, profile)
}

fn send(reader: &mut Transport, bytes: &[u8]) {
    let mut rest = bytes;
    let t0 = Instant::now();
    while !rest.is_empty() {
        let out = reader.write(rest);
        rest = rest.get(out.written..).unwrap_or(&[]);
        if out.written == 0 {
            assert!(
                t0.elapsed() < Duration::from_secs(10),
                "cannot write to the line"
            );
            std::thread::sleep(Duration::from_millis(1));
        }
    }
}

/// Reads and decodes for `dur`.
fn collect(reader: &mut Transport, dec: &mut Decoder, dur: Duration) -> Vec<Reading> {
    let mut out = Vec::new();
    let mut buf = [0u8; 1024];
    let t0 = Instant::now();
    while t0.elapsed() < dur {
        let n = reader.read(&mut buf);
        if n == 0 {
            std::thread::sleep(Duration::from_millis(1));
        }
        out.extend(dec.feed(&buf[..n]));
    }
    out
}

fn assert_matches_script(frames: &[Reading], first_shot: usize) {
    for (i, r) in frames.iter().enumerate() {
        let k = first_shot + i;
        match (script(k), r) {
            (None, Reading::NoTarget) => {}
            (Some(want), Reading::Range { .. }) => {
                let got = r.range_m().unwrap_or(f64::NAN);
                assert!(
                    (got - want).abs() <= 0.01,
                    "shot {k}: got {got} m, scripted {want} m"
                );
            }
            (want, got) => panic!("shot {k}: got {got:?}, scripted {want:?}"),
        }
    }
}

#[test]
fn scripted_sequence_arrives_exactly() {
    let (runner, mut reader, shots, profile) = setup(50.0);
    let mut dec = Decoder::new(&profile);
    send(&mut reader, b"C\r");
    let frames = collect(&mut reader, &mut dec, Duration::from_millis(2000));
    send(&mut reader, b"X\r");
    let tail = collect(&mut reader, &mut dec, Duration::from_millis(150));
    let stats = runner.stop();
    let all: Vec<Reading> = frames.into_iter().chain(tail).collect();
    assert!(
        all.len() >= 70 && all.len() <= 110,
        "{} frames at 50 Hz in ~2 s",
        all.len()
    );
    assert_matches_script(&all, 0);
    assert_eq!(
        all.len(),
        shots.load(Ordering::SeqCst),
        "every shot reached the reader"
    );
    let no_target = all
        .iter()
        .filter(|r| matches!(r, Reading::NoTarget))
        .count();
    assert_eq!(
        no_target,
        (0..all.len()).filter(|k| script(*k).is_none()).count()
    );
    assert_eq!(dec.garbage_bytes(), 0);
    assert_eq!(stats.device.bytes_dropped, 0);
    assert_eq!(stats.device.host_commands, 2);
    // Paced, and never faster than the line: a burst would overrun a real UART. How
    // much slower a loaded machine makes it is a timing, for the rs400 bench to
    // measure, not for a test to bound (under load it fell to 8925 baud).
    let baud = stats.pacer.effective_baud().unwrap_or(0.0);
    assert!(baud > 0.0 && baud <= 9600.0 * 1.05, "effective baud {baud}");
}

#[test]
fn host_commands_change_the_output() {
    let (runner, mut reader, _shots, profile) = setup(50.0);
    let mut dec = Decoder::new(&profile);
    // Powered on stopped: silence.
    assert!(collect(&mut reader, &mut dec, Duration::from_millis(300)).is_empty());
    // Single shot: exactly one frame.
    send(&mut reader, b"S\r");
    let one = collect(&mut reader, &mut dec, Duration::from_millis(400));
    assert_eq!(one.len(), 1, "{one:?}");
    // Continuous at 50 Hz, then 20 Hz: counts in 1 s windows, loosely.
    send(&mut reader, b"C\r");
    let _ = collect(&mut reader, &mut dec, Duration::from_millis(100));
    let at50 = collect(&mut reader, &mut dec, Duration::from_millis(1000)).len();
    assert!((35..=65).contains(&at50), "{at50} frames/s at 50 Hz");
    send(&mut reader, b"r20\r\n");
    let _ = collect(&mut reader, &mut dec, Duration::from_millis(100));
    let at20 = collect(&mut reader, &mut dec, Duration::from_millis(1000)).len();
    assert!((12..=28).contains(&at20), "{at20} frames/s at 20 Hz");
    // Refused rates answer with error frames and keep the old rate.
    send(&mut reader, b"R500\rR100\r");
    let mixed = collect(&mut reader, &mut dec, Duration::from_millis(300));
    assert!(mixed.contains(&Reading::Error(3)), "{mixed:?}");
    assert!(mixed.contains(&Reading::Error(4)), "{mixed:?}");
    // Unit change shows in the frames.
    send(&mut reader, b"UF\r");
    let _ = collect(&mut reader, &mut dec, Duration::from_millis(100));
    let feet = collect(&mut reader, &mut dec, Duration::from_millis(300));
    assert!(
        feet.iter().any(|r| matches!(
            r,
            Reading::Range {
                unit: skybench::rs400::Unit::Feet,
                ..
            }
        )),
        "{feet:?}"
    );
    // Stop: nothing follows (after the frame already on the wire).
    send(&mut reader, b"X\r");
    let _ = collect(&mut reader, &mut dec, Duration::from_millis(100));
    let after = collect(&mut reader, &mut dec, Duration::from_millis(400));
    assert!(after.is_empty(), "{after:?}");
    // Restart.
    send(&mut reader, b"C\r");
    let again = collect(&mut reader, &mut dec, Duration::from_millis(500));
    assert!(again.len() >= 5, "{} frames after restart", again.len());
    let stats = runner.stop();
    assert_eq!(stats.device.refused_commands, 2);
    assert_eq!(dec.garbage_bytes(), 0);
}

#[test]
fn garbage_flood_changes_only_the_counters() {
    // 100 kB of seeded random bytes with no valid command in them.
    let profile = Profile::builtin();
    let mut seed = 100;
    let flood = loop {
        let mut rng = ChaCha8Rng::seed_from_u64(seed);
        let v: Vec<u8> = (0..100_000).map(|_| rng.random()).collect();
        let events = HostParser::new(&profile).feed(&v);
        if events
            .iter()
            .all(|e| matches!(e, HostEvent::Ignored { .. }))
        {
            break v;
        }
        seed += 1;
    };
    let (runner, mut reader, _shots, profile) = setup(50.0);
    let mut dec = Decoder::new(&profile);
    send(&mut reader, b"C\r");
    let mut frames = collect(&mut reader, &mut dec, Duration::from_millis(300));
    for chunk in flood.chunks(2_000) {
        send(&mut reader, chunk);
        frames.extend(collect(&mut reader, &mut dec, Duration::from_millis(5)));
    }
    // End the last garbage line, then keep reading.
    send(&mut reader, b"\r");
    frames.extend(collect(&mut reader, &mut dec, Duration::from_millis(700)));
    send(&mut reader, b"X\r");
    frames.extend(collect(&mut reader, &mut dec, Duration::from_millis(150)));
    let stats = runner.stop();
    assert!(frames.len() >= 30, "{} frames", frames.len());
    assert_matches_script(&frames, 0);
    assert_eq!(dec.garbage_bytes(), 0, "no garbage came back on the output");
    assert_eq!(stats.device.error_frames, 0);
    assert_eq!(stats.device.host_commands, 2);
    assert!(
        stats.device.garbage_bytes > 90_000,
        "{}",
        stats.device.garbage_bytes
    );
    assert!(stats.host_bytes >= 100_000 + 5);
}

#[test]
fn no_reader_drops_and_counts_then_reconnects() {
    let profile = Profile::builtin();
    let device = Rs400Device::new(&profile, 50.0).expect("device");
    let runner = LineRunner::spawn(
        Transport::pty(None).expect("pty"),
        device,
        MeasurementSource::Function(Box::new(|_| Some(42.0))),
    )
    .expect("runner");
    std::thread::sleep(Duration::from_millis(300));
    let s = runner.stats();
    assert_eq!(s.link, LinkState::NoReader);
    assert!(
        s.device.frames_sent >= 5 && s.device.bytes_dropped >= 5 * 15,
        "{s:?}"
    );
    let mut reader = Transport::serial(runner.device_path(), &profile.serial_line()).expect("open");
    let mut dec = Decoder::new(&profile);
    let frames = collect(&mut reader, &mut dec, Duration::from_millis(500));
    assert!(frames.len() >= 10, "{}", frames.len());
    assert!(frames.iter().all(|r| *r
        == Reading::Range {
            value: 42.0,
            unit: skybench::rs400::Unit::Metres
        }));
    drop(reader);
    std::thread::sleep(Duration::from_millis(100));
    let s = runner.stop();
    assert_eq!(s.link, LinkState::NoReader);
    assert_eq!(s.device.reconnects, 1);
}

#[test]
fn serial_port_reopens_when_the_device_returns() {
    // A "USB adapter" that vanishes and comes back: a pty behind a stable link.
    let dir = std::env::temp_dir().join(format!("rs400-usb-{}", std::process::id()));
    std::fs::create_dir_all(&dir).expect("dir");
    let link = dir.join("ttyUSB0");
    let line = Profile::builtin().serial_line();
    let mut dev = Transport::pty(Some(&link)).expect("pty");
    let mut port = Transport::serial(&link, &line).expect("open");
    let _ = dev.refresh();
    let mut buf = [0u8; 64];
    drop(dev); // unplugged: the pty and its link disappear
    let t0 = Instant::now();
    while port.state() == LinkState::Connected && t0.elapsed() < Duration::from_secs(3) {
        let _ = port.read(&mut buf);
        let _ = port.write(b"x");
        std::thread::sleep(Duration::from_millis(10));
    }
    assert_eq!(port.state(), LinkState::Disconnected);
    let mut dev = Transport::pty(Some(&link)).expect("pty again");
    let t0 = Instant::now();
    while port.refresh() != Some(LinkState::Connected) {
        assert!(t0.elapsed() < Duration::from_secs(3), "port never reopened");
        std::thread::sleep(Duration::from_millis(20));
    }
    let _ = dev.refresh();
    assert_eq!(dev.write(b"DIST:0001.00M\r\n").written, 15);
    std::thread::sleep(Duration::from_millis(20));
    let n = port.read(&mut buf);
    assert_eq!(&buf[..n], b"DIST:0001.00M\r\n");
    drop(dev);
    let _ = std::fs::remove_dir_all(&dir);
}
