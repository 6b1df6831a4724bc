//! [`mts_hal::StereoCamera`] implementations for real images: a recorded folder of stereo pairs
//! replayed with its time stamps ([`FolderCamera`]), and OpenCV `VideoCapture` sources — a V4L2
//! device, a GStreamer pipeline (as the dVRK's stereo video is usually captured) or a video file,
//! as two captures or one side-by-side stream ([`VideoCamera`]).
//!
//! Both hand out RGB8 frames of the size the calibration says, or a typed [`CameraError`].

mod folder;
mod video;

pub use folder::FolderCamera;
pub use video::{StereoVideo, VideoCamera, VideoSource};

use crate::cv_image::ImageError;
use crate::error::Side;
use crate::recording::RecordingError;
use mts_hal::ErrorKind;
use thiserror::Error;

/// What a camera of this module could not do.
#[derive(Debug, Clone, PartialEq, Error)]
pub enum CameraError {
    /// The recorded folder could not be read.
    #[error(transparent)]
    Recording(#[from] RecordingError),
    /// An image file of the recording could not be decoded.
    #[error(transparent)]
    Image(#[from] ImageError),
    /// A capture source could not be opened (no such device or file, a pipeline GStreamer
    /// rejects, or a backend OpenCV was built without).
    #[error("cannot open {source_name}")]
    Open {
        /// The source as given.
        source_name: String,
    },
    /// The source has no more frames (the end of a file or recording, or a device gone).
    #[error("{source_name}: no more frames")]
    EndOfStream {
        /// The source.
        source_name: String,
    },
    /// A frame whose size is not the calibration's.
    #[error(
        "{side:?} frame is {got_width} x {got_height} px, the calibration says {width} x {height}"
    )]
    SizeMismatch {
        /// Which view.
        side: Side,
        /// The calibration's width, px.
        width: u32,
        /// The calibration's height, px.
        height: u32,
        /// The frame's width, px.
        got_width: u32,
        /// The frame's height, px.
        got_height: u32,
    },
    /// A side-by-side frame whose width is odd (the two halves cannot be equal).
    #[error("side-by-side frame {width} px wide: not two equal halves")]
    OddSideBySide {
        /// The frame's width, px.
        width: u32,
    },
    /// An OpenCV call failed.
    #[error("OpenCV: {0}")]
    OpenCv(String),
}

impl From<opencv::Error> for CameraError {
    fn from(e: opencv::Error) -> Self {
        CameraError::OpenCv(e.message)
    }
}

impl mts_hal::Error for CameraError {
    fn kind(&self) -> ErrorKind {
        match self {
            CameraError::Open { .. } | CameraError::EndOfStream { .. } => {
                ErrorKind::CommunicationLost
            }
            CameraError::Recording(_)
            | CameraError::SizeMismatch { .. }
            | CameraError::OddSideBySide { .. } => ErrorKind::InvalidArgument,
            CameraError::Image(_) | CameraError::OpenCv(_) => ErrorKind::Other,
        }
    }
}

/// Checks an image against the calibration's size for `side`.
fn check_size(
    side: Side,
    img: &mts_hal::Image,
    cam: &mts_hal::CameraModel,
) -> Result<(), CameraError> {
    let k = &cam.intrinsics;
    if img.width != k.width || img.height != k.height {
        return Err(CameraError::SizeMismatch {
            side,
            width: k.width,
            height: k.height,
            got_width: img.width,
            got_height: img.height,
        });
    }
    Ok(())
}

/// Seconds as a `Duration`: negative or NaN → zero, too large → `Duration::MAX`.
fn seconds(t: f64) -> std::time::Duration {
    if t.is_nan() || t <= 0.0 {
        return std::time::Duration::ZERO;
    }
    std::time::Duration::try_from_secs_f64(t).unwrap_or(std::time::Duration::MAX)
}
