//! Sim time and seeding: the integer-microsecond clock every part of the bench
//! shares, and the one way a stream's seed is derived from the scene's seed.
//!
//! These live apart from [`crate::sim`] so that the wire layer, the fault models
//! and the vehicle link can speak of time without pulling in the simulation.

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
