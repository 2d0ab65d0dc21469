//! Distance transforms of an occupancy grid (paper §4.1.1, FIG. 7/8):
//! chessboard, city-block, chamfer and exact Euclidean, their incremental
//! ("only changed nodes") updates, and the normalised occupancy map.
//!
//! # What the numbers mean
//!
//! Every transform gives, per cell, the distance **in cells** from the cell's
//! centre to the centre of the nearest occupied cell: 0 on occupied cells,
//! `f32::INFINITY` everywhere when the grid has no occupied cell at all.
//! Grids are row-major `&[bool]` masks (`true` = occupied), as
//! [`crate::grid::OccupancyGrid::occupied`] gives them.
//!
//! # Algorithms
//!
//! - **Chessboard, city-block, chamfer**: the two-pass mask scan of FIG. 7
//!   (forward from the top-left corner, backward from the bottom-right), with
//!   integer weights D1 (axial step) and D2 (diagonal step). Chessboard is
//!   D1 = D2 = 1, city-block D1 = 1, D2 = 2 (a diagonal costs the same as two
//!   axial steps, so it never helps). For 0 < D1 ≤ D2 ≤ 2·D1 the two passes
//!   give the exact shortest-path distance with those steps (Rosenfeld–Pfaltz,
//!   Borgefors), so chessboard and city-block are exact. Chamfer results are
//!   in units of D1, i.e. divided by D1 to get cells. The default chamfer
//!   weights are Borgefors' 3/4 (worst error ≈ 5.7 % of the Euclidean
//!   distance); the paper's A* step costs 10/14 are [`ChamferWeights::PAPER_10_14`].
//!   Each pass first takes the previous row's three neighbours for a whole row
//!   (a loop the compiler vectorises) and then runs the one serial chain along
//!   the row.
//! - **Exact Euclidean**: separable, on squared distances in cells². Phase 1
//!   gives each cell g = the distance to the nearest obstacle in its column
//!   (two row-by-row sweeps, in memory order, vectorised). Phase 2 needs, per
//!   row, `d²(x) = min_i (x − i)² + g(i)²`, done one of two exact ways:
//!   1. a *widening window* (the fast path): for k = 1, 2, … take
//!      `min(g(x ± k)² + k²)` over the whole row in f32 (integers < 2²⁴, so
//!      exact); once every value of the row is ≤ (k + 1)², no farther
//!      column can lower any of them and the row is done. No data-dependent
//!      branch, so it vectorises; each block of 64 cells stops at its own k
//!      (≈ 5–15 with 1–5 % obstacles).
//!   2. Meijster, Roerdink & Hesselink's linear-time lower envelope of the
//!      parabolas `(x − i)² + g(i)²` in `u32` integers (integer comparisons,
//!      one division per parabola pushed), for rows that would need a window
//!      wider than 32, and for grids of 4096 rows or more.
//!
//!   Both are linear in the number of cells (the window is bounded by 32).
//!
//! # Incremental updates
//!
//! Adding an obstacle at `s` can only lower distances, and the new value of a
//! cell is `min(old, |p − s|)`. [`IncrementalEdt`] visits only the cells
//! around `s` where that can matter, by a wavefront from `s`:
//!
//! - Euclidean: a cell p gets closer only if it lies in the (convex) Voronoi
//!   cell of `s`. The digital line from `s` to such a p stays within ½ cell
//!   of the segment, whose points are all closer to `s` than to any old
//!   obstacle; hence every cell q on that digital line has
//!   `|q − s| < d_old(q) + 1`. The wavefront spreads over 8-neighbours through
//!   exactly those cells, so it reaches every cell that changes, and the
//!   result equals a full recompute (tested against it).
//! - Chamfer family ([`IncrementalChamfer`]): the distance is a shortest-path
//!   distance, so every cell on a shortest path from `s` to a changed cell
//!   changes too; the wavefront spreads through changed cells only.
//!
//! Removing an obstacle can raise distances far away; removals recompute the
//! whole transform (exact, not incremental).
//!
//! # Normalised occupancy map (FIG. 8)
//!
//! `n = min(d / d_sat, 1)`: 0 (black) on obstacles, 1 (white) far away.
//! [`Saturation::MaxDistance`] (the default) takes d_sat = the largest finite
//! distance in the map, so the shade runs over the whole range like the
//! paper's maps; [`Saturation::Cells`] fixes d_sat, e.g. a safety radius.
//! A map with no obstacle is 1 everywhere.

use std::collections::VecDeque;

use thiserror::Error;

use crate::grid::MAX_SIDE;

/// Squared distance meaning "no occupied cell anywhere".
pub const INF_SQ: u32 = u32::MAX;

/// Largest chamfer weight; keeps path costs inside `u32` on the largest grid.
pub const MAX_CHAMFER_WEIGHT: u32 = 65_535;

/// Errors of the distance transforms.
#[derive(Debug, Error, Clone, PartialEq)]
pub enum DistanceError {
    /// The mask's length does not equal rows × cols.
    #[error("distance transform: mask has {len} cells, expected {rows} × {cols}")]
    ShapeMismatch {
        /// Mask length.
        len: usize,
        /// Rows.
        rows: usize,
        /// Columns.
        cols: usize,
    },
    /// A side is larger than [`MAX_SIDE`].
    #[error("distance transform: {rows} × {cols} exceeds the largest side of {MAX_SIDE} cells")]
    TooLarge {
        /// Rows.
        rows: usize,
        /// Columns.
        cols: usize,
    },
    /// Chamfer weights outside 0 < D1 ≤ D2 ≤ 2·D1 ≤ 2·65535.
    #[error(
        "chamfer weights D1 = {d1}, D2 = {d2}: need 0 < D1 ≤ D2 ≤ min(2·D1, {MAX_CHAMFER_WEIGHT})"
    )]
    BadChamferWeights {
        /// Axial weight.
        d1: u32,
        /// Diagonal weight.
        d2: u32,
    },
    /// A cell index lies outside the grid.
    #[error("distance transform: cell ({row}, {col}) is outside the {rows} × {cols} grid")]
    OutOfBounds {
        /// Row asked for.
        row: usize,
        /// Column asked for.
        col: usize,
        /// Rows.
        rows: usize,
        /// Columns.
        cols: usize,
    },
    /// A saturation distance that is not finite and > 0.
    #[error("normalisation: saturation distance must be finite and > 0 cells, got {0}")]
    BadSaturation(f32),
}

/// Axial (D1) and diagonal (D2) step weights of a 3 × 3 chamfer mask.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct ChamferWeights {
    d1: u32,
    d2: u32,
}

impl ChamferWeights {
    /// Borgefors' 3/4 mask, the default.
    pub const BORGEFORS_3_4: ChamferWeights = ChamferWeights { d1: 3, d2: 4 };
    /// The paper's A* step costs, 10 axial / 14 diagonal.
    pub const PAPER_10_14: ChamferWeights = ChamferWeights { d1: 10, d2: 14 };
    /// Chessboard distance as a chamfer mask.
    pub const CHESSBOARD: ChamferWeights = ChamferWeights { d1: 1, d2: 1 };
    /// City-block distance as a chamfer mask (a diagonal is two axial steps).
    pub const CITY_BLOCK: ChamferWeights = ChamferWeights { d1: 1, d2: 2 };

    /// Weights D1 (axial) and D2 (diagonal); 0 < D1 ≤ D2 ≤ 2·D1 keeps two passes exact.
    pub fn new(d1: u32, d2: u32) -> Result<Self, DistanceError> {
        if d1 == 0 || d2 < d1 || d2 > d1.saturating_mul(2) || d2 > MAX_CHAMFER_WEIGHT {
            return Err(DistanceError::BadChamferWeights { d1, d2 });
        }
        Ok(Self { d1, d2 })
    }

    /// Axial weight D1.
    pub fn d1(self) -> u32 {
        self.d1
    }

    /// Diagonal weight D2.
    pub fn d2(self) -> u32 {
        self.d2
    }

    /// Chamfer distance between two cells `dr` rows and `dc` columns apart, in weight units.
    pub fn between(self, dr: usize, dc: usize) -> u64 {
        let (big, small) = if dr >= dc {
            (dr as u64, dc as u64)
        } else {
            (dc as u64, dr as u64)
        };
        (big - small) * self.d1 as u64 + small * self.d2 as u64
    }
}

impl Default for ChamferWeights {
    fn default() -> Self {
        Self::BORGEFORS_3_4
    }
}

/// A distance metric for [`distance_transform`].
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Metric {
    /// max(|Δrow|, |Δcol|), eq. (7).
    Chessboard,
    /// |Δrow| + |Δcol|, eq. (8).
    CityBlock,
    /// Shortest path with D1/D2 steps, in units of D1 (FIG. 7).
    Chamfer(ChamferWeights),
    /// √(Δrow² + Δcol²), eq. (9), exact.
    Euclidean,
}

/// A per-cell distance map in cells (row-major), 0 on occupied cells.
#[derive(Debug, Clone, PartialEq)]
pub struct DistanceField {
    rows: usize,
    cols: usize,
    values: Vec<f32>,
}

/// How [`DistanceField::normalized`] picks the saturation distance d_sat.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub enum Saturation {
    /// d_sat = the largest finite distance of the map (the farthest cell is 1).
    #[default]
    MaxDistance,
    /// A fixed d_sat in cells.
    Cells(f32),
}

impl DistanceField {
    /// Number of rows.
    pub fn rows(&self) -> usize {
        self.rows
    }

    /// Number of columns.
    pub fn cols(&self) -> usize {
        self.cols
    }

    /// Distances, row-major.
    pub fn values(&self) -> &[f32] {
        &self.values
    }

    /// Distance at a cell, `None` outside the grid.
    pub fn get(&self, row: usize, col: usize) -> Option<f32> {
        if row < self.rows && col < self.cols {
            self.values.get(row * self.cols + col).copied()
        } else {
            None
        }
    }

    /// Largest finite distance, `None` if there is none (empty map, or no obstacle).
    pub fn max_finite(&self) -> Option<f32> {
        self.values
            .iter()
            .copied()
            .filter(|v| v.is_finite())
            .reduce(f32::max)
    }

    /// The normalised occupancy map of FIG. 8, `min(d / d_sat, 1)` per cell.
    pub fn normalized(&self, saturation: Saturation) -> Result<Vec<f32>, DistanceError> {
        let d_sat = match saturation {
            Saturation::Cells(c) if c.is_finite() && c > 0.0 => c,
            Saturation::Cells(c) => return Err(DistanceError::BadSaturation(c)),
            Saturation::MaxDistance => self.max_finite().unwrap_or(0.0),
        };
        Ok(self
            .values
            .iter()
            .map(|&d| {
                if d <= 0.0 {
                    0.0
                } else if d_sat <= 0.0 {
                    // Only obstacles are finite (all occupied) or none are (no obstacle).
                    1.0
                } else {
                    (d / d_sat).min(1.0)
                }
            })
            .collect())
    }
}

fn check_shape(occupied: &[bool], rows: usize, cols: usize) -> Result<(), DistanceError> {
    if rows > MAX_SIDE || cols > MAX_SIDE {
        return Err(DistanceError::TooLarge { rows, cols });
    }
    if occupied.len() != rows * cols {
        return Err(DistanceError::ShapeMismatch {
            len: occupied.len(),
            rows,
            cols,
        });
    }
    Ok(())
}

/// The distance transform of a row-major occupied mask under `metric`.
pub fn distance_transform(
    occupied: &[bool],
    rows: usize,
    cols: usize,
    metric: Metric,
) -> Result<DistanceField, DistanceError> {
    let values = match metric {
        Metric::Euclidean => euclidean_squared(occupied, rows, cols)?
            .into_iter()
            .map(sq_to_cells)
            .collect(),
        Metric::Chessboard => chamfer_units(occupied, rows, cols, ChamferWeights::CHESSBOARD)?,
        Metric::CityBlock => chamfer_units(occupied, rows, cols, ChamferWeights::CITY_BLOCK)?,
        Metric::Chamfer(w) => chamfer_units(occupied, rows, cols, w)?,
    };
    Ok(DistanceField { rows, cols, values })
}

fn sq_to_cells(d2: u32) -> f32 {
    if d2 == INF_SQ {
        f32::INFINITY
    } else {
        (d2 as f64).sqrt() as f32
    }
}

fn chamfer_units(
    occupied: &[bool],
    rows: usize,
    cols: usize,
    w: ChamferWeights,
) -> Result<Vec<f32>, DistanceError> {
    let raw = chamfer_raw(occupied, rows, cols, w)?;
    let d1 = w.d1 as f32;
    Ok(raw
        .into_iter()
        .map(|v| {
            if v == u32::MAX {
                f32::INFINITY
            } else {
                v as f32 / d1
            }
        })
        .collect())
}

/// Two-pass chamfer transform (FIG. 7) in weight units; `u32::MAX` = no obstacle.
pub fn chamfer_raw(
    occupied: &[bool],
    rows: usize,
    cols: usize,
    w: ChamferWeights,
) -> Result<Vec<u32>, DistanceError> {
    check_shape(occupied, rows, cols)?;
    // Re-validate: the fields are private, but keep the invariant local.
    let w = ChamferWeights::new(w.d1, w.d2)?;
    let mut d: Vec<u32> = occupied
        .iter()
        .map(|&o| if o { 0 } else { u32::MAX })
        .collect();
    if rows == 0 || cols == 0 {
        return Ok(d);
    }
    let (a, b) = (w.d1, w.d2);
    // Forward scan: mask cells above and to the left.
    for r in 0..rows {
        let (done, rest) = d.split_at_mut(r * cols);
        let Some(cur) = rest.get_mut(..cols) else {
            break;
        };
        if r > 0 {
            let prev = &done[(r - 1) * cols..];
            from_neighbour_row(cur, prev, a, b);
        }
        for c in 1..cols {
            let left = cur[c - 1].saturating_add(a);
            if left < cur[c] {
                cur[c] = left;
            }
        }
    }
    // Backward scan: mask cells below and to the right.
    for r in (0..rows).rev() {
        let (head, below) = d.split_at_mut((r + 1) * cols);
        let cur = &mut head[r * cols..];
        if r + 1 < rows {
            from_neighbour_row(cur, &below[..cols], a, b);
        }
        for c in (0..cols - 1).rev() {
            let right = cur[c + 1].saturating_add(a);
            if right < cur[c] {
                cur[c] = right;
            }
        }
    }
    Ok(d)
}

/// `cur[c] = min(cur[c], nb[c] + a, nb[c ± 1] + b)` for a whole row; no serial
/// dependency, so it vectorises.
fn from_neighbour_row(cur: &mut [u32], nb: &[u32], a: u32, b: u32) {
    let n = cur.len();
    if n == 1 {
        cur[0] = cur[0].min(nb[0].saturating_add(a));
        return;
    }
    cur[0] = cur[0]
        .min(nb[0].saturating_add(a))
        .min(nb[1].saturating_add(b));
    cur[n - 1] = cur[n - 1]
        .min(nb[n - 1].saturating_add(a))
        .min(nb[n - 2].saturating_add(b));
    for (o, win) in cur[1..n - 1].iter_mut().zip(nb.windows(3)) {
        let v = win[1]
            .saturating_add(a)
            .min(win[0].saturating_add(b))
            .min(win[2].saturating_add(b));
        *o = (*o).min(v);
    }
}

/// Exact squared Euclidean distances in cells² (Meijster et al.); [`INF_SQ`] = no obstacle.
pub fn euclidean_squared(
    occupied: &[bool],
    rows: usize,
    cols: usize,
) -> Result<Vec<u32>, DistanceError> {
    euclidean_squared_impl(occupied, rows, cols, rows < WINDOW_MAX_ROWS)
}

/// [`euclidean_squared`], with the windowed row pass allowed or not (tests
/// run both paths on every grid).
fn euclidean_squared_impl(
    occupied: &[bool],
    rows: usize,
    cols: usize,
    windowed: bool,
) -> Result<Vec<u32>, DistanceError> {
    check_shape(occupied, rows, cols)?;
    let mut d = vec![0u32; rows * cols];
    if rows == 0 || cols == 0 {
        return Ok(d);
    }
    if !occupied.iter().any(|&o| o) {
        d.fill(INF_SQ);
        return Ok(d);
    }
    column_pass(occupied, &mut d, rows, cols);
    let mut scratch = RowScratch::new(cols);
    // f32 holds every g² + k² exactly only while rows stay below 4096.
    let windowed = windowed && rows < WINDOW_MAX_ROWS;
    for row in d.chunks_exact_mut(cols) {
        if !(windowed && scratch.window(row)) {
            scratch.envelope(row);
        }
    }
    Ok(d)
}

/// Widest window the fast row pass tries before handing the row to the envelope.
const WINDOW_MAX_K: usize = 32;
/// The fast row pass works in f32, exact for integers below 2²⁴.
const WINDOW_MAX_ROWS: usize = 4096;

/// Cells per block of the windowed pass: each block stops widening at its own k.
const WINDOW_BLOCK: usize = 64;

/// One window step on a block: `r[j] = min(r[j], left[j] + k², right[j] + k²)`,
/// where `left`/`right` are g² shifted by ∓k; returns max r.
fn window_step(r: &mut [f32], left: &[f32], right: &[f32], kk: f32) -> f32 {
    // Selects instead of f32::min/max: they compile to single minps/maxps
    // (no NaN can occur here), which keeps the loop vectorised.
    let mut mv = [0f32; 8];
    let mut oc = r.chunks_exact_mut(8);
    let mut lc = left.chunks_exact(8);
    let mut rc = right.chunks_exact(8);
    for ((o, l), rt) in (&mut oc).zip(&mut lc).zip(&mut rc) {
        for j in 0..8 {
            let (a1, a2) = (l[j] + kk, rt[j] + kk);
            let v = if a1 < o[j] { a1 } else { o[j] };
            let v = if a2 < v { a2 } else { v };
            o[j] = v;
            mv[j] = if v > mv[j] { v } else { mv[j] };
        }
    }
    let mut m = 0f32;
    for ((o, l), rt) in oc
        .into_remainder()
        .iter_mut()
        .zip(lc.remainder())
        .zip(rc.remainder())
    {
        let (a1, a2) = (l + kk, rt + kk);
        let v = if a1 < *o { a1 } else { *o };
        let v = if a2 < v { a2 } else { v };
        *o = v;
        m = if v > m { v } else { m };
    }
    for v in mv {
        m = if v > m { v } else { m };
    }
    m
}

/// Phase 1: distance to the nearest obstacle in the same column, as two sweeps
/// over whole rows (in memory order) instead of one walk per column.
fn column_pass(occupied: &[bool], g: &mut [u32], rows: usize, cols: usize) {
    for (o, v) in occupied[..cols].iter().zip(g[..cols].iter_mut()) {
        *v = if *o { 0 } else { u32::MAX };
    }
    for r in 1..rows {
        let (done, rest) = g.split_at_mut(r * cols);
        let prev = &done[(r - 1) * cols..];
        let occ = &occupied[r * cols..(r + 1) * cols];
        for ((v, p), o) in rest[..cols].iter_mut().zip(prev).zip(occ) {
            *v = if *o { 0 } else { p.saturating_add(1) };
        }
    }
    for r in (0..rows - 1).rev() {
        let (head, below) = g.split_at_mut((r + 1) * cols);
        for (v, b) in head[r * cols..].iter_mut().zip(&below[..cols]) {
            *v = (*v).min(b.saturating_add(1));
        }
    }
}

/// Per-row buffers of the lower-envelope pass, allocated once per transform.
struct RowScratch {
    /// g², `u32::MAX` where the column has no obstacle.
    gsq: Vec<u32>,
    /// Apexes (columns) of the parabolas on the envelope.
    s: Vec<u32>,
    /// First column where each envelope parabola is the minimum.
    t: Vec<u32>,
    /// g² as f32 for the windowed pass, +∞ without obstacle and in the
    /// [`WINDOW_MAX_K`] padding cells on each side.
    gf: Vec<f32>,
    /// Running minimum of the windowed pass.
    rf: Vec<f32>,
}

impl RowScratch {
    fn new(cols: usize) -> Self {
        Self {
            gsq: vec![0; cols],
            s: vec![0; cols],
            t: vec![0; cols],
            gf: vec![f32::INFINITY; cols + 2 * WINDOW_MAX_K],
            rf: vec![0.0; cols],
        }
    }

    /// Fast exact row pass for rows whose distances are all small: per block
    /// of [`WINDOW_BLOCK`] cells, widens a window k = 1, 2, … taking
    /// `min(g(x ± k)² + k²)`. Once every value of the block is ≤ (k + 1)², no
    /// column farther than k can lower it, so the block is exact. The loops
    /// have no data-dependent branch (vectorised), unlike the envelope's stack;
    /// g² is padded with +∞ on both sides so the edges need no special case.
    /// Returns false, leaving the row untouched, if some block needs a window
    /// wider than [`WINDOW_MAX_K`].
    fn window(&mut self, row: &mut [u32]) -> bool {
        const P: usize = WINDOW_MAX_K;
        let n = row.len();
        let (gp, rf) = (&mut self.gf[..n + 2 * P], &mut self.rf[..n]);
        for (a, &g) in gp[P..P + n].iter_mut().zip(row.iter()) {
            *a = if g == u32::MAX {
                f32::INFINITY
            } else {
                (g as f32) * (g as f32)
            };
        }
        rf.copy_from_slice(&gp[P..P + n]);
        for (bi, blk) in rf.chunks_mut(WINDOW_BLOCK).enumerate() {
            let b0 = bi * WINDOW_BLOCK;
            let len = blk.len();
            let mut m = blk.iter().fold(0f32, |m, &v| if v > m { v } else { m });
            let mut k = 0usize;
            while m > ((k + 1) * (k + 1)) as f32 {
                k += 1;
                if k > P {
                    return false;
                }
                let left = &gp[P + b0 - k..P + b0 - k + len];
                let right = &gp[P + b0 + k..P + b0 + k + len];
                m = window_step(blk, left, right, (k * k) as f32);
            }
        }
        for (o, &r) in row.iter_mut().zip(rf.iter()) {
            // Finite integers below 2²⁴ here: the cast is exact.
            *o = r as u32;
        }
        true
    }

    /// Phase 2 on one row: replaces column distances g by exact squared
    /// Euclidean distances. Parabolas of columns without an obstacle are skipped.
    fn envelope(&mut self, row: &mut [u32]) {
        let n = row.len();
        for (q, &g) in self.gsq.iter_mut().zip(row.iter()) {
            *q = if g == u32::MAX { u32::MAX } else { g * g };
        }
        let gsq = &self.gsq[..n];
        let (s, t) = (&mut self.s[..n], &mut self.t[..n]);
        // f(x, i) = (x − i)² + g(i)²; fits u32 since both terms ≤ MAX_SIDE².
        let f = |x: u32, i: u32, gi: u32| {
            let dx = x.abs_diff(i);
            dx * dx + gi
        };
        let mut k = 0usize;
        for (u, &gu) in gsq.iter().enumerate() {
            if gu == u32::MAX {
                continue;
            }
            let u = u as u32;
            while k > 0 {
                let (sk, tk) = (s[k - 1], t[k - 1]);
                if f(tk, sk, gsq[sk as usize]) > f(tk, u, gu) {
                    k -= 1;
                } else {
                    break;
                }
            }
            if k == 0 {
                s[0] = u;
                t[0] = 0;
                k = 1;
            } else {
                let sk = s[k - 1];
                // Last column where parabola sk is still ≤ parabola u:
                // floor((u² − sk² + g(u)² − g(sk)²) / (2 (u − sk))). The loop above
                // left f(t_k, sk) ≤ f(t_k, u), so the numerator is ≥ 0 (and < 2³²).
                let num = (u * u + gu) - (sk * sk + gsq[sk as usize]);
                let w = 1 + num / (2 * (u - sk));
                if (w as usize) < n {
                    s[k] = u;
                    t[k] = w;
                    k += 1;
                }
            }
        }
        if k == 0 {
            row.fill(INF_SQ);
            return;
        }
        for u in (0..n).rev() {
            let sk = s[k - 1];
            row[u] = f(u as u32, sk, gsq[sk as usize]);
            if u as u32 == t[k - 1] && k > 1 {
                k -= 1;
            }
        }
    }
}

/// Neighbour offsets (Δrow, Δcol) of the 8-neighbourhood.
const N8: [(isize, isize); 8] = [
    (-1, -1),
    (-1, 0),
    (-1, 1),
    (0, -1),
    (0, 1),
    (1, -1),
    (1, 0),
    (1, 1),
];

/// Visit stamps and the wavefront queue, reused between updates so an update
/// allocates nothing and clears nothing.
#[derive(Debug, Clone)]
struct Wavefront {
    stamp: Vec<u32>,
    epoch: u32,
    queue: VecDeque<u32>,
}

impl Wavefront {
    fn new(n: usize) -> Self {
        Self {
            stamp: vec![0; n],
            epoch: 0,
            queue: VecDeque::new(),
        }
    }

    fn next_epoch(&mut self) {
        if self.epoch == u32::MAX {
            self.stamp.fill(0);
            self.epoch = 0;
        }
        self.epoch += 1;
        self.queue.clear();
    }
}

fn cell_index(rows: usize, cols: usize, row: usize, col: usize) -> Result<usize, DistanceError> {
    if row < rows && col < cols {
        Ok(row * cols + col)
    } else {
        Err(DistanceError::OutOfBounds {
            row,
            col,
            rows,
            cols,
        })
    }
}

/// Exact Euclidean distance transform kept up to date as obstacles are added,
/// touching only the cells near each new obstacle (see the module docs).
#[derive(Debug, Clone)]
pub struct IncrementalEdt {
    rows: usize,
    cols: usize,
    occupied: Vec<bool>,
    dist_sq: Vec<u32>,
    wave: Wavefront,
    last_visited: usize,
    /// No cell is occupied: the next obstacle is every cell's nearest.
    empty: bool,
}

impl IncrementalEdt {
    /// Full transform of an initial row-major mask.
    pub fn new(occupied: &[bool], rows: usize, cols: usize) -> Result<Self, DistanceError> {
        let dist_sq = euclidean_squared(occupied, rows, cols)?;
        Ok(Self {
            rows,
            cols,
            occupied: occupied.to_vec(),
            dist_sq,
            wave: Wavefront::new(rows * cols),
            last_visited: 0,
            empty: !occupied.contains(&true),
        })
    }

    /// Number of rows.
    pub fn rows(&self) -> usize {
        self.rows
    }

    /// Number of columns.
    pub fn cols(&self) -> usize {
        self.cols
    }

    /// Current occupied mask, row-major.
    pub fn occupied(&self) -> &[bool] {
        &self.occupied
    }

    /// Current squared distances in cells², row-major; [`INF_SQ`] = no obstacle.
    pub fn squared_distances(&self) -> &[u32] {
        &self.dist_sq
    }

    /// Current distance at a cell in cells, `None` outside the grid.
    pub fn distance(&self, row: usize, col: usize) -> Option<f32> {
        let i = cell_index(self.rows, self.cols, row, col).ok()?;
        self.dist_sq.get(i).copied().map(sq_to_cells)
    }

    /// Current transform as a [`DistanceField`].
    pub fn to_field(&self) -> DistanceField {
        DistanceField {
            rows: self.rows,
            cols: self.cols,
            values: self.dist_sq.iter().copied().map(sq_to_cells).collect(),
        }
    }

    /// Cells the last [`Self::add_obstacle`] examined (a measure of its cost).
    pub fn last_visited(&self) -> usize {
        self.last_visited
    }

    /// Marks a cell occupied and updates the transform around it; returns how
    /// many cells changed distance (0 if it was occupied already).
    pub fn add_obstacle(&mut self, row: usize, col: usize) -> Result<usize, DistanceError> {
        let (rows, cols) = (self.rows, self.cols);
        let si = cell_index(rows, cols, row, col)?;
        self.last_visited = 0;
        if self.occupied[si] {
            return Ok(0);
        }
        self.occupied[si] = true;
        if std::mem::take(&mut self.empty) {
            return Ok(self.first_obstacle(row, col));
        }
        let mut changed = usize::from(self.dist_sq[si] != 0);
        self.dist_sq[si] = 0;
        self.wave.next_epoch();
        let epoch = self.wave.epoch;
        self.wave.stamp[si] = epoch;
        self.wave.queue.push_back(si as u32);
        let (sr, sc) = (row as i64, col as i64);
        let mut visited = 1usize;
        while let Some(p) = self.wave.queue.pop_front() {
            let (pr, pc) = ((p as usize / cols) as isize, (p as usize % cols) as isize);
            for (dr, dc) in N8 {
                let (qr, qc) = (pr + dr, pc + dc);
                if qr < 0 || qc < 0 || qr as usize >= rows || qc as usize >= cols {
                    continue;
                }
                let qi = qr as usize * cols + qc as usize;
                if self.wave.stamp[qi] == epoch {
                    continue;
                }
                self.wave.stamp[qi] = epoch;
                visited += 1;
                let (er, ec) = (qr as i64 - sr, qc as i64 - sc);
                let e = (er * er + ec * ec) as u64;
                let old = self.dist_sq[qi];
                if e < old as u64 {
                    self.dist_sq[qi] = e as u32;
                    changed += 1;
                }
                // Spread through cells with |q − s| < d_old(q) + 1 (module docs);
                // the 1e-6 only widens the band, which never costs exactness.
                let spread = old == INF_SQ || {
                    let (ef, of) = (e as f64, old as f64);
                    ef.sqrt() < of.sqrt() + 1.0 + 1e-6
                };
                if spread {
                    self.wave.queue.push_back(qi as u32);
                }
            }
        }
        self.last_visited = visited;
        Ok(changed)
    }

    /// The first obstacle of an empty map: every cell's distance is the one to it.
    /// The wave would visit the whole grid (every distance was infinite, so every
    /// cell spreads) to write exactly |q − s|², some 250 instructions a cell
    /// (`saa fly`'s first return on a 786 × 401 map was half its work over
    /// FIG. 14); written directly: the same values, the same counts.
    fn first_obstacle(&mut self, row: usize, col: usize) -> usize {
        let mut changed = 0;
        for (r, cells) in self.dist_sq.chunks_exact_mut(self.cols).enumerate() {
            let dr = r.abs_diff(row) as u64;
            for (c, d) in cells.iter_mut().enumerate() {
                let dc = c.abs_diff(col) as u64;
                let e = dr * dr + dc * dc;
                // As the wave: a distance beyond u32 stays "none".
                if e < u64::from(*d) {
                    *d = e as u32;
                    changed += 1;
                }
            }
        }
        self.last_visited = self.rows * self.cols;
        changed
    }

    /// Adds several obstacles in turn; returns the total number of changed cells.
    pub fn add_obstacles(&mut self, cells: &[(usize, usize)]) -> Result<usize, DistanceError> {
        // Check every cell first so an error leaves the transform untouched.
        for &(r, c) in cells {
            cell_index(self.rows, self.cols, r, c)?;
        }
        let mut changed = 0;
        for &(r, c) in cells {
            changed += self.add_obstacle(r, c)?;
        }
        Ok(changed)
    }

    /// Frees cells and recomputes the whole transform (removals are not incremental).
    pub fn remove_obstacles(&mut self, cells: &[(usize, usize)]) -> Result<(), DistanceError> {
        for &(r, c) in cells {
            cell_index(self.rows, self.cols, r, c)?;
        }
        for &(r, c) in cells {
            self.occupied[r * self.cols + c] = false;
        }
        self.empty = !self.occupied.contains(&true);
        self.dist_sq = euclidean_squared(&self.occupied, self.rows, self.cols)?;
        Ok(())
    }
}

/// Chessboard / city-block / chamfer transform kept up to date as obstacles
/// are added (see the module docs); values in weight units.
#[derive(Debug, Clone)]
pub struct IncrementalChamfer {
    rows: usize,
    cols: usize,
    weights: ChamferWeights,
    occupied: Vec<bool>,
    dist: Vec<u32>,
    wave: Wavefront,
}

impl IncrementalChamfer {
    /// Full transform of an initial row-major mask.
    pub fn new(
        occupied: &[bool],
        rows: usize,
        cols: usize,
        weights: ChamferWeights,
    ) -> Result<Self, DistanceError> {
        let dist = chamfer_raw(occupied, rows, cols, weights)?;
        Ok(Self {
            rows,
            cols,
            weights,
            occupied: occupied.to_vec(),
            dist,
            wave: Wavefront::new(rows * cols),
        })
    }

    /// Current distances in weight units, row-major; `u32::MAX` = no obstacle.
    pub fn raw(&self) -> &[u32] {
        &self.dist
    }

    /// Current transform in cells (units of D1) as a [`DistanceField`].
    pub fn to_field(&self) -> DistanceField {
        let d1 = self.weights.d1 as f32;
        let values = self
            .dist
            .iter()
            .map(|&v| {
                if v == u32::MAX {
                    f32::INFINITY
                } else {
                    v as f32 / d1
                }
            })
            .collect();
        DistanceField {
            rows: self.rows,
            cols: self.cols,
            values,
        }
    }

    /// Marks a cell occupied and updates the transform around it; returns how many cells changed.
    pub fn add_obstacle(&mut self, row: usize, col: usize) -> Result<usize, DistanceError> {
        let (rows, cols) = (self.rows, self.cols);
        let si = cell_index(rows, cols, row, col)?;
        if self.occupied[si] {
            return Ok(0);
        }
        self.occupied[si] = true;
        let mut changed = usize::from(self.dist[si] != 0);
        self.dist[si] = 0;
        self.wave.next_epoch();
        let epoch = self.wave.epoch;
        self.wave.stamp[si] = epoch;
        self.wave.queue.push_back(si as u32);
        while let Some(p) = self.wave.queue.pop_front() {
            let (pr, pc) = ((p as usize / cols) as isize, (p as usize % cols) as isize);
            for (dr, dc) in N8 {
                let (qr, qc) = (pr + dr, pc + dc);
                if qr < 0 || qc < 0 || qr as usize >= rows || qc as usize >= cols {
                    continue;
                }
                let qi = qr as usize * cols + qc as usize;
                if self.wave.stamp[qi] == epoch {
                    continue;
                }
                self.wave.stamp[qi] = epoch;
                let e = self
                    .weights
                    .between(qr.abs_diff(row as isize), qc.abs_diff(col as isize));
                // Only changed cells lie on shortest paths to other changed cells.
                if e < self.dist[qi] as u64 {
                    self.dist[qi] = e as u32;
                    changed += 1;
                    self.wave.queue.push_back(qi as u32);
                }
            }
        }
        Ok(changed)
    }

    /// Frees cells and recomputes the whole transform (removals are not incremental).
    pub fn remove_obstacles(&mut self, cells: &[(usize, usize)]) -> Result<(), DistanceError> {
        for &(r, c) in cells {
            cell_index(self.rows, self.cols, r, c)?;
        }
        for &(r, c) in cells {
            self.occupied[r * self.cols + c] = false;
        }
        self.dist = chamfer_raw(&self.occupied, self.rows, self.cols, self.weights)?;
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn single_obstacle_euclidean() {
        let mut occ = vec![false; 5 * 7];
        occ[2 * 7 + 3] = true;
        let d = euclidean_squared(&occ, 5, 7).expect("dt");
        for r in 0..5 {
            for c in 0..7 {
                let want = (r as i64 - 2).pow(2) + (c as i64 - 3).pow(2);
                assert_eq!(d[r * 7 + c] as i64, want, "({r},{c})");
            }
        }
    }

    #[test]
    fn window_and_envelope_paths_agree_with_brute_force() {
        // Cheap LCG: the unit tests take no dev-dependency.
        let mut state = 0x2545_f491_4f6c_dd1du64;
        let mut next = move || {
            state = state
                .wrapping_mul(6_364_136_223_846_793_005)
                .wrapping_add(1);
            (state >> 33) as u32
        };
        for case in 0..300 {
            let rows = 1 + next() as usize % 70;
            let cols = 1 + next() as usize % 70;
            let per_mille = [0u32, 2, 10, 50, 300, 1000][case % 6];
            let occ: Vec<bool> = (0..rows * cols)
                .map(|_| next() % 1000 < per_mille)
                .collect();
            let obs: Vec<(i64, i64)> = (0..rows * cols)
                .filter(|&i| occ[i])
                .map(|i| ((i / cols) as i64, (i % cols) as i64))
                .collect();
            let want: Vec<u32> = (0..rows * cols)
                .map(|i| {
                    let (r, c) = ((i / cols) as i64, (i % cols) as i64);
                    obs.iter()
                        .map(|&(a, b)| ((r - a).pow(2) + (c - b).pow(2)) as u32)
                        .min()
                        .unwrap_or(INF_SQ)
                })
                .collect();
            let env = euclidean_squared_impl(&occ, rows, cols, false).expect("envelope");
            let win = euclidean_squared_impl(&occ, rows, cols, true).expect("window");
            assert_eq!(env, want, "envelope, case {case}: {rows}×{cols}");
            assert_eq!(win, want, "window, case {case}: {rows}×{cols}");
        }
    }

    #[test]
    fn chamfer_3_4_by_hand() {
        let mut occ = vec![false; 9];
        occ[0] = true;
        let d = chamfer_raw(&occ, 3, 3, ChamferWeights::BORGEFORS_3_4).expect("dt");
        assert_eq!(d, vec![0, 3, 6, 3, 4, 7, 6, 7, 8]);
    }

    #[test]
    fn empty_and_full() {
        let occ = vec![false; 6];
        let f = distance_transform(&occ, 2, 3, Metric::Euclidean).expect("dt");
        assert!(f.values().iter().all(|v| v.is_infinite()));
        assert_eq!(f.max_finite(), None);
        assert!(
            f.normalized(Saturation::MaxDistance)
                .expect("norm")
                .iter()
                .all(|&v| v == 1.0)
        );
        let f = distance_transform(&occ, 2, 3, Metric::Chessboard).expect("dt");
        assert!(f.values().iter().all(|v| v.is_infinite()));
        let full = vec![true; 6];
        let f = distance_transform(&full, 2, 3, Metric::Chamfer(ChamferWeights::default()))
            .expect("dt");
        assert!(f.values().iter().all(|&v| v == 0.0));
        assert!(
            f.normalized(Saturation::MaxDistance)
                .expect("norm")
                .iter()
                .all(|&v| v == 0.0)
        );
        assert!(
            distance_transform(&[], 0, 0, Metric::Euclidean)
                .expect("dt")
                .values()
                .is_empty()
        );
    }

    #[test]
    fn normalisation_saturates() {
        let occ = [true, false, false, false, false];
        let f = distance_transform(&occ, 1, 5, Metric::CityBlock).expect("dt");
        assert_eq!(
            f.normalized(Saturation::Cells(2.0)).expect("norm"),
            vec![0.0, 0.5, 1.0, 1.0, 1.0]
        );
        assert_eq!(
            f.normalized(Saturation::MaxDistance).expect("norm"),
            vec![0.0, 0.25, 0.5, 0.75, 1.0]
        );
        assert!(f.normalized(Saturation::Cells(0.0)).is_err());
        assert!(f.normalized(Saturation::Cells(f32::NAN)).is_err());
    }

    #[test]
    fn bad_inputs_are_errors() {
        assert!(matches!(
            euclidean_squared(&[false; 3], 2, 2),
            Err(DistanceError::ShapeMismatch { .. })
        ));
        assert!(ChamferWeights::new(0, 1).is_err());
        assert!(ChamferWeights::new(3, 7).is_err());
        assert!(ChamferWeights::new(4, 3).is_err());
        assert!(ChamferWeights::new(3, 4).is_ok());
        let mut inc = IncrementalEdt::new(&[false; 4], 2, 2).expect("inc");
        assert!(inc.add_obstacle(2, 0).is_err());
        assert!(inc.add_obstacles(&[(0, 0), (5, 5)]).is_err());
        assert!(
            inc.occupied().iter().all(|&o| !o),
            "failed batch leaves the grid untouched"
        );
    }
}
