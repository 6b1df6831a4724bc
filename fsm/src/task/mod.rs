//! [`SutureTask`]: the multi-throw suturing state machine of Figure 6.1.
//!
//! ```text
//!  Idle ─start()→ Plan ──→ per throw: S1 orient → S2 insert → S3 grasp → S4 pull → S5 hand-off ─┐
//!                  │                    ▲  ▲          ▲                              │          │
//!                  │ infeasible         │  └── N.I. ──┼── recover (retract/release) ─┘          │
//!                  ▼                    │   G.P./H.O. ┘   (bounded attempts)                    │
//!                Failed ◄── final failure                 next throw ◄──────────────────────────┘
//! ```
//!
//! The machine is driven by [`SutureTask::step`], once per control period: each call streams
//! one set point to each moving arm and, when both arms are idle, runs the next piece of logic of
//! the current state (perceive, decide, queue motions). Nothing blocks, so a simulator can step it
//! in lockstep; [`SutureTask::run`] is the plain loop that sleeps on the [`Clock`] between steps.
//!
//! Both arms are wrapped in the HAL's safety decorators (joint limits, streamed tip speed, a
//! workspace box) before the machine touches them. Every transition is logged with the clock's
//! time and a reason; failures are classified N.I. (S1, S2), G.P. (S3, S4) or H.O. (S5), retried
//! a bounded number of times when the cause allows it, and summarised in the [`RunReport`].
//!
//! | module | what |
//! |---|---|
//! | `phase` | the states and stages, their labels and failure classes |
//! | `state` | the machine's memory, grouped by what shares it |
//! | `frames` | where the jaws and the needle are believed to be; goals to the motion lanes |
//! | `sensing` | perception with retries, the belief update, the grasp-held check |
//! | `jaw_zero` | set-up: each jaw's zero reference, against which the jaw checks read |
//! | `grasping` | the grasp mechanics S0, S3 and S5 share (approach, close, jaw check, re-grasp) |
//! | `plan` | planning the throws, the thread check before each, the step to the next |
//! | `calibrate` | S0 calibration |
//! | `orient` | S1 orient |
//! | `insert` | S2 insert |
//! | `grasp` | S3 grasp and the pull through the tissue |
//! | `pull` | S4 pull |
//! | `hand_off` | S5 hand-off |
//! | `recover` | failures and recovery |

mod calibrate;
mod frames;
mod grasp;
mod grasping;
mod hand_off;
mod insert;
mod jaw_zero;
mod orient;
mod phase;
mod plan;
mod pull;
mod reach;
mod recover;
mod sensing;
mod state;

use crate::belief::ArmErrors;
use crate::config::{ArmSafety, ConfigError, TaskConfig};
use crate::motion::{Lane, MotionParams};
use crate::perception::{NeedleEstimate, NeedlePerception};
use crate::planning::{SurgeonInput, ThrowPlan, ThrowPlanner};
use crate::report::{FailureCause, FailureMode, Role, RunReport, TaskOutcome, Transition};
use mts_hal::limits::{JointLimitGuard, VelocityLimitGuard, WorkspaceLimitGuard};
use mts_hal::{Arm, Clock, Gripper, HalError, StereoCamera, StereoFrame, TrajectoryLimits};
use nalgebra::{Isometry3, Vector3};
use phase::Phase;
use recover::arm_cause;
use state::{
    AlongArcShift, Attempts, Belief, Bookkeeping, Calibration, Grips, Insertion, JawZero, Pulling,
    Rig, Sensing, Thread,
};
use std::sync::Arc;
use std::time::Duration;

/// Default margin of the grasp arc parameters inside the SNAP's graspable range, rad (0.15 rad =
/// 2.5 mm of arc on the report's needle): a grasp that lands by the tracker's and the arms'
/// residual error (≈ 1 mm along the arc) beyond the planned point must still reach both
/// contacts, or the needle is pinched unseated and slips.
pub const GRASP_MARGIN_RAD: f64 = 0.15;

/// An arm as the state machine holds it: wrapped in the joint-limit, velocity and workspace
/// decorators of [`mts_hal::limits`].
pub type Guarded<A> = WorkspaceLimitGuard<VelocityLimitGuard<JointLimitGuard<A>, Arc<dyn Clock>>>;

/// What [`SutureTask::step`] reports.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum TaskStatus {
    /// Call `step` again after one period.
    Running,
    /// Finished (success or failure): see [`SutureTask::report`].
    Finished,
}

/// Errors of setting the machine up (failures during the task go into the report instead).
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum TaskError {
    /// A setting is unusable.
    #[error(transparent)]
    Config(#[from] ConfigError),
    /// The camera calibration has no registration for an arm.
    #[error("the stereo calibration has no camera-to-robot registration for arm {arm}")]
    NoRegistration {
        /// The arm's name.
        arm: String,
    },
    /// An arm refused the set-up commands.
    #[error("arm {arm} refused set-up: {error}")]
    Arm {
        /// The arm's name.
        arm: String,
        /// The HAL error.
        error: HalError,
    },
    /// `start` was called while a task runs.
    #[error("a task is already running")]
    AlreadyRunning,
}

/// What [`SutureTask::jaw_belief`] reports of one arm's jaw (world frame).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct JawBelief {
    /// The jaw as the arm reports it, corrected by the arm's error belief.
    pub believed: Isometry3<f64>,
    /// The jaw as the arm reports it (registered base, reported tip, jaw in tip).
    pub raw: Isometry3<f64>,
    /// The needle pose the arm's last grasp approach aimed at.
    pub aimed_needle: Isometry3<f64>,
}

/// The multi-throw suturing state machine over two arms `A` (right = index 0, left = index 1),
/// a stereo camera `S`, a planner `P` and a needle perception `N`.
///
/// To mix arms of different drivers, use `A = Box<dyn Manipulator<Error = HalError>>` (see
/// [`crate::Manipulator`] and [`crate::erase`]).
pub struct SutureTask<A, S, P, N>
where
    A: Arm + Gripper,
    S: StereoCamera,
    P: ThrowPlanner,
    N: NeedlePerception,
{
    cfg: TaskConfig,
    grips: Grips,
    rig: Rig<A, S>,
    planner: P,
    perception: N,
    belief: Belief,
    seen: Sensing,
    jaws: JawZero,
    cal: Calibration,
    ins: Insertion,
    pulling: Pulling,
    thread: Thread,
    book: Bookkeeping,
    report: RunReport,
}

impl<A, S, P, N> std::fmt::Debug for SutureTask<A, S, P, N>
where
    A: Arm + Gripper,
    S: StereoCamera,
    P: ThrowPlanner,
    N: NeedlePerception,
{
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("SutureTask")
            .field("phase", &self.book.phase.label())
            .field("throw", &self.book.throw)
            .field("holder", &self.belief.holder)
            .finish_non_exhaustive()
    }
}

/// Largest angle between a jaw's direction and its arm's shaft that the task asks for, rad (60°):
/// a dVRK PSM's wrist pitches and yaws ±80° at most, and the task keeps a margin for the
/// motion that follows (insertion turns the jaw about its own axis, which keeps the angle).
pub const MAX_JAW_TO_SHAFT_RAD: f64 = std::f64::consts::FRAC_PI_3;

fn guard<A: Arm + Gripper>(
    arm: A,
    safety: &ArmSafety,
    clock: Arc<dyn Clock>,
    period: f64,
) -> Guarded<A> {
    let joints = JointLimitGuard::new(arm, safety.joint_margin);
    let speed = VelocityLimitGuard::new(
        joints,
        clock,
        1.0,
        safety.max_tip_speed,
        Duration::from_secs_f64(period),
    );
    WorkspaceLimitGuard::new(speed, safety.workspace)
}

fn secs(d: Duration) -> f64 {
    d.as_secs_f64()
}

fn pos(p: &Isometry3<f64>) -> [f64; 3] {
    let v = p.translation.vector;
    [v.x, v.y, v.z]
}

impl<A, S, P, N> SutureTask<A, S, P, N>
where
    A: Arm + Gripper,
    S: StereoCamera,
    P: ThrowPlanner,
    N: NeedlePerception,
{
    /// Sets the machine up: validates `config`, looks up each arm's camera registration by its
    /// name in the camera's calibration, wraps both arms in the safety decorators and sets their
    /// trajectory limits to the configured speeds. The right arm is assumed to hold the needle
    /// at `N_S` (the SNAP rest pose at `handling.suture_grasp_s`), as at the start of Figure 6.1.
    ///
    /// # Errors
    /// [`TaskError::Config`], [`TaskError::NoRegistration`], or [`TaskError::Arm`] if an arm
    /// refuses its trajectory limits.
    pub fn new(
        config: TaskConfig,
        right: A,
        left: A,
        camera: S,
        planner: P,
        perception: N,
        clock: Arc<dyn Clock>,
    ) -> Result<Self, TaskError> {
        config.validate()?;
        let snap = config.snap.unwrap_or_default();
        let (lo, hi) = snap
            .graspable_range(&config.needle)
            .map_err(|e| ConfigError {
                field: "snap",
                reason: e.to_string(),
            })?;
        let suture_s = config
            .handling
            .suture_grasp_s
            .unwrap_or(lo + GRASP_MARGIN_RAD);
        let tip_s = config.handling.tip_grasp_s.unwrap_or(hi - GRASP_MARGIN_RAD);
        for (field, s) in [
            ("handling.suture_grasp_s", suture_s),
            ("handling.tip_grasp_s", tip_s),
        ] {
            if !(s >= lo && s <= hi) {
                return Err(ConfigError {
                    field,
                    reason: format!("{s} rad is outside the graspable range [{lo}, {hi}] rad"),
                }
                .into());
            }
        }
        let registration = |arm: &A| {
            camera
                .calibration()
                .registration(arm.name())
                .map(|cam_in_base| cam_in_base.inverse())
                .ok_or_else(|| TaskError::NoRegistration {
                    arm: arm.name().to_string(),
                })
        };
        let base_in_world = [registration(&right)?, registration(&left)?];
        let mut arms = [
            guard(right, &config.right_safety, clock.clone(), config.period),
            guard(left, &config.left_safety, clock.clone(), config.period),
        ];
        for arm in arms.iter_mut() {
            let limits = TrajectoryLimits {
                linear_speed: config.speeds.free,
                angular_speed: config.speeds.angular,
                ..arm.trajectory_limits()
            };
            arm.set_trajectory_limits(limits)
                .map_err(|e| TaskError::Arm {
                    arm: arm.name().to_string(),
                    error: HalError::from_error(&e),
                })?;
        }
        let needle_in_jaw =
            snap.needle_in_jaw(&config.needle, suture_s)
                .map_err(|e| ConfigError {
                    field: "handling.suture_grasp_s",
                    reason: e.to_string(),
                })?;
        let params = MotionParams {
            period: config.period,
            angular: config.speeds.angular,
            jaw_speed: config.speeds.jaw,
            settle_tolerance: config.settle_tolerance,
            settle_timeout: Duration::from_secs_f64(config.settle_timeout),
        };
        let report = RunReport {
            outcome: TaskOutcome::Running,
            throws_planned: 0,
            throws_completed: 0,
            throws_attempted: 0,
            total_time: 0.0,
            throws: Vec::new(),
            transitions: Vec::new(),
            thread_budget: config.thread.length - config.thread.tail,
            thread_remaining: config.thread.length - config.thread.tail,
            snap: config.snap.is_some(),
            top_speed: config.speeds.free,
            arm_resets: 0,
            grasp_slips: 0,
            estimates_rejected: 0,
        };
        let now = clock.now();
        let free = config.thread.length - config.thread.tail;
        Ok(Self {
            grips: Grips {
                snap,
                suture_s,
                tip_s,
                graspable: (lo, hi),
            },
            rig: Rig {
                arms,
                lanes: [Lane::new(), Lane::new()],
                base_in_world,
                params,
                camera,
                clock,
            },
            planner,
            perception,
            belief: Belief {
                errors: {
                    // the right arm holds the needle at the start
                    let mut right = ArmErrors::new(&config.belief);
                    right.regrasp(&config.belief, config.snap.is_some(), &needle_in_jaw);
                    [right, ArmErrors::new(&config.belief)]
                },
                pivot: Vector3::zeros(),
                holder: Some(Role::Right),
                grasp_nominal: needle_in_jaw,
                needle_in_jaw,
                grasp_needle: Isometry3::identity(),
                before_motion: None,
                along_arc: [AlongArcShift::Untried; 2],
                at_hand_off: None,
            },
            seen: Sensing {
                frame: StereoFrame::default(),
                misses: 0,
                last_estimate: None,
                regrasped: false,
                frame_age: Duration::ZERO,
                stale_waits: 0,
            },
            jaws: JawZero::default(),
            cal: Calibration {
                left_calibrated: false,
                calibrating: false,
                rounds: 0,
                residual: f64::INFINITY,
                grasp_search: 0,
                retry_search: [0; 2],
            },
            ins: Insertion {
                path: Vec::with_capacity(256),
                progress: 0,
                check_due: false,
                approach_goals: Vec::with_capacity(4),
                inserted: Vec::with_capacity(256),
                servo_iter: 0,
                far_estimates: 0,
            },
            pulling: Pulling::default(),
            thread: Thread { free, pending: 0.0 },
            book: Bookkeeping {
                input: None,
                plans: Vec::new(),
                throw: 0,
                phase: Phase::Idle,
                attempts: Attempts::default(),
                pending: None,
                started_at: now,
                last_step: now,
                throw_started: now,
            },
            report,
            cfg: config,
        })
    }

    /// Starts a task for the surgeon's `input`: the next [`SutureTask::step`] plans the throws.
    ///
    /// # Errors
    /// [`TaskError::AlreadyRunning`] if a task is under way.
    pub fn start(&mut self, input: SurgeonInput) -> Result<(), TaskError> {
        if !matches!(self.book.phase, Phase::Idle | Phase::Done | Phase::Failed) {
            return Err(TaskError::AlreadyRunning);
        }
        // the world-frame errors turn about the wound's centre (where the work is)
        if !input.wound_path.is_empty() {
            let sum = input
                .wound_path
                .iter()
                .fold(Vector3::zeros(), |a, p| a + p.coords);
            self.belief.pivot = sum / input.wound_path.len() as f64;
        }
        self.book.input = Some(input);
        self.perception.reset();
        let now = self.rig.clock.now();
        self.book.started_at = now;
        self.book.last_step = now;
        self.report.transitions.clear();
        self.report.throws.clear();
        self.report.outcome = TaskOutcome::Running;
        let h = self.cfg.handling;
        if h.jaw_sensing && h.jaw_zero_reference && !self.jaws.done {
            self.transition(
                Phase::JawZero(phase::JawZeroStage::Close),
                "surgeon input received; referencing the jaws".into(),
            );
        } else {
            self.transition(Phase::Plan, "surgeon input received".into());
        }
        Ok(())
    }

    /// Runs the task to its end: `start(input)`, then `step()` once per control period, sleeping
    /// on the clock until each next period (a virtual clock jumps there).
    ///
    /// # Errors
    /// As [`SutureTask::start`].
    pub fn run(&mut self, input: SurgeonInput) -> Result<&RunReport, TaskError> {
        self.start(input)?;
        let period = self.cfg.period_duration();
        let mut deadline = self.rig.clock.now();
        loop {
            if self.step() == TaskStatus::Finished {
                break;
            }
            deadline += period;
            self.rig.clock.sleep_until(deadline);
        }
        Ok(&self.report)
    }

    /// The report so far (complete once `step` returned [`TaskStatus::Finished`]).
    pub fn report(&self) -> &RunReport {
        &self.report
    }

    /// The settings.
    pub fn config(&self) -> &TaskConfig {
        &self.cfg
    }

    /// The plans of the throws (empty before planning).
    pub fn plans(&self) -> &[ThrowPlan] {
        &self.book.plans
    }

    /// The current state, e.g. `"s2 insert/advance"`.
    pub fn state_label(&self) -> String {
        self.book.phase.label()
    }

    /// Index of the current throw.
    pub fn current_throw(&self) -> usize {
        self.book.throw
    }

    /// Which arm the machine believes holds the needle.
    pub fn holder(&self) -> Option<Role> {
        self.belief.holder
    }

    /// The last accepted needle estimate (world frame), if any.
    pub fn last_estimate(&self) -> Option<&NeedleEstimate> {
        self.seen.last_estimate.as_ref()
    }

    /// Where the machine believes the needle is (world frame): carried by the holding arm's
    /// corrected kinematics and the grasp belief, or the last estimate when no arm holds it.
    pub fn believed_needle_in_world(&mut self) -> Isometry3<f64> {
        self.predicted_needle()
    }

    /// Where the machine believes `role`'s jaw is (world frame): its reported kinematics
    /// corrected by the arm's error belief, and uncorrected (`raw`), with the needle pose the
    /// last grasp approach aimed at. For a simulator or a test comparing a grasp's aim with
    /// the truth; `None` when the arm does not answer.
    pub fn jaw_belief(&mut self, role: Role) -> Option<JawBelief> {
        let raw = self.raw_jaw_in_world(role).ok()?;
        Some(JawBelief {
            believed: self.belief.errors[role.index()].jaw(&raw),
            raw,
            aimed_needle: self.belief.grasp_needle,
        })
    }

    /// The raw arm inside its safety decorators (for a simulator or a test).
    pub fn arm_mut(&mut self, role: Role) -> &mut A {
        self.rig.arms[role.index()].inner().inner().inner()
    }

    /// The camera.
    pub fn camera_mut(&mut self) -> &mut S {
        &mut self.rig.camera
    }

    /// The perception.
    pub fn perception_mut(&mut self) -> &mut N {
        &mut self.perception
    }

    /// The planner.
    pub fn planner_mut(&mut self) -> &mut P {
        &mut self.planner
    }

    /// One control period: streams the next set point of every moving arm, and when both arms
    /// are idle runs the next piece of the current state's logic. Never blocks.
    pub fn step(&mut self) -> TaskStatus {
        if matches!(self.book.phase, Phase::Idle | Phase::Done | Phase::Failed) {
            return TaskStatus::Finished;
        }
        let now = self.rig.clock.now();
        self.account(now);
        if secs(now.saturating_sub(self.book.started_at)) > self.cfg.max_task_time {
            self.fail(FailureCause::TaskTimeout, None);
            return self.status();
        }
        for (i, role) in [Role::Right, Role::Left].into_iter().enumerate() {
            if let Err(e) = self.rig.lanes[i].tick(&mut self.rig.arms[i], now, &self.rig.params) {
                self.fail(arm_cause(role, e), None);
                return self.status();
            }
        }
        if matches!(self.book.phase, Phase::Insert(_)) && self.rig.lanes[0].is_moving() {
            if let Ok(tip) = self.held_tip_in_world(Role::Right) {
                if let Some(r) = self.report.throws.get_mut(self.book.throw) {
                    r.executed_tip_path.push(pos(&tip));
                }
            }
        }
        if self.rig.lanes.iter().all(|l| l.is_idle()) {
            if let Err(cause) = self.advance() {
                let mode = match cause {
                    FailureCause::ThreadExhausted { .. } => Some(FailureMode::Thread),
                    FailureCause::PlannerInfeasible { .. } if self.book.phase == Phase::Plan => {
                        Some(FailureMode::Planning)
                    }
                    _ => None,
                };
                self.fail(cause, mode);
            }
        }
        self.status()
    }

    fn status(&self) -> TaskStatus {
        if matches!(self.book.phase, Phase::Done | Phase::Failed) {
            TaskStatus::Finished
        } else {
            TaskStatus::Running
        }
    }

    fn account(&mut self, now: Duration) {
        let dt = secs(now.saturating_sub(self.book.last_step));
        self.book.last_step = now;
        self.report.total_time = secs(now.saturating_sub(self.book.started_at));
        let Some(r) = self.report.throws.get_mut(self.book.throw) else {
            return;
        };
        let t = &mut r.step_times;
        if self.cal.calibrating {
            t.calibration += dt;
            return;
        }
        match self.book.phase {
            Phase::Orient(_) => t.orient += dt,
            Phase::Insert(_) => t.insert += dt,
            Phase::Grasp(..) => t.grasp += dt,
            Phase::Pull(_) => t.pull += dt,
            Phase::HandOff(_) => t.handoff += dt,
            Phase::Recover(..) => t.recovery += dt,
            _ => {}
        }
    }

    fn transition(&mut self, to: Phase, reason: String) {
        let time = secs(self.rig.clock.now().saturating_sub(self.book.started_at));
        let throw = match to {
            Phase::Idle | Phase::JawZero(_) | Phase::Plan => None,
            _ => Some(self.book.throw),
        };
        self.report.transitions.push(Transition {
            time,
            throw,
            from: self.book.phase.label(),
            to: to.label(),
            reason,
        });
        self.book.phase = to;
    }

    // ---------------------------------------------------------------- the states

    fn advance(&mut self) -> Result<(), FailureCause> {
        match self.book.phase {
            Phase::Idle | Phase::Done | Phase::Failed => Ok(()),
            Phase::JawZero(s) => self.jaw_zero(s),
            Phase::Plan => self.plan(),
            Phase::Calibrate(s) => self.calibrate(s),
            Phase::Orient(s) => self.orient(s),
            Phase::Insert(s) => self.insert(s),
            Phase::Grasp(s, after) => self.grasp(s, after),
            Phase::Pull(s) => self.pull(s),
            Phase::HandOff(s) => self.hand_off(s),
            Phase::Recover(mode, s) => self.recover(mode, s),
        }
    }
}
