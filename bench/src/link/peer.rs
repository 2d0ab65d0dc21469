//! Who the link belongs to: the flight software's peer, locked once, and every
//! other source ("stranger") counted, named and never listened to.
//!
//! A run's vehicle link is the flight software's. Any other local process could
//! otherwise send setpoints and mode commands, or forge lockstep
//! acknowledgements, and the link would take them for the flight software's
//! (and, on `udpin`, start sending the telemetry to the intruder). So:
//!
//! - `udpin`: the first source whose datagram holds a valid MAVLink frame is the
//!   peer; `udpout`: the configured destination is, from the start; `tcpin`: the
//!   first client (a second connection while it is connected is closed at once).
//! - Datagrams and connections from anyone else are never parsed, never answered,
//!   and telemetry never goes to them: they are counted per source, with the sim
//!   time of the first, and recorded in the raw log (`STRANGER`).
//! - A flight software that reopens its socket (a new source port) is adopted
//!   again only if the link can tell the socket is the flight software's: on
//!   Linux, the source port's socket inode (`/proc/net/udp`, `/proc/net/tcp`) is
//!   an open fd of the spawned process or one of its descendants
//!   (`/proc/PID/fd`). Without a known process (the library on its own, `serve`
//!   with an external flight software) a UDP peer is kept for the whole run; a
//!   TCP client that has closed its connection may be replaced by the next one
//!   (the end of the old connection is the flight software's own doing).

use std::collections::BTreeMap;
use std::net::{IpAddr, SocketAddr};

use serde::Serialize;

/// Strangers tracked by address; more are only counted in `strangers_untracked`.
pub(super) const STRANGERS_TRACKED: usize = 32;

/// Ownership checks cached by address (a flood from many ports does bounded work).
const OWNER_CHECKS_CACHED: usize = 64;

/// One source that is not the flight software's peer.
#[derive(Debug, Clone, Default, PartialEq, Eq, Serialize)]
pub struct Stranger {
    /// Its address (`127.0.0.1:40000`).
    pub address: String,
    /// Datagrams from it (UDP), or stream reads (TCP), ignored.
    pub datagrams: u64,
    /// Their bytes.
    pub bytes: u64,
    /// TCP connections from it closed at once.
    pub connections_refused: u64,
    /// Sim time of the latest state when its first datagram or connection arrived, ms
    /// (`None`: before the first state).
    pub first_sim_ms: Option<u32>,
    /// The same for its last one.
    pub last_sim_ms: Option<u32>,
}

/// A new peer adopted during the run (the flight software reopened its socket).
#[derive(Debug, Clone, PartialEq, Eq, Serialize)]
pub struct PeerChange {
    /// The peer before.
    pub from: String,
    /// The peer adopted.
    pub to: String,
    /// Sim time of the latest state when it was adopted, ms.
    pub sim_ms: Option<u32>,
    /// Why it was trusted.
    pub why: String,
}

/// Who talked to the link: its peer, the changes of peer, and the strangers.
#[derive(Debug, Clone, Default, PartialEq, Eq, Serialize)]
pub struct PeerReport {
    /// The flight software's peer (`udp 127.0.0.1:40000`, `tcp 127.0.0.1:5555`), once known.
    pub peer: Option<String>,
    /// Sim time when it was locked, ms (`None`: before the first state).
    pub locked_at_sim_ms: Option<u32>,
    /// Peers adopted after the first.
    pub changes: Vec<PeerChange>,
    /// Datagrams (or TCP reads) from strangers, all of them.
    pub stranger_datagrams: u64,
    /// TCP connections refused while the peer was connected, all of them.
    pub stranger_connections: u64,
    /// The strangers, by address (the first [`STRANGERS_TRACKED`]).
    pub strangers: Vec<Stranger>,
    /// Stranger datagrams and connections from sources beyond those tracked.
    pub strangers_untracked: u64,
}

impl PeerReport {
    /// One line for a summary: `peer udp 127.0.0.1:4000; 2 strangers: 127.0.0.1:5000
    /// sent 114 datagrams (first at 1.020 s), …`; `None` when nobody but the peer talked.
    pub fn describe_strangers(&self) -> Option<String> {
        if self.stranger_datagrams == 0 && self.stranger_connections == 0 {
            return None;
        }
        let at = |ms: Option<u32>| {
            ms.map_or("before the first state".to_string(), |m| {
                format!("at {:.3} s", f64::from(m) / 1e3)
            })
        };
        let each: Vec<String> = self
            .strangers
            .iter()
            .map(|s| {
                let mut what = Vec::new();
                if s.datagrams > 0 {
                    what.push(format!("{} datagrams ({} bytes)", s.datagrams, s.bytes));
                }
                if s.connections_refused > 0 {
                    what.push(format!("{} connections", s.connections_refused));
                }
                format!(
                    "{} sent {}, first {}",
                    s.address,
                    what.join(" and "),
                    at(s.first_sim_ms)
                )
            })
            .collect();
        let untracked = if self.strangers_untracked > 0 {
            format!("; {} more from untracked sources", self.strangers_untracked)
        } else {
            String::new()
        };
        Some(format!(
            "{} stranger(s) ignored (not the flight software's peer {}): {}{untracked}",
            self.strangers.len(),
            self.peer.as_deref().unwrap_or("none"),
            each.join("; ")
        ))
    }
}

/// What to do with input from a source.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(super) enum Verdict {
    /// The peer: take it.
    Peer,
    /// No peer yet: take it if it holds a valid frame (and lock to it).
    Unlocked,
    /// Someone else.
    Stranger,
}

/// The lock and its bookkeeping.
#[derive(Debug, Default)]
pub(super) struct PeerLock {
    /// The peer's address.
    peer: Option<SocketAddr>,
    /// The process whose sockets may become the peer again (the spawned flight software).
    owner_pid: Option<u32>,
    /// Ownership checks done, by address: whether the socket was the owner's.
    checked: BTreeMap<SocketAddr, bool>,
    pub(super) report: PeerReport,
    /// The report changed since [`PeerLock::take_dirty`] last said so.
    dirty: bool,
}

/// Whether `from` is `peer`; a peer configured as the unspecified address
/// (`udpout:0.0.0.0:14540` sends to this host, whose replies come from loopback)
/// matches loopback on its port.
fn same(peer: SocketAddr, from: SocketAddr) -> bool {
    if peer.ip().is_unspecified() {
        peer.port() == from.port() && from.ip().is_loopback()
    } else {
        peer == from
    }
}

/// Whether an address is one of this host's (loopback, or the address a socket
/// bound to it would have): a cheap test, only to decide whether an ownership check
/// can succeed at all.
fn is_local(ip: IpAddr) -> bool {
    ip.is_loopback() || std::net::UdpSocket::bind(SocketAddr::new(ip, 0)).is_ok()
}

impl PeerLock {
    /// A lock fixed to `peer` from the start (`udpout`: the configured destination).
    pub(super) fn fixed(peer: SocketAddr, label: &str) -> Self {
        PeerLock {
            peer: Some(peer),
            report: PeerReport {
                peer: Some(format!("{label} {peer}")),
                ..PeerReport::default()
            },
            dirty: true,
            ..PeerLock::default()
        }
    }

    /// Whether the report changed since the last call (the link copies it into its stats).
    pub(super) fn take_dirty(&mut self) -> bool {
        std::mem::take(&mut self.dirty)
    }

    /// The peer, if locked.
    pub(super) fn peer(&self) -> Option<SocketAddr> {
        self.peer
    }

    /// Sets the process whose sockets may be adopted as a new peer.
    pub(super) fn set_owner(&mut self, pid: u32) {
        self.owner_pid = Some(pid);
        self.checked.clear();
    }

    /// What to do with input from `from`.
    pub(super) fn classify(&self, from: SocketAddr) -> Verdict {
        match self.peer {
            None => Verdict::Unlocked,
            Some(p) if same(p, from) => Verdict::Peer,
            Some(_) => Verdict::Stranger,
        }
    }

    /// Locks to `from` (the first valid source).
    pub(super) fn lock(&mut self, from: SocketAddr, label: &str, sim_ms: Option<u32>) {
        self.peer = Some(from);
        self.report.peer = Some(format!("{label} {from}"));
        self.report.locked_at_sim_ms = sim_ms;
        self.dirty = true;
    }

    /// Replaces the peer by `to` (an adopted reopened socket, or a TCP client after the
    /// old one closed).
    pub(super) fn change(&mut self, to: SocketAddr, label: &str, sim_ms: Option<u32>, why: String) {
        let from = self.report.peer.clone().unwrap_or_else(|| "none".into());
        self.dirty = true;
        self.peer = Some(to);
        self.report.peer = Some(format!("{label} {to}"));
        self.report.changes.push(PeerChange {
            from,
            to: format!("{label} {to}"),
            sim_ms,
            why,
        });
    }

    /// Whether the socket at `from` (protocol `udp` or `tcp`) is the owner's; `None`
    /// when there is no owner to check against. Cached per address.
    pub(super) fn owned(&mut self, from: SocketAddr, proto: &str) -> Option<bool> {
        let pid = self.owner_pid?;
        if let Some(v) = self.checked.get(&from) {
            return Some(*v);
        }
        // A flood from ever new ports must not cost a /proc scan per datagram: past the
        // cache's size a new source is a stranger without a look.
        if self.checked.len() >= OWNER_CHECKS_CACHED {
            return Some(false);
        }
        let v = is_local(from.ip()) && socket_of_process_tree(pid, proto, from.port());
        self.checked.insert(from, v);
        Some(v)
    }

    /// Counts one datagram (or stream read) of `bytes` from a stranger.
    pub(super) fn stranger_datagram(
        &mut self,
        from: SocketAddr,
        bytes: usize,
        sim_ms: Option<u32>,
    ) {
        self.report.stranger_datagrams += 1;
        self.dirty = true;
        match self.entry(from, sim_ms) {
            Some(s) => {
                s.datagrams += 1;
                s.bytes += bytes as u64;
            }
            None => self.report.strangers_untracked += 1,
        }
    }

    /// Counts one TCP connection from a stranger, closed at once.
    pub(super) fn stranger_connection(&mut self, from: SocketAddr, sim_ms: Option<u32>) {
        self.report.stranger_connections += 1;
        self.dirty = true;
        match self.entry(from, sim_ms) {
            Some(s) => s.connections_refused += 1,
            None => self.report.strangers_untracked += 1,
        }
    }

    /// The tracked stranger at `from` (created if there is room), its last time updated.
    fn entry(&mut self, from: SocketAddr, sim_ms: Option<u32>) -> Option<&mut Stranger> {
        let address = from.to_string();
        let list = &mut self.report.strangers;
        let i = match list.iter().position(|s| s.address == address) {
            Some(i) => i,
            None if list.len() < STRANGERS_TRACKED => {
                list.push(Stranger {
                    address,
                    first_sim_ms: sim_ms,
                    ..Stranger::default()
                });
                list.len() - 1
            }
            None => return None,
        };
        let s = &mut list[i];
        s.last_sim_ms = sim_ms;
        Some(s)
    }
}

/// Whether a socket of protocol `proto` (`udp`, `tcp`) bound to local port `port`
/// is an open fd of process `pid` or of one of its descendants (Linux `/proc`;
/// `false` wherever `/proc` cannot tell).
fn socket_of_process_tree(pid: u32, proto: &str, port: u16) -> bool {
    let inodes = socket_inodes(proto, port);
    if inodes.is_empty() {
        return false;
    }
    process_tree(pid).into_iter().any(|p| {
        let Ok(fds) = std::fs::read_dir(format!("/proc/{p}/fd")) else {
            return false;
        };
        fds.flatten().any(|fd| {
            std::fs::read_link(fd.path()).is_ok_and(|l| {
                let l = l.to_string_lossy();
                l.strip_prefix("socket:[")
                    .and_then(|r| r.strip_suffix(']'))
                    .and_then(|n| n.parse::<u64>().ok())
                    .is_some_and(|n| inodes.contains(&n))
            })
        })
    })
}

/// Inodes of the sockets bound to local `port` in `/proc/net/{proto}` and `{proto}6`.
fn socket_inodes(proto: &str, port: u16) -> Vec<u64> {
    let mut out = Vec::new();
    for table in [format!("/proc/net/{proto}"), format!("/proc/net/{proto}6")] {
        let Ok(text) = std::fs::read_to_string(&table) else {
            continue;
        };
        // `sl local_address rem_address st tx:rx tr:when retrnsmt uid timeout inode …`
        for line in text.lines().skip(1) {
            let f: Vec<&str> = line.split_whitespace().collect();
            let local_port = f
                .get(1)
                .and_then(|a| a.rsplit_once(':'))
                .and_then(|(_, p)| u16::from_str_radix(p, 16).ok());
            if local_port == Some(port)
                && let Some(inode) = f.get(9).and_then(|i| i.parse::<u64>().ok())
                && inode != 0
            {
                out.push(inode);
            }
        }
    }
    out
}

/// `pid` and its descendants, from the parent ids in `/proc/*/stat`.
fn process_tree(pid: u32) -> Vec<u32> {
    let mut parent: Vec<(u32, u32)> = Vec::new();
    if let Ok(dir) = std::fs::read_dir("/proc") {
        for e in dir.flatten() {
            let Some(p) = e.file_name().to_str().and_then(|n| n.parse::<u32>().ok()) else {
                continue;
            };
            // `pid (comm) state ppid …`: comm may hold spaces and parentheses.
            let Ok(stat) = std::fs::read_to_string(format!("/proc/{p}/stat")) else {
                continue;
            };
            let ppid = stat
                .rsplit_once(')')
                .and_then(|(_, rest)| rest.split_whitespace().nth(1))
                .and_then(|s| s.parse::<u32>().ok());
            if let Some(pp) = ppid {
                parent.push((p, pp));
            }
        }
    }
    let mut tree = vec![pid];
    let mut i = 0;
    while i < tree.len() {
        let p = tree[i];
        for (c, pp) in &parent {
            if *pp == p && !tree.contains(c) {
                tree.push(*c);
            }
        }
        i += 1;
    }
    tree
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_socket_of_this_process_is_found_and_another_port_is_not() {
        let s = std::net::UdpSocket::bind("127.0.0.1:0").expect("bind");
        let port = s.local_addr().expect("addr").port();
        assert!(socket_of_process_tree(std::process::id(), "udp", port));
        drop(s);
        assert!(!socket_of_process_tree(std::process::id(), "udp", port));
    }

    #[test]
    fn strangers_are_bounded_and_named() {
        let mut l = PeerLock::fixed("127.0.0.1:1".parse().expect("addr"), "udp");
        for p in 0..(STRANGERS_TRACKED as u16 + 5) {
            let a: SocketAddr = format!("127.0.0.1:{}", 2000 + p).parse().expect("addr");
            assert_eq!(l.classify(a), Verdict::Stranger);
            l.stranger_datagram(a, 10, Some(20));
        }
        assert_eq!(l.report.strangers.len(), STRANGERS_TRACKED);
        assert_eq!(l.report.strangers_untracked, 5);
        let line = l.report.describe_strangers().expect("line");
        assert!(line.contains("127.0.0.1:2000 sent 1 datagrams (10 bytes), first at 0.020 s"));
    }
}
