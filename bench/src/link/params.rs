//! The parameter protocol: the vehicle's parameters as one typed,
//! personality-independent struct ([`VehicleParams`]), the name table each
//! autopilot personality shows it under, and PARAM_REQUEST_LIST /
//! PARAM_REQUEST_READ / PARAM_SET answered as PX4 or ArduPlane answer them
//! (integers bytewise for PX4, C-cast for ArduPilot). A list is sent in
//! slices of [`PARAM_SLICE`], one per tick and per poll, so a client's
//! socket never sees a burst. A value that changed raises
//! [`super::LinkEvent::ParamChanged`]; what it does to the flight is the rig's.
// Every MAVLink literal ends in `..Default::default()` (see `health.rs`).
#![allow(clippy::needless_update)]

use mavlink::dialects::common::{
    MavMessage, MavParamError, MavParamType, PARAM_ERROR_DATA, PARAM_REQUEST_READ_DATA,
    PARAM_SET_DATA, PARAM_VALUE_DATA,
};
use serde::{Deserialize, Serialize};

use super::personality::Autopilot;
use super::{LinkEvent, VehicleLink};

/// PARAM_VALUEs of a list sent per tick and per poll (PX4 sends 20 per
/// burst on UDP, ArduPilot 5 without flow control: a few hundred bytes).
pub const PARAM_SLICE: usize = 8;

/// PX4's airframe for a generic fixed wing ("Standard Plane", `SYS_AUTOSTART`).
const PX4_AUTOSTART_PLANE: f64 = 2100.0;

/// `MAV_TYPE_FIXED_WING`, as PX4's `MAV_TYPE` parameter holds it.
const MAV_TYPE_FIXED_WING: f64 = 1.0;

/// A parameter the bench flies by, whatever the autopilot calls it.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[non_exhaustive]
pub enum VehicleParam {
    /// Sim time without setpoints before the autopilot returns to the mission, s.
    OffboardLossTimeout,
    /// Waypoint acceptance radius, m.
    AcceptanceRadius,
    /// Cruise (trim) airspeed, m/s.
    CruiseAirspeed,
    /// Minimum airspeed, m/s.
    MinAirspeed,
    /// Maximum airspeed, m/s.
    MaxAirspeed,
    /// Bank-angle limit, degrees (→ the turn-rate limit at cruise airspeed).
    RollLimit,
    /// Maximum climb rate, m/s (→ the climb-angle limit at cruise airspeed).
    MaxClimbRate,
    /// Maximum sink rate, m/s (→ the descent-angle limit at cruise airspeed).
    MaxSinkRate,
    /// Loiter radius, m.
    LoiterRadius,
    /// Return altitude above home, m.
    RtlAltitude,
}

impl VehicleParam {
    /// Every typed parameter.
    pub const ALL: [VehicleParam; 10] = [
        VehicleParam::OffboardLossTimeout,
        VehicleParam::AcceptanceRadius,
        VehicleParam::CruiseAirspeed,
        VehicleParam::MinAirspeed,
        VehicleParam::MaxAirspeed,
        VehicleParam::RollLimit,
        VehicleParam::MaxClimbRate,
        VehicleParam::MaxSinkRate,
        VehicleParam::LoiterRadius,
        VehicleParam::RtlAltitude,
    ];

    /// The values the bench accepts (inclusive), before the airspeed ordering check.
    pub fn range(self) -> (f64, f64) {
        use VehicleParam::*;
        match self {
            OffboardLossTimeout => (0.1, 60.0),
            AcceptanceRadius => (0.05, 1000.0),
            CruiseAirspeed | MinAirspeed | MaxAirspeed => (0.5, 100.0),
            RollLimit => (5.0, 80.0),
            MaxClimbRate | MaxSinkRate => (0.1, 20.0),
            LoiterRadius => (1.0, 10_000.0),
            RtlAltitude => (0.0, 10_000.0),
        }
    }
}

/// The vehicle's parameters, personality-independent (SI units, degrees for the roll limit).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct VehicleParams {
    /// See [`VehicleParam::OffboardLossTimeout`].
    pub offboard_loss_timeout_s: f64,
    /// See [`VehicleParam::AcceptanceRadius`].
    pub acceptance_radius_m: f64,
    /// See [`VehicleParam::CruiseAirspeed`].
    pub cruise_airspeed_mps: f64,
    /// See [`VehicleParam::MinAirspeed`].
    pub min_airspeed_mps: f64,
    /// See [`VehicleParam::MaxAirspeed`].
    pub max_airspeed_mps: f64,
    /// See [`VehicleParam::RollLimit`].
    pub roll_limit_deg: f64,
    /// See [`VehicleParam::MaxClimbRate`].
    pub max_climb_mps: f64,
    /// See [`VehicleParam::MaxSinkRate`].
    pub max_sink_mps: f64,
    /// See [`VehicleParam::LoiterRadius`].
    pub loiter_radius_m: f64,
    /// See [`VehicleParam::RtlAltitude`].
    pub rtl_altitude_m: f64,
}

impl Default for VehicleParams {
    /// The bench's default vehicle (55 km/h in 10–25 m/s, 18 °/s, ±15°), PX4's
    /// offboard timeout, acceptance, loiter and return defaults.
    fn default() -> Self {
        let v: f64 = 55.0 / 3.6;
        let gamma = 15f64.to_radians();
        VehicleParams {
            offboard_loss_timeout_s: 1.0,
            acceptance_radius_m: 10.0,
            cruise_airspeed_mps: v,
            min_airspeed_mps: 10.0,
            max_airspeed_mps: 25.0,
            roll_limit_deg: (18f64.to_radians() * v / 9.806_65).atan().to_degrees(),
            max_climb_mps: v * gamma.sin(),
            max_sink_mps: v * gamma.sin(),
            loiter_radius_m: 80.0,
            rtl_altitude_m: 60.0,
        }
    }
}

impl VehicleParams {
    /// The value of `p`.
    pub fn get(&self, p: VehicleParam) -> f64 {
        use VehicleParam::*;
        match p {
            OffboardLossTimeout => self.offboard_loss_timeout_s,
            AcceptanceRadius => self.acceptance_radius_m,
            CruiseAirspeed => self.cruise_airspeed_mps,
            MinAirspeed => self.min_airspeed_mps,
            MaxAirspeed => self.max_airspeed_mps,
            RollLimit => self.roll_limit_deg,
            MaxClimbRate => self.max_climb_mps,
            MaxSinkRate => self.max_sink_mps,
            LoiterRadius => self.loiter_radius_m,
            RtlAltitude => self.rtl_altitude_m,
        }
    }

    fn slot(&mut self, p: VehicleParam) -> &mut f64 {
        use VehicleParam::*;
        match p {
            OffboardLossTimeout => &mut self.offboard_loss_timeout_s,
            AcceptanceRadius => &mut self.acceptance_radius_m,
            CruiseAirspeed => &mut self.cruise_airspeed_mps,
            MinAirspeed => &mut self.min_airspeed_mps,
            MaxAirspeed => &mut self.max_airspeed_mps,
            RollLimit => &mut self.roll_limit_deg,
            MaxClimbRate => &mut self.max_climb_mps,
            MaxSinkRate => &mut self.max_sink_mps,
            LoiterRadius => &mut self.loiter_radius_m,
            RtlAltitude => &mut self.rtl_altitude_m,
        }
    }

    /// Sets `p` to `v` if the bench can fly it: finite, inside [`VehicleParam::range`],
    /// and min ≤ cruise ≤ max airspeed afterwards. The error says why not.
    pub fn set(&mut self, p: VehicleParam, v: f64) -> Result<(), String> {
        let (lo, hi) = p.range();
        if !v.is_finite() {
            return Err(format!("{p:?} = {v}: not a number"));
        }
        if !(lo..=hi).contains(&v) {
            return Err(format!("{p:?} = {v}: outside [{lo}, {hi}]"));
        }
        let mut next = *self;
        *next.slot(p) = v;
        if !(next.min_airspeed_mps <= next.cruise_airspeed_mps
            && next.cruise_airspeed_mps <= next.max_airspeed_mps)
        {
            return Err(format!(
                "{p:?} = {v}: airspeeds must keep min ≤ cruise ≤ max ({} ≤ {} ≤ {})",
                next.min_airspeed_mps, next.cruise_airspeed_mps, next.max_airspeed_mps
            ));
        }
        *self = next;
        Ok(())
    }
}

/// A parameter the flight software changed, raised as [`super::LinkEvent::ParamChanged`].
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct ParamChange {
    /// Which.
    pub param: VehicleParam,
    /// The new value (as held: integers rounded).
    pub value: f64,
}

/// What a name in the table stands for.
#[derive(Debug, Clone, Copy, PartialEq)]
enum Slot {
    /// A typed parameter (settable).
    Typed(VehicleParam),
    /// Our MAVLink system id (read-only: the link's address is fixed for a run).
    SystemId,
    /// A constant of the personality's identity (read-only).
    Fixed(f64),
}

/// One parameter as a personality shows it.
#[derive(Debug, Clone, Copy)]
struct Entry {
    name: &'static str,
    kind: MavParamType,
    slot: Slot,
}

const fn entry(name: &'static str, kind: MavParamType, slot: Slot) -> Entry {
    Entry { name, kind, slot }
}

use MavParamType::MAV_PARAM_TYPE_REAL32 as F32;
use MavParamType::{MAV_PARAM_TYPE_INT16 as I16, MAV_PARAM_TYPE_INT32 as I32};
use Slot::{Fixed, SystemId, Typed};
use VehicleParam as P;

/// PX4's names (in PX4's order: sorted by name), types from its parameter metadata.
const PX4_TABLE: [Entry; 13] = [
    entry("COM_OF_LOSS_T", F32, Typed(P::OffboardLossTimeout)),
    entry("FW_AIRSPD_MAX", F32, Typed(P::MaxAirspeed)),
    entry("FW_AIRSPD_MIN", F32, Typed(P::MinAirspeed)),
    entry("FW_AIRSPD_TRIM", F32, Typed(P::CruiseAirspeed)),
    entry("FW_R_LIM", F32, Typed(P::RollLimit)),
    entry("FW_T_CLMB_MAX", F32, Typed(P::MaxClimbRate)),
    entry("FW_T_SINK_MAX", F32, Typed(P::MaxSinkRate)),
    entry("MAV_SYS_ID", I32, SystemId),
    entry("MAV_TYPE", I32, Fixed(MAV_TYPE_FIXED_WING)),
    entry("NAV_ACC_RAD", F32, Typed(P::AcceptanceRadius)),
    entry("NAV_LOITER_RAD", F32, Typed(P::LoiterRadius)),
    entry("RTL_RETURN_ALT", F32, Typed(P::RtlAltitude)),
    entry("SYS_AUTOSTART", I32, Fixed(PX4_AUTOSTART_PLANE)),
];

/// ArduPlane's names (4.5 and later: metres and degrees, no centi-units), types
/// as ArduPlane declares them (AP_Int16 / AP_Float). ArduPlane has no
/// parameter for a lost-setpoint timeout, so the offboard timeout is not shown.
const ARDUPLANE_TABLE: [Entry; 10] = [
    entry("SYSID_THISMAV", I16, SystemId),
    entry("WP_RADIUS", I16, Typed(P::AcceptanceRadius)),
    entry("WP_LOITER_RAD", I16, Typed(P::LoiterRadius)),
    entry("RTL_ALTITUDE", F32, Typed(P::RtlAltitude)),
    entry("AIRSPEED_CRUISE", F32, Typed(P::CruiseAirspeed)),
    entry("AIRSPEED_MIN", I16, Typed(P::MinAirspeed)),
    entry("AIRSPEED_MAX", I16, Typed(P::MaxAirspeed)),
    entry("ROLL_LIMIT_DEG", F32, Typed(P::RollLimit)),
    entry("TECS_CLMB_MAX", F32, Typed(P::MaxClimbRate)),
    entry("TECS_SINK_MAX", F32, Typed(P::MaxSinkRate)),
];

fn table(autopilot: Autopilot) -> &'static [Entry] {
    match autopilot {
        Autopilot::Px4 => &PX4_TABLE,
        Autopilot::ArduPilot => &ARDUPLANE_TABLE,
    }
}

/// The name `autopilot` shows `p` under (`None`: that autopilot has no such parameter).
pub fn param_name(autopilot: Autopilot, p: VehicleParam) -> Option<&'static str> {
    table(autopilot)
        .iter()
        .find(|e| e.slot == Typed(p))
        .map(|e| e.name)
}

fn is_integer(kind: MavParamType) -> bool {
    !matches!(
        kind,
        MavParamType::MAV_PARAM_TYPE_REAL32 | MavParamType::MAV_PARAM_TYPE_REAL64
    )
}

/// The float on the wire for `v`: integers bytewise (PX4) or C-cast (ArduPilot).
pub fn encode_value(autopilot: Autopilot, kind: MavParamType, v: f64) -> f32 {
    if !is_integer(kind) {
        return v as f32;
    }
    match autopilot {
        // Saturating casts: a held value is always in range, a hostile one cannot wrap.
        Autopilot::Px4 => f32::from_bits(v.round() as i32 as u32),
        Autopilot::ArduPilot => v.round() as f32,
    }
}

/// The value a client meant by `raw` for a parameter of type `kind`.
pub fn decode_value(autopilot: Autopilot, kind: MavParamType, raw: f32) -> f64 {
    if !is_integer(kind) {
        return f64::from(raw);
    }
    match autopilot {
        Autopilot::Px4 => f64::from(raw.to_bits() as i32),
        // ArduPilot rounds a float sent for an integer parameter.
        Autopilot::ArduPilot => f64::from(raw).round(),
    }
}

/// The id's bytes up to its first NUL (all 16 when it has none, as MAVLink allows).
fn id_bytes(id: &[u8; 16]) -> &[u8] {
    let end = id.iter().position(|&b| b == 0).unwrap_or(id.len());
    &id[..end]
}

/// The link's parameter state: the values and the list being sent.
#[derive(Debug, Clone)]
pub(super) struct ParamState {
    values: VehicleParams,
    /// Index of the next PARAM_VALUE of a PARAM_REQUEST_LIST answer.
    list_next: Option<usize>,
}

impl ParamState {
    pub(super) fn new(values: VehicleParams) -> Self {
        ParamState {
            values,
            list_next: None,
        }
    }
}

impl VehicleLink {
    /// The vehicle's parameters as held now.
    pub fn params(&self) -> &VehicleParams {
        &self.params.values
    }

    fn param_table(&self) -> &'static [Entry] {
        table(self.cfg.autopilot)
    }

    fn entry_value(&self, e: &Entry) -> f64 {
        match e.slot {
            Typed(p) => {
                let v = self.params.values.get(p);
                if is_integer(e.kind) { v.round() } else { v }
            }
            SystemId => f64::from(self.cfg.system_id),
            Fixed(v) => v,
        }
    }

    /// PARAM_VALUE of table entry `index` (`reply_index`: the index field sent).
    fn send_param_value(&mut self, index: usize, reply_index: u16) {
        let table = self.param_table();
        let Some(e) = table.get(index) else {
            return;
        };
        let value = self.entry_value(e);
        self.send(MavMessage::PARAM_VALUE(PARAM_VALUE_DATA {
            param_value: encode_value(self.cfg.autopilot, e.kind, value),
            param_count: table.len() as u16,
            param_index: reply_index,
            param_id: e.name.into(),
            param_type: e.kind,
            ..Default::default()
        }));
    }

    /// PARAM_REQUEST_LIST: the whole table, a slice at a time from now on (a
    /// new request restarts it, as in PX4 and ArduPilot).
    pub(super) fn param_request_list(&mut self) {
        self.params.list_next = Some(0);
    }

    /// Sends the next slice of a list being answered (called once per tick and per poll).
    pub(super) fn send_param_slice(&mut self) {
        let Some(start) = self.params.list_next else {
            return;
        };
        let len = self.param_table().len();
        let end = (start + PARAM_SLICE).min(len);
        for i in start..end {
            self.send_param_value(i, i as u16);
        }
        self.params.list_next = (end < len).then_some(end);
    }

    fn find_param(&self, id: &[u8; 16]) -> Option<usize> {
        let want = id_bytes(id);
        self.param_table()
            .iter()
            .position(|e| e.name.as_bytes() == want)
    }

    /// PARAM_REQUEST_READ by index (≥ 0) or by name (index −1).
    pub(super) fn param_request_read(&mut self, d: &PARAM_REQUEST_READ_DATA, peer: (u8, u8)) {
        let by_index = d.param_index >= 0;
        let found = if by_index {
            let i = d.param_index as usize;
            (i < self.param_table().len()).then_some(i)
        } else {
            self.find_param(&d.param_id)
        };
        let Some(i) = found else {
            self.stats.param_unknown += 1;
            self.param_does_not_exist(&d.param_id, d.param_index, peer);
            return;
        };
        // ArduPilot echoes the requested index (−1 for a read by name); PX4 sends the real one.
        let reply_index = match self.cfg.autopilot {
            Autopilot::ArduPilot if !by_index => u16::MAX,
            _ => i as u16,
        };
        self.send_param_value(i, reply_index);
    }

    /// PARAM_SET: type (PX4) and range checked, then answered with the value held.
    pub(super) fn param_set(&mut self, d: &PARAM_SET_DATA, peer: (u8, u8)) {
        let Some(i) = self.find_param(&d.param_id) else {
            self.stats.param_unknown += 1;
            self.param_does_not_exist(&d.param_id, -1, peer);
            return;
        };
        let e = self.param_table()[i];
        let ap = self.cfg.autopilot;
        // PX4 refuses a set whose type differs from the parameter's, without an answer.
        if ap == Autopilot::Px4 && d.param_type != e.kind {
            self.param_refused(format!(
                "PARAM_SET {}: type {:?}, the parameter is {:?}",
                e.name, d.param_type, e.kind
            ));
            return;
        }
        let value = decode_value(ap, e.kind, d.param_value);
        let result = match e.slot {
            Typed(p) => {
                let before = self.params.values.get(p);
                self.params.values.set(p, value).map(|()| (p, before))
            }
            SystemId | Fixed(_) => Err(format!("{} is read-only on the bench", e.name)),
        };
        match result {
            Ok((p, before)) => {
                self.stats.param_sets_accepted += 1;
                if value != before {
                    self.events
                        .push(LinkEvent::ParamChanged(ParamChange { param: p, value }));
                }
            }
            Err(reason) => self.param_refused(format!("PARAM_SET {}: {reason}", e.name)),
        }
        // Both autopilots acknowledge a write with the value they hold; ArduPilot's
        // notification carries index −1.
        let reply_index = match ap {
            Autopilot::ArduPilot => u16::MAX,
            _ => i as u16,
        };
        self.send_param_value(i, reply_index);
    }

    fn param_refused(&mut self, reason: String) {
        self.stats.param_sets_rejected += 1;
        tracing::debug!(%reason, "parameter set refused");
        self.stats.last_reject_reason = Some(reason);
    }

    /// An unknown name or index: PX4 answers PARAM_ERROR DOES_NOT_EXIST, ArduPilot stays silent.
    fn param_does_not_exist(&mut self, id: &[u8; 16], index: i16, peer: (u8, u8)) {
        if self.cfg.autopilot != Autopilot::Px4 {
            return;
        }
        let mut param_id = [0u8; 16];
        if index < 0 {
            param_id = *id;
        }
        self.send(MavMessage::PARAM_ERROR(PARAM_ERROR_DATA {
            param_index: index,
            target_system: peer.0,
            target_component: peer.1,
            param_id: param_id.into(),
            error: MavParamError::MAV_PARAM_ERROR_DOES_NOT_EXIST,
            ..Default::default()
        }));
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn integers_are_bytewise_for_px4_and_cast_for_ardupilot() {
        let px4 = encode_value(Autopilot::Px4, I32, 2100.0);
        assert_eq!(px4.to_bits(), 2100);
        assert_eq!(decode_value(Autopilot::Px4, I32, px4), 2100.0);
        let ap = encode_value(Autopilot::ArduPilot, I16, 90.0);
        assert_eq!(ap, 90.0);
        assert_eq!(decode_value(Autopilot::ArduPilot, I16, 89.6), 90.0);
        assert_eq!(encode_value(Autopilot::Px4, F32, 1.5), 1.5);
    }

    #[test]
    fn every_typed_param_has_a_px4_name_and_tables_are_unique() {
        for p in VehicleParam::ALL {
            assert!(param_name(Autopilot::Px4, p).is_some(), "{p:?}");
        }
        for ap in [Autopilot::Px4, Autopilot::ArduPilot] {
            let t = table(ap);
            for (i, e) in t.iter().enumerate() {
                assert!(e.name.len() <= 16, "{}", e.name);
                assert!(t[i + 1..].iter().all(|o| o.name != e.name), "{}", e.name);
            }
        }
        assert_eq!(
            param_name(Autopilot::ArduPilot, P::OffboardLossTimeout),
            None
        );
    }

    #[test]
    fn set_checks_range_and_airspeed_order() {
        let mut p = VehicleParams::default();
        assert!(p.set(P::OffboardLossTimeout, f64::NAN).is_err());
        assert!(p.set(P::RollLimit, 90.0).is_err());
        assert!(p.set(P::MinAirspeed, 30.0).is_err(), "min above cruise");
        assert_eq!(p, VehicleParams::default(), "a refused set changes nothing");
        p.set(P::OffboardLossTimeout, 3.0).expect("in range");
        assert_eq!(p.offboard_loss_timeout_s, 3.0);
    }

    #[test]
    fn ids_without_nul_use_all_sixteen_bytes() {
        assert_eq!(id_bytes(b"ABCDEFGHIJKLMNOP"), b"ABCDEFGHIJKLMNOP");
        assert_eq!(id_bytes(b"NAV_ACC_RAD\0\0\0\0\0"), b"NAV_ACC_RAD");
    }
}
