//! The rules that take `saa fly` beyond its own scenes (issue 15), each on
//! synthetic poses, returns and maps: the crab corridor and design speed.

use skybench_saa::bezier::Vec2;
use skybench_saa::fly::avoid::{
    AvoidConfig, Avoider, Event, Leg, MAX_CRAB_RAD, corridor_offset, crab_allowance_m, design_speed,
};
use skybench_saa::fly::history::Pose;
use skybench_saa::fly::mapper::{Mapper, Mount};

fn leg() -> Leg {
    Leg {
        from: Vec2::new(0.0, 0.0),
        to: Vec2::new(1000.0, 0.0),
        z: -50.0,
    }
}

fn mapper() -> Mapper {
    Mapper::new(
        &[[0.0, 0.0, -50.0], [1000.0, 0.0, -50.0]],
        400.0,
        2.0,
        Mount::default(),
        25.0,
    )
    .expect("map")
}

/// Northbound over the ground at `gs`, heading `yaw` (crab = yaw).
fn crabbed(t: f64, x: f64, gs: f64, yaw: f64) -> Pose {
    Pose {
        t_s: t,
        position: [x, 0.0, -50.0],
        velocity: [gs, 0.0, 0.0],
        attitude: [0.0, 0.0, yaw],
    }
}

#[test]
fn corridor_offset_takes_the_nearest_line_ahead() {
    let here = Vec2::new(0.0, 0.0);
    let north = Vec2::from_heading(0.0);
    let east = Vec2::from_heading(90f64.to_radians());
    // 100 m north-east-ish: 10 m east of the north line, 90 m off the east line.
    let (ahead, lat) = corridor_offset(here, &[east, north], Vec2::new(100.0, 10.0));
    assert!((ahead - 100.0).abs() < 1e-9 && (lat - 10.0).abs() < 1e-9);
    // Behind the north line but ahead on the east line: the east line wins.
    let (ahead, lat) = corridor_offset(here, &[north, east], Vec2::new(-5.0, 50.0));
    // (5 m south of the east line: its right side.)
    assert!(
        (ahead - 50.0).abs() < 1e-9 && (lat - 5.0).abs() < 1e-9,
        "{ahead} {lat}"
    );
}

#[test]
fn crab_allowance_grows_with_range_and_is_capped() {
    let crab = 23f64.to_radians();
    let a = crab_allowance_m(crab, 0.0, 300.0);
    assert!((a - 300.0 * crab.tan()).abs() < 1e-9, "{a}");
    // Either side, and wrapped across ±π.
    assert!((crab_allowance_m(-crab, 0.0, 300.0) - a).abs() < 1e-9);
    assert!((crab_allowance_m(3.0, 3.0 - crab + std::f64::consts::TAU, 300.0) - a).abs() < 1e-6);
    // A beam 60° off the velocity is no crab: capped at 30°.
    let capped = crab_allowance_m(60f64.to_radians(), 0.0, 100.0);
    assert!((capped - 100.0 * MAX_CRAB_RAD.tan()).abs() < 1e-9);
    assert_eq!(crab_allowance_m(0.0, 0.0, 300.0), 0.0);
}

#[test]
fn a_wall_met_by_a_crabbed_beam_turns_from_far_away() {
    // 6 m/s crosswind at V = 15.28: crab asin(6/15.28) = 23.1°, ground speed
    // sqrt(V² − w²) = 14.05 m/s. The beam meets a wall 250 m out, 98 m beside
    // the track: outside the 45 m corridor of the track, inside the crab's.
    let crab = (6.0f64 / 15.28).asin();
    let p = crabbed(10.0, 100.0, 14.05, crab);
    let mut m = mapper();
    let (pt, marked) = m.add_return(&p, 250.0);
    assert!(marked);
    assert!(pt[1] > 90.0, "the point lies beside the track: {pt:?}");
    let mut av = Avoider::new(AvoidConfig::default());
    let ev = av.on_return(&p, pt, 250.0, &leg(), &m);
    assert!(ev.iter().any(|e| matches!(e, Event::Turn { .. })), "{ev:?}");
    // Without crab (beam along the track) the same point is not on the path.
    let calm = crabbed(10.0, 100.0, 15.28, 0.0);
    let mut av = Avoider::new(AvoidConfig::default());
    assert!(av.on_return(&calm, pt, 250.0, &leg(), &m).is_empty());
}

#[test]
fn design_speed_is_airspeed_plus_wind() {
    let va = 15.28;
    let crab = (6.0f64 / va).asin();
    let gs = va * crab.cos();
    let p = crabbed(0.0, 0.0, gs, crab);
    // A 6 m/s crosswind: turned downwind the aircraft flies at 21.28 m/s.
    let v = design_speed(&p, va);
    assert!((v - (va + 6.0)).abs() < 1e-6, "{v}");
    // Calm air: the airspeed, i.e. the ground speed.
    assert!((design_speed(&crabbed(0.0, 0.0, va, 0.0), va) - va).abs() < 1e-9);
    // Faster than configured: never below the ground speed.
    assert!(design_speed(&crabbed(0.0, 0.0, 20.0, 0.0), va) >= 20.0);
}
