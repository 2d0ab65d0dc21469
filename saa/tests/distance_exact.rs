//! Every distance transform against a brute-force reference on random seeded
//! grids: exact equality for chessboard, city-block, exact Euclidean and
//! chamfer (Dijkstra over D1/D2 steps), and chamfer within its known bound of
//! the Euclidean distance.

use std::cmp::Reverse;
use std::collections::BinaryHeap;

use rand::{RngExt, SeedableRng};
use rand_chacha::ChaCha8Rng;
use skybench_saa::distance::{
    ChamferWeights, INF_SQ, Metric, chamfer_raw, distance_transform, euclidean_squared,
};

const SIZES: &[(usize, usize)] = &[
    (1, 1),
    (1, 2),
    (1, 17),
    (23, 1),
    (2, 3),
    (3, 2),
    (7, 5),
    (16, 16),
    (31, 17),
    (17, 40),
    (40, 40),
];
const DENSITIES: &[f64] = &[0.0, 0.005, 0.02, 0.1, 0.3, 0.7, 0.95, 1.0];

fn random_grid(rng: &mut ChaCha8Rng, rows: usize, cols: usize, density: f64) -> Vec<bool> {
    (0..rows * cols).map(|_| rng.random_bool(density)).collect()
}

/// Every (grid, rows, cols) the sweep tests, three seeds per size and density.
fn grids() -> Vec<(Vec<bool>, usize, usize)> {
    let mut out = Vec::new();
    let mut rng = ChaCha8Rng::seed_from_u64(0x5AA_D157);
    for &(r, c) in SIZES {
        for &d in DENSITIES {
            for _ in 0..3 {
                out.push((random_grid(&mut rng, r, c, d), r, c));
            }
        }
    }
    out
}

fn obstacles(occ: &[bool], cols: usize) -> Vec<(i64, i64)> {
    occ.iter()
        .enumerate()
        .filter(|(_, o)| **o)
        .map(|(i, _)| ((i / cols) as i64, (i % cols) as i64))
        .collect()
}

/// Brute force: min over all obstacles of `metric(Δr, Δc)`, `None` without obstacles.
fn brute<F: Fn(i64, i64) -> u64>(
    occ: &[bool],
    rows: usize,
    cols: usize,
    metric: F,
) -> Vec<Option<u64>> {
    let obs = obstacles(occ, cols);
    (0..rows * cols)
        .map(|i| {
            let (r, c) = ((i / cols) as i64, (i % cols) as i64);
            obs.iter()
                .map(|&(or, oc)| metric((r - or).abs(), (c - oc).abs()))
                .min()
        })
        .collect()
}

/// Multi-source Dijkstra with axial steps d1 and diagonal steps d2.
fn dijkstra_chamfer(occ: &[bool], rows: usize, cols: usize, d1: u64, d2: u64) -> Vec<Option<u64>> {
    let mut dist: Vec<Option<u64>> = vec![None; rows * cols];
    let mut heap = BinaryHeap::new();
    for (i, &o) in occ.iter().enumerate() {
        if o {
            dist[i] = Some(0);
            heap.push(Reverse((0u64, i)));
        }
    }
    while let Some(Reverse((d, i))) = heap.pop() {
        if dist[i].is_some_and(|best| best < d) {
            continue;
        }
        let (r, c) = ((i / cols) as i64, (i % cols) as i64);
        for dr in -1i64..=1 {
            for dc in -1i64..=1 {
                if dr == 0 && dc == 0 {
                    continue;
                }
                let (nr, nc) = (r + dr, c + dc);
                if nr < 0 || nc < 0 || nr >= rows as i64 || nc >= cols as i64 {
                    continue;
                }
                let step = if dr != 0 && dc != 0 { d2 } else { d1 };
                let j = nr as usize * cols + nc as usize;
                let nd = d + step;
                if dist[j].is_none_or(|old| nd < old) {
                    dist[j] = Some(nd);
                    heap.push(Reverse((nd, j)));
                }
            }
        }
    }
    dist
}

fn to_option_u32(v: &[u32], inf: u32) -> Vec<Option<u64>> {
    v.iter().map(|&x| (x != inf).then_some(x as u64)).collect()
}

#[test]
fn euclidean_is_exact() {
    for (occ, r, c) in grids() {
        let got = euclidean_squared(&occ, r, c).expect("edt");
        let want = brute(&occ, r, c, |dr, dc| (dr * dr + dc * dc) as u64);
        assert_eq!(to_option_u32(&got, INF_SQ), want, "{r}×{c} grid {occ:?}");
        // The f32 field is the square root of the exact squared distance.
        let field = distance_transform(&occ, r, c, Metric::Euclidean).expect("edt");
        for (f, w) in field.values().iter().zip(&want) {
            match w {
                Some(w) => assert_eq!(*f, (*w as f64).sqrt() as f32),
                None => assert_eq!(*f, f32::INFINITY),
            }
        }
    }
}

#[test]
fn euclidean_is_exact_on_larger_sparse_grids() {
    let mut rng = ChaCha8Rng::seed_from_u64(77);
    for &(r, c, d) in &[
        (200usize, 150usize, 0.002),
        (97, 256, 0.01),
        (256, 64, 0.05),
        (300, 3, 0.001),
    ] {
        let occ = random_grid(&mut rng, r, c, d);
        let got = euclidean_squared(&occ, r, c).expect("edt");
        let want = brute(&occ, r, c, |dr, dc| (dr * dr + dc * dc) as u64);
        assert_eq!(to_option_u32(&got, INF_SQ), want, "{r}×{c} at {d}");
    }
    // One obstacle in a corner: the largest distances the grid can hold.
    let (r, c) = (513, 700);
    let mut occ = vec![false; r * c];
    occ[r * c - 1] = true;
    let got = euclidean_squared(&occ, r, c).expect("edt");
    assert_eq!(got[0], 512 * 512 + 699 * 699);
}

#[test]
fn chessboard_and_cityblock_are_exact() {
    for (occ, r, c) in grids() {
        let chess = distance_transform(&occ, r, c, Metric::Chessboard).expect("chess");
        let want = brute(&occ, r, c, |dr, dc| dr.max(dc) as u64);
        let got: Vec<Option<u64>> = chess
            .values()
            .iter()
            .map(|v| v.is_finite().then_some(*v as u64))
            .collect();
        assert_eq!(got, want, "chessboard {r}×{c} {occ:?}");
        assert!(
            chess
                .values()
                .iter()
                .all(|v| v.is_infinite() || v.fract() == 0.0)
        );

        let city = distance_transform(&occ, r, c, Metric::CityBlock).expect("city");
        let want = brute(&occ, r, c, |dr, dc| (dr + dc) as u64);
        let got: Vec<Option<u64>> = city
            .values()
            .iter()
            .map(|v| v.is_finite().then_some(*v as u64))
            .collect();
        assert_eq!(got, want, "city-block {r}×{c} {occ:?}");
    }
}

const WEIGHTS: &[(u32, u32)] = &[(3, 4), (10, 14), (1, 1), (1, 2), (5, 7), (2, 3), (7, 13)];

#[test]
fn chamfer_equals_dijkstra_reference() {
    for &(d1, d2) in WEIGHTS {
        let w = ChamferWeights::new(d1, d2).expect("weights");
        for (occ, r, c) in grids() {
            let got = chamfer_raw(&occ, r, c, w).expect("chamfer");
            let want = dijkstra_chamfer(&occ, r, c, d1 as u64, d2 as u64);
            assert_eq!(
                to_option_u32(&got, u32::MAX),
                want,
                "{d1}/{d2} on {r}×{c} {occ:?}"
            );
            // And the closed form between two cells agrees with the graph distance.
            let closed = brute(&occ, r, c, |dr, dc| w.between(dr as usize, dc as usize));
            assert_eq!(closed, want);
        }
    }
}

#[test]
fn chamfer_is_within_its_bound_of_euclidean() {
    for &(d1, d2) in WEIGHTS {
        let w = ChamferWeights::new(d1, d2).expect("weights");
        let b = d2 as f64 / d1 as f64;
        // For a step pair (1, b), 1 ≤ b ≤ 2: b/√2 ≤ chamfer/Euclid ≤ √(1 + (b − 1)²)
        // (lower bound min(1, b/√2)).
        let lower = (b / 2f64.sqrt()).min(1.0);
        let upper = (1.0 + (b - 1.0) * (b - 1.0)).sqrt();
        for (occ, r, c) in grids() {
            let ch = distance_transform(&occ, r, c, Metric::Chamfer(w)).expect("chamfer");
            let eu = distance_transform(&occ, r, c, Metric::Euclidean).expect("edt");
            for (&a, &e) in ch.values().iter().zip(eu.values()) {
                if e.is_infinite() {
                    assert!(a.is_infinite());
                    continue;
                }
                let (a, e) = (a as f64, e as f64);
                assert!(
                    a >= lower * e - 1e-5 && a <= upper * e + 1e-5,
                    "{d1}/{d2}: chamfer {a} vs euclid {e}"
                );
            }
        }
    }
    // 3/4 really is about 5.7 % short along the diagonal: the bound is tight.
    let occ = [true, false, false, false];
    let ch = distance_transform(&occ, 2, 2, Metric::Chamfer(ChamferWeights::BORGEFORS_3_4))
        .expect("chamfer");
    assert_eq!(ch.get(1, 1), Some(4.0 / 3.0));
}

#[test]
fn shape_errors_are_reported() {
    assert!(distance_transform(&[true; 5], 2, 3, Metric::Euclidean).is_err());
    assert!(distance_transform(&[true; 5], 2, 3, Metric::Chessboard).is_err());
    assert!(
        distance_transform(&[], 0, 7, Metric::CityBlock)
            .expect("empty")
            .values()
            .is_empty()
    );
}
