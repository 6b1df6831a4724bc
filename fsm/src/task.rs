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

use crate::belief::{ArmErrors, Outlier};
use crate::config::{ArmSafety, ConfigError, TaskConfig};
use crate::geometry::{
    align_with_image_plane, arc_parameter, helix_turn_length, interpolate, offset_along,
    pose_error, rotate_about_centre,
};
use crate::motion::{Lane, MotionParams, Segment};
use crate::perception::{NeedleEstimate, NeedleHint, NeedlePerception};
use crate::planning::{SurgeonInput, ThrowPlan, ThrowPlanner};
use crate::report::{
    FailureCause, FailureMode, FailureRecord, ReplanRecord, Role, RunReport, TaskOutcome,
    ThrowOutcome, ThrowReport, Transition,
};
use mts_hal::limits::{JointLimitGuard, VelocityLimitGuard, WorkspaceLimitGuard};
use mts_hal::{
    Arm, Clock, Error, ErrorKind, Gripper, HalError, JawContact, NeedleFace, OperatingState,
    SnapJaw, StateCommand, StereoCamera, StereoFrame, TrajectoryLimits,
};
use nalgebra::{Isometry3, Point3, Translation3, Vector3};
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

#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum OrientStage {
    Locate,
    Refine,
}

#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum CalibrateStage {
    Present,
    Locate,
    Close,
    Release,
    Separate,
    Check,
    Turn,
}

#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum InsertStage {
    Approach,
    Servo,
    Advance,
    Exit,
}

#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum GraspStage {
    Locate,
    Close,
    Release,
    Verify,
    Check,
    Pulling,
}

/// What follows a successful grasp by the left arm.
/// The correction of an arm's error along the needle that an unseated grasp near an end of the
/// graspable range suggests (applied at most once per arm).
#[derive(Debug, Clone, Copy, PartialEq)]
enum AlongArcShift {
    /// Not tried yet.
    Untried,
    /// Applied (the jaw-frame shift, m); the next jaw check confirms or takes it back.
    Applied(Vector3<f64>),
    /// Confirmed by a seated grasp, or taken back.
    Settled,
}

/// What one look at the needle gave (`perceive_maybe_hidden`).
#[derive(Debug, Clone)]
enum Sight {
    /// An accepted estimate.
    Seen(NeedleEstimate),
    /// Not seen yet; a retry wait is queued.
    Retry,
    /// Not seen within the retries (why): go on from the belief.
    Hidden(String),
}

#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum AfterGrasp {
    /// Pull through the tissue about the centre of curvature, then S4.
    Pull,
    /// The needle is already out (re-grasp after a failed hand-off): straight to S5.
    HandOff,
}

#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum PullStage {
    Start,
    Check,
}

#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum HandOffStage {
    Align,
    Locate,
    Exchange,
    Release,
    Separate,
    Check,
}

#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum RecoverStage {
    Reset,
    Retreat,
    Resume,
}

#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Phase {
    Idle,
    Plan,
    Calibrate(CalibrateStage),
    Orient(OrientStage),
    Insert(InsertStage),
    Grasp(GraspStage, AfterGrasp),
    Pull(PullStage),
    HandOff(HandOffStage),
    Recover(FailureMode, RecoverStage),
    Done,
    Failed,
}

impl Phase {
    fn label(&self) -> String {
        match self {
            Phase::Idle => "idle".into(),
            Phase::Plan => "plan".into(),
            Phase::Calibrate(s) => format!("s0 calibrate/{s:?}").to_lowercase(),
            Phase::Orient(s) => format!("S1 orient/{s:?}").to_lowercase(),
            Phase::Insert(s) => format!("S2 insert/{s:?}").to_lowercase(),
            Phase::Grasp(s, a) => format!("S3 grasp/{s:?} (then {a:?})").to_lowercase(),
            Phase::Pull(s) => format!("S4 pull/{s:?}").to_lowercase(),
            Phase::HandOff(s) => format!("S5 hand-off/{s:?}").to_lowercase(),
            Phase::Recover(m, s) => format!("recover {}/{s:?}", m.label()).to_lowercase(),
            Phase::Done => "done".into(),
            Phase::Failed => "failed".into(),
        }
    }

    fn step_name(&self) -> &'static str {
        match self {
            Phase::Calibrate(_) => "S0",
            Phase::Orient(_) => "S1",
            Phase::Insert(_) => "S2",
            Phase::Grasp(..) => "S3",
            Phase::Pull(_) => "S4",
            Phase::HandOff(_) => "S5",
            Phase::Recover(..) => "recovery",
            _ => "plan",
        }
    }

    /// The report's failure class of a failure in this state.
    fn failure_mode(&self) -> FailureMode {
        match self {
            Phase::Orient(_) | Phase::Insert(_) => FailureMode::NeedleInsertion,
            Phase::Grasp(..) | Phase::Pull(_) => FailureMode::GraspPull,
            Phase::HandOff(_) | Phase::Calibrate(_) => FailureMode::HandOff,
            Phase::Recover(m, _) => *m,
            Phase::Idle | Phase::Plan | Phase::Done | Phase::Failed => FailureMode::Planning,
        }
    }
}

#[derive(Debug, Clone, Copy, Default)]
struct Attempts {
    insertion: u32,
    grasp: u32,
    handoff: u32,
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
    snap: SnapJaw,
    suture_s: f64,
    tip_s: f64,
    /// The SNAP's graspable arc parameters `(lo, hi)`, rad.
    graspable: (f64, f64),
    /// Each arm's correction along the needle after an unseated grasp (see `jaw_check`).
    along_arc: [AlongArcShift; 2],
    arms: [Guarded<A>; 2],
    base_in_world: [Isometry3<f64>; 2],
    errors: [ArmErrors; 2],
    pivot: Vector3<f64>,
    grasp_nominal: Isometry3<f64>,
    verify_snapshot: Option<ArmErrors>,
    pull_remaining: f64,
    before_motion: Option<Isometry3<f64>>,
    /// The needle where the insertion left it, as the right arm believed it when S3 began: the
    /// channel the pull must follow (every piece of the pull aims at this pose turned about its
    /// centre, so that belief errors do not add up along the pull).
    pull_ref: Option<Isometry3<f64>>,
    lanes: [Lane; 2],
    camera: S,
    frame: StereoFrame,
    planner: P,
    perception: N,
    clock: Arc<dyn Clock>,
    params: MotionParams,
    input: Option<SurgeonInput>,
    plans: Vec<ThrowPlan>,
    path: Vec<Isometry3<f64>>,
    progress: usize,
    check_due: bool,
    approach_goals: Vec<Isometry3<f64>>,
    inserted: Vec<Isometry3<f64>>,
    throw: usize,
    phase: Phase,
    holder: Option<Role>,
    needle_in_jaw: Isometry3<f64>,
    grasp_needle: Isometry3<f64>,
    pending_free: f64,
    last_estimate: Option<NeedleEstimate>,
    regrasped: bool,
    servo_iter: u32,
    left_calibrated: bool,
    calibrating: bool,
    calibration_rounds: u32,
    calibration_residual: f64,
    grasp_search: usize,
    misses: u32,
    attempts: Attempts,
    pending: Option<FailureCause>,
    thread_free: f64,
    report: RunReport,
    started_at: Duration,
    last_step: Duration,
    throw_started: Duration,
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
            .field("phase", &self.phase.label())
            .field("throw", &self.throw)
            .field("holder", &self.holder)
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
        Ok(Self {
            thread_free: config.thread.length - config.thread.tail,
            snap,
            suture_s,
            tip_s,
            graspable: (lo, hi),
            along_arc: [AlongArcShift::Untried; 2],
            arms,
            base_in_world,
            errors: {
                // the right arm holds the needle at the start
                let mut right = ArmErrors::new(&config.belief);
                right.regrasp(&config.belief, config.snap.is_some(), &needle_in_jaw);
                [right, ArmErrors::new(&config.belief)]
            },
            pivot: Vector3::zeros(),
            grasp_nominal: needle_in_jaw,
            verify_snapshot: None,
            pull_remaining: 0.0,
            before_motion: None,
            pull_ref: None,
            lanes: [Lane::new(), Lane::new()],
            camera,
            frame: StereoFrame::default(),
            planner,
            perception,
            clock,
            params,
            input: None,
            plans: Vec::new(),
            path: Vec::with_capacity(256),
            progress: 0,
            check_due: false,
            approach_goals: Vec::with_capacity(4),
            inserted: Vec::with_capacity(256),
            throw: 0,
            phase: Phase::Idle,
            holder: Some(Role::Right),
            needle_in_jaw,
            grasp_needle: Isometry3::identity(),
            pending_free: 0.0,
            last_estimate: None,
            regrasped: false,
            servo_iter: 0,
            left_calibrated: false,
            calibrating: false,
            calibration_rounds: 0,
            calibration_residual: f64::INFINITY,
            grasp_search: 0,
            misses: 0,
            attempts: Attempts::default(),
            pending: None,
            report,
            started_at: now,
            last_step: now,
            throw_started: now,
            cfg: config,
        })
    }

    /// Starts a task for the surgeon's `input`: the next [`SutureTask::step`] plans the throws.
    ///
    /// # Errors
    /// [`TaskError::AlreadyRunning`] if a task is under way.
    pub fn start(&mut self, input: SurgeonInput) -> Result<(), TaskError> {
        if !matches!(self.phase, Phase::Idle | Phase::Done | Phase::Failed) {
            return Err(TaskError::AlreadyRunning);
        }
        // the world-frame errors turn about the wound's centre (where the work is)
        if !input.wound_path.is_empty() {
            let sum = input
                .wound_path
                .iter()
                .fold(Vector3::zeros(), |a, p| a + p.coords);
            self.pivot = sum / input.wound_path.len() as f64;
        }
        self.input = Some(input);
        self.perception.reset();
        let now = self.clock.now();
        self.started_at = now;
        self.last_step = now;
        self.report.transitions.clear();
        self.report.throws.clear();
        self.report.outcome = TaskOutcome::Running;
        self.transition(Phase::Plan, "surgeon input received".into());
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
        let mut deadline = self.clock.now();
        loop {
            if self.step() == TaskStatus::Finished {
                break;
            }
            deadline += period;
            self.clock.sleep_until(deadline);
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
        &self.plans
    }

    /// The current state, e.g. `"s2 insert/advance"`.
    pub fn state_label(&self) -> String {
        self.phase.label()
    }

    /// Index of the current throw.
    pub fn current_throw(&self) -> usize {
        self.throw
    }

    /// Which arm the machine believes holds the needle.
    pub fn holder(&self) -> Option<Role> {
        self.holder
    }

    /// The last accepted needle estimate (world frame), if any.
    pub fn last_estimate(&self) -> Option<&NeedleEstimate> {
        self.last_estimate.as_ref()
    }

    /// Where the machine believes the needle is (world frame): carried by the holding arm's
    /// corrected kinematics and the grasp belief, or the last estimate when no arm holds it.
    pub fn believed_needle_in_world(&mut self) -> Isometry3<f64> {
        self.predicted_needle()
    }

    /// The raw arm inside its safety decorators (for a simulator or a test).
    pub fn arm_mut(&mut self, role: Role) -> &mut A {
        self.arms[role.index()].inner().inner().inner()
    }

    /// The camera.
    pub fn camera_mut(&mut self) -> &mut S {
        &mut self.camera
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
        if matches!(self.phase, Phase::Idle | Phase::Done | Phase::Failed) {
            return TaskStatus::Finished;
        }
        let now = self.clock.now();
        self.account(now);
        if secs(now.saturating_sub(self.started_at)) > self.cfg.max_task_time {
            self.fail(FailureCause::TaskTimeout, None);
            return self.status();
        }
        for (i, role) in [Role::Right, Role::Left].into_iter().enumerate() {
            if let Err(e) = self.lanes[i].tick(&mut self.arms[i], now, &self.params) {
                self.fail(arm_cause(role, e), None);
                return self.status();
            }
        }
        if matches!(self.phase, Phase::Insert(_)) && self.lanes[0].is_moving() {
            if let Ok(tip) = self.held_tip_in_world(Role::Right) {
                if let Some(r) = self.report.throws.get_mut(self.throw) {
                    r.executed_tip_path.push(pos(&tip));
                }
            }
        }
        if self.lanes.iter().all(|l| l.is_idle()) {
            if let Err(cause) = self.advance() {
                let mode = match cause {
                    FailureCause::ThreadExhausted { .. } => Some(FailureMode::Thread),
                    FailureCause::PlannerInfeasible { .. } if self.phase == Phase::Plan => {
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
        if matches!(self.phase, Phase::Done | Phase::Failed) {
            TaskStatus::Finished
        } else {
            TaskStatus::Running
        }
    }

    fn account(&mut self, now: Duration) {
        let dt = secs(now.saturating_sub(self.last_step));
        self.last_step = now;
        self.report.total_time = secs(now.saturating_sub(self.started_at));
        let Some(r) = self.report.throws.get_mut(self.throw) else {
            return;
        };
        let t = &mut r.step_times;
        if self.calibrating {
            t.calibration += dt;
            return;
        }
        match self.phase {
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
        let time = secs(self.clock.now().saturating_sub(self.started_at));
        let throw = match to {
            Phase::Idle | Phase::Plan => None,
            _ => Some(self.throw),
        };
        self.report.transitions.push(Transition {
            time,
            throw,
            from: self.phase.label(),
            to: to.label(),
            reason,
        });
        self.phase = to;
    }

    // ---------------------------------------------------------------- frames and beliefs

    fn jaw_in_world(&mut self, role: Role) -> Result<Isometry3<f64>, FailureCause> {
        let i = role.index();
        let m = self.arms[i]
            .measured_cp()
            .map_err(|e| arm_cause(role, HalError::from_error(&e)))?;
        Ok(self.errors[i].jaw(&(self.base_in_world[i] * m.tip_in_base * self.cfg.jaw_in_tip)))
    }

    fn goal_in_base(&self, role: Role, jaw_in_world: &Isometry3<f64>) -> Isometry3<f64> {
        let i = role.index();
        let mut g = self.base_in_world[i].inverse()
            * self.errors[i].raw_for(jaw_in_world)
            * self.cfg.jaw_in_tip.inverse();
        // long products drift off the unit sphere; the safety guards insist on unit rotations
        g.rotation.renormalize();
        g
    }

    fn queue_move(&mut self, role: Role, jaw_goals_in_world: &[Isometry3<f64>], speed: f64) {
        let waypoints = jaw_goals_in_world
            .iter()
            .map(|g| self.goal_in_base(role, g))
            .collect();
        self.lanes[role.index()].push(Segment::Move { waypoints, speed });
    }

    fn queue_jaw(&mut self, role: Role, angle: f64) {
        self.lanes[role.index()].push(Segment::Jaw { angle });
    }

    fn queue_retreat(&mut self, role: Role) -> Result<(), FailureCause> {
        let jaw = self.jaw_in_world(role)?;
        let back = offset_along(&jaw, &Vector3::z(), -self.cfg.handling.retreat_distance);
        self.queue_move(role, &[back], self.cfg.speeds.free);
        Ok(())
    }

    fn believed_needle(&mut self, role: Role) -> Result<Isometry3<f64>, FailureCause> {
        Ok(self.jaw_in_world(role)? * self.needle_in_jaw)
    }

    fn held_tip_in_world(&mut self, role: Role) -> Result<Isometry3<f64>, FailureCause> {
        Ok(self.believed_needle(role)? * self.cfg.needle.tip_in_needle())
    }

    fn predicted_needle(&mut self) -> Isometry3<f64> {
        match self.holder {
            Some(role) => match self.believed_needle(role) {
                Ok(n) => n,
                Err(_) => self
                    .last_estimate
                    .as_ref()
                    .map(|e| e.needle_in_world)
                    .unwrap_or_else(Isometry3::identity),
            },
            None => self
                .last_estimate
                .as_ref()
                .map(|e| e.needle_in_world)
                .unwrap_or_else(Isometry3::identity),
        }
    }

    /// A new grasp by `role` with the nominal needle-in-jaw pose `nominal` (the SNAP rest pose,
    /// or where the needle was in the closing jaw without SNAP): the grasp belief restarts from
    /// its prior (see [`crate::belief`]).
    fn set_grasp(&mut self, role: Role, nominal: Isometry3<f64>) {
        let snap = self.cfg.snap.is_some();
        self.errors[role.index()].regrasp(&self.cfg.belief, snap, &nominal);
        self.grasp_nominal = nominal;
        self.needle_in_jaw = nominal;
        self.holder = Some(role);
        self.regrasped = true;
    }

    /// Queues `role`'s approach to grasp the needle seen at `needle_in_world` at arc parameter
    /// `s`: jaw open, to the stand-off and on to the rest pose of the reachable face
    /// ([`Self::grasp_rest_for`]), moved by `along` on the jaw's axis (the grasp search);
    /// remembers the needle pose for [`Self::closed_grasp`].
    fn approach_grasp(
        &mut self,
        role: Role,
        s: f64,
        needle_in_world: &Isometry3<f64>,
        along: f64,
    ) -> Result<(), FailureCause> {
        let rest = self.grasp_rest_for(role, s, needle_in_world)?;
        self.grasp_needle = *needle_in_world;
        let goal = offset_along(&(needle_in_world * rest.inverse()), &Vector3::z(), along);
        let pre = offset_along(&goal, &Vector3::z(), -self.cfg.handling.approach_distance);
        self.queue_jaw(role, mts_hal::gripper::JAW_OPEN_RAD);
        self.queue_move(role, &[pre, goal], self.cfg.speeds.free);
        Ok(())
    }

    /// `role`'s jaw closed on the needle approached by [`Self::approach_grasp`] at `s`: its
    /// nominal grasp is the SNAP rest pose of the face it closed on, or, for a flat jaw, where
    /// the needle was in the jaw; the grasp belief restarts ([`Self::set_grasp`]).
    fn closed_grasp(&mut self, role: Role, s: f64) -> Result<(), FailureCause> {
        let jaw = self.jaw_in_world(role)?;
        let in_jaw = jaw.inverse() * self.grasp_needle;
        let nominal = if self.cfg.snap.is_some() {
            self.grasp_rest(s, NeedleFace::of(&in_jaw))?
        } else {
            in_jaw
        };
        self.set_grasp(role, nominal);
        Ok(())
    }

    /// Reads `role`'s jaw after it closed on the needle at the planned `s` (before the other
    /// jaw lets go): `Some(cause)` if the jaws met (missed) or, with SNAP, stopped on the wire
    /// outside the groove (unseated; near an end of the graspable range the arm's believed
    /// error then moves along the needle, see the body). `None` for a good grasp, or with
    /// `handling.jaw_sensing` off.
    fn jaw_check(&mut self, role: Role, s: f64) -> Result<Option<FailureCause>, FailureCause> {
        if !self.cfg.handling.jaw_sensing {
            return Ok(None);
        }
        let i = role.index();
        let (contact, angle) = self.jaw_reading(role)?;
        Ok(match contact {
            JawContact::Seated => {
                if let AlongArcShift::Applied(_) = self.along_arc[i] {
                    self.along_arc[i] = AlongArcShift::Settled;
                }
                None
            }
            JawContact::Empty => {
                if role == Role::Left && !self.left_calibrated {
                    self.grasp_search += 1;
                }
                Some(FailureCause::JawEmpty {
                    role,
                    jaw_angle: angle,
                })
            }
            JawContact::Pinched => {
                // aimed near an end of the graspable range, the grasp landed past it by the
                // arm's error along the needle, which the camera cannot see (it moves the
                // jaw, not the needle) and which stays: at least the distance to that end.
                // The arm's jaw-frame error takes that much plus `unseated_shift` along the
                // needle's tangent, so that its next grasps land where aimed, in position
                // and in orientation (elsewhere the needle was pinched tilted: retry as is).
                // Tried once per arm: if the next grasp is pinched too the needle was tilted,
                // not overshot, and the shift is taken back.
                let (lo, hi) = self.graspable;
                let step = self.cfg.handling.unseated_shift;
                let (to_lo, to_hi) = (s - lo, hi - s);
                if let AlongArcShift::Applied(shift) = self.along_arc[i] {
                    self.errors[i].shift_kinematic(&-shift, 0.0);
                    self.along_arc[i] = AlongArcShift::Settled;
                } else if self.along_arc[i] == AlongArcShift::Untried
                    && to_hi.min(to_lo) < 2.0 * GRASP_MARGIN_RAD
                {
                    let ds = if to_hi < to_lo {
                        to_hi + step
                    } else {
                        -(to_lo + step)
                    };
                    let jaw = self.jaw_in_world(role)?;
                    let face = NeedleFace::of(&(jaw.inverse() * self.grasp_needle));
                    let nominal = self.grasp_rest(s, face)?;
                    let n = &self.cfg.needle;
                    let h = 1e-3;
                    let per_rad = (n.point_at(s + h) - n.point_at(s - h)) / (2.0 * h);
                    let shift = nominal.rotation * per_rad * ds;
                    let sigma = step * per_rad.norm();
                    self.errors[i].shift_kinematic(&shift, sigma);
                    self.along_arc[i] = AlongArcShift::Applied(shift);
                }
                Some(FailureCause::GraspUnseated {
                    role,
                    jaw_angle: angle,
                    s,
                })
            }
        })
    }

    /// Logs a failure in the current throw's record (`step`: the step's name, or the class's
    /// label for planning and thread failures).
    fn record_failure(
        &mut self,
        step: String,
        mode: FailureMode,
        cause: &FailureCause,
        attempt: u32,
        retried: bool,
    ) {
        let time = secs(self.clock.now().saturating_sub(self.started_at));
        let record = FailureRecord {
            time,
            throw: self.throw,
            step,
            mode,
            cause: cause.clone(),
            attempt,
            retried,
        };
        if let Some(r) = self.report.throws.get_mut(self.throw) {
            r.failures.push(record);
        }
    }

    /// What `role`'s jaw holds by its measured angle, and the angle (rad).
    fn jaw_reading(&mut self, role: Role) -> Result<(JawContact, f64), FailureCause> {
        let js = self.arms[role.index()]
            .jaw_measured_js()
            .map_err(|e| arm_cause(role, HalError::from_error(&e)))?;
        let angle = js.position.first().copied().unwrap_or(f64::NAN);
        let geometry = self.cfg.snap.unwrap_or_default();
        let wire = self.cfg.needle.wire_diameter;
        Ok((
            geometry.jaw_contact(wire, self.cfg.snap.is_some(), angle),
            angle,
        ))
    }

    /// A grasp the jaw check refused, while the other arm still holds the needle: logged as a
    /// failure of the current step, then `role` opens, backs off and the task goes `back_to`
    /// the approach. It counts as an attempt of the step's recovery class (`recovery.grasp` or
    /// `recovery.handoff`); past the limit the cause fails the throw.
    fn regrasp(
        &mut self,
        role: Role,
        cause: FailureCause,
        back_to: Phase,
    ) -> Result<(), FailureCause> {
        let mode = self.phase.failure_mode();
        let (count, limit) = self.count_attempt(mode);
        if count > limit && self.calibrating && role == Role::Left {
            // the calibration is optional: give it up (the right arm still holds the needle)
            // and let the left arm grasp at N_T uncalibrated, searching as without calibration
            let step = self.phase.step_name().to_string();
            self.record_failure(step, mode, &cause, count, false);
            self.queue_jaw(role, mts_hal::gripper::JAW_OPEN_RAD);
            self.queue_retreat(role)?;
            self.calibrating = false;
            self.grasp_search = 0;
            return self.begin_throw(format!(
                "calibration given up ({cause:?}); the left arm grasps at N_T uncalibrated"
            ));
        }
        if count > limit {
            return Err(cause);
        }
        let step = self.phase.step_name().to_string();
        self.record_failure(step, mode, &cause, count, true);
        self.queue_jaw(role, mts_hal::gripper::JAW_OPEN_RAD);
        self.queue_retreat(role)?;
        self.transition(
            back_to,
            format!(
                "jaw check refused the grasp ({cause:?}); re-grasping ({count} of {limit}) while \
                 the other arm holds"
            ),
        );
        Ok(())
    }

    /// Updates the error belief of `role`, which holds the needle, from an estimate: the
    /// registration, kinematic and grasp errors by a Kalman update ([`crate::belief`]). An
    /// ill-conditioned update is skipped (the belief stays as it was).
    fn fuse(&mut self, est: &NeedleEstimate, role: Role) -> Result<(), FailureCause> {
        self.fuse_scaled(est, role, 1.0)
    }

    /// [`Self::fuse`] with the measurement noise scaled by `noise` (≥ 1: an estimate of a needle
    /// partly hidden in tissue).
    fn fuse_scaled(
        &mut self,
        est: &NeedleEstimate,
        role: Role,
        noise: f64,
    ) -> Result<(), FailureCause> {
        self.fuse_with(est, role, noise, Outlier::Slip)
    }

    /// [`Self::fuse_scaled`], with what an estimate far off the belief means given by
    /// `outlier` (a slip of the grasp, or a wrong estimate).
    fn fuse_with(
        &mut self,
        est: &NeedleEstimate,
        role: Role,
        noise: f64,
        outlier: Outlier,
    ) -> Result<(), FailureCause> {
        let i = role.index();
        let m = self.arms[i]
            .measured_cp()
            .map_err(|e| arm_cause(role, HalError::from_error(&e)))?;
        let raw = self.base_in_world[i] * m.tip_in_base * self.cfg.jaw_in_tip;
        let nominal = self.grasp_nominal;
        let result = self.errors[i].observe(
            &self.cfg.belief,
            &self.pivot,
            &raw,
            &nominal,
            &est.needle_in_world,
            est.quality / noise.max(1.0),
            outlier,
        );
        if let Ok(update) = result {
            if update.slipped {
                self.report.grasp_slips += 1;
            }
            if update.rejected {
                self.report.estimates_rejected += 1;
            }
        }
        self.needle_in_jaw = self.errors[i].needle_in_jaw(&nominal);
        Ok(())
    }

    /// Fails with [`FailureCause::GraspNotHeld`] when the measured needle is not where the
    /// belief of `role` puts it (largest distance of `N_S`, mid-arc and `N_T`, and rotation), or,
    /// given where the needle was before the last motion, when it is nearer to that than to
    /// where the jaw should have carried it.
    fn check_held(
        &mut self,
        est: &NeedleEstimate,
        role: Role,
        before: Option<Isometry3<f64>>,
    ) -> Result<(), FailureCause> {
        let expected = self.believed_needle(role)?;
        let t = needle_distance(&self.cfg.needle, &expected, &est.needle_in_world);
        let r = pose_error(&expected, &est.needle_in_world).1;
        let p = &self.cfg.perception;
        // "it stayed where it was" only means something if the jaw should have moved it
        let stayed = before.is_some_and(|b| {
            needle_distance(&self.cfg.needle, &b, &expected) > 0.5 * p.consistency_translation
                && needle_distance(&self.cfg.needle, &b, &est.needle_in_world) <= t
        });
        if t > p.consistency_translation || r > p.consistency_rotation || stayed {
            return Err(FailureCause::GraspNotHeld {
                role,
                translation: t,
                rotation: r,
            });
        }
        Ok(())
    }

    /// The angle between `jaw_in_world`'s jaw direction (`z`) and `role`'s shaft direction (from
    /// its remote centre of motion, the base origin, to the jaw), rad.
    fn jaw_to_shaft(&self, role: Role, jaw_in_world: &Isometry3<f64>) -> f64 {
        let i = role.index();
        let rcm = (self.errors[i].world * self.base_in_world[i])
            .translation
            .vector;
        let shaft = (jaw_in_world.translation.vector - rcm)
            .try_normalize(1e-9)
            .unwrap_or_else(Vector3::z);
        (jaw_in_world.rotation * Vector3::z()).angle(&shaft)
    }

    /// The needle pose to hold, turned from `needle` towards the image plane
    /// ([`align_with_image_plane`]) as far as the wrists allow: the holder's jaw, and the jaw of
    /// `grasper` grasping at arc parameter `s` if given, must stay within
    /// [`MAX_JAW_TO_SHAFT_RAD`] of their shafts. Tries the full turn first, then shorter ones.
    fn reachable_alignment(
        &self,
        needle: &Isometry3<f64>,
        holder: Role,
        grasper: Option<(Role, f64)>,
    ) -> Isometry3<f64> {
        let full = align_with_image_plane(needle, &Vector3::z());
        for k in (0..=10).rev() {
            let candidate = interpolate(needle, &full, k as f64 / 10.0);
            let holder_ok = self.jaw_to_shaft(holder, &(candidate * self.needle_in_jaw.inverse()))
                <= MAX_JAW_TO_SHAFT_RAD;
            let grasper_ok = grasper.is_none_or(|(role, s)| {
                self.grasp_rest_for(role, s, &candidate)
                    .map(|rest| {
                        self.jaw_to_shaft(role, &(candidate * rest.inverse()))
                            <= MAX_JAW_TO_SHAFT_RAD
                    })
                    .unwrap_or(false)
            });
            if holder_ok && grasper_ok {
                return candidate;
            }
        }
        *needle
    }

    /// The SNAP rest pose (needle in jaw) at arc parameter `s` showing `face` to the jaw tips.
    fn grasp_rest(&self, s: f64, face: NeedleFace) -> Result<Isometry3<f64>, FailureCause> {
        self.snap
            .needle_in_jaw_facing(&self.cfg.needle, s, face)
            .map_err(|e| FailureCause::Geometry {
                reason: e.to_string(),
            })
    }

    /// The rest pose with which `role` grasps the needle at `needle_in_world` at arc parameter
    /// `s`: of the two faces ([`NeedleFace`]) the one whose jaw direction (`z`) lies nearest the
    /// arm's shaft direction (from its remote centre of motion, the base origin, to the jaw), so
    /// that the wrist can reach it; the arm across a hand-off grasps the other face.
    /// Offset along the left jaw's axis of the `grasp_search`-th grasp attempt before the left
    /// arm is calibrated: 0, +d, −d, +2d, −2d, … (`d` = `handling.grasp_search_step`). Only
    /// along the jaw: an offset across it would change where the needle crosses the groove and
    /// be mistaken for arm error at the first hold.
    fn search_offset(&self) -> f64 {
        let k = self.grasp_search;
        let ring = k.div_ceil(2) as f64;
        let sign = if k % 2 == 1 { 1.0 } else { -1.0 };
        sign * ring * self.cfg.handling.grasp_search_step
    }

    fn grasp_rest_for(
        &self,
        role: Role,
        s: f64,
        needle_in_world: &Isometry3<f64>,
    ) -> Result<Isometry3<f64>, FailureCause> {
        let mut best: Option<(f64, Isometry3<f64>)> = None;
        for face in [NeedleFace::Front, NeedleFace::Back] {
            let rest = self.grasp_rest(s, face)?;
            let angle = self.jaw_to_shaft(role, &(needle_in_world * rest.inverse()));
            if best.as_ref().is_none_or(|(b, _)| angle < *b) {
                best = Some((angle, rest));
            }
        }
        match best {
            Some((_, rest)) => Ok(rest),
            None => self.grasp_rest(s, NeedleFace::Front),
        }
    }

    // ---------------------------------------------------------------- perception

    /// One capture and estimate: `Ok(None)` on a miss (not found or low quality).
    fn perceive_once(&mut self) -> Result<Result<NeedleEstimate, String>, FailureCause> {
        let predicted = self.predicted_needle();
        // a needle carried away since the last estimate is a new start for a tracker's filter
        // (its motion model is a needle at rest)
        let moved = self.last_estimate.as_ref().is_some_and(|e| {
            let (t, r) = pose_error(&e.needle_in_world, &predicted);
            t > 1.0e-3 || r > 2f64.to_radians()
        });
        let hint = NeedleHint {
            predicted_needle_in_world: predicted,
            held: self.holder.is_some(),
            regrasped: self.regrasped || moved,
            time: self.clock.now(),
        };
        self.camera
            .capture_into(&mut self.frame)
            .map_err(|e| FailureCause::Camera {
                kind: e.kind(),
                message: e.to_string(),
            })?;
        let result = self
            .perception
            .estimate(&self.frame, self.camera.calibration(), Some(&hint));
        Ok(match result {
            Ok(e) if e.quality >= self.cfg.perception.min_quality && finite(&e) => {
                self.regrasped = false;
                self.last_estimate = Some(e.clone());
                Ok(e)
            }
            Ok(e) if !finite(&e) => Err("estimate is not finite".to_string()),
            Ok(e) => Err(format!(
                "quality {:.2} below {:.2}",
                e.quality, self.cfg.perception.min_quality
            )),
            Err(err) => Err(err.to_string()),
        })
    }

    /// Perceives with bounded retries: `Ok(None)` means a retry wait was queued (call again
    /// when idle), an error that the retries are used up.
    fn perceive(&mut self) -> Result<Option<NeedleEstimate>, FailureCause> {
        match self.perceive_once()? {
            Ok(e) => {
                self.misses = 0;
                Ok(Some(e))
            }
            Err(reason) => {
                self.misses += 1;
                if self.misses > self.cfg.perception.retries {
                    self.misses = 0;
                    Err(FailureCause::PerceptionLost { reason })
                } else {
                    self.lanes[0].push(Segment::Wait {
                        duration: Duration::from_secs_f64(self.cfg.perception.retry_wait),
                    });
                    Ok(None)
                }
            }
        }
    }

    /// [`Self::perceive`] where losing sight of the needle is expected and the caller has
    /// something else to go on (the belief mid-pull, the jaw's reading after a hand-off): a lost
    /// estimate is [`Sight::Hidden`] instead of an error.
    fn perceive_maybe_hidden(&mut self) -> Result<Sight, FailureCause> {
        match self.perceive() {
            Ok(Some(e)) => Ok(Sight::Seen(e)),
            Ok(None) => Ok(Sight::Retry),
            Err(FailureCause::PerceptionLost { reason }) => Ok(Sight::Hidden(reason)),
            Err(e) => Err(e),
        }
    }

    // ---------------------------------------------------------------- the states

    fn advance(&mut self) -> Result<(), FailureCause> {
        match self.phase {
            Phase::Idle | Phase::Done | Phase::Failed => Ok(()),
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

    fn plan(&mut self) -> Result<(), FailureCause> {
        let Some(input) = self.input.clone() else {
            return Err(FailureCause::Geometry {
                reason: "no surgeon input".into(),
            });
        };
        let plans = self
            .planner
            .plan_throws(&input, &self.cfg.needle)
            .map_err(|e| FailureCause::PlannerInfeasible {
                reason: e.to_string(),
            })?;
        if plans.is_empty() || plans.iter().any(|p| p.tip_path.len() < 2) {
            return Err(FailureCause::PlannerInfeasible {
                reason: "the planner returned no throw or an empty trajectory".into(),
            });
        }
        self.report.throws_planned = plans.len();
        self.report.throws = (0..plans.len()).map(ThrowReport::new).collect();
        for (r, p) in self.report.throws.iter_mut().zip(&plans) {
            r.planned_tip_path = p.tip_path.iter().map(pos).collect();
        }
        let n = plans.len();
        self.plans = plans;
        self.throw = 0;
        if self.cfg.handling.calibration_rounds > 0
            && !self.left_calibrated
            && self.holder == Some(Role::Right)
        {
            self.calibrating = true;
            self.calibration_rounds = 0;
            self.transition(
                Phase::Calibrate(CalibrateStage::Present),
                format!("{n} throws planned; calibrating the left arm by a hand-off in free space"),
            );
            return Ok(());
        }
        self.begin_throw(format!("{n} throws planned"))
    }

    /// S0: a hand-off in free space that calibrates the left arm (see
    /// [`crate::HandlingConfig::calibration_rounds`]); the needle comes back to the right arm
    /// through the S5 hand-off, whose check returns here through [`Self::after_calibration`].
    fn calibrate(&mut self, stage: CalibrateStage) -> Result<(), FailureCause> {
        let s_cal = self.cfg.handling.calibration_grasp_s;
        let free = self.cfg.speeds.free;
        match stage {
            CalibrateStage::Present => {
                let Some(est) = self.perceive()? else {
                    return Ok(());
                };
                self.fuse(&est, Role::Right)?;
                let needle = self.believed_needle(Role::Right)?;
                let shown =
                    self.reachable_alignment(&needle, Role::Right, Some((Role::Left, s_cal)));
                let goal = shown * self.needle_in_jaw.inverse();
                self.queue_move(Role::Right, &[goal], free);
                self.transition(
                    Phase::Calibrate(CalibrateStage::Locate),
                    format!(
                        "round {}: right arm presenting the needle",
                        self.calibration_rounds + 1
                    ),
                );
            }
            CalibrateStage::Locate => {
                let Some(est) = self.perceive()? else {
                    return Ok(());
                };
                self.fuse(&est, Role::Right)?;
                let search = self.search_offset();
                self.approach_grasp(Role::Left, s_cal, &est.needle_in_world, search)?;
                self.transition(
                    Phase::Calibrate(CalibrateStage::Close),
                    "needle located; left arm approaching".into(),
                );
            }
            CalibrateStage::Close => {
                // engage first, as in the S5 hand-off (a real jaw takes a few hundred ms to
                // close); in free space the two grips' disagreement (the left arm's still
                // unknown error) only moves the needle, and it settles in the left's groove once
                // the right lets go
                self.queue_jaw(Role::Left, mts_hal::gripper::JAW_CLOSED_RAD);
                self.transition(
                    Phase::Calibrate(CalibrateStage::Release),
                    "left engaging".into(),
                );
            }
            CalibrateStage::Release => {
                // in free space an unseated grasp still holds for the calibration (the needle
                // goes back to the right arm after it); only a missed one is re-grasped
                let checked = self.jaw_check(Role::Left, s_cal)?;
                if let Some(cause) = checked.filter(|c| matches!(c, FailureCause::JawEmpty { .. }))
                {
                    return self.regrasp(
                        Role::Left,
                        cause,
                        Phase::Calibrate(CalibrateStage::Locate),
                    );
                }
                self.queue_jaw(Role::Right, mts_hal::gripper::JAW_OPEN_RAD);
                self.transition(
                    Phase::Calibrate(CalibrateStage::Separate),
                    "left engaged; right disengaging".into(),
                );
            }
            CalibrateStage::Separate => {
                self.closed_grasp(Role::Left, s_cal)?;
                self.queue_retreat(Role::Right)?;
                self.transition(
                    Phase::Calibrate(CalibrateStage::Check),
                    "left holds; right released".into(),
                );
            }
            CalibrateStage::Check => {
                let Some(est) = self.perceive()? else {
                    return Ok(());
                };
                // the left arm's belief is off by its unknown error: only a needle that left the
                // place the right arm held it means the left missed it
                let moved =
                    needle_distance(&self.cfg.needle, &self.grasp_needle, &est.needle_in_world);
                if moved > self.cfg.perception.consistency_translation {
                    return Err(FailureCause::GraspNotHeld {
                        role: Role::Left,
                        translation: moved,
                        rotation: pose_error(&self.grasp_needle, &est.needle_in_world).1,
                    });
                }
                let believed = self.believed_needle(Role::Left)?;
                let (_, dr) = pose_error(&believed, &est.needle_in_world);
                let dp = needle_distance(&self.cfg.needle, &believed, &est.needle_in_world);
                self.fuse(&est, Role::Left)?;
                self.calibration_rounds += 1;
                let ic = self.cfg.insertion;
                self.calibration_residual =
                    if dp <= ic.servo_tolerance && dr <= ic.servo_rotation_tolerance {
                        0.0
                    } else {
                        dp
                    };
                // one view cannot tell a world-frame (registration) error from one in the jaw
                // frame; turning the needle about its centre, as the pull will, shows which
                let needle = self.believed_needle(Role::Left)?;
                let turned = rotate_about_centre(&needle, self.cfg.handling.calibration_turn);
                self.before_motion = Some(needle);
                let goal = turned * self.needle_in_jaw.inverse();
                self.queue_move(Role::Left, &[goal], free);
                self.transition(
                    Phase::Calibrate(CalibrateStage::Turn),
                    format!(
                        "round {}: left arm was {:.2} mm / {:.1}° off; turning the needle",
                        self.calibration_rounds,
                        dp * 1e3,
                        dr.to_degrees()
                    ),
                );
            }
            CalibrateStage::Turn => {
                let Some(est) = self.perceive()? else {
                    return Ok(());
                };
                let before = self.before_motion;
                self.check_held(&est, Role::Left, before)?;
                self.fuse(&est, Role::Left)?;
                self.transition(
                    Phase::HandOff(HandOffStage::Align),
                    format!(
                        "round {}: left arm error seen at two orientations; handing the needle \
                         back",
                        self.calibration_rounds
                    ),
                );
            }
        }
        Ok(())
    }

    /// After the hand-off back to the right arm that ends a calibration round: another round,
    /// or the first throw.
    fn after_calibration(&mut self) -> Result<(), FailureCause> {
        let done = self.calibration_residual == 0.0
            || self.calibration_rounds >= self.cfg.handling.calibration_rounds;
        if !done {
            self.transition(
                Phase::Calibrate(CalibrateStage::Present),
                "left arm not yet within the servo tolerances: another round".into(),
            );
            return Ok(());
        }
        self.calibrating = false;
        self.left_calibrated = true;
        let n = self.plans.len();
        self.begin_throw(format!(
            "left arm calibrated in {} round(s); {n} throws planned",
            self.calibration_rounds
        ))
    }

    fn entry_spacing(&self, j: usize) -> f64 {
        let pitch = self.input.as_ref().map(|i| i.pitch).unwrap_or(0.0);
        if j == 0 {
            return pitch;
        }
        let a = self.plans[j - 1].entry.translation.vector;
        let b = self.plans[j].entry.translation.vector;
        (b - a).norm()
    }

    fn begin_throw(&mut self, reason: String) -> Result<(), FailureCause> {
        let needed = helix_turn_length(self.cfg.needle.radius, self.entry_spacing(self.throw));
        self.attempts = Attempts::default();
        self.throw_started = self.clock.now();
        if let Some(r) = self.report.throws.get_mut(self.throw) {
            r.start = secs(self.throw_started.saturating_sub(self.started_at));
        }
        // a throw the thread cannot cover is not attempted
        if needed > self.thread_free {
            return Err(FailureCause::ThreadExhausted {
                needed,
                available: self.thread_free,
            });
        }
        self.report.throws_attempted = self.throw + 1;
        self.transition(Phase::Orient(OrientStage::Locate), reason);
        Ok(())
    }

    fn orient(&mut self, stage: OrientStage) -> Result<(), FailureCause> {
        let Some(est) = self.perceive()? else {
            return Ok(());
        };
        // The first estimate calibrates the belief; after the alignment move the needle must
        // have moved with the jaw as predicted. With a SNAP that also means "still in the
        // groove"; a flat jaw only has the looser test of rigid motion.
        if stage == OrientStage::Refine {
            let before = self.before_motion;
            self.check_held(&est, Role::Right, before)?;
        }
        // the camera sees the needle held by the arm: the whole discrepancy is the arm's
        // registration and kinematic error (with a SNAP) or the grasp (without), corrected in full
        self.fuse(&est, Role::Right)?;
        self.before_motion = Some(est.needle_in_world);
        match stage {
            OrientStage::Locate => {
                let needle = self.believed_needle(Role::Right)?;
                let aligned = self.reachable_alignment(&needle, Role::Right, None);
                let goal = aligned * self.needle_in_jaw.inverse();
                self.queue_move(Role::Right, &[goal], self.cfg.speeds.free);
                self.transition(
                    Phase::Orient(OrientStage::Refine),
                    "needle located; aligning its plane with the image plane".into(),
                );
            }
            OrientStage::Refine => {
                self.transition(
                    Phase::Insert(InsertStage::Approach),
                    "needle pose re-estimated in the image plane".into(),
                );
            }
        }
        Ok(())
    }

    /// The pre-entry tip pose: the first trajectory pose moved back along its tangent by the
    /// approach distance.
    fn pre_entry(&self) -> Isometry3<f64> {
        offset_along(
            &self.path[0],
            &Vector3::x(),
            -self.cfg.insertion.approach_distance,
        )
    }

    fn tip_in_jaw(&self) -> Isometry3<f64> {
        self.needle_in_jaw * self.cfg.needle.tip_in_needle()
    }

    fn insert(&mut self, stage: InsertStage) -> Result<(), FailureCause> {
        match stage {
            InsertStage::Approach => {
                self.path.clear();
                self.path
                    .extend_from_slice(&self.plans[self.throw].tip_path);
                self.progress = 0;
                self.check_due = false;
                self.inserted.clear();
                self.servo_iter = 0;
                let pre = self.pre_entry();
                let goal = pre * self.tip_in_jaw().inverse();
                self.queue_move(Role::Right, &[goal], self.cfg.speeds.free);
                self.transition(
                    Phase::Insert(InsertStage::Servo),
                    "approaching the pre-entry pose".into(),
                );
                Ok(())
            }
            InsertStage::Servo => {
                // visual servo in free space, just before the entry: command delta = desired −
                // measured, until the residual is below the tracker's accuracy
                let Some(est) = self.perceive()? else {
                    return Ok(());
                };
                let pre = self.pre_entry();
                let (dp, dr) = pose_error(&pre, &est.tip_in_world);
                if let Some(r) = self.report.throws.get_mut(self.throw) {
                    r.perceived_tip_path.push(pos(&est.tip_in_world));
                    r.servo_residuals.push([dp, dr]);
                }
                self.fuse(&est, Role::Right)?;
                let ic = self.cfg.insertion;
                let tip_in_jaw_inv = self.tip_in_jaw().inverse();
                if (dp > ic.servo_tolerance || dr > ic.servo_rotation_tolerance)
                    && self.servo_iter < ic.servo_iterations
                {
                    self.servo_iter += 1;
                    self.queue_move(Role::Right, &[pre * tip_in_jaw_inv], self.cfg.speeds.free);
                    self.transition(
                        Phase::Insert(InsertStage::Servo),
                        format!(
                            "tip {:.2} mm / {:.1}° off the pre-entry pose: correcting ({} of {})",
                            dp * 1e3,
                            dr.to_degrees(),
                            self.servo_iter,
                            ic.servo_iterations
                        ),
                    );
                    return Ok(());
                }
                let x0 = self.path[0];
                let goals = [pre * tip_in_jaw_inv, x0 * tip_in_jaw_inv];
                let in_base = goals.map(|g| self.goal_in_base(Role::Right, &g));
                self.approach_goals.clear();
                self.approach_goals.extend_from_slice(&in_base);
                self.queue_move(Role::Right, &goals[1..], self.cfg.speeds.tissue);
                self.transition(
                    Phase::Insert(InsertStage::Advance),
                    format!(
                        "tip {:.2} mm / {:.1}° off the pre-entry pose; to the entry pose",
                        dp * 1e3,
                        dr.to_degrees()
                    ),
                );
                Ok(())
            }
            InsertStage::Advance => {
                let last = self.path.len() - 1;
                if self.check_due {
                    self.check_due = false;
                    self.rolling_check(last)?;
                }
                if self.progress >= last {
                    self.transition(
                        Phase::Insert(InsertStage::Exit),
                        "trajectory executed".into(),
                    );
                    return Ok(());
                }
                let end = (self.progress + self.cfg.insertion.horizon).min(last);
                let tip_in_jaw_inv = self.tip_in_jaw().inverse();
                let goals: Vec<Isometry3<f64>> = self.path[self.progress + 1..=end]
                    .iter()
                    .map(|x| x * tip_in_jaw_inv)
                    .collect();
                for g in &goals {
                    let b = self.goal_in_base(Role::Right, g);
                    self.inserted.push(b);
                }
                self.queue_move(Role::Right, &goals, self.cfg.speeds.tissue);
                self.progress = end;
                self.check_due = true;
                Ok(())
            }
            InsertStage::Exit => {
                let Some(est) = self.perceive()? else {
                    return Ok(());
                };
                let planned = self.path[self.path.len() - 1];
                let error =
                    (est.tip_in_world.translation.vector - planned.translation.vector).norm();
                if let Some(r) = self.report.throws.get_mut(self.throw) {
                    r.exit_error = Some(error);
                    r.perceived_tip_path.push(pos(&est.tip_in_world));
                }
                if error > self.cfg.insertion.exit_tolerance {
                    return Err(FailureCause::ExitOffTarget { error });
                }
                self.transition(
                    Phase::Grasp(GraspStage::Locate, AfterGrasp::Pull),
                    format!("needle tip out {:.2} mm from the planned pose", error * 1e3),
                );
                Ok(())
            }
        }
    }

    /// The rolling-horizon check: perceive the tip, correct the grasp belief, re-plan the rest
    /// of the throw when the tip left the plan.
    fn rolling_check(&mut self, last: usize) -> Result<(), FailureCause> {
        let time = secs(self.clock.now().saturating_sub(self.started_at));
        let est = match self.perceive_once()? {
            Ok(e) => e,
            Err(reason) => {
                // in tissue the needle is partly hidden: carry on open loop
                if let Some(r) = self.report.throws.get_mut(self.throw) {
                    r.replans.push(ReplanRecord {
                        time,
                        index: self.progress,
                        deviation: f64::NAN,
                        replanned: false,
                        planner_error: Some(format!("no estimate: {reason}")),
                    });
                }
                return Ok(());
            }
        };
        let planned = self.path[self.progress];
        let deviation = (est.tip_in_world.translation.vector - planned.translation.vector).norm();
        if let Some(r) = self.report.throws.get_mut(self.throw) {
            r.perceived_tip_path.push(pos(&est.tip_in_world));
        }
        if deviation > self.cfg.insertion.abort_deviation {
            return Err(FailureCause::TrackingDeviation {
                deviation,
                index: self.progress,
            });
        }
        let mut record = ReplanRecord {
            time,
            index: self.progress,
            deviation,
            replanned: false,
            planner_error: None,
        };
        // The estimate (noisier in tissue) updates the error belief; the rest of the path is
        // then re-anchored on the believed tip: the same motion, started from where the needle
        // is believed to be, so that the needle keeps turning about its own centre (a needle in
        // tissue that is steered back onto the old path cuts the tissue sideways). Only a tip
        // that left the plan by more than the threshold (a slip) is re-planned.
        let noise = self.cfg.belief.in_tissue_noise;
        self.fuse_scaled(&est, Role::Right, noise)?;
        let believed = self.held_tip_in_world(Role::Right)?;
        let anchor = believed * self.path[self.progress].inverse();
        for x in self.path[self.progress..].iter_mut() {
            *x = anchor * *x;
            x.rotation.renormalize();
        }
        if deviation > self.cfg.insertion.replan_threshold && self.progress < last {
            let plan = &self.plans[self.throw];
            match self
                .planner
                .replan(plan, &self.path, self.progress, &believed)
            {
                Ok(rest) if rest.len() >= 2 => {
                    self.path.truncate(self.progress + 1);
                    // the believed pose replaces the planned one at `progress`
                    self.path[self.progress] = rest[0];
                    self.path.extend_from_slice(&rest[1..]);
                    record.replanned = true;
                }
                Ok(_) => record.planner_error = Some("empty re-plan".into()),
                Err(e) => record.planner_error = Some(e.to_string()),
            }
        }
        if let Some(r) = self.report.throws.get_mut(self.throw) {
            r.replans.push(record);
        }
        Ok(())
    }

    fn grasp(&mut self, stage: GraspStage, after: AfterGrasp) -> Result<(), FailureCause> {
        match stage {
            GraspStage::Locate => {
                let Some(est) = self.perceive()? else {
                    return Ok(());
                };
                if after == AfterGrasp::Pull && self.holder == Some(Role::Right) {
                    self.pull_ref = Some(self.believed_needle(Role::Right)?);
                }
                let search = if self.left_calibrated {
                    0.0
                } else {
                    self.search_offset()
                };
                self.approach_grasp(Role::Left, self.tip_s, &est.needle_in_world, search)?;
                self.transition(
                    Phase::Grasp(GraspStage::Close, after),
                    "needle tip located; left arm approaching N_T".into(),
                );
            }
            GraspStage::Close => {
                self.queue_jaw(Role::Left, mts_hal::gripper::JAW_CLOSED_RAD);
                self.transition(
                    Phase::Grasp(GraspStage::Release, after),
                    "left jaw closing on N_T".into(),
                );
            }
            GraspStage::Release => {
                let previous = self.holder;
                if let Some(cause) = self.jaw_check(Role::Left, self.tip_s)? {
                    return self.regrasp(
                        Role::Left,
                        cause,
                        Phase::Grasp(GraspStage::Locate, after),
                    );
                }
                self.closed_grasp(Role::Left, self.tip_s)?;
                if previous == Some(Role::Right) {
                    self.queue_jaw(Role::Right, mts_hal::gripper::JAW_OPEN_RAD);
                    self.queue_retreat(Role::Right)?;
                }
                self.transition(
                    Phase::Grasp(GraspStage::Verify, after),
                    "left holds; right released N_S".into(),
                );
            }
            GraspStage::Verify => {
                // see where the new grasp put the needle before turning it about its centre: a
                // centre off by the grasp residual (or the left arm's unknown error) would cut
                // the tissue sideways; if the check after the turn finds the grasp did not hold,
                // this update is taken back
                let Some(est) = self.perceive()? else {
                    return Ok(());
                };
                self.verify_snapshot = Some(self.errors[Role::Left.index()].clone());
                self.fuse(&est, Role::Left)?;
                let needle = self.believed_needle(Role::Left)?;
                let (base, done) = self.on_channel(&needle, after);
                let turned = rotate_about_centre(&base, done + self.cfg.handling.verify_angle);
                let goal = turned * self.needle_in_jaw.inverse();
                self.queue_move(Role::Left, &[goal], self.cfg.speeds.tissue);
                self.transition(
                    Phase::Grasp(GraspStage::Check, after),
                    "test pull about the centre of curvature".into(),
                );
            }
            GraspStage::Check => {
                let est = match self.perceive_maybe_hidden()? {
                    Sight::Seen(e) => e,
                    Sight::Retry => return Ok(()),
                    Sight::Hidden(reason) if after == AfterGrasp::HandOff => {
                        return Err(FailureCause::PerceptionLost { reason });
                    }
                    Sight::Hidden(reason) => {
                        // the needle is mostly in tissue and the jaw hides much of the rest:
                        // letting go to re-grasp a needle held by tissue is what tears it, so
                        // the pull goes on from the belief (a grasp that did not hold leaves
                        // the needle where it is; S4's check sees it)
                        self.verify_snapshot = None;
                        self.left_calibrated = true;
                        let needle = self.believed_needle(Role::Left)?;
                        let phi = self.pull_angle(&needle);
                        self.pull_remaining = phi;
                        self.pull_chunk()?;
                        self.transition(
                            Phase::Grasp(GraspStage::Pulling, after),
                            format!(
                                "needle not seen ({reason}); pulling {phi:.2} rad about the \
                                 believed centre of curvature"
                            ),
                        );
                        return Ok(());
                    }
                };
                let before = Some(self.grasp_needle);
                let snapshot = self.verify_snapshot.take();
                if let Err(e) = self.check_held(&est, Role::Left, before) {
                    if let Some(s) = snapshot {
                        self.errors[Role::Left.index()] = s;
                    }
                    return Err(e);
                }
                self.fuse(&est, Role::Left)?;
                self.left_calibrated = true;
                if after == AfterGrasp::HandOff {
                    self.transition(
                        Phase::HandOff(HandOffStage::Align),
                        "needle re-grasped at N_T".into(),
                    );
                    return Ok(());
                }
                let phi = self.pull_angle(&est.needle_in_world);
                self.pull_remaining = phi;
                self.pull_chunk()?;
                self.transition(
                    Phase::Grasp(GraspStage::Pulling, after),
                    format!("grasp holds; pulling {phi:.2} rad about the centre of curvature"),
                );
            }
            GraspStage::Pulling => {
                if self.pull_remaining > 0.0 {
                    match self.perceive_maybe_hidden()? {
                        Sight::Seen(est) => {
                            let before = self.before_motion;
                            self.check_held(&est, Role::Left, before)?;
                            // held by the jaw and the tissue, the needle cannot jump: an
                            // estimate far off the belief is the tracker's (a short visible
                            // arc fits badly about some axes), not a slip
                            self.fuse_with(&est, Role::Left, 1.0, Outlier::Reject)?;
                        }
                        Sight::Retry => return Ok(()),
                        Sight::Hidden(reason) => {
                            let phase = self.phase;
                            self.transition(
                                phase,
                                format!("needle not seen ({reason}); next piece from the belief"),
                            );
                        }
                    }
                    self.pull_chunk()?;
                    return Ok(());
                }
                self.transition(
                    Phase::Pull(PullStage::Start),
                    "needle pulled out of the tissue".into(),
                );
            }
        }
        Ok(())
    }

    /// The angle to turn the needle about its centre until it is out of the tissue: the arc
    /// parameter of the planned exit on `needle` plus the exit margin, rad (0 when the exit is
    /// not on the needle's arc).
    fn pull_angle(&self, needle: &Isometry3<f64>) -> f64 {
        let exit = Point3::from(self.plans[self.throw].exit.translation.vector);
        let (s_exit, dist) = arc_parameter(&self.cfg.needle, needle, &exit);
        let on_arc = dist < 2.0 * self.cfg.insertion.exit_tolerance
            && s_exit > -self.cfg.handling.exit_margin
            && s_exit < self.cfg.needle.arc_angle;
        if on_arc {
            (s_exit + self.cfg.handling.exit_margin).max(0.0)
        } else {
            0.0
        }
    }

    /// Where the pull turns `needle` from: the channel reference (`pull_ref`) and the angle
    /// `needle` has turned from it about its centre (rad), so that each piece aims back onto the
    /// channel; without a reference (a hand-off re-grasp), `needle` itself and 0.
    fn on_channel(&self, needle: &Isometry3<f64>, after: AfterGrasp) -> (Isometry3<f64>, f64) {
        match self.pull_ref {
            Some(base) if after == AfterGrasp::Pull => {
                let x = (base.inverse() * needle).rotation * Vector3::x();
                (base, x.y.atan2(x.x))
            }
            _ => (*needle, 0.0),
        }
    }

    /// Queues the next piece of the pull about the centre of curvature (at most
    /// `handling.pull_chunk_angle` of what remains), from the current belief.
    fn pull_chunk(&mut self) -> Result<(), FailureCause> {
        let h = self.cfg.handling;
        let phi = self.pull_remaining.min(h.pull_chunk_angle);
        self.pull_remaining -= phi;
        if self.pull_remaining < 1e-6 {
            self.pull_remaining = 0.0;
        }
        if phi <= 0.0 {
            return Ok(());
        }
        let needle = self.believed_needle(Role::Left)?;
        self.before_motion = Some(needle);
        let (base, done) = self.on_channel(&needle, AfterGrasp::Pull);
        let n = (phi / h.waypoint_angle).ceil().max(1.0) as usize;
        let inv = self.needle_in_jaw.inverse();
        let goals: Vec<Isometry3<f64>> = (1..=n)
            .map(|k| rotate_about_centre(&base, done + phi * k as f64 / n as f64) * inv)
            .collect();
        self.queue_move(Role::Left, &goals, self.cfg.speeds.tissue);
        Ok(())
    }

    fn pull(&mut self, stage: PullStage) -> Result<(), FailureCause> {
        let plan = &self.plans[self.throw];
        let exit = plan.exit.translation.vector;
        let entry = plan.entry.translation.vector;
        match stage {
            PullStage::Start => {
                self.pull_ref = None;
                let helix =
                    helix_turn_length(self.cfg.needle.radius, self.entry_spacing(self.throw));
                let free_after = self.thread_free - helix;
                if free_after < 0.0 {
                    return Err(FailureCause::ThreadExhausted {
                        needed: helix,
                        available: self.thread_free,
                    });
                }
                let d = free_after.min(self.cfg.thread.max_pull);
                let normal = self
                    .input
                    .as_ref()
                    .map(|i| i.surface_normal.normalize())
                    .unwrap_or_else(|| -Vector3::z());
                let across = (exit - entry) - normal * normal.dot(&(exit - entry));
                let across = across.try_normalize(1e-9).unwrap_or_else(Vector3::zeros);
                let e = self.cfg.handling.pull_elevation;
                let dir = (normal * e.cos() + across * e.sin()).normalize();
                let jaw = self.jaw_in_world(Role::Left)?;
                let suture_end =
                    (jaw * self.needle_in_jaw * self.cfg.needle.suture_end_in_needle())
                        .translation
                        .vector;
                let target = exit + dir * d;
                let goal = Translation3::from(target - suture_end) * jaw;
                self.before_motion = Some(jaw * self.needle_in_jaw);
                self.queue_move(Role::Left, &[goal], self.cfg.speeds.free);
                self.pending_free = free_after;
                if let Some(r) = self.report.throws.get_mut(self.throw) {
                    r.thread.helix_estimate = helix;
                    r.thread.free_after = free_after;
                    r.thread.pull_distance = d;
                    r.thread.slack = free_after - d;
                }
                self.transition(
                    Phase::Pull(PullStage::Check),
                    format!(
                        "pulling {:.1} mm away from the exit (helical loop {:.1} mm, {:.1} mm free)",
                        d * 1e3,
                        helix * 1e3,
                        free_after * 1e3
                    ),
                );
            }
            PullStage::Check => {
                let Some(est) = self.perceive()? else {
                    return Ok(());
                };
                let before = self.before_motion;
                self.check_held(&est, Role::Left, before)?;
                self.fuse(&est, Role::Left)?;
                let measured = (est.suture_end_in_world.translation.vector - exit).norm();
                self.thread_free = self.pending_free;
                self.report.thread_remaining = self.thread_free;
                if let Some(r) = self.report.throws.get_mut(self.throw) {
                    r.thread.measured_pull = measured;
                }
                self.transition(
                    Phase::HandOff(HandOffStage::Align),
                    "suture taut by the thread estimate".into(),
                );
            }
        }
        Ok(())
    }

    fn hand_off(&mut self, stage: HandOffStage) -> Result<(), FailureCause> {
        let free = self.cfg.speeds.free;
        match stage {
            HandOffStage::Align => {
                let needle = self.believed_needle(Role::Left)?;
                self.before_motion = Some(needle);
                let aligned = self.reachable_alignment(
                    &needle,
                    Role::Left,
                    Some((Role::Right, self.suture_s)),
                );
                let goal = aligned * self.needle_in_jaw.inverse();
                self.queue_move(Role::Left, &[goal], free);
                self.transition(
                    Phase::HandOff(HandOffStage::Locate),
                    "left arm aligning the needle with the image plane".into(),
                );
            }
            HandOffStage::Locate => {
                let Some(est) = self.perceive()? else {
                    return Ok(());
                };
                let before = self.before_motion;
                self.check_held(&est, Role::Left, before)?;
                self.fuse(&est, Role::Left)?;
                self.approach_grasp(Role::Right, self.suture_s, &est.needle_in_world, 0.0)?;
                self.transition(
                    Phase::HandOff(HandOffStage::Exchange),
                    "N_S located; right arm approaching".into(),
                );
            }
            HandOffStage::Exchange => {
                // engage first: a real jaw takes a few hundred ms to close, and a disengage that
                // starts with it lets go of the needle before the other jaw holds it
                self.queue_jaw(Role::Right, mts_hal::gripper::JAW_CLOSED_RAD);
                self.transition(
                    Phase::HandOff(HandOffStage::Release),
                    "right engaging at N_S".into(),
                );
            }
            HandOffStage::Release => {
                if let Some(cause) = self.jaw_check(Role::Right, self.suture_s)? {
                    return self.regrasp(Role::Right, cause, Phase::HandOff(HandOffStage::Locate));
                }
                self.queue_jaw(Role::Left, mts_hal::gripper::JAW_OPEN_RAD);
                self.transition(
                    Phase::HandOff(HandOffStage::Separate),
                    "right engaged; left disengaging at N_T".into(),
                );
            }
            HandOffStage::Separate => {
                self.closed_grasp(Role::Right, self.suture_s)?;
                let jaw = self.jaw_in_world(Role::Right)?;
                self.queue_retreat(Role::Left)?;
                let normal = self
                    .input
                    .as_ref()
                    .map(|i| i.surface_normal.normalize())
                    .unwrap_or_else(|| -Vector3::z());
                let lift = Translation3::from(normal * self.cfg.handling.retreat_distance) * jaw;
                self.queue_move(Role::Right, &[lift], free);
                self.transition(
                    Phase::HandOff(HandOffStage::Check),
                    "arms separating".into(),
                );
            }
            HandOffStage::Check => {
                let est = match self.perceive_maybe_hidden()? {
                    Sight::Seen(e) => e,
                    Sight::Retry => return Ok(()),
                    Sight::Hidden(reason) => {
                        // the camera lost the needle after the exchange (seen edge-on, or
                        // behind a jaw) but the right jaw's angle says it holds it: releasing
                        // it to re-grasp drops it, while the next throw's orientation step
                        // looks again from another pose
                        let held = self.cfg.handling.jaw_sensing
                            && !self.calibrating
                            && self.jaw_reading(Role::Right)?.0 == JawContact::Seated;
                        if !held {
                            return Err(FailureCause::PerceptionLost { reason });
                        }
                        let phase = self.phase;
                        self.transition(
                            phase,
                            format!("needle not seen ({reason}); the right jaw holds it"),
                        );
                        return self.finish_throw();
                    }
                };
                let before = Some(self.grasp_needle);
                self.check_held(&est, Role::Right, before)?;
                self.fuse(&est, Role::Right)?;
                if self.calibrating {
                    self.after_calibration()?;
                } else {
                    self.finish_throw()?;
                }
            }
        }
        Ok(())
    }

    fn finish_throw(&mut self) -> Result<(), FailureCause> {
        let now = self.clock.now();
        if let Some(r) = self.report.throws.get_mut(self.throw) {
            r.outcome = ThrowOutcome::Success;
            r.duration = secs(now.saturating_sub(self.throw_started));
        }
        self.report.throws_completed += 1;
        if self.throw + 1 >= self.plans.len() {
            self.report.outcome = TaskOutcome::Success;
            self.report.total_time = secs(now.saturating_sub(self.started_at));
            self.transition(Phase::Done, "all throws completed".into());
            return Ok(());
        }
        let done = self.throw;
        self.throw += 1;
        self.begin_throw(format!("throw {done} completed; needle back at N_S"))
    }

    // ---------------------------------------------------------------- failures and recovery

    fn fail(&mut self, cause: FailureCause, mode: Option<FailureMode>) {
        let mode = mode.unwrap_or_else(|| self.phase.failure_mode());
        if !self.left_calibrated
            && matches!(
                cause,
                FailureCause::GraspNotHeld {
                    role: Role::Left,
                    ..
                }
            )
        {
            self.grasp_search += 1;
        }
        let step = match mode {
            FailureMode::Planning | FailureMode::Thread => mode.label(),
            _ => self.phase.step_name(),
        }
        .to_string();
        for lane in self.lanes.iter_mut() {
            lane.clear();
        }
        for arm in self.arms.iter_mut() {
            // best effort: a faulted arm refuses, and holds anyway
            let _ = arm.hold();
        }
        let (count, limit) = self.count_attempt(mode);
        let resets_left = self.report.arm_resets < self.cfg.recovery.arm_resets;
        let needs_reset = matches!(
            cause,
            FailureCause::Arm {
                kind: ErrorKind::Fault,
                ..
            }
        );
        let retried = cause.is_recoverable() && count <= limit && (!needs_reset || resets_left);
        self.record_failure(step, mode, &cause, count, retried);
        if retried {
            self.pending = Some(cause.clone());
            self.transition(
                Phase::Recover(mode, RecoverStage::Reset),
                format!(
                    "{} failure ({cause:?}); retry {count} of {limit}",
                    mode.label()
                ),
            );
            return;
        }
        let now = self.clock.now();
        if let Some(r) = self.report.throws.get_mut(self.throw) {
            r.outcome = ThrowOutcome::Failed;
            r.failure_mode = Some(mode);
            r.duration = secs(now.saturating_sub(self.throw_started));
        }
        self.report.total_time = secs(now.saturating_sub(self.started_at));
        self.report.outcome = TaskOutcome::Failed {
            throw: self.throw,
            mode,
            cause: cause.clone(),
        };
        self.transition(
            Phase::Failed,
            format!("{} failure ({cause:?}); no retry left", mode.label()),
        );
    }

    /// Counts one more attempt of the recovery class `mode` in this throw: (attempts, limit).
    fn count_attempt(&mut self, mode: FailureMode) -> (u32, u32) {
        match mode {
            FailureMode::NeedleInsertion => {
                self.attempts.insertion += 1;
                (self.attempts.insertion, self.cfg.recovery.insertion)
            }
            FailureMode::GraspPull => {
                self.attempts.grasp += 1;
                (self.attempts.grasp, self.cfg.recovery.grasp)
            }
            FailureMode::HandOff => {
                self.attempts.handoff += 1;
                (self.attempts.handoff, self.cfg.recovery.handoff)
            }
            FailureMode::Planning | FailureMode::Thread => (1, 0),
        }
    }

    fn reset_arms(&mut self) -> Result<(), FailureCause> {
        for (i, role) in [Role::Right, Role::Left].into_iter().enumerate() {
            let arm = &mut self.arms[i];
            let err = |e: HalError| arm_cause(role, e);
            let status = arm
                .operating_state()
                .map_err(|e| err(HalError::from_error(&e)))?;
            if status.state != OperatingState::Fault {
                continue;
            }
            for cmd in [StateCommand::Disable, StateCommand::Enable] {
                arm.state_command(cmd)
                    .map_err(|e| err(HalError::from_error(&e)))?;
            }
            if !status.is_homed {
                arm.state_command(StateCommand::Home)
                    .map_err(|e| err(HalError::from_error(&e)))?;
            }
            self.report.arm_resets += 1;
        }
        Ok(())
    }

    fn recover(&mut self, mode: FailureMode, stage: RecoverStage) -> Result<(), FailureCause> {
        match stage {
            RecoverStage::Reset => {
                let faulted = matches!(
                    self.pending,
                    Some(FailureCause::Arm {
                        kind: ErrorKind::Fault,
                        ..
                    })
                );
                if faulted {
                    self.reset_arms()?;
                    self.lanes[0].push(Segment::Wait {
                        duration: Duration::from_millis(500),
                    });
                }
                self.transition(
                    Phase::Recover(mode, RecoverStage::Retreat),
                    if faulted {
                        "arms disabled and re-enabled".into()
                    } else {
                        "arms holding".into()
                    },
                );
            }
            RecoverStage::Retreat => {
                for (i, role) in [Role::Right, Role::Left].into_iter().enumerate() {
                    let s = self.arms[i]
                        .operating_state()
                        .map_err(|e| arm_cause(role, HalError::from_error(&e)))?;
                    if s.state != OperatingState::Enabled {
                        return Err(FailureCause::Arm {
                            role,
                            kind: ErrorKind::NotReady,
                            message: format!("{:?} after recovery", s.state),
                        });
                    }
                }
                let reason = match mode {
                    FailureMode::NeedleInsertion => {
                        if self.holder == Some(Role::Right) && !self.inserted.is_empty() {
                            let mut back: Vec<Isometry3<f64>> =
                                self.inserted.iter().rev().skip(1).copied().collect();
                            back.extend(self.approach_goals.iter().rev().copied());
                            self.lanes[0].push(Segment::Move {
                                waypoints: back,
                                speed: self.cfg.speeds.tissue,
                            });
                            self.inserted.clear();
                            "retracting the needle along the executed path"
                        } else {
                            "nothing to retract"
                        }
                    }
                    FailureMode::GraspPull => {
                        self.queue_jaw(Role::Left, mts_hal::gripper::JAW_OPEN_RAD);
                        self.queue_retreat(Role::Left)?;
                        if self.holder == Some(Role::Left) {
                            self.holder = None;
                        }
                        "left arm released and retreated"
                    }
                    FailureMode::HandOff => {
                        self.queue_jaw(Role::Right, mts_hal::gripper::JAW_OPEN_RAD);
                        self.queue_retreat(Role::Right)?;
                        if self.holder == Some(Role::Right) {
                            self.holder = None;
                        }
                        "right arm released and retreated"
                    }
                    FailureMode::Planning | FailureMode::Thread => "no recovery",
                };
                self.transition(Phase::Recover(mode, RecoverStage::Resume), reason.into());
            }
            RecoverStage::Resume => {
                self.pending = None;
                let (to, reason) = match mode {
                    FailureMode::NeedleInsertion => (
                        Phase::Orient(OrientStage::Locate),
                        "re-orienting for a new insertion",
                    ),
                    FailureMode::GraspPull => (
                        Phase::Grasp(GraspStage::Locate, AfterGrasp::Pull),
                        "re-grasping at N_T",
                    ),
                    FailureMode::HandOff if self.holder == Some(Role::Left) => (
                        Phase::HandOff(HandOffStage::Align),
                        "left still holds: hand-off again",
                    ),
                    FailureMode::HandOff => (
                        Phase::Grasp(GraspStage::Locate, AfterGrasp::HandOff),
                        "needle released by both: left re-grasps at N_T",
                    ),
                    FailureMode::Planning | FailureMode::Thread => (Phase::Failed, "unrecoverable"),
                };
                self.transition(to, reason.into());
            }
        }
        Ok(())
    }
}

/// Largest distance between corresponding points (`N_S`, mid-arc, `N_T`) of two needle poses, m.
fn needle_distance(needle: &mts_hal::SutureNeedle, a: &Isometry3<f64>, b: &Isometry3<f64>) -> f64 {
    [0.0, 0.5 * needle.arc_angle, needle.arc_angle]
        .iter()
        .map(|&s| {
            let p = needle.point_at(s);
            (a * p - b * p).norm()
        })
        .fold(0.0, f64::max)
}

fn finite(e: &NeedleEstimate) -> bool {
    [&e.needle_in_world, &e.tip_in_world, &e.suture_end_in_world]
        .iter()
        .all(|p| {
            p.translation.vector.iter().all(|v| v.is_finite())
                && p.rotation.coords.iter().all(|v| v.is_finite())
        })
}

fn arm_cause(role: Role, e: HalError) -> FailureCause {
    FailureCause::Arm {
        role,
        kind: e.kind,
        message: e.message,
    }
}
