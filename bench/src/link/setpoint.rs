//! Setpoints from the flight software: SET_POSITION_TARGET_LOCAL_NED and
//! SET_POSITION_TARGET_GLOBAL_INT decoded per `type_mask` and converted to the
//! world (NED) frame, SET_ATTITUDE_TARGET decoded to roll/pitch/yaw or body
//! rates and thrust, every used field checked before it is passed on. A
//! refusal is a [`Reject`]: a short kind (the counter's key) and the reason.

use mavlink::dialects::common::{
    MavFrame, SET_ATTITUDE_TARGET_DATA, SET_POSITION_TARGET_GLOBAL_INT_DATA,
    SET_POSITION_TARGET_LOCAL_NED_DATA,
};
use serde::Serialize;

use mavlink::dialects::common::MavSeverity;

use super::personality::Autopilot;
use super::{FlightMode, LinkEvent, VehicleLink, VehicleTelemetry};
use crate::frames::{Geodetic, geodetic_to_ned};
use crate::scene::GeoOrigin;

/// `type_mask` bits for x, y, z position (set = ignore).
const MASK_POS: u16 = 0x007;
/// `type_mask` bits for vx, vy, vz.
const MASK_VEL: u16 = 0x038;
/// `type_mask` bits for the acceleration/force triple.
const MASK_ACC: u16 = 0x1C0;
/// `type_mask` bit: ignore yaw.
const MASK_YAW: u16 = 0x400;
/// `type_mask` bit: ignore yaw rate.
const MASK_YAW_RATE: u16 = 0x800;

/// SET_ATTITUDE_TARGET `type_mask` bits (set = ignore): body roll, pitch, yaw rate.
const ATT_MASK_RATES: [u8; 3] = [0x01, 0x02, 0x04];
/// SET_ATTITUDE_TARGET: ignore throttle (thrust).
const ATT_MASK_THROTTLE: u8 = 0x40;
/// SET_ATTITUDE_TARGET: ignore the attitude quaternion.
const ATT_MASK_ATTITUDE: u8 = 0x80;
/// How far from 1 a quaternion's norm may be (clients send f32 quaternions).
const QUATERNION_NORM_TOLERANCE: f64 = 1e-2;

/// Why a setpoint was refused: `kind` keys the counter and the rate limit of
/// its STATUSTEXT, `reason` says exactly what was wrong.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Reject {
    /// Short class: `non-finite`, `out-of-range`, `partial-mask`, `empty-mask`,
    /// `acceleration`, `frame`, `no-state`, `quaternion`, `mode`, `unsupported`.
    pub kind: &'static str,
    /// The reason in words.
    pub reason: String,
}

impl Reject {
    pub(crate) fn new(kind: &'static str, reason: impl Into<String>) -> Self {
        Reject {
            kind,
            reason: reason.into(),
        }
    }
}

/// The frame a setpoint arrived in (its values are already converted to world NED).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
pub enum SetpointFrame {
    /// MAV_FRAME_LOCAL_NED (1).
    LocalNed,
    /// MAV_FRAME_LOCAL_OFFSET_NED (7): position relative to the vehicle.
    LocalOffsetNed,
    /// MAV_FRAME_BODY_NED (8): velocity in the yaw-rotated frame, position as LOCAL_NED.
    BodyNed,
    /// MAV_FRAME_BODY_OFFSET_NED (9): position and velocity in the yaw-rotated frame, relative to the vehicle.
    BodyOffsetNed,
    /// MAV_FRAME_BODY_FRD (12): handled like BODY_OFFSET_NED (rotation by yaw only).
    BodyFrd,
    /// MAV_FRAME_GLOBAL(_INT) (0/5): altitude above MSL.
    GlobalMsl,
    /// MAV_FRAME_GLOBAL_RELATIVE_ALT(_INT) (3/6): altitude above home.
    GlobalRelativeAlt,
}

/// A setpoint the link hands to the autopilot, in the world frame (NED, SI units).
/// Fields the `type_mask` ignored are `None`; at least one is `Some`.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Setpoint {
    /// `time_boot_ms` the flight software stamped on the message.
    pub time_boot_ms: u32,
    /// Frame the message used.
    pub frame: SetpointFrame,
    /// Target position, world NED metres.
    pub position_ned: Option<[f64; 3]>,
    /// Target velocity, world NED m/s (course from its horizontal direction, climb from −z).
    pub velocity_ned: Option<[f64; 3]>,
    /// Target yaw (heading), radians in (−π, π].
    pub yaw_rad: Option<f64>,
    /// Target yaw rate, rad/s, positive clockwise seen from above.
    pub yaw_rate_rps: Option<f64>,
}

impl Setpoint {
    /// Whether the velocity was given relative to the vehicle's heading
    /// (BODY_NED, BODY_OFFSET_NED, BODY_FRD): a yaw rate then turns that frame.
    pub fn is_body_frame(&self) -> bool {
        matches!(
            self.frame,
            SetpointFrame::BodyNed | SetpointFrame::BodyOffsetNed | SetpointFrame::BodyFrd
        )
    }

    /// Course over ground (rad from north) of the velocity setpoint, if it has a horizontal part.
    pub fn course_rad(&self) -> Option<f64> {
        let v = self.velocity_ned?;
        if v[0].hypot(v[1]) < 1e-6 {
            None
        } else {
            Some(v[1].atan2(v[0]))
        }
    }

    /// Horizontal speed of the velocity setpoint, m/s.
    pub fn horizontal_speed_mps(&self) -> Option<f64> {
        self.velocity_ned.map(|v| v[0].hypot(v[1]))
    }

    /// Climb rate (positive up) of the velocity setpoint, m/s.
    pub fn climb_mps(&self) -> Option<f64> {
        self.velocity_ned.map(|v| -v[2])
    }
}

/// Bounds a setpoint must respect to be accepted.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, serde::Deserialize)]
pub struct SetpointLimits {
    /// Largest accepted speed (norm of the velocity setpoint), m/s.
    pub max_speed_mps: f64,
    /// Largest accepted |coordinate| of a local position setpoint, metres.
    pub max_position_m: f64,
    /// Largest accepted |yaw rate|, rad/s.
    pub max_yaw_rate_rps: f64,
}

impl Default for SetpointLimits {
    fn default() -> Self {
        // Generous: these catch garbage (1e30, NaN), the airframe enforces its own limits.
        SetpointLimits {
            max_speed_mps: 150.0,
            max_position_m: 1.0e6,
            max_yaw_rate_rps: 10.0,
        }
    }
}

/// A triple per its three mask bits: all ignored → None, all used → checked values.
fn triple(mask: u16, bits: u16, vals: [f32; 3], what: &str) -> Result<Option<[f64; 3]>, Reject> {
    let ignored = mask & bits;
    if ignored == bits {
        return Ok(None);
    }
    if ignored != 0 {
        return Err(Reject::new(
            "partial-mask",
            format!("partial {what} (type_mask ignores some axes) is not supported"),
        ));
    }
    if vals.iter().any(|v| !v.is_finite()) {
        return Err(Reject::new(
            "non-finite",
            format!("{what} has a non-finite component {vals:?}"),
        ));
    }
    Ok(Some(vals.map(f64::from)))
}

/// The yaw and yaw-rate fields per mask, checked.
fn yaw_fields(
    mask: u16,
    yaw: f32,
    yaw_rate: f32,
    limits: &SetpointLimits,
) -> Result<(Option<f64>, Option<f64>), Reject> {
    let yaw = if mask & MASK_YAW == 0 {
        let y = f64::from(yaw);
        if !y.is_finite() || y.abs() > 4.0 * std::f64::consts::PI {
            return Err(Reject::new(
                "out-of-range",
                format!("yaw {yaw} rad is not finite or beyond ±4π"),
            ));
        }
        Some(wrap_pi(y))
    } else {
        None
    };
    let rate = if mask & MASK_YAW_RATE == 0 {
        let r = f64::from(yaw_rate);
        if !r.is_finite() || r.abs() > limits.max_yaw_rate_rps {
            return Err(Reject::new(
                "out-of-range",
                format!(
                    "yaw rate {yaw_rate} rad/s is not finite or beyond ±{}",
                    limits.max_yaw_rate_rps
                ),
            ));
        }
        Some(r)
    } else {
        None
    };
    Ok((yaw, rate))
}

/// Angle wrapped to (−π, π].
fn wrap_pi(a: f64) -> f64 {
    let tau = std::f64::consts::TAU;
    let mut w = a.rem_euclid(tau);
    if w > std::f64::consts::PI {
        w -= tau;
    }
    w
}

/// Rotates a vector given in the yaw-aligned frame into world NED.
fn rotate_yaw(v: [f64; 3], yaw: f64) -> [f64; 3] {
    let (s, c) = yaw.sin_cos();
    [c * v[0] - s * v[1], s * v[0] + c * v[1], v[2]]
}

fn add(a: [f64; 3], b: [f64; 3]) -> [f64; 3] {
    [a[0] + b[0], a[1] + b[1], a[2] + b[2]]
}

fn check_speed(v: Option<[f64; 3]>, limits: &SetpointLimits) -> Result<(), Reject> {
    if let Some(v) = v {
        let n = (v[0] * v[0] + v[1] * v[1] + v[2] * v[2]).sqrt();
        if n > limits.max_speed_mps {
            return Err(Reject::new(
                "out-of-range",
                format!("velocity {n:.1} m/s exceeds {} m/s", limits.max_speed_mps),
            ));
        }
    }
    Ok(())
}

fn nothing_used(sp: &Setpoint) -> bool {
    sp.position_ned.is_none()
        && sp.velocity_ned.is_none()
        && sp.yaw_rad.is_none()
        && sp.yaw_rate_rps.is_none()
}

/// Decodes SET_POSITION_TARGET_LOCAL_NED. Accelerations are not supported:
/// they are ignored when other fields are used, and a message that uses only
/// accelerations is rejected.
pub(crate) fn decode_local(
    d: &SET_POSITION_TARGET_LOCAL_NED_DATA,
    tel: Option<&VehicleTelemetry>,
    limits: &SetpointLimits,
) -> Result<Setpoint, Reject> {
    let mask = d.type_mask.bits();
    let frame = match d.coordinate_frame {
        MavFrame::MAV_FRAME_LOCAL_NED => SetpointFrame::LocalNed,
        MavFrame::MAV_FRAME_LOCAL_OFFSET_NED => SetpointFrame::LocalOffsetNed,
        MavFrame::MAV_FRAME_BODY_NED => SetpointFrame::BodyNed,
        MavFrame::MAV_FRAME_BODY_OFFSET_NED => SetpointFrame::BodyOffsetNed,
        MavFrame::MAV_FRAME_BODY_FRD => SetpointFrame::BodyFrd,
        other => {
            return Err(Reject::new(
                "frame",
                format!("frame {other:?} is not supported for local setpoints"),
            ));
        }
    };
    let pos = triple(mask, MASK_POS, [d.x, d.y, d.z], "position")?;
    let vel = triple(mask, MASK_VEL, [d.vx, d.vy, d.vz], "velocity")?;
    let (yaw_rad, yaw_rate_rps) = yaw_fields(mask, d.yaw, d.yaw_rate, limits)?;
    let needs_state = frame != SetpointFrame::LocalNed && (pos.is_some() || vel.is_some());
    let state = match (needs_state, tel) {
        (true, None) => {
            return Err(Reject::new(
                "no-state",
                format!("{frame:?} setpoint before any vehicle state"),
            ));
        }
        (_, t) => t,
    };
    let (here, yaw) = state
        .map(|t| (t.position_ned, t.yaw_rad))
        .unwrap_or(([0.0; 3], 0.0));
    let (position_ned, velocity_ned) = match frame {
        SetpointFrame::LocalNed => (pos, vel),
        SetpointFrame::LocalOffsetNed => (pos.map(|p| add(p, here)), vel),
        SetpointFrame::BodyNed => (pos, vel.map(|v| rotate_yaw(v, yaw))),
        _ => (
            pos.map(|p| add(rotate_yaw(p, yaw), here)),
            vel.map(|v| rotate_yaw(v, yaw)),
        ),
    };
    if let Some(p) = position_ned
        && p.iter().any(|c| c.abs() > limits.max_position_m)
    {
        return Err(Reject::new(
            "out-of-range",
            format!("position {p:?} beyond ±{} m", limits.max_position_m),
        ));
    }
    check_speed(velocity_ned, limits)?;
    let sp = Setpoint {
        time_boot_ms: d.time_boot_ms,
        frame,
        position_ned,
        velocity_ned,
        yaw_rad,
        yaw_rate_rps,
    };
    if nothing_used(&sp) {
        return Err(if mask & MASK_ACC != MASK_ACC {
            Reject::new(
                "acceleration",
                "acceleration/force setpoints are not supported: a fixed wing follows position and velocity",
            )
        } else {
            Reject::new("empty-mask", "type_mask ignores every field")
        });
    }
    Ok(sp)
}

/// Decodes SET_POSITION_TARGET_GLOBAL_INT; the position is converted to world
/// NED through the vehicle's current geodetic and local position (so the link
/// needs no scene origin), altitude relative to home uses
/// `alt_msl_m − rel_alt_m` of the telemetry as home altitude.
pub(crate) fn decode_global(
    d: &SET_POSITION_TARGET_GLOBAL_INT_DATA,
    tel: Option<&VehicleTelemetry>,
    limits: &SetpointLimits,
) -> Result<Setpoint, Reject> {
    let mask = d.type_mask.bits();
    let frame = match d.coordinate_frame {
        MavFrame::MAV_FRAME_GLOBAL | MavFrame::MAV_FRAME_GLOBAL_INT => SetpointFrame::GlobalMsl,
        MavFrame::MAV_FRAME_GLOBAL_RELATIVE_ALT | MavFrame::MAV_FRAME_GLOBAL_RELATIVE_ALT_INT => {
            SetpointFrame::GlobalRelativeAlt
        }
        other => {
            return Err(Reject::new(
                "frame",
                format!("frame {other:?} is not supported for global setpoints"),
            ));
        }
    };
    let vel = triple(mask, MASK_VEL, [d.vx, d.vy, d.vz], "velocity")?;
    let (yaw_rad, yaw_rate_rps) = yaw_fields(mask, d.yaw, d.yaw_rate, limits)?;
    let position_ned = if mask & MASK_POS == MASK_POS {
        None
    } else if mask & MASK_POS != 0 {
        return Err(Reject::new(
            "partial-mask",
            "partial position (type_mask ignores some axes) is not supported",
        ));
    } else {
        let t = tel.ok_or_else(|| {
            Reject::new(
                "no-state",
                "global position setpoint before any vehicle state",
            )
        })?;
        if d.lat_int.unsigned_abs() > 900_000_000
            || d.lon_int.unsigned_abs() > 1_800_000_000
            || !d.alt.is_finite()
        {
            return Err(Reject::new(
                "out-of-range",
                format!(
                    "global position ({}, {}, {}) out of range",
                    d.lat_int, d.lon_int, d.alt
                ),
            ));
        }
        let alt_msl = match frame {
            SetpointFrame::GlobalRelativeAlt => f64::from(d.alt) + (t.alt_msl_m - t.rel_alt_m),
            _ => f64::from(d.alt),
        };
        let here = GeoOrigin {
            lat_rad: t.lat_deg.to_radians(),
            lon_rad: t.lon_deg.to_radians(),
            alt_m: t.alt_msl_m,
        };
        let target = Geodetic {
            lat_rad: (f64::from(d.lat_int) * 1e-7).to_radians(),
            lon_rad: (f64::from(d.lon_int) * 1e-7).to_radians(),
            alt_m: alt_msl,
        };
        let off = geodetic_to_ned(&here, &target);
        let p = add([off.x, off.y, off.z], t.position_ned);
        if p.iter()
            .any(|c| !c.is_finite() || c.abs() > limits.max_position_m)
        {
            return Err(Reject::new(
                "out-of-range",
                format!(
                    "global position converts to {p:?}, beyond ±{} m",
                    limits.max_position_m
                ),
            ));
        }
        Some(p)
    };
    check_speed(vel, limits)?;
    let sp = Setpoint {
        time_boot_ms: d.time_boot_ms,
        frame,
        position_ned,
        velocity_ned: vel,
        yaw_rad,
        yaw_rate_rps,
    };
    if nothing_used(&sp) {
        return Err(if mask & MASK_ACC != MASK_ACC {
            Reject::new(
                "acceleration",
                "acceleration/force setpoints are not supported: a fixed wing follows position and velocity",
            )
        } else {
            Reject::new("empty-mask", "type_mask uses no supported field")
        });
    }
    Ok(sp)
}

/// Whether a setpoint uses the acceleration/force triple (honoured only through
/// its position/velocity part: the airframe has no acceleration input).
pub(crate) fn uses_acceleration(mask: u16) -> bool {
    mask & MASK_ACC != MASK_ACC
}

/// A SET_ATTITUDE_TARGET as the link hands it on: the attitude (as Euler
/// angles) or the body rates, and the thrust; unused fields are `None`.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct AttitudeTarget {
    /// `time_boot_ms` the flight software stamped on the message.
    pub time_boot_ms: u32,
    /// Roll (bank) from the quaternion, rad (positive = right wing down).
    pub roll_rad: Option<f64>,
    /// Pitch from the quaternion, rad (positive = nose up).
    pub pitch_rad: Option<f64>,
    /// Yaw from the quaternion, rad from north.
    pub yaw_rad: Option<f64>,
    /// Body roll rate, rad/s.
    pub roll_rate_rps: Option<f64>,
    /// Body pitch rate, rad/s.
    pub pitch_rate_rps: Option<f64>,
    /// Body yaw rate, rad/s (positive = nose right).
    pub yaw_rate_rps: Option<f64>,
    /// Normalised thrust 0..1.
    pub thrust: Option<f64>,
}

/// Decodes SET_ATTITUDE_TARGET: the quaternion (w, x, y, z; body → NED) must
/// be finite and of unit norm, rates within `limits.max_yaw_rate_rps`, thrust
/// in [0, 1]. A body-frame thrust vector (`thrust_body`, bit 5) is not flown.
pub(crate) fn decode_attitude(
    d: &SET_ATTITUDE_TARGET_DATA,
    limits: &SetpointLimits,
) -> Result<AttitudeTarget, Reject> {
    let mask = d.type_mask.bits();
    let (mut roll, mut pitch, mut yaw) = (None, None, None);
    if mask & ATT_MASK_ATTITUDE == 0 {
        let q = d.q.map(f64::from);
        if q.iter().any(|v| !v.is_finite()) {
            return Err(Reject::new(
                "non-finite",
                format!("attitude quaternion {:?} is not finite", d.q),
            ));
        }
        let n = q.iter().map(|v| v * v).sum::<f64>().sqrt();
        if (n - 1.0).abs() > QUATERNION_NORM_TOLERANCE {
            return Err(Reject::new(
                "quaternion",
                format!("attitude quaternion {:?} has norm {n:.3}, not 1", d.q),
            ));
        }
        let [w, x, y, z] = q.map(|v| v / n);
        roll = Some((2.0 * (w * x + y * z)).atan2(1.0 - 2.0 * (x * x + y * y)));
        pitch = Some((2.0 * (w * y - z * x)).clamp(-1.0, 1.0).asin());
        yaw = Some((2.0 * (w * z + x * y)).atan2(1.0 - 2.0 * (y * y + z * z)));
    }
    let rates = [d.body_roll_rate, d.body_pitch_rate, d.body_yaw_rate];
    let mut used = [None; 3];
    for (i, bit) in ATT_MASK_RATES.iter().enumerate() {
        if mask & bit != 0 {
            continue;
        }
        let r = f64::from(rates[i]);
        if !r.is_finite() || r.abs() > limits.max_yaw_rate_rps {
            return Err(Reject::new(
                "out-of-range",
                format!(
                    "body rate {} rad/s is not finite or beyond ±{}",
                    rates[i], limits.max_yaw_rate_rps
                ),
            ));
        }
        used[i] = Some(r);
    }
    let thrust = if mask & ATT_MASK_THROTTLE == 0 {
        let t = f64::from(d.thrust);
        if !(0.0..=1.0).contains(&t) {
            return Err(Reject::new(
                "out-of-range",
                format!("thrust {} is not in [0, 1]", d.thrust),
            ));
        }
        Some(t)
    } else {
        None
    };
    let at = AttitudeTarget {
        time_boot_ms: d.time_boot_ms,
        roll_rad: roll,
        pitch_rad: pitch,
        yaw_rad: yaw,
        roll_rate_rps: used[0],
        pitch_rate_rps: used[1],
        yaw_rate_rps: used[2],
        thrust,
    };
    if roll.is_none() && used.iter().all(Option::is_none) {
        return Err(Reject::new(
            "empty-mask",
            "attitude target uses neither the attitude nor a body rate",
        ));
    }
    Ok(at)
}

impl VehicleLink {
    /// A decoded position/velocity setpoint: passed on, or refused out loud.
    /// `acceleration` says the message also carried an acceleration, which the
    /// airframe cannot follow: its position/velocity part is flown and the
    /// acceleration is counted and named in a STATUSTEXT.
    pub(super) fn setpoint_result(&mut self, r: Result<Setpoint, Reject>, acceleration: bool) {
        let r = r.and_then(|sp| self.setpoint_allowed().map(|()| sp));
        match r {
            Ok(sp) => {
                if acceleration {
                    self.stats.setpoint_acceleration_ignored += 1;
                    self.send_statustext_limited(
                        "acceleration-ignored",
                        MavSeverity::MAV_SEVERITY_WARNING,
                        "Setpoint acceleration ignored: the fixed wing follows position/velocity",
                    );
                }
                self.setpoint_accepted();
                self.events.push(LinkEvent::Setpoint(sp));
            }
            Err(rej) => self.reject_setpoint(rej),
        }
    }

    /// A decoded SET_ATTITUDE_TARGET: passed on, or refused out loud.
    pub(super) fn attitude_result(&mut self, r: Result<AttitudeTarget, Reject>) {
        match r.and_then(|at| self.setpoint_allowed().map(|()| at)) {
            Ok(at) => {
                self.stats.attitude_targets_accepted += 1;
                self.setpoint_accepted();
                self.events.push(LinkEvent::AttitudeTarget(at));
            }
            Err(rej) => self.reject_setpoint(rej),
        }
    }

    /// Counts a refused setpoint by kind, logs it, and says why in a
    /// (rate-limited) STATUSTEXT: a refusal is never silent.
    pub(super) fn reject_setpoint(&mut self, rej: Reject) {
        self.stats.setpoints_rejected += 1;
        *self
            .stats
            .setpoint_rejects
            .entry(rej.kind.to_string())
            .or_default() += 1;
        tracing::debug!(kind = rej.kind, reason = %rej.reason, "setpoint rejected");
        self.log_raw(
            crate::wire::Direction::FromFsw,
            &[],
            "SETPOINT_REJECTED",
            format!("{}: {}", rej.kind, rej.reason),
        );
        let text = format!("Setpoint rejected: {}", rej.reason);
        self.send_statustext_limited(rej.kind, MavSeverity::MAV_SEVERITY_WARNING, &text);
        self.stats.last_reject_reason = Some(rej.reason);
    }

    fn setpoint_accepted(&mut self) {
        self.stats.setpoints_accepted += 1;
        self.last_setpoint_ms = Some(self.now_ms);
    }

    /// ArduPlane takes external position and attitude targets only in GUIDED
    /// (`GCS_MAVLINK_Plane::handle_set_*_target`); PX4 takes them in any mode
    /// (the bench then switches to OFFBOARD, see `docs/vehicle-link.md`).
    fn setpoint_allowed(&self) -> Result<(), Reject> {
        match self.cfg.autopilot {
            Autopilot::ArduPilot
                if !matches!(self.mode, FlightMode::Offboard | FlightMode::Guided) =>
            {
                Err(Reject::new(
                    "mode",
                    "ArduPlane takes setpoints only in GUIDED mode",
                ))
            }
            _ => Ok(()),
        }
    }

    /// Whether setpoints are flowing: one was accepted within the offboard timeout (sim time).
    pub(super) fn setpoints_flowing(&self) -> bool {
        self.last_setpoint_ms
            .is_some_and(|t| self.now_ms.saturating_sub(t) <= self.offboard_timeout_ms)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use mavlink::dialects::common::PositionTargetTypemask;

    fn local(mask: u16, frame: MavFrame) -> SET_POSITION_TARGET_LOCAL_NED_DATA {
        SET_POSITION_TARGET_LOCAL_NED_DATA {
            type_mask: PositionTargetTypemask::from_bits_retain(mask),
            coordinate_frame: frame,
            vx: 10.0,
            vy: 0.0,
            vz: -1.0,
            yaw_rate: 0.2,
            ..Default::default()
        }
    }

    #[test]
    fn partial_masks_and_empty_masks_rejected() {
        let lim = SetpointLimits::default();
        assert!(
            decode_local(
                &local(1479 | 0x08, MavFrame::MAV_FRAME_LOCAL_NED),
                None,
                &lim
            )
            .is_err()
        );
        assert!(decode_local(&local(0x0FFF, MavFrame::MAV_FRAME_LOCAL_NED), None, &lim).is_err());
        // Only accelerations used.
        assert!(
            decode_local(
                &local(0x0FFF & !MASK_ACC, MavFrame::MAV_FRAME_LOCAL_NED),
                None,
                &lim
            )
            .is_err()
        );
        // BODY frame without state.
        assert!(decode_local(&local(1479, MavFrame::MAV_FRAME_BODY_NED), None, &lim).is_err());
    }

    #[test]
    fn attitude_quaternion_to_euler_and_bad_quaternions() {
        let lim = SetpointLimits::default();
        let (r, p, y) = (0.3f64, -0.1f64, 1.2f64);
        // MAVSDK's Euler → quaternion (offboard_impl.cpp).
        let (cr, sr) = ((r / 2.0).cos(), (r / 2.0).sin());
        let (cp, sp) = ((p / 2.0).cos(), (p / 2.0).sin());
        let (cy, sy) = ((y / 2.0).cos(), (y / 2.0).sin());
        let q = [
            cr * cp * cy + sr * sp * sy,
            sr * cp * cy - cr * sp * sy,
            cr * sp * cy + sr * cp * sy,
            cr * cp * sy - sr * sp * cy,
        ]
        .map(|v| v as f32);
        let mut d = SET_ATTITUDE_TARGET_DATA {
            q,
            thrust: 0.6,
            type_mask: mavlink::dialects::common::AttitudeTargetTypemask::from_bits_retain(0x07),
            ..Default::default()
        };
        let at = decode_attitude(&d, &lim).unwrap();
        assert!((at.roll_rad.unwrap() - r).abs() < 1e-5);
        assert!((at.pitch_rad.unwrap() - p).abs() < 1e-5);
        assert!((at.yaw_rad.unwrap() - y).abs() < 1e-5);
        assert_eq!(at.thrust, Some(0.6f32 as f64));
        assert_eq!(at.yaw_rate_rps, None);
        d.q = [f32::NAN, 0.0, 0.0, 0.0];
        assert_eq!(decode_attitude(&d, &lim).unwrap_err().kind, "non-finite");
        d.q = [0.0; 4];
        assert_eq!(decode_attitude(&d, &lim).unwrap_err().kind, "quaternion");
        // Rates only: the (zero) quaternion is not looked at.
        d.type_mask = mavlink::dialects::common::AttitudeTargetTypemask::from_bits_retain(0x80);
        d.body_yaw_rate = 0.3;
        assert_eq!(
            decode_attitude(&d, &lim).unwrap().yaw_rate_rps,
            Some(0.3f32 as f64)
        );
        d.thrust = 7.0;
        assert_eq!(decode_attitude(&d, &lim).unwrap_err().kind, "out-of-range");
    }

    #[test]
    fn course_and_climb() {
        let sp = decode_local(
            &local(1479, MavFrame::MAV_FRAME_LOCAL_NED),
            None,
            &SetpointLimits::default(),
        )
        .unwrap();
        assert_eq!(sp.course_rad(), Some(0.0));
        assert_eq!(sp.climb_mps(), Some(1.0));
        assert!((wrap_pi(3.0 * std::f64::consts::PI) - std::f64::consts::PI).abs() < 1e-12);
    }
}
