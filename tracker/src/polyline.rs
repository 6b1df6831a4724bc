//! Digitised curves (a wound's clicks, a traced line) as smooth curves: resampling at a spacing,
//! and a least-squares polynomial in a parameter (arc length) whose degree, 1 to a maximum, the
//! corrected Akaike criterion picks — a straight cut gets a line, a curved one a curve, and a
//! few noisy points do not get a wiggle through each of them.
//!
//! Points are [`Point3`]; a curve in an image is one with `z = 0` (pixels). Lengths are in
//! whatever unit the points are (metres for the wound in a camera frame, px in an image).

use nalgebra::{DMatrix, Point3};

/// Cumulative arc length at each vertex of `points` (the first 0).
pub fn arc_lengths(points: &[Point3<f64>]) -> Vec<f64> {
    let mut s = Vec::with_capacity(points.len());
    let mut acc = 0.0;
    for (k, p) in points.iter().enumerate() {
        if k > 0 {
            acc += (p - points[k - 1]).norm();
        }
        s.push(acc);
    }
    s
}

/// Points every `spacing` of arc length along `line`, both ends included (a point just short of
/// the end, within a quarter spacing, gives way to the end). Empty for an empty line.
pub fn resample(line: &[Point3<f64>], spacing: f64) -> Vec<Point3<f64>> {
    let mut out = Vec::new();
    let Some(first) = line.first() else {
        return out;
    };
    out.push(*first);
    if !(spacing > 0.0 && spacing.is_finite()) {
        out.extend(line.last().filter(|_| line.len() > 1));
        return out;
    }
    let mut carried = 0.0;
    for w in line.windows(2) {
        let (a, b) = (w[0], w[1]);
        let len = (b - a).norm();
        let mut s = spacing - carried;
        while s < len {
            out.push(a + (b - a) * (s / len));
            s += spacing;
        }
        carried = len - (s - spacing);
    }
    if let Some(last) = line.last() {
        if out.len() > 1
            && out
                .last()
                .is_some_and(|p| (p - last).norm() < 0.25 * spacing)
        {
            out.pop();
        }
        out.push(*last);
    }
    out
}

/// A polynomial space curve `c(s)` fitted by least squares to points at parameters `s`.
#[derive(Debug, Clone, PartialEq)]
pub struct PolyCurve {
    /// Coefficients, one row per power of the normalised parameter, one column per axis.
    coef: DMatrix<f64>,
    /// The parameter range mapped onto [−1, 1] (keeps the monomials well conditioned).
    range: [f64; 2],
}

impl PolyCurve {
    /// The polynomial of degree 1..=`max_degree` (at most `n − 3` for `n` points) of the least
    /// corrected Akaike criterion through `points` at parameters `s` (same length; any order).
    /// `None` for fewer than four points, non-finite input, a parameter range of zero, or
    /// `max_degree` 0.
    pub fn fit(s: &[f64], points: &[Point3<f64>], max_degree: usize) -> Option<Self> {
        let n = points.len();
        if n < 4 || s.len() != n || max_degree == 0 {
            return None;
        }
        if !(s.iter().all(|v| v.is_finite())
            && points
                .iter()
                .all(|p| p.coords.iter().all(|v| v.is_finite())))
        {
            return None;
        }
        let lo = s.iter().copied().fold(f64::INFINITY, f64::min);
        let hi = s.iter().copied().fold(f64::NEG_INFINITY, f64::max);
        if hi <= lo {
            return None;
        }
        let range = [lo, hi];
        let t: Vec<f64> = s.iter().map(|v| normalised(range, *v)).collect();
        let y = DMatrix::from_fn(n, 3, |r, c| points[r][c]);
        // the residual's scale floor: float noise of the coordinates (a fit cannot beat it)
        let extent = points
            .iter()
            .map(|p| (p - points[0]).norm())
            .fold(0.0, f64::max)
            .max(1e-300);
        let floor = (1e-9 * extent).powi(2) * n as f64;
        let obs = 2.0 * n as f64;
        let mut best: Option<(f64, DMatrix<f64>)> = None;
        for degree in 1..=max_degree.min(n - 3) {
            let a = DMatrix::from_fn(n, degree + 1, |r, c| t[r].powi(c as i32));
            let Some(coef) = (a.transpose() * &a)
                .try_inverse()
                .map(|inv| inv * a.transpose() * &y)
            else {
                continue;
            };
            let rss = (&y - &a * &coef).norm_squared().max(floor);
            // degree ≤ n − 3 leaves obs − k − 1 ≥ 3
            let k = 2.0 * (degree + 1) as f64;
            let aicc = obs * (rss / obs).ln() + 2.0 * k + 2.0 * k * (k + 1.0) / (obs - k - 1.0);
            if best.as_ref().is_none_or(|(b, _)| aicc < *b) {
                best = Some((aicc, coef));
            }
        }
        best.map(|(_, coef)| Self { coef, range })
    }

    /// The curve's point at parameter `s` (extrapolated outside the fitted range).
    pub fn at(&self, s: f64) -> Point3<f64> {
        let t = normalised(self.range, s);
        let mut p = Point3::origin();
        let mut tk = 1.0;
        for row in self.coef.row_iter() {
            p.coords += row.transpose() * tk;
            tk *= t;
        }
        p
    }

    /// The polynomial's degree.
    pub fn degree(&self) -> usize {
        self.coef.nrows() - 1
    }

    /// The parameter range fitted, `[min, max]`.
    pub fn range(&self) -> [f64; 2] {
        self.range
    }
}

fn normalised(range: [f64; 2], s: f64) -> f64 {
    2.0 * (s - range[0]) / (range[1] - range[0]) - 1.0
}

/// `points` smoothed as a digitised curve: the [`PolyCurve`] in arc length of degree up to
/// `max_degree`, evaluated at each point's arc length. Returned unchanged when there are too few
/// points to smooth (fewer than four) or the fit fails.
pub fn smooth_polyline(points: &[Point3<f64>], max_degree: usize) -> Vec<Point3<f64>> {
    let s = arc_lengths(points);
    match PolyCurve::fit(&s, points, max_degree) {
        Some(c) => s.iter().map(|v| c.at(*v)).collect(),
        None => points.to_vec(),
    }
}

/// Where `p` projects onto `line`: the arc length of its nearest point and the distance to it;
/// `None` for an empty line.
pub fn project_onto(line: &[Point3<f64>], p: &Point3<f64>) -> Option<(f64, f64)> {
    if line.len() == 1 {
        return Some((0.0, (p - line[0]).norm()));
    }
    let mut best: Option<(f64, f64)> = None;
    let mut s0 = 0.0;
    for w in line.windows(2) {
        let (a, b) = (w[0], w[1]);
        let ab = b - a;
        let len2 = ab.norm_squared();
        let u = if len2 > 0.0 {
            ((p - a).dot(&ab) / len2).clamp(0.0, 1.0)
        } else {
            0.0
        };
        let d = (p - (a + ab * u)).norm();
        if best.is_none_or(|(_, bd)| d < bd) {
            best = Some((s0 + u * len2.sqrt(), d));
        }
        s0 += len2.sqrt();
    }
    best
}

#[cfg(test)]
mod tests {
    use super::*;
    use nalgebra::Vector3;

    #[test]
    fn resampling_keeps_the_ends_and_the_spacing() {
        let line = [
            Point3::new(0.0, 0.0, 0.0),
            Point3::new(0.012, 0.0, 0.0),
            Point3::new(0.012, 0.011, 0.0),
        ];
        let r = resample(&line, 0.005);
        assert_eq!(r.first(), Some(&line[0]));
        assert_eq!(r.last(), Some(&line[2]));
        // 23 mm of line: points at 0, 5, 10, 15, 20 mm and the end
        assert_eq!(r.len(), 6, "{r:?}");
        assert!((r[1] - Point3::new(0.005, 0.0, 0.0)).norm() < 1e-12);
        assert!((r[3] - Point3::new(0.012, 0.003, 0.0)).norm() < 1e-12);
        assert!(resample(&[], 1.0).is_empty());
    }

    #[test]
    fn smoothing_gives_a_straight_cut_a_line_and_keeps_a_curve() {
        // a straight wound clicked with 0.5 mm scatter (a fixed pattern): the smoothed line's
        // direction is far nearer the truth than the clicks' own segments
        let jitter = [
            [3e-4, -5e-4],
            [-6e-4, 2e-4],
            [4e-4, 7e-4],
            [-2e-4, -6e-4],
            [5e-4, 3e-4],
        ];
        let clicks: Vec<Point3<f64>> = (0..5)
            .map(|k| Point3::new(0.005 * k as f64 + jitter[k][0], jitter[k][1], 0.0))
            .collect();
        let smooth = smooth_polyline(&clicks, 3);
        assert_eq!(smooth.len(), clicks.len());
        let worst_dir = |p: &[Point3<f64>]| {
            p.windows(2)
                .map(|w| (w[1] - w[0]).angle(&Vector3::x()))
                .fold(0.0, f64::max)
        };
        assert!(
            worst_dir(&smooth) < 0.5 * worst_dir(&clicks),
            "{} vs {}",
            worst_dir(&smooth),
            worst_dir(&clicks)
        );
        // a quarter circle of 20 mm radius, clicked exactly: kept within a tenth of a millimetre
        let arc: Vec<Point3<f64>> = (0..7)
            .map(|k| {
                let a = k as f64 / 6.0 * std::f64::consts::FRAC_PI_2;
                Point3::new(0.02 * a.sin(), 0.02 * (1.0 - a.cos()), 0.0)
            })
            .collect();
        let kept = smooth_polyline(&arc, 3);
        let off = kept
            .iter()
            .zip(&arc)
            .map(|(a, b)| (a - b).norm())
            .fold(0.0, f64::max);
        assert!(off < 1e-4, "{off}");
        // too few points to smooth: unchanged
        assert_eq!(smooth_polyline(&arc[..3], 3), arc[..3].to_vec());
    }

    #[test]
    fn a_fitted_curve_is_evaluated_anywhere_in_its_parameter() {
        // a parabola sampled unevenly, fitted, then read between and beyond the samples
        let s = [0.0, 0.1, 0.35, 0.5, 0.8, 1.0];
        let pts: Vec<Point3<f64>> = s
            .iter()
            .map(|v| Point3::new(*v, 2.0 * v * v - 1.0, 0.5))
            .collect();
        let c = PolyCurve::fit(&s, &pts, 4).expect("fit");
        assert_eq!(c.degree(), 2);
        assert_eq!(c.range(), [0.0, 1.0]);
        let p = c.at(0.6);
        assert!((p - Point3::new(0.6, -0.28, 0.5)).norm() < 1e-9, "{p}");
        assert!(PolyCurve::fit(&s[..3], &pts[..3], 4).is_none());
        assert!(PolyCurve::fit(&[0.0; 6], &pts, 4).is_none());
        let mut bad = pts.clone();
        bad[2].x = f64::NAN;
        assert!(PolyCurve::fit(&s, &bad, 4).is_none());
    }

    #[test]
    fn a_point_projects_onto_the_nearest_segment() {
        let line = [
            Point3::new(0.0, 0.0, 0.0),
            Point3::new(1.0, 0.0, 0.0),
            Point3::new(1.0, 1.0, 0.0),
        ];
        let (s, d) = project_onto(&line, &Point3::new(1.2, 0.5, 0.0)).expect("line");
        assert!(
            (s - 1.5).abs() < 1e-12 && (d - 0.2).abs() < 1e-12,
            "{s} {d}"
        );
        let (s, d) = project_onto(&line, &Point3::new(-1.0, 0.0, 0.0)).expect("line");
        assert!(s.abs() < 1e-12 && (d - 1.0).abs() < 1e-12);
        assert!(project_onto(&[], &Point3::origin()).is_none());
    }
}
