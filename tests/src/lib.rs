//! End-to-end test helpers (the tests live in `tests/tests/`): small scenes
//! and the command line of the bundled test flight software.

/// A straight two-waypoint mission north at 50 m, with a tower far to the side
/// (so the beam sees it in a turn) and the given duration.
pub fn open_field_scene(duration_s: f64) -> String {
    format!(
        r#"
name = "e2e-open-field"
seed = 7
duration_s = {duration_s}

[vehicle]
position_m = [0, 0, -50]
heading_deg = 0

[sensor]
rate_hz = 20

[[obstacles]]
name = "tower"
reflectivity = 0.5
cylinder = {{ radius_m = 10, height_m = 100 }}
position_m = [300, 150, -50]

[[mission.waypoints]]
position_m = [600, 0, -50]

[[mission.waypoints]]
position_m = [1200, 0, -50]
"#
    )
}

/// A tower straight ahead on the initial heading: flying straight hits it.
pub fn tower_ahead_scene() -> String {
    r#"
name = "e2e-tower-ahead"
seed = 3
duration_s = 60

[vehicle]
position_m = [0, 0, -50]
heading_deg = 0

[[obstacles]]
name = "tower"
cylinder = { radius_m = 5, height_m = 100 }
position_m = [200, 0, -50]

[[mission.waypoints]]
position_m = [200, 300, -50]

[[mission.waypoints]]
position_m = [-200, 300, -50]
"#
    .to_string()
}
