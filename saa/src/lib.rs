//! skybench-saa: the paper's sense-and-avoid system (Sect. 4 of the TU
//! Braunschweig paper) — occupancy grid and distance transforms (§4.1.1), A*
//! (§4.1.2), TCAS-like turn patterns and Bézier curves (§4.1.3).
//!
//! This crate never depends on the bench: the flight software talks to the
//! bench only through the serial line and MAVLink, like any other.

pub mod astar;
pub mod bezier;
pub mod distance;
pub mod fly;
pub mod grid;
pub mod gridio;
pub mod pattern;
pub mod textgrid;
