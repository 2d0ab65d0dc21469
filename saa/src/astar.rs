//! astar (being built).
