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
//! Smoothed as a digitised curve ([`needle_tracker::polyline::smooth_polyline`]: a least-squares
//! polynomial in arc length whose degree, 1 to 5, the corrected Akaike criterion picks) the line
//! was still up to 2–2.7 mm off the wound in places on the random scenarios (its ends, where a
//! polynomial is least held), and those trials failed on entries and exits off target. So the
//! lab then traces the wound itself in the images, starting from the clicks
//! ([`needle_tracker::trace_wound`]: the dark cleft's centre across the clicked curve, every
//! 2 px, in both images, carried onto the measured surface plane): the clicks say which line and
//! how far along it, the images where it is. If the trace fails (the wound not visible, covered),
//! the smoothed clicks are kept and [`ClickedWound::trace`] says why.

use super::calibration::{triangulate, CalibrationError};
use crate::render::{Side, StereoRig};
use crate::world::SeededNoise;
use mts_hal::{StereoCalibration, StereoFrame};
use nalgebra::{Isometry3, Point2, Point3, Vector3};
use needle_tracker::polyline::{resample, smooth_polyline};
use needle_tracker::{fit_surface_plane, trace_wound, Plane, SurfaceConfig, WoundTraceConfig};

/// The pixels of a set of clicks in the left and the right image.
type ImageClicks = [Vec<Point2<f64>>; 2];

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
    /// Where the line came from.
    pub trace: WoundSource,
}

/// Where [`ClickedWound`]'s line came from.
#[derive(Debug, Clone, PartialEq)]
pub enum WoundSource {
    /// Traced in the images from the clicks ([`needle_tracker::trace_wound`]).
    Traced {
        /// Profiles that found the wound (left, right).
        found: [usize; 2],
        /// Profiles read (left, right).
        profiles: [usize; 2],
        /// RMS distance of the traced points from the fitted line, m.
        rms: f64,
        /// Largest distance of the traced line from the clicks' own, m.
        moved: f64,
    },
    /// The smoothed clicks (the trace failed for `reason`).
    Clicks {
        /// Why the trace failed.
        reason: String,
    },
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
    trace: Option<&WoundTraceConfig>,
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
        |points: &[Point3<f64>]| -> Result<(Vec<Point3<f64>>, ImageClicks), CalibrationError> {
            let mut l = Vec::with_capacity(points.len());
            let mut r = Vec::with_capacity(points.len());
            for p in points {
                l.push(click(Side::Left, p)?);
                r.push(click(Side::Right, p)?);
            }
            Ok((triangulate(estimated, &l, &r)?, [l, r]))
        };
    let (path, wound_clicks) = reconstruct(&wound)?;
    let (around, [outline, _]) = reconstruct(&surface)?;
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
    let traced = match trace {
        Some(cfg) => trace_wound(
            frame,
            estimated,
            [&wound_clicks[0], &wound_clicks[1]],
            &plane,
            cfg,
        )
        .map_err(|e| e.to_string()),
        None => Err("not asked for (--no-wound-trace)".to_string()),
    };
    let (path, trace) = match traced {
        Ok(t) => (
            t.path,
            WoundSource::Traced {
                found: t.found,
                profiles: t.profiles,
                rms: t.rms,
                moved: t.moved,
            },
        ),
        Err(e) => {
            let on_plane: Vec<Point3<f64>> =
                path.iter().map(|p| p - n * plane.distance(p)).collect();
            // an affine fit of points on the plane stays on it
            (
                smooth_polyline(&on_plane, 5),
                WoundSource::Clicks { reason: e },
            )
        }
    };
    Ok(ClickedWound {
        path,
        surface_normal: n,
        surface: source,
        trace,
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
        let w = clicked_wound(&rig, &line, &up, &rig.calibration, &frame, &exact, None)
            .expect("clicks");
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
            None,
        )
        .expect("clicks");
        let first_err = (noisy.path[0] - truth[0]).norm();
        assert!(first_err > 1e-6 && first_err < 1.5e-3, "{first_err}");
        let tilt = noisy.surface_normal.angle(&n_true).to_degrees();
        assert!(tilt < 0.3, "{tilt}°");
        assert!(clicked_wound(
            &rig,
            &line[..1],
            &up,
            &rig.calibration,
            &frame,
            &exact,
            None
        )
        .is_err());
        // no texture to match (a blank frame): the clicks' plane, and the reason why
        let mut blank = frame.clone();
        blank.left.data.fill(90);
        let w = clicked_wound(&rig, &line, &up, &rig.calibration, &blank, &exact, None)
            .expect("clicks");
        assert!(
            matches!(w.surface, SurfaceSource::Clicks { .. }),
            "{:?}",
            w.surface
        );
        assert!(w.surface_normal.angle(&n_true) < 1e-3);
    }

    /// Largest distance of `path` from the polyline `truth`, m.
    fn off_line(path: &[Point3<f64>], truth: &[Point3<f64>]) -> f64 {
        path.iter()
            .map(|p| {
                needle_tracker::polyline::project_onto(truth, p).map_or(f64::INFINITY, |(_, d)| d)
            })
            .fold(0.0, f64::max)
    }

    #[test]
    fn the_wound_traced_in_the_images_is_nearer_than_the_clicks() {
        use crate::render::{Scene, TissuePhantom};
        let rig = StereoRig::report_default();
        // a curved wound (an arc of 40 mm radius, 30 mm long) drawn on the phantom
        let arc: Vec<Point2<f64>> = (0..=30)
            .map(|k| {
                let a = (k as f64 / 30.0 - 0.5) * 0.75;
                Point2::new(0.04 * a.sin(), 0.04 * (1.0 - a.cos()) - 0.005)
            })
            .collect();
        let tissue = TissuePhantom {
            wound: arc.clone(),
            ..TissuePhantom::default()
        };
        let line: Vec<Point3<f64>> = arc
            .iter()
            .map(|p| tissue.surface_in_world * Point3::new(p.x, p.y, 0.0))
            .collect();
        let up = tissue.surface_in_world.rotation * Vector3::z();
        let scene = Scene {
            tissue: Some(tissue),
            ..Scene::default()
        };
        let frame = crate::render::render(&scene, &rig, 1).expect("frame");
        let truth = to_camera(&rig.left_camera_in_world, &line);
        let cfg = WoundTraceConfig::default();
        let (mut clicked, mut traced) = (Vec::new(), Vec::new());
        let (mut clicked_ends, mut traced_ends) = (Vec::new(), Vec::new());
        for seed in 1..=6 {
            let clicks = Clicks::lab_default(seed);
            let c = clicked_wound(&rig, &line, &up, &rig.calibration, &frame, &clicks, None)
                .expect("clicks");
            let t = clicked_wound(
                &rig,
                &line,
                &up,
                &rig.calibration,
                &frame,
                &clicks,
                Some(&cfg),
            )
            .expect("clicks");
            assert!(
                matches!(t.trace, WoundSource::Traced { .. }),
                "{:?}",
                t.trace
            );
            assert!(
                matches!(c.trace, WoundSource::Clicks { .. }),
                "{:?}",
                c.trace
            );
            assert_eq!(t.path.len(), c.path.len());
            // across the wound, inside its ends (the ends' places along it are the clicks')
            let n = c.path.len();
            clicked.push(off_line(&c.path[1..n - 1], &truth));
            traced.push(off_line(&t.path[1..n - 1], &truth));
            let ends = |p: &[Point3<f64>]| {
                (p[0] - truth[0])
                    .norm()
                    .max((p[n - 1] - truth[truth.len() - 1]).norm())
            };
            clicked_ends.push(ends(&c.path));
            traced_ends.push(ends(&t.path));
        }
        // measured: clicks 0.15–0.72 mm off across the wound, traced 0.02–0.03 mm; the ends
        // clicked 0.47–1.02 mm off, traced 0.3–0.4 mm (all of it along the wound, past the true
        // ends: in the images the band fades to half its depth ~4 px past the end along the
        // line but ~2.5 px from its centre across it; a bias not yet explained)
        let mean = |v: &[f64]| v.iter().sum::<f64>() / v.len() as f64;
        assert!(traced.iter().all(|e| *e < 1e-4), "traced {traced:?}");
        assert!(
            mean(&traced) < 0.25 * mean(&clicked),
            "traced {traced:?}, clicked {clicked:?}"
        );
        assert!(
            traced_ends.iter().all(|e| *e < 5e-4),
            "traced ends {traced_ends:?}"
        );
        assert!(
            mean(&traced_ends) < 0.7 * mean(&clicked_ends),
            "ends traced {traced_ends:?}, clicked {clicked_ends:?}"
        );
    }
}
