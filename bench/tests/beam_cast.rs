//! The candidate cast gives exactly what casting every sub-ray alone with parry gives.

use crate::beam_support::*;
use parry3d::query::RayCast;
use rand::{RngExt, SeedableRng};
use skybench::beam::{Beam, BeamParams, CastMethod};
use skybench::mesh::MeshSource;
use skybench::scene::*;
use skybench::world::query::{Bundle, SubHit, cast_sub_rays};
use skybench::world::{MeshTriangles, World};

/// A lat-long sphere of radius 6 m as a triangle mesh (stands in for a loaded building mesh).
fn sphere_mesh(_: &MeshSource) -> Result<MeshTriangles, String> {
    let (nu, nv) = (24usize, 12usize);
    let mut vertices = Vec::new();
    for i in 0..=nv {
        let th = std::f64::consts::PI * i as f64 / nv as f64;
        for j in 0..nu {
            let ph = std::f64::consts::TAU * j as f64 / nu as f64;
            vertices.push([
                6.0 * th.sin() * ph.cos(),
                6.0 * th.sin() * ph.sin(),
                6.0 * th.cos(),
            ]);
        }
    }
    let id = |i: usize, j: usize| (i * nu + j % nu) as u32;
    let mut triangles = Vec::new();
    for i in 0..nv {
        for j in 0..nu {
            triangles.push([id(i, j), id(i + 1, j), id(i, j + 1)]);
            triangles.push([id(i + 1, j), id(i + 1, j + 1), id(i, j + 1)]);
        }
    }
    Ok(MeshTriangles {
        vertices,
        triangles,
    })
}

fn test_world() -> World {
    let mut mover = obstacle(
        "drone",
        0.4,
        ObstacleShape::Sphere { radius_m: 1.5 },
        Vec3::zeros(),
    );
    mover.motion = Some(Motion {
        waypoints: vec![
            Vec3::new(120.0, 100.0, -30.0),
            Vec3::new(120.0, 160.0, -30.0),
        ],
        speed_mps: 5.0,
        looping: true,
    });
    let obstacles = vec![
        obstacle(
            "box",
            0.6,
            ObstacleShape::Box {
                half_extents_m: Vec3::new(5.0, 8.0, 15.0),
            },
            Vec3::new(150.0, 60.0, -15.0),
        ),
        obstacle(
            "ball",
            0.5,
            ObstacleShape::Sphere { radius_m: 4.0 },
            Vec3::new(90.0, 140.0, -25.0),
        ),
        obstacle(
            "mast",
            0.3,
            ObstacleShape::Cylinder {
                radius_m: 0.4,
                half_height_m: 20.0,
            },
            Vec3::new(60.0, 60.0, -20.0),
        ),
        obstacle(
            "pill",
            0.7,
            ObstacleShape::Capsule {
                radius_m: 1.0,
                half_height_m: 5.0,
            },
            Vec3::new(180.0, 180.0, -20.0),
        ),
        obstacle(
            "wire",
            0.5,
            ObstacleShape::Wire {
                from_m: Vec3::new(0.0, -80.0, 0.0),
                to_m: Vec3::new(0.0, 80.0, 0.0),
                diameter_m: 0.012,
            },
            Vec3::new(100.0, 100.0, -35.0),
        ),
        obstacle(
            "dome",
            0.8,
            ObstacleShape::Mesh(MeshSource {
                path: "generated:sphere".into(),
                scale: Vec3::repeat(1.0),
                z_up: false,
            }),
            Vec3::new(60.0, 170.0, -10.0),
        ),
        mover,
    ];
    let s = scene(obstacles, Some(noisy_terrain(121, 2.0, 7)));
    let mut w = World::build_with_meshes(&s, &sphere_mesh).expect("world builds");
    w.set_time(3.3);
    w
}

/// Casts `bundle` both ways, into `fast` (candidates) and `slow` (every sub-ray
/// through rapier), and asserts shot `shot`'s sub-rays agree: the same hit or miss,
/// obstacle and time bit for bit, |cos i| within 2e-3 (the normal is computed
/// differently: from the triangle once, or by parry per ray).
fn cast_both_ways(
    world: &World,
    bundle: &Bundle,
    fast: &mut Vec<Option<SubHit>>,
    slow: &mut Vec<Option<SubHit>>,
    shot: usize,
) {
    cast_sub_rays(world, bundle, 360.0, CastMethod::Candidates, fast);
    cast_sub_rays(world, bundle, 360.0, CastMethod::PerSubRay, slow);
    assert_eq!(fast.len(), slow.len());
    for (k, (f, s)) in fast.iter().zip(slow.iter()).enumerate() {
        match (f, s) {
            (Some(f), Some(s)) => {
                assert_eq!(
                    f.obstacle, s.obstacle,
                    "shot {shot} sub-ray {k}: {f:?} vs {s:?}"
                );
                assert_eq!(
                    f.toi.to_bits(),
                    s.toi.to_bits(),
                    "shot {shot} sub-ray {k}: {f:?} vs {s:?}"
                );
                assert!(
                    (f.cos_incidence - s.cos_incidence).abs() < 2e-3,
                    "shot {shot} sub-ray {k}: {f:?} vs {s:?}"
                );
            }
            (None, None) => {}
            _ => panic!("shot {shot} sub-ray {k}: candidates {f:?}, per sub-ray {s:?}"),
        }
    }
}

#[test]
fn candidates_equal_per_sub_ray_casts() {
    let world = test_world();
    let sensor = rs400();
    let beam = Beam::with_params(
        &sensor,
        BeamParams {
            method: CastMethod::Candidates,
            ..BeamParams::default()
        },
        1,
    )
    .unwrap();
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(42);
    // Aim points: anywhere over the terrain, on the wire, and on the box's edges.
    let mut fast = Vec::new();
    let mut slow = Vec::new();
    let (mut hits, mut misses, mut wire_hits, mut mixed) = (0, 0, 0, 0);
    for i in 0..3000 {
        let origin = Vec3::new(
            rng.random_range(-50.0..250.0),
            rng.random_range(-50.0..250.0),
            rng.random_range(-80.0..-20.0),
        );
        let target = match i % 4 {
            0 => Vec3::new(
                rng.random_range(0.0..240.0),
                rng.random_range(0.0..240.0),
                rng.random_range(-40.0..0.0),
            ),
            1 => Vec3::new(
                100.0 + rng.random_range(-0.02..0.02),
                rng.random_range(30.0..170.0),
                -35.0 + rng.random_range(-0.03..0.03),
            ),
            2 => Vec3::new(
                145.0,
                52.0 + rng.random_range(-0.05..0.05),
                rng.random_range(-29.0..-1.0),
            ),
            _ => {
                origin
                    + Vec3::new(
                        rng.random_range(-1.0..1.0),
                        rng.random_range(-1.0..1.0),
                        rng.random_range(-1.0..0.3),
                    )
            }
        };
        let dir = (target - origin).normalize();
        let bundle = beam.sub_rays(&origin, &dir);
        cast_both_ways(&world, &bundle, &mut fast, &mut slow, i);
        let n = slow.iter().filter(|h| h.is_some()).count();
        hits += n;
        misses += slow.len() - n;
        wire_hits += slow.iter().flatten().filter(|h| h.obstacle == 4).count();
        if n > 0 && n < slow.len()
            || slow
                .iter()
                .flatten()
                .any(|h| slow.iter().flatten().any(|g| g.obstacle != h.obstacle))
        {
            mixed += 1;
        }
    }
    // The comparison covered hits, misses, the wire and split footprints.
    assert!(
        hits > 20_000 && misses > 10_000,
        "hits {hits}, misses {misses}"
    );
    assert!(wire_hits > 500, "wire sub-ray hits {wire_hits}");
    assert!(mixed > 100, "split footprints {mixed}");
}

/// The default beam of `sensor` twice: casting by candidates, and every ray alone.
fn both_methods(sensor: &Sensor) -> (Beam, Beam) {
    let beam = |method| {
        Beam::with_params(
            sensor,
            BeamParams {
                method,
                ..BeamParams::default()
            },
            1,
        )
        .unwrap()
    };
    (beam(CastMethod::Candidates), beam(CastMethod::PerSubRay))
}

/// A mesh obstacle that moves and is turned (its four-wide tree is in its own
/// frame, the sub-rays brought into it): at several times along its path every
/// sub-ray's hit is the same through the candidate cast as through rapier alone.
#[test]
fn moving_turned_meshes_match_per_sub_ray() {
    let mut hull = obstacle(
        "hull",
        0.6,
        ObstacleShape::Mesh(MeshSource {
            path: "generated:sphere".into(),
            scale: Vec3::new(1.0, 1.0, 0.5),
            z_up: false,
        }),
        Vec3::zeros(),
    );
    hull.pose.rotation = nalgebra::UnitQuaternion::from_euler_angles(0.3, -0.2, 0.9);
    let path = Motion {
        waypoints: vec![Vec3::new(80.0, 20.0, -30.0), Vec3::new(80.0, 90.0, -45.0)],
        speed_mps: 12.0,
        looping: false,
    };
    hull.motion = Some(path.clone());
    let s = scene(vec![hull], Some(noisy_terrain(81, 2.0, 5)));
    let mut world = World::build_with_meshes(&s, &sphere_mesh).expect("world builds");
    let beam = Beam::new(&rs400(), 1).expect("beam");
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(9);
    let (mut fast, mut slow) = (Vec::new(), Vec::new());
    let (mut hull_hits, mut terrain_hits) = (0usize, 0usize);
    for i in 0..600 {
        let t = (i / 100) as f64;
        world.set_time(t);
        let centre = skybench::world::position_at(&path, t);
        let origin = Vec3::new(
            rng.random_range(0.0..40.0),
            rng.random_range(0.0..110.0),
            rng.random_range(-60.0..-25.0),
        );
        let aim = centre
            + Vec3::new(
                rng.random_range(-6.5..6.5),
                rng.random_range(-6.5..6.5),
                rng.random_range(-3.5..3.5),
            );
        let bundle = beam.sub_rays(&origin, &(aim - origin).normalize());
        cast_both_ways(&world, &bundle, &mut fast, &mut slow, i);
        for hit in slow.iter().flatten() {
            if hit.obstacle == 0 {
                hull_hits += 1;
            } else {
                terrain_hits += 1;
            }
        }
    }
    assert!(
        // 18 606 and 555 with this seed: both meshes are compared.
        hull_hits > 10_000 && terrain_hits > 300,
        "hull {hull_hits}, terrain {terrain_hits} sub-ray hits"
    );
}

/// The refined footprint (coarse cells plus the sub-samples of the cells that
/// straddle a silhouette) is the same whichever way its rays are cast.
#[test]
fn refined_footprints_are_method_independent() {
    let world = test_world();
    let sensor = rs400();
    let (fast, slow) = both_methods(&sensor);
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(43);
    let (mut refined, mut wire) = (0, 0);
    for i in 0..600 {
        let origin = Vec3::new(
            rng.random_range(-50.0..250.0),
            rng.random_range(-50.0..250.0),
            rng.random_range(-80.0..-20.0),
        );
        // Half the shots at the wire, half at the box's vertical edge.
        let target = if i % 2 == 0 {
            Vec3::new(
                100.0 + rng.random_range(-0.03..0.03),
                rng.random_range(30.0..170.0),
                -35.0 + rng.random_range(-0.05..0.05),
            )
        } else {
            Vec3::new(
                145.0,
                52.0 + rng.random_range(-0.05..0.05),
                rng.random_range(-29.0..-1.0),
            )
        };
        let dir = (target - origin).normalize();
        let (f, s) = (
            fast.footprint(&world, &origin, &dir),
            slow.footprint(&world, &origin, &dir),
        );
        assert_eq!(f.samples, s.samples, "shot {i}");
        assert_eq!(f.hits.len(), s.hits.len(), "shot {i}");
        for (a, b) in f.hits.iter().zip(&s.hits) {
            assert_eq!((a.obstacle, a.weight), (b.obstacle, b.weight), "shot {i}");
            assert_eq!(a.range_m.to_bits(), b.range_m.to_bits(), "shot {i}");
            assert!((a.cos_incidence - b.cos_incidence).abs() < 2e-3, "shot {i}");
        }
        let total: f64 = f.hits.iter().map(|h| h.weight).sum();
        assert!(total <= 1.0 + 1e-9, "shot {i}: weight {total}");
        if f.samples > fast.layout().len() {
            refined += 1;
        }
        wire += usize::from(f.hits.iter().any(|h| h.obstacle == 4));
    }
    assert!(refined > 300 && wire > 50, "refined {refined}, wire {wire}");
}

/// Non-finite or absurd beams see nothing and never panic.
#[test]
fn footprint_of_bad_input_is_empty() {
    let world = test_world();
    let beam = Beam::new(&rs400(), 1).unwrap();
    let at = Vec3::new(0.0, 0.0, -30.0);
    for v in [f64::NAN, f64::INFINITY, f64::NEG_INFINITY] {
        for (o, d) in [
            (Vec3::new(v, 0.0, -30.0), Vec3::x()),
            (Vec3::new(1e300, 0.0, v), Vec3::x()),
            (at, Vec3::new(v, 1.0, 0.0)),
            (at, Vec3::zeros()),
        ] {
            let f = beam.footprint(&world, &o, &d);
            assert!(f.hits.is_empty(), "{o:?} {d:?}: {:?}", f.hits);
        }
    }
}

/// The bench's case, where the cast must be fast: a beam grazing rough terrain
/// from 40–65 m up, 10–25° down, out to the full 360 m. 10 000 refined footprints
/// cast both ways agree: obstacle, weight and sample count exactly, range bit for
/// bit but for a ray through an edge two triangles share (one f32 step apart, or
/// the same range with the other triangle's normal).
#[test]
fn grazing_terrain_footprints_match_per_sub_ray() {
    let s = scene(vec![], Some(noisy_terrain(481, 1.5, 3)));
    let world = World::build_with_meshes(&s, &|_| Err("no meshes".into())).expect("terrain");
    let sensor = rs400();
    let (fast, slow) = both_methods(&sensor);
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(44);
    let (mut hits, mut refined, mut partial) = (0usize, 0, 0);
    let (mut off, mut max_ulps, mut ties) = (0usize, 0u64, 0usize);
    let terrain = world.obstacles().next().expect("terrain");
    let terrain = terrain.shape.as_trimesh().expect("a mesh");
    for i in 0..10_000 {
        let origin = Vec3::new(
            rng.random_range(300.0..420.0),
            rng.random_range(300.0..420.0),
            -rng.random_range(40.0..65.0),
        );
        let (heading, down) = (
            rng.random_range(0.0..std::f64::consts::TAU),
            rng.random_range(10f64..25.0).to_radians(),
        );
        let dir = Vec3::new(
            heading.cos() * down.cos(),
            heading.sin() * down.cos(),
            down.sin(),
        );
        let (f, s) = (
            fast.footprint(&world, &origin, &dir),
            slow.footprint(&world, &origin, &dir),
        );
        assert_eq!(f.samples, s.samples, "shot {i}");
        assert_eq!(f.hits.len(), s.hits.len(), "shot {i}");
        for (a, b) in f.hits.iter().zip(&s.hits) {
            assert_eq!((a.obstacle, a.weight), (b.obstacle, b.weight), "shot {i}");
            // Ranges are parry's f32 times of impact: count the rays that differ,
            // and by how many f32 steps.
            let ulps = ((a.range_m as f32).to_bits() as i64 - (b.range_m as f32).to_bits() as i64)
                .unsigned_abs();
            max_ulps = max_ulps.max(ulps);
            off += usize::from(ulps > 0);
            // A range a step apart, or the same range with another normal, is a
            // ray on an edge triangles share, each method keeping the other
            // triangle (and its normal): then both normals are of triangles the
            // ray meets at that range.
            if ulps == 0 && (a.cos_incidence - b.cos_incidence).abs() >= 2e-3 {
                let ray = parry3d::query::Ray::new(
                    skybench::frames::to_glam(&origin),
                    skybench::frames::to_glam(&((a.point - origin) / a.range_m)),
                );
                let met: Vec<f64> = terrain
                    .triangles()
                    .filter(|t| {
                        t.cast_local_ray(&ray, 360.0, true)
                            .is_some_and(|toi| (toi as f64 - a.range_m).abs() < 1e-3)
                    })
                    .map(|t| {
                        let n = (t.b - t.a).cross(t.c - t.a).normalize();
                        n.dot(ray.dir).abs() as f64
                    })
                    .collect();
                let met_by = |c: f64| met.iter().any(|n| (n - c).abs() < 2e-3);
                assert!(
                    met_by(a.cos_incidence) && met_by(b.cos_incidence),
                    "shot {i}: {a:?} vs {b:?}, triangles met there {met:?}"
                );
                ties += 1;
            }
        }
        hits += f.hits.len();
        refined += usize::from(f.samples > fast.layout().len());
        partial += usize::from(!f.hits.is_empty() && f.hits.len() < f.samples);
    }
    eprintln!(
        "grazing terrain: {hits} hits, {refined} refined, {partial} partial footprints, \
         {off} ranges off by up to {max_ulps} f32 steps, {ties} ties on a shared edge"
    );
    // Mostly terrain hits, with refined (ridge) footprints among them.
    assert!(hits > 250_000, "hits {hits}");
    assert!(refined > 100, "refined {refined}");
    // Measured with edges refined 4 × 4: 1 range in 404 910, one f32 step (shot
    // 1314: a ray through a shared edge); with 3 × 3: none in 387 208. Parry's
    // per-ray cast prunes the second triangle's box by its own rounded entry, the
    // candidate cast does not; both are the surface to 3e-5 m. With the four-wide
    // tree (its own traversal order): no range off, 1 tie (shot 3888, the other
    // triangle at the same f32 time).
    assert!(
        max_ulps <= 1 && off + ties <= 5,
        "{off} ranges off, by up to {max_ulps} steps; {ties} ties"
    );
}

/// What the candidate cast relies on to keep a cylinder's or a cone's normal from
/// its hit instead of casting again once the winner is known: parry's GJK cast
/// gives the same time and normal, bit for bit, whatever its length limit past
/// the hit (the limit only ends a cast early), and `cast_ray` is that cast's time.
/// Guards a parry upgrade.
#[test]
fn gjk_casts_give_the_same_hit_whatever_the_limit_past_it() {
    use parry3d::math::{Pose, Vector};
    use parry3d::query::{Ray, RayCast};
    use parry3d::shape::{Cone, Cylinder};
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(7);
    let cylinder = Cylinder::new(40.0, 5.0);
    let cone = Cone::new(10.0, 3.0);
    let mut hits = 0;
    for i in 0..4000 {
        let shape: &dyn RayCast = if i % 2 == 0 { &cylinder } else { &cone };
        let pose = Pose::from_parts(
            Vector::new(
                rng.random_range(-50.0..50.0),
                rng.random_range(-50.0..50.0),
                rng.random_range(-50.0..0.0),
            ),
            glam::Quat::from_rotation_x(rng.random_range(-1.6..1.6)),
        );
        let origin = Vector::new(
            rng.random_range(-400.0..400.0),
            rng.random_range(-400.0..400.0),
            rng.random_range(-90.0..10.0),
        );
        // Toward the shape, off by up to 8 m: hits, grazes and misses.
        let aim = pose.translation
            + Vector::new(
                rng.random_range(-8.0..8.0),
                rng.random_range(-8.0..8.0),
                rng.random_range(-8.0..8.0),
            );
        let ray = Ray::new(origin, (aim - origin).normalize());
        let far = 1000.0;
        let Some(hit) = shape.cast_ray_and_get_normal(&pose, &ray, far, true) else {
            assert_eq!(shape.cast_ray(&pose, &ray, far, true), None, "ray {i}");
            continue;
        };
        hits += 1;
        let t = hit.time_of_impact;
        assert_eq!(
            shape.cast_ray(&pose, &ray, far, true).map(f32::to_bits),
            Some(t.to_bits()),
            "ray {i}"
        );
        for limit in [t, t + 1e-3 + t.abs() * 1e-5, t * 1.5 + 1.0] {
            let again = shape
                .cast_ray_and_get_normal(&pose, &ray, limit, true)
                .unwrap_or_else(|| panic!("ray {i}: no hit within {limit} (hit at {t})"));
            assert_eq!(again.time_of_impact.to_bits(), t.to_bits(), "ray {i}");
            assert_eq!(
                again.normal.to_array().map(f32::to_bits),
                hit.normal.to_array().map(f32::to_bits),
                "ray {i}"
            );
        }
    }
    assert!(hits > 1000, "hits {hits}");
}
