//! Reproduces the paper's A* example (FIG. 11/12, TAB. 2–4).

use skybench_saa::astar::{Corners, GridView, NodeRecord, Options, find_path};
use skybench_saa::textgrid::TextGrid;

fn paper() -> TextGrid {
    TextGrid::parse(include_str!("data/paper_astar.txt")).expect("paper grid parses")
}

fn row(r: &NodeRecord) -> (usize, u64, u64, u64, Option<usize>) {
    (r.node, r.f, r.g, r.h, r.parent)
}

#[test]
fn paper_grid_layout_matches_text() {
    let t = paper();
    assert_eq!((t.rows, t.cols), (6, 6));
    assert_eq!(t.start, (1, 1)); // node 8
    assert_eq!(t.goal, (5, 5)); // node 36
    let blocked: Vec<usize> = (0..36).filter(|&i| t.blocked[i]).map(|i| i + 1).collect();
    assert_eq!(blocked, vec![22, 27, 28]);
}

#[test]
fn reproduces_tab2_tab3_and_path() {
    let t = paper();
    let grid = GridView::new(t.rows, t.cols, &t.blocked).unwrap();
    let opts = Options {
        trace: true,
        ..Options::default()
    };
    let out = find_path(&grid, t.start, t.goal, &opts).unwrap();
    // TAB. 2: open set after expanding S, in the paper's order.
    let tab2: Vec<_> = out.trace[0].open.iter().map(row).collect();
    let s = Some(8);
    assert_eq!(
        tab2,
        vec![
            (15, 74, 14, 60, s),
            (14, 80, 10, 70, s),
            (9, 80, 10, 70, s),
            (13, 94, 14, 80, s),
            (3, 94, 14, 80, s),
            (7, 100, 10, 90, s),
            (2, 100, 10, 90, s),
            (1, 114, 14, 100, s),
        ]
    );
    // TAB. 3: closed set after the second expansion.
    let tab3: Vec<usize> = out.trace[1].closed.iter().map(|r| r.node).collect();
    assert_eq!(tab3, vec![8, 15]);
    let path = out.path.expect("path exists");
    let nodes: Vec<usize> = path.cells.iter().map(|&(r, c)| r * 6 + c + 1).collect();
    assert_eq!(nodes, vec![8, 15, 16, 23, 30, 36]);
    assert_eq!(path.cost, 62);
}

#[test]
fn reproduces_tab4_with_corrected_node_30() {
    let t = paper();
    let grid = GridView::new(t.rows, t.cols, &t.blocked).unwrap();
    let opts = Options {
        trace: true,
        ..Options::default()
    };
    let out = find_path(&grid, t.start, t.goal, &opts).unwrap();
    let closed = &out.trace.last().unwrap().closed;
    let on_path = [15, 16, 23, 30, 36];
    let tab4: Vec<_> = closed
        .iter()
        .filter(|r| on_path.contains(&r.node))
        .map(row)
        .collect();
    assert_eq!(
        tab4,
        vec![
            (15, 74, 14, 60, Some(8)),
            (16, 74, 24, 50, Some(15)),
            (23, 68, 38, 30, Some(16)),
            // The paper prints g=32, h=30; f=62 is consistent only with g=52, h=10.
            (30, 62, 52, 10, Some(23)),
            (36, 62, 62, 0, Some(30)),
        ]
    );
    // Our complete closed set also holds node 21 (f=74 tie with 16, newer).
    let all: Vec<usize> = closed.iter().map(|r| r.node).collect();
    assert_eq!(all, vec![8, 15, 21, 16, 23, 30, 36]);
    assert_eq!(out.expanded, 7);
}

#[test]
fn corner_rules_change_the_paper_path() {
    let t = paper();
    let grid = GridView::new(t.rows, t.cols, &t.blocked).unwrap();
    let allow = Options {
        corners: Corners::Allow,
        ..Options::default()
    };
    let a = find_path(&grid, t.start, t.goal, &allow)
        .unwrap()
        .path
        .unwrap();
    assert_eq!(a.cost, 62);
    // Forbidding corner cuts rules out 16 → 23 (past obstacle 22).
    let forbid = Options {
        corners: Corners::Forbid,
        ..Options::default()
    };
    let f = find_path(&grid, t.start, t.goal, &forbid)
        .unwrap()
        .path
        .unwrap();
    assert!(f.cost > 62, "cost {}", f.cost);
    assert!(!f.cells.windows(2).any(|w| w[0] == (2, 3) && w[1] == (3, 4)));
}
