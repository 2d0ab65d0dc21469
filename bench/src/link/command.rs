//! Command execution: COMMAND_LONG / COMMAND_INT (and SET_MODE) checked,
//! executed and acknowledged with COMMAND_ACK — including commands the
//! dialect does not know, which still get UNSUPPORTED.

use mavlink::MessageData;
use mavlink::dialects::common::{
    COMMAND_ACK_DATA, COMMAND_INT_DATA, COMMAND_LONG_DATA, MavCmd, MavFrame, MavMessage, MavResult,
    SET_MODE_DATA,
};
use serde::Serialize;

use super::codec;
use super::mission::MissionItem;
use super::mode::{FlightMode, mode_from};
use super::{LinkEvent, VehicleLink};

/// Which speed a DO_CHANGE_SPEED sets.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
pub enum SpeedKind {
    /// Speed type 0.
    Airspeed,
    /// Speed type 1.
    Groundspeed,
}

/// A command from the flight software, already validated and acknowledged.
#[derive(Debug, Clone, PartialEq, Serialize)]
#[non_exhaustive]
pub enum Command {
    /// MAV_CMD_DO_CHANGE_SPEED.
    ChangeSpeed {
        /// New speed, m/s.
        speed_mps: f64,
        /// Which speed.
        kind: SpeedKind,
    },
    /// MAV_CMD_DO_REPOSITION: fly to (and loiter at) a point.
    Reposition {
        /// Latitude, degrees.
        lat_deg: f64,
        /// Longitude, degrees.
        lon_deg: f64,
        /// Altitude above MSL, metres.
        alt_msl_m: f64,
        /// Ground speed, if given.
        ground_speed_mps: Option<f64>,
        /// Yaw, if given.
        yaw_rad: Option<f64>,
    },
    /// MAV_CMD_DO_SET_MODE or SET_MODE.
    SetMode(FlightMode),
    /// MISSION_SET_CURRENT or MAV_CMD_DO_SET_MISSION_CURRENT.
    MissionSetCurrent {
        /// Item to fly to next.
        seq: u16,
    },
    /// MAV_CMD_MISSION_START (the link also switches its reported mode to Auto).
    MissionStart {
        /// First item.
        first_seq: u16,
    },
    /// A complete mission upload (or MISSION_CLEAR_ALL: an empty list).
    MissionUploaded(Vec<MissionItem>),
}

/// Arguments of COMMAND_LONG and COMMAND_INT in one shape.
struct CommandArgs {
    command: MavCmd,
    p: [f32; 4],
    /// param5/x: latitude degrees for positional commands.
    x: f64,
    /// param6/y: longitude degrees.
    y: f64,
    /// param7/z.
    z: f32,
    /// COMMAND_INT's frame (None for COMMAND_LONG).
    frame: Option<MavFrame>,
}

impl VehicleLink {
    /// COMMAND_LONG: execute and acknowledge.
    pub(super) fn command_long(&mut self, d: &COMMAND_LONG_DATA) {
        let args = CommandArgs {
            command: d.command,
            p: [d.param1, d.param2, d.param3, d.param4],
            x: f64::from(d.param5),
            y: f64::from(d.param6),
            z: d.param7,
            frame: None,
        };
        let result = self.command(&args);
        self.ack(d.command, result);
    }

    /// COMMAND_INT: execute and acknowledge (x/y are 1e-7 degrees).
    pub(super) fn command_int(&mut self, d: &COMMAND_INT_DATA) {
        let args = CommandArgs {
            command: d.command,
            p: [d.param1, d.param2, d.param3, d.param4],
            x: f64::from(d.x) * 1e-7,
            y: f64::from(d.y) * 1e-7,
            z: d.z,
            frame: Some(d.frame),
        };
        let result = self.command(&args);
        self.ack(d.command, result);
    }

    /// SET_MODE (deprecated, unacknowledged): switch if the mode is one we fly.
    pub(super) fn set_mode_message(&mut self, d: &SET_MODE_DATA) {
        if let Some(m) = mode_from(u32::from(d.base_mode.bits()), d.custom_mode >> 16 & 0xFF) {
            self.mode = m;
            self.events.push(LinkEvent::Command(Command::SetMode(m)));
        }
    }

    /// Executes a command; the result goes into COMMAND_ACK.
    fn command(&mut self, a: &CommandArgs) -> MavResult {
        use MavResult::*;
        match a.command {
            MavCmd::MAV_CMD_DO_CHANGE_SPEED => {
                let kind = match a.p[0] {
                    0.0 => SpeedKind::Airspeed,
                    1.0 => SpeedKind::Groundspeed,
                    _ => return MAV_RESULT_DENIED,
                };
                let s = f64::from(a.p[1]);
                if s == -1.0 {
                    return MAV_RESULT_ACCEPTED; // "no change"
                }
                if !s.is_finite() || s <= 0.0 || s > self.cfg.limits.max_speed_mps {
                    return MAV_RESULT_DENIED;
                }
                self.events.push(LinkEvent::Command(Command::ChangeSpeed {
                    speed_mps: s,
                    kind,
                }));
                MAV_RESULT_ACCEPTED
            }
            MavCmd::MAV_CMD_DO_REPOSITION => self.reposition(a),
            MavCmd::MAV_CMD_DO_SET_MODE => {
                if !a.p[0].is_finite() || !a.p[1].is_finite() {
                    return MAV_RESULT_DENIED;
                }
                match mode_from(a.p[0] as u32, a.p[1] as u32) {
                    Some(m) => {
                        self.mode = m;
                        self.events.push(LinkEvent::Command(Command::SetMode(m)));
                        MAV_RESULT_ACCEPTED
                    }
                    None => MAV_RESULT_DENIED,
                }
            }
            MavCmd::MAV_CMD_MISSION_START => self.mission_start(a.p[0]),
            MavCmd::MAV_CMD_DO_SET_MISSION_CURRENT => self.do_set_mission_current(a.p[0]),
            MavCmd::MAV_CMD_SET_MESSAGE_INTERVAL => self.set_message_interval(a.p[0], a.p[1]),
            MavCmd::MAV_CMD_GET_MESSAGE_INTERVAL => self.get_message_interval(a.p[0]),
            MavCmd::MAV_CMD_REQUEST_MESSAGE => self.request_message(a.p[0]),
            MavCmd::MAV_CMD_REQUEST_AUTOPILOT_CAPABILITIES => self.request_autopilot_version(),
            MavCmd::MAV_CMD_GET_HOME_POSITION => self.request_home_position(),
            _ => MAV_RESULT_UNSUPPORTED,
        }
    }

    fn reposition(&mut self, a: &CommandArgs) -> MavResult {
        use MavResult::*;
        if !a.x.is_finite() || !a.y.is_finite() || a.x.abs() > 90.0 || a.y.abs() > 180.0 {
            return MAV_RESULT_DENIED;
        }
        let home = self.telemetry.map(|t| t.alt_msl_m - t.rel_alt_m);
        let z = f64::from(a.z);
        let alt_msl_m = if !z.is_finite() {
            match self.telemetry {
                Some(t) => t.alt_msl_m,
                None => return MAV_RESULT_DENIED,
            }
        } else {
            match a.frame {
                None | Some(MavFrame::MAV_FRAME_GLOBAL) | Some(MavFrame::MAV_FRAME_GLOBAL_INT) => z,
                Some(MavFrame::MAV_FRAME_GLOBAL_RELATIVE_ALT)
                | Some(MavFrame::MAV_FRAME_GLOBAL_RELATIVE_ALT_INT) => match home {
                    Some(h) => z + h,
                    None => return MAV_RESULT_DENIED,
                },
                Some(_) => return MAV_RESULT_DENIED,
            }
        };
        let gs = f64::from(a.p[0]);
        let ground_speed_mps = (gs.is_finite() && gs > 0.0).then_some(gs);
        if ground_speed_mps.is_some_and(|g| g > self.cfg.limits.max_speed_mps) {
            return MAV_RESULT_DENIED;
        }
        let yaw = f64::from(a.p[3]);
        let yaw_rad = yaw.is_finite().then_some(yaw);
        self.events.push(LinkEvent::Command(Command::Reposition {
            lat_deg: a.x,
            lon_deg: a.y,
            alt_msl_m,
            ground_speed_mps,
            yaw_rad,
        }));
        MAV_RESULT_ACCEPTED
    }

    fn ack(&mut self, command: MavCmd, result: MavResult) {
        *self
            .stats
            .command_results
            .entry(format!("{result:?}"))
            .or_default() += 1;
        self.send(MavMessage::COMMAND_ACK(COMMAND_ACK_DATA {
            command,
            result,
        }));
    }

    /// A COMMAND_LONG/COMMAND_INT whose command number the dialect does not
    /// know still deserves COMMAND_ACK UNSUPPORTED; the generated types cannot
    /// carry that number, so the ACK is built from raw bytes.
    pub(super) fn unsupported_command_fallback(&mut self, id: u32, payload: &[u8]) {
        if id != COMMAND_LONG_DATA::ID && id != COMMAND_INT_DATA::ID {
            return;
        }
        // Both messages put `command` (u16) at byte 28 and the target at 30/31.
        let mut p = payload.to_vec();
        p.resize(32, 0);
        let (target_sys, target_comp) = (p[30], p[31]);
        if !self.is_for_us(Some(target_sys), Some(target_comp)) {
            return;
        }
        let ack = [p[28], p[29], MavResult::MAV_RESULT_UNSUPPORTED as u8];
        let hdr = self.next_header();
        let frame =
            codec::encode_raw_v2(hdr, COMMAND_ACK_DATA::ID, &ack, COMMAND_ACK_DATA::EXTRA_CRC);
        self.put_out(
            &frame,
            "COMMAND_ACK",
            format!(
                "COMMAND_ACK {{ command: {}, result: UNSUPPORTED }}",
                u16::from_le_bytes([p[28], p[29]])
            ),
        );
        *self
            .stats
            .command_results
            .entry("MAV_RESULT_UNSUPPORTED".to_string())
            .or_default() += 1;
    }
}
