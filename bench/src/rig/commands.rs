//! What the flight software's setpoints and commands do to the vehicle: the
//! link decodes and acknowledges them, the rig applies them here to the
//! offboard policy, the autopilot's navigation (mission, Hold, Return home,
//! reposition) and the link's own state — and reports back, in HEARTBEAT, the
//! mode the vehicle is really flying ([`Rig::sync_mode`]).

use super::Rig;
use super::vehicle::mission_from_items;
use crate::airframe::{Navigation, Orbit, OrbitPurpose};
use crate::frames::{Geodetic, geodetic_to_ned};
use crate::link::{Autopilot, Command, FlightMode, LinkEvent};
use crate::scene::Vec3;
use crate::time::seconds;

/// Where the vehicle returns and how it circles: the personality's defaults,
/// changed by the setters below (the parameter protocol feeds them).
#[derive(Debug, Clone, Copy, PartialEq)]
pub(super) struct NavSettings {
    /// The personality (ArduPilot keeps GUIDED when setpoints stop).
    pub autopilot: Autopilot,
    /// Home, world NED: the t = 0 position at home altitude (z = 0, the origin's altitude).
    pub home: Vec3,
    /// Signed loiter radius, metres (positive = clockwise): NAV_LOITER_RAD / WP_LOITER_RAD.
    pub loiter_radius_m: f64,
    /// Return altitude above home, metres (RTL_RETURN_ALT / ALT_HOLD_RTL); `None` = current altitude.
    pub rtl_alt_m: Option<f64>,
}

impl NavSettings {
    /// The personality's defaults: PX4 NAV_LOITER_RAD 80 m, RTL_RETURN_ALT 60 m;
    /// ArduPlane WP_LOITER_RAD 60 m, ALT_HOLD_RTL 100 m.
    pub fn new(autopilot: Autopilot, home: Vec3) -> Self {
        let (loiter_radius_m, rtl) = match autopilot {
            Autopilot::ArduPilot => (60.0, 100.0),
            _ => (80.0, 60.0),
        };
        NavSettings {
            autopilot,
            home,
            loiter_radius_m,
            rtl_alt_m: Some(rtl),
        }
    }
}

impl Rig {
    /// The loiter radius of Hold, Return and reposition circles, metres; negative
    /// circles counter-clockwise (PX4 NAV_LOITER_RAD, ArduPilot WP_LOITER_RAD).
    /// Applies to the next circle entered and to the one being flown. A radius
    /// the airframe cannot turn is flown at the smallest it can.
    pub fn set_loiter_radius_m(&mut self, radius_m: f64) {
        if !(radius_m.is_finite() && radius_m != 0.0) {
            return;
        }
        self.nav.loiter_radius_m = radius_m;
        if let Navigation::Orbit { mut orbit, purpose } = self.sim.autopilot().navigation() {
            orbit.radius_m = radius_m;
            self.sim.autopilot_mut().orbit(orbit, purpose);
        }
    }

    /// The return altitude above home, metres (PX4 RTL_RETURN_ALT, ArduPilot
    /// ALT_HOLD_RTL); a negative value returns at the current altitude (ArduPilot's −1).
    pub fn set_rtl_altitude_m(&mut self, alt_m: f64) {
        if alt_m.is_finite() {
            self.nav.rtl_alt_m = (alt_m >= 0.0).then_some(alt_m);
        }
    }

    /// Home, world NED (the t = 0 position at home altitude).
    pub fn home_ned(&self) -> Vec3 {
        self.nav.home
    }

    /// The mode the vehicle is flying: setpoints → Offboard, else the autopilot's navigation.
    pub fn flying_mode(&self) -> FlightMode {
        if self.offboard.active() {
            return FlightMode::Offboard;
        }
        match self.sim.autopilot().navigation() {
            Navigation::Mission => FlightMode::Auto,
            Navigation::Orbit { purpose, .. } => match purpose {
                OrbitPurpose::Hold => FlightMode::Hold,
                OrbitPurpose::Reposition => FlightMode::Guided,
                OrbitPurpose::Return => FlightMode::Rtl,
            },
        }
    }

    /// Tells the link the mode the vehicle is really flying (HEARTBEAT).
    pub(super) fn sync_mode(&mut self) {
        let mode = self.flying_mode();
        if let Some(l) = self.link.as_mut() {
            l.set_mode(mode);
        }
    }

    /// Setpoints stopped: PX4 returns to the mission (the bench's documented
    /// COM_OBL action), ArduPlane stays in GUIDED and circles where it is.
    pub(super) fn on_setpoints_lost(&mut self) {
        match self.nav.autopilot {
            Autopilot::ArduPilot => self.circle_here(OrbitPurpose::Reposition),
            _ => self.sim.autopilot_mut().fly_mission(),
        }
        self.sync_mode();
    }

    /// Applies one event from the link at the rig's current sim time.
    pub(super) fn apply_event(&mut self, ev: LinkEvent) {
        match ev {
            LinkEvent::Setpoint(sp) => {
                self.offboard.on_setpoint(self.now_us, sp, self.sim.state());
            }
            LinkEvent::AttitudeTarget(at) => {
                self.offboard.on_attitude(self.now_us, at, self.sim.state());
            }
            LinkEvent::Command(c) => self.apply_command(c),
            LinkEvent::ParamChanged(c) => self.apply_param(c),
        }
        self.sync_mode();
    }

    /// Circles the current position at the current altitude.
    fn circle_here(&mut self, purpose: OrbitPurpose) {
        let orbit = Orbit {
            center: self.sim.state().position,
            radius_m: self.nav.loiter_radius_m,
        };
        self.sim.autopilot_mut().orbit(orbit, purpose);
    }

    /// A geodetic point (altitude MSL) in world NED.
    fn ned_of(&self, lat_deg: f64, lon_deg: f64, alt_msl_m: f64) -> Vec3 {
        let ned = geodetic_to_ned(
            &self.origin,
            &Geodetic {
                lat_rad: lat_deg.to_radians(),
                lon_rad: lon_deg.to_radians(),
                alt_m: alt_msl_m,
            },
        );
        Vec3::new(ned.x, ned.y, ned.z)
    }

    /// Applies one accepted command, then reports the mode flown.
    pub(super) fn apply_command(&mut self, c: Command) {
        tracing::debug!(?c, t_s = seconds(self.now_us), "vehicle link command");
        if self.link.is_none() {
            return;
        }
        match c {
            Command::ChangeSpeed { speed_mps, .. } => {
                self.offboard.on_change_speed(speed_mps);
                self.sim.autopilot_mut().set_airspeed(Some(speed_mps));
            }
            Command::Reposition {
                lat_deg,
                lon_deg,
                alt_msl_m,
                ..
            } => {
                let center = self.ned_of(lat_deg, lon_deg, alt_msl_m);
                self.offboard.to_mission();
                let orbit = Orbit {
                    center,
                    radius_m: self.nav.loiter_radius_m,
                };
                self.sim
                    .autopilot_mut()
                    .orbit(orbit, OrbitPurpose::Reposition);
            }
            Command::ChangeAltitude { alt_msl_m } => {
                // NED z is down from the origin's altitude (home), as the telemetry's relative altitude.
                let z = self.origin.alt_m - alt_msl_m;
                if !self.sim.autopilot_mut().set_orbit_altitude(z) {
                    // Mission or setpoints: hold here at the new altitude (PX4's navigator
                    // flies DO_CHANGE_ALTITUDE as a loiter at the current position).
                    self.offboard.to_mission();
                    self.circle_here(OrbitPurpose::Hold);
                    self.sim.autopilot_mut().set_orbit_altitude(z);
                }
            }
            Command::SetMode(FlightMode::Auto) => {
                self.offboard.to_mission();
                self.sim.autopilot_mut().fly_mission();
            }
            Command::SetMode(FlightMode::Hold) => {
                self.offboard.to_mission();
                // Re-entering Hold keeps the circle already flown.
                let holding = matches!(
                    self.sim.autopilot().navigation(),
                    Navigation::Orbit {
                        purpose: OrbitPurpose::Hold,
                        ..
                    }
                );
                if !holding {
                    self.circle_here(OrbitPurpose::Hold);
                }
            }
            Command::SetMode(FlightMode::Guided) => {
                self.offboard.to_mission();
                self.circle_here(OrbitPurpose::Reposition);
            }
            Command::SetMode(FlightMode::Rtl) => {
                self.offboard.to_mission();
                let z = match self.nav.rtl_alt_m {
                    Some(alt) => self.nav.home.z - alt,
                    None => self.sim.state().position.z,
                };
                let orbit = Orbit {
                    center: Vec3::new(self.nav.home.x, self.nav.home.y, z),
                    radius_m: self.nav.loiter_radius_m,
                };
                self.sim.autopilot_mut().orbit(orbit, OrbitPurpose::Return);
            }
            // Accepted by the link only while setpoints flow: they already fly it.
            Command::SetMode(_) => {}
            Command::MissionSetCurrent { seq } => {
                if self
                    .sim
                    .autopilot_mut()
                    .set_current(usize::from(seq))
                    .is_ok()
                    && let Some(l) = self.link.as_mut()
                {
                    l.set_mission_current(seq);
                }
            }
            Command::MissionStart { first_seq } => {
                self.offboard.to_mission();
                self.sim.autopilot_mut().fly_mission();
                if self
                    .sim
                    .autopilot_mut()
                    .set_current(usize::from(first_seq))
                    .is_ok()
                    && let Some(l) = self.link.as_mut()
                {
                    l.set_mission_current(first_seq);
                }
            }
            Command::MissionUploaded(items) => {
                let mission = mission_from_items(&self.origin, &items);
                self.sim.autopilot_mut().set_mission(&mission);
                if let Some(l) = self.link.as_mut() {
                    l.set_mission(items);
                }
            }
        }
        self.sync_mode();
    }
}
