//! The wrists' reach: a PSM turns its jaw only so far from its shaft (the dVRK's wrist pitches
//! and yaws ±80°), so every needle pose the task asks an arm to hold or grasp is chosen with the
//! arm's shaft in view: the needle orientation shown to the camera (S0, S1, S5) and the face of
//! the needle the right arm takes for its next insertion.
//!
//! The instrument roll has stops too (±260° on the PSM), and a motion takes the short way round:
//! before the right arm's approach and insertion, [`SutureTask::roll_spin`] predicts the roll
//! along them and, where the short way would wind it into a stop, turns the jaw the long way
//! round about its shaft first, drawn back clear of the tissue ([`crate::ReachConfig`]).
//!
//! The shaft is modelled from what a lab knows without the arm's kinematics: it runs from the
//! arm's remote centre of motion (the origin of its registered base) to the wrist, taken at the
//! tool tip (`jaw · jaw_in_tip⁻¹`).

use super::phase::Phase;
use super::recover::arm_cause;
use super::{SutureTask, MAX_JAW_TO_SHAFT_RAD};
use crate::geometry::{interpolate_jaw, jaw_turn_length, rotate_about_centre};
use crate::perception::NeedlePerception;
use crate::planning::{ThrowPlan, ThrowPlanner};
use crate::report::{FailureCause, Role};
use mts_hal::{Arm, Gripper, HalError, NeedleFace, StereoCamera};
use nalgebra::{Isometry3, Translation3, Unit, UnitQuaternion, Vector3};

/// Needle normals tried by [`SutureTask::reachable_alignment`] besides the view axis and the
/// current normal: a Fibonacci lattice over the sphere (about 7° apart).
const ALIGNMENT_CANDIDATES: usize = 800;

/// Weight of the needle's turn (rad) against its normal's angle to the view axis (rad) when
/// choosing among reachable alignments: the nearest to face-on wins, and of two alike the one
/// that turns the needle less.
const TURN_WEIGHT: f64 = 0.25;

/// Largest wrist bend (jaw to shaft) a planned throw may ask of either arm, rad (70°): the PSM's
/// stop is 80°; the shaft model is a few degrees short at large bends and a retreat along the
/// jaw moves the shaft by a few more.
pub(super) const MAX_THROW_BEND_RAD: f64 = 70.0 * std::f64::consts::PI / 180.0;

/// Leans tried for a throw whose natural plane asks too much of a wrist, rad, in the order tried
/// (smallest first; at most 25°, where the bite keeps 90 % of its depth).
const LEANS_DEG: [f64; 10] = [
    5.0, -5.0, 10.0, -10.0, 15.0, -15.0, 20.0, -20.0, 25.0, -25.0,
];

/// Largest step of a path over which [`SutureTask::roll_change`] takes the turn about the shaft,
/// rad.
const ROLL_STEP_RAD: f64 = 0.1;

/// Turns about the shaft [`SutureTask::roll_spin`] tries, in eighths of a turn, smallest first.
const SPIN_TURNS: [f64; 16] = [
    1.0, -1.0, 2.0, -2.0, 3.0, -3.0, 4.0, -4.0, 5.0, -5.0, 6.0, -6.0, 7.0, -7.0, 8.0, -8.0,
];

/// Every how many poses of a throw's planned path [`SutureTask::insertion_face`] looks at the
/// wrist (and at the last one): the insertion turns the jaw about its own axis, so the bend
/// changes slowly along the path.
const PATH_STRIDE: usize = 4;

impl<A, S, P, N> SutureTask<A, S, P, N>
where
    A: Arm + Gripper,
    S: StereoCamera,
    P: ThrowPlanner,
    N: NeedlePerception,
{
    /// The angle between `jaw_in_world`'s jaw direction (`z`) and `role`'s shaft, rad: the
    /// shaft from the arm's remote centre of motion (its base origin, corrected by the
    /// registration belief) to the wrist at the tool tip. (Taken to the jaw instead, the line
    /// leans towards the bend by the jaw's length: 8° short at a 70° bend on the dVRK.)
    pub(super) fn jaw_to_shaft(&self, role: Role, jaw_in_world: &Isometry3<f64>) -> f64 {
        let shaft = shaft_direction(jaw_in_world, &self.rcm(role), &self.cfg.jaw_in_tip)
            .unwrap_or_else(Vector3::z);
        (jaw_in_world.rotation * Vector3::z()).angle(&shaft)
    }

    /// `role`'s remote centre of motion in the world: its registered base's origin, corrected
    /// by the registration belief.
    fn rcm(&self, role: Role) -> Vector3<f64> {
        let i = role.index();
        (self.belief.errors[i].world * self.rig.base_in_world[i])
            .translation
            .vector
    }

    /// The worst wrist bend (rad) of the right arm along `path` (tip poses, world) holding the
    /// needle at arc parameter `s` with `face`; `None` when the SNAP has no rest pose there.
    fn insertion_bend(&self, path: &[Isometry3<f64>], s: f64, face: NeedleFace) -> Option<f64> {
        let rest = self.grasp_rest(s, face).ok()?;
        let jaw_from_tip = (rest * self.cfg.needle.tip_in_needle()).inverse();
        let sampled = path.iter().step_by(PATH_STRIDE).chain(path.last());
        Some(
            sampled
                .map(|x| self.jaw_to_shaft(Role::Right, &(x * jaw_from_tip)))
                .fold(0.0, f64::max),
        )
    }

    /// The needle pose to hold, turned from `needle` about its centre of curvature so that its
    /// plane faces the camera (normal along the view axis, either sign) as nearly as the wrists
    /// allow: the holder's jaw, and the jaw of `grasper` grasping at arc parameter `s` if given
    /// (with the face [`Self::grasp_rest_for`] picks), within [`MAX_JAW_TO_SHAFT_RAD`] of their
    /// shafts. Among the reachable normals the one nearest the view axis wins, less
    /// [`TURN_WEIGHT`] of the turn; where none is reachable, the one that bends the wrists
    /// least.
    pub(super) fn reachable_alignment(
        &self,
        needle: &Isometry3<f64>,
        holder: Role,
        grasper: Option<(Role, f64)>,
    ) -> Isometry3<f64> {
        let view = Vector3::z();
        let n0 = needle.rotation * Vector3::z();
        let holder_in_needle = self.belief.needle_in_jaw.inverse();
        // the right arm's face is its next insertion's whatever the candidate: its rest pose
        // once, not the insertion's path per candidate
        let fixed_rest = grasper.and_then(|(role, s)| {
            (role == Role::Right)
                .then(|| self.insertion_face(s))
                .flatten()
                .and_then(|face| self.grasp_rest(s, face).ok())
        });
        let mut reachable: Option<(f64, Isometry3<f64>)> = None;
        let mut least_bent: Option<(f64, Isometry3<f64>)> = None;
        let candidates = [n0, view, -view]
            .into_iter()
            .chain((0..ALIGNMENT_CANDIDATES).map(|k| fibonacci_direction(k, ALIGNMENT_CANDIDATES)));
        for n in candidates {
            let candidate = turn_normal(needle, &n);
            let mut bend = self.jaw_to_shaft(holder, &(candidate * holder_in_needle));
            if let Some((role, s)) = grasper {
                let rest = match fixed_rest {
                    Some(rest) => Ok(rest),
                    None => self.grasp_rest_for(role, s, &candidate),
                };
                bend = bend.max(match rest {
                    Ok(rest) => self.jaw_to_shaft(role, &(candidate * rest.inverse())),
                    Err(_) => f64::INFINITY,
                });
            }
            if bend <= MAX_JAW_TO_SHAFT_RAD {
                let cost = n.dot(&view).abs().min(1.0).acos() + TURN_WEIGHT * n.angle(&n0);
                if reachable.as_ref().is_none_or(|(c, _)| cost < *c) {
                    reachable = Some((cost, candidate));
                }
            } else if least_bent.as_ref().is_none_or(|(b, _)| bend < *b) {
                least_bent = Some((bend, candidate));
            }
        }
        reachable
            .or(least_bent)
            .map(|(_, pose)| pose)
            .unwrap_or(*needle)
    }

    /// The face ([`NeedleFace`]) of the needle the right arm takes, grasping at arc parameter
    /// `s`, for its next insertion: of the two, the one whose jaw stays nearer its shaft along that throw's planned
    /// path (the insertion turns the jaw about its own axis, the needle's normal, so the face
    /// decides the wrist's bend all the way through). `None` when no throw lies ahead or the
    /// SNAP has no rest pose at `s`.
    pub(super) fn insertion_face(&self, s: f64) -> Option<NeedleFace> {
        // during a hand-off that ends a throw the next insertion is the next throw's; during the
        // calibration's hand-back, or any other grasp by the right arm, it is this throw's
        let next = if !self.cal.calibrating && matches!(self.book.phase, Phase::HandOff(_)) {
            self.book.throw + 1
        } else {
            self.book.throw
        };
        let path = &self.book.plans.get(next)?.tip_path;
        let front = self.insertion_bend(path, s, NeedleFace::Front)?;
        let back = self.insertion_bend(path, s, NeedleFace::Back)?;
        Some(if back < front {
            NeedleFace::Back
        } else {
            NeedleFace::Front
        })
    }

    /// The worst wrist bend (rad) a throw's plan asks for: of the right arm along the insertion
    /// (holding at `N_S` with the better face) and of the left along its grasp at `N_T` after it
    /// and the pull that follows (about the needle's centre, a whole arc), each with the better
    /// of its two faces.
    pub(super) fn throw_bend(&self, plan: &ThrowPlan) -> f64 {
        let tip_in_needle = self.cfg.needle.tip_in_needle();
        let faces = [NeedleFace::Front, NeedleFace::Back];
        let right = faces
            .iter()
            .filter_map(|&f| self.insertion_bend(&plan.tip_path, self.grips.suture_s, f))
            .fold(f64::INFINITY, f64::min);
        let Some(last) = plan.tip_path.last() else {
            return right;
        };
        let needle_out = last * tip_in_needle.inverse();
        let arc = self.cfg.needle.arc_angle;
        let left = faces
            .iter()
            .filter_map(|&f| {
                let rest_inv = self.grasp_rest(self.grips.tip_s, f).ok()?.inverse();
                Some(
                    (0..=8)
                        .map(|k| {
                            let needle = rotate_about_centre(&needle_out, arc * k as f64 / 8.0);
                            self.jaw_to_shaft(Role::Left, &(needle * rest_inv))
                        })
                        .fold(0.0, f64::max),
                )
            })
            .fold(f64::INFINITY, f64::min);
        right.max(left)
    }

    /// `plan`, leaned about its bite (the line through its entry and exit points) as little as
    /// takes the worst wrist bend it asks for ([`Self::throw_bend`]) within
    /// [`MAX_THROW_BEND_RAD`]: the natural arc turned about its own chord is the natural arc
    /// through the same entry and exit, a little shallower (cos of the lean) and leaning out of
    /// the plane square to the wound. Where no lean of [`LEANS_DEG`] does, the one that bends
    /// least (if it bends less than the plan). Returns the plan and its lean (rad, 0 if none).
    pub(super) fn lean_for_reach(&self, plan: &ThrowPlan) -> (ThrowPlan, f64) {
        let bend0 = self.throw_bend(plan);
        if bend0 <= MAX_THROW_BEND_RAD {
            return (plan.clone(), 0.0);
        }
        let entry = plan.entry.translation.vector;
        let Some(axis) = Unit::try_new(plan.exit.translation.vector - entry, 1e-9) else {
            return (plan.clone(), 0.0);
        };
        let lean = |deg: f64| {
            let turn = UnitQuaternion::from_axis_angle(&axis, deg.to_radians());
            let about = Translation3::from(entry) * turn * Translation3::from(-entry);
            let mut p = plan.clone();
            for x in std::iter::once(&mut p.entry)
                .chain(std::iter::once(&mut p.exit))
                .chain(p.tip_path.iter_mut())
            {
                *x = about * *x;
                x.rotation.renormalize();
            }
            p
        };
        let mut best: (f64, f64) = (bend0, 0.0);
        for deg in LEANS_DEG {
            let bend = self.throw_bend(&lean(deg));
            if bend <= MAX_THROW_BEND_RAD {
                return (lean(deg), deg.to_radians());
            }
            if bend < best.0 {
                best = (bend, deg);
            }
        }
        if best.1 == 0.0 {
            (plan.clone(), 0.0)
        } else {
            (lean(best.1), best.1.to_radians())
        }
    }

    /// `role`'s roll joint now and its limits (rad), by [`crate::ReachConfig::roll_joint`]'s
    /// name; `None` when the arm has no joint of that name.
    fn roll_joint(&mut self, role: Role) -> Result<Option<(f64, f64, f64)>, FailureCause> {
        let Some(name) = self.cfg.reach.roll_joint.as_deref() else {
            return Ok(None);
        };
        let arm = &mut self.rig.arms[role.index()];
        let Some((k, info)) = arm
            .configuration_js()
            .iter()
            .enumerate()
            .find(|(_, j)| j.name == name)
            .map(|(k, j)| (k, (j.lower, j.upper)))
        else {
            return Ok(None);
        };
        let js = arm
            .measured_js()
            .map_err(|e| arm_cause(role, HalError::from_error(&e)))?;
        Ok(js.position.get(k).map(|&q| (q, info.0, info.1)))
    }

    /// The roll's change, rad, when `role`'s jaw moves from `from` to `to` (world) as the motion
    /// lanes move it ([`crate::geometry::interpolate_jaw`]), summed over steps of at most
    /// [`ROLL_STEP_RAD`] (so that it winds as the path does).
    ///
    /// The roll is read from the jaw's hinge axis (`x`, the wrist's last axis): a pitch–yaw
    /// wrist keeps that axis square to the pitch axis, which the roll turns about the shaft, so
    /// the hinge axis's direction across the shaft turns with the roll, exactly, whatever the
    /// wrist's bend (a turn of the jaw about its own axis at a 60° bend takes twice its angle of
    /// roll, where the turn's twist about the shaft would say half). Between steps the shaft's
    /// own turn is taken out by the smallest rotation between the two shafts.
    fn roll_change(&self, role: Role, from: &Isometry3<f64>, to: &Isometry3<f64>) -> f64 {
        let rcm = self.rcm(role);
        let jaw_in_tip = self.cfg.jaw_in_tip;
        let steps = (jaw_turn_length(&from.rotation, &to.rotation) / ROLL_STEP_RAD)
            .ceil()
            .max(1.0) as usize;
        let mut total = 0.0;
        let mut prev = *from;
        for k in 1..=steps {
            let next = interpolate_jaw(from, to, k as f64 / steps as f64);
            total += hinge_roll_step(&prev, &next, &rcm, &jaw_in_tip);
            prev = next;
        }
        self.cfg.reach.roll_sign * total
    }

    /// The roll's lowest and highest excursion and its change at the end (rad, from where it
    /// starts) along `start` and then `goals` in order.
    fn roll_excursion(
        &self,
        role: Role,
        start: &Isometry3<f64>,
        goals: &[Isometry3<f64>],
    ) -> (f64, f64, f64) {
        let (mut r, mut lo, mut hi) = (0.0_f64, 0.0_f64, 0.0_f64);
        let mut prev = start;
        for g in goals {
            r += self.roll_change(role, prev, g);
            lo = lo.min(r);
            hi = hi.max(r);
            prev = g;
        }
        (lo, hi, r)
    }

    /// Way-points to queue for `role` before `goals` (jaw poses, world frame, in the order they
    /// will be reached) so that the roll stays [`crate::ReachConfig::roll_margin`] inside its
    /// stops all the way: none when it does as it is (or the arm has no roll joint); else the
    /// jaw drawn back along its shaft by `spin_lift` and turned about the shaft's line (as the
    /// roll joint alone turns it) by the smallest of the turns [`SPIN_TURNS`] that makes the
    /// rest fit. Also none when no turn does: the arm's own refusal then says why.
    ///
    /// # Errors
    /// The arm's, reading its joints or its pose.
    pub(super) fn roll_spin(
        &mut self,
        role: Role,
        goals: &[Isometry3<f64>],
    ) -> Result<Vec<Isometry3<f64>>, FailureCause> {
        let Some((q0, lower, upper)) = self.roll_joint(role)? else {
            return Ok(Vec::new());
        };
        if goals.is_empty() {
            return Ok(Vec::new());
        }
        let margin = self.cfg.reach.roll_margin;
        let (lo, hi) = (lower + margin, upper - margin);
        let jaw = self.jaw_in_world(role)?;
        let (r_lo, r_hi, _) = self.roll_excursion(role, &jaw, goals);
        if q0 + r_lo >= lo && q0 + r_hi <= hi {
            return Ok(Vec::new());
        }
        for turn in SPIN_TURNS.iter().map(|k| k * std::f64::consts::FRAC_PI_4) {
            let q = q0 + turn;
            if q < lo || q > hi {
                continue;
            }
            let spin = self.spin_about_shaft(role, &jaw, turn);
            let Some(spun) = spin.last() else {
                continue;
            };
            let (r_lo, r_hi, _) = self.roll_excursion(role, spun, goals);
            if q + r_lo >= lo && q + r_hi <= hi {
                return Ok(spin);
            }
        }
        Ok(Vec::new())
    }

    /// Way-points that draw `role`'s jaw at `from` (world) back along its shaft by
    /// [`crate::ReachConfig::spin_lift`] and turn it there by `angle` (rad, the roll's sense)
    /// about the shaft's line through the remote centre, as the roll joint alone turns it (the
    /// wrist's bend stays), in steps of at most `spin_step`. Empty for a zero turn.
    pub(super) fn spin_about_shaft(
        &self,
        role: Role,
        from: &Isometry3<f64>,
        angle: f64,
    ) -> Vec<Isometry3<f64>> {
        let rcm = self.rcm(role);
        let Some(shaft) = shaft_direction(from, &rcm, &self.cfg.jaw_in_tip) else {
            return Vec::new();
        };
        if angle.abs() < 1e-6 || !angle.is_finite() {
            return Vec::new();
        }
        let back = Translation3::from(-shaft * self.cfg.reach.spin_lift) * from;
        let steps = (angle.abs() / self.cfg.reach.spin_step).ceil().max(1.0) as usize;
        let axis = Unit::new_unchecked(shaft * self.cfg.reach.roll_sign);
        let mut out = vec![back];
        for k in 1..=steps {
            let turn = UnitQuaternion::from_axis_angle(&axis, angle * k as f64 / steps as f64);
            let about = Translation3::from(rcm) * turn * Translation3::from(-rcm);
            let mut pose = about * back;
            pose.rotation.renormalize();
            out.push(pose);
        }
        out
    }

    /// The roll's change (rad) predicted along `poses` (jaw poses, world, in order), each leg
    /// the short way round; `None` when `role`'s arm has no roll joint.
    pub(super) fn roll_along(
        &mut self,
        role: Role,
        poses: &[Isometry3<f64>],
    ) -> Result<Option<f64>, FailureCause> {
        if self.roll_joint(role)?.is_none() {
            return Ok(None);
        }
        let Some((first, rest)) = poses.split_first() else {
            return Ok(Some(0.0));
        };
        Ok(Some(self.roll_excursion(role, first, rest).2))
    }

    /// Queues `role`'s move through `goals` (jaw poses, world frame) at `speed`, first turned the
    /// long way round about its shaft ([`Self::roll_spin`]) where the short way would wind the
    /// roll into a stop along `goals` and then `then` (poses the arm will be sent to after
    /// them). Returns whether it turned.
    ///
    /// # Errors
    /// The arm's, reading its joints or its pose.
    pub(super) fn queue_move_in_roll(
        &mut self,
        role: Role,
        goals: &[Isometry3<f64>],
        then: &[Isometry3<f64>],
        speed: f64,
    ) -> Result<bool, FailureCause> {
        let ahead: Vec<Isometry3<f64>> = goals.iter().chain(then).copied().collect();
        let mut waypoints = self.roll_spin(role, &ahead)?;
        let spun = !waypoints.is_empty();
        waypoints.extend_from_slice(goals);
        self.queue_move(role, &waypoints, speed);
        Ok(spun)
    }
}

/// The unit direction of the shaft from `rcm` to the wrist of the jaw at `jaw` (the tool tip,
/// `jaw · jaw_in_tip⁻¹`); `None` when the two coincide.
fn shaft_direction(
    jaw: &Isometry3<f64>,
    rcm: &Vector3<f64>,
    jaw_in_tip: &Isometry3<f64>,
) -> Option<Vector3<f64>> {
    ((jaw * jaw_in_tip.inverse()).translation.vector - rcm).try_normalize(1e-9)
}

/// The roll (rad, about the shaft from `rcm` towards the wrist) between two nearby jaw poses
/// (world): the turn about the shaft of the jaw's hinge axis (`x`) across the shaft, the shaft's
/// own turn between the two taken out by the smallest rotation between them (see
/// [`SutureTask::roll_change`]). 0 where the hinge lies along the shaft (a 90° bend).
fn hinge_roll_step(
    prev: &Isometry3<f64>,
    next: &Isometry3<f64>,
    rcm: &Vector3<f64>,
    jaw_in_tip: &Isometry3<f64>,
) -> f64 {
    let shaft_of = |jaw: &Isometry3<f64>| shaft_direction(jaw, rcm, jaw_in_tip);
    let across = |jaw: &Isometry3<f64>, shaft: &Vector3<f64>| {
        let hinge = jaw.rotation * Vector3::x();
        (hinge - shaft * hinge.dot(shaft)).try_normalize(1e-6)
    };
    let (Some(s0), Some(s1)) = (shaft_of(prev), shaft_of(next)) else {
        return 0.0;
    };
    let (Some(a0), Some(a1)) = (across(prev, &s0), across(next, &s1)) else {
        return 0.0;
    };
    let carried = UnitQuaternion::rotation_between(&s0, &s1)
        .map(|q| q * a0)
        .unwrap_or(a0);
    carried.cross(&a1).dot(&s1).atan2(carried.dot(&a1))
}

/// `needle` turned about its own origin (the centre of curvature) by the smallest rotation that
/// takes its normal onto `normal` (a half turn about the needle's `x` when they are opposite).
fn turn_normal(needle: &Isometry3<f64>, normal: &Vector3<f64>) -> Isometry3<f64> {
    let n0 = needle.rotation * Vector3::z();
    let turn = UnitQuaternion::rotation_between(&n0, normal).unwrap_or_else(|| {
        let x = Unit::new_normalize(needle.rotation * Vector3::x());
        UnitQuaternion::from_axis_angle(&x, std::f64::consts::PI)
    });
    let mut r = turn * needle.rotation;
    r.renormalize();
    Isometry3::from_parts(needle.translation, r)
}

/// The `k`-th of `n` directions of a Fibonacci lattice on the unit sphere (nearly uniform).
fn fibonacci_direction(k: usize, n: usize) -> Vector3<f64> {
    let golden = std::f64::consts::PI * (3.0 - 5f64.sqrt());
    let z = 1.0 - 2.0 * (k as f64 + 0.5) / n as f64;
    let r = (1.0 - z * z).max(0.0).sqrt();
    let phi = golden * k as f64;
    Vector3::new(r * phi.cos(), r * phi.sin(), z)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_lattice_covers_the_sphere() {
        let dirs: Vec<_> = (0..ALIGNMENT_CANDIDATES)
            .map(|k| fibonacci_direction(k, ALIGNMENT_CANDIDATES))
            .collect();
        for d in &dirs {
            assert!((d.norm() - 1.0).abs() < 1e-12);
        }
        // every direction of a coarse probe set has a lattice direction within 6°
        for k in 0..97 {
            let probe = fibonacci_direction(k, 97).yxz();
            let nearest = dirs
                .iter()
                .map(|d| d.angle(&probe))
                .fold(f64::MAX, f64::min);
            assert!(
                nearest < 6f64.to_radians(),
                "probe {k}: {:.1}°",
                nearest.to_degrees()
            );
        }
    }

    /// A pitch–yaw wrist on a shaft along `shaft_frame`'s `z`: roll about the shaft, pitch about
    /// the rolled `y`, yaw about the pitched `x` (the jaw's hinge); the jaw 0.1 m down the shaft.
    fn wrist(shaft_frame: &UnitQuaternion<f64>, roll: f64, pitch: f64, yaw: f64) -> Isometry3<f64> {
        let r = shaft_frame
            * UnitQuaternion::from_axis_angle(&Vector3::z_axis(), roll)
            * UnitQuaternion::from_axis_angle(&Vector3::y_axis(), pitch)
            * UnitQuaternion::from_axis_angle(&Vector3::x_axis(), yaw);
        Isometry3::from_parts(Translation3::from(shaft_frame * Vector3::z() * 0.1), r)
    }

    #[test]
    fn the_hinge_axis_reads_the_roll_whatever_the_wrist_does() {
        let frame = UnitQuaternion::from_scaled_axis(Vector3::new(0.4, -0.9, 0.2));
        let rcm = Vector3::zeros();
        for (r0, p0, y0) in [(0.3, 1.2, -0.7), (-2.5, -0.9, 1.1), (4.0, 0.2, 0.0)] {
            for (dr, dp, dy) in [(0.05, 0.0, 0.0), (-0.08, 0.06, -0.04), (0.02, -0.09, 0.09)] {
                let a = wrist(&frame, r0, p0, y0);
                let b = wrist(&frame, r0 + dr, p0 + dp, y0 + dy);
                let got = hinge_roll_step(&a, &b, &rcm, &Isometry3::identity());
                assert!((got - dr).abs() < 1e-9, "{got} vs {dr} at {r0} {p0} {y0}");
            }
        }
        // a pure roll at a 60° bend: the jaw's turn has only half that twist about the shaft
        let a = wrist(&frame, 0.0, 60f64.to_radians(), 0.0);
        let b = wrist(&frame, 0.1, 60f64.to_radians(), 0.0);
        assert!((hinge_roll_step(&a, &b, &rcm, &Isometry3::identity()) - 0.1).abs() < 1e-9);
    }

    #[test]
    fn turning_the_normal_keeps_the_centre_and_reaches_the_target() {
        let needle = Isometry3::new(Vector3::new(0.01, -0.02, 0.3), Vector3::new(0.3, -0.2, 0.9));
        for target in [
            Vector3::new(0.0, 0.0, 1.0),
            Vector3::new(0.2, -0.9, 0.1).normalize(),
            -(needle.rotation * Vector3::z()),
        ] {
            let turned = turn_normal(&needle, &target);
            assert_eq!(turned.translation, needle.translation);
            assert!((turned.rotation * Vector3::z()).angle(&target) < 1e-9);
        }
    }
}
