//! gridio (being built).
