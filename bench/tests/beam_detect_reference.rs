//! The fast detector against a plain reference: `Beam::echo_groups` and
//! `Beam::detect` must give what the documented model gives, computed the
//! straightforward way (the multi-pass detector as it was before its single-echo
//! fast path, kept here verbatim in its arithmetic), on terrain shots, walls at
//! several incidences, two surfaces in one gate, wires and random footprints that
//! exercise the rare paths (many echoes, many obstacles, black targets).

use crate::beam_support::*;
use rand::{RngExt, SeedableRng};
use rand_chacha::ChaCha8Rng;
use skybench::beam::receiver::normal_cdf;
use skybench::beam::{
    Beam, BeamParams, CFD_FRACTION, Detection, EchoGroup, Footprint, FootprintHit, MAX_ECHOES,
    MIN_POWER_RANGE_M,
};
use skybench::scene::*;
use skybench::world::World;

/// 2·√(2·ln 2): FWHM of a Gaussian over its standard deviation.
const FWHM_PER_SIGMA: f64 = 2.354_820_045_030_949;
/// Distinct obstacles tracked within one echo (the detector's limit).
const MAX_SURFACES: usize = 4;
/// Location weight of a zero-power hit (the detector's).
const TINY: f64 = 1e-200;

/// Power moments of a set of hits, ranges relative to the echo's nearest hit.
#[derive(Debug, Clone, Copy)]
struct Moments {
    obstacle: usize,
    energy: f64,
    sum: f64,
    first: f64,
    second: f64,
    point: Vec3,
    weight: f64,
    near: f64,
    far: f64,
    count: u32,
}

impl Moments {
    fn new(obstacle: usize) -> Self {
        Moments {
            obstacle,
            energy: 0.0,
            sum: 0.0,
            first: 0.0,
            second: 0.0,
            point: Vec3::zeros(),
            weight: 0.0,
            near: f64::INFINITY,
            far: f64::NEG_INFINITY,
            count: 0,
        }
    }

    fn add(&mut self, x: f64, d: f64, point: &Vec3, weight: f64) {
        let l = x + TINY;
        self.energy += x;
        self.sum += l;
        self.first += l * d;
        self.second += l * d * d;
        self.point += point * l;
        self.weight += weight;
        self.near = self.near.min(d);
        self.far = self.far.max(d);
        self.count += 1;
    }

    fn merge(&mut self, o: &Moments) {
        self.energy += o.energy;
        self.sum += o.sum;
        self.first += o.first;
        self.second += o.second;
        self.point += o.point;
        self.weight += o.weight;
        self.near = self.near.min(o.near);
        self.far = self.far.max(o.far);
        self.count += o.count;
    }

    fn stats(&self) -> (f64, f64, Vec3) {
        let n = if self.sum > 0.0 { self.sum } else { 1.0 };
        let mean = self.first / n;
        (
            mean,
            (self.second / n - mean * mean).max(0.0),
            self.point / n,
        )
    }
}

/// The reference detector: sort-free grouping, one full pass per echo, every
/// statistic recomputed where it is used, Φ from libm's erfc.
fn reference_groups(beam: &Beam, world: &World, footprint: &Footprint) -> Vec<EchoGroup> {
    let hits = &footprint.hits;
    let params = beam.params();
    let max_r = beam.sensor().max_range_m;
    let gate = params.range_gate_m;
    let inv_reference = 1.0 / (params.ref_reflectivity / (max_r * max_r));
    let rx = *beam.receiver();
    let beyond = |r: f64, r0: Option<f64>| r0.is_none_or(|r0| r - r0 > gate);
    let mut groups = Vec::new();
    let mut previous: Option<f64> = None;
    let mut next = hits.iter().map(|h| h.range_m).min_by(f64::total_cmp);
    while let Some(r0) = next {
        let mut surfaces: Vec<Moments> = Vec::new();
        let mut others = Moments::new(usize::MAX);
        let mut add_to = |m: Moments, surfaces: &mut Vec<Moments>| {
            if let Some(s) = surfaces.iter_mut().find(|s| s.obstacle == m.obstacle) {
                s.merge(&m);
            } else if surfaces.len() < MAX_SURFACES {
                surfaces.push(m);
            } else {
                others.merge(&m);
            }
        };
        next = None;
        for h in hits {
            let r = h.range_m;
            if !beyond(r, previous) {
                continue;
            }
            if beyond(r, Some(r0)) {
                if next.is_none_or(|n: f64| r.total_cmp(&n).is_lt()) {
                    next = Some(r);
                }
                continue;
            }
            let rho = world.obstacle_reflectivity(h.obstacle).unwrap_or(0.0);
            let rp = r.max(MIN_POWER_RANGE_M);
            let x = (h.weight * rho * h.cos_incidence * inv_reference / (rp * rp)).max(0.0);
            let mut m = Moments::new(h.obstacle);
            m.add(x, r - r0, &h.point, h.weight);
            add_to(m, &mut surfaces);
        }
        let mut total = others;
        for s in &surfaces {
            total.merge(s);
        }
        let group = match params.detection {
            Detection::Probabilistic => pulse_echo(gate, &rx, r0, &total, &surfaces),
            Detection::Threshold => step_echo(&rx, r0, &total, &surfaces),
        };
        groups.push(group);
        if groups.len() == MAX_ECHOES {
            break;
        }
        previous = Some(r0);
    }
    groups
}

fn pulse_echo(
    gate: f64,
    rx: &skybench::beam::Receiver,
    r0: f64,
    total: &Moments,
    surfaces: &[Moments],
) -> EchoGroup {
    let sigma_p = gate / FWHM_PER_SIGMA;
    let (_, var, _) = total.stats();
    let peak_of = |energy: f64, var: f64| {
        let sigma = (sigma_p * sigma_p + var).sqrt();
        if sigma > 0.0 {
            energy * sigma_p / sigma
        } else {
            energy
        }
    };
    let peak = peak_of(total.energy, var);
    let edge = (-2.0 * CFD_FRACTION.ln()).sqrt();
    let timed = |s: &Moments| {
        let (mean, var, _) = s.stats();
        let stretch = (sigma_p * sigma_p + var).sqrt() - sigma_p;
        (mean - edge * stretch).max(s.near).min(s.far)
    };
    let strongest = surfaces.iter().max_by(|a, b| {
        a.energy
            .total_cmp(&b.energy)
            .then(b.near.total_cmp(&a.near))
    });
    let chosen = surfaces
        .iter()
        .filter(|s| peak_of(s.energy, s.stats().1) >= CFD_FRACTION * peak && s.energy > 0.0)
        .min_by(|a, b| timed(a).total_cmp(&timed(b)))
        .or(strongest);
    let snr = rx.reference_snr * peak;
    let p_detect = if snr.is_nan() {
        0.0
    } else {
        normal_cdf(snr - rx.threshold_snr)
    };
    match chosen {
        Some(s) => EchoGroup {
            range_m: r0 + timed(s),
            hit_point: s.stats().2,
            obstacle: s.obstacle,
            coverage: s.weight,
            return_power: total.energy,
            spread_m: var.sqrt(),
            snr,
            p_detect,
        },
        None => whole_echo(r0, total, snr, p_detect),
    }
}

fn step_echo(
    rx: &skybench::beam::Receiver,
    r0: f64,
    total: &Moments,
    surfaces: &[Moments],
) -> EchoGroup {
    let snr = rx.reference_snr * total.energy;
    let p_detect = if total.energy >= 1.0 { 1.0 } else { 0.0 };
    let mut g = whole_echo(r0, total, snr, p_detect);
    if let Some(s) = surfaces.iter().max_by(|a, b| {
        a.energy
            .total_cmp(&b.energy)
            .then(a.weight.total_cmp(&b.weight))
    }) {
        g.obstacle = s.obstacle;
        g.coverage = s.weight;
    }
    g
}

fn whole_echo(r0: f64, total: &Moments, snr: f64, p_detect: f64) -> EchoGroup {
    let (mean, var, point) = total.stats();
    EchoGroup {
        range_m: r0 + mean,
        hit_point: point,
        obstacle: usize::MAX,
        coverage: 0.0,
        return_power: total.energy,
        spread_m: var.sqrt(),
        snr,
        p_detect,
    }
}

/// |a − b| within `tol` relative to the larger magnitude (absolute near zero).
fn close(a: f64, b: f64, tol: f64) -> bool {
    a == b || (a - b).abs() <= tol * a.abs().max(b.abs()).max(1e-300)
}

/// Compares the detector with the reference on one footprint; returns the echo count.
fn check(beam: &Beam, world: &World, footprint: &Footprint, what: &str) -> usize {
    let want = reference_groups(beam, world, footprint);
    let got = beam.echo_groups(world, footprint);
    let got = got.as_slice();
    assert_eq!(got.len(), want.len(), "{what}: echo count");
    for (k, (g, w)) in got.iter().zip(&want).enumerate() {
        let at = format!("{what}, echo {k}: {g:?} vs reference {w:?}");
        assert_eq!(g.obstacle, w.obstacle, "{at}: obstacle");
        assert!((g.range_m - w.range_m).abs() <= 1e-6, "{at}: range");
        assert!(close(g.return_power, w.return_power, 1e-9), "{at}: power");
        assert!(close(g.snr, w.snr, 1e-9), "{at}: snr");
        assert!((g.p_detect - w.p_detect).abs() <= 1e-7, "{at}: p_detect");
        assert!(close(g.coverage, w.coverage, 1e-9), "{at}: coverage");
        assert!((g.spread_m - w.spread_m).abs() <= 1e-6, "{at}: spread");
        assert!((g.hit_point - w.hit_point).norm() <= 1e-6, "{at}: point");
    }
    // `detect` names the first echo at least as likely seen as not, else the nearest.
    let echo = beam.detect(world, footprint);
    let seen = want.iter().position(|g| g.p_detect >= 0.5);
    match (echo.truth, seen.or((!want.is_empty()).then_some(0))) {
        (None, None) => {}
        (Some(t), Some(k)) => {
            assert_eq!(t.obstacle, want[k].obstacle, "{what}: truth obstacle");
            assert_eq!(t.detected, seen == Some(k), "{what}: truth detected");
            assert!(
                (t.range_m - want[k].range_m).abs() <= 1e-6,
                "{what}: truth range"
            );
            let name = world
                .obstacle_name_shared(t.obstacle)
                .unwrap_or_else(|| "".into());
            assert_eq!(t.obstacle_name, name, "{what}: truth name");
        }
        (t, k) => panic!("{what}: truth {t:?}, reference echo {k:?}"),
    }
    assert_eq!(echo.sub_ray_hits, footprint.hits.len());
    assert_eq!(echo.sub_rays, footprint.samples);
    want.len()
}

/// `Beam::cast` (which detects most footprints straight from the cast's lanes)
/// against `detect` of the footprint `f` of the same beam: the same echo, bit for bit.
fn cast_is_detect_of_footprint(
    beam: &Beam,
    world: &World,
    f: &Footprint,
    o: &Vec3,
    d: &Vec3,
    what: &str,
) {
    let by_footprint = beam.detect(world, f);
    let cast = beam.cast(world, o, d);
    assert_eq!(cast, by_footprint, "{what}: cast vs detect(footprint)");
    assert_eq!(cast.groups, by_footprint.groups, "{what}: echoes");
}

fn world_of(obstacles: Vec<Obstacle>) -> World {
    World::build_with_meshes(&scene(obstacles, None), &|_| {
        Err("no meshes in this test".into())
    })
    .expect("world builds")
}

fn beams() -> [Beam; 2] {
    let sensor = rs400();
    let step = BeamParams {
        detection: Detection::Threshold,
        ..BeamParams::default()
    };
    [
        Beam::new(&sensor, 1).unwrap(),
        Beam::with_params(&sensor, step, 1).unwrap(),
    ]
}

#[test]
fn detector_matches_the_reference_on_terrain_shots() {
    let (sensor, world) = bench_terrain();
    // The sampled path throughout: `cast` integrates a footprint inside one triangle
    // on its plane otherwise, which `tests/beam_plane.rs` compares within rounding.
    let beam = sampled_beam(&sensor, 1);
    let (mut shots, mut echoes, mut multi) = (0, 0, 0);
    for (p, q) in bench_flight_poses(40_000).iter().step_by(97) {
        let (o, d) = skybench::beam::beam_ray(p, q, beam.sensor());
        let f = beam.footprint(&world, &o, &d);
        let what = format!("terrain shot at {p:?}");
        let n = check(&beam, &world, &f, &what);
        cast_is_detect_of_footprint(&beam, &world, &f, &o, &d, &what);
        shots += 1;
        echoes += n;
        multi += usize::from(n > 1);
    }
    eprintln!("{shots} terrain shots, {echoes} echoes, {multi} with several");
    // Both paths of the detector were exercised: one echo, and several.
    assert!(
        shots > 300 && echoes > shots && multi > 0,
        "{shots} {echoes} {multi}"
    );
}

#[test]
fn detector_matches_the_reference_on_walls_wires_and_edges() {
    let o = Vec3::new(0.0, 0.0, -50.0);
    let mut cases = 0;
    for beam in &beams() {
        // Walls at several ranges and incidences (the wall turned about the vertical).
        for &range in &[5.0, 50.0, 150.0, 300.0, 359.0] {
            for &deg in &[0.0f64, 30.0, 60.0, 80.0, 87.0, 89.5] {
                let wall = Obstacle {
                    pose: Placement {
                        translation: Vec3::new(range + 0.5, 0.0, -50.0),
                        rotation: nalgebra::UnitQuaternion::from_euler_angles(
                            0.0,
                            0.0,
                            deg.to_radians(),
                        ),
                    },
                    ..wall("wall", 0.4, Vec3::zeros())
                };
                let world = world_of(vec![wall]);
                let f = beam.footprint(&world, &o, &Vec3::x());
                let what = format!("wall at {range} m, {deg}°");
                check(beam, &world, &f, &what);
                cast_is_detect_of_footprint(beam, &world, &f, &o, &Vec3::x(), &what);
                cases += 1;
            }
        }
        // Two surfaces in one gate: an edge half in front of a wall, bright and dark.
        for &(near_rho, gap) in &[(0.9, 0.8), (0.05, 0.8), (0.3, 1.4), (0.9, 2.0)] {
            let edge = edge_box(near_rho, 150.0);
            let behind = wall("behind", 0.9, Vec3::new(150.5 + gap, 0.0, -50.0));
            let world = world_of(vec![edge, behind]);
            let f = beam.footprint(&world, &o, &Vec3::x());
            check(
                beam,
                &world,
                &f,
                &format!("edge ρ {near_rho} {gap} m before a wall"),
            );
            cases += 1;
        }
        // Wires of 3–25 mm, across the beam and a little off its axis, with a wall behind.
        for &dia in &[0.003, 0.006, 0.012, 0.025] {
            for &range in &[20.0, 100.0, 250.0] {
                for &off in &[0.0, 0.01, 0.02] {
                    let mut wire = crossing_wire(dia, range);
                    wire.pose.translation.z += off;
                    let world = world_of(vec![
                        wire,
                        wall("behind", 0.2, Vec3::new(range + 1.0, 0.0, -50.0)),
                    ]);
                    let f = beam.footprint(&world, &o, &Vec3::x());
                    let what = format!("wire {dia} m at {range} m, {off} m off");
                    check(beam, &world, &f, &what);
                    cast_is_detect_of_footprint(beam, &world, &f, &o, &Vec3::x(), &what);
                    cases += 1;
                }
            }
        }
    }
    assert!(cases > 100);
}

#[test]
fn detector_matches_the_reference_on_random_footprints() {
    // Six obstacles, one black: echoes of many surfaces, zero power, more echoes
    // than the detector keeps, hits interleaved from different obstacles.
    let rhos = [0.9, 0.5, 0.0, 0.2, 0.7, 0.05];
    let world = world_of(
        rhos.iter()
            .enumerate()
            .map(|(k, &rho)| wall(&format!("w{k}"), rho, Vec3::new(50.0 + k as f64, 0.0, 0.0)))
            .collect(),
    );
    let mut rng = ChaCha8Rng::seed_from_u64(14);
    for beam in &beams() {
        for case in 0..3000 {
            let n = rng.random_range(0..80usize);
            let spread = [0.5, 1.4, 3.0, 12.0, 40.0][case % 5];
            let start = rng.random_range(0.0..360.0);
            let obstacles = rng.random_range(1..=rhos.len() + 1);
            let hits = (0..n)
                .map(|_| FootprintHit {
                    weight: rng.random_range(0.0..0.1),
                    range_m: start + rng.random_range(0.0..spread),
                    // usize::MAX-like strays (no such obstacle) see ρ 0.
                    obstacle: rng.random_range(0..obstacles),
                    cos_incidence: rng.random_range(0.0..1.0),
                    point: Vec3::new(
                        rng.random_range(-1.0..1.0),
                        rng.random_range(-1.0..1.0),
                        start,
                    ),
                })
                .collect();
            let f = Footprint { hits, samples: n };
            check(beam, &world, &f, &format!("random footprint {case}"));
        }
    }
}

#[test]
fn detector_survives_non_finite_and_empty_footprints() {
    let world = world_of(vec![wall("w", 0.5, Vec3::new(50.0, 0.0, 0.0))]);
    let hit = |range_m: f64, weight: f64, cos: f64| FootprintHit {
        weight,
        range_m,
        obstacle: 0,
        cos_incidence: cos,
        point: Vec3::new(range_m, 0.0, 0.0),
    };
    let odd = [
        vec![],
        vec![hit(f64::NAN, 0.1, 1.0)],
        vec![hit(100.0, 0.1, 1.0), hit(f64::NAN, 0.1, 1.0)],
        vec![hit(f64::INFINITY, 0.1, 1.0), hit(100.0, 0.1, 1.0)],
        vec![hit(f64::NEG_INFINITY, 0.1, 1.0), hit(100.0, 0.1, 1.0)],
        vec![hit(100.0, f64::INFINITY, 1.0), hit(100.5, 0.1, 1.0)],
        vec![hit(100.0, f64::NAN, f64::NAN), hit(100.5, 0.1, 0.0)],
        vec![hit(0.0, 0.0, 0.0), hit(-5.0, 1.0, 1.0)],
    ];
    for beam in &beams() {
        for hits in &odd {
            let f = Footprint {
                hits: hits.clone(),
                samples: hits.len(),
            };
            // No panic, and as many echoes as the reference finds.
            let got = beam.echo_groups(&world, &f).as_slice().len();
            assert_eq!(got, reference_groups(beam, &world, &f).len(), "{hits:?}");
            let _ = beam.detect(&world, &f);
        }
    }
}
