//! Mission items as the link serves and receives them, and their conversion
//! to and from MISSION_ITEM_INT / MISSION_ITEM.

use mavlink::dialects::common::{
    COMMAND_ACK_DATA, MISSION_ITEM_DATA, MISSION_ITEM_INT_DATA, MavCmd, MavFrame, MavMessage,
    MavMissionResult,
};
use mavlink::{MavlinkVersion, Message, MessageData};
use serde::Serialize;

/// MAV_CMD_NAV_WAYPOINT.
pub const MAV_CMD_NAV_WAYPOINT: u16 = 16;

/// Frame of a mission item's coordinates.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
pub enum MissionFrame {
    /// Latitude, longitude, altitude above MSL (MAV_FRAME_GLOBAL / GLOBAL_INT).
    GlobalMsl,
    /// Latitude, longitude, altitude above home (MAV_FRAME_GLOBAL_RELATIVE_ALT(_INT)).
    GlobalRelativeAlt,
    /// No coordinates (MAV_FRAME_MISSION), for DO_ commands.
    Mission,
}

/// One mission item. Coordinates are integers in 1e-7 degrees as in MISSION_ITEM_INT.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct MissionItem {
    /// Position in the mission, from 0.
    pub seq: u16,
    /// Coordinate frame.
    pub frame: MissionFrame,
    /// MAV_CMD number (16 = NAV_WAYPOINT).
    pub command: u16,
    /// Latitude, 1e-7 degrees.
    pub x_lat_1e7: i32,
    /// Longitude, 1e-7 degrees.
    pub y_lon_1e7: i32,
    /// Altitude, metres, per `frame`.
    pub z_alt_m: f32,
    /// Acceptance radius, metres (param2 of NAV_WAYPOINT).
    pub acceptance_radius_m: f32,
}

impl MissionItem {
    /// A NAV_WAYPOINT at a geodetic position, altitude above MSL.
    pub fn waypoint(
        seq: u16,
        lat_deg: f64,
        lon_deg: f64,
        alt_msl_m: f64,
        acceptance_radius_m: f64,
    ) -> Self {
        MissionItem {
            seq,
            frame: MissionFrame::GlobalMsl,
            command: MAV_CMD_NAV_WAYPOINT,
            x_lat_1e7: (lat_deg * 1e7).round().clamp(-900_000_000.0, 900_000_000.0) as i32,
            y_lon_1e7: (lon_deg * 1e7)
                .round()
                .clamp(-1_800_000_000.0, 1_800_000_000.0) as i32,
            z_alt_m: alt_msl_m as f32,
            acceptance_radius_m: acceptance_radius_m as f32,
        }
    }

    /// A NAV_WAYPOINT at a geodetic position, altitude above home
    /// (MAV_FRAME_GLOBAL_RELATIVE_ALT_INT: what MAVSDK's Mission plugin requires).
    pub fn waypoint_relative(
        seq: u16,
        lat_deg: f64,
        lon_deg: f64,
        rel_alt_m: f64,
        acceptance_radius_m: f64,
    ) -> Self {
        MissionItem {
            frame: MissionFrame::GlobalRelativeAlt,
            ..Self::waypoint(seq, lat_deg, lon_deg, rel_alt_m, acceptance_radius_m)
        }
    }

    /// Latitude in degrees.
    pub fn lat_deg(&self) -> f64 {
        f64::from(self.x_lat_1e7) * 1e-7
    }

    /// Longitude in degrees.
    pub fn lon_deg(&self) -> f64 {
        f64::from(self.y_lon_1e7) * 1e-7
    }

    /// As MISSION_ITEM_INT addressed to a peer.
    pub(crate) fn to_item_int(&self, current: bool, target: (u8, u8)) -> MavMessage {
        MavMessage::MISSION_ITEM_INT(MISSION_ITEM_INT_DATA {
            param1: 0.0,
            param2: self.acceptance_radius_m,
            param3: 0.0,
            param4: f32::NAN,
            x: self.x_lat_1e7,
            y: self.y_lon_1e7,
            z: self.z_alt_m,
            seq: self.seq,
            command: mav_cmd(self.command).unwrap_or(MavCmd::MAV_CMD_NAV_WAYPOINT),
            target_system: target.0,
            target_component: target.1,
            frame: match self.frame {
                MissionFrame::GlobalMsl => MavFrame::MAV_FRAME_GLOBAL_INT,
                MissionFrame::GlobalRelativeAlt => MavFrame::MAV_FRAME_GLOBAL_RELATIVE_ALT_INT,
                MissionFrame::Mission => MavFrame::MAV_FRAME_MISSION,
            },
            current: u8::from(current),
            autocontinue: 1,
            ..Default::default()
        })
    }

    /// As the legacy float MISSION_ITEM addressed to a peer.
    pub(crate) fn to_item_float(&self, current: bool, target: (u8, u8)) -> MavMessage {
        MavMessage::MISSION_ITEM(MISSION_ITEM_DATA {
            param1: 0.0,
            param2: self.acceptance_radius_m,
            param3: 0.0,
            param4: f32::NAN,
            x: self.lat_deg() as f32,
            y: self.lon_deg() as f32,
            z: self.z_alt_m,
            seq: self.seq,
            command: mav_cmd(self.command).unwrap_or(MavCmd::MAV_CMD_NAV_WAYPOINT),
            target_system: target.0,
            target_component: target.1,
            frame: match self.frame {
                MissionFrame::GlobalMsl => MavFrame::MAV_FRAME_GLOBAL,
                MissionFrame::GlobalRelativeAlt => MavFrame::MAV_FRAME_GLOBAL_RELATIVE_ALT,
                MissionFrame::Mission => MavFrame::MAV_FRAME_MISSION,
            },
            current: u8::from(current),
            autocontinue: 1,
            ..Default::default()
        })
    }
}

/// The frame of an uploaded item, or the MISSION_ACK error for an unsupported one.
fn frame_of(f: MavFrame) -> Result<MissionFrame, MavMissionResult> {
    match f {
        MavFrame::MAV_FRAME_GLOBAL | MavFrame::MAV_FRAME_GLOBAL_INT => Ok(MissionFrame::GlobalMsl),
        MavFrame::MAV_FRAME_GLOBAL_RELATIVE_ALT | MavFrame::MAV_FRAME_GLOBAL_RELATIVE_ALT_INT => {
            Ok(MissionFrame::GlobalRelativeAlt)
        }
        MavFrame::MAV_FRAME_MISSION => Ok(MissionFrame::Mission),
        _ => Err(MavMissionResult::MAV_MISSION_UNSUPPORTED_FRAME),
    }
}

/// Checks the numbers of an uploaded item common to both encodings.
fn check(item: MissionItem, p2: f32) -> Result<MissionItem, MavMissionResult> {
    if item.frame != MissionFrame::Mission {
        if item.x_lat_1e7.unsigned_abs() > 900_000_000 {
            return Err(MavMissionResult::MAV_MISSION_INVALID_PARAM5_X);
        }
        if item.y_lon_1e7.unsigned_abs() > 1_800_000_000 {
            return Err(MavMissionResult::MAV_MISSION_INVALID_PARAM6_Y);
        }
        if !item.z_alt_m.is_finite() {
            return Err(MavMissionResult::MAV_MISSION_INVALID_PARAM7);
        }
    }
    if !(p2.is_finite() && p2 >= 0.0) && item.command == MAV_CMD_NAV_WAYPOINT {
        return Err(MavMissionResult::MAV_MISSION_INVALID_PARAM2);
    }
    Ok(item)
}

/// An uploaded MISSION_ITEM_INT as a [`MissionItem`], or the MISSION_ACK error.
pub(crate) fn from_item_int(d: &MISSION_ITEM_INT_DATA) -> Result<MissionItem, MavMissionResult> {
    let item = MissionItem {
        seq: d.seq,
        frame: frame_of(d.frame)?,
        command: d.command as u16,
        x_lat_1e7: d.x,
        y_lon_1e7: d.y,
        z_alt_m: d.z,
        acceptance_radius_m: if d.param2.is_finite() {
            d.param2.max(0.0)
        } else {
            0.0
        },
    };
    check(item, d.param2)
}

/// An uploaded legacy MISSION_ITEM (float degrees) as a [`MissionItem`].
pub(crate) fn from_item_float(d: &MISSION_ITEM_DATA) -> Result<MissionItem, MavMissionResult> {
    let frame = frame_of(d.frame)?;
    let deg = |v: f32, lim: f64, err| {
        let v = f64::from(v);
        if v.is_finite() && v.abs() <= lim {
            Ok((v * 1e7).round() as i32)
        } else {
            Err(err)
        }
    };
    let (x, y) = if frame == MissionFrame::Mission {
        (0, 0)
    } else {
        (
            deg(d.x, 90.0, MavMissionResult::MAV_MISSION_INVALID_PARAM5_X)?,
            deg(d.y, 180.0, MavMissionResult::MAV_MISSION_INVALID_PARAM6_Y)?,
        )
    };
    let item = MissionItem {
        seq: d.seq,
        frame,
        command: d.command as u16,
        x_lat_1e7: x,
        y_lon_1e7: y,
        z_alt_m: d.z,
        acceptance_radius_m: if d.param2.is_finite() {
            d.param2.max(0.0)
        } else {
            0.0
        },
    };
    check(item, d.param2)
}

/// MAV_CMD number → the generated enum (None if the dialect does not know it).
/// The generated enums have no public integer constructor; decoding a
/// COMMAND_ACK payload is the dialect's own conversion.
pub(crate) fn mav_cmd(n: u16) -> Option<MavCmd> {
    let b = n.to_le_bytes();
    match MavMessage::parse(MavlinkVersion::V2, COMMAND_ACK_DATA::ID, &[b[0], b[1], 0]) {
        Ok(MavMessage::COMMAND_ACK(a)) => Some(a.command),
        _ => None,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn cmd_roundtrip() {
        assert_eq!(mav_cmd(16), Some(MavCmd::MAV_CMD_NAV_WAYPOINT));
        assert_eq!(mav_cmd(178), Some(MavCmd::MAV_CMD_DO_CHANGE_SPEED));
        assert_eq!(mav_cmd(1), None);
    }

    #[test]
    fn item_int_roundtrip() {
        let w = MissionItem::waypoint(3, 52.27, 10.53, 120.0, 15.0);
        let MavMessage::MISSION_ITEM_INT(d) = w.to_item_int(false, (255, 190)) else {
            panic!("not an item")
        };
        assert_eq!(from_item_int(&d).unwrap(), w);
        let MavMessage::MISSION_ITEM(f) = w.to_item_float(false, (255, 190)) else {
            panic!("not an item")
        };
        let back = from_item_float(&f).unwrap();
        assert!((back.lat_deg() - 52.27).abs() < 1e-5 && back.seq == 3);
    }
}
