//! Transports: one [`Transport`] trait that moves Ethernet-style dVRK payloads between the host
//! and the boards, several implementations, wrappers that wrap any transport, and the
//! request/response matcher [`Port`].
//!
//! Every transport carries the same payloads: host → board = 2-byte control word + 1394 request;
//! board → host = 1394 response + 8 extra bytes (see [`crate::wire::eth`]). Only addressing
//! differs:
//!
//! | spec | type | addressing |
//! |---|---|---|
//! | `udp:IP[:PORT]` | [`udp::UdpTransport`] | board *n* at IP+n (Ethernet-only) or IP (bridge) |
//! | `eth:IFACE` | [`raw::RawEthTransport`] | AF_PACKET frames with a length field, MAC FA:61:0E:13:94:n |
//! | `can:IFACE` | [`can::CanTransport`] | ISO 15765-2-style segmentation over CAN FD, ids 0x600+n / 0x700+n |
//! | in-process | [`mem::MemTransport`] | a [`mem::Responder`] called synchronously |
//!
//! Wrappers: [`fault::FaultInjector`] (seeded loss, duplication, reordering, delay, bit flips),
//! [`pcap::PcapWriter`] (files that Wireshark/tshark open), [`trace::Tracer`] (`tracing` events).
//!
//! [`Port`] owns a transport and performs transactions: it assigns transaction labels, sends a
//! request, and accepts only the response whose tl, tcode, source node, length, destination and
//! peer address match; everything else is rejected and counted in [`PortStats`].
//!
//! ```
//! use dvrk_driver::transport::{mem::{MemTransport, Responder}, Dest, PeerAddr, Port};
//! use dvrk_driver::wire::{eth, packet::{Kind, Repr, Rcode, node_id}, CrcMode};
//!
//! // A one-register "board" answering quadlet reads with 0x514C4131 ("QLA1").
//! struct Qla;
//! impl Responder for Qla {
//!     fn handle(&mut self, _d: Dest, payload: &[u8], reply: &mut dyn FnMut(PeerAddr, &[u8])) {
//!         let (_, pkt) = eth::split_request(payload).unwrap();
//!         let req = Repr::parse_bytes(pkt, CrcMode::Full).unwrap();
//!         let resp = Repr::response_to(&req, node_id(0),
//!             Kind::QuadResponse { rcode: Rcode::Complete, data: 0x514C_4131 });
//!         let mut out = [0u8; 28];
//!         let n = resp.emit(&mut out, CrcMode::Zero).unwrap();
//!         reply(PeerAddr::Node(0), &out[..n + 8]);
//!     }
//! }
//! let mut port = Port::new(MemTransport::new(Qla));
//! assert_eq!(port.read_quadlet(0, 4).unwrap(), 0x514C_4131);
//! ```

/// The methods of a wrapper transport that only forward to `self.$inner` (and name the
/// wrapper `$name` in [`Transport::describe`]).
macro_rules! forward_transport {
    ($inner:ident, $name:literal) => {
        fn expected_peer(&self, dest: Dest) -> Option<PeerAddr> {
            self.$inner.expected_peer(dest)
        }
        fn set_topology(&mut self, t: Topology) {
            self.$inner.set_topology(t)
        }
        fn limits(&self) -> Limits {
            self.$inner.limits()
        }
        fn describe(&self) -> String {
            format!(concat!($name, "({})"), self.$inner.describe())
        }
    };
}

pub mod can;
pub mod fault;
pub mod mem;
pub mod pcap;
pub mod raw;
pub mod trace;
pub mod udp;

use crate::wire::{
    self,
    eth::{self, ControlWord, Extra, CONTROL_LEN, EXTRA_LEN},
    packet::{self, node_of, Kind, Packet, Rcode, Repr, Tcode, BROADCAST_NODE},
    CrcMode,
};
use std::net::SocketAddrV4;
use std::time::{Duration, Instant};

/// Where a request goes.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum Dest {
    /// one board (Ethernet-only: its own address; bridge: the hub, which forwards by node id)
    Node(u8),
    /// subnet/IP broadcast (UDP), multicast MAC (raw), broadcast id (CAN)
    Broadcast,
    /// the boards' multicast group 224.0.0.100 (UDP; Rev 9+); as `Broadcast` elsewhere
    Multicast,
}

/// Address a payload came from.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum PeerAddr {
    /// a UDP endpoint
    Udp(SocketAddrV4),
    /// a MAC address (raw Ethernet)
    Mac(eth::Mac),
    /// a CAN node (response id − 0x700)
    Can(u8),
    /// an in-memory node
    Node(u8),
}

/// How the boards are wired to the host.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum Topology {
    /// every board addressed directly (FPGA V3, Rev 9+); node id = board id
    #[default]
    EthernetOnly,
    /// the host talks to one hub board that forwards over FireWire
    Bridge {
        /// the hub's address if known (raw Ethernet needs its MAC)
        hub: Option<PeerAddr>,
    },
}

/// Payload size limits of a transport (1394 data bytes).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Limits {
    /// largest block read data
    pub max_read: usize,
    /// largest block write data
    pub max_write: usize,
}

/// Errors of transports and of [`Port`].
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum Error {
    /// No (matching) reply before the deadline.
    #[error("timed out after {0:?}")]
    Timeout(Duration),
    /// An operating-system error.
    #[error("{op}: {source}")]
    Io {
        /// what was being done
        op: &'static str,
        /// the OS error
        #[source]
        source: std::io::Error,
    },
    /// The port specification could not be understood.
    #[error("bad port spec {spec:?}: {reason}")]
    BadSpec {
        /// the spec given
        spec: String,
        /// why it was rejected
        reason: &'static str,
    },
    /// A payload exceeds the transport's limit.
    #[error("payload of {len} bytes exceeds the limit of {max}")]
    TooLarge {
        /// bytes requested
        len: usize,
        /// limit
        max: usize,
    },
    /// The facility is not available on this system (e.g. no AF_CAN in the kernel).
    #[error("{what} unavailable: {source}")]
    Unavailable {
        /// what is missing
        what: &'static str,
        /// the OS error
        #[source]
        source: std::io::Error,
    },
    /// The board returned only the 8 extra bytes: it dropped the request.
    #[error("request dropped by board (extra flags {flags:#04x})")]
    Dropped {
        /// extra byte 0
        flags: u8,
    },
    /// The board answered with a non-complete response code.
    #[error("response code {0:?}")]
    Rcode(Rcode),
    /// A wire-format error while building a request.
    #[error(transparent)]
    Wire(#[from] wire::Error),
    /// A CAN bus or segmentation error.
    #[error("CAN: {0}")]
    Can(&'static str),
}

/// Result alias of the transport layer.
pub type Result<T> = core::result::Result<T, Error>;

/// Metadata of a received payload.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Received {
    /// bytes written to the buffer
    pub len: usize,
    /// where it came from
    pub peer: PeerAddr,
}

/// A host-side link to the boards. Object-safe; implemented by every transport and wrapper.
pub trait Transport {
    /// Send one payload (control word + 1394 request) to `dest`.
    ///
    /// # Errors
    /// [`Error::Io`], [`Error::TooLarge`], [`Error::Can`].
    fn send(&mut self, dest: Dest, payload: &[u8]) -> Result<()>;

    /// Receive one payload (1394 response + 8 extra bytes) into `buf`, waiting up to `timeout`.
    ///
    /// # Errors
    /// [`Error::Timeout`] when nothing arrives; [`Error::Io`] otherwise.
    fn recv(&mut self, buf: &mut [u8], timeout: Duration) -> Result<Received>;

    /// The address a reply to a request sent to `dest` must come from (None: any).
    fn expected_peer(&self, dest: Dest) -> Option<PeerAddr>;

    /// Set the topology (changes how `Dest::Node` is addressed). Default: ignored.
    fn set_topology(&mut self, _topology: Topology) {}

    /// Payload limits.
    fn limits(&self) -> Limits;

    /// Short human-readable description (e.g. `udp:127.0.0.100:1394`).
    fn describe(&self) -> String;
}

/// `Transport` for a pointer to a transport (`&mut T`, `Box<T>`): every method forwards.
macro_rules! deref_transport {
    ($($ptr:ty),*) => {$(
        impl<T: Transport + ?Sized> Transport for $ptr {
            fn send(&mut self, dest: Dest, payload: &[u8]) -> Result<()> {
                (**self).send(dest, payload)
            }
            fn recv(&mut self, buf: &mut [u8], timeout: Duration) -> Result<Received> {
                (**self).recv(buf, timeout)
            }
            fn expected_peer(&self, dest: Dest) -> Option<PeerAddr> {
                (**self).expected_peer(dest)
            }
            fn set_topology(&mut self, t: Topology) {
                (**self).set_topology(t)
            }
            fn limits(&self) -> Limits {
                (**self).limits()
            }
            fn describe(&self) -> String {
                (**self).describe()
            }
        }
    )*};
}

deref_transport!(&mut T, Box<T>);

/// A source of time for wrappers (pcap timestamps, fault delays). Passed in, so tests can use a
/// virtual clock.
pub trait Clock {
    /// Time since an arbitrary fixed epoch.
    fn now(&self) -> Duration;
}

/// Monotonic wall clock (epoch = creation).
#[derive(Debug, Clone, Copy)]
pub struct MonotonicClock(Instant);

impl Default for MonotonicClock {
    fn default() -> Self {
        Self(Instant::now())
    }
}

impl Clock for MonotonicClock {
    fn now(&self) -> Duration {
        self.0.elapsed()
    }
}

/// System clock (epoch = UNIX epoch), for pcap timestamps.
#[derive(Debug, Clone, Copy, Default)]
pub struct SystemClock;

impl Clock for SystemClock {
    fn now(&self) -> Duration {
        std::time::SystemTime::now()
            .duration_since(std::time::UNIX_EPOCH)
            .unwrap_or_default()
    }
}

/// Open a transport from a spec: `udp:IP[:PORT]`, `eth:IFACE`, `can:IFACE`.
///
/// # Errors
/// [`Error::BadSpec`] for an unknown scheme or address; the transport's own errors.
pub fn open(spec: &str) -> Result<Box<dyn Transport + Send>> {
    let bad = |reason| Error::BadSpec {
        spec: spec.to_string(),
        reason,
    };
    let (scheme, rest) = spec
        .split_once(':')
        .ok_or_else(|| bad("expected SCHEME:ADDRESS"))?;
    match scheme {
        "udp" | "udpfw" => Ok(Box::new(udp::UdpTransport::open(rest).map_err(
            |e| match e {
                Error::BadSpec { reason, .. } => bad(reason),
                e => e,
            },
        )?)),
        "eth" | "ethfw" => Ok(Box::new(raw::RawEthTransport::open(rest)?)),
        "can" => Ok(Box::new(can::CanTransport::open_socketcan(rest)?)),
        _ => Err(bad("scheme must be udp, eth or can")),
    }
}

/// Counters of a [`Port`]: what was sent, accepted, and rejected (by reason).
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct PortStats {
    /// requests sent
    pub requests: u64,
    /// responses accepted
    pub accepted: u64,
    /// transactions that timed out
    pub timeouts: u64,
    /// responses rejected for a wrong transaction label
    pub rejected_tl: u64,
    /// rejected for a wrong tcode
    pub rejected_tcode: u64,
    /// rejected for a wrong source node
    pub rejected_node: u64,
    /// rejected for a wrong destination id
    pub rejected_dest: u64,
    /// rejected for a wrong length
    pub rejected_len: u64,
    /// rejected for coming from an unexpected peer address
    pub rejected_peer: u64,
    /// rejected for a bad CRC (only when CRC checking is on)
    pub rejected_crc: u64,
    /// rejected as malformed (truncated, unknown tcode, ...)
    pub rejected_malformed: u64,
    /// requests the board reported dropped (extra bytes only)
    pub dropped_by_board: u64,
}

impl PortStats {
    /// Total rejected responses.
    pub fn rejected(&self) -> u64 {
        self.rejected_tl
            + self.rejected_tcode
            + self.rejected_node
            + self.rejected_dest
            + self.rejected_len
            + self.rejected_peer
            + self.rejected_crc
            + self.rejected_malformed
    }
}

/// What a response must look like to be accepted.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Expect {
    /// response tcode (QuadResponse or BlockResponse)
    pub tcode: Tcode,
    /// source node, or None for a broadcast (any node)
    pub node: Option<u8>,
    /// block data bytes (BlockResponse only)
    pub len: usize,
}

/// Bytes of the largest payload a port buffers.
pub const MAX_PAYLOAD: usize = CONTROL_LEN + packet::MAX_PACKET_LEN + EXTRA_LEN;

/// Request/response matcher over a transport. Holds fixed buffers: no allocation per
/// transaction.
pub struct Port<T: Transport> {
    transport: T,
    tl: u8,
    tx: Box<[u8; MAX_PAYLOAD]>,
    rx: Box<[u8; MAX_PAYLOAD]>,
    stats: PortStats,
    timeout: Duration,
    control: ControlWord,
    src_id: u16,
    crc_check: CrcMode,
    last_extra: Extra,
}

impl<T: Transport> Port<T> {
    /// A port with the library's UDP timeout (20 ms), NOFORWARD set, source id 0xFFD0 and CRC
    /// checking off (boards send zero CRCs over Ethernet).
    pub fn new(transport: T) -> Self {
        Self {
            transport,
            tl: 0,
            tx: Box::new([0; MAX_PAYLOAD]),
            rx: Box::new([0; MAX_PAYLOAD]),
            stats: PortStats::default(),
            timeout: Duration::from_millis(20),
            control: ControlWord::new(true),
            src_id: packet::HOST_ETH_ID,
            crc_check: CrcMode::Zero,
            last_extra: Extra::default(),
        }
    }
    /// Set the reply timeout.
    pub fn set_timeout(&mut self, t: Duration) {
        self.timeout = t;
    }
    /// The reply timeout.
    pub fn timeout(&self) -> Duration {
        self.timeout
    }
    /// Sets the host's copy of the FireWire bus generation (control byte 1). The port keeps
    /// it current from every answer; forwarded requests with a stale copy are dropped by the
    /// hub (bridge topology).
    pub fn set_fw_bus_generation(&mut self, generation: u8) {
        self.control.fw_bus_generation = generation;
    }
    /// Set the NOFORWARD flag of the control word (Ethernet-only: on; bridge: off).
    pub fn set_no_forward(&mut self, on: bool) {
        self.control.flags = if on { ControlWord::NOFORWARD } else { 0 };
    }
    /// Verify response CRCs (off by default, as the boards send zeros over Ethernet).
    pub fn set_crc_check(&mut self, mode: CrcMode) {
        self.crc_check = mode;
    }
    /// Set the topology on the transport.
    pub fn set_topology(&mut self, t: Topology) {
        self.transport.set_topology(t);
    }
    /// Counters.
    pub fn stats(&self) -> &PortStats {
        &self.stats
    }
    /// The extra bytes of the last accepted response.
    pub fn last_extra(&self) -> Extra {
        self.last_extra
    }
    /// The transport.
    pub fn transport(&self) -> &T {
        &self.transport
    }
    /// The transport, mutably.
    pub fn transport_mut(&mut self) -> &mut T {
        &mut self.transport
    }
    /// Give back the transport.
    pub fn into_inner(self) -> T {
        self.transport
    }

    fn next_tl(&mut self) -> u8 {
        self.tl = (self.tl + 1) & 0x3F;
        self.tl
    }

    fn dest_for(node: u8) -> Dest {
        if node == BROADCAST_NODE {
            Dest::Broadcast
        } else {
            Dest::Node(node)
        }
    }

    /// Emit `kind` to `node` into the tx buffer; returns (tl, payload length).
    fn build(&mut self, node: u8, kind: Kind<'_>) -> Result<(u8, usize)> {
        let tl = self.next_tl();
        let repr = Repr::request(packet::node_id(node), self.src_id, tl, kind);
        self.control.emit(&mut self.tx[..])?;
        let n = repr.emit(&mut self.tx[CONTROL_LEN..], CrcMode::Full)?;
        Ok((tl, CONTROL_LEN + n))
    }

    /// Send a request without expecting a reply (writes get none over Ethernet).
    ///
    /// # Errors
    /// Wire errors building the packet; transport send errors.
    pub fn send_only(&mut self, dest: Dest, node: u8, kind: Kind<'_>) -> Result<u8> {
        let (tl, n) = self.build(node, kind)?;
        self.stats.requests += 1;
        self.transport.send(dest, &self.tx[..n])?;
        Ok(tl)
    }

    /// Send a request and wait for the matching response; `on_match` sees the accepted
    /// 1394 response bytes (borrowed from the port's buffer).
    ///
    /// # Errors
    /// [`Error::Timeout`] if no acceptable response arrives; [`Error::Dropped`];
    /// [`Error::Rcode`]; transport errors.
    pub fn transact<R>(
        &mut self,
        dest: Dest,
        node: u8,
        kind: Kind<'_>,
        expect: Expect,
        on_match: impl FnOnce(&[u8]) -> R,
    ) -> Result<R> {
        let (tl, n) = self.build(node, kind)?;
        self.stats.requests += 1;
        self.transport.send(dest, &self.tx[..n])?;
        self.await_response(dest, tl, expect, on_match)
    }

    /// Wait for the response with label `tl` to a request already sent to `dest`.
    ///
    /// # Errors
    /// As [`Port::transact`].
    pub fn await_response<R>(
        &mut self,
        dest: Dest,
        tl: u8,
        expect: Expect,
        on_match: impl FnOnce(&[u8]) -> R,
    ) -> Result<R> {
        let peer_ok = self.transport.expected_peer(dest);
        let deadline = Instant::now() + self.timeout;
        loop {
            let now = Instant::now();
            if now >= deadline {
                self.stats.timeouts += 1;
                return Err(Error::Timeout(self.timeout));
            }
            let got = match self.transport.recv(&mut self.rx[..], deadline - now) {
                Ok(g) => g,
                Err(Error::Timeout(_)) => {
                    self.stats.timeouts += 1;
                    return Err(Error::Timeout(self.timeout));
                }
                Err(e) => return Err(e),
            };
            let len = got.len.min(self.rx.len());
            match self.check(&self.rx[..len], got.peer, peer_ok, tl, expect) {
                Verdict::Accept(extra, plen) => {
                    self.stats.accepted += 1;
                    self.last_extra = extra;
                    // every answer carries the boards' FireWire bus generation: keep the copy
                    // that forwarded requests must carry current (bridge topology)
                    self.control.fw_bus_generation = extra.fw_bus_generation;
                    let rc = Packet::new_unchecked(&self.rx[..plen]).rcode();
                    if rc != Rcode::Complete {
                        return Err(Error::Rcode(rc));
                    }
                    return Ok(on_match(&self.rx[..plen]));
                }
                Verdict::Dropped(extra) => {
                    self.stats.dropped_by_board += 1;
                    self.control.fw_bus_generation = extra.fw_bus_generation;
                    return Err(Error::Dropped { flags: extra.flags });
                }
                Verdict::Reject(r) => self.count(r),
            }
        }
    }

    fn count(&mut self, r: Reject) {
        let s = &mut self.stats;
        match r {
            Reject::Tl => s.rejected_tl += 1,
            Reject::Tcode => s.rejected_tcode += 1,
            Reject::Node => s.rejected_node += 1,
            Reject::DestId => s.rejected_dest += 1,
            Reject::Len => s.rejected_len += 1,
            Reject::Peer => s.rejected_peer += 1,
            Reject::Crc => s.rejected_crc += 1,
            Reject::Malformed => s.rejected_malformed += 1,
        }
    }

    fn check(
        &self,
        payload: &[u8],
        peer: PeerAddr,
        peer_ok: Option<PeerAddr>,
        tl: u8,
        expect: Expect,
    ) -> Verdict {
        if let Some(p) = peer_ok {
            if p != peer {
                return Verdict::Reject(Reject::Peer);
            }
        }
        let Ok((pkt, extra)) = eth::split_response(payload) else {
            return Verdict::Reject(Reject::Malformed);
        };
        if pkt.is_empty() {
            // A drop notice carries no tl: accept it only from the expected peer.
            return if peer_ok.is_some() {
                Verdict::Dropped(extra)
            } else {
                Verdict::Reject(Reject::Malformed)
            };
        }
        let Ok(p) = Packet::new_checked(pkt) else {
            return Verdict::Reject(Reject::Malformed);
        };
        if p.tl() != tl {
            return Verdict::Reject(Reject::Tl);
        }
        if p.tcode() != expect.tcode {
            return Verdict::Reject(Reject::Tcode);
        }
        if let Some(n) = expect.node {
            if node_of(p.src_id()) != n {
                return Verdict::Reject(Reject::Node);
            }
        }
        if p.dest_id() != self.src_id {
            return Verdict::Reject(Reject::DestId);
        }
        let want = if expect.tcode == Tcode::BlockResponse {
            if p.data_length() as usize != expect.len {
                return Verdict::Reject(Reject::Len);
            }
            p.total_len()
        } else {
            20
        };
        if pkt.len() != want {
            return Verdict::Reject(Reject::Len);
        }
        if self.crc_check == CrcMode::Full && p.verify_crc().is_err() {
            return Verdict::Reject(Reject::Crc);
        }
        Verdict::Accept(extra, want)
    }

    /// Read a quadlet from `node` (63 = broadcast: the hub answers).
    ///
    /// # Errors
    /// As [`Port::transact`].
    pub fn read_quadlet(&mut self, node: u8, addr: u64) -> Result<u32> {
        let expect = Expect {
            tcode: Tcode::QuadResponse,
            node: (node != BROADCAST_NODE).then_some(node),
            len: 4,
        };
        self.transact(
            Self::dest_for(node),
            node,
            Kind::QuadRead { offset: addr },
            expect,
            |p| Packet::new_unchecked(p).quadlet3(),
        )
    }

    /// Read a quadlet sending to an explicit destination (e.g. multicast).
    ///
    /// # Errors
    /// As [`Port::transact`].
    pub fn read_quadlet_via(&mut self, dest: Dest, node: u8, addr: u64) -> Result<u32> {
        let expect = Expect {
            tcode: Tcode::QuadResponse,
            node: (node != BROADCAST_NODE).then_some(node),
            len: 4,
        };
        self.transact(dest, node, Kind::QuadRead { offset: addr }, expect, |p| {
            Packet::new_unchecked(p).quadlet3()
        })
    }

    /// Write a quadlet to `node` (no reply over Ethernet).
    ///
    /// # Errors
    /// As [`Port::send_only`].
    pub fn write_quadlet(&mut self, node: u8, addr: u64, value: u32) -> Result<()> {
        self.send_only(
            Self::dest_for(node),
            node,
            Kind::QuadWrite {
                offset: addr,
                data: value,
            },
        )
        .map(|_| ())
    }

    /// Block-read `out.len()` bytes from `node` at `addr` into `out`.
    ///
    /// # Errors
    /// [`Error::TooLarge`] beyond the transport limit; as [`Port::transact`].
    pub fn read_block(&mut self, node: u8, addr: u64, out: &mut [u8]) -> Result<()> {
        let max = self.transport.limits().max_read;
        if out.len() > max {
            return Err(Error::TooLarge {
                len: out.len(),
                max,
            });
        }
        let len = out.len();
        let expect = Expect {
            tcode: Tcode::BlockResponse,
            node: (node != BROADCAST_NODE).then_some(node),
            len,
        };
        self.transact(
            Self::dest_for(node),
            node,
            Kind::BlockRead {
                offset: addr,
                len: len as u16,
            },
            expect,
            |p| out.copy_from_slice(&p[20..20 + len]),
        )
    }

    /// Block-write `len` bytes to `dest`/`node` at `addr`, filled in place by `fill` (zero
    /// copy: the closure writes straight into the packet buffer). No reply is awaited.
    ///
    /// # Errors
    /// [`Error::TooLarge`]; wire and transport errors.
    pub fn write_block_with(
        &mut self,
        dest: Dest,
        node: u8,
        addr: u64,
        len: usize,
        fill: impl FnOnce(&mut [u8]),
    ) -> Result<()> {
        let max = self.transport.limits().max_write;
        if len > max {
            return Err(Error::TooLarge { len, max });
        }
        let tl = self.next_tl();
        self.control.emit(&mut self.tx[..])?;
        let hdr = Repr::request(
            packet::node_id(node),
            self.src_id,
            tl,
            Kind::BlockWrite {
                offset: addr,
                data: &[],
            },
        );
        let mut p = packet::emit_block_header(&mut self.tx[CONTROL_LEN..], &hdr, len)?;
        fill(p.data_mut());
        p.fill_crc(CrcMode::Full);
        let n = CONTROL_LEN + p.total_len();
        self.stats.requests += 1;
        self.transport.send(dest, &self.tx[..n])
    }

    /// Block-write `data` to `node` at `addr`.
    ///
    /// # Errors
    /// As [`Port::write_block_with`].
    pub fn write_block(&mut self, node: u8, addr: u64, data: &[u8]) -> Result<()> {
        self.write_block_with(Self::dest_for(node), node, addr, data.len(), |b| {
            b.copy_from_slice(data)
        })
    }
}

enum Verdict {
    Accept(Extra, usize),
    Dropped(Extra),
    Reject(Reject),
}

#[derive(Clone, Copy)]
enum Reject {
    Tl,
    Tcode,
    Node,
    DestId,
    Len,
    Peer,
    Crc,
    Malformed,
}
