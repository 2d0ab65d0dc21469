//! Scene errors located at `file:line:col`, with the offending line quoted.

use std::ops::Range;
use std::path::PathBuf;

/// A scene that could not be read, parsed or validated.
#[derive(Debug, thiserror::Error)]
pub enum SceneError {
    /// The scene file itself could not be read (missing, not a regular file, too large).
    /// The message is the reader's, which names the path (so no `source`: printed once).
    #[error("{error}")]
    Read {
        /// The file.
        path: PathBuf,
        /// Why it was not read.
        error: crate::input_file::InputError,
    },
    /// Syntax, type or semantic error at a place in the scene text.
    #[error("{origin}:{line}:{col}: {message}{snippet}")]
    At {
        /// File name (or the name given to [`super::load_str`]).
        origin: String,
        /// 1-based line.
        line: usize,
        /// 1-based column, in characters.
        col: usize,
        /// What is wrong and what was expected.
        message: String,
        /// The offending line with a caret under the span (starts with a newline), or "".
        snippet: String,
    },
}

impl SceneError {
    /// `(line, col)` of a located error, 1-based.
    pub fn location(&self) -> Option<(usize, usize)> {
        match self {
            Self::At { line, col, .. } => Some((*line, *col)),
            Self::Read { .. } => None,
        }
    }

    /// The message without location or snippet.
    pub fn message(&self) -> String {
        match self {
            Self::At { message, .. } => message.clone(),
            Self::Read { error, .. } => error.to_string(),
        }
    }

    /// Builds a located error for a byte span of `text`.
    pub fn at(origin: &str, text: &str, span: Range<usize>, message: String) -> Self {
        let start = floor_char_boundary(text, span.start);
        let end = floor_char_boundary(text, span.end.max(start));
        let line_start = text
            .get(..start)
            .and_then(|s| s.rfind('\n'))
            .map_or(0, |i| i + 1);
        let line = text.get(..start).map_or(0, |s| s.matches('\n').count()) + 1;
        let col = text.get(line_start..start).map_or(0, |s| s.chars().count()) + 1;
        let line_end = text
            .get(start..)
            .and_then(|s| s.find('\n'))
            .map_or(text.len(), |i| start + i);
        let snippet = match text.get(line_start..line_end) {
            Some(src) if !src.trim().is_empty() => {
                let width = text
                    .get(start..end.min(line_end))
                    .map_or(1, |s| s.chars().count().max(1));
                let gutter = line.to_string().len();
                format!(
                    "\n{:gutter$} |\n{line} | {}\n{:gutter$} | {}{}",
                    "",
                    src.trim_end(),
                    "",
                    " ".repeat(col - 1),
                    "^".repeat(width.min(80))
                )
            }
            _ => String::new(),
        };
        Self::At {
            origin: origin.to_string(),
            line,
            col,
            message,
            snippet,
        }
    }
}

/// Largest char boundary ≤ `i` (clamped to the text).
fn floor_char_boundary(text: &str, i: usize) -> usize {
    let mut i = i.min(text.len());
    while !text.is_char_boundary(i) {
        i -= 1;
    }
    i
}
