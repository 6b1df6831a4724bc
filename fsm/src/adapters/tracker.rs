//! [`TrackerPerception`]: the stereo needle tracker of `needle-tracker` as a
//! [`NeedlePerception`].
//!
//! The state machine's hint becomes the tracker's [`needle_tracker::Prior::Needle`] (the
//! predicted needle frame in the left camera frame, which is the state machine's world frame),
//! so the fits start from the kinematic prediction and the tip is told from the suture end by
//! it. After a change of grasp the tracker's Kalman filter is reset. The estimate handed back is
//! the filtered tip (the report smooths the tip pose with a Kalman filter) or the raw
//! measurement, and its quality is a figure in (0, 1] from the fit's RMS residual.

use crate::perception::{NeedleEstimate, NeedleHint, NeedlePerception, PerceptionError};
use mts_hal::{StereoCalibration, StereoFrame};
use needle_tracker as nt;

/// The tracker behind the state machine's [`NeedlePerception`] (see the module docs).
#[derive(Debug)]
pub struct TrackerPerception {
    /// The tracker.
    pub tracker: nt::Tracker,
    /// 1-σ position uncertainty given with the prediction, m.
    pub prior_sigma: f64,
    /// Report the Kalman-filtered tip (true) or the frame's measurement (false).
    pub filtered: bool,
    /// RMS residual at which the quality is 0.5, m.
    pub rms_scale: f64,
}

impl TrackerPerception {
    /// Wraps `tracker`: filtered estimates, 5 mm prior σ, quality 0.5 at 0.5 mm RMS.
    pub fn new(tracker: nt::Tracker) -> Self {
        Self {
            tracker,
            prior_sigma: 0.005,
            filtered: true,
            rms_scale: 0.0005,
        }
    }
}

fn convert(e: nt::TrackError) -> PerceptionError {
    match e {
        nt::TrackError::MalformedImage { .. } | nt::TrackError::SizeMismatch { .. } => {
            PerceptionError::BadFrame {
                reason: e.to_string(),
            }
        }
        nt::TrackError::OpenCv { .. } => PerceptionError::Other(e.to_string()),
        _ => PerceptionError::NotFound {
            reason: e.to_string(),
        },
    }
}

impl NeedlePerception for TrackerPerception {
    fn estimate(
        &mut self,
        frame: &StereoFrame,
        _calibration: &StereoCalibration,
        hint: Option<&NeedleHint>,
    ) -> Result<NeedleEstimate, PerceptionError> {
        if hint.is_some_and(|h| h.regrasped) {
            self.tracker.reset();
        }
        let prior = hint.map(|h| nt::Prior::Needle {
            needle_in_left: h.predicted_needle_in_world,
            position_sigma: self.prior_sigma,
        });
        let est = self
            .tracker
            .update(frame, prior.as_ref())
            .map_err(convert)?;
        let needle = *self.tracker.needle();
        let needle_in_world = if self.filtered {
            est.filtered_needle_in_left(&needle)
        } else {
            est.needle_in_left
        };
        let mut quality = 1.0 / (1.0 + est.quality.rms / self.rms_scale);
        if est.tip_source == nt::TipSource::Unresolved {
            quality *= 0.5;
        }
        Ok(NeedleEstimate::from_needle_pose(
            &needle,
            needle_in_world,
            quality,
            est.timestamp,
        ))
    }

    fn reset(&mut self) {
        self.tracker.reset();
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use mts_hal::SutureNeedle;
    use std::time::Duration;

    #[test]
    fn estimates_a_rendered_needle_from_the_hint() {
        let cal = nt::synth::report_rig();
        let truth = nt::synth::random_pose(5);
        let frame = match nt::synth::render(&cal, &nt::synth::Scene::new(truth, 5)) {
            Ok(f) => f,
            Err(e) => panic!("render: {e}"),
        };
        let needle = SutureNeedle::default();
        let tracker = nt::Tracker::new(cal.clone(), needle, nt::TrackerConfig::default()).unwrap();
        let mut p = TrackerPerception::new(tracker);
        let mut guess = truth;
        guess.translation.vector.y += 0.003;
        let hint = NeedleHint {
            predicted_needle_in_world: guess,
            held: true,
            regrasped: true,
            time: Duration::ZERO,
        };
        let est = p.estimate(&frame, &cal, Some(&hint)).unwrap();
        let tip = truth * needle.tip_in_needle();
        let err = (est.tip_in_world.translation.vector - tip.translation.vector).norm();
        assert!(err < 2e-3, "tip error {err} m");
        assert!(est.quality > 0.0 && est.quality <= 1.0);
        // a black frame has no needle: "not found", not a crash
        let black = mts_hal::StereoFrame {
            left: mts_hal::Image::new(frame.left.width, frame.left.height),
            right: mts_hal::Image::new(frame.right.width, frame.right.height),
            timestamp: Duration::from_millis(40),
        };
        assert!(matches!(
            p.estimate(&black, &cal, Some(&hint)),
            Err(PerceptionError::NotFound { .. })
        ));
    }
}
