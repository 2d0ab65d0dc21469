//! Detection: sub-ray hits become return power, echoes grouped in range gates,
//! and the first echo over the threshold.

use super::{Beam, Echo, Footprint, MIN_POWER_RANGE_M, ShotTruth};
use crate::scene::Vec3;
use crate::world::World;

/// One footprint hit's share of a shot's returns.
#[derive(Debug, Clone, Copy)]
struct SubReturn {
    range_m: f64,
    obstacle: usize,
    /// The hit's share of the transmitted power.
    weight: f64,
    /// Where it met the surface, world NED.
    point: Vec3,
    /// w·ρ·|cos i|/R².
    power: f64,
}

impl Beam {
    /// Groups the footprint's hits into echoes and applies the threshold.
    ///
    /// An echo is every remaining hit within `range_gate_m` of the nearest
    /// remaining one (what a sort by range would group, found without sorting:
    /// echoes come out nearest first, and each sums its hits in sub-ray order).
    pub fn detect(&self, world: &World, footprint: &Footprint) -> Echo {
        let returns: Vec<SubReturn> = footprint
            .hits
            .iter()
            .map(|h| {
                let rho = world.obstacle_reflectivity(h.obstacle).unwrap_or(0.0);
                let rp = h.range_m.max(MIN_POWER_RANGE_M);
                SubReturn {
                    range_m: h.range_m,
                    obstacle: h.obstacle,
                    weight: h.weight,
                    point: h.point,
                    power: h.weight * rho * h.cos_incidence / (rp * rp),
                }
            })
            .collect();
        let gate = self.params.range_gate_m;
        let beyond = |r: f64, r0: Option<f64>| r0.is_none_or(|r0| r - r0 > gate);
        let mut first: Option<ShotTruth> = None;
        // Nearest range of the previous echo: hits beyond its gate are still unclaimed.
        let mut previous: Option<f64> = None;
        while let Some(r0) = returns
            .iter()
            .map(|h| h.range_m)
            .filter(|&r| beyond(r, previous))
            .min_by(f64::total_cmp)
        {
            let in_echo =
                |h: &&SubReturn| beyond(h.range_m, previous) && !beyond(h.range_m, Some(r0));
            let truth = self.echo_truth(world, returns.iter().filter(in_echo));
            if truth.detected {
                first = Some(truth);
                break;
            }
            first.get_or_insert(truth);
            previous = Some(r0);
        }
        Echo {
            truth: first,
            sub_ray_hits: returns.len(),
            sub_rays: footprint.samples,
        }
    }

    /// Truth of one echo from its sub-ray returns.
    fn echo_truth<'a>(
        &self,
        world: &World,
        echo: impl Iterator<Item = &'a SubReturn> + Clone,
    ) -> ShotTruth {
        let (power, count) = echo
            .clone()
            .fold((0.0, 0usize), |(p, n), h| (p + h.power, n + 1));
        let mut range = 0.0;
        let mut point = Vec3::zeros();
        let mut per_obstacle: Vec<(usize, f64, f64)> = Vec::new(); // (obstacle, power, weight)
        for h in echo {
            // Zero-power hits (black targets, grazing) still locate the echo if all are zero.
            let wgt = if power > 0.0 {
                h.power / power
            } else {
                1.0 / count as f64
            };
            range += wgt * h.range_m;
            point += h.point * wgt;
            let w = h.weight;
            match per_obstacle.iter_mut().find(|e| e.0 == h.obstacle) {
                Some(e) => {
                    e.1 += h.power;
                    e.2 += w;
                }
                None => per_obstacle.push((h.obstacle, h.power, w)),
            }
        }
        let (obstacle, _, coverage) = per_obstacle
            .iter()
            .copied()
            .max_by(|a, b| a.1.total_cmp(&b.1).then(a.2.total_cmp(&b.2)))
            .unwrap_or((usize::MAX, 0.0, 0.0));
        let return_power = power / self.threshold;
        ShotTruth {
            range_m: range,
            hit_point: point,
            obstacle,
            obstacle_name: world.obstacle_name(obstacle).unwrap_or("").to_string(),
            coverage,
            return_power,
            detected: return_power >= 1.0,
        }
    }
}
