//! Realtime RS400 bytes in the evidence: a client on the pty of `skybench serve --record`
//! reads frames and sends a host command; the file's `/rs400/raw` holds both directions
//! with their times, the frames decode, and the command is there as sent.

use std::io::{Read, Write};
use std::process::Command;
use std::time::{Duration, Instant};

use skybench::rs400::{Decoder, Profile};

use crate::common;

#[test]
fn serve_record_keeps_realtime_line_bytes_both_ways() {
    let dir = common::temp_dir("evidence-stream-rs400", "record");
    let scene = dir.join("scene.toml");
    std::fs::write(&scene, common::wall_scene("serve-rs400-record", 50, None))
        .expect("write scene");
    let rec = dir.join("serve.mcap");
    let mut serve = Command::new(common::SKYBENCH);
    serve
        .arg("serve")
        .arg(&scene)
        .args(["--duration", "3", "--record"])
        .arg(&rec);
    let (mut child, mut out, mut port) = common::spawn_serve_pty(serve);
    let mut received = Vec::new();
    let mut buf = [0u8; 512];
    let t0 = Instant::now();
    let mut sent = false;
    while t0.elapsed() < Duration::from_millis(1500) {
        if !sent && t0.elapsed() > Duration::from_millis(500) {
            // A rate command the device accepts: it must appear in the file as sent.
            port.write_all(b"R20\r").expect("write command");
            sent = true;
        }
        match port.read(&mut buf) {
            Ok(0) | Err(_) => break,
            Ok(n) => received.extend_from_slice(&buf[..n]),
        }
    }
    drop(port);
    let mut rest = String::new();
    out.read_to_string(&mut rest).expect("summary");
    let status = child.wait().expect("wait");
    assert!(status.success(), "{status:?} {rest}");

    let bytes = std::fs::read(&rec).expect("read mcap");
    let mut to_fsw = Vec::new();
    let mut from_fsw = Vec::new();
    let mut command_t = None;
    for m in mcap::MessageStream::new(&bytes).expect("mcap stream") {
        let m = m.expect("mcap message");
        if m.channel.topic != "/rs400/raw" {
            continue;
        }
        let v: serde_json::Value = serde_json::from_slice(&m.data).expect("json");
        let data = skybench_harness::evidence::base64_decode(
            v["data_base64"].as_str().expect("data_base64"),
        )
        .expect("base64");
        if v["direction"] == "from_fsw" {
            command_t = Some(m.log_time);
        }
        match v["direction"].as_str() {
            Some("to_fsw") => to_fsw.extend_from_slice(&data),
            Some("from_fsw") => from_fsw.extend_from_slice(&data),
            other => panic!("direction {other:?}"),
        }
    }
    assert_eq!(from_fsw, b"R20\r", "host bytes as sent");
    // Sent ~0.5 s after the client opened the line, within the 3 s session. Only the
    // session bounds it: how far serve's clock had run when the client wrote depends on
    // the machine's load (a clean CI run at load 6 logged it at 17 ms).
    let command_t = command_t.expect("command time");
    assert!(
        (1..3_000_000_000).contains(&command_t),
        "command at {command_t} ns"
    );
    // Everything the client read went over the line and is in the file (the file also
    // holds what was written after the client stopped reading, until it closed).
    assert!(received.len() > 100, "{} bytes read", received.len());
    assert!(
        to_fsw.len() >= received.len(),
        "{} recorded < {} read",
        to_fsw.len(),
        received.len()
    );
    assert_eq!(to_fsw.get(..received.len()), Some(&received[..]));
    let mut dec = Decoder::new(&Profile::builtin());
    let frames = dec.feed(&to_fsw);
    // At least every frame the client read (≈ 45 in 1.5 s on a quiet machine; fewer
    // when a loaded machine starts the session late, so no fixed count).
    let read_frames = Decoder::new(&Profile::builtin()).feed(&received).len();
    assert!(
        frames.len() >= read_frames && read_frames > 10,
        "{} frames recorded, {read_frames} read",
        frames.len()
    );
    assert_eq!(dec.garbage_bytes(), 0);
    let ev = skybench_harness::evidence::read_evidence(&rec).expect("read_evidence");
    assert!(!ev.frames.is_empty(), "no decoded frames");
    let _ = std::fs::remove_dir_all(dir);
}
