//! Verdicts on crafted scores and on scored flights: criteria, thresholds, waypoint
//! radius, max time, could-not-run, JSON round trip and the human lines.

use crate::score_support::{obstacle, scene, straight};
use skybench::scene::*;
use skybench_harness::score::{
    Outcome, ReachedWaypoint, RunFacts, SafetyTimeAt, Score, Scorer, Verdict,
};

fn waypoint(x: f64, y: f64, r: f64) -> Waypoint {
    Waypoint {
        position: Vec3::new(x, y, -50.0),
        acceptance_radius_m: r,
    }
}

/// A scene with two waypoints north, a tower well off the track, and the flight past them 8 m east.
fn mission_run(expect: Expect) -> (Scene, Score) {
    let tower = obstacle(
        "tower",
        ObstacleShape::Cylinder {
            radius_m: 2.0,
            half_height_m: 40.0,
        },
        Vec3::new(150.0, 60.0, -40.0),
    );
    let mut s = scene(vec![tower], 1.0);
    s.mission.waypoints = vec![waypoint(100.0, 0.0, 5.0), waypoint(300.0, 0.0, 5.0)];
    s.expect = expect;
    // 15 m/s north along y = 8 for 30 s at 50 Hz.
    let samples = straight(Vec3::new(0.0, 8.0, -50.0), 0.0, 15.0, 20_000, 1_501);
    let facts = RunFacts {
        end_reason: "duration".into(),
        waypoints_reached: vec![ReachedWaypoint {
            index: 0,
            t_us: Some(6_500_000),
        }],
        ..RunFacts::default()
    };
    let run = Scorer::new(&s)
        .expect("scorer")
        .score(&samples, &facts)
        .expect("score");
    (s, run.score)
}

#[test]
fn waypoint_radius_decides_reached_and_both_counts_are_reported() {
    let (s, score) = mission_run(Expect::default());
    // 8 m abeam, radius 5 m: missed, closest 8 m; the runner's report is kept beside it.
    assert_eq!(score.waypoints_reached, 0);
    assert_eq!(score.waypoints_reached_runner, 1);
    assert!((score.waypoints[0].min_distance_m.expect("d") - 8.0).abs() < 0.01);
    assert_eq!(score.waypoints[0].runner_t_s, Some(6.5));
    let v = Verdict::judge(&score, &s.expect, s.duration_s);
    let c = v.criterion("all_waypoints").expect("criterion");
    assert!(!c.passed);
    assert_eq!((c.value, c.threshold), (Some(0.0), Some(2.0)));
    assert!(
        c.detail.contains("WP0 (closest 8.0 m, radius 5.0 m)"),
        "{}",
        c.detail
    );
    assert!(!v.criterion("max_time").expect("max time").passed);
    assert_eq!(v.outcome, Outcome::Failed);

    // A 10 m verdict radius: both reached; WP1 (300 m) first within 10 m at y = 8 when x = 294.
    let (s, score) = mission_run(Expect {
        waypoint_radius_m: Some(10.0),
        ..Expect::default()
    });
    assert_eq!(score.waypoints_reached, 2);
    let t = score.time_to_complete_s.expect("complete");
    assert!((t - 294.0 / 15.0).abs() < 0.03, "{t}");
    assert!((score.planned_path_m - 300.0).abs() < 1e-9);
    assert!((score.flown_path_m - 450.0).abs() < 1e-6);
    let v = Verdict::judge(&score, &s.expect, s.duration_s);
    assert!(v.passed, "{v}");
    assert_eq!(v.outcome, Outcome::Passed);

    // Max time 15 s: the mission completes at 19.6 s, so max_time fails with value and threshold.
    let (s, score) = mission_run(Expect {
        waypoint_radius_m: Some(10.0),
        max_time_s: Some(15.0),
        ..Expect::default()
    });
    let v = Verdict::judge(&score, &s.expect, s.duration_s);
    let c = v.criterion("max_time").expect("max time");
    assert!(!c.passed);
    assert_eq!(c.threshold, Some(15.0));
    assert!((c.value.expect("value") - t).abs() < 1e-9);
    assert_eq!(
        v.failed().map(|c| c.name.as_str()).collect::<Vec<_>>(),
        vec!["max_time"]
    );
    let line = c.to_string();
    assert!(
        line.starts_with("FAIL max_time: 19.6") && line.contains(" s (required ≤ 15 s)"),
        "{line}"
    );
    // Default max time is the scene's duration.
    let v = Verdict::judge(
        &score,
        &Expect {
            max_time_s: None,
            ..s.expect.clone()
        },
        10.0,
    );
    assert_eq!(
        v.criterion("max_time").and_then(|c| c.threshold),
        Some(10.0)
    );
}

#[test]
fn crafted_scores_pass_and_fail_each_criterion() {
    let (s, mut score) = mission_run(Expect {
        waypoint_radius_m: Some(10.0),
        ..Expect::default()
    });
    let expect = Expect {
        min_clearance_m: 50.0,
        ..s.expect.clone()
    };
    // The tower is ≥ 49 m away (60 − 8 − 2 − 1): min clearance 49 < 50 fails, the rest passes.
    let v = Verdict::judge(&score, &expect, s.duration_s);
    let c = v.criterion("min_clearance").expect("criterion");
    assert!(
        !c.passed && (c.value.expect("v") - 49.0).abs() < 1e-3,
        "{c}"
    );
    assert_eq!(v.failed().count(), 1);
    // Safety time just under and just over 2 s.
    score.min_safety_time = Some(SafetyTimeAt {
        safety_time_s: 1.99,
        t_us: 1,
        t_s: 1e-6,
        clearance_m: 29.85,
        ground_speed_mps: 15.0,
        obstacle: "tower".into(),
    });
    let v = Verdict::judge(&score, &s.expect, s.duration_s);
    assert!(!v.criterion("min_safety_time").expect("c").passed);
    assert!(v.to_string().starts_with("FAILED: min_safety_time"), "{v}");
    if let Some(m) = score.min_safety_time.as_mut() {
        m.safety_time_s = 2.0;
    }
    assert!(Verdict::judge(&score, &s.expect, s.duration_s).passed);
    // An FSW failure is "could not run", whatever the flight looked like.
    score.fsw_failed = true;
    score.end_reason = "fsw never connected".into();
    let v = Verdict::judge(&score, &s.expect, s.duration_s);
    assert_eq!(v.outcome, Outcome::CouldNotRun);
    assert!(!v.passed);
    assert!(v.to_string().starts_with("COULD NOT RUN"), "{v}");
    assert!(
        v.criterion("fsw_ran")
            .expect("c")
            .detail
            .contains("never connected")
    );
}

#[test]
fn score_and_verdict_round_trip_through_json() {
    let (s, mut score) = mission_run(Expect::default());
    score.sensor = serde_json::json!({ "shots": 300, "detected": 12 });
    score.fsw_exit = Some("exit status: 0".into());
    let v = Verdict::judge(&score, &s.expect, s.duration_s);
    let text = serde_json::to_string(&score).expect("json");
    let back: Score = serde_json::from_str(&text).expect("parse");
    // serde_json parses floats to within an ulp (no `float_roundtrip`): compare with a tolerance.
    let (a, b) = (
        score.min_safety_time.as_ref().expect("t"),
        back.min_safety_time.as_ref().expect("t"),
    );
    assert!((a.safety_time_s - b.safety_time_s).abs() < 1e-12);
    assert_eq!(back.min_clearance, score.min_clearance);
    assert_eq!(back.waypoints.len(), score.waypoints.len());
    assert_eq!(back.sensor, score.sensor);
    assert_eq!(back.fsw_exit, score.fsw_exit);
    assert_eq!(back.ticks, score.ticks);
    let text = serde_json::to_string(&v).expect("json");
    assert!(text.contains("\"comparison\":\">=\""), "{text}");
    let back: Verdict = serde_json::from_str(&text).expect("parse");
    assert_eq!(back, v);
}
