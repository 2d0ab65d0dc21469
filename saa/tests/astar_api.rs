//! A* API behaviour: errors, trivial cases, clearance cost, heuristics.

use skybench_saa::astar::{
    AStarError, Costs, GridView, Heuristic, Options, find_path, node_number,
};

#[test]
fn rejects_bad_inputs() {
    let b = vec![false; 6];
    assert!(matches!(
        GridView::new(2, 2, &b),
        Err(AStarError::SizeMismatch { .. })
    ));
    assert!(matches!(
        GridView::new(0, 3, &[]),
        Err(AStarError::BadSize { .. })
    ));
    let g = GridView::new(2, 3, &b).unwrap();
    assert!(matches!(
        g.with_clearance(&[0.0; 5]),
        Err(AStarError::SizeMismatch { .. })
    ));
    let bad = [0.0, 0.0, f32::NAN, 0.0, 0.0, 0.0];
    assert!(matches!(
        g.with_clearance(&bad),
        Err(AStarError::BadClearance { row: 0, col: 2, .. })
    ));
    let o = Options::default();
    assert!(matches!(
        find_path(&g, (2, 0), (0, 0), &o),
        Err(AStarError::OutOfBounds { which: "start", .. })
    ));
    let mut blocked = b.clone();
    blocked[5] = true;
    let g2 = GridView::new(2, 3, &blocked).unwrap();
    assert!(matches!(
        find_path(&g2, (0, 0), (1, 2), &o),
        Err(AStarError::Blocked { which: "goal", .. })
    ));
    let bad_costs = Options {
        costs: Costs {
            straight: 10,
            diagonal: 5,
        },
        ..o
    };
    assert!(matches!(
        find_path(&g, (0, 0), (1, 2), &bad_costs),
        Err(AStarError::BadCosts { .. })
    ));
    let big = vec![false; 100 * 100];
    let gb = GridView::new(100, 100, &big).unwrap();
    let tr = Options { trace: true, ..o };
    assert!(matches!(
        find_path(&gb, (0, 0), (1, 2), &tr),
        Err(AStarError::TraceTooLarge { .. })
    ));
}

#[test]
fn start_equals_goal() {
    let b = vec![false; 9];
    let g = GridView::new(3, 3, &b).unwrap();
    let out = find_path(&g, (1, 1), (1, 1), &Options::default()).unwrap();
    let p = out.path.unwrap();
    assert_eq!(p.cells, vec![(1, 1)]);
    assert_eq!(p.cost, 0);
    assert_eq!(out.expanded, 1);
}

#[test]
fn clearance_cost_pushes_path_away() {
    // 3 rows, 5 cols, free; a penalty on the middle row makes the path
    // detour through row 0.
    let b = vec![false; 15];
    let mut pen = vec![0.0f32; 15];
    for c in 1..4 {
        pen[5 + c] = 50.0;
    }
    let o = Options {
        heuristic: Heuristic::Octile,
        ..Options::default()
    };
    let plain = GridView::new(3, 5, &b).unwrap();
    let p0 = find_path(&plain, (1, 0), (1, 4), &o).unwrap().path.unwrap();
    assert_eq!(p0.cost, 40);
    assert!(p0.cells.iter().all(|&(r, _)| r == 1));
    let g = GridView::new(3, 5, &b)
        .unwrap()
        .with_clearance(&pen)
        .unwrap();
    let p = find_path(&g, (1, 0), (1, 4), &o).unwrap().path.unwrap();
    assert_eq!(p.cost, 14 + 10 + 10 + 14);
    assert!(p.cells[1..4].iter().all(|&(r, _)| r != 1));
}

#[test]
fn heuristic_values() {
    let c = Costs::default();
    assert_eq!(Heuristic::CityBlock.estimate(3, 4, c), 70);
    assert_eq!(Heuristic::Octile.estimate(3, 4, c), 52);
    assert_eq!(Heuristic::Chebyshev.estimate(3, 4, c), 40);
    assert_eq!(Heuristic::Euclidean.estimate(3, 4, c), 49); // ⌊9.899·5⌋
    assert_eq!(Heuristic::Zero.estimate(3, 4, c), 0);
    assert_eq!("octile".parse::<Heuristic>().unwrap(), Heuristic::Octile);
    assert_eq!(
        "cityblock".parse::<Heuristic>().unwrap(),
        Heuristic::CityBlock
    );
    assert!("manhattan-ish".parse::<Heuristic>().is_err());
    assert_eq!(node_number(6, 1, 1), 8);
    assert_eq!(node_number(6, 5, 5), 36);
}
