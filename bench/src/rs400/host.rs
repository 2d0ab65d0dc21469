//! Parser of host commands arriving on the line (`S\r`, `C\r`, `X\r`,
//! `R<hz>\r`, `U<letter>\r` in the built-in profile). Tolerant: garbled,
//! unknown and overlong input is reported as ignored bytes, never an error.

use super::profile::{Profile, Unit};

/// A command the device understood.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum HostCommand {
    /// Take one measurement now.
    Single,
    /// Start continuous output.
    Continuous,
    /// Stop continuous output.
    Stop,
    /// Set the rate, Hz (as sent; the device checks its range).
    Rate(u64),
    /// Set the unit.
    Unit(Unit),
}

/// Why input was ignored.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum IgnoreReason {
    /// Printable, terminated, but no known command.
    Unknown,
    /// Contained bytes that are not printable ASCII.
    Garbled,
    /// Longer than the profile's `commands.max_len`.
    TooLong,
}

/// What one terminated command line meant.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum HostEvent {
    /// A well-formed command.
    Command(HostCommand),
    /// A known command with a malformed argument (the line, lossy UTF-8).
    BadArgument(String),
    /// Ignored input: how many bytes and why (the line, lossy UTF-8, for logs).
    Ignored {
        /// Bytes ignored, terminator included.
        bytes: usize,
        /// Why.
        reason: IgnoreReason,
        /// The text, lossy and truncated, for logs.
        text: String,
    },
}

/// Streaming parser of host command lines.
#[derive(Debug, Clone)]
pub struct HostParser {
    profile: Profile,
    term: u8,
    buf: Vec<u8>,
    /// Bytes of the current line dropped because it grew past `max_len`.
    overflow: usize,
}

impl HostParser {
    /// A parser for `profile`'s command set.
    pub fn new(profile: &Profile) -> HostParser {
        let term = profile.commands.terminator.bytes().next().unwrap_or(b'\r');
        HostParser {
            profile: profile.clone(),
            term,
            buf: Vec::new(),
            overflow: 0,
        }
    }

    /// Feeds bytes; returns the events of the lines they completed.
    pub fn feed(&mut self, bytes: &[u8]) -> Vec<HostEvent> {
        let mut out = Vec::new();
        let max_len = usize::from(self.profile.commands.max_len);
        for &b in bytes {
            if b == self.term {
                if let Some(e) = self.finish_line() {
                    out.push(e);
                }
            } else if b == b'\n' && self.term != b'\n' {
                // Ignored so that CR LF line endings work as well as CR.
            } else if self.buf.len() < max_len {
                self.buf.push(b);
            } else {
                self.overflow += 1;
            }
        }
        out
    }

    /// Bytes of an unfinished line.
    pub fn pending(&self) -> usize {
        self.buf.len() + self.overflow
    }

    fn finish_line(&mut self) -> Option<HostEvent> {
        let line = std::mem::take(&mut self.buf);
        let overflow = std::mem::replace(&mut self.overflow, 0);
        let text = String::from_utf8_lossy(&line)
            .chars()
            .take(32)
            .collect::<String>();
        let bytes = line.len() + overflow + 1;
        if overflow > 0 {
            return Some(HostEvent::Ignored {
                bytes,
                reason: IgnoreReason::TooLong,
                text,
            });
        }
        if !line.iter().all(|b| (0x20..0x7f).contains(b)) {
            return Some(HostEvent::Ignored {
                bytes,
                reason: IgnoreReason::Garbled,
                text,
            });
        }
        let trimmed = line.trim_ascii();
        if trimmed.is_empty() {
            return None;
        }
        Some(self.interpret(trimmed).unwrap_or(HostEvent::Ignored {
            bytes,
            reason: IgnoreReason::Unknown,
            text,
        }))
    }

    /// Maps a printable, trimmed line to a command; `None` when no command matches.
    fn interpret(&self, line: &[u8]) -> Option<HostEvent> {
        let c = &self.profile.commands;
        for (name, cmd) in [
            (&c.single, HostCommand::Single),
            (&c.continuous, HostCommand::Continuous),
            (&c.stop, HostCommand::Stop),
        ] {
            if line.eq_ignore_ascii_case(name.as_bytes()) {
                return Some(HostEvent::Command(cmd));
            }
        }
        let text = String::from_utf8_lossy(line).into_owned();
        if let Some(arg) = strip_prefix_ci(line, c.rate.as_bytes()) {
            let arg = arg.trim_ascii();
            if arg.is_empty() || !arg.iter().all(u8::is_ascii_digit) {
                return Some(HostEvent::BadArgument(text));
            }
            let hz = arg.iter().fold(0u64, |a, d| {
                a.saturating_mul(10).saturating_add(u64::from(d - b'0'))
            });
            return Some(HostEvent::Command(HostCommand::Rate(hz)));
        }
        if let Some(arg) = strip_prefix_ci(line, c.unit.as_bytes()) {
            return match arg.trim_ascii() {
                [l] => match self.profile.unit_of_letter(*l) {
                    Some(u) => Some(HostEvent::Command(HostCommand::Unit(u))),
                    None => Some(HostEvent::BadArgument(text)),
                },
                _ => Some(HostEvent::BadArgument(text)),
            };
        }
        None
    }
}

/// `s` without the ASCII case-insensitive prefix `p`.
fn strip_prefix_ci<'a>(s: &'a [u8], p: &[u8]) -> Option<&'a [u8]> {
    let head = s.get(..p.len())?;
    if head.eq_ignore_ascii_case(p) {
        s.get(p.len()..)
    } else {
        None
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn parse(bytes: &[u8]) -> Vec<HostEvent> {
        HostParser::new(&Profile::builtin()).feed(bytes)
    }

    #[test]
    fn commands_parse() {
        use HostCommand::*;
        let ev = parse(b"S\rC\r\nx\rR50\rr 200\rUF\ruy\r");
        let cmds: Vec<_> = ev
            .iter()
            .map(|e| match e {
                HostEvent::Command(c) => *c,
                other => panic!("unexpected {other:?}"),
            })
            .collect();
        assert_eq!(
            cmds,
            [
                Single,
                Continuous,
                Stop,
                Rate(50),
                Rate(200),
                Unit(super::Unit::Feet),
                Unit(super::Unit::Yards)
            ]
        );
    }

    #[test]
    fn bad_and_unknown_and_garbage() {
        let ev = parse(b"Rfast\rUQ\rHELLO\r\x00\xffS\r\r");
        assert!(matches!(ev[0], HostEvent::BadArgument(_)));
        assert!(matches!(ev[1], HostEvent::BadArgument(_)));
        assert!(matches!(
            ev[2],
            HostEvent::Ignored {
                reason: IgnoreReason::Unknown,
                bytes: 6,
                ..
            }
        ));
        assert!(matches!(
            ev[3],
            HostEvent::Ignored {
                reason: IgnoreReason::Garbled,
                bytes: 4,
                ..
            }
        ));
        assert_eq!(ev.len(), 4, "empty lines are silent");
        let long = [b'A'; 40];
        let mut p = HostParser::new(&Profile::builtin());
        assert!(p.feed(&long).is_empty());
        let ev = p.feed(b"\rS\r");
        assert!(matches!(
            ev[0],
            HostEvent::Ignored {
                reason: IgnoreReason::TooLong,
                bytes: 41,
                ..
            }
        ));
        assert_eq!(ev[1], HostEvent::Command(HostCommand::Single));
    }
}
