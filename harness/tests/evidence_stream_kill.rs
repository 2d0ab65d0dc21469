//! Evidence streamed during the run: `skybench run --record FILE` killed with SIGKILL (no
//! finalisation at all, as a power cut) leaves `FILE.partial` (the evidence is streamed
//! there and renamed to `FILE` only when finished, so `FILE` itself is never a cut-off
//! run), which reads as truncated with the poses of the chunks already on disk; the
//! metadata and the scene attachment, written before the first tick, are there too, and
//! `skybench score` reads it. A second run recording to the same file meanwhile is refused.

use std::process::{Command, Stdio};
use std::time::{Duration, Instant};

use skybench_harness::evidence::read_evidence;

use crate::common;

use common::{SKYBENCH, fsw_cmd};

#[test]
fn sigkill_mid_run_leaves_a_truncated_file_with_the_poses_on_disk() {
    let fsw = fsw_cmd();
    let dir = common::temp_dir("evidence-stream-kill", "sigkill");
    let scene = dir.join("long.toml");
    std::fs::write(
        &scene,
        r#"
name = "evidence-stream-kill"
seed = 3
duration_s = 600
[vehicle]
position_m = [0, 0, -50]
[[obstacles]]
name = "block"
box = { size_m = [10, 10, 100] }
position_m = [150, 40, -50]
[[mission.waypoints]]
position_m = [2000, 0, -50]
"#,
    )
    .expect("write scene");
    let rec = dir.join("killed.mcap");
    // Where a run streams its evidence until it is finished.
    let partial = dir.join("killed.mcap.partial");
    let mut child = Command::new(SKYBENCH)
        .arg("run")
        .arg(&scene)
        .args(["--clock", "realtime", "--fsw", &fsw, "--record"])
        .arg(&rec)
        .stdout(Stdio::null())
        .stderr(Stdio::null())
        .spawn()
        .expect("spawn skybench run");
    // Wait for the header (written when the FSW is up), then ~1.5 s of flight.
    let t0 = Instant::now();
    while std::fs::metadata(&partial).map_or(0, |m| m.len()) < 1000 {
        assert!(t0.elapsed() < Duration::from_secs(20), "no header written");
        std::thread::sleep(Duration::from_millis(20));
    }
    // A second run recording to the same file is refused at once, naming the holder.
    let second = Command::new(SKYBENCH)
        .arg("run")
        .arg(&scene)
        .args(["--clock", "realtime", "--fsw", &fsw, "--record"])
        .arg(&rec)
        .output()
        .expect("second skybench run");
    let err = String::from_utf8_lossy(&second.stderr);
    assert_eq!(second.status.code(), Some(3), "{err}");
    assert!(
        err.contains("in use by another skybench") && err.contains(&format!("pid {}", child.id())),
        "{err}"
    );
    std::thread::sleep(Duration::from_millis(1700));
    child.kill().expect("SIGKILL");
    let status = child.wait().expect("wait");
    assert_eq!(status.code(), None, "killed by a signal");

    assert!(
        !rec.exists(),
        "a killed run's evidence must not take the final name"
    );
    let ev = read_evidence(&partial).expect("read_evidence of a killed run");
    assert!(ev.truncated, "a killed run cannot be finalised");
    assert!(ev.verdict.is_none());
    let run = ev.run.as_ref().expect("run metadata");
    assert_eq!(run.clock_mode, "realtime");
    assert!(ev.attachments.contains_key("long.toml"));
    let first = ev.poses.first().map_or(u64::MAX, |p| p.t_us);
    let last = ev.poses.last().map_or(0, |p| p.t_us);
    assert_eq!(first, 0);
    // Chunks close past 1 s of sim time: the first one (0 – 1 s) is on disk.
    assert!(last >= 1_000_000, "poses only up to {last} µs");
    // One pose per tick (20 ms): a second of them at least.
    assert!(ev.poses.len() >= 50, "{} poses", ev.poses.len());
    assert!(!ev.truth.is_empty(), "no shot truth");
    // `skybench score` takes the partial file: it re-scores what is there, says it is cut off.
    let score = Command::new(SKYBENCH)
        .arg("score")
        .arg(&partial)
        .output()
        .expect("skybench score");
    let out = String::from_utf8_lossy(&score.stdout);
    assert_ne!(score.status.code(), Some(2), "unreadable: {out}");
    assert!(out.contains("truncated"), "{out}");
    let _ = std::fs::remove_dir_all(dir);
}
