//! The flight mode the link reports and accepts, and its PX4 encoding
//! (HEARTBEAT `base_mode`/`custom_mode`, DO_SET_MODE and SET_MODE arguments).

use mavlink::dialects::common::{
    HEARTBEAT_DATA, MavAutopilot, MavMessage, MavModeFlag, MavState, MavType,
};
use serde::Serialize;

/// PX4 custom main mode AUTO (bits 16–23 of `custom_mode`).
const PX4_MAIN_AUTO: u32 = 4;
/// PX4 custom main mode OFFBOARD.
const PX4_MAIN_OFFBOARD: u32 = 6;
/// PX4 AUTO sub mode MISSION (bits 24–31).
const PX4_SUB_MISSION: u32 = 4;

/// The mode the autopilot reports in HEARTBEAT (and the FSW may request).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
#[non_exhaustive]
pub enum FlightMode {
    /// Flying the mission (PX4 AUTO.MISSION).
    Auto,
    /// Following the flight software's setpoints (PX4 OFFBOARD / GUIDED).
    Offboard,
}

/// Mode from a base mode and PX4 custom main mode (as in DO_SET_MODE param1/param2).
pub(super) fn mode_from(base: u32, custom_main: u32) -> Option<FlightMode> {
    let custom_enabled =
        base & u32::from(MavModeFlag::MAV_MODE_FLAG_CUSTOM_MODE_ENABLED.bits()) != 0;
    if custom_enabled {
        return match custom_main {
            PX4_MAIN_AUTO => Some(FlightMode::Auto),
            PX4_MAIN_OFFBOARD => Some(FlightMode::Offboard),
            _ => None,
        };
    }
    if base & u32::from(MavModeFlag::MAV_MODE_FLAG_AUTO_ENABLED.bits()) != 0 {
        Some(FlightMode::Auto)
    } else if base & u32::from(MavModeFlag::MAV_MODE_FLAG_GUIDED_ENABLED.bits()) != 0 {
        Some(FlightMode::Offboard)
    } else {
        None
    }
}

/// The HEARTBEAT of an armed PX4 fixed-wing in `mode`.
pub(super) fn heartbeat(mode: FlightMode) -> MavMessage {
    let (flags, custom) = match mode {
        FlightMode::Auto => (
            MavModeFlag::MAV_MODE_FLAG_AUTO_ENABLED | MavModeFlag::MAV_MODE_FLAG_GUIDED_ENABLED,
            PX4_MAIN_AUTO << 16 | PX4_SUB_MISSION << 24,
        ),
        FlightMode::Offboard => (
            MavModeFlag::MAV_MODE_FLAG_GUIDED_ENABLED,
            PX4_MAIN_OFFBOARD << 16,
        ),
    };
    MavMessage::HEARTBEAT(HEARTBEAT_DATA {
        custom_mode: custom,
        mavtype: MavType::MAV_TYPE_FIXED_WING,
        autopilot: MavAutopilot::MAV_AUTOPILOT_GENERIC,
        base_mode: flags
            | MavModeFlag::MAV_MODE_FLAG_CUSTOM_MODE_ENABLED
            | MavModeFlag::MAV_MODE_FLAG_SAFETY_ARMED
            | MavModeFlag::MAV_MODE_FLAG_STABILIZE_ENABLED,
        system_status: MavState::MAV_STATE_ACTIVE,
        mavlink_version: 3,
    })
}
