//! Raw Ethernet transport (`eth:IFACE`) over an AF_PACKET socket.
//!
//! Frames are `dst MAC, src MAC, 16-bit length, payload` (the length is the payload byte count,
//! not an EtherType). Board *n* is FA:61:0E:13:94:n; broadcasts go to FB:61:0E:13:94:FF. In
//! bridge mode every unicast goes to the hub's MAC. Needs CAP_NET_RAW (root).
//!
//! This is the only module with `unsafe` code: the socket, bind, ioctl, sendto, recvfrom and
//! poll syscalls. Each block states why it is sound.
#![allow(unsafe_code)]

use super::{Dest, Error, Limits, PeerAddr, Received, Result, Topology, Transport};
use crate::wire::eth::{
    board_mac, Frame, FrameRepr, Mac, FRAME_HEADER_LEN, MAX_FRAME_LEN, MULTICAST_MAC,
};
use std::ffi::CString;
use std::os::fd::{AsRawFd, FromRawFd, OwnedFd};
use std::time::{Duration, Instant};

/// Raw-Ethernet link to boards on one interface.
#[derive(Debug)]
pub struct RawEthTransport {
    fd: OwnedFd,
    ifindex: i32,
    ifname: String,
    mac: Mac,
    topology: Topology,
    tx: Vec<u8>,
    rx: Vec<u8>,
}

fn last_os(op: &'static str) -> Error {
    Error::Io {
        op,
        source: std::io::Error::last_os_error(),
    }
}

impl RawEthTransport {
    /// Open interface `ifname`.
    ///
    /// # Errors
    /// [`Error::BadSpec`] for an unknown interface; [`Error::Io`] (EPERM without root).
    pub fn open(ifname: &str) -> Result<Self> {
        let cname = CString::new(ifname).map_err(|_| Error::BadSpec {
            spec: ifname.to_string(),
            reason: "interface name contains NUL",
        })?;
        // SAFETY: `cname` is a valid NUL-terminated string that outlives the call.
        let ifindex = unsafe { libc::if_nametoindex(cname.as_ptr()) } as i32;
        if ifindex == 0 {
            return Err(Error::BadSpec {
                spec: ifname.to_string(),
                reason: "no such interface",
            });
        }
        let proto = (libc::ETH_P_ALL as u16).to_be() as i32;
        // SAFETY: plain socket(2) call with constant arguments; the result is checked.
        let raw =
            unsafe { libc::socket(libc::AF_PACKET, libc::SOCK_RAW | libc::SOCK_CLOEXEC, proto) };
        if raw < 0 {
            return Err(last_os("AF_PACKET socket"));
        }
        // SAFETY: `raw` is a freshly created, valid descriptor owned by nobody else.
        let fd = unsafe { OwnedFd::from_raw_fd(raw) };

        // SAFETY: sockaddr_ll is plain old data; all-zero is a valid value.
        let mut sll: libc::sockaddr_ll = unsafe { std::mem::zeroed() };
        sll.sll_family = libc::AF_PACKET as u16;
        sll.sll_protocol = proto as u16;
        sll.sll_ifindex = ifindex;
        // SAFETY: `sll` is a valid sockaddr_ll and the length passed is its size.
        let rc = unsafe {
            libc::bind(
                fd.as_raw_fd(),
                &sll as *const libc::sockaddr_ll as *const libc::sockaddr,
                std::mem::size_of::<libc::sockaddr_ll>() as u32,
            )
        };
        if rc < 0 {
            return Err(last_os("AF_PACKET bind"));
        }

        // SAFETY: ifreq is plain old data; all-zero is valid.
        let mut ifr: libc::ifreq = unsafe { std::mem::zeroed() };
        for (d, s) in ifr.ifr_name.iter_mut().zip(cname.as_bytes()) {
            *d = *s as libc::c_char;
        }
        // SAFETY: SIOCGIFHWADDR reads the name from and writes the hardware address into
        // `ifr`, a valid, properly sized ifreq.
        let rc = unsafe { libc::ioctl(fd.as_raw_fd(), libc::SIOCGIFHWADDR, &mut ifr) };
        if rc < 0 {
            return Err(last_os("SIOCGIFHWADDR"));
        }
        // SAFETY: after a successful SIOCGIFHWADDR the union holds `ifru_hwaddr`.
        let hw = unsafe { ifr.ifr_ifru.ifru_hwaddr };
        let mut mac = [0u8; 6];
        for (d, s) in mac.iter_mut().zip(hw.sa_data.iter()) {
            *d = *s as u8;
        }
        Ok(Self {
            fd,
            ifindex,
            ifname: ifname.to_string(),
            mac,
            topology: Topology::EthernetOnly,
            tx: vec![0; MAX_FRAME_LEN.max(2100)],
            rx: vec![0; 4096],
        })
    }

    /// The interface's MAC address (used as source).
    pub fn mac(&self) -> Mac {
        self.mac
    }

    fn mac_of(&self, dest: Dest) -> Mac {
        match dest {
            Dest::Node(n) => match self.topology {
                Topology::Bridge {
                    hub: Some(PeerAddr::Mac(m)),
                } => m,
                _ => board_mac(n),
            },
            Dest::Broadcast | Dest::Multicast => MULTICAST_MAC,
        }
    }

    fn poll_in(&self, timeout: Duration) -> Result<bool> {
        let mut pfd = libc::pollfd {
            fd: self.fd.as_raw_fd(),
            events: libc::POLLIN,
            revents: 0,
        };
        let ms = timeout.as_micros().div_ceil(1000).min(i32::MAX as u128) as i32;
        // SAFETY: `pfd` is one valid pollfd; nfds = 1.
        let rc = unsafe { libc::poll(&mut pfd, 1, ms) };
        if rc < 0 {
            let e = std::io::Error::last_os_error();
            if e.kind() == std::io::ErrorKind::Interrupted {
                return Ok(false);
            }
            return Err(Error::Io {
                op: "poll",
                source: e,
            });
        }
        Ok(rc > 0)
    }
}

impl Transport for RawEthTransport {
    fn send(&mut self, dest: Dest, payload: &[u8]) -> Result<()> {
        let total = FRAME_HEADER_LEN + payload.len();
        if total > MAX_FRAME_LEN {
            return Err(Error::TooLarge {
                len: payload.len(),
                max: MAX_FRAME_LEN - FRAME_HEADER_LEN,
            });
        }
        let dst = self.mac_of(dest);
        let repr = FrameRepr {
            dst,
            src: self.mac,
            length: payload.len() as u16,
        };
        repr.emit(&mut self.tx)?;
        self.tx[FRAME_HEADER_LEN..total].copy_from_slice(payload);
        // pad to the 60-byte Ethernet minimum
        let wire_len = total.max(60);
        self.tx[total..wire_len].fill(0);
        // SAFETY: sockaddr_ll is plain old data; all-zero is valid.
        let mut sll: libc::sockaddr_ll = unsafe { std::mem::zeroed() };
        sll.sll_family = libc::AF_PACKET as u16;
        sll.sll_ifindex = self.ifindex;
        sll.sll_halen = 6;
        sll.sll_addr[..6].copy_from_slice(&dst);
        // SAFETY: the buffer pointer/length describe `self.tx[..wire_len]`, which is
        // initialised and outlives the call; `sll` is a valid sockaddr_ll of the given size.
        let rc = unsafe {
            libc::sendto(
                self.fd.as_raw_fd(),
                self.tx.as_ptr() as *const libc::c_void,
                wire_len,
                0,
                &sll as *const libc::sockaddr_ll as *const libc::sockaddr,
                std::mem::size_of::<libc::sockaddr_ll>() as u32,
            )
        };
        if rc < 0 {
            return Err(last_os("AF_PACKET sendto"));
        }
        Ok(())
    }

    fn recv(&mut self, buf: &mut [u8], timeout: Duration) -> Result<Received> {
        let deadline = Instant::now() + timeout;
        loop {
            let now = Instant::now();
            if now >= deadline || !self.poll_in(deadline - now)? {
                if Instant::now() >= deadline {
                    return Err(Error::Timeout(timeout));
                }
                continue;
            }
            // SAFETY: sockaddr_ll is plain old data; all-zero is valid.
            let mut sll: libc::sockaddr_ll = unsafe { std::mem::zeroed() };
            let mut alen = std::mem::size_of::<libc::sockaddr_ll>() as libc::socklen_t;
            // SAFETY: the pointer/length describe `self.rx`, writable and live for the call;
            // `sll`/`alen` are a valid address buffer and its size.
            let n = unsafe {
                libc::recvfrom(
                    self.fd.as_raw_fd(),
                    self.rx.as_mut_ptr() as *mut libc::c_void,
                    self.rx.len(),
                    libc::MSG_DONTWAIT,
                    &mut sll as *mut libc::sockaddr_ll as *mut libc::sockaddr,
                    &mut alen,
                )
            };
            if n < 0 {
                let e = std::io::Error::last_os_error();
                if matches!(
                    e.kind(),
                    std::io::ErrorKind::WouldBlock | std::io::ErrorKind::Interrupted
                ) {
                    continue;
                }
                return Err(Error::Io {
                    op: "AF_PACKET recvfrom",
                    source: e,
                });
            }
            if sll.sll_pkttype == libc::PACKET_OUTGOING {
                continue; // our own transmission
            }
            let frame = &self.rx[..n as usize];
            let Ok(f) = Frame::new_checked(frame) else {
                continue; // not a dVRK raw frame (IPv4, ARP, ...)
            };
            if f.dst() != self.mac {
                continue;
            }
            let p = f.payload();
            let len = p.len().min(buf.len());
            buf[..len].copy_from_slice(&p[..len]);
            return Ok(Received {
                len,
                peer: PeerAddr::Mac(f.src()),
            });
        }
    }

    fn expected_peer(&self, dest: Dest) -> Option<PeerAddr> {
        match dest {
            Dest::Node(_) => Some(PeerAddr::Mac(self.mac_of(dest))),
            _ => None,
        }
    }

    fn set_topology(&mut self, topology: Topology) {
        self.topology = topology;
    }

    fn limits(&self) -> Limits {
        Limits {
            max_read: 978,
            max_write: 984,
        }
    }

    fn describe(&self) -> String {
        format!("eth:{}", self.ifname)
    }
}
