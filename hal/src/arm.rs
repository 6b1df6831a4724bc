//! The [`Arm`] trait: a robot arm in the CRTK vocabulary (Collaborative Robotics Toolkit), as the
//! dVRK exposes it.
//!
//! Queries: [`Arm::operating_state`], [`Arm::measured_js`], [`Arm::setpoint_js`],
//! [`Arm::measured_cp`], [`Arm::setpoint_cp`]. Commands: [`Arm::state_command`] (enable, disable,
//! home, unhome, pause, resume), [`Arm::servo_jp`] / [`Arm::servo_cp`] (streamed set points, applied
//! as they come, no interpolation), [`Arm::move_jp`] / [`Arm::move_cp`] (the arm plans a trajectory;
//! `is_busy` is true until it ends), [`Arm::hold`].
//!
//! Units: joint positions in rad (revolute) or m (prismatic), velocities per second, efforts in
//! N·m or N; Cartesian poses are `Isometry3<f64>` in metres, the tool tip in the arm's base frame
//! (`tip_in_base`). Timestamps are [`Duration`]s of the arm's [`crate::Clock`]; a zero timestamp
//! means "no valid data yet" (CRTK's convention).
//!
//! A driver implements this trait (see the crate docs); a task holds `impl Arm` or, to mix arms of
//! different drivers, `Box<dyn Arm<Error = HalError>>` through [`ErasedArm`]. Safety limits are
//! decorators in [`crate::limits`] that wrap any arm.

use crate::error::{ErrorType, HalError};
use nalgebra::Isometry3;
use serde::{Deserialize, Serialize};
use std::time::Duration;

/// CRTK operating state.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, Deserialize)]
pub enum OperatingState {
    /// Powered off or amplifiers off; accepts `enable`.
    Disabled,
    /// Powered and controlled.
    Enabled,
    /// Enabled but holding, ignoring motion commands until `resume`.
    Paused,
    /// A safety check tripped; the arm is powered off. `disable` then `enable` to recover.
    Fault,
}

/// The full CRTK operating status.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct OperatingStatus {
    /// Main state.
    pub state: OperatingState,
    /// True once homing has finished (joint positions are absolute).
    pub is_homed: bool,
    /// True while a `move_*` trajectory (or homing) runs.
    pub is_busy: bool,
    /// Why the arm is in FAULT, for people (the driver's typed reason, rendered).
    pub fault_reason: Option<String>,
}

impl OperatingStatus {
    /// Enabled, homed and not busy: ready for the next command.
    pub fn is_ready(&self) -> bool {
        self.state == OperatingState::Enabled && self.is_homed && !self.is_busy
    }
}

/// CRTK `state_command` values.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, Deserialize)]
pub enum StateCommand {
    /// Power on and enable control.
    Enable,
    /// Power off.
    Disable,
    /// Find absolute joint positions (and go to the home pose).
    Home,
    /// Forget homing.
    Unhome,
    /// Hold and ignore motion commands.
    Pause,
    /// Leave PAUSED.
    Resume,
}

impl StateCommand {
    /// The CRTK string (`"enable"`, `"disable"`, `"home"`, `"unhome"`, `"pause"`, `"resume"`).
    pub fn as_crtk(&self) -> &'static str {
        match self {
            StateCommand::Enable => "enable",
            StateCommand::Disable => "disable",
            StateCommand::Home => "home",
            StateCommand::Unhome => "unhome",
            StateCommand::Pause => "pause",
            StateCommand::Resume => "resume",
        }
    }
}

impl core::str::FromStr for StateCommand {
    type Err = HalError;
    fn from_str(s: &str) -> Result<Self, HalError> {
        Ok(match s {
            "enable" => StateCommand::Enable,
            "disable" => StateCommand::Disable,
            "home" => StateCommand::Home,
            "unhome" => StateCommand::Unhome,
            "pause" => StateCommand::Pause,
            "resume" => StateCommand::Resume,
            other => {
                return Err(HalError::new(
                    crate::ErrorKind::InvalidArgument,
                    format!("unknown CRTK state command {other:?}"),
                ))
            }
        })
    }
}

/// Joint state: position / velocity / effort per joint, and when it was sampled.
///
/// Vectors have one entry per joint in [`Arm::configuration_js`] order; `velocity` and `effort`
/// may be empty when the device does not provide them.
#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
pub struct JointState {
    /// rad or m.
    pub position: Vec<f64>,
    /// rad/s or m/s.
    pub velocity: Vec<f64>,
    /// N·m or N.
    pub effort: Vec<f64>,
    /// Sample time on the arm's clock; zero = invalid.
    pub timestamp: Duration,
}

impl JointState {
    /// A state with positions only.
    pub fn from_position(position: Vec<f64>, timestamp: Duration) -> Self {
        Self {
            position,
            velocity: Vec::new(),
            effort: Vec::new(),
            timestamp,
        }
    }
}

/// A stamped Cartesian pose of the tool tip in the arm's base frame.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct CartesianState {
    /// Tool tip pose in the arm base frame, metres.
    pub tip_in_base: Isometry3<f64>,
    /// Sample time on the arm's clock; zero = invalid.
    pub timestamp: Duration,
}

/// Kind of joint.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, Deserialize)]
pub enum JointKind {
    /// Rotation, position in rad.
    Revolute,
    /// Translation, position in m.
    Prismatic,
}

/// Static description of one joint (CRTK `configuration_js`).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct JointInfo {
    /// Name, e.g. `"outer_yaw"`.
    pub name: String,
    /// Revolute or prismatic.
    pub kind: JointKind,
    /// Lower position limit, rad or m.
    pub lower: f64,
    /// Upper position limit, rad or m.
    pub upper: f64,
    /// Maximum speed, rad/s or m/s.
    pub max_velocity: f64,
}

/// Speed limits a `move_*` trajectory must respect.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct TrajectoryLimits {
    /// Tool-tip linear speed, m/s (the report's robot ran at 0.03 m/s).
    pub linear_speed: f64,
    /// Tool-tip angular speed, rad/s.
    pub angular_speed: f64,
    /// Fraction (0, 1] of each joint's `max_velocity` for `move_jp`.
    pub joint_speed_ratio: f64,
}

impl Default for TrajectoryLimits {
    fn default() -> Self {
        Self {
            linear_speed: 0.03,
            angular_speed: 0.5,
            joint_speed_ratio: 0.5,
        }
    }
}

/// A robot arm with the CRTK command set. Every method is fallible and takes `&mut self`
/// (embedded-hal style); the trait is object-safe.
pub trait Arm: ErrorType {
    /// The arm's name (e.g. `"PSM1"`).
    fn name(&self) -> &str;

    /// Joint descriptions in the order of every joint vector this arm takes or returns.
    fn configuration_js(&self) -> &[JointInfo];

    /// CRTK operating state.
    fn operating_state(&mut self) -> Result<OperatingStatus, Self::Error>;

    /// CRTK `state_command`. Returns once the command is accepted; poll
    /// [`Arm::operating_state`] for the result (powering and homing take time).
    fn state_command(&mut self, command: StateCommand) -> Result<(), Self::Error>;

    /// Measured joint state (encoders).
    fn measured_js(&mut self) -> Result<JointState, Self::Error>;

    /// The joint set point the controller is tracking.
    fn setpoint_js(&mut self) -> Result<JointState, Self::Error>;

    /// Measured tool-tip pose (forward kinematics of `measured_js`).
    fn measured_cp(&mut self) -> Result<CartesianState, Self::Error>;

    /// Tool-tip pose of the current set point.
    fn setpoint_cp(&mut self) -> Result<CartesianState, Self::Error>;

    /// Streamed joint set point, applied at once, no interpolation (rad / m).
    fn servo_jp(&mut self, position: &[f64]) -> Result<(), Self::Error>;

    /// Streamed tool-tip set point in the base frame, applied at once through inverse kinematics.
    fn servo_cp(&mut self, tip_in_base: &Isometry3<f64>) -> Result<(), Self::Error>;

    /// Joint-space trajectory to `goal` within the trajectory limits; `is_busy` until it ends.
    fn move_jp(&mut self, goal: &[f64]) -> Result<(), Self::Error>;

    /// Cartesian trajectory (straight line, slerp) of the tool tip to `goal_tip_in_base`.
    fn move_cp(&mut self, goal_tip_in_base: &Isometry3<f64>) -> Result<(), Self::Error>;

    /// Stop any trajectory and hold the current set point.
    fn hold(&mut self) -> Result<(), Self::Error>;

    /// Limits used by `move_jp` / `move_cp`.
    fn trajectory_limits(&self) -> TrajectoryLimits;

    /// Sets the limits used by the next `move_jp` / `move_cp`.
    fn set_trajectory_limits(&mut self, limits: TrajectoryLimits) -> Result<(), Self::Error>;
}

macro_rules! forward_arm {
    () => {
        fn name(&self) -> &str {
            (**self).name()
        }
        fn configuration_js(&self) -> &[JointInfo] {
            (**self).configuration_js()
        }
        fn operating_state(&mut self) -> Result<OperatingStatus, Self::Error> {
            (**self).operating_state()
        }
        fn state_command(&mut self, command: StateCommand) -> Result<(), Self::Error> {
            (**self).state_command(command)
        }
        fn measured_js(&mut self) -> Result<JointState, Self::Error> {
            (**self).measured_js()
        }
        fn setpoint_js(&mut self) -> Result<JointState, Self::Error> {
            (**self).setpoint_js()
        }
        fn measured_cp(&mut self) -> Result<CartesianState, Self::Error> {
            (**self).measured_cp()
        }
        fn setpoint_cp(&mut self) -> Result<CartesianState, Self::Error> {
            (**self).setpoint_cp()
        }
        fn servo_jp(&mut self, position: &[f64]) -> Result<(), Self::Error> {
            (**self).servo_jp(position)
        }
        fn servo_cp(&mut self, tip_in_base: &Isometry3<f64>) -> Result<(), Self::Error> {
            (**self).servo_cp(tip_in_base)
        }
        fn move_jp(&mut self, goal: &[f64]) -> Result<(), Self::Error> {
            (**self).move_jp(goal)
        }
        fn move_cp(&mut self, goal_tip_in_base: &Isometry3<f64>) -> Result<(), Self::Error> {
            (**self).move_cp(goal_tip_in_base)
        }
        fn hold(&mut self) -> Result<(), Self::Error> {
            (**self).hold()
        }
        fn trajectory_limits(&self) -> TrajectoryLimits {
            (**self).trajectory_limits()
        }
        fn set_trajectory_limits(&mut self, limits: TrajectoryLimits) -> Result<(), Self::Error> {
            (**self).set_trajectory_limits(limits)
        }
    };
}

impl<T: Arm + ?Sized> Arm for &mut T {
    forward_arm!();
}

impl<T: Arm + ?Sized> Arm for Box<T> {
    forward_arm!();
}

/// Wraps any arm so that its errors become [`HalError`] (kind and message kept), giving arms of
/// different drivers one type: `Box<dyn Arm<Error = HalError>>`. If the arm is also a
/// [`crate::Gripper`], so is the wrapper.
#[derive(Debug)]
pub struct ErasedArm<A>(pub A);

impl<A: Arm> ErrorType for ErasedArm<A> {
    type Error = HalError;
}

macro_rules! erase {
    ($e:expr) => {
        $e.map_err(|e| HalError::from_error(&e))
    };
}

impl<A: Arm> Arm for ErasedArm<A> {
    fn name(&self) -> &str {
        self.0.name()
    }
    fn configuration_js(&self) -> &[JointInfo] {
        self.0.configuration_js()
    }
    fn operating_state(&mut self) -> Result<OperatingStatus, HalError> {
        erase!(self.0.operating_state())
    }
    fn state_command(&mut self, command: StateCommand) -> Result<(), HalError> {
        erase!(self.0.state_command(command))
    }
    fn measured_js(&mut self) -> Result<JointState, HalError> {
        erase!(self.0.measured_js())
    }
    fn setpoint_js(&mut self) -> Result<JointState, HalError> {
        erase!(self.0.setpoint_js())
    }
    fn measured_cp(&mut self) -> Result<CartesianState, HalError> {
        erase!(self.0.measured_cp())
    }
    fn setpoint_cp(&mut self) -> Result<CartesianState, HalError> {
        erase!(self.0.setpoint_cp())
    }
    fn servo_jp(&mut self, position: &[f64]) -> Result<(), HalError> {
        erase!(self.0.servo_jp(position))
    }
    fn servo_cp(&mut self, tip_in_base: &Isometry3<f64>) -> Result<(), HalError> {
        erase!(self.0.servo_cp(tip_in_base))
    }
    fn move_jp(&mut self, goal: &[f64]) -> Result<(), HalError> {
        erase!(self.0.move_jp(goal))
    }
    fn move_cp(&mut self, goal_tip_in_base: &Isometry3<f64>) -> Result<(), HalError> {
        erase!(self.0.move_cp(goal_tip_in_base))
    }
    fn hold(&mut self) -> Result<(), HalError> {
        erase!(self.0.hold())
    }
    fn trajectory_limits(&self) -> TrajectoryLimits {
        self.0.trajectory_limits()
    }
    fn set_trajectory_limits(&mut self, limits: TrajectoryLimits) -> Result<(), HalError> {
        erase!(self.0.set_trajectory_limits(limits))
    }
}

impl<A: Arm + crate::Gripper> crate::Gripper for ErasedArm<A> {
    fn jaw_measured_js(&mut self) -> Result<JointState, HalError> {
        erase!(self.0.jaw_measured_js())
    }
    fn jaw_setpoint_js(&mut self) -> Result<JointState, HalError> {
        erase!(self.0.jaw_setpoint_js())
    }
    fn jaw_servo_jp(&mut self, angle: f64) -> Result<(), HalError> {
        erase!(self.0.jaw_servo_jp(angle))
    }
    fn jaw_move_jp(&mut self, angle: f64) -> Result<(), HalError> {
        erase!(self.0.jaw_move_jp(angle))
    }
}
