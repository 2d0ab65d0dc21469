//! The clock options `run` and `suite` share (`--clock`, `--speed`, `--timesync`,
//! `--clock-probe`), layered over a scene's `[bench]` table.

use std::time::Duration;

use crate::runner::RunConfig;
use skybench::scene::BenchSettings;
use skybench::time::{ClockChoice, check_speed};

/// `--autopilot px4|ardupilot`: the autopilot the vehicle link poses as.
pub fn parse_autopilot(s: &str) -> Result<skybench::link::Autopilot, String> {
    skybench::link::Autopilot::parse(s)
        .ok_or_else(|| format!("{s:?}: expected px4 or ardupilot (ArduPlane)"))
}

/// Clock choice on the command line.
#[derive(Clone, Copy, Debug, PartialEq, Eq, clap::ValueEnum)]
pub enum Clock {
    /// Lockstep for a flight software that follows the lockstep rule, paced time
    /// otherwise — decided at the first state and stated in the output (the default).
    Auto,
    /// Paced to the wall clock (at --speed; a real flight computer runs at 1).
    Realtime,
    /// The bench waits for the FSW's answer to each state (deterministic, fast).
    Lockstep,
}

impl From<Clock> for ClockChoice {
    fn from(c: Clock) -> Self {
        match c {
            Clock::Auto => ClockChoice::Auto,
            Clock::Realtime => ClockChoice::Realtime,
            Clock::Lockstep => ClockChoice::Lockstep,
        }
    }
}

/// `--clock`, `--speed`, `--timesync`, `--clock-probe`.
#[derive(clap::Args, Debug, Clone)]
pub struct ClockArgs {
    /// Clock (default: the scene's `[bench] clock`, else auto).
    #[arg(long, value_enum)]
    pub clock: Option<Clock>,
    /// Paced runs: sim seconds per wall second, 0.01–1000 (ArduPilot SITL's --speedup;
    /// default: the scene's `[bench] speed`, else 1).
    #[arg(long, value_name = "K")]
    pub speed: Option<f64>,
    /// Send a TIMESYNC request with every state and count the FSW's replies as lockstep
    /// acknowledgements (for a flight software whose MAVLink library answers TIMESYNC).
    #[arg(long)]
    pub timesync: bool,
    /// auto: seconds to wait for a stamped answer to the first state before pacing.
    #[arg(long, value_name = "S", default_value_t = 2.0)]
    pub clock_probe: f64,
}

impl ClockArgs {
    /// Checks the options that do not depend on a scene (a bad value is the user's
    /// input error: exit 2 before anything runs).
    pub fn check(&self) -> Result<(), String> {
        if let Some(k) = self.speed {
            check_speed(k).map_err(|why| format!("--speed {k}: {why}"))?;
        }
        if !(self.clock_probe.is_finite() && self.clock_probe > 0.0 && self.clock_probe <= 600.0) {
            return Err(format!(
                "--clock-probe {}: expected seconds between 0 and 600",
                self.clock_probe
            ));
        }
        Ok(())
    }

    /// The options over the scene's `[bench]` settings, into `cfg`.
    pub fn apply(&self, scene: &BenchSettings, cfg: &mut RunConfig) {
        cfg.clock = self
            .clock
            .map(ClockChoice::from)
            .or(scene.clock)
            .unwrap_or_default();
        cfg.speed = self.speed.or(scene.speed).unwrap_or(1.0);
        cfg.timesync = self.timesync || scene.timesync.unwrap_or(false);
        cfg.clock_probe = Duration::from_secs_f64(self.clock_probe);
    }

    /// The clock every run of a suite will ask for, if the command line fixes it.
    pub fn fixed_choice(&self) -> Option<ClockChoice> {
        self.clock.map(ClockChoice::from)
    }
}
