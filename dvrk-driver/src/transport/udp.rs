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
use std::os::fd::AsRawFd;
use std::time::{Duration, Instant};

/// UDP link to boards.
///
/// A receive of a long timeout (≥ [`BLOCKING_RECV_MIN`]: the virtual clocks' 1 s, discovery's
/// 100 ms) is one blocking `recvfrom` that sleeps in the kernel until the answer comes (the
/// socket's `SO_RCVTIMEO`, set once per timeout to ¾ of it, then the rest as below): one
/// system call per answer. A short one (the wall clock's 2 ms; `SO_RCVTIMEO` counts in
/// scheduler ticks, up to 10 ms) first takes what is there (`MSG_DONTWAIT`), then (with
/// [`UdpTransport::set_spin`]) polls the socket without sleeping for up to the spin time, then
/// waits in `ppoll` for the rest of the timeout. A receive never returns before its timeout
/// without an answer, nor waits longer than it (but for the scheduler's lateness).
#[derive(Debug)]
pub struct UdpTransport {
    socket: UdpSocket,
    base: Ipv4Addr,
    port: u16,
    topology: Topology,
    spin: Duration,
    /// The socket's `SO_RCVTIMEO` (`None`: not set, blocking receives not used).
    rcvtimeo: Option<Duration>,
}

/// Shortest receive timeout served by a blocking `recvfrom` (see [`UdpTransport`]).
pub const BLOCKING_RECV_MIN: Duration = Duration::from_millis(100);

/// How much later than asked the kernel may end a blocking receive (`SO_RCVTIMEO` is rounded
/// up to whole scheduler ticks: 10 ms at the slowest tick rate, 100 Hz).
const RCVTIMEO_SLACK: Duration = Duration::from_millis(10);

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
            spin: Duration::ZERO,
            rcvtimeo: None,
        })
    }

    /// Wall-clock real time: how long a receive polls the socket without sleeping before it
    /// waits in the kernel (default 0). An answer that comes within the spin time is taken
    /// without the thread being put to sleep and woken again, which on a loaded machine (or a
    /// kernel without preemption) can cost milliseconds; the price is the spin's CPU time.
    pub fn set_spin(&mut self, spin: Duration) {
        self.spin = spin;
    }

    /// One `recvfrom` into `buf`: with `flags` 0 it sleeps until a datagram comes or the
    /// socket's `SO_RCVTIMEO` passes (`WouldBlock`), with `MSG_DONTWAIT` it does not wait.
    /// Returns the length and the sender (`None`: not IPv4).
    #[allow(unsafe_code)]
    fn recv_once(
        &self,
        buf: &mut [u8],
        flags: libc::c_int,
    ) -> std::io::Result<(usize, Option<SocketAddrV4>)> {
        let mut addr = libc::sockaddr_in {
            sin_family: 0,
            sin_port: 0,
            sin_addr: libc::in_addr { s_addr: 0 },
            sin_zero: [0; 8],
        };
        let mut alen = std::mem::size_of::<libc::sockaddr_in>() as libc::socklen_t;
        // SAFETY: `buf` is a live, writable slice of `buf.len()` bytes and `addr` / `alen` are
        // live locals for the duration of the call; the kernel writes at most `buf.len()` bytes
        // into `buf` and at most `alen` bytes into `addr` (and updates `alen`).
        let r = unsafe {
            libc::recvfrom(
                self.socket.as_raw_fd(),
                buf.as_mut_ptr().cast(),
                buf.len(),
                flags,
                (&mut addr as *mut libc::sockaddr_in).cast(),
                &mut alen,
            )
        };
        if r < 0 {
            return Err(std::io::Error::last_os_error());
        }
        let from = (addr.sin_family == libc::AF_INET as libc::sa_family_t).then(|| {
            SocketAddrV4::new(
                Ipv4Addr::from(u32::from_be(addr.sin_addr.s_addr)),
                u16::from_be(addr.sin_port),
            )
        });
        Ok((r as usize, from))
    }

    /// Sets `SO_RCVTIMEO` to ¾ of `timeout` unless it is already within [½, ¾] of it (so a
    /// port's steady timeout sets it once); not for timeouts below [`BLOCKING_RECV_MIN`].
    fn fit_rcvtimeo(&mut self, timeout: Duration) -> Result<()> {
        if timeout < BLOCKING_RECV_MIN
            || self
                .rcvtimeo
                .is_some_and(|t| t >= timeout / 2 && t <= timeout * 3 / 4)
        {
            return Ok(());
        }
        let t = timeout * 3 / 4;
        self.socket
            .set_read_timeout(Some(t))
            .map_err(|source| Error::Io {
                op: "SO_RCVTIMEO",
                source,
            })?;
        self.rcvtimeo = Some(t);
        Ok(())
    }

    /// Waits until the socket is readable or `timeout` passes; `Ok(false)` on the timeout.
    #[allow(unsafe_code)]
    fn wait_readable(&self, timeout: Duration) -> std::io::Result<bool> {
        let mut fd = libc::pollfd {
            fd: self.socket.as_raw_fd(),
            events: libc::POLLIN,
            revents: 0,
        };
        let ts = libc::timespec {
            tv_sec: timeout.as_secs().min(i32::MAX as u64) as libc::time_t,
            tv_nsec: timeout.subsec_nanos() as libc::c_long,
        };
        // SAFETY: `fd` and `ts` are live locals for the duration of the call; one pollfd.
        let r = unsafe { libc::ppoll(&mut fd, 1, &ts, std::ptr::null()) };
        match r {
            0 => Ok(false),
            r if r > 0 => Ok(true),
            _ => {
                let e = std::io::Error::last_os_error();
                if e.kind() == std::io::ErrorKind::Interrupted {
                    Ok(true)
                } else {
                    Err(e)
                }
            }
        }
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
        let to = socket2::SockAddr::from(self.addr_of(dest));
        // never waits (the socket itself blocks, for the receives)
        socket2::SockRef::from(&self.socket)
            .send_to_with_flags(payload, &to, libc::MSG_DONTWAIT)
            .map_err(|source| Error::Io {
                op: "udp send",
                source,
            })?;
        Ok(())
    }

    fn recv(&mut self, buf: &mut [u8], timeout: Duration) -> Result<Received> {
        let start = Instant::now();
        if self.spin.is_zero() {
            self.fit_rcvtimeo(timeout)?;
        }
        loop {
            let waited = start.elapsed();
            // sleep in recvfrom itself when the socket's timeout (and the kernel's rounding of
            // it) ends before ours: one system call per answer
            let blocking = waited >= self.spin
                && self
                    .rcvtimeo
                    .is_some_and(|t| t + RCVTIMEO_SLACK <= timeout.saturating_sub(waited));
            let flags = if blocking { 0 } else { libc::MSG_DONTWAIT };
            match self.recv_once(buf, flags) {
                Ok((len, Some(a))) => {
                    return Ok(Received {
                        len,
                        peer: PeerAddr::Udp(a),
                    })
                }
                // not ours (an IPv4 socket gets none)
                Ok((_, None)) => continue,
                Err(e)
                    if matches!(
                        e.kind(),
                        std::io::ErrorKind::WouldBlock | std::io::ErrorKind::Interrupted
                    ) => {}
                Err(source) => {
                    return Err(Error::Io {
                        op: "udp recv",
                        source,
                    })
                }
            }
            let waited = start.elapsed();
            if waited >= timeout {
                return Err(Error::Timeout(timeout));
            }
            if blocking {
                continue;
            }
            if waited < self.spin {
                std::hint::spin_loop();
                continue;
            }
            if self
                .rcvtimeo
                .is_some_and(|t| t + RCVTIMEO_SLACK <= timeout - waited)
            {
                continue;
            }
            match self.wait_readable(timeout - waited) {
                Ok(true) => {}
                Ok(false) => return Err(Error::Timeout(timeout)),
                Err(source) => {
                    return Err(Error::Io {
                        op: "udp poll",
                        source,
                    })
                }
            }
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

    /// A board on loopback: a plain socket that answers every datagram with its own bytes.
    fn echo_board() -> (std::net::UdpSocket, SocketAddrV4) {
        let b = std::net::UdpSocket::bind("127.0.0.1:0").unwrap();
        let SocketAddr::V4(a) = b.local_addr().unwrap() else {
            unreachable!()
        };
        (b, a)
    }

    #[test]
    fn receive_waits_for_the_answer_and_times_out_on_silence() {
        for spin in [Duration::ZERO, Duration::from_micros(300)] {
            let (board, at) = echo_board();
            let mut t = UdpTransport::new(*at.ip(), at.port()).unwrap();
            t.set_topology(Topology::Bridge { hub: None });
            t.set_spin(spin);
            let mut buf = [0u8; 64];
            // silence: a timeout after the time asked for (not before, and not much later)
            let t0 = Instant::now();
            assert!(matches!(
                t.recv(&mut buf, Duration::from_millis(5)),
                Err(Error::Timeout(_))
            ));
            let waited = t0.elapsed();
            assert!(waited >= Duration::from_millis(5), "{spin:?}: {waited:?}");
            assert!(waited < Duration::from_millis(500), "{spin:?}: {waited:?}");
            // the same for a long timeout (without spin: a blocking recvfrom for ¾ of it, then
            // ppoll for the rest)
            let t0 = Instant::now();
            assert!(matches!(
                t.recv(&mut buf, BLOCKING_RECV_MIN + Duration::from_millis(20)),
                Err(Error::Timeout(_))
            ));
            let waited = t0.elapsed();
            assert!(waited >= Duration::from_millis(120), "{spin:?}: {waited:?}");
            assert!(waited < Duration::from_millis(700), "{spin:?}: {waited:?}");
            // an answer that comes later than the spin is still taken (from the kernel's wait)
            t.send(Dest::Node(0), b"ping").unwrap();
            let mut req = [0u8; 16];
            let (n, host) = board.recv_from(&mut req).unwrap();
            let echo = std::thread::spawn(move || {
                std::thread::sleep(Duration::from_millis(3));
                board.send_to(&req[..n], host).unwrap();
                board
            });
            let got = t.recv(&mut buf, Duration::from_secs(2)).unwrap();
            assert_eq!(&buf[..got.len], b"ping");
            assert_eq!(got.peer, PeerAddr::Udp(at));
            let board = echo.join().unwrap();
            // and one already queued comes at once
            t.send(Dest::Node(0), b"pong").unwrap();
            let (n, host) = board.recv_from(&mut req).unwrap();
            board.send_to(&req[..n], host).unwrap();
            std::thread::sleep(Duration::from_millis(2));
            let got = t.recv(&mut buf, Duration::ZERO).unwrap();
            assert_eq!(&buf[..got.len], b"pong");
        }
    }
}
