//! What a run produced: failure classification ([`FailureMode`], [`FailureCause`]), the transition
//! log ([`Transition`]) and the structured, serde-serialisable [`RunReport`].

use mts_hal::ErrorKind;
use serde::{Deserialize, Serialize};

/// The report's failure classes (Table 7.3), plus the two ways a task can stop before any motion.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, Deserialize)]
pub enum FailureMode {
    /// "N.I.": incorrect needle orientation or insertion (S1, S2).
    #[serde(rename = "N.I.")]
    NeedleInsertion,
    /// "G.P.": incorrect needle re-grasp and pull after insertion (S3, S4).
    #[serde(rename = "G.P.")]
    GraspPull,
    /// "H.O.": failure in the needle hand-off (S5).
    #[serde(rename = "H.O.")]
    HandOff,
    /// No feasible plan for a throw.
    #[serde(rename = "plan")]
    Planning,
    /// The thread budget cannot cover the next throw.
    #[serde(rename = "thread")]
    Thread,
}

impl FailureMode {
    /// The report's abbreviation ("N.I.", "G.P.", "H.O.") or "plan"/"thread".
    pub fn label(&self) -> &'static str {
        match self {
            FailureMode::NeedleInsertion => "N.I.",
            FailureMode::GraspPull => "G.P.",
            FailureMode::HandOff => "H.O.",
            FailureMode::Planning => "plan",
            FailureMode::Thread => "thread",
        }
    }
}

/// Which arm.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, Deserialize)]
pub enum Role {
    /// The right arm: holds the needle at `N_S`, orients and inserts it.
    Right,
    /// The left arm: grasps the needle at `N_T`, pulls it through, hands it back.
    Left,
}

impl Role {
    /// Index 0 (right) or 1 (left).
    pub fn index(self) -> usize {
        match self {
            Role::Right => 0,
            Role::Left => 1,
        }
    }

    /// The other arm.
    pub fn other(self) -> Role {
        match self {
            Role::Right => Role::Left,
            Role::Left => Role::Right,
        }
    }
}

/// What was detected.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub enum FailureCause {
    /// An arm command failed.
    Arm {
        /// Which arm.
        role: Role,
        /// The HAL error kind.
        kind: ErrorKind,
        /// The error text.
        message: String,
    },
    /// The camera failed to capture.
    Camera {
        /// The HAL error kind.
        kind: ErrorKind,
        /// The error text.
        message: String,
    },
    /// The needle was not found (after the configured retries).
    PerceptionLost {
        /// The last perception error.
        reason: String,
    },
    /// The needle is not where the believed grasp puts it (grasp did not hold, needle dropped,
    /// or slipped), found by perception.
    GraspNotHeld {
        /// Which arm was supposed to hold it.
        role: Role,
        /// Translation error, m.
        translation: f64,
        /// Rotation error, rad.
        rotation: f64,
    },
    /// A jaw closed on nothing: its angle sensor read the jaws meeting.
    JawEmpty {
        /// Which arm.
        role: Role,
        /// The measured jaw angle, rad.
        jaw_angle: f64,
    },
    /// A SNAP jaw closed on the needle outside its groove (the jaws stopped on the wire lying on
    /// the faces): a weak grasp that slips.
    GraspUnseated {
        /// Which arm.
        role: Role,
        /// The measured jaw angle, rad.
        jaw_angle: f64,
        /// The arc parameter aimed at, rad.
        s: f64,
    },
    /// During insertion the tip left the plan by more than the abort threshold.
    TrackingDeviation {
        /// Perceived tip − planned tip, m.
        deviation: f64,
        /// Trajectory index.
        index: usize,
    },
    /// After insertion the tip is not where the plan ends (off target, not deep enough, or
    /// not out at all).
    ExitOffTarget {
        /// Perceived final tip − planned final tip, m.
        error: f64,
    },
    /// The planner found no path.
    PlannerInfeasible {
        /// The planner's error.
        reason: String,
    },
    /// Not enough thread for the next throw.
    ThreadExhausted {
        /// Needed by the helical-loop estimate, m.
        needed: f64,
        /// Left in the budget, m.
        available: f64,
    },
    /// A geometric precondition failed (grasp parameter off the needle, no registration).
    Geometry {
        /// What.
        reason: String,
    },
    /// The task ran longer than `max_task_time`.
    TaskTimeout,
}

impl FailureCause {
    /// Whether a bounded retry can help. Lost communication, bad arguments, infeasible plans and
    /// an exhausted thread are final.
    pub fn is_recoverable(&self) -> bool {
        match self {
            FailureCause::Arm { kind, .. } | FailureCause::Camera { kind, .. } => matches!(
                kind,
                ErrorKind::Fault | ErrorKind::Timeout | ErrorKind::LimitViolated
            ),
            FailureCause::PerceptionLost { .. }
            | FailureCause::GraspNotHeld { .. }
            | FailureCause::JawEmpty { .. }
            | FailureCause::GraspUnseated { .. }
            | FailureCause::TrackingDeviation { .. }
            | FailureCause::ExitOffTarget { .. } => true,
            FailureCause::PlannerInfeasible { .. }
            | FailureCause::ThreadExhausted { .. }
            | FailureCause::Geometry { .. }
            | FailureCause::TaskTimeout => false,
        }
    }
}

/// One detected failure, as logged.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct FailureRecord {
    /// Time on the task clock, s.
    pub time: f64,
    /// Throw index.
    pub throw: usize,
    /// Step where it happened ("S1" … "S5", "plan").
    pub step: String,
    /// Class.
    pub mode: FailureMode,
    /// What was detected.
    pub cause: FailureCause,
    /// 1-based attempt of this class within the throw.
    pub attempt: u32,
    /// Whether a retry followed.
    pub retried: bool,
}

/// A state machine transition.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Transition {
    /// Time on the task clock, s.
    pub time: f64,
    /// Throw index, if within a throw.
    pub throw: Option<usize>,
    /// State left ("S2 insert/approach").
    pub from: String,
    /// State entered.
    pub to: String,
    /// Why.
    pub reason: String,
}

/// Time spent in each step of one throw, s (retries included in their step).
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
pub struct StepTimes {
    /// S1 needle orientation.
    pub orient: f64,
    /// S2 insertion.
    pub insert: f64,
    /// S3 grasp and pull about the centre.
    pub grasp: f64,
    /// S4 pull until taut.
    pub pull: f64,
    /// S5 hand-off.
    pub handoff: f64,
    /// Recovery actions (retract, release, arm reset).
    pub recovery: f64,
    /// S0 calibration of the left arm (before the first throw; its hand-offs back to the right
    /// arm count here too). Not part of [`StepTimes::total`]: it precedes the throw's start.
    #[serde(default)]
    pub calibration: f64,
}

impl StepTimes {
    /// Sum of all steps, s.
    pub fn total(&self) -> f64 {
        self.orient + self.insert + self.grasp + self.pull + self.handoff + self.recovery
    }
}

/// Thread bookkeeping of one throw (section 6.1, thread length management).
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
pub struct ThreadUse {
    /// Thread this throw used by the helical-loop estimate √((2πr)² + w²), m.
    pub helix_estimate: f64,
    /// Free thread between the exit point and the needle when taut, by the estimate, m.
    pub free_after: f64,
    /// Distance the needle was pulled away from the exit (commanded), m.
    pub pull_distance: f64,
    /// Distance of the perceived suture end from the exit point after the pull, m.
    pub measured_pull: f64,
    /// Estimated slack left (free length beyond the pull), m.
    pub slack: f64,
}

/// A rolling-horizon check during insertion.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct ReplanRecord {
    /// Time, s.
    pub time: f64,
    /// Trajectory index reached.
    pub index: usize,
    /// Perceived tip − planned tip, m.
    pub deviation: f64,
    /// Whether a new plan was adopted (`false`: under the threshold, or the planner refused).
    pub replanned: bool,
    /// The planner's refusal, if any.
    pub planner_error: Option<String>,
}

/// How a throw ended.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub enum ThrowOutcome {
    /// All five steps completed.
    Success,
    /// Stopped by a failure (see `failures`).
    Failed,
    /// Never started (an earlier throw failed).
    NotAttempted,
}

/// Everything recorded about one throw.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct ThrowReport {
    /// Throw index.
    pub index: usize,
    /// Outcome.
    pub outcome: ThrowOutcome,
    /// The failure that ended the throw.
    pub failure_mode: Option<FailureMode>,
    /// Every failure detected in this throw (retried or final).
    pub failures: Vec<FailureRecord>,
    /// Time per step, s.
    pub step_times: StepTimes,
    /// Start time on the task clock, s.
    pub start: f64,
    /// Duration, s.
    pub duration: f64,
    /// Planned tip positions (the plan before any re-plan), world frame, m.
    pub planned_tip_path: Vec<[f64; 3]>,
    /// Tip positions predicted from the inserting arm's kinematics and the grasp belief, each
    /// control period during insertion, world frame, m.
    pub executed_tip_path: Vec<[f64; 3]>,
    /// Tip positions perceived during insertion, world frame, m.
    pub perceived_tip_path: Vec<[f64; 3]>,
    /// Rolling-horizon checks.
    pub replans: Vec<ReplanRecord>,
    /// Residuals of the visual servo at the pre-entry pose, one per measurement: perceived tip
    /// vs the commanded pre-entry tip pose, `[m, rad]` (the last one is what the insertion
    /// started with).
    #[serde(default)]
    pub servo_residuals: Vec<[f64; 2]>,
    /// Perceived final tip − planned final tip after insertion, m.
    pub exit_error: Option<f64>,
    /// Thread bookkeeping.
    pub thread: ThreadUse,
}

impl ThrowReport {
    pub(crate) fn new(index: usize) -> Self {
        Self {
            index,
            outcome: ThrowOutcome::NotAttempted,
            failure_mode: None,
            failures: Vec::new(),
            step_times: StepTimes::default(),
            start: 0.0,
            duration: 0.0,
            planned_tip_path: Vec::new(),
            executed_tip_path: Vec::new(),
            perceived_tip_path: Vec::new(),
            replans: Vec::new(),
            servo_residuals: Vec::new(),
            exit_error: None,
            thread: ThreadUse::default(),
        }
    }
}

/// How the whole task ended.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub enum TaskOutcome {
    /// Not finished yet.
    Running,
    /// Every throw completed.
    Success,
    /// Stopped at a throw.
    Failed {
        /// Throw index.
        throw: usize,
        /// Class.
        mode: FailureMode,
        /// What was detected last.
        cause: FailureCause,
    },
}

/// The structured report of a run.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct RunReport {
    /// Outcome.
    pub outcome: TaskOutcome,
    /// Throws planned.
    pub throws_planned: usize,
    /// Throws completed.
    pub throws_completed: usize,
    /// Throws attempted (started S1).
    pub throws_attempted: usize,
    /// Total task time on the task clock, s.
    pub total_time: f64,
    /// Per throw.
    pub throws: Vec<ThrowReport>,
    /// Every transition.
    pub transitions: Vec<Transition>,
    /// Thread budget at the start (length − tail), m.
    pub thread_budget: f64,
    /// Thread left by the estimate at the end, m.
    pub thread_remaining: f64,
    /// Whether the jaws carried SNAPs.
    pub snap: bool,
    /// Free-space top speed used, m/s.
    pub top_speed: f64,
    /// Arm disable/enable cycles done after faults.
    pub arm_resets: u32,
    /// Estimates that showed the grasp had moved in a jaw (the error belief re-opened it).
    #[serde(default)]
    pub grasp_slips: u32,
    /// Estimates refused as outliers where the needle could not have moved (mid-pull, or far
    /// off the path in tissue).
    #[serde(default)]
    pub estimates_rejected: u32,
}
