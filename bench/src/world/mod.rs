//! The Rapier/Parry world built from a scene: colliders, movers, queries.
