//! The bench library's integration tests, one binary (as ripgrep does): each file
//! below was its own test binary, and linking rapier, parry and mavlink into
//! every one of them dominated `cargo test` on a small machine.
//!
//! Process-wide state is shared now: temp paths carry a per-file prefix (and the
//! pid), and no test installs signal handlers, sets env vars or changes directory.

// Helpers, compiled once for all the tests.
/// Bad-input cases made at test time (FIFOs, devices, sparse and huge files).
mod bad_input_gen;
/// Scenes and beams the beam and world tests share.
mod beam_support;
/// The loopback MAVLink peer the vehicle-link tests share.
mod link_common;

// The tests, one module per former test binary.
mod airframe_autopilot;
mod airframe_kinematics;
mod bad_input;
mod beam_cast;
mod beam_convergence;
mod beam_detect_reference;
mod beam_detection;
mod beam_geometry;
mod beam_physics;
mod beam_plane;
mod fault_overrides;
mod link_control;
mod link_params;
mod link_signing;
mod link_tcp;
mod link_udp;
mod mesh_load;
mod mesh_regressions;
mod rig_control;
mod rs400_codec;
mod rs400_pty;
mod scene_errors;
mod scene_files;
mod scene_load;
mod world_build;
