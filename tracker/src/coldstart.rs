//! Starts for the no-prior (cold start) path: needle circles found from the stereo pair's needle
//! pixels alone, without fitting an ellipse per image first.
//!
//! Every needle pixel of the left image is paired with the needle pixels of the right image that
//! lie on its epipolar line (each run of them along the line is one crossing of the wire; long
//! grazing runs are skipped) and triangulated; most pairings are right, some are not. A RANSAC
//! over triples of these points keeps circles whose radius is the needle's (the known radius
//! rejects nearly every wrong triple) and counts the points within a tolerance of each; the few
//! best distinct circles become needle frames, rotated so that the arc starts after the largest
//! gap in the points' angles. The caller refines each against the images and keeps the best.
//! Lengths in metres, image points in normalised undistorted coordinates.

use mts_hal::StereoCalibration;
use nalgebra::{
    Isometry3, Matrix3, Point3, Rotation3, Translation3, UnitQuaternion, Vector2, Vector3,
};

use crate::geometry::{circle_residual, largest_angular_gap, plane_basis, triangulate};
use crate::synth::SplitMix;

/// A circle hypothesis: centre, unit normal, and the points that agree with it.
#[derive(Debug, Clone)]
pub(crate) struct CircleHypothesis {
    pub(crate) centre: Vector3<f64>,
    pub(crate) normal: Vector3<f64>,
    pub(crate) inliers: Vec<Point3<f64>>,
}

/// Settings of [`stereo_points`] and [`ransac_circles`].
#[derive(Debug, Clone, Copy)]
pub(crate) struct ColdStartSettings {
    /// A right pixel is on a left pixel's epipolar line within this distance, px.
    pub(crate) epipolar_px: f64,
    /// Longest run of right pixels along an epipolar line taken as one crossing, px.
    pub(crate) max_run_px: f64,
    /// Largest gap between the two rays of a triangulated pair, m.
    pub(crate) max_ray_gap: f64,
    /// RANSAC triples drawn.
    pub(crate) iterations: usize,
    /// Largest relative radius error of a triple's circle.
    pub(crate) radius_tolerance: f64,
    /// Distance of an inlier to the circle, m.
    pub(crate) inlier_m: f64,
    /// Most hypotheses returned.
    pub(crate) hypotheses: usize,
}

/// Triangulated needle points: each left point against the runs of right points on its
/// epipolar line. `essential` is `E` of `x_rᵀ E x_l = 0`; `focal_r` the right focal length, px.
pub(crate) fn stereo_points(
    cal: &StereoCalibration,
    essential: &Matrix3<f64>,
    left: &[Vector2<f64>],
    right: &[Vector2<f64>],
    focal_r: f64,
    set: &ColdStartSettings,
) -> Vec<Point3<f64>> {
    let tol = set.epipolar_px / focal_r;
    let max_run = set.max_run_px / focal_r;
    let mut out = Vec::new();
    let mut on_line: Vec<(f64, Vector2<f64>)> = Vec::new();
    for xl in left {
        let l = essential * Vector3::new(xl.x, xl.y, 1.0);
        let nrm = (l.x * l.x + l.y * l.y).sqrt();
        if nrm.is_nan() || nrm <= 1e-12 {
            continue;
        }
        let dir = Vector2::new(-l.y, l.x) / nrm;
        on_line.clear();
        for xr in right {
            let d = (l.x * xr.x + l.y * xr.y + l.z) / nrm;
            if d.abs() <= tol {
                on_line.push((xr.dot(&dir), *xr));
            }
        }
        if on_line.is_empty() {
            continue;
        }
        on_line.sort_by(|a, b| a.0.total_cmp(&b.0));
        // runs: consecutive points closer than 3 tolerances
        let mut start = 0;
        for i in 1..=on_line.len() {
            let split = i == on_line.len() || on_line[i].0 - on_line[i - 1].0 > 3.0 * tol;
            if !split {
                continue;
            }
            let run = &on_line[start..i];
            start = i;
            if run[run.len() - 1].0 - run[0].0 > max_run {
                continue;
            }
            let mean = run.iter().fold(Vector2::zeros(), |a, p| a + p.1) / run.len() as f64;
            if let Some((p, gap)) = triangulate(&cal.left_in_right, xl, &mean) {
                if gap <= set.max_ray_gap {
                    out.push(p);
                }
            }
        }
    }
    out
}

/// The circle through three points: centre, unit normal, radius; `None` if collinear.
fn circle_through(
    a: &Point3<f64>,
    b: &Point3<f64>,
    c: &Point3<f64>,
) -> Option<(Vector3<f64>, Vector3<f64>, f64)> {
    let ab = b - a;
    let ac = c - a;
    let n = ab.cross(&ac);
    let n2 = n.norm_squared();
    if n2 < 1e-24 {
        return None;
    }
    let centre = a.coords
        + (n.cross(&ab) * ac.norm_squared() + ac.cross(&n) * ab.norm_squared()) / (2.0 * n2);
    let r = (centre - a.coords).norm();
    Some((centre, n / n2.sqrt(), r))
}

/// RANSAC circles of radius `radius` (± `radius_tolerance`) through `pts`, best first, at most
/// `hypotheses` distinct ones (centres 2 mm or normals 10° apart). Deterministic for `seed`.
pub(crate) fn ransac_circles(
    pts: &[Point3<f64>],
    radius: f64,
    set: &ColdStartSettings,
    seed: u64,
) -> Vec<CircleHypothesis> {
    let n = pts.len();
    if n < 3 {
        return Vec::new();
    }
    let mut rng = SplitMix::new(seed);
    let mut found: Vec<(usize, Vector3<f64>, Vector3<f64>)> = Vec::new();
    let min_sep2 = (0.2 * radius).powi(2);
    for _ in 0..set.iterations {
        let pick = |rng: &mut SplitMix| (rng.next_u64() % n as u64) as usize;
        let (i, j, k) = (pick(&mut rng), pick(&mut rng), pick(&mut rng));
        let (a, b, c) = (&pts[i], &pts[j], &pts[k]);
        if (a - b).norm_squared() < min_sep2
            || (a - c).norm_squared() < min_sep2
            || (b - c).norm_squared() < min_sep2
        {
            continue;
        }
        let Some((centre, normal, r)) = circle_through(a, b, c) else {
            continue;
        };
        if (r - radius).abs() > set.radius_tolerance * radius {
            continue;
        }
        let count = pts
            .iter()
            .filter(|p| {
                let (h, dr) = circle_residual(p, &centre, &normal, radius);
                h * h + dr * dr <= set.inlier_m * set.inlier_m
            })
            .count();
        found.push((count, centre, normal));
    }
    found.sort_by_key(|f| std::cmp::Reverse(f.0));
    let mut out: Vec<CircleHypothesis> = Vec::new();
    for (count, centre, normal) in found {
        if out.len() >= set.hypotheses || count < 6 {
            break;
        }
        let same = out.iter().any(|h| {
            (h.centre - centre).norm() < 2e-3
                && h.normal.dot(&normal).abs() > 10f64.to_radians().cos()
        });
        if same {
            continue;
        }
        let inliers = pts
            .iter()
            .filter(|p| {
                let (h, dr) = circle_residual(p, &centre, &normal, radius);
                h * h + dr * dr <= set.inlier_m * set.inlier_m
            })
            .copied()
            .collect();
        out.push(CircleHypothesis {
            centre,
            normal,
            inliers,
        });
    }
    out
}

/// A needle frame on the circle: `z` the normal, `x` toward the first point after the largest
/// gap in the points' angles (where the visible arc starts, CCW about `z`).
pub(crate) fn frame_on_circle(h: &CircleHypothesis) -> Isometry3<f64> {
    let z = h.normal;
    let (b1, b2) = plane_basis(&z);
    let (start, _) = largest_angular_gap(&h.inliers, &h.centre, &z);
    let x = b1 * start.cos() + b2 * start.sin();
    let y = z.cross(&x);
    let rot = Rotation3::from_basis_unchecked(&[x, y, z]);
    Isometry3::from_parts(
        Translation3::from(h.centre),
        UnitQuaternion::from_rotation_matrix(&rot),
    )
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_circle_through_three_points_has_them_on_it() {
        let a = Point3::new(0.01, 0.0, 0.2);
        let b = Point3::new(0.0, 0.012, 0.21);
        let c = Point3::new(-0.008, 0.003, 0.19);
        let (centre, normal, r) = circle_through(&a, &b, &c).unwrap();
        for p in [a, b, c] {
            let (h, dr) = circle_residual(&p, &centre, &normal, r);
            assert!(h.abs() < 1e-12 && dr.abs() < 1e-12, "{h} {dr}");
        }
        assert!(circle_through(&a, &a, &b).is_none());
    }

    #[test]
    fn ransac_finds_the_circle_among_wrong_points() {
        let centre = Vector3::new(0.01, -0.02, 0.2);
        let normal = Vector3::new(0.2, -0.3, -0.93).normalize();
        let (e1, e2) = plane_basis(&normal);
        let r = 0.0125;
        let mut rng = SplitMix::new(4);
        let mut pts: Vec<Point3<f64>> = (0..80)
            .map(|i| {
                let a = 2.0 * i as f64 / 80.0;
                Point3::from(centre + (e1 * a.cos() + e2 * a.sin()) * r)
            })
            .collect();
        // as many wrong pairings, scattered through the volume
        for _ in 0..80 {
            pts.push(Point3::new(
                rng.range(-0.03, 0.05),
                rng.range(-0.05, 0.01),
                rng.range(0.17, 0.23),
            ));
        }
        let set = ColdStartSettings {
            epipolar_px: 1.5,
            max_run_px: 12.0,
            max_ray_gap: 1e-3,
            iterations: 300,
            radius_tolerance: 0.15,
            inlier_m: 0.5e-3,
            hypotheses: 3,
        };
        let hyp = ransac_circles(&pts, r, &set, 1);
        let best = &hyp[0];
        assert!((best.centre - centre).norm() < 1e-4, "{}", best.centre);
        assert!(best.normal.dot(&normal).abs() > 0.9999);
        assert!(best.inliers.len() >= 80);
        // the frame's x points at the first point of the arc (angle 0 of the samples)
        let f = frame_on_circle(best);
        let x = f.rotation * Vector3::x();
        assert!((x - e1).norm() < 0.05, "{x} vs {e1}");
    }
}
