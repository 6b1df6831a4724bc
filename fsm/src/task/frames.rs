//! Frames and beliefs: where each arm's jaw and the needle it holds are believed to be (the
//! arm's corrected kinematics) and the goals sent to the arms' motion lanes.

use super::recover::arm_cause;
use super::SutureTask;
use crate::geometry::{offset_along, unwinding_waypoints};
use crate::motion::Segment;
use crate::perception::NeedlePerception;
use crate::planning::ThrowPlanner;
use crate::report::{FailureCause, Role};
use mts_hal::{Arm, Gripper, HalError, StereoCamera};
use nalgebra::{Isometry3, Vector3};

impl<A, S, P, N> SutureTask<A, S, P, N>
where
    A: Arm + Gripper,
    S: StereoCamera,
    P: ThrowPlanner,
    N: NeedlePerception,
{
    /// `role`'s jaw as the arm reports it, world frame: registered base × reported tip × jaw in
    /// tip, uncorrected by the error belief.
    pub(super) fn raw_jaw_in_world(&mut self, role: Role) -> Result<Isometry3<f64>, FailureCause> {
        let i = role.index();
        let m = self.rig.arms[i]
            .measured_cp()
            .map_err(|e| arm_cause(role, HalError::from_error(&e)))?;
        Ok(self.rig.base_in_world[i] * m.tip_in_base * self.cfg.jaw_in_tip)
    }

    /// `role`'s jaw where the machine believes it is: the raw jaw corrected by the arm's error
    /// belief, world frame.
    pub(super) fn jaw_in_world(&mut self, role: Role) -> Result<Isometry3<f64>, FailureCause> {
        let raw = self.raw_jaw_in_world(role)?;
        Ok(self.belief.errors[role.index()].jaw(&raw))
    }

    pub(super) fn goal_in_base(&self, role: Role, jaw_in_world: &Isometry3<f64>) -> Isometry3<f64> {
        let i = role.index();
        let mut g = self.rig.base_in_world[i].inverse()
            * self.belief.errors[i].raw_for(jaw_in_world)
            * self.cfg.jaw_in_tip.inverse();
        // long products drift off the unit sphere; the safety guards insist on unit rotations
        g.rotation.renormalize();
        g
    }

    pub(super) fn queue_move(
        &mut self,
        role: Role,
        jaw_goals_in_world: &[Isometry3<f64>],
        speed: f64,
    ) {
        let waypoints = jaw_goals_in_world
            .iter()
            .map(|g| self.goal_in_base(role, g))
            .collect();
        self.rig.lanes[role.index()].push(Segment::Move { waypoints, speed });
    }

    pub(super) fn queue_jaw(&mut self, role: Role, angle: f64) {
        self.rig.lanes[role.index()].push(Segment::Jaw { angle });
    }

    pub(super) fn queue_retreat(&mut self, role: Role) -> Result<(), FailureCause> {
        // nothing to unwind: the move to the retreat alone
        self.queue_retreat_unwinding(role, &[])
    }

    /// Queues `role`'s retreat, then turns its jaw back, in place at the retreat, through the
    /// orientations of `history` (tool-tip goals in the arm's base, oldest first) in reverse:
    /// the wrist unwinds what that motion wound. An insertion turns the needle, and with it the
    /// tool's roll, by most of a turn; the way to the next grasp of the needle would otherwise
    /// take the short way round and wind the roll on by the rest of the turn, every throw, into
    /// its limit (±260° on the PSM), where the only way on is a full turn back.
    pub(super) fn queue_retreat_unwinding(
        &mut self,
        role: Role,
        history: &[Isometry3<f64>],
    ) -> Result<(), FailureCause> {
        /// Turn between two kept way-points (the history's own steps are smaller): far under
        /// half a turn, so each leg's shortest way round is the way the history went.
        const STEP_RAD: f64 = 0.2;
        let jaw = self.jaw_in_world(role)?;
        let back = offset_along(&jaw, &Vector3::z(), -self.cfg.handling.retreat_distance);
        // An arm whose roll the task can read unwinds by the roll alone, about its shaft (drawn
        // back clear first): its wrist keeps the bend it has. Turned through the history's own
        // orientations at the retreat instead, the jaw sits a few degrees further off the shaft
        // than it was there, which at a bent wrist is past the stop (seed 7238, throw 6).
        let in_world: Vec<Isometry3<f64>> = history
            .iter()
            .map(|g| self.rig.base_in_world[role.index()] * g * self.cfg.jaw_in_tip)
            .collect();
        if let Some(wound) = self.roll_along(role, &in_world)? {
            let mut waypoints = vec![back];
            waypoints.extend(self.spin_about_shaft(role, &back, -wound));
            self.queue_move(role, &waypoints, self.cfg.speeds.free);
            return Ok(());
        }
        let at = self.goal_in_base(role, &back);
        let waypoints = unwinding_waypoints(&at, history, STEP_RAD);
        self.rig.lanes[role.index()].push(Segment::Move {
            waypoints,
            speed: self.cfg.speeds.free,
        });
        Ok(())
    }

    pub(super) fn believed_needle(&mut self, role: Role) -> Result<Isometry3<f64>, FailureCause> {
        Ok(self.jaw_in_world(role)? * self.belief.needle_in_jaw)
    }

    pub(super) fn held_tip_in_world(&mut self, role: Role) -> Result<Isometry3<f64>, FailureCause> {
        Ok(self.believed_needle(role)? * self.cfg.needle.tip_in_needle())
    }

    pub(super) fn predicted_needle(&mut self) -> Isometry3<f64> {
        match self.belief.holder {
            Some(role) => match self.believed_needle(role) {
                Ok(n) => n,
                Err(_) => self
                    .seen
                    .last_estimate
                    .as_ref()
                    .map(|e| e.needle_in_world)
                    .unwrap_or_else(Isometry3::identity),
            },
            None => self
                .seen
                .last_estimate
                .as_ref()
                .map(|e| e.needle_in_world)
                .unwrap_or_else(Isometry3::identity),
        }
    }

    /// A new grasp by `role` with the nominal needle-in-jaw pose `nominal` (the SNAP rest pose,
    /// or where the needle was in the closing jaw without SNAP): the grasp belief restarts from
    /// its prior (see [`crate::belief`]).
    pub(super) fn set_grasp(&mut self, role: Role, nominal: Isometry3<f64>) {
        let snap = self.cfg.snap.is_some();
        self.belief.errors[role.index()].regrasp(&self.cfg.belief, snap, &nominal);
        self.belief.grasp_nominal = nominal;
        self.belief.needle_in_jaw = nominal;
        self.belief.holder = Some(role);
        self.seen.regrasped = true;
    }
}
