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
    /// Starts the real-time block read of `len` bytes of board `board` without waiting for
    /// the answer; [`RtLink::finish_read`] collects it. Starting the reads of every board
    /// before collecting any costs one round trip per cycle instead of one per board. Links
    /// that do not pipeline keep this default, which does nothing.
    ///
    /// # Errors
    /// As [`RtLink::write_block`]; the read is then done in full by `finish_read`.
    fn start_read(&mut self, board: u8, len: usize) -> Result<(), LinkError> {
        let _ = (board, len);
        Ok(())
    }
    /// Completes the read of board `board` started by [`RtLink::start_read`] into `out`, or
    /// does a whole [`RtLink::read_block`] when none was started (the default).
    ///
    /// # Errors
    /// As [`RtLink::read_block`].
    fn finish_read(&mut self, board: u8, out: &mut [u8]) -> Result<(), LinkError> {
        self.read_block(board, out)
    }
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
    fn start_read(&mut self, board: u8, len: usize) -> Result<(), LinkError> {
        (**self).start_read(board, len)
    }
    fn finish_read(&mut self, board: u8, out: &mut [u8]) -> Result<(), LinkError> {
        (**self).finish_read(board, out)
    }
}

const BUF: usize = 2048 + 64;

/// Reads in flight at once (one per board).
const MAX_PENDING: usize = 16;

/// A read started by [`RtLink::start_read`] whose answer was not collected yet.
#[derive(Debug)]
struct Pending {
    /// Board, or `None` for a free slot.
    board: Option<u8>,
    tl: u8,
    len: usize,
    /// The answer arrived (while another read was being collected) and is in `data`.
    done: bool,
    data: Vec<u8>,
}

/// [`RtLink`] over UDP to Ethernet-only boards at `base + id`:1394 (`dvrk-protocol.md` §1.5).
///
/// Pipelines the real-time reads ([`RtLink::start_read`]): every board's request goes out
/// before the first answer is awaited; answers are matched on peer address, transaction label,
/// tcode and length, whatever order they arrive in. Anything else is dropped and counted
/// ([`UdpLink::rejected`]).
#[derive(Debug)]
pub struct UdpLink {
    sock: UdpSocket,
    base: Ipv4Addr,
    port: u16,
    tl: u8,
    timeout: Duration,
    tx: Vec<u8>,
    rx: Vec<u8>,
    pending: Vec<Pending>,
    rejected: u64,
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
            pending: (0..MAX_PENDING)
                .map(|_| Pending {
                    board: None,
                    tl: 0,
                    len: 0,
                    done: false,
                    data: vec![0; BUF],
                })
                .collect(),
            rejected: 0,
        })
    }

    /// Datagrams received that answered no outstanding read (late, foreign or malformed).
    pub fn rejected(&self) -> u64 {
        self.rejected
    }

    /// Index of the outstanding read whose answer `self.rx[..n]` from `peer` is, if any.
    fn match_pending(&self, n: usize, peer: std::net::SocketAddr) -> Option<usize> {
        if n < EXTRA_LEN {
            return None;
        }
        let p = Packet::new_checked(&self.rx[..n - EXTRA_LEN]).ok()?;
        if p.tcode() != Tcode::BlockResponse {
            return None;
        }
        let (tl, len) = (p.tl(), p.data().len());
        self.pending.iter().position(|e| {
            e.board.is_some_and(|b| {
                !e.done
                    && e.tl == tl
                    && e.len == len
                    && peer == std::net::SocketAddr::V4(self.addr(b))
            })
        })
    }

    /// Receives until the answer of pending read `k` arrives (answers of other pending reads
    /// are kept), then frees slot `k`.
    fn collect(&mut self, k: usize, board: u8, out: &mut [u8]) -> Result<(), LinkError> {
        let result = self.collect_inner(k, board, out);
        self.pending[k].board = None;
        self.pending[k].done = false;
        result
    }

    fn collect_inner(&mut self, k: usize, board: u8, out: &mut [u8]) -> Result<(), LinkError> {
        if self.pending[k].len != out.len() {
            return Err(LinkError::BadResponse {
                board,
                reason: "block length",
            });
        }
        // bounded: stale answers (late responses to earlier, timed-out reads) and the answers
        // of the other pending reads are taken until ours arrives
        for _ in 0..8 + MAX_PENDING {
            if self.pending[k].done {
                out.copy_from_slice(&self.pending[k].data[..out.len()]);
                return Ok(());
            }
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
            let Some(j) = self.match_pending(n, peer) else {
                self.rejected += 1;
                continue;
            };
            let Ok(p) = Packet::new_checked(&self.rx[..n - EXTRA_LEN]) else {
                continue;
            };
            let data = p.data();
            let len = data.len();
            if j == k {
                out.copy_from_slice(data);
                return Ok(());
            }
            let e = &mut self.pending[j];
            e.data[..len].copy_from_slice(data);
            e.done = true;
        }
        Err(LinkError::BadResponse {
            board,
            reason: "no matching response",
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
        self.start_read(board, out.len())?;
        self.finish_read(board, out)
    }

    fn start_read(&mut self, board: u8, len: usize) -> Result<(), LinkError> {
        // a read of this board still outstanding (never collected) is abandoned
        if let Some(e) = self.pending.iter_mut().find(|e| e.board == Some(board)) {
            e.board = None;
        }
        let Some(k) = self.pending.iter().position(|e| e.board.is_none()) else {
            return Err(LinkError::BadResponse {
                board,
                reason: "too many reads in flight",
            });
        };
        if len > BUF - 64 {
            return Err(LinkError::BadResponse {
                board,
                reason: "request too large",
            });
        }
        let tl = self.send(
            board,
            Kind::BlockRead {
                offset: 0,
                len: len as u16,
            },
        )?;
        let e = &mut self.pending[k];
        *e = Pending {
            board: Some(board),
            tl,
            len,
            done: false,
            data: std::mem::take(&mut e.data),
        };
        Ok(())
    }

    fn finish_read(&mut self, board: u8, out: &mut [u8]) -> Result<(), LinkError> {
        match self.pending.iter().position(|e| e.board == Some(board)) {
            Some(k) => self.collect(k, board, out),
            None => self.read_block(board, out),
        }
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
    /// Boards whose started read was dropped (bit = board id).
    dropped_reads: u32,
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
            dropped_reads: 0,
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
    fn start_read(&mut self, board: u8, len: usize) -> Result<(), LinkError> {
        if self.switch.is_killed() {
            return Err(LinkError::Closed);
        }
        let bit = 1u32 << (board & 31);
        if self.drop_now() {
            self.dropped_reads |= bit;
            return Ok(());
        }
        self.dropped_reads &= !bit;
        self.inner.start_read(board, len)
    }
    fn finish_read(&mut self, board: u8, out: &mut [u8]) -> Result<(), LinkError> {
        if self.switch.is_killed() {
            return Err(LinkError::Closed);
        }
        let bit = 1u32 << (board & 31);
        if self.dropped_reads & bit != 0 {
            self.dropped_reads &= !bit;
            return Err(LinkError::Timeout {
                board,
                timeout: Duration::ZERO,
            });
        }
        self.inner.finish_read(board, out)
    }
}
