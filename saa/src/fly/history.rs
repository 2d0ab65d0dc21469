//! Pose history: the vehicle's states by time, interpolated, so that each
//! range is placed at the pose of the instant it was measured; and the frame
//! timestamping rule.
//!
//! # Timestamping
//!
//! RS400 frames carry no time. A frame's measurement instant is estimated as
//!
//! ```text
//! t_frame = t_state − (len + bytes_after) · byte_time
//! ```
//!
//! `t_state` is the `time_boot_ms` of the state message whose arrival made us
//! drain the serial port (we read the port only then: in lockstep the bench
//! writes every frame measured up to a state before sending it, and in real
//! time the bytes waiting at a state's arrival left the device just before
//! it), `len + bytes_after` the frame's own bytes and the bytes that followed
//! it in the same read, and `byte_time` = 10 bits / baud (8N1). No wall clock
//! enters the stamp, so a lockstep run is a pure function of what the bench
//! sent. A frame is thus stamped when its first byte left the device, which is
//! when the device had the measurement. The pose is then interpolated
//! linearly between the two states around that instant (yaw and roll on the
//! shortest arc); before the first state or after the last the nearest state
//! is used (within [`MAX_EXTRAPOLATE_S`]).

use std::collections::VecDeque;

use super::mavlink_client::VehicleState;

/// Largest gap between a stamp and the nearest state that still gives a pose, s.
pub const MAX_EXTRAPOLATE_S: f64 = 0.5;
/// Seconds of history kept.
pub const KEEP_S: f64 = 10.0;

/// A pose at one instant.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Pose {
    /// Time, s (boot time).
    pub t_s: f64,
    /// NED position, m.
    pub position: [f64; 3],
    /// NED velocity, m/s.
    pub velocity: [f64; 3],
    /// Roll, pitch, yaw, rad.
    pub attitude: [f64; 3],
}

impl Pose {
    /// The pose of a state sample.
    pub fn from_state(s: &VehicleState) -> Self {
        Self {
            t_s: f64::from(s.time_boot_ms) / 1000.0,
            position: s.position,
            velocity: s.velocity,
            attitude: s.attitude,
        }
    }

    /// Ground speed, m/s.
    pub fn ground_speed(&self) -> f64 {
        self.velocity[0].hypot(self.velocity[1])
    }

    /// Ground course (from the velocity; the yaw when nearly stationary), rad.
    pub fn course(&self) -> f64 {
        if self.ground_speed() > 1.0 {
            self.velocity[1].atan2(self.velocity[0])
        } else {
            self.attitude[2]
        }
    }

    /// Flight-path angle γ from the velocity (positive up), rad.
    pub fn climb_angle(&self) -> f64 {
        let h = self.ground_speed();
        if h > 1.0 {
            (-self.velocity[2]).atan2(h)
        } else {
            self.attitude[1]
        }
    }
}

fn wrap_pi(a: f64) -> f64 {
    (a + std::f64::consts::PI).rem_euclid(std::f64::consts::TAU) - std::f64::consts::PI
}

fn lerp(a: f64, b: f64, u: f64) -> f64 {
    a + (b - a) * u
}

/// States by time.
#[derive(Debug, Default, Clone)]
pub struct PoseHistory {
    poses: VecDeque<Pose>,
}

impl PoseHistory {
    /// An empty history.
    pub fn new() -> Self {
        Self::default()
    }

    /// Adds a state; out-of-order or duplicate times are ignored (the first wins).
    pub fn push(&mut self, p: Pose) {
        if self.poses.back().is_some_and(|b| p.t_s <= b.t_s) || !p.t_s.is_finite() {
            return;
        }
        self.poses.push_back(p);
        while self.poses.front().is_some_and(|f| p.t_s - f.t_s > KEEP_S) {
            self.poses.pop_front();
        }
    }

    /// The latest pose.
    pub fn latest(&self) -> Option<&Pose> {
        self.poses.back()
    }

    /// Number of poses kept.
    pub fn len(&self) -> usize {
        self.poses.len()
    }

    /// Whether no pose is kept.
    pub fn is_empty(&self) -> bool {
        self.poses.is_empty()
    }

    /// The yaw rate at `t_s`, rad/s (positive right), from the poses 0.2 s
    /// apart ending there; 0 without history.
    pub fn yaw_rate_at(&self, t_s: f64) -> f64 {
        // Over the last 0.2 s (10 states at 50 Hz): long enough to average
        // the state quantisation, short against a 1 s turn entry.
        const SPAN_S: f64 = 0.2;
        match (self.at(t_s - SPAN_S), self.at(t_s)) {
            (Some(a), Some(b)) if b.t_s - a.t_s > 1e-3 => {
                let d = (b.attitude[2] - a.attitude[2] + std::f64::consts::PI)
                    .rem_euclid(std::f64::consts::TAU)
                    - std::f64::consts::PI;
                d / (b.t_s - a.t_s)
            }
            _ => 0.0,
        }
    }

    /// The pose at time `t_s`, interpolated (see the module docs).
    pub fn at(&self, t_s: f64) -> Option<Pose> {
        let first = self.poses.front()?;
        let last = self.poses.back()?;
        if !t_s.is_finite() {
            return None;
        }
        if t_s <= first.t_s {
            return (first.t_s - t_s <= MAX_EXTRAPOLATE_S).then_some(Pose { t_s, ..*first });
        }
        if t_s >= last.t_s {
            return (t_s - last.t_s <= MAX_EXTRAPOLATE_S).then_some(Pose { t_s, ..*last });
        }
        // Binary search for the first pose after t.
        let idx = self.poses.partition_point(|p| p.t_s <= t_s);
        let b = self.poses.get(idx)?;
        let a = self.poses.get(idx.checked_sub(1)?)?;
        let u = (t_s - a.t_s) / (b.t_s - a.t_s);
        let mut out = Pose {
            t_s,
            position: [0.0; 3],
            velocity: [0.0; 3],
            attitude: [0.0; 3],
        };
        for i in 0..3 {
            out.position[i] = lerp(a.position[i], b.position[i], u);
            out.velocity[i] = lerp(a.velocity[i], b.velocity[i], u);
            out.attitude[i] = wrap_pi(a.attitude[i] + wrap_pi(b.attitude[i] - a.attitude[i]) * u);
        }
        Some(out)
    }
}

/// The measurement instant of a frame (module docs):
/// `t_state_s − (len + bytes_after) · byte_time_s`.
pub fn frame_time(t_state_s: f64, len: usize, bytes_after: usize, byte_time_s: f64) -> f64 {
    t_state_s - (len + bytes_after) as f64 * byte_time_s
}
