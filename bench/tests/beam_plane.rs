//! The plane shortcut: a footprint wholly inside one triangle is integrated on its
//! plane (f64) instead of detected from its sub-rays' f32 lanes. The cast that
//! finds it writes the same lanes when asked, and its echoes are the sampled
//! model's up to the lanes' f32 rounding, over terrain rough and flat, bright and
//! black, a mesh moved and tilted into place, near (inside the 1 m power floor),
//! far, head-on and grazing.

use crate::beam_support::*;
use nalgebra::UnitQuaternion;
use rand::{RngExt, SeedableRng};
use skybench::beam::{Beam, BeamParams, Detection, Echo, beam_ray};
use skybench::scene::*;
use skybench::world::World;
use skybench::world::query::{CastMethod, SubHits, cast_bundle, cast_bundle_or_plane};

/// A flat terrain of 10 m cells at height 0, corner at (0, 0), `n`×`n` samples.
fn flat_terrain(n: usize, reflectivity: f64) -> Terrain {
    let step = 10.0;
    let size = (n - 1) as f64 * step;
    Terrain {
        name: "flat".into(),
        reflectivity,
        rows: n,
        cols: n,
        heights_m: vec![0.0; n * n],
        size_m: (size, size),
        corner: Vec3::zeros(),
        file: None,
    }
}

fn terrain_world(terrain: Terrain) -> World {
    World::build_with_meshes(&scene(vec![], Some(terrain)), &|_| {
        Err("no meshes in this test".into())
    })
    .expect("terrain world")
}

/// A 300 m square plate of 10 × 10 m cells in its own x–y plane, centred on its origin:
/// the building face of these tests, moved and tilted into place as a scene would.
fn plate(_: &skybench::mesh::MeshSource) -> Result<skybench::world::MeshTriangles, String> {
    let n = 31u32;
    let vertices = (0..n * n)
        .map(|k| {
            [
                f64::from(k / n) * 10.0 - 150.0,
                f64::from(k % n) * 10.0 - 150.0,
                0.0,
            ]
        })
        .collect();
    let mut triangles = Vec::new();
    for r in 0..n - 1 {
        for c in 0..n - 1 {
            let k = r * n + c;
            triangles.push([k, k + n, k + 1]);
            triangles.push([k + 1, k + n, k + n + 1]);
        }
    }
    Ok(skybench::world::MeshTriangles {
        vertices,
        triangles,
    })
}

/// A world with the plate moved to (200, 200, −60) and turned 20° about x and 35°
/// about z: a mesh cast in its own frame.
fn moved_plate_world() -> World {
    let mut face = obstacle(
        "face",
        0.6,
        ObstacleShape::Mesh(skybench::mesh::MeshSource {
            path: "generated:plate".into(),
            scale: Vec3::repeat(1.0),
            z_up: false,
        }),
        Vec3::new(200.0, 200.0, -60.0),
    );
    face.pose.rotation =
        UnitQuaternion::from_euler_angles(20f64.to_radians(), 0.0, 35f64.to_radians());
    World::build_with_meshes(&scene(vec![face], None), &plate).expect("plate world")
}

/// A world of these tests, its side (m) and the lowest height flown over it.
struct Case {
    name: &'static str,
    world: World,
    side: f64,
    floor: f64,
}

/// The worlds of these tests: rough terrain (±11 m) at ρ 0.3 and 0 (black: its
/// echo is located by the plain mean), and flat terrain of 10 m cells at ρ 1.
fn cases() -> Vec<Case> {
    let mut black = noisy_terrain(161, 1.5, 5);
    black.reflectivity = 0.0;
    let rough = |name, terrain| Case {
        name,
        world: terrain_world(terrain),
        side: 240.0,
        floor: 12.0,
    };
    vec![
        rough("rough", noisy_terrain(161, 1.5, 5)),
        rough("black", black),
        Case {
            name: "flat",
            world: terrain_world(flat_terrain(41, 1.0)),
            side: 400.0,
            floor: 0.4,
        },
        // Shots from above the tilted plate (its highest edge is ≈ 111 m up).
        Case {
            name: "moved plate",
            world: moved_plate_world(),
            side: 400.0,
            floor: 130.0,
        },
    ]
}

/// `n` seeded beam shots over `case`: from `floor` to `floor` + 120 m up (mostly
/// low), looking 2°–89° down, any heading, from anywhere but the outer fifth.
fn shots(n: usize, case: &Case, seed: u64, sensor: &Sensor) -> Vec<(Vec3, Vec3)> {
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(seed);
    let side = case.side;
    (0..n)
        .map(|_| {
            let margin = 0.2 * side;
            let p = Vec3::new(
                rng.random_range(margin..side - margin),
                rng.random_range(margin..side - margin),
                -case.floor - 120.0 * rng.random::<f64>().powi(2),
            );
            let down = rng.random_range(2f64..89.0).to_radians();
            let heading = rng.random_range(0.0..std::f64::consts::TAU);
            let q = UnitQuaternion::from_euler_angles(0.0, -down, heading);
            beam_ray(&p, &q, sensor)
        })
        .collect()
}

#[test]
fn plane_hits_write_the_lanes_of_the_cast() {
    let sensor = rs400();
    let beam = Beam::new(&sensor, 1).unwrap();
    let max_toi = sensor.max_range_m as f32;
    let (mut planes, mut others) = (0, 0);
    for case in cases() {
        let (name, world) = (case.name, &case.world);
        for (k, (o, d)) in shots(1500, &case, 3, &sensor).iter().enumerate() {
            let bundle = beam.sub_rays(o, d);
            let mut cast = SubHits::default();
            cast_bundle(world, &bundle, max_toi, CastMethod::Candidates, &mut cast);
            let mut lanes = SubHits::default();
            match cast_bundle_or_plane(world, &bundle, max_toi, &mut lanes) {
                Some(hit) => {
                    planes += 1;
                    hit.write_hits(world, &bundle, max_toi, &mut lanes);
                    // Every sub-ray on the plane's obstacle, within its bounds.
                    for h in lanes.iter() {
                        let h = h.expect("a plane hit's sub-rays all hit");
                        assert_eq!(h.obstacle, hit.obstacle, "{name} shot {k}");
                        assert!(
                            (hit.near()..=hit.far()).contains(&h.toi),
                            "{name} shot {k}: {} outside {}..{}",
                            h.toi,
                            hit.near(),
                            hit.far()
                        );
                    }
                }
                None => others += 1,
            }
            let bits = |h: &SubHits| {
                let (t, c, o) = h.padded();
                (
                    t.iter().map(|x| x.to_bits()).collect::<Vec<_>>(),
                    c.iter().map(|x| x.to_bits()).collect::<Vec<_>>(),
                    o.to_vec(),
                )
            };
            assert_eq!(bits(&cast), bits(&lanes), "{name} shot {k}: lanes differ");
        }
    }
    eprintln!("{planes} plane hits, {others} other casts");
    // Both outcomes exercised, and the shortcut common (most shots on open terrain).
    assert!(planes > 1000 && others > 1000, "{planes} {others}");
}

/// The largest differences between the shortcut's echoes and the sampled ones.
#[derive(Debug, Default)]
struct Worst {
    range_m: f64,
    point_m: f64,
    spread_m: f64,
    power_rel: f64,
    p_detect: f64,
    coverage: f64,
}

fn compare(fast: &Echo, exact: &Echo, worst: &mut Worst, what: &str) {
    assert_eq!(fast.sub_rays, exact.sub_rays, "{what}");
    assert_eq!(fast.sub_ray_hits, exact.sub_ray_hits, "{what}");
    let (a, b) = (fast.groups.as_slice(), exact.groups.as_slice());
    assert_eq!(a.len(), b.len(), "{what}: echoes {a:?} vs {b:?}");
    for (g, h) in a.iter().zip(b) {
        assert_eq!(g.obstacle, h.obstacle, "{what}");
        let rel = |x: f64, y: f64| (x - y).abs() / x.abs().max(y.abs()).max(1e-300);
        worst.range_m = worst.range_m.max((g.range_m - h.range_m).abs());
        worst.point_m = worst.point_m.max((g.hit_point - h.hit_point).norm());
        worst.spread_m = worst.spread_m.max((g.spread_m - h.spread_m).abs());
        worst.power_rel = worst.power_rel.max(rel(g.return_power, h.return_power));
        worst.p_detect = worst.p_detect.max((g.p_detect - h.p_detect).abs());
        worst.coverage = worst.coverage.max((g.coverage - h.coverage).abs());
    }
    assert_eq!(
        fast.truth.as_ref().map(|t| (t.obstacle, t.detected)),
        exact.truth.as_ref().map(|t| (t.obstacle, t.detected)),
        "{what}"
    );
}

#[test]
fn plane_echoes_are_the_sampled_echoes() {
    let sensor = rs400();
    let max_toi = sensor.max_range_m as f32;
    for detection in [Detection::Probabilistic, Detection::Threshold] {
        let params = BeamParams {
            detection,
            ..BeamParams::default()
        };
        let fast = Beam::with_params(&sensor, params, 1).unwrap();
        let exact = Beam::with_params(
            &sensor,
            BeamParams {
                plane_shortcut: false,
                ..params
            },
            1,
        )
        .unwrap();
        let mut worst = Worst::default();
        let mut planes = 0;
        for case in cases() {
            let (name, world) = (case.name, &case.world);
            for (k, (o, d)) in shots(1500, &case, 4, &sensor).iter().enumerate() {
                let what = format!("{detection:?} {name} shot {k} from {o:?} along {d:?}");
                compare(
                    &fast.cast(world, o, d),
                    &exact.cast(world, o, d),
                    &mut worst,
                    &what,
                );
                let mut lanes = SubHits::default();
                planes += usize::from(
                    cast_bundle_or_plane(world, &fast.sub_rays(o, d), max_toi, &mut lanes)
                        .is_some(),
                );
            }
        }
        eprintln!("{detection:?}: {planes} plane shots, worst {worst:?}");
        assert!(planes > 1000, "{planes}");
        // The sampled lanes are f32 (parry's arithmetic on coordinates of hundreds
        // of metres; measured: 25 µm of range, 1e-6 of power at worst); the plane's
        // sums are f64. The bounds are 10–20 times what was measured.
        assert!(worst.range_m < 5e-4, "{worst:?}");
        assert!(worst.point_m < 1e-3, "{worst:?}");
        assert!(worst.spread_m < 2e-4, "{worst:?}");
        assert!(worst.power_rel < 2e-5, "{worst:?}");
        assert!(worst.p_detect < 5e-5, "{worst:?}");
        assert!(worst.coverage < 1e-12, "{worst:?}");
    }
}

/// What a user sees: the fired shots' reports, with and without the shortcut, over
/// the benches' flight on the 1M-triangle terrain, the same but for a rare
/// centimetre of rounding.
#[test]
fn fired_shots_report_the_same_ranges_with_the_shortcut() {
    let (sensor, world) = bench_terrain();
    let mut fast = Beam::new(&sensor, 9).unwrap();
    let mut exact = sampled_beam(&sensor, 9);
    let (mut same, mut shots) = (0, 0);
    for (p, q) in bench_flight_poses(20_000).iter().step_by(7) {
        let (a, b) = (fast.fire(&world, p, q), exact.fire(&world, p, q));
        shots += 1;
        match (a.reported_range_m, b.reported_range_m) {
            (Some(x), Some(y)) => {
                assert!((x - y).abs() <= 0.0101, "{p:?}: {x} vs {y}");
                same += usize::from(x == y);
            }
            (x, y) => {
                assert_eq!(x, y, "{p:?}: one shot detected, not the other");
                same += 1;
            }
        }
    }
    eprintln!("{same} of {shots} reports identical");
    assert!(same * 1000 >= shots * 998, "{same} of {shots}");
}
