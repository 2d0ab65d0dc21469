//! Detection: footprint hits become return power, echoes grouped in range gates,
//! each echo a pulse (stretched by its range spread) with a peak SNR and a P_d,
//! timed by a leading-edge (constant-fraction) discriminator.
//!
//! Everything here works on fixed arrays: a shot allocates nothing until its truth
//! is built, and that only clones the obstacle's shared name.
//!
//! Speed: almost every footprint is one echo (all its hits within one gate), and
//! most are one obstacle's. A survey pass over the ranges and obstacles says so;
//! such a footprint is then summed in one pass against the first hit's range (four
//! lanes, hit k in lane k mod 4, no run bookkeeping), several obstacles in one gate
//! by runs of one obstacle. Only a footprint spanning more than a gate (or with a
//! NaN range) runs the general grouping, one pass per echo. A coarse footprint of
//! one surface (no refined cell, every sub-ray on one obstacle within one gate)
//! never becomes a `Footprint` at all: `Beam::lone_lanes` sums it from the cast's
//! lanes in the same order, so `cast` and `detect(footprint)` agree bit for bit.
//! All paths give the same moments up to rounding: the statistics do not depend on
//! the range they are taken against. `bench/tests/beam_detect_reference.rs` holds
//! the plain multi-pass detector as the reference they are checked against.

use super::geometry::BeamFrame;
use super::{
    Beam, CFD_FRACTION, Detection, Echo, EchoGroup, EchoGroups, Footprint, FootprintHit,
    MIN_POWER_RANGE_M, ShotTruth,
};
use crate::scene::Vec3;
use crate::world::World;
use crate::world::query::{Bundle, HitSpan, LANES, PlaneHit, SubHits};

mod lanes;
mod plane;

use lanes::{LaneSums, QuadHits};
pub(super) use plane::PlaneSamples;
use plane::PlaneShot;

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
/// a base range within the echo (its first or its nearest hit) so that the
/// variance keeps its digits.
#[derive(Debug, Clone, Copy)]
struct Moments {
    obstacle: usize,
    /// Σ x (energy relative to the reference echo). Σ l = energy + count·TINY
    /// (a sum of non-negative terms, reassociated: equal up to rounding).
    energy: f64,
    /// Σ l·d, Σ l·d² and Σ l·point with l = x + TINY, d = range − base range.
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

/// Mean d, variance of d and mean point of a set of moments, power-weighted.
#[derive(Debug, Clone, Copy)]
struct Stats {
    mean: f64,
    var: f64,
    point: Vec3,
}

impl Moments {
    fn new(obstacle: usize) -> Self {
        Moments {
            obstacle,
            energy: 0.0,
            first: 0.0,
            second: 0.0,
            point: Vec3::zeros(),
            weight: 0.0,
            near: f64::INFINITY,
            far: f64::NEG_INFINITY,
            count: 0,
        }
    }

    #[inline(always)]
    fn add(&mut self, x: f64, d: f64, point: &Vec3, weight: f64) {
        let l = x + TINY;
        let ld = l * d;
        self.energy += x;
        self.first += ld;
        self.second += ld * d;
        self.point += point * l;
        self.weight += weight;
        // Plain comparisons (one instruction each): a NaN d is skipped, exactly as
        // `f64::min`/`max` would, and `near` is never NaN itself.
        self.near = if d < self.near { d } else { self.near };
        self.far = if d > self.far { d } else { self.far };
        self.count += 1;
    }

    fn merge(&mut self, o: &Moments) {
        self.energy += o.energy;
        self.first += o.first;
        self.second += o.second;
        self.point += o.point;
        self.weight += o.weight;
        self.near = self.near.min(o.near);
        self.far = self.far.max(o.far);
        self.count += o.count;
    }

    /// Σ l.
    fn sum(&self) -> f64 {
        self.energy + self.count as f64 * TINY
    }

    fn stats(&self) -> Stats {
        let sum = self.sum();
        let inv = if sum > 0.0 { 1.0 / sum } else { 1.0 };
        let mean = self.first * inv;
        Stats {
            mean,
            var: (self.second * inv - mean * mean).max(0.0),
            point: self.point * inv,
        }
    }

    /// Whether the sums are numbers (a NaN or infinite range or weight is not).
    fn finite(&self) -> bool {
        (self.energy + self.first + self.second).is_finite()
    }
}

/// The surfaces of one echo: the first `MAX_SURFACES` obstacles met, in order,
/// and the rest lumped together.
struct Surfaces {
    list: [Moments; MAX_SURFACES],
    len: usize,
    others: Moments,
}

impl Surfaces {
    fn new() -> Self {
        Surfaces {
            list: [Moments::new(usize::MAX); MAX_SURFACES],
            len: 0,
            others: Moments::new(usize::MAX),
        }
    }

    /// Adds one run of hits of one obstacle. By value: the run being summed never
    /// has its address taken, so its sums stay in registers through the hot loop.
    fn flush(&mut self, m: Moments) {
        if m.count == 0 {
            return;
        }
        match self.list[..self.len]
            .iter_mut()
            .find(|s| s.obstacle == m.obstacle)
        {
            Some(s) => s.merge(&m),
            None if self.len < MAX_SURFACES => {
                self.list[self.len] = m;
                self.len += 1;
            }
            None => self.others.merge(&m),
        }
    }

    fn as_slice(&self) -> &[Moments] {
        &self.list[..self.len]
    }

    /// The whole echo's moments.
    fn total(&self) -> Moments {
        let mut total = self.others;
        for s in self.as_slice() {
            total.merge(s);
        }
        total
    }
}

/// Return power of one hit relative to the reference echo, w·ρ·|cos i|/R².
#[inline(always)]
fn power(h: &FootprintHit, rho: f64, inv_reference: f64) -> f64 {
    power_of(h.weight, h.cos_incidence, h.range_m, rho, inv_reference)
}

/// [`power`] of a sample of footprint weight `weight` meeting a surface of
/// reflectivity `rho` at range `range_m` with |cos i| `cos_incidence`.
#[inline(always)]
fn power_of(weight: f64, cos_incidence: f64, range_m: f64, rho: f64, inv_reference: f64) -> f64 {
    // Ranges below MIN_POWER_RANGE_M count as it; a NaN range counts as it too
    // (what `f64::max` does), and a NaN power (a degenerate normal) as zero.
    let rp = if range_m > MIN_POWER_RANGE_M {
        range_m
    } else {
        MIN_POWER_RANGE_M
    };
    let x = weight * rho * cos_incidence * inv_reference / (rp * rp);
    if x > 0.0 { x } else { 0.0 }
}

/// What one pass over a footprint's ranges and obstacles tells.
struct Survey {
    /// The first hit's range (the moments' base of a one-gate echo).
    base: f64,
    /// Nearest and farthest range, NaNs skipped.
    lo: f64,
    hi: f64,
    /// Whether some range is NaN.
    nan: bool,
    /// Whether every hit is of the first hit's obstacle.
    one_obstacle: bool,
}

impl Survey {
    /// `None` for no hits.
    fn of(hits: &[FootprintHit]) -> Option<Survey> {
        let first = hits.first()?;
        let (mut lo, mut hi) = (first.range_m, first.range_m);
        let (mut nan, mut one_obstacle) = (false, true);
        for h in hits {
            let r = h.range_m;
            // Plain comparisons (`minsd`/`maxsd`): a NaN is skipped.
            lo = if r < lo { r } else { lo };
            hi = if r > hi { r } else { hi };
            nan |= r.is_nan();
            one_obstacle &= h.obstacle == first.obstacle;
        }
        Some(Survey {
            base: first.range_m,
            lo,
            hi,
            nan,
            one_obstacle,
        })
    }
}

/// Whether range `r` lies beyond the gate that starts at `r0` (false for a NaN:
/// the same comparison as a sort-and-cut grouping, `r − r0 ≤ gate` joins).
#[inline(always)]
fn beyond_gate(r: f64, r0: f64, gate: f64) -> bool {
    r - r0 > gate
}

impl Beam {
    /// Groups the footprint's hits into echoes and detects them without a random
    /// draw: the truth is the first echo at least as likely seen as not (P_d ≥ ½;
    /// over the threshold for [`Detection::Threshold`]), else the nearest echo.
    pub fn detect(&self, world: &World, footprint: &Footprint) -> Echo {
        let mut groups = EchoGroups::default();
        self.echo_groups_into(world, footprint, &mut groups);
        self.echo_of_groups(world, groups, footprint.hits.len(), footprint.samples)
    }

    /// The [`Echo`] of a footprint's echoes `groups` (see [`Beam::detect`]).
    pub(super) fn echo_of_groups(
        &self,
        world: &World,
        groups: EchoGroups,
        sub_ray_hits: usize,
        sub_rays: usize,
    ) -> Echo {
        let echoes = groups.as_slice();
        let seen = echoes.iter().position(|g| g.p_detect >= 0.5);
        let shown = seen.or((!echoes.is_empty()).then_some(0));
        let truth = shown.map(|k| self.truth_of(world, &echoes[k], seen == Some(k)));
        Echo {
            truth,
            sub_ray_hits,
            sub_rays,
            groups,
        }
    }

    /// The echoes of a footprint, nearest first: an echo is every remaining hit
    /// within `range_gate_m` of the nearest remaining one (what a sort by range would
    /// group, found without sorting or allocating). A footprint whose hits all lie
    /// within one gate is summed in one pass; others take one pass per echo.
    pub fn echo_groups(&self, world: &World, footprint: &Footprint) -> EchoGroups {
        let mut groups = EchoGroups::default();
        self.echo_groups_into(world, footprint, &mut groups);
        groups
    }

    /// [`Beam::echo_groups`] into an empty `groups`.
    pub(super) fn echo_groups_into(
        &self,
        world: &World,
        footprint: &Footprint,
        groups: &mut EchoGroups,
    ) {
        let hits = &footprint.hits;
        let Some(survey) = Survey::of(hits) else {
            return;
        };
        // Every hit in one echo (negated: an infinite span, inf − inf, is not).
        if !survey.nan && survey.hi - survey.lo <= self.params.range_gate_m {
            let base = survey.base;
            if survey.one_obstacle {
                // Terrain, a wall: the whole footprint is one surface's echo.
                let m = self.lone_sums(world, hits, &survey);
                if m.finite() {
                    groups.push(self.lone_echo(base, &m));
                    return;
                }
            } else {
                // Sum each run of hits of one obstacle, against the first hit's range.
                let mut surfaces = Surfaces::new();
                let mut rest = &hits[..];
                while !rest.is_empty() {
                    let run = self.run_sums(world, rest, base);
                    rest = rest.get(run.count as usize..).unwrap_or_default();
                    surfaces.flush(run);
                }
                if surfaces.total().finite() {
                    groups.push(self.echo_of(base, &surfaces));
                    return;
                }
            }
        }
        // The nearest range starts the first echo: with no NaN the survey's minimum
        // is it, else the same `total_cmp` order as a sort would use.
        let nearest = if survey.nan {
            hits.iter().map(|h| h.range_m).min_by(f64::total_cmp)
        } else {
            Some(survey.lo)
        };
        self.gated_echoes(world, hits, nearest, groups)
    }

    /// The sums of a footprint that is one obstacle's hits within one gate, against
    /// the first hit's range: no run boundaries, and the nearest and farthest hit
    /// (the same subtraction of the same extremes) and the count known beforehand.
    fn lone_sums(&self, world: &World, hits: &[FootprintHit], survey: &Survey) -> Moments {
        let obstacle = hits.first().map_or(usize::MAX, |h| h.obstacle);
        let rho = world.obstacle_reflectivity(obstacle).unwrap_or(0.0);
        let inv_reference = 1.0 / self.threshold;
        let base = survey.base;
        // Hit k goes to lane k mod 4: the order in which `lone_lanes` sums a bundle
        // whose every sub-ray hit, so that both give the same bits.
        let mut sums = LaneSums::default();
        for (k, h) in hits.iter().enumerate() {
            let point = [h.point.x, h.point.y, h.point.z];
            sums.add(
                k % LANES,
                power(h, rho, inv_reference),
                h.range_m - base,
                point,
                h.weight,
            );
        }
        sums.moments(obstacle, survey.lo - base, survey.hi - base, hits.len())
    }

    /// The echo of a coarse footprint straight from the cast's lanes, when every
    /// sub-ray hit one obstacle within one gate (terrain, a wall: most shots); `None`
    /// otherwise, and the caller builds the footprint and runs [`Beam::echo_groups`].
    ///
    /// It is the same echo, bit for bit, as that of the footprint built from these
    /// lanes: the same terms (ranges, powers, points `o + d·t` in f32 as the footprint
    /// stores them) summed in the same order as [`Beam::lone_sums`]. What it saves is
    /// the footprint itself: no hit records written and read back, no survey of them.
    pub(super) fn lone_lanes(
        &self,
        world: &World,
        bundle: &Bundle,
        hits: &SubHits,
        span: &HitSpan,
        weight: &[f64],
    ) -> Option<EchoGroup> {
        let n = bundle.len();
        let first = span.first;
        if first == SubHits::MISS || !span.one_obstacle {
            return None;
        }
        let base = f64::from(*hits.tois().first()?);
        let (lo, hi) = (f64::from(span.near), f64::from(span.far));
        // A NaN range, or a span over the gate (or infinite): the general grouping decides.
        let extent = hi - lo;
        if span.nan || !extent.is_finite() || extent > self.params.range_gate_m {
            return None;
        }
        let obstacle = first as usize;
        let rho = world.obstacle_reflectivity(obstacle).unwrap_or(0.0);
        let inv_reference = 1.0 / self.threshold;
        let (ptoi, pcos, _) = hits.padded();
        let whole = n / LANES;
        let mut sums = LaneSums::default();
        // Whole quads as one: four sums per register (see `lanes`).
        let (toi, cos, weight) = (
            ptoi.as_chunks::<LANES>().0,
            pcos.as_chunks::<LANES>().0,
            weight.as_chunks::<LANES>().0,
        );
        let quads = bundle.quads();
        sums.add_quads(&QuadHits {
            quads: quads.get(..whole)?,
            toi: toi.get(..whole)?,
            cos: cos.get(..whole)?,
            weight: weight.get(..whole)?,
            rho,
            inv_reference,
            base,
        });
        // The last, partial quad lane by lane: its padding lanes add nothing.
        if let (Some(quad), Some(t), Some(c), Some(w)) = (
            quads.get(whole),
            toi.get(whole),
            cos.get(whole),
            weight.get(whole),
        ) {
            let p = quad
                .points_at(glam::Vec4::from_array(*t))
                .map(|v| v.to_array().map(f64::from));
            for j in 0..n - whole * LANES {
                let r = f64::from(t[j]);
                let x = power_of(w[j], f64::from(c[j]), r, rho, inv_reference);
                sums.add(j, x, r - base, [p[0][j], p[1][j], p[2][j]], w[j]);
            }
        }
        let m = sums.moments(obstacle, lo - base, hi - base, n);
        m.finite().then(|| self.lone_echo(base, &m))
    }

    /// The echo of a coarse footprint that lies wholly inside one triangle (`hit`),
    /// for a shot of `frame`: the samples integrated on its plane
    /// (`detect/plane.rs`), no lanes cast. `None` if its sums are not numbers (the
    /// caller then writes the lanes and detects them as any other footprint).
    pub(super) fn plane_echo(
        &self,
        world: &World,
        hit: &PlaneHit,
        frame: &BeamFrame,
    ) -> Option<EchoGroup> {
        let (origin, d) = (&frame.o, frame.d);
        let n = &hit.normal;
        let rho = world.obstacle_reflectivity(hit.obstacle).unwrap_or(0.0);
        let mut shot = PlaneShot {
            num: n.dot(&(hit.point - origin)),
            den: n.dot(&d),
            n_ra: n.dot(&frame.ra),
            n_rb: n.dot(&frame.rb),
            n_ta: n.dot(&frame.ta),
            n_tb: n.dot(&frame.tb),
            rho_per_reference: rho * (1.0 / self.threshold),
            base: 0.0,
        };
        shot.base = shot.time_of_first(&self.plane_samples);
        let m =
            shot.sums(&self.plane_samples)
                .moments(hit.obstacle, self.plane_samples.len(), frame);
        (m.finite() && shot.base.is_finite()).then(|| self.lone_echo(shot.base, &m))
    }

    /// The moments of the leading run of `hits` of one obstacle (at least one hit),
    /// against `base`: the reflectivity looked up once, the sums in registers.
    #[inline(always)]
    fn run_sums(&self, world: &World, hits: &[FootprintHit], base: f64) -> Moments {
        let obstacle = hits.first().map_or(usize::MAX, |h| h.obstacle);
        let rho = world.obstacle_reflectivity(obstacle).unwrap_or(0.0);
        let inv_reference = 1.0 / self.threshold;
        let mut run = Moments::new(obstacle);
        for h in hits.iter().take_while(|h| h.obstacle == obstacle) {
            run.add(
                power(h, rho, inv_reference),
                h.range_m - base,
                &h.point,
                h.weight,
            );
        }
        run
    }

    /// The general grouping, from the `nearest` range: one pass per echo both sums
    /// it and finds the next echo's nearest hit.
    fn gated_echoes(
        &self,
        world: &World,
        hits: &[FootprintHit],
        nearest: Option<f64>,
        groups: &mut EchoGroups,
    ) {
        let gate = self.params.range_gate_m;
        let inv_reference = 1.0 / self.threshold;
        // Nearest range of the previous echo: hits beyond its gate are still unclaimed.
        let mut previous: Option<f64> = None;
        let mut next = nearest;
        // The last obstacle seen and its reflectivity: neighbouring sub-rays mostly agree.
        let (mut last, mut rho) = (usize::MAX, 0.0);
        while let Some(r0) = next {
            let mut surfaces = Surfaces::new();
            let mut current = Moments::new(usize::MAX);
            // The same comparisons as a sort-and-cut grouping (`r - r0 <= gate` joins).
            let claimed = previous.unwrap_or(f64::NAN);
            // The next echo's nearest range: a hit beyond the gate is never NaN, so
            // a plain `<` finds the same minimum as `total_cmp` would.
            let (mut beyond, mut any_beyond) = (f64::INFINITY, false);
            for h in hits {
                let r = h.range_m;
                if previous.is_some() && !beyond_gate(r, claimed, gate) {
                    continue;
                }
                if beyond_gate(r, r0, gate) {
                    beyond = if r < beyond { r } else { beyond };
                    any_beyond = true;
                    continue;
                }
                if h.obstacle != last {
                    last = h.obstacle;
                    rho = world.obstacle_reflectivity(last).unwrap_or(0.0);
                }
                if h.obstacle != current.obstacle {
                    surfaces.flush(current);
                    current = Moments::new(h.obstacle);
                }
                current.add(power(h, rho, inv_reference), r - r0, &h.point, h.weight);
            }
            surfaces.flush(current);
            if !groups.push(self.echo_of(r0, &surfaces)) {
                break;
            }
            previous = Some(r0);
            next = any_beyond.then_some(beyond);
        }
    }

    /// The echo of one surface alone: what [`Beam::echo_of`] gives for it, without
    /// the bookkeeping of several.
    fn lone_echo(&self, base: f64, m: &Moments) -> EchoGroup {
        let surfaces = std::slice::from_ref(m);
        match self.params.detection {
            Detection::Probabilistic => self.pulse_echo(base, m, surfaces),
            Detection::Threshold => self.step_echo(base, m, surfaces),
        }
    }

    /// The echo of these surfaces, their moments taken against `base`.
    fn echo_of(&self, base: f64, surfaces: &Surfaces) -> EchoGroup {
        let list = surfaces.as_slice();
        // One tracked surface and nothing else (the common case): it is the echo.
        let total = match (list, surfaces.others.count) {
            ([only], 0) => *only,
            _ => surfaces.total(),
        };
        match self.params.detection {
            Detection::Probabilistic => self.pulse_echo(base, &total, list),
            Detection::Threshold => self.step_echo(base, &total, list),
        }
    }

    /// The echo as a pulse: the hits' pulses (Gaussian, FWHM = the gate, c·τ/2) summed.
    /// By moments, the sum is a pulse of the same energy whose variance adds the
    /// range spread's: σ² = σ_p² + s², so its peak falls by σ_p/σ. The discriminator
    /// fires where the rising edge reaches `CFD_FRACTION` of the peak: on the nearest
    /// surface whose own pulse reaches that level, else on the strongest.
    fn pulse_echo(&self, base: f64, total: &Moments, surfaces: &[Moments]) -> EchoGroup {
        // A product, not a quotient: the division would sit on the echo's serial chain.
        let sigma_p = self.params.range_gate_m * (1.0 / FWHM_PER_SIGMA);
        let sp2 = sigma_p * sigma_p;
        let whole = total.stats();
        let peak_of = |energy: f64, var: f64| {
            let sigma = (sp2 + var).sqrt();
            if sigma > 0.0 {
                energy * sigma_p / sigma
            } else {
                energy
            }
        };
        let peak = peak_of(total.energy, whole.var);
        // Half-width of the rising edge at the CFD level for a pulse of σ: the
        // nominal pulse's part is calibrated out (walk correction), the stretch's stays.
        let edge = (-2.0 * CFD_FRACTION.ln()).sqrt();
        let snr = self.receiver.reference_snr * peak;
        let p_detect = self.receiver.p_detect(snr);
        // One surface alone is the whole echo: it is the one timed (it reaches the
        // discriminator's level, or is the strongest), from the echo's statistics.
        let alone = surfaces.len() == 1 && surfaces[0].count == total.count;
        if alone {
            let stretch = (sp2 + whole.var).sqrt() - sigma_p;
            return EchoGroup {
                range_m: base + (whole.mean - edge * stretch).max(total.near).min(total.far),
                hit_point: whole.point,
                obstacle: total.obstacle,
                coverage: total.weight,
                return_power: total.energy,
                spread_m: whole.var.sqrt(),
                snr,
                p_detect,
            };
        }
        // Each surface's statistics and leading edge, computed once.
        let mut stats = [whole; MAX_SURFACES];
        let mut timed = [0.0; MAX_SURFACES];
        for ((s, st), t) in surfaces.iter().zip(&mut stats).zip(&mut timed) {
            *st = s.stats();
            let stretch = (sp2 + st.var).sqrt() - sigma_p;
            // On the surface's own hits: a leading edge never lands between surfaces.
            // (`max`/`min`, not `clamp`: a surface of NaN ranges has near > far.)
            *t = (st.mean - edge * stretch).max(s.near).min(s.far);
        }
        let strongest = (0..surfaces.len()).max_by(|&a, &b| {
            let (a, b) = (&surfaces[a], &surfaces[b]);
            a.energy
                .total_cmp(&b.energy)
                .then(b.near.total_cmp(&a.near))
        });
        let chosen = (0..surfaces.len())
            .filter(|&k| {
                let s = &surfaces[k];
                let own = if alone {
                    peak
                } else {
                    peak_of(s.energy, stats[k].var)
                };
                own >= CFD_FRACTION * peak && s.energy > 0.0
            })
            .min_by(|&a, &b| timed[a].total_cmp(&timed[b]))
            .or(strongest);
        match chosen {
            Some(k) => EchoGroup {
                range_m: base + timed[k],
                hit_point: stats[k].point,
                obstacle: surfaces[k].obstacle,
                coverage: surfaces[k].weight,
                return_power: total.energy,
                spread_m: whole.var.sqrt(),
                snr,
                p_detect,
            },
            // More surfaces than tracked and none of them kept: time the whole echo.
            None => Self::whole_echo(base, total, &whole, snr, p_detect),
        }
    }

    /// The old deterministic step: power-weighted mean range, detected iff the
    /// echo's power reaches the reference's; the obstacle with most power names it.
    fn step_echo(&self, base: f64, total: &Moments, surfaces: &[Moments]) -> EchoGroup {
        let snr = self.receiver.reference_snr * total.energy;
        let p_detect = if total.energy >= 1.0 { 1.0 } else { 0.0 };
        let mut g = Self::whole_echo(base, total, &total.stats(), snr, p_detect);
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

    fn whole_echo(base: f64, total: &Moments, st: &Stats, snr: f64, p_detect: f64) -> EchoGroup {
        EchoGroup {
            range_m: base + st.mean,
            hit_point: st.point,
            obstacle: usize::MAX,
            coverage: 0.0,
            return_power: total.energy,
            spread_m: st.var.sqrt(),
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
