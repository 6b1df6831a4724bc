//! Camera geometry and 3-D fitting: undistortion, epipolar lines, triangulation, plane and
//! circle fits. Pure nalgebra; all lengths in metres, image points in normalised coordinates
//! `(X/Z, Y/Z)` unless a name says `px`.

use mts_hal::{CameraModel, StereoCalibration};
use nalgebra::{Isometry3, Matrix3, Point2, Point3, Vector2, Vector3};

/// Pixel → normalised, undistorted coordinates (OpenCV's iterative `undistortPoints`).
pub(crate) fn undistort(cam: &CameraModel, px: &Point2<f64>) -> Vector2<f64> {
    let k = &cam.intrinsics;
    let xd = (px.x - k.cx) / k.fx;
    let yd = (px.y - k.cy) / k.fy;
    let d = &cam.distortion;
    let (mut x, mut y) = (xd, yd);
    for _ in 0..8 {
        let r2 = x * x + y * y;
        let radial = 1.0 + r2 * (d.k1 + r2 * (d.k2 + r2 * d.k3));
        let dx = 2.0 * d.p1 * x * y + d.p2 * (r2 + 2.0 * x * x);
        let dy = d.p1 * (r2 + 2.0 * y * y) + 2.0 * d.p2 * x * y;
        if radial.abs() < 1e-9 {
            break;
        }
        x = (xd - dx) / radial;
        y = (yd - dy) / radial;
    }
    Vector2::new(x, y)
}

/// Normalised undistorted → distorted pixel coordinates.
pub(crate) fn distort_to_px(cam: &CameraModel, n: &Vector2<f64>) -> Point2<f64> {
    let (xd, yd) = cam.distortion.distort(n.x, n.y);
    let k = &cam.intrinsics;
    Point2::new(k.fx * xd + k.cx, k.fy * yd + k.cy)
}

/// The essential matrix `E = [t]× R` of `p_r = R p_l + t`: `x_rᵀ E x_l = 0`.
pub(crate) fn essential(cal: &StereoCalibration) -> Matrix3<f64> {
    let t = cal.left_in_right.translation.vector;
    let r = cal.left_in_right.rotation.to_rotation_matrix().into_inner();
    t.cross_matrix() * r
}

/// Midpoint triangulation of two normalised image points; returns the point in the left frame
/// and the distance between the rays (m), or `None` for near-parallel rays or a point behind.
pub(crate) fn triangulate(
    left_in_right: &Isometry3<f64>,
    xl: &Vector2<f64>,
    xr: &Vector2<f64>,
) -> Option<(Point3<f64>, f64)> {
    let inv = left_in_right.inverse(); // right → left
    let o1 = Vector3::zeros();
    let d1 = Vector3::new(xl.x, xl.y, 1.0);
    let o2 = inv.translation.vector;
    let d2 = inv.rotation * Vector3::new(xr.x, xr.y, 1.0);
    let w0 = o1 - o2;
    let a = d1.dot(&d1);
    let b = d1.dot(&d2);
    let c = d2.dot(&d2);
    let d = d1.dot(&w0);
    let e = d2.dot(&w0);
    let den = a * c - b * b;
    if den.abs() < 1e-12 * a * c {
        return None;
    }
    let s = (b * e - c * d) / den;
    let t = (a * e - b * d) / den;
    if s <= 0.0 || t <= 0.0 {
        return None;
    }
    let p1 = o1 + d1 * s;
    let p2 = o2 + d2 * t;
    Some((Point3::from((p1 + p2) / 2.0), (p1 - p2).norm()))
}

/// Least-squares plane: centroid, unit normal, RMS distance. `None` for < 3 points or a line.
pub(crate) fn fit_plane(pts: &[Point3<f64>]) -> Option<(Point3<f64>, Vector3<f64>, f64)> {
    if pts.len() < 3 {
        return None;
    }
    let n = pts.len() as f64;
    let c = pts.iter().fold(Vector3::zeros(), |a, p| a + p.coords) / n;
    let mut cov = Matrix3::zeros();
    for p in pts {
        let d = p.coords - c;
        cov += d * d.transpose();
    }
    let eig = cov.symmetric_eigen();
    let mut idx = [0usize, 1, 2];
    idx.sort_by(|&a, &b| eig.eigenvalues[a].total_cmp(&eig.eigenvalues[b]));
    let (l0, l1, l2) = (
        eig.eigenvalues[idx[0]],
        eig.eigenvalues[idx[1]],
        eig.eigenvalues[idx[2]],
    );
    // a line (second eigenvalue ≪ largest) gives no plane
    if l1 <= 1e-4 * l2 || l2 <= 0.0 {
        return None;
    }
    let normal = eig.eigenvectors.column(idx[0]).into_owned().normalize();
    Some((Point3::from(c), normal, (l0.max(0.0) / n).sqrt()))
}

/// The largest angular gap between `points` seen about the axis `n` through `centre` (in the
/// basis [`plane_basis`] of `n`): `(start, gap)`, rad, where `start` is the angle at which the
/// points resume after the gap (so they span `TAU - gap` from `start` on). `(0, TAU)` for no
/// points.
pub(crate) fn largest_angular_gap(
    points: &[Point3<f64>],
    centre: &Vector3<f64>,
    n: &Vector3<f64>,
) -> (f64, f64) {
    let (b1, b2) = plane_basis(n);
    let mut ang: Vec<f64> = points
        .iter()
        .map(|p| {
            let d = p.coords - centre;
            d.dot(&b2).atan2(d.dot(&b1))
        })
        .collect();
    ang.sort_by(f64::total_cmp);
    let Some(&first) = ang.first() else {
        return (0.0, std::f64::consts::TAU);
    };
    let (mut start, mut gap) = (first, 0.0);
    for i in 0..ang.len() {
        let next = ang
            .get(i + 1)
            .copied()
            .unwrap_or(first + std::f64::consts::TAU);
        if next - ang[i] > gap {
            gap = next - ang[i];
            start = next;
        }
    }
    (start, gap)
}

/// An orthonormal basis `(e1, e2)` of the plane with normal `n`.
pub(crate) fn plane_basis(n: &Vector3<f64>) -> (Vector3<f64>, Vector3<f64>) {
    let a = if n.x.abs() < 0.9 {
        Vector3::x()
    } else {
        Vector3::y()
    };
    let e1 = (a - n * n.dot(&a)).normalize();
    let e2 = n.cross(&e1);
    (e1, e2)
}

/// Kåsa algebraic circle fit in 2-D: centre and radius. `None` if singular.
pub(crate) fn fit_circle_2d(pts: &[Vector2<f64>]) -> Option<(Vector2<f64>, f64)> {
    if pts.len() < 3 {
        return None;
    }
    // x² + y² + D x + E y + F = 0, solved on centred data for conditioning
    let n = pts.len() as f64;
    let m = pts.iter().fold(Vector2::zeros(), |a, p| a + p) / n;
    let mut ata = Matrix3::zeros();
    let mut atb = Vector3::zeros();
    for p in pts {
        let q = p - m;
        let row = Vector3::new(q.x, q.y, 1.0);
        let rhs = -(q.x * q.x + q.y * q.y);
        ata += row * row.transpose();
        atb += row * rhs;
    }
    let sol = ata.lu().solve(&atb)?;
    let centre = Vector2::new(-sol.x / 2.0, -sol.y / 2.0);
    let r2 = centre.norm_squared() - sol.z;
    if !(r2 > 0.0 && r2.is_finite()) {
        return None;
    }
    Some((centre + m, r2.sqrt()))
}

/// Distance residuals of a point to a circle (centre `c`, unit normal `n`, radius `r`):
/// `(out of plane, in-plane radial)`.
pub(crate) fn circle_residual(
    p: &Point3<f64>,
    c: &Vector3<f64>,
    n: &Vector3<f64>,
    r: f64,
) -> (f64, f64) {
    let d = p.coords - c;
    let h = d.dot(n);
    let rho = (d - n * h).norm();
    (h, rho - r)
}

#[cfg(test)]
mod tests {
    use super::*;
    use mts_hal::{Distortion, Intrinsics, StereoCalibration};
    use nalgebra::{Translation3, UnitQuaternion};

    fn cal() -> StereoCalibration {
        let cam = CameraModel {
            intrinsics: Intrinsics::prosilica_gc1290c_6mm(),
            distortion: Distortion {
                k1: -0.2,
                k2: 0.05,
                p1: 0.001,
                p2: -0.0005,
                k3: 0.0,
            },
        };
        StereoCalibration {
            left: cam,
            right: cam,
            left_in_right: Isometry3::from_parts(
                Translation3::new(-0.1, 0.002, 0.01),
                UnitQuaternion::from_euler_angles(0.01, 0.3, -0.02),
            ),
            registrations: vec![],
        }
    }

    #[test]
    fn undistort_inverts_distort() {
        let c = cal();
        for &(x, y) in &[(0.0, 0.0), (0.2, -0.1), (-0.3, 0.25)] {
            let n = Vector2::new(x, y);
            let px = distort_to_px(&c.left, &n);
            let back = undistort(&c.left, &px);
            assert!((back - n).norm() < 1e-9, "{back} vs {n}");
        }
    }

    #[test]
    fn triangulation_and_epipolar_constraint() {
        let c = cal();
        let e = essential(&c);
        let p = Point3::new(0.02, -0.01, 0.25);
        let pr = c.left_in_right * p;
        let xl = Vector2::new(p.x / p.z, p.y / p.z);
        let xr = Vector2::new(pr.x / pr.z, pr.y / pr.z);
        let epi = Vector3::new(xr.x, xr.y, 1.0).dot(&(e * Vector3::new(xl.x, xl.y, 1.0)));
        assert!(epi.abs() < 1e-12);
        let (q, gap) = triangulate(&c.left_in_right, &xl, &xr).unwrap();
        assert!((q - p).norm() < 1e-9 && gap < 1e-9);
    }

    #[test]
    fn plane_and_circle_fit_recover_a_circle() {
        let n = Vector3::new(0.3, -0.2, 0.93).normalize();
        let (e1, e2) = plane_basis(&n);
        let c = Vector3::new(0.01, 0.02, 0.3);
        let pts: Vec<Point3<f64>> = (0..30)
            .map(|i| {
                let a = i as f64 * 0.08;
                Point3::from(c + (e1 * a.cos() + e2 * a.sin()) * 0.0165)
            })
            .collect();
        let (_, nf, rms) = fit_plane(&pts).unwrap();
        assert!(nf.dot(&n).abs() > 1.0 - 1e-9 && rms < 1e-12);
        let pl: Vec<Vector2<f64>> = pts
            .iter()
            .map(|p| {
                let d = p.coords - c;
                Vector2::new(d.dot(&e1), d.dot(&e2))
            })
            .collect();
        let (cc, r) = fit_circle_2d(&pl).unwrap();
        assert!(cc.norm() < 1e-9 && (r - 0.0165).abs() < 1e-9);
        let line: Vec<Point3<f64>> = (0..10).map(|i| Point3::new(i as f64, 0.0, 0.0)).collect();
        assert!(fit_plane(&line).is_none());
    }
}
