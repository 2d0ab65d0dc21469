//! Thin targets converge: the default beam (37 samples, cells refined where the
//! footprint straddles a silhouette) against a 4096-sample reference, for wires
//! of 3–25 mm and box edges at 20–360 m, and a mast's edge.
//!
//! Both beams fire the same seeded shots (same jitter, same noise draws), from a
//! grid of lateral offsets across the target, so P(detect) lies between 0 and 1
//! where it matters. The table in `docs/beam-model.md` ("Thin wires") is this
//! test's output (`cargo test -p skybench --test integration beam_convergence -- --nocapture`).

use crate::beam_support::*;
use skybench::beam::{Beam, BeamParams, Footprint, footprint_diameter_m};
use skybench::scene::*;
use skybench::world::World;

/// Ranges of the grid, metres (20 m to the rated 360 m).
/// (The last is just inside the 360 m window: a target exactly at R_max is not cast.)
const RANGES: [f64; 8] = [20.0, 50.0, 100.0, 150.0, 200.0, 250.0, 300.0, 359.0];
/// Shots per target and range.
const SHOTS: usize = 400;

/// The beam under test: the scene default sensor and constants.
fn model() -> Beam {
    // SKYBENCH_REFINE=n overrides `refine_split` (0: no refinement), to measure
    // what the refinement buys (docs/beam-model.md, "Thin wires").
    let defaults = BeamParams::default();
    let refine_split = std::env::var("SKYBENCH_REFINE")
        .ok()
        .and_then(|s| s.parse().ok())
        .unwrap_or(defaults.refine_split);
    Beam::with_params(
        &rs400(),
        BeamParams {
            refine_split,
            ..defaults
        },
        7,
    )
    .unwrap()
}

/// The reference: 4096 samples, no refinement, same seed.
fn reference() -> Beam {
    let mut s = rs400();
    s.sub_rays = 4096;
    Beam::with_params(
        &s,
        BeamParams {
            refine_split: 0,
            ..BeamParams::default()
        },
        7,
    )
    .unwrap()
}

/// A horizontal wire across the beam (east–west), `range` m north of the sensor at 50 m height.
fn wire_world(diameter: f64, range: f64) -> World {
    let wire = obstacle(
        "wire",
        0.5,
        ObstacleShape::Wire {
            from_m: Vec3::new(0.0, -60.0, 0.0),
            to_m: Vec3::new(0.0, 60.0, 0.0),
            diameter_m: diameter,
        },
        Vec3::new(range, 0.0, -50.0),
    );
    World::build(&scene(vec![wire], None)).unwrap()
}

/// A box whose west face stands `range` m north of the sensor, its vertical edge on the beam line (east = 0).
fn edge_world(rho: f64, range: f64) -> World {
    let slab = obstacle(
        "slab",
        rho,
        ObstacleShape::Box {
            half_extents_m: Vec3::new(0.5, 20.0, 20.0),
        },
        Vec3::new(range + 0.5, 20.0, -50.0),
    );
    World::build(&scene(vec![slab], None)).unwrap()
}

/// Sensor positions of the ensemble: ±`half` metres along `across` (the direction
/// across the target's silhouette) from the target line, 50 m up.
fn offsets(half: f64, across: Vec3) -> impl Iterator<Item = Vec3> {
    (0..SHOTS).map(move |i| {
        Vec3::new(0.0, 0.0, -50.0) + across * (-half + 2.0 * half * (i as f64 + 0.5) / SHOTS as f64)
    })
}

/// (P(detect), mean reported range over the detected shots) of `beam` firing north from each offset.
fn ensemble(beam: &mut Beam, world: &World, half: f64, across: Vec3) -> (f64, Option<f64>) {
    let (mut seen, mut sum) = (0usize, 0.0);
    for at in offsets(half, across) {
        let shot = beam.fire(world, &at, &north());
        if let Some(r) = shot.reported_range_m {
            seen += 1;
            sum += r;
        }
    }
    (
        seen as f64 / SHOTS as f64,
        (seen > 0).then(|| sum / seen as f64),
    )
}

/// Mean over the ensemble (no jitter) of the footprint's hit weight and of its
/// power-weighted range, w·cos/R² weighting (the moments every detector uses).
fn moments(beam: &Beam, world: &World, half: f64, across: Vec3) -> (f64, f64) {
    let mut fp = Footprint::default();
    let (mut weight, mut range, mut n) = (0.0, 0.0, 0usize);
    for at in offsets(half, across) {
        beam.footprint_into(world, &at, &Vec3::x(), &mut fp);
        let w: f64 = fp.hits.iter().map(|h| h.weight).sum();
        let p: f64 = fp
            .hits
            .iter()
            .map(|h| h.weight * h.cos_incidence / (h.range_m * h.range_m))
            .sum();
        weight += w;
        if p > 0.0 {
            let pr: f64 = fp
                .hits
                .iter()
                .map(|h| h.weight * h.cos_incidence / h.range_m)
                .sum();
            range += pr / p;
            n += 1;
        }
    }
    (
        weight / SHOTS as f64,
        if n > 0 { range / n as f64 } else { 0.0 },
    )
}

/// One target at one range: the model against the reference, printed and checked.
fn compare(
    label: &str,
    range: f64,
    world: &World,
    (half, across): (f64, Vec3),
    failures: &mut Vec<String>,
) {
    let (mut m, mut r) = (model(), reference());
    let (pm, rm) = ensemble(&mut m, world, half, across);
    let (pr, rr) = ensemble(&mut r, world, half, across);
    let (wm, qm) = moments(&m, world, half, across);
    let (wr, qr) = moments(&r, world, half, across);
    let show = |x: Option<f64>| x.map_or("—".to_string(), |x| format!("{x:.2}"));
    println!(
        "| {label} | {range:.0} | {pm:.4} | {pr:.4} | {} | {} | {wm:.5} | {wr:.5} |",
        show(rm),
        show(rr)
    );
    if (pm - pr).abs() > 0.01 {
        failures.push(format!(
            "{label} at {range} m: P(detect) {pm} vs reference {pr}"
        ));
    }
    if let (Some(a), Some(b)) = (rm, rr)
        && (a - b).abs() > 0.01 * range
    {
        failures.push(format!(
            "{label} at {range} m: mean range {a} vs reference {b}"
        ));
    }
    // The footprint moments themselves: hit weight within 1 % of the reference's
    // (relative, or 2e-4 of the beam for the faintest wires), range within 1 %.
    if (wm - wr).abs() > (0.01 * wr).max(2e-4) {
        failures.push(format!(
            "{label} at {range} m: hit weight {wm} vs reference {wr}"
        ));
    }
    if (qm - qr).abs() > 0.01 * range {
        failures.push(format!(
            "{label} at {range} m: power-weighted range {qm} vs reference {qr}"
        ));
    }
}

#[test]
fn thin_wires_converge_to_the_reference() {
    println!(
        "| target | range m | P model | P ref | mean R model | mean R ref | weight model | weight ref |"
    );
    let mut failures = Vec::new();
    for d in [0.003, 0.006, 0.012, 0.025] {
        for range in RANGES {
            let half = footprint_diameter_m(&rs400(), range) * 0.6 + d;
            compare(
                &format!("wire {:.0} mm", d * 1e3),
                range,
                &wire_world(d, range),
                (half, Vec3::z()),
                &mut failures,
            );
        }
    }
    assert!(failures.is_empty(), "{failures:#?}");
}

#[test]
fn box_edges_converge_to_the_reference() {
    println!(
        "| target | range m | P model | P ref | mean R model | mean R ref | weight model | weight ref |"
    );
    let mut failures = Vec::new();
    for rho in [0.9, 0.3] {
        for range in RANGES {
            let half = footprint_diameter_m(&rs400(), range) * 0.6;
            compare(
                &format!("edge ρ {rho}"),
                range,
                &edge_world(rho, range),
                (half, Vec3::y()),
                &mut failures,
            );
        }
    }
    assert!(failures.is_empty(), "{failures:#?}");
}

/// A vertical mast (parry cylinder, 0.4 m radius, ρ 0.3) whose silhouette edge the
/// ensemble straddles: refined by the segment test as a wire is, but thick.
fn mast_world(range: f64) -> World {
    let mast = obstacle(
        "mast",
        0.3,
        ObstacleShape::Cylinder {
            radius_m: 0.4,
            half_height_m: 30.0,
        },
        Vec3::new(range + 0.4, 0.4, -30.0),
    );
    World::build(&scene(vec![mast], None)).unwrap()
}

#[test]
fn mast_edges_converge_to_the_reference() {
    println!(
        "| target | range m | P model | P ref | mean R model | mean R ref | weight model | weight ref |"
    );
    let mut failures = Vec::new();
    for range in [50.0, 100.0] {
        let half = footprint_diameter_m(&rs400(), range) * 0.6;
        compare(
            "mast edge",
            range,
            &mast_world(range),
            (half, Vec3::y()),
            &mut failures,
        );
    }
    assert!(failures.is_empty(), "{failures:#?}");
}
