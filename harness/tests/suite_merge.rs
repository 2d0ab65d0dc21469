//! `skybench suite merge` as a process: a suite run whole and as three shares, the shares
//! merged, gives the whole run's outputs (but wall times and the partition); partials that
//! are not the shares of one run, incomplete, repeated or damaged are refused with exit 2,
//! naming the file.

use std::path::{Path, PathBuf};
use std::sync::OnceLock;

use crate::common::{self, arg, fsw_cmd, skybench};
use crate::suite_cli::{FAILING, PASSING};

fn temp_dir(name: &str) -> PathBuf {
    common::temp_dir("merge", name)
}

/// A small suite flown whole (`whole/`) and as shares 1/3, 2/3, 3/3 (`p1/` … `p3/`).
struct Fixture {
    dir: PathBuf,
    scenes: PathBuf,
    whole_code: i32,
}

impl Fixture {
    fn whole(&self) -> PathBuf {
        self.dir.join("whole")
    }
    fn share(&self, k: usize) -> PathBuf {
        self.dir.join(format!("p{k}"))
    }
}

/// Flies the fixture once for every test of this file (they run at the same time in one
/// binary; the first to ask flies it, the rest wait).
fn fixture() -> &'static Fixture {
    static FIXTURE: OnceLock<Fixture> = OnceLock::new();
    FIXTURE.get_or_init(|| {
        let dir = temp_dir("fixture");
        let scenes = dir.join("scenes");
        for sub in ["a", "b", "c"] {
            std::fs::create_dir_all(scenes.join(sub)).expect("scene dir");
        }
        // Two scenes share the stem `x`, in different shares: their files must be named
        // as the whole run names them.
        std::fs::write(scenes.join("a/x.toml"), PASSING).expect("write");
        std::fs::write(
            scenes.join("b/x.toml"),
            PASSING.replace("seed = 1", "seed = 7"),
        )
        .expect("write");
        let faulted =
            PASSING.replace("short-pass", "faulted") + "[faults]\npreset = \"default-mix\"\n";
        std::fs::write(scenes.join("c/faulted.toml"), faulted).expect("write");
        std::fs::write(scenes.join("d-fail.toml"), FAILING).expect("write");
        let fsw = fsw_cmd();
        let run = |out: &Path, extra: &[&str]| {
            let mut args = vec![
                "suite",
                arg(&scenes),
                "--fsw",
                &fsw,
                "--clock",
                "lockstep",
                "-j",
                "2",
                "--out",
                arg(out),
            ];
            args.extend_from_slice(extra);
            skybench(&args)
        };
        // The whole run goes where the merge will go (`out/`), then moves aside: the
        // paths inside its outputs are then those the merge writes.
        let (whole_code, text) = run(&dir.join("out"), &[]);
        assert_eq!(whole_code, 1, "one scene fails: {text}");
        std::fs::rename(dir.join("out"), dir.join("whole")).expect("move the whole run");
        for k in 1..=3 {
            let p = format!("{k}/3");
            let (code, text) = run(&dir.join(format!("p{k}")), &["--partition", &p]);
            assert!(code == 0 || code == 1, "share {p}: {text}");
        }
        Fixture {
            dir,
            scenes,
            whole_code,
        }
    })
}

/// A copy of a directory tree (regular files and directories).
fn copy_tree(from: &Path, to: &Path) {
    std::fs::create_dir_all(to).expect("mkdir");
    for e in std::fs::read_dir(from).expect("list") {
        let e = e.expect("entry");
        let dst = to.join(e.file_name());
        if e.file_type().expect("type").is_dir() {
            copy_tree(&e.path(), &dst);
        } else {
            std::fs::copy(e.path(), &dst).expect("copy");
        }
    }
}

fn json(path: &Path) -> serde_json::Value {
    let text = std::fs::read_to_string(path).unwrap_or_else(|e| panic!("{}: {e}", path.display()));
    serde_json::from_str(&text).unwrap_or_else(|e| panic!("{}: {e}", path.display()))
}

/// The summary without what may differ between a merge and the whole run: wall times,
/// the partition, and the order of the test flight software's output lines (its mission
/// download and its range reader print from two threads, in either order).
fn without_times(mut v: serde_json::Value) -> serde_json::Value {
    if let Some(o) = v.as_object_mut() {
        o.remove("wall_time_s");
        o.remove("partition");
    }
    if let Some(scenes) = v.get_mut("scenes").and_then(|s| s.as_array_mut()) {
        for r in scenes {
            if let Some(o) = r.as_object_mut() {
                o.remove("wall_time_s");
                if let Some(tail) = o.get_mut("fsw_output_tail").and_then(|t| t.as_array_mut()) {
                    tail.sort_by_key(|l| l.as_str().unwrap_or("").to_string());
                }
            }
        }
    }
    v
}

/// Lines in sorted order (see [`without_times`]).
fn sorted_lines(text: &str) -> String {
    let mut lines: Vec<&str> = text.lines().collect();
    lines.sort_unstable();
    lines.join("\n")
}

fn junit_without_times(path: &Path) -> quick_junit::Report {
    let xml = std::fs::read_to_string(path).expect("junit");
    let mut r = quick_junit::Report::deserialize_from_str(&xml).expect("JUnit parses");
    r.time = None;
    r.timestamp = None;
    for suite in &mut r.test_suites {
        suite.time = None;
        suite.timestamp = None;
        for case in &mut suite.test_cases {
            case.time = None;
            case.timestamp = None;
            case.system_out = case
                .system_out
                .take()
                .map(|o| sorted_lines(o.as_str()).into());
        }
    }
    r
}

/// `sha256sum -c SHA256SUMS` inside `dir`: every line's file has that SHA-256; returns the
/// names listed.
fn check_sums(dir: &Path) -> Vec<String> {
    let sums = std::fs::read_to_string(dir.join("SHA256SUMS")).expect("SHA256SUMS");
    sums.lines()
        .map(|line| {
            let (hex, name) = line.split_once("  ").expect("`HEX  NAME`");
            let bytes = std::fs::read(dir.join(name)).unwrap_or_else(|e| panic!("{name}: {e}"));
            assert_eq!(
                skybench_harness::evidence::sha256_hex(&bytes),
                hex,
                "{name} in {}",
                dir.display()
            );
            name.to_string()
        })
        .collect()
}

/// Rewrites one file of a partial and its line in the partial's `SHA256SUMS`, so the
/// partial is consistent again (an edit a merge can only catch by its content).
fn edit_consistently(dir: &Path, name: &str, edit: impl FnOnce(String) -> String) {
    let path = dir.join(name);
    let text = edit(std::fs::read_to_string(&path).expect("read"));
    std::fs::write(&path, &text).expect("write");
    let sums = dir.join("SHA256SUMS");
    let fixed: String = std::fs::read_to_string(&sums)
        .expect("sums")
        .lines()
        .map(|l| match l.split_once("  ") {
            Some((_, n)) if n == name => format!(
                "{}  {n}\n",
                skybench_harness::evidence::sha256_hex(text.as_bytes())
            ),
            _ => format!("{l}\n"),
        })
        .collect();
    std::fs::write(&sums, fixed).expect("write sums");
}

fn merge(partials: &[PathBuf], out: &Path) -> (i32, String) {
    let mut args = vec!["suite", "merge"];
    args.extend(partials.iter().map(|p| arg(p)));
    args.extend(["--out", arg(out)]);
    skybench(&args)
}

#[test]
fn merged_shares_are_the_whole_run() {
    let f = fixture();
    let out = f.dir.join("out");
    let _ = std::fs::remove_dir_all(&out);
    let extra_json = f.dir.join("merged-summary.json");
    let (code, text) = skybench(&[
        "suite",
        "merge",
        arg(&f.share(3)),
        arg(&f.share(1)),
        arg(&f.share(2)),
        "--out",
        arg(&out),
        "--json",
        arg(&extra_json),
    ]);
    assert_eq!(code, f.whole_code, "{text}");
    assert!(
        text.contains("4 scenes: 3 passed, 1 failed (1 flight software, 0 sensor-limited)"),
        "{text}"
    );
    let whole = f.whole();

    let merged = json(&out.join("suite.json"));
    assert!(merged["partition"].is_null(), "{merged}");
    assert_eq!(merged, json(&extra_json), "--json holds the same summary");
    let expected = without_times(json(&whole.join("suite.json")));
    assert_eq!(without_times(merged.clone()), expected);
    // The two `x` scenes kept the whole run's names, not their shares' `x`.
    let evidence: Vec<String> = merged["scenes"]
        .as_array()
        .expect("scenes")
        .iter()
        .map(|r| r["evidence"].as_str().unwrap_or("").to_string())
        .collect();
    assert!(
        evidence[0].ends_with("-a-x.mcap") && evidence[1].ends_with("-b-x.mcap"),
        "{evidence:?}"
    );
    assert!(!out.join("x.mcap").exists());

    assert_eq!(
        junit_without_times(&out.join("junit.xml")),
        junit_without_times(&whole.join("junit.xml"))
    );

    // The index: the same table and sections; only the counts line holds a wall time.
    let index = |dir: &Path| -> Vec<String> {
        std::fs::read_to_string(dir.join("index.html"))
            .expect("index")
            .lines()
            .filter(|l| !l.contains("could not run — "))
            .map(str::to_string)
            .collect()
    };
    assert_eq!(index(&out), index(&whole));
    for scene in ["a/x.toml", "b/x.toml", "c/faulted.toml", "d-fail.toml"] {
        let p = f.scenes.join(scene);
        assert!(
            index(&out).iter().any(|l| l.contains(arg(&p))),
            "{scene} in the index"
        );
    }

    let mut names = check_sums(&out);
    let mut whole_names = check_sums(&whole);
    names.sort();
    whole_names.sort();
    assert_eq!(names, whole_names, "the same files are listed");
    assert!(
        names.iter().any(|n| n.ends_with("-b-x/top.svg")),
        "{names:?}"
    );
    assert!(names.contains(&"suite.json".to_string()), "{names:?}");

    // Merging again into the same directory (through the library) gives the same
    // results and leaves no temporary file behind.
    let report = skybench_harness::suite::merge(&[f.share(1), f.share(2), f.share(3)], &out)
        .expect("merge again");
    assert_eq!(report.results.len(), 4);
    assert_eq!(i32::from(report.exit_code()), f.whole_code);
    assert_eq!(without_times(json(&out.join("suite.json"))), expected);
    check_sums(&out);
    let hidden: Vec<_> = std::fs::read_dir(&out)
        .expect("list")
        .filter_map(|e| e.ok())
        .map(|e| e.file_name().to_string_lossy().into_owned())
        .filter(|n| n.starts_with('.'))
        .collect();
    assert!(hidden.is_empty(), "{hidden:?}");

    // A share read back on its own: its evidence where it lies now.
    let p2 = skybench_harness::suite::load_partial(&f.share(2)).expect("share 2 loads");
    assert_eq!(
        p2.partition,
        Some(skybench_harness::suite::Partition { index: 2, count: 3 })
    );
    assert_eq!(p2.discovered, 4);
    let ev = p2.results[0].evidence.clone().expect("evidence");
    assert!(
        ev.starts_with(f.share(2)) && ev.is_file(),
        "{}",
        ev.display()
    );
}

/// With `--seeds`, a scene's runs stay together in its share and come back in order.
#[test]
fn merged_shares_with_seeds_are_the_whole_run() {
    let f = fixture();
    let dir = temp_dir("seeds");
    let fsw = fsw_cmd();
    let run = |out: &Path, seeds: &str, extra: &[&str]| {
        let mut args = vec![
            "suite",
            arg(&f.scenes),
            "--fsw",
            &fsw,
            "--clock",
            "lockstep",
            "--seeds",
            seeds,
            "--out",
            arg(out),
        ];
        args.extend_from_slice(extra);
        skybench(&args)
    };
    let out = dir.join("out");
    let (code, text) = run(&out, "4,2", &[]);
    assert_eq!(code, 1, "{text}");
    std::fs::rename(&out, dir.join("whole")).expect("move");
    let shares: Vec<PathBuf> = (1..=2).map(|k| dir.join(format!("p{k}"))).collect();
    for (k, share) in shares.iter().enumerate() {
        let (code, text) = run(share, "4,2", &["--partition", &format!("{}/2", k + 1)]);
        assert!(code == 0 || code == 1, "{text}");
    }
    let (code, text) = merge(&shares, &out);
    assert_eq!(code, 1, "{text}");
    let merged = json(&out.join("suite.json"));
    assert_eq!(
        without_times(merged.clone()),
        without_times(json(&dir.join("whole").join("suite.json")))
    );
    let seeds: Vec<u64> = merged["scenes"]
        .as_array()
        .expect("scenes")
        .iter()
        .filter_map(|r| r["seed"].as_u64())
        .collect();
    assert_eq!(seeds, [4, 2, 4, 2, 4, 2, 4, 2]);
    check_sums(&out);

    // Shares run with other seeds are not shares of this run.
    let other = dir.join("p2-other-seeds");
    let (code, text) = run(&other, "4,3", &["--partition", "2/2"]);
    assert!(code == 0 || code == 1, "{text}");
    let (code, text) = merge(&[shares[0].clone(), other], &dir.join("out2"));
    assert_eq!(code, 2, "{text}");
    assert!(text.contains("seeds differ"), "{text}");
}

/// `suite merge` is a subcommand beside `suite PATHS…`, which keeps working.
#[test]
fn merge_is_a_subcommand_and_suite_paths_still_run() {
    let f = fixture();
    let (code, text) = skybench(&["suite", arg(&f.scenes), "--list", "--partition", "2/3"]);
    assert_eq!(code, 0, "{text}");
    assert_eq!(text.lines().count(), 1, "{text}");
    assert!(text.contains("b/x.toml"), "{text}");
    let (code, text) = skybench(&["suite", "merge", "--help"]);
    assert_eq!(code, 0, "{text}");
    assert!(text.contains("--out"), "{text}");
    let (code, text) = skybench(&["suite", "merge", "--out", arg(&f.dir.join("none"))]);
    assert_eq!(code, 2, "no partials: {text}");
}

#[test]
fn merge_refuses_a_missing_partition() {
    let f = fixture();
    let out = temp_dir("missing");
    let (code, text) = merge(&[f.share(1), f.share(3)], &out);
    assert_eq!(code, 2, "{text}");
    assert!(
        text.contains("incomplete: partition(s) 2 of 3 missing"),
        "{text}"
    );
    assert!(text.contains(arg(&f.share(3))), "{text}");
    assert!(!out.join("SHA256SUMS").exists() && !out.join("suite.json").exists());
}

#[test]
fn merge_refuses_a_partition_given_twice() {
    let f = fixture();
    let dir = temp_dir("twice");
    let again = dir.join("p2-again");
    copy_tree(&f.share(2), &again);
    let (code, text) = merge(
        &[f.share(1), f.share(2), again.clone(), f.share(3)],
        &dir.join("out"),
    );
    assert_eq!(code, 2, "{text}");
    assert!(text.contains("partition 2/3 given twice"), "{text}");
    assert!(
        text.contains(arg(&f.share(2))) && text.contains(arg(&again)),
        "{text}"
    );
}

#[test]
fn merge_refuses_shares_of_another_revision_or_suite() {
    let f = fixture();
    let dir = temp_dir("mismatch");
    let other = dir.join("p2");
    copy_tree(&f.share(2), &other);
    edit_consistently(&other, "suite.json", |t| {
        let mut v: serde_json::Value = serde_json::from_str(&t).expect("json");
        v["git_revision"] = serde_json::json!("0123456789abcdef");
        serde_json::to_string_pretty(&v).expect("json")
    });
    let (code, text) = merge(&[f.share(1), other.clone(), f.share(3)], &dir.join("out"));
    assert_eq!(code, 2, "{text}");
    assert!(text.contains("code revisions differ"), "{text}");
    assert!(text.contains("0123456789abcdef"), "{text}");
    assert!(text.contains(arg(&other.join("suite.json"))), "{text}");

    let renamed = dir.join("p3");
    copy_tree(&f.share(3), &renamed);
    edit_consistently(&renamed, "suite.json", |t| {
        t.replacen("\"suite\": \"skybench\"", "\"suite\": \"nightly\"", 1)
    });
    let (code, text) = merge(&[f.share(1), f.share(2), renamed.clone()], &dir.join("out"));
    assert_eq!(code, 2, "{text}");
    assert!(text.contains("suite names differ"), "{text}");
    assert!(text.contains(arg(&renamed.join("suite.json"))), "{text}");
}

#[test]
fn merge_refuses_a_tampered_or_incomplete_share() {
    let f = fixture();
    let dir = temp_dir("tampered");
    let out = dir.join("out");

    // One byte of an evidence file changed: named, with its listed and actual SHA-256.
    let bad = dir.join("p1");
    copy_tree(&f.share(1), &bad);
    let ev = std::fs::read_dir(&bad)
        .expect("list")
        .filter_map(|e| e.ok())
        .map(|e| e.path())
        .find(|p| p.extension().is_some_and(|x| x == "mcap"))
        .expect("an evidence file");
    let mut bytes = std::fs::read(&ev).expect("read");
    let mid = bytes.len() / 2;
    bytes[mid] ^= 0x55;
    std::fs::write(&ev, &bytes).expect("write");
    let (code, text) = merge(&[bad.clone(), f.share(2), f.share(3)], &out);
    assert_eq!(code, 2, "{text}");
    assert!(text.contains(arg(&ev)), "{text}");
    assert!(text.contains("does not match SHA256SUMS"), "{text}");
    assert!(!out.join("SHA256SUMS").exists());

    // A symlink in place of a listed file is refused, not followed.
    std::fs::remove_file(&ev).expect("rm");
    std::os::unix::fs::symlink("/etc/passwd", &ev).expect("symlink");
    let (code, text) = merge(&[bad.clone(), f.share(2), f.share(3)], &out);
    assert_eq!(code, 2, "{text}");
    assert!(
        text.contains(arg(&ev)) && text.contains("symbolic link"),
        "{text}"
    );

    // No SHA256SUMS (the share's suite failed to write an output, or was killed).
    let unsummed = dir.join("p2");
    copy_tree(&f.share(2), &unsummed);
    std::fs::remove_file(unsummed.join("SHA256SUMS")).expect("rm");
    let (code, text) = merge(&[f.share(1), unsummed.clone(), f.share(3)], &out);
    assert_eq!(code, 2, "{text}");
    assert!(text.contains(arg(&unsummed.join("SHA256SUMS"))), "{text}");
    assert!(text.contains("missing"), "{text}");

    // A summary that is not one.
    let garbled = dir.join("p3");
    copy_tree(&f.share(3), &garbled);
    edit_consistently(&garbled, "suite.json", |t| t.replacen('{', "[", 1));
    let (code, text) = merge(&[f.share(1), f.share(2), garbled.clone()], &out);
    assert_eq!(code, 2, "{text}");
    assert!(
        text.contains(arg(&garbled.join("suite.json"))) && text.contains("not a suite summary"),
        "{text}"
    );

    // The output is one of the inputs.
    let (code, text) = merge(&[f.share(1), f.share(2), f.share(3)], &f.share(2));
    assert_eq!(code, 2, "{text}");
    assert!(
        text.contains("--out") && text.contains("is the partial"),
        "{text}"
    );
    // … or inside one: refused before the directory is made.
    let inside = f.share(2).join("merged");
    let (code, text) = merge(&[f.share(1), f.share(2), f.share(3)], &inside);
    assert_eq!(code, 2, "{text}");
    assert!(text.contains("is inside the partial"), "{text}");
    assert!(!inside.exists());
    check_sums(&f.share(2));
}

/// Numbers a damaged summary may hold (a partition of 2⁶⁴ − 1 shares, as many scenes)
/// are refused at once, not counted through.
#[test]
fn merge_refuses_absurd_counts_without_hanging() {
    let f = fixture();
    let dir = temp_dir("absurd");
    let huge = dir.join("p1");
    copy_tree(&f.share(1), &huge);
    edit_consistently(&huge, "suite.json", |t| {
        let mut v: serde_json::Value = serde_json::from_str(&t).expect("json");
        v["partition"] = serde_json::json!({"index": 1, "count": u64::MAX});
        serde_json::to_string_pretty(&v).expect("json")
    });
    let (code, text) = merge(std::slice::from_ref(&huge), &dir.join("out"));
    assert_eq!(code, 2, "{text}");
    assert!(text.contains("2, 3, 4"), "{text}");
    assert!(text.contains("more"), "{text}");

    edit_consistently(&huge, "suite.json", |t| {
        let mut v: serde_json::Value = serde_json::from_str(&t).expect("json");
        v["partition"] = serde_json::json!({"index": 1, "count": 1});
        v["discovered"] = serde_json::json!(u64::MAX);
        serde_json::to_string_pretty(&v).expect("json")
    });
    let (code, text) = merge(std::slice::from_ref(&huge), &dir.join("out"));
    assert_eq!(code, 2, "{text}");
    assert!(text.contains("holds 2 results"), "{text}");
}
