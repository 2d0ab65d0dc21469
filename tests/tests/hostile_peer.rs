//! A hostile local process on the vehicle link, end to end: a second socket that
//! sends setpoints, mode/speed/reposition commands and forged lockstep stamps
//! during a lockstep run with `test_fsw`, and a flight software that floods
//! garbage before it connects. The run belongs to its flight software: the flight
//! is the same as without the intruder, the intruder is named with its count, and
//! a flood costs bounded memory while what is kept reaches the evidence.

use std::net::{SocketAddr, UdpSocket};
use std::time::Duration;

use mavlink::dialects::common::{
    COMMAND_LONG_DATA, MavCmd, MavFrame, MavMessage, PositionTargetTypemask,
    SET_POSITION_TARGET_LOCAL_NED_DATA, SYSTEM_TIME_DATA,
};
use skybench::scene::Scene;
use skybench_e2e::open_field_scene;
use skybench_harness::runner::{
    EndReason, Observer, Ready, RunConfig, RunOutcome, Status, run_observed,
};

use crate::support::{scene_text as scene, test_fsw};

fn lockstep(args: &str) -> RunConfig {
    RunConfig {
        fsw: Some(test_fsw(args)),
        raw_log: true,
        ..RunConfig::default()
    }
}

fn command(command: MavCmd, p: [f32; 7]) -> MavMessage {
    MavMessage::COMMAND_LONG(COMMAND_LONG_DATA {
        param1: p[0],
        param2: p[1],
        param3: p[2],
        param4: p[3],
        param5: p[4],
        param6: p[5],
        param7: p[6],
        command,
        target_system: 1,
        target_component: 1,
        confirmation: 0,
    })
}

fn system_time(ms: u32) -> MavMessage {
    MavMessage::SYSTEM_TIME(SYSTEM_TIME_DATA {
        time_unix_usec: 0,
        time_boot_ms: ms,
    })
}

/// What the intruder sends at sim time `t_ms` (one tick is 20 ms): every tick a
/// setpoint north at 20 m/s and the next state's stamp (a plausible acknowledgement:
/// the link will have sent that state when it reads the datagram); every tenth tick
/// DO_SET_MODE (RTL), DO_REPOSITION and DO_CHANGE_SPEED; once, three forged stamps.
fn intrusion(t_ms: u32, first: bool) -> Vec<MavMessage> {
    let mut v = vec![
        MavMessage::SET_POSITION_TARGET_LOCAL_NED(SET_POSITION_TARGET_LOCAL_NED_DATA {
            time_boot_ms: t_ms + 20,
            vx: 20.0,
            type_mask: PositionTargetTypemask::from_bits_retain(4039),
            target_system: 1,
            target_component: 1,
            coordinate_frame: MavFrame::MAV_FRAME_LOCAL_NED,
            ..Default::default()
        }),
        system_time(t_ms + 20),
    ];
    if t_ms.is_multiple_of(200) {
        v.push(command(
            MavCmd::MAV_CMD_DO_SET_MODE,
            [157.0, 4.0, 5.0, 0.0, 0.0, 0.0, 0.0],
        ));
        v.push(command(
            MavCmd::MAV_CMD_DO_REPOSITION,
            [-1.0, 1.0, 0.0, f32::NAN, 52.28, 10.54, 150.0],
        ));
        v.push(command(
            MavCmd::MAV_CMD_DO_CHANGE_SPEED,
            [0.0, 30.0, -1.0, 0.0, 0.0, 0.0, 0.0],
        ));
    }
    if first {
        v.extend((0..3).map(|_| system_time(u32::MAX)));
    }
    v
}

/// An observer that, from sim time `from_ms` until `until_ms`, sends [`intrusion`]
/// from its own socket at every tick (the loop calls it between ticks: deterministic in
/// sim time; it stops before the run's end so the bench reads all it sent).
struct Intruder {
    sock: UdpSocket,
    bench: Option<SocketAddr>,
    from_ms: u32,
    until_ms: u32,
    sent: u64,
    seq: u8,
}

impl Intruder {
    fn new(from_ms: u32, until_ms: u32) -> Self {
        Intruder {
            sock: UdpSocket::bind("127.0.0.1:0").expect("bind intruder"),
            bench: None,
            from_ms,
            until_ms,
            sent: 0,
            seq: 0,
        }
    }

    fn addr(&self) -> SocketAddr {
        self.sock.local_addr().expect("addr")
    }
}

impl Observer for Intruder {
    fn ready(&mut self, info: &Ready) {
        // The FSW is told `udpout:127.0.0.1:PORT`: the intruder aims at the same port.
        self.bench = info
            .mavlink_peer
            .as_deref()
            .and_then(|p| p.strip_prefix("udpout:"))
            .and_then(|a| a.parse().ok());
    }

    fn status(&mut self, s: &Status) {
        let t_ms = (s.sim_time_s * 1e3).round() as u32;
        let Some(bench) = self.bench else { return };
        if !(self.from_ms..self.until_ms).contains(&t_ms) {
            return;
        }
        for m in intrusion(t_ms, t_ms == self.from_ms) {
            let mut buf = Vec::new();
            let h = mavlink::MavHeader {
                system_id: 1,
                component_id: 196,
                sequence: self.seq,
            };
            self.seq = self.seq.wrapping_add(1);
            if mavlink::write_v2_msg(&mut buf, h, &m).is_ok()
                && self.sock.send_to(&buf, bench).is_ok()
            {
                self.sent += 1;
            }
        }
    }
}

struct Quiet;
impl Observer for Quiet {}

/// The intruder's socket received nothing from the bench.
fn received_nothing(sock: &UdpSocket) -> bool {
    sock.set_nonblocking(true).expect("nonblocking");
    let mut buf = [0u8; 2048];
    sock.recv_from(&mut buf).is_err()
}

#[test]
fn an_intruder_on_the_link_changes_nothing_in_the_flight_and_is_named() {
    let s = scene(&open_field_scene(6.0));
    let cfg = lockstep("--mode turn --t1 1 --t2 2 --rate-dps 10");
    let clean = run_observed(&s, &cfg, &mut Quiet).expect("clean run");
    let mut intruder = Intruder::new(500, 5000);
    let o = run_observed(&s, &cfg, &mut intruder).expect("run with an intruder");
    assert_eq!(clean.reason, EndReason::Duration, "{clean:#?}");
    assert_eq!(o.reason, EndReason::Duration, "{:#?}", o.link_peer);
    assert!(intruder.sent > 500, "the intruder sent {}", intruder.sent);
    // Lockstep is deterministic: the same flight, pose for pose.
    assert_eq!(o.poses.len(), clean.poses.len());
    let first_diff = o.poses.iter().zip(&clean.poses).position(|(a, b)| a != b);
    assert_eq!(first_diff, None, "the intruder changed the flight");
    let (l, c) = (
        o.link_stats.as_ref().expect("link"),
        clean.link_stats.as_ref().expect("link"),
    );
    assert_eq!(l.setpoints_accepted, c.setpoints_accepted);
    assert!(l.command_results.is_empty(), "{:?}", l.command_results);
    assert_eq!(l.acks_untrusted, 0, "the intruder's stamps were looked at");
    assert!(
        received_nothing(&intruder.sock),
        "telemetry reached the intruder"
    );
    // Named: in the outcome, the summary line, and the evidence.
    let peer = o.link_peer.as_ref().expect("peer report");
    assert_eq!(peer.strangers.len(), 1, "{peer:?}");
    let st = &peer.strangers[0];
    assert_eq!(st.address, intruder.addr().to_string());
    assert_eq!(st.datagrams, intruder.sent);
    // Sent after the tick of 500 ms, read once the state of 520 ms was out.
    assert_eq!(st.first_sim_ms, Some(520));
    assert!(peer.changes.is_empty());
    let line = peer.describe_strangers().expect("summary");
    assert!(line.contains(&format!("{} sent {} datagrams", st.address, st.datagrams)));
    assert_eq!(
        o.mavlink_raw
            .iter()
            .filter(|r| r.name == "STRANGER" && r.decoded.contains(&st.address))
            .count() as u64,
        intruder.sent
    );
    let ev = write_and_read(&s, &o, "intruder");
    let meta = ev
        .metadata
        .get(skybench_harness::runner::record::LINK_PEER_METADATA_NAME)
        .expect("link peer metadata");
    assert_eq!(meta["stranger_datagrams"], intruder.sent.to_string());
    assert!(meta["strangers"].contains(&st.address), "{meta:?}");
    assert!(
        ev.logs
            .iter()
            .any(|l| l.text.contains(&format!("stranger {}", st.address))),
        "the evidence's log names the stranger"
    );
}

/// Lockstep gating survives forged stamps: 3 × SYSTEM_TIME(4294967295) and a plausible
/// stamp (the next state's) every tick from a second socket, and one
/// SYSTEM_TIME(4294967295) from the flight software's own socket. The flight software
/// hangs at 1 s: the run must stall there, not fly on on forged acknowledgements.
#[test]
fn forged_stamps_do_not_acknowledge_for_a_hung_flight_software() {
    let s = scene(&open_field_scene(6.0));
    let cfg = RunConfig {
        stall_timeout: Duration::from_secs(1),
        ..lockstep("--mode hang --t1 1 --forge-stamp-at 0.5")
    };
    let mut intruder = Intruder::new(200, 3000);
    let o = run_observed(&s, &cfg, &mut intruder).expect("run");
    assert_eq!(o.reason, EndReason::FswStalled, "{:#?}", o.link_peer);
    assert!(o.sim_time_s < 1.1, "flew on to {} s", o.sim_time_s);
    let l = o.link_stats.as_ref().expect("link");
    // The FSW's own forged stamp was looked at and refused; the intruder's never parsed.
    assert_eq!(l.acks_untrusted, 1, "{:?}", l.first_untrusted_ack);
    let first = l.first_untrusted_ack.as_ref().expect("first");
    assert_eq!(first.stamp_ms, u32::MAX);
    assert!(first.why.contains("ahead"), "{first:?}");
    let peer = o.link_peer.as_ref().expect("peer");
    // All it sent was counted but what it sent after the stalled tick (never read).
    let stalled_ms = (o.sim_time_s * 1e3).round() as u32;
    let unread = intrusion(stalled_ms, false).len() as u64;
    assert_eq!(peer.strangers[0].datagrams, intruder.sent - unread);
}

/// A flight software that floods garbage and never connects: the raw log keeps at
/// most its cap of it (counted past that), and what it keeps reaches the outcome
/// (hence the evidence) although sim time never started.
#[test]
fn a_garbage_flood_before_connect_is_capped_and_reaches_the_evidence() {
    use skybench::link::{RAW_BEFORE_START_CAP_BYTES, RAW_REJECTED_CAP_BYTES};
    let s = scene(&open_field_scene(6.0));
    let cfg = RunConfig {
        connect_timeout: Duration::from_secs(2),
        ..lockstep("--mode flood")
    };
    let o = run_observed(&s, &cfg, &mut Quiet).expect("run");
    assert_eq!(o.reason, EndReason::FswNeverConnected);
    let l = o.link_stats.as_ref().expect("link");
    let kept: usize = o
        .mavlink_raw
        .iter()
        .map(|r| std::mem::size_of_val(r) + r.bytes.len() + r.name.len() + r.decoded.len())
        .sum();
    let wire: u64 = o.mavlink_raw.iter().map(|r| r.bytes.len() as u64).sum();
    println!(
        "flood: {} garbage bytes received, {} records ({kept} B) kept, {} records ({} B) \
         dropped",
        l.garbage_bytes,
        o.mavlink_raw.len(),
        l.raw_log_dropped,
        l.raw_log_dropped_bytes
    );
    assert!(
        o.mavlink_raw.iter().any(|r| r.name == "GARBAGE"),
        "nothing kept"
    );
    assert!(
        kept <= RAW_BEFORE_START_CAP_BYTES.min(RAW_REJECTED_CAP_BYTES) + 4096,
        "{kept} B kept"
    );
    assert!(l.raw_log_dropped > 0, "a 2 s flood exceeds the cap: {l:?}");
    assert!(o.mavlink_raw.iter().any(|r| r.name == "RAW_LOG_DROPPED"));
    // Every byte is accounted for: kept or counted as dropped.
    assert!(wire + l.raw_log_dropped_bytes >= l.garbage_bytes);
}

/// Writes the outcome's evidence and reads it back.
fn write_and_read(
    s: &Scene,
    o: &RunOutcome,
    name: &str,
) -> skybench_harness::evidence::EvidenceFile {
    let dir = std::env::temp_dir().join(format!(
        "skybench-e2e-hostile-{name}-{}",
        std::process::id()
    ));
    std::fs::create_dir_all(&dir).expect("dir");
    let scene_path = dir.join("scene.toml");
    std::fs::write(&scene_path, open_field_scene(6.0)).expect("scene");
    let mcap = dir.join("run.mcap");
    skybench_harness::runner::record::write_evidence(&mcap, &scene_path, s, o).expect("record");
    let ev = skybench_harness::evidence::read_evidence(&mcap).expect("read");
    let _ = std::fs::remove_dir_all(dir);
    ev
}

/// A flight software that reopens its MAVLink socket (a new source port) mid-run is
/// adopted again: the runner told the link its pid, and the new socket is that
/// process's. The change is named in the outcome.
#[test]
fn a_flight_software_that_reopens_its_mavlink_socket_is_adopted_again() {
    let s = scene(&open_field_scene(4.0));
    let cfg = RunConfig {
        stall_timeout: Duration::from_secs(2),
        ..lockstep("--mode follow-mission --reopen-mavlink-at 1")
    };
    let o = run_observed(&s, &cfg, &mut Quiet).expect("run");
    assert_eq!(o.reason, EndReason::Duration, "{:#?}", o.link_peer);
    let peer = o.link_peer.as_ref().expect("peer");
    assert_eq!(peer.changes.len(), 1, "{peer:?}");
    assert!(peer.changes[0].why.contains("flight software"), "{peer:?}");
    assert_eq!(peer.stranger_datagrams, 0, "{peer:?}");
    assert_eq!(peer.peer.as_deref(), Some(peer.changes[0].to.as_str()));
}

/// `skybench run`'s console summary and `--json` name the stranger: a paced run (3 s of
/// wall time) on a fixed port, an intruder sending setpoints to it from 1 s on.
#[test]
fn skybench_run_names_the_stranger_in_its_summary_and_json() {
    let exe = std::env::current_exe().expect("test executable");
    let bin = exe
        .parent()
        .and_then(std::path::Path::parent)
        .map(|d| d.join("skybench"))
        .expect("target directory");
    assert!(
        bin.is_file(),
        "the skybench binary is not at {}: `cargo test --workspace` builds it, or run \
         `cargo build -p skybench-harness --bin skybench` first",
        bin.display()
    );
    let dir = std::env::temp_dir().join(format!("skybench-e2e-hostile-cli-{}", std::process::id()));
    std::fs::create_dir_all(&dir).expect("dir");
    let scene_path = dir.join("scene.toml");
    std::fs::write(&scene_path, open_field_scene(3.0)).expect("scene");
    let json = dir.join("run.json");
    let port = UdpSocket::bind("127.0.0.1:0")
        .and_then(|s| s.local_addr())
        .expect("free port")
        .port();
    let child = std::process::Command::new(&bin)
        .arg("run")
        .arg(&scene_path)
        .arg("--fsw")
        .arg(format!(
            "{} --rs400 {{rs400}} --mavlink {{mavlink}} --mode follow-mission",
            env!("CARGO_BIN_EXE_test_fsw")
        ))
        .args(["--clock", "realtime", "--mavlink"])
        .arg(format!("udpin:127.0.0.1:{port}"))
        .arg("--json")
        .arg(&json)
        .stdout(std::process::Stdio::piped())
        .stderr(std::process::Stdio::piped())
        .spawn()
        .expect("skybench runs");
    let intruder = UdpSocket::bind("127.0.0.1:0").expect("intruder");
    std::thread::sleep(Duration::from_millis(1500));
    let mut sent = 0;
    for t in 0..20 {
        let mut buf = Vec::new();
        let h = mavlink::MavHeader {
            system_id: 1,
            component_id: 196,
            sequence: t as u8,
        };
        mavlink::write_v2_msg(&mut buf, h, &intrusion(t * 20, false)[0]).expect("encode");
        if intruder.send_to(&buf, ("127.0.0.1", port)).is_ok() {
            sent += 1;
        }
        std::thread::sleep(Duration::from_millis(10));
    }
    let out = child.wait_with_output().expect("skybench ends");
    let stdout = String::from_utf8_lossy(&out.stdout);
    let who = intruder.local_addr().expect("addr").to_string();
    let line = stdout
        .lines()
        .find(|l| l.trim_start().starts_with("strangers:"))
        .unwrap_or_else(|| panic!("no strangers line:\n{stdout}"));
    assert!(
        line.contains(&format!("{who} sent {sent} datagrams")),
        "{line}"
    );
    assert!(stdout.contains("  peer:       udp 127.0.0.1:"), "{stdout}");
    let v: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(&json).expect("json")).expect("parses");
    assert_eq!(v["link_peer"]["stranger_datagrams"], sent);
    assert_eq!(v["link_peer"]["strangers"][0]["address"], who.as_str());
    let _ = std::fs::remove_dir_all(dir);
}
