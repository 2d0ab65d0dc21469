//! Vehicle control over real loopback UDP, per personality: HEARTBEAT modes,
//! mode requests as MAVSDK/pymavlink encode them, ARM/DISARM, takeoff/land,
//! RTL, reposition, the attitude-target and rejected setpoint forms with their
//! STATUSTEXTs and counters, mission types and ArduPilot's home-as-item-0 —
//! and hostile values that must never panic and always be answered.
#![allow(deprecated)]

use crate::link_common as common;
use crate::link_common::command_long as cmd;

use common::{pair, poll, tel};
use mavlink::dialects::common::*;
use skybench::link::{
    Autopilot, Command, FlightMode, LinkConfig, LinkEvent, MissionFrame, MissionItem,
    STATUSTEXT_INTERVAL_MS, VehicleLink,
};

fn px4() -> LinkConfig {
    LinkConfig::default()
}

fn ardupilot() -> LinkConfig {
    LinkConfig {
        autopilot: Autopilot::ArduPilot,
        raw_log: true,
        ..LinkConfig::default()
    }
}

fn set_mode(p1: f32, p2: f32, p3: f32) -> MavMessage {
    cmd(
        MavCmd::MAV_CMD_DO_SET_MODE,
        [p1, p2, p3, 0.0, 0.0, 0.0, 0.0],
    )
}

/// Sends `msg`, lets the link read it, and returns what came back until the ACK for `command`.
fn exchange(
    link: &mut VehicleLink,
    peer: &mut common::Peer,
    msg: &MavMessage,
) -> (Vec<LinkEvent>, Vec<MavMessage>) {
    peer.send(msg);
    let ev = poll(link);
    let got = match msg {
        MavMessage::COMMAND_LONG(c) => {
            let want = c.command;
            peer.wait_for(move |m| matches!(m, MavMessage::COMMAND_ACK(a) if a.command == want))
        }
        _ => peer.settle(),
    };
    (ev, got)
}

fn ack_of(got: &[MavMessage]) -> Option<MavResult> {
    got.iter().find_map(|m| match m {
        MavMessage::COMMAND_ACK(a) => Some(a.result),
        _ => None,
    })
}

/// STATUSTEXTs as a client shows them: chunks with the same non-zero `id` joined in order.
fn texts(got: &[MavMessage]) -> Vec<String> {
    let mut out: Vec<(u16, String)> = Vec::new();
    for m in got {
        if let MavMessage::STATUSTEXT(s) = m {
            let piece = s.text.to_str().unwrap_or("").to_string();
            match out.last_mut() {
                Some((id, text)) if s.id != 0 && *id == s.id && s.chunk_seq > 0 => {
                    text.push_str(&piece)
                }
                _ => out.push((s.id, piece)),
            }
        }
    }
    out.into_iter().map(|(_, t)| t).collect()
}

/// The HEARTBEAT of the next tick at `t_ms` (heartbeats are 1 Hz: space the ticks).
fn heartbeat(link: &mut VehicleLink, peer: &common::Peer, t_ms: u32) -> HEARTBEAT_DATA {
    link.tick(&tel(t_ms, 0.0));
    let got = peer.wait_for(|m| matches!(m, MavMessage::HEARTBEAT(_)));
    got.into_iter()
        .find_map(|m| match m {
            MavMessage::HEARTBEAT(h) => Some(h),
            _ => None,
        })
        .expect("HEARTBEAT")
}

fn px4_custom(main: u32, sub: u32) -> u32 {
    main << 16 | sub << 24
}

#[test]
fn px4_heartbeat_and_modes_as_mavsdk_requests_them() {
    let (mut link, mut peer) = pair(px4());
    link.set_mission(vec![MissionItem::waypoint(0, 52.27, 10.53, 160.0, 20.0)]);
    peer.send(&MavMessage::HEARTBEAT(HEARTBEAT_DATA::default()));
    poll(&mut link);
    let h = heartbeat(&mut link, &peer, 0);
    assert_eq!(h.autopilot, MavAutopilot::MAV_AUTOPILOT_PX4);
    assert_eq!(h.mavtype, MavType::MAV_TYPE_FIXED_WING);
    assert_eq!(h.custom_mode, px4_custom(4, 4), "AUTO.MISSION");
    assert!(
        h.base_mode
            .contains(MavModeFlag::MAV_MODE_FLAG_SAFETY_ARMED)
    );

    // MAVSDK Action.hold(): DO_SET_MODE (CUSTOM | ARMED, AUTO, LOITER).
    let (ev, got) = exchange(&mut link, &mut peer, &set_mode(129.0, 4.0, 3.0));
    assert_eq!(ack_of(&got), Some(MavResult::MAV_RESULT_ACCEPTED));
    assert_eq!(
        ev,
        vec![LinkEvent::Command(Command::SetMode(FlightMode::Hold))]
    );
    assert_eq!(
        heartbeat(&mut link, &peer, 1000).custom_mode,
        px4_custom(4, 3)
    );

    // MAVSDK Action.return_to_launch(): (AUTO, RTL); pymavlink: NAV_RETURN_TO_LAUNCH.
    let (ev, got) = exchange(&mut link, &mut peer, &set_mode(129.0, 4.0, 5.0));
    assert_eq!(ack_of(&got), Some(MavResult::MAV_RESULT_ACCEPTED));
    assert_eq!(
        ev,
        vec![LinkEvent::Command(Command::SetMode(FlightMode::Rtl))]
    );
    let (ev, got) = exchange(
        &mut link,
        &mut peer,
        &cmd(MavCmd::MAV_CMD_NAV_RETURN_TO_LAUNCH, [0.0; 7]),
    );
    assert_eq!(ack_of(&got), Some(MavResult::MAV_RESULT_ACCEPTED));
    assert_eq!(
        ev,
        vec![LinkEvent::Command(Command::SetMode(FlightMode::Rtl))]
    );
    assert_eq!(
        heartbeat(&mut link, &peer, 2000).custom_mode,
        px4_custom(4, 5)
    );

    // A mode PX4 has but the bench does not fly, and one nobody has: DENIED, said why.
    let (ev, got) = exchange(&mut link, &mut peer, &set_mode(1.0, 1.0, 0.0));
    assert_eq!(ack_of(&got), Some(MavResult::MAV_RESULT_DENIED));
    assert!(ev.is_empty());
    assert!(
        texts(&got)
            .iter()
            .any(|t| t.contains("Switching to Manual")),
        "{got:?}"
    );
    let (_, got) = exchange(&mut link, &mut peer, &set_mode(1.0, 42.0, 9.0));
    assert_eq!(ack_of(&got), Some(MavResult::MAV_RESULT_DENIED));
    assert!(texts(&got).iter().any(|t| t.contains("Unsupported mode")));

    // OFFBOARD without a setpoint stream: PX4's TEMPORARILY_REJECTED; with one: accepted.
    let (_, got) = exchange(&mut link, &mut peer, &set_mode(1.0, 6.0, 0.0));
    assert_eq!(
        ack_of(&got),
        Some(MavResult::MAV_RESULT_TEMPORARILY_REJECTED)
    );
    assert!(
        texts(&got)
            .iter()
            .any(|t| t.contains("Offboard is currently not available"))
    );
    peer.send(&velocity_body(2000));
    poll(&mut link);
    let (ev, got) = exchange(&mut link, &mut peer, &set_mode(1.0, 6.0, 0.0));
    assert_eq!(ack_of(&got), Some(MavResult::MAV_RESULT_ACCEPTED));
    assert_eq!(
        ev,
        vec![LinkEvent::Command(Command::SetMode(FlightMode::Offboard))]
    );
    assert_eq!(link.stats().mode_requests_refused, 3);
}

/// MAVSDK Offboard.set_velocity_body(forward 15 m/s, yaw rate 18 °/s): mask 1479, BODY_NED.
fn velocity_body(t_ms: u32) -> MavMessage {
    MavMessage::SET_POSITION_TARGET_LOCAL_NED(SET_POSITION_TARGET_LOCAL_NED_DATA {
        time_boot_ms: t_ms,
        vx: 15.0,
        yaw_rate: 18f32.to_radians(),
        type_mask: PositionTargetTypemask::from_bits_retain(1479),
        target_system: 1,
        target_component: 1,
        coordinate_frame: MavFrame::MAV_FRAME_BODY_NED,
        ..Default::default()
    })
}

#[test]
fn arm_is_accepted_disarm_and_kill_denied_with_reasons() {
    for (cfg, reason) in [
        (px4(), "Disarming denied: not landed"),
        (ardupilot(), "Disarm denied: plane is flying"),
    ] {
        let (mut link, mut peer) = pair(cfg);
        link.tick(&tel(0, 0.0));
        let arm = cmd(
            MavCmd::MAV_CMD_COMPONENT_ARM_DISARM,
            [1.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0],
        );
        let (_, got) = exchange(&mut link, &mut peer, &arm);
        assert_eq!(ack_of(&got), Some(MavResult::MAV_RESULT_ACCEPTED));
        let disarm = cmd(MavCmd::MAV_CMD_COMPONENT_ARM_DISARM, [0.0; 7]);
        let (ev, got) = exchange(&mut link, &mut peer, &disarm);
        assert_eq!(ack_of(&got), Some(MavResult::MAV_RESULT_DENIED));
        assert!(ev.is_empty());
        assert_eq!(texts(&got), vec![reason.to_string()]);
        let kill = cmd(
            MavCmd::MAV_CMD_COMPONENT_ARM_DISARM,
            [0.0, 21196.0, 0.0, 0.0, 0.0, 0.0, 0.0],
        );
        let (_, got) = exchange(&mut link, &mut peer, &kill);
        assert_eq!(ack_of(&got), Some(MavResult::MAV_RESULT_DENIED));
        assert!(texts(&got)[0].starts_with("Kill denied"));
        for c in [MavCmd::MAV_CMD_NAV_TAKEOFF, MavCmd::MAV_CMD_NAV_LAND] {
            let (_, got) = exchange(&mut link, &mut peer, &cmd(c, [0.0; 7]));
            assert_eq!(ack_of(&got), Some(MavResult::MAV_RESULT_DENIED), "{c:?}");
            assert_eq!(texts(&got).len(), 1, "{c:?}: {got:?}");
        }
        // The ACK is addressed to the sender (MAVLink 2 extension fields).
        let got = exchange(&mut link, &mut peer, &arm).1;
        let a = got
            .iter()
            .find_map(|m| match m {
                MavMessage::COMMAND_ACK(a) => Some(a.clone()),
                _ => None,
            })
            .expect("ack");
        assert_eq!((a.target_system, a.target_component), (1, 196));
    }
}

#[test]
fn ardupilot_heartbeat_modes_and_guided_only_setpoints() {
    let (mut link, mut peer) = pair(ardupilot());
    peer.send(&MavMessage::HEARTBEAT(HEARTBEAT_DATA::default()));
    poll(&mut link);
    let h = heartbeat(&mut link, &peer, 0);
    assert_eq!(h.autopilot, MavAutopilot::MAV_AUTOPILOT_ARDUPILOTMEGA);
    assert_eq!(h.custom_mode, 10, "AUTO");
    assert_eq!(h.base_mode.bits(), 217, "ArduPlane's armed AUTO base mode");

    // Setpoints outside GUIDED are refused (ArduPlane ignores them), out loud.
    let sp = global_sp(0);
    let (ev, got) = exchange(&mut link, &mut peer, &sp);
    assert!(ev.is_empty());
    assert!(
        texts(&got).iter().any(|t| t.contains("only in GUIDED")),
        "{got:?}"
    );
    assert_eq!(link.stats().setpoint_rejects.get("mode"), Some(&1));

    // Reposition without the change-mode flag outside GUIDED: FAILED, as ArduPlane.
    let repo = cmd(
        MavCmd::MAV_CMD_DO_REPOSITION,
        [-1.0, 0.0, 0.0, 0.0, 52.271, 10.531, 170.0],
    );
    let (_, got) = exchange(&mut link, &mut peer, &repo);
    assert_eq!(ack_of(&got), Some(MavResult::MAV_RESULT_FAILED));

    // pymavlink set_mode('GUIDED'): DO_SET_MODE (CUSTOM, 15).
    let (ev, got) = exchange(&mut link, &mut peer, &set_mode(1.0, 15.0, 0.0));
    assert_eq!(ack_of(&got), Some(MavResult::MAV_RESULT_ACCEPTED));
    assert_eq!(
        ev,
        vec![LinkEvent::Command(Command::SetMode(FlightMode::Guided))]
    );
    assert_eq!(heartbeat(&mut link, &peer, 1000).custom_mode, 15);
    let (ev, _) = exchange(&mut link, &mut peer, &global_sp(1000));
    assert!(matches!(ev.as_slice(), [LinkEvent::Setpoint(_)]), "{ev:?}");
    let (ev, got) = exchange(&mut link, &mut peer, &repo);
    assert_eq!(ack_of(&got), Some(MavResult::MAV_RESULT_ACCEPTED));
    assert!(matches!(
        ev.as_slice(),
        [LinkEvent::Command(Command::Reposition { .. })]
    ));

    for (number, mode) in [
        (12.0, FlightMode::Hold),
        (11.0, FlightMode::Rtl),
        (10.0, FlightMode::Auto),
    ] {
        let (ev, got) = exchange(&mut link, &mut peer, &set_mode(1.0, number, 0.0));
        assert_eq!(ack_of(&got), Some(MavResult::MAV_RESULT_ACCEPTED));
        assert_eq!(ev, vec![LinkEvent::Command(Command::SetMode(mode))]);
    }
    let (_, got) = exchange(&mut link, &mut peer, &set_mode(1.0, 5.0, 0.0));
    assert_eq!(ack_of(&got), Some(MavResult::MAV_RESULT_FAILED));
    assert_eq!(
        texts(&got),
        vec!["Mode change to FBWA failed: not flown by the bench"]
    );
    let (_, got) = exchange(&mut link, &mut peer, &set_mode(1.0, 99.0, 0.0));
    assert_eq!(ack_of(&got), Some(MavResult::MAV_RESULT_FAILED));
    assert_eq!(texts(&got), vec!["No such mode 99"]);
    // Legacy SET_MODE: no ACK; a refusal still says why (ArduPilot needs the CUSTOM flag).
    let legacy = |base: u8| {
        MavMessage::SET_MODE(SET_MODE_DATA {
            custom_mode: 12,
            target_system: 1,
            base_mode: MavModeFlag::from_bits_retain(base),
        })
    };
    let (ev, got) = exchange(&mut link, &mut peer, &legacy(1));
    assert_eq!(
        ev,
        vec![LinkEvent::Command(Command::SetMode(FlightMode::Hold))]
    );
    assert!(ack_of(&got).is_none());
    let (ev, got) = exchange(&mut link, &mut peer, &legacy(128));
    assert!(ev.is_empty());
    assert!(ack_of(&got).is_none());
    assert_eq!(texts(&got), vec!["No such mode 12"]);
}

/// SET_POSITION_TARGET_GLOBAL_INT position-only, relative altitude (a GUIDED script's).
fn global_sp(t_ms: u32) -> MavMessage {
    MavMessage::SET_POSITION_TARGET_GLOBAL_INT(SET_POSITION_TARGET_GLOBAL_INT_DATA {
        time_boot_ms: t_ms,
        lat_int: 522_710_000,
        lon_int: 105_310_000,
        alt: 90.0,
        type_mask: PositionTargetTypemask::from_bits_retain(0x0FF8),
        target_system: 1,
        target_component: 1,
        coordinate_frame: MavFrame::MAV_FRAME_GLOBAL_RELATIVE_ALT_INT,
        ..Default::default()
    })
}

fn attitude(mask: u8, q: [f32; 4], rates: [f32; 3], thrust: f32) -> MavMessage {
    MavMessage::SET_ATTITUDE_TARGET(SET_ATTITUDE_TARGET_DATA {
        time_boot_ms: 500,
        target_system: 1,
        target_component: 1,
        type_mask: AttitudeTargetTypemask::from_bits_retain(mask),
        q,
        body_roll_rate: rates[0],
        body_pitch_rate: rates[1],
        body_yaw_rate: rates[2],
        thrust,
        ..Default::default()
    })
}

#[test]
fn attitude_targets_are_passed_on_and_bad_ones_refused_out_loud() {
    let (mut link, mut peer) = pair(LinkConfig {
        raw_log: true,
        ..px4()
    });
    link.tick(&tel(0, 0.0));
    // MAVSDK set_attitude_rate: attitude ignored (mask 128), body rates + thrust.
    let (ev, _) = exchange(
        &mut link,
        &mut peer,
        &attitude(0x80, [0.0; 4], [0.0, 0.0, 0.3], 0.5),
    );
    let [LinkEvent::AttitudeTarget(at)] = ev.as_slice() else {
        panic!("{ev:?}")
    };
    assert!((at.yaw_rate_rps.unwrap() - 0.3).abs() < 1e-6);
    assert_eq!(at.roll_rad, None);
    // MAVSDK set_attitude: rates ignored (mask 7), roll 20° quaternion.
    let half = 10f32.to_radians();
    let (ev, _) = exchange(
        &mut link,
        &mut peer,
        &attitude(0x07, [half.cos(), half.sin(), 0.0, 0.0], [0.0; 3], 0.5),
    );
    let [LinkEvent::AttitudeTarget(at)] = ev.as_slice() else {
        panic!("{ev:?}")
    };
    assert!((at.roll_rad.unwrap() - 20f64.to_radians()).abs() < 1e-5);
    assert_eq!(link.stats().attitude_targets_accepted, 2);
    // NaN and zero quaternions, infinite rates, actuator control: refused, counted, said.
    for bad in [
        attitude(0x07, [f32::NAN, 0.0, 0.0, 0.0], [0.0; 3], 0.5),
        attitude(0x07, [0.0; 4], [0.0; 3], 0.5),
        attitude(0x80, [0.0; 4], [f32::INFINITY, 0.0, 0.0], 0.5),
        MavMessage::SET_ACTUATOR_CONTROL_TARGET(SET_ACTUATOR_CONTROL_TARGET_DATA {
            target_system: 1,
            target_component: 1,
            ..Default::default()
        }),
    ] {
        let (ev, got) = exchange(&mut link, &mut peer, &bad);
        assert!(ev.is_empty());
        assert_eq!(texts(&got).len(), 1, "{bad:?}: {got:?}");
    }
    let r = &link.stats().setpoint_rejects;
    assert_eq!(
        (
            r.get("non-finite"),
            r.get("quaternion"),
            r.get("out-of-range"),
            r.get("unsupported")
        ),
        (Some(&1), Some(&1), Some(&1), Some(&1))
    );
    let raw = link.drain_raw_log();
    assert_eq!(
        raw.iter().filter(|r| r.name == "SETPOINT_REJECTED").count(),
        4
    );
}

#[test]
fn a_stream_of_bad_setpoints_is_rate_limited_but_every_one_counted() {
    let (mut link, mut peer) = pair(px4());
    let bad = |t| {
        MavMessage::SET_POSITION_TARGET_LOCAL_NED(SET_POSITION_TARGET_LOCAL_NED_DATA {
            time_boot_ms: t,
            vx: f32::NAN,
            type_mask: PositionTargetTypemask::from_bits_retain(1479),
            target_system: 1,
            target_component: 1,
            coordinate_frame: MavFrame::MAV_FRAME_LOCAL_NED,
            ..Default::default()
        })
    };
    let mut got = Vec::new();
    // 50 Hz for two seconds of sim time.
    for i in 0..100u32 {
        link.tick(&tel(i * 20, 0.0));
        peer.send(&bad(i * 20));
        link.poll_timeout(std::time::Duration::from_millis(50));
        got.extend(peer.drain());
    }
    got.extend(peer.settle());
    let t = texts(&got);
    assert_eq!(t.len(), 2, "one per {STATUSTEXT_INTERVAL_MS} ms: {t:?}");
    assert!(t[1].ends_with("(+49 more)"), "{t:?}");
    assert_eq!(link.stats().setpoint_rejects.get("non-finite"), Some(&100));
    assert_eq!(link.stats().statustexts_held_back, 98);
    // Every one still acknowledged the state it answered (lockstep).
    assert!(link.fsw_acknowledged(1980));
}

#[test]
fn reposition_needs_hold_or_the_change_mode_flag_on_px4() {
    let (mut link, mut peer) = pair(px4());
    link.tick(&tel(0, 0.0));
    let at = |flags: f32| {
        MavMessage::COMMAND_INT(COMMAND_INT_DATA {
            param1: -1.0,
            param2: flags,
            param4: f32::NAN,
            x: 522_710_000,
            y: 105_310_000,
            z: 170.0,
            command: MavCmd::MAV_CMD_DO_REPOSITION,
            target_system: 1,
            target_component: 1,
            frame: MavFrame::MAV_FRAME_GLOBAL_INT,
            ..Default::default()
        })
    };
    peer.send(&at(0.0));
    assert!(poll(&mut link).is_empty());
    let got = peer.wait_for(|m| matches!(m, MavMessage::COMMAND_ACK(_)));
    assert_eq!(ack_of(&got), Some(MavResult::MAV_RESULT_DENIED));
    assert_eq!(texts(&got).len(), 1);
    // MAVSDK goto_location: COMMAND_INT, GLOBAL_INT, flag CHANGE_MODE.
    peer.send(&at(1.0));
    let ev = poll(&mut link);
    assert!(
        matches!(ev.as_slice(), [LinkEvent::Command(Command::Reposition { alt_msl_m, .. })] if *alt_msl_m == 170.0)
    );
    assert_eq!(link.mode(), FlightMode::Guided);
    assert_eq!(
        heartbeat(&mut link, &peer, 1000).custom_mode,
        px4_custom(4, 3),
        "PX4 repositions in Hold"
    );
    // DO_CHANGE_ALTITUDE relative to home (home = 160 − 80 = 80 m MSL).
    let (ev, got) = exchange(
        &mut link,
        &mut peer,
        &cmd(
            MavCmd::MAV_CMD_DO_CHANGE_ALTITUDE,
            [50.0, 3.0, 0.0, 0.0, 0.0, 0.0, 0.0],
        ),
    );
    assert_eq!(ack_of(&got), Some(MavResult::MAV_RESULT_ACCEPTED));
    assert_eq!(
        ev,
        vec![LinkEvent::Command(Command::ChangeAltitude {
            alt_msl_m: 130.0
        })]
    );
}

fn item_of(got: &[MavMessage]) -> Option<MISSION_ITEM_INT_DATA> {
    got.iter().find_map(|m| match m {
        MavMessage::MISSION_ITEM_INT(i) => Some(i.clone()),
        _ => None,
    })
}

fn request(seq: u16, mission_type: MavMissionType) -> MavMessage {
    MavMessage::MISSION_REQUEST_INT(MISSION_REQUEST_INT_DATA {
        seq,
        target_system: 1,
        target_component: 1,
        mission_type,
    })
}

fn count_of(got: &[MavMessage]) -> Option<(u16, MavMissionType)> {
    got.iter().find_map(|m| match m {
        MavMessage::MISSION_COUNT(c) => Some((c.count, c.mission_type)),
        _ => None,
    })
}

fn mission_ack_of(got: &[MavMessage]) -> Option<(MavMissionResult, MavMissionType)> {
    got.iter().find_map(|m| match m {
        MavMessage::MISSION_ACK(a) => Some((a.mavtype, a.mission_type)),
        _ => None,
    })
}

#[test]
fn relative_altitude_items_as_mavsdk_mission_wants_them() {
    let (mut link, mut peer) = pair(px4());
    link.set_mission(vec![
        MissionItem::waypoint_relative(0, 52.27, 10.53, 80.0, 20.0),
        MissionItem::waypoint_relative(1, 52.275, 10.53, 90.0, 20.0),
    ]);
    link.tick(&tel(0, 0.0));
    let (_, got) = exchange(
        &mut link,
        &mut peer,
        &MavMessage::MISSION_REQUEST_LIST(MISSION_REQUEST_LIST_DATA {
            target_system: 1,
            target_component: 1,
            mission_type: MavMissionType::MAV_MISSION_TYPE_MISSION,
        }),
    );
    assert_eq!(
        count_of(&got),
        Some((2, MavMissionType::MAV_MISSION_TYPE_MISSION))
    );
    let (_, got) = exchange(
        &mut link,
        &mut peer,
        &request(1, MavMissionType::MAV_MISSION_TYPE_MISSION),
    );
    let it = item_of(&got).expect("item 1");
    assert_eq!(it.frame, MavFrame::MAV_FRAME_GLOBAL_RELATIVE_ALT_INT);
    assert_eq!((it.seq, it.z, it.autocontinue, it.current), (1, 90.0, 1, 0));
    assert_eq!(it.mission_type, MavMissionType::MAV_MISSION_TYPE_MISSION);
}

#[test]
fn fences_and_rally_points_are_empty_and_refused() {
    let (mut link, mut peer) = pair(px4());
    link.set_mission(vec![MissionItem::waypoint(0, 52.27, 10.53, 160.0, 20.0)]);
    link.tick(&tel(0, 0.0));
    for t in [
        MavMissionType::MAV_MISSION_TYPE_FENCE,
        MavMissionType::MAV_MISSION_TYPE_RALLY,
    ] {
        let (_, got) = exchange(
            &mut link,
            &mut peer,
            &MavMessage::MISSION_REQUEST_LIST(MISSION_REQUEST_LIST_DATA {
                target_system: 1,
                target_component: 1,
                mission_type: t,
            }),
        );
        assert_eq!(count_of(&got), Some((0, t)));
        let (_, got) = exchange(&mut link, &mut peer, &request(0, t));
        assert_eq!(
            mission_ack_of(&got),
            Some((MavMissionResult::MAV_MISSION_INVALID_SEQUENCE, t))
        );
        let upload = |count| {
            MavMessage::MISSION_COUNT(MISSION_COUNT_DATA {
                count,
                target_system: 1,
                target_component: 1,
                mission_type: t,
                ..Default::default()
            })
        };
        let (ev, got) = exchange(&mut link, &mut peer, &upload(3));
        assert!(ev.is_empty());
        assert_eq!(
            mission_ack_of(&got),
            Some((MavMissionResult::MAV_MISSION_UNSUPPORTED, t))
        );
        assert_eq!(texts(&got).len(), 1);
        let (ev, got) = exchange(&mut link, &mut peer, &upload(0));
        assert!(ev.is_empty(), "an empty fence is not an empty mission");
        assert_eq!(
            mission_ack_of(&got),
            Some((MavMissionResult::MAV_MISSION_ACCEPTED, t))
        );
        let (ev, got) = exchange(
            &mut link,
            &mut peer,
            &MavMessage::MISSION_CLEAR_ALL(MISSION_CLEAR_ALL_DATA {
                target_system: 1,
                target_component: 1,
                mission_type: t,
            }),
        );
        assert!(ev.is_empty());
        assert_eq!(
            mission_ack_of(&got),
            Some((MavMissionResult::MAV_MISSION_ACCEPTED, t))
        );
    }
    assert_eq!(link.mission().len(), 1, "the flight plan is untouched");
}

#[test]
fn ardupilot_serves_home_as_item_zero_and_numbers_from_one() {
    let (mut link, mut peer) = pair(ardupilot());
    link.set_mission(vec![
        MissionItem::waypoint_relative(0, 52.27, 10.53, 80.0, 20.0),
        MissionItem::waypoint_relative(1, 52.275, 10.53, 90.0, 20.0),
    ]);
    link.set_mission_home(52.2695, 10.5295, 84.0);
    link.tick(&tel(0, 0.0));
    let (_, got) = exchange(
        &mut link,
        &mut peer,
        &MavMessage::MISSION_REQUEST_LIST(MISSION_REQUEST_LIST_DATA {
            target_system: 1,
            target_component: 1,
            ..Default::default()
        }),
    );
    assert_eq!(count_of(&got).map(|c| c.0), Some(3));
    let (_, got) = exchange(
        &mut link,
        &mut peer,
        &request(0, MavMissionType::MAV_MISSION_TYPE_MISSION),
    );
    let home = item_of(&got).expect("home");
    assert_eq!(
        (home.seq, home.x, home.z, home.current),
        (0, 522_695_000, 84.0, 0)
    );
    let (_, got) = exchange(
        &mut link,
        &mut peer,
        &request(1, MavMissionType::MAV_MISSION_TYPE_MISSION),
    );
    let first = item_of(&got).expect("item 1");
    assert_eq!(
        (first.seq, first.x, first.z, first.current),
        (1, 522_700_000, 80.0, 1)
    );
    let (_, got) = exchange(
        &mut link,
        &mut peer,
        &request(3, MavMissionType::MAV_MISSION_TYPE_MISSION),
    );
    assert_eq!(
        mission_ack_of(&got).map(|a| a.0),
        Some(MavMissionResult::MAV_MISSION_INVALID_SEQUENCE)
    );
    // MISSION_CURRENT and MISSION_ITEM_REACHED number as the wire does.
    link.mission_item_reached(0);
    link.set_mission_current(1);
    link.tick(&tel(1000, 0.0));
    let got = peer.wait_for(|m| matches!(m, MavMessage::MISSION_CURRENT(_)));
    assert!(
        got.iter()
            .any(|m| matches!(m, MavMessage::MISSION_ITEM_REACHED(r) if r.seq == 1))
    );
    assert!(
        got.iter()
            .any(|m| matches!(m, MavMessage::MISSION_CURRENT(c) if c.seq == 2 && c.total == 3))
    );
    // MISSION_SET_CURRENT 1 on the wire is the bench's first waypoint.
    let (ev, _) = exchange(
        &mut link,
        &mut peer,
        &MavMessage::MISSION_SET_CURRENT(MISSION_SET_CURRENT_DATA {
            seq: 1,
            target_system: 1,
            target_component: 1,
        }),
    );
    assert_eq!(
        ev,
        vec![LinkEvent::Command(Command::MissionSetCurrent { seq: 0 })]
    );

    // An upload (MAVProxy wp load, MAVSDK MissionRaw): item 0 is home and is dropped.
    let (_, got) = exchange(
        &mut link,
        &mut peer,
        &MavMessage::MISSION_COUNT(MISSION_COUNT_DATA {
            count: 2,
            target_system: 1,
            target_component: 1,
            ..Default::default()
        }),
    );
    assert!(
        got.iter()
            .any(|m| matches!(m, MavMessage::MISSION_REQUEST_INT(r) if r.seq == 0))
    );
    let mut events = Vec::new();
    for (seq, z) in [(0u16, 0.0f32), (1, 70.0)] {
        peer.send(&MavMessage::MISSION_ITEM_INT(MISSION_ITEM_INT_DATA {
            seq,
            x: 522_800_000,
            y: 105_200_000,
            z,
            command: MavCmd::MAV_CMD_NAV_WAYPOINT,
            frame: MavFrame::MAV_FRAME_GLOBAL_RELATIVE_ALT_INT,
            target_system: 1,
            target_component: 1,
            autocontinue: 1,
            ..Default::default()
        }));
        events.extend(poll(&mut link));
        peer.settle();
    }
    let [LinkEvent::Command(Command::MissionUploaded(items))] = events.as_slice() else {
        panic!("{events:?}")
    };
    assert_eq!(items.len(), 1);
    assert_eq!(
        (items[0].seq, items[0].z_alt_m, items[0].frame),
        (0, 70.0, MissionFrame::GlobalRelativeAlt)
    );
}

#[test]
fn hostile_command_values_never_panic_and_are_always_answered() {
    for cfg in [px4(), ardupilot()] {
        let (mut link, mut peer) = pair(cfg);
        link.set_mission(vec![MissionItem::waypoint(0, 52.27, 10.53, 160.0, 20.0)]);
        link.tick(&tel(0, 0.0));
        let weird = [
            f32::NAN,
            f32::INFINITY,
            -f32::INFINITY,
            -1.0,
            1e30,
            -1e30,
            65535.0,
            4.5,
        ];
        let cmds = [
            MavCmd::MAV_CMD_DO_SET_MODE,
            MavCmd::MAV_CMD_COMPONENT_ARM_DISARM,
            MavCmd::MAV_CMD_DO_REPOSITION,
            MavCmd::MAV_CMD_DO_CHANGE_SPEED,
            MavCmd::MAV_CMD_DO_CHANGE_ALTITUDE,
            MavCmd::MAV_CMD_MISSION_START,
            MavCmd::MAV_CMD_DO_SET_MISSION_CURRENT,
            MavCmd::MAV_CMD_NAV_RETURN_TO_LAUNCH,
        ];
        for c in cmds {
            for &w in &weird {
                let (_, got) = exchange(&mut link, &mut peer, &cmd(c, [w; 7]));
                assert!(ack_of(&got).is_some(), "{c:?} with {w} got no ACK");
            }
        }
        // Out-of-range sequence numbers and legacy SET_MODE garbage.
        for seq in [1u16, 2, 100, u16::MAX] {
            let (_, got) = exchange(
                &mut link,
                &mut peer,
                &request(seq, MavMissionType::MAV_MISSION_TYPE_MISSION),
            );
            assert!(
                item_of(&got).is_some() || mission_ack_of(&got).is_some(),
                "seq {seq} unanswered"
            );
        }
        for cm in [0u32, u32::MAX, 0xFF00_0000, 6 << 16] {
            for base in [0u8, 1, 0xFF] {
                peer.send(&MavMessage::SET_MODE(SET_MODE_DATA {
                    custom_mode: cm,
                    target_system: 1,
                    base_mode: MavModeFlag::from_bits_retain(base),
                }));
                poll(&mut link);
            }
        }
        link.tick(&tel(5000, 0.0));
        assert!(
            !peer
                .wait_for(|m| matches!(m, MavMessage::HEARTBEAT(_)))
                .is_empty()
        );
    }
}
