//! `saa path`: A* on a text grid, printing the path, its cost and (with
//! `--trace`) the open/closed tables in the layout of the paper's TAB. 2–4.
//!
//! Node numbers are the paper's (1-based, row-major from the upper-left);
//! rows and columns in the output are 1-based too, so that
//! node = (row − 1)·cols + col.

use std::fmt::Write as _;
use std::path::PathBuf;
use std::process::ExitCode;

use anyhow::Context as _;
use skybench_saa::astar::{
    Corners, Costs, GridView, Heuristic, NodeRecord, Options, Outcome, find_path,
};
use skybench_saa::textgrid::TextGrid;

/// Arguments of `saa path`.
#[derive(clap::Args)]
pub struct PathArgs {
    /// Text grid: `.` free, `#` obstacle, `S` start, `G` goal.
    grid: PathBuf,
    /// Heuristic: city-block (the paper's), octile, euclidean, chebyshev, zero.
    #[arg(long, default_value = "city-block")]
    heuristic: Heuristic,
    /// Straight and diagonal step costs.
    #[arg(long, default_value = "10,14", value_parser = parse_costs)]
    costs: Costs,
    /// Diagonal moves past obstacles: allow, no-squeeze (default), forbid.
    #[arg(long, default_value = "no-squeeze", value_parser = parse_corners)]
    corners: Corners,
    /// Print the open and closed sets after every expansion.
    #[arg(long)]
    trace: bool,
    /// Print JSON: {"path", "cells", "cost", "expanded", "trace"}.
    #[arg(long)]
    json: bool,
}

fn parse_costs(s: &str) -> Result<Costs, String> {
    let (a, b) = s
        .split_once(',')
        .ok_or_else(|| format!("costs {s:?}: expected STRAIGHT,DIAGONAL"))?;
    let straight = a
        .trim()
        .parse::<u32>()
        .map_err(|e| format!("costs {s:?}: straight: {e}"))?;
    let diagonal = b
        .trim()
        .parse::<u32>()
        .map_err(|e| format!("costs {s:?}: diagonal: {e}"))?;
    if straight == 0 || diagonal < straight {
        return Err(format!("costs {s:?}: need 0 < straight ≤ diagonal"));
    }
    Ok(Costs { straight, diagonal })
}

fn parse_corners(s: &str) -> Result<Corners, String> {
    match s {
        "allow" => Ok(Corners::Allow),
        "no-squeeze" => Ok(Corners::NoSqueeze),
        "forbid" => Ok(Corners::Forbid),
        _ => Err(format!(
            "corners {s:?}: expected allow, no-squeeze or forbid"
        )),
    }
}

/// JSON output of `saa path`.
#[derive(serde::Serialize)]
struct JsonOut {
    path: Vec<usize>,
    cells: Vec<[usize; 2]>,
    cost: Option<u64>,
    expanded: usize,
    trace: Vec<JsonStep>,
}

#[derive(serde::Serialize)]
struct JsonStep {
    expanded: usize,
    open: Vec<JsonNode>,
    closed: Vec<JsonNode>,
}

#[derive(serde::Serialize)]
struct JsonNode {
    node: usize,
    row: usize,
    col: usize,
    f: u64,
    g: u64,
    h: u64,
    parent: Option<usize>,
}

fn json_node(r: &NodeRecord) -> JsonNode {
    JsonNode {
        node: r.node,
        row: r.row + 1,
        col: r.col + 1,
        f: r.f,
        g: r.g,
        h: r.h,
        parent: r.parent,
    }
}

/// Runs `saa path`: exit 0 with a path, 1 without one; errors exit 2.
pub fn run(args: PathArgs) -> anyhow::Result<ExitCode> {
    let text = std::fs::read_to_string(&args.grid)
        .with_context(|| format!("reading {}", args.grid.display()))?;
    let grid = TextGrid::parse(&text).with_context(|| format!("{}", args.grid.display()))?;
    let view = GridView::new(grid.rows, grid.cols, &grid.blocked)?;
    let opts = Options {
        costs: args.costs,
        heuristic: args.heuristic,
        corners: args.corners,
        trace: args.trace,
    };
    let out = find_path(&view, grid.start, grid.goal, &opts)?;
    let found = out.path.is_some();
    if args.json {
        println!("{}", render_json(&grid, &out)?);
    } else {
        print!("{}", render_text(&grid, &out, &opts));
    }
    Ok(if found {
        ExitCode::SUCCESS
    } else {
        ExitCode::from(1)
    })
}

fn render_json(grid: &TextGrid, out: &Outcome) -> anyhow::Result<String> {
    let cols = grid.cols;
    let (path, cells, cost) = match &out.path {
        Some(p) => (
            p.cells.iter().map(|&(r, c)| r * cols + c + 1).collect(),
            p.cells.iter().map(|&(r, c)| [r + 1, c + 1]).collect(),
            Some(p.cost),
        ),
        None => (Vec::new(), Vec::new(), None),
    };
    let trace = out
        .trace
        .iter()
        .map(|s| JsonStep {
            expanded: s.expanded.node,
            open: s.open.iter().map(json_node).collect(),
            closed: s.closed.iter().map(json_node).collect(),
        })
        .collect();
    Ok(serde_json::to_string(&JsonOut {
        path,
        cells,
        cost,
        expanded: out.expanded,
        trace,
    })?)
}

fn render_text(grid: &TextGrid, out: &Outcome, opts: &Options) -> String {
    let cols = grid.cols;
    let start = grid.start.0 * cols + grid.start.1 + 1;
    let goal = grid.goal.0 * cols + grid.goal.1 + 1;
    let name = |n: usize| -> String {
        if n == start {
            "S".into()
        } else if n == goal {
            "G".into()
        } else {
            n.to_string()
        }
    };
    let mut s = String::new();
    let _ = writeln!(
        s,
        "grid {}×{}, start S = node {start}, goal G = node {goal}, heuristic {}, costs {},{}",
        grid.rows, grid.cols, opts.heuristic, opts.costs.straight, opts.costs.diagonal
    );
    if opts.trace {
        let table = |s: &mut String, title: &str, rows: &[NodeRecord]| {
            let _ = writeln!(s, "  {title}");
            let _ = writeln!(
                s,
                "    {:>6} {:>6} {:>6} {:>6} {:>6}",
                "Nodes", "f(v)", "g(v)", "h(v)", "P"
            );
            for r in rows {
                let p = r.parent.map_or_else(|| "-".to_string(), name);
                let _ = writeln!(
                    s,
                    "    {:>6} {:>6} {:>6} {:>6} {:>6}",
                    name(r.node),
                    r.f,
                    r.g,
                    r.h,
                    p
                );
            }
        };
        for (k, step) in out.trace.iter().enumerate() {
            let _ = writeln!(s, "expansion {}: node {}", k + 1, name(step.expanded.node));
            table(&mut s, "open set", &step.open);
            table(&mut s, "closed set", &step.closed);
        }
    }
    match &out.path {
        Some(p) => {
            let nodes: Vec<String> = p
                .cells
                .iter()
                .map(|&(r, c)| name(r * cols + c + 1))
                .collect();
            let _ = writeln!(s, "path: {}", nodes.join(" – "));
            let cells: Vec<String> = p
                .cells
                .iter()
                .map(|&(r, c)| format!("{}:{} (row:col) = node {}", r + 1, c + 1, r * cols + c + 1))
                .collect();
            for c in cells {
                let _ = writeln!(s, "  {c}");
            }
            let _ = writeln!(s, "cost: {}", p.cost);
            let _ = writeln!(s, "expanded: {}", out.expanded);
            // Draw the grid with the path marked, for a quick look.
            let mut on_path = vec![false; grid.rows * cols];
            for &(r, c) in &p.cells {
                if let Some(v) = on_path.get_mut(r * cols + c) {
                    *v = true;
                }
            }
            for r in 0..grid.rows {
                let line: String = (0..cols)
                    .map(|c| {
                        let i = r * cols + c;
                        if (r, c) == grid.start {
                            'S'
                        } else if (r, c) == grid.goal {
                            'G'
                        } else if grid.blocked.get(i).copied().unwrap_or(false) {
                            '#'
                        } else if on_path.get(i).copied().unwrap_or(false) {
                            '*'
                        } else {
                            '.'
                        }
                    })
                    .collect();
                let _ = writeln!(s, "  {line}");
            }
        }
        None => {
            let _ = writeln!(s, "no path from S to G (expanded {} nodes)", out.expanded);
        }
    }
    s
}
