//! Sim time and seeding: the integer-microsecond clock every part of the bench
//! shares, and the one way a stream's seed is derived from the scene's seed.
//!
//! These live apart from [`crate::sim`] so that the wire layer, the fault models
//! and the vehicle link can speak of time without pulling in the simulation.

use serde::{Deserialize, Serialize};

/// The clock a run is asked to use (`--clock`, a scene's `[bench] clock`); the rig's
/// `ClockMode` is what it does, decided from this (`skybench::rig`).
#[derive(
    Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize, schemars::JsonSchema,
)]
#[serde(rename_all = "lowercase")]
#[non_exhaustive]
pub enum ClockChoice {
    /// Lockstep for a flight software that follows the lockstep rule, paced time for
    /// one that does not — decided at the first state.
    #[default]
    Auto,
    /// Always lockstep (a flight software that never answers stalls the run).
    Lockstep,
    /// Always paced against the wall clock.
    Realtime,
}

impl ClockChoice {
    /// The name on the command line, in scenes and in the evidence.
    pub fn name(self) -> &'static str {
        match self {
            ClockChoice::Auto => "auto",
            ClockChoice::Lockstep => "lockstep",
            ClockChoice::Realtime => "realtime",
        }
    }
}

/// Fastest and slowest pacing the bench accepts (`--speed`).
pub const SPEED_RANGE: std::ops::RangeInclusive<f64> = 0.01..=1000.0;

/// Checks a pacing factor: finite and within [`SPEED_RANGE`].
pub fn check_speed(speed: f64) -> Result<f64, String> {
    if speed.is_finite() && SPEED_RANGE.contains(&speed) {
        Ok(speed)
    } else {
        Err(format!(
            "{speed} is not a speed between {}× and {}× the wall clock",
            SPEED_RANGE.start(),
            SPEED_RANGE.end()
        ))
    }
}

/// Simulated time, integer microseconds since the start of the run.
pub type SimTimeUs = u64;

/// Microseconds per second.
pub const US_PER_S: u64 = 1_000_000;

/// Sim time in seconds.
pub fn seconds(t_us: SimTimeUs) -> f64 {
    t_us as f64 / US_PER_S as f64
}

/// A statistically independent seed for random stream `stream` of a run seeded
/// with `seed` (SplitMix64's finaliser), so adding a stream never shifts another.
pub fn derive_seed(seed: u64, stream: u64) -> u64 {
    let mut z = seed ^ stream.wrapping_mul(0x9E37_79B9_7F4A_7C15);
    z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
    z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
    z ^ (z >> 31)
}
