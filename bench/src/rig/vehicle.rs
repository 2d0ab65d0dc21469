//! The airframe as the vehicle link sees it: telemetry from the airframe
//! state, the scene's mission as MAVLink items and uploaded items back.

use crate::airframe::AirframeState;
use crate::frames::{Geodetic, geodetic_to_ned, ned_to_geodetic};
use crate::link::{MissionFrame, MissionItem, VehicleTelemetry};
use crate::scene::{GeoOrigin, Mission, Vec3, Waypoint};
use crate::time::SimTimeUs;

/// Acceptance radius given to uploaded items that carry none, metres.
const DEFAULT_ACCEPTANCE_M: f64 = 10.0;

/// Telemetry of `s` at sim time `t_us` (ms resolution on the wire).
pub fn telemetry(origin: &GeoOrigin, t_us: SimTimeUs, s: &AirframeState) -> VehicleTelemetry {
    let geo = ned_to_geodetic(origin, &s.position);
    let v = s.ground_velocity;
    VehicleTelemetry {
        time_boot_ms: u32::try_from(t_us / 1000).unwrap_or(u32::MAX),
        position_ned: [s.position.x, s.position.y, s.position.z],
        velocity_ned: [v.x, v.y, v.z],
        roll_rad: s.bank_rad,
        pitch_rad: s.climb_rad,
        yaw_rad: s.heading_rad,
        rollspeed: 0.0,
        pitchspeed: 0.0,
        yawspeed: s.turn_rate_rps,
        airspeed_mps: s.airspeed_mps,
        groundspeed_mps: v.x.hypot(v.y),
        climb_mps: -v.z,
        heading_deg: s.heading_rad.to_degrees().rem_euclid(360.0),
        lat_deg: geo.lat_rad.to_degrees(),
        lon_deg: geo.lon_rad.to_degrees(),
        alt_msl_m: geo.alt_m,
        // Home is the scene origin.
        rel_alt_m: -s.position.z,
        time_unix_usec: 0,
    }
}

/// The scene's waypoints as NAV_WAYPOINT items, altitude above home (the
/// origin's altitude, as the telemetry's relative altitude): frame
/// GLOBAL_RELATIVE_ALT_INT, which MAVSDK's Mission plugin requires.
pub fn mission_items(origin: &GeoOrigin, mission: &Mission) -> Vec<MissionItem> {
    mission
        .waypoints
        .iter()
        .enumerate()
        .map(|(i, w)| {
            let g = ned_to_geodetic(origin, &w.position);
            MissionItem::waypoint_relative(
                u16::try_from(i).unwrap_or(u16::MAX),
                g.lat_rad.to_degrees(),
                g.lon_rad.to_degrees(),
                -w.position.z,
                w.acceptance_radius_m,
            )
        })
        .collect()
}

/// Uploaded items back to waypoints: navigation items only (items without
/// coordinates are skipped); relative altitudes are above the origin (home).
pub fn mission_from_items(origin: &GeoOrigin, items: &[MissionItem]) -> Mission {
    let waypoints = items
        .iter()
        .filter(|it| it.frame != MissionFrame::Mission)
        .map(|it| {
            let alt = f64::from(it.z_alt_m);
            let alt_m = match it.frame {
                MissionFrame::GlobalRelativeAlt => origin.alt_m + alt,
                _ => alt,
            };
            let ned = geodetic_to_ned(
                origin,
                &Geodetic {
                    lat_rad: it.lat_deg().to_radians(),
                    lon_rad: it.lon_deg().to_radians(),
                    alt_m,
                },
            );
            let r = f64::from(it.acceptance_radius_m);
            Waypoint {
                position: Vec3::new(ned.x, ned.y, ned.z),
                acceptance_radius_m: if r.is_finite() && r > 0.0 {
                    r
                } else {
                    DEFAULT_ACCEPTANCE_M
                },
            }
        })
        .collect();
    Mission { waypoints }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn mission_round_trips_through_items() {
        let origin = GeoOrigin {
            lat_rad: 52.3f64.to_radians(),
            lon_rad: 10.5f64.to_radians(),
            alt_m: 80.0,
        };
        let m = Mission {
            waypoints: vec![
                Waypoint {
                    position: Vec3::new(650.0, 20.0, -50.0),
                    acceptance_radius_m: 15.0,
                },
                Waypoint {
                    position: Vec3::new(-300.0, 900.0, -70.0),
                    acceptance_radius_m: 5.0,
                },
            ],
        };
        let back = mission_from_items(&origin, &mission_items(&origin, &m));
        assert_eq!(back.waypoints.len(), 2);
        for (a, b) in m.waypoints.iter().zip(&back.waypoints) {
            assert!((a.position - b.position).norm() < 0.05, "{a:?} vs {b:?}");
            assert_eq!(a.acceptance_radius_m, b.acceptance_radius_m);
        }
    }
}
