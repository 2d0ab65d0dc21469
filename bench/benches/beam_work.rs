//! Work per beam shot in instructions, for A/B comparisons on a shared machine:
//! timing there moves with the neighbours' load, instruction counts do not.
//! Runs one kind of shot over the benches' 1M-triangle terrain flight inside
//! `measured` (never inlined) so that callgrind can count it alone:
//!
//! ```text
//! cargo bench -p skybench-benches --bench beam_work --no-run
//! valgrind --tool=callgrind --toggle-collect='*beam_work::measured*' \
//!     --callgrind-out-file=/tmp/cg.out target/release/deps/beam_work-HASH fire 2000
//! ```
//!
//! Ir / shots is the count (`callgrind_annotate /tmp/cg.out | head`); `--time P`
//! after the count prints the fastest of P passes in ns a shot. Kinds:
//! `none` (the loop alone), `ray` (one parry ray), `unrefined`, `footprint`, `refined` (the footprint,
//! on the shots that are refined only), `cast`, `fire`, `sampled` (`fire` without the
//! plane shortcut: every echo from its sub-rays' lanes), `plane` and `sampled-plane`
//! (both on the shots inside one triangle only; unjittered, so a few jitter out),
//! `fire-refined` (`fire` on the refined shots only; unjittered, likewise),
//! `fire-rest` (`fire` on the shots neither inside one triangle nor refined). It counts
//! work, not cache misses: timings still come from the `beam` bench.

use std::hint::black_box;

use skybench::beam::{Beam, Footprint};
use skybench::frames::to_glam;

#[path = "../tests/beam_support/mod.rs"]
mod beam_support;

type Pose = (skybench::scene::Vec3, nalgebra::UnitQuaternion<f64>);
type Shot = (skybench::scene::Vec3, skybench::scene::Vec3);

#[inline(never)]
fn measured(
    kind: &str,
    poses: &[Pose],
    shots: &[Shot],
    world: &skybench::world::World,
    beam: &mut Beam,
    plain: &Beam,
) {
    let mut footprint = Footprint::default();
    let mesh_view = world.obstacles().next().expect("terrain");
    let mesh = mesh_view.shape.as_trimesh().expect("terrain is a trimesh");
    for ((o, d), (p, q)) in shots.iter().zip(poses) {
        match kind {
            "ray" => {
                let ray = parry3d::query::Ray::new(to_glam(o), to_glam(d));
                black_box(parry3d::query::RayCast::cast_local_ray(
                    mesh, &ray, 360.0, true,
                ));
            }
            "unrefined" => {
                plain.footprint_into(world, o, d, &mut footprint);
                black_box(footprint.hits.len());
            }
            "footprint" | "refined" => {
                beam.footprint_into(world, o, d, &mut footprint);
                black_box(footprint.hits.len());
            }
            "none" => {}
            "cast" => {
                black_box(beam.cast(world, o, d));
            }
            _ => {
                black_box(beam.fire(world, p, q));
            }
        }
    }
}

fn main() {
    let mut args = std::env::args()
        .skip(1)
        .filter(|a| a != "--bench")
        .take_while(|a| a != "--time");
    let kind = args.next().unwrap_or_else(|| "fire".into());
    let n = args.next().and_then(|s| s.parse().ok()).unwrap_or(2000);
    let (sensor, world) = beam_support::bench_terrain();
    let mut beam = if kind.starts_with("sampled") {
        beam_support::sampled_beam(&sensor, 7)
    } else {
        Beam::new(&sensor, 7).expect("beam")
    };
    let plain = beam_support::unrefined_beam(&sensor);
    let mut poses = beam_support::bench_flight_poses(n);
    let mut shots: Vec<Shot> = poses
        .iter()
        .map(|(p, q)| skybench::beam::beam_ray(p, q, beam.sensor()))
        .collect();
    let max_toi = beam.sensor().max_range_m as f32;
    // Whether a shot's footprint straddles a silhouette or a depth step (is refined),
    // and whether it lies inside one triangle (the plane shortcut's).
    let refined = |o, d| beam.footprint(&world, o, d).samples > beam.layout().len();
    let mut lanes = skybench::world::query::SubHits::default();
    let mut on_one_triangle = |o, d| {
        let bundle = beam.sub_rays(o, d);
        skybench::world::query::cast_bundle_or_plane(&world, &bundle, max_toi, &mut lanes).is_some()
    };
    let keep: Option<Vec<bool>> = match kind.as_str() {
        "refined" | "fire-refined" => Some(shots.iter().map(|(o, d)| refined(o, d)).collect()),
        "plane" | "sampled-plane" => {
            Some(shots.iter().map(|(o, d)| on_one_triangle(o, d)).collect())
        }
        "fire-rest" => Some(
            shots
                .iter()
                .map(|(o, d)| !on_one_triangle(o, d) && !refined(o, d))
                .collect(),
        ),
        _ => None,
    };
    if let Some(keep) = keep {
        let mut k = keep.iter();
        poses.retain(|_| *k.next().unwrap_or(&false));
        let mut k = keep.iter();
        shots.retain(|_| *k.next().unwrap_or(&false));
    }
    // `--time P`: the fastest of P passes in wall time per shot, for A/B runs of
    // two builds alternated (the work itself is counted by callgrind).
    let passes: usize = std::env::args()
        .skip_while(|a| a != "--time")
        .nth(1)
        .and_then(|s| s.parse().ok())
        .unwrap_or(1);
    let mut fastest = f64::INFINITY;
    for _ in 0..passes {
        let start = std::time::Instant::now();
        measured(&kind, &poses, &shots, &world, &mut beam, &plain);
        fastest = fastest.min(start.elapsed().as_secs_f64());
    }
    eprintln!(
        "{kind}: {} shots, fastest of {passes} passes {:.0} ns a shot",
        shots.len(),
        fastest * 1e9 / shots.len().max(1) as f64
    );
}
