//! A* against `pathfinding` on a seeded random 1024×1024 grid: same cost.
//! (Timings are in `benches/astar.rs`; tests never assert wall-clock time.)

use pathfinding::directed::astar::astar;
use rand::{RngExt as _, SeedableRng};
use rand_chacha::ChaCha8Rng;
use skybench_saa::astar::{Corners, GridView, Heuristic, Options, Searcher};

fn random_grid(n: usize, fill: f64, seed: u64) -> Vec<bool> {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let mut b: Vec<bool> = (0..n * n).map(|_| rng.random_bool(fill)).collect();
    b[0] = false;
    b[n * n - 1] = false;
    b
}

fn reference(n: usize, blocked: &[bool]) -> Option<u64> {
    let h = |&(r, c): &(usize, usize)| {
        Heuristic::Octile.estimate(r.abs_diff(n - 1), c.abs_diff(n - 1), Default::default())
    };
    let succ = |&(r, c): &(usize, usize)| {
        let mut v = Vec::with_capacity(8);
        for dr in -1isize..=1 {
            for dc in -1isize..=1 {
                if dr == 0 && dc == 0 {
                    continue;
                }
                let (nr, nc) = (r as isize + dr, c as isize + dc);
                if nr < 0 || nc < 0 || nr >= n as isize || nc >= n as isize {
                    continue;
                }
                let (nr, nc) = (nr as usize, nc as usize);
                if blocked[nr * n + nc] {
                    continue;
                }
                let diag = dr != 0 && dc != 0;
                if diag && blocked[nr * n + c] && blocked[r * n + nc] {
                    continue; // same NoSqueeze rule
                }
                v.push(((nr, nc), if diag { 14u64 } else { 10 }));
            }
        }
        v
    };
    astar(&(0, 0), succ, h, |&p| p == (n - 1, n - 1)).map(|(_, c)| c)
}

#[test]
fn same_cost_as_pathfinding_on_1024_grid() {
    let n = 1024;
    let blocked = random_grid(n, 0.2, 7);
    let grid = GridView::new(n, n, &blocked).unwrap();
    let opts = Options {
        heuristic: Heuristic::Octile,
        corners: Corners::NoSqueeze,
        ..Options::default()
    };
    let mut s = Searcher::new();
    let ours = s.search(&grid, (0, 0), (n - 1, n - 1), &opts).unwrap();
    let theirs = reference(n, &blocked);
    assert!(theirs.is_some());
    assert_eq!(ours.path.as_ref().map(|p| p.cost), theirs);
    // Reusing the searcher gives the same answer (generation counters work).
    let again = s.search(&grid, (0, 0), (n - 1, n - 1), &opts).unwrap();
    assert_eq!(again, ours);
}

#[test]
fn admissible_heuristics_agree_with_dijkstra() {
    let n = 64;
    for seed in 0..5 {
        let blocked = random_grid(n, 0.3, seed);
        let grid = GridView::new(n, n, &blocked).unwrap();
        let zero = Options {
            heuristic: Heuristic::Zero,
            ..Options::default()
        };
        let d = Searcher::new()
            .search(&grid, (0, 0), (n - 1, n - 1), &zero)
            .unwrap()
            .path
            .map(|p| p.cost);
        let mut s = Searcher::new();
        for h in [
            Heuristic::Octile,
            Heuristic::Euclidean,
            Heuristic::Chebyshev,
        ] {
            let o = Options {
                heuristic: h,
                ..Options::default()
            };
            let c = s
                .search(&grid, (0, 0), (n - 1, n - 1), &o)
                .unwrap()
                .path
                .map(|p| p.cost);
            assert_eq!(c, d, "seed {seed} heuristic {h}");
        }
    }
}
