//! distance (being built).
