//! `skybench serve` over a real pty: a client opens the printed path, reads
//! and decodes frames; Ctrl-C ends it cleanly; a rate the line cannot carry is refused.

use std::io::{BufRead, BufReader, Read};
use std::os::fd::AsFd;
use std::process::{Command, Stdio};
use std::time::{Duration, Instant};

use skybench::rs400::{Decoder, Profile, Reading};

fn scene_file(name: &str, rate_hz: u32, baud: u32) -> std::path::PathBuf {
    let path =
        std::env::temp_dir().join(format!("skybench-serve-{name}-{}.toml", std::process::id()));
    let text = format!(
        r#"
name = "serve-{name}"
duration_s = 60
[vehicle]
position_m = [0, 0, -50]
[sensor]
rate_hz = {rate_hz}
line = {{ baud = {baud} }}
[[obstacles]]
name = "wall"
box = {{ size_m = [2, 200, 100] }}
position_m = [150, 0, -50]
[[mission.waypoints]]
position_m = [100, 0, -50]
"#
    );
    std::fs::write(&path, text).expect("write scene");
    path
}

#[test]
fn serve_streams_decodable_frames_on_a_pty_and_stops_on_ctrl_c() {
    let scene = scene_file("pty", 50, 115200);
    let mut child = Command::new(env!("CARGO_BIN_EXE_skybench"))
        .args(["serve"])
        .arg(&scene)
        .args(["--rs400", "pty", "--duration", "30", "--stats"])
        .stdout(Stdio::piped())
        .stderr(Stdio::null())
        .spawn()
        .expect("spawn serve");
    let mut out = BufReader::new(child.stdout.take().expect("stdout"));
    let mut first = String::new();
    out.read_line(&mut first).expect("read line");
    let path = first
        .strip_prefix("rs400: ")
        .and_then(|r| r.split_whitespace().next())
        .unwrap_or_else(|| panic!("unexpected first line {first:?}"))
        .to_string();

    // An ordinary client: open the slave, raw 8N1, read for ~2 s.
    let mut port = std::fs::OpenOptions::new()
        .read(true)
        .write(true)
        .open(&path)
        .expect("open pty");
    let mut t = nix::sys::termios::tcgetattr(port.as_fd()).expect("tcgetattr");
    nix::sys::termios::cfmakeraw(&mut t);
    nix::sys::termios::tcsetattr(port.as_fd(), nix::sys::termios::SetArg::TCSANOW, &t)
        .expect("tcsetattr");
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
    let out = Command::new(env!("CARGO_BIN_EXE_skybench"))
        .args(["serve"])
        .arg(&scene)
        .output()
        .expect("run serve");
    assert_eq!(out.status.code(), Some(2));
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(err.contains("200 Hz") && err.contains("9600 baud"), "{err}");
    let _ = std::fs::remove_file(scene);
}
