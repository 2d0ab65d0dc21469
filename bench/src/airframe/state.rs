//! The aircraft's kinematic state (position, heading, climb angle, turn rate,
//! airspeed and what follows from them), on its own so that the flight commands
//! that read it and the kinematics that integrate it do not import each other.

use nalgebra::UnitQuaternion;

use crate::frames;
use crate::scene::Vec3;

/// Kinematic state of the aircraft (NED world frame, SI units, radians).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct AirframeState {
    /// Simulated time since start, seconds.
    pub t_s: f64,
    /// Position, NED metres.
    pub position: Vec3,
    /// Air-relative heading ψ (χ of eq. 1 in still air), radians from north in (−π, π].
    pub heading_rad: f64,
    /// Flight-path angle γ relative to the air mass, radians (positive up).
    pub climb_rad: f64,
    /// Current turn rate dψ/dt after the lag, rad/s (positive = right).
    pub turn_rate_rps: f64,
    /// Airspeed V, m/s.
    pub airspeed_mps: f64,
    /// Velocity over ground (air velocity + wind), NED m/s.
    pub ground_velocity: Vec3,
    /// Coordinated-turn bank angle atan(V·ω/g), radians (positive = right wing down).
    pub bank_rad: f64,
}

impl AirframeState {
    /// Attitude: rotation body FRD → world NED from heading, climb angle and bank.
    pub fn attitude(&self) -> UnitQuaternion<f64> {
        frames::body_to_world(self.heading_rad, self.climb_rad, self.bank_rad)
    }

    /// Ground track χ_g = atan2(v_E, v_N), radians; the heading when not moving over ground.
    pub fn course_rad(&self) -> f64 {
        let v = &self.ground_velocity;
        if v.x.hypot(v.y) < 1e-9 {
            self.heading_rad
        } else {
            v.y.atan2(v.x)
        }
    }

    /// Horizontal ground speed, m/s.
    pub fn ground_speed(&self) -> f64 {
        self.ground_velocity.x.hypot(self.ground_velocity.y)
    }

    /// Velocity relative to the air mass, eq. (1) without wind, NED m/s.
    pub fn air_velocity(&self) -> Vec3 {
        frames::direction(self.heading_rad, self.climb_rad) * self.airspeed_mps
    }
}
