//! The sense-and-avoid crate's integration tests, one binary (as ripgrep does):
//! each file below was its own test binary, each paying a link of its own.
//!
//! Process-wide state is shared now: temp paths carry a per-file prefix (and the
//! pid), and no test installs signal handlers, sets env vars or changes directory.

mod astar_api;
mod astar_paper;
mod astar_perf;
mod bezier_props;
mod distance_exact;
mod distance_incremental;
mod fly_confirm;
mod fly_generalise;
mod fly_mavlink_peer;
mod fly_rs400_regressions;
mod fly_support;
mod fly_units;
mod map_cli;
mod path_cli;
mod pattern_paper;
