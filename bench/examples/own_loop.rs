//! Embeds the bench: runs a scene on [`skybench::rig::Rig`] with your own
//! flight-software launcher and your own lockstep loop, without the harness.
//!
//! ```sh
//! cargo run -p skybench --example own_loop -- scenes/paper/fig14-short.toml \
//!     'target/debug/saa fly --rs400 {rs400} --baud {baud} --mavlink {mavlink}'
//! ```
//!
//! The command is run by `sh -c` after `{rs400}`, `{baud}` and `{mavlink}` are
//! replaced by the rig's RS400 pty, its baud and the MAVLink address to open.
//! The loop answers the same questions the harness's runner does — has the
//! flight software connected, has it acknowledged this state, is it still
//! alive — in the simplest way, and prints what happened.

use std::error::Error;
use std::path::Path;
use std::process::{Child, Command};
use std::time::{Duration, Instant};

use skybench::rig::{Rig, RigConfig};
use skybench::rs400::LinkState;
use skybench::scene;

/// State period, µs (50 Hz, as the harness).
const TICK_US: u64 = 20_000;
/// Wall time the flight software gets to connect, and to answer one state.
const PATIENCE: Duration = Duration::from_secs(10);

fn main() -> Result<(), Box<dyn Error>> {
    let args: Vec<String> = std::env::args().skip(1).collect();
    let [scene_path, command] = args.as_slice() else {
        return Err(
            "usage: own_loop SCENE.toml 'FSW COMMAND with {rs400} {baud} {mavlink}'".into(),
        );
    };
    let scene = scene::load_file(Path::new(scene_path))?;
    // Lockstep, a new pty, the vehicle link on an ephemeral loopback UDP port.
    let mut rig = Rig::new(&scene, &RigConfig::default())?;
    let mut fsw = launch(command, &rig)?;

    // Sim time starts once the FSW has spoken MAVLink and opened its range finder.
    let since = Instant::now();
    while !rig.mavlink_connected() || rig.line_state() != LinkState::Connected {
        rig.connect_poll(Duration::from_millis(10));
        if fsw.try_wait()?.is_some() || since.elapsed() > PATIENCE {
            let _ = fsw.kill();
            return Err("the flight software did not connect".into());
        }
    }
    let mut rig = rig.start()?;

    let end_us = (scene.duration_s * 1e6) as u64;
    let (mut t, mut shots, mut waypoints) = (0, 0, Vec::new());
    let outcome = loop {
        // The state of t leaves; lockstep: wait until the FSW has answered it.
        if let Some(stamp) = rig.publish_state() {
            let since = Instant::now();
            while !rig.acknowledged(stamp) {
                rig.poll_link(Duration::from_millis(20));
                if since.elapsed() > PATIENCE || fsw.try_wait()?.is_some() {
                    break;
                }
            }
        }
        rig.service_line();
        let happened = rig.drain();
        shots += happened.shots.len();
        waypoints.extend(happened.waypoints);
        if happened.mission_complete {
            break "mission complete";
        }
        if fsw.try_wait()?.is_some() {
            break "flight software exited";
        }
        if t >= end_us {
            break "scene duration reached";
        }
        t = (t + TICK_US).min(end_us);
        rig.step(t);
    };
    let _ = fsw.kill();
    let _ = fsw.wait();
    let (report, _) = rig.finish();
    println!(
        "{}: {outcome} at {:.2} s; {shots} shots, {} frames on the line, waypoints {waypoints:?}, \
         {:.1} s offboard",
        scene.name,
        t as f64 / 1e6,
        report.device.frames_sent,
        report.offboard_us as f64 / 1e6,
    );
    Ok(())
}

/// Starts the flight software pointed at the rig's ports.
fn launch(template: &str, rig: &Rig) -> std::io::Result<Child> {
    let command = template
        .replace("{rs400}", &rig.rs400_path().display().to_string())
        .replace("{baud}", &rig.baud().to_string())
        .replace("{mavlink}", &rig.mavlink_peer().unwrap_or_default());
    // `exec`: the child is the FSW itself, so killing it leaves nothing behind.
    Command::new("sh")
        .arg("-c")
        .arg(format!("exec {command}"))
        .spawn()
}
