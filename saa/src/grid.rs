//! grid (being built).
