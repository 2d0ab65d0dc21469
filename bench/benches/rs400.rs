//! RS400 benchmarks: a line-timing study (200 Hz over a real pty at 115200
//! baud: byte deviation from schedule p50/p99/max, effective baud, reader-side
//! frame intervals), then criterion timings of encoding and decoding.
//!
//! `cargo bench -p skybench-benches --bench rs400 -- --warm-up-time 1 --measurement-time 3`
//! (`RS400_TIMING_S` sets the timing study's length, default 3 s).

use std::hint::black_box;
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering};
use std::time::{Duration, Instant};

use criterion::Criterion;
use skybench::rs400::Transport;
use skybench::rs400::Unit;
use skybench::rs400::{Clock, MonotonicClock, Pacer, request_realtime_priority};
use skybench::rs400::{Codec, Decoder, Profile};

fn percentile(sorted: &[f64], p: f64) -> f64 {
    if sorted.is_empty() {
        return f64::NAN;
    }
    let i = ((sorted.len() as f64 * p).ceil() as usize)
        .saturating_sub(1)
        .min(sorted.len() - 1);
    sorted[i]
}

fn timing_study() {
    let secs: f64 = std::env::var("RS400_TIMING_S")
        .ok()
        .and_then(|s| s.parse().ok())
        .unwrap_or(3.0);
    let profile =
        Profile::from_toml_over_builtin("[serial]\nbaud = 115200\n", "bench").expect("profile");
    let line = profile.serial_line();
    let codec = Codec::new(&profile);
    let mut tx = Transport::pty(None).expect("pty");
    let mut rx = Transport::serial(tx.device_path(), &line).expect("open slave");
    while tx.refresh().is_none() {
        std::thread::sleep(Duration::from_millis(1));
    }
    let stop = Arc::new(AtomicBool::new(false));
    let stop_r = stop.clone();
    let clock = MonotonicClock::new();
    let reader = std::thread::spawn(move || {
        let mut dec = Decoder::new(&profile);
        let mut arrivals = Vec::new();
        let mut buf = [0u8; 256];
        while !stop_r.load(Ordering::SeqCst) {
            let n = rx.read(&mut buf);
            let t = clock.now();
            for _ in dec.feed(&buf[..n]) {
                arrivals.push(t);
            }
            if n == 0 {
                std::thread::yield_now();
            }
        }
        (arrivals, dec.garbage_bytes())
    });
    let rt = request_realtime_priority();
    let rate = 200.0;
    let frames = (secs * rate) as u64;
    let mut pacer = Pacer::new(&line, true);
    pacer.record_deviations(true);
    let t0 = clock.now() + Duration::from_millis(20);
    let mut dropped = 0usize;
    for k in 0..frames {
        let due = t0 + Duration::from_secs_f64(k as f64 / rate);
        clock.sleep_until(due);
        let frame = codec.encode_measurement(Some(1.0 + k as f64 * 0.01), Unit::Metres);
        pacer.send(&clock, due, &frame, |c| dropped += tx.write(c).dropped);
    }
    std::thread::sleep(Duration::from_millis(50));
    stop.store(true, Ordering::SeqCst);
    let (arrivals, garbage) = reader.join().expect("reader");
    let mut dev: Vec<f64> = pacer
        .deviations_ns()
        .iter()
        .map(|&d| f64::from(d) / 1e3)
        .collect();
    dev.sort_by(f64::total_cmp);
    let mut iv: Vec<f64> = arrivals
        .windows(2)
        .map(|w| (w[1] - w[0]).as_secs_f64() * 1e3)
        .collect();
    iv.sort_by(f64::total_cmp);
    let baud = pacer.stats().effective_baud().unwrap_or(f64::NAN);
    println!(
        "rs400 line timing: {frames} frames at {rate} Hz, 115200 baud 8N1 over a pty ({secs} s, SCHED_FIFO granted: {rt})"
    );
    println!(
        "  byte deviation from schedule: p50 {:.1} µs, p99 {:.1} µs, max {:.1} µs (target p99 ≤ 1000 µs)",
        percentile(&dev, 0.5),
        percentile(&dev, 0.99),
        dev.last().copied().unwrap_or(f64::NAN)
    );
    println!(
        "  effective baud {baud:.0} ({:+.3} % of 115200; target within 1 %)",
        (baud / 115200.0 - 1.0) * 100.0
    );
    println!(
        "  reader: {} frames, garbage {garbage} B, dropped {dropped} B; interval p50 {:.3} ms, p99 {:.3} ms, max {:.3} ms",
        arrivals.len(),
        percentile(&iv, 0.5),
        percentile(&iv, 0.99),
        iv.last().copied().unwrap_or(f64::NAN)
    );
}

fn criterion_benches(c: &mut Criterion) {
    let profile = Profile::builtin();
    let codec = Codec::new(&profile);
    c.bench_function("rs400 encode_measurement", |b| {
        let mut x = 0.0f64;
        b.iter(|| {
            x = (x + 1.37) % 400.0;
            black_box(codec.encode_measurement(Some(black_box(x)), Unit::Metres))
        })
    });
    let stream: Vec<u8> = (0..1000)
        .flat_map(|k| codec.encode_measurement(Some(f64::from(k) * 0.37), Unit::Metres))
        .collect();
    c.bench_function("rs400 decode 1000 frames", |b| {
        b.iter(|| {
            let mut d = Decoder::new(&profile);
            black_box(d.feed(black_box(&stream)).len())
        })
    });
}

fn main() {
    let t = Instant::now();
    timing_study();
    println!("  (study took {:.1} s)", t.elapsed().as_secs_f64());
    let mut c = Criterion::default().configure_from_args();
    criterion_benches(&mut c);
    c.final_summary();
}
