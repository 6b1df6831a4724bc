//! The stereo needle tracker: segmentation → (without a prior: affine CPD ellipse fit per image →
//! dense epipolar correspondences along the fitted ellipses → triangulation → plane and
//! fixed-radius circle fit) → model-to-image refinement in both images → radius check → visible
//! ends → `N_T`, `N_S` poses with a covariance → Kalman filter on the tip pose.

use std::time::Duration;

use mts_hal::{CameraModel, StereoCalibration, StereoFrame, SutureNeedle};
use nalgebra::{
    DMatrix, DVector, Isometry3, Matrix2, Matrix3, Matrix5, Matrix6, Point3, Rotation3,
    Translation3, UnitQuaternion, Vector2, Vector3,
};
use serde::{Deserialize, Serialize};

use crate::coldstart::{frame_on_circle, ransac_circles, stereo_points, ColdStartSettings};
use crate::cpd::{Cpd, CpdConfig, CpdResult, Transform};
use crate::ends::{call_ends, Arc3, EndCall, EndConfig};
use crate::error::{ConfigError, Side, TrackError};
use crate::geometry::{
    circle_residual, distort_to_px, essential, fit_circle_2d, fit_plane, largest_angular_gap,
    plane_basis, triangulate, undistort,
};
use crate::kalman::{FilterStatus, KalmanConfig, PoseFilter, UpdateOutcome};
use crate::refine::{self, RefineSettings};
use crate::segment::{SearchRegion, Segmentation, SegmentationConfig, Segmenter};

/// Margin, rad, either side of the needle's arc over which a start is refined (pixels past an end
/// of a misplaced start pull the arc along).
const ARC_MARGIN: f64 = 0.6;

/// Stereo and 3-D fitting settings.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct StereoConfig {
    /// Points sampled on the needle model for CPD (the report uses 12).
    pub model_points: usize,
    /// Samples around each fitted ellipse for the dense correspondences.
    pub ellipse_samples: usize,
    /// A sample is on the needle if a needle pixel lies within this distance, px.
    pub support_px: f64,
    /// Smallest |sin| of the angle between an epipolar line and the right ellipse at the match.
    pub min_epipolar_angle_sin: f64,
    /// Largest distance between the two rays of a triangulated pair, m.
    pub max_ray_gap: f64,
    /// Fewest triangulated points for a fit.
    pub min_points: usize,
    /// Largest relative difference between the free circle fit's radius and the needle's.
    pub radius_tolerance: f64,
    /// Largest RMS distance of the points to the fixed-radius circle (CPD start) and of the
    /// needle pixels to the refined arc (as metres at the needle), m.
    pub max_rms: f64,
    /// Shortening of each visible end of the CPD start (its support radius overshoots the
    /// wire's end), px.
    pub end_bias_px: f64,
    /// Visible arc ≥ (1 − this) × arc angle counts as the whole needle in view.
    pub full_view_tolerance: f64,
    /// Margin of the prior's search region around the predicted needle, px.
    pub search_margin_px: f64,
    /// Gauss–Newton iterations of the model-to-image refinement.
    pub refine_iterations: usize,
    /// Cauchy scale of the refinement's pixel residuals, px.
    pub refine_cauchy_px: f64,
    /// Fewest needle pixels per image that must agree with the refined arc.
    pub min_refine_inliers: usize,
}

impl Default for StereoConfig {
    fn default() -> Self {
        Self {
            model_points: 12,
            ellipse_samples: 720,
            support_px: 2.0,
            min_epipolar_angle_sin: 0.2,
            max_ray_gap: 1.5e-3,
            min_points: 12,
            radius_tolerance: 0.25,
            max_rms: 0.8e-3,
            end_bias_px: 1.5,
            full_view_tolerance: 0.08,
            search_margin_px: 40.0,
            refine_iterations: 12,
            refine_cauchy_px: 3.0,
            min_refine_inliers: 25,
        }
    }
}

/// All tracker settings.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct TrackerConfig {
    /// HSV segmentation.
    pub segmentation: SegmentationConfig,
    /// CPD for the per-image ellipse fit (affine; rigid for the prior's alignment).
    pub cpd: CpdConfig,
    /// Correspondences and 3-D fit.
    pub stereo: StereoConfig,
    /// Tip-pose filter.
    pub kalman: KalmanConfig,
    /// Telling the tip from the suture end in the images (no prior).
    #[serde(default)]
    pub ends: EndConfig,
    /// Robot whose base frame is "world" in [`NeedleEstimate::world`] (a registration in the
    /// calibration), or none.
    pub world_robot: Option<String>,
}

impl Default for TrackerConfig {
    fn default() -> Self {
        Self {
            segmentation: SegmentationConfig::default(),
            cpd: CpdConfig {
                w: 0.2,
                max_iterations: 100,
                tolerance: 1e-5,
                rigid_scale: true,
            },
            stereo: StereoConfig::default(),
            kalman: KalmanConfig::default(),
            ends: EndConfig::default(),
            world_robot: None,
        }
    }
}

impl TrackerConfig {
    /// Checks every field.
    ///
    /// # Errors
    /// [`ConfigError`] naming the field.
    pub fn validate(&self) -> Result<(), ConfigError> {
        self.segmentation.validate()?;
        self.cpd.validate()?;
        self.kalman.validate()?;
        self.ends.validate()?;
        let s = &self.stereo;
        let bad = |field, reason| Err(ConfigError::OutOfRange { field, reason });
        if s.model_points < 4 || s.ellipse_samples < 36 || s.min_points < 6 {
            return bad(
                "stereo.model_points/ellipse_samples/min_points",
                "≥ 4 / ≥ 36 / ≥ 6",
            );
        }
        if !(1..=100).contains(&s.refine_iterations) || s.min_refine_inliers < 6 {
            return bad(
                "stereo.refine_iterations/min_refine_inliers",
                "1 ≤ x ≤ 100 / ≥ 6",
            );
        }
        let pos = [
            s.support_px,
            s.max_ray_gap,
            s.radius_tolerance,
            s.max_rms,
            s.search_margin_px,
            s.refine_cauchy_px,
        ];
        if pos.iter().any(|v| !(v.is_finite() && *v > 0.0)) {
            return bad("stereo tolerances", "finite and > 0");
        }
        if !((0.0..1.0).contains(&s.min_epipolar_angle_sin)
            && (0.0..1.0).contains(&s.full_view_tolerance)
            && s.end_bias_px.is_finite()
            && s.end_bias_px >= 0.0)
        {
            return bad("stereo angles/bias", "in [0, 1) / ≥ 0");
        }
        Ok(())
    }
}

/// What the caller knows before a frame.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub enum Prior {
    /// A predicted needle frame `N` in the left camera frame (e.g. jaw pose from kinematics and
    /// the grasp geometry); used to start the fits, restrict the search, and decide which end is
    /// the tip and where an occluded end lies.
    Needle {
        /// Predicted `N` in the left camera frame.
        needle_in_left: Isometry3<f64>,
        /// 1-σ position uncertainty of the prediction, m.
        position_sigma: f64,
    },
    /// The needle is held by a gripper that was commanded to move by `gripper_motion_in_left`
    /// since the previous frame (`jaw_in_left(now) · jaw_in_left(before)⁻¹`); the filter
    /// predicts with it and the prediction is the prior.
    HeldMotion {
        /// The commanded motion, left camera frame.
        gripper_motion_in_left: Isometry3<f64>,
    },
}

/// How the tip end was told from the suture end.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub enum TipSource {
    /// From the caller's [`Prior::Needle`].
    Prior,
    /// From the filter's state.
    Filter,
    /// From the images (no prior): the tip's taper and the thread at the suture end
    /// ([`crate::ends`]); how sure is [`NeedleEstimate::tip_confidence`].
    Image,
    /// No information: the needle normal `z` was taken facing the camera. The tip may be
    /// swapped with the suture end.
    Unresolved,
}

/// Fit statistics: the quality figure of a measurement.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct FitQuality {
    /// Needle pixels kept by the segmentation (reduced images), `[left, right]`.
    pub pixels: [usize; 2],
    /// Points handed to CPD, `[left, right]` (0 when the prior made CPD unnecessary).
    pub cpd_points: [usize; 2],
    /// Final CPD σ, undistorted px, `[left, right]` (0 without CPD).
    pub cpd_sigma_px: [f64; 2],
    /// Triangulated points of the CPD start's 3-D fit (0 without CPD).
    pub triangulated: usize,
    /// Radius of the model-to-image fit with the radius free, m.
    pub free_radius: f64,
    /// RMS pixel distance of the needle pixels to the refined arc, as metres at the needle.
    pub rms: f64,
    /// Visible arc, rad.
    pub visible_arc: f64,
    /// Width of the interval an occluded end may lie in, rad (0 when both ends are visible).
    pub end_ambiguity: f64,
    /// Needle pixels the refined arc explains (inside the refinement's gate), `[left, right]`.
    #[serde(default)]
    pub inliers: [usize; 2],
}

/// Poses in the world (a robot base, through the registration).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct WorldPoses {
    /// Needle frame `N`.
    pub needle: Isometry3<f64>,
    /// Tip `N_T` (measured).
    pub tip: Isometry3<f64>,
    /// Suture end `N_S` (measured).
    pub suture_end: Isometry3<f64>,
    /// Tip from the filter.
    pub filtered_tip: Isometry3<f64>,
}

/// One frame's needle estimate. Poses follow `mts_hal::needle`: `N` at the centre of curvature,
/// `z` the plane normal, `N_S` at `s = 0` on `+x`, `N_T` at `s = arc_angle`; point frames with
/// `x` the forward tangent, `y` toward the centre, `z` the normal. Frames named `_in_left` are
/// in the left camera frame (OpenCV axes, metres).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct NeedleEstimate {
    /// The frame's time stamp.
    pub timestamp: Duration,
    /// Measured needle frame.
    pub needle_in_left: Isometry3<f64>,
    /// Measured tip `N_T`.
    pub tip_in_left: Isometry3<f64>,
    /// Measured suture end `N_S`.
    pub suture_end_in_left: Isometry3<f64>,
    /// Covariance of the measured tip pose, perturbation `(δp, δθ)` in left-camera axes
    /// (`p = p̂ + δp`, `R = exp(δθ) R̂`), m² and rad².
    pub tip_covariance: Matrix6<f64>,
    /// Tip pose from the Kalman filter.
    pub filtered_tip_in_left: Isometry3<f64>,
    /// Filter covariance, same convention as `tip_covariance`.
    pub filtered_covariance: Matrix6<f64>,
    /// What the filter did with this measurement.
    pub filter: UpdateOutcome,
    /// How the tip was told from the suture end.
    pub tip_source: TipSource,
    /// Probability that `tip_in_left` is at the tip and not at the suture end: 1 when a prior
    /// or the filter decided, the images' confidence for [`TipSource::Image`], 0.5 unresolved.
    #[serde(default)]
    pub tip_confidence: f64,
    /// Fit statistics.
    pub quality: FitQuality,
    /// The poses in the configured world robot's base, if any.
    pub world: Option<WorldPoses>,
}

impl NeedleEstimate {
    /// The poses in a robot base, given that base's `left_camera_in_base` registration.
    pub fn in_base(&self, left_camera_in_base: &Isometry3<f64>) -> WorldPoses {
        WorldPoses {
            needle: left_camera_in_base * self.needle_in_left,
            tip: left_camera_in_base * self.tip_in_left,
            suture_end: left_camera_in_base * self.suture_end_in_left,
            filtered_tip: left_camera_in_base * self.filtered_tip_in_left,
        }
    }

    /// The needle frame the filter implies (`filtered_tip · tip_in_needle⁻¹`).
    pub fn filtered_needle_in_left(&self, needle: &SutureNeedle) -> Isometry3<f64> {
        self.filtered_tip_in_left * needle.tip_in_needle().inverse()
    }
}

/// One image's ellipse fit, in undistorted pixels: `q(θ) = B (cos θ, sin θ) + t`.
#[derive(Debug, Clone)]
struct EllipseFit {
    b: Matrix2<f64>,
    t: Vector2<f64>,
    sigma_px: f64,
}

impl EllipseFit {
    fn at(&self, theta: f64) -> Vector2<f64> {
        self.b * Vector2::new(theta.cos(), theta.sin()) + self.t
    }
}

/// The stereo needle tracker. One per camera pair; call [`Tracker::update`] once per frame.
#[derive(Debug)]
pub struct Tracker {
    calibration: StereoCalibration,
    needle: SutureNeedle,
    config: TrackerConfig,
    essential: Matrix3<f64>,
    model: DMatrix<f64>,
    world: Option<Isometry3<f64>>,
    filter: PoseFilter,
    last_timestamp: Option<Duration>,
    seg: [Segmenter; 2],
}

fn to_undist_px(cam: &CameraModel, n: &Vector2<f64>) -> Vector2<f64> {
    let k = &cam.intrinsics;
    Vector2::new(k.fx * n.x + k.cx, k.fy * n.y + k.cy)
}

fn from_undist_px(cam: &CameraModel, q: &Vector2<f64>) -> Vector2<f64> {
    let k = &cam.intrinsics;
    Vector2::new((q.x - k.cx) / k.fx, (q.y - k.cy) / k.fy)
}

fn check_camera(c: &CameraModel) -> Result<(), ConfigError> {
    let k = &c.intrinsics;
    let d = c.distortion.as_opencv();
    let vals = [k.fx, k.fy, k.cx, k.cy];
    if vals.iter().chain(d.iter()).any(|v| !v.is_finite())
        || k.fx <= 0.0
        || k.fy <= 0.0
        || k.width == 0
        || k.height == 0
    {
        return Err(ConfigError::BadCalibration {
            reason: "camera intrinsics non-finite, non-positive focal length or zero size",
        });
    }
    Ok(())
}

/// Wraps an angle to (−π, π].
fn wrap(a: f64) -> f64 {
    let t = std::f64::consts::TAU;
    let mut x = a % t;
    if x > std::f64::consts::PI {
        x -= t;
    } else if x <= -std::f64::consts::PI {
        x += t;
    }
    x
}

impl Tracker {
    /// A tracker for the camera pair `calibration` and the needle `needle`.
    ///
    /// # Errors
    /// [`ConfigError`] for an invalid configuration or calibration, or a `world_robot` without
    /// a registration.
    pub fn new(
        calibration: StereoCalibration,
        needle: SutureNeedle,
        config: TrackerConfig,
    ) -> Result<Self, ConfigError> {
        config.validate()?;
        check_camera(&calibration.left)?;
        check_camera(&calibration.right)?;
        if calibration.baseline() < 1e-4 || !calibration.baseline().is_finite() {
            return Err(ConfigError::BadCalibration {
                reason: "stereo baseline is zero or non-finite",
            });
        }
        if !(needle.radius.is_finite()
            && needle.radius > 0.0
            && needle.arc_angle > 0.0
            && needle.arc_angle < std::f64::consts::TAU)
        {
            return Err(ConfigError::OutOfRange {
                field: "needle",
                reason: "radius > 0, 0 < arc_angle < 2π",
            });
        }
        let world = match &config.world_robot {
            Some(r) => Some(
                *calibration
                    .registration(r)
                    .ok_or_else(|| ConfigError::NoRegistration { robot: r.clone() })?,
            ),
            None => None,
        };
        let m = config.stereo.model_points;
        let model = DMatrix::from_fn(m, 2, |i, k| {
            let s = needle.arc_angle * i as f64 / (m - 1) as f64;
            if k == 0 {
                s.cos()
            } else {
                s.sin()
            }
        });
        Ok(Self {
            essential: essential(&calibration),
            calibration,
            needle,
            filter: PoseFilter::new(config.kalman),
            config,
            model,
            world,
            last_timestamp: None,
            seg: [Segmenter::default(), Segmenter::default()],
        })
    }

    /// The calibration in use.
    pub fn calibration(&self) -> &StereoCalibration {
        &self.calibration
    }

    /// The configuration in use.
    pub fn config(&self) -> &TrackerConfig {
        &self.config
    }

    /// The needle model.
    pub fn needle(&self) -> &SutureNeedle {
        &self.needle
    }

    /// The filter's status ([`FilterStatus::Lost`] after `lost_after` missed frames).
    pub fn status(&self) -> FilterStatus {
        self.filter.status()
    }

    /// The filter (read-only).
    pub fn filter(&self) -> &PoseFilter {
        &self.filter
    }

    /// Forgets the track (after a hand-off, say).
    pub fn reset(&mut self) {
        self.filter = PoseFilter::new(self.config.kalman);
        self.last_timestamp = None;
    }

    fn check_frame(&self, frame: &StereoFrame) -> Result<(), TrackError> {
        for (side, img, cam) in [
            (Side::Left, &frame.left, &self.calibration.left),
            (Side::Right, &frame.right, &self.calibration.right),
        ] {
            if !img.is_well_formed() {
                return Err(TrackError::MalformedImage {
                    side,
                    width: img.width,
                    height: img.height,
                    len: img.data.len(),
                });
            }
            let k = &cam.intrinsics;
            if img.width != k.width || img.height != k.height {
                return Err(TrackError::SizeMismatch {
                    side,
                    width: k.width,
                    height: k.height,
                    got_width: img.width,
                    got_height: img.height,
                });
            }
        }
        Ok(())
    }

    /// Processes one stereo frame.
    ///
    /// With a [`Prior`] (or, without one, the filter's state while tracking) the fits start from
    /// the predicted needle and the tip is told from the suture end by the prediction; without
    /// any, see [`TipSource::Unresolved`]. Every frame without an accepted measurement counts as
    /// a miss for the filter's lost state.
    ///
    /// Cost: see the crate's BENCHMARKS.md (≈ 7 ms CPU per 1280 × 960 pair with a prior).
    ///
    /// # Errors
    /// [`TrackError::MalformedImage`], [`TrackError::SizeMismatch`] for a bad frame;
    /// [`TrackError::NoNeedle`] when an image has too few needle pixels;
    /// [`TrackError::Registration`], [`TrackError::DegenerateFit`],
    /// [`TrackError::TooFewCorrespondences`], [`TrackError::RadiusMismatch`],
    /// [`TrackError::PoorFit`] for a failed fit; [`TrackError::Gated`] when the filter rejects
    /// the measurement; [`TrackError::OpenCv`] if OpenCV fails.
    pub fn update(
        &mut self,
        frame: &StereoFrame,
        prior: Option<&Prior>,
    ) -> Result<NeedleEstimate, TrackError> {
        let dt = match self.last_timestamp {
            Some(t) => frame.timestamp.saturating_sub(t).as_secs_f64(),
            None => 0.0,
        };
        self.last_timestamp = Some(frame.timestamp);
        let held = match prior {
            Some(Prior::HeldMotion {
                gripper_motion_in_left,
            }) => Some(*gripper_motion_in_left),
            _ => None,
        };
        self.filter.predict(dt, held.as_ref());
        if let Err(e) = self.check_frame(frame) {
            self.filter.miss();
            return Err(e);
        }
        let tip_in_needle_inv = self.needle.tip_in_needle().inverse();
        let (prior_needle, source) = match prior {
            Some(Prior::Needle {
                needle_in_left,
                position_sigma,
            }) => (
                Some((*needle_in_left, position_sigma.abs().max(1e-4))),
                TipSource::Prior,
            ),
            _ if self.filter.is_tracking() => {
                let c = self.filter.covariance();
                let sigma = ((c[(0, 0)] + c[(1, 1)] + c[(2, 2)]) / 3.0).max(0.0).sqrt();
                (
                    Some((self.filter.pose() * tip_in_needle_inv, sigma)),
                    TipSource::Filter,
                )
            }
            _ => (None, TipSource::Unresolved),
        };
        let m = match self.measure(frame, prior_needle.as_ref()) {
            Ok(m) => m,
            Err(e) => {
                self.filter.miss();
                return Err(e);
            }
        };
        let (tip_source, tip_confidence) = match (m.tip_call, m.tip_resolved) {
            (Some(c), _) => (TipSource::Image, c.confidence),
            (None, true) => (source, 1.0),
            (None, false) => (TipSource::Unresolved, 0.5),
        };
        let outcome = self.filter.update(&m.tip, &m.tip_cov);
        if let UpdateOutcome::Rejected { d2 } = outcome {
            return Err(TrackError::Gated {
                d2,
                gate: self.config.kalman.gate,
            });
        }
        let tip = m.tip;
        let suture = m.needle * self.needle.suture_end_in_needle();
        let mut est = NeedleEstimate {
            timestamp: frame.timestamp,
            needle_in_left: m.needle,
            tip_in_left: tip,
            suture_end_in_left: suture,
            tip_covariance: m.tip_cov,
            filtered_tip_in_left: *self.filter.pose(),
            filtered_covariance: *self.filter.covariance(),
            filter: outcome,
            tip_source,
            tip_confidence,
            quality: m.quality,
            world: None,
        };
        est.world = self.world.map(|w| est.in_base(&w));
        Ok(est)
    }

    /// The box around the needle's arc from angle `span.0` to `span.1` (the needle is
    /// `(0, arc_angle)`) seen by `cam` with the needle frame `in_cam`, with the configured margin
    /// plus 3 σ.
    fn search_region(
        &self,
        cam: &CameraModel,
        in_cam: &Isometry3<f64>,
        sigma: f64,
        span: (f64, f64),
    ) -> Option<SearchRegion> {
        let mut r = SearchRegion {
            u_min: f64::MAX,
            v_min: f64::MAX,
            u_max: f64::MIN,
            v_max: f64::MIN,
        };
        let mut zsum = 0.0;
        let n = 24;
        for i in 0..n {
            let a = span.0 + (span.1 - span.0) * i as f64 / (n - 1) as f64;
            let q = in_cam * self.needle.point_at(a);
            let px = cam.project(&q)?;
            zsum += q.z;
            r.u_min = r.u_min.min(px.x);
            r.v_min = r.v_min.min(px.y);
            r.u_max = r.u_max.max(px.x);
            r.v_max = r.v_max.max(px.y);
        }
        let z = zsum / n as f64;
        let margin = self.config.stereo.search_margin_px + 3.0 * sigma * cam.intrinsics.fx / z;
        r.u_min -= margin;
        r.v_min -= margin;
        r.u_max += margin;
        r.v_max += margin;
        Some(r)
    }

    /// Segments both images: inside the prior's search region (full resolution) if there is a
    /// prior, falling back to the whole (reduced) image when the region holds no needle.
    fn segment_both(
        &mut self,
        frame: &StereoFrame,
        prior: Option<&(Isometry3<f64>, f64)>,
        span: (f64, f64),
    ) -> Result<[Segmentation; 2], TrackError> {
        let cal = &self.calibration;
        let seg_cfg = self.config.segmentation;
        let mut out: [Segmentation; 2] = Default::default();
        for (i, side) in [Side::Left, Side::Right].into_iter().enumerate() {
            let (img, cam, to_cam) = if i == 0 {
                (&frame.left, &cal.left, Isometry3::identity())
            } else {
                (&frame.right, &cal.right, cal.left_in_right)
            };
            let region = prior.and_then(|(n, s)| self.search_region(cam, &(to_cam * n), *s, span));
            out[i] = match self.seg[i].segment(img, side, &seg_cfg, region.as_ref()) {
                Ok(s) => s,
                Err(TrackError::NoNeedle { .. }) if region.is_some() => {
                    self.seg[i].segment(img, side, &seg_cfg, None)?
                }
                Err(e) => return Err(e),
            };
        }
        Ok(out)
    }

    /// The measurement pipeline (no filter): with a prior, the model-to-image refinement starts
    /// from it; if that fails the CPD ellipse fits, dense correspondences and the 3-D fit give
    /// the start, and the refinement finishes; if that fails too, the cold start's hypotheses
    /// (as without a prior) are tried, the prior then only deciding the ends and refusing a
    /// needle found farther than 3σ from it. Without a prior, the cold start.
    fn measure(
        &mut self,
        frame: &StereoFrame,
        prior: Option<&(Isometry3<f64>, f64)>,
    ) -> Result<Measurement, TrackError> {
        let needle_span = (0.0, self.needle.arc_angle);
        let segs = self.segment_both(frame, prior, needle_span)?;
        let Some((pn, sigma)) = prior else {
            return self.cold_measure(frame, segs, None);
        };
        let first_err = match self.refine_measure(&segs, pn, *sigma, prior, None) {
            Ok(m) => return Ok(m),
            Err(e) => e,
        };
        match self.cpd_refine(frame, &segs, prior) {
            Ok(m) => return Ok(m),
            Err(e @ TrackError::OpenCv { .. }) => return Err(e),
            Err(_) => {}
        }
        // a start from the prior's neighbourhood can settle on a circle seen obliquely whose
        // pixels spread past the needle's length: the hypotheses of the cold start do not depend
        // on the prior
        match self.cold_measure(frame, segs, prior) {
            Ok(m)
                if (m.needle.translation.vector - pn.translation.vector).norm() <= 3.0 * sigma =>
            {
                Ok(m)
            }
            _ => Err(first_err),
        }
    }

    /// The CPD start (with the prior, if any) refined at full resolution.
    fn cpd_refine(
        &mut self,
        frame: &StereoFrame,
        segs: &[Segmentation; 2],
        prior: Option<&(Isometry3<f64>, f64)>,
    ) -> Result<Measurement, TrackError> {
        let start = self.cpd_measure(segs, prior)?;
        let around = (start.needle, 1.5e-3);
        let resegmented;
        let fine = if segs.iter().all(|s| s.downsample == 1) {
            segs
        } else {
            resegmented = self.segment_both(frame, Some(&around), (0.0, self.needle.arc_angle))?;
            &resegmented
        };
        let mut m = self.refine_measure(fine, &start.needle, 1.5e-3, prior, None)?;
        m.quality.cpd_points = start.quality.cpd_points;
        m.quality.cpd_sigma_px = start.quality.cpd_sigma_px;
        m.quality.triangulated = start.quality.triangulated;
        Ok(m)
    }

    /// The cold start (no track): circle hypotheses from the stereo needle pixels
    /// ([`crate::coldstart`]) and the CPD start, each refined against the reduced images' needle
    /// pixels; the one that explains the most pixels in both images is refined at full
    /// resolution. `prior`, if any, only decides the ends (without one the image does).
    fn cold_measure(
        &mut self,
        frame: &StereoFrame,
        segs: [Segmentation; 2],
        prior: Option<&(Isometry3<f64>, f64)>,
    ) -> Result<Measurement, TrackError> {
        let cal = &self.calibration;
        let sc = &self.config.stereo;
        let ds = segs[0].downsample.max(segs[1].downsample).max(1) as f64;
        let und = |seg: &Segmentation, cam: &CameraModel| -> Vec<Vector2<f64>> {
            seg.fine.iter().map(|p| undistort(cam, p)).collect()
        };
        let left = und(&segs[0], &cal.left);
        let right = und(&segs[1], &cal.right);
        let set = ColdStartSettings {
            epipolar_px: 0.75 * ds,
            max_run_px: 4.0 * self.needle.wire_diameter * cal.right.intrinsics.fx / 0.15 + 4.0 * ds,
            max_ray_gap: sc.max_ray_gap,
            iterations: 500,
            radius_tolerance: 0.15,
            inlier_m: 1.0e-3,
            hypotheses: 4,
        };
        let focal_r = 0.5 * (cal.right.intrinsics.fx + cal.right.intrinsics.fy);
        let pts = stereo_points(cal, &self.essential, &left, &right, focal_r, &set);
        let mut starts: Vec<Isometry3<f64>> =
            ransac_circles(&pts, self.needle.radius, &set, 0x5EED)
                .iter()
                .map(frame_on_circle)
                .collect();
        let cpd_err = match self.cpd_measure(&segs, None) {
            Ok(m) => {
                starts.push(m.needle);
                None
            }
            Err(e) => Some(e),
        };
        let mut best: Option<((bool, usize), Isometry3<f64>)> = None;
        for s in &starts {
            if let Some((score, pose)) = self.score_start(&segs, s, ds) {
                if best.as_ref().is_none_or(|b| score > b.0) {
                    best = Some((score, pose));
                }
            }
        }
        let Some((_, start)) = best else {
            return Err(cpd_err.unwrap_or(TrackError::TooFewCorrespondences {
                got: pts.len(),
                needed: sc.min_points,
            }));
        };
        let around = (start, 1.5e-3);
        let fine = if segs.iter().all(|s| s.downsample == 1) {
            segs
        } else {
            // the start's frame is the refined arc's, whose angle origin need not be the
            // needle's: the box covers the bounded arc the start was refined over
            let span = (-ARC_MARGIN, self.needle.arc_angle + ARC_MARGIN);
            self.segment_both(frame, Some(&around), span)?
        };
        self.refine_measure(&fine, &start, 1.5e-3, prior, Some(frame))
    }

    /// The projected circle's minor semi-axis, px, below which a view sees the needle too
    /// nearly edge-on to place its ends (the two sides of the ellipse within the wire's width
    /// of each other), for the needle at depth `z` m seen with focal length `f` px.
    fn edge_on_minor_px(&self, z: f64, f: f64) -> f64 {
        (self.needle.wire_diameter * f / z).max(2.0)
    }

    /// The refinement's two views, holding `segs`' fine needle pixels, undistorted.
    fn views_of(&self, segs: &[Segmentation; 2]) -> [refine::View; 2] {
        let cal = &self.calibration;
        let mut views = refine::views_for(cal);
        for (v, (seg, cam)) in views
            .iter_mut()
            .zip(segs.iter().zip([&cal.left, &cal.right]))
        {
            v.pts = seg.fine.iter().map(|p| undistort(cam, p)).collect();
        }
        views
    }

    /// Refines a cold start against one segmentation's needle pixels (robust, gated as the
    /// measurement's refinement) and checks the radius: the number of needle pixels of both
    /// images on the refined arc (ranked after whether the pixels' extent on the arc is one the
    /// needle can have) and the refined frame, or `None` for a start that explains too few pixels
    /// in either image or whose free-radius fit contradicts the needle.
    fn score_start(
        &self,
        segs: &[Segmentation; 2],
        init: &Isometry3<f64>,
        ds: f64,
    ) -> Option<((bool, usize), Isometry3<f64>)> {
        let sc = &self.config.stereo;
        let r = self.needle.radius;
        let alpha = self.needle.arc_angle;
        let mut views = self.views_of(segs);
        let z = init.translation.vector.z.max(1e-2);
        let f = views[0].focal;
        let set = RefineSettings {
            gate_px: (3.0 * 3e-3 * f / z + 8.0).clamp(12.0, 80.0),
            min_gate_px: (2.5 * sc.refine_cauchy_px).max(4.0) * ds,
            cauchy_px: sc.refine_cauchy_px * ds,
            iterations: sc.refine_iterations,
            free_radius: false,
        };
        let margin = ARC_MARGIN;
        let fit = refine::refine(&mut views, init, r, -margin, alpha + margin, &set)?;
        let need = (sc.min_refine_inliers as f64 / ds).ceil() as usize;
        if fit.inliers.iter().any(|&n| n < need) || fit.inlier_fraction < 0.3 {
            return None;
        }
        let free_set = RefineSettings {
            gate_px: set.min_gate_px,
            iterations: 5,
            free_radius: true,
            ..set
        };
        let free = refine::refine(
            &mut views,
            &fit.needle,
            r,
            -margin,
            alpha + margin,
            &free_set,
        )?;
        if (free.radius - r).abs() > sc.radius_tolerance * r {
            return None;
        }
        // a start whose pixels cover more of its circle than the needle has is not this needle:
        // a short, small arc is also explained by a tilted circle of the same radius seen
        // obliquely, over which the same pixels spread past the needle's length (and the
        // measurement refuses that as `DegenerateFit`). Such starts are only taken when no
        // other is left (the reduced images' extent is coarse, so not a hard rejection).
        let zc = fit.needle.translation.vector.z.max(1e-2);
        let px_rad = zc / f / r * ds;
        let admissible = refine::extent_seen(
            &fit.feet,
            &views,
            &fit.needle,
            r,
            self.edge_on_minor_px(zc, f),
            3,
            6.0 * px_rad,
        )
        .is_some_and(|(lo, hi)| hi - lo <= alpha * (1.0 + 2.0 * sc.full_view_tolerance) + 0.1);
        Some(((admissible, fit.inliers[0] + fit.inliers[1]), fit.needle))
    }

    /// CPD ellipse fits, correspondences, triangulation and the 3-D fit (the start of the
    /// refinement when there is no usable prior).
    fn cpd_measure(
        &self,
        segs: &[Segmentation; 2],
        prior: Option<&(Isometry3<f64>, f64)>,
    ) -> Result<Measurement, TrackError> {
        let cal = &self.calibration;
        let prior_r = prior.map(|(n, s)| (cal.left_in_right * n, *s));
        let fl = self.fit_ellipse(&segs[0], &cal.left, Side::Left, prior)?;
        let fr = self.fit_ellipse(&segs[1], &cal.right, Side::Right, prior_r.as_ref())?;
        let pts = self.correspond(&fl, &fr, &segs[0], &segs[1])?;
        let mut m = self.fit_3d(&pts, prior)?;
        m.quality.pixels = [segs[0].pixels, segs[1].pixels];
        m.quality.cpd_points = [segs[0].points.len(), segs[1].points.len()];
        m.quality.cpd_sigma_px = [fl.sigma_px, fr.sigma_px];
        Ok(m)
    }

    /// Model-to-image refinement from `init` (see [`crate::refine`]), the radius check, the
    /// visible ends, and the pose and covariance of `N` and `N_T`. Without a prior, `frame` (the
    /// images `segs` came from, at full resolution) lets [`crate::ends`] tell the tip from the
    /// suture end.
    fn refine_measure(
        &self,
        segs: &[Segmentation; 2],
        init: &Isometry3<f64>,
        sigma: f64,
        prior: Option<&(Isometry3<f64>, f64)>,
        frame: Option<&StereoFrame>,
    ) -> Result<Measurement, TrackError> {
        let cal = &self.calibration;
        let sc = &self.config.stereo;
        let r = self.needle.radius;
        let alpha = self.needle.arc_angle;
        let mut views = self.views_of(segs);
        let z = init.translation.vector.z.max(1e-2);
        let f = views[0].focal;
        let set = RefineSettings {
            gate_px: (3.0 * sigma * f / z + 8.0).clamp(12.0, 80.0),
            min_gate_px: (2.5 * sc.refine_cauchy_px).max(4.0),
            cauchy_px: sc.refine_cauchy_px,
            iterations: sc.refine_iterations,
            free_radius: false,
        };
        // the bounded arc: the needle plus a margin either side, so that pixels past an end of a
        // misplaced start pull the arc along
        let margin = ARC_MARGIN;
        let fit = refine::refine(&mut views, init, r, -margin, alpha + margin, &set).ok_or(
            TrackError::DegenerateFit {
                reason: "model-to-image refinement found no consistent arc",
            },
        )?;
        let enough = fit.inliers.iter().all(|&n| n >= sc.min_refine_inliers);
        if !enough || fit.inlier_fraction < 0.3 {
            return Err(TrackError::TooFewCorrespondences {
                got: fit.inliers[0].min(fit.inliers[1]),
                needed: sc.min_refine_inliers,
            });
        }
        // the radius check: the same fit with the radius free
        let free_set = RefineSettings {
            gate_px: set.min_gate_px,
            iterations: 5,
            free_radius: true,
            ..set
        };
        let free_r = refine::refine(
            &mut views,
            &fit.needle,
            r,
            -margin,
            alpha + margin,
            &free_set,
        )
        .map(|f| f.radius)
        .ok_or(TrackError::DegenerateFit {
            reason: "free-radius refinement diverged",
        })?;
        if (free_r - r).abs() > sc.radius_tolerance * r {
            return Err(TrackError::RadiusMismatch {
                fitted_m: free_r,
                expected_m: r,
            });
        }
        let zc = fit.needle.translation.vector.z.max(1e-2);
        let px_m = zc / f; // metres per pixel at the needle
        let rms = fit.sigma2_px.sqrt() * px_m;
        if rms > sc.max_rms {
            return Err(TrackError::PoorFit {
                rms_m: rms,
                limit_m: sc.max_rms,
            });
        }
        let px_rad = px_m / r; // arc angle per pixel
        let (lo, hi) = refine::extent_seen(
            &fit.feet,
            &views,
            &fit.needle,
            r,
            self.edge_on_minor_px(zc, f),
            3,
            6.0 * px_rad,
        )
        .ok_or(TrackError::DegenerateFit {
            reason: "no visible arc",
        })?;
        // the extreme inlier pixels are the ends' centres within a pixel: no shortening (the
        // CPD path's `end_bias_px` compensates its support radius, which this path has not)
        let bias = 0.0;
        let extent = hi - lo;
        if extent < 0.15 * alpha {
            return Err(TrackError::DegenerateFit {
                reason: "visible arc too short",
            });
        }
        if extent > alpha * (1.0 + 2.0 * sc.full_view_tolerance) + 0.1 {
            return Err(TrackError::DegenerateFit {
                reason: "visible arc longer than the needle",
            });
        }
        let full = extent >= alpha * (1.0 - sc.full_view_tolerance);
        let c = fit.needle.translation.vector;
        let ex = fit.needle.rotation * Vector3::x();
        let zn = fit.needle.rotation * Vector3::z();
        let call = match frame {
            Some(fr) if prior.is_none() => {
                let arc = Arc3 {
                    c,
                    ex,
                    ey: zn.cross(&ex),
                    r,
                };
                let wire = self.needle.wire_diameter;
                call_ends(fr, segs, cal, &arc, lo, hi, wire, &self.config.ends)
            }
            _ => None,
        };
        let (chosen, resolved) = self.choose_ends(&c, &zn, &ex, lo, extent, prior, call.as_ref());
        let (needle_pose, ambiguity) = chosen;
        let ambiguity = if full { 0.0 } else { ambiguity };
        // with a prior the visible end is committed to (see `choose_ends`); without one the end
        // may lie anywhere in the admissible interval
        let end_spread = if resolved { 0.0 } else { ambiguity };
        // covariance: the data's information on (δc, δθ), plus the ends' on the rotation about
        // the normal (the inflation accounts for the pixels across the wire being correlated)
        let inflation = 4.0;
        let sigma2 = fit.sigma2_px.max(0.25) * inflation;
        let var_psi = (2.0 * px_rad).powi(2) + end_spread * end_spread / 12.0 + bias * bias;
        let mut info = fit.info / sigma2;
        let zz = zn * zn.transpose() / var_psi;
        let mut rb = info.fixed_view_mut::<3, 3>(3, 3);
        rb += zz;
        let needle_cov = info.try_inverse().ok_or(TrackError::DegenerateFit {
            reason: "singular normal equations",
        })?;
        let needle_cov = (needle_cov + needle_cov.transpose()) * 0.5;
        let (tip, tip_cov) = tip_with_covariance(&self.needle, &needle_pose, &c, &needle_cov);
        Ok(Measurement {
            needle: needle_pose,
            tip,
            tip_cov,
            tip_resolved: resolved,
            tip_call: call,
            quality: FitQuality {
                pixels: [segs[0].pixels, segs[1].pixels],
                cpd_points: [0; 2],
                cpd_sigma_px: [0.0; 2],
                triangulated: 0,
                free_radius: free_r,
                rms,
                visible_arc: extent,
                end_ambiguity: ambiguity,
                inliers: fit.inliers,
            },
        })
    }

    /// The needle frame from a circle (centre `c`, normal `n`, angle origin `ex`) whose visible
    /// arc starts at angle `phi_a` (CCW about `n`) and spans `extent`: both orientation
    /// hypotheses (`z = ±n`), the occluded end placed by the prior if any; the choice between the
    /// hypotheses by the prior, else by the images' `call`, else the normal facing the camera.
    /// Returns `((pose, width of the admissible end interval), resolved)`.
    #[allow(clippy::too_many_arguments)]
    fn choose_ends(
        &self,
        c: &Vector3<f64>,
        n: &Vector3<f64>,
        ex: &Vector3<f64>,
        phi_a: f64,
        extent: f64,
        prior: Option<&(Isometry3<f64>, f64)>,
        call: Option<&EndCall>,
    ) -> ((Isometry3<f64>, f64), bool) {
        let alpha = self.needle.arc_angle;
        let full = extent >= alpha * (1.0 - self.config.stereo.full_view_tolerance);
        let mut cands = Vec::with_capacity(2);
        for sgn in [1.0f64, -1.0] {
            let z = n * sgn;
            let ey = z.cross(ex);
            // visible interval in this orientation's angle ψ (CCW about z)
            let lo = if sgn > 0.0 { phi_a } else { -(phi_a + extent) };
            // admissible suture-end angles: [lo + extent − α, lo]
            let (amin, amax) = if extent <= alpha {
                (lo + extent - alpha, lo)
            } else {
                let mid = lo + (extent - alpha) / 2.0;
                (mid, mid)
            };
            let psi = match prior {
                Some((pn, sigma)) => {
                    let ps = pn * self.needle.point_at(0.0);
                    let d = ps.coords - c;
                    let a = d.dot(&ey).atan2(d.dot(ex));
                    // the prior's suture-end angle, near the visible arc; the hidden part of
                    // the arc goes to the side where the prior puts more of the needle beyond
                    // the visible ends (an end occluded by tissue or a tool), so the visible end
                    // is measured rather than taken from the prior
                    let mid = (amin + amax) / 2.0;
                    let a = mid + wrap(a - mid);
                    let beyond_lo = lo - a;
                    let beyond_hi = (a + alpha) - (lo + extent);
                    // ... when the prior is decisive at its own uncertainty; in a nearly whole
                    // view otherwise the blunt suture end is trusted (a needle's tip is
                    // sharpened: its last pixels are thin and the mask loses them)
                    let decisive = (beyond_hi - beyond_lo).abs() > 1.5 * sigma / self.needle.radius;
                    if (full && !decisive) || beyond_hi >= beyond_lo {
                        amax
                    } else {
                        amin
                    }
                }
                // amax puts the suture end at its visible end, amin the tip at its own
                None => match call {
                    Some(c) if c.tail_anchored => amax,
                    Some(_) => amin,
                    None => (amin + amax) / 2.0,
                },
            };
            let xa = ex * psi.cos() + ey * psi.sin();
            let ya = z.cross(&xa);
            let rot = Rotation3::from_basis_unchecked(&[xa, ya, z]);
            let pose = Isometry3::from_parts(
                Translation3::from(*c),
                UnitQuaternion::from_rotation_matrix(&rot),
            );
            cands.push((pose, amax - amin));
        }
        let tip_in_needle = self.needle.tip_in_needle();
        match prior {
            Some((pn, _)) => {
                let pt = pn * tip_in_needle;
                let ps = pn * self.needle.suture_end_in_needle();
                let score = |p: &Isometry3<f64>| {
                    let t = p * tip_in_needle;
                    let s = p * self.needle.suture_end_in_needle();
                    (t.translation.vector - pt.translation.vector).norm_squared()
                        + (s.translation.vector - ps.translation.vector).norm_squared()
                };
                let i = usize::from(score(&cands[0].0) > score(&cands[1].0));
                (cands[i], true)
            }
            None if call.is_some() => {
                // candidate 0 has the tip at the high end of the visible arc
                let i = usize::from(call.is_some_and(|c| c.low_is_tip));
                (cands[i], true)
            }
            None => {
                // normal facing the camera (camera at the origin)
                let i = usize::from((cands[0].0.rotation * Vector3::z()).dot(c) >= 0.0);
                (cands[i], false)
            }
        }
    }

    /// Affine CPD of the model arc to one image's needle points.
    fn fit_ellipse(
        &self,
        seg: &Segmentation,
        cam: &CameraModel,
        side: Side,
        prior: Option<&(Isometry3<f64>, f64)>,
    ) -> Result<EllipseFit, TrackError> {
        let n = seg.points.len();
        let mut x = DMatrix::zeros(n, 2);
        for (i, p) in seg.points.iter().enumerate() {
            let q = to_undist_px(cam, &undistort(cam, p));
            x[(i, 0)] = q.x;
            x[(i, 1)] = q.y;
        }
        let cpd = Cpd::new(self.config.cpd);
        let reg = |e| TrackError::Registration { side, source: e };
        // candidates are scored by how many data points lie on their ellipse (CPD's likelihood
        // with 12 narrow Gaussians hardly separates a right ellipse from a wrong one)
        let gate = 4.0f64;
        let score = |t: &Transform| -> usize {
            let b = t.linear();
            let tt = t.translation();
            let samples: Vec<Vector2<f64>> = (0..240)
                .map(|k| {
                    let th = std::f64::consts::TAU * k as f64 / 240.0;
                    Vector2::new(
                        b[(0, 0)] * th.cos() + b[(0, 1)] * th.sin() + tt[0],
                        b[(1, 0)] * th.cos() + b[(1, 1)] * th.sin() + tt[1],
                    )
                })
                .collect();
            (0..n)
                .filter(|&i| {
                    let p = Vector2::new(x[(i, 0)], x[(i, 1)]);
                    samples.iter().any(|q| (q - p).norm_squared() < gate * gate)
                })
                .count()
        };
        let mut best: Option<(usize, CpdResult)> = None;
        fn consider(best: &mut Option<(usize, CpdResult)>, sc: usize, r: CpdResult) {
            if best.as_ref().is_none_or(|b| sc > b.0) {
                *best = Some((sc, r));
            }
        }
        let mut last_err = None;
        if let Some((needle_in_cam, sigma)) = prior {
            // project the predicted model points, fit the affine start, align rigidly, then affine
            let mut proj = DMatrix::zeros(self.model.nrows(), 2);
            let mut ok = true;
            let mut zsum = 0.0;
            for i in 0..self.model.nrows() {
                let p = Point3::new(
                    self.model[(i, 0)] * self.needle.radius,
                    self.model[(i, 1)] * self.needle.radius,
                    0.0,
                );
                let q = needle_in_cam * p;
                if q.z <= 1e-3 {
                    ok = false;
                    break;
                }
                zsum += q.z;
                let u = to_undist_px(cam, &Vector2::new(q.x / q.z, q.y / q.z));
                proj[(i, 0)] = u.x;
                proj[(i, 1)] = u.y;
            }
            if ok {
                if let Some(init) = affine_ls(&self.model, &proj) {
                    let z = zsum / self.model.nrows() as f64;
                    let spx = (sigma * cam.intrinsics.fx / z).max(3.0);
                    let s2 = (spx * spx).max(9.0);
                    match cpd.rigid(&x, &self.model, Some(&init), Some(s2)) {
                        Ok(r) => {
                            match cpd.affine(&x, &self.model, Some(&r.transform), Some(r.sigma2)) {
                                Ok(a) => {
                                    let sc = score(&a.transform);
                                    consider(&mut best, sc, a)
                                }
                                Err(e) => last_err = Some(e),
                            }
                        }
                        Err(e) => last_err = Some(e),
                    }
                }
            }
        }
        let enough = |b: &Option<(usize, CpdResult)>| b.as_ref().is_some_and(|b| b.0 * 10 >= n * 8);
        if !enough(&best) {
            let mut inits = Vec::with_capacity(3);
            if let Some(d) = direct_ellipse_init(&x) {
                inits.push(d);
            }
            inits.extend(pca_inits(&x, self.needle.arc_angle));
            for init in inits {
                let s2 = crate::cpd::nearest_sq_distance(&x, &init.apply(&self.model)).max(4.0);
                match cpd.affine(&x, &self.model, Some(&init), Some(s2)) {
                    Ok(a) => {
                        let sc = score(&a.transform);
                        consider(&mut best, sc, a)
                    }
                    Err(e) => last_err = Some(e),
                }
                if enough(&best) {
                    break;
                }
            }
        }
        let best = best.map(|b| b.1);
        let Some(best) = best else {
            return Err(reg(last_err.unwrap_or(crate::error::CpdError::Degenerate)));
        };
        let b = best.transform.linear();
        let t = best.transform.translation();
        let bm = Matrix2::new(b[(0, 0)], b[(0, 1)], b[(1, 0)], b[(1, 1)]);
        let det = bm.determinant();
        let scale = bm.norm();
        // a collapsed ellipse (a line) cannot give an arc
        if det.is_nan() || det.abs() <= 1e-3 * scale * scale || scale < 2.0 {
            return Err(TrackError::DegenerateFit {
                reason: "fitted ellipse is degenerate (line or point)",
            });
        }
        let sigma_px = best.sigma2.sqrt();
        let mut fit = EllipseFit {
            b: bm,
            t: Vector2::new(t[0], t[1]),
            sigma_px,
        };
        // CPD's 12 Gaussians select the inliers; a direct ellipse fit to them sets the geometry,
        // re-phased to CPD's parameterisation (nearest orthogonal change of parameter)
        let gate = (3.0 * sigma_px).max(4.0);
        let samples: Vec<Vector2<f64>> = (0..360)
            .map(|k| fit.at(std::f64::consts::TAU * k as f64 / 360.0))
            .collect();
        let inl: Vec<usize> = (0..n)
            .filter(|&i| {
                let p = Vector2::new(x[(i, 0)], x[(i, 1)]);
                samples.iter().any(|q| (q - p).norm_squared() < gate * gate)
            })
            .collect();
        if inl.len() >= 12 {
            let xi = DMatrix::from_fn(inl.len(), 2, |r, c| x[(inl[r], c)]);
            if let Some(Transform::Affine { b: bf, t: tf }) = direct_ellipse_init(&xi) {
                let bf = Matrix2::new(bf[(0, 0)], bf[(0, 1)], bf[(1, 0)], bf[(1, 1)]);
                let tf = Vector2::new(tf[0], tf[1]);
                let centre_shift = (tf - fit.t).norm();
                let size_ratio = bf.norm() / fit.b.norm();
                if let Some(binv) = bf.try_inverse() {
                    let svd = (binv * fit.b).svd(true, true);
                    if let (Some(u), Some(vt)) = (svd.u, svd.v_t) {
                        let q = u * vt;
                        // accept only a refinement, not a different ellipse
                        if centre_shift < 0.5 * fit.b.norm() && (0.5..2.0).contains(&size_ratio) {
                            fit.b = bf * q;
                            fit.t = tf;
                        }
                    }
                }
            }
        }
        Ok(fit)
    }

    /// Samples the left ellipse where it is on the needle, finds each sample's epipolar match on
    /// the right ellipse, and triangulates.
    fn correspond(
        &self,
        fl: &EllipseFit,
        fr: &EllipseFit,
        sl: &Segmentation,
        sr: &Segmentation,
    ) -> Result<Vec<Point3<f64>>, TrackError> {
        let cal = &self.calibration;
        let sc = &self.config.stereo;
        let ns = sc.ellipse_samples;
        let support = |fit: &EllipseFit, cam: &CameraModel, seg: &Segmentation| -> Vec<bool> {
            (0..ns)
                .map(|k| {
                    let th = std::f64::consts::TAU * k as f64 / ns as f64;
                    let n = from_undist_px(cam, &fit.at(th));
                    let px = distort_to_px(cam, &n);
                    seg.near_needle(px.x, px.y, sc.support_px)
                })
                .collect()
        };
        let sup_l = support(fl, &cal.left, sl);
        let sup_r = support(fr, &cal.right, sr);
        // the right ellipse in normalised coordinates
        let kr = &cal.right.intrinsics;
        let dinv = Matrix2::new(1.0 / kr.fx, 0.0, 0.0, 1.0 / kr.fy);
        let bn = dinv * fr.b;
        let tn = from_undist_px(&cal.right, &fr.t);
        // orient the right parameterisation like the left one: compare the model end points
        let alpha = self.needle.arc_angle;
        let ends_l = [0.0, alpha].map(|th| from_undist_px(&cal.left, &fl.at(th)));
        let epi_dist = |xl: &Vector2<f64>, xr: &Vector2<f64>| {
            let l = self.essential * Vector3::new(xl.x, xl.y, 1.0);
            let nrm = (l.x * l.x + l.y * l.y).sqrt().max(1e-12);
            (l.x * xr.x + l.y * xr.y + l.z).abs() / nrm
        };
        let er = |th: f64| bn * Vector2::new(th.cos(), th.sin()) + tn;
        let same = epi_dist(&ends_l[0], &er(0.0)) + epi_dist(&ends_l[1], &er(alpha));
        let swapped = epi_dist(&ends_l[0], &er(alpha)) + epi_dist(&ends_l[1], &er(0.0));
        // θ_r(model) = θ if same, α − θ if swapped (reflection about the bisector)
        let swap = swapped < same;
        let mut pts = Vec::with_capacity(ns);
        for (k, &on) in sup_l.iter().enumerate() {
            if !on {
                continue;
            }
            let th = std::f64::consts::TAU * k as f64 / ns as f64;
            let xl = from_undist_px(&cal.left, &fl.at(th));
            let l = self.essential * Vector3::new(xl.x, xl.y, 1.0);
            // l · (bn (cos, sin) + tn, 1) = 0  ⇒  A cos + B sin + C = 0
            let a = l.x * bn[(0, 0)] + l.y * bn[(1, 0)];
            let b = l.x * bn[(0, 1)] + l.y * bn[(1, 1)];
            let c = l.x * tn.x + l.y * tn.y + l.z;
            let rho = (a * a + b * b).sqrt();
            if rho < 1e-15 || c.abs() >= rho {
                continue;
            }
            let cosd = -c / rho;
            let graze = (1.0 - cosd * cosd).sqrt();
            if graze < sc.min_epipolar_angle_sin {
                continue;
            }
            let phi = b.atan2(a);
            let d = cosd.acos();
            let expect = if swap { alpha - th } else { th };
            let mut best: Option<(f64, f64)> = None;
            for cand in [phi + d, phi - d] {
                let idx = ((cand.rem_euclid(std::f64::consts::TAU)) / std::f64::consts::TAU
                    * ns as f64)
                    .round() as usize
                    % ns;
                if !sup_r.get(idx).copied().unwrap_or(false) {
                    continue;
                }
                let dist = wrap(cand - expect).abs();
                if best.is_none_or(|(_, bd)| dist < bd) {
                    best = Some((cand, dist));
                }
            }
            let Some((thr, _)) = best else { continue };
            let xr = er(thr);
            if let Some((p, gap)) = triangulate(&cal.left_in_right, &xl, &xr) {
                if gap <= sc.max_ray_gap {
                    pts.push(p);
                }
            }
        }
        if pts.len() < sc.min_points {
            return Err(TrackError::TooFewCorrespondences {
                got: pts.len(),
                needed: sc.min_points,
            });
        }
        Ok(pts)
    }

    /// Plane, free and fixed-radius circle fits, visible ends, and the pose hypotheses.
    fn fit_3d(
        &self,
        pts: &[Point3<f64>],
        prior: Option<&(Isometry3<f64>, f64)>,
    ) -> Result<Measurement, TrackError> {
        let sc = &self.config.stereo;
        let r = self.needle.radius;
        let alpha = self.needle.arc_angle;
        // trim mismatched correspondences: distance to a free circle fit, twice
        let mut kept: Vec<Point3<f64>> = pts.to_vec();
        for _ in 0..2 {
            let Some((cen, nrm, _)) = fit_plane(&kept) else {
                break;
            };
            let (u1, u2) = plane_basis(&nrm);
            let q: Vec<Vector2<f64>> = kept
                .iter()
                .map(|p| {
                    let d = p.coords - cen.coords;
                    Vector2::new(d.dot(&u1), d.dot(&u2))
                })
                .collect();
            let Some((cc, rr)) = fit_circle_2d(&q) else {
                break;
            };
            let centre3 = cen.coords + u1 * cc.x + u2 * cc.y;
            let res: Vec<f64> = kept
                .iter()
                .map(|p| {
                    let (h, dr) = circle_residual(p, &centre3, &nrm, rr);
                    (h * h + dr * dr).sqrt()
                })
                .collect();
            let mut sorted = res.clone();
            sorted.sort_by(f64::total_cmp);
            let med = sorted[sorted.len() / 2];
            let lim = (4.0 * med).max(0.3e-3);
            let next: Vec<Point3<f64>> = kept
                .iter()
                .zip(&res)
                .filter(|(_, e)| **e <= lim)
                .map(|(p, _)| *p)
                .collect();
            if next.len() < sc.min_points || next.len() == kept.len() {
                break;
            }
            kept = next;
        }
        let pts = &kept[..];
        let (centroid, normal, _) = fit_plane(pts).ok_or(TrackError::DegenerateFit {
            reason: "triangulated points are collinear",
        })?;
        let (e1, e2) = plane_basis(&normal);
        let p2: Vec<Vector2<f64>> = pts
            .iter()
            .map(|p| {
                let d = p.coords - centroid.coords;
                Vector2::new(d.dot(&e1), d.dot(&e2))
            })
            .collect();
        let (c2, free_r) = fit_circle_2d(&p2).ok_or(TrackError::DegenerateFit {
            reason: "circle fit is singular",
        })?;
        if (free_r - r).abs() > sc.radius_tolerance * r {
            return Err(TrackError::RadiusMismatch {
                fitted_m: free_r,
                expected_m: r,
            });
        }
        let mut c = centroid.coords + e1 * c2.x + e2 * c2.y;
        let mut n = normal;
        // Gauss–Newton on (centre, normal tilt) with the radius fixed
        let resid = |c: &Vector3<f64>, n: &Vector3<f64>| -> DVector<f64> {
            let mut v = DVector::zeros(2 * pts.len());
            for (i, p) in pts.iter().enumerate() {
                let (h, dr) = circle_residual(p, c, n, r);
                v[2 * i] = h;
                v[2 * i + 1] = dr;
            }
            v
        };
        let perturb = |c: &Vector3<f64>, n: &Vector3<f64>, d: &[f64; 5]| {
            let (a1, a2) = plane_basis(n);
            let c2 = c + Vector3::new(d[0], d[1], d[2]);
            let rot = UnitQuaternion::from_scaled_axis(a1 * d[3] + a2 * d[4]);
            (c2, (rot * n).normalize())
        };
        let jac = |c: &Vector3<f64>, n: &Vector3<f64>| -> DMatrix<f64> {
            let mut j = DMatrix::zeros(2 * pts.len(), 5);
            for k in 0..5 {
                let h = if k < 3 { 1e-7 } else { 1e-6 };
                let mut dp = [0.0; 5];
                dp[k] = h;
                let (cp, np) = perturb(c, n, &dp);
                dp[k] = -h;
                let (cm, nm) = perturb(c, n, &dp);
                let col = (resid(&cp, &np) - resid(&cm, &nm)) / (2.0 * h);
                j.set_column(k, &col);
            }
            j
        };
        let mut jtj = Matrix5::identity();
        for _ in 0..8 {
            let res = resid(&c, &n);
            let j = jac(&c, &n);
            let a = j.transpose() * &j;
            let g = j.transpose() * &res;
            let Some(step) = a.clone().lu().solve(&(-g)) else {
                return Err(TrackError::DegenerateFit {
                    reason: "singular circle refinement",
                });
            };
            let d = [step[0], step[1], step[2], step[3], step[4]];
            let (cn, nn) = perturb(&c, &n, &d);
            c = cn;
            n = nn;
            jtj = Matrix5::from_iterator(a.iter().copied());
            if step.norm() < 1e-10 {
                break;
            }
        }
        let res = resid(&c, &n);
        let dof = (res.len() as f64 - 5.0).max(1.0);
        let sigma2 = res.norm_squared() / dof;
        let rms = (res.norm_squared() / pts.len() as f64).sqrt();
        if rms > sc.max_rms {
            return Err(TrackError::PoorFit {
                rms_m: rms,
                limit_m: sc.max_rms,
            });
        }
        // visible extent: angles about n
        let (b1, _) = plane_basis(&n);
        let (start, gap) = largest_angular_gap(pts, &c, &n);
        let z_mean = c.z.max(1e-3);
        let bias = sc.end_bias_px * z_mean / self.calibration.left.intrinsics.fx / r;
        let mut extent = (std::f64::consts::TAU - gap - 2.0 * bias).max(0.0);
        let phi_a = start + bias;
        if extent > std::f64::consts::TAU * 0.9 {
            return Err(TrackError::DegenerateFit {
                reason: "points cover the whole circle",
            });
        }
        if extent < 0.15 * alpha {
            return Err(TrackError::DegenerateFit {
                reason: "visible arc too short",
            });
        }
        extent = extent.min(std::f64::consts::TAU);
        // the two orientation hypotheses: z = +n (tip at the CCW end) or z = −n
        let full = extent >= alpha * (1.0 - sc.full_view_tolerance);
        let (chosen, resolved) = self.choose_ends(&c, &n, &b1, phi_a, extent, prior, None);
        let (needle_pose, ambiguity) = chosen;
        let ambiguity = if full { 0.0 } else { ambiguity };
        // covariance of the needle frame: (δc, δθ) in left axes
        let cov5 = jtj
            .try_inverse()
            .map(|m| m * sigma2)
            .ok_or(TrackError::DegenerateFit {
                reason: "singular normal equations",
            })?;
        let zaxis = needle_pose.rotation * Vector3::z();
        let (a1, a2) = plane_basis(&n);
        // δθ = a1 d3 + a2 d4 + z dψ
        let mut jn = nalgebra::SMatrix::<f64, 6, 6>::zeros();
        jn.fixed_view_mut::<3, 3>(0, 0)
            .copy_from(&Matrix3::identity());
        jn.fixed_view_mut::<3, 1>(3, 3).copy_from(&a1);
        jn.fixed_view_mut::<3, 1>(3, 4).copy_from(&a2);
        jn.fixed_view_mut::<3, 1>(3, 5).copy_from(&zaxis);
        let mut cov6 = Matrix6::zeros();
        cov6.fixed_view_mut::<5, 5>(0, 0).copy_from(&cov5);
        // end angle: point noise along the arc plus the occlusion interval (uniform)
        let n_end = 3.0;
        cov6[(5, 5)] = sigma2 / (r * r) / n_end + ambiguity * ambiguity / 12.0 + bias * bias;
        let needle_cov = jn * cov6 * jn.transpose();
        let (tip, tip_cov) = tip_with_covariance(&self.needle, &needle_pose, &c, &needle_cov);
        Ok(Measurement {
            needle: needle_pose,
            tip,
            tip_cov,
            tip_resolved: resolved,
            tip_call: None,
            quality: FitQuality {
                pixels: [0; 2],
                cpd_points: [0; 2],
                cpd_sigma_px: [0.0; 2],
                triangulated: pts.len(),
                free_radius: free_r,
                rms,
                visible_arc: extent,
                end_ambiguity: ambiguity,
                inliers: [0; 2],
            },
        })
    }
}

/// A measurement before filtering.
#[derive(Debug, Clone)]
struct Measurement {
    needle: Isometry3<f64>,
    tip: Isometry3<f64>,
    tip_cov: Matrix6<f64>,
    tip_resolved: bool,
    /// The images' call on the ends (no prior), if confident.
    tip_call: Option<EndCall>,
    quality: FitQuality,
}

/// Least-squares affine map `model → target` (rows are points).
fn affine_ls(model: &DMatrix<f64>, target: &DMatrix<f64>) -> Option<Transform> {
    let m = model.nrows();
    let mut a = DMatrix::zeros(m, 3);
    for i in 0..m {
        a[(i, 0)] = model[(i, 0)];
        a[(i, 1)] = model[(i, 1)];
        a[(i, 2)] = 1.0;
    }
    let sol = a.svd(true, true).solve(target, 1e-12).ok()?;
    // sol is 3 × 2: rows (bᵀ; tᵀ)
    let b = DMatrix::from_row_slice(2, 2, &[sol[(0, 0)], sol[(1, 0)], sol[(0, 1)], sol[(1, 1)]]);
    let t = DVector::from_vec(vec![sol[(2, 0)], sol[(2, 1)]]);
    Some(Transform::Affine { b, t })
}

/// A start from a direct least-squares ellipse fit (Fitzgibbon, Pilu & Fisher 1999, in the
/// numerically stable form of Halíř & Flusser 1998) to the points: the ellipse `B (cos, sin) + t`
/// with `B` rotated so that the model arc starts where the data's arc starts.
pub(crate) fn direct_ellipse_init(x: &DMatrix<f64>) -> Option<Transform> {
    let n = x.nrows();
    if n < 6 {
        return None;
    }
    let nf = n as f64;
    let m = Vector2::new(x.column(0).sum() / nf, x.column(1).sum() / nf);
    let mut spread = 0.0;
    for row in x.row_iter() {
        spread += (Vector2::new(row[0], row[1]) - m).norm_squared();
    }
    let sc = (spread / nf).sqrt().max(1e-9);
    let mut s1 = Matrix3::zeros();
    let mut s2 = Matrix3::zeros();
    let mut s3 = Matrix3::zeros();
    for row in x.row_iter() {
        let (px, py) = ((row[0] - m.x) / sc, (row[1] - m.y) / sc);
        let d1 = Vector3::new(px * px, px * py, py * py);
        let d2 = Vector3::new(px, py, 1.0);
        s1 += d1 * d1.transpose();
        s2 += d1 * d2.transpose();
        s3 += d2 * d2.transpose();
    }
    let t = -(s3.try_inverse()? * s2.transpose());
    let mm = s1 + s2 * t;
    let mp = Matrix3::from_rows(&[
        (mm.row(2) / 2.0).into_owned(),
        (-mm.row(1)).into_owned(),
        (mm.row(0) / 2.0).into_owned(),
    ]);
    let mut best: Option<Vector3<f64>> = None;
    for lam in mp.complex_eigenvalues().iter() {
        if lam.im.abs() > 1e-9 * lam.re.abs().max(1.0) {
            continue;
        }
        let svd = (mp - Matrix3::identity() * lam.re).svd(false, true);
        let vt = svd.v_t?;
        let (imin, _) = svd.singular_values.argmin();
        let v: Vector3<f64> = vt.row(imin).transpose();
        if 4.0 * v.x * v.z - v.y * v.y > 0.0 {
            best = Some(v);
        }
    }
    let a1 = best?;
    let a2 = t * a1;
    let (a, b, c, d, e, f) = (a1.x, a1.y, a1.z, a2.x, a2.y, a2.z);
    let centre = Matrix2::new(2.0 * a, b, b, 2.0 * c).try_inverse()? * Vector2::new(-d, -e);
    let fc = a * centre.x * centre.x
        + b * centre.x * centre.y
        + c * centre.y * centre.y
        + d * centre.x
        + e * centre.y
        + f;
    let q = Matrix2::new(a, b / 2.0, b / 2.0, c).symmetric_eigen();
    let (l1, l2) = (q.eigenvalues[0], q.eigenvalues[1]);
    if !(-fc / l1 > 0.0 && -fc / l2 > 0.0) {
        return None;
    }
    let bm = q.eigenvectors * Matrix2::new((-fc / l1).sqrt(), 0.0, 0.0, (-fc / l2).sqrt()) * sc;
    let tt = centre * sc + m;
    let binv = bm.try_inverse()?;
    // where the data's arc starts: after the largest angular gap
    let mut ang: Vec<f64> = x
        .row_iter()
        .map(|r| {
            let u = binv * (Vector2::new(r[0], r[1]) - tt);
            u.y.atan2(u.x)
        })
        .collect();
    ang.sort_by(f64::total_cmp);
    let mut gap = 0.0;
    let mut start = ang[0];
    for i in 0..ang.len() {
        let next = if i + 1 < ang.len() {
            ang[i + 1]
        } else {
            ang[0] + std::f64::consts::TAU
        };
        if next - ang[i] > gap {
            gap = next - ang[i];
            start = next;
        }
    }
    let rot = Matrix2::new(start.cos(), -start.sin(), start.sin(), start.cos());
    let b0 = bm * rot;
    if !b0.iter().all(|v| v.is_finite()) {
        return None;
    }
    Some(Transform::Affine {
        b: DMatrix::from_row_slice(2, 2, &[b0[(0, 0)], b0[(0, 1)], b0[(1, 0)], b0[(1, 1)]]),
        t: DVector::from_vec(vec![tt.x, tt.y]),
    })
}

/// Two similarity starts from the data's principal axes: chord along the major axis, bulge on
/// either side.
fn pca_inits(x: &DMatrix<f64>, alpha: f64) -> Vec<Transform> {
    let n = x.nrows() as f64;
    let mu = Vector2::new(x.column(0).sum() / n, x.column(1).sum() / n);
    let mut cov = Matrix2::zeros();
    for row in x.row_iter() {
        let d = Vector2::new(row[0], row[1]) - mu;
        cov += d * d.transpose();
    }
    cov /= n;
    let eig = cov.symmetric_eigen();
    let (i_major, i_minor) = if eig.eigenvalues[0] >= eig.eigenvalues[1] {
        (0, 1)
    } else {
        (1, 0)
    };
    let e1: Vector2<f64> = eig.eigenvectors.column(i_major).into_owned();
    let e2: Vector2<f64> = eig.eigenvectors.column(i_minor).into_owned();
    // std of the unit model arc along its chord: E[sin²] over [−α/2, α/2]
    let chord_var = 0.5 - alpha.sin() / (2.0 * alpha);
    let scale = (eig.eigenvalues[i_major].max(1e-12) / chord_var.max(1e-6)).sqrt();
    // unit model: bisector at α/2; its centroid at distance sin(α/2)/(α/2) from the centre
    let mean_r = (alpha / 2.0).sin() / (alpha / 2.0);
    let mut out = Vec::with_capacity(2);
    for sgn in [1.0, -1.0] {
        // model bisector (cos α/2, sin α/2) ↦ sgn e2 ; model chord direction ↦ e1
        let bis = Vector2::new((alpha / 2.0).cos(), (alpha / 2.0).sin());
        let chord = Vector2::new(-bis.y, bis.x);
        let target_bis = e2 * sgn;
        let target_chord = e1;
        // linear map L with L bis = target_bis, L chord = target_chord (times scale)
        let src = Matrix2::from_columns(&[bis, chord]);
        let dst = Matrix2::from_columns(&[target_bis, target_chord]) * scale;
        let Some(src_inv) = src.try_inverse() else {
            continue;
        };
        let l = dst * src_inv;
        let t = mu - l * bis * mean_r;
        out.push(Transform::Affine {
            b: DMatrix::from_row_slice(2, 2, &[l[(0, 0)], l[(0, 1)], l[(1, 0)], l[(1, 1)]]),
            t: DVector::from_vec(vec![t.x, t.y]),
        });
    }
    out
}

/// The tip pose of a needle at `needle_pose` whose centre is at `centre` (m), and its covariance
/// propagated from the needle pose covariance `needle_cov` ([translation m; rotation rad], world
/// axes): the tip's translation also moves by the rotation's lever from the centre to the tip.
fn tip_with_covariance(
    needle: &SutureNeedle,
    needle_pose: &Isometry3<f64>,
    centre: &Vector3<f64>,
    needle_cov: &Matrix6<f64>,
) -> (Isometry3<f64>, Matrix6<f64>) {
    let tip = needle_pose * needle.tip_in_needle();
    let d = tip.translation.vector - centre;
    let mut jt = Matrix6::identity();
    jt.fixed_view_mut::<3, 3>(0, 3)
        .copy_from(&(-d.cross_matrix()));
    (tip, jt * needle_cov * jt.transpose())
}
