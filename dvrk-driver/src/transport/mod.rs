//! Transports: one [`Transport`] trait that moves Ethernet-style dVRK payloads between the host
//! and the boards, several implementations, and wrappers that wrap any transport. The
//! request/response matcher on top of a transport is the board layer's
//! [`Port`](crate::board::port::Port).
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
//! Time comes from an [`mts_hal::Clock`] passed in (fault delays: a monotonic or the IO loop's
//! virtual clock; pcap timestamps: [`mts_hal::time::UtcClock`]).
//!
//! ```
//! use dvrk_driver::transport::{fault::{FaultConfig, FaultInjector}, mem::MemTransport, Transport};
//! # struct Silent;
//! # impl dvrk_driver::transport::mem::Responder for Silent {
//! #     fn handle(&mut self, _: dvrk_driver::transport::Dest, _: &[u8],
//! #               _: &mut dyn FnMut(dvrk_driver::transport::PeerAddr, &[u8])) {}
//! # }
//! let cfg: FaultConfig = "loss=0.01,delay=2ms@0.01".parse().unwrap();
//! let t = FaultInjector::new(MemTransport::new(Silent), cfg);
//! assert_eq!(t.describe(), "fault(mem)");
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
        fn withheld(&self) -> $crate::transport::Withheld {
            self.$inner.withheld()
        }
        fn pipelines(&self) -> bool {
            self.$inner.pipelines()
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

use crate::wire::{self, eth, packet::Rcode};
use std::net::SocketAddrV4;
use std::time::Duration;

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

/// Errors of transports and of [`Port`](crate::board::port::Port).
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
    /// A wrapper dropped or held back what arrived (fault injection): nothing to deliver yet;
    /// the caller may look at [`Transport::withheld`] and receive again.
    #[error("payload withheld by fault injection")]
    Withheld,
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

    /// Transaction labels (bit `tl`) of requests whose answers this transport knows will not
    /// be delivered now: it dropped the request or the answer, or holds the answer for later
    /// (fault injection). Only wrappers that inject faults report any; default: none.
    fn withheld(&self) -> Withheld {
        Withheld::default()
    }

    /// Whether several requests may be in flight at once (answers collected in any order).
    /// Default: yes; a transport whose framing cannot interleave answers with new requests
    /// (CAN's segmented transfers with flow control) says no, and the board layer then does
    /// one transaction at a time.
    fn pipelines(&self) -> bool {
        true
    }
}

/// Answers a transport will not deliver now, by transaction label (bit `tl` of each mask); see
/// [`Transport::withheld`].
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct Withheld {
    /// dropped (request or answer): never delivered
    pub lost: u64,
    /// held back, delivered later
    pub delayed: u64,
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
            fn withheld(&self) -> Withheld {
                (**self).withheld()
            }
            fn pipelines(&self) -> bool {
                (**self).pipelines()
            }
        }
    )*};
}

deref_transport!(&mut T, Box<T>);

/// A `--port` string, in the dVRK's own syntax: `udp:IP[:PORT]` (Ethernet-only, falling back
/// to the bridge when discovery finds older boards, as the dVRK library), `udpfw:IP[:PORT]`
/// (the FireWire bridge: Ethernet to the hub board, which forwards to the others over
/// FireWire), `eth:IFACE` and `ethfw:IFACE` (the same over raw Ethernet frames), `can:IFACE`
/// (CAN FD). `IP` is the base address (board *n* at IP+n Ethernet-only; the hub at IP in the
/// bridge); PORT defaults to 1394.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct PortSpec {
    /// the scheme
    pub kind: PortKind,
    /// what follows the scheme (address or interface)
    pub address: String,
}

/// The transport of a [`PortSpec`].
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum PortKind {
    /// `udp`
    Udp,
    /// `udpfw`
    UdpBridge,
    /// `eth`
    Eth,
    /// `ethfw`
    EthBridge,
    /// `can`
    Can,
}

impl PortSpec {
    /// The topology the spec asks for: the bridge for `udpfw`/`ethfw`, else `None` (decided
    /// by discovery).
    pub fn topology(&self) -> Option<Topology> {
        match self.kind {
            PortKind::UdpBridge | PortKind::EthBridge => Some(Topology::Bridge { hub: None }),
            _ => None,
        }
    }

    /// Opens the transport (set to the spec's topology).
    ///
    /// # Errors
    /// [`Error::BadSpec`] for an unparsable address; the transport's own errors (e.g.
    /// [`Error::Unavailable`] without AF_CAN, [`Error::Io`] without the rights for raw
    /// sockets).
    pub fn open(&self) -> Result<Box<dyn Transport + Send>> {
        let spec = self.to_string();
        let mut t: Box<dyn Transport + Send> = match self.kind {
            PortKind::Udp | PortKind::UdpBridge => {
                Box::new(udp::UdpTransport::open(&self.address).map_err(|e| match e {
                    Error::BadSpec { reason, .. } => Error::BadSpec { spec, reason },
                    e => e,
                })?)
            }
            PortKind::Eth | PortKind::EthBridge => {
                Box::new(raw::RawEthTransport::open(&self.address)?)
            }
            PortKind::Can => Box::new(can::CanTransport::open_socketcan(&self.address)?),
        };
        if let Some(top) = self.topology() {
            t.set_topology(top);
        }
        Ok(t)
    }
}

impl std::str::FromStr for PortSpec {
    type Err = Error;
    fn from_str(spec: &str) -> Result<Self> {
        let bad = |reason| Error::BadSpec {
            spec: spec.to_string(),
            reason,
        };
        let (scheme, rest) = spec.split_once(':').ok_or_else(|| {
            bad("expected SCHEME:ADDRESS (udp:IP, udpfw:IP, eth:IFACE, ethfw:IFACE, can:IFACE)")
        })?;
        let kind = match scheme {
            "udp" => PortKind::Udp,
            "udpfw" => PortKind::UdpBridge,
            "eth" => PortKind::Eth,
            "ethfw" => PortKind::EthBridge,
            "can" => PortKind::Can,
            _ => return Err(bad("scheme must be udp, udpfw, eth, ethfw or can")),
        };
        if rest.is_empty() {
            return Err(bad("missing address or interface after the scheme"));
        }
        if matches!(kind, PortKind::Udp | PortKind::UdpBridge) {
            let ip = rest.split_once(':').map_or(rest, |(ip, _)| ip);
            if ip.parse::<std::net::Ipv4Addr>().is_err() {
                return Err(bad("bad IPv4 address"));
            }
            if let Some((_, p)) = rest.split_once(':') {
                if p.parse::<u16>().is_err() {
                    return Err(bad("bad UDP port"));
                }
            }
        }
        Ok(Self {
            kind,
            address: rest.to_string(),
        })
    }
}

impl std::fmt::Display for PortSpec {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        let scheme = match self.kind {
            PortKind::Udp => "udp",
            PortKind::UdpBridge => "udpfw",
            PortKind::Eth => "eth",
            PortKind::EthBridge => "ethfw",
            PortKind::Can => "can",
        };
        write!(f, "{scheme}:{}", self.address)
    }
}

/// Open a transport from a spec (see [`PortSpec`]).
///
/// # Errors
/// [`Error::BadSpec`] for an unknown scheme or address; the transport's own errors.
pub fn open(spec: &str) -> Result<Box<dyn Transport + Send>> {
    spec.parse::<PortSpec>()?.open()
}
