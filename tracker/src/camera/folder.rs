//! [`FolderCamera`]: a recorded folder of stereo pairs ([`crate::recording`]) played back as a
//! [`StereoCamera`], with the recording's time stamps.

use super::{check_size, CameraError};
use crate::cv_image::read_image;
use crate::error::Side;
use crate::recording::Recording;
use mts_hal::{ErrorType, StereoCalibration, StereoCamera, StereoFrame};
use std::path::Path;

/// Replays the pairs of a recorded folder in order, one a [`StereoCamera::capture_into`]; then
/// [`CameraError::EndOfStream`].
///
/// Time stamps: the recording's `timestamps.txt`, else the pair's index over `fps`; a negative
/// stamp is clamped to zero (the HAL's time stamps are `Duration`s).
#[derive(Debug, Clone)]
pub struct FolderCamera {
    recording: Recording,
    calibration: StereoCalibration,
    fps: f64,
    next: usize,
}

impl FolderCamera {
    /// Opens the recording in `dir`, calibrated by `calibration`, 30 frames per second for
    /// pairs without a time stamp.
    ///
    /// # Errors
    /// [`CameraError::Recording`] if the folder has no pairs or a bad `timestamps.txt`.
    pub fn open(dir: &Path, calibration: StereoCalibration) -> Result<Self, CameraError> {
        Ok(Self::new(Recording::open(dir)?, calibration))
    }

    /// Plays back an already listed recording.
    pub fn new(recording: Recording, calibration: StereoCalibration) -> Self {
        Self {
            recording,
            calibration,
            fps: 30.0,
            next: 0,
        }
    }

    /// Sets the frame rate used for pairs without a time stamp (frames/s; non-positive or
    /// non-finite values keep the current one).
    pub fn with_fps(mut self, fps: f64) -> Self {
        if fps.is_finite() && fps > 0.0 {
            self.fps = fps;
        }
        self
    }

    /// The recording played.
    pub fn recording(&self) -> &Recording {
        &self.recording
    }

    /// The index of the pair the next capture returns.
    pub fn position(&self) -> usize {
        self.next
    }

    /// The name of the pair last captured, if any.
    pub fn last_name(&self) -> Option<&str> {
        self.next
            .checked_sub(1)
            .and_then(|i| self.recording.pairs.get(i))
            .map(|p| p.name.as_str())
    }

    /// Starts again from the first pair.
    pub fn rewind(&mut self) {
        self.next = 0;
    }
}

impl ErrorType for FolderCamera {
    type Error = CameraError;
}

impl StereoCamera for FolderCamera {
    /// The next pair. A pair that cannot be decoded or has the wrong size is an error and is
    /// skipped: the next call returns the pair after it.
    fn capture_into(&mut self, frame: &mut StereoFrame) -> Result<(), CameraError> {
        let i = self.next;
        let Some(pair) = self.recording.pairs.get(i) else {
            return Err(CameraError::EndOfStream {
                source_name: self.recording.dir.display().to_string(),
            });
        };
        self.next += 1;
        let left = read_image(&pair.left)?;
        let right = read_image(&pair.right)?;
        check_size(Side::Left, &left, &self.calibration.left)?;
        check_size(Side::Right, &right, &self.calibration.right)?;
        frame.left = left;
        frame.right = right;
        frame.timestamp = super::seconds(self.recording.timestamp(i, self.fps));
        Ok(())
    }

    fn calibration(&self) -> &StereoCalibration {
        &self.calibration
    }
}
