//! `skybench campaign` as a process: located errors and exit 2 for malformed campaigns,
//! expanded scenes that `scene check` accepts, and the partition/merge round trip whose
//! statistics equal the single-machine run's byte for byte.

use std::path::{Path, PathBuf};

use crate::common;

use common::{arg, fsw_cmd, skybench};

fn temp_dir(name: &str) -> PathBuf {
    common::temp_dir("campaign", name)
}

fn shipped(name: &str) -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("../campaigns")
        .join(name)
}

/// A small campaign the test flight software flies in seconds: a tower at two
/// distances beside or on the track (the on-track ones are hit: failures to count),
/// with a drawn reflectivity, two samples each.
const SMALL: &str = r#"
name = "small"
description = "tower beside or on the track"
seed = 5
samples = 2

[[param]]
name = "offset_m"
unit = "m"
values = [0, 60]

[[param]]
name = "range_m"
unit = "m"
values = [60, 90]

[[param]]
name = "rho"
uniform = [0.2, 0.8]
bins = 2

[set]
"obstacles.tower.position_m" = ["${range_m}", "${offset_m}", -40]
"obstacles.tower.reflectivity" = "${rho}"

[scene]
name = "small"
duration_s = 14
[scene.vehicle]
position_m = [0, 0, -50]
heading_deg = 0
[[scene.obstacles]]
name = "tower"
reflectivity = 0.3
cylinder = { radius_m = 5, height_m = 80 }
position_m = [80, 0, -40]
[[scene.mission.waypoints]]
position_m = [150, 0, -50]
[scene.expect]
no_collision = true
min_safety_time_s = 2
all_waypoints = false
"#;

#[test]
fn malformed_campaigns_get_a_located_error_and_exit_2() {
    let dir = temp_dir("bad");
    // Top-level keys first: TOML puts keys after `[[param]]` into the parameter.
    let scene = "[scene]\nname = \"b\"\nduration_s = 10\n\
                 [scene.vehicle]\nposition_m = [0, 0, -50]\nheading_deg = 0\n\
                 [[scene.obstacles]]\nname = \"pole\"\nreflectivity = 0.3\n\
                 cylinder = { radius_m = 1, height_m = 60 }\nposition_m = [50, 80, -30]\n\
                 [[scene.mission.waypoints]]\nposition_m = [100, 0, -50]\n";
    let campaign = |middle: &str| format!("name = \"x\"\n{middle}\n{scene}");
    let cases: [(&str, String, &str); 8] = [
        ("syntax", "name = \"x\n".into(), "syntax-bad.toml:1:"),
        (
            "unknown-key",
            campaign("colour = 1"),
            "unknown field `colour`",
        ),
        (
            "two-kinds",
            campaign("[[param]]\nname = \"a\"\nvalues = [1]\ngrid = [0, 1, 1]"),
            "exactly one of values, grid",
        ),
        (
            "bad-expr",
            campaign(
                "[set]\n\"sensor.rate_hz\" = \"${rate * }\"\n[[param]]\nname = \"rate\"\nvalues = [10]",
            ),
            "found the end",
        ),
        (
            "unknown-param",
            campaign("[set]\n\"sensor.rate_hz\" = \"${rat}\""),
            "unknown name `rat`",
        ),
        (
            "no-such-obstacle",
            campaign("[set]\n\"obstacles.tower.reflectivity\" = 0.5"),
            "no element named `tower` (names: pole)",
        ),
        (
            "scene-refuses",
            campaign(
                "[set]\n\"sensor.rate_hz\" = \"${r}\"\n[[param]]\nname = \"r\"\nvalues = [10, 500]",
            ),
            "the expanded scene does not check",
        ),
        (
            "grid-backwards",
            campaign("[[param]]\nname = \"a\"\ngrid = [5, 1, 1]"),
            "stop ≥ start",
        ),
    ];
    for (name, text, want) in cases {
        let file = dir.join(format!("{name}-bad.toml"));
        std::fs::write(&file, &text).expect("write");
        let (code, out) = skybench(&["campaign", "check", arg(&file)]);
        assert_eq!(code, 2, "{name}: {out}\n--- campaign:\n{text}");
        assert!(
            out.contains(want),
            "{name}: wanted {want:?} in:\n{out}\n--- campaign:\n{text}"
        );
        // Every error names the file with line and column.
        let located = format!("{name}-bad.toml:");
        assert!(out.contains(&located), "{name}: not located:\n{out}");
    }
    let (code, out) = skybench(&[
        "campaign",
        "run",
        arg(&dir.join("missing.toml")),
        "--out",
        arg(&dir.join("o")),
    ]);
    assert_eq!(code, 2, "{out}");
    assert!(out.contains("missing.toml"), "{out}");
}

#[test]
fn the_schema_is_json_and_names_every_part_of_the_file() {
    let (code, text) = skybench(&["campaign", "schema"]);
    assert_eq!(code, 0, "{text}");
    let schema: serde_json::Value = serde_json::from_str(&text).expect("schema is JSON");
    let props = &schema["properties"];
    for key in [
        "name",
        "base",
        "scene",
        "seed",
        "samples",
        "param",
        "constraints",
        "set",
        "plots",
        "expect",
    ] {
        assert!(props.get(key).is_some(), "{key} missing from {props}");
    }
}

#[test]
fn every_expanded_scene_of_the_shipped_campaigns_passes_scene_check() {
    let dir = temp_dir("expand");
    for name in ["wires.toml", "towers.toml", "wind.toml", "movers.toml"] {
        let out = dir.join(name.trim_end_matches(".toml"));
        let (code, text) = skybench(&[
            "campaign",
            "expand",
            arg(&shipped(name)),
            "--out",
            arg(&out),
        ]);
        assert_eq!(code, 0, "{name}: {text}");
        let mut scenes: Vec<PathBuf> = std::fs::read_dir(out.join("scenes"))
            .expect("scenes dir")
            .filter_map(|e| e.ok().map(|e| e.path()))
            .collect();
        scenes.sort();
        assert!(scenes.len() >= 20, "{name}: {} scenes", scenes.len());
        let mut args = vec!["scene".to_string(), "check".to_string()];
        args.extend(scenes.iter().map(|p| p.display().to_string()));
        let refs: Vec<&str> = args.iter().map(String::as_str).collect();
        let (code, text) = skybench(&refs);
        assert_eq!(code, 0, "{name}: {text}");
        assert_eq!(text.matches(": ok: ").count(), scenes.len(), "{text}");
        let manifest = std::fs::read_to_string(out.join("manifest.json")).expect("manifest");
        let m: serde_json::Value = serde_json::from_str(&manifest).expect("manifest json");
        assert_eq!(m["runs"].as_array().map(Vec::len), Some(scenes.len()));
    }
}

fn strip_volatile(v: &mut serde_json::Value) {
    // Evidence files carry their wall-clock creation time: their hashes differ between
    // two flights of the same runs; everything else must not.
    if let Some(runs) = v.get_mut("runs").and_then(|r| r.as_array_mut()) {
        for r in runs {
            if let Some(o) = r.as_object_mut() {
                o.remove("evidence_sha256");
            }
        }
    }
}

#[test]
fn three_partitions_merge_into_the_single_machine_statistics_byte_for_byte() {
    let dir = temp_dir("merge");
    let file = dir.join("small.toml");
    std::fs::write(&file, SMALL).expect("write");
    let fsw = fsw_cmd();
    let run = |out: &Path, part: Option<&str>| {
        let mut args = vec![
            "campaign",
            "run",
            arg(&file),
            "--out",
            arg(out),
            "--fsw",
            &fsw,
            "-j",
            "2",
            "--clock",
            "lockstep",
        ];
        if let Some(p) = part {
            args.extend(["--partition", p]);
        }
        skybench(&args)
    };
    let whole = dir.join("whole");
    let (code, text) = run(&whole, None);
    // Towers on the track are hit: the campaign has failures (exit 1), and says so.
    assert_eq!(code, 1, "{text}");
    assert!(text.contains("P(pass)"), "{text}");
    for f in [
        "stats.json",
        "stats.csv",
        "index.html",
        "campaign.json",
        "SHA256SUMS",
    ] {
        assert!(whole.join(f).is_file(), "{f} missing: {text}");
    }
    assert!(whole.join("plots/pass-rate-range_m.svg").is_file());
    assert!(whole.join("plots/heat-offset_m-range_m.svg").is_file());

    // `campaign report` re-renders a campaign from its campaign.json: the same reports
    // and the same SHA256SUMS, byte for byte, as the run wrote.
    let reports = [
        "stats.json",
        "stats.csv",
        "index.html",
        "campaign.json",
        "SHA256SUMS",
        "plots/pass-rate-range_m.svg",
    ];
    let before: Vec<Vec<u8>> = reports
        .iter()
        .map(|f| std::fs::read(whole.join(f)).expect("read"))
        .collect();
    let (code, text) = skybench(&["campaign", "report", arg(&whole)]);
    assert_eq!(code, 0, "{text}");
    for (f, b) in reports.iter().zip(&before) {
        let a = std::fs::read(whole.join(f)).expect("re-rendered");
        assert!(&a == b, "{f} differs after campaign report");
    }

    let parts: Vec<PathBuf> = (1..=3).map(|k| dir.join(format!("part{k}"))).collect();
    for (k, p) in parts.iter().enumerate() {
        let (code, text) = run(p, Some(&format!("{}/3", k + 1)));
        assert!(code == 0 || code == 1, "partition {}: {text}", k + 1);
    }
    let merged = dir.join("merged");
    // `skybench campaign merge SHARES… --out OUT`.
    let merge = |shares: &[&PathBuf], out: &Path| {
        let mut args = vec!["campaign", "merge"];
        args.extend(shares.iter().map(|p| arg(p)));
        args.extend(["--out", arg(out)]);
        skybench(&args)
    };
    let (code, text) = merge(&[&parts[0], &parts[1], &parts[2]], &merged);
    assert_eq!(code, 1, "{text}");
    for f in ["stats.json", "stats.csv"] {
        let a = std::fs::read(whole.join(f)).expect("whole");
        let b = std::fs::read(merged.join(f)).expect("merged");
        assert!(
            a == b,
            "{f} differs:\n{}\n---\n{}",
            String::from_utf8_lossy(&a),
            String::from_utf8_lossy(&b)
        );
    }
    let json = |d: &Path| -> serde_json::Value {
        let mut v = serde_json::from_slice(&std::fs::read(d.join("campaign.json")).expect("read"))
            .expect("parse");
        strip_volatile(&mut v);
        v
    };
    assert_eq!(json(&whole), json(&merged));
    // The merged directory is whole: every run's evidence is there and SHA256SUMS holds.
    let sums = std::fs::read_to_string(merged.join("SHA256SUMS")).expect("sums");
    for line in sums.lines() {
        let (sha, name) = line.split_once("  ").expect("sum line");
        let bytes = std::fs::read(merged.join(name)).expect(name);
        assert_eq!(
            skybench_harness::evidence::sha256_hex(&bytes),
            sha,
            "{name}"
        );
    }
    assert!(sums.contains("runs/small-0000.mcap"), "{sums}");

    // Refusals: OUT inside a share, a missing share, a share twice, another campaign.
    let inside = parts[0].join("merged");
    let (code, text) = merge(&[&parts[0], &parts[1], &parts[2]], &inside);
    assert_eq!(code, 2, "{text}");
    assert!(text.contains("inside") && !inside.exists(), "{text}");
    let (code, text) = merge(&[&parts[0], &parts[1]], &dir.join("m2"));
    assert_eq!(code, 2, "{text}");
    assert!(text.contains("3/3 missing"), "{text}");
    let (code, text) = merge(
        &[&parts[0], &parts[0], &parts[1], &parts[2]],
        &dir.join("m3"),
    );
    assert_eq!(code, 2, "{text}");
    assert!(text.contains("given twice"), "{text}");
    let results = parts[2].join("campaign.json");
    let edited = std::fs::read_to_string(&results).expect("read").replacen(
        "\"campaign_sha256\": \"",
        "\"campaign_sha256\": \"0",
        1,
    );
    std::fs::write(&results, edited).expect("write");
    let (code, text) = merge(&[&parts[0], &parts[1], &parts[2]], &dir.join("m4"));
    assert_eq!(code, 2, "{text}");
    assert!(text.contains("not the same campaign"), "{text}");
}
