//! The tissue's surface from the stereo pair: the plane of the tissue in a region of the left
//! image, found by aligning the two images through it.
//!
//! A surgeon's few clicks fix a plane poorly (each click's depth is off by about a millimetre at
//! the report's 0.2 m baseline, and a needle's exit moves about 1.4 mm per millimetre the needle's
//! circle sits too deep); the two images of the tissue fix it well. A plane `{X : q·X = 1}` (left
//! camera frame) carries every left pixel to one right pixel (through the point where its ray
//! meets the plane), and the right image sampled there should look like the left one.
//! [`fit_surface_plane`] finds the `q` that makes it so, **directly on the pixels** of the region
//! (every `sample_step_px`-th of them):
//!
//! 1. both images in grey levels, band-passed (a difference of Gaussians: the shading, which
//!    differs between two views 37° apart, and the lowest frequencies go);
//! 2. Gauss–Newton on `q` and a gain and offset between the images, robust (Tukey weights from
//!    the residual's median absolute deviation: an instrument or the needle over the tissue,
//!    which the two cameras see over different parts of it, drops out), from the caller's guess
//!    (e.g. the plane of the surgeon's clicks), coarse band first, then fine;
//! 3. the plane's uncertainty from the normal equations (the residual's variance times their
//!    inverse), and the correlation of the aligned images as the fit's quality.
//!
//! A faint mottle and the wound's own edges are enough: no corner has to be matched, so a smooth
//! phantom works as well as a textured one. All in the left camera frame, metres; pixels only
//! where a name says `px`.

use crate::geometry::{fit_plane, undistort};
use mts_hal::{Image, StereoCalibration, StereoFrame};
use nalgebra::{Matrix5, Point2, Point3, Vector2, Vector3, Vector5};
use opencv::core::{self, Mat, Point, Scalar, Vector};
use opencv::imgproc;
use opencv::prelude::*;
use thiserror::Error;

/// How the surface is measured.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SurfaceConfig {
    /// The bands the images are aligned on, coarse to fine: the two Gaussians' standard
    /// deviations (px) whose difference is taken.
    pub bands_px: [[f64; 2]; 2],
    /// One pixel of the region in this many along each axis is a sample.
    pub sample_step_px: usize,
    /// Gauss–Newton iterations per band, at most.
    pub iterations: usize,
    /// Tukey biweight threshold, in robust standard deviations of the residual: pixels beyond
    /// it weigh nothing, so an instrument over the tissue, seen in different places by the two
    /// cameras, drops out entirely (Huber weights, which only cap a pixel's pull, left a jaw in
    /// the region tilting the plane by 3–5°).
    pub tukey: f64,
    /// Least samples inside both images.
    pub min_samples: usize,
    /// Least correlation of the aligned, band-passed images: below it the region has too little
    /// texture (or is not one plane).
    pub min_correlation: f64,
    /// Align only the pixels that look like the region's tissue: of a chromaticity within this
    /// many robust standard deviations of the region's median one (`None`: every pixel). What is
    /// not tissue — the thread lying over it, the needle, an instrument, the wound's own cleft,
    /// seen from two views 37° apart over different parts of the skin, or not on the plane at
    /// all — is filled with the tissue's median grey level before the band-pass (so that its
    /// edges do not ring into the samples around it) and its samples are dropped, in both images.
    /// Without it, on tilted phantoms a thread hanging from the loaded needle onto the wound
    /// turned the measured plane by 9–43° about the wound's line, the only other strong feature
    /// in the region (12 of 18 random scenarios, the fit's own σ 0.1–0.3°).
    pub tissue_sigmas: Option<f64>,
}

impl Default for SurfaceConfig {
    /// Bands 3–12 px then 1.5–6 px, every second pixel, 20 iterations a band, Tukey at 4.685σ,
    /// ≥ 500 samples, correlation ≥ 0.3, tissue pixels within 5 robust σ of its chromaticity.
    fn default() -> Self {
        Self {
            bands_px: [[3.0, 12.0], [1.5, 6.0]],
            sample_step_px: 2,
            iterations: 20,
            tukey: 4.685,
            min_samples: 500,
            min_correlation: 0.3,
            tissue_sigmas: Some(5.0),
        }
    }
}

/// A plane `{x : normal · (x − point) = 0}` in the left camera frame.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Plane {
    /// A point on the plane, m.
    pub point: Point3<f64>,
    /// Unit normal.
    pub normal: Vector3<f64>,
}

impl Plane {
    /// The least-squares plane through `points` (left camera frame), its normal towards the
    /// camera at the origin; `None` for fewer than three points or points on a line.
    pub fn fit(points: &[Point3<f64>]) -> Option<Plane> {
        let (point, mut normal, _) = fit_plane(points)?;
        if normal.dot(&(-point.coords)) < 0.0 {
            normal = -normal;
        }
        Some(Plane { point, normal })
    }

    /// Where the ray from the left camera's centre along `dir` meets the plane, or `None` if it
    /// runs parallel to it or meets it behind the camera.
    pub fn intersect_ray(&self, dir: &Vector3<f64>) -> Option<Point3<f64>> {
        let den = self.normal.dot(dir);
        if den.abs() < 1e-12 {
            return None;
        }
        let s = self.normal.dot(&self.point.coords) / den;
        (s > 0.0 && s.is_finite()).then(|| Point3::from(dir * s))
    }

    /// Signed distance of `p` from the plane, m (positive on the normal's side).
    pub fn distance(&self, p: &Point3<f64>) -> f64 {
        self.normal.dot(&(p - self.point))
    }
}

/// The measured surface.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SurfacePlane {
    /// The plane, its normal towards the cameras, through the region's centre.
    pub plane: Plane,
    /// One standard deviation of the normal's direction, rad (from the normal equations).
    pub normal_sigma: f64,
    /// One standard deviation of the plane's distance along its normal at `plane.point` (where
    /// the region's mean ray meets it), m.
    pub offset_sigma: f64,
    /// Correlation of the aligned, band-passed images over the samples.
    pub correlation: f64,
    /// Samples used.
    pub samples: usize,
}

/// Why no surface was measured.
#[derive(Debug, Clone, PartialEq, Error)]
pub enum SurfaceError {
    /// An image is empty, malformed or not the calibration's size.
    #[error("{side} image unusable: {reason}")]
    BadImage {
        /// Which image.
        side: crate::Side,
        /// What is wrong.
        reason: String,
    },
    /// The region or the guess is unusable.
    #[error("surface region: {reason}")]
    BadRegion {
        /// What is wrong.
        reason: String,
    },
    /// A configuration value is out of range.
    #[error("surface configuration: `{field}` out of range")]
    BadConfig {
        /// Field name.
        field: &'static str,
    },
    /// Too few samples of the region fall in both images.
    #[error("too few surface samples: {got}, need {needed}")]
    TooFewSamples {
        /// Count.
        got: usize,
        /// Required.
        needed: usize,
    },
    /// The aligned images do not correlate: too little texture, or not one plane.
    #[error("the images do not align on a plane: correlation {correlation:.2}, need {needed:.2}")]
    NoAlignment {
        /// Correlation reached.
        correlation: f64,
        /// Required.
        needed: f64,
    },
    /// OpenCV failed.
    #[error("OpenCV: {message}")]
    OpenCv {
        /// OpenCV's message.
        message: String,
    },
}

impl From<opencv::Error> for SurfaceError {
    fn from(e: opencv::Error) -> Self {
        SurfaceError::OpenCv { message: e.message }
    }
}

impl SurfaceConfig {
    fn validate(&self) -> Result<(), SurfaceError> {
        let bad = |field| Err(SurfaceError::BadConfig { field });
        for b in &self.bands_px {
            if !(b[0] > 0.0 && b[1] > b[0] && b[1] < 64.0) {
                return bad("bands_px");
            }
        }
        if !(1..=32).contains(&self.sample_step_px) {
            return bad("sample_step_px");
        }
        if !(1..=200).contains(&self.iterations) {
            return bad("iterations");
        }
        if !(self.tukey.is_finite() && self.tukey > 0.0) {
            return bad("tukey");
        }
        if self.min_samples < 6 {
            return bad("min_samples");
        }
        if !(self.min_correlation > 0.0 && self.min_correlation < 1.0) {
            return bad("min_correlation");
        }
        if let Some(k) = self.tissue_sigmas {
            if !(k.is_finite() && k > 0.0) {
                return bad("tissue_sigmas");
            }
        }
        Ok(())
    }
}

/// Grey levels of `img` (Rec. 601 luma) as a `CV_8UC1` Mat.
fn grey(img: &Image, side: crate::Side, width: u32, height: u32) -> Result<Mat, SurfaceError> {
    if !img.is_well_formed() || img.width != width || img.height != height {
        return Err(SurfaceError::BadImage {
            side,
            reason: format!(
                "{}x{} with {} bytes, calibration says {width}x{height}",
                img.width,
                img.height,
                img.data.len()
            ),
        });
    }
    let mut m = Mat::new_rows_cols_with_default(
        height as i32,
        width as i32,
        core::CV_8UC1,
        Scalar::all(0.0),
    )?;
    let out = m.data_bytes_mut()?;
    for (o, px) in out.iter_mut().zip(img.data.chunks_exact(3)) {
        let y = 0.299 * f64::from(px[0]) + 0.587 * f64::from(px[1]) + 0.114 * f64::from(px[2]);
        *o = y.round().clamp(0.0, 255.0) as u8;
    }
    Ok(m)
}

/// Chromaticity `(r, g) / (r + g + b)` of an RGB pixel, `None` for a pixel too dark to have one.
fn chromaticity(px: &[u8]) -> Option<[f64; 2]> {
    let (r, g, b) = (f64::from(px[0]), f64::from(px[1]), f64::from(px[2]));
    let sum = r + g + b;
    (sum >= 30.0).then(|| [r / sum, g / sum])
}

/// The tissue's colour in a region: its median chromaticity and the robust spread of the
/// pixels' distances from it (1.4826 × their median, at least 0.002).
#[derive(Debug, Clone, Copy)]
struct TissueColour {
    chroma: [f64; 2],
    spread: f64,
}

impl TissueColour {
    /// Of the left image's `pixels` (x, y); `None` when none has a chromaticity.
    fn of(img: &Image, pixels: &[(usize, usize)]) -> Option<Self> {
        let w = img.width as usize;
        let cs: Vec<[f64; 2]> = pixels
            .iter()
            .filter_map(|&(x, y)| chromaticity(&img.data[3 * (y * w + x)..3 * (y * w + x) + 3]))
            .collect();
        if cs.is_empty() {
            return None;
        }
        let median = |k: usize| {
            let mut v: Vec<f64> = cs.iter().map(|c| c[k]).collect();
            v.sort_by(f64::total_cmp);
            v[v.len() / 2]
        };
        let chroma = [median(0), median(1)];
        let mut d: Vec<f64> = cs
            .iter()
            .map(|c| (c[0] - chroma[0]).hypot(c[1] - chroma[1]))
            .collect();
        d.sort_by(f64::total_cmp);
        Some(Self {
            chroma,
            spread: (1.4826 * d[d.len() / 2]).max(0.002),
        })
    }

    /// Which pixels of `img` are tissue (within `sigmas` spreads of the colour), row-major.
    fn mask(&self, img: &Image, sigmas: f64) -> Vec<bool> {
        img.data
            .chunks_exact(3)
            .map(|px| {
                chromaticity(px).is_some_and(|c| {
                    (c[0] - self.chroma[0]).hypot(c[1] - self.chroma[1]) <= sigmas * self.spread
                })
            })
            .collect()
    }
}

/// Fills the pixels of the `CV_8UC1` image `grey` that are not tissue with the tissue's median
/// grey level, and returns the tissue mask shrunk by `margin` px (pixels near what is not tissue
/// are not sampled either).
fn fill_non_tissue(
    grey: &mut Mat,
    tissue: &[bool],
    margin: i32,
) -> Result<Vec<bool>, SurfaceError> {
    let data = grey.data_bytes_mut()?;
    let mut levels: Vec<u8> = data
        .iter()
        .zip(tissue)
        .filter_map(|(&v, &t)| t.then_some(v))
        .collect();
    if levels.is_empty() {
        return Ok(vec![false; tissue.len()]);
    }
    let mid = levels.len() / 2;
    let fill = *levels.select_nth_unstable(mid).1;
    for (v, &t) in data.iter_mut().zip(tissue) {
        if !t {
            *v = fill;
        }
    }
    // shrink the mask: erode the tissue by `margin` px
    let mut m =
        Mat::new_rows_cols_with_default(grey.rows(), grey.cols(), core::CV_8UC1, Scalar::all(0.0))?;
    for (o, &t) in m.data_bytes_mut()?.iter_mut().zip(tissue) {
        *o = if t { 255 } else { 0 };
    }
    let mut eroded = Mat::default();
    let kernel = imgproc::get_structuring_element(
        imgproc::MORPH_ELLIPSE,
        core::Size::new(2 * margin + 1, 2 * margin + 1),
        Point::new(-1, -1),
    )?;
    imgproc::erode(
        &m,
        &mut eroded,
        &kernel,
        Point::new(-1, -1),
        1,
        core::BORDER_REPLICATE,
        imgproc::morphology_default_border_value()?,
    )?;
    Ok(eroded.data_bytes()?.iter().map(|&v| v != 0).collect())
}

/// The band-pass of `img` (difference of Gaussians of standard deviations `band`, px) as a
/// row-major `f32` buffer.
fn band_pass(img: &Mat, band: [f64; 2]) -> Result<Vec<f32>, SurfaceError> {
    let mut f = Mat::default();
    img.convert_to(&mut f, core::CV_32FC1, 1.0, 0.0)?;
    let blur = |s: f64| -> Result<Mat, SurfaceError> {
        let mut out = Mat::default();
        imgproc::gaussian_blur(
            &f,
            &mut out,
            core::Size::new(0, 0),
            s,
            s,
            core::BORDER_REPLICATE,
        )?;
        Ok(out)
    };
    let (fine, coarse) = (blur(band[0])?, blur(band[1])?);
    let mut out = Mat::default();
    core::subtract_def(&fine, &coarse, &mut out)?;
    Ok(out.data_typed::<f32>()?.to_vec())
}

/// A row-major `f32` image sampled bilinearly, with its gradient.
struct Sampled<'a> {
    data: &'a [f32],
    width: usize,
    height: usize,
    /// Which pixels may be sampled (row-major; `None`: all).
    valid: Option<&'a [bool]>,
}

impl Sampled<'_> {
    fn at(&self, x: usize, y: usize) -> f64 {
        f64::from(self.data[y * self.width + x])
    }

    /// Value and gradient (per px) at `p`, or `None` within two pixels of the border.
    fn sample(&self, p: &Point2<f64>) -> Option<(f64, Vector2<f64>)> {
        if !(p.x >= 2.0
            && p.y >= 2.0
            && p.x < self.width as f64 - 3.0
            && p.y < self.height as f64 - 3.0)
        {
            return None;
        }
        let (x0, y0) = (p.x.floor() as usize, p.y.floor() as usize);
        if let Some(valid) = self.valid {
            if !valid[y0 * self.width + x0] {
                return None;
            }
        }
        let (fx, fy) = (p.x - x0 as f64, p.y - y0 as f64);
        let v = |x: usize, y: usize| {
            let a = self.at(x, y) * (1.0 - fx) + self.at(x + 1, y) * fx;
            let b = self.at(x, y + 1) * (1.0 - fx) + self.at(x + 1, y + 1) * fx;
            a * (1.0 - fy) + b * fy
        };
        let val = v(x0, y0);
        // central differences of the interpolant, one pixel either side
        let gx = 0.5 * (v(x0 + 1, y0) - v(x0 - 1, y0));
        let gy = 0.5 * (v(x0, y0 + 1) - v(x0, y0 - 1));
        Some((val, Vector2::new(gx, gy)))
    }
}

/// The right pixel of the left ray `x` (normalised, undistorted) through the plane
/// `{X : q·X = 1}`, or `None` if the ray meets it behind the camera.
fn carry(cal: &StereoCalibration, q: &Vector3<f64>, x: &Vector3<f64>) -> Option<Point2<f64>> {
    let rho = q.dot(x);
    if !(rho > 1e-9 && rho.is_finite()) {
        return None;
    }
    cal.right
        .project(&(cal.left_in_right * Point3::from(x / rho)))
}

/// The plane of the tissue seen inside `region` (a simple polygon of left-image pixels), found
/// by aligning the right image with the left through it (see the module docs), starting from
/// `guess` (e.g. the plane of the surgeon's clicks: a millimetre or two and a few degrees off
/// is fine).
///
/// # Errors
/// [`SurfaceError::BadImage`] for images that are empty or not the calibration's size;
/// [`SurfaceError::BadRegion`] for a region of fewer than three vertices, with a non-finite
/// vertex, entirely outside the image, or a guess through the camera; [`SurfaceError::BadConfig`];
/// [`SurfaceError::TooFewSamples`]; [`SurfaceError::NoAlignment`] when the aligned images do not
/// correlate (too little texture, not a plane); [`SurfaceError::OpenCv`].
pub fn fit_surface_plane(
    frame: &StereoFrame,
    cal: &StereoCalibration,
    region: &[Point2<f64>],
    guess: &Plane,
    cfg: &SurfaceConfig,
) -> Result<SurfacePlane, SurfaceError> {
    cfg.validate()?;
    let (kl, kr) = (&cal.left.intrinsics, &cal.right.intrinsics);
    let mut left = grey(&frame.left, crate::Side::Left, kl.width, kl.height)?;
    let mut right = grey(&frame.right, crate::Side::Right, kr.width, kr.height)?;
    if region.len() < 3 || region.iter().any(|p| !(p.x.is_finite() && p.y.is_finite())) {
        return Err(SurfaceError::BadRegion {
            reason: format!("{} vertices, need 3 finite ones", region.len()),
        });
    }
    // the guess as q = n / (n · p): the plane must not pass through the camera
    let d = guess.normal.dot(&guess.point.coords);
    let mut q = guess.normal / d;
    if !(q.iter().all(|v| v.is_finite()) && d.abs() > 1e-6) {
        return Err(SurfaceError::BadRegion {
            reason: "the guessed plane is not finite or passes through the camera".into(),
        });
    }
    // the region's samples, as left rays
    let mut mask =
        Mat::new_rows_cols_with_default(left.rows(), left.cols(), core::CV_8UC1, Scalar::all(0.0))?;
    let poly: Vector<Point> = region
        .iter()
        .map(|p| Point::new(p.x.round() as i32, p.y.round() as i32))
        .collect();
    let polys: Vector<Vector<Point>> = std::iter::once(poly).collect();
    imgproc::fill_poly_def(&mut mask, &polys, Scalar::all(255.0))?;
    let m = mask.data_bytes()?;
    let (w, h) = (kl.width as usize, kl.height as usize);
    let step = cfg.sample_step_px;
    let mut pixels = Vec::new();
    for y in (2..h.saturating_sub(3)).step_by(step) {
        for x in (2..w.saturating_sub(3)).step_by(step) {
            if m[y * w + x] != 0 {
                pixels.push((x, y));
            }
        }
    }
    if pixels.is_empty() {
        return Err(SurfaceError::BadRegion {
            reason: "the region is outside the left image".into(),
        });
    }
    // only the tissue: what is not is filled and not sampled, in both images
    let mut right_tissue = None;
    if let Some(sigmas) = cfg.tissue_sigmas {
        let colour = TissueColour::of(&frame.left, &pixels).ok_or(SurfaceError::TooFewSamples {
            got: 0,
            needed: cfg.min_samples,
        })?;
        let margin = 2;
        let lt = fill_non_tissue(&mut left, &colour.mask(&frame.left, sigmas), margin)?;
        right_tissue = Some(fill_non_tissue(
            &mut right,
            &colour.mask(&frame.right, sigmas),
            margin,
        )?);
        pixels.retain(|&(x, y)| lt[y * w + x]);
    }
    let rays: Vec<Vector3<f64>> = pixels
        .iter()
        .map(|&(x, y)| {
            let n = undistort(&cal.left, &Point2::new(x as f64, y as f64));
            Vector3::new(n.x, n.y, 1.0)
        })
        .collect();
    let mut last = None;
    for &band in &cfg.bands_px {
        let lb = band_pass(&left, band)?;
        let rb = band_pass(&right, band)?;
        let lv: Vec<f64> = pixels
            .iter()
            .map(|&(x, y)| f64::from(lb[y * w + x]))
            .collect();
        let rs = Sampled {
            data: &rb,
            width: kr.width as usize,
            height: kr.height as usize,
            valid: right_tissue.as_deref(),
        };
        let (qn, fit) = align(cal, &rays, &lv, &rs, q, cfg)?;
        q = qn;
        last = Some(fit);
    }
    let Some(fit) = last else {
        return Err(SurfaceError::BadConfig { field: "bands_px" });
    };
    if fit.samples < cfg.min_samples {
        return Err(SurfaceError::TooFewSamples {
            got: fit.samples,
            needed: cfg.min_samples,
        });
    }
    if fit.correlation.is_nan() || fit.correlation < cfg.min_correlation {
        return Err(SurfaceError::NoAlignment {
            correlation: fit.correlation,
            needed: cfg.min_correlation,
        });
    }
    // the plane through the region's centre (where its mean ray meets it)
    let xbar = rays.iter().fold(Vector3::zeros(), |a, x| a + x) / rays.len() as f64;
    let rho = q.dot(&xbar);
    if !(rho > 0.0 && rho.is_finite()) {
        return Err(SurfaceError::NoAlignment {
            correlation: fit.correlation,
            needed: cfg.min_correlation,
        });
    }
    let plane = Plane {
        point: Point3::from(xbar / rho),
        normal: -q.normalize(),
    };
    // the uncertainty of q, carried to the normal's direction and to the plane's distance along
    // the normal at that point
    let cov_q = fit.covariance.fixed_view::<3, 3>(0, 0).into_owned();
    let qn = q.norm();
    let proj = (nalgebra::Matrix3::identity() - plane.normal * plane.normal.transpose()) / qn;
    let normal_sigma = (proj * cov_q * proj.transpose()).trace().max(0.0).sqrt();
    // the point xbar / (q·xbar) moves by −xbar (xbar·dq) / (q·xbar)²
    let g = xbar / (rho * rho);
    let along = plane.normal.dot(&xbar).abs();
    let offset_sigma = along * (g.transpose() * cov_q * g)[(0, 0)].max(0.0).sqrt();
    Ok(SurfacePlane {
        plane,
        normal_sigma,
        offset_sigma,
        correlation: fit.correlation,
        samples: fit.samples,
    })
}

/// One band's alignment.
struct Alignment {
    samples: usize,
    correlation: f64,
    /// Covariance of (q, gain, offset).
    covariance: Matrix5<f64>,
}

/// Gauss–Newton with Tukey weights on `(q, gain, offset)`: right(carry(q, ray)) ≈ gain · left
/// + offset, over the samples.
fn align(
    cal: &StereoCalibration,
    rays: &[Vector3<f64>],
    left: &[f64],
    right: &Sampled,
    q0: Vector3<f64>,
    cfg: &SurfaceConfig,
) -> Result<(Vector3<f64>, Alignment), SurfaceError> {
    let mut q = q0;
    let (mut gain, mut offset) = (1.0, 0.0);
    let mut result = None;
    for it in 0..=cfg.iterations {
        let hq = 1e-6 * q.norm();
        let mut rows = Vec::with_capacity(rays.len());
        for (x, &l) in rays.iter().zip(left) {
            let Some(p) = carry(cal, &q, x) else { continue };
            let Some((r, grad)) = right.sample(&p) else {
                continue;
            };
            // d(pixel)/dq by forward differences of the carry
            let mut jq = Vector3::zeros();
            let mut ok = true;
            for k in 0..3 {
                let mut qk = q;
                qk[k] += hq;
                match carry(cal, &qk, x) {
                    Some(pk) => jq[k] = grad.dot(&((pk - p) / hq)),
                    None => ok = false,
                }
            }
            if ok {
                rows.push((r - gain * l - offset, jq, l, r));
            }
        }
        let n = rows.len();
        if n < cfg.min_samples {
            return Err(SurfaceError::TooFewSamples {
                got: n,
                needed: cfg.min_samples,
            });
        }
        // robust scale: 1.4826 × the median absolute residual
        let mut abs: Vec<f64> = rows.iter().map(|r| r.0.abs()).collect();
        abs.sort_by(f64::total_cmp);
        let sigma = (1.4826 * abs[n / 2]).max(1e-9);
        let k = cfg.tukey * sigma;
        let mut a = Matrix5::zeros();
        let mut b = Vector5::zeros();
        let (mut wsum, mut wr2) = (0.0, 0.0);
        let (mut sl, mut sr, mut sll, mut srr, mut slr) = (0.0, 0.0, 0.0, 0.0, 0.0);
        for (res, jq, l, r) in &rows {
            let wt = if res.abs() < k {
                (1.0 - (res / k).powi(2)).powi(2)
            } else {
                0.0
            };
            let j = Vector5::new(jq.x, jq.y, jq.z, -l, -1.0);
            a += j * j.transpose() * wt;
            b += j * (wt * res);
            wsum += wt;
            wr2 += wt * res * res;
            sl += wt * l;
            sr += wt * r;
            sll += wt * l * l;
            srr += wt * r * r;
            slr += wt * l * r;
        }
        let cov_lr = slr / wsum - (sl / wsum) * (sr / wsum);
        let var_l = sll / wsum - (sl / wsum).powi(2);
        let var_r = srr / wsum - (sr / wsum).powi(2);
        let correlation = cov_lr / (var_l * var_r).max(1e-300).sqrt();
        let Some(inv) = a.try_inverse() else {
            return Err(SurfaceError::NoAlignment {
                correlation,
                needed: cfg.min_correlation,
            });
        };
        let variance = wr2 / (wsum - 5.0).max(1.0);
        result = Some(Alignment {
            samples: n,
            correlation,
            covariance: inv * variance,
        });
        if it == cfg.iterations {
            break;
        }
        let delta = -(inv * b);
        let dq = Vector3::new(delta[0], delta[1], delta[2]);
        q += dq;
        gain += delta[3];
        offset += delta[4];
        if !q.iter().all(|v| v.is_finite()) {
            return Err(SurfaceError::NoAlignment {
                correlation,
                needed: cfg.min_correlation,
            });
        }
        // converged: the plane moved by less than a micrometre at its distance
        if dq.norm() < 1e-6 * q.norm() * q.norm() {
            break;
        }
    }
    match result {
        Some(r) => Ok((q, r)),
        None => Err(SurfaceError::TooFewSamples {
            got: 0,
            needed: cfg.min_samples,
        }),
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use mts_hal::{CameraModel, Distortion, Intrinsics};
    use nalgebra::{Isometry3, Translation3, UnitQuaternion};

    /// A converging pair like the report's, half size: 0.2 m baseline, 0.3 m away.
    fn rig() -> StereoCalibration {
        let mut k = Intrinsics::prosilica_gc1290c_6mm();
        k.fx *= 0.5;
        k.fy *= 0.5;
        k.cx = (k.cx + 0.5) * 0.5 - 0.5;
        k.cy = (k.cy + 0.5) * 0.5 - 0.5;
        k.width /= 2;
        k.height /= 2;
        let cam = CameraModel {
            intrinsics: k,
            distortion: Distortion::default(),
        };
        // right camera 0.2 m along +x of the left, turned 2·atan(0.1/0.3) towards it
        let yaw = -2.0 * (0.1f64 / 0.3).atan();
        let right_in_left = Isometry3::from_parts(
            Translation3::new(0.2, 0.0, 0.0),
            UnitQuaternion::from_euler_angles(0.0, yaw, 0.0),
        );
        StereoCalibration {
            left: cam,
            right: cam,
            left_in_right: right_in_left.inverse(),
            registrations: Vec::new(),
        }
    }

    /// A mottled texture (sum of hashed-phase sines, 1.5–10 mm wavelengths) on the plane.
    fn texture(u: f64, v: f64) -> f64 {
        let mut g = 0.0;
        for k in 0..12 {
            let kf = k as f64;
            let lam = 1.5e-3 * (1.0 + 5.7 * ((kf * 0.618).fract()));
            let th = kf * 2.399;
            let ph = (kf * 12.9898).sin() * 43758.5453;
            g += ((u * th.cos() + v * th.sin()) * std::f64::consts::TAU / lam + ph).sin();
        }
        0.5 + 0.06 * g
    }

    /// Renders the textured plane into both images (no needle), grey in all three channels,
    /// with a dark ball of radius `ball.1` at `ball.0` in front of it when given.
    fn render_with(
        cal: &StereoCalibration,
        plane: &Plane,
        ball: Option<(Point3<f64>, f64)>,
    ) -> StereoFrame {
        render_scene(cal, plane, ball, None)
    }

    /// [`render_with`], the tissue pink instead of grey when `thread` is given, and a purple
    /// thread of radius `thread.2` from `thread.0` to `thread.1` in front of it.
    fn render_scene(
        cal: &StereoCalibration,
        plane: &Plane,
        ball: Option<(Point3<f64>, f64)>,
        thread: Option<(Point3<f64>, Point3<f64>, f64)>,
    ) -> StereoFrame {
        let (e1, e2) = crate::geometry::plane_basis(&plane.normal);
        let draw = |cam: &CameraModel, cam_in_left: &Isometry3<f64>| -> Image {
            let k = &cam.intrinsics;
            let mut img = Image::new(k.width, k.height);
            for v in 0..k.height {
                for u in 0..k.width {
                    let d = Vector3::new(
                        (f64::from(u) - k.cx) / k.fx,
                        (f64::from(v) - k.cy) / k.fy,
                        1.0,
                    );
                    let o = cam_in_left.translation.vector;
                    let dl = (cam_in_left.rotation * d).normalize();
                    let den = plane.normal.dot(&dl);
                    let s = plane.normal.dot(&(plane.point.coords - o)) / den;
                    let x = Point3::from(o + dl * s) - plane.point;
                    let mut g = texture(x.dot(&e1), x.dot(&e2));
                    if let Some((c, r)) = ball {
                        // the ray's nearest approach to the ball's centre
                        let t = (c.coords - o).dot(&dl);
                        let miss = (o + dl * t - c.coords).norm();
                        if miss < r && t < s {
                            g = 0.1 + 0.05 * (miss / r);
                        }
                    }
                    let mut rgb = [g, g, g];
                    if let Some((a, b, r)) = thread {
                        rgb = [g, 0.75 * g, 0.7 * g];
                        // the ray's nearest approach to the thread's segment
                        let (ab, ao) = (b - a, Point3::from(o) - a);
                        let m =
                            nalgebra::Matrix2::new(1.0, -dl.dot(&ab), dl.dot(&ab), -ab.dot(&ab));
                        if let Some(inv) = m.try_inverse() {
                            let st = inv * nalgebra::Vector2::new(-dl.dot(&ao), -ab.dot(&ao));
                            let (t, w) = (st[0], st[1].clamp(0.0, 1.0));
                            let miss = (o + dl * t - (a.coords + ab * w)).norm();
                            if miss < r && t < s {
                                rgb = [0.3, 0.1, 0.45];
                            }
                        }
                    }
                    let i = (v * k.width + u) as usize * 3;
                    for (c, x) in img.data[i..i + 3].iter_mut().zip(rgb) {
                        *c = (x * 255.0).clamp(0.0, 255.0) as u8;
                    }
                }
            }
            img
        };
        StereoFrame {
            left: draw(&cal.left, &Isometry3::identity()),
            right: draw(&cal.right, &cal.left_in_right.inverse()),
            timestamp: Default::default(),
        }
    }

    fn render(cal: &StereoCalibration, plane: &Plane) -> StereoFrame {
        render_with(cal, plane, None)
    }

    fn tissue() -> Plane {
        // the tissue 0.3 m in front, tilted 35° towards the cameras
        let n = UnitQuaternion::from_euler_angles(-35f64.to_radians(), 0.0, 0.0)
            * Vector3::new(0.0, 0.0, -1.0);
        Plane {
            point: Point3::new(0.0, 0.0, 0.3),
            normal: n,
        }
    }

    fn centre_region(cal: &StereoCalibration, half: f64) -> Vec<Point2<f64>> {
        let (w, h) = (
            f64::from(cal.left.intrinsics.width),
            f64::from(cal.left.intrinsics.height),
        );
        let (cx, cy, r) = (0.5 * w, 0.5 * h, half * h);
        vec![
            Point2::new(cx - r, cy - r),
            Point2::new(cx + r, cy - r),
            Point2::new(cx + r, cy + r),
            Point2::new(cx - r, cy + r),
        ]
    }

    /// The plane fitted over the image's centre from `guess`, with its normal's angle to
    /// `truth`'s (degrees) and its distance from `truth` (m).
    fn fit_centre(
        frame: &StereoFrame,
        cal: &StereoCalibration,
        guess: &Plane,
        truth: &Plane,
    ) -> (SurfacePlane, f64, f64) {
        let region = centre_region(cal, 0.2);
        let fit = fit_surface_plane(frame, cal, &region, guess, &SurfaceConfig::default())
            .expect("a plane");
        let angle = fit.plane.normal.angle(&truth.normal).to_degrees();
        let offset = truth.distance(&fit.plane.point).abs();
        (fit, angle, offset)
    }

    #[test]
    fn a_textured_plane_is_found_from_a_guess_two_millimetres_and_three_degrees_off() {
        let cal = rig();
        let truth = tissue();
        let frame = render(&cal, &truth);
        let guess = Plane {
            point: truth.point + truth.normal * 2e-3,
            normal: UnitQuaternion::from_euler_angles(0.0, 3f64.to_radians(), 0.0) * truth.normal,
        };
        let (fit, angle, offset) = fit_centre(&frame, &cal, &guess, &truth);
        assert!(fit.samples >= 1000, "{fit:?}");
        assert!(fit.correlation > 0.9, "{fit:?}");
        assert!(
            fit.normal_sigma < 0.05f64.to_radians() && fit.offset_sigma < 0.02e-3,
            "{fit:?}"
        );
        assert!(angle < 0.05, "normal {angle}° off ({fit:?})");
        assert!(offset < 0.02e-3, "plane {offset} m off ({fit:?})");
        // towards the cameras
        assert!(fit.plane.normal.dot(&(-fit.plane.point.coords)) > 0.0);
    }

    #[test]
    fn a_ball_over_the_tissue_drops_out() {
        // an instrument-sized ball 15 mm in front of the tissue, over a corner of the region:
        // the two cameras see it over different parts of the tissue
        let cal = rig();
        let truth = tissue();
        let (e1, _) = crate::geometry::plane_basis(&truth.normal);
        let ball = (truth.point + truth.normal * 15e-3 + e1 * 8e-3, 5e-3);
        let frame = render_with(&cal, &truth, Some(ball));
        let guess = Plane {
            point: truth.point + truth.normal * 1e-3,
            normal: UnitQuaternion::from_euler_angles(2f64.to_radians(), 0.0, 0.0) * truth.normal,
        };
        let (fit, angle, offset) = fit_centre(&frame, &cal, &guess, &truth);
        assert!(angle < 0.05, "normal {angle}° off ({fit:?})");
        assert!(offset < 0.02e-3, "plane {offset} m off ({fit:?})");
    }

    #[test]
    fn a_thread_hanging_over_the_tissue_does_not_turn_the_plane() {
        // a thread from 20 mm in front of the tissue down to it, across the region: a thin line
        // the two cameras see over different parts of the tissue
        let cal = rig();
        let truth = tissue();
        let (e1, e2) = crate::geometry::plane_basis(&truth.normal);
        let a = truth.point + truth.normal * 20e-3 + e2 * 12e-3;
        let b = truth.point - e1 * 3e-3 - e2 * 8e-3;
        let frame = render_scene(&cal, &truth, None, Some((a, b, 0.3e-3)));
        let guess = Plane {
            point: truth.point + truth.normal * 1e-3,
            normal: UnitQuaternion::from_euler_angles(2f64.to_radians(), 0.0, 0.0) * truth.normal,
        };
        let (fit, angle, offset) = fit_centre(&frame, &cal, &guess, &truth);
        assert!(angle < 0.1, "normal {angle}° off ({fit:?})");
        assert!(offset < 0.05e-3, "plane {offset} m off ({fit:?})");
        // every pixel is one colour when all are aligned: the thread's are dropped
        let all = fit_surface_plane(
            &frame,
            &cal,
            &centre_region(&cal, 0.2),
            &guess,
            &SurfaceConfig {
                tissue_sigmas: None,
                ..SurfaceConfig::default()
            },
        )
        .expect("a plane");
        assert!(all.samples > fit.samples, "{all:?} vs {fit:?}");
    }

    #[test]
    fn a_blank_region_or_a_bad_input_is_a_typed_error() {
        let cal = rig();
        let truth = tissue();
        let mut frame = render(&cal, &truth);
        let region = centre_region(&cal, 0.2);
        let cfg = SurfaceConfig::default();
        for b in frame.left.data.iter_mut() {
            *b = 128;
        }
        assert!(matches!(
            fit_surface_plane(&frame, &cal, &region, &truth, &cfg),
            Err(SurfaceError::NoAlignment { .. })
        ));
        frame.right.data.truncate(10);
        assert!(matches!(
            fit_surface_plane(&frame, &cal, &region, &truth, &cfg),
            Err(SurfaceError::BadImage { .. })
        ));
        let frame = render(&cal, &truth);
        assert!(matches!(
            fit_surface_plane(&frame, &cal, &region[..2], &truth, &cfg),
            Err(SurfaceError::BadRegion { .. })
        ));
        let off = [
            Point2::new(-500.0, -500.0),
            Point2::new(-400.0, -500.0),
            Point2::new(-400.0, -400.0),
        ];
        assert!(matches!(
            fit_surface_plane(&frame, &cal, &off, &truth, &cfg),
            Err(SurfaceError::BadRegion { .. })
        ));
        let bad = SurfaceConfig {
            min_correlation: 1.5,
            ..cfg
        };
        assert!(matches!(
            fit_surface_plane(&frame, &cal, &region, &truth, &bad),
            Err(SurfaceError::BadConfig {
                field: "min_correlation"
            })
        ));
    }
}
