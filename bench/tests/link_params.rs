//! The vehicle's health, identity and parameters over real loopback UDP, for
//! both autopilot personalities: SYS_STATUS, GPS_RAW_INT, HOME_POSITION,
//! EXTENDED_SYS_STATE, PING, AUTOPILOT_VERSION, the parameter protocol, the
//! FTP refusal, hostile parameter input, and parameters that change the flight.
#![allow(deprecated)]
// Every MAVLink literal ends in `..Default::default()`, as the link's own do
// (extension fields appear with `mav2-message-extensions`).
#![allow(clippy::needless_update)]

use crate::link_common as common;

use std::net::{SocketAddr, UdpSocket};
use std::time::Duration;

use common::{Peer, pair, poll, tel};
use mavlink::dialects::common::*;
use mavlink::{MavHeader, MavlinkReader, MessageData};
use skybench::link::{
    Autopilot, GnssAccuracy, LinkConfig, LinkEvent, PARAM_SLICE, ParamChange, VehicleLink,
    VehicleParam, VehicleParams,
};
use skybench::rig::{Rig, RigConfig};

fn cfg(autopilot: Autopilot) -> LinkConfig {
    LinkConfig {
        autopilot,
        ..LinkConfig::default()
    }
}

fn heartbeat() -> MavMessage {
    MavMessage::HEARTBEAT(HEARTBEAT_DATA {
        mavtype: MavType::MAV_TYPE_ONBOARD_CONTROLLER,
        autopilot: MavAutopilot::MAV_AUTOPILOT_INVALID,
        ..Default::default()
    })
}

/// A link and a peer it already knows (it replies to whoever spoke last).
fn connected(autopilot: Autopilot) -> (VehicleLink, Peer) {
    let (mut link, mut peer) = pair(cfg(autopilot));
    peer.send(&heartbeat());
    poll(&mut link);
    peer.drain();
    (link, peer)
}

fn cmd_long(command: MavCmd, p1: f32) -> MavMessage {
    common::command_long(command, [p1, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0])
}

fn sys_status(msgs: &[MavMessage]) -> Vec<SYS_STATUS_DATA> {
    msgs.iter()
        .filter_map(|m| match m {
            MavMessage::SYS_STATUS(d) => Some(d.clone()),
            _ => None,
        })
        .collect()
}

fn param_values(msgs: &[MavMessage]) -> Vec<PARAM_VALUE_DATA> {
    msgs.iter()
        .filter_map(|m| match m {
            MavMessage::PARAM_VALUE(d) => Some(d.clone()),
            _ => None,
        })
        .collect()
}

fn id_str(id: &[u8; 16]) -> String {
    let end = id.iter().position(|&b| b == 0).unwrap_or(16);
    String::from_utf8_lossy(&id[..end]).into_owned()
}

fn read_by_name(name: &str) -> MavMessage {
    MavMessage::PARAM_REQUEST_READ(PARAM_REQUEST_READ_DATA {
        param_index: -1,
        target_system: 1,
        target_component: 1,
        param_id: name.into(),
        ..Default::default()
    })
}

fn read_by_index(index: i16) -> MavMessage {
    MavMessage::PARAM_REQUEST_READ(PARAM_REQUEST_READ_DATA {
        param_index: index,
        target_system: 1,
        target_component: 1,
        ..Default::default()
    })
}

fn set(name: &str, value: f32, kind: MavParamType) -> MavMessage {
    MavMessage::PARAM_SET(PARAM_SET_DATA {
        param_value: value,
        target_system: 1,
        target_component: 1,
        param_id: name.into(),
        param_type: kind,
        ..Default::default()
    })
}

fn list() -> MavMessage {
    MavMessage::PARAM_REQUEST_LIST(PARAM_REQUEST_LIST_DATA {
        target_system: 1,
        target_component: 1,
        ..Default::default()
    })
}

/// Sends `msg`, polls the link, returns its events and what the peer got.
fn exchange(
    link: &mut VehicleLink,
    peer: &mut Peer,
    msg: &MavMessage,
) -> (Vec<LinkEvent>, Vec<MavMessage>) {
    peer.send(msg);
    let ev = poll(link);
    (ev, peer.settle())
}

#[test]
fn sys_status_reports_every_sensor_healthy_and_the_battery_unknown() {
    for ap in [Autopilot::Px4, Autopilot::ArduPilot] {
        let (mut link, peer) = connected(ap);
        link.tick(&tel(0, 0.0));
        let s = sys_status(&peer.settle());
        assert_eq!(s.len(), 1, "{ap:?}: one SYS_STATUS at t = 0");
        let s = &s[0];
        use MavSysStatusSensor as S;
        let needed = S::MAV_SYS_STATUS_SENSOR_3D_GYRO
            | S::MAV_SYS_STATUS_SENSOR_3D_ACCEL
            | S::MAV_SYS_STATUS_SENSOR_3D_MAG
            | S::MAV_SYS_STATUS_SENSOR_ABSOLUTE_PRESSURE
            | S::MAV_SYS_STATUS_SENSOR_DIFFERENTIAL_PRESSURE
            | S::MAV_SYS_STATUS_SENSOR_GPS
            | S::MAV_SYS_STATUS_AHRS
            | S::MAV_SYS_STATUS_PREARM_CHECK;
        assert!(s.onboard_control_sensors_present.contains(needed), "{s:?}");
        assert_eq!(
            s.onboard_control_sensors_health,
            s.onboard_control_sensors_present
        );
        assert_eq!(
            s.onboard_control_sensors_enabled,
            s.onboard_control_sensors_present
        );
        assert!(
            !s.onboard_control_sensors_present
                .contains(S::MAV_SYS_STATUS_SENSOR_BATTERY),
            "no battery monitor"
        );
        assert_eq!(
            (s.voltage_battery, s.current_battery, s.battery_remaining),
            (u16::MAX, -1, -1)
        );
    }
}

#[test]
fn poor_gnss_accuracy_clears_the_gps_health_bit() {
    let (mut link, peer) = connected(Autopilot::Px4);
    link.set_gnss_accuracy(GnssAccuracy {
        eph_m: 6.0,
        epv_m: 9.0,
    });
    link.tick(&tel(0, 0.0));
    let msgs = peer.settle();
    let s = &sys_status(&msgs)[0];
    let gps = MavSysStatusSensor::MAV_SYS_STATUS_SENSOR_GPS;
    assert!(s.onboard_control_sensors_present.contains(gps));
    assert!(!s.onboard_control_sensors_health.contains(gps));
    assert!(
        s.onboard_control_sensors_health
            .contains(MavSysStatusSensor::MAV_SYS_STATUS_SENSOR_3D_GYRO)
    );
    let g = msgs
        .iter()
        .find_map(|m| match m {
            MavMessage::GPS_RAW_INT(d) => Some(d.clone()),
            _ => None,
        })
        .expect("GPS_RAW_INT");
    assert_eq!((g.eph, g.epv), (600, 900));
}

#[test]
fn gps_raw_int_is_a_3d_fix_at_the_telemetry_position() {
    let (mut link, peer) = connected(Autopilot::Px4);
    let t = tel(1000, std::f64::consts::FRAC_PI_2);
    link.tick(&t);
    let g = peer
        .settle()
        .iter()
        .find_map(|m| match m {
            MavMessage::GPS_RAW_INT(d) => Some(d.clone()),
            _ => None,
        })
        .expect("GPS_RAW_INT");
    assert_eq!(g.fix_type, GpsFixType::GPS_FIX_TYPE_3D_FIX);
    assert!(g.satellites_visible >= 6);
    assert_eq!(g.lat, (t.lat_deg * 1e7).round() as i32);
    assert_eq!(g.lon, (t.lon_deg * 1e7).round() as i32);
    assert_eq!(g.alt, 160_000);
    assert_eq!(g.vel, 1500, "15 m/s ground speed");
    assert_eq!(g.cog, 9000, "heading east");
    assert_eq!(g.time_usec, t.time_unix_usec);
    assert!(g.eph < 300, "a healthy fix is better than 3 m");
}

#[test]
fn home_is_the_first_position_streamed_and_on_request() {
    let (mut link, mut peer) = connected(Autopilot::Px4);
    let first = tel(0, 0.0);
    link.tick(&first);
    let mut moved = tel(20, 0.0);
    moved.position_ned = [400.0, -30.0, -120.0];
    moved.lat_deg += 0.003;
    moved.alt_msl_m = 200.0;
    moved.rel_alt_m = 120.0;
    peer.drain();
    for command in [
        cmd_long(
            MavCmd::MAV_CMD_REQUEST_MESSAGE,
            HOME_POSITION_DATA::ID as f32,
        ),
        cmd_long(MavCmd::MAV_CMD_GET_HOME_POSITION, 0.0),
    ] {
        let (_, msgs) = exchange(&mut link, &mut peer, &command);
        assert!(msgs.iter().any(|m| matches!(m,
            MavMessage::COMMAND_ACK(a) if a.result == MavResult::MAV_RESULT_ACCEPTED)));
        link.tick(&moved);
        let homes: Vec<_> = peer
            .settle()
            .into_iter()
            .filter_map(|m| match m {
                MavMessage::HOME_POSITION(h) => Some(h),
                _ => None,
            })
            .collect();
        assert_eq!(homes.len(), 1, "one HOME_POSITION per request");
        let h = &homes[0];
        assert_eq!(h.latitude, (first.lat_deg * 1e7).round() as i32);
        assert_eq!(h.longitude, (first.lon_deg * 1e7).round() as i32);
        assert_eq!(h.altitude, 80_000, "alt_msl − rel_alt of the first tick");
        assert_eq!([h.x, h.y, h.z], [100.0, 50.0, 0.0]);
    }
    // Streamed at 0.5 Hz, SYS_STATUS and EXTENDED_SYS_STATE at 1 Hz.
    let (mut link, peer) = connected(Autopilot::ArduPilot);
    let mut all = Vec::new();
    for t in (0..4000).step_by(20) {
        link.tick(&tel(t, 0.0));
        all.extend(peer.drain());
    }
    all.extend(peer.settle());
    let count = |f: fn(&MavMessage) -> bool| all.iter().filter(|m| f(m)).count();
    assert_eq!(count(|m| matches!(m, MavMessage::HOME_POSITION(_))), 2);
    assert_eq!(count(|m| matches!(m, MavMessage::SYS_STATUS(_))), 4);
    assert_eq!(count(|m| matches!(m, MavMessage::GPS_RAW_INT(_))), 4);
    assert_eq!(count(|m| matches!(m, MavMessage::EXTENDED_SYS_STATE(_))), 4);
}

#[test]
fn extended_sys_state_says_in_air() {
    let (mut link, peer) = connected(Autopilot::Px4);
    link.tick(&tel(0, 0.0));
    let e = peer
        .settle()
        .iter()
        .find_map(|m| match m {
            MavMessage::EXTENDED_SYS_STATE(d) => Some(d.clone()),
            _ => None,
        })
        .expect("EXTENDED_SYS_STATE");
    assert_eq!(e.landed_state, MavLandedState::MAV_LANDED_STATE_IN_AIR);
    assert_eq!(e.vtol_state, MavVtolState::MAV_VTOL_STATE_UNDEFINED);
}

#[test]
fn set_message_interval_reaches_the_new_streams() {
    let (mut link, mut peer) = connected(Autopilot::Px4);
    let msg = MavMessage::COMMAND_LONG(COMMAND_LONG_DATA {
        param1: SYS_STATUS_DATA::ID as f32,
        param2: 200_000.0,
        command: MavCmd::MAV_CMD_SET_MESSAGE_INTERVAL,
        target_system: 1,
        target_component: 1,
        ..Default::default()
    });
    let (_, msgs) = exchange(&mut link, &mut peer, &msg);
    assert!(msgs.iter().any(|m| matches!(m,
        MavMessage::COMMAND_ACK(a) if a.result == MavResult::MAV_RESULT_ACCEPTED)));
    let mut n = 0;
    for t in (0..1000).step_by(20) {
        link.tick(&tel(t, 0.0));
        n += sys_status(&peer.drain()).len();
    }
    n += sys_status(&peer.settle()).len();
    assert_eq!(n, 5, "5 Hz");
}

#[test]
fn ping_requests_are_answered_and_replies_ignored() {
    let (mut link, mut peer) = connected(Autopilot::ArduPilot);
    let ping = |target_system, target_component| {
        MavMessage::PING(PING_DATA {
            time_usec: 123_456,
            seq: 42,
            target_system,
            target_component,
            ..Default::default()
        })
    };
    let (_, msgs) = exchange(&mut link, &mut peer, &ping(0, 0));
    let pongs: Vec<_> = msgs
        .iter()
        .filter_map(|m| match m {
            MavMessage::PING(p) => Some(p.clone()),
            _ => None,
        })
        .collect();
    assert_eq!(pongs.len(), 1);
    assert_eq!(
        (pongs[0].time_usec, pongs[0].seq),
        (123_456, 42),
        "echoes the request"
    );
    assert_eq!(
        (pongs[0].target_system, pongs[0].target_component),
        (1, 196),
        "to its sender"
    );
    let (_, msgs) = exchange(&mut link, &mut peer, &ping(1, 1));
    assert!(!msgs.iter().any(|m| matches!(m, MavMessage::PING(_))));
}

#[test]
fn autopilot_version_per_personality() {
    let version = |ap: Autopilot, system_id: u8| {
        let (mut link, mut peer) = pair(LinkConfig {
            system_id,
            ..cfg(ap)
        });
        let mut m = cmd_long(MavCmd::MAV_CMD_REQUEST_AUTOPILOT_CAPABILITIES, 1.0);
        if let MavMessage::COMMAND_LONG(c) = &mut m {
            c.target_system = system_id;
        }
        exchange(&mut link, &mut peer, &m);
        link.tick(&tel(0, 0.0));
        peer.settle()
            .into_iter()
            .find_map(|m| match m {
                MavMessage::AUTOPILOT_VERSION(v) => Some(v),
                _ => None,
            })
            .expect("AUTOPILOT_VERSION")
    };
    use MavProtocolCapability as C;
    let px4 = version(Autopilot::Px4, 1);
    assert!(px4.capabilities.contains(
        C::MAV_PROTOCOL_CAPABILITY_PARAM_ENCODE_BYTEWISE
            | C::MAV_PROTOCOL_CAPABILITY_MISSION_INT
            | C::MAV_PROTOCOL_CAPABILITY_COMMAND_INT
            | C::MAV_PROTOCOL_CAPABILITY_MAVLINK2
            | C::MAV_PROTOCOL_CAPABILITY_SET_POSITION_TARGET_LOCAL_NED
            | C::MAV_PROTOCOL_CAPABILITY_SET_POSITION_TARGET_GLOBAL_INT
    ));
    assert!(
        !px4.capabilities
            .contains(C::MAV_PROTOCOL_CAPABILITY_PARAM_ENCODE_C_CAST)
    );
    assert_eq!(px4.flight_sw_version >> 16, 0x010F, "PX4 v1.15");
    assert_eq!(px4.flight_sw_version & 0xFF, 0xFF, "a release");
    let ap = version(Autopilot::ArduPilot, 1);
    assert!(
        ap.capabilities
            .contains(C::MAV_PROTOCOL_CAPABILITY_PARAM_ENCODE_C_CAST)
    );
    assert!(
        !ap.capabilities
            .contains(C::MAV_PROTOCOL_CAPABILITY_PARAM_ENCODE_BYTEWISE)
    );
    assert_eq!(ap.flight_sw_version >> 16, 0x0405, "ArduPlane 4.5");
    for v in [&px4, &ap] {
        assert!(!v.capabilities.contains(C::MAV_PROTOCOL_CAPABILITY_FTP));
        assert_ne!(v.uid, 0);
    }
    assert_eq!(px4.uid, version(Autopilot::Px4, 1).uid, "deterministic");
    assert_ne!(
        px4.uid,
        version(Autopilot::Px4, 7).uid,
        "from the system id"
    );
}

/// Requests the list and collects every PARAM_VALUE (ticks send the slices).
fn full_list(link: &mut VehicleLink, peer: &mut Peer) -> (usize, Vec<PARAM_VALUE_DATA>) {
    let (_, first) = exchange(link, peer, &list());
    let first = param_values(&first);
    let mut all = first.clone();
    for t in 0..20 {
        link.tick(&tel(t * 20, 0.0));
        all.extend(param_values(&peer.drain()));
    }
    all.extend(param_values(&peer.settle()));
    (first.len(), all)
}

#[test]
fn param_list_is_complete_indexed_and_paced() {
    for (ap, names) in [
        (
            Autopilot::Px4,
            &[
                "COM_OF_LOSS_T",
                "NAV_ACC_RAD",
                "FW_AIRSPD_TRIM",
                "FW_R_LIM",
                "MAV_SYS_ID",
                "SYS_AUTOSTART",
                "MAV_TYPE",
            ][..],
        ),
        (
            Autopilot::ArduPilot,
            &[
                "SYSID_THISMAV",
                "WP_RADIUS",
                "AIRSPEED_CRUISE",
                "ROLL_LIMIT_DEG",
                "RTL_ALTITUDE",
            ][..],
        ),
    ] {
        let (mut link, mut peer) = connected(ap);
        let (first_slice, all) = full_list(&mut link, &mut peer);
        assert!(
            first_slice > 0 && first_slice <= PARAM_SLICE,
            "{ap:?}: {first_slice}"
        );
        let count = usize::from(all[0].param_count);
        assert!(count > PARAM_SLICE, "the list spans several slices");
        assert_eq!(all.len(), count, "{ap:?}: each parameter once");
        let mut indices: Vec<_> = all.iter().map(|p| usize::from(p.param_index)).collect();
        indices.sort_unstable();
        assert_eq!(indices, (0..count).collect::<Vec<_>>());
        assert!(all.iter().all(|p| usize::from(p.param_count) == count));
        let got: Vec<_> = all.iter().map(|p| id_str(&p.param_id)).collect();
        for n in names {
            assert!(got.iter().any(|g| g == n), "{ap:?}: {n} in {got:?}");
        }
        // A second request restarts the list.
        let (_, again) = full_list(&mut link, &mut peer);
        assert_eq!(again.len(), count);
    }
}

#[test]
fn param_read_by_name_and_index() {
    let (mut link, mut peer) = connected(Autopilot::Px4);
    let (_, msgs) = exchange(&mut link, &mut peer, &read_by_name("NAV_ACC_RAD"));
    let p = &param_values(&msgs)[0];
    assert_eq!(id_str(&p.param_id), "NAV_ACC_RAD");
    assert_eq!(p.param_value, 10.0);
    assert_eq!(p.param_type, MavParamType::MAV_PARAM_TYPE_REAL32);
    let index = p.param_index;
    assert_ne!(index, u16::MAX, "PX4 sends the real index");
    let (_, msgs) = exchange(&mut link, &mut peer, &read_by_index(index as i16));
    assert_eq!(id_str(&param_values(&msgs)[0].param_id), "NAV_ACC_RAD");
    // Unknown: PX4 answers PARAM_ERROR, ArduPilot stays silent.
    let (_, msgs) = exchange(&mut link, &mut peer, &read_by_name("NO_SUCH_PARAM"));
    let e = msgs
        .iter()
        .find_map(|m| match m {
            MavMessage::PARAM_ERROR(e) => Some(e.clone()),
            _ => None,
        })
        .expect("PARAM_ERROR");
    assert_eq!(e.error, MavParamError::MAV_PARAM_ERROR_DOES_NOT_EXIST);
    assert_eq!(id_str(&e.param_id), "NO_SUCH_PARAM");
    assert_eq!((e.target_system, e.target_component), (1, 196));
    assert_eq!(link.stats().param_unknown, 1);

    let (mut link, mut peer) = connected(Autopilot::ArduPilot);
    let (_, msgs) = exchange(&mut link, &mut peer, &read_by_name("WP_RADIUS"));
    let p = &param_values(&msgs)[0];
    assert_eq!(p.param_value, 10.0);
    assert_eq!(p.param_type, MavParamType::MAV_PARAM_TYPE_INT16);
    assert_eq!(p.param_index, u16::MAX, "ArduPilot echoes index −1");
    let (_, msgs) = exchange(&mut link, &mut peer, &read_by_name("NO_SUCH_PARAM"));
    assert!(msgs.is_empty(), "{msgs:?}");
    let (_, msgs) = exchange(&mut link, &mut peer, &read_by_index(500));
    assert!(msgs.is_empty(), "{msgs:?}");
    assert_eq!(link.stats().param_unknown, 2);
}

#[test]
fn integer_params_are_bytewise_for_px4_and_cast_for_ardupilot() {
    let (mut link, mut peer) = connected(Autopilot::Px4);
    let (_, msgs) = exchange(&mut link, &mut peer, &read_by_name("SYS_AUTOSTART"));
    let p = &param_values(&msgs)[0];
    assert_eq!(p.param_type, MavParamType::MAV_PARAM_TYPE_INT32);
    assert_eq!(p.param_value.to_bits(), 2100, "bytewise");
    let (mut link, mut peer) = connected(Autopilot::ArduPilot);
    let (_, msgs) = exchange(&mut link, &mut peer, &read_by_name("SYSID_THISMAV"));
    let p = &param_values(&msgs)[0];
    assert_eq!(p.param_type, MavParamType::MAV_PARAM_TYPE_INT16);
    assert_eq!(p.param_value, 1.0, "C cast");
}

#[test]
fn param_set_round_trips_and_raises_an_event() {
    let (mut link, mut peer) = connected(Autopilot::Px4);
    let real = MavParamType::MAV_PARAM_TYPE_REAL32;
    let (ev, msgs) = exchange(&mut link, &mut peer, &set("COM_OF_LOSS_T", 3.0, real));
    assert_eq!(
        ev,
        vec![LinkEvent::ParamChanged(ParamChange {
            param: VehicleParam::OffboardLossTimeout,
            value: 3.0
        })]
    );
    let p = &param_values(&msgs)[0];
    assert_eq!(
        (id_str(&p.param_id).as_str(), p.param_value),
        ("COM_OF_LOSS_T", 3.0)
    );
    assert_eq!(link.params().offboard_loss_timeout_s, 3.0);
    // The same value again is acknowledged but changes nothing.
    let (ev, msgs) = exchange(&mut link, &mut peer, &set("COM_OF_LOSS_T", 3.0, real));
    assert!(ev.is_empty());
    assert_eq!(param_values(&msgs)[0].param_value, 3.0);
    let (_, msgs) = exchange(&mut link, &mut peer, &read_by_name("COM_OF_LOSS_T"));
    assert_eq!(param_values(&msgs)[0].param_value, 3.0, "read back");
    assert_eq!(link.stats().param_sets_accepted, 2);

    let (mut link, mut peer) = connected(Autopilot::ArduPilot);
    let int16 = MavParamType::MAV_PARAM_TYPE_INT16;
    let (ev, msgs) = exchange(&mut link, &mut peer, &set("WP_RADIUS", 25.0, int16));
    assert_eq!(
        ev,
        vec![LinkEvent::ParamChanged(ParamChange {
            param: VehicleParam::AcceptanceRadius,
            value: 25.0
        })]
    );
    let p = &param_values(&msgs)[0];
    assert_eq!((p.param_value, p.param_type), (25.0, int16));
    // ArduPilot takes the float whatever type the client declared.
    let (ev, msgs) = exchange(&mut link, &mut peer, &set("AIRSPEED_CRUISE", 18.0, int16));
    assert_eq!(ev.len(), 1);
    assert_eq!(param_values(&msgs)[0].param_value, 18.0);
    assert_eq!(link.params().cruise_airspeed_mps, 18.0);
}

#[test]
fn refused_sets_answer_with_the_held_value() {
    let (mut link, mut peer) = connected(Autopilot::Px4);
    let real = MavParamType::MAV_PARAM_TYPE_REAL32;
    for (name, value) in [
        ("COM_OF_LOSS_T", f32::NAN),
        ("COM_OF_LOSS_T", f32::INFINITY),
        ("FW_R_LIM", 89.0),
        ("FW_AIRSPD_MIN", 24.0), // above the cruise airspeed
        ("NAV_ACC_RAD", -5.0),
    ] {
        let (ev, msgs) = exchange(&mut link, &mut peer, &set(name, value, real));
        assert!(ev.is_empty(), "{name} = {value}");
        let p = &param_values(&msgs)[0];
        let held = link.params().get(match name {
            "COM_OF_LOSS_T" => VehicleParam::OffboardLossTimeout,
            "FW_R_LIM" => VehicleParam::RollLimit,
            "FW_AIRSPD_MIN" => VehicleParam::MinAirspeed,
            _ => VehicleParam::AcceptanceRadius,
        });
        assert_eq!(f64::from(p.param_value), f64::from(held as f32), "{name}");
    }
    assert_eq!(link.params(), &VehicleParams::default());
    // PX4 ignores a set of the wrong type.
    let int32 = MavParamType::MAV_PARAM_TYPE_INT32;
    let (ev, msgs) = exchange(&mut link, &mut peer, &set("COM_OF_LOSS_T", 3.0, int32));
    assert!(ev.is_empty() && param_values(&msgs).is_empty(), "{msgs:?}");
    // Identity parameters are read-only.
    let seven = f32::from_bits(7);
    let (ev, msgs) = exchange(&mut link, &mut peer, &set("MAV_SYS_ID", seven, int32));
    assert!(ev.is_empty());
    assert_eq!(param_values(&msgs)[0].param_value.to_bits(), 1);
    assert_eq!(link.stats().param_sets_rejected, 7);
    assert_eq!(link.stats().param_sets_accepted, 0);
    // Unknown on PX4: PARAM_ERROR, no PARAM_VALUE.
    let (_, msgs) = exchange(&mut link, &mut peer, &set("NO_SUCH_PARAM", 1.0, real));
    assert!(param_values(&msgs).is_empty());
    assert!(msgs.iter().any(|m| matches!(m, MavMessage::PARAM_ERROR(_))));
}

/// Encodes `msg` as the peer would send it (for `ingest`).
fn frame(msg: &MavMessage, seq: u8) -> Vec<u8> {
    let mut buf = Vec::new();
    let header = MavHeader {
        system_id: 1,
        component_id: 196,
        sequence: seq,
    };
    mavlink::write_v2_msg(&mut buf, header, msg).expect("encode");
    buf
}

#[test]
fn hostile_param_input_never_panics_and_is_counted() {
    for ap in [Autopilot::Px4, Autopilot::ArduPilot] {
        let (mut link, peer) = connected(ap);
        let real = MavParamType::MAV_PARAM_TYPE_REAL32;
        let raw_id = |bytes: [u8; 16]| {
            MavMessage::PARAM_REQUEST_READ(PARAM_REQUEST_READ_DATA {
                param_index: -1,
                target_system: 1,
                target_component: 1,
                param_id: bytes.into(),
                ..Default::default()
            })
        };
        let hostile = [
            raw_id(*b"AAAAAAAAAAAAAAAA"),  // 16 bytes, no NUL
            raw_id([0xFF; 16]),            // not UTF-8
            raw_id(*b"NAV_ACC_RAD\0JUNK"), // junk after the NUL: still NAV_ACC_RAD (PX4)
            read_by_index(i16::MAX),
            read_by_index(-32768),
            set("AAAAAAAAAAAAAAAA", 1.0, real),
            set("COM_OF_LOSS_T", f32::NAN, real),
        ];
        for (i, m) in hostile.iter().enumerate() {
            link.ingest(&frame(m, i as u8), true);
        }
        // Truncated and corrupted PARAM_SET frames.
        let mut bad = frame(&set("WP_RADIUS", 5.0, real), 9);
        bad.truncate(bad.len() - 5);
        link.ingest(&bad, true);
        let mut bad = frame(&set("WP_RADIUS", 5.0, real), 10);
        let n = bad.len();
        bad[n - 3] ^= 0xFF;
        link.ingest(&bad, true);
        // Floods: a thousand list requests and reads are bounded work.
        for i in 0..1000u32 {
            link.ingest(&frame(&list(), i as u8), true);
            link.ingest(&frame(&read_by_index((i % 40) as i16), i as u8), true);
        }
        peer.drain();
        let s = link.stats();
        // Five of the seven are unknown everywhere; ArduPlane has neither
        // NAV_ACC_RAD nor COM_OF_LOSS_T. The flood reads indices 0–39, 25 times.
        let hostile_unknown = if ap == Autopilot::Px4 { 5 } else { 7 };
        let flood_unknown = 25 * (40 - u64::from(params_count(ap)));
        assert_eq!(
            s.param_unknown,
            hostile_unknown + flood_unknown,
            "{ap:?}: {s:?}"
        );
        assert_eq!(s.param_sets_rejected, u64::from(ap == Autopilot::Px4));
        assert!(s.garbage_bytes > 0 || s.bad_crc > 0, "bad frames counted");
        // The link still answers a clean list afterwards.
        let (mut link2, mut peer2) = (link, peer);
        let (_, all) = full_list(&mut link2, &mut peer2);
        assert_eq!(all.len(), params_count(ap) as usize);
        assert!(link2.params().offboard_loss_timeout_s.is_finite());
    }
}

fn params_count(ap: Autopilot) -> u16 {
    match ap {
        Autopilot::Px4 => 13,
        _ => 10,
    }
}

#[test]
fn ftp_is_refused_with_a_nak_the_clients_understand() {
    for ap in [Autopilot::Px4, Autopilot::ArduPilot] {
        let (mut link, mut peer) = connected(ap);
        let mut payload = [0u8; 251];
        payload[..2].copy_from_slice(&7u16.to_le_bytes());
        payload[3] = 4; // OpenFileRO
        let path = b"@PARAM/param.pck?withdefaults=1";
        payload[4] = path.len() as u8;
        payload[12..12 + path.len()].copy_from_slice(path);
        let msg = MavMessage::FILE_TRANSFER_PROTOCOL(FILE_TRANSFER_PROTOCOL_DATA {
            target_network: 0,
            target_system: 1,
            target_component: 1,
            payload,
            ..Default::default()
        });
        let (_, msgs) = exchange(&mut link, &mut peer, &msg);
        let r = msgs
            .iter()
            .find_map(|m| match m {
                MavMessage::FILE_TRANSFER_PROTOCOL(f) => Some(f.clone()),
                _ => None,
            })
            .expect("an FTP reply");
        assert_eq!((r.target_system, r.target_component), (1, 196));
        let p = &r.payload;
        assert_eq!(u16::from_le_bytes([p[0], p[1]]), 8, "seq + 1");
        assert_eq!(p[3], 129, "NAK");
        assert_eq!(p[5], 4, "req_opcode");
        assert_eq!((p[4], p[12]), (1, 10), "one byte: FileNotFound");
        assert_eq!(link.stats().ftp_refused, 1);
    }
}

// ---- parameters that change the flight (through the rig) ----

const SCENE: &str = "name = \"params\"\nduration_s = 60\n[vehicle]\nposition_m = [0, 0, -50]\n\
                     [[mission.waypoints]]\nposition_m = [3000, 0, -50]\n";

/// A rig on an ephemeral port and a socket posing as its flight software.
fn rig_and_peer() -> (Rig, UdpSocket, SocketAddr) {
    let scene =
        skybench::scene::load_str(SCENE, "params", std::path::Path::new(".")).expect("scene");
    let rig = Rig::new(&scene, &RigConfig::default()).expect("rig");
    let peer = rig.mavlink_peer().expect("a link");
    let port = peer.rsplit(':').next().expect("port");
    let addr: SocketAddr = format!("127.0.0.1:{port}").parse().expect("addr");
    let sock = UdpSocket::bind("127.0.0.1:0").expect("bind");
    sock.set_nonblocking(true).expect("nonblocking");
    (rig, sock, addr)
}

fn send_to(sock: &UdpSocket, addr: SocketAddr, msg: &MavMessage) {
    sock.send_to(&frame(msg, 0), addr).expect("send");
}

fn drain(sock: &UdpSocket) -> Vec<MavMessage> {
    let mut out = Vec::new();
    let mut buf = [0u8; 65536];
    while let Ok((n, _)) = sock.recv_from(&mut buf) {
        let mut r = MavlinkReader::new(&buf[..n]);
        while let Ok((_h, m)) = r.read_any_message::<MavMessage>() {
            out.push(m);
        }
    }
    out
}

fn velocity_setpoint(t_ms: u32) -> MavMessage {
    MavMessage::SET_POSITION_TARGET_LOCAL_NED(SET_POSITION_TARGET_LOCAL_NED_DATA {
        time_boot_ms: t_ms,
        vx: 0.0,
        vy: 15.0,
        type_mask: PositionTargetTypemask::from_bits_retain(1479),
        target_system: 1,
        target_component: 1,
        coordinate_frame: MavFrame::MAV_FRAME_LOCAL_NED,
        ..Default::default()
    })
}

/// Flies one setpoint at t = 0, then none: the time offboard lasts, seconds.
fn offboard_lasts_s(loss_timeout_s: Option<f32>) -> f64 {
    let (mut rig, sock, addr) = rig_and_peer();
    send_to(&sock, addr, &heartbeat());
    if let Some(v) = loss_timeout_s {
        send_to(
            &sock,
            addr,
            &set("COM_OF_LOSS_T", v, MavParamType::MAV_PARAM_TYPE_REAL32),
        );
    }
    rig.connect_poll(Duration::from_millis(200));
    let mut rig = rig.start().expect("start");
    rig.publish_state();
    send_to(&sock, addr, &velocity_setpoint(0));
    rig.poll_link(Duration::from_millis(200));
    assert!(rig.offboard_active(), "the setpoint took over");
    let mut t = 0;
    while rig.offboard_active() && t < 10_000_000 {
        t += 20_000;
        rig.step(t);
        rig.publish_state();
        rig.poll_link(Duration::ZERO);
    }
    drain(&sock);
    t as f64 / 1e6
}

#[test]
fn com_of_loss_t_changes_when_the_rig_returns_to_the_mission() {
    let default = offboard_lasts_s(None);
    assert!((1.0..1.1).contains(&default), "default 1 s: {default}");
    let longer = offboard_lasts_s(Some(3.0));
    assert!(
        (3.0..3.1).contains(&longer),
        "COM_OF_LOSS_T = 3 s: {longer}"
    );
}

#[test]
fn cruise_airspeed_parameter_changes_the_mission_speed() {
    let (rig, sock, addr) = rig_and_peer();
    let v0 = rig.state().airspeed_mps;
    send_to(&sock, addr, &heartbeat());
    send_to(
        &sock,
        addr,
        &set("FW_AIRSPD_TRIM", 20.0, MavParamType::MAV_PARAM_TYPE_REAL32),
    );
    let mut rig = rig;
    rig.connect_poll(Duration::from_millis(200));
    assert_eq!(
        rig.vehicle_params().map(|p| p.cruise_airspeed_mps),
        Some(20.0)
    );
    let mut rig = rig.start().expect("start");
    for i in 1..=500 {
        rig.step(i * 20_000);
    }
    let v = rig.state().airspeed_mps;
    assert!(v0 < 16.0 && (v - 20.0).abs() < 1e-6, "{v0} → {v}");
    drain(&sock);
}
