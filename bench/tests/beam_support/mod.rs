//! Shared helpers of the beam and world tests: an RS400 sensor per TAB. 1 and scenes built in Rust.
#![allow(dead_code)]

use std::path::PathBuf;

use nalgebra::UnitQuaternion;
use skybench::scene::*;

/// The Opti-Logic RS400 exactly as a scene gets it by default (TAB. 1: 5 cm at
/// 100 m, ±1 m, 360 m; 37 sub-rays, 5 mm aperture assumed): the sensor of a scene
/// file without a `[sensor]` table, so tests measure what scenes run.
pub fn rs400() -> Sensor {
    const MINIMAL: &str = "name = \"rs400\"\nduration_s = 1\n[vehicle]\nposition_m = [0, 0, -50]\n[[mission.waypoints]]\nposition_m = [500, 0, -50]\n";
    load_str(MINIMAL, "rs400.toml", std::path::Path::new("."))
        .expect("the minimal scene loads")
        .sensor
}

/// A static obstacle.
pub fn obstacle(name: &str, reflectivity: f64, shape: ObstacleShape, at: Vec3) -> Obstacle {
    Obstacle {
        name: name.into(),
        reflectivity,
        shape,
        pose: Placement::at(at),
        motion: None,
    }
}

/// A wall facing north-south travel: a thin box centred `at`, 40 m wide (east) and 40 m tall.
pub fn wall(name: &str, reflectivity: f64, at: Vec3) -> Obstacle {
    obstacle(
        name,
        reflectivity,
        ObstacleShape::Box {
            half_extents_m: Vec3::new(0.5, 20.0, 20.0),
        },
        at,
    )
}

/// A 4 m deep box whose west face starts `x` m north and whose edge lies on the
/// axis of a beam looking north from (0, 0, −50 m): it covers the east half of the
/// footprint (y ≥ 0). The edge target of the detection and convergence tests.
pub fn edge_box(rho: f64, x: f64) -> Obstacle {
    obstacle(
        "edge",
        rho,
        ObstacleShape::Box {
            half_extents_m: Vec3::new(2.0, 10.0, 10.0),
        },
        Vec3::new(x + 2.0, 10.0, -50.0),
    )
}

/// A scene with these obstacles and optional terrain, everything else default.
pub fn scene(obstacles: Vec<Obstacle>, terrain: Option<Terrain>) -> Scene {
    Scene {
        name: "test".into(),
        description: String::new(),
        seed: 1,
        origin: GeoOrigin {
            lat_rad: 0.9,
            lon_rad: 0.18,
            alt_m: 80.0,
        },
        duration_s: 10.0,
        vehicle: Vehicle {
            position: Vec3::new(0.0, 0.0, -50.0),
            heading_rad: 0.0,
            airspeed_mps: 15.3,
            airspeed_range_mps: (12.0, 20.0),
            max_turn_rate_rps: 18f64.to_radians(),
            climb_angle_limits_rad: (-0.2, 0.2),
            turn_lag_s: 0.0,
            hull: Hull::Sphere { radius_m: 1.0 },
        },
        sensor: rs400(),
        obstacles,
        terrain,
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

/// Level attitude heading north.
pub fn north() -> UnitQuaternion<f64> {
    UnitQuaternion::identity()
}

/// A seeded noisy terrain of `n`×`n` samples spaced `step` metres, corner at (0, 0).
pub fn noisy_terrain(n: usize, step: f64, seed: u64) -> Terrain {
    use rand::{RngExt, SeedableRng};
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(seed);
    let mut heights = Vec::with_capacity(n * n);
    for r in 0..n {
        for c in 0..n {
            let (x, y) = (r as f64 * step, c as f64 * step);
            let h = 8.0 * (x / 90.0).sin() * (y / 70.0).cos()
                + 3.0 * (x / 23.0 + y / 31.0).sin()
                + rng.random::<f64>() * 0.8;
            heights.push(h);
        }
    }
    let size = (n - 1) as f64 * step;
    Terrain {
        name: "terrain".into(),
        reflectivity: 0.3,
        rows: n,
        cols: n,
        heights_m: heights,
        size_m: (size, size),
        corner: Vec3::zeros(),
        file: None,
    }
}

/// The analytic P(detect) of a jittered beam on a ρ = `rho` wire across it: the power
/// that the steady beam's cast footprint puts on the wire, as a function of the tilt
/// across it (the footprint's coverage integral), through P_d = Φ(SNR − T), averaged
/// over the pointing jitter's normal density by a `points`-point quadrature.
///
/// `steady` casts without jitter from `origin` along +x; `threshold_snr` (T) and
/// `reference_snr` are the receiver's. The sub-ray pattern's orientation follows
/// `perpendicular_basis` of the aimed direction: for a beam along x it takes the world
/// y axis as helper when the jitter's y tilt is the smaller one (probability
/// 2Φ(|z|) − 1 given a z tilt of z·σ), else the z axis, which turns the hexagonal
/// pattern by 90°. Both are integrated with their weights.
pub fn wire_pd_model(
    steady: &skybench::beam::Beam,
    world: &skybench::world::World,
    origin: &Vec3,
    rho: f64,
    (threshold_snr, reference_snr): (f64, f64),
    points: usize,
) -> f64 {
    use skybench::beam::receiver::normal_cdf;
    // The jitter of the shots being predicted (the steady beam casts without any).
    let sigma = skybench::beam::BeamParams::default().pointing_jitter_rad;
    let reference_power = skybench::beam::REF_BRIGHT / (360.0 * 360.0);
    let pd = |dir: Vec3| {
        let fp = steady.footprint(world, origin, &dir.normalize());
        let power: f64 = fp
            .hits
            .iter()
            .map(|h| h.weight * rho * h.cos_incidence / (h.range_m * h.range_m))
            .sum();
        normal_cdf(reference_snr * power / reference_power - threshold_snr)
    };
    let n = points.max(2);
    let (mut num, mut den) = (0.0, 0.0);
    for k in 0..n {
        let z = -6.0 + 12.0 * k as f64 / (n - 1) as f64;
        let w = (-0.5 * z * z).exp();
        let small_y = 2.0 * normal_cdf(z.abs()) - 1.0;
        // A y tilt along the wire moves the footprint along it: only the pattern turns.
        let p_small = pd(Vec3::new(1.0, 0.0, z * sigma));
        let p_large = pd(Vec3::new(1.0, (z.abs() + 1.0) * sigma, z * sigma));
        num += w * (small_y * p_small + (1.0 - small_y) * p_large);
        den += w;
    }
    num / den
}

/// Samples per side of the benches' terrain: 2·708² = 1,002,528 triangles.
pub const BENCH_TERRAIN_SIDE: usize = 709;
/// Sample spacing of the benches' terrain, metres.
pub const BENCH_TERRAIN_STEP: f64 = 1.5;

/// The benches' flight over their terrain, in scan order: a 300 m-radius circle round
/// the terrain's centre at 15 m/s, 100 shots a second, 55 m above datum.
pub fn bench_flight_poses(n: usize) -> Vec<(Vec3, UnitQuaternion<f64>)> {
    let centre = 0.5 * (BENCH_TERRAIN_SIDE - 1) as f64 * BENCH_TERRAIN_STEP;
    let (radius, speed) = (300.0, 15.0);
    (0..n)
        .map(|i| {
            let t = i as f64 * 0.01;
            let phi = speed / radius * t;
            let pos = Vec3::new(
                centre + radius * phi.cos(),
                centre + radius * phi.sin(),
                -55.0,
            );
            // Clockwise seen from above: the course is the radius angle + 90°.
            (
                pos,
                skybench::frames::body_to_world(phi + std::f64::consts::FRAC_PI_2, 0.0, 0.0),
            )
        })
        .collect()
}

/// The default beam of `sensor` without refinement (seed 1): the benches' "unrefined" line.
pub fn unrefined_beam(sensor: &Sensor) -> skybench::beam::Beam {
    skybench::beam::Beam::with_params(
        sensor,
        skybench::beam::BeamParams {
            refine_split: 0,
            ..Default::default()
        },
        1,
    )
    .expect("the default beam builds")
}

/// The default beam of `sensor` without the plane shortcut: every echo from its
/// sub-rays' lanes, bit for bit `detect(footprint)` (the benches' "sampled" line).
pub fn sampled_beam(sensor: &Sensor, seed: u64) -> skybench::beam::Beam {
    skybench::beam::Beam::with_params(
        sensor,
        skybench::beam::BeamParams {
            plane_shortcut: false,
            ..Default::default()
        },
        seed,
    )
    .expect("the default beam builds")
}

/// A 100 m wire of `diameter` and ρ 0.5, east–west across a beam that looks north
/// from (0, 0, −50 m), `range` m ahead: the thin target of the wire tests and curves.
pub fn crossing_wire(diameter: f64, range: f64) -> Obstacle {
    obstacle(
        "wire",
        0.5,
        ObstacleShape::Wire {
            from_m: Vec3::new(0.0, -50.0, 0.0),
            to_m: Vec3::new(0.0, 50.0, 0.0),
            diameter_m: diameter,
        },
        Vec3::new(range, 0.0, -50.0),
    )
}

/// The benches' sensor (the RS400, 10° down) and world (the 1,002,528-triangle
/// noisy terrain that [`bench_flight_poses`] circles).
pub fn bench_terrain() -> (Sensor, skybench::world::World) {
    let mut sensor = rs400();
    sensor.mount_alpha_rad = -10f64.to_radians();
    let terrain = noisy_terrain(BENCH_TERRAIN_SIDE, BENCH_TERRAIN_STEP, 3);
    let world = skybench::world::World::build_with_meshes(&scene(vec![], Some(terrain)), &|_| {
        Err("no meshes".into())
    })
    .expect("terrain world");
    (sensor, world)
}
