//! `skybench serve --record FILE`: a bench session with an external flight computer leaves
//! a finalised evidence file (poses, scene, metadata naming the realtime clock and the
//! external FSW), after `--duration` and after Ctrl-C alike.

use std::path::PathBuf;
use std::process::{Command, Stdio};
use std::time::{Duration, Instant};

use skybench_harness::evidence::read_evidence;

use crate::common;

use common::SKYBENCH;

fn scene_file(name: &str) -> PathBuf {
    let path = common::temp_dir("evidence-stream-serve", name).join("scene.toml");
    std::fs::write(&path, common::wall_scene("serve-record", 50, None)).expect("write scene");
    path
}

fn wait(child: &mut std::process::Child, limit: Duration) -> std::process::ExitStatus {
    let t0 = Instant::now();
    loop {
        if let Some(s) = child.try_wait().expect("wait") {
            return s;
        }
        assert!(t0.elapsed() < limit, "serve did not stop");
        std::thread::sleep(Duration::from_millis(50));
    }
}

#[test]
fn serve_record_writes_a_finalised_file_with_poses_and_external_fsw() {
    let scene = scene_file("duration");
    let rec = scene.with_file_name("serve.mcap");
    let mut child = Command::new(SKYBENCH)
        .arg("serve")
        .arg(&scene)
        .args(["--duration", "2", "--record"])
        .arg(&rec)
        .stdout(Stdio::null())
        .stderr(Stdio::null())
        .spawn()
        .expect("spawn serve");
    let status = wait(&mut child, Duration::from_secs(30));
    assert!(status.success(), "{status:?}");
    let ev = read_evidence(&rec).expect("read_evidence");
    assert!(!ev.truncated, "{:?}", ev.stop_reason);
    // 2 s of sim time: the poses cover most of it.
    assert!(ev.poses.len() > 20, "{} poses", ev.poses.len());
    let last = ev.poses.last().map_or(0, |p| p.t_us);
    assert!(last >= 1_500_000, "last pose at {last} µs");
    let run = ev.run.as_ref().expect("run metadata");
    assert_eq!(run.clock_mode, "realtime");
    assert_eq!(run.fsw_command, vec!["external".to_string()]);
    assert!(ev.attachments.contains_key("scene.toml"));
    assert!(ev.message_counts.get("/scene").copied().unwrap_or(0) >= 1);
    assert!(!ev.truth.is_empty(), "no shot truth");
    let verdict = ev.verdict.as_ref().expect("verdict record");
    assert_eq!(verdict["end_reason"], "scene duration reached");
}

#[test]
fn serve_record_is_finalised_on_ctrl_c() {
    let scene = scene_file("sigint");
    let rec = scene.with_file_name("serve.mcap");
    let mut child = Command::new(SKYBENCH)
        .arg("serve")
        .arg(&scene)
        .arg("--record")
        .arg(&rec)
        .stdout(Stdio::null())
        .stderr(Stdio::null())
        .spawn()
        .expect("spawn serve");
    std::thread::sleep(Duration::from_millis(1500));
    let pid = nix::unistd::Pid::from_raw(i32::try_from(child.id()).expect("pid"));
    nix::sys::signal::kill(pid, nix::sys::signal::Signal::SIGINT).expect("SIGINT");
    let status = wait(&mut child, Duration::from_secs(20));
    assert_eq!(status.code(), Some(130));
    let ev = read_evidence(&rec).expect("read_evidence after SIGINT");
    assert!(!ev.truncated, "{:?}", ev.stop_reason);
    assert!(ev.poses.len() > 10, "{} poses", ev.poses.len());
    let verdict = ev.verdict.as_ref().expect("verdict record");
    assert_eq!(verdict["end_reason"], "interrupted");
}
