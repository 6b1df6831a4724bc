//! S3 grasp: the left arm grasps at `N_T`, a test pull checks the grasp, and the needle is pulled
//! out of the tissue about its centre of curvature, along the channel the insertion cut.

use super::phase::{AfterGrasp, GraspStage, HandOffStage, Phase, PullStage};
use super::sensing::{needle_distance, Sight};
use super::SutureTask;
use crate::belief::Outlier;
use crate::geometry::{arc_parameter, pose_error, rotate_about_centre};
use crate::perception::NeedlePerception;
use crate::planning::ThrowPlanner;
use crate::report::{FailureCause, Role};
use mts_hal::{Arm, Gripper, StereoCamera};
use nalgebra::{Isometry3, Point3, Translation3, UnitQuaternion, Vector3};

impl<A, S, P, N> SutureTask<A, S, P, N>
where
    A: Arm + Gripper,
    S: StereoCamera,
    P: ThrowPlanner,
    N: NeedlePerception,
{
    pub(super) fn grasp(
        &mut self,
        stage: GraspStage,
        after: AfterGrasp,
    ) -> Result<(), FailureCause> {
        match stage {
            GraspStage::Locate => {
                let Some(est) = self.perceive()? else {
                    return Ok(());
                };
                if after == AfterGrasp::Pull && self.belief.holder == Some(Role::Right) {
                    self.pulling.channel = Some(self.believed_needle(Role::Right)?);
                }
                let search = self.tip_grasp_offset();
                self.approach_grasp(Role::Left, self.grips.tip_s, &est.needle_in_world, search)?;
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
                let previous = self.belief.holder;
                if let Some(cause) = self.jaw_check(Role::Left, self.grips.tip_s)? {
                    return self.regrasp(
                        Role::Left,
                        cause,
                        Phase::Grasp(GraspStage::Locate, after),
                    );
                }
                let h = self.cfg.handling;
                // (a grasp aimed off the needle on purpose, a search, moves it by design)
                let aimed_on = self.tip_grasp_offset() == 0.0;
                if previous == Some(Role::Right)
                    && aimed_on
                    && h.second_grip_check
                    && self.pulling.second_grip_retries < h.second_grip_retries
                {
                    self.transition(
                        Phase::Grasp(GraspStage::Steady, after),
                        "left engaged; seeing whether the needle moved before the right lets go"
                            .into(),
                    );
                    return Ok(());
                }
                self.hand_over_to_left(previous, after)?;
            }
            GraspStage::Steady => {
                let est = match self.perceive_maybe_hidden()? {
                    Sight::Seen(e) => e,
                    Sight::Retry => return Ok(()),
                    Sight::Hidden(_) => return self.hand_over_to_left(self.belief.holder, after),
                };
                let located = self.belief.grasp_needle;
                let moved = needle_distance(&self.cfg.needle, &located, &est.needle_in_world);
                let turned = pose_error(&located, &est.needle_in_world).1;
                let (tol, tol_r) = self.cfg.handling.second_grip_tolerance;
                if moved <= tol && turned <= tol_r {
                    return self.hand_over_to_left(self.belief.holder, after);
                }
                self.correct_from_second_grip(&est, &located)?;
                self.pulling.second_grip_retries += 1;
                self.queue_jaw(Role::Left, mts_hal::gripper::JAW_OPEN_RAD);
                self.queue_retreat(Role::Left)?;
                self.transition(
                    Phase::Grasp(GraspStage::Locate, after),
                    format!(
                        "the needle moved {:.2} mm / {:.1}° as the left jaw closed: left arm \
                         corrected, grasping again before the right lets go ({} of {})",
                        moved * 1e3,
                        turned.to_degrees(),
                        self.pulling.second_grip_retries,
                        self.cfg.handling.second_grip_retries
                    ),
                );
            }
            GraspStage::Verify => {
                self.pulling.second_grip_retries = 0;
                // see where the new grasp put the needle before turning it about its centre: a
                // centre off by the grasp residual (or the left arm's unknown error) would cut
                // the tissue sideways; if the check after the turn finds the grasp did not hold,
                // this update is taken back
                let Some(est) = self.perceive()? else {
                    return Ok(());
                };
                self.pulling.snapshot = Some(self.belief.errors[Role::Left.index()].clone());
                self.fuse(&est, Role::Left)?;
                let needle = self.believed_needle(Role::Left)?;
                let (base, done) = self.on_channel(&needle, after);
                let turned = rotate_about_centre(&base, done + self.cfg.handling.verify_angle);
                let goal = turned * self.belief.needle_in_jaw.inverse();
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
                        self.pulling.snapshot = None;
                        self.cal.left_calibrated = true;
                        let needle = self.believed_needle(Role::Left)?;
                        let phi = self.pull_angle(&needle);
                        self.pulling.remaining = phi;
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
                let before = Some(self.belief.grasp_needle);
                let snapshot = self.pulling.snapshot.take();
                if let Err(e) = self.check_held(&est, Role::Left, before) {
                    if let Some(s) = snapshot {
                        self.belief.errors[Role::Left.index()] = s;
                    }
                    return Err(e);
                }
                self.fuse(&est, Role::Left)?;
                self.cal.left_calibrated = true;
                if after == AfterGrasp::HandOff {
                    self.transition(
                        Phase::HandOff(HandOffStage::Align),
                        "needle re-grasped at N_T".into(),
                    );
                    return Ok(());
                }
                let phi = self.pull_angle(&est.needle_in_world);
                self.pulling.remaining = phi;
                self.pull_chunk()?;
                self.transition(
                    Phase::Grasp(GraspStage::Pulling, after),
                    format!("grasp holds; pulling {phi:.2} rad about the centre of curvature"),
                );
            }
            GraspStage::Pulling => {
                if self.pulling.remaining > 0.0 {
                    match self.perceive_maybe_hidden()? {
                        Sight::Seen(est) => {
                            let before = self.belief.before_motion;
                            self.check_held(&est, Role::Left, before)?;
                            // held by the jaw and the tissue, the needle cannot jump: an
                            // estimate far off the belief is the tracker's (a short visible
                            // arc fits badly about some axes), not a slip
                            self.fuse_with(&est, Role::Left, 1.0, Outlier::Reject)?;
                        }
                        Sight::Retry => return Ok(()),
                        Sight::Hidden(reason) => {
                            let phase = self.book.phase;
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

    /// Offset along the left jaw's axis of its grasp at `N_T` (m): the retry offset once the left
    /// arm is calibrated, the grasp search before.
    fn tip_grasp_offset(&self) -> f64 {
        if self.cal.left_calibrated {
            self.retry_offset(Role::Left)
        } else {
            self.search_offset()
        }
    }

    /// The left jaw holds at `N_T`: the grasp becomes the needle's belief and, if the right arm
    /// held it, the right jaw opens and retreats, unwinding the insertion's turn.
    fn hand_over_to_left(
        &mut self,
        previous: Option<Role>,
        after: AfterGrasp,
    ) -> Result<(), FailureCause> {
        self.closed_grasp(Role::Left, self.grips.tip_s)?;
        if previous == Some(Role::Right) {
            self.queue_jaw(Role::Right, mts_hal::gripper::JAW_OPEN_RAD);
            // the insertion's turn, undone while the left arm pulls (the approach, then the
            // path, in reverse)
            let history: Vec<Isometry3<f64>> = (self.ins.approach_goals.iter())
                .chain(&self.ins.inserted)
                .copied()
                .collect();
            self.queue_retreat_unwinding(Role::Right, &history)?;
        }
        self.transition(
            Phase::Grasp(GraspStage::Verify, after),
            "left holds; right released N_S".into(),
        );
        Ok(())
    }

    /// Corrects the left arm's error belief from a needle that moved from `located` to `est` as
    /// the left jaw closed on it while the right still held it: the left's groove lies the move
    /// divided by [`crate::HandlingConfig::second_grip_share`] from `located` (the move itself
    /// by default), and that pose, taken as an estimate of the needle in the left jaw, updates
    /// the left arm's belief. The
    /// right arm's grasp belief is kept (it still holds the needle).
    fn correct_from_second_grip(
        &mut self,
        est: &crate::NeedleEstimate,
        located: &Isometry3<f64>,
    ) -> Result<(), FailureCause> {
        let share = self.cfg.handling.second_grip_share;
        let d = located.inverse() * est.needle_in_world;
        let scaled = Isometry3::from_parts(
            Translation3::from(d.translation.vector / share),
            UnitQuaternion::from_scaled_axis(d.rotation.scaled_axis() / share),
        );
        let groove = located * scaled;
        let kept = (
            self.belief.grasp_nominal,
            self.belief.needle_in_jaw,
            self.belief.holder,
        );
        self.closed_grasp(Role::Left, self.grips.tip_s)?;
        let implied = crate::NeedleEstimate::from_needle_pose(
            &self.cfg.needle,
            groove,
            est.quality,
            est.timestamp,
        );
        let fused = self.fuse(&implied, Role::Left);
        (
            self.belief.grasp_nominal,
            self.belief.needle_in_jaw,
            self.belief.holder,
        ) = kept;
        fused
    }

    /// The angle to turn the needle about its centre until it is out of the tissue: the arc
    /// parameter of the planned exit on `needle` plus the exit margin, rad (0 when the exit is
    /// not on the needle's arc).
    pub(super) fn pull_angle(&self, needle: &Isometry3<f64>) -> f64 {
        let exit = Point3::from(self.book.plans[self.book.throw].exit.translation.vector);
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
    pub(super) fn on_channel(
        &self,
        needle: &Isometry3<f64>,
        after: AfterGrasp,
    ) -> (Isometry3<f64>, f64) {
        match self.pulling.channel {
            Some(base) if after == AfterGrasp::Pull => {
                let x = (base.inverse() * needle).rotation * Vector3::x();
                (base, x.y.atan2(x.x))
            }
            _ => (*needle, 0.0),
        }
    }

    /// Queues the next piece of the pull about the centre of curvature (at most
    /// `handling.pull_chunk_angle` of what remains), from the current belief.
    pub(super) fn pull_chunk(&mut self) -> Result<(), FailureCause> {
        let h = self.cfg.handling;
        let phi = self.pulling.remaining.min(h.pull_chunk_angle);
        self.pulling.remaining -= phi;
        if self.pulling.remaining < 1e-6 {
            self.pulling.remaining = 0.0;
        }
        if phi <= 0.0 {
            return Ok(());
        }
        let needle = self.believed_needle(Role::Left)?;
        self.belief.before_motion = Some(needle);
        let (base, done) = self.on_channel(&needle, AfterGrasp::Pull);
        let n = (phi / h.waypoint_angle).ceil().max(1.0) as usize;
        let inv = self.belief.needle_in_jaw.inverse();
        let goals: Vec<Isometry3<f64>> = (1..=n)
            .map(|k| rotate_about_centre(&base, done + phi * k as f64 / n as f64) * inv)
            .collect();
        self.queue_move(Role::Left, &goals, self.cfg.speeds.tissue);
        Ok(())
    }
}
