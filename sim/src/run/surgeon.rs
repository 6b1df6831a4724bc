//! The surgeon's input as a lab gets it: the wound marked by clicks on the left and right camera
//! images, triangulated with the lab's *estimated* stereo calibration, and laid on the tissue's
//! surface as the stereo pair measures it.
//!
//! The surgeon clicks where the wound is drawn in each image: the renderer's projection of the
//! wound's centre line, every [`Clicks::spacing`] m along it, each click off by a Gaussian
//! [`Clicks::sigma_px`] px (the surgeon's hand and the wound's width on screen), and a few clicks
//! on the tissue either side of it (at its ends and middle) that outline the region around the
//! wound and give a rough plane.
//!
//! The surface is then measured, not clicked: the stereo pair is aligned through a plane over
//! the region the surface clicks outline ([`needle_tracker::fit_surface_plane`], started from
//! the clicks' plane), on a frame taken once the registration's beads are off the jaws. Thirteen
//! clicks fix a plane to 1–4° (a click's depth error from the 0.2 m baseline is about twice its
//! lateral one; a needle's exit moves about 1.4 mm for each millimetre its circle sits too deep
//! and half a millimetre per degree of tilt); the aligned images fix it to a few tenths of a
//! degree (0.17° on a rendered frame with the true calibration, where the clicks' plane is
//! 1–2° off). On driver seeds 9901–9920 the median exit error went from 1.19 to 0.96 mm; the
//! exits more than 2 mm off, most of them the first throw's, stayed at 10–13 %. Only the tissue's
//! own pixels are aligned (`SurfaceConfig::tissue_sigmas`: the thread lying over the wound, the
//! needle and the instruments are not on the plane): with them, on the generator's random
//! scenarios, the plane came out 9–43° off in 12 of 18 (0.1–2.8° without; the main job's
//! 0.3–1.5° became 0.2°; `cargo run --release -p mts-sim --example lab_setup -- 6000 18 random`).
//! If the region has too little texture, or the stereo plane disagrees with the clicks' by more
//! than they can be off ([`SURFACE_GATE_SIGMAS`], [`SURFACE_GATE_FLOOR`]), the clicks' plane is
//! kept, and [`ClickedWound::surface`] says why.
//!
//! The wound points are put on that plane, and the clicked points scatter by about half a
//! millimetre each along it: a line drawn through them wobbles (5 mm apart, its direction is off
//! by up to 10–15° from one click to the next, and every bite is laid across that direction: on
//! seeds 9301–9306 the entries and exits were 2–3 mm off along the wound, in opposite senses).
//! So the lab smooths the clicks as one would a digitised curve ([`smooth_polyline`]): a
//! least-squares polynomial in arc length whose degree (1 to 5) is chosen by the corrected Akaike
//! criterion: a straight cut gets a line, a curved one a curve.

use super::calibration::{triangulate, CalibrationError};
use crate::render::{Side, StereoRig};
use crate::world::SeededNoise;
use mts_hal::{StereoCalibration, StereoFrame};
use nalgebra::{DMatrix, Isometry3, Point2, Point3, Vector3};
use needle_tracker::{fit_surface_plane, Plane, SurfaceConfig};

/// The left-image pixels of a set of clicks.
type LeftClicks = Vec<Point2<f64>>;

/// How the surgeon clicks.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Clicks {
    /// Spacing of the clicks along the wound, m.
    pub spacing: f64,
    /// Standard deviation of a click, px per axis.
    pub sigma_px: f64,
    /// Distance of the surface clicks from the wound, m.
    pub surface_offset: f64,
    /// Seed of the clicks' scatter.
    pub seed: u64,
}

impl Clicks {
    /// Clicks every 5 mm along the wound with σ = 2 px, surface clicks 10 mm either side.
    pub fn lab_default(seed: u64) -> Self {
        Self {
            spacing: 5e-3,
            sigma_px: 2.0,
            surface_offset: 10e-3,
            seed,
        }
    }
}

/// The wound as the lab reconstructed it from the clicks, in the estimated left camera frame.
#[derive(Debug, Clone, PartialEq)]
pub struct ClickedWound {
    /// The wound's centre line, on the surface plane, m.
    pub path: Vec<Point3<f64>>,
    /// The surface plane's unit normal, towards the cameras.
    pub surface_normal: Vector3<f64>,
    /// Where the surface plane came from.
    pub surface: SurfaceSource,
}

/// Where [`ClickedWound`]'s surface plane came from.
#[derive(Debug, Clone, PartialEq)]
pub enum SurfaceSource {
    /// Measured by the stereo pair: the plane that aligns the two images of the region
    /// ([`needle_tracker::fit_surface_plane`]).
    Stereo {
        /// Pixels of the region aligned.
        samples: usize,
        /// Correlation of the aligned images.
        correlation: f64,
        /// One standard deviation of the normal's direction, rad.
        normal_sigma: f64,
        /// One standard deviation of the plane's distance at the region's centre, m.
        offset_sigma: f64,
    },
    /// The plane through the clicks (the stereo measurement failed for `reason`).
    Clicks {
        /// Why the stereo measurement failed.
        reason: String,
    },
}

/// Points every `spacing` m of arc length along `line` (both ends included).
fn resample(line: &[Point3<f64>], spacing: f64) -> Vec<Point3<f64>> {
    let mut out = Vec::new();
    let Some(first) = line.first() else {
        return out;
    };
    out.push(*first);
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
        // the end is clicked too: it replaces a click just short of it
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

/// Reconstructs the wound from clicks (see the module docs). `line_in_render` is the wound's
/// true centre line and `up_in_render` the tissue's true surface normal, in the renderer's frame:
/// they only say where the wound is drawn in the images the surgeon looks at (projected by `rig`,
/// the cameras as they are); what the lab computes from the clicks uses `estimated` and `frame`
/// (a stereo frame of the tissue, the surface measured in it) alone.
///
/// # Errors
/// [`CalibrationError::Input`] if the wound has fewer than two points or leaves an image;
/// triangulation errors. A surface the stereo pair cannot measure is not an error: the clicks'
/// plane is kept ([`SurfaceSource::Clicks`]).
pub fn clicked_wound(
    rig: &StereoRig,
    line_in_render: &[Point3<f64>],
    up_in_render: &Vector3<f64>,
    estimated: &StereoCalibration,
    frame: &StereoFrame,
    clicks: &Clicks,
) -> Result<ClickedWound, CalibrationError> {
    let wound = resample(line_in_render, clicks.spacing);
    if wound.len() < 2 {
        return Err(CalibrationError::Input {
            what: "wound",
            reason: format!("{} points", wound.len()),
        });
    }
    // surface points either side of the wound at its ends and middle, in order around the
    // wound (one side forwards, the other back): the outline of the region measured
    let mids = [0, wound.len() / 2, wound.len() - 1];
    let mut surface = Vec::new();
    let back = [mids[2], mids[1], mids[0]];
    for (side, ks) in [(-1.0, mids), (1.0, back)] {
        for k in ks {
            let (a, b) = if k + 1 < wound.len() {
                (wound[k], wound[k + 1])
            } else {
                (wound[k - 1], wound[k])
            };
            let across = up_in_render.cross(&(b - a)).normalize();
            surface.push(wound[k] + side * clicks.surface_offset * across);
        }
    }
    let mut noise = SeededNoise::new(clicks.seed, 0x636c_6963_6b73);
    let mut click = |side: Side, p: &Point3<f64>| -> Result<Point2<f64>, CalibrationError> {
        let px = rig
            .project(side, p)
            .filter(|px| rig.camera(side).in_image(px))
            .ok_or_else(|| CalibrationError::Input {
                what: "wound",
                reason: format!("a point is outside the {side:?} image"),
            })?;
        Ok(px + nalgebra::Vector2::new(noise.gauss(clicks.sigma_px), noise.gauss(clicks.sigma_px)))
    };
    let mut reconstruct =
        |points: &[Point3<f64>]| -> Result<(Vec<Point3<f64>>, LeftClicks), CalibrationError> {
            let mut l = Vec::with_capacity(points.len());
            let mut r = Vec::with_capacity(points.len());
            for p in points {
                l.push(click(Side::Left, p)?);
                r.push(click(Side::Right, p)?);
            }
            Ok((triangulate(estimated, &l, &r)?, l))
        };
    let (path, _) = reconstruct(&wound)?;
    let (around, outline) = reconstruct(&surface)?;
    // the rough plane through all clicked points
    let all: Vec<Point3<f64>> = path.iter().chain(around.iter()).copied().collect();
    let clicked = Plane::fit(&all).ok_or_else(|| CalibrationError::Input {
        what: "surface clicks",
        reason: "the clicked points lie on a line".into(),
    })?;
    // the surface measured by the stereo pair inside the clicked outline
    let clicked_sigma = clicked_tilt_sigma(&all, &clicked);
    let (plane, source) = match fit_surface_plane(
        frame,
        estimated,
        &outline,
        &clicked,
        &SurfaceConfig::default(),
    )
    .and_then(|fit| {
        // the stereo plane must agree with the clicks within what the clicks can be off
        let apart = fit.plane.normal.angle(&clicked.normal);
        let gate = (SURFACE_GATE_SIGMAS * clicked_sigma).max(SURFACE_GATE_FLOOR);
        if apart > gate {
            Err(needle_tracker::SurfaceError::BadRegion {
                reason: format!(
                    "the stereo plane is {:.1}° from the clicks' plane, more than their {:.1}° \
                     ({SURFACE_GATE_SIGMAS}σ of the clicks' {:.1}°, at least {:.0}°)",
                    apart.to_degrees(),
                    gate.to_degrees(),
                    clicked_sigma.to_degrees(),
                    SURFACE_GATE_FLOOR.to_degrees()
                ),
            })
        } else {
            Ok(fit)
        }
    }) {
        Ok(fit) => (
            fit.plane,
            SurfaceSource::Stereo {
                samples: fit.samples,
                correlation: fit.correlation,
                normal_sigma: fit.normal_sigma,
                offset_sigma: fit.offset_sigma,
            },
        ),
        Err(e) => (
            clicked,
            SurfaceSource::Clicks {
                reason: e.to_string(),
            },
        ),
    };
    let n = plane.normal;
    let on_plane: Vec<Point3<f64>> = path.iter().map(|p| p - n * plane.distance(p)).collect();
    // an affine fit of points on the plane stays on it
    let path = smooth_polyline(&on_plane, 5);
    Ok(ClickedWound {
        path,
        surface_normal: n,
        surface: source,
    })
}

/// The stereo surface plane is kept only within this many of the clicks' plane's standard
/// deviations of it ([`clicked_tilt_sigma`], 1–3° with the lab's clicks)...
pub const SURFACE_GATE_SIGMAS: f64 = 3.0;
/// ... or within this angle of it, rad (5°), whichever is larger: a backstop against a stereo
/// fit that aligned something other than the tissue (before the fit was restricted to tissue
/// pixels, a thread over the wound turned it by up to 43°, its own σ claiming 0.2°).
pub const SURFACE_GATE_FLOOR: f64 = 0.087_266_462_599_716_48;

/// One standard deviation of the direction of `plane`'s normal as fitted by least squares to
/// `points` (rad, along the worst-determined axis): the points' scatter off the plane, σ², over
/// their spread on it (the 2×2 second moment `M` of their in-plane offsets from the centroid):
/// `σ_tilt = σ / √λ_min(M)`. A handful of clicks a few centimetres apart, each a millimetre off in
/// depth, fix a plane to a degree or two; `INFINITY` for fewer than four points or points on a line.
pub fn clicked_tilt_sigma(points: &[Point3<f64>], plane: &Plane) -> f64 {
    let n = points.len();
    if n < 4 {
        return f64::INFINITY;
    }
    let c = points.iter().fold(Vector3::zeros(), |a, p| a + p.coords) / n as f64;
    let nrm = plane.normal;
    let e1 = nrm
        .cross(&if nrm.x.abs() < 0.9 {
            Vector3::x()
        } else {
            Vector3::y()
        })
        .normalize();
    let e2 = nrm.cross(&e1);
    let (mut m, mut r2) = (nalgebra::Matrix2::zeros(), 0.0);
    for p in points {
        let d = p.coords - c;
        let u = nalgebra::Vector2::new(d.dot(&e1), d.dot(&e2));
        m += u * u.transpose();
        r2 += d.dot(&nrm).powi(2);
    }
    let sigma2 = r2 / (n - 3) as f64;
    let lmin = m.symmetric_eigenvalues().min();
    if lmin <= 0.0 {
        return f64::INFINITY;
    }
    (sigma2 / lmin).sqrt()
}

/// A noisy polyline smoothed by a least-squares polynomial in its normalised arc length: of the
/// degree from 1 to `max_degree` (and at most `points − 3`) with the smallest corrected Akaike
/// criterion (AICc: the residual against the parameters spent, strict with few points, so a
/// straight cut gets a line and only a curve the data show gets more); the output has one point
/// per input point, at the same arc-length parameter. Fewer than four points come back unchanged.
/// The points are taken to lie in a plane (two coordinates of residual per point).
pub fn smooth_polyline(points: &[Point3<f64>], max_degree: usize) -> Vec<Point3<f64>> {
    let n = points.len();
    if n < 4 || max_degree == 0 {
        return points.to_vec();
    }
    let mut s = vec![0.0; n];
    for k in 1..n {
        s[k] = s[k - 1] + (points[k] - points[k - 1]).norm();
    }
    let total = s[n - 1];
    if !(total.is_finite() && total > 0.0) {
        return points.to_vec();
    }
    // parameter in [−1, 1] keeps the monomials well conditioned
    let t: Vec<f64> = s.iter().map(|v| 2.0 * v / total - 1.0).collect();
    let y = DMatrix::from_fn(n, 3, |r, c| points[r][c]);
    // the residual's scale floor: float noise of the coordinates (a fit cannot beat it)
    let floor = (1e-9 * total).powi(2) * n as f64;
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
        let fitted = &a * coef;
        let rss = (&y - &fitted).norm_squared().max(floor);
        // degree ≤ n − 3 leaves obs − k − 1 ≥ 3
        let k = 2.0 * (degree + 1) as f64;
        let aicc = obs * (rss / obs).ln() + 2.0 * k + 2.0 * k * (k + 1.0) / (obs - k - 1.0);
        if best.as_ref().is_none_or(|(b, _)| aicc < *b) {
            best = Some((aicc, fitted));
        }
    }
    match best {
        Some((_, f)) => (0..n)
            .map(|r| Point3::new(f[(r, 0)], f[(r, 1)], f[(r, 2)]))
            .collect(),
        None => points.to_vec(),
    }
}

/// `left_camera_in_render`⁻¹ applied to a polyline (render frame → true left camera frame), for
/// judging a reconstruction against the truth in tests and reports.
pub fn to_camera(left_camera_in_render: &Isometry3<f64>, line: &[Point3<f64>]) -> Vec<Point3<f64>> {
    line.iter()
        .map(|p| left_camera_in_render.inverse_transform_point(p))
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;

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
    }

    #[test]
    fn smoothing_gives_a_straight_cut_a_line_and_keeps_a_curve() {
        let mut noise = SeededNoise::new(7, 1);
        let jitter =
            |noise: &mut SeededNoise| Vector3::new(noise.gauss(5e-4), noise.gauss(5e-4), 0.0);
        // a straight wound clicked with 0.5 mm scatter: the smoothed line's direction is far
        // nearer the truth than the clicks' own segments
        let clicks: Vec<Point3<f64>> = (0..5)
            .map(|k| Point3::new(0.005 * k as f64, 0.0, 0.0) + jitter(&mut noise))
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
    fn clicks_reconstruct_the_wound_within_their_noise() {
        let rig = StereoRig::report_default();
        let line: Vec<Point3<f64>> = (0..8)
            .map(|k| {
                Point3::new(
                    -0.035 + 0.01 * k as f64,
                    0.002 * (k as f64 * 0.5).sin(),
                    0.01,
                )
            })
            .collect();
        let up = Vector3::z();
        let truth = to_camera(&rig.left_camera_in_world, &line);
        let exact = Clicks {
            sigma_px: 0.0,
            ..Clicks::lab_default(1)
        };
        let frame =
            crate::render::render(&crate::render::Scene::default(), &rig, 1).expect("frame");
        let w = clicked_wound(&rig, &line, &up, &rig.calibration, &frame, &exact).expect("clicks");
        // the surface measured on the rendered tissue's texture
        assert!(
            matches!(w.surface, SurfaceSource::Stereo { samples, .. } if samples >= 1000),
            "{:?}",
            w.surface
        );
        // exact clicks with the true calibration: the wound's own points (float32 pixels), within
        // what the smoothing polynomial leaves of this 2 mm sine
        let ends = [
            (w.path[0] - truth[0]).norm(),
            (w.path.last().unwrap() - truth[7]).norm(),
        ];
        assert!(ends[0] < 1e-4 && ends[1] < 1e-4, "{ends:?}");
        let n_true = rig.left_camera_in_world.inverse() * up;
        let tilt = w.surface_normal.angle(&n_true).to_degrees();
        assert!(tilt < 0.3, "{tilt}°");
        // 2 px clicks: off by a fraction of a millimetre, never exactly on the truth; the
        // measured surface within a few tenths of a degree whatever the clicks (the clicks'
        // own plane: 1–4°)
        let noisy = clicked_wound(
            &rig,
            &line,
            &up,
            &rig.calibration,
            &frame,
            &Clicks::lab_default(1),
        )
        .expect("clicks");
        let first_err = (noisy.path[0] - truth[0]).norm();
        assert!(first_err > 1e-6 && first_err < 1.5e-3, "{first_err}");
        let tilt = noisy.surface_normal.angle(&n_true).to_degrees();
        assert!(tilt < 0.3, "{tilt}°");
        assert!(clicked_wound(&rig, &line[..1], &up, &rig.calibration, &frame, &exact).is_err());
        // no texture to match (a blank frame): the clicks' plane, and the reason why
        let mut blank = frame.clone();
        blank.left.data.fill(90);
        let w = clicked_wound(&rig, &line, &up, &rig.calibration, &blank, &exact).expect("clicks");
        assert!(
            matches!(w.surface, SurfaceSource::Clicks { .. }),
            "{:?}",
            w.surface
        );
        assert!(w.surface_normal.angle(&n_true) < 1e-3);
    }
}
