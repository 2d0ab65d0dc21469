//! `saa fly`: the command line of the reference flight software (the work is
//! in `skybench_saa::fly`).

use std::path::PathBuf;
use std::process::ExitCode;

use skybench_saa::fly::avoid::{AvoidConfig, Strategy};
use skybench_saa::fly::mapper::Mount;
use skybench_saa::fly::{FlyConfig, run};

/// Arguments of `saa fly`.
#[derive(clap::Args)]
pub struct FlyArgs {
    /// The range finder's serial device (a real port or the bench's pty).
    #[arg(long)]
    rs400: PathBuf,
    /// Its baud rate (8N1).
    #[arg(long, default_value_t = 9600)]
    baud: u32,
    /// MAVLink address: udpin:HOST:PORT, udpout:HOST:PORT, tcpin:…, tcpout:….
    #[arg(long)]
    mavlink: String,
    /// Avoidance strategy: pattern (the paper's TCAS-like turn and Bézier) or astar.
    #[arg(long, default_value = "pattern", value_parser = parse_strategy)]
    strategy: Strategy,
    /// Also write the decisions as JSON lines to this file.
    #[arg(long)]
    log: Option<PathBuf>,
    /// Mount angle α of eq. (5), degrees (beam elevation above the nose).
    #[arg(long, default_value_t = 0.0, allow_hyphen_values = true)]
    mount_alpha_deg: f64,
    /// Mount angle β of eq. (5), degrees (beam azimuth, to the right).
    #[arg(long, default_value_t = 0.0, allow_hyphen_values = true)]
    mount_beta_deg: f64,
    /// Lever arm reference point → exit aperture, body FRD, metres: x,y,z.
    #[arg(long, default_value = "0,0,0", value_parser = parse_vec3, allow_hyphen_values = true)]
    lever_arm: [f64; 3],
    /// Occupancy grid resolution, metres.
    #[arg(long, default_value_t = 2.0)]
    resolution_m: f64,
    /// Design safety time for plans, seconds (the pass mark is 2 s).
    #[arg(long, default_value_t = 2.6)]
    safety_s: f64,
    /// Exit when the bench has been silent this long, seconds.
    #[arg(long, default_value_t = 10.0)]
    bench_timeout_s: f64,
}

fn parse_strategy(s: &str) -> Result<Strategy, String> {
    match s {
        "pattern" => Ok(Strategy::Pattern),
        "astar" => Ok(Strategy::Astar),
        _ => Err(format!("strategy {s:?}: expected pattern or astar")),
    }
}

fn parse_vec3(s: &str) -> Result<[f64; 3], String> {
    let v: Vec<f64> = s
        .split(',')
        .map(|p| p.trim().parse::<f64>())
        .collect::<Result<_, _>>()
        .map_err(|e| format!("lever arm {s:?}: {e}"))?;
    match v.as_slice() {
        [x, y, z] if v.iter().all(|c| c.is_finite()) => Ok([*x, *y, *z]),
        _ => Err(format!(
            "lever arm {s:?}: expected three finite numbers x,y,z"
        )),
    }
}

/// Runs `saa fly`; 0 on a signal, 1 when the bench went away or a device failed.
pub fn run_cmd(args: FlyArgs) -> anyhow::Result<ExitCode> {
    if !(args.resolution_m.is_finite() && args.resolution_m > 0.0) {
        anyhow::bail!("--resolution-m must be > 0, got {}", args.resolution_m);
    }
    if !(args.safety_s.is_finite() && args.safety_s > 0.0) {
        anyhow::bail!("--safety-s must be > 0, got {}", args.safety_s);
    }
    let base = FlyConfig::new(args.rs400, args.baud, args.mavlink);
    let cfg = FlyConfig {
        log: args.log,
        mount: Mount {
            alpha_rad: args.mount_alpha_deg.to_radians(),
            beta_rad: args.mount_beta_deg.to_radians(),
            lever_arm: args.lever_arm,
        },
        resolution_m: args.resolution_m,
        bench_timeout_s: args.bench_timeout_s,
        avoid: AvoidConfig {
            strategy: args.strategy,
            safety_s: args.safety_s,
            ..base.avoid
        },
        ..base
    };
    match run(&cfg) {
        Ok(()) => Ok(ExitCode::SUCCESS),
        Err(e) => {
            // `{:#}` prints the cause chain (the errors keep their causes in `source()`).
            eprintln!("saa fly: error: {:#}", anyhow::Error::from(e));
            Ok(ExitCode::from(1))
        }
    }
}
