//! Point-mass kinematics of the paper's eq. (1)–(4): integrating the state exactly
//! (circular arcs), the vehicle's limits and the inner loops
//! (turn-rate lag, heading/course law, altitude hold, airspeed).

use std::f64::consts::FRAC_PI_2;

use thiserror::Error;

use crate::scene::{Vec3, Vehicle, Wind};

use super::command::{FlightCommand, Lateral, Vertical};
use super::guidance::wrap_pi;
use super::state::AirframeState;
use super::wind::{GUST_GRID_S, WindField};

/// Standard gravity, m/s² (for the coordinated-turn bank angle).
pub const STANDARD_GRAVITY: f64 = 9.806_65;

/// Below this |ω·Δt| (radians) the arc uses its Taylor series (no 0/0, no cancellation).
const SERIES_BELOW_RAD: f64 = 1e-3;

/// A step remainder within this of a grid boundary counts as reaching it, seconds;
/// absorbs the rounding of callers' accumulated times.
const GRID_SNAP_S: f64 = 1e-9;

/// Gains of the inner loops; the defaults are documented in `docs/airframe.md`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct AirframeConfig {
    /// Heading/course gain k in ω = clamp(k·Δψ, ±ω_max), 1/s; capped at 1/(4·τ_lag)
    /// so that law + lag stay critically damped or slower (no overshoot).
    pub heading_gain_per_s: f64,
    /// Altitude-hold gain k_z in sin γ = k_z·(z − z_target)/V, 1/s.
    pub altitude_gain_per_s: f64,
    /// Magnitude of the airspeed change rate toward an airspeed target, m/s².
    pub airspeed_accel_mps2: f64,
}

impl Default for AirframeConfig {
    fn default() -> Self {
        Self {
            heading_gain_per_s: 1.0,
            altitude_gain_per_s: 0.5,
            airspeed_accel_mps2: 1.0,
        }
    }
}

/// Invalid vehicle parameters, named by their scene field.
#[derive(Debug, Clone, PartialEq, Error)]
pub enum AirframeError {
    /// A vehicle parameter is out of its domain.
    #[error("airframe: vehicle.{field} = {value}: {reason}")]
    Vehicle {
        /// Name of the field in the scene's `[vehicle]` table.
        field: &'static str,
        /// The offending value.
        value: f64,
        /// What is wrong with it.
        reason: &'static str,
    },
}

/// Limits copied from the [`Vehicle`], sanitised so no clamp can panic.
#[derive(Debug, Clone, Copy)]
struct Limits {
    max_turn_rps: f64,
    climb: (f64, f64),
    airspeed: (f64, f64),
    turn_lag_s: f64,
}

/// The simulated aircraft: state, limits, inner loops and wind.
#[derive(Debug, Clone)]
pub struct Airframe {
    state: AirframeState,
    limits: Limits,
    config: AirframeConfig,
    wind: WindField,
    /// Index of the current 10 ms grid cell (gust updates and lag sub-steps align to it).
    cell: u64,
    /// Time elapsed inside the current cell, seconds, in [0, GUST_GRID_S).
    cell_elapsed_s: f64,
    /// Airspeed flown when a command gives none (FW_AIRSPD_TRIM); `None` holds the current one.
    cruise_mps: Option<f64>,
}

/// `x` limited to [lo, hi] without `f64::clamp`'s panics (lo ≤ hi is ensured by callers;
/// a NaN `x` comes out as `lo`).
fn limit(x: f64, lo: f64, hi: f64) -> f64 {
    if x.is_nan() { lo } else { x.max(lo).min(hi) }
}

/// A finite value or the fallback.
fn finite_or(x: f64, fallback: f64) -> f64 {
    if x.is_finite() { x } else { fallback }
}

/// Ordered finite pair, non-finite ends replaced.
fn ordered(pair: (f64, f64), fallback: (f64, f64)) -> (f64, f64) {
    let a = finite_or(pair.0, fallback.0);
    let b = finite_or(pair.1, fallback.1);
    if a <= b { (a, b) } else { (b, a) }
}

/// Horizontal displacement (Δx north, Δy east) over `dt_s` at horizontal speed
/// `speed_mps`, starting at heading `heading_rad` and turning at the constant rate
/// `omega_rps`: the exact circular arc Δx = (V/ω)(sin(χ+ωΔt) − sin χ),
/// Δy = (V/ω)(cos χ − cos(χ+ωΔt)), a straight line as ω → 0.
///
/// Written as V·Δt·[cos χ·S − sin χ·C, sin χ·S + cos χ·C] with S = sin a / a and
/// C = (1 − cos a)/a = 2 sin²(a/2)/a, a = ωΔt, which has no cancellation; for
/// |a| < 1e-3 S and C come from their Taylor series.
pub fn arc_displacement(speed_mps: f64, heading_rad: f64, omega_rps: f64, dt_s: f64) -> (f64, f64) {
    let a = omega_rps * dt_s;
    let (s, c) = if a.abs() < SERIES_BELOW_RAD {
        let a2 = a * a;
        (
            1.0 - a2 / 6.0 * (1.0 - a2 / 20.0),
            a / 2.0 * (1.0 - a2 / 12.0 * (1.0 - a2 / 30.0)),
        )
    } else {
        let half = (a / 2.0).sin();
        (a.sin() / a, 2.0 * half * half / a)
    };
    let (sh, ch) = heading_rad.sin_cos();
    let l = speed_mps * dt_s;
    (l * (ch * s - sh * c), l * (sh * s + ch * c))
}

/// Exact first-order lag over `h` seconds: returns (rate at the end, heading change).
/// ω(t) = ω_c + (ω₀ − ω_c)·e^(−t/τ), Δψ = ω_c·h + (ω₀ − ω_c)·τ·(1 − e^(−h/τ)).
fn lag(omega0: f64, omega_c: f64, tau_s: f64, h: f64) -> (f64, f64) {
    if tau_s <= 0.0 {
        return (omega_c, omega_c * h);
    }
    let x = h / tau_s;
    let decay = (-x).exp();
    // 1 − e^(−x) without cancellation for small x.
    let one_minus = -(-x).exp_m1();
    (
        omega_c + (omega0 - omega_c) * decay,
        omega_c * h + (omega0 - omega_c) * tau_s * one_minus,
    )
}

/// Replace non-finite command values by "hold" values so bad setpoints cannot poison the state.
fn sanitise(cmd: &FlightCommand) -> FlightCommand {
    let lateral = match cmd.lateral {
        Lateral::TurnRate { rps } if rps.is_finite() => cmd.lateral,
        Lateral::Heading { rad } | Lateral::Course { rad } if rad.is_finite() => cmd.lateral,
        _ => Lateral::TurnRate { rps: 0.0 },
    };
    let vertical = match cmd.vertical {
        Vertical::Altitude { z_m: v }
        | Vertical::ClimbAngle { rad: v }
        | Vertical::ClimbRate { up_mps: v }
            if v.is_finite() =>
        {
            cmd.vertical
        }
        _ => Vertical::ClimbAngle { rad: 0.0 },
    };
    let airspeed_mps = cmd.airspeed_mps.filter(|v| v.is_finite());
    FlightCommand {
        lateral,
        vertical,
        airspeed_mps,
    }
}

impl Airframe {
    /// An aircraft at the vehicle's initial state in the given wind; `seed` seeds the gusts.
    /// Out-of-domain vehicle values are sanitised (see [`Airframe::check_vehicle`] to reject them).
    pub fn new(vehicle: &Vehicle, wind: &Wind, seed: u64) -> Self {
        Self::with_config(vehicle, wind, seed, AirframeConfig::default())
    }

    /// As [`Airframe::new`] with explicit inner-loop gains.
    pub fn with_config(vehicle: &Vehicle, wind: &Wind, seed: u64, config: AirframeConfig) -> Self {
        let airspeed = ordered(vehicle.airspeed_range_mps, (0.0, 0.0));
        let airspeed = (airspeed.0.max(0.0), airspeed.1.max(0.0));
        let limits = Limits {
            max_turn_rps: finite_or(vehicle.max_turn_rate_rps, 0.0).abs(),
            climb: ordered(vehicle.climb_angle_limits_rad, (0.0, 0.0)),
            airspeed,
            turn_lag_s: finite_or(vehicle.turn_lag_s, 0.0).max(0.0),
        };
        let config = AirframeConfig {
            heading_gain_per_s: finite_or(config.heading_gain_per_s, 1.0).abs(),
            altitude_gain_per_s: finite_or(config.altitude_gain_per_s, 0.5).abs(),
            airspeed_accel_mps2: finite_or(config.airspeed_accel_mps2, 1.0).abs(),
        };
        let position = if vehicle.position.iter().all(|c| c.is_finite()) {
            vehicle.position
        } else {
            Vec3::zeros()
        };
        let v0 = limit(
            finite_or(vehicle.airspeed_mps, airspeed.0),
            airspeed.0,
            airspeed.1,
        );
        let wind = WindField::new(wind, seed);
        let mut af = Self {
            state: AirframeState {
                t_s: 0.0,
                position,
                heading_rad: wrap_pi(finite_or(vehicle.heading_rad, 0.0)),
                climb_rad: limit(0.0, limits.climb.0, limits.climb.1),
                turn_rate_rps: 0.0,
                airspeed_mps: v0,
                ground_velocity: Vec3::zeros(),
                bank_rad: 0.0,
            },
            limits,
            config,
            wind,
            cell: 0,
            cell_elapsed_s: 0.0,
            cruise_mps: None,
        };
        af.update_derived();
        af
    }

    /// Check the vehicle's parameters; the error names the offending field.
    pub fn check_vehicle(vehicle: &Vehicle) -> Result<(), AirframeError> {
        let bad = |field, value, reason| {
            Err(AirframeError::Vehicle {
                field,
                value,
                reason,
            })
        };
        let (vmin, vmax) = vehicle.airspeed_range_mps;
        let (gmin, gmax) = vehicle.climb_angle_limits_rad;
        if !(vmin.is_finite() && vmin > 0.0) {
            return bad("airspeed_range.min", vmin, "must be finite and > 0");
        }
        if !(vmax.is_finite() && vmax >= vmin) {
            return bad(
                "airspeed_range.max",
                vmax,
                "must be finite and ≥ the minimum",
            );
        }
        if !(vmin..=vmax).contains(&vehicle.airspeed_mps) {
            return bad(
                "airspeed",
                vehicle.airspeed_mps,
                "must lie within airspeed_range",
            );
        }
        if !(vehicle.max_turn_rate_rps.is_finite() && vehicle.max_turn_rate_rps >= 0.0) {
            return bad(
                "max_turn_rate",
                vehicle.max_turn_rate_rps,
                "must be finite and ≥ 0",
            );
        }
        if !(gmin > -FRAC_PI_2 && gmin <= 0.0) {
            return bad("climb_angle_limits.min", gmin, "must be in (−90°, 0]");
        }
        if !(0.0..FRAC_PI_2).contains(&gmax) {
            return bad("climb_angle_limits.max", gmax, "must be in [0, 90°)");
        }
        if !(vehicle.turn_lag_s.is_finite() && vehicle.turn_lag_s >= 0.0) {
            return bad("turn_lag", vehicle.turn_lag_s, "must be finite and ≥ 0");
        }
        if !vehicle.heading_rad.is_finite() {
            return bad("heading", vehicle.heading_rad, "must be finite");
        }
        if let Some(c) = vehicle.position.iter().find(|c| !c.is_finite()) {
            return bad("position", *c, "must be finite");
        }
        Ok(())
    }

    /// The current state.
    pub fn state(&self) -> &AirframeState {
        &self.state
    }

    /// The wind field (mean and current gust).
    pub fn wind(&self) -> &WindField {
        &self.wind
    }

    /// Turn-rate limit in use, rad/s.
    pub fn max_turn_rate_rps(&self) -> f64 {
        self.limits.max_turn_rps
    }

    /// Time constant of the turn-rate lag in use, seconds.
    pub fn turn_lag_s(&self) -> f64 {
        self.limits.turn_lag_s
    }

    /// Effective heading gain k = min(k_config, 1/(4·τ_lag)), 1/s.
    pub fn heading_gain_per_s(&self) -> f64 {
        let k = self.config.heading_gain_per_s;
        if self.limits.turn_lag_s > 0.0 {
            k.min(0.25 / self.limits.turn_lag_s)
        } else {
            k
        }
    }

    /// Advance the aircraft by `dt_s` seconds flying `cmd`. A non-finite or
    /// non-positive `dt_s` does nothing; non-finite command values mean "hold"
    /// (zero turn rate, level flight, current airspeed).
    ///
    /// With no turn-rate lag (or the lag settled), a turn-rate command, a
    /// climb-angle command and the airspeed on target, the whole step is one
    /// exact arc. Otherwise the step is cut at the 10 ms grid and each piece
    /// is an exact arc at the piece's mean turn rate (the lag itself is solved
    /// exactly, so headings and rates at piece ends are exact).
    pub fn step(&mut self, cmd: &FlightCommand, dt_s: f64) {
        if !(dt_s.is_finite() && dt_s > 0.0) {
            return;
        }
        let cmd = sanitise(cmd);
        if let Some(omega) = self.steady_turn_rate(&cmd) {
            self.steady_step(&cmd, omega, dt_s);
        } else {
            let mut remaining = dt_s;
            while remaining > 0.0 {
                let (h, completes) = self.next_segment(remaining);
                self.substep(&cmd, h);
                self.finish_segment(h, completes);
                remaining = if completes && remaining - h <= GRID_SNAP_S {
                    0.0
                } else {
                    remaining - h
                };
            }
        }
        self.update_derived();
    }

    /// The constant turn rate of a step that is a single exact arc, if it is one.
    fn steady_turn_rate(&self, cmd: &FlightCommand) -> Option<f64> {
        let Lateral::TurnRate { rps } = cmd.lateral else {
            return None;
        };
        let Vertical::ClimbAngle { .. } = cmd.vertical else {
            return None;
        };
        let omega = limit(rps, -self.limits.max_turn_rps, self.limits.max_turn_rps);
        let lag_settled = self.limits.turn_lag_s == 0.0 || self.state.turn_rate_rps == omega;
        let speed_settled = self
            .speed_command(cmd)
            .is_none_or(|v| self.airspeed_target(v) == self.state.airspeed_mps);
        (lag_settled && speed_settled).then_some(omega)
    }

    /// One exact arc over the whole step; the wind is integrated cell by cell.
    fn steady_step(&mut self, cmd: &FlightCommand, omega: f64, dt_s: f64) {
        let Vertical::ClimbAngle { rad } = cmd.vertical else {
            return;
        };
        let gamma = limit(rad, self.limits.climb.0, self.limits.climb.1);
        let v = self.state.airspeed_mps;
        let (dx, dy) = arc_displacement(v * gamma.cos(), self.state.heading_rad, omega, dt_s);
        let mut wind_disp = Vec3::zeros();
        let mut remaining = dt_s;
        while remaining > 0.0 {
            let (h, completes) = self.next_segment(remaining);
            wind_disp += self.wind.current() * h;
            self.finish_segment(h, completes);
            remaining = if completes && remaining - h <= GRID_SNAP_S {
                0.0
            } else {
                remaining - h
            };
        }
        let s = &mut self.state;
        s.position += Vec3::new(dx, dy, -v * gamma.sin() * dt_s) + wind_disp;
        s.heading_rad = wrap_pi(s.heading_rad + omega * dt_s);
        s.turn_rate_rps = omega;
        s.climb_rad = gamma;
    }

    /// Length of the next piece of a step of `remaining` seconds and whether it
    /// completes the current grid cell.
    fn next_segment(&self, remaining: f64) -> (f64, bool) {
        let left = GUST_GRID_S - self.cell_elapsed_s;
        if remaining > left + GRID_SNAP_S {
            (left, true)
        } else if remaining >= left - GRID_SNAP_S {
            (remaining, true)
        } else {
            (remaining, false)
        }
    }

    /// Account for a piece of `h` seconds on the clock and the gust grid.
    fn finish_segment(&mut self, h: f64, completes: bool) {
        if completes {
            self.cell += 1;
            self.cell_elapsed_s = 0.0;
            self.wind.advance_cell();
        } else {
            self.cell_elapsed_s += h;
        }
        // Time from the cell count, so many small steps do not accumulate rounding.
        self.state.t_s = self.cell as f64 * GUST_GRID_S + self.cell_elapsed_s;
    }

    /// Airspeed target clamped to the vehicle's range.
    fn airspeed_target(&self, v: f64) -> f64 {
        limit(v, self.limits.airspeed.0, self.limits.airspeed.1)
    }

    /// Climb angle for a vertical command at airspeed `v`, limited.
    fn climb_angle(&self, vertical: Vertical, v: f64) -> f64 {
        let sin_gamma = |s: f64| {
            if v > 1e-6 {
                limit(s / v, -1.0, 1.0).asin()
            } else {
                0.0
            }
        };
        let gamma = match vertical {
            Vertical::ClimbAngle { rad } => rad,
            Vertical::ClimbRate { up_mps } => sin_gamma(up_mps),
            // ż = −V sin γ = −k_z (z − z_t): a first-order approach, no overshoot
            // while k_z·Δt < 1 (Δt ≤ 10 ms here).
            Vertical::Altitude { z_m } => {
                sin_gamma(self.config.altitude_gain_per_s * (self.state.position.z - z_m))
            }
        };
        limit(gamma, self.limits.climb.0, self.limits.climb.1)
    }

    /// Commanded (limited) turn rate for a lateral command.
    fn turn_command(&self, lateral: Lateral, horizontal_speed: f64) -> f64 {
        let w = self.limits.max_turn_rps;
        let toward =
            |target: f64| self.heading_gain_per_s() * wrap_pi(target - self.state.heading_rad);
        let raw = match lateral {
            Lateral::TurnRate { rps } => rps,
            Lateral::Heading { rad } => toward(rad),
            Lateral::Course { rad } => {
                // Crab into the mean wind: V_h·sin(ψ − χ) = −w_cross.
                let m = self.wind.mean();
                let cross = -rad.sin() * m.x + rad.cos() * m.y;
                let crab = if horizontal_speed > 1e-6 {
                    limit(cross / horizontal_speed, -1.0, 1.0).asin()
                } else {
                    0.0
                };
                toward(rad - crab)
            }
        };
        limit(raw, -w, w)
    }

    /// One piece (≤ one grid cell) with constant controls: exact lag, exact arc.
    fn substep(&mut self, cmd: &FlightCommand, h: f64) {
        let v0 = self.state.airspeed_mps;
        let target = self
            .speed_command(cmd)
            .map_or(v0, |v| self.airspeed_target(v));
        let max_dv = self.config.airspeed_accel_mps2 * h;
        let v1 = v0 + limit(target - v0, -max_dv, max_dv);
        let v = 0.5 * (v0 + v1); // exact mean for a constant acceleration
        let gamma = self.climb_angle(cmd.vertical, v);
        let vh = v * gamma.cos();
        let omega_c = self.turn_command(cmd.lateral, vh);
        let (omega_end, dpsi) = lag(self.state.turn_rate_rps, omega_c, self.limits.turn_lag_s, h);
        let (dx, dy) = arc_displacement(vh, self.state.heading_rad, dpsi / h, h);
        let wind = self.wind.current();
        let s = &mut self.state;
        s.position += Vec3::new(dx, dy, -v * gamma.sin() * h) + wind * h;
        s.heading_rad = wrap_pi(s.heading_rad + dpsi);
        s.turn_rate_rps = omega_end;
        s.climb_rad = gamma;
        s.airspeed_mps = v1;
    }

    /// Ground velocity and bank from the primary state.
    fn update_derived(&mut self) {
        let wind = self.wind.current();
        let s = &mut self.state;
        s.ground_velocity = s.air_velocity() + wind;
        s.bank_rad = (s.airspeed_mps * s.turn_rate_rps / STANDARD_GRAVITY).atan();
    }

    /// The airspeed a command asks for: its own, else the cruise airspeed if one is set.
    fn speed_command(&self, cmd: &FlightCommand) -> Option<f64> {
        cmd.airspeed_mps.or(self.cruise_mps)
    }

    /// Sets the turn-rate limit, rad/s (a roll-limit parameter at cruise airspeed);
    /// a non-finite or negative value is ignored.
    pub fn set_max_turn_rate_rps(&mut self, rps: f64) {
        if rps.is_finite() && rps >= 0.0 {
            self.limits.max_turn_rps = rps;
        }
    }

    /// Sets the climb-angle limits (min ≤ 0 ≤ max, radians, inside ±90°); other values are ignored.
    pub fn set_climb_angle_limits_rad(&mut self, min_rad: f64, max_rad: f64) {
        if min_rad > -FRAC_PI_2 && min_rad <= 0.0 && (0.0..FRAC_PI_2).contains(&max_rad) {
            self.limits.climb = (min_rad, max_rad);
        }
    }

    /// Sets the airspeed range commands are clamped to, m/s (0 < min ≤ max); other values are ignored.
    pub fn set_airspeed_range_mps(&mut self, min_mps: f64, max_mps: f64) {
        if min_mps.is_finite() && max_mps.is_finite() && min_mps > 0.0 && min_mps <= max_mps {
            self.limits.airspeed = (min_mps, max_mps);
        }
    }

    /// Sets the airspeed flown when a command gives none (the mission's, and
    /// setpoints' without a speed), m/s; a non-finite or non-positive value is ignored.
    pub fn set_cruise_airspeed_mps(&mut self, v_mps: f64) {
        if v_mps.is_finite() && v_mps > 0.0 {
            self.cruise_mps = Some(v_mps);
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn series_and_closed_form_agree_at_the_switch() {
        for &h in &[0.1, 2.0, -1.0] {
            let a = SERIES_BELOW_RAD * 0.999;
            let b = SERIES_BELOW_RAD * 1.001;
            let (x1, y1) = arc_displacement(15.0, h, a, 1.0);
            let (x2, y2) = arc_displacement(15.0, h, b, 1.0);
            // Both sides describe nearly the same arc: differences only from the rate change.
            let (xs, ys) = arc_displacement(15.0, h, 0.0, 1.0);
            assert!((x1 - x2).abs() < 1e-4 && (y1 - y2).abs() < 1e-4);
            assert!((x1 - xs).abs() < 0.01 && (y1 - ys).abs() < 0.01);
        }
        let (x, y) = arc_displacement(10.0, 0.0, 0.0, 2.0);
        assert_eq!((x, y), (20.0, 0.0));
    }

    #[test]
    fn lag_heading_change_integrates_the_rate() {
        let (w, d) = lag(0.0, 1.0, 0.5, 0.5);
        assert!((w - (1.0 - (-1.0f64).exp())).abs() < 1e-15);
        assert!((d - (0.5 - 0.5 * (1.0 - (-1.0f64).exp()))).abs() < 1e-15);
    }
}
