//! S0 calibration (optional): a free-space hand-off that measures the left arm's error before
//! the first throw.

use super::phase::{CalibrateStage, HandOffStage, Phase};
use super::sensing::needle_distance;
use super::SutureTask;
use crate::geometry::{pose_error, rotate_about_centre};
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
    /// S0: a hand-off in free space that calibrates the left arm (see
    /// [`crate::HandlingConfig::calibration_rounds`]); the needle comes back to the right arm
    /// through the S5 hand-off, whose check returns here through [`Self::after_calibration`].
    pub(super) fn calibrate(&mut self, stage: CalibrateStage) -> Result<(), FailureCause> {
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
                let goal = shown * self.belief.needle_in_jaw.inverse();
                self.queue_move_in_roll(Role::Right, &[goal], &[], free)?;
                self.transition(
                    Phase::Calibrate(CalibrateStage::Locate),
                    format!(
                        "round {}: right arm presenting the needle",
                        self.cal.rounds + 1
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
                let moved = needle_distance(
                    &self.cfg.needle,
                    &self.belief.grasp_needle,
                    &est.needle_in_world,
                );
                if moved > self.cfg.perception.consistency_translation {
                    return Err(FailureCause::GraspNotHeld {
                        role: Role::Left,
                        translation: moved,
                        rotation: pose_error(&self.belief.grasp_needle, &est.needle_in_world).1,
                    });
                }
                let believed = self.believed_needle(Role::Left)?;
                let (_, dr) = pose_error(&believed, &est.needle_in_world);
                let dp = needle_distance(&self.cfg.needle, &believed, &est.needle_in_world);
                self.fuse(&est, Role::Left)?;
                self.cal.rounds += 1;
                let ic = self.cfg.insertion;
                self.cal.residual = if dp <= ic.servo_tolerance && dr <= ic.servo_rotation_tolerance
                {
                    0.0
                } else {
                    dp
                };
                // one view cannot tell a world-frame (registration) error from one in the jaw
                // frame; turning the needle about its centre, as the pull will, shows which
                let needle = self.believed_needle(Role::Left)?;
                let turned = rotate_about_centre(&needle, self.cfg.handling.calibration_turn);
                self.belief.before_motion = Some(needle);
                let goal = turned * self.belief.needle_in_jaw.inverse();
                self.queue_move(Role::Left, &[goal], free);
                self.transition(
                    Phase::Calibrate(CalibrateStage::Turn),
                    format!(
                        "round {}: left arm was {:.2} mm / {:.1}° off; turning the needle",
                        self.cal.rounds,
                        dp * 1e3,
                        dr.to_degrees()
                    ),
                );
            }
            CalibrateStage::Turn => {
                let Some(est) = self.perceive()? else {
                    return Ok(());
                };
                let before = self.belief.before_motion;
                self.check_held(&est, Role::Left, before)?;
                self.fuse(&est, Role::Left)?;
                self.transition(
                    Phase::HandOff(HandOffStage::Align),
                    format!(
                        "round {}: left arm error seen at two orientations; handing the needle \
                         back",
                        self.cal.rounds
                    ),
                );
            }
        }
        Ok(())
    }

    /// After the hand-off back to the right arm that ends a calibration round: another round,
    /// or the first throw.
    pub(super) fn after_calibration(&mut self) -> Result<(), FailureCause> {
        let done =
            self.cal.residual == 0.0 || self.cal.rounds >= self.cfg.handling.calibration_rounds;
        if !done {
            self.transition(
                Phase::Calibrate(CalibrateStage::Present),
                "left arm not yet within the servo tolerances: another round".into(),
            );
            return Ok(());
        }
        self.cal.calibrating = false;
        self.cal.left_calibrated = true;
        let n = self.book.plans.len();
        self.begin_throw(format!(
            "left arm calibrated in {} round(s); {n} throws planned",
            self.cal.rounds
        ))
    }
}
