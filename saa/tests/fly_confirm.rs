//! Detection confirmation (`saa::fly::confirm`): a lone spurious return is
//! clutter and turns nothing; two consistent returns confirm; a near return
//! needs a third; a dropout between returns does not break confirmation; a
//! real tower is still avoided in time under dropouts, spurious echoes and
//! GNSS jitter; the pose history bridges lost state messages.

use crate::fly_support::{leg, mapper};
use rand::{RngExt as _, SeedableRng};
use rand_chacha::ChaCha8Rng;
use skybench_saa::bezier::Vec2;
use skybench_saa::fly::avoid::{AvoidConfig, Avoider, Event, Output};
use skybench_saa::fly::confirm::{ConfirmConfig, Confirmer, Return};
use skybench_saa::fly::history::{Pose, PoseHistory};
use skybench_saa::fly::mapper::{Mapper, Mount, range_point};

fn pose(t: f64, x: f64, y: f64, yaw: f64) -> Pose {
    Pose {
        t_s: t,
        position: [x, y, -50.0],
        velocity: [15.0 * yaw.cos(), 15.0 * yaw.sin(), 0.0],
        attitude: [0.0, 0.0, yaw],
    }
}

fn ret(p: Pose, range: f64) -> Return {
    Return {
        pose: p,
        range_m: range,
        point: range_point(&p, &Mount::default(), range),
    }
}

/// Confirmed returns → map → avoider, as `saa fly`'s loop does; true if a turn began.
fn act(av: &mut Avoider, m: &mut Mapper, confirmed: &[Return]) -> bool {
    let mut turned = false;
    for r in confirmed {
        let (pt, marked) = m.add_return(&r.pose, r.range_m);
        if marked {
            turned |= av
                .on_return(&r.pose, pt, r.range_m, &leg(), m)
                .iter()
                .any(|e| matches!(e, Event::Turn { .. }));
        }
    }
    turned
}

#[test]
fn a_lone_spurious_return_does_not_turn_and_becomes_clutter() {
    let mut c = Confirmer::new(ConfirmConfig::default());
    let mut av = Avoider::new(AvoidConfig::default());
    let mut m = mapper();
    // A bird 20 m dead ahead, then nothing for the rest of the window.
    let (ok, clutter) = c.on_return(ret(pose(1.0, 100.0, 0.0, 0.0), 20.0));
    assert!(ok.is_empty() && clutter.is_empty(), "tentative only");
    assert!(!act(&mut av, &mut m, &ok));
    let mut dropped = Vec::new();
    for k in 1..=6 {
        dropped.extend(c.no_target(1.0 + 0.1 * f64::from(k)));
    }
    assert_eq!(
        dropped.len(),
        1,
        "the lone return leaves the window as clutter"
    );
    assert_eq!(c.stats().clutter, 1);
    assert_eq!(c.stats().confirmed, 0);
    assert!(!av.is_avoiding());
    assert!(m.points().is_empty(), "the map stays clean");
    let (out, _) = av.step(&pose(1.7, 110.0, 0.0, 0.0), &leg(), &m);
    assert_eq!(out, Output::Mission);
}

#[test]
fn two_consistent_far_returns_confirm_and_turn() {
    let mut c = Confirmer::new(ConfirmConfig::default());
    let mut av = Avoider::new(AvoidConfig::default());
    let mut m = mapper();
    // A tower at x = 400: seen from x = 200 and, a shot later, from 201.5.
    let (ok, _) = c.on_return(ret(pose(1.0, 200.0, 0.0, 0.0), 200.0));
    assert!(ok.is_empty());
    let (ok, _) = c.on_return(ret(pose(1.1, 201.5, 0.0, 0.0), 198.6));
    assert_eq!(
        ok.len(),
        2,
        "the tentative one is released with the confirming one"
    );
    assert!(ok[0].pose.t_s < ok[1].pose.t_s, "in the order measured");
    assert!(act(&mut av, &mut m, &ok));
    assert!(av.is_avoiding());
    // A third return on the same track is confirmed at once.
    let (ok, _) = c.on_return(ret(pose(1.2, 203.0, 0.0, 0.0), 197.1));
    assert_eq!(ok.len(), 1);
}

#[test]
fn inconsistent_far_returns_do_not_confirm_each_other() {
    let mut c = Confirmer::new(ConfirmConfig::default());
    let (ok, _) = c.on_return(ret(pose(1.0, 200.0, 0.0, 0.0), 200.0));
    assert!(ok.is_empty());
    // 30 m farther: a different point, not a neighbour.
    let (ok, _) = c.on_return(ret(pose(1.1, 201.5, 0.0, 0.0), 230.0));
    assert!(ok.is_empty());
}

#[test]
fn a_near_return_needs_a_third_witness() {
    let mut c = Confirmer::new(ConfirmConfig::default());
    let (ok, _) = c.on_return(ret(pose(1.0, 100.0, 0.0, 0.0), 30.0));
    assert!(ok.is_empty());
    let (ok, _) = c.on_return(ret(pose(1.1, 101.5, 0.0, 0.0), 28.5));
    assert!(ok.is_empty(), "two near returns are not enough");
    let (ok, _) = c.on_return(ret(pose(1.2, 103.0, 0.0, 0.0), 27.0));
    assert_eq!(ok.len(), 3);
}

#[test]
fn a_dropout_burst_between_returns_does_not_break_confirmation() {
    let mut c = Confirmer::new(ConfirmConfig::default());
    let (ok, _) = c.on_return(ret(pose(1.0, 200.0, 0.0, 0.0), 200.0));
    assert!(ok.is_empty());
    for k in 1..=3 {
        assert!(c.no_target(1.0 + 0.1 * f64::from(k)).is_empty());
    }
    let (ok, _) = c.on_return(ret(pose(1.4, 206.0, 0.0, 0.0), 194.1));
    assert_eq!(ok.len(), 2);
    // But a window's worth of shots later it would have been clutter: for a
    // far return the window is 1 s of shots (10 at 10 Hz).
    let mut c = Confirmer::new(ConfirmConfig::default());
    let _ = c.on_return(ret(pose(1.0, 200.0, 0.0, 0.0), 200.0));
    let mut dropped = 0;
    for k in 1..=11 {
        dropped += c.no_target(1.0 + 0.1 * f64::from(k)).len();
    }
    assert_eq!(dropped, 1);
    let (ok, _) = c.on_return(ret(pose(2.2, 218.0, 0.0, 0.0), 182.0));
    assert!(ok.is_empty());
}

/// Range from (x, y) along `yaw` to a circle of `radius` at `c`, if hit within `max`.
fn ray_circle(x: f64, y: f64, yaw: f64, c: Vec2, radius: f64, max: f64) -> Option<f64> {
    let (dx, dy) = (yaw.cos(), yaw.sin());
    let (fx, fy) = (x - c.x, y - c.y);
    let b = fx * dx + fy * dy;
    let disc = b * b - (fx * fx + fy * fy - radius * radius);
    if disc < 0.0 {
        return None;
    }
    let t = -b - disc.sqrt();
    (t > 0.0 && t <= max).then_some(t)
}

/// Flies a kinematic aircraft (15 m/s, 18 °/s) at x from 130 north towards a
/// tower of 5 m radius at (550, 0) with a 10 Hz beam that sees it from 210 m,
/// under the default mix's sensor faults (2 % dropout bursts of 2, 0.5 %
/// spurious in 3–40 m) and 0.5 m GNSS noise; returns (min distance to the
/// tower surface, range at the first turn).
fn fly_at_tower(seed: u64, confirm: bool) -> (f64, Option<f64>) {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let mut av = Avoider::new(AvoidConfig::default());
    let mut c = Confirmer::new(ConfirmConfig::default());
    let mut m = mapper();
    let tower = Vec2::new(550.0, 0.0);
    let (mut x, mut y, mut yaw) = (130.0f64, 0.0f64, 0.0f64);
    let dt = 0.02;
    let mut dropout = 0;
    let mut min_d = f64::INFINITY;
    let mut first_turn = None;
    for k in 0..2500 {
        let t = f64::from(k) * dt;
        let noisy = Pose {
            t_s: t,
            position: [
                x + rng.random_range(-0.87..0.87),
                y + rng.random_range(-0.87..0.87),
                -50.0,
            ],
            velocity: [15.0 * yaw.cos(), 15.0 * yaw.sin(), 0.0],
            attitude: [0.0, 0.0, yaw],
        };
        if k % 5 == 0 {
            let true_range = ray_circle(x, y, yaw, tower, 5.0, 210.0);
            let mut range = if dropout > 0 {
                dropout -= 1;
                None
            } else if rng.random_bool(0.02) {
                dropout = 1;
                None
            } else {
                true_range.map(|r| r + rng.random_range(-1.0..1.0))
            };
            if rng.random_bool(0.005) {
                let s = rng.random_range(3.0..40.0);
                if range.is_none_or(|r| s < r) {
                    range = Some(s);
                }
            }
            let released = match range {
                Some(r) if confirm => c.on_return(ret(noisy, r)).0,
                Some(r) => vec![ret(noisy, r)],
                None => {
                    let _ = c.no_target(t);
                    Vec::new()
                }
            };
            if act(&mut av, &mut m, &released) && first_turn.is_none() {
                first_turn = Some((Vec2::new(x, y).dist(tower)) - 5.0);
            }
        }
        let (out, _) = av.step(&noisy, &leg(), &m);
        let max = 18f64.to_radians();
        let rate = match out {
            Output::TurnRate { rate, .. } => rate,
            Output::Velocity { v, .. } => {
                let e = (v[1].atan2(v[0]) - yaw + std::f64::consts::PI)
                    .rem_euclid(std::f64::consts::TAU)
                    - std::f64::consts::PI;
                (2.0 * e).clamp(-max, max)
            }
            Output::Mission => {
                let b = (leg().to.y - y).atan2(leg().to.x - x);
                let e = (b - yaw + std::f64::consts::PI).rem_euclid(std::f64::consts::TAU)
                    - std::f64::consts::PI;
                (2.0 * e).clamp(-max, max)
            }
        };
        yaw += rate.clamp(-max, max) * dt;
        x += 15.0 * yaw.cos() * dt;
        y += 15.0 * yaw.sin() * dt;
        min_d = min_d.min(Vec2::new(x, y).dist(tower) - 5.0);
        if x > 900.0 {
            break;
        }
    }
    (min_d, first_turn)
}

#[test]
fn a_real_tower_is_still_avoided_in_time_under_the_default_mix() {
    for seed in 0..8 {
        let (d, turn) = fly_at_tower(seed, true);
        let (_, turn_raw) = fly_at_tower(seed, false);
        let turn = turn.expect("the tower is confirmed and avoided");
        eprintln!("seed {seed}: turn at {turn:.1} m (unconfirmed {turn_raw:?}), passes {d:.1} m");
        // 2 s safety zone at 15 m/s.
        assert!(d >= 30.0, "seed {seed}: passes {d:.1} m from the tower");
        // Confirmation costs at most a few shots of 1.5 m each (a spurious
        // echo may turn the unconfirmed run earlier and farther: ignore those).
        if let Some(raw) = turn_raw.filter(|r| *r < 210.0) {
            assert!(
                raw - turn <= 5.0 * 1.5 + 2.0,
                "seed {seed}: turn at {turn:.1} m, without confirmation {raw:.1} m"
            );
        }
    }
}

#[test]
fn pose_history_bridges_lost_state_messages() {
    // 50 Hz states with three in a row lost (MAVLink loss): a frame stamped
    // inside the gap is placed on the straight line between its neighbours.
    let mut h = PoseHistory::new();
    for k in [0, 1, 2, 6, 7] {
        let t = 1.0 + 0.02 * f64::from(k);
        h.push(pose(t, 15.0 * (t - 1.0), 0.0, 0.0));
    }
    let p = h.at(1.09).expect("inside the gap");
    assert!((p.position[0] - 1.35).abs() < 1e-9, "x {}", p.position[0]);
}
