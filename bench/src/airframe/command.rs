//! Flight commands: what the autopilot (or, later, the FSW over MAVLink) asks
//! the airframe's inner loops to fly during a step.

use crate::scene::Vec3;

use super::guidance;
use super::state::AirframeState;

/// Lateral (horizontal) part of a command.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Lateral {
    /// Fly this turn rate dψ/dt (rad/s, positive = right), limited to the vehicle's maximum.
    TurnRate {
        /// Commanded turn rate, rad/s.
        rps: f64,
    },
    /// Turn toward this air-relative heading ψ (rad from north) with the proportional law.
    Heading {
        /// Target heading, radians.
        rad: f64,
    },
    /// Turn toward this ground course χ (rad from north); the inner loop
    /// corrects for the mean wind (crab angle), so the ground track follows it.
    Course {
        /// Target ground course, radians.
        rad: f64,
    },
}

/// Vertical part of a command.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Vertical {
    /// Hold this altitude (NED z, metres; negative above the origin), climb angle limited.
    Altitude {
        /// Target z, metres (NED, down positive).
        z_m: f64,
    },
    /// Fly this flight-path angle γ (radians, positive up), limited.
    ClimbAngle {
        /// Commanded climb angle, radians.
        rad: f64,
    },
    /// Fly this rate of climb (m/s, positive up), converted to γ = asin(rate / V), limited.
    ClimbRate {
        /// Commanded rate of climb, m/s (up positive; MAVLink's vz is its negative).
        up_mps: f64,
    },
}

/// One command to the airframe: lateral, vertical and an optional airspeed target.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct FlightCommand {
    /// Lateral channel.
    pub lateral: Lateral,
    /// Vertical channel.
    pub vertical: Vertical,
    /// Airspeed target, m/s (clamped to the vehicle's range); `None` keeps the current airspeed.
    pub airspeed_mps: Option<f64>,
}

impl FlightCommand {
    /// Level flight at the current airspeed with this turn rate.
    pub fn turn_rate(rps: f64) -> Self {
        Self {
            lateral: Lateral::TurnRate { rps },
            vertical: Vertical::ClimbAngle { rad: 0.0 },
            airspeed_mps: None,
        }
    }

    /// Straight and level flight (zero turn rate, zero climb angle).
    pub fn straight() -> Self {
        Self::turn_rate(0.0)
    }

    /// Fly a ground course at a fixed altitude.
    pub fn course_at(course_rad: f64, z_m: f64) -> Self {
        Self {
            lateral: Lateral::Course { rad: course_rad },
            vertical: Vertical::Altitude { z_m },
            airspeed_mps: None,
        }
    }

    /// Map a NED velocity setpoint (MAVLink SET_POSITION_TARGET_LOCAL_NED with
    /// velocity): course from the horizontal direction, climb rate from −vz.
    /// A horizontal velocity below 1 mm/s gives no direction: the heading is held.
    pub fn from_velocity_ned(v: &Vec3) -> Self {
        let horizontal = v.x.hypot(v.y);
        let lateral = if horizontal > 1e-3 && horizontal.is_finite() {
            Lateral::Course {
                rad: v.y.atan2(v.x),
            }
        } else {
            Lateral::TurnRate { rps: 0.0 }
        };
        Self {
            lateral,
            vertical: Vertical::ClimbRate { up_mps: -v.z },
            airspeed_mps: None,
        }
    }

    /// Map a position setpoint: fly the ground course from the current position
    /// to `target` and hold its altitude (re-evaluate every tick).
    pub fn toward(target: &Vec3, state: &AirframeState) -> Self {
        let course =
            guidance::course_to(&state.position, target).unwrap_or_else(|| state.course_rad());
        Self::course_at(course, target.z)
    }

    /// The same command with an airspeed target.
    pub fn with_airspeed(mut self, airspeed_mps: f64) -> Self {
        self.airspeed_mps = Some(airspeed_mps);
        self
    }
}
