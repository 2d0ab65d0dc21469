//! Criterion bench: RS400 beam shots per second over a 1,002,528-triangle terrain.
//!
//! Side by side, all on the same shots (a vehicle circling 40–65 m above a noisy
//! 709 × 709-sample terrain, beam 10° down, so nearly every beam hits at
//! ≈ 200–300 m), with the default sensor (37 cells, refined where the footprint
//! straddles a silhouette): one parry ray per shot (the central ray alone), every
//! one of the 37 sub-rays cast alone through rapier's query pipeline (no
//! refinement), the 37 cells' candidate cast without refinement, the
//! footprint alone (`Beam::footprint_into`: one fat traversal per shot, 4-wide
//! triangle tests, refinement), a whole shot (footprint + detection) and
//! `Beam::fire` (jitter + shot + noise); and the build of the beam's four-wide
//! tree over the terrain (`beam_world/wide_bvh_build`). Issue 14's target: `fire` ≥ 1,000,000
//! shots/s on one core. Run with
//! `cargo bench -p skybench-benches --bench beam -- --warm-up-time 1 --measurement-time 4`;
//! figures and how to compare on a noisy machine: `docs/beam-model.md` ("Throughput").

use std::hint::black_box;
use std::time::Duration;

use criterion::{Criterion, Throughput, criterion_group, criterion_main};
use nix::time::{ClockId, clock_gettime};
use parry3d::query::{Ray, RayCast};
use skybench::beam::{Beam, BeamParams, CastMethod, Footprint};
use skybench::frames::to_glam;
use skybench::scene::Vec3;
use skybench::world::World;
use skybench::world::query::WideBvh;

#[path = "../tests/beam_support/mod.rs"]
mod beam_support;

use beam_support::bench_flight_poses as poses;

/// Beam origins and directions for the poses.
fn flight(beam: &Beam, n: usize) -> Vec<(Vec3, Vec3)> {
    poses(n)
        .iter()
        .map(|(p, q)| skybench::beam::beam_ray(p, q, beam.sensor()))
        .collect()
}

fn bench_beam(c: &mut Criterion) {
    let (sensor, world) = beam_support::bench_terrain();
    let fast = Beam::with_params(
        &sensor,
        BeamParams {
            method: CastMethod::Candidates,
            ..BeamParams::default()
        },
        1,
    )
    .expect("beam");
    // The baselines of issue 14: the 37 sub-rays one by one, and the candidate
    // cast of the 37 cells without refinement.
    let slow = Beam::with_params(
        &sensor,
        BeamParams {
            method: CastMethod::PerSubRay,
            refine_split: 0,
            ..BeamParams::default()
        },
        1,
    )
    .expect("beam");
    let plain = beam_support::unrefined_beam(&sensor);
    let shots = flight(&fast, 20_000);
    let mesh_view = world.obstacles().next().expect("terrain");
    let mesh = mesh_view.shape.as_trimesh().expect("terrain is a trimesh");
    eprintln!(
        "terrain: {} triangles, {} sub-rays",
        mesh.indices().len(),
        fast.layout().len()
    );
    let hit = shots
        .iter()
        .step_by(50)
        .filter(|(o, d)| fast.cast(&world, o, d).truth.is_some())
        .count();
    eprintln!(
        "shots touching terrain: {:.0} %",
        100.0 * hit as f64 / (shots.len() / 50) as f64
    );
    // How many footprints straddle a silhouette or a depth step (and are refined).
    let refined = shots
        .iter()
        .step_by(10)
        .filter(|(o, d)| fast.footprint(&world, o, d).samples > fast.layout().len())
        .count();
    eprintln!(
        "refined footprints: {:.2} % ({refined} of {})",
        100.0 * refined as f64 / (shots.len() / 10) as f64,
        shots.len() / 10
    );

    // How many footprints lie wholly inside one triangle (integrated on its plane).
    let mut lanes = skybench::world::query::SubHits::default();
    let max_toi = sensor.max_range_m as f32;
    let planes = shots
        .iter()
        .step_by(10)
        .filter(|(o, d)| {
            skybench::world::query::cast_bundle_or_plane(
                &world,
                &fast.sub_rays(o, d),
                max_toi,
                &mut lanes,
            )
            .is_some()
        })
        .count();
    eprintln!(
        "footprints inside one triangle: {:.1} % ({planes} of {})",
        100.0 * planes as f64 / (shots.len() / 10) as f64,
        shots.len() / 10
    );

    thread_cpu_passes(&world, mesh, &shots, &plain, &fast, &sensor);

    let mut g = c.benchmark_group("beam");
    g.throughput(Throughput::Elements(1));
    let mut i = 0usize;
    g.bench_function("single_parry_ray", |b| {
        b.iter(|| {
            i = (i + 1) % shots.len();
            let (o, d) = &shots[i];
            let ray = Ray::new(to_glam(o), to_glam(d));
            black_box(mesh.cast_local_ray(&ray, 360.0, true))
        })
    });
    let mut i = 0usize;
    g.bench_function("shot_per_sub_ray", |b| {
        b.iter(|| {
            i = (i + 1) % shots.len();
            let (o, d) = &shots[i];
            black_box(slow.cast(&world, o, d))
        })
    });
    let mut i = 0usize;
    let mut footprint = Footprint::default();
    g.bench_function("footprint_unrefined", |b| {
        b.iter(|| {
            i = (i + 1) % shots.len();
            let (o, d) = &shots[i];
            plain.footprint_into(&world, o, d, &mut footprint);
            black_box(footprint.hits.len())
        })
    });
    let mut i = 0usize;
    g.bench_function("footprint_candidates", |b| {
        b.iter(|| {
            i = (i + 1) % shots.len();
            let (o, d) = &shots[i];
            fast.footprint_into(&world, o, d, &mut footprint);
            black_box(footprint.hits.len())
        })
    });
    let mut i = 0usize;
    g.bench_function("shot_candidates", |b| {
        b.iter(|| {
            i = (i + 1) % shots.len();
            let (o, d) = &shots[i];
            black_box(fast.cast(&world, o, d))
        })
    });
    let mut beam = Beam::new(&sensor, 7).expect("beam");
    let path = poses(20_000);
    let mut i = 0usize;
    g.bench_function("fire_candidates", |b| {
        b.iter(|| {
            i = (i + 1) % path.len();
            let (pos, q) = &path[i];
            black_box(beam.fire(&world, pos, q))
        })
    });
    // The same shots without the plane shortcut: every echo from its sub-rays' lanes.
    let mut sampled = beam_support::sampled_beam(&sensor, 7);
    let mut i = 0usize;
    g.bench_function("fire_sampled", |b| {
        b.iter(|| {
            i = (i + 1) % path.len();
            let (pos, q) = &path[i];
            black_box(sampled.fire(&world, pos, q))
        })
    });
    g.finish();

    // What the world build adds for the candidate cast: the beam's four-wide tree
    // over the terrain's triangles (built once a run).
    let mut g = c.benchmark_group("beam_world");
    g.sample_size(10);
    g.throughput(Throughput::Elements(mesh.indices().len() as u64));
    g.bench_function("wide_bvh_build", |b| {
        b.iter(|| black_box(WideBvh::of_trimesh(mesh).map(|t| t.len())))
    });
    g.finish();
}

/// Whole passes over the flight timed in thread CPU time, the fastest of five kept:
/// on the shared two-core machine criterion's wall clock also counts the other
/// jobs' time slices, so A/B comparisons use these lines (and their ratio to the
/// single ray of the same run).
fn thread_cpu_passes(
    world: &World,
    mesh: &parry3d::shape::TriMesh,
    shots: &[(Vec3, Vec3)],
    plain: &Beam,
    fast: &Beam,
    sensor: &skybench::scene::Sensor,
) {
    let thread_cpu =
        || clock_gettime(ClockId::CLOCK_THREAD_CPUTIME_ID).map_or(Duration::ZERO, Duration::from);
    let best_of = |f: &mut dyn FnMut()| {
        (0..5)
            .map(|_| {
                let t0 = thread_cpu();
                f();
                (thread_cpu() - t0).as_nanos() as f64 / shots.len() as f64
            })
            .fold(f64::INFINITY, f64::min)
    };
    let ray = best_of(&mut || {
        for (o, d) in shots {
            let ray = Ray::new(to_glam(o), to_glam(d));
            black_box(mesh.cast_local_ray(&ray, 360.0, true));
        }
    });
    let mut footprint = Footprint::default();
    let unrefined = best_of(&mut || {
        for (o, d) in shots {
            plain.footprint_into(world, o, d, &mut footprint);
            black_box(footprint.hits.len());
        }
    });
    let refined = best_of(&mut || {
        for (o, d) in shots {
            fast.footprint_into(world, o, d, &mut footprint);
            black_box(footprint.hits.len());
        }
    });
    let shot = best_of(&mut || {
        for (o, d) in shots {
            black_box(fast.cast(world, o, d));
        }
    });
    let path = poses(shots.len());
    let mut beam = Beam::new(sensor, 7).expect("beam");
    let fire = best_of(&mut || {
        for (p, q) in &path {
            black_box(beam.fire(world, p, q));
        }
    });
    let mut sampled = beam_support::sampled_beam(sensor, 7);
    let fire_sampled = best_of(&mut || {
        for (p, q) in &path {
            black_box(sampled.fire(world, p, q));
        }
    });
    eprintln!(
        "thread CPU, fastest of 5 passes over {} shots:",
        shots.len()
    );
    for (what, ns) in [
        ("single parry ray", ray),
        ("footprint, unrefined", unrefined),
        ("footprint, default", refined),
        ("shot (Beam::cast)", shot),
        ("Beam::fire", fire),
        ("Beam::fire, no plane shortcut", fire_sampled),
    ] {
        eprintln!(
            "  {what:22} {ns:7.0} ns  {:6.0} k/s  {:5.2} single rays",
            1e6 / ns,
            ns / ray
        );
    }
}

criterion_group!(benches, bench_beam);
criterion_main!(benches);
