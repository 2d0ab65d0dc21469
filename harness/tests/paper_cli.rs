//! `skybench paper` end to end: every file is written and readable, the
//! summary holds the paper's TAB. 2 rows, the A* path and cost, and the
//! FIG. 14/15 decisions; a bad output directory exits 2 naming it.

use std::path::{Path, PathBuf};
use std::process::Command;

const FIGURES: [(&str, &str); 5] = [
    ("fig05-06-turn", "FIG. 5/6"),
    ("fig08-occupancy-maps", "FIG. 8"),
    ("fig11-12-astar", "FIG. 11/12"),
    ("fig14-bezier-short", "FIG. 14"),
    ("fig15-bezier-long", "FIG. 15"),
];

fn temp_dir(tag: &str) -> PathBuf {
    let dir = std::env::temp_dir().join(format!("skybench-paper-{tag}-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    dir
}

fn run_paper(out: &Path) -> std::process::Output {
    Command::new(env!("CARGO_BIN_EXE_skybench"))
        .arg("paper")
        .arg("--out")
        .arg(out)
        .output()
        .expect("skybench runs")
}

#[test]
fn writes_every_file_with_the_papers_results() {
    let out = temp_dir("all");
    let o = run_paper(&out);
    let stdout = String::from_utf8_lossy(&o.stdout);
    assert!(
        o.status.success(),
        "exit {:?}\nstdout:\n{stdout}\nstderr:\n{}",
        o.status,
        String::from_utf8_lossy(&o.stderr)
    );
    for (stem, title) in FIGURES {
        let svg_path = out.join(format!("{stem}.svg"));
        let svg = std::fs::read_to_string(&svg_path).expect("svg readable");
        assert!(svg.trim_start().starts_with("<svg") || svg.trim_start().starts_with("<?xml"));
        assert!(
            svg.trim_end().ends_with("</svg>"),
            "{stem}.svg is not closed"
        );
        assert!(svg.contains(title), "{stem}.svg lacks its title {title}");
        let png_path = out.join(format!("{stem}.png"));
        let img = image::open(&png_path).expect("png decodes");
        assert!(
            img.width() >= 800 && img.height() >= 500,
            "{stem}.png is tiny"
        );
        // A picture, not a blank page: more than one colour.
        let rgb = img.to_rgb8();
        let first = rgb.get_pixel(0, 0);
        assert!(rgb.pixels().any(|p| p != first), "{stem}.png is blank");
    }
    let summary = std::fs::read_to_string(out.join("summary.txt")).expect("summary.txt");
    assert!(stdout.contains(&summary), "the command prints the summary");
    assert!(
        stdout.contains(&out.display().to_string()),
        "and where the files are"
    );

    // TAB. 2 exactly, on our side of the table (left of the bar).
    let tab2 = [
        "   15    74    14    60    S",
        "   14    80    10    70    S",
        "    9    80    10    70    S",
        "   13    94    14    80    S",
        "    3    94    14    80    S",
        "    7   100    10    90    S",
        "    2   100    10    90    S",
        "    1   114    14   100    S",
    ];
    let section = summary
        .split("TAB. 2 — ")
        .nth(1)
        .and_then(|s| s.split("TAB. 3 — ").next())
        .expect("TAB. 2 section");
    let ours: Vec<&str> = section
        .lines()
        .filter_map(|l| l.strip_prefix("  ").and_then(|l| l.split("   |").next()))
        .filter(|l| l.trim_start().starts_with(char::is_numeric))
        .collect();
    assert_eq!(ours, tab2, "TAB. 2 rows in the paper's order");
    assert!(summary.contains("path: S–15–16–23–30–36"));
    assert!(summary.contains("cost: 62"));
    // Node 30 corrected and flagged.
    assert!(summary.contains("   30    62    52    10   23   |"));
    assert!(summary.contains("misprint"));
    assert!(summary.contains("FIG. 14 decision: two sections"));
    assert!(summary.contains("FIG. 15 decision: whole section"));

    let json: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("summary.json")).expect("json"))
            .expect("summary.json parses");
    assert_eq!(json["astar"]["cost"], 62);
    assert_eq!(json["bezier"][0]["choice"], "two sections");
    assert_eq!(json["bezier"][1]["choice"], "whole section");
    let whole_short = json["bezier"][0]["whole"]["safety_time_s"]
        .as_f64()
        .expect("t");
    let whole_long = json["bezier"][1]["whole"]["safety_time_s"]
        .as_f64()
        .expect("t");
    assert!(
        whole_short < 2.0 && whole_long >= 2.0,
        "{whole_short} {whole_long}"
    );
    let radius = json["turn"]["radius_model_m"].as_f64().expect("radius");
    assert!((radius - 48.63).abs() < 0.01, "V/ω = {radius}");
    assert!(json["turn"]["returns"].as_u64().expect("returns") > 0);
    // Chessboard ≤ Euclidean ≤ city-block distances: the areas within d order the other way.
    let areas: Vec<f64> = (0..3)
        .map(|i| {
            json["maps"]["metrics"][i]["area_within_m2"]
                .as_f64()
                .expect("area")
        })
        .collect();
    assert!(areas[0] > areas[2] && areas[2] > areas[1], "{areas:?}");
    let _ = std::fs::remove_dir_all(&out);
}

#[test]
fn output_is_deterministic() {
    let a = temp_dir("det-a");
    let b = temp_dir("det-b");
    assert!(run_paper(&a).status.success());
    assert!(run_paper(&b).status.success());
    let read = |d: &Path, f: &str| std::fs::read(d.join(f)).expect("file");
    for f in [
        "summary.json",
        "fig05-06-turn.png",
        "fig08-occupancy-maps.svg",
    ] {
        assert!(read(&a, f) == read(&b, f), "{f} differs between runs");
    }
    let _ = std::fs::remove_dir_all(&a);
    let _ = std::fs::remove_dir_all(&b);
}

#[test]
fn unwritable_out_dir_exits_2_with_the_path() {
    // A regular file where the directory should be cannot be created.
    let base = temp_dir("bad");
    std::fs::create_dir_all(&base).expect("base");
    let blocker = base.join("not-a-dir");
    std::fs::write(&blocker, b"x").expect("blocker");
    let out = blocker.join("out");
    let o = run_paper(&out);
    assert_eq!(o.status.code(), Some(2));
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(err.contains(&out.display().to_string()), "stderr: {err}");
    let _ = std::fs::remove_dir_all(&base);
}
