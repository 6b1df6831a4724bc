//! Camera-to-robot registration as a lab does it: a coloured bead on each instrument's jaw tip
//! (green on the right arm, blue on the left), each arm driven to a few poses around its start,
//! the bead found in both images and triangulated with the *estimated* stereo calibration, and a
//! rigid point registration (Kabsch) between the triangulated beads (left camera frame) and where
//! each arm reports its bead (its measured tool-tip pose, the tool's jaw offset and the bead's
//! place on the jaw, from the tool's drawing).
//!
//! What the fit absorbs is what a lab's does: the arm's reported-pose error at those poses, the
//! calibration's error, the bead's centroid offset from its centre in the images. The beads are
//! in the scene only during the procedure, which runs before the needle is loaded (no needle or
//! thread in its frames: [`crate::run::bridge::SceneBridge::markers`]).

use super::calibration::triangulate;
use super::trial::RunError;
use crate::render::{Material, ToolShape};
use mts_fsm::Manipulator;
use mts_hal::{HalError, Image, StereoCalibration, StereoCamera, StereoFrame};
use nalgebra::{Isometry3, Matrix3, Point2, Point3, Translation3, UnitQuaternion, Vector3};
use std::time::Duration;

/// One step of the simulation, given both arms.
type Tick<'a> =
    dyn FnMut(&mut [&mut dyn Manipulator<Error = HalError>; 2]) -> Result<(), RunError> + 'a;

/// The bead's centre in the jaw frame (just past the jaw tips), m.
pub const MARKER_IN_JAW: [f64; 3] = [0.0, 0.0, 0.0135];

/// Half the bead's side (a 3 mm cube), m.
pub const MARKER_HALF_SIDE: f64 = 1.5e-3;

/// The bead's paint on arm `arm` (0 = right: green, else left: blue), matte.
pub fn marker_material(arm: usize) -> Material {
    if arm == 0 {
        Material::new([0.08, 0.85, 0.12], 0.0, 1.0)
    } else {
        Material::new([0.10, 0.25, 0.95], 0.0, 1.0)
    }
}

/// The bead of arm `arm` on a jaw at `jaw_in_world`.
pub fn marker_shape(arm: usize, jaw_in_world: &Isometry3<f64>) -> ToolShape {
    let [x, y, z] = MARKER_IN_JAW;
    ToolShape::Cuboid {
        pose: jaw_in_world * Isometry3::translation(x, y, z),
        half_extents: Vector3::repeat(MARKER_HALF_SIDE),
        material: marker_material(arm),
    }
}

/// Whether an RGB pixel has the hue of bead `arm` (saturated green or blue).
fn is_marker(p: &[u8], arm: usize) -> bool {
    let (r, g, b) = (p[0] as i32, p[1] as i32, p[2] as i32);
    if arm == 0 {
        g > 70 && g > r + 40 && g > b + 40
    } else {
        b > 70 && b > r + 50 && b > g + 25
    }
}

/// Every connected blob of bead `arm`'s colour in `img` of at least `min_pixels`: their
/// centroids, px (empty for a malformed image).
pub fn find_markers(img: &Image, arm: usize, min_pixels: usize) -> Vec<Point2<f64>> {
    let (w, h) = (img.width as usize, img.height as usize);
    let mut found = Vec::new();
    if !img.is_well_formed() {
        return found;
    }
    let mut seen = vec![false; w * h];
    let mut stack = Vec::new();
    for start in 0..w * h {
        if seen[start] || !is_marker(&img.data[3 * start..3 * start + 3], arm) {
            continue;
        }
        // flood fill (4-connected) of this blob
        seen[start] = true;
        stack.push(start);
        let (mut n, mut su, mut sv) = (0usize, 0.0, 0.0);
        while let Some(i) = stack.pop() {
            let (u, v) = (i % w, i / w);
            n += 1;
            su += u as f64;
            sv += v as f64;
            let mut visit = |j: usize| {
                if !seen[j] && is_marker(&img.data[3 * j..3 * j + 3], arm) {
                    seen[j] = true;
                    stack.push(j);
                }
            };
            if u > 0 {
                visit(i - 1);
            }
            if u + 1 < w {
                visit(i + 1);
            }
            if v > 0 {
                visit(i - w);
            }
            if v + 1 < h {
                visit(i + w);
            }
        }
        if n >= min_pixels {
            found.push(Point2::new(su / n as f64, sv / n as f64));
        }
    }
    found
}

/// Largest reprojection error of a triangulated left/right blob pair for it to be one point,
/// px.
pub const PAIR_REPROJECTION_PX: f64 = 2.0;

/// Every left/right pairing of `left` and `right` blobs (px) that triangulates, with the
/// estimated calibration, to a point in front of both cameras that reprojects within
/// [`PAIR_REPROJECTION_PX`] in both images: the 3-D candidates of a bead, left camera frame, m.
fn bead_candidates(
    calibration: &StereoCalibration,
    left: &[Point2<f64>],
    right: &[Point2<f64>],
) -> Vec<Point3<f64>> {
    let mut out = Vec::new();
    for l in left {
        for r in right {
            let Ok(p) = triangulate(calibration, &[*l], &[*r]) else {
                continue;
            };
            let p = p[0];
            let (Some(lp), Some(rp)) = (
                calibration.left.project(&p),
                calibration.right.project(&(calibration.left_in_right * p)),
            ) else {
                continue;
            };
            if (lp - l).norm() <= PAIR_REPROJECTION_PX && (rp - r).norm() <= PAIR_REPROJECTION_PX {
                out.push(p);
            }
        }
    }
    out
}

/// Other poses that must see a candidate at the distance the arm reports before it is taken
/// for the bead: one agreeing pose can be chance (two static blobs at the right distance).
pub const MIN_CORROBORATING_POSES: usize = 2;

/// Per pose, the bead among `candidates[k]` (camera frame) that moves as the arm says its bead
/// moved (`reported[k]`, base frame): a rigid transform keeps distances, so the true bead's
/// distance to the bead at another pose is the reported one, within `tolerance` (m); clutter of
/// the bead's colour does not move, or not so. Each candidate is scored by the poses at which
/// some candidate is at the reported distance from it, and the best scored is taken (the first
/// of equals) if at least [`MIN_CORROBORATING_POSES`] other poses agree with it; `None` for a
/// pose with no candidate, or none so corroborated (seed 7069 of the random scenarios: the left
/// bead out of the right camera's view at 12 of 16 poses, and a static blob of its colour, the
/// only candidate there, was taken for it at all of them).
fn moving_with_the_arm(
    candidates: &[Vec<Point3<f64>>],
    reported: &[Point3<f64>],
    tolerance: f64,
) -> Vec<Option<Point3<f64>>> {
    candidates
        .iter()
        .enumerate()
        .map(|(k, list)| {
            let score = |c: &Point3<f64>| {
                (0..candidates.len())
                    .filter(|&j| j != k)
                    .filter(|&j| {
                        let d = (reported[k] - reported[j]).norm();
                        candidates[j]
                            .iter()
                            .any(|o| ((c - o).norm() - d).abs() <= tolerance)
                    })
                    .count()
            };
            let mut best: Option<(usize, Point3<f64>)> = None;
            for c in list {
                let sc = score(c);
                if sc >= MIN_CORROBORATING_POSES && best.is_none_or(|(b, _)| sc > b) {
                    best = Some((sc, *c));
                }
            }
            best.map(|(_, c)| c)
        })
        .collect()
}

/// The rigid transform `T` minimising `Σ |T a_k − b_k|²` (Kabsch) and its RMS residual, m;
/// `None` for fewer than three pairs, lists of different lengths or a degenerate (collinear)
/// set.
pub fn rigid_fit(a: &[Point3<f64>], b: &[Point3<f64>]) -> Option<(Isometry3<f64>, f64)> {
    if a.len() != b.len() || a.len() < 3 {
        return None;
    }
    let n = a.len() as f64;
    let ca = a.iter().fold(Vector3::zeros(), |s, p| s + p.coords) / n;
    let cb = b.iter().fold(Vector3::zeros(), |s, p| s + p.coords) / n;
    let mut h = Matrix3::zeros();
    for (p, q) in a.iter().zip(b) {
        h += (p.coords - ca) * (q.coords - cb).transpose();
    }
    let svd = h.svd(true, true);
    let (u, v_t) = (svd.u?, svd.v_t?);
    // two tiny singular values: the points are collinear, the rotation about them is free
    let mut s = svd.singular_values.as_slice().to_vec();
    s.sort_by(|x, y| y.total_cmp(x));
    if s[1] < 1e-9 * s[0].max(1e-300) {
        return None;
    }
    let v = v_t.transpose();
    let d = (v * u.transpose()).determinant().signum();
    let r = v * Matrix3::from_diagonal(&Vector3::new(1.0, 1.0, d)) * u.transpose();
    let rotation = UnitQuaternion::from_matrix(&r);
    let t = cb - rotation * ca;
    let iso = Isometry3::from_parts(Translation3::from(t), rotation);
    let ss: f64 = a
        .iter()
        .zip(b)
        .map(|(p, q)| (iso * p - q).norm_squared())
        .sum();
    Some((iso, (ss / n).sqrt()))
}

/// Largest residual of a bead that agrees with a fit, m: the arm's reported-pose error varies
/// by about a millimetre across the registration box on the report profile, while a bead
/// taken for another blob of its colour (or a left and right blob that are not the same
/// bead) lands centimetres off.
pub const CONSENSUS_TOLERANCE: f64 = 2.5e-3;

/// A robust [`rigid_fit`]: first the largest set of pairs that one rigid transform explains
/// within [`CONSENSUS_TOLERANCE`] (every three pairs are tried as the seed of a fit, as a lab
/// drops poses whose bead was mistaken), then, one at a time while more than `keep` pairs are
/// left, a pair whose residual is over three times the median and over 0.3 mm (a bead half
/// hidden by the needle or the other jaw: its centroid is off). The pairs kept are left in
/// `a` and `b`. `None` if fewer than `keep.max(3)` pairs agree, or the fit is degenerate.
pub fn robust_fit(
    a: &mut Vec<Point3<f64>>,
    b: &mut Vec<Point3<f64>>,
    keep: usize,
) -> Option<(Isometry3<f64>, f64)> {
    let keep = keep.max(3);
    if a.len() != b.len() || a.len() < keep {
        return None;
    }
    let agree = |fit: &Isometry3<f64>| -> Vec<usize> {
        (0..a.len())
            .filter(|&k| (fit * a[k] - b[k]).norm() <= CONSENSUS_TOLERANCE)
            .collect()
    };
    let n = a.len();
    let mut best: Vec<usize> = Vec::new();
    for i in 0..n {
        for j in i + 1..n {
            for k in j + 1..n {
                let Some((fit, _)) = rigid_fit(&[a[i], a[j], a[k]], &[b[i], b[j], b[k]]) else {
                    continue;
                };
                let set = agree(&fit);
                if set.len() > best.len() {
                    best = set;
                }
            }
        }
    }
    // the consensus set refitted until it is stable (a refit may take in or leave out a pair)
    for _ in 0..3 {
        let (pa, pb): (Vec<_>, Vec<_>) = best.iter().map(|&k| (a[k], b[k])).unzip();
        let Some((fit, _)) = rigid_fit(&pa, &pb) else {
            break;
        };
        let set = agree(&fit);
        if set == best || set.len() < keep {
            break;
        }
        best = set;
    }
    if best.len() < keep {
        return None;
    }
    *a = best.iter().map(|&k| a[k]).collect();
    *b = best.iter().map(|&k| b[k]).collect();
    loop {
        let (fit, rms) = rigid_fit(a, b)?;
        if a.len() <= keep {
            return Some((fit, rms));
        }
        let res: Vec<f64> = a
            .iter()
            .zip(b.iter())
            .map(|(p, q)| (fit * p - q).norm())
            .collect();
        let mut sorted = res.clone();
        sorted.sort_by(f64::total_cmp);
        let median = sorted[sorted.len() / 2];
        let (worst, &r) = res.iter().enumerate().max_by(|x, y| x.1.total_cmp(y.1))?;
        if r <= (3.0 * median).max(0.3e-3) {
            return Some((fit, rms));
        }
        a.remove(worst);
        b.remove(worst);
    }
}

/// The poses the arms visit: each a shift of the tool tip in its base frame and a turn about the
/// tip in the tool frame, from the arm's start.
#[derive(Debug, Clone, PartialEq)]
pub struct RegistrationPlan {
    /// `(shift in base, m; rotation vector in the tool frame, rad)` per pose.
    pub poses: Vec<(Vector3<f64>, Vector3<f64>)>,
    /// Tip speed between poses, m/s.
    pub speed: f64,
    /// Turn rate between poses, rad/s.
    pub angular_speed: f64,
    /// Wait at each pose before the frame is taken, s.
    pub settle: f64,
    /// Poses visited only when an arm's bead was seen at fewer than `min_poses` of `poses`
    /// (hidden by a shaft, the other arm, or turned away), or fewer than that agree on one
    /// rigid transform (a bead half hidden, or mistaken), same form.
    pub extra_poses: Vec<(Vector3<f64>, Vector3<f64>)>,
    /// Fewest poses at which an arm's bead must be seen.
    pub min_poses: usize,
    /// Period of the streamed set points (the lab's control period), s.
    pub period: f64,
}

impl RegistrationPlan {
    /// The corners of a 20 × 16 × 12 mm box around the start, each with a turn of 8° about one
    /// of the tool's lateral axes; if a bead is seen at fewer than 5 of them, the corners of a
    /// box twice as large, each with a roll of ±30° or ±60° about the shaft; 20 mm/s, 0.3 s
    /// settle, set points every 10 ms.
    pub fn lab_default() -> Self {
        let a = 8f64.to_radians();
        let mut poses = Vec::new();
        for (k, (sx, sy, sz)) in [
            (-1.0, -1.0, -1.0),
            (1.0, -1.0, 1.0),
            (1.0, 1.0, -1.0),
            (-1.0, 1.0, 1.0),
            (-1.0, -1.0, 1.0),
            (1.0, -1.0, -1.0),
            (1.0, 1.0, 1.0),
            (-1.0, 1.0, -1.0),
        ]
        .into_iter()
        .enumerate()
        {
            let turn = match k % 4 {
                0 => Vector3::new(a, 0.0, 0.0),
                1 => Vector3::new(0.0, a, 0.0),
                2 => Vector3::new(-a, 0.0, 0.0),
                _ => Vector3::new(0.0, -a, 0.0),
            };
            poses.push((Vector3::new(0.010 * sx, 0.008 * sy, 0.006 * sz), turn));
        }
        // the extra round: the box twice as large, each corner with a roll of the tool about
        // its shaft (±30°, ±60°) that turns the bead round the shaft
        let extra_poses = poses
            .iter()
            .enumerate()
            .map(|(k, (shift, _))| {
                let roll = [30.0, -30.0, 60.0, -60.0][k % 4] * std::f64::consts::PI / 180.0;
                (-2.0 * shift, Vector3::new(0.0, 0.0, roll))
            })
            .collect();
        Self {
            poses,
            extra_poses,
            speed: 0.02,
            angular_speed: 0.5,
            settle: 0.3,
            min_poses: 5,
            period: 0.01,
        }
    }
}

/// The registration of the left camera to both arms as the procedure estimated it.
#[derive(Debug, Clone, PartialEq)]
pub struct RegistrationEstimate {
    /// Estimated `left_camera_in_base` per arm (the left camera of the *estimated* calibration).
    pub left_camera_in_base: [Isometry3<f64>; 2],
    /// RMS residual of each arm's rigid fit, m.
    pub rms: [f64; 2],
    /// Poses at which each arm's bead was seen in both images.
    pub poses_seen: [usize; 2],
}

/// Streams both arms from their current set points to `goals` along straight lines (tip) and
/// shortest turns, then holds them for `settle` s; `tick` moves the lab on by one period.
fn move_both(
    arms: &mut [&mut dyn Manipulator<Error = HalError>; 2],
    from: &[Isometry3<f64>; 2],
    goals: &[Isometry3<f64>; 2],
    plan: &RegistrationPlan,
    tick: &mut Tick<'_>,
) -> Result<(), RunError> {
    let mut duration: f64 = 0.1;
    for (f, g) in from.iter().zip(goals) {
        let d = (g.translation.vector - f.translation.vector).norm();
        let a = f.rotation.angle_to(&g.rotation);
        duration = duration.max(d / plan.speed).max(a / plan.angular_speed);
    }
    let steps = (duration / plan.period).ceil() as usize;
    let hold = (plan.settle / plan.period).ceil() as usize;
    for k in 1..=steps + hold {
        let s = (k as f64 / steps as f64).min(1.0);
        for (i, arm) in arms.iter_mut().enumerate() {
            let pose = from[i].lerp_slerp(&goals[i], s);
            arm.servo_cp(&pose).map_err(|error| RunError::Arm {
                arm: super::arm_name(i),
                error,
            })?;
        }
        tick(arms)?;
    }
    Ok(())
}

/// One arm's bead per pose where it was told from clutter: the pose's reported bead (base
/// frame) and the bead triangulated from `blobs` (`[left, right]` images, a list a pose) in the
/// camera, for the poses whose candidate moved with the arm. The bead is what moves with the
/// arm: clutter of its colour stays where it is, or moves otherwise (a blob the instrument
/// passes over).
fn beads_seen(
    calibration: &StereoCalibration,
    blobs: &[Vec<Vec<Point2<f64>>>; 2],
    reported: &[Point3<f64>],
) -> (Vec<Point3<f64>>, Vec<Point3<f64>>) {
    let candidates: Vec<Vec<Point3<f64>>> = blobs[0]
        .iter()
        .zip(&blobs[1])
        .map(|(l, r)| bead_candidates(calibration, l, r))
        .collect();
    let beads = moving_with_the_arm(&candidates, reported, CONSENSUS_TOLERANCE);
    let mut in_base = Vec::new();
    let mut in_camera = Vec::new();
    for (at, bead) in reported.iter().zip(beads) {
        if let Some(p) = bead {
            in_base.push(*at);
            in_camera.push(p);
        }
    }
    (in_base, in_camera)
}

/// Runs the registration procedure (see the module docs) on both arms: `camera` must show the
/// beads; `calibration` is the estimated stereo calibration; `marker_in_tip` is each bead in its
/// arm's tool-tip frame (the tool's jaw offset × [`MARKER_IN_JAW`]); `tick` moves the lab on by
/// one period of `plan.period` s. The arms end where they started.
///
/// # Errors
/// [`RunError::Arm`] if an arm fails, [`RunError::Registration`] if a bead is seen at fewer than
/// `plan.min_poses` poses or the fit is degenerate.
pub fn register<C: StereoCamera>(
    arms: &mut [&mut dyn Manipulator<Error = HalError>; 2],
    camera: &mut C,
    calibration: &StereoCalibration,
    marker_in_tip: &[Isometry3<f64>; 2],
    plan: &RegistrationPlan,
    clock: &dyn mts_hal::Clock,
    tick: &mut Tick<'_>,
) -> Result<RegistrationEstimate, RunError> {
    let arm_err = |i: usize| {
        move |error| RunError::Arm {
            arm: super::arm_name(i),
            error,
        }
    };
    let mut start = [Isometry3::identity(); 2];
    for (i, arm) in arms.iter_mut().enumerate() {
        start[i] = arm.measured_cp().map_err(arm_err(i))?.tip_in_base;
    }
    // per arm and pose: where the arm reports its bead, and the blobs of its colour in each image
    let mut reported: [Vec<Point3<f64>>; 2] = [Vec::new(), Vec::new()];
    let mut blobs: [[Vec<Vec<Point2<f64>>>; 2]; 2] = Default::default();
    let mut frame = StereoFrame::default();
    let mut current = start;
    let mut visited = 0;
    for (round, poses) in [&plan.poses, &plan.extra_poses].into_iter().enumerate() {
        // the extra poses only when a bead was seen at too few of the first, or too few of
        // those agree on one rigid transform
        if round > 0
            && (0..2).all(|i| {
                let (mut b, mut c) = beads_seen(calibration, &blobs[i], &reported[i]);
                robust_fit(&mut b, &mut c, plan.min_poses).is_some()
            })
        {
            break;
        }
        visited += poses.len();
        for (shift, turn) in poses {
            let goals = [0, 1].map(|i| {
                let mut g = start[i] * UnitQuaternion::from_scaled_axis(*turn);
                g.translation.vector += shift;
                g
            });
            move_both(arms, &current, &goals, plan, tick)?;
            current = goals;
            // a frame exposed after the arms came to rest (it arrives a latency later)
            let rest = clock.now() - Duration::from_secs_f64(plan.settle.min(0.1));
            loop {
                camera
                    .capture_into(&mut frame)
                    .map_err(|e| RunError::Registration(format!("camera: {e}")))?;
                if frame.timestamp >= rest {
                    break;
                }
                for (i, arm) in arms.iter_mut().enumerate() {
                    arm.servo_cp(&goals[i]).map_err(arm_err(i))?;
                }
                tick(arms)?;
            }
            for (i, arm) in arms.iter_mut().enumerate() {
                let tip = arm.measured_cp().map_err(arm_err(i))?.tip_in_base;
                reported[i].push(Point3::from((tip * marker_in_tip[i]).translation.vector));
                blobs[i][0].push(find_markers(&frame.left, i, 12));
                blobs[i][1].push(find_markers(&frame.right, i, 12));
            }
        }
    }
    move_both(arms, &current, &start, plan, tick)?;
    let [(b0, c0), (b1, c1)] = [0, 1].map(|i| beads_seen(calibration, &blobs[i], &reported[i]));
    let mut in_base = [b0, b1];
    let mut in_camera = [c0, c1];
    let mut out = RegistrationEstimate {
        left_camera_in_base: [Isometry3::identity(); 2],
        rms: [0.0; 2],
        poses_seen: [in_base[0].len(), in_base[1].len()],
    };
    for (i, (base, camera)) in in_base.iter_mut().zip(in_camera.iter_mut()).enumerate() {
        if base.len() < plan.min_poses {
            return Err(RunError::Registration(format!(
                "arm {i}'s bead seen at {} of {visited} poses ({} needed)",
                base.len(),
                plan.min_poses
            )));
        }
        let seen = base.len();
        let (base_in_camera, rms) = robust_fit(base, camera, plan.min_poses).ok_or_else(|| {
            RunError::Registration(format!(
                "arm {i}: the bead positions of fewer than {} of the {seen} poses agree within \
                 {:.1} mm on one rigid transform (beads mistaken, or degenerate poses)",
                plan.min_poses,
                CONSENSUS_TOLERANCE * 1e3
            ))
        })?;
        out.poses_seen[i] = base.len();
        out.left_camera_in_base[i] = base_in_camera.inverse();
        out.rms[i] = rms;
    }
    Ok(out)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_bead_is_the_candidate_that_moves_as_the_arm_says() {
        // the arm's bead at five poses (base frame), seen through a camera 0.3 m away; at every
        // pose a static blob of the bead's colour, and at one pose a second, wandering one
        let base_in_camera =
            Isometry3::new(Vector3::new(0.01, -0.02, 0.3), Vector3::new(0.4, -0.2, 0.1));
        let reported: Vec<Point3<f64>> = [
            [0.0, 0.0, 0.0],
            [0.010, 0.008, 0.006],
            [-0.010, 0.008, -0.006],
            [0.010, -0.008, -0.006],
            [-0.010, -0.008, 0.006],
        ]
        .iter()
        .map(|p| Point3::new(p[0], p[1], p[2]))
        .collect();
        let clutter = Point3::new(0.03, 0.02, 0.32);
        let mut candidates: Vec<Vec<Point3<f64>>> = reported
            .iter()
            .map(|p| vec![clutter, base_in_camera * p])
            .collect();
        candidates[2].insert(0, Point3::new(-0.02, 0.01, 0.29));
        let beads = moving_with_the_arm(&candidates, &reported, CONSENSUS_TOLERANCE);
        for (k, b) in beads.iter().enumerate() {
            let want = base_in_camera * reported[k];
            assert!(
                (b.expect("a bead") - want).norm() < 1e-12,
                "pose {k}: {b:?}"
            );
        }
        // a pose with no blob has no bead
        candidates[1].clear();
        assert!(moving_with_the_arm(&candidates, &reported, CONSENSUS_TOLERANCE)[1].is_none());
        // where the bead is out of view at every pose but two, the static blob, alone, is no
        // bead (it was taken for one before: no other candidate to beat it), and the two seen
        // beads are not corroborated by enough poses either
        let hidden: Vec<Vec<Point3<f64>>> = reported
            .iter()
            .enumerate()
            .map(|(k, p)| {
                if k < 2 {
                    vec![clutter, base_in_camera * p]
                } else {
                    vec![clutter]
                }
            })
            .collect();
        let beads = moving_with_the_arm(&hidden, &reported, CONSENSUS_TOLERANCE);
        assert!(beads.iter().all(|b| b.is_none()), "{beads:?}");
    }

    #[test]
    fn rigid_fit_recovers_a_known_transform() {
        let t = Isometry3::new(Vector3::new(0.1, -0.2, 0.05), Vector3::new(0.3, -0.1, 0.7));
        let a: Vec<Point3<f64>> = (0..8)
            .map(|k| {
                let k = k as f64;
                Point3::new((k * 1.3).sin() * 0.02, (k * 0.7).cos() * 0.015, k * 0.003)
            })
            .collect();
        let b: Vec<Point3<f64>> = a.iter().map(|p| t * p).collect();
        let (fit, rms) = rigid_fit(&a, &b).expect("fits");
        assert!(rms < 1e-12, "{rms}");
        assert!((fit.translation.vector - t.translation.vector).norm() < 1e-9);
        assert!(fit.rotation.angle_to(&t.rotation) < 1e-9);
        // collinear points leave a rotation free: refused
        let line: Vec<Point3<f64>> = (0..5)
            .map(|k| Point3::new(k as f64 * 0.01, 0.0, 0.0))
            .collect();
        assert!(rigid_fit(&line, &line).is_none());
        assert!(rigid_fit(&a[..2], &b[..2]).is_none());
        // one bad bead is dropped by the robust fit, none when all agree
        let (mut a2, mut b2) = (a.clone(), b.clone());
        b2[3].x += 0.004;
        let (fit, rms) = robust_fit(&mut a2, &mut b2, 5).expect("fits");
        assert_eq!(a2.len(), 7);
        assert!(rms < 1e-9 && fit.rotation.angle_to(&t.rotation) < 1e-9);
        let (mut a3, mut b3) = (a.clone(), b.clone());
        assert!(robust_fit(&mut a3, &mut b3, 5).is_some() && a3.len() == 8);
        // three beads mistaken for blobs centimetres away (more than the median test can
        // drop): the consensus of the other five is kept
        let (mut a4, mut b4) = (a.clone(), b.clone());
        b4[0].x += 0.03;
        b4[2].y -= 0.02;
        b4[5].z += 0.05;
        let (fit, rms) = robust_fit(&mut a4, &mut b4, 5).expect("five agree");
        assert_eq!(a4.len(), 5);
        assert!(rms < 1e-9 && fit.rotation.angle_to(&t.rotation) < 1e-9);
        // four mistaken: fewer than five agree, refused
        let (mut a5, mut b5) = (a.clone(), b.clone());
        for k in [0, 2, 4, 6] {
            b5[k].x += 0.01 * (k as f64 + 1.0);
        }
        assert!(robust_fit(&mut a5, &mut b5, 5).is_none());
    }

    #[test]
    fn every_blob_of_a_beads_colour_is_found() {
        let mut img = Image::new(40, 30);
        let mut paint = |u0: u32, v0: u32, n: u32, rgb: [u8; 3]| {
            for v in v0..v0 + n {
                for u in u0..u0 + n {
                    let i = ((v * 40 + u) * 3) as usize;
                    img.data[i..i + 3].copy_from_slice(&rgb);
                }
            }
        };
        paint(18, 13, 4, [20, 220, 30]); // the bead, centred at (19.5, 14.5)
        paint(1, 1, 5, [20, 220, 30]); // green clutter in the corner
        paint(30, 20, 4, [30, 60, 240]); // a blue bead
        let mut green = find_markers(&img, 0, 4);
        green.sort_by(|a, b| a.x.total_cmp(&b.x));
        assert_eq!(green.len(), 2, "{green:?}");
        assert!(
            (green[0] - Point2::new(3.0, 3.0)).norm() < 1e-9,
            "{green:?}"
        );
        assert!(
            (green[1] - Point2::new(19.5, 14.5)).norm() < 1e-9,
            "{green:?}"
        );
        let blue = find_markers(&img, 1, 4);
        assert_eq!(blue.len(), 1);
        assert!(
            (blue[0] - Point2::new(31.5, 21.5)).norm() < 1e-9,
            "{blue:?}"
        );
        assert!(
            find_markers(&img, 1, 17).is_empty(),
            "a 16-pixel blob is under 17"
        );
        assert!(
            find_markers(&img, 0, 17).len() == 1,
            "only the 25-pixel corner blob"
        );
    }
}
