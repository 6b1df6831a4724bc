//! The CRTK arm backend of the main job (`mts-sim run --arms crtk:/PSM1,/PSM2`): the state
//! machine drives the two PSMs through CRTK ROS 2 clients ([`CrtkArm`]) over real DDS, as it
//! would drive a lab's dVRK console, and sees only what the CRTK topics carry.
//!
//! Behind the topics is our own server: the driver lab of [`super::driver`] (simulated boards
//! with PSM physics, `dvrk-driver`'s IO loop, homed and moved to the task's start) whose arms an
//! [`ArmServer`] serves in-process, behind the HAL's safety decorators ([`guard`]), under the
//! given namespaces on a DDS domain. The world is stepped with the *true* tool tips and jaws of
//! the plants behind that server, and tells the plants where the needle's wire is between the
//! jaws, exactly as with `--arms driver`: a simulation needs the truth, which a foreign
//! console (a real lab's dVRK) cannot give, so in simulation the server is always ours; against
//! a real dVRK the same clients are used without a world (`mts_crtk_core::client`).
//!
//! Time: on the lockstep clock (the default) the server and the clients are a
//! [`LockstepLink`]: each control period the runner delivers every command the state machine
//! published to the server (which hands it to the driver's arm at that instant), moves the IO
//! loop's gated clock on by the period, and lets the server publish its state; each client's
//! queries wait until they have taken all of it. The messages still travel over DDS (UDP,
//! RustDDS on both ends); the link only waits for them, so a run is deterministic. The ROS time
//! of the messages is the lab's clock (the IO loop's: ROS's "sim time", epoch 0). With
//! `--real-time` the server runs on its own thread on the wall clock and nothing waits: the
//! latency of DDS is part of the run, as in a lab.

use super::driver::DriverLab;
use dvrk_driver::arm::psm::{PortClock, Psm};
use mts_crtk_core::client::{ClientOptions, CrtkArm};
use mts_crtk_core::lockstep::{Gate, LinkError, LockstepLink};
use mts_crtk_core::ros::{ArmTopics, RosError, RosNode};
use mts_crtk_core::server::{guard, ArmServer, GuardConfig, Guarded, ServerError, ServerOptions};
use mts_hal::{Arm, Clock};
use serde::{Deserialize, Serialize};
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::{Arc, Mutex};
use std::time::Duration;

/// Where the CRTK arms are: their namespaces and DDS domain.
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize)]
pub struct CrtkOptions {
    /// The right and the left arm's namespaces (`/PSM1`, `/PSM2`).
    pub namespaces: Vec<String>,
    /// The DDS domain (ROS_DOMAIN_ID) of trial 0; trial *k* runs on domain + *k* (modulo 233,
    /// DDS's last usable domain is 232), so that trials run side by side do not hear each other.
    pub domain: u16,
}

impl Default for CrtkOptions {
    fn default() -> Self {
        Self {
            namespaces: vec!["/PSM1".into(), "/PSM2".into()],
            domain: 0,
        }
    }
}

impl CrtkOptions {
    /// Parses `crtk` or `crtk:/NS1,/NS2` (the two arms' namespaces, right then left) on
    /// `domain`.
    ///
    /// # Errors
    /// The reason, naming the namespace ROS 2 refuses or the count.
    pub fn parse(spec: &str, domain: u16) -> Result<Self, String> {
        let Some(rest) = spec.strip_prefix("crtk") else {
            return Err(format!("{spec:?}: not crtk[:/NS1,/NS2]"));
        };
        let namespaces = match rest.strip_prefix(':') {
            None if rest.is_empty() => Self::default().namespaces,
            Some(list) => list.split(',').map(|s| s.trim().to_string()).collect(),
            None => return Err(format!("{spec:?}: not crtk[:/NS1,/NS2]")),
        };
        let out = Self { namespaces, domain };
        out.validate()?;
        Ok(out)
    }

    /// Two valid, distinct namespaces and a domain of DDS's range.
    ///
    /// # Errors
    /// The reason, naming the bad value.
    pub fn validate(&self) -> Result<(), String> {
        if self.namespaces.len() != 2 {
            return Err(format!(
                "crtk namespaces {:?}: give two (the right arm's, then the left's)",
                self.namespaces
            ));
        }
        let mut full = Vec::new();
        for ns in &self.namespaces {
            let t = ArmTopics::new(ns).map_err(|e| format!("crtk namespace {ns:?}: {e}"))?;
            full.push(t.namespace().to_string());
        }
        if full[0] == full[1] {
            return Err(format!("crtk namespaces: {} twice", full[0]));
        }
        if self.domain > 232 {
            return Err(format!("crtk domain {}: at most 232", self.domain));
        }
        Ok(())
    }

    /// The domain of trial `trial`.
    pub fn domain_of(&self, trial: usize) -> u16 {
        ((self.domain as usize + trial) % 233) as u16
    }
}

/// Why the CRTK arms could not be set up or stepped.
#[derive(Debug, thiserror::Error)]
pub enum CrtkError {
    /// A DDS participant or endpoint.
    #[error("ROS 2: {0}")]
    Ros(#[from] RosError),
    /// The server refused its arms.
    #[error("CRTK server: {0}")]
    Server(#[from] ServerError),
    /// The lockstep link (handshake, delivery).
    #[error("{0}")]
    Link(#[from] LinkError),
    /// The driver lab has not two arms to serve.
    #[error("the driver lab has {0} arms, not 2")]
    Arms(usize),
}

/// A driver arm as the server drives it.
pub type ServedArm = Guarded<Psm, PortClock>;

/// A CRTK client of one arm, on the lab's clock.
pub type CrtkClient = CrtkArm<PortClock>;

/// How long a wait of the link may take on the wall clock before the run fails (DDS discovery
/// on a loaded machine takes up to a few seconds).
const LINK_TIMEOUT: Duration = Duration::from_secs(30);

/// How long a client reports busy after a move waiting for the server to say so, lab time (the
/// server publishes every 10 ms and says busy once it lasts 5 ms).
const BUSY_GRACE: Duration = Duration::from_millis(100);

/// The server's side, as the runner moves the lab's clock on.
pub enum CrtkLink {
    /// Lockstep: the runner steps the link every period.
    Lockstep {
        /// The lab's (gated) clock.
        clock: PortClock,
        /// The server and the clients' gates.
        link: Box<Mutex<LockstepLink<ServedArm>>>,
    },
    /// Real time: the server runs on its own thread until dropped.
    RealTime {
        /// The lab's (wall) clock.
        clock: PortClock,
        /// Set to stop the server's thread.
        stop: Arc<AtomicBool>,
        /// The server's thread.
        thread: Option<std::thread::JoinHandle<()>>,
    },
}

impl std::fmt::Debug for CrtkLink {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(match self {
            CrtkLink::Lockstep { .. } => "CrtkLink::Lockstep",
            CrtkLink::RealTime { .. } => "CrtkLink::RealTime",
        })
    }
}

impl CrtkLink {
    /// The lab's clock (the task's).
    pub fn clock(&self) -> PortClock {
        match self {
            CrtkLink::Lockstep { clock, .. } | CrtkLink::RealTime { clock, .. } => clock.clone(),
        }
    }

    /// Moves the lab's clock on by `d`: lockstep, the commands published so far are delivered
    /// first and the server publishes at the new time; real time, a sleep.
    ///
    /// # Errors
    /// [`CrtkError::Link`] when DDS did not deliver within the link's timeout.
    pub fn advance(&self, d: Duration) -> Result<(), CrtkError> {
        match self {
            CrtkLink::Lockstep { clock, link } => {
                let mut l = link.lock().unwrap_or_else(|e| e.into_inner());
                let now = clock.now();
                l.deliver(now)?;
                clock.sleep_until(now + d);
                l.publish(clock.now());
                Ok(())
            }
            CrtkLink::RealTime { clock, .. } => {
                clock.sleep_until(clock.now() + d);
                Ok(())
            }
        }
    }
}

impl Drop for CrtkLink {
    fn drop(&mut self) {
        if let CrtkLink::RealTime { stop, thread, .. } = self {
            stop.store(true, Ordering::Release);
            if let Some(t) = thread.take() {
                let _ = t.join();
            }
        }
    }
}

/// Serves the driver lab's two arms (taken from `lab`) under `opts`' namespaces on trial
/// `trial`'s domain, and returns the link and a client of each (right, left), connected.
///
/// # Errors
/// [`CrtkError`] naming what failed.
pub fn serve(
    lab: &mut DriverLab,
    opts: &CrtkOptions,
    real_time: bool,
    trial: usize,
) -> Result<(CrtkLink, [CrtkClient; 2]), CrtkError> {
    let arms = lab.take_arms();
    if arms.len() != 2 {
        return Err(CrtkError::Arms(arms.len()));
    }
    let clock = lab.clock();
    let domain = opts.domain_of(trial);
    let joints: Vec<_> = arms.iter().map(|a| a.configuration_js().to_vec()).collect();
    let served = arms
        .into_iter()
        .zip(&opts.namespaces)
        .map(|(a, ns)| (ns.clone(), guard(a, clock.clone(), &GuardConfig::default())))
        .collect();
    let node = RosNode::new(domain, "mts_sim_lab")?;
    let server = ArmServer::new(node, served, ServerOptions::default(), Duration::ZERO)?;
    let mut clients = Vec::new();
    for (i, (ns, joints)) in opts.namespaces.iter().zip(joints).enumerate() {
        let node = RosNode::new(domain, &format!("mts_sim_task_{i}"))?;
        let o = ClientOptions {
            joints,
            busy_grace: BUSY_GRACE,
        };
        clients.push(CrtkArm::new(node, ns, o, clock.clone())?);
    }
    let gates: Vec<(String, Gate)> = opts
        .namespaces
        .iter()
        .map(|ns| (ns.clone(), Gate::new(LINK_TIMEOUT)))
        .collect();
    let mut link = LockstepLink::new(server, gates.clone(), LINK_TIMEOUT)?;
    {
        let mut refs: Vec<&mut CrtkClient> = clients.iter_mut().collect();
        link.connect(clock.now(), &mut refs)?;
    }
    let (Some(left), Some(right)) = (clients.pop(), clients.pop()) else {
        return Err(CrtkError::Arms(clients.len()));
    };
    if real_time {
        let stop = Arc::new(AtomicBool::new(false));
        let (s, c) = (stop.clone(), clock.clone());
        let thread = std::thread::Builder::new()
            .name("crtk-server".into())
            .spawn(move || {
                let mut link = link;
                link.server_mut().run(&c, &s);
            })
            .map_err(|e| {
                CrtkError::Ros(RosError::Dds {
                    what: "the server's thread".into(),
                    reason: e.to_string(),
                })
            })?;
        let link = CrtkLink::RealTime {
            clock,
            stop,
            thread: Some(thread),
        };
        return Ok((link, [right, left]));
    }
    let [g0, g1] = [&gates[0].1, &gates[1].1].map(Clone::clone);
    let link = CrtkLink::Lockstep {
        clock,
        link: Box::new(Mutex::new(link)),
    };
    Ok((link, [right.gated(g0), left.gated(g1)]))
}
