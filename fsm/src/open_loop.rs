//! [`OpenLoopPerception`]: a [`NeedlePerception`] that sees nothing and returns the state
//! machine's own kinematic prediction (the [`NeedleHint`]). It makes the machine run open loop —
//! trusting the SNAP rest pose, the registration and the kinematics — which is the baseline a
//! tracker is measured against, and lets a task run where no camera pipeline is available.

use crate::perception::{NeedleEstimate, NeedleHint, NeedlePerception, PerceptionError};
use mts_hal::{StereoCalibration, StereoFrame, SutureNeedle};

/// Returns the predicted pose as the estimate (see the module docs).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct OpenLoopPerception {
    /// The needle, to derive `N_T` and `N_S`.
    pub needle: SutureNeedle,
    /// Quality reported with every estimate.
    pub quality: f64,
}

impl OpenLoopPerception {
    /// Open-loop perception of `needle`, quality 1.
    pub fn new(needle: SutureNeedle) -> Self {
        Self {
            needle,
            quality: 1.0,
        }
    }
}

impl NeedlePerception for OpenLoopPerception {
    fn estimate(
        &mut self,
        frame: &StereoFrame,
        _calibration: &StereoCalibration,
        hint: Option<&NeedleHint>,
    ) -> Result<NeedleEstimate, PerceptionError> {
        let hint = hint.ok_or_else(|| PerceptionError::NotFound {
            reason: "open-loop perception needs a prediction".into(),
        })?;
        Ok(NeedleEstimate::from_needle_pose(
            &self.needle,
            hint.predicted_needle_in_world,
            self.quality,
            frame.timestamp,
        ))
    }
}
