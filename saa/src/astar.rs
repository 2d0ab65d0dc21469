//! A* search on an 8-connected occupancy grid (paper §4.1.2), with the
//! paper's conventions: nodes numbered row-major from the upper-left corner
//! starting at 1, straight/diagonal step costs 10/14, and a per-expansion
//! trace of the open and closed sets (TAB. 2–4).
//!
//! Conventions (see `docs/saa-planning.md`):
//! - Costs are integers; g, h and f are `u64`.
//! - Ties in f are broken by larger g first, then by the most recently
//!   inserted node first (LIFO). Neighbours are generated in node-number
//!   order (row-major). This reproduces the order of the paper's TAB. 2.
//! - Diagonal moves may cut past one blocked corner cell but may not squeeze
//!   between two blocked cells ([`Corners::NoSqueeze`], the default); the
//!   paper's path (16 → 23 passes the corner of obstacle 22) needs this.
//! - The optional clearance cost is added, rounded to whole cost units, for
//!   every cell a move enters.

use std::collections::BinaryHeap;
use std::fmt;
use std::str::FromStr;

/// Largest grid (in cells) for which a trace may be recorded: a trace stores
/// the whole open set at every expansion, which is quadratic in grid size.
pub const TRACE_MAX_CELLS: usize = 4096;

/// Errors of the A* search.
#[derive(Debug, thiserror::Error, PartialEq)]
pub enum AStarError {
    /// The grid dimensions do not match the slice given.
    #[error("astar: grid is {rows}×{cols} = {expected} cells but the {what} slice has {got}")]
    SizeMismatch {
        /// Which slice is wrong ("blocked" or "clearance").
        what: &'static str,
        /// Rows of the grid.
        rows: usize,
        /// Columns of the grid.
        cols: usize,
        /// rows × cols.
        expected: usize,
        /// Length of the slice.
        got: usize,
    },
    /// The grid has no cells or too many to index with `u32`.
    #[error("astar: grid size {rows}×{cols} is not supported (need 1 ≤ cells < 2^32)")]
    BadSize {
        /// Rows of the grid.
        rows: usize,
        /// Columns of the grid.
        cols: usize,
    },
    /// A clearance penalty is negative, NaN or infinite.
    #[error(
        "astar: clearance penalty at row {row}, col {col} (0-based) is {value}; it must be finite and ≥ 0"
    )]
    BadClearance {
        /// Row (0-based).
        row: usize,
        /// Column (0-based).
        col: usize,
        /// The offending value.
        value: f32,
    },
    /// Start or goal lies outside the grid.
    #[error("astar: {which} ({row}, {col}) (0-based) is outside the {rows}×{cols} grid")]
    OutOfBounds {
        /// "start" or "goal".
        which: &'static str,
        /// Row (0-based).
        row: usize,
        /// Column (0-based).
        col: usize,
        /// Rows of the grid.
        rows: usize,
        /// Columns of the grid.
        cols: usize,
    },
    /// Start or goal is an obstacle cell.
    #[error("astar: {which} ({row}, {col}) (0-based) is an obstacle")]
    Blocked {
        /// "start" or "goal".
        which: &'static str,
        /// Row (0-based).
        row: usize,
        /// Column (0-based).
        col: usize,
    },
    /// Step costs that break the search (zero, or diagonal cheaper than straight).
    #[error(
        "astar: step costs straight={straight}, diagonal={diagonal} are invalid (need 0 < straight ≤ diagonal)"
    )]
    BadCosts {
        /// Straight step cost.
        straight: u32,
        /// Diagonal step cost.
        diagonal: u32,
    },
    /// A path cost (g or f) does not fit in 32 bits.
    #[error("astar: path cost exceeds 2^32 − 1; use smaller step costs or penalties")]
    CostOverflow,
    /// A trace was asked for on a grid too large to trace.
    #[error(
        "astar: trace requested on {cells} cells; tracing is limited to {TRACE_MAX_CELLS} cells"
    )]
    TraceTooLarge {
        /// Cells in the grid.
        cells: usize,
    },
}

/// Step costs of straight (horizontal/vertical) and diagonal moves.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Costs {
    /// Cost of a horizontal or vertical step (paper: 10).
    pub straight: u32,
    /// Cost of a diagonal step (paper: 14).
    pub diagonal: u32,
}

impl Default for Costs {
    fn default() -> Self {
        Self {
            straight: 10,
            diagonal: 14,
        }
    }
}

/// Heuristic estimate h(v) of the remaining cost to the goal.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum Heuristic {
    /// straight·(|dr|+|dc|): the paper's; inadmissible with diagonal moves.
    #[default]
    CityBlock,
    /// diagonal·min + straight·(max−min): exact on an empty grid, admissible.
    Octile,
    /// ⌊min(straight, diagonal/√2)·√(dr²+dc²)⌋: admissible.
    Euclidean,
    /// min(straight, diagonal)·max(|dr|,|dc|): admissible.
    Chebyshev,
    /// 0: Dijkstra's algorithm.
    Zero,
}

impl Heuristic {
    /// All heuristics with their command-line names.
    pub const ALL: [(&'static str, Heuristic); 5] = [
        ("city-block", Heuristic::CityBlock),
        ("octile", Heuristic::Octile),
        ("euclidean", Heuristic::Euclidean),
        ("chebyshev", Heuristic::Chebyshev),
        ("zero", Heuristic::Zero),
    ];

    /// h for a displacement of `dr` rows and `dc` columns under `costs`.
    pub fn estimate(self, dr: usize, dc: usize, costs: Costs) -> u64 {
        let s = u64::from(costs.straight);
        let d = u64::from(costs.diagonal);
        let (lo, hi) = if dr < dc {
            (dr as u64, dc as u64)
        } else {
            (dc as u64, dr as u64)
        };
        match self {
            Heuristic::CityBlock => s * (lo + hi),
            // A diagonal step never needs to cost more than two straight ones.
            Heuristic::Octile => d.min(2 * s) * lo + s * (hi - lo),
            Heuristic::Euclidean => {
                let unit = (s as f64).min(d as f64 / std::f64::consts::SQRT_2);
                let r = ((lo * lo + hi * hi) as f64).sqrt();
                (unit * r).floor() as u64
            }
            Heuristic::Chebyshev => s.min(d) * hi,
            Heuristic::Zero => 0,
        }
    }
}

impl FromStr for Heuristic {
    type Err = String;
    fn from_str(s: &str) -> Result<Self, Self::Err> {
        let want = s.to_ascii_lowercase().replace('_', "-");
        Heuristic::ALL
            .iter()
            .find(|(name, _)| *name == want || name.replace('-', "") == want)
            .map(|(_, h)| *h)
            .ok_or_else(|| {
                let names: Vec<&str> = Heuristic::ALL.iter().map(|(n, _)| *n).collect();
                format!(
                    "unknown heuristic {s:?}; expected one of {}",
                    names.join(", ")
                )
            })
    }
}

impl fmt::Display for Heuristic {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        let name = Heuristic::ALL
            .iter()
            .find(|(_, h)| h == self)
            .map_or("?", |(n, _)| *n);
        f.write_str(name)
    }
}

/// Which diagonal moves past obstacles are allowed.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum Corners {
    /// Any diagonal move into a free cell.
    Allow,
    /// Diagonal moves may pass one blocked corner cell, not two (default).
    #[default]
    NoSqueeze,
    /// Diagonal moves need both corner cells free.
    Forbid,
}

/// Options of one search.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct Options {
    /// Step costs.
    pub costs: Costs,
    /// Heuristic.
    pub heuristic: Heuristic,
    /// Corner-cutting rule.
    pub corners: Corners,
    /// Record the open/closed sets after every expansion.
    pub trace: bool,
}

/// A borrowed occupancy grid: row-major `blocked`, optional clearance penalty.
#[derive(Debug, Clone, Copy)]
pub struct GridView<'a> {
    rows: usize,
    cols: usize,
    blocked: &'a [bool],
    clearance: Option<&'a [f32]>,
}

impl<'a> GridView<'a> {
    /// A grid of `rows × cols` cells; `blocked` is row-major.
    pub fn new(rows: usize, cols: usize, blocked: &'a [bool]) -> Result<Self, AStarError> {
        let cells = rows
            .checked_mul(cols)
            .ok_or(AStarError::BadSize { rows, cols })?;
        if cells == 0 || cells >= u32::MAX as usize {
            return Err(AStarError::BadSize { rows, cols });
        }
        if blocked.len() != cells {
            return Err(AStarError::SizeMismatch {
                what: "blocked",
                rows,
                cols,
                expected: cells,
                got: blocked.len(),
            });
        }
        Ok(Self {
            rows,
            cols,
            blocked,
            clearance: None,
        })
    }

    /// Adds a per-cell penalty (in cost units) paid on entering each cell,
    /// e.g. derived from a distance transform.
    pub fn with_clearance(mut self, penalty: &'a [f32]) -> Result<Self, AStarError> {
        let cells = self.rows * self.cols;
        if penalty.len() != cells {
            return Err(AStarError::SizeMismatch {
                what: "clearance",
                rows: self.rows,
                cols: self.cols,
                expected: cells,
                got: penalty.len(),
            });
        }
        if let Some(i) = penalty.iter().position(|p| !p.is_finite() || *p < 0.0) {
            return Err(AStarError::BadClearance {
                row: i / self.cols,
                col: i % self.cols,
                value: penalty.get(i).copied().unwrap_or(f32::NAN),
            });
        }
        self.clearance = Some(penalty);
        Ok(self)
    }

    /// Number of rows.
    pub fn rows(&self) -> usize {
        self.rows
    }

    /// Number of columns.
    pub fn cols(&self) -> usize {
        self.cols
    }
}

/// The paper's node number (1-based, row-major from the upper-left corner)
/// of the 0-based cell (`row`, `col`).
pub fn node_number(cols: usize, row: usize, col: usize) -> usize {
    row * cols + col + 1
}

/// A found path.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Path {
    /// Cells from start to goal, 0-based (row, col).
    pub cells: Vec<(usize, usize)>,
    /// Total cost g(goal).
    pub cost: u64,
}

/// One node as listed in the paper's tables.
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Serialize)]
pub struct NodeRecord {
    /// Paper node number (1-based, row-major).
    pub node: usize,
    /// Row (0-based).
    pub row: usize,
    /// Column (0-based).
    pub col: usize,
    /// f = g + h.
    pub f: u64,
    /// Cost from the start.
    pub g: u64,
    /// Heuristic estimate to the goal.
    pub h: u64,
    /// Parent's node number; `None` for the start.
    pub parent: Option<usize>,
}

/// The open and closed sets right after one expansion.
#[derive(Debug, Clone, PartialEq, Eq, serde::Serialize)]
pub struct TraceStep {
    /// The node just expanded (moved to the closed set).
    pub expanded: NodeRecord,
    /// Open set in the order nodes would be taken from it.
    pub open: Vec<NodeRecord>,
    /// Closed set in the order nodes were closed.
    pub closed: Vec<NodeRecord>,
}

/// Result of a search.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Outcome {
    /// The path, or `None` when the goal is unreachable.
    pub path: Option<Path>,
    /// Nodes taken from the open set and closed (start and goal included).
    pub expanded: usize,
    /// Per-expansion trace (empty unless [`Options::trace`]).
    pub trace: Vec<TraceStep>,
}

/// Heap key packing (f, g, seq, idx) into one `u128` so that a single
/// integer comparison orders entries: smallest f, then largest g, then the
/// newest insertion. The heap is a max-heap, so keys are stored inverted.
fn pack(f: u32, g: u32, seq: u32, idx: u32) -> u128 {
    let k = (u128::from(f) << 96)
        | (u128::from(u32::MAX - g) << 64)
        | (u128::from(u32::MAX - seq) << 32)
        | u128::from(idx);
    !k
}

/// (g, idx) of a packed key.
fn unpack(key: u128) -> (u32, u32) {
    let k = !key;
    (u32::MAX - ((k >> 64) as u32), k as u32)
}

/// Neighbour offsets in node-number (row-major) order, with "is diagonal".
const NEIGHBOURS: [(isize, isize, bool); 8] = [
    (-1, -1, true),
    (-1, 0, false),
    (-1, 1, true),
    (0, -1, false),
    (0, 1, false),
    (1, -1, true),
    (1, 0, false),
    (1, 1, true),
];

/// Per-cell search state, kept together so a relaxation touches one cache line.
#[derive(Debug, Clone, Copy, Default)]
struct Cell {
    g: u32,
    parent: u32,
    seq: u32,
    /// `2·generation`: seen (open) this search; `2·generation + 1`: closed.
    stamp: u32,
}

/// Reusable A* state: a flat cell array stamped with a generation counter,
/// so a search allocates nothing once the buffers have grown to the grid.
#[derive(Debug, Default)]
pub struct Searcher {
    cells: Vec<Cell>,
    generation: u32,
    heap: BinaryHeap<u128>,
    closed_order: Vec<u32>,
}

impl Searcher {
    /// An empty searcher; buffers grow on first use.
    pub fn new() -> Self {
        Self::default()
    }

    fn prepare(&mut self, cells: usize) {
        if self.cells.len() < cells {
            self.cells.resize(cells, Cell::default());
        }
        self.generation = self.generation.wrapping_add(1);
        if self.generation == 0 || self.generation > u32::MAX / 2 - 1 {
            // Stamps would alias an old search: clear them and restart.
            self.cells.iter_mut().for_each(|c| c.stamp = 0);
            self.generation = 1;
        }
        self.heap.clear();
        self.closed_order.clear();
    }

    /// Searches from `start` to `goal` (0-based (row, col)).
    pub fn search(
        &mut self,
        grid: &GridView<'_>,
        start: (usize, usize),
        goal: (usize, usize),
        opts: &Options,
    ) -> Result<Outcome, AStarError> {
        let (rows, cols) = (grid.rows, grid.cols);
        let costs = opts.costs;
        if costs.straight == 0 || costs.diagonal < costs.straight {
            return Err(AStarError::BadCosts {
                straight: costs.straight,
                diagonal: costs.diagonal,
            });
        }
        for (which, (r, c)) in [("start", start), ("goal", goal)] {
            if r >= rows || c >= cols {
                return Err(AStarError::OutOfBounds {
                    which,
                    row: r,
                    col: c,
                    rows,
                    cols,
                });
            }
            if grid.blocked.get(r * cols + c).copied().unwrap_or(true) {
                return Err(AStarError::Blocked {
                    which,
                    row: r,
                    col: c,
                });
            }
        }
        let ncells = rows * cols;
        if opts.trace && ncells > TRACE_MAX_CELLS {
            return Err(AStarError::TraceTooLarge { cells: ncells });
        }
        self.prepare(ncells);
        let open_stamp = 2 * self.generation;
        let closed_stamp = open_stamp + 1;
        let (gr, gc) = goal;
        let h_rc = |r: usize, c: usize| -> u64 {
            opts.heuristic
                .estimate(r.abs_diff(gr), c.abs_diff(gc), costs)
        };
        let start_idx = start.0 * cols + start.1;
        let goal_idx = gr * cols + gc;
        let h0 = to_u32(h_rc(start.0, start.1))?;
        self.cells[start_idx] = Cell {
            g: 0,
            parent: start_idx as u32,
            seq: 0,
            stamp: open_stamp,
        };
        self.heap.push(pack(h0, 0, 0, start_idx as u32));
        let mut seq: u32 = 0;
        let mut trace = Vec::new();
        let straight = costs.straight;
        let diagonal = costs.diagonal;
        let blocked = grid.blocked;

        while let Some(key) = self.heap.pop() {
            let (g, idx) = unpack(key);
            let i = idx as usize;
            let cell = self.cells[i];
            // Lazy deletion: skip entries superseded by a cheaper g or already closed.
            if cell.stamp == closed_stamp || cell.g != g {
                continue;
            }
            self.cells[i].stamp = closed_stamp;
            self.closed_order.push(idx);
            if i == goal_idx {
                if opts.trace {
                    trace.push(self.snapshot(grid, i, goal, opts));
                }
                let path = self.reconstruct(cols, start_idx, goal_idx, u64::from(g));
                return Ok(Outcome {
                    path: Some(path),
                    expanded: self.closed_order.len(),
                    trace,
                });
            }
            let (r, c) = (i / cols, i % cols);
            for &(dr, dc, diag) in &NEIGHBOURS {
                let (nr, nc) = (r.wrapping_add_signed(dr), c.wrapping_add_signed(dc));
                // Wrapped-around negatives are huge and fail these checks too.
                if nr >= rows || nc >= cols {
                    continue;
                }
                let n = nr * cols + nc;
                if blocked[n] || self.cells[n].stamp == closed_stamp {
                    continue;
                }
                if diag && opts.corners != Corners::Allow {
                    let a = blocked[nr * cols + c];
                    let b = blocked[r * cols + nc];
                    let refuse = match opts.corners {
                        Corners::Forbid => a || b,
                        _ => a && b,
                    };
                    if refuse {
                        continue;
                    }
                }
                let mut step = if diag { diagonal } else { straight };
                if let Some(pen) = grid.clearance {
                    // Validated finite and ≥ 0 in `with_clearance`; `as` saturates.
                    step = step.saturating_add(pen[n].round() as u32);
                }
                let ng = g.checked_add(step).ok_or(AStarError::CostOverflow)?;
                let nc_ = self.cells[n];
                if nc_.stamp == open_stamp && nc_.g <= ng {
                    continue;
                }
                let f = to_u32(u64::from(ng) + h_rc(nr, nc))?;
                seq = seq.wrapping_add(1);
                self.cells[n] = Cell {
                    g: ng,
                    parent: idx,
                    seq,
                    stamp: open_stamp,
                };
                self.heap.push(pack(f, ng, seq, n as u32));
            }
            if opts.trace {
                trace.push(self.snapshot(grid, i, goal, opts));
            }
        }
        Ok(Outcome {
            path: None,
            expanded: self.closed_order.len(),
            trace,
        })
    }

    fn record(
        &self,
        grid: &GridView<'_>,
        i: usize,
        goal: (usize, usize),
        opts_h: (Heuristic, Costs),
    ) -> NodeRecord {
        let cols = grid.cols;
        let cell = self.cells[i];
        let g = u64::from(cell.g);
        let (r, c) = (i / cols, i % cols);
        let h = opts_h
            .0
            .estimate(r.abs_diff(goal.0), c.abs_diff(goal.1), opts_h.1);
        let p = cell.parent as usize;
        NodeRecord {
            node: i + 1,
            row: r,
            col: c,
            f: g + h,
            g,
            h,
            parent: (p != i).then_some(p + 1),
        }
    }

    fn snapshot(
        &self,
        grid: &GridView<'_>,
        expanded: usize,
        goal: (usize, usize),
        opts: &Options,
    ) -> TraceStep {
        let hc = (opts.heuristic, opts.costs);
        let open_stamp = 2 * self.generation;
        let mut open: Vec<NodeRecord> = (0..grid.rows * grid.cols)
            .filter(|&i| self.cells[i].stamp == open_stamp)
            .map(|i| self.record(grid, i, goal, hc))
            .collect();
        // Same order as the heap pops: f ascending, g descending, newest first.
        open.sort_by(|a, b| {
            let (sa, sb) = (self.cells[a.node - 1].seq, self.cells[b.node - 1].seq);
            a.f.cmp(&b.f).then(b.g.cmp(&a.g)).then(sb.cmp(&sa))
        });
        TraceStep {
            expanded: self.record(grid, expanded, goal, hc),
            open,
            closed: self
                .closed_order
                .iter()
                .map(|&i| self.record(grid, i as usize, goal, hc))
                .collect(),
        }
    }

    fn reconstruct(&self, cols: usize, start: usize, goal: usize, cost: u64) -> Path {
        let mut cells = vec![(goal / cols, goal % cols)];
        let mut i = goal;
        while i != start {
            i = self.cells[i].parent as usize;
            cells.push((i / cols, i % cols));
        }
        cells.reverse();
        Path { cells, cost }
    }
}

fn to_u32(v: u64) -> Result<u32, AStarError> {
    u32::try_from(v).map_err(|_| AStarError::CostOverflow)
}

/// One-shot search with a fresh [`Searcher`].
pub fn find_path(
    grid: &GridView<'_>,
    start: (usize, usize),
    goal: (usize, usize),
    opts: &Options,
) -> Result<Outcome, AStarError> {
    Searcher::new().search(grid, start, goal, opts)
}
