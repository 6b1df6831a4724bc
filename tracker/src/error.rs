//! Typed errors of the tracker. Nothing in the tracker panics on input: every bad frame, bad
//! calibration or failed fit is one of these.

use thiserror::Error;

/// Which image of the pair.
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
pub enum Side {
    /// Left camera.
    Left,
    /// Right camera.
    Right,
}

impl core::fmt::Display for Side {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        f.write_str(match self {
            Side::Left => "left",
            Side::Right => "right",
        })
    }
}

/// Errors of [`crate::cpd`].
#[derive(Debug, Clone, PartialEq, Error)]
pub enum CpdError {
    /// A configuration value is out of range.
    #[error("CPD configuration: `{field}` out of range")]
    BadConfig {
        /// Field name.
        field: &'static str,
    },
    /// Data and model have different dimensions.
    #[error("CPD: data has dimension {data}, model {model}")]
    DimensionMismatch {
        /// Data dimension.
        data: usize,
        /// Model dimension.
        model: usize,
    },
    /// Fewer than D + 1 points in a set.
    #[error("CPD: too few points (data {data}, model {model})")]
    TooFewPoints {
        /// Data points.
        data: usize,
        /// Model points.
        model: usize,
    },
    /// NaN or infinity in the input or the result.
    #[error("CPD: non-finite values")]
    NonFinite,
    /// A singular M-step (all responsibilities on too few points).
    #[error("CPD: degenerate M-step")]
    Degenerate,
}

/// Configuration errors ([`crate::TrackerConfig::validate`], [`crate::Tracker::new`]).
#[derive(Debug, Clone, PartialEq, Error)]
pub enum ConfigError {
    /// A value is out of range.
    #[error("tracker configuration: `{field}` out of range ({reason})")]
    OutOfRange {
        /// Field path.
        field: &'static str,
        /// What is expected.
        reason: &'static str,
    },
    /// A bad CPD configuration.
    #[error(transparent)]
    Cpd(#[from] CpdError),
    /// The calibration is unusable (non-finite, zero focal length, zero baseline).
    #[error("calibration: {reason}")]
    BadCalibration {
        /// What is wrong.
        reason: &'static str,
    },
    /// The world registration named in the configuration is not in the calibration.
    #[error("calibration has no registration for robot `{robot}`")]
    NoRegistration {
        /// Robot name.
        robot: String,
    },
}

/// Why a frame produced no estimate.
#[derive(Debug, Clone, PartialEq, Error)]
pub enum TrackError {
    /// An image is empty or its buffer does not match its size.
    #[error("{side} image is empty or malformed ({width}x{height}, {len} bytes)")]
    MalformedImage {
        /// Which image.
        side: Side,
        /// Width, px.
        width: u32,
        /// Height, px.
        height: u32,
        /// Buffer length, bytes.
        len: usize,
    },
    /// An image's size differs from the calibration.
    #[error("{side} image is {got_width}x{got_height}, calibration says {width}x{height}")]
    SizeMismatch {
        /// Which image.
        side: Side,
        /// Calibrated width, px.
        width: u32,
        /// Calibrated height, px.
        height: u32,
        /// Image width, px.
        got_width: u32,
        /// Image height, px.
        got_height: u32,
    },
    /// Too few needle-coloured pixels in an image.
    #[error("no needle in the {side} image ({pixels} needle pixels, need {needed})")]
    NoNeedle {
        /// Which image.
        side: Side,
        /// Needle pixels found (after morphology and area filtering).
        pixels: usize,
        /// Required.
        needed: usize,
    },
    /// CPD failed on an image.
    #[error("ellipse fit failed in the {side} image: {source}")]
    Registration {
        /// Which image.
        side: Side,
        /// The CPD error.
        source: CpdError,
    },
    /// The fitted arc is degenerate (a line, a point, or no stereo overlap).
    #[error("degenerate fit: {reason}")]
    DegenerateFit {
        /// What went wrong.
        reason: &'static str,
    },
    /// Too few stereo correspondences could be triangulated.
    #[error("only {got} triangulated needle points, need {needed}")]
    TooFewCorrespondences {
        /// Triangulated points.
        got: usize,
        /// Required.
        needed: usize,
    },
    /// The 3-D fit contradicts the needle's known radius.
    #[error("fitted radius {fitted_m:.5} m, needle radius {expected_m:.5} m")]
    RadiusMismatch {
        /// Free-radius circle fit, m.
        fitted_m: f64,
        /// Known radius, m.
        expected_m: f64,
    },
    /// The triangulated points are not on the needle's circle (RMS residual too large).
    #[error("3-D fit residual {rms_m:.5} m exceeds {limit_m:.5} m")]
    PoorFit {
        /// RMS distance of the points to the fitted circle, m.
        rms_m: f64,
        /// Limit, m.
        limit_m: f64,
    },
    /// The measurement disagrees with the Kalman prediction (innovation gate).
    #[error("measurement rejected by the filter gate (Mahalanobis² {d2:.1} > {gate:.1})")]
    Gated {
        /// Squared Mahalanobis distance of the innovation.
        d2: f64,
        /// Gate.
        gate: f64,
    },
    /// An OpenCV call failed.
    #[error("OpenCV: {message}")]
    OpenCv {
        /// OpenCV's message.
        message: String,
    },
}

impl From<opencv::Error> for TrackError {
    fn from(e: opencv::Error) -> Self {
        TrackError::OpenCv { message: e.message }
    }
}
