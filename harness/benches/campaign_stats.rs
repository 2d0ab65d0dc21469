//! Criterion bench: the statistics of a 10,000-run campaign over three parameters
//! (a 5-value sweep, a 6-bin random draw, a 3-way discrete choice), with the three
//! pairs crossed, and its `stats.json` / `stats.csv`.
//!
//! Run with
//! `cargo bench -p skybench-benches --bench campaign_stats -- --warm-up-time 1 --measurement-time 3`.

use std::collections::BTreeMap;
use std::hint::black_box;

use criterion::{Criterion, criterion_group, criterion_main};
use rand::{RngExt, SeedableRng};
use rand_chacha::ChaCha8Rng;
use skybench_harness::campaign::stats::{compute, stats_csv, stats_json};
use skybench_harness::campaign::{
    Binning, FailureCause, ParamAxis, ParamValue, RunRecord, RunStatus,
};

/// Runs in the campaign.
const RUNS: usize = 10_000;

fn axes() -> Vec<ParamAxis> {
    let num = ParamValue::Number;
    vec![
        ParamAxis {
            name: "distance".into(),
            unit: "m".into(),
            binning: Binning::Values {
                values: [50.0, 100.0, 150.0, 200.0, 250.0].map(num).to_vec(),
            },
        },
        ParamAxis {
            name: "bearing".into(),
            unit: "deg".into(),
            binning: Binning::Edges {
                edges: vec![-30.0, -20.0, -10.0, 0.0, 10.0, 20.0, 30.0],
            },
        },
        ParamAxis {
            name: "material".into(),
            unit: String::new(),
            binning: Binning::Values {
                values: ["wood", "steel", "glass"]
                    .map(|s| ParamValue::Text(s.into()))
                    .to_vec(),
            },
        },
    ]
}

fn runs() -> Vec<RunRecord> {
    let mut rng = ChaCha8Rng::seed_from_u64(16);
    (0..RUNS)
        .map(|index| {
            let mut params = BTreeMap::new();
            let d = [50.0, 100.0, 150.0, 200.0, 250.0][rng.random_range(0..5)];
            params.insert("distance".into(), ParamValue::Number(d));
            let b = rng.random_range(-30.0..=30.0);
            params.insert("bearing".into(), ParamValue::Number(b));
            let m = ["wood", "steel", "glass"][rng.random_range(0..3)];
            params.insert("material".into(), ParamValue::Text(m.into()));
            let (status, cause) = match rng.random_range(0..20) {
                0 => (RunStatus::Failed, Some(FailureCause::SensorLimited)),
                1 | 2 => (RunStatus::Failed, Some(FailureCause::FlightSoftware)),
                3 => (RunStatus::Error, None),
                _ => (RunStatus::Passed, None),
            };
            let flew = status != RunStatus::Error;
            RunRecord {
                index,
                name: format!("run-{index:05}"),
                params,
                scene_sha256: String::new(),
                status,
                cause,
                min_safety_time_s: (flew && rng.random_range(0..4) > 0)
                    .then(|| rng.random_range(0.0..8.0)),
                min_clearance_m: flew.then(|| rng.random_range(0.0..40.0)),
                min_clearance_obstacle: None,
                sim_time_s: Some(60.0),
                message: String::new(),
                evidence: None,
                evidence_sha256: None,
                top_view: None,
            }
        })
        .collect()
}

fn bench_campaign_stats(c: &mut Criterion) {
    let (axes, runs) = (axes(), runs());
    let stats = compute("bench", "", None, &axes, &[], &runs);
    let mut g = c.benchmark_group("campaign_stats");
    g.sample_size(20);
    g.bench_function("compute_10k_runs_3_params", |b| {
        b.iter(|| black_box(compute("bench", "", None, &axes, &[], black_box(&runs))))
    });
    g.bench_function("json_and_csv", |b| {
        b.iter(|| black_box((stats_json(&stats), stats_csv(&stats))))
    });
    g.finish();
}

criterion_group!(benches, bench_campaign_stats);
criterion_main!(benches);
