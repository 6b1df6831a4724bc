//! Seeded fault injector wrapping any [`Transport`]: loss, duplication, reordering, delay and
//! bit flips, in both directions where meaningful. Same seed, same faults (given the same
//! traffic and clock).
//!
//! The configuration can be changed while the injector runs inside another thread's port
//! (an IO loop) through a [`FaultHandle`], which also reads the counters. The injector reports
//! the transaction labels of answers it dropped or holds ([`Transport::withheld`]), so that a
//! port on a virtual clock gives up on them at once (see `board::port`).
//!
//! The command-line form is [`FaultConfig`]'s [`FromStr`](std::str::FromStr):
//! `loss=0.01,dup=0.001,reorder=0.001,delay=2ms@0.01,flip=1e-5,seed=7`.

use super::{Dest, Error, Limits, PeerAddr, Received, Result, Topology, Transport, Withheld};
use mts_hal::{Clock, SystemClock};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use std::collections::VecDeque;
use std::sync::atomic::{AtomicU64, Ordering};
use std::sync::{Arc, Mutex};
use std::time::{Duration, Instant};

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

    /// Whether any fault is enabled.
    pub fn is_none(&self) -> bool {
        [
            self.loss,
            self.duplicate,
            self.reorder,
            self.delay,
            self.bit_flip,
        ]
        .iter()
        .all(|p| *p <= 0.0)
    }

    /// Checks every probability is in [0, 1] and the delay finite.
    ///
    /// # Errors
    /// [`FaultSpecError`] naming the field.
    pub fn validate(&self) -> core::result::Result<(), FaultSpecError> {
        for (field, p) in [
            ("loss", self.loss),
            ("dup", self.duplicate),
            ("reorder", self.reorder),
            ("delay", self.delay),
            ("flip", self.bit_flip),
        ] {
            if !(0.0..=1.0).contains(&p) {
                return Err(FaultSpecError {
                    field: field.to_string(),
                    reason: format!("probability {p} outside [0, 1]"),
                });
            }
        }
        Ok(())
    }
}

/// A `--faults` string that could not be understood.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
#[error("faults: {field}: {reason}")]
pub struct FaultSpecError {
    /// the field (`loss`, `dup`, `reorder`, `delay`, `flip`, `seed`, or the whole item)
    pub field: String,
    /// what is wrong
    pub reason: String,
}

fn parse_duration(field: &str, s: &str) -> core::result::Result<Duration, FaultSpecError> {
    let bad = |reason: String| FaultSpecError {
        field: field.to_string(),
        reason,
    };
    let (num, scale) = if let Some(v) = s.strip_suffix("us") {
        (v, 1e-6)
    } else if let Some(v) = s.strip_suffix("µs") {
        (v, 1e-6)
    } else if let Some(v) = s.strip_suffix("ms") {
        (v, 1e-3)
    } else if let Some(v) = s.strip_suffix('s') {
        (v, 1.0)
    } else {
        return Err(bad(format!("{s:?}: give a unit (us, ms or s), e.g. 2ms")));
    };
    let v: f64 = num
        .trim()
        .parse()
        .map_err(|_| bad(format!("{num:?} is not a number")))?;
    if !(v.is_finite() && (0.0..=60.0).contains(&(v * scale))) {
        return Err(bad(format!("{s:?} must be between 0 and 60 s")));
    }
    Ok(Duration::from_secs_f64(v * scale))
}

impl std::str::FromStr for FaultConfig {
    type Err = FaultSpecError;
    /// `key=value` items separated by commas: `loss`, `dup`, `reorder`, `flip` take a
    /// probability per payload; `delay=DURATION@PROBABILITY` (e.g. `2ms@0.01`); `seed=N`.
    /// An empty string or `none` is no faults.
    fn from_str(s: &str) -> core::result::Result<Self, Self::Err> {
        let mut c = FaultConfig::none(0);
        let s = s.trim();
        if s.is_empty() || s == "none" {
            return Ok(c);
        }
        for item in s.split(',') {
            let item = item.trim();
            let (k, v) = item.split_once('=').ok_or_else(|| FaultSpecError {
                field: item.to_string(),
                reason: "expected KEY=VALUE".into(),
            })?;
            let (k, v) = (k.trim(), v.trim());
            let prob = |v: &str| -> core::result::Result<f64, FaultSpecError> {
                let p: f64 = v.parse().map_err(|_| FaultSpecError {
                    field: k.to_string(),
                    reason: format!("{v:?} is not a number"),
                })?;
                if !(0.0..=1.0).contains(&p) {
                    return Err(FaultSpecError {
                        field: k.to_string(),
                        reason: format!("probability {p} outside [0, 1]"),
                    });
                }
                Ok(p)
            };
            match k {
                "loss" => c.loss = prob(v)?,
                "dup" | "duplicate" => c.duplicate = prob(v)?,
                "reorder" => c.reorder = prob(v)?,
                "flip" | "bit_flip" => c.bit_flip = prob(v)?,
                "delay" => {
                    let (d, p) = v.split_once('@').ok_or_else(|| FaultSpecError {
                        field: "delay".into(),
                        reason: format!("{v:?}: expected DURATION@PROBABILITY, e.g. 2ms@0.01"),
                    })?;
                    c.delay_by = parse_duration("delay", d.trim())?;
                    c.delay = prob(p.trim())?;
                }
                "seed" => {
                    c.seed = v.parse().map_err(|_| FaultSpecError {
                        field: "seed".into(),
                        reason: format!("{v:?} is not an unsigned integer"),
                    })?
                }
                _ => {
                    return Err(FaultSpecError {
                        field: k.to_string(),
                        reason: "unknown fault (loss, dup, reorder, delay, flip, seed)".into(),
                    })
                }
            }
        }
        Ok(c)
    }
}

impl std::fmt::Display for FaultConfig {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(
            f,
            "loss={},dup={},reorder={},delay={}us@{},flip={},seed={}",
            self.loss,
            self.duplicate,
            self.reorder,
            self.delay_by.as_micros(),
            self.delay,
            self.bit_flip,
            self.seed
        )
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

impl FaultStats {
    /// Faults of every kind together.
    pub fn total(&self) -> u64 {
        self.dropped_tx
            + self.dropped_rx
            + self.duplicated
            + self.reordered
            + self.delayed
            + self.corrupted_tx
            + self.corrupted_rx
    }
}

struct Shared {
    /// bumped on every change of `cfg`
    version: AtomicU64,
    cfg: Mutex<FaultConfig>,
    stats: Mutex<FaultStats>,
}

/// Changes a running injector's faults and reads its counters from any thread.
#[derive(Clone)]
pub struct FaultHandle(Arc<Shared>);

impl std::fmt::Debug for FaultHandle {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_tuple("FaultHandle").field(&self.config()).finish()
    }
}

impl FaultHandle {
    /// The current configuration.
    pub fn config(&self) -> FaultConfig {
        *self.0.cfg.lock().unwrap_or_else(|e| e.into_inner())
    }
    /// Replace the configuration (the RNG stream goes on); takes effect at the injector's
    /// next send or receive.
    pub fn set_config(&self, cfg: FaultConfig) {
        *self.0.cfg.lock().unwrap_or_else(|e| e.into_inner()) = cfg;
        self.0.version.fetch_add(1, Ordering::Release);
    }
    /// Cut the link: every payload is lost in both directions (`loss = 1`).
    pub fn cut(&self) {
        let mut c = self.config();
        c.loss = 1.0;
        self.set_config(c);
    }
    /// The counters so far.
    pub fn stats(&self) -> FaultStats {
        *self.0.stats.lock().unwrap_or_else(|e| e.into_inner())
    }
}

struct Held {
    due: Option<Duration>, // None: release after the next fresh delivery
    peer: PeerAddr,
    data: Vec<u8>,
}

/// Transaction label of a request payload (control word + 1394 header), if long enough.
fn request_tl(p: &[u8]) -> Option<u8> {
    p.get(4).map(|b| b >> 2)
}

/// Transaction label of a response payload (1394 header first), if long enough to carry one.
fn response_tl(p: &[u8]) -> Option<u8> {
    (p.len() > super::super::wire::eth::EXTRA_LEN).then(|| p[2] >> 2)
}

/// How long a receive waits for a fresh payload while a reordered one is held.
const REORDER_POLL: Duration = Duration::from_micros(200);

/// The injector.
pub struct FaultInjector<T: Transport, K: Clock = SystemClock> {
    inner: T,
    cfg: FaultConfig,
    version: u64,
    shared: Arc<Shared>,
    rng: ChaCha8Rng,
    clock: K,
    held: VecDeque<Held>,
    scratch: Vec<u8>,
    stats: FaultStats,
    /// labels of requests or answers dropped (bit tl)
    lost: u64,
}

impl<T: Transport> FaultInjector<T> {
    /// Wrap `inner`, timing delays with the monotonic clock.
    pub fn new(inner: T, cfg: FaultConfig) -> Self {
        Self::with_clock(inner, cfg, SystemClock::new())
    }
}

impl<T: Transport, K: Clock> FaultInjector<T, K> {
    /// Wrap `inner`, timing delays with `clock` (e.g. an IO loop's virtual clock: a delayed
    /// answer is then due after that much loop time).
    pub fn with_clock(inner: T, cfg: FaultConfig, clock: K) -> Self {
        Self {
            inner,
            cfg,
            version: 0,
            shared: Arc::new(Shared {
                version: AtomicU64::new(0),
                cfg: Mutex::new(cfg),
                stats: Mutex::new(FaultStats::default()),
            }),
            rng: ChaCha8Rng::seed_from_u64(cfg.seed),
            clock,
            held: VecDeque::new(),
            scratch: Vec::with_capacity(4096),
            stats: FaultStats::default(),
            lost: 0,
        }
    }
    /// Counters.
    pub fn stats(&self) -> FaultStats {
        self.stats
    }
    /// A handle that changes the configuration and reads the counters from another thread.
    pub fn handle(&self) -> FaultHandle {
        FaultHandle(self.shared.clone())
    }
    /// Change the configuration (keeps the RNG stream).
    pub fn set_config(&mut self, cfg: FaultConfig) {
        self.handle().set_config(cfg);
        self.refresh();
    }
    /// The wrapped transport.
    pub fn inner_mut(&mut self) -> &mut T {
        &mut self.inner
    }

    fn refresh(&mut self) {
        let v = self.shared.version.load(Ordering::Acquire);
        if v != self.version {
            self.version = v;
            self.cfg = *self.shared.cfg.lock().unwrap_or_else(|e| e.into_inner());
        }
    }

    fn publish(&self) {
        *self.shared.stats.lock().unwrap_or_else(|e| e.into_inner()) = self.stats;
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

    fn mark_lost(&mut self, tl: Option<u8>) {
        if let Some(tl) = tl {
            self.lost |= 1 << (tl & 0x3F);
        }
    }
}

impl<T: Transport, K: Clock> Transport for FaultInjector<T, K> {
    fn send(&mut self, dest: Dest, payload: &[u8]) -> Result<()> {
        self.refresh();
        // a label in use again: what was lost under it is history
        if let Some(tl) = request_tl(payload) {
            self.lost &= !(1 << (tl & 0x3F));
        }
        if self.roll(self.cfg.loss) {
            self.stats.dropped_tx += 1;
            self.mark_lost(request_tl(payload));
            self.publish();
            return Ok(());
        }
        if self.roll(self.cfg.bit_flip) {
            self.stats.corrupted_tx += 1;
            self.publish();
            let mut s = std::mem::take(&mut self.scratch);
            s.clear();
            s.extend_from_slice(payload);
            self.flip(&mut s);
            // the board may ignore a corrupted request (bad CRC) or answer another label
            self.mark_lost(request_tl(payload));
            let r = self.inner.send(dest, &s);
            self.scratch = s;
            return r;
        }
        self.inner.send(dest, payload)
    }

    /// As the inner transport's; [`Error::Withheld`] right after dropping or delaying what
    /// arrived, so that a port can look at [`Transport::withheld`] before waiting on.
    fn recv(&mut self, buf: &mut [u8], timeout: Duration) -> Result<Received> {
        self.refresh();
        // the wait is wall time (the inner transport blocks on the OS); due times are on
        // `clock`, which may be virtual
        let deadline = Instant::now() + timeout;
        loop {
            if let Some(r) = self.release_due(buf) {
                return Ok(r);
            }
            let now = Instant::now();
            let reordered = self.held.iter().any(|h| h.due.is_none());
            if now >= deadline {
                // deadline: reordered payloads come out now rather than never
                if let Some(h) = self.held.iter_mut().find(|h| h.due.is_none()) {
                    h.due = Some(Duration::ZERO);
                    continue;
                }
                return Err(Error::Timeout(timeout));
            }
            let mut wait = deadline - now;
            if reordered {
                wait = wait.min(REORDER_POLL);
            }
            let cnow = self.clock.now();
            if let Some(d) = self.held.iter().filter_map(|h| h.due).min() {
                wait = wait.min(d.saturating_sub(cnow).max(Duration::from_micros(50)));
            }
            let got = match self.inner.recv(buf, wait) {
                Ok(g) => g,
                Err(Error::Timeout(_)) => {
                    // nothing fresh: a reordered payload has nothing left to swap with
                    if let Some(h) = self.held.iter_mut().find(|h| h.due.is_none()) {
                        h.due = Some(Duration::ZERO);
                    }
                    continue;
                }
                Err(e) => return Err(e),
            };
            let len = got.len.min(buf.len());
            if self.roll(self.cfg.loss) {
                self.stats.dropped_rx += 1;
                self.mark_lost(response_tl(&buf[..len]));
                self.publish();
                return Err(Error::Withheld);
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
                self.publish();
                let due = self.clock.now() + self.cfg.delay_by;
                let data = buf[..len].to_vec();
                self.held.push_back(Held {
                    due: Some(due),
                    peer: got.peer,
                    data,
                });
                return Err(Error::Withheld);
            }
            if self.roll(self.cfg.reorder) {
                self.stats.reordered += 1;
                self.publish();
                let data = buf[..len].to_vec();
                self.hold(None, got.peer, &data);
                continue;
            }
            if self.roll(self.cfg.duplicate) {
                self.stats.duplicated += 1;
                self.publish();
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

    fn withheld(&self) -> Withheld {
        let now = self.clock.now();
        let delayed = self
            .held
            .iter()
            .filter(|h| matches!(h.due, Some(d) if d > now))
            .filter_map(|h| response_tl(&h.data))
            .fold(0u64, |m, tl| m | 1 << (tl & 0x3F));
        let inner = self.inner.withheld();
        Withheld {
            lost: self.lost | inner.lost,
            delayed: delayed | inner.delayed,
        }
    }

    fn pipelines(&self) -> bool {
        self.inner.pipelines()
    }
    fn expected_peer(&self, dest: Dest) -> Option<PeerAddr> {
        self.inner.expected_peer(dest)
    }
    fn set_topology(&mut self, t: Topology) {
        self.inner.set_topology(t)
    }
    fn limits(&self) -> Limits {
        self.inner.limits()
    }
    fn describe(&self) -> String {
        format!("fault({})", self.inner.describe())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn spec_parses_every_fault_and_names_bad_fields() {
        let c: FaultConfig = "loss=0.01,dup=0.001,reorder=0.001,delay=2ms@0.01,flip=1e-5"
            .parse()
            .unwrap();
        assert_eq!(c.loss, 0.01);
        assert_eq!(c.duplicate, 0.001);
        assert_eq!(c.reorder, 0.001);
        assert_eq!(c.delay, 0.01);
        assert_eq!(c.delay_by, Duration::from_millis(2));
        assert_eq!(c.bit_flip, 1e-5);
        let back: FaultConfig = c.to_string().parse().unwrap();
        assert_eq!(back, c);
        assert!("".parse::<FaultConfig>().unwrap().is_none());
        assert!("none".parse::<FaultConfig>().unwrap().is_none());
        for (s, field) in [
            ("loss=2", "loss"),
            ("loss=x", "loss"),
            ("delay=2ms", "delay"),
            ("delay=2@0.1", "delay"),
            ("jitter=0.1", "jitter"),
            ("loss", "loss"),
            ("seed=-1", "seed"),
        ] {
            let e = s.parse::<FaultConfig>().unwrap_err();
            assert_eq!(e.field, field, "{s}: {e}");
        }
    }
}
