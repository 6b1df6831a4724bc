//! The [`Gripper`] trait (CRTK `jaw/...`) and [`SnapJaw`], the geometry of the Suture Needle
//! Angular Positioner of the report (section 5.1).
//!
//! **Jaw frame `J`** (shared by the driver, the simulator and the task): origin on the jaw's centre
//! line at the SNAP groove, on the contact line of the SNAP face; `z` along the jaw length towards
//! the jaw tips (as the dVRK tool-tip frame's `z`); `y` normal to the SNAP jaw's face, pointing to
//! the opposite jaw (the closing direction); `x = y × z`, across the jaw, along the groove.
//!
//! **SNAP at rest.** The groove runs along `x`. A needle lies with its plane in `x–y` (normal along
//! `±z`), its arc crossing the groove, bulging into the SNAP's concave depression (towards `−y`),
//! and touching the two contact edges `C1 = (−c/2, 0, 0)` and `C2 = (+c/2, 0, 0)` with the outer
//! surface of its wire. That fixes the needle's plane (two rotations) and its height; the needle is
//! still free to slide along its own arc (the grasp arc parameter `s`), which the task sets by where
//! it grasps. [`SnapJaw::needle_in_jaw`] gives that rest pose.
//!
//! **Two faces.** The SNAP is symmetric under a half turn about `y` (`x → −x`, `z → −z`: the
//! contacts swap, the groove and the closing direction stay), so the needle turned over that way
//! — its normal along `−z`, the arc still bulging into the SNAP — rests just as well
//! ([`NeedleFace::Back`], [`SnapJaw::needle_in_jaw_facing`]). Which face an arm uses is a choice
//! of the task: a PSM reaches a jaw direction only within its wrist's range of its shaft, so the
//! arm on the far side of a hand-off grasps the needle's other face.
//!
//! **Capture.** When the jaw closes on a needle whose pose is perturbed from rest, the catching
//! area in front of the groove and the rear wall behind it funnel the wire into the groove, and the
//! two-point contact rolls the plane flat, provided the perturbation lies in the
//! [`CaptureRegion`]; then the needle ends in the rest pose (at the arc parameter where it crossed
//! the groove). Outside the region the grasp fails. A flat jaw (no SNAP) keeps whatever pose the
//! needle had ([`SnapJaw::settle_flat`]).

use crate::arm::JointState;
use crate::error::ErrorType;
use crate::needle::SutureNeedle;
use nalgebra::{Isometry3, Point3, Translation3, UnitQuaternion, Vector3};
use serde::{Deserialize, Serialize};

/// Jaw angle the default [`Gripper::open`] moves to, rad (60°).
pub const JAW_OPEN_RAD: f64 = 1.047_197_551_196_597_6;
/// Jaw angle the default [`Gripper::close`] moves to, rad (−10°: past contact, so the jaws
/// squeeze; the dVRK closes to a negative angle for grip force).
pub const JAW_CLOSED_RAD: f64 = -0.174_532_925_199_432_95;

/// A gripper's jaw, CRTK `jaw/*` commands. The jaw angle is the opening angle between the two
/// jaws, rad (0 = closed, positive = open).
pub trait Gripper: ErrorType {
    /// Measured jaw state (one joint).
    fn jaw_measured_js(&mut self) -> Result<JointState, Self::Error>;
    /// The jaw set point being tracked.
    fn jaw_setpoint_js(&mut self) -> Result<JointState, Self::Error>;
    /// Streamed jaw angle set point (rad), no interpolation.
    fn jaw_servo_jp(&mut self, angle: f64) -> Result<(), Self::Error>;
    /// Jaw trajectory to `angle` (rad); the arm's `is_busy` covers it.
    fn jaw_move_jp(&mut self, angle: f64) -> Result<(), Self::Error>;
    /// Opens the jaw to [`JAW_OPEN_RAD`].
    fn open(&mut self) -> Result<(), Self::Error> {
        self.jaw_move_jp(JAW_OPEN_RAD)
    }
    /// Closes the jaw to [`JAW_CLOSED_RAD`].
    fn close(&mut self) -> Result<(), Self::Error> {
        self.jaw_move_jp(JAW_CLOSED_RAD)
    }
}

macro_rules! forward_gripper {
    ($($ty:ty),*) => {$(
        impl<T: Gripper + ?Sized> Gripper for $ty {
            fn jaw_measured_js(&mut self) -> Result<JointState, Self::Error> {
                (**self).jaw_measured_js()
            }
            fn jaw_setpoint_js(&mut self) -> Result<JointState, Self::Error> {
                (**self).jaw_setpoint_js()
            }
            fn jaw_servo_jp(&mut self, angle: f64) -> Result<(), Self::Error> {
                (**self).jaw_servo_jp(angle)
            }
            fn jaw_move_jp(&mut self, angle: f64) -> Result<(), Self::Error> {
                (**self).jaw_move_jp(angle)
            }
        }
    )*};
}

forward_gripper!(&mut T, Box<T>);

/// Why a SNAP rest pose does not exist.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum SnapError {
    /// The needle's outer radius is smaller than half the contact span: it cannot touch both
    /// contacts.
    #[error("needle outer radius {outer_radius} m is below half the C1-C2 span {half_span} m")]
    NeedleTooSmall {
        /// r + wire radius, m.
        outer_radius: f64,
        /// c / 2, m.
        half_span: f64,
    },
    /// The grasp arc parameter leaves too little needle on one side of the groove to reach a
    /// contact.
    #[error("grasp at s = {s} rad is outside the graspable range [{min}, {max}] rad")]
    GraspOffNeedle {
        /// Requested arc parameter, rad.
        s: f64,
        /// Smallest graspable arc parameter, rad.
        min: f64,
        /// Largest graspable arc parameter, rad.
        max: f64,
    },
    /// A parameter is NaN or not positive.
    #[error("invalid SNAP or needle parameter: {0}")]
    InvalidParameter(&'static str),
}

/// SNAP geometry (all lengths in m). The defaults are the report's design for a dVRK Classic
/// 8 mm needle driver and its 39 mm 3/8-circle needle; see each field for how it was derived.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(default)]
pub struct SnapJaw {
    /// Distance C1–C2 along the groove. Report: 10 mm for the 39 mm 3/8-circle needle.
    pub contact_span: f64,
    /// Depth of the concave depression below the contact line. 1.0 mm: deeper than the outer
    /// sagitta of the report's needle over the span (0.75 mm, see `needle_in_jaw`), so that needle
    /// rests on the two contacts, not on the floor.
    pub depression_depth: f64,
    /// Width of the groove across the jaw (along `z`). 1.2 mm: the 0.9 mm wire plus clearance.
    pub groove_width: f64,
    /// Length of the catching area in front of the groove (towards the jaw tips), along `z`.
    /// 2.0 mm, a third of the jaw length, compensates undershoot of the pre-grasp.
    pub catching_length: f64,
    /// How far behind the groove the rear wall stops an overshooting needle, along `z`. 2.0 mm
    /// (the report's enlarged rear wall).
    pub rear_wall_depth: f64,
    /// Jaw width across `x`. 6 mm (the report's "6 mm jaws").
    pub jaw_width: f64,
    /// Largest jaw opening at the groove when the jaw is open, along `y`. 8 mm.
    pub max_opening: f64,
    /// Largest tilt of the needle plane about the groove axis from which the two contacts roll it
    /// flat, rad. 35°: the report's ±30° perturbed pick-ups succeeded 91.7 % of the time, so the
    /// limit sits just beyond 30°.
    pub max_tilt: f64,
    /// Length of the jaw face along `z`, m. 9.5 mm: the jaws of the dVRK Classic 8 mm Large
    /// Needle Driver. Bounds where a flat jaw (no SNAP) can hold the needle
    /// ([`SnapJaw::settle_flat`]).
    pub jaw_length: f64,
    /// Distance from the groove (the jaw frame's origin) to the jaw tips along `+z`, m. 3 mm
    /// (the SNAP sits a catching area and a bit behind the tips); the face runs from
    /// `−(jaw_length − groove_to_tip)` to `+groove_to_tip`.
    pub groove_to_tip: f64,
    /// How far the wire sinks into the groove's channel when seated, m. 0.3 mm (a third of the
    /// 0.9 mm wire): a seated needle lets the jaws close that much further than a needle pinched
    /// on the faces outside the groove, which the jaw's angle sensor tells apart
    /// ([`SnapJaw::jaw_contact`]).
    pub groove_seat_depth: f64,
}

impl Default for SnapJaw {
    fn default() -> Self {
        Self {
            contact_span: 10e-3,
            depression_depth: 1.0e-3,
            groove_width: 1.2e-3,
            catching_length: 2.0e-3,
            rear_wall_depth: 2.0e-3,
            jaw_width: 6e-3,
            max_opening: 8e-3,
            max_tilt: 35f64.to_radians(),
            jaw_length: 9.5e-3,
            groove_to_tip: 3.0e-3,
            groove_seat_depth: 0.3e-3,
        }
    }
}

/// Which face of the needle lies towards the jaw tips (see the module docs, "Two faces").
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub enum NeedleFace {
    /// The needle's plane normal along the jaw's `+z` (towards the tips): [`SnapJaw::needle_in_jaw`].
    Front,
    /// The needle turned over by a half turn about the jaw's `y`: its normal along `−z`.
    Back,
}

impl NeedleFace {
    /// The face a needle at `needle_in_jaw` (needle frame in jaw frame) shows: the sign of its
    /// normal's `z` in the jaw frame (`Front` for `z ≥ 0`).
    pub fn of(needle_in_jaw: &Isometry3<f64>) -> Self {
        if (needle_in_jaw.rotation * Vector3::z()).z >= 0.0 {
            NeedleFace::Front
        } else {
            NeedleFace::Back
        }
    }

    /// The jaw-frame mirror that maps this face's poses to the front face's and back (its own
    /// inverse): identity for `Front`, a half turn about `y` for `Back`.
    pub fn mirror(self) -> Isometry3<f64> {
        match self {
            NeedleFace::Front => Isometry3::identity(),
            NeedleFace::Back => Isometry3::from_parts(
                Translation3::identity(),
                UnitQuaternion::from_axis_angle(&Vector3::y_axis(), std::f64::consts::PI),
            ),
        }
    }
}

/// The set of grasp-pose perturbations (needle pose before closing, relative to the rest pose,
/// in the jaw frame) from which the needle still rolls into the groove.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct CaptureRegion {
    /// Largest offset of the needle behind the groove centre (towards the wrist, `−z`), m.
    pub behind: f64,
    /// Largest offset in front of the groove centre (towards the tips, `+z`), m.
    pub in_front: f64,
    /// Half contact span c/2, m: with a yaw ψ (rotation about `y`) the contact chord's ends move
    /// by ±(c/2)·sin ψ along `z`, and both must stay inside `[−behind, in_front]`.
    pub half_span: f64,
    /// Largest yaw about `y` at zero offset, rad: asin(min(behind, in_front)/(c/2)).
    pub max_yaw: f64,
    /// Largest tilt about `x` (the groove axis), rad.
    pub max_tilt: f64,
    /// Largest offset along the closing direction `y` (half the opening), m.
    pub max_closing_offset: f64,
    /// Largest offset of the crossing point along the groove `x`, m: half the jaw's width. The
    /// groove runs across the whole jaw; a needle that meets the jaw's centre plane beyond the
    /// jaw's side is not between the faces.
    #[serde(default)]
    pub half_width: f64,
    /// Largest in-plane rotation (about the needle normal, the jaw's `z` at rest: the tangent
    /// at the crossing turned from `x` towards the closing direction `y`), rad:
    /// atan(max_opening / jaw_width). Across the jaw's width `w` a wire turned by θ in its plane
    /// spans `w·tan θ` along the closing direction; it must fit between the open faces to be
    /// squeezed flat (the faces push it along its normal, which passes through the centre of
    /// curvature: the needle slides along its own arc into the groove). 53° for the defaults.
    #[serde(default)]
    pub max_in_plane: f64,
}

impl CaptureRegion {
    /// Whether a perturbation is captured: `offset` is the displacement of the needle's grasp
    /// point from its rest position (m, jaw frame), `yaw` the rotation about `y`, `tilt` the
    /// rotation about `x` and `in_plane` the rotation about the needle normal relative to the
    /// rest orientation (rad), as [`SnapJaw::perturbation`] and
    /// [`SnapJaw::in_plane_rotation`] measure them.
    pub fn contains(&self, offset: &Vector3<f64>, yaw: f64, tilt: f64, in_plane: f64) -> bool {
        let reach = self.half_span * yaw.sin().abs();
        let dz = offset.z;
        dz + reach <= self.in_front
            && dz - reach >= -self.behind
            && tilt.abs() <= self.max_tilt
            && offset.y.abs() <= self.max_closing_offset
            && offset.x.abs() <= self.half_width
            && in_plane.abs() <= self.max_in_plane
    }
}

/// What a closed jaw holds, told from its measured angle ([`SnapJaw::jaw_contact`]).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub enum JawContact {
    /// The jaws closed past the wire: nothing between them (a missed grasp).
    Empty,
    /// The jaws stopped on the wire sunk in the SNAP's groove (or on the wire, for a flat jaw).
    Seated,
    /// The jaws stopped on the wire lying on the faces outside the groove: an unseated SNAP
    /// grasp, which holds with a fraction of the force and slips.
    Pinched,
}

impl SnapJaw {
    /// Distance from the jaw's hinge to the groove along the jaw, m (the face behind the groove:
    /// `jaw_length − groove_to_tip`).
    pub fn hinge_to_groove(&self) -> f64 {
        self.jaw_length - self.groove_to_tip
    }

    /// The jaw angle (rad, 0 closed) at which the jaws stop on a wire of diameter
    /// `wire_diameter` (m) lying at the groove: sunk in the groove (`in_groove`, a seated SNAP
    /// grasp) or on the faces (an unseated one, or a flat jaw). The jaws meet at the hinge, so
    /// the gap at the groove is `2 L sin(θ / 2)` with `L` = [`SnapJaw::hinge_to_groove`].
    pub fn contact_angle(&self, wire_diameter: f64, in_groove: bool) -> f64 {
        let sink = if in_groove {
            self.groove_seat_depth
        } else {
            0.0
        };
        let gap = (wire_diameter - sink).max(0.0);
        let lever = self.hinge_to_groove().max(1e-6);
        2.0 * (0.5 * gap / lever).clamp(-1.0, 1.0).asin()
    }

    /// What a jaw closed on a wire of `wire_diameter` (m) holds, from its measured angle `angle`
    /// (rad): below half the seated contact angle the jaws met (empty); for a SNAP (`snap`)
    /// above the midpoint of the seated and the face contact angles the wire lies outside the
    /// groove (pinched). A flat jaw is either empty or seated.
    pub fn jaw_contact(&self, wire_diameter: f64, snap: bool, angle: f64) -> JawContact {
        let seated = self.contact_angle(wire_diameter, snap);
        let on_faces = self.contact_angle(wire_diameter, false);
        if !angle.is_finite() || angle < 0.5 * seated {
            JawContact::Empty
        } else if snap && angle > 0.5 * (seated + on_faces) {
            JawContact::Pinched
        } else {
            JawContact::Seated
        }
    }

    fn check(&self, needle: &SutureNeedle) -> Result<(), SnapError> {
        let pos = |v: f64| v.is_finite() && v > 0.0;
        if !pos(self.contact_span) {
            return Err(SnapError::InvalidParameter("contact_span"));
        }
        if !pos(self.depression_depth) {
            return Err(SnapError::InvalidParameter("depression_depth"));
        }
        if !pos(needle.radius) {
            return Err(SnapError::InvalidParameter("needle.radius"));
        }
        if !pos(needle.wire_diameter) {
            return Err(SnapError::InvalidParameter("needle.wire_diameter"));
        }
        if !pos(needle.arc_angle) {
            return Err(SnapError::InvalidParameter("needle.arc_angle"));
        }
        Ok(())
    }

    /// Height of the needle's centre of curvature above the contact line (along `+y`), m.
    ///
    /// The wire's outer surface (radius R = r + d/2 about the centre) touches C1 and C2, so the
    /// centre sits at h = √(R² − (c/2)²). If the outer sagitta R − h exceeds the depression depth
    /// the needle rests on the floor instead: h = R − depth.
    ///
    /// # Errors
    /// [`SnapError::NeedleTooSmall`] if R < c/2, [`SnapError::InvalidParameter`] on bad numbers.
    pub fn centre_height(&self, needle: &SutureNeedle) -> Result<f64, SnapError> {
        self.check(needle)?;
        let outer = needle.radius + 0.5 * needle.wire_diameter;
        let half = 0.5 * self.contact_span;
        if outer < half {
            return Err(SnapError::NeedleTooSmall {
                outer_radius: outer,
                half_span: half,
            });
        }
        let on_contacts = (outer * outer - half * half).sqrt();
        Ok(on_contacts.max(outer - self.depression_depth))
    }

    /// Range of grasp arc parameters (rad) for which the needle reaches both contacts: the
    /// contacts sit at ±asin((c/2)/R) of arc from the grasp point.
    ///
    /// # Errors
    /// As [`SnapJaw::centre_height`].
    pub fn graspable_range(&self, needle: &SutureNeedle) -> Result<(f64, f64), SnapError> {
        self.centre_height(needle)?;
        let outer = needle.radius + 0.5 * needle.wire_diameter;
        let half_angle = (0.5 * self.contact_span / outer).min(1.0).asin();
        Ok((half_angle, needle.arc_angle - half_angle))
    }

    /// The needle's rest pose in the jaw frame (`needle_in_jaw`, needle frame of
    /// [`crate::needle`]) when grasped at arc parameter `grasp_s` (rad from the suture end).
    ///
    /// The grasp point lies on the jaw's `y` axis at `h − r` (the bottom of the centre line), the
    /// needle's normal is `+z` (the tip lies towards `+x`).
    ///
    /// # Errors
    /// [`SnapError::GraspOffNeedle`] outside [`SnapJaw::graspable_range`], or the errors of
    /// [`SnapJaw::centre_height`].
    pub fn needle_in_jaw(
        &self,
        needle: &SutureNeedle,
        grasp_s: f64,
    ) -> Result<Isometry3<f64>, SnapError> {
        let h = self.centre_height(needle)?;
        let (min, max) = self.graspable_range(needle)?;
        if !(grasp_s >= min && grasp_s <= max) {
            return Err(SnapError::GraspOffNeedle {
                s: grasp_s,
                min,
                max,
            });
        }
        // rotate about z so that the point at grasp_s lands at angle −π/2 (straight below the centre)
        let beta = -std::f64::consts::FRAC_PI_2 - grasp_s;
        Ok(Isometry3::from_parts(
            Translation3::new(0.0, h, 0.0),
            UnitQuaternion::from_axis_angle(&Vector3::z_axis(), beta),
        ))
    }

    /// The rest pose of [`SnapJaw::needle_in_jaw`] for the needle showing `face` to the jaw
    /// tips: `face.mirror() · needle_in_jaw(needle, grasp_s)`.
    ///
    /// # Errors
    /// As [`SnapJaw::needle_in_jaw`].
    pub fn needle_in_jaw_facing(
        &self,
        needle: &SutureNeedle,
        grasp_s: f64,
        face: NeedleFace,
    ) -> Result<Isometry3<f64>, SnapError> {
        Ok(face.mirror() * self.needle_in_jaw(needle, grasp_s)?)
    }

    /// The capture region of this SNAP (see [`CaptureRegion`] for the formulas).
    pub fn capture_region(&self) -> CaptureRegion {
        let behind = 0.5 * self.groove_width + self.rear_wall_depth;
        let in_front = 0.5 * self.groove_width + self.catching_length;
        let half_span = 0.5 * self.contact_span;
        CaptureRegion {
            behind,
            in_front,
            half_span,
            max_yaw: (behind.min(in_front) / half_span).min(1.0).asin(),
            max_tilt: self.max_tilt,
            max_closing_offset: 0.5 * self.max_opening,
            half_width: 0.5 * self.jaw_width,
            max_in_plane: self.max_in_plane(),
        }
    }

    /// Where the jaw's groove meets a needle at pose `needle_in_jaw`: the arc parameter (rad) of
    /// the needle point nearest the jaw's `z` axis, the offset of that point from the jaw origin
    /// (m, jaw frame), the yaw about `y` and the tilt about `x` of the needle relative to the rest
    /// orientation at that arc parameter (rad). Read against the front face: for a needle
    /// showing its back ([`NeedleFace::of`]), pass `face.mirror() · needle_in_jaw`.
    pub fn perturbation(
        &self,
        needle: &SutureNeedle,
        needle_in_jaw: &Isometry3<f64>,
    ) -> (f64, Vector3<f64>, f64, f64) {
        // the jaw origin in the needle frame, projected on the needle plane
        let o = needle_in_jaw.inverse() * Point3::origin();
        let s = o.y.atan2(o.x).rem_euclid(std::f64::consts::TAU);
        let s = if s > needle.arc_angle + 0.5 * (std::f64::consts::TAU - needle.arc_angle) {
            s - std::f64::consts::TAU
        } else {
            s
        };
        let p = needle_in_jaw * needle.point_at(s);
        // rest orientation at s: tangent +x, normal +z
        let frame = needle_in_jaw * needle.frame_at(s);
        let t = frame.rotation * Vector3::x();
        let n = frame.rotation * Vector3::z();
        let yaw = (-t.z).atan2(t.x); // rotation about y tips the tangent into z
        let tilt = (-n.y).atan2(n.z); // rotation about x tips the normal into −y
        (s, p.coords, yaw, tilt)
    }

    /// Largest in-plane rotation a jaw squeezes flat, rad: atan(max_opening / jaw_width) (see
    /// [`CaptureRegion::max_in_plane`]); it bounds flat jaws too.
    pub fn max_in_plane(&self) -> f64 {
        self.max_opening.atan2(self.jaw_width)
    }

    /// In-plane rotation (rad) of a needle at `needle_in_jaw` at the crossing point of
    /// [`SnapJaw::perturbation`]: the angle of the needle's tangent there from the groove `x`
    /// towards the closing direction `y` (0 at rest). Read against the front face, as
    /// `perturbation`.
    pub fn in_plane_rotation(&self, needle: &SutureNeedle, needle_in_jaw: &Isometry3<f64>) -> f64 {
        let (s, ..) = self.perturbation(needle, needle_in_jaw);
        let t = (needle_in_jaw * needle.frame_at(s)).rotation * Vector3::x();
        t.y.atan2(t.x)
    }

    /// The needle's pose after the SNAP jaw closes on it at `needle_in_jaw` (needle frame in jaw
    /// frame, before closing): `Some(rest pose)` at the arc parameter where it crosses the groove
    /// if the perturbation is captured and that parameter is graspable, `None` if the grasp fails.
    /// Either face settles into its own rest pose ([`NeedleFace`]); for the back face the
    /// catching area and the rear wall trade places in the mirrored view.
    pub fn settle(
        &self,
        needle: &SutureNeedle,
        needle_in_jaw: &Isometry3<f64>,
    ) -> Option<Isometry3<f64>> {
        let face = NeedleFace::of(needle_in_jaw);
        let mirror = face.mirror();
        let local = mirror * needle_in_jaw;
        let (s, offset, yaw, tilt) = self.perturbation(needle, &local);
        let in_plane = self.in_plane_rotation(needle, &local);
        let rest_point_y = self.centre_height(needle).ok()? - needle.radius;
        let rel = Vector3::new(offset.x, offset.y - rest_point_y, offset.z);
        let mut region = self.capture_region();
        if face == NeedleFace::Back {
            std::mem::swap(&mut region.in_front, &mut region.behind);
        }
        if !region.contains(&rel, yaw, tilt, in_plane) {
            return None;
        }
        self.needle_in_jaw_facing(needle, s, face).ok()
    }

    /// The needle's pose after a flat jaw (no SNAP) closes on it: the pose is kept, only pressed
    /// onto the jaw face (the grasp point's `y` offset removed). `None` if the needle does not
    /// cross the jaw's face: the crossing point must lie within the face — across it
    /// `|x| ≤ jaw_width/2`, along it `−(jaw_length − groove_to_tip) ≤ z ≤ groove_to_tip` (mirrored
    /// for a needle showing its back, [`NeedleFace`]) — and within the opening
    /// `|y| ≤ max_opening/2`, and the wire's in-plane rotation must fit between the open faces
    /// ([`SnapJaw::max_in_plane`]).
    pub fn settle_flat(
        &self,
        needle: &SutureNeedle,
        needle_in_jaw: &Isometry3<f64>,
    ) -> Option<Isometry3<f64>> {
        let face = NeedleFace::of(needle_in_jaw);
        let local = face.mirror() * needle_in_jaw;
        let (s, offset, _, _) = self.perturbation(needle, &local);
        let in_plane = self.in_plane_rotation(needle, &local);
        let (behind, in_front) = match face {
            NeedleFace::Front => (self.jaw_length - self.groove_to_tip, self.groove_to_tip),
            NeedleFace::Back => (self.groove_to_tip, self.jaw_length - self.groove_to_tip),
        };
        if !(0.0..=needle.arc_angle).contains(&s)
            || offset.x.abs() > 0.5 * self.jaw_width
            || offset.z < -behind
            || offset.z > in_front
            || offset.y.abs() > 0.5 * self.max_opening
            || in_plane.abs() > self.max_in_plane()
        {
            return None;
        }
        // the mirror is a half turn about `y`: the offset along `y` reads the same in both views
        let wire = 0.5 * needle.wire_diameter;
        let shift = Vector3::new(0.0, wire - offset.y, 0.0);
        Some(Translation3::from(shift) * needle_in_jaw)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::f64::consts::PI;

    #[test]
    fn rest_pose_report_needle_by_hand() {
        // 39 mm 3/8 circle: r = 39/(0.75π) = 16.5521 mm, wire 0.9 mm → R = 17.0021 mm
        // h = sqrt(17.0021² − 5²) = 16.2503 mm; sagitta R − h = 0.7518 mm < 1.0 mm depth
        let n = SutureNeedle::default();
        let snap = SnapJaw::default();
        let h = snap.centre_height(&n).unwrap();
        assert!((h - 16.2503e-3).abs() < 1e-6, "h = {h}");
        let s = 0.5 * n.arc_angle;
        let pose = snap.needle_in_jaw(&n, s).unwrap();
        let p = pose * n.point_at(s);
        // grasp point straight below the centre: (0, h − r, 0) = (0, −0.3018 mm, 0)
        assert!((p - Point3::new(0.0, -0.3018e-3, 0.0)).norm() < 1e-6, "{p}");
        // the outer surface touches C1 and C2
        let c = pose.translation.vector;
        for x in [-5e-3, 5e-3] {
            let d = (Vector3::new(x, 0.0, 0.0) - c).norm();
            assert!((d - (n.radius + 0.45e-3)).abs() < 1e-9);
        }
        // tangent along +x at the grasp point
        let t = (pose * n.frame_at(s)).rotation * Vector3::x();
        assert!((t - Vector3::x()).norm() < 1e-9);
        // graspable range: ±asin(5/17.0021) = ±0.29847 rad
        let (lo, hi) = snap.graspable_range(&n).unwrap();
        assert!((lo - 0.29847).abs() < 1e-4);
        assert!((hi - (0.75 * PI - 0.29847)).abs() < 1e-4);
    }

    #[test]
    fn rest_pose_small_needle_rests_on_floor() {
        // 26 mm 1/2 circle: r = 26/π = 8.2761 mm, wire 0.6 mm → R = 8.5761 mm
        // on contacts: sqrt(8.5761² − 25) = 6.9677 mm, sagitta 1.608 mm > 1 mm depth
        // ⇒ rests on the floor: h = R − depth = 7.5761 mm
        let n = SutureNeedle::from_length(0.026, 0.5, 0.6e-3);
        let snap = SnapJaw::default();
        let h = snap.centre_height(&n).unwrap();
        assert!((h - 7.5761e-3).abs() < 1e-6, "h = {h}");
        let tiny = SutureNeedle::from_length(0.010, 0.5, 0.3e-3); // R = 3.33 mm < 5 mm
        assert!(matches!(
            snap.centre_height(&tiny),
            Err(SnapError::NeedleTooSmall { .. })
        ));
        assert!(matches!(
            snap.needle_in_jaw(&n, 0.01),
            Err(SnapError::GraspOffNeedle { .. })
        ));
    }

    #[test]
    fn back_face_rests_and_settles_like_the_front() {
        let n = SutureNeedle::default();
        let snap = SnapJaw::default();
        let s = 0.5 * n.arc_angle;
        let front = snap.needle_in_jaw(&n, s).unwrap();
        let back = snap.needle_in_jaw_facing(&n, s, NeedleFace::Back).unwrap();
        assert_eq!(NeedleFace::of(&front), NeedleFace::Front);
        assert_eq!(NeedleFace::of(&back), NeedleFace::Back);
        // the same grasp point, straight below the centre, normal reversed
        let (pf, pb) = (front * n.point_at(s), back * n.point_at(s));
        assert!((pf.coords - Vector3::new(-pb.x, pb.y, -pb.z)).norm() < 1e-12);
        let nb = back.rotation * Vector3::z();
        assert!((nb + Vector3::z()).norm() < 1e-12, "{nb}");
        // the outer surface touches both contacts
        for x in [-5e-3, 5e-3] {
            let d = (Vector3::new(x, 0.0, 0.0) - back.translation.vector).norm();
            assert!((d - (n.radius + 0.45e-3)).abs() < 1e-9);
        }
        // a captured perturbation of the back face settles into the back rest pose
        let push = Isometry3::from_parts(
            Translation3::new(0.0, 0.2e-3, 0.8e-3),
            UnitQuaternion::from_axis_angle(&Vector3::y_axis(), 0.2),
        );
        let settled = snap.settle(&n, &(push * back)).expect("captured");
        // (rolled along its arc to where it crossed the groove: same centre, normal −z)
        assert!((settled.rotation * Vector3::z() + Vector3::z()).norm() < 1e-9);
        assert!((settled.translation.vector - back.translation.vector).norm() < 1e-9);
        assert!(settled.rotation.angle_to(&back.rotation) < 0.25);
        // and one far outside the region does not
        let far = Isometry3::translation(0.0, 0.0, 6e-3) * back;
        assert!(snap.settle(&n, &far).is_none());
    }

    #[test]
    fn jaw_angle_tells_empty_seated_and_pinched_apart() {
        let snap = SnapJaw::default();
        let d = SutureNeedle::default().wire_diameter;
        // by hand: L = 6.5 mm; seated gap 0.6 mm → 2 asin(0.3 / 6.5) = 5.29°; on the faces
        // 0.9 mm → 7.94°
        let seated = snap.contact_angle(d, true);
        let faces = snap.contact_angle(d, false);
        assert!(
            (seated.to_degrees() - 5.29).abs() < 0.02,
            "{}",
            seated.to_degrees()
        );
        assert!(
            (faces.to_degrees() - 7.94).abs() < 0.02,
            "{}",
            faces.to_degrees()
        );
        assert_eq!(snap.jaw_contact(d, true, JAW_CLOSED_RAD), JawContact::Empty);
        assert_eq!(snap.jaw_contact(d, true, seated), JawContact::Seated);
        assert_eq!(snap.jaw_contact(d, true, faces), JawContact::Pinched);
        assert_eq!(snap.jaw_contact(d, true, f64::NAN), JawContact::Empty);
        // a flat jaw on the wire is a grasp, not a pinch
        assert_eq!(snap.jaw_contact(d, false, faces), JawContact::Seated);
        assert_eq!(snap.jaw_contact(d, false, 0.0), JawContact::Empty);
    }

    #[test]
    fn capture_region_by_hand() {
        // behind = in_front = 0.6 + 2.0 = 2.6 mm; max yaw = asin(2.6/5) = 31.33°
        let r = SnapJaw::default().capture_region();
        assert!((r.behind - 2.6e-3).abs() < 1e-12);
        assert!((r.max_yaw.to_degrees() - 31.332).abs() < 1e-2);
        let z = Vector3::zeros();
        assert!(r.contains(&z, 30f64.to_radians(), 0.0, 0.0));
        assert!(!r.contains(&z, 32f64.to_radians(), 0.0, 0.0));
        // an offset of 1 mm forward leaves asin(1.6/5) = 18.66° of yaw
        let fwd = Vector3::new(0.0, 0.0, 1e-3);
        assert!(r.contains(&fwd, 18f64.to_radians(), 0.0, 0.0));
        assert!(!r.contains(&fwd, 19.5f64.to_radians(), 0.0, 0.0));
        assert!(!r.contains(&z, 0.0, 40f64.to_radians(), 0.0));
    }

    #[test]
    fn capture_bounds_offset_along_the_groove_and_in_plane_rotation() {
        let snap = SnapJaw::default();
        let r = snap.capture_region();
        // half width 3 mm; in-plane limit atan(8/6) = 53.13°
        assert!((r.half_width - 3e-3).abs() < 1e-12);
        assert!((r.max_in_plane.to_degrees() - 53.130).abs() < 1e-3);
        let z = Vector3::zeros();
        assert!(r.contains(&Vector3::new(2.9e-3, 0.0, 0.0), 0.0, 0.0, 0.0));
        assert!(!r.contains(&Vector3::new(3.1e-3, 0.0, 0.0), 0.0, 0.0, 0.0));
        assert!(r.contains(&z, 0.0, 0.0, 50f64.to_radians()));
        assert!(!r.contains(&z, 0.0, 0.0, -56f64.to_radians()));
        // through settle: an in-plane turn about the grasp point (the jaw's z axis) of 30° is
        // squeezed flat, 60° is not; the flat jaw keeps the 30° pose and refuses 60°
        let n = SutureNeedle::default();
        let s = 1.0;
        let rest = snap.needle_in_jaw(&n, s).unwrap();
        let g = rest * n.point_at(s);
        let turn = |a: f64| {
            Translation3::from(g.coords)
                * UnitQuaternion::from_axis_angle(&Vector3::z_axis(), a)
                * Translation3::from(-g.coords)
                * rest
        };
        // (the crossing point moves by the 0.3 mm between the grasp point and the jaw origin)
        assert!((snap.in_plane_rotation(&n, &turn(0.5)) - 0.5).abs() < 0.03);
        assert!(snap.settle(&n, &turn(30f64.to_radians())).is_some());
        assert!(snap.settle(&n, &turn(60f64.to_radians())).is_none());
        assert!(snap.settle_flat(&n, &turn(30f64.to_radians())).is_some());
        assert!(snap.settle_flat(&n, &turn(-60f64.to_radians())).is_none());
    }

    #[test]
    fn flat_jaw_bounds_the_crossing_by_the_face_not_by_the_width() {
        // the face runs 6.5 mm behind the groove and 3 mm in front of it, 6 mm wide
        let n = SutureNeedle::default();
        let snap = SnapJaw::default();
        let rest = snap.needle_in_jaw(&n, 1.0).unwrap();
        let along = |dz: f64| Translation3::new(0.0, 0.0, dz) * rest;
        // 5 mm behind the groove is on the face (the old check compared z with 3 mm)
        assert!(snap.settle_flat(&n, &along(-5e-3)).is_some());
        assert!(snap.settle_flat(&n, &along(-6.4e-3)).is_some());
        assert!(snap.settle_flat(&n, &along(-6.6e-3)).is_none());
        assert!(snap.settle_flat(&n, &along(2.9e-3)).is_some());
        assert!(snap.settle_flat(&n, &along(3.1e-3)).is_none());
        // the back face lies on the same physical face (read mirrored, the bounds swap)
        let back = snap
            .needle_in_jaw_facing(&n, 1.0, NeedleFace::Back)
            .unwrap();
        let along_b = |dz: f64| Translation3::new(0.0, 0.0, dz) * back;
        assert!(snap.settle_flat(&n, &along_b(-5e-3)).is_some());
        assert!(snap.settle_flat(&n, &along_b(3.1e-3)).is_none());
        // across the jaw: turn the needle in its plane by 0.9 rad (51.6°, inside the in-plane
        // limit) about the jaw origin and move it 3.6 mm towards it along the radius through the
        // origin: the crossing point then lies (r − h + 3.6 mm)·sin 0.9 = 3.06 mm along the
        // groove, beyond the jaw's half width, and 2.4 mm along the closing direction
        let th: f64 = 0.9;
        let u = Vector3::new(th.sin(), -th.cos(), 0.0);
        let side = Translation3::from(u * 3.6e-3)
            * UnitQuaternion::from_axis_angle(&Vector3::z_axis(), th)
            * rest;
        let (_, off, _, _) = snap.perturbation(&n, &side);
        assert!((off.x - 3.055e-3).abs() < 0.02e-3, "{off}");
        assert!((snap.in_plane_rotation(&n, &side) - th).abs() < 1e-9);
        assert!(snap.settle_flat(&n, &side).is_none());
        assert!(snap.settle(&n, &side).is_none());
        // the same at 2.6 mm is held by both
        let inside = Translation3::from(u * 2.4e-3)
            * UnitQuaternion::from_axis_angle(&Vector3::z_axis(), th)
            * rest;
        assert!(snap.settle_flat(&n, &inside).is_some());
        assert!(snap.settle(&n, &inside).is_some());
    }

    #[test]
    fn settle_returns_rest_pose_inside_and_none_outside() {
        let n = SutureNeedle::default();
        let snap = SnapJaw::default();
        let s = 1.0;
        let rest = snap.needle_in_jaw(&n, s).unwrap();
        // perturb: 1 mm forward, 15° yaw, 10° tilt about the grasp point
        let grasp = rest * n.point_at(s);
        let about = |rot: UnitQuaternion<f64>| {
            Translation3::from(grasp.coords) * rot * Translation3::from(-grasp.coords)
        };
        let pert = Translation3::new(0.0, 0.0, 1e-3)
            * about(UnitQuaternion::from_axis_angle(&Vector3::y_axis(), 0.26))
            * about(UnitQuaternion::from_axis_angle(&Vector3::x_axis(), 0.17))
            * rest;
        let (_, _, yaw, tilt) = snap.perturbation(&n, &pert);
        assert!((yaw.abs() - 0.26).abs() < 0.02, "yaw {yaw}");
        assert!((tilt.abs() - 0.17).abs() < 0.02, "tilt {tilt}");
        let settled = snap.settle(&n, &pert).expect("captured");
        // back to the rest orientation
        assert!(settled.rotation.angle_to(&rest.rotation) < 0.05);
        // a 40° yaw is outside
        let bad = about(UnitQuaternion::from_axis_angle(&Vector3::y_axis(), 0.7)) * rest;
        assert!(snap.settle(&n, &bad).is_none());
        // the flat jaw keeps the perturbed orientation
        let flat = snap.settle_flat(&n, &pert).expect("crosses the jaw");
        assert!((flat.rotation.angle_to(&pert.rotation)).abs() < 1e-12);
    }
}
