//! The machine's states: [`Phase`] and the stages within each step, with their labels and the
//! report's failure class of each.

use crate::report::FailureMode;

#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(super) enum OrientStage {
    Locate,
    Refine,
}

/// Set-up of each jaw's zero reference (before planning): the left jaw closes on nothing, the
/// right holds the needle at `N_S`.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(super) enum JawZeroStage {
    Close,
    Read,
}

#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(super) enum CalibrateStage {
    Present,
    Locate,
    Close,
    Release,
    Separate,
    Check,
    Turn,
}

#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(super) enum InsertStage {
    Approach,
    Servo,
    Advance,
    Exit,
}

#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(super) enum GraspStage {
    Locate,
    Close,
    Release,
    Steady,
    Verify,
    Check,
    Pulling,
}

/// What follows a successful grasp by the left arm.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(super) enum AfterGrasp {
    /// Pull through the tissue about the centre of curvature, then S4.
    Pull,
    /// The needle is already out (re-grasp after a failed hand-off): straight to S5.
    HandOff,
}

#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(super) enum PullStage {
    Start,
    Check,
}

#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(super) enum HandOffStage {
    Align,
    Locate,
    Exchange,
    Release,
    Separate,
    Check,
}

#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(super) enum RecoverStage {
    Reset,
    Retreat,
    Resume,
}

#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(super) enum Phase {
    Idle,
    JawZero(JawZeroStage),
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
    pub(super) fn label(&self) -> String {
        match self {
            Phase::Idle => "idle".into(),
            Phase::JawZero(s) => format!("jaw zero/{s:?}").to_lowercase(),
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

    pub(super) fn step_name(&self) -> &'static str {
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
    pub(super) fn failure_mode(&self) -> FailureMode {
        match self {
            Phase::Orient(_) | Phase::Insert(_) => FailureMode::NeedleInsertion,
            Phase::Grasp(..) | Phase::Pull(_) => FailureMode::GraspPull,
            Phase::HandOff(_) | Phase::Calibrate(_) => FailureMode::HandOff,
            Phase::Recover(m, _) => *m,
            Phase::Idle | Phase::JawZero(_) | Phase::Plan | Phase::Done | Phase::Failed => {
                FailureMode::Planning
            }
        }
    }
}
