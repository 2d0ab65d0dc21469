//! The autopilot: FIG. 5 manoeuvre, a 4-waypoint mission, acceptance, override.

use std::f64::consts::PI;

use skybench::airframe::{
    Airframe, Autopilot, AutopilotError, AutopilotEvent, FlightCommand, advance,
};
use skybench::airframe::{leg_geometry, wrap_pi};
use skybench::scene::{Hull, Manoeuvre, Mission, Vec3, Vehicle, Waypoint, Wind};

const V_P200: f64 = 55.0 / 3.6;

fn vehicle(position: Vec3, lag_s: f64) -> Vehicle {
    Vehicle {
        position,
        heading_rad: 0.0,
        airspeed_mps: V_P200,
        airspeed_range_mps: (10.0, 25.0),
        max_turn_rate_rps: 18f64.to_radians(),
        climb_angle_limits_rad: (-10f64.to_radians(), 10f64.to_radians()),
        turn_lag_s: lag_s,
        hull: Hull::Sphere { radius_m: 1.0 },
    }
}

fn mission(points: &[(f64, f64, f64)], radius: f64) -> Mission {
    Mission {
        waypoints: points
            .iter()
            .map(|&(x, y, z)| Waypoint {
                position: Vec3::new(x, y, z),
                acceptance_radius_m: radius,
            })
            .collect(),
    }
}

#[test]
fn fig5_manoeuvre_is_on_time_for_any_tick() {
    let omega = 18f64.to_radians();
    let r = V_P200 / omega;
    let m = Manoeuvre::SteadyTurn {
        rate_rps: omega,
        start_s: 2.0,
        duration_s: 10.0,
    };
    let v = vehicle(Vec3::new(150.0, 10.0, -5.0), 0.0);
    for dt in [0.01f64, 0.1, 0.3, 0.7, 1.3, 5.0] {
        let mut af = Airframe::new(&v, &Wind::default(), 1);
        let mut ap = Autopilot::new(&Mission::default(), Some(m), &v);
        let mut events = Vec::new();
        while af.state().t_s < 15.0 - 1e-9 {
            let h = dt.min(15.0 - af.state().t_s);
            advance(&mut af, &mut ap, h);
            events.extend(ap.take_events());
        }
        let s = af.state();
        // 2 s north, a half circle to the east, 3 s south.
        let expect = Vec3::new(150.0 + 2.0 * V_P200 - 3.0 * V_P200, 10.0 + 2.0 * r, -5.0);
        assert!(
            (s.position - expect).norm() < 1e-9,
            "dt {dt}: {} vs {expect}",
            s.position
        );
        assert!(
            wrap_pi(s.heading_rad - PI).abs() < 1e-12,
            "dt {dt}: heading south"
        );
        assert!(ap.mission_complete());
        let done = events.iter().find_map(|e| match e {
            AutopilotEvent::MissionComplete { t_s } => Some(*t_s),
            AutopilotEvent::WaypointReached { .. } => None,
        });
        let t_done = done.expect("a MissionComplete event");
        assert!(
            t_done >= 12.0 - 1e-6 && t_done <= 12.0 + dt + 1e-6,
            "dt {dt}: done at {t_done}"
        );
        assert_eq!(ap.current_waypoint(), None);
    }
}

/// Fly until the mission is complete or `t_max`, recording the events and positions.
fn fly_mission(
    af: &mut Airframe,
    ap: &mut Autopilot,
    t_max: f64,
) -> (Vec<AutopilotEvent>, Vec<(f64, Vec3)>) {
    let (mut events, mut track) = (Vec::new(), Vec::new());
    while af.state().t_s < t_max && !ap.mission_complete() {
        advance(af, ap, 0.01);
        events.extend(ap.take_events());
        track.push((af.state().t_s, af.state().position));
    }
    (events, track)
}

fn reached(events: &[AutopilotEvent]) -> Vec<(usize, f64)> {
    events
        .iter()
        .filter_map(|e| match e {
            AutopilotEvent::WaypointReached { index, t_s } => Some((*index, *t_s)),
            AutopilotEvent::MissionComplete { .. } => None,
        })
        .collect()
}

fn square_mission_reaches_all_and_removes_cross_track(wind: Wind) {
    let start = Vec3::new(0.0, 0.0, -50.0);
    let pts = [
        (500.0, 0.0, -50.0),
        (500.0, 500.0, -60.0),
        (0.0, 500.0, -60.0),
        (0.0, 0.0, -50.0),
    ];
    let m = mission(&pts, 10.0);
    let v = vehicle(start, 0.2);
    let mut af = Airframe::new(&v, &wind, 3);
    let mut ap = Autopilot::new(&m, None, &v);
    let (events, track) = fly_mission(&mut af, &mut ap, 600.0);
    let got = reached(&events);
    assert_eq!(
        got.iter().map(|e| e.0).collect::<Vec<_>>(),
        vec![0, 1, 2, 3],
        "all in order"
    );
    assert!(got.windows(2).all(|w| w[0].1 < w[1].1));
    assert!(matches!(
        events.last(),
        Some(AutopilotEvent::MissionComplete { .. })
    ));
    assert!(ap.mission_complete());
    // Leg 1 → 2 (east to west along y = 500... i.e. from (500,500) to (0,500)):
    // after the corner's overshoot (≈ 40 m: turn radius 48.6 m, switch 10 m before the
    // corner), cross-track decays with a ≈ 3 s time constant and is below 1 m from 300 m on.
    let (a, b) = (Vec3::new(500.0, 500.0, -60.0), Vec3::new(0.0, 500.0, -60.0));
    let (t1, t2) = (got[1].1, got[2].1);
    let on_leg: Vec<_> = track.iter().filter(|(t, _)| *t > t1 && *t < t2).collect();
    let peak = on_leg
        .iter()
        .filter_map(|(_, p)| leg_geometry(&a, &b, p))
        .map(|g| g.cross_track_m.abs())
        .fold(0.0, f64::max);
    assert!(
        peak > 5.0,
        "the corner overshoots the new leg ({peak} m) — the test would not see convergence"
    );
    let settled: Vec<f64> = on_leg
        .iter()
        .filter_map(|(_, p)| leg_geometry(&a, &b, p))
        .filter(|g| g.along_track_m > 300.0)
        .map(|g| g.cross_track_m.abs())
        .collect();
    assert!(!settled.is_empty());
    let worst = settled.iter().cloned().fold(0.0, f64::max);
    assert!(
        worst < 1.0,
        "cross-track after settling {worst} m (peak {peak} m)"
    );
    // Altitude held on the leg.
    let z = af.state().position.z;
    assert!(
        on_leg.last().is_some_and(|(_, p)| (p.z + 60.0).abs() < 0.5),
        "z {z}"
    );
}

#[test]
fn square_mission_in_still_air() {
    square_mission_reaches_all_and_removes_cross_track(Wind::default());
}

#[test]
fn square_mission_in_a_crosswind() {
    square_mission_reaches_all_and_removes_cross_track(Wind {
        mean: Vec3::new(3.0, -4.0, 0.0),
        gust_sigma_mps: 0.0,
        gust_tau_s: 2.0,
    });
}

#[test]
fn a_waypoint_inside_the_turn_circle_is_passed_not_orbited() {
    // 30 m to the right of a north-bound aircraft whose turn radius is 48.6 m:
    // it cannot get within 2 m, but it crosses the waypoint's plane.
    let v = vehicle(Vec3::new(0.0, 0.0, -50.0), 0.0);
    let m = mission(&[(0.0, 30.0, -50.0), (400.0, 30.0, -50.0)], 2.0);
    let mut af = Airframe::new(&v, &Wind::default(), 1);
    let mut ap = Autopilot::new(&m, None, &v);
    let (events, _) = fly_mission(&mut af, &mut ap, 120.0);
    let got = reached(&events);
    assert_eq!(got.len(), 2, "{got:?}");
    assert!(
        got[0].1 < 15.0,
        "reached by passing the plane, at {}",
        got[0].1
    );
}

#[test]
fn set_current_skips_and_rejects_bad_indices() {
    let v = vehicle(Vec3::new(0.0, 0.0, -50.0), 0.0);
    let m = mission(
        &[
            (300.0, 0.0, -50.0),
            (300.0, 300.0, -50.0),
            (600.0, 300.0, -50.0),
        ],
        10.0,
    );
    let mut ap = Autopilot::new(&m, None, &v);
    assert_eq!(ap.current_waypoint(), Some(0));
    assert_eq!(
        ap.set_current(3),
        Err(AutopilotError::NoSuchWaypoint { index: 3, count: 3 })
    );
    assert!(
        ap.set_current(3)
            .is_err_and(|e| e.to_string().contains("set_current(3)"))
    );
    ap.set_current(2).expect("index 2 exists");
    let mut af = Airframe::new(&v, &Wind::default(), 1);
    let (events, _) = fly_mission(&mut af, &mut ap, 200.0);
    assert_eq!(
        reached(&events).iter().map(|e| e.0).collect::<Vec<_>>(),
        vec![2]
    );
}

#[test]
fn override_then_resume_flies_to_the_current_waypoint() {
    let v = vehicle(Vec3::new(0.0, 0.0, -50.0), 0.2);
    let m = mission(&[(400.0, 0.0, -50.0)], 10.0);
    let mut af = Airframe::new(&v, &Wind::default(), 1);
    let mut ap = Autopilot::new(&m, None, &v);
    let avoid = FlightCommand::turn_rate(-9f64.to_radians());
    ap.set_override(avoid);
    assert!(ap.is_overridden());
    for _ in 0..1000 {
        assert_eq!(ap.command(af.state()), avoid);
        let cmd = ap.command(af.state());
        af.step(&cmd, 0.01);
    }
    assert!(
        ap.take_events().is_empty(),
        "no waypoint reached while avoiding"
    );
    ap.resume();
    assert!(!ap.is_overridden());
    let (events, _) = fly_mission(&mut af, &mut ap, 200.0);
    let got = reached(&events);
    assert_eq!(got.len(), 1);
    assert!(
        (af.state().position - Vec3::new(400.0, 0.0, -50.0))
            .xy()
            .norm()
            < 10.0 + 1e-6
    );
}

#[test]
fn after_the_last_waypoint_the_course_and_altitude_are_held() {
    let v = vehicle(Vec3::new(0.0, 0.0, -50.0), 0.0);
    let m = mission(&[(200.0, 200.0, -70.0)], 10.0);
    let mut af = Airframe::new(&v, &Wind::default(), 1);
    let mut ap = Autopilot::new(&m, None, &v);
    fly_mission(&mut af, &mut ap, 200.0);
    assert!(ap.mission_complete());
    for _ in 0..3000 {
        advance(&mut af, &mut ap, 0.01);
    }
    let s = af.state();
    assert!(
        wrap_pi(s.course_rad() - PI / 4.0).abs() < 1e-3,
        "course {}",
        s.course_rad().to_degrees()
    );
    assert!((s.position.z + 70.0).abs() < 0.01);
    assert!(
        ap.take_events()
            .iter()
            .filter(|e| matches!(e, AutopilotEvent::MissionComplete { .. }))
            .count()
            <= 1
    );
}

#[test]
fn an_empty_mission_holds_course_and_completes() {
    let v = vehicle(Vec3::new(0.0, 0.0, -50.0), 0.0);
    let mut af = Airframe::new(&v, &Wind::default(), 1);
    let mut ap = Autopilot::new(&Mission::default(), None, &v);
    advance(&mut af, &mut ap, 1.0);
    assert!(ap.mission_complete());
    assert_eq!(ap.take_events().len(), 1);
    assert!((af.state().position - Vec3::new(V_P200, 0.0, -50.0)).norm() < 1e-6);
}

#[test]
fn velocity_setpoints_map_to_course_and_climb() {
    let cmd = FlightCommand::from_velocity_ned(&Vec3::new(0.0, 10.0, -1.0));
    let v = vehicle(Vec3::new(0.0, 0.0, -50.0), 0.0);
    let mut af = Airframe::new(&v, &Wind::default(), 1);
    for _ in 0..2000 {
        af.step(&cmd, 0.01);
    }
    let s = af.state();
    assert!(wrap_pi(s.course_rad() - PI / 2.0).abs() < 1e-6);
    assert!(
        (s.ground_velocity.z + 1.0).abs() < 1e-9,
        "climbing at 1 m/s"
    );
}
