//! `saa path` end to end: output, exit codes, error positions.

use std::process::Command;

fn saa(args: &[&str]) -> (i32, String, String) {
    let out = Command::new(env!("CARGO_BIN_EXE_saa"))
        .args(args)
        .output()
        .expect("run saa");
    (
        out.status.code().unwrap_or(-1),
        String::from_utf8_lossy(&out.stdout).into_owned(),
        String::from_utf8_lossy(&out.stderr).into_owned(),
    )
}

fn data(name: &str) -> String {
    format!("{}/tests/data/{name}", env!("CARGO_MANIFEST_DIR"))
}

fn temp_grid(name: &str, text: &str) -> String {
    let dir = std::env::temp_dir().join(format!("saa-path-cli-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let p = dir.join(name);
    std::fs::write(&p, text).unwrap();
    p.to_string_lossy().into_owned()
}

#[test]
fn json_output_for_the_paper_example() {
    let (code, out, err) = saa(&["path", &data("paper_astar.txt"), "--json"]);
    assert_eq!(code, 0, "stderr: {err}");
    let v: serde_json::Value = serde_json::from_str(&out).unwrap();
    assert_eq!(v["path"], serde_json::json!([8, 15, 16, 23, 30, 36]));
    assert_eq!(
        v["cells"],
        serde_json::json!([[2, 2], [3, 3], [3, 4], [4, 5], [5, 6], [6, 6]])
    );
    assert_eq!(v["cost"], 62);
    assert_eq!(v["expanded"], 7);
    assert_eq!(v["trace"], serde_json::json!([]));
    let keys: Vec<&String> = v.as_object().unwrap().keys().collect();
    assert_eq!(keys.len(), 5);
}

#[test]
fn json_trace_holds_tab2() {
    let (code, out, _) = saa(&["path", &data("paper_astar.txt"), "--json", "--trace"]);
    assert_eq!(code, 0);
    let v: serde_json::Value = serde_json::from_str(&out).unwrap();
    let open: Vec<u64> = v["trace"][0]["open"]
        .as_array()
        .unwrap()
        .iter()
        .map(|n| n["node"].as_u64().unwrap())
        .collect();
    assert_eq!(open, vec![15, 14, 9, 13, 3, 7, 2, 1]);
    assert_eq!(v["trace"][0]["open"][0]["parent"], 8);
}

#[test]
fn text_trace_has_paper_tables() {
    let (code, out, _) = saa(&["path", &data("paper_astar.txt"), "--trace"]);
    assert_eq!(code, 0);
    let squash = |s: &str| s.split_whitespace().collect::<Vec<_>>().join(" ");
    let flat = squash(&out);
    assert!(
        flat.contains(
            "Nodes f(v) g(v) h(v) P 15 74 14 60 S 14 80 10 70 S 9 80 10 70 S 13 94 14 80 S"
        ),
        "{out}"
    );
    assert!(flat.contains("30 62 52 10 23 G 62 62 0 30"), "{out}");
    assert!(flat.contains("path: S – 15 – 16 – 23 – 30 – G"), "{out}");
    assert!(flat.contains("cost: 62"));
}

#[test]
fn heuristic_and_costs_flags() {
    let (code, out, _) = saa(&[
        "path",
        &data("paper_astar.txt"),
        "--json",
        "--heuristic",
        "octile",
        "--costs",
        "5,7",
    ]);
    assert_eq!(code, 0);
    let v: serde_json::Value = serde_json::from_str(&out).unwrap();
    assert_eq!(v["cost"], 31);
    let (code, _, err) = saa(&["path", &data("paper_astar.txt"), "--heuristic", "nope"]);
    assert_eq!(code, 2, "{err}");
}

#[test]
fn no_path_exits_1() {
    let g = temp_grid("walled.txt", "S.#..\n..#.G\n###..\n");
    let (code, out, _) = saa(&["path", &g]);
    assert_eq!(code, 1);
    assert!(out.contains("no path"), "{out}");
    let (code, out, _) = saa(&["path", &g, "--json"]);
    assert_eq!(code, 1);
    let v: serde_json::Value = serde_json::from_str(&out).unwrap();
    assert_eq!(v["path"], serde_json::json!([]));
    assert!(v["cost"].is_null());
}

#[test]
fn bad_grids_exit_2_with_position() {
    for (name, text, want) in [
        ("ragged.txt", "S...\n..\n...G\n", "2:3"),
        ("badchar.txt", "S..\n.x.\n..G\n", "2:2"),
        ("twostarts.txt", "S..\n.S.\n..G\n", "2:2"),
        ("nogoal.txt", "S..\n...\n", "no goal"),
    ] {
        let g = temp_grid(name, text);
        let (code, _, err) = saa(&["path", &g]);
        assert_eq!(code, 2, "{name}: {err}");
        assert!(err.contains(want), "{name}: {err}");
    }
    let (code, _, err) = saa(&["path", "/nonexistent/grid.txt"]);
    assert_eq!(code, 2, "{err}");
}
