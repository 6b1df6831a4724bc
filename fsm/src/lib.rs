//! # mts-fsm: the multi-throw suturing state machine
//!
//! The closed-loop finite state machine of the report's Figure 6.1, over the `mts-hal` traits
//! only. The surgeon gives the wound path, width, depth and pitch; a [`ThrowPlanner`] plans every
//! throw; then for each throw the two arms run
//!
//! | step | what | failure class |
//! |---|---|---|
//! | S1 orient | estimate the needle held at `N_S` by the right arm, align its plane with the image plane, re-estimate | N.I. |
//! | S0 calibrate (optional) | a free-space hand-off: the left arm grasps the needle from the right (engage, then release), turns it, the estimates measure its error | H.O. |
//! | S2 insert | visual servo to the pre-entry pose, then drive `N_T` along the planned trajectory; every `horizon` poses perceive the tip, update the error belief and re-anchor the rest of the path on the believed tip (re-plan when it left the plan: rolling horizon); check the exit | N.I. |
//! | S3 grasp | the left arm grasps at `N_T` (SNAP rest pose); its jaw's angle tells a missed or unseated grasp, re-grasped before the right releases; a test pull checks the grasp by perception, then the left pulls the needle along the channel the insertion cut (every piece aims at the insertion's pose turned about its centre) in re-observed pieces, on the belief where the needle is hidden | G.P. |
//! | S4 pull | pull away from the exit until taut by the helical-loop thread estimate (radius r, pitch w) and the running budget | G.P. |
//! | S5 hand-off | the left aligns the needle with the image plane, `N_S` is estimated, the right engages at `N_S`, then the left disengages (a real jaw is slow), check | H.O. |
//!
//! Failures (arm errors by [`mts_hal::Error::kind`], lost needle, grasp not held, tip off the
//! plan, planner refusal, thread exhausted) are classified, retried a bounded number of times
//! ([`RecoveryLimits`]) and recorded with every transition in a serde [`RunReport`].
//!
//! | module | what |
//! |---|---|
//! | [`task`] | [`SutureTask`]: `new`, `start`, non-blocking `step`, `run`, `report` |
//! | [`planning`] | [`ThrowPlanner`], [`SurgeonInput`], [`ThrowPlan`] |
//! | [`perception`] | [`NeedlePerception`], [`NeedleHint`], [`NeedleEstimate`] |
//! | [`belief`] | the error belief: a Kalman filter over each arm's registration, kinematic and grasp errors |
//! | [`config`] | [`TaskConfig`] (report defaults: 3 cm/s, SNAP, 39 mm 3/8 needle) |
//! | [`report`] | [`RunReport`], [`FailureMode`], [`FailureCause`], [`Transition`] |
//! | [`geometry`] | pose helpers, image-plane alignment, helical-loop length |
//! | [`arc_planner`] | [`ArcPlanner`], a constant-curvature planner |
//! | [`open_loop`] | [`OpenLoopPerception`], kinematic prediction as the estimate |
//! | [`erased`] | [`Manipulator`], [`erase`]: `Box<dyn Manipulator<Error = HalError>>` |
//! | `adapters` | `needle-planner` and `needle-tracker` (feature `tracker`) |
//!
//! ## Example: four throws with ideal arms, open loop
//! ```
//! use mts_fsm::{ArcPlanner, OpenLoopPerception, SurgeonInput, SutureTask, TaskConfig, TaskOutcome};
//! use mts_hal::mock::{IdealArm, IdealStereoCamera, ManualClock};
//! use mts_hal::{CameraModel, Clock, Distortion, Intrinsics, RobotRegistration, StereoCalibration};
//! use nalgebra::{Isometry3, Point3, Translation3, UnitQuaternion, Vector3};
//! use std::sync::Arc;
//!
//! // world = left camera frame; the tissue surface 20 cm in front of it, normal towards it
//! let base_r = Isometry3::translation(0.1, 0.0, 0.15);
//! let base_l = Isometry3::translation(-0.1, 0.0, 0.15);
//! let cam = CameraModel { intrinsics: Intrinsics::prosilica_gc1290c_6mm(), distortion: Distortion::default() };
//! let calibration = StereoCalibration {
//!     left: cam,
//!     right: cam,
//!     left_in_right: Isometry3::translation(-0.1, 0.0, 0.0),
//!     registrations: vec![
//!         RobotRegistration { robot: "PSM1".into(), left_camera_in_base: base_r.inverse() },
//!         RobotRegistration { robot: "PSM2".into(), left_camera_in_base: base_l.inverse() },
//!     ],
//! };
//! let clock = Arc::new(ManualClock::new());
//! let c: Arc<dyn Clock> = clock.clone();
//! let start = Isometry3::from_parts(Translation3::new(-0.02, 0.0, 0.02), UnitQuaternion::identity());
//! let right = IdealArm::ready_at("PSM1", c.clone(), &start);
//! let left = IdealArm::ready_at("PSM2", c.clone(), &start.inverse());
//! let mut config = TaskConfig::default();
//! // the ideal arm's jaw reads back what it was commanded, not the needle between its jaws
//! config.handling.jaw_sensing = false;
//! let perception = OpenLoopPerception::new(config.needle);
//! let mut task = SutureTask::new(
//!     config, right, left, IdealStereoCamera::new(calibration), ArcPlanner::default(), perception, c,
//! ).unwrap();
//! let input = SurgeonInput {
//!     wound_path: vec![Point3::new(-0.006, 0.0, 0.2), Point3::new(0.006, 0.0, 0.2)],
//!     width: 0.0237,
//!     depth: 0.005,
//!     pitch: 0.003,
//!     surface_normal: Vector3::new(0.0, 0.0, -1.0),
//!     throws: Some(4),
//! };
//! let report = task.run(input).unwrap();
//! assert_eq!(report.outcome, TaskOutcome::Success);
//! assert_eq!(report.throws_completed, 4);
//! println!("{:.0} s", report.total_time);
//! ```

pub mod adapters;
pub mod arc_planner;
pub mod belief;
pub mod config;
pub mod erased;
pub mod geometry;
pub(crate) mod motion;
pub mod open_loop;
pub mod perception;
pub mod planning;
pub mod report;
pub mod task;

pub use arc_planner::ArcPlanner;
pub use config::{
    ArmSafety, ConfigError, HandlingConfig, InsertionConfig, PerceptionConfig, ReachConfig,
    RecoveryLimits, Speeds, TaskConfig, ThreadConfig,
};
pub use erased::{erase, Manipulator};
pub use open_loop::OpenLoopPerception;
pub use perception::{NeedleEstimate, NeedleHint, NeedlePerception, PerceptionError};
pub use planning::{PlanError, SurgeonInput, ThrowPlan, ThrowPlanner};
pub use report::{
    FailureCause, FailureMode, FailureRecord, ReplanRecord, Role, RunReport, StepTimes,
    TaskOutcome, ThreadUse, ThrowOutcome, ThrowReport, Transition,
};
pub use task::{Guarded, JawBelief, SutureTask, TaskError, TaskStatus, GRASP_MARGIN_RAD};
