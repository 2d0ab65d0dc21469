//! Link addresses (`udpout:`, `udpin:`, `tcpout:`, `tcpin:`, `serial:`) and
//! the complementary address the flight software must use.

use super::error::LinkError;

/// The default bench address: PX4's offboard-API convention (UDP 14540); the
/// bench sends to it, the flight software listens on it.
pub const DEFAULT_ADDRESS: &str = "udpout:127.0.0.1:14540";

/// A parsed link address. "out" means the bench initiates (sends to / connects
/// to) the flight software; "in" means the bench binds and waits.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum LinkAddress {
    /// Bench binds an ephemeral local port and sends to `host:port`.
    UdpOut {
        /// Destination host (name or IP; IPv6 without brackets).
        host: String,
        /// Destination port.
        port: u16,
    },
    /// Bench binds `host:port` (port 0 = ephemeral) and answers whoever sent last.
    UdpIn {
        /// Bind host.
        host: String,
        /// Bind port.
        port: u16,
    },
    /// Bench connects to a TCP server at `host:port`.
    TcpOut {
        /// Server host.
        host: String,
        /// Server port.
        port: u16,
    },
    /// Bench listens on `host:port` (port 0 = ephemeral) and serves one client at a time.
    TcpIn {
        /// Listen host.
        host: String,
        /// Listen port.
        port: u16,
    },
    /// Bench opens a serial device (or pty) at a baud rate.
    Serial {
        /// Device path.
        path: String,
        /// Baud rate.
        baud: u32,
    },
}

impl LinkAddress {
    /// Parses `scheme:host:port` or `serial:path:baud`.
    pub fn parse(address: &str) -> Result<Self, LinkError> {
        let (scheme, rest) = address.split_once(':').ok_or_else(|| {
            LinkError::bad(
                address,
                "expected `scheme:…` (udpout, udpin, tcpout, tcpin, serial)",
            )
        })?;
        let host_port = |rest: &str| -> Result<(String, u16), LinkError> {
            let (host, port) = rest
                .rsplit_once(':')
                .ok_or_else(|| LinkError::bad(address, "expected `host:port` after the scheme"))?;
            let host = host.trim_start_matches('[').trim_end_matches(']');
            if host.is_empty() {
                return Err(LinkError::bad(address, "empty host"));
            }
            let port: u16 = port.parse().map_err(|_| {
                LinkError::bad(address, format!("port `{port}` is not a number 0–65535"))
            })?;
            Ok((host.to_string(), port))
        };
        match scheme {
            "udpout" | "udpin" | "tcpout" | "tcpin" => {
                let (host, port) = host_port(rest)?;
                if port == 0 && matches!(scheme, "udpout" | "tcpout") {
                    return Err(LinkError::bad(address, "cannot send to port 0"));
                }
                Ok(match scheme {
                    "udpout" => LinkAddress::UdpOut { host, port },
                    "udpin" => LinkAddress::UdpIn { host, port },
                    "tcpout" => LinkAddress::TcpOut { host, port },
                    _ => LinkAddress::TcpIn { host, port },
                })
            }
            "serial" => {
                let (path, baud) = rest
                    .rsplit_once(':')
                    .ok_or_else(|| LinkError::bad(address, "expected `serial:/dev/…:baud`"))?;
                let baud: u32 = baud.parse().map_err(|_| {
                    LinkError::bad(address, format!("baud `{baud}` is not a number"))
                })?;
                if path.is_empty() || baud == 0 {
                    return Err(LinkError::bad(address, "empty device path or zero baud"));
                }
                Ok(LinkAddress::Serial {
                    path: path.to_string(),
                    baud,
                })
            }
            other => Err(LinkError::bad(
                address,
                format!(
                    "unknown scheme `{other}` (expected udpout, udpin, tcpout, tcpin or serial)"
                ),
            )),
        }
    }

    /// The address the flight software must open to talk to a bench that opened `self`.
    /// A wildcard bind host (`0.0.0.0`, `::`) is answered with loopback; the
    /// complement of an "out" address listens on all interfaces.
    pub fn peer(&self) -> String {
        let reachable = |host: &str| match host {
            "0.0.0.0" => "127.0.0.1".to_string(),
            "::" => "::1".to_string(),
            h => h.to_string(),
        };
        let wildcard = |host: &str| {
            if host.contains(':') {
                "::".to_string()
            } else {
                "0.0.0.0".to_string()
            }
        };
        match self {
            LinkAddress::UdpOut { host, port } => {
                format!("udpin:{}", host_port(&wildcard(host), *port))
            }
            LinkAddress::UdpIn { host, port } => {
                format!("udpout:{}", host_port(&reachable(host), *port))
            }
            LinkAddress::TcpOut { host, port } => {
                format!("tcpin:{}", host_port(&wildcard(host), *port))
            }
            LinkAddress::TcpIn { host, port } => {
                format!("tcpout:{}", host_port(&reachable(host), *port))
            }
            // A serial line has no complement the bench can name: the flight
            // software opens its own end of the cable (or the pty's other side).
            LinkAddress::Serial { path, baud } => format!("serial:{path}:{baud}"),
        }
    }

    /// The same address with the port replaced (used once an ephemeral port is bound).
    pub(crate) fn with_port(&self, new_port: u16) -> Self {
        let mut a = self.clone();
        match &mut a {
            LinkAddress::UdpOut { port, .. }
            | LinkAddress::UdpIn { port, .. }
            | LinkAddress::TcpOut { port, .. }
            | LinkAddress::TcpIn { port, .. } => *port = new_port,
            LinkAddress::Serial { .. } => {}
        }
        a
    }
}

impl std::fmt::Display for LinkAddress {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            LinkAddress::UdpOut { host, port } => write!(f, "udpout:{}", host_port(host, *port)),
            LinkAddress::UdpIn { host, port } => write!(f, "udpin:{}", host_port(host, *port)),
            LinkAddress::TcpOut { host, port } => write!(f, "tcpout:{}", host_port(host, *port)),
            LinkAddress::TcpIn { host, port } => write!(f, "tcpin:{}", host_port(host, *port)),
            LinkAddress::Serial { path, baud } => write!(f, "serial:{path}:{baud}"),
        }
    }
}

/// `host:port`, with IPv6 hosts in brackets so the result resolves with `ToSocketAddrs`.
pub(crate) fn host_port(host: &str, port: u16) -> String {
    if host.contains(':') {
        format!("[{host}]:{port}")
    } else {
        format!("{host}:{port}")
    }
}

/// What the flight software should open for a bench address (the harness
/// substitutes it for `{mavlink}` in the FSW command line). For ephemeral
/// ports use [`super::VehicleLink::peer_address`], which knows the bound port.
pub fn peer_address(address: &str) -> Result<String, LinkError> {
    Ok(LinkAddress::parse(address)?.peer())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn complements() {
        assert_eq!(
            peer_address("udpout:127.0.0.1:14540").unwrap(),
            "udpin:0.0.0.0:14540"
        );
        assert_eq!(
            peer_address("udpin:0.0.0.0:14550").unwrap(),
            "udpout:127.0.0.1:14550"
        );
        assert_eq!(
            peer_address("tcpin:127.0.0.1:5760").unwrap(),
            "tcpout:127.0.0.1:5760"
        );
        assert_eq!(
            peer_address("tcpout:10.0.0.2:5760").unwrap(),
            "tcpin:0.0.0.0:5760"
        );
        assert_eq!(
            peer_address("serial:/dev/ttyUSB1:921600").unwrap(),
            "serial:/dev/ttyUSB1:921600"
        );
        assert_eq!(
            peer_address("udpin:[::]:14550").unwrap(),
            "udpout:[::1]:14550"
        );
    }

    #[test]
    fn rejects_bad_forms() {
        for bad in [
            "",
            "udp",
            "udpout:127.0.0.1",
            "udpout:127.0.0.1:0",
            "foo:1:2",
            "tcpin::5",
            "serial:/dev/x:abc",
            "udpin:h:99999",
        ] {
            assert!(LinkAddress::parse(bad).is_err(), "{bad} should be rejected");
        }
    }
}
