//! Model-to-image refinement: the needle's 3-D arc, projected into both cameras, is pulled onto
//! the segmented needle pixels by robust Gauss–Newton (Levenberg–Marquardt) over the needle
//! pose, optionally with the radius free (the radius check).
//!
//! Residuals are the distances, in pixels, from each needle pixel (undistorted) to the projected
//! arc (a fine polyline; the foot of the perpendicular is found per pixel). Pixels farther than a
//! shrinking gate get no weight and the rest a Cauchy weight, so clutter and the other side of a
//! wrongly placed ellipse do not pull. The arc is bounded (`[lo, hi]` in the needle frame's
//! angle), so pixels beyond an end pull the arc along; occluded parts of the arc cost nothing.
//! Rotation about the needle's normal is left to [`extent`], which reads the visible ends off the
//! feet of the inlier pixels.

use mts_hal::StereoCalibration;
use nalgebra::{
    Isometry3, Matrix2x3, SMatrix, SVector, Translation3, UnitQuaternion, Vector2, Vector3,
};

/// Needle pixels of one image as undistorted normalised coordinates, with that camera's pose of
/// the left frame and its focal length (px per normalised unit).
#[derive(Debug, Clone, Default)]
pub(crate) struct View {
    pub(crate) pts: Vec<Vector2<f64>>,
    pub(crate) left_in_cam: Isometry3<f64>,
    pub(crate) focal: f64,
    /// Per-point nearest segment from the last pass (warm start of the foot search).
    seg: Vec<usize>,
}

impl View {
    pub(crate) fn new(left_in_cam: Isometry3<f64>, focal: f64) -> Self {
        Self {
            pts: Vec::new(),
            left_in_cam,
            focal,
            seg: Vec::new(),
        }
    }
}

/// Settings of one refinement.
#[derive(Debug, Clone, Copy)]
pub(crate) struct RefineSettings {
    /// Initial gate, px.
    pub(crate) gate_px: f64,
    /// Smallest gate, px.
    pub(crate) min_gate_px: f64,
    /// Cauchy scale, px.
    pub(crate) cauchy_px: f64,
    /// Gauss–Newton iterations.
    pub(crate) iterations: usize,
    /// Fit the radius too.
    pub(crate) free_radius: bool,
}

/// The outcome of a refinement.
#[derive(Debug, Clone)]
pub(crate) struct Refined {
    /// Needle frame in the left camera (`z` the normal; angle 0 of the fitted arc on `+x`).
    pub(crate) needle: Isometry3<f64>,
    /// Fitted radius, m (the input radius unless `free_radius`).
    pub(crate) radius: f64,
    /// Gauss–Newton information of `(δc, δθ)` (left axes), weighted, px⁻² scaled.
    pub(crate) info: SMatrix<f64, 6, 6>,
    /// Weighted residual variance, px².
    pub(crate) sigma2_px: f64,
    /// Inliers per image.
    pub(crate) inliers: [usize; 2],
    /// Inlier fraction over both images.
    pub(crate) inlier_fraction: f64,
    /// Arc angle of each inlier's foot, per image.
    pub(crate) feet: [Vec<f64>; 2],
}

type J7 = SMatrix<f64, 2, 7>;

fn project(x: &Vector3<f64>) -> Option<(Vector2<f64>, Matrix2x3<f64>)> {
    if x.z <= 1e-4 {
        return None;
    }
    let iz = 1.0 / x.z;
    let u = Vector2::new(x.x * iz, x.y * iz);
    let d = Matrix2x3::new(iz, 0.0, -u.x * iz, 0.0, iz, -u.y * iz);
    Some((u, d))
}

/// One evaluation of the residuals at a pose.
struct Eval {
    h: SMatrix<f64, 7, 7>,
    g: SVector<f64, 7>,
    /// Σ w·d² and Σ w over the gated points (the weighted variance).
    wcost: f64,
    wsum: f64,
    /// Robust cost over all points, gated ones at the gate's value (comparable between poses).
    robust: f64,
    inl: [usize; 2],
    total: usize,
    feet: [Vec<f64>; 2],
}

/// The arc polyline: angles from `lo` to `hi` in `k` vertices.
struct Arc {
    lo: f64,
    hi: f64,
    k: usize,
    trig: Vec<(f64, f64)>,
}

#[allow(clippy::too_many_arguments)]
fn evaluate(
    views: &mut [View; 2],
    arc: &Arc,
    pose: &Isometry3<f64>,
    r: f64,
    gate: f64,
    cauchy: f64,
    feet_too: bool,
    q: &mut [Vector2<f64>],
    jq: &mut [J7],
) -> Option<Eval> {
    let k = arc.k;
    let c = pose.translation.vector;
    let rot = pose.rotation.to_rotation_matrix().into_inner();
    let mut e = Eval {
        h: SMatrix::zeros(),
        g: SVector::zeros(),
        wcost: 0.0,
        wsum: 0.0,
        robust: 0.0,
        inl: [0; 2],
        total: 0,
        feet: [Vec::new(), Vec::new()],
    };
    let c2 = cauchy * cauchy;
    let rho = |d: f64| 0.5 * c2 * (1.0 + d * d / c2).ln();
    for (vi, v) in views.iter_mut().enumerate() {
        let rc = v.left_in_cam.rotation.to_rotation_matrix().into_inner();
        let tc = v.left_in_cam.translation.vector;
        for (i, (ca, sa)) in arc.trig.iter().enumerate() {
            let d = rot * Vector3::new(r * ca, r * sa, 0.0);
            let (u, dp) = project(&(rc * (c + d) + tc))?;
            q[i] = u;
            let m = dp * rc * v.focal;
            let mut j = J7::zeros();
            j.fixed_view_mut::<2, 3>(0, 0).copy_from(&m);
            j.fixed_view_mut::<2, 3>(0, 3)
                .copy_from(&(m * (-d.cross_matrix())));
            let dr = m * (d / r);
            j[(0, 6)] = dr.x;
            j[(1, 6)] = dr.y;
            jq[i] = j;
        }
        e.total += v.pts.len();
        for (pi, x) in v.pts.iter().enumerate() {
            // foot on the polyline: coarse search the first time, local afterwards
            let near = match v.seg.get(pi).copied() {
                Some(s) if s < k => s,
                _ => {
                    let mut b = (f64::MAX, 0usize);
                    for s in (0..k).step_by(8) {
                        let d2 = (x - q[s]).norm_squared();
                        if d2 < b.0 {
                            b = (d2, s);
                        }
                    }
                    b.1
                }
            };
            let (from, to) = (near.saturating_sub(9), (near + 9).min(k - 1));
            let mut best = (f64::MAX, 0usize, 0.0f64);
            for s in from..to {
                let a = q[s];
                let ed = q[s + 1] - a;
                let l2 = ed.norm_squared().max(1e-30);
                let t = ((x - a).dot(&ed) / l2).clamp(0.0, 1.0);
                let d2 = (x - (a + ed * t)).norm_squared();
                if d2 < best.0 {
                    best = (d2, s, t);
                }
            }
            let (d2, s, t) = best;
            if let Some(slot) = v.seg.get_mut(pi) {
                *slot = s;
            }
            let dist = d2.sqrt() * v.focal;
            if dist > gate {
                e.robust += rho(gate);
                continue;
            }
            e.robust += rho(dist);
            e.inl[vi] += 1;
            if feet_too {
                let step = (arc.hi - arc.lo) / (k - 1) as f64;
                e.feet[vi].push(arc.lo + step * (s as f64 + t));
            }
            let foot = q[s] + (q[s + 1] - q[s]) * t;
            let diff = x - foot;
            let n = diff.norm();
            if n < 1e-15 {
                continue;
            }
            let dir = diff / n;
            let jf = jq[s] * (1.0 - t) + jq[s + 1] * t;
            let row: SVector<f64, 7> = -(jf.transpose() * dir);
            let w = 1.0 / (1.0 + dist * dist / c2);
            e.h.ger(w, &row, &row, 1.0);
            e.g.axpy(dist * w, &row, 1.0);
            e.wcost += dist * dist * w;
            e.wsum += w;
        }
    }
    Some(e)
}

/// Refines `init` (needle frame in the left camera) so that the arc `[lo, hi]` of radius
/// `radius` projects onto the views' points: Levenberg–Marquardt on the robust cost, a step
/// accepted only if it lowers the cost at the current gate; the gate shrinks after each accepted
/// step. Returns `None` when the arc leaves the cameras or no pixel agrees.
pub(crate) fn refine(
    views: &mut [View; 2],
    init: &Isometry3<f64>,
    radius: f64,
    lo: f64,
    hi: f64,
    set: &RefineSettings,
) -> Option<Refined> {
    let k = (((hi - lo) / 0.02).ceil() as usize).clamp(16, 400) + 1;
    let arc = Arc {
        lo,
        hi,
        k,
        trig: (0..k)
            .map(|i| {
                let a = lo + (hi - lo) * i as f64 / (k - 1) as f64;
                (a.cos(), a.sin())
            })
            .collect(),
    };
    for v in views.iter_mut() {
        // keep the feet of a previous pass over the same arc (the radius check)
        if v.seg.len() != v.pts.len() || v.seg.iter().any(|&s| s >= k) {
            v.seg.clear();
            v.seg.resize(v.pts.len(), usize::MAX);
        }
    }
    let mut q = vec![Vector2::zeros(); k];
    let mut jq = vec![J7::zeros(); k];
    let (mut pose, mut r) = (*init, radius);
    let mut gate = set.gate_px;
    let cauchy = set.cauchy_px;
    let mut cur = evaluate(views, &arc, &pose, r, gate, cauchy, false, &mut q, &mut jq)?;
    let mut lambda = 1e-3;
    let mut it = 0;
    while it < set.iterations {
        it += 1;
        if cur.wsum <= 0.0 {
            return None;
        }
        // damped Gauss–Newton step in Jacobi-scaled variables (metres and radians differ by
        // orders of magnitude in their pixel effect)
        let mut a = cur.h;
        let mut g = cur.g;
        if !set.free_radius {
            for d in 0..7 {
                a[(6, d)] = 0.0;
                a[(d, 6)] = 0.0;
            }
            a[(6, 6)] = 1.0;
            g[6] = 0.0;
        }
        let scale = SVector::<f64, 7>::from_fn(|d, _| 1.0 / a[(d, d)].max(1e-300).sqrt());
        for i in 0..7 {
            for j in 0..7 {
                a[(i, j)] *= scale[i] * scale[j];
            }
            a[(i, i)] += lambda + 1e-9;
        }
        let gs = g.component_mul(&scale);
        let step = match a.cholesky() {
            Some(ch) => ch.solve(&(-gs)),
            None => a.svd(true, true).solve(&(-gs), 1e-12).ok()?,
        }
        .component_mul(&scale);
        if !step.iter().all(|v| v.is_finite()) {
            return None;
        }
        let dc = Vector3::new(step[0], step[1], step[2]);
        let dth = Vector3::new(step[3], step[4], step[5]);
        let cand_pose = Isometry3::from_parts(
            Translation3::from(pose.translation.vector + dc),
            UnitQuaternion::from_scaled_axis(dth) * pose.rotation,
        );
        let cand_r = (r + step[6]).max(1e-4);
        let cand = evaluate(
            views, &arc, &cand_pose, cand_r, gate, cauchy, false, &mut q, &mut jq,
        );
        match cand {
            Some(cand) if cand.robust <= cur.robust && cand.wsum > 0.0 => {
                pose = cand_pose;
                r = cand_r;
                lambda = (lambda * 0.3).max(1e-4);
                let small = dc.norm() < 1e-7 && dth.norm() < 1e-6;
                if small && gate <= set.min_gate_px {
                    break;
                }
                let next_gate = (gate * 0.7).max(set.min_gate_px);
                cur = if next_gate < gate {
                    gate = next_gate;
                    evaluate(views, &arc, &pose, r, gate, cauchy, false, &mut q, &mut jq)?
                } else {
                    cand
                };
            }
            _ => {
                lambda *= 10.0;
                if lambda > 1e8 {
                    break;
                }
            }
        }
    }
    let fin = evaluate(views, &arc, &pose, r, gate, cauchy, true, &mut q, &mut jq)?;
    if fin.wsum <= 0.0 {
        return None;
    }
    let mut info = SMatrix::<f64, 6, 6>::zeros();
    info.copy_from(&fin.h.fixed_view::<6, 6>(0, 0));
    Some(Refined {
        needle: pose,
        radius: r,
        info,
        sigma2_px: fin.wcost / fin.wsum,
        inliers: fin.inl,
        inlier_fraction: (fin.inl[0] + fin.inl[1]) as f64 / fin.total.max(1) as f64,
        feet: fin.feet,
    })
}

/// The visible angular extent `[lo, hi]` of the inlier feet of both images: the union of each
/// image's extent, each end being the extreme foot that has `support` others within `reach` rad.
pub(crate) fn extent(feet: &[Vec<f64>; 2], support: usize, reach: f64) -> Option<(f64, f64)> {
    extent_of(feet, [true, true], support, reach)
}

/// [`extent`] over the images `seen` marks only.
fn extent_of(
    feet: &[Vec<f64>; 2],
    seen: [bool; 2],
    support: usize,
    reach: f64,
) -> Option<(f64, f64)> {
    let mut lo = f64::MAX;
    let mut hi = f64::MIN;
    for (f, _) in feet.iter().zip(seen).filter(|(_, s)| *s) {
        let mut s = f.clone();
        s.sort_by(f64::total_cmp);
        if s.len() <= support {
            continue;
        }
        let first = (0..s.len() - support).find(|&i| s[i + support] - s[i] <= reach);
        let last = (support..s.len())
            .rev()
            .find(|&i| s[i] - s[i - support] <= reach);
        if let (Some(a), Some(b)) = (first, last) {
            if s[b] > s[a] {
                lo = lo.min(s[a]);
                hi = hi.max(s[b]);
            }
        }
    }
    (lo < hi).then_some((lo, hi))
}

/// Half the minor axis, px, of the ellipse the circle (`needle` frame, radius `r`) projects to in
/// each view: `r · |cos ∠(normal, line of sight)| · f / distance`.
pub(crate) fn minor_semi_axes_px(views: &[View; 2], needle: &Isometry3<f64>, r: f64) -> [f64; 2] {
    let c = needle.translation.vector;
    let n = needle.rotation * Vector3::z();
    let mut out = [0.0; 2];
    for (o, v) in out.iter_mut().zip(views) {
        let eye = v.left_in_cam.inverse().translation.vector;
        let d = c - eye;
        let dist = d.norm().max(1e-6);
        *o = r * (n.dot(&d) / dist).abs() * v.focal / dist;
    }
    out
}

/// [`extent`] without the views that see the circle so nearly edge-on (its projected ellipse's
/// minor semi-axis below `min_minor_px`) that a pixel's foot on it is ambiguous: there a point
/// of the arc and its mirror about the line of sight's plane project to the same pixels, so the
/// feet spread past the needle's ends. If both views are that edge-on, both are used.
pub(crate) fn extent_seen(
    feet: &[Vec<f64>; 2],
    views: &[View; 2],
    needle: &Isometry3<f64>,
    r: f64,
    min_minor_px: f64,
    support: usize,
    reach: f64,
) -> Option<(f64, f64)> {
    let minor = minor_semi_axes_px(views, needle, r);
    let seen = minor.map(|m| m >= min_minor_px);
    if seen.iter().any(|&s| s) {
        extent_of(feet, seen, support, reach)
    } else {
        extent(feet, support, reach)
    }
}

/// Views for a calibration: left (identity) and right (`left_in_right`), focal = mean of fx, fy.
pub(crate) fn views_for(cal: &StereoCalibration) -> [View; 2] {
    let f = |c: &mts_hal::CameraModel| 0.5 * (c.intrinsics.fx + c.intrinsics.fy);
    [
        View::new(Isometry3::identity(), f(&cal.left)),
        View::new(cal.left_in_right, f(&cal.right)),
    ]
}

#[cfg(test)]
mod tests {
    use super::*;

    fn cal() -> StereoCalibration {
        crate::synth::report_rig()
    }

    /// Points on the projected arc `[a0, a1]` of `needle` (no ground truth from the tracker).
    fn arc_points(
        cal: &StereoCalibration,
        needle: &Isometry3<f64>,
        r: f64,
        a0: f64,
        a1: f64,
    ) -> [View; 2] {
        let mut v = views_for(cal);
        for view in v.iter_mut() {
            for i in 0..200 {
                let a = a0 + (a1 - a0) * i as f64 / 199.0;
                let x = view.left_in_cam
                    * (needle * nalgebra::Point3::new(r * a.cos(), r * a.sin(), 0.0));
                view.pts.push(Vector2::new(x.x / x.z, x.y / x.z));
            }
        }
        v
    }

    #[test]
    fn recovers_a_perturbed_pose_and_the_radius() {
        let cal = cal();
        let r = 0.0165;
        let truth = Isometry3::from_parts(
            Translation3::new(0.01, -0.005, 0.3),
            UnitQuaternion::from_euler_angles(0.4, -0.3, 0.2),
        );
        let alpha = 2.35;
        let mut views = arc_points(&cal, &truth, r, 0.0, alpha);
        let init = Isometry3::from_parts(
            Translation3::new(0.012, -0.004, 0.302),
            UnitQuaternion::from_euler_angles(0.43, -0.28, 0.2),
        );
        let set = RefineSettings {
            gate_px: 60.0,
            min_gate_px: 6.0,
            cauchy_px: 3.0,
            iterations: 15,
            free_radius: false,
        };
        let out = refine(&mut views, &init, r, -0.3, alpha + 0.3, &set).unwrap();
        let dc = (out.needle.translation.vector - truth.translation.vector).norm();
        let nz = out.needle.rotation * Vector3::z();
        let tz = truth.rotation * Vector3::z();
        assert!(dc < 2e-5, "centre error {dc}");
        assert!(nz.angle(&tz) < 1e-3, "normal error {}", nz.angle(&tz));
        assert!(out.inlier_fraction > 0.99);
        // the radius is recovered when free
        let init_big = Isometry3::from_parts(truth.translation, truth.rotation);
        let free = RefineSettings {
            free_radius: true,
            ..set
        };
        let out = refine(&mut views, &init_big, 1.2 * r, -0.3, alpha + 0.3, &free).unwrap();
        assert!((out.radius - r).abs() < 1e-4, "radius {}", out.radius);
    }

    #[test]
    fn extent_ignores_isolated_feet() {
        let mut a: Vec<f64> = (0..100).map(|i| 0.2 + i as f64 * 0.01).collect();
        a.push(2.5); // a lone clutter point
        let (lo, hi) = extent(&[a, vec![]], 3, 0.05).unwrap();
        assert!(
            (lo - 0.2).abs() < 1e-9 && (hi - 1.19).abs() < 1e-9,
            "{lo} {hi}"
        );
    }
}
