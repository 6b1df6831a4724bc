//! Frames and beliefs: where each arm's jaw and the needle it holds are believed to be (the
//! arm's corrected kinematics), the goals sent to the arms' motion lanes, and the wrist's reach.

use super::recover::arm_cause;
use super::{SutureTask, MAX_JAW_TO_SHAFT_RAD};
use crate::geometry::{align_with_image_plane, interpolate, offset_along, unwinding_waypoints};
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

    /// The angle between `jaw_in_world`'s jaw direction (`z`) and `role`'s shaft direction (from
    /// its remote centre of motion, the base origin, to the jaw), rad.
    pub(super) fn jaw_to_shaft(&self, role: Role, jaw_in_world: &Isometry3<f64>) -> f64 {
        let i = role.index();
        let rcm = (self.belief.errors[i].world * self.rig.base_in_world[i])
            .translation
            .vector;
        let shaft = (jaw_in_world.translation.vector - rcm)
            .try_normalize(1e-9)
            .unwrap_or_else(Vector3::z);
        (jaw_in_world.rotation * Vector3::z()).angle(&shaft)
    }

    /// The needle pose to hold, turned from `needle` towards the image plane
    /// ([`align_with_image_plane`]) as far as the wrists allow: the holder's jaw, and the jaw of
    /// `grasper` grasping at arc parameter `s` if given, must stay within
    /// [`MAX_JAW_TO_SHAFT_RAD`] of their shafts. Tries the full turn first, then shorter ones.
    pub(super) fn reachable_alignment(
        &self,
        needle: &Isometry3<f64>,
        holder: Role,
        grasper: Option<(Role, f64)>,
    ) -> Isometry3<f64> {
        let full = align_with_image_plane(needle, &Vector3::z());
        for k in (0..=10).rev() {
            let candidate = interpolate(needle, &full, k as f64 / 10.0);
            let holder_ok = self
                .jaw_to_shaft(holder, &(candidate * self.belief.needle_in_jaw.inverse()))
                <= MAX_JAW_TO_SHAFT_RAD;
            let grasper_ok = grasper.is_none_or(|(role, s)| {
                self.grasp_rest_for(role, s, &candidate)
                    .map(|rest| {
                        self.jaw_to_shaft(role, &(candidate * rest.inverse()))
                            <= MAX_JAW_TO_SHAFT_RAD
                    })
                    .unwrap_or(false)
            });
            if holder_ok && grasper_ok {
                return candidate;
            }
        }
        *needle
    }
}
