//! `skybench suite` as a process: exit codes (0 all pass, 1 a failure, 2 could not run),
//! JUnit XML that parses and counts what ran, partitions that cover every scene once.

use std::path::{Path, PathBuf};
use std::process::Command;

use crate::common;

use common::{SKYBENCH, fsw_cmd};

fn temp_dir(name: &str) -> PathBuf {
    common::temp_dir("suite", name)
}

pub(crate) const PASSING: &str = r#"
name = "short-pass"
seed = 1
duration_s = 20
[vehicle]
position_m = [0, 0, -50]
heading_deg = 0
[[mission.waypoints]]
position_m = [120, 0, -50]
[expect]
no_collision = true
min_safety_time_s = 2
all_waypoints = true
"#;

/// The mission runs straight through a tower: the autopilot hits it.
pub(crate) const FAILING: &str = r#"
name = "tower-hit"
seed = 2
duration_s = 20
[vehicle]
position_m = [0, 0, -50]
heading_deg = 0
[[obstacles]]
name = "tower"
reflectivity = 0.3
cylinder = { radius_m = 5, height_m = 80 }
position_m = [80, 0, -40]
[[mission.waypoints]]
position_m = [160, 0, -50]
"#;

fn suite(args: &[&str]) -> (i32, String) {
    let out = Command::new(SKYBENCH)
        .arg("suite")
        .args(args)
        .output()
        .expect("run skybench suite");
    (
        out.status.code().unwrap_or(-1),
        String::from_utf8_lossy(&out.stdout).into_owned() + &String::from_utf8_lossy(&out.stderr),
    )
}

#[test]
fn passing_failing_and_unloadable_scenes_give_0_1_2_and_junit_counts_them() {
    let dir = temp_dir("codes");
    let pass = dir.join("a-pass.toml");
    std::fs::write(&pass, PASSING).expect("write");
    let fsw = fsw_cmd();

    let (code, text) = suite(&[pass.to_str().unwrap_or(""), "--fsw", &fsw, "-j", "1"]);
    assert_eq!(code, 0, "{text}");
    assert!(text.contains("PASS"), "{text}");

    let fail = dir.join("b-fail.toml");
    std::fs::write(&fail, FAILING).expect("write");
    let junit = dir.join("junit.xml");
    let json = dir.join("summary.json");
    let (code, text) = suite(&[
        dir.to_str().unwrap_or(""),
        "--fsw",
        &fsw,
        "--junit",
        junit.to_str().unwrap_or(""),
        "--json",
        json.to_str().unwrap_or(""),
    ]);
    assert_eq!(code, 1, "{text}");
    assert!(text.contains("no_collision"), "{text}");

    // A skipped open-loop scene (manoeuvre) is counted as skipped, not failed.
    std::fs::copy(
        Path::new(env!("CARGO_MANIFEST_DIR")).join("../scenes/paper/fig05-turn.toml"),
        dir.join("c-turn.toml"),
    )
    .expect("copy fig05");
    let (code, text) = suite(&[
        dir.to_str().unwrap_or(""),
        "--fsw",
        &fsw,
        "--junit",
        junit.to_str().unwrap_or(""),
        "--json",
        json.to_str().unwrap_or(""),
    ]);
    assert_eq!(code, 1, "{text}");
    let xml = std::fs::read_to_string(&junit).expect("junit written");
    let report = quick_junit::Report::deserialize_from_str(&xml).expect("JUnit parses");
    assert_eq!(report.tests, 3, "{xml}");
    assert_eq!(report.failures, 1, "{xml}");
    assert_eq!(report.errors, 0, "{xml}");
    let suite0 = report.test_suites.first().expect("one testsuite");
    assert_eq!(suite0.skipped, 1, "{xml}");
    let failed = suite0
        .test_cases
        .iter()
        .find(|t| t.name.as_str() == "b-fail")
        .expect("b-fail case");
    match &failed.status {
        quick_junit::TestCaseStatus::NonSuccess { message, .. } => {
            let m = message.as_ref().map(|m| m.as_str()).unwrap_or("");
            assert!(m.contains("no_collision"), "{m}");
        }
        other => panic!("b-fail is not a failure: {other:?}"),
    }
    let summary: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(&json).expect("json")).expect("json parses");
    assert_eq!(summary["passed"], 1);
    assert_eq!(summary["failed"], 1);
    assert_eq!(summary["skipped"], 1);
    assert_eq!(summary["exit_code"], 1);

    // An unloadable scene: could not run.
    std::fs::write(
        dir.join("d-broken.toml"),
        "name = \"broken\"\nduration_s = \"x\"\n",
    )
    .expect("write");
    let (code, text) = suite(&[dir.to_str().unwrap_or(""), "--fsw", &fsw]);
    assert_eq!(code, 2, "{text}");
    assert!(text.contains("d-broken"), "{text}");
}

#[test]
fn partitions_cover_every_scene_exactly_once() {
    let scenes = Path::new(env!("CARGO_MANIFEST_DIR")).join("../scenes");
    let list = |extra: &[&str]| -> Vec<String> {
        let (code, text) = suite(&[&[scenes.to_str().unwrap_or(""), "--list"], extra].concat());
        assert_eq!(code, 0, "{text}");
        text.lines()
            .map(str::to_string)
            .filter(|l| l.ends_with(".toml"))
            .collect()
    };
    let all = list(&[]);
    assert!(all.len() >= 3, "{all:?}");
    let mut sorted = all.clone();
    sorted.sort();
    assert_eq!(all, sorted, "discovery is sorted");
    for n in [1usize, 2, 3, 5] {
        let mut seen: Vec<String> = Vec::new();
        for k in 1..=n {
            let p = format!("{k}/{n}");
            let part = list(&["--partition", &p]);
            // Scene i goes to partition i mod n + 1.
            let expect: Vec<String> = all
                .iter()
                .enumerate()
                .filter(|(i, _)| i % n + 1 == k)
                .map(|(_, s)| s.clone())
                .collect();
            assert_eq!(part, expect, "partition {p}");
            seen.extend(part);
        }
        seen.sort();
        assert_eq!(seen, sorted, "partitions of {n} cover every scene once");
    }
    let (code, _) = suite(&[
        scenes.to_str().unwrap_or(""),
        "--list",
        "--partition",
        "3/2",
    ]);
    assert_eq!(code, 2);
}

/// `--out DIR` leaves what a CI artifact needs: the evidence per scene, the report
/// pictures beside it, and an `index.html` with the table and the pictures.
#[test]
fn out_dir_holds_evidence_pictures_and_an_index() {
    let dir = temp_dir("out");
    std::fs::write(dir.join("a-pass.toml"), PASSING).expect("write");
    std::fs::write(dir.join("b-fail.toml"), FAILING).expect("write");
    let faulted = PASSING.replace("short-pass", "faulted")
        + "[faults]\npreset = \"default-mix\"\n[faults.sensor]\ndropout_probability = 0.2\n";
    std::fs::write(dir.join("c-faults.toml"), faulted).expect("write");
    let out = dir.join("artifacts");
    let junit = dir.join("junit.xml");
    let (code, text) = suite(&[
        dir.to_str().unwrap_or(""),
        "--fsw",
        &fsw_cmd(),
        "--out",
        out.to_str().unwrap_or(""),
        "--junit",
        junit.to_str().unwrap_or(""),
    ]);
    assert_eq!(code, 1, "{text}");
    for scene in ["a-pass", "b-fail"] {
        assert!(
            out.join(format!("{scene}.mcap")).is_file(),
            "{scene} evidence"
        );
        for pic in ["top", "clearance", "safety-time", "ranges"] {
            for ext in ["svg", "png"] {
                let f = out.join(scene).join(format!("{pic}.{ext}"));
                assert!(f.is_file(), "{}", f.display());
            }
        }
    }
    let index = std::fs::read_to_string(out.join("index.html")).expect("index written");
    assert!(index.contains("2 passed, 1 failed"), "{index}");
    // The faulted scene: its faults in the table, their timeline among its pictures,
    // and in JUnit as properties.
    assert!(index.contains("preset default-mix"), "{index}");
    assert!(
        index.contains("<img src=\"c-faults/faults.svg\""),
        "{index}"
    );
    let xml = std::fs::read_to_string(&junit).expect("junit");
    let report = quick_junit::Report::deserialize_from_str(&xml).expect("JUnit parses");
    let case = report
        .test_suites
        .iter()
        .flat_map(|s| s.test_cases.iter())
        .find(|t| t.name.as_str() == "c-faults")
        .expect("c-faults case");
    let prop = |name: &str| {
        case.properties
            .iter()
            .find(|p| p.name.as_str() == name)
            .map(|p| p.value.as_str().to_string())
    };
    assert!(
        prop("faults").is_some_and(|f| f.contains("sensor")),
        "{xml}"
    );
    assert!(
        prop("faults_injected").is_some_and(|n| n.parse::<usize>().is_ok_and(|n| n > 0)),
        "{xml}"
    );
    assert!(index.contains("<img src=\"a-pass/top.svg\""), "{index}");
    assert!(
        index.contains("<img src=\"b-fail/clearance.svg\""),
        "{index}"
    );
    assert!(index.contains("class=\"FAIL\">FAIL"), "{index}");
    assert!(index.contains("href=\"b-fail.mcap\""), "{index}");
    assert!(text.contains("index.html"), "{text}");
    // SHA256SUMS covers every file written, in `sha256sum -c` format.
    let sums = std::fs::read_to_string(out.join("SHA256SUMS")).expect("checksums");
    for name in [
        "index.html",
        "a-pass.mcap",
        "b-fail/top.svg",
        "c-faults/faults.png",
    ] {
        let line = sums
            .lines()
            .find(|l| l.ends_with(&format!("  {name}")))
            .unwrap_or_else(|| panic!("{name} not in SHA256SUMS:\n{sums}"));
        let bytes = std::fs::read(out.join(name)).expect("file");
        let hex = skybench_harness::evidence::sha256_hex(&bytes);
        assert_eq!(line, format!("{hex}  {name}"));
    }
}

/// `--repeat N` runs every scene N times in lockstep: a deterministic FSW passes, one
/// that reads the wall clock fails as not reproducible, with the time of divergence.
#[test]
fn repeat_finds_a_flight_software_that_does_not_repeat() {
    let dir = temp_dir("repeat");
    let scene = dir.join("a-pass.toml");
    std::fs::write(&scene, PASSING).expect("write");
    let scene = scene.to_str().unwrap_or("");
    let fsw_cmd_owned = fsw_cmd();
    let (code, text) = suite(&[scene, "--fsw", &fsw_cmd_owned, "--repeat", "3"]);
    assert_eq!(code, 0, "{text}");
    let wall_clock = fsw_cmd().replace("follow-mission", "wall-clock --t1 1 --t2 30");
    let (code, text) = suite(&[scene, "--fsw", &wall_clock, "--repeat", "2"]);
    assert_eq!(code, 1, "{text}");
    assert!(
        text.contains("not reproducible: run 2 diverges from run 1 at t = "),
        "{text}"
    );
    for bad in [
        &["--repeat", "0"][..],
        &["--repeat", "2", "--clock", "realtime"],
    ] {
        let mut args = vec![scene, "--fsw", &fsw_cmd_owned];
        args.extend_from_slice(bad);
        let (code, text) = suite(&args);
        assert_eq!(code, 2, "{bad:?}: {text}");
        assert!(text.contains("--repeat"), "{bad:?}: {text}");
    }
}

/// `--seeds LIST` runs every scene once per seed in place of its own: one result, one
/// evidence file per seed, each recording the seed flown, and different noise draws.
#[test]
fn seeds_run_every_scene_once_per_seed() {
    let dir = temp_dir("seeds");
    let scene = dir.join("tower.toml");
    std::fs::write(&scene, FAILING).expect("write");
    let out = dir.join("artifacts");
    let json = dir.join("summary.json");
    let (code, text) = suite(&[
        scene.to_str().unwrap_or(""),
        "--fsw",
        &fsw_cmd(),
        "--seeds",
        "3,5",
        "--out",
        out.to_str().unwrap_or(""),
        "--json",
        json.to_str().unwrap_or(""),
    ]);
    assert_eq!(code, 1, "the tower is hit on every seed: {text}");
    assert!(text.contains("× 2 seeds"), "{text}");
    let summary: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(&json).expect("json")).expect("parses");
    let results = summary["scenes"].as_array().expect("scenes");
    let names: Vec<(&str, u64)> = results
        .iter()
        .map(|r| {
            (
                r["name"].as_str().unwrap_or(""),
                r["seed"].as_u64().unwrap_or(0),
            )
        })
        .collect();
    assert_eq!(names, [("tower-seed3", 3), ("tower-seed5", 5)], "{summary}");
    let mut frames = Vec::new();
    for seed in [3u64, 5] {
        let ev =
            skybench_harness::evidence::read_evidence(out.join(format!("tower-seed{seed}.mcap")))
                .expect("evidence reads");
        let run = ev.run.expect("run metadata");
        assert_eq!(run.seed, seed);
        assert_eq!(
            run.extra.get("seed_override").map(String::as_str),
            Some(seed.to_string().as_str())
        );
        assert!(!ev.frames.is_empty(), "seed {seed}: no frames");
        frames.push(format!("{:?}", ev.frames));
    }
    // The range noise is drawn from the seed: two seeds, two different frame streams.
    assert_ne!(frames[0], frames[1]);
    for bad in ["5-3", "x", "1-5000"] {
        let (code, text) = suite(&[
            scene.to_str().unwrap_or(""),
            "--fsw",
            &fsw_cmd(),
            "--seeds",
            bad,
        ]);
        assert_eq!(code, 2, "{bad}: {text}");
        assert!(text.contains("--seeds"), "{bad}: {text}");
    }
}
