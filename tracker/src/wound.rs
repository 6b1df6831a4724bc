//! The wound's line traced in a stereo pair, from a surgeon's rough clicks.
//!
//! A surgeon marks the wound by clicking along it in the left and the right image; each click is
//! a pixel or two off (the hand, the wound's width on screen). Triangulated, those clicks put the
//! wound's line a millimetre or two off in places, and every bite is laid across that line. The
//! wound itself is in the images, though: a cleft darker than the skin around it. So, per image,
//! [`trace_wound`]
//!
//! 1. smooths the clicks as a digitised curve ([`crate::polyline`]) and walks along it every
//!    [`WoundTraceConfig::step_px`];
//! 2. at each step reads the grey-level profile across the curve, ±[`WoundTraceConfig::search_px`],
//!    and takes the darkness-weighted centre of the dark band deepest in it — one band, darker than
//!    the profile's ends by at least [`WoundTraceConfig::min_contrast`], narrower than the window
//!    (an instrument's shaft across the wound is not a line) and not rivalled by a second band as
//!    dark (a thread beside it);
//! 3. carries each centre along its camera ray onto the tissue's surface plane (measured, e.g., by
//!    [`crate::fit_surface_plane`]).
//!
//! Both images' points, placed along the wound by where they project onto the left clicks' curve,
//! are fitted with one [`PolyCurve`]; points farther from it than
//! [`WoundTraceConfig::outlier_sigmas`] robust standard deviations (at least
//! [`WoundTraceConfig::outlier_floor`]) are dropped and the curve fitted again. The wound's
//! extent along its line stays the surgeon's: the traced line is read at the left clicks' own
//! places. All in the left camera frame, metres; pixels only where a name says `px`.

use crate::geometry::undistort;
use crate::polyline::{arc_lengths, project_onto, resample, PolyCurve};
use crate::surface::Plane;
use crate::Side;
use mts_hal::{CameraModel, Image, StereoCalibration, StereoFrame};
use nalgebra::{Isometry3, Point2, Point3, Vector2, Vector3};
use thiserror::Error;

/// How the wound is traced.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct WoundTraceConfig {
    /// Spacing of the profiles along the clicked curve, px.
    pub step_px: f64,
    /// Half-length of each profile across the curve, px: more than the clicks can be off.
    pub search_px: f64,
    /// Least depth of the wound's band below the profile's ends, grey levels (0–255).
    pub min_contrast: f64,
    /// A second dark band at least this fraction as deep as the deepest, apart from it, makes a
    /// profile ambiguous (dropped).
    pub rival_fraction: f64,
    /// Highest degree of the polynomials (clicks in each image, the traced line).
    pub max_degree: usize,
    /// Points farther from the fitted line than this many robust standard deviations of the
    /// distances are outliers...
    pub outlier_sigmas: f64,
    /// ... and never nearer than this, m.
    pub outlier_floor: f64,
    /// Least fraction of the profiles (both images) that must find the wound.
    pub min_found: f64,
    /// How far past (or short of) each clicked end the wound's end is looked for, px.
    pub end_search_px: f64,
}

impl Default for WoundTraceConfig {
    /// Profiles every 2 px, ±12 px long; a band 8 grey levels deep, rivals at 70 %; degree ≤ 5;
    /// outliers past 3σ and 0.3 mm; at least 30 % of the profiles found; ends looked for 16 px
    /// either side of the clicked ones.
    fn default() -> Self {
        Self {
            step_px: 2.0,
            search_px: 12.0,
            min_contrast: 8.0,
            rival_fraction: 0.7,
            max_degree: 5,
            outlier_sigmas: 3.0,
            outlier_floor: 3e-4,
            min_found: 0.3,
            end_search_px: 16.0,
        }
    }
}

impl WoundTraceConfig {
    fn validate(&self) -> Result<(), WoundTraceError> {
        let checks: [(&'static str, bool); 9] = [
            ("end_search_px", (0.0..=200.0).contains(&self.end_search_px)),
            ("step_px", self.step_px >= 0.25 && self.step_px.is_finite()),
            (
                "search_px",
                self.search_px >= 3.0 && self.search_px <= 200.0,
            ),
            (
                "min_contrast",
                self.min_contrast > 0.0 && self.min_contrast < 255.0,
            ),
            (
                "rival_fraction",
                self.rival_fraction > 0.0 && self.rival_fraction <= 1.0,
            ),
            ("max_degree", (1..=9).contains(&self.max_degree)),
            (
                "outlier_sigmas",
                self.outlier_sigmas > 0.0 && self.outlier_sigmas.is_finite(),
            ),
            (
                "outlier_floor",
                self.outlier_floor >= 0.0 && self.outlier_floor.is_finite(),
            ),
            ("min_found", (0.0..=1.0).contains(&self.min_found)),
        ];
        match checks.iter().find(|(_, ok)| !ok) {
            Some((field, _)) => Err(WoundTraceError::BadConfig { field }),
            None => Ok(()),
        }
    }
}

/// The traced wound.
#[derive(Debug, Clone, PartialEq)]
pub struct WoundTrace {
    /// The wound's line at the left clicks' places along it (as many points, first and last at
    /// the clicked ends), on the surface plane, m.
    pub path: Vec<Point3<f64>>,
    /// Whether each end (the first click's, the last's) is where the images show the wound's
    /// end (`false`: the click's, the images' end not found or beyond
    /// [`WoundTraceConfig::end_search_px`] of it).
    pub ends_traced: [bool; 2],
    /// How far along the wound each end moved from the click's, m (positive: towards the last
    /// click's end).
    pub ends_moved: [f64; 2],
    /// Profiles inside the clicked ends that found the wound, per image (left, right), of
    /// [`WoundTrace::profiles`].
    pub found: [usize; 2],
    /// Profiles read, per image.
    pub profiles: [usize; 2],
    /// Points dropped as outliers of the fitted line.
    pub outliers: usize,
    /// RMS distance of the kept points from the fitted line, m.
    pub rms: f64,
    /// Largest distance of the returned line from the clicks' own line (on the plane), m: how
    /// far the trace moved the wound.
    pub moved: f64,
}

/// Why the wound could not be traced.
#[derive(Debug, Clone, PartialEq, Error)]
pub enum WoundTraceError {
    /// An image is empty, malformed or not the calibration's size.
    #[error("{side} image unusable for the wound trace: {reason}")]
    BadImage {
        /// Which image.
        side: Side,
        /// What is wrong.
        reason: String,
    },
    /// The clicks of an image are unusable.
    #[error("{side} clicks unusable for the wound trace: {reason}")]
    BadClicks {
        /// Which image.
        side: Side,
        /// What is wrong.
        reason: String,
    },
    /// The surface plane is unusable (not finite, or seen edge-on).
    #[error("wound trace: {reason}")]
    BadPlane {
        /// What is wrong.
        reason: String,
    },
    /// A configuration value is out of range.
    #[error("wound trace configuration: `{field}` out of range")]
    BadConfig {
        /// Field name.
        field: &'static str,
    },
    /// Too few profiles found the wound (not visible, covered, or the clicks far off it).
    #[error("the wound was found in {found} of {profiles} profiles, need {needed}")]
    NotFound {
        /// Profiles that found it.
        found: usize,
        /// Profiles read.
        profiles: usize,
        /// Needed.
        needed: usize,
    },
}

/// Traces the wound in `frame` from the surgeon's clicks (`clicks[0]` left-image pixels,
/// `clicks[1]` right, each ordered along the wound from the same end) onto `plane` (the tissue's
/// surface, left camera frame) with the calibration `cal` (see the module docs).
///
/// # Errors
/// [`WoundTraceError::BadConfig`]; [`WoundTraceError::BadImage`] for an image that is not the
/// calibration's size; [`WoundTraceError::BadClicks`] for fewer than two finite clicks in an
/// image or clicks whose rays miss the plane; [`WoundTraceError::BadPlane`];
/// [`WoundTraceError::NotFound`] when fewer than [`WoundTraceConfig::min_found`] of the profiles
/// (or fewer than eight) find the wound.
pub fn trace_wound(
    frame: &StereoFrame,
    cal: &StereoCalibration,
    clicks: [&[Point2<f64>]; 2],
    plane: &Plane,
    cfg: &WoundTraceConfig,
) -> Result<WoundTrace, WoundTraceError> {
    cfg.validate()?;
    if !(plane.normal.iter().all(|v| v.is_finite())
        && plane.point.coords.iter().all(|v| v.is_finite())
        && (plane.normal.norm() - 1.0).abs() < 1e-6)
    {
        return Err(WoundTraceError::BadPlane {
            reason: "the surface plane is not finite or its normal not a unit vector".into(),
        });
    }
    let right_in_left = cal.left_in_right.inverse();
    let views = [
        (Side::Left, &frame.left, &cal.left, Isometry3::identity()),
        (Side::Right, &frame.right, &cal.right, right_in_left),
    ];
    // the left clicks on the plane: where along the wound every point is
    for (side, c) in [(Side::Left, clicks[0]), (Side::Right, clicks[1])] {
        if c.len() < 2 || c.iter().any(|p| !(p.x.is_finite() && p.y.is_finite())) {
            return Err(WoundTraceError::BadClicks {
                side,
                reason: format!("{} clicks, need two finite ones", c.len()),
            });
        }
    }
    let reference: Vec<Point3<f64>> = clicks[0]
        .iter()
        .map(|px| on_plane(&cal.left, &Isometry3::identity(), plane, px))
        .collect::<Option<_>>()
        .ok_or_else(|| WoundTraceError::BadClicks {
            side: Side::Left,
            reason: "a click's ray misses the surface plane".into(),
        })?;
    // the left clicks' line run on past its ends: where along the wound a point is, also
    // beyond a clicked end that falls short of the wound's
    let reach = cfg.end_search_px * pixel_size(&cal.left, &reference);
    let extended = extend(&reference, reach);
    let along = |q: &Point3<f64>| project_onto(&extended, q).map_or(0.0, |(s, _)| s - reach);
    // the wound's direction at its two ends, on the plane
    let nref = reference.len();
    let ends_dir = [
        (reference[1.min(nref - 1)] - reference[0])
            .try_normalize(1e-15)
            .unwrap_or_default(),
        (reference[nref - 1] - reference[nref.saturating_sub(2)])
            .try_normalize(1e-15)
            .unwrap_or_default(),
    ];
    let mut points = Vec::new();
    let mut s = Vec::new();
    let (mut found, mut profiles) = ([0usize; 2], [0usize; 2]);
    // per image, the ends' places along the wound where the images show them
    let mut ends: [Vec<f64>; 2] = [Vec::new(), Vec::new()];
    for (k, (side, img, cam, cam_in_left)) in views.iter().enumerate() {
        let luma = Luma::of(img, cam, *side)?;
        let curve = clicked_curve(clicks[k], cfg.max_degree);
        let walk = walk_along(&curve, cfg.step_px, cfg.end_search_px);
        profiles[k] = walk.iter().filter(|w| w.inside).count();
        let bands: Vec<Option<Band>> = walk
            .iter()
            .map(|w| band_at(&luma, &w.at, &w.normal, cfg))
            .collect();
        let Some(run) = wound_run(&walk, &bands) else {
            continue;
        };
        for i in run.clone() {
            let (Some(b), w) = (bands[i], &walk[i]) else {
                continue;
            };
            if let Some(q) = on_plane(cam, cam_in_left, plane, &(w.at + w.normal * b.offset)) {
                found[k] += usize::from(w.inside);
                s.push(along(&q));
                points.push(q);
            }
        }
        // each end: the last profile of the run, moved on by the step's fraction its darkness
        // says, less the band's half-width (a dark line's end shows as far past its centre
        // line's end as the line is wide)
        for (end, (i, j)) in [
            (run.start, run.start.checked_sub(1)),
            (run.end - 1, Some(run.end)),
        ]
        .into_iter()
        .enumerate()
        {
            let Some(b) = bands[i] else { continue };
            // the next profile's darkness where the line would run on (a band too faint or too
            // broken to be taken still says how dark it is there)
            let depth_on = j.filter(|j| *j < walk.len()).map_or(0.0, |j| {
                bands[j].map_or_else(
                    || {
                        let w = &walk[j];
                        darkness_near(&luma, &(w.at + w.normal * b.offset), &w.normal, cfg)
                    },
                    |o| o.depth,
                )
            });
            let frac = ((b.depth - 0.5 * run_depth(&bands, &run)) / (b.depth - depth_on).max(1e-9))
                .clamp(0.0, 1.0);
            let w = &walk[i];
            let outward = if end == 0 { -w.tangent } else { w.tangent };
            let c = w.at + w.normal * b.offset;
            // the half-width taken off on the plane, across the wound: a pixel along an
            // obliquely seen wound spans more of it than one across
            let at = |px: Point2<f64>| on_plane(cam, cam_in_left, plane, &px);
            let (Some(q), Some(qa), Some(qb)) = (
                at(c + outward * (frac * cfg.step_px)),
                at(c + w.normal * b.half_width),
                at(c - w.normal * b.half_width),
            ) else {
                continue;
            };
            let across = qa - qb;
            let half_width = 0.5 * (across - ends_dir[end] * across.dot(&ends_dir[end])).norm();
            let inward = if end == 0 { half_width } else { -half_width };
            ends[end].push(along(&q) + inward);
        }
    }
    let total: usize = profiles.iter().sum();
    let needed = ((cfg.min_found * total as f64).ceil() as usize).max(8);
    let got: usize = found.iter().sum();
    if got < needed {
        return Err(WoundTraceError::NotFound {
            found: got,
            profiles: total,
            needed,
        });
    }
    // fit, drop the outliers, fit again
    let mut keep = vec![true; points.len()];
    let mut curve = None;
    for _ in 0..3 {
        let (ks, kp): (Vec<f64>, Vec<Point3<f64>>) = s
            .iter()
            .zip(&points)
            .zip(&keep)
            .filter(|(_, &k)| k)
            .map(|((s, p), _)| (*s, *p))
            .unzip();
        let Some(c) = PolyCurve::fit(&ks, &kp, cfg.max_degree) else {
            break;
        };
        let dist: Vec<f64> = s
            .iter()
            .zip(&points)
            .map(|(s, p)| (p - c.at(*s)).norm())
            .collect();
        let mut kept: Vec<f64> = dist
            .iter()
            .zip(&keep)
            .filter(|(_, &k)| k)
            .map(|(d, _)| *d)
            .collect();
        let mid = kept.len() / 2;
        let median = *kept.select_nth_unstable_by(mid, f64::total_cmp).1;
        let limit = (cfg.outlier_sigmas * 1.4826 * median).max(cfg.outlier_floor);
        let next: Vec<bool> = dist.iter().map(|d| *d <= limit).collect();
        curve = Some(c);
        if next == keep || next.iter().filter(|k| **k).count() < needed {
            break;
        }
        keep = next;
    }
    let curve = curve.ok_or(WoundTraceError::NotFound {
        found: got,
        profiles: total,
        needed,
    })?;
    let kept: Vec<f64> = s
        .iter()
        .zip(&points)
        .zip(&keep)
        .filter(|(_, &k)| k)
        .map(|((s, p), _)| (p - curve.at(*s)).norm_squared())
        .collect();
    let rms = (kept.iter().sum::<f64>() / kept.len().max(1) as f64).sqrt();
    // the ends: where both images (or the one that shows it) put it, if within reach of the
    // click; else the click
    let clicked_s = arc_lengths(&reference);
    let length = clicked_s.last().copied().unwrap_or(0.0);
    let mut traced_end = [false; 2];
    let mut end_s = [0.0, length];
    for (e, list) in ends.iter().enumerate() {
        let near: Vec<f64> = list
            .iter()
            .copied()
            .filter(|v| (v - end_s[e]).abs() <= reach)
            .collect();
        if !near.is_empty() {
            end_s[e] = near.iter().sum::<f64>() / near.len() as f64;
            traced_end[e] = true;
        }
    }
    if end_s[1] - end_s[0] < 0.5 * length {
        // the images' ends contradict the clicks: keep the clicked extent
        end_s = [0.0, length];
        traced_end = [false; 2];
    }
    // read at the left clicks' places, spread over the traced extent, kept on the plane
    let scale = if length > 0.0 {
        (end_s[1] - end_s[0]) / length
    } else {
        1.0
    };
    let path: Vec<Point3<f64>> = clicked_s
        .iter()
        .map(|s| {
            let p = curve.at(end_s[0] + s * scale);
            p - plane.normal * plane.distance(&p)
        })
        .collect();
    let moved = path
        .iter()
        .filter_map(|p| project_onto(&reference, p).map(|(_, d)| d))
        .fold(0.0, f64::max);
    Ok(WoundTrace {
        path,
        ends_traced: traced_end,
        ends_moved: [end_s[0], end_s[1] - length],
        found,
        profiles,
        outliers: keep.iter().filter(|k| !**k).count(),
        rms,
        moved,
    })
}

/// The clicks of one image smoothed as a digitised curve, as points `(x, y, 0)` in px.
fn clicked_curve(clicks: &[Point2<f64>], max_degree: usize) -> Vec<Point3<f64>> {
    let pts: Vec<Point3<f64>> = clicks.iter().map(|p| Point3::new(p.x, p.y, 0.0)).collect();
    crate::polyline::smooth_polyline(&pts, max_degree)
}

/// Where the ray of pixel `px` of camera `cam` (at `cam_in_left`) meets `plane`, left frame.
fn on_plane(
    cam: &CameraModel,
    cam_in_left: &Isometry3<f64>,
    plane: &Plane,
    px: &Point2<f64>,
) -> Option<Point3<f64>> {
    if !(px.x.is_finite() && px.y.is_finite()) {
        return None;
    }
    let x = undistort(cam, px);
    let origin = Point3::from(cam_in_left.translation.vector);
    let dir = cam_in_left.rotation * Vector3::new(x.x, x.y, 1.0);
    let den = plane.normal.dot(&dir);
    if den.abs() < 1e-9 {
        return None;
    }
    let u = plane.normal.dot(&(plane.point - origin)) / den;
    (u > 0.0 && u.is_finite()).then(|| origin + dir * u)
}

/// An image's grey levels (Rec. 601 luma) as `f32`, sampled bilinearly.
struct Luma {
    data: Vec<f32>,
    width: usize,
    height: usize,
}

impl Luma {
    fn of(img: &Image, cam: &CameraModel, side: Side) -> Result<Self, WoundTraceError> {
        let (w, h) = (cam.intrinsics.width, cam.intrinsics.height);
        if !img.is_well_formed() || img.width != w || img.height != h || w < 4 || h < 4 {
            return Err(WoundTraceError::BadImage {
                side,
                reason: format!(
                    "{}x{} with {} bytes, calibration says {w}x{h}",
                    img.width,
                    img.height,
                    img.data.len()
                ),
            });
        }
        let data = img
            .data
            .chunks_exact(3)
            .map(|px| {
                0.299 * f32::from(px[0]) + 0.587 * f32::from(px[1]) + 0.114 * f32::from(px[2])
            })
            .collect();
        Ok(Self {
            data,
            width: w as usize,
            height: h as usize,
        })
    }

    /// The grey level at `p` (px), `None` outside the image's interior.
    fn at(&self, p: &Point2<f64>) -> Option<f64> {
        if !(p.x >= 0.0
            && p.y >= 0.0
            && p.x < (self.width - 1) as f64
            && p.y < (self.height - 1) as f64)
        {
            return None;
        }
        let (x0, y0) = (p.x.floor() as usize, p.y.floor() as usize);
        let (fx, fy) = (p.x - x0 as f64, p.y - y0 as f64);
        let v = |x: usize, y: usize| f64::from(self.data[y * self.width + x]);
        let a = v(x0, y0) * (1.0 - fx) + v(x0 + 1, y0) * fx;
        let b = v(x0, y0 + 1) * (1.0 - fx) + v(x0 + 1, y0 + 1) * fx;
        Some(a * (1.0 - fy) + b * fy)
    }
}

/// Profile samples per px.
const PER_PX: f64 = 2.0;

/// One dark band across the clicked curve.
#[derive(Debug, Clone, Copy, PartialEq)]
struct Band {
    /// Offset of its centre from the profile's, along the normal, px.
    offset: f64,
    /// Its depth below the profile's ends, grey levels.
    depth: f64,
    /// Half its width at half its depth, px.
    half_width: f64,
}

/// A place of the walk along the clicked curve.
#[derive(Debug, Clone, Copy, PartialEq)]
struct WalkPoint {
    at: Point2<f64>,
    tangent: Vector2<f64>,
    normal: Vector2<f64>,
    /// Between the clicked ends (not on their extensions).
    inside: bool,
}

/// Every `step` px along `curve` (px, `z = 0`), run on `reach` px past both ends along their
/// tangents.
fn walk_along(curve: &[Point3<f64>], step: f64, reach: f64) -> Vec<WalkPoint> {
    let dense: Vec<Point2<f64>> = resample(curve, step)
        .iter()
        .map(|p| Point2::new(p.x, p.y))
        .collect();
    let n = dense.len();
    let tangent = |i: usize| {
        let (a, b) = (dense[i.saturating_sub(1)], dense[(i + 1).min(n - 1)]);
        (b - a).try_normalize(1e-12)
    };
    let point = |at: Point2<f64>, t: Vector2<f64>, inside: bool| WalkPoint {
        at,
        tangent: t,
        normal: Vector2::new(-t.y, t.x),
        inside,
    };
    let mut walk = Vec::with_capacity(n + 2 * (reach / step) as usize + 2);
    if n < 2 {
        return walk;
    }
    let extra = (reach / step).ceil() as usize;
    if let Some(t) = tangent(0) {
        for k in (1..=extra).rev() {
            walk.push(point(dense[0] - t * (k as f64 * step), t, false));
        }
    }
    for (i, p) in dense.iter().enumerate() {
        if let Some(t) = tangent(i) {
            walk.push(point(*p, t, true));
        }
    }
    if let Some(t) = tangent(n - 1) {
        for k in 1..=extra {
            walk.push(point(dense[n - 1] + t * (k as f64 * step), t, false));
        }
    }
    walk
}

/// `line` run on by `reach` m past both ends along their last segments.
fn extend(line: &[Point3<f64>], reach: f64) -> Vec<Point3<f64>> {
    let n = line.len();
    if n < 2 {
        return line.to_vec();
    }
    let dir = |a: Point3<f64>, b: Point3<f64>| (b - a).try_normalize(1e-15).unwrap_or_default();
    let mut out = Vec::with_capacity(n + 2);
    out.push(line[0] - dir(line[0], line[1]) * reach);
    out.extend_from_slice(line);
    out.push(line[n - 1] + dir(line[n - 2], line[n - 1]) * reach);
    out
}

/// About how many metres one pixel of `cam` spans at `points` (their mean depth over the focal
/// length).
fn pixel_size(cam: &CameraModel, points: &[Point3<f64>]) -> f64 {
    let z = points.iter().map(|p| p.z).sum::<f64>() / points.len().max(1) as f64;
    (z / cam.intrinsics.fx).abs()
}

/// The median depth of the bands found in `run`.
fn run_depth(bands: &[Option<Band>], run: &std::ops::Range<usize>) -> f64 {
    let mut d: Vec<f64> = bands[run.clone()]
        .iter()
        .flatten()
        .map(|b| b.depth)
        .collect();
    if d.is_empty() {
        return 0.0;
    }
    let mid = d.len() / 2;
    *d.select_nth_unstable_by(mid, f64::total_cmp).1
}

/// The walk's stretch the wound runs along: from the middle of the clicked part outwards while
/// the band is found at least half as deep as its median (gaps of up to [`MAX_GAP`] profiles
/// bridged: a thread or a glint across it); `None` when the middle finds no band near it.
fn wound_run(walk: &[WalkPoint], bands: &[Option<Band>]) -> Option<std::ops::Range<usize>> {
    let inside: Vec<usize> = (0..walk.len()).filter(|i| walk[*i].inside).collect();
    let mid = *inside.get(inside.len() / 2)?;
    let all = 0..bands.len();
    let floor = 0.5 * run_depth(bands, &all);
    let strong = |i: usize| bands[i].is_some_and(|b| b.depth >= floor);
    // the found profile nearest the middle
    let start = (0..=MAX_GAP)
        .flat_map(|d| [mid.checked_sub(d), Some(mid + d)])
        .flatten()
        .find(|i| *i < bands.len() && strong(*i))?;
    let (mut lo, mut hi) = (start, start);
    let mut gap = 0;
    let mut i = start;
    while i > 0 && gap <= MAX_GAP {
        i -= 1;
        if strong(i) {
            lo = i;
            gap = 0;
        } else {
            gap += 1;
        }
    }
    gap = 0;
    i = start;
    while i + 1 < bands.len() && gap <= MAX_GAP {
        i += 1;
        if strong(i) {
            hi = i;
            gap = 0;
        } else {
            gap += 1;
        }
    }
    Some(lo..hi + 1)
}

/// Profiles without the band that a run of the wound bridges.
const MAX_GAP: usize = 3;

/// The stretch `lo..=hi` widened on both sides while `dark` stays above `level`.
fn spread(dark: &[f64], mut lo: usize, mut hi: usize, level: f64) -> (usize, usize) {
    while lo > 0 && dark[lo - 1] > level {
        lo -= 1;
    }
    while hi + 1 < dark.len() && dark[hi + 1] > level {
        hi += 1;
    }
    (lo, hi)
}

/// How much darker than the profile's ends the profile across `p` along `n` is within
/// [`NEAR_PX`] of `p`, grey levels (0 when it leaves the image).
fn darkness_near(luma: &Luma, p: &Point2<f64>, n: &Vector2<f64>, cfg: &WoundTraceConfig) -> f64 {
    let half = (cfg.search_px * PER_PX).round() as i64;
    let edge = (3.0 * PER_PX) as i64;
    let mut ends = Vec::with_capacity(2 * edge as usize);
    for k in (-half..-half + edge).chain(half - edge + 1..=half) {
        match luma.at(&(p + n * (k as f64 / PER_PX))) {
            Some(v) => ends.push(v),
            None => return 0.0,
        }
    }
    let mid = ends.len() / 2;
    let base = *ends.select_nth_unstable_by(mid, f64::total_cmp).1;
    let near = (NEAR_PX * PER_PX).round() as i64;
    (-near..=near)
        .filter_map(|k| luma.at(&(p + n * (k as f64 / PER_PX))))
        .map(|v| base - v)
        .fold(0.0, f64::max)
}

/// Half-length of the stretch of a profile [`darkness_near`] looks at, px.
const NEAR_PX: f64 = 3.0;

/// The one dark band of the profile across `p` along `n`, or `None` if the profile leaves the
/// image or has no such band (see the module docs).
fn band_at(luma: &Luma, p: &Point2<f64>, n: &Vector2<f64>, cfg: &WoundTraceConfig) -> Option<Band> {
    let half = (cfg.search_px * PER_PX).round() as i64;
    let mut prof = Vec::with_capacity((2 * half + 1) as usize);
    for k in -half..=half {
        prof.push(luma.at(&(p + n * (k as f64 / PER_PX)))?);
    }
    // the skin's level: the median of the profile's outer 3 px at both ends
    let edge = (3.0 * PER_PX) as usize;
    let mut ends: Vec<f64> = prof[..edge]
        .iter()
        .chain(&prof[prof.len() - edge..])
        .copied()
        .collect();
    let mid = ends.len() / 2;
    let base = *ends.select_nth_unstable_by(mid, f64::total_cmp).1;
    let dark: Vec<f64> = prof.iter().map(|v| (base - v).max(0.0)).collect();
    let (imax, dmax) = dark
        .iter()
        .copied()
        .enumerate()
        .max_by(|a, b| a.1.total_cmp(&b.1))?;
    if dmax < cfg.min_contrast {
        return None;
    }
    // the band: where the darkness stays above half its peak; it must not reach the window's end
    let half_peak = 0.5 * dmax;
    let (lo, hi) = spread(&dark, imax, imax, half_peak);
    if lo == 0 || hi + 1 == dark.len() {
        return None;
    }
    // a rival: another band as dark, apart from this one by more than its width
    let width = hi - lo + 1;
    let rival = dark
        .iter()
        .enumerate()
        .any(|(i, d)| (i + width < lo || i > hi + width) && *d >= cfg.rival_fraction * dmax);
    if rival {
        return None;
    }
    // the darkness-weighted centre over the band and its flanks down to a quarter of the peak
    let (a, b) = spread(&dark, lo, hi, 0.25 * dmax);
    let (mut sw, mut swk) = (0.0, 0.0);
    for (i, d) in dark.iter().enumerate().take(b + 1).skip(a) {
        sw += d;
        swk += d * (i as f64 - half as f64) / PER_PX;
    }
    // the half-width at half depth, the crossings interpolated
    let cross = |inner: usize, outer: usize| {
        let (di, dout) = (dark[inner], dark[outer]);
        let f = ((di - half_peak) / (di - dout).max(1e-9)).clamp(0.0, 1.0);
        inner as f64 + f * (outer as f64 - inner as f64)
    };
    let half_width = 0.5 * (cross(hi, hi + 1) - cross(lo, lo - 1)) / PER_PX;
    (sw > 0.0).then(|| Band {
        offset: swk / sw,
        depth: dmax,
        half_width,
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use mts_hal::{Distortion, Intrinsics};

    fn camera(w: u32, h: u32) -> CameraModel {
        CameraModel {
            intrinsics: Intrinsics {
                fx: 800.0,
                fy: 800.0,
                cx: f64::from(w) / 2.0,
                cy: f64::from(h) / 2.0,
                width: w,
                height: h,
            },
            distortion: Distortion::default(),
        }
    }

    fn flat(w: u32, h: u32, level: u8) -> Image {
        let mut img = Image::new(w, h);
        img.data.fill(level);
        img
    }

    /// A dark vertical band of `width` px centred at column `x0` on skin of grey `skin`.
    fn band(img: &mut Image, x0: f64, width: f64, depth: f64) {
        let w = img.width as usize;
        for (i, px) in img.data.chunks_exact_mut(3).enumerate() {
            let x = (i % w) as f64;
            let cover = ((width / 2.0 + 0.5) - (x - x0).abs()).clamp(0.0, 1.0);
            let v = f64::from(px[0]) - depth * cover;
            px.fill(v.round().clamp(0.0, 255.0) as u8);
        }
    }

    #[test]
    fn a_profile_finds_the_band_centre_to_a_fraction_of_a_pixel() {
        let cam = camera(200, 100);
        let mut img = flat(200, 100, 180);
        band(&mut img, 103.3, 6.0, 60.0);
        let luma = Luma::of(&img, &cam, Side::Left).expect("image");
        let cfg = WoundTraceConfig::default();
        // the clicked point 4 px left of the band's centre: the offset brings it back
        let b = band_at(&luma, &Point2::new(99.3, 50.0), &Vector2::x(), &cfg).expect("band");
        let off = b.offset;
        // 6 px wide: half-width 3 px at half depth
        assert!((b.half_width - 3.0).abs() < 0.5, "{b:?}");
        assert!((off - 4.0).abs() < 0.15, "{off}");
        // nothing dark: no band
        let blank = Luma::of(&flat(200, 100, 180), &cam, Side::Left).expect("image");
        assert!(band_at(&blank, &Point2::new(99.3, 50.0), &Vector2::x(), &cfg).is_none());
        // a second band as dark 9 px away: ambiguous
        band(&mut img, 112.3, 6.0, 60.0);
        let luma = Luma::of(&img, &cam, Side::Left).expect("image");
        assert!(band_at(&luma, &Point2::new(103.3, 50.0), &Vector2::x(), &cfg).is_none());
        // a band wider than the window (an instrument's shaft): not a line
        let mut wide = flat(200, 100, 180);
        band(&mut wide, 100.0, 40.0, 120.0);
        let luma = Luma::of(&wide, &cam, Side::Left).expect("image");
        assert!(band_at(&luma, &Point2::new(100.0, 50.0), &Vector2::x(), &cfg).is_none());
    }

    #[test]
    fn bad_input_is_refused_by_name() {
        let cam = camera(64, 48);
        let cal = StereoCalibration {
            left: cam,
            right: cam,
            left_in_right: Isometry3::translation(-0.1, 0.0, 0.0),
            registrations: vec![],
        };
        let frame = StereoFrame {
            left: flat(64, 48, 100),
            right: flat(64, 48, 100),
            timestamp: std::time::Duration::ZERO,
        };
        let plane = Plane {
            point: Point3::new(0.0, 0.0, 0.3),
            normal: -Vector3::z(),
        };
        let clicks = [Point2::new(10.0, 24.0), Point2::new(50.0, 24.0)];
        let cfg = WoundTraceConfig::default();
        let err = trace_wound(&frame, &cal, [&clicks, &clicks], &plane, &cfg).unwrap_err();
        assert!(
            matches!(err, WoundTraceError::NotFound { found: 0, .. }),
            "{err}"
        );
        let err = trace_wound(&frame, &cal, [&clicks[..1], &clicks], &plane, &cfg).unwrap_err();
        assert!(
            matches!(
                err,
                WoundTraceError::BadClicks {
                    side: Side::Left,
                    ..
                }
            ),
            "{err}"
        );
        let mut small = frame.clone();
        small.right = flat(32, 48, 100);
        let err = trace_wound(&small, &cal, [&clicks, &clicks], &plane, &cfg).unwrap_err();
        assert!(
            matches!(
                err,
                WoundTraceError::BadImage {
                    side: Side::Right,
                    ..
                }
            ),
            "{err}"
        );
        let bad = WoundTraceConfig {
            step_px: f64::NAN,
            ..cfg
        };
        let err = trace_wound(&frame, &cal, [&clicks, &clicks], &plane, &bad).unwrap_err();
        assert_eq!(err, WoundTraceError::BadConfig { field: "step_px" });
        let edge_on = Plane {
            normal: Vector3::new(f64::NAN, 0.0, 0.0),
            ..plane
        };
        let err = trace_wound(&frame, &cal, [&clicks, &clicks], &edge_on, &cfg).unwrap_err();
        assert!(matches!(err, WoundTraceError::BadPlane { .. }), "{err}");
    }
}
