//! The run's clock, in wall time: waiting for the flight software's answer
//! (lockstep), waiting for the wall clock (paced), deciding between them at the
//! first state (`auto`), and the keepalive HEARTBEAT while the bench waits.
//!
//! `auto` follows what the best simulators do with software they do not
//! control: PX4's lockstep needs the autopilot to take part, ArduPilot SITL
//! paces at `--speedup`, Gazebo at a real-time factor. The bench offers
//! lockstep only to a flight software that shows, at the first state, that it
//! follows the lockstep rule (it answers with that state's stamp); everything
//! else flies on paced time. The rules are in `docs/closed-loop.md`.

use std::time::{Duration, Instant};

use skybench::rig::{PacedClock, Rig};
use skybench::time::{SimTimeUs, seconds};

use super::config::{ClockChoice, ClockMode, RunConfig};
use super::fsw::FswProcess;
use super::outcome::{ClockDecision, EndReason};
use crate::signals;

/// Longest one wait for the FSW's messages lasts before the loop looks at its other
/// conditions (exit, Ctrl-C, watchdogs).
pub(super) const POLL_SLICE: Duration = Duration::from_millis(20);

/// How long a lockstep wait looks for the answer without sleeping. A lockstep FSW
/// answers in tens of microseconds; sleeping in `poll` costs a wake-up on top
/// (tens of microseconds more on a VM, where the wake-up is an inter-processor
/// interrupt), which halves the real-time factor. Between looks the thread
/// yields, so an FSW on the same core runs.
const SPIN_WINDOW: Duration = Duration::from_micros(200);

/// Longest the vehicle stays silent on the link while the bench waits: MAVSDK drops a
/// system after 3 s without HEARTBEAT (of its wall clock), QGroundControl after 3.5 s.
const KEEPALIVE_GAP: Duration = Duration::from_secs(1);

/// Sends HEARTBEAT when the link has sent none for [`KEEPALIVE_GAP`] of wall time
/// (the connect phase, a long lockstep wait, a slow paced run).
pub(super) struct Keepalive {
    last: Instant,
    seen: u64,
}

impl Keepalive {
    pub(super) fn new() -> Self {
        Keepalive {
            last: Instant::now(),
            seen: 0,
        }
    }

    pub(super) fn tick(&mut self, rig: &mut Rig) {
        let sent = rig.heartbeats_sent();
        if sent != self.seen {
            self.seen = sent;
            self.last = Instant::now();
        } else if self.last.elapsed() >= KEEPALIVE_GAP {
            rig.keepalive();
            self.seen = rig.heartbeats_sent();
            self.last = Instant::now();
        }
    }
}

/// The clock decided before the first tick: what was asked, unless it is `auto`.
pub(super) fn decided_up_front(cfg: &RunConfig) -> Option<ClockDecision> {
    let used = match cfg.clock {
        ClockChoice::Lockstep => ClockMode::Lockstep,
        ClockChoice::Realtime => ClockMode::Realtime,
        _ => return None,
    };
    Some(ClockDecision {
        requested: cfg.clock,
        used,
        speed: cfg.speed,
        at_sim_s: 0.0,
        reason: "asked for".into(),
    })
}

/// Paced: the state of `t_us` leaves when the clock reaches it; until then the FSW's
/// messages are applied as they come.
pub(super) fn wait_for_clock(
    rig: &mut Rig,
    clock: &PacedClock,
    t_us: SimTimeUs,
    keep: &mut Keepalive,
) {
    let due = Duration::from_micros(t_us);
    loop {
        let rem = clock.wall_until(due);
        if rem.is_zero() {
            return;
        }
        rig.poll_link(rem.min(Duration::from_millis(5)));
        keep.tick(rig);
    }
}

/// Lockstep: applies the FSW's messages until it has acknowledged the state stamped
/// `awaited_ms`; an end reason if it exits, Ctrl-C comes, or the watchdog runs out.
pub(super) fn await_ack(
    rig: &mut Rig,
    awaited_ms: u32,
    fsw: &mut Option<FswProcess>,
    cfg: &RunConfig,
    keep: &mut Keepalive,
) -> Option<EndReason> {
    let wait = Instant::now();
    loop {
        rig.poll_link(Duration::ZERO);
        if rig.acknowledged(awaited_ms) {
            return None;
        }
        // The other conditions wait for the end of the spin: looking for the FSW's exit
        // is a syscall, and an answer usually comes first.
        if wait.elapsed() < SPIN_WINDOW {
            std::thread::yield_now();
            continue;
        }
        if let Some(r) = fsw.as_mut().and_then(fsw_end) {
            return Some(r);
        }
        if signals::stop_requested() {
            return Some(EndReason::Interrupted);
        }
        if wait.elapsed() > cfg.stall_timeout {
            return Some(EndReason::FswStalled);
        }
        keep.tick(rig);
        // Returns on the first bytes: the wait is as short as the FSW's answer.
        rig.poll_link(POLL_SLICE);
    }
}

/// What the first state showed of the flight software.
pub(super) enum Probe {
    /// It answered the state of t = 0 with stamp 0 — also what a client that stamps
    /// nothing sends (pymavlink users pass 0): decide at the next state.
    Provisional,
    /// It answered with the state's stamp: lockstep.
    Lockstep(ClockDecision),
    /// It did not, or stamped its own clock: paced.
    Paced(ClockDecision),
    /// The run ends (the FSW exited, Ctrl-C).
    End(EndReason),
}

/// `auto`: waits up to `cfg.clock_probe` for a trusted answer to the state stamped
/// `awaited_ms` (sent at sim time `t_us`). A stamp the link distrusts (the FSW's own
/// clock) decides at once.
pub(super) fn probe(
    rig: &mut Rig,
    awaited_ms: u32,
    t_us: SimTimeUs,
    fsw: &mut Option<FswProcess>,
    cfg: &RunConfig,
    keep: &mut Keepalive,
) -> Probe {
    let wait = Instant::now();
    let (untrusted_before, _) = rig.untrusted_acks();
    let decision = |used, reason: String| ClockDecision {
        requested: ClockChoice::Auto,
        used,
        speed: cfg.speed,
        at_sim_s: seconds(t_us),
        reason,
    };
    loop {
        rig.poll_link(Duration::ZERO);
        if rig.acknowledged(awaited_ms) && awaited_ms == 0 {
            return Probe::Provisional;
        }
        if rig.acknowledged(awaited_ms) {
            return Probe::Lockstep(decision(
                ClockMode::Lockstep,
                format!(
                    "the flight software answered the state of t = {:.2} s with its stamp \
                     after {} ms: it follows the lockstep rule",
                    seconds(t_us),
                    wait.elapsed().as_millis()
                ),
            ));
        }
        let (untrusted, first) = rig.untrusted_acks();
        if untrusted > untrusted_before {
            let what = first.map_or_else(String::new, |f| {
                format!(" ({} stamped {} ms: {})", f.message, f.stamp_ms, f.why)
            });
            return Probe::Paced(decision(
                ClockMode::Realtime,
                format!(
                    "the flight software stamps its messages with its own clock{what}: it \
                     does not follow the lockstep rule, so it flies on paced time"
                ),
            ));
        }
        if let Some(r) = fsw.as_mut().and_then(fsw_end) {
            return Probe::End(r);
        }
        if signals::stop_requested() {
            return Probe::End(EndReason::Interrupted);
        }
        if wait.elapsed() > cfg.clock_probe {
            return Probe::Paced(decision(
                ClockMode::Realtime,
                format!(
                    "no answer stamped with the state of t = {:.2} s within {:.1} s ({} \
                     messages received): the flight software runs on its own clock, so it \
                     flies on paced time",
                    seconds(t_us),
                    cfg.clock_probe.as_secs_f64(),
                    rig.messages_received()
                ),
            ));
        }
        keep.tick(rig);
        rig.poll_link(POLL_SLICE);
    }
}

/// The FSW's exit as an end reason (exit 0 before the end is "exited early").
pub(super) fn fsw_end(f: &mut FswProcess) -> Option<EndReason> {
    f.try_exit().map(|s| {
        if s.success() {
            EndReason::FswExitedEarly
        } else {
            EndReason::FswCrashed
        }
    })
}
