//! The world built from a scene: every shape where the scene says, accessors, and bad input refused.

use crate::beam_support::*;
use skybench::mesh::MeshSource;
use skybench::scene::*;
use skybench::world::{World, WorldError};

fn build(obstacles: Vec<Obstacle>, terrain: Option<Terrain>) -> Result<World, WorldError> {
    World::build_with_meshes(&scene(obstacles, terrain), &|_| {
        Err("no mesh files here".into())
    })
}

#[test]
fn every_shape_is_hit_where_the_scene_puts_it() {
    let z = -50.0;
    let obstacles = vec![
        obstacle(
            "box",
            0.5,
            ObstacleShape::Box {
                half_extents_m: Vec3::new(1.0, 2.0, 3.0),
            },
            Vec3::new(20.0, 0.0, z),
        ),
        obstacle(
            "ball",
            0.5,
            ObstacleShape::Sphere { radius_m: 2.0 },
            Vec3::new(0.0, 30.0, z),
        ),
        obstacle(
            "mast",
            0.5,
            ObstacleShape::Cylinder {
                radius_m: 0.5,
                half_height_m: 10.0,
            },
            Vec3::new(-40.0, 0.0, z),
        ),
        obstacle(
            "pill",
            0.5,
            ObstacleShape::Capsule {
                radius_m: 1.0,
                half_height_m: 4.0,
            },
            Vec3::new(0.0, -50.0, z),
        ),
        obstacle(
            "wire",
            0.5,
            ObstacleShape::Wire {
                from_m: Vec3::new(0.0, -5.0, 0.0),
                to_m: Vec3::new(0.0, 5.0, 0.0),
                diameter_m: 0.012,
            },
            Vec3::new(0.0, 0.0, z - 10.0),
        ),
    ];
    let mut terrain = noisy_terrain(11, 10.0, 1);
    terrain.heights_m.iter_mut().for_each(|h| *h = 5.0);
    terrain.corner = Vec3::new(-50.0, -50.0, 0.0);
    let w = build(obstacles, Some(terrain)).expect("builds");
    assert_eq!(w.obstacle_count(), 6);
    assert_eq!(w.obstacle_name(5), Some("terrain"));
    assert_eq!(w.obstacle_name(6), None);
    let o = Vec3::new(0.0, 0.0, z);
    let cases = [
        (Vec3::x(), 0, 19.0),
        (Vec3::y(), 1, 28.0),
        (-Vec3::x(), 2, 39.5),
        (-Vec3::y(), 3, 49.0),
        (-Vec3::z(), 4, 10.0 - 0.006),
        (Vec3::z(), 5, 45.0),
    ];
    for (dir, ob, range) in cases {
        let hit = w
            .cast_ray(&o, &dir, 360.0)
            .unwrap_or_else(|| panic!("{dir:?} misses"));
        assert_eq!(hit.obstacle, ob, "{dir:?}");
        assert!(
            (hit.range_m - range).abs() < 1e-3,
            "{dir:?}: {} vs {range}",
            hit.range_m
        );
        assert!(
            (hit.normal.dot(&dir)).abs() > 0.99,
            "{dir:?}: normal {:?}",
            hit.normal
        );
    }
    assert!(w.cast_ray(&o, &Vec3::new(1.0, 1.0, -1.0), 360.0).is_none());
    let views: Vec<_> = w
        .obstacles()
        .map(|v| (v.index, v.name.to_string()))
        .collect();
    assert_eq!(views.len(), 6);
    assert_eq!(views[1], (1, "ball".to_string()));
}

#[test]
fn bad_geometry_is_refused_with_the_obstacle_named() {
    let cases = vec![
        obstacle(
            "neg",
            0.5,
            ObstacleShape::Sphere { radius_m: -1.0 },
            Vec3::zeros(),
        ),
        obstacle(
            "nan",
            0.5,
            ObstacleShape::Box {
                half_extents_m: Vec3::new(1.0, f64::NAN, 1.0),
            },
            Vec3::zeros(),
        ),
        obstacle(
            "bright",
            1.5,
            ObstacleShape::Sphere { radius_m: 1.0 },
            Vec3::zeros(),
        ),
        obstacle(
            "short",
            0.5,
            ObstacleShape::Wire {
                from_m: Vec3::zeros(),
                to_m: Vec3::zeros(),
                diameter_m: 0.01,
            },
            Vec3::zeros(),
        ),
        obstacle(
            "file",
            0.5,
            ObstacleShape::Mesh(MeshSource {
                path: "tower.obj".into(),
                scale: Vec3::repeat(1.0),
                z_up: true,
            }),
            Vec3::zeros(),
        ),
    ];
    for ob in cases {
        let name = ob.name.clone();
        let err = build(vec![ob], None).expect_err("refused");
        assert!(err.to_string().contains(&format!("`{name}`")), "{err}");
    }
    let mut mover = obstacle(
        "ghost",
        0.5,
        ObstacleShape::Sphere { radius_m: 1.0 },
        Vec3::zeros(),
    );
    mover.motion = Some(Motion {
        waypoints: vec![],
        speed_mps: 1.0,
        looping: false,
    });
    assert!(build(vec![mover], None).is_err());
    let mut t = noisy_terrain(5, 1.0, 1);
    t.heights_m.pop();
    let err = build(vec![], Some(t)).expect_err("short heights");
    assert!(
        err.to_string().contains("24 heights for a 5×5 grid"),
        "{err}"
    );
}

#[test]
fn looping_mover_returns_to_its_start() {
    let mut m = obstacle(
        "car",
        0.5,
        ObstacleShape::Box {
            half_extents_m: Vec3::new(2.0, 1.0, 1.0),
        },
        Vec3::zeros(),
    );
    m.motion = Some(Motion {
        waypoints: vec![Vec3::new(30.0, 0.0, -50.0), Vec3::new(30.0, 20.0, -50.0)],
        speed_mps: 4.0,
        looping: true,
    });
    let mut w = build(vec![m], None).expect("builds");
    let o = Vec3::new(0.0, 0.0, -50.0);
    assert!((w.cast_ray(&o, &Vec3::x(), 100.0).expect("at start").range_m - 28.0).abs() < 1e-4);
    w.set_time(5.0); // 20 m along: at the far waypoint
    assert!(w.cast_ray(&o, &Vec3::x(), 100.0).is_none());
    let pose = w.obstacles().next().expect("one").pose;
    assert!((pose.translation.y - 20.0).abs() < 1e-4);
    w.set_time(10.0); // one 40 m loop
    assert!(w.cast_ray(&o, &Vec3::x(), 100.0).is_some());
}

#[test]
fn geometry_beyond_parrys_range_is_refused_or_skipped_never_a_panic() {
    let mast = || {
        obstacle(
            "mast",
            0.5,
            ObstacleShape::Cylinder {
                radius_m: 0.5,
                half_height_m: 10.0,
            },
            Vec3::new(40.0, 0.0, -50.0),
        )
    };
    // A terrain point at 1e300 m is infinite in parry's f32: refused, named.
    let terrain = Terrain {
        name: "hills".into(),
        reflectivity: 0.3,
        rows: 2,
        cols: 2,
        heights_m: vec![1e300, 0.0, 0.0, -1e300],
        size_m: (100.0, 100.0),
        corner: Vec3::zeros(),
        file: None,
    };
    let e = build(vec![mast()], Some(terrain)).expect_err("refused");
    assert!(e.to_string().contains("`hills`"), "{e}");
    // So is an obstacle placed beyond ±1e7 m.
    let mut far = mast();
    far.pose.translation.x = 1e30;
    let e = build(vec![far], None).expect_err("refused");
    assert!(e.to_string().contains("`mast`"), "{e}");
    // A ray from beyond parry's range (a cylinder's ray cast runs GJK) hits nothing.
    let w = build(vec![mast()], None).expect("world");
    let o = Vec3::new(0.0, 0.0, -50.0);
    assert!(w.cast_ray(&o, &Vec3::x(), 100.0).is_some(), "sanity");
    assert!(
        w.cast_ray(&Vec3::new(1e300, 0.0, -50.0), &-Vec3::x(), 1e30)
            .is_none()
    );
}
