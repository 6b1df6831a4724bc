//! The few system calls std does not offer: UDP with `IP_PKTINFO` (to learn a datagram's
//! destination address and to answer from a chosen source address), `AF_PACKET` raw sockets,
//! and real-time scheduling of a serving thread. Linux only.
#![allow(unsafe_code)]

use std::io;
use std::mem::{size_of, zeroed};
use std::net::{Ipv4Addr, SocketAddr, SocketAddrV4, UdpSocket};
use std::os::fd::{AsRawFd, FromRawFd, OwnedFd, RawFd};
use std::time::Duration;

fn cvt(r: libc::c_int) -> io::Result<libc::c_int> {
    if r < 0 {
        Err(io::Error::last_os_error())
    } else {
        Ok(r)
    }
}

fn setsockopt_int(
    fd: RawFd,
    level: libc::c_int,
    name: libc::c_int,
    v: libc::c_int,
) -> io::Result<()> {
    // SAFETY: `v` lives for the call; the length matches its type; fd is a valid socket.
    cvt(unsafe {
        libc::setsockopt(
            fd,
            level,
            name,
            (&v as *const libc::c_int).cast(),
            size_of::<libc::c_int>() as libc::socklen_t,
        )
    })?;
    Ok(())
}

fn set_rcvtimeo(fd: RawFd, d: Duration) -> io::Result<()> {
    let tv = libc::timeval {
        tv_sec: d.as_secs() as libc::time_t,
        tv_usec: d.subsec_micros() as libc::suseconds_t,
    };
    // SAFETY: `tv` lives for the call and the length matches; fd is a valid socket.
    cvt(unsafe {
        libc::setsockopt(
            fd,
            libc::SOL_SOCKET,
            libc::SO_RCVTIMEO,
            (&tv as *const libc::timeval).cast(),
            size_of::<libc::timeval>() as libc::socklen_t,
        )
    })?;
    Ok(())
}

/// A UDP socket bound to a wildcard address that reports each datagram's destination address
/// and can reply from a chosen local source address.
#[derive(Debug)]
pub(crate) struct PktInfoSocket {
    sock: UdpSocket,
}

/// One received datagram's addressing.
#[derive(Debug, Clone, Copy)]
pub(crate) struct RecvInfo {
    pub(crate) len: usize,
    pub(crate) peer: SocketAddrV4,
    pub(crate) dst: Ipv4Addr,
    /// How long ago the kernel took the datagram in (`SO_TIMESTAMPNS`), at most 1 s; zero
    /// when the kernel gave no stamp. Right after the first socket of the host asks for
    /// stamps the kernel may still stamp on read (it turns arrival stamping on from a worker
    /// thread), so the first datagrams can read as just arrived.
    pub(crate) age: Duration,
}

/// `SO_TIMESTAMPNS` (= `SCM_TIMESTAMPNS`) of the asm-generic socket options (x86, Arm,
/// RISC-V; 64-bit `timespec` on the 64-bit ones); the libc crate names it only for Android.
const SO_TIMESTAMPNS: libc::c_int = 35;

/// Largest receive age believed (a stamp older than this is a clock step, not a delay).
const MAX_AGE: Duration = Duration::from_secs(1);

/// Age of a `CLOCK_REALTIME` stamp: now minus the stamp, within `[0, MAX_AGE]`.
fn age_of(stamp: libc::timespec) -> Duration {
    // SAFETY: `now` is a live local that clock_gettime fills.
    let mut now: libc::timespec = unsafe { zeroed() };
    // SAFETY: valid clock id and pointer.
    if unsafe { libc::clock_gettime(libc::CLOCK_REALTIME, &mut now) } != 0 {
        return Duration::ZERO;
    }
    let ns = |t: libc::timespec| t.tv_sec as i128 * 1_000_000_000 + t.tv_nsec as i128;
    let d = ns(now) - ns(stamp);
    if d <= 0 {
        Duration::ZERO
    } else {
        Duration::from_nanos(d.min(MAX_AGE.as_nanos() as i128) as u64)
    }
}

impl PktInfoSocket {
    /// Bind `0.0.0.0:port` (SO_REUSEADDR, SO_BROADCAST, IP_PKTINFO) with a receive timeout.
    pub(crate) fn bind(port: u16, timeout: Duration) -> io::Result<Self> {
        // SAFETY: plain socket(2) call; the result is checked and owned below.
        let fd =
            cvt(unsafe { libc::socket(libc::AF_INET, libc::SOCK_DGRAM | libc::SOCK_CLOEXEC, 0) })?;
        // SAFETY: fd was just returned by socket(2) and is owned by nobody else.
        let owned = unsafe { OwnedFd::from_raw_fd(fd) };
        setsockopt_int(fd, libc::SOL_SOCKET, libc::SO_REUSEADDR, 1)?;
        setsockopt_int(fd, libc::SOL_SOCKET, libc::SO_BROADCAST, 1)?;
        setsockopt_int(fd, libc::IPPROTO_IP, libc::IP_PKTINFO, 1)?;
        // the kernel's receive time of each datagram: a board takes a request when it arrives,
        // not when the serving thread gets to run
        setsockopt_int(fd, libc::SOL_SOCKET, SO_TIMESTAMPNS, 1)?;
        let mut sa: libc::sockaddr_in = unsafe_zeroed_sockaddr_in();
        sa.sin_family = libc::AF_INET as libc::sa_family_t;
        sa.sin_port = port.to_be();
        sa.sin_addr = libc::in_addr { s_addr: 0 };
        // SAFETY: `sa` is a valid sockaddr_in for the duration of the call.
        cvt(unsafe {
            libc::bind(
                fd,
                (&sa as *const libc::sockaddr_in).cast(),
                size_of::<libc::sockaddr_in>() as libc::socklen_t,
            )
        })?;
        set_rcvtimeo(fd, timeout)?;
        Ok(Self {
            sock: UdpSocket::from(owned),
        })
    }

    /// Join an IPv4 multicast group on the interface the routing table picks.
    pub(crate) fn join_multicast(&self, group: Ipv4Addr) -> io::Result<()> {
        self.sock.join_multicast_v4(&group, &Ipv4Addr::UNSPECIFIED)
    }

    /// Local port.
    pub(crate) fn local_port(&self) -> io::Result<u16> {
        Ok(self.sock.local_addr()?.port())
    }

    /// Receive one datagram (times out per the socket's receive timeout).
    pub(crate) fn recv(&self, buf: &mut [u8]) -> io::Result<RecvInfo> {
        self.recv_flags(buf, 0)
    }

    /// Receive one datagram if one is queued (`WouldBlock` otherwise).
    pub(crate) fn try_recv(&self, buf: &mut [u8]) -> io::Result<RecvInfo> {
        self.recv_flags(buf, libc::MSG_DONTWAIT)
    }

    /// Whether a datagram is queued now.
    pub(crate) fn ready(&self) -> bool {
        poll_readable(&[self.sock.as_raw_fd()], Duration::ZERO).unwrap_or(0) > 0
    }

    fn recv_flags(&self, buf: &mut [u8], flags: libc::c_int) -> io::Result<RecvInfo> {
        let fd = self.sock.as_raw_fd();
        let mut peer: libc::sockaddr_in = unsafe_zeroed_sockaddr_in();
        let mut iov = libc::iovec {
            iov_base: buf.as_mut_ptr().cast(),
            iov_len: buf.len(),
        };
        let mut cbuf = [0u64; 16];
        // SAFETY: msghdr is plain data; all-zero is a valid initial value.
        let mut msg: libc::msghdr = unsafe { zeroed() };
        msg.msg_name = (&mut peer as *mut libc::sockaddr_in).cast();
        msg.msg_namelen = size_of::<libc::sockaddr_in>() as libc::socklen_t;
        msg.msg_iov = &mut iov;
        msg.msg_iovlen = 1;
        msg.msg_control = cbuf.as_mut_ptr().cast();
        msg.msg_controllen = size_of::<[u64; 16]>() as _;
        // SAFETY: every pointer in `msg` refers to a live local buffer of the stated length.
        let n = unsafe { libc::recvmsg(fd, &mut msg, flags) };
        if n < 0 {
            return Err(io::Error::last_os_error());
        }
        let mut dst = Ipv4Addr::UNSPECIFIED;
        let mut age = Duration::ZERO;
        // SAFETY: CMSG_* walk the control buffer the kernel just filled, bounded by
        // msg_controllen; we read an in_pktinfo only from an IP_PKTINFO cmsg, unaligned.
        unsafe {
            let mut c = libc::CMSG_FIRSTHDR(&msg);
            while !c.is_null() {
                if (*c).cmsg_level == libc::IPPROTO_IP && (*c).cmsg_type == libc::IP_PKTINFO {
                    let info: libc::in_pktinfo =
                        std::ptr::read_unaligned(libc::CMSG_DATA(c).cast());
                    dst = Ipv4Addr::from(u32::from_be(info.ipi_addr.s_addr));
                } else if (*c).cmsg_level == libc::SOL_SOCKET && (*c).cmsg_type == SO_TIMESTAMPNS {
                    let stamp: libc::timespec = std::ptr::read_unaligned(libc::CMSG_DATA(c).cast());
                    age = age_of(stamp);
                }
                c = libc::CMSG_NXTHDR(&msg, c);
            }
        }
        let peer = SocketAddrV4::new(
            Ipv4Addr::from(u32::from_be(peer.sin_addr.s_addr)),
            u16::from_be(peer.sin_port),
        );
        Ok(RecvInfo {
            len: n as usize,
            peer,
            dst,
            age,
        })
    }

    /// Send `data` to `peer` with source address `src`.
    pub(crate) fn send_from(
        &self,
        data: &[u8],
        peer: SocketAddrV4,
        src: Ipv4Addr,
    ) -> io::Result<()> {
        let fd = self.sock.as_raw_fd();
        let mut to: libc::sockaddr_in = unsafe_zeroed_sockaddr_in();
        to.sin_family = libc::AF_INET as libc::sa_family_t;
        to.sin_port = peer.port().to_be();
        to.sin_addr = libc::in_addr {
            s_addr: u32::from(*peer.ip()).to_be(),
        };
        let mut iov = libc::iovec {
            iov_base: data.as_ptr() as *mut libc::c_void,
            iov_len: data.len(),
        };
        let mut cbuf = [0u64; 8];
        // SAFETY: msghdr is plain data; all-zero is a valid initial value.
        let mut msg: libc::msghdr = unsafe { zeroed() };
        msg.msg_name = (&mut to as *mut libc::sockaddr_in).cast();
        msg.msg_namelen = size_of::<libc::sockaddr_in>() as libc::socklen_t;
        msg.msg_iov = &mut iov;
        msg.msg_iovlen = 1;
        msg.msg_control = cbuf.as_mut_ptr().cast();
        // SAFETY: CMSG_SPACE is a pure size computation.
        msg.msg_controllen = unsafe { libc::CMSG_SPACE(size_of::<libc::in_pktinfo>() as u32) } as _;
        // SAFETY: the control buffer (64 bytes) is larger than CMSG_SPACE(in_pktinfo) (32 bytes);
        // we write one cmsg header and its in_pktinfo payload inside it, unaligned-safe.
        unsafe {
            let c = libc::CMSG_FIRSTHDR(&msg);
            (*c).cmsg_level = libc::IPPROTO_IP;
            (*c).cmsg_type = libc::IP_PKTINFO;
            (*c).cmsg_len = libc::CMSG_LEN(size_of::<libc::in_pktinfo>() as u32) as _;
            let info = libc::in_pktinfo {
                ipi_ifindex: 0,
                ipi_spec_dst: libc::in_addr {
                    s_addr: u32::from(src).to_be(),
                },
                ipi_addr: libc::in_addr { s_addr: 0 },
            };
            std::ptr::write_unaligned(libc::CMSG_DATA(c).cast(), info);
        }
        // SAFETY: every pointer in `msg` refers to a live local buffer of the stated length.
        let n = unsafe { libc::sendmsg(fd, &msg, 0) };
        if n < 0 {
            return Err(io::Error::last_os_error());
        }
        Ok(())
    }
}

fn unsafe_zeroed_sockaddr_in() -> libc::sockaddr_in {
    // SAFETY: sockaddr_in is plain data; all-zero is valid.
    unsafe { zeroed() }
}

/// An `AF_PACKET` raw socket bound to one interface, seeing every frame on it.
#[derive(Debug)]
pub(crate) struct PacketSocket {
    fd: OwnedFd,
    ifindex: i32,
}

impl PacketSocket {
    /// Open a raw socket on `iface` (needs CAP_NET_RAW) with a receive timeout.
    pub(crate) fn open(iface: &str, timeout: Duration) -> io::Result<Self> {
        let name = std::ffi::CString::new(iface)
            .map_err(|_| io::Error::from(io::ErrorKind::InvalidInput))?;
        // SAFETY: `name` is a valid NUL-terminated string for the call.
        let ifindex = unsafe { libc::if_nametoindex(name.as_ptr()) } as i32;
        if ifindex == 0 {
            return Err(io::Error::last_os_error());
        }
        let proto = (libc::ETH_P_ALL as u16).to_be() as libc::c_int;
        // SAFETY: plain socket(2) call; the result is checked and owned below.
        let fd = cvt(unsafe {
            libc::socket(libc::AF_PACKET, libc::SOCK_RAW | libc::SOCK_CLOEXEC, proto)
        })?;
        // SAFETY: fd was just returned by socket(2) and is owned by nobody else.
        let owned = unsafe { OwnedFd::from_raw_fd(fd) };
        // SAFETY: sockaddr_ll is plain data; all-zero is valid.
        let mut sll: libc::sockaddr_ll = unsafe { zeroed() };
        sll.sll_family = libc::AF_PACKET as u16;
        sll.sll_protocol = (libc::ETH_P_ALL as u16).to_be();
        sll.sll_ifindex = ifindex;
        // SAFETY: `sll` is a valid sockaddr_ll for the duration of the call.
        cvt(unsafe {
            libc::bind(
                fd,
                (&sll as *const libc::sockaddr_ll).cast(),
                size_of::<libc::sockaddr_ll>() as libc::socklen_t,
            )
        })?;
        set_rcvtimeo(fd, timeout)?;
        Ok(Self { fd: owned, ifindex })
    }

    /// Receive one incoming frame (outgoing frames on the interface are skipped).
    pub(crate) fn recv(&self, buf: &mut [u8]) -> io::Result<usize> {
        loop {
            // SAFETY: sockaddr_ll is plain data; all-zero is valid.
            let mut sll: libc::sockaddr_ll = unsafe { zeroed() };
            let mut len = size_of::<libc::sockaddr_ll>() as libc::socklen_t;
            // SAFETY: buf and sll are live for the call with the stated lengths.
            let n = unsafe {
                libc::recvfrom(
                    self.fd.as_raw_fd(),
                    buf.as_mut_ptr().cast(),
                    buf.len(),
                    0,
                    (&mut sll as *mut libc::sockaddr_ll).cast(),
                    &mut len,
                )
            };
            if n < 0 {
                return Err(io::Error::last_os_error());
            }
            if sll.sll_pkttype == libc::PACKET_OUTGOING {
                continue;
            }
            return Ok(n as usize);
        }
    }

    /// Send one complete frame (the caller pads to the 60-byte minimum).
    pub(crate) fn send(&self, frame: &[u8]) -> io::Result<()> {
        // SAFETY: sockaddr_ll is plain data; all-zero is valid.
        let mut sll: libc::sockaddr_ll = unsafe { zeroed() };
        sll.sll_family = libc::AF_PACKET as u16;
        sll.sll_ifindex = self.ifindex;
        sll.sll_halen = 6;
        let n = frame.len().min(6);
        sll.sll_addr[..n].copy_from_slice(&frame[..n]);
        // SAFETY: frame and sll are live for the call with the stated lengths.
        let r = unsafe {
            libc::sendto(
                self.fd.as_raw_fd(),
                frame.as_ptr().cast(),
                frame.len(),
                0,
                (&sll as *const libc::sockaddr_ll).cast(),
                size_of::<libc::sockaddr_ll>() as libc::socklen_t,
            )
        };
        if r < 0 {
            return Err(io::Error::last_os_error());
        }
        Ok(())
    }
}

/// Most sockets [`poll_readable`] watches.
pub(crate) const MAX_POLL: usize = 16;

/// Waits until one of `fds` (the first [`MAX_POLL`]) is readable or `timeout` (whole
/// milliseconds) passes; returns a bit mask of the ready ones (bit `i`: `fds[i]` can be read
/// without blocking, a datagram or an error), 0 on the timeout or a signal.
pub(crate) fn poll_readable(fds: &[RawFd], timeout: Duration) -> io::Result<u32> {
    let mut set = [libc::pollfd {
        fd: -1,
        events: 0,
        revents: 0,
    }; MAX_POLL];
    let n = fds.len().min(MAX_POLL);
    for (p, &fd) in set.iter_mut().zip(fds) {
        p.fd = fd;
        p.events = libc::POLLIN;
    }
    let ms = timeout.as_millis().min(i32::MAX as u128) as libc::c_int;
    // SAFETY: `set` is a live array whose first `n` entries are initialised pollfd structs for
    // the duration of the call; poll writes only their `revents` fields.
    let r = unsafe { libc::poll(set.as_mut_ptr(), n as libc::nfds_t, ms) };
    match cvt(r) {
        Ok(_) => Ok(set[..n]
            .iter()
            .enumerate()
            .filter(|(_, p)| p.revents != 0)
            .fold(0, |m, (i, _)| m | 1 << i)),
        Err(e) if e.kind() == io::ErrorKind::Interrupted => Ok(0),
        Err(e) => Err(e),
    }
}

/// Most datagrams [`recv_batch`] takes in one call.
pub(crate) const MAX_BATCH: usize = 16;

/// Takes the datagrams waiting on `sock` (up to `bufs.len()`, at most [`MAX_BATCH`]) in one
/// system call (`recvmmsg`, non-blocking): datagram `k` into `bufs[k]` (cut to its size, as
/// `recv_from` does), its length and IPv4 sender into `meta[k]`. Returns how many, 0 when none
/// is waiting.
///
/// # Errors
/// The socket's error other than "would block" / "interrupted".
pub(crate) fn recv_batch<const N: usize>(
    sock: &UdpSocket,
    bufs: &mut [[u8; N]],
    meta: &mut [(usize, SocketAddr)],
) -> io::Result<usize> {
    let n = bufs.len().min(meta.len()).min(MAX_BATCH);
    if n == 0 {
        return Ok(0);
    }
    let mut peers = [unsafe_zeroed_sockaddr_in(); MAX_BATCH];
    let mut iov = [libc::iovec {
        iov_base: std::ptr::null_mut(),
        iov_len: 0,
    }; MAX_BATCH];
    // SAFETY: an all-zero mmsghdr is valid (null pointers, zero lengths).
    let mut msgs: [libc::mmsghdr; MAX_BATCH] = unsafe { zeroed() };
    for k in 0..n {
        iov[k] = libc::iovec {
            iov_base: bufs[k].as_mut_ptr().cast(),
            iov_len: N,
        };
        let h = &mut msgs[k].msg_hdr;
        h.msg_name = (&mut peers[k] as *mut libc::sockaddr_in).cast();
        h.msg_namelen = size_of::<libc::sockaddr_in>() as libc::socklen_t;
        h.msg_iov = &mut iov[k];
        h.msg_iovlen = 1;
    }
    // SAFETY: the first `n` headers point at live, distinct buffers (`bufs[k]`, `N` bytes),
    // iovecs and sockaddr_in slots that outlive the call; the kernel writes only into them and
    // into the headers' `msg_len`/`msg_namelen`/`msg_flags`; no timeout pointer.
    let r = unsafe {
        libc::recvmmsg(
            sock.as_raw_fd(),
            msgs.as_mut_ptr(),
            n as libc::c_uint,
            libc::MSG_DONTWAIT,
            std::ptr::null_mut(),
        )
    };
    if r < 0 {
        let e = io::Error::last_os_error();
        return match e.kind() {
            io::ErrorKind::WouldBlock | io::ErrorKind::Interrupted => Ok(0),
            _ => Err(e),
        };
    }
    let got = (r as usize).min(n);
    for k in 0..got {
        let sa = &peers[k];
        let ip = Ipv4Addr::from(u32::from_be(sa.sin_addr.s_addr));
        let port = u16::from_be(sa.sin_port);
        meta[k] = (
            (msgs[k].msg_len as usize).min(N),
            SocketAddr::V4(SocketAddrV4::new(ip, port)),
        );
    }
    Ok(got)
}

/// Real-time priority (SCHED_FIFO) of the serving threads: above every normal process, below
/// the kernel's own real-time threads (1–99).
pub(crate) const SERVE_PRIORITY: i32 = 20;

/// Moves the calling thread to the SCHED_FIFO real-time class at `priority`, so that it
/// answers a request within microseconds however loaded the machine is (a real board answers
/// in microseconds; the dVRK host library gives up after 20 ms). The kernel's real-time
/// throttling (`sched_rt_runtime_us`) still leaves the other processes their share.
///
/// # Errors
/// The OS refused (no CAP_SYS_NICE / RLIMIT_RTPRIO).
pub(crate) fn set_realtime_priority(priority: i32) -> io::Result<()> {
    let param = libc::sched_param {
        sched_priority: priority,
    };
    // SAFETY: pthread_self() is the calling thread; `param` lives for the call.
    let r = unsafe { libc::pthread_setschedparam(libc::pthread_self(), libc::SCHED_FIFO, &param) };
    if r != 0 {
        return Err(io::Error::from_raw_os_error(r));
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_datagram_knows_how_long_ago_it_arrived() {
        let sock = PktInfoSocket::bind(0, Duration::from_millis(200)).unwrap();
        let port = sock.local_port().unwrap();
        let mut buf = [0u8; 64];
        assert!(!sock.ready());
        assert_eq!(
            sock.try_recv(&mut buf).unwrap_err().kind(),
            io::ErrorKind::WouldBlock
        );
        let host = UdpSocket::bind("127.0.0.1:0").unwrap();
        // The kernel switches receive stamping on for the whole stack lazily (a deferred
        // static key, set by a kernel worker after the first socket asks); until then a
        // datagram is stamped when it is read, age ~0. So: until a stamp says "arrived 20 ms
        // ago" (at most 100 tries, 2 s), and it must say so in the end.
        let mut ages = Vec::new();
        let stamped_on_arrival = (0..100).any(|_| {
            host.send_to(b"late", ("127.0.0.1", port)).unwrap();
            std::thread::sleep(Duration::from_millis(20));
            assert!(sock.ready());
            let got = sock.try_recv(&mut buf).unwrap();
            assert_eq!(&buf[..got.len], b"late");
            assert_eq!(got.dst, Ipv4Addr::LOCALHOST);
            assert!(got.age < MAX_AGE, "{:?}", got.age);
            ages.push(got.age);
            // it waited in the socket at least the 20 ms slept (the stamp is the kernel's)
            got.age >= Duration::from_millis(19)
        });
        assert!(stamped_on_arrival, "no arrival stamp in 2 s: ages {ages:?}");
        // one taken at once is young
        host.send_to(b"now", ("127.0.0.1", port)).unwrap();
        let got = sock.recv(&mut buf).unwrap();
        assert_eq!(&buf[..got.len], b"now");
        assert!(got.age < Duration::from_millis(19), "{:?}", got.age);
    }
}
