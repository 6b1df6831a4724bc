//! # needle-tracker: stereo pose of a yellow suture needle
//!
//! Section 5.2 of the report: the needle is painted yellow and seen by a calibrated stereo pair.
//! Per frame, [`Tracker::update`]
//!
//! 1. segments each image in HSV with OpenCV ([`segment`]: hue band, saturation floor, adaptive
//!    value floor, closing, connected components) — inside the search region the prior (or the
//!    filter's prediction) projects to, at full resolution; over the whole, reduced image when
//!    there is no prior or the region holds no needle;
//! 2. with a prior, starts from it; otherwise fits the needle's elliptical projection by **affine
//!    Coherent Point Drift** of 12 points sampled on the needle model to the needle pixels
//!    ([`cpd`]; the rigid variant aligns the model with a prior first), samples each fitted
//!    ellipse where the segmentation supports it, pairs left and right samples by intersecting
//!    epipolar lines with the right ellipse, triangulates, and fits a plane and a fixed-radius
//!    circle — the start;
//! 3. refines the needle pose against the pixels of **both** images (model-to-image: the 3-D arc,
//!    projected with the calibration, pulled onto the needle pixels by robust Levenberg–Marquardt
//!    over the 6-DoF pose), repeats it with the radius free and rejects a fit whose radius
//!    contradicts the needle's, and reads the visible ends off the pixels' feet on the arc,
//!    giving the needle frame `N`, the tip `N_T` and the suture end `N_S` with a covariance;
//! 4. filters the tip pose with a Kalman filter ([`kalman`]) whose prediction follows the holding
//!    gripper's commanded motion, and declares the track lost after N missed frames.
//!
//! Frames and conventions are `mts_hal`'s: OpenCV camera axes, the needle frame of
//! [`mts_hal::needle`], poses in the left camera frame and, through a registration, in a robot
//! base. Which end is the tip is decided by the prior (the caller's [`Prior::Needle`], e.g. the
//! grasp geometry, or the filter's state); without either, by the images ([`ends`]: the tip's
//! taper and the thread at the suture end, [`TipSource::Image`] with a confidence), and when
//! they are not decisive the estimate says [`TipSource::Unresolved`].
//!
//! Without a prior (the first frame, or after a lost track) the start comes from circle
//! hypotheses triangulated from both images' needle pixels (a RANSAC with the needle's radius)
//! beside the CPD start; the best explains the most needle pixels after refinement.
//!
//! ```
//! use needle_tracker::{synth, Prior, Tracker, TrackerConfig};
//! use mts_hal::SutureNeedle;
//!
//! let cal = synth::report_rig();
//! let truth = synth::random_pose(3);
//! let frame = synth::render(&cal, &synth::Scene::new(truth, 3)).unwrap();
//! let mut tracker = Tracker::new(cal, SutureNeedle::default(), TrackerConfig::default()).unwrap();
//! // a prior 3 mm off, as from the arm's kinematics
//! let mut guess = truth;
//! guess.translation.vector.x += 0.003;
//! let prior = Prior::Needle { needle_in_left: guess, position_sigma: 0.005 };
//! let est = tracker.update(&frame, Some(&prior)).unwrap();
//! let tip_true = truth * SutureNeedle::default().tip_in_needle();
//! let err = (est.tip_in_left.translation.vector - tip_true.translation.vector).norm();
//! // (medians on rendered scenes: ~0.1 mm with the needle in full view; see BENCHMARKS.md)
//! assert!(err < 1e-3, "tip error {err} m");
//! ```

pub mod calib_file;
pub mod camera;
mod coldstart;
pub mod cpd;
pub mod cv_image;
pub mod ends;
pub mod error;
mod geometry;
pub mod kalman;
pub mod lab_scene;
pub mod needle_catalogue;
pub mod polyline;
pub mod recording;
mod refine;
pub mod segment;
pub mod surface;
pub mod synth;
mod tracker;
pub mod wound;

pub use camera::{CameraError, FolderCamera, StereoVideo, VideoCamera, VideoSource};
pub use cpd::{Cpd, CpdConfig, CpdResult, CpdStatus, Transform};
pub use ends::EndConfig;
pub use error::{ConfigError, CpdError, Side, TrackError};
pub use kalman::{FilterStatus, KalmanConfig, PoseFilter, UpdateOutcome};
pub use needle_catalogue::{
    choose_needle, common_needles, CatalogueNeedle, ChooseNeedleError, NeedleChoice,
};
pub use segment::{HsvBand, SearchRegion, Segmentation, SegmentationConfig, Segmenter};
pub use surface::{fit_surface_plane, Plane, SurfaceConfig, SurfaceError, SurfacePlane};
pub use tracker::{
    FitQuality, NeedleEstimate, Prior, StereoConfig, TipSource, Tracker, TrackerConfig, WorldPoses,
};
pub use wound::{trace_wound, WoundTrace, WoundTraceConfig, WoundTraceError};
