//! Attribution against flights whose answer is known by construction: straight
//! and level flights (what a flight software that only flies the mission does)
//! past a pole beside the track (never in the beam: sensor-limited), into a
//! bright tower dead ahead (detectable at ≈ 300 m, avoidable: the flight
//! software's) and into a dark wall at 20 m/s (detectable only inside the room a
//! turn needs: sensor-limited, and the numbers show it). Labels and the
//! consistency of the numbers are asserted, never timings.

use crate::score_support::{obstacle, scene, straight};
use skybench::scene::*;
use skybench_harness::score::attribution::Attribution;
use skybench_harness::score::{Cause, RunFacts, Scorer, Verdict, judge};

/// Straight north along y = 0 at `speed` from x = 0, 50 Hz for `secs`; scored and judged.
fn fly_straight(s: &Scene, speed: f64, secs: f64) -> Verdict {
    let samples = straight(
        Vec3::new(0.0, 0.0, -50.0),
        0.0,
        speed,
        20_000,
        (secs * 50.0) as usize + 1,
    );
    let scorer = Scorer::new(s).expect("scorer");
    let scored = scorer.score(&samples, &RunFacts::default()).expect("score");
    judge(s, &scorer, &samples, &scored)
}

fn attributed_block(v: &Verdict) -> &Attribution {
    let a = attribution(v, "no_collision");
    assert_eq!(a.obstacle, "block", "{a}");
    a
}

fn attribution<'a>(v: &'a Verdict, criterion: &str) -> &'a Attribution {
    let c = v.criterion(criterion).expect("criterion");
    assert!(!c.passed, "{criterion} should fail: {v}");
    c.attribution.as_ref().expect("attributed")
}

#[test]
fn a_pole_beside_the_track_is_never_detectable_so_sensor_limited() {
    let pole = obstacle(
        "pole",
        ObstacleShape::Cylinder {
            radius_m: 0.15,
            half_height_m: 40.0,
        },
        Vec3::new(200.0, 2.0, -50.0),
    );
    let s = scene(vec![pole], 1.0);
    let v = fly_straight(&s, 15.0, 20.0);
    // 2 − 0.15 − 1 = 0.85 m abeam: the safety zone is lost, the hull never touches.
    assert!(v.criterion("no_collision").expect("c").passed);
    let a = attribution(&v, "min_safety_time");
    assert_eq!(a.cause, Cause::SensorLimited, "{a}");
    assert_eq!(a.obstacle, "pole");
    assert!(a.first_detectable.is_none(), "{a}");
    assert_eq!(v.detectability.len(), 1);
    assert!(v.detectability[0].first.is_none());
    assert_eq!(v.cause_short(), "sensor");
}

#[test]
fn a_bright_tower_dead_ahead_is_the_flight_softwares() {
    let mut tower = obstacle(
        "tower",
        ObstacleShape::Cylinder {
            radius_m: 3.0,
            half_height_m: 60.0,
        },
        Vec3::new(300.0, 0.0, -50.0),
    );
    tower.reflectivity = 0.9;
    let s = scene(vec![tower], 1.0);
    let v = fly_straight(&s, 15.0, 25.0);
    let a = attribution(&v, "no_collision");
    assert_eq!(a.cause, Cause::FlightSoftware, "{a}");
    let d = a.first_detectable.as_ref().expect("detectable");
    // In the beam from the first shot, 297 m out, and all the way in.
    assert_eq!(d.t_s, 0.0);
    assert!((d.range_m - 297.0).abs() < 1.0, "{a}");
    assert!(
        d.shots_in_a_row > 150 && d.shots_in_a_row == d.shots_total,
        "{a}"
    );
    // The zone (2 s = 30 m) is lost 297 − 1 − 30 m out, at ≈ 17.7 s.
    assert!((a.failure_t_s - 266.0 / 15.0).abs() < 0.05, "{a}");
    let l = a.latest_feasible.as_ref().expect("feasible");
    assert!(
        l.t_s < a.failure_t_s && l.t_s > d.t_s + a.reaction_allowance_s,
        "{a}"
    );
    assert!(l.manoeuvre.starts_with("turn"), "{a}");
    // The safety-time criterion is put down to the same obstacle and numbers.
    let b = attribution(&v, "min_safety_time");
    assert_eq!(
        (b.cause, b.obstacle.as_str()),
        (Cause::FlightSoftware, "tower")
    );
    assert_eq!(b.latest_feasible, a.latest_feasible);
    assert_eq!(v.cause_short(), "fsw");
    // The printed verdict carries the cause line.
    let text = v.to_string();
    assert!(
        text.contains("cause: flight software (`tower`: first detectable at t = 0.00 s"),
        "{text}"
    );
}

#[test]
fn a_dark_wall_at_speed_is_detectable_too_late_to_turn() {
    let mut wall = obstacle(
        "dark-wall",
        ObstacleShape::Box {
            half_extents_m: Vec3::new(1.0, 500.0, 100.0),
        },
        Vec3::new(400.0, 0.0, -50.0),
    );
    wall.reflectivity = 0.02;
    let s = scene(vec![wall], 1.0);
    let v = fly_straight(&s, 20.0, 22.0);
    let a = attribution(&v, "no_collision");
    assert_eq!(a.cause, Cause::SensorLimited, "{a}");
    let d = a.first_detectable.as_ref().expect("detectable, late");
    // ρ = 0.02 against the reference 0.9 at 360 m: the P ≥ ½ range is ≈ 60 m.
    assert!(d.range_m > 40.0 && d.range_m < 80.0, "{a}");
    let l = a
        .latest_feasible
        .as_ref()
        .expect("a reversal works from far enough");
    // A turn at 18 °/s and 20 m/s needs its radius 63.7 m plus the 40 m zone:
    // the latest start is over 100 m out, before the wall could be seen.
    let room_m = 399.0 - 20.0 * l.t_s;
    assert!(room_m > 100.0, "{a}");
    assert!(d.t_s > l.t_s - a.reaction_allowance_s, "{a}");
    assert!(a.reason.contains("after the latest feasible start"), "{a}");
}

#[test]
fn a_passing_flight_is_not_attributed() {
    let tower = obstacle(
        "far-tower",
        ObstacleShape::Cylinder {
            radius_m: 3.0,
            half_height_m: 60.0,
        },
        Vec3::new(300.0, 200.0, -50.0),
    );
    let s = scene(vec![tower], 1.0);
    let v = fly_straight(&s, 15.0, 25.0);
    assert!(v.passed, "{v}");
    // A passing run costs nothing: no table, no labels.
    assert!(v.criteria.iter().all(|c| c.attribution.is_none()));
    assert!(v.detectability.is_empty());
    assert_eq!(v.cause_short(), "");
}

#[test]
fn an_attributed_verdict_survives_json() {
    let pole = obstacle(
        "pole",
        ObstacleShape::Cylinder {
            radius_m: 0.15,
            half_height_m: 40.0,
        },
        Vec3::new(200.0, 2.0, -50.0),
    );
    let v = fly_straight(&scene(vec![pole], 1.0), 15.0, 20.0);
    let text = serde_json::to_string(&v).expect("json");
    assert!(text.contains("\"cause\":\"sensor_limited\""), "{text}");
    let back: Verdict = serde_json::from_str(&text).expect("parse");
    let (a, b) = (
        attribution(&v, "min_safety_time"),
        attribution(&back, "min_safety_time"),
    );
    assert_eq!((a.cause, &a.obstacle), (b.cause, &b.obstacle));
    // A verdict written before the attribution (no such fields) still reads.
    let old = r#"{"passed":true,"outcome":"passed","criteria":[{"name":"fsw_ran","passed":true,
        "value":null,"threshold":null,"comparison":"<=","unit":"","detail":"run ended"}]}"#;
    let old: Verdict = serde_json::from_str(old).expect("old verdict");
    assert!(old.detectability.is_empty() && old.criteria[0].attribution.is_none());
}

#[test]
fn an_obstacle_behind_a_nearer_one_is_not_detectable_through_it() {
    let mut block = obstacle(
        "block",
        ObstacleShape::Box {
            half_extents_m: Vec3::new(1.0, 10.0, 20.0),
        },
        Vec3::new(200.0, 0.0, -50.0),
    );
    block.reflectivity = 0.9;
    let mut tower = obstacle(
        "tower",
        ObstacleShape::Cylinder {
            radius_m: 3.0,
            half_height_m: 60.0,
        },
        Vec3::new(300.0, 0.0, -50.0),
    );
    tower.reflectivity = 0.9;
    let s = scene(vec![block, tower], 1.0);
    // Straight into the block (contact at ≈ 13.2 s): the tower stays behind it.
    let v = fly_straight(&s, 15.0, 20.0);
    let a = attributed_block(&v);
    assert_eq!(a.cause, Cause::FlightSoftware, "{a}");
    let d = &v.detectability;
    let block = d[0].first.as_ref().expect("the block is in the beam");
    assert_eq!(block.t_s, 0.0);
    assert!((block.range_m - 199.0).abs() < 1.0, "{block:?}");
    assert_eq!(block.shots_in_a_row, block.shots_total);
    assert!(
        d[1].first.is_none(),
        "the tower hides behind the block: {:?}",
        d[1]
    );
}

#[test]
fn a_later_collision_is_judged_from_its_own_episode_not_an_earlier_graze() {
    // A pole 2 m beside the track at 100 m (never detectable, the zone lost
    // abeam at ≈ 5 s), then a tower of ρ = 0.3 dead ahead at 600 m, detectable
    // from ≈ 230 m (≈ 24.5 s) and flown into at ≈ 39.6 s.
    let pole = obstacle(
        "pole",
        ObstacleShape::Cylinder {
            radius_m: 0.15,
            half_height_m: 40.0,
        },
        Vec3::new(100.0, 2.0, -50.0),
    );
    let mut tower = obstacle(
        "tower",
        ObstacleShape::Cylinder {
            radius_m: 3.0,
            half_height_m: 60.0,
        },
        Vec3::new(600.0, 0.0, -50.0),
    );
    tower.reflectivity = 0.3;
    let s = scene(vec![pole, tower], 1.0);
    let v = fly_straight(&s, 15.0, 45.0);
    let a = attribution(&v, "no_collision");
    assert_eq!(a.obstacle, "tower", "{a}");
    // The tower's zone (30 m) is lost 597 − 1 − 30 m out, not at the pole.
    assert!((a.failure_t_s - 566.0 / 15.0).abs() < 0.05, "{a}");
    let d = a.first_detectable.as_ref().expect("detectable");
    let l = a.latest_feasible.as_ref().expect("feasible");
    assert!(
        d.t_s > 15.0 && d.t_s + a.reaction_allowance_s < l.t_s,
        "{a}"
    );
    assert_eq!(a.cause, Cause::FlightSoftware, "{a}");
}

#[test]
fn a_mover_crossing_into_the_track_is_seen_only_when_it_is_on_it() {
    // A 1.5 m sphere drifting west at 2 m/s along x = 300 from y = 40: it
    // reaches the beam (y = 1.5) at 19.25 s, ≈ 10 m ahead of the aircraft, and
    // the hull meets it at ≈ 19.8 s. A fixed forward beam cannot see a crosser
    // before it is on the track: sensor-limited.
    let mut mover = obstacle(
        "crosser",
        ObstacleShape::Sphere { radius_m: 1.5 },
        Vec3::new(300.0, 40.0, -50.0),
    );
    mover.motion = Some(Motion {
        waypoints: vec![
            Vec3::new(300.0, 40.0, -50.0),
            Vec3::new(300.0, -200.0, -50.0),
        ],
        speed_mps: 2.0,
        looping: false,
    });
    let s = scene(vec![mover], 1.0);
    let v = fly_straight(&s, 15.0, 25.0);
    let a = attribution(&v, "no_collision");
    assert_eq!(a.obstacle, "crosser", "{a}");
    let d = a.first_detectable.as_ref().expect("seen on the track");
    assert!((d.t_s - 19.25).abs() < 0.2 && d.range_m < 20.0, "{a}");
    assert_eq!(a.cause, Cause::SensorLimited, "{a}");
}
