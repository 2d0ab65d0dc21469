//! MAVLink 2 signing on the vehicle link, over real loopback UDP: with a key the
//! link takes only frames signed with it and fresh, and signs all it sends. The
//! peer here signs (and checks) with its own code on `sha2`, not the bench's.
#![allow(deprecated)]

use std::time::{Duration, SystemTime, UNIX_EPOCH};

use crate::link_common::{Peer, pair, poll, tel};
use mavlink::dialects::common::*;
use mavlink::{MavHeader, Message};
use sha2::{Digest, Sha256};
use skybench::link::{LinkConfig, LinkEvent, SigningKey, VehicleLink};

const PASSPHRASE: &str = "skybench signing test";

fn key() -> [u8; 32] {
    // MAVProxy's `signing setup PASSPHRASE`.
    Sha256::digest(PASSPHRASE.as_bytes()).into()
}

fn signed_link() -> (VehicleLink, Peer) {
    pair(LinkConfig {
        raw_log: true,
        signing_key: Some(SigningKey::from_passphrase(PASSPHRASE)),
        ..LinkConfig::default()
    })
}

/// Now in signing units (10 µs since 2015-01-01 UTC).
fn now_ts() -> u64 {
    let us = SystemTime::now()
        .duration_since(UNIX_EPOCH)
        .expect("clock after 1970")
        .as_micros() as u64;
    (us - 1_420_070_400_000_000) / 10
}

/// `msg` as the flight software's frame (system 1, component 196), signed with `key`
/// at `ts` on link `link_id` — or unsigned with `key = None`.
fn frame(msg: &MavMessage, seq: u8, key: Option<&[u8; 32]>, link_id: u8, ts: u64) -> Vec<u8> {
    let header = MavHeader {
        system_id: 1,
        component_id: 196,
        sequence: seq,
    };
    let mut f = Vec::new();
    mavlink::write_v2_msg(&mut f, header, msg).expect("encode");
    let Some(key) = key else {
        return f;
    };
    let crc_end = 10 + usize::from(f[1]);
    f.truncate(crc_end);
    f[2] |= 0x01;
    let crc = mavlink::calculate_crc(&f[1..], MavMessage::extra_crc(msg.message_id()));
    f.extend_from_slice(&crc.to_le_bytes());
    f.push(link_id);
    f.extend_from_slice(&ts.to_le_bytes()[..6]);
    let mut h = Sha256::new();
    h.update(key);
    h.update(&f);
    f.extend_from_slice(&h.finalize()[..6]);
    f
}

fn velocity(t: u32) -> MavMessage {
    MavMessage::SET_POSITION_TARGET_LOCAL_NED(SET_POSITION_TARGET_LOCAL_NED_DATA {
        time_boot_ms: t,
        vx: 15.0,
        type_mask: PositionTargetTypemask::from_bits_retain(0x0DC7),
        target_system: 1,
        target_component: 1,
        coordinate_frame: MavFrame::MAV_FRAME_LOCAL_NED,
        ..Default::default()
    })
}

fn heartbeat() -> MavMessage {
    MavMessage::HEARTBEAT(HEARTBEAT_DATA::default())
}

fn setpoints(ev: &[LinkEvent]) -> usize {
    ev.iter()
        .filter(|e| matches!(e, LinkEvent::Setpoint(_)))
        .count()
}

/// The signed peer locks the link with a signed heartbeat and gets the first state.
fn lock(link: &mut VehicleLink, fsw: &Peer, ts: &mut u64) {
    *ts += 1;
    fsw.send_raw(&frame(&heartbeat(), 0, Some(&key()), 3, *ts));
    poll(link);
    assert!(
        link.peer_report().peer.is_some(),
        "the signed peer locked nothing"
    );
    link.tick(&tel(0, 0.0));
}

#[test]
fn with_a_key_only_frames_signed_with_it_take_effect_and_the_rest_are_counted() {
    let (mut link, fsw) = signed_link();
    let mut ts = now_ts();
    lock(&mut link, &fsw, &mut ts);
    // Signed with the key: applied, and it acknowledges the state it carries.
    ts += 1;
    fsw.send_raw(&frame(&velocity(0), 1, Some(&key()), 3, ts));
    let ev = poll(&mut link);
    assert_eq!(setpoints(&ev), 1, "a correctly signed setpoint: {ev:?}");
    assert!(link.fsw_acknowledged(0));
    // Unsigned, and signed with another key: nothing happens, each is counted.
    link.tick(&tel(20, 0.0));
    fsw.send_raw(&frame(&velocity(20), 2, None, 3, 0));
    let other: [u8; 32] = Sha256::digest(b"another key").into();
    ts += 1;
    fsw.send_raw(&frame(&velocity(20), 3, Some(&other), 3, ts));
    let ev = poll(&mut link);
    let ev2 = link.poll_timeout(Duration::from_millis(50));
    assert_eq!(setpoints(&ev) + setpoints(&ev2), 0, "{ev:?} {ev2:?}");
    assert!(
        !link.fsw_acknowledged(20),
        "an unverified frame acknowledged a state"
    );
    let s = link.stats();
    assert_eq!(s.setpoints_accepted, 1);
    assert_eq!(s.signing.unsigned, 1, "{:?}", s.signing);
    assert_eq!(s.signing.bad_signature, 1, "{:?}", s.signing);
    assert_eq!(s.signing.verified, 2, "{:?}", s.signing);
    assert_eq!(
        s.signing.key_fingerprint.as_deref(),
        Some(&SigningKey::from_passphrase(PASSPHRASE).fingerprint()[..])
    );
    // Not messages of the flight software, but kept in the raw log with their bytes.
    assert_eq!(s.messages_in.get("SET_POSITION_TARGET_LOCAL_NED"), Some(&1));
    let raw = link.drain_raw_log();
    for kind in ["UNSIGNED", "BAD_SIGNATURE"] {
        let r = raw
            .iter()
            .find(|r| r.name == kind)
            .unwrap_or_else(|| panic!("no {kind} record"));
        assert!(!r.bytes.is_empty());
        assert!(r.decoded.contains("SET_POSITION_TARGET_LOCAL_NED"), "{r:?}");
    }
    // The key never appears, in any form, in what the link reports.
    let text = format!("{raw:?} {:?}", link.stats());
    let hex: String = key().iter().map(|b| format!("{b:02x}")).collect();
    assert!(!text.contains(&hex) && !text.contains(PASSPHRASE));
}

#[test]
fn a_replayed_signed_frame_is_dropped_and_counted() {
    let (mut link, fsw) = signed_link();
    let mut ts = now_ts();
    lock(&mut link, &fsw, &mut ts);
    ts += 1;
    let f = frame(&velocity(0), 1, Some(&key()), 3, ts);
    fsw.send_raw(&f);
    assert_eq!(setpoints(&poll(&mut link)), 1);
    // The same bytes again (a captured frame), and an older timestamp on the stream.
    fsw.send_raw(&f);
    fsw.send_raw(&frame(&velocity(0), 2, Some(&key()), 3, ts - 5));
    // A new stream (another link id) that starts two minutes in the past.
    fsw.send_raw(&frame(&velocity(0), 3, Some(&key()), 9, ts - 12_000_000));
    let ev = poll(&mut link);
    let ev2 = link.poll_timeout(Duration::from_millis(50));
    assert_eq!(setpoints(&ev) + setpoints(&ev2), 0, "{ev:?} {ev2:?}");
    assert_eq!(
        link.stats().signing.replayed,
        3,
        "{:?}",
        link.stats().signing
    );
    assert_eq!(link.stats().setpoints_accepted, 1);
    assert!(link.drain_raw_log().iter().any(|r| r.name == "REPLAYED"));
    // A newer timestamp on the stream is fine again.
    ts += 1;
    fsw.send_raw(&frame(&velocity(0), 4, Some(&key()), 3, ts));
    assert_eq!(setpoints(&poll(&mut link)), 1);
}

#[test]
fn the_bench_signs_every_frame_it_sends_with_the_key_and_fresh_increasing_timestamps() {
    let (mut link, fsw) = signed_link();
    let mut ts = now_ts();
    let start = ts;
    lock(&mut link, &fsw, &mut ts);
    link.tick(&tel(20, 0.0));
    link.send_heartbeat_now();
    std::thread::sleep(Duration::from_millis(20));
    let mut frames = Vec::new();
    let mut buf = [0u8; 65536];
    while let Ok((n, _)) = fsw.sock.recv_from(&mut buf) {
        let mut at = 0;
        while at < n {
            let d = &buf[at..n];
            assert_eq!(d[0], 0xFD, "not a MAVLink 2 frame");
            assert_eq!(d[2] & 0x01, 0x01, "a frame without the signed flag");
            let len = 10 + usize::from(d[1]) + 2 + 13;
            frames.push(d[..len].to_vec());
            at += len;
        }
    }
    assert!(frames.len() > 5, "{} frames", frames.len());
    let mut last = 0u64;
    for f in &frames {
        let n = f.len();
        let mut h = Sha256::new();
        h.update(key());
        h.update(&f[..n - 6]);
        assert_eq!(&h.finalize()[..6], &f[n - 6..], "a bad signature");
        // The CRC covers the header with its flag.
        let id = u32::from(f[7]) | u32::from(f[8]) << 8 | u32::from(f[9]) << 16;
        let crc_end = 10 + usize::from(f[1]);
        let crc = mavlink::calculate_crc(&f[1..crc_end], MavMessage::extra_crc(id));
        assert_eq!(crc.to_le_bytes(), f[crc_end..crc_end + 2]);
        let mut t = [0u8; 8];
        t[..6].copy_from_slice(&f[n - 12..n - 6]);
        let t = u64::from_le_bytes(t);
        assert!(t > last, "timestamps not increasing: {t} after {last}");
        // Wall clock, not sim time: within a minute of now.
        assert!(
            t + 6_000_000 > start && t < now_ts() + 6_000_000,
            "{t} vs {start}"
        );
        last = t;
    }
}

#[test]
fn an_unsigned_or_stale_sender_cannot_take_the_link_and_a_signed_stranger_is_still_a_stranger() {
    let (mut link, fsw) = signed_link();
    let intruder = fsw.another();
    // First to speak, unsigned: it does not become the peer.
    intruder.send_raw(&frame(&heartbeat(), 0, None, 0, 0));
    poll(&mut link);
    assert!(
        link.peer_report().peer.is_none(),
        "{:?}",
        link.peer_report()
    );
    assert_eq!(link.stats().signing.unsigned, 1);
    // Nor does one replaying a stale signed frame (captured two minutes ago).
    let stale = frame(&heartbeat(), 0, Some(&key()), 3, now_ts() - 12_000_000);
    intruder.send_raw(&stale);
    poll(&mut link);
    assert!(
        link.peer_report().peer.is_none(),
        "{:?}",
        link.peer_report()
    );
    assert_eq!(link.stats().signing.replayed, 1);
    let mut ts = now_ts();
    lock(&mut link, &fsw, &mut ts);
    assert_eq!(
        link.peer_report().peer.as_deref(),
        Some(&format!("udp {}", fsw.addr())[..])
    );
    // Correctly signed, from another address: the lock comes first.
    ts += 1;
    intruder.send_raw(&frame(&velocity(0), 1, Some(&key()), 5, ts));
    assert_eq!(setpoints(&poll(&mut link)), 0);
    assert_eq!(link.peer_report().stranger_datagrams, 1);
}

#[test]
fn without_a_key_signed_frames_are_accepted_unverified() {
    let (mut link, fsw) = pair(LinkConfig::default());
    let other: [u8; 32] = Sha256::digest(b"whatever").into();
    fsw.send_raw(&frame(&heartbeat(), 0, Some(&other), 3, 1));
    poll(&mut link);
    link.tick(&tel(0, 0.0));
    fsw.send_raw(&frame(&velocity(0), 1, Some(&other), 3, 1));
    assert_eq!(setpoints(&poll(&mut link)), 1);
    assert_eq!(
        link.stats().signing,
        skybench::link::SigningStats::default()
    );
}

#[test]
fn a_key_file_is_hex_or_a_passphrase_and_a_bad_one_names_its_path() {
    let dir = std::env::temp_dir().join(format!("skybench-link-signing-{}", std::process::id()));
    std::fs::create_dir_all(&dir).expect("temp dir");
    let hex = dir.join("hex.key");
    let h: String = key().iter().map(|b| format!("{b:02x}")).collect();
    std::fs::write(&hex, format!("{h}\n")).expect("write");
    let pass = dir.join("pass.key");
    std::fs::write(&pass, format!("{PASSPHRASE}\n")).expect("write");
    let want = SigningKey::from_passphrase(PASSPHRASE);
    assert_eq!(SigningKey::from_file(&hex).expect("hex key"), want);
    assert_eq!(SigningKey::from_file(&pass).expect("passphrase"), want);
    let empty = dir.join("empty.key");
    std::fs::write(&empty, "\n").expect("write");
    for (p, what) in [
        (empty.clone(), "empty"),
        (dir.join("missing.key"), "not found"),
        (dir.clone(), "not a regular file"),
    ] {
        let e = SigningKey::from_file(&p).expect_err("a bad key file");
        let m = e.to_string();
        assert!(
            m.contains(&p.display().to_string()) && m.contains(what),
            "{m}"
        );
    }
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn over_tcp_a_signed_frame_split_across_reads_counts_and_an_unsigned_one_does_not() {
    use std::io::{Read, Write};
    let mut link = VehicleLink::open(LinkConfig {
        address: "tcpin:127.0.0.1:0".into(),
        signing_key: Some(SigningKey::from_passphrase(PASSPHRASE)),
        ..LinkConfig::default()
    })
    .expect("open");
    let skybench::link::LinkAddress::TcpIn { port, .. } = link.address().clone() else {
        panic!("not tcpin")
    };
    let mut s = std::net::TcpStream::connect(("127.0.0.1", port)).expect("connect");
    s.set_read_timeout(Some(Duration::from_millis(500)))
        .expect("timeout");
    // Bounded waits, generous for a loaded machine.
    let deadline = std::time::Instant::now() + Duration::from_secs(3);
    while link.peer_report().peer.is_none() && std::time::Instant::now() < deadline {
        link.poll_timeout(Duration::from_millis(20));
    }
    link.tick(&tel(0, 0.0));
    // The bench's first bytes are a signed frame.
    let mut head = [0u8; 3];
    s.read_exact(&mut head).expect("bench frame");
    assert_eq!((head[0], head[2] & 1), (0xFD, 1), "{head:?}");
    let mut ts = now_ts();
    ts += 1;
    let signed = frame(&velocity(0), 0, Some(&key()), 2, ts);
    let (a, b) = signed.split_at(signed.len() - 4);
    s.write_all(a).expect("write");
    link.poll_timeout(Duration::from_millis(50));
    s.write_all(b).expect("write");
    s.write_all(&frame(&velocity(0), 1, None, 2, 0))
        .expect("write");
    s.write_all(&signed).expect("write");
    let mut n = 0;
    let deadline = std::time::Instant::now() + Duration::from_secs(3);
    while link.stats().signing.refused() + link.stats().signing.verified < 3
        && std::time::Instant::now() < deadline
    {
        n += setpoints(&link.poll_timeout(Duration::from_millis(20)));
    }
    n += setpoints(&link.poll());
    assert_eq!(n, 1);
    let st = &link.stats().signing;
    assert_eq!((st.verified, st.unsigned, st.replayed), (1, 1, 1), "{st:?}");
}

#[test]
fn a_scene_names_its_key_file_relative_to_itself_and_loads_without_it() {
    let dir = std::env::temp_dir().join(format!(
        "skybench-link-signing-scene-{}",
        std::process::id()
    ));
    std::fs::create_dir_all(&dir).expect("temp dir");
    let base = std::fs::read_to_string(
        std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../scenes/paper/fig14-short.toml"),
    )
    .expect("fig14");
    let scene = dir.join("signed.toml");
    std::fs::write(
        &scene,
        format!("{base}\n[bench]\nsigning_key_file = \"k.key\"\n"),
    )
    .expect("write");
    std::fs::write(dir.join("k.key"), format!("{PASSPHRASE}\n")).expect("write");
    let s = skybench::scene::load_file(&scene).expect("loads");
    let path = s.bench.signing_key_file.clone().expect("key file");
    assert_eq!(path, dir.join("k.key"));
    assert_eq!(
        SigningKey::from_file(&path).expect("key"),
        SigningKey::from_passphrase(PASSPHRASE)
    );
    // Without the key file the scene still loads (a scene unpacked from evidence, which
    // never holds the key): the run is what reads it.
    std::fs::remove_file(dir.join("k.key")).expect("rm");
    let s = skybench::scene::load_file(&scene).expect("loads without its key file");
    assert_eq!(s.bench.signing_key_file, Some(dir.join("k.key")));
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn the_signed_fuzz_seed_is_verified_replay_refused() {
    // Packed by pymavlink, signed in Python (not the bench's code); timestamps near 2^48
    // stay fresh.
    let seed = std::fs::read(
        std::path::Path::new(env!("CARGO_MANIFEST_DIR"))
            .join("../fuzz/corpus/mavlink_link/signed-future-timestamps"),
    )
    .expect("seed");
    let mut link = VehicleLink::open(LinkConfig {
        address: "udpin:127.0.0.1:0".into(),
        signing_key: Some(SigningKey::from_passphrase("fuzz")),
        ..LinkConfig::default()
    })
    .expect("open");
    link.tick(&tel(0, 0.0));
    let ev = link.ingest(&seed[1..], false);
    assert_eq!(setpoints(&ev), 1, "{ev:?}");
    let s = &link.stats().signing;
    assert_eq!((s.verified, s.replayed), (2, 1), "{s:?}");
}
