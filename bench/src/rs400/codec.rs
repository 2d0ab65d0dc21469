//! Encoding and parsing of RS400 frames for a [`Profile`]: range frames
//! (`DIST:0123.45M\r\n`), the no-target frame and error frames, and a tolerant
//! streaming decoder that resynchronises on garbage, split and lost bytes.

use serde::Serialize;

use super::profile::{Padding, Profile, ProfileError, Unit};

/// The placeholder for the current unit letter in the no-target template.
const UNIT_PLACEHOLDER: &str = "{U}";

/// Errors of the encoder.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum CodecError {
    /// The value does not fit the frame's number field (or is negative or not finite).
    #[error(
        "rs400 codec: range {value} {unit:?} does not fit a frame of {int_digits} integer digits (max {max})"
    )]
    OverRange {
        /// The value, in `unit`.
        value: f64,
        /// Its unit.
        unit: Unit,
        /// Width of the integer field.
        int_digits: u8,
        /// Largest value the field carries.
        max: f64,
    },
}

/// What one frame says.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub enum Reading {
    /// A range in the frame's unit.
    Range {
        /// The number as carried (already rounded to the profile's decimals).
        value: f64,
        /// Unit of `value`.
        unit: Unit,
    },
    /// The beam saw no return.
    NoTarget,
    /// An error frame with this code.
    Error(u16),
}

impl Reading {
    /// The range in metres, for a range frame.
    pub fn range_m(&self) -> Option<f64> {
        match self {
            Reading::Range { value, unit } => Some(unit.to_metres(*value)),
            _ => None,
        }
    }
}

/// Encoder for one profile.
#[derive(Debug, Clone)]
pub struct Codec {
    profile: Profile,
}

impl Codec {
    /// An encoder for `profile`.
    pub fn new(profile: &Profile) -> Codec {
        Codec {
            profile: profile.clone(),
        }
    }

    /// The profile encoded for.
    pub fn profile(&self) -> &Profile {
        &self.profile
    }

    /// Largest value a range frame carries (e.g. 9999.99).
    pub fn max_value(&self) -> f64 {
        let f = &self.profile.frame;
        let scale = 10u64.pow(u32::from(f.decimals));
        let max_n = 10u64.pow(u32::from(f.int_digits)) * scale - 1;
        max_n as f64 / scale as f64
    }

    /// Rounds `value` to the frame's decimals as an integer count of the last digit.
    ///
    /// Ties round away from zero (up) as written in decimal: `x.xx5` → up. f64
    /// cannot hold most such ties exactly (1.005 is 1.00499999…), so a millionth
    /// of the last digit is added before flooring; that only moves values within
    /// 1e-8 of a tie.
    fn quantise(&self, value: f64, unit: Unit) -> Result<u64, CodecError> {
        let f = &self.profile.frame;
        let scale = 10f64.powi(i32::from(f.decimals));
        let max_n = 10u64.pow(u32::from(f.int_digits)) * 10u64.pow(u32::from(f.decimals)) - 1;
        let over = || CodecError::OverRange {
            value,
            unit,
            int_digits: f.int_digits,
            max: self.max_value(),
        };
        if !value.is_finite() || value < 0.0 {
            return Err(over());
        }
        let n = (value * scale + 0.5 + 1e-6).floor();
        if n > max_n as f64 {
            return Err(over());
        }
        Ok(n as u64)
    }

    /// Encodes a range frame for `value` in `unit`; refuses values the field cannot carry.
    pub fn encode_range(&self, value: f64, unit: Unit) -> Result<Vec<u8>, CodecError> {
        let n = self.quantise(value, unit)?;
        let f = &self.profile.frame;
        let scale = 10u64.pow(u32::from(f.decimals));
        let (int, frac) = (n / scale, n % scale);
        let width = usize::from(f.int_digits);
        let int_s = match f.pad {
            Padding::Zero => format!("{int:0width$}"),
            Padding::Space => format!("{int:width$}"),
            Padding::None => format!("{int}"),
        };
        let mut out = Vec::with_capacity(self.max_frame_len());
        out.extend_from_slice(f.prefix.as_bytes());
        out.extend_from_slice(int_s.as_bytes());
        if f.decimals > 0 {
            let d = usize::from(f.decimals);
            out.push(b'.');
            out.extend_from_slice(format!("{frac:0d$}").as_bytes());
        }
        out.push(self.profile.unit_letter(unit));
        out.extend_from_slice(f.terminator.as_bytes());
        Ok(out)
    }

    /// The no-target frame for the current `unit`.
    pub fn no_target_frame(&self, unit: Unit) -> Vec<u8> {
        let letter = [self.profile.unit_letter(unit)];
        let letter = std::str::from_utf8(&letter).unwrap_or("?").to_string();
        self.profile
            .frame
            .no_target
            .replace(UNIT_PLACEHOLDER, &letter)
            .into_bytes()
    }

    /// An error frame with `code` (taken modulo the digits the profile allows).
    pub fn error_frame(&self, code: u16) -> Vec<u8> {
        let f = &self.profile.frame;
        let d = usize::from(f.error_digits);
        let code = u32::from(code) % 10u32.pow(u32::from(f.error_digits));
        let mut out = f.error_prefix.as_bytes().to_vec();
        out.extend_from_slice(format!("{code:0d$}").as_bytes());
        out.extend_from_slice(f.terminator.as_bytes());
        out
    }

    /// Encodes any reading; a range the field cannot carry is an error.
    pub fn encode(&self, reading: &Reading) -> Result<Vec<u8>, CodecError> {
        match reading {
            Reading::Range { value, unit } => self.encode_range(*value, *unit),
            Reading::NoTarget => Ok(self.no_target_frame(self.profile.device.unit)),
            Reading::Error(c) => Ok(self.error_frame(*c)),
        }
    }

    /// The frame the device sends for a measurement: range in metres shown in
    /// `unit`, no-target for `None`, and the over-range error frame for a range
    /// the field cannot carry (our choice: never a saturated, plausible-looking number).
    pub fn encode_measurement(&self, range_m: Option<f64>, unit: Unit) -> Vec<u8> {
        match range_m {
            None => self.no_target_frame(unit),
            Some(m) => match self.encode_range(unit.from_metres(m), unit) {
                Ok(f) => f,
                Err(_) => self.error_frame(self.profile.errors.over_range),
            },
        }
    }

    /// Length of the longest frame this profile produces.
    pub fn max_frame_len(&self) -> usize {
        let f = &self.profile.frame;
        let range = f.prefix.len()
            + usize::from(f.int_digits)
            + if f.decimals > 0 {
                1 + usize::from(f.decimals)
            } else {
                0
            }
            + 1
            + f.terminator.len();
        let no_target = self.no_target_frame(Unit::Metres).len();
        let error = f.error_prefix.len() + usize::from(f.error_digits) + f.terminator.len();
        range.max(no_target).max(error)
    }

    /// Parses `s` as one whole frame including its terminator.
    pub fn parse_frame(&self, s: &[u8]) -> Option<Reading> {
        let f = &self.profile.frame;
        let body = s.strip_suffix(f.terminator.as_bytes())?;
        if self.is_no_target(s) {
            return Some(Reading::NoTarget);
        }
        if let Some(code) = body.strip_prefix(f.error_prefix.as_bytes()) {
            if code.len() == usize::from(f.error_digits) && code.iter().all(u8::is_ascii_digit) {
                let v = code.iter().fold(0u32, |a, d| a * 10 + u32::from(d - b'0'));
                return u16::try_from(v).ok().map(Reading::Error);
            }
            return None;
        }
        let rest = body.strip_prefix(f.prefix.as_bytes())?;
        let (&letter, number) = rest.split_last()?;
        let unit = self.profile.unit_of_letter(letter)?;
        let (int_part, frac_part) = if f.decimals > 0 {
            let dot = number.iter().position(|&b| b == b'.')?;
            (number.get(..dot)?, number.get(dot + 1..)?)
        } else {
            (number, &[][..])
        };
        if frac_part.len() != usize::from(f.decimals) || !frac_part.iter().all(u8::is_ascii_digit) {
            return None;
        }
        if int_part.is_empty() || int_part.len() > usize::from(f.int_digits) {
            return None;
        }
        // Tolerant of either padding: leading spaces, then at least one digit.
        let digits_at = int_part.iter().position(|&b| b != b' ')?;
        let digits = int_part.get(digits_at..)?;
        if digits.is_empty() || !digits.iter().all(u8::is_ascii_digit) {
            return None;
        }
        let n = digits
            .iter()
            .chain(frac_part)
            .fold(0u64, |a, d| a * 10 + u64::from(d - b'0'));
        let value = n as f64 / 10f64.powi(i32::from(f.decimals));
        Some(Reading::Range { value, unit })
    }

    /// Whether `s` (with terminator) is the no-target frame for any unit letter.
    fn is_no_target(&self, s: &[u8]) -> bool {
        let t = self.profile.frame.no_target.as_bytes();
        match self.profile.frame.no_target.find(UNIT_PLACEHOLDER) {
            None => s == t,
            Some(i) => {
                let (before, after) = (&t[..i], &t[i + UNIT_PLACEHOLDER.len()..]);
                s.len() == before.len() + 1 + after.len()
                    && s.starts_with(before)
                    && s.ends_with(after)
                    && s.get(before.len())
                        .is_some_and(|&l| self.profile.unit_of_letter(l).is_some())
            }
        }
    }
}

/// The codec's side of profile validation: a profile is only usable if the
/// frames it makes survive the wire, and only the codec knows frames.
impl Codec {
    /// Every kind of frame the profile makes (ranges in each unit, no target, errors)
    /// must read back as exactly that one frame with the profile's decoder: a
    /// terminator that also occurs inside a frame (`no_target = "--\r\n--\n"` with
    /// `terminator = "\n"`) would cut it in two on the wire (fuzz finding).
    ///
    /// Part of [`Profile::validate`]; `origin` names the profile in the error.
    pub fn check_round_trip(&self, origin: &str) -> Result<(), ProfileError> {
        let profile = &self.profile;
        let max_code = 10u16.saturating_pow(u32::from(profile.frame.error_digits)) - 1;
        let mut frames: Vec<(&str, Reading)> = Vec::new();
        for unit in Unit::ALL {
            frames.push(("frame.no_target", Reading::NoTarget));
            for value in [0.0, 1.0, self.max_value()] {
                frames.push(("frame.prefix", Reading::Range { value, unit }));
            }
        }
        frames.push(("frame.error_prefix", Reading::Error(0)));
        frames.push(("frame.error_prefix", Reading::Error(max_code)));
        for unit in Unit::ALL {
            let mut decoder = Decoder::new(profile);
            for (key, reading) in &frames {
                let bytes = match reading {
                    Reading::NoTarget => self.no_target_frame(unit),
                    Reading::Range { value, .. } => match self.encode_range(*value, unit) {
                        Ok(b) => b,
                        // A value the field cannot carry is sent as an error frame.
                        Err(_) => continue,
                    },
                    Reading::Error(c) => self.error_frame(*c),
                };
                let got = decoder.feed(&bytes);
                let expected_kind = match reading {
                    Reading::Range { .. } => got
                        .first()
                        .is_some_and(|r| matches!(r, Reading::Range { .. })),
                    other => got.first() == Some(other),
                };
                if got.len() != 1 || !expected_kind || decoder.pending() != 0 {
                    return Err(ProfileError::Invalid {
                        origin: origin.to_string(),
                        key: key.to_string(),
                        message: format!(
                            "the frame {:?} does not read back as one frame with this profile \
                             (its terminator {:?} must occur only at the end of every frame)",
                            String::from_utf8_lossy(&bytes),
                            profile.frame.terminator
                        ),
                    });
                }
            }
        }
        Ok(())
    }
}

/// Streaming decoder: feed any byte chunks, get frames; counts the bytes that belong to no frame.
#[derive(Debug, Clone)]
pub struct Decoder {
    codec: Codec,
    buf: Vec<u8>,
    max_len: usize,
    frames: u64,
    garbage: u64,
}

impl Decoder {
    /// A decoder for `profile`.
    pub fn new(profile: &Profile) -> Decoder {
        let codec = Codec::new(profile);
        let max_len = codec.max_frame_len();
        Decoder {
            codec,
            buf: Vec::with_capacity(max_len + 1),
            max_len,
            frames: 0,
            garbage: 0,
        }
    }

    /// Feeds bytes; returns the frames completed by them, in order.
    pub fn feed(&mut self, bytes: &[u8]) -> Vec<Reading> {
        let mut out = Vec::new();
        for &b in bytes {
            if let Some(r) = self.push(b) {
                out.push(r);
            }
        }
        out
    }

    /// Feeds one byte; returns a frame if this byte completed one.
    pub fn push(&mut self, b: u8) -> Option<Reading> {
        self.buf.push(b);
        let term = self.codec.profile.frame.terminator.as_bytes();
        if self.buf.ends_with(term) {
            // The frame is the shortest-garbage suffix that parses; the rest is garbage.
            let found = (0..self.buf.len()).find_map(|i| {
                let tail = self.buf.get(i..)?;
                self.codec.parse_frame(tail).map(|r| (i, r))
            });
            let result = match found {
                Some((i, r)) => {
                    self.garbage += i as u64;
                    self.frames += 1;
                    Some(r)
                }
                None => {
                    self.garbage += self.buf.len() as u64;
                    None
                }
            };
            self.buf.clear();
            return result;
        }
        // No frame is longer than max_len: the oldest byte can no longer start one.
        if self.buf.len() >= self.max_len {
            self.buf.remove(0);
            self.garbage += 1;
        }
        None
    }

    /// Frames decoded so far.
    pub fn frames(&self) -> u64 {
        self.frames
    }

    /// Bytes that belonged to no frame so far (bytes still buffered are not counted yet).
    pub fn garbage_bytes(&self) -> u64 {
        self.garbage
    }

    /// Bytes waiting for a terminator.
    pub fn pending(&self) -> usize {
        self.buf.len()
    }

    /// The encoder of the same profile.
    pub fn codec(&self) -> &Codec {
        &self.codec
    }
}
