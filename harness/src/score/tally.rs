//! What the passes accumulate: the running minima (clearance, safety-zone
//! time), each tick's best exact value, bound and tau, the first contact, and
//! the query counts. Every update is a strict comparison, so the passes must
//! keep their order for ties to fall as they always have.

use skybench::scene::Vec3;
use skybench::world::query::Separation;

use super::ContactSource;

/// Running minimum over exact evaluations, lexicographic on (value, tick, obstacle).
#[derive(Debug, Clone, Copy)]
pub(super) struct Min {
    /// The minimised value (clearance, or clearance / speed).
    pub value: f64,
    pub tick: usize,
    pub obstacle: usize,
    /// Clearance at that tick, metres.
    pub dist: f64,
    pub points: Option<(Vec3, Vec3)>,
}

/// The best exact value of a tick so far.
#[derive(Debug, Clone, Copy)]
pub(super) struct TickBest {
    pub dist: f64,
    pub obstacle: usize,
    pub points: Option<(Vec3, Vec3)>,
}

/// The earliest contact so far, lexicographic on (time, obstacle).
#[derive(Debug, Clone, Copy)]
pub(super) struct Contact {
    pub t_s: f64,
    pub obstacle: usize,
    /// The tick it lies in (a sweep's contact lies in `tick → tick + 1`).
    pub tick: usize,
    pub source: ContactSource,
}

/// Everything the passes find, kept in one place.
#[derive(Debug)]
pub(super) struct Tally {
    /// Minimum clearance (an upper bound while passes run, exact at the end).
    pub min_c: Option<Min>,
    /// Minimum safety-zone time, likewise.
    pub min_t: Option<Min>,
    pub best: Vec<Option<TickBest>>,
    /// Smallest lower bound of a tick over the obstacles not queried there.
    pub tick_bound: Vec<f64>,
    /// Smallest tau over the movers closing at each tick.
    pub tick_tau: Vec<Option<f64>>,
    pub contact: Option<Contact>,
    pub exact_queries: u64,
    pub sweep_casts: u64,
}

fn better(a: &Option<Min>, value: f64, tick: usize, obstacle: usize) -> bool {
    match a {
        None => true,
        Some(m) => (value, tick, obstacle) < (m.value, m.tick, m.obstacle),
    }
}

impl Tally {
    /// An empty tally for `n` ticks.
    pub fn new(n: usize) -> Self {
        Self {
            min_c: None,
            min_t: None,
            best: vec![None; n],
            tick_bound: vec![f64::INFINITY; n],
            tick_tau: vec![None; n],
            contact: None,
            exact_queries: 0,
            sweep_casts: 0,
        }
    }

    /// Takes an exact value of obstacle `o` at tick `k` (ground speed `v`) into the minima.
    pub fn note(&mut self, k: usize, o: usize, e: &Separation, v: f64) {
        if better(&self.min_c, e.dist, k, o) {
            self.min_c = Some(Min {
                value: e.dist,
                tick: k,
                obstacle: o,
                dist: e.dist,
                points: e.points,
            });
        }
        if v > 0.0 && better(&self.min_t, e.dist / v, k, o) {
            self.min_t = Some(Min {
                value: e.dist / v,
                tick: k,
                obstacle: o,
                dist: e.dist,
                points: e.points,
            });
        }
        if let Some(slot) = self.best.get_mut(k)
            && slot.is_none_or(|b| e.dist < b.dist)
        {
            *slot = Some(TickBest {
                dist: e.dist,
                obstacle: o,
                points: e.points,
            });
        }
    }

    /// Takes a contact with obstacle `obstacle` at `t_s` (in tick `tick`) if it is the earliest.
    pub fn touch(&mut self, t_s: f64, obstacle: usize, tick: usize, source: ContactSource) {
        if self
            .contact
            .is_none_or(|c| (t_s, obstacle) < (c.t_s, c.obstacle))
        {
            self.contact = Some(Contact {
                t_s,
                obstacle,
                tick,
                source,
            });
        }
    }
}
