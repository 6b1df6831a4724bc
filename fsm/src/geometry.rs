//! Pose helpers the state machine is built from: interpolation, alignment of the needle plane with
//! the image plane, rotation of a needle about its centre of curvature, arc parameters, and the
//! helical-loop thread estimate. Pure functions on `nalgebra` types, SI units.

use mts_hal::SutureNeedle;
use nalgebra::{Isometry3, Point3, Translation3, Unit, UnitQuaternion, Vector3};

/// Interpolates from `a` to `b` by `f` in [0, 1]: translation linearly, rotation along the
/// shortest geodesic (never panics, also at 180°).
pub fn interpolate(a: &Isometry3<f64>, b: &Isometry3<f64>, f: f64) -> Isometry3<f64> {
    let f = f.clamp(0.0, 1.0);
    let t = a.translation.vector.lerp(&b.translation.vector, f);
    let d = a.rotation.inverse() * b.rotation;
    let mut r = a.rotation * UnitQuaternion::from_scaled_axis(d.scaled_axis() * f);
    r.renormalize();
    Isometry3::from_parts(Translation3::from(t), r)
}

/// A tool pose `f` ∈ [0, 1] of the way from `a` to `b` as a wrist turns a jaw: the position
/// linear, the jaw's direction (`z`) along the great circle from `a`'s to `b`'s, and the turn
/// about the jaw's own axis in proportion. Unlike the geodesic of [`interpolate`], which can
/// swing the jaw far out on the way between two directions near a shaft, the direction stays on
/// the shortest arc between the two: within any cone (under a right angle) that holds both
/// ends. Falls back on the geodesic when the two directions are opposite.
pub fn interpolate_jaw(a: &Isometry3<f64>, b: &Isometry3<f64>, f: f64) -> Isometry3<f64> {
    let f = f.clamp(0.0, 1.0);
    let Some((swing, twist)) = swing_twist(&a.rotation, &b.rotation) else {
        return interpolate(a, b, f);
    };
    let t = a.translation.vector.lerp(&b.translation.vector, f);
    let mut r = UnitQuaternion::from_scaled_axis(swing.scaled_axis() * f)
        * a.rotation
        * UnitQuaternion::from_axis_angle(&Vector3::z_axis(), twist * f);
    r.renormalize();
    Isometry3::from_parts(Translation3::from(t), r)
}

/// The length of [`interpolate_jaw`]'s turn from `a` to `b`, rad: at most its swing of the jaw's
/// direction plus its turn about the jaw (the geodesic angle when it falls back on that).
pub fn jaw_turn_length(a: &UnitQuaternion<f64>, b: &UnitQuaternion<f64>) -> f64 {
    match swing_twist(a, b) {
        Some((swing, twist)) => swing.angle() + twist.abs(),
        None => a.angle_to(b),
    }
}

/// `b = swing · a · Rz(twist)`: the smallest rotation `swing` taking `a`'s `z` onto `b`'s and the
/// turn `twist` (rad, in (−π, π]) about `z` that is left; `None` when the two `z` are opposite.
fn swing_twist(
    a: &UnitQuaternion<f64>,
    b: &UnitQuaternion<f64>,
) -> Option<(UnitQuaternion<f64>, f64)> {
    let (za, zb) = (a * Vector3::z(), b * Vector3::z());
    if za.dot(&zb) < -1.0 + 1e-9 {
        return None;
    }
    let swing = UnitQuaternion::rotation_between(&za, &zb).unwrap_or_else(UnitQuaternion::identity);
    let rest = (swing * a).inverse() * b;
    // `rest` keeps z: a turn about it
    let q = rest.quaternion();
    let twist = 2.0 * q.imag().z.atan2(q.w);
    let twist = if twist > std::f64::consts::PI {
        twist - std::f64::consts::TAU
    } else if twist <= -std::f64::consts::PI {
        twist + std::f64::consts::TAU
    } else {
        twist
    };
    Some((swing, twist))
}

/// Distance between two poses: (translation in m, rotation angle in rad).
pub fn pose_error(a: &Isometry3<f64>, b: &Isometry3<f64>) -> (f64, f64) {
    (
        (a.translation.vector - b.translation.vector).norm(),
        a.rotation.angle_to(&b.rotation),
    )
}

/// Blends `prior` towards `measured` with `gain` in [0, 1] (0 keeps the prior, 1 takes the
/// measurement), translation and rotation alike.
pub fn blend(prior: &Isometry3<f64>, measured: &Isometry3<f64>, gain: f64) -> Isometry3<f64> {
    interpolate(prior, measured, gain)
}

/// The smallest world rotation that turns the needle plane parallel to the image plane: it takes
/// the needle normal (`z` of `needle_in_world`) onto `±view_axis` (whichever sign is nearer),
/// applied about the centre of curvature. Returns the new needle pose.
pub fn align_with_image_plane(
    needle_in_world: &Isometry3<f64>,
    view_axis: &Vector3<f64>,
) -> Isometry3<f64> {
    let n = needle_in_world.rotation * Vector3::z();
    let mut target = view_axis.normalize();
    if n.dot(&target) < 0.0 {
        target = -target;
    }
    let rot = UnitQuaternion::rotation_between(&n, &target).unwrap_or_else(|| {
        // n = −target cannot happen after the sign choice; identity when n = target
        UnitQuaternion::identity()
    });
    Isometry3::from_parts(needle_in_world.translation, rot * needle_in_world.rotation)
}

/// The needle pose after rotating it about its own centre of curvature and plane normal by `phi`
/// (rad, positive = tip first). Every material point at arc parameter `s` moves to where `s + phi`
/// was.
pub fn rotate_about_centre(needle_in_world: &Isometry3<f64>, phi: f64) -> Isometry3<f64> {
    needle_in_world * UnitQuaternion::from_axis_angle(&Vector3::z_axis(), phi)
}

/// Arc parameter (rad, in (−π, π]) of the needle point nearest `point`, and the point's distance
/// from the needle's circle (m). The arc runs from `s = 0` (`N_S`) to `s = arc_angle` (`N_T`).
pub fn arc_parameter(
    needle: &SutureNeedle,
    needle_in_world: &Isometry3<f64>,
    point: &Point3<f64>,
) -> (f64, f64) {
    let p = needle_in_world.inverse() * point;
    let rho = (p.x * p.x + p.y * p.y).sqrt();
    let s = p.y.atan2(p.x);
    let dist = ((rho - needle.radius).powi(2) + p.z * p.z).sqrt();
    (s, dist)
}

/// Length of one turn of a helix of radius `radius` and pitch `pitch` (m): the report's
/// conservative estimate of the thread one throw uses, √((2πr)² + w²).
pub fn helix_turn_length(radius: f64, pitch: f64) -> f64 {
    ((std::f64::consts::TAU * radius).powi(2) + pitch * pitch).sqrt()
}

/// `n + 1` tip poses along the needle's natural arc from `tip` (radius `radius`, m), `step` m of
/// arc apart: the tip turning about its plane normal around the centre at `tip · (0, r, 0)`.
/// The first pose is `tip`.
pub fn natural_arc(tip: &Isometry3<f64>, radius: f64, step: f64, n: usize) -> Vec<Isometry3<f64>> {
    let centre = tip * Point3::new(0.0, radius, 0.0);
    let axis = tip.rotation * Vector3::z_axis();
    let dphi = step / radius;
    (0..=n)
        .map(|k| {
            let rot = UnitQuaternion::from_axis_angle(&axis, dphi * k as f64);
            let about =
                Translation3::from(centre.coords) * rot * Translation3::from(-centre.coords);
            let mut x = about * tip;
            x.rotation.renormalize();
            x
        })
        .collect()
}

/// `pose` moved by `distance` along its own `axis` (a unit vector in the pose's frame).
pub fn offset_along(pose: &Isometry3<f64>, axis: &Vector3<f64>, distance: f64) -> Isometry3<f64> {
    pose * Translation3::from(axis * distance)
}

/// Way-points that turn a tool at `at` back through the orientations of `history` (oldest
/// first) in reverse, ending on the oldest: each kept orientation at most `step` rad (plus one of
/// the history's own steps) from the one before, so that every leg, taken the short way round,
/// goes the way the history came. Positions stay at `at`'s. The first way-point is `at`.
pub fn unwinding_waypoints(
    at: &Isometry3<f64>,
    history: &[Isometry3<f64>],
    step: f64,
) -> Vec<Isometry3<f64>> {
    let mut out = vec![*at];
    for (k, goal) in history.iter().rev().enumerate() {
        let kept = out.last().map(|w| w.rotation).unwrap_or(at.rotation);
        if kept.angle_to(&goal.rotation) >= step || k + 1 == history.len() {
            out.push(Isometry3::from_parts(at.translation, goal.rotation));
        }
    }
    out
}

/// A unit vector, or `None` for a (near) zero one.
pub fn unit(v: &Vector3<f64>) -> Option<Unit<Vector3<f64>>> {
    Unit::try_new(*v, 1e-12)
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::f64::consts::PI;

    #[test]
    fn a_jaw_turned_as_a_wrist_turns_it_stays_near_the_shaft() {
        // two jaw poses 55° and 60° off a shaft along z (found by a random search over pairs
        // within 60°): the geodesic between them swings the jaw out past 80°, the wrist's path
        // keeps it within the two ends' cone
        let shaft = Vector3::z();
        let pose = |round: f64, off: f64, about: f64, x: f64| {
            let r = UnitQuaternion::from_axis_angle(&Vector3::z_axis(), round.to_radians())
                * UnitQuaternion::from_axis_angle(&Vector3::x_axis(), off.to_radians())
                * UnitQuaternion::from_axis_angle(&Vector3::z_axis(), about.to_radians());
            Isometry3::from_parts(Translation3::new(x, 0.0, 0.1), r)
        };
        let a = pose(-77.07, 55.28, 27.79, 0.0);
        let b = pose(161.36, 59.59, -55.64, 0.01);
        let bend = |p: &Isometry3<f64>| (p.rotation * Vector3::z()).angle(&shaft).to_degrees();
        let worst = |f: &dyn Fn(f64) -> Isometry3<f64>| {
            (0..=50)
                .map(|k| bend(&f(k as f64 / 50.0)))
                .fold(0.0, f64::max)
        };
        let geodesic = worst(&|t| interpolate(&a, &b, t));
        let wrist = worst(&|t| interpolate_jaw(&a, &b, t));
        assert!(geodesic > 80.0, "geodesic {geodesic:.1}°");
        assert!(wrist <= 60.0, "wrist {wrist:.1}°");
        // both end where they should
        assert!(interpolate_jaw(&a, &b, 0.0).rotation.angle_to(&a.rotation) < 1e-9);
        let end = interpolate_jaw(&a, &b, 1.0);
        assert!(end.rotation.angle_to(&b.rotation) < 1e-9);
        assert!((end.translation.vector - b.translation.vector).norm() < 1e-12);
        assert!(
            jaw_turn_length(&a.rotation, &b.rotation) >= a.rotation.angle_to(&b.rotation) - 1e-12
        );
    }

    #[test]
    fn unwinding_goes_back_the_way_the_history_turned() {
        // a turn of 240° about z in 8° steps: the short way back would be +120°
        let history: Vec<Isometry3<f64>> = (0..=30)
            .map(|k| {
                Isometry3::from_parts(
                    Translation3::new(0.0, 0.0, k as f64 * 1e-3),
                    UnitQuaternion::from_axis_angle(
                        &Vector3::z_axis(),
                        (8.0 * k as f64).to_radians(),
                    ),
                )
            })
            .collect();
        let at = Isometry3::from_parts(Translation3::new(0.05, 0.0, 0.0), history[30].rotation);
        let w = unwinding_waypoints(&at, &history, 0.2);
        assert_eq!(w[0], at);
        assert!(w.iter().all(|p| p.translation == at.translation));
        let last = w.last().expect("way-points");
        assert!(last.rotation.angle_to(&history[0].rotation) < 1e-12);
        // each leg is short, and summed about z (signed) the legs turn back by 240°
        let mut turned = 0.0;
        for pair in w.windows(2) {
            let d = pair[0].rotation.rotation_to(&pair[1].rotation);
            assert!(d.angle() < 0.2 + 8f64.to_radians() + 1e-9, "{}", d.angle());
            turned += d.scaled_axis().z;
        }
        assert!(
            (turned + 240f64.to_radians()).abs() < 1e-9,
            "{}",
            turned.to_degrees()
        );
        // nothing to unwind: only the start
        assert_eq!(unwinding_waypoints(&at, &[], 0.2), vec![at]);
    }

    #[test]
    fn interpolation_ends_and_half_turn() {
        let a = Isometry3::identity();
        let b = Isometry3::from_parts(
            Translation3::new(0.02, 0.0, -0.01),
            UnitQuaternion::from_axis_angle(&Vector3::x_axis(), PI),
        );
        let m = interpolate(&a, &b, 0.5);
        assert!((m.translation.vector - Vector3::new(0.01, 0.0, -0.005)).norm() < 1e-12);
        assert!((m.rotation.angle() - PI / 2.0).abs() < 1e-9);
        let e = interpolate(&a, &b, 1.0);
        assert!(pose_error(&e, &b).0 < 1e-12 && pose_error(&e, &b).1 < 1e-9);
    }

    #[test]
    fn alignment_puts_normal_on_view_axis_and_keeps_centre() {
        let n = Isometry3::from_parts(
            Translation3::new(0.01, 0.02, 0.2),
            UnitQuaternion::from_euler_angles(0.4, -0.3, 1.0),
        );
        let a = align_with_image_plane(&n, &Vector3::z());
        let z = a.rotation * Vector3::z();
        assert!(z.cross(&Vector3::z()).norm() < 1e-9, "normal {z}");
        assert_eq!(a.translation, n.translation);
        // the smallest rotation: no more than the angle between the normal and the axis
        let before = (n.rotation * Vector3::z()).angle(&Vector3::z());
        assert!(a.rotation.angle_to(&n.rotation) <= before.min(PI - before) + 1e-9);
    }

    #[test]
    fn rotation_about_centre_moves_points_along_the_arc() {
        let needle = SutureNeedle::default();
        let n = Isometry3::from_parts(
            Translation3::new(0.0, 0.01, 0.15),
            UnitQuaternion::from_euler_angles(0.2, 0.1, -0.5),
        );
        let phi = 0.3;
        let r = rotate_about_centre(&n, phi);
        let moved = r * needle.point_at(0.5);
        let expected = n * needle.point_at(0.8);
        assert!((moved - expected).norm() < 1e-12);
        let (s, d) = arc_parameter(&needle, &n, &expected);
        assert!((s - 0.8).abs() < 1e-9 && d < 1e-12);
    }

    #[test]
    fn helix_length_by_hand() {
        // r = 16.55 mm, w = 3 mm: sqrt((2π·16.55)² + 9) mm = 104.03 mm
        let l = helix_turn_length(0.01655, 0.003);
        assert!((l - 0.104_03).abs() < 1e-4, "{l}");
    }
}
