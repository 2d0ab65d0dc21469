//! Non-blocking byte transports for the link: UDP (out/in), TCP (out/in) and
//! serial, on `std::net` and `serialport`, with an optional bounded wait.
//!
//! mavlink-core's own connections block in `recv`, do not report the port
//! they bound, and hide undecodable bytes; lockstep and the counters need all
//! three, so the link owns its sockets and only borrows mavlink's codec.

use std::io::{ErrorKind, Read, Write};
use std::net::{SocketAddr, TcpListener, TcpStream, ToSocketAddrs, UdpSocket};
use std::os::fd::{AsFd, BorrowedFd};
use std::time::Duration;

use nix::poll::{PollFd, PollFlags, PollTimeout, poll};

use super::address::{LinkAddress, host_port};
use super::error::LinkError;

/// Bytes received in one read. Datagrams are framed on their own; stream
/// bytes continue the previous read. Who sent them is the link's to judge
/// (`link/peer.rs`): the transport only reports the source.
pub(crate) enum Chunk {
    /// One UDP datagram and its source.
    Datagram { bytes: Vec<u8>, from: SocketAddr },
    /// A piece of a byte stream.
    Stream(Vec<u8>),
    /// tcpin: a client was accepted (none was connected); its bytes follow.
    Connected(SocketAddr),
    /// tcpin: a client connected while another was: closed at once, never read.
    Refused(SocketAddr),
}

/// Cap on queued outgoing stream bytes: past it a stalled peer loses data
/// (counted) instead of growing memory without bound.
const MAX_PENDING_OUT: usize = 1 << 20;

/// An open transport.
pub(crate) enum Transport {
    /// Sends to a fixed destination; reports every datagram with its source.
    UdpOut { sock: UdpSocket, dest: SocketAddr },
    /// Bound socket; sends to the peer the link locked ([`Transport::set_udp_peer`]).
    UdpIn {
        sock: UdpSocket,
        peer: Option<SocketAddr>,
    },
    /// TCP client; reconnects lazily when the server is not (yet) up.
    TcpOut {
        target: SocketAddr,
        stream: Option<TcpStream>,
        pending: Vec<u8>,
    },
    /// TCP server with at most one client; a connection while it is connected is
    /// closed at once (reported as [`Chunk::Refused`]).
    TcpIn {
        listener: TcpListener,
        client: Option<TcpStream>,
        pending: Vec<u8>,
    },
    /// Serial device or pty.
    Serial {
        port: serialport::TTYPort,
        pending: Vec<u8>,
    },
}

/// Outcome of a send.
pub(crate) enum SendOutcome {
    /// Handed to the OS (or queued for a stream).
    Sent,
    /// Nobody to send to yet (udpin/tcpin before the peer appeared, tcpout not connected).
    NoPeer,
    /// The OS refused or the queue overflowed.
    Failed,
}

fn resolve(address: &str, host: &str, port: u16) -> Result<SocketAddr, LinkError> {
    host_port(host, port)
        .to_socket_addrs()
        .map_err(|e| LinkError::io(format!("resolving {address}"), e))?
        .next()
        .ok_or_else(|| LinkError::bad(address, "host resolves to no address"))
}

impl Transport {
    /// Opens the transport for an address. Returns it and the address as
    /// actually bound (ephemeral ports filled in).
    pub(crate) fn open(addr: &LinkAddress) -> Result<(Self, LinkAddress), LinkError> {
        let text = addr.to_string();
        match addr {
            LinkAddress::UdpOut { host, port } => {
                let dest = resolve(&text, host, *port)?;
                let bind: SocketAddr = if dest.is_ipv4() {
                    "0.0.0.0:0"
                } else {
                    "[::]:0"
                }
                .parse()
                .map_err(|_| LinkError::bad(&text, "internal: wildcard address"))?;
                let sock = UdpSocket::bind(bind)
                    .map_err(|e| LinkError::io(format!("binding for {text}"), e))?;
                sock.set_nonblocking(true)
                    .map_err(|e| LinkError::io(format!("configuring {text}"), e))?;
                Ok((Transport::UdpOut { sock, dest }, addr.clone()))
            }
            LinkAddress::UdpIn { host, port } => {
                let local = resolve(&text, host, *port)?;
                let sock = UdpSocket::bind(local)
                    .map_err(|e| LinkError::io(format!("binding {text}"), e))?;
                sock.set_nonblocking(true)
                    .map_err(|e| LinkError::io(format!("configuring {text}"), e))?;
                let bound = sock
                    .local_addr()
                    .map_err(|e| LinkError::io(format!("querying {text}"), e))?;
                Ok((
                    Transport::UdpIn { sock, peer: None },
                    addr.with_port(bound.port()),
                ))
            }
            LinkAddress::TcpOut { host, port } => {
                let target = resolve(&text, host, *port)?;
                let mut t = Transport::TcpOut {
                    target,
                    stream: None,
                    pending: Vec::new(),
                };
                t.try_connect();
                Ok((t, addr.clone()))
            }
            LinkAddress::TcpIn { host, port } => {
                let local = resolve(&text, host, *port)?;
                let listener = TcpListener::bind(local)
                    .map_err(|e| LinkError::io(format!("listening on {text}"), e))?;
                listener
                    .set_nonblocking(true)
                    .map_err(|e| LinkError::io(format!("configuring {text}"), e))?;
                let bound = listener
                    .local_addr()
                    .map_err(|e| LinkError::io(format!("querying {text}"), e))?;
                Ok((
                    Transport::TcpIn {
                        listener,
                        client: None,
                        pending: Vec::new(),
                    },
                    addr.with_port(bound.port()),
                ))
            }
            LinkAddress::Serial { path, baud } => {
                let port = serialport::new(path, *baud)
                    .timeout(Duration::from_millis(0))
                    .open_native()
                    .map_err(|source| LinkError::Serial {
                        path: path.clone(),
                        source,
                    })?;
                Ok((
                    Transport::Serial {
                        port,
                        pending: Vec::new(),
                    },
                    addr.clone(),
                ))
            }
        }
    }

    /// tcpout: one short connection attempt when not connected.
    fn try_connect(&mut self) -> bool {
        if let Transport::TcpOut { target, stream, .. } = self {
            if stream.is_some() {
                return true;
            }
            // A short timeout: on loopback a refused connect returns at once;
            // the link must never stall the bench for long.
            if let Ok(s) = TcpStream::connect_timeout(target, Duration::from_millis(20)) {
                let _ = s.set_nodelay(true);
                if s.set_nonblocking(true).is_ok() {
                    *stream = Some(s);
                    return true;
                }
            }
            return false;
        }
        true
    }

    /// tcpin: accepts waiting clients. The first while none is connected becomes the
    /// client; any other is closed at once (dropping the stream closes it) and reported,
    /// so a second process can never take over or share the flight software's link.
    fn accept(&mut self, out: &mut Vec<Chunk>) {
        if let Transport::TcpIn {
            listener,
            client,
            pending,
        } = self
        {
            while let Ok((s, from)) = listener.accept() {
                if client.is_some() {
                    out.push(Chunk::Refused(from));
                    continue;
                }
                let _ = s.set_nodelay(true);
                if s.set_nonblocking(true).is_ok() {
                    *client = Some(s);
                    pending.clear();
                    out.push(Chunk::Connected(from));
                }
            }
        }
    }

    /// udpout: the configured destination (the peer from the start).
    pub(crate) fn fixed_peer(&self) -> Option<SocketAddr> {
        match self {
            Transport::UdpOut { dest, .. } => Some(*dest),
            _ => None,
        }
    }

    /// udpin: where replies and telemetry go from now on (the locked peer).
    pub(crate) fn set_udp_peer(&mut self, to: SocketAddr) {
        if let Transport::UdpIn { peer, .. } = self {
            *peer = Some(to);
        }
    }

    /// tcpin: closes the client (the link refused it as its peer).
    pub(crate) fn drop_client(&mut self) {
        if let Transport::TcpIn {
            client, pending, ..
        } = self
        {
            *client = None;
            pending.clear();
        }
    }

    /// Waits up to `timeout` for something to read (data or a TCP client).
    /// Returns immediately for a zero timeout.
    pub(crate) fn wait_readable(&mut self, timeout: Duration) {
        if timeout.is_zero() {
            return;
        }
        self.try_connect();
        let ms = timeout.as_millis().clamp(1, i32::MAX as u128) as i32;
        let pt = PollTimeout::try_from(ms).unwrap_or(PollTimeout::MAX);
        if let Transport::Serial { port, .. } = self {
            // TTYPort has no AsFd; its blocking read with a timeout is a poll.
            let _ = serialport::SerialPort::set_timeout(port, timeout);
            return;
        }
        let fds: Vec<BorrowedFd<'_>> = match &*self {
            Transport::UdpOut { sock, .. } | Transport::UdpIn { sock, .. } => vec![sock.as_fd()],
            Transport::TcpOut {
                stream: Some(s), ..
            } => vec![s.as_fd()],
            Transport::TcpOut { stream: None, .. } => {
                std::thread::sleep(timeout.min(Duration::from_millis(20)));
                return;
            }
            Transport::TcpIn {
                listener, client, ..
            } => {
                let mut v = vec![listener.as_fd()];
                if let Some(c) = client {
                    v.push(c.as_fd());
                }
                v
            }
            Transport::Serial { .. } => return,
        };
        let mut pfds: Vec<PollFd<'_>> = fds
            .into_iter()
            .map(|fd| PollFd::new(fd, PollFlags::POLLIN))
            .collect();
        let _ = poll(&mut pfds, pt);
    }

    /// Reads everything available now. I/O errors other than "would block"
    /// drop a TCP peer (it may reconnect) and are otherwise ignored.
    /// `buf` is the caller's scratch buffer, big enough for any datagram (64 KiB):
    /// kept between calls, because zeroing 64 KiB on every poll was the largest
    /// single cost of a lockstep tick.
    pub(crate) fn read_available(&mut self, buf: &mut [u8], out: &mut Vec<Chunk>) {
        self.try_connect();
        self.accept(out);
        match self {
            Transport::UdpOut { sock, .. } | Transport::UdpIn { sock, .. } => {
                while let Ok((n, from)) = sock.recv_from(buf) {
                    out.push(Chunk::Datagram {
                        bytes: buf[..n].to_vec(),
                        from,
                    });
                }
            }
            Transport::TcpOut { stream, .. } | Transport::TcpIn { client: stream, .. } => {
                let mut drop_it = false;
                if let Some(s) = stream {
                    loop {
                        match s.read(buf) {
                            Ok(0) => {
                                drop_it = true;
                                break;
                            }
                            Ok(n) => out.push(Chunk::Stream(buf[..n].to_vec())),
                            Err(e) if e.kind() == ErrorKind::WouldBlock => break,
                            Err(e) if e.kind() == ErrorKind::Interrupted => continue,
                            Err(_) => {
                                drop_it = true;
                                break;
                            }
                        }
                    }
                }
                if drop_it {
                    *stream = None;
                }
            }
            Transport::Serial { port, .. } => {
                // The first read may wait (timeout set by wait_readable); later ones do not.
                loop {
                    match port.read(buf) {
                        Ok(0) => break,
                        Ok(n) => out.push(Chunk::Stream(buf[..n].to_vec())),
                        Err(_) => break,
                    }
                    let _ = serialport::SerialPort::set_timeout(port, Duration::ZERO);
                }
                let _ = serialport::SerialPort::set_timeout(port, Duration::ZERO);
            }
        }
    }

    /// Sends one frame.
    pub(crate) fn send(&mut self, frame: &[u8]) -> SendOutcome {
        match self {
            Transport::UdpOut { sock, dest } => match sock.send_to(frame, *dest) {
                Ok(_) => SendOutcome::Sent,
                // Nobody listening yet (ICMP port unreachable) is normal before the FSW starts.
                Err(e) if e.kind() == ErrorKind::ConnectionRefused => SendOutcome::NoPeer,
                Err(_) => SendOutcome::Failed,
            },
            Transport::UdpIn { sock, peer } => match peer {
                Some(p) => match sock.send_to(frame, *p) {
                    Ok(_) => SendOutcome::Sent,
                    Err(_) => SendOutcome::Failed,
                },
                None => SendOutcome::NoPeer,
            },
            Transport::TcpOut {
                stream, pending, ..
            }
            | Transport::TcpIn {
                client: stream,
                pending,
                ..
            } => {
                if stream.is_none() {
                    return SendOutcome::NoPeer;
                }
                if pending.len() + frame.len() > MAX_PENDING_OUT {
                    return SendOutcome::Failed;
                }
                pending.extend_from_slice(frame);
                if flush_stream(stream, pending) {
                    SendOutcome::Sent
                } else {
                    SendOutcome::Failed
                }
            }
            Transport::Serial { port, pending } => {
                if pending.len() + frame.len() > MAX_PENDING_OUT {
                    return SendOutcome::Failed;
                }
                pending.extend_from_slice(frame);
                write_some(port, pending);
                SendOutcome::Sent
            }
        }
    }

    /// Pushes queued stream bytes out (no-op for UDP).
    pub(crate) fn flush(&mut self) {
        match self {
            Transport::TcpOut {
                stream, pending, ..
            }
            | Transport::TcpIn {
                client: stream,
                pending,
                ..
            } => {
                flush_stream(stream, pending);
            }
            Transport::Serial { port, pending } => write_some(port, pending),
            _ => {}
        }
    }
}

/// Writes what the socket takes now; drops the connection on a hard error.
fn flush_stream(stream: &mut Option<TcpStream>, pending: &mut Vec<u8>) -> bool {
    let Some(s) = stream else {
        pending.clear();
        return false;
    };
    while !pending.is_empty() {
        match s.write(pending) {
            Ok(0) => break,
            Ok(n) => {
                pending.drain(..n);
            }
            Err(e) if e.kind() == ErrorKind::WouldBlock => break,
            Err(e) if e.kind() == ErrorKind::Interrupted => continue,
            Err(_) => {
                *stream = None;
                pending.clear();
                return false;
            }
        }
    }
    true
}

/// Writes what the serial port takes now.
fn write_some<W: Write>(w: &mut W, pending: &mut Vec<u8>) {
    while !pending.is_empty() {
        match w.write(pending) {
            Ok(0) | Err(_) => break,
            Ok(n) => {
                pending.drain(..n);
            }
        }
    }
}
