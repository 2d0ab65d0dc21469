//! Which autopilot the bench poses as. Client libraries decode HEARTBEAT's
//! `custom_mode`, name parameters and pick their mission dialect by the
//! autopilot id, so the personality decides mode numbers, parameter names and
//! the version the bench reports. PX4 is the default (MAVSDK's home ground);
//! ArduPilot poses as ArduPlane (the bench's airframe is a fixed wing).

use mavlink::dialects::common::MavAutopilot;
use serde::{Deserialize, Serialize};

/// The autopilot the vehicle link poses as.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
#[non_exhaustive]
pub enum Autopilot {
    /// PX4 (HEARTBEAT `MAV_AUTOPILOT_PX4`, PX4 custom modes and parameters).
    #[default]
    Px4,
    /// ArduPilot's ArduPlane (`MAV_AUTOPILOT_ARDUPILOTMEGA`, ArduPlane mode numbers and parameters).
    #[serde(rename = "ardupilot")]
    ArduPilot,
}

impl Autopilot {
    /// The name on the command line, in scenes and in the evidence (`px4`, `ardupilot`).
    pub fn name(self) -> &'static str {
        match self {
            Autopilot::Px4 => "px4",
            Autopilot::ArduPilot => "ardupilot",
        }
    }

    /// Parses a name as [`Autopilot::name`] writes it (case-insensitive; `arduplane` too).
    pub fn parse(s: &str) -> Option<Autopilot> {
        match s.to_ascii_lowercase().as_str() {
            "px4" => Some(Autopilot::Px4),
            "ardupilot" | "arduplane" | "apm" => Some(Autopilot::ArduPilot),
            _ => None,
        }
    }

    /// The HEARTBEAT autopilot id.
    pub fn mav_autopilot(self) -> MavAutopilot {
        match self {
            Autopilot::Px4 => MavAutopilot::MAV_AUTOPILOT_PX4,
            Autopilot::ArduPilot => MavAutopilot::MAV_AUTOPILOT_ARDUPILOTMEGA,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn names_round_trip() {
        for a in [Autopilot::Px4, Autopilot::ArduPilot] {
            assert_eq!(Autopilot::parse(a.name()), Some(a));
        }
        assert_eq!(Autopilot::parse("ArduPlane"), Some(Autopilot::ArduPilot));
        assert_eq!(Autopilot::parse("inav"), None);
    }
}
