//! Detection: footprint hits become return power, echoes grouped in range gates,
//! each echo a pulse (stretched by its range spread) with a peak SNR and a P_d,
//! timed by a leading-edge (constant-fraction) discriminator.
//!
//! Everything here works on fixed arrays: a shot allocates nothing until its truth
//! is built, and that only clones the obstacle's shared name.

use super::{
    Beam, CFD_FRACTION, Detection, Echo, EchoGroup, EchoGroups, Footprint, MIN_POWER_RANGE_M,
    ShotTruth,
};
use crate::scene::Vec3;
use crate::world::World;

/// 2·√(2·ln 2): FWHM of a Gaussian over its standard deviation.
const FWHM_PER_SIGMA: f64 = 2.354_820_045_030_949;
/// Distinct obstacles tracked within one echo (further ones still add power).
const MAX_SURFACES: usize = 4;

/// Location weight added to every hit's power, so that an echo of zero power
/// (black or grazing targets) is located by its plain mean: far below any real
/// power (≥ 1e-12 of the reference for anything a receiver could see), far above
/// underflow even squared with millimetre offsets.
const TINY: f64 = 1e-200;

/// Power moments of the hits of one surface (or a whole echo), ranges relative to
/// the echo's nearest hit so that the variance keeps its digits.
#[derive(Debug, Clone, Copy)]
struct Moments {
    obstacle: usize,
    /// Σ x (energy relative to the reference echo).
    energy: f64,
    /// Σ l, Σ l·d, Σ l·d² and Σ l·point with l = x + TINY, d = range − nearest range.
    sum: f64,
    first: f64,
    second: f64,
    point: Vec3,
    /// Σ footprint weight.
    weight: f64,
    /// Nearest and farthest d.
    near: f64,
    far: f64,
    /// Hits summed.
    count: u32,
}

impl Moments {
    fn new(obstacle: usize) -> Self {
        Moments {
            obstacle,
            energy: 0.0,
            sum: 0.0,
            first: 0.0,
            second: 0.0,
            point: Vec3::zeros(),
            weight: 0.0,
            near: f64::INFINITY,
            far: f64::NEG_INFINITY,
            count: 0,
        }
    }

    #[inline]
    fn add(&mut self, x: f64, d: f64, point: &Vec3, weight: f64) {
        let l = x + TINY;
        self.energy += x;
        self.sum += l;
        self.first += l * d;
        self.second += l * d * d;
        self.point += point * l;
        self.weight += weight;
        self.near = self.near.min(d);
        self.far = self.far.max(d);
        self.count += 1;
    }

    fn merge(&mut self, o: &Moments) {
        self.energy += o.energy;
        self.sum += o.sum;
        self.first += o.first;
        self.second += o.second;
        self.point += o.point;
        self.weight += o.weight;
        self.near = self.near.min(o.near);
        self.far = self.far.max(o.far);
        self.count += o.count;
    }

    /// (mean d, variance of d, mean point), power-weighted.
    fn stats(&self) -> (f64, f64, Vec3) {
        let n = if self.sum > 0.0 { self.sum } else { 1.0 };
        let mean = self.first / n;
        (
            mean,
            (self.second / n - mean * mean).max(0.0),
            self.point / n,
        )
    }
}

impl Beam {
    /// Groups the footprint's hits into echoes and detects them without a random
    /// draw: the truth is the first echo at least as likely seen as not (P_d ≥ ½;
    /// over the threshold for [`Detection::Threshold`]), else the nearest echo.
    pub fn detect(&self, world: &World, footprint: &Footprint) -> Echo {
        let groups = self.echo_groups(world, footprint);
        let echoes = groups.as_slice();
        let seen = echoes.iter().position(|g| g.p_detect >= 0.5);
        let shown = seen.or((!echoes.is_empty()).then_some(0));
        Echo {
            truth: shown.map(|k| self.truth_of(world, &echoes[k], seen == Some(k))),
            sub_ray_hits: footprint.hits.len(),
            sub_rays: footprint.samples,
            groups,
        }
    }

    /// The echoes of a footprint, nearest first: an echo is every remaining hit
    /// within `range_gate_m` of the nearest remaining one (what a sort by range would
    /// group, found without sorting or allocating). One pass finds the nearest hit;
    /// then one pass per echo both sums it and finds the next echo's nearest hit.
    pub fn echo_groups(&self, world: &World, footprint: &Footprint) -> EchoGroups {
        let hits = &footprint.hits;
        let gate = self.params.range_gate_m;
        let inv_reference = 1.0 / self.threshold;
        // The same comparison as a sort-and-cut grouping (`r - r0 <= gate` joins).
        let beyond = |r: f64, r0: Option<f64>| r0.is_none_or(|r0| r - r0 > gate);
        let mut groups = EchoGroups::default();
        // Nearest range of the previous echo: hits beyond its gate are still unclaimed.
        let mut previous: Option<f64> = None;
        let mut next = hits.iter().map(|h| h.range_m).min_by(f64::total_cmp);
        // The last obstacle seen and its reflectivity: neighbouring sub-rays mostly agree.
        let mut last = (usize::MAX, 0.0);
        while let Some(r0) = next {
            let mut surfaces = [Moments::new(usize::MAX); MAX_SURFACES];
            // Hits of obstacles beyond the tracked ones still add to the echo.
            let mut others = Moments::new(usize::MAX);
            let mut n_surfaces = 0;
            // The surface being summed stays in registers until the obstacle changes.
            let mut current = Moments::new(usize::MAX);
            let mut flush = |m: &Moments| {
                if m.count == 0 {
                    return;
                }
                match surfaces[..n_surfaces]
                    .iter_mut()
                    .find(|s| s.obstacle == m.obstacle)
                {
                    Some(s) => s.merge(m),
                    None if n_surfaces < MAX_SURFACES => {
                        surfaces[n_surfaces] = *m;
                        n_surfaces += 1;
                    }
                    None => others.merge(m),
                }
            };
            next = None;
            for h in hits {
                let r = h.range_m;
                if !beyond(r, previous) {
                    continue;
                }
                if beyond(r, Some(r0)) {
                    if next.is_none_or(|n: f64| r.total_cmp(&n).is_lt()) {
                        next = Some(r);
                    }
                    continue;
                }
                if h.obstacle != last.0 {
                    last = (
                        h.obstacle,
                        world.obstacle_reflectivity(h.obstacle).unwrap_or(0.0),
                    );
                }
                if h.obstacle != current.obstacle {
                    flush(&current);
                    current = Moments::new(h.obstacle);
                }
                let rp = r.max(MIN_POWER_RANGE_M);
                // `max` maps a NaN (a degenerate normal) to zero power.
                let x = (h.weight * last.1 * h.cos_incidence * inv_reference / (rp * rp)).max(0.0);
                current.add(x, r - r0, &h.point, h.weight);
            }
            flush(&current);
            let surfaces = &surfaces[..n_surfaces];
            let mut total = others;
            for s in surfaces {
                total.merge(s);
            }
            let group = match self.params.detection {
                Detection::Probabilistic => self.pulse_echo(r0, &total, surfaces),
                Detection::Threshold => self.step_echo(r0, &total, surfaces),
            };
            if !groups.push(group) {
                break;
            }
            previous = Some(r0);
        }
        groups
    }

    /// The echo as a pulse: the hits' pulses (Gaussian, FWHM = the gate, c·τ/2) summed.
    /// By moments, the sum is a pulse of the same energy whose variance adds the
    /// range spread's: σ² = σ_p² + s², so its peak falls by σ_p/σ. The discriminator
    /// fires where the rising edge reaches `CFD_FRACTION` of the peak: on the nearest
    /// surface whose own pulse reaches that level, else on the strongest.
    fn pulse_echo(&self, r0: f64, total: &Moments, surfaces: &[Moments]) -> EchoGroup {
        let sigma_p = self.params.range_gate_m / FWHM_PER_SIGMA;
        let (_, var, _) = total.stats();
        let peak_of = |energy: f64, var: f64| {
            let sigma = (sigma_p * sigma_p + var).sqrt();
            if sigma > 0.0 {
                energy * sigma_p / sigma
            } else {
                energy
            }
        };
        let peak = peak_of(total.energy, var);
        // Half-width of the rising edge at the CFD level for a pulse of σ: the
        // nominal pulse's part is calibrated out (walk correction), the stretch's stays.
        let edge = (-2.0 * CFD_FRACTION.ln()).sqrt();
        let timed = |s: &Moments| {
            let (mean, var, _) = s.stats();
            let stretch = (sigma_p * sigma_p + var).sqrt() - sigma_p;
            // On the surface's own hits: a leading edge never lands between surfaces.
            // `max`/`min`, not `clamp`: a surface of NaN ranges has near > far.
            (mean - edge * stretch).max(s.near).min(s.far)
        };
        let strongest = surfaces.iter().max_by(|a, b| {
            a.energy
                .total_cmp(&b.energy)
                .then(b.near.total_cmp(&a.near))
        });
        let chosen = surfaces
            .iter()
            .filter(|s| peak_of(s.energy, s.stats().1) >= CFD_FRACTION * peak && s.energy > 0.0)
            .min_by(|a, b| timed(a).total_cmp(&timed(b)))
            .or(strongest);
        let snr = self.receiver.reference_snr * peak;
        let p_detect = self.receiver.p_detect(snr);
        match chosen {
            Some(s) => EchoGroup {
                range_m: r0 + timed(s),
                hit_point: s.stats().2,
                obstacle: s.obstacle,
                coverage: s.weight,
                return_power: total.energy,
                spread_m: var.sqrt(),
                snr,
                p_detect,
            },
            // More surfaces than tracked and none of them kept: time the whole echo.
            None => self.whole_echo(r0, total, snr, p_detect),
        }
    }

    /// The old deterministic step: power-weighted mean range, detected iff the
    /// echo's power reaches the reference's; the obstacle with most power names it.
    fn step_echo(&self, r0: f64, total: &Moments, surfaces: &[Moments]) -> EchoGroup {
        let snr = self.receiver.reference_snr * total.energy;
        let p_detect = if total.energy >= 1.0 { 1.0 } else { 0.0 };
        let mut g = self.whole_echo(r0, total, snr, p_detect);
        if let Some(s) = surfaces.iter().max_by(|a, b| {
            a.energy
                .total_cmp(&b.energy)
                .then(a.weight.total_cmp(&b.weight))
        }) {
            g.obstacle = s.obstacle;
            g.coverage = s.weight;
        }
        g
    }

    fn whole_echo(&self, r0: f64, total: &Moments, snr: f64, p_detect: f64) -> EchoGroup {
        let (mean, var, point) = total.stats();
        EchoGroup {
            range_m: r0 + mean,
            hit_point: point,
            obstacle: usize::MAX,
            coverage: 0.0,
            return_power: total.energy,
            spread_m: var.sqrt(),
            snr,
            p_detect,
        }
    }

    /// The truth of one echo, named from the world's shared name table.
    pub(super) fn truth_of(&self, world: &World, g: &EchoGroup, detected: bool) -> ShotTruth {
        ShotTruth {
            range_m: g.range_m,
            hit_point: g.hit_point,
            obstacle: g.obstacle,
            obstacle_name: world
                .obstacle_name_shared(g.obstacle)
                .unwrap_or_else(|| "".into()),
            coverage: g.coverage,
            return_power: g.return_power,
            snr: g.snr,
            p_detect: g.p_detect,
            detected,
        }
    }
}
