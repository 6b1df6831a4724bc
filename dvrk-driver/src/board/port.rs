//! The request/response matcher [`Port`]: owns a [`Transport`], assigns transaction labels,
//! sends requests, and accepts only the response whose tl, tcode, source node, length,
//! destination and peer address match; everything else is rejected and counted in
//! [`PortStats`].
//!
//! Reads can be pipelined: [`Port::start_read_block`] sends a block read without waiting and
//! returns an [`InFlight`]; [`Port::await_all`] then collects the answers of every request in
//! flight, in whatever order they arrive (one round trip for all boards of a cycle). Fixed
//! buffers: no allocation per transaction.
//!
//! On a virtual clock ([`Port::set_virtual_time`]) no time passes while the host waits, so an
//! answer a fault-injecting wrapper dropped or holds for later ([`Transport::withheld`]) cannot
//! arrive during the wait: the port gives up on it at once instead of waiting for the timeout.
//!
//! ```
//! use dvrk_driver::board::port::Port;
//! use dvrk_driver::transport::{mem::{MemTransport, Responder}, Dest, PeerAddr};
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

use crate::transport::{Dest, Error, PeerAddr, Result, Topology, Transport};
use crate::wire::{
    eth::{self, ControlWord, Extra, CONTROL_LEN, EXTRA_LEN},
    packet::{self, node_of, Kind, Packet, Rcode, Repr, Tcode, BROADCAST_NODE},
    CrcMode,
};
use std::time::{Duration, Instant};

/// Counters of a [`Port`]: what was sent, accepted, and rejected (by reason).
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct PortStats {
    /// requests sent
    pub requests: u64,
    /// responses accepted
    pub accepted: u64,
    /// transactions that timed out
    pub timeouts: u64,
    /// responses rejected for a transaction label no request in flight has (stale: the
    /// answer to a request given up on, a duplicate, or foreign traffic)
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
    /// answers given up on at once because the transport had dropped or held them
    /// ([`Transport::withheld`], virtual clock only); not counted in `timeouts`
    pub lost: u64,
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

/// What became of a request awaited by [`Port::await_all`].
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum FlightState {
    /// no answer yet
    Pending,
    /// answered and accepted
    Done,
    /// the board answered with only the extra bytes: it dropped the request
    Dropped {
        /// extra byte 0
        flags: u8,
    },
    /// answered with a response code other than complete
    Failed(Rcode),
    /// given up on at once: the transport dropped or holds the request or its answer (virtual
    /// clock only, see [`Port::set_virtual_time`])
    Lost,
    /// no acceptable answer before the timeout
    TimedOut,
}

/// A request sent whose answer is awaited (see [`Port::start_read_block`]).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct InFlight {
    /// where the request went (the answer must come from there)
    pub dest: Dest,
    /// its transaction label
    pub tl: u8,
    /// what the answer must look like
    pub expect: Expect,
    /// what became of it
    pub state: FlightState,
}

impl InFlight {
    /// A pending request sent to `dest` with label `tl`.
    pub fn new(dest: Dest, tl: u8, expect: Expect) -> Self {
        Self {
            dest,
            tl,
            expect,
            state: FlightState::Pending,
        }
    }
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
    virtual_time: bool,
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
            virtual_time: false,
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
    /// Virtual clock: no time passes while the host waits, so answers the transport reports
    /// withheld ([`Transport::withheld`]) are given up on at once (counted in
    /// [`PortStats::lost`]) instead of after the timeout. Off by default.
    pub fn set_virtual_time(&mut self, on: bool) {
        self.virtual_time = on;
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
        let mut flight = [InFlight::new(dest, tl, expect)];
        let mut f = Some(on_match);
        let mut out = None;
        self.await_all(&mut flight, |_, p| {
            if let Some(f) = f.take() {
                out = Some(f(p));
            }
        })?;
        match (flight[0].state, out) {
            (FlightState::Done, Some(r)) => Ok(r),
            (FlightState::Dropped { flags }, _) => Err(Error::Dropped { flags }),
            (FlightState::Failed(rc), _) => Err(Error::Rcode(rc)),
            _ => Err(Error::Timeout(self.timeout)),
        }
    }

    /// Start a block read of `len` bytes of `node` at `addr` without waiting for the answer;
    /// collect it (with the others in flight) with [`Port::await_all`].
    ///
    /// # Errors
    /// [`Error::TooLarge`] beyond the transport limit; wire and transport send errors.
    pub fn start_read_block(&mut self, node: u8, addr: u64, len: usize) -> Result<InFlight> {
        let max = self.transport.limits().max_read;
        if len > max {
            return Err(Error::TooLarge { len, max });
        }
        let dest = Self::dest_for(node);
        let tl = self.send_only(
            dest,
            node,
            Kind::BlockRead {
                offset: addr,
                len: len as u16,
            },
        )?;
        Ok(InFlight::new(
            dest,
            tl,
            Expect {
                tcode: Tcode::BlockResponse,
                node: (node != BROADCAST_NODE).then_some(node),
                len,
            },
        ))
    }

    /// Receive until every request of `flights` still [`FlightState::Pending`] is answered,
    /// given up on (virtual clock: [`Port::set_virtual_time`]) or the port's timeout passed
    /// (measured from this call). Answers are matched by transaction label, then checked as
    /// in [`Port::transact`]; `on_match(i, response)` sees each accepted answer of
    /// `flights[i]` (the 1394 response bytes, borrowed from the port's buffer). Each flight
    /// ends in its own state; returns how many ended [`FlightState::Done`].
    ///
    /// # Errors
    /// Transport receive errors other than a timeout (the flights then stay as they were).
    pub fn await_all(
        &mut self,
        flights: &mut [InFlight],
        mut on_match: impl FnMut(usize, &[u8]),
    ) -> Result<usize> {
        let deadline = Instant::now() + self.timeout;
        loop {
            if self.virtual_time {
                let w = self.transport.withheld();
                let gone = w.lost | w.delayed;
                if gone != 0 {
                    for f in flights.iter_mut() {
                        if f.state == FlightState::Pending && gone & (1 << f.tl) != 0 {
                            f.state = FlightState::Lost;
                            self.stats.lost += 1;
                        }
                    }
                }
            }
            if !flights.iter().any(|f| f.state == FlightState::Pending) {
                break;
            }
            let now = Instant::now();
            let got = if now >= deadline {
                Err(Error::Timeout(self.timeout))
            } else {
                self.transport.recv(&mut self.rx[..], deadline - now)
            };
            let got = match got {
                Ok(g) => g,
                Err(Error::Timeout(_)) => {
                    for f in flights.iter_mut() {
                        if f.state == FlightState::Pending {
                            f.state = FlightState::TimedOut;
                            self.stats.timeouts += 1;
                        }
                    }
                    break;
                }
                // a wrapper dropped or delayed what came: look at what it withholds again
                Err(Error::Withheld) => continue,
                Err(e) => return Err(e),
            };
            let len = got.len.min(self.rx.len());
            let payload = &self.rx[..len];
            // the flight this answer can be for: same label (a drop notice has none: the one
            // pending flight whose peer sent it)
            let k = match eth::split_response(payload) {
                Ok(([], _)) => flights.iter().position(|f| {
                    f.state == FlightState::Pending
                        && self.transport.expected_peer(f.dest) == Some(got.peer)
                }),
                Ok((pkt, _)) => match Packet::new_checked(pkt) {
                    Ok(p) => {
                        let tl = p.tl();
                        let k = flights
                            .iter()
                            .position(|f| f.state == FlightState::Pending && f.tl == tl);
                        if k.is_none() {
                            self.stats.rejected_tl += 1;
                            continue;
                        }
                        k
                    }
                    Err(_) => None,
                },
                Err(_) => None,
            };
            let Some(k) = k else {
                self.stats.rejected_malformed += 1;
                continue;
            };
            let f = flights[k];
            let peer_ok = self.transport.expected_peer(f.dest);
            match self.check(payload, got.peer, peer_ok, f.tl, f.expect) {
                Verdict::Accept(extra, plen) => {
                    self.stats.accepted += 1;
                    self.last_extra = extra;
                    // every answer carries the boards' FireWire bus generation: keep the copy
                    // that forwarded requests must carry current (bridge topology)
                    self.control.fw_bus_generation = extra.fw_bus_generation;
                    let rc = Packet::new_unchecked(&self.rx[..plen]).rcode();
                    if rc == Rcode::Complete {
                        flights[k].state = FlightState::Done;
                        on_match(k, &self.rx[..plen]);
                    } else {
                        flights[k].state = FlightState::Failed(rc);
                    }
                }
                Verdict::Dropped(extra) => {
                    self.stats.dropped_by_board += 1;
                    self.control.fw_bus_generation = extra.fw_bus_generation;
                    flights[k].state = FlightState::Dropped { flags: extra.flags };
                }
                Verdict::Reject(r) => self.count(r),
            }
        }
        Ok(flights
            .iter()
            .filter(|f| f.state == FlightState::Done)
            .count())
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
