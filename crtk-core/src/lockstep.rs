//! A server and its clients in one process on one virtual clock (lockstep): every message sent
//! over DDS is delivered before the clock moves on, so that a simulated run through the CRTK
//! topics is as deterministic as the same run without them.
//!
//! DDS delivers on the wall clock; a simulation on a virtual clock would otherwise see each
//! command or state message arrive a random number of periods late. The link closes that gap
//! with the topics' own sequence numbers, not with a back channel of values: a DDS writer
//! numbers its samples 1, 2, 3, … and a reliable reader takes them in order once it is matched
//! ([`TopicCounts`]). So
//!
//! - [`LockstepLink::deliver`] steps the server until it has taken, on each command topic, up to
//!   the last message its client has published (the client's [`Gate`] holds the counts);
//! - after each step of the server the link tells each client's [`Gate`] how many messages the
//!   server has published on each state topic and `error`; a [`CrtkArm::gated`] client then
//!   waits, in each query, until it has taken them all.
//!
//! What a client's user (the state machine) sees is still only what arrived on the topics.
//!
//! A reader matched after a writer's first samples never gets those, and a reader that has
//! never received anything may not be matched yet, so [`LockstepLink::connect`] first has every
//! topic carry a message both ways: each client sends, on each command topic, a message the
//! server refuses (no joint values, a zero quaternion, an empty state command: reported on
//! `error`, never passed to the arm) and the server publishes its state, until the server has
//! heard every command topic and each client every state topic and `error`.
//!
//! The waits are bounded on the wall clock ([`LockstepLink::new`]'s `timeout`): they fail
//! instead of hanging when DDS loses its peer; the virtual clock never depends on them.

use crate::client::{ClientError, CrtkArm};
use crate::ros::{ArmTopics, TopicCounts};
use crate::server::ArmServer;
use mts_hal::{Arm, Clock, Gripper};
use std::sync::{Arc, Mutex};
use std::time::{Duration, Instant};

/// How long a wait sleeps between two looks (wall clock).
const LOOK_PERIOD: Duration = Duration::from_micros(50);

/// The counts one client and its link share.
#[derive(Debug, Default)]
struct GateState {
    /// What the client has published, per command topic.
    sent: TopicCounts,
    /// What the server has published, per state topic and `error`.
    expected: TopicCounts,
    /// How long a client's wait may take (wall clock).
    timeout: Duration,
}

/// One client's side of a [`LockstepLink`] (cheap to clone; both ends hold one).
#[derive(Debug, Clone, Default)]
pub struct Gate(Arc<Mutex<GateState>>);

impl Gate {
    /// A gate whose client waits at most `timeout` (wall clock) for the server's messages.
    pub fn new(timeout: Duration) -> Self {
        Self(Arc::new(Mutex::new(GateState {
            timeout,
            ..GateState::default()
        })))
    }

    fn lock(&self) -> std::sync::MutexGuard<'_, GateState> {
        self.0.lock().unwrap_or_else(|e| e.into_inner())
    }

    /// The client has published `sent` so far.
    pub(crate) fn record_sent(&self, sent: TopicCounts) {
        self.lock().sent = sent;
    }

    /// What the client has published so far, per command topic.
    pub fn sent(&self) -> TopicCounts {
        self.lock().sent.clone()
    }

    /// The server has published `published` so far, per topic.
    pub fn expect(&self, published: TopicCounts) {
        self.lock().expected = published;
    }

    /// Runs `take` (which takes what has arrived and returns the client's last sequence number
    /// per topic) until every expected topic is reached; `Err(waited)` after the timeout.
    pub(crate) fn wait(&self, mut take: impl FnMut() -> TopicCounts) -> Result<(), Duration> {
        let (expected, timeout) = {
            let g = self.lock();
            (g.expected.clone(), g.timeout)
        };
        let t0 = Instant::now();
        loop {
            if reached(&take(), &expected) {
                return Ok(());
            }
            if t0.elapsed() > timeout {
                return Err(timeout);
            }
            std::thread::sleep(LOOK_PERIOD);
        }
    }
}

/// Whether `have` has every topic of `want` at least as far.
fn reached(have: &TopicCounts, want: &TopicCounts) -> bool {
    want.iter()
        .all(|(t, n)| have.get(t).copied().unwrap_or(0) >= *n)
}

/// Why a link could not connect or step.
#[derive(Debug, thiserror::Error)]
pub enum LinkError {
    /// A gate names a namespace the server does not serve.
    #[error("the server does not serve {0}")]
    UnknownNamespace(String),
    /// A wait took longer than the link's timeout.
    #[error("lockstep link: {what} not within {waited_s} s")]
    Timeout {
        /// What was awaited.
        what: String,
        /// The timeout, s (wall clock).
        waited_s: f64,
    },
    /// A client failed during the handshake.
    #[error("lockstep link: {0}")]
    Client(#[from] ClientError),
}

/// An [`ArmServer`] and the gates of its clients, stepped in lockstep by their owner.
pub struct LockstepLink<A> {
    server: ArmServer<A>,
    gates: Vec<(String, Gate)>,
    timeout: Duration,
}

impl<A> std::fmt::Debug for LockstepLink<A> {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("LockstepLink")
            .field("server", &self.server)
            .field("gates", &self.gates.len())
            .finish()
    }
}

impl<A, E> LockstepLink<A>
where
    A: Arm<Error = E> + Gripper,
    E: mts_hal::Error,
{
    /// A link of `server` to clients through `gates` (each with the namespace of its arm:
    /// `"PSM1"` or `"/PSM1"`); its waits fail after `timeout` (wall clock).
    ///
    /// # Errors
    /// [`LinkError::UnknownNamespace`] for a gate of an arm the server does not serve.
    pub fn new(
        server: ArmServer<A>,
        gates: Vec<(String, Gate)>,
        timeout: Duration,
    ) -> Result<Self, LinkError> {
        let mut out = Vec::new();
        for (ns, g) in gates {
            let full = ArmTopics::new(&ns)
                .map_err(|_| LinkError::UnknownNamespace(ns.clone()))?
                .namespace()
                .to_string();
            if server.counts(&full).is_none() {
                return Err(LinkError::UnknownNamespace(full));
            }
            out.push((full, g));
        }
        Ok(Self {
            server,
            gates: out,
            timeout,
        })
    }

    /// The server.
    pub fn server_mut(&mut self) -> &mut ArmServer<A> {
        &mut self.server
    }

    /// Tells each gate what the server has published.
    fn tell_gates(&self) {
        for (ns, g) in &self.gates {
            if let Some((published, _)) = self.server.counts(ns) {
                g.expect(published);
            }
        }
    }

    /// The handshake, at arm-clock time `now` (the clock does not move): `clients` (the
    /// gates' clients in the gates' order, not gated yet: [`CrtkArm::gated`] them after) probe every command topic and the server publishes its
    /// state until both directions of every topic have carried a message; then the probes'
    /// refusals are taken off each client's errors and the gates are told the server's counts.
    ///
    /// # Errors
    /// [`LinkError::Timeout`] naming the first topic that carried nothing; a client's error.
    pub fn connect<C: Clock>(
        &mut self,
        now: Duration,
        clients: &mut [&mut CrtkArm<C>],
    ) -> Result<(), LinkError> {
        let t0 = Instant::now();
        loop {
            for c in clients.iter_mut() {
                c.probe()?;
            }
            self.server.publish_now(now);
            std::thread::sleep(Duration::from_millis(10));
            let mut missing = None;
            for (ns, _) in &self.gates {
                let taken = self.server.counts(ns).map(|(_, t)| t).unwrap_or_default();
                if let Some((t, _)) = taken.iter().find(|(_, n)| **n < 1) {
                    missing = Some(format!("the server hearing {ns}/{t}"));
                }
            }
            for c in clients.iter_mut() {
                c.take_errors();
                let (_, got) = c.counts();
                if let Some((t, _)) = got.iter().find(|(_, n)| **n < 1) {
                    missing = Some(format!("{} hearing {t}", c.name()));
                }
            }
            match missing {
                None => break,
                Some(what) if t0.elapsed() > self.timeout => {
                    return Err(LinkError::Timeout {
                        what,
                        waited_s: self.timeout.as_secs_f64(),
                    })
                }
                Some(_) => {}
            }
        }
        // everything is matched: the last probes' refusals and states arrive in order
        self.server.step(now);
        self.tell_gates();
        for (c, (_, g)) in clients.iter_mut().zip(&self.gates) {
            g.wait(|| {
                c.take_errors();
                c.counts().1
            })
            .map_err(|w| LinkError::Timeout {
                what: format!("{} taking the handshake's messages", c.name()),
                waited_s: w.as_secs_f64(),
            })?;
            c.take_errors();
            g.record_sent(c.counts().0);
        }
        Ok(())
    }

    /// Steps the server at arm-clock time `now` until it has taken every command its clients
    /// have published, then tells the gates what it has published.
    ///
    /// # Errors
    /// [`LinkError::Timeout`] naming the first command topic still short.
    pub fn deliver(&mut self, now: Duration) -> Result<(), LinkError> {
        let t0 = Instant::now();
        loop {
            self.server.step(now);
            let mut short = None;
            for (ns, g) in &self.gates {
                let taken = self.server.counts(ns).map(|(_, t)| t).unwrap_or_default();
                let sent = g.sent();
                if !reached(&taken, &sent) {
                    short = Some(ns.clone());
                }
            }
            match short {
                None => break,
                Some(ns) if t0.elapsed() > self.timeout => {
                    return Err(LinkError::Timeout {
                        what: format!("the server taking {ns}'s commands"),
                        waited_s: self.timeout.as_secs_f64(),
                    })
                }
                Some(_) => std::thread::sleep(LOOK_PERIOD),
            }
        }
        self.tell_gates();
        Ok(())
    }

    /// Steps the server once at arm-clock time `now` (its state topics published when due),
    /// then tells the gates what it has published.
    pub fn publish(&mut self, now: Duration) {
        self.server.step(now);
        self.tell_gates();
    }
}
