//! Wind: the scene's constant mean plus a seeded gust field — a first-order
//! Gauss–Markov process per axis, discretised exactly on a fixed time grid so
//! the gusts do not depend on the caller's step size.

use rand::{RngExt, SeedableRng};
use rand_chacha::ChaCha8Rng;
use rand_distr::StandardNormal;

use crate::scene::{Vec3, Wind};

/// Period of the gust grid, seconds: gusts are held constant over each 10 ms cell.
pub const GUST_GRID_S: f64 = 0.01;

/// ChaCha stream of the gust draws, so gusts never share draws with other
/// consumers of the scene seed (sensor noise, faults).
const GUST_STREAM: u64 = 0x6775_7374; // "gust"

/// The wind the air mass moves with: mean + gust, NED m/s.
#[derive(Debug, Clone)]
pub struct WindField {
    /// Constant mean wind, NED m/s.
    mean: Vec3,
    /// Current gust, NED m/s (constant over the current grid cell).
    gust: Vec3,
    /// One-cell autocorrelation a = exp(−Δ/τ).
    phi: f64,
    /// Innovation standard deviation σ·√(1 − a²), m/s.
    innovation: f64,
    /// Gusts switched on (σ > 0 and τ > 0).
    enabled: bool,
    /// Random source of the innovations.
    rng: ChaCha8Rng,
}

impl WindField {
    /// A wind field for the scene's wind model and seed. Invalid parameters
    /// (non-finite, σ ≤ 0 or τ ≤ 0) switch the gusts off; a non-finite mean is zero.
    pub fn new(wind: &Wind, seed: u64) -> Self {
        let mut rng = ChaCha8Rng::seed_from_u64(seed);
        rng.set_stream(GUST_STREAM);
        let mean = if wind.mean.iter().all(|c| c.is_finite()) {
            wind.mean
        } else {
            Vec3::zeros()
        };
        let sigma = wind.gust_sigma_mps;
        let tau = wind.gust_tau_s;
        let enabled = sigma.is_finite() && tau.is_finite() && sigma > 0.0 && tau > 0.0;
        let (phi, innovation, gust) = if enabled {
            let phi = (-GUST_GRID_S / tau).exp();
            // Start in the stationary distribution N(0, σ²) so statistics do not drift.
            let g = Vec3::new(
                sigma * rng.sample::<f64, _>(StandardNormal),
                sigma * rng.sample::<f64, _>(StandardNormal),
                sigma * rng.sample::<f64, _>(StandardNormal),
            );
            (phi, sigma * (1.0 - phi * phi).sqrt(), g)
        } else {
            (0.0, 0.0, Vec3::zeros())
        };
        Self {
            mean,
            gust,
            phi,
            innovation,
            enabled,
            rng,
        }
    }

    /// The mean wind, NED m/s.
    pub fn mean(&self) -> Vec3 {
        self.mean
    }

    /// The current gust, NED m/s.
    pub fn gust(&self) -> Vec3 {
        self.gust
    }

    /// Mean + gust, NED m/s.
    pub fn current(&self) -> Vec3 {
        self.mean + self.gust
    }

    /// Move the gusts on by one grid cell: g ← a·g + σ√(1−a²)·n, the exact
    /// discretisation of dg = −g/τ dt + σ√(2/τ) dW over one cell.
    pub fn advance_cell(&mut self) {
        if !self.enabled {
            return;
        }
        let n = Vec3::new(
            self.rng.sample::<f64, _>(StandardNormal),
            self.rng.sample::<f64, _>(StandardNormal),
            self.rng.sample::<f64, _>(StandardNormal),
        );
        self.gust = self.gust * self.phi + n * self.innovation;
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn gust_statistics_match_sigma_and_tau() {
        let wind = Wind {
            mean: Vec3::new(1.0, 2.0, 0.0),
            gust_sigma_mps: 2.0,
            gust_tau_s: 0.5,
        };
        let mut w = WindField::new(&wind, 7);
        let n = 200_000;
        let (mut s2, mut lag) = (0.0, 0.0);
        let mut prev = w.gust().x;
        for _ in 0..n {
            w.advance_cell();
            let g = w.gust().x;
            s2 += g * g;
            lag += g * prev;
            prev = g;
        }
        let var = s2 / n as f64;
        assert!((var.sqrt() - 2.0).abs() < 0.15, "sigma {}", var.sqrt());
        let rho = lag / s2;
        assert!(
            (rho - (-GUST_GRID_S / 0.5f64).exp()).abs() < 0.01,
            "rho {rho}"
        );
        assert_eq!(w.mean(), Vec3::new(1.0, 2.0, 0.0));
    }

    #[test]
    fn no_gusts_when_sigma_zero() {
        let mut w = WindField::new(
            &Wind {
                mean: Vec3::x(),
                gust_sigma_mps: 0.0,
                gust_tau_s: 2.0,
            },
            1,
        );
        w.advance_cell();
        assert_eq!(w.current(), Vec3::x());
    }
}
