//! Every kind of malformed scene is refused with its `file:line:col` and a message
//! saying what was expected.

use std::path::{Path, PathBuf};

use skybench::scene::{SceneError, load_file, load_str};

/// A valid scene, six lines long; cases append to it or replace parts.
const BASE: &str = "name = \"t\"
duration_s = 60
[vehicle]
position_m = [0, 0, -50]
[[mission.waypoints]]
position_m = [500, 0, -50]
";

fn data_dir() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/data")
}

/// Loads `text`, expects an error at `line:col` whose message contains `fragment`.
#[track_caller]
fn expect_err(text: &str, line: usize, col: usize, fragment: &str) {
    let e = match load_str(text, "t.toml", &data_dir()) {
        Ok(s) => panic!("scene loaded but should not have: {}", s.name),
        Err(e) => e,
    };
    let shown = e.to_string();
    assert_eq!(
        e.location(),
        Some((line, col)),
        "wrong location in:\n{shown}"
    );
    assert!(
        e.message().contains(fragment),
        "message lacks `{fragment}`:\n{shown}"
    );
    assert!(
        shown.starts_with(&format!("t.toml:{line}:{col}: ")),
        "display: {shown}"
    );
}

fn with(extra: &str) -> String {
    format!("{BASE}{extra}")
}

#[test]
fn base_scene_is_valid() {
    let s = load_str(BASE, "t.toml", &data_dir()).unwrap();
    assert_eq!(s.mission.waypoints.len(), 1);
    assert!((s.vehicle.airspeed_mps - 55.0 / 3.6).abs() < 1e-12);
    assert!((s.vehicle.max_turn_rate_rps - 18f64.to_radians()).abs() < 1e-12);
    assert_eq!(s.sensor.sub_rays, 37);
    assert_eq!(s.mission.waypoints[0].acceptance_radius_m, 15.0);
}

#[test]
fn syntax_error() {
    expect_err(
        &with("[[obstacles]\nname = \"a\"\n"),
        7,
        13,
        "unclosed array table, expected `]`",
    );
}

#[test]
fn syntax_error_unterminated_string() {
    expect_err(
        "name = \"t\nduration_s = 60\n",
        1,
        10,
        "invalid basic string",
    );
}

#[test]
fn wrong_type() {
    let text = BASE.replace("duration_s = 60", "duration_s = \"long\"");
    expect_err(&text, 2, 14, "invalid type: string \"long\", expected f64");
}

#[test]
fn wrong_array_length() {
    let text = BASE.replace("position_m = [0, 0, -50]", "position_m = [0, 0]");
    expect_err(&text, 4, 14, "expected an array of length 3");
}

#[test]
fn unknown_key_at_top() {
    expect_err(&with("colour = \"red\"\n"), 7, 1, "unknown field `colour`");
}

#[test]
fn unknown_key_in_vehicle() {
    let text = BASE.replace(
        "position_m = [0, 0, -50]\n",
        "position_m = [0, 0, -50]\nspeed = 3\n",
    );
    expect_err(
        &text,
        5,
        1,
        "unknown field `speed`, expected one of `position_m`",
    );
}

#[test]
fn unknown_key_in_obstacle() {
    let text = with("[[obstacles]]\nname = \"a\"\nsphere = { radius_m = 1 }\nradius = 3\n");
    expect_err(&text, 10, 1, "unknown field `radius`");
}

#[test]
fn unknown_key_in_shape_table() {
    let text = with("[[obstacles]]\nname = \"a\"\nsphere = { radius = 1 }\n");
    expect_err(&text, 9, 12, "unknown field `radius`, expected `radius_m`");
}

#[test]
fn unknown_enum_value() {
    expect_err(
        &with("[sensor.noise]\nmodel = \"pink\"\n"),
        8,
        9,
        "unknown variant `pink`",
    );
}

#[test]
fn missing_required_key() {
    let text = "name = \"t\"\nduration_s = 60\n[vehicle]\nheading_deg = 90\n";
    expect_err(text, 3, 1, "missing field `position_m`");
}

#[test]
fn missing_required_key_in_shape() {
    let text = with("[[obstacles]]\nname = \"a\"\ncylinder = { radius_m = 1 }\n");
    expect_err(&text, 9, 12, "missing field `height_m`");
}

#[test]
fn two_shapes_in_one_obstacle() {
    let text = with(
        "[[obstacles]]\nname = \"a\"\nbox = { size_m = [1, 1, 1] }\nsphere = { radius_m = 1 }\n",
    );
    expect_err(&text, 10, 10, "exactly one shape");
}

#[test]
fn no_shape() {
    let text = with("[[obstacles]]\nname = \"a\"\nreflectivity = 0.2\n");
    expect_err(&text, 7, 1, "found none");
}

#[test]
fn negative_radius() {
    let text = with("[[obstacles]]\nname = \"a\"\ncylinder = { radius_m = -5, height_m = 80 }\n");
    expect_err(&text, 9, 25, "cylinder.radius_m must be > 0, got -5");
}

#[test]
fn negative_box_size() {
    let text = with("[[obstacles]]\nname = \"a\"\nbox = { size_m = [1, -2, 1] }\n");
    expect_err(&text, 9, 18, "box.size_m[1] must be > 0");
}

#[test]
fn nan_position() {
    let text = with(
        "[[obstacles]]\nname = \"a\"\nsphere = { radius_m = 1 }\nposition_m = [nan, 0, -50]\n",
    );
    expect_err(
        &text,
        10,
        14,
        "position_m[0] must be a finite number, got NaN",
    );
}

#[test]
fn infinite_duration() {
    let text = BASE.replace("duration_s = 60", "duration_s = inf");
    expect_err(&text, 2, 14, "finite");
}

#[test]
fn reflectivity_out_of_range() {
    let text = with("[[obstacles]]\nname = \"a\"\nreflectivity = 1.5\nsphere = { radius_m = 1 }\n");
    expect_err(&text, 9, 16, "reflectivity must be within 0–1");
}

#[test]
fn sensor_rate_500_hz() {
    expect_err(
        &with("[sensor]\nrate_hz = 500\n"),
        8,
        11,
        "sensor.rate_hz must be within 10–200",
    );
}

#[test]
fn sensor_rate_the_line_cannot_carry() {
    // 200 Hz of 15-byte frames is 30 000 bit/s at 10 bits per byte: not on 9600 baud.
    let text = with("[sensor]\nrate_hz = 200\n");
    expect_err(&text, 8, 11, "9600");
    let e = load_str(&text, "t.toml", &data_dir())
        .unwrap_err()
        .message();
    assert!(
        e.contains("30000") || e.contains("30 000") || e.contains("30,000"),
        "{e}"
    );
    // The same rate on a line fast enough loads.
    let fast = with("[sensor]\nrate_hz = 200\n[sensor.line]\nbaud = 115200\n");
    assert_eq!(
        load_str(&fast, "t.toml", &data_dir())
            .unwrap()
            .sensor
            .line
            .baud,
        115200
    );
}

#[test]
fn zero_sub_rays() {
    expect_err(
        &with("[sensor]\nsub_rays = 0\n"),
        8,
        12,
        "sensor.sub_rays must be ≥ 1",
    );
}

#[test]
fn duplicate_names() {
    let ob = "[[obstacles]]\nname = \"a\"\nsphere = { radius_m = 1 }\n";
    expect_err(
        &with(&format!("{ob}{ob}")),
        11,
        8,
        "duplicate obstacle name `a` (first used on line 8)",
    );
}

#[test]
fn missing_mesh_file() {
    let text = with("[[obstacles]]\nname = \"m\"\nmesh = { file = \"nope.obj\" }\n");
    let tried = data_dir().join("nope.obj").display().to_string();
    expect_err(&text, 9, 17, &format!("file not found: tried {tried}"));
}

#[test]
fn broken_mesh() {
    let text = with("[[obstacles]]\nname = \"m\"\nmesh = { file = \"nan.obj\" }\n");
    expect_err(&text, 9, 17, "bad mesh");
    let text = with("[[obstacles]]\nname = \"m\"\nmesh = { file = \"degenerate.obj\" }\n");
    expect_err(&text, 9, 17, "no usable triangles");
}

#[test]
fn bad_mesh_scale() {
    let text =
        with("[[obstacles]]\nname = \"m\"\nmesh = { file = \"cube.obj\", scale = [1, 0, 1] }\n");
    expect_err(&text, 9, 37, "mesh.scale must be finite and > 0");
    let text =
        with("[[obstacles]]\nname = \"m\"\nmesh = { file = \"cube.obj\", scale = \"big\" }\n");
    expect_err(&text, 9, 37, "a number or an array [x, y, z]");
}

#[test]
fn climb_limits_reversed() {
    let text = BASE.replace(
        "position_m = [0, 0, -50]\n",
        "position_m = [0, 0, -50]\nclimb_limits_deg = [10, -10]\n",
    );
    expect_err(&text, 5, 20, "min ≤ max");
}

#[test]
fn airspeed_outside_its_range() {
    let text = BASE.replace(
        "position_m = [0, 0, -50]\n",
        "position_m = [0, 0, -50]\nairspeed_mps = 40\n",
    );
    expect_err(&text, 5, 16, "outside vehicle.airspeed_range_mps [10, 25]");
}

#[test]
fn wire_of_zero_length() {
    let text =
        with("[[obstacles]]\nname = \"w\"\nwire = { from_m = [0, 0, -40], to_m = [0, 0, -40] }\n");
    expect_err(&text, 9, 39, "zero length");
}

#[test]
fn empty_mission_without_manoeuvre() {
    let text = "name = \"t\"\nduration_s = 60\n[vehicle]\nposition_m = [0, 0, -50]\n";
    expect_err(text, 1, 1, "add [[mission.waypoints]] or a [manoeuvre]");
}

#[test]
fn non_positive_duration() {
    let text = BASE.replace("duration_s = 60", "duration_s = 0");
    expect_err(&text, 2, 14, "duration_s must be > 0");
}

#[test]
fn manoeuvre_beyond_turn_limit() {
    expect_err(
        &with("[manoeuvre]\nturn_rate_dps = 30\nduration_s = 5\n"),
        8,
        17,
        "exceeds the vehicle's max_turn_rate_dps 18",
    );
}

#[test]
fn motion_with_position_conflicts() {
    let text = with(
        "[[obstacles]]\nname = \"b\"\nsphere = { radius_m = 1 }\nposition_m = [0, 0, -50]\n\
         motion = { waypoints_m = [[0, 0, -50], [0, 10, -50]], speed_mps = 3 }\n",
    );
    expect_err(&text, 10, 14, "conflicts with motion");
}

#[test]
fn terrain_needs_one_source() {
    expect_err(
        &with("[terrain]\nsize_m = [100, 100]\n"),
        7,
        1,
        "exactly one of `heights_m`, `ridge`, `file`",
    );
}

#[test]
fn ragged_terrain_rows() {
    let text = with("[terrain]\nsize_m = [100, 100]\nheights_m = [[0, 1], [2]]\n");
    expect_err(&text, 9, 13, "row 1 has 1 heights");
}

#[test]
fn snippet_quotes_the_line_with_a_caret() {
    let e = load_str(&with("[sensor]\nrate_hz = 500\n"), "t.toml", &data_dir()).unwrap_err();
    let shown = e.to_string();
    assert!(
        shown.contains("8 | rate_hz = 500\n  |           ^^^"),
        "{shown}"
    );
}

#[test]
fn unreadable_file_names_the_path() {
    let p = data_dir().join("no-such-scene.toml");
    let e = load_file(&p).unwrap_err();
    assert!(matches!(e, SceneError::Read { .. }));
    assert!(e.to_string().contains("no-such-scene.toml"), "{e}");
}

#[test]
fn load_file_uses_the_file_name_in_errors() {
    let dir = std::env::temp_dir().join(format!("skybench-scene-err-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let p = dir.join("bad.toml");
    std::fs::write(&p, with("[sensor]\nrate_hz = 500\n")).unwrap();
    let e = load_file(&p).unwrap_err().to_string();
    assert!(e.starts_with(&format!("{}:8:11: ", p.display())), "{e}");
    std::fs::remove_dir_all(&dir).ok();
}
