//! The flight modes the bench flies and how each personality encodes them:
//! HEARTBEAT `base_mode`/`custom_mode` (PX4 main/sub modes, ArduPlane mode
//! numbers) and the decoding of DO_SET_MODE / SET_MODE requests, including the
//! modes a client may ask for that the bench does not fly (named, so the
//! refusal can say which).

use mavlink::dialects::common::{
    HEARTBEAT_DATA, MavMessage, MavModeFlag, MavResult, MavState, MavType,
};
use serde::Serialize;

use super::personality::Autopilot;

/// PX4 custom main modes (bits 16–23 of `custom_mode`), as in PX4's `px4_custom_mode.h`.
const PX4_MAIN_AUTO: u32 = 4;
const PX4_MAIN_OFFBOARD: u32 = 6;
/// PX4 AUTO sub modes (bits 24–31).
const PX4_SUB_LOITER: u32 = 3;
const PX4_SUB_MISSION: u32 = 4;
const PX4_SUB_RTL: u32 = 5;

/// ArduPlane mode numbers (`ArduPlane/mode.h`, `Mode::Number`).
const AP_AUTO: u32 = 10;
const AP_RTL: u32 = 11;
const AP_LOITER: u32 = 12;
const AP_GUIDED: u32 = 15;

/// The mode the vehicle is flying (reported in HEARTBEAT) or a client requests.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
#[non_exhaustive]
pub enum FlightMode {
    /// Flying the mission (PX4 AUTO.MISSION, ArduPlane AUTO).
    Auto,
    /// Following the flight software's setpoints (PX4 OFFBOARD, ArduPlane GUIDED).
    Offboard,
    /// Circling the point where the mode was entered (PX4 AUTO.LOITER "Hold", ArduPlane LOITER).
    Hold,
    /// Returning home at the RTL altitude, then circling there (PX4 AUTO.RTL, ArduPlane RTL).
    Rtl,
    /// Flying to a commanded point (DO_REPOSITION) and circling it; ArduPlane GUIDED without
    /// setpoints. PX4 flies a reposition in Hold, so it reports AUTO.LOITER.
    Guided,
}

/// What a mode request asks for.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(super) enum ModeRequest {
    /// A mode the bench flies.
    Fly(FlightMode),
    /// A mode the autopilot has but the bench does not fly (its name).
    NotFlown(&'static str),
    /// Nothing the autopilot knows.
    Unknown,
}

/// The personality's name of a mode as ground stations show it (MAVProxy, QGC).
pub fn mode_name(autopilot: Autopilot, mode: FlightMode) -> &'static str {
    match (autopilot, mode) {
        (Autopilot::ArduPilot, FlightMode::Auto) => "AUTO",
        (Autopilot::ArduPilot, FlightMode::Offboard | FlightMode::Guided) => "GUIDED",
        (Autopilot::ArduPilot, FlightMode::Hold) => "LOITER",
        (Autopilot::ArduPilot, FlightMode::Rtl) => "RTL",
        (_, FlightMode::Auto) => "MISSION",
        (_, FlightMode::Offboard) => "OFFBOARD",
        (_, FlightMode::Hold | FlightMode::Guided) => "LOITER",
        (_, FlightMode::Rtl) => "RTL",
    }
}

fn has(base: u32, flag: MavModeFlag) -> bool {
    base & u32::from(flag.bits()) != 0
}

/// Decodes a mode request: DO_SET_MODE (param1 base mode, param2 custom mode or
/// PX4 main mode, param3 PX4 sub mode) or SET_MODE (its `custom_mode` split the same way).
pub(super) fn decode_request(
    autopilot: Autopilot,
    base: u32,
    custom: u32,
    sub: u32,
) -> ModeRequest {
    match autopilot {
        Autopilot::ArduPilot => decode_arduplane(base, custom),
        _ => decode_px4(base, custom, sub),
    }
}

/// PX4 commander's DO_SET_MODE: custom main/sub mode when CUSTOM_MODE_ENABLED,
/// else the base flags (AUTO → mission). AUTO with sub mode 0 is the mission.
fn decode_px4(base: u32, main: u32, sub: u32) -> ModeRequest {
    use ModeRequest::*;
    if !has(base, MavModeFlag::MAV_MODE_FLAG_CUSTOM_MODE_ENABLED) {
        return if has(base, MavModeFlag::MAV_MODE_FLAG_AUTO_ENABLED) {
            Fly(FlightMode::Auto)
        } else if has(base, MavModeFlag::MAV_MODE_FLAG_MANUAL_INPUT_ENABLED) {
            NotFlown("Manual")
        } else {
            Unknown
        };
    }
    match (main, sub) {
        (PX4_MAIN_AUTO, 0 | PX4_SUB_MISSION) => Fly(FlightMode::Auto),
        (PX4_MAIN_AUTO, PX4_SUB_LOITER) => Fly(FlightMode::Hold),
        (PX4_MAIN_AUTO, PX4_SUB_RTL) => Fly(FlightMode::Rtl),
        (PX4_MAIN_AUTO, 1) => NotFlown("Ready"),
        (PX4_MAIN_AUTO, 2) => NotFlown("Takeoff"),
        (PX4_MAIN_AUTO, 6) => NotFlown("Land"),
        (PX4_MAIN_AUTO, 7) => NotFlown("Return to ground station"),
        (PX4_MAIN_AUTO, 8) => NotFlown("Follow Target"),
        (PX4_MAIN_AUTO, 9) => NotFlown("Precision Land"),
        (PX4_MAIN_AUTO, 10) => NotFlown("VTOL Takeoff"),
        (PX4_MAIN_OFFBOARD, _) => Fly(FlightMode::Offboard),
        (1, _) => NotFlown("Manual"),
        (2, _) => NotFlown("Altitude"),
        (3, _) => NotFlown("Position"),
        (5, _) => NotFlown("Acro"),
        (7, _) => NotFlown("Stabilized"),
        (8, _) => NotFlown("Rattitude"),
        (9, _) => NotFlown("Simple"),
        (10, _) => NotFlown("Termination"),
        _ => Unknown,
    }
}

/// ArduPlane's set_mode by number (CUSTOM_MODE_ENABLED required, as in `GCS_MAVLINK::_set_mode_common`).
fn decode_arduplane(base: u32, number: u32) -> ModeRequest {
    use ModeRequest::*;
    if !has(base, MavModeFlag::MAV_MODE_FLAG_CUSTOM_MODE_ENABLED) {
        return Unknown;
    }
    match number {
        AP_AUTO => Fly(FlightMode::Auto),
        AP_RTL => Fly(FlightMode::Rtl),
        AP_LOITER => Fly(FlightMode::Hold),
        AP_GUIDED => Fly(FlightMode::Guided),
        0 => NotFlown("MANUAL"),
        1 => NotFlown("CIRCLE"),
        2 => NotFlown("STABILIZE"),
        3 => NotFlown("TRAINING"),
        4 => NotFlown("ACRO"),
        5 => NotFlown("FBWA"),
        6 => NotFlown("FBWB"),
        7 => NotFlown("CRUISE"),
        8 => NotFlown("AUTOTUNE"),
        13 => NotFlown("TAKEOFF"),
        14 => NotFlown("AVOID_ADSB"),
        16 => NotFlown("INITIALISING"),
        17 => NotFlown("QSTABILIZE"),
        18 => NotFlown("QHOVER"),
        19 => NotFlown("QLOITER"),
        20 => NotFlown("QLAND"),
        21 => NotFlown("QRTL"),
        22 => NotFlown("QAUTOTUNE"),
        23 => NotFlown("QACRO"),
        24 => NotFlown("THERMAL"),
        25 => NotFlown("LOITERALTQLAND"),
        26 => NotFlown("AUTOLAND"),
        _ => Unknown,
    }
}

/// The COMMAND_ACK result and STATUSTEXT of a refused mode request, worded as
/// the personality words it (PX4 commander's `printRejectMode`, ArduPilot's
/// "No such mode" / "Mode change to … failed").
pub(super) fn refusal(
    autopilot: Autopilot,
    req: ModeRequest,
    custom: u32,
    sub: u32,
) -> (MavResult, String) {
    match (autopilot, req) {
        (Autopilot::ArduPilot, ModeRequest::NotFlown(name)) => (
            MavResult::MAV_RESULT_FAILED,
            format!("Mode change to {name} failed: not flown by the bench"),
        ),
        (Autopilot::ArduPilot, _) => (
            MavResult::MAV_RESULT_FAILED,
            format!("No such mode {custom}"),
        ),
        (_, ModeRequest::NotFlown(name)) => (
            MavResult::MAV_RESULT_DENIED,
            format!("Switching to {name} is not available on the bench"),
        ),
        (_, _) => (
            MavResult::MAV_RESULT_DENIED,
            format!("Unsupported mode (main {custom}, sub {sub})"),
        ),
    }
}

/// The HEARTBEAT of the armed fixed wing in `mode`, as the personality sends it.
pub(super) fn heartbeat(autopilot: Autopilot, mode: FlightMode) -> MavMessage {
    let (base_mode, custom_mode) = match autopilot {
        Autopilot::ArduPilot => {
            // GCS_MAVLINK_Plane::base_mode(): AUTO/RTL/LOITER/GUIDED are "guided" and
            // stabilised; stick mixing (on by default) adds MANUAL_INPUT; armed adds SAFETY_ARMED.
            let number = match mode {
                FlightMode::Auto => AP_AUTO,
                FlightMode::Offboard | FlightMode::Guided => AP_GUIDED,
                FlightMode::Hold => AP_LOITER,
                FlightMode::Rtl => AP_RTL,
            };
            (
                MavModeFlag::MAV_MODE_FLAG_GUIDED_ENABLED
                    | MavModeFlag::MAV_MODE_FLAG_STABILIZE_ENABLED
                    | MavModeFlag::MAV_MODE_FLAG_MANUAL_INPUT_ENABLED,
                number,
            )
        }
        _ => {
            // PX4 mavlink HEARTBEAT: every auto mode and offboard carry AUTO | GUIDED | STABILIZE.
            let custom = match mode {
                FlightMode::Auto => PX4_MAIN_AUTO << 16 | PX4_SUB_MISSION << 24,
                FlightMode::Offboard => PX4_MAIN_OFFBOARD << 16,
                FlightMode::Hold | FlightMode::Guided => PX4_MAIN_AUTO << 16 | PX4_SUB_LOITER << 24,
                FlightMode::Rtl => PX4_MAIN_AUTO << 16 | PX4_SUB_RTL << 24,
            };
            (
                MavModeFlag::MAV_MODE_FLAG_AUTO_ENABLED
                    | MavModeFlag::MAV_MODE_FLAG_GUIDED_ENABLED
                    | MavModeFlag::MAV_MODE_FLAG_STABILIZE_ENABLED,
                custom,
            )
        }
    };
    MavMessage::HEARTBEAT(HEARTBEAT_DATA {
        custom_mode,
        mavtype: MavType::MAV_TYPE_FIXED_WING,
        autopilot: autopilot.mav_autopilot(),
        base_mode: base_mode
            | MavModeFlag::MAV_MODE_FLAG_CUSTOM_MODE_ENABLED
            | MavModeFlag::MAV_MODE_FLAG_SAFETY_ARMED,
        system_status: MavState::MAV_STATE_ACTIVE,
        mavlink_version: 3,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    const CUSTOM: u32 = 1;

    #[test]
    fn px4_requests_as_mavsdk_sends_them() {
        let px4 = Autopilot::Px4;
        // MAVSDK make_command_px4_mode: param1 CUSTOM (| ARMED), param2 main, param3 sub.
        assert_eq!(
            decode_request(px4, CUSTOM | 128, 4, 3),
            ModeRequest::Fly(FlightMode::Hold)
        );
        assert_eq!(
            decode_request(px4, CUSTOM, 4, 5),
            ModeRequest::Fly(FlightMode::Rtl)
        );
        assert_eq!(
            decode_request(px4, CUSTOM, 4, 4),
            ModeRequest::Fly(FlightMode::Auto)
        );
        assert_eq!(
            decode_request(px4, CUSTOM, 4, 0),
            ModeRequest::Fly(FlightMode::Auto)
        );
        assert_eq!(
            decode_request(px4, CUSTOM, 6, 0),
            ModeRequest::Fly(FlightMode::Offboard)
        );
        assert_eq!(
            decode_request(px4, CUSTOM, 1, 0),
            ModeRequest::NotFlown("Manual")
        );
        assert_eq!(
            decode_request(px4, CUSTOM, 4, 6),
            ModeRequest::NotFlown("Land")
        );
        assert_eq!(decode_request(px4, CUSTOM, 42, 0), ModeRequest::Unknown);
        assert_eq!(decode_request(px4, CUSTOM, 4, 99), ModeRequest::Unknown);
    }

    #[test]
    fn arduplane_numbers() {
        let ap = Autopilot::ArduPilot;
        assert_eq!(
            decode_request(ap, CUSTOM, 15, 0),
            ModeRequest::Fly(FlightMode::Guided)
        );
        assert_eq!(
            decode_request(ap, CUSTOM, 12, 0),
            ModeRequest::Fly(FlightMode::Hold)
        );
        assert_eq!(
            decode_request(ap, CUSTOM, 11, 0),
            ModeRequest::Fly(FlightMode::Rtl)
        );
        assert_eq!(
            decode_request(ap, CUSTOM, 10, 0),
            ModeRequest::Fly(FlightMode::Auto)
        );
        assert_eq!(
            decode_request(ap, CUSTOM, 5, 0),
            ModeRequest::NotFlown("FBWA")
        );
        assert_eq!(decode_request(ap, CUSTOM, 99, 0), ModeRequest::Unknown);
        assert_eq!(decode_request(ap, 0, 10, 0), ModeRequest::Unknown);
    }

    #[test]
    fn heartbeats_carry_the_personality() {
        let MavMessage::HEARTBEAT(h) = heartbeat(Autopilot::ArduPilot, FlightMode::Hold) else {
            panic!("not a heartbeat")
        };
        assert_eq!(h.custom_mode, 12);
        // CUSTOM | MANUAL_INPUT | STABILIZE | GUIDED | ARMED, as ArduPlane sends in LOITER.
        assert_eq!(h.base_mode.bits(), 1 | 8 | 16 | 64 | 128);
        let MavMessage::HEARTBEAT(h) = heartbeat(Autopilot::Px4, FlightMode::Rtl) else {
            panic!("not a heartbeat")
        };
        assert_eq!(h.custom_mode, 4 << 16 | 5 << 24);
        assert_eq!(h.base_mode.bits(), 1 | 4 | 8 | 16 | 128);
        assert_eq!(mode_name(Autopilot::Px4, FlightMode::Guided), "LOITER");
    }
}
