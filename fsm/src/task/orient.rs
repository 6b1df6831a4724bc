//! S1 orient: locate the needle held by the right arm and turn its plane into the image plane.

use super::phase::{InsertStage, OrientStage, Phase};
use super::SutureTask;
use crate::perception::NeedlePerception;
use crate::planning::ThrowPlanner;
use crate::report::{FailureCause, Role};
use mts_hal::{Arm, Gripper, StereoCamera};

impl<A, S, P, N> SutureTask<A, S, P, N>
where
    A: Arm + Gripper,
    S: StereoCamera,
    P: ThrowPlanner,
    N: NeedlePerception,
{
    pub(super) fn orient(&mut self, stage: OrientStage) -> Result<(), FailureCause> {
        let Some(est) = self.perceive()? else {
            return Ok(());
        };
        // The first estimate calibrates the belief; after the alignment move the needle must
        // have moved with the jaw as predicted. With a SNAP that also means "still in the
        // groove"; a flat jaw only has the looser test of rigid motion.
        if stage == OrientStage::Refine {
            let before = self.belief.before_motion;
            self.check_held(&est, Role::Right, before)?;
        }
        // the camera sees the needle held by the arm: the whole discrepancy is the arm's
        // registration and kinematic error (with a SNAP) or the grasp (without), corrected in full
        self.fuse(&est, Role::Right)?;
        self.belief.before_motion = Some(est.needle_in_world);
        match stage {
            OrientStage::Locate => {
                let needle = self.believed_needle(Role::Right)?;
                let aligned = self.reachable_alignment(&needle, Role::Right, None);
                let goal = aligned * self.belief.needle_in_jaw.inverse();
                self.queue_move_in_roll(Role::Right, &[goal], &[], self.cfg.speeds.free)?;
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
}
