//! Detection confirmation (M-of-N): a range return is acted on — mapped and
//! shown to the avoider — only once it is confirmed by its neighbours, the
//! way real sense-and-avoid systems reject clutter (birds, rain, a single bad
//! echo).
//!
//! # The rule
//!
//! Each return's world point is compared with the returns of the last
//! [`ConfirmConfig::window_shots`] shots (frames of any kind: a no-target
//! frame is a shot too) that are at most [`ConfirmConfig::window_s`] old.
//! Returns whose points lie within [`ConfirmConfig::radius_m`] of it are its
//! neighbours. It is **confirmed** when
//!
//! - a neighbour is already confirmed (the track goes on), or
//! - it and its neighbours number at least [`ConfirmConfig::min_returns`]
//!   (2), or [`ConfirmConfig::near_min_returns`] (3) when its range is below
//!   [`ConfirmConfig::near_m`] (40 m): a very near isolated return is the
//!   typical bird or rain echo, so it needs one more witness.
//!
//! Scaled by the sensor and the sweep (issue 15): the rate is estimated from
//! the shots' spacing; a *far* return looks for witnesses over all shots of
//! the last `window_s` (10 at 10 Hz, 200 at 200 Hz) instead of six, and when
//! the beam sweeps so fast that it stays on a `glimpse_width_m` object for
//! fewer than `min_returns` shots ([`expected_shots`]: a turning aircraft
//! sees each object a few shots only) a far return confirms alone. Near
//! returns keep the six-shot rule: they are where clutter lives.
//!
//! Otherwise it is **tentative**: kept in the window, neither mapped nor
//! shown to the avoider. When a later return confirms it, the tentative
//! neighbours are released first (in the order measured, each with the pose
//! of its own instant), then the new one. A tentative return that leaves the
//! window unconfirmed is **clutter** and is dropped.
//!
//! # Cost
//!
//! Without dropouts a far obstacle is acted on one shot later than before
//! (0.1 s at 10 Hz, 1.5 m of flight at 15 m/s; 5 ms at 200 Hz), a near one two
//! shots later (0.2 s / 10 ms). A dropout between the returns adds its shots,
//! up to `window_shots − 1` (0.5 s at 10 Hz, 25 ms at 200 Hz). An obstacle
//! the beam meets only once (a glimpse during a turn) is not acted on.
//!
//! # Clutter odds (default mix: 0.5 % spurious returns per shot in 3–40 m)
//!
//! Two spurious returns within 8 m in a 6-shot window are ≈ 15 · 0.005² · 0.4
//! ≈ 1.5 · 10⁻⁴ per shot, but such a pair is near (< 40 m) and needs a third:
//! ≈ 20 · 0.005³ · 0.2 ≈ 5 · 10⁻⁷ per shot, i.e. about one false
//! confirmation in 2 · 10⁶ shots (55 h at 10 Hz, 3 h at 200 Hz).

use std::collections::VecDeque;

use serde::Serialize;

use super::history::Pose;

/// Tunables of the confirmation rule.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct ConfirmConfig {
    /// Shots (frames of any kind) a return stays in the window.
    pub window_shots: usize,
    /// Longest age of a return in the window, s (a silent sensor ages it out).
    pub window_s: f64,
    /// Returns whose world points are this close are neighbours, m.
    pub radius_m: f64,
    /// Returns (itself included) that confirm a far return.
    pub min_returns: usize,
    /// Below this range a return counts as near, m.
    pub near_m: f64,
    /// Returns (itself included) that confirm a near return.
    pub near_min_returns: usize,
    /// Width of the smallest object a glimpse must still confirm, m: when the
    /// beam sweeps so fast that it stays on an object this wide for fewer
    /// than `min_returns` shots, one far return confirms alone.
    pub glimpse_width_m: f64,
    /// Most shots the window holds whatever the rate (memory bound).
    pub max_window_shots: usize,
}

impl Default for ConfirmConfig {
    fn default() -> Self {
        Self {
            window_shots: 6,
            window_s: 1.0,
            // A beam sweeping a surface at 18 °/s moves 4.7 m per 10 Hz shot
            // at 150 m; 8 m keeps consecutive hits of one obstacle together.
            radius_m: 8.0,
            min_returns: 2,
            near_m: 40.0,
            near_min_returns: 3,
            // ASSUMPTION: the P 200's 2 m span; a tower or a trunk of a
            // plantation is wider than the footprint at any range, but what
            // the zone must clear is the aircraft's own size.
            glimpse_width_m: 2.0,
            // 2 s at the RS400's 200 Hz.
            max_window_shots: 400,
        }
    }
}

/// A return with the pose of its measurement instant.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Return {
    /// Pose at the measurement instant.
    pub pose: Pose,
    /// Range, m.
    pub range_m: f64,
    /// World point (NED), m.
    pub point: [f64; 3],
}

#[derive(Debug, Clone, Copy)]
struct Shot {
    t_s: f64,
    ret: Option<(Return, bool)>,
}

/// Counters of the confirmation rule.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Serialize)]
pub struct ConfirmStats {
    /// Returns seen.
    pub returns: u64,
    /// Returns confirmed (released to the map and the avoider).
    pub confirmed: u64,
    /// Tentative returns that left the window unconfirmed.
    pub clutter: u64,
}

/// The M-of-N confirmation window (module docs).
#[derive(Debug, Clone)]
pub struct Confirmer {
    cfg: ConfirmConfig,
    window: VecDeque<Shot>,
    stats: ConfirmStats,
    /// Mean interval between shots (exponential average), s; `None` until two shots.
    mean_dt: Option<f64>,
    last_shot_s: Option<f64>,
}

/// Weight of a new interval in the shot-rate average (a 20-shot memory).
const RATE_EMA: f64 = 0.05;

/// Expected number of shots a beam sweeping at `yaw_rate` (rad/s) at
/// `rate_hz` puts on an object `width_m` wide at `range_m`: the time the beam
/// spends on its angular width, `(width / range) / |ω|`, times the rate;
/// infinite when the beam does not sweep.
pub fn expected_shots(width_m: f64, range_m: f64, yaw_rate: f64, rate_hz: f64) -> f64 {
    if yaw_rate.abs() < 1e-6 || range_m <= 0.0 {
        return f64::INFINITY;
    }
    rate_hz * (width_m / range_m) / yaw_rate.abs()
}

fn dist(a: &[f64; 3], b: &[f64; 3]) -> f64 {
    ((a[0] - b[0]).powi(2) + (a[1] - b[1]).powi(2) + (a[2] - b[2]).powi(2)).sqrt()
}

impl Confirmer {
    /// An empty window.
    pub fn new(cfg: ConfirmConfig) -> Self {
        Self {
            cfg,
            window: VecDeque::new(),
            stats: ConfirmStats::default(),
            mean_dt: None,
            last_shot_s: None,
        }
    }

    /// The sensor rate estimated from the shots' spacing, Hz (`None` until two shots).
    pub fn rate_hz(&self) -> Option<f64> {
        self.mean_dt.filter(|d| *d > 0.0).map(|d| 1.0 / d)
    }

    /// Shots the window holds: `window_s` of shots at the estimated rate, at
    /// least `window_shots`, at most `max_window_shots`.
    fn capacity(&self) -> usize {
        let by_time = self
            .rate_hz()
            .map_or(0, |f| (f * self.cfg.window_s).ceil().min(1e6) as usize);
        by_time
            .max(self.cfg.window_shots)
            .min(self.cfg.max_window_shots.max(self.cfg.window_shots))
    }

    fn note_shot(&mut self, t_s: f64) {
        if let Some(last) = self.last_shot_s {
            let dt = t_s - last;
            if dt > 0.0 && dt < 1.0 {
                self.mean_dt = Some(match self.mean_dt {
                    Some(m) => m + RATE_EMA * (dt - m),
                    None => dt,
                });
            }
        }
        self.last_shot_s = Some(t_s);
    }

    /// The configuration.
    pub fn config(&self) -> &ConfirmConfig {
        &self.cfg
    }

    /// The counters.
    pub fn stats(&self) -> ConfirmStats {
        self.stats
    }

    /// Drops shots beyond the window (count and age at `t_s`); returns the
    /// tentative returns that left it unconfirmed (clutter).
    fn expire(&mut self, t_s: f64, keep: usize) -> Vec<Return> {
        let mut dropped = Vec::new();
        while let Some(front) = self.window.front() {
            let too_many = self.window.len() > keep;
            let too_old = t_s - front.t_s > self.cfg.window_s;
            if !(too_many || too_old) {
                break;
            }
            if let Some(Shot {
                ret: Some((r, false)),
                ..
            }) = self.window.pop_front()
            {
                self.stats.clutter += 1;
                dropped.push(r);
            }
        }
        // A near tentative return has only `window_shots` shots to find its
        // witnesses (clutter lives there): beyond them it is clutter at once.
        let old = (self.window.len() + 1).saturating_sub(self.cfg.window_shots);
        for s in self.window.iter_mut().take(old) {
            if let Some((r, false)) = s.ret
                && r.range_m < self.cfg.near_m
            {
                s.ret = None;
                self.stats.clutter += 1;
                dropped.push(r);
            }
        }
        dropped
    }

    /// A shot without a return at `t_s` (no target, error). Returns the
    /// tentative returns it pushed out of the window (clutter).
    pub fn no_target(&mut self, t_s: f64) -> Vec<Return> {
        self.note_shot(t_s);
        let keep = self.capacity().saturating_sub(1);
        let dropped = self.expire(t_s, keep);
        self.window.push_back(Shot { t_s, ret: None });
        dropped
    }

    /// A return. Returns `(confirmed, clutter)`: the returns to act on now
    /// (earlier tentative neighbours first, then this one; empty while it is
    /// tentative) and the tentative returns that left the window unconfirmed.
    pub fn on_return(&mut self, r: Return) -> (Vec<Return>, Vec<Return>) {
        self.on_return_swept(r, 0.0)
    }

    /// [`Confirmer::on_return`] for a beam sweeping at `yaw_rate` (rad/s,
    /// the aircraft's turn rate at the return's instant). A near return
    /// (below `near_m`, where clutter lives) looks for witnesses among the
    /// last `window_shots` shots, as ever. A far one looks among all shots of
    /// the last `window_s` (10 at 10 Hz, 200 at 200 Hz: a dim far object
    /// seen every few shots still gathers its witnesses), and when the sweep
    /// leaves fewer than `min_returns` expected shots on an object
    /// `glimpse_width_m` wide ([`expected_shots`]), the glimpse confirms alone.
    pub fn on_return_swept(&mut self, r: Return, yaw_rate: f64) -> (Vec<Return>, Vec<Return>) {
        self.stats.returns += 1;
        self.note_shot(r.pose.t_s);
        let keep = self.capacity().saturating_sub(1);
        let clutter = self.expire(r.pose.t_s, keep);
        let radius = self.cfg.radius_m;
        let near = r.range_m < self.cfg.near_m;
        let lookback = if near {
            self.cfg.window_shots.saturating_sub(1)
        } else {
            self.window.len()
        };
        let mut neighbours = 0usize;
        let mut track = false;
        for s in self.window.iter().rev().take(lookback) {
            if let Some((q, confirmed)) = &s.ret
                && dist(&q.point, &r.point) <= radius
            {
                neighbours += 1;
                track |= *confirmed;
            }
        }
        let glimpse = self.rate_hz().is_some_and(|f| {
            expected_shots(self.cfg.glimpse_width_m, r.range_m, yaw_rate, f)
                < self.cfg.min_returns as f64
        });
        let need = if near {
            self.cfg.near_min_returns
        } else if glimpse {
            1
        } else {
            self.cfg.min_returns
        };
        let confirmed = track || neighbours + 1 >= need.max(1);
        let mut out = Vec::new();
        if confirmed {
            for s in &mut self.window {
                if let Some((q, c)) = &mut s.ret
                    && !*c
                    && dist(&q.point, &r.point) <= radius
                {
                    *c = true;
                    out.push(*q);
                }
            }
            out.push(r);
            self.stats.confirmed += out.len() as u64;
        }
        self.window.push_back(Shot {
            t_s: r.pose.t_s,
            ret: Some((r, confirmed)),
        });
        (out, clutter)
    }
}
