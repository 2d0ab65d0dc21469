//! Reading occupancy grids from files (PGM/PNG images, text grids) and writing
//! distance maps (CSV, grey PNG) for `saa map`.
//!
//! - Images (`.png`, `.pgm`, `.pbm`, `.ppm`, `.pnm`): each pixel is a cell,
//!   image row 0 is grid row 0 (north); a pixel is occupied when its luma is
//!   below 128 (black = obstacle).
//! - Text grids (`.txt`, `.grid`, `.map`): one grid row per line, `#` occupied,
//!   `.` free; `S` and `G` (A* start and goal) count as free. Trailing blank
//!   lines are ignored; every row must have the same length.
//!
//! Errors name the file, and for text grids the line and column (1-based).

use std::fmt::Write as _;
use std::path::Path;

use image::{GrayImage, ImageFormat, Luma};
use thiserror::Error;

use crate::grid::{GridError, OccupancyGrid};

/// Luma below this is an occupied pixel.
pub const OCCUPIED_BELOW: u8 = 128;

/// Errors reading grids and writing maps.
#[derive(Debug, Error)]
pub enum GridIoError {
    /// The file could not be read or written.
    #[error("{path}: {cause}")]
    Io {
        /// File.
        path: String,
        /// Cause (kept in the message, not as `source`, so it prints once).
        cause: std::io::Error,
    },
    /// The extension names no format this tool reads.
    #[error(
        "{path}: unknown grid format {ext:?} (expected .png, .pgm, .pbm, .ppm, .pnm, .txt, .grid or .map)"
    )]
    UnknownFormat {
        /// File.
        path: String,
        /// Its extension ("" if none).
        ext: String,
    },
    /// The image could not be decoded or encoded.
    #[error("{path}: {cause}")]
    Image {
        /// File.
        path: String,
        /// Cause.
        cause: image::ImageError,
    },
    /// A text grid has no rows.
    #[error("{path}: empty grid (no rows)")]
    Empty {
        /// File.
        path: String,
    },
    /// A text row's length differs from the first row's.
    #[error("{path}:{line}: row has {got} cells, expected {want} like line 1")]
    Ragged {
        /// File.
        path: String,
        /// 1-based line.
        line: usize,
        /// Cells on this line.
        got: usize,
        /// Cells on the first line.
        want: usize,
    },
    /// A text grid holds a character other than `#`, `.`, `S`, `G`.
    #[error(
        "{path}:{line}:{col}: bad character {ch:?} (expected '#' occupied, '.', 'S' or 'G' free)"
    )]
    BadChar {
        /// File.
        path: String,
        /// 1-based line.
        line: usize,
        /// 1-based column.
        col: usize,
        /// The character.
        ch: char,
    },
    /// The grid itself is not valid (too large, shape mismatch).
    #[error("{path}: {cause}")]
    Grid {
        /// File.
        path: String,
        /// Cause.
        cause: GridError,
    },
    /// Values and grid size disagree when writing.
    #[error("{path}: {len} values for a {rows} × {cols} map")]
    Shape {
        /// File.
        path: String,
        /// Number of values.
        len: usize,
        /// Rows.
        rows: usize,
        /// Columns.
        cols: usize,
    },
}

/// What a grid file holds, from its extension.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum GridFormat {
    /// A PNG image.
    Png,
    /// A Netpbm image (PGM, PBM, PPM; ASCII or binary).
    Pnm,
    /// A text grid.
    Text,
}

impl GridFormat {
    /// The format a path's extension names (case-insensitive).
    pub fn from_path(path: &Path) -> Result<Self, GridIoError> {
        let ext = path
            .extension()
            .and_then(|e| e.to_str())
            .unwrap_or("")
            .to_ascii_lowercase();
        match ext.as_str() {
            "png" => Ok(Self::Png),
            "pgm" | "pbm" | "ppm" | "pnm" => Ok(Self::Pnm),
            "txt" | "grid" | "map" => Ok(Self::Text),
            _ => Err(GridIoError::UnknownFormat {
                path: path.display().to_string(),
                ext,
            }),
        }
    }
}

/// Reads a grid file (format from the extension) as a 1 m/cell grid.
pub fn read_grid(path: &Path) -> Result<OccupancyGrid, GridIoError> {
    let name = path.display().to_string();
    let format = GridFormat::from_path(path)?;
    let bytes = std::fs::read(path).map_err(|cause| GridIoError::Io {
        path: name.clone(),
        cause,
    })?;
    match format {
        GridFormat::Text => {
            let text = String::from_utf8_lossy(&bytes);
            parse_text_grid(&text, &name)
        }
        GridFormat::Png => decode_image_grid(&bytes, ImageFormat::Png, &name),
        GridFormat::Pnm => decode_image_grid(&bytes, ImageFormat::Pnm, &name),
    }
}

/// Decodes image bytes: luma < [`OCCUPIED_BELOW`] is occupied.
pub fn decode_image_grid(
    bytes: &[u8],
    format: ImageFormat,
    name: &str,
) -> Result<OccupancyGrid, GridIoError> {
    let img = image::load_from_memory_with_format(bytes, format)
        .map_err(|cause| GridIoError::Image {
            path: name.to_string(),
            cause,
        })?
        .into_luma8();
    let (cols, rows) = (img.width() as usize, img.height() as usize);
    let mask = img.pixels().map(|p| p.0[0] < OCCUPIED_BELOW).collect();
    OccupancyGrid::from_mask(rows, cols, mask).map_err(|cause| GridIoError::Grid {
        path: name.to_string(),
        cause,
    })
}

/// Parses a text grid (`#` occupied; `.`, `S`, `G` free); `name` is used in errors.
pub fn parse_text_grid(text: &str, name: &str) -> Result<OccupancyGrid, GridIoError> {
    let mut lines: Vec<&str> = text
        .lines()
        .map(|l| l.strip_suffix('\r').unwrap_or(l))
        .collect();
    while lines.last().is_some_and(|l| l.trim().is_empty()) {
        lines.pop();
    }
    let Some(first) = lines.first() else {
        return Err(GridIoError::Empty {
            path: name.to_string(),
        });
    };
    let cols = first.chars().count();
    let mut mask = Vec::with_capacity(cols * lines.len());
    for (li, line) in lines.iter().enumerate() {
        let mut got = 0;
        for (ci, ch) in line.chars().enumerate() {
            got += 1;
            match ch {
                '#' => mask.push(true),
                '.' | 'S' | 'G' => mask.push(false),
                _ => {
                    return Err(GridIoError::BadChar {
                        path: name.to_string(),
                        line: li + 1,
                        col: ci + 1,
                        ch,
                    });
                }
            }
        }
        if got != cols {
            return Err(GridIoError::Ragged {
                path: name.to_string(),
                line: li + 1,
                got,
                want: cols,
            });
        }
    }
    if cols == 0 {
        return Err(GridIoError::Empty {
            path: name.to_string(),
        });
    }
    OccupancyGrid::from_mask(lines.len(), cols, mask).map_err(|cause| GridIoError::Grid {
        path: name.to_string(),
        cause,
    })
}

fn check_len(name: &str, values: &[f32], rows: usize, cols: usize) -> Result<(), GridIoError> {
    if values.len() != rows * cols {
        return Err(GridIoError::Shape {
            path: name.to_string(),
            len: values.len(),
            rows,
            cols,
        });
    }
    Ok(())
}

/// CSV text of a map: one line per grid row, comma-separated; +∞ as `inf`.
pub fn csv_string(values: &[f32], cols: usize) -> String {
    let mut out = String::with_capacity(values.len() * 4);
    if cols == 0 {
        return out;
    }
    for row in values.chunks(cols) {
        for (i, v) in row.iter().enumerate() {
            if i > 0 {
                out.push(',');
            }
            // f32's Display is the shortest exact form and prints +∞ as "inf".
            let _ = write!(out, "{v}");
        }
        out.push('\n');
    }
    out
}

/// Writes a map as CSV (see [`csv_string`]).
pub fn write_csv(path: &Path, values: &[f32], rows: usize, cols: usize) -> Result<(), GridIoError> {
    let name = path.display().to_string();
    check_len(&name, values, rows, cols)?;
    std::fs::write(path, csv_string(values, cols))
        .map_err(|cause| GridIoError::Io { path: name, cause })
}

/// Grey image of a normalised map (0 black … 1 white; values clamped).
pub fn normalized_to_image(
    normalized: &[f32],
    rows: usize,
    cols: usize,
) -> Result<GrayImage, GridIoError> {
    check_len("image", normalized, rows, cols)?;
    let (w, h) = (cols as u32, rows as u32);
    Ok(GrayImage::from_fn(w, h, |x, y| {
        let v = normalized
            .get(y as usize * cols + x as usize)
            .copied()
            .unwrap_or(0.0);
        let v = if v.is_nan() { 0.0 } else { v.clamp(0.0, 1.0) };
        Luma([(v * 255.0).round() as u8])
    }))
}

/// Writes a normalised map as a grey PNG.
pub fn write_png(
    path: &Path,
    normalized: &[f32],
    rows: usize,
    cols: usize,
) -> Result<(), GridIoError> {
    let name = path.display().to_string();
    check_len(&name, normalized, rows, cols)?;
    let img = normalized_to_image(normalized, rows, cols)?;
    img.save_with_format(path, ImageFormat::Png)
        .map_err(|cause| GridIoError::Image { path: name, cause })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn text_grid_parses() {
        let g = parse_text_grid("S.#\n#.G\n\n", "t").expect("grid");
        assert_eq!((g.rows(), g.cols()), (2, 3));
        assert_eq!(g.occupied(), &[false, false, true, true, false, false]);
        let g = parse_text_grid("..\r\n.#\r\n", "t").expect("crlf");
        assert_eq!(g.occupied(), &[false, false, false, true]);
    }

    #[test]
    fn text_grid_errors_name_the_place() {
        let e = parse_text_grid("..\n.x\n", "g.txt").expect_err("bad char");
        assert_eq!(
            e.to_string(),
            "g.txt:2:2: bad character 'x' (expected '#' occupied, '.', 'S' or 'G' free)"
        );
        let e = parse_text_grid("...\n..\n", "g.txt").expect_err("ragged");
        assert_eq!(
            e.to_string(),
            "g.txt:2: row has 2 cells, expected 3 like line 1"
        );
        assert!(matches!(
            parse_text_grid("\n\n", "g.txt"),
            Err(GridIoError::Empty { .. })
        ));
    }

    #[test]
    fn formats_from_extension() {
        assert_eq!(
            GridFormat::from_path(Path::new("a.PNG")).ok(),
            Some(GridFormat::Png)
        );
        assert_eq!(
            GridFormat::from_path(Path::new("a.pgm")).ok(),
            Some(GridFormat::Pnm)
        );
        assert_eq!(
            GridFormat::from_path(Path::new("a.txt")).ok(),
            Some(GridFormat::Text)
        );
        assert!(GridFormat::from_path(Path::new("a.bmp")).is_err());
        assert!(GridFormat::from_path(Path::new("noext")).is_err());
    }

    #[test]
    fn pgm_ascii_decodes() {
        let pgm = b"P2\n3 2\n255\n0 255 127\n128 255 0\n";
        let g = decode_image_grid(pgm, ImageFormat::Pnm, "a.pgm").expect("pgm");
        assert_eq!((g.rows(), g.cols()), (2, 3));
        assert_eq!(g.occupied(), &[true, false, true, false, false, true]);
    }

    #[test]
    fn csv_formats_values() {
        let s = csv_string(&[0.0, 1.0, 1.5, f32::INFINITY], 2);
        assert_eq!(s, "0,1\n1.5,inf\n");
    }
}
