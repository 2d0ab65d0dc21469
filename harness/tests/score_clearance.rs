//! Clearance scoring: continuous check through thin obstacles, the FIG. 14
//! straight flight, exactness of the broad phase against brute force, CPA and tau.

use std::path::Path;

use crate::score_support::{obstacle, scene, straight};
use nalgebra::UnitQuaternion;
use parry3d::query::{ClosestPoints, closest_points};
use skybench::frames::{body_to_world, from_glam, pose_to_glam};
use skybench::scene::*;
use skybench::world::World;
use skybench_harness::score::{ContactSource, PoseSample, RunFacts, ScoreOptions, Scorer, Verdict};

#[test]
fn sweep_catches_a_fast_pass_through_a_1_cm_wall() {
    // Wall 1 cm thick, faces at x = 99.995 and 100.005; hull a 0.5 m ball.
    let wall = obstacle(
        "wall",
        ObstacleShape::Box {
            half_extents_m: Vec3::new(0.005, 20.0, 20.0),
        },
        Vec3::new(100.0, 0.0, -50.0),
    );
    let s = scene(vec![wall], 0.5);
    // 100 m/s, 20 ms ticks: x = 97, 99, 101, 103 — 1 m before the wall, then 1 m after.
    let samples = straight(Vec3::new(97.0, 0.0, -50.0), 0.0, 100.0, 20_000, 4);
    let run = Scorer::new(&s)
        .expect("scorer")
        .score(&samples, &RunFacts::default())
        .expect("score");
    for r in &run.ticks {
        let c = r.clearance_m.expect("clearance");
        assert!(c > 0.4, "tick {} shows contact: {c}", r.t_us);
    }
    let c = run
        .score
        .collision
        .clone()
        .expect("the sweep must report the pass through the wall");
    assert_eq!(c.source, ContactSource::Sweep);
    assert_eq!(c.obstacle, "wall");
    // Contact when the ball's front (x + 0.5) meets x = 99.995: 0.495 m into the 2 m tick.
    let expected = 0.020 + 0.495 / 100.0;
    assert!(
        (c.t_s - expected).abs() < 2e-5,
        "contact at {} s, expected {expected}",
        c.t_s
    );
    assert!(
        (c.vehicle_position[0] - 99.495).abs() < 2e-3,
        "{:?}",
        c.vehicle_position
    );
    let v = Verdict::judge(&run.score, &s.expect, s.duration_s);
    assert!(!v.passed);
    assert!(!v.criterion("no_collision").expect("criterion").passed);
}

#[test]
fn sweep_catches_a_12_mm_wire_between_ticks() {
    let wire = obstacle(
        "wire",
        ObstacleShape::Wire {
            from_m: Vec3::new(0.0, -30.0, 0.0),
            to_m: Vec3::new(0.0, 30.0, 0.0),
            diameter_m: 0.012,
        },
        Vec3::new(200.0, 0.0, -50.0),
    );
    let s = scene(vec![wire], 0.05);
    // 60 m/s, 10 ms ticks (0.6 m per tick): a 5 cm hull never straddles the wire at a tick.
    let samples = straight(Vec3::new(199.7, 0.0, -50.0), 0.0, 60.0, 10_000, 3);
    let run = Scorer::new(&s)
        .expect("scorer")
        .score(&samples, &RunFacts::default())
        .expect("score");
    assert!(
        run.ticks
            .iter()
            .all(|r| r.clearance_m.is_some_and(|c| c > 0.1))
    );
    let c = run.score.collision.expect("wire contact");
    // Front of the hull meets the wire's surface at x = 200 − 0.006 − 0.05.
    let expected = (200.0 - 0.006 - 0.05 - 199.7) / 60.0;
    assert!((c.t_s - expected).abs() < 5e-5, "{} vs {expected}", c.t_s);
    // The same flight 1 m to the side of the wire's end misses it.
    let beside = straight(Vec3::new(199.7, 31.0, -50.0), 0.0, 60.0, 10_000, 3);
    let run = Scorer::new(&s)
        .expect("scorer")
        .score(&beside, &RunFacts::default())
        .expect("score");
    assert!(run.score.collision.is_none());
}

#[test]
fn straight_into_the_fig14_tower_collides_at_the_right_time() {
    let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("../scenes/paper/fig14-short.toml");
    let s = skybench::scene::load_file(&path).expect("fig14 scene");
    let Hull::Sphere { radius_m: hull } = s.vehicle.hull else {
        panic!("default hull is a sphere")
    };
    let v = s.vehicle.airspeed_mps;
    // 200 Hz for 40 s along the scene's heading at airspeed (no wind in the scene).
    let samples = straight(s.vehicle.position, s.vehicle.heading_rad, v, 5_000, 8_001);
    let run = Scorer::new(&s)
        .expect("scorer")
        .score(&samples, &RunFacts::default())
        .expect("score");
    let c = run
        .score
        .collision
        .as_ref()
        .expect("collision with the tower");
    assert_eq!(c.obstacle, "tower-P");
    let expected = (550.0 - 130.0 - 5.0 - hull) / v;
    assert!(
        (c.t_s - expected).abs() < 1e-3,
        "contact at {} s, expected {expected}",
        c.t_s
    );
    let verdict = Verdict::judge(&run.score, &s.expect, s.duration_s);
    assert!(!verdict.passed);
    let failed: Vec<&str> = verdict.failed().map(|c| c.name.as_str()).collect();
    assert!(failed.contains(&"no_collision"), "{verdict}");
    assert!(failed.contains(&"min_safety_time"), "{verdict}");
    assert!(verdict.to_string().contains("tower-P"), "{verdict}");
    // Safety-zone time is clearance / ground speed at every tick.
    for r in run.ticks.iter().step_by(97) {
        let (c, t) = (r.clearance_m.expect("c"), r.safety_time_s.expect("t"));
        assert!((t - c / r.ground_speed_mps).abs() < 1e-12);
    }
    assert_eq!(
        run.score.min_clearance.as_ref().map(|m| m.clearance_m),
        Some(0.0)
    );
}

/// A varied scene: box, ball, vertical cylinder, wire, a mesh-free terrain and a mover.
fn mixed_scene() -> Scene {
    let mut obs = vec![
        obstacle(
            "box",
            ObstacleShape::Box {
                half_extents_m: Vec3::new(4.0, 6.0, 20.0),
            },
            Vec3::new(120.0, 14.0, -50.0),
        ),
        obstacle(
            "ball",
            ObstacleShape::Sphere { radius_m: 3.0 },
            Vec3::new(260.0, -9.0, -52.0),
        ),
        obstacle(
            "tower",
            ObstacleShape::Cylinder {
                radius_m: 2.0,
                half_height_m: 40.0,
            },
            Vec3::new(400.0, 11.0, -40.0),
        ),
        obstacle(
            "wire",
            ObstacleShape::Wire {
                from_m: Vec3::new(0.0, -40.0, 0.0),
                to_m: Vec3::new(0.0, 40.0, 0.0),
                diameter_m: 0.012,
            },
            Vec3::new(330.0, 0.0, -58.0),
        ),
    ];
    obs.push(Obstacle {
        name: "drone".into(),
        reflectivity: 0.4,
        shape: ObstacleShape::Sphere { radius_m: 1.5 },
        pose: Placement::at(Vec3::new(200.0, -60.0, -50.0)),
        motion: Some(Motion {
            waypoints: vec![
                Vec3::new(200.0, -60.0, -50.0),
                Vec3::new(200.0, 60.0, -47.0),
            ],
            speed_mps: 9.0,
            looping: true,
        }),
    });
    let mut s = scene(obs, 1.0);
    let (rows, cols) = (40, 20);
    s.terrain = Some(Terrain {
        name: "terrain".into(),
        reflectivity: 0.3,
        rows,
        cols,
        heights_m: (0..rows * cols)
            .map(|k| 20.0 + 8.0 * ((k / cols) as f64 * 0.4).sin() * ((k % cols) as f64 * 0.5).cos())
            .collect(),
        size_m: (600.0, 200.0),
        corner: Vec3::new(-50.0, -100.0, 0.0),
        file: None,
    });
    s.vehicle.hull = Hull::Box {
        half_extents_m: Vec3::new(0.6, 1.0, 0.2),
    };
    s
}

/// A weaving, climbing and descending flight at 200 Hz.
fn weaving(n: usize) -> Vec<PoseSample> {
    (0..n)
        .map(|k| {
            let t = k as f64 * 0.005;
            let y = 12.0 * (t * 0.7).sin();
            let z = -50.0 + 6.0 * (t * 0.3).sin();
            let heading = (12.0 * 0.7 * (t * 0.7).cos() / 15.0).atan();
            let q: UnitQuaternion<f64> = body_to_world(heading, 0.0, 0.3 * (t * 0.7).cos());
            PoseSample {
                t_us: k as u64 * 5_000,
                position: Vec3::new(15.0 * t, y, z),
                attitude: q,
                ground_velocity: Vec3::new(15.0, 8.4 * (t * 0.7).cos(), 1.8 * (t * 0.3).cos()),
            }
        })
        .collect()
}

#[test]
fn minimum_clearance_and_safety_time_equal_brute_force() {
    let s = mixed_scene();
    let samples = weaving(6_000); // 30 s, 450 m
    let run = Scorer::new(&s)
        .expect("scorer")
        .score(&samples, &RunFacts::default())
        .expect("score");

    // Brute force, independent of the scorer: every obstacle, every tick, movers placed by World::set_time.
    let mut world = World::build(&s).expect("world");
    let hull = parry3d::shape::Cuboid::new(parry3d::math::Vector::new(0.6, 1.0, 0.2));
    let mut best: Option<(f64, usize, usize)> = None;
    let mut best_t: Option<(f64, usize)> = None;
    let mut per_tick = Vec::new();
    for (k, p) in samples.iter().enumerate() {
        world.set_time(p.t_us as f64 * 1e-6);
        let veh = pose_to_glam(&p.position, &p.attitude);
        let mut tick_min = f64::INFINITY;
        for ob in world.obstacles() {
            let d = match closest_points(&veh, &hull, &ob.pose, ob.shape, f32::MAX)
                .expect("supported")
            {
                ClosestPoints::Intersecting => 0.0,
                ClosestPoints::WithinMargin(a, b) => (from_glam(b) - from_glam(a)).norm(),
                ClosestPoints::Disjoint => f64::INFINITY,
            };
            if best.is_none_or(|b| d < b.0) {
                best = Some((d, k, ob.index));
            }
            tick_min = tick_min.min(d);
        }
        let v = p.ground_velocity.norm();
        if best_t.is_none_or(|b| tick_min / v < b.0) {
            best_t = Some((tick_min / v, k));
        }
        per_tick.push(tick_min);
    }
    let (d, k, o) = best.expect("brute-force minimum");
    let m = run.score.min_clearance.as_ref().expect("minimum");
    assert_eq!(m.clearance_m, d, "min clearance");
    assert_eq!(m.t_us, samples[k].t_us);
    assert_eq!(m.obstacle_index, o);
    let (t, kt) = best_t.expect("brute-force safety time");
    let mt = run.score.min_safety_time.as_ref().expect("min safety time");
    assert_eq!(mt.safety_time_s, t);
    assert_eq!(mt.t_us, samples[kt].t_us);
    // Per tick: exact where flagged, a true lower bound elsewhere; exact within the near margin.
    let mut exact = 0;
    for (r, bf) in run.ticks.iter().zip(&per_tick) {
        let c = r.clearance_m.expect("clearance");
        if r.exact {
            exact += 1;
            assert_eq!(c, *bf, "tick {}", r.t_us);
        } else {
            assert!(
                c <= *bf && *bf >= 50.0,
                "tick {}: bound {c} vs exact {bf}",
                r.t_us
            );
        }
    }
    assert!(exact > 0);
    // The exhaustive reference agrees, and the broad phase saved queries.
    let full = Scorer::new(&s)
        .expect("scorer")
        .with_options(ScoreOptions {
            exhaustive: true,
            ..ScoreOptions::default()
        })
        .score(&samples, &RunFacts::default())
        .expect("score");
    assert_eq!(full.score.min_clearance, run.score.min_clearance);
    assert_eq!(full.score.min_safety_time, run.score.min_safety_time);
    assert_eq!(full.score.collision, run.score.collision);
    assert!(
        run.score.exact_queries < full.score.exact_queries,
        "{} vs {}",
        run.score.exact_queries,
        full.score.exact_queries
    );
    // With a small near margin the broad phase must still find the same minima.
    let lean = Scorer::new(&s)
        .expect("scorer")
        .with_options(ScoreOptions {
            exact_within_m: 0.0,
            ..ScoreOptions::default()
        })
        .score(&samples, &RunFacts::default())
        .expect("score");
    assert_eq!(lean.score.min_clearance, run.score.min_clearance);
    assert_eq!(lean.score.min_safety_time, run.score.min_safety_time);
    assert!(lean.score.exact_queries < run.score.exact_queries);
}

#[test]
fn cpa_and_tau_of_a_crossing_mover_match_hand_values() {
    // Vehicle north at 20 m/s from the origin (z −50); a 2 m ball 10 m lower crossing east at 10 m/s.
    let mover = Obstacle {
        name: "crosser".into(),
        reflectivity: 0.5,
        shape: ObstacleShape::Sphere { radius_m: 2.0 },
        pose: Placement::at(Vec3::new(100.0, -50.0, -40.0)),
        motion: Some(Motion {
            waypoints: vec![
                Vec3::new(100.0, -50.0, -40.0),
                Vec3::new(100.0, 500.0, -40.0),
            ],
            speed_mps: 10.0,
            looping: false,
        }),
    };
    let s = scene(vec![mover], 1.0);
    let samples = straight(Vec3::new(0.0, 0.0, -50.0), 0.0, 20.0, 5_000, 2_001); // 10 s
    let run = Scorer::new(&s)
        .expect("scorer")
        .score(&samples, &RunFacts::default())
        .expect("score");
    let m = run.score.movers.first().expect("mover score");
    // Relative position r(t) = (100 − 20t, −50 + 10t, 10): CPA at t = 2500/500 = 5 s,
    // centre distance 10 m, clearance 10 − 2 − 1 = 7 m.
    assert!((m.cpa_t_s - 5.0).abs() < 1e-9, "{}", m.cpa_t_s);
    assert!((m.cpa_m - 7.0).abs() < 1e-4, "{}", m.cpa_m);
    // Tau at t = 0: clearance √12600 − 3, range rate r̂·v_rel = −2500/√12600.
    let r0 = 12_600f64.sqrt();
    let tau0 = (r0 - 3.0) / (2500.0 / r0);
    let got = run.ticks[0].tau_s.expect("closing at t = 0");
    assert!((got - tau0).abs() < 1e-3, "tau(0) = {got}, hand {tau0}");
    // Minimum tau over the ticks, by the same formula.
    let (mut hand_min, mut hand_t) = (f64::INFINITY, 0.0);
    for p in &samples {
        let t = p.t_us as f64 * 1e-6;
        let r = Vec3::new(100.0 - 20.0 * t, -50.0 + 10.0 * t, 10.0);
        let rate = r.dot(&Vec3::new(-20.0, 10.0, 0.0)) / r.norm();
        if rate < 0.0 {
            let tau = (r.norm() - 3.0) / -rate;
            if tau < hand_min {
                (hand_min, hand_t) = (tau, t);
            }
        }
    }
    let min_tau = m.min_tau_s.expect("min tau");
    assert!((min_tau - hand_min).abs() < 1e-3, "{min_tau} vs {hand_min}");
    assert!((m.min_tau_t_s.expect("t") - hand_t).abs() < 0.02);
    // After CPA the mover recedes: no tau.
    assert!(run.ticks.last().expect("ticks").tau_s.is_none());
    assert!(run.score.collision.is_none());
}
