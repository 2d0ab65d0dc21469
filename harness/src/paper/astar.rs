//! TAB. 2–4 and FIG. 11/12: the paper's A* example on its 6 × 6 grid (start
//! node 8, goal 36, obstacles 22, 27, 28; city-block heuristic, costs 10/14),
//! our open and closed sets beside the paper's, and a picture of the grid
//! with the path S–15–16–23–30–36.

use std::path::{Path, PathBuf};

use plotters::coord::Shift;
use plotters::prelude::*;
use serde::Serialize;
use skybench_saa::astar::{GridView, NodeRecord, Options, find_path, node_number};
use skybench_saa::textgrid::TextGrid;

use super::{PaperError, both_formats};
use crate::plot::PlotError;

/// The paper's FIG. 11 grid as text (`.` free, `#` obstacle, `S` start, `G` goal);
/// the same as `saa/tests/data/paper_astar.txt`.
pub const PAPER_GRID: &str = "......\n.S....\n......\n...#..\n..##..\n.....G\n";

/// One row of a TAB. 2–4 style table.
#[derive(Debug, Clone, PartialEq, Eq, Serialize)]
pub struct TableRow {
    /// Node as the paper writes it ("S", or its number).
    pub node: String,
    /// f(v), `None` printed as "-".
    pub f: Option<u64>,
    /// g(v).
    pub g: Option<u64>,
    /// h(v).
    pub h: Option<u64>,
    /// Predecessor ("S", a number, or "-").
    pub parent: String,
}

impl TableRow {
    /// The row in the summary's fixed-width layout: `Nodes f(v) g(v) h(v) P`.
    pub fn text(&self) -> String {
        let n = |v: Option<u64>| v.map_or_else(|| "-".to_string(), |v| v.to_string());
        format!(
            "{:>5} {:>5} {:>5} {:>5} {:>4}",
            self.node,
            n(self.f),
            n(self.g),
            n(self.h),
            self.parent
        )
    }

    fn paper(node: &str, f: u64, g: u64, h: u64, parent: &str) -> Self {
        Self {
            node: node.into(),
            f: Some(f),
            g: Some(g),
            h: Some(h),
            parent: parent.into(),
        }
    }

    fn start_dashes() -> Self {
        Self {
            node: "S".into(),
            f: None,
            g: None,
            h: None,
            parent: "-".into(),
        }
    }
}

/// Numbers of the A* example.
#[derive(Debug, Clone, Serialize)]
pub struct AStarResult {
    /// The grid searched.
    pub grid: String,
    /// Start node number (8).
    pub start_node: usize,
    /// Goal node number (36).
    pub goal_node: usize,
    /// Obstacle node numbers.
    pub obstacles: Vec<usize>,
    /// TAB. 2 ours: the open set after expanding S, in pop order.
    pub tab2_ours: Vec<TableRow>,
    /// TAB. 2 as printed.
    pub tab2_paper: Vec<TableRow>,
    /// TAB. 3 ours: the closed set after the second expansion.
    pub tab3_ours: Vec<TableRow>,
    /// TAB. 3 as printed.
    pub tab3_paper: Vec<TableRow>,
    /// TAB. 4 ours: the final closed set, nodes on the path.
    pub tab4_ours: Vec<TableRow>,
    /// TAB. 4 as printed (node 30 misprinted).
    pub tab4_paper: Vec<TableRow>,
    /// Our complete final closed set, in closing order.
    pub closed_full: Vec<TableRow>,
    /// Path node numbers, start to goal.
    pub path: Vec<usize>,
    /// Path cost.
    pub cost: u64,
    /// Nodes expanded.
    pub expanded: usize,
    /// Rows where ours and the paper's differ, explained.
    pub differences: Vec<String>,
    /// Final open set (for the picture), pop order.
    pub open_final: Vec<TableRow>,
}

fn label(n: usize, start: usize) -> String {
    if n == start {
        "S".into()
    } else {
        n.to_string()
    }
}

fn row_of(r: &NodeRecord, start: usize) -> TableRow {
    TableRow {
        node: label(r.node, start),
        f: Some(r.f),
        g: Some(r.g),
        h: Some(r.h),
        parent: r.parent.map_or_else(|| "-".into(), |p| label(p, start)),
    }
}

fn saa(message: impl std::fmt::Display) -> PaperError {
    PaperError::Saa {
        figure: "TAB. 2-4",
        message: message.to_string(),
    }
}

/// Runs the example with the paper's settings (the library defaults) and a trace.
pub(crate) fn reproduce() -> Result<AStarResult, PaperError> {
    let t = TextGrid::parse(PAPER_GRID).map_err(saa)?;
    let grid = GridView::new(t.rows, t.cols, &t.blocked).map_err(saa)?;
    let opts = Options {
        trace: true,
        ..Options::default()
    };
    let out = find_path(&grid, t.start, t.goal, &opts).map_err(saa)?;
    let start = node_number(t.cols, t.start.0, t.start.1);
    let goal = node_number(t.cols, t.goal.0, t.goal.1);
    let path = out.path.ok_or_else(|| saa("no path on the paper's grid"))?;
    let nodes: Vec<usize> = path
        .cells
        .iter()
        .map(|&(r, c)| node_number(t.cols, r, c))
        .collect();
    let first = out.trace.first().ok_or_else(|| saa("empty trace"))?;
    let second = out.trace.get(1).ok_or_else(|| saa("trace has one step"))?;
    let last = out.trace.last().ok_or_else(|| saa("empty trace"))?;

    let mut tab2_ours = vec![TableRow::start_dashes()];
    tab2_ours.extend(first.open.iter().map(|r| row_of(r, start)));
    let tab3_ours: Vec<TableRow> = second.closed.iter().map(|r| row_of(r, start)).collect();
    let tab4_ours: Vec<TableRow> = last
        .closed
        .iter()
        .filter(|r| nodes.contains(&r.node))
        .map(|r| row_of(r, start))
        .collect();
    let closed_full: Vec<TableRow> = last.closed.iter().map(|r| row_of(r, start)).collect();
    let open_final: Vec<TableRow> = last.open.iter().map(|r| row_of(r, start)).collect();

    let p = TableRow::paper;
    let tab2_paper = vec![
        TableRow::start_dashes(),
        p("15", 74, 14, 60, "S"),
        p("14", 80, 10, 70, "S"),
        p("9", 80, 10, 70, "S"),
        p("13", 94, 14, 80, "S"),
        p("3", 94, 14, 80, "S"),
        p("7", 100, 10, 90, "S"),
        p("2", 100, 10, 90, "S"),
        p("1", 114, 14, 100, "S"),
    ];
    let tab3_paper = vec![TableRow::start_dashes(), p("15", 74, 14, 60, "S")];
    let tab4_paper = vec![
        TableRow::start_dashes(),
        p("15", 74, 14, 60, "S"),
        p("16", 74, 24, 50, "15"),
        p("23", 68, 38, 30, "16"),
        p("30", 62, 32, 30, "23"),
        p("36", 62, 62, 0, "30"),
    ];

    let mut differences = Vec::new();
    for (name, ours, paper) in [
        ("TAB. 2", &tab2_ours, &tab2_paper),
        ("TAB. 3", &tab3_ours, &tab3_paper),
        ("TAB. 4", &tab4_ours, &tab4_paper),
    ] {
        for (o, pp) in ours.iter().zip(paper.iter()).skip(1) {
            if o != pp {
                let why = if o.node == "30" {
                    "paper misprint: its f = 62 fits only g = 38 + 14 = 52 and h = 10·1 = 10 \
                     (node 30 is one row above the goal); we print the consistent values"
                        .to_string()
                } else {
                    "differs".to_string()
                };
                let v = |r: &TableRow| {
                    [r.f, r.g, r.h]
                        .iter()
                        .map(|x| x.map_or_else(|| "-".to_string(), |x| x.to_string()))
                        .collect::<Vec<_>>()
                        .join("/")
                };
                differences.push(format!(
                    "{name} node {}: ours f/g/h {}, paper {} — {why}",
                    o.node,
                    v(o),
                    v(pp)
                ));
            }
        }
        if ours.len() != paper.len() {
            differences.push(format!(
                "{name}: ours has {} rows, the paper {}",
                ours.len(),
                paper.len()
            ));
        }
    }

    Ok(AStarResult {
        grid: PAPER_GRID.to_string(),
        start_node: start,
        goal_node: goal,
        obstacles: (0..t.rows * t.cols)
            .filter(|&i| t.blocked.get(i).copied().unwrap_or(false))
            .map(|i| i + 1)
            .collect(),
        tab2_ours,
        tab2_paper,
        tab3_ours,
        tab3_paper,
        tab4_ours,
        tab4_paper,
        closed_full,
        path: nodes,
        cost: path.cost,
        expanded: out.expanded,
        differences,
        open_final,
    })
}

/// Draws `fig11-12-astar.svg` and `.png`.
pub(crate) fn draw(a: &AStarResult, out: &Path) -> Result<Vec<PathBuf>, PaperError> {
    both_formats(out, "fig11-12-astar", |p| {
        let size = (1100, 700);
        match crate::plot::Format::of(p)? {
            crate::plot::Format::Svg => render(a, SVGBackend::new(p, size).into_drawing_area(), p),
            crate::plot::Format::Png => {
                crate::plot::png_file(p, size, p, |b| render(a, b.into_drawing_area(), p))
            }
        }
    })
}

const SIDE: usize = 6;

fn render<DB: DrawingBackend>(
    a: &AStarResult,
    root: DrawingArea<DB, Shift>,
    path: &Path,
) -> Result<(), PlotError> {
    let e = |x| crate::plot::draw_err(path, x);
    root.fill(&WHITE).map_err(e)?;
    let root = root
        .titled(
            "FIG. 11/12 — A* on the paper's 6 × 6 grid (h = city-block, g steps 10/14)",
            ("sans-serif", 24),
        )
        .map_err(e)?;
    let (left, right) = root.split_horizontally(660);
    let mut chart = ChartBuilder::on(&left)
        .margin(20)
        .x_label_area_size(35)
        .y_label_area_size(45)
        .build_cartesian_2d(0.0..SIDE as f64, 0.0..SIDE as f64)
        .map_err(e)?;
    // Ticks at cell centres, numbered like the paper (columns 1–6, rows 1–6 from the top).
    chart
        .configure_mesh()
        .disable_mesh()
        .x_labels(SIDE * 2 + 1)
        .y_labels(SIDE * 2 + 1)
        .x_label_formatter(&|v| {
            let k = v - v.floor();
            if (k - 0.5).abs() < 0.01 {
                format!("{}", v.floor() as usize + 1)
            } else {
                String::new()
            }
        })
        .y_label_formatter(&|v| {
            let k = v - v.floor();
            if (k - 0.5).abs() < 0.01 {
                format!("{}", SIDE - v.floor() as usize)
            } else {
                String::new()
            }
        })
        .x_desc("column")
        .y_desc("row")
        .draw()
        .map_err(e)?;

    let cell = |node: usize| -> (f64, f64) {
        let i = node.saturating_sub(1);
        ((i % SIDE) as f64, (SIDE - 1 - i / SIDE) as f64)
    };
    let node_of = |label: &str| -> Option<usize> {
        if label == "S" {
            Some(a.start_node)
        } else {
            label.parse().ok()
        }
    };
    let closed: Vec<usize> = a
        .closed_full
        .iter()
        .filter_map(|r| node_of(&r.node))
        .collect();
    let open: Vec<usize> = a
        .open_final
        .iter()
        .filter_map(|r| node_of(&r.node))
        .collect();
    let obstacle = RGBColor(220, 60, 50);
    let closed_fill = RGBColor(190, 215, 240);
    let open_fill = RGBColor(255, 243, 190);
    for node in 1..=SIDE * SIDE {
        let (x, y) = cell(node);
        let fill = if a.obstacles.contains(&node) {
            obstacle
        } else if closed.contains(&node) {
            closed_fill
        } else if open.contains(&node) {
            open_fill
        } else {
            WHITE
        };
        chart
            .draw_series(std::iter::once(Rectangle::new(
                [(x, y), (x + 1.0, y + 1.0)],
                fill.filled(),
            )))
            .map_err(e)?;
    }
    for k in 0..=SIDE {
        let k = k as f64;
        chart
            .draw_series([
                PathElement::new(vec![(k, 0.0), (k, SIDE as f64)], BLACK.mix(0.6)),
                PathElement::new(vec![(0.0, k), (SIDE as f64, k)], BLACK.mix(0.6)),
            ])
            .map_err(e)?;
    }
    // Values f, g, h of every node in the final open or closed set.
    let values: Vec<&TableRow> = a.closed_full.iter().chain(a.open_final.iter()).collect();
    for node in 1..=SIDE * SIDE {
        let (x, y) = cell(node);
        let name = if node == a.start_node {
            "S".to_string()
        } else if node == a.goal_node {
            "G".to_string()
        } else {
            String::new()
        };
        chart
            .draw_series(std::iter::once(Text::new(
                node.to_string(),
                (x + 0.05, y + 0.95),
                ("sans-serif", 15).into_font(),
            )))
            .map_err(e)?;
        if !name.is_empty() {
            chart
                .draw_series(std::iter::once(Text::new(
                    name,
                    (x + 0.6, y + 0.95),
                    ("sans-serif", 28).into_font().style(FontStyle::Bold),
                )))
                .map_err(e)?;
        }
        if let Some(r) = values.iter().find(|r| node_of(&r.node) == Some(node)) {
            let n = |v: Option<u64>| v.map_or_else(|| "-".into(), |v| v.to_string());
            chart
                .draw_series(std::iter::once(Text::new(
                    format!("f {}  g {}  h {}", n(r.f), n(r.g), n(r.h)),
                    (x + 0.05, y + 0.22),
                    ("sans-serif", 12).into_font(),
                )))
                .map_err(e)?;
        }
    }
    let centres: Vec<(f64, f64)> = a
        .path
        .iter()
        .map(|&n| {
            let (x, y) = cell(n);
            (x + 0.5, y + 0.5)
        })
        .collect();
    chart
        .draw_series(std::iter::once(PathElement::new(
            centres.clone(),
            BLUE.stroke_width(4),
        )))
        .map_err(e)?;
    chart
        .draw_series(centres.iter().map(|c| Circle::new(*c, 6, BLUE.filled())))
        .map_err(e)?;

    // Right: legend and the numbers.
    let path_text = a
        .path
        .iter()
        .map(|&n| {
            if n == a.start_node {
                "S".to_string()
            } else {
                n.to_string()
            }
        })
        .collect::<Vec<_>>()
        .join("–");
    let mut lines = vec![
        format!("path: {path_text}"),
        format!("cost: {} (paper: 62)", a.cost),
        format!("nodes expanded: {}", a.expanded),
        String::new(),
        "TAB. 4 (ours, path nodes):".to_string(),
        " Nodes  f(v)  g(v)  h(v)    P".to_string(),
    ];
    lines.extend(a.tab4_ours.iter().map(TableRow::text));
    lines.push(String::new());
    lines.push("paper's TAB. 4 prints node 30 as".into());
    lines.push("g = 32, h = 30: a misprint (f = 62".into());
    lines.push("needs g = 52, h = 10, shown here).".into());
    lines.push(String::new());
    lines.push("Our closed set also holds node 21".into());
    lines.push("(f = 74, ties with 16, newer).".into());
    let font = ("monospace", 16).into_font();
    for (i, l) in lines.iter().enumerate() {
        right
            .draw(&Text::new(
                l.clone(),
                (10, 150 + 24 * i as i32),
                font.clone(),
            ))
            .map_err(e)?;
    }
    let legend: [(RGBColor, &str); 4] = [
        (obstacle, "obstacle (22, 27, 28)"),
        (closed_fill, "closed set"),
        (open_fill, "open set at the end"),
        (BLUE, "path"),
    ];
    for (i, (colour, text)) in legend.iter().enumerate() {
        let y = 30 + 26 * i as i32;
        right
            .draw(&Rectangle::new([(10, y - 8), (34, y + 8)], colour.filled()))
            .map_err(e)?;
        right
            .draw(&Rectangle::new([(10, y - 8), (34, y + 8)], BLACK))
            .map_err(e)?;
        right
            .draw(&Text::new(
                text.to_string(),
                (44, y - 8),
                ("sans-serif", 16).into_font(),
            ))
            .map_err(e)?;
    }
    root.present().map_err(e)?;
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn embedded_grid_is_the_saa_test_grid() {
        let file = include_str!("../../../saa/tests/data/paper_astar.txt");
        assert_eq!(file.trim_end(), PAPER_GRID.trim_end());
    }

    #[test]
    fn row_text_layout() {
        assert_eq!(
            TableRow::paper("15", 74, 14, 60, "S").text(),
            "   15    74    14    60    S"
        );
        assert_eq!(
            TableRow::start_dashes().text(),
            "    S     -     -     -    -"
        );
    }
}
