//! The server: any `mts-hal` arm published as the dVRK's CRTK topics, and commanded through
//! them, with the HAL's safety decorators in front.
//!
//! Each arm of an [`ArmServer`] lives under its namespace (`/PSM1`) with the dVRK's names:
//!
//! | topic | type | direction | rate |
//! |---|---|---|---|
//! | `measured_js`, `setpoint_js` | `sensor_msgs/JointState` | out | [`ServerOptions::rate_hz`] (the dVRK's 100 Hz) |
//! | `measured_cp`, `setpoint_cp` | `geometry_msgs/PoseStamped` | out | same |
//! | `measured_cv` | `geometry_msgs/TwistStamped` | out | same (finite difference of `measured_cp`) |
//! | `jaw/measured_js`, `jaw/setpoint_js` | `sensor_msgs/JointState` | out | same |
//! | `operating_state` | `crtk_msgs/OperatingState` | out | on change (busy once it lasts [`BUSY_SETTLE`]), and every [`ServerOptions::state_heartbeat`] |
//! | `error` | `crtk_msgs/StringStamped` | out | each refused or failed command |
//! | `servo_jp`, `move_jp`, `jaw/servo_jp`, `jaw/move_jp` | `sensor_msgs/JointState` | in | |
//! | `servo_cp`, `move_cp` | `geometry_msgs/PoseStamped` | in | |
//! | `state_command` | `crtk_msgs/StringStamped` | in | `enable`, `disable`, `home`, `unhome`, `pause`, `resume` |
//!
//! A command is refused, reported on `error` and **not** passed to the arm when it cannot be
//! read (NaN, wrong length, unknown joint name, a quaternion that is not a rotation), when it
//! is stale (a stamp older than [`ServerOptions::max_command_age`] or as far in the future:
//! a zero stamp, ROS's "no stamp", is taken as now), or when one of the decorators of
//! [`guard`] refuses it (joint limits, workspace box, joint and tool-tip speed of streamed set
//! points). What the arm itself refuses (not ready, unreachable) is reported the same way.
//!
//! The server never reads a clock of its own: [`ArmServer::step`] is given the time, and
//! [`ArmServer::run`] sleeps on the [`Clock`] it is given.

use crate::convert::{self, ConvertError};
use crate::msg::{self, RosMessage};
use crate::ros::{
    ArmTopics, CommandTopics, CountedPublisher, Publish, RosError, RosNode, StateTopics, Subscribe,
    TopicCounts,
};
use mts_hal::limits::{
    GuardError, JointLimitGuard, VelocityLimitGuard, WorkspaceBox, WorkspaceLimitGuard,
};
use mts_hal::{Arm, CartesianState, Clock, Gripper, OperatingStatus, StateCommand};
use std::sync::atomic::{AtomicBool, Ordering};
use std::time::Duration;

/// How an [`ArmServer`] publishes and what it accepts.
#[derive(Debug, Clone, PartialEq)]
pub struct ServerOptions {
    /// Rate of the state topics, Hz (the dVRK's ROS bridge: 100 Hz).
    pub rate_hz: f64,
    /// A command stamped further than this from now (past or future) is refused as stale;
    /// `None`: stamps are not checked.
    pub max_command_age: Option<Duration>,
    /// `operating_state` is sent on every change and at least this often.
    pub state_heartbeat: Duration,
    /// How often [`ArmServer::run`] looks for commands.
    pub poll_period: Duration,
}

impl Default for ServerOptions {
    fn default() -> Self {
        Self {
            rate_hz: 100.0,
            max_command_age: Some(Duration::from_millis(250)),
            state_heartbeat: Duration::from_secs(1),
            poll_period: Duration::from_millis(1),
        }
    }
}

/// How long `is_busy` must last, the rest of the state unchanged, before `operating_state`
/// reports it (a command waiting for the driver's next IO cycle is busy for less than one).
pub const BUSY_SETTLE: Duration = Duration::from_millis(5);

/// The limits of the decorators [`guard`] puts in front of an arm.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct GuardConfig {
    /// Joint ranges shrunk by this much, rad or m.
    pub joint_margin: f64,
    /// Streamed set points: fraction of each joint's `max_velocity`.
    pub velocity_ratio: f64,
    /// Streamed `servo_cp`: the tool tip's top speed, m/s.
    pub max_tip_speed: f64,
    /// Shortest interval credited between two streamed set points, s (a burst of commands
    /// arriving together cannot sneak a big step in).
    pub min_period: Duration,
    /// The tool tip's box in the base frame, m.
    pub workspace: WorkspaceBox,
}

impl Default for GuardConfig {
    fn default() -> Self {
        Self {
            joint_margin: 0.0,
            velocity_ratio: 1.0,
            max_tip_speed: 0.25,
            min_period: Duration::from_millis(10),
            // a PSM reaches nothing farther than 0.3 m from its remote centre of motion
            workspace: WorkspaceBox {
                min: [-0.3, -0.3, -0.3],
                max: [0.3, 0.3, 0.3],
            },
        }
    }
}

/// An arm behind the HAL's decorators, as the server drives it.
pub type Guarded<A, C> = VelocityLimitGuard<WorkspaceLimitGuard<JointLimitGuard<A>>, C>;

/// `arm` behind the joint-limit, workspace and velocity decorators of `mts-hal`.
pub fn guard<A: Arm + Gripper, C: Clock>(arm: A, clock: C, cfg: &GuardConfig) -> Guarded<A, C> {
    VelocityLimitGuard::new(
        WorkspaceLimitGuard::new(JointLimitGuard::new(arm, cfg.joint_margin), cfg.workspace),
        clock,
        cfg.velocity_ratio,
        cfg.max_tip_speed,
        cfg.min_period,
    )
}

/// Why a server could not start.
#[derive(Debug, thiserror::Error)]
pub enum ServerError {
    /// The ROS 2 layer (participant, topic, name).
    #[error(transparent)]
    Ros(#[from] RosError),
    /// Two arms under one namespace.
    #[error("two arms under namespace {0}")]
    DuplicateNamespace(String),
}

/// Counts of one arm's commands.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct CommandStats {
    /// Passed to the arm and accepted by it.
    pub accepted: u64,
    /// Refused before the arm (unreadable, stale, or by a decorator).
    pub refused: u64,
    /// Passed on, and refused by the arm itself.
    pub failed: u64,
    /// State messages published.
    pub published: u64,
}

/// One command as read from its topic.
enum Command {
    State(StateCommand),
    ServoJp(Vec<f64>),
    MoveJp(Vec<f64>),
    ServoCp(nalgebra::Isometry3<f64>),
    MoveCp(nalgebra::Isometry3<f64>),
    JawServoJp(f64),
    JawMoveJp(f64),
}

/// Why a command was refused before the arm.
#[derive(Debug, thiserror::Error)]
enum Refusal {
    #[error("{0}")]
    Convert(#[from] ConvertError),
    #[error("stale: stamped {age_ms:.1} ms {dir} now (at most {max_ms:.1} ms)")]
    Stale {
        age_ms: f64,
        dir: &'static str,
        max_ms: f64,
    },
    #[error("unknown state command {0:?}")]
    StateCommand(String),
}

struct Endpoint<A> {
    arm: A,
    topics: ArmTopics,
    names: Vec<String>,
    pubs: StateTopics<Publish>,
    subs: CommandTopics<Subscribe>,
    last_cp: Option<CartesianState>,
    last_state: Option<OperatingStatus>,
    busy_since: Option<Duration>,
    next_publish: Duration,
    next_heartbeat: Duration,
    stats: CommandStats,
}

/// Arms served over ROS 2 on one node.
pub struct ArmServer<A> {
    node: RosNode,
    arms: Vec<Endpoint<A>>,
    opts: ServerOptions,
    ros_epoch: Duration,
}

impl<A> std::fmt::Debug for ArmServer<A> {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("ArmServer")
            .field("node", &self.node)
            .field(
                "arms",
                &self
                    .arms
                    .iter()
                    .map(|a| a.topics.namespace())
                    .collect::<Vec<_>>(),
            )
            .finish()
    }
}

fn publish<M: RosMessage>(p: &mut CountedPublisher<M>, m: M, stats: &mut CommandStats) {
    match p.publish(m) {
        Ok(()) => stats.published += 1,
        Err(e) => tracing::warn!("publish: {e}"),
    }
}

impl<A, E> ArmServer<A>
where
    A: Arm<Error = E> + Gripper,
    E: mts_hal::Error,
{
    /// A server on `node` for `arms`, each under its namespace (`"PSM1"`: `/PSM1/...`).
    /// `ros_epoch` is the ROS time (since the UNIX epoch) at the arms' clock's zero, added to
    /// their timestamps; the caller measures it (`UtcClock::now() − arm_clock.now()`).
    ///
    /// # Errors
    /// [`ServerError`] for a bad namespace, two arms under one, or an endpoint DDS refuses.
    pub fn new(
        mut node: RosNode,
        arms: Vec<(String, A)>,
        opts: ServerOptions,
        ros_epoch: Duration,
    ) -> Result<Self, ServerError> {
        let mut eps: Vec<Endpoint<A>> = Vec::new();
        for (ns, arm) in arms {
            let topics = ArmTopics::new(&ns)?;
            if eps.iter().any(|e| e.topics == topics) {
                return Err(ServerError::DuplicateNamespace(topics.namespace().into()));
            }
            let pubs = StateTopics::open(&mut node, &topics)?;
            let subs = CommandTopics::open(&mut node, &topics)?;
            let names = arm
                .configuration_js()
                .iter()
                .map(|j| j.name.clone())
                .collect();
            eps.push(Endpoint {
                arm,
                topics,
                names,
                pubs,
                subs,
                last_cp: None,
                last_state: None,
                busy_since: None,
                next_publish: Duration::ZERO,
                next_heartbeat: Duration::ZERO,
                stats: CommandStats::default(),
            });
        }
        Ok(Self {
            node,
            arms: eps,
            opts,
            ros_epoch,
        })
    }

    /// The namespaces served, in order.
    pub fn namespaces(&self) -> Vec<String> {
        self.arms
            .iter()
            .map(|a| a.topics.namespace().to_string())
            .collect()
    }

    /// Command counts of the arm under `namespace` (`"/PSM1"`).
    pub fn stats(&self, namespace: &str) -> Option<CommandStats> {
        self.arms
            .iter()
            .find(|a| a.topics.namespace() == namespace)
            .map(|a| a.stats)
    }

    /// The arm under `namespace`, e.g. to inspect it in a test.
    pub fn arm_mut(&mut self, namespace: &str) -> Option<&mut A> {
        self.arms
            .iter_mut()
            .find(|a| a.topics.namespace() == namespace)
            .map(|a| &mut a.arm)
    }

    /// What the arm under `namespace` has exchanged, per topic suffix: the messages published
    /// on each state topic and `error`, and the DDS sequence number of the last message taken
    /// on each command topic ([`TopicCounts`]; the lockstep link's barrier).
    pub fn counts(&self, namespace: &str) -> Option<(TopicCounts, TopicCounts)> {
        self.arms
            .iter()
            .find(|a| a.topics.namespace() == namespace)
            .map(|a| (a.pubs.counts(), a.subs.counts()))
    }

    /// [`ArmServer::step`], publishing every state topic (and `operating_state`) now whether
    /// due or not; the next publish is then a period later.
    pub fn publish_now(&mut self, now: Duration) {
        for ep in &mut self.arms {
            ep.next_publish = Duration::ZERO;
            ep.next_heartbeat = Duration::ZERO;
        }
        self.step(now);
    }

    /// One step at arm-clock time `now`: every waiting command is read, checked and applied
    /// (state commands first), then the state topics are published when due.
    pub fn step(&mut self, now: Duration) {
        let period = Duration::from_secs_f64(1.0 / self.opts.rate_hz.clamp(0.1, 10_000.0));
        let ros_now = self.ros_epoch + now;
        for ep in &mut self.arms {
            let commands = ep.read_commands(ros_now, self.opts.max_command_age);
            for (what, c) in commands {
                match c {
                    Ok(c) => ep.apply(what, c, ros_now),
                    Err(r) => {
                        ep.stats.refused += 1;
                        ep.report(what, &r.to_string(), ros_now);
                    }
                }
            }
            ep.publish_state(
                now,
                self.ros_epoch,
                ros_now,
                self.opts.state_heartbeat,
                now >= ep.next_publish,
            );
            if now >= ep.next_publish {
                // the next due time on the period's grid; skip the missed ones
                let mut next = ep.next_publish + period;
                if next <= now {
                    next = now + period;
                }
                ep.next_publish = next;
            }
        }
    }

    /// Runs [`ArmServer::step`] every [`ServerOptions::poll_period`] on `clock` (the arms'
    /// clock) until `stop` is set.
    pub fn run<C: Clock>(&mut self, clock: &C, stop: &AtomicBool) {
        let mut next = clock.now();
        while !stop.load(Ordering::Acquire) {
            self.step(clock.now());
            next += self.opts.poll_period;
            let now = clock.now();
            if next < now {
                next = now;
            }
            clock.sleep_until(next);
        }
    }
}

impl<A, E> Endpoint<A>
where
    A: Arm<Error = E> + Gripper,
    E: mts_hal::Error,
{
    fn read_commands(
        &mut self,
        ros_now: Duration,
        max_age: Option<Duration>,
    ) -> Vec<(&'static str, Result<Command, Refusal>)> {
        let fresh = |h: &msg::Header| -> Result<(), Refusal> {
            let (Some(max), Some(t)) = (max_age, h.stamp.to_duration()) else {
                return Ok(());
            };
            if h.stamp.is_zero() {
                return Ok(());
            }
            let (age, dir) = if t <= ros_now {
                (ros_now - t, "before")
            } else {
                (t - ros_now, "after")
            };
            if age > max {
                return Err(Refusal::Stale {
                    age_ms: age.as_secs_f64() * 1e3,
                    dir,
                    max_ms: max.as_secs_f64() * 1e3,
                });
            }
            Ok(())
        };
        let joints = self.arm.configuration_js().to_vec();
        let mut out = Vec::new();
        let s = &mut self.subs;
        for m in s.state_command.drain() {
            let c = fresh(&m.header).and_then(|()| {
                m.string
                    .parse::<StateCommand>()
                    .map(Command::State)
                    .map_err(|_| Refusal::StateCommand(m.string.clone()))
            });
            out.push(("state_command", c));
        }
        for m in s.move_jp.drain() {
            let c = fresh(&m.header)
                .and_then(|()| Ok(Command::MoveJp(convert::joint_positions(&m, &joints)?)));
            out.push(("move_jp", c));
        }
        for m in s.move_cp.drain() {
            let c = fresh(&m.header)
                .and_then(|()| Ok(Command::MoveCp(convert::pose_from_msg(&m.pose)?)));
            out.push(("move_cp", c));
        }
        for m in s.servo_jp.drain() {
            let c = fresh(&m.header)
                .and_then(|()| Ok(Command::ServoJp(convert::joint_positions(&m, &joints)?)));
            out.push(("servo_jp", c));
        }
        for m in s.servo_cp.drain() {
            let c = fresh(&m.header)
                .and_then(|()| Ok(Command::ServoCp(convert::pose_from_msg(&m.pose)?)));
            out.push(("servo_cp", c));
        }
        for m in s.jaw_move_jp.drain() {
            let c =
                fresh(&m.header).and_then(|()| Ok(Command::JawMoveJp(convert::jaw_position(&m)?)));
            out.push(("jaw/move_jp", c));
        }
        for m in s.jaw_servo_jp.drain() {
            let c =
                fresh(&m.header).and_then(|()| Ok(Command::JawServoJp(convert::jaw_position(&m)?)));
            out.push(("jaw/servo_jp", c));
        }
        out
    }

    fn apply(&mut self, what: &'static str, c: Command, ros_now: Duration) {
        let r = match c {
            Command::State(s) => self.arm.state_command(s),
            Command::ServoJp(q) => self.arm.servo_jp(&q),
            Command::MoveJp(q) => self.arm.move_jp(&q),
            Command::ServoCp(p) => self.arm.servo_cp(&p),
            Command::MoveCp(p) => self.arm.move_cp(&p),
            Command::JawServoJp(a) => self.arm.jaw_servo_jp(a),
            Command::JawMoveJp(a) => self.arm.jaw_move_jp(a),
        };
        if let Err(e) = r {
            // a decorator's refusal is counted as refused (nothing reached the arm); the
            // arm's own as failed
            if is_guard_refusal(&e) {
                self.stats.refused += 1;
            } else {
                self.stats.failed += 1;
            }
            self.report(what, &e.to_string(), ros_now);
        } else {
            self.stats.accepted += 1;
        }
    }

    fn report(&mut self, what: &str, why: &str, ros_now: Duration) {
        let text = format!("{}: {what} refused: {why}", self.topics.arm_name());
        tracing::info!("{text}");
        let m = msg::StringStamped {
            header: convert::header(msg::Time::from_duration(ros_now), ""),
            string: text,
        };
        publish(&mut self.pubs.error, m, &mut self.stats);
    }

    fn publish_state(
        &mut self,
        now: Duration,
        ros_epoch: Duration,
        ros_now: Duration,
        heartbeat: Duration,
        due: bool,
    ) {
        let stamp = |t: Duration| convert::stamp(ros_epoch, t);
        let arm_name = self.topics.arm_name().to_string();
        if let Ok(s) = self.arm.operating_state() {
            let changed = self.last_state.as_ref() != Some(&s);
            // busy rising alone: a streamed command waiting for the driver's next IO cycle
            // shows as busy for less than a cycle; it is reported once it lasts BUSY_SETTLE
            let busy_rose = self.last_state.as_ref().is_some_and(|l| {
                !l.is_busy
                    && s.is_busy
                    && l.state == s.state
                    && l.is_homed == s.is_homed
                    && l.fault_reason == s.fault_reason
            });
            let settled = if busy_rose {
                let since = *self.busy_since.get_or_insert(now);
                now.saturating_sub(since) >= BUSY_SETTLE
            } else {
                self.busy_since = None;
                true
            };
            if (changed && settled) || now >= self.next_heartbeat {
                self.busy_since = None;
                let m = convert::operating_state_msg(
                    &s,
                    convert::header(msg::Time::from_duration(ros_now), ""),
                );
                publish(&mut self.pubs.operating_state, m, &mut self.stats);
                if let (true, Some(reason)) = (changed, &s.fault_reason) {
                    let m = msg::StringStamped {
                        header: convert::header(msg::Time::from_duration(ros_now), ""),
                        string: format!("{arm_name}: FAULT: {reason}"),
                    };
                    publish(&mut self.pubs.error, m, &mut self.stats);
                }
                self.next_heartbeat = now + heartbeat;
                self.last_state = Some(s);
            }
        }
        if !due {
            return;
        }
        let frame = format!("{arm_name}_base");
        if let Ok(js) = self.arm.measured_js() {
            let m = convert::joint_state_msg(
                &js,
                &self.names,
                convert::header(stamp(js.timestamp), ""),
            );
            publish(&mut self.pubs.measured_js, m, &mut self.stats);
        }
        if let Ok(js) = self.arm.setpoint_js() {
            let m = convert::joint_state_msg(
                &js,
                &self.names,
                convert::header(stamp(js.timestamp), ""),
            );
            publish(&mut self.pubs.setpoint_js, m, &mut self.stats);
        }
        if let Ok(cp) = self.arm.measured_cp() {
            let h = convert::header(stamp(cp.timestamp), &frame);
            let tw = self
                .last_cp
                .as_ref()
                .map(|b| convert::twist_between(b, &cp))
                .unwrap_or_default();
            publish(
                &mut self.pubs.measured_cv,
                msg::TwistStamped {
                    header: h.clone(),
                    twist: tw,
                },
                &mut self.stats,
            );
            publish(
                &mut self.pubs.measured_cp,
                convert::pose_stamped_msg(&cp, h),
                &mut self.stats,
            );
            self.last_cp = Some(cp);
        }
        if let Ok(cp) = self.arm.setpoint_cp() {
            let h = convert::header(stamp(cp.timestamp), &frame);
            publish(
                &mut self.pubs.setpoint_cp,
                convert::pose_stamped_msg(&cp, h),
                &mut self.stats,
            );
        }
        let jaw = vec!["jaw".to_string()];
        if let Ok(js) = self.arm.jaw_measured_js() {
            let m = convert::joint_state_msg(&js, &jaw, convert::header(stamp(js.timestamp), ""));
            publish(&mut self.pubs.jaw_measured_js, m, &mut self.stats);
        }
        if let Ok(js) = self.arm.jaw_setpoint_js() {
            let m = convert::joint_state_msg(&js, &jaw, convert::header(stamp(js.timestamp), ""));
            publish(&mut self.pubs.jaw_setpoint_js, m, &mut self.stats);
        }
    }
}

/// Whether `e` is a decorator's refusal (`LimitViolated` or `InvalidArgument` raised before the
/// arm), judged by its kind: a decorator's errors have those kinds, and so do an arm's own
/// argument checks, which also refuse before anything is sent.
fn is_guard_refusal<E: mts_hal::Error>(e: &E) -> bool {
    matches!(
        e.kind(),
        mts_hal::ErrorKind::LimitViolated | mts_hal::ErrorKind::InvalidArgument
    )
}

/// The guard error type of a [`Guarded`] arm (for matching in callers).
pub type GuardedError<E> = GuardError<GuardError<GuardError<E>>>;
