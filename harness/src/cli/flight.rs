//! The options of how each run is flown that `suite` and `campaign run` share: the
//! flight software, the clock, the autopilot posed as, the watchdogs, the faults and
//! how many runs at once; and the partition both take.

use std::time::Duration;

use crate::suite::{Partition, SuiteConfig};

use super::clock::ClockArgs;
use super::faults::FaultArgs;
use super::run::{default_fsw, seconds};

/// `-j`, `--fsw`, the clock options, `--autopilot`, the watchdogs and the faults.
#[derive(clap::Args)]
pub struct FlightArgs {
    /// Runs flown at the same time (default: the number of cores).
    #[arg(short = 'j', long)]
    pub jobs: Option<usize>,
    /// Flight software command line; placeholders {rs400} {baud} {mavlink} {scene}
    /// (default: the bundled `saa fly` next to skybench).
    #[arg(long)]
    pub fsw: Option<String>,
    #[command(flatten)]
    pub clock: ClockArgs,
    /// The autopilot the bench poses as: px4 (MAV_AUTOPILOT_PX4, PX4 modes and
    /// parameters) or ardupilot (ArduPlane).
    #[arg(long, value_parser = super::clock::parse_autopilot, default_value = "px4")]
    pub autopilot: skybench::link::Autopilot,
    /// Lockstep watchdog: seconds to wait for one answer before "stalled".
    #[arg(long, default_value_t = 5.0)]
    pub stall_timeout: f64,
    /// Seconds to wait for the FSW's first MAVLink message.
    #[arg(long, default_value_t = 10.0)]
    pub connect_timeout: f64,
    #[command(flatten)]
    pub faults: FaultArgs,
}

impl FlightArgs {
    /// Checks what needs no scene: a bad `--fault` or clock option is the user's input
    /// error, refused before anything runs. `Err` is the message to print (exit 2).
    pub fn check(&self) -> Result<(), String> {
        self.faults.check().map_err(|e| skybench::error_chain(&e))?;
        self.clock.check()
    }

    /// The suite configuration of these options: the flight software resolved (the
    /// bundled `saa fly` if none is given), the progress bar on. `Err` is the message to
    /// print (exit 2): `-j 0`, a bad timeout, no bundled flight software.
    pub fn suite_config(&self) -> Result<SuiteConfig, String> {
        if self.jobs == Some(0) {
            return Err("-j 0: expected at least one job".into());
        }
        let fsw_command = match &self.fsw {
            Some(c) => c.clone(),
            None => default_fsw().map_err(|e| format!("{e:#}"))?,
        };
        let timeout = |what, s| seconds(what, s).map_err(|e| format!("skybench: error: {e:#}"));
        let mut cfg = SuiteConfig {
            fsw_command,
            autopilot: self.autopilot,
            clock: self.clock.fixed_choice(),
            speed: self.clock.speed,
            timesync: self.clock.timesync,
            clock_probe: Duration::from_secs_f64(self.clock.clock_probe),
            stall_timeout: timeout("stall-timeout", self.stall_timeout)?,
            connect_timeout: timeout("connect-timeout", self.connect_timeout)?,
            progress: true,
            fault_overrides: self.faults.settings(),
            ..SuiteConfig::default()
        };
        if let Some(j) = self.jobs {
            cfg.jobs = j;
        }
        Ok(cfg)
    }
}

/// `--partition K/N` (none: the whole list). `Err` is the message to print (exit 2).
pub fn parse_partition(arg: Option<&str>) -> Result<Option<Partition>, String> {
    arg.map(str::parse::<Partition>)
        .transpose()
        .map_err(|e| skybench::error_chain(&e))
}
