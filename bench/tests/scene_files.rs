//! Every shipped scene under `scenes/` and `encounters/` loads, and the paper's scenes
//! match the paper.

use std::path::{Path, PathBuf};

use skybench::scene::{self, Manoeuvre, ObstacleShape, Scene};

fn scenes_dir() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../scenes")
}

fn toml_files(dir: &Path, out: &mut Vec<PathBuf>) {
    let Ok(entries) = std::fs::read_dir(dir) else {
        return;
    };
    for e in entries.flatten() {
        let p = e.path();
        if p.is_dir() {
            toml_files(&p, out);
        } else if p.extension().is_some_and(|x| x == "toml") {
            out.push(p);
        }
    }
}

fn load(rel: &str) -> Scene {
    let p = scenes_dir().join(rel);
    scene::load_file(&p).unwrap_or_else(|e| panic!("{e}"))
}

#[test]
fn every_shipped_scene_loads_and_has_expectations() {
    let mut files = Vec::new();
    toml_files(&scenes_dir(), &mut files);
    // The encounter families and the held-out set live outside `scenes/` (the main
    // job's regression suite) but are scenes all the same, and their names must not
    // clash with one another or with the suite's when flown together.
    toml_files(&scenes_dir().join("../encounters"), &mut files);
    assert!(
        files.len() >= 8,
        "expected the 3 paper and 5 extra scenes, found {files:?}"
    );
    let mut names = std::collections::HashSet::new();
    for f in &files {
        let s = scene::load_file(f).unwrap_or_else(|e| panic!("{e}"));
        let text = std::fs::read_to_string(f).unwrap();
        assert!(
            text.contains("\n[expect]"),
            "{} has no [expect] block",
            f.display()
        );
        assert!(
            names.insert(s.name.clone()),
            "scene name {} used twice",
            s.name
        );
        // File name = scene name, so reports and files match.
        assert_eq!(f.file_stem().unwrap().to_str().unwrap(), s.name);
        assert!(
            !s.obstacles.is_empty() || s.terrain.is_some(),
            "{} has nothing to avoid",
            s.name
        );
    }
}

#[test]
fn fig05_turn_is_a_half_circle_of_radius_v_over_omega() {
    let s = load("paper/fig05-turn.toml");
    assert_eq!(s.vehicle.position, scene::Vec3::new(150.0, 10.0, -5.0));
    let Some(Manoeuvre::SteadyTurn {
        rate_rps,
        duration_s,
        ..
    }) = s.manoeuvre
    else {
        panic!("no steady turn")
    };
    assert!((rate_rps.to_degrees() * duration_s - 180.0).abs() < 1e-9);
    assert_eq!(s.sensor.rate_hz, 10.0);
    let radius = s.vehicle.airspeed_mps / rate_rps;
    assert!((radius - 48.63).abs() < 0.01, "radius {radius}");
    // No obstacle within 30 m (2 s) of the turn circle centred at (150, 10 + R).
    let centre = (150.0, 10.0 + radius);
    for o in &s.obstacles {
        let t = o.pose.translation;
        let d = ((t.x - centre.0).powi(2) + (t.y - centre.1).powi(2)).sqrt();
        assert!(
            (d - radius).abs() > 30.0,
            "{} too close to the turn",
            o.name
        );
    }
}

#[test]
fn fig14_and_fig15_distances_match_the_paper() {
    for (rel, d_ob_wp) in [
        ("paper/fig14-short.toml", 100.0),
        ("paper/fig15-long.toml", 400.0),
    ] {
        let s = load(rel);
        assert_eq!(s.vehicle.position, scene::Vec3::new(130.0, 20.0, -50.0));
        let p = s.obstacles[0].pose.translation;
        assert_eq!((p.x, p.y), (550.0, 20.0));
        let wp = s.mission.waypoints[0].position;
        assert!(((wp - p).xy().norm() - d_ob_wp).abs() < 1e-9, "{rel}");
        // The tower reaches from the ground to above flight altitude.
        let ObstacleShape::Cylinder { half_height_m, .. } = s.obstacles[0].shape else {
            panic!()
        };
        assert!(p.z + half_height_m >= 0.0 && p.z - half_height_m < s.vehicle.position.z);
    }
}

#[test]
fn extra_scenes_are_physically_sensible() {
    let ridge = load("extra/ridge.toml");
    let t = ridge.terrain.as_ref().unwrap();
    assert_eq!((t.rows, t.cols), (81, 61));
    let top = t.heights_m.iter().cloned().fold(0.0, f64::max);
    assert!(
        (top - 80.0).abs() < 1e-9 && top > -ridge.vehicle.position.z,
        "crest {top}"
    );
    let crossing = load("extra/crossing.toml");
    let m = crossing.obstacles[0].motion.as_ref().unwrap();
    assert!(!m.looping);
    assert_eq!(crossing.obstacles[0].pose.translation, m.waypoints[0]);
    let power = load("extra/powerline.toml");
    // 12 mm conductors, one of them at the flight level (the beam must be able to meet it).
    let flight_z = power.vehicle.position.z;
    let wires: Vec<_> = power
        .obstacles
        .iter()
        .filter_map(|o| match &o.shape {
            ObstacleShape::Wire {
                from_m,
                to_m,
                diameter_m,
            } => Some((
                o.pose.translation.z + from_m.z,
                o.pose.translation.z + to_m.z,
                *diameter_m,
            )),
            _ => None,
        })
        .collect();
    assert!(wires.len() >= 2, "{wires:?}");
    assert!(
        wires.iter().all(|w| (w.2 - 0.012).abs() < 1e-12),
        "{wires:?}"
    );
    assert!(
        wires
            .iter()
            .any(|w| (w.0 - flight_z).abs() < 0.5 && (w.1 - flight_z).abs() < 0.5),
        "{wires:?}"
    );
    let building = load("extra/building.toml");
    assert!(
        building
            .obstacles
            .iter()
            .any(|o| matches!(o.shape, ObstacleShape::Mesh(_)))
    );
    for s in [
        &ridge,
        &crossing,
        &power,
        &building,
        &load("extra/forest.toml"),
    ] {
        let alt = -s.vehicle.position.z;
        assert!((30.0..=60.0).contains(&alt), "{} flies at {alt} m", s.name);
        let last = s.mission.waypoints.last().unwrap().position;
        assert!(
            last.x > 500.0,
            "{}: mission must end beyond the obstacles",
            s.name
        );
    }
}

#[test]
fn json_schema_is_valid_json_and_closed() {
    let schema: serde_json::Value = serde_json::from_str(&scene::json_schema()).unwrap();
    assert_eq!(schema["additionalProperties"], false);
    let req = schema["required"].as_array().unwrap();
    assert!(req.iter().any(|r| r == "vehicle") && req.iter().any(|r| r == "duration_s"));
    let ob = &schema["$defs"]["RawObstacle"];
    assert_eq!(ob["additionalProperties"], false);
    assert!(ob["properties"]["box"].is_object() && ob["properties"]["mesh"].is_object());
    assert!(
        !scene::json_schema().contains("\"null\""),
        "TOML has no null"
    );
}
