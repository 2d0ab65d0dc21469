//! Campaign statistics (to be written).
