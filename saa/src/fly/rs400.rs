//! A streaming parser for the RS400 range finder's ASCII output, written from
//! the protocol's description (not sharing the bench's encoder): range frames
//! `DIST:0123.45M\r\n` (unit M, F or Y; zero-, space- or un-padded integer
//! field), the no-target frame `DIST:----.--M\r\n`, error frames `ERR:05\r\n`.
//!
//! The parser is tolerant: bytes outside a frame are counted as garbage and
//! skipped, a frame split over several reads is reassembled, a line that is
//! too long or malformed is counted and dropped, and a new `DIST:`/`ERR:`
//! marker always restarts the frame (so a lost terminator costs one frame).
//! CR, LF or CR LF end a frame.

use serde::Serialize;

/// Longest frame body (between marker and terminator) we accept, bytes.
const MAX_BODY: usize = 24;
/// Range frame marker.
const DIST: &[u8] = b"DIST:";
/// Error frame marker.
const ERR: &[u8] = b"ERR:";

/// What one frame says.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub enum Reading {
    /// A range, converted to metres.
    Range {
        /// Range, metres.
        metres: f64,
    },
    /// The beam saw no return.
    NoTarget,
    /// An error frame with its code.
    Error {
        /// The device's error code.
        code: u16,
    },
}

/// One parsed frame with where it ended in the bytes fed.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Frame {
    /// What the frame says.
    pub reading: Reading,
    /// Bytes of the frame (marker to terminator inclusive).
    pub len: usize,
    /// Bytes of the `feed` call's input that followed the frame's last byte
    /// (used to estimate when the frame left the device: line delay).
    pub bytes_after: usize,
}

/// Parser counters.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Serialize)]
pub struct Rs400Stats {
    /// Range frames parsed.
    pub ranges: u64,
    /// No-target frames parsed.
    pub no_target: u64,
    /// Error frames parsed.
    pub errors: u64,
    /// Bytes outside any frame.
    pub garbage_bytes: u64,
    /// Frames that started with a marker but did not parse (or were too long).
    pub bad_frames: u64,
}

#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Kind {
    Dist,
    Err,
}

/// The streaming frame parser.
#[derive(Debug, Default)]
pub struct Rs400Parser {
    /// Bytes not yet consumed (a partial frame or a possible marker start).
    buf: Vec<u8>,
    /// Absolute stream offset of `buf[0]`.
    buf_start: u64,
    stats: Rs400Stats,
    /// Inside an over-long frame already counted as bad: its remaining bytes
    /// (up to a terminator or the next marker) are dropped, not counted as garbage.
    skipping: bool,
}

/// First marker in `b`: (offset, kind).
fn find_marker(b: &[u8]) -> Option<(usize, Kind)> {
    (0..b.len()).find_map(|i| {
        let rest = b.get(i..)?;
        if rest.len() >= DIST.len() && rest[..DIST.len()].eq_ignore_ascii_case(DIST) {
            Some((i, Kind::Dist))
        } else if rest.len() >= ERR.len() && rest[..ERR.len()].eq_ignore_ascii_case(ERR) {
            Some((i, Kind::Err))
        } else {
            None
        }
    })
}

/// Length of the longest suffix of `b` that could begin a marker.
fn partial_marker_suffix(b: &[u8]) -> usize {
    let max = DIST.len().max(ERR.len()) - 1;
    (1..=max.min(b.len()))
        .rev()
        .find(|&n| {
            let tail = &b[b.len() - n..];
            [DIST, ERR]
                .iter()
                .any(|m| m.len() > n && m[..n].eq_ignore_ascii_case(tail))
        })
        .unwrap_or(0)
}

impl Rs400Parser {
    /// A parser at the start of a stream.
    pub fn new() -> Self {
        Self::default()
    }

    /// The counters so far.
    pub fn stats(&self) -> Rs400Stats {
        self.stats
    }

    /// Bytes held waiting for the rest of a frame.
    pub fn pending(&self) -> usize {
        self.buf.len()
    }

    fn garbage(&mut self, bytes: &[u8]) {
        // Terminator bytes between frames (the LF of CR LF) are not garbage.
        self.stats.garbage_bytes += bytes
            .iter()
            .filter(|b| **b != b'\r' && **b != b'\n')
            .count() as u64;
    }

    fn consume(&mut self, n: usize) {
        let n = n.min(self.buf.len());
        self.buf.drain(..n);
        self.buf_start += n as u64;
    }

    /// Feeds bytes; returns the frames completed by them, in order.
    pub fn feed(&mut self, bytes: &[u8]) -> Vec<Frame> {
        self.buf.extend_from_slice(bytes);
        let total_end = self.buf_start + self.buf.len() as u64;
        let mut out = Vec::new();
        loop {
            if self.skipping {
                // Decide on what is here now, exactly as one big read would, so that
                // results and counters never depend on how reads split the stream.
                let term = self.buf.iter().position(|b| *b == b'\r' || *b == b'\n');
                match (term, find_marker(&self.buf).map(|(i, _)| i)) {
                    (Some(t), m) if m.is_none_or(|m| t < m) => {
                        self.consume(t + 1);
                        self.skipping = false;
                    }
                    (_, Some(m)) => {
                        self.consume(m);
                        self.skipping = false;
                    }
                    _ => {
                        let keep = partial_marker_suffix(&self.buf);
                        self.consume(self.buf.len() - keep);
                        break;
                    }
                }
                continue;
            }
            let Some((at, kind)) = find_marker(&self.buf) else {
                // Keep only what could still become a marker.
                let keep = partial_marker_suffix(&self.buf);
                let drop = self.buf.len() - keep;
                let head: Vec<u8> = self.buf[..drop].to_vec();
                self.garbage(&head);
                self.consume(drop);
                break;
            };
            if at > 0 {
                let head: Vec<u8> = self.buf[..at].to_vec();
                self.garbage(&head);
                self.consume(at);
            }
            let mlen = match kind {
                Kind::Dist => DIST.len(),
                Kind::Err => ERR.len(),
            };
            let body_region = &self.buf[mlen..];
            let term = body_region.iter().position(|b| *b == b'\r' || *b == b'\n');
            let next = find_marker(body_region).map(|(i, _)| i);
            match (term, next) {
                // A frame longer than MAX_BODY is bad even when its terminator is
                // already here: a split read would have refused it before the terminator came.
                (Some(t), n) if t <= MAX_BODY && n.is_none_or(|n| t < n) => {
                    let reading = parse_body(kind, &body_region[..t]);
                    let len = mlen + t + 1;
                    match reading {
                        Some(r) => {
                            match r {
                                Reading::Range { .. } => self.stats.ranges += 1,
                                Reading::NoTarget => self.stats.no_target += 1,
                                Reading::Error { .. } => self.stats.errors += 1,
                            }
                            let end_abs = self.buf_start + len as u64;
                            out.push(Frame {
                                reading: r,
                                len,
                                bytes_after: (total_end - end_abs) as usize,
                            });
                        }
                        None => self.stats.bad_frames += 1,
                    }
                    self.consume(len);
                }
                (_, Some(n)) if term.is_none_or(|t| n < t) => {
                    // A new marker before any terminator: the frame was cut.
                    self.stats.bad_frames += 1;
                    self.consume(mlen + n);
                }
                _ if body_region.len() > MAX_BODY => {
                    // Too long: count it once, then drop the rest of it.
                    self.stats.bad_frames += 1;
                    self.consume(mlen);
                    self.skipping = true;
                }
                _ => break,
            }
        }
        out
    }
}

fn parse_body(kind: Kind, body: &[u8]) -> Option<Reading> {
    let text = std::str::from_utf8(body).ok()?;
    match kind {
        Kind::Err => {
            let t = text.trim();
            if t.is_empty() || !t.bytes().all(|b| b.is_ascii_digit()) || t.len() > 4 {
                return None;
            }
            t.parse::<u16>().ok().map(|code| Reading::Error { code })
        }
        Kind::Dist => {
            let t = text.trim_start_matches(' ');
            let (num, unit) = t.split_at_checked(t.len().checked_sub(1)?)?;
            let per_unit = match unit {
                "M" | "m" => 1.0,
                "F" | "f" => 0.3048,
                "Y" | "y" => 0.9144,
                _ => return None,
            };
            if !num.is_empty() && num.bytes().all(|b| b == b'-' || b == b'.') {
                return num.contains('-').then_some(Reading::NoTarget);
            }
            // Digits with at most one decimal point; nothing else.
            let dots = num.bytes().filter(|b| *b == b'.').count();
            if num.is_empty()
                || dots > 1
                || !num.bytes().all(|b| b.is_ascii_digit() || b == b'.')
                || !num.bytes().any(|b| b.is_ascii_digit())
            {
                return None;
            }
            let v: f64 = num.parse().ok()?;
            v.is_finite().then_some(Reading::Range {
                metres: v * per_unit,
            })
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn readings(p: &mut Rs400Parser, b: &[u8]) -> Vec<Reading> {
        p.feed(b).into_iter().map(|f| f.reading).collect()
    }

    #[test]
    fn plain_frames() {
        let mut p = Rs400Parser::new();
        let r = readings(&mut p, b"DIST:0123.45M\r\nDIST:----.--M\r\nERR:05\r\n");
        assert_eq!(
            r,
            vec![
                Reading::Range { metres: 123.45 },
                Reading::NoTarget,
                Reading::Error { code: 5 }
            ]
        );
        assert_eq!(p.stats().garbage_bytes, 0);
    }

    #[test]
    fn units_and_padding() {
        let mut p = Rs400Parser::new();
        let r = readings(&mut p, b"DIST: 100.00F\r\nDIST:10.5Y\nDIST:0001.00M\r");
        assert_eq!(r.len(), 3);
        let m: Vec<f64> = r
            .iter()
            .filter_map(|r| match r {
                Reading::Range { metres } => Some(*metres),
                _ => None,
            })
            .collect();
        assert!((m[0] - 30.48).abs() < 1e-9);
        assert!((m[1] - 9.6012).abs() < 1e-9);
        assert!((m[2] - 1.0).abs() < 1e-9);
    }
}
