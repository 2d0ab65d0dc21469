//! The RS400 byte protocol, its profiles, line timing and transports.
