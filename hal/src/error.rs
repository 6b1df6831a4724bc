//! Errors shared by every HAL trait, in the embedded-hal manner.
//!
//! Each trait (`Arm`, `Gripper`, `StereoCamera`) has an associated error type through
//! [`ErrorType`]. That type can be anything a driver likes (a rich enum with structured fields),
//! as long as it implements [`Error`], which maps it onto the small, `#[non_exhaustive]`
//! [`ErrorKind`] that generic code (the state machine) can act on: retry after a timeout, stop on a
//! fault, re-plan after a limit violation.
//!
//! [`HalError`] is a ready-made error (kind + message) for test doubles and for erasing a driver's
//! error type when an arm is held as `dyn Arm<Error = HalError>` (see [`crate::arm::ErasedArm`]).

use serde::{Deserialize, Serialize};

/// What went wrong, in terms a generic task can act on.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[non_exhaustive]
pub enum ErrorKind {
    /// The link to the device is gone (no answers, socket closed, board vanished).
    CommunicationLost,
    /// The device did not answer, or a motion did not finish, in time.
    Timeout,
    /// A command would leave a joint, velocity or workspace limit; nothing was sent.
    LimitViolated,
    /// The device is not in a state that accepts the command (not powered, not homed, busy).
    NotReady,
    /// The device is in FAULT (safety trip, watchdog, over-current, sensor mismatch).
    Fault,
    /// The caller passed something unusable: NaN, wrong length, unknown command.
    InvalidArgument,
    /// Anything else.
    Other,
}

impl core::fmt::Display for ErrorKind {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        let s = match self {
            ErrorKind::CommunicationLost => "communication lost",
            ErrorKind::Timeout => "timeout",
            ErrorKind::LimitViolated => "limit violated",
            ErrorKind::NotReady => "not ready",
            ErrorKind::Fault => "fault",
            ErrorKind::InvalidArgument => "invalid argument",
            ErrorKind::Other => "other error",
        };
        f.write_str(s)
    }
}

/// An error of a HAL device: any `std::error::Error` that can say its [`ErrorKind`].
pub trait Error: core::fmt::Debug + core::fmt::Display + Send + Sync + 'static {
    /// The generic kind of this error.
    fn kind(&self) -> ErrorKind;
}

impl Error for ErrorKind {
    fn kind(&self) -> ErrorKind {
        *self
    }
}

/// Supertrait naming a device's error type (embedded-hal's `ErrorType`).
pub trait ErrorType {
    /// The error every fallible method of the device returns.
    type Error: Error;
}

impl<T: ErrorType + ?Sized> ErrorType for &mut T {
    type Error = T::Error;
}

impl<T: ErrorType + ?Sized> ErrorType for Box<T> {
    type Error = T::Error;
}

/// A plain error: a kind and a human-readable message.
///
/// Used by the test doubles and by [`crate::arm::ErasedArm`] to give arms of different drivers one
/// error type.
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize, thiserror::Error)]
#[error("{kind}: {message}")]
pub struct HalError {
    /// The generic kind.
    pub kind: ErrorKind,
    /// What happened, for people.
    pub message: String,
}

impl HalError {
    /// Builds an error of `kind` with `message`.
    pub fn new(kind: ErrorKind, message: impl Into<String>) -> Self {
        Self {
            kind,
            message: message.into(),
        }
    }

    /// Erases any HAL error into a `HalError`, keeping its kind and its `Display` text.
    pub fn from_error<E: Error>(e: &E) -> Self {
        Self::new(e.kind(), e.to_string())
    }
}

impl Error for HalError {
    fn kind(&self) -> ErrorKind {
        self.kind
    }
}

/// Checks that every value is finite; the error names `what` and the first bad index.
///
/// # Errors
/// [`HalError`] of kind [`ErrorKind::InvalidArgument`] if any value is NaN or infinite.
pub fn check_finite(what: &str, values: &[f64]) -> Result<(), HalError> {
    match values.iter().position(|v| !v.is_finite()) {
        None => Ok(()),
        Some(i) => Err(HalError::new(
            ErrorKind::InvalidArgument,
            format!("{what}[{i}] is not finite ({})", values[i]),
        )),
    }
}

/// Checks that a pose has a finite translation and a finite, unit rotation.
///
/// # Errors
/// [`HalError`] of kind [`ErrorKind::InvalidArgument`] naming `what`.
pub fn check_pose(what: &str, pose: &nalgebra::Isometry3<f64>) -> Result<(), HalError> {
    let t = pose.translation.vector;
    let q = pose.rotation.quaternion().coords;
    let finite = t.iter().chain(q.iter()).all(|v| v.is_finite());
    if !finite {
        return Err(HalError::new(
            ErrorKind::InvalidArgument,
            format!("{what} has a NaN or infinite component"),
        ));
    }
    if (q.norm() - 1.0).abs() > 1e-6 {
        return Err(HalError::new(
            ErrorKind::InvalidArgument,
            format!(
                "{what} rotation is not a unit quaternion (norm {})",
                q.norm()
            ),
        ));
    }
    Ok(())
}
