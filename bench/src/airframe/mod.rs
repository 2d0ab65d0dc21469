//! The airframe: kinematics of the paper's eq. (1)–(4) integrated exactly
//! (circular arcs for a constant turn rate), wind with a seeded gust field, and
//! the internal autopilot that flies the scene's mission or scripted manoeuvre.
//!
//! Frames and units follow [`crate::frames`]: NED world frame, SI units,
//! radians. See `docs/airframe.md` for the equations and the guidance law.

mod autopilot;
mod command;
mod guidance;
mod kinematics;
mod state;
mod wind;

pub use autopilot::{
    Autopilot, AutopilotConfig, AutopilotError, AutopilotEvent, Navigation, Orbit, OrbitPurpose,
    advance,
};
pub use command::{FlightCommand, Lateral, Vertical};
pub use guidance::{leg_geometry, orbit_course, wrap_pi};
pub use kinematics::{Airframe, AirframeConfig, AirframeError, STANDARD_GRAVITY, arc_displacement};
pub use state::AirframeState;
pub use wind::WindField;
