//! bezier (being built).
