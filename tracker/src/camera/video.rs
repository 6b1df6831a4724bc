//! [`VideoCamera`]: stereo frames from OpenCV `VideoCapture` — a V4L2 device, a GStreamer
//! pipeline or a video file — as two synchronised captures or one side-by-side stream.

use super::{check_size, seconds, CameraError};
use crate::cv_image::bgr_into_image;
use crate::error::Side;
use mts_hal::{ErrorType, StereoCalibration, StereoCamera, StereoFrame};
use opencv::core::{Mat, Rect};
use opencv::prelude::*;
use opencv::videoio::{self, VideoCapture};
use std::path::PathBuf;
use std::time::Instant;

/// One capture source.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum VideoSource {
    /// A capture device by index (`/dev/video<N>` through V4L2 on Linux).
    Device(i32),
    /// A GStreamer pipeline ending in `appsink` (e.g. the dVRK's
    /// `decklinkvideosrc ! videoconvert ! appsink`); needs OpenCV built with GStreamer.
    Pipeline(String),
    /// A video file (any container and codec the OpenCV build decodes).
    File(PathBuf),
}

impl VideoSource {
    /// Reads a source the way the CLI takes it: all digits → a device index; text with a
    /// GStreamer link ` ! ` → a pipeline; anything else → a file.
    pub fn parse(s: &str) -> Self {
        let t = s.trim();
        if !t.is_empty() && t.len() < 10 && t.bytes().all(|b| b.is_ascii_digit()) {
            if let Ok(i) = t.parse() {
                return VideoSource::Device(i);
            }
        }
        if t.contains(" ! ") {
            return VideoSource::Pipeline(t.to_owned());
        }
        VideoSource::File(PathBuf::from(s))
    }

    fn name(&self) -> String {
        match self {
            VideoSource::Device(i) => format!("capture device {i}"),
            VideoSource::Pipeline(p) => format!("GStreamer pipeline `{p}`"),
            VideoSource::File(f) => format!("video file {}", f.display()),
        }
    }

    fn open(&self) -> Result<VideoCapture, CameraError> {
        let fail = || CameraError::Open {
            source_name: self.name(),
        };
        let cap = match self {
            VideoSource::Device(i) => VideoCapture::new(*i, videoio::CAP_ANY),
            VideoSource::Pipeline(p) => VideoCapture::from_file(p, videoio::CAP_GSTREAMER),
            VideoSource::File(f) => {
                if !f.is_file() {
                    return Err(fail());
                }
                let p = f.to_str().ok_or_else(fail)?;
                VideoCapture::from_file(p, videoio::CAP_ANY)
            }
        }
        .map_err(|_| fail())?;
        if !cap.is_opened().unwrap_or(false) {
            return Err(fail());
        }
        Ok(cap)
    }
}

/// How the two views arrive.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum StereoVideo {
    /// Two sources, left and right (grabbed one after the other, then decoded, to keep them as
    /// close in time as the sources allow).
    Pair {
        /// Left view.
        left: VideoSource,
        /// Right view.
        right: VideoSource,
    },
    /// One source whose frames hold the left view in their left half and the right in the
    /// right half.
    SideBySide(VideoSource),
}

struct Capture {
    cap: VideoCapture,
    name: String,
    is_file: bool,
    fps: f64,
}

impl Capture {
    fn open(src: &VideoSource) -> Result<Self, CameraError> {
        let cap = src.open()?;
        let fps = cap.get(videoio::CAP_PROP_FPS).unwrap_or(0.0);
        Ok(Self {
            cap,
            name: src.name(),
            is_file: matches!(src, VideoSource::File(_)),
            fps: if fps.is_finite() && fps > 0.0 {
                fps
            } else {
                0.0
            },
        })
    }

    fn grab(&mut self) -> Result<(), CameraError> {
        if self.cap.grab().unwrap_or(false) {
            Ok(())
        } else {
            Err(CameraError::EndOfStream {
                source_name: self.name.clone(),
            })
        }
    }

    fn retrieve(&mut self, m: &mut Mat) -> Result<(), CameraError> {
        if self.cap.retrieve_def(m).unwrap_or(false) && !m.empty() {
            Ok(())
        } else {
            Err(CameraError::EndOfStream {
                source_name: self.name.clone(),
            })
        }
    }
}

/// A [`StereoCamera`] over OpenCV `VideoCapture`.
///
/// Time stamps: for a file, the frame's index over the file's frame rate (its position in the
/// video; `CAP_PROP_POS_MSEC` if the file gives no rate); for a device or pipeline, the
/// backend's `CAP_PROP_POS_MSEC` when it gives increasing values (V4L2 buffer times), else the
/// time since the camera was opened. Frames must have the calibration's size
/// ([`CameraError::SizeMismatch`]).
pub struct VideoCamera {
    left: Capture,
    right: Option<Capture>,
    calibration: StereoCalibration,
    opened: Instant,
    frames: u64,
    last_ms: f64,
    buf_l: Mat,
    buf_r: Mat,
}

impl std::fmt::Debug for VideoCamera {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("VideoCamera")
            .field("left", &self.left.name)
            .field("right", &self.right.as_ref().map(|c| &c.name))
            .field("frames", &self.frames)
            .finish_non_exhaustive()
    }
}

impl VideoCamera {
    /// Opens the source(s).
    ///
    /// # Errors
    /// [`CameraError::Open`] naming the source that could not be opened.
    pub fn open(video: &StereoVideo, calibration: StereoCalibration) -> Result<Self, CameraError> {
        let (left, right) = match video {
            StereoVideo::Pair { left, right } => {
                (Capture::open(left)?, Some(Capture::open(right)?))
            }
            StereoVideo::SideBySide(s) => (Capture::open(s)?, None),
        };
        Ok(Self {
            left,
            right,
            calibration,
            opened: Instant::now(),
            frames: 0,
            last_ms: f64::NEG_INFINITY,
            buf_l: Mat::default(),
            buf_r: Mat::default(),
        })
    }

    /// The size of one view, px, read off the first frame of a fresh capture of `video` (for
    /// a calibration file that does not say it).
    ///
    /// # Errors
    /// [`CameraError::Open`], [`CameraError::EndOfStream`] for a source without a frame,
    /// [`CameraError::OddSideBySide`].
    pub fn probe_size(video: &StereoVideo) -> Result<(u32, u32), CameraError> {
        let (src, halve) = match video {
            StereoVideo::Pair { left, .. } => (left, false),
            StereoVideo::SideBySide(s) => (s, true),
        };
        let mut c = Capture::open(src)?;
        let mut m = Mat::default();
        c.grab()?;
        c.retrieve(&mut m)?;
        let (w, h) = (m.cols() as u32, m.rows() as u32);
        if halve && w % 2 != 0 {
            return Err(CameraError::OddSideBySide { width: w });
        }
        Ok((if halve { w / 2 } else { w }, h))
    }

    /// Frames captured so far.
    pub fn frames(&self) -> u64 {
        self.frames
    }

    fn timestamp(&mut self) -> f64 {
        let ms = self.left.cap.get(videoio::CAP_PROP_POS_MSEC).unwrap_or(0.0);
        let index = self.frames as f64;
        let t = if self.left.is_file && self.left.fps > 0.0 {
            index / self.left.fps
        } else if ms.is_finite() && ms > self.last_ms && (ms > 0.0 || self.frames == 0) {
            ms * 1e-3
        } else {
            self.opened.elapsed().as_secs_f64()
        };
        if ms.is_finite() {
            self.last_ms = ms;
        }
        t
    }
}

impl ErrorType for VideoCamera {
    type Error = CameraError;
}

impl StereoCamera for VideoCamera {
    fn capture_into(&mut self, frame: &mut StereoFrame) -> Result<(), CameraError> {
        self.left.grab()?;
        if let Some(r) = &mut self.right {
            r.grab()?;
        }
        self.left.retrieve(&mut self.buf_l)?;
        match &mut self.right {
            Some(r) => {
                r.retrieve(&mut self.buf_r)?;
                bgr_into_image(&self.buf_l, &mut frame.left)?;
                bgr_into_image(&self.buf_r, &mut frame.right)?;
            }
            None => {
                let (w, h) = (self.buf_l.cols(), self.buf_l.rows());
                if w % 2 != 0 {
                    return Err(CameraError::OddSideBySide { width: w as u32 });
                }
                let half = w / 2;
                let l = Mat::roi(&self.buf_l, Rect::new(0, 0, half, h))?;
                let r = Mat::roi(&self.buf_l, Rect::new(half, 0, half, h))?;
                bgr_into_image(&l.try_clone()?, &mut frame.left)?;
                bgr_into_image(&r.try_clone()?, &mut frame.right)?;
            }
        }
        check_size(Side::Left, &frame.left, &self.calibration.left)?;
        check_size(Side::Right, &frame.right, &self.calibration.right)?;
        frame.timestamp = seconds(self.timestamp());
        self.frames += 1;
        Ok(())
    }

    fn calibration(&self) -> &StereoCalibration {
        &self.calibration
    }
}
