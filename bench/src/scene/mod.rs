//! Scene files: the TOML format, its validation with located errors, its JSON
//! Schema, and the validated [`model`] every other module consumes.

pub mod model;

pub use model::*;
