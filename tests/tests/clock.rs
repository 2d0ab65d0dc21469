//! The run's clock end to end: `auto` gives lockstep to a flight software that
//! answers with the state's stamp and paced time to one that does not (its own
//! clock, or silence); lockstep never trusts stamps from another clock; a
//! client that only listens finds the vehicle.

use std::time::Duration;

use skybench::scene::{Scene, load_str};
use skybench_e2e::open_field_scene;
use skybench_harness::runner::{ClockChoice, ClockMode, EndReason, RunConfig, RunOutcome, run};

use crate::support::test_fsw;

fn scene(duration_s: f64) -> Scene {
    load_str(
        &open_field_scene(duration_s),
        "clock",
        std::path::Path::new("."),
    )
    .expect("scene")
}

fn with(clock: ClockChoice, args: &str) -> RunConfig {
    RunConfig {
        clock,
        fsw: Some(test_fsw(args)),
        ..RunConfig::default()
    }
}

fn decision(o: &RunOutcome) -> &skybench_harness::runner::ClockDecision {
    o.clock_decision.as_ref().expect("a clock was decided")
}

#[test]
fn auto_gives_lockstep_to_a_flight_software_that_answers_with_the_state_stamp() {
    let s = scene(15.0);
    let cfg = with(ClockChoice::Auto, "--mode follow-mission");
    let a = run(&s, &cfg).expect("run");
    let d = decision(&a);
    assert_eq!(d.requested, ClockChoice::Auto);
    assert_eq!(d.used, ClockMode::Lockstep, "{}", d.describe());
    assert_eq!(a.clock, ClockMode::Lockstep);
    assert!(d.reason.contains("lockstep rule"), "{}", d.reason);
    assert_eq!(a.reason, EndReason::Duration, "{a:#?}");
    // Decided lockstep, the run is as deterministic as an explicit lockstep one.
    let b = run(&s, &cfg).expect("run again");
    assert_eq!(a.poses, b.poses);
    assert_eq!(a.shots, b.shots);
    let link = a.link_stats.as_ref().expect("link");
    assert_eq!(link.acks_untrusted, 0, "{:?}", link.first_untrusted_ack);
}

#[test]
fn auto_paces_a_flight_software_that_stamps_its_own_clock() {
    let s = scene(3.0);
    // Its uptime starts 5 s ahead of the bench's sim time, as a MAVSDK app's does
    // after it spent a few seconds connecting.
    let o = run(&s, &with(ClockChoice::Auto, "--mode own-clock --t1 5")).expect("run");
    let d = decision(&o);
    assert_eq!(d.used, ClockMode::Realtime, "{}", d.describe());
    assert!(d.reason.contains("own clock"), "{}", d.reason);
    assert_eq!(o.reason, EndReason::Duration, "never a stall: {o:#?}");
    assert!(
        o.offboard_time_s > 1.0,
        "its setpoints were flown: {} s offboard",
        o.offboard_time_s
    );
    let link = o.link_stats.as_ref().expect("link");
    assert!(link.acks_untrusted > 0);
    let first = link.first_untrusted_ack.as_ref().expect("first untrusted");
    assert_eq!(first.message, "SET_POSITION_TARGET_LOCAL_NED");
    assert!(first.stamp_ms >= 5000, "{first:?}");
}

#[test]
fn auto_paces_a_flight_software_that_stamps_nothing_after_the_probe() {
    let s = scene(2.0);
    let cfg = RunConfig {
        clock_probe: Duration::from_millis(500),
        ..with(ClockChoice::Auto, "--mode silent")
    };
    let o = run(&s, &cfg).expect("run");
    let d = decision(&o);
    assert_eq!(d.used, ClockMode::Realtime, "{}", d.describe());
    assert!(d.reason.contains("no answer"), "{}", d.reason);
    assert_eq!(o.reason, EndReason::Duration, "{o:#?}");
    assert!(o.sim_time_s >= 2.0);
}

#[test]
fn lockstep_does_not_trust_stamps_from_another_clock() {
    let s = scene(10.0);
    let cfg = RunConfig {
        stall_timeout: Duration::from_millis(1500),
        ..with(ClockChoice::Lockstep, "--mode own-clock --t1 5")
    };
    let o = run(&s, &cfg).expect("run");
    assert_eq!(
        o.reason,
        EndReason::FswStalled,
        "stamps of the FSW's uptime must not gate the run: {o:#?}"
    );
    assert!(
        o.sim_time_s < 0.1,
        "stalled at the first state: {}",
        o.sim_time_s
    );
    let link = o.link_stats.as_ref().expect("link");
    assert!(link.acks_untrusted > 0);
    let first = link.first_untrusted_ack.as_ref().expect("first");
    assert!(first.why.contains("ahead"), "{first:?}");
    assert_eq!(decision(&o).requested, ClockChoice::Lockstep);
}

#[test]
fn a_client_that_only_listens_finds_the_vehicle_on_udpout() {
    // A free port for the client to listen on (bound, then released for it).
    let port = std::net::UdpSocket::bind("127.0.0.1:0")
        .and_then(|s| s.local_addr())
        .expect("free port")
        .port();
    let s = scene(3.0);
    let cfg = RunConfig {
        mavlink: Some(format!("udpout:127.0.0.1:{port}")),
        connect_timeout: Duration::from_secs(5),
        ..with(ClockChoice::Auto, "--mode follow-mission")
    };
    // The FSW gets `udpin:0.0.0.0:PORT` and sends nothing until it hears the vehicle.
    let o = run(&s, &cfg).expect("run");
    assert_eq!(o.reason, EndReason::Duration, "{o:#?}");
    let link = o.link_stats.as_ref().expect("link");
    assert!(
        link.mission_downloads >= 1,
        "the listener found the vehicle and fetched the mission"
    );
    assert_eq!(decision(&o).used, ClockMode::Lockstep);
}
