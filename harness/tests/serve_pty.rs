//! `skybench serve` over a real pty: a client opens the printed path, reads
//! and decodes frames; Ctrl-C ends it cleanly; a rate the line cannot carry is refused.

use std::io::Read;
use std::process::Command;
use std::time::{Duration, Instant};

use skybench::rs400::{Decoder, Profile, Reading};

use crate::common;

fn scene_file(name: &str, rate_hz: u32, baud: u32) -> std::path::PathBuf {
    let path =
        std::env::temp_dir().join(format!("skybench-serve-{name}-{}.toml", std::process::id()));
    let text = common::wall_scene(&format!("serve-{name}"), rate_hz, Some(baud));
    std::fs::write(&path, text).expect("write scene");
    path
}

#[test]
fn serve_streams_decodable_frames_on_a_pty_and_stops_on_ctrl_c() {
    let scene = scene_file("pty", 50, 115200);
    let mut serve = Command::new(common::SKYBENCH);
    serve
        .args(["serve"])
        .arg(&scene)
        .args(["--rs400", "pty", "--duration", "30", "--stats"]);
    // An ordinary client: open the slave, raw 8N1, read for ~2 s.
    let (mut child, mut out, mut port) = common::spawn_serve_pty(serve);
    let mut dec = Decoder::new(&Profile::builtin());
    let mut readings = Vec::new();
    let t0 = Instant::now();
    let mut buf = [0u8; 512];
    // Blocking reads: frames arrive every 20 ms, so each read returns soon.
    while t0.elapsed() < Duration::from_secs(2) {
        match port.read(&mut buf) {
            Ok(0) | Err(_) => break,
            Ok(n) => readings.extend(dec.feed(&buf[..n])),
        }
    }
    // 50 Hz for 2 s, minus the start-up.
    assert!(
        readings.len() >= 80 && readings.len() <= 105,
        "{} frames",
        readings.len()
    );
    assert_eq!(dec.garbage_bytes(), 0);
    // Flying at the wall from 150 m: every return is a range in 100–150 m, decreasing.
    let ranges: Vec<f64> = readings.iter().filter_map(Reading::range_m).collect();
    assert!(ranges.len() > readings.len() / 2, "{readings:?}");
    assert!(
        ranges.iter().all(|r| (100.0..=150.0).contains(r)),
        "{ranges:?}"
    );
    assert!(ranges.first() > ranges.last());

    nix::sys::signal::kill(
        nix::unistd::Pid::from_raw(child.id() as i32),
        nix::sys::signal::Signal::SIGINT,
    )
    .expect("SIGINT");
    let mut rest = String::new();
    out.read_to_string(&mut rest).expect("summary");
    let status = child.wait().expect("wait");
    assert_eq!(status.code(), Some(130), "{rest}");
    assert!(rest.contains("end:        interrupted"), "{rest}");
    assert!(rest.contains("effective baud"), "{rest}");
    println!("{rest}");
    let _ = std::fs::remove_file(scene);
}

#[test]
fn serve_refuses_a_rate_the_line_cannot_carry() {
    let scene = scene_file("capacity", 200, 9600);
    let out = Command::new(common::SKYBENCH)
        .args(["serve"])
        .arg(&scene)
        .output()
        .expect("run serve");
    assert_eq!(out.status.code(), Some(2));
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(err.contains("200 Hz") && err.contains("9600 baud"), "{err}");
    let _ = std::fs::remove_file(scene);
}
