//! The flown track as the passes read it: the samples (checked once), their
//! parry poses and ground speeds, and sample times in seconds.

use parry3d::math::Pose;
use skybench::frames::pose_to_glam;

use super::{PoseSample, ScoreError};

/// The samples of a run with what every pass derives from them.
pub(super) struct Track<'a> {
    /// The samples, in time order.
    pub samples: &'a [PoseSample],
    /// Vehicle pose of each sample (glam f32, NED).
    pub veh: Vec<Pose>,
    /// Ground speed of each sample, m/s.
    pub speed: Vec<f64>,
}

impl<'a> Track<'a> {
    /// The track of `samples`, refusing non-finite numbers and time going backwards.
    pub fn new(samples: &'a [PoseSample]) -> Result<Self, ScoreError> {
        check_samples(samples)?;
        Ok(Self {
            samples,
            veh: samples
                .iter()
                .map(|s| pose_to_glam(&s.position, &s.attitude))
                .collect(),
            speed: samples.iter().map(|s| s.ground_velocity.norm()).collect(),
        })
    }

    /// Number of samples.
    pub fn ticks(&self) -> usize {
        self.samples.len()
    }

    /// Time of sample `k`, seconds (0 past the end, so empty runs score as t = 0).
    pub fn t_s(&self, k: usize) -> f64 {
        self.samples.get(k).map_or(0.0, |s| s.t_us as f64 * 1e-6)
    }
}

/// Refuses samples with non-finite numbers or times going backwards.
fn check_samples(samples: &[PoseSample]) -> Result<(), ScoreError> {
    let mut prev = 0u64;
    for (index, s) in samples.iter().enumerate() {
        let bad = |what: &str| ScoreError::BadSample {
            index,
            t_us: s.t_us,
            what: what.to_string(),
        };
        if !s.position.iter().all(|c| c.is_finite()) {
            return Err(bad("position is not finite"));
        }
        // Parry works in f32: beyond this the pose would reach it as an infinity.
        if !skybench::world::within_bounds(&s.position) {
            return Err(bad(&format!(
                "position {:?} is not within ±{:e} m",
                s.position.as_slice(),
                skybench::world::MAX_COORD_M
            )));
        }
        if !s.ground_velocity.iter().all(|c| c.is_finite()) {
            return Err(bad("ground velocity is not finite"));
        }
        if !s.attitude.coords.iter().all(|c| c.is_finite()) {
            return Err(bad("attitude is not finite"));
        }
        if index > 0 && s.t_us < prev {
            return Err(bad("time goes backwards"));
        }
        prev = s.t_us;
    }
    Ok(())
}
