//! Failures and recovery: log a failure, count it against its class's limit, and retract or
//! release and resume (or fail the task).

use super::grasping::is_closed;
use super::phase::{AfterGrasp, GraspStage, HandOffStage, OrientStage, Phase, RecoverStage};
use super::{secs, SutureTask};
use crate::motion::Segment;
use crate::perception::NeedlePerception;
use crate::planning::ThrowPlanner;
use crate::report::{FailureCause, FailureMode, FailureRecord, Role, TaskOutcome, ThrowOutcome};
use mts_hal::{Arm, ErrorKind, Gripper, HalError, OperatingState, StateCommand, StereoCamera};
use nalgebra::Isometry3;
use std::time::Duration;

impl<A, S, P, N> SutureTask<A, S, P, N>
where
    A: Arm + Gripper,
    S: StereoCamera,
    P: ThrowPlanner,
    N: NeedlePerception,
{
    /// Logs a failure in the current throw's record (`step`: the step's name, or the class's
    /// label for planning and thread failures).
    pub(super) fn record_failure(
        &mut self,
        step: String,
        mode: FailureMode,
        cause: &FailureCause,
        attempt: u32,
        retried: bool,
    ) {
        let time = secs(self.rig.clock.now().saturating_sub(self.book.started_at));
        let record = FailureRecord {
            time,
            throw: self.book.throw,
            step,
            mode,
            cause: cause.clone(),
            attempt,
            retried,
        };
        if let Some(r) = self.report.throws.get_mut(self.book.throw) {
            r.failures.push(record);
        }
    }

    pub(super) fn fail(&mut self, cause: FailureCause, mode: Option<FailureMode>) {
        let mode = mode.unwrap_or_else(|| self.book.phase.failure_mode());
        if !self.cal.left_calibrated
            && matches!(
                cause,
                FailureCause::GraspNotHeld {
                    role: Role::Left,
                    ..
                }
            )
        {
            self.cal.grasp_search += 1;
        }
        let step = match mode {
            FailureMode::Planning | FailureMode::Thread => mode.label(),
            _ => self.book.phase.step_name(),
        }
        .to_string();
        for lane in self.rig.lanes.iter_mut() {
            lane.clear();
        }
        for arm in self.rig.arms.iter_mut() {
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
            self.book.pending = Some(cause.clone());
            self.transition(
                Phase::Recover(mode, RecoverStage::Reset),
                format!(
                    "{} failure ({cause:?}); retry {count} of {limit}",
                    mode.label()
                ),
            );
            return;
        }
        let now = self.rig.clock.now();
        if let Some(r) = self.report.throws.get_mut(self.book.throw) {
            r.outcome = ThrowOutcome::Failed;
            r.failure_mode = Some(mode);
            r.duration = secs(now.saturating_sub(self.book.throw_started));
        }
        self.report.total_time = secs(now.saturating_sub(self.book.started_at));
        self.report.outcome = TaskOutcome::Failed {
            throw: self.book.throw,
            mode,
            cause: cause.clone(),
        };
        self.transition(
            Phase::Failed,
            format!("{} failure ({cause:?}); no retry left", mode.label()),
        );
    }

    /// Counts one more attempt of the recovery class `mode` in this throw: (attempts, limit).
    pub(super) fn count_attempt(&mut self, mode: FailureMode) -> (u32, u32) {
        match mode {
            FailureMode::NeedleInsertion => {
                self.book.attempts.insertion += 1;
                (self.book.attempts.insertion, self.cfg.recovery.insertion)
            }
            FailureMode::GraspPull => {
                self.book.attempts.grasp += 1;
                (self.book.attempts.grasp, self.cfg.recovery.grasp)
            }
            FailureMode::HandOff => {
                self.book.attempts.handoff += 1;
                (self.book.attempts.handoff, self.cfg.recovery.handoff)
            }
            FailureMode::Planning | FailureMode::Thread => (1, 0),
        }
    }

    pub(super) fn reset_arms(&mut self) -> Result<(), FailureCause> {
        for (i, role) in [Role::Right, Role::Left].into_iter().enumerate() {
            let arm = &mut self.rig.arms[i];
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

    pub(super) fn recover(
        &mut self,
        mode: FailureMode,
        stage: RecoverStage,
    ) -> Result<(), FailureCause> {
        match stage {
            RecoverStage::Reset => {
                let faulted = matches!(
                    self.book.pending,
                    Some(FailureCause::Arm {
                        kind: ErrorKind::Fault,
                        ..
                    })
                );
                if faulted {
                    // a jaw closed before the fault no longer squeezes (the arm holds where it
                    // is once enabled again): close it again once its arm is ready, so its grip
                    // and its reading are those of the jaw checks
                    let mut closed = [false; 2];
                    for role in [Role::Right, Role::Left] {
                        let (_, angle) = self.raw_jaw_reading(role)?;
                        closed[role.index()] = is_closed(angle);
                    }
                    self.reset_arms()?;
                    let timeout = Duration::from_secs_f64(self.cfg.recovery.ready_timeout);
                    for role in [Role::Right, Role::Left] {
                        self.rig.lanes[role.index()].push(Segment::Ready { timeout });
                        if closed[role.index()] {
                            self.queue_jaw(role, mts_hal::gripper::JAW_CLOSED_RAD);
                        }
                    }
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
                    let s = self.rig.arms[i]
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
                        if self.belief.holder == Some(Role::Right) && !self.ins.inserted.is_empty()
                        {
                            let mut back: Vec<Isometry3<f64>> =
                                self.ins.inserted.iter().rev().skip(1).copied().collect();
                            back.extend(self.ins.approach_goals.iter().rev().copied());
                            self.rig.lanes[0].push(Segment::Move {
                                waypoints: back,
                                speed: self.cfg.speeds.tissue,
                            });
                            self.ins.inserted.clear();
                            "retracting the needle along the executed path"
                        } else {
                            "nothing to retract"
                        }
                    }
                    FailureMode::GraspPull => {
                        self.queue_jaw(Role::Left, mts_hal::gripper::JAW_OPEN_RAD);
                        self.queue_retreat(Role::Left)?;
                        if self.belief.holder == Some(Role::Left) {
                            self.belief.holder = None;
                        }
                        "left arm released and retreated"
                    }
                    FailureMode::HandOff => {
                        // the jaws say who holds: the one jaw still holding the needle is not
                        // opened (after a fault cut the amplifiers and the arms sagged, one
                        // grip may have given; after a lost sight the right may hold alone)
                        let right = self.jaw_holds(Role::Right)?;
                        let left = self.jaw_holds(Role::Left)?;
                        if right == Some(true) && left == Some(false) {
                            self.queue_jaw(Role::Left, mts_hal::gripper::JAW_OPEN_RAD);
                            self.belief.holder = Some(Role::Right);
                            "the right jaw holds the needle, the left not: left released"
                        } else {
                            self.queue_jaw(Role::Right, mts_hal::gripper::JAW_OPEN_RAD);
                            self.queue_retreat(Role::Right)?;
                            if self.belief.holder == Some(Role::Right) {
                                self.belief.holder = None;
                            }
                            "right arm released and retreated"
                        }
                    }
                    FailureMode::Planning | FailureMode::Thread => "no recovery",
                };
                self.transition(Phase::Recover(mode, RecoverStage::Resume), reason.into());
            }
            RecoverStage::Resume => {
                self.book.pending = None;
                let (to, reason) = match mode {
                    FailureMode::NeedleInsertion => (
                        Phase::Orient(OrientStage::Locate),
                        "re-orienting for a new insertion",
                    ),
                    FailureMode::GraspPull => (
                        Phase::Grasp(GraspStage::Locate, AfterGrasp::Pull),
                        "re-grasping at N_T",
                    ),
                    FailureMode::HandOff if self.belief.holder == Some(Role::Right) => (
                        Phase::HandOff(HandOffStage::Separate),
                        "the right jaw holds: arms separating",
                    ),
                    FailureMode::HandOff if self.belief.holder == Some(Role::Left) => (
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

pub(super) fn arm_cause(role: Role, e: HalError) -> FailureCause {
    FailureCause::Arm {
        role,
        kind: e.kind,
        message: e.message,
    }
}
