//! In-memory transport: requests are handed synchronously to a [`Responder`] (a simulated or
//! fake board set living in the same process); its replies are queued for `recv`.
//!
//! Reply buffers are recycled, so after warm-up a transaction does not allocate.

use super::{Dest, Error, Limits, PeerAddr, Received, Result, Transport};
use crate::wire::packet::MAX_BLOCK_DATA;
use std::collections::VecDeque;
use std::time::Duration;

/// Something that answers host payloads in-process (the board side of [`MemTransport`]).
pub trait Responder {
    /// Handle one host payload (control word + 1394 request) sent to `dest`; call `reply` once
    /// per response payload (1394 response + 8 extra bytes), giving the responding board's
    /// address.
    fn handle(&mut self, dest: Dest, payload: &[u8], reply: &mut dyn FnMut(PeerAddr, &[u8]));
}

impl<R: Responder + ?Sized> Responder for &mut R {
    fn handle(&mut self, dest: Dest, payload: &[u8], reply: &mut dyn FnMut(PeerAddr, &[u8])) {
        (**self).handle(dest, payload, reply)
    }
}

impl<R: Responder + ?Sized> Responder for Box<R> {
    fn handle(&mut self, dest: Dest, payload: &[u8], reply: &mut dyn FnMut(PeerAddr, &[u8])) {
        (**self).handle(dest, payload, reply)
    }
}

/// In-process transport over a [`Responder`].
pub struct MemTransport<R: Responder> {
    responder: R,
    queue: VecDeque<(PeerAddr, Vec<u8>)>,
    free: Vec<Vec<u8>>,
}

impl<R: Responder> MemTransport<R> {
    /// Wrap a responder.
    pub fn new(responder: R) -> Self {
        Self {
            responder,
            queue: VecDeque::with_capacity(64),
            free: Vec::with_capacity(64),
        }
    }
    /// The responder.
    pub fn responder(&self) -> &R {
        &self.responder
    }
    /// The responder, mutably.
    pub fn responder_mut(&mut self) -> &mut R {
        &mut self.responder
    }
    /// Queue a payload as if it had arrived from `peer` (tests: spoofing, stale replies).
    pub fn inject(&mut self, peer: PeerAddr, payload: &[u8]) {
        let mut v = self.free.pop().unwrap_or_default();
        v.clear();
        v.extend_from_slice(payload);
        self.queue.push_back((peer, v));
    }
    /// Replies waiting to be received.
    pub fn pending(&self) -> usize {
        self.queue.len()
    }
}

impl<R: Responder> Transport for MemTransport<R> {
    fn send(&mut self, dest: Dest, payload: &[u8]) -> Result<()> {
        let Self {
            responder,
            queue,
            free,
        } = self;
        responder.handle(dest, payload, &mut |peer, bytes| {
            let mut v = free.pop().unwrap_or_default();
            v.clear();
            v.extend_from_slice(bytes);
            queue.push_back((peer, v));
        });
        Ok(())
    }

    fn recv(&mut self, buf: &mut [u8], timeout: Duration) -> Result<Received> {
        match self.queue.pop_front() {
            Some((peer, v)) => {
                let n = v.len().min(buf.len());
                buf[..n].copy_from_slice(&v[..n]);
                self.free.push(v);
                Ok(Received { len: n, peer })
            }
            None => Err(Error::Timeout(timeout)),
        }
    }

    fn expected_peer(&self, dest: Dest) -> Option<PeerAddr> {
        match dest {
            Dest::Node(n) => Some(PeerAddr::Node(n)),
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
        "mem".to_string()
    }
}
