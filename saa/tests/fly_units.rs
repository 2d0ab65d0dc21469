//! `saa fly` building blocks: the RS400 parser (split frames, garbage, error
//! and no-target frames), pose-history interpolation and frame stamping, the
//! eq. (5)/(6) mapping at a known pose, and the avoidance decisions on
//! synthetic scenarios.

use crate::fly_support::{leg, mapper};
use skybench_saa::fly::avoid::{AvoidConfig, Avoider, Event, Output};
use skybench_saa::fly::history::{Pose, PoseHistory, frame_time};
use skybench_saa::fly::mapper::{Mapper, Mount, range_point};
use skybench_saa::fly::rs400::{Reading, Rs400Parser};
use skybench_saa::pattern::{Side, TurnCategory};

fn ranges(frames: &[skybench_saa::fly::rs400::Frame]) -> Vec<Reading> {
    frames.iter().map(|f| f.reading).collect()
}

#[test]
fn parser_reassembles_split_frames_byte_by_byte() {
    let stream = b"DIST:0123.45M\r\nDIST:----.--M\r\nERR:04\r\nDIST:0007.00M\r\n";
    let mut p = Rs400Parser::new();
    let mut got = Vec::new();
    for b in stream {
        got.extend(ranges(&p.feed(std::slice::from_ref(b))));
    }
    assert_eq!(
        got,
        vec![
            Reading::Range { metres: 123.45 },
            Reading::NoTarget,
            Reading::Error { code: 4 },
            Reading::Range { metres: 7.0 }
        ]
    );
    let s = p.stats();
    assert_eq!(
        (
            s.ranges,
            s.no_target,
            s.errors,
            s.garbage_bytes,
            s.bad_frames
        ),
        (2, 1, 1, 0, 0)
    );
    assert_eq!(p.pending(), 0);
}

#[test]
fn parser_skips_garbage_and_cut_frames() {
    let mut p = Rs400Parser::new();
    // Garbage, a frame cut by the next marker, a malformed number, a good frame
    // split across two reads.
    let a = p.feed(b"\x00\xffxyzDIST:01DIST:12a.00M\r\nDIST:0050");
    let b = p.feed(b".25M\r\n");
    assert!(a.is_empty());
    assert_eq!(ranges(&b), vec![Reading::Range { metres: 50.25 }]);
    let s = p.stats();
    assert_eq!(s.garbage_bytes, 5, "\\0, \\xff, x, y, z");
    assert_eq!(s.bad_frames, 2, "cut frame and malformed number");
    // Over-long junk after a marker is dropped, not buffered forever.
    let c = p.feed(&[b'7'; 200]);
    assert!(c.is_empty());
    let mut q = Rs400Parser::new();
    q.feed(b"DIST:");
    q.feed(&[b'1'; 100]);
    assert!(q.pending() < 40, "pending {}", q.pending());
    assert_eq!(q.stats().bad_frames, 1);
}

#[test]
fn parser_reports_bytes_after_for_line_delay() {
    let mut p = Rs400Parser::new();
    let f = p.feed(b"DIST:0100.00M\r\nDIST:0200.00M\r\n");
    assert_eq!(f.len(), 2);
    // The frame ends at its CR; the LF of CR LF follows it. Either way the
    // line delay (len + bytes_after) is what the stamp uses.
    assert_eq!(f[0].len + f[0].bytes_after, 30);
    assert_eq!(f[1].len + f[1].bytes_after, 15);
}

fn pose(t: f64, x: f64, y: f64, yaw: f64) -> Pose {
    Pose {
        t_s: t,
        position: [x, y, -50.0],
        velocity: [15.0 * yaw.cos(), 15.0 * yaw.sin(), 0.0],
        attitude: [0.0, 0.0, yaw],
    }
}

#[test]
fn history_interpolates_position_and_wraps_yaw() {
    let mut h = PoseHistory::new();
    h.push(pose(1.00, 0.0, 0.0, 3.1));
    h.push(pose(1.02, 0.3, 0.0, -3.1));
    let p = h.at(1.01).expect("inside");
    assert!((p.position[0] - 0.15).abs() < 1e-12);
    // Shortest arc through ±π, not through 0.
    assert!(p.attitude[2].abs() > 3.1, "yaw {}", p.attitude[2]);
    assert!(h.at(0.9).is_some(), "just before the first state: nearest");
    assert!(h.at(5.0).is_none(), "far beyond the last state");
    // Out-of-order states are ignored.
    h.push(pose(1.01, 99.0, 0.0, 0.0));
    assert_eq!(h.len(), 2);
}

#[test]
fn frame_time_subtracts_line_delay() {
    // 15-byte frame followed by 15 more bytes at 9600 baud 8N1: 30 ms earlier.
    let t = frame_time(2.0, 15, 15, 10.0 / 9600.0);
    assert!((t - (2.0 - 30.0 * 10.0 / 9600.0)).abs() < 1e-12);
    // The last frame of a read is stamped one frame's line time before the state.
    assert!((frame_time(2.0, 15, 0, 0.001) - 1.985).abs() < 1e-12);
}

#[test]
fn mapping_eq6_and_eq5_at_a_known_pose() {
    // Eq. (6): level, heading 90° (east), 100 m → 100 m east of the vehicle.
    let p = pose(0.0, 10.0, 20.0, std::f64::consts::FRAC_PI_2);
    let w = range_point(&p, &Mount::default(), 100.0);
    assert!(
        (w[0] - 10.0).abs() < 1e-9 && (w[1] - 120.0).abs() < 1e-9 && (w[2] + 50.0).abs() < 1e-9
    );
    // Eq. (5): α = 30° up, lever arm 1 m forward: x = 1 + 100 cos 30°, up 50 m.
    let mount = Mount {
        alpha_rad: 30f64.to_radians(),
        beta_rad: 0.0,
        lever_arm: [1.0, 0.0, 0.0],
    };
    let north = pose(0.0, 0.0, 0.0, 0.0);
    let w = range_point(&north, &mount, 100.0);
    assert!((w[0] - (1.0 + 100.0 * 30f64.to_radians().cos())).abs() < 1e-9);
    assert!((w[2] - (-50.0 - 50.0)).abs() < 1e-9, "z {}", w[2]);
    // The mapper marks the cell and the distance transform sees it.
    let mut m = Mapper::new(
        &[[0.0, 0.0, -50.0], [500.0, 0.0, -50.0]],
        100.0,
        2.0,
        Mount::default(),
        25.0,
    )
    .expect("map");
    let (pt, marked) = m.add_return(&north, 200.0);
    assert!(marked);
    assert!((pt[0] - 200.0).abs() < 1e-9);
    let c = m.clearance(200.0, 20.0).expect("inside");
    assert!((c - 20.0).abs() <= 2.0, "clearance {c}");
    // A ground return far below the flight level is not mapped.
    let down = Pose {
        attitude: [0.0, -0.5, 0.0],
        ..north
    };
    assert!(!m.add_return(&down, 100.0).1);
}

/// Feeds a wall of returns ahead at `range` (points from −`half`..`half` east of the path).
fn wall(av: &mut Avoider, m: &mut Mapper, p: &Pose, range: f64, half: f64) -> Vec<Event> {
    let mut ev = Vec::new();
    let mut y = -half;
    while y <= half {
        let q = Pose {
            attitude: [0.0, 0.0, (y / range).atan()],
            ..*p
        };
        let r = range.hypot(y);
        let (pt, marked) = m.add_return(&q, r);
        if marked {
            ev.extend(av.on_return(&q, pt, r, &leg(), m));
        }
        y += 2.0;
    }
    ev
}

fn turn_of(ev: &[Event]) -> Option<(TurnCategory, Side)> {
    ev.iter().find_map(|e| match e {
        Event::Turn { category, side, .. } => Some((*category, *side)),
        _ => None,
    })
}

#[test]
fn wall_ahead_turns_with_the_category_of_its_distance() {
    for (range, cat) in [
        (100.0, TurnCategory::I),
        (200.0, TurnCategory::II),
        (330.0, TurnCategory::III),
    ] {
        let mut av = Avoider::new(AvoidConfig::default());
        let mut m = mapper();
        let p = pose(10.0, 100.0, 0.0, 0.0);
        let ev = wall(&mut av, &mut m, &p, range, 0.0);
        let (c, _) = turn_of(&ev).expect("a turn");
        assert_eq!(c, cat, "range {range}");
        let (out, _) = av.step(&p, &leg(), &m);
        match out {
            Output::TurnRate { rate, .. } => {
                assert!((rate.abs().to_degrees() - cat.turn_rate_deg_s()).abs() < 1e-9)
            }
            o => panic!("expected a turn, got {o:?}"),
        }
    }
}

#[test]
fn obstacle_right_of_path_turns_left_and_far_returns_are_ignored() {
    let mut av = Avoider::new(AvoidConfig::default());
    let mut m = mapper();
    let p = pose(10.0, 100.0, 0.0, 0.0);
    // A return 30 m right of the path ahead → turn left (χ decreasing).
    let q = Pose {
        attitude: [0.0, 0.0, (30.0f64 / 150.0).atan()],
        ..p
    };
    let r = 150f64.hypot(30.0);
    let (pt, _) = m.add_return(&q, r);
    let ev = av.on_return(&q, pt, r, &leg(), &m);
    assert_eq!(turn_of(&ev).map(|t| t.1), Some(Side::ChiDecreasing));
    // Outside the corridor: nothing. The point is 150 m right at 150 m ahead:
    // 45° off the velocity, beyond any crab the corridor credits to wind
    // (30°: 45 m + 150 m · tan 30° = 132 m).
    let mut av2 = Avoider::new(AvoidConfig::default());
    let q2 = Pose {
        attitude: [0.0, 0.0, (150.0f64 / 150.0).atan()],
        ..p
    };
    let r2 = 150f64.hypot(150.0);
    let (pt2, _) = m.add_return(&q2, r2);
    assert!(av2.on_return(&q2, pt2, r2, &leg(), &m).is_empty());
    assert!(!av2.is_avoiding());
}

#[test]
fn clear_for_a_while_plans_a_bezier_back_with_safety_time_over_2s() {
    let mut av = Avoider::new(AvoidConfig::default());
    let mut m = mapper();
    let mut p = pose(10.0, 300.0, 0.0, 0.0);
    // An obstacle 10 m wide at 250 m ahead (x = 550).
    let ev = wall(&mut av, &mut m, &p, 250.0, 5.0);
    assert_eq!(turn_of(&ev).map(|t| t.0), Some(TurnCategory::II));
    // Fly the turn (integrated here) with no further returns for > 1 s.
    let mut plan = None;
    for _ in 0..200 {
        let (out, ev) = av.step(&p, &leg(), &m);
        for e in ev {
            if let Event::Plan { .. } = e {
                plan = Some(e);
            }
        }
        if plan.is_some() {
            break;
        }
        let rate = match out {
            Output::TurnRate { rate, .. } => rate,
            _ => 0.0,
        };
        let yaw = p.attitude[2] + rate * 0.02;
        let x = p.position[0] + 15.28 * yaw.cos() * 0.02;
        let y = p.position[1] + 15.28 * yaw.sin() * 0.02;
        p = Pose {
            t_s: p.t_s + 0.02,
            position: [x, y, -50.0],
            velocity: [15.28 * yaw.cos(), 15.28 * yaw.sin(), 0.0],
            attitude: [0.0, 0.0, yaw],
        };
    }
    match plan {
        Some(Event::Plan {
            min_distance_m,
            safety_time_s,
            sections,
            ..
        }) => {
            assert!(safety_time_s >= 2.0, "safety time {safety_time_s}");
            assert!((min_distance_m / 15.28 - safety_time_s).abs() < 0.05);
            assert!((1..=2).contains(&sections));
        }
        _ => panic!("no plan within 4 s of clear flight"),
    }
    // Following the plan: velocity setpoints at the vehicle's speed.
    let (out, _) = av.step(&p, &leg(), &m);
    match out {
        Output::Velocity { v, .. } => assert!((v[0].hypot(v[1]) - 15.28).abs() < 0.1),
        o => panic!("expected velocity, got {o:?}"),
    }
}

/// `FollowPath::update_progress` reuses the points of its last search: the
/// progress it finds, step after step, is bit for bit the plain search's (every
/// metre of the window looked up again), on a path of two sections flown with a
/// lateral wobble, forward, standing still and jumping ahead.
#[test]
fn follow_path_progress_with_reused_points_equals_the_plain_search() {
    use skybench_saa::bezier::{CubicBezier, Vec2};
    use skybench_saa::fly::avoid::FollowPath;
    let v = Vec2::new;
    let sections = [
        CubicBezier::new(v(0.0, 0.0), v(40.0, 0.0), v(80.0, 30.0), v(120.0, 30.0)).expect("curve"),
        CubicBezier::new(
            v(120.0, 30.0),
            v(160.0, 30.0),
            v(200.0, -10.0),
            v(260.0, -10.0),
        )
        .expect("curve"),
    ];
    let mut fast = FollowPath::new(&sections).expect("path");
    let plain_path = fast.clone();
    let plain = |progress: f64, p: Vec2| {
        let mut best = (progress, f64::INFINITY);
        let mut s = progress;
        while s <= (progress + 60.0).min(plain_path.length()) {
            let d = plain_path.point_at(s).dist(p);
            if d < best.1 {
                best = (s, d);
            }
            s += 1.0;
        }
        best.0
    };
    let mut progress = 0.0;
    let mut along = 0.0;
    for k in 0..400 {
        // 0.3 m a state, with a pause and a 25 m jump (a gust, a late state).
        along += match k {
            100..=120 => 0.0,
            200 => 25.0,
            _ => 0.3,
        };
        let wobble = 4.0 * (k as f64 * 0.05).sin();
        let on = plain_path.point_at(along);
        let p = v(on.x, on.y + wobble);
        fast.update_progress(p, 60.0);
        progress = plain(progress, p);
        assert_eq!(fast.progress().to_bits(), progress.to_bits(), "state {k}");
    }
    assert!(progress > 100.0, "the search moved along: {progress}");
}
