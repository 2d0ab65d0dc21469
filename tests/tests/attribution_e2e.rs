//! Attribution end to end: the scenes of `tests/scenes/attribution/`, each with
//! its answer known by construction, flown in lockstep by the test flight
//! software that only follows the mission (straight along the track), judged as
//! every run is (`runner::record::judge`). Labels and the consistency of the
//! numbers are asserted, never timings.

use skybench::scene::load_file;
use skybench_harness::runner::record::judge;
use skybench_harness::runner::{RunConfig, run};
use skybench_harness::score::attribution::Attribution;
use skybench_harness::score::{Cause, Verdict};

use crate::support::{repo, test_fsw};

/// Flies `tests/scenes/attribution/NAME.toml` with the mission-following test FSW.
fn fly(name: &str) -> Verdict {
    let path = repo().join(format!("tests/scenes/attribution/{name}.toml"));
    let scene = load_file(&path).expect("scene loads");
    let cfg = RunConfig {
        fsw: Some(test_fsw("--mode follow-mission")),
        scene_path: Some(path),
        ..RunConfig::default()
    };
    let out = run(&scene, &cfg).expect("run");
    let v = judge(&scene, &out).expect("judged").verdict;
    assert!(v.attribution_error.is_none(), "{v}");
    v
}

fn attributed<'a>(v: &'a Verdict, criterion: &str) -> &'a Attribution {
    let c = v.criterion(criterion).expect("criterion");
    assert!(!c.passed, "{criterion} should fail: {v}");
    c.attribution.as_ref().expect("attributed")
}

#[test]
fn a_pole_beside_the_track_is_sensor_limited() {
    let v = fly("pole-beside");
    let a = attributed(&v, "min_safety_time");
    assert_eq!(
        (a.cause, a.obstacle.as_str()),
        (Cause::SensorLimited, "pole"),
        "{a}"
    );
    assert!(a.first_detectable.is_none(), "{a}");
}

#[test]
fn a_bright_tower_flown_into_is_the_flight_softwares() {
    let v = fly("tower-ahead");
    let a = attributed(&v, "no_collision");
    assert_eq!(
        (a.cause, a.obstacle.as_str()),
        (Cause::FlightSoftware, "tower"),
        "{a}"
    );
    let d = a.first_detectable.as_ref().expect("detectable");
    assert!(d.t_s < 0.5 && (d.range_m - 297.0).abs() < 5.0, "{a}");
    let l = a.latest_feasible.as_ref().expect("feasible");
    assert!(
        d.t_s + a.reaction_allowance_s < l.t_s && l.t_s < a.failure_t_s,
        "{a}"
    );
    // The route failures follow the collision's label.
    assert_eq!(attributed(&v, "all_waypoints").cause, Cause::FlightSoftware);
}

#[test]
fn a_dark_wall_at_speed_is_sensor_limited_by_the_numbers() {
    let v = fly("dark-wall-fast");
    let a = attributed(&v, "no_collision");
    assert_eq!(a.cause, Cause::SensorLimited, "{a}");
    let d = a.first_detectable.as_ref().expect("detectable, late");
    let l = a
        .latest_feasible
        .as_ref()
        .expect("a turn from far enough works");
    assert!(d.t_s > l.t_s - a.reaction_allowance_s, "{a}");
    assert!(d.range_m < 80.0, "{a}");
}
