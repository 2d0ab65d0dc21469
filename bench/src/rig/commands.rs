//! What the flight software's setpoints and commands do to the vehicle: the
//! link decodes and acknowledges them, the rig applies them here to the
//! offboard policy, the autopilot and the link's own state.

use super::Rig;
use super::vehicle::mission_from_items;
use crate::airframe::Autopilot;
use crate::frames::{Geodetic, geodetic_to_ned};
use crate::link::{Command, FlightMode, LinkEvent};
use crate::scene::Vec3;
use crate::time::seconds;

impl Rig {
    /// Applies one event from the link at the rig's current sim time.
    pub(super) fn apply_event(&mut self, ev: LinkEvent) {
        match ev {
            LinkEvent::Setpoint(sp) => {
                self.offboard.on_setpoint(self.now_us, sp, self.sim.state());
                if let Some(l) = self.link.as_mut() {
                    l.set_mode(FlightMode::Offboard);
                }
            }
            LinkEvent::Command(c) => self.apply_command(c),
            LinkEvent::ParamChanged(c) => self.apply_param(c),
        }
    }

    /// Applies one accepted command.
    pub(super) fn apply_command(&mut self, c: Command) {
        tracing::debug!(?c, t_s = seconds(self.now_us), "vehicle link command");
        let Some(link) = self.link.as_mut() else {
            return;
        };
        match c {
            Command::ChangeSpeed { speed_mps, .. } => self.offboard.on_change_speed(speed_mps),
            Command::Reposition {
                lat_deg,
                lon_deg,
                alt_msl_m,
                ..
            } => {
                let ned = geodetic_to_ned(
                    &self.origin,
                    &Geodetic {
                        lat_rad: lat_deg.to_radians(),
                        lon_rad: lon_deg.to_radians(),
                        alt_m: alt_msl_m,
                    },
                );
                self.offboard.on_reposition(Vec3::new(ned.x, ned.y, ned.z));
                link.set_mode(FlightMode::Offboard);
            }
            Command::SetMode(FlightMode::Auto) => {
                self.offboard.to_mission();
                link.set_mode(FlightMode::Auto);
            }
            // Offboard without setpoints would fly nothing: the mode follows the setpoints.
            Command::SetMode(FlightMode::Offboard) => {
                if !self.offboard.active() {
                    link.set_mode(FlightMode::Auto);
                }
            }
            Command::MissionSetCurrent { seq } => {
                if self
                    .sim
                    .autopilot_mut()
                    .set_current(usize::from(seq))
                    .is_ok()
                {
                    link.set_mission_current(seq);
                }
            }
            Command::MissionStart { first_seq } => {
                self.offboard.to_mission();
                if self
                    .sim
                    .autopilot_mut()
                    .set_current(usize::from(first_seq))
                    .is_ok()
                {
                    link.set_mission_current(first_seq);
                }
            }
            Command::MissionUploaded(items) => {
                let mission = mission_from_items(&self.origin, &items);
                *self.sim.autopilot_mut() = Autopilot::new(&mission, None, &self.vehicle);
                link.set_mission(items);
            }
        }
    }
}
