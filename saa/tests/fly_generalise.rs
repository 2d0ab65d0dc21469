//! The rules that take `saa fly` beyond its own scenes (issue 15), each on
//! synthetic poses, returns and maps: the crab corridor and design speed,
//! the confirmation scaled by the sensor rate and the beam's sweep, the
//! visibility layer and the surfaces that go on into unseen space.

use crate::fly_support::{leg, mapper};
use skybench_saa::bezier::Vec2;
use skybench_saa::fly::avoid::{
    AvoidConfig, Avoider, Event, MAX_CRAB_RAD, corridor_offset, crab_allowance_m, design_speed,
};
use skybench_saa::fly::confirm::{ConfirmConfig, Confirmer, Return, expected_shots};
use skybench_saa::fly::history::Pose;
use skybench_saa::fly::mapper::{Mapper, Mount, range_point, surface_of};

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

// ---------------------------------------------------------------- confirmation

fn ret(p: Pose, range: f64) -> Return {
    Return {
        pose: p,
        range_m: range,
        point: range_point(&p, &Mount::default(), range),
    }
}

fn level(t: f64, x: f64, yaw: f64) -> Pose {
    Pose {
        t_s: t,
        position: [x, 0.0, -50.0],
        velocity: [15.0 * yaw.cos(), 15.0 * yaw.sin(), 0.0],
        attitude: [0.0, 0.0, yaw],
    }
}

/// `n` empty shots at `rate` Hz from `t0`: the confirmer learns the rate.
fn empty_shots(c: &mut Confirmer, t0: f64, n: usize, rate: f64) -> f64 {
    let mut t = t0;
    for _ in 0..n {
        c.no_target(t);
        t += 1.0 / rate;
    }
    t
}

#[test]
fn expected_shots_scale_with_rate_width_and_sweep() {
    let w18 = 18f64.to_radians();
    // 2 m at 200 m while turning 18 °/s: 0.01 rad / 0.314 rad/s = 32 ms.
    let n10 = expected_shots(2.0, 200.0, w18, 10.0);
    assert!((n10 - std::f64::consts::FRAC_1_PI).abs() < 1e-3, "{n10}");
    assert!((expected_shots(2.0, 200.0, w18, 200.0) - 20.0 * n10).abs() < 1e-9);
    assert!((expected_shots(2.0, 100.0, -w18, 10.0) - 2.0 * n10).abs() < 1e-9);
    assert!(expected_shots(2.0, 200.0, 0.0, 10.0).is_infinite());
}

#[test]
fn a_far_glimpse_in_a_fast_turn_confirms_alone_but_not_in_straight_flight() {
    let w18 = 18f64.to_radians();
    // Turning at 18 °/s at 10 Hz: a 2 m object at 200 m gets 0.3 shots.
    let mut c = Confirmer::new(ConfirmConfig::default());
    let t = empty_shots(&mut c, 0.0, 20, 10.0);
    assert!((c.rate_hz().expect("rate") - 10.0).abs() < 1e-6);
    let (ok, _) = c.on_return_swept(ret(level(t, 0.0, 0.3), 200.0), w18);
    assert_eq!(ok.len(), 1, "a glimpse in a turn is acted on");
    // The same return in straight flight waits for a witness.
    let mut c = Confirmer::new(ConfirmConfig::default());
    let t = empty_shots(&mut c, 0.0, 20, 10.0);
    let (ok, _) = c.on_return_swept(ret(level(t, 0.0, 0.3), 200.0), 0.0);
    assert!(ok.is_empty());
    // A near glimpse (bird, rain: below 40 m) is never confirmed alone.
    let mut c = Confirmer::new(ConfirmConfig::default());
    let t = empty_shots(&mut c, 0.0, 20, 10.0);
    let (ok, _) = c.on_return_swept(ret(level(t, 0.0, 0.3), 30.0), w18);
    assert!(ok.is_empty());
    // At 200 Hz the beam stays 6 shots on it: two are needed again.
    let mut c = Confirmer::new(ConfirmConfig::default());
    let t = empty_shots(&mut c, 0.0, 100, 200.0);
    let (ok, _) = c.on_return_swept(ret(level(t, 0.0, 0.3), 200.0), w18);
    assert!(ok.is_empty());
}

#[test]
fn far_witnesses_count_over_a_second_whatever_the_rate() {
    // A dim trunk seen every 7th shot at 10 Hz: 0.7 s apart, beyond the six
    // shots a near return looks back over, inside the 1 s window.
    let mut c = Confirmer::new(ConfirmConfig::default());
    let t = empty_shots(&mut c, 0.0, 20, 10.0);
    let (ok, _) = c.on_return(ret(level(t, 0.0, 0.0), 210.0));
    assert!(ok.is_empty());
    let t2 = empty_shots(&mut c, t + 0.1, 6, 10.0);
    let (ok, _) = c.on_return(ret(level(t2, 10.5, 0.0), 199.6));
    assert_eq!(ok.len(), 2, "both released");
    // Near returns keep the six-shot window: a pair 0.7 s apart below 40 m
    // with a third does not confirm when the first has left the six shots.
    let mut c = Confirmer::new(ConfirmConfig::default());
    let t = empty_shots(&mut c, 0.0, 20, 10.0);
    c.on_return(ret(level(t, 0.0, 0.0), 30.0));
    let t2 = empty_shots(&mut c, t + 0.1, 6, 10.0);
    c.on_return(ret(level(t2, 10.5, 0.0), 19.6));
    let (ok, _) = c.on_return(ret(level(t2 + 0.1, 12.0, 0.0), 18.1));
    assert!(ok.is_empty(), "{ok:?}");
}

// ---------------------------------------------------------------- visibility and surfaces

#[test]
fn surface_of_takes_straight_runs_only() {
    // Points along a line at 30° over 40 m, with ±0.5 m jitter.
    let run: Vec<[f64; 2]> = (0..21)
        .map(|i| {
            let s = f64::from(i) * 2.0;
            let j = if i % 2 == 0 { 0.5 } else { -0.5 };
            let a = 30f64.to_radians();
            [
                100.0 + s * a.cos() - j * a.sin(),
                50.0 + s * a.sin() + j * a.cos(),
            ]
        })
        .collect();
    let (a, b) = surface_of(&run).expect("a surface");
    let len = (b[0] - a[0]).hypot(b[1] - a[1]);
    assert!((len - 40.0).abs() < 1.0, "{len}");
    let dir = (b[1] - a[1])
        .atan2(b[0] - a[0])
        .to_degrees()
        .rem_euclid(180.0);
    assert!((dir - 30.0).abs() < 2.0, "{dir}");
    // A compact cluster (a tower's face, 6 m) is no surface.
    let tower: Vec<[f64; 2]> = (0..10).map(|i| [300.0, f64::from(i) * 0.6]).collect();
    assert!(surface_of(&tower).is_none());
    // Nor is a blob as wide as it is long.
    let blob: Vec<[f64; 2]> = (0..25)
        .map(|i| [f64::from(i % 5) * 5.0, f64::from(i / 5) * 5.0])
        .collect();
    assert!(surface_of(&blob).is_none());
    assert!(surface_of(&run[..2]).is_none());
}

#[test]
fn a_seen_wall_goes_on_into_unswept_space_and_stops_where_a_beam_passed() {
    let mut m = mapper();
    // A wall across the track at x = 300 seen over y = -20…20 from (100, 0).
    for i in 0..=20 {
        let y = -20.0 + 2.0 * f64::from(i);
        let yaw = (y / 200.0f64).atan();
        let p = Pose {
            t_s: f64::from(i) * 0.1,
            position: [100.0, 0.0, -50.0],
            velocity: [15.0, 0.0, 0.0],
            attitude: [0.0, 0.0, yaw],
        };
        let r = 200f64.hypot(y);
        m.sweep(&p, Some(r));
        let (_, marked) = m.add_return(&p, r);
        assert!(marked);
    }
    assert!(
        m.is_swept(200.0, 0.0),
        "the beam crossed the space before the wall"
    );
    assert!(!m.is_swept(300.0, 60.0), "nothing looked there");
    let ext = m.surface_extensions([100.0, 0.0], 400.0);
    let east = ext.iter().filter(|p| p[1] > 21.0).count();
    let west = ext.iter().filter(|p| p[1] < -21.0).count();
    assert!(
        east > 60 && west > 60,
        "both unseen ends go on: {east} {west}"
    );
    assert!(
        ext.iter().all(|p| (p[0] - 300.0).abs() < 2.0),
        "along the wall's line"
    );
    // A no-target shot that passes 40 m east of the seen end, within the
    // clear range, cuts the eastern continuation there.
    let mut m2 = mapper();
    for i in 0..=20 {
        let y = -20.0 + 2.0 * f64::from(i);
        let p = Pose {
            t_s: f64::from(i) * 0.1,
            position: [100.0, 0.0, -50.0],
            velocity: [15.0, 0.0, 0.0],
            attitude: [0.0, 0.0, (y / 200.0f64).atan()],
        };
        let r = 200f64.hypot(y);
        m2.sweep(&p, Some(r));
        m2.add_return(&p, r);
    }
    let q = Pose {
        t_s: 3.0,
        position: [250.0, 0.0, -50.0],
        velocity: [15.0, 0.0, 0.0],
        attitude: [0.0, 0.0, (40.0f64 / 50.0).atan()],
    };
    m2.sweep(&q, None);
    let ext2 = m2.surface_extensions([100.0, 0.0], 400.0);
    let east2 = ext2.iter().filter(|p| p[1] > 21.0).count();
    assert!(east2 < 12, "cut near y = 40: {east2}");
    assert!(ext2.iter().all(|p| p[1] < 42.0));
}

/// A shot from (x, y) at heading `yaw` with range `r` (None: no target),
/// swept and, for a return, mapped.
fn shot(m: &mut Mapper, t: f64, x: f64, y: f64, yaw: f64, r: Option<f64>) {
    let p = Pose {
        t_s: t,
        position: [x, y, -50.0],
        velocity: [15.0 * yaw.cos(), 15.0 * yaw.sin(), 0.0],
        attitude: [0.0, 0.0, yaw],
    };
    m.sweep(&p, r);
    if let Some(r) = r {
        m.add_return(&p, r);
    }
}

#[test]
fn two_spots_with_nothing_seen_between_are_bridged_until_a_beam_crosses_steeply() {
    // Two spots 120 m apart at x = 300 (y = -60 and y = 60), each seen head-on
    // from x = 100: nothing has looked between them.
    let mut m = mapper();
    for i in 0..5 {
        let t = f64::from(i) * 0.1;
        shot(&mut m, t, 100.0, -60.0, 0.0, Some(200.0));
        shot(&mut m, t + 0.05, 100.0, 60.0, 0.0, Some(200.0));
    }
    let bridges = m.unseen_bridges([100.0, 0.0], 400.0);
    let between = bridges
        .iter()
        .filter(|p| (p[0] - 300.0).abs() < 1.0 && p[1].abs() < 50.0)
        .count();
    assert!(between > 40, "the stretch between is bridged: {between}");
    // A bridge is a possible surface: it goes on past both spots too.
    assert!(bridges.iter().any(|p| p[1] > 100.0) && bridges.iter().any(|p| p[1] < -100.0));

    // A beam along the line between them (grazing it) proves nothing...
    let mut grazed = mapper();
    for i in 0..5 {
        let t = f64::from(i) * 0.1;
        shot(&mut grazed, t, 100.0, -60.0, 0.0, Some(200.0));
        shot(&mut grazed, t + 0.05, 100.0, 60.0, 0.0, Some(200.0));
    }
    // (from (300, -130) heading east along x = 300, 5° off the line: no target)
    shot(&mut grazed, 1.0, 300.0, -130.0, 85f64.to_radians(), None);
    let still = grazed
        .unseen_bridges([100.0, 0.0], 400.0)
        .iter()
        .filter(|p| (p[0] - 300.0).abs() < 1.0 && p[1].abs() < 50.0)
        .count();
    assert!(
        still > 40,
        "a grazing no-target beam does not cut it: {still}"
    );
    // ...a beam across it (from (230, 0) heading north, 90° to the line) does.
    shot(&mut grazed, 1.1, 230.0, 0.0, 0.0, None);
    let cut = grazed
        .unseen_bridges([100.0, 0.0], 400.0)
        .iter()
        .filter(|p| (p[0] - 300.0).abs() < 1.0 && p[1].abs() < 50.0)
        .count();
    assert_eq!(cut, 0, "a beam passed between the two");
}

#[test]
fn where_the_aircraft_has_flown_nothing_unseen_can_be() {
    let mut m = mapper();
    // A wall seen at x = 300 over y = -20..20 from (100, 0)...
    for i in 0..=20 {
        let y = -20.0 + 2.0 * f64::from(i);
        shot(
            &mut m,
            f64::from(i) * 0.1,
            100.0,
            0.0,
            (y / 200.0f64).atan(),
            Some(200f64.hypot(y)),
        );
    }
    let before = m.surface_extensions([100.0, 0.0], 400.0);
    assert!(before.iter().any(|p| (p[1] - 60.0).abs() < 1.0));
    // ...and the aircraft then flies across its line at y = 60 (beam pointing
    // along the line, so only the flown cells count).
    for k in 0..10 {
        shot(
            &mut m,
            3.0 + f64::from(k) * 0.1,
            290.0 + 2.0 * f64::from(k),
            60.0,
            0.0,
            None,
        );
    }
    let after = m.surface_extensions([100.0, 0.0], 400.0);
    assert!(
        after.iter().all(|p| p[1] < 60.0),
        "the continuation stops where the aircraft flew"
    );
}

#[test]
fn a_swept_oblique_surface_points_to_its_receding_end() {
    use skybench_saa::fly::avoid::receding_side;
    use skybench_saa::pattern::Side;
    let north = Vec2::from_heading(0.0);
    // A wall at +30° to a northbound course (its far end to the east):
    // turn right (χ increasing) to run along it.
    let wall: Vec<Vec2> = (0..8)
        .map(|i| {
            let s = f64::from(i) * 5.0;
            Vec2::new(
                300.0 + s * 30f64.to_radians().cos(),
                s * 30f64.to_radians().sin(),
            )
        })
        .collect();
    assert_eq!(receding_side(&wall, north), Some(Side::ChiIncreasing));
    // The mirror wall: left.
    let mirror: Vec<Vec2> = wall.iter().map(|p| Vec2::new(p.x, -p.y)).collect();
    assert_eq!(receding_side(&mirror, north), Some(Side::ChiDecreasing));
    // Square across the track, or along it: no side to prefer.
    let square: Vec<Vec2> = (0..8)
        .map(|i| Vec2::new(300.0, f64::from(i) * 5.0))
        .collect();
    assert_eq!(receding_side(&square, north), None);
    let along: Vec<Vec2> = (0..8)
        .map(|i| Vec2::new(300.0 + f64::from(i) * 5.0, 40.0))
        .collect();
    assert_eq!(receding_side(&along, north), None);
    // Scattered points are no surface.
    let scatter = [
        Vec2::new(300.0, 0.0),
        Vec2::new(310.0, 30.0),
        Vec2::new(290.0, 12.0),
        Vec2::new(320.0, -10.0),
        Vec2::new(305.0, 25.0),
    ];
    assert_eq!(receding_side(&scatter, north), None);
}

#[test]
fn a_head_on_spot_on_an_oblique_wall_reverses_the_turn_toward_the_receding_end() {
    // Northbound at x = 100; the first return straight ahead at 200 m has no
    // side, so the turn starts to the right (the tie-break). The sweep then
    // walks the returns along a wall at -30° (far end to the west): the turn
    // is reversed to the left once the run is a surface, and only once.
    let mut m = mapper();
    let mut av = Avoider::new(AvoidConfig::default());
    let mut sides = Vec::new();
    for i in 0..8 {
        let t = 10.0 + f64::from(i) * 0.1;
        let s = f64::from(i) * 4.0;
        let target = Vec2::new(
            300.0 + s * 30f64.to_radians().cos(),
            -s * 30f64.to_radians().sin(),
        );
        let here = Vec2::new(100.0 + 1.5 * f64::from(i), 0.0);
        let d = target - here;
        let pose = Pose {
            t_s: t,
            position: [here.x, here.y, -50.0],
            velocity: [15.0, 0.0, 0.0],
            attitude: [0.0, 0.0, d.heading()],
        };
        m.sweep(&pose, Some(d.norm()));
        let (point, _) = m.add_return(&pose, d.norm());
        for e in av.on_return(&pose, point, d.norm(), &leg(), &m) {
            if let Event::Turn { side, .. } = e {
                sides.push(side);
            }
        }
    }
    use skybench_saa::pattern::Side;
    assert_eq!(sides.first(), Some(&Side::ChiIncreasing), "{sides:?}");
    assert_eq!(sides.last(), Some(&Side::ChiDecreasing), "{sides:?}");
    let reversals = sides.windows(2).filter(|w| w[0] != w[1]).count();
    assert_eq!(reversals, 1, "{sides:?}");
}

/// Feeds the avoider returns from `targets` (one per 0.1 s) while flying
/// north at `z`; returns the last step's output.
fn feed(
    av: &mut Avoider,
    m: &mut Mapper,
    targets: &[Vec2],
    z: f64,
    t0: f64,
) -> skybench_saa::fly::avoid::Output {
    let mut out = skybench_saa::fly::avoid::Output::Mission;
    for (i, target) in targets.iter().enumerate() {
        let t = t0 + i as f64 * 0.1;
        let here = Vec2::new(100.0 + 1.5 * i as f64, 0.0);
        let d = *target - here;
        let pose = Pose {
            t_s: t,
            position: [here.x, here.y, z],
            velocity: [15.0, 0.0, 0.0],
            attitude: [0.0, 0.0, d.heading()],
        };
        m.sweep(&pose, Some(d.norm()));
        let (point, _) = m.add_return(&pose, d.norm());
        av.on_return(&pose, point, d.norm(), &leg(), m);
        out = av.step(&pose, &leg(), m).0;
    }
    out
}

#[test]
fn a_surface_being_avoided_is_climbed_over_and_a_compact_obstacle_is_not() {
    use skybench_saa::fly::avoid::Output;
    // A surface square across the track 200 m out, swept by the turn: the
    // turn climbs (vz < 0, NED) toward two design zones above its returns.
    let wall: Vec<Vec2> = (0..8)
        .map(|i| Vec2::new(300.0, f64::from(i) * 4.0))
        .collect();
    let (mut av, mut m) = (Avoider::new(AvoidConfig::default()), mapper());
    match feed(&mut av, &mut m, &wall, -50.0, 10.0) {
        Output::TurnRate { vz, .. } => assert!(vz < -3.0, "climbs at ~15°: {vz}"),
        o => panic!("{o:?}"),
    }
    // Already two zones above it: hold (no further climb).
    let (mut av2, mut m2) = (Avoider::new(AvoidConfig::default()), mapper());
    feed(&mut av2, &mut m2, &wall, -50.0, 10.0);
    let high = Pose {
        t_s: 11.0,
        position: [112.0, 0.0, -150.0],
        velocity: [15.0, 0.0, 0.0],
        attitude: [0.0, 0.0, 0.0],
    };
    match av2.step(&high, &leg(), &m2).0 {
        Output::TurnRate { vz, .. } => assert_eq!(vz, 0.0),
        o => panic!("{o:?}"),
    }
    // A tower: every return on one spot, no surface, a level turn.
    let tower = vec![Vec2::new(300.0, 0.0); 8];
    let (mut av3, mut m3) = (Avoider::new(AvoidConfig::default()), mapper());
    match feed(&mut av3, &mut m3, &tower, -50.0, 10.0) {
        Output::TurnRate { vz, .. } => assert_eq!(vz, 0.0),
        o => panic!("{o:?}"),
    }
}
