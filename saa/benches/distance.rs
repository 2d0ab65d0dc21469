//! Distance-transform benchmarks on 1024 × 1024 grids with 1–5 % random
//! obstacles (seeded): full transforms of every metric, and one incremental
//! Euclidean update against a full recompute of the same grid.
//!
//! Run: `cargo bench -p skybench-benches --bench distance -- --warm-up-time 1 --measurement-time 3`
//!
//! The `cpu_1024` group measures this thread's on-CPU time
//! (`CLOCK_THREAD_CPUTIME_ID`) instead of wall time: on a shared, busy
//! machine the wall clock also counts time other processes held the core,
//! while the targets ("≤ 10 ms on one core") are about our own work.

use std::hint::black_box;
use std::time::{Duration, Instant};

use criterion::measurement::{Measurement, ValueFormatter, WallTime};
use criterion::{Criterion, criterion_group, criterion_main};
use nix::time::{ClockId, clock_gettime};
use rand::{RngExt, SeedableRng};
use rand_chacha::ChaCha8Rng;
use skybench_saa::distance::{
    ChamferWeights, IncrementalChamfer, IncrementalEdt, Metric, chamfer_raw, distance_transform,
    euclidean_squared,
};

const N: usize = 1024;

fn grid(density: f64, seed: u64) -> Vec<bool> {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    (0..N * N).map(|_| rng.random_bool(density)).collect()
}

/// Random free cells of `occ` to add one at a time.
fn free_cells(occ: &[bool], count: usize, seed: u64) -> Vec<(usize, usize)> {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let mut out = Vec::with_capacity(count);
    while out.len() < count {
        let (r, c) = (rng.random_range(0..N), rng.random_range(0..N));
        if !occ[r * N + c] {
            out.push((r, c));
        }
    }
    out
}

fn full_transforms(c: &mut Criterion) {
    let mut g = c.benchmark_group("full_1024");
    for pct in [1u32, 5] {
        let occ = grid(pct as f64 / 100.0, 42 + pct as u64);
        g.bench_function(format!("euclidean_sq_{pct}pct"), |b| {
            b.iter(|| euclidean_squared(black_box(&occ), N, N))
        });
        g.bench_function(format!("euclidean_field_{pct}pct"), |b| {
            b.iter(|| distance_transform(black_box(&occ), N, N, Metric::Euclidean))
        });
    }
    let occ = grid(0.03, 45);
    g.bench_function("chessboard_3pct", |b| {
        b.iter(|| chamfer_raw(black_box(&occ), N, N, ChamferWeights::CHESSBOARD))
    });
    g.bench_function("cityblock_3pct", |b| {
        b.iter(|| chamfer_raw(black_box(&occ), N, N, ChamferWeights::CITY_BLOCK))
    });
    g.bench_function("chamfer34_3pct", |b| {
        b.iter(|| chamfer_raw(black_box(&occ), N, N, ChamferWeights::BORGEFORS_3_4))
    });
    g.finish();
}

/// Times `add` on a long stream of distinct new obstacles, restoring the base
/// state (untimed) every `RESET` additions so the density hardly drifts.
fn incremental(c: &mut Criterion) {
    const RESET: usize = 1000;
    let mut g = c.benchmark_group("incremental_1024");
    for pct in [1u32, 5] {
        let occ = grid(pct as f64 / 100.0, 42 + pct as u64);
        let cells = free_cells(&occ, 8 * RESET, 7);
        let base = IncrementalEdt::new(&occ, N, N).expect("edt");
        g.bench_function(format!("edt_add_one_{pct}pct"), |b| {
            b.iter_custom(|iters| {
                let mut state = base.clone();
                let mut total = Duration::ZERO;
                let mut done = 0u64;
                let mut next = 0usize;
                while done < iters {
                    state.clone_from(&base);
                    let block = (iters - done).min(RESET as u64) as usize;
                    let t = Instant::now();
                    for _ in 0..block {
                        let (r, col) = cells[next % cells.len()];
                        next += 1;
                        let _ = black_box(state.add_obstacle(r, col));
                    }
                    total += t.elapsed();
                    done += block as u64;
                }
                total
            })
        });
        // The same grid, recomputed in full, for the speed-up ratio.
        g.bench_function(format!("edt_full_recompute_{pct}pct"), |b| {
            b.iter(|| euclidean_squared(black_box(&occ), N, N))
        });
    }
    let occ = grid(0.03, 45);
    let cells = free_cells(&occ, 8 * RESET, 8);
    let base = IncrementalChamfer::new(&occ, N, N, ChamferWeights::BORGEFORS_3_4).expect("chamfer");
    g.bench_function("chamfer34_add_one_3pct", |b| {
        b.iter_custom(|iters| {
            let mut state = base.clone();
            let mut total = Duration::ZERO;
            let mut done = 0u64;
            let mut next = 0usize;
            while done < iters {
                state.clone_from(&base);
                let block = (iters - done).min(RESET as u64) as usize;
                let t = Instant::now();
                for _ in 0..block {
                    let (r, col) = cells[next % cells.len()];
                    next += 1;
                    let _ = black_box(state.add_obstacle(r, col));
                }
                total += t.elapsed();
                done += block as u64;
            }
            total
        })
    });
    g.finish();
}

/// On-CPU time of the calling thread, as a criterion measurement.
struct ThreadCpuTime {
    /// Only lends its duration formatter.
    wall: WallTime,
}

fn thread_cpu() -> Duration {
    // If the clock is unavailable every reading is 0 and the group reports 0.
    clock_gettime(ClockId::CLOCK_THREAD_CPUTIME_ID).map_or(Duration::ZERO, Duration::from)
}

impl Measurement for ThreadCpuTime {
    type Intermediate = Duration;
    type Value = Duration;

    fn start(&self) -> Duration {
        thread_cpu()
    }
    fn end(&self, start: Duration) -> Duration {
        thread_cpu().saturating_sub(start)
    }
    fn add(&self, a: &Duration, b: &Duration) -> Duration {
        *a + *b
    }
    fn zero(&self) -> Duration {
        Duration::ZERO
    }
    fn to_f64(&self, v: &Duration) -> f64 {
        v.as_nanos() as f64
    }
    fn formatter(&self) -> &dyn ValueFormatter {
        self.wall.formatter()
    }
}

/// Full exact EDT and one incremental update, in on-CPU time.
fn cpu_time(c: &mut Criterion<ThreadCpuTime>) {
    const RESET: usize = 1000;
    let mut g = c.benchmark_group("cpu_1024");
    for pct in [1u32, 5] {
        let occ = grid(pct as f64 / 100.0, 42 + pct as u64);
        g.bench_function(format!("euclidean_sq_{pct}pct"), |b| {
            b.iter(|| euclidean_squared(black_box(&occ), N, N))
        });
        let cells = free_cells(&occ, 8 * RESET, 7);
        let base = IncrementalEdt::new(&occ, N, N).expect("edt");
        g.bench_function(format!("edt_add_one_{pct}pct"), |b| {
            b.iter_custom(|iters| {
                let mut state = base.clone();
                let mut total = Duration::ZERO;
                let (mut done, mut next) = (0u64, 0usize);
                while done < iters {
                    state.clone_from(&base);
                    let block = (iters - done).min(RESET as u64) as usize;
                    let t = thread_cpu();
                    for _ in 0..block {
                        let (r, col) = cells[next % cells.len()];
                        next += 1;
                        let _ = black_box(state.add_obstacle(r, col));
                    }
                    total += thread_cpu().saturating_sub(t);
                    done += block as u64;
                }
                total
            })
        });
    }
    g.finish();
}

criterion_group!(benches, full_transforms, incremental);
criterion_group! {
    name = cpu;
    config = Criterion::default().with_measurement(ThreadCpuTime { wall: WallTime });
    targets = cpu_time
}
criterion_main!(benches, cpu);
