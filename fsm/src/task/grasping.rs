//! The grasp mechanics the stages share (S0 calibration, S3 grasp, S5 hand-off): approach,
//! close, read the jaw, re-grasp while the other arm holds, and the SNAP rest poses.

use super::phase::{AfterGrasp, Phase};
use super::recover::arm_cause;
use super::state::AlongArcShift;
use super::{SutureTask, GRASP_MARGIN_RAD};
use crate::geometry::{offset_along, rotate_about_centre};
use crate::motion::Segment;
use crate::perception::NeedlePerception;
use crate::planning::ThrowPlanner;
use crate::report::{FailureCause, Role};
use mts_hal::{Arm, Gripper, HalError, JawContact, NeedleFace, StereoCamera};
use nalgebra::{Isometry3, Vector3};

/// Whether a jaw angle (rad, commanded or measured) is on the closed side of the mid-way
/// between the open and the closed command.
pub(super) fn is_closed(angle: f64) -> bool {
    angle < 0.5 * (mts_hal::gripper::JAW_OPEN_RAD + mts_hal::gripper::JAW_CLOSED_RAD)
}

impl<A, S, P, N> SutureTask<A, S, P, N>
where
    A: Arm + Gripper,
    S: StereoCamera,
    P: ThrowPlanner,
    N: NeedlePerception,
{
    /// Queues `role`'s approach to grasp the needle seen at `needle_in_world` at arc parameter
    /// `s`: jaw open, to the stand-off and on to the rest pose of the reachable face
    /// ([`Self::grasp_rest_for`]), moved by `along` on the jaw's axis (the grasp search);
    /// remembers the needle pose for [`Self::closed_grasp`].
    pub(super) fn approach_grasp(
        &mut self,
        role: Role,
        s: f64,
        needle_in_world: &Isometry3<f64>,
        along: f64,
    ) -> Result<(), FailureCause> {
        let rest = self.grasp_rest_for(role, s, needle_in_world)?;
        self.belief.grasp_needle = *needle_in_world;
        let goal = offset_along(&(needle_in_world * rest.inverse()), &Vector3::z(), along);
        let h = self.cfg.handling;
        let pre = offset_along(&goal, &Vector3::z(), -h.approach_distance);
        let tare = (h.jaw_sensing && h.jaw_zero_reference && h.jaw_tare)
            .then(|| offset_along(&goal, &Vector3::z(), -2.0 * h.approach_distance));
        // the approach, and the pull that follows a grasp at N_T, with the roll's stops in
        // view: the empty jaw turns the long way round first where the short way winds into one
        let mut ahead: Vec<Isometry3<f64>> = tare.into_iter().chain([pre, goal]).collect();
        if role == Role::Left && matches!(self.book.phase, Phase::Grasp(_, AfterGrasp::Pull)) {
            let arc = self.cfg.needle.arc_angle;
            ahead.extend((1..=8).map(|k| {
                rotate_about_centre(needle_in_world, arc * k as f64 / 8.0) * rest.inverse()
            }));
        }
        let spin = self.roll_spin(role, &ahead)?;
        if !spin.is_empty() {
            self.queue_move(role, &spin, self.cfg.speeds.free);
        }
        if let Some(tare) = tare {
            // the jaw's reference renewed close to the grasp (`handling.jaw_tare`)
            self.queue_move(role, &[tare], self.cfg.speeds.free);
            self.rig.lanes[role.index()].push(Segment::Tare {
                angle: mts_hal::gripper::JAW_CLOSED_RAD,
            });
        }
        self.queue_jaw(role, mts_hal::gripper::JAW_OPEN_RAD);
        self.queue_move(role, &[pre, goal], self.cfg.speeds.free);
        Ok(())
    }

    /// `role`'s jaw closed on the needle approached by [`Self::approach_grasp`] at `s`: its
    /// nominal grasp is the SNAP rest pose of the face it closed on, or, for a flat jaw, where
    /// the needle was in the jaw; the grasp belief restarts ([`Self::set_grasp`]).
    pub(super) fn closed_grasp(&mut self, role: Role, s: f64) -> Result<(), FailureCause> {
        let jaw = self.jaw_in_world(role)?;
        let in_jaw = jaw.inverse() * self.belief.grasp_needle;
        let nominal = if self.cfg.snap.is_some() {
            self.grasp_rest(s, NeedleFace::of(&in_jaw))?
        } else {
            in_jaw
        };
        self.set_grasp(role, nominal);
        Ok(())
    }

    /// Reads `role`'s jaw after it closed on the needle at the planned `s` (before the other
    /// jaw lets go): `Some(cause)` if the jaws met (missed) or, with SNAP, stopped on the wire
    /// outside the groove (unseated; near an end of the graspable range the arm's believed
    /// error then moves along the needle, see the body). `None` for a good grasp, or with
    /// `handling.jaw_sensing` off.
    pub(super) fn jaw_check(
        &mut self,
        role: Role,
        s: f64,
    ) -> Result<Option<FailureCause>, FailureCause> {
        if !self.cfg.handling.jaw_sensing {
            return Ok(None);
        }
        let i = role.index();
        let (contact, angle) = self.jaw_reading(role)?;
        Ok(match contact {
            JawContact::Seated => {
                self.cal.retry_search[i] = 0;
                if let AlongArcShift::Applied(_) = self.belief.along_arc[i] {
                    self.belief.along_arc[i] = AlongArcShift::Settled;
                }
                None
            }
            JawContact::Empty => {
                if role == Role::Left && !self.cal.left_calibrated {
                    self.cal.grasp_search += 1;
                }
                Some(FailureCause::JawEmpty {
                    role,
                    jaw_angle: angle,
                })
            }
            JawContact::Pinched => {
                // aimed near an end of the graspable range, the grasp landed past it by the
                // arm's error along the needle, which the camera cannot see (it moves the
                // jaw, not the needle) and which stays: at least the distance to that end.
                // The arm's jaw-frame error takes that much plus `unseated_shift` along the
                // needle's tangent, so that its next grasps land where aimed, in position
                // and in orientation (elsewhere the needle was pinched tilted: retry as is).
                // Tried once per arm: if the next grasp is pinched too the needle was tilted,
                // not overshot, and the shift is taken back.
                let (lo, hi) = self.grips.graspable;
                let step = self.cfg.handling.unseated_shift;
                let (to_lo, to_hi) = (s - lo, hi - s);
                if let AlongArcShift::Applied(shift) = self.belief.along_arc[i] {
                    self.belief.errors[i].shift_kinematic(&-shift, 0.0);
                    self.belief.along_arc[i] = AlongArcShift::Settled;
                } else if self.belief.along_arc[i] == AlongArcShift::Untried
                    && to_hi.min(to_lo) < 2.0 * GRASP_MARGIN_RAD
                {
                    let ds = if to_hi < to_lo {
                        to_hi + step
                    } else {
                        -(to_lo + step)
                    };
                    let jaw = self.jaw_in_world(role)?;
                    let face = NeedleFace::of(&(jaw.inverse() * self.belief.grasp_needle));
                    let nominal = self.grasp_rest(s, face)?;
                    let n = &self.cfg.needle;
                    let h = 1e-3;
                    let per_rad = (n.point_at(s + h) - n.point_at(s - h)) / (2.0 * h);
                    let shift = nominal.rotation * per_rad * ds;
                    let sigma = step * per_rad.norm();
                    self.belief.errors[i].shift_kinematic(&shift, sigma);
                    self.belief.along_arc[i] = AlongArcShift::Applied(shift);
                }
                Some(FailureCause::GraspUnseated {
                    role,
                    jaw_angle: angle,
                    s,
                })
            }
        })
    }

    /// What `role`'s jaw holds by its measured angle less the jaw's zero reference
    /// ([`Self::jaw_zero`]; none taken: the reading as it is), and the measured angle (rad).
    pub(super) fn jaw_reading(&mut self, role: Role) -> Result<(JawContact, f64), FailureCause> {
        self.renew_jaw_zero(role);
        let (_, raw) = self.raw_jaw_reading(role)?;
        let zero = self.jaws.offset[role.index()].unwrap_or(0.0);
        let geometry = self.cfg.snap.unwrap_or_default();
        let wire = self.cfg.needle.wire_diameter;
        Ok((
            geometry.jaw_contact(wire, self.cfg.snap.is_some(), raw - zero),
            raw,
        ))
    }

    /// Whether `role`'s jaw holds the needle by what the arm reports: commanded closed and
    /// stopped on the wire in the groove. `None` with `handling.jaw_sensing` off (the task then
    /// goes by its belief).
    pub(super) fn jaw_holds(&mut self, role: Role) -> Result<Option<bool>, FailureCause> {
        if !self.cfg.handling.jaw_sensing {
            return Ok(None);
        }
        let commanded = self.rig.arms[role.index()]
            .jaw_setpoint_js()
            .map_err(|e| arm_cause(role, HalError::from_error(&e)))?
            .position
            .first()
            .copied()
            .unwrap_or(f64::NAN);
        let closed = is_closed(commanded);
        Ok(Some(
            closed && self.jaw_reading(role)?.0 == JawContact::Seated,
        ))
    }

    /// Takes the reading of `role`'s last tare (`handling.jaw_tare`: the jaw closed on nothing
    /// on its approach) as its zero reference, unless it lies outside `handling.jaw_zero_limit`.
    fn renew_jaw_zero(&mut self, role: Role) {
        let i = role.index();
        let Some(tare) = self.rig.lanes[i].take_tare() else {
            return;
        };
        // the tare pose is twice the approach distance short of the grasp, the needle ahead of
        // the jaw's tips: what the jaw closed on is nothing. The coupling's error moves an empty
        // jaw's reading by degrees between poses (up to 8° seen between the hand-offs of one
        // task on the report profile), so it is not compared with the last reference.
        if tare.abs() <= self.cfg.handling.jaw_zero_limit {
            self.jaws.offset[i] = Some(tare);
        }
    }

    /// `role`'s jaw reading as the arm reports it: its effort (N·m) and angle (rad).
    pub(super) fn raw_jaw_reading(&mut self, role: Role) -> Result<(f64, f64), FailureCause> {
        let js = self.rig.arms[role.index()]
            .jaw_measured_js()
            .map_err(|e| arm_cause(role, HalError::from_error(&e)))?;
        let angle = js.position.first().copied().unwrap_or(f64::NAN);
        let effort = js.effort.first().copied().unwrap_or(f64::NAN);
        Ok((effort, angle))
    }

    /// A grasp the jaw check refused, while the other arm still holds the needle: logged as a
    /// failure of the current step, then `role` opens, backs off and the task goes `back_to`
    /// the approach. It counts as an attempt of the step's recovery class (`recovery.grasp` or
    /// `recovery.handoff`); past the limit the cause fails the throw.
    pub(super) fn regrasp(
        &mut self,
        role: Role,
        cause: FailureCause,
        back_to: Phase,
    ) -> Result<(), FailureCause> {
        let mode = self.book.phase.failure_mode();
        let (count, limit) = self.count_attempt(mode);
        if count > limit && self.cal.calibrating && role == Role::Left {
            // the calibration is optional: give it up (the right arm still holds the needle)
            // and let the left arm grasp at N_T uncalibrated, searching as without calibration
            let step = self.book.phase.step_name().to_string();
            self.record_failure(step, mode, &cause, count, false);
            self.queue_jaw(role, mts_hal::gripper::JAW_OPEN_RAD);
            self.queue_retreat(role)?;
            self.cal.calibrating = false;
            self.cal.grasp_search = 0;
            return self.begin_throw(format!(
                "calibration given up ({cause:?}); the left arm grasps at N_T uncalibrated"
            ));
        }
        if count > limit {
            return Err(cause);
        }
        self.cal.retry_search[role.index()] += 1;
        let step = self.book.phase.step_name().to_string();
        self.record_failure(step, mode, &cause, count, true);
        self.queue_jaw(role, mts_hal::gripper::JAW_OPEN_RAD);
        self.queue_retreat(role)?;
        self.transition(
            back_to,
            format!(
                "jaw check refused the grasp ({cause:?}); re-grasping ({count} of {limit}) while \
                 the other arm holds"
            ),
        );
        Ok(())
    }

    /// The SNAP rest pose (needle in jaw) at arc parameter `s` showing `face` to the jaw tips.
    pub(super) fn grasp_rest(
        &self,
        s: f64,
        face: NeedleFace,
    ) -> Result<Isometry3<f64>, FailureCause> {
        self.grips
            .snap
            .needle_in_jaw_facing(&self.cfg.needle, s, face)
            .map_err(|e| FailureCause::Geometry {
                reason: e.to_string(),
            })
    }

    /// Offset along the left jaw's axis of the `grasp_search`-th grasp attempt before the left
    /// arm is calibrated: 0, +d, −d, +2d, −2d, … (`d` = `handling.grasp_search_step`). Only
    /// along the jaw: an offset across it would change where the needle crosses the groove and
    /// be mistaken for arm error at the first hold.
    pub(super) fn search_offset(&self) -> f64 {
        search_step(self.cal.grasp_search, self.cfg.handling.grasp_search_step)
    }

    /// Offset along `role`'s jaw axis of its next grasp after refused ones while the other arm
    /// holds ([`Calibration::retry_search`](super::state::Calibration)): the same sequence as
    /// [`Self::search_offset`] with half its step (the needle was seen where it is; the jaw
    /// closed a little off it).
    pub(super) fn retry_offset(&self, role: Role) -> f64 {
        search_step(
            self.cal.retry_search[role.index()],
            0.5 * self.cfg.handling.grasp_search_step,
        )
    }

    /// The rest pose with which `role` grasps the needle at `needle_in_world` at arc parameter
    /// `s`. The right arm takes the face its next insertion needs ([`Self::insertion_face`]);
    /// otherwise, of the two faces ([`NeedleFace`]), the one whose jaw direction (`z`) lies
    /// nearest the arm's shaft ([`Self::jaw_to_shaft`]), so that the wrist can reach it; the arm
    /// across a hand-off grasps the other face.
    pub(super) fn grasp_rest_for(
        &self,
        role: Role,
        s: f64,
        needle_in_world: &Isometry3<f64>,
    ) -> Result<Isometry3<f64>, FailureCause> {
        if role == Role::Right {
            if let Some(face) = self.insertion_face(s) {
                return self.grasp_rest(s, face);
            }
        }
        let mut best: Option<(f64, Isometry3<f64>)> = None;
        for face in [NeedleFace::Front, NeedleFace::Back] {
            let rest = self.grasp_rest(s, face)?;
            let angle = self.jaw_to_shaft(role, &(needle_in_world * rest.inverse()));
            if best.as_ref().is_none_or(|(b, _)| angle < *b) {
                best = Some((angle, rest));
            }
        }
        match best {
            Some((_, rest)) => Ok(rest),
            None => self.grasp_rest(s, NeedleFace::Front),
        }
    }
}

/// The `k`-th offset of a search along a line: 0, +d, −d, +2d, −2d, … (`d` = `step`).
fn search_step(k: usize, step: f64) -> f64 {
    let ring = k.div_ceil(2) as f64;
    let sign = if k % 2 == 1 { 1.0 } else { -1.0 };
    sign * ring * step
}
