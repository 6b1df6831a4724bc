//! # mts-hal: the hardware abstraction of the multi-throw suturing stack
//!
//! Traits and plain types only, in the manner of `embedded-hal`: the planner-facing and
//! task-facing view of a surgical robot, independent of who drives it.
//!
//! | module | what |
//! |---|---|
//! | [`arm`] | [`Arm`]: CRTK arm (`operating_state`, `state_command`, `measured_js`, `servo_jp`, `move_cp`, …) |
//! | [`gripper`] | [`Gripper`] (`jaw/…`) and [`SnapJaw`], the Suture Needle Angular Positioner geometry |
//! | [`needle`] | [`SutureNeedle`] and the needle frame convention |
//! | [`camera`] | [`StereoCamera`], frames and calibration |
//! | [`time`] | [`Clock`]: time is passed in, never read from the wall |
//! | [`error`] | [`Error`] with [`ErrorKind`], [`ErrorType`], [`HalError`] |
//! | [`lie`] | SO(3)/SE(3) exp, log, adjoint and Jacobians (twists `[v; ω]`), shared by planner and task |
//! | [`limits`] | safety decorators wrapping any arm (joint, velocity, workspace limits) |
//! | `mock` (feature `mock`) | an ideal arm, camera and clock for unit tests |
//!
//! ## Implementing the traits (a driver)
//! A driver picks an error type (an enum with structured fields, say), implements
//! [`Error::kind`] for it, implements [`ErrorType`] on its device, then [`Arm`] (and [`Gripper`] if
//! the arm carries a jaw). Joint vectors follow `configuration_js` order; poses are the tool tip
//! in the arm base frame in metres; timestamps come from the driver's [`Clock`] (zero = invalid).
//! `move_*` start a trajectory and return; `operating_state().is_busy` tells when it ends.
//!
//! ## Using the traits (a task)
//! A task takes `impl Arm + Gripper` (or `Box<dyn Arm<Error = HalError>>` through
//! [`arm::ErasedArm`]), wraps it in the [`limits`] decorators, and matches on `e.kind()`.
//!
//! ```
//! use mts_hal::{Arm, Gripper, ErrorKind, StateCommand};
//! use mts_hal::limits::{JointLimitGuard, WorkspaceBox, WorkspaceLimitGuard};
//! use nalgebra::{Isometry3, Vector3};
//!
//! /// Moves the tip 1 cm up, whatever the arm is.
//! fn lift<A: Arm + Gripper>(arm: &mut A) -> Result<(), A::Error> {
//!     let mut goal = arm.measured_cp()?.tip_in_base;
//!     goal.translation.vector += Vector3::new(0.0, 0.0, 0.01);
//!     arm.move_cp(&goal)?;
//!     arm.close()
//! }
//!
//! # #[cfg(feature = "mock")] {
//! use mts_hal::mock::{IdealArm, ManualClock};
//! use std::sync::Arc;
//! let clock = Arc::new(ManualClock::new());
//! let arm = IdealArm::ready_at("PSM1", clock, &Isometry3::identity());
//! let bounds = WorkspaceBox { min: [-0.1, -0.1, -0.1], max: [0.1, 0.1, 0.005] };
//! let mut arm = WorkspaceLimitGuard::new(JointLimitGuard::new(arm, 0.0), bounds);
//! // 1 cm up leaves the box (z ≤ 5 mm): refused, nothing sent
//! let err = lift(&mut arm).unwrap_err();
//! assert_eq!(mts_hal::Error::kind(&err), ErrorKind::LimitViolated);
//! arm.state_command(StateCommand::Pause).unwrap();
//! # }
//! ```

pub mod arm;
pub mod camera;
pub mod error;
pub mod gripper;
pub mod lie;
pub mod limits;
pub mod needle;
pub mod time;

#[cfg(any(test, feature = "mock"))]
pub mod mock;

pub use arm::{
    Arm, CartesianState, ErasedArm, JointInfo, JointKind, JointState, OperatingState,
    OperatingStatus, StateCommand, TrajectoryLimits,
};
pub use camera::{
    CameraModel, Distortion, Image, Intrinsics, RobotRegistration, StereoCalibration, StereoCamera,
    StereoFrame,
};
pub use error::{Error, ErrorKind, ErrorType, HalError};
pub use gripper::{CaptureRegion, Gripper, JawContact, NeedleFace, SnapError, SnapJaw};
pub use needle::SutureNeedle;
pub use time::{Clock, SystemClock, UtcClock};
