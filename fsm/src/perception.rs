//! What the state machine needs from needle tracking: the [`NeedlePerception`] trait.
//!
//! The state machine captures a stereo frame from its [`mts_hal::StereoCamera`] and hands it, with
//! the calibration and a [`NeedleHint`] (the pose it predicts from kinematics and what it believes
//! about the grasp, for a Kalman filter's prediction step and for gating), to the perception,
//! which returns a [`NeedleEstimate`]: the needle frame, the tip `N_T` and the suture end `N_S`,
//! all in the world frame (the left camera frame), with a quality figure.
//!
//! The real tracker (`needle-tracker`: HSV segmentation, affine CPD, triangulation, Kalman
//! filter) is wrapped by the adapter in `adapters::tracker` (feature `tracker`).

use mts_hal::{StereoCalibration, StereoFrame, SutureNeedle};
use nalgebra::Isometry3;
use serde::{Deserialize, Serialize};
use std::time::Duration;

/// What the state machine expects to see, for the tracker's prediction and gating.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct NeedleHint {
    /// Predicted needle frame (centre of curvature, plane normal `z`) in the world frame, from the
    /// holding arm's kinematics and the believed grasp, or the last estimate if nothing holds it.
    pub predicted_needle_in_world: Isometry3<f64>,
    /// Whether an arm holds the needle (it moves with that arm) or it is free/in tissue.
    pub held: bool,
    /// Whether the needle moved since the previous estimate (a Kalman filter may widen its
    /// process noise, or reset, when the needle changes hands).
    pub regrasped: bool,
    /// Time of the prediction on the task clock.
    pub time: Duration,
}

/// A needle pose estimate in the world frame.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct NeedleEstimate {
    /// Needle frame (origin at the centre of curvature, `z` the plane normal, `N_S` on `+x`).
    pub needle_in_world: Isometry3<f64>,
    /// Tip frame `N_T` in the world frame.
    pub tip_in_world: Isometry3<f64>,
    /// Suture-end frame `N_S` in the world frame.
    pub suture_end_in_world: Isometry3<f64>,
    /// Quality in [0, 1] (1 = confident): the tracker's fit figure; the state machine rejects
    /// estimates below its threshold.
    pub quality: f64,
    /// Exposure time of the frame the estimate comes from.
    pub timestamp: Duration,
}

impl NeedleEstimate {
    /// An estimate from the needle frame alone, deriving `N_T` and `N_S` from `needle`.
    pub fn from_needle_pose(
        needle: &SutureNeedle,
        needle_in_world: Isometry3<f64>,
        quality: f64,
        timestamp: Duration,
    ) -> Self {
        Self {
            tip_in_world: needle_in_world * needle.tip_in_needle(),
            suture_end_in_world: needle_in_world * needle.suture_end_in_needle(),
            needle_in_world,
            quality,
            timestamp,
        }
    }
}

/// Why no estimate came out.
#[derive(Debug, Clone, PartialEq, thiserror::Error, Serialize, Deserialize)]
pub enum PerceptionError {
    /// The needle was not found in the images (occluded, out of view, segmentation empty).
    #[error("needle not found: {reason}")]
    NotFound {
        /// Why, for people.
        reason: String,
    },
    /// The frame is unusable (wrong size, empty, mismatched calibration).
    #[error("bad frame: {reason}")]
    BadFrame {
        /// Why.
        reason: String,
    },
    /// Anything else.
    #[error("perception error: {0}")]
    Other(String),
}

/// A needle pose estimator, as the state machine uses it.
pub trait NeedlePerception {
    /// Estimates the needle pose from a stereo frame.
    ///
    /// # Errors
    /// [`PerceptionError::NotFound`] when the needle is not visible enough.
    fn estimate(
        &mut self,
        frame: &StereoFrame,
        calibration: &StereoCalibration,
        hint: Option<&NeedleHint>,
    ) -> Result<NeedleEstimate, PerceptionError>;

    /// Forgets any filter state (called when a new task starts).
    fn reset(&mut self) {}
}

/// Forwards [`NeedlePerception`] through pointer types (`&mut T`, `Box<T>`).
macro_rules! forward_perception {
    ($($ty:ty),*) => {$(
        impl<T: NeedlePerception + ?Sized> NeedlePerception for $ty {
            fn estimate(
                &mut self,
                frame: &StereoFrame,
                calibration: &StereoCalibration,
                hint: Option<&NeedleHint>,
            ) -> Result<NeedleEstimate, PerceptionError> {
                (**self).estimate(frame, calibration, hint)
            }
            fn reset(&mut self) {
                (**self).reset()
            }
        }
    )*};
}

forward_perception!(&mut T, Box<T>);
