//! The RS400 beam model: footprint, range statistics, maximum range, wires, edges, seeds.

use crate::beam_support::*;
use skybench::beam::{Beam, BeamParams, Detection, footprint_diameter_m};
use skybench::scene::*;
use skybench::world::World;

fn world_of(obstacles: Vec<Obstacle>) -> World {
    World::build_with_meshes(&scene(obstacles, None), &|_| {
        Err("no meshes in this test".into())
    })
    .expect("world builds")
}

/// A beam without pointing jitter, for deterministic geometry checks.
fn steady(sensor: &Sensor) -> Beam {
    Beam::with_params(
        sensor,
        BeamParams {
            pointing_jitter_rad: 0.0,
            ..BeamParams::default()
        },
        5,
    )
    .unwrap()
}

/// A steady beam on the old deterministic step (for tests of the grouping itself).
fn stepwise(sensor: &Sensor) -> Beam {
    Beam::with_params(
        sensor,
        BeamParams {
            pointing_jitter_rad: 0.0,
            detection: Detection::Threshold,
            ..BeamParams::default()
        },
        5,
    )
    .unwrap()
}

/// The default beam without false alarms (they would be the only randomness of a miss).
fn quiet(sensor: &Sensor, seed: u64) -> Beam {
    Beam::with_params(
        sensor,
        BeamParams {
            false_alarm_rate: 0.0,
            ..BeamParams::default()
        },
        seed,
    )
    .unwrap()
}

#[test]
fn footprint_is_5_cm_at_100_m_and_18_cm_at_360_m() {
    let s = rs400();
    let d100 = footprint_diameter_m(&s, 100.0);
    let d360 = footprint_diameter_m(&s, 360.0);
    assert!((d100 - 0.05).abs() < 1e-3, "d(100 m) = {d100}");
    assert!((d360 - 0.18).abs() < 1e-3, "d(360 m) = {d360}");
    assert!((footprint_diameter_m(&s, 0.0) - s.aperture_m).abs() < 1e-12);
    // The sub-rays really span that footprint: all inside it, the outer ring near its edge.
    let beam = steady(&s);
    let origin = Vec3::new(0.0, 0.0, -50.0);
    let bundle = beam.sub_rays(&origin, &Vec3::x());
    let (rays, central): (Vec<_>, _) = (bundle.rays().collect(), bundle.central);
    for r in [100.0f32, 360.0] {
        let c = central.point_at(r);
        let spread = rays
            .iter()
            .map(|ray| {
                // Where the sub-ray crosses the plane x = r (perpendicular to the axis).
                let t = (c.x - ray.origin.x) / ray.dir.x;
                (ray.point_at(t) - c).length() as f64
            })
            .fold(0.0, f64::max);
        let half = footprint_diameter_m(&s, r as f64) / 2.0;
        assert!(
            spread <= half * 1.001 && spread >= 0.8 * half,
            "spread {spread} vs radius {half} at {r} m"
        );
    }
    let sum: f64 = beam.layout().iter().map(|l| l.weight).sum();
    assert!((sum - 1.0).abs() < 1e-12 && beam.layout().len() == 37);
}

#[test]
fn reported_range_is_unbiased_within_accuracy() {
    for noise in [RangeNoise::Gaussian { sigma_m: 0.3 }, RangeNoise::Uniform] {
        let mut s = rs400();
        s.noise = noise;
        let world = world_of(vec![wall("wall", 0.5, Vec3::new(100.5, 0.0, -50.0))]);
        let mut beam = Beam::new(&s, 11).unwrap();
        let n = 4000;
        let mut sum = 0.0;
        let mut sum_sq = 0.0;
        for _ in 0..n {
            let shot = beam.fire(&world, &Vec3::new(0.0, 0.0, -50.0), &north());
            let r = shot
                .reported_range_m
                .expect("a 0.5 wall at 100 m is always detected");
            let err = r - 100.0;
            assert!(err.abs() <= 1.0 + 0.005, "error {err} beyond ±1 m");
            assert_eq!((r * 100.0).round() / 100.0, r, "two decimals");
            sum += err;
            sum_sq += err * err;
        }
        let mean = sum / n as f64;
        let sd = (sum_sq / n as f64 - mean * mean).sqrt();
        assert!(mean.abs() < 0.05, "{noise:?}: bias {mean}");
        assert!(sd > 0.2 && sd < 0.7, "{noise:?}: spread {sd}");
    }
}

#[test]
fn nothing_is_reported_beyond_max_range() {
    let s = rs400();
    let origin = Vec3::new(0.0, 0.0, -50.0);
    let far = world_of(vec![wall("far", 0.9, Vec3::new(365.5, 0.0, -50.0))]);
    let near = world_of(vec![wall("near", 0.9, Vec3::new(350.5, 0.0, -50.0))]);
    let mut beam = quiet(&s, 3);
    let mut seen = 0;
    for _ in 0..200 {
        let shot = beam.fire(&far, &origin, &north());
        assert_eq!(shot.reported_range_m, None);
        assert!(shot.truth.is_none(), "the cast stops at 360 m");
        let shot = beam.fire(&near, &origin, &north());
        if let Some(r) = shot.reported_range_m {
            assert!((r - 350.0).abs() <= 1.0 && r <= 360.0);
            seen += 1;
        }
    }
    // P_d = 0.9 at 360 m, so ≈ 0.95 at 350 m (a probability now, not a certainty).
    assert!(
        (180..=200).contains(&seen),
        "bright wall at 350 m: {seen}/200"
    );
    // A darker target reaches less far: ρ = 0.3 → 360·√(0.3/0.9) ≈ 207.8 m at P_d 0.9.
    assert!((beam.max_range_for(0.3) - 207.846).abs() < 0.01);
    // Without a draw, `cast` reports the echo when P_d ≥ ½: ρ 0.3 reaches P_d ½ at ≈ 233 m.
    for (x, seen) in [(200.0, true), (250.0, false)] {
        let w = world_of(vec![wall("grey", 0.3, Vec3::new(x + 0.5, 0.0, -50.0))]);
        let truth = steady(&s)
            .cast(&w, &origin, &Vec3::x())
            .truth
            .expect("the beam touched the wall");
        assert_eq!(truth.detected, seen, "grey wall at {x} m: {truth:?}");
        assert_eq!(&*truth.obstacle_name, "grey");
        assert!((truth.range_m - x).abs() < 0.01 && (truth.coverage - 1.0).abs() < 1e-9);
    }
}

/// Detection probability of a 12 mm wire crossing the beam at `range`, beam aimed at its axis.
fn wire_probability(range: f64, shots: usize) -> f64 {
    let s = rs400();
    let world = world_of(vec![crossing_wire(0.012, range)]);
    let mut beam = quiet(&s, 99);
    let seen = (0..shots)
        .filter(|_| {
            beam.fire(&world, &Vec3::new(0.0, 0.0, -50.0), &north())
                .reported_range_m
                .is_some()
        })
        .count();
    seen as f64 / shots as f64
}

#[test]
fn thin_wire_is_seen_often_near_and_rarely_far() {
    let ranges: Vec<f64> = (1..=10).map(|k| 30.0 * k as f64).collect();
    let p: Vec<f64> = ranges.iter().map(|&r| wire_probability(r, 400)).collect();
    eprintln!(
        "wire detection: {:?}",
        ranges.iter().zip(&p).collect::<Vec<_>>()
    );
    assert!(p[0] >= 0.95, "30 m: {}", p[0]);
    assert!(p[9] <= 0.1, "300 m: {}", p[9]);
    for w in p.windows(2) {
        assert!(w[1] <= w[0] + 1e-9, "not monotone: {p:?}");
    }
    // Somewhere in between it is genuinely uncertain (the point of the model).
    assert!(p.iter().any(|&x| x > 0.1 && x < 0.9), "{p:?}");
}

#[test]
fn beam_on_an_edge_sees_half_and_the_first_strong_echo_wins() {
    let s = rs400();
    let beam = steady(&s);
    let origin = Vec3::new(0.0, 0.0, -50.0);
    let bright = world_of(vec![
        edge_box(0.9, 150.0),
        wall("behind", 0.9, Vec3::new(170.5, 0.0, -50.0)),
    ]);
    let e = beam.cast(&bright, &origin, &Vec3::x());
    let t = e.truth.expect("edge seen");
    assert!(t.detected && &*t.obstacle_name == "edge", "{t:?}");
    assert!((t.coverage - 0.5).abs() < 0.12, "coverage {}", t.coverage);
    assert!(
        (t.range_m - 150.0).abs() < 0.01,
        "range of the covered part: {}",
        t.range_m
    );
    // Half coverage halves the power: P_d 0.9 out to ≈ 360·√0.5 ≈ 255 m, P_d ½ at
    // ≈ 286 m (`cast` reports P_d ≥ ½ as detected): seen at 230 m, not at 300 m.
    let solo = |x: f64| {
        beam.cast(&world_of(vec![edge_box(0.9, x)]), &origin, &Vec3::x())
            .truth
            .expect("touched")
    };
    assert!(solo(230.0).detected && !solo(300.0).detected);
    // A dark edge is below threshold; the bright wall behind (its other half) is reported.
    let dark = world_of(vec![
        edge_box(0.1, 150.0),
        wall("behind", 0.9, Vec3::new(170.5, 0.0, -50.0)),
    ]);
    let t = beam
        .cast(&dark, &origin, &Vec3::x())
        .truth
        .expect("wall seen");
    assert!(
        t.detected && &*t.obstacle_name == "behind" && (t.range_m - 170.0).abs() < 0.01,
        "{t:?}"
    );
    assert!((t.coverage - 0.5).abs() < 0.12);
}

#[test]
fn same_seed_same_shots_other_seed_other_noise() {
    let s = rs400();
    let world = world_of(vec![wall("wall", 0.5, Vec3::new(80.5, 0.0, -50.0))]);
    let run = |seed| {
        let mut b = Beam::new(&s, seed).unwrap();
        (0..200)
            .map(|_| b.fire(&world, &Vec3::new(0.0, 0.0, -50.0), &north()))
            .collect::<Vec<_>>()
    };
    let a = run(1);
    assert_eq!(a, run(1));
    let b = run(2);
    assert_ne!(
        a.iter().map(|s| s.reported_range_m).collect::<Vec<_>>(),
        b.iter().map(|s| s.reported_range_m).collect::<Vec<_>>()
    );
}

#[test]
fn moving_obstacle_is_found_where_it_is_at_time_t() {
    let mut drone = obstacle(
        "drone",
        0.8,
        ObstacleShape::Sphere { radius_m: 2.0 },
        Vec3::zeros(),
    );
    drone.motion = Some(Motion {
        waypoints: vec![
            Vec3::new(100.0, -40.0, -50.0),
            Vec3::new(100.0, 40.0, -50.0),
        ],
        speed_mps: 10.0,
        looping: false,
    });
    let mut world = world_of(vec![drone]);
    let beam = steady(&rs400());
    let origin = Vec3::new(0.0, 0.0, -50.0);
    assert!(
        beam.cast(&world, &origin, &Vec3::x()).truth.is_none(),
        "at t = 0 it is 40 m east"
    );
    world.set_time(4.0);
    let t = beam
        .cast(&world, &origin, &Vec3::x())
        .truth
        .expect("at t = 4 s it crosses the beam");
    assert!(t.detected && (t.range_m - 98.0).abs() < 0.01, "{t:?}");
    world.set_time(100.0);
    assert!(
        beam.cast(&world, &origin, &Vec3::x()).truth.is_none(),
        "stopped at the last waypoint"
    );
    world.set_time(4.0);
    assert!(
        beam.cast(&world, &origin, &Vec3::x()).truth.is_some(),
        "a pure function of t"
    );
}

/// Echo grouping without a sort gives what grouping the range-sorted hits gives:
/// the same echo (nearest first, first detected wins), its range and its obstacle.
/// On `Detection::Threshold`: the grouping is shared by both detectors, and the
/// step's power-weighted range is what a sorted reference can recompute exactly.
#[test]
fn echoes_group_like_sorted_ranges() {
    use rand::{RngExt, SeedableRng};
    use skybench::beam::SubHit;
    let world = world_of(vec![
        wall("bright", 0.9, Vec3::new(100.0, 0.0, -50.0)),
        wall("dark", 0.05, Vec3::new(200.0, 0.0, -50.0)),
    ]);
    let beam = stepwise(&rs400());
    let n = beam.layout().len();
    let bundle = beam.sub_rays(&Vec3::new(0.0, 0.0, -50.0), &Vec3::x());
    let rays: Vec<_> = bundle.rays().collect();
    let gate = beam.params().range_gate_m;
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(3);
    let (mut multi_echo, mut second_wins) = (0, 0);
    for case in 0..3000 {
        // A few clusters of ranges, some closer together than the gate, some dark.
        let clusters: Vec<(f64, usize)> = (0..rng.random_range(1..4))
            .map(|_| (rng.random_range(20.0..400.0), rng.random_range(0..2)))
            .collect();
        let hits: Vec<Option<SubHit>> = (0..n)
            .map(|_| {
                let &(r, obstacle) = clusters.get(rng.random_range(0..clusters.len()))?;
                (rng.random_range(0.0..1.0) < 0.8).then(|| SubHit {
                    obstacle,
                    toi: (r + rng.random_range(-1.0..1.0)) as f32,
                    cos_incidence: rng.random_range(0.0..1.0),
                })
            })
            .collect();
        // Reference: sort by (range, sub-ray), cut where a range leaves the gate of the group's first.
        let mut sorted: Vec<(usize, f64)> = hits
            .iter()
            .enumerate()
            .filter_map(|(k, h)| Some((k, h.as_ref()?.toi as f64)))
            .collect();
        sorted.sort_by(|a, b| a.1.total_cmp(&b.1).then(a.0.cmp(&b.0)));
        let mut groups: Vec<Vec<usize>> = Vec::new();
        let mut r0 = f64::NEG_INFINITY;
        for &(k, r) in &sorted {
            match groups.last_mut() {
                Some(g) if r - r0 <= gate => g.push(k),
                _ => {
                    r0 = r;
                    groups.push(vec![k]);
                }
            }
        }
        let echo = beam.detect(&world, &beam.footprint_of(&rays, &hits));
        assert_eq!(echo.sub_ray_hits, sorted.len(), "case {case}");
        let Some(truth) = echo.truth else {
            assert!(
                groups.is_empty(),
                "case {case}: no echo from {} groups",
                groups.len()
            );
            continue;
        };
        // The reference echo: the first group over the threshold, else the nearest.
        let rho = [0.9, 0.05];
        let power_of = |k: usize| {
            let h = hits[k].expect("grouped hits exist");
            let r = (h.toi as f64).max(1.0);
            beam.layout()[k].weight * rho[h.obstacle] * h.cos_incidence as f64 / (r * r)
        };
        let threshold = beam.params().ref_reflectivity / (360.0 * 360.0);
        let power: Vec<f64> = groups
            .iter()
            .map(|g| g.iter().map(|&k| power_of(k)).sum())
            .collect();
        let expected = power.iter().position(|&p| p / threshold >= 1.0);
        let index = expected.unwrap_or(0);
        let g = &groups[index];
        let range: f64 = g
            .iter()
            .map(|&k| power_of(k) / power[index] * hits[k].unwrap().toi as f64)
            .sum();
        assert_eq!(truth.detected, expected.is_some(), "case {case}");
        assert!(
            (truth.range_m - range).abs() < 1e-9 * range,
            "case {case}: range {} vs {range}",
            truth.range_m
        );
        assert!((truth.return_power - power[index] / threshold).abs() < 1e-9 * truth.return_power);
        if groups.len() > 1 {
            multi_echo += 1;
        }
        if index > 0 {
            second_wins += 1;
        }
    }
    // The cases exercise several echoes and a weak first echo passed over.
    assert!(
        multi_echo > 500 && second_wins > 20,
        "{multi_echo} multi, {second_wins} later wins"
    );
}
