//! S5 hand-off: the left arm aligns the needle, the right engages at `N_S`, the left lets go.

use super::phase::{HandOffStage, Phase};
use super::sensing::{needle_distance, Sight};
use super::SutureTask;
use crate::belief::Outlier;
use crate::perception::NeedlePerception;
use crate::planning::ThrowPlanner;
use crate::report::{FailureCause, Role};
use mts_hal::{Arm, Gripper, JawContact, StereoCamera};
use nalgebra::{Translation3, Vector3};

impl<A, S, P, N> SutureTask<A, S, P, N>
where
    A: Arm + Gripper,
    S: StereoCamera,
    P: ThrowPlanner,
    N: NeedlePerception,
{
    pub(super) fn hand_off(&mut self, stage: HandOffStage) -> Result<(), FailureCause> {
        let free = self.cfg.speeds.free;
        match stage {
            HandOffStage::Align => {
                let needle = self.believed_needle(Role::Left)?;
                self.belief.before_motion = Some(needle);
                let aligned = self.reachable_alignment(
                    &needle,
                    Role::Left,
                    Some((Role::Right, self.grips.suture_s)),
                );
                let goal = aligned * self.belief.needle_in_jaw.inverse();
                self.queue_move_in_roll(Role::Left, &[goal], &[], free)?;
                self.transition(
                    Phase::HandOff(HandOffStage::Locate),
                    "left arm aligning the needle with the image plane".into(),
                );
            }
            HandOffStage::Locate => {
                let Some(est) = self.perceive()? else {
                    return Ok(());
                };
                let before = self.belief.before_motion;
                self.check_held(&est, Role::Left, before)?;
                self.fuse(&est, Role::Left)?;
                if self.cal.retry_search[Role::Right.index()] == 0 {
                    if let Some(errors) = self.belief.at_hand_off.clone() {
                        // the right arm grasps where it last took the needle: its error there
                        self.belief.errors[Role::Right.index()] = errors;
                    }
                }
                let along = self.retry_offset(Role::Right);
                self.approach_grasp(
                    Role::Right,
                    self.grips.suture_s,
                    &est.needle_in_world,
                    along,
                )?;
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
                if let Some(cause) = self.jaw_check(Role::Right, self.grips.suture_s)? {
                    return self.regrasp(Role::Right, cause, Phase::HandOff(HandOffStage::Locate));
                }
                self.queue_jaw(Role::Left, mts_hal::gripper::JAW_OPEN_RAD);
                self.transition(
                    Phase::HandOff(HandOffStage::Separate),
                    "right engaged; left disengaging at N_T".into(),
                );
            }
            HandOffStage::Separate => {
                self.closed_grasp(Role::Right, self.grips.suture_s)?;
                let jaw = self.jaw_in_world(Role::Right)?;
                self.queue_retreat(Role::Left)?;
                let normal = self
                    .book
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
                            && !self.cal.calibrating
                            && self.jaw_reading(Role::Right)?.0 == JawContact::Seated;
                        if !held {
                            return Err(FailureCause::PerceptionLost { reason });
                        }
                        let phase = self.book.phase;
                        self.transition(
                            phase,
                            format!("needle not seen ({reason}); the right jaw holds it"),
                        );
                        return self.finish_throw();
                    }
                };
                let before = Some(self.belief.grasp_needle);
                if let Err(cause) = self.check_held(&est, Role::Right, before) {
                    // The right jaw reads seated and the needle went up with it: it holds the
                    // needle, only not where it aimed (a retry moved along the jaw lands elsewhere
                    // on the arc: 4 mm along it on driver seeds 9608, 9617). The camera says where:
                    // the grasp belief is re-opened on the estimate instead of failing the throw.
                    let carried = needle_distance(
                        &self.cfg.needle,
                        &self.belief.grasp_needle,
                        &est.needle_in_world,
                    ) > 0.5 * self.cfg.handling.retreat_distance;
                    // a grasp elsewhere along the arc, not an estimate of something else (30 mm /
                    // 56° was taken for one on seed 9766 and failed the next check)
                    let p = &self.cfg.perception;
                    let near = matches!(cause, FailureCause::GraspNotHeld { translation, rotation, .. }
                        if translation <= 1.5 * p.consistency_translation
                            && rotation <= 1.5 * p.consistency_rotation);
                    if !(carried && near && self.jaw_holds(Role::Right)? == Some(true)) {
                        return Err(cause);
                    }
                    self.fuse_with(&est, Role::Right, 1.0, Outlier::Slip)?;
                    let phase = self.book.phase;
                    self.transition(
                        phase,
                        format!(
                            "the right jaw holds the needle, not where it aimed ({cause:?}): \
                             grasp belief re-opened on the estimate"
                        ),
                    );
                } else {
                    self.fuse(&est, Role::Right)?;
                }
                self.belief.at_hand_off = Some(self.belief.errors[Role::Right.index()].clone());
                if self.cal.calibrating {
                    self.after_calibration()?;
                } else {
                    self.finish_throw()?;
                }
            }
        }
        Ok(())
    }
}
