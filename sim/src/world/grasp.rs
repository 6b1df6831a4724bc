//! Closing a jaw on the needle: SNAP capture (through the HAL's [`SnapJaw::settle`]) or a flat
//! jaw ([`SnapJaw::settle_flat`]), plus the closing noise each jaw kind adds.
//!
//! **SNAP.** If the needle's pose relative to the jaw lies in the capture region, it rolls into
//! the groove and ends in the rest pose at the arc parameter where it crossed the groove; what is
//! left is the play of the wire in the groove: the groove is wider than the wire by the clearance
//! `g = groove_width − wire_diameter`, so the wire sits anywhere within `±g/2` along the jaw at
//! each of the two contacts `C1`, `C2`, independently (uniform): that shifts the needle along the
//! jaw `z` by their mean and yaws it (about `y`) by their difference over the contact span `c`;
//! the same clearance lets one contact sit up to `g/2` off the contact line, tilting it (about
//! `x`) by up to `g/(2c)`. These residuals follow from the geometry, not from the report's table.
//!
//! **Flat jaw.** The needle keeps its perturbed pose (pressed onto the jaw face). Closing flat
//! jaws on a round wire also rolls it: the jaws shear relative to each other by a small random
//! amount `u` while they close, which rolls the wire about its own axis (the needle's tangent at
//! the grasp point) by `u / (d/2)`, and the contact pivots the needle about the face normal by a
//! small random angle. Both are Gaussian with the standard deviations of [`FlatClosing`].
//!
//! **Outside the region.** A SNAP whose capture fails but which still pinches the needle between
//! its faces holds it in the perturbed pose but unseated, with a fraction of the holding force
//! ([`GraspConfig::unseated_hold_factor`]): such a grasp slips easily. If the needle is not between
//! the jaws at all the grasp misses.
//!
//! Whether the needle is between the jaws at all, and whether a SNAP captures it, is the HAL's
//! geometry alone ([`SnapJaw::capture_region`], [`SnapJaw::settle`], [`SnapJaw::settle_flat`]:
//! the crossing point within the jaw's face, the in-plane rotation within what the open faces
//! squeeze flat); this module adds only the closing noise and the hold strength.

use super::noise::SeededNoise;
use mts_hal::{NeedleFace, SnapJaw, SutureNeedle};
use nalgebra::{Isometry3, Point3, Translation3, UnitQuaternion, Vector3};
use serde::{Deserialize, Serialize};

/// The closing disturbance of a flat jaw (see the module docs).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct FlatClosing {
    /// Standard deviation of the relative shear of the jaw faces while closing, m. 0.1 mm: the
    /// lateral play of a cable-driven needle driver's jaws.
    pub shear_std: f64,
    /// Standard deviation of the pivot of the needle about the face normal, rad. 2°.
    pub pivot_std: f64,
}

impl Default for FlatClosing {
    fn default() -> Self {
        Self {
            shear_std: 0.1e-3,
            pivot_std: 2f64.to_radians(),
        }
    }
}

/// How a jaw grasps and holds the needle.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct GraspConfig {
    /// Jaw angle at or below which the jaws close on the needle's wire, rad.
    pub close_angle: f64,
    /// Jaw angle above which a closed jaw lets go, rad (hysteresis above `close_angle`).
    pub release_angle: f64,
    /// Largest force the grip resists before the needle is pulled out of the jaw, N.
    pub hold_force: f64,
    /// Largest torque about the grasp point the grip resists before the needle rotates in the jaw
    /// (slips), N·m.
    pub hold_torque: f64,
    /// Fraction of `hold_force` and `hold_torque` left when a SNAP jaw pinches the needle without
    /// seating it in the groove.
    pub unseated_hold_factor: f64,
    /// Pose discrepancy this grip lets pass freely when two jaws hold the needle, m: the play
    /// of the wire in the SNAP's groove (the groove is a partial cage: half its clearance over
    /// the wire, 0.15 mm), next to nothing for a flat grip (force closure). Beyond the play the
    /// needle bends between the two grasps and strains both grips ([`handoff_strain`]).
    pub cage_position: f64,
    /// See `cage_position`, rad: the wire's clearance over the contact span (0.3 / 10 mm,
    /// 1.7°).
    pub cage_rotation: f64,
    /// Flexural rigidity `E·I` of the needle's wire, N·m²: 6.4·10⁻³ (stainless steel, E = 200
    /// GPa, 0.9 mm wire).
    #[serde(default = "default_flexural_rigidity")]
    pub flexural_rigidity: f64,
    /// Closing disturbance of a flat jaw (ignored for SNAP).
    pub flat_closing: FlatClosing,
    /// A jaw whose true angle is within this of the wire's contact angle has closed on the
    /// wire, rad (the contact's stiffness stops it there: see `plant::jaw`).
    #[serde(default = "default_contact_tolerance")]
    pub contact_tolerance: f64,
    /// A jaw holding the wire lets go when it opens this far past the wire's contact angle,
    /// rad.
    #[serde(default = "default_release_margin")]
    pub release_margin: f64,
}

fn default_flexural_rigidity() -> f64 {
    200e9 * std::f64::consts::PI * 0.9e-3f64.powi(4) / 64.0
}

fn default_contact_tolerance() -> f64 {
    0.005
}

fn default_release_margin() -> f64 {
    0.04
}

impl GraspConfig {
    /// Defaults for a SNAP jaw: holds 6 N and 0.05 N·m, the groove's play 0.15 mm / 1.7° in
    /// hand-off.
    pub fn snap() -> Self {
        let geometry = SnapJaw::default();
        let clearance = geometry.groove_width - SutureNeedle::default().wire_diameter;
        Self {
            close_angle: 0.02,
            release_angle: 0.08,
            hold_force: 6.0,
            hold_torque: 0.05,
            unseated_hold_factor: 0.25,
            cage_position: 0.5 * clearance,
            cage_rotation: clearance / geometry.contact_span,
            flexural_rigidity: default_flexural_rigidity(),
            flat_closing: FlatClosing::default(),
            contact_tolerance: default_contact_tolerance(),
            release_margin: default_release_margin(),
        }
    }

    /// Defaults for a flat jaw (no SNAP): holds 3 N and 0.015 N·m by friction; force closure
    /// (0.02 mm / 0.2° of play).
    pub fn flat() -> Self {
        Self {
            hold_force: 3.0,
            hold_torque: 0.015,
            cage_position: 0.02e-3,
            cage_rotation: 0.2f64.to_radians(),
            ..Self::snap()
        }
    }

    pub(crate) fn is_valid(&self) -> bool {
        let f = [
            self.close_angle,
            self.release_angle,
            self.hold_force,
            self.hold_torque,
            self.unseated_hold_factor,
            self.cage_position,
            self.cage_rotation,
            self.flexural_rigidity,
            self.flat_closing.shear_std,
            self.flat_closing.pivot_std,
            self.contact_tolerance,
            self.release_margin,
        ];
        f.iter().all(|v| v.is_finite())
            && self.release_angle >= self.close_angle
            && self.hold_force > 0.0
            && self.hold_torque > 0.0
            && self.cage_position > 0.0
            && self.cage_rotation > 0.0
            && self.flexural_rigidity > 0.0
            && self.contact_tolerance >= 0.0
            && self.release_margin > 0.0
    }
}

/// Why closing a jaw did not grasp the needle.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub enum MissReason {
    /// The needle is not between the jaws (too far, beyond the jaw's width or length, or past its
    /// ends).
    NotBetweenJaws,
    /// The needle crosses the jaw at too large an angle.
    TooSkewed,
}

/// The result of closing a jaw on the needle.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(crate) struct GraspResult {
    pub(crate) needle_in_jaw: Isometry3<f64>,
    pub(crate) grasp_s: f64,
    pub(crate) seated: bool,
}

/// Rotation of `pose` by `rot` about the point `about` (both in the jaw frame).
fn rotate_about(
    pose: &Isometry3<f64>,
    about: &Point3<f64>,
    rot: UnitQuaternion<f64>,
) -> Isometry3<f64> {
    Translation3::from(about.coords) * rot * Translation3::from(-about.coords) * pose
}

/// The strain of a needle held by two grips that disagree on its pose by `position` (m) and
/// `rotation` (rad) with grasp points `span` (m) apart: past both grips' play (the cages) the
/// wire bends between the grasps like a cantilever of that length, a force `3EI/L³` per metre
/// and a torque `EI/L` per radian of the excess. Returns `(force N, torque N·m)`.
pub fn handoff_strain(
    a: &GraspConfig,
    b: &GraspConfig,
    position: f64,
    rotation: f64,
    span: f64,
) -> (f64, f64) {
    let ei = a.flexural_rigidity.min(b.flexural_rigidity);
    let l = span.max(2e-3);
    let dp = (position - a.cage_position - b.cage_position).max(0.0);
    let dr = (rotation - a.cage_rotation - b.cage_rotation).max(0.0);
    (3.0 * ei / l.powi(3) * dp, ei / l * dr)
}

/// Where the wire stops a closing jaw: `Some(true)` sunk in the SNAP's groove (the needle is in
/// the capture region), `Some(false)` on the faces (a flat jaw, or a SNAP pinching it outside
/// the groove), `None` if the wire is not between the jaws — the same geometry as [`close_on`].
pub(crate) fn wire_between(
    snap_geometry: &SnapJaw,
    has_snap: bool,
    needle: &SutureNeedle,
    needle_in_jaw: &Isometry3<f64>,
) -> Option<bool> {
    if has_snap && snap_geometry.settle(needle, needle_in_jaw).is_some() {
        return Some(true);
    }
    snap_geometry
        .settle_flat(needle, needle_in_jaw)
        .map(|_| false)
}

/// Closes a jaw on the needle at `needle_in_jaw` (before closing).
pub(crate) fn close_on(
    snap_geometry: &SnapJaw,
    has_snap: bool,
    cfg: &GraspConfig,
    needle: &SutureNeedle,
    needle_in_jaw: &Isometry3<f64>,
    noise: &mut SeededNoise,
) -> Result<GraspResult, MissReason> {
    // read against the face the needle shows the jaw (either rests: `NeedleFace`)
    let local = NeedleFace::of(needle_in_jaw).mirror() * needle_in_jaw;
    let (s, ..) = snap_geometry.perturbation(needle, &local);
    if has_snap {
        if let Some(rest) = snap_geometry.settle(needle, needle_in_jaw) {
            let clearance = (snap_geometry.groove_width - needle.wire_diameter).max(0.0);
            let c = snap_geometry.contact_span;
            let z1 = noise.uniform(0.5 * clearance);
            let z2 = noise.uniform(0.5 * clearance);
            let lift = noise.uniform(0.5 * clearance);
            let grasp = rest * needle.point_at(s);
            let yaw = UnitQuaternion::from_axis_angle(&Vector3::y_axis(), (z1 - z2) / c);
            let tilt = UnitQuaternion::from_axis_angle(&Vector3::x_axis(), lift / c);
            let pose = Translation3::new(0.0, 0.0, 0.5 * (z1 + z2))
                * rotate_about(&rest, &grasp, yaw * tilt);
            return Ok(GraspResult {
                needle_in_jaw: pose,
                grasp_s: s,
                seated: true,
            });
        }
    }
    let Some(flat) = snap_geometry.settle_flat(needle, needle_in_jaw) else {
        let in_plane = snap_geometry.in_plane_rotation(needle, &local);
        return Err(if in_plane.abs() > snap_geometry.max_in_plane() {
            MissReason::TooSkewed
        } else {
            MissReason::NotBetweenJaws
        });
    };
    let pose = if has_snap {
        flat
    } else {
        let fc = &cfg.flat_closing;
        let roll = noise.gauss(fc.shear_std) / (0.5 * needle.wire_diameter);
        let pivot = noise.gauss(fc.pivot_std);
        let frame = flat * needle.frame_at(s);
        let tangent = nalgebra::Unit::new_normalize(frame.rotation * Vector3::x());
        let rot = UnitQuaternion::from_axis_angle(&Vector3::y_axis(), pivot)
            * UnitQuaternion::from_axis_angle(&tangent, roll);
        rotate_about(&flat, &Point3::from(frame.translation.vector), rot)
    };
    Ok(GraspResult {
        needle_in_jaw: pose,
        grasp_s: s,
        seated: !has_snap,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The default needle and jaw, the rest pose at s = 1 and that pose turned by `angle` about
    /// the jaw axis `axis` through the grasp point.
    fn turned(
        axis: nalgebra::Unit<Vector3<f64>>,
        angle: f64,
    ) -> (SutureNeedle, SnapJaw, Isometry3<f64>, Isometry3<f64>) {
        let n = SutureNeedle::default();
        let j = SnapJaw::default();
        let rest = j.needle_in_jaw(&n, 1.0).unwrap();
        let g = rest * n.point_at(1.0);
        let pert = rotate_about(&rest, &g, UnitQuaternion::from_axis_angle(&axis, angle));
        (n, j, rest, pert)
    }

    #[test]
    fn snap_seats_flat_keeps() {
        let (n, j, rest, pert) = turned(Vector3::x_axis(), 0.3);
        let mut noise = SeededNoise::new(1, 1);
        let snap = close_on(&j, true, &GraspConfig::snap(), &n, &pert, &mut noise).unwrap();
        assert!(snap.seated);
        assert!(snap.needle_in_jaw.rotation.angle_to(&rest.rotation) < 0.03);
        let mut cfg = GraspConfig::flat();
        cfg.flat_closing = FlatClosing {
            shear_std: 0.0,
            pivot_std: 0.0,
        };
        let flat = close_on(&j, false, &cfg, &n, &pert, &mut noise).unwrap();
        assert!((flat.needle_in_jaw.rotation.angle_to(&rest.rotation) - 0.3).abs() < 1e-6);
        // far away: missed
        let far = Translation3::new(0.0, 0.0, 0.02) * rest;
        assert_eq!(
            close_on(&j, true, &GraspConfig::snap(), &n, &far, &mut noise).unwrap_err(),
            MissReason::NotBetweenJaws
        );
    }

    #[test]
    fn snap_outside_region_pinches_unseated() {
        // 50° tilt: beyond max_tilt (35°) but still between the faces
        let (n, j, rest, pert) = turned(Vector3::x_axis(), 0.87);
        let mut noise = SeededNoise::new(1, 1);
        let r = close_on(&j, true, &GraspConfig::snap(), &n, &pert, &mut noise).unwrap();
        assert!(!r.seated);
        assert!(r.needle_in_jaw.rotation.angle_to(&rest.rotation) > 0.8);
    }

    #[test]
    fn in_plane_turn_beyond_the_hal_limit_is_too_skewed() {
        // the HAL squeezes in-plane turns up to atan(8/6) = 53.1° flat, for both jaw kinds
        let mut noise = SeededNoise::new(1, 1);
        for snap in [true, false] {
            let (n, j, _, ok) = turned(Vector3::z_axis(), 45f64.to_radians());
            assert!(close_on(&j, snap, &GraspConfig::snap(), &n, &ok, &mut noise).is_ok());
            let (n, j, _, bad) = turned(Vector3::z_axis(), 60f64.to_radians());
            assert_eq!(
                close_on(&j, snap, &GraspConfig::snap(), &n, &bad, &mut noise).unwrap_err(),
                MissReason::TooSkewed
            );
        }
    }
}
