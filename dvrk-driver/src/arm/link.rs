//! The arm's view of the boards: one real-time block read, one real-time block write and one
//! quadlet write per board, sequentially (the `sequential-read-write` protocol).
//!
//! [`RtLink`] is what the IO loop needs; [`UdpLink`] implements it over UDP (Ethernet-only
//! topology, board *n* at base + n, port 1394) with the packet codec of [`crate::wire`], and
//! [`LossyLink`] wraps any link with seeded packet loss and a switch that kills it (fault
//! injection for tests). This is a small private adapter of the arm layer; the board layer's
//! transports (`crate::transport`) can implement [`RtLink`] too.
//!
//! No allocation after construction: buffers are owned by the link.

use crate::wire::eth::{ControlWord, CONTROL_LEN, EXTRA_LEN, UDP_PORT};
use crate::wire::packet::{node_id, Kind, Packet, Repr, Tcode, HOST_ETH_ID};
use crate::wire::CrcMode;
use std::net::{Ipv4Addr, SocketAddrV4, UdpSocket};
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::Arc;
use std::time::Duration;

/// Errors of one link transaction.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
pub enum LinkError {
    /// No matching answer within the receive timeout.
    #[error("board {board}: no answer within {timeout:?}")]
    Timeout {
        /// Board id.
        board: u8,
        /// Timeout used.
        timeout: Duration,
    },
    /// An answer arrived but is malformed or does not match the request.
    #[error("board {board}: bad response ({reason})")]
    BadResponse {
        /// Board id.
        board: u8,
        /// What was wrong.
        reason: &'static str,
    },
    /// The OS refused to send or receive.
    #[error("board {board}: {op}: {kind:?}")]
    Io {
        /// Board id.
        board: u8,
        /// Operation.
        op: &'static str,
        /// OS error kind.
        kind: std::io::ErrorKind,
    },
    /// The link was closed (fault injection or shutdown).
    #[error("link closed")]
    Closed,
}

/// Real-time access to a set of boards.
pub trait RtLink: Send {
    /// Block-reads `out.len()` bytes of board `board`'s real-time block (offset 0).
    ///
    /// # Errors
    /// [`LinkError`] when no valid answer arrives.
    fn read_block(&mut self, board: u8, out: &mut [u8]) -> Result<(), LinkError>;
    /// Block-writes `data` to board `board` at offset 0 (the real-time write).
    ///
    /// # Errors
    /// [`LinkError::Io`] or [`LinkError::Closed`]; writes are not acknowledged over Ethernet.
    fn write_block(&mut self, board: u8, data: &[u8]) -> Result<(), LinkError>;
    /// Writes one quadlet register of board `board`.
    ///
    /// # Errors
    /// As [`RtLink::write_block`].
    fn write_quadlet(&mut self, board: u8, addr: u16, value: u32) -> Result<(), LinkError>;
    /// Broadcast real-time write (the `srbw` protocol's write): `data` is the concatenation of
    /// every board's Rev 8+ block (each with its `id << 8 | len` header), sent once as a block
    /// write to node 0 at offset 0xFFFF_FFFF_0000 through board `via`; each board picks its
    /// own block.
    ///
    /// # Errors
    /// As [`RtLink::write_block`].
    fn write_broadcast(&mut self, via: u8, data: &[u8]) -> Result<(), LinkError>;
    /// Sets the receive timeout of reads.
    fn set_timeout(&mut self, timeout: Duration);
}

impl<L: RtLink + ?Sized> RtLink for Box<L> {
    fn read_block(&mut self, board: u8, out: &mut [u8]) -> Result<(), LinkError> {
        (**self).read_block(board, out)
    }
    fn write_block(&mut self, board: u8, data: &[u8]) -> Result<(), LinkError> {
        (**self).write_block(board, data)
    }
    fn write_quadlet(&mut self, board: u8, addr: u16, value: u32) -> Result<(), LinkError> {
        (**self).write_quadlet(board, addr, value)
    }
    fn write_broadcast(&mut self, via: u8, data: &[u8]) -> Result<(), LinkError> {
        (**self).write_broadcast(via, data)
    }
    fn set_timeout(&mut self, timeout: Duration) {
        (**self).set_timeout(timeout)
    }
}

const BUF: usize = 2048 + 64;

/// [`RtLink`] over UDP to Ethernet-only boards at `base + id`:1394 (`dvrk-protocol.md` §1.5).
#[derive(Debug)]
pub struct UdpLink {
    sock: UdpSocket,
    base: Ipv4Addr,
    port: u16,
    tl: u8,
    timeout: Duration,
    tx: Vec<u8>,
    rx: Vec<u8>,
}

impl UdpLink {
    /// Opens an ephemeral UDP socket talking to boards at `base + id` on `port` (1394 on real
    /// boards).
    ///
    /// # Errors
    /// The socket cannot be bound.
    pub fn new(base: Ipv4Addr, port: u16) -> std::io::Result<Self> {
        let sock = UdpSocket::bind(SocketAddrV4::new(Ipv4Addr::UNSPECIFIED, 0))?;
        let timeout = Duration::from_millis(2);
        sock.set_read_timeout(Some(timeout))?;
        Ok(Self {
            sock,
            base,
            port,
            tl: 0,
            timeout,
            tx: vec![0; BUF],
            rx: vec![0; BUF],
        })
    }

    /// Boards at `base + id`, port 1394.
    ///
    /// # Errors
    /// As [`UdpLink::new`].
    pub fn boards_at(base: Ipv4Addr) -> std::io::Result<Self> {
        Self::new(base, UDP_PORT)
    }

    fn addr(&self, board: u8) -> SocketAddrV4 {
        let o = self.base.octets();
        SocketAddrV4::new(
            Ipv4Addr::new(o[0], o[1], o[2], o[3].wrapping_add(board)),
            self.port,
        )
    }

    fn next_tl(&mut self) -> u8 {
        self.tl = (self.tl + 1) & 0x3F;
        self.tl
    }

    fn send(&mut self, board: u8, kind: Kind<'_>) -> Result<u8, LinkError> {
        self.send_to_node(board, board, kind)
    }

    fn send_to_node(&mut self, board: u8, node: u8, kind: Kind<'_>) -> Result<u8, LinkError> {
        let tl = self.next_tl();
        let repr = Repr::request(node_id(node), HOST_ETH_ID, tl, kind);
        ControlWord::new(true)
            .emit(&mut self.tx[..CONTROL_LEN])
            .map_err(|_| LinkError::BadResponse {
                board,
                reason: "control word",
            })?;
        let n = repr
            .emit(&mut self.tx[CONTROL_LEN..], CrcMode::Full)
            .map_err(|_| LinkError::BadResponse {
                board,
                reason: "request too large",
            })?;
        let to = self.addr(board);
        self.sock
            .send_to(&self.tx[..CONTROL_LEN + n], to)
            .map_err(|e| LinkError::Io {
                board,
                op: "send",
                kind: e.kind(),
            })?;
        Ok(tl)
    }
}

impl RtLink for UdpLink {
    fn read_block(&mut self, board: u8, out: &mut [u8]) -> Result<(), LinkError> {
        let tl = self.send(
            board,
            Kind::BlockRead {
                offset: 0,
                len: out.len() as u16,
            },
        )?;
        let from = self.addr(board);
        // drain stale answers (late responses to earlier, timed-out reads) until ours arrives
        for _ in 0..8 {
            let (n, peer) = match self.sock.recv_from(&mut self.rx) {
                Ok(v) => v,
                Err(e)
                    if matches!(
                        e.kind(),
                        std::io::ErrorKind::WouldBlock | std::io::ErrorKind::TimedOut
                    ) =>
                {
                    return Err(LinkError::Timeout {
                        board,
                        timeout: self.timeout,
                    })
                }
                Err(e) => {
                    return Err(LinkError::Io {
                        board,
                        op: "recv",
                        kind: e.kind(),
                    })
                }
            };
            if peer != std::net::SocketAddr::V4(from) || n < EXTRA_LEN {
                continue;
            }
            let Ok(p) = Packet::new_checked(&self.rx[..n - EXTRA_LEN]) else {
                continue;
            };
            if p.tl() != tl || p.tcode() != Tcode::BlockResponse {
                continue;
            }
            let data = p.data();
            if data.len() != out.len() {
                return Err(LinkError::BadResponse {
                    board,
                    reason: "block length",
                });
            }
            out.copy_from_slice(data);
            return Ok(());
        }
        Err(LinkError::BadResponse {
            board,
            reason: "no matching response",
        })
    }

    fn write_block(&mut self, board: u8, data: &[u8]) -> Result<(), LinkError> {
        self.send(board, Kind::BlockWrite { offset: 0, data })
            .map(|_| ())
    }

    fn write_quadlet(&mut self, board: u8, addr: u16, value: u32) -> Result<(), LinkError> {
        self.send(
            board,
            Kind::QuadWrite {
                offset: addr as u64,
                data: value,
            },
        )
        .map(|_| ())
    }

    fn write_broadcast(&mut self, via: u8, data: &[u8]) -> Result<(), LinkError> {
        self.send_to_node(
            via,
            0,
            Kind::BlockWrite {
                offset: crate::wire::regs::BROADCAST_WRITE,
                data,
            },
        )
        .map(|_| ())
    }

    fn set_timeout(&mut self, timeout: Duration) {
        let t = timeout.max(Duration::from_micros(100));
        if self.sock.set_read_timeout(Some(t)).is_ok() {
            self.timeout = t;
        }
    }
}

/// Wraps a link: drops each request with probability `loss` (seeded, deterministic) and fails
/// every operation once [`LinkSwitch::kill`] is called. A dropped read behaves as a lost packet:
/// the read times out.
#[derive(Debug)]
pub struct LossyLink<L> {
    inner: L,
    loss: f64,
    state: u64,
    switch: LinkSwitch,
    /// Requests dropped so far.
    pub dropped: u64,
}

/// Kills a [`LossyLink`] from another thread.
#[derive(Debug, Clone, Default)]
pub struct LinkSwitch(Arc<AtomicBool>);

impl LinkSwitch {
    /// A live switch.
    pub fn new() -> Self {
        Self::default()
    }
    /// From now on every operation of the link fails with [`LinkError::Closed`].
    pub fn kill(&self) {
        self.0.store(true, Ordering::SeqCst);
    }
    /// Whether the link was killed.
    pub fn is_killed(&self) -> bool {
        self.0.load(Ordering::SeqCst)
    }
}

impl<L: RtLink> LossyLink<L> {
    /// Wraps `inner` with loss probability `loss` in [0, 1] and RNG `seed`.
    pub fn new(inner: L, loss: f64, seed: u64) -> Self {
        Self {
            inner,
            loss: loss.clamp(0.0, 1.0),
            state: seed ^ 0x9E37_79B9_7F4A_7C15,
            switch: LinkSwitch::new(),
            dropped: 0,
        }
    }
    /// The switch that kills this link.
    pub fn switch(&self) -> LinkSwitch {
        self.switch.clone()
    }
    fn drop_now(&mut self) -> bool {
        // splitmix64
        self.state = self.state.wrapping_add(0x9E37_79B9_7F4A_7C15);
        let mut z = self.state;
        z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
        z ^= z >> 31;
        let u = (z >> 11) as f64 / (1u64 << 53) as f64;
        let d = u < self.loss;
        if d {
            self.dropped += 1;
        }
        d
    }
}

impl<L: RtLink> RtLink for LossyLink<L> {
    fn read_block(&mut self, board: u8, out: &mut [u8]) -> Result<(), LinkError> {
        if self.switch.is_killed() {
            return Err(LinkError::Closed);
        }
        if self.drop_now() {
            return Err(LinkError::Timeout {
                board,
                timeout: Duration::ZERO,
            });
        }
        self.inner.read_block(board, out)
    }
    fn write_block(&mut self, board: u8, data: &[u8]) -> Result<(), LinkError> {
        if self.switch.is_killed() {
            return Err(LinkError::Closed);
        }
        if self.drop_now() {
            return Ok(());
        }
        self.inner.write_block(board, data)
    }
    fn write_quadlet(&mut self, board: u8, addr: u16, value: u32) -> Result<(), LinkError> {
        if self.switch.is_killed() {
            return Err(LinkError::Closed);
        }
        if self.drop_now() {
            return Ok(());
        }
        self.inner.write_quadlet(board, addr, value)
    }
    fn write_broadcast(&mut self, via: u8, data: &[u8]) -> Result<(), LinkError> {
        if self.switch.is_killed() {
            return Err(LinkError::Closed);
        }
        if self.drop_now() {
            return Ok(());
        }
        self.inner.write_broadcast(via, data)
    }
    fn set_timeout(&mut self, timeout: Duration) {
        self.inner.set_timeout(timeout)
    }
}
