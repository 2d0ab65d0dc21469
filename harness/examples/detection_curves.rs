//! Draws the detection curves of `docs/beam-model.md`: P(detect) against range
//! for a bright and a dark wall and for wires of 6, 12 and 25 mm, the analytic
//! receiver model beside seeded simulated shots (the same comparison as
//! `bench/tests/beam_detection.rs`, which asserts it within 2 %).
//!
//! `cargo run -p skybench-harness --example detection_curves -- docs/img [png]`
//! (`png`: PNG files instead of SVG, to look at without a browser).

use std::path::PathBuf;

use skybench::beam::receiver::normal_cdf;
use skybench::beam::{Beam, BeamParams};
use skybench::scene::*;
use skybench::world::World;
use skybench_harness::plot::{DetectionCurve, DetectionPlot, draw_detection_plot};

#[path = "../../bench/tests/beam_support/mod.rs"]
mod beam_support;

/// Simulated shots per range point.
const SHOTS: usize = 4000;

fn sensor() -> Sensor {
    let mut s = beam_support::rs400();
    s.noise = RangeNoise::Signal;
    s
}

fn world_of(obstacles: Vec<Obstacle>) -> World {
    World::build_with_meshes(&beam_support::scene(obstacles, None), &|_| {
        Err("no meshes".into())
    })
    .expect("world builds")
}

fn origin() -> Vec3 {
    Vec3::new(0.0, 0.0, -50.0)
}

/// A beam without false alarms (the curves are the echo's), jittered or not.
fn beam(jitter: bool, seed: u64) -> Beam {
    let d = BeamParams::default();
    let p = BeamParams {
        pointing_jitter_rad: if jitter { d.pointing_jitter_rad } else { 0.0 },
        false_alarm_rate: 0.0,
        ..d
    };
    Beam::with_params(&sensor(), p, seed).expect("beam")
}

fn simulated(world: &World, seed: u64) -> f64 {
    let mut b = beam(true, seed);
    let seen = (0..SHOTS)
        .filter(|_| {
            b.fire(
                world,
                &origin(),
                &skybench::frames::body_to_world(0.0, 0.0, 0.0),
            )
            .reported_range_m
            .is_some()
        })
        .count();
    seen as f64 / SHOTS as f64
}

/// P_d of an echo of energy `e` (relative to the reference echo), unstretched.
fn pd_of(b: &Beam, e: f64) -> f64 {
    let rx = b.receiver();
    normal_cdf(rx.reference_snr * e - rx.threshold_snr)
}

fn wire(diameter: f64, range: f64) -> World {
    world_of(vec![beam_support::crossing_wire(diameter, range)])
}

/// The wire's P_d: the cast footprint's power on it against the tilt across it,
/// averaged over the pointing jitter ([`beam_support::wire_pd_model`], which
/// `bench/tests/beam_detection.rs` checks against simulation).
fn wire_model(diameter: f64, range: f64) -> f64 {
    let steady = beam(false, 1);
    let rx = steady.receiver();
    beam_support::wire_pd_model(
        &steady,
        &wire(diameter, range),
        &origin(),
        0.5,
        (rx.threshold_snr, rx.reference_snr),
        401,
    )
}

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let dir = PathBuf::from(std::env::args().nth(1).unwrap_or_else(|| "docs/img".into()));
    let ext = std::env::args().nth(2).unwrap_or_else(|| "svg".into());
    std::fs::create_dir_all(&dir)?;
    let steady = beam(false, 1);
    let mut walls = DetectionPlot {
        title: format!("RS400 walls at normal incidence ({SHOTS} shots a point)"),
        curves: Vec::new(),
    };
    for (label, rho) in [("bright wall ρ 0.9", 0.9), ("dark wall ρ 0.1", 0.1)] {
        let analytic = (5..=180)
            .map(|k| {
                let r = 2.0 * k as f64;
                (r, pd_of(&steady, rho / 0.9 * (360.0 / r).powi(2)))
            })
            .collect();
        let simulated = (1..=36)
            .map(|k| {
                let r = 10.0 * k as f64;
                let w = world_of(vec![beam_support::wall(
                    "wall",
                    rho,
                    Vec3::new(r + 0.5, 0.0, -50.0),
                )]);
                let p = simulated(&w, k);
                println!("{label}: {r} m simulated {p:.3}");
                (r, p)
            })
            .collect();
        walls.curves.push(DetectionCurve {
            label: label.into(),
            analytic,
            simulated,
        });
    }
    draw_detection_plot(&walls, &dir.join(format!("detection-walls.{ext}")))?;
    let mut wires = DetectionPlot {
        title: format!("RS400 wires, ρ 0.5, jittered beam ({SHOTS} shots a point)"),
        curves: Vec::new(),
    };
    for (label, d) in [("6 mm", 0.006), ("12 mm", 0.012), ("25 mm", 0.025)] {
        let ranges: Vec<f64> = (1..=30).map(|k| 10.0 * k as f64).collect();
        let analytic = ranges.iter().map(|&r| (r, wire_model(d, r))).collect();
        let simulated = ranges
            .iter()
            .enumerate()
            .map(|(k, &r)| {
                let p = simulated(&wire(d, r), 50 + k as u64);
                println!(
                    "wire {label}: {r} m simulated {p:.3}, model {:.3}",
                    wire_model(d, r)
                );
                (r, p)
            })
            .collect();
        wires.curves.push(DetectionCurve {
            label: format!("wire {label}"),
            analytic,
            simulated,
        });
    }
    draw_detection_plot(&wires, &dir.join(format!("detection-wires.{ext}")))?;
    println!(
        "wrote {}/detection-walls.{ext} and detection-wires.{ext}",
        dir.display()
    );
    Ok(())
}
