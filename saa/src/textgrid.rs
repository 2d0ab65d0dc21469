//! Text grids for `saa path`: one row per line, `.` free, `#` obstacle,
//! `S` start, `G` goal (exactly one each). Errors name the 1-based line:column.

/// Errors reading a text grid; positions are 1-based `row:col`.
#[derive(Debug, thiserror::Error, PartialEq, Eq)]
pub enum TextGridError {
    /// The text has no rows.
    #[error("text grid: no rows")]
    Empty,
    /// A row's length differs from the first row's.
    #[error("text grid: {row}:{col}: row has {got} cells, expected {expected} like row 1")]
    Ragged {
        /// Row (1-based).
        row: usize,
        /// Column (1-based) where the row deviates.
        col: usize,
        /// Cells in this row.
        got: usize,
        /// Cells in row 1.
        expected: usize,
    },
    /// A character other than `.`, `#`, `S`, `G`.
    #[error("text grid: {row}:{col}: unexpected character {ch:?} (use '.', '#', 'S', 'G')")]
    BadChar {
        /// Row (1-based).
        row: usize,
        /// Column (1-based).
        col: usize,
        /// The character.
        ch: char,
    },
    /// A second `S` or `G`.
    #[error("text grid: {row}:{col}: second {what} (the first is at {first_row}:{first_col})")]
    Duplicate {
        /// "start 'S'" or "goal 'G'".
        what: &'static str,
        /// Row (1-based).
        row: usize,
        /// Column (1-based).
        col: usize,
        /// Row of the first one (1-based).
        first_row: usize,
        /// Column of the first one (1-based).
        first_col: usize,
    },
    /// No `S` or no `G`.
    #[error("text grid: no {what} in the grid")]
    Missing {
        /// "start 'S'" or "goal 'G'".
        what: &'static str,
    },
}

/// A parsed text grid.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct TextGrid {
    /// Number of rows.
    pub rows: usize,
    /// Number of columns.
    pub cols: usize,
    /// Row-major obstacle flags.
    pub blocked: Vec<bool>,
    /// Start cell, 0-based (row, col).
    pub start: (usize, usize),
    /// Goal cell, 0-based (row, col).
    pub goal: (usize, usize),
}

impl TextGrid {
    /// Parses the text; trailing empty lines and `\r\n` endings are accepted.
    pub fn parse(text: &str) -> Result<Self, TextGridError> {
        let mut lines: Vec<&str> = text
            .lines()
            .map(|l| l.strip_suffix('\r').unwrap_or(l))
            .collect();
        while lines.last().is_some_and(|l| l.is_empty()) {
            lines.pop();
        }
        let first = lines.first().ok_or(TextGridError::Empty)?;
        let cols = first.chars().count();
        if cols == 0 {
            return Err(TextGridError::Empty);
        }
        let mut blocked = Vec::with_capacity(cols * lines.len());
        let mut start: Option<(usize, usize)> = None;
        let mut goal: Option<(usize, usize)> = None;
        for (r, line) in lines.iter().enumerate() {
            let n = line.chars().count();
            if n != cols {
                return Err(TextGridError::Ragged {
                    row: r + 1,
                    col: n.min(cols) + 1,
                    got: n,
                    expected: cols,
                });
            }
            for (c, ch) in line.chars().enumerate() {
                let slot = match ch {
                    '.' => None,
                    '#' => None,
                    'S' => Some((&mut start, "start 'S'")),
                    'G' => Some((&mut goal, "goal 'G'")),
                    _ => {
                        return Err(TextGridError::BadChar {
                            row: r + 1,
                            col: c + 1,
                            ch,
                        });
                    }
                };
                if let Some((slot, what)) = slot {
                    if let Some((fr, fc)) = *slot {
                        return Err(TextGridError::Duplicate {
                            what,
                            row: r + 1,
                            col: c + 1,
                            first_row: fr + 1,
                            first_col: fc + 1,
                        });
                    }
                    *slot = Some((r, c));
                }
                blocked.push(ch == '#');
            }
        }
        let start = start.ok_or(TextGridError::Missing { what: "start 'S'" })?;
        let goal = goal.ok_or(TextGridError::Missing { what: "goal 'G'" })?;
        Ok(Self {
            rows: lines.len(),
            cols,
            blocked,
            start,
            goal,
        })
    }
}
