//! Errors of the vehicle link: bad addresses and transport failures.

use thiserror::Error;

/// Everything that can go wrong opening or driving the vehicle link.
#[derive(Debug, Error)]
pub enum LinkError {
    /// The address string does not have one of the accepted forms.
    #[error("vehicle link address `{address}`: {reason}")]
    BadAddress {
        /// The address as given.
        address: String,
        /// What is wrong with it.
        reason: String,
    },
    /// An I/O operation on the transport failed.
    #[error("vehicle link {place}")]
    Io {
        /// What the link was doing (`binding udpin:0.0.0.0:14540`, …).
        place: String,
        /// The underlying error.
        #[source]
        source: std::io::Error,
    },
    /// The serial port could not be opened or configured.
    #[error("vehicle link serial port {path}")]
    Serial {
        /// Device path.
        path: String,
        /// The underlying error.
        #[source]
        source: serialport::Error,
    },
}

impl LinkError {
    /// Shorthand for an I/O error with its place.
    pub(crate) fn io(place: impl Into<String>, source: std::io::Error) -> Self {
        LinkError::Io {
            place: place.into(),
            source,
        }
    }

    /// Shorthand for an address error.
    pub(crate) fn bad(address: &str, reason: impl Into<String>) -> Self {
        LinkError::BadAddress {
            address: address.to_string(),
            reason: reason.into(),
        }
    }
}
