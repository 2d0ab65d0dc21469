//! The clock a closed loop runs on. Three ideas, kept apart:
//!
//! - [`ClockChoice`] (in [`crate::time`], since scenes name it) is what the user asked for: `auto` (the default), `lockstep`
//!   or `realtime`. `auto` is decided from what the flight software does at the
//!   first state (see `docs/closed-loop.md`, "Choosing the clock").
//! - [`ClockMode`] is what the rig does: the loop drives the RS400 line itself
//!   (lockstep: a tick advances when the flight software has answered), or a
//!   paced thread does against the wall clock.
//! - [`PacedClock`] is the wall clock of a paced run: sim time = offset + wall
//!   time since its epoch × `speed` (ArduPilot SITL's `--speedup`), shared by the
//!   loop and the line thread so both agree on "now".

use std::time::{Duration, Instant};

use serde::Serialize;

use crate::rs400::Clock;
pub use crate::time::{ClockChoice, SPEED_RANGE, check_speed};

/// How the line is driven: by the loop, or paced by its own thread against the wall clock.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
#[non_exhaustive]
pub enum ClockMode {
    /// Paced against the wall clock (at the rig's speed; 1× is the only speed for a
    /// real flight computer).
    Realtime,
    /// A tick advances only after the FSW acknowledged the last state.
    Lockstep,
}

impl ClockMode {
    /// The mode's name on the command line and in the evidence (`realtime`, `lockstep`).
    pub fn name(self) -> &'static str {
        match self {
            ClockMode::Realtime => "realtime",
            ClockMode::Lockstep => "lockstep",
        }
    }
}

/// How the rig starts for a choice: a paced line for `realtime`, the loop's line
/// otherwise (`auto` starts like lockstep and may switch to paced at its first state).
pub fn initial_mode(choice: ClockChoice) -> ClockMode {
    match choice {
        ClockChoice::Realtime => ClockMode::Realtime,
        _ => ClockMode::Lockstep,
    }
}

/// The wall clock of a paced run, in sim time: `offset + (wall − epoch) × speed`.
#[derive(Debug, Clone, Copy)]
pub struct PacedClock {
    epoch: Instant,
    offset: Duration,
    speed: f64,
}

/// Below this much wall time left, [`PacedClock::sleep_until`] spins instead of sleeping.
const SPIN_WINDOW: Duration = Duration::from_micros(200);

impl PacedClock {
    /// A clock reading `at` now and running `speed` times as fast as the wall clock.
    pub fn starting_at(at: Duration, speed: f64) -> PacedClock {
        PacedClock {
            epoch: Instant::now(),
            offset: at,
            speed: if speed.is_finite() && speed > 0.0 {
                speed
            } else {
                1.0
            },
        }
    }

    /// Sim seconds per wall second.
    pub fn speed(&self) -> f64 {
        self.speed
    }

    /// Wall time left until the clock reads `t` (zero if it already does).
    pub fn wall_until(&self, t: Duration) -> Duration {
        let now = self.now();
        t.checked_sub(now)
            .map_or(Duration::ZERO, |d| d.div_f64(self.speed))
    }
}

impl Clock for PacedClock {
    fn now(&self) -> Duration {
        self.offset + self.epoch.elapsed().mul_f64(self.speed)
    }

    fn sleep_until(&self, t: Duration) {
        loop {
            let rem = self.wall_until(t);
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

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn paced_clock_starts_at_its_offset_and_runs_at_its_speed() {
        let c = PacedClock::starting_at(Duration::from_secs(5), 10.0);
        assert!(c.now() >= Duration::from_secs(5));
        let wall = c.wall_until(Duration::from_secs(6));
        // One sim second at 10× is at most a tenth of a wall second.
        assert!(wall <= Duration::from_millis(100), "{wall:?}");
        c.sleep_until(Duration::from_secs(5) + Duration::from_millis(50));
        assert!(c.now() >= Duration::from_secs(5) + Duration::from_millis(50));
        assert_eq!(c.wall_until(Duration::from_secs(1)), Duration::ZERO);
    }

    #[test]
    fn bad_speeds_fall_back_or_are_refused() {
        assert_eq!(
            PacedClock::starting_at(Duration::ZERO, f64::NAN).speed(),
            1.0
        );
        assert!(check_speed(0.0).is_err());
        assert!(check_speed(f64::INFINITY).is_err());
        assert!(check_speed(1e9).is_err());
        assert_eq!(check_speed(4.0), Ok(4.0));
    }

    #[test]
    fn choices_name_themselves_and_start_the_right_line() {
        assert_eq!(ClockChoice::default(), ClockChoice::Auto);
        assert_eq!(initial_mode(ClockChoice::Auto), ClockMode::Lockstep);
        assert_eq!(initial_mode(ClockChoice::Realtime), ClockMode::Realtime);
        assert_eq!(ClockChoice::Lockstep.name(), "lockstep");
    }
}
