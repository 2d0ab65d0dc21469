//! The workspace's error convention and the one place that prints a cause chain.
//!
//! An error either returns its cause from `source()` or prints it in its
//! message, never both (std's guideline): a variant that adds context names
//! the context and keeps the cause as `#[source]`; a variant that adds none is
//! `#[error(transparent)]`. So `{}` prints one link of the chain, and a
//! printer that wants the whole story walks `source()` — anyhow's `{:#}` at
//! the CLI, [`error_chain`] in library code that only has the bare error.

use std::error::Error;

/// `e` and each of its causes, joined with ": " (what anyhow's `{:#}` prints).
pub fn error_chain(e: &(dyn Error + 'static)) -> String {
    let mut out = e.to_string();
    let mut cause = e.source();
    while let Some(c) = cause {
        out.push_str(": ");
        out.push_str(&c.to_string());
        cause = c.source();
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    #[derive(Debug, thiserror::Error)]
    #[error("opening {path}")]
    struct Open {
        path: String,
        #[source]
        source: std::io::Error,
    }

    #[test]
    fn joins_each_cause_once() {
        let e = Open {
            path: "/nope".into(),
            source: std::io::Error::new(std::io::ErrorKind::NotFound, "not there"),
        };
        assert_eq!(error_chain(&e), "opening /nope: not there");
    }
}
