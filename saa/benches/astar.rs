//! A* on a seeded 1024×1024 grid with 20 % obstacles, corner to corner,
//! octile heuristic, costs 10/14: ours vs `pathfinding::directed::astar`.

use criterion::{Criterion, criterion_group, criterion_main};
use pathfinding::directed::astar::astar;
use rand::{RngExt as _, SeedableRng};
use rand_chacha::ChaCha8Rng;
use skybench_saa::astar::{Corners, GridView, Heuristic, Options, Searcher};

const N: usize = 1024;

fn grid() -> Vec<bool> {
    let mut rng = ChaCha8Rng::seed_from_u64(7);
    let mut b: Vec<bool> = (0..N * N).map(|_| rng.random_bool(0.2)).collect();
    b[0] = false;
    b[N * N - 1] = false;
    b
}

fn reference(blocked: &[bool]) -> Option<u64> {
    let h = |&(r, c): &(usize, usize)| {
        Heuristic::Octile.estimate(r.abs_diff(N - 1), c.abs_diff(N - 1), Default::default())
    };
    let succ = |&(r, c): &(usize, usize)| {
        let mut v = Vec::with_capacity(8);
        for dr in -1isize..=1 {
            for dc in -1isize..=1 {
                let (nr, nc) = (r as isize + dr, c as isize + dc);
                if (dr == 0 && dc == 0) || nr < 0 || nc < 0 || nr >= N as isize || nc >= N as isize
                {
                    continue;
                }
                let (nr, nc) = (nr as usize, nc as usize);
                let diag = dr != 0 && dc != 0;
                if blocked[nr * N + nc] || (diag && blocked[nr * N + c] && blocked[r * N + nc]) {
                    continue;
                }
                v.push(((nr, nc), if diag { 14u64 } else { 10 }));
            }
        }
        v
    };
    astar(&(0, 0), succ, h, |&p| p == (N - 1, N - 1)).map(|(_, c)| c)
}

fn bench(c: &mut Criterion) {
    let blocked = grid();
    let view = GridView::new(N, N, &blocked).expect("grid");
    let opts = Options {
        heuristic: Heuristic::Octile,
        corners: Corners::NoSqueeze,
        ..Options::default()
    };
    let mut searcher = Searcher::new();
    let mut g = c.benchmark_group("astar_1024_20pct_octile");
    g.sample_size(10);
    g.bench_function("skybench_saa", |b| {
        b.iter(|| {
            searcher
                .search(&view, (0, 0), (N - 1, N - 1), &opts)
                .expect("search")
                .path
                .map(|p| p.cost)
        })
    });
    g.bench_function("pathfinding", |b| b.iter(|| reference(&blocked)));
    g.finish();
}

criterion_group!(benches, bench);
criterion_main!(benches);
