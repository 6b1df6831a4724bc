//! The client: someone else's arm (the dVRK console's, or an [`crate::server::ArmServer`]),
//! reached through its CRTK topics, as a `mts-hal` [`Arm`] + [`Gripper`], so that `mts-fsm`
//! drives a lab's dVRK through the lab's own ROS 2 stack.
//!
//! Queries return the last message of each state topic (every call first takes what has
//! arrived); before the first one they fail with [`ErrorKind::NotReady`]. Commands are
//! published stamped with the client's ROS time. Timestamps of the states returned are the
//! messages' stamps (ROS time, since the UNIX epoch): a remote arm's clock is ROS time.
//!
//! CRTK's topics cannot say "the command you sent was taken", so after a `move_*` (or a jaw
//! move, or a state command) the client reports `is_busy` until the server's
//! `operating_state` has said busy and then not busy, or until [`ClientOptions::busy_grace`]
//! has passed without the server ever saying busy (a move shorter than its publish period, or
//! one it refused). What the server refuses arrives on its `error` topic:
//! [`CrtkArm::take_errors`].
//!
//! A client made [`CrtkArm::gated`] (a [`crate::lockstep`] link, server and clients in one
//! process on a virtual clock) first waits, in each query, until it has taken every message the
//! server has published so far; and counts what it publishes, so that the link can wait until
//! the server has taken it.
//!
//! Not on the dVRK's topics, so not sent: trajectory limits (kept and returned by
//! [`Arm::trajectory_limits`]; the remote arm uses its own); [`Arm::hold`] is a `servo_jp` to
//! the last `setpoint_js`.

use crate::convert;
use crate::lockstep::Gate;
use crate::msg;
use crate::ros::{
    ArmTopics, CommandTopics, CountedPublisher, CountedSubscription, Publish, RosError, RosNode,
    StateTopics, Subscribe, TopicCounts,
};
use mts_hal::{
    Arm, CartesianState, Clock, ErrorKind, ErrorType, Gripper, JointInfo, JointState,
    OperatingState, OperatingStatus, StateCommand, TrajectoryLimits,
};
use nalgebra::Isometry3;
use std::collections::VecDeque;
use std::time::Duration;

/// Errors of a [`CrtkArm`].
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum ClientError {
    /// Nothing received yet on a topic.
    #[error("nothing received on {topic} yet")]
    NoData {
        /// The topic.
        topic: String,
    },
    /// A command's values are wrong (length, NaN).
    #[error("{arm}: {what}")]
    Invalid {
        /// Arm.
        arm: String,
        /// What.
        what: String,
    },
    /// The remote arm is not enabled and homed, or is busy with a state change.
    #[error("{arm}: {command} needs an enabled, homed arm (state {state:?}, homed {homed})")]
    NotReady {
        /// Arm.
        arm: String,
        /// The command.
        command: &'static str,
        /// Its state.
        state: OperatingState,
        /// Homed.
        homed: bool,
    },
    /// The remote arm is in FAULT.
    #[error("{arm}: in FAULT{}", reason.as_deref().map(|r| format!(": {r}")).unwrap_or_default())]
    Fault {
        /// Arm.
        arm: String,
        /// The last message of its `error` topic.
        reason: Option<String>,
    },
    /// A message could not be published or read.
    #[error("{topic}: {reason}")]
    Dds {
        /// The topic.
        topic: String,
        /// Why.
        reason: String,
    },
    /// The server did not answer in time.
    #[error("{arm}: no {what} within {waited_s} s")]
    Timeout {
        /// Arm.
        arm: String,
        /// What was awaited.
        what: &'static str,
        /// How long, s.
        waited_s: f64,
    },
}

impl mts_hal::Error for ClientError {
    fn kind(&self) -> ErrorKind {
        match self {
            ClientError::NoData { .. } | ClientError::NotReady { .. } => ErrorKind::NotReady,
            ClientError::Invalid { .. } => ErrorKind::InvalidArgument,
            ClientError::Fault { .. } => ErrorKind::Fault,
            ClientError::Dds { .. } => ErrorKind::CommunicationLost,
            ClientError::Timeout { .. } => ErrorKind::Timeout,
        }
    }
}

/// How a [`CrtkArm`] is set up.
#[derive(Debug, Clone, PartialEq)]
pub struct ClientOptions {
    /// The remote arm's joints (CRTK's `configuration_js` is not a topic of the dVRK: take it
    /// from the arm's configuration files, e.g. `dvrk_driver::arm::ArmConfig`).
    pub joints: Vec<JointInfo>,
    /// After a move, how long `is_busy` stays true waiting for the server to say busy.
    pub busy_grace: Duration,
}

/// A CRTK ROS 2 client of one arm.
pub struct CrtkArm<C> {
    name: String,
    topics: ArmTopics,
    opts: ClientOptions,
    clock: C,
    limits: TrajectoryLimits,
    subs: StateTopics<Subscribe>,
    pubs: CommandTopics<Publish>,
    last: Last,
    errors: VecDeque<String>,
    /// A move was sent at this time (clock) and the server has not said busy since.
    awaiting_busy: Option<Duration>,
    gate: Option<Gate>,
    _node: RosNode,
}

impl<C> std::fmt::Debug for CrtkArm<C> {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("CrtkArm")
            .field("namespace", &self.topics.namespace())
            .finish_non_exhaustive()
    }
}

#[derive(Default)]
struct Last {
    measured_js: Option<msg::JointState>,
    setpoint_js: Option<msg::JointState>,
    measured_cp: Option<msg::PoseStamped>,
    setpoint_cp: Option<msg::PoseStamped>,
    measured_cv: Option<msg::TwistStamped>,
    jaw_measured_js: Option<msg::JointState>,
    jaw_setpoint_js: Option<msg::JointState>,
    operating_state: Option<OperatingStatus>,
    /// The server has said busy since the last move was sent.
    saw_busy: bool,
}

fn latest<M: crate::msg::RosMessage>(s: &mut CountedSubscription<M>, slot: &mut Option<M>) {
    while let Some(m) = s.take() {
        *slot = Some(m);
    }
}

impl<C: Clock> CrtkArm<C> {
    /// A client of the arm under `namespace` (`"PSM1"` or `"/PSM1"`) on `node`, its stamps and
    /// timeouts on `clock` (ROS time: `mts_hal::UtcClock` on a robot).
    ///
    /// # Errors
    /// [`RosError`] for a bad namespace or an endpoint DDS refuses.
    pub fn new(
        mut node: RosNode,
        namespace: &str,
        opts: ClientOptions,
        clock: C,
    ) -> Result<Self, RosError> {
        let topics = ArmTopics::new(namespace)?;
        let subs = StateTopics::open(&mut node, &topics)?;
        let pubs = CommandTopics::open(&mut node, &topics)?;
        Ok(Self {
            name: topics.arm_name().to_string(),
            topics,
            opts,
            clock,
            limits: TrajectoryLimits::default(),
            subs,
            pubs,
            last: Last::default(),
            errors: VecDeque::new(),
            awaiting_busy: None,
            gate: None,
            _node: node,
        })
    }

    /// This client on a lockstep link's `gate` ([`crate::lockstep`]): every query first waits
    /// until the client has taken all that the server had published when the link last
    /// stepped it, and every publish is counted for the link.
    pub fn gated(mut self, gate: Gate) -> Self {
        self.gate = Some(gate);
        self
    }

    /// What the client has published per command topic and, per state topic and `error`, the
    /// sequence number of the last message it took ([`TopicCounts`]).
    pub fn counts(&self) -> (TopicCounts, TopicCounts) {
        (self.pubs.counts(), self.subs.counts())
    }

    /// The last `measured_cv` (the tool tip's twist) received, if any.
    pub fn measured_cv(&mut self) -> Result<msg::TwistStamped, ClientError> {
        self.poll()?;
        self.last
            .measured_cv
            .clone()
            .ok_or_else(|| self.no_data("measured_cv"))
    }

    /// Publishes on each command topic one message the server must refuse (no joint values, a
    /// zero quaternion, an empty state command): the lockstep link's handshake, which learns
    /// from the refusals on `error` that both directions of every topic are matched. Nothing
    /// reaches the arm.
    pub(crate) fn probe(&mut self) -> Result<(), ClientError> {
        let header = self.header();
        let joints = msg::JointState {
            header: header.clone(),
            ..Default::default()
        };
        let pose = msg::PoseStamped {
            header: header.clone(),
            pose: msg::Pose {
                orientation: msg::Quaternion {
                    x: 0.0,
                    y: 0.0,
                    z: 0.0,
                    w: 0.0,
                },
                ..convert::pose_msg(&Isometry3::identity())
            },
        };
        let t = self.topics.clone();
        let p = &mut self.pubs;
        Self::send(
            &mut p.state_command,
            &t,
            "state_command",
            msg::StringStamped {
                header,
                string: String::new(),
            },
        )?;
        Self::send(&mut p.servo_jp, &t, "servo_jp", joints.clone())?;
        Self::send(&mut p.move_jp, &t, "move_jp", joints.clone())?;
        Self::send(&mut p.jaw_servo_jp, &t, "jaw/servo_jp", joints.clone())?;
        Self::send(&mut p.jaw_move_jp, &t, "jaw/move_jp", joints)?;
        Self::send(&mut p.servo_cp, &t, "servo_cp", pose.clone())?;
        Self::send(&mut p.move_cp, &t, "move_cp", pose)?;
        self.record_sent();
        Ok(())
    }

    /// Tells the gate (if any) what has been published.
    fn record_sent(&self) {
        if let Some(g) = &self.gate {
            g.record_sent(self.pubs.counts());
        }
    }

    /// Takes every message that has arrived; gated, first waits until everything the server
    /// has published has arrived.
    ///
    /// # Errors
    /// [`ClientError::Timeout`] when a gated client waited longer than its gate allows.
    fn poll(&mut self) -> Result<(), ClientError> {
        let Some(gate) = self.gate.clone() else {
            self.take_arrived();
            return Ok(());
        };
        gate.wait(|| {
            self.take_arrived();
            self.subs.counts()
        })
        .map_err(|waited| ClientError::Timeout {
            arm: self.name.clone(),
            what: "the server's messages (lockstep gate)",
            waited_s: waited.as_secs_f64(),
        })
    }

    /// Takes every message that has arrived.
    fn take_arrived(&mut self) {
        let s = &mut self.subs;
        let l = &mut self.last;
        latest(&mut s.measured_js, &mut l.measured_js);
        latest(&mut s.setpoint_js, &mut l.setpoint_js);
        latest(&mut s.measured_cp, &mut l.measured_cp);
        latest(&mut s.setpoint_cp, &mut l.setpoint_cp);
        latest(&mut s.measured_cv, &mut l.measured_cv);
        latest(&mut s.jaw_measured_js, &mut l.jaw_measured_js);
        latest(&mut s.jaw_setpoint_js, &mut l.jaw_setpoint_js);
        while let Some(m) = s.operating_state.take() {
            if let Ok(st) = convert::operating_status_from_msg(&m) {
                if st.is_busy {
                    l.saw_busy = true;
                }
                l.operating_state = Some(st);
            }
        }
        while let Some(m) = s.error.take() {
            // a refusal ends the wait for the move it refused
            self.awaiting_busy = None;
            if self.errors.len() >= 64 {
                self.errors.pop_front();
            }
            self.errors.push_back(m.string);
        }
        if let Some(sent) = self.awaiting_busy {
            if l.saw_busy || self.clock.now().saturating_sub(sent) > self.opts.busy_grace {
                self.awaiting_busy = None;
            }
        }
    }

    /// The server's messages on `error` since the last call (at most the last 64).
    pub fn take_errors(&mut self) -> Vec<String> {
        if let Err(e) = self.poll() {
            self.errors.push_back(e.to_string());
        }
        self.errors.drain(..).collect()
    }

    /// Waits (sleeping on the clock) until the arm's `measured_js` and `operating_state` have
    /// arrived.
    ///
    /// # Errors
    /// [`ClientError::Timeout`] after `timeout`.
    pub fn wait_connected(&mut self, timeout: Duration) -> Result<(), ClientError> {
        let t0 = self.clock.now();
        loop {
            self.poll()?;
            if self.last.measured_js.is_some() && self.last.operating_state.is_some() {
                return Ok(());
            }
            if self.clock.now().saturating_sub(t0) > timeout {
                return Err(ClientError::Timeout {
                    arm: self.name.clone(),
                    what: "measured_js and operating_state",
                    waited_s: timeout.as_secs_f64(),
                });
            }
            let now = self.clock.now();
            self.clock.sleep_until(now + Duration::from_millis(5));
        }
    }

    fn header(&self) -> msg::Header {
        convert::header(msg::Time::from_duration(self.clock.now()), "")
    }

    fn no_data(&self, suffix: &str) -> ClientError {
        ClientError::NoData {
            topic: self.topics.topic(suffix),
        }
    }

    fn send<M: crate::msg::RosMessage>(
        p: &mut CountedPublisher<M>,
        topics: &ArmTopics,
        suffix: &str,
        m: M,
    ) -> Result<(), ClientError> {
        p.publish(m).map_err(|reason| ClientError::Dds {
            topic: topics.topic(suffix),
            reason,
        })
    }

    /// Publishes a command on the topic `suffix` of `pubs` and tells the gate.
    fn command<M: crate::msg::RosMessage>(
        &mut self,
        pick: impl FnOnce(&mut CommandTopics<Publish>) -> &mut CountedPublisher<M>,
        suffix: &str,
        m: M,
    ) -> Result<(), ClientError> {
        let r = Self::send(pick(&mut self.pubs), &self.topics, suffix, m);
        self.record_sent();
        r
    }

    /// Refuses a motion command unless the remote arm is enabled and homed.
    fn ready(&mut self, command: &'static str) -> Result<(), ClientError> {
        self.poll()?;
        let Some(s) = &self.last.operating_state else {
            return Err(self.no_data("operating_state"));
        };
        match s.state {
            OperatingState::Enabled if s.is_homed => Ok(()),
            OperatingState::Fault => Err(ClientError::Fault {
                arm: self.name.clone(),
                reason: self.errors.back().cloned(),
            }),
            state => Err(ClientError::NotReady {
                arm: self.name.clone(),
                command,
                state,
                homed: s.is_homed,
            }),
        }
    }

    fn joints_msg(&self, q: &[f64], command: &str) -> Result<msg::JointState, ClientError> {
        if q.len() != self.opts.joints.len() || q.iter().any(|v| !v.is_finite()) {
            return Err(ClientError::Invalid {
                arm: self.name.clone(),
                what: format!(
                    "{command}: {} values for {} joints (all finite)",
                    q.len(),
                    self.opts.joints.len()
                ),
            });
        }
        Ok(msg::JointState {
            header: self.header(),
            name: self.opts.joints.iter().map(|j| j.name.clone()).collect(),
            position: q.to_vec(),
            ..Default::default()
        })
    }

    fn pose_msg(&self, p: &Isometry3<f64>, command: &str) -> Result<msg::PoseStamped, ClientError> {
        mts_hal::error::check_pose(command, p).map_err(|e| ClientError::Invalid {
            arm: self.name.clone(),
            what: e.message,
        })?;
        Ok(msg::PoseStamped {
            header: self.header(),
            pose: convert::pose_msg(p),
        })
    }

    fn jaw_msg(&self, angle: f64, command: &str) -> Result<msg::JointState, ClientError> {
        if !angle.is_finite() {
            return Err(ClientError::Invalid {
                arm: self.name.clone(),
                what: format!("{command}: jaw angle is not finite"),
            });
        }
        Ok(msg::JointState {
            header: self.header(),
            name: vec!["jaw".into()],
            position: vec![angle],
            ..Default::default()
        })
    }

    fn started_move(&mut self) {
        self.last.saw_busy = false;
        self.awaiting_busy = Some(self.clock.now());
    }

    fn cartesian(&self, m: &msg::PoseStamped) -> Result<CartesianState, ClientError> {
        let tip_in_base = convert::pose_from_msg(&m.pose).map_err(|e| ClientError::Invalid {
            arm: self.name.clone(),
            what: format!("received pose: {e}"),
        })?;
        Ok(CartesianState {
            tip_in_base,
            timestamp: m.header.stamp.to_duration().unwrap_or_default(),
        })
    }
}

impl<C: Clock> ErrorType for CrtkArm<C> {
    type Error = ClientError;
}

impl<C: Clock> Arm for CrtkArm<C> {
    fn name(&self) -> &str {
        &self.name
    }

    fn configuration_js(&self) -> &[JointInfo] {
        &self.opts.joints
    }

    fn operating_state(&mut self) -> Result<OperatingStatus, ClientError> {
        self.poll()?;
        let mut s = self
            .last
            .operating_state
            .clone()
            .ok_or_else(|| self.no_data("operating_state"))?;
        s.is_busy |= self.awaiting_busy.is_some();
        if s.state == OperatingState::Fault {
            s.fault_reason = self.errors.back().cloned();
        }
        Ok(s)
    }

    fn state_command(&mut self, command: StateCommand) -> Result<(), ClientError> {
        let m = msg::StringStamped {
            header: self.header(),
            string: command.as_crtk().to_string(),
        };
        self.command(|p| &mut p.state_command, "state_command", m)?;
        if matches!(command, StateCommand::Home | StateCommand::Enable) {
            self.started_move();
        }
        Ok(())
    }

    fn measured_js(&mut self) -> Result<JointState, ClientError> {
        self.poll()?;
        self.last
            .measured_js
            .as_ref()
            .map(convert::joint_state_from_msg)
            .ok_or_else(|| self.no_data("measured_js"))
    }

    fn setpoint_js(&mut self) -> Result<JointState, ClientError> {
        self.poll()?;
        self.last
            .setpoint_js
            .as_ref()
            .map(convert::joint_state_from_msg)
            .ok_or_else(|| self.no_data("setpoint_js"))
    }

    fn measured_cp(&mut self) -> Result<CartesianState, ClientError> {
        self.poll()?;
        let m = self
            .last
            .measured_cp
            .clone()
            .ok_or_else(|| self.no_data("measured_cp"))?;
        self.cartesian(&m)
    }

    fn setpoint_cp(&mut self) -> Result<CartesianState, ClientError> {
        self.poll()?;
        let m = self
            .last
            .setpoint_cp
            .clone()
            .ok_or_else(|| self.no_data("setpoint_cp"))?;
        self.cartesian(&m)
    }

    fn servo_jp(&mut self, position: &[f64]) -> Result<(), ClientError> {
        let m = self.joints_msg(position, "servo_jp")?;
        self.ready("servo_jp")?;
        self.command(|p| &mut p.servo_jp, "servo_jp", m)
    }

    fn servo_cp(&mut self, tip_in_base: &Isometry3<f64>) -> Result<(), ClientError> {
        let m = self.pose_msg(tip_in_base, "servo_cp")?;
        self.ready("servo_cp")?;
        self.command(|p| &mut p.servo_cp, "servo_cp", m)
    }

    fn move_jp(&mut self, goal: &[f64]) -> Result<(), ClientError> {
        let m = self.joints_msg(goal, "move_jp")?;
        self.ready("move_jp")?;
        self.command(|p| &mut p.move_jp, "move_jp", m)?;
        self.started_move();
        Ok(())
    }

    fn move_cp(&mut self, goal_tip_in_base: &Isometry3<f64>) -> Result<(), ClientError> {
        let m = self.pose_msg(goal_tip_in_base, "move_cp")?;
        self.ready("move_cp")?;
        self.command(|p| &mut p.move_cp, "move_cp", m)?;
        self.started_move();
        Ok(())
    }

    fn hold(&mut self) -> Result<(), ClientError> {
        let q = self.setpoint_js()?.position;
        self.awaiting_busy = None;
        let m = self.joints_msg(&q, "hold")?;
        self.command(|p| &mut p.servo_jp, "servo_jp", m)
    }

    fn trajectory_limits(&self) -> TrajectoryLimits {
        self.limits
    }

    fn set_trajectory_limits(&mut self, limits: TrajectoryLimits) -> Result<(), ClientError> {
        let ok = [
            limits.linear_speed,
            limits.angular_speed,
            limits.joint_speed_ratio,
        ]
        .iter()
        .all(|v| v.is_finite() && *v > 0.0);
        if !ok {
            return Err(ClientError::Invalid {
                arm: self.name.clone(),
                what: format!("trajectory limits {limits:?}"),
            });
        }
        self.limits = limits;
        Ok(())
    }
}

impl<C: Clock> Gripper for CrtkArm<C> {
    fn jaw_measured_js(&mut self) -> Result<JointState, ClientError> {
        self.poll()?;
        self.last
            .jaw_measured_js
            .as_ref()
            .map(convert::joint_state_from_msg)
            .ok_or_else(|| self.no_data("jaw/measured_js"))
    }

    fn jaw_setpoint_js(&mut self) -> Result<JointState, ClientError> {
        self.poll()?;
        self.last
            .jaw_setpoint_js
            .as_ref()
            .map(convert::joint_state_from_msg)
            .ok_or_else(|| self.no_data("jaw/setpoint_js"))
    }

    fn jaw_servo_jp(&mut self, angle: f64) -> Result<(), ClientError> {
        let m = self.jaw_msg(angle, "jaw/servo_jp")?;
        self.ready("jaw/servo_jp")?;
        self.command(|p| &mut p.jaw_servo_jp, "jaw/servo_jp", m)
    }

    fn jaw_move_jp(&mut self, angle: f64) -> Result<(), ClientError> {
        let m = self.jaw_msg(angle, "jaw/move_jp")?;
        self.ready("jaw/move_jp")?;
        self.command(|p| &mut p.jaw_move_jp, "jaw/move_jp", m)?;
        self.started_move();
        Ok(())
    }
}
