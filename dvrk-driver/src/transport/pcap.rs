//! Pcap writer wrapping any [`Transport`]: every payload sent or received is written as an
//! Ethernet II / IPv4 / UDP frame to or from port 1394, so Wireshark and tshark open the file
//! and show the dVRK payloads (control word + 1394 request; 1394 response + 8 extra bytes).
//!
//! Addresses: UDP peers keep their real IP and port; other peers (raw Ethernet, CAN,
//! in-memory) are shown as 192.0.2.(100 + node) (TEST-NET-1); the host is 192.0.2.1:50000
//! unless the peer is UDP on loopback, when it is 127.0.0.1.

use super::{Dest, Error, Limits, PeerAddr, Received, Result, Topology, Transport};
use crate::wire::eth::{MULTICAST_IP, UDP_PORT};
use mts_hal::{time::UtcClock, Clock};
use std::io::Write;
use std::net::{Ipv4Addr, SocketAddrV4};
use std::time::Duration;

const LINKTYPE_ETHERNET: u32 = 1;
const HOST_PORT: u16 = 50000;

/// The pcap wrapper.
pub struct PcapWriter<T: Transport, W: Write, K: Clock = UtcClock> {
    inner: T,
    out: W,
    clock: K,
    frame: Vec<u8>,
    packets: u64,
}

impl<T: Transport, W: Write> PcapWriter<T, W> {
    /// Wrap `inner`, writing the pcap global header to `out` now (timestamps: system clock).
    ///
    /// # Errors
    /// [`Error::Io`] writing the header.
    pub fn new(inner: T, out: W) -> Result<Self> {
        Self::with_clock(inner, out, UtcClock)
    }
}

fn io(op: &'static str) -> impl Fn(std::io::Error) -> Error {
    move |source| Error::Io { op, source }
}

fn ip_checksum(h: &[u8]) -> u16 {
    let mut s: u32 = 0;
    for c in h.chunks(2) {
        s += u32::from(u16::from_be_bytes([c[0], *c.get(1).unwrap_or(&0)]));
    }
    while s >> 16 != 0 {
        s = (s & 0xFFFF) + (s >> 16);
    }
    !(s as u16)
}

fn peer_endpoint(p: PeerAddr) -> SocketAddrV4 {
    match p {
        PeerAddr::Udp(a) => a,
        PeerAddr::Mac(m) => {
            SocketAddrV4::new(Ipv4Addr::new(192, 0, 2, 100u8.wrapping_add(m[5])), UDP_PORT)
        }
        PeerAddr::Can(n) | PeerAddr::Node(n) => {
            SocketAddrV4::new(Ipv4Addr::new(192, 0, 2, 100u8.wrapping_add(n)), UDP_PORT)
        }
    }
}

fn host_endpoint(peer: SocketAddrV4) -> SocketAddrV4 {
    if peer.ip().is_loopback() {
        SocketAddrV4::new(Ipv4Addr::LOCALHOST, HOST_PORT)
    } else {
        SocketAddrV4::new(Ipv4Addr::new(192, 0, 2, 1), HOST_PORT)
    }
}

impl<T: Transport, W: Write, K: Clock> PcapWriter<T, W, K> {
    /// Wrap `inner` with an explicit timestamp clock.
    ///
    /// # Errors
    /// [`Error::Io`] writing the header.
    pub fn with_clock(inner: T, mut out: W, clock: K) -> Result<Self> {
        let mut h = [0u8; 24];
        h[0..4].copy_from_slice(&0xA1B2_C3D4u32.to_le_bytes());
        h[4..6].copy_from_slice(&2u16.to_le_bytes());
        h[6..8].copy_from_slice(&4u16.to_le_bytes());
        h[16..20].copy_from_slice(&65535u32.to_le_bytes());
        h[20..24].copy_from_slice(&LINKTYPE_ETHERNET.to_le_bytes());
        out.write_all(&h).map_err(io("pcap header"))?;
        Ok(Self {
            inner,
            out,
            clock,
            frame: Vec::with_capacity(4200),
            packets: 0,
        })
    }
    /// Packets written so far.
    pub fn packets(&self) -> u64 {
        self.packets
    }
    /// Flush and give back the parts.
    ///
    /// # Errors
    /// [`Error::Io`] flushing.
    pub fn finish(mut self) -> Result<(T, W)> {
        self.out.flush().map_err(io("pcap flush"))?;
        Ok((self.inner, self.out))
    }

    fn record(&mut self, src: SocketAddrV4, dst: SocketAddrV4, payload: &[u8]) -> Result<()> {
        let f = &mut self.frame;
        f.clear();
        let dmac = if dst.ip().is_multicast() {
            let o = dst.ip().octets();
            [0x01, 0x00, 0x5E, o[1] & 0x7F, o[2], o[3]]
        } else if dst.ip().is_broadcast() || dst.ip().octets()[3] == 255 {
            [0xFF; 6]
        } else {
            [
                0x02,
                0,
                dst.ip().octets()[1],
                dst.ip().octets()[2],
                dst.ip().octets()[3],
                0x94,
            ]
        };
        let smac = [
            0x02,
            0,
            src.ip().octets()[1],
            src.ip().octets()[2],
            src.ip().octets()[3],
            0x94,
        ];
        f.extend_from_slice(&dmac);
        f.extend_from_slice(&smac);
        f.extend_from_slice(&0x0800u16.to_be_bytes());
        let ip_len = (20 + 8 + payload.len()) as u16;
        let ip_at = f.len();
        f.extend_from_slice(&[0x45, 0]);
        f.extend_from_slice(&ip_len.to_be_bytes());
        f.extend_from_slice(&(self.packets as u16).to_be_bytes());
        f.extend_from_slice(&[0x40, 0, 64, 17, 0, 0]);
        f.extend_from_slice(&src.ip().octets());
        f.extend_from_slice(&dst.ip().octets());
        let cs = ip_checksum(&f[ip_at..ip_at + 20]);
        f[ip_at + 10..ip_at + 12].copy_from_slice(&cs.to_be_bytes());
        f.extend_from_slice(&src.port().to_be_bytes());
        f.extend_from_slice(&dst.port().to_be_bytes());
        f.extend_from_slice(&((8 + payload.len()) as u16).to_be_bytes());
        f.extend_from_slice(&[0, 0]); // UDP checksum 0, as the boards send
        f.extend_from_slice(payload);
        let t = self.clock.now();
        let mut rh = [0u8; 16];
        rh[0..4].copy_from_slice(&(t.as_secs() as u32).to_le_bytes());
        rh[4..8].copy_from_slice(&t.subsec_micros().to_le_bytes());
        rh[8..12].copy_from_slice(&(f.len() as u32).to_le_bytes());
        rh[12..16].copy_from_slice(&(f.len() as u32).to_le_bytes());
        self.out.write_all(&rh).map_err(io("pcap write"))?;
        self.out.write_all(f).map_err(io("pcap write"))?;
        self.packets += 1;
        Ok(())
    }
}

impl<T: Transport, W: Write, K: Clock> Transport for PcapWriter<T, W, K> {
    fn send(&mut self, dest: Dest, payload: &[u8]) -> Result<()> {
        let dst = match (dest, self.inner.expected_peer(dest)) {
            (_, Some(p)) => peer_endpoint(p),
            (Dest::Multicast, None) => SocketAddrV4::new(MULTICAST_IP, UDP_PORT),
            (_, None) => SocketAddrV4::new(Ipv4Addr::BROADCAST, UDP_PORT),
        };
        self.record(host_endpoint(dst), dst, payload)?;
        self.inner.send(dest, payload)
    }

    fn recv(&mut self, buf: &mut [u8], timeout: Duration) -> Result<Received> {
        let r = self.inner.recv(buf, timeout)?;
        let src = peer_endpoint(r.peer);
        let len = r.len.min(buf.len());
        self.record(src, host_endpoint(src), &buf[..len])?;
        Ok(r)
    }

    forward_transport!(inner, "pcap");
}
