//! The offboard policy (PX4-like): the mission flies until setpoints arrive;
//! while they keep coming the latest one is followed within the airframe's
//! limits; after `timeout` without one the autopilot returns to the mission.
//! See `docs/vehicle-link.md` ("Offboard semantics") and `docs/closed-loop.md`.

use crate::airframe::{AirframeState, FlightCommand, Lateral, Vertical};
use crate::link::Setpoint;
use crate::scene::Vec3;
use crate::time::SimTimeUs;

/// Below this horizontal speed a velocity setpoint gives no course, m/s.
const MIN_HORIZONTAL_MPS: f64 = 1e-3;

/// What the vehicle is following when not on the mission.
#[derive(Debug, Clone, PartialEq)]
enum Target {
    /// The latest setpoint, and the altitude held for setpoints without a vertical part.
    Setpoint { sp: Setpoint, hold_z: f64 },
    /// A DO_REPOSITION point (held until another command; no timeout).
    Reposition(Vec3),
}

/// The policy's state.
#[derive(Debug, Clone)]
pub struct Offboard {
    timeout_us: SimTimeUs,
    last_setpoint_us: SimTimeUs,
    target: Option<Target>,
    airspeed_mps: Option<f64>,
}

impl Offboard {
    /// A policy returning to the mission after `timeout_s` without setpoints.
    pub fn new(timeout_s: f64) -> Self {
        let timeout_us = if timeout_s.is_finite() && timeout_s > 0.0 {
            (timeout_s * 1e6).round() as SimTimeUs
        } else {
            1_000_000
        };
        Self {
            timeout_us,
            last_setpoint_us: 0,
            target: None,
            airspeed_mps: None,
        }
    }

    /// A setpoint was accepted at sim time `t_us`.
    pub fn on_setpoint(&mut self, t_us: SimTimeUs, sp: Setpoint, state: &AirframeState) {
        // Keep the altitude of the moment offboard began for setpoints without a vertical part.
        let hold_z = match &self.target {
            Some(Target::Setpoint { hold_z, .. }) => *hold_z,
            _ => state.position.z,
        };
        self.target = Some(Target::Setpoint { sp, hold_z });
        self.last_setpoint_us = t_us;
    }

    /// DO_REPOSITION: fly to `target` (world NED) until told otherwise.
    pub fn on_reposition(&mut self, target: Vec3) {
        self.target = Some(Target::Reposition(target));
    }

    /// DO_CHANGE_SPEED: the airspeed flown while following setpoints.
    pub fn on_change_speed(&mut self, airspeed_mps: f64) {
        if airspeed_mps.is_finite() && airspeed_mps > 0.0 {
            self.airspeed_mps = Some(airspeed_mps);
        }
    }

    /// Back to the mission now (SetMode(Auto), MissionStart).
    pub fn to_mission(&mut self) {
        self.target = None;
    }

    /// Drops a setpoint target older than the timeout at `t_us`; true if it just expired.
    pub fn expire(&mut self, t_us: SimTimeUs) -> bool {
        if matches!(self.target, Some(Target::Setpoint { .. }))
            && t_us.saturating_sub(self.last_setpoint_us) > self.timeout_us
        {
            self.target = None;
            return true;
        }
        false
    }

    /// Following something other than the mission.
    pub fn active(&self) -> bool {
        self.target.is_some()
    }

    /// Changes the setpoint-loss timeout (COM_OF_LOSS_T); a non-finite or
    /// non-positive value is ignored. A target already held times out by the new value.
    pub fn set_timeout_s(&mut self, timeout_s: f64) {
        if timeout_s.is_finite() && timeout_s > 0.0 {
            self.timeout_us = (timeout_s * 1e6).round() as SimTimeUs;
        }
    }

    /// The setpoint-loss timeout, µs.
    pub fn timeout_us(&self) -> SimTimeUs {
        self.timeout_us
    }

    /// The command to fly now, or `None` for the mission.
    pub fn command(&self, state: &AirframeState) -> Option<FlightCommand> {
        let cmd = match self.target.as_ref()? {
            Target::Setpoint { sp, hold_z } => command_of(sp, state, *hold_z),
            Target::Reposition(p) => FlightCommand::toward(p, state),
        };
        Some(match self.airspeed_mps {
            Some(v) => cmd.with_airspeed(v),
            None => cmd,
        })
    }
}

/// Maps a setpoint to a fixed-wing command. Lateral: a velocity's course wins
/// (a fixed wing's heading follows its course), then a position, a yaw, a yaw
/// rate. Vertical: the velocity's climb rate, the position's altitude, else
/// the held altitude. Speed is held (the airframe clamps turn rate and climb).
pub fn command_of(sp: &Setpoint, state: &AirframeState, hold_z: f64) -> FlightCommand {
    let horizontal = sp
        .velocity_ned
        .filter(|v| v[0].hypot(v[1]) > MIN_HORIZONTAL_MPS);
    let position = sp.position_ned.map(|p| Vec3::new(p[0], p[1], p[2]));
    let lateral = if let Some(v) = horizontal {
        Lateral::Course {
            rad: v[1].atan2(v[0]),
        }
    } else if let Some(p) = &position {
        FlightCommand::toward(p, state).lateral
    } else if let Some(rad) = sp.yaw_rad {
        Lateral::Heading { rad }
    } else if let Some(rps) = sp.yaw_rate_rps {
        Lateral::TurnRate { rps }
    } else {
        Lateral::TurnRate { rps: 0.0 }
    };
    let vertical = if let Some(v) = sp.velocity_ned {
        Vertical::ClimbRate { up_mps: -v[2] }
    } else if let Some(p) = &position {
        Vertical::Altitude { z_m: p.z }
    } else {
        Vertical::Altitude { z_m: hold_z }
    };
    FlightCommand {
        lateral,
        vertical,
        airspeed_mps: None,
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::link::SetpointFrame;

    fn sp(t: u32) -> Setpoint {
        Setpoint {
            time_boot_ms: t,
            frame: SetpointFrame::LocalNed,
            position_ned: None,
            velocity_ned: None,
            yaw_rad: None,
            yaw_rate_rps: Some(0.3),
        }
    }

    fn state() -> AirframeState {
        let text = "name = \"o\"\nduration_s = 10\n[vehicle]\nposition_m = [0, 0, -50]\n\
                    [[mission.waypoints]]\nposition_m = [500, 0, -50]\n";
        let scene = crate::scene::load_str(text, "test", std::path::Path::new(".")).expect("scene");
        let sim = crate::sim::Simulation::new(&scene, &Default::default()).expect("sim");
        *sim.state()
    }

    #[test]
    fn yaw_rate_only_holds_altitude_and_times_out() {
        let mut o = Offboard::new(1.0);
        assert!(o.command(&state()).is_none());
        o.on_setpoint(2_000_000, sp(2000), &state());
        let c = o.command(&state()).expect("offboard");
        assert_eq!(c.lateral, Lateral::TurnRate { rps: 0.3 });
        assert_eq!(c.vertical, Vertical::Altitude { z_m: -50.0 });
        assert!(
            !o.expire(3_000_000),
            "exactly the timeout is not yet a loss"
        );
        assert!(o.expire(3_000_001));
        assert!(o.command(&state()).is_none());
    }

    #[test]
    fn velocity_course_wins_over_yaw_rate() {
        let s = Setpoint {
            velocity_ned: Some([0.0, 10.0, -1.0]),
            ..sp(0)
        };
        let c = command_of(&s, &state(), -50.0);
        assert_eq!(
            c.lateral,
            Lateral::Course {
                rad: std::f64::consts::FRAC_PI_2
            }
        );
        assert_eq!(c.vertical, Vertical::ClimbRate { up_mps: 1.0 });
    }

    #[test]
    fn reposition_has_no_timeout_and_mission_clears_it() {
        let mut o = Offboard::new(1.0);
        o.on_reposition(Vec3::new(100.0, 0.0, -60.0));
        assert!(!o.expire(100_000_000));
        assert!(o.active());
        o.to_mission();
        assert!(!o.active());
    }
}
