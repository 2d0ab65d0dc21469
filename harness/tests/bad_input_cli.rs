//! `skybench scene check` on every case of the bad-input corpus
//! (`bench/tests/bad_input/expected.txt`): a malformed scene exits with code 2
//! and prints `<path>:<line>:<col>: ` and the expected message on stderr; an
//! `ok` case exits 0; nothing ever panics. A bad device path on the command
//! line is reported with each cause of the error chain exactly once.

use std::path::{Path, PathBuf};
use std::process::Command;

fn corpus_dir() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../bench/tests/bad_input")
}

/// `(file, Some((line, col, fragment)))` for refusals, `(file, None)` for `ok` cases.
type Case = (String, Option<(String, String)>);

fn manifest() -> Vec<Case> {
    let text =
        std::fs::read_to_string(corpus_dir().join("expected.txt")).expect("read expected.txt");
    text.lines()
        .map(str::trim)
        .filter(|l| !l.is_empty() && !l.starts_with('#'))
        .map(|l| {
            let parts: Vec<&str> = l.splitn(3, " | ").collect();
            let [file, loc, what] = parts[..] else {
                panic!("malformed manifest line: {l}");
            };
            let expect = (loc != "ok").then(|| (loc.to_string(), what.to_string()));
            (file.to_string(), expect)
        })
        .collect()
}

#[test]
fn scene_check_exits_2_with_the_location_and_never_panics() {
    let cases = manifest();
    assert!(cases.len() >= 30, "only {} cases", cases.len());
    let mut failures = Vec::new();
    for (file, expect) in &cases {
        let path = corpus_dir().join(file);
        let out = Command::new(env!("CARGO_BIN_EXE_skybench"))
            .args(["scene", "check"])
            .arg(&path)
            .output()
            .expect("run skybench");
        let stderr = String::from_utf8_lossy(&out.stderr);
        if stderr.contains("panicked") || stderr.contains("RUST_BACKTRACE") {
            failures.push(format!("{file}: panic text in stderr:\n{stderr}"));
            continue;
        }
        match expect {
            None => {
                if !out.status.success() {
                    failures.push(format!(
                        "{file}: should pass, got {:?}:\n{stderr}",
                        out.status.code()
                    ));
                }
            }
            Some((loc, fragment)) => {
                let located = format!("{}:{loc}: ", path.display());
                if out.status.code() != Some(2) {
                    failures.push(format!("{file}: exit {:?}, expected 2", out.status.code()));
                } else if !stderr.contains(&located) {
                    failures.push(format!("{file}: stderr lacks `{located}`:\n{stderr}"));
                } else if !stderr.contains(fragment.as_str()) {
                    failures.push(format!("{file}: stderr lacks `{fragment}`:\n{stderr}"));
                }
            }
        }
    }
    assert!(
        failures.is_empty(),
        "{} case(s) wrong:\n{}",
        failures.len(),
        failures.join("\n")
    );
}

#[test]
fn all_cases_in_one_call_exit_2_and_count_the_failures() {
    let cases = manifest();
    let refused = cases.iter().filter(|(_, e)| e.is_some()).count();
    let out = Command::new(env!("CARGO_BIN_EXE_skybench"))
        .args(["scene", "check"])
        .args(cases.iter().map(|(f, _)| corpus_dir().join(f)))
        .output()
        .expect("run skybench");
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(2), "{stderr}");
    assert!(!stderr.contains("panicked"), "{stderr}");
    let summary = format!("{refused} of {} scene file(s) invalid", cases.len());
    assert!(
        stderr.contains(&summary),
        "stderr lacks `{summary}`:\n{stderr}"
    );
}

#[test]
fn a_missing_serial_device_prints_each_cause_once() {
    // The chain RunError -> RigError (both transparent) -> TransportError ->
    // serialport::Error, printed by main with `{:#}`: each error names its own
    // context, the OS text once.
    let scene = Path::new(env!("CARGO_MANIFEST_DIR")).join("../scenes/paper/fig14-short.toml");
    let out = Command::new(env!("CARGO_BIN_EXE_skybench"))
        .arg("serve")
        .arg(&scene)
        .args(["--rs400", "/dev/ttyNOPE"])
        .output()
        .expect("run skybench");
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(2), "{stderr}");
    assert!(
        stderr.contains("cannot serve: rs400 serial /dev/ttyNOPE: No such file or directory"),
        "{stderr}"
    );
    for piece in [
        "cannot serve",
        "rs400 serial /dev/ttyNOPE",
        "No such file or directory",
    ] {
        assert_eq!(
            stderr.matches(piece).count(),
            1,
            "`{piece}` not once in:\n{stderr}"
        );
    }
}

/// `skybench scene check` on the generated cases (FIFOs, `/dev/zero`, a sparse 6 GiB OBJ, a
/// CSV over the point cap, 70 000 waypoints) under a 1 GiB address-space limit (`ulimit -v`):
/// an allocation past it would abort (exit 134), a read of /dev/zero would hit it, a FIFO
/// would hang. Each must exit 2 with its location (or 0 for the loadable ones), no panic.
#[test]
fn generated_cases_exit_2_with_the_location_within_a_memory_limit() {
    use crate::bad_input_gen::{GenExpect, generate};
    let dir = crate::common::temp_dir("badcli", "generated");
    let mut failures = Vec::new();
    for case in generate(&dir) {
        let out = Command::new("sh")
            .arg("-c")
            .arg("ulimit -v 1048576 && exec \"$0\" scene check \"$1\"")
            .arg(env!("CARGO_BIN_EXE_skybench"))
            .arg(&case.scene)
            .output()
            .expect("run skybench under sh");
        let stderr = String::from_utf8_lossy(&out.stderr);
        let shown: String = stderr.chars().take(600).collect();
        let name = case.name;
        if stderr.contains("panicked") || stderr.contains("memory allocation") {
            failures.push(format!("{name}: panic or abort:\n{shown}"));
            continue;
        }
        match case.expect {
            GenExpect::Loads(_) => {
                if !out.status.success() {
                    failures.push(format!("{name}: exit {:?}:\n{shown}", out.status.code()));
                }
            }
            GenExpect::At(line, col, fragment) => {
                let located = format!("{}:{line}:{col}: ", case.scene.display());
                if out.status.code() != Some(2) {
                    failures.push(format!(
                        "{name}: exit {:?}, expected 2:\n{shown}",
                        out.status.code()
                    ));
                } else if !stderr.contains(&located) || !stderr.contains(fragment) {
                    failures.push(format!(
                        "{name}: stderr lacks `{located}` or `{fragment}`:\n{shown}"
                    ));
                }
            }
            GenExpect::Unlocated(fragment) => {
                if out.status.code() != Some(2) || !stderr.contains(fragment) {
                    failures.push(format!(
                        "{name}: exit {:?}, expected 2 and `{fragment}`:\n{shown}",
                        out.status.code()
                    ));
                }
            }
        }
    }
    let _ = std::fs::remove_dir_all(&dir);
    assert!(
        failures.is_empty(),
        "{} case(s) wrong:\n{}",
        failures.len(),
        failures.join("\n")
    );
}
