//! Criterion bench: the detector alone (`Beam::detect` and `Beam::echo_groups`) on
//! footprints cast beforehand over the 1,002,528-triangle terrain of `beam.rs`
//! (a vehicle circling 40–65 m up, beam 10° down, 37 sub-rays at ≈ 200–300 m:
//! 17 of the 20 footprints are 37 hits in one echo, 3 are refined edges of
//! 37–242 hits in two echoes, 53.5 hits on average). Target: well under 150 ns a
//! footprint, so that `Beam::fire` can reach 1 M shots/s with the cast. Before
//! criterion it prints thread CPU time per footprint, for all and for each kind
//! (use those for A/B on a shared machine). Run with
//! `cargo bench -p skybench-benches --bench detect -- --warm-up-time 1 --measurement-time 4`.

use std::hint::black_box;
use std::time::Duration;

use nix::time::{ClockId, clock_gettime};

use criterion::{Criterion, Throughput, criterion_group, criterion_main};
use skybench::beam::{Beam, Footprint};

#[path = "../tests/beam_support/mod.rs"]
mod beam_support;

use beam_support::bench_flight_poses as poses;

fn bench_detect(c: &mut Criterion) {
    let (sensor, world) = beam_support::bench_terrain();
    let beam = Beam::new(&sensor, 1).expect("beam");
    // A few footprints from along the whole flight: in `Beam::fire` the footprint
    // was just written, so it is in cache; thousands of them would measure memory.
    let footprints: Vec<Footprint> = poses(20_000)
        .iter()
        .step_by(1000)
        .map(|(p, q)| {
            let (o, d) = skybench::beam::beam_ray(p, q, beam.sensor());
            beam.footprint(&world, &o, &d)
        })
        .collect();
    let hits: usize = footprints.iter().map(|f| f.hits.len()).sum();
    let echoes: usize = footprints
        .iter()
        .map(|f| beam.echo_groups(&world, f).as_slice().len())
        .sum();
    eprintln!(
        "{} footprints, {:.1} hits and {:.2} echoes each",
        footprints.len(),
        hits as f64 / footprints.len() as f64,
        echoes as f64 / footprints.len() as f64
    );
    // Thread CPU time as well as criterion's wall time: on a shared, busy machine
    // the wall clock counts the other jobs' time slices too.
    let thread_cpu =
        || clock_gettime(ClockId::CLOCK_THREAD_CPUTIME_ID).map_or(Duration::ZERO, Duration::from);
    for pass in 0..3 {
        let n = 400_000;
        let t0 = thread_cpu();
        for k in 0..n {
            black_box(beam.detect(&world, &footprints[k % footprints.len()]));
        }
        let ns = (thread_cpu() - t0).as_nanos() as f64 / n as f64;
        eprintln!("pass {pass}: detect {ns:.0} ns of thread CPU time a footprint");
    }
    // The same split by kind: one-echo footprints (the common case, 37 hits) and
    // several-echo ones (mostly refined footprints, with several times the hits).
    for several in [false, true] {
        let set: Vec<&Footprint> = footprints
            .iter()
            .filter(|f| (beam.echo_groups(&world, f).as_slice().len() > 1) == several)
            .collect();
        if set.is_empty() {
            continue;
        }
        let hits = set.iter().map(|f| f.hits.len()).sum::<usize>() as f64 / set.len() as f64;
        let n = 200_000;
        let t0 = thread_cpu();
        for k in 0..n {
            black_box(beam.detect(&world, set[k % set.len()]));
        }
        let ns = (thread_cpu() - t0).as_nanos() as f64 / n as f64;
        let kind = if several {
            "several echoes"
        } else {
            "one echo"
        };
        eprintln!(
            "{kind}: {} footprints of {hits:.0} hits: detect {ns:.0} ns ({:.1} ns a hit)",
            set.len(),
            ns / hits
        );
    }
    let mut g = c.benchmark_group("detect");
    g.throughput(Throughput::Elements(1));
    let mut i = 0usize;
    g.bench_function("echo_groups", |b| {
        b.iter(|| {
            i = (i + 1) % footprints.len();
            black_box(beam.echo_groups(&world, &footprints[i]))
        })
    });
    let mut i = 0usize;
    g.bench_function("detect", |b| {
        b.iter(|| {
            i = (i + 1) % footprints.len();
            black_box(beam.detect(&world, &footprints[i]))
        })
    });
    g.finish();
}

criterion_group!(benches, bench_detect);
criterion_main!(benches);
