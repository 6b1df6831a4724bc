//! `tracing` wrapper: every payload sent/received becomes a `debug` event on target
//! `dvrk_driver::transport` with a decoded summary (tcode, tl, node, offset/length); `trace`
//! level adds the bytes.

use super::{Dest, Limits, PeerAddr, Received, Result, Topology, Transport};
use crate::wire::{eth, packet::Packet};
use std::time::Duration;

/// The tracing wrapper.
pub struct Tracer<T: Transport> {
    inner: T,
}

impl<T: Transport> Tracer<T> {
    /// Wrap `inner`.
    pub fn new(inner: T) -> Self {
        Self { inner }
    }
    /// Unwrap.
    pub fn into_inner(self) -> T {
        self.inner
    }
}

fn summary(pkt: &[u8]) -> (String, u8, u8, u64, usize) {
    match Packet::new_checked(pkt) {
        Ok(p) => (
            format!("{:?}", p.tcode()),
            p.tl(),
            (p.src_id() & 0x3F) as u8,
            p.offset(),
            p.data().len(),
        ),
        Err(_) => ("malformed".to_string(), 0, 0, 0, pkt.len()),
    }
}

impl<T: Transport> Transport for Tracer<T> {
    fn send(&mut self, dest: Dest, payload: &[u8]) -> Result<()> {
        if tracing::enabled!(tracing::Level::DEBUG) {
            let pkt = payload.get(eth::CONTROL_LEN..).unwrap_or(&[]);
            let (tcode, tl, _, offset, len) = summary(pkt);
            tracing::debug!(target: "dvrk_driver::transport", ?dest, %tcode, tl, offset = format_args!("{offset:#x}"), len, bytes = payload.len(), "send");
            tracing::trace!(target: "dvrk_driver::transport", bytes = ?payload, "send bytes");
        }
        let r = self.inner.send(dest, payload);
        if let Err(e) = &r {
            tracing::warn!(target: "dvrk_driver::transport", ?dest, error = %e, "send failed");
        }
        r
    }

    fn recv(&mut self, buf: &mut [u8], timeout: Duration) -> Result<Received> {
        let r = self.inner.recv(buf, timeout);
        match &r {
            Ok(got) if tracing::enabled!(tracing::Level::DEBUG) => {
                let b = &buf[..got.len.min(buf.len())];
                let (tcode, tl, node, _, len) = match eth::split_response(b) {
                    Ok((pkt, _)) if !pkt.is_empty() => summary(pkt),
                    Ok(_) => ("dropped".to_string(), 0, 0, 0, 0),
                    Err(_) => ("malformed".to_string(), 0, 0, 0, b.len()),
                };
                tracing::debug!(target: "dvrk_driver::transport", peer = ?got.peer, %tcode, tl, node, len, "recv");
                tracing::trace!(target: "dvrk_driver::transport", bytes = ?b, "recv bytes");
            }
            Err(e) => tracing::debug!(target: "dvrk_driver::transport", error = %e, "recv"),
            _ => {}
        }
        r
    }

    forward_transport!(inner, "trace");
}
