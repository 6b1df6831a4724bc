//! S4 pull: pull the thread away from the exit until taut by the helical-loop estimate and the
//! running thread budget.

use super::phase::{HandOffStage, Phase, PullStage};
use super::SutureTask;
use crate::geometry::helix_turn_length;
use crate::perception::NeedlePerception;
use crate::planning::ThrowPlanner;
use crate::report::{FailureCause, Role};
use mts_hal::{Arm, Gripper, StereoCamera};
use nalgebra::{Translation3, Vector3};

impl<A, S, P, N> SutureTask<A, S, P, N>
where
    A: Arm + Gripper,
    S: StereoCamera,
    P: ThrowPlanner,
    N: NeedlePerception,
{
    pub(super) fn pull(&mut self, stage: PullStage) -> Result<(), FailureCause> {
        let plan = &self.book.plans[self.book.throw];
        let exit = plan.exit.translation.vector;
        let entry = plan.entry.translation.vector;
        match stage {
            PullStage::Start => {
                self.pulling.channel = None;
                let helix =
                    helix_turn_length(self.cfg.needle.radius, self.entry_spacing(self.book.throw));
                let free_after = self.thread.free - helix;
                if free_after < 0.0 {
                    return Err(FailureCause::ThreadExhausted {
                        needed: helix,
                        available: self.thread.free,
                    });
                }
                let d = free_after.min(self.cfg.thread.max_pull);
                let normal = self
                    .book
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
                    (jaw * self.belief.needle_in_jaw * self.cfg.needle.suture_end_in_needle())
                        .translation
                        .vector;
                let target = exit + dir * d;
                let goal = Translation3::from(target - suture_end) * jaw;
                self.belief.before_motion = Some(jaw * self.belief.needle_in_jaw);
                self.queue_move(Role::Left, &[goal], self.cfg.speeds.free);
                self.thread.pending = free_after;
                if let Some(r) = self.report.throws.get_mut(self.book.throw) {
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
                let before = self.belief.before_motion;
                self.check_held(&est, Role::Left, before)?;
                self.fuse(&est, Role::Left)?;
                let measured = (est.suture_end_in_world.translation.vector - exit).norm();
                self.thread.free = self.thread.pending;
                self.report.thread_remaining = self.thread.free;
                if let Some(r) = self.report.throws.get_mut(self.book.throw) {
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
}
