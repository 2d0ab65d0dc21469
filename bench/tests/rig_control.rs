//! The vehicle really flies what the link acknowledged: a rig (sim, pty, UDP
//! link) driven tick by tick with a loopback peer sending what MAVSDK and
//! pymavlink send — Hold circles where it was entered, RTL comes home and
//! circles there, a body-frame yaw rate and an attitude target turn the
//! aircraft at the rates they ask for, ArduPilot GUIDED flies a global
//! setpoint and keeps GUIDED when setpoints stop — for both personalities.
#![allow(deprecated)]

use crate::link_common::command_long as cmd;
use std::net::{SocketAddr, UdpSocket};
use std::path::Path;
use std::time::Duration;

use mavlink::MavHeader;
use mavlink::dialects::common::*;
use skybench::airframe::wrap_pi;
use skybench::link::{Autopilot, FlightMode};
use skybench::rig::{Rig, RigConfig};
use skybench::scene::{self, Scene};

/// The loop's tick, µs (50 Hz, as the harness).
const TICK_US: u64 = 20_000;
/// Allowed distance from the loiter circle once settled, metres.
const CIRCLE_TOLERANCE_M: f64 = 8.0;

/// A scene without obstacles: start 50 m above the origin heading north, one
/// waypoint `north_m` ahead.
fn scene(north_m: f64) -> Scene {
    let text = format!(
        "name = \"rig-control\"\nduration_s = 900\n[vehicle]\nposition_m = [0, 0, -50]\n\
         [[mission.waypoints]]\nposition_m = [{north_m}, 0, -50]\n"
    );
    scene::load_str(&text, "rig-control", Path::new(".")).expect("scene")
}

/// A rig and a peer posing as the flight software (it has spoken, so the link knows it).
struct Bench {
    rig: Rig,
    sock: UdpSocket,
    to: SocketAddr,
    seq: u8,
}

impl Bench {
    fn new(autopilot: Autopilot, north_m: f64) -> Bench {
        let cfg = RigConfig {
            autopilot,
            ..RigConfig::default()
        };
        let rig = Rig::new(&scene(north_m), &cfg).expect("rig");
        let peer = rig.mavlink_peer().expect("link");
        let port: u16 = peer
            .rsplit(':')
            .next()
            .and_then(|p| p.parse().ok())
            .expect("port");
        let sock = UdpSocket::bind("127.0.0.1:0").expect("bind");
        sock.set_nonblocking(true).expect("nonblocking");
        let to: SocketAddr = format!("127.0.0.1:{port}").parse().expect("addr");
        let mut b = Bench {
            rig,
            sock,
            to,
            seq: 0,
        };
        b.send(&MavMessage::HEARTBEAT(HEARTBEAT_DATA::default()));
        b.rig.connect_poll(Duration::from_millis(200));
        assert!(b.rig.mavlink_connected());
        b
    }

    fn start(self) -> Bench {
        Bench {
            rig: self.rig.start().expect("start"),
            ..self
        }
    }

    fn send(&mut self, msg: &MavMessage) {
        let mut buf = Vec::new();
        let header = MavHeader {
            system_id: 1,
            component_id: 196,
            sequence: self.seq,
        };
        self.seq = self.seq.wrapping_add(1);
        mavlink::write_v2_msg(&mut buf, header, msg).expect("encode");
        self.sock.send_to(&buf, self.to).expect("send");
    }

    /// Sends `msg` and applies it at the current sim time.
    fn command(&mut self, msg: &MavMessage) {
        self.send(msg);
        assert!(self.rig.poll_link(Duration::from_millis(200)) <= 1);
        self.drain_socket();
    }

    fn drain_socket(&self) {
        let mut buf = [0u8; 65536];
        while self.sock.recv_from(&mut buf).is_ok() {}
    }

    fn t_s(&self) -> f64 {
        self.rig.now_us() as f64 * 1e-6
    }

    /// Flies until sim time `until_s`, calling `each` before every tick's step.
    fn fly_to(&mut self, until_s: f64, mut each: impl FnMut(&mut Bench)) {
        let end = (until_s * 1e6).round() as u64;
        while self.rig.now_us() < end {
            self.rig.publish_state();
            each(self);
            self.rig.poll_link(Duration::ZERO);
            self.rig.service_line();
            self.rig.drain();
            self.drain_socket();
            let t = self.rig.now_us() + TICK_US;
            self.rig.step(t);
        }
    }

    fn position(&self) -> [f64; 3] {
        let p = self.rig.state().position;
        [p.x, p.y, p.z]
    }
}

/// Latitude/longitude of a point `east_m` east of the scenes' origin.
fn east_of_origin(east_m: f64) -> (f64, f64) {
    let origin = scene(1.0).origin;
    let probe = skybench::frames::ned_to_geodetic(
        &origin,
        &skybench::nalgebra::Vector3::new(0.0, east_m, 0.0),
    );
    (probe.lat_rad.to_degrees(), probe.lon_rad.to_degrees())
}

fn horizontal(a: [f64; 3], b: [f64; 3]) -> f64 {
    (a[0] - b[0]).hypot(a[1] - b[1])
}

/// Flies on, checking every tick after `settle_s` that the vehicle stays on the
/// circle of `radius_m` around `center` at its altitude, and that it goes round.
fn assert_circles(b: &mut Bench, center: [f64; 3], radius_m: f64, settle_s: f64, until_s: f64) {
    b.fly_to(b.t_s() + settle_s, |_| {});
    let (mut worst, mut turned) = (0.0f64, 0.0f64);
    let mut last = b.rig.state().heading_rad;
    b.fly_to(until_s, |b| {
        let p = b.position();
        worst = worst.max((horizontal(p, center) - radius_m).abs());
        assert!(
            (p[2] - center[2]).abs() < 2.0,
            "altitude {p:?} vs {center:?}"
        );
        let h = b.rig.state().heading_rad;
        turned += wrap_pi(h - last);
        last = h;
    });
    assert!(
        worst <= CIRCLE_TOLERANCE_M,
        "off the {radius_m} m circle by {worst:.1} m"
    );
    assert!(
        turned.abs() > std::f64::consts::TAU,
        "turned only {turned:.2} rad"
    );
}

#[test]
fn px4_hold_circles_the_point_where_it_was_entered() {
    let mut b = Bench::new(Autopilot::Px4, 3000.0).start();
    b.fly_to(10.0, |_| {});
    assert_eq!(b.rig.flying_mode(), FlightMode::Auto);
    let entry = b.position();
    // MAVSDK Action.hold().
    b.command(&cmd(
        MavCmd::MAV_CMD_DO_SET_MODE,
        [129.0, 4.0, 3.0, 0.0, 0.0, 0.0, 0.0],
    ));
    assert_eq!(b.rig.flying_mode(), FlightMode::Hold);
    b.rig.set_loiter_radius_m(80.0);
    assert_circles(&mut b, entry, 80.0, 60.0, 200.0);
    assert_eq!(b.rig.flying_mode(), FlightMode::Hold);
    // Back to the mission: it heads north again, away from the circle.
    b.command(&cmd(
        MavCmd::MAV_CMD_DO_SET_MODE,
        [129.0, 4.0, 4.0, 0.0, 0.0, 0.0, 0.0],
    ));
    assert_eq!(b.rig.flying_mode(), FlightMode::Auto);
    b.fly_to(260.0, |_| {});
    assert!(b.position()[0] > entry[0] + 300.0, "{:?}", b.position());
}

#[test]
fn rtl_flies_home_at_the_rtl_altitude_and_circles_there() {
    for (ap, rtl_alt, radius) in [
        (Autopilot::Px4, 60.0, 80.0),
        (Autopilot::ArduPilot, 100.0, 60.0),
    ] {
        let mut b = Bench::new(ap, 3000.0).start();
        b.fly_to(40.0, |_| {});
        assert!(b.position()[0] > 500.0);
        b.command(&cmd(MavCmd::MAV_CMD_NAV_RETURN_TO_LAUNCH, [0.0; 7]));
        assert_eq!(b.rig.flying_mode(), FlightMode::Rtl, "{ap:?}");
        let home = b.rig.home_ned();
        assert_eq!((home.x, home.y, home.z), (0.0, 0.0, 0.0));
        // ~600 m back at ~15 m/s, then the climb to the RTL altitude settles.
        assert_circles(&mut b, [0.0, 0.0, -rtl_alt], radius, 120.0, 260.0);
        assert_eq!(b.rig.flying_mode(), FlightMode::Rtl);
    }
}

#[test]
fn px4_goto_location_flies_to_the_point_and_circles_it() {
    let mut b = Bench::new(Autopilot::Px4, 3000.0).start();
    b.fly_to(2.0, |_| {});
    // 500 m east of the origin at 70 m above home (the origin is 84 m MSL).
    let (lat, lon) = east_of_origin(500.0);
    b.command(&MavMessage::COMMAND_INT(COMMAND_INT_DATA {
        param2: 1.0,
        param4: f32::NAN,
        x: (lat * 1e7).round() as i32,
        y: (lon * 1e7).round() as i32,
        z: 154.0,
        command: MavCmd::MAV_CMD_DO_REPOSITION,
        target_system: 1,
        target_component: 1,
        frame: MavFrame::MAV_FRAME_GLOBAL_INT,
        ..Default::default()
    }));
    assert_eq!(b.rig.flying_mode(), FlightMode::Guided);
    assert_circles(&mut b, [0.0, 500.0, -70.0], 80.0, 100.0, 220.0);
}

/// MAVSDK Offboard.set_velocity_body(forward, 0, 0, yaw rate): mask 1479, BODY_NED.
fn velocity_body(t_ms: u32, yaw_rate_dps: f32) -> MavMessage {
    MavMessage::SET_POSITION_TARGET_LOCAL_NED(SET_POSITION_TARGET_LOCAL_NED_DATA {
        time_boot_ms: t_ms,
        vx: 15.0,
        yaw_rate: yaw_rate_dps.to_radians(),
        type_mask: PositionTargetTypemask::from_bits_retain(1479),
        target_system: 1,
        target_component: 1,
        coordinate_frame: MavFrame::MAV_FRAME_BODY_NED,
        ..Default::default()
    })
}

/// Streams `msg_at(t_ms)` every tick from now to `until_s` and returns the heading
/// turned (rad) between `from_s` and `until_s`.
fn turn_while_streaming(
    b: &mut Bench,
    from_s: f64,
    until_s: f64,
    msg_at: impl Fn(u32) -> MavMessage,
) -> f64 {
    let stream = |b: &mut Bench| {
        let t = (b.rig.now_us() / 1000) as u32;
        b.send(&msg_at(t));
        b.rig.poll_link(Duration::from_millis(100));
    };
    b.fly_to(from_s, stream);
    let start = b.rig.state().heading_rad;
    let mut turned = 0.0;
    let mut last = start;
    b.fly_to(until_s, |b| {
        stream(b);
        let h = b.rig.state().heading_rad;
        turned += wrap_pi(h - last);
        last = h;
    });
    turned
}

#[test]
fn body_frame_yaw_rate_turns_the_aircraft_at_that_rate() {
    let mut b = Bench::new(Autopilot::Px4, 3000.0).start();
    b.fly_to(1.0, |_| {});
    let turned = turn_while_streaming(&mut b, 4.0, 9.0, |t| velocity_body(t, 18.0));
    assert_eq!(b.rig.flying_mode(), FlightMode::Offboard);
    // 5 s at 18 °/s (the default airframe's limit): 90°.
    assert!(
        (turned.to_degrees() - 90.0).abs() < 2.0,
        "turned {:.1}°",
        turned.to_degrees()
    );
    // A left turn at 10 °/s.
    let turned = turn_while_streaming(&mut b, 12.0, 17.0, |t| velocity_body(t, -10.0));
    assert!(
        (turned.to_degrees() + 50.0).abs() < 2.0,
        "turned {:.1}°",
        turned.to_degrees()
    );
    // Setpoints stop: PX4 returns to the mission after the offboard timeout.
    b.fly_to(19.0, |_| {});
    assert_eq!(b.rig.flying_mode(), FlightMode::Auto);
}

fn attitude_target(t_ms: u32, mask: u8, q: [f32; 4], yaw_rate: f32, thrust: f32) -> MavMessage {
    MavMessage::SET_ATTITUDE_TARGET(SET_ATTITUDE_TARGET_DATA {
        time_boot_ms: t_ms,
        target_system: 1,
        target_component: 1,
        type_mask: AttitudeTargetTypemask::from_bits_retain(mask),
        q,
        body_yaw_rate: yaw_rate,
        thrust,
        ..Default::default()
    })
}

#[test]
fn attitude_targets_turn_as_a_coordinated_turn_and_hold_level_at_half_thrust() {
    let mut b = Bench::new(Autopilot::Px4, 3000.0).start();
    b.fly_to(1.0, |_| {});
    let z0 = b.position()[2];
    // MAVSDK set_attitude(roll 20°, pitch 0, yaw 0, thrust 0.5).
    let half = 10f32.to_radians();
    let q = [half.cos(), half.sin(), 0.0, 0.0];
    let v = b.rig.state().airspeed_mps;
    let turned = turn_while_streaming(&mut b, 4.0, 9.0, |t| attitude_target(t, 0x07, q, 0.0, 0.5));
    let want = 5.0 * 9.806_65 * 20f64.to_radians().tan() / v;
    assert!(
        (turned - want).abs() < 0.03,
        "turned {turned:.3} rad, want {want:.3}"
    );
    assert!((b.position()[2] - z0).abs() < 1.0, "level at pitch 0");
    // MAVSDK set_attitude_rate(0, 0, 12 °/s, thrust 0.5): the body yaw rate is the turn rate.
    let turned = turn_while_streaming(&mut b, 12.0, 17.0, |t| {
        attitude_target(t, 0x80, [0.0; 4], 12f32.to_radians(), 0.5)
    });
    assert!(
        (turned.to_degrees() - 60.0).abs() < 2.0,
        "turned {:.1}°",
        turned.to_degrees()
    );
    // Full thrust climbs.
    let z1 = b.position()[2];
    turn_while_streaming(&mut b, 18.0, 28.0, |t| {
        attitude_target(t, 0x80, [0.0; 4], 0.0, 1.0)
    });
    assert!(
        b.position()[2] < z1 - 10.0,
        "climbed from {z1} to {}",
        b.position()[2]
    );
}

#[test]
fn ardupilot_guided_flies_a_global_setpoint_and_stays_guided_when_they_stop() {
    let mut b = Bench::new(Autopilot::ArduPilot, 3000.0).start();
    b.fly_to(1.0, |_| {});
    // A target 400 m east, 60 m above home.
    let east = 400.0;
    let (lat, lon) = east_of_origin(east);
    let sp = move |t: u32| {
        MavMessage::SET_POSITION_TARGET_GLOBAL_INT(SET_POSITION_TARGET_GLOBAL_INT_DATA {
            time_boot_ms: t,
            lat_int: (lat * 1e7).round() as i32,
            lon_int: (lon * 1e7).round() as i32,
            alt: 60.0,
            type_mask: PositionTargetTypemask::from_bits_retain(0x0FF8),
            target_system: 1,
            target_component: 1,
            coordinate_frame: MavFrame::MAV_FRAME_GLOBAL_RELATIVE_ALT_INT,
            ..Default::default()
        })
    };
    // Not in GUIDED yet: ArduPlane ignores it (the link says why); AUTO goes on.
    b.command(&sp(1000));
    assert_eq!(b.rig.flying_mode(), FlightMode::Auto);
    b.command(&cmd(
        MavCmd::MAV_CMD_DO_SET_MODE,
        [1.0, 15.0, 0.0, 0.0, 0.0, 0.0, 0.0],
    ));
    assert_eq!(b.rig.flying_mode(), FlightMode::Guided);
    let mut closest = f64::INFINITY;
    b.fly_to(70.0, |b| {
        let t = (b.rig.now_us() / 1000) as u32;
        b.send(&sp(t));
        b.rig.poll_link(Duration::from_millis(100));
        closest = closest.min(horizontal(b.position(), [0.0, east, 0.0]));
    });
    assert_eq!(b.rig.flying_mode(), FlightMode::Offboard);
    assert!(closest < 30.0, "closest approach {closest:.1} m");
    // Setpoints stop: ArduPlane stays in GUIDED, circling where it is.
    b.fly_to(75.0, |_| {});
    assert_eq!(b.rig.flying_mode(), FlightMode::Guided);
}
