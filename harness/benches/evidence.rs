//! Evidence write throughput: a 10-minute run at 200 Hz (pose + clearance per tick).
//!
//! `cargo bench -p skybench-benches --bench evidence -- --warm-up-time 1 --measurement-time 3`

use std::hint::black_box;
use std::time::Duration;

use criterion::{Criterion, Throughput, criterion_group, criterion_main};
use serde::Serialize;
use skybench_harness::evidence::{EvidenceOptions, EvidenceWriter};

/// 10 minutes at 200 Hz.
const TICKS: u64 = 10 * 60 * 200;
/// Messages per tick: `/tf` + `/vehicle/pose` + `/score/clearance`.
const MESSAGES_PER_TICK: u64 = 3;

/// A clearance record of realistic size.
#[derive(Serialize)]
struct Clearance<'a> {
    min_m: f64,
    obstacle: &'a str,
    hull_point: [f64; 3],
}

fn write_run(sync: bool) -> u64 {
    let path = std::env::temp_dir().join(format!(
        "skybench-evidence-bench-{}.mcap",
        std::process::id()
    ));
    let opts = EvidenceOptions {
        sync_each_chunk: sync,
        ..Default::default()
    };
    let Ok(mut w) = EvidenceWriter::create_with_options(&path, opts) else {
        return 0;
    };
    for i in 0..TICKS {
        let t = i * 5_000;
        let s = i as f64 * 0.076;
        let (sin, cos) = (s * 0.01).sin_cos();
        let _ = w.vehicle_pose(
            t,
            [400.0 * cos, 400.0 * sin, -50.0],
            [0.0, 0.0, (s * 0.005).sin(), (s * 0.005).cos()],
        );
        let _ = w.clearance(
            t,
            &Clearance {
                min_m: 120.0 - s * 1e-3,
                obstacle: "hangar",
                hull_point: [s, 1.0, -50.0],
            },
        );
    }
    let bytes = w.finish().map(|s| s.bytes).unwrap_or(0);
    let _ = std::fs::remove_file(&path);
    bytes
}

fn bench(c: &mut Criterion) {
    let mut g = c.benchmark_group("evidence_10min_200Hz");
    g.sample_size(10);
    g.measurement_time(Duration::from_secs(10));
    g.throughput(Throughput::Elements(TICKS * MESSAGES_PER_TICK));
    g.bench_function("fsync_each_chunk", |b| {
        b.iter(|| black_box(write_run(true)))
    });
    g.bench_function("no_fsync", |b| b.iter(|| black_box(write_run(false))));
    g.finish();
    eprintln!("10-minute file size: {} bytes", write_run(false));
}

criterion_group!(benches, bench);
criterion_main!(benches);
