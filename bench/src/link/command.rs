//! Command execution: COMMAND_LONG / COMMAND_INT (and SET_MODE) checked,
//! executed and acknowledged with COMMAND_ACK — including commands the
//! dialect does not know, which still get UNSUPPORTED. A refusal that has a
//! reason (disarm in flight, a mode the bench does not fly, takeoff in the
//! air) also says it in a STATUSTEXT, worded as the personality words it.

use mavlink::MessageData;
use mavlink::dialects::common::{
    COMMAND_ACK_DATA, COMMAND_INT_DATA, COMMAND_LONG_DATA, MavCmd, MavFrame, MavMessage, MavResult,
    MavSeverity, SET_MODE_DATA,
};
use serde::Serialize;

use super::codec;
use super::mission::MissionItem;
use super::mode::{self, FlightMode, ModeRequest};
use super::personality::Autopilot;
use super::{LinkEvent, VehicleLink};

/// COMPONENT_ARM_DISARM param2 that forces the action (PX4 and ArduPilot).
const FORCE_MAGIC: f32 = 21196.0;
/// MAV_DO_REPOSITION_FLAGS_CHANGE_MODE: switch into the mode that flies the reposition.
const REPOSITION_CHANGE_MODE: u32 = 1;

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
    /// MAV_CMD_DO_CHANGE_ALTITUDE: hold (or keep circling) at this altitude.
    ChangeAltitude {
        /// Altitude above MSL, metres.
        alt_msl_m: f64,
    },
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

    /// SET_MODE (deprecated, unacknowledged): switch if the mode is one we fly
    /// (a refusal still gets its STATUSTEXT). PX4 packs main/sub mode into
    /// `custom_mode`; ArduPilot's `custom_mode` is the mode number.
    pub(super) fn set_mode_message(&mut self, d: &SET_MODE_DATA) {
        let cm = d.custom_mode;
        let (custom, sub) = match self.cfg.autopilot {
            Autopilot::ArduPilot => (cm, 0),
            _ => (cm >> 16 & 0xFF, cm >> 24),
        };
        self.set_mode_request(u32::from(d.base_mode.bits()), custom, sub);
    }

    /// A mode request (DO_SET_MODE, SET_MODE): the mode the bench will fly, or a refusal with its reason.
    fn set_mode_request(&mut self, base: u32, custom: u32, sub: u32) -> MavResult {
        let ap = self.cfg.autopilot;
        match mode::decode_request(ap, base, custom, sub) {
            // PX4 commander refuses OFFBOARD without a live setpoint stream.
            ModeRequest::Fly(FlightMode::Offboard)
                if self.mode != FlightMode::Offboard && !self.setpoints_flowing() =>
            {
                self.stats.mode_requests_refused += 1;
                self.send_statustext(
                    MavSeverity::MAV_SEVERITY_CRITICAL,
                    "Switching to Offboard is currently not available",
                );
                MavResult::MAV_RESULT_TEMPORARILY_REJECTED
            }
            // GUIDED while following setpoints is the mode already flown.
            ModeRequest::Fly(FlightMode::Guided) if self.mode == FlightMode::Offboard => {
                MavResult::MAV_RESULT_ACCEPTED
            }
            ModeRequest::Fly(m) => {
                self.mode = m;
                self.events.push(LinkEvent::Command(Command::SetMode(m)));
                MavResult::MAV_RESULT_ACCEPTED
            }
            req => {
                self.stats.mode_requests_refused += 1;
                let (result, text) = mode::refusal(ap, req, custom, sub);
                self.send_statustext(MavSeverity::MAV_SEVERITY_CRITICAL, &text);
                result
            }
        }
    }

    /// Refuses a command with a reason: COMMAND_ACK `result` and a STATUSTEXT.
    fn refuse(&mut self, result: MavResult, text: &str) -> MavResult {
        self.send_statustext(MavSeverity::MAV_SEVERITY_CRITICAL, text);
        result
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
                let p = |v: f32| {
                    if v.is_finite() && v >= 0.0 {
                        v as u32
                    } else {
                        u32::MAX
                    }
                };
                if !a.p[0].is_finite() || !a.p[1].is_finite() {
                    return self.refuse(
                        MAV_RESULT_DENIED,
                        "Mode change denied: mode is not a number",
                    );
                }
                self.set_mode_request(
                    p(a.p[0]),
                    p(a.p[1]),
                    if a.p[2].is_finite() { p(a.p[2]) } else { 0 },
                )
            }
            MavCmd::MAV_CMD_NAV_RETURN_TO_LAUNCH => {
                self.mode = FlightMode::Rtl;
                self.events
                    .push(LinkEvent::Command(Command::SetMode(FlightMode::Rtl)));
                MAV_RESULT_ACCEPTED
            }
            MavCmd::MAV_CMD_COMPONENT_ARM_DISARM => self.arm_disarm(a.p[0], a.p[1]),
            MavCmd::MAV_CMD_NAV_TAKEOFF | MavCmd::MAV_CMD_NAV_VTOL_TAKEOFF => {
                self.refuse(MAV_RESULT_DENIED, "Takeoff denied: already flying")
            }
            MavCmd::MAV_CMD_NAV_LAND | MavCmd::MAV_CMD_NAV_VTOL_LAND => self.refuse(
                MAV_RESULT_DENIED,
                "Land denied: the bench's aircraft does not land",
            ),
            MavCmd::MAV_CMD_DO_CHANGE_ALTITUDE => self.change_altitude(a.p[0], a.p[1]),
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

    /// COMPONENT_ARM_DISARM: the aircraft is armed and flying from t = 0, so arming
    /// is accepted (already armed, as PX4 and ArduPilot answer) and disarming is
    /// denied with the autopilot's reason; a forced disarm (kill) too, since the
    /// bench's aircraft cannot stop flying.
    fn arm_disarm(&mut self, p1: f32, p2: f32) -> MavResult {
        use MavResult::*;
        if p1 == 1.0 {
            return MAV_RESULT_ACCEPTED;
        }
        if p1 != 0.0 {
            return self.refuse(MAV_RESULT_DENIED, "Arming denied: param1 must be 0 or 1");
        }
        if p2 == FORCE_MAGIC {
            return self.refuse(
                MAV_RESULT_DENIED,
                "Kill denied: the bench's aircraft cannot stop flying",
            );
        }
        let text = match self.cfg.autopilot {
            Autopilot::ArduPilot => "Disarm denied: plane is flying",
            _ => "Disarming denied: not landed",
        };
        self.refuse(MAV_RESULT_DENIED, text)
    }

    /// MAV_CMD_DO_CHANGE_ALTITUDE: param1 altitude, param2 its frame (MSL or relative to home).
    fn change_altitude(&mut self, alt: f32, frame: f32) -> MavResult {
        use MavResult::*;
        let z = f64::from(alt);
        if !z.is_finite() || z.abs() > 1.0e5 {
            return self.refuse(
                MAV_RESULT_DENIED,
                "Altitude change denied: altitude out of range",
            );
        }
        let home = self.telemetry.map(|t| t.alt_msl_m - t.rel_alt_m);
        let alt_msl_m = match frame as i32 {
            0 | 5 => z,
            3 | 6 => match home {
                Some(h) => z + h,
                None => {
                    return self.refuse(MAV_RESULT_DENIED, "Altitude change denied: no home yet");
                }
            },
            _ => {
                return self.refuse(
                    MAV_RESULT_DENIED,
                    "Altitude change denied: frame must be global or relative",
                );
            }
        };
        self.events
            .push(LinkEvent::Command(Command::ChangeAltitude { alt_msl_m }));
        MAV_RESULT_ACCEPTED
    }

    /// Whether the current mode flies a reposition without the change-mode flag:
    /// PX4 repositions in Hold, ArduPlane in GUIDED.
    fn reposition_mode(&self) -> bool {
        match self.cfg.autopilot {
            Autopilot::ArduPilot => {
                matches!(self.mode, FlightMode::Guided | FlightMode::Offboard)
            }
            _ => matches!(self.mode, FlightMode::Hold | FlightMode::Guided),
        }
    }

    fn reposition(&mut self, a: &CommandArgs) -> MavResult {
        use MavResult::*;
        if !a.x.is_finite() || !a.y.is_finite() || a.x.abs() > 90.0 || a.y.abs() > 180.0 {
            return MAV_RESULT_DENIED;
        }
        let flags = if a.p[1].is_finite() && a.p[1] >= 0.0 {
            a.p[1] as u32
        } else {
            0
        };
        if flags & REPOSITION_CHANGE_MODE == 0 && !self.reposition_mode() {
            // ArduPlane answers FAILED here; PX4 would store the point for its next Hold.
            let result = match self.cfg.autopilot {
                Autopilot::ArduPilot => MAV_RESULT_FAILED,
                _ => MAV_RESULT_DENIED,
            };
            return self.refuse(
                result,
                "Reposition denied: set the change-mode flag or switch to Hold/GUIDED first",
            );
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
        self.mode = FlightMode::Guided;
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
            target_system: self.last_peer.0,
            target_component: self.last_peer.1,
            ..Default::default()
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
