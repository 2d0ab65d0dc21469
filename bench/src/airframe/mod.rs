//! The airframe: kinematics of eq. (1)–(4) integrated exactly, and the autopilot.
