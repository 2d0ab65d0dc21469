//! Fault injection: pure, seeded models that transform a measurement, the
//! bytes of a frame, the state sent to the flight software, or the decision to
//! send it — each returning every fault it injected as a [`FaultEvent`] for
//! the evidence. Parameters come from the scene's `[faults]` section
//! ([`crate::scene::Faults`]); see `docs/faults.md`.
//!
//! Every model owns a ChaCha8 stream derived from the scene seed with its own
//! stream number, and draws the same number of values per call whatever the
//! outcome, so enabling one fault never shifts the draws of another.

use std::collections::VecDeque;

use rand::{RngExt, SeedableRng};
use rand_chacha::ChaCha8Rng;
use rand_distr::StandardNormal;
use serde::Serialize;

use crate::frames::ned_to_geodetic;
use crate::link::VehicleTelemetry;
use crate::scene::{
    FaultWindow, Faults, GeoOrigin, GnssFaults, LineFaults, MavlinkFaults, Scene, SensorFaults,
    Vec3,
};
use crate::time::{SimTimeUs, US_PER_S, derive_seed};

/// Seed stream of the sensor faults (1 = gusts, 2 = beam noise).
pub const SENSOR_STREAM: u64 = 0x6661_0001;
/// Seed stream of the line faults.
pub const LINE_STREAM: u64 = 0x6661_0002;
/// Seed stream of the MAVLink faults.
pub const MAVLINK_STREAM: u64 = 0x6661_0003;
/// Seed stream of the GNSS faults.
pub const GNSS_STREAM: u64 = 0x6661_0004;

/// Shortest range a faulted measurement reports, metres (a range is never ≤ 0).
const MIN_RANGE_M: f64 = 0.01;

/// What kind of fault was injected.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
#[non_exhaustive]
pub enum FaultKind {
    /// A dropout burst began: shots reported as "no target".
    SensorDropout,
    /// The sensor entered its stuck-at window.
    SensorStuck,
    /// A spurious near return (bird, rain) replaced the measurement.
    SensorSpurious,
    /// The constant range bias took effect.
    SensorBias,
    /// The noise burst window began.
    SensorNoiseBurst,
    /// The sensor fell silent (no frames).
    SensorSilence,
    /// Bits flipped in a frame.
    LineBitFlip,
    /// Bytes of a frame lost.
    LineDrop,
    /// Bytes of a frame duplicated.
    LineDuplicate,
    /// Random bytes inserted into a frame.
    LineInsert,
    /// Bytes of a frame arrived as framing errors (NUL).
    LineFramingError,
    /// A frame was lost to the line's disconnect window.
    LineDisconnect,
    /// A frame was delayed by latency and jitter.
    LineLatency,
    /// A state message was lost.
    MavlinkLoss,
    /// The state stream is delayed.
    MavlinkDelay,
    /// A state was held back behind the next one.
    MavlinkReorder,
    /// The position sent to the FSW carries GNSS noise and bias.
    GnssError,
}

impl FaultKind {
    /// The family the kind belongs to, as `[faults.<family>]` names it.
    pub fn family(self) -> &'static str {
        use FaultKind::*;
        match self {
            SensorDropout | SensorStuck | SensorSpurious | SensorBias | SensorNoiseBurst
            | SensorSilence => "sensor",
            LineBitFlip | LineDrop | LineDuplicate | LineInsert | LineFramingError
            | LineDisconnect | LineLatency => "line",
            MavlinkLoss | MavlinkDelay | MavlinkReorder => "mavlink",
            GnssError => "gnss",
        }
    }
}

/// One injected fault, for the evidence.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct FaultEvent {
    /// Sim time, µs.
    pub t_us: SimTimeUs,
    /// The kind.
    pub kind: FaultKind,
    /// Words: what was changed, by how much.
    pub detail: String,
}

fn secs(t_us: SimTimeUs) -> f64 {
    t_us as f64 / US_PER_S as f64
}

fn ev(events: &mut Vec<FaultEvent>, t_us: SimTimeUs, kind: FaultKind, detail: String) {
    events.push(FaultEvent { t_us, kind, detail });
}

/// Tracks entry into a window so it is recorded once.
#[derive(Debug, Clone, Default)]
struct Entered(bool);

impl Entered {
    /// True on the first call inside the window; resets outside it.
    fn enter(&mut self, w: Option<&FaultWindow>, t_s: f64) -> (bool, bool) {
        let inside = w.is_some_and(|w| w.contains(t_s));
        let first = inside && !self.0;
        self.0 = inside;
        (inside, first)
    }
}

/// Faults of the range finder's measurements.
#[derive(Debug, Clone)]
pub struct SensorFaultModel {
    cfg: SensorFaults,
    rng: ChaCha8Rng,
    dropout_left: u32,
    last_reported: Option<f64>,
    stuck_at: Option<f64>,
    in_stuck: Entered,
    in_silence: Entered,
    in_burst: Entered,
    bias_recorded: bool,
}

impl SensorFaultModel {
    /// A model of `cfg` drawing from `seed`.
    pub fn new(cfg: &SensorFaults, seed: u64) -> Self {
        Self {
            cfg: cfg.clone(),
            rng: ChaCha8Rng::seed_from_u64(seed),
            dropout_left: 0,
            last_reported: None,
            stuck_at: None,
            in_stuck: Entered::default(),
            in_silence: Entered::default(),
            in_burst: Entered::default(),
            bias_recorded: false,
        }
    }

    /// Any sensor fault is switched on.
    pub fn enabled(&self) -> bool {
        let c = &self.cfg;
        c.dropout_probability > 0.0
            || c.stuck.is_some()
            || c.spurious_probability > 0.0
            || c.bias_m != 0.0
            || c.noise_burst.is_some()
            || c.silence.is_some()
    }

    /// The measurement the device reports for a shot at `t_us` whose true
    /// report is `range_m` (`None` = no target): `None` means no frame at all
    /// (silence), `Some(r)` the (possibly faulted) report.
    pub fn apply(
        &mut self,
        t_us: SimTimeUs,
        range_m: Option<f64>,
        events: &mut Vec<FaultEvent>,
    ) -> Option<Option<f64>> {
        if !self.enabled() {
            return Some(range_m);
        }
        // Fixed draws per shot, whatever is used (see the module note).
        let u_drop: f64 = self.rng.random();
        let u_spur: f64 = self.rng.random();
        let u_range: f64 = self.rng.random();
        let n: f64 = self.rng.sample(StandardNormal);
        let t_s = secs(t_us);
        let c = &self.cfg;

        let (silent, first) = self.in_silence.enter(c.silence.as_ref(), t_s);
        if silent {
            if first {
                let d = c.silence.map_or(0.0, |w| w.duration_s);
                ev(
                    events,
                    t_us,
                    FaultKind::SensorSilence,
                    format!("no frames for {d} s"),
                );
            }
            return None;
        }
        let (stuck, first) = self.in_stuck.enter(c.stuck.as_ref().map(|s| &s.0), t_s);
        if stuck {
            if first {
                self.stuck_at = c.stuck.and_then(|s| s.1).or(self.last_reported);
                let d = c.stuck.map_or(0.0, |s| s.0.duration_s);
                ev(
                    events,
                    t_us,
                    FaultKind::SensorStuck,
                    format!("range stuck at {:?} m for {d} s", self.stuck_at),
                );
            }
            return Some(self.stuck_at);
        }
        if self.dropout_left == 0 && u_drop < c.dropout_probability {
            self.dropout_left = c.dropout_burst.max(1);
            ev(
                events,
                t_us,
                FaultKind::SensorDropout,
                format!("{} shot(s) reported as no target", self.dropout_left),
            );
        }
        if self.dropout_left > 0 {
            self.dropout_left -= 1;
            return Some(None);
        }
        let mut out = range_m;
        if u_spur < c.spurious_probability {
            let (lo, hi) = c.spurious_range_m;
            let r = lo + (hi - lo) * u_range;
            // A near scatterer masks only what lies behind it.
            if range_m.is_none_or(|t| r < t) {
                ev(
                    events,
                    t_us,
                    FaultKind::SensorSpurious,
                    format!("spurious return at {r:.2} m (true {range_m:?})"),
                );
                out = Some(r);
            }
        }
        let (burst, first) = self
            .in_burst
            .enter(c.noise_burst.as_ref().map(|b| &b.0), t_s);
        if let Some(r) = out.as_mut() {
            if c.bias_m != 0.0 {
                if !self.bias_recorded {
                    self.bias_recorded = true;
                    ev(
                        events,
                        t_us,
                        FaultKind::SensorBias,
                        format!("range bias {} m", c.bias_m),
                    );
                }
                *r += c.bias_m;
            }
            if burst && let Some((_, sigma)) = c.noise_burst {
                *r += sigma * n;
            }
            *r = r.max(MIN_RANGE_M);
        }
        if first && let Some((w, sigma)) = c.noise_burst {
            ev(
                events,
                t_us,
                FaultKind::SensorNoiseBurst,
                format!("extra noise σ = {sigma} m for {} s", w.duration_s),
            );
        }
        if out.is_some() {
            self.last_reported = out;
        }
        Some(out)
    }
}

/// Faults of the RS400 serial line: per-byte corruption, a disconnect
/// window, latency and jitter (a FIFO: delayed frames never overtake).
#[derive(Debug, Clone)]
pub struct LineFaultModel {
    cfg: LineFaults,
    rng: ChaCha8Rng,
    queue: VecDeque<(SimTimeUs, Vec<u8>)>,
    last_release_us: SimTimeUs,
    latency_recorded: bool,
}

impl LineFaultModel {
    /// A model of `cfg` drawing from `seed`.
    pub fn new(cfg: &LineFaults, seed: u64) -> Self {
        Self {
            cfg: cfg.clone(),
            rng: ChaCha8Rng::seed_from_u64(seed),
            queue: VecDeque::new(),
            last_release_us: 0,
            latency_recorded: false,
        }
    }

    /// A model with every line fault off.
    pub fn disabled() -> Self {
        Self::new(&LineFaults::default(), 0)
    }

    /// Any line fault is switched on.
    pub fn enabled(&self) -> bool {
        let c = &self.cfg;
        c.bit_flip_probability > 0.0
            || c.drop_probability > 0.0
            || c.duplicate_probability > 0.0
            || c.insert_probability > 0.0
            || c.framing_error_probability > 0.0
            || c.disconnect.is_some()
            || c.latency_s > 0.0
            || c.jitter_s > 0.0
    }

    /// The bytes of `frame` after per-byte faults, one event per kind that occurred.
    pub fn corrupt(
        &mut self,
        t_us: SimTimeUs,
        frame: &[u8],
        events: &mut Vec<FaultEvent>,
    ) -> Vec<u8> {
        let c = &self.cfg;
        let mut out = Vec::with_capacity(frame.len() + 4);
        let mut counts = [0usize; 5];
        for &b in frame {
            // Seven draws per byte, whatever happens.
            let u: [f64; 5] = [
                self.rng.random(),
                self.rng.random(),
                self.rng.random(),
                self.rng.random(),
                self.rng.random(),
            ];
            let bit: u32 = self.rng.random_range(0..8);
            let extra: u8 = self.rng.random();
            let [u_drop, u_flip, u_frame, u_dup, u_ins] = u;
            if u_drop < c.drop_probability {
                counts[0] += 1;
                continue;
            }
            let mut b = b;
            if u_flip < c.bit_flip_probability {
                b ^= 1 << bit;
                counts[1] += 1;
            }
            if u_frame < c.framing_error_probability {
                b = 0;
                counts[2] += 1;
            }
            out.push(b);
            if u_dup < c.duplicate_probability {
                out.push(b);
                counts[3] += 1;
            }
            if u_ins < c.insert_probability {
                out.push(extra);
                counts[4] += 1;
            }
        }
        let kinds = [
            (FaultKind::LineDrop, "byte(s) dropped"),
            (FaultKind::LineBitFlip, "bit flip(s)"),
            (FaultKind::LineFramingError, "framing error(s)"),
            (FaultKind::LineDuplicate, "byte(s) duplicated"),
            (FaultKind::LineInsert, "byte(s) inserted"),
        ];
        for (n, (kind, what)) in counts.iter().zip(kinds) {
            if *n > 0 {
                ev(
                    events,
                    t_us,
                    kind,
                    format!("{n} {what} in a {}-byte frame", frame.len()),
                );
            }
        }
        out
    }

    /// Puts a frame written at `t_us` on the faulted line.
    pub fn submit(&mut self, t_us: SimTimeUs, frame: &[u8], events: &mut Vec<FaultEvent>) {
        let c = &self.cfg;
        let u_jitter: f64 = self.rng.random();
        if c.disconnect.is_some_and(|w| w.contains(secs(t_us))) {
            ev(
                events,
                t_us,
                FaultKind::LineDisconnect,
                format!("{}-byte frame lost: line disconnected", frame.len()),
            );
            return;
        }
        let delay_s = c.latency_s + c.jitter_s * u_jitter;
        let delay_us = (delay_s * US_PER_S as f64).round() as SimTimeUs;
        if delay_us > 0 && !self.latency_recorded {
            self.latency_recorded = true;
            ev(
                events,
                t_us,
                FaultKind::LineLatency,
                format!(
                    "frames delayed by {} ms + jitter up to {} ms",
                    c.latency_s * 1e3,
                    c.jitter_s * 1e3
                ),
            );
        }
        let bytes = self.corrupt(t_us, frame, events);
        let release = (t_us + delay_us).max(self.last_release_us);
        self.last_release_us = release;
        self.queue.push_back((release, bytes));
    }

    /// The bytes due on the line by `now_us`, in order.
    pub fn due(&mut self, now_us: SimTimeUs) -> Vec<u8> {
        let mut out = Vec::new();
        while let Some((release, _)) = self.queue.front() {
            if *release > now_us {
                break;
            }
            if let Some((_, b)) = self.queue.pop_front() {
                out.extend(b);
            }
        }
        out
    }
}

/// Faults of a packet stream (the state messages to the FSW): loss, a
/// constant delay, and reordering (a packet held back behind the next one).
#[derive(Debug, Clone)]
pub struct PacketFaultModel<T> {
    cfg: MavlinkFaults,
    rng: ChaCha8Rng,
    queue: VecDeque<(SimTimeUs, T)>,
    held: Option<T>,
    delay_recorded: bool,
}

impl<T> PacketFaultModel<T> {
    /// A model of `cfg` drawing from `seed`.
    pub fn new(cfg: &MavlinkFaults, seed: u64) -> Self {
        Self {
            cfg: cfg.clone(),
            rng: ChaCha8Rng::seed_from_u64(seed),
            queue: VecDeque::new(),
            held: None,
            delay_recorded: false,
        }
    }

    /// Any packet fault is switched on.
    pub fn enabled(&self) -> bool {
        self.cfg.loss_probability > 0.0
            || self.cfg.delay_s > 0.0
            || self.cfg.reorder_probability > 0.0
    }

    /// Offers the packet of `t_us` for sending.
    pub fn offer(&mut self, t_us: SimTimeUs, packet: T, events: &mut Vec<FaultEvent>) {
        let u_loss: f64 = self.rng.random();
        let u_reorder: f64 = self.rng.random();
        if u_loss < self.cfg.loss_probability {
            ev(
                events,
                t_us,
                FaultKind::MavlinkLoss,
                "state message lost".into(),
            );
            return;
        }
        let delay_us = (self.cfg.delay_s * US_PER_S as f64).round() as SimTimeUs;
        if delay_us > 0 && !self.delay_recorded {
            self.delay_recorded = true;
            ev(
                events,
                t_us,
                FaultKind::MavlinkDelay,
                format!("state stream delayed by {} ms", self.cfg.delay_s * 1e3),
            );
        }
        let release = t_us + delay_us;
        if self.held.is_none() && u_reorder < self.cfg.reorder_probability {
            ev(
                events,
                t_us,
                FaultKind::MavlinkReorder,
                "state held back behind the next one".into(),
            );
            self.held = Some(packet);
            return;
        }
        self.queue.push_back((release, packet));
        if let Some(h) = self.held.take() {
            self.queue.push_back((release, h));
        }
    }

    /// The packets due by `now_us`, in sending order.
    pub fn due(&mut self, now_us: SimTimeUs) -> Vec<T> {
        let mut out = Vec::new();
        while self.queue.front().is_some_and(|(r, _)| *r <= now_us) {
            if let Some((_, p)) = self.queue.pop_front() {
                out.push(p);
            }
        }
        out
    }
}

/// A poor GNSS fix: bias plus Gaussian noise per axis on the position sent to the FSW.
#[derive(Debug, Clone)]
pub struct GnssFaultModel {
    cfg: GnssFaults,
    rng: ChaCha8Rng,
    recorded: bool,
}

impl GnssFaultModel {
    /// A model of `cfg` drawing from `seed`.
    pub fn new(cfg: &GnssFaults, seed: u64) -> Self {
        Self {
            cfg: cfg.clone(),
            rng: ChaCha8Rng::seed_from_u64(seed),
            recorded: false,
        }
    }

    /// The fault is switched on.
    pub fn enabled(&self) -> bool {
        self.cfg.sigma_m > 0.0 || self.cfg.bias_m != Vec3::zeros()
    }

    /// The position error of the next fix, NED metres.
    pub fn error(&mut self) -> Vec3 {
        let n = Vec3::new(
            self.rng.sample(StandardNormal),
            self.rng.sample(StandardNormal),
            self.rng.sample(StandardNormal),
        );
        self.cfg.bias_m + n * self.cfg.sigma_m
    }

    /// Applies the error to `tel` (local and geodetic position alike).
    pub fn apply(
        &mut self,
        t_us: SimTimeUs,
        tel: &mut VehicleTelemetry,
        origin: &GeoOrigin,
        events: &mut Vec<FaultEvent>,
    ) {
        if !self.enabled() {
            return;
        }
        if !self.recorded {
            self.recorded = true;
            let b = self.cfg.bias_m;
            ev(
                events,
                t_us,
                FaultKind::GnssError,
                format!(
                    "position noise σ = {} m, bias [{}, {}, {}] m",
                    self.cfg.sigma_m, b.x, b.y, b.z
                ),
            );
        }
        let [x, y, z] = tel.position_ned;
        let p = Vec3::new(x, y, z) + self.error();
        tel.position_ned = [p.x, p.y, p.z];
        let g = ned_to_geodetic(origin, &p);
        tel.lat_deg = g.lat_rad.to_degrees();
        tel.lon_deg = g.lon_rad.to_degrees();
        tel.alt_msl_m = g.alt_m;
        tel.rel_alt_m = -p.z;
    }
}

/// Every fault model of a run, seeded from the scene, and the events so far.
#[derive(Debug, Clone)]
pub struct FaultSet {
    /// Sensor faults.
    pub sensor: SensorFaultModel,
    /// Line faults.
    pub line: LineFaultModel,
    /// MAVLink state-stream faults.
    pub mavlink: PacketFaultModel<VehicleTelemetry>,
    /// GNSS faults.
    pub gnss: GnssFaultModel,
    /// Events injected so far, in time order per family.
    pub events: Vec<FaultEvent>,
    active: Vec<String>,
}

impl FaultSet {
    /// The faults of `scene`, seeded from its seed.
    pub fn new(scene: &Scene) -> Self {
        Self::from_faults(&scene.faults, scene.seed)
    }

    /// The faults `f`, seeded from `seed`.
    pub fn from_faults(f: &Faults, seed: u64) -> Self {
        let s = Self {
            sensor: SensorFaultModel::new(&f.sensor, derive_seed(seed, SENSOR_STREAM)),
            line: LineFaultModel::new(&f.line, derive_seed(seed, LINE_STREAM)),
            mavlink: PacketFaultModel::new(&f.mavlink, derive_seed(seed, MAVLINK_STREAM)),
            gnss: GnssFaultModel::new(&f.gnss, derive_seed(seed, GNSS_STREAM)),
            events: Vec::new(),
            active: Vec::new(),
        };
        let mut active = Vec::new();
        if let Some(p) = &f.preset {
            active.push(format!("preset {p}"));
        }
        for (on, name) in [
            (s.sensor.enabled(), "sensor"),
            (s.line.enabled(), "line"),
            (s.mavlink.enabled(), "mavlink"),
            (s.gnss.enabled(), "gnss"),
        ] {
            if on {
                active.push(name.to_string());
            }
        }
        Self { active, ..s }
    }

    /// The active fault families ("sensor", "line", "mavlink", "gnss"), with the preset first.
    pub fn active(&self) -> &[String] {
        &self.active
    }

    /// Any fault is switched on.
    pub fn any(&self) -> bool {
        self.sensor.enabled()
            || self.line.enabled()
            || self.mavlink.enabled()
            || self.gnss.enabled()
    }
}

#[cfg(test)]
mod tests;
