//! `saa fly`'s MAVLink client listens to the bench only: on `udpout:` it binds the
//! loopback address for a bench on loopback and connects (the kernel drops anyone
//! else's datagrams); on `udpin:` the first source of a valid frame is the bench and
//! a second source is counted, never parsed.

use std::net::{SocketAddr, UdpSocket};
use std::time::Duration;

use mavlink::MavHeader;
use mavlink::dialects::common::{LOCAL_POSITION_NED_DATA, MavMessage};
use skybench_saa::fly::mavlink_client::MavClient;

fn state(t: u32, x: f32) -> Vec<u8> {
    let mut out = Vec::new();
    let h = MavHeader {
        system_id: 1,
        component_id: 1,
        sequence: 0,
    };
    let m = MavMessage::LOCAL_POSITION_NED(LOCAL_POSITION_NED_DATA {
        time_boot_ms: t,
        x,
        ..Default::default()
    });
    mavlink::write_v2_msg(&mut out, h, &m).expect("encode");
    out
}

/// Polls until something arrived (bounded) and returns the x of every state.
fn states(c: &mut MavClient) -> Vec<f64> {
    let mut xs = Vec::new();
    for _ in 0..50 {
        std::thread::sleep(Duration::from_millis(4));
        xs.extend(c.poll(0).states.iter().map(|s| s.position[0]));
    }
    xs
}

#[test]
fn udpout_binds_loopback_and_hears_only_the_bench() {
    let bench = UdpSocket::bind("127.0.0.1:0").expect("bench");
    let port = bench.local_addr().expect("addr").port();
    let mut c = MavClient::open(&format!("udpout:127.0.0.1:{port}")).expect("open");
    let local = c.local_addr().expect("local");
    assert!(local.ip().is_loopback(), "bound {local}, not loopback");
    let stranger = UdpSocket::bind("127.0.0.1:0").expect("stranger");
    stranger.send_to(&state(20, 666.0), local).expect("send");
    bench.send_to(&state(20, 1.0), local).expect("send");
    assert_eq!(states(&mut c), vec![1.0], "only the bench's state");
}

#[test]
fn udpin_locks_to_the_first_valid_source_and_counts_a_stranger() {
    let mut c = MavClient::open("udpin:127.0.0.1:0").expect("open");
    let local: SocketAddr = c.local_addr().expect("local");
    let bench = UdpSocket::bind("127.0.0.1:0").expect("bench");
    let stranger = UdpSocket::bind("127.0.0.1:0").expect("stranger");
    // Garbage first from the stranger: not a valid frame, no lock.
    stranger.send_to(b"\x00\x01\x02junk", local).expect("send");
    bench.send_to(&state(20, 1.0), local).expect("send");
    assert_eq!(states(&mut c), vec![1.0]);
    stranger.send_to(&state(40, 666.0), local).expect("send");
    bench.send_to(&state(40, 2.0), local).expect("send");
    assert_eq!(states(&mut c), vec![2.0], "the stranger's state was taken");
    assert_eq!(c.stats().stranger_datagrams, 1);
    assert_eq!(
        c.stats().first_stranger.as_deref(),
        Some(stranger.local_addr().expect("addr").to_string().as_str())
    );
    // Replies go to the bench only.
    c.send_heartbeat();
    bench
        .set_read_timeout(Some(Duration::from_millis(500)))
        .expect("timeout");
    let mut buf = [0u8; 512];
    assert!(bench.recv_from(&mut buf).is_ok());
    stranger.set_nonblocking(true).expect("nonblocking");
    assert!(stranger.recv_from(&mut buf).is_err());
}
