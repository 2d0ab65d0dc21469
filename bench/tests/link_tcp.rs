//! Vehicle link over TCP (`tcpin:` on an ephemeral port) against a peer that
//! uses the mavlink crate's own `tcpout:` connection.
#![allow(deprecated)]

use crate::link_common as common;

use std::sync::mpsc;
use std::time::{Duration, Instant};

use mavlink::MavConnection;
use mavlink::dialects::common::*;
use skybench::link::{Command, LinkAddress, LinkConfig, LinkEvent, SpeedKind, VehicleLink};

#[test]
fn tcp_peer_gets_heartbeat_and_its_command_is_acknowledged() {
    let cfg = LinkConfig {
        address: "tcpin:127.0.0.1:0".into(),
        ..LinkConfig::default()
    };
    let mut link = VehicleLink::open(cfg).expect("open");
    let LinkAddress::TcpIn { port, .. } = link.address().clone() else {
        panic!("not tcpin")
    };
    assert_eq!(link.peer_address(), format!("tcpout:127.0.0.1:{port}"));
    let (tx, rx) = mpsc::channel();
    // The crate's connection blocks in recv: run it on its own thread and
    // report back through a channel so the test can never hang.
    std::thread::spawn(move || {
        let conn = match mavlink::connect::<MavMessage>(&format!("tcpout:127.0.0.1:{port}")) {
            Ok(c) => c,
            Err(e) => {
                let _ = tx.send(Err(format!("connect: {e}")));
                return;
            }
        };
        let mut saw_heartbeat = false;
        let header = mavlink::MavHeader {
            system_id: 1,
            component_id: 196,
            sequence: 0,
        };
        loop {
            match conn.recv() {
                Ok((_h, MavMessage::HEARTBEAT(_))) if !saw_heartbeat => {
                    saw_heartbeat = true;
                    let cmd = MavMessage::COMMAND_LONG(COMMAND_LONG_DATA {
                        param1: 1.0,
                        param2: 14.0,
                        command: MavCmd::MAV_CMD_DO_CHANGE_SPEED,
                        target_system: 1,
                        target_component: 1,
                        ..Default::default()
                    });
                    if conn.send(&header, &cmd).is_err() {
                        let _ = tx.send(Err("send".to_string()));
                        return;
                    }
                }
                Ok((_h, MavMessage::COMMAND_ACK(a))) => {
                    let _ = tx.send(Ok(a.result));
                    return;
                }
                Ok(_) => {}
                Err(e) => {
                    let _ = tx.send(Err(format!("recv: {e}")));
                    return;
                }
            }
        }
    });
    let deadline = Instant::now() + Duration::from_secs(3);
    let mut t = 0u32;
    let mut events = Vec::new();
    let result = loop {
        link.tick(&common::tel(t, 0.0));
        t += 20;
        events.extend(link.poll_timeout(Duration::from_millis(5)));
        if let Ok(r) = rx.try_recv() {
            break r;
        }
        assert!(
            Instant::now() < deadline,
            "no COMMAND_ACK over TCP; stats {:?}",
            link.stats()
        );
    };
    assert_eq!(result, Ok(MavResult::MAV_RESULT_ACCEPTED));
    events.extend(link.poll());
    assert!(
        events.contains(&LinkEvent::Command(Command::ChangeSpeed {
            speed_mps: 14.0,
            kind: SpeedKind::Groundspeed
        })),
        "{events:?}"
    );
    assert!(
        link.stats()
            .messages_out
            .get("HEARTBEAT")
            .is_some_and(|n| *n >= 1)
    );
}

/// tcpin: the first client is the flight software's; a second connection while it is
/// connected is closed at once, never read, never answered, and counted by address.
#[test]
fn a_second_tcp_client_is_refused_and_counted() {
    use std::io::{Read, Write};
    use std::net::TcpStream;
    let mut link = VehicleLink::open(LinkConfig {
        address: "tcpin:127.0.0.1:0".into(),
        ..LinkConfig::default()
    })
    .expect("open");
    let LinkAddress::TcpIn { port, .. } = link.address().clone() else {
        panic!("not tcpin")
    };
    let encode = |m: &MavMessage| {
        let mut out = Vec::new();
        let h = mavlink::MavHeader {
            system_id: 1,
            component_id: 196,
            sequence: 0,
        };
        mavlink::write_v2_msg(&mut out, h, m).expect("encode");
        out
    };
    let mut fsw = TcpStream::connect(("127.0.0.1", port)).expect("connect");
    fsw.write_all(&encode(&MavMessage::HEARTBEAT(HEARTBEAT_DATA::default())))
        .expect("send");
    let deadline = Instant::now() + Duration::from_secs(2);
    while link.stats().messages_in.is_empty() && Instant::now() < deadline {
        link.poll_timeout(Duration::from_millis(10));
    }
    let mut stranger = TcpStream::connect(("127.0.0.1", port)).expect("connect 2");
    let _ = stranger.write_all(&encode(&common::command_long(
        MavCmd::MAV_CMD_DO_CHANGE_SPEED,
        [0.0, 30.0, -1.0, 0.0, 0.0, 0.0, 0.0],
    )));
    let mut events = Vec::new();
    while link.peer_report().stranger_connections == 0 && Instant::now() < deadline {
        events.extend(link.poll_timeout(Duration::from_millis(10)));
    }
    link.tick(&common::tel(0, 0.0));
    events.extend(link.poll());
    assert!(events.is_empty(), "{events:?}");
    assert!(link.stats().command_results.is_empty());
    // The stranger's connection was closed without a byte.
    stranger
        .set_read_timeout(Some(Duration::from_millis(500)))
        .expect("timeout");
    let mut buf = [0u8; 256];
    assert!(matches!(stranger.read(&mut buf), Ok(0) | Err(_)));
    let p = link.peer_report();
    assert_eq!(p.stranger_connections, 1, "{p:?}");
    assert_eq!(
        p.strangers[0].address,
        stranger.local_addr().expect("addr").to_string()
    );
    assert!(
        p.peer
            .as_deref()
            .is_some_and(|a| a.starts_with("tcp 127.0.0.1:"))
    );
    // The flight software still gets the state.
    fsw.set_read_timeout(Some(Duration::from_millis(500)))
        .expect("timeout");
    assert!(fsw.read(&mut buf).is_ok_and(|n| n > 0));
}
