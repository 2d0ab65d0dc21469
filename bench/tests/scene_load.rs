//! A scene using every table converts to the model with the documented units and defaults.

use std::path::Path;

use skybench::rs400::{Parity, Profile};
use skybench::scene::{Hull, ObstacleShape, RangeNoise, Vec3, load_str};

const FULL: &str = r#"
name = "full"
description = "every table"
seed = 42
duration_s = 30
[origin]
lat_deg = 45
lon_deg = 9
alt_m = 100
[vehicle]
position_m = [1, 2, -40]
heading_deg = 90
airspeed_mps = 20
airspeed_range_mps = [12, 22]
max_turn_rate_dps = 10
climb_limits_deg = [-5, 8]
turn_lag_s = 0
hull = { box = { size_m = [1, 2, 0.4] } }
[sensor]
rate_hz = 100
mount_alpha_deg = 5
mount_beta_deg = -3
lever_arm_m = [0.3, 0, 0.1]
divergence_mrad = 1
aperture_m = 0.01
sub_rays = 7
accuracy_m = 0.5
max_range_m = 200
noise = { model = "uniform" }
line = { baud = 115200, data_bits = 7, parity = "even", stop_bits = 2 }
[[obstacles]]
name = "cap"
capsule = { radius_m = 1, height_m = 6 }
position_m = [10, 0, -3]
rotation_deg = [0, 0, 90]
[[obstacles]]
name = "mesh"
reflectivity = 0.9
mesh = { file = "cube.obj", scale = [1, 2, 3], z_up = false }
[terrain]
file = "terrain.csv"
size_m = [100, 200]
corner_m = [-50, -100]
[[mission.waypoints]]
position_m = [100, 0, -40]
acceptance_radius_m = 5
[manoeuvre]
turn_rate_dps = -10
start_s = 2
duration_s = 3
[wind]
mean_mps = [0, 3, 0]
gust_sigma_mps = 0.5
gust_tau_s = 4
[expect]
no_collision = false
min_safety_time_s = 1
min_clearance_m = 2
all_waypoints = false
waypoint_radius_m = 10
max_time_s = 25
"#;

#[test]
fn full_scene_converts_units_and_shapes() {
    let dir = Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/data");
    let s = load_str(FULL, "full.toml", &dir).unwrap_or_else(|e| panic!("{e}"));
    assert_eq!((s.seed, s.duration_s), (42, 30.0));
    assert!((s.origin.lat_rad - 45f64.to_radians()).abs() < 1e-15 && s.origin.alt_m == 100.0);
    let v = &s.vehicle;
    assert!((v.heading_rad - std::f64::consts::FRAC_PI_2).abs() < 1e-15);
    assert_eq!(v.airspeed_range_mps, (12.0, 22.0));
    assert!((v.climb_angle_limits_rad.1 - 8f64.to_radians()).abs() < 1e-15);
    assert_eq!(
        v.hull,
        Hull::Box {
            half_extents_m: Vec3::new(0.5, 1.0, 0.2)
        }
    );
    let z = &s.sensor;
    assert!(
        (z.divergence_rad - 1e-3).abs() < 1e-18
            && (z.mount_beta_rad + 3f64.to_radians()).abs() < 1e-15
    );
    assert_eq!((z.sub_rays, z.noise), (7, RangeNoise::Uniform));
    assert_eq!(
        (
            z.line.baud,
            z.line.data_bits,
            z.line.parity,
            z.line.stop_bits
        ),
        (115200, 7, Parity::Even, 2)
    );
    let ObstacleShape::Capsule {
        radius_m,
        half_height_m,
    } = s.obstacles[0].shape
    else {
        panic!()
    };
    assert_eq!(
        (radius_m, half_height_m),
        (1.0, 2.0),
        "height includes the caps"
    );
    // Yaw 90° turns the frame's x (north) onto east.
    let x = s.obstacles[0].pose.rotation * skybench::scene::Vec3::x();
    assert!((x - skybench::scene::Vec3::y()).norm() < 1e-12);
    assert_eq!(s.obstacles[0].reflectivity, 0.5, "default reflectivity");
    let ObstacleShape::Mesh(m) = &s.obstacles[1].shape else {
        panic!()
    };
    assert!(!m.z_up && m.scale == Vec3::new(1.0, 2.0, 3.0) && m.path.ends_with("cube.obj"));
    let t = s.terrain.as_ref().unwrap();
    assert_eq!(
        (t.rows, t.cols, t.heights_m.clone()),
        (2, 3, vec![0.0, 1.0, 2.0, 3.0, 4.0, 5.0])
    );
    assert_eq!(t.corner, Vec3::new(-50.0, -100.0, 0.0));
    assert_eq!(s.mission.waypoints[0].acceptance_radius_m, 5.0);
    let Some(skybench::scene::Manoeuvre::SteadyTurn {
        rate_rps,
        start_s,
        duration_s,
    }) = s.manoeuvre
    else {
        panic!()
    };
    assert!((rate_rps + 10f64.to_radians()).abs() < 1e-15 && start_s == 2.0 && duration_s == 3.0);
    assert_eq!(
        (s.wind.mean.y, s.wind.gust_sigma_mps, s.wind.gust_tau_s),
        (3.0, 0.5, 4.0)
    );
    assert!(!s.expect.no_collision && !s.expect.all_waypoints);
    assert_eq!(
        (s.expect.waypoint_radius_m, s.expect.max_time_s),
        (Some(10.0), Some(25.0))
    );
}

#[test]
fn ridge_profile_is_a_raised_cosine_across_the_crest() {
    let r = skybench::scene::Ridge {
        crest: (400.0, 0.0),
        axis_rad: 90f64.to_radians(),
        height_m: 80.0,
        width_m: 200.0,
    };
    assert!(
        (r.height_at(400.0, 123.0) - 80.0).abs() < 1e-9,
        "on the crest, anywhere along it"
    );
    assert!(
        (r.height_at(350.0, 0.0) - 40.0).abs() < 1e-9,
        "half height at a quarter width"
    );
    assert_eq!(r.height_at(300.0, 0.0), 0.0);
    assert_eq!(r.height_at(0.0, 0.0), 0.0);
}

#[test]
fn loaded_scene_carries_its_terrain_file_and_line_merged_protocol() {
    let dir = Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/data");
    let s = load_str(FULL, "full.toml", &dir).unwrap_or_else(|e| panic!("{e}"));
    // The evidence attaches the terrain CSV from the model, not by re-reading the TOML.
    let t = s.terrain.as_ref().unwrap();
    assert_eq!(t.file.as_deref(), Some(dir.join("terrain.csv").as_path()));
    // No profile file: the built-in protocol with the scene's line settings.
    assert_eq!(s.sensor.line.profile, None);
    assert_eq!(
        s.sensor.protocol,
        Profile::builtin().with_line(&s.sensor.line)
    );
    assert_eq!(s.sensor.protocol.serial.baud, 115200);

    let ridge = FULL.replace(
        "file = \"terrain.csv\"",
        "ridge = { crest_m = [0, 0], height_m = 10, width_m = 20 }",
    );
    let s = load_str(&ridge, "ridge.toml", &dir).unwrap_or_else(|e| panic!("{e}"));
    assert_eq!(
        s.terrain.as_ref().unwrap().file,
        None,
        "generated heights have no file"
    );
}

#[test]
fn scene_protocol_is_its_profile_file_under_its_line_keys() {
    let dir = Path::new(env!("CARGO_TARGET_TMPDIR")).join("scene_protocol");
    std::fs::create_dir_all(&dir).unwrap();
    std::fs::write(
        dir.join("p.toml"),
        "[frame]\nprefix = \"D \"\n[serial]\nbaud = 115200\ndata_bits = 7\n",
    )
    .unwrap();
    let profile = dir.join("p.toml");
    let text = FULL.replace(
        "line = { baud = 115200, data_bits = 7, parity = \"even\", stop_bits = 2 }",
        &format!(
            "line = {{ baud = 19200, profile = {:?} }}",
            profile.display().to_string()
        ),
    );
    let data = Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/data");
    let s = load_str(&text, "p.toml", &data).unwrap_or_else(|e| panic!("{e}"));
    assert_eq!(s.sensor.line.profile.as_deref(), Some(profile.as_path()));
    let p = &s.sensor.protocol;
    assert_eq!(p.frame.prefix, "D ");
    // The scene's own key wins; the others come from the profile.
    assert_eq!((p.serial.baud, p.serial.data_bits), (19200, 7));
    assert_eq!((s.sensor.line.baud, s.sensor.line.data_bits), (19200, 7));
}

/// The loader's limits lie inside what a run accepts: a scene at every edge the loader
/// lets through (divergence, aperture, sub-rays, climb limits, magnitudes) builds the
/// simulation and the RS400 device, the two places `run` used to refuse a scene `scene
/// check` had passed (`sensor.divergence_rad`, `sensor.sub_rays`).
#[test]
fn a_scene_at_the_loaders_limits_builds_the_simulation_and_the_device() {
    let text = r#"
name = "edges"
duration_s = 1000000
[vehicle]
position_m = [1000000, -1000000, -50]
climb_limits_deg = [-89.9, 89.9]
airspeed_range_mps = [10, 1000]
max_turn_rate_dps = 3600
[sensor]
divergence_mrad = 99.99
aperture_m = 0.999
sub_rays = 4096
max_range_m = 1000000
[[obstacles]]
name = "far"
box = { size_m = [1000000, 1, 1] }
position_m = [-1000000, 1000000, 0]
[[mission.waypoints]]
position_m = [999000, -999000, -50]
[wind]
mean_mps = [1000, -1000, 0]
gust_sigma_mps = 1000
[terrain]
corner_m = [-1000000, -1000000]
size_m = [1000000, 1000000]
heights_m = [[100000, -100000], [0, 0]]
"#;
    let scene = load_str(text, "edges.toml", Path::new(".")).expect("loads");
    skybench::sim::Simulation::new(&scene, &skybench::sim::SimOptions::default())
        .expect("the run's simulation accepts what the loader accepts");
    skybench::rs400::Rs400Device::new(&scene.sensor.protocol, scene.sensor.rate_hz)
        .expect("the run's device accepts what the loader accepts");
}
