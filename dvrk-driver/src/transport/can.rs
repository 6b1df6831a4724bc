//! CAN FD transport (`can:IFACE`): the same payloads, segmented ISO 15765-2 style.
//!
//! Written against the `embedded-can` non-blocking traits, so `socketcan` drives a real
//! interface ([`CanTransport::open_socketcan`]) and [`MemCanBus`] drives tests in memory.
//!
//! Addressing (11-bit ids): host → node *n* on `0x600 + n` (n = 63: broadcast), node *n* → host
//! on `0x700 + n`. Segmentation (CAN FD data up to 64 bytes):
//!
//! | PCI | bytes | meaning |
//! |---|---|---|
//! | single frame | `0L` + data (L ≤ 7) or `00 LL` + data (≤ 62) | whole message |
//! | first frame | `1H LL` + 62 data bytes | 12-bit total length |
//! | consecutive | `2N` + 63 data bytes | N = sequence 1, 2, …, 15, 0, … |
//! | flow control | `30 BS ST` (continue), `31` wait, `32` overflow | from the receiver |
//!
//! A physically addressed multi-frame message waits for the receiver's flow control (on the
//! reverse id) after the first frame; broadcast (`0x63F`) messages are sent without waiting,
//! and receivers must not answer them with flow control.

use super::{Dest, Error, Limits, PeerAddr, Received, Result, Transport};
use crate::wire::packet::{BROADCAST_NODE, MAX_BLOCK_DATA};
use embedded_can::{nb::Can, Frame, Id, StandardId};
use std::collections::VecDeque;
use std::sync::{Arc, Mutex};
use std::time::{Duration, Instant};

/// Base id of host → node requests.
pub const REQUEST_BASE: u16 = 0x600;
/// Base id of node → host responses.
pub const RESPONSE_BASE: u16 = 0x700;
/// Largest message the segmentation carries (12-bit length).
pub const MAX_MESSAGE: usize = 4095;
/// Data bytes of a CAN FD frame.
pub const FD_DATA: usize = 64;

/// Smallest valid CAN FD data length ≥ `n`.
pub const fn fd_len(n: usize) -> usize {
    match n {
        0..=8 => n,
        9..=12 => 12,
        13..=16 => 16,
        17..=20 => 20,
        21..=24 => 24,
        25..=32 => 32,
        33..=48 => 48,
        _ => 64,
    }
}

/// Id for host → `node`.
pub fn request_id(node: u8) -> Id {
    Id::Standard(StandardId::new(REQUEST_BASE | (node as u16 & 0x3F)).unwrap_or(StandardId::ZERO))
}

/// Id for `node` → host.
pub fn response_id(node: u8) -> Id {
    Id::Standard(StandardId::new(RESPONSE_BASE | (node as u16 & 0x3F)).unwrap_or(StandardId::ZERO))
}

/// Node of a response id (`0x700..=0x73F`), if it is one.
pub fn node_of_response(id: Id) -> Option<u8> {
    match id {
        Id::Standard(s) if s.as_raw() & 0x7C0 == RESPONSE_BASE => Some((s.as_raw() & 0x3F) as u8),
        _ => None,
    }
}

/// Node of a request id (`0x600..=0x63F`), if it is one.
pub fn node_of_request(id: Id) -> Option<u8> {
    match id {
        Id::Standard(s) if s.as_raw() & 0x7C0 == REQUEST_BASE => Some((s.as_raw() & 0x3F) as u8),
        _ => None,
    }
}

/// ISO 15765-2-style segmentation endpoint over any non-blocking CAN interface. Usable by a
/// host and by a board.
pub struct IsoTp<C: Can> {
    can: C,
    frame: [u8; FD_DATA],
    /// frames dropped because they did not fit the reassembly in progress
    pub dropped_frames: u64,
}

fn can_err<E>(_: E) -> Error {
    Error::Can("bus error")
}

impl<C: Can> IsoTp<C> {
    /// Wrap a CAN interface.
    pub fn new(can: C) -> Self {
        Self {
            can,
            frame: [0; FD_DATA],
            dropped_frames: 0,
        }
    }
    /// The interface.
    pub fn inner(&mut self) -> &mut C {
        &mut self.can
    }

    fn tx(&mut self, id: Id, len: usize) -> Result<()> {
        let n = fd_len(len);
        self.frame[len..n].fill(0xCC);
        let f = C::Frame::new(id, &self.frame[..n]).ok_or(Error::Can("frame rejected"))?;
        let deadline = Instant::now() + Duration::from_millis(100);
        loop {
            match self.can.transmit(&f) {
                Ok(_) => return Ok(()),
                Err(nb::Error::WouldBlock) if Instant::now() < deadline => std::thread::yield_now(),
                Err(nb::Error::WouldBlock) => return Err(Error::Can("transmit buffer full")),
                Err(nb::Error::Other(e)) => return Err(can_err(e)),
            }
        }
    }

    fn rx(&mut self, deadline: Instant) -> Result<Option<C::Frame>> {
        let mut spins = 0u32;
        loop {
            match self.can.receive() {
                Ok(f) => return Ok(Some(f)),
                Err(nb::Error::WouldBlock) => {
                    if Instant::now() >= deadline {
                        return Ok(None);
                    }
                    spins += 1;
                    if spins < 64 {
                        std::thread::yield_now();
                    } else {
                        std::thread::sleep(Duration::from_micros(20));
                    }
                }
                Err(nb::Error::Other(e)) => return Err(can_err(e)),
            }
        }
    }

    /// Send `data` on `id`. If `fc_from` is given and the message needs several frames, wait
    /// (up to `timeout`) for flow control on that id after the first frame and honour its
    /// block size.
    ///
    /// # Errors
    /// [`Error::TooLarge`] beyond 4095 bytes; [`Error::Timeout`] waiting for flow control;
    /// [`Error::Can`] on overflow or bus errors.
    pub fn send(
        &mut self,
        id: Id,
        fc_from: Option<Id>,
        data: &[u8],
        timeout: Duration,
    ) -> Result<()> {
        if data.len() > MAX_MESSAGE {
            return Err(Error::TooLarge {
                len: data.len(),
                max: MAX_MESSAGE,
            });
        }
        if (1..=7).contains(&data.len()) {
            self.frame[0] = data.len() as u8;
            self.frame[1..1 + data.len()].copy_from_slice(data);
            return self.tx(id, 1 + data.len());
        }
        if data.len() <= FD_DATA - 2 {
            self.frame[0] = 0;
            self.frame[1] = data.len() as u8;
            self.frame[2..2 + data.len()].copy_from_slice(data);
            return self.tx(id, 2 + data.len());
        }
        self.frame[0] = 0x10 | (data.len() >> 8) as u8;
        self.frame[1] = data.len() as u8;
        self.frame[2..FD_DATA].copy_from_slice(&data[..FD_DATA - 2]);
        self.tx(id, FD_DATA)?;
        let deadline = Instant::now() + timeout;
        let mut at = FD_DATA - 2;
        let mut sn = 1u8;
        let mut budget = self.await_fc(fc_from, deadline)?;
        while at < data.len() {
            if budget == Some(0) {
                budget = self.await_fc(fc_from, deadline)?;
            }
            let n = (data.len() - at).min(FD_DATA - 1);
            self.frame[0] = 0x20 | (sn & 0xF);
            self.frame[1..1 + n].copy_from_slice(&data[at..at + n]);
            self.tx(id, 1 + n)?;
            at += n;
            sn = sn.wrapping_add(1);
            if let Some(b) = budget.as_mut() {
                *b -= 1;
            }
        }
        Ok(())
    }

    /// Wait for a flow-control frame; returns the block budget (None = unlimited).
    fn await_fc(&mut self, fc_from: Option<Id>, deadline: Instant) -> Result<Option<u32>> {
        let Some(fc_id) = fc_from else {
            return Ok(None);
        };
        loop {
            let Some(f) = self.rx(deadline)? else {
                return Err(Error::Timeout(Duration::ZERO));
            };
            let d = f.data();
            if f.id() != fc_id || d.is_empty() || d[0] >> 4 != 3 {
                self.dropped_frames += 1;
                continue;
            }
            match d[0] & 0xF {
                0 => {
                    let bs = d.get(1).copied().unwrap_or(0);
                    return Ok((bs != 0).then_some(bs as u32));
                }
                1 => continue, // wait
                _ => return Err(Error::Can("receiver overflow")),
            }
        }
    }

    /// Receive one message into `buf`. `accept(id)` returns `Some(fc_id)` for ids to accept,
    /// with `fc_id` = where to send flow control (None: none, e.g. broadcast). Returns
    /// (length, id).
    ///
    /// # Errors
    /// [`Error::Timeout`] when no complete message arrives in time; [`Error::Can`].
    pub fn recv(
        &mut self,
        buf: &mut [u8],
        timeout: Duration,
        accept: impl Fn(Id) -> Option<Option<Id>>,
    ) -> Result<(usize, Id)> {
        let deadline = Instant::now() + timeout;
        // reassembly state: (id, total, received, next sn)
        let mut asm: Option<(Id, usize, usize, u8)> = None;
        loop {
            let Some(f) = self.rx(deadline)? else {
                return Err(Error::Timeout(timeout));
            };
            let id = f.id();
            let Some(fc) = accept(id) else {
                continue;
            };
            let d = f.data();
            if d.is_empty() {
                self.dropped_frames += 1;
                continue;
            }
            match d[0] >> 4 {
                0 => {
                    let (len, at) = if d[0] & 0xF != 0 {
                        ((d[0] & 0xF) as usize, 1)
                    } else if d.len() >= 2 {
                        (d[1] as usize, 2)
                    } else {
                        self.dropped_frames += 1;
                        continue;
                    };
                    if at + len > d.len() || len > buf.len() {
                        self.dropped_frames += 1;
                        continue;
                    }
                    buf[..len].copy_from_slice(&d[at..at + len]);
                    return Ok((len, id));
                }
                1 => {
                    if d.len() < FD_DATA {
                        self.dropped_frames += 1;
                        continue;
                    }
                    let total = (((d[0] & 0xF) as usize) << 8) | d[1] as usize;
                    if total <= FD_DATA - 2 || total > buf.len() {
                        if let Some(fc) = fc {
                            self.frame[..3].copy_from_slice(&[0x32, 0, 0]);
                            self.tx(fc, 3)?;
                        }
                        self.dropped_frames += 1;
                        continue;
                    }
                    buf[..FD_DATA - 2].copy_from_slice(&d[2..FD_DATA]);
                    asm = Some((id, total, FD_DATA - 2, 1));
                    if let Some(fc) = fc {
                        self.frame[..3].copy_from_slice(&[0x30, 0, 0]);
                        self.tx(fc, 3)?;
                    }
                }
                2 => {
                    let Some((aid, total, got, sn)) = asm else {
                        self.dropped_frames += 1;
                        continue;
                    };
                    if aid != id || d[0] & 0xF != sn & 0xF {
                        // wrong sender or lost frame: abandon the message
                        self.dropped_frames += 1;
                        asm = None;
                        continue;
                    }
                    let n = (total - got).min(d.len() - 1);
                    buf[got..got + n].copy_from_slice(&d[1..1 + n]);
                    let got = got + n;
                    if got == total {
                        return Ok((total, id));
                    }
                    asm = Some((aid, total, got, sn.wrapping_add(1)));
                }
                _ => {
                    self.dropped_frames += 1;
                }
            }
        }
    }
}

/// Host-side CAN transport.
pub struct CanTransport<C: Can> {
    tp: IsoTp<C>,
    name: String,
    fc_timeout: Duration,
}

impl<C: Can> CanTransport<C> {
    /// Wrap a CAN FD interface.
    pub fn new(can: C, name: &str) -> Self {
        Self {
            tp: IsoTp::new(can),
            name: name.to_string(),
            fc_timeout: Duration::from_millis(20),
        }
    }
    /// The segmentation endpoint.
    pub fn isotp(&mut self) -> &mut IsoTp<C> {
        &mut self.tp
    }
}

impl CanTransport<socketcan::CanFdSocket> {
    /// Open a CAN FD socket on `ifname` through `socketcan`.
    ///
    /// # Errors
    /// [`Error::Unavailable`] when the kernel has no AF_CAN or the interface is missing.
    pub fn open_socketcan(ifname: &str) -> Result<Self> {
        use socketcan::Socket;
        let s = socketcan::CanFdSocket::open(ifname).map_err(|source| Error::Unavailable {
            what: "SocketCAN (AF_CAN)",
            source,
        })?;
        s.set_nonblocking(true).map_err(|source| Error::Io {
            op: "CAN nonblocking",
            source,
        })?;
        Ok(Self::new(s, &format!("can:{ifname}")))
    }
}

impl<C: Can> Transport for CanTransport<C> {
    fn send(&mut self, dest: Dest, payload: &[u8]) -> Result<()> {
        let (id, fc) = match dest {
            Dest::Node(n) if n != BROADCAST_NODE => (request_id(n), Some(response_id(n))),
            _ => (request_id(BROADCAST_NODE), None),
        };
        self.tp.send(id, fc, payload, self.fc_timeout)
    }

    fn recv(&mut self, buf: &mut [u8], timeout: Duration) -> Result<Received> {
        let (len, id) = self.tp.recv(buf, timeout, |id| {
            node_of_response(id).map(|n| Some(request_id(n)))
        })?;
        let node = node_of_response(id).unwrap_or(BROADCAST_NODE);
        Ok(Received {
            len,
            peer: PeerAddr::Can(node),
        })
    }

    fn expected_peer(&self, dest: Dest) -> Option<PeerAddr> {
        match dest {
            Dest::Node(n) if n != BROADCAST_NODE => Some(PeerAddr::Can(n)),
            _ => None,
        }
    }

    fn limits(&self) -> Limits {
        Limits {
            max_read: MAX_BLOCK_DATA,
            max_write: MAX_BLOCK_DATA,
        }
    }

    fn describe(&self) -> String {
        self.name.clone()
    }

    fn pipelines(&self) -> bool {
        // a board's segmented answer waits for the host's flow control: one at a time
        false
    }
}

/// A CAN FD frame of the in-memory bus.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct MemFrame {
    id: Id,
    len: u8,
    data: [u8; FD_DATA],
}

impl Frame for MemFrame {
    fn new(id: impl Into<Id>, data: &[u8]) -> Option<Self> {
        if data.len() > FD_DATA || fd_len(data.len()) != data.len() {
            return None;
        }
        let mut d = [0; FD_DATA];
        d[..data.len()].copy_from_slice(data);
        Some(Self {
            id: id.into(),
            len: data.len() as u8,
            data: d,
        })
    }
    fn new_remote(_id: impl Into<Id>, _dlc: usize) -> Option<Self> {
        None
    }
    fn is_extended(&self) -> bool {
        matches!(self.id, Id::Extended(_))
    }
    fn is_remote_frame(&self) -> bool {
        false
    }
    fn id(&self) -> Id {
        self.id
    }
    fn dlc(&self) -> usize {
        self.len as usize
    }
    fn data(&self) -> &[u8] {
        &self.data[..self.len as usize]
    }
}

/// Error type of the in-memory bus (it never fails).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct MemCanError;

impl embedded_can::Error for MemCanError {
    fn kind(&self) -> embedded_can::ErrorKind {
        embedded_can::ErrorKind::Other
    }
}

#[derive(Default)]
struct BusInner {
    queues: Vec<VecDeque<MemFrame>>,
}

/// An in-memory CAN FD bus: every frame a node transmits is delivered to every other node.
#[derive(Clone, Default)]
pub struct MemCanBus {
    inner: Arc<Mutex<BusInner>>,
}

impl MemCanBus {
    /// A new, empty bus.
    pub fn new() -> Self {
        Self::default()
    }
    /// Attach a node.
    pub fn node(&self) -> MemCanNode {
        let mut g = self.inner.lock().unwrap_or_else(|e| e.into_inner());
        g.queues.push(VecDeque::with_capacity(256));
        MemCanNode {
            bus: self.clone(),
            index: g.queues.len() - 1,
        }
    }
}

/// One node on a [`MemCanBus`]; implements `embedded_can::nb::Can`.
#[derive(Clone)]
pub struct MemCanNode {
    bus: MemCanBus,
    index: usize,
}

impl Can for MemCanNode {
    type Frame = MemFrame;
    type Error = MemCanError;
    fn transmit(&mut self, frame: &MemFrame) -> nb::Result<Option<MemFrame>, MemCanError> {
        let mut g = self.bus.inner.lock().unwrap_or_else(|e| e.into_inner());
        for (i, q) in g.queues.iter_mut().enumerate() {
            if i != self.index {
                q.push_back(*frame);
            }
        }
        Ok(None)
    }
    fn receive(&mut self) -> nb::Result<MemFrame, MemCanError> {
        let mut g = self.bus.inner.lock().unwrap_or_else(|e| e.into_inner());
        g.queues
            .get_mut(self.index)
            .and_then(|q| q.pop_front())
            .ok_or(nb::Error::WouldBlock)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn segmentation_roundtrip_all_sizes() {
        let bus = MemCanBus::new();
        let mut a = IsoTp::new(bus.node());
        let mut b = IsoTp::new(bus.node());
        for len in [0usize, 1, 7, 8, 62, 63, 64, 127, 128, 500, 2060] {
            let data: Vec<u8> = (0..len).map(|i| (i * 7 + len) as u8).collect();
            // no flow control wait (broadcast style), so one thread suffices
            a.send(request_id(63), None, &data, Duration::from_millis(10))
                .unwrap();
            let mut buf = vec![0u8; 4096];
            let (n, id) = b
                .recv(&mut buf, Duration::from_millis(100), |id| {
                    node_of_request(id).map(|_| None)
                })
                .unwrap();
            assert_eq!(id, request_id(63));
            assert_eq!(&buf[..n], &data[..], "len {len}");
        }
    }

    #[test]
    fn flow_control_between_threads() {
        let bus = MemCanBus::new();
        let mut host = IsoTp::new(bus.node());
        let mut board = IsoTp::new(bus.node());
        let data: Vec<u8> = (0..1000u32).map(|i| i as u8).collect();
        let expect = data.clone();
        let t = std::thread::spawn(move || {
            let mut buf = vec![0u8; 4096];
            let (n, _) = board
                .recv(&mut buf, Duration::from_secs(2), |id| {
                    node_of_request(id).map(|n| Some(response_id(n)))
                })
                .unwrap();
            assert_eq!(&buf[..n], &expect[..]);
        });
        host.send(
            request_id(2),
            Some(response_id(2)),
            &data,
            Duration::from_secs(2),
        )
        .unwrap();
        t.join().unwrap();
    }

    #[test]
    fn lost_consecutive_frame_abandons_message() {
        let bus = MemCanBus::new();
        let mut a = IsoTp::new(bus.node());
        let mut rxn = bus.node();
        let mut b_frames = Vec::new();
        let data = [0x5Au8; 200];
        a.send(request_id(63), None, &data, Duration::from_millis(10))
            .unwrap();
        while let Ok(f) = rxn.receive() {
            b_frames.push(f);
        }
        assert_eq!(b_frames.len(), 4);
        // replay without the second frame to a fresh receiver
        let bus2 = MemCanBus::new();
        let mut tx2 = bus2.node();
        let mut b = IsoTp::new(bus2.node());
        for (i, f) in b_frames.iter().enumerate() {
            if i != 1 {
                tx2.transmit(f).unwrap();
            }
        }
        let mut buf = [0u8; 512];
        assert!(b
            .recv(&mut buf, Duration::from_millis(20), |_| Some(None))
            .is_err());
        assert!(b.dropped_frames >= 1);
    }
}
