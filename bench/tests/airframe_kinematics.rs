//! Kinematics of the airframe: exact arcs (FIG. 5), limits, lag, wind, determinism.

use std::f64::consts::PI;

use skybench::airframe::wrap_pi;
use skybench::airframe::{Airframe, AirframeState, FlightCommand, Lateral, Vertical};
use skybench::scene::{Hull, Vec3, Vehicle, Wind};

const V_P200: f64 = 55.0 / 3.6;

fn vehicle(lag_s: f64) -> Vehicle {
    Vehicle {
        position: Vec3::new(150.0, 10.0, -5.0),
        heading_rad: 0.0,
        airspeed_mps: V_P200,
        airspeed_range_mps: (10.0, 25.0),
        max_turn_rate_rps: 18f64.to_radians(),
        climb_angle_limits_rad: (-10f64.to_radians(), 10f64.to_radians()),
        turn_lag_s: lag_s,
        hull: Hull::Sphere { radius_m: 1.0 },
    }
}

fn still() -> Wind {
    Wind::default()
}

/// Step `af` for `total` seconds in ticks of `dt` (the last tick shorter).
fn fly(af: &mut Airframe, cmd: &FlightCommand, total: f64, dt: f64) {
    let n = (total / dt).floor() as usize;
    for _ in 0..n {
        af.step(cmd, dt);
    }
    let rest = total - n as f64 * dt;
    if rest > 1e-12 {
        af.step(cmd, rest);
    }
}

fn angle_diff(a: f64, b: f64) -> f64 {
    wrap_pi(a - b).abs()
}

#[test]
fn fig5_turn_is_a_half_circle_of_radius_v_over_omega() {
    let omega = 18f64.to_radians();
    let r = V_P200 / omega;
    assert!((r - 48.63).abs() < 0.005, "R = {r}");
    let mut af = Airframe::new(&vehicle(0.0), &still(), 1);
    af.step(&FlightCommand::turn_rate(omega), 10.0);
    let s = af.state();
    let expect = Vec3::new(150.0, 10.0 + 2.0 * r, -5.0);
    assert!(
        (s.position - expect).norm() < 1e-9,
        "end {} vs {expect}",
        s.position
    );
    assert!(
        angle_diff(s.heading_rad, PI) < 1e-12,
        "heading south, got {}",
        s.heading_rad
    );
    assert!((s.t_s - 10.0).abs() < 1e-12);
    // Ground velocity points south at V.
    assert!((s.ground_velocity - Vec3::new(-V_P200, 0.0, 0.0)).norm() < 1e-9);
}

#[test]
fn fig5_turn_is_exact_for_any_step_size() {
    let omega = 18f64.to_radians();
    let mut one = Airframe::new(&vehicle(0.0), &still(), 1);
    one.step(&FlightCommand::turn_rate(omega), 10.0);
    for &dt in &[0.01, 0.001, 0.1, 0.3, 0.7, 3.0, 0.0123] {
        let mut many = Airframe::new(&vehicle(0.0), &still(), 1);
        fly(&mut many, &FlightCommand::turn_rate(omega), 10.0, dt);
        let d = (many.state().position - one.state().position).norm();
        assert!(d < 1e-9, "dt {dt}: {d} m from the single arc");
        assert!(angle_diff(many.state().heading_rad, one.state().heading_rad) < 1e-12);
    }
}

#[test]
fn every_point_of_the_turn_lies_on_the_circle() {
    let omega = 18f64.to_radians();
    let r = V_P200 / omega;
    let centre = Vec3::new(150.0, 10.0 + r, -5.0);
    let mut af = Airframe::new(&vehicle(0.0), &still(), 1);
    for i in 1..=100 {
        af.step(&FlightCommand::turn_rate(omega), 0.1);
        let p = af.state().position;
        assert!(
            ((p - centre).norm() - r).abs() < 1e-9,
            "tick {i}: off the circle"
        );
    }
    // Halfway (90°): due east of the centre's north… i.e. at (150 + R, 10 + R).
    let mut half = Airframe::new(&vehicle(0.0), &still(), 1);
    half.step(&FlightCommand::turn_rate(omega), 5.0);
    assert!((half.state().position - Vec3::new(150.0 + r, 10.0 + r, -5.0)).norm() < 1e-9);
}

#[test]
fn straight_line_for_zero_and_tiny_turn_rates() {
    let mut af = Airframe::new(&vehicle(0.0), &still(), 1);
    af.step(&FlightCommand::straight(), 4.0);
    assert!((af.state().position - Vec3::new(150.0 + 4.0 * V_P200, 10.0, -5.0)).norm() < 1e-12);
    // A tiny rate: the series branch; compare with the small-angle arc (sagitta ≈ V ω t² / 2).
    let w = 1e-7;
    let mut tiny = Airframe::new(&vehicle(0.0), &still(), 1);
    tiny.step(&FlightCommand::turn_rate(w), 2.0);
    let dy = tiny.state().position.y - 10.0;
    assert!((dy - V_P200 * w * 4.0 / 2.0).abs() < 1e-15, "dy {dy}");
}

#[test]
fn turn_rate_limit_is_never_exceeded() {
    for lag in [0.0, 0.3] {
        let mut af = Airframe::new(&vehicle(lag), &still(), 1);
        let max = 18f64.to_radians();
        for (i, cmd) in [
            FlightCommand::turn_rate(90f64.to_radians()),
            FlightCommand::turn_rate(-1e6),
            FlightCommand {
                lateral: Lateral::Heading { rad: 3.0 },
                ..FlightCommand::straight()
            },
        ]
        .iter()
        .enumerate()
        {
            let mut prev = af.state().heading_rad;
            for _ in 0..300 {
                af.step(cmd, 0.01);
                let s = af.state();
                assert!(
                    s.turn_rate_rps.abs() <= max + 1e-15,
                    "cmd {i}: rate {}",
                    s.turn_rate_rps
                );
                assert!(angle_diff(s.heading_rad, prev) <= max * 0.01 + 1e-12);
                prev = s.heading_rad;
            }
        }
        // Settled at the limit after a long command.
        af.step(&FlightCommand::turn_rate(1.0), 5.0);
        assert!((af.state().turn_rate_rps - max).abs() < 1e-6);
    }
}

#[test]
fn lag_reaches_63_percent_after_one_time_constant() {
    let tau = 0.5;
    let target = 10f64.to_radians();
    for dt in [0.01, 0.05, 0.5] {
        let mut af = Airframe::new(&vehicle(tau), &still(), 1);
        fly(&mut af, &FlightCommand::turn_rate(target), tau, dt);
        let frac = af.state().turn_rate_rps / target;
        assert!(
            (frac - (1.0 - (-1.0f64).exp())).abs() < 1e-9,
            "dt {dt}: {frac}"
        );
        // Heading is the exact integral of the lagged rate.
        let psi = target * (tau - tau * (1.0 - (-1.0f64).exp()));
        assert!((af.state().heading_rad - psi).abs() < 1e-12);
    }
}

#[test]
fn constant_wind_adds_wind_times_t() {
    let wind = Wind {
        mean: Vec3::new(3.0, -2.0, 0.5),
        gust_sigma_mps: 0.0,
        gust_tau_s: 2.0,
    };
    let mut calm = Airframe::new(&vehicle(0.2), &still(), 1);
    let mut windy = Airframe::new(&vehicle(0.2), &wind, 1);
    let cmd = FlightCommand::turn_rate(12f64.to_radians());
    for _ in 0..730 {
        calm.step(&cmd, 0.01);
        windy.step(&cmd, 0.01);
    }
    let t = windy.state().t_s;
    assert!((t - 7.3).abs() < 1e-9);
    let drift = windy.state().position - calm.state().position;
    assert!((drift - wind.mean * t).norm() < 1e-9, "drift {drift}");
    // Heading is air-relative: the same; the ground track is not.
    assert_eq!(windy.state().heading_rad, calm.state().heading_rad);
    let s = windy.state();
    assert!((s.ground_velocity - (s.air_velocity() + wind.mean)).norm() < 1e-12);
}

#[test]
fn climb_angle_is_limited() {
    let lim = 10f64.to_radians();
    let mut af = Airframe::new(&vehicle(0.0), &still(), 1);
    let up = FlightCommand {
        vertical: Vertical::ClimbAngle {
            rad: 45f64.to_radians(),
        },
        ..FlightCommand::straight()
    };
    af.step(&up, 2.0);
    assert!((af.state().climb_rad - lim).abs() < 1e-15);
    assert!((af.state().position.z - (-5.0 - V_P200 * lim.sin() * 2.0)).abs() < 1e-9);
    let down = FlightCommand {
        vertical: Vertical::ClimbRate { up_mps: -100.0 },
        ..FlightCommand::straight()
    };
    af.step(&down, 0.5);
    assert!((af.state().climb_rad + lim).abs() < 1e-15);
}

#[test]
fn altitude_hold_climbs_at_the_limit_and_never_overshoots() {
    let mut af = Airframe::new(&vehicle(0.0), &still(), 1);
    let cmd = FlightCommand {
        vertical: Vertical::Altitude { z_m: -55.0 },
        ..FlightCommand::straight()
    };
    let mut z_min = f64::INFINITY;
    for _ in 0..6000 {
        af.step(&cmd, 0.01);
        let s = af.state();
        assert!(s.climb_rad <= 10f64.to_radians() + 1e-15);
        z_min = z_min.min(s.position.z);
    }
    assert!(z_min >= -55.0 - 1e-9, "overshoot to {z_min}");
    assert!(
        (af.state().position.z + 55.0).abs() < 0.01,
        "z {}",
        af.state().position.z
    );
}

#[test]
fn course_command_turns_without_overshoot() {
    for lag in [0.0, 0.3, 1.0] {
        let mut af = Airframe::new(&vehicle(lag), &still(), 1);
        let target = 90f64.to_radians();
        let cmd = FlightCommand {
            lateral: Lateral::Course { rad: target },
            ..FlightCommand::straight()
        };
        let mut max_heading = f64::MIN;
        for _ in 0..4000 {
            af.step(&cmd, 0.01);
            max_heading = max_heading.max(af.state().heading_rad);
        }
        assert!(
            max_heading <= target + 1e-9,
            "lag {lag}: overshoot {}",
            max_heading.to_degrees()
        );
        assert!(
            angle_diff(af.state().heading_rad, target) < 1e-3,
            "lag {lag}"
        );
    }
}

#[test]
fn course_command_crabs_into_the_wind() {
    let wind = Wind {
        mean: Vec3::new(0.0, -4.0, 0.0),
        gust_sigma_mps: 0.0,
        gust_tau_s: 2.0,
    };
    let mut af = Airframe::new(&vehicle(0.2), &wind, 1);
    let cmd = FlightCommand {
        lateral: Lateral::Course { rad: 0.0 },
        ..FlightCommand::straight()
    };
    af.step(&cmd, 30.0);
    let s = af.state();
    assert!(
        s.course_rad().abs() < 1e-4,
        "ground course {}",
        s.course_rad()
    );
    // Crab angle asin(4/V) to the right (into a wind from the east).
    assert!((s.heading_rad - (4.0 / V_P200).asin()).abs() < 1e-4);
}

#[test]
fn airspeed_changes_at_limited_rate_within_range() {
    let mut af = Airframe::new(&vehicle(0.0), &still(), 1);
    let cmd = FlightCommand::straight().with_airspeed(100.0);
    af.step(&cmd, 2.0);
    assert!((af.state().airspeed_mps - (V_P200 + 2.0)).abs() < 1e-9);
    af.step(&cmd, 60.0);
    assert_eq!(af.state().airspeed_mps, 25.0);
    af.step(&FlightCommand::straight().with_airspeed(0.0), 60.0);
    assert_eq!(af.state().airspeed_mps, 10.0);
}

#[test]
fn gusts_are_deterministic_for_a_seed() {
    let wind = Wind {
        mean: Vec3::new(2.0, 1.0, 0.0),
        gust_sigma_mps: 1.5,
        gust_tau_s: 1.0,
    };
    let run = |seed: u64| -> Vec<AirframeState> {
        let mut af = Airframe::new(&vehicle(0.2), &wind, seed);
        let mut out = Vec::new();
        for i in 0..2000 {
            let cmd = if i < 1000 {
                FlightCommand::course_at(1.0, -30.0)
            } else {
                FlightCommand::turn_rate(-0.2)
            };
            af.step(&cmd, 0.01);
            out.push(*af.state());
        }
        out
    };
    let (a, b, c) = (run(42), run(42), run(43));
    let bits = |s: &AirframeState| {
        [
            s.position.x,
            s.position.y,
            s.position.z,
            s.heading_rad,
            s.ground_velocity.x,
            s.turn_rate_rps,
        ]
        .map(f64::to_bits)
    };
    assert!(
        a.iter().zip(&b).all(|(x, y)| bits(x) == bits(y)),
        "same seed, different states"
    );
    assert!(
        (a[1999].position - c[1999].position).norm() > 0.1,
        "seed has no effect"
    );
    // Gusts move the aircraft off the calm path.
    let mut calm = Airframe::new(
        &vehicle(0.2),
        &Wind {
            gust_sigma_mps: 0.0,
            ..wind
        },
        42,
    );
    calm.step(&FlightCommand::course_at(1.0, -30.0), 10.0);
    assert!((calm.state().position - a[999].position).norm() > 0.1);
}

#[test]
fn gusts_do_not_depend_on_the_step_size() {
    let wind = Wind {
        mean: Vec3::zeros(),
        gust_sigma_mps: 2.0,
        gust_tau_s: 0.5,
    };
    let cmd = FlightCommand::turn_rate(0.1);
    let mut fine = Airframe::new(&vehicle(0.0), &wind, 5);
    let mut coarse = Airframe::new(&vehicle(0.0), &wind, 5);
    fly(&mut fine, &cmd, 20.0, 0.01);
    fly(&mut coarse, &cmd, 20.0, 0.37);
    let d = (fine.state().position - coarse.state().position).norm();
    assert!(d < 1e-9, "{d} m apart");
    assert_eq!(fine.wind().gust(), coarse.wind().gust());
}

#[test]
fn bad_inputs_do_not_poison_the_state() {
    let mut af = Airframe::new(&vehicle(0.0), &still(), 1);
    let before = *af.state();
    af.step(&FlightCommand::straight(), f64::NAN);
    af.step(&FlightCommand::straight(), -1.0);
    assert_eq!(*af.state(), before);
    let nan = FlightCommand {
        lateral: Lateral::Course { rad: f64::NAN },
        vertical: Vertical::Altitude { z_m: f64::INFINITY },
        airspeed_mps: Some(f64::NAN),
    };
    af.step(&nan, 1.0);
    let s = af.state();
    assert!(s.position.iter().all(|c| c.is_finite()));
    assert!(
        (s.position - Vec3::new(150.0 + V_P200, 10.0, -5.0)).norm() < 1e-9,
        "held straight and level"
    );
    let mut v = vehicle(0.0);
    v.max_turn_rate_rps = f64::NAN;
    let err = Airframe::check_vehicle(&v).expect_err("NaN turn rate is invalid");
    assert!(err.to_string().contains("vehicle.max_turn_rate"), "{err}");
    assert!(Airframe::check_vehicle(&vehicle(0.0)).is_ok());
    // A nonsense vehicle still builds and flies without panicking.
    v.climb_angle_limits_rad = (1.0, -1.0);
    v.airspeed_range_mps = (f64::NAN, -3.0);
    let mut odd = Airframe::new(&v, &still(), 1);
    odd.step(&FlightCommand::turn_rate(1.0), 1.0);
    assert!(odd.state().position.iter().all(|c| c.is_finite()));
}

#[test]
fn attitude_banks_right_in_a_right_turn() {
    let mut af = Airframe::new(&vehicle(0.0), &still(), 1);
    af.step(&FlightCommand::turn_rate(18f64.to_radians()), 2.5);
    let s = af.state();
    let expect_bank = (V_P200 * 18f64.to_radians() / 9.80665).atan();
    assert!((s.bank_rad - expect_bank).abs() < 1e-12);
    let q = s.attitude();
    let nose = q * Vec3::x();
    assert!(
        (nose - s.air_velocity() / V_P200).norm() < 1e-12,
        "nose along the air velocity"
    );
    assert!((q * Vec3::y()).z > 0.0, "right wing down");
}
