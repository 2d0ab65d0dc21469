//! Loading a protocol profile: the user's TOML merged over the built-in one, then
//! checked by the profile's own rules and by the codec's round trip of every kind
//! of frame the profile makes. It sits above both so that the profile stays data
//! and only the codec knows frames (`profile` ← `codec` ← `load`, no circle).

use std::path::Path;

use super::codec::Codec;
use super::profile::{BUILTIN_TOML, Profile, ProfileError, merge};

impl Profile {
    /// The built-in profile.
    pub fn builtin() -> Profile {
        // Parsed and validated once per process: every scene load asks for it, and
        // the round-trip check alone costs ~50 µs (a 10,000-run campaign checks
        // 10,000 scenes). The embedded file is tested to parse and validate; falling
        // back to a literal copy keeps this infallible without a panic path.
        static BUILTIN: std::sync::OnceLock<Profile> = std::sync::OnceLock::new();
        BUILTIN
            .get_or_init(|| match Self::from_toml_over_builtin("", "built-in") {
                Ok(p) => p,
                Err(_) => Self::fallback(),
            })
            .clone()
    }

    /// Loads `path` merged over the built-in profile, or the built-in one for `None`.
    pub fn load(path: Option<&Path>) -> Result<Profile, ProfileError> {
        match path {
            None => Ok(Self::builtin()),
            Some(p) => {
                let text = crate::input_file::read_text(p, crate::input_file::InputKind::Profile)
                    .map_err(|error| ProfileError::Read {
                    path: p.to_path_buf(),
                    error,
                })?;
                Self::from_toml_over_builtin(&text, &p.display().to_string())
            }
        }
    }

    /// Parses `text` (any subset of the keys) merged over the built-in profile; `origin` names it in errors.
    pub fn from_toml_over_builtin(text: &str, origin: &str) -> Result<Profile, ProfileError> {
        let toml_err = |o: &str, e: toml::de::Error| ProfileError::Toml {
            origin: o.to_string(),
            message: e.to_string().trim_end().to_string(),
        };
        let mut base: toml::Table =
            toml::from_str(BUILTIN_TOML).map_err(|e| toml_err("built-in", e))?;
        let over: toml::Table = toml::from_str(text).map_err(|e| toml_err(origin, e))?;
        merge(&mut base, over, "", origin)?;
        let profile: Profile = toml::Value::Table(base)
            .try_into()
            .map_err(|e: toml::de::Error| toml_err(origin, e))?;
        profile.validate(origin)?;
        Ok(profile)
    }

    /// Checks the semantic rules (ASCII strings, widths, distinct letters and
    /// commands) and that every kind of frame this profile makes reads back as one frame.
    pub fn validate(&self, origin: &str) -> Result<(), ProfileError> {
        self.check_rules(origin)?;
        Codec::new(self).check_round_trip(origin)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn builtin_parses_and_equals_fallback_layout() {
        let p = Profile::from_toml_over_builtin("", "built-in").expect("built-in must load");
        let f = Profile::fallback();
        assert_eq!(p.frame, f.frame);
        assert_eq!(p.serial, f.serial);
        assert_eq!(p.commands, f.commands);
        assert_eq!(p.errors, f.errors);
        assert_eq!(p.device, f.device);
    }

    #[test]
    fn partial_override_merges() {
        let p = Profile::from_toml_over_builtin(
            "[frame]\nprefix = \"D \"\n[serial]\nbaud = 115200\n",
            "t",
        )
        .expect("loads");
        assert_eq!(p.frame.prefix, "D ");
        assert_eq!(p.serial.baud, 115200);
        assert_eq!(p.frame.int_digits, 4);
        assert_eq!(p.commands.single, "S");
    }

    #[test]
    fn unknown_key_and_wrong_type_are_named() {
        let e = Profile::from_toml_over_builtin("[frame]\nprefx = \"x\"\n", "u.toml").unwrap_err();
        assert!(e.to_string().contains("frame.prefx"), "{e}");
        assert!(e.to_string().contains("u.toml"), "{e}");
        let e =
            Profile::from_toml_over_builtin("[serial]\nbaud = \"fast\"\n", "u.toml").unwrap_err();
        assert!(
            e.to_string().contains("serial.baud") && e.to_string().contains("integer"),
            "{e}"
        );
        let e = Profile::from_toml_over_builtin("[serial]\ndata_bits = 5\n", "u.toml").unwrap_err();
        assert!(e.to_string().contains("serial.data_bits"), "{e}");
        let e = Profile::from_toml_over_builtin(
            "[device]\nrate_max_hz = 300\nrate_min_hz = 400\n",
            "u",
        )
        .unwrap_err();
        assert!(e.to_string().contains("rate_min_hz"), "{e}");
    }
}
