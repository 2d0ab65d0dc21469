//! The probabilistic detector: P(detect) against range (simulated against the
//! analytic receiver model), the data-sheet points, false alarms, truncation, the
//! leading-edge merge, pulse stretching and fixed draws per shot.

use crate::beam_support::*;
use skybench::beam::receiver::{normal_cdf, normal_quantile};
use skybench::beam::{Beam, BeamParams, Detection, FALSE_ALARM_RATE, PD_AT_MAX_RANGE};
use skybench::scene::*;
use skybench::world::World;

fn world_of(obstacles: Vec<Obstacle>) -> World {
    World::build_with_meshes(&scene(obstacles, None), &|_| {
        Err("no meshes in this test".into())
    })
    .expect("world builds")
}

fn origin() -> Vec3 {
    Vec3::new(0.0, 0.0, -50.0)
}

/// The RS400 with the default (SNR-driven) range noise.
fn sensor() -> Sensor {
    let mut s = rs400();
    s.noise = RangeNoise::Signal;
    s
}

fn params(jitter: bool, false_alarm_rate: f64) -> BeamParams {
    let d = BeamParams::default();
    BeamParams {
        pointing_jitter_rad: if jitter { d.pointing_jitter_rad } else { 0.0 },
        false_alarm_rate,
        ..d
    }
}

/// Fraction of `shots` seeded shots along north that report a range.
fn simulated_pd(world: &World, seed: u64, shots: usize) -> f64 {
    let mut beam = Beam::with_params(&sensor(), params(true, 0.0), seed).unwrap();
    let seen = (0..shots)
        .filter(|_| {
            beam.fire(world, &origin(), &north())
                .reported_range_m
                .is_some()
        })
        .count();
    seen as f64 / shots as f64
}

/// The receiver's threshold and reference SNR recomputed from their definitions.
fn calibration() -> (f64, f64) {
    let cells = 360.0 / 1.5; // listening window 2·R_max/c over the pulse width 2·gate/c
    let per_cell = 1.0 - (1.0 - FALSE_ALARM_RATE).powf(1.0 / cells);
    let t = -normal_quantile(per_cell);
    (t, t + normal_quantile(PD_AT_MAX_RANGE))
}

/// Analytic P_d of a wall of reflectivity `rho` filling the footprint at normal incidence.
fn wall_pd(rho: f64, range: f64) -> f64 {
    let (t, snr_ref) = calibration();
    normal_cdf(snr_ref * rho / 0.9 * (360.0 / range).powi(2) - t)
}

#[test]
fn receiver_calibration_is_the_stated_one() {
    let beam = Beam::new(&sensor(), 1).unwrap();
    let (t, snr_ref) = calibration();
    let rx = beam.receiver();
    assert!((rx.threshold_snr - t).abs() < 1e-9 && (rx.reference_snr - snr_ref).abs() < 1e-9);
    assert!((t - 4.92).abs() < 0.01, "T = {t}");
    assert!((normal_cdf(1.959_963_985) - 0.975).abs() < 1e-9);
    // ±1 m is 3σ of the weakest rated echo; strong echoes sit at the floor.
    assert!((rx.range_sigma_m(snr_ref) - 1.0 / 3.0).abs() < 1e-9);
    assert!(rx.range_sigma_m(100.0 * snr_ref) < 0.06);
}

#[test]
fn wall_detection_probability_matches_the_analytic_curve() {
    let shots = 8000;
    for (rho, ranges) in [
        (0.9, vec![250.0, 300.0, 330.0, 345.0, 355.0, 359.0]),
        (
            0.1,
            vec![
                100.0, 115.0, 125.0, 132.0, 138.0, 144.0, 150.0, 160.0, 175.0,
            ],
        ),
    ] {
        for (k, &r) in ranges.iter().enumerate() {
            let world = world_of(vec![wall("wall", rho, Vec3::new(r + 0.5, 0.0, -50.0))]);
            let sim = simulated_pd(&world, 100 + k as u64, shots);
            let model = wall_pd(rho, r);
            eprintln!("ρ {rho} at {r} m: simulated {sim:.4}, analytic {model:.4}");
            assert!(
                (sim - model).abs() < 0.02,
                "ρ {rho} at {r} m: simulated {sim}, analytic {model}"
            );
        }
    }
    // The data sheet's point: 360 m on a bright target at P_d 0.9.
    assert!((wall_pd(0.9, 360.0) - 0.9).abs() < 1e-9);
}

#[test]
fn wire_detection_probability_matches_the_footprint_integral() {
    let shots = 6000;
    for diameter in [0.006, 0.012, 0.025] {
        for (k, r) in (1..=13).map(|k| (k, 20.0 * k as f64 + 20.0)) {
            let world = world_of(vec![crossing_wire(diameter, r)]);
            let steady = Beam::with_params(&sensor(), params(false, 0.0), 1).unwrap();
            let model = wire_pd_model(&steady, &world, &origin(), 0.5, calibration(), 801);
            let sim = simulated_pd(&world, 7 + k, shots);
            eprintln!("wire {diameter} m at {r} m: simulated {sim:.4}, analytic {model:.4}");
            assert!(
                (sim - model).abs() < 0.02,
                "wire {diameter} m at {r} m: simulated {sim}, analytic {model}"
            );
        }
    }
}

/// (reported − true) of `shots` shots at a wall of `rho` `range` away.
fn errors(rho: f64, range: f64, noise: RangeNoise, shots: usize) -> Vec<f64> {
    let world = world_of(vec![wall("wall", rho, Vec3::new(range + 0.5, 0.0, -50.0))]);
    let mut s = sensor();
    s.noise = noise;
    let mut beam = Beam::with_params(&s, params(true, 0.0), 21).unwrap();
    (0..shots)
        .filter_map(|_| {
            let shot = beam.fire(&world, &origin(), &north());
            let t = shot.truth.expect("the wall is always touched");
            Some(shot.reported_range_m? - t.range_m)
        })
        .collect()
}

fn sd(xs: &[f64]) -> f64 {
    let m = xs.iter().sum::<f64>() / xs.len() as f64;
    (xs.iter().map(|x| (x - m).powi(2)).sum::<f64>() / xs.len() as f64).sqrt()
}

#[test]
fn range_noise_grows_as_the_echo_weakens_and_holds_the_band() {
    // The weakest rated echo: ±1 m is its 3σ (truncated just inside ±1 m).
    let weak = errors(0.9, 359.0, RangeNoise::Signal, 6000);
    let s = sd(&weak);
    assert!((0.30..0.345).contains(&s), "σ at 359 m bright: {s}");
    // A strong echo sits near the floor.
    let strong = errors(0.9, 100.0, RangeNoise::Signal, 3000);
    assert!(sd(&strong) < 0.08, "σ at 100 m bright: {}", sd(&strong));
    // Every printed range of every rated echo stays within ±1 m.
    for (rho, r) in [(0.9, 359.0), (0.5, 200.0), (0.1, 120.0), (0.1, 145.0)] {
        for e in errors(rho, r, RangeNoise::Signal, 3000) {
            assert!(e.abs() < 1.0, "ρ {rho} at {r} m: error {e}");
        }
    }
}

#[test]
fn noise_is_truncated_not_clamped() {
    // σ 0.5 m: a clamp would pile 4.6 % of the shots on exactly ±1.00 m.
    for noise in [RangeNoise::Gaussian { sigma_m: 0.5 }, RangeNoise::Signal] {
        let (rho, r) = match noise {
            RangeNoise::Signal => (0.1, 148.0), // σ ≈ 0.5 m at the dark wall's P_d ≈ 0.2
            _ => (0.5, 100.0),
        };
        let e = errors(rho, r, noise, 20_000);
        let on_edge = e.iter().filter(|x| (x.abs() - 1.0).abs() < 0.003).count();
        let near_edge = e
            .iter()
            .filter(|x| (0.95..0.995).contains(&x.abs()))
            .count();
        let inside = e
            .iter()
            .filter(|x| (0.85..0.895).contains(&x.abs()))
            .count();
        assert_eq!(on_edge, 0, "{noise:?}: shots on ±1.00 m");
        assert!(e.iter().all(|x| x.abs() < 1.0), "{noise:?}");
        // The tail runs out smoothly towards the band's edge: no pile-up there.
        assert!(
            near_edge > 0 && near_edge < inside,
            "{noise:?}: {near_edge} near the edge vs {inside} inside ({} shots)",
            e.len()
        );
    }
}

#[test]
fn false_alarms_come_at_their_rate_and_carry_no_truth() {
    let rate = 0.02;
    let s = sensor();
    let mut beam = Beam::with_params(&s, params(true, rate), 5).unwrap();
    let empty = world_of(vec![]);
    let n = 20_000;
    let phantoms: Vec<f64> = (0..n)
        .filter_map(|_| {
            let shot = beam.fire(&empty, &origin(), &north());
            assert_eq!(shot.false_alarm, shot.reported_range_m.is_some());
            assert!(shot.truth.is_none());
            shot.reported_range_m
        })
        .collect();
    let f = phantoms.len() as f64 / n as f64;
    assert!((f - rate).abs() < 0.003, "false-alarm rate {f}");
    let mean = phantoms.iter().sum::<f64>() / phantoms.len() as f64;
    assert!(
        (mean - 180.0).abs() < 20.0,
        "uniform in the window: mean {mean}"
    );
    assert!(phantoms.iter().all(|&r| (0.0..=360.0).contains(&r)));
    // In front of a wall, only a phantom before the echo is reported (first return).
    let world = world_of(vec![wall("wall", 0.9, Vec3::new(100.5, 0.0, -50.0))]);
    let (mut fa, mut echo) = (0, 0);
    for _ in 0..n {
        let shot = beam.fire(&world, &origin(), &north());
        let r = shot.reported_range_m.expect("wall or phantom");
        let t = shot.truth.expect("the wall is touched");
        if shot.false_alarm {
            fa += 1;
            assert!(r < 100.0 && !t.detected, "phantom at {r}: {t:?}");
        } else {
            echo += 1;
            assert!(t.detected && (r - 100.0).abs() < 1.0);
        }
    }
    let f = fa as f64 / n as f64;
    assert!(
        (f - rate * 100.0 / 360.0).abs() < 0.0025,
        "{f} ({echo} echoes)"
    );
    // The default rate is the documented one.
    assert_eq!(BeamParams::default().false_alarm_rate, FALSE_ALARM_RATE);
}

#[test]
fn two_surfaces_inside_the_gate_report_one_of_them() {
    let steady = Beam::with_params(&sensor(), params(false, 0.0), 1).unwrap();
    let step = Beam::with_params(
        &sensor(),
        BeamParams {
            detection: Detection::Threshold,
            ..params(false, 0.0)
        },
        1,
    )
    .unwrap();
    let cast = |beam: &Beam, near_rho: f64, far_rho: f64| {
        let world = world_of(vec![
            edge_box(near_rho, 150.0),
            wall("behind", far_rho, Vec3::new(150.8 + 0.5, 0.0, -50.0)),
        ]);
        let e = beam.cast(&world, &origin(), &Vec3::x());
        assert_eq!(
            e.groups.as_slice().len(),
            1,
            "one echo: 0.8 m < the 1.5 m gate"
        );
        e.truth.expect("both surfaces touched")
    };
    // Equal halves: the leading edge belongs to the nearer surface.
    let t = cast(&steady, 0.9, 0.9);
    assert!(
        &*t.obstacle_name == "edge" && (t.range_m - 150.0).abs() < 0.02,
        "{t:?}"
    );
    // A dark near half does not reach the discriminator's level: the far wall is timed.
    let t = cast(&steady, 0.05, 0.9);
    assert!(
        &*t.obstacle_name == "behind" && (t.range_m - 150.8).abs() < 0.02,
        "{t:?}"
    );
    // The old step reported a power-weighted point between the two, where nothing is.
    let t = cast(&step, 0.9, 0.9);
    assert!(t.range_m > 150.1 && t.range_m < 150.7, "{t:?}");
}

/// Range at which a steady beam's echo on `world_at(range)` falls to P_d ½ (1 m steps).
fn half_pd_range(world_at: impl Fn(f64) -> (World, Vec3, Vec3)) -> f64 {
    let beam = Beam::with_params(&sensor(), params(false, 0.0), 1).unwrap();
    (20..400)
        .map(|r| r as f64)
        .find(|&r| {
            let (world, o, d) = world_at(r);
            beam.cast(&world, &o, &d)
                .truth
                .is_none_or(|t| t.p_detect < 0.5)
        })
        .unwrap_or(400.0)
}

#[test]
fn grazing_incidence_stretches_the_pulse_and_shortens_the_range() {
    let incidence = 89f64.to_radians();
    let grazing = 0.5 * std::f64::consts::PI - incidence;
    // Flat ground (top face at z = 0), the beam pitched down by the grazing angle.
    let ground = |range: f64| {
        let h = range * grazing.sin();
        let world = world_of(vec![obstacle(
            "ground",
            0.9,
            ObstacleShape::Box {
                half_extents_m: Vec3::new(500.0, 50.0, 1.0),
            },
            Vec3::new(0.0, 0.0, 1.0),
        )]);
        let dir = Vec3::new(grazing.cos(), 0.0, grazing.sin());
        (world, Vec3::new(0.0, 0.0, -h), dir)
    };
    let beam = Beam::with_params(&sensor(), params(false, 0.0), 1).unwrap();
    let (world, o, d) = ground(200.0);
    let e = beam.cast(&world, &o, &d);
    let g = e.groups.as_slice()[0];
    // 10 cm of footprint across a 1° slope: ≈ 5.7 m of range spread (rms ≈ ¼ of it).
    assert!(g.spread_m > 0.2, "rms spread {}", g.spread_m);
    let unstretched = beam.receiver().reference_snr * g.return_power;
    assert!(g.snr < 0.9 * unstretched, "peak {} vs {unstretched}", g.snr);
    // The same echo energy at normal incidence (a wall of ρ·cos i) reaches farther.
    let equivalent = 0.9 * incidence.cos();
    let normal = |range: f64| {
        let w = world_of(vec![wall(
            "wall",
            equivalent,
            Vec3::new(range + 0.5, 0.0, -50.0),
        )]);
        (w, origin(), Vec3::x())
    };
    let (r_graze, r_normal) = (half_pd_range(ground), half_pd_range(normal));
    eprintln!("P_d ½ at {r_graze} m grazing (89°), {r_normal} m normal");
    // Measured: 51 m against 54 m (the footprint is small that close: 3 cm, 1.5 m of spread).
    assert!(r_graze < 0.97 * r_normal, "{r_graze} vs {r_normal}");
}

#[test]
fn same_seed_same_shots_and_a_fixed_number_of_draws() {
    let s = sensor();
    let wall_world = world_of(vec![wall("wall", 0.1, Vec3::new(140.5, 0.0, -50.0))]);
    let empty = world_of(vec![]);
    let run = |seed, first: &World| {
        let mut b = Beam::with_params(&s, params(true, 0.01), seed).unwrap();
        let mut shots = vec![b.fire(first, &origin(), &north())];
        shots.extend((0..300).map(|_| b.fire(&wall_world, &origin(), &north())));
        shots
    };
    let a = run(1, &wall_world);
    assert_eq!(a, run(1, &wall_world), "same seed, same shots");
    // A miss draws as many numbers as a hit: the shots after it are the same.
    let b = run(1, &empty);
    assert_eq!(a[1..], b[1..]);
    let c = run(2, &wall_world);
    assert_ne!(
        a.iter().map(|s| s.reported_range_m).collect::<Vec<_>>(),
        c.iter().map(|s| s.reported_range_m).collect::<Vec<_>>()
    );
    // P_d ≈ 0.6 there: detection is a probability, not a step.
    let seen = a.iter().filter(|s| s.reported_range_m.is_some()).count();
    assert!((100..280).contains(&seen), "{seen}/301 seen");
}

#[test]
fn bad_detector_parameters_are_refused_by_name() {
    let s = sensor();
    for (field, p) in [
        (
            "false_alarm_rate",
            BeamParams {
                false_alarm_rate: f64::NAN,
                ..BeamParams::default()
            },
        ),
        (
            "false_alarm_rate",
            BeamParams {
                false_alarm_rate: 1.0,
                ..BeamParams::default()
            },
        ),
        (
            "pd_at_max_range",
            BeamParams {
                pd_at_max_range: 1.0,
                ..BeamParams::default()
            },
        ),
        (
            "pd_at_max_range",
            BeamParams {
                pd_at_max_range: f64::INFINITY,
                ..BeamParams::default()
            },
        ),
        (
            "range_sigma_floor_m",
            BeamParams {
                range_sigma_floor_m: -0.1,
                ..BeamParams::default()
            },
        ),
    ] {
        let err = Beam::with_params(&s, p, 1).unwrap_err().to_string();
        assert!(err.contains(field), "{field}: {err}");
    }
    // Degenerate but legal values still give finite shots.
    let mut s = sensor();
    s.accuracy_m = 0.0;
    let mut beam = Beam::with_params(
        &s,
        BeamParams {
            range_gate_m: 0.0,
            ..BeamParams::default()
        },
        1,
    )
    .unwrap();
    let world = world_of(vec![wall("wall", 0.0, Vec3::new(50.5, 0.0, -50.0))]);
    for _ in 0..50 {
        let shot = beam.fire(&world, &origin(), &north());
        let t = shot.truth.expect("touched");
        assert!(t.snr.is_finite() && t.p_detect.is_finite() && t.range_m.is_finite());
        if let Some(r) = shot.reported_range_m {
            assert!(r.is_finite());
        }
    }
}

#[test]
fn scene_noise_defaults_to_the_signal_model_and_explicit_choices_keep_their_meaning() {
    let load = |sensor: &str| {
        let text = format!(
            "name = \"n\"\nduration_s = 1\n[vehicle]\nposition_m = [0, 0, -50]\n{sensor}\n\
             [[mission.waypoints]]\nposition_m = [100, 0, -50]\n"
        );
        skybench::scene::load_str(&text, "n.toml", std::path::Path::new("."))
            .map(|s| s.sensor.noise)
            .map_err(|e| e.to_string())
    };
    assert_eq!(load(""), Ok(RangeNoise::Signal));
    assert_eq!(
        load("[sensor.noise]\nmodel = \"signal\""),
        Ok(RangeNoise::Signal)
    );
    assert_eq!(
        load("[sensor.noise]\nsigma_m = 0.2"),
        Ok(RangeNoise::Gaussian { sigma_m: 0.2 })
    );
    assert_eq!(
        load("[sensor.noise]\nmodel = \"gaussian\""),
        Ok(RangeNoise::Gaussian { sigma_m: 0.33 })
    );
    assert_eq!(
        load("[sensor.noise]\nmodel = \"uniform\""),
        Ok(RangeNoise::Uniform)
    );
    assert_eq!(
        load("[sensor.noise]\nmodel = \"none\""),
        Ok(RangeNoise::None)
    );
    let err = load("[sensor.noise]\nmodel = \"signal\"\nsigma_m = 0.2").unwrap_err();
    assert!(err.contains("sensor.noise.sigma_m"), "{err}");
}
