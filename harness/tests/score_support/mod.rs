//! Shared helpers of the scoring tests: scenes built in Rust and straight-line pose streams.
#![allow(dead_code)]

use std::path::PathBuf;

use skybench::rs400::{Parity, Profile, SerialLine};
use skybench::scene::*;
use skybench_harness::score::PoseSample;

/// A static obstacle.
pub fn obstacle(name: &str, shape: ObstacleShape, at: Vec3) -> Obstacle {
    Obstacle {
        name: name.into(),
        reflectivity: 0.5,
        shape,
        pose: Placement::at(at),
        motion: None,
    }
}

/// A scene with these obstacles, a spherical hull of `hull_m`, everything else default.
pub fn scene(obstacles: Vec<Obstacle>, hull_m: f64) -> Scene {
    Scene {
        name: "score-test".into(),
        description: String::new(),
        seed: 1,
        origin: GeoOrigin {
            lat_rad: 0.9,
            lon_rad: 0.18,
            alt_m: 80.0,
        },
        duration_s: 60.0,
        vehicle: Vehicle {
            position: Vec3::new(0.0, 0.0, -50.0),
            heading_rad: 0.0,
            airspeed_mps: 15.3,
            airspeed_range_mps: (12.0, 20.0),
            max_turn_rate_rps: 18f64.to_radians(),
            climb_angle_limits_rad: (-0.2, 0.2),
            turn_lag_s: 0.0,
            hull: Hull::Sphere { radius_m: hull_m },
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
        obstacles,
        terrain: None,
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

/// Level straight flight from `start` along `heading_rad` at `speed`, `n` ticks of `tick_us`.
pub fn straight(
    start: Vec3,
    heading_rad: f64,
    speed: f64,
    tick_us: u64,
    n: usize,
) -> Vec<PoseSample> {
    let dir = skybench::frames::direction(heading_rad, 0.0);
    (0..n)
        .map(|k| {
            let t_us = k as u64 * tick_us;
            let t = t_us as f64 * 1e-6;
            PoseSample::from_euler(
                t_us,
                start + dir * (speed * t),
                heading_rad,
                0.0,
                0.0,
                speed,
            )
        })
        .collect()
}
