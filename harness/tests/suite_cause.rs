//! The cause of a failure where people and CI read it: `skybench suite` over the
//! attribution scenes with the mission-following test FSW (straight along the
//! track): the table's cause column, the JUnit failure message and property,
//! the JSON summary and `index.html`.

use std::path::Path;
use std::process::Command;

use crate::common::{self, SKYBENCH, fsw_cmd};

#[test]
fn the_suite_table_junit_json_and_index_carry_the_cause() {
    let dir = common::temp_dir("cause", "suite");
    let scenes = Path::new(env!("CARGO_MANIFEST_DIR")).join("../tests/scenes/attribution");
    for name in ["pole-beside", "tower-ahead"] {
        std::fs::copy(
            scenes.join(format!("{name}.toml")),
            dir.join(format!("{name}.toml")),
        )
        .expect("copy scene");
    }
    let (junit, json, out) = (
        dir.join("junit.xml"),
        dir.join("summary.json"),
        dir.join("out"),
    );
    let run = Command::new(SKYBENCH)
        .arg("suite")
        .arg(&dir)
        .args(["--fsw", &fsw_cmd(), "-j", "2", "--junit"])
        .arg(&junit)
        .arg("--json")
        .arg(&json)
        .arg("--out")
        .arg(&out)
        .output()
        .expect("run skybench suite");
    let text = String::from_utf8_lossy(&run.stdout).into_owned();
    assert_eq!(run.status.code(), Some(1), "{text}");
    // The table: a cause column, one word per failed scene.
    let header = text
        .lines()
        .find(|l| l.starts_with("scene"))
        .expect("header");
    assert!(header.contains("cause"), "{text}");
    let row = |name: &str| {
        text.lines()
            .find(|l| l.contains(&format!("{name}.toml")) && l.contains("FAIL"))
            .unwrap_or_default()
            .to_string()
    };
    assert!(row("pole-beside").contains(" sensor "), "{text}");
    assert!(row("tower-ahead").contains(" fsw "), "{text}");
    assert!(
        text.contains("cause min_safety_time: sensor-limited (`pole`: never detectable"),
        "{text}"
    );
    // The totals split the failures, and the feasible runs' pass rate leaves the
    // sensor-limited one out.
    assert!(
        text.contains("0 passed, 2 failed (1 flight software, 1 sensor-limited)"),
        "{text}"
    );
    assert!(
        text.contains("feasible (all but the sensor-limited failures): 0 of 1 passed (0 %)"),
        "{text}"
    );
    // JUnit: the cause in the failure message and as a property.
    let xml = std::fs::read_to_string(&junit).expect("junit");
    let report = quick_junit::Report::deserialize_from_str(&xml).expect("JUnit parses");
    let cases = &report.test_suites.first().expect("suite").test_cases;
    let case = cases
        .iter()
        .find(|t| t.name.as_str() == "tower-ahead")
        .expect("tower case");
    match &case.status {
        quick_junit::TestCaseStatus::NonSuccess { message, .. } => {
            let m = message.as_ref().map(|m| m.as_str()).unwrap_or("");
            assert!(m.ends_with("[cause: fsw]"), "{m}");
        }
        other => panic!("tower-ahead is not a failure: {other:?}"),
    }
    assert!(
        case.properties
            .iter()
            .any(|p| p.name.as_str() == "cause" && p.value.as_str() == "fsw"),
        "{xml}"
    );
    // JSON: the attribution with its numbers.
    let summary: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(&json).expect("json")).expect("parses");
    assert_eq!(summary["failed_sensor_limited"], 1, "{summary}");
    assert_eq!(
        (
            summary["feasible"].as_u64(),
            summary["feasible_passed"].as_u64()
        ),
        (Some(1), Some(0)),
        "{summary}"
    );
    let scenes = summary["scenes"].as_array().expect("scenes");
    let tower = scenes
        .iter()
        .find(|s| s["name"] == "tower-ahead")
        .expect("tower scene");
    let crit = tower["verdict"]["criteria"]
        .as_array()
        .expect("criteria")
        .iter()
        .find(|c| c["name"] == "no_collision")
        .expect("no_collision");
    let a = &crit["attribution"];
    assert_eq!(a["cause"], "flight_software", "{a}");
    assert!(
        a["first_detectable"]["range_m"]
            .as_f64()
            .is_some_and(|r| r > 290.0),
        "{a}"
    );
    assert!(a["latest_feasible"]["t_s"].as_f64().is_some(), "{a}");
    // index.html: the cause column and the lines.
    let index = std::fs::read_to_string(out.join("index.html")).expect("index");
    assert!(index.contains("<th>cause</th>"), "{index}");
    assert!(
        index.contains("<li>cause no_collision: flight software (`tower`"),
        "{index}"
    );
}
