//! Incremental updates equal a full recompute, exactly, under hundreds of
//! random insertion sequences (and removals, which recompute).

use rand::{RngExt, SeedableRng};
use rand_chacha::ChaCha8Rng;
use skybench_saa::distance::{
    ChamferWeights, IncrementalChamfer, IncrementalEdt, chamfer_raw, euclidean_squared,
};

fn random_grid(rng: &mut ChaCha8Rng, rows: usize, cols: usize, density: f64) -> Vec<bool> {
    (0..rows * cols).map(|_| rng.random_bool(density)).collect()
}

#[test]
fn incremental_edt_equals_full_recompute_on_random_sequences() {
    let mut rng = ChaCha8Rng::seed_from_u64(0x1AC);
    let mut total_changed = 0usize;
    for seq in 0..400 {
        let rows = rng.random_range(1..=40usize);
        let cols = rng.random_range(1..=40usize);
        let density = [0.0, 0.002, 0.01, 0.05, 0.2][seq % 5];
        let mut occ = random_grid(&mut rng, rows, cols, density);
        let mut inc = IncrementalEdt::new(&occ, rows, cols).expect("inc");
        let steps = rng.random_range(1..=25usize);
        for _ in 0..steps {
            let (r, c) = (rng.random_range(0..rows), rng.random_range(0..cols));
            total_changed += inc.add_obstacle(r, c).expect("add");
            occ[r * cols + c] = true;
            let full = euclidean_squared(&occ, rows, cols).expect("full");
            assert_eq!(
                inc.squared_distances(),
                full.as_slice(),
                "seq {seq}: {rows}×{cols} after ({r},{c})"
            );
        }
        assert_eq!(inc.occupied(), occ.as_slice());
    }
    assert!(total_changed > 0, "the updates did change cells");
}

#[test]
fn incremental_edt_every_single_insertion_on_structured_grids() {
    // Lines of obstacles make long, thin, slanted Voronoi cells: the case where
    // a naive neighbour-to-neighbour propagation misses cells.
    let (rows, cols) = (24, 31);
    let mut rng = ChaCha8Rng::seed_from_u64(9);
    for base in 0..6 {
        let mut occ = vec![false; rows * cols];
        match base {
            0 => {}
            1 => (0..cols).for_each(|c| occ[c] = true),
            2 => (0..rows.min(cols)).for_each(|i| occ[i * cols + i] = true),
            3 => (0..rows).for_each(|r| occ[r * cols + (r * 7 / 5) % cols] = true),
            4 => {
                occ[0] = true;
                occ[rows * cols - 1] = true;
                occ[(rows / 2) * cols + 3] = true;
            }
            _ => occ = random_grid(&mut rng, rows, cols, 0.01),
        }
        let start = IncrementalEdt::new(&occ, rows, cols).expect("inc");
        for i in 0..rows * cols {
            let mut inc = start.clone();
            inc.add_obstacle(i / cols, i % cols).expect("add");
            let mut o = occ.clone();
            o[i] = true;
            let full = euclidean_squared(&o, rows, cols).expect("full");
            assert_eq!(
                inc.squared_distances(),
                full.as_slice(),
                "base {base}, insert {i}"
            );
        }
    }
}

#[test]
fn incremental_edt_visits_a_small_region_on_a_large_grid() {
    let (rows, cols) = (256, 256);
    let mut rng = ChaCha8Rng::seed_from_u64(3);
    let mut occ = random_grid(&mut rng, rows, cols, 0.02);
    let mut inc = IncrementalEdt::new(&occ, rows, cols).expect("inc");
    let mut visited = 0;
    for _ in 0..50 {
        let (r, c) = (rng.random_range(0..rows), rng.random_range(0..cols));
        inc.add_obstacles(&[(r, c)]).expect("add");
        occ[r * cols + c] = true;
        visited += inc.last_visited();
    }
    assert_eq!(
        inc.squared_distances(),
        euclidean_squared(&occ, rows, cols)
            .expect("full")
            .as_slice()
    );
    // "Only changed nodes": far fewer cells than the grid per update.
    assert!(
        visited / 50 < rows * cols / 50,
        "mean visited {}",
        visited / 50
    );
}

#[test]
fn incremental_edt_removals_equal_full_recompute() {
    let mut rng = ChaCha8Rng::seed_from_u64(11);
    for _ in 0..50 {
        let (rows, cols) = (rng.random_range(1..=20usize), rng.random_range(1..=20usize));
        let mut occ = random_grid(&mut rng, rows, cols, 0.1);
        let mut inc = IncrementalEdt::new(&occ, rows, cols).expect("inc");
        let cells: Vec<(usize, usize)> = (0..3)
            .map(|_| (rng.random_range(0..rows), rng.random_range(0..cols)))
            .collect();
        inc.remove_obstacles(&cells).expect("remove");
        for &(r, c) in &cells {
            occ[r * cols + c] = false;
        }
        assert_eq!(
            inc.squared_distances(),
            euclidean_squared(&occ, rows, cols)
                .expect("full")
                .as_slice()
        );
        let (r, c) = cells[0];
        inc.add_obstacle(r, c).expect("add");
        occ[r * cols + c] = true;
        assert_eq!(
            inc.squared_distances(),
            euclidean_squared(&occ, rows, cols)
                .expect("full")
                .as_slice()
        );
    }
}

#[test]
fn incremental_chamfer_family_equals_full_recompute() {
    let mut rng = ChaCha8Rng::seed_from_u64(0xC4A);
    let weights = [
        ChamferWeights::CHESSBOARD,
        ChamferWeights::CITY_BLOCK,
        ChamferWeights::BORGEFORS_3_4,
        ChamferWeights::PAPER_10_14,
        ChamferWeights::new(5, 7).expect("weights"),
    ];
    for seq in 0..300 {
        let w = weights[seq % weights.len()];
        let rows = rng.random_range(1..=30usize);
        let cols = rng.random_range(1..=30usize);
        let mut occ = random_grid(&mut rng, rows, cols, [0.0, 0.01, 0.05, 0.2][seq % 4]);
        let mut inc = IncrementalChamfer::new(&occ, rows, cols, w).expect("inc");
        for _ in 0..rng.random_range(1..=20usize) {
            let (r, c) = (rng.random_range(0..rows), rng.random_range(0..cols));
            inc.add_obstacle(r, c).expect("add");
            occ[r * cols + c] = true;
            let full = chamfer_raw(&occ, rows, cols, w).expect("full");
            assert_eq!(
                inc.raw(),
                full.as_slice(),
                "seq {seq} {w:?} {rows}×{cols} after ({r},{c})"
            );
        }
        let cells = [(rng.random_range(0..rows), rng.random_range(0..cols))];
        inc.remove_obstacles(&cells).expect("remove");
        occ[cells[0].0 * cols + cells[0].1] = false;
        assert_eq!(
            inc.raw(),
            chamfer_raw(&occ, rows, cols, w).expect("full").as_slice()
        );
    }
}

#[test]
fn to_field_matches_units() {
    let occ = [true, false, false];
    let inc = IncrementalChamfer::new(&occ, 1, 3, ChamferWeights::BORGEFORS_3_4).expect("inc");
    assert_eq!(inc.to_field().values(), &[0.0, 1.0, 2.0]);
    let edt = IncrementalEdt::new(&occ, 1, 3).expect("edt");
    assert_eq!(edt.to_field().values(), &[0.0, 1.0, 2.0]);
    assert_eq!(edt.distance(0, 2), Some(2.0));
    assert_eq!(edt.distance(1, 0), None);
}

/// The first obstacle of an empty map (written directly, not by the wave) gives
/// the full transform and the wave's counts, also after a removal empties the
/// map again; the second one goes by the wave.
#[test]
fn incremental_edt_first_obstacle_of_an_empty_map() {
    let (rows, cols) = (37, 53);
    let mut inc = IncrementalEdt::new(&vec![false; rows * cols], rows, cols).expect("inc");
    for round in 0..2 {
        let (r, c) = (5 + round * 20, 40 - round * 31);
        assert_eq!(
            inc.add_obstacle(r, c).expect("add"),
            rows * cols,
            "round {round}"
        );
        assert_eq!(inc.last_visited(), rows * cols);
        let mut occ = vec![false; rows * cols];
        occ[r * cols + c] = true;
        assert_eq!(
            inc.squared_distances(),
            euclidean_squared(&occ, rows, cols)
                .expect("full")
                .as_slice()
        );
        inc.add_obstacle(30, 2).expect("add");
        occ[30 * cols + 2] = true;
        assert_eq!(
            inc.squared_distances(),
            euclidean_squared(&occ, rows, cols)
                .expect("full")
                .as_slice()
        );
        inc.remove_obstacles(&[(r, c), (30, 2)]).expect("remove");
    }
}
