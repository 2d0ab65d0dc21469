//! The evidence cannot lie: a second suite on a busy `--out` is refused and the first's
//! files all verify; outputs that cannot be written (a full disk, a file-size limit) leave
//! nothing half-written under their final names and exit 3, never a bare `verdict: PASS`.
//!
//! Disk full without root: `/dev/full` as the output (writes fail with ENOSPC), or
//! `RLIMIT_FSIZE` set in the child with SIGXFSZ ignored (writes past it fail with EFBIG).

use std::collections::BTreeSet;
use std::os::unix::process::CommandExt;
use std::path::{Path, PathBuf};
use std::process::{Command, Output, Stdio};
use std::time::{Duration, Instant};

use skybench_harness::evidence::{read_evidence, sha256_hex};

use crate::common;

use common::{SKYBENCH, fsw_cmd};

fn temp_dir(name: &str) -> PathBuf {
    common::temp_dir("outputs", name)
}

/// A short mission with no obstacle: it passes.
const PASSING: &str = r#"
name = "outputs-pass"
seed = 5
duration_s = 20
[vehicle]
position_m = [0, 0, -50]
heading_deg = 0
[[mission.waypoints]]
position_m = [120, 0, -50]
"#;

/// Limits the files the child writes to `bytes` (RLIMIT_FSIZE) and ignores SIGXFSZ, so a
/// write past the limit fails with EFBIG as a full disk fails with ENOSPC.
fn limit_file_size(cmd: &mut Command, bytes: u64) {
    // SAFETY: between fork and exec only async-signal-safe calls (signal, setrlimit).
    unsafe {
        cmd.pre_exec(move || {
            nix::libc::signal(nix::libc::SIGXFSZ, nix::libc::SIG_IGN);
            let lim = nix::libc::rlimit {
                rlim_cur: bytes,
                rlim_max: bytes,
            };
            if nix::libc::setrlimit(nix::libc::RLIMIT_FSIZE, &lim) != 0 {
                return Err(std::io::Error::last_os_error());
            }
            Ok(())
        });
    }
}

fn text(out: &Output) -> (String, String) {
    (
        String::from_utf8_lossy(&out.stdout).into_owned(),
        String::from_utf8_lossy(&out.stderr).into_owned(),
    )
}

/// Files in `dir` (not below), by name.
fn names(dir: &Path) -> BTreeSet<String> {
    std::fs::read_dir(dir)
        .map(|rd| {
            rd.flatten()
                .map(|e| e.file_name().to_string_lossy().into_owned())
                .collect()
        })
        .unwrap_or_default()
}

/// Checks `DIR/SHA256SUMS` as `sha256sum -c` does; returns the files it lists.
fn verify_sums(dir: &Path) -> Vec<String> {
    let sums = std::fs::read_to_string(dir.join("SHA256SUMS")).expect("SHA256SUMS written");
    let mut listed = Vec::new();
    for line in sums.lines() {
        let (hex, name) = line.split_once("  ").expect("`HEX  NAME` line");
        let bytes = std::fs::read(dir.join(name)).unwrap_or_else(|e| panic!("{name}: {e}"));
        assert_eq!(sha256_hex(&bytes), hex, "{name} does not verify");
        listed.push(name.to_string());
    }
    listed
}

#[test]
fn a_second_suite_on_a_busy_out_dir_is_refused_and_the_first_verifies() {
    let dir = temp_dir("busy");
    let scenes = dir.join("scenes");
    std::fs::create_dir_all(&scenes).expect("scenes dir");
    for k in 0..3 {
        std::fs::write(scenes.join(format!("s{k}.toml")), PASSING).expect("scene");
    }
    let out = dir.join("out");
    let suite = |out: &Path| {
        let mut c = Command::new(SKYBENCH);
        c.arg("suite")
            .arg(&scenes)
            .args(["--fsw", &fsw_cmd(), "-j", "1", "--clock", "realtime"])
            .args(["--duration", "1.5", "--out"])
            .arg(out)
            .stdout(Stdio::piped())
            .stderr(Stdio::piped());
        c
    };
    // The first suite paces three scenes of 1.5 s each: it holds the directory for ≥ 4 s.
    let first = suite(&out).spawn().expect("spawn the first suite");
    let first_pid = first.id();
    // Wait until the first suite is writing (its lock taken, or — without locking — its
    // first evidence file begun), then start the second on the same directory.
    let lock = out.join(".skybench.lock");
    let t0 = Instant::now();
    while !std::fs::read_to_string(&lock).is_ok_and(|s| s.contains("pid"))
        && !names(&out).iter().any(|n| n.contains(".mcap"))
    {
        assert!(
            t0.elapsed() < Duration::from_secs(20),
            "the first suite never started"
        );
        std::thread::sleep(Duration::from_millis(20));
    }
    let second = suite(&out).output().expect("run the second suite");
    let (so, se) = text(&second);
    let first = first.wait_with_output().expect("wait for the first suite");
    let (fo, fe) = text(&first);

    assert_eq!(second.status.code(), Some(3), "second:\n{so}\n{se}");
    assert!(se.contains("in use by another skybench"), "{se}");
    assert!(se.contains(&out.display().to_string()), "{se}");
    assert!(se.contains(&format!("pid {first_pid}")), "{se}");

    // 1.5 s does not reach the waypoint: the verdicts fail (1), which is not the point here;
    // an output problem would be 3.
    assert!(
        matches!(first.status.code(), Some(0 | 1)),
        "first:\n{fo}\n{fe}"
    );
    assert!(fo.contains("3 scenes"), "{fo}");
    let listed = verify_sums(&out);
    for k in 0..3 {
        let mcap = format!("s{k}.mcap");
        assert!(
            listed.contains(&mcap),
            "{mcap} not in SHA256SUMS: {listed:?}"
        );
        let ev = read_evidence(out.join(&mcap)).expect("evidence reads");
        assert!(!ev.truncated, "{mcap} truncated");
        assert!(ev.verdict.is_some(), "{mcap} has no verdict");
        let score = Command::new(SKYBENCH)
            .arg("score")
            .arg(out.join(&mcap))
            .output()
            .expect("skybench score");
        let (o, e) = text(&score);
        assert_eq!(score.status.code(), Some(0), "{mcap}:\n{o}\n{e}");
        assert!(listed.contains(&format!("s{k}/top.png")), "{listed:?}");
    }
    assert!(listed.contains(&"index.html".to_string()), "{listed:?}");
    // Nothing half-written or left over: no partial, temporary or lock file.
    let left = names(&out);
    assert!(
        left.iter()
            .all(|n| !n.starts_with('.') && !n.ends_with(".partial")),
        "{left:?}"
    );
    let _ = std::fs::remove_dir_all(dir);
}

#[test]
fn json_full_that_cannot_be_written_leaves_no_invalid_json_and_exits_3() {
    let dir = temp_dir("json");
    let scene = dir.join("pass.toml");
    std::fs::write(&scene, PASSING).expect("scene");
    let json = dir.join("out.json");
    // An earlier run's file there must not pass for this run's.
    std::fs::write(&json, "{\"earlier\": true}\n").expect("old json");
    let mut cmd = Command::new(SKYBENCH);
    cmd.arg("run")
        .arg(&scene)
        .args(["--fsw", &fsw_cmd(), "--json-full", "--json"])
        .arg(&json);
    // 20 s of poses and shots as JSON are far more than 16 KiB.
    limit_file_size(&mut cmd, 16 * 1024);
    let out = cmd.output().expect("skybench run");
    let (o, e) = text(&out);
    match std::fs::read_to_string(&json) {
        Err(_) => {}
        Ok(t) => panic!(
            "{} left behind ({} bytes, valid JSON: {})",
            json.display(),
            t.len(),
            serde_json::from_str::<serde_json::Value>(&t).is_ok()
        ),
    }
    assert_eq!(out.status.code(), Some(3), "{o}\n{e}");
    assert!(e.contains("out.json"), "the error names the file: {e}");
    assert!(o.contains("json:       NOT written"), "{o}");
    // No temporary file either.
    assert_eq!(names(&dir), BTreeSet::from(["pass.toml".to_string()]));

    // A device that is full (ENOSPC): written in place, the error named, exit 3.
    let out = Command::new(SKYBENCH)
        .arg("run")
        .arg(&scene)
        .args(["--fsw", &fsw_cmd(), "--json-full", "--json", "/dev/full"])
        .output()
        .expect("skybench run");
    let (o, e) = text(&out);
    assert_eq!(out.status.code(), Some(3), "{o}\n{e}");
    assert!(e.contains("/dev/full"), "{e}");
    let _ = std::fs::remove_dir_all(dir);
}

#[test]
fn evidence_that_cannot_be_written_is_never_a_bare_pass() {
    let dir = temp_dir("record");
    let scene = dir.join("pass.toml");
    std::fs::write(&scene, PASSING).expect("scene");
    let rec = dir.join("run.mcap");
    let mut cmd = Command::new(SKYBENCH);
    cmd.arg("run")
        .arg(&scene)
        .args(["--fsw", &fsw_cmd(), "--record"])
        .arg(&rec);
    // The header fits; the run's chunks do not: the write fails mid-run (EFBIG).
    limit_file_size(&mut cmd, 48 * 1024);
    let out = cmd.output().expect("skybench run");
    let (o, e) = text(&out);
    // The verdict comes with the news that its evidence is missing, never alone.
    let verdict = o
        .lines()
        .position(|l| l.trim_start().starts_with("verdict:"))
        .unwrap_or_else(|| panic!("no verdict line:\n{o}"));
    let not_written = o
        .lines()
        .position(|l| l.contains("evidence NOT written") && l.contains("run.mcap"))
        .unwrap_or_else(|| panic!("no `evidence NOT written` line:\n{o}"));
    assert!(not_written > verdict, "{o}");
    let line = o.lines().nth(verdict).unwrap_or_default();
    assert!(
        line.contains("evidence NOT written"),
        "a bare verdict: {line}"
    );
    assert!(e.contains("evidence NOT written"), "{e}");
    assert_eq!(out.status.code(), Some(3), "{o}\n{e}");
    // No file under the final name; what was streamed stays readable in the partial.
    assert!(!rec.exists(), "a failed recording took the final name");
    let partial = dir.join("run.mcap.partial");
    let ev = read_evidence(&partial).expect("the partial reads");
    assert!(ev.verdict.is_none(), "the partial cannot hold the verdict");
    assert!(ev.attachments.contains_key("pass.toml"));
    let _ = std::fs::remove_dir_all(dir);
}

#[test]
fn a_suite_whose_outputs_cannot_be_written_writes_no_checksums_and_exits_3() {
    let dir = temp_dir("suite-full");
    let scenes = dir.join("scenes");
    std::fs::create_dir_all(&scenes).expect("scenes dir");
    std::fs::write(scenes.join("a.toml"), PASSING).expect("scene");
    let out = dir.join("out");
    let mut cmd = Command::new(SKYBENCH);
    cmd.arg("suite")
        .arg(&scenes)
        .args(["--fsw", &fsw_cmd(), "-j", "1", "--out"])
        .arg(&out);
    // Every file the suite writes stops at 48 KiB: the evidence fails mid-run.
    limit_file_size(&mut cmd, 48 * 1024);
    let res = cmd.output().expect("skybench suite");
    let (o, e) = text(&res);
    // No checksums that would vouch for what is there.
    assert!(
        !out.join("SHA256SUMS").exists(),
        "SHA256SUMS written over incomplete outputs:\n{o}\n{e}"
    );
    // Nothing under a final evidence name that does not read to its end.
    for n in names(&out).iter().filter(|n| n.ends_with(".mcap")) {
        let ev = read_evidence(out.join(n)).unwrap_or_else(|e| panic!("{n}: {e}"));
        assert!(!ev.truncated, "{n} is truncated under its final name");
    }
    assert_eq!(res.status.code(), Some(3), "{o}\n{e}");
    assert!(o.contains("evidence NOT written"), "{o}");
    assert!(o.contains("SHA256SUMS: NOT written"), "{o}");
    let _ = std::fs::remove_dir_all(dir);
}
