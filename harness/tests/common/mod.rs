//! Helpers the harness's command-line tests share: the e2e crate's test flight software,
//! fresh temporary directories, the wall scene `skybench serve` is tried on and the pty it
//! prints.
#![allow(dead_code)]

use std::fs::File;
use std::io::{BufRead, BufReader};
use std::os::fd::AsFd;
use std::path::{Path, PathBuf};
use std::process::{Child, ChildStdout, Command, Stdio};

/// The `skybench` binary under test.
pub const SKYBENCH: &str = env!("CARGO_BIN_EXE_skybench");

/// The e2e crate's test flight software, next to skybench in the target dir (built on demand).
pub fn test_fsw() -> PathBuf {
    let dir = Path::new(SKYBENCH)
        .parent()
        .map(Path::to_path_buf)
        .unwrap_or_default();
    let bin = dir.join("test_fsw");
    if !bin.is_file() {
        let cargo = std::env::var("CARGO").unwrap_or_else(|_| "cargo".into());
        let st = Command::new(cargo)
            .args(["build", "-p", "skybench-e2e", "--bin", "test_fsw"])
            .status();
        assert!(st.is_ok_and(|s| s.success()), "building test_fsw failed");
    }
    bin
}

/// The `--fsw` command line of the test flight software flying the mission.
pub fn fsw_cmd() -> String {
    format!(
        "{} --rs400 {{rs400}} --baud {{baud}} --mavlink {{mavlink}} --mode follow-mission",
        test_fsw().display()
    )
}

/// `skybench ARGS` run to its end: the exit code and stdout + stderr.
pub fn skybench(args: &[&str]) -> (i32, String) {
    let out = Command::new(SKYBENCH)
        .args(args)
        .output()
        .expect("run skybench");
    (
        out.status.code().unwrap_or(-1),
        String::from_utf8_lossy(&out.stdout).into_owned() + &String::from_utf8_lossy(&out.stderr),
    )
}

/// A path as a command-line argument (the tests' temp paths are UTF-8).
pub fn arg(p: &Path) -> &str {
    p.to_str().unwrap_or("")
}

/// A fresh, empty `skybench-{prefix}-{pid}-{name}` in the system temp dir.
///
/// Each test file passes its own `prefix`: all of them run at once in one test binary
/// (one pid), so their directories must not collide (nor those of two runs, hence the pid).
pub fn temp_dir(prefix: &str, name: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("skybench-{prefix}-{}-{name}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).expect("temp dir");
    d
}

/// A scene flown at a wide wall 150 m ahead, the sensor at `rate_hz` (and the line at
/// `line_baud`, if given), for a minute: long enough for any `serve` test.
pub fn wall_scene(name: &str, rate_hz: u32, line_baud: Option<u32>) -> String {
    let line = line_baud.map_or(String::new(), |b| format!("line = {{ baud = {b} }}\n"));
    format!(
        r#"
name = "{name}"
duration_s = 60
[vehicle]
position_m = [0, 0, -50]
[sensor]
rate_hz = {rate_hz}
{line}[[obstacles]]
name = "wall"
box = {{ size_m = [2, 200, 100] }}
position_m = [150, 0, -50]
[[mission.waypoints]]
position_m = [100, 0, -50]
"#
    )
}

/// Spawns `serve` (a `skybench serve …` command) with its stdout piped and stderr
/// dropped, and opens the pty it prints (see [`open_served_pty`]): the child, the rest of
/// its stdout and the client's end of the line.
pub fn spawn_serve_pty(mut serve: Command) -> (Child, BufReader<ChildStdout>, File) {
    let mut child = serve
        .stdout(Stdio::piped())
        .stderr(Stdio::null())
        .spawn()
        .expect("spawn serve");
    let mut out = BufReader::new(child.stdout.take().expect("stdout"));
    let port = open_served_pty(&mut out);
    (child, out, port)
}

/// Reads the first line `skybench serve` prints (`rs400: PATH …`) from its stdout and
/// opens PATH as an ordinary client does: read and write, raw 8N1.
pub fn open_served_pty(stdout: &mut impl BufRead) -> File {
    let mut first = String::new();
    stdout.read_line(&mut first).expect("read line");
    let path = first
        .strip_prefix("rs400: ")
        .and_then(|r| r.split_whitespace().next())
        .unwrap_or_else(|| panic!("unexpected first line {first:?}"))
        .to_string();
    let port = std::fs::OpenOptions::new()
        .read(true)
        .write(true)
        .open(&path)
        .expect("open pty");
    let mut t = nix::sys::termios::tcgetattr(port.as_fd()).expect("tcgetattr");
    nix::sys::termios::cfmakeraw(&mut t);
    nix::sys::termios::tcsetattr(port.as_fd(), nix::sys::termios::SetArg::TCSANOW, &t)
        .expect("tcsetattr");
    port
}
