//! RS400 protocol profiles as data: frame layout, no-target and error frames,
//! serial settings, host commands and device limits, and the rules a profile
//! must obey. Loading (TOML merged over the built-in `bench/profiles/rs400.toml`)
//! and the full validation live in `rs400::load`, above this module and the codec.

use std::path::PathBuf;

use serde::{Deserialize, Serialize};

use super::serial_line::{Parity, SerialLine};

/// The built-in profile's TOML text.
pub const BUILTIN_TOML: &str = include_str!("../../profiles/rs400.toml");

/// Errors loading or validating a profile.
#[derive(Debug, thiserror::Error)]
pub enum ProfileError {
    /// The profile file could not be read (missing, not a regular file, too large, not UTF-8).
    // The reader's message names the path: printed once, not as a chained cause.
    #[error("rs400 profile: {error}")]
    Read {
        /// The file.
        path: PathBuf,
        /// Why (its message names the path).
        error: crate::input_file::TextError,
    },
    /// The TOML did not parse.
    #[error("rs400 profile {origin}: {message}")]
    Toml {
        /// File path or "built-in".
        origin: String,
        /// The parser's message (with line and column).
        message: String,
    },
    /// A key the built-in profile does not have.
    #[error("rs400 profile {origin}: unknown key `{key}` (known keys at this level: {known})")]
    UnknownKey {
        /// File path or "built-in".
        origin: String,
        /// Dotted key path.
        key: String,
        /// The keys that exist at that level.
        known: String,
    },
    /// A key with a value of the wrong TOML type.
    #[error("rs400 profile {origin}: `{key}` must be a {expected}, found a {found}")]
    WrongType {
        /// File path or "built-in".
        origin: String,
        /// Dotted key path.
        key: String,
        /// Expected TOML type.
        expected: String,
        /// Found TOML type.
        found: String,
    },
    /// A value outside what the profile allows.
    #[error("rs400 profile {origin}: `{key}`: {message}")]
    Invalid {
        /// File path or "built-in".
        origin: String,
        /// Dotted key path.
        key: String,
        /// What is wrong.
        message: String,
    },
}

/// How the integer field of a range frame is filled to its width.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Padding {
    /// Leading zeros: `0123.45`.
    Zero,
    /// Leading spaces: ` 123.45`.
    Space,
    /// No padding, variable width: `123.45`.
    None,
}

/// A length unit a frame can carry.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Unit {
    /// Metres.
    Metres,
    /// International feet (0.3048 m).
    Feet,
    /// International yards (0.9144 m).
    Yards,
}

impl Unit {
    /// All units, in a fixed order.
    pub const ALL: [Unit; 3] = [Unit::Metres, Unit::Feet, Unit::Yards];

    /// Metres per one of this unit.
    pub fn metres_per_unit(self) -> f64 {
        match self {
            Unit::Metres => 1.0,
            Unit::Feet => 0.3048,
            Unit::Yards => 0.9144,
        }
    }

    /// Converts metres to this unit.
    pub fn from_metres(self, m: f64) -> f64 {
        m / self.metres_per_unit()
    }

    /// Converts a value in this unit to metres.
    pub fn to_metres(self, v: f64) -> f64 {
        v * self.metres_per_unit()
    }
}

/// Unit letters of the frames.
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct UnitLetters {
    /// Letter for metres.
    pub metres: String,
    /// Letter for feet.
    pub feet: String,
    /// Letter for yards.
    pub yards: String,
}

/// Layout of the frames the device sends.
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct FrameLayout {
    /// Text before the number, e.g. `DIST:`.
    pub prefix: String,
    /// Width of the integer field.
    pub int_digits: u8,
    /// Filling of the integer field.
    pub pad: Padding,
    /// Digits after the decimal point.
    pub decimals: u8,
    /// Bytes ending every frame, e.g. CR LF.
    pub terminator: String,
    /// The no-target frame; `{U}` stands for the current unit letter.
    pub no_target: String,
    /// Text before an error code, e.g. `ERR:`.
    pub error_prefix: String,
    /// Digits of an error code.
    pub error_digits: u8,
    /// Unit letters.
    pub units: UnitLetters,
}

/// Error codes the device sends.
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ErrorCodes {
    /// A known command with a malformed argument.
    pub bad_argument: u16,
    /// A rate outside the device's range.
    pub rate_out_of_range: u16,
    /// A rate the serial line cannot carry.
    pub line_capacity: u16,
    /// A range too large for the frame's field (or not a finite positive number).
    pub over_range: u16,
}

/// Parity in profile files.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum ProfileParity {
    /// No parity bit.
    None,
    /// Even parity.
    Even,
    /// Odd parity.
    Odd,
}

/// Serial settings of the line.
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SerialSettings {
    /// Baud rate, bit/s.
    pub baud: u32,
    /// Data bits (7 or 8: frames are ASCII).
    pub data_bits: u8,
    /// Parity.
    pub parity: ProfileParity,
    /// Stop bits (1 or 2).
    pub stop_bits: u8,
}

/// Host commands the device accepts.
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Commands {
    /// Request one measurement.
    pub single: String,
    /// Start continuous output.
    pub continuous: String,
    /// Stop continuous output.
    pub stop: String,
    /// Set the rate; followed by an integer in Hz.
    pub rate: String,
    /// Set the unit; followed by a unit letter.
    pub unit: String,
    /// Byte ending a command (one byte).
    pub terminator: String,
    /// Longest command line accepted, bytes.
    pub max_len: u16,
}

/// Output mode after power-on.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum PowerOn {
    /// Continuous output at the configured rate.
    Continuous,
    /// Silent until commanded.
    Stopped,
}

/// Device behaviour.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct DeviceSettings {
    /// Output mode after power-on.
    pub power_on: PowerOn,
    /// Unit after power-on.
    pub unit: Unit,
    /// Lowest accepted rate, Hz.
    pub rate_min_hz: f64,
    /// Highest accepted rate, Hz.
    pub rate_max_hz: f64,
}

/// A whole RS400 protocol profile.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Profile {
    /// Short name.
    pub name: String,
    /// Free text.
    pub description: String,
    /// Frame layout.
    pub frame: FrameLayout,
    /// Error codes.
    pub errors: ErrorCodes,
    /// Serial settings.
    pub serial: SerialSettings,
    /// Host commands.
    pub commands: Commands,
    /// Device behaviour.
    pub device: DeviceSettings,
}

impl Profile {
    /// Checks the profile's own rules (ASCII strings, widths, distinct letters and
    /// commands); [`Profile::validate`] adds the codec's round-trip check.
    pub(super) fn check_rules(&self, origin: &str) -> Result<(), ProfileError> {
        let bad = |key: &str, message: String| ProfileError::Invalid {
            origin: origin.to_string(),
            key: key.to_string(),
            message,
        };
        let printable = |key: &str, s: &str, allow_empty: bool| {
            if !allow_empty && s.is_empty() {
                return Err(bad(key, "must not be empty".into()));
            }
            if !s.bytes().all(|b| (0x20..0x7f).contains(&b)) {
                return Err(bad(key, format!("{s:?} must be printable ASCII")));
            }
            Ok(())
        };
        let f = &self.frame;
        printable("frame.prefix", &f.prefix, true)?;
        printable("frame.error_prefix", &f.error_prefix, false)?;
        if f.terminator.is_empty() || !f.terminator.is_ascii() {
            return Err(bad("frame.terminator", "must be non-empty ASCII".into()));
        }
        if !(1..=8).contains(&f.int_digits) {
            return Err(bad(
                "frame.int_digits",
                format!("{} is not in 1..=8", f.int_digits),
            ));
        }
        if f.decimals > 4 {
            return Err(bad(
                "frame.decimals",
                format!("{} is not in 0..=4", f.decimals),
            ));
        }
        if !(1..=4).contains(&f.error_digits) {
            return Err(bad(
                "frame.error_digits",
                format!("{} is not in 1..=4", f.error_digits),
            ));
        }
        if f.no_target.is_empty() || !f.no_target.is_ascii() {
            return Err(bad("frame.no_target", "must be non-empty ASCII".into()));
        }
        if !f.no_target.ends_with(&f.terminator) {
            return Err(bad(
                "frame.no_target",
                "must end with frame.terminator".into(),
            ));
        }
        let letters = [&f.units.metres, &f.units.feet, &f.units.yards];
        for (k, l) in [
            "frame.units.metres",
            "frame.units.feet",
            "frame.units.yards",
        ]
        .iter()
        .zip(letters)
        {
            if l.len() != 1 || !l.bytes().all(|b| b.is_ascii_alphabetic()) {
                return Err(bad(k, format!("{l:?} must be one ASCII letter")));
            }
        }
        let lower: Vec<String> = letters.iter().map(|l| l.to_ascii_lowercase()).collect();
        if lower[0] == lower[1] || lower[0] == lower[2] || lower[1] == lower[2] {
            return Err(bad(
                "frame.units",
                "the three unit letters must differ".into(),
            ));
        }
        let max_code = 10u32.pow(u32::from(f.error_digits)) - 1;
        let e = &self.errors;
        for (k, c) in [
            ("errors.bad_argument", e.bad_argument),
            ("errors.rate_out_of_range", e.rate_out_of_range),
            ("errors.line_capacity", e.line_capacity),
            ("errors.over_range", e.over_range),
        ] {
            if u32::from(c) > max_code {
                return Err(bad(
                    k,
                    format!("{c} does not fit in {} digits", f.error_digits),
                ));
            }
        }
        let s = &self.serial;
        if s.baud == 0 {
            return Err(bad("serial.baud", "must be positive".into()));
        }
        if !(7..=8).contains(&s.data_bits) {
            return Err(bad(
                "serial.data_bits",
                format!("{} (frames are ASCII: 7 or 8)", s.data_bits),
            ));
        }
        if !(1..=2).contains(&s.stop_bits) {
            return Err(bad(
                "serial.stop_bits",
                format!("{} is not 1 or 2", s.stop_bits),
            ));
        }
        let c = &self.commands;
        let cmds = [
            ("commands.single", &c.single),
            ("commands.continuous", &c.continuous),
            ("commands.stop", &c.stop),
            ("commands.rate", &c.rate),
            ("commands.unit", &c.unit),
        ];
        for (k, v) in cmds {
            printable(k, v, false)?;
        }
        for (i, (ka, a)) in cmds.iter().enumerate() {
            for (kb, b) in cmds.iter().skip(i + 1) {
                if a.eq_ignore_ascii_case(b) {
                    return Err(bad(kb, format!("{b:?} is the same as {ka}")));
                }
            }
        }
        if c.terminator.len() != 1 || !c.terminator.is_ascii() {
            return Err(bad(
                "commands.terminator",
                "must be exactly one ASCII byte".into(),
            ));
        }
        if c.max_len < 2 {
            return Err(bad("commands.max_len", "must be at least 2".into()));
        }
        let d = &self.device;
        if !(d.rate_min_hz > 0.0 && d.rate_min_hz <= d.rate_max_hz && d.rate_max_hz.is_finite()) {
            return Err(bad(
                "device.rate_min_hz",
                format!(
                    "need 0 < rate_min_hz ≤ rate_max_hz, got {} and {}",
                    d.rate_min_hz, d.rate_max_hz
                ),
            ));
        }
        if f.no_target.matches("{U}").count() > 1 {
            return Err(bad(
                "frame.no_target",
                "may hold the unit placeholder {U} at most once".into(),
            ));
        }
        Ok(())
    }

    /// The letter of `unit` in this profile.
    pub fn unit_letter(&self, unit: Unit) -> u8 {
        let l = match unit {
            Unit::Metres => &self.frame.units.metres,
            Unit::Feet => &self.frame.units.feet,
            Unit::Yards => &self.frame.units.yards,
        };
        l.bytes().next().unwrap_or(b'?')
    }

    /// The unit whose letter is `letter` (ASCII case-insensitive).
    pub fn unit_of_letter(&self, letter: u8) -> Option<Unit> {
        Unit::ALL
            .into_iter()
            .find(|u| self.unit_letter(*u).eq_ignore_ascii_case(&letter))
    }

    /// The profile's serial settings as a scene [`SerialLine`] (no profile path).
    pub fn serial_line(&self) -> SerialLine {
        SerialLine {
            baud: self.serial.baud,
            data_bits: self.serial.data_bits,
            parity: match self.serial.parity {
                ProfileParity::None => Parity::None,
                ProfileParity::Even => Parity::Even,
                ProfileParity::Odd => Parity::Odd,
            },
            stop_bits: self.serial.stop_bits,
            profile: None,
        }
    }

    /// Replaces the serial settings with a scene's line settings.
    pub fn with_line(mut self, line: &SerialLine) -> Profile {
        self.serial = SerialSettings {
            baud: line.baud,
            data_bits: line.data_bits,
            parity: match line.parity {
                Parity::None => ProfileParity::None,
                Parity::Even => ProfileParity::Even,
                Parity::Odd => ProfileParity::Odd,
            },
            stop_bits: line.stop_bits,
        };
        self
    }

    /// A literal copy of the built-in profile, used only if the embedded file failed.
    pub(super) fn fallback() -> Profile {
        Profile {
            name: "rs400".into(),
            description: "built-in fallback".into(),
            frame: FrameLayout {
                prefix: "DIST:".into(),
                int_digits: 4,
                pad: Padding::Zero,
                decimals: 2,
                terminator: "\r\n".into(),
                no_target: "DIST:----.--{U}\r\n".into(),
                error_prefix: "ERR:".into(),
                error_digits: 2,
                units: UnitLetters {
                    metres: "M".into(),
                    feet: "F".into(),
                    yards: "Y".into(),
                },
            },
            errors: ErrorCodes {
                bad_argument: 2,
                rate_out_of_range: 3,
                line_capacity: 4,
                over_range: 5,
            },
            serial: SerialSettings {
                baud: 9600,
                data_bits: 8,
                parity: ProfileParity::None,
                stop_bits: 1,
            },
            commands: Commands {
                single: "S".into(),
                continuous: "C".into(),
                stop: "X".into(),
                rate: "R".into(),
                unit: "U".into(),
                terminator: "\r".into(),
                max_len: 16,
            },
            device: DeviceSettings {
                power_on: PowerOn::Continuous,
                unit: Unit::Metres,
                rate_min_hz: 10.0,
                rate_max_hz: 200.0,
            },
        }
    }
}

/// Merges `over` into `base`: tables recursively, other values replaced; keys
/// and value types must exist in `base` (so typos are reported, not ignored).
pub(super) fn merge(
    base: &mut toml::Table,
    over: toml::Table,
    at: &str,
    origin: &str,
) -> Result<(), ProfileError> {
    for (k, v) in over {
        let key = if at.is_empty() {
            k.clone()
        } else {
            format!("{at}.{k}")
        };
        let known = base
            .keys()
            .map(|s| s.as_str())
            .collect::<Vec<_>>()
            .join(", ");
        let Some(slot) = base.get_mut(&k) else {
            return Err(ProfileError::UnknownKey {
                origin: origin.to_string(),
                key,
                known,
            });
        };
        match (slot, v) {
            (toml::Value::Table(b), toml::Value::Table(o)) => merge(b, o, &key, origin)?,
            // Integers are accepted where the built-in has a float (rates in Hz).
            (slot @ toml::Value::Float(_), toml::Value::Integer(i)) => {
                *slot = toml::Value::Float(i as f64);
            }
            (slot, v) if slot.type_str() == v.type_str() => *slot = v,
            (slot, v) => {
                return Err(ProfileError::WrongType {
                    origin: origin.to_string(),
                    key,
                    expected: slot.type_str().to_string(),
                    found: v.type_str().to_string(),
                });
            }
        }
    }
    Ok(())
}
