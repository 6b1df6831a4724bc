//! Saving the frames the perception could not find the needle in (`mts-sim run
//! --save-lost-frames DIR`), so that a lost track can be looked at and replayed.
//!
//! [`LostFrameRecorder`] wraps the trial's [`NeedlePerception`]: each time an estimate fails
//! (any [`PerceptionError`]) it writes, into the trial's folder `DIR/trial-SEED/`,
//! - the stereo pair as `NNNNNN_left.png` / `NNNNNN_right.png` and its exposure time in
//!   `timestamps.txt` (the naming of `needle_tracker::recording`, so the folder is a
//!   `needle-track --pairs` input),
//! - `calibration.yml`: the calibration the perception was given (OpenCV `stereoCalibrate`
//!   YAML, `T` in metres: `needle-track --calib calibration.yml --units m`),
//! - `priors.jsonl`: one line a saved pair, the state machine's prediction of the needle frame
//!   in the left camera frame (`needle-track --priors priors.jsonl` replays with it), whether an
//!   arm held it, and the error.
//!
//! At most [`LostFrameRecorder::limit`] pairs a trial are written. Writing never changes the
//! estimate handed back; a write that fails is reported once on standard error and the
//! recorder stops writing.

use std::io::Write;
use std::path::{Path, PathBuf};

use mts_fsm::perception::{NeedleEstimate, NeedleHint, NeedlePerception, PerceptionError};
use mts_hal::{StereoCalibration, StereoFrame};

/// The trial's perception, saving the frames it fails on (see the module docs).
pub struct LostFrameRecorder {
    inner: Box<dyn NeedlePerception>,
    dir: PathBuf,
    /// Pairs saved so far.
    saved: usize,
    /// Most pairs saved in a trial.
    pub limit: usize,
    calibration_written: bool,
    failed: bool,
}

impl std::fmt::Debug for LostFrameRecorder {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("LostFrameRecorder")
            .field("dir", &self.dir)
            .field("saved", &self.saved)
            .field("limit", &self.limit)
            .finish_non_exhaustive()
    }
}

/// One line of `priors.jsonl`.
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct LostFrameLine {
    /// The pair's name (`NNNNNN`).
    pub pair: String,
    /// Exposure time on the camera's clock, s.
    pub timestamp_s: f64,
    /// The predicted needle frame `N` in the left camera frame (metres), if the state machine
    /// gave one.
    pub needle_in_left: Option<nalgebra::Isometry3<f64>>,
    /// Whether an arm held the needle.
    pub held: Option<bool>,
    /// The perception's error.
    pub error: String,
}

impl LostFrameRecorder {
    /// Wraps `inner`, saving into `dir` (made when the first pair is saved); at most 40 pairs.
    pub fn new(inner: Box<dyn NeedlePerception>, dir: PathBuf) -> Self {
        Self {
            inner,
            dir,
            saved: 0,
            limit: 40,
            calibration_written: false,
            failed: false,
        }
    }

    /// Pairs saved so far.
    pub fn saved(&self) -> usize {
        self.saved
    }

    fn save(
        &mut self,
        frame: &StereoFrame,
        calibration: &StereoCalibration,
        hint: Option<&NeedleHint>,
        error: &PerceptionError,
    ) -> Result<(), String> {
        let dir = &self.dir;
        std::fs::create_dir_all(dir).map_err(|e| format!("{}: {e}", dir.display()))?;
        if !self.calibration_written {
            let text = needle_tracker::calib_file::opencv_stereo_to_string(calibration, false)
                .map_err(|e| e.to_string())?;
            write_file(&dir.join("calibration.yml"), text.as_bytes())?;
            self.calibration_written = true;
        }
        let name = format!("{:06}", self.saved);
        for (img, side) in [(&frame.left, "left"), (&frame.right, "right")] {
            needle_tracker::cv_image::write_image(&dir.join(format!("{name}_{side}.png")), img)
                .map_err(|e| e.to_string())?;
        }
        let t = frame.timestamp.as_secs_f64();
        append_line(&dir.join("timestamps.txt"), &format!("{name} {t}"))?;
        let line = LostFrameLine {
            pair: name,
            timestamp_s: t,
            needle_in_left: hint.map(|h| h.predicted_needle_in_world),
            held: hint.map(|h| h.held),
            error: error.to_string(),
        };
        let json = serde_json::to_string(&line).map_err(|e| e.to_string())?;
        append_line(&dir.join("priors.jsonl"), &json)?;
        self.saved += 1;
        Ok(())
    }
}

fn write_file(path: &Path, bytes: &[u8]) -> Result<(), String> {
    std::fs::write(path, bytes).map_err(|e| format!("{}: {e}", path.display()))
}

fn append_line(path: &Path, line: &str) -> Result<(), String> {
    let mut f = std::fs::OpenOptions::new()
        .create(true)
        .append(true)
        .open(path)
        .map_err(|e| format!("{}: {e}", path.display()))?;
    writeln!(f, "{line}").map_err(|e| format!("{}: {e}", path.display()))
}

impl NeedlePerception for LostFrameRecorder {
    fn estimate(
        &mut self,
        frame: &StereoFrame,
        calibration: &StereoCalibration,
        hint: Option<&NeedleHint>,
    ) -> Result<NeedleEstimate, PerceptionError> {
        let out = self.inner.estimate(frame, calibration, hint);
        if let Err(e) = &out {
            if !self.failed && self.saved < self.limit {
                if let Err(w) = self.save(frame, calibration, hint, e) {
                    eprintln!("mts-sim: --save-lost-frames stopped: {w}");
                    self.failed = true;
                }
            }
        }
        out
    }

    fn reset(&mut self) {
        self.inner.reset();
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use mts_hal::{CameraModel, Distortion, Image, Intrinsics};
    use nalgebra::Isometry3;
    use std::time::Duration;

    /// A perception that never finds the needle.
    struct Blind;
    impl NeedlePerception for Blind {
        fn estimate(
            &mut self,
            _: &StereoFrame,
            _: &StereoCalibration,
            _: Option<&NeedleHint>,
        ) -> Result<NeedleEstimate, PerceptionError> {
            Err(PerceptionError::NotFound {
                reason: "blind".into(),
            })
        }
    }

    #[test]
    fn a_failed_estimate_leaves_a_replayable_folder() {
        let dir = std::env::temp_dir().join(format!("mts-lost-frames-{}", std::process::id()));
        let _ = std::fs::remove_dir_all(&dir);
        let cam = CameraModel {
            intrinsics: Intrinsics {
                fx: 800.0,
                fy: 800.0,
                cx: 32.0,
                cy: 24.0,
                width: 64,
                height: 48,
            },
            distortion: Distortion::default(),
        };
        let cal = StereoCalibration {
            left: cam,
            right: cam,
            left_in_right: Isometry3::translation(-0.005, 0.0, 0.0),
            registrations: Vec::new(),
        };
        let frame = StereoFrame {
            left: Image::new(64, 48),
            right: Image::new(64, 48),
            timestamp: Duration::from_millis(1500),
        };
        let hint = NeedleHint {
            predicted_needle_in_world: Isometry3::translation(0.0, 0.01, 0.12),
            held: true,
            regrasped: false,
            time: Duration::from_millis(1500),
        };
        let mut rec = LostFrameRecorder::new(Box::new(Blind), dir.clone());
        rec.limit = 2;
        for _ in 0..3 {
            assert!(rec.estimate(&frame, &cal, Some(&hint)).is_err());
        }
        assert_eq!(rec.saved(), 2, "the limit holds");
        let recording = needle_tracker::recording::Recording::open(&dir).unwrap();
        assert_eq!(recording.pairs.len(), 2);
        let back = needle_tracker::calib_file::load_opencv_stereo(
            &dir.join("calibration.yml"),
            needle_tracker::calib_file::Units::Metres,
            None,
        )
        .unwrap();
        assert!((back.left_in_right.translation.vector.x + 0.005).abs() < 1e-9);
        let lines: Vec<LostFrameLine> = std::fs::read_to_string(dir.join("priors.jsonl"))
            .unwrap()
            .lines()
            .map(|l| serde_json::from_str(l).unwrap())
            .collect();
        assert_eq!(lines.len(), 2);
        assert_eq!(lines[1].pair, "000001");
        assert_eq!(lines[0].held, Some(true));
        assert!((lines[0].timestamp_s - 1.5).abs() < 1e-12);
        assert_eq!(
            lines[0].needle_in_left,
            Some(hint.predicted_needle_in_world)
        );
        assert!(lines[0].error.contains("blind"));
        let _ = std::fs::remove_dir_all(&dir);
    }
}
