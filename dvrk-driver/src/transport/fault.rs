//! Seeded fault injector wrapping any [`Transport`]: loss, duplication, reordering, delay and
//! bit flips, in both directions where meaningful. Same seed, same faults (given the same
//! traffic and clock).

use super::{
    Clock, Dest, Error, Limits, MonotonicClock, PeerAddr, Received, Result, Topology, Transport,
};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use std::collections::VecDeque;
use std::time::Duration;

/// Fault probabilities (each 0..=1, per payload) and parameters.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct FaultConfig {
    /// RNG seed
    pub seed: u64,
    /// drop a payload (either direction)
    pub loss: f64,
    /// deliver a received payload twice
    pub duplicate: f64,
    /// hold a received payload back until the next one has been delivered
    pub reorder: f64,
    /// hold a received payload for `delay_by`
    pub delay: f64,
    /// how long delayed payloads are held
    pub delay_by: Duration,
    /// flip one random bit (either direction)
    pub bit_flip: f64,
}

impl FaultConfig {
    /// No faults.
    pub const fn none(seed: u64) -> Self {
        Self {
            seed,
            loss: 0.0,
            duplicate: 0.0,
            reorder: 0.0,
            delay: 0.0,
            delay_by: Duration::ZERO,
            bit_flip: 0.0,
        }
    }
}

/// What the injector did.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct FaultStats {
    /// outgoing payloads dropped
    pub dropped_tx: u64,
    /// incoming payloads dropped
    pub dropped_rx: u64,
    /// incoming payloads duplicated
    pub duplicated: u64,
    /// incoming payloads reordered
    pub reordered: u64,
    /// incoming payloads delayed
    pub delayed: u64,
    /// outgoing payloads corrupted
    pub corrupted_tx: u64,
    /// incoming payloads corrupted
    pub corrupted_rx: u64,
}

struct Held {
    due: Option<Duration>, // None: release after the next fresh delivery
    peer: PeerAddr,
    data: Vec<u8>,
}

/// The injector.
pub struct FaultInjector<T: Transport, K: Clock = MonotonicClock> {
    inner: T,
    cfg: FaultConfig,
    rng: ChaCha8Rng,
    clock: K,
    held: VecDeque<Held>,
    scratch: Vec<u8>,
    stats: FaultStats,
}

impl<T: Transport> FaultInjector<T> {
    /// Wrap `inner` with a monotonic clock.
    pub fn new(inner: T, cfg: FaultConfig) -> Self {
        Self::with_clock(inner, cfg, MonotonicClock::default())
    }
}

impl<T: Transport, K: Clock> FaultInjector<T, K> {
    /// Wrap `inner`, timing delays with `clock`.
    pub fn with_clock(inner: T, cfg: FaultConfig, clock: K) -> Self {
        Self {
            inner,
            cfg,
            rng: ChaCha8Rng::seed_from_u64(cfg.seed),
            clock,
            held: VecDeque::new(),
            scratch: Vec::with_capacity(4096),
            stats: FaultStats::default(),
        }
    }
    /// Counters.
    pub fn stats(&self) -> FaultStats {
        self.stats
    }
    /// Change the configuration (keeps the RNG stream).
    pub fn set_config(&mut self, cfg: FaultConfig) {
        self.cfg = cfg;
    }
    /// The wrapped transport.
    pub fn inner_mut(&mut self) -> &mut T {
        &mut self.inner
    }

    fn roll(&mut self, p: f64) -> bool {
        p > 0.0 && self.rng.random::<f64>() < p
    }

    fn flip(&mut self, b: &mut [u8]) {
        if !b.is_empty() {
            let bit = self.rng.random_range(0..b.len() * 8);
            b[bit / 8] ^= 1 << (bit % 8);
        }
    }

    fn release_due(&mut self, buf: &mut [u8]) -> Option<Received> {
        let now = self.clock.now();
        let i = self
            .held
            .iter()
            .position(|h| matches!(h.due, Some(d) if d <= now))?;
        let h = self.held.remove(i)?;
        let n = h.data.len().min(buf.len());
        buf[..n].copy_from_slice(&h.data[..n]);
        Some(Received {
            len: n,
            peer: h.peer,
        })
    }

    fn hold(&mut self, due: Option<Duration>, peer: PeerAddr, data: &[u8]) {
        self.held.push_back(Held {
            due,
            peer,
            data: data.to_vec(),
        });
    }
}

impl<T: Transport, K: Clock> Transport for FaultInjector<T, K> {
    fn send(&mut self, dest: Dest, payload: &[u8]) -> Result<()> {
        if self.roll(self.cfg.loss) {
            self.stats.dropped_tx += 1;
            return Ok(());
        }
        if self.roll(self.cfg.bit_flip) {
            self.stats.corrupted_tx += 1;
            let mut s = std::mem::take(&mut self.scratch);
            s.clear();
            s.extend_from_slice(payload);
            self.flip(&mut s);
            let r = self.inner.send(dest, &s);
            self.scratch = s;
            return r;
        }
        self.inner.send(dest, payload)
    }

    fn recv(&mut self, buf: &mut [u8], timeout: Duration) -> Result<Received> {
        let start = self.clock.now();
        loop {
            if let Some(r) = self.release_due(buf) {
                return Ok(r);
            }
            let elapsed = self.clock.now().saturating_sub(start);
            if elapsed >= timeout {
                // deadline: reordered payloads come out now rather than never
                if let Some(h) = self.held.iter_mut().find(|h| h.due.is_none()) {
                    h.due = Some(Duration::ZERO);
                    continue;
                }
                return Err(Error::Timeout(timeout));
            }
            let mut wait = timeout - elapsed;
            let now = self.clock.now();
            if let Some(d) = self.held.iter().filter_map(|h| h.due).min() {
                wait = wait.min(d.saturating_sub(now).max(Duration::from_micros(50)));
            }
            let got = match self.inner.recv(buf, wait) {
                Ok(g) => g,
                Err(Error::Timeout(_)) => continue,
                Err(e) => return Err(e),
            };
            let len = got.len.min(buf.len());
            if self.roll(self.cfg.loss) {
                self.stats.dropped_rx += 1;
                continue;
            }
            if self.roll(self.cfg.bit_flip) {
                self.stats.corrupted_rx += 1;
                let mut s = std::mem::take(&mut self.scratch);
                s.clear();
                s.extend_from_slice(&buf[..len]);
                self.flip(&mut s);
                buf[..len].copy_from_slice(&s);
                self.scratch = s;
            }
            if self.roll(self.cfg.delay) {
                self.stats.delayed += 1;
                let due = self.clock.now() + self.cfg.delay_by;
                let data = buf[..len].to_vec();
                self.held.push_back(Held {
                    due: Some(due),
                    peer: got.peer,
                    data,
                });
                continue;
            }
            if self.roll(self.cfg.reorder) {
                self.stats.reordered += 1;
                let data = buf[..len].to_vec();
                self.hold(None, got.peer, &data);
                continue;
            }
            if self.roll(self.cfg.duplicate) {
                self.stats.duplicated += 1;
                let data = buf[..len].to_vec();
                self.hold(Some(Duration::ZERO), got.peer, &data);
            }
            // a fresh delivery releases payloads held for reordering
            for h in self.held.iter_mut().filter(|h| h.due.is_none()) {
                h.due = Some(Duration::ZERO);
            }
            return Ok(Received {
                len,
                peer: got.peer,
            });
        }
    }

    forward_transport!(inner, "fault");
}
