//! The vehicle's parameters on the rig side: their values at start from the
//! scene (the vehicle's limits, the mission's acceptance radius, the offboard
//! timeout), the GNSS accuracy the scene's GNSS fault implies, and what a
//! parameter the flight software changed does to the flight.

use crate::airframe::{Airframe, STANDARD_GRAVITY};
use crate::link::{GnssAccuracy, ParamChange, VehicleParam, VehicleParams};
use crate::scene::Scene;

use super::Rig;

/// Acceptance radius when the mission has no waypoint to take it from, m (PX4's `NAV_ACC_RAD`).
const DEFAULT_ACCEPTANCE_M: f64 = 10.0;

/// A climb or sink rate is at most this fraction of the airspeed (the climb angle stays below 90°).
const MAX_CLIMB_FRACTION: f64 = 0.99;

/// The parameters of `scene`'s vehicle, with the rig's offboard timeout. The
/// roll limit and climb/sink rates are the scene's turn-rate and climb-angle
/// limits expressed at its cruise airspeed (coordinated turn: ω = g·tan φ / V).
pub fn vehicle_params(
    scene: &Scene,
    offboard_timeout_s: f64,
    autopilot: crate::link::Autopilot,
) -> VehicleParams {
    let v = &scene.vehicle;
    let cruise = v.airspeed_mps;
    let (gmin, gmax) = v.climb_angle_limits_rad;
    VehicleParams {
        offboard_loss_timeout_s: offboard_timeout_s,
        acceptance_radius_m: scene
            .mission
            .waypoints
            .first()
            .map_or(DEFAULT_ACCEPTANCE_M, |w| w.acceptance_radius_m),
        cruise_airspeed_mps: cruise,
        min_airspeed_mps: v.airspeed_range_mps.0,
        max_airspeed_mps: v.airspeed_range_mps.1,
        roll_limit_deg: (v.max_turn_rate_rps * cruise / STANDARD_GRAVITY)
            .atan()
            .to_degrees(),
        max_climb_mps: cruise * gmax.sin(),
        max_sink_mps: -cruise * gmin.sin(),
        // The autopilots' own defaults: PX4 NAV_LOITER_RAD 80 m, RTL_RETURN_ALT 60 m;
        // ArduPlane WP_LOITER_RAD 60 m, RTL_ALTITUDE 100 m.
        ..match autopilot {
            crate::link::Autopilot::ArduPilot => VehicleParams {
                loiter_radius_m: 60.0,
                rtl_altitude_m: 100.0,
                ..VehicleParams::default()
            },
            _ => VehicleParams::default(),
        }
    }
}

/// The fix quality a scene's GNSS fault leaves: the default fix, worsened by
/// the fault's noise (σ per axis: √2·σ horizontally) and bias.
pub fn gnss_accuracy(scene: &Scene) -> GnssAccuracy {
    let g = &scene.faults.gnss;
    let base = GnssAccuracy::default();
    let sigma = if g.sigma_m.is_finite() {
        g.sigma_m.abs()
    } else {
        0.0
    };
    GnssAccuracy {
        eph_m: base.eph_m.hypot(sigma * std::f64::consts::SQRT_2) + g.bias_m.x.hypot(g.bias_m.y),
        epv_m: base.epv_m.hypot(sigma) + g.bias_m.z.abs(),
    }
}

/// The turn-rate limit a roll limit gives at the cruise airspeed, rad/s.
pub fn turn_rate_limit_rps(p: &VehicleParams) -> f64 {
    STANDARD_GRAVITY * p.roll_limit_deg.to_radians().tan() / p.cruise_airspeed_mps
}

/// The climb-angle limits (min, max) the sink and climb rates give at the cruise airspeed, rad.
pub fn climb_angle_limits_rad(p: &VehicleParams) -> (f64, f64) {
    let angle = |rate: f64| {
        (rate / p.cruise_airspeed_mps)
            .clamp(0.0, MAX_CLIMB_FRACTION)
            .asin()
    };
    (-angle(p.max_sink_mps), angle(p.max_climb_mps))
}

/// Applies the airspeed, turn and climb parameters to the airframe (the limits
/// derived from the roll limit and the rates depend on the cruise airspeed too).
fn apply_limits(airframe: &mut Airframe, p: &VehicleParams) {
    airframe.set_airspeed_range_mps(p.min_airspeed_mps, p.max_airspeed_mps);
    airframe.set_max_turn_rate_rps(turn_rate_limit_rps(p));
    let (lo, hi) = climb_angle_limits_rad(p);
    airframe.set_climb_angle_limits_rad(lo, hi);
}

impl Rig {
    /// The vehicle's parameters as the link holds them (`None` without a link).
    /// The loiter radius and return altitude are read from here by the
    /// autopilot's loiter and RTL.
    pub fn vehicle_params(&self) -> Option<&VehicleParams> {
        self.link.as_ref().map(|l| l.params())
    }

    /// A parameter the flight software changed: the offboard timeout, the
    /// acceptance radius and the airframe's limits take it at once.
    pub(super) fn apply_param(&mut self, change: ParamChange) {
        tracing::info!(param = ?change.param, value = change.value, "vehicle parameter set");
        let Some(p) = self.vehicle_params().copied() else {
            return;
        };
        use VehicleParam::*;
        match change.param {
            OffboardLossTimeout => self.offboard.set_timeout_s(p.offboard_loss_timeout_s),
            AcceptanceRadius => self
                .sim
                .autopilot_mut()
                .set_acceptance_radius_m(p.acceptance_radius_m),
            CruiseAirspeed => {
                self.sim
                    .airframe_mut()
                    .set_cruise_airspeed_mps(p.cruise_airspeed_mps);
                apply_limits(self.sim.airframe_mut(), &p);
            }
            MinAirspeed | MaxAirspeed | RollLimit | MaxClimbRate | MaxSinkRate => {
                apply_limits(self.sim.airframe_mut(), &p)
            }
            LoiterRadius => self.set_loiter_radius_m(p.loiter_radius_m),
            RtlAltitude => self.set_rtl_altitude_m(p.rtl_altitude_m),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn scene(extra: &str) -> Scene {
        let text = format!(
            "name = \"p\"\nduration_s = 10\n[vehicle]\nposition_m = [0, 0, -50]\n\
             [[mission.waypoints]]\nposition_m = [500, 0, -50]\nacceptance_radius_m = 25\n{extra}"
        );
        crate::scene::load_str(&text, "test", std::path::Path::new(".")).expect("scene")
    }

    #[test]
    fn limits_round_trip_through_the_parameters() {
        let s = scene("");
        let p = vehicle_params(&s, 1.5, crate::link::Autopilot::Px4);
        assert_eq!(p.offboard_loss_timeout_s, 1.5);
        assert_eq!(p.acceptance_radius_m, 25.0);
        assert!((turn_rate_limit_rps(&p) - s.vehicle.max_turn_rate_rps).abs() < 1e-12);
        let (lo, hi) = climb_angle_limits_rad(&p);
        assert!((lo - s.vehicle.climb_angle_limits_rad.0).abs() < 1e-12);
        assert!((hi - s.vehicle.climb_angle_limits_rad.1).abs() < 1e-12);
    }

    #[test]
    fn a_noisy_gnss_fault_is_unhealthy() {
        assert!(gnss_accuracy(&scene("")).healthy());
        let noisy = scene("[faults.gnss]\nsigma_m = 4.0\n");
        let a = gnss_accuracy(&noisy);
        assert!(a.eph_m > 5.0 && !a.healthy(), "{a:?}");
    }
}
