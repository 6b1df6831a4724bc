//! UDP transport (`udp:IP[:PORT]`): board *n* answers on IP+n (Ethernet-only) or the hub on IP
//! (bridge), port 1394; the host uses an ephemeral port.
//!
//! `Dest::Broadcast` goes to the class-based subnet broadcast of the base IP (for 127.0.0.100
//! that is 127.255.255.255), `Dest::Multicast` to 224.0.0.100 (on a loopback base the socket
//! sends multicast out of `lo`).

use super::{Dest, Error, Limits, PeerAddr, Received, Result, Topology, Transport};
use crate::wire::eth::{MULTICAST_IP, UDP_PORT};
use socket2::{Domain, Protocol, Socket, Type};
use std::net::{Ipv4Addr, SocketAddr, SocketAddrV4, UdpSocket};
use std::time::Duration;

/// UDP link to boards.
#[derive(Debug)]
pub struct UdpTransport {
    socket: UdpSocket,
    base: Ipv4Addr,
    port: u16,
    topology: Topology,
    read_timeout: Option<Duration>,
}

/// Class-based broadcast address of `ip` (what the host library uses for IP assignment).
pub fn subnet_broadcast(ip: Ipv4Addr) -> Ipv4Addr {
    let o = ip.octets();
    match o[0] {
        0..=127 => Ipv4Addr::new(o[0], 255, 255, 255),
        128..=191 => Ipv4Addr::new(o[0], o[1], 255, 255),
        _ => Ipv4Addr::new(o[0], o[1], o[2], 255),
    }
}

impl UdpTransport {
    /// Open from `IP[:PORT]` (the part after `udp:`).
    ///
    /// # Errors
    /// [`Error::BadSpec`] for an unparsable address; [`Error::Io`] from socket setup.
    pub fn open(spec: &str) -> Result<Self> {
        let (ip, port) = match spec.split_once(':') {
            Some((ip, port)) => (
                ip,
                port.parse::<u16>().map_err(|_| Error::BadSpec {
                    spec: spec.to_string(),
                    reason: "bad UDP port",
                })?,
            ),
            None => (spec, UDP_PORT),
        };
        let base: Ipv4Addr = ip.parse().map_err(|_| Error::BadSpec {
            spec: spec.to_string(),
            reason: "bad IPv4 address",
        })?;
        Self::new(base, port)
    }

    /// Open a socket for boards based at `base:port`.
    ///
    /// # Errors
    /// [`Error::Io`] from socket setup.
    pub fn new(base: Ipv4Addr, port: u16) -> Result<Self> {
        let io = |op| move |source| Error::Io { op, source };
        let s = Socket::new(Domain::IPV4, Type::DGRAM, Some(Protocol::UDP))
            .map_err(io("udp socket"))?;
        s.set_broadcast(true).map_err(io("SO_BROADCAST"))?;
        s.set_multicast_loop_v4(true)
            .map_err(io("IP_MULTICAST_LOOP"))?;
        if base.is_loopback() {
            // send multicast out of lo (no multicast route needed)
            s.set_multicast_if_v4(&Ipv4Addr::LOCALHOST)
                .map_err(io("IP_MULTICAST_IF"))?;
        }
        let _ = s.set_recv_buffer_size(1 << 20);
        s.bind(&SocketAddr::from(SocketAddrV4::new(Ipv4Addr::UNSPECIFIED, 0)).into())
            .map_err(io("udp bind"))?;
        Ok(Self {
            socket: s.into(),
            base,
            port,
            topology: Topology::EthernetOnly,
            read_timeout: None,
        })
    }

    /// Local socket address.
    ///
    /// # Errors
    /// [`Error::Io`].
    pub fn local_addr(&self) -> Result<SocketAddr> {
        self.socket.local_addr().map_err(|source| Error::Io {
            op: "local_addr",
            source,
        })
    }

    /// The base IP.
    pub fn base(&self) -> Ipv4Addr {
        self.base
    }

    fn addr_of(&self, dest: Dest) -> SocketAddrV4 {
        match dest {
            Dest::Node(n) => match self.topology {
                Topology::EthernetOnly => {
                    let ip = u32::from(self.base).wrapping_add(n as u32);
                    SocketAddrV4::new(ip.into(), self.port)
                }
                Topology::Bridge {
                    hub: Some(PeerAddr::Udp(a)),
                } => a,
                Topology::Bridge { .. } => SocketAddrV4::new(self.base, self.port),
            },
            Dest::Broadcast => SocketAddrV4::new(subnet_broadcast(self.base), self.port),
            Dest::Multicast => SocketAddrV4::new(MULTICAST_IP, self.port),
        }
    }
}

impl Transport for UdpTransport {
    fn send(&mut self, dest: Dest, payload: &[u8]) -> Result<()> {
        let to = self.addr_of(dest);
        self.socket
            .send_to(payload, to)
            .map_err(|source| Error::Io {
                op: "udp send",
                source,
            })?;
        Ok(())
    }

    fn recv(&mut self, buf: &mut [u8], timeout: Duration) -> Result<Received> {
        let t = timeout.max(Duration::from_micros(1));
        if self.read_timeout != Some(t) {
            self.socket
                .set_read_timeout(Some(t))
                .map_err(|source| Error::Io {
                    op: "SO_RCVTIMEO",
                    source,
                })?;
            self.read_timeout = Some(t);
        }
        match self.socket.recv_from(buf) {
            Ok((len, SocketAddr::V4(a))) => Ok(Received {
                len,
                peer: PeerAddr::Udp(a),
            }),
            Ok((_, SocketAddr::V6(_))) => Err(Error::Timeout(timeout)),
            Err(e)
                if matches!(
                    e.kind(),
                    std::io::ErrorKind::WouldBlock | std::io::ErrorKind::TimedOut
                ) =>
            {
                Err(Error::Timeout(timeout))
            }
            Err(source) => Err(Error::Io {
                op: "udp recv",
                source,
            }),
        }
    }

    fn expected_peer(&self, dest: Dest) -> Option<PeerAddr> {
        match dest {
            Dest::Node(_) => Some(PeerAddr::Udp(self.addr_of(dest))),
            _ => None,
        }
    }

    fn set_topology(&mut self, topology: Topology) {
        self.topology = topology;
    }

    fn limits(&self) -> Limits {
        // MTU 1500: read min(2048, 1500 - 36) - 24, write min(2048, 1500 - 30) - 24
        Limits {
            max_read: 1440,
            max_write: 1446,
        }
    }

    fn describe(&self) -> String {
        format!("udp:{}:{}", self.base, self.port)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn broadcast_addresses() {
        assert_eq!(
            subnet_broadcast(Ipv4Addr::new(127, 0, 0, 100)),
            Ipv4Addr::new(127, 255, 255, 255)
        );
        assert_eq!(
            subnet_broadcast(Ipv4Addr::new(169, 254, 0, 100)),
            Ipv4Addr::new(169, 254, 255, 255)
        );
        assert_eq!(
            subnet_broadcast(Ipv4Addr::new(192, 168, 1, 100)),
            Ipv4Addr::new(192, 168, 1, 255)
        );
    }

    #[test]
    fn node_addressing() {
        let mut t = UdpTransport::open("127.0.0.100").unwrap();
        assert_eq!(
            t.addr_of(Dest::Node(3)),
            "127.0.0.103:1394".parse().unwrap()
        );
        t.set_topology(Topology::Bridge { hub: None });
        assert_eq!(
            t.addr_of(Dest::Node(3)),
            "127.0.0.100:1394".parse().unwrap()
        );
        assert!(UdpTransport::open("nonsense").is_err());
    }
}
