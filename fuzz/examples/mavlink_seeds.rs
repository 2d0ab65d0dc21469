//! Regenerates the `mavlink_link` seed corpus: real MAVLink frames a flight
//! software sends (heartbeat, setpoints, commands, a mission upload, timesync),
//! as v2 and v1, each file prefixed with the target's mode byte.
//! Run: `cd fuzz && cargo run --example mavlink_seeds`.

// Old-but-common messages and frames (MISSION_SET_CURRENT, *_INT frames) are what
// flight software still sends; the link accepts them, so the seeds use them.
#![allow(deprecated)]

use mavlink::dialects::common::*;
use mavlink::{MavHeader, write_v1_msg, write_v2_msg};

fn v2(out: &mut Vec<u8>, seq: u8, m: &MavMessage) {
    let h = MavHeader {
        system_id: 1,
        component_id: 196,
        sequence: seq,
    };
    let _ = write_v2_msg(out, h, m);
}

fn main() -> std::io::Result<()> {
    let dir = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("corpus/mavlink_link");
    std::fs::create_dir_all(&dir)?;
    let hb = MavMessage::HEARTBEAT(HEARTBEAT_DATA {
        mavtype: MavType::MAV_TYPE_ONBOARD_CONTROLLER,
        autopilot: MavAutopilot::MAV_AUTOPILOT_INVALID,
        ..Default::default()
    });
    let vel = MavMessage::SET_POSITION_TARGET_LOCAL_NED(SET_POSITION_TARGET_LOCAL_NED_DATA {
        time_boot_ms: 1000,
        vx: 15.0,
        vy: 2.0,
        vz: -0.5,
        yaw_rate: 0.1,
        type_mask: PositionTargetTypemask::from_bits_retain(1479),
        target_system: 1,
        target_component: 1,
        coordinate_frame: MavFrame::MAV_FRAME_LOCAL_NED,
        ..Default::default()
    });
    let yaw_rate = MavMessage::SET_POSITION_TARGET_LOCAL_NED(SET_POSITION_TARGET_LOCAL_NED_DATA {
        time_boot_ms: 1020,
        yaw_rate: f32::NAN,
        type_mask: PositionTargetTypemask::from_bits_retain(1535),
        target_system: 1,
        target_component: 1,
        coordinate_frame: MavFrame::MAV_FRAME_BODY_NED,
        ..Default::default()
    });
    let global = MavMessage::SET_POSITION_TARGET_GLOBAL_INT(SET_POSITION_TARGET_GLOBAL_INT_DATA {
        time_boot_ms: 1040,
        lat_int: 523_192_000,
        lon_int: 105_561_000,
        alt: 50.0,
        type_mask: PositionTargetTypemask::from_bits_retain(0b0000_1111_1111_1000),
        target_system: 1,
        target_component: 1,
        coordinate_frame: MavFrame::MAV_FRAME_GLOBAL_RELATIVE_ALT_INT,
        ..Default::default()
    });
    let cmd = |command: MavCmd, p: [f32; 7]| {
        MavMessage::COMMAND_LONG(COMMAND_LONG_DATA {
            command,
            param1: p[0],
            param2: p[1],
            param3: p[2],
            param4: p[3],
            param5: p[4],
            param6: p[5],
            param7: p[6],
            target_system: 1,
            target_component: 1,
            confirmation: 0,
        })
    };
    let interval = cmd(
        MavCmd::MAV_CMD_SET_MESSAGE_INTERVAL,
        [32.0, 20000.0, 0.0, 0.0, 0.0, 0.0, 0.0],
    );
    let rtl = cmd(MavCmd::MAV_CMD_NAV_RETURN_TO_LAUNCH, [0.0; 7]);
    let mode = cmd(
        MavCmd::MAV_CMD_DO_SET_MODE,
        [1.0, 4.0, 0.0, 0.0, 0.0, 0.0, 0.0],
    );
    let request = cmd(
        MavCmd::MAV_CMD_REQUEST_MESSAGE,
        [33.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0],
    );
    let count = MavMessage::MISSION_COUNT(MISSION_COUNT_DATA {
        count: 2,
        target_system: 1,
        target_component: 1,
        ..Default::default()
    });
    let item = |seq: u16, x: i32| {
        MavMessage::MISSION_ITEM_INT(MISSION_ITEM_INT_DATA {
            seq,
            x,
            y: 105_561_000,
            z: 50.0,
            command: MavCmd::MAV_CMD_NAV_WAYPOINT,
            frame: MavFrame::MAV_FRAME_GLOBAL_RELATIVE_ALT_INT,
            target_system: 1,
            target_component: 1,
            autocontinue: 1,
            ..Default::default()
        })
    };
    let list = MavMessage::MISSION_REQUEST_LIST(MISSION_REQUEST_LIST_DATA {
        target_system: 1,
        target_component: 1,
        ..Default::default()
    });
    let ack = MavMessage::MISSION_ACK(MISSION_ACK_DATA {
        target_system: 1,
        target_component: 1,
        ..Default::default()
    });
    let current = MavMessage::MISSION_SET_CURRENT(MISSION_SET_CURRENT_DATA {
        seq: 1,
        target_system: 1,
        target_component: 1,
    });
    let timesync = MavMessage::TIMESYNC(TIMESYNC_DATA {
        tc1: 0,
        ts1: 123_456_789,
        ..Default::default()
    });

    let (item0, item1) = (item(0, 523_192_000), item(1, 523_300_000));
    // Mode byte: bit 0 raw log, bit 1 datagrams (else a byte stream), bits 2.. chunk size.
    let files: Vec<(&str, u8, Vec<&MavMessage>)> = vec![
        ("heartbeat_setpoint", 0b0000_0011, vec![&hb, &vel]),
        (
            "setpoints_stream",
            0b0101_0000,
            vec![&hb, &vel, &yaw_rate, &global],
        ),
        (
            "commands",
            0b0000_0010,
            vec![&hb, &interval, &rtl, &mode, &request],
        ),
        (
            "mission_upload",
            0b0000_0001,
            vec![&hb, &count, &item0, &item1],
        ),
        (
            "mission_download",
            0b0000_0011,
            vec![&hb, &list, &ack, &current, &timesync],
        ),
    ];
    for (name, mode, msgs) in files {
        let mut out = vec![mode];
        for (i, m) in msgs.iter().enumerate() {
            v2(&mut out, i as u8, m);
        }
        std::fs::write(dir.join(name), out)?;
    }
    // MAVLink 1 framing, plus garbage and a corrupted CRC between frames.
    let mut out = vec![0u8];
    let h = MavHeader {
        system_id: 1,
        component_id: 196,
        sequence: 7,
    };
    let _ = write_v1_msg(&mut out, h, &hb);
    out.extend_from_slice(b"\x00garbage\xfd\x09");
    let mut bad = Vec::new();
    v2(&mut bad, 8, &vel);
    if let Some(last) = bad.last_mut() {
        *last ^= 0xff;
    }
    out.extend_from_slice(&bad);
    let _ = write_v1_msg(&mut out, h, &rtl);
    std::fs::write(dir.join("v1_and_damage"), out)?;
    Ok(())
}
