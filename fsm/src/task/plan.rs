//! Planning the throws and sequencing them: the planner's call, the thread check before each
//! throw, and the step from one throw to the next.

use super::phase::{CalibrateStage, OrientStage, Phase};
use super::state::Attempts;
use super::{pos, secs, SutureTask};
use crate::geometry::helix_turn_length;
use crate::perception::NeedlePerception;
use crate::planning::{ThrowPlan, ThrowPlanner};
use crate::report::{FailureCause, Role, TaskOutcome, ThrowOutcome, ThrowReport};
use mts_hal::{Arm, Gripper, StereoCamera};

impl<A, S, P, N> SutureTask<A, S, P, N>
where
    A: Arm + Gripper,
    S: StereoCamera,
    P: ThrowPlanner,
    N: NeedlePerception,
{
    pub(super) fn plan(&mut self) -> Result<(), FailureCause> {
        let Some(input) = self.book.input.clone() else {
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
        // each throw leaned about its bite where its natural plane asks a wrist for too much
        let mut leans = Vec::new();
        let plans: Vec<ThrowPlan> = plans
            .iter()
            .map(|p| {
                let (leaned, lean) = self.lean_for_reach(p);
                if lean != 0.0 {
                    leans.push(format!("throw {} {:.0}°", p.index, lean.to_degrees()));
                }
                leaned
            })
            .collect();
        self.report.throws_planned = plans.len();
        self.report.throws = (0..plans.len()).map(ThrowReport::new).collect();
        for (r, p) in self.report.throws.iter_mut().zip(&plans) {
            r.planned_tip_path = p.tip_path.iter().map(pos).collect();
        }
        let n = plans.len();
        self.book.plans = plans;
        self.book.throw = 0;
        if self.cfg.handling.calibration_rounds > 0
            && !self.cal.left_calibrated
            && self.belief.holder == Some(Role::Right)
        {
            self.cal.calibrating = true;
            self.cal.rounds = 0;
            self.transition(
                Phase::Calibrate(CalibrateStage::Present),
                format!(
                    "{n} throws planned{}; calibrating the left arm by a hand-off in free space",
                    leaned_note(&leans)
                ),
            );
            return Ok(());
        }
        self.begin_throw(format!("{n} throws planned{}", leaned_note(&leans)))
    }

    pub(super) fn entry_spacing(&self, j: usize) -> f64 {
        let pitch = self.book.input.as_ref().map(|i| i.pitch).unwrap_or(0.0);
        if j == 0 {
            return pitch;
        }
        let a = self.book.plans[j - 1].entry.translation.vector;
        let b = self.book.plans[j].entry.translation.vector;
        (b - a).norm()
    }

    pub(super) fn begin_throw(&mut self, reason: String) -> Result<(), FailureCause> {
        let needed = helix_turn_length(self.cfg.needle.radius, self.entry_spacing(self.book.throw));
        self.book.attempts = Attempts::default();
        self.pulling.second_grip_retries = 0;
        self.book.throw_started = self.rig.clock.now();
        if let Some(r) = self.report.throws.get_mut(self.book.throw) {
            r.start = secs(self.book.throw_started.saturating_sub(self.book.started_at));
        }
        // a throw the thread cannot cover is not attempted
        if needed > self.thread.free {
            return Err(FailureCause::ThreadExhausted {
                needed,
                available: self.thread.free,
            });
        }
        self.report.throws_attempted = self.book.throw + 1;
        // nothing of this throw is in the tissue yet: an N.I. failure before its insertion has
        // nothing to retract (the last throw's path had been retraced with the needle at N_S,
        // through the tissue and out of the phantom's side: 10 of 100 driver trials)
        self.ins.inserted.clear();
        self.ins.approach_goals.clear();
        self.transition(Phase::Orient(OrientStage::Locate), reason);
        Ok(())
    }

    pub(super) fn finish_throw(&mut self) -> Result<(), FailureCause> {
        let now = self.rig.clock.now();
        if let Some(r) = self.report.throws.get_mut(self.book.throw) {
            r.outcome = ThrowOutcome::Success;
            r.duration = secs(now.saturating_sub(self.book.throw_started));
        }
        self.report.throws_completed += 1;
        if self.book.throw + 1 >= self.book.plans.len() {
            self.report.outcome = TaskOutcome::Success;
            self.report.total_time = secs(now.saturating_sub(self.book.started_at));
            self.transition(Phase::Done, "all throws completed".into());
            return Ok(());
        }
        let done = self.book.throw;
        self.book.throw += 1;
        self.begin_throw(format!("throw {done} completed; needle back at N_S"))
    }
}

/// ", leaned about the bite for the wrists: throw 2 10°, …" for the plan's transition, or "".
fn leaned_note(leans: &[String]) -> String {
    if leans.is_empty() {
        String::new()
    } else {
        format!(
            ", leaned about the bite for the wrists: {}",
            leans.join(", ")
        )
    }
}
