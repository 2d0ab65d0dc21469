//! The offboard policy (PX4-like): the autopilot flies until setpoints arrive;
//! while they keep coming the latest one is followed within the airframe's
//! limits; after `timeout` without one the autopilot takes over again.
//! Position/velocity setpoints and attitude targets are mapped onto the
//! fixed wing here. See `docs/vehicle-link.md` ("Setpoints", "Offboard
//! semantics") and `docs/closed-loop.md`.

use std::f64::consts::FRAC_PI_2;

use crate::airframe::{AirframeState, FlightCommand, Lateral, Vertical};
use crate::link::{AttitudeTarget, Setpoint};
use crate::scene::Vec3;
use crate::time::SimTimeUs;

/// Standard gravity, m/s² (coordinated turn: ω = g·tan φ / V).
const G: f64 = 9.806_65;
/// Largest bank an attitude target is taken at, rad (tan φ grows without bound at 90°).
const MAX_BANK_RAD: f64 = 80.0 * std::f64::consts::PI / 180.0;

/// Below this horizontal speed a velocity setpoint gives no course, m/s.
const MIN_HORIZONTAL_MPS: f64 = 1e-3;

/// What the vehicle is following while setpoints come.
#[derive(Debug, Clone, PartialEq)]
enum Target {
    /// The latest setpoint, and the altitude held for setpoints without a vertical part.
    Setpoint { sp: Setpoint, hold_z: f64 },
    /// The latest attitude target, and the altitude held when it has no vertical part.
    Attitude { at: AttitudeTarget, hold_z: f64 },
}

impl Target {
    fn hold_z(&self) -> f64 {
        match self {
            Target::Setpoint { hold_z, .. } | Target::Attitude { hold_z, .. } => *hold_z,
        }
    }
}

/// The policy's state.
#[derive(Debug, Clone)]
pub struct Offboard {
    timeout_us: SimTimeUs,
    last_setpoint_us: SimTimeUs,
    target: Option<Target>,
    airspeed_mps: Option<f64>,
    /// The vehicle's climb-angle limits (min, max), rad: thrust maps onto them.
    climb_limits_rad: (f64, f64),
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
            climb_limits_rad: (-0.26, 0.26),
        }
    }

    /// The vehicle's climb-angle limits (min ≤ 0 ≤ max), rad, onto which thrust maps.
    pub fn set_climb_limits(&mut self, min_rad: f64, max_rad: f64) {
        if min_rad.is_finite() && max_rad.is_finite() && min_rad <= 0.0 && max_rad >= 0.0 {
            self.climb_limits_rad = (min_rad, max_rad);
        }
    }

    /// The altitude of the moment offboard began, kept for targets without a vertical part.
    fn hold_z(&self, state: &AirframeState) -> f64 {
        self.target
            .as_ref()
            .map_or(state.position.z, Target::hold_z)
    }

    /// A setpoint was accepted at sim time `t_us`.
    pub fn on_setpoint(&mut self, t_us: SimTimeUs, sp: Setpoint, state: &AirframeState) {
        let hold_z = self.hold_z(state);
        self.target = Some(Target::Setpoint { sp, hold_z });
        self.last_setpoint_us = t_us;
    }

    /// An attitude target was accepted at sim time `t_us`.
    pub fn on_attitude(&mut self, t_us: SimTimeUs, at: AttitudeTarget, state: &AirframeState) {
        let hold_z = self.hold_z(state);
        self.target = Some(Target::Attitude { at, hold_z });
        self.last_setpoint_us = t_us;
    }

    /// DO_CHANGE_SPEED: the airspeed flown while following setpoints.
    pub fn on_change_speed(&mut self, airspeed_mps: f64) {
        if airspeed_mps.is_finite() && airspeed_mps > 0.0 {
            self.airspeed_mps = Some(airspeed_mps);
        }
    }

    /// Stops following setpoints now (a mode command: the autopilot flies again).
    pub fn to_mission(&mut self) {
        self.target = None;
    }

    /// Drops a setpoint target older than the timeout at `t_us`; true if it just expired.
    pub fn expire(&mut self, t_us: SimTimeUs) -> bool {
        if self.target.is_some() && t_us.saturating_sub(self.last_setpoint_us) > self.timeout_us {
            self.target = None;
            return true;
        }
        false
    }

    /// Following setpoints (rather than the autopilot's own navigation).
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

    /// The command to fly now, or `None` for the autopilot's own navigation.
    pub fn command(&self, state: &AirframeState) -> Option<FlightCommand> {
        let cmd = match self.target.as_ref()? {
            Target::Setpoint { sp, hold_z } => command_of(sp, state, *hold_z),
            Target::Attitude { at, hold_z } => {
                command_of_attitude(at, state, *hold_z, self.climb_limits_rad)
            }
        };
        Some(match self.airspeed_mps {
            Some(v) => cmd.with_airspeed(v),
            None => cmd,
        })
    }
}

/// Maps a setpoint to a fixed-wing command. Lateral: in a body frame
/// (BODY_NED, BODY_OFFSET_NED, BODY_FRD) a yaw rate turns the frame, so it is
/// flown as the turn rate (the body velocity's forward part is the speed the
/// vehicle already flies); otherwise a velocity's course wins (a fixed wing's
/// heading follows its course), then a position, a yaw, a yaw rate. Vertical:
/// the velocity's climb rate, the position's altitude, else the held altitude.
/// Speed is held (the airframe clamps turn rate and climb).
pub fn command_of(sp: &Setpoint, state: &AirframeState, hold_z: f64) -> FlightCommand {
    let horizontal = sp
        .velocity_ned
        .filter(|v| v[0].hypot(v[1]) > MIN_HORIZONTAL_MPS);
    let position = sp.position_ned.map(|p| Vec3::new(p[0], p[1], p[2]));
    let body_turn = sp.yaw_rate_rps.filter(|_| sp.is_body_frame());
    let lateral = if let Some(rps) = body_turn {
        Lateral::TurnRate { rps }
    } else if let Some(v) = horizontal {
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

/// Maps an attitude target onto the fixed wing, which flies coordinated turns
/// and has no angle of attack in its kinematics:
/// - lateral: a roll angle φ is the bank of a coordinated turn, flown as the
///   turn rate g·tan φ / V (φ limited to ±80°); else a body yaw rate is the
///   turn rate; else wings level. Roll and pitch *rates* alone do not turn a
///   fixed wing: they are not flown.
/// - vertical: a pitch angle is the flight-path angle (limited by the airframe);
///   else the thrust sets it — 0.5 level, 1 the largest climb angle, 0 the
///   steepest descent; else the altitude of the moment offboard began is held.
/// - the yaw of a quaternion is not flown (a fixed wing's heading follows its bank).
pub fn command_of_attitude(
    at: &AttitudeTarget,
    state: &AirframeState,
    hold_z: f64,
    climb_limits_rad: (f64, f64),
) -> FlightCommand {
    let v = state.airspeed_mps.max(1.0);
    let lateral = if let Some(phi) = at.roll_rad {
        Lateral::TurnRate {
            rps: G * phi.clamp(-MAX_BANK_RAD, MAX_BANK_RAD).tan() / v,
        }
    } else if let Some(rps) = at.yaw_rate_rps {
        Lateral::TurnRate { rps }
    } else {
        Lateral::TurnRate { rps: 0.0 }
    };
    let (lo, hi) = climb_limits_rad;
    let vertical = if let Some(theta) = at.pitch_rad {
        Vertical::ClimbAngle {
            rad: theta.clamp(-FRAC_PI_2, FRAC_PI_2),
        }
    } else if let Some(t) = at.thrust {
        let rad = if t >= 0.5 {
            (t - 0.5) * 2.0 * hi
        } else {
            (0.5 - t) * 2.0 * lo
        };
        Vertical::ClimbAngle { rad }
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
    fn body_frame_yaw_rate_turns_and_local_course_does_not() {
        let s = Setpoint {
            frame: SetpointFrame::BodyNed,
            velocity_ned: Some([15.0, 0.0, 0.0]),
            yaw_rate_rps: Some(18f64.to_radians()),
            ..sp(0)
        };
        let c = command_of(&s, &state(), -50.0);
        assert_eq!(
            c.lateral,
            Lateral::TurnRate {
                rps: 18f64.to_radians()
            }
        );
        let local = Setpoint {
            frame: SetpointFrame::LocalNed,
            ..s
        };
        assert!(matches!(
            command_of(&local, &state(), -50.0).lateral,
            Lateral::Course { .. }
        ));
    }

    #[test]
    fn attitude_maps_to_coordinated_turn_and_climb() {
        let st = state();
        let at = AttitudeTarget {
            time_boot_ms: 0,
            roll_rad: Some(20f64.to_radians()),
            pitch_rad: Some(0.05),
            yaw_rad: Some(0.0),
            roll_rate_rps: None,
            pitch_rate_rps: None,
            yaw_rate_rps: None,
            thrust: Some(0.5),
        };
        let c = command_of_attitude(&at, &st, -50.0, (-0.2, 0.3));
        let want = G * 20f64.to_radians().tan() / st.airspeed_mps;
        assert!(matches!(c.lateral, Lateral::TurnRate { rps } if (rps - want).abs() < 1e-12));
        assert_eq!(c.vertical, Vertical::ClimbAngle { rad: 0.05 });
        let rates = AttitudeTarget {
            roll_rad: None,
            pitch_rad: None,
            yaw_rad: None,
            yaw_rate_rps: Some(0.2),
            thrust: Some(1.0),
            ..at
        };
        let c = command_of_attitude(&rates, &st, -50.0, (-0.2, 0.3));
        assert_eq!(c.lateral, Lateral::TurnRate { rps: 0.2 });
        assert_eq!(c.vertical, Vertical::ClimbAngle { rad: 0.3 });
        let mut o = Offboard::new(1.0);
        o.on_attitude(1_000_000, rates, &st);
        assert!(o.active());
        assert!(o.expire(2_000_001));
    }
}
