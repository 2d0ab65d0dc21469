//! Vehicle link over real loopback UDP against a test peer built on the
//! mavlink crate: mission protocol, setpoints, commands, stream rates, bad
//! input and the lockstep acknowledgment rule.
#![allow(deprecated)]

use crate::link_common as common;
use crate::link_common::command_long as cmd_long;

use std::f64::consts::FRAC_PI_2;

use common::{pair, poll, tel};
use mavlink::dialects::common::*;
use rand::{RngExt, SeedableRng};
use rand_chacha::ChaCha8Rng;
use skybench::link::{
    Command, Direction, FlightMode, LinkConfig, LinkEvent, MissionFrame, MissionItem,
    SetpointFrame, SpeedKind, VehicleLink,
};

fn mission() -> Vec<MissionItem> {
    vec![
        MissionItem::waypoint(0, 52.2700, 10.5300, 160.0, 20.0),
        MissionItem::waypoint(1, 52.2750, 10.5300, 170.0, 20.0),
        MissionItem::waypoint(2, 52.2750, 10.5400, 165.5, 25.0),
    ]
}

fn local_sp(mask: u16, frame: MavFrame, v: [f32; 3], yaw_rate: f32, t: u32) -> MavMessage {
    MavMessage::SET_POSITION_TARGET_LOCAL_NED(SET_POSITION_TARGET_LOCAL_NED_DATA {
        time_boot_ms: t,
        vx: v[0],
        vy: v[1],
        vz: v[2],
        yaw_rate,
        type_mask: PositionTargetTypemask::from_bits_retain(mask),
        target_system: 1,
        target_component: 1,
        coordinate_frame: frame,
        ..Default::default()
    })
}

fn acks(msgs: &[MavMessage]) -> Vec<(MavCmd, MavResult)> {
    msgs.iter()
        .filter_map(|m| match m {
            MavMessage::COMMAND_ACK(a) => Some((a.command, a.result)),
            _ => None,
        })
        .collect()
}

fn setpoints(ev: &[LinkEvent]) -> Vec<skybench::link::Setpoint> {
    ev.iter()
        .filter_map(|e| match e {
            LinkEvent::Setpoint(s) => Some(s.clone()),
            _ => None,
        })
        .collect()
}

#[test]
fn mission_download_serves_exactly_the_scene_mission() {
    let (mut link, mut peer) = pair(LinkConfig::default());
    link.set_mission(mission());
    peer.send(&MavMessage::MISSION_REQUEST_LIST(
        MISSION_REQUEST_LIST_DATA {
            target_system: 1,
            target_component: 1,
            ..Default::default()
        },
    ));
    poll(&mut link);
    let got = peer.wait_for(|m| matches!(m, MavMessage::MISSION_COUNT(_)));
    let count = got
        .iter()
        .find_map(|m| {
            if let MavMessage::MISSION_COUNT(c) = m {
                Some(c.count)
            } else {
                None
            }
        })
        .expect("MISSION_COUNT");
    assert_eq!(count, 3);
    let mut items = Vec::new();
    for seq in 0..count {
        peer.send(&MavMessage::MISSION_REQUEST_INT(MISSION_REQUEST_INT_DATA {
            seq,
            target_system: 1,
            target_component: 1,
            ..Default::default()
        }));
        poll(&mut link);
        let got = peer.wait_for(|m| matches!(m, MavMessage::MISSION_ITEM_INT(_)));
        let it = got
            .into_iter()
            .find_map(|m| {
                if let MavMessage::MISSION_ITEM_INT(i) = m {
                    Some(i)
                } else {
                    None
                }
            })
            .expect("MISSION_ITEM_INT");
        assert_eq!(it.seq, seq);
        assert_eq!(
            (it.target_system, it.target_component),
            (1, 196),
            "item addressed to the requester"
        );
        items.push(it);
    }
    for (it, want) in items.iter().zip(mission()) {
        assert_eq!(it.command, MavCmd::MAV_CMD_NAV_WAYPOINT);
        assert_eq!(it.frame, MavFrame::MAV_FRAME_GLOBAL_INT);
        assert_eq!(
            (it.x, it.y, it.z, it.param2),
            (
                want.x_lat_1e7,
                want.y_lon_1e7,
                want.z_alt_m,
                want.acceptance_radius_m
            )
        );
    }
    assert_eq!(items[0].current, 1);
    // Legacy float request for one item, and an out-of-range one.
    peer.send(&MavMessage::MISSION_REQUEST(MISSION_REQUEST_DATA {
        seq: 2,
        target_system: 1,
        target_component: 1,
        ..Default::default()
    }));
    peer.send(&MavMessage::MISSION_REQUEST_INT(MISSION_REQUEST_INT_DATA {
        seq: 9,
        target_system: 1,
        target_component: 1,
        ..Default::default()
    }));
    poll(&mut link);
    let got = peer.wait_for(|m| matches!(m, MavMessage::MISSION_ACK(_)));
    let legacy = got
        .iter()
        .find_map(|m| {
            if let MavMessage::MISSION_ITEM(i) = m {
                Some(i.clone())
            } else {
                None
            }
        })
        .expect("legacy MISSION_ITEM");
    assert!(
        (f64::from(legacy.x) - 52.275).abs() < 1e-5 && (f64::from(legacy.y) - 10.54).abs() < 1e-5
    );
    assert!(got.iter().any(|m| matches!(m, MavMessage::MISSION_ACK(a) if a.mavtype == MavMissionResult::MAV_MISSION_INVALID_SEQUENCE)));
    peer.send(&MavMessage::MISSION_ACK(MISSION_ACK_DATA {
        target_system: 1,
        target_component: 1,
        mavtype: MavMissionResult::MAV_MISSION_ACCEPTED,
        ..Default::default()
    }));
    poll(&mut link);
    assert_eq!(link.stats().mission_downloads, 1);
}

#[test]
fn mission_upload_is_requested_item_by_item_and_surfaced() {
    let (mut link, mut peer) = pair(LinkConfig::default());
    link.tick(&tel(0, 0.0));
    let new: Vec<MissionItem> = vec![
        MissionItem::waypoint(0, 52.28, 10.52, 150.0, 10.0),
        MissionItem {
            frame: MissionFrame::GlobalRelativeAlt,
            ..MissionItem::waypoint(1, 52.29, 10.51, 60.0, 12.0)
        },
    ];
    peer.send(&MavMessage::MISSION_COUNT(MISSION_COUNT_DATA {
        count: 2,
        target_system: 1,
        target_component: 1,
        ..Default::default()
    }));
    let mut events = poll(&mut link);
    for want in &new {
        let got = peer.wait_for(|m| matches!(m, MavMessage::MISSION_REQUEST_INT(_)));
        let req = got
            .iter()
            .find_map(|m| {
                if let MavMessage::MISSION_REQUEST_INT(r) = m {
                    Some(r.seq)
                } else {
                    None
                }
            })
            .expect("MISSION_REQUEST_INT");
        assert_eq!(req, want.seq);
        let MavMessage::MISSION_ITEM_INT(mut d) = want.clone_as_item_int() else {
            unreachable!()
        };
        d.target_system = 1;
        d.target_component = 1;
        peer.send(&MavMessage::MISSION_ITEM_INT(d));
        events.extend(poll(&mut link));
    }
    let got = peer.wait_for(|m| matches!(m, MavMessage::MISSION_ACK(_)));
    assert!(got.iter().any(|m| matches!(m, MavMessage::MISSION_ACK(a) if a.mavtype == MavMissionResult::MAV_MISSION_ACCEPTED)));
    assert_eq!(
        events,
        vec![LinkEvent::Command(Command::MissionUploaded(new))]
    );
    assert_eq!(link.stats().mission_uploads, 1);
}

/// Builds MISSION_ITEM_INT for an item the way a ground station would.
trait AsItemInt {
    fn clone_as_item_int(&self) -> MavMessage;
}

impl AsItemInt for MissionItem {
    fn clone_as_item_int(&self) -> MavMessage {
        MavMessage::MISSION_ITEM_INT(MISSION_ITEM_INT_DATA {
            param2: self.acceptance_radius_m,
            x: self.x_lat_1e7,
            y: self.y_lon_1e7,
            z: self.z_alt_m,
            seq: self.seq,
            command: MavCmd::MAV_CMD_NAV_WAYPOINT,
            frame: match self.frame {
                MissionFrame::GlobalRelativeAlt => MavFrame::MAV_FRAME_GLOBAL_RELATIVE_ALT_INT,
                _ => MavFrame::MAV_FRAME_GLOBAL_INT,
            },
            autocontinue: 1,
            ..Default::default()
        })
    }
}

#[test]
fn velocity_and_yaw_rate_setpoints_in_local_and_body_frames() {
    let (mut link, mut peer) = pair(LinkConfig::default());
    // Vehicle heading east.
    link.tick(&tel(1000, FRAC_PI_2));
    peer.send(&local_sp(
        1479,
        MavFrame::MAV_FRAME_LOCAL_NED,
        [3.0, 4.0, -1.0],
        0.25,
        1000,
    ));
    peer.send(&local_sp(
        1479,
        MavFrame::MAV_FRAME_BODY_NED,
        [10.0, 0.0, 0.5],
        -0.1,
        1000,
    ));
    peer.send(&local_sp(
        1535,
        MavFrame::MAV_FRAME_LOCAL_NED,
        [99.0, 99.0, 99.0],
        0.3,
        1000,
    ));
    let mut ev = poll(&mut link);
    while ev.len() < 3 {
        let more = poll(&mut link);
        if more.is_empty() {
            break;
        }
        ev.extend(more);
    }
    let sps = setpoints(&ev);
    assert_eq!(sps.len(), 3, "{ev:?}");
    let a = &sps[0];
    assert_eq!(a.frame, SetpointFrame::LocalNed);
    assert_eq!(a.velocity_ned, Some([3.0, 4.0, -1.0]));
    assert_eq!(a.yaw_rate_rps, Some(0.25));
    assert_eq!((a.position_ned, a.yaw_rad), (None, None));
    assert!((a.course_rad().unwrap() - 4.0f64.atan2(3.0)).abs() < 1e-12);
    assert_eq!(a.climb_mps(), Some(1.0));
    // Body forward at heading east is world east.
    let b = &sps[1];
    assert_eq!(b.frame, SetpointFrame::BodyNed);
    let v = b.velocity_ned.unwrap();
    assert!(
        v[0].abs() < 1e-9 && (v[1] - 10.0).abs() < 1e-9 && (v[2] - 0.5).abs() < 1e-9,
        "{v:?}"
    );
    assert!((b.yaw_rate_rps.unwrap() + 0.1).abs() < 1e-7);
    // 1535: yaw rate only, the velocity fields are ignored.
    let c = &sps[2];
    assert_eq!(
        (c.velocity_ned, c.position_ned, c.yaw_rad),
        (None, None, None)
    );
    assert!((c.yaw_rate_rps.unwrap() - 0.3).abs() < 1e-7);
    assert_eq!(link.stats().setpoints_accepted, 3);
}

#[test]
fn nan_and_out_of_range_setpoints_are_rejected_and_counted() {
    let (mut link, mut peer) = pair(LinkConfig::default());
    link.tick(&tel(0, 0.0));
    peer.send(&local_sp(
        1479,
        MavFrame::MAV_FRAME_LOCAL_NED,
        [f32::NAN, 0.0, 0.0],
        0.0,
        10,
    ));
    peer.send(&local_sp(
        1479,
        MavFrame::MAV_FRAME_LOCAL_NED,
        [1.0, 0.0, 0.0],
        f32::INFINITY,
        10,
    ));
    peer.send(&local_sp(
        1479,
        MavFrame::MAV_FRAME_LOCAL_NED,
        [1e9, 0.0, 0.0],
        0.0,
        10,
    ));
    peer.send(&local_sp(
        1479,
        MavFrame::MAV_FRAME_LOCAL_ENU,
        [1.0, 0.0, 0.0],
        0.0,
        10,
    ));
    let mut ev = poll(&mut link);
    ev.extend(link.poll());
    assert!(setpoints(&ev).is_empty(), "{ev:?}");
    assert_eq!(link.stats().setpoints_rejected, 4);
    assert_eq!(link.stats().setpoints_accepted, 0);
    assert!(link.stats().last_reject_reason.is_some());
}

#[test]
fn commands_are_acknowledged() {
    let (mut link, mut peer) = pair(LinkConfig::default());
    link.set_mission(mission());
    link.tick(&tel(0, 0.0));
    peer.drain();
    peer.send(&cmd_long(
        MavCmd::MAV_CMD_DO_CHANGE_SPEED,
        [0.0, 17.5, -1.0, 0.0, 0.0, 0.0, 0.0],
    ));
    peer.send(&cmd_long(MavCmd::MAV_CMD_NAV_LAND, [0.0; 7]));
    peer.send(&cmd_long(
        MavCmd::MAV_CMD_DO_CHANGE_SPEED,
        [0.0, f32::NAN, -1.0, 0.0, 0.0, 0.0, 0.0],
    ));
    peer.send(&cmd_long(
        MavCmd::MAV_CMD_DO_SET_MODE,
        [1.0, 6.0, 0.0, 0.0, 0.0, 0.0, 0.0],
    ));
    peer.send(&cmd_long(
        MavCmd::MAV_CMD_DO_REPOSITION,
        [-1.0, 1.0, 0.0, f32::NAN, 52.28, 10.54, 170.0],
    ));
    peer.send(&cmd_long(
        MavCmd::MAV_CMD_MISSION_START,
        [1.0, 2.0, 0.0, 0.0, 0.0, 0.0, 0.0],
    ));
    let mut ev = Vec::new();
    // All six datagrams are already queued on loopback: one wait, then drain.
    ev.extend(poll(&mut link));
    ev.extend(link.poll());
    let got = peer.wait_for(
        |m| matches!(m, MavMessage::COMMAND_ACK(a) if a.command == MavCmd::MAV_CMD_MISSION_START),
    );
    assert_eq!(
        acks(&got),
        vec![
            (
                MavCmd::MAV_CMD_DO_CHANGE_SPEED,
                MavResult::MAV_RESULT_ACCEPTED
            ),
            (MavCmd::MAV_CMD_NAV_LAND, MavResult::MAV_RESULT_DENIED),
            (
                MavCmd::MAV_CMD_DO_CHANGE_SPEED,
                MavResult::MAV_RESULT_DENIED
            ),
            // OFFBOARD without a setpoint stream: PX4's answer.
            (
                MavCmd::MAV_CMD_DO_SET_MODE,
                MavResult::MAV_RESULT_TEMPORARILY_REJECTED
            ),
            (
                MavCmd::MAV_CMD_DO_REPOSITION,
                MavResult::MAV_RESULT_ACCEPTED
            ),
            (
                MavCmd::MAV_CMD_MISSION_START,
                MavResult::MAV_RESULT_ACCEPTED
            ),
        ]
    );
    assert_eq!(ev.len(), 3, "{ev:?}");
    assert_eq!(
        ev[0],
        LinkEvent::Command(Command::ChangeSpeed {
            speed_mps: 17.5,
            kind: SpeedKind::Airspeed
        })
    );
    match &ev[1] {
        LinkEvent::Command(Command::Reposition {
            lat_deg,
            lon_deg,
            alt_msl_m,
            ground_speed_mps,
            yaw_rad,
        }) => {
            assert!((lat_deg - 52.28).abs() < 1e-5 && (lon_deg - 10.54).abs() < 1e-5);
            assert_eq!(
                (*alt_msl_m, *ground_speed_mps, *yaw_rad),
                (170.0, None, None)
            );
        }
        other => panic!("expected Reposition, got {other:?}"),
    }
    assert_eq!(
        ev[2],
        LinkEvent::Command(Command::MissionStart { first_seq: 1 })
    );
    assert_eq!(link.mode(), FlightMode::Auto);
    // The changed current item goes out at the next tick.
    link.tick(&tel(10, 0.0));
    let got = peer.wait_for(|m| matches!(m, MavMessage::MISSION_CURRENT(_)));
    assert!(
        got.iter()
            .any(|m| matches!(m, MavMessage::MISSION_CURRENT(c) if c.seq == 1))
    );
}

#[test]
fn command_number_unknown_to_the_dialect_gets_unsupported() {
    let (mut link, peer) = pair(LinkConfig::default());
    link.tick(&tel(0, 0.0));
    peer.drain();
    // COMMAND_LONG with command 1 (not a MAV_CMD): built by hand, since the
    // generated types cannot carry it.
    let mut payload = vec![0u8; 33];
    payload[28] = 1;
    payload[30] = 1;
    payload[31] = 1;
    let mut frame = vec![0xFD, 33, 0, 0, 0, 1, 196, 76, 0, 0];
    frame.extend_from_slice(&payload);
    let crc = mavlink::calculate_crc(&frame[1..], 152);
    frame.extend_from_slice(&crc.to_le_bytes());
    peer.send_raw(&frame);
    poll(&mut link);
    std::thread::sleep(std::time::Duration::from_millis(5));
    let mut buf = [0u8; 512];
    let (n, _) = peer.sock.recv_from(&mut buf).expect("an ACK");
    // COMMAND_ACK: id 77, payload command=1, result=UNSUPPORTED(3).
    assert_eq!(&buf[7..10], &[77, 0, 0]);
    assert_eq!(&buf[10..13], &[1, 0, 3]);
    assert!(n >= 15);
    assert_eq!(link.stats().malformed, 1);
}

fn count_attitude(msgs: &[MavMessage]) -> usize {
    msgs.iter()
        .filter(|m| matches!(m, MavMessage::ATTITUDE(_)))
        .count()
}

#[test]
fn set_message_interval_changes_the_attitude_rate_in_sim_time() {
    let (mut link, mut peer) = pair(LinkConfig::default());
    // udpin learns the peer from its first datagram.
    peer.send(&MavMessage::HEARTBEAT(HEARTBEAT_DATA::default()));
    poll(&mut link);
    let mut t = 0u32;
    let mut run = |link: &mut VehicleLink, secs: u32| {
        let mut n = 0;
        for _ in 0..secs * 100 {
            link.tick(&tel(t, 0.0));
            t += 10;
            n += count_attitude(&peer.drain());
        }
        n + count_attitude(&peer.settle())
    };
    assert_eq!(run(&mut link, 1), 50, "default 50 Hz at 100 Hz ticks");
    let set = |peer: &mut common::Peer, link: &mut VehicleLink, iv: f32| {
        peer.send(&cmd_long(
            MavCmd::MAV_CMD_SET_MESSAGE_INTERVAL,
            [30.0, iv, 0.0, 0.0, 0.0, 0.0, 0.0],
        ));
        poll(link);
        let got = peer.wait_for(|m| matches!(m, MavMessage::COMMAND_ACK(_)));
        assert_eq!(
            acks(&got),
            vec![(
                MavCmd::MAV_CMD_SET_MESSAGE_INTERVAL,
                MavResult::MAV_RESULT_ACCEPTED
            )]
        );
    };
    set(&mut peer, &mut link, 100_000.0);
    let mut t2 = 1000u32;
    let mut count = |link: &mut VehicleLink, peer: &common::Peer, secs: u32| {
        let mut n = 0;
        for _ in 0..secs * 100 {
            link.tick(&tel(t2, 0.0));
            t2 += 10;
            n += count_attitude(&peer.drain());
        }
        n + count_attitude(&peer.settle())
    };
    assert_eq!(
        count(&mut link, &peer, 2),
        20,
        "10 Hz after SET_MESSAGE_INTERVAL 100000 µs"
    );
    set(&mut peer, &mut link, -1.0);
    assert_eq!(count(&mut link, &peer, 1), 0, "-1 disables");
    set(&mut peer, &mut link, 0.0);
    assert_eq!(count(&mut link, &peer, 1), 50, "0 restores the default");
    // Unknown stream id: denied.
    peer.send(&cmd_long(
        MavCmd::MAV_CMD_SET_MESSAGE_INTERVAL,
        [999.0, 1000.0, 0.0, 0.0, 0.0, 0.0, 0.0],
    ));
    poll(&mut link);
    let got = peer.wait_for(|m| matches!(m, MavMessage::COMMAND_ACK(_)));
    assert_eq!(
        acks(&got),
        vec![(
            MavCmd::MAV_CMD_SET_MESSAGE_INTERVAL,
            MavResult::MAV_RESULT_DENIED
        )]
    );
}

#[test]
fn garbage_and_random_floods_only_bump_counters() {
    let (mut link, mut peer) = pair(LinkConfig::default());
    link.tick(&tel(0, 0.0));
    let mut rng = ChaCha8Rng::seed_from_u64(0x5eed);
    let mut events = Vec::new();
    for i in 0..400 {
        let len = rng.random_range(1..300usize);
        let mut d: Vec<u8> = (0..len).map(|_| rng.random()).collect();
        if i % 4 == 0 {
            d[0] = 0xFD; // start markers with random headers
        }
        peer.send_raw(&d);
        if i % 50 == 0 {
            events.extend(link.poll());
        }
    }
    // A heartbeat with a flipped CRC byte and a frame with an unknown id.
    let mut hb = Vec::new();
    mavlink::write_v2_msg(
        &mut hb,
        mavlink::MavHeader::default(),
        &MavMessage::HEARTBEAT(HEARTBEAT_DATA::default()),
    )
    .expect("encode");
    let last = hb.len() - 1;
    hb[last] ^= 0x55;
    peer.send_raw(&hb);
    peer.send_raw(&[0xFD, 1, 0, 0, 0, 1, 1, 0x10, 0x27, 0x03, 0xAA, 0x12, 0x34]);
    events.extend(poll(&mut link));
    events.extend(link.poll());
    assert!(events.is_empty(), "garbage produced events: {events:?}");
    let s = link.stats();
    assert!(s.garbage_bytes > 10_000, "{s:?}");
    assert!(s.bad_crc >= 1 && s.unknown_ids >= 1, "{s:?}");
    // The link still works afterwards.
    peer.send(&local_sp(
        1479,
        MavFrame::MAV_FRAME_LOCAL_NED,
        [5.0, 0.0, 0.0],
        0.0,
        20,
    ));
    assert_eq!(setpoints(&poll(&mut link)).len(), 1);
}

#[test]
fn lockstep_acknowledgment_by_time_boot_ms_and_timesync() {
    let (mut link, mut peer) = pair(LinkConfig::default());
    link.tick(&tel(1000, 0.0));
    assert!(!link.fsw_acknowledged(1000));
    // A heartbeat carries no time: no acknowledgment.
    peer.send(&MavMessage::HEARTBEAT(HEARTBEAT_DATA::default()));
    poll(&mut link);
    assert!(!link.fsw_acknowledged(1000));
    peer.send(&local_sp(
        1479,
        MavFrame::MAV_FRAME_LOCAL_NED,
        [5.0, 0.0, 0.0],
        0.0,
        1000,
    ));
    poll(&mut link);
    assert!(link.fsw_acknowledged(1000) && link.fsw_acknowledged(980));
    assert!(!link.fsw_acknowledged(1020));
    // TIMESYNC: our request at 1020 ms, the peer echoes ts1.
    link.tick(&tel(1020, 0.0));
    peer.drain();
    link.send_timesync_request();
    let got = peer.wait_for(|m| matches!(m, MavMessage::TIMESYNC(_)));
    let req = got
        .iter()
        .find_map(|m| {
            if let MavMessage::TIMESYNC(t) = m {
                Some(t.clone())
            } else {
                None
            }
        })
        .expect("TIMESYNC request");
    assert_eq!((req.tc1, req.ts1), (0, 1_020_000_000));
    // A reply whose ts1 matches nothing we sent does not count.
    peer.send(&MavMessage::TIMESYNC(TIMESYNC_DATA {
        tc1: 42,
        ts1: 5_000_000_000,
        ..Default::default()
    }));
    poll(&mut link);
    assert!(!link.fsw_acknowledged(1020));
    assert_eq!(link.stats().timesync_unmatched, 1);
    peer.send(&MavMessage::TIMESYNC(TIMESYNC_DATA {
        tc1: 42,
        ts1: req.ts1,
        ..Default::default()
    }));
    poll(&mut link);
    assert!(link.fsw_acknowledged(1020) && !link.fsw_acknowledged(1040));
    // The peer's own request is answered with our sim time.
    peer.send(&MavMessage::TIMESYNC(TIMESYNC_DATA {
        tc1: 0,
        ts1: 777,
        ..Default::default()
    }));
    poll(&mut link);
    let got = peer.wait_for(|m| matches!(m, MavMessage::TIMESYNC(t) if t.ts1 == 777));
    assert!(
        got.iter().any(
            |m| matches!(m, MavMessage::TIMESYNC(t) if t.ts1 == 777 && t.tc1 == 1_020_000_000)
        )
    );
}

#[test]
fn stamps_from_the_fsws_own_clock_are_counted_and_never_acknowledge() {
    let (mut link, mut peer) = pair(LinkConfig::default());
    // Before any state, no stamp can be an answer.
    peer.send(&local_sp(
        1479,
        MavFrame::MAV_FRAME_LOCAL_NED,
        [5.0, 0.0, 0.0],
        0.0,
        0,
    ));
    poll(&mut link);
    assert_eq!(link.stats().acks_untrusted, 1);
    link.tick(&tel(0, 0.0));
    link.tick(&tel(20, 0.0));
    // MAVSDK-style: its uptime, far ahead of the bench's sim time.
    peer.send(&local_sp(
        1479,
        MavFrame::MAV_FRAME_LOCAL_NED,
        [5.0, 0.0, 0.0],
        0.0,
        8123,
    ));
    poll(&mut link);
    assert!(
        !link.fsw_acknowledged(20),
        "a stamp ahead of sim time answers nothing"
    );
    // Behind sim time but not any state's stamp: another clock too.
    peer.send(&local_sp(
        1479,
        MavFrame::MAV_FRAME_LOCAL_NED,
        [5.0, 0.0, 0.0],
        0.0,
        13,
    ));
    poll(&mut link);
    assert!(!link.fsw_acknowledged(20) && !link.fsw_acknowledged(0));
    let s = link.stats();
    assert_eq!(s.acks_untrusted, 3);
    assert_eq!(
        s.setpoints_accepted, 3,
        "the setpoints themselves are still flown"
    );
    let first = s.first_untrusted_ack.as_ref().expect("first kept");
    assert_eq!((first.stamp_ms, first.sim_ms), (0, None));
    // The stamp of a state sent is an answer.
    peer.send(&local_sp(
        1479,
        MavFrame::MAV_FRAME_LOCAL_NED,
        [5.0, 0.0, 0.0],
        0.0,
        20,
    ));
    poll(&mut link);
    assert!(link.fsw_acknowledged(20));
    assert_eq!(link.stats().acks_untrusted, 3);
}

#[test]
fn default_udpout_form_streams_to_the_listening_fsw_and_hears_back() {
    let fsw = std::net::UdpSocket::bind("127.0.0.1:0").expect("bind");
    let port = fsw.local_addr().expect("addr").port();
    let cfg = LinkConfig {
        address: format!("udpout:127.0.0.1:{port}"),
        raw_log: true,
        ..LinkConfig::default()
    };
    let mut link = VehicleLink::open(cfg).expect("open");
    assert_eq!(link.peer_address(), format!("udpin:0.0.0.0:{port}"));
    link.tick(&tel(0, 0.3));
    fsw.set_read_timeout(Some(std::time::Duration::from_millis(500)))
        .expect("timeout");
    let mut buf = [0u8; 2048];
    let mut names = Vec::new();
    let mut from = None;
    while let Ok((n, f)) = fsw.recv_from(&mut buf) {
        from = Some(f);
        let mut r = mavlink::MavlinkReader::new(&buf[..n]);
        while let Ok((_h, m)) = r.read_any_message::<MavMessage>() {
            if let MavMessage::HEARTBEAT(h) = &m {
                assert_eq!(h.mavtype, MavType::MAV_TYPE_FIXED_WING);
                assert_eq!(h.custom_mode >> 16 & 0xFF, 4, "AUTO");
            }
            names.push(mavlink::Message::message_name(&m));
        }
        if names.len() >= 10 {
            break;
        }
    }
    assert_eq!(
        names,
        vec![
            "HEARTBEAT",
            "SYSTEM_TIME",
            "ATTITUDE",
            "LOCAL_POSITION_NED",
            "GLOBAL_POSITION_INT",
            "VFR_HUD",
            "SYS_STATUS",
            "GPS_RAW_INT",
            "HOME_POSITION",
            "EXTENDED_SYS_STATE"
        ]
    );
    // The FSW answers to where the stream came from.
    let mut out = Vec::new();
    mavlink::write_v2_msg(
        &mut out,
        mavlink::MavHeader {
            system_id: 1,
            component_id: 196,
            sequence: 0,
        },
        &local_sp(1479, MavFrame::MAV_FRAME_LOCAL_NED, [0.0, 8.0, 0.0], 0.0, 0),
    )
    .expect("encode");
    fsw.send_to(&out, from.expect("sender")).expect("send");
    let ev = poll(&mut link);
    assert_eq!(setpoints(&ev).len(), 1);
    let raw = link.drain_raw_log();
    assert!(
        raw.iter()
            .any(|r| r.direction == Direction::ToFsw && r.name == "ATTITUDE" && r.bytes[0] == 0xFD)
    );
    assert!(
        raw.iter()
            .any(|r| r.direction == Direction::FromFsw && r.name == "SET_POSITION_TARGET_LOCAL_NED")
    );
    assert!(link.drain_raw_log().is_empty());
    link.set_mode(FlightMode::Offboard);
    link.tick(&tel(1000, 0.3));
    let (n, _) = fsw.recv_from(&mut buf).expect("heartbeat");
    let mut r = mavlink::MavlinkReader::new(&buf[..n]);
    let (_h, m) = r.read_any_message::<MavMessage>().expect("decode");
    assert!(
        matches!(m, MavMessage::HEARTBEAT(h) if h.custom_mode >> 16 & 0xFF == 6),
        "OFFBOARD"
    );
}

/// What a hostile local process sends: setpoints, mode, speed and reposition commands,
/// forged lockstep stamps, a mission request and a ping.
fn intrusion(t: u32) -> Vec<MavMessage> {
    vec![
        local_sp(
            1479,
            MavFrame::MAV_FRAME_LOCAL_NED,
            [0.0, 20.0, 0.0],
            0.0,
            t,
        ),
        cmd_long(
            MavCmd::MAV_CMD_DO_SET_MODE,
            [157.0, 4.0, 5.0, 0.0, 0.0, 0.0, 0.0],
        ),
        cmd_long(
            MavCmd::MAV_CMD_DO_CHANGE_SPEED,
            [0.0, 30.0, -1.0, 0.0, 0.0, 0.0, 0.0],
        ),
        cmd_long(
            MavCmd::MAV_CMD_DO_REPOSITION,
            [-1.0, 1.0, 0.0, f32::NAN, 52.28, 10.54, 150.0],
        ),
        MavMessage::SYSTEM_TIME(SYSTEM_TIME_DATA {
            time_unix_usec: 0,
            time_boot_ms: u32::MAX,
        }),
        MavMessage::SYSTEM_TIME(SYSTEM_TIME_DATA {
            time_unix_usec: 0,
            time_boot_ms: t,
        }),
        MavMessage::MISSION_REQUEST_LIST(MISSION_REQUEST_LIST_DATA {
            target_system: 1,
            target_component: 1,
            ..Default::default()
        }),
    ]
}

/// udpin: the first source of a valid frame is the flight software's peer. A second
/// socket's setpoints and commands are never events, never answered, never acknowledge
/// a state; telemetry never goes to it; it is counted and recorded by address.
#[test]
fn a_second_socket_on_udpin_is_ignored_unanswered_and_counted() {
    let (mut link, mut fsw) = pair(LinkConfig {
        raw_log: true,
        ..LinkConfig::default()
    });
    let mut stranger = fsw.another();
    fsw.send(&MavMessage::HEARTBEAT(HEARTBEAT_DATA::default()));
    assert!(poll(&mut link).is_empty());
    link.tick(&tel(0, 0.0));
    assert!(!fsw.settle().is_empty(), "the peer gets the state");
    let mut sent = 0u64;
    for t in [20, 40, 60] {
        link.tick(&tel(t, 0.0));
        for m in intrusion(t) {
            stranger.send(&m);
            sent += 1;
        }
        let ev = poll(&mut link);
        assert!(ev.is_empty(), "a stranger's input became events: {ev:?}");
        assert!(
            !link.fsw_acknowledged(t),
            "a stranger acknowledged state {t}"
        );
    }
    // Telemetry and any answer go to the peer only.
    link.tick(&tel(80, 0.0));
    link.send_heartbeat_now();
    assert!(stranger.settle().is_empty(), "the stranger got traffic");
    let to_fsw = fsw.settle();
    assert!(to_fsw.iter().any(|m| matches!(m, MavMessage::ATTITUDE(_))));
    assert!(
        !to_fsw
            .iter()
            .any(|m| matches!(m, MavMessage::COMMAND_ACK(_) | MavMessage::MISSION_COUNT(_))),
        "answers to the stranger's requests: {to_fsw:?}"
    );
    let s = link.stats();
    assert!(s.command_results.is_empty(), "{:?}", s.command_results);
    assert_eq!(s.setpoints_accepted, 0);
    assert_eq!(
        s.acks_untrusted, 0,
        "a stranger's stamps are not even looked at"
    );
    assert_eq!(s.messages_in.keys().collect::<Vec<_>>(), vec!["HEARTBEAT"]);
    let p = link.peer_report();
    assert_eq!(p.peer, Some(format!("udp {}", fsw.addr())));
    assert_eq!(p.stranger_datagrams, sent);
    assert_eq!(p.strangers.len(), 1);
    assert_eq!(p.strangers[0].address, stranger.addr().to_string());
    assert_eq!(p.strangers[0].datagrams, sent);
    assert_eq!(p.strangers[0].first_sim_ms, Some(20));
    assert_eq!(p.strangers[0].last_sim_ms, Some(60));
    let line = p.describe_strangers().expect("strangers named");
    assert!(line.contains(&stranger.addr().to_string()), "{line}");
    let raw = link.drain_raw_log();
    let named = raw
        .iter()
        .filter(|r| r.name == "STRANGER" && r.decoded.contains(&stranger.addr().to_string()))
        .count() as u64;
    assert_eq!(
        named, sent,
        "every stranger datagram is in the raw log with its source"
    );
    assert!(
        raw.iter().any(|r| r.name == "PEER"),
        "the lock is in the raw log"
    );
}

/// udpin: garbage and port scans do not make a peer; the first valid frame does.
#[test]
fn garbage_does_not_lock_the_udpin_peer() {
    let (mut link, mut fsw) = pair(LinkConfig::default());
    let scanner = fsw.another();
    scanner.send_raw(b"\x00\x01garbage, not MAVLink");
    poll(&mut link);
    assert_eq!(link.peer_report().peer, None);
    assert!(link.stats().garbage_bytes > 0);
    fsw.send(&MavMessage::HEARTBEAT(HEARTBEAT_DATA::default()));
    poll(&mut link);
    assert_eq!(link.peer_report().peer, Some(format!("udp {}", fsw.addr())));
    link.tick(&tel(0, 0.0));
    assert!(!fsw.settle().is_empty());
    assert!(scanner.settle().is_empty());
}

/// A flight software that reopens its socket (a new source port) is adopted again only
/// if the socket is the flight software's process's: without a known process the first
/// peer stays; with this test's own pid as the owner the new socket is adopted; with
/// another process as the owner it is not.
#[test]
fn a_new_source_port_is_adopted_only_when_the_flight_software_owns_it() {
    // A process that is not this one nor a descendant of it.
    let mut other = std::process::Command::new("sleep")
        .arg("10")
        .spawn()
        .expect("spawn sleep");
    for owner in [None, Some(other.id()), Some(std::process::id())] {
        let (mut link, mut fsw) = pair(LinkConfig::default());
        if let Some(pid) = owner {
            link.set_peer_owner(pid);
        }
        fsw.send(&MavMessage::HEARTBEAT(HEARTBEAT_DATA::default()));
        poll(&mut link);
        link.tick(&tel(0, 0.0));
        let mut reopened = fsw.another();
        reopened.send(&local_sp(
            1479,
            MavFrame::MAV_FRAME_LOCAL_NED,
            [0.0, 8.0, 0.0],
            0.0,
            0,
        ));
        let ev = poll(&mut link);
        let adopted = owner == Some(std::process::id());
        assert_eq!(
            setpoints(&ev).len(),
            usize::from(adopted),
            "owner {owner:?}"
        );
        let p = link.peer_report();
        assert_eq!(
            p.changes.len(),
            usize::from(adopted),
            "owner {owner:?}: {p:?}"
        );
        assert_eq!(p.stranger_datagrams, u64::from(!adopted), "owner {owner:?}");
        link.tick(&tel(20, 0.0));
        assert_eq!(!reopened.settle().is_empty(), adopted, "owner {owner:?}");
    }
    let _ = other.kill();
    let _ = other.wait();
}

/// udpout: only the configured destination is heard.
#[test]
fn udpout_hears_only_its_destination() {
    let fsw = std::net::UdpSocket::bind("127.0.0.1:0").expect("bind");
    let port = fsw.local_addr().expect("addr").port();
    let mut link = VehicleLink::open(LinkConfig {
        address: format!("udpout:127.0.0.1:{port}"),
        ..LinkConfig::default()
    })
    .expect("open");
    link.tick(&tel(0, 0.0));
    fsw.set_read_timeout(Some(std::time::Duration::from_millis(500)))
        .expect("timeout");
    let mut buf = [0u8; 4096];
    let (_, bench) = fsw.recv_from(&mut buf).expect("state");
    let stranger = std::net::UdpSocket::bind("127.0.0.1:0").expect("bind");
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
    for m in intrusion(0) {
        stranger.send_to(&encode(&m), bench).expect("send");
    }
    assert!(poll(&mut link).is_empty());
    assert_eq!(link.peer_report().stranger_datagrams, 7);
    let sp = local_sp(1479, MavFrame::MAV_FRAME_LOCAL_NED, [0.0, 8.0, 0.0], 0.0, 0);
    fsw.send_to(&encode(&sp), bench).expect("send");
    assert_eq!(setpoints(&poll(&mut link)).len(), 1);
    assert_eq!(
        link.peer_report().peer,
        Some(format!("udp 127.0.0.1:{port}"))
    );
}
