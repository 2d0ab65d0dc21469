//! Serial line timing: bits per character, the capacity check that refuses a
//! rate the line cannot carry, clocks, and the pacer that lets each byte leave
//! no earlier than a real UART at the configured baud would finish sending it.

use std::sync::atomic::{AtomicU64, Ordering};
use std::time::{Duration, Instant};

use serde::Serialize;

use super::codec::Codec;
use super::profile::Profile;
use super::serial_line::{Parity, SerialLine};

/// How long before a byte's slot the pacer stops sleeping and starts spinning.
/// OS sleeps overshoot by tens of µs (timer slack, scheduling); 200 µs of
/// spinning/yielding absorbs that on a loaded machine.
const SPIN_WINDOW: Duration = Duration::from_micros(200);

/// A sensor rate the line cannot carry.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[error(
    "rs400 line: {rate_hz} Hz × {frame_len} B frames × {bits_per_char} bit/char = {required_bps:.0} bit/s \
     exceeds the line's {baud} baud ({framing}); at this baud the line carries at most {max_rate_hz:.1} Hz \
     of these frames — raise the baud or lower the rate"
)]
pub struct CapacityError {
    /// Requested measurement rate, Hz.
    pub rate_hz: f64,
    /// Longest frame, bytes.
    pub frame_len: usize,
    /// Bits on the wire per byte (start + data + parity + stop).
    pub bits_per_char: u32,
    /// Bit rate the frames need.
    pub required_bps: f64,
    /// The line's baud.
    pub baud: u32,
    /// Framing, e.g. `8N1`.
    pub framing: String,
    /// Highest rate the line carries.
    pub max_rate_hz: f64,
}

/// Bits on the wire per character: start + data + parity + stop.
pub fn bits_per_char(line: &SerialLine) -> u32 {
    let parity = u32::from(line.parity != Parity::None);
    1 + u32::from(line.data_bits) + parity + u32::from(line.stop_bits)
}

/// Framing as usually written, e.g. `8N1`, `7E2`.
pub fn framing(line: &SerialLine) -> String {
    let p = match line.parity {
        Parity::None => 'N',
        Parity::Even => 'E',
        Parity::Odd => 'O',
    };
    format!("{}{}{}", line.data_bits, p, line.stop_bits)
}

/// Time one character occupies the line.
pub fn char_time(line: &SerialLine) -> Duration {
    Duration::from_secs_f64(f64::from(bits_per_char(line)) / f64::from(line.baud.max(1)))
}

/// Refuses `rate_hz` of `frame_len_bytes`-byte frames when the line's baud cannot carry them.
pub fn check_line_capacity(
    rate_hz: f64,
    frame_len_bytes: usize,
    line: &SerialLine,
) -> Result<(), CapacityError> {
    let bpc = bits_per_char(line);
    let bits_per_frame = frame_len_bytes as f64 * f64::from(bpc);
    let required = rate_hz * bits_per_frame;
    let baud = f64::from(line.baud);
    if required > baud || !required.is_finite() {
        return Err(CapacityError {
            rate_hz,
            frame_len: frame_len_bytes,
            bits_per_char: bpc,
            required_bps: required,
            baud: line.baud,
            framing: framing(line),
            max_rate_hz: if bits_per_frame > 0.0 {
                baud / bits_per_frame
            } else {
                f64::INFINITY
            },
        });
    }
    Ok(())
}

/// Longest frame `profile` can produce, bytes (what the capacity check must assume).
pub fn max_frame_len(profile: &Profile) -> usize {
    Codec::new(profile).max_frame_len()
}

/// Asks for real-time (SCHED_FIFO) scheduling of the calling thread so that
/// byte slots hold on a loaded machine; best effort, returns whether it was granted.
pub fn request_realtime_priority() -> bool {
    let param = nix::libc::sched_param { sched_priority: 10 };
    // SAFETY: plain syscall on the calling thread (pid 0) with a valid parameter struct.
    let rc = unsafe { nix::libc::sched_setscheduler(0, nix::libc::SCHED_FIFO, &param) };
    rc == 0
}

/// A clock the pacer schedules against: time since its epoch, and sleeping until a time.
pub trait Clock: Send + Sync {
    /// Time since the clock's epoch.
    fn now(&self) -> Duration;
    /// Returns no earlier than `t` (as close after it as the clock can).
    fn sleep_until(&self, t: Duration);
}

/// The wall clock: monotonic time since creation, with precise sleeping.
#[derive(Debug, Clone, Copy)]
pub struct MonotonicClock {
    epoch: Instant,
}

impl MonotonicClock {
    /// A clock whose epoch is now.
    pub fn new() -> MonotonicClock {
        MonotonicClock {
            epoch: Instant::now(),
        }
    }

    /// A clock with the given epoch.
    pub fn with_epoch(epoch: Instant) -> MonotonicClock {
        MonotonicClock { epoch }
    }

    /// The epoch.
    pub fn epoch(&self) -> Instant {
        self.epoch
    }
}

impl Default for MonotonicClock {
    fn default() -> Self {
        Self::new()
    }
}

impl Clock for MonotonicClock {
    fn now(&self) -> Duration {
        self.epoch.elapsed()
    }

    fn sleep_until(&self, t: Duration) {
        loop {
            let now = self.now();
            let Some(rem) = t.checked_sub(now) else {
                return;
            };
            if rem.is_zero() {
                return;
            }
            if rem > SPIN_WINDOW {
                std::thread::sleep(rem - SPIN_WINDOW);
            } else {
                // Spin (not yield): on a loaded machine a yield can cost a whole timeslice.
                std::hint::spin_loop();
            }
        }
    }
}

/// A simulated clock: `sleep_until` jumps to the time (tests, lockstep).
#[derive(Debug, Default)]
pub struct ManualClock {
    now_ns: AtomicU64,
}

impl ManualClock {
    /// A clock at time zero.
    pub fn new() -> ManualClock {
        ManualClock::default()
    }

    /// Moves the clock forward to `t` (never backwards).
    pub fn advance_to(&self, t: Duration) {
        let ns = u64::try_from(t.as_nanos()).unwrap_or(u64::MAX);
        self.now_ns.fetch_max(ns, Ordering::SeqCst);
    }
}

impl Clock for ManualClock {
    fn now(&self) -> Duration {
        Duration::from_nanos(self.now_ns.load(Ordering::SeqCst))
    }

    fn sleep_until(&self, t: Duration) {
        self.advance_to(t);
    }
}

/// Timing statistics of a pacer.
#[derive(Debug, Clone, Default, Serialize)]
pub struct PacerStats {
    /// Frames sent.
    pub frames: u64,
    /// Bytes handed to the sink.
    pub bytes: u64,
    /// Frames that had to wait for the previous one to leave the line.
    pub queued_frames: u64,
    /// Largest lateness of a byte after its slot, ns.
    pub max_deviation_ns: u64,
    /// Sum of byte lateness, ns (mean = sum / bytes).
    pub sum_deviation_ns: u64,
    /// Bits carried by paced frames (for the effective baud).
    pub paced_bits: u64,
    /// Sum over paced frames of (last byte written − frame start), ns.
    pub paced_span_ns: u64,
    /// Distribution of byte lateness, for percentiles (constant memory, so a
    /// soak of hours costs nothing).
    #[serde(skip)]
    pub deviations: DeviationHistogram,
}

/// Histogram of byte lateness: 1 µs bins up to 1 ms, 10 µs bins up to 20 ms,
/// then one overflow bin. Percentiles are exact to the bin width.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct DeviationHistogram {
    bins: Vec<u32>,
    overflow: u64,
    total: u64,
}

/// Fine bins (1 µs) below 1 ms.
const FINE_BINS: u64 = 1_000;
/// Coarse bins (10 µs) from 1 ms to 20 ms.
const COARSE_BINS: u64 = 1_900;

impl Default for DeviationHistogram {
    fn default() -> Self {
        Self {
            bins: vec![0; (FINE_BINS + COARSE_BINS) as usize],
            overflow: 0,
            total: 0,
        }
    }
}

impl DeviationHistogram {
    /// Adds one lateness sample, ns.
    pub fn record(&mut self, ns: u64) {
        self.total += 1;
        let us = ns / 1_000;
        let bin = if us < FINE_BINS {
            us
        } else {
            FINE_BINS + (us - FINE_BINS) / 10
        };
        match self.bins.get_mut(bin as usize) {
            Some(b) => *b = b.saturating_add(1),
            None => self.overflow += 1,
        }
    }

    /// Samples recorded.
    pub fn count(&self) -> u64 {
        self.total
    }

    /// The `q`-quantile (0–1) as the upper edge of its bin, ns; `None` when
    /// empty or when it falls in the overflow bin (≥ 20 ms).
    pub fn quantile_ns(&self, q: f64) -> Option<u64> {
        if self.total == 0 || !(0.0..=1.0).contains(&q) {
            return None;
        }
        let rank = ((q * self.total as f64).ceil() as u64).max(1);
        let mut seen = 0u64;
        for (i, &c) in self.bins.iter().enumerate() {
            seen += u64::from(c);
            if seen >= rank {
                let i = i as u64;
                let upper_us = if i < FINE_BINS {
                    i + 1
                } else {
                    FINE_BINS + (i - FINE_BINS + 1) * 10
                };
                return Some(upper_us * 1_000);
            }
        }
        None
    }
}

impl PacerStats {
    /// Effective baud of the paced frames: bits carried / time they took.
    pub fn effective_baud(&self) -> Option<f64> {
        (self.paced_span_ns > 0)
            .then(|| self.paced_bits as f64 / (self.paced_span_ns as f64 * 1e-9))
    }
}

/// When one frame occupied the line.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct FrameTiming {
    /// Start of its first start bit (clock time).
    pub start: Duration,
    /// End of its last stop bit: the line is free again.
    pub end: Duration,
}

/// Paces bytes at a line's baud.
#[derive(Debug, Clone)]
pub struct Pacer {
    char_ns: f64,
    bits_per_char: u32,
    line_free_at: Duration,
    paced: bool,
    stats: PacerStats,
    deviations: Option<Vec<u32>>,
}

impl Pacer {
    /// A pacer for `line`; `paced = false` hands whole frames over at once (a real UART paces itself).
    pub fn new(line: &SerialLine, paced: bool) -> Pacer {
        Pacer {
            char_ns: f64::from(bits_per_char(line)) * 1e9 / f64::from(line.baud.max(1)),
            bits_per_char: bits_per_char(line),
            line_free_at: Duration::ZERO,
            paced,
            stats: PacerStats::default(),
            deviations: None,
        }
    }

    /// Keeps every byte's lateness (ns) for percentiles (benchmarks); off by default.
    pub fn record_deviations(&mut self, on: bool) {
        self.deviations = on.then(Vec::new);
    }

    /// The recorded lateness of each byte after its slot, ns.
    pub fn deviations_ns(&self) -> &[u32] {
        self.deviations.as_deref().unwrap_or(&[])
    }

    /// Statistics so far.
    pub fn stats(&self) -> &PacerStats {
        &self.stats
    }

    /// When the line is free for the next frame.
    pub fn line_free_at(&self) -> Duration {
        self.line_free_at
    }

    /// Slot of byte `k` (1-based) of a frame starting at `start`: when a UART would finish sending it.
    pub fn slot(&self, start: Duration, k: usize) -> Duration {
        start + Duration::from_nanos((k as f64 * self.char_ns).round() as u64)
    }

    /// Sends `frame` starting at `start` (or when the line is free, if later):
    /// byte k (1-based) goes to `sink` no earlier than start + k·char_time.
    pub fn send<C: Clock + ?Sized, F: FnMut(&[u8])>(
        &mut self,
        clock: &C,
        start: Duration,
        frame: &[u8],
        mut sink: F,
    ) -> FrameTiming {
        let start = if start < self.line_free_at {
            self.stats.queued_frames += 1;
            self.line_free_at
        } else {
            start
        };
        let end = self.slot(start, frame.len());
        self.stats.frames += 1;
        self.stats.bytes += frame.len() as u64;
        if !self.paced {
            clock.sleep_until(start);
            sink(frame);
            self.line_free_at = end;
            return FrameTiming { start, end };
        }
        let mut k = 0;
        let mut last_write = start;
        while k < frame.len() {
            clock.sleep_until(self.slot(start, k + 1));
            // Catch up when late: every byte whose slot has passed goes in one write.
            let now = clock.now();
            let mut j = k + 1;
            while j < frame.len() && self.slot(start, j + 1) <= now {
                j += 1;
            }
            if let Some(chunk) = frame.get(k..j) {
                sink(chunk);
            }
            let written = clock.now();
            for i in k + 1..=j {
                let dev = written.saturating_sub(self.slot(start, i));
                let dev_ns = u64::try_from(dev.as_nanos()).unwrap_or(u64::MAX);
                self.stats.max_deviation_ns = self.stats.max_deviation_ns.max(dev_ns);
                self.stats.sum_deviation_ns = self.stats.sum_deviation_ns.saturating_add(dev_ns);
                self.stats.deviations.record(dev_ns);
                if let Some(d) = self.deviations.as_mut() {
                    d.push(u32::try_from(dev_ns).unwrap_or(u32::MAX));
                }
            }
            last_write = written;
            k = j;
        }
        self.stats.paced_bits += frame.len() as u64 * u64::from(self.bits_per_char);
        self.stats.paced_span_ns +=
            u64::try_from(last_write.saturating_sub(start).as_nanos()).unwrap_or(u64::MAX);
        self.line_free_at = end;
        FrameTiming { start, end }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn deviation_histogram_quantiles() {
        let mut h = DeviationHistogram::default();
        assert_eq!(h.quantile_ns(0.5), None);
        for us in 0..100u64 {
            h.record(us * 1_000 + 500);
        }
        h.record(5_000_000); // one 5 ms outlier: a coarse bin
        assert_eq!(h.count(), 101);
        assert_eq!(h.quantile_ns(0.5), Some(51_000));
        assert_eq!(h.quantile_ns(0.99), Some(100_000));
        assert_eq!(h.quantile_ns(1.0), Some(5_010_000));
        h.record(60_000_000);
        assert_eq!(h.quantile_ns(1.0), None, "overflow has no upper edge");
    }

    fn line(baud: u32) -> SerialLine {
        SerialLine {
            baud,
            data_bits: 8,
            parity: Parity::None,
            stop_bits: 1,
            profile: None,
        }
    }

    #[test]
    fn bits_and_capacity() {
        assert_eq!(bits_per_char(&line(9600)), 10);
        let l = SerialLine {
            parity: Parity::Even,
            stop_bits: 2,
            ..line(9600)
        };
        assert_eq!(bits_per_char(&l), 12);
        assert!(check_line_capacity(50.0, 15, &line(9600)).is_ok());
        assert!(check_line_capacity(200.0, 15, &line(38400)).is_ok());
        let e = check_line_capacity(200.0, 15, &line(9600)).unwrap_err();
        assert_eq!(e.required_bps, 30_000.0);
        assert!((e.max_rate_hz - 64.0).abs() < 1e-9);
    }

    #[test]
    fn manual_clock_schedule_is_exact() {
        let clock = ManualClock::new();
        let mut p = Pacer::new(&line(9600), true);
        let mut times = Vec::new();
        let t = p.send(&clock, Duration::from_millis(10), b"abc", |b| {
            times.push((clock.now(), b.to_vec()))
        });
        assert_eq!(t.start, Duration::from_millis(10));
        assert_eq!(
            t.end,
            Duration::from_millis(10) + Duration::from_nanos(3_125_000)
        );
        assert_eq!(times.len(), 3);
        assert_eq!(
            times[0].0,
            Duration::from_millis(10) + Duration::from_nanos(1_041_667)
        );
        // A frame asked for while the line is busy waits for it.
        let t2 = p.send(&clock, Duration::from_millis(11), b"x", |_| {});
        assert_eq!(t2.start, t.end);
        assert_eq!(p.stats().queued_frames, 1);
        let baud = p.stats().effective_baud().unwrap_or(0.0);
        assert!((baud - 9600.0).abs() < 1.0, "{baud}");
    }
}
