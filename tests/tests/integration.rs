//! The end-to-end tests, one binary (as ripgrep does): each file below was its
//! own test binary, and linking the bench and the harness into every one of
//! them dominated `cargo test` on a small machine.
//!
//! Process-wide state is shared now: temp paths carry a per-file prefix (and the
//! pid), and no test installs signal handlers, sets env vars or changes directory.
//!
//! The client tests (MAVSDK, MAVProxy, pymavlink: `tests/clients.rs`) are not
//! here but a binary of their own, `clients`: their runs are paced in wall-clock
//! time and the client libraries keep wall-clock watchdogs, while the lockstep
//! runs here (`saa fly`, `test_fsw`) take a core and more for as long as they
//! fly, and with eight test threads (`.cargo/config.toml`) they ran beside the
//! long client tests.
//! The paced runs left here fly `test_fsw`, which keeps no wall-clock watchdog
//! and whose tests assert in sim time only: starved of CPU they run late, not
//! wrong. Do not add a test with a wall-clock client here.

// Helpers, compiled once for all the tests.
/// Flying a scene with `saa fly` and judging it, shared by the saa closed-loop tests.
mod support;

// The tests, one module per former test binary.
/// Attribution of failures to the flight software or the sensor, on scenes built for it.
mod attribution_e2e;
mod clock;
mod closed_loop;
mod faults_e2e;
/// A second socket on the vehicle link, forged stamps, a garbage flood before connect.
mod hostile_peer;
/// The FSW's process tree, Ctrl-C, SIGKILL, descriptors, below-ground collisions.
mod process_tree;
mod saa_closed_loop;
mod saa_faults;
/// The held-out encounter set `encounters/unseen/`: every file loads and carries the pass mark.
mod unseen_scenes;
