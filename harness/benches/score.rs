//! Criterion bench: scoring a 10-minute run at 200 Hz (120,000 ticks) against a
//! 1,002,528-triangle terrain on one core.
//!
//! The flight circles the terrain's centre at 300 m radius, 15 m/s, 55 m above
//! the origin, 40–65 m above the ground (as the beam bench flies), with a
//! gentle climb-and-sink so the clearance varies. Run with
//! `cargo bench -p skybench-benches --bench score -- --warm-up-time 1 --measurement-time 3`.

use std::hint::black_box;
use std::path::PathBuf;
use std::time::Instant;

use criterion::{Criterion, criterion_group, criterion_main};
use skybench::frames::body_to_world;
use skybench::rs400::{Parity, Profile, SerialLine};
use skybench::scene::*;
use skybench_harness::score::{PoseSample, RunFacts, ScoreOptions, Scorer};

/// Samples per side: 2·708² = 1,002,528 triangles.
const SIDE: usize = 709;
/// Sample spacing, metres.
const STEP: f64 = 1.5;
/// 10 minutes at 200 Hz.
const TICKS: usize = 120_000;

/// Deterministic roughness in [0, 0.8) m from the grid indices (no random draws).
fn rough(r: usize, c: usize) -> f64 {
    let mut h = (r as u64).wrapping_mul(0x9E37_79B9_7F4A_7C15)
        ^ (c as u64).wrapping_mul(0xC2B2_AE3D_27D4_EB4F);
    h ^= h >> 29;
    h = h.wrapping_mul(0xBF58_476D_1CE4_E5B9);
    h ^= h >> 32;
    (h % 10_000) as f64 / 10_000.0 * 0.8
}

fn terrain() -> Terrain {
    let mut heights = Vec::with_capacity(SIDE * SIDE);
    for r in 0..SIDE {
        for c in 0..SIDE {
            let (x, y) = (r as f64 * STEP, c as f64 * STEP);
            heights.push(
                8.0 * (x / 90.0).sin() * (y / 70.0).cos()
                    + 3.0 * (x / 23.0 + y / 31.0).sin()
                    + rough(r, c),
            );
        }
    }
    let size = (SIDE - 1) as f64 * STEP;
    Terrain {
        name: "terrain".into(),
        reflectivity: 0.3,
        rows: SIDE,
        cols: SIDE,
        heights_m: heights,
        size_m: (size, size),
        corner: Vec3::zeros(),
        file: None,
    }
}

fn scene() -> Scene {
    Scene {
        name: "score-bench".into(),
        description: String::new(),
        seed: 1,
        origin: GeoOrigin {
            lat_rad: 0.9,
            lon_rad: 0.18,
            alt_m: 80.0,
        },
        duration_s: 600.0,
        vehicle: Vehicle {
            position: Vec3::new(0.0, 0.0, -55.0),
            heading_rad: 0.0,
            airspeed_mps: 15.0,
            airspeed_range_mps: (12.0, 20.0),
            max_turn_rate_rps: 18f64.to_radians(),
            climb_angle_limits_rad: (-0.2, 0.2),
            turn_lag_s: 0.0,
            hull: Hull::Sphere { radius_m: 1.0 },
        },
        sensor: Sensor {
            rate_hz: 10.0,
            mount_alpha_rad: 0.0,
            mount_beta_rad: 0.0,
            lever_arm_m: Vec3::zeros(),
            divergence_rad: 0.5e-3,
            aperture_m: 0.005,
            sub_rays: 37,
            accuracy_m: 1.0,
            max_range_m: 360.0,
            noise: RangeNoise::None,
            line: SerialLine {
                baud: 9600,
                data_bits: 8,
                parity: Parity::None,
                stop_bits: 1,
                profile: None,
            },
            protocol: Profile::builtin(),
        },
        obstacles: vec![],
        terrain: Some(terrain()),
        mission: Mission::default(),
        manoeuvre: None,
        wind: Wind::default(),
        expect: Expect::default(),
        faults: Default::default(),
        bench: Default::default(),
        base_dir: PathBuf::from("."),
        source_path: None,
    }
}

/// The circling flight, one sample per 5 ms.
fn flight() -> Vec<PoseSample> {
    let centre = 0.5 * (SIDE - 1) as f64 * STEP;
    let (radius, speed) = (300.0, 15.0);
    (0..TICKS)
        .map(|k| {
            let t = k as f64 * 0.005;
            let phi = speed / radius * t;
            let z = -55.0 + 5.0 * (t / 40.0).sin();
            let heading = phi + std::f64::consts::FRAC_PI_2;
            PoseSample {
                t_us: k as u64 * 5_000,
                position: Vec3::new(centre + radius * phi.cos(), centre + radius * phi.sin(), z),
                attitude: body_to_world(heading, 0.0, 0.05),
                ground_velocity: Vec3::new(
                    -speed * phi.sin(),
                    speed * phi.cos(),
                    0.125 * (t / 40.0).cos(),
                ),
            }
        })
        .collect()
}

fn bench_score(c: &mut Criterion) {
    let s = scene();
    let scorer = Scorer::new(&s).expect("terrain world");
    let samples = flight();
    let facts = RunFacts::default();
    for (label, opts) in [
        ("default (exact within 50 m)", ScoreOptions::default()),
        (
            "exact within 0 m",
            ScoreOptions {
                exact_within_m: 0.0,
                ..ScoreOptions::default()
            },
        ),
    ] {
        let sc = Scorer::new(&s).expect("world").with_options(opts);
        let t0 = Instant::now();
        let run = sc.score(&samples, &facts).expect("score");
        let m = run.score.min_clearance.as_ref().map(|m| m.clearance_m);
        eprintln!(
            "{label}: {:.3} s, {} exact queries, {} casts, min clearance {m:?}",
            t0.elapsed().as_secs_f64(),
            run.score.exact_queries,
            run.score.sweep_casts
        );
    }
    let mut g = c.benchmark_group("score");
    g.sample_size(10);
    g.bench_function("120k_ticks_1M_triangles", |b| {
        b.iter(|| black_box(scorer.score(&samples, &facts).expect("score")))
    });
    let lean = Scorer::new(&s).expect("world").with_options(ScoreOptions {
        exact_within_m: 0.0,
        ..ScoreOptions::default()
    });
    g.bench_function("120k_ticks_1M_triangles_minima_only", |b| {
        b.iter(|| black_box(lean.score(&samples, &facts).expect("score")))
    });
    g.finish();
}

criterion_group!(benches, bench_score);
criterion_main!(benches);
