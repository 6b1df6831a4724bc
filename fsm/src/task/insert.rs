//! S2 insert: visual servo to the pre-entry pose, then drive the tip along the planned path with
//! a rolling-horizon check (re-anchor, re-plan), and check the exit.

use super::phase::{AfterGrasp, GraspStage, InsertStage, Phase};
use super::{pos, secs, SutureTask};
use crate::belief::Outlier;
use crate::geometry::{offset_along, pose_error};
use crate::perception::NeedlePerception;
use crate::planning::ThrowPlanner;
use crate::report::{FailureCause, ReplanRecord, Role};
use mts_hal::{Arm, Gripper, StereoCamera};
use nalgebra::{Isometry3, Vector3};

impl<A, S, P, N> SutureTask<A, S, P, N>
where
    A: Arm + Gripper,
    S: StereoCamera,
    P: ThrowPlanner,
    N: NeedlePerception,
{
    /// The pre-entry tip pose: the first trajectory pose moved back along its tangent by the
    /// approach distance.
    pub(super) fn pre_entry(&self) -> Isometry3<f64> {
        offset_along(
            &self.ins.path[0],
            &Vector3::x(),
            -self.cfg.insertion.approach_distance,
        )
    }

    pub(super) fn tip_in_jaw(&self) -> Isometry3<f64> {
        self.belief.needle_in_jaw * self.cfg.needle.tip_in_needle()
    }

    pub(super) fn insert(&mut self, stage: InsertStage) -> Result<(), FailureCause> {
        match stage {
            InsertStage::Approach => {
                self.ins.path.clear();
                self.ins
                    .path
                    .extend_from_slice(&self.book.plans[self.book.throw].tip_path);
                self.ins.progress = 0;
                self.ins.check_due = false;
                self.ins.inserted.clear();
                self.ins.servo_iter = 0;
                self.ins.far_estimates = 0;
                // to a stand-off behind the pre-entry pose: where a long move lands off by the
                // grasp's and the arms' errors is still out of the tissue; the servo closes in
                let standoff = offset_along(
                    &self.pre_entry(),
                    &Vector3::x(),
                    -self.cfg.insertion.approach_standoff,
                );
                let tip_in_jaw_inv = self.tip_in_jaw().inverse();
                let goal = standoff * tip_in_jaw_inv;
                // the approach and the insertion with the roll's stops in view: where the short
                // way round would wind the roll into one, the jaw turns the long way first
                let path: Vec<Isometry3<f64>> =
                    self.ins.path.iter().map(|x| x * tip_in_jaw_inv).collect();
                let spun =
                    self.queue_move_in_roll(Role::Right, &[goal], &path, self.cfg.speeds.free)?;
                let reason = if spun {
                    "approaching the pre-entry pose, the tool first turned the long way round \
                     about its shaft (the short way winds its roll into a stop)"
                } else {
                    "approaching the pre-entry pose"
                };
                self.transition(Phase::Insert(InsertStage::Servo), reason.into());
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
                if let Some(r) = self.report.throws.get_mut(self.book.throw) {
                    r.perceived_tip_path.push(pos(&est.tip_in_world));
                    r.servo_residuals.push([dp, dr]);
                }
                self.fuse(&est, Role::Right)?;
                let ic = self.cfg.insertion;
                let tip_in_jaw_inv = self.tip_in_jaw().inverse();
                if (dp > ic.servo_tolerance || dr > ic.servo_rotation_tolerance)
                    && self.ins.servo_iter < ic.servo_iterations
                {
                    self.ins.servo_iter += 1;
                    self.queue_move(Role::Right, &[pre * tip_in_jaw_inv], self.cfg.speeds.free);
                    self.transition(
                        Phase::Insert(InsertStage::Servo),
                        format!(
                            "tip {:.2} mm / {:.1}° off the pre-entry pose: correcting ({} of {})",
                            dp * 1e3,
                            dr.to_degrees(),
                            self.ins.servo_iter,
                            ic.servo_iterations
                        ),
                    );
                    return Ok(());
                }
                let x0 = self.ins.path[0];
                let goals = [pre * tip_in_jaw_inv, x0 * tip_in_jaw_inv];
                let in_base = goals.map(|g| self.goal_in_base(Role::Right, &g));
                self.ins.approach_goals.clear();
                self.ins.approach_goals.extend_from_slice(&in_base);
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
                let last = self.ins.path.len() - 1;
                if self.ins.check_due {
                    if self.wait_for_fresh_frame(0) {
                        return Ok(());
                    }
                    self.ins.check_due = false;
                    self.rolling_check(last)?;
                }
                if self.ins.progress >= last {
                    self.transition(
                        Phase::Insert(InsertStage::Exit),
                        "trajectory executed".into(),
                    );
                    return Ok(());
                }
                let end = (self.ins.progress + self.cfg.insertion.horizon).min(last);
                let tip_in_jaw_inv = self.tip_in_jaw().inverse();
                let goals: Vec<Isometry3<f64>> = self.ins.path[self.ins.progress + 1..=end]
                    .iter()
                    .map(|x| x * tip_in_jaw_inv)
                    .collect();
                for g in &goals {
                    let b = self.goal_in_base(Role::Right, g);
                    self.ins.inserted.push(b);
                }
                self.queue_move(Role::Right, &goals, self.cfg.speeds.tissue);
                self.ins.progress = end;
                self.ins.check_due = true;
                Ok(())
            }
            InsertStage::Exit => {
                let Some(est) = self.perceive()? else {
                    return Ok(());
                };
                let planned = self.ins.path[self.ins.path.len() - 1];
                let error =
                    (est.tip_in_world.translation.vector - planned.translation.vector).norm();
                if let Some(r) = self.report.throws.get_mut(self.book.throw) {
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
    pub(super) fn rolling_check(&mut self, last: usize) -> Result<(), FailureCause> {
        let time = secs(self.rig.clock.now().saturating_sub(self.book.started_at));
        let est = match self.perceive_once()? {
            Ok(e) => e,
            Err(reason) => {
                // in tissue the needle is partly hidden: carry on open loop
                if let Some(r) = self.report.throws.get_mut(self.book.throw) {
                    r.replans.push(ReplanRecord {
                        time,
                        index: self.ins.progress,
                        deviation: f64::NAN,
                        replanned: false,
                        planner_error: Some(format!("no estimate: {reason}")),
                    });
                }
                return Ok(());
            }
        };
        let planned = self.ins.path[self.ins.progress];
        let deviation = (est.tip_in_world.translation.vector - planned.translation.vector).norm();
        if let Some(r) = self.report.throws.get_mut(self.book.throw) {
            r.perceived_tip_path.push(pos(&est.tip_in_world));
        }
        if deviation > self.cfg.insertion.abort_deviation {
            // The needle is held and driven along the path: it cannot leave it by this much
            // between two checks unless the grasp gave way. One such estimate is taken for a
            // wrong one (the tracker matched a partly hidden needle to the wrong arc or end) and
            // refused; a second in a row is believed.
            self.ins.far_estimates += 1;
            if self.ins.far_estimates >= 2 {
                return Err(FailureCause::TrackingDeviation {
                    deviation,
                    index: self.ins.progress,
                });
            }
            self.report.estimates_rejected += 1;
            if let Some(r) = self.report.throws.get_mut(self.book.throw) {
                r.replans.push(ReplanRecord {
                    time,
                    index: self.ins.progress,
                    deviation,
                    replanned: false,
                    planner_error: Some(format!(
                        "estimate refused: {:.1} mm off the path, beyond the {:.1} mm abort \
                         deviation (carrying on open loop)",
                        deviation * 1e3,
                        self.cfg.insertion.abort_deviation * 1e3
                    )),
                });
            }
            return Ok(());
        }
        self.ins.far_estimates = 0;
        let mut record = ReplanRecord {
            time,
            index: self.ins.progress,
            deviation,
            replanned: false,
            planner_error: None,
        };
        // The estimate (noisier in tissue) updates the error belief, which corrects the arm's
        // next goals. The rest of the path is moved by `insertion.reanchor` of the tip's
        // deviation: all of it keeps the needle turning about its own (moved) centre, so the
        // deviation is carried to the exit; none steers it back onto the plan (a little
        // sideways cut, and the planned exit). Only a tip that left the plan by more than the
        // threshold (a slip) is re-planned.
        let noise = self.cfg.belief.in_tissue_noise;
        let refused = self.report.estimates_rejected;
        self.fuse_with(&est, Role::Right, noise, Outlier::Reject)?;
        if self.report.estimates_rejected > refused {
            // Far off the belief: the needle, held by the jaw and by the tissue around it,
            // cannot have gone there; the estimate of the partly hidden needle is refused and the
            // path kept (re-anchoring on it would drive the needle sideways through the tissue).
            record.planner_error = Some(format!(
                "estimate refused by the belief's gate ({:.1} mm off the path): path kept",
                deviation * 1e3
            ));
            if let Some(r) = self.report.throws.get_mut(self.book.throw) {
                r.replans.push(record);
            }
            return Ok(());
        }
        let believed = self.held_tip_in_world(Role::Right)?;
        let full = believed * self.ins.path[self.ins.progress].inverse();
        let share = self.cfg.insertion.reanchor;
        let anchor = if share >= 1.0 {
            full
        } else {
            Isometry3::identity().lerp_slerp(&full, share.max(0.0))
        };
        for x in self.ins.path[self.ins.progress..].iter_mut() {
            *x = anchor * *x;
            x.rotation.renormalize();
        }
        if deviation > self.cfg.insertion.replan_threshold && self.ins.progress < last {
            let plan = &self.book.plans[self.book.throw];
            match self
                .planner
                .replan(plan, &self.ins.path, self.ins.progress, &believed)
            {
                Ok(rest) if rest.len() >= 2 => {
                    self.ins.path.truncate(self.ins.progress + 1);
                    // the believed pose replaces the planned one at `progress`
                    self.ins.path[self.ins.progress] = rest[0];
                    self.ins.path.extend_from_slice(&rest[1..]);
                    record.replanned = true;
                }
                Ok(_) => record.planner_error = Some("empty re-plan".into()),
                Err(e) => record.planner_error = Some(e.to_string()),
            }
        }
        if let Some(r) = self.report.throws.get_mut(self.book.throw) {
            r.replans.push(record);
        }
        Ok(())
    }
}
